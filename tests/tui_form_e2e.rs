//! End-to-end test of the Experiments form in a real terminal: the `spinup-tutor` binary in a
//! tmux pane of 80x24, driven with `send-keys` and read with `capture-pane`.
//!
//! The form checks each field as it is typed into: Epochs `-1` shows its ✗ at once (not
//! "✓ ready" until Enter), and the ✗ stays while another field is edited. Everything happens
//! in a temporary folder. Without tmux the test is skipped with a note, except under `CI`,
//! where a missing tmux is a failure.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

#[path = "common/tmux.rs"]
mod tmux;
use tmux::{sh, Tmux};

/// The form's row of a field (`│ Epochs   -1█  ✗ ...`), if on screen.
fn row<'a>(screen: &'a str, label: &str) -> Option<&'a str> {
    screen
        .lines()
        .find(|l| l.trim_start_matches('│').trim_start().starts_with(label))
}

fn s_has(screen: &str, needle: &str) -> bool {
    screen.contains(needle)
}

#[test]
fn the_form_marks_a_bad_value_as_it_is_typed_and_keeps_the_mark() {
    let have_tmux = Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success());
    if !have_tmux {
        assert!(
            std::env::var_os("CI").is_none(),
            "tmux is needed for the TUI end-to-end tests (apt-get install -y tmux)"
        );
        eprintln!("SKIPPED tui_form_e2e: tmux is not installed (apt-get install -y tmux)");
        return;
    }
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let (home, tutor_home, work) = (
        tmp.path().join("home"),
        tmp.path().join("tutor"),
        tmp.path().join("work"),
    );
    for d in [&home, &tutor_home, &work] {
        std::fs::create_dir_all(d).expect("create a folder");
    }
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let lessons = Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons");
    let tmux = Tmux {
        session: "form",
        key_delay: Duration::from_millis(80),
        socket: format!("spinup-form-e2e-{}", std::process::id()),
    };
    // The tutor itself in an 80x24 pane, Python kept out (native environments only).
    let command = format!(
        "cd {} && env -i PATH=\"$PATH\" HOME={} TERM=xterm-256color SPINUP_TUTOR_HOME={} \
         SPINUP_LESSONS_DIR={} {}",
        sh(&work),
        sh(&home),
        sh(&tutor_home),
        sh(&lessons),
        sh(&bin)
    );
    let out = tmux.cmd(&[
        "-f",
        "/dev/null",
        "new-session",
        "-d",
        "-s",
        "form",
        "-x",
        "80",
        "-y",
        "24",
        &command,
    ]);
    assert!(out.status.success(), "tmux new-session: {out:?}");
    tmux.wait_for("the course map", 20, |s| s.contains("course map"));

    tmux.keys(&["e"]);
    tmux.wait_for("the form", 10, |s| s.contains("New experiment: ppo"));

    // Epochs: type -1. The ✗ shows while typing, and "✓ ready" is gone.
    tmux.keys(&["Down", "Down", "Down", "Enter", "C-u"]);
    tmux.text("-1");
    let s = tmux.wait_for("✗ on the Epochs row while typing -1", 10, |s| {
        row(s, "Epochs").is_some_and(|r| r.contains("-1█") && r.contains('✗'))
    });
    assert!(!s.contains("✓ ready"), "still says ready:\n{s}");
    assert!(
        s.contains("a whole number >= 1 expected"),
        "the range error's wording:\n{s}"
    );

    // Another field is edited: the Epochs row keeps its ✗, while typing and after.
    tmux.keys(&["Enter", "Down", "Enter", "C-u"]);
    tmux.text("3000");
    tmux.wait_for("Steps per epoch being typed into", 10, |s| {
        row(s, "Steps per epoch").is_some_and(|r| r.contains("3000█"))
    });
    let s = tmux.screen();
    assert!(
        row(&s, "Epochs").is_some_and(|r| r.contains('✗')),
        "the ✗ of Epochs went away while another field was edited:\n{s}"
    );
    tmux.keys(&["Enter"]);
    let s = tmux.wait_for("the edit to end", 10, |s| {
        row(s, "Steps per epoch").is_some_and(|r| !r.contains('█'))
    });
    assert!(
        row(&s, "Epochs").is_some_and(|r| r.contains('✗')),
        "the ✗ of Epochs went away after another field was edited:\n{s}"
    );
    assert!(!s.contains("✓ ready"), "{s}");

    // Put it right: the ✗ goes and the form is ready.
    tmux.keys(&["Up", "Enter", "C-u"]);
    tmux.text("2");
    tmux.wait_for("the form to be ready again", 10, |s| {
        row(s, "Epochs").is_some_and(|r| !r.contains('✗')) && s.contains("✓ ready")
    });
    // Fields below the fold, and the Start button, are announced on the form's border.
    assert!(
        s_has(&tmux.screen(), "more below, then ▶ Start"),
        "{}",
        tmux.screen()
    );
    tmux.keys(&["Enter", "q", "q"]);
}
