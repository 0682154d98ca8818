//! Wall time of every exercise's check, as a learner runs it: `spinup-tutor check ID
//! --use-soln` (the worked solution through the whole check, learning stages and experiments
//! included), one exercise after another in course order.
//!
//! ```text
//! cargo bench --bench exercise_checks            # every exercise of grade::EXERCISES
//! cargo bench --bench exercise_checks -- 0.1 3.2 # only these
//! ```
//!
//! The solution's binary is built first and that build is not timed (a learner's first check
//! compiles too, once); the check's own no-op `cargo build` is. Progress and cached runs go to
//! a temporary SPINUP_TUTOR_HOME, so nothing of the learner's is touched and the experiments of
//! 2.1 and 2.2 run in full. 2.1 and 2.2 run their native settings (`--env Acrobot-v1`,
//! `--env Pendulum-v1`): Spinning Up's MuJoCo ones take an hour and more and the TUI asks
//! before starting them. The issue's budget is 30 s per check on a quiet machine.

use std::io::{BufRead as _, BufReader};
use std::process::{Command, Stdio};
use std::time::Instant;

mod common;

use spinup::grade::events::Event;

const BUDGET_S: f64 = 30.0;

/// The `--env` a check gets here (see the module documentation).
fn env_for(id: &str) -> Option<&'static str> {
    match id {
        "2.1" => Some("Acrobot-v1"),
        "2.2" => Some("Pendulum-v1"),
        _ => None,
    }
}

fn main() {
    let wanted: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = env!("CARGO_BIN_EXE_spinup-tutor");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let home = match tempfile::tempdir() {
        Ok(h) => h,
        Err(e) => {
            eprintln!("cannot make a temporary SPINUP_TUTOR_HOME: {e}");
            std::process::exit(1);
        }
    };
    println!("speed probe before: {}", common::probe_text());
    println!(
        "{:<5} {:<40} {:>9}  {:<8} verdict",
        "id", "exercise", "check s", "result"
    );
    let mut over = Vec::new();
    let mut failed = Vec::new();
    for ex in spinup::grade::track() {
        if !wanted.is_empty() && !wanted.iter().any(|w| w == ex.id) {
            continue;
        }
        if let Some(bin) = ex.bin {
            let built = Command::new(&cargo)
                .args(["build", "--release", "-q", "-p", "solutions", "--bin"])
                .arg(format!("{bin}_soln"))
                .current_dir(root)
                .status();
            if !built.is_ok_and(|s| s.success()) {
                println!("{:<5} {:<40} the solution does not build", ex.id, ex.title);
                failed.push(ex.id);
                continue;
            }
        }
        let mut cmd = Command::new(exe);
        cmd.args(["check", ex.id, "--use-soln", "--json"]);
        if let Some(env) = env_for(ex.id) {
            cmd.args(["--env", env]);
        }
        let t = Instant::now();
        let child = cmd
            .current_dir(root)
            .env("SPINUP_TUTOR_HOME", home.path())
            .env("SPINUP_TUTOR_WORKSPACE", root)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn();
        let mut child = match child {
            Ok(c) => c,
            Err(e) => {
                println!("{:<5} cannot run {exe}: {e}", ex.id);
                failed.push(ex.id);
                continue;
            }
        };
        let mut verdict = None;
        if let Some(out) = child.stdout.take() {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if let Some(Event::Verdict { passed, message }) = Event::parse(&line) {
                    verdict = Some((passed, message));
                }
            }
        }
        let _ = child.wait();
        let secs = t.elapsed().as_secs_f64();
        let (passed, message) = verdict.unwrap_or((false, "no verdict".into()));
        let short: String = message.chars().take(70).collect();
        println!(
            "{:<5} {:<40} {secs:>9.1}  {:<8} {short}",
            ex.id,
            ex.title,
            if passed { "PASSED" } else { "NOT YET" }
        );
        if secs > BUDGET_S {
            over.push(format!("{} ({secs:.0} s)", ex.id));
        }
        if !passed {
            failed.push(ex.id);
        }
    }
    println!("speed probe after: {}", common::probe_text());
    if !over.is_empty() {
        println!(
            "over the {BUDGET_S:.0} s budget on this run: {}",
            over.join(", ")
        );
    }
    if !failed.is_empty() {
        println!(
            "the worked solution did not pass: {} (a solution must always pass)",
            failed.join(", ")
        );
        std::process::exit(1);
    }
}
