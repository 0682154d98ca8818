//! Logging of training runs, after Spinning Up's `logx`.
//!
//! An [`EpochLogger`] collects values during an epoch with [`EpochLogger::store`], turns them into
//! statistics with [`EpochLogger::log_tabular`] (Average/Std/Max/Min), and at the end of the epoch
//! [`EpochLogger::dump_tabular`] prints an aligned table and appends one tab-separated row to
//! `progress.txt`. The header is fixed by the first dump; every later epoch must log the same keys.
//! The file is flushed each epoch, so a killed run leaves every finished epoch readable.
//!
//! ```no_run
//! use spinup::logx::EpochLogger;
//! let mut logger = EpochLogger::new(Some("data/my_exp/my_exp_s0".as_ref()), "my_exp").unwrap();
//! for epoch in 0..3 {
//!     logger.store("EpRet", &[10.0 + epoch as f64, 12.0]);
//!     logger.log_value("Epoch", epoch as f64);
//!     logger.log_tabular("EpRet", true, false);
//!     logger.dump_tabular().unwrap();
//! }
//! ```

use std::collections::HashMap;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Mean, population standard deviation, min and max, as Spinning Up's `statistics_scalar`.
pub fn stats(xs: &[f64]) -> (f64, f64, f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, f64::NAN, f64::NAN, f64::NAN);
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n;
    let min = xs.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (mean, var.sqrt(), min, max)
}

/// A function told about every dumped row (the TUI and `check --json` follow runs this way).
pub type RowHook = Box<dyn FnMut(&[(String, f64)]) + Send>;

pub struct EpochLogger {
    output_dir: Option<PathBuf>,
    exp_name: String,
    file: Option<File>,
    headers: Vec<String>,
    first_row: bool,
    current: HashMap<String, f64>,
    epoch_dict: HashMap<String, Vec<f64>>,
    /// Print the table to stdout after each epoch.
    pub verbose: bool,
    hooks: Vec<RowHook>,
    /// The rows dumped so far in this process.
    pub rows: Vec<Vec<(String, f64)>>,
    /// Keys logged with no stored values in this epoch (their statistics are NaN).
    empty_now: Vec<String>,
    /// Keys whose NaN has been explained once already; the note is not repeated.
    empty_explained: Vec<String>,
}

impl EpochLogger {
    /// A logger writing into `output_dir` (created if needed), or only to the screen with `None`.
    pub fn new(output_dir: Option<&Path>, exp_name: &str) -> io::Result<EpochLogger> {
        Self::open(output_dir, exp_name, false)
    }

    /// Like [`EpochLogger::new`], but continues an existing `progress.txt` whose header is
    /// `headers` (used when resuming a run).
    pub fn resume(
        output_dir: &Path,
        exp_name: &str,
        headers: Vec<String>,
    ) -> io::Result<EpochLogger> {
        let mut l = Self::open(Some(output_dir), exp_name, true)?;
        l.headers = headers;
        l.first_row = false;
        Ok(l)
    }

    fn open(output_dir: Option<&Path>, exp_name: &str, append: bool) -> io::Result<EpochLogger> {
        let file = match output_dir {
            Some(dir) => {
                fs::create_dir_all(dir)?;
                let path = dir.join("progress.txt");
                let f = if append {
                    OpenOptions::new().append(true).open(&path)?
                } else {
                    File::create(&path)?
                };
                Some(f)
            }
            None => None,
        };
        Ok(EpochLogger {
            output_dir: output_dir.map(Path::to_path_buf),
            exp_name: exp_name.to_string(),
            file,
            headers: Vec::new(),
            first_row: true,
            current: HashMap::new(),
            epoch_dict: HashMap::new(),
            verbose: true,
            hooks: Vec::new(),
            rows: Vec::new(),
            empty_now: Vec::new(),
            empty_explained: Vec::new(),
        })
    }

    pub fn output_dir(&self) -> Option<&Path> {
        self.output_dir.as_deref()
    }

    pub fn exp_name(&self) -> &str {
        &self.exp_name
    }

    pub fn headers(&self) -> &[String] {
        &self.headers
    }

    pub fn add_hook(&mut self, hook: RowHook) {
        self.hooks.push(hook);
    }

    /// Write `config.json` (pretty-printed, with `exp_name` added).
    pub fn save_config(&self, config: &serde_json::Value) -> io::Result<()> {
        let mut config = config.clone();
        crate::config::tidy_f32(&mut config);
        if let Some(obj) = config.as_object_mut() {
            obj.insert(
                "exp_name".into(),
                serde_json::Value::String(self.exp_name.clone()),
            );
            if crate::nn::deterministic() {
                // A run option, not a hyperparameter: recorded only when it is on.
                obj.insert("deterministic".into(), serde_json::Value::Bool(true));
            }
        }
        if self.verbose {
            println!(
                "Saving config:\n{}",
                serde_json::to_string_pretty(&config).unwrap_or_default()
            );
        }
        if let Some(dir) = &self.output_dir {
            let text = serde_json::to_string_pretty(&config).map_err(io::Error::other)?;
            write_atomic(&dir.join("config.json"), text.as_bytes())?;
        }
        Ok(())
    }

    /// Keep values of `key` for this epoch's statistics.
    pub fn store(&mut self, key: &str, values: &[f64]) {
        self.epoch_dict
            .entry(key.to_string())
            .or_default()
            .extend_from_slice(values);
    }

    /// [`EpochLogger::store`] for f32 values (as a network gives them), each widened to f64.
    pub fn store_f32(&mut self, key: &str, values: &[f32]) {
        let values: Vec<f64> = values.iter().map(|&v| v as f64).collect();
        self.store(key, &values);
    }

    /// The values stored for `key` this epoch.
    pub fn stored(&self, key: &str) -> &[f64] {
        self.epoch_dict.get(key).map(Vec::as_slice).unwrap_or(&[])
    }

    /// Replace the values stored for `key` this epoch (e.g. by all workers' values).
    pub fn set_stored(&mut self, key: &str, values: Vec<f64>) {
        self.epoch_dict.insert(key.to_string(), values);
    }

    /// Log one value for this epoch's row.
    pub fn log_value(&mut self, key: &str, val: f64) {
        if self.first_row {
            if !self.headers.iter().any(|h| h == key) {
                self.headers.push(key.to_string());
            }
        } else if !self.headers.iter().any(|h| h == key) {
            // A key the header does not have would shift the columns; Spinning Up refuses it too.
            eprintln!(
                "logger: '{key}' was not logged in the first epoch and is left out of progress.txt"
            );
            return;
        }
        self.current.insert(key.to_string(), val);
    }

    /// Log the statistics of the values stored under `key`: `Average<key>` and `Std<key>`
    /// (or just `<key>` with `average_only`), plus `Max<key>` and `Min<key>` with `with_min_and_max`.
    pub fn log_tabular(&mut self, key: &str, with_min_and_max: bool, average_only: bool) {
        let vals = self.epoch_dict.remove(key).unwrap_or_default();
        if vals.is_empty() && !self.empty_now.iter().any(|k| k == key) {
            self.empty_now.push(key.to_string());
        }
        let (mean, std, min, max) = stats(&vals);
        if average_only {
            self.log_value(key, mean);
        } else {
            self.log_value(&format!("Average{key}"), mean);
            self.log_value(&format!("Std{key}"), std);
        }
        if with_min_and_max {
            self.log_value(&format!("Max{key}"), max);
            self.log_value(&format!("Min{key}"), min);
        }
    }

    /// Print the row, append it to `progress.txt`, flush, and start a new row.
    pub fn dump_tabular(&mut self) -> io::Result<()> {
        let row: Vec<(String, f64)> = self
            .headers
            .iter()
            .map(|h| (h.clone(), self.current.get(h).copied().unwrap_or(f64::NAN)))
            .collect();
        if self.verbose {
            println!("{}", format_table(&row));
            for note in self.nan_notes() {
                println!("{note}");
            }
        }
        self.empty_now.clear();
        if let Some(f) = self.file.as_mut() {
            if self.first_row {
                writeln!(f, "{}", self.headers.join("\t"))?;
            }
            let vals: Vec<String> = row.iter().map(|(_, v)| format_value(*v)).collect();
            writeln!(f, "{}", vals.join("\t"))?;
            f.flush()?;
            f.sync_data()?;
        }
        for hook in &mut self.hooks {
            hook(&row);
        }
        self.rows.push(row);
        self.current.clear();
        self.first_row = false;
        Ok(())
    }
}

impl EpochLogger {
    /// One line for each key that had nothing stored this epoch and has not been explained yet,
    /// so a NaN in the table comes with its reason (the first time only).
    fn nan_notes(&mut self) -> Vec<String> {
        // Keys with the same reason share one line: "EpRet, EpLen are NaN ...".
        let mut by_reason: Vec<(&'static str, Vec<String>)> = Vec::new();
        for key in &self.empty_now {
            if self.empty_explained.contains(key) {
                continue;
            }
            self.empty_explained.push(key.clone());
            let why = why_empty(key);
            match by_reason.iter_mut().find(|(w, _)| *w == why) {
                Some((_, keys)) => keys.push(key.clone()),
                None => by_reason.push((why, vec![key.clone()])),
            }
        }
        let mut notes: Vec<String> = by_reason
            .iter()
            .map(|(why, keys)| {
                let verb = if keys.len() == 1 { "is" } else { "are" };
                format!("note: {} {verb} NaN this epoch: {why}", keys.join(", "))
            })
            .collect();
        if !notes.is_empty() {
            notes.push("      (each note is shown once; plot skips NaN values)".to_string());
        }
        notes
    }
}

/// Why a key usually has no values in an epoch.
fn why_empty(key: &str) -> &'static str {
    match key {
        "EpRet" | "EpLen" => {
            "no episode finished in it (an episode longer than the epoch ends in a later one)"
        }
        "TestEpRet" | "TestEpLen" => "no test episode was run (num_test_episodes is 0)",
        _ => "nothing was stored for it (no update ran, or no episode finished)",
    }
}

/// Values as written into `progress.txt`: integers without a fraction, others in shortest form.
pub fn format_value(v: f64) -> String {
    if v.is_finite() && v == v.trunc() && v.abs() < 1e15 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

/// The aligned table printed after each epoch.
pub fn format_table(row: &[(String, f64)]) -> String {
    let key_w = row.iter().map(|(k, _)| k.len()).max().unwrap_or(8).max(15);
    let line = "-".repeat(key_w + 22);
    let mut s = format!("{line}\n");
    for (k, v) in row {
        s.push_str(&format!("| {k:>key_w$} | {:>15} |\n", format_g(*v)));
    }
    s.push_str(&line);
    s
}

/// Roughly C's `%.4g`.
pub fn format_g(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        format!("{v:.3e}")
    } else if v == v.trunc() {
        format!("{}", v as i64)
    } else {
        let digits = 4 - (v.abs().log10().floor() as i32 + 1);
        format!("{v:.*}", digits.clamp(0, 6) as usize)
    }
}

/// Write a file so that readers see either the old or the new content, never a torn one:
/// write a temporary file beside it, sync it, then rename over the target.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("file"),
        std::process::id()
    ));
    {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_are_population_statistics() {
        let (m, s, lo, hi) = stats(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((s - 1.25f64.sqrt()).abs() < 1e-12);
        assert_eq!((lo, hi), (1.0, 4.0));
    }

    #[test]
    fn progress_file_has_fixed_header_and_one_row_per_epoch() {
        let dir = tempfile::tempdir().unwrap();
        let mut lg = EpochLogger::new(Some(dir.path()), "t").unwrap();
        lg.verbose = false;
        for e in 0..3 {
            lg.log_value("Epoch", e as f64);
            lg.store("EpRet", &[1.0, 3.0]);
            lg.log_tabular("EpRet", true, false);
            lg.store("VVals", &[0.5]);
            lg.log_tabular("VVals", false, true);
            lg.log_value("Time", 1.5);
            lg.dump_tabular().unwrap();
        }
        let text = fs::read_to_string(dir.path().join("progress.txt")).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "Epoch\tAverageEpRet\tStdEpRet\tMaxEpRet\tMinEpRet\tVVals\tTime"
        );
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[3], "2\t2\t1\t3\t1\t0.5\t1.5");
    }

    #[test]
    fn an_empty_key_is_explained_once() {
        let mut lg = EpochLogger::new(None, "t").unwrap();
        lg.verbose = false;
        lg.log_tabular("EpRet", true, false);
        lg.store("TestEpRet", &[-150.0]);
        lg.log_tabular("TestEpRet", true, false);
        let notes = lg.nan_notes();
        assert_eq!(notes.len(), 2, "{notes:?}");
        assert!(notes[0].starts_with("note: EpRet is NaN this epoch: no episode finished"));
        lg.log_tabular("EpLen", false, true);
        lg.log_tabular("LossQ", false, true);
        let notes = lg.nan_notes();
        assert!(notes[0].starts_with("note: EpLen is NaN"), "{notes:?}");
        assert!(notes[1].starts_with("note: LossQ is NaN"), "{notes:?}");
        lg.dump_tabular().unwrap();
        assert!(lg.rows[0]
            .iter()
            .any(|(k, v)| k == "AverageEpRet" && v.is_nan()));
        // A second empty epoch: the row is NaN again, the note is not repeated.
        lg.log_tabular("EpRet", true, false);
        assert!(lg.nan_notes().is_empty());
        // A key that was never empty before gets its own note.
        lg.log_tabular("TestEpRet", true, false);
        let notes = lg.nan_notes();
        assert!(notes[0].contains("num_test_episodes is 0"), "{notes:?}");
    }

    #[test]
    fn config_gets_exp_name_and_is_written_atomically() {
        let dir = tempfile::tempdir().unwrap();
        let mut lg = EpochLogger::new(Some(dir.path()), "exp").unwrap();
        lg.verbose = false;
        lg.save_config(&serde_json::json!({"gamma": 0.99})).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(dir.path().join("config.json")).unwrap())
                .unwrap();
        assert_eq!(v["exp_name"], "exp");
        assert_eq!(v["gamma"], 0.99);
        assert!(fs::read_dir(dir.path()).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".tmp")));
    }
}
