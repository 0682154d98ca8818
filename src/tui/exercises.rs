//! The exercises screen: the whole track in course order.
//!
//! Left, the exercises with their status; right, the selected one's task and file, and a pane
//! with the latest check: the build output (with cargo's colours when it sends them), the
//! result of each test, the verdict, questions to answer, and, as soon as a check trains
//! something (1.2, 1.3, the experiments of 2.1 and 2.2), the learning curves. Checks run
//! `spinup-tutor check ID --json` in a child process ([`super::check`]), so they go on while
//! the learner reads elsewhere; hints, reset and solution run the same commands as the command
//! line ([`super::grading`]).

use std::collections::BTreeMap;
use std::path::PathBuf;

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers, MouseEvent, MouseEventKind};
use ratatui::layout::Rect;
use ratatui::style::Modifier;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Paragraph, Wrap};
use ratatui::Frame;
use unicode_width::UnicodeWidthStr;

use super::check::{Check, CheckState, Item};
use super::effects::{Effect, TutorCommand};
use super::grading::{self, Exercise};
use super::theme::Theme;
use super::widgets::{self, pad, truncate};
use super::{Action, Ctx, External};
use crate::grade::state::ExerciseState;

pub const KEYS: &[(&str, &str)] = &[
    (
        "↑ ↓  j k",
        "choose an exercise (in the output pane: scroll)",
    ),
    ("Tab", "switch between the list and the output pane"),
    ("Enter  e", "open the exercise file in $EDITOR"),
    (
        "c",
        "check it (spinup-tutor check ID); the output streams in",
    ),
    ("x", "stop the running check"),
    ("1 2 3 …", "answer the check's question (2.1, 2.2)"),
    ("n", "one more hint"),
    (
        "r",
        "reset the file to its starting version (asks; yours is kept)",
    ),
    ("s", "show the worked solution (after a pass)"),
    ("PgUp PgDn  Home End", "scroll the output pane"),
    ("mouse wheel", "scroll the output pane, or move in the list"),
    ("/", "find text in the output pane"),
    ("q  Esc", "back (a running check goes on)"),
];

pub const FOOTER: &[(&str, &str)] = &[
    ("↑↓", "choose"),
    ("Enter", "edit"),
    ("c", "check"),
    ("n", "hint"),
    ("r", "reset"),
    ("s", "solution"),
    ("q", "back"),
];

// ---------------------------------------------------------------------------------------------
// State
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pane {
    #[default]
    List,
    Output,
}

/// Exercises screen state.
#[derive(Debug, Clone, Default)]
pub struct Exercises {
    pub selected: usize,
    pub pane: Pane,
    /// First line of the output pane in view; `None` follows the end.
    pub scroll: Option<usize>,
    /// The output of the last `hint`, by exercise id.
    pub hints: BTreeMap<String, String>,
    /// A text shown in the output pane instead of the check (the solution), by exercise id.
    pub shown: BTreeMap<String, (String, String)>,
    /// Asking "reset the file?".
    pub confirm_reset: bool,
    /// Asking which setting of exercise 2.1 to run (Spinning Up's takes an hour or more).
    pub confirm_long: bool,
    pub search: Option<String>,
    /// The grader's progress file as last read.
    pub saved: ExerciseState,
    /// Whether `saved` needs reading again (at the start, after a check, hint or reset).
    stale: bool,
    /// Checks running at the last layout (their end makes `saved` stale).
    running: usize,
    output_height: usize,
    /// Width the output pane's lines are wrapped to.
    output_width: usize,
    output_len: usize,
}

fn count() -> usize {
    crate::grade::EXERCISES.len()
}

impl Exercises {
    pub fn new() -> Exercises {
        Exercises {
            stale: true,
            ..Exercises::default()
        }
    }

    pub fn select(&mut self, id: &str) {
        if let Some(i) = crate::grade::track().iter().position(|e| e.id == id) {
            self.selected = i;
            self.scroll = None;
        }
    }

    pub fn takes_text(&self) -> bool {
        self.search.is_some()
    }

    /// Whether letter `c` means something here right now: the answer to a question on screen
    /// (which check to run, whether to reset), or `e` (edit) and `x` (stop the check).
    pub fn claims_letter(&self, c: char) -> bool {
        self.confirm_long || self.confirm_reset || matches!(c, 'e' | 'x')
    }

    fn exercise(&self) -> Option<Exercise> {
        grading::exercises()
            .into_iter()
            .nth(self.selected.min(count().saturating_sub(1)))
    }

    pub fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        self.selected = self.selected.min(count().saturating_sub(1));
        let running = ctx.lab.checks.values().filter(|c| c.is_running()).count();
        if running < self.running {
            self.stale = true;
        }
        self.running = running;
        if self.stale {
            self.saved = grading::load_state(ctx.lab.exercise_state.as_deref());
            self.stale = false;
        }
        let Some(ex) = self.exercise() else {
            return;
        };
        let (_, right) = split(area);
        let (_, st) = status(self, &ex, ctx);
        let head = head_rows(right, &title_text(&ex, &st), ex.task);
        let out = output_area(right, has_chart(&ex, ctx), head);
        self.output_width = out.width.saturating_sub(2) as usize;
        self.output_len = output_lines(self, &ex, ctx).len();
        self.output_height = out.height.saturating_sub(2) as usize;
        if let Some(s) = self.scroll {
            if s >= self.output_len.saturating_sub(self.output_height) {
                self.scroll = None;
            }
        }
    }

    fn scroll_by(&mut self, delta: isize) {
        let max = self.output_len.saturating_sub(self.output_height);
        let cur = self.scroll.unwrap_or(max) as isize;
        let next = (cur + delta).clamp(0, max as isize) as usize;
        self.scroll = if next >= max { None } else { Some(next) };
    }

    fn first_line(&self) -> usize {
        let max = self.output_len.saturating_sub(self.output_height);
        self.scroll.unwrap_or(max).min(max)
    }

    /// Whether the exercise has passed: in this session's last check, else in the saved
    /// progress.
    fn passed(&self, id: &str, ctx: &Ctx<'_>) -> bool {
        match ctx.lab.checks.get(id).and_then(|c| c.verdict.as_ref()) {
            Some((p, _)) => *p || self.saved.record(id).passed,
            None => self.saved.record(id).passed,
        }
    }
}

/// A mark and a word for the list: ✓ passed, … checking, ✗ not passed yet.
fn status(x: &Exercises, ex: &Exercise, ctx: &Ctx<'_>) -> (&'static str, String) {
    let check = ctx.lab.checks.get(ex.id);
    if check.is_some_and(Check::is_running) {
        return ("…", "checking".to_string());
    }
    if x.passed(ex.id, ctx) {
        return ("✓", "passed".to_string());
    }
    if check.is_some_and(|c| c.verdict.is_some()) {
        return ("✗", "not passed yet".to_string());
    }
    let saved = grading::saved_status(ex, &x.saved, &ctx.lab.workspace);
    (
        if saved == "attempted" { "·" } else { " " },
        saved.to_string(),
    )
}

/// Run a grader command on a worker thread; [`Exercises::tutor_done`] takes its output.
fn tutor(exe: PathBuf, id: &str, command: TutorCommand) -> Action {
    Action::Run(Effect::Tutor {
        exe,
        id: id.to_string(),
        command,
    })
}

impl Exercises {
    /// The output of a grader command run for exercise `id`: shown in the output pane (hint,
    /// solution) or the footer (reset, failures).
    pub fn tutor_done(
        &mut self,
        id: &str,
        command: TutorCommand,
        result: Result<String, String>,
    ) -> Action {
        // The grader wrote its progress file.
        self.stale = true;
        match (command, result) {
            (TutorCommand::Hint, Ok(h)) => {
                self.hints.insert(id.to_string(), h);
                self.shown.remove(id);
                self.scroll = None;
                self.pane = Pane::Output;
                Action::Status("The hints so far are at the end of the pane".to_string())
            }
            (TutorCommand::Solution, Ok(text)) => {
                self.shown
                    .insert(id.to_string(), (format!("Solution of {id}"), text));
                self.scroll = Some(0);
                self.pane = Pane::Output;
                Action::None
            }
            (TutorCommand::Reset, Ok(_)) => {
                self.shown.remove(id);
                tutor_status(id, command, &Ok(String::new()))
            }
            (_, Err(e)) => tutor_status(id, command, &Err(e)),
        }
    }
}

/// What a grader command came to, in one line (also when the screen was left meanwhile).
pub fn tutor_status(id: &str, command: TutorCommand, result: &Result<String, String>) -> Action {
    let text = match (command, result) {
        (TutorCommand::Hint, Ok(_)) => format!("A new hint for {id} is in the Exercises screen"),
        (TutorCommand::Solution, Ok(_)) => {
            format!("The solution of {id} is in the Exercises screen")
        }
        (TutorCommand::Reset, Ok(msg)) => last_line(msg),
        (TutorCommand::Hint, Err(e)) => format!("No hint: {}", first_line(e)),
        (TutorCommand::Reset, Err(e)) => format!("Could not reset: {}", first_line(e)),
        (TutorCommand::Solution, Err(e)) => first_line(e).to_string(),
    };
    Action::Status(text)
}

/// The program to run `check`, `hint`, `reset` and `solution` with.
fn tutor_exe(ctx: &Ctx<'_>) -> Result<PathBuf, String> {
    ctx.lab
        .tutor_exe
        .clone()
        .ok_or_else(|| "no spinup-tutor program to run the grader with".to_string())
}

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

pub fn handle_key(x: &mut Exercises, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let Some(ex) = x.exercise() else {
        return Action::Back;
    };
    if x.confirm_long {
        x.confirm_long = false;
        return match key.code {
            KeyCode::Char('h') | KeyCode::Char('H') => start_check(x, &ex, None, ctx),
            KeyCode::Char('a') | KeyCode::Char('A') => {
                start_check(x, &ex, Some(QUICK_2_1_ENV), ctx)
            }
            _ => Action::Status("Not started".to_string()),
        };
    }
    if x.confirm_reset {
        x.confirm_reset = false;
        if !matches!(key.code, KeyCode::Char('y') | KeyCode::Char('Y')) {
            return Action::Status("Not reset".to_string());
        }
        let exe = match tutor_exe(ctx) {
            Ok(e) => e,
            Err(e) => return Action::Status(e),
        };
        return tutor(exe, ex.id, TutorCommand::Reset);
    }
    if x.search.is_some() {
        return search_key(x, &ex, key, ctx);
    }
    let page = x.output_height.max(1) as isize;
    let n = count();
    match key.code {
        KeyCode::Char('q') | KeyCode::Esc => return Action::Back,
        KeyCode::Tab | KeyCode::BackTab => {
            x.pane = match x.pane {
                Pane::List => Pane::Output,
                Pane::Output => Pane::List,
            }
        }
        KeyCode::Down | KeyCode::Char('j') => match x.pane {
            Pane::List => {
                x.selected = (x.selected + 1).min(n.saturating_sub(1));
                x.scroll = None;
            }
            Pane::Output => x.scroll_by(1),
        },
        KeyCode::Up | KeyCode::Char('k') => match x.pane {
            Pane::List => {
                x.selected = x.selected.saturating_sub(1);
                x.scroll = None;
            }
            Pane::Output => x.scroll_by(-1),
        },
        KeyCode::PageDown => x.scroll_by(page),
        KeyCode::PageUp => x.scroll_by(-page),
        KeyCode::Home => x.scroll = Some(0),
        KeyCode::End => x.scroll = None,
        KeyCode::Char('/') => x.search = Some(String::new()),
        KeyCode::Enter | KeyCode::Char('e') => {
            return match grading::exercise_file(&ex, &ctx.lab.workspace) {
                Some(path) if path.is_file() => Action::External(External::Editor(path)),
                Some(path) => Action::Status(format!(
                    "{} does not exist (r restores the starting file)",
                    path.display()
                )),
                None => Action::Status(format!(
                    "Exercise {} has no file: c runs its experiment, then asks its questions",
                    ex.id
                )),
            };
        }
        KeyCode::Char('c') if ex.id == "2.1" && mujoco_setting(ctx) => {
            x.confirm_long = true;
        }
        KeyCode::Char('c') => return start_check(x, &ex, None, ctx),
        KeyCode::Char('x') => {
            return match ctx.lab.checks.get_mut(ex.id) {
                Some(c) if c.is_running() => {
                    c.kill();
                    Action::Status("Check stopped".to_string())
                }
                _ => Action::Status("No check is running".to_string()),
            };
        }
        KeyCode::Char('n') => {
            let exe = match tutor_exe(ctx) {
                Ok(e) => e,
                Err(e) => return Action::Status(e),
            };
            return tutor(exe, ex.id, TutorCommand::Hint);
        }
        KeyCode::Char('r') => {
            if ex.grade.file().is_none() {
                return Action::Status(format!("Exercise {} has no file to reset", ex.id));
            }
            x.confirm_reset = true;
        }
        KeyCode::Char('s') => {
            if !x.passed(ex.id, ctx) {
                return Action::Status(format!(
                    "The solution opens after a pass: try a hint (n), or `spinup-tutor solution {} --force`",
                    ex.id
                ));
            }
            let exe = match tutor_exe(ctx) {
                Ok(e) => e,
                Err(e) => return Action::Status(e),
            };
            return tutor(exe, ex.id, TutorCommand::Solution);
        }
        KeyCode::Char(c @ '1'..='9') => {
            let Some(check) = ctx.lab.checks.get_mut(ex.id) else {
                return Action::None;
            };
            if check.open_question().is_none() {
                return Action::Status("No question is waiting for an answer".to_string());
            }
            x.scroll = None;
            return match check.answer((c as u8 - b'1') as usize) {
                Ok(()) => Action::Status(format!("Answered {c}")),
                Err(e) => Action::Status(e),
            };
        }
        _ => {}
    }
    Action::None
}

/// The quick environment of exercise 2.1 (its native setting).
const QUICK_2_1_ENV: &str = "Acrobot-v1";

/// Whether exercise 2.1 would run Spinning Up's MuJoCo setting (Hopper-v5, an hour or more):
/// Gymnasium offers MuJoCo ids, or is still being looked for.
fn mujoco_setting(ctx: &Ctx<'_>) -> bool {
    match ctx.lab.gym() {
        super::jobs::GymStatus::Available(ids) => ids.iter().any(|id| id.starts_with("Hopper-")),
        super::jobs::GymStatus::Unknown => true,
        super::jobs::GymStatus::Unavailable(_) => false,
    }
}

fn start_check(x: &mut Exercises, ex: &Exercise, env: Option<&str>, ctx: &mut Ctx<'_>) -> Action {
    if ctx.lab.checks.get(ex.id).is_some_and(Check::is_running) {
        return Action::Status("A check of this exercise is already running (x stops it)".into());
    }
    let exe = match tutor_exe(ctx) {
        Ok(e) => e,
        Err(e) => return Action::Status(e),
    };
    let generation = ctx.lab.checks.get(ex.id).map_or(0, |c| c.generation + 1);
    let check = Check::start(
        &exe,
        ex.id,
        env,
        generation,
        !ctx.theme.plain,
        ctx.lab.sender(),
    );
    ctx.lab.checks.insert(ex.id.to_string(), check);
    x.shown.remove(ex.id);
    x.scroll = None;
    Action::Status(format!(
        "Checking exercise {}: the output streams in on the right",
        ex.id
    ))
}

fn search_key(x: &mut Exercises, ex: &Exercise, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    let Some(q) = x.search.as_mut() else {
        return Action::None;
    };
    match key.code {
        KeyCode::Esc => x.search = None,
        KeyCode::Enter => {
            let q = q.to_lowercase();
            x.search = None;
            let lines = output_lines(x, ex, ctx);
            let start = (x.first_line() + 1).min(lines.len());
            let hit = (start..lines.len())
                .chain(0..start)
                .find(|&i| line_text(&lines[i]).to_lowercase().contains(&q));
            return match hit {
                Some(i) => {
                    x.scroll = Some(i);
                    x.pane = Pane::Output;
                    Action::None
                }
                None => Action::Status(format!("“{q}” is not in the output")),
            };
        }
        KeyCode::Backspace => {
            q.pop();
        }
        KeyCode::Char(c) if !ctrl => q.push(c),
        _ => {}
    }
    Action::None
}

pub fn handle_mouse(x: &mut Exercises, m: MouseEvent, _ctx: &mut Ctx<'_>) -> Action {
    let delta = match m.kind {
        MouseEventKind::ScrollDown => 1,
        MouseEventKind::ScrollUp => -1,
        _ => return Action::None,
    };
    match x.pane {
        Pane::Output => x.scroll_by(3 * delta),
        Pane::List => {
            x.selected = (x.selected as isize + delta).clamp(0, count() as isize - 1) as usize;
            x.scroll = None;
        }
    }
    Action::None
}

use crate::text::first_line;

fn last_line(s: &str) -> String {
    s.lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("done")
        .to_string()
}

fn line_text(l: &Line<'_>) -> String {
    l.spans.iter().map(|s| s.content.as_ref()).collect()
}

// ---------------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------------

/// Columns the details keep beside the list, however long the titles.
const MIN_DETAILS: u16 = 50;

/// The list's narrowest width.
const MIN_LIST: u16 = 28;

/// One entry of the list, as text: ` ✓ 1.1 Gaussian log-likelihood`.
fn entry_text(mark: &str, ex: &Exercise) -> String {
    format!(" {mark} {} {}", ex.id, ex.title)
}

/// The list's width: room for its longest entry (and a space after it) when the details keep
/// [`MIN_DETAILS`] columns, else what is left beside them (at least [`MIN_LIST`]).
fn list_width(area_width: u16) -> u16 {
    let longest = grading::exercises()
        .iter()
        .map(|e| entry_text("✓", e).width() + 1)
        .max()
        .unwrap_or(0);
    let needed = u16::try_from(longest + 2).unwrap_or(u16::MAX);
    needed
        .min(area_width.saturating_sub(MIN_DETAILS))
        .max(MIN_LIST)
        .min(area_width)
}

/// The list's entries as rows of `width` columns: each on one row when it fits; else wrapped
/// at spaces onto rows indented under the title (`indent` is where the titles start) while
/// the list still fits in `height` rows, the selected entry first, then those needing the
/// fewest extra rows; the rest cut with `…`. Each row comes with the index of its entry.
fn list_rows(
    entries: &[String],
    selected: usize,
    indent: usize,
    width: usize,
    height: usize,
) -> Vec<(usize, String)> {
    let wrap = |entry: &str| -> Option<Vec<String>> {
        let mut rows = Vec::new();
        let mut row = String::new();
        for word in entry.split_inclusive(' ') {
            if !row.trim().is_empty() && row.width() + word.trim_end().width() > width {
                rows.push(row.trim_end().to_string());
                row = " ".repeat(indent.min(width / 2));
            }
            row.push_str(word);
        }
        rows.push(row.trim_end().to_string());
        rows.iter().all(|r| r.width() <= width).then_some(rows)
    };
    let wrapped: Vec<Option<Vec<String>>> = entries.iter().map(|e| wrap(e)).collect();
    let extra = |i: usize| wrapped[i].as_ref().map_or(usize::MAX, |r| r.len() - 1);
    let mut order: Vec<usize> = (0..entries.len()).collect();
    order.sort_by_key(|&i| (i != selected, extra(i)));
    let mut room = height.saturating_sub(entries.len());
    let mut whole = vec![false; entries.len()];
    for i in order {
        if extra(i) <= room {
            room -= extra(i);
            whole[i] = true;
        }
    }
    let mut out = Vec::new();
    for (i, entry) in entries.iter().enumerate() {
        match &wrapped[i] {
            Some(rows) if whole[i] => out.extend(rows.iter().map(|r| (i, r.clone()))),
            _ => out.push((i, truncate(entry, width))),
        }
    }
    out
}

/// The list and the details.
fn split(area: Rect) -> (Rect, Rect) {
    let lw = list_width(area.width);
    (
        Rect { width: lw, ..area },
        Rect {
            x: area.x + lw,
            width: area.width.saturating_sub(lw),
            ..area
        },
    )
}

fn has_chart(ex: &Exercise, ctx: &Ctx<'_>) -> bool {
    ctx.lab.checks.get(ex.id).is_some_and(|c| c.epochs() > 0)
}

/// Rows above the output pane at least: title, task, file.
const HEAD_ROWS: u16 = 6;

/// Rows the output pane keeps when a long task takes more room above it.
const MIN_OUTPUT_ROWS: u16 = 8;

/// Rows of `text` wrapped at word boundaries to `width` columns.
fn wrapped_rows(text: &str, width: usize) -> usize {
    let width = width.max(1);
    let (mut rows, mut col) = (1, 0);
    for word in text.split_whitespace() {
        let w = word.width();
        if col == 0 {
            col = w;
        } else if col + 1 + w <= width {
            col += 1 + w;
        } else {
            rows += 1;
            col = w;
        }
        while col > width {
            rows += 1;
            col -= width;
        }
    }
    rows
}

/// Rows above the output pane: the title and the whole task as wrapped at this width, the file
/// line, as far as the output pane keeps [`MIN_OUTPUT_ROWS`].
fn head_rows(right: Rect, title: &str, task: &str) -> u16 {
    let width = right.width.saturating_sub(2) as usize;
    let want = wrapped_rows(title, width) + wrapped_rows(task, width) + 1;
    let room = right.height.saturating_sub(MIN_OUTPUT_ROWS).max(HEAD_ROWS);
    (want as u16).clamp(HEAD_ROWS, room)
}

/// The area of the output pane inside the details, below `head` rows.
fn output_area(right: Rect, chart: bool, head: u16) -> Rect {
    let below = right.height.saturating_sub(head);
    let chart_h = if chart { below * 2 / 5 } else { 0 };
    Rect {
        y: right.y + head + chart_h,
        height: below - chart_h,
        ..right
    }
}

/// The title line of an exercise's details (as drawn, for measuring).
fn title_text(ex: &Exercise, status: &str) -> String {
    format!("Exercise {}: {}  {status}", ex.id, ex.title)
}

/// One entry of the check as lines.
fn item_lines(item: &Item, theme: &Theme, out: &mut Vec<Line<'static>>) {
    match item {
        Item::Text(l) => out.push(l.clone()),
        Item::Title { title, detail } => {
            out.push(Line::from(Span::styled(title.clone(), theme.strong)));
            if !detail.is_empty() {
                out.push(Line::from(Span::styled(detail.clone(), theme.dim)));
            }
        }
        Item::Section(t) => out.push(Line::from(Span::styled(format!("── {t}"), theme.h3))),
        Item::Info(m) => {
            for l in m.lines() {
                out.push(Line::from(Span::styled(l.to_string(), theme.dim)));
            }
        }
        Item::Result(r) => {
            let (mark, style) = if r.passed {
                ("✓", theme.correct)
            } else {
                ("✗", theme.wrong)
            };
            let mut spans = vec![Span::styled(format!("{mark} {}", r.name), style)];
            if !r.message.is_empty() {
                spans.push(Span::styled(format!("  {}", r.message), theme.text));
            }
            out.push(Line::from(spans));
        }
        Item::Plot { path, title } => out.push(Line::from(vec![
            Span::styled(format!("{title}: "), theme.text),
            Span::styled(path.clone(), theme.link),
        ])),
        Item::Run { run, env, epochs } => out.push(Line::from(Span::styled(
            format!("training {run} on {env}: {epochs} epochs"),
            theme.dim,
        ))),
    }
}

/// Everything the output pane shows, top to bottom, wrapped to the pane.
fn output_lines(x: &Exercises, ex: &Exercise, ctx: &Ctx<'_>) -> Vec<Line<'static>> {
    let lines = unwrapped_output(x, ex, ctx);
    if x.output_width == 0 {
        return lines;
    }
    widgets::wrap_lines(&lines, x.output_width)
}

fn unwrapped_output(x: &Exercises, ex: &Exercise, ctx: &Ctx<'_>) -> Vec<Line<'static>> {
    let theme = ctx.theme;
    let mut lines: Vec<Line<'static>> = Vec::new();
    if let Some((title, text)) = x.shown.get(ex.id) {
        lines.push(Line::from(Span::styled(title.clone(), theme.h2)));
        lines.extend(text.lines().map(super::ansi::parse_line));
        return plain_if(lines, theme.plain);
    }
    match ctx.lab.checks.get(ex.id) {
        None => {
            let rec = x.saved.record(ex.id);
            match &rec.last_message {
                Some(m) => {
                    let when = rec.last_checked.as_deref().unwrap_or("before");
                    lines.push(Line::from(Span::styled(
                        format!("Last check ({when}):"),
                        theme.strong,
                    )));
                    lines.push(Line::from(Span::styled(m.clone(), theme.text)));
                }
                None => lines.push(Line::from(Span::styled("Not checked yet.", theme.dim))),
            }
            lines.push(Line::from(Span::styled(
                "Edit the file (Enter), then press c to check it.",
                theme.dim,
            )));
        }
        Some(c) => {
            for item in &c.items {
                item_lines(item, theme, &mut lines);
            }
            for q in &c.questions {
                lines.push(Line::from(""));
                lines.push(Line::from(Span::styled(
                    format!("Question {}: {}", q.id + 1, q.question),
                    theme.quiz,
                )));
                for (i, choice) in q.choices.iter().enumerate() {
                    let mark = match &q.answer {
                        Some((Some(a), true, _)) if *a == i => "✓",
                        Some((Some(a), false, _)) if *a == i => "✗",
                        _ => " ",
                    };
                    lines.push(Line::from(format!("{mark} {}) {choice}", i + 1)));
                }
                match &q.answer {
                    Some((_, correct, msg)) => lines.push(Line::from(Span::styled(
                        msg.clone(),
                        if *correct {
                            theme.correct
                        } else {
                            theme.warning
                        },
                    ))),
                    None => lines.push(Line::from(Span::styled(
                        format!("Press 1 to {} to answer.", q.choices.len()),
                        theme.focus,
                    ))),
                }
            }
            if let Some((ok, msg)) = &c.verdict {
                lines.push(Line::from(""));
                let style = if *ok { theme.correct } else { theme.wrong };
                lines.push(Line::from(vec![
                    Span::styled(
                        format!(" {} ", super::check::verdict_word(*ok)),
                        style.add_modifier(Modifier::REVERSED),
                    ),
                    Span::styled(format!(" {}", super::check::verdict_text(msg)), theme.text),
                ]));
                lines.push(Line::from(Span::styled(
                    if *ok {
                        "s shows the worked solution."
                    } else {
                        "n gives a hint; Enter opens the file again."
                    },
                    theme.dim,
                )));
            } else {
                match &c.state {
                    CheckState::NotStarted(e) => {
                        lines.push(Line::from(Span::styled(e.clone(), theme.wrong)))
                    }
                    CheckState::Exited(code) => lines.push(Line::from(Span::styled(
                        match code {
                            Some(n) => {
                                format!("The check ended (exit code {n}) without a verdict.")
                            }
                            None => "The check was stopped.".to_string(),
                        },
                        theme.warning,
                    ))),
                    CheckState::Running => {}
                }
            }
        }
    }
    if let Some(h) = x.hints.get(ex.id) {
        lines.push(Line::from(""));
        for l in h.lines() {
            let style = if l.starts_with("Hint ") {
                theme.tip
            } else {
                theme.text
            };
            lines.push(Line::from(Span::styled(l.to_string(), style)));
        }
    }
    plain_if(lines, theme.plain)
}

/// Without colours (NO_COLOR), drop the colours that came with the programs' output.
fn plain_if(lines: Vec<Line<'static>>, plain: bool) -> Vec<Line<'static>> {
    if !plain {
        return lines;
    }
    lines
        .into_iter()
        .map(|l| {
            Line::from(
                l.spans
                    .into_iter()
                    .map(|s| {
                        let style = widgets::plain_style(s.style);
                        Span::styled(s.content, style)
                    })
                    .collect::<Vec<_>>(),
            )
        })
        .collect()
}

pub fn draw(x: &Exercises, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let (left, right) = split(area);
    let inner = left.width.saturating_sub(2) as usize;
    let all = grading::exercises();
    let mut lines: Vec<Line<'static>> = Vec::new();
    // The whole track in course order (the lesson of each is shown beside it, with its task).
    let marks: Vec<&str> = all.iter().map(|ex| status(x, ex, ctx).0).collect();
    let entries: Vec<String> = all
        .iter()
        .zip(&marks)
        .map(|(ex, mark)| entry_text(mark, ex))
        .collect();
    // Two rows stay for the count of passed exercises below the list.
    let height = left.height.saturating_sub(4) as usize;
    let indent = all
        .iter()
        .map(|ex| entry_text("✓", ex).width() - ex.title.width())
        .max()
        .unwrap_or(0);
    for (i, text) in list_rows(&entries, x.selected, indent, inner, height) {
        let mark = marks[i];
        let style = if i == x.selected {
            if x.pane == Pane::List {
                theme.selected
            } else {
                theme.strong
            }
        } else if mark == "✓" {
            theme.correct
        } else {
            theme.text
        };
        lines.push(Line::from(Span::styled(pad(&text, inner), style)));
    }
    let passed = all.iter().filter(|e| x.passed(e.id, ctx)).count();
    lines.push(Line::from(""));
    lines.push(Line::from(Span::styled(
        format!(" {passed} of {} passed", all.len()),
        theme.dim,
    )));
    frame.render_widget(
        Paragraph::new(lines).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(if x.pane == Pane::List {
                    theme.h2
                } else {
                    theme.rule
                })
                .title(Span::styled(" Exercises ", theme.h2)),
        ),
        left,
    );

    let Some(ex) = x.exercise() else {
        return;
    };
    draw_details(x, &ex, frame, right, ctx);
    if let Some(q) = &x.search {
        let line = Rect {
            y: area.bottom().saturating_sub(1),
            height: 1,
            ..area
        };
        frame.render_widget(ratatui::widgets::Clear, line);
        frame.render_widget(
            Paragraph::new(Line::from(vec![
                Span::styled(" /", theme.strong),
                Span::styled(q.clone(), theme.text),
                Span::styled("█", theme.dim),
                Span::styled("  Enter find · Esc cancel", theme.dim),
            ])),
            line,
        );
    }
    if x.confirm_long {
        widgets::confirm(
            frame,
            area,
            "Which setting for exercise 2.1?",
            &[
                "h: Spinning Up's: TRPO on Hopper-v5, 6 runs of 250 epochs (an hour or more)"
                    .to_string(),
                format!("a: the quick one: {QUICK_2_1_ENV}, 6 runs of 30 epochs (a few minutes)"),
                "any other key: cancel".to_string(),
            ],
            theme,
        );
    }
    if x.confirm_reset {
        let file = ex
            .grade
            .file()
            .map(|p| p.display().to_string())
            .unwrap_or_default();
        widgets::confirm(
            frame,
            area,
            "Reset the exercise?",
            &[
                format!("This puts {file} back to its starting version."),
                "Your version is kept in exercises/.backup/.".to_string(),
            ],
            theme,
        );
    }
}

fn draw_details(x: &Exercises, ex: &Exercise, frame: &mut Frame<'_>, right: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let (_, status) = status(x, ex, ctx);
    let status = format!("{status} · {}", crate::grade::lesson_title(ex.grade));
    let file_line = match grading::exercise_file(ex, &ctx.lab.workspace) {
        Some(path) => {
            let shown = ex
                .grade
                .file()
                .map_or_else(|| path.display().to_string(), |f| f.display().to_string());
            let (note, style) = if path.is_file() {
                ("  (Enter edits)", theme.dim)
            } else {
                ("  missing: r restores it", theme.warning)
            };
            Line::from(vec![
                Span::styled("File: ", theme.strong),
                Span::styled(shown, theme.code),
                Span::styled(note, style),
            ])
        }
        None => Line::from(Span::styled(
            "No code: c runs the experiment, then asks its questions.",
            theme.dim,
        )),
    };
    let head = vec![
        Line::from(vec![
            Span::styled(format!("Exercise {}: {}", ex.id, ex.title), theme.h1),
            Span::styled(format!("  {status}"), theme.dim),
        ]),
        Line::from(Span::styled(ex.task.to_string(), theme.text)),
    ];
    let head_rows = head_rows(right, &title_text(ex, &status), ex.task);
    let head_area = Rect {
        x: right.x + 1,
        width: right.width.saturating_sub(2),
        height: head_rows - 1,
        ..right
    };
    frame.render_widget(Paragraph::new(head).wrap(Wrap { trim: true }), head_area);
    frame.render_widget(
        Paragraph::new(file_line),
        Rect {
            y: right.y + head_rows - 1,
            height: 1,
            ..head_area
        },
    );

    let chart = has_chart(ex, ctx);
    let out_area = output_area(right, chart, head_rows);
    if let (true, Some(c)) = (chart, ctx.lab.checks.get(ex.id)) {
        let curves = c.curves();
        let chart_area = Rect {
            y: right.y + head_rows,
            height: out_area.y - right.y - head_rows,
            ..right
        };
        widgets::chart(
            frame,
            chart_area,
            &curves,
            &format!("Learning curve · {} epochs", c.epochs()),
            "",
            theme,
        );
    }
    let lines = output_lines(x, ex, ctx);
    let height = out_area.height.saturating_sub(2) as usize;
    let max = lines.len().saturating_sub(height);
    let first = x.scroll.unwrap_or(max).min(max);
    let title = match ctx.lab.checks.get(ex.id) {
        Some(c) if !x.shown.contains_key(ex.id) => format!(" Check: {} ", c.summary()),
        _ => " Output ".to_string(),
    };
    let title = truncate(&title, out_area.width.saturating_sub(4) as usize);
    let visible: Vec<Line<'static>> = lines.into_iter().skip(first).take(height).collect();
    frame.render_widget(
        Paragraph::new(visible).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(if x.pane == Pane::Output {
                    theme.h2
                } else {
                    theme.rule
                })
                .title(Span::styled(title, theme.h2)),
        ),
        out_area,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_rows_wrap_the_selected_entry_first_then_the_cheapest() {
        let entries: Vec<String> = [
            "   0.1 Discounted returns and reward-to-go",
            "   1.1 Short",
            "   3.2 GAE-lambda advantages and value targets",
            "   2.1 Value function fitting in TRPO",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let rows = list_rows(&entries, 0, 7, 28, 20);
        let text: Vec<&str> = rows.iter().map(|(_, r)| r.as_str()).collect();
        assert_eq!(
            text,
            [
                "   0.1 Discounted returns",
                "       and reward-to-go",
                "   1.1 Short",
                "   3.2 GAE-lambda advantages",
                "       and value targets",
                "   2.1 Value function",
                "       fitting in TRPO",
            ]
        );
        // One spare row: the selected entry (3.2) takes it, the others are cut.
        let rows = list_rows(&entries, 2, 7, 28, 5);
        let text: Vec<&str> = rows.iter().map(|(_, r)| r.as_str()).collect();
        assert_eq!(
            text,
            [
                "   0.1 Discounted returns a…",
                "   1.1 Short",
                "   3.2 GAE-lambda advantages",
                "       and value targets",
                "   2.1 Value function fitti…",
            ]
        );
    }
}
