//! Learning checks for the on-policy algorithms, with the bars of the foundation issue.
//! Every run is seeded, so each check is deterministic on a given machine.

use spinup::algos::ppo::{ppo, PpoConfig};
use spinup::algos::trpo::{trpo, TrpoConfig};
use spinup::algos::vpg::{vpg, VpgConfig};
use spinup::algos::Exec;
use spinup::algos::RunOptions;

fn make(id: &'static str) -> impl Fn() -> anyhow::Result<Box<dyn spinup::env::Env>> + Sync {
    move || Ok(spinup::env::make(id)?)
}

fn report(what: &str, col: &[f64]) {
    let rounded: Vec<i64> = col.iter().map(|x| x.round() as i64).collect();
    eprintln!("{what}: {rounded:?}");
}

#[test]
fn vpg_cartpole_50_epochs_reaches_40() {
    let run = vpg(
        &make("CartPole-v1"),
        &VpgConfig {
            seed: 0,
            ..Default::default()
        },
        RunOptions::quiet(None, "vpg"),
        &Exec::single(),
        &Default::default(),
    )
    .unwrap();
    let col = run.column("AverageEpRet");
    report("vpg seed 0", &col);
    let last5 = run.last_mean("AverageEpRet", 5);
    assert!(last5 >= 40.0, "VPG last-5 mean {last5}");
}

#[test]
fn trpo_cartpole_triples_its_first_epoch() {
    for seed in [0, 1, 2] {
        let run = trpo(
            &make("CartPole-v1"),
            &TrpoConfig {
                seed,
                epochs: 20,
                ..Default::default()
            },
            RunOptions::quiet(None, "trpo"),
            &Exec::single(),
            &Default::default(),
        )
        .unwrap();
        let col = run.column("AverageEpRet");
        report(&format!("trpo seed {seed}"), &col);
        let last5 = run.last_mean("AverageEpRet", 5);
        assert!(
            last5 >= 3.0 * col[0],
            "TRPO seed {seed}: last-5 mean {last5} < 3 x first epoch {}",
            col[0]
        );
    }
}

#[test]
fn ppo_inverted_pendulum_rs_balances() {
    for seed in [0, 1, 2] {
        let run = ppo(
            &make("InvertedPendulum-rs-v0"),
            &PpoConfig {
                seed,
                epochs: 20,
                ..Default::default()
            },
            RunOptions::quiet(None, "ppo"),
            &Exec::single(),
            &Default::default(),
        )
        .unwrap();
        let col = run.column("AverageEpRet");
        report(&format!("ppo InvertedPendulum-rs seed {seed}"), &col);
        let last5 = run.last_mean("AverageEpRet", 5);
        assert!(
            last5 > 500.0,
            "PPO InvertedPendulum-rs-v0 seed {seed}: last-5 mean {last5}"
        );
    }
}
