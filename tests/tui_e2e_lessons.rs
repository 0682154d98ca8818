//! End-to-end tests of the lesson reader in a real pseudo-terminal: the `spinup-tutor` binary in
//! a tmux pane (80x24), on a small fixture course written to a temporary folder, driven with
//! `send-keys` and read with `capture-pane`.
//!
//! - Quizzes: the letter keys answer only a quiz that is on screen and marked. In the old
//!   reader, answering Q2 then `G` `c` answered Q2 again (scrolled away) and overwrote its right
//!   answer; and `G` `c` on a fresh open answered Q3, only partly in view.
//! - Reading: `End` does not mark a lesson read; scrolling through it does; `m` unmarks it and
//!   it stays unmarked.
//! - Links: after scrolling, Tab focuses the first link at or after the reading position (the
//!   top line in view) and Shift-Tab the last one before it. The old reader's Shift-Tab went
//!   to the last link on screen.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

#[path = "common/tmux.rs"]
mod tmux;
use tmux::{sh, Tmux};

const INDEX: &str = "[[lesson]]\nid = \"quizzes\"\nfile = \"quizzes.md\"\ntitle = \"Three quizzes\"\ngroup = \"Intro\"\n\n[[lesson]]\nid = \"long\"\nfile = \"long.md\"\ntitle = \"A long lesson\"\ngroup = \"Intro\"\n";

fn quiz(n: usize) -> String {
    format!(
        "```quiz\nq = \"Question number {n}?\"\nchoices = [\"first\", \"second\", \"third\"]\nanswer = 1\nwhy = \"Because {n}.\"\n```\n"
    )
}

/// Q1 and Q2 near the top, a long stretch of text, Q3, and after it enough text that at the
/// end (`G`) only Q3's lower part is on screen.
fn quizzes_lesson() -> String {
    let mut s = String::from("# Three quizzes\n\nIntro.\n\n");
    s.push_str(&quiz(1));
    s.push('\n');
    s.push_str(&quiz(2));
    for i in 0..30 {
        s.push_str(&format!("\nFiller paragraph {i}.\n"));
    }
    s.push('\n');
    s.push_str(&quiz(3));
    for i in 0..8 {
        s.push_str(&format!("\nTail paragraph {i}.\n"));
    }
    s
}

fn long_lesson() -> String {
    let mut s = String::from("# A long lesson\n\n");
    for i in 0..60 {
        s.push_str(&format!(
            "Paragraph {i} of the long lesson, see [site {i}](https://example.org/{i}).\n\n"
        ));
    }
    s
}

/// A tmux pane of 80x24 running the tutor on the fixture course; `None` without tmux.
fn start(tmp: &Path) -> Option<Tmux> {
    let available = Command::new("tmux")
        .arg("-V")
        .output()
        .is_ok_and(|o| o.status.success());
    if !available {
        eprintln!("SKIPPED tui_e2e_lessons: tmux is not installed (apt-get install -y tmux)");
        return None;
    }
    let lessons = tmp.join("lessons");
    let home = tmp.join("home");
    let tutor = tmp.join("tutor");
    for d in [&lessons, &home, &tutor] {
        std::fs::create_dir_all(d).expect("create a folder");
    }
    let papers = Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons/papers.toml");
    std::fs::copy(papers, lessons.join("papers.toml")).expect("copy papers.toml");
    std::fs::write(lessons.join("index.toml"), INDEX).expect("write");
    std::fs::write(lessons.join("quizzes.md"), quizzes_lesson()).expect("write");
    std::fs::write(lessons.join("long.md"), long_lesson()).expect("write");
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let tmux = Tmux {
        session: "e2e",
        key_delay: Duration::from_millis(120),
        socket: format!(
            "spinup-e2e-lessons-{}-{}",
            std::process::id(),
            tmp.file_name().map_or("x".into(), |n| n.to_string_lossy())
        ),
    };
    let shell = format!(
        "cd {} && env -i PATH=\"$PATH\" HOME={} TERM=xterm-256color PS1='E2E> ' bash --norc --noprofile -i",
        sh(tmp),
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
        "80",
        "-y",
        "24",
        &shell,
    ]);
    assert!(out.status.success(), "tmux new-session: {out:?}");
    tmux.wait_text("E2E>", 10);
    tmux.text(&format!(
        "SPINUP_TUTOR_HOME={} SPINUP_LESSONS_DIR={} {}",
        sh(&tutor),
        sh(&lessons),
        sh(&bin)
    ));
    tmux.keys(&["Enter"]);
    tmux.wait_text("course map", 20);
    Some(tmux)
}

fn progress(tmp: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(tmp.join("tutor/progress.json")).expect("progress.json");
    serde_json::from_str(&text).expect("progress.json is JSON")
}

#[test]
fn letters_answer_only_a_quiz_on_screen_and_marked() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let Some(tmux) = start(tmp.path()) else {
        return;
    };
    // Open the quiz lesson: Q1 is marked (the first one wholly on screen); > marks Q2 and b
    // answers it right.
    tmux.keys(&["Enter"]);
    tmux.wait_text("Lesson 1/2", 10);
    tmux.keys(&[">", "b"]);
    tmux.wait_text("Question 2: correct", 10);
    // G: Q2 is scrolled away, Q3 only partly on screen. c must answer neither.
    tmux.keys(&["G"]);
    tmux.wait_text("Tail paragraph 7", 10);
    tmux.keys(&["c"]);
    let s = tmux.wait_text("No quiz is marked", 10);
    assert!(!s.contains("Question 2: not quite"), "{s}");
    assert!(!s.contains("Question 3"), "{s}");
    // Back home saves the progress: Q2's right answer is kept, Q3 is unanswered.
    tmux.keys(&["q"]);
    tmux.wait_text("course map", 10);
    let p = progress(tmp.path());
    assert_eq!(p["quiz_answers"]["quizzes"]["1"], 1, "{p}");
    assert!(p["quiz_answers"]["quizzes"].get("2").is_none(), "{p}");
    assert_eq!(p["quiz_first"]["quizzes"]["1"], 1, "{p}");
    // A fresh open, G, c: Q3 is only partly in view, so still nothing is answered.
    tmux.keys(&["Enter"]);
    tmux.wait_text("Lesson 1/2", 10);
    tmux.keys(&["G", "c"]);
    tmux.wait_text("No quiz is marked", 10);
    // Marked with >, Q3 comes into view whole: a wrong first answer, then the right one,
    // which is shown as right but not counted.
    tmux.keys(&[">", "a"]);
    tmux.wait_text("Question 3: not quite", 10);
    tmux.keys(&["b"]);
    tmux.wait_text("Question 3: right, but it does not count", 10);
    tmux.keys(&["q"]);
    let s = tmux.wait_text("course map", 10);
    // Progress counts right first answers out of all questions: Q2 only.
    assert!(s.contains("Quizzes right 1/3"), "{s}");
    let p = progress(tmp.path());
    assert_eq!(p["quiz_first"]["quizzes"]["2"], 0, "{p}");
    assert_eq!(p["quiz_answers"]["quizzes"]["2"], 1, "{p}");
    tmux.keys(&["q"]);
}

#[test]
fn end_does_not_mark_a_lesson_read_scrolling_through_does() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let Some(tmux) = start(tmp.path()) else {
        return;
    };
    // The long lesson is second on the map.
    tmux.keys(&["Down", "Enter"]);
    tmux.wait_text("Lesson 2/2", 10);
    tmux.keys(&["End"]);
    let s = tmux.wait_text("Paragraph 59 of", 10);
    assert!(!s.contains("✓ read"), "End marked the lesson read:\n{s}");
    tmux.keys(&["q"]);
    let s = tmux.wait_text("course map", 10);
    assert!(s.contains("Lessons read  0/2"), "{s}");
    // Scrolling through it, page by page from the top, marks it read.
    tmux.keys(&["Enter", "Home"]);
    tmux.wait_text("Paragraph 0 of", 10);
    for _ in 0..8 {
        tmux.keys(&["PageDown"]);
    }
    tmux.wait_text("✓ read", 10);
    // m unmarks it, and staying at the end does not mark it again.
    tmux.keys(&["m"]);
    tmux.wait_text("Marked as not read", 10);
    tmux.keys(&["k", "j"]);
    let s = tmux.wait_for("the reader after m", 10, |s| !s.contains("Marked as not"));
    assert!(!s.contains("✓ read"), "{s}");
    tmux.keys(&["q"]);
    let s = tmux.wait_text("course map", 10);
    assert!(s.contains("Lessons read  0/2"), "{s}");
    tmux.keys(&["q"]);
}

/// The number of the first `Paragraph N of the long lesson` on screen: the reading position.
fn first_paragraph(screen: &str) -> usize {
    screen
        .lines()
        .find_map(|l| {
            let rest = &l[l.find("Paragraph ")? + "Paragraph ".len()..];
            let n: String = rest.chars().take_while(char::is_ascii_digit).collect();
            rest[n.len()..]
                .starts_with(" of the long")
                .then(|| n.parse().ok())?
        })
        .unwrap_or_else(|| panic!("no paragraph on screen:\n{screen}"))
}

/// The text the screen shows in the keyboard focus's colours (the coloured theme's black on
/// light yellow, background colour 11), from a capture with escape sequences.
fn focused_text(tmux: &Tmux) -> String {
    let out = tmux.cmd(&["capture-pane", "-e", "-p", "-t", tmux.session]);
    let styled = String::from_utf8_lossy(&out.stdout).into_owned();
    let mut found = String::new();
    // A run of text after the SGR sequence that sets that background, up to the next escape.
    for (i, _) in styled.match_indices("\x1b[") {
        let rest = &styled[i + 2..];
        let Some(end) = rest.find('m') else { continue };
        let params = &rest[..end];
        if params != "48;5;11" {
            continue;
        }
        let text = &rest[end + 1..];
        let text = &text[..text.find('\x1b').unwrap_or(text.len())];
        if !text.trim().is_empty() {
            if !found.is_empty() {
                found.push('|');
            }
            found.push_str(text);
        }
    }
    found
}

/// Open the long lesson (second on the map) and scroll it down two pages; the reading
/// position's paragraph number.
fn long_lesson_scrolled(tmux: &Tmux) -> usize {
    tmux.keys(&["Down", "Enter"]);
    tmux.wait_text("Lesson 2/2", 10);
    tmux.keys(&["PageDown", "PageDown", "j"]);
    let s = tmux.wait_for("the lesson scrolled down", 10, |s| {
        !s.contains("Paragraph 0 of") && s.contains("Paragraph ")
    });
    let n = first_paragraph(&s);
    assert!(n > 5, "scrolled only to paragraph {n}:\n{s}");
    n
}

#[test]
fn tab_focuses_the_first_link_after_the_reading_position() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let Some(tmux) = start(tmp.path()) else {
        return;
    };
    let n = long_lesson_scrolled(&tmux);
    tmux.keys(&["Tab"]);
    let want = format!("site {n}");
    tmux.wait_for(&format!("“{want}” focused"), 10, |_| {
        focused_text(&tmux) == want
    });
    // The screen did not move, and Enter follows that link.
    assert_eq!(first_paragraph(&tmux.screen()), n, "{}", tmux.screen());
    tmux.keys(&["Enter"]);
    tmux.wait_text(
        &format!("Open in your browser: https://example.org/{n}"),
        10,
    );
    // Tab again: the next link.
    tmux.keys(&["Tab"]);
    let want = format!("site {}", n + 1);
    tmux.wait_for(&format!("“{want}” focused"), 10, |_| {
        focused_text(&tmux) == want
    });
    tmux.keys(&["q", "q"]);
}

#[test]
fn shift_tab_focuses_the_last_link_before_the_reading_position() {
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let Some(tmux) = start(tmp.path()) else {
        return;
    };
    let n = long_lesson_scrolled(&tmux);
    tmux.keys(&["BTab"]);
    // The link just above the view, brought into view; not the last link on screen.
    let want = format!("site {}", n - 1);
    let s = tmux.wait_for(&format!("“{want}” focused"), 10, |_| {
        focused_text(&tmux) == want
    });
    assert!(
        s.contains(&format!("Paragraph {} of", n - 1)),
        "the focused link is not on screen:\n{s}"
    );
    tmux.keys(&["Enter"]);
    tmux.wait_text(
        &format!("Open in your browser: https://example.org/{}", n - 1),
        10,
    );
    // Shift-Tab again: the one before it.
    tmux.keys(&["BTab"]);
    let want = format!("site {}", n - 2);
    tmux.wait_for(&format!("“{want}” focused"), 10, |_| {
        focused_text(&tmux) == want
    });
    tmux.keys(&["q", "q"]);
}
