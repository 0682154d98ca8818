//! Discrete observations end to end: `spinup-tutor run ppo --env FrozenLake-v1` learns on the
//! native lake with one-hot observations and `test-policy` plays the result; algorithms that
//! cannot take a Discrete observation are refused with what would work.

use std::path::Path;
use std::process::{Command, Output};

fn tutor(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("the binary runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn ppo_runs_on_the_native_frozen_lake_and_test_policy_plays_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tutor(
        &[
            "run",
            "ppo",
            "--env",
            "FrozenLake-v1",
            "--epochs",
            "2",
            "--steps_per_epoch",
            "400",
            "--train_pi_iters",
            "5",
            "--train_v_iters",
            "5",
        ],
        tmp.path(),
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out));
    let run = tmp.path().join("data/cmd_ppo/cmd_ppo_s0");
    let progress = std::fs::read_to_string(run.join("progress.txt")).unwrap();
    let lines: Vec<&str> = progress.lines().collect();
    assert_eq!(lines.len(), 3, "a header and two epochs:\n{progress}");
    assert!(lines[0].starts_with("Epoch\tAverageEpRet"), "{progress}");
    let model = std::fs::read_to_string(run.join("rs_save/model.json")).unwrap();
    assert!(model.contains("\"Discrete\": 16"), "{model}");

    let played = tutor(
        &[
            "test-policy",
            run.to_str().unwrap(),
            "-n",
            "3",
            "--norender",
        ],
        tmp.path(),
    );
    assert_eq!(played.status.code(), Some(0), "{}", text(&played));
    let t = text(&played);
    assert_eq!(
        t.lines().filter(|l| l.starts_with("Episode ")).count(),
        3,
        "{t}"
    );
}

#[test]
fn algorithms_without_discrete_observations_say_what_would_work() {
    let tmp = tempfile::tempdir().unwrap();
    for (args, needles) in [
        (
            &["run", "simple_pg", "--env", "FrozenLake-v1"][..],
            &["Discrete(16) observations", "one-hot", "q_learning"][..],
        ),
        (
            &["run", "ddpg", "--env", "CliffWalking-v1"],
            &["continuous (Box) action space"],
        ),
    ] {
        let out = tutor(args, tmp.path());
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        let t = text(&out);
        for n in needles {
            assert!(t.contains(n), "{args:?}: {t}");
        }
        assert!(!t.contains("panicked"), "{t}");
        assert!(!tmp.path().join("data").exists(), "{args:?} created a run");
    }
    let help = text(&tutor(&["run", "--help"], tmp.path()));
    assert!(help.contains("one-hot"), "{help}");
}
