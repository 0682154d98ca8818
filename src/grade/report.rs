//! What every grader shares: the grading request, running the learner's code without letting a
//! panic escape, the exercise binaries' `serve` loop, and the terminal rendering of events.

use std::collections::HashMap;
use std::io::{IsTerminal as _, Write as _};
use std::sync::Mutex;

use candle_core::{DType, Tensor};
use serde::{Deserialize, Serialize};

use super::events::{Event, Outcome, Reporter, Row};

/// The environment variable through which `spinup-tutor check` hands the request to an
/// exercise binary (as JSON). Without it the binary grades itself and prints for a person.
pub const REQUEST_VAR: &str = "SPINUP_GRADE_REQUEST";

/// What `spinup-tutor check` asks an exercise binary to do.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Request {
    /// Seed of the random test data and of the training runs.
    pub seed: u64,
    /// Environment for the training runs (`--env`); `None` picks the default.
    pub env: Option<String>,
    /// Only the quick checks, without training runs (used by the test-suite).
    pub quick: bool,
    /// Set when the binary is the worked solution (`--use-soln`); only changes wording.
    pub use_soln: bool,
}

impl Request {
    /// The request from [`REQUEST_VAR`], or, when the binary is started by hand
    /// (`cargo run --release --bin exercise1_1 -- --seed 3`), from its arguments.
    pub fn from_env() -> (Request, bool) {
        if let Some(json) = std::env::var_os(REQUEST_VAR) {
            let req = serde_json::from_str(&json.to_string_lossy()).unwrap_or_default();
            return (req, true);
        }
        let mut req = Request::default();
        let args: Vec<String> = std::env::args().skip(1).collect();
        let mut i = 0;
        while i < args.len() {
            match (args[i].as_str(), args.get(i + 1)) {
                ("--seed", Some(v)) => {
                    req.seed = v.parse().unwrap_or(0);
                    i += 1;
                }
                ("--env", Some(v)) => {
                    req.env = Some(v.clone());
                    i += 1;
                }
                ("--quick", _) => req.quick = true,
                _ => {}
            }
            i += 1;
        }
        (req, false)
    }
}

/// The message and place of the last panic, kept by the hook that [`serve`] installs.
static LAST_PANIC: Mutex<Option<String>> = Mutex::new(None);

/// Run `f`, turning a panic into an `Err` with its message (and place, inside `serve`).
///
/// The learner's code is always called through this, so an `unwrap()` or an index out of
/// range in it becomes a failed check with a message instead of a crash.
pub fn guard<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(v) => Ok(v),
        Err(payload) => {
            let msg = if let Some(s) = payload.downcast_ref::<&str>() {
                s.to_string()
            } else if let Some(s) = payload.downcast_ref::<String>() {
                s.clone()
            } else {
                "a panic without a message".to_string()
            };
            let place = LAST_PANIC.lock().ok().and_then(|mut p| p.take());
            Err(match place {
                Some(p) => format!("panicked: {p}"),
                None => format!("panicked: {}", without_backtrace(&msg)),
            })
        }
    }
}

/// Call the learner's code: a panic or an `Err` both become `Err(message)`.
pub fn call<T>(f: impl FnOnce() -> candle_core::Result<T>) -> Result<T, String> {
    match guard(f) {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(e)) => Err(format!("returned an error: {}", first_line(&e.to_string()))),
        Err(msg) => Err(msg),
    }
}

/// The first line of an error message (candle may append a backtrace).
pub use crate::text::first_line;

/// `s` without a backtrace: candle appends one to its errors when `RUST_BACKTRACE` is set (so a
/// panic on `unwrap()` of such an error carries it too), and the frames (`   0: candle_core::…`)
/// mean nothing to a learner. Everything from the first frame line (or a `stack backtrace:`
/// line) on is dropped, along with the blank lines before it.
pub fn without_backtrace(s: &str) -> String {
    let is_frame = |l: &str| {
        let t = l.trim_start();
        let digits = t.bytes().take_while(u8::is_ascii_digit).count();
        (digits > 0 && t[digits..].starts_with(": ")) || t.starts_with("stack backtrace:")
    };
    let kept: Vec<&str> = s.lines().take_while(|l| !is_frame(l)).collect();
    kept.join("\n").trim_end().to_string()
}

fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        let msg = if let Some(s) = info.payload().downcast_ref::<&str>() {
            s.to_string()
        } else if let Some(s) = info.payload().downcast_ref::<String>() {
            s.clone()
        } else {
            "a panic without a message".to_string()
        };
        let msg = without_backtrace(&msg);
        let text = match info.location() {
            Some(l) => format!("'{msg}' at {}:{}", l.file(), l.line()),
            None => format!("'{msg}'"),
        };
        if let Ok(mut p) = LAST_PANIC.lock() {
            *p = Some(text);
        }
    }));
}

/// The main loop of an exercise binary: read the request, grade, report, exit (0 passed,
/// 1 not yet). `grade` gets the request and the reporter and returns the outcome.
pub fn serve(exercise: &str, grade: impl FnOnce(&Request, &Reporter) -> Outcome) -> ! {
    let (req, from_tutor) = Request::from_env();
    install_panic_hook();
    let reporter = if from_tutor {
        Reporter::json_stdout()
    } else {
        let mut term = Terminal::for_stdout();
        Reporter::new(move |e| term.render(e))
    };
    if !from_tutor {
        reporter.info(format!(
            "grading exercise {exercise} directly; `spinup-tutor check {exercise}` does the same and records your progress"
        ));
    }
    let outcome = guard(|| grade(&req, &reporter))
        .unwrap_or_else(|msg| Outcome::fail(format!("the check stopped: the program {msg}")));
    let passed = outcome.passed;
    reporter.emit(Event::Verdict {
        passed,
        message: outcome.message,
    });
    std::process::exit(if passed { 0 } else { 1 })
}

// ---------------------------------------------------------------------------------------------
// Numbers and tensors
// ---------------------------------------------------------------------------------------------

/// `|got - want| <= atol + rtol * |want|`, and both finite (or both the same infinity).
pub fn close(got: f64, want: f64, rtol: f64, atol: f64) -> bool {
    if !got.is_finite() || !want.is_finite() {
        return got == want;
    }
    (got - want).abs() <= atol + rtol * want.abs()
}

/// A tensor's values as f64, flattened.
pub fn values(t: &Tensor) -> candle_core::Result<Vec<f64>> {
    t.flatten_all()?.to_dtype(DType::F64)?.to_vec1::<f64>()
}

/// `[4, 1]`, or `[]` for a scalar.
pub fn shape_str(dims: &[usize]) -> String {
    format!("{dims:?}")
}

/// A short list of numbers for a message: `[0.1235, -2.5]`, cut after `max` values.
pub fn short_list(xs: &[f64], max: usize) -> String {
    let mut parts: Vec<String> = xs.iter().take(max).map(|x| format_num(*x)).collect();
    if xs.len() > max {
        parts.push(format!("... ({} values)", xs.len()));
    }
    format!("[{}]", parts.join(", "))
}

/// A number in at most 7 significant digits.
pub fn format_num(x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    if x != 0.0 && (x.abs() >= 1e6 || x.abs() < 1e-3) {
        format!("{x:.4e}")
    } else {
        let s = format!("{x:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_string()
        } else {
            s.to_string()
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Terminal rendering
// ---------------------------------------------------------------------------------------------

/// ANSI styles, or nothing without colour.
struct Style {
    colour: bool,
}

impl Style {
    fn paint(&self, code: &str, s: &str) -> String {
        if self.colour {
            format!("\x1b[{code}m{s}\x1b[0m")
        } else {
            s.to_string()
        }
    }
    fn bold(&self, s: &str) -> String {
        self.paint("1", s)
    }
    fn dim(&self, s: &str) -> String {
        self.paint("2", s)
    }
    fn green(&self, s: &str) -> String {
        self.paint("32", s)
    }
    fn red(&self, s: &str) -> String {
        self.paint("31", s)
    }
    fn yellow(&self, s: &str) -> String {
        self.paint("33", s)
    }
}

/// Renders events for a person, on stdout.
pub struct Terminal {
    style: Style,
    /// The columns of each training run's table.
    tables: HashMap<String, Vec<String>>,
    /// The run whose table was printed last (its header is repeated when runs alternate).
    last_run: Option<String>,
}

/// Width of one column of an epoch table.
const COL: usize = 12;

impl Terminal {
    pub fn new(colour: bool) -> Terminal {
        Terminal {
            style: Style { colour },
            tables: HashMap::new(),
            last_run: None,
        }
    }

    /// Colour when stdout is a terminal and `NO_COLOR` is not set.
    pub fn for_stdout() -> Terminal {
        Terminal::new(std::io::stdout().is_terminal() && std::env::var_os("NO_COLOR").is_none())
    }

    pub fn render(&mut self, e: &Event) {
        let text = self.format(e);
        if !text.is_empty() {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{text}");
            let _ = out.flush();
        }
    }

    /// The text printed for an event (without the final newline; empty for nothing).
    pub fn format(&mut self, e: &Event) -> String {
        let s = &self.style;
        match e {
            Event::Start {
                exercise,
                title,
                detail,
            } => {
                let mut t = s.bold(&format!("Exercise {exercise}: {title}"));
                if !detail.is_empty() {
                    t.push('\n');
                    t.push_str(&indent(detail, "  "));
                }
                t
            }
            Event::Build { line } => line.clone(),
            Event::Section { title } => {
                self.last_run = None;
                format!("\n{}", s.bold(title))
            }
            Event::Check {
                name,
                passed,
                message,
            } => {
                let mark = if *passed {
                    s.green("  ✓")
                } else {
                    s.red("  ✗")
                };
                let mut t = format!("{mark} {name}");
                if !message.is_empty() {
                    if *passed {
                        t.push_str(&s.dim(&format!("  ({message})")));
                    } else {
                        t.push('\n');
                        t.push_str(&indent(message, "      "));
                    }
                }
                t
            }
            Event::Info { message } => indent(message, "  "),
            Event::Output { line } => format!("  {} {line}", s.dim("|")),
            Event::RunStart {
                run,
                env,
                epochs,
                columns,
            } => {
                self.tables.insert(run.clone(), columns.clone());
                self.last_run = Some(run.clone());
                format!(
                    "\n  {} on {env}, {epochs} epochs\n{}",
                    s.bold(run),
                    self.header(columns)
                )
            }
            Event::Epoch { run, row } => {
                let Some(columns) = self.tables.get(run).cloned() else {
                    // A run without a table (several runs of an experiment at once): one line.
                    let mut parts = Vec::new();
                    for key in ["AverageEpRet", "AverageTestEpRet", "Time"] {
                        if let Some(v) = row.get(key) {
                            parts.push(format!("{key} {}", crate::logx::format_g(v)));
                        }
                    }
                    let epoch = row
                        .get("Epoch")
                        .map(crate::logx::format_g)
                        .unwrap_or_default();
                    return format!("  {} epoch {epoch}: {}", s.dim(run), parts.join(", "));
                };
                let mut t = String::new();
                if self.last_run.as_deref() != Some(run.as_str()) {
                    t.push_str(&format!("  {}\n{}\n", s.bold(run), self.header(&columns)));
                    self.last_run = Some(run.clone());
                }
                let cells: Vec<String> = columns
                    .iter()
                    .map(|c| {
                        format!(
                            "{:>COL$}",
                            row.get(c).map(crate::logx::format_g).unwrap_or_default()
                        )
                    })
                    .collect();
                t.push_str(&format!("  {}", cells.join(" ")));
                t
            }
            Event::Plot { path, title } => format!("  {}: {path}", s.dim(title)),
            Event::Question {
                id,
                question,
                choices,
            } => {
                let mut t = format!(
                    "\n{} {}\n",
                    s.bold(&format!("Question {}.", id + 1)),
                    question
                );
                for (i, c) in choices.iter().enumerate() {
                    t.push_str(&format!("  {}) {}\n", (b'a' + i as u8) as char, c));
                }
                t.push_str(&s.dim(&format!(
                    "Your answer (a-{}): ",
                    (b'a' + choices.len().saturating_sub(1) as u8) as char
                )));
                // The prompt stays on its line: printed without a newline below.
                let mut out = std::io::stdout().lock();
                let _ = write!(out, "{t}");
                let _ = out.flush();
                String::new()
            }
            Event::Answer {
                correct, message, ..
            } => {
                let mark = if *correct {
                    s.green("  ✓ right.")
                } else {
                    s.yellow("  ✗ not quite.")
                };
                format!("{mark} {}", indent(message, "    ").trim_start())
            }
            Event::Verdict { passed, message } => {
                let word = if *passed {
                    s.green(&s.bold("PASSED"))
                } else {
                    s.yellow(&s.bold("NOT YET"))
                };
                format!("\n{word}  {message}")
            }
        }
    }

    fn header(&self, columns: &[String]) -> String {
        let cells: Vec<String> = columns
            .iter()
            .map(|c| format!("{:>COL$}", short_column(c)))
            .collect();
        self.style.dim(&format!("  {}", cells.join(" ")))
    }
}

/// Column names short enough for a 12-character cell.
fn short_column(c: &str) -> String {
    let s = c
        .replace("Average", "Avg")
        .replace("TotalEnvInteracts", "Steps");
    if s.len() > COL {
        s[..COL].to_string()
    } else {
        s
    }
}

fn indent(text: &str, prefix: &str) -> String {
    text.lines()
        .map(|l| format!("{prefix}{l}"))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The epoch row of the logger as an event row.
pub fn row_of(row: &[(String, f64)]) -> Row {
    Row(row.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guard_turns_panics_into_messages() {
        let r: Result<(), String> = guard(|| {
            let v: Vec<u8> = Vec::new();
            let _ = v[3];
        });
        let msg = r.unwrap_err();
        assert!(
            msg.contains("panicked") && msg.contains("index out of bounds"),
            "{msg}"
        );
        let e = call(|| -> candle_core::Result<()> {
            Err(candle_core::Error::Msg("not written yet\nmore".into()))
        })
        .unwrap_err();
        assert_eq!(e, "returned an error: not written yet");
    }

    #[test]
    fn backtraces_are_cut_from_messages() {
        let candle = "called `Result::unwrap()` on an `Err` value: shape mismatch in broadcast_sub, lhs: [4, 2], rhs: [2, 4]\n   0: candle_core::error::Error::bt\n   1: candle_core::shape::Shape::broadcast_shape_binary_op\n  13: __libc_start_call_main\n             at ./csu/../sysdeps/nptl/libc_start_call_main.h:58:16";
        assert_eq!(
            without_backtrace(candle),
            "called `Result::unwrap()` on an `Err` value: shape mismatch in broadcast_sub, lhs: [4, 2], rhs: [2, 4]"
        );
        assert_eq!(
            without_backtrace("boom\n\nstack backtrace:\n   0: main"),
            "boom"
        );
        let plain = "index out of bounds: the len is 3 but the index is 7\nsecond line";
        assert_eq!(without_backtrace(plain), plain);
    }

    #[test]
    fn numbers_format_compactly() {
        assert_eq!(format_num(1.5), "1.5");
        assert_eq!(format_num(-0.0000001), "-1.0000e-7");
        assert_eq!(format_num(2.0), "2");
        assert_eq!(short_list(&[1.0, 2.0, 3.0], 2), "[1, 2, ... (3 values)]");
        assert!(close(1.0, 1.0 + 1e-7, 1e-5, 1e-5));
        assert!(!close(f64::NAN, 1.0, 1e-5, 1e-5));
    }

    #[test]
    fn terminal_renders_checks_and_verdicts_without_colour() {
        let mut t = Terminal::new(false);
        let s = t.format(&Event::Check {
            name: "shape".into(),
            passed: false,
            message: "got [4, 1]".into(),
        });
        assert_eq!(s, "  ✗ shape\n      got [4, 1]");
        let s = t.format(&Event::Verdict {
            passed: true,
            message: "all good".into(),
        });
        assert!(s.contains("PASSED  all good"));
        t.format(&Event::RunStart {
            run: "ppo".into(),
            env: "E".into(),
            epochs: 2,
            columns: vec!["Epoch".into(), "AverageEpRet".into()],
        });
        let s = t.format(&Event::Epoch {
            run: "ppo".into(),
            row: Row(vec![("Epoch".into(), 1.0), ("AverageEpRet".into(), 12.5)]),
        });
        assert!(s.contains("12.50"), "{s}");
    }
}
