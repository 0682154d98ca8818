//! The command line: `spinup-tutor [COMMAND]`. Without a command the TUI opens.
//!
//! Exit codes: 0 success, 1 a run or check that failed, 2 bad input (nothing was created).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::run::UsageError;

#[derive(Parser, Debug)]
#[command(name = "spinup-tutor", version, about = "A terminal tutor for deep reinforcement learning, after OpenAI's Spinning Up.", long_about = None)]
pub struct Cli {
    /// Show Python tracebacks and other details.
    #[arg(long, global = true)]
    pub verbose: bool,
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run an algorithm: spinup-tutor run ppo --env CartPole-v1 --seed 0 10 20
    /// (spinup-tutor run ALGO --help lists its hyperparameters).
    #[command(disable_help_flag = true)]
    Run {
        /// ALGO followed by --flag value... as in Spinning Up.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
        args: Vec<String>,
    },
    /// Plot learning curves from run directories.
    Plot(crate::plot::PlotArgs),
    /// Run a saved policy: spinup-tutor test-policy data/cmd_ppo/cmd_ppo_s0
    TestPolicy(TestPolicyArgs),
    /// Check the Python, Gymnasium and MuJoCo the tutor can use.
    Doctor {
        /// Data directory to check for writing.
        #[arg(long, default_value = "data")]
        data_dir: PathBuf,
    },
    /// Grade an exercise: spinup-tutor check 1.1 [--watch] [--use-soln] [--seed N] [--env ENV] [--json]
    Check(crate::grade::CheckArgs),
    /// List the exercises and your progress on each.
    List,
    /// Show one more hint for an exercise: spinup-tutor hint 1.1
    Hint {
        /// The exercise: 1.1, 1.2, 1.3, 2.1 or 2.2.
        id: String,
    },
    /// Restore an exercise's starting file (your version is kept in exercises/.backup/).
    Reset {
        /// The exercise: 1.1, 1.2, 1.3 or 2.2.
        id: String,
        /// Do not ask for confirmation.
        #[arg(short, long)]
        yes: bool,
    },
    /// Show the worked solution of an exercise (once you have passed it, or with --force).
    Solution {
        /// The exercise: 1.1, 1.2, 1.3, 2.1 or 2.2.
        id: String,
        /// Show it even before you have passed.
        #[arg(long)]
        force: bool,
    },
}

#[derive(clap::Args, Debug)]
pub struct TestPolicyArgs {
    /// The run directory (holding rs_save/).
    pub fpath: PathBuf,
    /// Maximum episode length (0 = no cap).
    #[arg(short = 'l', long = "len", default_value_t = 0)]
    pub len: usize,
    /// Number of episodes.
    #[arg(short = 'n', long = "episodes", default_value_t = 100)]
    pub episodes: usize,
    /// Do not render (also -nr).
    #[arg(long = "norender")]
    pub norender: bool,
    /// Which saved iteration (-1 = the last saved).
    #[arg(short = 'i', long = "itr", default_value_t = -1, allow_hyphen_values = true)]
    pub itr: i64,
    /// Use the deterministic action (SAC: the mean).
    #[arg(short = 'd', long = "deterministic")]
    pub deterministic: bool,
    /// The same numbers on every x86-64 machine, as `run --deterministic` (-d is taken by
    /// Spinning Up's deterministic action).
    #[arg(long = "deterministic-math")]
    pub deterministic_math: bool,
}

/// Spinning Up's `-nr` is a two-letter short flag, which clap cannot express.
fn normalise_args(args: Vec<String>) -> Vec<String> {
    let is_test_policy = args
        .iter()
        .any(|a| a == "test-policy" || a == "test_policy");
    args.into_iter()
        .map(|a| match a.as_str() {
            "-nr" if is_test_policy => "--norender".to_string(),
            "test_policy" => "test-policy".to_string(),
            _ => a,
        })
        .collect()
}

/// Parse the process arguments and run; returns the exit code.
pub fn main() -> i32 {
    // Output piped into `head` or `less`: end quietly when the reader goes away, as other
    // command-line tools do, instead of failing on the next print.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of a signal has no other effect.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let args = normalise_args(std::env::args().collect());
    let cli = match Cli::try_parse_from(args) {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    #[cfg(feature = "gymnasium")]
    crate::env::gym::set_verbose(cli.verbose);
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            if e.downcast_ref::<UsageError>().is_some() {
                eprintln!("error: {e}");
                2
            } else {
                eprintln!("error: {e:#}");
                1
            }
        }
    }
}

fn dispatch(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        None => {
            use std::io::IsTerminal;
            if !(std::io::stdin().is_terminal() && std::io::stdout().is_terminal()) {
                return Err(anyhow::Error::new(UsageError(
                    "the tutor's screens need an interactive terminal; in scripts use the subcommands (see `spinup-tutor --help`)".into(),
                )));
            }
            crate::tui::run()?;
            Ok(0)
        }
        Some(Command::Run { args })
            if matches!(args.first().map(String::as_str), Some("--help" | "-h")) =>
        {
            print!("{}", crate::run::overview_text());
            Ok(0)
        }
        Some(Command::Run { mut args }) => {
            // `--verbose` is the tutor's flag, not a hyperparameter: take it wherever it is.
            let before = args.len();
            args.retain(|a| a != "--verbose");
            if args.len() != before {
                #[cfg(feature = "gymnasium")]
                crate::env::gym::set_verbose(true);
            }
            let cmd = crate::run::parse_run_args(&args)?;
            if cmd.help {
                print!("{}", crate::run::help_text(&cmd.algo)?);
                return Ok(0);
            }
            crate::run::run_command(&cmd)?;
            Ok(0)
        }
        Some(Command::Plot(args)) => {
            let written = crate::plot::plot(&args)
                .map_err(|e| anyhow::Error::new(UsageError(format!("{e:#}"))))?;
            for p in written {
                println!("wrote {}", p.display());
            }
            Ok(0)
        }
        Some(Command::TestPolicy(args)) => test_policy(&args),
        Some(Command::Doctor { data_dir }) => {
            print!("{}", crate::doctor::doctor_report(&data_dir));
            Ok(0)
        }
        Some(Command::Check(args)) => Ok(crate::grade::check(&args)),
        Some(Command::List) => Ok(crate::grade::list()),
        Some(Command::Hint { id }) => Ok(crate::grade::hint(&id)),
        Some(Command::Reset { id, yes }) => Ok(crate::grade::reset(&id, yes)),
        Some(Command::Solution { id, force }) => Ok(crate::grade::solution(&id, force)),
    }
}

fn test_policy(args: &TestPolicyArgs) -> anyhow::Result<i32> {
    use crate::algos::policy::{load_policy, run_policy};
    let usage = |e: anyhow::Error| anyhow::Error::new(UsageError(format!("{e:#}")));
    if args.episodes == 0 {
        return Err(usage(anyhow::anyhow!(
            "-n/--episodes 0 runs nothing: give 1 or more episodes"
        )));
    }
    crate::nn::det::simd_override().map_err(|m| anyhow::Error::new(UsageError(m)))?;
    if args.deterministic_math {
        crate::nn::set_deterministic(true);
    }
    let policy = load_policy(&args.fpath, args.itr).map_err(usage)?;
    let mut env = crate::env::make(policy.env_id()).map_err(|e| usage(e.into()))?;
    policy.check_env(env.as_ref()).map_err(usage)?;
    let mut out = std::io::stdout();
    run_policy(
        env.as_mut(),
        &policy,
        args.len,
        args.episodes,
        !args.norender,
        args.deterministic,
        &mut out,
    )?;
    Ok(0)
}
