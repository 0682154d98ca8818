//! Turning the form, or a lesson's "try it" demo, into runs for the lab: the plan, the
//! question before replacing old runs, and the short texts that describe a plan or its problems.

use std::path::{Path, PathBuf};

use super::state::{Experiments, Pending, Tab};
use crate::lessons::TryIt;
use crate::run::PlannedRun;
use crate::text::first_line;
use crate::text::quote_words;
use crate::tui::effects::Effect;
use crate::tui::form::Problem;
use crate::tui::jobs::{Experiment, Lab, RunState};
use crate::tui::{Action, Ctx};

impl Experiments {
    /// Plan the form's runs and launch them, or ask first if they would replace old runs. A
    /// Gymnasium environment is made to check it, which starts Python: that plan is made on a
    /// worker thread and comes back to [`Experiments::planned`].
    pub(super) fn launch(&mut self, ctx: &mut Ctx<'_>) -> Action {
        let data_dir = ctx.lab.data_dir.clone();
        let env = self.form.get("env").unwrap_or("").trim().to_string();
        if !crate::env::native::is_native(&env) {
            self.validate(&data_dir);
            if let Err(problems) = &self.check {
                return Action::Status(format!("Cannot launch: {}", problems_summary(problems)));
            }
            let Ok(words) = self.form.words(&data_dir) else {
                return Action::Status("Cannot launch: the form has a problem".to_string());
            };
            self.planning = Some(env);
            return Action::Run(Effect::PlanRuns { words });
        }
        let planned = self.form.plan(&data_dir);
        let words = self.form.words(&data_dir).unwrap_or_default();
        match planned {
            Ok(plan) => self.planned(Ok(plan), words, ctx.lab),
            Err(problems) => {
                let msg = format!("Cannot launch: {}", problems_summary(&problems));
                self.check = Err(problems);
                Action::Status(msg)
            }
        }
    }

    /// Go on with a launch once its runs are planned (`words`: the command line's words).
    pub fn planned(
        &mut self,
        plan: Result<(Vec<PlannedRun>, usize), String>,
        words: Vec<String>,
        lab: &mut Lab,
    ) -> Action {
        self.planning = None;
        let (runs, parallel) = match plan {
            Ok(p) => p,
            Err(message) => {
                let problem = Problem {
                    key: Some("env".to_string()),
                    message,
                };
                let msg = format!("Cannot launch: {}", first_line(&problem.message));
                self.check = Err(vec![problem]);
                return Action::Status(msg);
            }
        };
        let command = format!("spinup-tutor run {}", quote_words(&words));
        // What each run in the way is decides what the question offers: continuing it only
        // when it is unfinished (the command line's test, which reads checkpoint headers only).
        let existing: Vec<(PathBuf, crate::run::TakenRun)> = runs
            .iter()
            .map(|r| r.output_dir.clone())
            .filter(|d| crate::run::holds_run(d))
            .map(|d| {
                let taken = crate::run::taken_run(&d);
                (d, taken)
            })
            .collect();
        let pending = Pending {
            runs,
            parallel,
            command,
            existing,
        };
        if pending.existing.is_empty() {
            self.start(pending, lab)
        } else {
            self.confirm = Some(pending);
            Action::None
        }
    }

    pub(super) fn start(&mut self, p: Pending, lab: &mut Lab) -> Action {
        let n = p.runs.len();
        let title = experiment_title(&p.runs, self.form.get("exp_name"));
        // Replacing: each run's thread removes the old run's files before it trains, so no
        // old model is left beside the new run.
        let runs = p
            .runs
            .into_iter()
            .map(|r| {
                let replace = p.existing.iter().any(|(d, _)| *d == r.output_dir);
                let mut run = RunState::from_planned(r);
                run.replace = replace;
                run
            })
            .collect();
        let mut exp = Experiment::new(title, vec![p.command], runs);
        exp.parallel = p.parallel;
        self.selected = lab.launch(exp);
        self.seed_view = None;
        self.tab = Tab::Runs;
        Action::Status(format!(
            "Started {n} run{}: the chart fills in after each epoch; keep reading meanwhile",
            if n == 1 { "" } else { "s" }
        ))
    }
}

/// "2 runs → data/cmd_ppo/cmd_ppo_s0, data/cmd_ppo/cmd_ppo_s10".
pub(super) fn plan_summary(runs: &[PlannedRun]) -> String {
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

/// A problem as short as a field's row can show it: the first line, without the algorithm's
/// name in front ("ppo: ") and the pointer to `--help` at the end (the Errors block has both).
pub(super) fn row_note(message: &str) -> &str {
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
pub(super) fn problems_summary(problems: &[Problem]) -> String {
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

/// A lesson's "try it" demo as an experiment of the lab: its runs planned by
/// [`crate::tryit::plan`], queued, two at a time when it compares settings.
pub fn tryit_experiment(t: &TryIt, data_dir: &Path) -> Result<Experiment, String> {
    let plan = crate::tryit::plan(t, data_dir)?;
    let runs: Vec<RunState> = plan.runs.into_iter().map(RunState::from_planned).collect();
    let mut exp = Experiment::new(t.title.clone(), plan.commands, runs);
    exp.parallel = plan.parallel;
    Ok(exp)
}

impl Experiments {
    /// Check the form as `spinup-tutor run` would; called after every change, each key typed
    /// into a field included. Gymnasium environments are only checked on launch (making one
    /// starts Python); an id that is not native while Gymnasium cannot be used is refused at
    /// once, with the command line's message listing the native environments.
    pub(super) fn validate(&mut self, data_dir: &Path) {
        let env = self.form.get("env").unwrap_or("").trim().to_string();
        if crate::env::native::is_native(&env) {
            self.check = self
                .form
                .plan(data_dir)
                .map(|(runs, _)| plan_summary(&runs));
            return;
        }
        let env_problem = self.env_problem(&env);
        self.check = match (self.form.plan_without_env(data_dir), env_problem) {
            (Ok(()), None) => Ok(format!(
                "{env} is checked when you launch (it is made by Gymnasium in Python)"
            )),
            (Ok(()), Some(p)) => Err(vec![p]),
            (Err(mut problems), p) => {
                problems.splice(0..0, p);
                Err(problems)
            }
        };
    }
}

#[cfg(test)]
mod tests {
    use super::row_note;

    #[test]
    fn a_row_note_drops_the_algorithm_and_the_help_pointer() {
        assert_eq!(
            row_note("ppo: --epochs 0: not a valid value (a whole number >= 1 expected). See `spinup-tutor run ppo --help`."),
            "--epochs 0: not a valid value (a whole number >= 1 expected)"
        );
        assert_eq!(
            row_note("--gamma must be between 0 and 1, got 1.5"),
            "--gamma must be between 0 and 1, got 1.5"
        );
        assert_eq!(row_note("empty; type a value"), "empty; type a value");
        assert_eq!(
            row_note("Seeds: 1 x is not a number\nmore"),
            "Seeds: 1 x is not a number"
        );
    }
}
