//! `spinup-tutor run ALGO [--flag value ...]`: Spinning Up's command line on top of
//! [`grid::ExperimentGrid`].
//!
//! Every flag names a hyperparameter of the algorithm (`--pi_lr 1e-3`, nested ones as
//! `--ac_kwargs:hidden_sizes "[64,64]"`); several values after a flag run every combination.
//! Special flags: `--env`/`--env_name`, `--hid` (= `--ac_kwargs:hidden_sizes`), `--act`
//! (= `--ac_kwargs:activation`), `--exp_name`, `--data_dir`, `--datestamp`/`--dt`, `--overwrite`, `--parallel N`,
//! `--cpu N|auto` (data-parallel workers), `--resume DIR` (continue an interrupted run from its
//! last checkpoint). A shorthand for directory names is given in brackets: `--hid[h] [32] [64,64]`.
//!
//! Everything is checked before the first run starts, so bad input creates no directory.

pub mod checks;
pub mod grid;

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use anyhow::{anyhow, bail, Context, Result};
use serde_json::Value as Json;

use crate::algos::comm::Comm;
use crate::algos::{self, registry, EnvFn, Exec, RunOptions, RunSummary};
use crate::env::{self, Space};
use crate::nn::Activation;
use grid::{ExperimentGrid, Value};

/// The algorithms `run` knows (the names of [`algos::registry::ALGORITHMS`]).
pub const ALGOS: &[&str] = &algos::registry::NAMES;

/// Which action spaces an algorithm accepts.
pub fn action_space_ok(algo: &str, space: &Space) -> std::result::Result<(), String> {
    registry::get(algo).map_or(Ok(()), |a| a.action_space_ok(space))
}

/// An input error: shown to the learner as it is, exit code 2.
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

fn usage(msg: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(UsageError(msg.into()))
}

/// The algorithm's hyperparameters with their defaults, as nested JSON.
pub fn default_config(algo: &str) -> Result<Json> {
    Ok((registry::get(algo)
        .ok_or_else(|| unknown_algo(algo))?
        .default_config)())
}

fn unknown_algo(algo: &str) -> anyhow::Error {
    usage(format!(
        "unknown algorithm '{algo}': choose one of {}",
        ALGOS.join(", ")
    ))
}

/// Why `algo` cannot run as several data-parallel workers, if it cannot.
fn not_data_parallel(algo: &str) -> Option<String> {
    match registry::get(algo) {
        Some(a) if a.data_parallel => None,
        Some(a) => Some(a.not_parallel()),
        None => Some(format!("{algo} runs in one process; --cpu must be 1 (and no mpirun); vpg, trpo and ppo can use several")),
    }
}

/// Run one experiment with a complete config (defaults merged with the variant), one worker.
pub fn run_one(algo: &str, env_name: &str, config: &Json, opts: RunOptions) -> Result<RunSummary> {
    run_one_exec(algo, env_name, config, opts, &Exec::default())
}

/// Run one experiment on the workers `exec` asks for (`--cpu N`, MPI), or resume it.
pub fn run_one_exec(
    algo: &str,
    env_name: &str,
    config: &Json,
    opts: RunOptions,
    exec: &Exec,
) -> Result<RunSummary> {
    let name = env_name.to_string();
    let env_fn = move || -> Result<Box<dyn env::Env>> { Ok(env::make(&name)?) };
    let env_fn: &EnvFn = &env_fn;
    let exec = &Exec {
        env_name: Some(env_name),
        ..*exec
    };
    let a = registry::get(algo).ok_or_else(|| unknown_algo(algo))?;
    let workers = exec.comm.map(|c| c.size()).unwrap_or(exec.cpu);
    if workers > 1 && !a.data_parallel {
        return Err(usage(a.not_parallel()));
    }
    if exec.resume && !a.resumable {
        return Err(usage(format!(
            "{algo} runs cannot be resumed (it keeps no checkpoints); start it again"
        )));
    }
    (a.run)(env_fn, config, opts, exec)
}

/// What the checkpoint of a run directory says, for `--resume` and the TUI's "Resume" action.
#[derive(Clone, Debug)]
pub struct ResumeInfo {
    pub dir: PathBuf,
    pub algo: String,
    /// The environment as the run made it (`env::make` name).
    pub env_name: String,
    /// The run's hyperparameters.
    pub config: Json,
    pub exp_name: String,
    /// Data-parallel workers the run uses (a resumed run uses as many).
    pub cpu: usize,
    pub epochs_done: usize,
    pub epochs: usize,
}

impl ResumeInfo {
    pub fn finished(&self) -> bool {
        self.epochs_done >= self.epochs
    }
}

/// Read what `dir`'s checkpoint says; an error explains why the directory cannot be resumed
/// (no checkpoint, unreadable, another algorithm's format).
pub fn resume_info(dir: &Path) -> Result<ResumeInfo> {
    let Some(info) = algos::checkpoint::Checkpoint::load_info(dir)? else {
        let why = if dir.join("config.json").exists() {
            "it stopped before its first checkpoint, or was made by a version without checkpoints; start it again without --resume"
        } else {
            "it is not a run directory (no config.json)"
        };
        return Err(usage(format!(
            "{} has no checkpoint to resume from: {why}",
            dir.display()
        )));
    };
    let exp_name = std::fs::read_to_string(dir.join("config.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Json>(&t).ok())
        .and_then(|c| c.get("exp_name").and_then(Json::as_str).map(str::to_string))
        .unwrap_or_else(|| {
            dir.file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default()
        });
    let i = info;
    Ok(ResumeInfo {
        dir: dir.to_path_buf(),
        algo: i.algo,
        env_name: i.env,
        config: i.config,
        exp_name,
        cpu: i.cpu,
        epochs_done: i.epochs_done,
        epochs: i.epochs,
    })
}

/// Whether the run in `dir` was made with `--deterministic` (its `config.json` records it).
pub fn run_was_deterministic(dir: &Path) -> bool {
    std::fs::read_to_string(dir.join("config.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Json>(&t).ok())
        .and_then(|c| c.get("deterministic").and_then(Json::as_bool))
        .unwrap_or(false)
}

/// Continue the interrupted run in `dir` from its last checkpoint, as it was configured (same
/// algorithm, environment, hyperparameters and number of workers). `opts` gives the screen
/// output, hooks and stop flag; its `output_dir` and `exp_name` are replaced by the run's.
/// A finished run is refused. The summary's rows include the epochs done before.
pub fn resume(dir: &Path, opts: RunOptions) -> Result<RunSummary> {
    resume_with(dir, opts, None)
}

/// [`resume`] on a given communicator (MPI processes) instead of threads.
pub fn resume_with(
    dir: &Path,
    mut opts: RunOptions,
    comm: Option<&dyn Comm>,
) -> Result<RunSummary> {
    let info = resume_info(dir)?;
    if info.finished() {
        return Err(usage(format!(
            "{} has finished all its {} epochs: there is nothing to resume",
            dir.display(),
            info.epochs
        )));
    }
    if let Some(c) = comm {
        if c.size() != info.cpu {
            return Err(usage(format!("the run in {} uses {} workers; resume it with mpirun -np {} (or with --cpu {} without mpirun)", dir.display(), info.cpu, info.cpu, info.cpu)));
        }
    }
    opts.output_dir = Some(dir.to_path_buf());
    opts.exp_name = info.exp_name.clone();
    let exec = Exec {
        cpu: info.cpu,
        comm,
        resume: true,
        ..Default::default()
    };
    run_one_exec(&info.algo, &info.env_name, &info.config, opts, &exec)
}

/// `spinup-tutor run ... --resume DIR`: refuse when the command names another algorithm,
/// environment, worker count or hyperparameter value than the run has; flags left out take the
/// run's values.
pub fn check_resume_command(
    cmd: &RunCommand,
    dir: &Path,
    workers: Option<usize>,
) -> Result<ResumeInfo> {
    let info = resume_info(dir)?;
    let mut diffs = Vec::new();
    if info.algo != cmd.algo {
        diffs.push(format!("the run is {}, not {}", info.algo, cmd.algo));
    }
    let variants = cmd.grid.variants();
    if variants.len() > 1 {
        return Err(usage(
            "--resume continues one run: give each flag one value",
        ));
    }
    for (k, v) in variants.first().cloned().unwrap_or_default() {
        if k == "env_name" {
            let env = v.to_string();
            if env != info.env_name {
                diffs.push(format!(
                    "the run's environment is {}, not {env}",
                    info.env_name
                ));
            }
            continue;
        }
        let mut given = default_config(&cmd.algo)?;
        merge(
            &mut given,
            &grid::variant_to_json(&vec![(k.clone(), v.clone())]),
        );
        // Through the algorithm's config type, so that an f32 hyperparameter reads as the run's.
        check_config(&cmd.algo, &given, &vec![(k.clone(), v.clone())])?;
        let given = typed(&cmd.algo, &given).unwrap_or(given);
        let given = flatten(&given)
            .into_iter()
            .find(|(gk, _)| *gk == k)
            .map(|(_, gv)| gv)
            .unwrap_or(Json::Null);
        let mut had_config = info.config.clone();
        checks::tidy_f32(&mut had_config);
        let had = flatten(&had_config)
            .into_iter()
            .find(|(hk, _)| *hk == k)
            .map(|(_, hv)| hv)
            .unwrap_or(Json::Null);
        if !algos::checkpoint::same_value(&had, &given) {
            let (had, given) = (
                algos::checkpoint::show(&had),
                algos::checkpoint::show(&given),
            );
            diffs.push(format!(
                "--{k}: the run has {had}, this command gives {given}"
            ));
        }
    }
    if let Some(n) = workers {
        if n != info.cpu {
            diffs.push(format!(
                "the run uses {} workers, this command {n}",
                info.cpu
            ));
        }
    }
    if !diffs.is_empty() {
        return Err(usage(format!(
            "cannot resume {}: {}",
            dir.display(),
            diffs.join("; ")
        )));
    }
    if info.finished() {
        return Err(usage(format!(
            "{} has finished all its {} epochs: there is nothing to resume",
            dir.display(),
            info.epochs
        )));
    }
    Ok(info)
}

/// Carry out a parsed `spinup-tutor run` command: plan and run the grid (with `--cpu` workers,
/// or the MPI processes when started by `mpirun`), or resume a run with `--resume DIR`.
pub fn run_command(cmd: &RunCommand) -> Result<()> {
    crate::nn::det::simd_override().map_err(usage)?;
    if cmd.deterministic {
        crate::nn::set_deterministic(true);
    }
    let mpi_processes = algos::comm::launched_processes().filter(|&n| n > 1);
    #[cfg(feature = "mpi")]
    let mpi = algos::comm::MpiComm::from_env()?;
    #[cfg(feature = "mpi")]
    let comm: Option<&dyn Comm> = mpi.as_ref().map(|c| c as &dyn Comm);
    #[cfg(not(feature = "mpi"))]
    let comm: Option<&dyn Comm> = None;
    if let (Some(n), None) = (mpi_processes, comm) {
        return Err(usage(format!(
            "started by mpirun with {n} processes, but this spinup-tutor was built without MPI: rebuild it with `cargo build --release --features mpi`, or run without mpirun and use --cpu {n} for threads"
        )));
    }
    if comm.is_some() && cmd.cpu_given && cmd.cpu != mpi_processes.unwrap_or(1) {
        return Err(usage(format!(
            "under mpirun the workers are the {} MPI processes; leave out --cpu (or give --cpu {})",
            mpi_processes.unwrap_or(1),
            mpi_processes.unwrap_or(1)
        )));
    }
    let rank0 = comm.is_none_or(|c| c.rank() == 0);
    // Under mpirun, a failure (maybe on one process only) stops the whole job, so that no
    // process is left waiting for the failed one in a collective operation.
    #[cfg(feature = "mpi")]
    let stop_job = |e: anyhow::Error| -> anyhow::Error {
        if let Some(m) = &mpi {
            eprintln!("error (MPI process {}): {e:#}", m.rank());
            m.abort(1);
        }
        e
    };
    #[cfg(not(feature = "mpi"))]
    let stop_job = |e: anyhow::Error| e;
    if let Some(dir) = &cmd.resume {
        let workers = match comm {
            Some(c) => Some(c.size()),
            None if cmd.cpu_given => Some(cmd.cpu),
            None => None,
        };
        let info = check_resume_command(cmd, dir, workers)?;
        // A run made with --deterministic continues so (its config.json says), with the flag
        // or without; one made without it cannot switch mid-run.
        let made_deterministic = run_was_deterministic(dir);
        if cmd.deterministic && !made_deterministic {
            return Err(usage(format!(
                "cannot resume {} with --deterministic: it was made without it, and switching the \
                 arithmetic mid-run would make its numbers neither kind; leave out --deterministic",
                dir.display()
            )));
        }
        if made_deterministic {
            crate::nn::set_deterministic(true);
        }
        if rank0 {
            println!(
                "\n=== resuming {} at epoch {} of {} -> {}",
                info.exp_name,
                info.epochs_done + 1,
                info.epochs,
                dir.display()
            );
        }
        resume_with(
            dir,
            RunOptions {
                verbose: rank0,
                ..Default::default()
            },
            comm,
        )
        .map_err(stop_job)?;
        return Ok(());
    }
    let runs = plan(cmd)?;
    // Only the process that writes checks (and clears) the output directories: under mpirun
    // the others would race it and find the config it has just written. Its refusal stops the
    // whole job, so no process waits for it in a collective.
    if rank0 {
        claim_run_dirs(&runs, cmd.overwrite).map_err(stop_job)?;
    }
    match comm {
        Some(c) => {
            if let Some(why) = not_data_parallel(&cmd.algo) {
                return Err(usage(why));
            }
            for r in runs {
                let root = c.rank() == 0;
                if root {
                    println!(
                        "\n=== {} (seed {}, {} MPI processes) -> {}",
                        r.exp_name,
                        r.seed,
                        c.size(),
                        r.output_dir.display()
                    );
                }
                let opts = RunOptions {
                    output_dir: root.then(|| r.output_dir.clone()),
                    exp_name: r.exp_name.clone(),
                    verbose: root,
                    ..Default::default()
                };
                run_one_exec(
                    &r.algo,
                    &r.env_name,
                    &r.config,
                    opts,
                    &Exec {
                        comm: Some(c),
                        ..Default::default()
                    },
                )
                .map_err(stop_job)?;
            }
            Ok(())
        }
        None => execute_with(runs, cmd.parallel, cmd.cpu),
    }
}

/// What a run writes into its directory (the logger's files and the saved models).
const RUN_FILES: [&str; 3] = ["progress.txt", "config.json", "rs_save"];

/// Whether `dir` already holds (part of) a run.
pub fn holds_run(dir: &Path) -> bool {
    RUN_FILES.iter().any(|f| dir.join(f).exists())
}

/// Remove a run's files from `dir` (the directory and anything else in it stay), so that a new
/// run there never mixes with the old one's model or checkpoint.
pub fn clear_run_dir(dir: &Path) -> Result<()> {
    for f in RUN_FILES {
        let p = dir.join(f);
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else if p.exists() {
            std::fs::remove_file(&p)
        } else {
            Ok(())
        };
        r.with_context(|| format!("cannot remove the old run's {}", p.display()))?;
    }
    Ok(())
}

/// Refuse to write over directories that already hold a run, unless `--overwrite` was given;
/// then remove the old runs' files first.
fn claim_run_dirs(runs: &[PlannedRun], overwrite: bool) -> Result<()> {
    let taken: Vec<&Path> = runs
        .iter()
        .map(|r| r.output_dir.as_path())
        .filter(|d| holds_run(d))
        .collect();
    let Some(first) = taken.first() else {
        return Ok(());
    };
    if !overwrite {
        let more = match taken.len() {
            1 => String::new(),
            n => format!(" (and {} more of this grid's directories)", n - 1),
        };
        return Err(usage(format!(
            "{} already holds a run{more}{}",
            first.display(),
            taken_run_choices(first)
        )));
    }
    for d in taken {
        println!("replacing the run in {}", d.display());
        clear_run_dir(d)?;
    }
    Ok(())
}

/// The run a directory already holds, as far as continuing it goes.
#[derive(Clone, Debug)]
pub enum TakenRun {
    /// A checkpoint with epochs left: it can be resumed.
    Unfinished(ResumeInfo),
    /// Every epoch done.
    Finished(ResumeInfo),
    /// No checkpoint (stopped before its first, or an algorithm that keeps none), or one that
    /// cannot be read.
    NotResumable,
}

/// What `dir`'s run is: the one test of "can `--resume` continue it", for the command line's
/// message and the TUI's question alike.
pub fn taken_run(dir: &Path) -> TakenRun {
    match resume_info(dir) {
        Ok(info) if !info.finished() => TakenRun::Unfinished(info),
        Ok(info) => TakenRun::Finished(info),
        Err(_) => TakenRun::NotResumable,
    }
}

/// What the learner can do about a directory that already holds a run: `--resume` is offered
/// only for a run that can be continued (a checkpoint with epochs left).
pub fn taken_run_choices(dir: &Path) -> String {
    let keep = "Add --datestamp to keep both, choose another --exp_name";
    match taken_run(dir) {
        TakenRun::Unfinished(info) => format!(
            ", stopped after {} of its {} epochs. {keep}, continue it with --resume {}, or pass --overwrite to replace it",
            info.epochs_done,
            info.epochs,
            dir.display()
        ),
        TakenRun::Finished(info) => format!(
            ", finished ({} epochs). {keep}, or pass --overwrite to replace it",
            info.epochs
        ),
        TakenRun::NotResumable => format!(". {keep}, or pass --overwrite to replace it"),
    }
}

/// `config` read into the algorithm's config type and written back (as config.json has it).
fn typed(algo: &str, config: &Json) -> Option<Json> {
    (registry::get(algo)?.typed_config)(config).ok()
}

/// Check that a config deserialises into the algorithm's type (catching wrong types); on a
/// wrong type, name the flag by trying the given values one at a time.
fn check_config(algo: &str, config: &Json, given: &grid::Variant) -> Result<()> {
    if deserialise_error(algo, config).is_none() {
        return Ok(());
    }
    for (key, value) in given {
        let mut one = default_config(algo)?;
        merge(
            &mut one,
            &grid::variant_to_json(&vec![(key.clone(), value.clone())]),
        );
        if let Some(e) = deserialise_error(algo, &one) {
            let want = e.to_string();
            let want = match want.split_once("expected ").map(|(_, w)| w.trim()) {
                Some("usize" | "u64" | "u32") => checks::whole_number_wanted(key).to_string(),
                Some("f64" | "f32") => "a number".to_string(),
                Some(w) => w.to_string(),
                None => want,
            };
            return Err(usage(format!(
                "--{key} {value}: not a valid value ({want} expected). See `spinup-tutor run {algo} --help`."
            )));
        }
    }
    let e = deserialise_error(algo, config).unwrap_or_default();
    Err(usage(format!("{algo}: a hyperparameter has a value of the wrong type: {e}. See `spinup-tutor run {algo} --help`.")))
}

fn deserialise_error(algo: &str, config: &Json) -> Option<String> {
    let typed_config = registry::get(algo).map_or(
        registry::ALGORITHMS[registry::ALGORITHMS.len() - 1].typed_config,
        |a| a.typed_config,
    );
    typed_config(config).err().map(|e| e.to_string())
}

pub use crate::config::flatten;

/// Deep-merge `over` into `base`.
fn merge(base: &mut Json, over: &Json) {
    match (base, over) {
        (Json::Object(b), Json::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(bv) if bv.is_object() && v.is_object() => merge(bv, v),
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => *b = o.clone(),
    }
}

/// What `spinup-tutor run` was asked to do.
#[derive(Debug)]
pub struct RunCommand {
    pub algo: String,
    pub grid: ExperimentGrid,
    pub data_dir: PathBuf,
    pub datestamp: bool,
    pub parallel: usize,
    /// Data-parallel workers (`--cpu N`, `auto` = the available cores).
    pub cpu: usize,
    /// Whether `--cpu` was given (a resumed run otherwise keeps its own).
    pub cpu_given: bool,
    /// `--resume DIR`: continue that run from its last checkpoint.
    pub resume: Option<PathBuf>,
    /// `--overwrite`: replace run directories that already hold a run.
    pub overwrite: bool,
    /// `--deterministic`: the same numbers on every x86-64 machine (see `nn::det`).
    pub deterministic: bool,
    pub help: bool,
}

/// Parse the words after `run`.
pub fn parse_run_args(args: &[String]) -> Result<RunCommand> {
    let Some(algo) = args.first() else {
        return Err(usage(format!(
            "which algorithm? usage: spinup-tutor run ALGO [--flag value ...]; ALGO is one of {}",
            ALGOS.join(", ")
        )));
    };
    let algo = algo.to_lowercase().trim_end_matches("_pytorch").to_string();
    if !ALGOS.contains(&algo.as_str()) {
        if algo.starts_with('-') {
            return Err(usage(format!("the algorithm comes first: spinup-tutor run ALGO [--flag value ...]; ALGO is one of {}", ALGOS.join(", "))));
        }
        return Err(unknown_algo(&algo));
    }
    let defaults = default_config(&algo)?;
    let known: Vec<String> = flatten(&defaults).into_iter().map(|(k, _)| k).collect();

    let mut cmd = RunCommand {
        algo: algo.clone(),
        grid: ExperimentGrid::new(&format!("cmd_{algo}")),
        data_dir: PathBuf::from("data"),
        datestamp: false,
        parallel: 1,
        cpu: 1,
        cpu_given: false,
        resume: None,
        overwrite: false,
        deterministic: false,
        help: false,
    };
    let mut exp_name = None;
    let mut i = 1;
    let mut seen: Vec<String> = Vec::new();
    while i < args.len() {
        let flag = &args[i];
        if flag == "--help" || flag == "-h" {
            cmd.help = true;
            i += 1;
            continue;
        }
        let Some(raw) = flag.strip_prefix("--") else {
            return Err(usage(format!(
                "expected a flag like --epochs, found '{flag}'"
            )));
        };
        // Values: every following word that is not a flag.
        let mut values = Vec::new();
        i += 1;
        while i < args.len()
            && !(args[i].starts_with("--")
                && args[i].len() > 2
                && !args[i][2..].starts_with(|c: char| c.is_ascii_digit()))
        {
            values.push(args[i].clone());
            i += 1;
        }
        // A shorthand in brackets: --hid[h].
        let (name, shorthand) = match raw.find('[') {
            Some(p) if raw.ends_with(']') => {
                (&raw[..p], Some(raw[p + 1..raw.len() - 1].to_string()))
            }
            _ => (raw, None),
        };
        match name {
            "datestamp" | "dt" => {
                cmd.datestamp = true;
                continue;
            }
            "overwrite" => {
                cmd.overwrite = true;
                continue;
            }
            "deterministic" => {
                if !values.is_empty() {
                    return Err(usage(format!(
                        "--deterministic takes no value, got '{}'",
                        values.join(" ")
                    )));
                }
                cmd.deterministic = true;
                continue;
            }
            _ => {}
        }
        // A boolean hyperparameter given alone is switched on: `--double` = `--double True`.
        if values.is_empty()
            && flatten(&defaults)
                .iter()
                .any(|(k, v)| k == name && v.is_boolean())
        {
            values.push("True".to_string());
        }
        if values.is_empty() {
            return Err(usage(format!("--{name} needs a value")));
        }
        if let Some(v) = values
            .iter()
            .find(|v| v.len() > 1 && v.starts_with('-') && v[1..].starts_with(char::is_alphabetic))
        {
            return Err(usage(format!(
                "'{v}' after --{name} looks like a flag: flags take two dashes (-{v})"
            )));
        }
        let one = |values: &[String]| -> Result<String> {
            if values.len() > 1 {
                return Err(usage(format!(
                    "--{name} takes one value, got {}",
                    values.len()
                )));
            }
            Ok(values[0].clone())
        };
        let key = match name {
            "env" | "env_name" => "env_name".to_string(),
            "hid" => "ac_kwargs:hidden_sizes".to_string(),
            "act" => "ac_kwargs:activation".to_string(),
            "exp_name" => {
                exp_name = Some(one(&values)?);
                continue;
            }
            "data_dir" => {
                cmd.data_dir = PathBuf::from(one(&values)?);
                continue;
            }
            "parallel" => {
                cmd.parallel = one(&values)?
                    .parse()
                    .ok()
                    .filter(|&n: &usize| n > 0)
                    .ok_or_else(|| usage("--parallel takes a positive whole number"))?;
                continue;
            }
            "resume" => {
                cmd.resume = Some(PathBuf::from(one(&values)?));
                continue;
            }
            "cpu" | "num_cpu" => {
                cmd.cpu_given = true;
                let v = one(&values)?;
                cmd.cpu = if v == "auto" {
                    std::thread::available_parallelism()
                        .map(|n| n.get())
                        .unwrap_or(1)
                } else {
                    v.parse()
                        .ok()
                        .filter(|&n: &usize| n > 0)
                        .ok_or_else(|| usage("--cpu takes a positive whole number or 'auto'"))?
                };
                continue;
            }
            other => other.to_string(),
        };
        if key != "env_name" && !known.contains(&key) {
            let close: Vec<&String> = known.iter().filter(|k| strsim_close(k, &key)).collect();
            let hint = if close.is_empty() {
                String::new()
            } else {
                format!(" Did you mean --{}?", close[0])
            };
            return Err(usage(format!("{algo} has no hyperparameter '--{key}'.{hint} See `spinup-tutor run {algo} --help` for the list.")));
        }
        if seen.contains(&key) {
            return Err(usage(format!("--{key} is given twice")));
        }
        seen.push(key.clone());
        let mut vals: Vec<Value> = values.iter().map(|v| Value::parse(v)).collect();
        if key == "ac_kwargs:activation" {
            vals = vals
                .iter()
                .map(|v| {
                    Activation::parse(&v.to_string())
                        .map(|a| Value::Str(a.name().to_string()))
                        .map_err(usage)
                })
                .collect::<Result<_>>()?;
        }
        if key == "ac_kwargs:hidden_sizes" {
            for v in &vals {
                let ok = matches!(v, Value::List(xs) if xs.iter().all(|x| matches!(x, Value::Int(n) if *n > 0)))
                    || matches!(v, Value::Int(n) if *n > 0);
                if !ok {
                    return Err(usage(format!("hidden sizes must be lists of positive integers like \"[64,64]\", got '{v}'")));
                }
            }
            vals = vals
                .into_iter()
                .map(|v| {
                    if let Value::Int(n) = v {
                        Value::List(vec![Value::Int(n)])
                    } else {
                        v
                    }
                })
                .collect();
        }
        cmd.grid.add(&key, vals, shorthand.as_deref(), false);
    }
    if let Some(n) = exp_name {
        cmd.grid.name = n;
    }
    Ok(cmd)
}

fn strsim_close(a: &str, b: &str) -> bool {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        prev = cur;
    }
    prev[b.len()] <= 2.max(b.len() / 4)
}

/// One run of the grid, fully checked.
#[derive(Clone, Debug)]
pub struct PlannedRun {
    pub algo: String,
    pub exp_name: String,
    pub env_name: String,
    pub seed: u64,
    pub config: Json,
    pub output_dir: PathBuf,
}

/// Turn the command into runs, checking every config and environment; creates nothing.
pub fn plan(cmd: &RunCommand) -> Result<Vec<PlannedRun>> {
    let variants = cmd.grid.variants();
    if variants.is_empty() {
        return Err(usage("the grid is empty: a flag was given without values"));
    }
    let mpi_processes = algos::comm::launched_processes().unwrap_or(1);
    if cmd.cpu > 1 || mpi_processes > 1 {
        if let Some(why) = not_data_parallel(&cmd.algo) {
            return Err(usage(why));
        }
    }
    if cmd.cpu > 1 && cmd.parallel > 1 {
        return Err(usage("--parallel runs whole experiments side by side; with --cpu N each run already uses N threads: choose one"));
    }
    if let Some(m) = checks::data_dir_problem(&cmd.data_dir) {
        return Err(usage(m));
    }
    let now = chrono::Local::now().naive_local();
    let mut checked_envs: Vec<String> = Vec::new();
    let mut runs = Vec::new();
    if let Some(m) = checks::exp_name_problem(&cmd.grid.name) {
        return Err(usage(m));
    }
    for v in &variants {
        let exp_name = cmd.grid.variant_name(v);
        let env_name = match v.iter().find(|(k, _)| k == "env_name") {
            Some((_, Value::Str(s))) => s.clone(),
            Some((_, other)) => {
                return Err(usage(format!(
                    "--env takes an environment id, got '{other}'"
                )))
            }
            None => {
                return Err(usage(format!(
                    "which environment? add --env ID, e.g. --env CartPole-v1 (native: {})",
                    env::native::NATIVE_IDS.join(", ")
                )))
            }
        };
        if !checked_envs.contains(&env_name) {
            let e = env::make(&env_name).map_err(|e| usage(e.to_string()))?;
            action_space_ok(&cmd.algo, e.action_space())
                .map_err(|m| usage(format!("{m} ({env_name})")))?;
            if let Some(a) = registry::get(&cmd.algo) {
                a.observations_ok(e.as_ref()).map_err(usage)?;
            }
            checked_envs.push(env_name.clone());
        }
        let without_env: grid::Variant =
            v.iter().filter(|(k, _)| k != "env_name").cloned().collect();
        let mut config = default_config(&cmd.algo)?;
        merge(&mut config, &grid::variant_to_json(&without_env));
        check_config(&cmd.algo, &config, &without_env)?;
        let problems = checks::value_problems(&config, &default_config(&cmd.algo)?);
        if !problems.is_empty() {
            return Err(usage(format!(
                "{}: {}. See `spinup-tutor run {} --help`.",
                cmd.algo,
                problems.join("; "),
                cmd.algo
            )));
        }
        let workers = cmd.cpu.max(mpi_processes);
        if let Some(steps) = config.get("steps_per_epoch").and_then(Json::as_u64) {
            if workers > 1 && (steps as usize) < workers {
                return Err(usage(format!("--steps_per_epoch {steps} is fewer than the {workers} workers: each worker needs at least one step per epoch")));
            }
        }
        let seed = config
            .get("seed")
            .and_then(Json::as_u64)
            .ok_or_else(|| usage("--seed takes whole numbers >= 0"))?;
        let output_dir = grid::output_dir(
            &cmd.data_dir,
            &exp_name,
            Some(seed as i64),
            cmd.datestamp,
            now,
        );
        if let Some(twin) = runs
            .iter()
            .find(|r: &&PlannedRun| r.output_dir == output_dir)
        {
            return Err(usage(format!(
                "two runs of the grid would write to {} (seed {} twice?): give each value once",
                twin.output_dir.display(),
                twin.seed
            )));
        }
        runs.push(PlannedRun {
            algo: cmd.algo.clone(),
            exp_name,
            env_name,
            seed,
            config,
            output_dir,
        });
    }
    Ok(runs)
}

/// The `--help` text of `spinup-tutor run` without an algorithm.
pub fn overview_text() -> String {
    let mut s = String::from(
        "Run an algorithm, as Spinning Up's `python -m spinup.run`.\n\n\
         Usage: spinup-tutor run ALGO [--flag value ...]\n\n\
         Algorithms:\n",
    );
    for a in ALGOS {
        s.push_str(&format!("  {a:<10} {}\n", algo_summary(a)));
    }
    s.push_str(
        "\nSeveral values for a flag run the grid of all combinations, e.g.\n\
         \x20 spinup-tutor run ppo --env CartPole-v1 --seed 0 10 20\n\
         `spinup-tutor run ALGO --help` lists the algorithm's hyperparameters with their defaults.\n",
    );
    s
}

/// The `--help` text of `spinup-tutor run ALGO`.
pub fn help_text(algo: &str) -> Result<String> {
    let defaults = default_config(algo)?;
    let help = |key: &str| registry::get(algo).map_or("", |a| a.help(key));
    let mut s = format!(
        "spinup-tutor run {algo} --env ENV [--flag value ...]\n\n{}\n\nHyperparameters (several values after a flag run every combination):\n",
        algo_summary(algo)
    );
    s.push_str(&format!(
        "  {:<30} {:<18} {}\n",
        "--env / --env_name", "(required)", "Environment id: native or Gymnasium."
    ));
    for (k, v) in flatten(&defaults) {
        let flag = match k.as_str() {
            "ac_kwargs:hidden_sizes" => "--hid (ac_kwargs:hidden_sizes)".to_string(),
            "ac_kwargs:activation" => "--act (ac_kwargs:activation)".to_string(),
            _ => format!("--{k}"),
        };
        s.push_str(&format!(
            "  {flag:<30} {:<18} {}\n",
            v.to_string(),
            help(&k)
        ));
    }
    s.push_str(
        "\nRun flags:\n  --exp_name NAME              default cmd_ALGO\n  --data_dir DIR               default ./data\n  \
         --datestamp / --dt           put date and time in the directory names\n  --parallel N                 run N experiments of the grid at once\n  \
         --cpu N|auto                 data-parallel workers (vpg, trpo, ppo)\n  --resume DIR                 continue an interrupted run from its last checkpoint\n  \
         --overwrite                  replace runs already in the output directories\n  \
         --deterministic              the same numbers on every x86-64 machine (slower; see README)\n  \
         --FLAG[sh] v1 v2             use 'sh' for FLAG in directory names\n",
    );
    Ok(s)
}

fn algo_summary(algo: &str) -> &'static str {
    registry::get(algo).map_or("", |a| a.summary)
}

/// Run the planned experiments: in series, or `parallel` at a time in threads.
pub fn execute(runs: Vec<PlannedRun>, parallel: usize) -> Result<()> {
    execute_with(runs, parallel, 1)
}

/// [`execute`], each run with `cpu` data-parallel worker threads.
pub fn execute_with(runs: Vec<PlannedRun>, parallel: usize, cpu: usize) -> Result<()> {
    if parallel <= 1 || runs.len() <= 1 {
        for r in runs {
            let workers = if cpu > 1 {
                format!(", {cpu} workers")
            } else {
                String::new()
            };
            println!(
                "\n=== {} (seed {}{workers}) -> {}",
                r.exp_name,
                r.seed,
                r.output_dir.display()
            );
            let opts = RunOptions {
                output_dir: Some(r.output_dir.clone()),
                exp_name: r.exp_name.clone(),
                verbose: true,
                ..Default::default()
            };
            run_one_exec(
                &r.algo,
                &r.env_name,
                &r.config,
                opts,
                &Exec {
                    cpu,
                    ..Default::default()
                },
            )?;
        }
        return Ok(());
    }
    let queue = Arc::new(Mutex::new(
        runs.into_iter().collect::<std::collections::VecDeque<_>>(),
    ));
    let errors: Arc<Mutex<Vec<String>>> = Arc::default();
    std::thread::scope(|s| {
        for _ in 0..parallel {
            let queue = Arc::clone(&queue);
            let errors = Arc::clone(&errors);
            // The queue's lock is released inside `and_then`, before the run starts.
            s.spawn(move || {
                while let Some(r) = queue.lock().ok().and_then(|mut q| q.pop_front()) {
                    let tag = format!("{} s{}", r.exp_name, r.seed);
                    println!("started {tag} -> {}", r.output_dir.display());
                    let t = tag.clone();
                    let hook: crate::logx::RowHook = Box::new(move |row| {
                        let get = |k: &str| {
                            row.iter()
                                .find(|(n, _)| n == k)
                                .map(|(_, v)| *v)
                                .unwrap_or(f64::NAN)
                        };
                        let perf = if row.iter().any(|(n, _)| n == "AverageTestEpRet") {
                            get("AverageTestEpRet")
                        } else {
                            get("AverageEpRet")
                        };
                        println!("[{t}] epoch {} performance {:.2}", get("Epoch"), perf);
                    });
                    let opts = RunOptions {
                        output_dir: Some(r.output_dir.clone()),
                        exp_name: r.exp_name.clone(),
                        verbose: false,
                        hooks: vec![hook],
                        ..Default::default()
                    };
                    if let Err(e) = run_one(&r.algo, &r.env_name, &r.config, opts) {
                        if let Ok(mut errs) = errors.lock() {
                            errs.push(format!("{tag}: {e:#}"));
                        }
                    }
                }
            });
        }
    });
    let errs = errors
        .lock()
        .map_err(|_| anyhow!("a worker thread failed"))?;
    if !errs.is_empty() {
        bail!("{} run(s) failed:\n{}", errs.len(), errs.join("\n"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn grid_of_the_docs_example() {
        let cmd = parse_run_args(&words(
            "ppo --env CartPole-v1 --hid[h] [300] [128,128] --act tanh relu --seed 0 10",
        ))
        .unwrap();
        let runs = plan(&cmd).unwrap();
        assert_eq!(runs.len(), 8);
        let mut names: Vec<String> = runs.iter().map(|r| r.exp_name.clone()).collect();
        names.dedup();
        assert!(
            names.contains(&"cmd_ppo_h128-128_ac-actrelu".to_string()),
            "{names:?}"
        );
        assert_eq!(
            runs[0].output_dir,
            PathBuf::from("data/cmd_ppo_h300_ac-acttanh/cmd_ppo_h300_ac-acttanh_s0")
        );
        assert_eq!(
            runs[0].config["ac_kwargs"]["hidden_sizes"],
            serde_json::json!([300])
        );
        assert_eq!(runs[1].seed, 10);
    }

    #[test]
    fn bad_input_is_a_usage_error() {
        for (args, needle) in [
            ("nope --env CartPole-v1", "unknown algorithm"),
            ("ppo --env CartPole-v1 --pi_lrr 0.1", "Did you mean --pi_lr"),
            ("ppo --env NoSuchEnv-v0", "CartPole-v1"),
            ("td3 --env CartPole-v1", "continuous"),
            (
                "ppo --env CartPole-v1 --epochs ten",
                "--epochs ten: not a valid value",
            ),
            (
                "ppo --env CartPole-v1 --epochs 0",
                "--epochs 0: not a valid value (a whole number >= 1 expected)",
            ),
            (
                "ppo --env CartPole-v1 --gamma 1.5",
                "--gamma must be between 0 and 1",
            ),
            (
                "sac --env Pendulum-v1 --alpha -1",
                "--alpha must be 0 or more",
            ),
            (
                "ppo --env CartPole-v1 --hid [100000,100000]",
                "choose smaller layers",
            ),
            ("ppo --env CartPole-v1 --exp_name ../x", "not a plain name"),
            ("ppo --env CartPole-v1 --seed 0 0", "seed 0 twice"),
            (
                "ppo --env CartPole-v1 --steps_per_epoch 9 -epochs 3",
                "two dashes (--epochs)",
            ),
            ("ppo --env CartPole-v1 --epochs", "needs a value"),
            ("ppo --env CartPole-v1 --hid [0]", "positive integers"),
            ("ppo", "which environment"),
            ("ppo --env CartPole-v1 --act swish", "unknown activation"),
        ] {
            let err = parse_run_args(&words(args))
                .and_then(|c| plan(&c))
                .unwrap_err();
            assert!(
                err.downcast_ref::<UsageError>().is_some(),
                "{args}: not a usage error: {err}"
            );
            assert!(err.to_string().contains(needle), "{args}: {err}");
        }
    }

    #[test]
    fn an_existing_run_is_kept_unless_overwrite_is_given() {
        let tmp = tempfile::tempdir().unwrap();
        let line = format!(
            "ppo --env CartPole-v1 --seed 0 1 --data_dir {}",
            tmp.path().display()
        );
        let runs = plan(&parse_run_args(&words(&line)).unwrap()).unwrap();
        assert!(claim_run_dirs(&runs, false).is_ok(), "fresh directories");
        let old = &runs[1].output_dir;
        std::fs::create_dir_all(old.join("rs_save")).unwrap();
        std::fs::write(old.join("progress.txt"), "Epoch\n0\n").unwrap();
        std::fs::write(old.join("rs_save/model.json"), "{}").unwrap();
        std::fs::write(old.join("notes.md"), "mine").unwrap();

        let err = claim_run_dirs(&runs, false).unwrap_err();
        assert!(err.downcast_ref::<UsageError>().is_some());
        assert!(err.to_string().contains("--overwrite"), "{err}");
        assert!(old.join("progress.txt").exists() && old.join("rs_save/model.json").exists());

        claim_run_dirs(&runs, true).unwrap();
        assert!(!holds_run(old), "the old run's files are gone");
        assert!(old.join("notes.md").exists(), "other files stay");
    }

    #[test]
    fn cpu_and_resume_flags() {
        let cmd =
            parse_run_args(&words("ppo --env CartPole-v1 --cpu 2 --resume data/x/x_s0")).unwrap();
        assert_eq!(
            (cmd.cpu, cmd.cpu_given, cmd.resume.clone()),
            (2, true, Some(PathBuf::from("data/x/x_s0")))
        );
        assert_eq!(
            plan(&parse_run_args(&words("vpg --env CartPole-v1 --cpu 2")).unwrap())
                .unwrap()
                .len(),
            1
        );
        for (args, needle) in [
            (
                "td3 --env Pendulum-v1 --cpu 2",
                "off-policy and runs in one process",
            ),
            ("simple_pg --env CartPole-v1 --cpu 2", "runs in one process"),
            (
                "ppo --env CartPole-v1 --cpu 4 --steps_per_epoch 3",
                "fewer than the 4 workers",
            ),
            ("ppo --env CartPole-v1 --cpu 2 --parallel 2", "choose one"),
        ] {
            let err = parse_run_args(&words(args))
                .and_then(|c| plan(&c))
                .unwrap_err();
            assert!(
                err.downcast_ref::<UsageError>().is_some() && err.to_string().contains(needle),
                "{args}: {err}"
            );
        }
    }

    #[test]
    fn help_lists_every_hyperparameter_with_default() {
        let h = help_text("ppo").unwrap();
        for k in [
            "--clip_ratio",
            "0.2",
            "--target_kl",
            "--train_pi_iters",
            "--hid",
            "[64,64]",
        ] {
            assert!(h.contains(k), "{k} missing from help");
        }
    }

    #[test]
    fn off_policy_help_lists_test_start_seed() {
        // benches/fidelity.py passes --test_start_seed only when `run ALGO --help` names it.
        for algo in ["td3", "sac", "ddpg", "dqn"] {
            let h = help_text(algo).unwrap();
            let line = h.lines().find(|l| l.contains("--test_start_seed"));
            assert!(
                line.is_some_and(|l| l.contains("reset(seed + j)")),
                "{algo}: {h}"
            );
        }
    }
}
