//! `spinup-tutor doctor`: what the tutor can run on this machine, and how to fix what's missing.

use std::fmt::Write as _;
use std::path::Path;

use crate::env::native::NATIVE_IDS;

/// A short report: the Python the Gymnasium bridge uses (path, version), the versions of
/// `gymnasium` and `mujoco` (or the command installing them), the native environments, and
/// whether `data_dir` is writable (it is created if missing).
pub fn doctor_report(data_dir: &Path) -> String {
    let mut report = String::from("spinup-tutor doctor\n\n");
    python_section(&mut report);
    let _ = writeln!(report, "{:<14}{}", "native envs", NATIVE_IDS.join(", "));
    let _ = writeln!(
        report,
        "{:<14}{}: {}",
        "data dir",
        data_dir.display(),
        data_dir_status(data_dir)
    );
    report
}

#[cfg(feature = "gymnasium")]
fn python_section(report: &mut String) {
    use crate::env::gym;

    let choice = gym::python_choice();
    let status = match gym::python_status() {
        Ok(status) => status,
        Err(why) => {
            let _ = writeln!(report, "{:<14}{why}", "Python");
            for note in &choice.notes {
                let _ = writeln!(report, "{:<14}{note}", "  note");
            }
            let _ = writeln!(report, "{:<14}unavailable without Python", "gymnasium");
            return;
        }
    };
    let line = |report: &mut String, label: &str, text: &str| {
        let _ = writeln!(report, "{label:<14}{text}");
    };
    line(
        report,
        "Python",
        &format!("{} (Python {})", choice.python.display(), status.version),
    );
    line(report, "  chosen as", &choice.source);
    line(report, "  sys.prefix", &status.prefix);
    line(report, "  libpython", &status.libpython);
    for note in &choice.notes {
        line(report, "  passed over", note);
    }
    let package = |found: &Result<String, String>, install: &str| match found {
        Ok(version) => version.clone(),
        Err(why) => format!(
            "missing ({why}); install with:  {}",
            choice.pip_install(install)
        ),
    };
    line(
        report,
        "gymnasium",
        &package(&status.gymnasium, "gymnasium"),
    );
    line(
        report,
        "mujoco",
        &package(&status.mujoco, "\"gymnasium[mujoco]\""),
    );
}

#[cfg(not(feature = "gymnasium"))]
fn python_section(report: &mut String) {
    let _ = writeln!(
        report,
        "{:<14}not used: this tutor was built without the `gymnasium` feature, so only \
         native environments run.\n{:<14}For Gymnasium environments rebuild with the default \
         features (`cargo build --release`) and `pip install gymnasium`.",
        "Python", ""
    );
}

/// "writable", "writable (created)" or "not writable (why)".
fn data_dir_status(dir: &Path) -> String {
    let existed = dir.is_dir();
    if let Err(err) = std::fs::create_dir_all(dir) {
        return format!("not writable: {err}");
    }
    let probe = dir.join(format!(".doctor-probe-{}", std::process::id()));
    match std::fs::write(&probe, b"ok") {
        Ok(()) => {
            let _ = std::fs::remove_file(&probe);
            if existed {
                "writable".to_string()
            } else {
                "writable (created)".to_string()
            }
        }
        Err(err) => format!("not writable: {err}"),
    }
}
