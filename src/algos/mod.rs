//! The reference algorithms, one file each, written to read like their pseudocode.
//!
//! What they share lives here and in [`crate::logx`]: where a run writes (`RunOptions`, Spinning
//! Up's `logger_kwargs`), the actor-critic sizes (`AcKwargs`), saving the model, and the small
//! conversions between environment vectors and tensors.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::env::{Action, Env, Space};
use crate::logx::{EpochLogger, RowHook};
use crate::nn::{Activation, ParamSet};

pub mod ddpg;
pub mod pg_math;
pub mod policy;
pub mod ppo;
pub mod sac;
pub mod td3;
pub mod trpo;
pub mod vpg;

/// Makes a fresh environment (Spinning Up's `env_fn`).
pub type EnvFn<'a> = dyn Fn() -> anyhow::Result<Box<dyn Env>> + Sync + 'a;

/// Network sizes, Spinning Up's `ac_kwargs`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct AcKwargs {
    pub hidden_sizes: Vec<usize>,
    pub activation: Activation,
}

/// Where and how a run reports (Spinning Up's `logger_kwargs`, plus controls for the TUI).
#[derive(Default)]
pub struct RunOptions {
    /// `None` logs to the screen only.
    pub output_dir: Option<PathBuf>,
    pub exp_name: String,
    /// Print the epoch table (and the progress bar on a terminal).
    pub verbose: bool,
    /// Set to stop the run after the current epoch; finished epochs are kept.
    pub stop: Option<Arc<AtomicBool>>,
    /// Told about every epoch's row.
    pub hooks: Vec<RowHook>,
}

impl RunOptions {
    pub fn quiet(output_dir: Option<&Path>, exp_name: &str) -> RunOptions {
        RunOptions {
            output_dir: output_dir.map(Path::to_path_buf),
            exp_name: exp_name.to_string(),
            verbose: false,
            ..Default::default()
        }
    }

    pub fn stop_requested(&self) -> bool {
        self.stop.as_ref().is_some_and(|s| s.load(Ordering::Relaxed))
    }

    /// The run's logger, with the hooks moved into it.
    pub fn logger(&mut self) -> anyhow::Result<EpochLogger> {
        let mut logger = EpochLogger::new(self.output_dir.as_deref(), &self.exp_name)?;
        logger.verbose = self.verbose;
        for h in self.hooks.drain(..) {
            logger.add_hook(h);
        }
        Ok(logger)
    }
}

/// The rows every run returns, for tests and callers that want the numbers.
pub struct RunSummary {
    pub rows: Vec<Vec<(String, f64)>>,
}

impl RunSummary {
    /// The values of one column, epoch by epoch.
    pub fn column(&self, key: &str) -> Vec<f64> {
        self.rows
            .iter()
            .filter_map(|r| r.iter().find(|(k, _)| k == key).map(|(_, v)| *v))
            .collect()
    }

    /// Mean of the last `n` values of `key`.
    pub fn last_mean(&self, key: &str, n: usize) -> f64 {
        let c = self.column(key);
        let tail = &c[c.len().saturating_sub(n)..];
        tail.iter().sum::<f64>() / tail.len().max(1) as f64
    }
}

/// What `test-policy` needs to rebuild a saved model (`rs_save/model.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ModelInfo {
    pub algo: String,
    pub env: String,
    pub observation_space: Space,
    pub action_space: Space,
    pub ac_kwargs: AcKwargs,
    /// The epoch after which it was saved.
    pub epoch: usize,
}

/// Save `params` as `rs_save/model.safetensors` plus `rs_save/model.json`, both atomically.
/// With `itr`, the files are `model{itr}.*` and are kept beside the latest.
pub fn save_model(logger: &EpochLogger, params: &ParamSet, info: &ModelInfo, itr: Option<usize>) -> anyhow::Result<()> {
    let Some(dir) = logger.output_dir() else { return Ok(()) };
    let save_dir = dir.join("rs_save");
    std::fs::create_dir_all(&save_dir)?;
    let stem = match itr {
        Some(i) => format!("model{i}"),
        None => "model".to_string(),
    };
    let tmp = save_dir.join(format!(".{stem}.safetensors.tmp"));
    params.save(&tmp)?;
    std::fs::rename(&tmp, save_dir.join(format!("{stem}.safetensors")))?;
    crate::logx::write_atomic(&save_dir.join(format!("{stem}.json")), serde_json::to_string_pretty(info)?.as_bytes())?;
    Ok(())
}

/// A batch of one observation, shape [1, obs_dim].
pub fn obs_row(obs: &[f32]) -> candle_core::Result<Tensor> {
    Tensor::from_slice(obs, (1, obs.len()), &Device::Cpu)
}

/// The network's action vector as the environment's action.
pub fn to_action(space: &Space, a: &[f32]) -> Action {
    match space {
        Space::Discrete(_) => Action::Discrete(a.first().copied().unwrap_or(0.0).max(0.0) as usize),
        Space::Box { .. } => Action::Continuous(a.to_vec()),
    }
}

/// Box observations only: the networks take real vectors.
pub fn check_obs_space(space: &Space, algo: &str) -> anyhow::Result<usize> {
    crate::nn::obs_dim(space).map_err(|e| anyhow::anyhow!("{algo}: {e}"))
}

/// Discounted cumulative sums: y[t] = sum_{k>=0} discount^k x[t+k].
pub fn discount_cumsum(x: &[f32], discount: f32) -> Vec<f32> {
    let mut out = vec![0f32; x.len()];
    let mut acc = 0f32;
    for t in (0..x.len()).rev() {
        acc = x[t] + discount * acc;
        out[t] = acc;
    }
    out
}

/// A one-line progress bar for the current epoch, drawn on stderr when it is a terminal.
pub struct ProgressBar {
    enabled: bool,
    total: usize,
    last_drawn: usize,
}

impl ProgressBar {
    pub fn new(total: usize, verbose: bool) -> ProgressBar {
        use std::io::IsTerminal;
        ProgressBar { enabled: verbose && std::io::stderr().is_terminal(), total, last_drawn: 0 }
    }

    pub fn set(&mut self, done: usize, label: &str) {
        if !self.enabled || self.total == 0 {
            return;
        }
        let width = 40;
        let filled = done * width / self.total;
        if filled == self.last_drawn && done != self.total {
            return;
        }
        self.last_drawn = filled;
        eprint!("\r{label} [{}{}] {done}/{}", "#".repeat(filled), ".".repeat(width - filled), self.total);
        if done >= self.total {
            eprint!("\r{}\r", " ".repeat(width + label.len() + 24));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discount_cumsum_by_hand() {
        let y = discount_cumsum(&[1.0, 2.0, 3.0], 0.5);
        assert_eq!(y, vec![1.0 + 0.5 * 2.0 + 0.25 * 3.0, 2.0 + 0.5 * 3.0, 3.0]);
    }
}
