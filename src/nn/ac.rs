//! Actor-critic modules with Spinning Up's structure and defaults.
//!
//! On-policy (VPG, TRPO, PPO): a stochastic actor `pi` (categorical for Discrete action spaces,
//! diagonal Gaussian with a state-independent `log_std` for Box) and a value critic `v`.
//! Off-policy (DDPG, TD3, SAC): a deterministic (or squashed-Gaussian) actor and Q-functions that
//! take concat(obs, act) and return one value per row.

use candle_core::{Device, Result, Tensor, D};
use rand::RngCore;

use super::distributions::{log_softmax_row, sample_index, LOG_2PI};
use super::{Activation, Categorical, DiagGaussian, Distribution, Mlp, ParamSet, SquashedGaussian};
use crate::env::Space;
use rand_distr::{Distribution as _, StandardNormal};

/// A stochastic policy: observations in, distribution over actions out.
pub trait Actor: Send {
    fn distribution(&self, obs: &Tensor) -> Result<Box<dyn Distribution>>;
    fn params(&self) -> &ParamSet;

    /// a ~ pi(.|s) for one observation, with log pi(a|s), no gradients. By default through
    /// `distribution`; the MLP actors compute it directly, since acting happens once per
    /// environment step and a batch of one gains nothing from tensors.
    fn sample_one(&self, obs: &[f32], rng: &mut dyn RngCore) -> Result<(Vec<f32>, f32)> {
        let o = Tensor::from_slice(obs, (1, obs.len()), &Device::Cpu)?;
        let dist = self.distribution(&o)?;
        let a = dist.sample(rng)?;
        let logp = dist.log_prob(&a)?.to_vec1::<f32>()?[0];
        Ok((a.flatten_all()?.to_vec1::<f32>()?, logp))
    }
}

/// Categorical policy: logits = MLP(obs).
pub struct MlpCategoricalActor {
    pub logits_net: Mlp,
    params: ParamSet,
}

impl MlpCategoricalActor {
    pub fn new(
        obs_dim: usize,
        n_acts: usize,
        hidden: &[usize],
        act: Activation,
        rng: &mut dyn RngCore,
    ) -> Result<Self> {
        let mut params = ParamSet::new();
        let sizes = [&[obs_dim][..], hidden, &[n_acts]].concat();
        let logits_net = Mlp::new(
            &mut params,
            "logits_net",
            &sizes,
            act,
            Activation::Identity,
            rng,
        )?;
        Ok(MlpCategoricalActor { logits_net, params })
    }
}

impl Actor for MlpCategoricalActor {
    fn distribution(&self, obs: &Tensor) -> Result<Box<dyn Distribution>> {
        Ok(Box::new(Categorical::new(self.logits_net.forward(obs)?)?))
    }
    fn params(&self) -> &ParamSet {
        &self.params
    }
    // The same draw as `Categorical::sample`; log pi(a|s) = [log softmax(logits)]_a.
    fn sample_one(&self, obs: &[f32], rng: &mut dyn RngCore) -> Result<(Vec<f32>, f32)> {
        let logp_all = log_softmax_row(&self.logits_net.forward_one(obs)?);
        let probs: Vec<f32> = logp_all.iter().map(|l| l.exp()).collect();
        let a = sample_index(&probs, rng);
        Ok((vec![a as f32], logp_all[a]))
    }
}

/// Diagonal Gaussian policy: mu = MLP(obs), log_std a free parameter vector initialised to -0.5.
pub struct MlpGaussianActor {
    pub mu_net: Mlp,
    pub log_std: candle_core::Var,
    params: ParamSet,
}

impl MlpGaussianActor {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        act: Activation,
        rng: &mut dyn RngCore,
    ) -> Result<Self> {
        let mut params = ParamSet::new();
        let log_std = params.add("log_std", vec![-0.5; act_dim], &[act_dim])?;
        let sizes = [&[obs_dim][..], hidden, &[act_dim]].concat();
        let mu_net = Mlp::new(
            &mut params,
            "mu_net",
            &sizes,
            act,
            Activation::Identity,
            rng,
        )?;
        Ok(MlpGaussianActor {
            mu_net,
            log_std,
            params,
        })
    }
}

impl Actor for MlpGaussianActor {
    fn distribution(&self, obs: &Tensor) -> Result<Box<dyn Distribution>> {
        Ok(Box::new(DiagGaussian::new(
            self.mu_net.forward(obs)?,
            self.log_std.as_tensor().clone(),
        )))
    }
    fn params(&self) -> &ParamSet {
        &self.params
    }
    // a = mu + sigma z with z ~ N(0, I) drawn as `DiagGaussian::sample` draws it;
    // log pi(a|s) = sum_i [-z_i^2 / 2 - log sigma_i] - k/2 log 2 pi.
    fn sample_one(&self, obs: &[f32], rng: &mut dyn RngCore) -> Result<(Vec<f32>, f32)> {
        let mu = self.mu_net.forward_one(obs)?;
        let log_std = self.log_std.as_tensor().to_vec1::<f32>()?;
        let mut a = Vec::with_capacity(mu.len());
        let mut logp = -0.5 * mu.len() as f32 * LOG_2PI as f32;
        for (m, ls) in mu.iter().zip(&log_std) {
            let z: f32 = StandardNormal.sample(&mut *rng);
            let std = ls.exp();
            let ai = m + z * std;
            let zs = (ai - m) / std;
            logp += -0.5 * zs * zs - ls;
            a.push(ai);
        }
        Ok((a, logp))
    }
}

/// V(s) = MLP(obs), shape [batch].
pub struct MlpCritic {
    pub v_net: Mlp,
    pub params: ParamSet,
}

impl MlpCritic {
    pub fn new(
        obs_dim: usize,
        hidden: &[usize],
        act: Activation,
        rng: &mut dyn RngCore,
    ) -> Result<Self> {
        let mut params = ParamSet::new();
        let sizes = [&[obs_dim][..], hidden, &[1]].concat();
        let v_net = Mlp::new(&mut params, "v_net", &sizes, act, Activation::Identity, rng)?;
        Ok(MlpCritic { v_net, params })
    }

    pub fn forward(&self, obs: &Tensor) -> Result<Tensor> {
        self.v_net.forward(obs)?.squeeze(D::Minus1)
    }

    /// V(s) for one observation, without gradients.
    pub fn value_one(&self, obs: &[f32]) -> Result<f32> {
        Ok(self.v_net.forward_one(obs)?[0])
    }
}

/// Observation dimension of a Box space (Discrete observations are not supported).
pub fn obs_dim(space: &Space) -> std::result::Result<usize, String> {
    match space {
        Space::Box { .. } => Ok(space.flat_dim()),
        Space::Discrete(_) => {
            Err("the environment's observations are Discrete (one whole number, as in FrozenLake or Taxi), and the \
                 networks here take a vector of numbers (a Box space), as in Spinning Up. Choose \
                 an environment with Box observations, e.g. CartPole-v1 or Acrobot-v1 (discrete \
                 actions) or Pendulum-v1 (continuous)"
                .into())
        }
    }
}

/// The on-policy actor-critic: `pi` and `v`.
pub struct MlpActorCritic {
    pub pi: Box<dyn Actor>,
    pub v: MlpCritic,
}

/// One step of acting: the sampled action, V(s) and log pi(a|s), for one observation.
pub struct ActStep {
    pub a: Vec<f32>,
    pub v: f32,
    pub logp: f32,
}

impl MlpActorCritic {
    /// Spinning Up's `MLPActorCritic`: Gaussian actor for Box actions, categorical for Discrete.
    pub fn new(
        obs_space: &Space,
        act_space: &Space,
        hidden: &[usize],
        act: Activation,
        rng: &mut dyn RngCore,
    ) -> Result<Self> {
        let od = obs_dim(obs_space).map_err(candle_core::Error::msg)?;
        let pi: Box<dyn Actor> = match act_space {
            Space::Discrete(n) => Box::new(MlpCategoricalActor::new(od, *n, hidden, act, rng)?),
            Space::Box { .. } => Box::new(MlpGaussianActor::new(
                od,
                act_space.flat_dim(),
                hidden,
                act,
                rng,
            )?),
        };
        let v = MlpCritic::new(od, hidden, act, rng)?;
        Ok(MlpActorCritic { pi, v })
    }

    /// Sample a ~ pi(.|o) and evaluate V(o) and log pi(a|o), without gradients.
    pub fn step(&self, obs: &[f32], rng: &mut dyn RngCore) -> Result<ActStep> {
        let (a, logp) = self.pi.sample_one(obs, rng)?;
        let v = self.v.value_one(obs)?;
        Ok(ActStep { a, v, logp })
    }

    /// The action only; `deterministic` takes the mode of the distribution.
    pub fn act(&self, obs: &[f32], deterministic: bool, rng: &mut dyn RngCore) -> Result<Vec<f32>> {
        let o = Tensor::from_slice(obs, (1, obs.len()), &Device::Cpu)?;
        let dist = self.pi.distribution(&o)?;
        let a = if deterministic {
            dist.mode()?
        } else {
            dist.sample(rng)?
        };
        a.flatten_all()?.to_vec1::<f32>()
    }

    /// All parameters, `pi.*` then `v.*`, for saving.
    pub fn params(&self) -> ParamSet {
        let mut ps = ParamSet::new();
        ps.extend("pi", self.pi.params());
        ps.extend("v", &self.v.params);
        ps
    }
}

/// Deterministic actor for DDPG/TD3: a = act_limit * tanh(MLP(obs)).
pub struct MlpDetActor {
    pub pi_net: Mlp,
    pub act_limit: f64,
    pub params: ParamSet,
}

impl MlpDetActor {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        act: Activation,
        act_limit: f64,
        rng: &mut dyn RngCore,
    ) -> Result<Self> {
        let mut params = ParamSet::new();
        let sizes = [&[obs_dim][..], hidden, &[act_dim]].concat();
        let pi_net = Mlp::new(&mut params, "pi_net", &sizes, act, Activation::Tanh, rng)?;
        Ok(MlpDetActor {
            pi_net,
            act_limit,
            params,
        })
    }

    pub fn forward(&self, obs: &Tensor) -> Result<Tensor> {
        self.pi_net.forward(obs)? * self.act_limit
    }
}

/// Q(s, a) = MLP(concat(obs, act)), shape [batch].
pub struct MlpQFunction {
    pub q_net: Mlp,
    pub params: ParamSet,
}

impl MlpQFunction {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        act: Activation,
        rng: &mut dyn RngCore,
    ) -> Result<Self> {
        let mut params = ParamSet::new();
        let sizes = [&[obs_dim + act_dim][..], hidden, &[1]].concat();
        let q_net = Mlp::new(&mut params, "q_net", &sizes, act, Activation::Identity, rng)?;
        Ok(MlpQFunction { q_net, params })
    }

    pub fn forward(&self, obs: &Tensor, act: &Tensor) -> Result<Tensor> {
        let x = Tensor::cat(&[obs, act], D::Minus1)?;
        self.q_net.forward(&x)?.squeeze(D::Minus1)
    }

    /// Q(s, a) with Q's parameters held constant: gradients reach `obs` and `act` only (the
    /// policy steps of DDPG, TD3 and SAC).
    pub fn forward_frozen(&self, obs: &Tensor, act: &Tensor) -> Result<Tensor> {
        let x = Tensor::cat(&[obs, act], D::Minus1)?;
        self.q_net.forward_frozen(&x)?.squeeze(D::Minus1)
    }
}

/// SAC's actor: a shared MLP body, then linear heads for mu and log_std.
pub struct SquashedGaussianActor {
    /// None when there are no hidden layers.
    pub net: Option<Mlp>,
    pub mu_layer: super::Linear,
    pub log_std_layer: super::Linear,
    pub act_limit: f64,
    pub params: ParamSet,
}

impl SquashedGaussianActor {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        act: Activation,
        act_limit: f64,
        rng: &mut dyn RngCore,
    ) -> Result<Self> {
        let mut params = ParamSet::new();
        let sizes = [&[obs_dim][..], hidden].concat();
        // The body ends with the activation too: its output feeds the two heads.
        let net = if hidden.is_empty() {
            None
        } else {
            Some(Mlp::new(&mut params, "net", &sizes, act, act, rng)?)
        };
        let last = *hidden.last().unwrap_or(&obs_dim);
        let mu_layer = super::Linear::new(&mut params, "mu_layer", last, act_dim, rng)?;
        let log_std_layer = super::Linear::new(&mut params, "log_std_layer", last, act_dim, rng)?;
        Ok(SquashedGaussianActor {
            net,
            mu_layer,
            log_std_layer,
            act_limit,
            params,
        })
    }

    pub fn distribution(&self, obs: &Tensor) -> Result<SquashedGaussian> {
        let h = match &self.net {
            Some(net) => net.forward(obs)?,
            None => obs.clone(),
        };
        SquashedGaussian::new(
            self.mu_layer.forward(&h)?,
            self.log_std_layer.forward(&h)?,
            self.act_limit,
        )
    }
}

/// Action dimension and limit of a Box action space (the off-policy algorithms need one).
pub fn box_action(space: &Space, algo: &str) -> std::result::Result<(usize, f64), String> {
    match space {
        Space::Box { high, .. } => Ok((space.flat_dim(), high.first().copied().unwrap_or(1.0) as f64)),
        Space::Discrete(n) => Err(format!(
            "{algo} needs a continuous (Box) action space, but this environment has Discrete({n}) actions; \
             try vpg, trpo or ppo, or a continuous env such as Pendulum-v1"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::seeded_rng;

    /// The one-observation path draws the same action as the tensor path from the same random
    /// numbers, and gives the same log-probability and value up to rounding.
    #[test]
    fn one_observation_step_matches_the_batch_path() {
        let obs = [0.3f32, -1.2, 0.05, 2.0];
        for act_space in [Space::Discrete(3), Space::uniform_box(-2.0, 2.0, 2)] {
            let ac = MlpActorCritic::new(
                &Space::uniform_box(-5.0, 5.0, 4),
                &act_space,
                &[16, 8],
                Activation::Tanh,
                &mut seeded_rng(4),
            )
            .unwrap();
            let o = Tensor::from_slice(&obs, (1, 4), &Device::Cpu).unwrap();
            for seed in 0..20 {
                let step = ac.step(&obs, &mut seeded_rng(seed)).unwrap();
                let dist = ac.pi.distribution(&o).unwrap();
                let a = dist.sample(&mut seeded_rng(seed)).unwrap();
                let logp = dist.log_prob(&a).unwrap().to_vec1::<f32>().unwrap()[0];
                let want = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                assert_eq!(step.a.len(), want.len());
                for (x, y) in step.a.iter().zip(&want) {
                    assert!((x - y).abs() < 1e-5, "{act_space:?}: {x} vs {y}");
                }
                assert!((step.logp - logp).abs() < 1e-5, "{} vs {logp}", step.logp);
                let v = ac.v.forward(&o).unwrap().to_vec1::<f32>().unwrap()[0];
                assert!((step.v - v).abs() < 1e-5);
            }
        }
        // A wrong observation size is an error, not a panic.
        let ac = MlpActorCritic::new(
            &Space::uniform_box(-5.0, 5.0, 4),
            &Space::Discrete(2),
            &[8],
            Activation::Relu,
            &mut seeded_rng(0),
        )
        .unwrap();
        assert!(ac.step(&[0.0; 3], &mut seeded_rng(0)).is_err());
    }
}
