//! Soft Actor-Critic (SAC), Haarnoja et al. 2018.
//!
//! SAC trains a stochastic policy for the entropy-regularised return. Two Q-functions regress to
//! one target that uses the smaller target Q-value and an entropy bonus, with the next action
//! drawn fresh from the *current* policy:
//!
//! $$ y(r, s', d) = r + \gamma (1 - d) \left( \min_{j=1,2} Q_{\phi_{\text{targ},j}}(s', \tilde{a}') - \alpha \log \pi_\theta(\tilde{a}'|s') \right), \quad \tilde{a}' \sim \pi_\theta(\cdot|s') $$
//! $$ L(\phi_i) = \mathbb{E}\left[ (Q_{\phi_i}(s, a) - y(r, s', d))^2 \right] $$
//!
//! The policy is a tanh-squashed Gaussian, sampled with the reparameterisation trick
//! a~_theta(s, xi) = act_limit tanh(mu_theta(s) + sigma_theta(s) xi), xi ~ N(0, I), and maximises
//!
//! $$ \mathbb{E}_{s \sim \mathcal{D}, \xi \sim \mathcal{N}} \left[ \min_{j=1,2} Q_{\phi_j}(s, \tilde{a}_\theta(s, \xi)) - \alpha \log \pi_\theta(\tilde{a}_\theta(s, \xi)|s) \right]. $$
//!
//! Target Q-networks follow by polyak averaging. Tests use the mean action act_limit tanh(mu).
//!
//! Beyond Spinning Up (which keeps alpha fixed): with `alpha = "auto"`, alpha is learned as
//! exp(log_alpha) by minimising -mean(log_alpha (log pi(a|s) + target_entropy)), with
//! target_entropy = -act_dim, at the same learning rate.
//!
//! Saved parameters (`rs_save/model.safetensors`): the actor's under `pi.` (its body `net` and
//! the heads `mu_layer`, `log_std_layer`), the Q-functions' under `q1.` and `q2.` (each a
//! `q_net`), as [`SacActorCritic::params`] names them.

use std::time::Instant;

use anyhow::{bail, Result};
use candle_core::{Tensor, Var};
use serde::{Deserialize, Serialize};

use super::checkpoint::{RunState, Saved, Saver};
use super::core::{check_off_policy, seed_test_env, test_agent};
pub use super::core::{sac_saved_policy as saved_policy, SacActorCritic};
pub use super::replay::Batch;
use super::replay::ReplayBuffer;
use super::{action_bounds, random_action};
use super::{
    check_obs_space, launch, save_model, AcKwargs, EnvFn, Exec, ModelInfo, ProgressBar, RunOptions,
    RunSummary, Worker,
};
use crate::env::Action;
use crate::logx::EpochLogger;
use crate::nn::{self, distributions::standard_normal, Activation, Adam, ParamSet};

/// The entropy coefficient: a fixed number (Spinning Up) or `auto` (learned).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "AlphaRepr", into = "AlphaRepr")]
pub enum Alpha {
    Fixed(f64),
    /// Learned to keep the policy's entropy near -act_dim.
    Auto,
}

impl std::str::FromStr for Alpha {
    type Err = String;
    fn from_str(s: &str) -> Result<Alpha, String> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Alpha::Auto);
        }
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Alpha::Fixed(x)),
            _ => Err(format!(
                "alpha must be a number (e.g. 0.2) or \"auto\", got '{s}'"
            )),
        }
    }
}

impl std::fmt::Display for Alpha {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Alpha::Fixed(x) => write!(f, "{x}"),
            Alpha::Auto => f.write_str("auto"),
        }
    }
}

/// How `alpha` is written in config files: a number or the string "auto".
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum AlphaRepr {
    Number(f64),
    Text(String),
}

impl TryFrom<AlphaRepr> for Alpha {
    type Error = String;
    fn try_from(r: AlphaRepr) -> Result<Alpha, String> {
        match r {
            AlphaRepr::Number(x) if x.is_finite() => Ok(Alpha::Fixed(x)),
            AlphaRepr::Number(x) => Err(format!("alpha must be finite, got {x}")),
            AlphaRepr::Text(s) => s.parse(),
        }
    }
}

impl From<Alpha> for AlphaRepr {
    fn from(a: Alpha) -> AlphaRepr {
        match a {
            Alpha::Fixed(x) => AlphaRepr::Number(x),
            Alpha::Auto => AlphaRepr::Text("auto".into()),
        }
    }
}

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SacConfig {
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
    /// Learning rate (Adam) of the policy, the Q-functions and log_alpha.
    pub lr: f64,
    /// Entropy coefficient; 'auto' learns it towards entropy -dim(A) (beyond Spinning Up).
    ///
    /// A number (default 0.2) keeps it fixed, as Spinning Up does; `auto` learns it:
    /// alpha = exp(log_alpha), starting at 1, minimises
    /// -mean(log_alpha * (log pi(a|s) + target_entropy)) with target_entropy = -act_dim, at
    /// the learning rate `lr`.
    pub alpha: Alpha,
    /// Minibatch size: transitions sampled from the replay buffer per update.
    pub batch_size: usize,
    /// Uniform-random actions for this many steps at the start (exploration).
    pub start_steps: usize,
    /// Environment steps collected before the first gradient step.
    pub update_after: usize,
    /// Environment steps between updates (then as many gradient steps).
    pub update_every: usize,
    /// Test episodes of the mean action at the end of each epoch.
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

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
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
            lr: 1e-3,
            alpha: Alpha::Fixed(0.2),
            batch_size: 100,
            start_steps: 10000,
            update_after: 1000,
            update_every: 50,
            num_test_episodes: 10,
            test_start_seed: None,
            max_ep_len: 1000,
            save_freq: 1,
        }
    }
}

impl SacConfig {
    /// Values the algorithm cannot run with, as one message.
    pub fn validate(&self) -> Result<()> {
        let c = self;
        let counts = [
            ("steps_per_epoch", c.steps_per_epoch),
            ("replay_size", c.replay_size),
            ("batch_size", c.batch_size),
            ("update_every", c.update_every),
        ];
        check_off_policy("sac", &counts, c.polyak)
    }
}

/// Q-values seen by one Q loss evaluation, for the `Q1Vals` and `Q2Vals` statistics.
pub struct QInfo {
    pub q1_vals: Vec<f32>,
    pub q2_vals: Vec<f32>,
}

/// What one policy loss evaluation saw.
pub struct PiInfo {
    /// log pi(a~|s) of the reparameterised actions, detached, shape [batch].
    pub logp_pi: Tensor,
}

/// SAC's Q loss, mean (Q1(s,a) - y)^2 + mean (Q2(s,a) - y)^2, with the entropy-regularised target
/// y = r + gamma (1 - d) (min_j Q_j,targ(s', a~') - alpha log pi(a~'|s')), a~' ~ pi(.|s') from the
/// *current* policy.
///
/// `noise` is xi ~ N(0, I) of shape [batch, act_dim] for sampling a~' (drawn by the caller so that
/// a test can fix it). Gradients flow into `ac.q1` and `ac.q2` only; only `ac_targ`'s Q-functions
/// are used.
pub fn compute_loss_q(
    ac: &SacActorCritic,
    ac_targ: &SacActorCritic,
    data: &Batch,
    noise: &Tensor,
    alpha: f64,
    cfg: &SacConfig,
) -> Result<(Tensor, QInfo)> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);

    let q1 = ac.q1.forward(o, a)?;
    let q2 = ac.q2.forward(o, a)?;

    // Bellman backup for the Q functions, held constant (detached) below.
    let backup = {
        // Target actions come from the *current* policy.
        let (a2, logp_a2) = ac.pi.distribution(o2)?.rsample_with_noise(noise)?;

        // Target Q-values: clipped double-Q.
        let q1_pi_targ = ac_targ.q1.forward(o2, &a2)?;
        let q2_pi_targ = ac_targ.q2.forward(o2, &a2)?;
        let q_pi_targ = q1_pi_targ.minimum(&q2_pi_targ)?;
        // y = r + gamma (1 - d) (q_pi_targ - alpha logp_a2)
        let not_done = d.affine(-1.0, 1.0)?;
        let soft_q = (q_pi_targ - (logp_a2 * alpha)?)?;
        (r + (not_done * cfg.gamma)?.mul(&soft_q)?)?.detach()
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

/// SAC's policy loss, mean(alpha log pi(a~|s) - min_j Q_j(s, a~)), a~ = act_limit tanh(mu + sigma xi)
/// reparameterised with `noise` = xi ~ N(0, I) of shape [batch, act_dim]. Q1 and Q2 are frozen (their
/// parameters held constant): only the policy gets gradients.
pub fn compute_loss_pi(
    ac: &SacActorCritic,
    data: &Batch,
    noise: &Tensor,
    alpha: f64,
) -> Result<(Tensor, PiInfo)> {
    let o = &data.obs;
    let (pi, logp_pi) = ac.pi.distribution(o)?.rsample_with_noise(noise)?;
    let q1_pi = ac.q1.forward_frozen(o, &pi)?;
    let q2_pi = ac.q2.forward_frozen(o, &pi)?;
    let q_pi = q1_pi.minimum(&q2_pi)?;

    // Entropy-regularised policy loss.
    let loss_pi = ((&logp_pi * alpha)? - q_pi)?.mean_all()?;
    Ok((
        loss_pi,
        PiInfo {
            logp_pi: logp_pi.detach(),
        },
    ))
}

/// The loss for a learned alpha: -mean(log_alpha (log pi(a~|s) + target_entropy)), with log pi
/// held constant. Its gradient is -mean(log pi + target_entropy): alpha grows while the policy's
/// entropy is below the target, and shrinks while above.
pub fn compute_loss_alpha(
    log_alpha: &Var,
    logp_pi: &Tensor,
    target_entropy: f64,
) -> Result<Tensor> {
    let slack = (logp_pi.detach() + target_entropy)?;
    Ok(slack
        .broadcast_mul(log_alpha.as_tensor())?
        .mean_all()?
        .neg()?)
}

/// What a checkpoint of SAC keeps: the networks and their targets, log alpha, the three
/// optimizers, the replay buffer and the random generator.
struct SacState {
    ac: ParamSet,
    ac_targ: ParamSet,
    log_alpha: ParamSet,
    pi_optimizer: Adam,
    q_optimizer: Adam,
    alpha_optimizer: Adam,
    replay_buffer: ReplayBuffer,
    rng: nn::SeededRng,
}

impl RunState for SacState {
    fn parts(&mut self) -> Vec<(&'static str, &mut dyn Saved)> {
        vec![
            ("ac", &mut self.ac),
            ("ac_targ", &mut self.ac_targ),
            ("log_alpha", &mut self.log_alpha),
            ("pi_optimizer", &mut self.pi_optimizer),
            ("q_optimizer", &mut self.q_optimizer),
            ("alpha_optimizer", &mut self.alpha_optimizer),
            ("replay", &mut self.replay_buffer),
            ("rng", &mut self.rng),
        ]
    }
}

/// SAC, possibly resuming from a checkpoint (`exec.resume`); it runs on one worker.
pub fn sac(env_fn: &EnvFn, cfg: &SacConfig, opts: RunOptions, exec: &Exec) -> Result<RunSummary> {
    let config = serde_json::to_value(cfg)?;
    launch("sac", &config, env_fn, opts, exec, |w, opts| {
        sac_worker(env_fn, cfg, opts, w)
    })
}

fn sac_worker(
    env_fn: &EnvFn,
    cfg: &SacConfig,
    mut opts: RunOptions,
    w: Worker,
) -> Result<RunSummary> {
    cfg.validate()?;
    if w.comm.size() > 1 {
        bail!("sac is off-policy and runs in one process, as in Spinning Up");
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
    let obs_dim = check_obs_space(&obs_space, "sac")?;
    let (act_dim, act_limit) = action_bounds(&act_space, "sac")?;

    // Actor-critic, and target networks starting as exact copies (never given gradients).
    // Only the target Q-functions are used and updated: SAC's next actions come from the
    // current policy.
    let ac = SacActorCritic::new(obs_dim, act_dim, act_limit, &cfg.ac_kwargs, &mut rng)?;
    let ac_targ = SacActorCritic::new(obs_dim, act_dim, act_limit, &cfg.ac_kwargs, &mut rng)?;
    ac_targ.params().copy_from(&ac.params())?;
    // One list for both Q-networks' parameters, and its target counterpart.
    let (q_params, q_targ_params) = (ac.q_params(), ac_targ.q_params());
    if logger.verbose {
        println!(
            "\nNumber of parameters: \t pi: {}, \t q1: {}, \t q2: {}\n",
            ac.pi.params.numel(),
            ac.q1.params.numel(),
            ac.q2.params.numel()
        );
    }

    // The entropy coefficient; with `auto`, log_alpha is a parameter with its own optimizer.
    let mut alpha_params = ParamSet::new();
    let log_alpha = alpha_params.add("log_alpha", vec![0.0], &[1])?;
    let target_entropy = -(act_dim as f64);

    // Experience buffer.
    let replay_buffer = ReplayBuffer::new(obs_dim, act_dim, cfg.replay_size);

    // Optimizers.
    let pi_optimizer = Adam::new(&ac.pi.params, cfg.lr);
    let q_optimizer = Adam::new(&q_params, cfg.lr);
    let alpha_optimizer = Adam::new(&alpha_params, cfg.lr);

    // Saving.
    let info = ModelInfo {
        algo: "sac".into(),
        env: env.id().to_string(),
        observation_space: obs_space.clone(),
        action_space: act_space.clone(),
        ac_kwargs: cfg.ac_kwargs.clone(),
        epoch: 0,
    };

    // Resuming: networks, optimizers, alpha, replay buffer and generator as the checkpoint left them.
    let (ac_params, targ_params) = (ac.params(), ac_targ.params());
    let mut st = SacState {
        ac: ac_params,
        ac_targ: targ_params,
        log_alpha: alpha_params.clone(),
        pi_optimizer,
        q_optimizer,
        alpha_optimizer,
        replay_buffer,
        rng,
    };
    let (start_epoch, elapsed_before) = st.resume(w.resume)?;
    let config = serde_json::to_value(cfg)?;
    let saver = Saver::new("sac", w.env_name(env.as_ref()), 1, cfg.epochs, config);

    // One gradient step for Q1 and Q2, one for pi (and alpha), then the target update.
    let update = |data: &Batch,
                  pi_opt: &mut Adam,
                  q_opt: &mut Adam,
                  alpha_opt: &mut Adam,
                  logger: &mut EpochLogger,
                  rng: &mut nn::SeededRng|
     -> Result<()> {
        let alpha = match cfg.alpha {
            Alpha::Fixed(a) => a,
            Alpha::Auto => log_alpha.as_tensor().exp()?.to_vec1::<f32>()?[0] as f64,
        };

        // First run one gradient descent step for Q1 and Q2.
        let noise = standard_normal(data.act.dims(), rng)?;
        let (loss_q, q_info) = compute_loss_q(&ac, &ac_targ, data, &noise, alpha, cfg)?;
        let grads = loss_q.backward()?;
        q_opt.step(&q_params, &q_params.flat_grad(&grads)?)?;
        logger.store("LossQ", &[loss_q.to_scalar::<f32>()? as f64]);
        logger.store(
            "Q1Vals",
            &q_info.q1_vals.iter().map(|&q| q as f64).collect::<Vec<_>>(),
        );
        logger.store(
            "Q2Vals",
            &q_info.q2_vals.iter().map(|&q| q as f64).collect::<Vec<_>>(),
        );

        // Next run one gradient descent step for pi, with the Q-networks frozen.
        let noise = standard_normal(data.act.dims(), rng)?;
        let (loss_pi, pi_info) = compute_loss_pi(&ac, data, &noise, alpha)?;
        let grads = loss_pi.backward()?;
        pi_opt.step(&ac.pi.params, &ac.pi.params.flat_grad(&grads)?)?;
        logger.store("LossPi", &[loss_pi.to_scalar::<f32>()? as f64]);
        let logp_pi = pi_info.logp_pi.to_vec1::<f32>()?;
        logger.store(
            "LogPi",
            &logp_pi.iter().map(|&l| l as f64).collect::<Vec<_>>(),
        );

        // With a learned alpha, one step on log_alpha too.
        if cfg.alpha == Alpha::Auto {
            let loss_alpha = compute_loss_alpha(&log_alpha, &pi_info.logp_pi, target_entropy)?;
            let grads = loss_alpha.backward()?;
            alpha_opt.step(&alpha_params, &alpha_params.flat_grad(&grads)?)?;
            logger.store("Alpha", &[alpha]);
        }

        // Finally, update the target networks by polyak averaging.
        q_targ_params.polyak_from(&q_params, cfg.polyak)?;
        Ok(())
    };

    // Run the mean-action policy on the test environment.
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
        // afterwards samples from the learned policy.
        let a = if t >= cfg.start_steps {
            ac.act(&o, false, &mut st.rng)?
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
                    &mut st.alpha_optimizer,
                    &mut logger,
                    &mut st.rng,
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
                    &ac.params(),
                    &ModelInfo {
                        epoch,
                        ..info.clone()
                    },
                    None,
                )?;
            }

            // Test the performance of the deterministic version of the agent.
            let rng = &mut st.rng;
            let act = |o: &[f32]| Ok(Action::Continuous(ac.act(o, true, rng)?));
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
            logger.log_tabular("LogPi", true, false);
            logger.log_tabular("LossPi", false, true);
            logger.log_tabular("LossQ", false, true);
            if cfg.alpha == Alpha::Auto {
                logger.log_tabular("Alpha", false, true);
            }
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
#[path = "tests/sac.rs"]
mod tests;
