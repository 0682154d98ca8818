//! Data-parallel on-policy training (`--cpu N` as threads): the workers keep identical
//! parameters, short worker epochs work, and PPO with two workers reaches the one-worker bar.

use spinup::algos::ppo::{ppo, PpoConfig};
use spinup::algos::trpo::{trpo, TrpoConfig};
use spinup::algos::vpg::{vpg, VpgConfig};
use spinup::algos::{AcKwargs, Exec, RunOptions};
use spinup::nn::Activation;

fn make(id: &'static str) -> impl Fn() -> anyhow::Result<Box<dyn spinup::env::Env>> + Sync {
    move || Ok(spinup::env::make(id)?)
}

fn quiet() -> RunOptions {
    RunOptions::quiet(None, "test")
}

fn checked(cpu: usize) -> Exec<'static> {
    Exec {
        cpu,
        check_sync: true,
        ..Default::default()
    }
}

fn small() -> AcKwargs {
    AcKwargs {
        hidden_sizes: vec![16, 16],
        activation: Activation::Tanh,
    }
}

/// `check_sync` gathers every worker's flat parameters after each epoch's update and fails the
/// run at the first bit that differs from worker 0's.
#[test]
fn workers_keep_identical_parameters() {
    let env = make("CartPole-v1");
    let cfg = PpoConfig {
        seed: 1,
        epochs: 3,
        steps_per_epoch: 900,
        ac_kwargs: small(),
        ..Default::default()
    };
    let run = ppo(&env, &cfg, quiet(), &checked(3), &Default::default()).unwrap();
    assert_eq!(run.column("Epoch"), vec![0.0, 1.0, 2.0]);

    let cfg = VpgConfig {
        seed: 2,
        epochs: 3,
        steps_per_epoch: 600,
        ac_kwargs: small(),
        ..Default::default()
    };
    vpg(&env, &cfg, quiet(), &checked(2), &Default::default()).unwrap();

    let cfg = TrpoConfig {
        seed: 3,
        epochs: 3,
        steps_per_epoch: 600,
        ac_kwargs: small(),
        ..Default::default()
    };
    trpo(&env, &cfg, quiet(), &checked(2), &Default::default()).unwrap();

    // A Gaussian policy (Box actions), where log_std is shared too.
    let pend = make("Pendulum-v1");
    let cfg = PpoConfig {
        seed: 4,
        epochs: 2,
        steps_per_epoch: 800,
        ac_kwargs: small(),
        ..Default::default()
    };
    ppo(&pend, &cfg, quiet(), &checked(2), &Default::default()).unwrap();
    let cfg = TrpoConfig {
        seed: 5,
        epochs: 2,
        steps_per_epoch: 800,
        ac_kwargs: small(),
        ..Default::default()
    };
    trpo(&pend, &cfg, quiet(), &checked(2), &Default::default()).unwrap();
}

/// With one worker, the `exec` entry gives exactly the plain function's run.
#[test]
fn one_worker_exec_is_the_plain_run() {
    let env = make("CartPole-v1");
    let cfg = PpoConfig {
        seed: 7,
        epochs: 2,
        steps_per_epoch: 500,
        ac_kwargs: small(),
        ..Default::default()
    };
    let a = ppo(&env, &cfg, quiet(), &Exec::single(), &Default::default()).unwrap();
    let b = ppo(&env, &cfg, quiet(), &Exec::default(), &Default::default()).unwrap();
    for key in ["AverageEpRet", "LossPi", "LossV", "KL", "StopIter"] {
        assert_eq!(a.column(key), b.column(key), "{key}");
    }
}

/// MountainCar's episodes last 200 steps; each of 2 workers gets 60 steps per epoch, so every
/// trajectory is cut off by the epoch end and bootstrapped (Spinning Up fails here: no episode
/// ends, so there is no EpRet to log).
#[test]
fn worker_epochs_shorter_than_an_episode_still_run() {
    let env = make("MountainCar-v0");
    let cfg = PpoConfig {
        seed: 0,
        epochs: 3,
        steps_per_epoch: 120,
        ac_kwargs: small(),
        ..Default::default()
    };
    let run = ppo(&env, &cfg, quiet(), &checked(2), &Default::default()).unwrap();
    assert_eq!(run.column("TotalEnvInteracts"), vec![120.0, 240.0, 360.0]);
    assert!(
        run.column("AverageEpRet").iter().all(|x| x.is_nan()),
        "no episode can end in 60 steps"
    );
    assert!(run.column("LossV").iter().all(|x| x.is_finite()));
}

/// The bar with two workers: 20 epochs x 4000 steps, last-5 mean AverageEpRet >= 450
/// (measured: 500.0, 480.2, 491.7; about 20 s for the three runs).
#[test]
fn ppo_cartpole_with_two_workers_learns_for_seeds_0_1_2() {
    let env = make("CartPole-v1");
    let mut failures = Vec::new();
    for seed in [0, 1, 2] {
        let cfg = PpoConfig {
            seed,
            epochs: 20,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let run = ppo(
            &env,
            &cfg,
            quiet(),
            &Exec {
                cpu: 2,
                ..Default::default()
            },
            &Default::default(),
        )
        .unwrap();
        let last5 = run.last_mean("AverageEpRet", 5);
        let col: Vec<i64> = run
            .column("AverageEpRet")
            .iter()
            .map(|x| x.round() as i64)
            .collect();
        eprintln!(
            "--cpu 2 seed {seed}: last-5 mean AverageEpRet {last5:.1} in {:.1}s; {col:?}",
            t.elapsed().as_secs_f64()
        );
        if last5 < 450.0 {
            failures.push(format!("seed {seed}: {last5:.1}"));
        }
    }
    assert!(failures.is_empty(), "below the bar: {failures:?}");
}

/// A worker's error stops the whole group with that error (no worker is left waiting).
#[test]
fn a_bad_environment_fails_cleanly_with_several_workers() {
    let env =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("NoSuchEnv-v0")?) };
    let cfg = PpoConfig {
        epochs: 1,
        steps_per_epoch: 100,
        ..Default::default()
    };
    let err = ppo(
        &env,
        &cfg,
        quiet(),
        &Exec {
            cpu: 2,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("NoSuchEnv"), "{err}");
}
