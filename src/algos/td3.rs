//! Twin Delayed DDPG (TD3), Fujimoto et al. 2018.
//!
//! Like DDPG, TD3 learns a deterministic policy mu_theta and a Q-function from a replay buffer,
//! with three tricks against DDPG's overestimated Q-values:
//!
//! 1. Target policy smoothing: the target action gets clipped noise,
//!    $$ a'(s') = \mathrm{clip}\left(\mu_{\theta_{\text{targ}}}(s') + \mathrm{clip}(\epsilon, -c, c), a_{Low}, a_{High}\right), \quad \epsilon \sim \mathcal{N}(0, \sigma) $$
//! 2. Clipped double-Q learning: Q1 and Q2 both regress to the smaller target,
//!    $$ y(r, s', d) = r + \gamma (1 - d) \min_{i=1,2} Q_{\phi_{i,\text{targ}}}(s', a'(s')) $$
//!    $$ L(\phi_i) = \mathbb{E}\left[ (Q_{\phi_i}(s, a) - y(r, s', d))^2 \right] $$
//! 3. Delayed policy updates: once every `policy_delay` Q updates, the policy takes a step of
//!    $$ \max_\theta \mathbb{E}_{s \sim \mathcal{D}} \left[ Q_{\phi_1}(s, \mu_\theta(s)) \right] $$
//!    and the target networks follow by polyak averaging,
//!    theta_targ <- rho theta_targ + (1 - rho) theta.
//!
//! Saved parameters (`rs_save/model.safetensors`): the actor's under `pi.` (its `pi_net`), the
//! Q-functions' under `q1.` and `q2.` (each a `q_net`), as [`Td3ActorCritic::params`] names them.

use std::time::Instant;

use anyhow::{bail, Result};
use candle_core::Tensor;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use super::checkpoint::{RunState, Saver};
use super::core::{check_off_policy, seed_test_env, test_agent};
pub use super::core::{td3_saved_policy as saved_policy, Td3ActorCritic};
pub use super::replay::Batch;
use super::replay::{OffPolicyState, ReplayBuffer};
use super::{action_bounds, random_action};
use super::{
    check_obs_space, launch, save_model, AcKwargs, EnvFn, Exec, ModelInfo, ProgressBar, RunOptions,
    RunSummary, Worker,
};
use crate::env::Action;
use crate::logx::EpochLogger;
use crate::nn::{self, distributions::standard_normal, Activation, Adam};

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Sizes of the actor and the two critics (256, 256 with ReLU).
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
    /// Q-functions' learning rate (Adam).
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
    /// Std sigma of the target policy smoothing noise.
    pub target_noise: f64,
    /// Limit c of the smoothing noise: it is clipped to [-c, c].
    pub noise_clip: f64,
    /// The policy and the targets are updated once every this many Q updates.
    pub policy_delay: usize,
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

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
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
            target_noise: 0.2,
            noise_clip: 0.5,
            policy_delay: 2,
            num_test_episodes: 10,
            test_start_seed: None,
            max_ep_len: 1000,
            save_freq: 1,
        }
    }
}

impl Td3Config {
    /// Values the algorithm cannot run with, as one message.
    pub fn validate(&self) -> Result<()> {
        let c = self;
        let counts = [
            ("steps_per_epoch", c.steps_per_epoch),
            ("replay_size", c.replay_size),
            ("batch_size", c.batch_size),
            ("update_every", c.update_every),
            ("policy_delay", c.policy_delay),
        ];
        check_off_policy("td3", &counts, c.polyak)
    }
}

/// Q-values seen by one Q loss evaluation, for the `Q1Vals` and `Q2Vals` statistics.
pub struct QInfo {
    pub q1_vals: Vec<f32>,
    pub q2_vals: Vec<f32>,
}

/// TD3's Q loss, mean (Q1(s,a) - y)^2 + mean (Q2(s,a) - y)^2, with the target
/// y = r + gamma (1 - d) min_i Q_i,targ(s', a'(s')) and the smoothed target action
/// a'(s') = clip(pi_targ(s') + clip(target_noise * eps, -noise_clip, noise_clip), -act_limit, act_limit).
///
/// `noise` is eps ~ N(0, I) of shape [batch, act_dim], drawn by the caller (so that a test can fix
/// it); it is scaled by `cfg.target_noise` here. Gradients flow into `ac.q1` and `ac.q2` only.
pub fn compute_loss_q(
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    noise: &Tensor,
    cfg: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);

    let q1 = ac.q1.forward(o, a)?;
    let q2 = ac.q2.forward(o, a)?;

    // Bellman backup for the Q functions, held constant (detached) below.
    let backup = {
        let pi_targ = ac_targ.pi.forward(o2)?;

        // Target policy smoothing.
        let act_limit = ac_targ.pi.act_limit;
        let epsilon = (noise * cfg.target_noise)?.clamp(-cfg.noise_clip, cfg.noise_clip)?;
        let a2 = (pi_targ + epsilon)?.clamp(-act_limit, act_limit)?;

        // Target Q-values: clipped double-Q.
        let q1_pi_targ = ac_targ.q1.forward(o2, &a2)?;
        let q2_pi_targ = ac_targ.q2.forward(o2, &a2)?;
        let q_pi_targ = q1_pi_targ.minimum(&q2_pi_targ)?;
        // y = r + gamma (1 - d) q_pi_targ
        let not_done = d.affine(-1.0, 1.0)?;
        (r + (not_done * cfg.gamma)?.mul(&q_pi_targ)?)?.detach()
    };

    // MSE loss against the Bellman backup.
    let loss_q1 = (&q1 - &backup)?.sqr()?.mean_all()?;
    let loss_q2 = (&q2 - &backup)?.sqr()?.mean_all()?;
    let loss_q = (loss_q1 + loss_q2)?;

    let info = QInfo {
        q1_vals: q1.flatten_all()?.to_vec1::<f32>()?,
        q2_vals: q2.flatten_all()?.to_vec1::<f32>()?,
    };
    Ok((loss_q, info))
}

/// TD3's policy loss, -mean Q1(s, pi(s)). Q1 is frozen (its parameters held constant): only the
/// policy gets gradients.
pub fn compute_loss_pi(ac: &Td3ActorCritic, data: &Batch) -> Result<Tensor> {
    let o = &data.obs;
    let q1_pi = ac.q1.forward_frozen(o, &ac.pi.forward(o)?)?;
    Ok(q1_pi.mean_all()?.neg()?)
}

/// TD3's update (Spinning Up's `update(data, timer)`): one Adam step on Q1 and Q2, and when
/// `timer` is a multiple of `policy_delay` one step on the policy (the Q-networks frozen) and
/// the polyak update of the targets. `noise` is the smoothing noise eps ~ N(0, I) of
/// [`compute_loss_q`]. Stores LossQ, Q1Vals, Q2Vals (and LossPi) in `logger`.
#[allow(clippy::too_many_arguments)]
pub fn update(
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    noise: &Tensor,
    timer: usize,
    cfg: &Td3Config,
    losses: Td3Losses,
    (pi_optimizer, q_optimizer): (&mut Adam, &mut Adam),
    logger: &mut EpochLogger,
) -> Result<()> {
    // First run one gradient descent step for Q1 and Q2.
    let (loss_q, q_info) = (losses.loss_q)(ac, ac_targ, data, noise, cfg)?;
    let grads = loss_q.backward()?;
    let q_params = ac.q_params();
    q_optimizer.step(q_params, &q_params.flat_grad(&grads)?)?;
    logger.store("LossQ", &[loss_q.to_scalar::<f32>()? as f64]);
    logger.store(
        "Q1Vals",
        &q_info.q1_vals.iter().map(|&q| q as f64).collect::<Vec<_>>(),
    );
    logger.store(
        "Q2Vals",
        &q_info.q2_vals.iter().map(|&q| q as f64).collect::<Vec<_>>(),
    );

    // Possibly update pi and the target networks.
    if timer.is_multiple_of(cfg.policy_delay) {
        // The Q-networks are frozen during this step (no gradients are computed for them).
        let loss_pi = (losses.loss_pi)(ac, data)?;
        let grads = loss_pi.backward()?;
        pi_optimizer.step(&ac.pi.params, &ac.pi.params.flat_grad(&grads)?)?;
        logger.store("LossPi", &[loss_pi.to_scalar::<f32>()? as f64]);

        // Finally, update the target networks by polyak averaging.
        ac_targ.params().polyak_from(ac.params(), cfg.polyak)?;
    }
    Ok(())
}

/// TD3, possibly resuming from a checkpoint (`exec.resume`); it runs on one worker. `hooks`
/// are the exercise hooks (none outside the graders).
pub fn td3(
    env_fn: &EnvFn,
    cfg: &Td3Config,
    opts: RunOptions,
    exec: &Exec,
    hooks: &Td3Hooks,
) -> Result<RunSummary> {
    let config = serde_json::to_value(cfg)?;
    let losses = Td3Losses {
        loss_q: hooks.loss_q.unwrap_or(compute_loss_q),
        loss_pi: hooks.loss_pi.unwrap_or(compute_loss_pi),
    };
    launch("td3", &config, env_fn, opts, exec, |w, opts| {
        td3_worker(env_fn, cfg, opts, w, losses)
    })
}

/// TD3's exercise hooks, used only by the graders (exercise 1.3): the loss functions to use
/// instead of [`compute_loss_q`] and [`compute_loss_pi`] (none by default).
#[derive(Clone, Copy, Default)]
pub struct Td3Hooks {
    pub loss_q: Option<LossQFn>,
    pub loss_pi: Option<LossPiFn>,
}

/// The two loss functions TD3 minimises, with the signatures of [`compute_loss_q`] and
/// [`compute_loss_pi`]; exercise 1.3 runs TD3 with a learner's.
#[derive(Clone, Copy)]
pub struct Td3Losses {
    pub loss_q: LossQFn,
    pub loss_pi: LossPiFn,
}

/// The signature of [`compute_loss_q`]: (ac, ac_targ, batch, noise, cfg) -> (loss_q, info).
pub type LossQFn =
    fn(&Td3ActorCritic, &Td3ActorCritic, &Batch, &Tensor, &Td3Config) -> Result<(Tensor, QInfo)>;

/// The signature of [`compute_loss_pi`]: (ac, batch) -> loss_pi.
pub type LossPiFn = fn(&Td3ActorCritic, &Batch) -> Result<Tensor>;

impl Default for Td3Losses {
    fn default() -> Self {
        Td3Losses {
            loss_q: compute_loss_q,
            loss_pi: compute_loss_pi,
        }
    }
}

fn td3_worker(
    env_fn: &EnvFn,
    cfg: &Td3Config,
    mut opts: RunOptions,
    w: Worker,
    losses: Td3Losses,
) -> Result<RunSummary> {
    cfg.validate()?;
    if w.comm.size() > 1 {
        bail!("td3 is off-policy and runs in one process, as in Spinning Up");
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
    let obs_dim = check_obs_space(&obs_space, "td3")?;
    let (act_dim, act_limit) = action_bounds(&act_space, "td3")?;

    // Actor-critic, and target networks starting as exact copies (never given gradients).
    let ac = Td3ActorCritic::new(obs_dim, act_dim, act_limit, &cfg.ac_kwargs, &mut rng)?;
    let ac_targ = Td3ActorCritic::new(obs_dim, act_dim, act_limit, &cfg.ac_kwargs, &mut rng)?;
    let (ac_params, targ_params) = (ac.params(), ac_targ.params());
    targ_params.copy_from(ac_params)?;
    // One list for both Q-networks' parameters.
    let q_params = ac.q_params();
    if logger.verbose {
        println!(
            "\nNumber of parameters: \t pi: {}, \t q1: {}, \t q2: {}\n",
            ac.pi.params.numel(),
            ac.q1.params.numel(),
            ac.q2.params.numel()
        );
    }

    // Experience buffer.
    let replay_buffer = ReplayBuffer::new(obs_dim, act_dim, cfg.replay_size);

    // Optimizers.
    let pi_optimizer = Adam::new(&ac.pi.params, cfg.pi_lr);
    let q_optimizer = Adam::new(q_params, cfg.q_lr);

    // Saving.
    let info = ModelInfo {
        algo: "td3".into(),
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
    let saver = Saver::new("td3", w.env_name(env.as_ref()), 1, cfg.epochs, config);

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
            let mut a = ac.act(&o)?;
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
            for j in 0..cfg.update_every {
                let batch = st.replay_buffer.sample_batch(cfg.batch_size, &mut st.rng)?;
                let noise = standard_normal(batch.act.dims(), &mut st.rng)?;
                update(
                    &ac,
                    &ac_targ,
                    &batch,
                    &noise,
                    j,
                    cfg,
                    losses,
                    (&mut st.pi_optimizer, &mut st.q_optimizer),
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
                    ac_params,
                    &ModelInfo {
                        epoch,
                        ..info.clone()
                    },
                    None,
                )?;
            }

            // Test the performance of the deterministic version of the agent.
            let act = |o: &[f32]| Ok(Action::Continuous(ac.act(o)?));
            test_agent(
                test_env.as_mut(),
                &mut logger,
                cfg.num_test_episodes,
                cfg.max_ep_len,
                cfg.test_start_seed,
                None,
                act,
            )?;

            // Log info about the epoch.
            logger.log_value("Epoch", epoch as f64);
            logger.log_tabular("EpRet", true, false);
            logger.log_tabular("TestEpRet", true, false);
            logger.log_tabular("EpLen", false, true);
            logger.log_tabular("TestEpLen", false, true);
            logger.log_value("TotalEnvInteracts", (t + 1) as f64);
            logger.log_tabular("Q1Vals", true, false);
            logger.log_tabular("Q2Vals", true, false);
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
#[path = "tests/td3.rs"]
mod tests;
