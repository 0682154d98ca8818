//! End-to-end test of the Experiments form in a real terminal: the `spinup-tutor` binary in a
//! tmux pane of 80x24, driven with `send-keys` and read with `capture-pane`.
//!
//! The form checks each field as it is typed into: Epochs `-1` shows its ✗ at once (not
//! "✓ ready" until Enter), and the ✗ stays while another field is edited. Everything happens
//! in a temporary folder. Without tmux the test is skipped with a note, except under `CI`,
//! where a missing tmux is a failure.

use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "common/tmux.rs"]
mod tmux;
use tmux::{start_tutor, tmux_or_skip, Tmux};

/// The form's row of a field (`│ Epochs   -1█  ✗ ...`), if on screen.
fn row<'a>(screen: &'a str, label: &str) -> Option<&'a str> {
    screen
        .lines()
        .find(|l| l.trim_start_matches('│').trim_start().starts_with(label))
}

fn s_has(screen: &str, needle: &str) -> bool {
    screen.contains(needle)
}

/// The tutor in an 80x24 tmux pane, everything in `tmp`; `None` (skipped with a note) without
/// tmux, except under `CI`, where a missing tmux is a failure.
fn start(tmp: &Path, session: &'static str) -> Option<Tmux> {
    if !tmux_or_skip("tui_form_e2e") {
        return None;
    }
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let socket = format!("spinup-form-e2e-{}-{session}", std::process::id());
    let tmux = start_tutor(tmp, &bin, session, socket);
    tmux.keys(&["e"]);
    tmux.wait_for("the form", 10, |s| s.contains("New experiment: ppo"));
    Some(tmux)
}

#[test]
fn the_form_marks_a_bad_value_as_it_is_typed_and_keeps_the_mark() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let Some(tmux) = start(tmp.path(), "form") else {
        return;
    };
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

/// The rows inside the form's box (between its top and bottom border).
fn form_rows(screen: &str) -> Vec<&str> {
    screen
        .lines()
        .skip_while(|l| !l.starts_with("┌ New experiment"))
        .skip(1)
        .take_while(|l| !l.starts_with('└'))
        .collect()
}

/// The form's bottom border.
fn form_bottom(screen: &str) -> &str {
    screen
        .lines()
        .skip_while(|l| !l.starts_with("┌ New experiment"))
        .find(|l| l.starts_with('└'))
        .unwrap_or_else(|| panic!("no form on screen:\n{screen}"))
}

/// The number before `word` in `text` (`↓ 8 more below` → 8 for "more below").
fn number_before(text: &str, word: &str) -> Option<usize> {
    let head = &text[..text.find(word)?];
    head.split_whitespace().last()?.parse().ok()
}

#[test]
fn fields_and_the_start_button_below_the_fold_are_announced() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let Some(tmux) = start(tmp.path(), "fold") else {
        return;
    };
    // At 80x24 the last fields and the Start button are below the fold: the bottom border
    // says how many rows, and that Start comes after them.
    let s = tmux.screen();
    let bottom = form_bottom(&s);
    let below = number_before(bottom, "more below, then ▶ Start (PgDn, End)")
        .unwrap_or_else(|| panic!("no “more below” marker:\n{s}"));
    let shown = form_rows(&s).len();
    assert!(below > 0 && shown > 0, "{s}");
    assert!(!s.contains("▶ Start (r)"), "Start is on screen:\n{s}");
    assert!(!s.contains("Date in folder names"), "{s}");
    // End: Start is in view, the marker now counts the rows above, and together with the
    // rows in view they are every row of the form.
    tmux.keys(&["End"]);
    let s = tmux.wait_text("▶ Start (r)", 10);
    let above = number_before(form_bottom(&s), "above")
        .unwrap_or_else(|| panic!("no “above” marker after End:\n{s}"));
    assert!(!form_bottom(&s).contains("more below"), "{s}");
    assert!(s.contains("Date in folder names"), "{s}");
    assert_eq!(above + form_rows(&s).len(), below + shown, "{s}");
    // Home: back to the first rows, and the marker below again.
    tmux.keys(&["Home"]);
    let s = tmux.wait_for("the top of the form", 10, |s| {
        form_bottom(s).contains("more below")
    });
    assert!(!s.contains("▶ Start (r)"), "{s}");
    tmux.keys(&["q", "q"]);
}

/// What `spinup-tutor run` says about environment `env`, in the same bare environment as the
/// pane (its `error: ` prefix left out).
fn cli_message(tmp: &Path, env: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
        .args(["run", "ppo", "--env", env, "--epochs", "1"])
        .current_dir(tmp.join("work"))
        .env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap_or_default())
        .env("HOME", tmp.join("home"))
        .env("SPINUP_TUTOR_HOME", tmp.join("tutor"))
        .output()
        .expect("run spinup-tutor");
    assert_eq!(out.status.code(), Some(2), "{out:?}");
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    err.trim_start_matches("error: ").trim().to_string()
}

#[test]
fn an_unknown_environment_lists_the_native_ones_and_how_to_see_gymnasiums() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let Some(tmux) = start(tmp.path(), "env") else {
        return;
    };
    tmux.keys(&["Down", "Enter", "C-u"]);
    tmux.text("NoSuchEnv-v0");
    tmux.keys(&["Enter", "r"]);
    // Checked at once (no Gymnasium) or on launch (Gymnasium makes it): either way the row
    // is marked and the Errors list says what the command line says, every line of it.
    let s = tmux.wait_for("the environment's problem", 60, |s| {
        row(s, "Environment").is_some_and(|r| r.contains('✗')) && s.contains("Errors:")
    });
    assert!(
        row(&s, "Environment").is_some_and(|r| r.contains("unknown environment id")),
        "{s}"
    );
    // The information box (below the form's box, above the footer) without its wrapping.
    let info: String = s
        .lines()
        .skip_while(|l| !l.starts_with('└'))
        .skip(1)
        .collect::<Vec<_>>()
        .join(" ")
        .split_whitespace()
        .collect();
    assert!(!info.contains("morelines"), "the problem is cut:\n{s}");
    let cli = cli_message(tmp.path(), "NoSuchEnv-v0");
    assert!(cli.contains("Native environments: CartPole-v1"), "{cli}");
    assert!(
        cli.contains("pprint_registry") || cli.contains("pip install gymnasium"),
        "{cli}"
    );
    for line in cli.lines() {
        let words: String = line.split_whitespace().collect();
        assert!(
            info.contains(&words),
            "the form does not say “{line}”; the screen was:\n{s}"
        );
    }
    // The focused row stays in view.
    assert!(row(&s, "Environment").is_some(), "{s}");
    tmux.keys(&["q", "q"]);
}
