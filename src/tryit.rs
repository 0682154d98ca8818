//! The runs a lesson's "try it" box starts, planned as `spinup-tutor run` would plan them.
//!
//! A ```` ```tryit ```` block of a lesson ([`crate::lessons::TryIt`]) lists runs by algorithm,
//! environment and flags. [`plan`] turns each into the command line it stands for and asks
//! [`crate::run::plan`] for its output folders, so a demo writes its runs exactly where the
//! printed command would. The TUI hands the planned runs to its lab to train.

use std::path::Path;

use crate::lessons::{split_args, TryAction, TryIt, TryRun};
use crate::run::PlannedRun;
use crate::text::quote_words;

/// A "try it" demo, planned.
#[derive(Debug, Clone)]
pub struct TryPlan {
    /// The equivalent `spinup-tutor run ...` command of each `[[run]]`.
    pub commands: Vec<String>,
    /// Every run (each seed of each `[[run]]`), with its output folder.
    pub runs: Vec<PlannedRun>,
    /// How many of the runs to train at once.
    pub parallel: usize,
}

/// Plan a "try it" demo: each `[[run]]` is planned like the command line it stands for. Runs that would share an output folder (same algorithm, settings differing
/// only in flags that do not enter the name) get an experiment name of their own.
pub fn plan(t: &TryIt, data_dir: &Path) -> Result<TryPlan, String> {
    let TryAction::Runs(try_runs) = &t.action else {
        return Err("this demo opens an exercise, not runs".to_string());
    };
    let base_words = |r: &TryRun| -> Result<Vec<String>, String> {
        let mut w = vec![r.algo.clone(), "--env".to_string(), r.env.clone()];
        w.extend(split_args(&r.args)?);
        if !crate::paths::is_default_data_dir(data_dir) {
            w.push("--data_dir".to_string());
            w.push(data_dir.display().to_string());
        }
        Ok(w)
    };
    let plan_words = |w: &[String]| -> Result<Vec<PlannedRun>, String> {
        let cmd = crate::run::parse_run_args(w).map_err(|e| e.to_string())?;
        crate::run::plan(&cmd).map_err(|e| e.to_string())
    };
    let mut words: Vec<Vec<String>> = try_runs.iter().map(base_words).collect::<Result<_, _>>()?;
    let mut planned: Vec<Vec<PlannedRun>> = words
        .iter()
        .map(|w| plan_words(w))
        .collect::<Result<_, _>>()?;
    let clashes = |planned: &[Vec<PlannedRun>]| -> Vec<usize> {
        (0..planned.len())
            .filter(|&i| {
                planned[i].iter().any(|r| {
                    planned
                        .iter()
                        .enumerate()
                        .any(|(j, o)| j != i && o.iter().any(|x| x.output_dir == r.output_dir))
                })
            })
            .collect()
    };
    let clashing = clashes(&planned);
    for &i in &clashing {
        if words[i].iter().any(|w| w == "--exp_name") {
            continue;
        }
        let name = distinct_name(&try_runs[i], i);
        words[i].push("--exp_name".to_string());
        words[i].push(name);
        planned[i] = plan_words(&words[i])?;
    }
    if !clashes(&planned).is_empty() {
        return Err("two runs of this demo would write to the same folder".to_string());
    }
    let commands = words
        .iter()
        .map(|w| format!("spinup-tutor run {}", quote_words(w)))
        .collect();
    Ok(TryPlan {
        commands,
        runs: planned.into_iter().flatten().collect(),
        // Two cores: compare two settings side by side rather than one after the other.
        parallel: try_runs.len().clamp(1, 2),
    })
}

/// `cmd_ppo_target_kl0-01`: the algorithm and the flags that set this run apart.
fn distinct_name(r: &TryRun, i: usize) -> String {
    let mut name = format!("cmd_{}", r.algo);
    let words = split_args(&r.args).unwrap_or_default();
    let mut flag: Option<String> = None;
    let mut added = false;
    for w in words {
        if let Some(f) = w.strip_prefix("--") {
            flag = Some(f.split('[').next().unwrap_or(f).to_string());
            continue;
        }
        let Some(f) = flag.as_deref() else { continue };
        if matches!(
            f,
            "seed" | "epochs" | "steps_per_epoch" | "data_dir" | "exp_name"
        ) {
            continue;
        }
        name.push('_');
        name.push_str(&crate::run::grid::valid_str(f));
        name.push_str(&crate::run::grid::valid_str(&w));
        added = true;
    }
    if !added {
        name.push_str(&format!("_{}", i + 1));
    }
    name
}
