//! The graded exercises: `spinup-tutor check`, `list`, `hint`, `reset` and `solution`.
//!
//! # How a check works
//!
//! The learner edits one binary per exercise in `exercises/src/bin/`. Its `main` only hands the
//! learner's functions to a grader of this module, e.g.
//! `fn main() { spinup::grade::ex1_1::serve(gaussian_likelihood) }`. `spinup-tutor check 1.1`
//!
//! 1. builds that binary with `cargo build --release -p exercises --bin exercise1_1` in the
//!    workspace (cargo's diagnostics go to the terminal as they are, in colour on a terminal;
//!    `CARGO_TARGET_DIR` is respected);
//! 2. runs it with the request (seed, environment) as JSON in the environment variable
//!    [`report::REQUEST_VAR`]; the binary grades and prints [`events::Event`]s as JSON lines;
//! 3. renders those events (or passes them on with `--json`), adds the questions of 2.1 and
//!    2.2, prints `PASSED` or `NOT YET`, and records the result in `exercises.json`
//!    ([`state`]).
//!
//! Exit codes: 0 passed, 1 not yet (or the file does not compile), 2 bad usage.
//!
//! Exercise 2.1 has no code and runs entirely inside `spinup-tutor`. The graders can also be
//! called in-process (`ex1_1::grade(...)` etc.), which is how the tests check every solution and
//! every stub.
//!
//! The workspace holding `exercises/` is `$SPINUP_TUTOR_WORKSPACE` if set, else the source
//! tree this binary was built from, else the nearest directory above the current one whose
//! `Cargo.toml` is a workspace with an `exercises` member.

pub mod events;
pub mod ex0_1;
pub mod ex0_2;
pub mod ex0_3;
pub mod ex1_1;
pub mod ex1_2;
pub mod ex1_3;
pub mod ex2_1;
pub mod ex2_2;
pub mod ex3_1;
pub mod ex3_2;
pub mod ex3_3;
pub mod ex3_4;
pub mod ex3_5;
pub mod ex3_6;
pub mod hints;
pub mod onpolicy_stage;
pub mod quiz;
pub mod report;
pub mod runs;
pub mod state;

use std::io::{BufRead as _, BufReader, IsTerminal as _, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, SystemTime};

use events::{Event, Outcome, Reporter};
use report::{Request, Terminal};

/// One exercise of problem sets 1 and 2.
pub struct Exercise {
    pub id: &'static str,
    pub title: &'static str,
    /// The learner's binary (`exercise1_1`), `None` for 2.1 (no code).
    pub bin: Option<&'static str>,
    /// The lesson that explains it.
    pub lesson: &'static str,
    /// The pristine starting file (kept in `src/grade/stubs/`).
    pub stub: Option<&'static str>,
    /// The worked solution, as shown by `spinup-tutor solution`.
    pub solution: &'static str,
}

impl Exercise {
    /// `exercises/src/bin/exercise1_1.rs`, relative to the workspace.
    pub fn file(&self) -> Option<PathBuf> {
        self.bin
            .map(|b| PathBuf::from("exercises/src/bin").join(format!("{b}.rs")))
    }

    /// `solutions/src/bin/exercise1_1_soln.rs`, relative to the workspace.
    pub fn solution_file(&self) -> Option<PathBuf> {
        self.bin
            .map(|b| PathBuf::from("solutions/src/bin").join(format!("{b}_soln.rs")))
    }
}

pub const EXERCISES: &[Exercise] = &[
    Exercise {
        id: "1.1",
        title: ex1_1::TITLE,
        bin: Some("exercise1_1"),
        lesson: "rl_intro1_key_concepts.md (Diagonal Gaussian policies)",
        stub: Some(include_str!("stubs/exercise1_1.rs")),
        solution: include_str!("../../solutions/src/bin/exercise1_1_soln.rs"),
    },
    Exercise {
        id: "1.2",
        title: ex1_2::TITLE,
        bin: Some("exercise1_2"),
        lesson: "algo_ppo.md, and rl_intro1_key_concepts.md (Diagonal Gaussian policies)",
        stub: Some(include_str!("stubs/exercise1_2.rs")),
        solution: include_str!("../../solutions/src/bin/exercise1_2_soln.rs"),
    },
    Exercise {
        id: "1.3",
        title: ex1_3::TITLE,
        bin: Some("exercise1_3"),
        lesson: "algo_td3.md (Key equations, Pseudocode)",
        stub: Some(include_str!("stubs/exercise1_3.rs")),
        solution: include_str!("../../solutions/src/bin/exercise1_3_soln.rs"),
    },
    Exercise {
        id: "2.1",
        title: ex2_1::TITLE,
        bin: None,
        lesson: "algo_trpo.md",
        stub: None,
        solution: ex2_1::SOLUTION,
    },
    Exercise {
        id: "2.2",
        title: ex2_2::TITLE,
        bin: Some("exercise2_2"),
        lesson: "algo_ddpg.md",
        stub: Some(include_str!("stubs/exercise2_2.rs")),
        solution: include_str!("../../solutions/src/bin/exercise2_2_soln.rs"),
    },
    Exercise {
        id: "0.1",
        title: ex0_1::TITLE,
        bin: Some("exercise0_1"),
        lesson: "rl_intro1_key_concepts.md (Reward and return), rl_intro3_policy_optimization.md (reward-to-go)",
        stub: Some(include_str!("stubs/exercise0_1.rs")),
        solution: include_str!("../../solutions/src/bin/exercise0_1_soln.rs"),
    },
    Exercise {
        id: "0.2",
        title: ex0_2::TITLE,
        bin: Some("exercise0_2"),
        lesson: "foundations.md (The Bellman optimality backup, Value iteration)",
        stub: Some(include_str!("stubs/exercise0_2.rs")),
        solution: include_str!("../../solutions/src/bin/exercise0_2_soln.rs"),
    },
    Exercise {
        id: "0.3",
        title: ex0_3::TITLE,
        bin: Some("exercise0_3"),
        lesson: "foundations.md (Q-learning, Exploration with epsilon-greedy)",
        stub: Some(include_str!("stubs/exercise0_3.rs")),
        solution: include_str!("../../solutions/src/bin/exercise0_3_soln.rs"),
    },
    Exercise {
        id: "3.6",
        title: ex3_6::TITLE,
        bin: Some("exercise3_6"),
        lesson: "foundations.md (The DQN loss, Overestimation and double DQN)",
        stub: Some(include_str!("stubs/exercise3_6.rs")),
        solution: include_str!("../../solutions/src/bin/exercise3_6_soln.rs"),
    },
    Exercise {
        id: "3.1",
        title: ex3_1::TITLE,
        bin: Some("exercise3_1"),
        lesson: "rl_intro3_policy_optimization.md (Implementing the simplest policy gradient)",
        stub: Some(include_str!("stubs/exercise3_1.rs")),
        solution: include_str!("../../solutions/src/bin/exercise3_1_soln.rs"),
    },
    Exercise {
        id: "3.2",
        title: ex3_2::TITLE,
        bin: Some("exercise3_2"),
        lesson: "algo_vpg.md (Key equations), rl_intro3_policy_optimization.md (Generalized advantage estimation in brief)",
        stub: Some(include_str!("stubs/exercise3_2.rs")),
        solution: include_str!("../../solutions/src/bin/exercise3_2_soln.rs"),
    },
    Exercise {
        id: "3.3",
        title: ex3_3::TITLE,
        bin: Some("exercise3_3"),
        lesson: "algo_ppo.md (Key equations, Pseudocode)",
        stub: Some(include_str!("stubs/exercise3_3.rs")),
        solution: include_str!("../../solutions/src/bin/exercise3_3_soln.rs"),
    },
    Exercise {
        id: "3.4",
        title: ex3_4::TITLE,
        bin: Some("exercise3_4"),
        lesson: "algo_trpo.md (Key equations, Pseudocode)",
        stub: Some(include_str!("stubs/exercise3_4.rs")),
        solution: include_str!("../../solutions/src/bin/exercise3_4_soln.rs"),
    },
    Exercise {
        id: "3.5",
        title: ex3_5::TITLE,
        bin: Some("exercise3_5"),
        lesson: "algo_sac.md (Key equations, Pseudocode)",
        stub: Some(include_str!("stubs/exercise3_5.rs")),
        solution: include_str!("../../solutions/src/bin/exercise3_5_soln.rs"),
    },
];

/// The course's lessons in order, from `lessons/index.toml`: (file, title).
pub fn course_lessons() -> Vec<(String, String)> {
    #[derive(serde::Deserialize)]
    struct Index {
        lesson: Vec<Entry>,
    }
    #[derive(serde::Deserialize)]
    struct Entry {
        file: String,
        title: String,
    }
    toml::from_str::<Index>(include_str!("../../lessons/index.toml"))
        .map(|i| i.lesson.into_iter().map(|e| (e.file, e.title)).collect())
        .unwrap_or_default()
}

/// The lesson file an exercise belongs to: the first one its `lesson` names.
pub fn lesson_file(ex: &Exercise) -> &'static str {
    ex.lesson
        .split([' ', ','])
        .find(|w| w.ends_with(".md"))
        .unwrap_or(ex.lesson)
}

/// The title of the lesson an exercise belongs to (its file name when the index lacks it).
pub fn lesson_title(ex: &Exercise) -> String {
    let file = lesson_file(ex);
    course_lessons()
        .into_iter()
        .find(|(f, _)| f == file)
        .map(|(_, t)| t)
        .unwrap_or_else(|| file.to_string())
}

/// The whole track in course order: by the position of each exercise's lesson in the course,
/// and by id within a lesson. `spinup-tutor list` and the TUI's Exercises screen show this.
pub fn track() -> Vec<&'static Exercise> {
    let lessons = course_lessons();
    let pos = |ex: &Exercise| {
        let file = lesson_file(ex);
        lessons
            .iter()
            .position(|(f, _)| f == file)
            .unwrap_or(usize::MAX)
    };
    let mut out: Vec<&'static Exercise> = EXERCISES.iter().collect();
    out.sort_by(|a, b| pos(a).cmp(&pos(b)).then_with(|| a.id.cmp(b.id)));
    out
}

/// The exercise with this id (`1.1`; `1_1`, `ex1.1` and `exercise1_1` work too).
pub fn find(id: &str) -> Option<&'static Exercise> {
    let t = id.trim().to_ascii_lowercase();
    let t = t
        .trim_start_matches("exercise")
        .trim_start_matches("ex")
        .trim_start_matches(['-', '_', ' '])
        .replace('_', ".");
    EXERCISES.iter().find(|e| e.id == t)
}

fn unknown(id: &str) -> String {
    format!(
        "no exercise '{id}': choose one of {} (see `spinup-tutor list`)",
        track().iter().map(|e| e.id).collect::<Vec<_>>().join(", ")
    )
}

// ---------------------------------------------------------------------------------------------
// The workspace
// ---------------------------------------------------------------------------------------------

/// Whether `dir` is the workspace: its Cargo.toml declares a workspace with an `exercises`
/// member, and `exercises/Cargo.toml` exists.
pub fn is_workspace(dir: &Path) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("Cargo.toml")) else {
        return false;
    };
    text.contains("[workspace]")
        && text.contains("\"exercises\"")
        && dir.join("exercises/Cargo.toml").is_file()
}

/// The workspace holding `exercises/` (see the module documentation for the order).
pub fn workspace_root() -> Result<PathBuf, String> {
    if let Some(dir) = std::env::var_os("SPINUP_TUTOR_WORKSPACE").filter(|v| !v.is_empty()) {
        let dir = PathBuf::from(dir);
        if is_workspace(&dir) {
            return Ok(dir);
        }
        return Err(format!("SPINUP_TUTOR_WORKSPACE is {}, which is not the tutor's workspace (no Cargo.toml with an `exercises` member there)", dir.display()));
    }
    let built = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    if is_workspace(&built) {
        return Ok(built);
    }
    if let Ok(cwd) = std::env::current_dir() {
        if let Some(d) = cwd.ancestors().find(|d| is_workspace(d)) {
            return Ok(d.to_path_buf());
        }
    }
    Err("cannot find the tutor's workspace (the folder with Cargo.toml, exercises/ and solutions/): run from inside it, or set SPINUP_TUTOR_WORKSPACE".into())
}

/// The data directory for progress, cached runs and plots.
pub fn data_dir() -> PathBuf {
    crate::paths::tutor_home_or_temp()
}

// ---------------------------------------------------------------------------------------------
// Building an exercise
// ---------------------------------------------------------------------------------------------

/// Why a build gave no binary.
#[derive(Debug, PartialEq, Eq)]
pub enum BuildError {
    /// The learner's code does not compile: cargo has shown why.
    Compile,
    /// The tutor's own library (`spinup-tutor`) does not compile: not the learner's doing.
    Library,
    /// Cargo could not be run, or did not say where the binary is.
    Cargo(String),
}

/// Build `bin` of `package` in `workspace` in release mode and return the executable.
///
/// Cargo's machine messages (stdout) say where the executable is, whatever the target
/// directory, and carry the compiler's diagnostics already rendered: those of the exercise
/// itself are shown, and errors from anywhere; warnings about the tutor's own library are left
/// out (they are not the learner's business). Cargo's progress lines (stderr) are passed on.
/// Without `json` everything goes to stderr, in colour when stderr is a terminal; with `json`
/// every line becomes a `build` event.
pub fn build(
    workspace: &Path,
    package: &str,
    bin: &str,
    json: bool,
    r: &Reporter,
) -> Result<PathBuf, BuildError> {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let colour = !json && std::io::stderr().is_terminal();
    let format = if colour {
        "--message-format=json-diagnostic-rendered-ansi"
    } else {
        "--message-format=json"
    };
    let mut cmd = Command::new(&cargo);
    cmd.args([
        "build",
        "--release",
        "-p",
        package,
        "--bin",
        bin,
        format,
        "--color",
        if colour { "always" } else { "never" },
    ])
    .current_dir(workspace)
    .stdin(Stdio::null())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    let mut child = cmd
        .spawn()
        .map_err(|e| BuildError::Cargo(format!("cannot run {}: {e}", cargo.to_string_lossy())))?;
    let show = {
        let r = r.clone();
        move |text: &str| {
            for line in text.trim_end_matches('\n').lines() {
                if json {
                    r.emit(Event::Build {
                        line: line.to_string(),
                    });
                } else {
                    eprintln!("{line}");
                }
            }
        }
    };
    let stderr_thread = child.stderr.take().map(|err| {
        let show = show.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                // "warning: `spinup-tutor` (lib) generated 5 warnings": not the learner's.
                if line.contains("`spinup-tutor`") && line.contains("generated") {
                    continue;
                }
                show(&line);
            }
        })
    });
    let (mut exe, mut own_error, mut library_error) = (None, false, false);
    if let Some(out) = child.stdout.take() {
        for line in BufReader::new(out).lines().map_while(Result::ok) {
            let Ok(msg) = serde_json::from_str::<serde_json::Value>(&line) else {
                continue;
            };
            let is_bin = msg["target"]["name"] == bin;
            match msg["reason"].as_str() {
                Some("compiler-artifact") if is_bin => {
                    exe = msg["executable"].as_str().map(PathBuf::from)
                }
                Some("compiler-message") => {
                    let error = msg["message"]["level"] == "error";
                    own_error |= error && is_bin;
                    library_error |= error && !is_bin;
                    if is_bin || error {
                        show(msg["message"]["rendered"].as_str().unwrap_or(""));
                    }
                }
                _ => {}
            }
        }
    }
    let status = child
        .wait()
        .map_err(|e| BuildError::Cargo(format!("cargo did not finish: {e}")))?;
    if let Some(t) = stderr_thread {
        let _ = t.join();
    }
    if !status.success() {
        return Err(if library_error && !own_error {
            BuildError::Library
        } else {
            BuildError::Compile
        });
    }
    exe.ok_or_else(|| {
        BuildError::Cargo(format!(
            "cargo built {bin} but did not say where the executable is"
        ))
    })
}

/// How long an exercise program may print nothing before the check stops it. The quick checks
/// answer within seconds; the learning checks print a row every epoch. The environment
/// variable [`IDLE_VAR`] (seconds) overrides it, for slow machines.
pub fn idle_limit(exercise: &str) -> Duration {
    if let Some(secs) = std::env::var(IDLE_VAR)
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .filter(|&s| s > 0)
    {
        return Duration::from_secs(secs);
    }
    match exercise {
        "1.2" | "1.3" => Duration::from_secs(600),
        _ => Duration::from_secs(120),
    }
}

/// Seconds an exercise program may stay silent, overriding [`idle_limit`].
pub const IDLE_VAR: &str = "SPINUP_TUTOR_CHECK_IDLE";

/// A line from the exercise program.
enum ChildLine {
    Out(String),
    Err(String),
    /// Bytes of stderr as they come (progress bars redraw a line without ending it).
    ErrBytes(Vec<u8>),
}

/// Run an exercise binary with `req`, passing its events to `r`; its verdict is returned.
/// A program that prints nothing for `idle` (an endless loop in the learner's code) is stopped.
pub fn run_binary(exe: &Path, req: &Request, json: bool, idle: Duration, r: &Reporter) -> Outcome {
    let request = serde_json::to_string(req).unwrap_or_default();
    let mut cmd = Command::new(exe);
    // No backtraces in verdicts: candle captures one in every error when these are set.
    cmd.env_remove("RUST_BACKTRACE")
        .env_remove("RUST_LIB_BACKTRACE")
        .env(report::REQUEST_VAR, request)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // The exercise program uses the same Python as the tutor, even when its own workspace has
    // no .venv (it was built elsewhere) and no virtualenv is active.
    #[cfg(feature = "gymnasium")]
    if std::env::var_os("VIRTUAL_ENV").is_none() {
        if let Some(venv) = &crate::env::gym::python_choice().venv {
            cmd.env("VIRTUAL_ENV", venv);
        }
    }
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => return Outcome::fail(format!("cannot start {}: {e}", exe.display())),
    };
    // Both streams go through one channel, so silence on both can be timed.
    let (tx, rx) = std::sync::mpsc::channel();
    let mut readers = Vec::new();
    if let Some(out) = child.stdout.take() {
        let tx = tx.clone();
        readers.push(std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(ChildLine::Out(line)).is_err() {
                    break;
                }
            }
        }));
    }
    if let Some(mut err) = child.stderr.take() {
        let tx = tx.clone();
        readers.push(std::thread::spawn(move || {
            if json {
                for line in BufReader::new(err).lines().map_while(Result::ok) {
                    if tx.send(ChildLine::Err(line)).is_err() {
                        break;
                    }
                }
                return;
            }
            let mut buf = [0u8; 4096];
            while let Ok(n @ 1..) = std::io::Read::read(&mut err, &mut buf) {
                if tx.send(ChildLine::ErrBytes(buf[..n].to_vec())).is_err() {
                    break;
                }
            }
        }));
    }
    drop(tx);
    let mut verdict = None;
    loop {
        match rx.recv_timeout(idle) {
            Ok(ChildLine::Out(line)) => match Event::parse(&line) {
                Some(Event::Verdict { passed, message }) => {
                    verdict = Some(Outcome { passed, message })
                }
                Some(e) => r.emit(e),
                None => r.emit(Event::Output { line }),
            },
            Ok(ChildLine::Err(line)) => r.emit(Event::Output { line }),
            Ok(ChildLine::ErrBytes(bytes)) => {
                let mut err = std::io::stderr().lock();
                let _ = err.write_all(&bytes);
                let _ = err.flush();
            }
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                let _ = child.kill();
                let _ = child.wait();
                return Outcome::fail(silent_message(idle));
            }
        }
    }
    let status = child.wait();
    for t in readers {
        let _ = t.join();
    }
    match verdict {
        Some(v) => v,
        None => {
            Outcome::fail(format!(
            "the exercise program ended without a verdict ({}): did it crash? Its output is above.",
            status.map(|s| s.to_string()).unwrap_or_else(|e| e.to_string())
        ))
        }
    }
}

/// The verdict for a program stopped after `idle` without output.
fn silent_message(idle: Duration) -> String {
    let secs = idle.as_secs();
    format!(
        "your program printed nothing for {secs} s and was stopped. Is there an endless loop \
         (a `loop` without `break`, or a `while` whose condition never changes)? If it is only \
         slow, give it longer: {IDLE_VAR}={} spinup-tutor check ...",
        secs * 2
    )
}

// ---------------------------------------------------------------------------------------------
// check
// ---------------------------------------------------------------------------------------------

/// `spinup-tutor check ID [--use-soln] [--watch] [--seed N] [--env ENV] [--json]`.
#[derive(clap::Args, Debug, Clone)]
pub struct CheckArgs {
    /// The exercise: an id of `spinup-tutor list` (0.1, 1.1, ..., 3.2, ...).
    pub id: String,
    /// Run the worked solution through the same check, to see what passing looks like.
    #[arg(long = "use-soln", alias = "use_soln")]
    pub use_soln: bool,
    /// Check again every time the exercise file is saved (Ctrl-C stops).
    #[arg(long)]
    pub watch: bool,
    /// Seed of the random test data and of the training runs.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Environment for the training runs (1.2, 1.3) or the experiments (2.1, 2.2).
    #[arg(long)]
    pub env: Option<String>,
    /// Print every event as one JSON line (for the TUI); see `grade::events`.
    #[arg(long)]
    pub json: bool,
}

/// Run `spinup-tutor check`; returns the exit code.
pub fn check(args: &CheckArgs) -> i32 {
    let Some(ex) = find(&args.id) else {
        eprintln!("error: {}", unknown(&args.id));
        return 2;
    };
    if !args.watch {
        return check_once(ex, args);
    }
    let Some(file) = ex.file() else {
        eprintln!(
            "error: exercise {} has no file to watch; run `spinup-tutor check {}` instead",
            ex.id, ex.id
        );
        return 2;
    };
    let path = match workspace_root() {
        Ok(ws) => ws.join(file),
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    loop {
        check_once(ex, args);
        if !args.json {
            println!(
                "\nwatching {} for changes (Ctrl-C to stop)...",
                path.display()
            );
        }
        wait_for_change(&path);
        if !args.json && std::io::stdout().is_terminal() {
            // Clear the screen for the new round.
            print!("\x1b[2J\x1b[H");
            let _ = std::io::stdout().flush();
        }
    }
}

fn mtime(path: &Path) -> Option<SystemTime> {
    std::fs::metadata(path).and_then(|m| m.modified()).ok()
}

/// Poll every 300 ms until the file changes, then until it stays unchanged for 300 ms (editors
/// often write a file in several steps).
pub fn wait_for_change(path: &Path) {
    let start = mtime(path);
    let tick = Duration::from_millis(300);
    loop {
        std::thread::sleep(tick);
        let now = mtime(path);
        if now != start {
            let mut last = now;
            loop {
                std::thread::sleep(tick);
                let again = mtime(path);
                if again == last {
                    return;
                }
                last = again;
            }
        }
    }
}

fn reporter_for(json: bool) -> Reporter {
    if json {
        Reporter::json_stdout()
    } else {
        let mut t = Terminal::for_stdout();
        Reporter::new(move |e| t.render(e))
    }
}

fn check_once(ex: &'static Exercise, args: &CheckArgs) -> i32 {
    let r = reporter_for(args.json);
    let detail = match (ex.file(), args.use_soln) {
        (Some(_), true) => format!(
            "the worked solution {} through the same check (your progress is not changed)",
            ex.solution_file().unwrap_or_default().display()
        ),
        (Some(f), false) => format!("your file: {}   (lesson: {})", f.display(), ex.lesson),
        (None, _) => format!(
            "an experiment and three questions, no code   (lesson: {})",
            ex.lesson
        ),
    };
    r.emit(Event::Start {
        exercise: ex.id.to_string(),
        title: ex.title.to_string(),
        detail,
    });
    let outcome = match ex.id {
        "2.1" => check_2_1(args, &r),
        _ => check_code(ex, args, &r),
    };
    let passed = outcome.passed;
    r.emit(Event::Verdict {
        passed,
        message: outcome.message.clone(),
    });
    if !args.use_soln {
        if let Some(f) = state::StateFile::default_location() {
            if let Err(e) = f.update(|s| s.checked(ex.id, passed, &outcome.message)) {
                eprintln!("warning: {e}");
            }
        }
    }
    i32::from(!passed)
}

/// Build and run the exercise's binary (1.1, 1.2, 1.3, 2.2).
fn check_code(ex: &Exercise, args: &CheckArgs, r: &Reporter) -> Outcome {
    let Some(bin) = ex.bin else {
        return Outcome::fail("internal error: no binary");
    };
    let ws = match workspace_root() {
        Ok(w) => w,
        Err(e) => return Outcome::fail(e),
    };
    let (package, bin_name) = if args.use_soln {
        ("solutions", format!("{bin}_soln"))
    } else {
        ("exercises", bin.to_string())
    };
    r.section(format!(
        "Building {}",
        ws.join(
            if args.use_soln {
                ex.solution_file()
            } else {
                ex.file()
            }
            .unwrap_or_default()
        )
        .display()
    ));
    let file = if args.use_soln {
        ex.solution_file()
    } else {
        ex.file()
    }
    .unwrap_or_default();
    let exe = match build(&ws, package, &bin_name, args.json, r) {
        Ok(e) => e,
        Err(BuildError::Compile) => {
            return Outcome::fail(format!("{} does not compile yet: the compiler's messages above say where and why (the first one matters most).", file.display()))
        }
        Err(BuildError::Library) => {
            return Outcome::fail("the tutor's own library (spinup-tutor) does not compile, so no exercise can be built: this is not your file's fault; see the messages above")
        }
        Err(BuildError::Cargo(msg)) => return Outcome::fail(msg),
    };
    if ex.id == "2.2" {
        if let Err(e) = experiment_2_2(args, r) {
            return Outcome::fail(format!("the DDPG experiment stopped: {e:#}"));
        }
    }
    let req = Request {
        seed: args.seed,
        env: args.env.clone(),
        quick: false,
        use_soln: args.use_soln,
    };
    let outcome = run_binary(&exe, &req, args.json, idle_limit(ex.id), r);
    if ex.id != "2.2" || !outcome.passed {
        return outcome;
    }
    quiz_step(ex2_2::QUESTIONS, args, r, outcome.message)
}

/// Ask the questions (or, with `--use-soln`, show the answers).
fn quiz_step(
    questions: &[quiz::Question],
    args: &CheckArgs,
    r: &Reporter,
    before: String,
) -> Outcome {
    r.section("Questions");
    if args.use_soln {
        r.info(quiz::answer_key(questions));
        return Outcome::pass(format!("{before} (the answers are shown above)"));
    }
    let stdin = std::io::stdin();
    let mut input = stdin.lock();
    let right = quiz::ask(questions, &mut input, r);
    if right == questions.len() {
        Outcome::pass(format!("{before} All {right} answers are right."))
    } else {
        Outcome::fail(format!(
            "{right} of {} answers are right. Think it over (`spinup-tutor hint` helps) and run the check again: the runs are cached, so it starts with the questions.",
            questions.len()
        ))
    }
}

/// Why a learning check runs on `native` instead of Spinning Up's MuJoCo `mujoco_env`, when
/// the learner gave no `--env` and MuJoCo cannot be used; `None` when there is nothing to say.
pub fn mujoco_fallback_note(req: &Request, mujoco_env: &str, native: &str) -> Option<String> {
    if req.env.is_some() {
        return None;
    }
    #[cfg(feature = "gymnasium")]
    let why = crate::env::gym::mujoco_available().err()?;
    #[cfg(not(feature = "gymnasium"))]
    let why = "this tutor was built without the Gymnasium bridge (feature `gymnasium`)".to_string();
    let why = why.lines().next().unwrap_or_default().to_string();
    Some(format!(
        "running on {native} instead of Spinning Up's {mujoco_env}: {why} \
         (`spinup-tutor doctor` shows the Python in use; `--env {mujoco_env}` asks for it)"
    ))
}

fn mujoco() -> bool {
    #[cfg(feature = "gymnasium")]
    {
        crate::env::gym::mujoco_available().is_ok()
    }
    #[cfg(not(feature = "gymnasium"))]
    {
        false
    }
}

fn colour(args: &CheckArgs) -> bool {
    !args.json && std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none()
}

/// Run (or reuse) the runs of an experiment, then plot them.
fn run_and_plot(
    exp: &runs::Experiment,
    legend: &[String],
    title: &str,
    args: &CheckArgs,
    r: &Reporter,
    train: &(dyn Fn(&runs::RunSpec, crate::algos::RunOptions) -> anyhow::Result<crate::algos::RunSummary>
          + Sync),
) -> anyhow::Result<()> {
    let data = data_dir();
    exp.run_missing(&data, runs::threads(), r, train)?;
    let fig = exp.figure(&data, legend)?;
    let png = exp.dir(&data).join("plot.png");
    let chart = runs::publish(&fig, &png, title, r, colour(args))?;
    if !args.json {
        println!("{chart}");
    }
    for (g, v) in exp.final_performance(&data, 5)? {
        r.info(format!(
            "{g}: mean performance over the last 5 epochs and the 3 seeds: {}",
            report::format_num(v)
        ));
    }
    Ok(())
}

fn check_2_1(args: &CheckArgs, r: &Reporter) -> Outcome {
    let s = ex2_1::setting(args.env.as_deref(), args.env.is_none() && mujoco());
    let exp = ex2_1::experiment(&s);
    r.section(format!(
        "TRPO on {} with train_v_iters 0 and 80, seeds {:?}, {} epochs of {} steps",
        s.env, s.seeds, s.epochs, s.steps_per_epoch
    ));
    if s.env.contains("Hopper") && !exp.is_cached(&data_dir()) {
        r.info("this is Spinning Up's setting: six long runs (an hour or more). For a quick version use `--env Acrobot-v1` (the native setting).");
    }
    let legend: Vec<String> = s
        .v_iters
        .iter()
        .map(|v| format!("train_v_iters={v}"))
        .collect();
    let train = |run: &runs::RunSpec, opts: crate::algos::RunOptions| ex2_1::train(&s, run, opts);
    if let Err(e) = run_and_plot(
        &exp,
        &legend,
        "TRPO: train_v_iters 0 vs 80",
        args,
        r,
        &train,
    ) {
        return Outcome::fail(format!("the TRPO experiment stopped: {e:#}"));
    }
    quiz_step(
        ex2_1::QUESTIONS,
        args,
        r,
        "You have seen what the value function does for TRPO.".into(),
    )
}

fn experiment_2_2(args: &CheckArgs, r: &Reporter) -> anyhow::Result<()> {
    let s = ex2_2::setting(args.env.as_deref(), args.env.is_none() && mujoco());
    let exp = ex2_2::experiment(&s);
    r.section(format!(
        "DDPG on {} with the bugged and the correct actor-critic, seeds {:?}, {} epochs of {} steps, hidden {:?}, batch {}",
        s.env, s.seeds, s.cfg.epochs, s.cfg.steps_per_epoch, s.cfg.ac_kwargs.hidden_sizes, s.cfg.batch_size
    ));
    let legend: Vec<String> = ex2_2::GROUPS.iter().map(|g| g.to_string()).collect();
    let train = |run: &runs::RunSpec, opts: crate::algos::RunOptions| ex2_2::train(&s, run, opts);
    run_and_plot(
        &exp,
        &legend,
        "DDPG: bugged vs correct actor-critic",
        args,
        r,
        &train,
    )
}

// ---------------------------------------------------------------------------------------------
// list, hint, reset, solution
// ---------------------------------------------------------------------------------------------

/// Not started, attempted or passed.
pub fn status(ex: &Exercise, rec: &state::Record, workspace: Option<&Path>) -> &'static str {
    if rec.passed {
        return "passed";
    }
    let edited = match (workspace, ex.file(), ex.stub) {
        (Some(ws), Some(f), Some(stub)) => {
            std::fs::read_to_string(ws.join(f)).is_ok_and(|t| t != stub)
        }
        _ => false,
    };
    if rec.checks > 0 || edited {
        "attempted"
    } else {
        "not started"
    }
}

/// `spinup-tutor list`: the whole track in course order, with each exercise's status and
/// the lesson it belongs to.
pub fn list() -> i32 {
    let st = state::StateFile::default_location()
        .map(|f| f.load())
        .unwrap_or_default();
    let ws = workspace_root().ok();
    let track = track();
    let title_w = track
        .iter()
        .map(|e| e.title.len())
        .max()
        .unwrap_or(8)
        .max(8);
    println!(
        "{:<5} {:<title_w$} {:<12} lesson",
        "id", "exercise", "status"
    );
    for ex in &track {
        let rec = st.record(ex.id);
        println!(
            "{:<5} {:<title_w$} {:<12} {}",
            ex.id,
            ex.title,
            status(ex, &rec, ws.as_deref()),
            lesson_title(ex)
        );
    }
    println!("\nYour files: exercises/src/bin/exerciseN_M.rs (2.1 has no code: an experiment and questions).");
    println!("spinup-tutor check ID grades one; spinup-tutor hint ID gives a nudge.");
    0
}

/// `spinup-tutor hint ID`: the hints so far plus one more.
pub fn hint(id: &str) -> i32 {
    let Some(ex) = find(id) else {
        eprintln!("error: {}", unknown(id));
        return 2;
    };
    let all = hints::hints(ex.id);
    let file = state::StateFile::default_location();
    let shown = file
        .as_ref()
        .map(|f| f.load().record(ex.id).hints_shown)
        .unwrap_or(0);
    let n = (shown + 1).min(all.len());
    // Wrapped to the terminal; unwrapped into a pipe (the TUI wraps it to its own pane).
    let width = {
        use std::io::IsTerminal;
        std::io::stdout().is_terminal().then(|| {
            crossterm::terminal::size()
                .map(|(w, _)| (w as usize).clamp(40, 96))
                .unwrap_or(96)
        })
    };
    for (i, h) in all.iter().take(n).enumerate() {
        let text = match width {
            Some(w) => wrap(h, w),
            None => h.split_whitespace().collect::<Vec<_>>().join(" "),
        };
        println!(
            "Hint {} of {} for exercise {}:\n{}\n",
            i + 1,
            all.len(),
            ex.id,
            text
        );
    }
    if shown >= all.len() {
        println!("That was the last hint. `spinup-tutor solution {}` shows the worked solution once you pass (or with --force).", ex.id);
    }
    if let Some(f) = file {
        if let Err(e) = f.update(|s| s.record_mut(ex.id).hints_shown = n) {
            eprintln!("warning: {e}");
        }
    }
    0
}

fn wrap(text: &str, width: usize) -> String {
    let mut out = String::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        if !line.is_empty() && line.len() + 1 + word.len() > width {
            out.push_str(&line);
            out.push('\n');
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    out.push_str(&line);
    out
}

/// `spinup-tutor reset ID [--yes]`: put the starting file back, keeping a backup.
pub fn reset(id: &str, yes: bool) -> i32 {
    let Some(ex) = find(id) else {
        eprintln!("error: {}", unknown(id));
        return 2;
    };
    let (Some(file), Some(stub)) = (ex.file(), ex.stub) else {
        eprintln!("error: exercise {} has no code to reset", ex.id);
        return 2;
    };
    let ws = match workspace_root() {
        Ok(w) => w,
        Err(e) => {
            eprintln!("error: {e}");
            return 2;
        }
    };
    let input = std::io::stdin();
    let tty = input.is_terminal();
    reset_in(&ws, &file, stub, yes, tty, &mut input.lock())
}

/// The work of [`reset`], with the workspace and the answer source given (for tests).
/// Without `yes`, a `y` from `input` confirms; a non-terminal or end of input means No.
pub fn reset_in(
    ws: &Path,
    file: &Path,
    stub: &str,
    yes: bool,
    input_is_tty: bool,
    input: &mut dyn std::io::BufRead,
) -> i32 {
    let path = ws.join(file);
    let current = std::fs::read_to_string(&path).ok();
    if current.as_deref() == Some(stub) {
        println!(
            "{} is already the starting version; nothing to do.",
            file.display()
        );
        return 0;
    }
    if !yes {
        if !input_is_tty {
            println!("Not reset: confirmation needs a terminal (or add --yes).");
            return 1;
        }
        print!("Replace {} with the starting version? Your version is kept in exercises/.backup/. [y/N] ", file.display());
        let _ = std::io::stdout().flush();
        let mut answer = String::new();
        let confirmed = input.read_line(&mut answer).is_ok_and(|n| n > 0)
            && matches!(answer.trim().to_ascii_lowercase().as_str(), "y" | "yes");
        if !confirmed {
            println!("Not reset.");
            return 1;
        }
    }
    if let Some(text) = current {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stamp = chrono::Local::now().format("%Y%m%d-%H%M%S");
        let backup = ws.join("exercises/.backup").join(format!("{name}.{stamp}"));
        if let Err(e) = crate::logx::write_atomic(&backup, text.as_bytes()) {
            eprintln!(
                "error: cannot keep a backup at {}: {e}; nothing was changed",
                backup.display()
            );
            return 1;
        }
        println!("Your version is saved as {}.", backup.display());
    }
    if let Err(e) = crate::logx::write_atomic(&path, stub.as_bytes()) {
        eprintln!("error: cannot write {}: {e}", path.display());
        return 1;
    }
    println!("{} is back to its starting version.", file.display());
    0
}

/// `spinup-tutor solution ID [--force]`.
pub fn solution(id: &str, force: bool) -> i32 {
    let Some(ex) = find(id) else {
        eprintln!("error: {}", unknown(id));
        return 2;
    };
    let passed =
        state::StateFile::default_location().is_some_and(|f| f.load().record(ex.id).passed);
    if !passed && !force {
        println!(
            "The solution of exercise {} opens once you pass it (`spinup-tutor check {}`). To see it now anyway: `spinup-tutor solution {} --force`.",
            ex.id, ex.id, ex.id
        );
        return 1;
    }
    if let Some(f) = ex.solution_file() {
        println!("// {}\n", f.display());
    }
    print!("{}", ex.solution);
    let qs = questions(ex.id);
    if !qs.is_empty() {
        print!("\nThe questions of the check:\n\n{}", quiz::answer_key(qs));
    }
    0
}

/// The questions an exercise's check asks after its experiment (2.1, 2.2); none for the others.
pub fn questions(id: &str) -> &'static [quiz::Question] {
    match id {
        "2.1" => ex2_1::QUESTIONS,
        "2.2" => ex2_2::QUESTIONS,
        _ => &[],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stand-in exercise program: a shell script with `body`.
    #[cfg(unix)]
    fn script(dir: &Path, body: &str) -> PathBuf {
        use std::os::unix::fs::PermissionsExt as _;
        let path = dir.join("exercise.sh");
        std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
        path
    }

    fn request() -> Request {
        Request {
            seed: 0,
            env: None,
            quick: true,
            use_soln: false,
        }
    }

    #[cfg(unix)]
    #[test]
    fn a_silent_program_is_stopped_with_a_clear_verdict() {
        let tmp = tempfile::tempdir().unwrap();
        // Prints one line, then hangs (as an endless loop in the learner's function would).
        let exe = script(tmp.path(), "echo started; exec sleep 60");
        let (r, events) = Reporter::collecting();
        let started = std::time::Instant::now();
        let out = run_binary(&exe, &request(), true, Duration::from_millis(500), &r);
        assert!(!out.passed);
        assert!(
            out.message.contains("printed nothing for"),
            "{}",
            out.message
        );
        assert!(out.message.contains("endless loop"), "{}", out.message);
        assert!(out.message.contains(IDLE_VAR), "{}", out.message);
        // The line before the silence was passed on, and the program did not run its 60 s.
        assert!(events
            .lock()
            .unwrap()
            .iter()
            .any(|e| matches!(e, Event::Output { line } if line == "started")));
        assert!(started.elapsed() < Duration::from_secs(30));
    }

    #[cfg(unix)]
    #[test]
    fn a_program_that_keeps_printing_gets_its_verdict() {
        let tmp = tempfile::tempdir().unwrap();
        let verdict = Event::Verdict {
            passed: true,
            message: "fine".into(),
        }
        .to_json();
        // Silent gaps shorter than the limit, on both streams, are fine.
        let exe = script(
            tmp.path(),
            &format!("for i in 1 2 3; do echo row $i; sleep 0.2; echo err $i >&2; done; echo '{verdict}'"),
        );
        let (r, events) = Reporter::collecting();
        let out = run_binary(&exe, &request(), true, Duration::from_secs(5), &r);
        assert!(out.passed, "{}", out.message);
        assert_eq!(out.message, "fine");
        let lines: Vec<String> = events
            .lock()
            .unwrap()
            .iter()
            .filter_map(|e| match e {
                Event::Output { line } => Some(line.clone()),
                _ => None,
            })
            .collect();
        assert!(
            lines.contains(&"row 3".to_string()) && lines.contains(&"err 3".to_string()),
            "{lines:?}"
        );
    }

    #[test]
    fn the_idle_limit_is_longer_for_the_learning_checks() {
        if std::env::var_os(IDLE_VAR).is_none() {
            assert!(idle_limit("1.3") > idle_limit("1.1"));
            assert!(idle_limit("1.1") >= Duration::from_secs(60));
        }
    }

    #[test]
    fn ids_are_found_in_several_spellings() {
        for s in ["1.1", "1_1", "ex1.1", "exercise1_1", " 1.1 "] {
            assert_eq!(find(s).map(|e| e.id), Some("1.1"), "{s}");
        }
        assert!(find("9.1").is_none());
        assert!(unknown("9.1").contains("0.1, 1.1"), "{}", unknown("9.1"));
    }

    /// Lessons being written on another branch that exercises already belong to.
    const PENDING_LESSONS: &[&str] = &["foundations.md"];

    #[test]
    fn the_track_follows_the_course() {
        let ids: Vec<&str> = track().iter().map(|e| e.id).collect();
        assert_eq!(ids.len(), EXERCISES.len());
        let at = |id: &str| ids.iter().position(|i| *i == id).unwrap();
        // Part 1 before Part 3 before the algorithm pages, each lesson's in id order.
        assert!(at("0.1") < at("1.1") && at("1.1") < at("3.1"), "{ids:?}");
        assert!(at("3.1") < at("3.2") && at("3.2") < at("2.1"), "{ids:?}");
        assert!(at("2.1") < at("1.2") && at("2.2") < at("1.3"), "{ids:?}");
        // Every exercise's lesson is in the course, except a lesson still being written (its
        // file not there yet): its exercises go last until it lands, then this holds for them.
        let lessons = course_lessons();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons");
        for ex in EXERCISES {
            let file = lesson_file(ex);
            if PENDING_LESSONS.contains(&file) && !root.join(file).exists() {
                let known = EXERCISES
                    .iter()
                    .filter(|e| lessons.iter().any(|(f, _)| f == lesson_file(e)));
                assert!(known.clone().all(|e| at(e.id) < at(ex.id)), "{ids:?}");
                continue;
            }
            assert!(
                lessons.iter().any(|(f, _)| f == file),
                "{}: {}",
                ex.id,
                ex.lesson
            );
        }
        assert_eq!(
            lesson_title(find("0.1").unwrap()),
            "Part 1: Key concepts in RL"
        );
    }

    #[test]
    fn the_source_tree_is_a_workspace() {
        assert!(is_workspace(Path::new(env!("CARGO_MANIFEST_DIR"))));
        assert!(!is_workspace(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
        ));
    }

    #[test]
    fn reset_keeps_a_backup_and_needs_confirmation() {
        let ws = tempfile::tempdir().unwrap();
        let file = Path::new("exercises/src/bin/exercise1_1.rs");
        std::fs::create_dir_all(ws.path().join("exercises/src/bin")).unwrap();
        std::fs::write(ws.path().join(file), "my work").unwrap();
        // Not a terminal: No.
        assert_eq!(
            reset_in(ws.path(), file, "stub", false, false, &mut "y\n".as_bytes()),
            1
        );
        // End of input: No.
        assert_eq!(
            reset_in(ws.path(), file, "stub", false, true, &mut "".as_bytes()),
            1
        );
        assert_eq!(
            reset_in(ws.path(), file, "stub", false, true, &mut "n\n".as_bytes()),
            1
        );
        assert_eq!(
            std::fs::read_to_string(ws.path().join(file)).unwrap(),
            "my work"
        );
        // Yes.
        assert_eq!(
            reset_in(ws.path(), file, "stub", false, true, &mut "y\n".as_bytes()),
            0
        );
        assert_eq!(
            std::fs::read_to_string(ws.path().join(file)).unwrap(),
            "stub"
        );
        let backups: Vec<_> = std::fs::read_dir(ws.path().join("exercises/.backup"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        assert_eq!(backups.len(), 1);
        assert_eq!(std::fs::read_to_string(&backups[0]).unwrap(), "my work");
        assert!(backups[0]
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("exercise1_1.rs."));
        // Already the stub.
        assert_eq!(
            reset_in(ws.path(), file, "stub", true, false, &mut "".as_bytes()),
            0
        );
    }

    #[test]
    fn status_follows_checks_and_edits() {
        let ex = find("1.1").unwrap();
        let mut rec = state::Record::default();
        assert_eq!(status(ex, &rec, None), "not started");
        rec.checks = 1;
        assert_eq!(status(ex, &rec, None), "attempted");
        rec.passed = true;
        assert_eq!(status(ex, &rec, None), "passed");
    }

    #[test]
    fn wrap_breaks_long_lines() {
        let w = wrap("aaa bbb ccc ddd", 7);
        assert_eq!(w, "aaa bbb\nccc ddd");
    }
}
