//! The on-policy buffer of VPG, TRPO and PPO: one epoch of experience, closed trajectory by
//! trajectory into GAE-lambda advantages and rewards-to-go.

use anyhow::Result;
use candle_core::{Device, Tensor};

use super::comm::{statistics_scalar, Comm};
use super::discount_cumsum;

/// Storage for one epoch of experience, with GAE-lambda advantages.
pub struct GaeBuffer {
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
}

/// One epoch's batch as tensors.
pub struct GaeBatch {
    pub obs: Tensor,
    pub act: Tensor,
    pub ret: Tensor,
    pub adv: Tensor,
    pub logp_old: Tensor,
}

impl GaeBuffer {
    pub fn new(obs_dim: usize, act_dim: usize, size: usize, gamma: f32, lam: f32) -> GaeBuffer {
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
        }
    }

    pub fn store(&mut self, obs: &[f32], act: &[f32], rew: f32, val: f32, logp: f32) {
        self.obs.extend_from_slice(obs);
        self.act.extend_from_slice(act);
        self.rew.push(rew);
        self.val.push(val);
        self.logp.push(logp);
    }

    /// Close the current trajectory. `last_val` is V(s_T) when it was cut off (time limit or end
    /// of epoch) and 0 when it terminated. Computes
    /// delta_t = r_t + gamma V(s_{t+1}) - V(s_t),  A_t = sum_l (gamma lam)^l delta_{t+l},
    /// and the rewards-to-go R_t = sum_l gamma^l r_{t+l} (with last_val appended), V's targets.
    pub fn finish_path(&mut self, last_val: f32) {
        let rews: Vec<f32> = self.rew[self.path_start..]
            .iter()
            .copied()
            .chain([last_val])
            .collect();
        let vals: Vec<f32> = self.val[self.path_start..]
            .iter()
            .copied()
            .chain([last_val])
            .collect();
        let deltas: Vec<f32> = (0..rews.len() - 1)
            .map(|t| rews[t] + self.gamma * vals[t + 1] - vals[t])
            .collect();
        self.adv
            .extend(discount_cumsum(&deltas, self.gamma * self.lam));
        let rtg = discount_cumsum(&rews, self.gamma);
        self.ret.extend_from_slice(&rtg[..rtg.len() - 1]);
        self.path_start = self.rew.len();
    }

    pub fn len(&self) -> usize {
        self.rew.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rew.is_empty()
    }

    /// The batch, with advantages normalised to mean 0 and std 1 over all workers' data
    /// (Spinning Up's `mpi_statistics_scalar`); empties the buffer.
    pub fn get(&mut self, comm: &dyn Comm) -> Result<GaeBatch> {
        let n = self.len();
        let (mean, std) = statistics_scalar(
            comm,
            &self.adv.iter().map(|&x| x as f64).collect::<Vec<_>>(),
        )?;
        let adv: Vec<f32> = self
            .adv
            .iter()
            .map(|&a| ((a as f64 - mean) / (std + 1e-8)) as f32)
            .collect();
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
