//! The events of a check, and where they go.
//!
//! Every grader reports through a [`Reporter`]: one [`Event`] per thing it did or found. The
//! exercise binaries print them as JSON lines on stdout; `spinup-tutor check` reads those lines,
//! adds its own events (the build, the quiz, the final verdict) and either renders them for a
//! person or, with `--json`, prints every event as one JSON object per line for the TUI.
//!
//! # The JSON lines of `spinup-tutor check ID --json`
//!
//! Each line is one object with a `"type"` field; the other fields depend on the type.
//! Non-finite numbers are written as `null`.
//!
//! | `type` | fields | meaning |
//! | --- | --- | --- |
//! | `start` | `exercise`, `title`, `detail` | what is about to be checked (the first line) |
//! | `build` | `line` | one line of cargo's output while building the exercise (no colours) |
//! | `section` | `title` | a new stage of the check begins |
//! | `check` | `name`, `passed`, `message` | one test and its result; `message` says why it failed, or what was found |
//! | `info` | `message` | a note: what is happening, a setting chosen, a skipped step |
//! | `output` | `line` | a line the exercise program printed itself (e.g. the learner's `println!`) |
//! | `run_start` | `run`, `env`, `epochs`, `columns` | a training run starts; `columns` are the interesting columns of its epoch rows |
//! | `epoch` | `run`, `row` | one epoch of a training run; `row` maps column names (`Epoch`, `AverageEpRet`, ...) to numbers, in logger order |
//! | `plot` | `path`, `title` | a figure was written to `path` (PNG) |
//! | `question` | `id`, `question`, `choices` | a multiple-choice question; the answer is read from stdin as one line: the choice's number (1-based), its letter (`a`, `b`, ...), or `{"answer": N}` with N 0-based |
//! | `answer` | `id`, `choice`, `correct`, `message` | how the answer was taken (`choice` 0-based, `null` when none was given) |
//! | `verdict` | `passed`, `message` | the result (the last line); the exit code agrees: 0 passed, 1 not yet |
//!
//! Example:
//!
//! ```text
//! {"type":"start","exercise":"1.1","title":"Gaussian log-likelihood","detail":"..."}
//! {"type":"check","name":"batch 4 x dim 2, log_std [dim]","passed":false,"message":"..."}
//! {"type":"verdict","passed":false,"message":"NOT YET: 1 of 7 checks failed"}
//! ```

use std::io::Write as _;
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};

/// One epoch row, in the logger's column order. Serialised as a JSON object.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Row(pub Vec<(String, f64)>);

impl Row {
    pub fn get(&self, key: &str) -> Option<f64> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| *v)
    }
}

impl Serialize for Row {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            // JSON has no NaN: write null.
            m.serialize_entry(k, &v.is_finite().then_some(*v))?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for Row {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Row, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Row;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object of column names to numbers")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Row, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, Option<f64>>()? {
                    out.push((k, v.unwrap_or(f64::NAN)));
                }
                Ok(Row(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// Something a check did or found. See the module documentation for the JSON form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Event {
    Start {
        exercise: String,
        title: String,
        detail: String,
    },
    Build {
        line: String,
    },
    Section {
        title: String,
    },
    Check {
        name: String,
        passed: bool,
        message: String,
    },
    Info {
        message: String,
    },
    Output {
        line: String,
    },
    RunStart {
        run: String,
        env: String,
        epochs: usize,
        columns: Vec<String>,
    },
    Epoch {
        run: String,
        row: Row,
    },
    Plot {
        path: String,
        title: String,
    },
    Question {
        id: usize,
        question: String,
        choices: Vec<String>,
    },
    Answer {
        id: usize,
        choice: Option<usize>,
        correct: bool,
        message: String,
    },
    Verdict {
        passed: bool,
        message: String,
    },
}

impl Event {
    /// The event as one line of JSON (no newline).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|e| {
            format!("{{\"type\":\"info\",\"message\":\"unprintable event: {e}\"}}")
        })
    }

    /// Parse one line printed by an exercise binary: an event, or `None` for any other text.
    pub fn parse(line: &str) -> Option<Event> {
        let t = line.trim();
        if !t.starts_with('{') {
            return None;
        }
        serde_json::from_str(t).ok()
    }
}

type Sink = Box<dyn FnMut(&Event) + Send>;

/// Where a grader's events go. Cheap to clone; every clone feeds the same sink, so training
/// hooks on other threads can report too.
#[derive(Clone)]
pub struct Reporter {
    sink: Arc<Mutex<Sink>>,
}

impl Reporter {
    pub fn new(sink: impl FnMut(&Event) + Send + 'static) -> Reporter {
        Reporter {
            sink: Arc::new(Mutex::new(Box::new(sink))),
        }
    }

    /// Prints every event as one JSON line on stdout (what the exercise binaries do).
    pub fn json_stdout() -> Reporter {
        Reporter::new(|e| {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{}", e.to_json());
            let _ = out.flush();
        })
    }

    /// Keeps the events in a list (for tests and in-process callers).
    pub fn collecting() -> (Reporter, Arc<Mutex<Vec<Event>>>) {
        let events: Arc<Mutex<Vec<Event>>> = Arc::default();
        let e2 = Arc::clone(&events);
        let r = Reporter::new(move |e| {
            if let Ok(mut v) = e2.lock() {
                v.push(e.clone());
            }
        });
        (r, events)
    }

    /// Throws everything away.
    pub fn silent() -> Reporter {
        Reporter::new(|_| {})
    }

    pub fn emit(&self, event: Event) {
        // A poisoned lock means a sink panicked once; keep reporting through it anyway.
        let mut sink = match self.sink.lock() {
            Ok(s) => s,
            Err(p) => p.into_inner(),
        };
        sink(&event);
    }

    pub fn section(&self, title: impl Into<String>) {
        self.emit(Event::Section {
            title: title.into(),
        });
    }

    pub fn info(&self, message: impl Into<String>) {
        self.emit(Event::Info {
            message: message.into(),
        });
    }

    /// Report one check; returns `passed` so callers can write `ok &= r.check(...)`.
    pub fn check(&self, name: impl Into<String>, passed: bool, message: impl Into<String>) -> bool {
        self.emit(Event::Check {
            name: name.into(),
            passed,
            message: message.into(),
        });
        passed
    }

    pub fn pass(&self, name: impl Into<String>, message: impl Into<String>) -> bool {
        self.check(name, true, message)
    }

    pub fn fail(&self, name: impl Into<String>, message: impl Into<String>) -> bool {
        self.check(name, false, message)
    }
}

/// The result of grading one exercise.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub passed: bool,
    /// One line: why it passed or what to fix first.
    pub message: String,
}

impl Outcome {
    pub fn pass(message: impl Into<String>) -> Outcome {
        Outcome {
            passed: true,
            message: message.into(),
        }
    }

    pub fn fail(message: impl Into<String>) -> Outcome {
        Outcome {
            passed: false,
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_round_trip_through_json() {
        let events = vec![
            Event::Start {
                exercise: "1.1".into(),
                title: "t".into(),
                detail: "d".into(),
            },
            Event::Check {
                name: "shape".into(),
                passed: false,
                message: "[4, 1]".into(),
            },
            Event::Epoch {
                run: "r".into(),
                row: Row(vec![
                    ("Epoch".into(), 0.0),
                    ("AverageEpRet".into(), f64::NAN),
                    ("Time".into(), 1.5),
                ]),
            },
            Event::Question {
                id: 0,
                question: "q".into(),
                choices: vec!["a".into(), "b".into()],
            },
            Event::Answer {
                id: 0,
                choice: None,
                correct: false,
                message: "no answer".into(),
            },
            Event::Verdict {
                passed: true,
                message: "PASSED".into(),
            },
        ];
        for e in events {
            let line = e.to_json();
            assert!(!line.contains('\n'));
            let back = Event::parse(&line).expect("parses");
            match (&e, &back) {
                (Event::Epoch { row: a, .. }, Event::Epoch { row: b, .. }) => {
                    // NaN != NaN: compare the keys and the finite values.
                    assert_eq!(
                        a.0.iter().map(|(k, _)| k).collect::<Vec<_>>(),
                        b.0.iter().map(|(k, _)| k).collect::<Vec<_>>()
                    );
                    assert!(b.get("AverageEpRet").is_some_and(f64::is_nan));
                    assert_eq!(b.get("Time"), Some(1.5));
                }
                _ => assert_eq!(e, back),
            }
        }
    }

    #[test]
    fn json_uses_a_type_tag_and_keeps_row_order() {
        let e = Event::Epoch {
            run: "x".into(),
            row: Row(vec![("Epoch".into(), 3.0), ("AverageEpRet".into(), 2.0)]),
        };
        let j = e.to_json();
        assert!(j.starts_with(r#"{"type":"epoch""#), "{j}");
        assert!(
            j.find("Epoch\"").unwrap_or(0) < j.find("AverageEpRet").unwrap_or(0),
            "{j}"
        );
        assert_eq!(Event::parse("   Compiling foo"), None);
    }

    #[test]
    fn collecting_reporter_keeps_events_from_clones() {
        let (r, events) = Reporter::collecting();
        let r2 = r.clone();
        std::thread::spawn(move || r2.info("from a thread"))
            .join()
            .unwrap();
        assert!(r.check("c", true, ""));
        assert_eq!(events.lock().unwrap().len(), 2);
    }
}
