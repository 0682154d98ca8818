//! Deep Deterministic Policy Gradient (DDPG), Lillicrap et al. 2015.
//!
//! DDPG learns a Q-function and a deterministic policy mu_theta together, from a replay buffer
//! of transitions (s, a, r, s', d). The Q-function minimises the mean-squared Bellman error
//! against target networks,
//!
//! $$ L(\phi, \mathcal{D}) = \mathbb{E}_{(s,a,r,s',d) \sim \mathcal{D}} \left[ \Big( Q_\phi(s,a) -
//!    \big( r + \gamma (1 - d) Q_{\phi_{\text{targ}}}(s', \mu_{\theta_{\text{targ}}}(s')) \big)
//!    \Big)^2 \right] $$
//!
//! and the policy ascends the Q-function, Q's parameters held constant:
//!
//! $$ \max_\theta \mathbb{E}_{s \sim \mathcal{D}} \left[ Q_\phi(s, \mu_\theta(s)) \right] $$
//!
//! After each step the targets follow by polyak averaging, theta_targ <- rho theta_targ + (1 - rho) theta.
//! Exploration adds Gaussian noise to the policy's actions (uniform-random actions for the
//! first `start_steps` steps).
//!
//! Saved parameters (`rs_save/model.safetensors`): the actor's under `pi.` (its `pi_net`), the
//! Q-function's under `q.` (its `q_net`), as [`DdpgActorCritic::params`] names them.

use std::time::Instant;

use anyhow::{bail, Result};
use candle_core::Tensor;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use super::checkpoint::{RunState, Saver};
use super::core::all_params;
use super::core::{check_off_policy, ddpg_act as act, seed_test_env, test_agent};
pub use super::core::{ddpg_saved_policy as saved_policy, DdpgAcFn, DdpgActorCritic, DdpgModel};
pub use super::replay::Batch;
use super::replay::{OffPolicyState, ReplayBuffer};
use super::{action_bounds, random_action};
use super::{
    check_obs_space, launch, save_model, AcKwargs, EnvFn, Exec, ModelInfo, ProgressBar, RunOptions,
    RunSummary, Worker,
};
use crate::env::Action;
use crate::logx::EpochLogger;
use crate::nn::{self, Activation, Adam};

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DdpgConfig {
    /// Sizes of the actor and the critic (256, 256 with ReLU).
    pub ac_kwargs: AcKwargs,
    /// Seed of every random generator (several seeds: one run each).
    pub seed: u64,
    /// Steps of interaction (state-action pairs) per epoch.
    pub steps_per_epoch: usize,
    /// Number of epochs; the run takes steps_per_epoch x epochs env steps.
    pub epochs: usize,
    /// Replay buffer capacity: the most transitions kept.
    pub replay_size: usize,
    /// Discount factor gamma.
    pub gamma: f64,
    /// Target networks: theta_targ <- polyak theta_targ + (1 - polyak) theta.
    pub polyak: f64,
    /// Policy learning rate (Adam).
    pub pi_lr: f64,
    /// Q-function learning rate (Adam).
    pub q_lr: f64,
    /// Minibatch size: transitions sampled from the replay buffer per update.
    pub batch_size: usize,
    /// Uniform-random actions for this many steps at the start (exploration).
    pub start_steps: usize,
    /// Environment steps collected before the first gradient step.
    pub update_after: usize,
    /// Environment steps between updates (then as many gradient steps).
    pub update_every: usize,
    /// Std of the Gaussian exploration noise added to actions (training only).
    pub act_noise: f64,
    /// Deterministic test episodes at the end of each epoch.
    pub num_test_episodes: usize,
    /// Test episode j of every epoch starts from reset(seed + j) for this seed (null: unfixed).
    ///
    /// The same start states every epoch (as `benches/reference/spinup_torch.py --test_start_seed`).
    /// `None` (the default): the test environment is seeded once with `seed + 10000` and continues.
    pub test_start_seed: Option<u64>,
    /// Maximum length of an episode (0: no limit beyond the environment's own).
    pub max_ep_len: usize,
    /// Save the model every this many epochs (and after the last).
    pub save_freq: usize,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        DdpgConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![256, 256],
                activation: Activation::Relu,
            },
            seed: 0,
            steps_per_epoch: 4000,
            epochs: 100,
            replay_size: 1_000_000,
            gamma: 0.99,
            polyak: 0.995,
            pi_lr: 1e-3,
            q_lr: 1e-3,
            batch_size: 100,
            start_steps: 10000,
            update_after: 1000,
            update_every: 50,
            act_noise: 0.1,
            num_test_episodes: 10,
            test_start_seed: None,
            max_ep_len: 1000,
            save_freq: 1,
        }
    }
}

impl DdpgConfig {
    /// Values the algorithm cannot run with, as one message.
    pub fn validate(&self) -> Result<()> {
        let c = self;
        let counts = [
            ("steps_per_epoch", c.steps_per_epoch),
            ("replay_size", c.replay_size),
            ("batch_size", c.batch_size),
            ("update_every", c.update_every),
        ];
        check_off_policy("ddpg", &counts, c.polyak)
    }
}

/// DDPG's exercise hooks, used only by the graders (none by default).
#[derive(Clone, Copy, Default)]
pub struct DdpgHooks<'a> {
    /// Builds the actor-critic (and its target) instead of [`DdpgActorCritic::build`]
    /// (exercise 2.2).
    pub actor_critic: Option<&'a DdpgAcFn>,
}

/// Q-values seen by one Q loss evaluation, for the `QVals` statistics.
pub struct QInfo {
    pub q_vals: Vec<f32>,
}

/// DDPG's Q loss, mean (Q(s,a) - y)^2 with y = r + gamma (1 - d) Q_targ(s', pi_targ(s')).
///
/// The arithmetic broadcasts like PyTorch's (shapes aligned from the right). Gradients flow into
/// `ac`'s Q-function only: the backup is detached.
pub fn compute_loss_q(
    ac: &dyn DdpgModel,
    ac_targ: &dyn DdpgModel,
    data: &Batch,
    cfg: &DdpgConfig,
) -> Result<(Tensor, QInfo)> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);

    let q = ac.q(o, a)?;

    // Bellman backup for the Q function.
    let q_pi_targ = ac_targ.q(o2, &ac_targ.pi(o2)?)?;
    let not_done = d.affine(-1.0, 1.0)?;
    let backup = r
        .broadcast_add(&(not_done * cfg.gamma)?.broadcast_mul(&q_pi_targ)?)?
        .detach();

    // MSE loss against the Bellman backup.
    let loss_q = q.broadcast_sub(&backup)?.sqr()?.mean_all()?;

    let info = QInfo {
        q_vals: q.flatten_all()?.to_vec1::<f32>()?,
    };
    Ok((loss_q, info))
}

/// DDPG's policy loss, -mean Q(s, pi(s)), with Q frozen (its parameters held constant).
pub fn compute_loss_pi(ac: &dyn DdpgModel, data: &Batch) -> Result<Tensor> {
    let o = &data.obs;
    let q_pi = ac.q_frozen(o, &ac.pi(o)?)?;
    Ok(q_pi.mean_all()?.neg()?)
}

/// DDPG, possibly resuming from a checkpoint (`exec.resume`); it runs on one worker. `hooks`
/// are the exercise hooks (none outside the graders).
pub fn ddpg(
    env_fn: &EnvFn,
    cfg: &DdpgConfig,
    opts: RunOptions,
    exec: &Exec,
    hooks: &DdpgHooks,
) -> Result<RunSummary> {
    let config = serde_json::to_value(cfg)?;
    let ac_fn = hooks.actor_critic.unwrap_or(&DdpgActorCritic::build);
    launch("ddpg", &config, env_fn, opts, exec, |w, opts| {
        ddpg_worker(env_fn, cfg, opts, ac_fn, w)
    })
}

fn ddpg_worker(
    env_fn: &EnvFn,
    cfg: &DdpgConfig,
    mut opts: RunOptions,
    ac_fn: &DdpgAcFn,
    w: Worker,
) -> Result<RunSummary> {
    cfg.validate()?;
    if w.comm.size() > 1 {
        bail!("ddpg is off-policy and runs in one process, as in Spinning Up");
    }

    // Logger (a resumed run continues its progress.txt).
    let mut logger = opts.logger_for(w.resume)?;
    logger.save_config(&serde_json::to_value(cfg)?)?;

    // Random seeds (and speed: one thread, subnormal floats flushed to zero).
    nn::single_threaded();
    let _flush = nn::flush_denormals();
    let mut rng = nn::seeded_rng(cfg.seed);

    // Environment: one for training, one for testing.
    let mut env = env_fn()?;
    let mut test_env = env_fn()?;
    let obs_space = env.observation_space().clone();
    let act_space = env.action_space().clone();
    let obs_dim = check_obs_space(&obs_space, "ddpg")?;
    let (act_dim, act_limit) = action_bounds(&act_space, "ddpg")?;

    // Actor-critic, and target networks starting as exact copies (never given gradients).
    let ac = ac_fn(&obs_space, &act_space, &cfg.ac_kwargs, &mut rng)?;
    let ac_targ = ac_fn(&obs_space, &act_space, &cfg.ac_kwargs, &mut rng)?;
    let (ac_params, targ_params) = (all_params(ac.as_ref()), all_params(ac_targ.as_ref()));
    if ac_params.names() != targ_params.names() || ac_params.numel() != targ_params.numel() {
        bail!("ddpg: the actor-critic builder made two networks with different parameters; it must build the same layout every time");
    }
    targ_params.copy_from(&ac_params)?;
    if logger.verbose {
        println!(
            "\nNumber of parameters: \t pi: {}, \t q: {}\n",
            ac.pi_params().numel(),
            ac.q_params().numel()
        );
    }

    // Experience buffer.
    let replay_buffer = ReplayBuffer::new(obs_dim, act_dim, cfg.replay_size);

    // Optimizers.
    let pi_optimizer = Adam::new(ac.pi_params(), cfg.pi_lr);
    let q_optimizer = Adam::new(ac.q_params(), cfg.q_lr);

    // Saving.
    let info = ModelInfo {
        algo: "ddpg".into(),
        env: env.id().to_string(),
        observation_space: obs_space.clone(),
        action_space: act_space.clone(),
        ac_kwargs: cfg.ac_kwargs.clone(),
        epoch: 0,
    };

    // Resuming: networks, optimizers, replay buffer and generator as the checkpoint left them.
    let mut st = OffPolicyState {
        ac: ac_params.clone(),
        ac_targ: targ_params.clone(),
        pi_optimizer,
        q_optimizer,
        replay_buffer,
        rng,
    };
    let (start_epoch, elapsed_before) = st.resume(w.resume)?;
    let config = serde_json::to_value(cfg)?;
    let saver = Saver::new("ddpg", w.env_name(env.as_ref()), 1, cfg.epochs, config);

    // One gradient step for Q, one for pi, then the target update.
    let update = |data: &Batch,
                  pi_opt: &mut Adam,
                  q_opt: &mut Adam,
                  logger: &mut EpochLogger|
     -> Result<()> {
        // First run one gradient descent step for Q.
        let (loss_q, q_info) = compute_loss_q(ac.as_ref(), ac_targ.as_ref(), data, cfg)?;
        let grads = loss_q.backward()?;
        q_opt.step(ac.q_params(), &ac.q_params().flat_grad(&grads)?)?;

        // Then one step for pi, with the Q-network frozen.
        let loss_pi = compute_loss_pi(ac.as_ref(), data)?;
        let grads = loss_pi.backward()?;
        pi_opt.step(ac.pi_params(), &ac.pi_params().flat_grad(&grads)?)?;

        logger.store("LossQ", &[loss_q.to_scalar::<f32>()? as f64]);
        logger.store(
            "QVals",
            &q_info.q_vals.iter().map(|&q| q as f64).collect::<Vec<_>>(),
        );
        logger.store("LossPi", &[loss_pi.to_scalar::<f32>()? as f64]);

        // Finally, update the target networks by polyak averaging.
        targ_params.polyak_from(&ac_params, cfg.polyak)?;
        Ok(())
    };

    // Run the deterministic policy (no noise) on the test environment.
    seed_test_env(test_env.as_mut(), cfg.seed, cfg.test_start_seed)?;

    // Main loop: collect experience in env and update/log each epoch.
    let total_steps = cfg.steps_per_epoch * cfg.epochs;
    let start_time = Instant::now();
    // A resumed run starts a new episode (the interrupted one's steps are in the buffer).
    let mut o = env.reset(Some(cfg.seed.wrapping_add(start_epoch as u64)))?;
    if start_epoch == 0 {
        saver.save(logger.output_dir(), 0, 0.0, &mut st)?;
    }
    let (mut ep_ret, mut ep_len) = (0f64, 0usize);
    let mut bar = ProgressBar::new(cfg.steps_per_epoch, logger.verbose);
    for t in start_epoch * cfg.steps_per_epoch..total_steps {
        // Uniform-random actions for the first start_steps steps, for better exploration;
        // afterwards the learned policy plus Gaussian noise, clipped to the action limits.
        let a = if t >= cfg.start_steps {
            let mut a = act(ac.as_ref(), &o)?;
            for ai in a.iter_mut() {
                let eps: f64 = StandardNormal.sample(&mut st.rng);
                *ai = (*ai as f64 + cfg.act_noise * eps).clamp(-act_limit, act_limit) as f32;
            }
            a
        } else {
            random_action(&act_space, &mut st.rng)
        };

        // Step the env.
        let s = env.step(&Action::Continuous(a.clone()))?;
        ep_ret += s.reward;
        ep_len += 1;

        // Store d = terminated only: a time limit (Gymnasium's `truncated`, or max_ep_len) is an
        // artificial end, and the state after it still has value.
        st.replay_buffer
            .store(&o, &a, s.reward as f32, &s.obs, s.terminated);

        // Super critical, easy to overlook step: make sure to update the most recent observation!
        o = s.obs;

        // End of trajectory handling.
        if s.terminated || s.truncated || ep_len == cfg.max_ep_len {
            logger.store("EpRet", &[ep_ret]);
            logger.store("EpLen", &[ep_len as f64]);
            o = env.reset(None)?;
            ep_ret = 0.0;
            ep_len = 0;
        }

        // Update handling: as many gradient steps as env steps since the last round.
        if t >= cfg.update_after && t.is_multiple_of(cfg.update_every) {
            for _ in 0..cfg.update_every {
                let batch = st.replay_buffer.sample_batch(cfg.batch_size, &mut st.rng)?;
                update(
                    &batch,
                    &mut st.pi_optimizer,
                    &mut st.q_optimizer,
                    &mut logger,
                )?;
            }
        }
        bar.set(
            t % cfg.steps_per_epoch + 1,
            &format!("epoch {}", t / cfg.steps_per_epoch + 1),
        );

        // End of epoch handling.
        if (t + 1).is_multiple_of(cfg.steps_per_epoch) {
            let epoch = (t + 1) / cfg.steps_per_epoch;

            // Save the model.
            if epoch.is_multiple_of(cfg.save_freq.max(1)) || epoch == cfg.epochs {
                save_model(
                    &logger,
                    &ac_params,
                    &ModelInfo {
                        epoch,
                        ..info.clone()
                    },
                    None,
                )?;
            }

            // Test the performance of the deterministic version of the agent.
            let pi = |o: &[f32]| Ok(Action::Continuous(act(ac.as_ref(), o)?));
            test_agent(
                test_env.as_mut(),
                &mut logger,
                cfg.num_test_episodes,
                cfg.max_ep_len,
                cfg.test_start_seed,
                None,
                pi,
            )?;

            // Log info about the epoch.
            logger.log_value("Epoch", epoch as f64);
            logger.log_tabular("EpRet", true, false);
            logger.log_tabular("TestEpRet", true, false);
            logger.log_tabular("EpLen", false, true);
            logger.log_tabular("TestEpLen", false, true);
            logger.log_value("TotalEnvInteracts", (t + 1) as f64);
            logger.log_tabular("QVals", true, false);
            logger.log_tabular("LossPi", false, true);
            logger.log_tabular("LossQ", false, true);
            let elapsed = elapsed_before + start_time.elapsed().as_secs_f64();
            logger.log_value("Time", elapsed);
            logger.dump_tabular()?;

            // Save a checkpoint to resume from, after the epoch's row is in progress.txt.
            saver.save(logger.output_dir(), epoch, elapsed, &mut st)?;
            if opts.stop_requested() {
                break;
            }
            bar = ProgressBar::new(cfg.steps_per_epoch, logger.verbose);
        }
    }
    Ok(RunSummary {
        rows: logger.rows.clone(),
    })
}

#[cfg(test)]
#[path = "tests/ddpg.rs"]
mod tests;
