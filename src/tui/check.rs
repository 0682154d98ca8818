//! Checking an exercise from the TUI: `spinup-tutor check ID --json` in a child process.
//!
//! The checker writes one JSON event per line on its standard output (see
//! [`crate::grade::events`]). Two threads read the child's stdout and stderr line by line and
//! send each line to the app as a [`CheckMsg`]; [`Check::take_line`] turns them into
//! [`Item`]s for the output pane (build output keeps any ANSI colours, see [`super::ansi`]),
//! epoch rows for the learning curves, questions, and the verdict. Questions (2.1, 2.2) are
//! answered by writing the choice to the child's standard input, as the protocol says.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::Sender;
use std::time::Instant;

use ratatui::style::Style;
use ratatui::text::Line;

use super::ansi;
use super::grading::{self, Event};
pub use super::msg::{CheckLine, CheckMsg};
use super::msg::{Msg, WORKER_PREFIX};
use super::series::{self, Row};

/// One named test of the check.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckResult {
    pub name: String,
    pub passed: bool,
    pub message: String,
}

/// One entry of the output pane, in the order the checker reported it.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// A line of cargo's or the program's output, styled from its ANSI codes.
    Text(Line<'static>),
    /// What the check is about (the `start` event).
    Title {
        title: String,
        detail: String,
    },
    /// A new stage of the check.
    Section(String),
    Info(String),
    Result(CheckResult),
    /// A figure was written.
    Plot {
        path: String,
        title: String,
    },
    /// A training run starts.
    Run {
        run: String,
        env: String,
        epochs: usize,
    },
}

/// A question asked by the checker, and the answer once given.
#[derive(Debug, Clone, PartialEq)]
pub struct Question {
    pub id: usize,
    pub question: String,
    pub choices: Vec<String>,
    /// `(choice, correct, message)` from the checker's `answer` event.
    pub answer: Option<(Option<usize>, bool, String)>,
}

/// Where a check is.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckState {
    Running,
    /// The process ended with this exit code (`None`: killed by a signal).
    Exited(Option<i32>),
    /// The process could not be started.
    NotStarted(String),
}

/// The latest check of one exercise.
pub struct Check {
    pub id: String,
    pub generation: u64,
    pub items: Vec<Item>,
    /// The style in force at the end of the last text line (ANSI styles may span lines).
    carry: Style,
    /// Epoch rows of each training run, in the order the runs started.
    pub runs: Vec<(String, Vec<Row>)>,
    pub questions: Vec<Question>,
    /// `Some((passed, message))` once the checker has decided.
    pub verdict: Option<(bool, String)>,
    pub state: CheckState,
    child: Option<Child>,
    stdin: Option<ChildStdin>,
    pub started: Instant,
}

impl Check {
    /// A check with no process, fed by [`Check::take_line`].
    pub fn new(id: &str, generation: u64) -> Check {
        Check {
            id: id.to_string(),
            generation,
            items: Vec::new(),
            carry: Style::default(),
            runs: Vec::new(),
            questions: Vec::new(),
            verdict: None,
            state: CheckState::Running,
            child: None,
            stdin: None,
            started: Instant::now(),
        }
    }

    /// A finished check made from lines of `check --json` output (tests and fixtures).
    pub fn from_lines<S: AsRef<str>>(id: &str, lines: &[S]) -> Check {
        let mut c = Check::new(id, 0);
        for l in lines {
            c.take_line(l.as_ref());
        }
        c.state = CheckState::Exited(Some(i32::from(!c.passed())));
        c
    }

    /// Start `EXE check ID --json`; its output arrives through `tx`. With `colour`, cargo is
    /// asked for coloured messages (`CARGO_TERM_COLOR=always`).
    /// Start `spinup-tutor check ID --json` (with `--env ENV` when given).
    pub fn start(
        exe: &Path,
        id: &str,
        env: Option<&str>,
        generation: u64,
        colour: bool,
        tx: Sender<Msg>,
    ) -> Check {
        let mut check = Check::new(id, generation);
        let mut cmd = Command::new(exe);
        cmd.args(grading::check_args(id, env))
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        if colour {
            cmd.env("CARGO_TERM_COLOR", "always");
        } else {
            cmd.env("NO_COLOR", "1");
        }
        match cmd.spawn() {
            Err(e) => {
                check.state = CheckState::NotStarted(format!(
                    "could not run {} {}: {e}",
                    exe.display(),
                    grading::check_args(id, env).join(" ")
                ));
            }
            Ok(mut child) => {
                if let Some(out) = child.stdout.take() {
                    forward(out, id, generation, false, tx.clone());
                }
                if let Some(err) = child.stderr.take() {
                    forward(err, id, generation, true, tx);
                }
                check.stdin = child.stdin.take();
                check.child = Some(child);
            }
        }
        check
    }

    pub fn is_running(&self) -> bool {
        self.state == CheckState::Running
    }

    pub fn passed(&self) -> bool {
        self.verdict.as_ref().is_some_and(|(p, _)| *p)
    }

    /// Stop the check now.
    pub fn kill(&mut self) {
        self.stdin = None;
        if let Some(child) = self.child.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
            self.child = None;
            self.state = CheckState::Exited(None);
        }
    }

    /// Notice whether the process ended. Returns whether the state changed.
    pub fn poll_exit(&mut self) -> bool {
        let Some(child) = self.child.as_mut() else {
            return false;
        };
        match child.try_wait() {
            Ok(Some(status)) => {
                self.child = None;
                self.stdin = None;
                self.state = CheckState::Exited(status.code());
                true
            }
            Ok(None) => false,
            Err(e) => {
                self.child = None;
                self.stdin = None;
                self.state = CheckState::NotStarted(format!("lost the check process: {e}"));
                true
            }
        }
    }

    /// The question waiting for an answer, if any.
    pub fn open_question(&self) -> Option<&Question> {
        self.questions.last().filter(|q| q.answer.is_none())
    }

    /// Answer the open question with choice `choice` (0-based) on the child's standard input.
    pub fn answer(&mut self, choice: usize) -> Result<(), String> {
        let Some(q) = self.open_question() else {
            return Err("there is no question to answer".to_string());
        };
        if choice >= q.choices.len() {
            return Err(format!("choose 1 to {}", q.choices.len()));
        }
        let Some(stdin) = self.stdin.as_mut() else {
            return Err("the check is not running any more".to_string());
        };
        let line = format!("{{\"answer\": {choice}}}\n");
        stdin
            .write_all(line.as_bytes())
            .and_then(|_| stdin.flush())
            .map_err(|e| format!("could not send the answer: {e}"))
    }

    /// Take a message from the reader threads.
    pub fn take(&mut self, m: CheckMsg) {
        if m.generation != self.generation {
            return;
        }
        match m.what {
            CheckLine::Stdout(line) => self.take_line(&line),
            CheckLine::Stderr(line) => self.push_text(&line),
            CheckLine::Eof => {}
        }
    }

    /// One line of the checker's standard output: a JSON event, or text.
    pub fn take_line(&mut self, line: &str) {
        let Some(event) = Event::parse(line) else {
            self.push_text(line);
            return;
        };
        match event {
            Event::Start {
                title,
                detail,
                exercise,
            } => self.items.push(Item::Title {
                title: format!("Exercise {exercise}: {title}"),
                detail,
            }),
            Event::Build { line } | Event::Output { line } => self.push_text(&line),
            Event::Section { title } => self.items.push(Item::Section(title)),
            Event::Check {
                name,
                passed,
                message,
            } => self.items.push(Item::Result(CheckResult {
                name,
                passed,
                message,
            })),
            Event::Info { message } => self.items.push(Item::Info(message)),
            Event::RunStart {
                run, env, epochs, ..
            } => {
                if !self.runs.iter().any(|(r, _)| *r == run) {
                    self.runs.push((run.clone(), Vec::new()));
                }
                self.items.push(Item::Run { run, env, epochs });
            }
            Event::Epoch { run, row } => match self.runs.iter_mut().find(|(r, _)| *r == run) {
                Some((_, rows)) => rows.push(row.0),
                None => self.runs.push((run, vec![row.0])),
            },
            Event::Plot { path, title } => self.items.push(Item::Plot { path, title }),
            Event::Question {
                id,
                question,
                choices,
            } => {
                // A question asked again (after an unreadable answer) replaces itself.
                if self
                    .questions
                    .last()
                    .is_some_and(|q| q.id == id && q.answer.is_none())
                {
                    self.questions.pop();
                }
                self.questions.push(Question {
                    id,
                    question,
                    choices,
                    answer: None,
                });
            }
            Event::Answer {
                id,
                choice,
                correct,
                message,
            } => {
                if let Some(q) = self.questions.iter_mut().rev().find(|q| q.id == id) {
                    q.answer = Some((choice, correct, message));
                }
            }
            Event::Verdict { passed, message } => self.verdict = Some((passed, message)),
        }
    }

    /// Add text (possibly with ANSI colours) to the output pane.
    pub fn push_text(&mut self, text: &str) {
        for l in text.split('\n') {
            let (line, style) = ansi::parse_line_from(l, self.carry);
            self.carry = style;
            self.items.push(Item::Text(line));
        }
        // Keep memory bounded on very chatty builds.
        const MAX_ITEMS: usize = 5000;
        if self.items.len() > MAX_ITEMS {
            let extra = self.items.len() - MAX_ITEMS;
            self.items.drain(..extra);
        }
    }

    /// Epochs received over all runs.
    pub fn epochs(&self) -> usize {
        self.runs.iter().map(|(_, r)| r.len()).sum()
    }

    /// The learning curves: Performance against TotalEnvInteracts, one per run.
    pub fn curves(&self) -> Vec<crate::plot::Curve> {
        self.runs
            .iter()
            .map(|(name, rows)| {
                let points = rows
                    .iter()
                    .enumerate()
                    .filter_map(|(i, r)| {
                        let x = series::value(r, series::X_AXIS).unwrap_or((i + 1) as f64);
                        Some((x, series::performance(r)?))
                    })
                    .filter(|(x, y)| x.is_finite() && y.is_finite())
                    .collect();
                crate::plot::Curve::new(name.clone(), points)
            })
            .filter(|c| !c.points.is_empty())
            .collect()
    }

    /// One line of status.
    pub fn summary(&self) -> String {
        match (&self.verdict, &self.state) {
            (Some((p, m)), _) => format!("{} {}", verdict_word(*p), verdict_text(m)),
            (None, CheckState::Running) if self.open_question().is_some() => {
                "a question is waiting for your answer (1, 2, 3 …)".to_string()
            }
            (None, CheckState::Running) => {
                format!("checking… {}s", self.started.elapsed().as_secs())
            }
            (None, CheckState::Exited(Some(0))) => "finished".to_string(),
            (None, CheckState::Exited(Some(c))) => format!("the check stopped (exit code {c})"),
            (None, CheckState::Exited(None)) => "the check was stopped".to_string(),
            (None, CheckState::NotStarted(e)) => e.clone(),
        }
    }
}

/// `PASSED` or `NOT YET`.
pub fn verdict_word(passed: bool) -> &'static str {
    if passed {
        "PASSED"
    } else {
        "NOT YET"
    }
}

/// A verdict's message without the `PASSED:` / `NOT YET:` the grader may start it with.
pub fn verdict_text(message: &str) -> &str {
    let m = message.trim_start();
    for word in ["PASSED", "NOT YET"] {
        if let Some(rest) = m.strip_prefix(word) {
            return rest.trim_start_matches([':', ' ', '.', '-', '—']);
        }
    }
    m
}

/// Read a stream line by line in a thread and send the lines to the app.
fn forward<R: Read + Send + 'static>(
    stream: R,
    id: &str,
    generation: u64,
    is_err: bool,
    tx: Sender<Msg>,
) {
    let id = id.to_string();
    let _ = std::thread::Builder::new()
        .name(format!("{WORKER_PREFIX}-check-{id}"))
        .spawn(move || {
            let mut reader = BufReader::new(stream);
            let mut buf = Vec::new();
            loop {
                buf.clear();
                match reader.read_until(b'\n', &mut buf) {
                    Ok(0) | Err(_) => break,
                    Ok(_) => {
                        let text = String::from_utf8_lossy(&buf);
                        let text = text.trim_end_matches(['\n', '\r']).to_string();
                        let what = if is_err {
                            CheckLine::Stderr(text)
                        } else {
                            CheckLine::Stdout(text)
                        };
                        let msg = CheckMsg {
                            id: id.clone(),
                            generation,
                            what,
                        };
                        if tx.send(Msg::Check(msg)).is_err() {
                            break;
                        }
                    }
                }
            }
            let _ = tx.send(Msg::Check(CheckMsg {
                id,
                generation,
                what: CheckLine::Eof,
            }));
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn events_become_items_runs_questions_and_a_verdict() {
        let c = Check::from_lines(
            "2.1",
            &[
                r#"{"type":"start","exercise":"2.1","title":"Value function fitting in TRPO","detail":"d"}"#,
                "   Compiling x (not JSON)",
                r#"{"type":"build","line":"\u001b[32mok\u001b[0m"}"#,
                r#"{"type":"run_start","run":"v0 s0","env":"CartPole-v1","epochs":2,"columns":[]}"#,
                r#"{"type":"epoch","run":"v0 s0","row":{"Epoch":0,"AverageEpRet":10,"TotalEnvInteracts":100}}"#,
                r#"{"type":"epoch","run":"v0 s0","row":{"Epoch":1,"AverageEpRet":null,"TotalEnvInteracts":200}}"#,
                r#"{"type":"check","name":"shape","passed":true,"message":"[4]"}"#,
                r#"{"type":"question","id":0,"question":"q?","choices":["a","b"]}"#,
                r#"{"type":"answer","id":0,"choice":1,"correct":true,"message":"because"}"#,
                r#"{"type":"verdict","passed":true,"message":"PASSED"}"#,
            ],
        );
        assert!(
            matches!(&c.items[0], Item::Title { title, .. } if title.starts_with("Exercise 2.1"))
        );
        assert!(
            matches!(&c.items[1], Item::Text(l) if l.spans[0].content == "   Compiling x (not JSON)")
        );
        assert!(
            matches!(&c.items[2], Item::Text(l) if l.spans[0].style.fg == Some(ratatui::style::Color::Green))
        );
        assert_eq!(c.epochs(), 2);
        // The NaN performance of epoch 1 is left out of the curve.
        assert_eq!(c.curves()[0].points, vec![(100.0, 10.0)]);
        assert_eq!(
            c.questions[0].answer,
            Some((Some(1), true, "because".into()))
        );
        assert!(c.open_question().is_none());
        assert!(c.passed());
        assert_eq!(c.state, CheckState::Exited(Some(0)));
    }
}
