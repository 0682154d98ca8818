//! Fake training runs for the TUI's snapshot tests and frame benchmark: rows shaped like
//! PPO's `progress.txt`, made up deterministically (no training).

#![allow(dead_code)]

use std::path::PathBuf;

use spinup::run::PlannedRun;
use spinup::tui::jobs::{Experiment, RunState, RunStatus};

/// The columns PPO logs, in order.
pub const PPO_COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "StdEpRet",
    "MaxEpRet",
    "MinEpRet",
    "EpLen",
    "AverageVVals",
    "StdVVals",
    "MaxVVals",
    "MinVVals",
    "TotalEnvInteracts",
    "LossPi",
    "LossV",
    "DeltaLossPi",
    "DeltaLossV",
    "Entropy",
    "KL",
    "ClipFrac",
    "StopIter",
    "Time",
];

/// One epoch's row: returns rising towards 200 with a seed-dependent wobble; 4 s per epoch.
pub fn ppo_row(epoch: usize, seed: u64, steps_per_epoch: usize) -> Vec<(String, f64)> {
    let e = epoch as f64;
    let s = seed as f64;
    let ret = 20.0 + 170.0 * (1.0 - (-e / 8.0).exp()) + 6.0 * ((e + s) * 0.9).sin() + s * 0.3;
    let values = [
        e,
        ret,
        ret * 0.2,
        ret * 1.4,
        ret * 0.5,
        ret,
        ret * 0.8,
        3.0,
        ret,
        ret * 0.3,
        ((epoch + 1) * steps_per_epoch) as f64,
        -0.01 - 0.001 * e,
        500.0 / (1.0 + e),
        -0.004,
        -12.5,
        0.69 - 0.01 * e,
        0.0042,
        0.05,
        79.0,
        4.0 * (e + 1.0),
    ];
    PPO_COLUMNS
        .iter()
        .zip(values)
        .map(|(k, v)| (k.to_string(), v))
        .collect()
}

/// A PPO experiment on CartPole with one run per seed; `done[i]` epochs finished for seed i.
pub fn experiment(seeds: &[u64], done: &[usize], epochs: usize) -> Experiment {
    let runs = seeds
        .iter()
        .zip(done)
        .map(|(&seed, &n)| {
            let mut r = RunState::from_planned(PlannedRun {
                algo: "ppo".into(),
                exp_name: "cmd_ppo".into(),
                env_name: "CartPole-v1".into(),
                seed,
                config: serde_json::json!({ "epochs": epochs, "steps_per_epoch": 4000 }),
                output_dir: PathBuf::from(format!("data/cmd_ppo/cmd_ppo_s{seed}")),
            });
            r.rows = (0..n).map(|e| ppo_row(e, seed, 4000)).collect();
            r.status = if n >= epochs {
                RunStatus::Done
            } else {
                RunStatus::Running
            };
            r
        })
        .collect();
    let mut exp = Experiment::new(
        "cmd_ppo · ppo on CartPole-v1",
        vec!["spinup-tutor run ppo --env CartPole-v1 --seed 0 10 20".into()],
        runs,
    );
    exp.parallel = seeds.len();
    exp
}

/// A finished value iteration run on FrozenLake-v1 4x4: the rows of a real run's
/// `progress.txt` (`spinup-tutor run value_iteration --env FrozenLake-v1`, 438 sweeps to a
/// residual below 1e-8), in `tests/fixtures/value_map/frozenlake4x4_vi_progress.txt`.
pub fn value_iteration_experiment() -> Experiment {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/value_map/frozenlake4x4_vi_progress.txt");
    let text = std::fs::read_to_string(&path).expect("the value iteration fixture");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split('\t')
        .map(str::to_string)
        .collect();
    let mut r = RunState::from_planned(PlannedRun {
        algo: "value_iteration".into(),
        exp_name: "cmd_value_iteration".into(),
        env_name: "FrozenLake-v1".into(),
        seed: 0,
        config: serde_json::json!({ "max_sweeps": 1000, "tol": 1e-8, "gamma": 0.99 }),
        output_dir: PathBuf::from("data/cmd_value_iteration/cmd_value_iteration_s0"),
    });
    r.rows = lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split('\t').map(|v| v.parse().expect("a number")))
                .collect()
        })
        .collect();
    r.status = RunStatus::Done;
    Experiment::new(
        "cmd_value_iteration · value_iteration on FrozenLake-v1",
        vec!["spinup-tutor run value_iteration --env FrozenLake-v1".into()],
        vec![r],
    )
}
