//! PPO over MPI (`mpirun -np 2 spinup-tutor run ppo ...`, cargo feature `mpi`): two processes
//! train one run; only rank 0 writes, so there is one progress.txt, and its TotalEnvInteracts
//! equal the single-process run's. `.ci/run` runs this with `--features mpi`.
#![cfg(feature = "mpi")]

use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/deps.rs"]
mod deps;

fn binary() -> Option<PathBuf> {
    option_env!("CARGO_BIN_EXE_spinup-tutor")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("SPINUP_TUTOR_BIN").map(PathBuf::from))
        .filter(|p| p.exists())
}

fn column(dir: &Path, key: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("progress.txt")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    let col = header.iter().position(|h| *h == key).unwrap();
    lines
        .map(|l| l.split('\t').nth(col).unwrap().parse().unwrap())
        .collect()
}

fn progress_files(dir: &Path) -> usize {
    let mut n = 0;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().is_some_and(|n| n == "progress.txt") {
                n += 1;
            }
        }
    }
    n
}

#[test]
fn mpirun_two_processes_write_one_progress_file() {
    let bin = binary().expect("cargo builds the spinup-tutor binary for integration tests");
    if !deps::mpirun() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let args = |data: &Path| -> Vec<String> {
        "run ppo --env CartPole-v1 --exp_name mpi --seed 0 --epochs 3"
            .split(' ')
            .map(str::to_string)
            .chain(["--data_dir".to_string(), data.display().to_string()])
            .collect()
    };
    let (single, mpi) = (tmp.path().join("single"), tmp.path().join("mpi"));
    let out = Command::new(&bin).args(args(&single)).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // Root in a container or CI: Open MPI refuses root without these two.
    // A process left waiting in a collective (its partner gone) would hang the suite: give
    // the job 10 minutes (it takes seconds), then kill it and fail.
    let child = Command::new("mpirun")
        .args(["-np", "2", "--oversubscribe"])
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .arg(&bin)
        .args(args(&mpi))
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id();
    let (done_tx, done_rx) = std::sync::mpsc::channel();
    let waiter = std::thread::spawn(move || {
        let out = child.wait_with_output();
        let _ = done_tx.send(());
        out
    });
    if done_rx
        .recv_timeout(std::time::Duration::from_secs(600))
        .is_err()
    {
        let _ = Command::new("kill").args(["-9", &pid.to_string()]).status();
        panic!("mpirun -np 2 did not finish in 10 minutes (a process left waiting for another?)");
    }
    let out = waiter.join().unwrap().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "mpirun failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("2 MPI processes"),
        "the run did not use MPI:\n{stdout}"
    );
    assert_eq!(progress_files(&mpi), 1, "only rank 0 writes");
    let run = mpi.join("mpi").join("mpi_s0");
    assert_eq!(
        column(&run, "TotalEnvInteracts"),
        column(&single.join("mpi").join("mpi_s0"), "TotalEnvInteracts")
    );
    assert_eq!(
        column(&run, "TotalEnvInteracts"),
        vec![4000.0, 8000.0, 12000.0]
    );
    assert!(run.join("rs_save/model.safetensors").exists());
}
