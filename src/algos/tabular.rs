//! What the tabular algorithms share (`value_iteration`, `policy_iteration`, `q_learning`,
//! `sarsa`): the sizes of the table, the greedy action, playing a greedy policy, the value map
//! file the TUI and `plot` read, and saving the table so that `test-policy` can play it.
//!
//! The saved "model" is `rs_save/model.safetensors` with two tensors, `q` [states, actions] and
//! `v` [states], beside the usual `rs_save/model.json` (its `ac_kwargs` name no network: empty
//! hidden sizes).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Result};
use rand::Rng;
use serde_json::json;

use super::{save_model, AcKwargs, ModelInfo};
use crate::env::native::grid::{GridWorld, TabularModel};
use crate::env::{Action, Env, Space};
use crate::logx::EpochLogger;
use crate::nn::{Activation, ParamSet};

/// The number of states and actions of `env`, which must both be Discrete.
pub fn table_size(env: &dyn Env, algo: &str) -> Result<(usize, usize)> {
    match (env.observation_space(), env.action_space()) {
        (Space::Discrete(s), Space::Discrete(a)) => Ok((*s, *a)),
        (o, a) => bail!(
            "{algo} is tabular: it needs Discrete observations and Discrete actions (FrozenLake-v1, \
             CliffWalking-v1, Taxi-v4), but {} has observations {o} and actions {a}",
            env.id()
        ),
    }
}

/// The state index in a Discrete observation `[s]`.
pub fn state_of(obs: &[f32], n_states: usize) -> Result<usize> {
    match obs {
        [s] if s.fract() == 0.0 && *s >= 0.0 && (*s as usize) < n_states => Ok(*s as usize),
        _ => bail!("expected a state index in 0..{n_states} as the observation, got {obs:?}"),
    }
}

/// The greedy action of `q_row`, a tie broken uniformly at random (always taking the first of
/// equal values would keep an untrained table walking into the same wall).
pub fn greedy_random_tie(q_row: &[f64], rng: &mut impl Rng) -> usize {
    let best = q_row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ties: Vec<usize> = (0..q_row.len()).filter(|&a| q_row[a] == best).collect();
    match ties.len() {
        0 => 0,
        1 => ties[0],
        n => ties[rng.random_range(0..n)],
    }
}

/// The greedy action of `q_row`, the first of equal values (for a deterministic policy to save).
pub fn greedy_first(q_row: &[f64]) -> usize {
    let mut best = 0;
    for (a, &q) in q_row.iter().enumerate() {
        if q > q_row[best] {
            best = a;
        }
    }
    best
}

/// Whether an episode that ended with `reward` (terminated or not) counts as a success: the lake
/// pays 1 only at its goal, Taxi 20 only for a delivery; the cliff walk ends only at its goal.
pub fn is_success(env_id: &str, terminated: bool, reward: f64) -> bool {
    if env_id.starts_with("CliffWalking") || env_id.starts_with("gym:CliffWalking") {
        terminated
    } else {
        terminated && reward > 0.0
    }
}

/// Play `policy` (an action per state) greedily for `episodes` episodes, the first reset seeded
/// with `seed`; `max_ep_len` (0: the env's own limit, or 10000 steps without one) cuts an episode.
/// Returns the mean return and the success rate.
pub fn evaluate(
    env: &mut dyn Env,
    policy: &[usize],
    episodes: usize,
    seed: u64,
    max_ep_len: usize,
) -> Result<(f64, f64)> {
    if episodes == 0 {
        return Ok((f64::NAN, f64::NAN));
    }
    let limit = episode_limit(env, max_ep_len);
    let (mut total, mut successes) = (0.0, 0usize);
    for ep in 0..episodes {
        let mut o = env.reset((ep == 0).then_some(seed))?;
        let mut ep_ret = 0.0;
        for _ in 0..limit {
            let s = state_of(&o, policy.len())?;
            let step = env.step(&Action::Discrete(policy[s]))?;
            ep_ret += step.reward;
            o = step.obs;
            if step.terminated || step.truncated {
                if is_success(env.id(), step.terminated, step.reward) {
                    successes += 1;
                }
                break;
            }
        }
        total += ep_ret;
    }
    Ok((total / episodes as f64, successes as f64 / episodes as f64))
}

/// The step limit of an episode: `max_ep_len` if given, else the environment's, else 10000
/// (the cliff walk has none, and a greedy policy may walk into a wall for ever).
pub fn episode_limit(env: &dyn Env, max_ep_len: usize) -> usize {
    match (max_ep_len, env.max_episode_steps()) {
        (0, Some(n)) => n,
        (0, None) => 10_000,
        (n, _) => n,
    }
}

/// Appends one JSON line per sweep or epoch to `<run_dir>/value_map.jsonl` (names.md's format),
/// for the grid worlds; writes nothing for other environments or without a run directory.
pub struct ValueMap {
    path: Option<PathBuf>,
    algo: String,
    env: String,
    rows: usize,
    cols: usize,
    cells: String,
    arrows: Vec<&'static str>,
    terminal: Vec<bool>,
}

impl ValueMap {
    /// A new, empty value map file for `algo` on `env` in `output_dir` (any old one is replaced).
    pub fn new(output_dir: Option<&Path>, algo: &str, env: &dyn Env) -> Result<ValueMap> {
        let grid: Option<&GridWorld> = env.grid_world();
        let path = match (output_dir, grid) {
            (Some(dir), Some(_)) => Some(dir.join("value_map.jsonl")),
            _ => None,
        };
        if let Some(p) = &path {
            std::fs::write(p, "")?;
        }
        let (rows, cols) = grid.map_or((0, 0), GridWorld::shape);
        Ok(ValueMap {
            path,
            algo: algo.to_string(),
            env: env.id().to_string(),
            rows,
            cols,
            cells: grid.map(GridWorld::cells).unwrap_or_default(),
            arrows: grid.map(|g| g.arrows().to_vec()).unwrap_or_default(),
            terminal: grid
                .map(|g| (0..rows * cols).map(|s| g.is_terminal(s)).collect())
                .unwrap_or_default(),
        })
    }

    /// One line: the values `v` and greedy actions `greedy` after sweep or epoch `epoch`.
    pub fn write(&self, epoch: usize, v: &[f64], greedy: &[usize]) -> Result<()> {
        let Some(path) = &self.path else {
            return Ok(());
        };
        let line = json!({
            "epoch": epoch,
            "rows": self.rows,
            "cols": self.cols,
            "cells": self.cells,
            "v": v.iter().map(|x| if x.is_finite() { json!(x) } else { json!(0.0) }).collect::<Vec<_>>(),
            "greedy": greedy,
            "arrows": self.arrows,
            "terminal": self.terminal,
            "algo": self.algo,
            "env": self.env,
        });
        let mut f = std::fs::OpenOptions::new().append(true).open(path)?;
        writeln!(f, "{line}")?;
        f.flush()?;
        Ok(())
    }
}

/// Save the table `q` [states][actions] and `v` [states] as the run's model, for `test-policy`.
pub fn save_table(
    logger: &EpochLogger,
    algo: &str,
    env: &dyn Env,
    q: &[Vec<f64>],
    v: &[f64],
    epoch: usize,
) -> Result<()> {
    let (n_states, n_actions) = table_size(env, algo)?;
    let mut params = ParamSet::new();
    let flat: Vec<f32> = q.iter().flatten().map(|&x| x as f32).collect();
    params.add("q", flat, &[n_states, n_actions])?;
    params.add("v", v.iter().map(|&x| x as f32).collect(), &[n_states])?;
    let info = ModelInfo {
        algo: algo.to_string(),
        env: env.id().to_string(),
        observation_space: env.observation_space().clone(),
        action_space: env.action_space().clone(),
        // A table, no network.
        ac_kwargs: AcKwargs {
            hidden_sizes: Vec::new(),
            activation: Activation::Identity,
        },
        epoch,
    };
    save_model(logger, &params, &info, None)
}

/// The saved policy of the tabular algorithms (the registry's `saved_policy`): the table `q`
/// [states, actions] (and `v`), acting greedily, a tie going to the lowest action so that a
/// state always gets the same one.
pub fn saved_policy(
    info: &ModelInfo,
    _rng: &mut crate::nn::SeededRng,
) -> Result<(ParamSet, Box<dyn super::SavedPolicy>)> {
    let (Space::Discrete(n_states), Space::Discrete(n_actions)) =
        (&info.observation_space, &info.action_space)
    else {
        bail!(
            "{} keeps a table over Discrete states and actions, but model.json gives observations {} and actions {}",
            info.algo,
            info.observation_space,
            info.action_space
        );
    };
    let (n_states, n_actions) = (*n_states, *n_actions);
    let mut params = ParamSet::new();
    let q = params.add("q", vec![0.0; n_states * n_actions], &[n_states, n_actions])?;
    params.add("v", vec![0.0; n_states], &[n_states])?;
    Ok((params, Box::new(TablePolicy { q, n_states })))
}

/// A saved table's greedy policy.
struct TablePolicy {
    q: candle_core::Var,
    n_states: usize,
}

impl super::SavedPolicy for TablePolicy {
    fn act(&self, obs: &[f32], _: bool, _: &mut dyn rand::RngCore) -> Result<Vec<f32>> {
        let s = state_of(obs, self.n_states)?;
        let row: Vec<f64> = self
            .q
            .as_tensor()
            .get(s)?
            .to_vec1::<f32>()?
            .into_iter()
            .map(f64::from)
            .collect();
        Ok(vec![greedy_first(&row) as f32])
    }
}

/// `gamma` must be in [0, 1]; `gamma` = 1 only converges where every policy ends its episodes.
pub fn check_gamma(algo: &str, gamma: f64) -> Result<()> {
    if !(0.0..=1.0).contains(&gamma) {
        bail!("{algo}: --gamma must be between 0 and 1, got {gamma}");
    }
    Ok(())
}

/// The one-step look-ahead of `v` in state `s`: for each action a,
/// Q(s,a) = sum over outcomes p (r + gamma V(s') (1 - terminated)).
pub fn q_row(model: &TabularModel, v: &[f64], s: usize, gamma: f64) -> Vec<f64> {
    model.p[s]
        .iter()
        .map(|outcomes| {
            outcomes
                .iter()
                .map(|o| {
                    let future = if o.terminated { 0.0 } else { v[o.next] };
                    o.prob * (o.reward + gamma * future)
                })
                .sum()
        })
        .collect()
}

/// Q(s,a) of `v` for every state, by [`q_row`].
pub fn q_table(model: &TabularModel, v: &[f64], gamma: f64) -> Vec<Vec<f64>> {
    (0..model.n_states)
        .map(|s| q_row(model, v, s, gamma))
        .collect()
}

/// The greedy action of `q_row` up to rounding: the first action within 1e-12 (relative) of the
/// best, so that values equal in exact arithmetic count as a tie.
pub fn greedy_tol(q_row: &[f64]) -> usize {
    let best = q_row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let eps = 1e-12 * (1.0 + best.abs());
    q_row.iter().position(|&q| q >= best - eps).unwrap_or(0)
}

/// Refuse an environment without a model, naming what would work.
pub fn model_of<'e>(env: &'e dyn Env, algo: &str) -> Result<&'e TabularModel> {
    match env.tabular_model() {
        Ok(model) => Ok(model),
        Err(why) => bail!(
            "{algo} plans with the environment's model P, which the native grid worlds \
             (FrozenLake-v1, FrozenLake8x8-v1, CliffWalking-v1) and Gymnasium's toy-text environments \
             (gym:FrozenLake-v1, Taxi-v4, ...) expose, but {why}: use q_learning or sarsa, which learn \
             from experience instead"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ties_are_broken_at_random_and_the_first_greedy_is_stable() {
        let mut rng = crate::nn::seeded_rng(0);
        let mut seen = [0usize; 4];
        for _ in 0..400 {
            seen[greedy_random_tie(&[0.0, 1.0, 1.0, 1.0], &mut rng)] += 1;
        }
        assert_eq!(seen[0], 0);
        assert!(seen[1..].iter().all(|&n| n > 80), "{seen:?}");
        assert_eq!(greedy_first(&[0.0, 1.0, 1.0, 0.5]), 1);
        assert_eq!(greedy_first(&[2.0, 1.0]), 0);
    }

    #[test]
    fn success_means_the_goal() {
        assert!(is_success("FrozenLake-v1", true, 1.0));
        assert!(!is_success("FrozenLake-v1", true, 0.0));
        assert!(!is_success("FrozenLake-v1", false, 0.0));
        assert!(is_success("CliffWalking-v1", true, -1.0));
        assert!(!is_success("CliffWalking-v1", false, -1.0));
        assert!(is_success("Taxi-v4", true, 20.0));
    }
}
