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
use candle_core::{Device, Tensor};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};
use serde::{Deserialize, Serialize};

use super::checkpoint::Checkpoint;
use super::{
    check_obs_space, launch, obs_row, save_model, AcKwargs, EnvFn, Exec, ModelInfo, ProgressBar,
    RunOptions, RunSummary, Worker,
};
use crate::env::{Action, Space};
use crate::logx::EpochLogger;
use crate::nn::{self, Activation, Adam, MlpDetActor, MlpQFunction, ParamSet};

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DdpgConfig {
    /// Sizes of the actor and the critic (256, 256 with ReLU).
    pub ac_kwargs: AcKwargs,
    pub seed: u64,
    /// Steps of interaction (state-action pairs) per epoch.
    pub steps_per_epoch: usize,
    pub epochs: usize,
    /// Maximum number of transitions kept in the replay buffer.
    pub replay_size: usize,
    /// Discount factor.
    pub gamma: f64,
    /// rho in theta_targ <- rho theta_targ + (1 - rho) theta.
    pub polyak: f64,
    /// Learning rate of the policy.
    pub pi_lr: f64,
    /// Learning rate of the Q-network.
    pub q_lr: f64,
    /// Minibatch size for each gradient step.
    pub batch_size: usize,
    /// Steps of uniform-random actions at the start, for exploration.
    pub start_steps: usize,
    /// Steps collected before the first gradient step.
    pub update_after: usize,
    /// Steps between rounds of updates; each round takes as many gradient steps as env steps.
    pub update_every: usize,
    /// Standard deviation of the Gaussian exploration noise (training only).
    pub act_noise: f64,
    /// Episodes of the deterministic policy run at the end of each epoch.
    pub num_test_episodes: usize,
    /// Maximum length of an episode (0: no limit beyond the environment's own).
    pub max_ep_len: usize,
    /// Save the model every `save_freq` epochs (and after the last).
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
            max_ep_len: 1000,
            save_freq: 1,
        }
    }
}

impl DdpgConfig {
    /// Values the algorithm cannot run with, as one message.
    pub fn validate(&self) -> Result<()> {
        let mut bad = Vec::new();
        for (name, v) in [
            ("steps_per_epoch", self.steps_per_epoch),
            ("replay_size", self.replay_size),
            ("batch_size", self.batch_size),
            ("update_every", self.update_every),
        ] {
            if v == 0 {
                bad.push(format!("{name} must be at least 1"));
            }
        }
        if !(0.0..=1.0).contains(&self.polyak) {
            bad.push(format!(
                "polyak must be between 0 and 1, got {}",
                self.polyak
            ));
        }
        if !bad.is_empty() {
            bail!("ddpg: {}", bad.join("; "));
        }
        Ok(())
    }
}

/// A uniform-random batch of transitions (s, a, r, s', d) as tensors:
/// `obs`, `obs2` of shape [batch, obs_dim], `act` [batch, act_dim], `rew` and `done` [batch]
/// (`done` is 1.0 where s' is terminal, else 0.0).
pub struct Batch {
    pub obs: Tensor,
    pub act: Tensor,
    pub rew: Tensor,
    pub obs2: Tensor,
    pub done: Tensor,
}

impl Batch {
    /// A batch from row-major slices (for tests and graders): `obs` and `obs2` hold
    /// `n * obs_dim` values, `act` holds `n * act_dim`, `rew` and `done` hold `n`.
    pub fn from_slices(
        obs: &[f32],
        act: &[f32],
        rew: &[f32],
        obs2: &[f32],
        done: &[f32],
    ) -> Result<Batch> {
        let n = rew.len();
        if n == 0
            || done.len() != n
            || !obs.len().is_multiple_of(n)
            || !act.len().is_multiple_of(n)
            || obs2.len() != obs.len()
        {
            bail!("batch slices do not fit together: {n} rewards, {} dones, {} obs, {} obs2, {} act values", done.len(), obs.len(), obs2.len(), act.len());
        }
        let dev = &Device::Cpu;
        let (od, ad) = (obs.len() / n, act.len() / n);
        Ok(Batch {
            obs: Tensor::from_slice(obs, (n, od), dev)?,
            act: Tensor::from_slice(act, (n, ad), dev)?,
            rew: Tensor::from_slice(rew, n, dev)?,
            obs2: Tensor::from_slice(obs2, (n, od), dev)?,
            done: Tensor::from_slice(done, n, dev)?,
        })
    }
}

/// A simple FIFO experience replay buffer.
pub struct ReplayBuffer {
    obs_buf: Vec<f32>,
    obs2_buf: Vec<f32>,
    act_buf: Vec<f32>,
    rew_buf: Vec<f32>,
    done_buf: Vec<f32>,
    obs_dim: usize,
    act_dim: usize,
    ptr: usize,
    size: usize,
    max_size: usize,
}

impl ReplayBuffer {
    /// Room for `size` transitions (memory grows as they arrive).
    pub fn new(obs_dim: usize, act_dim: usize, size: usize) -> ReplayBuffer {
        ReplayBuffer {
            obs_buf: Vec::new(),
            obs2_buf: Vec::new(),
            act_buf: Vec::new(),
            rew_buf: Vec::new(),
            done_buf: Vec::new(),
            obs_dim,
            act_dim,
            ptr: 0,
            size: 0,
            max_size: size.max(1),
        }
    }

    /// Keep (o, a, r, o2, d); once full, the oldest transition is overwritten.
    pub fn store(&mut self, obs: &[f32], act: &[f32], rew: f32, next_obs: &[f32], done: bool) {
        let (od, ad, i) = (self.obs_dim, self.act_dim, self.ptr);
        let d = if done { 1.0 } else { 0.0 };
        if self.size < self.max_size {
            self.obs_buf.extend_from_slice(&obs[..od]);
            self.obs2_buf.extend_from_slice(&next_obs[..od]);
            self.act_buf.extend_from_slice(&act[..ad]);
            self.rew_buf.push(rew);
            self.done_buf.push(d);
        } else {
            self.obs_buf[i * od..(i + 1) * od].copy_from_slice(&obs[..od]);
            self.obs2_buf[i * od..(i + 1) * od].copy_from_slice(&next_obs[..od]);
            self.act_buf[i * ad..(i + 1) * ad].copy_from_slice(&act[..ad]);
            self.rew_buf[i] = rew;
            self.done_buf[i] = d;
        }
        self.ptr = (self.ptr + 1) % self.max_size;
        self.size = (self.size + 1).min(self.max_size);
    }

    /// Save the filled part and the write position into a checkpoint.
    pub fn save_to(&self, ck: &mut Checkpoint) {
        ck.put("replay.obs", self.obs_buf.clone());
        ck.put("replay.obs2", self.obs2_buf.clone());
        ck.put("replay.act", self.act_buf.clone());
        ck.put("replay.rew", self.rew_buf.clone());
        ck.put("replay.done", self.done_buf.clone());
        ck.put_state(
            "replay",
            serde_json::json!({ "ptr": self.ptr, "size": self.size, "max_size": self.max_size }),
        );
    }

    /// Load what [`ReplayBuffer::save_to`] saved, into a buffer of the same sizes.
    pub fn restore(&mut self, ck: &Checkpoint) -> Result<()> {
        let st = ck.state("replay")?;
        let num = |k: &str| {
            st.get(k)
                .and_then(serde_json::Value::as_u64)
                .map(|v| v as usize)
        };
        let (Some(ptr), Some(size), Some(max_size)) = (num("ptr"), num("size"), num("max_size"))
        else {
            bail!("the checkpoint's replay buffer is unreadable")
        };
        let (obs, obs2, act) = (
            ck.get("replay.obs")?,
            ck.get("replay.obs2")?,
            ck.get("replay.act")?,
        );
        let (rew, done) = (ck.get("replay.rew")?, ck.get("replay.done")?);
        if max_size != self.max_size
            || ptr >= max_size
            || size > max_size
            || rew.len() != size
            || done.len() != size
            || obs.len() != size * self.obs_dim
            || obs2.len() != obs.len()
            || act.len() != size * self.act_dim
        {
            bail!("the checkpoint's replay buffer does not fit this run's sizes");
        }
        (self.obs_buf, self.obs2_buf, self.act_buf) = (obs.to_vec(), obs2.to_vec(), act.to_vec());
        (self.rew_buf, self.done_buf, self.ptr, self.size) =
            (rew.to_vec(), done.to_vec(), ptr, size);
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.size
    }

    pub fn is_empty(&self) -> bool {
        self.size == 0
    }

    /// `batch_size` transitions drawn uniformly with replacement, gathered into one contiguous
    /// buffer [obs | obs2 | act | rew | done] that the batch's tensors view without copying.
    pub fn sample_batch(&self, batch_size: usize, rng: &mut (impl Rng + ?Sized)) -> Result<Batch> {
        if self.size == 0 {
            bail!("cannot sample from an empty replay buffer");
        }
        let (od, ad, n) = (self.obs_dim, self.act_dim, batch_size);
        let idxs: Vec<usize> = (0..n).map(|_| rng.random_range(0..self.size)).collect();
        let mut buf = Vec::with_capacity(n * (2 * od + ad + 2));
        for &i in &idxs {
            buf.extend_from_slice(&self.obs_buf[i * od..(i + 1) * od]);
        }
        for &i in &idxs {
            buf.extend_from_slice(&self.obs2_buf[i * od..(i + 1) * od]);
        }
        for &i in &idxs {
            buf.extend_from_slice(&self.act_buf[i * ad..(i + 1) * ad]);
        }
        buf.extend(idxs.iter().map(|&i| self.rew_buf[i]));
        buf.extend(idxs.iter().map(|&i| self.done_buf[i]));
        let len = buf.len();
        let all = Tensor::from_vec(buf, len, &Device::Cpu)?;
        Ok(Batch {
            obs: all.narrow(0, 0, n * od)?.reshape((n, od))?,
            obs2: all.narrow(0, n * od, n * od)?.reshape((n, od))?,
            act: all.narrow(0, 2 * n * od, n * ad)?.reshape((n, ad))?,
            rew: all.narrow(0, 2 * n * od + n * ad, n)?,
            done: all.narrow(0, 2 * n * od + n * ad + n, n)?,
        })
    }
}

/// What DDPG needs from an actor-critic (Spinning Up's `actor_critic` argument).
pub trait DdpgModel {
    /// mu(o) for a batch of observations [batch, obs_dim]: actions [batch, act_dim].
    fn pi(&self, obs: &Tensor) -> candle_core::Result<Tensor>;
    /// Q(o, a) for a batch: shape [batch]. (Critical: make sure to flatten this!)
    fn q(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor>;
    /// The parameters the policy optimizer steps (saved as `pi.*`).
    fn pi_params(&self) -> &ParamSet;
    /// The parameters the Q optimizer steps (saved as `q.*`).
    fn q_params(&self) -> &ParamSet;
    /// Q(o, a) with Q's parameters held constant, for the policy step. By default `q` (then
    /// Q's gradients are computed and left unused).
    fn q_frozen(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor> {
        self.q(obs, act)
    }
}

/// Builds an actor-critic from the observation space, the action space and `ac_kwargs`.
/// Called twice per run: once for the networks, once for the targets (then overwritten by a copy).
pub type DdpgAcFn = dyn Fn(
    &Space,
    &Space,
    &AcKwargs,
    &mut nn::SeededRng,
) -> candle_core::Result<Box<dyn DdpgModel>>;

/// Spinning Up's DDPG actor-critic: pi(o) = act_limit * tanh(MLP(o)), q(o, a) = MLP(concat(o, a)).
pub struct DdpgActorCritic {
    pub pi: MlpDetActor,
    pub q: MlpQFunction,
}

impl DdpgActorCritic {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        act_limit: f64,
        ac_kwargs: &AcKwargs,
        rng: &mut dyn rand::RngCore,
    ) -> candle_core::Result<Self> {
        let (hid, act) = (&ac_kwargs.hidden_sizes, ac_kwargs.activation);
        Ok(DdpgActorCritic {
            pi: MlpDetActor::new(obs_dim, act_dim, hid, act, act_limit, rng)?,
            q: MlpQFunction::new(obs_dim, act_dim, hid, act, rng)?,
        })
    }

    /// The default [`DdpgAcFn`].
    pub fn build(
        obs_space: &Space,
        act_space: &Space,
        ac_kwargs: &AcKwargs,
        rng: &mut nn::SeededRng,
    ) -> candle_core::Result<Box<dyn DdpgModel>> {
        let obs_dim = nn::obs_dim(obs_space).map_err(candle_core::Error::msg)?;
        let (act_dim, act_limit) =
            nn::box_action(act_space, "ddpg").map_err(candle_core::Error::msg)?;
        Ok(Box::new(DdpgActorCritic::new(
            obs_dim, act_dim, act_limit, ac_kwargs, rng,
        )?))
    }

    /// All parameters, `pi.*` then `q.*` (the saved layout).
    pub fn params(&self) -> ParamSet {
        all_params(self)
    }

    /// The deterministic action mu(o) for one observation, without noise.
    pub fn act(&self, obs: &[f32]) -> candle_core::Result<Vec<f32>> {
        self.pi
            .forward(&obs_row(obs)?)?
            .flatten_all()?
            .to_vec1::<f32>()
    }
}

impl DdpgModel for DdpgActorCritic {
    fn pi(&self, obs: &Tensor) -> candle_core::Result<Tensor> {
        self.pi.forward(obs)
    }
    fn q(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor> {
        self.q.forward(obs, act)
    }
    fn pi_params(&self) -> &ParamSet {
        &self.pi.params
    }
    fn q_params(&self) -> &ParamSet {
        &self.q.params
    }
    fn q_frozen(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor> {
        self.q.forward_frozen(obs, act)
    }
}

/// `pi.*` then `q.*`, the layout DDPG saves.
fn all_params(ac: &dyn DdpgModel) -> ParamSet {
    let mut ps = ParamSet::new();
    ps.extend("pi", ac.pi_params());
    ps.extend("q", ac.q_params());
    ps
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

/// The action space's dimension and limit; the actor's tanh output is scaled by the limit.
fn action_bounds(space: &Space, algo: &str) -> Result<(usize, f64)> {
    let (act_dim, act_limit) = nn::box_action(space, algo).map_err(anyhow::Error::msg)?;
    if let Space::Box { low, high, .. } = space {
        if low.iter().chain(high).any(|x| !x.is_finite()) {
            bail!("{algo} needs a bounded action space (its actor is act_limit * tanh), but the bounds are low {low:?}, high {high:?}");
        }
        if low
            .iter()
            .chain(high)
            .any(|x| (x.abs() as f64 - act_limit).abs() > 1e-6)
        {
            eprintln!("{algo}: warning: the actions are bounded by low {low:?}, high {high:?}; like Spinning Up, the actor uses [-{act_limit}, {act_limit}] in every dimension");
        }
    }
    Ok((act_dim, act_limit))
}

/// A uniform-random action from a Box (Spinning Up's `env.action_space.sample()`).
fn random_action(space: &Space, rng: &mut impl Rng) -> Vec<f32> {
    match space {
        Space::Box { low, high, .. } => low
            .iter()
            .zip(high)
            .map(|(l, h)| l + (h - l) * rng.random::<f32>())
            .collect(),
        Space::Discrete(_) => vec![0.0],
    }
}

/// The deterministic action of `ac` for one observation.
fn act(ac: &dyn DdpgModel, obs: &[f32]) -> Result<Vec<f32>> {
    Ok(ac.pi(&obs_row(obs)?)?.flatten_all()?.to_vec1::<f32>()?)
}

/// DDPG with Spinning Up's MLP actor-critic.
pub fn ddpg(env_fn: &EnvFn, cfg: &DdpgConfig, opts: RunOptions) -> Result<RunSummary> {
    ddpg_with_ac(env_fn, cfg, opts, &DdpgActorCritic::build)
}

/// DDPG whose actor-critic (and target) is built by `ac_fn` (exercise 2.2 plugs in its own).
pub fn ddpg_with_ac(
    env_fn: &EnvFn,
    cfg: &DdpgConfig,
    opts: RunOptions,
    ac_fn: &DdpgAcFn,
) -> Result<RunSummary> {
    ddpg_worker(env_fn, cfg, opts, ac_fn, Worker::single())
}

/// DDPG that may resume from a checkpoint (`exec.resume`); it runs on one worker.
pub fn ddpg_exec(
    env_fn: &EnvFn,
    cfg: &DdpgConfig,
    opts: RunOptions,
    exec: &Exec,
) -> Result<RunSummary> {
    launch(
        "ddpg",
        &serde_json::to_value(cfg)?,
        env_fn,
        opts,
        exec,
        |w, opts| ddpg_worker(env_fn, cfg, opts, &DdpgActorCritic::build, w),
    )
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
    let mut replay_buffer = ReplayBuffer::new(obs_dim, act_dim, cfg.replay_size);

    // Optimizers.
    let mut pi_optimizer = Adam::new(ac.pi_params(), cfg.pi_lr);
    let mut q_optimizer = Adam::new(ac.q_params(), cfg.q_lr);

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
    let (mut start_epoch, mut elapsed_before) = (0, 0.0);
    if let Some(ck) = w.resume {
        ck.load_params("ac", &ac_params)?;
        ck.load_params("ac_targ", &targ_params)?;
        pi_optimizer = ck.adam("pi_optimizer")?;
        q_optimizer = ck.adam("q_optimizer")?;
        replay_buffer.restore(ck)?;
        rng = ck.rng("rng")?;
        (start_epoch, elapsed_before) = (ck.info.epochs_done, ck.info.elapsed);
    }
    let env_name = w.env_name(env.as_ref()).to_string();
    let checkpoint = |epochs_done: usize,
                      elapsed: f64,
                      pi_opt: &Adam,
                      q_opt: &Adam,
                      buf: &ReplayBuffer,
                      rng: &nn::SeededRng|
     -> Result<Checkpoint> {
        let mut ck = Checkpoint::new(
            "ddpg",
            &env_name,
            1,
            epochs_done,
            cfg.epochs,
            elapsed,
            serde_json::to_value(cfg)?,
        );
        ck.put_params("ac", &ac_params)?;
        ck.put_params("ac_targ", &targ_params)?;
        ck.put_adam("pi_optimizer", pi_opt);
        ck.put_adam("q_optimizer", q_opt);
        buf.save_to(&mut ck);
        ck.put_rng("rng", rng);
        Ok(ck)
    };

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
    test_env.reset(Some(cfg.seed.wrapping_add(10_000)))?;
    let test_agent = |test_env: &mut dyn crate::env::Env, logger: &mut EpochLogger| -> Result<()> {
        for _ in 0..cfg.num_test_episodes {
            let mut o = test_env.reset(None)?;
            let (mut ep_ret, mut ep_len) = (0f64, 0usize);
            loop {
                let s = test_env.step(&Action::Continuous(act(ac.as_ref(), &o)?))?;
                ep_ret += s.reward;
                ep_len += 1;
                o = s.obs;
                if s.terminated || s.truncated || ep_len == cfg.max_ep_len {
                    break;
                }
            }
            logger.store("TestEpRet", &[ep_ret]);
            logger.store("TestEpLen", &[ep_len as f64]);
        }
        Ok(())
    };

    // Main loop: collect experience in env and update/log each epoch.
    let total_steps = cfg.steps_per_epoch * cfg.epochs;
    let start_time = Instant::now();
    // A resumed run starts a new episode (the interrupted one's steps are in the buffer).
    let mut o = env.reset(Some(cfg.seed.wrapping_add(start_epoch as u64)))?;
    if let (0, Some(dir)) = (start_epoch, logger.output_dir()) {
        checkpoint(0, 0.0, &pi_optimizer, &q_optimizer, &replay_buffer, &rng)?.save(dir)?;
    }
    let (mut ep_ret, mut ep_len) = (0f64, 0usize);
    let mut bar = ProgressBar::new(cfg.steps_per_epoch, logger.verbose);
    for t in start_epoch * cfg.steps_per_epoch..total_steps {
        // Uniform-random actions for the first start_steps steps, for better exploration;
        // afterwards the learned policy plus Gaussian noise, clipped to the action limits.
        let a = if t >= cfg.start_steps {
            let mut a = act(ac.as_ref(), &o)?;
            for ai in a.iter_mut() {
                let eps: f64 = StandardNormal.sample(&mut rng);
                *ai = (*ai as f64 + cfg.act_noise * eps).clamp(-act_limit, act_limit) as f32;
            }
            a
        } else {
            random_action(&act_space, &mut rng)
        };

        // Step the env.
        let s = env.step(&Action::Continuous(a.clone()))?;
        ep_ret += s.reward;
        ep_len += 1;

        // Store d = terminated only: a time limit (Gymnasium's `truncated`, or max_ep_len) is an
        // artificial end, and the state after it still has value.
        replay_buffer.store(&o, &a, s.reward as f32, &s.obs, s.terminated);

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
                let batch = replay_buffer.sample_batch(cfg.batch_size, &mut rng)?;
                update(&batch, &mut pi_optimizer, &mut q_optimizer, &mut logger)?;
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
            test_agent(test_env.as_mut(), &mut logger)?;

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
            logger.set_column_order(COLUMNS);
            logger.dump_tabular()?;

            // Save a checkpoint to resume from, after the epoch's row is in progress.txt.
            if let Some(dir) = logger.output_dir() {
                checkpoint(
                    epoch,
                    elapsed,
                    &pi_optimizer,
                    &q_optimizer,
                    &replay_buffer,
                    &rng,
                )?
                .save(dir)?;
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

/// Spinning Up's column order for DDPG's progress.txt.
pub const COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "StdEpRet",
    "MaxEpRet",
    "MinEpRet",
    "AverageTestEpRet",
    "StdTestEpRet",
    "MaxTestEpRet",
    "MinTestEpRet",
    "EpLen",
    "TestEpLen",
    "TotalEnvInteracts",
    "AverageQVals",
    "StdQVals",
    "MaxQVals",
    "MinQVals",
    "LossPi",
    "LossQ",
    "Time",
];

#[cfg(test)]
mod tests {
    use super::*;

    /// pi(o) = 2 tanh(w o + b), q(o, a) = wo o + wa a + b on 1-d observations and actions.
    fn linear_ac(pi: [f32; 2], q: [f32; 3]) -> DdpgActorCritic {
        let kw = AcKwargs {
            hidden_sizes: vec![],
            activation: Activation::Relu,
        };
        let ac = DdpgActorCritic::new(1, 1, 2.0, &kw, &mut nn::seeded_rng(0)).unwrap();
        ac.params().set_flat(&[&pi[..], &q[..]].concat()).unwrap();
        ac
    }

    /// The same networks, but Q keeps its trailing axis: shape [batch, 1].
    struct UnflattenedQ(DdpgActorCritic);

    impl DdpgModel for UnflattenedQ {
        fn pi(&self, obs: &Tensor) -> candle_core::Result<Tensor> {
            self.0.pi.forward(obs)
        }
        fn q(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor> {
            self.0.q.q_net.forward(&Tensor::cat(&[obs, act], 1)?)
        }
        fn pi_params(&self) -> &ParamSet {
            &self.0.pi.params
        }
        fn q_params(&self) -> &ParamSet {
            &self.0.q.params
        }
    }

    const O: [f32; 3] = [0.1, -0.4, 0.9];
    const A: [f32; 3] = [0.5, -1.0, 1.5];
    const R: [f32; 3] = [1.0, -2.0, 0.5];
    const O2: [f32; 3] = [3.0, 0.5, -0.2];
    const D: [f32; 3] = [0.0, 1.0, 0.0];

    fn q_by_hand(o: f64, a: f64) -> f64 {
        0.3 * o - 0.2 * a + 0.1
    }

    fn q_targ_by_hand(o2: f64) -> f64 {
        // q_targ(o2, pi_targ(o2)) with pi_targ(o) = 2 tanh(0.5 o), q_targ = o + a - 0.2
        o2 + 2.0 * (0.5 * o2).tanh() - 0.2
    }

    #[test]
    fn q_loss_by_hand() {
        let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1]);
        let ac_targ = linear_ac([0.5, 0.0], [1.0, 1.0, -0.2]);
        let batch = Batch::from_slices(&O, &A, &R, &O2, &D).unwrap();
        let (loss, info) = compute_loss_q(&ac, &ac_targ, &batch, &DdpgConfig::default()).unwrap();
        let mut want = 0.0;
        for i in 0..3 {
            let y = R[i] as f64 + 0.99 * (1.0 - D[i] as f64) * q_targ_by_hand(O2[i] as f64);
            let q = q_by_hand(O[i] as f64, A[i] as f64);
            assert!((info.q_vals[i] as f64 - q).abs() < 1e-6);
            want += (q - y).powi(2) / 3.0;
        }
        let got = loss.to_scalar::<f32>().unwrap() as f64;
        assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
        // The targets get no gradient.
        let grads = loss.backward().unwrap();
        assert!(ac_targ
            .params()
            .vars()
            .iter()
            .all(|v| grads.get(v.as_tensor()).is_none()));
        assert!(ac
            .q
            .params
            .vars()
            .iter()
            .all(|v| grads.get(v.as_tensor()).is_some()));
    }

    #[test]
    fn q_of_shape_batch_by_one_broadcasts_silently_like_pytorch() {
        let ac = UnflattenedQ(linear_ac([0.7, 0.1], [0.3, -0.2, 0.1]));
        let ac_targ = UnflattenedQ(linear_ac([0.5, 0.0], [1.0, 1.0, -0.2]));
        let batch = Batch::from_slices(&O, &A, &R, &O2, &D).unwrap();
        // No error: the [3, 1] Q-values meet the [3] rewards and make a [3, 3] backup.
        let (loss, info) = compute_loss_q(&ac, &ac_targ, &batch, &DdpgConfig::default()).unwrap();
        assert_eq!(info.q_vals.len(), 3);
        let mut want = 0.0;
        for i in 0..3 {
            for j in 0..3 {
                // backup[i][j] = r_j + gamma (1 - d_j) q_targ_i
                let y = R[j] as f64 + 0.99 * (1.0 - D[j] as f64) * q_targ_by_hand(O2[i] as f64);
                want += (q_by_hand(O[i] as f64, A[i] as f64) - y).powi(2) / 9.0;
            }
        }
        let got = loss.to_scalar::<f32>().unwrap() as f64;
        assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
        let (right, _) = compute_loss_q(&ac.0, &ac_targ.0, &batch, &DdpgConfig::default()).unwrap();
        assert!((right.to_scalar::<f32>().unwrap() as f64 - got).abs() > 1e-2);
        // The policy loss does not notice.
        let l_bug = compute_loss_pi(&ac, &batch)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        let l_ok = compute_loss_pi(&ac.0, &batch)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!((l_bug - l_ok).abs() < 1e-6);
    }

    #[test]
    fn policy_loss_is_minus_mean_q() {
        let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1]);
        let batch = Batch::from_slices(&O, &A, &R, &O2, &D).unwrap();
        let loss = compute_loss_pi(&ac, &batch).unwrap();
        let want = -O
            .iter()
            .map(|&o| q_by_hand(o as f64, 2.0 * (0.7 * o as f64 + 0.1).tanh()))
            .sum::<f64>()
            / 3.0;
        assert!((loss.to_scalar::<f32>().unwrap() as f64 - want).abs() < 1e-6);
        // Only pi gets gradients: Q is frozen.
        let grads = loss.backward().unwrap();
        assert!(ac
            .pi
            .params
            .vars()
            .iter()
            .all(|v| grads.get(v.as_tensor()).is_some()));
        assert!(ac
            .q
            .params
            .vars()
            .iter()
            .all(|v| grads.get(v.as_tensor()).is_none()));
    }

    #[test]
    fn replay_buffer_wraps_around() {
        let mut buf = ReplayBuffer::new(1, 2, 2);
        for i in 0..3 {
            let x = i as f32;
            buf.store(&[x], &[x, -x], x, &[x + 1.0], false);
        }
        assert_eq!(buf.len(), 2);
        assert_eq!(buf.obs_buf, vec![2.0, 1.0]);
        assert_eq!(buf.act_buf, vec![2.0, -2.0, 1.0, -1.0]);
        let b = buf.sample_batch(5, &mut nn::seeded_rng(0)).unwrap();
        assert_eq!(
            (b.obs.dims(), b.act.dims(), b.rew.dims()),
            (&[5, 1][..], &[5, 2][..], &[5][..])
        );
        let (o, a) = (
            b.obs.to_vec2::<f32>().unwrap(),
            b.act.to_vec2::<f32>().unwrap(),
        );
        for k in 0..5 {
            assert_eq!(a[k], vec![o[k][0], -o[k][0]]);
        }
    }

    #[test]
    fn a_learner_model_runs_and_saves_pi_and_q() {
        let dir = tempfile::tempdir().unwrap();
        let pendulum =
            || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("Pendulum-v1")?) };
        let bugged = |o: &Space,
                      a: &Space,
                      kw: &AcKwargs,
                      rng: &mut nn::SeededRng|
         -> candle_core::Result<Box<dyn DdpgModel>> {
            let od = nn::obs_dim(o).map_err(candle_core::Error::msg)?;
            let (ad, lim) = nn::box_action(a, "t").map_err(candle_core::Error::msg)?;
            Ok(Box::new(UnflattenedQ(DdpgActorCritic::new(
                od, ad, lim, kw, rng,
            )?)))
        };
        let cfg = DdpgConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![8],
                activation: Activation::Relu,
            },
            steps_per_epoch: 100,
            epochs: 1,
            start_steps: 50,
            update_after: 50,
            update_every: 50,
            batch_size: 8,
            num_test_episodes: 1,
            max_ep_len: 20,
            ..Default::default()
        };
        let run = ddpg_with_ac(
            &pendulum,
            &cfg,
            RunOptions::quiet(Some(dir.path()), "t"),
            &bugged,
        )
        .unwrap();
        assert!(run.column("LossQ")[0].is_finite());
        let header = std::fs::read_to_string(dir.path().join("progress.txt")).unwrap();
        assert_eq!(
            header
                .lines()
                .next()
                .unwrap()
                .split('\t')
                .collect::<Vec<_>>(),
            COLUMNS
        );
        let saved = candle_core::safetensors::load(
            dir.path().join("rs_save/model.safetensors"),
            &Device::Cpu,
        )
        .unwrap();
        let mut names: Vec<&String> = saved.keys().collect();
        names.sort();
        let want = DdpgActorCritic::new(3, 1, 2.0, &cfg.ac_kwargs, &mut nn::seeded_rng(0))
            .unwrap()
            .params();
        let mut want: Vec<&String> = want.names().iter().collect();
        want.sort();
        assert_eq!(names, want);
        assert!(
            names.iter().any(|n| n.starts_with("pi.")) && names.iter().any(|n| n.starts_with("q."))
        );
        assert!(names
            .iter()
            .all(|n| n.starts_with("pi.") || n.starts_with("q.")));
    }

    #[test]
    fn defaults_are_spinning_ups() {
        let c = DdpgConfig::default();
        assert_eq!(
            (c.steps_per_epoch, c.epochs, c.replay_size, c.batch_size),
            (4000, 100, 1_000_000, 100)
        );
        assert_eq!(
            (c.start_steps, c.update_after, c.update_every),
            (10000, 1000, 50)
        );
        assert_eq!(
            (c.gamma, c.polyak, c.pi_lr, c.q_lr, c.act_noise),
            (0.99, 0.995, 1e-3, 1e-3, 0.1)
        );
        assert_eq!(
            (c.num_test_episodes, c.max_ep_len, c.save_freq),
            (10, 1000, 1)
        );
    }
}
