//! End-to-end test of the TUI: the real `spinup-tutor` binary in a tmux pane, driven with
//! `send-keys` and read with `capture-pane`, as a learner would use it.
//!
//! It opens a lesson, scrolls, searches, goes back, filters the papers list, starts a short
//! native PPO experiment (CartPole-v1, 2 epochs of 2000 steps) and watches its epoch count
//! advance, quits, and checks that the shell is usable again (`stty -a` shows `icanon echo`).
//! Everything happens in a temporary folder (HOME, SPINUP_TUTOR_HOME, the data directory), so
//! the test leaves nothing behind. Without tmux it is skipped with a note.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

#[path = "common/tmux.rs"]
mod tmux;
use tmux::{sh, Tmux};

fn tmux_available() -> bool {
    Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success())
}

/// `epochs N/2` as shown in the Runs tab header.
fn epochs_shown(screen: &str) -> Option<u32> {
    let i = screen.find("epochs ")?;
    let rest = &screen[i + "epochs ".len()..];
    let n: String = rest.chars().take_while(char::is_ascii_digit).collect();
    rest[n.len()..].starts_with("/2").then(|| n.parse().ok())?
}

#[test]
fn learner_session_in_tmux() {
    if !tmux_available() {
        eprintln!("SKIPPED tui_e2e: tmux is not installed (apt-get install -y tmux to run it)");
        println!("SKIPPED tui_e2e: tmux is not installed");
        return;
    }
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let home = tmp.path().join("home");
    let tutor_home = tmp.path().join("tutor");
    let work = tmp.path().join("work");
    for d in [&home, &tutor_home, &work] {
        std::fs::create_dir_all(d).expect("create a folder");
    }
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let lessons = Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons");

    let tmux = Tmux {
        session: "e2e",
        key_delay: Duration::from_millis(60),
        socket: format!("spinup-e2e-{}", std::process::id()),
    };
    // A plain interactive shell with a known prompt, in a 100x30 pane.
    let shell = format!(
        "cd {} && env -i PATH=\"$PATH\" HOME={} TERM=xterm-256color PS1='E2E> ' bash --norc --noprofile -i",
        sh(&work),
        sh(&home)
    );
    let out = tmux.cmd(&[
        "-f",
        "/dev/null",
        "new-session",
        "-d",
        "-s",
        "e2e",
        "-x",
        "100",
        "-y",
        "30",
        &shell,
    ]);
    assert!(out.status.success(), "tmux new-session: {out:?}");
    tmux.wait_text("E2E>", 10);

    let start = format!(
        "SPINUP_TUTOR_HOME={} SPINUP_LESSONS_DIR={} {}",
        sh(&tutor_home),
        sh(&lessons),
        sh(&bin)
    );
    tmux.text(&start);
    tmux.keys(&["Enter"]);
    tmux.wait_text("course map", 20);

    // Open the first lesson, scroll, search, go back.
    tmux.keys(&["Enter"]);
    let s = tmux.wait_text("Lesson 1/", 10);
    assert!(s.contains("line 1/"), "{s}");
    tmux.keys(&["j", "j", "j", "PageDown"]);
    tmux.wait_for("the lesson to scroll", 10, |s| {
        s.contains("Lesson 1/") && !s.contains("line 1/")
    });
    tmux.keys(&["/"]);
    tmux.text("tutor");
    tmux.keys(&["Enter"]);
    tmux.wait_for("search matches", 10, |s| {
        s.contains("matches; n and N") || s.contains("“tutor”")
    });
    tmux.keys(&["n"]);
    tmux.wait_text("“tutor”:", 10);
    tmux.keys(&["q"]);
    tmux.wait_text("course map", 10);

    // The papers list, filtered.
    tmux.keys(&["p"]);
    let count = spinup::lessons::PAPER_COUNT;
    tmux.wait_text(&format!("of {count} papers"), 10);
    tmux.keys(&["/"]);
    tmux.text("proximal");
    let s = tmux.wait_text("Filter: proximal", 10);
    assert!(s.contains("Proximal Policy Optimization"), "{s}");
    assert!(!s.contains(&format!("{count} of {count}")), "{s}");
    tmux.keys(&["Escape", "Escape"]);
    tmux.wait_text("course map", 10);

    // A short native PPO experiment from the form: 2 epochs of 2000 steps (about a second
    // each, long enough to see the count move).
    tmux.keys(&["e"]);
    tmux.wait_text("New experiment: ppo", 10);
    tmux.keys(&["Down", "Down", "Down", "Enter", "C-u"]);
    tmux.text("2");
    tmux.keys(&["Enter", "Down", "Enter", "C-u"]);
    tmux.text("2000");
    tmux.keys(&["Enter"]);
    tmux.wait_text("--epochs 2 --steps_per_epoch 2000", 10);
    tmux.keys(&["r"]);
    tmux.wait_text("Runs (1 going)", 20);

    // Watch the epoch count advance: 0 or 1 first, then 2 of 2.
    let mut seen: Vec<u32> = Vec::new();
    let started = Instant::now();
    loop {
        let s = tmux.screen();
        if let Some(n) = epochs_shown(&s) {
            if seen.last() != Some(&n) {
                seen.push(n);
            }
        }
        if s.contains("1 done") && s.contains("finished") {
            assert!(s.contains("Performance"), "no chart:\n{s}");
            assert!(s.contains("epoch 2/2"), "no diagnostics of epoch 2:\n{s}");
            assert!(s.contains("AverageEpRet"), "{s}");
            break;
        }
        if started.elapsed() > Duration::from_secs(300) {
            panic!("the run did not finish in time; epochs seen {seen:?}; screen:\n{s}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        seen.len() >= 2 && seen.windows(2).all(|w| w[0] < w[1]) && seen.last() == Some(&2),
        "the epoch count should advance to 2/2, saw {seen:?}"
    );
    eprintln!("epoch counts seen on screen: {seen:?}");
    // Written exactly as `spinup-tutor run` writes it.
    let run_dir = work.join("data/cmd_ppo/cmd_ppo_s0");
    let progress = std::fs::read_to_string(run_dir.join("progress.txt")).expect("progress.txt");
    assert_eq!(progress.lines().count(), 3, "{progress}");
    assert!(run_dir.join("config.json").is_file());

    // Back home and quit; the shell must be sane again.
    tmux.keys(&["q"]);
    tmux.wait_text("course map", 10);
    tmux.keys(&["q"]);
    tmux.wait_for("the shell prompt after quitting", 10, |s| {
        !s.contains("course map") && s.lines().any(|l| l.starts_with("E2E>"))
    });
    tmux.text("stty -a");
    tmux.keys(&["Enter"]);
    let s = tmux.wait_text("icanon", 10);
    let words: Vec<&str> = s.split_whitespace().collect();
    assert!(words.contains(&"icanon"), "raw mode left on:\n{s}");
    assert!(words.contains(&"echo"), "echo left off:\n{s}");
    // Progress was saved in the temporary tutor home.
    assert!(tutor_home.join("progress.json").is_file());
}
