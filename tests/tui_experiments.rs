//! Snapshot tests of the Experiments screen at 80x24 (the smallest supported terminal): the
//! Runs chart (legend off the axes, y range from the data), the diagnostics over epochs (`d`),
//! the form with its more-below marker, an unknown environment id, and an interrupted run in
//! Past runs. Snapshots are in `tests/snapshots/exp_*.txt` (written on first run outside CI;
//! `UPDATE_SNAPSHOTS=1` rewrites changed ones).

use std::path::{Path, PathBuf};

use crossterm::event::{Event, KeyCode, KeyEvent, KeyModifiers};
use ratatui::backend::TestBackend;
use ratatui::Terminal;

use spinup::lessons::{Course, LessonSource};
use spinup::tui::jobs::GymStatus;
use spinup::tui::state::Progress;
use spinup::tui::theme::Theme;
use spinup::tui::{Action, App, ExpView};

#[path = "common/tui_fixture.rs"]
mod tui_fixture;

const INDEX: &str =
    "[[lesson]]\nid = \"pg\"\nfile = \"pg.md\"\ntitle = \"Policy gradients\"\ngroup = \"Intro\"\n";
const PAPERS: &str = "[[paper]]\nnumber = 1\ntopic = \"1. Model-Free RL\"\nsubtopic = \"b. Policy Gradients\"\ntitle = \"Proximal Policy Optimization Algorithms\"\nauthors = \"Schulman et al\"\nyear = 2017\nalgorithm = \"PPO\"\nnote = \"\"\nurl = \"https://arxiv.org/abs/1707.06347\"\n";

/// An app on a one-lesson course whose runs go to a temporary folder; Python is never started.
fn app() -> (tempfile::TempDir, App) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    for (name, text) in [
        ("index.toml", INDEX),
        ("pg.md", "# Policy gradients\n\nText.\n"),
        ("papers.toml", PAPERS),
    ] {
        std::fs::write(dir.path().join(name), text).expect("write a fixture file");
    }
    let course = Course::load(LessonSource::Dir(dir.path().to_path_buf())).expect("load");
    let mut app = App::new(course, Progress::default(), None, Theme::plain());
    app.lab.data_dir = dir.path().join("data");
    app.lab.workspace = dir.path().to_path_buf();
    app.lab.set_gym(GymStatus::Unavailable(
        "Gymnasium is not installed (test)".into(),
    ));
    (dir, app)
}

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

fn screen(app: &mut App, width: u16, height: u16) -> Vec<String> {
    app.settle();
    let mut terminal = Terminal::new(TestBackend::new(width, height)).expect("a test terminal");
    terminal.draw(|f| app.draw(f)).expect("drawing works");
    let buffer = terminal.backend().buffer().clone();
    (0..height)
        .map(|y| {
            (0..width)
                .map(|x| buffer[(x, y)].symbol())
                .collect::<String>()
        })
        .collect()
}

fn contains(lines: &[String], needle: &str) -> bool {
    lines.iter().any(|l| l.contains(needle))
}

/// Compare with (or create) `tests/snapshots/NAME.txt`.
fn assert_snapshot(name: &str, lines: &[String]) {
    let text: String = lines
        .iter()
        .map(|l| format!("{}\n", l.trim_end()))
        .collect();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/snapshots");
    let path = dir.join(format!("{name}.txt"));
    let update = std::env::var_os("UPDATE_SNAPSHOTS").is_some();
    match std::fs::read_to_string(&path) {
        Ok(old) if old == text => {}
        Ok(old) if !update => panic!(
            "snapshot {} differs (UPDATE_SNAPSHOTS=1 to accept):\nold:\n{old}\nnew:\n{text}",
            path.display()
        ),
        Err(_) if std::env::var_os("CI").is_some() && !update => {
            panic!("snapshot {} is missing", path.display())
        }
        _ => {
            std::fs::create_dir_all(&dir).expect("tests/snapshots");
            std::fs::write(&path, text).expect("write the snapshot");
        }
    }
}

/// The numbers left of the chart's y axis (`│ 192.5┤`-like rows: a label, then `│` or `┤`).
fn y_labels(lines: &[String]) -> Vec<f64> {
    lines
        .iter()
        .filter_map(|l| {
            let inner = l.strip_prefix('│')?;
            let end = inner.find(['│', '┤', '├', '┼'])?;
            inner[..end].trim().parse::<f64>().ok()
        })
        .collect()
}

#[test]
fn runs_chart_80x24_has_its_legend_off_the_axes_and_a_y_range_from_the_data() {
    let (_dir, mut app) = app();
    let exp = tui_fixture::experiment(&[0, 10, 20], &[12, 11, 12], 50);
    let values: Vec<f64> = exp
        .runs
        .iter()
        .flat_map(|r| r.performance())
        .map(|(_, y)| y)
        .collect();
    let lowest = values.iter().copied().fold(f64::INFINITY, f64::min);
    let highest = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let i = app.lab.push_experiment(exp);
    app.apply(Action::OpenExperiments(ExpView::Show(i)));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    // The legend sits in the chart's bottom border, never beside the axis labels.
    let legend = s.iter().find(|l| l.contains("━━ seed 0")).expect(&text);
    assert!(legend.starts_with('└'), "{text}");
    assert!(
        legend.contains("━━ seed 10") && legend.contains("━━ seed 20"),
        "{text}"
    );
    assert!(!text.contains("││seed"), "{text}");
    // At least 10 rows of chart, and y labels spanning the data with a little padding.
    let top = s
        .iter()
        .position(|l| l.starts_with("┌ Performance"))
        .expect(&text);
    let bottom = s.iter().position(|l| l.contains("━━ seed 0")).expect(&text);
    assert!(
        bottom - top + 1 >= 10,
        "the chart has {} rows:\n{text}",
        bottom - top + 1
    );
    let labels = y_labels(&s[top..=bottom]);
    assert!(labels.len() >= 3, "{labels:?}\n{text}");
    let min_label = labels.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        min_label >= 0.0,
        "the y range goes below 0: {labels:?}\n{text}"
    );
    assert!(
        min_label <= lowest && min_label >= lowest - 0.1 * (highest - lowest),
        "lowest y label {min_label} is far from the lowest value {lowest}:\n{text}"
    );
    // The latest epoch's diagnostics still fit below.
    assert!(contains(&s, "AverageEpRet"), "{text}");
    assert_snapshot("exp_runs_chart_80x24", &s);
}

#[test]
fn d_shows_every_logged_column_over_the_epochs() {
    let (_dir, mut app) = app();
    let exp = tui_fixture::experiment(&[0], &[12], 50);
    let i = app.lab.push_experiment(exp);
    app.apply(Action::OpenExperiments(ExpView::Show(i)));
    key(&mut app, KeyCode::Char('d'));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "epochs 1"), "{text}");
    assert!(contains(&s, "last"), "{text}");
    // A sparkline per column: AverageEpRet rises over the epochs.
    let row = s
        .iter()
        .find(|l| l.contains(" AverageEpRet "))
        .expect(&text);
    assert!(row.contains('▁') && row.contains('█'), "{row}");
    // Twenty columns fit side by side at 80x24, the last ones too.
    assert!(
        contains(&s, " StopIter ") && contains(&s, " Time "),
        "{text}"
    );
    assert!(s.iter().all(|l| l.chars().count() <= 80));
    assert_snapshot("exp_diagnostics_80x24", &s);
    // One column a line where there is room, with the lowest and highest values.
    let s = screen(&mut app, 120, 40);
    assert!(
        contains(&s, "min") && contains(&s, "max"),
        "{}",
        s.join("\n")
    );
    // d again: back to the chart.
    key(&mut app, KeyCode::Char('d'));
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "┌ Performance"), "{}", s.join("\n"));
}

#[test]
fn the_form_80x24_says_what_is_below_the_fold() {
    let (_dir, mut app) = app();
    app.lab.data_dir = PathBuf::from("data");
    key(&mut app, KeyCode::Char('e'));
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    assert!(contains(&s, "more below, then ▶ Start"), "{text}");
    assert!(!contains(&s, "▶ Start (r)"), "{text}");
    assert_snapshot("exp_form_more_below_80x24", &s);
    // At the end of the form the Start button is in view and the marker says what is above.
    key(&mut app, KeyCode::End);
    let s = screen(&mut app, 80, 24);
    assert!(contains(&s, "▶ Start (r)"), "{}", s.join("\n"));
    assert!(contains(&s, "above"), "{}", s.join("\n"));
}

#[test]
fn an_unknown_environment_lists_the_native_ones() {
    let (_dir, mut app) = app();
    app.lab.data_dir = PathBuf::from("data");
    key(&mut app, KeyCode::Char('e'));
    key(&mut app, KeyCode::Down);
    key(&mut app, KeyCode::Enter);
    app.handle_event(Event::Key(KeyEvent::new(
        KeyCode::Char('u'),
        KeyModifiers::CONTROL,
    )));
    typed(&mut app, "CartPol-v1");
    key(&mut app, KeyCode::Enter);
    let s = screen(&mut app, 100, 30);
    let text = s.join("\n");
    assert!(
        contains(&s, "unknown environment id 'CartPol-v1'"),
        "{text}"
    );
    assert!(contains(&s, "Did you mean 'CartPole-v1'?"), "{text}");
    assert!(
        contains(&s, "Native environments: CartPole-v1, Acrobot-v1"),
        "{text}"
    );
    assert!(
        !contains(&s, "✓ ready") && !contains(&s, "checked when you launch"),
        "{text}"
    );
    key(&mut app, KeyCode::Char('r'));
    assert!(app.status().is_some_and(|m| m.starts_with("Cannot launch")));
    assert!(app.lab.experiments.is_empty());
}

#[test]
fn an_interrupted_run_is_marked_in_past_runs_with_the_key_that_resumes_it() {
    let (dir, mut app) = app();
    for (name, done) in [("whole", 3usize), ("cut", 2)] {
        let run = dir
            .path()
            .join("data")
            .join(name)
            .join(format!("{name}_s0"));
        std::fs::create_dir_all(&run).expect("run dir");
        let mut text = tui_fixture::PPO_COLUMNS.join("\t");
        text.push('\n');
        for e in 0..done {
            let row = tui_fixture::ppo_row(e, 0, 4000);
            let vals: Vec<String> = row.iter().map(|(_, v)| format!("{v}")).collect();
            text.push_str(&vals.join("\t"));
            text.push('\n');
        }
        std::fs::write(run.join("progress.txt"), text).expect("progress.txt");
        std::fs::write(
            run.join("config.json"),
            format!("{{\"exp_name\": \"{name}\", \"epochs\": 3}}"),
        )
        .expect("config.json");
    }
    app.apply(Action::OpenExperiments(ExpView::Past));
    key(&mut app, KeyCode::Down);
    let s = screen(&mut app, 80, 24);
    let text = s.join("\n");
    let cut = s.iter().find(|l| l.contains("cut_s0")).expect(&text);
    assert!(cut.contains("⏸ 2/3ep"), "{text}");
    let whole = s.iter().find(|l| l.contains("whole_s0")).expect(&text);
    assert!(whole.contains("3ep") && !whole.contains('⏸'), "{text}");
    assert!(contains(&s, "was interrupted"), "{text}");
    assert!(contains(&s, "R resumes"), "{text}");
    assert_snapshot("exp_past_interrupted_80x24", &s);
    // R on it: no checkpoint in this fixture, so the reason is given (from a worker thread).
    key(&mut app, KeyCode::Char('R'));
    assert!(
        app.status().is_some_and(|m| m.starts_with("Cannot resume")),
        "{:?}",
        app.status()
    );
}
