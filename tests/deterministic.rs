//! `--deterministic`: a seeded run ends with the same parameters, bit for bit, whichever vector
//! code runs. Each run is the real binary with `SPINUP_SIMD` forcing one of the paths this CPU
//! has (scalar and AVX2 here, AVX-512 where the CPU has it); the final saved models are hashed.

use std::collections::BTreeMap;
use std::hash::Hasher;
use std::path::{Path, PathBuf};
use std::process::Command;

use candle_core::{Device, Tensor, Var};
use spinup::nn::{seeded_rng, Linear, ParamSet, SimdPath};

/// Run `spinup-tutor run ARGS` with `SPINUP_SIMD=path` in a fresh directory; the run directory.
fn run(tmp: &Path, name: &str, path: SimdPath, deterministic: bool, args: &[&str]) -> PathBuf {
    let data = tmp.join(format!("{name}_{}_{deterministic}", path.name()));
    let mut all: Vec<&str> = vec!["run"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--exp_name", name, "--data_dir"]);
    let data_s = data.to_string_lossy().to_string();
    all.push(&data_s);
    if deterministic {
        all.push("--deterministic");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .args(&all)
        .env("SPINUP_SIMD", path.name())
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("the binary runs");
    assert!(
        out.status.success(),
        "{all:?} with SPINUP_SIMD={}: {}",
        path.name(),
        String::from_utf8_lossy(&out.stderr)
    );
    let dir = data.join(name).join(format!("{name}_s0"));
    assert!(
        dir.join("rs_save").is_dir(),
        "no rs_save in {}",
        dir.display()
    );
    dir
}

/// A hash of the final saved model: rs_save/model.safetensors (every network's parameters) and
/// model.json. (The checkpoint also records the wall-clock time, so it differs between runs.)
fn saved_hash(dir: &Path) -> u64 {
    let mut files = BTreeMap::new();
    for name in ["model.safetensors", "model.json"] {
        let p = dir.join("rs_save").join(name);
        let bytes = std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        files.insert(name, bytes);
    }
    let mut h = std::hash::DefaultHasher::new();
    for (name, bytes) in &files {
        h.write(name.as_bytes());
        h.write(bytes);
    }
    h.finish()
}

fn same_on_every_path(name: &str, args: &[&str]) -> Vec<(SimdPath, u64)> {
    let tmp = tempfile::tempdir().unwrap();
    let paths = SimdPath::available();
    assert!(
        paths.len() >= 2,
        "this CPU has only {paths:?}: nothing to compare"
    );
    let hashes: Vec<(SimdPath, u64)> = paths
        .iter()
        .map(|&p| (p, saved_hash(&run(tmp.path(), name, p, true, args))))
        .collect();
    for (p, h) in &hashes[1..] {
        assert_eq!(
            *h,
            hashes[0].1,
            "{name}: --deterministic gave different parameters on {} than on {}",
            p.name(),
            hashes[0].0.name()
        );
    }
    hashes
}

const PPO: &[&str] = &[
    "ppo",
    "--env",
    "CartPole-v1",
    "--epochs",
    "2",
    "--steps_per_epoch",
    "500",
    "--hid",
    "[32,32]",
    "--train_pi_iters",
    "10",
    "--train_v_iters",
    "10",
    "--seed",
    "0",
];

#[test]
fn ppo_cartpole_is_the_same_on_every_simd_path() {
    same_on_every_path("det_ppo", PPO);
}

#[test]
fn the_default_mode_differs_between_paths_so_the_test_can_tell() {
    // Control: without --deterministic, forcing another path changes tanh's arithmetic (FMA or
    // not), and the parameters with it; the hashes above would show a broken deterministic mode.
    let tmp = tempfile::tempdir().unwrap();
    let paths = SimdPath::available();
    let a = saved_hash(&run(tmp.path(), "ctl", paths[0], false, PPO));
    let b = saved_hash(&run(tmp.path(), "ctl", paths[1], false, PPO));
    assert_ne!(
        a,
        b,
        "default mode on {} and {} gave the same parameters",
        paths[0].name(),
        paths[1].name()
    );
}

#[test]
fn td3_pendulum_is_the_same_on_every_simd_path() {
    same_on_every_path(
        "det_td3",
        &[
            "td3",
            "--env",
            "Pendulum-v1",
            "--epochs",
            "1",
            "--steps_per_epoch",
            "400",
            "--start_steps",
            "100",
            "--update_after",
            "100",
            "--update_every",
            "50",
            "--batch_size",
            "32",
            "--num_test_episodes",
            "1",
            "--hid",
            "[32,32]",
            "--seed",
            "0",
        ],
    );
}

#[test]
fn sac_pendulum_is_the_same_on_every_simd_path() {
    // SAC's policy heads are `Linear` layers: the deterministic matmul op with its backward.
    same_on_every_path(
        "det_sac",
        &[
            "sac",
            "--env",
            "Pendulum-v1",
            "--epochs",
            "1",
            "--steps_per_epoch",
            "300",
            "--start_steps",
            "100",
            "--update_after",
            "100",
            "--update_every",
            "50",
            "--batch_size",
            "32",
            "--num_test_episodes",
            "1",
            "--hid",
            "[32,32]",
            "--seed",
            "0",
        ],
    );
}

#[test]
fn deterministic_linear_matches_candle_in_value_and_gradient() {
    spinup::nn::set_deterministic(true);
    let mut ps = ParamSet::new();
    let lin = Linear::new(&mut ps, "l", 7, 5, &mut seeded_rng(3)).unwrap();
    let xv: Vec<f32> = (0..9 * 7)
        .map(|i| ((i * 13 % 17) as f32 - 8.0) / 5.0)
        .collect();
    let x = Var::from_tensor(&Tensor::from_vec(xv, (9, 7), &Device::Cpu).unwrap()).unwrap();
    let wt: Vec<f32> = (0..45).map(|i| (i % 7) as f32 - 3.0).collect();
    let wt = Tensor::from_vec(wt, (9, 5), &Device::Cpu).unwrap();
    let det = (lin.forward(x.as_tensor()).unwrap() * &wt)
        .unwrap()
        .sum_all()
        .unwrap();
    let plain = (x
        .as_tensor()
        .matmul(lin.weight.as_tensor())
        .unwrap()
        .broadcast_add(lin.bias.as_tensor())
        .unwrap()
        * &wt)
        .unwrap()
        .sum_all()
        .unwrap();
    let close = |a: &Tensor, b: &Tensor, what: &str| {
        let (a, b) = (
            a.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            b.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
        );
        assert_eq!(a.len(), b.len());
        for (a, b) in a.iter().zip(&b) {
            assert!(
                (a - b).abs() <= 1e-4 * (1.0 + b.abs()),
                "{what}: {a} vs {b}"
            );
        }
    };
    close(&det, &plain, "value");
    let (gd, gp) = (det.backward().unwrap(), plain.backward().unwrap());
    for (t, what) in [
        (x.as_tensor(), "dx"),
        (lin.weight.as_tensor(), "dW"),
        (lin.bias.as_tensor(), "db"),
    ] {
        close(gd.get(t).unwrap(), gp.get(t).unwrap(), what);
    }
}

#[test]
fn a_bad_simd_value_is_a_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .arg("run")
        .args(PPO)
        .arg("--data_dir")
        .arg(tmp.path())
        .env("SPINUP_SIMD", "avx9")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("SPINUP_SIMD='avx9'") && err.contains("scalar, avx2 or avx512"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// Start `spinup-tutor run ARGS` (exp_name det, in `data`) on SIMD `path`, kill it once two
/// epochs are written and before its last, and return its run directory.
fn run_and_kill(data: &Path, args: &[&str], deterministic: bool, path: SimdPath) -> PathBuf {
    use std::time::{Duration, Instant};
    let mut all: Vec<String> = ["run"].iter().chain(args).map(|s| s.to_string()).collect();
    all.extend(["--exp_name", "det", "--data_dir"].map(String::from));
    all.push(data.display().to_string());
    if deterministic {
        all.push("--deterministic".into());
    }
    let mut child = Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .args(&all)
        .env("SPINUP_SIMD", path.name())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let dir = data.join("det").join("det_s0");
    let rows = || {
        std::fs::read_to_string(dir.join("progress.txt"))
            .map(|t| t.lines().count().saturating_sub(1))
            .unwrap_or(0)
    };
    let t = Instant::now();
    while rows() < 2 && t.elapsed() < Duration::from_secs(600) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!((2..5).contains(&rows()), "killed after {} epochs", rows());
    dir
}

/// A run made with `--deterministic`, killed partway and resumed without the flag, continues in
/// deterministic mode (its config.json says so) on another SIMD path, and ends with the same
/// parameters as the uninterrupted run; asking for `--deterministic` when resuming a run made
/// without it is refused.
#[test]
fn a_deterministic_run_resumes_deterministically_on_another_path() {
    let tmp = tempfile::tempdir().unwrap();
    let paths = SimdPath::available();
    let (first, last) = (paths[0], *paths.last().unwrap());
    let args: Vec<&str> = [
        "ppo",
        "--env",
        "CartPole-v1",
        "--epochs",
        "5",
        "--steps_per_epoch",
        "800",
        "--hid",
        "[32,32]",
        "--seed",
        "0",
    ]
    .to_vec();
    let straight = run(tmp.path(), "det", last, true, &args);

    // The same run on the other path, killed once two epochs are written.
    let dir = run_and_kill(&tmp.path().join("killed"), &args, true, first);
    // Resumed on the other path, without the flag: deterministic all the same.
    let resume = |extra: &[&str], path: SimdPath| {
        Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
            .args(["run", "ppo", "--resume"])
            .arg(&dir)
            .args(extra)
            .env("SPINUP_SIMD", path.name())
            .output()
            .unwrap()
    };
    let out = resume(&[], last);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        saved_hash(&dir),
        saved_hash(&straight),
        "the resumed deterministic run ended elsewhere than the uninterrupted one"
    );

    // A run made without --deterministic cannot be resumed with it.
    let pdir = run_and_kill(&tmp.path().join("plain"), &args, false, first);
    let out = Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .args(["run", "ppo", "--deterministic", "--resume"])
        .arg(&pdir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("made without it"), "{err}");
}
