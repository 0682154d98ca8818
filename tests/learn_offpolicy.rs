//! Learning checks for the off-policy algorithms on native Pendulum-v1: 5 epochs of 4000 steps,
//! seed 0, otherwise Spinning Up's defaults (so the first 10000 steps, 2.5 epochs, act at random).
//! Spinning Up's PyTorch versions reach about -134 (DDPG), -134 (TD3) and -133 (SAC) here.

use spinup::algos::ddpg::{ddpg, DdpgConfig};
use spinup::algos::sac::{sac, SacConfig};
use spinup::algos::td3::{td3, Td3Config};
use spinup::algos::Exec;
use spinup::algos::{RunOptions, RunSummary};

fn pendulum() -> anyhow::Result<Box<dyn spinup::env::Env>> {
    Ok(spinup::env::make("Pendulum-v1")?)
}

fn report(algo: &str, run: &RunSummary, t: std::time::Instant) -> f64 {
    let test_ret = run.column("AverageTestEpRet");
    eprintln!(
        "{algo}: AverageTestEpRet by epoch {test_ret:.1?} in {:.1}s",
        t.elapsed().as_secs_f64()
    );
    assert_eq!(test_ret.len(), 5, "{algo}: five epochs");
    test_ret[4]
}

#[test]
fn td3_pendulum_learns() {
    let t = std::time::Instant::now();
    let cfg = Td3Config {
        epochs: 5,
        ..Default::default()
    };
    let run = td3(
        &pendulum,
        &cfg,
        RunOptions::quiet(None, "td3"),
        &Exec::single(),
        &Default::default(),
    )
    .unwrap();
    let last = report("td3", &run, t);
    assert!(last >= -250.0, "td3: last-epoch AverageTestEpRet {last}");
}

#[test]
fn sac_pendulum_learns() {
    let t = std::time::Instant::now();
    let cfg = SacConfig {
        epochs: 5,
        ..Default::default()
    };
    let run = sac(
        &pendulum,
        &cfg,
        RunOptions::quiet(None, "sac"),
        &Exec::single(),
    )
    .unwrap();
    let last = report("sac", &run, t);
    assert!(last >= -250.0, "sac: last-epoch AverageTestEpRet {last}");
}

#[test]
fn ddpg_pendulum_learns() {
    let t = std::time::Instant::now();
    let cfg = DdpgConfig {
        epochs: 5,
        ..Default::default()
    };
    let run = ddpg(
        &pendulum,
        &cfg,
        RunOptions::quiet(None, "ddpg"),
        &Exec::single(),
        &Default::default(),
    )
    .unwrap();
    let last = report("ddpg", &run, t);
    assert!(last >= -300.0, "ddpg: last-epoch AverageTestEpRet {last}");
}
