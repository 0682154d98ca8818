//! Checks every lesson of the course: each file in `lessons/index.toml` exists, all its maths
//! parses, its links resolve, its quizzes and "try it" blocks are valid, and it renders at 80 and
//! 120 columns. Also checks `lessons/papers.toml`: PAPER_COUNT (93) complete entries numbered
//! 1..=PAPER_COUNT.
//!
//! Failures name the file and line, e.g. `algo_ppo.md:57: display maths `...`: unknown command
//! \foo`.

use std::collections::HashMap;
use std::path::PathBuf;

use spinup::lessons::{self, Course, LessonSource, PAPER_COUNT};
use spinup::tui::markdown::{render, RenderOptions, NONE_REVEALED, NO_FIRST_ANSWERS};
use spinup::tui::theme::Theme;

fn lessons_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("lessons")
}

fn course() -> Course {
    match Course::load(LessonSource::Dir(lessons_dir())) {
        Ok(c) => c,
        Err(e) => panic!(
            "cannot load the course from {}: {e}",
            lessons_dir().display()
        ),
    }
}

fn fail_with(what: &str, problems: &[String]) {
    if !problems.is_empty() {
        panic!("{} {what}:\n  {}\n", problems.len(), problems.join("\n  "));
    }
}

#[test]
fn every_lesson_in_the_index_exists() {
    let c = course();
    let missing: Vec<String> = c
        .lessons
        .iter()
        .filter(|l| l.text.is_none())
        .map(|l| {
            format!(
                "{}: listed in index.toml as `{}` (\"{}\") but not found in {}",
                l.entry.file,
                l.entry.id,
                l.entry.title,
                lessons_dir().display()
            )
        })
        .collect();
    fail_with("lesson files are missing", &missing);
}

#[test]
fn course_content_is_valid() {
    // Maths, links, quizzes, try-it blocks, titles, `## Check yourself` sections, papers.
    let problems: Vec<String> = course().validate().iter().map(|p| p.to_string()).collect();
    fail_with("problems in the course content", &problems);
}

#[test]
fn every_lesson_renders_at_80_and_120_columns() {
    let c = course();
    let answers = HashMap::new();
    let mut problems = Vec::new();
    for theme in [Theme::colored(), Theme::plain()] {
        for width in [80usize, 120] {
            for lesson in &c.lessons {
                let Some(text) = &lesson.text else { continue };
                let r = render(
                    text,
                    &RenderOptions {
                        width,
                        theme: &theme,
                        answers: &answers,
                        first_answers: &NO_FIRST_ANSWERS,
                        revealed: &NONE_REVEALED,
                    },
                );
                let file = &lesson.entry.file;
                for issue in &r.issues {
                    problems.push(format!(
                        "{file}:{}: {} (width {width})",
                        issue.source_line, issue.message
                    ));
                }
                if r.lines.is_empty() {
                    problems.push(format!("{file}: renders to nothing"));
                }
                for (i, line) in r.lines.iter().enumerate() {
                    if line.width() > width {
                        problems.push(format!(
                            "{file}:{}: a rendered line is {} columns wide, more than {width}: {}",
                            r.source_lines[i],
                            line.width(),
                            r.line_text(i).trim_end()
                        ));
                    }
                }
                // Every quiz and try-it block turned into a widget.
                let scan = lessons::scan_lesson(text);
                let quizzes = scan.blocks.iter().filter(|b| b.1 == "quiz").count();
                let tryits = scan.blocks.iter().filter(|b| b.1 == "tryit").count();
                if r.quizzes.len() != quizzes || r.tryits.len() != tryits {
                    problems.push(format!(
                        "{file}: {quizzes} quiz and {tryits} tryit blocks, but {} and {} rendered",
                        r.quizzes.len(),
                        r.tryits.len()
                    ));
                }
                // Every heading slug is known to the renderer (for `#slug` links and the contents).
                let slugs: Vec<&str> = r.headings.iter().map(|h| h.slug.as_str()).collect();
                for h in &scan.headings {
                    if !slugs.contains(&h.slug.as_str()) {
                        problems.push(format!(
                            "{file}:{}: heading slug `{}` differs when rendered",
                            h.line, h.slug
                        ));
                    }
                }
            }
        }
    }
    problems.dedup();
    fail_with("rendering problems", &problems);
}

#[test]
fn papers_toml_has_88_complete_entries_numbered_1_to_88() {
    let path = lessons_dir().join("papers.toml");
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) => panic!("cannot read {}: {e}", path.display()),
    };
    let (papers, mut problems) = lessons::parse_papers(&text);
    problems.extend(lessons::check_paper_numbers(&papers));
    let mut messages: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
    if papers.len() != PAPER_COUNT {
        messages.push(format!(
            "papers.toml: {} valid entries, expected {PAPER_COUNT}",
            papers.len()
        ));
    }
    let mut numbers: Vec<u32> = papers.iter().map(|p| p.number).collect();
    numbers.sort_unstable();
    if numbers != (1..=PAPER_COUNT as u32).collect::<Vec<_>>() {
        messages.push(format!(
            "papers.toml: the numbers are not exactly 1..={PAPER_COUNT}"
        ));
    }
    fail_with("problems in papers.toml", &messages);
}

#[test]
fn embedded_copy_has_every_file_of_the_index() {
    // build.rs embeds lessons/ into the binary so `cargo install` works anywhere.
    let embedded = match Course::load(LessonSource::Embedded) {
        Ok(c) => c,
        Err(e) => panic!("the embedded lessons do not load: {e}"),
    };
    let on_disk = course();
    assert_eq!(embedded.lessons.len(), on_disk.lessons.len());
    for (a, b) in embedded.lessons.iter().zip(&on_disk.lessons) {
        assert_eq!(a.entry, b.entry);
        assert_eq!(
            a.text.is_some(),
            b.text.is_some(),
            "{}: embedded and on-disk copies disagree (rebuild?)",
            a.entry.file
        );
    }
    assert_eq!(embedded.papers.len(), on_disk.papers.len());
}

#[test]
fn every_lesson_opens_in_the_reader() {
    use ratatui::backend::TestBackend;
    use ratatui::Terminal;
    use spinup::tui::state::Progress;
    use spinup::tui::{Action, App};

    let c = course();
    for index in 0..c.lessons.len() {
        let mut app = App::new(c.clone(), Progress::default(), None, Theme::plain());
        app.apply(Action::OpenLesson {
            index,
            anchor: None,
        });
        for (w, h) in [(80u16, 24u16), (120, 40)] {
            let mut terminal = Terminal::new(TestBackend::new(w, h)).expect("a test terminal");
            terminal.draw(|f| app.draw(f)).expect("draw");
            let title = &c.lessons[index].entry.title;
            let top: String = (0..w)
                .map(|x| terminal.backend().buffer()[(x, 0)].symbol().to_string())
                .collect();
            assert!(
                top.contains(title.as_str()),
                "{}: title bar shows `{top}`",
                c.lessons[index].entry.file
            );
            // Walk through every link, choice and demo, then to the end.
            for _ in 0..40 {
                app.handle_event(crossterm::event::Event::Key(
                    crossterm::event::KeyEvent::new(
                        crossterm::event::KeyCode::Tab,
                        crossterm::event::KeyModifiers::NONE,
                    ),
                ));
                terminal.draw(|f| app.draw(f)).expect("draw");
            }
        }
    }
}
