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
use crate::nn::{
    self, distributions::standard_normal, Activation, Adam, MlpDetActor, MlpQFunction, ParamSet,
};

/// Hyperparameters, with Spinning Up's defaults.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Sizes of the actor and the two critics (256, 256 with ReLU).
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
    /// Learning rate of the Q-networks.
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
    /// Standard deviation sigma of the target policy smoothing noise.
    pub target_noise: f64,
    /// Limit c of the smoothing noise: eps is clipped to [-c, c].
    pub noise_clip: f64,
    /// The policy (and the targets) are updated once every `policy_delay` Q updates.
    pub policy_delay: usize,
    /// Episodes of the deterministic policy run at the end of each epoch.
    pub num_test_episodes: usize,
    /// Maximum length of an episode (0: no limit beyond the environment's own).
    pub max_ep_len: usize,
    /// Save the model every `save_freq` epochs (and after the last).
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
            max_ep_len: 1000,
            save_freq: 1,
        }
    }
}

impl Td3Config {
    /// Values the algorithm cannot run with, as one message.
    pub fn validate(&self) -> Result<()> {
        let mut bad = Vec::new();
        for (name, v) in [
            ("steps_per_epoch", self.steps_per_epoch),
            ("replay_size", self.replay_size),
            ("batch_size", self.batch_size),
            ("update_every", self.update_every),
            ("policy_delay", self.policy_delay),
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
            bail!("td3: {}", bad.join("; "));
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

/// TD3's actor-critic: a deterministic actor `pi` and two Q-functions `q1`, `q2`.
pub struct Td3ActorCritic {
    pub pi: MlpDetActor,
    pub q1: MlpQFunction,
    pub q2: MlpQFunction,
    /// `pi.*`, `q1.*`, `q2.*` and `q1.*`, `q2.*`: handles on the same storage, made once.
    all: ParamSet,
    q: ParamSet,
}

impl Td3ActorCritic {
    /// pi(o) = act_limit * tanh(MLP(o)); q1, q2 (o, a) = MLP(concat(o, a)), shape [batch].
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        act_limit: f64,
        ac_kwargs: &AcKwargs,
        rng: &mut dyn rand::RngCore,
    ) -> candle_core::Result<Self> {
        let (hid, act) = (&ac_kwargs.hidden_sizes, ac_kwargs.activation);
        let pi = MlpDetActor::new(obs_dim, act_dim, hid, act, act_limit, rng)?;
        let q1 = MlpQFunction::new(obs_dim, act_dim, hid, act, rng)?;
        let q2 = MlpQFunction::new(obs_dim, act_dim, hid, act, rng)?;
        let mut q = ParamSet::new();
        q.extend("q1", &q1.params);
        q.extend("q2", &q2.params);
        let mut all = ParamSet::new();
        all.extend("pi", &pi.params);
        all.extend("q1", &q1.params);
        all.extend("q2", &q2.params);
        Ok(Td3ActorCritic { pi, q1, q2, all, q })
    }

    /// All parameters: `pi.*`, then `q1.*`, then `q2.*` (the saved layout).
    pub fn params(&self) -> &ParamSet {
        &self.all
    }

    /// The Q-functions' parameters, `q1.*` then `q2.*`: one optimizer steps both.
    pub fn q_params(&self) -> &ParamSet {
        &self.q
    }

    /// The deterministic action mu(o) for one observation, without noise.
    pub fn act(&self, obs: &[f32]) -> candle_core::Result<Vec<f32>> {
        self.pi
            .forward(&obs_row(obs)?)?
            .flatten_all()?
            .to_vec1::<f32>()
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

/// TD3 with Spinning Up's MLP actor-critic.
pub fn td3(env_fn: &EnvFn, cfg: &Td3Config, opts: RunOptions) -> Result<RunSummary> {
    td3_worker(env_fn, cfg, opts, Worker::single(), Td3Losses::default())
}

/// TD3 that may resume from a checkpoint (`exec.resume`); it runs on one worker.
pub fn td3_exec(
    env_fn: &EnvFn,
    cfg: &Td3Config,
    opts: RunOptions,
    exec: &Exec,
) -> Result<RunSummary> {
    launch(
        "td3",
        &serde_json::to_value(cfg)?,
        env_fn,
        opts,
        exec,
        |w, opts| td3_worker(env_fn, cfg, opts, w, Td3Losses::default()),
    )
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

/// TD3 with Spinning Up's MLP actor-critic and the loss functions in `losses`.
pub fn td3_with_losses(
    env_fn: &EnvFn,
    cfg: &Td3Config,
    opts: RunOptions,
    losses: Td3Losses,
) -> Result<RunSummary> {
    td3_worker(env_fn, cfg, opts, Worker::single(), losses)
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
    targ_params.copy_from(&ac_params)?;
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
    let mut replay_buffer = ReplayBuffer::new(obs_dim, act_dim, cfg.replay_size);

    // Optimizers.
    let mut pi_optimizer = Adam::new(&ac.pi.params, cfg.pi_lr);
    let mut q_optimizer = Adam::new(&q_params, cfg.q_lr);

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
            "td3",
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

    // Run the deterministic policy (no noise) on the test environment.
    let test_env_seed = cfg.seed.wrapping_add(10_000);
    test_env.reset(Some(test_env_seed))?;
    let test_agent = |test_env: &mut dyn crate::env::Env, logger: &mut EpochLogger| -> Result<()> {
        for _ in 0..cfg.num_test_episodes {
            let mut o = test_env.reset(None)?;
            let (mut ep_ret, mut ep_len) = (0f64, 0usize);
            loop {
                let s = test_env.step(&Action::Continuous(ac.act(&o)?))?;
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
            let mut a = ac.act(&o)?;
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
            for j in 0..cfg.update_every {
                let batch = replay_buffer.sample_batch(cfg.batch_size, &mut rng)?;
                let noise = standard_normal(batch.act.dims(), &mut rng)?;
                update(
                    &ac,
                    &ac_targ,
                    &batch,
                    &noise,
                    j,
                    cfg,
                    losses,
                    (&mut pi_optimizer, &mut q_optimizer),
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
            test_agent(test_env.as_mut(), &mut logger)?;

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

/// Spinning Up's column order for TD3's progress.txt.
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
    "AverageQ1Vals",
    "StdQ1Vals",
    "MaxQ1Vals",
    "MinQ1Vals",
    "AverageQ2Vals",
    "StdQ2Vals",
    "MaxQ2Vals",
    "MinQ2Vals",
    "LossPi",
    "LossQ",
    "Time",
];

#[cfg(test)]
mod tests {
    use super::*;

    fn linear_kwargs() -> AcKwargs {
        AcKwargs {
            hidden_sizes: vec![],
            activation: Activation::Relu,
        }
    }

    /// An actor-critic on 1-d observations and actions whose networks are linear:
    /// pi(o) = 2 tanh(w o + b), q_i(o, a) = wo o + wa a + b.
    fn linear_ac(pi: [f32; 2], q1: [f32; 3], q2: [f32; 3]) -> Td3ActorCritic {
        let ac = Td3ActorCritic::new(1, 1, 2.0, &linear_kwargs(), &mut nn::seeded_rng(0)).unwrap();
        ac.params()
            .set_flat(&[&pi[..], &q1[..], &q2[..]].concat())
            .unwrap();
        ac
    }

    #[test]
    fn replay_buffer_stores_wraps_and_samples() {
        let mut buf = ReplayBuffer::new(2, 1, 3);
        assert!(buf.is_empty());
        assert!(buf.sample_batch(4, &mut nn::seeded_rng(0)).is_err());
        for i in 0..5 {
            let x = i as f32;
            buf.store(
                &[x, -x],
                &[10.0 + x],
                100.0 + x,
                &[x + 0.5, -x - 0.5],
                i == 4,
            );
        }
        // Capacity 3: transitions 2, 3, 4 are kept, the 4th and 5th overwrote the oldest.
        assert_eq!(buf.len(), 3);
        assert_eq!(buf.rew_buf, vec![103.0, 104.0, 102.0]);
        assert_eq!(buf.done_buf, vec![0.0, 1.0, 0.0]);
        assert_eq!(buf.obs_buf, vec![3.0, -3.0, 4.0, -4.0, 2.0, -2.0]);

        let batch = buf.sample_batch(64, &mut nn::seeded_rng(1)).unwrap();
        assert_eq!(batch.obs.dims(), &[64, 2]);
        assert_eq!(batch.obs2.dims(), &[64, 2]);
        assert_eq!(batch.act.dims(), &[64, 1]);
        assert_eq!(batch.rew.dims(), &[64]);
        assert_eq!(batch.done.dims(), &[64]);
        // Every row is one stored transition, its parts kept together.
        let (o, o2, a) = (
            batch.obs.to_vec2::<f32>().unwrap(),
            batch.obs2.to_vec2::<f32>().unwrap(),
            batch.act.to_vec2::<f32>().unwrap(),
        );
        let (r, d) = (
            batch.rew.to_vec1::<f32>().unwrap(),
            batch.done.to_vec1::<f32>().unwrap(),
        );
        let mut seen = std::collections::HashSet::new();
        for k in 0..64 {
            let x = o[k][0];
            assert!([2.0, 3.0, 4.0].contains(&x), "{x}");
            assert_eq!(o[k][1], -x);
            assert_eq!(o2[k], vec![x + 0.5, -x - 0.5]);
            assert_eq!(a[k][0], 10.0 + x);
            assert_eq!(r[k], 100.0 + x);
            assert_eq!(d[k], if x == 4.0 { 1.0 } else { 0.0 });
            seen.insert(x as i32);
        }
        assert_eq!(seen.len(), 3, "uniform sampling reaches every transition");
    }

    #[test]
    fn q_target_smooths_clips_and_takes_the_min() {
        // Targets: pi_targ(o) = 2 tanh(o); q1_targ = o + a; q2_targ = 0.5 o + 2 a - 0.1.
        let ac_targ = linear_ac([1.0, 0.0], [1.0, 1.0, 0.0], [0.5, 2.0, -0.1]);
        // Current Q-functions: q1 = 0.3 o - 0.2 a + 0.1, q2 = -0.1 o + 0.4 a.
        let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1], [-0.1, 0.4, 0.0]);
        let (o, a, r, o2, d) = (
            [0.1f32, -0.4, 0.9],
            [0.5f32, -1.0, 1.5],
            [1.0f32, -2.0, 0.5],
            [3.0f32, 0.5, -0.2],
            [0.0f32, 1.0, 0.0],
        );
        let batch = Batch::from_slices(&o, &a, &r, &o2, &d).unwrap();
        // eps * 0.2: 1.0 (clipped to 0.5), -0.2, 0.
        let noise = Tensor::new(&[[5.0f32], [-1.0], [0.0]], &Device::Cpu).unwrap();
        let cfg = Td3Config::default();
        let (loss, info) = compute_loss_q(&ac, &ac_targ, &batch, &noise, &cfg).unwrap();

        // By hand. Row 0: 2 tanh(3) + 0.5 = 2.49 is clipped to the limit 2; q1_targ = 5 < q2_targ = 5.4.
        // Row 1: terminal, y = r. Row 2: a2 = 2 tanh(-0.2); q2_targ < q1_targ.
        let a2_2 = 2.0 * (-0.2f64).tanh();
        let y = [
            1.0 + 0.99 * 5.0,
            -2.0,
            0.5 + 0.99 * (0.5 * -0.2 + 2.0 * a2_2 - 0.1),
        ];
        assert!(
            (-0.2 + a2_2) > (0.5 * -0.2 + 2.0 * a2_2 - 0.1),
            "row 2 takes q2"
        );
        let mut want = 0.0;
        for i in 0..3 {
            let (oi, ai) = (o[i] as f64, a[i] as f64);
            let q1 = 0.3 * oi - 0.2 * ai + 0.1;
            let q2 = -0.1 * oi + 0.4 * ai;
            assert!((info.q1_vals[i] as f64 - q1).abs() < 1e-6);
            assert!((info.q2_vals[i] as f64 - q2).abs() < 1e-6);
            want += ((q1 - y[i]).powi(2) + (q2 - y[i]).powi(2)) / 3.0;
        }
        let got = loss.to_scalar::<f32>().unwrap() as f64;
        assert!(
            (got - want).abs() < 1e-4 * want.abs().max(1.0),
            "{got} vs {want}"
        );

        // Gradients reach the Q-functions only: never the policy nor the targets.
        let grads = loss.backward().unwrap();
        for v in ac.q1.params.vars().iter().chain(ac.q2.params.vars()) {
            assert!(grads.get(v.as_tensor()).is_some());
        }
        for v in ac_targ.params().vars().iter().chain(ac.pi.params.vars()) {
            assert!(grads.get(v.as_tensor()).is_none());
        }
    }

    #[test]
    fn smoothing_noise_is_scaled_then_clipped() {
        // With q1_targ = q2_targ = a, the target is r + gamma a2, exposing a2.
        let ac_targ = linear_ac([0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]);
        let ac = linear_ac([0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        let zeros = [0.0f32; 4];
        let batch = Batch::from_slices(&zeros, &zeros, &zeros, &zeros, &zeros).unwrap();
        // pi_targ = 0; a2 = clip(clip(0.2 eps, -0.5, 0.5), -2, 2).
        let eps = [1.0f32, -1.0, 10.0, -10.0];
        let noise = Tensor::from_slice(&eps, (4, 1), &Device::Cpu).unwrap();
        let cfg = Td3Config {
            gamma: 1.0,
            ..Default::default()
        };
        let (loss, _) = compute_loss_q(&ac, &ac_targ, &batch, &noise, &cfg).unwrap();
        // loss = 2 mean(y^2) with y = a2 = [0.2, -0.2, 0.5, -0.5].
        let want = 2.0 * (0.04 + 0.04 + 0.25 + 0.25) / 4.0;
        assert!((loss.to_scalar::<f32>().unwrap() as f64 - want).abs() < 1e-6);
    }

    #[test]
    fn policy_loss_is_minus_mean_q1() {
        // pi(o) = 2 tanh(0.7 o + 0.1); q1 = 0.3 o - 0.2 a + 0.1 (q2 is not used).
        let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1], [5.0, 5.0, 5.0]);
        let o = [0.1f32, -0.4, 0.9];
        let batch = Batch::from_slices(&o, &[0.0; 3], &[0.0; 3], &o, &[0.0; 3]).unwrap();
        let loss_pi = compute_loss_pi(&ac, &batch).unwrap();
        let grads = loss_pi.backward().unwrap();
        // Only the policy gets gradients: Q1 is frozen, Q2 unused.
        assert!(ac
            .pi
            .params
            .vars()
            .iter()
            .all(|v| grads.get(v.as_tensor()).is_some()));
        assert!(ac
            .q_params()
            .vars()
            .iter()
            .all(|v| grads.get(v.as_tensor()).is_none()));
        let loss = loss_pi.to_scalar::<f32>().unwrap() as f64;
        let want = -o
            .iter()
            .map(|&x| {
                let x = x as f64;
                0.3 * x - 0.2 * 2.0 * (0.7 * x + 0.1).tanh() + 0.1
            })
            .sum::<f64>()
            / 3.0;
        assert!((loss - want).abs() < 1e-6, "{loss} vs {want}");
    }

    #[test]
    fn polyak_update_and_copy() {
        let ac = linear_ac([1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]);
        let targ = linear_ac([0.0; 2], [0.0; 3], [0.0; 3]);
        targ.params().copy_from(&ac.params()).unwrap();
        assert_eq!(targ.params().flat().unwrap(), ac.params().flat().unwrap());
        // Copies do not share storage: changing the network leaves the target alone.
        ac.params().set_flat(&[10.0; 8]).unwrap();
        assert_eq!(targ.params().flat().unwrap()[0], 1.0);
        // theta_targ <- 0.995 theta_targ + 0.005 theta
        targ.params().polyak_from(&ac.params(), 0.995).unwrap();
        let want: Vec<f32> = (1..=8).map(|x| 0.995 * x as f32 + 0.005 * 10.0).collect();
        for (g, w) in targ.params().flat().unwrap().iter().zip(&want) {
            assert!((g - w).abs() < 1e-5, "{g} vs {w}");
        }
    }

    #[test]
    fn saved_names_are_documented() {
        let ac = Td3ActorCritic::new(
            3,
            1,
            2.0,
            &Td3Config::default().ac_kwargs,
            &mut nn::seeded_rng(0),
        )
        .unwrap();
        let ps = ac.params();
        for prefix in ["pi.", "q1.", "q2."] {
            assert!(
                ps.names().iter().any(|n| n.starts_with(prefix)),
                "{prefix}: {:?}",
                ps.names()
            );
        }
        assert!(ps
            .names()
            .iter()
            .all(|n| n.starts_with("pi.") || n.starts_with("q1.") || n.starts_with("q2.")));
        // q(o, a) takes concat(o, a): 3 + 1 inputs.
        assert_eq!(
            ac.q1.params.numel(),
            4 * 256 + 256 + 256 * 256 + 256 + 256 + 1
        );
        assert_eq!(
            ac.pi.params.numel(),
            3 * 256 + 256 + 256 * 256 + 256 + 256 + 1
        );
    }

    #[test]
    fn defaults_are_spinning_ups_and_configs_are_strict() {
        let c = Td3Config::default();
        assert_eq!(
            (c.steps_per_epoch, c.epochs, c.replay_size, c.batch_size),
            (4000, 100, 1_000_000, 100)
        );
        assert_eq!(
            (
                c.start_steps,
                c.update_after,
                c.update_every,
                c.policy_delay
            ),
            (10000, 1000, 50, 2)
        );
        assert_eq!(
            (c.gamma, c.polyak, c.pi_lr, c.q_lr),
            (0.99, 0.995, 1e-3, 1e-3)
        );
        assert_eq!((c.act_noise, c.target_noise, c.noise_clip), (0.1, 0.2, 0.5));
        assert_eq!(
            (c.num_test_episodes, c.max_ep_len, c.save_freq),
            (10, 1000, 1)
        );
        assert_eq!(c.ac_kwargs.hidden_sizes, vec![256, 256]);
        let c: Td3Config = serde_json::from_str(r#"{"policy_delay": 3}"#).unwrap();
        assert_eq!(c.policy_delay, 3);
        assert!(serde_json::from_str::<Td3Config>(r#"{"policy_dalay": 3}"#).is_err());
        assert!(Td3Config {
            update_every: 0,
            ..Default::default()
        }
        .validate()
        .is_err());
    }

    #[test]
    fn td3_with_losses_uses_the_given_loss_functions() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static Q_CALLS: AtomicUsize = AtomicUsize::new(0);
        static PI_CALLS: AtomicUsize = AtomicUsize::new(0);
        fn loss_q(
            ac: &Td3ActorCritic,
            targ: &Td3ActorCritic,
            b: &Batch,
            noise: &Tensor,
            cfg: &Td3Config,
        ) -> Result<(Tensor, QInfo)> {
            Q_CALLS.fetch_add(1, Ordering::Relaxed);
            compute_loss_q(ac, targ, b, noise, cfg)
        }
        fn loss_pi(ac: &Td3ActorCritic, b: &Batch) -> Result<Tensor> {
            PI_CALLS.fetch_add(1, Ordering::Relaxed);
            compute_loss_pi(ac, b)
        }
        let pendulum =
            || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("Pendulum-v1")?) };
        let cfg = Td3Config {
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
        td3_with_losses(
            &pendulum,
            &cfg,
            RunOptions::quiet(None, "t"),
            Td3Losses { loss_q, loss_pi },
        )
        .unwrap();
        // Updates at t = 50 only: 50 Q steps, 25 policy steps (policy_delay 2).
        assert_eq!(
            (
                Q_CALLS.load(Ordering::Relaxed),
                PI_CALLS.load(Ordering::Relaxed)
            ),
            (50, 25)
        );
    }

    #[test]
    fn discrete_actions_are_refused() {
        let cartpole =
            || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("CartPole-v1")?) };
        let err = td3(
            &cartpole,
            &Td3Config::default(),
            RunOptions::quiet(None, "t"),
        )
        .err()
        .unwrap()
        .to_string();
        assert!(
            err.contains("continuous") && err.contains("Discrete(2)"),
            "{err}"
        );
    }

    #[test]
    fn progress_columns_are_in_spinning_ups_order() {
        let dir = tempfile::tempdir().unwrap();
        let pendulum =
            || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("Pendulum-v1")?) };
        let cfg = Td3Config {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![8],
                activation: Activation::Relu,
            },
            steps_per_epoch: 100,
            epochs: 2,
            start_steps: 50,
            update_after: 50,
            update_every: 25,
            batch_size: 8,
            num_test_episodes: 1,
            max_ep_len: 30,
            ..Default::default()
        };
        let run = td3(&pendulum, &cfg, RunOptions::quiet(Some(dir.path()), "t")).unwrap();
        let text = std::fs::read_to_string(dir.path().join("progress.txt")).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split('\t').collect();
        assert_eq!(header, COLUMNS);
        assert_eq!(run.column("Epoch"), vec![1.0, 2.0]);
        assert_eq!(run.column("TotalEnvInteracts"), vec![100.0, 200.0]);
        assert_eq!(run.column("EpLen"), vec![30.0, 30.0]);
        assert_eq!(run.column("TestEpLen"), vec![30.0, 30.0]);
        assert!(run.column("LossQ").iter().all(|x| x.is_finite()));
        assert!(dir.path().join("rs_save/model.safetensors").is_file());
    }
}

#[cfg(test)]
mod speed {
    //! `cargo test --release --lib td3::speed -- --ignored --nocapture`: CPU time of the parts
    //! of one update (thread CPU time, so other processes on the machine do not count).
    //! With `TD3_LOOP_ONLY=n`, only n whole updates run (for a profiler).
    use super::*;

    fn cpu_now() -> f64 {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes into the timespec we own.
        unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
    }

    fn time(label: &str, reps: usize, mut f: impl FnMut()) {
        f();
        let t = cpu_now();
        for _ in 0..reps {
            f();
        }
        println!(
            "{label:>40}: {:8.1} us",
            (cpu_now() - t) * 1e6 / reps as f64
        );
    }

    #[test]
    #[ignore]
    fn update_parts() {
        nn::single_threaded();
        let _flush = nn::flush_denormals();
        let loop_only = std::env::var_os("TD3_LOOP_ONLY").is_some();
        let cfg = Td3Config::default();
        let mut rng = nn::seeded_rng(0);
        let ac = Td3ActorCritic::new(3, 1, 2.0, &cfg.ac_kwargs, &mut rng).unwrap();
        let ac_targ = Td3ActorCritic::new(3, 1, 2.0, &cfg.ac_kwargs, &mut rng).unwrap();
        let (params, targ) = (ac.params(), ac_targ.params());
        let q_params = ac.q_params();
        let mut buf = ReplayBuffer::new(3, 1, 100_000);
        for i in 0..20_000 {
            let x = (i as f32 * 0.01).sin();
            buf.store(&[x, -x, 0.5 * x], &[x], -x * x, &[x, x, x], false);
        }
        let mut q_opt = Adam::new(&q_params, 1e-3);
        let mut pi_opt = Adam::new(&ac.pi.params, 1e-3);
        let reps = 300;
        if !loop_only {
            let x = Tensor::randn(0f32, 1.0, (100, 256), &Device::Cpu).unwrap();
            let w = Tensor::randn(0f32, 1.0, (256, 256), &Device::Cpu).unwrap();
            time("matmul [100,256]x[256,256]", reps, || {
                x.matmul(&w).unwrap();
            });
            time("matmul [256,100]x[100,256]", reps, || {
                x.t().unwrap().matmul(&x).unwrap();
            });
            let data = buf.sample_batch(100, &mut rng).unwrap();
            let noise = standard_normal(&[100, 1], &mut rng).unwrap();
            time("sample_batch", reps, || {
                buf.sample_batch(100, &mut rng).unwrap();
            });
            time("q1 forward", reps, || {
                ac.q1.forward(&data.obs, &data.act).unwrap();
            });
            time("compute_loss_q", reps, || {
                compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg).unwrap();
            });
            time("compute_loss_q + backward", reps, || {
                compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg)
                    .unwrap()
                    .0
                    .backward()
                    .unwrap();
            });
            let grads = compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg)
                .unwrap()
                .0
                .backward()
                .unwrap();
            time("q flat_grad", reps, || {
                q_params.flat_grad(&grads).unwrap();
            });
            let g = q_params.flat_grad(&grads).unwrap();
            time("q adam step", reps, || {
                q_opt.step(&q_params, &g).unwrap();
            });
            time("compute_loss_pi + backward", reps, || {
                compute_loss_pi(&ac, &data).unwrap().backward().unwrap();
            });
            let grads = compute_loss_pi(&ac, &data).unwrap().backward().unwrap();
            time("pi flat_grad + adam", reps, || {
                pi_opt
                    .step(&ac.pi.params, &ac.pi.params.flat_grad(&grads).unwrap())
                    .unwrap();
            });
            time("polyak (all targets)", reps, || {
                targ.polyak_from(&params, 0.995).unwrap();
            });
            time("act (one observation)", reps, || {
                ac.act(&[0.1, 0.2, 0.3]).unwrap();
            });
        }
        let reps = match std::env::var("TD3_LOOP_ONLY")
            .ok()
            .and_then(|v| v.parse().ok())
        {
            Some(n) => n,
            None if loop_only => 2000,
            None => reps,
        };
        let t = cpu_now();
        for j in 0..reps {
            let data = buf.sample_batch(100, &mut rng).unwrap();
            let noise = standard_normal(&[100, 1], &mut rng).unwrap();
            let (loss_q, info) = compute_loss_q(&ac, &ac_targ, &data, &noise, &cfg).unwrap();
            let grads = loss_q.backward().unwrap();
            q_opt
                .step(&q_params, &q_params.flat_grad(&grads).unwrap())
                .unwrap();
            let _ = (loss_q.to_scalar::<f32>().unwrap(), info);
            if j % 2 == 0 {
                let loss_pi = compute_loss_pi(&ac, &data).unwrap();
                let grads = loss_pi.backward().unwrap();
                pi_opt
                    .step(&ac.pi.params, &ac.pi.params.flat_grad(&grads).unwrap())
                    .unwrap();
                targ.polyak_from(&params, 0.995).unwrap();
            }
        }
        println!(
            "{:>40}: {:8.1} us",
            "whole update (average)",
            (cpu_now() - t) * 1e6 / reps as f64
        );
    }
}
