//! Trust Region Policy Optimization (TRPO), Schulman et al. 2015, and the Natural Policy
//! Gradient (NPG, Kakade 2002) with `--algo npg`.
//!
//! The policy step maximises the surrogate advantage subject to a KL trust region:
//!
//! $$ \theta_{k+1} = \arg\max_\theta \; \mathcal{L}(\theta_k, \theta) \quad \text{s.t.}
//!    \quad \bar{D}_{KL}(\theta \| \theta_k) \le \delta $$
//!
//! Linearising the objective (gradient g) and taking the KL to second order (Hessian H, the
//! Fisher information) gives the natural-gradient step
//!
//! $$ \theta_{k+1} = \theta_k + \alpha^j \sqrt{\frac{2\delta}{x^T H x}}\, x, \qquad x \approx H^{-1} g $$
//!
//! with x from `cg_iters` steps of conjugate gradient (which only needs products Hv), and the
//! smallest j in 0..backtrack_iters that satisfies the KL constraint and improves the surrogate
//! (backtracking line search, alpha = `backtrack_coeff`). NPG takes the step with j = 0 directly.
//!
//! candle has no second derivatives, so Hv is computed by central differences of the KL gradient:
//! Hv = (grad KL(theta + eps v) - grad KL(theta - eps v)) / (2 eps), exact to O(eps^2). A test
//! checks it against the dense Fisher matrix of a tiny network.

use std::time::Instant;

use anyhow::Result;
use candle_core::Tensor;
use serde::{Deserialize, Serialize};

use rand::Rng;

use super::checkpoint::{RunState, Saved, Saver};
use super::comm::{self, share_stored, sync_params};
pub use super::core::{compute_kl, hessian_vector_product, old_distribution};
use super::rollout::{GaeBatch, GaeBuffer, OnPolicyHooks};
use super::{
    check_obs_space, epoch_rng, launch, save_model, to_action, worker_seed, AcKwargs, EnvFn, Exec,
    ModelInfo, ProgressBar, RunOptions, RunSummary, Worker,
};
use crate::nn::{self, Activation, Actor, Adam, MlpCritic, ParamSet};

/// `trpo` (with the line search) or `npg` (without).
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum TrpoAlgo {
    Trpo,
    Npg,
}

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TrpoConfig {
    /// Sizes and activation of the policy and value networks.
    pub ac_kwargs: AcKwargs,
    /// Seed of every random generator (several seeds: one run each).
    pub seed: u64,
    /// Environment steps per epoch (summed over the workers).
    pub steps_per_epoch: usize,
    /// Number of epochs (one policy update each).
    pub epochs: usize,
    /// Discount factor gamma.
    pub gamma: f32,
    /// KL trust-region size: the largest mean KL of one update.
    pub delta: f32,
    /// Value-function learning rate (Adam).
    pub vf_lr: f64,
    /// Value-function gradient steps per epoch.
    pub train_v_iters: usize,
    /// Damping added to the Hessian-vector product: (H + damping I) x.
    pub damping_coeff: f32,
    /// Conjugate gradient iterations for the step direction H^-1 g.
    pub cg_iters: usize,
    /// Most line-search steps back from the full step.
    pub backtrack_iters: usize,
    /// Line-search shrink factor of each backtracking step.
    pub backtrack_coeff: f32,
    /// GAE lambda: the bias-variance trade-off of the advantage estimate.
    pub lam: f32,
    /// Maximum length of an episode (the environment's own limit may end it sooner).
    pub max_ep_len: usize,
    /// Save the model every this many epochs (and after the last).
    pub save_freq: usize,
    /// trpo (with the line search) or npg (the natural gradient step without it).
    pub algo: TrpoAlgo,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        TrpoConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![64, 64],
                activation: Activation::Tanh,
            },
            seed: 0,
            steps_per_epoch: 4000,
            epochs: 50,
            gamma: 0.99,
            delta: 0.01,
            vf_lr: 1e-3,
            train_v_iters: 80,
            damping_coeff: 0.1,
            cg_iters: 10,
            backtrack_iters: 10,
            backtrack_coeff: 0.8,
            lam: 0.97,
            max_ep_len: 1000,
            save_freq: 10,
            algo: TrpoAlgo::Trpo,
        }
    }
}

/// The surrogate loss -mean(ratio * adv), ratio = pi_theta(a|s) / pi_old(a|s).
pub fn compute_loss_pi(pi: &dyn Actor, data: &GaeBatch) -> Result<Tensor> {
    let logp = pi.distribution(&data.obs)?.log_prob(&data.act)?;
    let ratio = (&logp - &data.logp_old)?.exp()?;
    Ok((ratio * &data.adv)?.mean_all()?.neg()?)
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Conjugate gradient: approximately solve A x = b with `iters` steps, using only products A v.
pub fn conjugate_gradient(
    mut a_times: impl FnMut(&[f32]) -> Result<Vec<f32>>,
    b: &[f32],
    iters: usize,
) -> Result<Vec<f32>> {
    let mut x = vec![0f32; b.len()];
    let mut r = b.to_vec(); // residual b - A x, with x = 0
    let mut p = b.to_vec();
    let mut r_dot_old = dot(&r, &r);
    for _ in 0..iters {
        if r_dot_old < 1e-20 {
            break;
        }
        let z = a_times(&p)?;
        let alpha = r_dot_old / (dot(&p, &z) + 1e-8);
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            r[i] -= alpha * z[i];
        }
        let r_dot_new = dot(&r, &r);
        let beta = r_dot_new / r_dot_old;
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        r_dot_old = r_dot_new;
    }
    Ok(x)
}

/// Mean squared error of V against the rewards-to-go.
pub fn compute_loss_v(v: &MlpCritic, data: &GaeBatch) -> Result<Tensor> {
    Ok((v.forward(&data.obs)? - &data.ret)?.sqr()?.mean_all()?)
}

/// TRPO on the workers `exec` asks for (`--cpu N` threads, or MPI processes), possibly
/// resuming; `hooks` are the exercise hooks (none outside the graders).
pub fn trpo(
    env_fn: &EnvFn,
    cfg: &TrpoConfig,
    opts: RunOptions,
    exec: &Exec,
    hooks: &TrpoHooks,
) -> Result<RunSummary> {
    let config = serde_json::to_value(cfg)?;
    launch("trpo", &config, env_fn, opts, exec, |w, opts| {
        trpo_worker(env_fn, cfg, opts, hooks, w)
    })
}

/// What a checkpoint of TRPO keeps (the policy step needs no optimizer).
struct TrpoState {
    ac: ParamSet,
    vf_optimizer: Adam,
}

impl RunState for TrpoState {
    fn parts(&mut self) -> Vec<(&'static str, &mut dyn Saved)> {
        vec![
            ("ac", &mut self.ac),
            ("vf_optimizer", &mut self.vf_optimizer),
        ]
    }
}

/// TRPO's exercise hooks: the on-policy ones.
pub type TrpoHooks<'a> = OnPolicyHooks<'a>;

/// One worker's TRPO. With several workers, each collects `steps_per_epoch / N` steps; the
/// policy gradient g, every Hessian-vector product, and the KL and surrogate values of the line
/// search are averaged over the workers (as are the value function's gradients), so every
/// worker computes the same step.
fn trpo_worker(
    env_fn: &EnvFn,
    cfg: &TrpoConfig,
    mut opts: RunOptions,
    hooks: &TrpoHooks,
    w: Worker,
) -> Result<RunSummary> {
    let comm = w.comm;

    // Logger (worker 0 alone writes files; a resumed run continues its progress.txt).
    let mut logger = opts.logger_for(w.resume)?;
    logger.save_config(&serde_json::to_value(cfg)?)?;

    // Random seeds: stream 0 of this worker's seed initialises the networks; each epoch draws
    // from its own stream (see `epoch_rng`).
    nn::single_threaded();
    let mut rng = nn::seeded_rng(worker_seed(cfg.seed, comm.rank()));

    // Environment.
    // A Discrete observation reaches the networks one-hot encoded; the saved model records the
    // environment's own space, so that test-policy encodes it the same way.
    let raw_env = env_fn()?;
    let env_obs_space = raw_env.observation_space().clone();
    let mut env = crate::env::one_hot(raw_env);
    let obs_space = env.observation_space().clone();
    let act_space = env.action_space().clone();
    let obs_dim = check_obs_space(&obs_space, "trpo")?;
    let act_dim = act_space.flat_dim();

    // Actor-critic.
    let ac = hooks.actor_critic(&obs_space, &act_space, &cfg.ac_kwargs, &mut rng)?;

    // Sync params across workers.
    sync_params(comm, &ac.params())?;
    if logger.verbose {
        println!(
            "\nNumber of parameters: \t pi: {}, \t v: {}\n",
            ac.pi.params().numel(),
            ac.v.params.numel()
        );
    }

    // Experience buffer: each worker collects its share of the epoch.
    let local_steps = cfg.steps_per_epoch / comm.size();
    if local_steps == 0 {
        anyhow::bail!(
            "trpo: steps_per_epoch ({}) must be at least the number of workers ({})",
            cfg.steps_per_epoch,
            comm.size()
        );
    }
    let mut buf =
        GaeBuffer::new(obs_dim, act_dim, local_steps, cfg.gamma, cfg.lam).with_hooks(hooks);

    // Optimizer (the value function only: the policy step is computed by hand).
    let mut st = TrpoState {
        ac: ac.params(),
        vf_optimizer: Adam::new(&ac.v.params, cfg.vf_lr),
    };

    // Resuming: the parameters and optimizer as the checkpoint left them.
    let (start_epoch, elapsed_before) = st.resume(w.resume)?;

    // Saving.
    let info = ModelInfo {
        algo: "trpo".into(),
        env: env.id().to_string(),
        observation_space: env_obs_space.clone(),
        action_space: act_space.clone(),
        ac_kwargs: cfg.ac_kwargs.clone(),
        epoch: 0,
    };
    let config = serde_json::to_value(cfg)?;
    let saver = Saver::new(
        "trpo",
        w.env_name(env.as_ref()),
        comm.size(),
        cfg.epochs,
        config,
    );

    // The update: natural gradient step with line search, then value-function regression.
    // It returns its progress.txt columns, in their order.
    let update =
        |buf: &mut GaeBuffer, vf_opt: &mut Adam, verbose: bool| -> Result<[(&str, f64); 6]> {
            let data = buf.get(comm)?;
            let pi = ac.pi.as_ref();
            let old = old_distribution(pi, &data.obs)?;
            let avg = |x: f32| -> Result<f32> { Ok(comm.mean_f64(x as f64)? as f32) };

            // g = gradient of the surrogate loss at theta_k.
            let loss_pi = compute_loss_pi(pi, &data)?;
            let pi_l_old = avg(loss_pi.to_scalar::<f32>()?)?;
            let mut g = pi.params().flat_grad(&loss_pi.backward()?)?;
            comm.allreduce_mean(&mut g)?; // mpi_avg(g)
            let v_l_old = avg(compute_loss_v(&ac.v, &data)?.to_scalar::<f32>()?)?;

            // Hx = (H + damping I) x, averaged over the workers' data: mpi_avg(hvp(x)).
            let hx = |v: &[f32]| -> Result<Vec<f32>> {
                let mut hv = hessian_vector_product(pi, &data.obs, &old, v, cfg.damping_coeff)?;
                comm.allreduce_mean(&mut hv)?;
                Ok(hv)
            };

            // x = H^{-1} g by conjugate gradient; the full step has KL about delta.
            let x = conjugate_gradient(&hx, &g, cfg.cg_iters)?;
            let x_hx = dot(&x, &hx(&x)?);
            let alpha = (2.0 * cfg.delta / (x_hx + 1e-8)).sqrt();
            let theta_old = pi.params().flat()?;

            // theta = theta_old - alpha * coeff^j * x (the loss is the negative surrogate); KL and
            // surrogate averaged over the workers.
            let set_and_eval = |step: f32| -> Result<(f32, f32)> {
                let theta: Vec<f32> = theta_old
                    .iter()
                    .zip(&x)
                    .map(|(t, xi)| t - alpha * xi * step)
                    .collect();
                pi.params().set_flat(&theta)?;
                let kl = compute_kl(pi, &data.obs, &old)?.to_scalar::<f32>()?;
                let l = compute_loss_pi(pi, &data)?.to_scalar::<f32>()?;
                Ok((avg(kl)?, avg(l)?))
            };
            let (kl, pi_l_new, backtrack_iters) = match cfg.algo {
                TrpoAlgo::Npg => {
                    let (kl, l) = set_and_eval(1.0)?;
                    (kl, l, 0)
                }
                TrpoAlgo::Trpo => {
                    let mut result = None;
                    for j in 0..cfg.backtrack_iters {
                        let (kl, l) = set_and_eval(cfg.backtrack_coeff.powi(j as i32))?;
                        if kl <= cfg.delta && l <= pi_l_old {
                            if verbose {
                                println!("Accepting new params at step {j} of line search.");
                            }
                            result = Some((kl, l, j));
                            break;
                        }
                    }
                    match result {
                        Some(r) => r,
                        None => {
                            if verbose {
                                println!("Line search failed! Keeping old params.");
                            }
                            let (kl, l) = set_and_eval(0.0)?;
                            (kl, l, cfg.backtrack_iters.saturating_sub(1))
                        }
                    }
                }
            };

            let mut loss_v_last = v_l_old;
            for _ in 0..cfg.train_v_iters {
                let loss_v = compute_loss_v(&ac.v, &data)?;
                loss_v_last = loss_v.to_scalar::<f32>()?;
                let mut g = ac.v.params.flat_grad(&loss_v.backward()?)?;
                comm.allreduce_mean(&mut g)?; // mpi_avg_grads(ac.v)
                vf_opt.step(&ac.v.params, &g)?;
            }

            Ok([
                ("LossPi", pi_l_old as f64),
                ("LossV", v_l_old as f64),
                ("DeltaLossPi", (pi_l_new - pi_l_old) as f64),
                (
                    "DeltaLossV",
                    comm.mean_f64(loss_v_last as f64)? - v_l_old as f64,
                ),
                ("KL", kl as f64),
                ("BacktrackIters", backtrack_iters as f64),
            ])
        };

    // Main loop: collect experience in env and update/log each epoch.
    let start_time = Instant::now();
    if start_epoch == 0 {
        saver.save(logger.output_dir(), 0, 0.0, &mut st)?;
    }
    for epoch in start_epoch..cfg.epochs {
        // This epoch's random numbers come from (seed, rank, epoch), so a resumed run repeats
        // them; the environment starts the epoch with a reset seeded from them too.
        let mut rng = epoch_rng(cfg.seed, comm.rank(), epoch);
        let mut o = env.reset(Some(rng.random::<u32>() as u64))?;
        let (mut ep_ret, mut ep_len) = (0f64, 0usize);
        let mut bar = ProgressBar::new(local_steps, logger.verbose);
        for t in 0..local_steps {
            let step = ac.step(&o, &mut rng)?;
            let s = env.step(&to_action(&act_space, &step.a))?;
            ep_ret += s.reward;
            ep_len += 1;

            buf.store(&o, &step.a, s.reward as f32, step.v, step.logp);
            logger.store("VVals", &[step.v as f64]);
            o = s.obs;

            let timeout = ep_len == cfg.max_ep_len || s.truncated;
            let terminal = s.terminated || timeout;
            let epoch_ended = t == local_steps - 1;
            if terminal || epoch_ended {
                if epoch_ended && !terminal && logger.verbose {
                    println!("Warning: trajectory cut off by epoch at {ep_len} steps.");
                }
                // Bootstrap with V(s_T) unless the episode really ended.
                let last_val = if s.terminated {
                    0.0
                } else {
                    ac.v.value_one(&o)?
                };
                buf.finish_path(last_val)?;
                if terminal {
                    logger.store("EpRet", &[ep_ret]);
                    logger.store("EpLen", &[ep_len as f64]);
                }
                o = env.reset(None)?;
                ep_ret = 0.0;
                ep_len = 0;
            }
            bar.set(t + 1, &format!("epoch {}", epoch + 1));
        }

        // Save the model.
        if (epoch + 1) % cfg.save_freq.max(1) == 0 || epoch == cfg.epochs - 1 {
            save_model(
                &logger,
                &ac.params(),
                &ModelInfo {
                    epoch,
                    ..info.clone()
                },
                None,
            )?;
        }

        // TRPO update.
        let stats = update(&mut buf, &mut st.vf_optimizer, logger.verbose)?;
        if w.check_sync {
            comm::check_in_sync(
                comm,
                &ac.params().flat()?,
                &format!("trpo parameters after epoch {epoch}"),
            )?;
        }

        // Log info about the epoch, with statistics over all workers' data.
        share_stored(comm, &mut logger, &["EpRet", "EpLen", "VVals"])?;
        let elapsed = elapsed_before + start_time.elapsed().as_secs_f64();
        logger.log_value("Epoch", epoch as f64);
        logger.log_tabular("EpRet", true, false);
        logger.log_tabular("EpLen", false, true);
        logger.log_tabular("VVals", true, false);
        logger.log_value(
            "TotalEnvInteracts",
            ((epoch + 1) * cfg.steps_per_epoch) as f64,
        );
        for (key, value) in stats {
            logger.log_value(key, value);
        }
        logger.log_value("Time", elapsed);
        logger.dump_tabular()?;

        // Save a checkpoint to resume from, after the epoch's row is in progress.txt.
        saver.save(logger.output_dir(), epoch + 1, elapsed, &mut st)?;
        if comm::any(comm, opts.stop_requested())? {
            break;
        }
    }
    Ok(RunSummary {
        rows: logger.rows.clone(),
    })
}

#[cfg(test)]
#[path = "tests/trpo.rs"]
mod tests;
