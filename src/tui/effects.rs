//! Work a key asks for that may block: writing a PNG, reading the past runs, reading a
//! checkpoint, running `spinup-tutor hint|reset|solution`, starting Python to look for
//! Gymnasium.
//!
//! A key handler never does such work itself. It returns [`super::Action::Run`] with an
//! [`Effect`]; the app hands it to the lab (`Lab::spawn_effect` (in `jobs`)), which runs
//! [`run`] on a worker thread and sends the [`Outcome`] back through the message channel. The
//! app takes it in between key presses ([`super::App::tick`]) and gives it to the screen it is
//! for. So the UI thread never waits on the disk, another program or Python.

use std::path::PathBuf;

use super::grading;
use super::history::{self, Scan};
use super::series::Row;
use crate::plot::Figure;
use crate::run::{PlannedRun, ResumeInfo};
use crate::text::first_line;

/// Blocking work for a worker thread.
#[derive(Debug, Clone)]
pub enum Effect {
    /// Write a chart as a PNG.
    SavePlot { path: PathBuf, figure: Figure },
    /// Look for runs in the data directory (`say`: tell the learner how many were found).
    ScanPast { data_dir: PathBuf, say: bool },
    /// Read the checkpoint of the run in `dir` to resume it; `rows` are the epochs its chart
    /// shows (those up to the checkpoint stay on the resumed run's chart).
    Resume { dir: PathBuf, rows: Vec<Row> },
    /// Run `EXE hint|reset|solution ID` (the grader writes its own progress file).
    Tutor {
        exe: PathBuf,
        id: String,
        command: TutorCommand,
    },
    /// Find out whether Gymnasium (and MuJoCo) can be used: starts Python the first time.
    ProbeGym,
    /// Plan the runs of `spinup-tutor run WORDS...` (a Gymnasium environment is made to check
    /// it, which starts Python).
    PlanRuns { words: Vec<String> },
}

/// The grader's commands the Exercises screen runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TutorCommand {
    Hint,
    Reset,
    Solution,
}

/// Whether the Gymnasium bridge can be used.
#[derive(Debug, Clone, PartialEq)]
pub enum GymStatus {
    /// Not asked yet, or still finding out.
    Unknown,
    /// Gymnasium works; the ids to offer (MuJoCo ones only when MuJoCo is installed).
    Available(Vec<String>),
    Unavailable(String),
}

/// What an [`Effect`] came to.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// A message for the footer (a PNG saved, or why not; why a run cannot be resumed).
    Status(String),
    /// The runs found in a data directory (`say`: tell the learner how many).
    Scanned { scan: Scan, say: bool },
    /// An interrupted run that can be resumed, with the epochs to keep on its chart.
    Resume { info: ResumeInfo, rows: Vec<Row> },
    /// A grader command's output (`Err`: what it said when it failed).
    Tutor {
        id: String,
        command: TutorCommand,
        result: Result<String, String>,
    },
    /// The Gymnasium bridge's status, just found out.
    Gym(GymStatus),
    /// The runs of a launch, planned (`Err`: the command line's message), and its words.
    Planned {
        plan: Result<(Vec<PlannedRun>, usize), String>,
        words: Vec<String>,
    },
}

/// Do the work (blocking) and say how it went.
pub fn run(effect: Effect) -> Outcome {
    match effect {
        Effect::SavePlot { path, figure } => match crate::plot::write_figure(&path, &figure) {
            Ok(()) => Outcome::Status(format!("Saved {}", path.display())),
            Err(err) => Outcome::Status(format!("Could not save the plot: {err:#}")),
        },
        Effect::ScanPast { data_dir, say } => Outcome::Scanned {
            scan: history::scan_dir(&data_dir),
            say,
        },
        Effect::Resume { dir, rows } => resume(dir, rows),
        Effect::Tutor { exe, id, command } => {
            let result = match command {
                TutorCommand::Hint => grading::hint(&exe, &id),
                TutorCommand::Reset => grading::reset(&exe, &id),
                TutorCommand::Solution => grading::solution(&exe, &id),
            };
            Outcome::Tutor {
                id,
                command,
                result,
            }
        }
        Effect::ProbeGym => Outcome::Gym(probe_gym()),
        Effect::PlanRuns { words } => {
            let plan = crate::run::parse_run_args(&words)
                .map_err(|e| e.to_string())
                .and_then(|cmd| {
                    let runs = crate::run::plan(&cmd).map_err(|e| e.to_string())?;
                    Ok((runs, cmd.parallel))
                });
            Outcome::Planned { plan, words }
        }
    }
}

fn resume(dir: PathBuf, mut rows: Vec<Row>) -> Outcome {
    let info = match crate::run::resume_info(&dir) {
        Ok(info) => info,
        Err(err) => {
            return Outcome::Status(format!(
                "Cannot resume: {}",
                first_line(&format!("{err:#}"))
            ))
        }
    };
    if info.finished() {
        return Outcome::Status(format!(
            "{} finished all its {} epochs: nothing to resume",
            info.exp_name, info.epochs
        ));
    }
    // The chart keeps the epochs the checkpoint has (read from progress.txt when the caller
    // has none, as when a launch continues the run in its way).
    if rows.is_empty() {
        rows = crate::plot::read_progress(dir.join("progress.txt"))
            .map(|p| {
                p.rows
                    .iter()
                    .map(|r| p.columns.iter().cloned().zip(r.iter().copied()).collect())
                    .collect()
            })
            .unwrap_or_default();
    }
    rows.truncate(info.epochs_done);
    Outcome::Resume { info, rows }
}

/// Ask the Gymnasium bridge, afresh each time (the learner may have installed it meanwhile).
#[cfg(feature = "gymnasium")]
fn probe_gym() -> GymStatus {
    match crate::env::gym::recheck() {
        Err(e) => GymStatus::Unavailable(e),
        Ok(mujoco) => GymStatus::Available(gym_ids(mujoco)),
    }
}

#[cfg(not(feature = "gymnasium"))]
fn probe_gym() -> GymStatus {
    GymStatus::Unavailable("this spinup-tutor was built without the Gymnasium bridge".to_string())
}

/// Gymnasium ids offered in the form when the bridge works.
pub fn gym_ids(mujoco: bool) -> Vec<String> {
    let mut ids = vec!["gym:CartPole-v1".to_string(), "gym:Pendulum-v1".to_string()];
    if mujoco {
        ids.extend(crate::lessons::MUJOCO_ENVS.iter().map(|s| s.to_string()));
    }
    ids
}
