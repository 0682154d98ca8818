//! Tabular Q-learning (Watkins 1989): learn Q*(s,a) from experience, without a model.
//!
//! The agent acts epsilon-greedily on its table (a uniform action with probability epsilon,
//! else the greedy one, ties broken at random), and after every step moves Q(s,a) towards the
//! one-step target of the *greedy* next action:
//!
//! $$ Q(s,a) \leftarrow Q(s,a) + \alpha \big[ r + \gamma (1 - d) \max_{a'} Q(s',a') - Q(s,a) \big] $$
//!
//! where d is 1 when the step terminated the episode (a time limit does not: the state still has
//! a future). Because the target does not depend on the action taken next, Q-learning is
//! off-policy: it learns the greedy policy's values while exploring. [`super::sarsa`] is the
//! same loop with the on-policy target.
//!
//! Epsilon decays linearly from `epsilon_start` to `epsilon_end` over `epsilon_decay_steps`
//! steps. Each epoch logs `Epoch`, `AverageEpRet`, `SuccessRate`, `AverageTestEpRet`,
//! `TestSuccessRate` (greedy test episodes), `EpLen`, `Epsilon`, `MaxAbsTD`,
//! `TotalEnvInteracts`, `Time`, writes a line of `value_map.jsonl` on a grid world, and saves
//! the table in `rs_save/`.

use std::time::Instant;

use anyhow::{bail, Result};
use rand::Rng;
use serde::{Deserialize, Serialize};

use super::tabular::{self, ValueMap};
use super::{EnvFn, Exec, ProgressBar, RunOptions, RunSummary};
use crate::env::Action;

/// Hyperparameters of tabular Q-learning and SARSA.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct QLearningConfig {
    /// Discount factor gamma.
    pub gamma: f64,
    /// Step size alpha: Q(s,a) += alpha (target - Q(s,a)).
    pub lr: f64,
    /// Exploration rate epsilon at the first step.
    pub epsilon_start: f64,
    /// Exploration rate once the decay is over.
    pub epsilon_end: f64,
    /// Steps over which epsilon falls linearly to epsilon_end (0: at once).
    pub epsilon_decay_steps: usize,
    /// Environment steps per epoch.
    pub steps_per_epoch: usize,
    /// Number of epochs.
    pub epochs: usize,
    /// Cut an episode after this many steps (0: the environment's own limit).
    pub max_ep_len: usize,
    /// Greedy test episodes at the end of each epoch.
    pub test_episodes: usize,
    /// Seed of the exploration, of the tie breaks and of the environment.
    pub seed: u64,
}

impl Default for QLearningConfig {
    fn default() -> Self {
        QLearningConfig {
            gamma: 0.99,
            lr: 0.1,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay_steps: 100_000,
            steps_per_epoch: 10_000,
            epochs: 20,
            max_ep_len: 0,
            test_episodes: 100,
            seed: 0,
        }
    }
}

impl QLearningConfig {
    /// Epsilon after `t` steps: linear from `epsilon_start` to `epsilon_end`, then flat.
    pub fn epsilon(&self, t: usize) -> f64 {
        if t >= self.epsilon_decay_steps {
            return self.epsilon_end;
        }
        let frac = t as f64 / self.epsilon_decay_steps as f64;
        self.epsilon_start + frac * (self.epsilon_end - self.epsilon_start)
    }

    fn check(&self, algo: &str) -> Result<()> {
        tabular::check_gamma(algo, self.gamma)?;
        if !(self.lr > 0.0 && self.lr <= 1.0) {
            bail!(
                "{algo}: --lr must be in (0, 1] (it is the step size alpha), got {}",
                self.lr
            );
        }
        for (k, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ] {
            if !(0.0..=1.0).contains(&v) {
                bail!("{algo}: --{k} must be between 0 and 1, got {v}");
            }
        }
        if self.steps_per_epoch == 0 || self.epochs == 0 {
            bail!("{algo}: --steps_per_epoch and --epochs must be at least 1");
        }
        Ok(())
    }
}

/// Which one-step target the update uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// Q-learning: the greedy next action, max_a' Q(s',a').
    Max,
    /// SARSA: the next action the epsilon-greedy policy actually takes, Q(s',a').
    Sarsa,
}

/// Tabular Q-learning on the environment `env_fn` makes (Discrete observations and actions).
/// Runs in one process; `exec` is accepted for the registry's shape (no workers, no resume).
pub fn q_learning(
    env_fn: &EnvFn,
    cfg: &QLearningConfig,
    opts: RunOptions,
    exec: &Exec,
) -> Result<RunSummary> {
    td_control(env_fn, cfg, opts, exec, Target::Max)
}

/// An epsilon-greedy action: uniform with probability `eps`, else greedy with random ties.
fn epsilon_greedy(q_row: &[f64], eps: f64, rng: &mut impl Rng) -> usize {
    if rng.random::<f64>() < eps {
        rng.random_range(0..q_row.len())
    } else {
        tabular::greedy_random_tie(q_row, rng)
    }
}

/// The loop Q-learning and SARSA share; `target` picks the update.
pub(crate) fn td_control(
    env_fn: &EnvFn,
    cfg: &QLearningConfig,
    mut opts: RunOptions,
    exec: &Exec,
    target: Target,
) -> Result<RunSummary> {
    let algo = match target {
        Target::Max => "q_learning",
        Target::Sarsa => "sarsa",
    };
    if exec.resume {
        bail!("{algo} keeps no checkpoints: start it again");
    }
    cfg.check(algo)?;
    let mut logger = opts.logger()?;
    logger.save_config(&serde_json::to_value(cfg)?)?;
    let mut env = env_fn()?;
    let mut test_env = env_fn()?;
    let (n_states, n_actions) = tabular::table_size(env.as_ref(), algo)?;
    let map = ValueMap::new(logger.output_dir(), algo, env.as_ref())?;
    let max_len = tabular::episode_limit(env.as_ref(), cfg.max_ep_len);
    let test_len = tabular::episode_limit(test_env.as_ref(), cfg.max_ep_len);

    let mut rng = crate::nn::seeded_rng(cfg.seed);
    let mut test_rng = crate::nn::seeded_rng(cfg.seed.wrapping_add(1));
    let mut q = vec![vec![0.0f64; n_actions]; n_states];
    let start = Instant::now();

    let mut s = tabular::state_of(&env.reset(Some(cfg.seed))?, n_states)?;
    test_env.reset(Some(cfg.seed.wrapping_add(10_000)))?;
    let mut a = epsilon_greedy(&q[s], cfg.epsilon(0), &mut rng);
    let (mut ep_ret, mut ep_len) = (0.0f64, 0usize);
    let mut t = 0usize;
    let mut last = None;
    for epoch in 0..cfg.epochs {
        let mut max_abs_td = 0.0f64;
        let mut bar = ProgressBar::new(cfg.steps_per_epoch, logger.verbose);
        for i in 0..cfg.steps_per_epoch {
            let step = env.step(&Action::Discrete(a))?;
            t += 1;
            ep_ret += step.reward;
            ep_len += 1;
            let s2 = tabular::state_of(&step.obs, n_states)?;
            // The next action, from the policy that is acting (SARSA's target uses it).
            let a2 = epsilon_greedy(&q[s2], cfg.epsilon(t), &mut rng);
            let future = if step.terminated {
                0.0
            } else {
                match target {
                    Target::Max => q[s2].iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    Target::Sarsa => q[s2][a2],
                }
            };
            let td = step.reward + cfg.gamma * future - q[s][a];
            q[s][a] += cfg.lr * td;
            max_abs_td = max_abs_td.max(td.abs());

            let timeout = step.truncated || ep_len >= max_len;
            if step.terminated || timeout {
                logger.store("EpRet", &[ep_ret]);
                logger.store("EpLen", &[ep_len as f64]);
                let success = tabular::is_success(env.id(), step.terminated, step.reward);
                logger.store("Success", &[if success { 1.0 } else { 0.0 }]);
                s = tabular::state_of(&env.reset(None)?, n_states)?;
                a = epsilon_greedy(&q[s], cfg.epsilon(t), &mut rng);
                ep_ret = 0.0;
                ep_len = 0;
            } else {
                s = s2;
                a = a2;
            }
            bar.set(i + 1, &format!("epoch {}", epoch + 1));
        }

        // Greedy test episodes.
        for _ in 0..cfg.test_episodes {
            let mut ts = tabular::state_of(&test_env.reset(None)?, n_states)?;
            let (mut ret, mut len) = (0.0, 0usize);
            loop {
                let ta = tabular::greedy_random_tie(&q[ts], &mut test_rng);
                let st = test_env.step(&Action::Discrete(ta))?;
                ret += st.reward;
                len += 1;
                ts = tabular::state_of(&st.obs, n_states)?;
                if st.terminated || st.truncated || len >= test_len {
                    let success = tabular::is_success(test_env.id(), st.terminated, st.reward);
                    logger.store("TestSuccess", &[if success { 1.0 } else { 0.0 }]);
                    break;
                }
            }
            logger.store("TestEpRet", &[ret]);
        }

        let v: Vec<f64> = q
            .iter()
            .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
            .collect();
        let greedy: Vec<usize> = q.iter().map(|row| tabular::greedy_first(row)).collect();
        let mean = |xs: &[f64]| {
            if xs.is_empty() {
                f64::NAN
            } else {
                xs.iter().sum::<f64>() / xs.len() as f64
            }
        };
        let row_means: Vec<(&str, f64)> = ["EpRet", "Success", "TestEpRet", "TestSuccess", "EpLen"]
            .iter()
            .map(|k| (*k, mean(logger.stored(k))))
            .collect();
        let get = |k: &str| {
            row_means
                .iter()
                .find(|(n, _)| *n == k)
                .map_or(f64::NAN, |r| r.1)
        };
        logger.log_value("Epoch", epoch as f64);
        logger.log_value("AverageEpRet", get("EpRet"));
        logger.log_value("SuccessRate", get("Success"));
        logger.log_value("AverageTestEpRet", get("TestEpRet"));
        logger.log_value("TestSuccessRate", get("TestSuccess"));
        logger.log_value("EpLen", get("EpLen"));
        logger.log_value("Epsilon", cfg.epsilon(t));
        logger.log_value("MaxAbsTD", max_abs_td);
        logger.log_value("TotalEnvInteracts", t as f64);
        logger.log_value("Time", start.elapsed().as_secs_f64());
        for k in ["EpRet", "Success", "TestEpRet", "TestSuccess", "EpLen"] {
            logger.set_stored(k, Vec::new());
        }
        logger.dump_tabular()?;
        map.write(epoch, &v, &greedy)?;
        tabular::save_table(&logger, algo, env.as_ref(), &q, &v, epoch)?;
        last = Some((epoch, v, greedy));
        if opts.stop_requested() {
            break;
        }
    }
    // The final state, once more (value_map.jsonl always ends with it).
    if let Some((epoch, v, greedy)) = last {
        map.write(epoch, &v, &greedy)?;
    }
    Ok(RunSummary {
        rows: logger.rows.clone(),
    })
}
