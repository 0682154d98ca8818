//! Tabular SARSA: on-policy TD control. The loop of [`super::q_learning`], with the target of
//! the action the epsilon-greedy policy really takes next:
//!
//! $$ Q(s,a) \leftarrow Q(s,a) + \alpha \big[ r + \gamma (1 - d) Q(s',a') - Q(s,a) \big] $$
//!
//! So SARSA learns the values of the exploring policy itself. On the cliff walk with a fixed
//! epsilon this is the classic contrast: Q-learning's greedy path runs along the cliff edge (the
//! optimal path) but its exploring agent falls off now and then, while SARSA learns that
//! exploring next to the edge is costly and takes a safer path, with a higher return while it
//! explores. Same hyperparameters, columns, value map and saved table as Q-learning.

use anyhow::Result;

use super::q_learning::{td_control, QLearningConfig, Target};
use super::{EnvFn, Exec, RunOptions, RunSummary};

/// SARSA's hyperparameters: the same as Q-learning's.
pub type SarsaConfig = QLearningConfig;

/// Tabular SARSA on the environment `env_fn` makes (Discrete observations and actions).
/// Runs in one process; `exec` is accepted for the registry's shape (no workers, no resume).
pub fn sarsa(
    env_fn: &EnvFn,
    cfg: &SarsaConfig,
    opts: RunOptions,
    exec: &Exec,
) -> Result<RunSummary> {
    td_control(env_fn, cfg, opts, exec, Target::Sarsa)
}
