//! The test suite's own entry points: `scripts/test-all.sh` stops when the Python environment
//! for the Gymnasium bridge cannot be made (so a green CI shows that the bridge was tested),
//! and skipping a missing dependency is allowed only where the learner chose the native-only
//! tutor.
//!
//! The script is run on a copy of itself in a scratch "workspace" whose `cargo` is a stand-in
//! on the PATH that only records its arguments, so nothing is built or run recursively.

#[path = "common/deps.rs"]
mod deps;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

#[test]
fn skipping_is_allowed_only_for_a_chosen_native_only_run_outside_ci() {
    // (ci, native_only, venv_exists) -> may skip
    let table = [
        ((false, true, false), true),
        ((false, false, false), false),
        ((true, true, false), false),
        ((false, true, true), false),
        ((true, false, true), false),
        ((true, true, true), false),
        ((false, false, true), false),
        ((true, false, false), false),
    ];
    for ((ci, native_only, venv), may_skip) in table {
        assert_eq!(
            deps::skip_allowed_in(ci, native_only, venv).is_some(),
            may_skip,
            "CI={ci} NATIVE_ONLY={native_only} .venv={venv}"
        );
    }
}

#[test]
fn a_missing_dependency_fails_unless_skipping_was_chosen() {
    let outcome = std::panic::catch_unwind(|| deps::require("Frobnicator", Err("gone".into())));
    match deps::skip_allowed() {
        Some(_) => assert_eq!(outcome.ok(), Some(false)),
        None => {
            let panic = outcome.expect_err("a missing dependency must fail the test");
            let msg = panic.downcast_ref::<String>().cloned().unwrap_or_default();
            assert!(msg.contains("Frobnicator") && msg.contains("gone"), "{msg}");
            assert!(msg.contains("scripts/test-all.sh"), "{msg}");
        }
    }
    assert!(deps::require("Present", Ok(())));
}

/// A scratch copy of the two scripts, with a `cargo` stand-in that writes its arguments to
/// `cargo-called` and succeeds.
struct Scratch {
    _dir: tempfile::TempDir,
    root: PathBuf,
    bin: PathBuf,
}

impl Scratch {
    fn new() -> Scratch {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("ws");
        let bin = dir.path().join("bin");
        std::fs::create_dir_all(root.join("scripts")).unwrap();
        std::fs::create_dir_all(&bin).unwrap();
        let here = Path::new(env!("CARGO_MANIFEST_DIR"));
        for script in ["test-all.sh", "setup-python.sh"] {
            std::fs::copy(
                here.join("scripts").join(script),
                root.join("scripts").join(script),
            )
            .unwrap();
        }
        let cargo = bin.join("cargo");
        std::fs::write(
            &cargo,
            format!(
                "#!/bin/sh\necho \"$@\" > '{}'\n",
                root.join("cargo-called").display()
            ),
        )
        .unwrap();
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(&cargo, std::fs::Permissions::from_mode(0o755)).unwrap();
        Scratch {
            _dir: dir,
            root,
            bin,
        }
    }

    fn run(&self, envs: &[(&str, &str)]) -> Output {
        let path = format!(
            "{}:{}",
            self.bin.display(),
            std::env::var("PATH").unwrap_or_default()
        );
        let mut cmd = Command::new("bash");
        cmd.arg(self.root.join("scripts/test-all.sh"))
            .env("PATH", path)
            .env_remove("CI")
            .env_remove("SPINUP_TUTOR_NATIVE_ONLY")
            .env_remove("VIRTUAL_ENV");
        for (k, v) in envs {
            cmd.env(k, v);
        }
        cmd.output().unwrap()
    }

    fn cargo_called(&self) -> Option<String> {
        std::fs::read_to_string(self.root.join("cargo-called")).ok()
    }
}

fn text(out: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn test_all_fails_without_running_the_tests_when_the_python_setup_fails() {
    let scratch = Scratch::new();
    let out = scratch.run(&[("PYO3_PYTHON", "/nonexistent/python3")]);
    assert!(!out.status.success(), "{}", text(&out));
    assert_eq!(scratch.cargo_called(), None, "the tests ran anyway");
    let said = text(&out);
    assert!(said.contains("could not prepare .venv"), "{said}");
    assert!(said.contains("SPINUP_TUTOR_NATIVE_ONLY=1"), "{said}");

    // The same under CI, where native-only is refused outright.
    let out = scratch.run(&[("CI", "true"), ("SPINUP_TUTOR_NATIVE_ONLY", "1")]);
    assert!(!out.status.success(), "{}", text(&out));
    assert_eq!(scratch.cargo_called(), None);
    assert!(text(&out).contains("not allowed in CI"), "{}", text(&out));
}

#[test]
fn a_chosen_native_only_run_goes_on_without_python() {
    let scratch = Scratch::new();
    let out = scratch.run(&[
        ("SPINUP_TUTOR_NATIVE_ONLY", "1"),
        ("PYO3_PYTHON", "/nonexistent/python3"),
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert_eq!(
        scratch.cargo_called().as_deref().map(str::trim),
        Some("test --workspace --release")
    );
    assert!(!scratch.root.join(".venv").exists());

    // A .venv says the Python side is wanted: native-only is refused then.
    std::fs::create_dir(scratch.root.join(".venv")).unwrap();
    std::fs::remove_file(scratch.root.join("cargo-called")).unwrap();
    let out = scratch.run(&[("SPINUP_TUTOR_NATIVE_ONLY", "1")]);
    assert!(!out.status.success(), "{}", text(&out));
    assert_eq!(scratch.cargo_called(), None);
}
