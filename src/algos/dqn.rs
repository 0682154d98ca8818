//! Deep Q-Networks (DQN), Mnih et al. 2013/2015, with the double-DQN target of van Hasselt et
//! al. 2016 as an option.
//!
//! DQN learns an action-value function Q_phi(s, .) (one output per discrete action) from a
//! replay buffer D of transitions (s, a, r, s', d), by regressing Q_phi(s, a) on a Bellman target
//! computed with a second, slowly changing copy of the network, the target network phi_targ:
//!
//! $$ y(r, s', d) = r + \gamma (1 - d) \max_{a'} Q_{\phi_{\text{targ}}}(s', a') $$
//! $$ L(\phi) = \mathbb{E}_{(s,a,r,s',d) \sim \mathcal{D}} \left[ \ell\left(Q_\phi(s, a) - y(r, s', d)\right) \right] $$
//!
//! with l(x) = x^2 (`loss = "mse"`) or Huber's l(x) = x^2 / 2 for |x| <= 1, |x| - 1/2 beyond
//! (`loss = "huber"`, the clipped error of Mnih et al. 2015). The target y is a constant: the
//! gradient flows through the online network's Q_phi(s, a) only.
//!
//! Double DQN (`double = true`) lets the online network choose the next action and the target
//! network value it, which removes most of the max operator's overestimation:
//!
//! $$ y(r, s', d) = r + \gamma (1 - d)\, Q_{\phi_{\text{targ}}}\left(s', \arg\max_{a'} Q_\phi(s', a')\right) $$
//!
//! The target network is a hard copy phi_targ <- phi every `target_update_every` steps, or, with
//! `polyak` > 0, follows after every gradient step as phi_targ <- rho phi_targ + (1 - rho) phi.
//!
//! Actions are epsilon-greedy: uniform with probability epsilon, else argmax_a Q_phi(s, a), with
//! epsilon falling linearly from `epsilon_start` to `epsilon_end` over the first
//! `epsilon_decay_frac` of all steps (and uniform random actions for the first `start_steps`).
//!
//! Saved parameters (`rs_save/model.safetensors`): the Q-network's flat MLP under `q_net`, as
//! [`DqnQNetwork::params`] names it; `test-policy` acts greedily with it.

use std::time::Instant;

use anyhow::{bail, Result};
use candle_core::{Device, Tensor, D};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::checkpoint::Checkpoint;
use super::core::test_agent;
pub use super::replay::Batch;
use super::replay::ReplayBuffer;
use super::{
    check_obs_space, launch, save_model, AcKwargs, EnvFn, Exec, ModelInfo, ProgressBar, RunOptions,
    RunSummary, Worker,
};
use crate::env::{Action, Space};
use crate::logx::EpochLogger;
use crate::nn::{self, Activation, Adam, Mlp, ParamSet};

/// The per-sample loss l applied to the TD error Q(s, a) - y.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum DqnLoss {
    /// Huber (smooth L1) with threshold 1: x^2 / 2 for |x| <= 1, else |x| - 1/2.
    Huber,
    /// Squared error x^2.
    Mse,
}

/// Hyperparameters. The defaults are tuned for CartPole-v1 in 100k steps (25 epochs of 4000,
/// Spinning Up's epoch), starting from CleanRL's DQN settings (q_lr 2.5e-4, replay 10000, batch
/// 128, start 10000, update every 10, hard target copies every 500, epsilon to 0.05 over half
/// the run), which learn too slowly in 100k steps: here q_lr 1e-3 falling linearly to 0, a
/// replay buffer holding the whole run, batch 128, learning from step 1000, an update every 2
/// steps, hard target copies every 500 steps and epsilon to 0.01 over the first 10% (README,
/// Benchmarks: a sweep over 20 seeds per setting).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// Steps of interaction (state-action pairs) per epoch.
    pub steps_per_epoch: usize,
    /// Number of epochs; the run takes steps_per_epoch x epochs env steps.
    pub epochs: usize,
    /// Replay buffer capacity: the most transitions kept.
    pub replay_size: usize,
    /// Discount factor gamma.
    pub gamma: f64,
    /// Q-network learning rate (Adam) when learning starts.
    pub q_lr: f64,
    /// Learning rate at the last step, reached linearly from q_lr (null: q_lr throughout).
    pub q_lr_end: Option<f64>,
    /// Minibatch size: transitions sampled from the replay buffer per gradient step.
    pub batch_size: usize,
    /// Gradient steps taken every update_every environment steps.
    pub gradient_steps: usize,
    /// Uniform-random actions, and no learning, for this many steps.
    pub start_steps: usize,
    /// Environment steps between updates (each of gradient_steps minibatch steps).
    pub update_every: usize,
    /// Steps between hard copies phi_targ <- phi (only when polyak is 0).
    pub target_update_every: usize,
    /// Target: phi_targ <- polyak phi_targ + (1 - polyak) phi per step; 0: hard copies.
    pub polyak: f64,
    /// Exploration rate epsilon at the start of the schedule.
    pub epsilon_start: f64,
    /// Exploration rate epsilon at the end of the schedule, kept after.
    pub epsilon_end: f64,
    /// Fraction of all steps over which epsilon falls linearly.
    pub epsilon_decay_frac: f64,
    /// Loss on the TD error: huber or mse.
    pub loss: DqnLoss,
    /// Double DQN: the online net picks argmax a', the target net values it.
    pub double: bool,
    /// Greedy test episodes at the end of each epoch.
    pub num_test_episodes: usize,
    /// Test episode j of every epoch starts from reset(seed + j) for this seed (null: unfixed).
    ///
    /// The same start states every epoch (as `benches/reference/spinup_torch.py --test_start_seed`).
    /// `None` (the default): episode 0 of epoch k starts from `reset(Some(seed + 10000 + k))`,
    /// the others continue the test environment's stream.
    pub test_start_seed: Option<u64>,
    /// Maximum length of an episode (the environment's own limit may end it sooner).
    pub max_ep_len: usize,
    /// Save the model every this many epochs (and after the last).
    pub save_freq: usize,
    /// Hidden layer sizes and activation of the Q-network.
    pub ac_kwargs: AcKwargs,
    /// Seed of every random generator (several seeds: one run each).
    pub seed: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            steps_per_epoch: 4000,
            epochs: 25,
            replay_size: 100_000,
            gamma: 0.99,
            q_lr: 1e-3,
            q_lr_end: Some(0.0),
            batch_size: 128,
            gradient_steps: 1,
            start_steps: 1000,
            update_every: 2,
            target_update_every: 500,
            polyak: 0.0,
            epsilon_start: 1.0,
            epsilon_end: 0.01,
            epsilon_decay_frac: 0.1,
            loss: DqnLoss::Huber,
            double: false,
            num_test_episodes: 10,
            test_start_seed: None,
            max_ep_len: 1000,
            save_freq: 1,
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![120, 84],
                activation: Activation::Relu,
            },
            seed: 0,
        }
    }
}

impl DqnConfig {
    /// Values the algorithm cannot run with, as one message.
    pub fn validate(&self) -> Result<()> {
        let mut bad = Vec::new();
        for (name, v) in [
            ("steps_per_epoch", self.steps_per_epoch),
            ("replay_size", self.replay_size),
            ("batch_size", self.batch_size),
            ("update_every", self.update_every),
            ("gradient_steps", self.gradient_steps),
            ("target_update_every", self.target_update_every),
            ("max_ep_len", self.max_ep_len),
        ] {
            if v == 0 {
                bad.push(format!("{name} must be at least 1"));
            }
        }
        if !(0.0..1.0).contains(&self.polyak) {
            bad.push(format!(
                "polyak must be at least 0 and below 1 (0: hard target copies), got {}",
                self.polyak
            ));
        }
        for (name, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
            ("epsilon_decay_frac", self.epsilon_decay_frac),
        ] {
            if !(0.0..=1.0).contains(&v) {
                bad.push(format!("{name} must be between 0 and 1, got {v}"));
            }
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            bad.push(format!("gamma must be between 0 and 1, got {}", self.gamma));
        }
        for (name, v) in [("q_lr", Some(self.q_lr)), ("q_lr_end", self.q_lr_end)] {
            let Some(v) = v else { continue };
            if !(v.is_finite() && v >= 0.0) {
                bad.push(format!("{name} must be a number >= 0, got {v}"));
            }
        }
        if !bad.is_empty() {
            bail!("dqn: {}", bad.join("; "));
        }
        Ok(())
    }

    /// The learning rate at step t: linear from q_lr at start_steps to q_lr_end at the last step
    /// (q_lr throughout without q_lr_end).
    pub fn q_lr_at(&self, t: usize) -> f64 {
        let Some(q_lr_end) = self.q_lr_end else {
            return self.q_lr;
        };
        let total = self.steps_per_epoch * self.epochs;
        let span = total.saturating_sub(self.start_steps).max(1) as f64;
        let frac = (t.saturating_sub(self.start_steps) as f64 / span).min(1.0);
        self.q_lr + frac * (q_lr_end - self.q_lr)
    }

    /// epsilon at step t: linear from epsilon_start to epsilon_end over the first
    /// epsilon_decay_frac * total_steps steps, then epsilon_end.
    pub fn epsilon(&self, t: usize) -> f64 {
        let total = (self.steps_per_epoch * self.epochs) as f64;
        let span = self.epsilon_decay_frac * total;
        if span <= 0.0 {
            return self.epsilon_end;
        }
        let frac = (t as f64 / span).min(1.0);
        self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)
    }
}

/// The Q-network: an MLP from an observation to one Q-value per action, Q_phi(s, .).
pub struct DqnQNetwork {
    pub q_net: Mlp,
    params: ParamSet,
}

impl DqnQNetwork {
    /// Q(s, .) = MLP(s), sizes [obs_dim, hidden..., n_acts], no output activation.
    pub fn new(
        obs_dim: usize,
        n_acts: usize,
        ac_kwargs: &AcKwargs,
        rng: &mut dyn rand::RngCore,
    ) -> candle_core::Result<Self> {
        let mut params = ParamSet::new();
        let sizes = [&[obs_dim][..], &ac_kwargs.hidden_sizes, &[n_acts]].concat();
        let q_net = Mlp::new(
            &mut params,
            "q_net",
            &sizes,
            ac_kwargs.activation,
            Activation::Identity,
            rng,
        )?;
        Ok(DqnQNetwork { q_net, params })
    }

    /// The parameters (`q_net`, the saved layout).
    pub fn params(&self) -> &ParamSet {
        &self.params
    }

    /// Q(s, .) for a batch of observations [batch, obs_dim]: shape [batch, n_acts].
    pub fn forward(&self, obs: &Tensor) -> candle_core::Result<Tensor> {
        self.q_net.forward(obs)
    }

    /// Q(s, .) with the parameters held constant (no gradients for them).
    pub fn forward_frozen(&self, obs: &Tensor) -> candle_core::Result<Tensor> {
        self.q_net.forward_frozen(obs)
    }

    /// The greedy action argmax_a Q(s, a) for one observation (ties go to the lowest index).
    pub fn act(&self, obs: &[f32]) -> candle_core::Result<usize> {
        Ok(argmax(&self.q_net.forward_one(obs)?))
    }
}

/// DQN's saved policy for `test-policy`: the greedy action argmax_a Q(s, a).
impl super::SavedPolicy for DqnQNetwork {
    fn act(&self, obs: &[f32], _: bool, _: &mut dyn rand::RngCore) -> Result<Vec<f32>> {
        Ok(vec![DqnQNetwork::act(self, obs)? as f32])
    }
}

/// Rebuilds the Q-network of a saved DQN run (the registry's `saved_policy`).
pub fn saved_policy(
    info: &super::ModelInfo,
    rng: &mut nn::SeededRng,
) -> Result<(ParamSet, Box<dyn super::SavedPolicy>)> {
    let obs_dim = nn::obs_dim(&info.observation_space).map_err(anyhow::Error::msg)?;
    let Space::Discrete(n_acts) = info.action_space else {
        bail!(
            "dqn needs Discrete actions, but model.json gives {}",
            info.action_space
        );
    };
    let q = DqnQNetwork::new(obs_dim, n_acts, &info.ac_kwargs, rng)?;
    Ok((q.params().clone(), Box::new(q)))
}

/// The index of the largest value (the first of equal ones; NaN is never chosen over a number).
pub fn argmax(xs: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in xs.iter().enumerate() {
        if x > xs[best] || xs[best].is_nan() {
            best = i;
        }
    }
    best
}

/// One-hot rows [batch, n_acts] of the action indices in `act` ([batch, 1], stored as floats).
fn one_hot(act: &Tensor, n_acts: usize) -> Result<Tensor> {
    let idx = act.flatten_all()?.to_vec1::<f32>()?;
    let mut m = vec![0f32; idx.len() * n_acts];
    for (row, &a) in idx.iter().enumerate() {
        let a = a as usize;
        if a >= n_acts {
            bail!("dqn: action {a} in the batch, but the network has {n_acts} outputs");
        }
        m[row * n_acts + a] = 1.0;
    }
    Ok(Tensor::from_vec(m, (idx.len(), n_acts), &Device::Cpu)?)
}

/// The Bellman target y(r, s', d) of every transition in `data`, shape [batch], a constant
/// (detached). Plain DQN: r + gamma (1 - d) max_a' Q_targ(s', a'); double DQN: the online
/// network's argmax a' valued by the target network, r + gamma (1 - d) Q_targ(s', a').
pub fn bellman_target(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    gamma: f64,
    double: bool,
) -> Result<Tensor> {
    let q_targ_next = q_targ.forward_frozen(&data.obs2)?;
    let q_next = if double {
        // a* = argmax_a' Q_phi(s', a') from the online network, valued by the target network.
        let a_star = q.forward_frozen(&data.obs2)?.argmax_keepdim(D::Minus1)?;
        q_targ_next.gather(&a_star, D::Minus1)?.squeeze(D::Minus1)?
    } else {
        q_targ_next.max(D::Minus1)?
    };
    // y = r + gamma (1 - d) q_next
    let not_done = data.done.affine(-1.0, 1.0)?;
    Ok((&data.rew + (not_done * gamma)?.mul(&q_next)?)?.detach())
}

/// DQN's loss, mean l(Q(s, a) - y) over the batch, and the Q(s, a) values it saw (for the
/// QVals statistics). The gradient flows through the online network's Q(s, a) only.
pub fn compute_loss_q(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    cfg: &DqnConfig,
) -> Result<(Tensor, Vec<f32>)> {
    let q_all = q.forward(&data.obs)?;
    let n_acts = q_all.dim(D::Minus1)?;
    // Q(s, a): the taken action's column of each row.
    let q_sa = (q_all * one_hot(&data.act, n_acts)?)?.sum(D::Minus1)?;
    let backup = bellman_target(q, q_targ, data, cfg.gamma, cfg.double)?;
    let td = (&q_sa - &backup)?;
    let loss = match cfg.loss {
        DqnLoss::Mse => td.sqr()?.mean_all()?,
        DqnLoss::Huber => {
            // l(x) = c^2 / 2 + (|x| - c) with c = min(|x|, 1).
            let abs = td.abs()?;
            let c = abs.clamp(0f32, 1f32)?;
            ((c.sqr()? * 0.5)? + (abs - &c)?)?.mean_all()?
        }
    };
    Ok((loss, q_sa.to_vec1::<f32>()?))
}

/// The signature of [`compute_loss_q`]: (q, q_targ, batch, cfg) -> (loss, Q(s, a) of the batch).
pub type LossQFn<'f> = dyn Fn(&DqnQNetwork, &DqnQNetwork, &Batch, &DqnConfig) -> Result<(Tensor, Vec<f32>)>
    + Sync
    + 'f;

/// DQN's exercise hooks, used only by the graders (exercise 3.6): the loss to use instead of
/// [`compute_loss_q`] (none by default).
#[derive(Clone, Copy, Default)]
pub struct DqnHooks<'a> {
    pub loss_q: Option<&'a LossQFn<'a>>,
}

/// One gradient step of DQN on `data` with the loss `loss_q` ([`compute_loss_q`] outside the
/// graders), then the polyak update of the target when polyak > 0. Stores LossQ and QVals in
/// `logger`.
pub fn update(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    cfg: &DqnConfig,
    loss_q: &LossQFn<'_>,
    q_optimizer: &mut Adam,
    logger: &mut EpochLogger,
) -> Result<()> {
    let (loss_q, q_vals) = loss_q(q, q_targ, data, cfg)?;
    let grads = loss_q.backward()?;
    q_optimizer.step(q.params(), &q.params().flat_grad(&grads)?)?;
    logger.store("LossQ", &[loss_q.to_scalar::<f32>()? as f64]);
    logger.store(
        "QVals",
        &q_vals.iter().map(|&v| v as f64).collect::<Vec<_>>(),
    );
    if cfg.polyak > 0.0 {
        q_targ.params().polyak_from(q.params(), cfg.polyak)?;
    }
    Ok(())
}

/// The number of discrete actions, or why DQN cannot act in `space`.
fn discrete_actions(space: &Space) -> Result<usize> {
    match space {
        Space::Discrete(n) if *n > 0 => Ok(*n),
        Space::Discrete(_) => bail!("dqn: the action space Discrete(0) has no actions"),
        Space::Box { .. } => bail!(
            "dqn needs a discrete action space (one Q-value per action, e.g. CartPole-v1), but this environment's actions are {space}: \
             for continuous actions use Q-learning's continuous-action relatives ddpg, td3 or sac"
        ),
    }
}

/// DQN with an MLP Q-network; it runs on one worker and may resume from a checkpoint
/// (`exec.resume`). `hooks` are the exercise hooks (none outside the graders).
pub fn dqn(
    env_fn: &EnvFn,
    cfg: &DqnConfig,
    opts: RunOptions,
    exec: &Exec,
    hooks: &DqnHooks,
) -> Result<RunSummary> {
    let loss_q: &LossQFn<'_> = hooks.loss_q.unwrap_or(&compute_loss_q);
    launch(
        "dqn",
        &serde_json::to_value(cfg)?,
        env_fn,
        opts,
        exec,
        |w, opts| dqn_worker(env_fn, cfg, opts, w, loss_q),
    )
}

fn dqn_worker(
    env_fn: &EnvFn,
    cfg: &DqnConfig,
    mut opts: RunOptions,
    w: Worker,
    loss_q: &LossQFn<'_>,
) -> Result<RunSummary> {
    cfg.validate()?;
    if w.comm.size() > 1 {
        bail!("dqn is off-policy and runs in one process");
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
    let n_acts = discrete_actions(&act_space)?;
    let obs_dim = check_obs_space(&obs_space, "dqn")?;

    // Q-network, and the target network starting as an exact copy (never given gradients).
    let q = DqnQNetwork::new(obs_dim, n_acts, &cfg.ac_kwargs, &mut rng)?;
    let q_targ = DqnQNetwork::new(obs_dim, n_acts, &cfg.ac_kwargs, &mut rng)?;
    q_targ.params().copy_from(q.params())?;
    if logger.verbose {
        println!("\nNumber of parameters: \t q: {}\n", q.params().numel());
    }

    // Experience buffer (the action stored as its index, one float).
    let mut replay_buffer = ReplayBuffer::new(obs_dim, 1, cfg.replay_size);

    // Optimizer.
    let mut q_optimizer = Adam::new(q.params(), cfg.q_lr);

    // Saving.
    let info = ModelInfo {
        algo: "dqn".into(),
        env: env.id().to_string(),
        observation_space: obs_space.clone(),
        action_space: act_space.clone(),
        ac_kwargs: cfg.ac_kwargs.clone(),
        epoch: 0,
    };

    // Resuming: networks, optimizer, replay buffer and generator as the checkpoint left them.
    let (mut start_epoch, mut elapsed_before) = (0, 0.0);
    if let Some(ck) = w.resume {
        ck.load_params("q", q.params())?;
        ck.load_params("q_targ", q_targ.params())?;
        q_optimizer = ck.adam("q_optimizer")?;
        replay_buffer.restore(ck)?;
        rng = ck.rng("rng")?;
        (start_epoch, elapsed_before) = (ck.info.epochs_done, ck.info.elapsed);
    }
    let env_name = w.env_name(env.as_ref()).to_string();
    let checkpoint = |epochs_done: usize,
                      elapsed: f64,
                      q_opt: &Adam,
                      buf: &ReplayBuffer,
                      rng: &nn::SeededRng|
     -> Result<Checkpoint> {
        let mut ck = Checkpoint::new(
            "dqn",
            &env_name,
            1,
            epochs_done,
            cfg.epochs,
            elapsed,
            serde_json::to_value(cfg)?,
        );
        ck.put_params("q", q.params())?;
        ck.put_params("q_targ", q_targ.params())?;
        ck.put_adam("q_optimizer", q_opt);
        buf.save_to(&mut ck);
        ck.put_rng("rng", rng);
        Ok(ck)
    };

    // Main loop: collect experience in env and update/log each epoch.
    let total_steps = cfg.steps_per_epoch * cfg.epochs;
    let start_time = Instant::now();
    if let (0, Some(dir)) = (start_epoch, logger.output_dir()) {
        checkpoint(0, 0.0, &q_optimizer, &replay_buffer, &rng)?.save(dir)?;
    }
    let (mut o, mut ep_ret, mut ep_len) = (Vec::new(), 0f64, 0usize);
    let mut bar = ProgressBar::new(cfg.steps_per_epoch, logger.verbose);
    for t in start_epoch * cfg.steps_per_epoch..total_steps {
        // Every epoch starts a new episode from a seeded reset, so that a run resumed from a
        // checkpoint (which cannot hold the environment's state) continues exactly as an
        // uninterrupted one. The episode cut off at the epoch's end is a time limit, not a
        // terminal state (d = 0 in its transitions), and its partial return is not logged.
        if t.is_multiple_of(cfg.steps_per_epoch) {
            let epoch = t / cfg.steps_per_epoch;
            o = env.reset(Some(cfg.seed.wrapping_add(epoch as u64)))?;
            (ep_ret, ep_len) = (0.0, 0);
        }

        // Uniform-random actions for the first start_steps steps; afterwards epsilon-greedy:
        // with probability epsilon(t) a uniform action, else argmax_a Q(s, a).
        let epsilon = cfg.epsilon(t);
        let a = if t < cfg.start_steps || rng.random::<f64>() < epsilon {
            rng.random_range(0..n_acts)
        } else {
            q.act(&o)?
        };

        // Step the env.
        let s = env.step(&Action::Discrete(a))?;
        ep_ret += s.reward;
        ep_len += 1;

        // Store d = terminated only: a time limit (Gymnasium's `truncated`, or max_ep_len) is an
        // artificial end, and the state after it still has value.
        replay_buffer.store(&o, &[a as f32], s.reward as f32, &s.obs, s.terminated);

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

        // Update handling: one gradient step every update_every env steps once learning has
        // started (Mnih et al.'s and CleanRL's replay ratio, not Spinning Up's
        // update_every steps per round: each transition is replayed batch_size / update_every
        // times on average, which is enough for DQN and ten times cheaper).
        if t >= cfg.start_steps {
            if t.is_multiple_of(cfg.update_every) {
                q_optimizer.lr = cfg.q_lr_at(t);
                for _ in 0..cfg.gradient_steps {
                    let batch = replay_buffer.sample_batch(cfg.batch_size, &mut rng)?;
                    update(
                        &q,
                        &q_targ,
                        &batch,
                        cfg,
                        loss_q,
                        &mut q_optimizer,
                        &mut logger,
                    )?;
                }
            }
            // Hard target update phi_targ <- phi (polyak > 0 updates after each step instead).
            if cfg.polyak == 0.0 && t.is_multiple_of(cfg.target_update_every) {
                q_targ.params().copy_from(q.params())?;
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
                    q.params(),
                    &ModelInfo {
                        epoch,
                        ..info.clone()
                    },
                    None,
                )?;
            }

            // Test the performance of the greedy agent.
            // (With no test_start_seed, seeded anew each epoch, so that a resumed run tests
            // exactly as the uninterrupted one.)
            let first_seed = cfg.seed.wrapping_add(10_000 + epoch as u64);
            let greedy = |o: &[f32]| Ok(Action::Discrete(q.act(o)?));
            test_agent(
                test_env.as_mut(),
                &mut logger,
                cfg.num_test_episodes,
                cfg.max_ep_len,
                cfg.test_start_seed,
                Some(first_seed),
                greedy,
            )?;

            // Log info about the epoch.
            logger.log_value("Epoch", epoch as f64);
            logger.log_tabular("EpRet", true, false);
            logger.log_tabular("TestEpRet", true, false);
            logger.log_tabular("EpLen", false, true);
            logger.log_tabular("TestEpLen", false, true);
            logger.log_value("TotalEnvInteracts", (t + 1) as f64);
            logger.log_tabular("QVals", true, false);
            logger.log_tabular("LossQ", false, true);
            logger.log_value("Epsilon", epsilon);
            let elapsed = elapsed_before + start_time.elapsed().as_secs_f64();
            logger.log_value("Time", elapsed);
            logger.dump_tabular()?;

            // Save a checkpoint to resume from, after the epoch's row is in progress.txt.
            if let Some(dir) = logger.output_dir() {
                checkpoint(epoch, elapsed, &q_optimizer, &replay_buffer, &rng)?.save(dir)?;
            }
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
#[path = "tests/dqn.rs"]
mod tests;
