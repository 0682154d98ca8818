//! What Spinning Up keeps in its `core.py` files: the actor-critics of DDPG, TD3 and SAC (with
//! what `test-policy` rebuilds of them, their parameter counts and the checks their configs
//! share), SAC's entropy coefficient type [`Alpha`], the Q-values TD3's and SAC's Q losses report
//! ([`QInfo`]), the test loop of the off-policy algorithms, and TRPO's KL and Hessian-vector
//! product. Each algorithm's file re-exports its own.

use anyhow::{bail, Result};
use candle_core::Tensor;
use serde::{Deserialize, Serialize};

use super::{obs_row, saved_box_sizes, AcKwargs, ModelInfo, SavedPolicy};
use crate::env::{Action, Env, Space};
use crate::logx::EpochLogger;
use crate::nn::{
    self, Actor, DistParams, MlpDetActor, MlpQFunction, ParamSet, SquashedGaussianActor,
};

/// Values an off-policy algorithm cannot run with, as one message: counts that must be at least 1,
/// and polyak outside [0, 1].
pub fn check_off_policy(algo: &str, counts: &[(&str, usize)], polyak: f64) -> Result<()> {
    let mut bad: Vec<String> = counts
        .iter()
        .filter(|(_, v)| *v == 0)
        .map(|(name, _)| format!("{name} must be at least 1"))
        .collect();
    if !(0.0..=1.0).contains(&polyak) {
        bad.push(format!("polyak must be between 0 and 1, got {polyak}"));
    }
    if !bad.is_empty() {
        bail!("{algo}: {}", bad.join("; "));
    }
    Ok(())
}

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

/// Q-values seen by one evaluation of TD3's or SAC's Q loss, for the `Q1Vals` and `Q2Vals`
/// statistics.
pub struct QInfo {
    pub q1_vals: Vec<f32>,
    pub q2_vals: Vec<f32>,
}

/// Spinning Up's "Number of parameters" line (`count_vars` of each network), printed when the run
/// is verbose.
pub fn log_var_counts(logger: &EpochLogger, counts: &[(&str, usize)]) {
    if logger.verbose {
        let counts: Vec<String> = counts.iter().map(|(n, c)| format!("{n}: {c}")).collect();
        println!("\nNumber of parameters: \t {}\n", counts.join(", \t "));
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
pub type DdpgAcFn = dyn Fn(&Space, &Space, &AcKwargs, &mut nn::SeededRng) -> candle_core::Result<Box<dyn DdpgModel>>
    + Send
    + Sync;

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

/// The deterministic action of DDPG's `ac` for one observation.
pub fn ddpg_act(ac: &dyn DdpgModel, obs: &[f32]) -> Result<Vec<f32>> {
    Ok(ac.pi(&obs_row(obs)?)?.flatten_all()?.to_vec1::<f32>()?)
}

/// `pi.*` then `q.*`, the layout DDPG saves.
pub fn all_params(ac: &dyn DdpgModel) -> ParamSet {
    let mut ps = ParamSet::new();
    ps.extend("pi", ac.pi_params());
    ps.extend("q", ac.q_params());
    ps
}

/// The saved policy of DDPG: the actor of [`DdpgActorCritic`] (the registry's `saved_policy`).
pub fn ddpg_saved_policy(
    info: &ModelInfo,
    rng: &mut nn::SeededRng,
) -> Result<(ParamSet, Box<dyn SavedPolicy>)> {
    let (obs_dim, act_dim, act_limit) = saved_box_sizes(info)?;
    let ac = DdpgActorCritic::new(obs_dim, act_dim, act_limit, &info.ac_kwargs, rng)?;
    Ok((ac.params(), Box::new(ac.pi)))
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

    /// The parameter counts of pi, q1 and q2 (Spinning Up's `var_counts`).
    pub fn var_counts(&self) -> [(&'static str, usize); 3] {
        let (pi, q1, q2) = (&self.pi.params, &self.q1.params, &self.q2.params);
        [("pi", pi.numel()), ("q1", q1.numel()), ("q2", q2.numel())]
    }

    /// The deterministic action mu(o) for one observation, without noise.
    pub fn act(&self, obs: &[f32]) -> candle_core::Result<Vec<f32>> {
        self.pi
            .forward(&obs_row(obs)?)?
            .flatten_all()?
            .to_vec1::<f32>()
    }
}

/// The saved policy of TD3: the actor of [`Td3ActorCritic`] (the registry's `saved_policy`).
pub fn td3_saved_policy(
    info: &ModelInfo,
    rng: &mut nn::SeededRng,
) -> Result<(ParamSet, Box<dyn SavedPolicy>)> {
    let (obs_dim, act_dim, act_limit) = saved_box_sizes(info)?;
    let ac = Td3ActorCritic::new(obs_dim, act_dim, act_limit, &info.ac_kwargs, rng)?;
    Ok((ac.params().clone(), Box::new(ac.pi)))
}

/// SAC's actor-critic: a squashed-Gaussian actor `pi` and two Q-functions `q1`, `q2`.
pub struct SacActorCritic {
    pub pi: SquashedGaussianActor,
    pub q1: MlpQFunction,
    pub q2: MlpQFunction,
}

impl SacActorCritic {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        act_limit: f64,
        ac_kwargs: &AcKwargs,
        rng: &mut dyn rand::RngCore,
    ) -> candle_core::Result<Self> {
        let (hid, act) = (&ac_kwargs.hidden_sizes, ac_kwargs.activation);
        Ok(SacActorCritic {
            pi: SquashedGaussianActor::new(obs_dim, act_dim, hid, act, act_limit, rng)?,
            q1: MlpQFunction::new(obs_dim, act_dim, hid, act, rng)?,
            q2: MlpQFunction::new(obs_dim, act_dim, hid, act, rng)?,
        })
    }

    /// All parameters: `pi.*`, then `q1.*`, then `q2.*` (the saved layout).
    pub fn params(&self) -> ParamSet {
        let mut ps = ParamSet::new();
        ps.extend("pi", &self.pi.params);
        ps.extend("q1", &self.q1.params);
        ps.extend("q2", &self.q2.params);
        ps
    }

    /// The Q-functions' parameters, `q1.*` then `q2.*`: one optimizer steps both, and only they
    /// have targets.
    pub fn q_params(&self) -> ParamSet {
        let mut ps = ParamSet::new();
        ps.extend("q1", &self.q1.params);
        ps.extend("q2", &self.q2.params);
        ps
    }

    /// The parameter counts of pi, q1 and q2 (Spinning Up's `var_counts`).
    pub fn var_counts(&self) -> [(&'static str, usize); 3] {
        let (pi, q1, q2) = (&self.pi.params, &self.q1.params, &self.q2.params);
        [("pi", pi.numel()), ("q1", q1.numel()), ("q2", q2.numel())]
    }

    /// An action for one observation: the mean act_limit tanh(mu) when `deterministic`, else a
    /// sample a ~ pi(.|o).
    pub fn act(
        &self,
        obs: &[f32],
        deterministic: bool,
        rng: &mut dyn rand::RngCore,
    ) -> candle_core::Result<Vec<f32>> {
        let dist = self.pi.distribution(&obs_row(obs)?)?;
        let a = if deterministic {
            dist.mean_action()?
        } else {
            dist.rsample(rng)?.0
        };
        a.flatten_all()?.to_vec1::<f32>()
    }
}

/// The saved policy of SAC: the squashed Gaussian actor (the registry's `saved_policy`).
pub fn sac_saved_policy(
    info: &ModelInfo,
    rng: &mut nn::SeededRng,
) -> Result<(ParamSet, Box<dyn SavedPolicy>)> {
    let (obs_dim, act_dim, act_limit) = saved_box_sizes(info)?;
    let ac = SacActorCritic::new(obs_dim, act_dim, act_limit, &info.ac_kwargs, rng)?;
    Ok((ac.params(), Box::new(ac.pi)))
}

/// The mean action act_limit tanh(mu) when deterministic, else a sample.
impl SavedPolicy for SquashedGaussianActor {
    fn act(
        &self,
        obs: &[f32],
        deterministic: bool,
        rng: &mut dyn rand::RngCore,
    ) -> Result<Vec<f32>> {
        let dist = self.distribution(&obs_row(obs)?)?;
        let a = if deterministic {
            dist.mean_action()?
        } else {
            dist.rsample(rng)?.0
        };
        Ok(a.flatten_all()?.to_vec1::<f32>()?)
    }
}

/// Mean KL(pi_old || pi_theta) over the batch, analytically.
pub fn compute_kl(pi: &dyn Actor, obs: &Tensor, old: &DistParams) -> Result<Tensor> {
    let new = pi
        .distribution(obs)?
        .params()
        .ok_or_else(|| anyhow::anyhow!("trpo needs a policy distribution with an analytic KL (categorical or diagonal Gaussian)"))?;
    Ok(nn::kl(old, &new)?.mean_all()?)
}

/// The parameters of pi_old on the batch, as constants.
///
/// They are copied, not only detached: the Gaussian's `log_std` is the parameter tensor itself,
/// and a detached view shares its storage, so it would move with every `set_flat` below (the
/// finite-difference Hessian and the line search) and the KL would not see log_std change.
pub fn old_distribution(pi: &dyn Actor, obs: &Tensor) -> Result<DistParams> {
    let p = pi
        .distribution(obs)?
        .params()
        .ok_or_else(|| anyhow::anyhow!("trpo needs an analytic KL"))?;
    Ok(match p {
        DistParams::Categorical { logp_all } => DistParams::Categorical {
            logp_all: logp_all.copy()?.detach(),
        },
        DistParams::Gaussian { mu, log_std } => DistParams::Gaussian {
            mu: mu.copy()?.detach(),
            log_std: log_std.copy()?.detach(),
        },
    })
}

/// The gradient of the mean KL at the policy's parameters theta + shift.
fn kl_grad_at(
    pi: &dyn Actor,
    obs: &Tensor,
    old: &DistParams,
    theta: &[f32],
    shift: &[f32],
    eps: f32,
) -> Result<Vec<f32>> {
    let moved: Vec<f32> = theta.iter().zip(shift).map(|(t, s)| t + eps * s).collect();
    pi.params().set_flat(&moved)?;
    let grads = compute_kl(pi, obs, old)?.backward()?;
    Ok(pi.params().flat_grad(&grads)?)
}

/// Hessian-vector product of the mean KL at theta (where the policy must currently be), plus
/// damping: (H + damping I) v. Leaves the parameters at theta.
pub fn hessian_vector_product(
    pi: &dyn Actor,
    obs: &Tensor,
    old: &DistParams,
    v: &[f32],
    damping: f32,
) -> Result<Vec<f32>> {
    let theta = pi.params().flat()?;
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if norm == 0.0 {
        return Ok(vec![0.0; v.len()]);
    }
    // A step of length 1e-2 in parameter space keeps the O(eps^2) error and f32 round-off small.
    let eps = 1e-2 / norm;
    let gp = kl_grad_at(pi, obs, old, &theta, v, eps)?;
    let gm = kl_grad_at(pi, obs, old, &theta, v, -eps)?;
    pi.params().set_flat(&theta)?;
    Ok(gp
        .iter()
        .zip(&gm)
        .zip(v)
        .map(|((p, m), vi)| (p - m) / (2.0 * eps) + damping * vi)
        .collect())
}

/// Seed the test environment of an off-policy run before its first test episode: with no
/// `test_start_seed` it is seeded once with `seed + 10000` and then continues its own random
/// stream; with one, every test episode seeds its own start (see [`test_agent`]), so nothing is
/// done here.
pub fn seed_test_env(
    test_env: &mut dyn Env,
    seed: u64,
    test_start_seed: Option<u64>,
) -> Result<()> {
    if test_start_seed.is_none() {
        test_env.reset(Some(seed.wrapping_add(10_000)))?;
    }
    Ok(())
}

/// The test episodes at the end of an off-policy epoch: `episodes` episodes of `act` (the
/// deterministic or mean-action policy) on `test_env`, each cut at `max_ep_len` steps, storing
/// `TestEpRet` and `TestEpLen`. With `test_start_seed` B, episode j starts from
/// `test_env.reset(Some(B + j))`, the same start states every epoch; without, episode 0 from
/// `test_env.reset(first_seed)` and the others from `test_env.reset(None)`.
pub fn test_agent(
    test_env: &mut dyn Env,
    logger: &mut EpochLogger,
    episodes: usize,
    max_ep_len: usize,
    test_start_seed: Option<u64>,
    first_seed: Option<u64>,
    mut act: impl FnMut(&[f32]) -> Result<Action>,
) -> Result<()> {
    for j in 0..episodes {
        let seed = match test_start_seed {
            Some(b) => Some(b.wrapping_add(j as u64)),
            None => first_seed.filter(|_| j == 0),
        };
        let mut o = test_env.reset(seed)?;
        let (mut ep_ret, mut ep_len) = (0f64, 0usize);
        loop {
            let s = test_env.step(&act(&o)?)?;
            ep_ret += s.reward;
            ep_len += 1;
            o = s.obs;
            if s.terminated || s.truncated || ep_len == max_ep_len {
                break;
            }
        }
        logger.store("TestEpRet", &[ep_ret]);
        logger.store("TestEpLen", &[ep_len as f64]);
    }
    Ok(())
}
