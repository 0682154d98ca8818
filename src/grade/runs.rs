//! The experiments of exercises 2.1 and 2.2: several training runs, cached in the data
//! directory, then plotted.
//!
//! An experiment lives in `<data dir>/exercise-runs/<name>-<key>/`, where `key` is a hash of its
//! settings, so different settings never share runs. Every run writes the usual `progress.txt`
//! and `config.json` into `<group>/<group>_s<seed>/`, and a `done.json` once it finished: a
//! finished run is never repeated (asking the questions again is instant), an interrupted one
//! is started again from scratch.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::{bail, Context as _, Result};
use serde_json::Value as Json;

use super::events::{Event, Reporter};
use crate::algos::{RunOptions, RunSummary};
use crate::plot::{self, Estimator, Figure};

/// One training run of an experiment.
#[derive(Clone, Debug)]
pub struct RunSpec {
    /// The legend group, also the directory name (`train_v_iters_80`).
    pub group: String,
    pub seed: u64,
}

impl RunSpec {
    pub fn label(&self) -> String {
        format!("{} s{}", self.group, self.seed)
    }
}

/// A set of runs with the settings they share.
pub struct Experiment {
    /// `ex2_1`, `ex2_2`.
    pub name: String,
    /// Everything that decides the runs' results; its hash names the directory.
    pub settings: Json,
    pub runs: Vec<RunSpec>,
}

/// FNV-1a, 64 bits: a stable hash for cache keys (std's hasher may change between versions).
pub fn stable_hash(text: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl Experiment {
    /// The experiment's directory under `data_dir`.
    pub fn dir(&self, data_dir: &Path) -> PathBuf {
        let key = stable_hash(&self.settings.to_string());
        data_dir
            .join("exercise-runs")
            .join(format!("{}-{key:016x}", self.name))
    }

    pub fn run_dir(&self, data_dir: &Path, run: &RunSpec) -> PathBuf {
        self.dir(data_dir)
            .join(&run.group)
            .join(format!("{}_s{}", run.group, run.seed))
    }

    /// The groups, in order of first appearance.
    pub fn groups(&self) -> Vec<String> {
        let mut g: Vec<String> = Vec::new();
        for r in &self.runs {
            if !g.contains(&r.group) {
                g.push(r.group.clone());
            }
        }
        g
    }

    /// Whether every run has finished before.
    pub fn is_cached(&self, data_dir: &Path) -> bool {
        self.runs.iter().all(|r| self.run_done(data_dir, r))
    }

    fn run_done(&self, data_dir: &Path, run: &RunSpec) -> bool {
        let done = self.run_dir(data_dir, run).join("done.json");
        std::fs::read_to_string(done)
            .ok()
            .and_then(|t| serde_json::from_str::<Json>(&t).ok())
            .is_some_and(|j| j.get("settings") == Some(&self.settings))
    }

    /// Run every run that has not finished before, `threads` at a time. `train` does one run
    /// with the options it is given (output directory and the epoch hook are set).
    pub fn run_missing(
        &self,
        data_dir: &Path,
        threads: usize,
        r: &Reporter,
        train: &(dyn Fn(&RunSpec, RunOptions) -> Result<RunSummary> + Sync),
    ) -> Result<()> {
        let todo: VecDeque<RunSpec> = self
            .runs
            .iter()
            .filter(|run| !self.run_done(data_dir, run))
            .cloned()
            .collect();
        let cached = self.runs.len() - todo.len();
        if cached > 0 {
            r.info(format!(
                "{cached} of {} runs were done before and are reused (from {})",
                self.runs.len(),
                self.dir(data_dir).display()
            ));
        }
        if todo.is_empty() {
            return Ok(());
        }
        r.info(format!(
            "running {} of them now, {} at a time; interrupting is safe (finished runs are kept)",
            todo.len(),
            threads.max(1)
        ));
        let queue = Arc::new(Mutex::new(todo));
        let errors: Arc<Mutex<Vec<String>>> = Arc::default();
        std::thread::scope(|s| {
            for _ in 0..threads.max(1) {
                let (queue, errors) = (Arc::clone(&queue), Arc::clone(&errors));
                s.spawn(move || {
                    // The lock is released inside `and_then`, before the run starts.
                    while let Some(run) = queue.lock().ok().and_then(|mut q| q.pop_front()) {
                        if let Err(e) = self.one(data_dir, &run, r, train) {
                            if let Ok(mut errs) = errors.lock() {
                                errs.push(format!("{}: {e:#}", run.label()));
                            }
                        }
                    }
                });
            }
        });
        let errs = errors.lock().map(|e| e.clone()).unwrap_or_default();
        if !errs.is_empty() {
            bail!("{} run(s) failed:\n{}", errs.len(), errs.join("\n"));
        }
        Ok(())
    }

    fn one(
        &self,
        data_dir: &Path,
        run: &RunSpec,
        r: &Reporter,
        train: &(dyn Fn(&RunSpec, RunOptions) -> Result<RunSummary> + Sync),
    ) -> Result<()> {
        let dir = self.run_dir(data_dir, run);
        let _ = std::fs::remove_file(dir.join("done.json"));
        let label = run.label();
        let (hook_r, hook_label) = (r.clone(), label.clone());
        let mut opts = RunOptions::quiet(Some(&dir), &run.group);
        opts.hooks.push(Box::new(move |row| {
            hook_r.emit(Event::Epoch {
                run: hook_label.clone(),
                row: super::report::row_of(row),
            })
        }));
        r.info(format!("started {label}"));
        let summary = train(run, opts)?;
        let perf = summary.column("AverageTestEpRet");
        let perf = if perf.is_empty() {
            summary.column("AverageEpRet")
        } else {
            perf
        };
        let last = perf.last().copied().unwrap_or(f64::NAN);
        r.info(format!(
            "finished {label}: final performance {}",
            super::report::format_num(last)
        ));
        let done = serde_json::json!({ "settings": self.settings, "epochs": summary.rows.len() });
        crate::logx::write_atomic(&dir.join("done.json"), done.to_string().as_bytes())
            .context("cannot record the finished run")?;
        Ok(())
    }

    /// The figure of `Performance` against `TotalEnvInteracts`, one mean curve (with a ±1 std
    /// band) per group.
    pub fn figure(&self, data_dir: &Path, legend: &[String]) -> Result<Figure> {
        let dir = self.dir(data_dir);
        let logdirs: Vec<PathBuf> = self.groups().iter().map(|g| dir.join(g)).collect();
        let runs = plot::load_runs(&logdirs, legend)?;
        let mut fig = plot::build_figure(
            &runs,
            "TotalEnvInteracts",
            plot::PERFORMANCE,
            1,
            false,
            Estimator::Mean,
        )?;
        fig.value = "Performance".into();
        Ok(fig)
    }

    /// Mean over seeds of the mean of the last `n` epochs' performance, per group.
    pub fn final_performance(&self, data_dir: &Path, n: usize) -> Result<Vec<(String, f64)>> {
        let mut out = Vec::new();
        for g in self.groups() {
            let mut per_seed = Vec::new();
            for run in self.runs.iter().filter(|r| r.group == g) {
                let p = plot::read_progress(self.run_dir(data_dir, run).join("progress.txt"))?;
                let col = p
                    .performance_column()
                    .and_then(|c| p.column(c))
                    .unwrap_or_default();
                let tail = &col[col.len().saturating_sub(n)..];
                if !tail.is_empty() {
                    per_seed.push(tail.iter().sum::<f64>() / tail.len() as f64);
                }
            }
            let m = per_seed.iter().sum::<f64>() / per_seed.len().max(1) as f64;
            out.push((g, m));
        }
        Ok(out)
    }
}

/// Write `fig` as a PNG at `path` and tell the reporter; returns the terminal chart (plain
/// text with ANSI colours when `colour`).
pub fn publish(
    fig: &Figure,
    path: &Path,
    title: &str,
    r: &Reporter,
    colour: bool,
) -> Result<String> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    plot::write_figure(path, fig)?;
    r.emit(Event::Plot {
        path: path.display().to_string(),
        title: title.to_string(),
    });
    Ok(plot::figure_to_ansi(fig, 78, 20, colour))
}

/// Threads for an experiment: one per core, at most 2 (training is single-threaded).
pub fn threads() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_is_stable() {
        assert_eq!(stable_hash(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(stable_hash("a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn runs_are_cached_by_settings() {
        let tmp = tempfile::tempdir().unwrap();
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let exp = Experiment {
            name: "t".into(),
            settings: serde_json::json!({"epochs": 2}),
            runs: vec![
                RunSpec {
                    group: "a".into(),
                    seed: 0,
                },
                RunSpec {
                    group: "b".into(),
                    seed: 0,
                },
            ],
        };
        let train = |_: &RunSpec, mut opts: RunOptions| -> Result<RunSummary> {
            calls.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            let mut lg = opts.logger()?;
            for e in 0..2 {
                lg.log_value("Epoch", e as f64);
                lg.log_value("AverageEpRet", e as f64 * 10.0);
                lg.log_value("TotalEnvInteracts", (e + 1) as f64 * 100.0);
                lg.dump_tabular()?;
            }
            Ok(RunSummary {
                rows: lg.rows.clone(),
            })
        };
        let r = Reporter::silent();
        assert!(!exp.is_cached(tmp.path()));
        exp.run_missing(tmp.path(), 2, &r, &train).unwrap();
        assert_eq!(calls.load(std::sync::atomic::Ordering::SeqCst), 2);
        assert!(exp.is_cached(tmp.path()));
        exp.run_missing(tmp.path(), 2, &r, &train).unwrap();
        assert_eq!(
            calls.load(std::sync::atomic::Ordering::SeqCst),
            2,
            "cached runs are not repeated"
        );
        let perf = exp.final_performance(tmp.path(), 1).unwrap();
        assert_eq!(perf, vec![("a".to_string(), 10.0), ("b".to_string(), 10.0)]);
        let fig = exp.figure(tmp.path(), &["A".into(), "B".into()]).unwrap();
        assert_eq!(fig.curves.len(), 2);
        // Other settings, other directory.
        let other = Experiment {
            settings: serde_json::json!({"epochs": 3}),
            ..exp
        };
        assert!(!other.is_cached(tmp.path()));
    }
}
