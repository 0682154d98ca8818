//! The reference algorithms, one file each, written to read like their pseudocode.
//!
//! What they share lives here and in [`crate::logx`]: where a run writes (`RunOptions`, Spinning
//! Up's `logger_kwargs`), the actor-critic sizes (`AcKwargs`), saving the model, and the small
//! conversions between environment vectors and tensors.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use anyhow::bail;
use candle_core::{Device, Tensor};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::env::{Action, Env, Space};
use crate::logx::{EpochLogger, RowHook};
use crate::nn::{Activation, ParamSet, SeededRng};
use checkpoint::Checkpoint;
use comm::Comm;

pub mod checkpoint;
pub mod comm;
pub mod core;
pub mod ddpg;
pub mod dqn;
pub mod pg_math;
pub mod policy;
pub mod policy_iteration;
pub mod ppo;
pub mod q_learning;
pub mod registry;
pub mod replay;
pub mod rollout;
pub mod sac;
pub mod sarsa;
pub mod tabular;
pub mod td3;
pub mod trpo;
pub mod value_iteration;
pub mod vpg;

/// Makes a fresh environment (Spinning Up's `env_fn`).
pub type EnvFn<'a> = dyn Fn() -> anyhow::Result<Box<dyn Env>> + Sync + 'a;

/// Network sizes, Spinning Up's `ac_kwargs`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct AcKwargs {
    /// Hidden layer sizes of every network, e.g. "[64,64]".
    pub hidden_sizes: Vec<usize>,
    /// Activation between layers: tanh, relu, elu, sigmoid, softplus, leaky_relu, identity.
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
        self.stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::Relaxed))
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

    /// The logger of a run that starts, or resumes from `resume`: then progress.txt is cut back
    /// to the epochs the checkpoint records and continued, and the summary starts with them.
    pub fn logger_for(&mut self, resume: Option<&Checkpoint>) -> anyhow::Result<EpochLogger> {
        let (Some(ck), Some(dir)) = (resume, self.output_dir.clone()) else {
            return self.logger();
        };
        if ck.info.epochs_done == 0 {
            return self.logger();
        }
        let (headers, rows) = checkpoint::truncate_progress(&dir, ck.info.epochs_done)?;
        let mut logger = EpochLogger::resume(&dir, &self.exp_name, headers)?;
        logger.verbose = self.verbose;
        logger.rows = rows;
        for h in self.hooks.drain(..) {
            logger.add_hook(h);
        }
        Ok(logger)
    }
}

/// How a run is carried out: by how many workers, and whether it continues from a checkpoint
/// (the `--cpu` and `--resume` flags of `spinup-tutor run`).
#[derive(Clone, Copy, Default)]
pub struct Exec<'a> {
    /// Data-parallel workers as threads of this process (0 or 1: one worker).
    pub cpu: usize,
    /// The workers' communicator when the caller has one, e.g. MPI processes under `mpirun`;
    /// it replaces `cpu`.
    pub comm: Option<&'a dyn Comm>,
    /// Continue the run in `RunOptions::output_dir` from its checkpoint.
    pub resume: bool,
    /// After every epoch, check that all workers hold identical parameters (for the tests).
    pub check_sync: bool,
    /// The environment name to record in checkpoints (as given to `env::make`, e.g.
    /// `gym:CartPole-v1`); by default the environment's id.
    pub env_name: Option<&'a str>,
}

impl Exec<'static> {
    /// One worker, from the start (what the tests and graders use).
    pub const fn single() -> Exec<'static> {
        Exec {
            cpu: 1,
            comm: None,
            resume: false,
            check_sync: false,
            env_name: None,
        }
    }
}

/// What one worker's run of an algorithm gets besides its config.
pub struct Worker<'a> {
    pub comm: &'a dyn Comm,
    /// The checkpoint to continue from.
    pub resume: Option<&'a Checkpoint>,
    pub check_sync: bool,
    pub env_name: Option<&'a str>,
}

impl Worker<'static> {
    /// A run by one worker, from the start.
    pub fn single() -> Worker<'static> {
        Worker {
            comm: &comm::SingleComm,
            resume: None,
            check_sync: false,
            env_name: None,
        }
    }
}

impl Worker<'_> {
    /// The environment name checkpoints record.
    pub fn env_name<'e>(&'e self, env: &'e dyn Env) -> &'e str {
        self.env_name.unwrap_or(env.id())
    }
}

/// Run `body` on the workers `exec` asks for. Worker 0 gets `opts` and alone writes files and
/// prints; the others run quietly. With `exec.resume` every worker starts from the checkpoint in
/// `opts.output_dir`, once it is checked to be of this very run: algorithm `algo`, the
/// environment `env_fn` makes, the same number of workers and the same `config`.
pub fn launch<F>(
    algo: &str,
    config: &serde_json::Value,
    env_fn: &EnvFn,
    opts: RunOptions,
    exec: &Exec,
    body: F,
) -> anyhow::Result<RunSummary>
where
    F: Fn(Worker<'_>, RunOptions) -> anyhow::Result<RunSummary> + Sync,
{
    let workers = match exec.comm {
        Some(c) => c.size(),
        None => exec.cpu.max(1),
    };
    let resume = match (exec.resume, &opts.output_dir) {
        (false, _) => None,
        (true, None) => anyhow::bail!("--resume needs the run's directory"),
        (true, Some(dir)) => {
            let ck = Checkpoint::load(dir)?.ok_or_else(|| {
                anyhow::anyhow!("{} has no checkpoint to resume from", dir.display())
            })?;
            let env_name = match exec.env_name {
                Some(n) => n.to_string(),
                None => env_fn()?.id().to_string(),
            };
            ck.check_matches(algo, &env_name, workers, config)?;
            if ck.info.epochs_done >= ck.info.epochs {
                anyhow::bail!(
                    "cannot resume: the run in {} has finished all its {} epochs",
                    dir.display(),
                    ck.info.epochs
                );
            }
            Some(ck)
        }
    };
    let (resume, check_sync, env_name) = (resume.as_ref(), exec.check_sync, exec.env_name);
    if let Some(comm) = exec.comm {
        let opts = if comm.rank() == 0 {
            opts
        } else {
            RunOptions::default()
        };
        return body(
            Worker {
                comm,
                resume,
                check_sync,
                env_name,
            },
            opts,
        );
    }
    let root_opts = std::sync::Mutex::new(Some(opts));
    comm::run_threads(workers, |comm| {
        let opts = if comm.rank() == 0 {
            root_opts
                .lock()
                .ok()
                .and_then(|mut o| o.take())
                .unwrap_or_default()
        } else {
            RunOptions::default()
        };
        body(
            Worker {
                comm,
                resume,
                check_sync,
                env_name,
            },
            opts,
        )
    })
}

/// The seed of worker `rank`, as Spinning Up's `seed += 10000 * proc_id()`.
pub fn worker_seed(seed: u64, rank: usize) -> u64 {
    seed.wrapping_add(10_000 * rank as u64)
}

/// The random generator of one worker in one epoch of an on-policy algorithm.
///
/// Every random number worker `rank` draws in epoch `epoch` (its actions, and the seed of the
/// environment's reset at the start of the epoch) comes from ChaCha stream `epoch + 1` of its
/// seed `seed + 10000 * rank`; stream 0 initialises the networks. So no generator state has to be
/// saved in a checkpoint: a resumed run draws exactly what the interrupted run would have drawn.
pub fn epoch_rng(seed: u64, rank: usize, epoch: usize) -> SeededRng {
    let mut rng = crate::nn::seeded_rng(worker_seed(seed, rank));
    rng.set_stream(epoch as u64 + 1);
    rng
}

/// The rows every run returns, for tests and callers that want the numbers.
#[derive(Clone, Debug, Default)]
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

/// A policy rebuilt from a run's saved model (`test-policy`): its action for one observation;
/// `deterministic` takes the distribution's mode.
pub trait SavedPolicy {
    fn act(
        &self,
        obs: &[f32],
        deterministic: bool,
        rng: &mut dyn rand::RngCore,
    ) -> anyhow::Result<Vec<f32>>;
}

/// Rebuilds an algorithm's policy from its `model.json`: the parameters to fill from
/// `model.safetensors` (every saved name) and the policy (the registry's `saved_policy`).
pub type SavedPolicyFn =
    fn(&ModelInfo, &mut SeededRng) -> anyhow::Result<(ParamSet, Box<dyn SavedPolicy>)>;

/// DDPG's and TD3's policy: a = act_limit tanh(MLP(o)), deterministic anyway.
impl SavedPolicy for crate::nn::MlpDetActor {
    fn act(&self, obs: &[f32], _: bool, _: &mut dyn rand::RngCore) -> anyhow::Result<Vec<f32>> {
        Ok(self
            .forward(&obs_row(obs)?)?
            .flatten_all()?
            .to_vec1::<f32>()?)
    }
}

/// A saved off-policy model's observation size, action size and action limit.
pub fn saved_box_sizes(info: &ModelInfo) -> anyhow::Result<(usize, usize, f64)> {
    let obs_dim = crate::nn::obs_dim(&info.observation_space).map_err(anyhow::Error::msg)?;
    let (act_dim, act_limit) =
        crate::nn::box_action(&info.action_space, &info.algo).map_err(anyhow::Error::msg)?;
    Ok((obs_dim, act_dim, act_limit))
}

/// Save `params` as `rs_save/model.safetensors` plus `rs_save/model.json`, both atomically.
/// With `itr`, the files are `model{itr}.*` and are kept beside the latest.
pub fn save_model(
    logger: &EpochLogger,
    params: &ParamSet,
    info: &ModelInfo,
    itr: Option<usize>,
) -> anyhow::Result<()> {
    let Some(dir) = logger.output_dir() else {
        return Ok(());
    };
    let save_dir = dir.join("rs_save");
    std::fs::create_dir_all(&save_dir)?;
    let stem = match itr {
        Some(i) => format!("model{i}"),
        None => "model".to_string(),
    };
    let tmp = save_dir.join(format!(".{stem}.safetensors.tmp"));
    params.save(&tmp)?;
    // The safetensors writer creates its file private (0600); give it the mode the run's other
    // files have.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&tmp, std::fs::Permissions::from_mode(0o644))?;
    }
    std::fs::rename(&tmp, save_dir.join(format!("{stem}.safetensors")))?;
    crate::logx::write_atomic(
        &save_dir.join(format!("{stem}.json")),
        serde_json::to_string_pretty(info)?.as_bytes(),
    )?;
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

/// The action space's dimension and limit; the actor's tanh output is scaled by the limit.
pub fn action_bounds(space: &Space, algo: &str) -> anyhow::Result<(usize, f64)> {
    let (act_dim, act_limit) = crate::nn::box_action(space, algo).map_err(anyhow::Error::msg)?;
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
pub fn random_action(space: &Space, rng: &mut impl Rng) -> Vec<f32> {
    match space {
        Space::Box { low, high, .. } => low
            .iter()
            .zip(high)
            .map(|(l, h)| l + (h - l) * rng.random::<f32>())
            .collect(),
        Space::Discrete(_) => vec![0.0],
    }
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
        ProgressBar {
            enabled: verbose && std::io::stderr().is_terminal(),
            total,
            last_drawn: 0,
        }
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
        eprint!(
            "\r{label} [{}{}] {done}/{}",
            "#".repeat(filled),
            ".".repeat(width - filled),
            self.total
        );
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
