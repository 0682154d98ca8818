//! The messages the background threads send the app: rows and ends of training runs, lines of
//! exercise checks, and the answers of the blocking work the keys asked for
//! (`effects`). The checks (`check`) and the lab (`jobs`) both use them; neither needs
//! the other for it.

use super::effects::Outcome;
use super::series::Row;

/// Threads that work in the background are named with this prefix (the panic hook leaves the
/// terminal alone for them: their panics become a message instead).
pub const WORKER_PREFIX: &str = "spinup-run";

/// Messages from the background threads to the app.
pub enum Msg {
    /// A run finished an epoch.
    Row { exp: usize, run: usize, row: Row },
    /// A run returned (`Err`: its error message).
    Done {
        exp: usize,
        run: usize,
        result: Result<(), String>,
    },
    /// Output of an exercise check.
    Check(CheckMsg),
    /// The answer of blocking work run for a key ([`super::effects::Effect`]).
    Effect(Outcome),
}

/// A line of a check's output, or the end of one of its streams.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckMsg {
    pub id: String,
    /// Which check of this exercise the line belongs to (older checks' lines are ignored).
    pub generation: u64,
    pub what: CheckLine,
}

#[derive(Debug, Clone, PartialEq)]
pub enum CheckLine {
    Stdout(String),
    Stderr(String),
    /// A stream closed.
    Eof,
}

/// The message of a caught panic.
pub fn panic_text(panic: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = panic.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = panic.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".to_string()
    }
}
