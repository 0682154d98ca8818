//! Value iteration: solve a finite MDP from its model `P` by repeating the Bellman optimality
//! backup
//!
//! $$ V_{k+1}(s) = \max_a \sum_{s'} P(s' \mid s, a) \big[ r(s, a, s') + \gamma V_k(s') \big] $$
//!
//! on every state at once (one *sweep*) until the largest change of a sweep, the Bellman
//! residual, is below `tol`. The backup is a gamma-contraction in the max norm, so the residual
//! shrinks at least by gamma per sweep and V_k converges to V*; the greedy policy of V* is optimal.
//! A state whose episode has ended (a hole, the goal) has no future: it is never bootstrapped from.
//!
//! Each sweep logs a row (`Sweep`, `MaxResidual`, `MeanV`, `PolicyChanges`, `Time`) and a line
//! of `value_map.jsonl`; after the last sweep the greedy policy plays `eval_episodes` episodes,
//! and its mean return and success rate fill that row's `AverageEpRet` and `SuccessRate`. The
//! table Q(s,a) of the final V is saved in `rs_save/`, so `test-policy` can play it.

use std::time::Instant;

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

use super::tabular::{self, ValueMap};
use super::{EnvFn, Exec, RunOptions, RunSummary};

/// Hyperparameters of value iteration.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ValueIterationConfig {
    /// Discount factor gamma (1 only where every policy ends its episodes).
    pub gamma: f64,
    /// Stop when the largest change of V in a sweep is below this.
    pub tol: f64,
    /// Stop after this many sweeps even if the residual is still above tol.
    pub max_sweeps: usize,
    /// Episodes the final greedy policy plays (success rate, mean return).
    pub eval_episodes: usize,
    /// Seed of the evaluation episodes.
    pub seed: u64,
}

impl Default for ValueIterationConfig {
    fn default() -> Self {
        ValueIterationConfig {
            gamma: 0.99,
            tol: 1e-8,
            max_sweeps: 1000,
            eval_episodes: 1000,
            seed: 0,
        }
    }
}

/// Value iteration on the model of the environment `env_fn` makes (a native grid world).
/// Runs in one process; `exec` is accepted for the registry's shape (no workers, no resume).
pub fn value_iteration(
    env_fn: &EnvFn,
    cfg: &ValueIterationConfig,
    mut opts: RunOptions,
    exec: &Exec,
) -> Result<RunSummary> {
    if exec.resume {
        bail!("value_iteration keeps no checkpoints (it takes seconds): start it again");
    }
    tabular::check_gamma("value_iteration", cfg.gamma)?;
    if !(cfg.tol > 0.0 && cfg.tol.is_finite()) {
        bail!(
            "value_iteration: --tol must be a positive number, got {}",
            cfg.tol
        );
    }
    let mut logger = opts.logger()?;
    logger.save_config(&serde_json::to_value(cfg)?)?;
    let env = env_fn()?;
    let model = tabular::model_of(env.as_ref(), "value_iteration")?.clone();
    let map = ValueMap::new(logger.output_dir(), "value_iteration", env.as_ref())?;
    let n = model.n_states;

    let start = Instant::now();
    let mut v = vec![0.0f64; n];
    let mut greedy: Vec<usize> = vec![0; n];
    let mut q = tabular::q_table(&model, &v, cfg.gamma);
    for sweep in 1..=cfg.max_sweeps.max(1) {
        // One synchronous sweep of the Bellman optimality backup.
        let mut residual = 0.0f64;
        let mut changes = 0usize;
        let mut new_v = vec![0.0; n];
        for s in 0..n {
            let row = tabular::q_row(&model, &v, s, cfg.gamma);
            new_v[s] = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            residual = residual.max((new_v[s] - v[s]).abs());
            let a = tabular::greedy_tol(&row);
            if a != greedy[s] {
                changes += 1;
                greedy[s] = a;
            }
            q[s] = row;
        }
        v = new_v;
        if !v.iter().all(|x| x.is_finite()) {
            bail!("value_iteration: V diverged at sweep {sweep} (gamma {} with rewards that never stop?); use --gamma below 1", cfg.gamma);
        }
        let last = residual < cfg.tol || sweep >= cfg.max_sweeps || opts.stop_requested();
        logger.log_value("Sweep", sweep as f64);
        logger.log_value("MaxResidual", residual);
        logger.log_value("MeanV", v.iter().sum::<f64>() / n as f64);
        logger.log_value("PolicyChanges", changes as f64);
        logger.log_value("Time", start.elapsed().as_secs_f64());
        let (mut ret, mut success) = (f64::NAN, f64::NAN);
        if last {
            // The greedy policy of the final V (Q from the last sweep's V, as saved).
            q = tabular::q_table(&model, &v, cfg.gamma);
            greedy = q.iter().map(|row| tabular::greedy_tol(row)).collect();
            let mut eval_env = env_fn()?;
            (ret, success) =
                tabular::evaluate(eval_env.as_mut(), &greedy, cfg.eval_episodes, cfg.seed, 0)?;
        }
        logger.log_value("AverageEpRet", ret);
        logger.log_value("SuccessRate", success);
        logger.dump_tabular()?;
        map.write(sweep, &v, &greedy)?;
        if last {
            if logger.verbose {
                let why = if residual < cfg.tol {
                    format!(
                        "converged after {sweep} sweeps (residual {residual:.2e} < tol {:.0e})",
                        cfg.tol
                    )
                } else {
                    format!("stopped after {sweep} sweeps, residual {residual:.2e} still above tol {:.0e}", cfg.tol)
                };
                println!(
                    "value_iteration {why}. Greedy policy over {} episodes: success rate {success:.3}, mean return {ret:.3}",
                    cfg.eval_episodes
                );
            }
            tabular::save_table(&logger, "value_iteration", env.as_ref(), &q, &v, sweep)?;
            // The final state, once more (value_map.jsonl always ends with it).
            map.write(sweep, &v, &greedy)?;
            break;
        }
    }
    Ok(RunSummary {
        rows: logger.rows.clone(),
    })
}
