//! Vanilla Policy Gradient (VPG) with GAE-lambda advantages.
//!
//! Each epoch collects `steps_per_epoch` steps with the current policy, then takes ONE gradient
//! step on the policy along
//!
//! $$ \hat{g} = \frac{1}{|\mathcal{D}|} \sum_{\tau \in \mathcal{D}} \sum_{t=0}^{T}
//!    \nabla_\theta \log \pi_\theta(a_t|s_t) \hat{A}_t $$
//!
//! (as the gradient of the loss -mean(logp * adv)), and fits V by `train_v_iters` steps of
//! regression on the rewards-to-go.

use std::time::Instant;

use anyhow::Result;
use candle_core::Tensor;
use serde::{Deserialize, Serialize};

use rand::Rng;

use super::checkpoint::{RunState, Saver};
use super::comm::{self, share_stored, sync_params};
use super::rollout::{GaeBatch, GaeBuffer, OnPolicyHooks, PgState};
use super::{
    check_obs_space, epoch_rng, launch, save_model, to_action, worker_seed, AcKwargs, EnvFn, Exec,
    ModelInfo, ProgressBar, RunOptions, RunSummary, Worker,
};
use crate::nn::{self, Activation, Actor, Adam, MlpCritic};

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct VpgConfig {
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
    /// Policy learning rate (Adam).
    pub pi_lr: f64,
    /// Value-function learning rate (Adam).
    pub vf_lr: f64,
    /// Value-function gradient steps per epoch.
    pub train_v_iters: usize,
    /// GAE lambda: the bias-variance trade-off of the advantage estimate.
    pub lam: f32,
    /// Maximum length of an episode (the environment's own limit may end it sooner).
    pub max_ep_len: usize,
    /// Save the model every this many epochs (and after the last).
    pub save_freq: usize,
}

impl Default for VpgConfig {
    fn default() -> Self {
        VpgConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![64, 64],
                activation: Activation::Tanh,
            },
            seed: 0,
            steps_per_epoch: 4000,
            epochs: 50,
            gamma: 0.99,
            pi_lr: 3e-4,
            vf_lr: 1e-3,
            train_v_iters: 80,
            lam: 0.97,
            max_ep_len: 1000,
            save_freq: 10,
        }
    }
}

/// Diagnostics of one policy loss evaluation.
pub struct PiInfo {
    pub kl: f32,
    pub ent: f32,
}

/// The policy-gradient "loss" -mean(log pi(a|s) A): its gradient is minus the estimate above.
pub fn compute_loss_pi(pi: &dyn Actor, data: &GaeBatch) -> Result<(Tensor, PiInfo)> {
    let dist = pi.distribution(&data.obs)?;
    let logp = dist.log_prob(&data.act)?;
    let loss_pi = (&logp * &data.adv)?.mean_all()?.neg()?;
    let approx_kl = (&data.logp_old - &logp)?.mean_all()?.to_scalar::<f32>()?;
    let ent = dist.entropy()?.mean_all()?.to_scalar::<f32>()?;
    Ok((loss_pi, PiInfo { kl: approx_kl, ent }))
}

/// Mean squared error of V against the rewards-to-go.
pub fn compute_loss_v(v: &MlpCritic, data: &GaeBatch) -> Result<Tensor> {
    Ok((v.forward(&data.obs)? - &data.ret)?.sqr()?.mean_all()?)
}

/// VPG on the workers `exec` asks for (`--cpu N` threads, or MPI processes), possibly
/// resuming; `hooks` are the exercise hooks (none outside the graders).
pub fn vpg(
    env_fn: &EnvFn,
    cfg: &VpgConfig,
    opts: RunOptions,
    exec: &Exec,
    hooks: &VpgHooks,
) -> Result<RunSummary> {
    let config = serde_json::to_value(cfg)?;
    launch("vpg", &config, env_fn, opts, exec, |w, opts| {
        vpg_worker(env_fn, cfg, opts, hooks, w)
    })
}

/// VPG's exercise hooks: the on-policy ones.
pub type VpgHooks<'a> = OnPolicyHooks<'a>;

/// One worker's VPG. With several workers, each collects `steps_per_epoch / N` steps and the
/// gradients are averaged before every step, so all keep the same parameters.
fn vpg_worker(
    env_fn: &EnvFn,
    cfg: &VpgConfig,
    mut opts: RunOptions,
    hooks: &VpgHooks,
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
    let obs_dim = check_obs_space(&obs_space, "vpg")?;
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
            "vpg: steps_per_epoch ({}) must be at least the number of workers ({})",
            cfg.steps_per_epoch,
            comm.size()
        );
    }
    let mut buf =
        GaeBuffer::new(obs_dim, act_dim, local_steps, cfg.gamma, cfg.lam).with_hooks(hooks);

    // Optimizers.
    let mut st = PgState::new(&ac, cfg.pi_lr, cfg.vf_lr);

    // Resuming: the parameters and optimizers as the checkpoint left them.
    let (start_epoch, elapsed_before) = st.resume(w.resume)?;

    // Saving.
    let info = ModelInfo {
        algo: "vpg".into(),
        env: env.id().to_string(),
        observation_space: env_obs_space.clone(),
        action_space: act_space.clone(),
        ac_kwargs: cfg.ac_kwargs.clone(),
        epoch: 0,
    };
    let config = serde_json::to_value(cfg)?;
    let saver = Saver::new(
        "vpg",
        w.env_name(env.as_ref()),
        comm.size(),
        cfg.epochs,
        config,
    );

    // The update: one policy gradient step, then value-function regression; gradients and
    // logged values are averaged over the workers.
    // It returns its progress.txt columns, in their order.
    let update =
        |buf: &mut GaeBuffer, pi_opt: &mut Adam, vf_opt: &mut Adam| -> Result<[(&str, f64); 6]> {
            let data = buf.get(comm)?;
            let (loss_pi, pi_info_old) = compute_loss_pi(ac.pi.as_ref(), &data)?;
            let pi_l_old = loss_pi.to_scalar::<f32>()?;
            let v_l_old = compute_loss_v(&ac.v, &data)?.to_scalar::<f32>()?;

            let mut g = ac.pi.params().flat_grad(&loss_pi.backward()?)?;
            comm.allreduce_mean(&mut g)?; // mpi_avg_grads(ac.pi)
            pi_opt.step(ac.pi.params(), &g)?;

            for _ in 0..cfg.train_v_iters {
                let loss_v = compute_loss_v(&ac.v, &data)?;
                let mut g = ac.v.params.flat_grad(&loss_v.backward()?)?;
                comm.allreduce_mean(&mut g)?; // mpi_avg_grads(ac.v)
                vf_opt.step(&ac.v.params, &g)?;
            }

            // Losses after the update, for DeltaLossPi / DeltaLossV; KL of the new policy from the old.
            let (loss_pi_new, pi_info) = compute_loss_pi(ac.pi.as_ref(), &data)?;
            let loss_v_new = compute_loss_v(&ac.v, &data)?.to_scalar::<f32>()?;
            let avg = |x: f32| comm.mean_f64(x as f64);
            Ok([
                ("LossPi", avg(pi_l_old)?),
                ("LossV", avg(v_l_old)?),
                (
                    "DeltaLossPi",
                    avg(loss_pi_new.to_scalar::<f32>()? - pi_l_old)?,
                ),
                ("DeltaLossV", avg(loss_v_new - v_l_old)?),
                ("Entropy", avg(pi_info_old.ent)?),
                ("KL", avg(pi_info.kl)?),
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

        // VPG update.
        let stats = update(&mut buf, &mut st.pi_optimizer, &mut st.vf_optimizer)?;
        if w.check_sync {
            comm::check_in_sync(
                comm,
                &ac.params().flat()?,
                &format!("vpg parameters after epoch {epoch}"),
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
