//! Work that goes on in the background while the learner reads: training runs and exercise
//! checks.
//!
//! The [`Lab`] belongs to the app, not to a screen, so runs keep going when the Experiments
//! screen is closed. Every training run is a thread calling [`crate::run::run_one`] with a row
//! hook; the hook sends each epoch's row over a channel, and the event loop calls
//! [`Lab::poll`] between key presses to take the rows in without ever blocking. A run is stopped
//! by setting its `AtomicBool`: the algorithm finishes the current epoch, writes it, and returns.
//!
//! Runs are written exactly as `spinup-tutor run` writes them: the Experiments form builds the
//! same words the command line takes and asks [`crate::run::plan`] for the output directories.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use serde_json::Value as Json;

use super::check::Check;
use super::effects::{self, Effect, Outcome};
pub use super::effects::{gym_ids, GymStatus};
pub use super::msg::{panic_text, Msg, WORKER_PREFIX};
pub use super::series::{value, Axes, Row, PERFORMANCE, X_AXIS};
use crate::algos::RunOptions;
use crate::logx::RowHook;
use crate::plot::{Curve, Figure};
use crate::run::PlannedRun;

/// Where a run is.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    /// Waiting for a free slot (`parallel` runs of an experiment at a time).
    Queued,
    Running,
    /// Finished all its epochs.
    Done,
    /// Stopped by the learner; the finished epochs are kept.
    Stopped,
    Failed(String),
}

/// One training run: one seed of one configuration.
pub struct RunState {
    pub algo: String,
    pub env_name: String,
    pub exp_name: String,
    pub seed: u64,
    pub config: Json,
    pub output_dir: PathBuf,
    /// Epochs the run was asked for.
    pub epochs: usize,
    pub status: RunStatus,
    pub rows: Vec<Row>,
    pub stop: Arc<AtomicBool>,
    pub started: Option<Instant>,
    /// Continue the interrupted run in `output_dir` from its checkpoint instead of starting it.
    pub resume: bool,
    /// Remove an old run's files from `output_dir` first (the learner said to replace it).
    pub replace: bool,
}

/// How many rows a run of `config` writes at most: its `epochs`, or for the planners its
/// `max_sweeps` (value_iteration) or `max_iters` (policy_iteration), which they may stop before.
pub fn planned_epochs(config: &Json) -> usize {
    ["epochs", "max_sweeps", "max_iters"]
        .iter()
        .find_map(|k| config.get(*k).and_then(Json::as_u64))
        .unwrap_or(0) as usize
}

impl RunState {
    /// The interrupted run that `info` describes, to be continued from its checkpoint; `rows`
    /// are the epochs it had finished (they stay on the chart).
    pub fn resuming(info: crate::run::ResumeInfo, rows: Vec<Row>) -> RunState {
        let seed = info.config.get("seed").and_then(Json::as_u64).unwrap_or(0);
        RunState {
            algo: info.algo,
            env_name: info.env_name,
            exp_name: info.exp_name,
            seed,
            config: info.config,
            output_dir: info.dir,
            epochs: info.epochs,
            status: RunStatus::Queued,
            rows,
            stop: Arc::new(AtomicBool::new(false)),
            started: None,
            resume: true,
            replace: false,
        }
    }

    pub fn from_planned(r: PlannedRun) -> RunState {
        let epochs = planned_epochs(&r.config);
        RunState {
            algo: r.algo,
            env_name: r.env_name,
            exp_name: r.exp_name,
            seed: r.seed,
            config: r.config,
            output_dir: r.output_dir,
            epochs,
            status: RunStatus::Queued,
            rows: Vec::new(),
            stop: Arc::new(AtomicBool::new(false)),
            started: None,
            resume: false,
            replace: false,
        }
    }

    /// Whether the learner asked this run to stop.
    pub fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    pub fn is_active(&self) -> bool {
        matches!(self.status, RunStatus::Queued | RunStatus::Running)
    }

    /// The value of a column in the last row.
    pub fn last(&self, column: &str) -> Option<f64> {
        value(self.rows.last()?, column)
    }

    /// The run's curve on `axes`, one point per epoch (for the learning curve: Performance,
    /// `AverageTestEpRet` if logged, else `AverageEpRet`, against `TotalEnvInteracts`).
    pub fn points(&self, axes: &Axes) -> Vec<(f64, f64)> {
        self.rows.iter().filter_map(|r| axes.point(r)).collect()
    }

    /// The learning curve: [`RunState::points`] on [`PERFORMANCE`].
    pub fn performance(&self) -> Vec<(f64, f64)> {
        self.points(&PERFORMANCE)
    }

    /// Seconds per epoch so far: from the `Time` column the algorithms log, else the clock.
    pub fn seconds_per_epoch(&self) -> Option<f64> {
        let n = self.rows.len();
        if n == 0 {
            return None;
        }
        let total = self
            .last("Time")
            .filter(|t| t.is_finite() && *t >= 0.0)
            .or_else(|| self.started.map(|s| s.elapsed().as_secs_f64()))?;
        Some(total / n as f64)
    }

    /// One word for the status, as shown in lists.
    pub fn status_word(&self) -> String {
        match &self.status {
            RunStatus::Queued => "queued".to_string(),
            RunStatus::Running if self.stopping() => "stopping".to_string(),
            RunStatus::Running => "running".to_string(),
            RunStatus::Done => "done".to_string(),
            RunStatus::Stopped => "stopped".to_string(),
            RunStatus::Failed(_) => "failed".to_string(),
        }
    }
}

/// Runs started together: the seeds (and grid variants) of one form launch or "try it" demo.
pub struct Experiment {
    pub title: String,
    /// The equivalent `spinup-tutor run ...` command lines.
    pub commands: Vec<String>,
    pub runs: Vec<RunState>,
    /// How many of its runs may train at once.
    pub parallel: usize,
    /// A note for the learner (e.g. where the plot was saved).
    pub note: Option<String>,
}

impl Experiment {
    pub fn new(title: impl Into<String>, commands: Vec<String>, runs: Vec<RunState>) -> Self {
        Experiment {
            title: title.into(),
            commands,
            runs,
            parallel: 1,
            note: None,
        }
    }

    pub fn is_active(&self) -> bool {
        self.runs.iter().any(RunState::is_active)
    }

    /// Epochs finished and asked for, over all runs.
    pub fn epochs(&self) -> (usize, usize) {
        let done = self.runs.iter().map(|r| r.rows.len()).sum();
        let total = self.runs.iter().map(|r| r.epochs).sum();
        (done, total)
    }

    /// A label for each run's line: the seed when the runs differ only by seed, else the
    /// experiment name (with the seed when there are several per name).
    pub fn labels(&self) -> Vec<String> {
        let names: Vec<&str> = self.runs.iter().map(|r| r.exp_name.as_str()).collect();
        let one_name = names.windows(2).all(|w| w[0] == w[1]);
        self.runs
            .iter()
            .map(|r| {
                let seeds_of_name = names.iter().filter(|n| **n == r.exp_name).count();
                if one_name {
                    format!("seed {}", r.seed)
                } else if seeds_of_name > 1 {
                    format!("{} s{}", r.exp_name, r.seed)
                } else {
                    r.exp_name.clone()
                }
            })
            .collect()
    }

    /// The chart: one line per run, and when all runs share one configuration, a min/max band
    /// over the seeds (attached to the first line).
    /// What the experiment's chart plots, from the columns its runs log (the learning curve
    /// until a run has logged its first epoch).
    pub fn axes(&self) -> Axes {
        self.runs
            .iter()
            .find_map(|r| r.rows.first())
            .map_or(PERFORMANCE, |row| Axes::for_row(row))
    }

    /// One curve per run that has points on [`Experiment::axes`].
    pub fn curves(&self) -> Vec<Curve> {
        let labels = self.labels();
        let axes = self.axes();
        let mut curves: Vec<Curve> = self
            .runs
            .iter()
            .zip(labels)
            .filter_map(|(r, label)| {
                let points = r.points(&axes);
                (!points.is_empty()).then(|| Curve::new(label, points))
            })
            .collect();
        let one_config = self.runs.windows(2).all(|w| w[0].exp_name == w[1].exp_name);
        if curves.len() > 1 && one_config {
            let (lower, upper) = min_max_band(&curves);
            curves[0].lower = lower;
            curves[0].upper = upper;
        }
        curves
    }

    /// The figure written by "save plot": one line per run. When the runs are seeds of one
    /// configuration, the band over the seeds goes with a line of their mean, drawn first and
    /// in the band's colour, so that it does not read as one seed's spread.
    pub fn figure(&self) -> Figure {
        let mut curves = self.curves();
        if curves.len() > 1 && !curves[0].upper.is_empty() {
            let mut mean = Curve::new(
                format!("mean of {} seeds (band: min to max)", curves.len()),
                mean_points(&curves),
            );
            mean.lower = std::mem::take(&mut curves[0].lower);
            mean.upper = std::mem::take(&mut curves[0].upper);
            curves.insert(0, mean);
        }
        let axes = self.axes();
        Figure {
            xaxis: axes.x.to_string(),
            value: axes.y.to_string(),
            curves,
            log_y: axes.log_y,
        }
    }

    /// Estimated time until every run has finished.
    pub fn eta(&self) -> Option<Duration> {
        let rates: Vec<f64> = self
            .runs
            .iter()
            .filter_map(RunState::seconds_per_epoch)
            .collect();
        if rates.is_empty() {
            return None;
        }
        let mean_rate = rates.iter().sum::<f64>() / rates.len() as f64;
        let mut running = 0.0f64;
        let mut queued = 0.0f64;
        for r in &self.runs {
            let left = r.epochs.saturating_sub(r.rows.len()) as f64;
            match r.status {
                RunStatus::Running if !r.stopping() => {
                    let rate = r.seconds_per_epoch().unwrap_or(mean_rate);
                    running = running.max(left * rate);
                }
                RunStatus::Queued => queued += left * mean_rate,
                _ => {}
            }
        }
        if !self.is_active() {
            return None;
        }
        let secs = running + queued / self.parallel.max(1) as f64;
        Some(Duration::from_secs_f64(secs.max(0.0)))
    }

    /// The run whose diagnostics to show by default: the one that logged most recently.
    pub fn latest_run(&self) -> Option<usize> {
        let running = self
            .runs
            .iter()
            .position(|r| r.status == RunStatus::Running && !r.rows.is_empty());
        running.or_else(|| self.runs.iter().rposition(|r| !r.rows.is_empty()))
    }

    /// The directory the experiment's plot is saved in: next to the runs (the parent of the
    /// first run's directory, i.e. `data/EXP_NAME/`).
    pub fn plot_path(&self) -> Option<PathBuf> {
        let first = self.runs.first()?;
        let dir = first
            .output_dir
            .parent()
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
        let name = crate::run::grid::valid_str(&first.exp_name);
        Some(dir.join(format!("{name}_performance.png")))
    }
}

/// The `(x, y)` points of a line.
pub type Points = Vec<(f64, f64)>;

/// Point-by-point minimum and maximum over the curves, at each epoch index that every curve
/// has reached (x is the mean of their x values there).
pub fn min_max_band(curves: &[Curve]) -> (Points, Points) {
    let n = curves.iter().map(|c| c.points.len()).min().unwrap_or(0);
    let mut lower = Vec::with_capacity(n);
    let mut upper = Vec::with_capacity(n);
    for i in 0..n {
        let pts: Vec<(f64, f64)> = curves.iter().map(|c| c.points[i]).collect();
        let x = pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64;
        let lo = pts.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
        let hi = pts.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
        lower.push((x, lo));
        upper.push((x, hi));
    }
    (lower, upper)
}

/// Point-by-point mean over the curves, at each epoch index that every curve has reached (the
/// points of [`min_max_band`]).
pub fn mean_points(curves: &[Curve]) -> Points {
    let n = curves.iter().map(|c| c.points.len()).min().unwrap_or(0);
    (0..n)
        .map(|i| {
            let k = curves.len() as f64;
            let x = curves.iter().map(|c| c.points[i].0).sum::<f64>() / k;
            let y = curves.iter().map(|c| c.points[i].1).sum::<f64>() / k;
            (x, y)
        })
        .collect()
}

/// All background work.
pub struct Lab {
    /// Where new runs are written and past runs are looked for (`data`, as for `run`).
    pub data_dir: PathBuf,
    pub experiments: Vec<Experiment>,
    /// The latest check of each exercise, by id.
    pub checks: BTreeMap<String, Check>,
    gym: GymStatus,
    /// A probe of Gymnasium is under way.
    gym_probing: bool,
    /// The status was set by hand ([`Lab::set_gym`]): never probe.
    gym_fixed: bool,
    /// Effects sent to worker threads and not answered yet.
    effects_pending: usize,
    /// Answers of effects for the app to hand on ([`Lab::take_outcomes`]).
    outcomes: Vec<Outcome>,
    tx: Sender<Msg>,
    rx: Receiver<Msg>,
    /// Set when something changed that the past-runs list should pick up.
    pub data_changed: bool,
    /// The `spinup-tutor` program that checks, hints and resets exercises (`None`: exercises
    /// cannot be checked, as in tests; the TUI sets it to itself).
    pub tutor_exe: Option<PathBuf>,
    /// The folder holding `exercises/` (see [`super::grading::workspace_dir`]).
    pub workspace: PathBuf,
    /// The grader's progress file, `exercises.json` (`None`: none is read, as in tests; the
    /// TUI sets it to the grader's).
    pub exercise_state: Option<PathBuf>,
}

impl Default for Lab {
    fn default() -> Self {
        Lab::new(PathBuf::from(crate::paths::DEFAULT_DATA_DIR))
    }
}

impl Lab {
    /// Whether a run of this session is training in `dir` right now.
    pub fn is_training_in(&self, dir: &Path) -> bool {
        let same = |a: &Path| {
            a == dir || matches!((a.canonicalize(), dir.canonicalize()), (Ok(x), Ok(y)) if x == y)
        };
        self.experiments
            .iter()
            .flat_map(|e| &e.runs)
            .any(|r| r.status == RunStatus::Running && same(&r.output_dir))
    }

    pub fn new(data_dir: PathBuf) -> Lab {
        let (tx, rx) = channel();
        Lab {
            data_dir,
            experiments: Vec::new(),
            checks: BTreeMap::new(),
            gym: GymStatus::Unknown,
            gym_probing: false,
            gym_fixed: false,
            effects_pending: 0,
            outcomes: Vec::new(),
            tx,
            rx,
            data_changed: false,
            tutor_exe: None,
            workspace: super::grading::workspace_dir(),
            exercise_state: None,
        }
    }

    /// A sender for background threads.
    pub fn sender(&self) -> Sender<Msg> {
        self.tx.clone()
    }

    /// Whether any run or check is still going.
    pub fn is_active(&self) -> bool {
        self.experiments.iter().any(Experiment::is_active)
            || self.checks.values().any(Check::is_running)
    }

    /// Runs queued or training.
    pub fn active_runs(&self) -> usize {
        self.experiments
            .iter()
            .flat_map(|e| &e.runs)
            .filter(|r| r.is_active())
            .count()
    }

    /// Add an experiment and start its first runs; returns its index.
    pub fn launch(&mut self, exp: Experiment) -> usize {
        self.experiments.push(exp);
        self.schedule();
        self.experiments.len() - 1
    }

    /// Add an experiment without starting anything (for tests and fixtures).
    pub fn push_experiment(&mut self, exp: Experiment) -> usize {
        self.experiments.push(exp);
        self.experiments.len() - 1
    }

    /// Ask a run to stop after its current epoch (a queued run is simply not started).
    pub fn stop(&mut self, exp: usize, run: Option<usize>) {
        let Some(e) = self.experiments.get_mut(exp) else {
            return;
        };
        for (i, r) in e.runs.iter_mut().enumerate() {
            if run.is_some_and(|k| k != i) {
                continue;
            }
            r.stop.store(true, Ordering::Relaxed);
            if r.status == RunStatus::Queued {
                r.status = RunStatus::Stopped;
            }
        }
    }

    /// Stop everything (on quit): runs end after their epoch, checks are killed.
    pub fn stop_all(&mut self) {
        for i in 0..self.experiments.len() {
            self.stop(i, None);
        }
        for c in self.checks.values_mut() {
            c.kill();
        }
    }

    /// Take in every message that has arrived, without waiting. Returns whether anything
    /// changed (then the screen needs a redraw).
    pub fn poll(&mut self) -> bool {
        let mut changed = false;
        while let Ok(msg) = self.rx.try_recv() {
            changed = true;
            self.take(msg);
        }
        for c in self.checks.values_mut() {
            changed |= c.poll_exit();
        }
        if changed {
            self.schedule();
        }
        changed
    }

    /// Apply one message.
    pub fn take(&mut self, msg: Msg) {
        match msg {
            Msg::Row { exp, run, row } => {
                if let Some(r) = self.run_mut(exp, run) {
                    r.rows.push(row);
                }
            }
            Msg::Done { exp, run, result } => {
                if let Some(r) = self.run_mut(exp, run) {
                    r.status = match result {
                        Err(e) => RunStatus::Failed(e),
                        Ok(()) if r.stopping() && r.rows.len() < r.epochs => RunStatus::Stopped,
                        Ok(()) => RunStatus::Done,
                    };
                }
                self.data_changed = true;
            }
            Msg::Check(m) => {
                if let Some(c) = self.checks.get_mut(&m.id) {
                    c.take(m);
                }
            }
            Msg::Effect(outcome) => {
                self.effects_pending = self.effects_pending.saturating_sub(1);
                match outcome {
                    Outcome::Gym(status) => {
                        self.gym_probing = false;
                        if !self.gym_fixed {
                            self.gym = status;
                        }
                    }
                    other => self.outcomes.push(other),
                }
            }
        }
    }

    /// Run blocking work on a worker thread; its [`Outcome`] comes back through the channel
    /// (see [`super::effects`]).
    pub fn spawn_effect(&mut self, effect: Effect) {
        let tx = self.tx.clone();
        let spawned = std::thread::Builder::new()
            .name(format!("{WORKER_PREFIX}-effect"))
            .spawn(move || {
                let outcome =
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| effects::run(effect)))
                        .unwrap_or_else(|p| {
                            Outcome::Status(format!("internal error: {}", panic_text(&p)))
                        });
                let _ = tx.send(Msg::Effect(outcome));
            });
        match spawned {
            Ok(_) => self.effects_pending += 1,
            Err(e) => self
                .outcomes
                .push(Outcome::Status(format!("could not start a thread: {e}"))),
        }
    }

    /// Effects not answered yet.
    pub fn effects_pending(&self) -> usize {
        self.effects_pending
    }

    /// The answers of effects that arrived since the last call, oldest first.
    pub fn take_outcomes(&mut self) -> Vec<Outcome> {
        std::mem::take(&mut self.outcomes)
    }

    fn run_mut(&mut self, exp: usize, run: usize) -> Option<&mut RunState> {
        self.experiments.get_mut(exp)?.runs.get_mut(run)
    }

    /// Start queued runs while their experiment has free slots.
    fn schedule(&mut self) {
        let tx = self.tx.clone();
        for (ei, e) in self.experiments.iter_mut().enumerate() {
            let mut running = e
                .runs
                .iter()
                .filter(|r| r.status == RunStatus::Running)
                .count();
            for (ri, r) in e.runs.iter_mut().enumerate() {
                if running >= e.parallel.max(1) {
                    break;
                }
                if r.status == RunStatus::Queued {
                    start_run(tx.clone(), ei, ri, r);
                    running += 1;
                }
            }
        }
    }

    /// Find out (again) whether Gymnasium works, on a worker thread: when a screen that needs
    /// it opens, since the learner may have installed it meanwhile. The last answer stays in
    /// [`Lab::gym`] until the new one arrives.
    pub fn refresh_gym(&mut self) {
        if self.gym_fixed || self.gym_probing {
            return;
        }
        self.gym_probing = true;
        self.spawn_effect(Effect::ProbeGym);
    }

    /// The Gymnasium status as last found out.
    pub fn gym(&self) -> GymStatus {
        self.gym.clone()
    }

    /// Set the Gymnasium status (tests use this to avoid starting Python).
    pub fn set_gym(&mut self, status: GymStatus) {
        self.gym_fixed = true;
        self.gym = status;
    }
}

/// Start one run in a thread. Its rows and its end come back as [`Msg`]s.
fn start_run(tx: Sender<Msg>, exp: usize, run: usize, r: &mut RunState) {
    let hook_tx = tx.clone();
    let hook: RowHook = Box::new(move |row: &[(String, f64)]| {
        // The app may be gone (quitting): then nobody needs the row.
        let _ = hook_tx.send(Msg::Row {
            exp,
            run,
            row: row.to_vec(),
        });
    });
    let opts = RunOptions {
        output_dir: Some(r.output_dir.clone()),
        exp_name: r.exp_name.clone(),
        verbose: false,
        stop: Some(Arc::clone(&r.stop)),
        hooks: vec![hook],
    };
    let (algo, env_name, config) = (r.algo.clone(), r.env_name.clone(), r.config.clone());
    let resume = r.resume.then(|| r.output_dir.clone());
    let replace = r.replace.then(|| r.output_dir.clone());
    let spawned = std::thread::Builder::new()
        .name(format!("{WORKER_PREFIX}-{exp}-{run}"))
        .spawn(move || {
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                // Replacing: the old run's files go first, so no old model is left beside
                // the new run.
                if let Some(dir) = &replace {
                    crate::run::clear_run_dir(dir)
                        .map_err(|e| e.context("cannot replace the old run"))?;
                }
                match &resume {
                    Some(dir) => crate::run::resume(dir, opts),
                    None => crate::run::run_one(&algo, &env_name, &config, opts),
                }
            }));
            let result = match outcome {
                Ok(Ok(_)) => Ok(()),
                Ok(Err(e)) => Err(format!("{e:#}")),
                Err(panic) => Err(format!("internal error: {}", panic_text(&panic))),
            };
            let _ = tx.send(Msg::Done { exp, run, result });
        });
    match spawned {
        Ok(_) => {
            r.status = RunStatus::Running;
            r.started = Some(Instant::now());
        }
        Err(e) => r.status = RunStatus::Failed(format!("could not start a thread: {e}")),
    }
}

/// `1h 02m`, `3m 05s`, `42s`.
pub fn format_duration(d: Duration) -> String {
    let s = d.as_secs();
    if s >= 3600 {
        format!("{}h {:02}m", s / 3600, s % 3600 / 60)
    } else if s >= 60 {
        format!("{}m {:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tui::check::{CheckState, Item};

    fn run_with_rows(seed: u64, rets: &[f64]) -> RunState {
        let mut r = RunState::from_planned(PlannedRun {
            algo: "ppo".into(),
            exp_name: "cmd_ppo".into(),
            env_name: "CartPole-v1".into(),
            seed,
            config: serde_json::json!({"epochs": 4}),
            output_dir: PathBuf::from(format!("data/cmd_ppo/cmd_ppo_s{seed}")),
        });
        for (i, v) in rets.iter().enumerate() {
            r.rows.push(vec![
                ("Epoch".into(), i as f64),
                ("AverageEpRet".into(), *v),
                (X_AXIS.into(), (i as f64 + 1.0) * 1000.0),
                ("Time".into(), (i as f64 + 1.0) * 2.0),
            ]);
        }
        r.status = RunStatus::Running;
        r
    }

    #[test]
    fn a_running_run_is_found_by_its_directory() {
        let mut lab = Lab::new(PathBuf::from("data"));
        let mut done = run_with_rows(10, &[1.0]);
        done.status = RunStatus::Done;
        lab.experiments.push(Experiment::new(
            "t",
            vec![],
            vec![run_with_rows(0, &[1.0]), done],
        ));
        assert!(lab.is_training_in(Path::new("data/cmd_ppo/cmd_ppo_s0")));
        assert!(!lab.is_training_in(Path::new("data/cmd_ppo/cmd_ppo_s10")));
        assert!(!lab.is_training_in(Path::new("data/other/other_s0")));
    }

    #[test]
    fn curves_band_and_eta() {
        let exp = Experiment::new(
            "t",
            vec![],
            vec![run_with_rows(0, &[1.0, 3.0]), run_with_rows(10, &[2.0])],
        );
        let c = exp.curves();
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].label, "seed 0");
        assert_eq!(c[0].points, vec![(1000.0, 1.0), (2000.0, 3.0)]);
        assert_eq!(c[0].lower, vec![(1000.0, 1.0)]);
        assert_eq!(c[0].upper, vec![(1000.0, 2.0)]);
        // 2 s per epoch; run 0 has 2 epochs left, run 1 has 3: the longer one decides.
        assert_eq!(exp.eta(), Some(Duration::from_secs(6)));
        assert_eq!(exp.epochs(), (3, 8));
        assert_eq!(
            exp.plot_path(),
            Some(PathBuf::from("data/cmd_ppo/cmd_ppo_performance.png"))
        );
    }

    #[test]
    fn the_saved_figures_band_goes_with_the_mean_over_seeds() {
        let exp = Experiment::new(
            "t",
            vec![],
            vec![
                run_with_rows(0, &[1.0, 3.0]),
                run_with_rows(10, &[2.0, 5.0]),
                run_with_rows(20, &[6.0]),
            ],
        );
        let fig = exp.figure();
        assert_eq!(fig.curves.len(), 4, "the mean, then one line per seed");
        let mean = &fig.curves[0];
        assert!(mean.label.starts_with("mean of 3 seeds"), "{}", mean.label);
        assert_eq!(mean.points, vec![(1000.0, 3.0)]);
        assert_eq!(mean.lower, vec![(1000.0, 1.0)]);
        assert_eq!(mean.upper, vec![(1000.0, 6.0)]);
        for seed in &fig.curves[1..] {
            assert!(
                seed.lower.is_empty() && seed.upper.is_empty(),
                "{} has a band",
                seed.label
            );
        }
        // One run alone: no mean, no band.
        let one = Experiment::new("t", vec![], vec![run_with_rows(0, &[1.0, 3.0])]);
        let fig = one.figure();
        assert_eq!(fig.curves.len(), 1);
        assert!(fig.curves[0].upper.is_empty());
    }

    #[test]
    fn stop_marks_queued_runs_stopped() {
        let mut lab = Lab::default();
        let mut r = run_with_rows(0, &[]);
        r.status = RunStatus::Queued;
        let i = lab.push_experiment(Experiment::new("t", vec![], vec![r]));
        lab.stop(i, None);
        assert_eq!(lab.experiments[i].runs[0].status, RunStatus::Stopped);
        assert!(!lab.is_active());
    }

    #[test]
    fn durations() {
        assert_eq!(format_duration(Duration::from_secs(42)), "42s");
        assert_eq!(format_duration(Duration::from_secs(185)), "3m 05s");
        assert_eq!(format_duration(Duration::from_secs(3720)), "1h 02m");
    }

    /// A stand-in for `spinup-tutor`: `check ID --json` asks one question on stdout, reads the
    /// answer from stdin and reports it, as the real grader does.
    #[cfg(unix)]
    #[test]
    fn questions_are_answered_on_the_checkers_stdin() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let exe = dir.path().join("fake-tutor");
        let script = r#"#!/bin/sh
echo '{"type":"question","id":0,"question":"Which?","choices":["x","y","z"]}'
read answer
echo "got $answer for $2"
echo '{"type":"answer","id":0,"choice":1,"correct":true,"message":"right"}'
echo '{"type":"verdict","passed":true,"message":"PASSED"}'
"#;
        std::fs::write(&exe, script).unwrap_or_else(|e| panic!("{e}"));
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755))
            .unwrap_or_else(|e| panic!("{e}"));
        let mut lab = Lab::default();
        lab.checks.insert(
            "2.1".into(),
            Check::start(&exe, "2.1", None, 0, false, lab.sender()),
        );
        let deadline = Instant::now() + std::time::Duration::from_secs(20);
        let mut answered = false;
        loop {
            lab.poll();
            let c = lab
                .checks
                .get_mut("2.1")
                .unwrap_or_else(|| panic!("no check"));
            if !answered && c.open_question().is_some() {
                c.answer(1).unwrap_or_else(|e| panic!("{e}"));
                answered = true;
            }
            if c.verdict.is_some() && !c.is_running() {
                break;
            }
            assert!(Instant::now() < deadline, "the fake check did not finish");
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let c = &lab.checks["2.1"];
        assert!(c.passed());
        assert_eq!(c.questions[0].answer, Some((Some(1), true, "right".into())));
        // Lines that are not JSON are shown as text: here, what the checker read.
        let said = |i: &Item| match i {
            Item::Text(l) => l
                .spans
                .iter()
                .map(|s| s.content.as_ref())
                .collect::<String>(),
            _ => String::new(),
        };
        assert!(
            c.items
                .iter()
                .any(|i| said(i) == r#"got {"answer": 1} for 2.1"#),
            "{:?}",
            c.items
        );
        assert_eq!(c.state, CheckState::Exited(Some(0)));
    }
}
