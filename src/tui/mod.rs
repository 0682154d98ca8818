//! The terminal user interface: `spinup-tutor` with no arguments.
//!
//! The TUI is a stack of screens. [`App`] owns the course, the learner's progress and the stack;
//! the screen on top gets the keys. Each screen lives in its own module and keeps three things
//! apart:
//! - its *state* (a struct with methods that change it),
//! - *drawing* (a function from the state to the frame; it changes nothing), and
//! - *event handling* (keys and mouse to state changes, plus an [`Action`] for the app: open a
//!   lesson, go back, show a message).
//!
//! A screen plugs in by adding a [`Screen`] variant; actions that open it are pushed in
//! [`App::apply`]. The home screen lists every screen ([`home::Entry`]).
//!
//! Work that outlives a screen (training runs, exercise checks) lives in the [`jobs::Lab`],
//! which the app owns and every screen can see through [`Ctx`]. The event loop never blocks on
//! it: between key presses it calls [`App::tick`], which takes in whatever the background
//! threads have sent, and redraws when something changed.
//!
//! Key handlers do no blocking work themselves (no files written or scanned, no programs run,
//! no Python started): they return [`Action::Run`] with an [`effects::Effect`], which the app
//! runs on a worker thread; its [`effects::Outcome`] comes back through the same channel and
//! [`App::tick`] hands it to the screen it is for.
//!
//! [`run`] sets the terminal up (raw mode, alternate screen, mouse wheel) and always puts it back:
//! on quit, on error, on Ctrl-C (a key press in raw mode), on panic, and around an external
//! editor (see [`External`]).

pub mod algorithms;
pub mod ansi;
pub mod check;
pub mod effects;
pub mod exercises;
pub mod experiments;
pub mod form;
pub mod grading;
pub mod help;
pub mod history;
pub mod home;
pub mod jobs;
pub mod lesson;
pub mod markdown;
pub mod msg;
pub mod papers;
pub mod series;
pub mod state;
pub mod theme;
pub mod valuemap;
pub mod widgets;

use std::io::{stdout, Stdout};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use crossterm::event::{
    self, DisableMouseCapture, EnableMouseCapture, Event, KeyCode, KeyEvent, KeyEventKind,
    KeyModifiers, MouseEvent,
};
use crossterm::execute;
use crossterm::terminal::{
    disable_raw_mode, enable_raw_mode, EnterAlternateScreen, LeaveAlternateScreen,
};
use ratatui::backend::CrosstermBackend;
use ratatui::layout::{Alignment, Rect};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Paragraph, Wrap};
use ratatui::{Frame, Terminal};

use crate::lessons::{Course, TryAction, TryIt};
use jobs::Lab;
use state::{Progress, Store};
use theme::Theme;

/// Keys that open a screen from every screen (except while typing in a text field, or where
/// the screen uses the letter itself; see [`Screen::claims_letter`]).
pub const GLOBAL_LETTERS: &[(char, &str)] = &[
    ('p', "key papers"),
    ('a', "algorithms"),
    ('e', "experiments"),
    ('x', "exercises"),
];

/// The action a global letter asks for.
fn global_key(c: char) -> Option<Action> {
    match c {
        'p' => Some(Action::OpenPapers(None)),
        'a' => Some(Action::OpenAlgorithms),
        'e' => Some(Action::OpenExperiments(ExpView::Auto)),
        'x' => Some(Action::OpenExercises),
        _ => None,
    }
}

/// The smallest terminal the screens are laid out for.
pub const MIN_WIDTH: u16 = 80;
pub const MIN_HEIGHT: u16 = 24;

/// What screens can see and change: the course (read-only), progress, the theme, and the
/// background work.
pub struct Ctx<'a> {
    pub course: &'a Course,
    pub progress: &'a mut Progress,
    pub theme: &'a Theme,
    pub lab: &'a mut Lab,
}

/// What the Experiments screen should show when it opens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ExpView {
    /// The latest experiment if there is one, else the form.
    Auto,
    /// The form, preset for an algorithm (`None`: PPO, or as last left).
    New(Option<String>),
    /// An experiment of the lab, by index.
    Show(usize),
    /// The past runs in the data directory.
    Past,
}

/// A program to run in the terminal while the TUI steps aside.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum External {
    /// Open a file in `$VISUAL` / `$EDITOR` (else `vi`).
    Editor(PathBuf),
}

/// A request from a screen to the app.
#[derive(Debug)]
pub enum Action {
    None,
    /// Close the current screen (quit if it is the last).
    Back,
    Quit,
    /// Show a one-line message in the footer.
    Status(String),
    /// Open a lesson on top of the current screen, optionally at a heading slug.
    OpenLesson {
        index: usize,
        anchor: Option<String>,
    },
    /// Replace the current lesson with another (`]` and `[`).
    SwitchLesson(usize),
    /// Open the key-papers list, optionally with a paper selected.
    OpenPapers(Option<u32>),
    /// Open an exercise by id (the Exercises screen with it selected).
    Exercise(String),
    /// Open the Exercises screen.
    OpenExercises,
    /// Start a "try it" demo.
    TryIt(TryIt),
    /// Open the Algorithms screen.
    OpenAlgorithms,
    /// Open the Experiments screen.
    OpenExperiments(ExpView),
    /// Suspend the TUI and run a program (the event loop does it between frames).
    External(External),
    /// Do blocking work on a worker thread (see [`effects`]).
    Run(effects::Effect),
}

/// A screen on the stack.
pub enum Screen {
    Home(home::Home),
    Lesson(Box<lesson::Reader>),
    Papers(papers::Papers),
    Algorithms(algorithms::Algorithms),
    Experiments(Box<experiments::Experiments>),
    Exercises(Box<exercises::Exercises>),
}

impl Screen {
    fn title(&self, course: &Course) -> String {
        match self {
            Screen::Home(_) => "spinup-tutor · course map".to_string(),
            Screen::Lesson(r) => r.title(course),
            Screen::Papers(_) => "Key papers in deep RL".to_string(),
            Screen::Algorithms(_) => "Algorithms".to_string(),
            Screen::Experiments(_) => "Experiments".to_string(),
            Screen::Exercises(_) => "Exercises: the whole track, in course order".to_string(),
        }
    }

    /// Every key of the screen, for the help overlay.
    pub fn keys(&self) -> &'static [(&'static str, &'static str)] {
        match self {
            Screen::Home(_) => home::KEYS,
            Screen::Lesson(_) => lesson::KEYS,
            Screen::Papers(_) => papers::KEYS,
            Screen::Algorithms(_) => algorithms::KEYS,
            Screen::Experiments(_) => experiments::KEYS,
            Screen::Exercises(_) => exercises::KEYS,
        }
    }

    /// The main keys, for the footer.
    fn footer_keys(&self) -> &'static [(&'static str, &'static str)] {
        match self {
            Screen::Home(_) => home::FOOTER,
            Screen::Lesson(r) => r.footer(),
            Screen::Papers(p) => p.footer(),
            Screen::Algorithms(_) => algorithms::FOOTER,
            Screen::Experiments(s) => s.footer(),
            Screen::Exercises(_) => exercises::FOOTER,
        }
    }

    /// Whether the screen is taking typed text (then `?` and `q` are ordinary letters).
    fn takes_text(&self) -> bool {
        match self {
            Screen::Home(_) => false,
            Screen::Lesson(r) => r.takes_text(),
            Screen::Papers(p) => p.takes_text(),
            Screen::Algorithms(s) => s.search.is_some(),
            Screen::Experiments(s) => s.takes_text(),
            Screen::Exercises(s) => s.takes_text(),
        }
    }

    /// Whether the screen gives letter `c` a meaning of its own right now (a dialog waiting
    /// for an answer, a quiz on screen, Exercises' `e` and `x`, Experiments' `p`), so that the
    /// letter does not open another screen (see [`global_key`]).
    fn claims_letter(&self, c: char) -> bool {
        match self {
            Screen::Home(s) => s.confirm_quit,
            Screen::Lesson(r) => r.letter_is_quiz_key(c) || r.has_overlay(),
            Screen::Papers(_) | Screen::Algorithms(_) => false,
            Screen::Experiments(s) => s.confirm.is_some() || c == 'p',
            Screen::Exercises(s) => s.claims_letter(c),
        }
    }

    /// Whether this screen is the one `global_key` opens for letter `c`.
    fn is_opened_by(&self, c: char) -> bool {
        matches!(
            (c, self),
            ('p', Screen::Papers(_))
                | ('a', Screen::Algorithms(_))
                | ('e', Screen::Experiments(_))
                | ('x', Screen::Exercises(_))
        )
    }

    fn handle_key(&mut self, key: KeyEvent, ctx: &mut Ctx<'_>) -> Action {
        match self {
            Screen::Home(s) => home::handle_key(s, key, ctx),
            Screen::Lesson(s) => lesson::handle_key(s, key, ctx),
            Screen::Papers(s) => papers::handle_key(s, key, ctx),
            Screen::Algorithms(s) => algorithms::handle_key(s, key, ctx),
            Screen::Experiments(s) => experiments::handle_key(s, key, ctx),
            Screen::Exercises(s) => exercises::handle_key(s, key, ctx),
        }
    }

    fn handle_mouse(&mut self, m: MouseEvent, ctx: &mut Ctx<'_>) -> Action {
        match self {
            Screen::Home(s) => home::handle_mouse(s, m, ctx),
            Screen::Lesson(s) => lesson::handle_mouse(s, m, ctx),
            Screen::Papers(s) => papers::handle_mouse(s, m, ctx),
            Screen::Algorithms(s) => algorithms::handle_mouse(s, m, ctx),
            Screen::Experiments(s) => experiments::handle_mouse(s, m, ctx),
            Screen::Exercises(s) => exercises::handle_mouse(s, m, ctx),
        }
    }

    /// Fit the state to the area it will be drawn in (re-wrap text, clamp scrolling).
    fn layout(&mut self, area: Rect, ctx: &mut Ctx<'_>) {
        match self {
            Screen::Home(s) => s.layout(area, ctx),
            Screen::Lesson(s) => s.layout(area, ctx),
            Screen::Papers(s) => s.layout(area, ctx),
            Screen::Algorithms(s) => s.layout(area, ctx),
            Screen::Experiments(s) => s.layout(area, ctx),
            Screen::Exercises(s) => s.layout(area, ctx),
        }
    }

    fn draw(&self, frame: &mut Frame<'_>, area: Rect, ctx: &Ctx<'_>) {
        match self {
            Screen::Home(s) => home::draw(s, frame, area, ctx),
            Screen::Lesson(s) => lesson::draw(s, frame, area, ctx),
            Screen::Papers(s) => papers::draw(s, frame, area, ctx),
            Screen::Algorithms(s) => algorithms::draw(s, frame, area, ctx),
            Screen::Experiments(s) => experiments::draw(s, frame, area, ctx),
            Screen::Exercises(s) => exercises::draw(s, frame, area, ctx),
        }
    }

    /// Called when the screen is closed or the app quits.
    fn leave(&mut self, ctx: &mut Ctx<'_>) {
        if let Screen::Lesson(r) = self {
            r.remember_position(ctx);
        }
    }
}

/// The whole TUI's state.
pub struct App {
    pub course: Course,
    pub progress: Progress,
    pub theme: Theme,
    /// Training runs and exercise checks going on in the background.
    pub lab: Lab,
    store: Option<Store>,
    saved: Progress,
    stack: Vec<Screen>,
    help: bool,
    /// First line of the help box in view (it scrolls when the keys do not fit).
    help_scroll: usize,
    status: Option<String>,
    quit: bool,
    /// Whether the last frame was too small to draw the screens.
    too_small: bool,
    /// A program the event loop should run with the terminal handed over.
    external: Option<External>,
    /// The Experiments screen as it was left, so that its form keeps the learner's edits.
    parked_experiments: Option<Box<experiments::Experiments>>,
}

/// Borrow the parts of an [`App`] that make a [`Ctx`], leaving the stack free to borrow too.
macro_rules! ctx {
    ($app:expr) => {
        Ctx {
            course: &$app.course,
            progress: &mut $app.progress,
            theme: &$app.theme,
            lab: &mut $app.lab,
        }
    };
}

impl App {
    /// A new app showing the home screen. `store` is where progress is saved (`None`: nowhere).
    pub fn new(course: Course, progress: Progress, store: Option<Store>, theme: Theme) -> App {
        let home = home::Home::new(&course);
        App {
            course,
            saved: progress.clone(),
            progress,
            theme,
            lab: Lab::default(),
            store,
            stack: vec![Screen::Home(home)],
            help: false,
            help_scroll: 0,
            status: None,
            quit: false,
            too_small: false,
            external: None,
            parked_experiments: None,
        }
    }

    pub fn should_quit(&self) -> bool {
        self.quit
    }

    /// The screen on top.
    pub fn screen(&self) -> Option<&Screen> {
        self.stack.last()
    }

    /// The screen on top, to change it (tests use this to set up a state directly).
    pub fn screen_mut(&mut self) -> Option<&mut Screen> {
        self.stack.last_mut()
    }

    pub fn status(&self) -> Option<&str> {
        self.status.as_deref()
    }

    pub fn set_status(&mut self, msg: impl Into<String>) {
        self.status = Some(msg.into());
    }

    /// The program the TUI should step aside for, if a screen asked for one.
    pub fn take_external(&mut self) -> Option<External> {
        self.external.take()
    }

    /// Take in what the background work has sent and hand the answers of effects to their
    /// screens. Returns whether anything changed.
    pub fn tick(&mut self) -> bool {
        let mut changed = self.lab.poll();
        for outcome in self.lab.take_outcomes() {
            self.deliver(outcome);
            changed = true;
        }
        // Runs ended or were written: the Past runs tab in view looks again.
        if self.lab.data_changed {
            if let Some(Screen::Experiments(e)) = self.stack.last() {
                if e.tab == experiments::Tab::Past {
                    self.lab.data_changed = false;
                    let data_dir = self.lab.data_dir.clone();
                    self.lab.spawn_effect(effects::Effect::ScanPast {
                        data_dir,
                        say: false,
                    });
                }
            }
        }
        changed
    }

    /// Wait until every effect asked for has answered (at most a minute) and take the answers
    /// in: for tests and scripts that drive the app without its event loop. Training runs and
    /// checks are not waited for.
    pub fn settle(&mut self) {
        let start = Instant::now();
        self.tick();
        while self.lab.effects_pending() > 0 && start.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(2));
            self.tick();
        }
    }

    /// Give the answer of an effect to the screen it is for.
    fn deliver(&mut self, outcome: effects::Outcome) {
        use effects::Outcome;
        match outcome {
            Outcome::Status(msg) => self.status = Some(msg),
            Outcome::Scanned { scan, say } => {
                if say {
                    self.status = Some(format!(
                        "{} runs found in {}",
                        scan.runs.len(),
                        scan.data_dir.display()
                    ));
                }
                if let Some(e) = self.experiments_mut() {
                    e.history.apply(scan);
                }
            }
            Outcome::Resume { info, rows } => {
                let (exp, msg) = experiments::resumed_experiment(info, rows);
                let index = self.lab.launch(exp);
                self.open_experiments(ExpView::Show(index));
                self.status = Some(msg);
            }
            Outcome::Tutor {
                id,
                command,
                result,
            } => {
                let action = match self.stack.last_mut() {
                    Some(Screen::Exercises(x)) => x.tutor_done(&id, command, result),
                    _ => exercises::tutor_status(&id, command, &result),
                };
                self.apply(action);
            }
            Outcome::Planned { plan, words } => {
                let lab = &mut self.lab;
                let open = self.stack.iter_mut().rev().find_map(|s| match s {
                    Screen::Experiments(e) => Some(e),
                    _ => None,
                });
                let action = match open.or(self.parked_experiments.as_mut()) {
                    Some(e) => e.planned(plan, words, lab),
                    None => Action::None,
                };
                self.apply(action);
            }
            // The lab keeps the Gymnasium status itself.
            Outcome::Gym(_) => {}
        }
    }

    /// The Experiments screen, open or parked.
    fn experiments_mut(&mut self) -> Option<&mut experiments::Experiments> {
        let open = self.stack.iter_mut().rev().find_map(|s| match s {
            Screen::Experiments(e) => Some(e),
            _ => None,
        });
        open.or(self.parked_experiments.as_mut()).map(|e| &mut **e)
    }

    /// Handle one terminal event.
    pub fn handle_event(&mut self, event: Event) {
        match event {
            Event::Key(key) if key.kind != KeyEventKind::Release => self.handle_key(key),
            Event::Mouse(m) => {
                let action = self.with_top(|screen, ctx| screen.handle_mouse(m, ctx));
                self.apply(action);
            }
            _ => {}
        }
        self.save_if_changed();
    }

    fn handle_key(&mut self, key: KeyEvent) {
        // Ctrl-C always quits: in raw mode it arrives as a key, not a signal.
        if key.modifiers.contains(KeyModifiers::CONTROL) && key.code == KeyCode::Char('c') {
            self.apply(Action::Quit);
            return;
        }
        self.status = None;
        if self.help {
            match key.code {
                KeyCode::Esc | KeyCode::Char('?') | KeyCode::Char('q') | KeyCode::Enter => {
                    self.help = false;
                    self.help_scroll = 0;
                }
                KeyCode::Down | KeyCode::Char('j') => self.help_scroll += 1,
                KeyCode::Up | KeyCode::Char('k') => {
                    self.help_scroll = self.help_scroll.saturating_sub(1)
                }
                KeyCode::PageDown | KeyCode::Char(' ') => self.help_scroll += 10,
                KeyCode::PageUp => self.help_scroll = self.help_scroll.saturating_sub(10),
                _ => {}
            }
            return;
        }
        if self.too_small && matches!(key.code, KeyCode::Char('q') | KeyCode::Esc) {
            self.apply(Action::Quit);
            return;
        }
        // `?` opens the help, unless the screen is taking typed text (the lesson search box);
        // the papers filter leaves `?` to the help. F1 always works.
        let takes_text = self.stack.last().is_some_and(|s| s.takes_text());
        let question = key.code == KeyCode::Char('?') && (!takes_text || self.is_papers_screen());
        if question || key.code == KeyCode::F(1) {
            self.help = true;
            return;
        }
        // p a e x open their screens from everywhere, unless the screen is taking text or uses
        // the letter itself.
        if let KeyCode::Char(c) = key.code {
            let plain = !key
                .modifiers
                .intersects(KeyModifiers::CONTROL | KeyModifiers::ALT);
            let claimed = self.stack.last().is_none_or(|s| s.claims_letter(c));
            if let (true, false, false, Some(action)) = (plain, takes_text, claimed, global_key(c))
            {
                self.go_to(c, action);
                return;
            }
        }
        let action = self.with_top(|screen, ctx| screen.handle_key(key, ctx));
        self.apply(action);
    }

    /// Open the screen of global letter `c`: nothing to do if it is on top; if it is further
    /// down the stack, close the screens above it (so the stack does not grow with every
    /// jump); else open it on top.
    fn go_to(&mut self, c: char, action: Action) {
        let Some(depth) = self.stack.iter().rposition(|s| s.is_opened_by(c)) else {
            self.apply(action);
            return;
        };
        while self.stack.len() > depth + 1 {
            self.with_top(|s, ctx| {
                s.leave(ctx);
                Action::None
            });
            if let Some(Screen::Experiments(e)) = self.stack.pop() {
                self.parked_experiments = Some(e);
            }
        }
    }

    fn is_papers_screen(&self) -> bool {
        matches!(self.stack.last(), Some(Screen::Papers(_)))
    }

    fn with_top<F: FnOnce(&mut Screen, &mut Ctx<'_>) -> Action>(&mut self, f: F) -> Action {
        let mut ctx = ctx!(self);
        match self.stack.last_mut() {
            Some(screen) => f(screen, &mut ctx),
            None => Action::Quit,
        }
    }

    /// Carry out a screen's request.
    pub fn apply(&mut self, action: Action) {
        match action {
            Action::None => {}
            Action::Status(msg) => self.status = Some(msg),
            Action::Back => {
                self.with_top(|s, ctx| {
                    s.leave(ctx);
                    Action::None
                });
                if let Some(Screen::Experiments(e)) = self.stack.pop() {
                    self.parked_experiments = Some(e);
                }
                if self.stack.is_empty() {
                    self.apply(Action::Quit);
                }
            }
            Action::Quit => {
                self.leave_all();
                self.lab.stop_all();
                self.quit = true;
            }
            Action::OpenLesson { index, anchor } => {
                if index < self.course.lessons.len() {
                    let mut ctx = ctx!(self);
                    let reader = lesson::Reader::open(index, anchor, &mut ctx);
                    self.stack.push(Screen::Lesson(Box::new(reader)));
                }
            }
            Action::SwitchLesson(index) => {
                if index < self.course.lessons.len() {
                    self.with_top(|s, ctx| {
                        s.leave(ctx);
                        Action::None
                    });
                    self.stack.pop();
                    self.apply(Action::OpenLesson {
                        index,
                        anchor: None,
                    });
                }
            }
            Action::OpenPapers(number) => {
                let papers = papers::Papers::new(&self.course, number);
                self.stack.push(Screen::Papers(papers));
            }
            Action::OpenAlgorithms => {
                self.stack
                    .push(Screen::Algorithms(algorithms::Algorithms::default()));
            }
            Action::OpenExperiments(view) => self.open_experiments(view),
            Action::Exercise(id) => {
                if grading::exercise(&id).is_none() {
                    self.status = Some(format!("There is no exercise {id}"));
                    return;
                }
                if let Some(Screen::Exercises(e)) = self.stack.last_mut() {
                    e.select(&id);
                } else {
                    self.lab.refresh_gym();
                    let mut ex = exercises::Exercises::new();
                    ex.select(&id);
                    self.stack.push(Screen::Exercises(Box::new(ex)));
                }
            }
            Action::OpenExercises => {
                // Exercise 2.1 offers its MuJoCo setting when MuJoCo works.
                self.lab.refresh_gym();
                self.stack
                    .push(Screen::Exercises(Box::new(exercises::Exercises::new())));
            }
            Action::TryIt(t) => match &t.action {
                TryAction::Runs(_) => {
                    let data_dir = self.lab.data_dir.clone();
                    match experiments::tryit_experiment(&t, &data_dir) {
                        Ok(exp) => {
                            let n = exp.runs.len();
                            let index = self.lab.launch(exp);
                            self.open_experiments(ExpView::Show(index));
                            self.status = Some(format!(
                                "Started “{}”: {n} run{} (s stops, q goes back; runs go on)",
                                t.title,
                                if n == 1 { "" } else { "s" }
                            ));
                        }
                        Err(e) => self.status = Some(format!("Cannot start the demo: {e}")),
                    }
                }
                TryAction::Exercise(id) => self.apply(Action::Exercise(id.clone())),
            },
            Action::External(e) => self.external = Some(e),
            Action::Run(effect) => self.lab.spawn_effect(effect),
        }
    }

    /// Show the Experiments screen: the one on top if it is already there, else a new one.
    fn open_experiments(&mut self, view: ExpView) {
        let on_top = matches!(self.stack.last(), Some(Screen::Experiments(_)));
        if !on_top {
            let screen = match self.parked_experiments.take() {
                Some(mut e) => {
                    e.reopen(&mut self.lab);
                    e
                }
                None => Box::new(experiments::Experiments::new(&mut self.lab)),
            };
            self.stack.push(Screen::Experiments(screen));
        }
        let mut ctx = ctx!(self);
        let action = match self.stack.last_mut() {
            Some(Screen::Experiments(e)) => e.show(view, &mut ctx),
            _ => Action::None,
        };
        self.apply(action);
    }

    /// Whether a training run or a check is still going (quitting would end it).
    pub fn busy(&self) -> bool {
        self.lab.is_active()
    }

    fn leave_all(&mut self) {
        let mut ctx = ctx!(self);
        for s in self.stack.iter_mut() {
            s.leave(&mut ctx);
        }
    }

    /// Save progress if it changed since the last save. Errors become a footer message.
    pub fn save_if_changed(&mut self) {
        if self.progress == self.saved {
            return;
        }
        if let Some(store) = &self.store {
            if let Err(e) = store.save(&self.progress) {
                self.status = Some(format!(
                    "could not save progress to {}: {e}",
                    store.path().display()
                ));
                return;
            }
        }
        self.saved = self.progress.clone();
    }

    /// Draw the whole UI into a frame.
    pub fn draw(&mut self, frame: &mut Frame<'_>) {
        let area = frame.area();
        self.too_small = area.width < MIN_WIDTH || area.height < MIN_HEIGHT;
        if self.too_small {
            draw_too_small(frame, area, &self.theme);
            return;
        }
        let title_area = Rect { height: 1, ..area };
        let footer_area = Rect {
            y: area.bottom().saturating_sub(1),
            height: 1,
            ..area
        };
        let body = Rect {
            y: area.y + 1,
            height: area.height.saturating_sub(2),
            ..area
        };
        let mut ctx = ctx!(self);
        let (theme, course, help, status) = (&self.theme, &self.course, self.help, &self.status);
        let help_scroll = &mut self.help_scroll;
        let Some(screen) = self.stack.last_mut() else {
            return;
        };
        screen.layout(body, &mut ctx);
        let title = screen.title(course);
        frame.render_widget(
            Paragraph::new(Line::from(format!(" {title}"))).style(theme.title_bar),
            title_area,
        );
        screen.draw(frame, body, &ctx);
        draw_footer(
            frame,
            footer_area,
            screen.footer_keys(),
            status.as_deref(),
            theme,
        );
        if help {
            help::draw(frame, body, &title, screen.keys(), theme, help_scroll);
        }
    }
}

/// The footer: the main keys, or a message when there is one.
fn draw_footer(
    frame: &mut Frame<'_>,
    area: Rect,
    keys: &[(&str, &str)],
    status: Option<&str>,
    theme: &Theme,
) {
    let line = match status {
        Some(msg) => Line::from(Span::styled(format!(" {msg}"), theme.footer)),
        None => {
            // Three spaces between keys where the line has room, else two, else one; `? help`
            // always shows.
            let all: Vec<(&str, &str)> = keys.iter().copied().chain([("?", "help")]).collect();
            let width = |gap: usize| -> usize {
                1 + all
                    .iter()
                    .map(|(k, w)| k.chars().count() + 1 + w.chars().count() + gap)
                    .sum::<usize>()
                    - gap
            };
            let gap = (1..=3)
                .rev()
                .find(|&g| width(g) <= area.width as usize)
                .unwrap_or(1);
            let mut spans = vec![Span::styled(" ", theme.footer)];
            for (i, (k, what)) in all.iter().enumerate() {
                spans.push(Span::styled(k.to_string(), theme.footer_key));
                let sep = if i + 1 < all.len() { gap } else { 0 };
                spans.push(Span::styled(
                    format!(" {what}{}", " ".repeat(sep)),
                    theme.footer,
                ));
            }
            Line::from(spans)
        }
    };
    frame.render_widget(Paragraph::new(line).style(theme.footer), area);
}

fn draw_too_small(frame: &mut Frame<'_>, area: Rect, theme: &Theme) {
    let msg = vec![
        Line::from(Span::styled("Terminal too small", theme.strong)),
        Line::from(format!(
            "{}x{} here; spinup-tutor needs at least {MIN_WIDTH}x{MIN_HEIGHT}.",
            area.width, area.height
        )),
        Line::from("Enlarge the window, or press q to quit (Ctrl-C also quits)."),
    ];
    // Centred on the rows the wrapped message takes, so its last line (how to quit) is never
    // cut off in a narrow window.
    let width = usize::from(area.width.max(1));
    let rows: usize = msg
        .iter()
        .map(|l| wrapped_rows(&l.to_string(), width))
        .sum();
    let rows = (rows as u16).min(area.height);
    let rect = Rect {
        y: area.y + area.height.saturating_sub(rows) / 2,
        height: rows,
        ..area
    };
    frame.render_widget(
        Paragraph::new(msg)
            .alignment(Alignment::Center)
            .wrap(Wrap { trim: true }),
        rect,
    );
}

/// How many rows `text` takes when word-wrapped to `width` columns (as [`Wrap`] does it, near
/// enough: words longer than the width are cut).
fn wrapped_rows(text: &str, width: usize) -> usize {
    use unicode_width::UnicodeWidthStr;
    let mut rows = 1;
    let mut col = 0;
    for word in text.split_whitespace() {
        let w = word.width().max(1);
        if col > 0 && col + 1 + w <= width {
            col += 1 + w;
            continue;
        }
        if col > 0 {
            rows += 1;
        }
        // The word starts a row; one longer than the row goes on over the next ones.
        rows += (w - 1) / width;
        col = (w - 1) % width + 1;
    }
    rows
}

// ---------------------------------------------------------------------------------------------
// Terminal setup and the event loop
// ---------------------------------------------------------------------------------------------

/// Put the terminal back the way we found it. Safe to call more than once.
fn restore_terminal() {
    let _ = disable_raw_mode();
    let _ = execute!(
        stdout(),
        DisableMouseCapture,
        LeaveAlternateScreen,
        crossterm::cursor::Show
    );
}

/// Restores the terminal when dropped, so every way out of [`run`] (return, `?`, unwinding)
/// restores it.
struct TerminalGuard;

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        restore_terminal();
    }
}

/// Open the TUI and run it until the learner quits.
pub fn run() -> anyhow::Result<()> {
    let course = Course::load_default()?;
    let store = Store::default_location();
    let (progress, warning) = match &store {
        Some(s) => s.load(),
        None => (
            Progress::default(),
            Some("no home directory: progress will not be saved".to_string()),
        ),
    };
    let mut app = App::new(course, progress, store, Theme::from_env());
    // Exercises are checked by this same program (`spinup-tutor check ID --json`).
    app.lab.tutor_exe = std::env::current_exe().ok();
    app.lab.exercise_state = grading::state_file();
    if let Some(w) = warning {
        app.set_status(w);
    }

    // A panic prints its message only after the terminal is back to normal. Panics of the
    // background threads are caught there and become a run's error message instead, so they
    // must leave the terminal alone.
    let previous_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let worker = std::thread::current()
            .name()
            .is_some_and(|n| n.starts_with(jobs::WORKER_PREFIX));
        if !worker {
            restore_terminal();
            previous_hook(info);
        }
    }));

    enable_raw_mode()?;
    let guard = TerminalGuard;
    execute!(stdout(), EnterAlternateScreen, EnableMouseCapture)?;
    let mut terminal = Terminal::new(CrosstermBackend::new(stdout()))?;
    terminal.clear()?;

    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        event_loop(&mut app, &mut terminal)
    }));
    app.apply(Action::Quit);
    app.save_if_changed();
    drop(guard);
    let _ = std::panic::take_hook();
    match result {
        Ok(r) => r,
        Err(_) => Err(anyhow::anyhow!(
            "spinup-tutor hit an internal error (see the message above); your progress was saved"
        )),
    }
}

/// Draw, wait for a key (or for news from the background), repeat. A frame is drawn only
/// when something changed: a key, a resize, a new epoch, or (while work goes on) the clock.
fn event_loop(
    app: &mut App,
    terminal: &mut Terminal<CrosstermBackend<Stdout>>,
) -> anyhow::Result<()> {
    let mut dirty = true;
    let mut last_draw = Instant::now();
    while !app.should_quit() {
        if let Some(ext) = app.take_external() {
            let msg = run_external(terminal, &ext);
            app.set_status(msg);
            dirty = true;
        }
        if dirty {
            terminal.draw(|f| app.draw(f))?;
            dirty = false;
            last_draw = Instant::now();
        }
        let busy = app.busy();
        // Effects answer quickly: look for their answers often while any is out.
        let wait = if app.lab.effects_pending() > 0 {
            20
        } else if busy {
            100
        } else {
            500
        };
        if event::poll(Duration::from_millis(wait))? {
            // Take every event already waiting before the next frame (fast typing, the wheel).
            loop {
                let ev = event::read()?;
                app.handle_event(ev);
                if app.should_quit() || !event::poll(Duration::ZERO)? {
                    break;
                }
            }
            dirty = true;
        }
        if app.tick() {
            dirty = true;
        }
        // Elapsed times and ETAs move with the clock.
        if busy && last_draw.elapsed() >= Duration::from_secs(1) {
            dirty = true;
        }
    }
    Ok(())
}

/// Hand the terminal to another program and take it back; returns a message for the footer.
fn run_external(terminal: &mut Terminal<CrosstermBackend<Stdout>>, ext: &External) -> String {
    match ext {
        External::Editor(path) => {
            let editor = std::env::var("VISUAL")
                .ok()
                .filter(|v| !v.trim().is_empty())
                .or_else(|| {
                    std::env::var("EDITOR")
                        .ok()
                        .filter(|v| !v.trim().is_empty())
                })
                .unwrap_or_else(|| "vi".to_string());
            // `$EDITOR` may hold arguments, e.g. "code --wait".
            let words = crate::lessons::split_args(&editor).unwrap_or_default();
            let Some((program, args)) = words.split_first() else {
                return "$EDITOR is empty".to_string();
            };
            restore_terminal();
            let status = std::process::Command::new(program)
                .args(args)
                .arg(path)
                .status();
            let _ = enable_raw_mode();
            let _ = execute!(stdout(), EnterAlternateScreen, EnableMouseCapture);
            let _ = terminal.clear();
            match status {
                Ok(s) if s.success() => format!("Edited {}; press c to check it", path.display()),
                Ok(s) => format!("{program} ended with {s}"),
                Err(e) => format!(
                    "Could not start the editor `{program}`: {e}. Set $EDITOR, e.g. EDITOR=nano"
                ),
            }
        }
    }
}
