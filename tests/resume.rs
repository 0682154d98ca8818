//! Resuming interrupted runs from their checkpoints.
//!
//! In-process: a run stopped after an epoch (the TUI's stop flag) and resumed ends with the same
//! parameters, bit for bit, as an uninterrupted run. With the real binary: a run killed with
//! SIGKILL in the middle of an epoch and resumed with `--resume` has every epoch exactly once in
//! progress.txt, and the same final model as an uninterrupted run. Refusals name the difference.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use spinup::algos::ddpg::{ddpg, DdpgConfig};
use spinup::algos::dqn::{dqn, DqnConfig};
use spinup::algos::ppo::{ppo, PpoConfig};
use spinup::algos::sac::{sac, Alpha, SacConfig};
use spinup::algos::td3::{td3, Td3Config};
use spinup::algos::trpo::{trpo, TrpoConfig};
use spinup::algos::vpg::{vpg, VpgConfig};
use spinup::algos::{AcKwargs, Exec, RunOptions, RunSummary};
use spinup::nn::Activation;

fn make(id: &'static str) -> impl Fn() -> anyhow::Result<Box<dyn spinup::env::Env>> + Sync {
    move || Ok(spinup::env::make(id)?)
}

fn small() -> AcKwargs {
    AcKwargs {
        hidden_sizes: vec![16, 16],
        activation: Activation::Tanh,
    }
}

/// Options writing into `dir` that ask the run to stop once `stop_after` epochs are done.
fn opts(dir: &Path, stop_after: Option<usize>) -> RunOptions {
    let mut o = RunOptions::quiet(Some(dir), "resume_test");
    if let Some(n) = stop_after {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let mut rows = 0;
        o.hooks.push(Box::new(move |_row| {
            rows += 1;
            if rows == n {
                flag.store(true, Ordering::Relaxed);
            }
        }));
        o.stop = Some(stop);
    }
    o
}

fn model(dir: &Path) -> Vec<u8> {
    std::fs::read(dir.join("rs_save/model.safetensors")).unwrap()
}

fn progress_epochs(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("progress.txt")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let col = header.iter().position(|h| *h == "Epoch").unwrap();
    lines
        .map(|l| {
            let v: Vec<&str> = l.split('\t').collect();
            assert_eq!(v.len(), header.len(), "a torn row: {l:?}");
            v[col].to_string()
        })
        .collect()
}

/// Run `f` uninterrupted in one directory, and stopped after `stop_after` epochs then resumed in
/// another; the final models must be the same bytes.
fn stop_and_resume_matches(
    name: &str,
    stop_after: usize,
    epochs: usize,
    f: impl Fn(RunOptions, &Exec) -> anyhow::Result<RunSummary>,
    cpu: usize,
) {
    stop_and_resume_matches_from(name, 0, stop_after, epochs, f, cpu)
}

/// As [`stop_and_resume_matches`], for runs whose first epoch is numbered `first_epoch` (the
/// off-policy algorithms count from 1).
fn stop_and_resume_matches_from(
    name: &str,
    first_epoch: usize,
    stop_after: usize,
    epochs: usize,
    f: impl Fn(RunOptions, &Exec) -> anyhow::Result<RunSummary>,
    cpu: usize,
) {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("straight"), tmp.path().join("resumed"));
    f(
        opts(&a, None),
        &Exec {
            cpu,
            ..Default::default()
        },
    )
    .unwrap();
    let first = f(
        opts(&b, Some(stop_after)),
        &Exec {
            cpu,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(
        first.rows.len(),
        stop_after,
        "{name}: the stop flag ends the run after that epoch"
    );
    let resumed = f(
        opts(&b, None),
        &Exec {
            cpu,
            resume: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(
        resumed.rows.len(),
        epochs,
        "{name}: the summary holds the earlier epochs too"
    );
    let want: Vec<String> = (first_epoch..first_epoch + epochs)
        .map(|e| e.to_string())
        .collect();
    assert_eq!(progress_epochs(&b), want, "{name}: progress.txt");
    assert!(
        model(&a) == model(&b),
        "{name}: the resumed run's final parameters differ from the uninterrupted run's"
    );
    // Same learning curve too (except the wall-clock column).
    let straight = std::fs::read_to_string(a.join("progress.txt")).unwrap();
    let again = std::fs::read_to_string(b.join("progress.txt")).unwrap();
    let strip = |t: &str| -> Vec<String> {
        t.lines()
            .map(|l| {
                l.rsplit_once('\t')
                    .map(|(x, _)| x.to_string())
                    .unwrap_or_default()
            })
            .collect()
    };
    assert_eq!(
        strip(&straight),
        strip(&again),
        "{name}: progress.txt values"
    );
}

#[test]
fn on_policy_runs_resume_bit_for_bit() {
    let env = make("CartPole-v1");
    let cfg = PpoConfig {
        seed: 3,
        epochs: 4,
        steps_per_epoch: 600,
        ac_kwargs: small(),
        save_freq: 100,
        ..Default::default()
    };
    stop_and_resume_matches(
        "ppo",
        2,
        4,
        |o, e| ppo(&env, &cfg, o, e, &Default::default()),
        1,
    );
    stop_and_resume_matches(
        "ppo --cpu 2",
        1,
        4,
        |o, e| ppo(&env, &cfg, o, e, &Default::default()),
        2,
    );
    let cfg = VpgConfig {
        seed: 4,
        epochs: 3,
        steps_per_epoch: 500,
        ac_kwargs: small(),
        ..Default::default()
    };
    stop_and_resume_matches(
        "vpg",
        1,
        3,
        |o, e| vpg(&env, &cfg, o, e, &Default::default()),
        1,
    );
    let pend = make("Pendulum-v1");
    let cfg = TrpoConfig {
        seed: 5,
        epochs: 3,
        steps_per_epoch: 400,
        ac_kwargs: small(),
        ..Default::default()
    };
    stop_and_resume_matches(
        "trpo",
        2,
        3,
        |o, e| trpo(&pend, &cfg, o, e, &Default::default()),
        1,
    );
}

#[test]
fn off_policy_runs_resume_with_their_replay_buffer() {
    let env = make("Pendulum-v1");
    let cfg = Td3Config {
        seed: 1,
        epochs: 3,
        steps_per_epoch: 300,
        start_steps: 200,
        update_after: 100,
        update_every: 50,
        num_test_episodes: 1,
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![16],
            activation: Activation::Relu,
        },
        ..Default::default()
    };
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("td3");
    td3(
        &env,
        &cfg,
        opts(&dir, Some(1)),
        &Exec::default(),
        &Default::default(),
    )
    .unwrap();
    let ck = spinup::algos::checkpoint::Checkpoint::load(&dir)
        .unwrap()
        .unwrap();
    assert_eq!(ck.info.epochs_done, 1);
    assert_eq!(
        ck.get("replay.rew").unwrap().len(),
        300,
        "the replay buffer is in the checkpoint"
    );
    let run = td3(
        &env,
        &cfg,
        opts(&dir, None),
        &Exec {
            resume: true,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap();
    assert_eq!(run.column("TotalEnvInteracts"), vec![300.0, 600.0, 900.0]);
    assert_eq!(progress_epochs(&dir), vec!["1", "2", "3"]);
    let ck = spinup::algos::checkpoint::Checkpoint::load(&dir)
        .unwrap()
        .unwrap();
    assert_eq!(
        (ck.info.epochs_done, ck.get("replay.rew").unwrap().len()),
        (3, 900)
    );
}

/// The Adam step count `t` of optimizer `name` in `dir`'s checkpoint, and its epochs done.
fn adam_steps(dir: &Path, name: &str) -> (u64, usize) {
    let ck = spinup::algos::checkpoint::Checkpoint::load(dir)
        .unwrap()
        .unwrap();
    let t = ck.info.state[name]["t"].as_u64().unwrap();
    (t, ck.info.epochs_done)
}

#[test]
fn sac_and_ddpg_resume_their_optimizers_and_log_alpha() {
    // The off-policy runs start a new episode when resumed, so their parameters are not compared
    // bit for bit; what the checkpoint restores is: SAC's log alpha and its optimizer (kept beside
    // the shared off-policy state) and every optimizer's step count, which continues.
    // Updates: every 50 steps from step 100, 50 each: 200 in epoch 1, 800 in 3 epochs.
    let env = make("Pendulum-v1");
    let relu16 = AcKwargs {
        hidden_sizes: vec![16],
        activation: Activation::Relu,
    };
    let tmp = tempfile::tempdir().unwrap();
    for alpha in [Alpha::Fixed(0.2), Alpha::Auto] {
        let cfg = SacConfig {
            seed: 4,
            epochs: 3,
            steps_per_epoch: 300,
            start_steps: 200,
            update_after: 100,
            update_every: 50,
            num_test_episodes: 1,
            alpha,
            ac_kwargs: relu16.clone(),
            ..Default::default()
        };
        let dir = tmp.path().join(format!("sac_{alpha}"));
        sac(&env, &cfg, opts(&dir, Some(1)), &Exec::default()).unwrap();
        let learned = alpha == Alpha::Auto;
        let ck = spinup::algos::checkpoint::Checkpoint::load(&dir)
            .unwrap()
            .unwrap();
        let log_alpha = ck.get("log_alpha").unwrap().to_vec();
        assert_eq!(log_alpha.len(), 1);
        assert_eq!(
            log_alpha[0] != 0.0,
            learned,
            "{alpha}: log alpha {log_alpha:?}"
        );
        let alpha_steps = if learned { 200 } else { 0 };
        assert_eq!(adam_steps(&dir, "alpha_optimizer"), (alpha_steps, 1));
        assert_eq!(adam_steps(&dir, "q_optimizer"), (200, 1));
        let resume = Exec {
            resume: true,
            ..Default::default()
        };
        let run = sac(&env, &cfg, opts(&dir, None), &resume).unwrap();
        assert_eq!(run.column("TotalEnvInteracts"), vec![300.0, 600.0, 900.0]);
        assert_eq!(progress_epochs(&dir), vec!["1", "2", "3"]);
        let alpha_steps = if learned { 800 } else { 0 };
        assert_eq!(adam_steps(&dir, "alpha_optimizer"), (alpha_steps, 3));
        assert_eq!(adam_steps(&dir, "pi_optimizer"), (800, 3));
    }
    let cfg = DdpgConfig {
        seed: 5,
        epochs: 3,
        steps_per_epoch: 300,
        start_steps: 200,
        update_after: 100,
        update_every: 50,
        num_test_episodes: 1,
        ac_kwargs: relu16,
        ..Default::default()
    };
    let dir = tmp.path().join("ddpg");
    ddpg(
        &env,
        &cfg,
        opts(&dir, Some(1)),
        &Exec::default(),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(adam_steps(&dir, "pi_optimizer"), (200, 1));
    let resume = Exec {
        resume: true,
        ..Default::default()
    };
    ddpg(&env, &cfg, opts(&dir, None), &resume, &Default::default()).unwrap();
    assert_eq!(progress_epochs(&dir), vec!["1", "2", "3"]);
    assert_eq!(adam_steps(&dir, "q_optimizer"), (800, 3));
}

#[test]
fn dqn_resumes_bit_for_bit_with_its_replay_buffer() {
    let env = make("CartPole-v1");
    // 4 epochs of 300 steps: learning from step 200, the buffer (500) wrapping in epoch 2, hard
    // target copies every 50 steps; then the same with polyak averaging and double DQN.
    let cfg = DqnConfig {
        seed: 2,
        epochs: 4,
        steps_per_epoch: 300,
        replay_size: 500,
        start_steps: 200,
        update_every: 2,
        batch_size: 32,
        target_update_every: 50,
        num_test_episodes: 2,
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![16],
            activation: Activation::Relu,
        },
        ..Default::default()
    };
    stop_and_resume_matches_from(
        "dqn",
        1,
        2,
        4,
        |o, e| dqn(&env, &cfg, o, e, &Default::default()),
        1,
    );
    let cfg = DqnConfig {
        polyak: 0.9,
        double: true,
        ..cfg
    };
    stop_and_resume_matches_from(
        "dqn --double",
        1,
        1,
        4,
        |o, e| dqn(&env, &cfg, o, e, &Default::default()),
        1,
    );
}

#[test]
fn resuming_is_refused_with_the_difference_named() {
    let env = make("CartPole-v1");
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let cfg = PpoConfig {
        seed: 0,
        epochs: 2,
        steps_per_epoch: 300,
        ac_kwargs: small(),
        ..Default::default()
    };
    ppo(
        &env,
        &cfg,
        opts(&dir, Some(1)),
        &Exec::default(),
        &Default::default(),
    )
    .unwrap();

    let changed = PpoConfig {
        pi_lr: 1e-3,
        ..cfg.clone()
    };
    let err = ppo(
        &env,
        &changed,
        opts(&dir, None),
        &Exec {
            resume: true,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("--pi_lr: the run has 0.0003, now 0.001"),
        "{err}"
    );
    let err = ppo(
        &env,
        &cfg,
        opts(&dir, None),
        &Exec {
            resume: true,
            cpu: 2,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("--cpu 1, not 2"), "{err}");
    let vcfg = VpgConfig {
        seed: 0,
        epochs: 2,
        steps_per_epoch: 300,
        ac_kwargs: small(),
        ..Default::default()
    };
    let err = vpg(
        &env,
        &vcfg,
        opts(&dir, None),
        &Exec {
            resume: true,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("the run is ppo, not vpg"), "{err}");
    let other = make("Acrobot-v1");
    let err = ppo(
        &other,
        &cfg,
        opts(&dir, None),
        &Exec {
            resume: true,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("environment is CartPole-v1, not Acrobot-v1"),
        "{err}"
    );
    // None of the refusals touched the run: it still resumes, and then it is finished.
    assert_eq!(progress_epochs(&dir), vec!["0"]);
    ppo(
        &env,
        &cfg,
        opts(&dir, None),
        &Exec {
            resume: true,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap();
    let err = ppo(
        &env,
        &cfg,
        opts(&dir, None),
        &Exec {
            resume: true,
            ..Default::default()
        },
        &Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("finished all its 2 epochs"), "{err}");
    let info = spinup::run::resume_info(&dir).unwrap();
    assert!(info.finished() && info.algo == "ppo" && info.env_name == "CartPole-v1");
    let err = spinup::run::resume(&tmp.path().join("nothing"), RunOptions::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("no checkpoint"), "{err}");
}

/// The binary under test: Cargo's when this file is a test of the main crate, else
/// `SPINUP_TUTOR_BIN` (the engine-only scratch build has no binary).
fn binary() -> Option<PathBuf> {
    option_env!("CARGO_BIN_EXE_spinup-tutor")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("SPINUP_TUTOR_BIN").map(PathBuf::from))
        .filter(|p| p.exists())
}

fn run_dir(data: &Path) -> PathBuf {
    data.join("kill").join("kill_s3")
}

fn rows(dir: &Path) -> usize {
    std::fs::read_to_string(dir.join("progress.txt"))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

#[test]
fn a_run_killed_mid_epoch_resumes_to_the_same_end() {
    let bin = binary().expect("cargo builds the spinup-tutor binary for integration tests");
    let tmp = tempfile::tempdir().unwrap();
    let args = |data: &Path| -> Vec<String> {
        let a = "run ppo --env CartPole-v1 --exp_name kill --seed 3 --epochs 6 --steps_per_epoch 1500 --hid [32,32] --data_dir";
        a.split(' ')
            .map(str::to_string)
            .chain([data.display().to_string()])
            .collect()
    };
    let (straight, killed) = (tmp.path().join("straight"), tmp.path().join("killed"));
    let out = Command::new(&bin).args(args(&straight)).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // Kill the second run partway through an epoch: once two rows are written, wait a little.
    let mut child = Command::new(&bin)
        .args(args(&killed))
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let dir = run_dir(&killed);
    let t = Instant::now();
    while rows(&dir) < 2 && t.elapsed() < Duration::from_secs(600) {
        if child.try_wait().unwrap().is_some() {
            panic!("the run ended before it could be killed");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(150));
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let done = rows(&dir);
    assert!((2..6).contains(&done), "killed after {done} epochs");

    // The same command again, without --resume: refused, and --resume is offered.
    let out = Command::new(&bin).args(args(&killed)).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("continue it with --resume {}", dir.display()))
            && err.contains("of its 6 epochs"),
        "{err}"
    );

    let mut resume_args = args(&killed);
    resume_args.extend([
        // An f32 hyperparameter given again with its value is no difference.
        "--gamma".to_string(),
        "0.99".to_string(),
        "--resume".to_string(),
        dir.display().to_string(),
    ]);
    let out = Command::new(&bin).args(&resume_args).output().unwrap();
    assert!(
        out.status.success(),
        "resume failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(progress_epochs(&dir), vec!["0", "1", "2", "3", "4", "5"]);
    assert!(
        model(&run_dir(&straight)) == model(&dir),
        "the resumed run's final parameters differ"
    );

    // Resuming again: the run is finished. With a changed hyperparameter: named.
    let out = Command::new(&bin).args(&resume_args).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("finished all its 6 epochs"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The same command once more, without --resume: the finished run is not offered for it.
    let out = Command::new(&bin).args(args(&killed)).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("finished (6 epochs)") && !err.contains("--resume"),
        "{err}"
    );
    let mut changed = args(&killed);
    changed.extend(["--gamma", "0.9", "--resume"].map(str::to_string));
    changed.push(dir.display().to_string());
    let out = Command::new(&bin).args(&changed).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.code() == Some(2)
            && err.contains("--gamma: the run has 0.99, this command gives 0.9"),
        "{err}"
    );
}
