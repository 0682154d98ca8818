//! The experiments screen, in three tabs:
//!
//! - **New**: a form for one launch of a reference algorithm ([`super::form`]). Launching plans
//!   the runs exactly as `spinup-tutor run` would and hands them to the [`Lab`], which trains
//!   them in background threads.
//! - **Runs**: the experiments of this session, each with a live chart of Performance against
//!   TotalEnvInteracts (one line per seed, with a min/max band), the latest epoch's diagnostics,
//!   an ETA, stop, and "save the plot as PNG".
//! - **Past runs**: every run found in the data directory, grouped by experiment name; select
//!   several to compare them in one chart ([`super::history`]).

use std::path::{Path, PathBuf};

use crossterm::event::{KeyCode, KeyEvent, KeyModifiers, MouseEvent, MouseEventKind};
use ratatui::layout::Rect;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Clear, Paragraph, Wrap};
use ratatui::Frame;

use super::form::{problem_for, quote_words, Form, Kind, Problem};
use super::history::{self, History};
use super::jobs::{format_duration, Experiment, GymStatus, Lab, RunState, RunStatus};
use super::theme::Theme;
use super::widgets::{self, pad, truncate};
use super::{Action, Ctx, ExpView};
use crate::lessons::{split_args, TryAction, TryIt};
use crate::run::PlannedRun;

pub const KEYS: &[(&str, &str)] = &[
    ("Tab  Shift-Tab  1 2 3", "tabs: New, Runs, Past runs"),
    (
        "↑ ↓  j k  wheel",
        "move between fields, experiments or past runs",
    ),
    ("/", "find a field, an experiment or a past run by name"),
    ("q  Esc", "back (runs go on in the background)"),
    ("New tab", ""),
    (
        "← →  h l",
        "change a choice (algorithm, environment, activation, yes/no)",
    ),
    (
        "Enter",
        "edit a field: Enter keeps it, Esc undoes, Ctrl-U clears",
    ),
    ("Delete", "put the field back to its default"),
    ("r", "launch (or Enter on the Start button)"),
    ("Runs tab", ""),
    ("← →  h l", "diagnostics of the previous / next seed"),
    (
        "s",
        "stop after the current epoch (finished epochs are kept)",
    ),
    ("p", "save the chart as a PNG next to the runs"),
    ("d", "all diagnostics over the pane / back to the chart"),
    ("Past runs tab", ""),
    (
        "Space",
        "select a run, or on a name all its seeds, to compare",
    ),
    ("Enter", "chart over the whole pane / back to the list"),
    (
        "c  r  p",
        "clear the selection / look again / save the comparison PNG",
    ),
    (
        "R",
        "resume the run under the cursor if it was interrupted (from its last checkpoint)",
    ),
    ("u", "why some runs could not be read (any key closes it)"),
];

/// From this width on the New tab shows its information beside the form, not below it.
const WIDE: u16 = 110;
/// The least rows of the information box below the form: its top border and 5 lines.
const INFO_MIN_HEIGHT: u16 = 6;

const FOOTER_NEW: &[(&str, &str)] = &[
    ("↑↓", "field"),
    ("←→", "choose"),
    ("Enter", "edit"),
    ("r", "launch"),
    ("Tab", "runs"),
    ("q", "back"),
];

const FOOTER_RUNS: &[(&str, &str)] = &[
    ("↑↓", "experiment"),
    ("←→", "seed"),
    ("s", "stop"),
    ("p", "save PNG"),
    ("d", "table"),
    ("Tab", "past"),
    ("q", "back"),
];

const FOOTER_PAST: &[(&str, &str)] = &[
    ("↑↓", "move"),
    ("Space", "select"),
    ("Enter", "zoom"),
    ("R", "resume"),
    ("p", "save PNG"),
    ("q", "back"),
];

// ---------------------------------------------------------------------------------------------
// State
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tab {
    New,
    Runs,
    Past,
}

impl Tab {
    const ALL: [Tab; 3] = [Tab::New, Tab::Runs, Tab::Past];

    fn index(self) -> usize {
        Tab::ALL.iter().position(|t| *t == self).unwrap_or(0)
    }
}

/// A launch waiting for "yes, overwrite those folders".
#[derive(Debug, Clone)]
pub struct Pending {
    pub runs: Vec<PlannedRun>,
    pub parallel: usize,
    pub command: String,
    pub existing: Vec<PathBuf>,
}

/// Experiments screen state.
pub struct Experiments {
    pub tab: Tab,
    pub form: Form,
    /// Validation of the form as it stands: the plan's summary, or everything that is wrong.
    pub check: Result<String, Vec<Problem>>,
    /// The experiment shown in the Runs tab (index into the lab).
    pub selected: usize,
    /// The run whose diagnostics are shown (`None`: the one that logged last).
    pub seed_view: Option<usize>,
    /// Diagnostics over the whole pane instead of below the chart.
    pub full_table: bool,
    pub history: History,
    /// Past runs: chart over the whole pane.
    pub zoom: bool,
    /// Past runs: the box with the reasons some runs could not be read is open.
    pub problems_open: bool,
    /// The `/` prompt, while typing.
    pub search: Option<String>,
    pub confirm: Option<Pending>,
    envs: Vec<String>,
    gym_seen: bool,
    form_height: usize,
    /// Rows of the information box below the form (narrow screens; set by `layout`).
    info_height: u16,
    past_height: usize,
}

/// The environment ids to offer: the native ones, then Gymnasium's when it works.
pub fn env_choices(gym: &GymStatus) -> Vec<String> {
    let mut envs: Vec<String> = crate::env::native::NATIVE_IDS
        .iter()
        .map(|s| s.to_string())
        .collect();
    if let GymStatus::Available(ids) = gym {
        envs.extend(ids.iter().cloned());
    }
    envs
}

impl Experiments {
    /// A new screen; starts finding out (in the background) whether Gymnasium works.
    pub fn new(lab: &mut Lab) -> Experiments {
        lab.ask_gym();
        let gym = lab.gym();
        let envs = env_choices(&gym);
        let form = Form::new("ppo", &envs);
        let mut e = Experiments {
            tab: Tab::New,
            form,
            check: Err(Vec::new()),
            selected: 0,
            seed_view: None,
            full_table: false,
            history: History::default(),
            zoom: false,
            problems_open: false,
            search: None,
            confirm: None,
            envs,
            gym_seen: gym != GymStatus::Unknown,
            form_height: 10,
            info_height: INFO_MIN_HEIGHT,
            past_height: 10,
        };
        e.validate(&lab.data_dir);
        e
    }

    /// Back on screen after being left: the form as the learner left it, checked again
    /// (runs may have been written into its folders meanwhile).
    pub fn reopen(&mut self, lab: &Lab) {
        self.form.editing = None;
        self.confirm = None;
        self.validate(&lab.data_dir);
    }

    pub fn takes_text(&self) -> bool {
        self.form.editing.is_some() || self.search.is_some()
    }

    pub fn footer(&self) -> &'static [(&'static str, &'static str)] {
        match self.tab {
            Tab::New => FOOTER_NEW,
            Tab::Runs => FOOTER_RUNS,
            Tab::Past => FOOTER_PAST,
        }
    }

    /// Switch to what `view` asks for.
    pub fn show(&mut self, view: ExpView, ctx: &mut Ctx<'_>) {
        match view {
            ExpView::Auto => {
                if ctx.lab.experiments.is_empty() {
                    self.tab = Tab::New;
                } else {
                    self.tab = Tab::Runs;
                    self.selected = ctx.lab.experiments.len() - 1;
                }
            }
            ExpView::New(algo) => {
                if let Some(a) = algo {
                    self.form = Form::new(&a, &self.envs);
                    self.validate(&ctx.lab.data_dir);
                }
                self.tab = Tab::New;
            }
            ExpView::Show(i) => {
                self.tab = Tab::Runs;
                self.selected = i.min(ctx.lab.experiments.len().saturating_sub(1));
                self.seed_view = None;
            }
            ExpView::Past => {
                self.tab = Tab::Past;
                self.history.scan(&ctx.lab.data_dir);
            }
        }
    }

    fn set_tab(&mut self, tab: Tab, ctx: &mut Ctx<'_>) {
        self.tab = tab;
        self.zoom = false;
        if tab == Tab::Past {
            self.history.scan(&ctx.lab.data_dir);
            ctx.lab.data_changed = false;
        }
    }

    pub fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        // Gymnasium's ids join the environment list once the background probe has answered.
        if !self.gym_seen {
            let gym = ctx.lab.gym();
            if gym != GymStatus::Unknown {
                self.gym_seen = true;
                self.envs = env_choices(&gym);
                self.form.set_envs(&self.envs);
            }
        }
        if ctx.lab.data_changed && self.tab == Tab::Past {
            self.history.scan(&ctx.lab.data_dir);
            ctx.lab.data_changed = false;
        }
        let n = ctx.lab.experiments.len();
        self.selected = self.selected.min(n.saturating_sub(1));
        // Body rows: tab bar, form, and the information below it (narrow screens): at least
        // 5 lines, more when there are errors to list, at most half the body.
        let info_h = if area.width >= WIDE {
            0
        } else {
            let body_h = area.height.saturating_sub(1);
            let lines = info_lines(self, ctx.lab.gym(), &ctx.lab.data_dir, ctx.theme);
            let wrapped = widgets::wrap_lines(&lines, area.width as usize).len() as u16;
            (wrapped + 1).clamp(INFO_MIN_HEIGHT, (body_h / 2).max(INFO_MIN_HEIGHT))
        };
        self.info_height = info_h;
        self.form_height = area.height.saturating_sub(3 + info_h) as usize;
        let rows = self.form.fields.len() + 1;
        let focus = self.form.focus;
        if focus < self.form.scroll {
            self.form.scroll = focus;
        }
        if self.form_height > 0 && focus >= self.form.scroll + self.form_height {
            self.form.scroll = focus + 1 - self.form_height;
        }
        self.form.scroll = self
            .form
            .scroll
            .min(rows.saturating_sub(self.form_height.max(1)));
        self.past_height = area.height.saturating_sub(4) as usize;
        let cursor = self.history.cursor;
        if cursor < self.history.scroll {
            self.history.scroll = cursor;
        }
        if self.past_height > 0 && cursor >= self.history.scroll + self.past_height {
            self.history.scroll = cursor + 1 - self.past_height;
        }
    }

    /// Check the form as `spinup-tutor run` would. Gymnasium environments are only checked on
    /// launch (making one starts Python).
    fn validate(&mut self, data_dir: &Path) {
        let env = self.form.get("env").unwrap_or("").trim().to_string();
        if !crate::env::native::is_native(&env) {
            self.check = self.form.words(data_dir).map(|_| {
                format!("{env} is checked when you launch (it is made by Gymnasium in Python)")
            });
            return;
        }
        self.check = self
            .form
            .plan(data_dir)
            .map(|(runs, _)| plan_summary(&runs));
    }

    /// Plan the form's runs and launch them, or ask first if they would replace old runs.
    fn launch(&mut self, ctx: &mut Ctx<'_>) -> Action {
        let data_dir = ctx.lab.data_dir.clone();
        let (runs, parallel) = match self.form.plan(&data_dir) {
            Ok(p) => p,
            Err(problems) => {
                let msg = format!("Cannot launch: {}", problems_summary(&problems));
                self.check = Err(problems);
                return Action::Status(msg);
            }
        };
        // The plan succeeded, so the command can be written.
        let command = self.form.command_line(&data_dir).unwrap_or_default();
        let existing: Vec<PathBuf> = runs
            .iter()
            .map(|r| r.output_dir.clone())
            .filter(|d| crate::run::holds_run(d))
            .collect();
        let pending = Pending {
            runs,
            parallel,
            command,
            existing,
        };
        if pending.existing.is_empty() {
            self.start(pending, ctx)
        } else {
            self.confirm = Some(pending);
            Action::None
        }
    }

    fn start(&mut self, p: Pending, ctx: &mut Ctx<'_>) -> Action {
        // Replacing: the old runs' files go first, so no old model is left beside the new run.
        for d in &p.existing {
            if let Err(e) = crate::run::clear_run_dir(d) {
                return Action::Status(format!("Cannot replace the old run: {e:#}"));
            }
        }
        let n = p.runs.len();
        let title = experiment_title(&p.runs, self.form.get("exp_name"));
        let mut exp = Experiment::new(
            title,
            vec![p.command],
            p.runs.into_iter().map(RunState::from_planned).collect(),
        );
        exp.parallel = p.parallel;
        self.selected = ctx.lab.launch(exp);
        self.seed_view = None;
        self.tab = Tab::Runs;
        Action::Status(format!(
            "Started {n} run{}: the chart fills in after each epoch; keep reading meanwhile",
            if n == 1 { "" } else { "s" }
        ))
    }

    /// Select an exercise-independent search hit.
    fn find(&mut self, query: &str, ctx: &Ctx<'_>) -> Action {
        let q = query.to_lowercase();
        if q.is_empty() {
            return Action::None;
        }
        let found = match self.tab {
            Tab::New => self
                .form
                .fields
                .iter()
                .position(|f| {
                    f.key.to_lowercase().contains(&q) || f.label.to_lowercase().contains(&q)
                })
                .map(|i| self.form.focus = i),
            Tab::Runs => ctx
                .lab
                .experiments
                .iter()
                .position(|e| e.title.to_lowercase().contains(&q))
                .map(|i| self.selected = i),
            Tab::Past => {
                let h = &self.history;
                h.rows()
                    .iter()
                    .position(|r| match r {
                        history::Row::Group(g) => g.to_lowercase().contains(&q),
                        history::Row::Run(i) => h.runs[*i]
                            .dir
                            .display()
                            .to_string()
                            .to_lowercase()
                            .contains(&q),
                    })
                    .map(|i| self.history.cursor = i)
            }
        };
        match found {
            Some(()) => Action::None,
            None => Action::Status(format!("Nothing matches “{query}”")),
        }
    }
}

/// "2 runs → data/cmd_ppo/cmd_ppo_s0, data/cmd_ppo/cmd_ppo_s10".
fn plan_summary(runs: &[PlannedRun]) -> String {
    let dirs: Vec<String> = runs
        .iter()
        .map(|r| r.output_dir.display().to_string())
        .collect();
    let n = runs.len();
    format!(
        "ready: {n} run{} → {}",
        if n == 1 { "" } else { "s" },
        dirs.join(", ")
    )
}

fn first_line(s: &str) -> &str {
    s.lines().next().unwrap_or(s)
}

/// A problem as short as a field's row can show it: the first line, without the algorithm's
/// name in front ("ppo: ") and the pointer to `--help` at the end (the Errors block has both).
fn row_note(message: &str) -> &str {
    let mut s = first_line(message);
    if let Some((head, rest)) = s.split_once(": ") {
        if !head.is_empty() && head.chars().all(|c| c.is_ascii_lowercase() || c == '_') {
            s = rest;
        }
    }
    match s.find(" See `") {
        Some(i) => s[..i].trim_end_matches('.'),
        None => s,
    }
}

/// The first problem, and how many more there are: for the footer.
fn problems_summary(problems: &[Problem]) -> String {
    let Some(first) = problems.first() else {
        return "the form has a problem".to_string();
    };
    let more = match problems.len() - 1 {
        0 => String::new(),
        n => format!(" (and {n} more under Errors)"),
    };
    format!("{}{more}", first_line(&first.message))
}

/// "cmd_ppo · ppo on CartPole-v1".
fn experiment_title(runs: &[PlannedRun], exp_name: Option<&str>) -> String {
    let Some(first) = runs.first() else {
        return "experiment".to_string();
    };
    let one_name = runs.iter().all(|r| r.exp_name == first.exp_name);
    let name = if one_name {
        first.exp_name.clone()
    } else {
        exp_name.unwrap_or(&first.exp_name).to_string()
    };
    format!("{name} · {} on {}", first.algo, first.env_name)
}

/// Plan a "try it" demo as an experiment: each `[[run]]` is planned like the command line it
/// stands for. Runs that would share an output folder (same algorithm, settings differing
/// only in flags that do not enter the name) get an experiment name of their own.
pub fn tryit_experiment(t: &TryIt, data_dir: &Path) -> Result<Experiment, String> {
    let TryAction::Runs(try_runs) = &t.action else {
        return Err("this demo opens an exercise, not runs".to_string());
    };
    let base_words = |r: &crate::lessons::TryRun| -> Result<Vec<String>, String> {
        let mut w = vec![r.algo.clone(), "--env".to_string(), r.env.clone()];
        w.extend(split_args(&r.args)?);
        if data_dir != Path::new("data") {
            w.push("--data_dir".to_string());
            w.push(data_dir.display().to_string());
        }
        Ok(w)
    };
    let plan_words = |w: &[String]| -> Result<Vec<PlannedRun>, String> {
        let cmd = crate::run::parse_run_args(w).map_err(|e| e.to_string())?;
        crate::run::plan(&cmd).map_err(|e| e.to_string())
    };
    let mut words: Vec<Vec<String>> = try_runs.iter().map(base_words).collect::<Result<_, _>>()?;
    let mut planned: Vec<Vec<PlannedRun>> = words
        .iter()
        .map(|w| plan_words(w))
        .collect::<Result<_, _>>()?;
    let clashes = |planned: &[Vec<PlannedRun>]| -> Vec<usize> {
        (0..planned.len())
            .filter(|&i| {
                planned[i].iter().any(|r| {
                    planned
                        .iter()
                        .enumerate()
                        .any(|(j, o)| j != i && o.iter().any(|x| x.output_dir == r.output_dir))
                })
            })
            .collect()
    };
    let clashing = clashes(&planned);
    for &i in &clashing {
        if words[i].iter().any(|w| w == "--exp_name") {
            continue;
        }
        let name = distinct_name(&try_runs[i], i);
        words[i].push("--exp_name".to_string());
        words[i].push(name);
        planned[i] = plan_words(&words[i])?;
    }
    if !clashes(&planned).is_empty() {
        return Err("two runs of this demo would write to the same folder".to_string());
    }
    let commands = words
        .iter()
        .map(|w| format!("spinup-tutor run {}", quote_words(w)))
        .collect();
    let runs: Vec<RunState> = planned
        .into_iter()
        .flatten()
        .map(RunState::from_planned)
        .collect();
    let mut exp = Experiment::new(t.title.clone(), commands, runs);
    // Two cores: compare two settings side by side rather than one after the other.
    exp.parallel = try_runs.len().clamp(1, 2);
    Ok(exp)
}

/// `cmd_ppo_target_kl0-01`: the algorithm and the flags that set this run apart.
fn distinct_name(r: &crate::lessons::TryRun, i: usize) -> String {
    let mut name = format!("cmd_{}", r.algo);
    let words = split_args(&r.args).unwrap_or_default();
    let mut flag: Option<String> = None;
    let mut added = false;
    for w in words {
        if let Some(f) = w.strip_prefix("--") {
            flag = Some(f.split('[').next().unwrap_or(f).to_string());
            continue;
        }
        let Some(f) = flag.as_deref() else { continue };
        if matches!(
            f,
            "seed" | "epochs" | "steps_per_epoch" | "data_dir" | "exp_name"
        ) {
            continue;
        }
        name.push('_');
        name.push_str(&crate::run::grid::valid_str(f));
        name.push_str(&crate::run::grid::valid_str(&w));
        added = true;
    }
    if !added {
        name.push_str(&format!("_{}", i + 1));
    }
    name
}

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

pub fn handle_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    if let Some(p) = e.confirm.take() {
        return match key.code {
            KeyCode::Char('y') | KeyCode::Char('Y') => e.start(p, ctx),
            _ => Action::Status("Not launched; turn on “Date in folder names” to keep both".into()),
        };
    }
    if e.problems_open {
        // Any key closes the box.
        e.problems_open = false;
        return Action::None;
    }
    if let Some(q) = e.search.as_mut() {
        match key.code {
            KeyCode::Esc => e.search = None,
            KeyCode::Enter => {
                let q = q.clone();
                e.search = None;
                return e.find(&q, ctx);
            }
            KeyCode::Backspace => {
                q.pop();
            }
            KeyCode::Char(c) if !ctrl => q.push(c),
            _ => {}
        }
        return Action::None;
    }
    if e.form.editing.is_some() {
        return edit_key(e, key, ctx);
    }
    match key.code {
        KeyCode::Tab => {
            let next = Tab::ALL[(e.tab.index() + 1) % 3];
            e.set_tab(next, ctx);
            return Action::None;
        }
        KeyCode::BackTab => {
            let prev = Tab::ALL[(e.tab.index() + 2) % 3];
            e.set_tab(prev, ctx);
            return Action::None;
        }
        KeyCode::Char('1') => {
            e.set_tab(Tab::New, ctx);
            return Action::None;
        }
        KeyCode::Char('2') => {
            e.set_tab(Tab::Runs, ctx);
            return Action::None;
        }
        KeyCode::Char('3') => {
            e.set_tab(Tab::Past, ctx);
            return Action::None;
        }
        KeyCode::Char('/') => {
            e.search = Some(String::new());
            return Action::None;
        }
        KeyCode::Char('q') | KeyCode::Esc => return Action::Back,
        _ => {}
    }
    match e.tab {
        Tab::New => new_key(e, key, ctx),
        Tab::Runs => runs_key(e, key, ctx),
        Tab::Past => past_key(e, key, ctx),
    }
}

fn new_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let n = e.form.fields.len();
    let on_start = e.form.focus >= n;
    match key.code {
        KeyCode::Down | KeyCode::Char('j') => e.form.focus = (e.form.focus + 1).min(n),
        KeyCode::Up | KeyCode::Char('k') => e.form.focus = e.form.focus.saturating_sub(1),
        KeyCode::PageDown => e.form.focus = (e.form.focus + e.form_height.max(1)).min(n),
        KeyCode::PageUp => e.form.focus = e.form.focus.saturating_sub(e.form_height.max(1)),
        KeyCode::Home | KeyCode::Char('g') => e.form.focus = 0,
        KeyCode::End | KeyCode::Char('G') => e.form.focus = n,
        KeyCode::Left | KeyCode::Right | KeyCode::Char('h') | KeyCode::Char('l') if !on_start => {
            let forward = matches!(key.code, KeyCode::Right | KeyCode::Char('l'));
            let envs = e.envs.clone();
            let f = &mut e.form.fields[e.form.focus];
            if f.key == "algo" {
                f.cycle(forward);
                let algo = f.value.clone();
                e.form.set_algo(&algo, &envs);
            } else {
                f.cycle(forward);
            }
            e.validate(&ctx.lab.data_dir);
        }
        KeyCode::Delete if !on_start => {
            let f = &mut e.form.fields[e.form.focus];
            f.value = f.default.clone();
            e.validate(&ctx.lab.data_dir);
        }
        KeyCode::Enter if on_start => return e.launch(ctx),
        KeyCode::Enter => {
            let f = &mut e.form.fields[e.form.focus];
            if f.is_text() {
                e.form.editing = Some(f.value.clone());
            } else {
                f.cycle(true);
                if f.key == "algo" {
                    let (algo, envs) = (f.value.clone(), e.envs.clone());
                    e.form.set_algo(&algo, &envs);
                }
                e.validate(&ctx.lab.data_dir);
            }
        }
        KeyCode::Char('r') => return e.launch(ctx),
        _ => {}
    }
    Action::None
}

/// Keys while a field is typed into.
fn edit_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let ctrl = key.modifiers.contains(KeyModifiers::CONTROL);
    let Some(f) = e.form.fields.get_mut(e.form.focus) else {
        e.form.editing = None;
        return Action::None;
    };
    match key.code {
        KeyCode::Esc => {
            if let Some(old) = e.form.editing.take() {
                f.value = old;
            }
        }
        KeyCode::Enter | KeyCode::Tab | KeyCode::Down | KeyCode::Up => {
            e.form.editing = None;
            match key.code {
                KeyCode::Down | KeyCode::Tab => {
                    e.form.focus = (e.form.focus + 1).min(e.form.fields.len())
                }
                KeyCode::Up => e.form.focus = e.form.focus.saturating_sub(1),
                _ => {}
            }
            e.validate(&ctx.lab.data_dir);
            if let Err(problems) = &e.check {
                if !problems.is_empty() {
                    return Action::Status(problems_summary(problems));
                }
            }
        }
        KeyCode::Backspace => {
            f.value.pop();
        }
        KeyCode::Char('u') if ctrl => f.value.clear(),
        KeyCode::Char(c) if !ctrl => f.value.push(c),
        _ => {}
    }
    Action::None
}

fn runs_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let n = ctx.lab.experiments.len();
    if n == 0 {
        return match key.code {
            KeyCode::Enter => {
                e.tab = Tab::New;
                Action::None
            }
            _ => Action::None,
        };
    }
    let i = e.selected.min(n - 1);
    let runs = ctx.lab.experiments[i].runs.len();
    match key.code {
        KeyCode::Down | KeyCode::Char('j') => {
            e.selected = (i + 1).min(n - 1);
            e.seed_view = None;
        }
        KeyCode::Up | KeyCode::Char('k') => {
            e.selected = i.saturating_sub(1);
            e.seed_view = None;
        }
        KeyCode::Right | KeyCode::Char('l') | KeyCode::Left | KeyCode::Char('h') if runs > 0 => {
            let cur = e
                .seed_view
                .or_else(|| ctx.lab.experiments[i].latest_run())
                .unwrap_or(0);
            let forward = matches!(key.code, KeyCode::Right | KeyCode::Char('l'));
            e.seed_view = Some(if forward {
                (cur + 1) % runs
            } else {
                (cur + runs - 1) % runs
            });
        }
        KeyCode::Char('d') => e.full_table = !e.full_table,
        KeyCode::Char('s') => {
            if !ctx.lab.experiments[i].is_active() {
                return Action::Status("This experiment has already finished".to_string());
            }
            ctx.lab.stop(i, None);
            return Action::Status(
                "Stopping after the current epoch; the finished epochs are kept".to_string(),
            );
        }
        KeyCode::Char('p') => return save_plot(&ctx.lab.experiments[i]),
        _ => {}
    }
    Action::None
}

/// Write the experiment's chart as a PNG next to its runs.
fn save_plot(exp: &Experiment) -> Action {
    let Some(path) = exp.plot_path() else {
        return Action::Status("This experiment has no runs".to_string());
    };
    if exp.curves().is_empty() {
        return Action::Status("Nothing to plot yet: wait for the first epoch".to_string());
    }
    match crate::plot::write_figure(&path, &exp.figure()) {
        Ok(()) => Action::Status(format!("Saved {}", path.display())),
        Err(err) => Action::Status(format!("Could not save the plot: {err:#}")),
    }
}

fn past_key(e: &mut Experiments, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
    let page = e.past_height.max(1) as isize;
    match key.code {
        KeyCode::Down | KeyCode::Char('j') => e.history.move_by(1),
        KeyCode::Up | KeyCode::Char('k') => e.history.move_by(-1),
        KeyCode::PageDown => e.history.move_by(page),
        KeyCode::PageUp => e.history.move_by(-page),
        KeyCode::Home | KeyCode::Char('g') => e.history.move_by(-100_000),
        KeyCode::End | KeyCode::Char('G') => e.history.move_by(100_000),
        KeyCode::Char(' ') => e.history.toggle(),
        KeyCode::Enter => e.zoom = !e.zoom,
        KeyCode::Char('c') => e.history.selected.clear(),
        KeyCode::Char('r') => {
            e.history.scan(&ctx.lab.data_dir);
            return Action::Status(format!(
                "{} runs found in {}",
                e.history.runs.len(),
                ctx.lab.data_dir.display()
            ));
        }
        KeyCode::Char('p') => return save_comparison(&e.history, &ctx.lab.data_dir),
        KeyCode::Char('R') => return resume_past(e, ctx),
        KeyCode::Char('u') => {
            if e.history.problems.is_empty() {
                return Action::Status("Every run here could be read".to_string());
            }
            e.problems_open = true;
        }
        _ => {}
    }
    Action::None
}

/// The Resume action: continue the interrupted run under the cursor from its checkpoint, as
/// `spinup-tutor run ... --resume DIR` would, and show it in the Runs tab.
fn resume_past(e: &mut Experiments, ctx: &mut Ctx<'_>) -> Action {
    let Some(history::Row::Run(i)) = e.history.rows().get(e.history.cursor).cloned() else {
        return Action::Status("Put the cursor on a run (not a group) to resume it".to_string());
    };
    let past = e.history.runs[i].clone();
    let busy = ctx
        .lab
        .experiments
        .iter()
        .flat_map(|x| &x.runs)
        .any(|r| r.is_active() && r.output_dir == past.dir);
    if busy {
        return Action::Status(format!("{} is running already", past.exp_name));
    }
    let info = match crate::run::resume_info(&past.dir) {
        Ok(info) => info,
        Err(err) => {
            return Action::Status(format!(
                "Cannot resume: {}",
                first_line(&format!("{err:#}"))
            ))
        }
    };
    if info.finished() {
        return Action::Status(format!(
            "{} finished all its {} epochs: nothing to resume",
            info.exp_name, info.epochs
        ));
    }
    // The chart keeps the epochs already done.
    let p = &past.progress;
    let rows: Vec<super::jobs::Row> = p
        .rows
        .iter()
        .take(info.epochs_done)
        .map(|r| p.columns.iter().cloned().zip(r.iter().copied()).collect())
        .collect();
    let command = format!(
        "spinup-tutor run {} --resume {}",
        info.algo,
        quote_words(&[past.dir.display().to_string()])
    );
    let status = format!(
        "Resuming {} at epoch {} of {}",
        info.exp_name,
        info.epochs_done + 1,
        info.epochs
    );
    let title = format!("{} (resumed)", info.exp_name);
    let exp = Experiment::new(title, vec![command], vec![RunState::resuming(info, rows)]);
    e.selected = ctx.lab.launch(exp);
    e.seed_view = None;
    e.tab = Tab::Runs;
    Action::Status(status)
}

/// Write the comparison chart into the data directory.
fn save_comparison(h: &History, data_dir: &Path) -> Action {
    let fig = match h.figure() {
        Ok(f) => f,
        Err(e) => return Action::Status(e),
    };
    let names: Vec<String> = fig
        .curves
        .iter()
        .map(|c| crate::run::grid::valid_str(&c.label))
        .collect();
    let stem: String = truncate(&names.join("_vs_"), 80)
        .trim_end_matches('…')
        .to_string();
    let path = data_dir.join(format!("compare_{stem}.png"));
    match crate::plot::write_figure(&path, &fig) {
        Ok(()) => Action::Status(format!("Saved {}", path.display())),
        Err(err) => Action::Status(format!("Could not save the plot: {err:#}")),
    }
}

pub fn handle_mouse(e: &mut Experiments, m: MouseEvent, ctx: &mut Ctx<'_>) -> Action {
    let delta = match m.kind {
        MouseEventKind::ScrollDown => 1,
        MouseEventKind::ScrollUp => -1,
        _ => return Action::None,
    };
    match e.tab {
        Tab::New if e.form.editing.is_none() => {
            let n = e.form.fields.len() as isize;
            e.form.focus = (e.form.focus as isize + delta).clamp(0, n) as usize;
        }
        Tab::Runs => {
            let n = ctx.lab.experiments.len() as isize;
            e.selected = (e.selected as isize + delta).clamp(0, (n - 1).max(0)) as usize;
            e.seed_view = None;
        }
        Tab::Past => e.history.move_by(delta),
        _ => {}
    }
    Action::None
}

// ---------------------------------------------------------------------------------------------
// Drawing
// ---------------------------------------------------------------------------------------------

pub fn draw(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let running = ctx.lab.active_runs();
    let runs_name = if running > 0 {
        format!("2 Runs ({running} going)")
    } else {
        format!("2 Runs ({})", ctx.lab.experiments.len())
    };
    let names = vec![
        "1 New experiment".to_string(),
        runs_name,
        "3 Past runs".to_string(),
    ];
    frame.render_widget(
        Paragraph::new(widgets::tab_bar(&names, e.tab.index(), theme)),
        Rect { height: 1, ..area },
    );
    let body = Rect {
        y: area.y + 1,
        height: area.height.saturating_sub(1),
        ..area
    };
    match e.tab {
        Tab::New => draw_new(e, frame, body, ctx),
        Tab::Runs => draw_runs(e, frame, body, ctx),
        Tab::Past => draw_past(e, frame, body, ctx),
    }
    if let Some(q) = &e.search {
        let line = Rect {
            y: area.bottom().saturating_sub(1),
            height: 1,
            ..area
        };
        frame.render_widget(Clear, line);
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
    if let Some(p) = &e.confirm {
        let mut lines = vec![format!(
            "{} of these runs already exist{} and would be replaced:",
            p.existing.len(),
            if p.existing.len() == 1 { "s" } else { "" }
        )];
        for d in p.existing.iter().take(4) {
            lines.push(format!("  {}", d.display()));
        }
        if p.existing.len() > 4 {
            lines.push(format!("  … and {} more", p.existing.len() - 4));
        }
        lines.push("Launch anyway? (“Date in folder names” keeps old runs instead.)".to_string());
        widgets::confirm(frame, area, "Replace old runs?", &lines, theme);
    }
    if e.problems_open && e.tab == Tab::Past {
        let mut lines: Vec<String> = e
            .history
            .problems
            .iter()
            .map(|p| format!("• {p}"))
            .collect();
        lines.push(String::new());
        lines.push("Any key closes this.".to_string());
        widgets::message_box(frame, area, "Runs that could not be read", &lines, theme);
    }
}

fn draw_new(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let wide = area.width >= WIDE;
    let (form_area, info_area) = if wide {
        let w = area.width * 11 / 20;
        (
            Rect { width: w, ..area },
            Rect {
                x: area.x + w,
                width: area.width - w,
                ..area
            },
        )
    } else {
        let info_h = e.info_height.min(area.height / 2);
        (
            Rect {
                height: area.height - info_h,
                ..area
            },
            Rect {
                y: area.y + area.height - info_h,
                height: info_h,
                ..area
            },
        )
    };
    let inner_w = form_area.width.saturating_sub(2) as usize;
    let label_w = 22.min(inner_w / 2);
    let mut lines: Vec<Line<'static>> = Vec::new();
    let problems: &[Problem] = e.check.as_ref().err().map_or(&[], Vec::as_slice);
    let total = e.form.fields.len() + 1;
    for i in (e.form.scroll..total).take(e.form_height) {
        let focused = i == e.form.focus;
        if i == e.form.fields.len() {
            let style = if focused { theme.focus } else { theme.strong };
            lines.push(Line::from(vec![
                Span::raw(" ".repeat(label_w + 1)),
                Span::styled(" ▶ Start (r) ", style),
            ]));
            continue;
        }
        let f = &e.form.fields[i];
        let editing = focused && e.form.editing.is_some();
        let mut value = f.value.clone();
        if matches!(f.kind, Kind::Choice { .. } | Kind::Toggle) && !editing {
            value = format!("‹ {value} ›");
        }
        if editing {
            value.push('█');
        }
        let value_w = inner_w.saturating_sub(label_w + 2);
        // A field with a problem says so on its row (in full under Errors).
        let (note, note_style) = match problem_for(problems, &f.key) {
            Some(p) if !editing => (format!("  ✗ {}", row_note(&p.message)), theme.wrong),
            _ if f.is_default() || editing => (String::new(), theme.dim),
            _ => (format!("  (default {})", f.default), theme.dim),
        };
        let value_text = truncate(&value, value_w);
        let room = value_w.saturating_sub(value_text.chars().count());
        let note = truncate(&note, room);
        let label_style = if focused {
            theme.selected
        } else {
            theme.strong
        };
        let value_style = if editing {
            theme.focus
        } else if focused {
            theme.selected
        } else if f.is_default() {
            theme.text
        } else {
            theme.code
        };
        lines.push(Line::from(vec![
            Span::styled(format!(" {}", pad(&f.label, label_w)), label_style),
            Span::styled(" ", label_style),
            Span::styled(value_text, value_style),
            Span::styled(note, note_style),
        ]));
    }
    let algo = e.form.algo();
    frame.render_widget(
        Paragraph::new(lines).block(
            Block::default()
                .borders(Borders::ALL)
                .border_style(theme.rule)
                .title(Span::styled(format!(" New experiment: {algo} "), theme.h2)),
        ),
        form_area,
    );

    let info = info_lines(e, ctx.lab.gym(), &ctx.lab.data_dir, theme);
    let block = if wide {
        Block::default()
            .borders(Borders::ALL)
            .border_style(theme.rule)
            .title(Span::styled(" About ", theme.h2))
    } else {
        Block::default()
            .borders(Borders::TOP)
            .border_style(theme.rule)
    };
    let inner = block.inner(info_area);
    // Wrapped here, as `layout` counted them; what does not fit says so in its last row.
    let mut info = widgets::wrap_lines(&info, inner.width as usize);
    let rows = inner.height as usize;
    if info.len() > rows && rows > 0 {
        let hidden = info.len() - (rows - 1);
        info.truncate(rows - 1);
        info.push(Line::from(Span::styled(
            format!("… {hidden} more lines: each field marked ✗ shows its own problem"),
            theme.dim,
        )));
    }
    frame.render_widget(Paragraph::new(info).block(block), info_area);
}

/// The information box of the New tab: what the focused field means, the command the form
/// stands for (or that it cannot be written yet), and whether it would run: the plan, or
/// every problem under "Errors:".
fn info_lines(
    e: &Experiments,
    gym: GymStatus,
    data_dir: &Path,
    theme: &Theme,
) -> Vec<Line<'static>> {
    let mut info: Vec<Line<'static>> = Vec::new();
    if let Some(f) = e.form.fields.get(e.form.focus) {
        let mut about = vec![
            Span::styled(format!("{}: ", f.label), theme.strong),
            Span::styled(f.help.clone(), theme.text),
        ];
        if !f.default.is_empty() {
            about.push(Span::styled(format!(" (default {})", f.default), theme.dim));
        }
        info.push(Line::from(about));
        if f.key == "env" {
            let note = match gym {
                GymStatus::Unknown => "Looking for Gymnasium…".to_string(),
                GymStatus::Available(_) => "Gymnasium works: its ids are in the list too.".into(),
                GymStatus::Unavailable(why) => {
                    format!("Native environments only: {}", first_line(&why))
                }
            };
            info.push(Line::from(Span::styled(note, theme.dim)));
        }
    } else {
        info.push(Line::from(Span::styled(
            "Enter or r launches the runs; they go on while you read.",
            theme.text,
        )));
    }
    let command = match e.form.command_line(data_dir) {
        Ok(c) => Span::styled(c, theme.code),
        Err(_) => Span::styled(
            "cannot be written until the fields marked ✗ are fixed",
            theme.wrong,
        ),
    };
    info.push(Line::from(vec![
        Span::styled("Command: ", theme.strong),
        command,
    ]));
    match &e.check {
        Ok(msg) => info.push(Line::from(Span::styled(format!("✓ {msg}"), theme.correct))),
        Err(problems) if !problems.is_empty() => {
            info.push(Line::from(Span::styled("Errors:", theme.wrong)));
            for p in problems {
                info.push(problem_line(p, &e.form, theme));
            }
        }
        Err(_) => {}
    }
    info
}

/// `✗ Epochs: --epochs must be at least 1`.
fn problem_line(p: &Problem, form: &Form, theme: &Theme) -> Line<'static> {
    let label = p
        .key
        .as_deref()
        .and_then(|k| form.fields.iter().find(|f| f.key == k))
        .map(|f| format!("{}: ", f.label));
    let mut spans = vec![Span::styled("✗ ", theme.wrong)];
    if let Some(label) = label {
        spans.push(Span::styled(label, theme.strong));
    }
    spans.push(Span::styled(first_line(&p.message).to_string(), theme.text));
    Line::from(spans)
}

/// Two lines per experiment for the side list: its title, then its progress.
fn experiment_lines(
    exp: &Experiment,
    width: usize,
    selected: bool,
    theme: &Theme,
) -> [Line<'static>; 2] {
    let (done, total) = exp.epochs();
    let failed = exp
        .runs
        .iter()
        .any(|r| matches!(r.status, RunStatus::Failed(_)));
    let stopped = exp.runs.iter().any(|r| r.status == RunStatus::Stopped);
    let (mark, word, style) = if exp.is_active() {
        ("▶", "running", theme.tryit)
    } else if failed {
        ("✗", "failed", theme.wrong)
    } else if stopped {
        ("■", "stopped", theme.warning)
    } else {
        ("✓", "finished", theme.correct)
    };
    let title = format!("{mark} {}", exp.title);
    let progress = format!("  {word} · {done}/{total} epochs");
    if selected {
        [
            Line::from(Span::styled(pad(&title, width), theme.selected)),
            Line::from(Span::styled(pad(&progress, width), theme.selected)),
        ]
    } else {
        [
            Line::from(Span::styled(truncate(&title, width), style)),
            Line::from(Span::styled(truncate(&progress, width), theme.dim)),
        ]
    }
}

fn draw_runs(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let exps = &ctx.lab.experiments;
    if exps.is_empty() {
        let text = vec![
            Line::from(Span::styled(
                "No experiments in this session yet.",
                theme.strong,
            )),
            Line::from(""),
            Line::from(
                "Fill in the New tab (Tab or 1) and press r, press r on an algorithm in the",
            ),
            Line::from("Algorithms screen, or Enter on a “Try it” box of a lesson."),
            Line::from(""),
            Line::from("Earlier runs are in the Past runs tab (3)."),
        ];
        frame.render_widget(
            Paragraph::new(text).wrap(Wrap { trim: false }).block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.rule),
            ),
            area,
        );
        return;
    }
    let i = e.selected.min(exps.len() - 1);
    let exp = &exps[i];
    // The side list on wide screens.
    let main = if area.width >= 110 {
        let lw = 34;
        let list = Rect { width: lw, ..area };
        let inner = lw.saturating_sub(2) as usize;
        // Keep the selected experiment in view.
        let fit = (list.height.saturating_sub(2) / 2).max(1) as usize;
        let first = (i + 1).saturating_sub(fit);
        let lines: Vec<Line<'static>> = exps
            .iter()
            .enumerate()
            .skip(first)
            .take(fit)
            .flat_map(|(k, x)| experiment_lines(x, inner, k == i, theme))
            .collect();
        frame.render_widget(
            Paragraph::new(lines).block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.rule)
                    .title(Span::styled(" Experiments ", theme.h2)),
            ),
            list,
        );
        Rect {
            x: area.x + lw,
            width: area.width - lw,
            ..area
        }
    } else {
        area
    };
    let width = main.width as usize;

    // Header: title and position, then status and ETA.
    let mut header: Vec<Line<'static>> = Vec::new();
    let pos = format!("{}/{} ↑↓ ", i + 1, exps.len());
    let title_w = width.saturating_sub(pos.chars().count() + 2);
    header.push(Line::from(vec![
        Span::styled(format!(" {}", pad(&exp.title, title_w)), theme.h2),
        Span::styled(format!(" {pos}"), theme.dim),
    ]));
    let (done, total) = exp.epochs();
    let count = |f: &dyn Fn(&RunState) -> bool| exp.runs.iter().filter(|r| f(r)).count();
    let running = count(&|r| r.status == RunStatus::Running && !r.stopping());
    let stopping = count(&|r| r.status == RunStatus::Running && r.stopping());
    let queued = count(&|r| r.status == RunStatus::Queued);
    let finished = count(&|r| r.status == RunStatus::Done);
    let stopped = count(&|r| r.status == RunStatus::Stopped);
    let failed = count(&|r| matches!(r.status, RunStatus::Failed(_)));
    let mut parts = vec![format!("epochs {done}/{total}")];
    for (n, word) in [
        (running, "running"),
        (stopping, "stopping after this epoch"),
        (queued, "queued"),
        (finished, "done"),
        (stopped, "stopped"),
        (failed, "failed"),
    ] {
        if n > 0 {
            parts.push(format!("{n} {word}"));
        }
    }
    let eta = if exp.is_active() && running + queued == 0 {
        "finishing the current epoch".to_string()
    } else if exp.is_active() {
        match exp.eta() {
            Some(d) => format!("ETA {}", format_duration(d)),
            None => "ETA after the first epoch".to_string(),
        }
    } else {
        "finished".to_string()
    };
    parts.push(eta);
    header.push(Line::from(Span::styled(
        truncate(&format!(" {}", parts.join(" · ")), width),
        if exp.is_active() {
            theme.tryit
        } else {
            theme.dim
        },
    )));
    // Failed runs say why.
    let labels = exp.labels();
    for (r, label) in exp.runs.iter().zip(&labels) {
        if let RunStatus::Failed(msg) = &r.status {
            header.push(Line::from(vec![
                Span::styled(format!(" {label} failed: "), theme.wrong),
                Span::styled(first_line(msg).to_string(), theme.text),
            ]));
        }
    }
    let header_h = (header.len() as u16).min(main.height / 3).max(2);
    frame.render_widget(
        Paragraph::new(header).wrap(Wrap { trim: false }),
        Rect {
            height: header_h,
            ..main
        },
    );
    let rest = Rect {
        y: main.y + header_h,
        height: main.height.saturating_sub(header_h),
        ..main
    };

    // The diagnostics of one run's latest epoch.
    let view = e
        .seed_view
        .filter(|&k| k < exp.runs.len())
        .or_else(|| exp.latest_run());
    let table_title;
    let mut table_body: Vec<Line<'static>> = Vec::new();
    let mut hidden = 0;
    let max_table = if e.full_table {
        rest.height.saturating_sub(1) as usize
    } else {
        (rest.height as usize / 2).saturating_sub(1).max(1)
    };
    match view.and_then(|k| Some((k, exp.runs.get(k)?))) {
        Some((k, r)) if !r.rows.is_empty() => {
            let epoch = r.rows.len();
            table_title = format!(
                " {} · epoch {epoch}/{} · {} · ← → other runs",
                labels.get(k).cloned().unwrap_or_default(),
                r.epochs,
                r.status_word()
            );
            if let Some(row) = r.rows.last() {
                let (lines, h) = widgets::table_lines(row, width, max_table, theme);
                table_body = lines;
                hidden = h;
            }
        }
        _ => {
            table_title = " Diagnostics appear after the first epoch".to_string();
        }
    }
    if hidden > 0 {
        table_body.push(Line::from(Span::styled(
            format!(" … {hidden} more: d shows them all"),
            theme.dim,
        )));
    }
    let table_h = (table_body.len() as u16 + 1).min(rest.height);
    let chart_h = if e.full_table {
        0
    } else {
        rest.height.saturating_sub(table_h)
    };
    if chart_h >= 4 {
        let curves = exp.curves();
        widgets::chart(
            frame,
            Rect {
                height: chart_h,
                ..rest
            },
            &curves,
            "Performance",
            "The chart fills in after the first epoch.",
            theme,
        );
    }
    let table_area = Rect {
        y: rest.y + chart_h,
        height: rest.height.saturating_sub(chart_h),
        ..rest
    };
    let mut lines = vec![Line::from(Span::styled(
        truncate(&table_title, width),
        theme.strong,
    ))];
    lines.extend(table_body);
    frame.render_widget(Paragraph::new(lines), table_area);
}

fn draw_past(e: &Experiments, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
    let theme = ctx.theme;
    let h = &e.history;
    let data_dir = &ctx.lab.data_dir;
    let (list_area, chart_area) = if e.zoom {
        (Rect { width: 0, ..area }, area)
    } else {
        let lw = (area.width * 2 / 5).max(32).min(area.width);
        (
            Rect { width: lw, ..area },
            Rect {
                x: area.x + lw,
                width: area.width - lw,
                ..area
            },
        )
    };
    if list_area.width > 0 {
        let inner = list_area.width.saturating_sub(2) as usize;
        let mut lines: Vec<Line<'static>> = Vec::new();
        let rows = h.rows();
        if rows.is_empty() {
            lines.push(Line::from(Span::styled(
                "No runs here yet: finished runs appear after r.",
                theme.dim,
            )));
        }
        for (k, row) in rows.iter().enumerate().skip(h.scroll).take(e.past_height) {
            let (text, style) = match row {
                history::Row::Group(g) => {
                    let n = h.runs.iter().filter(|r| &r.exp_name == g).count();
                    (format!("{g} ({n})"), theme.h3)
                }
                history::Row::Run(i) => {
                    let r = &h.runs[*i];
                    let mark = if h.selected.contains(i) { "[x]" } else { "[ ]" };
                    let name = h.label(*i, data_dir);
                    let perf = r
                        .last_performance()
                        .map_or_else(String::new, |p| format!(" {}", crate::logx::format_g(p)));
                    // A run still training here shows so (its epochs are those read last).
                    let live = if ctx.lab.is_training_in(&r.dir) {
                        " ● running"
                    } else {
                        ""
                    };
                    (
                        format!(" {mark} {name} {}ep{perf}{live}", r.progress.len()),
                        theme.text,
                    )
                }
            };
            let text = truncate(&text, inner);
            if k == h.cursor {
                lines.push(Line::from(Span::styled(pad(&text, inner), theme.selected)));
            } else {
                lines.push(Line::from(Span::styled(text, style)));
            }
        }
        if !h.problems.is_empty() {
            let n = h.problems.len();
            let note = Line::from(Span::styled(
                format!(
                    "⚠ {n} unreadable run{} (u: why)",
                    if n == 1 { "" } else { "s" }
                ),
                theme.warning,
            ));
            lines.extend(widgets::wrap_line(&note, inner));
        }
        // The folder's name only: the full path is in the message of r (look again).
        let folder = data_dir.file_name().map_or_else(
            || data_dir.display().to_string(),
            |n| n.to_string_lossy().into(),
        );
        let title = format!(
            " {} · {} selected ",
            truncate(&folder, inner.saturating_sub(16)),
            h.selected.len()
        );
        frame.render_widget(
            Paragraph::new(lines).block(
                Block::default()
                    .borders(Borders::ALL)
                    .border_style(theme.rule)
                    .title(Span::styled(title, theme.h2)),
            ),
            list_area,
        );
    }
    let (curves, note) = match h.figure() {
        Ok(f) => (f.curves, String::new()),
        Err(msg) => (Vec::new(), msg),
    };
    let title = if h.selected.is_empty() {
        "Under the cursor (Space selects runs to compare)"
    } else {
        "Comparison: mean ± std over seeds"
    };
    widgets::chart(frame, chart_area, &curves, title, &note, theme);
}

#[cfg(test)]
mod tests {
    use super::row_note;

    #[test]
    fn a_row_note_drops_the_algorithm_and_the_help_pointer() {
        assert_eq!(
            row_note("ppo: --epochs must be at least 1. See `spinup-tutor run ppo --help`."),
            "--epochs must be at least 1"
        );
        assert_eq!(row_note("empty; type a value"), "empty; type a value");
        assert_eq!(
            row_note("Seeds: 1 x is not a number\nmore"),
            "Seeds: 1 x is not a number"
        );
    }
}
