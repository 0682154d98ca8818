//! Proximal Policy Optimization (PPO-Clip), Schulman et al. 2017.
//!
//! Each epoch collects `steps_per_epoch` steps with the current policy, then
//!
//! $$ \theta_{k+1} = \arg\max_\theta \; \mathbb{E}_{s,a \sim \pi_{\theta_k}}
//!    \left[ \min\left( r_\theta A^{\pi_{\theta_k}}(s,a),\;
//!    \operatorname{clip}(r_\theta, 1-\epsilon, 1+\epsilon) A^{\pi_{\theta_k}}(s,a) \right) \right],
//!    \quad r_\theta = \frac{\pi_\theta(a|s)}{\pi_{\theta_k}(a|s)} $$
//!
//! by up to `train_pi_iters` Adam steps, stopping early once the approximate KL between the new and
//! old policy exceeds 1.5 x `target_kl`; then it fits V by regression on the rewards-to-go.
//! Advantages are GAE-lambda estimates (Schulman et al. 2016).

use std::time::Instant;

use anyhow::Result;
use candle_core::Tensor;
use serde::{Deserialize, Serialize};

use rand::Rng;

use super::checkpoint::{RunState, Saver};
use super::comm::{self, share_stored, sync_params, Comm};
use super::rollout::{GaeBatch, GaeBuffer, OnPolicyHooks, PgState};
use super::{
    check_obs_space, epoch_rng, launch, save_model, to_action, worker_seed, AcKwargs, EnvFn, Exec,
    ModelInfo, ProgressBar, RunOptions, RunSummary, Worker,
};
use crate::nn::{self, Activation, Actor, Adam, MlpActorCritic, MlpCritic};

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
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
    /// Clip epsilon: how far the new policy's probability ratio may move from 1.
    pub clip_ratio: f32,
    /// Policy learning rate (Adam).
    pub pi_lr: f64,
    /// Value-function learning rate (Adam).
    pub vf_lr: f64,
    /// Most policy gradient steps per epoch (the KL early stop may end sooner).
    pub train_pi_iters: usize,
    /// Value-function gradient steps per epoch.
    pub train_v_iters: usize,
    /// GAE lambda: the bias-variance trade-off of the advantage estimate.
    pub lam: f32,
    /// Maximum length of an episode (the environment's own limit may end it sooner).
    pub max_ep_len: usize,
    /// Stop the policy steps of an epoch when the approximate KL passes 1.5 x this.
    pub target_kl: f32,
    /// Save the model every this many epochs (and after the last).
    pub save_freq: usize,
}

impl Default for PpoConfig {
    fn default() -> Self {
        PpoConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![64, 64],
                activation: Activation::Tanh,
            },
            seed: 0,
            steps_per_epoch: 4000,
            epochs: 50,
            gamma: 0.99,
            clip_ratio: 0.2,
            pi_lr: 3e-4,
            vf_lr: 1e-3,
            train_pi_iters: 80,
            train_v_iters: 80,
            lam: 0.97,
            max_ep_len: 1000,
            target_kl: 0.01,
            save_freq: 10,
        }
    }
}

/// The clipped policy loss: (logp, logp_old, adv, clip_ratio) -> (L^CLIP, approximate KL, clip
/// fraction).
pub type ClipLossFn =
    dyn Fn(&Tensor, &Tensor, &Tensor, f32) -> candle_core::Result<(Tensor, f32, f32)> + Send + Sync;

/// PPO's exercise hooks, used only by the graders: the on-policy ones, and the clipped loss
/// instead of [`clip_loss`] (the entropy stays ours).
#[derive(Clone, Copy, Default)]
pub struct PpoHooks<'a> {
    pub on_policy: OnPolicyHooks<'a>,
    pub clip_loss: Option<&'a ClipLossFn>,
}

/// Diagnostics of one policy loss evaluation.
pub struct PiInfo {
    pub kl: f32,
    pub ent: f32,
    pub clipfrac: f32,
}

/// L^CLIP = -mean(min(r A, clip(r, 1-eps, 1+eps) A)) with r = exp(logp - logp_old), the
/// approximate KL mean(logp_old - logp) and the fraction of ratios outside [1-eps, 1+eps].
pub fn clip_loss(
    logp: &Tensor,
    logp_old: &Tensor,
    adv: &Tensor,
    clip_ratio: f32,
) -> candle_core::Result<(Tensor, f32, f32)> {
    let ratio = (logp - logp_old)?.exp()?;
    let clip_adv = (ratio.clamp(1.0 - clip_ratio, 1.0 + clip_ratio)? * adv)?;
    let loss_pi = (ratio.mul(adv)?.minimum(&clip_adv)?).mean_all()?.neg()?;
    let approx_kl = (logp_old - logp)?.mean_all()?.to_scalar::<f32>()?;
    let f32_of = |t: Tensor| t.to_dtype(candle_core::DType::F32);
    let clipped = (f32_of(ratio.gt(1.0 + clip_ratio)?)? + f32_of(ratio.lt(1.0 - clip_ratio)?)?)?;
    let clipfrac = clipped.mean_all()?.to_scalar::<f32>()?;
    Ok((loss_pi, approx_kl, clipfrac))
}

/// The policy loss of [`clip_loss`] (or the hook's), with the policy's entropy.
pub fn compute_loss_pi(
    pi: &dyn Actor,
    data: &GaeBatch,
    clip_ratio: f32,
    hook: Option<&ClipLossFn>,
) -> Result<(Tensor, PiInfo)> {
    let dist = pi.distribution(&data.obs)?;
    let logp = dist.log_prob(&data.act)?;
    let (loss_pi, kl, clipfrac) = match hook {
        None => clip_loss(&logp, &data.logp_old, &data.adv, clip_ratio)?,
        Some(f) => f(&logp, &data.logp_old, &data.adv, clip_ratio)?,
    };
    let ent = dist.entropy()?.mean_all()?.to_scalar::<f32>()?;
    Ok((loss_pi, PiInfo { kl, ent, clipfrac }))
}

/// Mean squared error of V against the rewards-to-go.
pub fn compute_loss_v(v: &MlpCritic, data: &GaeBatch) -> Result<Tensor> {
    Ok((v.forward(&data.obs)? - &data.ret)?.sqr()?.mean_all()?)
}

/// What one PPO update logs, each value averaged over the workers.
#[derive(Clone, Debug, PartialEq)]
pub struct UpdateStats {
    /// L^CLIP and V's loss before the update.
    pub loss_pi: f64,
    pub loss_v: f64,
    /// Approximate KL and clip fraction at the last policy step taken.
    pub kl: f64,
    pub clip_frac: f64,
    /// Entropy of the policy before the update.
    pub entropy: f64,
    pub delta_loss_pi: f64,
    pub delta_loss_v: f64,
    /// The policy step at which early stopping on KL ended the loop (else the last one).
    pub stop_iter: usize,
}

/// PPO's update (Spinning Up's `update()`): up to `train_pi_iters` Adam steps on L^CLIP, stopping
/// early once the mean approximate KL passes 1.5 x `target_kl`, then `train_v_iters` steps on
/// V's loss; gradients are averaged over the workers before each step.
#[allow(clippy::too_many_arguments)]
pub fn update(
    ac: &MlpActorCritic,
    data: &GaeBatch,
    cfg: &PpoConfig,
    pi_optimizer: &mut Adam,
    vf_optimizer: &mut Adam,
    comm: &dyn Comm,
    verbose: bool,
    clip_loss: Option<&ClipLossFn>,
) -> Result<UpdateStats> {
    let (pi_l_old, pi_info_old) = compute_loss_pi(ac.pi.as_ref(), data, cfg.clip_ratio, clip_loss)?;
    let pi_l_old = pi_l_old.to_scalar::<f32>()?;
    let v_l_old = compute_loss_v(&ac.v, data)?.to_scalar::<f32>()?;

    // Train policy with multiple steps of gradient descent.
    let mut stop_iter = cfg.train_pi_iters.saturating_sub(1);
    let mut last = (
        pi_l_old,
        PiInfo {
            kl: 0.0,
            ent: pi_info_old.ent,
            clipfrac: 0.0,
        },
    );
    for i in 0..cfg.train_pi_iters {
        let (loss_pi, pi_info) = compute_loss_pi(ac.pi.as_ref(), data, cfg.clip_ratio, clip_loss)?;
        let kl = comm.mean_f64(pi_info.kl as f64)? as f32; // mpi_avg(pi_info['kl'])
        last = (loss_pi.to_scalar::<f32>()?, pi_info);
        if kl > 1.5 * cfg.target_kl {
            if verbose {
                println!("Early stopping at step {i} due to reaching max kl.");
            }
            stop_iter = i;
            break;
        }
        let mut g = ac.pi.params().flat_grad(&loss_pi.backward()?)?;
        comm.allreduce_mean(&mut g)?; // mpi_avg_grads(ac.pi)
        pi_optimizer.step(ac.pi.params(), &g)?;
    }

    // Value function learning.
    let mut loss_v_last = v_l_old;
    for _ in 0..cfg.train_v_iters {
        let loss_v = compute_loss_v(&ac.v, data)?;
        loss_v_last = loss_v.to_scalar::<f32>()?;
        let mut g = ac.v.params.flat_grad(&loss_v.backward()?)?;
        comm.allreduce_mean(&mut g)?; // mpi_avg_grads(ac.v)
        vf_optimizer.step(&ac.v.params, &g)?;
    }

    let (loss_pi_new, info) = last;
    let avg = |x: f32| comm.mean_f64(x as f64);
    Ok(UpdateStats {
        loss_pi: avg(pi_l_old)?,
        loss_v: avg(v_l_old)?,
        kl: avg(info.kl)?,
        entropy: avg(pi_info_old.ent)?,
        clip_frac: avg(info.clipfrac)?,
        delta_loss_pi: avg(loss_pi_new - pi_l_old)?,
        delta_loss_v: avg(loss_v_last - v_l_old)?,
        stop_iter,
    })
}

/// PPO on the workers `exec` asks for (`--cpu N` threads, or MPI processes), possibly resuming;
/// `hooks` are the exercise hooks (none outside the graders).
pub fn ppo(
    env_fn: &EnvFn,
    cfg: &PpoConfig,
    opts: RunOptions,
    exec: &Exec,
    hooks: &PpoHooks,
) -> Result<RunSummary> {
    let config = serde_json::to_value(cfg)?;
    launch("ppo", &config, env_fn, opts, exec, |w, opts| {
        ppo_worker(env_fn, cfg, opts, hooks, w)
    })
}

/// One worker's PPO. With several workers, each collects `steps_per_epoch / N` steps and the
/// gradients are averaged before every step, so all keep the same parameters.
fn ppo_worker(
    env_fn: &EnvFn,
    cfg: &PpoConfig,
    mut opts: RunOptions,
    hooks: &PpoHooks,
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
    let obs_dim = check_obs_space(&obs_space, "ppo")?;
    let act_dim = act_space.flat_dim();

    // Actor-critic.
    let ac = hooks
        .on_policy
        .actor_critic(&obs_space, &act_space, &cfg.ac_kwargs, &mut rng)?;

    // Sync params across workers.
    sync_params(comm, &ac.params())?;

    let n_pi = ac.pi.params().numel();
    let n_v = ac.v.params.numel();
    if logger.verbose {
        println!("\nNumber of parameters: \t pi: {n_pi}, \t v: {n_v}\n");
    }

    // Experience buffer: each worker collects its share of the epoch.
    let local_steps = cfg.steps_per_epoch / comm.size();
    if local_steps == 0 {
        anyhow::bail!(
            "ppo: steps_per_epoch ({}) must be at least the number of workers ({})",
            cfg.steps_per_epoch,
            comm.size()
        );
    }
    let mut buf = GaeBuffer::new(obs_dim, act_dim, local_steps, cfg.gamma, cfg.lam)
        .with_hooks(&hooks.on_policy);

    // Optimizers.
    let mut st = PgState::new(&ac, cfg.pi_lr, cfg.vf_lr);

    // Resuming: the parameters and optimizers as the checkpoint left them.
    let (start_epoch, elapsed_before) = st.resume(w.resume)?;

    // Saving.
    let info = ModelInfo {
        algo: "ppo".into(),
        env: env.id().to_string(),
        observation_space: env_obs_space.clone(),
        action_space: act_space.clone(),
        ac_kwargs: cfg.ac_kwargs.clone(),
        epoch: 0,
    };
    let config = serde_json::to_value(cfg)?;
    let saver = Saver::new(
        "ppo",
        w.env_name(env.as_ref()),
        comm.size(),
        cfg.epochs,
        config,
    );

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

        // PPO update.
        let data = buf.get(comm)?;
        let stats = update(
            &ac,
            &data,
            cfg,
            &mut st.pi_optimizer,
            &mut st.vf_optimizer,
            comm,
            logger.verbose,
            hooks.clip_loss,
        )?;
        if w.check_sync {
            comm::check_in_sync(
                comm,
                &ac.params().flat()?,
                &format!("ppo parameters after epoch {epoch}"),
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
        logger.log_value("LossPi", stats.loss_pi);
        logger.log_value("LossV", stats.loss_v);
        logger.log_value("DeltaLossPi", stats.delta_loss_pi);
        logger.log_value("DeltaLossV", stats.delta_loss_v);
        logger.log_value("Entropy", stats.entropy);
        logger.log_value("KL", stats.kl);
        logger.log_value("ClipFrac", stats.clip_frac);
        logger.log_value("StopIter", stats.stop_iter as f64);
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
