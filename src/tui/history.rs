//! Past runs: every `progress.txt` under the data directory, grouped by experiment name, and
//! the comparison chart of the runs the learner selects.
//!
//! Finding and reading runs is [`crate::plot`]'s job ([`find_run_dirs`], [`read_progress`],
//! [`read_exp_name`]); the comparison uses [`build_figure`] like `spinup-tutor plot`: one line per
//! experiment (the mean over its selected seeds) with a ±1 standard deviation band.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use super::series::{Axes, PERFORMANCE};
use crate::plot::{
    build_figure, find_run_dirs, read_exp_name, read_progress, Curve, Estimator, Figure, Progress,
    Run,
};

/// One past run.
#[derive(Debug, Clone)]
pub struct PastRun {
    pub dir: PathBuf,
    pub exp_name: String,
    pub progress: Progress,
    /// The epochs the run was asked for (`epochs` in its `config.json`), if it says.
    pub epochs: Option<usize>,
}

impl PastRun {
    /// The last Performance value, if any.
    pub fn last_performance(&self) -> Option<f64> {
        self.progress
            .column(crate::plot::PERFORMANCE)?
            .into_iter()
            .rev()
            .find(|v| v.is_finite())
    }

    /// `(done, asked for)` when the run ended before its last epoch: stopped, killed or
    /// crashed (a run still training here looks the same on disk; the list says which).
    pub fn interrupted(&self) -> Option<(usize, usize)> {
        let done = self.progress.rows.len();
        self.epochs.filter(|&n| done < n).map(|n| (done, n))
    }

    /// The run directory relative to the data directory, for display.
    pub fn short_name(&self, data_dir: &Path) -> String {
        self.dir
            .strip_prefix(data_dir)
            .unwrap_or(&self.dir)
            .display()
            .to_string()
    }
}

/// What a look through the data directory found: the runs, grouped by experiment name, and
/// why some could not be read.
#[derive(Debug, Clone, Default)]
pub struct Scan {
    pub data_dir: PathBuf,
    pub runs: Vec<PastRun>,
    pub problems: Vec<String>,
}

/// Read every run under `data_dir` (this reads files: the app does it on a worker thread).
pub fn scan_dir(data_dir: &Path) -> Scan {
    let mut scan = Scan {
        data_dir: data_dir.to_path_buf(),
        ..Scan::default()
    };
    if !data_dir.is_dir() {
        return scan;
    }
    let dirs = match find_run_dirs(data_dir) {
        Ok(d) => d,
        Err(e) => {
            scan.problems.push(format!("{e:#}"));
            Vec::new()
        }
    };
    for dir in dirs {
        match read_progress(dir.join("progress.txt")) {
            Ok(progress) => {
                let exp_name = read_exp_name(&dir).unwrap_or_else(|| {
                    dir.parent()
                        .and_then(|p| p.file_name())
                        .map_or_else(|| "exp".to_string(), |n| n.to_string_lossy().into())
                });
                let epochs = config_epochs(&dir);
                scan.runs.push(PastRun {
                    dir,
                    exp_name,
                    progress,
                    epochs,
                });
            }
            Err(e) => scan.problems.push(format!("{e:#}")),
        }
    }
    // Group by experiment name, keeping directory order inside a group.
    scan.runs
        .sort_by(|a, b| (&a.exp_name, &a.dir).cmp(&(&b.exp_name, &b.dir)));
    scan
}

/// `epochs` of a run's `config.json`. The planners' `max_sweeps` and `max_iters` are only
/// caps (they stop when converged, and keep no checkpoint to resume), so a planning run with
/// fewer rows is finished, not interrupted.
fn config_epochs(dir: &Path) -> Option<usize> {
    let text = std::fs::read_to_string(dir.join("config.json")).ok()?;
    let config: serde_json::Value = serde_json::from_str(&text).ok()?;
    config
        .get("epochs")
        .and_then(serde_json::Value::as_u64)
        .map(|n| n as usize)
        .filter(|&n| n > 0)
}

/// A row of the past-runs list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Row {
    /// An experiment name (a group of seeds).
    Group(String),
    /// A run, by index into [`History::runs`].
    Run(usize),
}

/// The past-runs list.
#[derive(Debug, Clone, Default)]
pub struct History {
    pub runs: Vec<PastRun>,
    /// Runs that could not be read, with the reason.
    pub problems: Vec<String>,
    /// Indices of selected runs.
    pub selected: BTreeSet<usize>,
    /// The highlighted row.
    pub cursor: usize,
    pub scroll: usize,
    /// Whether [`History::scan`] has run.
    pub scanned: bool,
}

impl History {
    /// Look for runs under `data_dir` again (reading them here), keeping the selection.
    pub fn scan(&mut self, data_dir: &Path) {
        self.apply(scan_dir(data_dir));
    }

    /// Take in a [`scan_dir`] result, keeping the selection of runs still there.
    pub fn apply(&mut self, scan: Scan) {
        let kept: BTreeSet<PathBuf> = self
            .selected
            .iter()
            .filter_map(|&i| self.runs.get(i).map(|r| r.dir.clone()))
            .collect();
        self.runs = scan.runs;
        self.problems = scan.problems;
        self.scanned = true;
        self.selected = self
            .runs
            .iter()
            .enumerate()
            .filter(|(_, r)| kept.contains(&r.dir))
            .map(|(i, _)| i)
            .collect();
        self.cursor = self.cursor.min(self.rows().len().saturating_sub(1));
    }

    /// How run `i` is named in the list: its folder's name (`res_s0`, or with the date
    /// `2026-01-02_10-00-00-res_s0`), unless another run of its group has a folder of the same
    /// name (copies under other parents): then its path under the data directory
    /// (`res_copy/res_s0`), so the two can be told apart.
    pub fn label(&self, i: usize, data_dir: &Path) -> String {
        let Some(run) = self.runs.get(i) else {
            return String::new();
        };
        let Some(name) = run.dir.file_name() else {
            return run.short_name(data_dir);
        };
        let twin = self.runs.iter().enumerate().any(|(j, other)| {
            j != i && other.exp_name == run.exp_name && other.dir.file_name() == Some(name)
        });
        if twin {
            run.short_name(data_dir)
        } else {
            name.to_string_lossy().into()
        }
    }

    /// Groups and runs in list order.
    pub fn rows(&self) -> Vec<Row> {
        let mut out = Vec::new();
        let mut last: Option<&str> = None;
        for (i, r) in self.runs.iter().enumerate() {
            if last != Some(r.exp_name.as_str()) {
                out.push(Row::Group(r.exp_name.clone()));
                last = Some(&r.exp_name);
            }
            out.push(Row::Run(i));
        }
        out
    }

    /// Select or unselect the row under the cursor (a group: all its runs).
    pub fn toggle(&mut self) {
        let rows = self.rows();
        match rows.get(self.cursor) {
            Some(Row::Run(i)) => {
                let was_selected = self.selected.remove(i);
                if !was_selected {
                    self.selected.insert(*i);
                }
            }
            Some(Row::Group(g)) => {
                let members: Vec<usize> = self
                    .runs
                    .iter()
                    .enumerate()
                    .filter(|(_, r)| &r.exp_name == g)
                    .map(|(i, _)| i)
                    .collect();
                let all = members.iter().all(|i| self.selected.contains(i));
                for i in members {
                    if all {
                        self.selected.remove(&i);
                    } else {
                        self.selected.insert(i);
                    }
                }
            }
            None => {}
        }
    }

    pub fn move_by(&mut self, delta: isize) {
        let n = self.rows().len();
        if n == 0 {
            self.cursor = 0;
            return;
        }
        self.cursor = (self.cursor as isize + delta).clamp(0, n as isize - 1) as usize;
    }

    /// The runs to chart: the selected ones, else the group or run under the cursor.
    pub fn chosen(&self) -> Vec<usize> {
        if !self.selected.is_empty() {
            return self.selected.iter().copied().collect();
        }
        match self.rows().get(self.cursor) {
            Some(Row::Run(i)) => vec![*i],
            Some(Row::Group(g)) => self
                .runs
                .iter()
                .enumerate()
                .filter(|(_, r)| &r.exp_name == g)
                .map(|(i, _)| i)
                .collect(),
            None => Vec::new(),
        }
    }

    /// What the comparison of the chosen runs plots: the learning curve, or for runs of value
    /// or policy iteration (a MaxResidual per Sweep or Iteration, no env steps) the residual on
    /// a log scale, as in the Runs tab. `Err` when the choice mixes the two kinds.
    pub fn axes(&self) -> Result<Axes, String> {
        let mut kinds = self.chosen().into_iter().filter_map(|i| {
            let p = &self.runs.get(i)?.progress;
            let first = p.rows.first()?;
            let row: super::series::Row = p
                .columns
                .iter()
                .cloned()
                .zip(first.iter().copied())
                .collect();
            Some(Axes::for_row(&row))
        });
        let Some(axes) = kinds.next() else {
            return Ok(PERFORMANCE);
        };
        if kinds.any(|k| k != axes) {
            return Err("the selected runs mix planning (value or policy iteration: the residual per sweep) \
                 and learning (the return per env step), which share no axes: select runs of one kind \
                 (Space toggles a run)"
                .to_string());
        }
        Ok(axes)
    }

    /// The comparison figure of the chosen runs: one line per experiment name, mean over its
    /// seeds with a ±1 std band, on [`History::axes`]. `Err` explains why there is nothing to
    /// draw.
    pub fn figure(&self) -> Result<Figure, String> {
        let chosen = self.chosen();
        if chosen.is_empty() {
            return Err("no runs yet: start one in the New tab".to_string());
        }
        let axes = self.axes()?;
        let runs: Vec<Run> = chosen
            .iter()
            .enumerate()
            .filter_map(|(k, &i)| {
                let r = self.runs.get(i)?;
                Some(Run {
                    dir: r.dir.clone(),
                    condition: r.exp_name.clone(),
                    unit: 0,
                    index: k,
                    progress: r.progress.clone(),
                })
            })
            .collect();
        let value = if axes == PERFORMANCE {
            crate::plot::PERFORMANCE
        } else {
            axes.y
        };
        let mut fig = build_figure(&runs, axes.x, value, 1, false, Estimator::Mean)
            .map_err(|e| format!("{e:#}"))?;
        fig.log_y = axes.log_y;
        Ok(fig)
    }

    /// Curves of [`History::figure`], or none.
    pub fn curves(&self) -> Vec<Curve> {
        self.figure().map(|f| f.curves).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_run(dir: &Path, exp: &str, seed: u32, rets: &[f64]) {
        let d = dir.join(exp).join(format!("{exp}_s{seed}"));
        std::fs::create_dir_all(&d).unwrap();
        let mut text = "Epoch\tAverageEpRet\tTotalEnvInteracts\n".to_string();
        for (i, r) in rets.iter().enumerate() {
            text.push_str(&format!("{i}\t{r}\t{}\n", (i + 1) * 100));
        }
        std::fs::write(d.join("progress.txt"), text).unwrap();
        std::fs::write(
            d.join("config.json"),
            format!("{{\"exp_name\": \"{exp}\"}}"),
        )
        .unwrap();
    }

    #[test]
    fn groups_selection_and_comparison() {
        let tmp = tempfile::tempdir().unwrap();
        write_run(tmp.path(), "a", 0, &[1.0, 2.0]);
        write_run(tmp.path(), "a", 10, &[3.0, 4.0]);
        write_run(tmp.path(), "b", 0, &[5.0]);
        let mut h = History::default();
        h.scan(tmp.path());
        assert_eq!(
            h.rows(),
            vec![
                Row::Group("a".into()),
                Row::Run(0),
                Row::Run(1),
                Row::Group("b".into()),
                Row::Run(2)
            ]
        );
        // Nothing selected: the group under the cursor.
        assert_eq!(h.chosen(), vec![0, 1]);
        h.toggle(); // select group a
        h.move_by(3);
        h.toggle(); // and b's run
        let fig = h.figure().unwrap();
        assert_eq!(fig.curves.len(), 2);
        assert_eq!(fig.curves[0].points, vec![(100.0, 2.0), (200.0, 3.0)]);
        // Rescanning keeps the selection.
        h.scan(tmp.path());
        assert_eq!(h.selected.len(), 3);
        assert_eq!(h.label(0, tmp.path()), "a_s0");
    }

    #[test]
    fn planning_runs_compare_their_residual_on_a_log_scale() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path().join("vi").join("vi_s0");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(
            d.join("progress.txt"),
            "Sweep\tMaxResidual\tMeanV\tAverageEpRet\n1\t1\t0.1\tnan\n2\t0.01\t0.2\tnan\n3\t0.0001\t0.2\t0.74\n",
        )
        .unwrap();
        std::fs::write(d.join("config.json"), "{\"exp_name\": \"vi\"}").unwrap();
        let mut h = History::default();
        h.scan(tmp.path());
        let axes = h.axes().unwrap();
        assert_eq!((axes.x, axes.y, axes.log_y), ("Sweep", "MaxResidual", true));
        let fig = h.figure().unwrap();
        assert!(fig.log_y);
        assert_eq!(
            fig.curves[0].points,
            vec![(1.0, 1.0), (2.0, 0.01), (3.0, 0.0001)]
        );
        // With a learning run selected too there are no common axes, and the note says so.
        write_run(tmp.path(), "ppo", 0, &[1.0, 2.0]);
        h.scan(tmp.path());
        h.toggle();
        h.move_by(2);
        h.toggle();
        assert_eq!(h.selected.len(), 2);
        let err = h.figure().unwrap_err();
        assert!(err.contains("select runs of one kind"), "{err}");
    }

    #[test]
    fn runs_of_one_name_in_two_folders_are_told_apart() {
        let tmp = tempfile::tempdir().unwrap();
        write_run(tmp.path(), "res", 0, &[1.0]);
        write_run(tmp.path(), "res", 10, &[1.0]);
        // A copy of the experiment's folder: same exp_name, same run folder names.
        let copy = tmp.path().join("res_copy/res_s0");
        std::fs::create_dir_all(&copy).unwrap();
        for f in ["progress.txt", "config.json"] {
            std::fs::copy(tmp.path().join("res/res_s0").join(f), copy.join(f)).unwrap();
        }
        let mut h = History::default();
        h.scan(tmp.path());
        let labels: Vec<String> = (0..h.runs.len()).map(|i| h.label(i, tmp.path())).collect();
        assert_eq!(labels, vec!["res/res_s0", "res_s10", "res_copy/res_s0"]);
    }
}
