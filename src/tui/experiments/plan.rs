//! Turning the form, or a lesson's "try it" demo, into runs for the lab: the plan, the
//! question before replacing old runs, and the short texts that describe a plan or its problems.

use std::path::{Path, PathBuf};

use super::state::{Experiments, Pending, Tab};
use crate::lessons::TryIt;
use crate::run::PlannedRun;
use crate::text::first_line;
use crate::tui::form::Problem;
use crate::tui::jobs::{Experiment, RunState};
use crate::tui::{Action, Ctx};

impl Experiments {
    /// Plan the form's runs and launch them, or ask first if they would replace old runs.
    pub(super) fn launch(&mut self, ctx: &mut Ctx<'_>) -> Action {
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

    pub(super) fn start(&mut self, p: Pending, ctx: &mut Ctx<'_>) -> Action {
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
