//! What a test does when something it needs from outside Rust is missing: Python's Gymnasium,
//! MuJoCo, or `mpirun`.
//!
//! A test may skip only where the learner chose to go without it: `SPINUP_TUTOR_NATIVE_ONLY=1`
//! (what `scripts/test-all.sh` passes on for the native-only tutor), outside CI, and with no
//! project `.venv` (a `.venv` means the Python side was wanted). Everywhere else, and always
//! under `CI`, a missing dependency fails the test with what to do about it, so that a green
//! run shows that the bridge, MuJoCo and MPI really work.

#![allow(dead_code)]

use std::path::Path;

/// Why a missing dependency may be skipped here, or `None` if it must fail the test.
pub fn skip_allowed() -> Option<&'static str> {
    skip_allowed_in(
        std::env::var_os("CI").is_some_and(|v| !v.is_empty()),
        std::env::var("SPINUP_TUTOR_NATIVE_ONLY").is_ok_and(|v| v == "1"),
        Path::new(env!("CARGO_MANIFEST_DIR")).join(".venv").exists(),
    )
}

/// [`skip_allowed`] with its three inputs spelled out (tested below).
pub fn skip_allowed_in(ci: bool, native_only: bool, venv_exists: bool) -> Option<&'static str> {
    (native_only && !ci && !venv_exists).then_some("SPINUP_TUTOR_NATIVE_ONLY=1")
}

/// `true` if `status` is `Ok`. Otherwise either prints a `skipping:` note and returns `false`
/// (where the learner chose to go without `what`), or fails the test naming what to install.
pub fn require(what: &str, status: Result<(), String>) -> bool {
    let Err(why) = status else {
        return true;
    };
    let first_line = why.lines().next().unwrap_or_default();
    match skip_allowed() {
        Some(reason) => {
            // Straight to stderr, so that `cargo test` shows it for a passing test.
            use std::io::Write as _;
            let _ = writeln!(
                std::io::stderr(),
                "skipping: {what} is not available ({first_line}); allowed by {reason}"
            );
            false
        }
        None => panic!(
            "{what} is not available, and this test needs it:\n{why}\n\
             `scripts/test-all.sh` installs Gymnasium and MuJoCo into the project's .venv \
             (and `.ci/run` installs OpenMPI). To test the native-only tutor instead, run \
             `SPINUP_TUTOR_NATIVE_ONLY=1 scripts/test-all.sh` (outside CI, without a .venv)."
        ),
    }
}

/// Gymnasium through the tutor's Python.
#[cfg(feature = "gymnasium")]
pub fn gymnasium() -> bool {
    require("Gymnasium", spinup::env::gym::available())
}

/// Gymnasium with MuJoCo.
#[cfg(feature = "gymnasium")]
pub fn mujoco() -> bool {
    require(
        "Gymnasium with MuJoCo",
        spinup::env::gym::mujoco_available(),
    )
}

/// `mpirun` on the PATH.
pub fn mpirun() -> bool {
    let status = match std::process::Command::new("mpirun")
        .arg("--version")
        .output()
    {
        Ok(out) if out.status.success() => Ok(()),
        Ok(out) => Err(format!(
            "`mpirun --version` failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        )),
        Err(e) => Err(format!(
            "mpirun is not installed ({e}); apt-get install openmpi-bin libopenmpi-dev"
        )),
    };
    require("mpirun", status)
}
