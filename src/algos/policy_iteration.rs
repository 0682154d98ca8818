//! Policy iteration: solve a finite MDP from its model `P` by alternating
//!
//! 1. **policy evaluation**: V^pi of the current deterministic policy pi, by sweeps of
//!    V(s) <- sum_{s'} P(s'|s, pi(s)) [r + gamma V(s')] until the largest change is below `tol`;
//! 2. **policy improvement**: pi'(s) = argmax_a Q^pi(s, a), keeping pi(s) where it is already
//!    among the best (so that ties cannot make the policy cycle).
//!
//! Each improvement is at least as good in every state (the policy improvement theorem), and a
//! finite MDP has finitely many deterministic policies, so it stops, in a handful of iterations,
//! at a policy that improvement leaves unchanged: an optimal one.
//!
//! Each iteration logs a row (`Iteration`, `EvalSweeps`, `MaxResidual` = the Bellman optimality
//! residual max_s |max_a Q^pi(s,a) - V^pi(s)|, zero at the optimum, `PolicyChanges`, `Time`) and
//! a line of `value_map.jsonl`; the last row also has the greedy policy's `AverageEpRet` and
//! `SuccessRate` over `eval_episodes` episodes. The table Q^pi is saved in `rs_save/`.

use std::time::Instant;

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

use super::tabular::{self, ValueMap};
use super::{EnvFn, Exec, RunOptions, RunSummary};
use crate::env::native::grid::TabularModel;

/// Hyperparameters of policy iteration.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PolicyIterationConfig {
    /// Discount factor gamma (1 only where every policy ends its episodes).
    pub gamma: f64,
    /// Each policy evaluation sweeps until the largest change of V is below this.
    pub tol: f64,
    /// Stop after this many evaluate-and-improve rounds even if the policy changes.
    pub max_iters: usize,
    /// Episodes the final greedy policy plays (success rate, mean return).
    pub eval_episodes: usize,
    /// Seed of the evaluation episodes.
    pub seed: u64,
}

impl Default for PolicyIterationConfig {
    fn default() -> Self {
        PolicyIterationConfig {
            gamma: 0.99,
            tol: 1e-8,
            max_iters: 100,
            eval_episodes: 1000,
            seed: 0,
        }
    }
}

/// The most sweeps one policy evaluation may take before it is declared divergent.
const MAX_EVAL_SWEEPS: usize = 1_000_000;

/// Iterative policy evaluation of the deterministic `policy` from `v` (updated in place, state by
/// state); returns the number of sweeps.
pub fn evaluate_policy(
    model: &TabularModel,
    policy: &[usize],
    v: &mut [f64],
    gamma: f64,
    tol: f64,
) -> Result<usize> {
    for sweep in 1..=MAX_EVAL_SWEEPS {
        let mut delta = 0.0f64;
        for s in 0..model.n_states {
            let new: f64 = model.p[s][policy[s]]
                .iter()
                .map(|o| o.prob * (o.reward + if o.terminated { 0.0 } else { gamma * v[o.next] }))
                .sum();
            delta = delta.max((new - v[s]).abs());
            v[s] = new;
        }
        if !delta.is_finite() {
            break;
        }
        if delta < tol {
            return Ok(sweep);
        }
    }
    bail!(
        "policy_iteration: the evaluation of a policy did not converge in {MAX_EVAL_SWEEPS} sweeps: \
         with gamma {gamma} a policy that never ends its episodes has an unbounded return; use --gamma below 1"
    )
}

/// Policy iteration on the model of the environment `env_fn` makes (a native grid world).
/// Runs in one process; `exec` is accepted for the registry's shape (no workers, no resume).
pub fn policy_iteration(
    env_fn: &EnvFn,
    cfg: &PolicyIterationConfig,
    mut opts: RunOptions,
    exec: &Exec,
) -> Result<RunSummary> {
    if exec.resume {
        bail!("policy_iteration keeps no checkpoints (it takes seconds): start it again");
    }
    tabular::check_gamma("policy_iteration", cfg.gamma)?;
    if !(cfg.tol > 0.0 && cfg.tol.is_finite()) {
        bail!(
            "policy_iteration: --tol must be a positive number, got {}",
            cfg.tol
        );
    }
    let mut logger = opts.logger()?;
    logger.save_config(&serde_json::to_value(cfg)?)?;
    let env = env_fn()?;
    let model = tabular::model_of(env.as_ref(), "policy_iteration")?.clone();
    let map = ValueMap::new(logger.output_dir(), "policy_iteration", env.as_ref())?;
    let n = model.n_states;

    let start = Instant::now();
    // Start from "action 0 everywhere" and V = 0.
    let mut policy: Vec<usize> = vec![0; n];
    let mut v = vec![0.0f64; n];
    for iteration in 1..=cfg.max_iters.max(1) {
        let sweeps = evaluate_policy(&model, &policy, &mut v, cfg.gamma, cfg.tol)?;
        let q = tabular::q_table(&model, &v, cfg.gamma);
        let mut residual = 0.0f64;
        let mut changes = 0usize;
        for s in 0..n {
            let best = q[s].iter().copied().fold(f64::NEG_INFINITY, f64::max);
            residual = residual.max((best - v[s]).abs());
            let eps = 1e-12 * (1.0 + best.abs());
            // Keep the current action while it is among the best.
            if q[s][policy[s]] < best - eps {
                policy[s] = tabular::greedy_tol(&q[s]);
                changes += 1;
            }
        }
        let last = changes == 0 || iteration >= cfg.max_iters || opts.stop_requested();
        logger.log_value("Iteration", iteration as f64);
        logger.log_value("EvalSweeps", sweeps as f64);
        logger.log_value("MaxResidual", residual);
        logger.log_value("PolicyChanges", changes as f64);
        logger.log_value("Time", start.elapsed().as_secs_f64());
        let (mut ret, mut success) = (f64::NAN, f64::NAN);
        if last {
            let mut eval_env = env_fn()?;
            (ret, success) =
                tabular::evaluate(eval_env.as_mut(), &policy, cfg.eval_episodes, cfg.seed, 0)?;
        }
        logger.log_value("AverageEpRet", ret);
        logger.log_value("SuccessRate", success);
        logger.dump_tabular()?;
        // V^pi of the evaluated policy, and the (improved) policy that comes out of it.
        map.write(iteration, &v, &policy)?;
        if last {
            if logger.verbose {
                let why = if changes == 0 {
                    format!("converged after {iteration} iterations (the policy is stable)")
                } else {
                    format!("stopped after {iteration} iterations, the policy still changing")
                };
                println!(
                    "policy_iteration {why}. Greedy policy over {} episodes: success rate {success:.3}, mean return {ret:.3}",
                    cfg.eval_episodes
                );
            }
            tabular::save_table(&logger, "policy_iteration", env.as_ref(), &q, &v, iteration)?;
            // The final state, once more (value_map.jsonl always ends with it).
            map.write(iteration, &v, &policy)?;
            break;
        }
    }
    Ok(RunSummary {
        rows: logger.rows.clone(),
    })
}
