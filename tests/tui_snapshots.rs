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

use spinup::algos::Exec;
use spinup::lessons::{Course, LessonSource, TryAction, TryIt, TryRun};
use spinup::tui::check::Check;
use spinup::tui::jobs::{GymStatus, RunStatus};
use spinup::tui::state::{Progress, Store};
use spinup::tui::theme::Theme;
use spinup::tui::{Action, App, ExpView, Screen};

#[path = "common/tui_fixture.rs"]
mod tui_fixture;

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
    // The fixture is valid apart from having 3 papers instead of the real list's PAPER_COUNT.
    let problems = course.validate();
    assert!(
        problems.iter().all(|p| p
            .message
            .contains(&format!("expected {}", spinup::lessons::PAPER_COUNT))),
        "{problems:?}"
    );
    (dir, course)
}

fn app() -> (tempfile::TempDir, App) {
    let (dir, course) = fixture();
    let mut app = App::new(course, Progress::default(), None, Theme::plain());
    no_training(&mut app);
    (dir, app)
}

/// Make sure random keys can never start real training: a run launched by accident fails at
/// once, as its data directory cannot be created (a path under a file). Python is not started.
fn no_training(app: &mut App) {
    app.lab.data_dir = PathBuf::from("/dev/null/no-runs-in-tests");
    app.lab
        .set_gym(GymStatus::Unavailable("not in tests".into()));
}

/// Press a key. The work keys hand to worker threads (PNGs, past runs, checkpoints) is waited
/// for before and after, as a learner waits for the screen.
fn key(app: &mut App, code: KeyCode) {
    app.settle();
    app.handle_event(Event::Key(KeyEvent::new(code, KeyModifiers::NONE)));
    app.settle();
}

fn typed(app: &mut App, text: &str) {
    for c in text.chars() {
        key(app, KeyCode::Char(c));
    }
}

/// Draw the app at a size and return the screen as lines of text.
fn screen(app: &mut App, width: u16, height: u16) -> Vec<String> {
    app.settle();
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
    assert!(contains(&s, "Lessons read  0/3"));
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
    // Letters are not typed into the filter until / is pressed.
    key(&mut app, KeyCode::Char('s'));
    assert_eq!(
        app.status(),
        Some("Press / to filter the papers, then type")
    );
    key(&mut app, KeyCode::Char('/'));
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
    // Ctrl-R marks it read (Space would type a space in the filter); Esc clears the filter,
    // then goes back.
    app.handle_event(Event::Key(KeyEvent::new(
        KeyCode::Char('r'),
        KeyModifiers::CONTROL,
    )));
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
    key(&mut app, KeyCode::Char('/'));
    typed(&mut app, "2017");
    key(&mut app, KeyCode::Enter);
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

/// At 80x24 the lesson's help wraps its long lines inside the box: every word of every key's
/// description is on screen (scrolling down for the rest), none cut at the border.
#[test]
fn lesson_help_wraps_at_80x24() {
    let (_dir, mut app) = app();
    key(&mut app, KeyCode::Enter);
    key(&mut app, KeyCode::Char('?'));
    let mut seen = String::new();
    let first = screen(&mut app, 80, 24);
    assert_snapshot("help_lesson_80x24", &first);
    for _ in 0..30 {
        let s = screen(&mut app, 80, 24);
        for l in &s[1..23] {
            // Inside the box only: the text between the borders.
            let inner: String = l.chars().skip(1).collect();
            seen.push_str(&inner.replace(['│', '┐', '┘'], " "));
            seen.push(' ');
        }
        key(&mut app, KeyCode::Down);
    }
    let words: Vec<&str> = seen.split_whitespace().collect();
    for (_, what) in spinup::tui::lesson::KEYS
        .iter()
        .chain(spinup::tui::help::GLOBAL_KEYS)
    {
        for w in what.split_whitespace() {
            assert!(
                words.contains(&w),
                "“{w}” of “{what}” is not shown:\n{seen}"
            );
        }
    }
    // The line that used to be cut off at the border goes on on the next line.
    let i = first
        .iter()
        .position(|l| l.contains("answer the quiz marked ▶ (chosen with < > or Tab,"))
        .unwrap_or_else(|| panic!("{}", first.join("\n")));
    assert!(
        first[i + 1].contains("wholly on screen"),
        "{}",
        first.join("\n")
    );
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
    // Up from the last entry: Exercises, Experiments, Algorithms, then the last lesson.
    key(&mut app, KeyCode::End);
    for _ in 0..4 {
        key(&mut app, KeyCode::Up);
    }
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

// ---------------------------------------------------------------------------------------------
// Algorithms, Experiments and Exercises
// ---------------------------------------------------------------------------------------------

/// An app whose runs go to a temporary data directory and which never starts Python.
fn lab_app(theme: Theme) -> (tempfile::TempDir, App) {
    let (dir, course) = fixture();
    let mut app = App::new(course, Progress::default(), None, theme);
    app.lab.data_dir = dir.path().join("data");
    // No exercise files: the snapshots do not change as the exercises are written.
    app.lab.workspace = dir.path().to_path_buf();
    app.lab.set_gym(GymStatus::Unavailable(
        "Gymnasium is not installed (test)".into(),
    ));
    (dir, app)
}

#[test]
fn home_lists_the_practice_screens() {
    let (_dir, mut app) = lab_app(Theme::plain());
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Practice"), "{}", s.join("\n"));
    assert!(contains(
        &s,
        &format!("Algorithms ({})", spinup::run::ALGOS.len())
    ));
    assert!(contains(&s, "Experiments"));
    assert!(contains(
        &s,
        &format!(
            "Exercises ({} in course order)",
            spinup::grade::EXERCISES.len()
        )
    ));
}

#[test]
fn algorithms_screen_80x24_and_run_it() {
    let (_dir, mut app) = lab_app(Theme::plain());
    key(&mut app, KeyCode::Char('a'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Algorithms"), "{}", s.join("\n"));
    for algo in [
        "vpg",
        "trpo",
        "ppo",
        "ddpg",
        "td3",
        "sac",
        "simple_pg",
        "rtg_pg",
    ] {
        assert!(contains(&s, algo), "{algo} missing:\n{}", s.join("\n"));
    }
    // PPO: its hyperparameters with their defaults.
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Down);
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "Proximal Policy Optimization (ppo)"),
        "{}",
        s.join("\n")
    );
    assert!(contains(&s, "clip_ratio"), "{}", s.join("\n"));
    assert!(contains(&s, "0.2"));
    assert_snapshot("algorithms_80x24", &s);
    // Tab moves to the details, which then scroll with the arrows.
    key(&mut app, KeyCode::Tab);
    for _ in 0..3 {
        key(&mut app, KeyCode::Down);
    }
    let s = screen(&mut app, 80, 24);
    assert!(
        !contains(&s, "Proximal Policy Optimization (ppo)"),
        "{}",
        s.join("\n")
    );
    assert!(contains(&s, "clip_ratio"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Tab);
    // The fixture course has no algo_ppo.md: Enter says so instead of failing.
    key(&mut app, KeyCode::Enter);
    assert!(app.status().is_some_and(|m| m.contains("algo_ppo.md")));
    // r opens the Experiments form preset for PPO.
    key(&mut app, KeyCode::Char('r'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "New experiment: ppo"), "{}", s.join("\n"));
    assert!(contains(&s, "clip_ratio"), "{}", s.join("\n"));
    assert!(contains(&s, "spinup-tutor run ppo --env CartPole-v1"));
}

#[test]
fn algorithms_open_their_lessons() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let index = "[[lesson]]\nid = \"ppo\"\nfile = \"algo_ppo.md\"\ntitle = \"PPO\"\ngroup = \"Algorithms\"\n\n\
                 [[lesson]]\nid = \"rl3\"\nfile = \"rl_intro3_policy_optimization.md\"\ntitle = \"Part 3\"\ngroup = \"Intro\"\n";
    for (name, text) in [
        ("index.toml", index),
        ("algo_ppo.md", "# PPO\n\nClipping.\n"),
        (
            "rl_intro3_policy_optimization.md",
            "# Part 3\n\n## Implementing reward-to-go policy gradient\n\nText.\n",
        ),
        ("papers.toml", PAPERS),
    ] {
        std::fs::write(dir.path().join(name), text).expect("write");
    }
    let course = Course::load(LessonSource::Dir(dir.path().to_path_buf())).expect("load");
    let mut app = App::new(course, Progress::default(), None, Theme::plain());
    app.apply(Action::OpenAlgorithms);
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Lesson 1/2 · PPO"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Esc);
    // Find rtg_pg by name (the tabular methods come after it).
    for k in ['/', 'r', 't', 'g'] {
        key(&mut app, KeyCode::Char(k));
    }
    key(&mut app, KeyCode::Enter);
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Lesson 2/2 · Part 3"), "{}", s.join("\n"));
    assert!(
        contains(&s, "Implementing reward-to-go"),
        "{}",
        s.join("\n")
    );
}

#[test]
fn experiments_form_80x24_validates_like_the_command_line() {
    let (_dir, mut app) = lab_app(Theme::plain());
    // Relative, as in real use: the command shown has no --data_dir. Nothing is written.
    app.lab.data_dir = PathBuf::from("data");
    key(&mut app, KeyCode::Char('e'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "New experiment: ppo"), "{}", s.join("\n"));
    assert!(contains(&s, "Environment"));
    assert!(contains(&s, "‹ CartPole-v1 ›"));
    assert!(contains(&s, "✓ ready: 1 run →"), "{}", s.join("\n"));
    assert_snapshot("experiments_form_80x24", &s);
    // Epochs: type a bad value; the error is the command line's.
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Enter);
    app.handle_event(Event::Key(KeyEvent::new(
        KeyCode::Char('u'),
        KeyModifiers::CONTROL,
    )));
    typed(&mut app, "ten");
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "ten█"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "✗ --epochs ten: not a valid value"),
        "{}",
        s.join("\n")
    );
    assert!(contains(&s, "--epochs ten"));
    // r refuses to launch.
    key(&mut app, KeyCode::Char('r'));
    assert!(app.status().is_some_and(|m| m.starts_with("Cannot launch")));
    assert_eq!(app.lab.experiments.len(), 0);
    // Esc while editing puts the old value back; Delete restores the default.
    key(&mut app, KeyCode::Delete);
    // ← → change the algorithm; the fields follow.
    key(&mut app, KeyCode::Home);
    key(&mut app, KeyCode::Left);
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "New experiment: trpo"), "{}", s.join("\n"));
    assert!(contains(&s, "damping_coeff"), "{}", s.join("\n"));
    // Gymnasium is unavailable in this app (see lab_app): on the Environment field the form
    // says so, with the reason.
    key(&mut app, KeyCode::Down);
    let s = screen(&mut app, 120, 40);
    assert!(
        contains(&s, "Native environments only: Gymnasium is not")
            && contains(&s, "installed (test)"),
        "{}",
        s.join("\n")
    );
}

#[test]
fn experiment_chart_with_fixture_epochs_80x24() {
    let (_dir, mut app) = lab_app(Theme::plain());
    let exp = tui_fixture::experiment(&[0, 10, 20], &[12, 11, 12], 50);
    let i = app.lab.push_experiment(exp);
    app.apply(Action::OpenExperiments(ExpView::Show(i)));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "cmd_ppo · ppo on CartPole-v1"), "{text}");
    assert!(contains(&s, "epochs 35/150 · 3 running"), "{text}");
    // 4 s per epoch, 39 epochs left for the slowest seed.
    assert!(contains(&s, "ETA 2m 36s"), "{text}");
    assert!(contains(&s, "Performance"), "{text}");
    assert!(contains(&s, "seed 0"), "{text}");
    assert!(contains(&s, "TotalEnvInteracts"), "{text}");
    assert!(contains(&s, "AverageEpRet"), "{text}");
    // Braille dots of the curves.
    assert!(
        s.iter()
            .any(|l| l.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c))),
        "{text}"
    );
    assert_snapshot("experiments_chart_80x24", &s);

    // Another seed's diagnostics; then the whole table.
    key(&mut app, KeyCode::Right);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "seed 10 · epoch 11/50"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Char('d'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "StopIter"), "{}", s.join("\n"));
    assert!(contains(&s, "DeltaLossV"), "{}", s.join("\n"));

    // Stop: the runs are asked to stop after their epoch.
    key(&mut app, KeyCode::Char('s'));
    assert!(app.lab.experiments[i].runs.iter().all(|r| r.stopping()));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "stopping"), "{}", s.join("\n"));
}

#[test]
fn value_iteration_charts_its_residual_per_sweep_on_a_log_scale_80x24() {
    // Value iteration interacts with no environment (no TotalEnvInteracts): its chart is the
    // max Bellman residual against the sweep, which falls by about γ a sweep, so on a log
    // scale it reads as a line from 0.33 down to below the tolerance 1e-8.
    let (_dir, mut app) = lab_app(Theme::plain());
    let i = app
        .lab
        .push_experiment(tui_fixture::value_iteration_experiment());
    app.apply(Action::OpenExperiments(ExpView::Show(i)));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "value_iteration on FrozenLake-v1"), "{text}");
    assert!(contains(&s, "Convergence"), "{text}");
    assert!(contains(&s, "MaxResidual (log)"), "{text}");
    assert!(contains(&s, "Sweep"), "{text}");
    assert!(!contains(&s, "TotalEnvInteracts"), "{text}");
    assert!(
        !contains(&s, "The chart fills in"),
        "the chart is empty:\n{text}"
    );
    // Ticks at whole decades: 1 at the top, 1e-9 (below the last residual) at the bottom.
    assert!(contains(&s, "1e-9"), "{text}");
    assert!(s.iter().any(|l| l.starts_with("│1   │")), "{text}");
    let braille = |l: &String| {
        l.chars()
            .filter(|c| ('\u{2801}'..='\u{28ff}').contains(c))
            .count()
    };
    assert!(s.iter().map(braille).sum::<usize>() > 20, "{text}");
    assert_snapshot("experiments_chart_value_iteration_80x24", &s);
}

#[test]
fn experiment_chart_120x40_with_a_failed_run() {
    let (_dir, mut app) = lab_app(Theme::plain());
    let mut exp = tui_fixture::experiment(&[0, 10], &[30, 4], 30);
    exp.runs[1].status =
        RunStatus::Failed("the environment diverged: NaN in the observation".into());
    let i = app.lab.push_experiment(exp);
    app.apply(Action::OpenExperiments(ExpView::Show(i)));
    let s = screen(&mut app, 120, 40);
    let text = s.join("\n");
    assert!(
        contains(&s, "seed 10 failed: the environment diverged"),
        "{text}"
    );
    assert!(contains(&s, "1 done · 1 failed · finished"), "{text}");
    // The side list of experiments.
    assert!(contains(&s, "Experiments"), "{text}");
    assert_snapshot("experiments_chart_120x40", &s);
}

#[test]
fn experiment_plot_is_saved_as_png_next_to_the_runs() {
    let (dir, mut app) = lab_app(Theme::plain());
    let mut exp = tui_fixture::experiment(&[0, 10], &[5, 5], 5);
    for r in &mut exp.runs {
        r.output_dir = dir.path().join("data/cmd_ppo").join(
            r.output_dir
                .file_name()
                .map(|n| n.to_os_string())
                .unwrap_or_default(),
        );
        std::fs::create_dir_all(&r.output_dir).expect("run dir");
    }
    let i = app.lab.push_experiment(exp);
    app.apply(Action::OpenExperiments(ExpView::Show(i)));
    key(&mut app, KeyCode::Char('p'));
    let png = dir.path().join("data/cmd_ppo/cmd_ppo_performance.png");
    assert!(
        app.status().is_some_and(|m| m.starts_with("Saved")),
        "{:?}",
        app.status()
    );
    let bytes = std::fs::read(&png).expect("the PNG was written");
    assert_eq!(&bytes[1..4], b"PNG");
}

#[test]
fn past_value_iteration_runs_chart_their_residual_on_a_log_scale_80x24() {
    // Finished runs of value iteration, read back from disk: the Past tab charts the same
    // convergence as the Runs tab (MaxResidual per Sweep, log scale), not an empty learning
    // curve (they log no TotalEnvInteracts and one return, at the end).
    use spinup::algos::value_iteration::{value_iteration, ValueIterationConfig};
    let (dir, mut app) = lab_app(Theme::plain());
    let data = dir.path().join("data");
    for (seed, gamma) in [(0u64, 0.99), (1, 0.95)] {
        let run = data.join("vi_lake").join(format!("vi_lake_s{seed}"));
        let env_fn = || -> anyhow::Result<Box<dyn spinup::env::Env>> {
            Ok(spinup::env::make("FrozenLake-v1")?)
        };
        let cfg = ValueIterationConfig {
            seed,
            gamma,
            ..Default::default()
        };
        let opts = spinup::algos::RunOptions::quiet(Some(&run), "vi_lake");
        value_iteration(&env_fn, &cfg, opts, &spinup::algos::Exec::default()).unwrap();
    }
    app.apply(Action::OpenExperiments(ExpView::Past));
    key(&mut app, KeyCode::Char(' '));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "vi_lake (2)"), "{text}");
    // Converged before max_sweeps: finished, not interrupted.
    assert!(!contains(&s, "⏸") && !contains(&s, "R resumes"), "{text}");
    assert!(contains(&s, "MaxResidual (log)"), "{text}");
    assert!(contains(&s, "Sweep"), "{text}");
    assert!(contains(&s, "1e-9") || contains(&s, "1e-8"), "{text}");
    assert!(!contains(&s, "no data to plot"), "{text}");
    let braille = |l: &String| {
        l.chars()
            .filter(|c| ('\u{2801}'..='\u{28ff}').contains(c))
            .count()
    };
    assert!(s.iter().map(braille).sum::<usize>() > 20, "{text}");
    assert_snapshot("experiments_past_value_iteration_80x24", &s);
}

#[test]
fn past_runs_are_grouped_and_compared() {
    let (dir, mut app) = lab_app(Theme::plain());
    let data = dir.path().join("data");
    for (exp, seed, scale) in [("ppo_a", 0u64, 1.0), ("ppo_a", 10, 1.1), ("vpg_b", 0, 0.6)] {
        let run = data.join(exp).join(format!("{exp}_s{seed}"));
        std::fs::create_dir_all(&run).expect("run dir");
        let mut text = tui_fixture::PPO_COLUMNS.join("\t");
        text.push('\n');
        for e in 0..20 {
            let row = tui_fixture::ppo_row(e, seed, 4000);
            let vals: Vec<String> = row
                .iter()
                .map(|(k, v)| {
                    if k == "AverageEpRet" {
                        format!("{}", v * scale)
                    } else {
                        format!("{v}")
                    }
                })
                .collect();
            text.push_str(&vals.join("\t"));
            text.push('\n');
        }
        std::fs::write(run.join("progress.txt"), text).expect("progress.txt");
        std::fs::write(
            run.join("config.json"),
            format!("{{\"exp_name\": \"{exp}\"}}"),
        )
        .expect("config.json");
    }
    app.apply(Action::OpenExperiments(ExpView::Past));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "ppo_a (2)"), "{}", s.join("\n"));
    assert!(contains(&s, "vpg_b (1)"));
    assert!(contains(&s, "[ ] ppo_a_s0 20ep"), "{}", s.join("\n"));
    // Select group ppo_a and vpg_b's run, then compare.
    key(&mut app, KeyCode::Char(' '));
    key(&mut app, KeyCode::End);
    key(&mut app, KeyCode::Char(' '));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "3 selected"), "{text}");
    assert!(contains(&s, "Comparison: mean ± std over seeds"), "{text}");
    assert!(contains(&s, "[x] vpg_b_s0"), "{text}");
    assert_snapshot("experiments_past_80x24", &s);
    // Enter zooms the chart; the legend names both experiments.
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 120, 40);
    assert!(
        contains(&s, "ppo_a") && contains(&s, "vpg_b"),
        "{}",
        s.join("\n")
    );
}

#[test]
fn tryit_runs_become_one_experiment_with_distinct_folders() {
    let (dir, _app) = lab_app(Theme::plain());
    let t = TryIt {
        title: "PPO with and without KL early stopping".into(),
        action: TryAction::Runs(vec![
            TryRun {
                algo: "ppo".into(),
                env: "CartPole-v1".into(),
                args: "--epochs 20 --seed 0 --target_kl 0.01".into(),
            },
            TryRun {
                algo: "ppo".into(),
                env: "CartPole-v1".into(),
                args: "--epochs 20 --seed 0 --target_kl 1000".into(),
            },
        ]),
    };
    let data = dir.path().join("data");
    let exp = spinup::tui::experiments::tryit_experiment(&t, &data).expect("planned");
    assert_eq!(exp.runs.len(), 2);
    assert_ne!(exp.runs[0].output_dir, exp.runs[1].output_dir);
    assert_eq!(exp.runs[0].exp_name, "cmd_ppo_target_kl0-01");
    assert_eq!(exp.runs[0].epochs, 20);
    assert!(
        exp.commands[1].contains("--target_kl 1000 --data_dir"),
        "{:?}",
        exp.commands
    );
    // An impossible demo is refused with the command line's message.
    let bad = TryIt {
        title: "bad".into(),
        action: TryAction::Runs(vec![TryRun {
            algo: "td3".into(),
            env: "CartPole-v1".into(),
            args: String::new(),
        }]),
    };
    let err = spinup::tui::experiments::tryit_experiment(&bad, &data).err();
    assert!(err.is_some_and(|e| e.contains("continuous")));
}

#[test]
fn exercise_links_and_tryit_open_the_exercise() {
    let (_dir, mut app) = lab_app(Theme::plain());
    app.apply(Action::Exercise("1.3".into()));
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "Exercise 1.3: The TD3 losses"),
        "{}",
        s.join("\n")
    );
    app.apply(Action::TryIt(TryIt {
        title: "Exercise 1.1".into(),
        action: TryAction::Exercise("1.1".into()),
    }));
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "Exercise 1.1: Gaussian log-likelihood"),
        "{}",
        s.join("\n")
    );
    assert!(matches!(app.screen(), Some(Screen::Exercises(_))));
    key(&mut app, KeyCode::Esc);
    assert!(matches!(app.screen(), Some(Screen::Home(_))));
}

/// Issue #15: with room to spare the list shows every title whole, on one row.
#[test]
fn exercises_list_shows_whole_titles_when_there_is_room() {
    for (w, h) in [(100, 30), (120, 40)] {
        let (_dir, mut app) = lab_app(Theme::plain());
        key(&mut app, KeyCode::Char('x'));
        let s = screen(&mut app, w, h);
        let text = s.join("\n");
        for ex in spinup::grade::track() {
            let entry = format!("{} {}", ex.id, ex.title);
            assert!(s.iter().any(|l| l.contains(&entry)), "{entry}:\n{text}");
        }
        assert!(!text.contains('…'), "{text}");
        assert_snapshot(&format!("exercises_{w}x{h}"), &s);
    }
}

#[test]
fn exercises_list_80x24() {
    let (_dir, mut app) = lab_app(Theme::plain());
    key(&mut app, KeyCode::Char('x'));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    // The whole track, in course order (Part 1's exercises first).
    let track: Vec<&str> = spinup::grade::track().iter().map(|e| e.id).collect();
    let row = |id: &str| s.iter().position(|l| l.contains(&format!(" {id} ")));
    for id in &track {
        assert!(row(id).is_some(), "{id}:\n{text}");
    }
    assert!(row("0.1") < row("1.1") && row("1.1") < row("1.3"), "{text}");
    // The details are two columns narrower than before the list used its room: the lesson's
    // name may wrap.
    assert!(contains(&s, "Part 1: Key concepts"), "{text}");
    assert!(contains(&s, "Not checked yet"), "{text}");
    // Issue #15: the list uses its room; at 80 columns long titles wrap onto the rows left
    // free (the selected one first) and only what still does not fit is cut.
    let list: Vec<String> = s.iter().map(|l| l.chars().take(30).collect()).collect();
    let list_text = list.join("\n");
    assert!(list_text.contains("0.1 Discounted returns"), "{text}");
    assert!(list_text.contains("and reward-to-go"), "{text}");
    assert!(list_text.contains("optimality backup"), "{text}");
    assert!(list_text.contains("1.1 Gaussian"), "{text}");
    assert!(list_text.contains("log-likelihood"), "{text}");
    assert!(list_text.contains("3.3 PPO-clip policy loss"), "{text}");
    let free = list
        .iter()
        .filter(|l| l.trim_matches(['│', ' ']).is_empty())
        .count();
    assert!(
        !list_text.contains('…') || free <= 1,
        "titles cut while rows were free:\n{text}"
    );
    assert_snapshot("exercises_80x24", &s);
    // Without a grader program the keys explain instead of failing.
    key(&mut app, KeyCode::Char('c'));
    assert!(app
        .status()
        .is_some_and(|m| m.contains("no spinup-tutor program")));
    key(&mut app, KeyCode::Char('s'));
    assert!(app.status().is_some_and(|m| m.contains("after a pass")));
    key(&mut app, KeyCode::Char('r'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Reset the exercise?"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Char('n'));
    assert_eq!(app.status(), Some("Not reset"));
    // Without MuJoCo, 2.1 runs its native setting at once (the status above says so).
    // With it, 2.1 asks which setting first: Spinning Up's takes an hour or more.
    app.lab
        .set_gym(GymStatus::Available(vec!["Hopper-v5".into()]));
    let at_2_1 = track.iter().position(|id| *id == "2.1").unwrap();
    for _ in 0..at_2_1 {
        key(&mut app, KeyCode::Down);
    }
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Exercise 2.1"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Char('c'));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "Which setting for exercise 2.1?"), "{text}");
    assert!(
        contains(&s, "hour or more") && contains(&s, "Acrobot-v1"),
        "{text}"
    );
    key(&mut app, KeyCode::Char('n'));
    assert_eq!(app.status(), Some("Not started"));
    // `a` goes on to the check (here: no grader program, so the keys explain).
    key(&mut app, KeyCode::Char('c'));
    key(&mut app, KeyCode::Char('a'));
    assert!(app
        .status()
        .is_some_and(|m| m.contains("no spinup-tutor program")));
}

/// Lines like those of `spinup-tutor check 1.2 --json` (see `spinup::grade::events`).
fn check_fixture() -> Check {
    let mut lines = vec![
        r#"{"type":"start","exercise":"1.2","title":"Gaussian policy for PPO","detail":"your file: exercises/src/bin/exercise1_2.rs"}"#.to_string(),
        r#"{"type":"section","title":"Building exercises/src/bin/exercise1_2.rs"}"#.to_string(),
        r#"{"type":"build","line":"\u001b[1m\u001b[32m   Compiling\u001b[0m exercises v0.1.0"}"#.to_string(),
        r#"{"type":"build","line":"\u001b[1m\u001b[33mwarning\u001b[0m\u001b[1m: unused variable: `x`\u001b[0m"}"#.to_string(),
        r#"{"type":"build","line":"\u001b[1m\u001b[32m    Finished\u001b[0m release profile"}"#.to_string(),
        r#"{"type":"check","name":"log_prob shape","passed":true,"message":"[64]"}"#.to_string(),
        r#"{"type":"run_start","run":"ppo s0","env":"InvertedPendulum-rs-v0","epochs":15,"columns":["AverageEpRet"]}"#.to_string(),
    ];
    for e in 0..15 {
        let row = tui_fixture::ppo_row(e, 0, 4000);
        let obj: serde_json::Map<String, serde_json::Value> = row
            .into_iter()
            .map(|(k, v)| (k, serde_json::json!(v)))
            .collect();
        lines.push(serde_json::json!({"type": "epoch", "run": "ppo s0", "row": obj}).to_string());
    }
    lines.push(
        r#"{"type":"check","name":"learns","passed":true,"message":"average return 167.9 over the last 5 epochs (bar: 150)"}"#
            .to_string(),
    );
    lines.push(r#"{"type":"verdict","passed":true,"message":"PASSED: 2 of 2 checks"}"#.to_string());
    Check::from_lines("1.2", &lines)
}

#[test]
fn exercise_result_with_learning_curve_80x24() {
    let (_dir, mut app) = lab_app(Theme::plain());
    app.lab.checks.insert("1.2".into(), check_fixture());
    app.apply(Action::Exercise("1.2".into()));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "Learning curve · 15 epochs"), "{text}");
    assert!(contains(&s, "PASSED"), "{text}");
    assert!(contains(&s, "✓ 1.2"), "{text}");
    assert_snapshot("exercise_result_80x24", &s);
    // The pane scrolls back to the build output.
    key(&mut app, KeyCode::Tab);
    key(&mut app, KeyCode::Home);
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "Compiling exercises v0.1.0"),
        "{}",
        s.join("\n")
    );
    // The solution is offered after a pass (here without a grader program to ask).
    key(&mut app, KeyCode::Char('s'));
    assert!(app
        .status()
        .is_some_and(|m| m.contains("no spinup-tutor program")));
}

#[test]
fn exercise_build_output_keeps_cargos_colours() {
    let (_dir, mut app) = lab_app(Theme::colored());
    app.lab.checks.insert("1.2".into(), check_fixture());
    app.apply(Action::Exercise("1.2".into()));
    key(&mut app, KeyCode::Tab);
    key(&mut app, KeyCode::Home);
    let mut terminal = Terminal::new(TestBackend::new(120, 40)).expect("a test terminal");
    terminal.draw(|f| app.draw(f)).expect("drawing works");
    let buffer = terminal.backend().buffer().clone();
    let find = |word: &str| -> Option<(u16, u16)> {
        (0..40u16).find_map(|y| {
            let line: String = (0..120u16)
                .map(|x| buffer[(x, y)].symbol().to_string())
                .collect();
            line.find(word)
                .map(|b| (line[..b].chars().count() as u16, y))
        })
    };
    let (x, y) = find("Compiling").expect("the build line is shown");
    assert_eq!(buffer[(x, y)].fg, Color::Green);
    let (x, y) = find("warning").expect("the warning is shown");
    assert_eq!(buffer[(x, y)].fg, Color::Yellow);
}

#[test]
fn quitting_with_runs_going_asks_first() {
    let (_dir, mut app) = lab_app(Theme::plain());
    app.lab
        .push_experiment(tui_fixture::experiment(&[0], &[3], 50));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Experiments (1 running)"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Char('q'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "Quit?"), "{}", s.join("\n"));
    assert!(
        contains(&s, "1 training run is still going"),
        "{}",
        s.join("\n")
    );
    assert_snapshot("quit_confirm_80x24", &s);
    key(&mut app, KeyCode::Char('n'));
    assert!(!app.should_quit());
    key(&mut app, KeyCode::Char('q'));
    key(&mut app, KeyCode::Char('y'));
    assert!(app.should_quit());
    // Quitting asked the run to stop after its epoch.
    assert!(app.lab.experiments[0].runs[0].stopping());
}

#[test]
fn new_screens_respect_no_color() {
    let (_dir, mut app) = lab_app(Theme::plain());
    let i = app
        .lab
        .push_experiment(tui_fixture::experiment(&[0, 10], &[8, 8], 10));
    app.lab.checks.insert("1.2".into(), check_fixture());
    let check = |app: &mut App, what: &str| {
        let mut terminal = Terminal::new(TestBackend::new(100, 30)).expect("a test terminal");
        terminal.draw(|f| app.draw(f)).expect("drawing works");
        for cell in terminal.backend().buffer().content() {
            assert_eq!(cell.fg, Color::Reset, "{what}: a coloured cell: {cell:?}");
            assert_eq!(cell.bg, Color::Reset, "{what}: a coloured cell: {cell:?}");
        }
    };
    app.apply(Action::OpenExperiments(ExpView::Show(i)));
    check(&mut app, "runs");
    key(&mut app, KeyCode::Tab);
    check(&mut app, "past");
    key(&mut app, KeyCode::Tab);
    check(&mut app, "form");
    app.apply(Action::Exercise("1.2".into()));
    check(&mut app, "exercise");
    app.apply(Action::OpenAlgorithms);
    check(&mut app, "algorithms");
}

#[test]
fn help_lists_the_keys_of_the_new_screens() {
    let (_dir, mut app) = lab_app(Theme::plain());
    app.apply(Action::OpenExperiments(ExpView::New(None)));
    key(&mut app, KeyCode::Char('?'));
    let s = screen(&mut app, 120, 40);
    assert!(contains(&s, "Keys: Experiments"), "{}", s.join("\n"));
    assert!(contains(&s, "save the chart as a PNG"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Esc);
    app.apply(Action::Exercise("1.1".into()));
    key(&mut app, KeyCode::Char('?'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "one more hint"), "{}", s.join("\n"));
    key(&mut app, KeyCode::Esc);
    // The experiments' keys do not fit at 80x24: the help scrolls.
    app.apply(Action::OpenExperiments(ExpView::New(None)));
    key(&mut app, KeyCode::Char('?'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "(↑↓ for more)"), "{}", s.join("\n"));
    for _ in 0..20 {
        key(&mut app, KeyCode::Down);
    }
    let s = screen(&mut app, 80, 24);
    assert!(
        contains(&s, "Esc, ? or Enter closes this help."),
        "{}",
        s.join("\n")
    );
}

#[test]
fn random_keys_on_the_new_screens_never_panic() {
    let (_dir, mut app) = lab_app(Theme::plain());
    no_training(&mut app);
    app.lab
        .push_experiment(tui_fixture::experiment(&[0, 10], &[5, 0], 10));
    app.lab.checks.insert("1.2".into(), check_fixture());
    let keys = [
        KeyCode::Enter,
        KeyCode::Esc,
        KeyCode::Tab,
        KeyCode::BackTab,
        KeyCode::Up,
        KeyCode::Down,
        KeyCode::Left,
        KeyCode::Right,
        KeyCode::PageUp,
        KeyCode::PageDown,
        KeyCode::Home,
        KeyCode::Backspace,
        KeyCode::Delete,
        KeyCode::Char('j'),
        KeyCode::Char('k'),
        KeyCode::Char('/'),
        KeyCode::Char(' '),
        KeyCode::Char('d'),
        KeyCode::Char('x'),
        KeyCode::Char('n'),
        KeyCode::Char('c'),
        KeyCode::Char('1'),
        KeyCode::Char('2'),
        KeyCode::Char('3'),
        KeyCode::Char('?'),
        KeyCode::Char('a'),
        KeyCode::Char('e'),
        KeyCode::Char('9'),
    ];
    let sizes = [(80, 24), (120, 40), (81, 30), (200, 60), (40, 10)];
    let mut seed: u64 = 0x0DDB_A11C_AFE5_EED5;
    let open = |app: &mut App, k: u64| match k % 3 {
        0 => app.apply(Action::OpenExperiments(ExpView::Auto)),
        1 => app.apply(Action::OpenExercises),
        _ => app.apply(Action::OpenAlgorithms),
    };
    open(&mut app, 0);
    for step in 0..3000u64 {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        let code = keys[(seed % keys.len() as u64) as usize];
        key(&mut app, code);
        if app.should_quit() || matches!(app.screen(), Some(Screen::Home(_))) {
            let (_d, fresh) = lab_app(Theme::plain());
            app = fresh;
            no_training(&mut app);
            app.lab
                .push_experiment(tui_fixture::experiment(&[0], &[2], 10));
            open(&mut app, seed);
        }
        if step % 7 == 0 {
            let (w, h) = sizes[(seed / 7 % sizes.len() as u64) as usize];
            screen(&mut app, w, h);
        }
    }
}

/// The Past runs tab's Resume action (`R`) continues an interrupted run from its checkpoint in
/// the background, with the finished epochs kept on its chart; a finished run is refused.
#[test]
fn past_runs_resume_an_interrupted_run() {
    use spinup::algos::ppo::{ppo, PpoConfig};
    use spinup::algos::RunOptions;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;

    let (_dir, mut app) = lab_app(Theme::plain());
    let run_dir = app.lab.data_dir.join("cut").join("cut_s0");
    let cfg = PpoConfig {
        epochs: 4,
        steps_per_epoch: 300,
        train_pi_iters: 5,
        train_v_iters: 5,
        ..Default::default()
    };
    // Interrupt the run after its second epoch, as the TUI's stop or a kill would.
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let mut seen = 0;
    let opts = RunOptions {
        output_dir: Some(run_dir.clone()),
        exp_name: "cut".into(),
        verbose: false,
        stop: Some(stop),
        hooks: vec![Box::new(move |_row: &[(String, f64)]| {
            seen += 1;
            if seen == 2 {
                flag.store(true, Ordering::Relaxed);
            }
        })],
    };
    let env =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("CartPole-v1")?) };
    let first = ppo(&env, &cfg, opts, &Exec::single(), &Default::default())
        .expect("the first part of the run");
    assert_eq!(first.rows.len(), 2);

    app.apply(Action::OpenExperiments(ExpView::Past));
    key(&mut app, KeyCode::Down); // from the group to its run
    key(&mut app, KeyCode::Char('R'));
    assert!(
        app.status()
            .is_some_and(|m| m.contains("Resuming cut at epoch 3 of 4")),
        "{:?}",
        app.status()
    );
    let t = std::time::Instant::now();
    while app.lab.is_active() && t.elapsed().as_secs() < 120 {
        app.lab.poll();
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    app.lab.poll();
    let exp = app
        .lab
        .experiments
        .last()
        .expect("the resumed run's experiment");
    assert_eq!(exp.runs[0].status, RunStatus::Done);
    assert_eq!(exp.runs[0].rows.len(), 4, "the chart has all four epochs");
    let text = std::fs::read_to_string(run_dir.join("progress.txt")).expect("progress.txt");
    assert_eq!(text.lines().count(), 1 + 4, "{text}");
    let s = screen(&mut app, 100, 30);
    assert!(contains(&s, "cut (resumed)"), "{}", s.join("\n"));

    // Now it is finished: resuming it again is refused with the reason.
    app.apply(Action::OpenExperiments(ExpView::Past));
    key(&mut app, KeyCode::Char('r'));
    key(&mut app, KeyCode::Home);
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Char('R'));
    assert!(
        app.status()
            .is_some_and(|m| m.contains("finished all its 4 epochs")),
        "{:?}",
        app.status()
    );
}

/// A launch whose folder holds a run asks what to do, with the command line's choices:
/// replace it (y), keep both with the date in the new folder names (d), and continue it (c)
/// only while it is unfinished (fewer epochs done than its config asks).
#[test]
fn a_launch_onto_an_old_run_offers_resume_only_for_an_unfinished_one() {
    use spinup::algos::ppo::{ppo, PpoConfig};
    use spinup::algos::RunOptions;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;

    let (_dir, mut app) = lab_app(Theme::plain());
    // The form's default folder for ppo, seed 0: an interrupted run of 4 epochs, 2 done.
    let run_dir = app.lab.data_dir.join("cmd_ppo").join("cmd_ppo_s0");
    let cfg = PpoConfig {
        epochs: 4,
        steps_per_epoch: 300,
        train_pi_iters: 5,
        train_v_iters: 5,
        ..Default::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let mut seen = 0;
    let opts = RunOptions {
        output_dir: Some(run_dir.clone()),
        exp_name: "cmd_ppo".into(),
        verbose: false,
        stop: Some(stop),
        hooks: vec![Box::new(move |_row: &[(String, f64)]| {
            seen += 1;
            if seen == 2 {
                flag.store(true, Ordering::Relaxed);
            }
        })],
    };
    let env =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("CartPole-v1")?) };
    ppo(&env, &cfg, opts, &Exec::single(), &Default::default()).expect("the first part");
    let wait = |app: &mut App| {
        let t = std::time::Instant::now();
        while app.lab.is_active() && t.elapsed().as_secs() < 120 {
            app.lab.poll();
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        app.lab.poll();
    };

    // Launch the form onto it: the question says what the old run is and offers c.
    key(&mut app, KeyCode::Char('e'));
    set_form_field(&mut app, "Epochs", "4");
    set_form_field(&mut app, "Steps per epoch", "300");
    key(&mut app, KeyCode::Char('r'));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "Runs already there"), "{text}");
    assert!(contains(&s, "stopped after 2 of its 4 epochs"), "{text}");
    assert!(
        contains(&s, "y  replace it: the old files are removed"),
        "{text}"
    );
    assert!(
        contains(&s, "d  keep both: date and time in the new"),
        "{text}"
    );
    assert!(
        contains(&s, "c  continue the old run from epoch 3 of 4"),
        "{text}"
    );
    // c continues it, with its first two epochs kept on the chart.
    key(&mut app, KeyCode::Char('c'));
    wait(&mut app);
    assert!(
        app.status()
            .is_some_and(|m| m.contains("Resuming cmd_ppo at epoch 3 of 4")),
        "{:?}",
        app.status()
    );
    wait(&mut app);
    let exp = app.lab.experiments.last().expect("the resumed run");
    assert_eq!(exp.runs[0].status, RunStatus::Done);
    assert_eq!(exp.runs[0].rows.len(), 4, "the chart has all four epochs");
    let progress = || std::fs::read_to_string(run_dir.join("progress.txt")).expect("progress");
    assert_eq!(progress().lines().count(), 1 + 4);

    // Finished now: the question says so and offers no c; c does nothing.
    app.apply(Action::OpenExperiments(ExpView::New(None)));
    key(&mut app, KeyCode::Char('r'));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "finished (4 epochs)"), "{text}");
    assert!(!contains(&s, "continue the old run"), "{text}");
    assert!(contains(&s, "d  keep both"), "{text}");
    let n = app.lab.experiments.len();
    key(&mut app, KeyCode::Char('c'));
    assert!(
        app.status().is_some_and(|m| m.contains("Not launched")),
        "{:?}",
        app.status()
    );
    assert_eq!(app.lab.experiments.len(), n);
    // d keeps both: the new run goes to a folder with the date in its name.
    app.apply(Action::OpenExperiments(ExpView::New(None)));
    key(&mut app, KeyCode::Char('r'));
    key(&mut app, KeyCode::Char('d'));
    assert_eq!(app.lab.experiments.len(), n + 1, "{:?}", app.status());
    let new_dir = app.lab.experiments[n].runs[0].output_dir.clone();
    assert_ne!(new_dir, run_dir);
    assert!(
        new_dir.to_string_lossy().contains("cmd_ppo"),
        "{}",
        new_dir.display()
    );
    wait(&mut app);
    assert_eq!(progress().lines().count(), 1 + 4, "the old run is kept");
}

/// Focus field `label` of the New tab (by `/` search) and type `value` into it.
fn set_form_field(app: &mut App, label: &str, value: &str) {
    key(app, KeyCode::Char('/'));
    typed(app, label);
    key(app, KeyCode::Enter);
    key(app, KeyCode::Enter);
    app.handle_event(Event::Key(KeyEvent::new(
        KeyCode::Char('u'),
        KeyModifiers::CONTROL,
    )));
    typed(app, value);
    key(app, KeyCode::Enter);
}

#[test]
fn form_lists_every_error_and_keeps_the_command_80x24() {
    let (_dir, mut app) = lab_app(Theme::plain());
    app.lab.data_dir = PathBuf::from("data");
    key(&mut app, KeyCode::Char('e'));
    // Values the command line refuses: the command is still shown, every error listed.
    set_form_field(&mut app, "Epochs", "0");
    set_form_field(&mut app, "gamma", "1.5");
    key(&mut app, KeyCode::Home);
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(
        contains(
            &s,
            "Command: spinup-tutor run ppo --env CartPole-v1 --epochs 0 --gamma 1.5"
        ),
        "{text}"
    );
    assert!(contains(&s, "Errors:"), "{text}");
    assert!(
        contains(
            &s,
            "✗ Epochs: ppo: --epochs 0: not a valid value (a whole number >= 1 expected)"
        ),
        "{text}"
    );
    assert!(contains(&s, "✗ gamma: ppo: --gamma"), "{text}");
    // Each field with a problem is marked on its row.
    let epochs_row = s.iter().find(|l| l.contains("│ Epochs")).cloned();
    assert!(
        epochs_row
            .is_some_and(|l| l.contains("0  ✗ --epochs 0: not a valid value (a whole number >=")),
        "{text}"
    );
    assert!(s.iter().all(|l| l.chars().count() <= 80));
    assert_snapshot("experiments_form_errors_80x24", &s);
    // An empty field: the command cannot be written, and the screen says so plainly.
    set_form_field(&mut app, "Seeds", "");
    key(&mut app, KeyCode::Home);
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(
        contains(
            &s,
            "Command: cannot be written until the fields marked ✗ are fixed"
        ),
        "{text}"
    );
    assert!(
        contains(&s, "✗ Seeds: empty; type a value (the default is 0"),
        "{text}"
    );
    assert!(!contains(&s, "Command: Seeds"), "{text}");
    key(&mut app, KeyCode::Char('r'));
    assert!(
        app.status().is_some_and(|m| m.starts_with("Cannot launch")),
        "{:?}",
        app.status()
    );
    assert_eq!(app.lab.experiments.len(), 0);
}

#[test]
fn past_runs_with_one_name_in_two_folders_and_an_unreadable_one() {
    let (dir, mut app) = lab_app(Theme::plain());
    let data = dir.path().join("data");
    for parent in ["res", "res_copy"] {
        let run = data.join(parent).join("res_s0");
        std::fs::create_dir_all(&run).expect("run dir");
        let mut text = tui_fixture::PPO_COLUMNS.join("\t");
        text.push('\n');
        for e in 0..3 {
            let row = tui_fixture::ppo_row(e, 0, 4000);
            let vals: Vec<String> = row.iter().map(|(_, v)| format!("{v}")).collect();
            text.push_str(&vals.join("\t"));
            text.push('\n');
        }
        std::fs::write(run.join("progress.txt"), text).expect("progress.txt");
        std::fs::write(run.join("config.json"), "{\"exp_name\": \"res\"}").expect("config");
    }
    let bad = data.join("tuippo/tuippo_s0");
    std::fs::create_dir_all(&bad).expect("bad run dir");
    std::fs::write(
        bad.join("progress.txt"),
        "Epoch\tAverageEpRet\n0\tnot-a-number\n1\t2\n",
    )
    .expect("bad progress");
    app.apply(Action::OpenExperiments(ExpView::Past));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "res (2)"), "{text}");
    assert!(contains(&s, "[ ] res/res_s0 3ep"), "{text}");
    assert!(contains(&s, "[ ] res_copy/res_s0 3ep"), "{text}");
    assert!(contains(&s, "⚠ 1 unreadable run (u: why)"), "{text}");
    // u shows the whole reason, wrapped; any key closes it.
    key(&mut app, KeyCode::Char('u'));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "Runs that could not be read"), "{text}");
    let joined: String = s.iter().map(|l| l.trim()).collect::<Vec<_>>().join(" ");
    assert!(joined.contains("tuippo_s0"), "{text}");
    assert!(joined.contains("progress.txt"), "{text}");
    key(&mut app, KeyCode::Char('x'));
    let s = screen(&mut app, 80, 24);
    assert!(
        !contains(&s, "Runs that could not be read"),
        "{}",
        s.join("\n")
    );
}

#[test]
fn algorithms_details_say_there_is_more_below() {
    let (_dir, mut app) = lab_app(Theme::plain());
    key(&mut app, KeyCode::Char('a'));
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Down);
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    // The heading of the Part 3 algorithms is whole, on two lines.
    assert!(contains(&s, "From Part 3 of the"), "{text}");
    assert!(contains(&s, " introduction:"), "{text}");
    assert!(!contains(&s, "introdu…"), "{text}");
    // The details pane's bottom border says how much is below.
    let bottom = &s[22];
    assert!(
        bottom.contains("↓") && bottom.contains("more (PgDn)"),
        "{text}"
    );
    // At the end, it says what is above instead.
    for _ in 0..40 {
        key(&mut app, KeyCode::PageDown);
    }
    let s = screen(&mut app, 80, 24);
    assert!(s[22].contains("above (PgUp)"), "{}", s.join("\n"));
    assert!(!s[22].contains("more (PgDn)"), "{}", s.join("\n"));
}

const TWO_QUIZZES: &str = r#"# Two quizzes

```quiz
q = "First?"
choices = ["one", "two"]
answer = 0
why = "One."
```

```quiz
q = "Second?"
choices = ["one", "two"]
answer = 1
why = "Two."
```
"#;

/// The saved answers of lesson `id`'s quizzes: quiz number to choice.
fn quiz_answers(app: &App, id: &str) -> std::collections::BTreeMap<usize, usize> {
    app.progress
        .quiz_answers
        .get(id)
        .map(|a| a.iter().map(|(q, c)| (*q, *c)).collect())
        .unwrap_or_default()
}

#[test]
fn with_two_quizzes_in_view_the_letters_answer_the_marked_one() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let index = "[[lesson]]\nid = \"quiz2\"\nfile = \"quiz2.md\"\ntitle = \"Two quizzes\"\ngroup = \"Intro\"\n";
    for (name, text) in [
        ("index.toml", index),
        ("quiz2.md", TWO_QUIZZES),
        ("papers.toml", PAPERS),
    ] {
        std::fs::write(dir.path().join(name), text).expect("write");
    }
    let course = Course::load(LessonSource::Dir(dir.path().to_path_buf())).expect("load");
    let mut app = App::new(course, Progress::default(), None, Theme::plain());
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    let marked = |s: &[String]| -> Vec<String> {
        s.iter().filter(|l| l.starts_with('▶')).cloned().collect()
    };
    // Both in view; the first is marked, and the footer names the quiz keys.
    assert!(
        contains(&s, "Question 1") && contains(&s, "Question 2"),
        "{text}"
    );
    let m = marked(&s);
    assert!(m.len() == 1 && m[0].contains("Question 1"), "{text}");
    assert!(
        s[23].contains("a-d answer ▶") && s[23].contains("< > other quiz"),
        "{}",
        s[23]
    );
    assert_snapshot("lesson_two_quizzes_80x24", &s);
    // > marks the second; b answers it, not the first.
    key(&mut app, KeyCode::Char('>'));
    let s = screen(&mut app, 80, 24);
    let m = marked(&s);
    assert!(
        m.len() == 1 && m[0].contains("Question 2"),
        "{}",
        s.join("\n")
    );
    key(&mut app, KeyCode::Char('b'));
    assert!(
        app.status()
            .is_some_and(|m| m.starts_with("Question 2: correct")),
        "{:?}",
        app.status()
    );
    let answers = quiz_answers(&app, "quiz2");
    assert_eq!(answers.get(&1), Some(&1));
    assert_eq!(answers.get(&0), None);
    // < goes back to the first; there is none before it.
    key(&mut app, KeyCode::Char('<'));
    key(&mut app, KeyCode::Char('a'));
    let answers = quiz_answers(&app, "quiz2");
    assert_eq!(answers.get(&0), Some(&0));
    key(&mut app, KeyCode::Char('<'));
    assert_eq!(app.status(), Some("No quiz before this one"));
    // After answering the first, > then Tab and Enter answer the marked second quiz: Tab
    // starts at its choices, and the first quiz's saved answer stays.
    key(&mut app, KeyCode::Char('>'));
    key(&mut app, KeyCode::Tab);
    key(&mut app, KeyCode::Tab);
    key(&mut app, KeyCode::Enter);
    assert!(
        app.status().is_some_and(|m| m.starts_with("Question 2")),
        "{:?}",
        app.status()
    );
    let answers = quiz_answers(&app, "quiz2");
    assert_eq!(answers.get(&0), Some(&0), "the first quiz's answer is kept");
    assert_eq!(
        answers.get(&1),
        Some(&1),
        "Tab Tab Enter chose b) of the second"
    );
}

#[test]
fn the_form_keeps_its_edits_when_experiments_is_left_and_reopened() {
    let (_dir, mut app) = lab_app(Theme::plain());
    key(&mut app, KeyCode::Char('e'));
    set_form_field(&mut app, "Epochs", "7");
    set_form_field(&mut app, "Experiment name", "mine");
    key(&mut app, KeyCode::Char('q'));
    let home = screen(&mut app, 100, 30);
    assert!(contains(&home, "Course map"), "{}", home.join("\n"));
    key(&mut app, KeyCode::Char('e'));
    let s = screen(&mut app, 100, 30);
    let text = s.join("\n");
    assert!(contains(&s, "--epochs 7"), "{text}");
    assert!(contains(&s, "--exp_name mine"), "{text}");
}

#[test]
fn many_form_errors_are_all_listed_or_say_that_more_follow() {
    let (_dir, mut app) = lab_app(Theme::plain());
    app.lab.data_dir = PathBuf::from("data");
    key(&mut app, KeyCode::Char('e'));
    for (label, value) in [
        ("Epochs", "0"),
        ("Steps per epoch", "0"),
        ("Seeds", "x y"),
        ("gamma", "1.5"),
        ("lam", "2"),
        ("clip_ratio", "-1"),
        ("Experiment name", "../esc"),
    ] {
        set_form_field(&mut app, label, value);
    }
    key(&mut app, KeyCode::Home);
    for (w, h) in [(80, 24), (100, 30)] {
        let s = screen(&mut app, w, h);
        let text = s.join("\n");
        let listed = s.iter().filter(|l| l.starts_with('✗')).count();
        let more = contains(&s, "more lines: each field marked ✗");
        assert!(listed >= 7 || more, "{w}x{h}: {listed} listed\n{text}");
        assert!(s.iter().all(|l| l.chars().count() <= w as usize), "{text}");
    }
}
