//! The on-policy buffer of VPG, TRPO and PPO: one epoch of experience, closed trajectory by
//! trajectory into GAE-lambda advantages and rewards-to-go; and the exercise hooks the three share.

use anyhow::{bail, Result};
use candle_core::{Device, Tensor};

use super::comm::{statistics_scalar, Comm};
use super::{discount_cumsum, AcKwargs};
use crate::env::Space;
use crate::nn::{self, Actor, MlpActorCritic, MlpCritic};

/// Builds the policy network from the observation space, the action space and `ac_kwargs`
/// (exercise 1.2 plugs in the learner's actor); the critic is always an MLP.
pub type ActorFn = dyn Fn(&Space, &Space, &AcKwargs, &mut nn::SeededRng) -> candle_core::Result<Box<dyn Actor>>
    + Send
    + Sync;

/// Closes one path: (rewards, length n; values, length n + 1: V(s_0..s_{n-1}) then the
/// bootstrap value; gamma; lam) -> (advantages, rewards-to-go), one of each per step.
pub type FinishPathFn = dyn Fn(&[f32], &[f32], f32, f32) -> (Vec<f32>, Vec<f32>) + Send + Sync;

/// Normalises the advantages of one worker's buffer.
pub type NormalizeFn = dyn Fn(&[f32]) -> Vec<f32> + Send + Sync;

/// The exercise hooks of VPG, TRPO and PPO, used only by the graders: each replaces our own part
/// when given (all none by default).
#[derive(Clone, Copy, Default)]
pub struct OnPolicyHooks<'a> {
    /// Builds the policy network instead of Spinning Up's MLP actor.
    pub actor: Option<&'a ActorFn>,
    /// Computes a path's advantages and rewards-to-go instead of [`gae_finish_path`].
    pub finish_path: Option<&'a FinishPathFn>,
    /// Normalises the advantages instead of the mean/std over all workers' data.
    pub normalize: Option<&'a NormalizeFn>,
}

impl OnPolicyHooks<'_> {
    /// The actor-critic: the hook's actor (or Spinning Up's MLP actor) and an MLP critic.
    pub fn actor_critic(
        &self,
        obs_space: &Space,
        act_space: &Space,
        ac_kwargs: &AcKwargs,
        rng: &mut nn::SeededRng,
    ) -> Result<MlpActorCritic> {
        let (hid, act) = (&ac_kwargs.hidden_sizes, ac_kwargs.activation);
        Ok(match self.actor {
            None => MlpActorCritic::new(obs_space, act_space, hid, act, rng)?,
            Some(f) => MlpActorCritic {
                pi: f(obs_space, act_space, ac_kwargs, rng)?,
                v: MlpCritic::new(
                    nn::obs_dim(obs_space).map_err(anyhow::Error::msg)?,
                    hid,
                    act,
                    rng,
                )?,
            },
        })
    }
}

/// GAE-lambda for one path, with `vals[n]` the bootstrap value:
/// delta_t = r_t + gamma V(s_{t+1}) - V(s_t),  A_t = sum_l (gamma lam)^l delta_{t+l},
/// and the rewards-to-go R_t = sum_l gamma^l r_{t+l} (with the bootstrap value appended).
pub fn gae_finish_path(rews: &[f32], vals: &[f32], gamma: f32, lam: f32) -> (Vec<f32>, Vec<f32>) {
    let n = rews.len();
    let deltas: Vec<f32> = (0..n)
        .map(|t| rews[t] + gamma * vals[t + 1] - vals[t])
        .collect();
    let rews: Vec<f32> = rews.iter().copied().chain([vals[n]]).collect();
    let mut rtg = discount_cumsum(&rews, gamma);
    rtg.truncate(n);
    (discount_cumsum(&deltas, gamma * lam), rtg)
}

/// Storage for one epoch of experience, with GAE-lambda advantages.
pub struct GaeBuffer<'h> {
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    val: Vec<f32>,
    logp: Vec<f32>,
    adv: Vec<f32>,
    ret: Vec<f32>,
    obs_dim: usize,
    act_dim: usize,
    gamma: f32,
    lam: f32,
    path_start: usize,
    finish: Option<&'h FinishPathFn>,
    normalize: Option<&'h NormalizeFn>,
}

/// One epoch's batch as tensors.
pub struct GaeBatch {
    pub obs: Tensor,
    pub act: Tensor,
    pub ret: Tensor,
    pub adv: Tensor,
    pub logp_old: Tensor,
}

impl<'h> GaeBuffer<'h> {
    pub fn new(obs_dim: usize, act_dim: usize, size: usize, gamma: f32, lam: f32) -> Self {
        GaeBuffer {
            obs: Vec::with_capacity(size * obs_dim),
            act: Vec::with_capacity(size * act_dim),
            rew: Vec::with_capacity(size),
            val: Vec::with_capacity(size),
            logp: Vec::with_capacity(size),
            adv: Vec::with_capacity(size),
            ret: Vec::with_capacity(size),
            obs_dim,
            act_dim,
            gamma,
            lam,
            path_start: 0,
            finish: None,
            normalize: None,
        }
    }

    /// The buffer that closes paths and normalises advantages with `hooks`' functions when given.
    pub fn with_hooks(mut self, hooks: &OnPolicyHooks<'h>) -> Self {
        (self.finish, self.normalize) = (hooks.finish_path, hooks.normalize);
        self
    }

    pub fn store(&mut self, obs: &[f32], act: &[f32], rew: f32, val: f32, logp: f32) {
        self.obs.extend_from_slice(obs);
        self.act.extend_from_slice(act);
        self.rew.push(rew);
        self.val.push(val);
        self.logp.push(logp);
    }

    /// Close the current trajectory. `last_val` is V(s_T) when it was cut off (time limit or end
    /// of epoch) and 0 when it terminated; see [`gae_finish_path`].
    pub fn finish_path(&mut self, last_val: f32) -> Result<()> {
        let rews = &self.rew[self.path_start..];
        let vals: Vec<f32> = self.val[self.path_start..]
            .iter()
            .copied()
            .chain([last_val])
            .collect();
        let (adv, ret) = match self.finish {
            None => gae_finish_path(rews, &vals, self.gamma, self.lam),
            Some(f) => f(rews, &vals, self.gamma, self.lam),
        };
        let n = rews.len();
        if adv.len() != n || ret.len() != n {
            bail!(
                "finish_path returned {} advantages and {} rewards-to-go for a path of {n} steps: one of each per step",
                adv.len(),
                ret.len()
            );
        }
        self.adv.extend(adv);
        self.ret.extend(ret);
        self.path_start = self.rew.len();
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.rew.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rew.is_empty()
    }

    /// The batch, with advantages normalised to mean 0 and std 1 over all workers' data
    /// (Spinning Up's `mpi_statistics_scalar`), or by the hook; empties the buffer.
    pub fn get(&mut self, comm: &dyn Comm) -> Result<GaeBatch> {
        let n = self.len();
        let adv: Vec<f32> = match self.normalize {
            Some(f) => f(&self.adv),
            None => {
                let adv64: Vec<f64> = self.adv.iter().map(|&x| x as f64).collect();
                let (mean, std) = statistics_scalar(comm, &adv64)?;
                adv64
                    .iter()
                    .map(|&a| ((a - mean) / (std + 1e-8)) as f32)
                    .collect()
            }
        };
        if adv.len() != n {
            bail!(
                "normalize returned {} advantages for a buffer of {n}: one per step",
                adv.len()
            );
        }
        let dev = &Device::Cpu;
        // Always [n, act_dim]: a 1-D Box action of shape [n] would broadcast against the mean
        // [n, 1] into [n, n] (Categorical::log_prob flattens its indices, so [n, 1] suits it too).
        let act = Tensor::from_slice(&self.act, (n, self.act_dim), dev)?;
        let batch = GaeBatch {
            obs: Tensor::from_slice(&self.obs, (n, self.obs_dim), dev)?,
            act,
            ret: Tensor::from_slice(&self.ret, n, dev)?,
            adv: Tensor::from_vec(adv, n, dev)?,
            logp_old: Tensor::from_slice(&self.logp, n, dev)?,
        };
        for v in [
            &mut self.obs,
            &mut self.act,
            &mut self.rew,
            &mut self.val,
            &mut self.logp,
            &mut self.adv,
            &mut self.ret,
        ] {
            v.clear();
        }
        self.path_start = 0;
        Ok(batch)
    }
}
