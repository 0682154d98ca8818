//! Learning through the Gymnasium bridge (MuJoCo tasks). `scripts/test-all.sh` installs
//! Gymnasium and MuJoCo into `.venv`; without them these tests fail, unless the learner chose
//! the native-only tutor (`tests/common/deps.rs`).
//!
//! Both run in the default suite: PPO on InvertedPendulum-v5 (two seeds, about 20 s) and TD3 on
//! HalfCheetah-v5 (about 50 s on the reference machine).

#![cfg(feature = "gymnasium")]

use spinup::algos::ppo::{ppo, PpoConfig};
use spinup::algos::td3::{td3, Td3Config};
use spinup::algos::Exec;
use spinup::algos::{AcKwargs, RunOptions};
use spinup::nn::Activation;

#[path = "common/deps.rs"]
mod deps;

fn mujoco_or_skip() -> bool {
    deps::mujoco()
}

fn make(id: &'static str) -> impl Fn() -> anyhow::Result<Box<dyn spinup::env::Env>> + Sync {
    move || Ok(spinup::env::make(id)?)
}

#[test]
fn ppo_inverted_pendulum_v5_through_the_bridge() {
    if !mujoco_or_skip() {
        return;
    }
    for seed in [0, 1] {
        let cfg = PpoConfig {
            seed,
            epochs: 20,
            ..Default::default()
        };
        let run = ppo(
            &make("InvertedPendulum-v5"),
            &cfg,
            RunOptions::quiet(None, "ppo"),
            &Exec::single(),
            &Default::default(),
        )
        .unwrap();
        let last5 = run.last_mean("AverageEpRet", 5);
        eprintln!("PPO InvertedPendulum-v5 seed {seed}: last-5 mean AverageEpRet {last5:.1}");
        assert!(last5 > 500.0, "seed {seed}: last-5 mean {last5}");
    }
}

/// About 50 s on the reference machine (last measured: 507.9; Spinning Up's PyTorch TD3: 463).
#[test]
fn td3_half_cheetah_v5_through_the_bridge() {
    if !mujoco_or_skip() {
        return;
    }
    let cfg = Td3Config {
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![128, 128],
            activation: Activation::Relu,
        },
        max_ep_len: 150,
        epochs: 10,
        seed: 0,
        ..Default::default()
    };
    let run = td3(
        &make("HalfCheetah-v5"),
        &cfg,
        RunOptions::quiet(None, "td3"),
        &Exec::single(),
        &Default::default(),
    )
    .unwrap();
    let last = *run.column("AverageTestEpRet").last().unwrap();
    eprintln!("TD3 HalfCheetah-v5: last AverageTestEpRet {last:.1}");
    assert!(last > 300.0, "last AverageTestEpRet {last}");
}
