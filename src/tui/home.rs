//! The home screen: the course map.
//!
//! Left, the lessons grouped as in `index.toml` (a ✓ marks those read) followed by the other
//! screens; right, progress, "continue where you left off", and details of the selected entry.

use crossterm::event::{KeyCode, KeyEvent, MouseEvent, MouseEventKind};
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Wrap};
use ratatui::Frame;

use super::{Action, Ctx};
use crate::lessons::{scan_lesson, Course};

pub const KEYS: &[(&str, &str)] = &[
    ("↑ ↓  j k", "move the selection"),
    ("PgUp PgDn", "move a page"),
    ("Home End  g G", "first / last entry"),
    ("Enter  l  →", "open the selected lesson or screen"),
    ("c", "continue where you left off"),
    ("p", "open the key papers"),
    ("a", "open the algorithms"),
    ("e", "open the experiments (runs, charts, past runs)"),
    ("x", "open the exercises"),
    ("m", "mark the selected lesson read / unread"),
    ("q  Esc", "quit (asks first while runs or checks are going)"),
];

pub const FOOTER: &[(&str, &str)] = &[
    ("↑↓", "move"),
    ("Enter", "open"),
    ("c", "continue"),
    ("p", "papers"),
    ("q", "quit"),
];

/// One row of the course map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Entry {
    /// A group title (not selectable).
    Header(String),
    /// A lesson, by position in the index.
    Lesson(usize),
    /// The key-papers screen.
    Papers,
    /// The algorithms, each with its lesson and a "run it".
    Algorithms,
    /// Training runs: the form, live charts, past runs.
    Experiments,
    /// The graded exercises, in course order.
    Exercises,
}

impl Entry {
    fn selectable(&self) -> bool {
        !matches!(self, Entry::Header(_))
    }
}

/// The rows of the course map: lesson groups in index order, then the other screens. Only
/// screens that exist are listed; add new ones here.
pub fn entries(course: &Course) -> Vec<Entry> {
    let mut out = Vec::new();
    for (group, lessons) in course.groups() {
        out.push(Entry::Header(group));
        out.extend(lessons.into_iter().map(Entry::Lesson));
    }
    out.push(Entry::Header("Practice".to_string()));
    out.push(Entry::Algorithms);
    out.push(Entry::Experiments);
    out.push(Entry::Exercises);
    out.push(Entry::Header("Reference".to_string()));
    out.push(Entry::Papers);
    out
}

// ---------------------------------------------------------------------------------------------
// State
// ---------------------------------------------------------------------------------------------

/// Home screen state: the selected row and the scroll offset of the list.
#[derive(Debug, Default, Clone)]
pub struct Home {
    /// Index into [`entries`]; always a selectable row after [`Home::layout`].
    pub selected: usize,
    scroll: usize,
    height: usize,
    /// Asking "quit while runs are going?".
    pub confirm_quit: bool,
}

impl Home {
    /// The home screen with the first lesson selected.
    pub fn new(course: &Course) -> Home {
        let mut home = Home::default();
        home.move_by(0, course);
        home
    }

    /// Move the selection by `delta` selectable rows.
    fn move_by(&mut self, delta: isize, course: &Course) {
        let rows = entries(course);
        let selectable: Vec<usize> = (0..rows.len()).filter(|&i| rows[i].selectable()).collect();
        if selectable.is_empty() {
            return;
        }
        let pos = selectable
            .iter()
            .position(|&i| i >= self.selected)
            .unwrap_or(0) as isize;
        let new = (pos + delta).clamp(0, selectable.len() as isize - 1) as usize;
        self.selected = selectable[new];
    }

    /// Select a lesson by index.
    pub fn select_lesson(&mut self, index: usize, course: &Course) {
        if let Some(i) = entries(course)
            .iter()
            .position(|e| *e == Entry::Lesson(index))
        {
            self.selected = i;
        }
    }

    pub fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        let rows = entries(ctx.course);
        if !rows.get(self.selected).is_some_and(Entry::selectable) {
            self.move_by(0, ctx.course);
        }
        self.height = area.height.saturating_sub(2) as usize;
        // Keep the selection (and the group header above it) in view.
        let top = self.selected.saturating_sub(1);
        if top < self.scroll {
            self.scroll = top;
        }
        if self.height > 0 && self.selected >= self.scroll + self.height {
            self.scroll = self.selected + 1 - self.height;
        }
    }

    fn selected_entry(&self, course: &Course) -> Option<Entry> {
        entries(course).get(self.selected).cloned()
    }
}

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

fn open(entry: Option<Entry>) -> Action {
    match entry {
        Some(Entry::Lesson(index)) => Action::OpenLesson {
            index,
            anchor: None,
        },
        Some(Entry::Papers) => Action::OpenPapers(None),
        Some(Entry::Algorithms) => Action::OpenAlgorithms,
        Some(Entry::Experiments) => Action::OpenExperiments(super::ExpView::Auto),
        Some(Entry::Exercises) => Action::OpenExercises,
        _ => Action::None,
    }
}

/// The lesson to continue: the last one opened, else the first one not read.
pub fn continue_lesson(ctx: &Ctx<'_>) -> Option<usize> {
    let course = ctx.course;
    ctx.progress
        .last_lesson
        .as_deref()
        .and_then(|id| course.lesson_by_id(id))
        .or_else(|| {
            course
                .lessons
                .iter()
                .position(|l| !ctx.progress.lessons_read.contains(&l.entry.id))
        })
}

pub fn handle_key(home: &mut Home, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    if home.confirm_quit {
        home.confirm_quit = false;
        return match key.code {
            KeyCode::Char('y') | KeyCode::Char('Y') => Action::Quit,
            _ => Action::Status("Not quitting; the runs go on".to_string()),
        };
    }
    if !entries(ctx.course)
        .get(home.selected)
        .is_some_and(Entry::selectable)
    {
        home.move_by(0, ctx.course);
    }
    let page = home.height.max(1) as isize;
    match key.code {
        KeyCode::Down | KeyCode::Char('j') => home.move_by(1, ctx.course),
        KeyCode::Up | KeyCode::Char('k') => home.move_by(-1, ctx.course),
        KeyCode::PageDown => home.move_by(page, ctx.course),
        KeyCode::PageUp => home.move_by(-page, ctx.course),
        KeyCode::Home | KeyCode::Char('g') => home.move_by(-10_000, ctx.course),
        KeyCode::End | KeyCode::Char('G') => home.move_by(10_000, ctx.course),
        KeyCode::Enter | KeyCode::Char('l') | KeyCode::Right => {
            return open(home.selected_entry(ctx.course))
        }
        KeyCode::Char('c') => {
            return match continue_lesson(ctx) {
                Some(index) => {
                    home.select_lesson(index, ctx.course);
                    Action::OpenLesson {
                        index,
                        anchor: None,
                    }
                }
                None => Action::Status("Every lesson is read. Well done!".to_string()),
            }
        }
        KeyCode::Char('p') => return Action::OpenPapers(None),
        KeyCode::Char('a') => return Action::OpenAlgorithms,
        KeyCode::Char('e') => return open(Some(Entry::Experiments)),
        KeyCode::Char('x') => return Action::OpenExercises,
        KeyCode::Char('m') => {
            if let Some(Entry::Lesson(i)) = home.selected_entry(ctx.course) {
                let id = ctx.course.lessons[i].entry.id.clone();
                if !ctx.progress.lessons_read.remove(&id) {
                    ctx.progress.lessons_read.insert(id);
                }
            }
        }
        KeyCode::Char('q') | KeyCode::Esc => {
            if ctx.lab.is_active() {
                home.confirm_quit = true;
                return Action::None;
            }
            return Action::Quit;
        }
        _ => {}
    }
    Action::None
}

pub fn handle_mouse(home: &mut Home, m: MouseEvent, ctx: &mut Ctx<'_>) -> Action {
    match m.kind {
        MouseEventKind::ScrollDown => home.move_by(1, ctx.course),
        MouseEventKind::ScrollUp => home.move_by(-1, ctx.course),
        _ => {}
    }
    Action::None
}

// ---------------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------------

use crate::text::truncate;

/// How many of a lesson's quizzes the learner got right the first time.
fn quiz_right(lesson: &crate::lessons::Lesson, ctx: &Ctx<'_>) -> usize {
    crate::grade::quiz::first_time_right(
        &lesson.quiz_key,
        ctx.progress.quiz_first.get(&lesson.entry.id),
    )
}

pub fn draw(home: &Home, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let course = ctx.course;
    let left_w = (area.width * 11 / 20).max(40).min(area.width);
    let left = Rect {
        width: left_w,
        ..area
    };
    let right = Rect {
        x: area.x + left_w,
        width: area.width - left_w,
        ..area
    };

    // The course map.
    let rows = entries(course);
    let inner_w = left_w.saturating_sub(2) as usize;
    let mut lines = Vec::new();
    for (i, e) in rows.iter().enumerate().skip(home.scroll).take(home.height) {
        let line = match e {
            Entry::Header(g) => Line::from(Span::styled(g.clone(), theme.h2)),
            Entry::Lesson(li) => {
                let l = &course.lessons[*li];
                let read = ctx.progress.lessons_read.contains(&l.entry.id);
                let mark = if read { "✓ " } else { "  " };
                let suffix = if l.text.is_none() {
                    " (not written yet)"
                } else {
                    ""
                };
                let room = inner_w.saturating_sub(4 + suffix.chars().count());
                Line::from(vec![
                    Span::styled(format!("  {mark}"), theme.correct),
                    Span::styled(truncate(&l.entry.title, room), theme.text),
                    Span::styled(suffix, theme.dim),
                ])
            }
            Entry::Papers => {
                let read = ctx.progress.papers_read.len();
                Line::from(vec![
                    Span::raw("    "),
                    Span::styled(
                        format!("Key papers ({} listed, {read} read)", course.papers.len()),
                        theme.text,
                    ),
                ])
            }
            Entry::Algorithms => Line::from(vec![
                Span::raw("    "),
                Span::styled(
                    format!("Algorithms ({})", crate::run::ALGOS.len()),
                    theme.text,
                ),
            ]),
            Entry::Experiments => {
                let running = ctx.lab.active_runs();
                let note = if running > 0 {
                    format!(" ({running} running)")
                } else {
                    String::new()
                };
                Line::from(vec![
                    Span::raw("    "),
                    Span::styled("Experiments", theme.text),
                    Span::styled(note, theme.tryit),
                ])
            }
            Entry::Exercises => Line::from(vec![
                Span::raw("    "),
                Span::styled(
                    format!(
                        "Exercises ({} in course order)",
                        crate::grade::EXERCISES.len()
                    ),
                    theme.text,
                ),
            ]),
        };
        if i == home.selected {
            let text: String = line.spans.iter().map(|s| s.content.as_ref()).collect();
            let padded = format!("{text:<inner_w$}");
            lines.push(Line::from(Span::styled(padded, theme.selected)));
        } else {
            lines.push(line);
        }
    }
    let map = Paragraph::new(lines).block(
        Block::default()
            .borders(Borders::ALL)
            .border_style(theme.rule)
            .title(Span::styled(" Course map ", theme.h2)),
    );
    frame.render_widget(map, left);

    // Progress and details.
    let mut info: Vec<Line<'static>> = Vec::new();
    let read = course
        .lessons
        .iter()
        .filter(|l| ctx.progress.lessons_read.contains(&l.entry.id))
        .count();
    let total = course.lessons.len();
    let bar_w = 20usize;
    let filled = (read * bar_w).checked_div(total).unwrap_or(0);
    info.push(Line::from(vec![
        Span::styled("Lessons read  ", theme.strong),
        Span::styled(format!("{read}/{total} "), theme.text),
        Span::styled("█".repeat(filled), theme.correct),
        Span::styled("░".repeat(bar_w - filled), theme.dim),
    ]));
    let (quiz_ok, questions) = course.lessons.iter().fold((0, 0), |(r, q), l| {
        (r + quiz_right(l, ctx), q + l.quiz_key.len())
    });
    if questions > 0 {
        let filled = (quiz_ok * bar_w).checked_div(questions).unwrap_or(0);
        info.push(Line::from(vec![
            Span::styled("Quizzes right ", theme.strong),
            Span::styled(format!("{quiz_ok}/{questions} "), theme.text),
            Span::styled("█".repeat(filled), theme.correct),
            Span::styled("░".repeat(bar_w - filled), theme.dim),
        ]));
    }
    info.push(Line::from(vec![
        Span::styled("Papers read   ", theme.strong),
        Span::styled(
            format!("{}/{}", ctx.progress.papers_read.len(), course.papers.len()),
            theme.text,
        ),
    ]));
    info.push(Line::from(""));
    match continue_lesson(ctx) {
        Some(i) => {
            let verb = if ctx.progress.last_lesson.is_some() {
                "Continue where you left off"
            } else {
                "Start with"
            };
            info.push(Line::from(vec![
                Span::styled(format!("{verb}: "), theme.strong),
                Span::styled(course.lessons[i].entry.title.clone(), theme.link),
            ]));
            info.push(Line::from(Span::styled("press c", theme.dim)));
        }
        None => info.push(Line::from(Span::styled(
            "Every lesson is read!",
            theme.correct,
        ))),
    }
    info.push(Line::from(""));
    match home.selected_entry(course) {
        Some(Entry::Lesson(i)) => {
            let l = &course.lessons[i];
            info.push(Line::from(Span::styled(l.entry.title.clone(), theme.h1)));
            info.push(Line::from(Span::styled(
                format!("{} · {}", l.entry.group, l.entry.file),
                theme.dim,
            )));
            let status = if ctx.progress.lessons_read.contains(&l.entry.id) {
                "read"
            } else if ctx.progress.positions.contains_key(&l.entry.id) {
                "started"
            } else {
                "not started"
            };
            info.push(Line::from(format!("Status: {status}")));
            match &l.text {
                None => info.push(Line::from(Span::styled(
                    "This lesson has not been written yet.",
                    theme.warning,
                ))),
                Some(text) => {
                    let scan = scan_lesson(text);
                    let quizzes = l.quiz_key.len();
                    if quizzes > 0 {
                        let answered = ctx
                            .progress
                            .quiz_first
                            .get(&l.entry.id)
                            .map_or(0, |m| m.keys().filter(|&&k| k < quizzes).count());
                        info.push(Line::from(format!(
                            "Quizzes right: {}/{quizzes} (first answers; {answered} answered)",
                            quiz_right(l, ctx)
                        )));
                    }
                    info.push(Line::from(""));
                    info.push(Line::from(Span::styled("Sections", theme.strong)));
                    for h in scan.headings.iter().filter(|h| h.level == 2) {
                        info.push(Line::from(format!("· {}", h.text)));
                    }
                }
            }
        }
        Some(Entry::Algorithms) => {
            info.push(Line::from(Span::styled("Algorithms", theme.h1)));
            info.push(Line::from(
                "VPG, TRPO, PPO, DDPG, TD3 and SAC, plus the simplest policy gradients of Part 3: \
                 open each one's lesson, see its hyperparameters, and run it.",
            ));
        }
        Some(Entry::Experiments) => {
            info.push(Line::from(Span::styled("Experiments", theme.h1)));
            info.push(Line::from(
                "Launch a reference algorithm with your settings, watch its learning curve and \
                 diagnostics while you read on, and compare past runs from data/.",
            ));
            let n = ctx.lab.experiments.len();
            if n > 0 {
                info.push(Line::from(""));
                info.push(Line::from(format!(
                    "This session: {n} experiment{}, {} run{} going",
                    if n == 1 { "" } else { "s" },
                    ctx.lab.active_runs(),
                    if ctx.lab.active_runs() == 1 { "" } else { "s" }
                )));
            }
        }
        Some(Entry::Exercises) => {
            info.push(Line::from(Span::styled("Exercises", theme.h1)));
            info.push(Line::from(
                "Write the pieces of deep RL code yourself, check them, get hints, and study \
                 failure modes.",
            ));
        }
        Some(Entry::Papers) => {
            info.push(Line::from(Span::styled("Key papers in deep RL", theme.h1)));
            info.push(Line::from(
                "The reading list of Spinning Up, grouped by topic. Filter by typing, mark papers \
                 as read, and see each one's authors, year, algorithm and link.",
            ));
        }
        _ => {}
    }
    let details = Paragraph::new(info).wrap(Wrap { trim: false }).block(
        Block::default()
            .borders(Borders::ALL)
            .border_style(theme.rule)
            .title(Span::styled(" Progress ", theme.h2)),
    );
    frame.render_widget(details, right);

    if home.confirm_quit {
        let runs = ctx.lab.active_runs();
        let checks = ctx.lab.checks.values().filter(|c| c.is_running()).count();
        let mut lines = Vec::new();
        if runs > 0 {
            lines.push(format!(
                "{runs} training run{} still going. Quitting ends {} now; the epochs \
                 finished so far stay in data/.",
                if runs == 1 { " is" } else { "s are" },
                if runs == 1 { "it" } else { "them" }
            ));
        }
        if checks > 0 {
            lines.push("An exercise check is still going; quitting ends it.".to_string());
        }
        lines.push("Quit anyway?".to_string());
        super::widgets::confirm(frame, area, "Quit?", &lines, theme);
    }
}
