//! `spinup-tutor run` from the outside: bad input exits 2 and creates nothing, an existing run is
//! never written over without `--overwrite`, and `run --help` is help.

use std::path::Path;
use std::process::{Command, Output};

fn tutor(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn bad_values_exit_2_and_create_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::write(tmp.path().join("afile"), "x").unwrap();
    for (args, needle) in [
        (
            &["--epochs", "0"][..],
            "--epochs 0: not a valid value (a whole number >= 1 expected)",
        ),
        (
            &["--steps_per_epoch", "0"],
            "--steps_per_epoch 0: not a valid value (a whole number >= 1 expected)",
        ),
        (&["--gamma", "1.5"], "--gamma must be between 0 and 1"),
        (&["--pi_lr", "-1"], "--pi_lr must be a positive number"),
        (&["--hid", "[100000,100000]"], "choose smaller layers"),
        (&["--epochs", "abc"], "--epochs abc: not a valid value"),
        (&["--data_dir", "afile"], "is a file, not a directory"),
        (&["--exp_name", "../escape"], "not a plain name"),
        (&["--seed", "0", "0"], "seed 0 twice"),
    ] {
        let mut all = vec!["run", "ppo", "--env", "CartPole-v1"];
        all.extend_from_slice(args);
        let out = tutor(&all, tmp.path());
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(needle), "{args:?}: {}", stderr(&out));
        assert!(!stderr(&out).contains("panicked"), "{args:?}");
        let entries: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name())
            .collect();
        assert_eq!(entries, vec!["afile"], "{args:?} created something");
    }
}

#[test]
fn a_rerun_keeps_the_old_run_unless_overwrite_is_given() {
    let tmp = tempfile::tempdir().unwrap();
    let base = [
        "run",
        "vpg",
        "--env",
        "CartPole-v1",
        "--epochs",
        "1",
        "--steps_per_epoch",
        "200",
    ];
    let out = tutor(&base, tmp.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let dir = tmp.path().join("data/cmd_vpg/cmd_vpg_s0");
    let progress = std::fs::read_to_string(dir.join("progress.txt")).unwrap();
    let config = std::fs::read_to_string(dir.join("config.json")).unwrap();
    assert!(
        config.contains("\"gamma\": 0.99,"),
        "f32 values as written: {config}"
    );

    // Again, with other sizes: refused, nothing touched.
    let mut again = base.to_vec();
    again.extend(["--hid", "[8]"]);
    let out = tutor(&again, tmp.path());
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("already holds a run"),
        "{}",
        stderr(&out)
    );
    assert!(stderr(&out).contains("--overwrite"));
    assert!(
        !stderr(&out).contains("--resume"),
        "a finished run cannot be resumed: {}",
        stderr(&out)
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("progress.txt")).unwrap(),
        progress
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("config.json")).unwrap(),
        config
    );

    // A bad value with --overwrite: refused before the old run is removed.
    let mut bad = again.clone();
    bad.extend(["--overwrite", "--gamma", "2"]);
    let out = tutor(&bad, tmp.path());
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(dir.join("progress.txt")).unwrap(),
        progress
    );

    // --overwrite: the new run replaces every file of the old one.
    again.push("--overwrite");
    let out = tutor(&again, tmp.path());
    assert!(out.status.success(), "{}", stderr(&out));
    let hidden = |file: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["ac_kwargs"]["hidden_sizes"].clone()
    };
    assert_eq!(hidden("config.json"), serde_json::json!([8]));
    assert_eq!(
        hidden("rs_save/model.json"),
        serde_json::json!([8]),
        "the new run's model"
    );
}

#[test]
fn run_help_without_an_algorithm_is_help() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tutor(&["run", "--help"], tmp.path());
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(spinup::run::ALGOS.len(), 13);
    for algo in spinup::run::ALGOS {
        assert!(
            text.lines().any(|l| l.trim_start().starts_with(algo)),
            "{algo} missing from:\n{text}"
        );
    }
}

#[test]
fn a_closed_pipe_ends_the_program_without_a_panic() {
    // `spinup-tutor list | head -1`: the reader goes away after one line.
    let tmp = tempfile::tempdir().unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .args(["run", "ppo", "--help"])
        .current_dir(tmp.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
}

#[test]
fn verbose_is_the_tutors_flag_wherever_it_is_written() {
    // Error messages say "run with --verbose"; after `run ALGO` it must not be a hyperparameter.
    let tmp = tempfile::tempdir().unwrap();
    for args in [
        &[
            "run",
            "ppo",
            "--env",
            "CartPole-v1",
            "--epochs",
            "0",
            "--verbose",
        ][..],
        &[
            "run",
            "ppo",
            "--verbose",
            "--env",
            "CartPole-v1",
            "--epochs",
            "0",
        ],
        &[
            "--verbose",
            "run",
            "ppo",
            "--env",
            "CartPole-v1",
            "--epochs",
            "0",
        ],
    ] {
        let out = tutor(args, tmp.path());
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        // The real problem is reported, not the flag.
        assert!(
            stderr(&out).contains("--epochs 0: not a valid value (a whole number >= 1 expected)"),
            "{args:?}: {}",
            stderr(&out)
        );
    }
}
