//! The Experiments screen's state: the tabs, the form and its last check, the selection in
//! each tab, and how the screen follows the lab (Gymnasium's answer, new past runs).

use std::path::PathBuf;

use super::{FOOTER_NEW, FOOTER_PAST, FOOTER_RUNS, INFO_MIN_HEIGHT};
use crate::run::{PlannedRun, ResumeInfo, TakenRun};
use crate::tui::effects::Effect;
use crate::tui::form::{Form, Problem};
use crate::tui::history::{self, History};
use crate::tui::jobs::{GymStatus, Lab};
use crate::tui::{Action, Ctx, ExpView};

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
    pub(super) const ALL: [Tab; 3] = [Tab::New, Tab::Runs, Tab::Past];

    pub(super) fn index(self) -> usize {
        Tab::ALL.iter().position(|t| *t == self).unwrap_or(0)
    }
}

/// A launch waiting for "yes, overwrite those folders".
#[derive(Debug, Clone)]
pub struct Pending {
    pub runs: Vec<PlannedRun>,
    pub parallel: usize,
    pub command: String,
    /// The runs already in the planned runs' folders, each with what it is.
    pub existing: Vec<(PathBuf, TakenRun)>,
}

impl Pending {
    /// The run in the way when it is the only one and unfinished: the launch can continue it
    /// instead (as `--resume` would), which a finished run cannot.
    pub fn resumable(&self) -> Option<&ResumeInfo> {
        match self.existing.as_slice() {
            [(_, TakenRun::Unfinished(info))] => Some(info),
            _ => None,
        }
    }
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
    /// The Runs tab shows the value maps of the selected experiment's runs (`v`).
    pub value_map: bool,
    /// First column in view of the diagnostics over epochs (`d`).
    pub diag_scroll: usize,
    pub history: History,
    /// Past runs: chart over the whole pane.
    pub zoom: bool,
    /// Past runs: the box with the reasons some runs could not be read is open.
    pub problems_open: bool,
    /// The `/` prompt, while typing.
    pub search: Option<String>,
    pub confirm: Option<Pending>,
    /// A launch waiting for its plan: the Gymnasium environment being made to check it.
    pub planning: Option<String>,
    pub(super) envs: Vec<String>,
    /// The Gymnasium status the environment list was made for.
    pub(super) gym_used: GymStatus,
    pub(super) form_height: usize,
    /// Rows of the information box below the form (narrow screens; set by `layout`).
    pub(super) info_height: u16,
    pub(super) past_height: usize,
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
        lab.refresh_gym();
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
            value_map: false,
            diag_scroll: 0,
            history: History::default(),
            zoom: false,
            problems_open: false,
            search: None,
            confirm: None,
            planning: None,
            envs,
            gym_used: gym,
            form_height: 10,
            info_height: INFO_MIN_HEIGHT,
            past_height: 10,
        };
        e.validate(&lab.data_dir);
        e
    }

    /// Back on screen after being left: the form as the learner left it, checked again
    /// (runs may have been written into its folders meanwhile), and Gymnasium asked again.
    pub fn reopen(&mut self, lab: &mut Lab) {
        lab.refresh_gym();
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

    /// Switch to what `view` asks for; the Past runs tab asks for the runs to be read.
    pub fn show(&mut self, view: ExpView, ctx: &mut Ctx<'_>) -> Action {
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
            ExpView::Past => return self.set_tab(Tab::Past, ctx),
        }
        Action::None
    }

    /// Show a tab; the Past runs tab asks for the runs to be read again.
    pub(super) fn set_tab(&mut self, tab: Tab, ctx: &mut Ctx<'_>) -> Action {
        self.tab = tab;
        self.zoom = false;
        if tab != Tab::Past {
            return Action::None;
        }
        ctx.lab.data_changed = false;
        Action::Run(Effect::ScanPast {
            data_dir: ctx.lab.data_dir.clone(),
            say: false,
        })
    }

    /// The problem with a non-native environment id while Gymnasium cannot be used.
    pub(super) fn env_problem(&self, env: &str) -> Option<Problem> {
        let why = match &self.gym_used {
            GymStatus::Unavailable(why) => why,
            _ => return None,
        };
        let mut message = crate::env::native::unknown_id(env).to_string();
        message.push_str(&format!(
            "\nGymnasium cannot be used here: {}",
            crate::text::first_line(why)
        ));
        Some(Problem {
            key: Some("env".to_string()),
            message,
        })
    }

    /// Select an exercise-independent search hit.
    pub(super) fn find(&mut self, query: &str, ctx: &Ctx<'_>) -> Action {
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
