//! `spinup-tutor plot`: learning curves from run directories.
//!
//! This is the Rust counterpart of Spinning Up's plotter (`spinup/utils/plot.py`, run as
//! `python -m spinup.run plot`). It reads the `progress.txt` table that every run writes, groups
//! runs into experiments, and draws one figure per requested column, either to a PNG/SVG file or
//! straight into the terminal.
//!
//! The pipeline, with the public function for each step:
//!
//! 1. [`find_logdirs`]: the `LOGDIR` arguments are real directories or *prefixes* of directory
//!    names, which are completed the way Spinning Up does it, then filtered by `--select` and
//!    `--exclude`.
//! 2. [`find_run_dirs`] and [`load_runs`]: every directory below a log directory that holds a
//!    `progress.txt` is one run (one seed). Its legend group ("condition") is the `--legend`
//!    entry of its log directory, or else the `exp_name` in its `config.json`.
//! 3. [`read_progress`]: parse the tab-separated table (robust to a half-written last line).
//! 4. [`build_figure`]: pick the x and y columns (`Performance` means `AverageTestEpRet` when the
//!    run has it, `AverageEpRet` otherwise), [`smooth`] y, and either keep one curve per run
//!    (`--count`) or reduce each group to an estimator curve with a ±1 std band.
//! 5. [`write_figure`] (PNG/SVG with `plotters`, using an embedded font so that no system font
//!    library is needed) or [`chart_widget`]/[`render_chart`] (a ratatui `Chart`, which the TUI
//!    reuses for its live learning curves).
//!
//! [`plot`] runs the whole pipeline for the command line. With `--value-map` it draws a
//! tabular run's value map instead ([`value_map`]).
//!
//! # Differences from Spinning Up, on purpose
//!
//! - Seeds are aligned on the **row index** (epoch), not on exact x values: at row `i` the
//!   estimator and the standard deviation are taken over the runs of the group that have a row
//!   `i`, and the curve's x is the mean of those runs' x values (identical in practice, since
//!   seeds of one experiment take the same number of steps per epoch). A run that stopped early
//!   simply stops contributing; the tail of the curve is then made of the longer runs only.
//!   This also gives sensible curves for `--xaxis Time`, where no two seeds share an x value.
//! - A logdir argument that matches nothing, an unreadable `progress.txt` and an unknown column
//!   are errors with a message, where Spinning Up skips or crashes.
//! - A window wider than the data (`--smooth` larger than the number of epochs) still averages
//!   over the centred window, clipped to the data (numpy's `'same'` mode would return a longer
//!   array there, which makes Spinning Up fail).

use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{anyhow, bail, Context, Result};

mod glyphs;
mod lines;
pub mod value_map;

// ---------------------------------------------------------------------------------------------
// Command-line arguments
// ---------------------------------------------------------------------------------------------

/// What the main curve of a group shows at each epoch (Spinning Up's `--est`).
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Estimator {
    /// Mean over seeds.
    #[default]
    Mean,
    /// Worst seed.
    Min,
    /// Best seed.
    Max,
}

impl Estimator {
    /// Apply the estimator to a non-empty slice.
    fn apply(self, values: &[f64]) -> f64 {
        match self {
            Estimator::Mean => mean(values),
            Estimator::Min => values.iter().copied().fold(f64::INFINITY, f64::min),
            Estimator::Max => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// Arguments of `spinup-tutor plot`, the same as Spinning Up's plotter plus `-o` and `--term`.
#[derive(clap::Args, Debug, Clone)]
pub struct PlotArgs {
    /// Log directories, or prefixes of them to autocomplete (`data/bench_algo` matches
    /// `data/bench_algo1` and `data/bench_algo2`). A directory given with a trailing `/` is
    /// taken as it is. Each one is searched recursively for `progress.txt` files.
    #[arg(required = true, num_args = 1..)]
    pub logdir: Vec<String>,

    /// Legend names, one for each log directory after autocompletion and selection.
    /// Without it, runs are grouped and named by the `exp_name` of their config.json.
    #[arg(short = 'l', long, num_args = 1..)]
    pub legend: Vec<String>,

    /// Column for the x axis.
    #[arg(short = 'x', long, default_value = "TotalEnvInteracts")]
    pub xaxis: String,

    /// Columns to plot on the y axis, one figure each. `Performance` stands for
    /// `AverageTestEpRet` where a run logs it (off-policy algorithms) and `AverageEpRet`
    /// otherwise (on-policy algorithms).
    #[arg(short = 'y', long = "value", num_args = 1.., default_value = "Performance")]
    pub value: Vec<String>,

    /// Draw one curve per run (seed) instead of one averaged curve per experiment.
    #[arg(long)]
    pub count: bool,

    /// Smooth each curve with a moving average over this many epochs (1 = no smoothing).
    #[arg(short = 's', long, default_value_t = 1, value_parser = parse_smooth)]
    pub smooth: usize,

    /// Keep only log directories whose path contains all of these substrings.
    #[arg(long, num_args = 1..)]
    pub select: Vec<String>,

    /// Drop log directories whose path contains any of these substrings.
    #[arg(long, num_args = 1..)]
    pub exclude: Vec<String>,

    /// Estimator for the main curve of each experiment (the band is always ±1 std).
    #[arg(long, value_enum, default_value_t = Estimator::Mean)]
    pub est: Estimator,

    /// Output file, `.png` or `.svg`. With several `--value`s, each file name gets the value
    /// name appended (`out.png` becomes `out_LossPi.png`, ...). Default: `plot_<value>.png` in
    /// the current directory.
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,

    /// Draw the chart in the terminal. Without `-o` nothing is written to disk.
    #[arg(long)]
    pub term: bool,

    /// Draw the y axis on a log scale (every value must be positive; a 0 goes a decade below
    /// the smallest). Runs of value_iteration or policy_iteration get it without asking: their
    /// default chart is the max Bellman residual per sweep, which falls geometrically.
    #[arg(long)]
    pub logy: bool,

    /// Draw the value map of one tabular run instead (LOGDIR is its run directory, which holds
    /// value_map.jsonl): V(s) as a heat map with the greedy action in each cell, written to
    /// `-o FILE` (default value_map.png).
    #[arg(long)]
    pub value_map: bool,

    /// With --value-map: the sweep or epoch to draw (default: the last).
    #[arg(long, requires = "value_map")]
    pub epoch: Option<i64>,
}

// ---------------------------------------------------------------------------------------------
// progress.txt
// ---------------------------------------------------------------------------------------------

/// The table of one `progress.txt`: a header of column names and one row per epoch.
///
/// Every row has exactly `columns.len()` values. Empty cells (Spinning Up's logger writes an
/// empty string for a key that was not logged that epoch) are `NaN`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Progress {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

/// The pseudo-column that Spinning Up's plotter adds to every run.
pub const PERFORMANCE: &str = "Performance";

impl Progress {
    /// Parse the text of a `progress.txt`.
    ///
    /// Blank lines are ignored. The **last** line may be torn (a run killed, or still being
    /// written, in the middle of a row): if it has the wrong number of fields or a field that is
    /// not a number, it is dropped. The same problem on any other line is an error.
    pub fn parse(text: &str) -> Result<Progress> {
        // Keep line numbers (1-based) for error messages.
        let mut lines = text
            .split('\n')
            .map(|l| l.strip_suffix('\r').unwrap_or(l))
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());

        let Some((_, header)) = lines.next() else {
            bail!("the file is empty (expected a header line of column names)");
        };
        let columns: Vec<String> = header.split('\t').map(|c| c.trim().to_string()).collect();

        let body: Vec<(usize, &str)> = lines.collect();
        let mut rows = Vec::with_capacity(body.len());
        for (k, (index, line)) in body.iter().enumerate() {
            match parse_row(line, columns.len()) {
                Ok(row) => rows.push(row),
                // A torn last row is expected from a killed run: skip it.
                Err(_) if k + 1 == body.len() => {}
                Err(e) => bail!("line {}: {e}", index + 1),
            }
        }
        Ok(Progress { columns, rows })
    }

    /// Number of rows (epochs).
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True if the table has no data rows (a run that has not finished its first epoch).
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Position of a real column of the table.
    pub fn column_index(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The column that `Performance` stands for in this run: `AverageTestEpRet` if the run logs
    /// it (off-policy algorithms), else `AverageEpRet` (on-policy algorithms).
    pub fn performance_column(&self) -> Option<&'static str> {
        ["AverageTestEpRet", "AverageEpRet"]
            .into_iter()
            .find(|c| self.column_index(c).is_some())
    }

    /// The values of a column, top to bottom.
    ///
    /// `Performance` is resolved with [`Progress::performance_column`] unless the table has a
    /// real column of that name.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let index = match self.column_index(name) {
            Some(i) => i,
            None if name == PERFORMANCE => self.column_index(self.performance_column()?)?,
            None => return None,
        };
        Some(self.rows.iter().map(|row| row[index]).collect())
    }
}

/// Parse one data row of `expected` tab-separated numbers.
fn parse_row(line: &str, expected: usize) -> Result<Vec<f64>> {
    let fields: Vec<&str> = line.split('\t').collect();
    if fields.len() != expected {
        bail!(
            "expected {expected} tab-separated values, found {}",
            fields.len()
        );
    }
    fields.iter().map(|f| parse_number(f)).collect()
}

/// Parse one cell. Besides ordinary numbers this accepts what Python's `str()` writes for
/// special values (`nan`, `inf`, `-inf`, `True`, `False`); an empty cell is `NaN`.
fn parse_number(field: &str) -> Result<f64> {
    let field = field.trim();
    match field {
        "" => Ok(f64::NAN),
        "True" => Ok(1.0),
        "False" => Ok(0.0),
        _ => field
            .parse::<f64>()
            .map_err(|_| anyhow!("'{field}' is not a number")),
    }
}

/// Read and parse a `progress.txt` file.
pub fn read_progress(path: impl AsRef<Path>) -> Result<Progress> {
    let path = path.as_ref();
    let text =
        fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    Progress::parse(&text).with_context(|| format!("cannot parse {}", path.display()))
}

// ---------------------------------------------------------------------------------------------
// Finding runs
// ---------------------------------------------------------------------------------------------

/// Turn the `LOGDIR` arguments into a list of log directories, as Spinning Up does:
///
/// - an existing directory written with a trailing `/` (or `.`/`..`) is used as it is;
/// - anything else is a prefix: every directory in its parent whose name starts with the last
///   path component is used, in sorted order (so `data/ppo` gives `data/ppo` itself *and*
///   `data/ppo_big`, while `data/ppo/` gives only `data/ppo`);
/// - then `select` keeps the directories whose path contains all of its substrings and
///   `exclude` drops those that contain any of its substrings.
///
/// An argument that matches no directory is an error, and so is an empty final list.
pub fn find_logdirs<S: AsRef<str>>(
    logdirs: &[S],
    select: &[String],
    exclude: &[String],
) -> Result<Vec<PathBuf>> {
    let mut found = Vec::new();
    for arg in logdirs {
        let arg = arg.as_ref();
        let path = Path::new(arg);
        let trailing_slash = arg.ends_with('/') || arg.ends_with(std::path::MAIN_SEPARATOR);
        if path.is_dir() && (trailing_slash || path.file_name().is_none()) {
            found.push(path.to_path_buf());
            continue;
        }
        if trailing_slash {
            // A trailing `/` means "this directory", never a prefix.
            let bare = arg.trim_end_matches(['/', std::path::MAIN_SEPARATOR]);
            bail!(
                "'{arg}' is not a directory (a trailing / takes the directory as it is; \
                 write '{bare}' to match directories whose names start with it)"
            );
        }
        let (Some(parent), Some(prefix)) = (path.parent(), path.file_name()) else {
            bail!("'{arg}' is not a directory or a prefix of one");
        };
        let prefix = prefix.to_string_lossy();
        // `Path::new("ppo").parent()` is `Some("")`: list the current directory then.
        let listed = if parent.as_os_str().is_empty() {
            Path::new(".")
        } else {
            parent
        };
        let entries = fs::read_dir(listed).with_context(|| {
            format!("cannot complete '{arg}': cannot list {}", listed.display())
        })?;
        let mut matches: Vec<PathBuf> = entries
            .filter_map(|entry| entry.ok())
            .filter(|entry| entry.file_name().to_string_lossy().starts_with(&*prefix))
            .map(|entry| parent.join(entry.file_name()))
            .filter(|p| p.is_dir())
            .collect();
        if matches.is_empty() {
            bail!(
                "'{arg}' matches no directory (looked in {} for names starting with '{prefix}')",
                listed.display()
            );
        }
        matches.sort();
        found.extend(matches);
    }

    let before = found.len();
    found.retain(|dir| {
        let text = dir.to_string_lossy();
        select.iter().all(|s| text.contains(s.as_str()))
            && !exclude.iter().any(|s| text.contains(s.as_str()))
    });
    if found.is_empty() {
        bail!(
            "--select/--exclude removed all {before} log directories (select: {select:?}, \
             exclude: {exclude:?})"
        );
    }
    Ok(found)
}

/// Every directory at or below `logdir` that holds a `progress.txt`, in sorted order.
/// Symbolic links to directories are not followed below the top level (like `os.walk`).
pub fn find_run_dirs(logdir: &Path) -> Result<Vec<PathBuf>> {
    let mut runs = Vec::new();
    let mut stack = vec![logdir.to_path_buf()];
    while let Some(dir) = stack.pop() {
        if dir.join("progress.txt").is_file() {
            runs.push(dir.clone());
        }
        let entries =
            fs::read_dir(&dir).with_context(|| format!("cannot list {}", dir.display()))?;
        for entry in entries.filter_map(|e| e.ok()) {
            if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                stack.push(entry.path());
            }
        }
    }
    runs.sort();
    Ok(runs)
}

/// The `exp_name` recorded in a run's `config.json`, if there is one.
pub fn read_exp_name(run_dir: &Path) -> Option<String> {
    let text = fs::read_to_string(run_dir.join("config.json")).ok()?;
    let config: serde_json::Value = serde_json::from_str(&text).ok()?;
    match config.get("exp_name")? {
        serde_json::Value::String(s) if !s.is_empty() => Some(s.clone()),
        serde_json::Value::String(_) | serde_json::Value::Null => None,
        other => Some(other.to_string()),
    }
}

/// One run (one seed) and its data.
#[derive(Debug, Clone)]
pub struct Run {
    /// The directory that holds `progress.txt`.
    pub dir: PathBuf,
    /// The legend group (Spinning Up's `Condition1`).
    pub condition: String,
    /// Index of this run inside its group (Spinning Up's `Unit`).
    pub unit: usize,
    /// Index of this run among all loaded runs.
    pub index: usize,
    pub progress: Progress,
}

impl Run {
    /// The legend label used with `--count`: `condition-index` (Spinning Up's `Condition2`).
    pub fn count_label(&self) -> String {
        format!("{}-{}", self.condition, self.index)
    }
}

/// Load every run below the given log directories.
///
/// Groups: with a non-empty `legend` (which must have one entry per log directory) every run
/// below `logdirs[i]` belongs to group `legend[i]`; otherwise to the `exp_name` of its
/// `config.json`, falling back to the log directory's name when there is none.
pub fn load_runs(logdirs: &[PathBuf], legend: &[String]) -> Result<Vec<Run>> {
    if !legend.is_empty() && legend.len() != logdirs.len() {
        let list: Vec<String> = logdirs.iter().map(|d| d.display().to_string()).collect();
        let names = match legend.len() {
            1 => "1 name".to_string(),
            n => format!("{n} names"),
        };
        let dirs = match logdirs.len() {
            1 => "is 1 log directory".to_string(),
            n => format!("are {n} log directories"),
        };
        bail!(
            "--legend gives {names} but there {dirs} after autocompletion and selection ({}); \
             give one legend name per directory",
            list.join(", ")
        );
    }
    let mut runs = Vec::new();
    let mut units: HashMap<String, usize> = HashMap::new();
    for (i, logdir) in logdirs.iter().enumerate() {
        for dir in find_run_dirs(logdir)? {
            let condition = match legend.get(i) {
                Some(name) => name.clone(),
                None => read_exp_name(&dir).unwrap_or_else(|| dir_name(logdir)),
            };
            let progress = read_progress(dir.join("progress.txt"))?;
            let unit = units.entry(condition.clone()).or_insert(0);
            runs.push(Run {
                dir,
                condition,
                unit: *unit,
                index: runs.len(),
                progress,
            });
            *unit += 1;
        }
    }
    if runs.is_empty() {
        let list: Vec<String> = logdirs.iter().map(|d| d.display().to_string()).collect();
        bail!("no progress.txt found under {}", list.join(", "));
    }
    Ok(runs)
}

/// Last component of a path, for use as a name (`exp` when there is none, as in Spinning Up).
fn dir_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "exp".to_string())
}

// ---------------------------------------------------------------------------------------------
// From runs to curves
// ---------------------------------------------------------------------------------------------

/// Moving average with a window of `k` epochs, exactly as Spinning Up computes it:
///
/// ```text
/// numpy.convolve(y, ones(k), 'same') / numpy.convolve(ones_like(y), ones(k), 'same')
/// ```
///
/// Output `t` averages `y[t - k + 1 + s ..= t + s]` with `s = (k - 1) / 2`, clipped to the data,
/// so the window is centred (for even `k`, one more point on the left) and shrinks at the ends
/// instead of padding with zeros. `k <= 1` returns `y` unchanged.
pub fn smooth(y: &[f64], k: usize) -> Vec<f64> {
    if k <= 1 {
        return y.to_vec();
    }
    let n = y.len() as isize;
    let shift = ((k - 1) / 2) as isize;
    (0..n)
        .map(|t| {
            let hi = (t + shift).min(n - 1);
            let lo = (t + shift - k as isize + 1).max(0);
            let window = &y[lo as usize..=hi as usize];
            window.iter().sum::<f64>() / window.len() as f64
        })
        .collect()
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Population standard deviation (numpy's default, `ddof = 0`).
fn std_dev(values: &[f64]) -> f64 {
    let m = mean(values);
    (values.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / values.len() as f64).sqrt()
}

/// One line of a figure, with an optional shaded band around it.
#[derive(Debug, Clone, PartialEq)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points of the line.
    pub points: Vec<(f64, f64)>,
    /// Lower and upper edge of the ±1 std band, point for point with `points`.
    /// Both are empty when the curve has no band (`--count`).
    pub lower: Vec<(f64, f64)>,
    pub upper: Vec<(f64, f64)>,
}

impl Curve {
    /// A curve without a band (e.g. one run, or a live curve in the TUI).
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Curve {
        Curve {
            label: label.into(),
            points,
            lower: Vec::new(),
            upper: Vec::new(),
        }
    }
}

/// Everything needed to draw one figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// x-axis label (the x column name).
    pub xaxis: String,
    /// y-axis label and title (the value column name).
    pub value: String,
    pub curves: Vec<Curve>,
    /// Draw y on a log scale (ticks at whole decades): for the max Bellman residual of value
    /// and policy iteration, which falls geometrically.
    pub log_y: bool,
}

impl Figure {
    /// `((x_min, x_max), (y_min, y_max))` over all points and bands, with a 5% margin on y.
    /// `None` when there is no finite point.
    pub fn bounds(&self) -> Option<((f64, f64), (f64, f64))> {
        data_bounds(&self.curves)
    }
}

/// The curves with each y replaced by its base-10 logarithm; values that are not positive
/// (a residual of exactly 0) go a decade below the smallest positive one.
pub fn log10_curves(curves: &[Curve]) -> Vec<Curve> {
    let smallest = curves
        .iter()
        .flat_map(|c| c.points.iter().chain(&c.lower).chain(&c.upper))
        .map(|p| p.1)
        .filter(|y| *y > 0.0 && y.is_finite())
        .fold(f64::INFINITY, f64::min);
    let floor = if smallest.is_finite() {
        smallest.log10().floor() - 1.0
    } else {
        -12.0
    };
    let log = |ps: &[(f64, f64)]| -> Vec<(f64, f64)> {
        ps.iter()
            .map(|&(x, y)| (x, if y > 0.0 { y.log10() } else { floor }))
            .collect()
    };
    curves
        .iter()
        .map(|c| Curve {
            label: c.label.clone(),
            points: log(&c.points),
            lower: log(&c.lower),
            upper: log(&c.upper),
        })
        .collect()
}

/// The y bounds of a log-scale chart, in powers of ten, and its tick labels: whole decades
/// that hold every value, widened so that the (at most 5) ticks fall on whole decades.
pub fn log_ticks(curves: &[Curve]) -> ((f64, f64), Vec<String>) {
    let ys = curves
        .iter()
        .flat_map(|c| c.points.iter().chain(&c.lower).chain(&c.upper))
        .map(|p| p.1)
        .filter(|y| y.is_finite());
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
        (a.min(y), b.max(y))
    });
    let (mut lo, hi) = if lo <= hi {
        (lo.floor(), hi.ceil())
    } else {
        (0.0, 1.0)
    };
    if hi <= lo {
        lo = hi - 1.0;
    }
    // Ticks every `step` decades, at most 5 of them.
    let span = (hi - lo) as i64;
    let step = (span + 3) / 4;
    let lo = hi - (step * ((span + step - 1) / step)) as f64;
    let n = ((hi - lo) as i64 / step) as usize + 1;
    let labels = (0..n)
        .map(|i| decade_label(lo as i64 + step * i as i64))
        .collect();
    ((lo, hi), labels)
}

/// The tick label of the decade 10^k: plain for 0.01 to 1000, else `1e-7`.
pub fn decade_label(k: i64) -> String {
    match k {
        0..=3 => 10i64.pow(k as u32).to_string(),
        -2..=-1 => 10f64.powi(k as i32).to_string(),
        _ => format!("1e{k}"),
    }
}

/// The bounds used by both the file and the terminal charts.
fn data_bounds(curves: &[Curve]) -> Option<((f64, f64), (f64, f64))> {
    let mut xs = (f64::INFINITY, f64::NEG_INFINITY);
    let mut ys = (f64::INFINITY, f64::NEG_INFINITY);
    let all = curves
        .iter()
        .flat_map(|c| c.points.iter().chain(&c.lower).chain(&c.upper));
    for &(x, y) in all {
        if x.is_finite() && y.is_finite() {
            xs = (xs.0.min(x), xs.1.max(x));
            ys = (ys.0.min(y), ys.1.max(y));
        }
    }
    if xs.0 > xs.1 {
        return None;
    }
    // A flat range (one point, or a constant column) still needs some extent to draw.
    let widen = |(lo, hi): (f64, f64)| {
        if hi > lo {
            (lo, hi)
        } else {
            let pad = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
            (lo - pad, hi + pad)
        }
    };
    let xs = widen(xs);
    let ys = widen(ys);
    let margin = (ys.1 - ys.0) * 0.05;
    Some((xs, (ys.0 - margin, ys.1 + margin)))
}

/// The x column to use: `asked`, except that the planners value_iteration and policy_iteration
/// take no environment steps, so for their runs the default `TotalEnvInteracts` becomes their
/// `Sweep` or `Iteration` counter.
fn x_column(runs: &[Run], asked: &str) -> String {
    let has = |r: &Run, c: &str| r.progress.columns.iter().any(|k| k == c);
    if asked != "TotalEnvInteracts" || runs.is_empty() || runs.iter().any(|r| has(r, asked)) {
        return asked.to_string();
    }
    for alt in ["Sweep", "Iteration"] {
        if runs.iter().all(|r| has(r, alt)) {
            eprintln!("note: these runs log no TotalEnvInteracts (they plan on the model); the x axis is {alt}");
            return alt.to_string();
        }
    }
    asked.to_string()
}

/// The (x, y) series of one run, with y smoothed; an error names the run and its columns.
fn run_series(run: &Run, xaxis: &str, value: &str, k: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    let missing = |name: &str| {
        let what = if name == PERFORMANCE {
            "neither an AverageTestEpRet nor an AverageEpRet column (needed for Performance)"
                .to_string()
        } else {
            format!("no column '{name}'")
        };
        anyhow!(
            "{} has {what}; its columns are: {}",
            run.dir.join("progress.txt").display(),
            run.progress.columns.join(", ")
        )
    };
    let x = run.progress.column(xaxis).ok_or_else(|| missing(xaxis))?;
    let y = run.progress.column(value).ok_or_else(|| missing(value))?;
    Ok((x, smooth(&y, k)))
}

/// Build the curves of one figure: `value` against `xaxis` for every run.
///
/// With `count`, one curve per run, labelled [`Run::count_label`]. Otherwise one curve per
/// group (in order of first appearance): at every row index the estimator over the runs that
/// have that row, with a ±1 (population) std band; see the module docs for the alignment.
/// Non-finite values are left out. Runs without rows are skipped; it is an error if no data
/// is left at all.
pub fn build_figure(
    runs: &[Run],
    xaxis: &str,
    value: &str,
    smooth_k: usize,
    count: bool,
    est: Estimator,
) -> Result<Figure> {
    /// The (x, y) columns of one run.
    type Series = (Vec<f64>, Vec<f64>);
    // The series of every run, grouped by label (the condition, or the run with --count).
    let mut groups: Vec<(String, Vec<Series>)> = Vec::new();
    for run in runs {
        let series = run_series(run, xaxis, value, smooth_k)?;
        if run.progress.is_empty() {
            continue;
        }
        let label = if count {
            run.count_label()
        } else {
            run.condition.clone()
        };
        match groups.iter_mut().find(|(l, _)| *l == label) {
            Some((_, members)) => members.push(series),
            None => groups.push((label, vec![series])),
        }
    }

    let mut curves = Vec::new();
    for (label, members) in groups {
        let mut curve = Curve::new(label, Vec::new());
        let longest = members.iter().map(|(x, _)| x.len()).max().unwrap_or(0);
        for row in 0..longest {
            // The (x, y) of every member run that has a finite value at this row.
            let (xs, ys): (Vec<f64>, Vec<f64>) = members
                .iter()
                .filter_map(|(x, y)| Some((*x.get(row)?, *y.get(row)?)))
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .unzip();
            if ys.is_empty() {
                continue;
            }
            let x = mean(&xs);
            let centre = est.apply(&ys);
            curve.points.push((x, centre));
            if !count {
                let sd = std_dev(&ys);
                curve.lower.push((x, centre - sd));
                curve.upper.push((x, centre + sd));
            }
        }
        if !curve.points.is_empty() {
            curves.push(curve);
        }
    }
    if curves.is_empty() {
        bail!(
            "no data to plot for {value} against {xaxis}: the runs have no finite values \
             (an epoch in which no episode finished logs NaN returns, and so does a run with \
             num_test_episodes 0: try another --value, or runs with longer epochs)"
        );
    }
    Ok(Figure {
        xaxis: xaxis.to_string(),
        value: value.to_string(),
        curves,
        log_y: false,
    })
}

// ---------------------------------------------------------------------------------------------
// Tick labels and legend placement (shared by the file and terminal charts)
// ---------------------------------------------------------------------------------------------

/// Format an axis tick. `span` is the axis range and decides the number of decimals; with
/// `suffix`, thousands and millions are written `40k`, `1.2M` (Spinning Up switches its x axis
/// to scientific notation above 5e3 for the same reason: step counts are long numbers).
pub fn format_tick(value: f64, span: f64, suffix: bool) -> String {
    let (scaled, unit, scaled_span) = if suffix && value.abs() >= 1e6 {
        (value / 1e6, "M", span / 1e6)
    } else if suffix && value.abs() >= 1e3 {
        (value / 1e3, "k", span / 1e3)
    } else {
        (value, "", span)
    };
    // Enough decimals to tell ticks span/50 apart (finer than any grid), no trailing zeros.
    let decimals = if scaled_span > 0.0 && scaled_span.is_finite() {
        (-(scaled_span / 50.0).log10()).ceil().clamp(0.0, 8.0) as usize
    } else {
        2
    };
    let mut text = format!("{scaled:.decimals$}");
    if text.contains('.') {
        text = text.trim_end_matches('0').trim_end_matches('.').to_string();
    }
    if text == "-0" {
        text = "0".to_string();
    }
    text + unit
}

/// Whether an axis with these bounds gets `k`/`M` suffixes.
fn wants_suffix((lo, hi): (f64, f64)) -> bool {
    lo.abs().max(hi.abs()) > 5e3
}

/// The four corners a legend can go in, in matplotlib's order of preference for `loc='best'`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    UpperRight,
    UpperLeft,
    LowerLeft,
    LowerRight,
}

/// The corner that covers the fewest data points (a simple `loc='best'`): each corner box is
/// 40% of the width and 30% of the height of the data bounds.
pub fn best_corner(curves: &[Curve]) -> Corner {
    let Some(((x0, x1), (y0, y1))) = data_bounds(curves) else {
        return Corner::UpperRight;
    };
    let corners = [
        Corner::UpperRight,
        Corner::UpperLeft,
        Corner::LowerLeft,
        Corner::LowerRight,
    ];
    let in_corner = |corner: Corner, (x, y): (f64, f64)| {
        let fx = (x - x0) / (x1 - x0);
        let fy = (y - y0) / (y1 - y0);
        let right = fx >= 0.6;
        let left = fx <= 0.4;
        let top = fy >= 0.7;
        let bottom = fy <= 0.3;
        match corner {
            Corner::UpperRight => right && top,
            Corner::UpperLeft => left && top,
            Corner::LowerLeft => left && bottom,
            Corner::LowerRight => right && bottom,
        }
    };
    // Sample every segment, not only its end points: a line crossing a corner occupies it.
    let mut points: Vec<(f64, f64)> = Vec::new();
    for line in curves.iter().flat_map(|c| [&c.points, &c.lower, &c.upper]) {
        points.extend(line.first().copied());
        for pair in line.windows(2) {
            let ((ax, ay), (bx, by)) = (pair[0], pair[1]);
            points.extend((1..=10).map(|i| {
                let t = f64::from(i) / 10.0;
                (ax + (bx - ax) * t, ay + (by - ay) * t)
            }));
        }
    }
    // min_by_key keeps the first of equal counts, so ties go by the order above.
    corners
        .into_iter()
        .min_by_key(|&corner| points.iter().filter(|&&p| in_corner(corner, p)).count())
        .unwrap_or(Corner::UpperRight)
}

// ---------------------------------------------------------------------------------------------
// PNG / SVG output with plotters
// ---------------------------------------------------------------------------------------------

/// Size of the written images in pixels (4:3, like matplotlib's default figure).
pub const IMAGE_SIZE: (u32, u32) = (800, 600);

/// The font used for all text in PNG files (and for text measurement in SVG files). It is
/// compiled into the binary, so no font or font library has to be installed.
static FONT_BYTES: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The font family name under which [`FONT_BYTES`] is registered with plotters.
const FONT: &str = "sans-serif";

/// Register the embedded font with plotters (once per process).
fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, plotters::style::FontStyle::Normal, FONT_BYTES).is_ok()
    });
    if ok {
        Ok(())
    } else {
        bail!("the embedded font assets/fonts/DejaVuSans.ttf could not be loaded")
    }
}

/// Seaborn's "deep" palette, the colours of Spinning Up's plots.
const PALETTE: [(u8, u8, u8); 10] = [
    (0x4C, 0x72, 0xB0),
    (0xDD, 0x84, 0x52),
    (0x55, 0xA8, 0x68),
    (0xC4, 0x4E, 0x52),
    (0x81, 0x72, 0xB3),
    (0x93, 0x78, 0x60),
    (0xDA, 0x8B, 0xC3),
    (0x8C, 0x8C, 0x8C),
    (0xCC, 0xB9, 0x74),
    (0x64, 0xB5, 0xCD),
];

/// Draw a figure on any plotters backend, in the style of seaborn's `darkgrid`.
fn draw_figure<DB: plotters::prelude::DrawingBackend>(
    root: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    fig: &Figure,
) -> Result<()> {
    use plotters::prelude::{
        ChartBuilder, Circle, PathElement, Polygon, RGBColor, SeriesLabelPosition, WHITE,
    };
    use plotters::series::LineSeries;
    use plotters::style::Color as _;

    // plotters' errors borrow the backend's error type; turn them into plain messages.
    let err = |e: plotters::drawing::DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");

    // A log scale: draw log10 of every y, with labels at whole decades only.
    let logged;
    let fig = if fig.log_y {
        logged = Figure {
            value: format!("{} (log scale)", fig.value),
            curves: log10_curves(&fig.curves),
            ..fig.clone()
        };
        &logged
    } else {
        fig
    };
    let ((x0, x1), (mut y0, mut y1)) = fig
        .bounds()
        .ok_or_else(|| anyhow!("nothing to draw for {}", fig.value))?;
    if fig.log_y {
        (y0, y1) = log_ticks(&fig.curves).0;
    }
    let x_suffix = wants_suffix((x0, x1));
    let y_suffix = wants_suffix((y0, y1));

    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(&fig.value, (FONT, 24))
        .margin(18)
        .x_label_area_size(56)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;

    // seaborn darkgrid: grey-blue plotting area, white grid lines, no minor grid.
    chart
        .plotting_area()
        .fill(&RGBColor(0xEA, 0xEA, 0xF2))
        .map_err(err)?;
    let x_fmt = |v: &f64| format_tick(*v, x1 - x0, x_suffix);
    let y_fmt = |v: &f64| {
        if !fig.log_y {
            format_tick(*v, y1 - y0, y_suffix)
        } else if (v - v.round()).abs() < 1e-9 {
            decade_label(v.round() as i64)
        } else {
            String::new()
        }
    };
    let y_labels = if fig.log_y {
        ((y1 - y0) as usize + 1).clamp(2, 12)
    } else {
        7
    };
    chart
        .configure_mesh()
        .bold_line_style(WHITE.stroke_width(1))
        .max_light_lines(0)
        .axis_style(RGBColor(0xCC, 0xCC, 0xCC))
        .x_labels(7)
        .y_labels(y_labels)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 19))
        .x_desc(&fig.xaxis)
        .y_desc(&fig.value)
        .draw()
        .map_err(err)?;

    let colour = |i: usize| {
        let (r, g, b) = PALETTE[i % PALETTE.len()];
        RGBColor(r, g, b)
    };

    // Bands first, so that every line is drawn on top of every band.
    for (i, curve) in fig.curves.iter().enumerate() {
        if curve.upper.len() >= 2 {
            let outline: Vec<(f64, f64)> = curve
                .upper
                .iter()
                .chain(curve.lower.iter().rev())
                .copied()
                .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    colour(i).mix(0.25).filled(),
                )))
                .map_err(err)?;
        }
    }
    for (i, curve) in fig.curves.iter().enumerate() {
        let c = colour(i);
        let series = if curve.points.len() == 1 {
            // A single epoch: a line would be invisible, draw a dot.
            chart.draw_series(std::iter::once(Circle::new(curve.points[0], 4, c.filled())))
        } else {
            chart.draw_series(LineSeries::new(
                curve.points.iter().copied(),
                c.stroke_width(2),
            ))
        };
        series
            .map_err(err)?
            .label(curve.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], c.stroke_width(3)));
    }

    let position = match best_corner(&fig.curves) {
        Corner::UpperRight => SeriesLabelPosition::UpperRight,
        Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
        Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
        Corner::LowerRight => SeriesLabelPosition::LowerRight,
    };
    chart
        .configure_series_labels()
        .position(position)
        .margin(12)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(0xCC, 0xCC, 0xCC))
        .label_font((FONT, 15))
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// The image formats [`write_figure`] can write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageFormat {
    Png,
    Svg,
}

impl ImageFormat {
    /// The format for a file name's extension (`.png` or `.svg`, any case).
    pub fn from_path(path: &Path) -> Result<ImageFormat> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        match ext.as_deref() {
            Some("png") => Ok(ImageFormat::Png),
            Some("svg") => Ok(ImageFormat::Svg),
            _ => bail!(
                "cannot write {}: the output file must end in .png or .svg",
                path.display()
            ),
        }
    }
}

/// Something drawn on a plotters backend: a learning-curve figure or a value map.
pub(crate) trait Drawing {
    fn draw<DB: plotters::prelude::DrawingBackend>(
        &self,
        root: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()>;
}

impl Drawing for Figure {
    fn draw<DB: plotters::prelude::DrawingBackend>(
        &self,
        root: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()> {
        draw_figure(root, self)
    }
}

/// Write `drawing` as PNG or SVG, chosen by the file name's extension; a missing directory or
/// another extension is refused by name.
pub(crate) fn write_image(path: &Path, drawing: &impl Drawing) -> Result<()> {
    use plotters::prelude::{BitMapBackend, IntoDrawingArea, SVGBackend};
    let format = ImageFormat::from_path(path)?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!(
                "cannot write {}: no directory {}",
                path.display(),
                dir.display()
            );
        }
    }
    ensure_font()?;
    let result = match format {
        ImageFormat::Png => {
            // Text through GlyphFix: plotters' own glyph placement drops the side bearings.
            let backend = glyphs::GlyphFix::new(BitMapBackend::new(path, IMAGE_SIZE), FONT_BYTES)
                .map_err(|_| {
                anyhow!("the embedded font assets/fonts/DejaVuSans.ttf is invalid")
            })?;
            drawing.draw(&backend.into_drawing_area())
        }
        ImageFormat::Svg => drawing.draw(&SVGBackend::new(path, IMAGE_SIZE).into_drawing_area()),
    };
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Write a figure as PNG or SVG, chosen by the file name's extension.
pub fn write_figure(path: &Path, fig: &Figure) -> Result<()> {
    write_image(path, fig)
}

/// Where the figure of `value` goes: `-o FILE` as given for a single value, `FILE` with
/// `_<value>` appended to its stem for several values, `plot_<value>.png` without `-o`.
pub fn output_path(output: Option<&Path>, value: &str, several: bool) -> Result<PathBuf> {
    // Column names are plain words in practice; keep file names safe anyway.
    let safe: String = value
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let Some(output) = output else {
        return Ok(PathBuf::from(format!("plot_{safe}.png")));
    };
    ImageFormat::from_path(output)?;
    if !several {
        return Ok(output.to_path_buf());
    }
    let stem = output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let ext = output
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_default();
    Ok(output.with_file_name(format!("{stem}_{safe}.{ext}")))
}

// ---------------------------------------------------------------------------------------------
// Terminal charts with ratatui
// ---------------------------------------------------------------------------------------------

/// Line colours of terminal charts (basic ANSI colours, which every terminal has).
pub const TERM_PALETTE: [ratatui::style::Color; 6] = [
    ratatui::style::Color::Cyan,
    ratatui::style::Color::Yellow,
    ratatui::style::Color::Magenta,
    ratatui::style::Color::Green,
    ratatui::style::Color::Red,
    ratatui::style::Color::Blue,
];

/// A ratatui [`Chart`](ratatui::widgets::Chart) of the given curves: braille lines in
/// [`TERM_PALETTE`] colours, ±1 std bands as dark grey lines, labelled axes (3 ticks on x, 5
/// on y) and a legend in the emptiest corner.
///
/// The chart borrows the curves' points. Wrap it in a block with `.block(...)` if you want a
/// frame, then render it like any widget, e.g. `frame.render_widget(chart, area)`.
pub fn chart_widget<'a>(
    curves: &'a [Curve],
    x_label: &str,
    y_label: &str,
) -> ratatui::widgets::Chart<'a> {
    use ratatui::layout::Constraint;
    use ratatui::style::{Color, Style};
    use ratatui::symbols::Marker;
    use ratatui::widgets::{Axis, Chart, Dataset, GraphType, LegendPosition};

    let line = |data: &'a [(f64, f64)], colour: Color| {
        Dataset::default()
            .data(data)
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::default().fg(colour))
    };
    // Band edges first: datasets drawn later win the cells they share.
    let mut datasets: Vec<Dataset<'a>> = Vec::new();
    for curve in curves {
        datasets.push(line(&curve.lower, Color::DarkGray));
        datasets.push(line(&curve.upper, Color::DarkGray));
    }
    for (i, curve) in curves.iter().enumerate() {
        let colour = TERM_PALETTE[i % TERM_PALETTE.len()];
        datasets.push(line(&curve.points, colour).name(curve.label.clone()));
    }

    let ((x0, x1), (y0, y1)) = data_bounds(curves).unwrap_or(((0.0, 1.0), (0.0, 1.0)));
    let x_suffix = wants_suffix((x0, x1));
    let y_suffix = wants_suffix((y0, y1));
    let ticks = |lo: f64, hi: f64, n: usize, suffix: bool| -> Vec<String> {
        (0..n)
            .map(|i| format_tick(lo + (hi - lo) * i as f64 / (n - 1) as f64, hi - lo, suffix))
            .collect()
    };
    let axis_style = Style::default().fg(Color::Gray);
    let legend = match best_corner(curves) {
        Corner::UpperRight => LegendPosition::TopRight,
        Corner::UpperLeft => LegendPosition::TopLeft,
        Corner::LowerLeft => LegendPosition::BottomLeft,
        Corner::LowerRight => LegendPosition::BottomRight,
    };
    Chart::new(datasets)
        .x_axis(
            Axis::default()
                .title(x_label.to_string())
                .style(axis_style)
                .bounds([x0, x1])
                .labels(ticks(x0, x1, 3, x_suffix)),
        )
        .y_axis(
            Axis::default()
                .title(y_label.to_string())
                .style(axis_style)
                .bounds([y0, y1])
                .labels(ticks(y0, y1, 5, y_suffix)),
        )
        .legend_position(Some(legend))
        // Show the legend unless it would take more than half the chart.
        .hidden_legend_constraints((Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)))
}

/// Render [`chart_widget`] into `area` of `buf`, framed by a block titled `title` (no frame
/// when `title` is empty).
pub fn render_chart(
    area: ratatui::layout::Rect,
    buf: &mut ratatui::buffer::Buffer,
    curves: &[Curve],
    x_label: &str,
    y_label: &str,
    title: &str,
) {
    use ratatui::widgets::{Block, Widget};
    let mut chart = chart_widget(curves, x_label, y_label);
    if !title.is_empty() {
        chart = chart.block(Block::bordered().title(format!(" {title} ")));
    }
    chart.render(area, buf);
}

/// A figure rendered as text, `width` x `height` cells, with ANSI colour codes if `colour`.
pub fn figure_to_ansi(fig: &Figure, width: u16, height: u16, colour: bool) -> String {
    let area = ratatui::layout::Rect::new(0, 0, width, height);
    let mut buf = ratatui::buffer::Buffer::empty(area);
    if fig.log_y {
        let y = format!("log10 {}", fig.value);
        render_chart(
            area,
            &mut buf,
            &log10_curves(&fig.curves),
            &fig.xaxis,
            &y,
            &y,
        );
    } else {
        render_chart(
            area,
            &mut buf,
            &fig.curves,
            &fig.xaxis,
            &fig.value,
            &fig.value,
        );
    }
    buffer_to_ansi(&buf, colour)
}

/// Turn a ratatui buffer into printable lines: the cells' symbols, plus ANSI SGR codes for
/// their colours and bold/dim when `colour` is true. Every line ends with a reset and `\n`.
pub fn buffer_to_ansi(buf: &ratatui::buffer::Buffer, colour: bool) -> String {
    use ratatui::style::Modifier;
    let area = buf.area;
    let mut out = String::new();
    for y in area.top()..area.bottom() {
        let mut current: Option<(ratatui::style::Color, ratatui::style::Color, Modifier)> = None;
        let mut x = area.left();
        while x < area.right() {
            let cell = &buf[(x, y)];
            let symbol = cell.symbol();
            if colour {
                let style = (cell.fg, cell.bg, cell.modifier);
                if current != Some(style) {
                    out.push_str(&sgr(style.0, style.1, style.2));
                    current = Some(style);
                }
            }
            out.push_str(symbol);
            // A wide character (e.g. CJK in an exp_name) covers the next cell too.
            let width = ratatui::text::Span::raw(symbol).width().max(1) as u16;
            x = x.saturating_add(width);
        }
        if colour {
            out.push_str("\x1b[0m");
        }
        out.push('\n');
    }
    out
}

/// The SGR escape sequence for a cell style (starting from a reset).
fn sgr(
    fg: ratatui::style::Color,
    bg: ratatui::style::Color,
    modifier: ratatui::style::Modifier,
) -> String {
    use ratatui::style::{Color, Modifier};
    let code = |c: Color, base: u8| -> Option<String> {
        // `base` is 30 for foreground and 40 for background.
        let bright = base + 60;
        Some(match c {
            Color::Reset => return None,
            Color::Black => format!("{base}"),
            Color::Red => format!("{}", base + 1),
            Color::Green => format!("{}", base + 2),
            Color::Yellow => format!("{}", base + 3),
            Color::Blue => format!("{}", base + 4),
            Color::Magenta => format!("{}", base + 5),
            Color::Cyan => format!("{}", base + 6),
            Color::Gray => format!("{}", base + 7),
            Color::DarkGray => format!("{bright}"),
            Color::LightRed => format!("{}", bright + 1),
            Color::LightGreen => format!("{}", bright + 2),
            Color::LightYellow => format!("{}", bright + 3),
            Color::LightBlue => format!("{}", bright + 4),
            Color::LightMagenta => format!("{}", bright + 5),
            Color::LightCyan => format!("{}", bright + 6),
            Color::White => format!("{}", bright + 7),
            Color::Rgb(r, g, b) => format!("{};2;{r};{g};{b}", base + 8),
            Color::Indexed(i) => format!("{};5;{i}", base + 8),
        })
    };
    let mut codes = vec!["0".to_string()];
    if modifier.contains(Modifier::BOLD) {
        codes.push("1".to_string());
    }
    if modifier.contains(Modifier::DIM) {
        codes.push("2".to_string());
    }
    codes.extend(code(fg, 30));
    codes.extend(code(bg, 40));
    format!("\x1b[{}m", codes.join(";"))
}

/// Terminal size for `--term`, leaving one line for the shell prompt (100x30 if unknown).
fn terminal_size() -> (u16, u16) {
    match crossterm::terminal::size() {
        Ok((w, h)) if w >= 20 && h >= 8 => (w, h - 1),
        _ => (100, 30),
    }
}

/// True unless the `NO_COLOR` environment variable is set to a non-empty value
/// (<https://no-color.org>).
/// `--smooth k`: a window of at least one epoch.
fn parse_smooth(s: &str) -> std::result::Result<usize, String> {
    match s.parse::<usize>() {
        Ok(k) if k >= 1 => Ok(k),
        _ => Err(format!(
            "'{s}' is not a window size: give a whole number of epochs, 1 or more (1 = no smoothing)"
        )),
    }
}

/// Colours only for a terminal (not a file or a pipe), and not when NO_COLOR is set.
fn colour_enabled() -> bool {
    use std::io::IsTerminal;
    std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none_or(|v| v.is_empty())
}

// ---------------------------------------------------------------------------------------------
// The command
// ---------------------------------------------------------------------------------------------

/// Run `spinup-tutor plot`: find and load the runs, build one figure per `--value`, draw each
/// in the terminal (`--term`) and/or write it to a file. Returns the files written; the caller
/// reports them (the `plot` subcommand prints a `wrote FILE` line for each).
pub fn plot(args: &PlotArgs) -> Result<Vec<PathBuf>> {
    if args.value_map {
        if args.term {
            bail!("--value-map writes a PNG or SVG file, not a terminal chart: leave out --term (the TUI's Runs tab shows the map live, key v)");
        }
        let path = value_map::plot_value_map(&args.logdir, args.epoch, args.output.as_deref())?;
        return Ok(vec![path]);
    }
    let logdirs = find_logdirs(&args.logdir, &args.select, &args.exclude)?;
    let rule = "=".repeat(50);
    let mut listing = format!("Plotting from...\n{rule}\n\n");
    for dir in &logdirs {
        let _ = writeln!(listing, "{}", dir.display());
    }
    println!("{listing}\n{rule}");

    let runs = load_runs(&logdirs, &args.legend)?;
    for run in runs.iter().filter(|r| r.progress.is_empty()) {
        eprintln!(
            "warning: {} has no data rows yet; skipping it",
            run.dir.join("progress.txt").display()
        );
    }

    // Build every figure before drawing any, so that a bad column name fails early.
    let xaxis = x_column(&runs, &args.xaxis);
    let switched = xaxis != args.xaxis;
    let planners = matches!(xaxis.as_str(), "Sweep" | "Iteration");
    let figures = args
        .value
        .iter()
        .map(|value| {
            // A planner's Performance is its one evaluation at the end: its progress is the
            // residual, on a log scale.
            let (value, log_y) = if switched && planners && value == PERFORMANCE {
                eprintln!("note: for planning runs the chart is MaxResidual per {xaxis}, on a log scale (-y AverageEpRet for the final return)");
                ("MaxResidual", true)
            } else {
                (value.as_str(), args.logy || (planners && value == "MaxResidual"))
            };
            let mut fig = build_figure(&runs, &xaxis, value, args.smooth, args.count, args.est)?;
            let lowest = fig
                .curves
                .iter()
                .flat_map(|c| c.points.iter())
                .map(|p| p.1)
                .filter(|y| y.is_finite())
                .fold(f64::INFINITY, f64::min);
            if args.logy && lowest < 0.0 {
                bail!("--logy needs positive values, but {value} goes down to {lowest}: leave out --logy, or plot a column that is never negative");
            }
            fig.log_y = log_y;
            Ok(fig)
        })
        .collect::<Result<Vec<_>>>()?;

    if args.term {
        let (width, height) = terminal_size();
        let colour = colour_enabled();
        for fig in &figures {
            print!("{}", figure_to_ansi(fig, width, height, colour));
        }
    }

    let mut written = Vec::new();
    if !args.term || args.output.is_some() {
        let several = figures.len() > 1;
        for fig in &figures {
            let path = output_path(args.output.as_deref(), &fig.value, several)?;
            write_figure(&path, fig)?;
            written.push(path);
        }
    }
    Ok(written)
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_close(a: &[f64], b: &[f64]) {
        assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() < 1e-9, "{a:?} vs {b:?}");
        }
    }

    /// Write a run directory with the given progress.txt text and optional exp_name.
    fn write_run(dir: &Path, progress: &str, exp_name: Option<&str>) {
        fs::create_dir_all(dir).unwrap();
        fs::write(dir.join("progress.txt"), progress).unwrap();
        if let Some(name) = exp_name {
            let config = serde_json::json!({
                "exp_name": name,
                "logger_kwargs": {"exp_name": name, "output_dir": dir.display().to_string()},
            });
            fs::write(dir.join("config.json"), config.to_string()).unwrap();
        }
    }

    const SIMPLE: &str =
        "Epoch\tAverageEpRet\tTotalEnvInteracts\n0\t1\t100\n1\t3\t200\n2\t5\t300\n";

    #[test]
    fn smoothing_matches_numpy_convolve_same() {
        let y = [1.0, 2.0, 4.0, 8.0, 16.0];
        // Values computed by hand from the formula (and checked against numpy).
        assert_close(&smooth(&y, 1), &y);
        assert_close(&smooth(&y, 0), &y);
        assert_close(&smooth(&y, 2), &[1.0, 1.5, 3.0, 6.0, 12.0]);
        assert_close(
            &smooth(&y, 3),
            &[1.5, 7.0 / 3.0, 14.0 / 3.0, 28.0 / 3.0, 12.0],
        );
        assert_close(&smooth(&y, 4), &[1.5, 7.0 / 3.0, 3.75, 7.5, 28.0 / 3.0]);
        assert_close(&smooth(&y, 5), &[7.0 / 3.0, 3.75, 6.2, 7.5, 28.0 / 3.0]);
        // Wider than the data: every point averages the whole (clipped) window.
        assert_close(&smooth(&[2.0, 4.0], 9), &[3.0, 3.0]);
        assert!(smooth(&[], 3).is_empty());
    }

    #[test]
    fn parses_header_rows_and_trailing_blank_line() {
        let p = Progress::parse(&format!("{SIMPLE}\n\n")).unwrap();
        assert_eq!(p.columns, ["Epoch", "AverageEpRet", "TotalEnvInteracts"]);
        assert_eq!(p.len(), 3);
        assert_eq!(
            p.column("TotalEnvInteracts").unwrap(),
            [100.0, 200.0, 300.0]
        );
        assert_eq!(p.column("Nope"), None);
    }

    #[test]
    fn torn_last_line_is_skipped() {
        // Too few fields.
        let p = Progress::parse(&format!("{SIMPLE}3\t7")).unwrap();
        assert_eq!(p.len(), 3);
        // Right number of fields, but a number cut in its exponent.
        let p = Progress::parse(&format!("{SIMPLE}3\t7\t1e")).unwrap();
        assert_eq!(p.len(), 3);
        // Windows line endings and Python's special values are fine.
        let p = Progress::parse("a\tb\r\n1.5e-05\tnan\r\n-inf\tTrue\r\n").unwrap();
        assert_eq!(p.rows[0][0], 1.5e-5);
        assert!(p.rows[0][1].is_nan());
        assert_eq!(p.rows[1], [f64::NEG_INFINITY, 1.0]);
    }

    #[test]
    fn bad_line_in_the_middle_is_an_error() {
        let err = Progress::parse("a\tb\n1\t2\n3\n5\t6\n").unwrap_err();
        assert!(err.to_string().contains("line 3"), "{err}");
        let err = Progress::parse("a\tb\n1\tx\n5\t6\n").unwrap_err();
        assert!(err.to_string().contains("'x' is not a number"), "{err}");
        assert!(Progress::parse("\n\n").is_err());
        // Empty cells are NaN, as pandas reads them.
        let p = Progress::parse("a\tb\n1\t\n").unwrap();
        assert!(p.rows[0][1].is_nan());
    }

    #[test]
    fn performance_falls_back_from_test_return_to_return() {
        let on_policy = Progress::parse("AverageEpRet\tX\n1\t0\n").unwrap();
        assert_eq!(on_policy.performance_column(), Some("AverageEpRet"));
        assert_eq!(on_policy.column(PERFORMANCE).unwrap(), [1.0]);

        let off_policy = Progress::parse("AverageEpRet\tAverageTestEpRet\n1\t2\n").unwrap();
        assert_eq!(off_policy.performance_column(), Some("AverageTestEpRet"));
        assert_eq!(off_policy.column(PERFORMANCE).unwrap(), [2.0]);

        let neither = Progress::parse("LossPi\n1\n").unwrap();
        assert_eq!(neither.column(PERFORMANCE), None);

        // A real column named Performance wins.
        let real = Progress::parse("AverageEpRet\tPerformance\n1\t9\n").unwrap();
        assert_eq!(real.column(PERFORMANCE).unwrap(), [9.0]);
    }

    #[test]
    fn prefix_completion_select_and_exclude() {
        let tmp = tempfile::tempdir().unwrap();
        let data = tmp.path().join("data");
        for name in ["bench_algo1", "bench_algo2", "bench_algo10", "other"] {
            fs::create_dir_all(data.join(name)).unwrap();
        }
        fs::write(data.join("bench_algo_notes.txt"), "not a directory").unwrap();
        let d = |name: &str| data.join(name);
        let prefix = format!("{}/bench_algo", data.display());

        let found = find_logdirs(&[&prefix], &[], &[]).unwrap();
        assert_eq!(
            found,
            [d("bench_algo1"), d("bench_algo10"), d("bench_algo2")]
        );

        // A real directory with a trailing slash is taken as it is...
        let exact = format!("{}/bench_algo1/", data.display());
        assert_eq!(find_logdirs(&[&exact], &[], &[]).unwrap().len(), 1);
        // ...without it, it is a prefix too (Spinning Up's rule).
        let no_slash = format!("{}/bench_algo1", data.display());
        assert_eq!(
            find_logdirs(&[&no_slash], &[], &[]).unwrap(),
            [d("bench_algo1"), d("bench_algo10")]
        );

        let select = ["algo1".to_string()];
        let exclude = ["algo10".to_string()];
        assert_eq!(
            find_logdirs(&[&prefix], &select, &exclude).unwrap(),
            [d("bench_algo1")]
        );
        assert!(find_logdirs(&[&prefix], &["zzz".to_string()], &[]).is_err());

        // A trailing slash on a name that is only a prefix is not completed.
        let err = find_logdirs(&[format!("{}/bench_alg/", data.display())], &[], &[]).unwrap_err();
        assert!(err.to_string().contains("is not a directory"), "{err}");

        let err = find_logdirs(&[format!("{}/nothing", data.display())], &[], &[]).unwrap_err();
        assert!(err.to_string().contains("matches no directory"), "{err}");
    }

    #[test]
    fn runs_are_grouped_by_exp_name_with_units() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        write_run(&root.join("a/a_s0"), SIMPLE, Some("alpha"));
        write_run(&root.join("a/a_s1"), SIMPLE, Some("alpha"));
        write_run(&root.join("a/nested/deeper/b_s0"), SIMPLE, Some("beta"));
        // No config.json: grouped under the log directory's name.
        write_run(&root.join("c/c_s0"), SIMPLE, None);

        let logdirs = [root.join("a"), root.join("c")];
        let runs = load_runs(&logdirs, &[]).unwrap();
        let summary: Vec<(&str, usize, usize)> = runs
            .iter()
            .map(|r| (r.condition.as_str(), r.unit, r.index))
            .collect();
        assert_eq!(
            summary,
            [
                ("alpha", 0, 0),
                ("alpha", 1, 1),
                ("beta", 0, 2),
                ("c", 0, 3)
            ]
        );
        assert_eq!(runs[3].count_label(), "c-3");

        let fig = build_figure(
            &runs,
            "TotalEnvInteracts",
            PERFORMANCE,
            1,
            false,
            Estimator::Mean,
        )
        .unwrap();
        let labels: Vec<&str> = fig.curves.iter().map(|c| c.label.as_str()).collect();
        assert_eq!(labels, ["alpha", "beta", "c"]);
        let fig = build_figure(
            &runs,
            "TotalEnvInteracts",
            PERFORMANCE,
            1,
            true,
            Estimator::Mean,
        )
        .unwrap();
        assert_eq!(fig.curves.len(), 4);
        assert!(fig.curves.iter().all(|c| c.lower.is_empty()));

        // With a legend, its names replace exp_name, one per log directory.
        let legend = ["A".to_string(), "C".to_string()];
        let runs = load_runs(&logdirs, &legend).unwrap();
        let conditions: Vec<&str> = runs.iter().map(|r| r.condition.as_str()).collect();
        assert_eq!(conditions, ["A", "A", "A", "C"]);
        let err = load_runs(&logdirs, &legend[..1]).unwrap_err();
        let err = err.to_string();
        assert!(
            err.contains("--legend gives 1 name but there are 2 log directories"),
            "{err}"
        );
        let err = load_runs(&logdirs[..1], &legend).unwrap_err().to_string();
        assert!(
            err.contains("--legend gives 2 names but there is 1 log directory"),
            "{err}"
        );

        fs::create_dir_all(root.join("empty")).unwrap();
        let err = load_runs(&[root.join("empty")], &[]).unwrap_err();
        assert!(err.to_string().contains("no progress.txt"), "{err}");
    }

    #[test]
    fn estimator_and_std_band_over_seeds_of_different_lengths() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        write_run(
            &root.join("s0"),
            "Epoch\tAverageEpRet\n0\t1\n1\t2\n2\t10\n",
            Some("e"),
        );
        write_run(
            &root.join("s1"),
            "Epoch\tAverageEpRet\n0\t3\n1\t6\n",
            Some("e"),
        );
        let runs = load_runs(&[root.to_path_buf()], &[]).unwrap();

        let fig = build_figure(&runs, "Epoch", "AverageEpRet", 1, false, Estimator::Mean).unwrap();
        let curve = &fig.curves[0];
        assert_eq!(curve.points, [(0.0, 2.0), (1.0, 4.0), (2.0, 10.0)]);
        // Population std: {1,3} -> 1, {2,6} -> 2, {10} -> 0.
        assert_eq!(curve.lower, [(0.0, 1.0), (1.0, 2.0), (2.0, 10.0)]);
        assert_eq!(curve.upper, [(0.0, 3.0), (1.0, 6.0), (2.0, 10.0)]);

        let fig = build_figure(&runs, "Epoch", "AverageEpRet", 1, false, Estimator::Max).unwrap();
        assert_eq!(fig.curves[0].points, [(0.0, 3.0), (1.0, 6.0), (2.0, 10.0)]);
        assert_eq!(fig.curves[0].upper[0], (0.0, 4.0));
        let fig = build_figure(&runs, "Epoch", "AverageEpRet", 1, false, Estimator::Min).unwrap();
        assert_eq!(fig.curves[0].points, [(0.0, 1.0), (1.0, 2.0), (2.0, 10.0)]);

        // Smoothing happens per run, before the seeds are combined.
        let fig = build_figure(&runs, "Epoch", "AverageEpRet", 2, false, Estimator::Mean).unwrap();
        // s0 -> [1, 1.5, 6], s1 -> [3, 4.5]
        assert_eq!(fig.curves[0].points, [(0.0, 2.0), (1.0, 3.0), (2.0, 6.0)]);
    }

    #[test]
    fn unknown_columns_are_reported_with_the_existing_ones() {
        let tmp = tempfile::tempdir().unwrap();
        write_run(&tmp.path().join("r"), SIMPLE, Some("e"));
        let runs = load_runs(&[tmp.path().to_path_buf()], &[]).unwrap();
        let err = build_figure(&runs, "Steps", PERFORMANCE, 1, false, Estimator::Mean)
            .unwrap_err()
            .to_string();
        assert!(err.contains("no column 'Steps'"), "{err}");
        assert!(
            err.contains("Epoch, AverageEpRet, TotalEnvInteracts"),
            "{err}"
        );
        let err = build_figure(&runs, "Epoch", "LossPi", 1, false, Estimator::Mean).unwrap_err();
        assert!(err.to_string().contains("'LossPi'"), "{err}");
    }

    #[test]
    fn header_only_runs_are_skipped_but_not_all_of_them() {
        let tmp = tempfile::tempdir().unwrap();
        write_run(&tmp.path().join("r0"), "Epoch\tAverageEpRet\n", Some("e"));
        let runs = load_runs(&[tmp.path().to_path_buf()], &[]).unwrap();
        assert!(build_figure(&runs, "Epoch", PERFORMANCE, 1, false, Estimator::Mean).is_err());
        write_run(
            &tmp.path().join("r1"),
            "Epoch\tAverageEpRet\n0\t5\n",
            Some("e"),
        );
        let runs = load_runs(&[tmp.path().to_path_buf()], &[]).unwrap();
        let fig = build_figure(&runs, "Epoch", PERFORMANCE, 1, false, Estimator::Mean).unwrap();
        assert_eq!(fig.curves[0].points, [(0.0, 5.0)]);
    }

    #[test]
    fn tick_labels() {
        assert_eq!(format_tick(40000.0, 200000.0, true), "40k");
        assert_eq!(format_tick(1_250_000.0, 5e5, true), "1.25M");
        assert_eq!(format_tick(1_200_000.0, 2e6, true), "1.2M");
        assert_eq!(format_tick(0.0, 2e6, true), "0");
        assert_eq!(format_tick(12000.0, 20000.0, false), "12000");
        assert_eq!(format_tick(0.25, 1.0, false), "0.25");
        assert_eq!(format_tick(-0.0001, 1.0, false), "0");
        assert_eq!(format_tick(3.0, 9.0, false), "3");
        assert!(wants_suffix((0.0, 40000.0)));
        assert!(!wants_suffix((0.0, 500.0)));
    }

    #[test]
    fn output_file_names() {
        assert_eq!(
            output_path(None, "Performance", false).unwrap(),
            PathBuf::from("plot_Performance.png")
        );
        let out = Path::new("figs/out.svg");
        assert_eq!(output_path(Some(out), "LossPi", false).unwrap(), out);
        assert_eq!(
            output_path(Some(out), "LossPi", true).unwrap(),
            PathBuf::from("figs/out_LossPi.svg")
        );
        assert!(output_path(Some(Path::new("out.jpg")), "LossPi", false).is_err());
    }

    #[test]
    fn legend_goes_to_the_emptiest_corner() {
        // A rising curve leaves the lower right corner empty... and the upper left.
        let rising = [Curve::new("r", vec![(0.0, 0.0), (1.0, 1.0), (2.0, 2.0)])];
        assert_eq!(best_corner(&rising), Corner::UpperLeft);
        // A saturating learning curve leaves the lower right corner empty.
        let learning = [Curve::new(
            "l",
            vec![(0.0, 0.0), (1.0, 0.8), (2.0, 0.95), (3.0, 1.0)],
        )];
        assert_eq!(best_corner(&learning), Corner::LowerRight);
    }

    #[test]
    fn terminal_chart_text_and_colours() {
        let fig = Figure {
            xaxis: "TotalEnvInteracts".into(),
            value: "Performance".into(),
            curves: vec![
                Curve {
                    label: "ppo".into(),
                    points: vec![(0.0, 0.0), (4000.0, 10.0), (8000.0, 50.0)],
                    lower: vec![(0.0, -1.0), (4000.0, 8.0), (8000.0, 45.0)],
                    upper: vec![(0.0, 1.0), (4000.0, 12.0), (8000.0, 55.0)],
                },
                Curve::new("vpg", vec![(0.0, 5.0), (8000.0, 20.0)]),
            ],
            log_y: false,
        };
        let plain = figure_to_ansi(&fig, 80, 24, false);
        assert_eq!(plain.lines().count(), 24);
        assert!(!plain.contains('\x1b'));
        assert!(plain.contains("Performance"));
        assert!(plain.contains("TotalEnvInteracts"));
        assert!(plain.contains("ppo") && plain.contains("vpg"), "{plain}");
        assert!(plain.contains("8k"), "{plain}");
        // Braille dots are U+2800..U+28FF.
        assert!(plain
            .chars()
            .any(|c| ('\u{2801}'..='\u{28FF}').contains(&c)));

        let coloured = figure_to_ansi(&fig, 80, 24, true);
        assert!(coloured.contains("\x1b[0;36m"), "cyan line expected"); // first curve
        assert!(coloured.contains("\x1b[0;33m"), "yellow line expected"); // second curve
        assert!(coloured.contains("\x1b[0;90m"), "dark grey band expected");
    }
}
