//! Snapshot tests of the TUI screens, drawn into ratatui's `TestBackend`.
//!
//! Each test drives an [`App`] with key events and checks the drawn buffer: specific content
//! (a fraction bar and a `∑` in a lesson, filtered rows in the papers list, ...) and, for the
//! main screens, a text snapshot in `tests/snapshots/NAME.txt`. A missing snapshot is written on
//! first run (outside CI); set `UPDATE_SNAPSHOTS=1` to rewrite changed ones after checking the diff.

use std::path::{Path, PathBuf};

use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers, MouseEvent, MouseEventKind};
use ratatui::backend::TestBackend;
use ratatui::style::Color;
use ratatui::Terminal;

use spinup::lessons::{Course, LessonSource};
use spinup::tui::state::{Progress, Store};
use spinup::tui::theme::Theme;
use spinup::tui::App;

const INDEX: &str = r#"
[[lesson]]
id = "pg"
file = "pg.md"
title = "Policy gradients"
group = "Introduction to RL"

[[lesson]]
id = "values"
file = "values.md"
title = "Value functions"
group = "Introduction to RL"

[[lesson]]
id = "clip"
file = "ppo.md"
title = "Proximal Policy Optimization"
group = "Algorithms"
"#;

const PG: &str = r#"# Policy gradients

The gradient of the return, averaged over a batch:

$$
\hat{g} = \frac{1}{|\mathcal{D}|} \sum_{\tau \in \mathcal{D}} \sum_{t=0}^{T} \nabla_{\theta} \log \pi_{\theta}(a_t|s_t) R(\tau)
$$

See [value functions](values.md#the-bellman-equation) and [the PPO paper](paper:2).

## Check yourself

```quiz
q = "What does the gradient estimate average over?"
choices = ["A batch of trajectories", "A single action"]
answer = 0
why = "Each trajectory in the batch contributes one term."
```
"#;

const VALUES: &str =
    "# Value functions\n\nIntro text.\n\n## The Bellman equation\n\n$V(s) = r + \\gamma V(s')$\n";

const PPO: &str = "# Proximal Policy Optimization\n\nClipping keeps the new policy close.\n";

const PAPERS: &str = r#"
[[paper]]
number = 1
topic = "1. Model-Free RL"
subtopic = "a. Deep Q-Learning"
title = "Playing Atari with Deep Reinforcement Learning"
authors = "Mnih et al"
year = 2013
algorithm = "DQN"
note = "The start of deep RL."
url = "https://arxiv.org/abs/1312.5602"

[[paper]]
number = 2
topic = "1. Model-Free RL"
subtopic = "b. Policy Gradients"
title = "Proximal Policy Optimization Algorithms"
authors = "Schulman et al"
year = 2017
algorithm = "PPO"
note = "Clipped surrogate objective."
url = "https://arxiv.org/abs/1707.06347"

[[paper]]
number = 3
topic = "2. Exploration"
subtopic = "General"
title = "Curiosity-driven Exploration by Self-supervised Prediction"
authors = "Pathak et al"
year = 2017
algorithm = "ICM"
note = ""
url = "https://arxiv.org/abs/1705.05363"
"#;

/// A small course in a temporary folder.
fn fixture() -> (tempfile::TempDir, Course) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    for (name, text) in [
        ("index.toml", INDEX),
        ("pg.md", PG),
        ("values.md", VALUES),
        ("ppo.md", PPO),
        ("papers.toml", PAPERS),
    ] {
        std::fs::write(dir.path().join(name), text).expect("write a fixture file");
    }
    let course =
        Course::load(LessonSource::Dir(dir.path().to_path_buf())).expect("load the fixture");
    // The fixture is valid apart from having 3 papers instead of the real list's 88.
    let problems = course.validate();
    assert!(
        problems.iter().all(|p| p.message.contains("expected 88")),
        "{problems:?}"
    );
    (dir, course)
}

fn app() -> (tempfile::TempDir, App) {
    let (dir, course) = fixture();
    (
        dir,
        App::new(course, Progress::default(), None, Theme::plain()),
    )
}

fn key(app: &mut App, code: KeyCode) {
    app.handle_event(Event::Key(KeyEvent::new(code, KeyModifiers::NONE)));
}

fn typed(app: &mut App, text: &str) {
    for c in text.chars() {
        key(app, KeyCode::Char(c));
    }
}

/// Draw the app at a size and return the screen as lines of text.
fn screen(app: &mut App, width: u16, height: u16) -> Vec<String> {
    let mut terminal = Terminal::new(TestBackend::new(width, height)).expect("a test terminal");
    terminal.draw(|f| app.draw(f)).expect("drawing works");
    let buffer = terminal.backend().buffer().clone();
    (0..height)
        .map(|y| {
            (0..width)
                .map(|x| buffer[(x, y)].symbol().to_string())
                .collect::<String>()
        })
        .collect()
}

fn contains(lines: &[String], needle: &str) -> bool {
    lines.iter().any(|l| l.contains(needle))
}

fn snapshot_dir() -> PathBuf {
    // `file!()` is this file's path as the compiler saw it: relative to the package root (the
    // test's working directory) or absolute, so the snapshots sit next to this file either way.
    Path::new(file!())
        .parent()
        .map_or_else(|| PathBuf::from("tests"), Path::to_path_buf)
        .join("snapshots")
}

/// Compare with (or create) `tests/snapshots/NAME.txt`.
fn assert_snapshot(name: &str, lines: &[String]) {
    let text: String = lines
        .iter()
        .map(|l| format!("{}\n", l.trim_end()))
        .collect();
    let path = snapshot_dir().join(format!("{name}.txt"));
    let update = std::env::var_os("UPDATE_SNAPSHOTS").is_some();
    match std::fs::read_to_string(&path) {
        Ok(old) if old == text => {}
        Ok(old) if !update => {
            let diff: Vec<String> = old
                .lines()
                .zip(text.lines())
                .enumerate()
                .filter(|(_, (a, b))| a != b)
                .map(|(i, (a, b))| format!("line {}:\n  expected: {a}\n  actual:   {b}", i + 1))
                .collect();
            panic!(
                "snapshot {} differs (UPDATE_SNAPSHOTS=1 to accept):\n{}\nfull screen:\n{text}",
                path.display(),
                diff.join("\n")
            );
        }
        Err(_) if std::env::var_os("CI").is_some() && !update => {
            panic!(
                "snapshot {} is missing; run the tests locally to create it",
                path.display()
            );
        }
        _ => {
            std::fs::create_dir_all(snapshot_dir()).expect("create tests/snapshots");
            std::fs::write(&path, text).expect("write the snapshot");
        }
    }
}

#[test]
fn home_screen_80x24() {
    let (_dir, mut app) = app();
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Course map"), "{s:#?}");
    assert!(contains(&s, "Introduction to RL"));
    assert!(contains(&s, "Algorithms"));
    assert!(contains(&s, "Policy gradients"));
    assert!(contains(&s, "Proximal Policy Optimization"));
    assert!(contains(&s, "Key papers (3 listed, 0 read)"));
    assert!(contains(&s, "Lessons read 0/3"));
    assert!(contains(&s, "Start with: Policy gradients"));
    // The footer lists the main keys.
    assert!(
        s[23].contains("Enter") && s[23].contains("help"),
        "{}",
        s[23]
    );
    assert_snapshot("home_80x24", &s);
}

#[test]
fn home_screen_120x40() {
    let (_dir, mut app) = app();
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "Course map"));
    assert!(contains(&s, "Sections"));
    assert!(contains(&s, "· Check yourself"));
    assert_snapshot("home_120x40", &s);
}

#[test]
fn lesson_with_display_math_80x24() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Lesson 1/3 · Policy gradients"), "{s:#?}");
    // The fraction 1/|D| drawn with a bar, and the sums.
    assert!(contains(&s, "─────"), "no fraction bar:\n{}", s.join("\n"));
    assert!(contains(&s, "∑"), "no sum:\n{}", s.join("\n"));
    assert!(contains(&s, "|𝒟|"), "{}", s.join("\n"));
    assert_snapshot("lesson_math_80x24", &s);
}

#[test]
fn lesson_at_120x40_shows_the_quiz() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "∑"));
    assert!(contains(&s, "Question 1"), "{}", s.join("\n"));
    assert!(contains(&s, "a) A batch of trajectories"));
    assert_snapshot("lesson_math_120x40", &s);
}

#[test]
fn quiz_is_answered_in_place() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    screen(&mut app, 120, 40);
    // Links first, then the two choices: Tab three times reaches choice a.
    for _ in 0..3 {
        key(&mut app, KeyCode::Tab);
    }
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "Correct!"), "{}", s.join("\n"));
    assert!(contains(
        &s,
        "Each trajectory in the batch contributes one term."
    ));
    assert!(contains(&s, "✓ a) A batch of trajectories"));
    assert_eq!(
        app.progress.quiz_answers.get("pg").and_then(|m| m.get(&0)),
        Some(&0)
    );
}

#[test]
fn following_a_link_opens_the_lesson_at_the_heading() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    screen(&mut app, 120, 40);
    key(&mut app, KeyCode::Tab);
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 120, 40);
    assert!(
        contains(&s, "Lesson 2/3 · Value functions"),
        "{}",
        s.join("\n")
    );
    assert!(contains(&s, "1 The Bellman equation"), "{}", s.join("\n"));
    // Esc goes back to the first lesson.
    key(&mut app, KeyCode::Esc);
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "Lesson 1/3 · Policy gradients"));
    // The focus stayed on the first link; the next one opens the papers screen on paper 2.
    key(&mut app, KeyCode::Tab);
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 120, 40);
    assert!(
        contains(&s, "[2] Proximal Policy Optimization Algorithms"),
        "{}",
        s.join("\n")
    );
}

#[test]
fn next_lesson_search_and_contents() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    screen(&mut app, 80, 24);
    key(&mut app, KeyCode::Char(']'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Lesson 2/3 · Value functions"));
    key(&mut app, KeyCode::Char('/'));
    typed(&mut app, "bellman");
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "/bellman"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "“bellman”: 1/1"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Char('t'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Contents"), "{}", s.join("\n"));
    assert!(contains(&s, "1 The Bellman equation"));
    key(&mut app, KeyCode::Esc);
    key(&mut app, KeyCode::Char('['));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Lesson 1/3"));
}

#[test]
fn papers_filter_by_typing() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Char('p'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "3 of 3 papers"), "{}", s.join("\n"));
    assert!(contains(&s, "Playing Atari"));
    assert!(contains(&s, "Curiosity-driven"));
    typed(&mut app, "schulman");
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Filter: schulman"), "{}", s.join("\n"));
    assert!(contains(&s, "1 of 3 papers"));
    assert!(contains(&s, "[2] Proximal Policy Optimization Algorithms"));
    assert!(!contains(&s, "Playing Atari"));
    assert!(!contains(&s, "Curiosity-driven"));
    // Details of the selected paper.
    assert!(
        contains(&s, "Authors: Schulman et al, 2017"),
        "{}",
        s.join("\n")
    );
    assert!(contains(&s, "Algorithm: PPO"));
    assert_snapshot("papers_filter_80x24", &s);
    // Space marks it read; Esc clears the filter, then goes back.
    key(&mut app, KeyCode::Char(' '));
    assert!(app.progress.papers_read.contains(&2));
    key(&mut app, KeyCode::Esc);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "3 of 3 papers"));
    key(&mut app, KeyCode::Esc);
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "Key papers (3 listed, 1 read)"),
        "{}",
        s.join("\n")
    );
}

#[test]
fn papers_at_120x40_show_details_beside_the_list() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Char('p'));
    typed(&mut app, "2017");
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "2 of 3 papers"));
    // At this width the details pane sits beside the list: both titles on the top row.
    assert!(
        s[1].contains("Key papers") && s[1].contains("Details"),
        "{}",
        s.join("\n")
    );
    assert_snapshot("papers_120x40", &s);
}

#[test]
fn help_overlay_lists_the_keys_of_the_screen() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Char('?'));
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "Keys: spinup-tutor · course map"),
        "{}",
        s.join("\n")
    );
    assert!(contains(&s, "continue where you left off"));
    assert!(contains(&s, "Ctrl-C"));
    assert_snapshot("help_home_80x24", &s);
    key(&mut app, KeyCode::Esc);
    let s = screen(&mut app, 80, 24);
    assert!(!contains(&s, "Keys:"));
    // The reader's help has its own keys.
    key(&mut app, KeyCode::Enter);
    key(&mut app, KeyCode::Char('?'));
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "table of contents"), "{}", s.join("\n"));
    assert!(contains(&s, "next / previous lesson"));
}

#[test]
fn too_small_terminal_shows_a_message() {
    let (_dir, mut app) = app();
    let s = screen(&mut app, 60, 20);
    assert!(contains(&s, "Terminal too small"), "{}", s.join("\n"));
    assert!(contains(&s, "60x20"));
    assert!(contains(&s, "80x24"));
    assert_snapshot("too_small_60x20", &s);
    key(&mut app, KeyCode::Char('q'));
    assert!(app.should_quit());
}

#[test]
fn ctrl_c_quits_from_anywhere() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Char('p'));
    app.handle_event(Event::Key(KeyEvent::new(
        KeyCode::Char('c'),
        KeyModifiers::CONTROL,
    )));
    assert!(app.should_quit());
}

#[test]
fn mouse_wheel_scrolls_the_lesson() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    let before = screen(&mut app, 80, 24);
    let wheel = MouseEvent {
        kind: MouseEventKind::ScrollDown,
        column: 10,
        row: 10,
        modifiers: KeyModifiers::NONE,
    };
    app.handle_event(Event::Mouse(wheel));
    let after = screen(&mut app, 80, 24);
    assert_ne!(before[1], after[1]);
}

#[test]
fn progress_is_saved_and_the_position_restored() {
    let (dir, course) = fixture();
    let store = Store::at(dir.path().join("home/progress.json"));
    let mut app = App::new(
        course.clone(),
        Progress::default(),
        Some(store.clone()),
        Theme::plain(),
    );
    key(&mut app, KeyCode::Enter);
    screen(&mut app, 80, 24);
    key(&mut app, KeyCode::Char('j'));
    key(&mut app, KeyCode::Char('j'));
    key(&mut app, KeyCode::Char('m'));
    let top = screen(&mut app, 80, 24)[1].clone();
    key(&mut app, KeyCode::Char('q'));
    key(&mut app, KeyCode::Char('q'));
    assert!(app.should_quit());

    let (saved, warning) = store.load();
    assert!(warning.is_none());
    assert!(saved.lessons_read.contains("pg"));
    assert_eq!(saved.last_lesson.as_deref(), Some("pg"));
    assert!(saved.positions.contains_key("pg"));

    let mut again = App::new(course, saved, Some(store), Theme::plain());
    let s = screen(&mut again, 80, 24);
    assert!(
        contains(&s, "Continue where you left off:"),
        "{}",
        s.join("\n")
    );
    key(&mut again, KeyCode::Char('c'));
    let s = screen(&mut again, 80, 24);
    assert_eq!(s[1], top, "the reading position was not restored");
}

#[test]
fn no_color_theme_draws_without_colours() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    let mut terminal = Terminal::new(TestBackend::new(80, 24)).expect("a test terminal");
    terminal.draw(|f| app.draw(f)).expect("drawing works");
    let buffer = terminal.backend().buffer();
    for cell in buffer.content() {
        assert_eq!(cell.fg, Color::Reset, "a coloured cell: {cell:?}");
        assert_eq!(cell.bg, Color::Reset, "a coloured cell: {cell:?}");
    }
}

#[test]
fn missing_lesson_opens_with_a_note() {
    let (dir, _) = fixture();
    std::fs::remove_file(dir.path().join("ppo.md")).expect("remove a lesson");
    let course = Course::load(LessonSource::Dir(dir.path().to_path_buf())).expect("load");
    let mut app = App::new(course, Progress::default(), None, Theme::plain());
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "(not written yet)"), "{}", s.join("\n"));
    key(&mut app, KeyCode::End);
    key(&mut app, KeyCode::Up);
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "has not been written yet"), "{}", s.join("\n"));
}

#[test]
fn random_keys_never_panic() {
    let (_dir, mut app) = app();
    let keys = [
        KeyCode::Enter,
        KeyCode::Esc,
        KeyCode::Tab,
        KeyCode::BackTab,
        KeyCode::Up,
        KeyCode::Down,
        KeyCode::PageUp,
        KeyCode::PageDown,
        KeyCode::Home,
        KeyCode::End,
        KeyCode::Backspace,
        KeyCode::Char('j'),
        KeyCode::Char('k'),
        KeyCode::Char('t'),
        KeyCode::Char('/'),
        KeyCode::Char('n'),
        KeyCode::Char('N'),
        KeyCode::Char(']'),
        KeyCode::Char('['),
        KeyCode::Char('a'),
        KeyCode::Char('b'),
        KeyCode::Char('p'),
        KeyCode::Char('c'),
        KeyCode::Char('m'),
        KeyCode::Char(' '),
        KeyCode::Char('?'),
        KeyCode::Char('x'),
    ];
    let sizes = [(80, 24), (120, 40), (81, 30), (200, 60), (40, 10)];
    let mut seed: u64 = 0x1234_5678_9ABC_DEF1;
    for step in 0..3000 {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let code = keys[(seed % keys.len() as u64) as usize];
        if code == KeyCode::Esc && !seed.is_multiple_of(4) {
            continue; // Esc on the home screen quits; keep the session going for longer.
        }
        key(&mut app, code);
        if app.should_quit() {
            let (_d, fresh) = self::app();
            app = fresh;
        }
        if step % 7 == 0 {
            let (w, h) = sizes[(seed / 7 % sizes.len() as u64) as usize];
            screen(&mut app, w, h);
        }
    }
}
