//! The replay buffer of the off-policy algorithms (DDPG, TD3, SAC): a FIFO store of transitions
//! (s, a, r, s', d) sampled uniformly into minibatches, with its checkpointing.

use anyhow::{bail, Result};
use candle_core::{Device, Tensor};
use rand::Rng;

use super::checkpoint::{Checkpoint, RunState, Saved};
use crate::nn::{Adam, ParamSet, SeededRng};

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

/// The buffer in a checkpoint (its arrays are always `replay.*`, whatever the name).
impl Saved for ReplayBuffer {
    fn save(&self, _name: &str, ck: &mut Checkpoint) -> Result<()> {
        self.save_to(ck);
        Ok(())
    }
    fn restore(&mut self, _name: &str, ck: &Checkpoint) -> Result<()> {
        ReplayBuffer::restore(self, ck)
    }
}

/// What a checkpoint of DDPG, TD3 or SAC keeps: the networks and their targets, both optimizers,
/// the replay buffer, the random generator and SAC's log alpha with its optimizer.
pub struct OffPolicyState {
    pub ac: ParamSet,
    pub ac_targ: ParamSet,
    pub pi_optimizer: Adam,
    pub q_optimizer: Adam,
    pub replay_buffer: ReplayBuffer,
    pub rng: SeededRng,
    /// SAC's log alpha and its optimizer (`None` for DDPG and TD3).
    pub alpha: Option<(ParamSet, Adam)>,
}

impl RunState for OffPolicyState {
    fn parts(&mut self) -> Vec<(&'static str, &mut dyn Saved)> {
        let mut parts: Vec<(&'static str, &mut dyn Saved)> = vec![
            ("ac", &mut self.ac),
            ("ac_targ", &mut self.ac_targ),
            ("pi_optimizer", &mut self.pi_optimizer),
            ("q_optimizer", &mut self.q_optimizer),
            ("replay", &mut self.replay_buffer),
            ("rng", &mut self.rng),
        ];
        if let Some((log_alpha, alpha_optimizer)) = &mut self.alpha {
            parts.push(("log_alpha", log_alpha));
            parts.push(("alpha_optimizer", alpha_optimizer));
        }
        parts
    }
}

#[cfg(test)]
#[path = "tests/replay.rs"]
mod tests;
