//! The course content: lessons, the key-papers list, and the checks that keep them consistent.
//!
//! The lessons are Markdown files in a `lessons/` folder, listed in order by `lessons/index.toml`;
//! `lessons/papers.toml` lists the key papers. This module finds that folder, loads everything,
//! and validates it: every formula must parse, every internal link must resolve, every quiz and
//! "try it" block must be well formed. The same checks run in `tests/lessons.rs`, so a broken
//! lesson fails the build instead of surprising a learner.
//!
//! # Where the lessons come from
//!
//! [`LessonSource::locate`] looks, in order, at:
//! 1. the folder named by the `SPINUP_LESSONS_DIR` environment variable;
//! 2. a `lessons/` folder next to the executable or up to four folders above it (so
//!    `target/debug/spinup-tutor` finds the checkout's `lessons/`);
//! 3. the `lessons/` folder of the source tree the binary was compiled from;
//! 4. a copy of the lessons embedded in the binary at build time (by `build.rs`), so a binary
//!    installed with `cargo install` works anywhere.
//!
//! Folders on disk win over the embedded copy so that edits to a lesson show up without a rebuild.

use std::collections::{BTreeSet, HashMap};
use std::fmt;
use std::path::{Path, PathBuf};

use pulldown_cmark::{CodeBlockKind, Event, HeadingLevel, Options, Parser, Tag, TagEnd};
use serde::Deserialize;

use crate::algos::registry::Actions;
use crate::math;

/// The algorithms a `tryit` block may run: those of the registry.
pub const TRYIT_ALGOS: &[&str] = &crate::algos::registry::NAMES;

/// The native environments whose action space is discrete.
pub const DISCRETE_ENVS: &[&str] = &[
    "CartPole-v1",
    "Acrobot-v1",
    "MountainCar-v0",
    "FrozenLake-v1",
    "FrozenLake8x8-v1",
    "CliffWalking-v1",
];

/// Gymnasium MuJoCo environments a `tryit` block may use (they need Python's `gymnasium`).
pub const MUJOCO_ENVS: &[&str] = &[
    "HalfCheetah-v5",
    "Hopper-v5",
    "Walker2d-v5",
    "Swimmer-v5",
    "Ant-v5",
    "InvertedPendulum-v5",
];

/// The exercise ids that `exercise:ID` links and `tryit` blocks may name: every exercise of
/// the track ([`crate::grade::EXERCISES`]).
pub fn exercise_ids() -> Vec<&'static str> {
    crate::grade::EXERCISES.iter().map(|e| e.id).collect()
}

/// How many entries the key-papers list has: the seed's 88, then 89-93 added for the
/// Foundations lesson.
pub const PAPER_COUNT: usize = 93;

/// Lessons that must end with a `## Check yourself` section holding at least three quizzes.
pub const LESSONS_WITH_QUIZZES: &[&str] = &[
    "rl1",
    "foundations",
    "rl2",
    "rl3",
    "vpg",
    "trpo",
    "ppo",
    "ddpg",
    "td3",
    "sac",
];

/// Command-line flags a `tryit` block's `args` may use (those of `spinup-tutor run`).
pub const TRYIT_FLAGS: &[&str] = &[
    "epochs",
    "steps_per_epoch",
    "seed",
    "hid",
    "act",
    "gamma",
    "lam",
    "pi_lr",
    "vf_lr",
    "q_lr",
    "lr",
    "clip_ratio",
    "target_kl",
    "train_pi_iters",
    "train_v_iters",
    "max_ep_len",
    "exp_name",
    "polyak",
    "batch_size",
    "start_steps",
    "update_after",
    "update_every",
    "act_noise",
    "target_noise",
    "noise_clip",
    "policy_delay",
    "alpha",
    "replay_size",
    "num_test_episodes",
    "save_freq",
    "delta",
    "damping_coeff",
    "cg_iters",
    "backtrack_iters",
    "backtrack_coeff",
    "algo",
    "cpu",
    // The Foundations lesson's algorithms (value_iteration, policy_iteration, q_learning,
    // sarsa, dqn).
    "tol",
    "max_sweeps",
    "max_iters",
    "eval_episodes",
    "test_episodes",
    "epsilon_start",
    "epsilon_end",
    "epsilon_decay_steps",
    "epsilon_decay_frac",
    "target_update_every",
    "loss",
    "double",
];

/// Every `lessons/*.md` of the checkout, sorted: for tests that go over all lessons.
#[cfg(test)]
pub fn markdown_files_for_tests() -> Vec<std::path::PathBuf> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    files.sort();
    files
}

/// The Markdown extensions lessons use: CommonMark plus tables and `$` maths.
pub fn markdown_options() -> Options {
    Options::ENABLE_TABLES | Options::ENABLE_MATH
}

// ---------------------------------------------------------------------------------------------
// Errors and problems
// ---------------------------------------------------------------------------------------------

/// Loading failed so badly that there is no course to show.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path} is not valid: {message}")]
    Invalid { path: String, message: String },
    #[error("{0}")]
    NotFound(String),
}

/// Something wrong in the course content, with where it is. `line` is 1-based; 0 means the whole
/// file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    pub file: String,
    pub line: usize,
    pub message: String,
}

impl Problem {
    fn new(file: &str, line: usize, message: impl Into<String>) -> Problem {
        Problem {
            file: file.to_string(),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}:{}: {}", self.file, self.line, self.message)
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Where lessons live
// ---------------------------------------------------------------------------------------------

// `build.rs` writes this file: `EMBEDDED_LESSONS`, a list of (file name, contents).
include!(concat!(env!("OUT_DIR"), "/embedded_lessons.rs"));

/// Where lesson files are read from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LessonSource {
    /// A folder on disk.
    Dir(PathBuf),
    /// The copy compiled into the binary.
    Embedded,
}

impl LessonSource {
    /// Find the lessons (see the module documentation for the search order).
    pub fn locate() -> LessonSource {
        if let Some(dir) = std::env::var_os("SPINUP_LESSONS_DIR") {
            return LessonSource::Dir(PathBuf::from(dir));
        }
        if let Some(dir) = std::env::current_exe()
            .ok()
            .and_then(|exe| exe.parent().map(Path::to_path_buf))
            .and_then(|dir| find_lessons_near(&dir))
        {
            return LessonSource::Dir(dir);
        }
        let compiled = Path::new(env!("CARGO_MANIFEST_DIR")).join("lessons");
        if compiled.join("index.toml").is_file() {
            return LessonSource::Dir(compiled);
        }
        LessonSource::Embedded
    }

    /// The contents of one file, or `None` if it does not exist.
    pub fn read(&self, name: &str) -> Result<Option<String>, LoadError> {
        match self {
            LessonSource::Dir(dir) => {
                let path = dir.join(name);
                match std::fs::read_to_string(&path) {
                    Ok(text) => Ok(Some(text)),
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
                    Err(e) => Err(LoadError::Io {
                        path: path.display().to_string(),
                        source: e,
                    }),
                }
            }
            LessonSource::Embedded => Ok(EMBEDDED_LESSONS
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, text)| text.to_string())),
        }
    }

    /// A short description for messages ("lessons in /path" or "built-in lessons").
    pub fn describe(&self) -> String {
        match self {
            LessonSource::Dir(dir) => format!("lessons in {}", dir.display()),
            LessonSource::Embedded => "the lessons built into this binary".to_string(),
        }
    }
}

/// A `lessons/` folder (holding an `index.toml`) in `start` or up to four folders above it.
fn find_lessons_near(start: &Path) -> Option<PathBuf> {
    start.ancestors().take(5).find_map(|dir| {
        let candidate = dir.join("lessons");
        candidate.join("index.toml").is_file().then_some(candidate)
    })
}

// ---------------------------------------------------------------------------------------------
// The course
// ---------------------------------------------------------------------------------------------

/// One entry of `index.toml`.
#[derive(Debug, Clone, Deserialize, PartialEq, Eq)]
#[serde(deny_unknown_fields)]
pub struct IndexEntry {
    pub id: String,
    pub file: String,
    pub title: String,
    pub group: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct IndexFile {
    lesson: Vec<IndexEntry>,
}

/// A lesson: its index entry and its Markdown text (`None` if the file does not exist yet).
#[derive(Debug, Clone)]
pub struct Lesson {
    pub entry: IndexEntry,
    pub text: Option<String>,
    /// The right choice of each quiz of the lesson, in order (`None` for a quiz that does not
    /// parse): what progress counts right answers against.
    pub quiz_key: Vec<Option<usize>>,
}

impl Lesson {
    /// A lesson from its index entry and text; the quiz answer key is read from the text.
    pub fn new(entry: IndexEntry, text: Option<String>) -> Lesson {
        let quiz_key = text.as_deref().map(quiz_key).unwrap_or_default();
        Lesson {
            entry,
            text,
            quiz_key,
        }
    }
}

/// The right choice of every quiz in a lesson's text, in order (`None` where a quiz is broken).
pub fn quiz_key(text: &str) -> Vec<Option<usize>> {
    scan_lesson(text)
        .blocks
        .iter()
        .filter(|b| b.1 == "quiz")
        .map(|b| parse_quiz(&b.2).ok().map(|q| q.answer))
        .collect()
}

/// One entry of the key-papers list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Paper {
    pub number: u32,
    pub topic: String,
    pub subtopic: String,
    pub title: String,
    pub authors: String,
    pub year: String,
    pub algorithm: String,
    pub note: String,
    pub url: String,
}

/// Everything the tutor shows: lessons in order and the papers.
#[derive(Debug, Clone)]
pub struct Course {
    pub source: LessonSource,
    pub lessons: Vec<Lesson>,
    pub papers: Vec<Paper>,
    /// Problems found while loading (a missing lesson file, a bad paper entry). The course is
    /// still usable; [`Course::validate`] includes these.
    pub load_problems: Vec<Problem>,
}

impl Course {
    /// Load from wherever [`LessonSource::locate`] finds the lessons.
    pub fn load_default() -> Result<Course, LoadError> {
        Course::load(LessonSource::locate())
    }

    /// Load the index, every lesson it names, and the papers. Only a missing or malformed
    /// `index.toml` is an error; other trouble is recorded in `load_problems`.
    pub fn load(source: LessonSource) -> Result<Course, LoadError> {
        let index_text = source.read("index.toml")?.ok_or_else(|| {
            LoadError::NotFound(format!("no index.toml in {}", source.describe()))
        })?;
        let index: IndexFile = toml::from_str(&index_text).map_err(|e| LoadError::Invalid {
            path: "index.toml".into(),
            message: e.message().to_string(),
        })?;
        let mut load_problems = Vec::new();
        let mut lessons = Vec::new();
        let mut seen_ids = BTreeSet::new();
        for entry in index.lesson {
            if !seen_ids.insert(entry.id.clone()) {
                load_problems.push(Problem::new(
                    "index.toml",
                    0,
                    format!("lesson id `{}` appears twice", entry.id),
                ));
            }
            let text = source.read(&entry.file)?;
            if text.is_none() {
                load_problems.push(Problem::new(
                    &entry.file,
                    0,
                    format!(
                        "lesson file is missing (listed in index.toml as `{}`; looked in {})",
                        entry.id,
                        source.describe()
                    ),
                ));
            }
            lessons.push(Lesson::new(entry, text));
        }
        let papers = match source.read("papers.toml")? {
            Some(text) => {
                let (papers, problems) = parse_papers(&text);
                load_problems.extend(problems);
                papers
            }
            None => {
                load_problems.push(Problem::new(
                    "papers.toml",
                    0,
                    format!("missing (looked in {})", source.describe()),
                ));
                Vec::new()
            }
        };
        Ok(Course {
            source,
            lessons,
            papers,
            load_problems,
        })
    }

    /// The position of a lesson in the index, by file name.
    pub fn lesson_by_file(&self, file: &str) -> Option<usize> {
        self.lessons.iter().position(|l| l.entry.file == file)
    }

    /// The position of a lesson in the index, by id.
    pub fn lesson_by_id(&self, id: &str) -> Option<usize> {
        self.lessons.iter().position(|l| l.entry.id == id)
    }

    pub fn paper(&self, number: u32) -> Option<&Paper> {
        self.papers.iter().find(|p| p.number == number)
    }

    /// The lesson groups in index order, each with the positions of its lessons.
    pub fn groups(&self) -> Vec<(String, Vec<usize>)> {
        let mut out: Vec<(String, Vec<usize>)> = Vec::new();
        for (i, l) in self.lessons.iter().enumerate() {
            match out.iter_mut().find(|(g, _)| *g == l.entry.group) {
                Some((_, v)) => v.push(i),
                None => out.push((l.entry.group.clone(), vec![i])),
            }
        }
        out
    }

    /// Heading slugs of every lesson that has text, by file name.
    fn all_slugs(&self) -> HashMap<&str, BTreeSet<String>> {
        self.lessons
            .iter()
            .filter_map(|l| {
                let text = l.text.as_deref()?;
                let slugs = scan_lesson(text).headings.into_iter().map(|h| h.slug);
                Some((l.entry.file.as_str(), slugs.collect()))
            })
            .collect()
    }

    /// Every problem in the course: loading problems, then each lesson's, then the papers'.
    pub fn validate(&self) -> Vec<Problem> {
        let mut out = self.load_problems.clone();
        let slugs = self.all_slugs();
        for lesson in &self.lessons {
            if let Some(text) = &lesson.text {
                out.extend(check_lesson(self, &slugs, lesson, text));
            }
        }
        out.extend(check_paper_numbers(&self.papers));
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Papers
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Deserialize)]
struct PapersFile {
    #[serde(default)]
    paper: Vec<toml::Table>,
}

const PAPER_FIELDS: &[&str] = &[
    "number",
    "topic",
    "subtopic",
    "title",
    "authors",
    "year",
    "algorithm",
    "note",
    "url",
];

/// Parse `papers.toml`. Each entry must have all of [`PAPER_FIELDS`]; `subtopic`, `algorithm`
/// and `note` may be empty strings, the others may not. Bad entries are reported and skipped.
pub fn parse_papers(text: &str) -> (Vec<Paper>, Vec<Problem>) {
    let file = "papers.toml";
    let mut problems = Vec::new();
    let parsed: PapersFile = match toml::from_str(text) {
        Ok(p) => p,
        Err(e) => {
            let line = e.span().map_or(0, |s| line_of(text, s.start));
            problems.push(Problem::new(file, line, e.message().to_string()));
            return (Vec::new(), problems);
        }
    };
    let mut papers = Vec::new();
    for (i, table) in parsed.paper.iter().enumerate() {
        let label = match table.get("number").and_then(|v| v.as_integer()) {
            Some(n) => format!("paper {n}"),
            None => format!("paper entry #{} (no number)", i + 1),
        };
        let mut ok = true;
        for key in table.keys() {
            if !PAPER_FIELDS.contains(&key.as_str()) {
                problems.push(Problem::new(
                    file,
                    0,
                    format!("{label}: unknown field `{key}`"),
                ));
            }
        }
        let mut field = |name: &str, may_be_empty: bool| -> String {
            let value = match table.get(name) {
                None => {
                    problems.push(Problem::new(
                        file,
                        0,
                        format!("{label}: missing field `{name}`"),
                    ));
                    ok = false;
                    return String::new();
                }
                Some(toml::Value::String(s)) => s.trim().to_string(),
                Some(toml::Value::Integer(n)) if name == "year" || name == "number" => {
                    n.to_string()
                }
                Some(other) => {
                    problems.push(Problem::new(
                        file,
                        0,
                        format!(
                            "{label}: field `{name}` should be text, not {}",
                            other.type_str()
                        ),
                    ));
                    ok = false;
                    return String::new();
                }
            };
            if value.is_empty() && !may_be_empty {
                problems.push(Problem::new(
                    file,
                    0,
                    format!("{label}: field `{name}` is empty"),
                ));
                ok = false;
            }
            value
        };
        let number = field("number", false);
        let topic = field("topic", false);
        let subtopic = field("subtopic", true);
        let title = field("title", false);
        let authors = field("authors", false);
        let year = field("year", false);
        let algorithm = field("algorithm", true);
        let note = field("note", true);
        let url = field("url", false);
        let number: u32 = match number.parse() {
            Ok(n) => n,
            Err(_) => {
                if !number.is_empty() {
                    problems.push(Problem::new(
                        file,
                        0,
                        format!("{label}: `number` must be a positive whole number"),
                    ));
                }
                ok = false;
                0
            }
        };
        if ok {
            papers.push(Paper {
                number,
                topic,
                subtopic,
                title,
                authors,
                year,
                algorithm,
                note,
                url,
            });
        }
    }
    (papers, problems)
}

/// The papers must be numbered 1..=[`PAPER_COUNT`], each number once.
pub fn check_paper_numbers(papers: &[Paper]) -> Vec<Problem> {
    let mut problems = Vec::new();
    let mut seen = BTreeSet::new();
    for p in papers {
        if !seen.insert(p.number) {
            problems.push(Problem::new(
                "papers.toml",
                0,
                format!("paper number {} appears twice", p.number),
            ));
        }
        if p.number == 0 || p.number as usize > PAPER_COUNT {
            problems.push(Problem::new(
                "papers.toml",
                0,
                format!("paper number {} is outside 1..={PAPER_COUNT}", p.number),
            ));
        }
    }
    let missing: Vec<String> = (1..=PAPER_COUNT as u32)
        .filter(|n| !seen.contains(n))
        .map(|n| n.to_string())
        .collect();
    if !missing.is_empty() && !papers.is_empty() {
        problems.push(Problem::new(
            "papers.toml",
            0,
            format!(
                "{} papers, expected {PAPER_COUNT}; missing numbers: {}",
                papers.len(),
                missing.join(", ")
            ),
        ));
    }
    problems
}

// ---------------------------------------------------------------------------------------------
// Quiz and "try it" blocks
// ---------------------------------------------------------------------------------------------

/// A multiple-choice question from a ```` ```quiz ```` block.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Quiz {
    pub q: String,
    pub choices: Vec<String>,
    /// 0-based index into `choices`.
    pub answer: usize,
    pub why: String,
}

/// An error in a block; `line` is 0-based within the block's text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BlockError {
    pub line: usize,
    pub message: String,
}

impl fmt::Display for BlockError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

fn block_err<T>(line: usize, message: impl Into<String>) -> Result<T, BlockError> {
    Err(BlockError {
        line,
        message: message.into(),
    })
}

fn toml_block<T: serde::de::DeserializeOwned>(src: &str) -> Result<T, BlockError> {
    toml::from_str(src).map_err(|e| BlockError {
        line: e
            .span()
            .map_or(0, |s| line_of(src, s.start).saturating_sub(1)),
        message: e.message().trim().to_string(),
    })
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawQuiz {
    q: String,
    choices: Vec<String>,
    answer: i64,
    why: String,
}

/// Parse and check a quiz block: at least two non-empty choices, an answer index in range, a
/// question and an explanation.
pub fn parse_quiz(src: &str) -> Result<Quiz, BlockError> {
    let raw: RawQuiz = toml_block(src)?;
    let line_of_key = |key: &str| {
        src.lines()
            .position(|l| l.trim_start().starts_with(key))
            .unwrap_or(0)
    };
    if raw.q.trim().is_empty() {
        return block_err(line_of_key("q"), "the question `q` is empty");
    }
    if raw.choices.len() < 2 {
        return block_err(
            line_of_key("choices"),
            format!(
                "a quiz needs at least 2 choices, this one has {}",
                raw.choices.len()
            ),
        );
    }
    if let Some(i) = raw.choices.iter().position(|c| c.trim().is_empty()) {
        return block_err(line_of_key("choices"), format!("choice {i} is empty"));
    }
    let answer = match usize::try_from(raw.answer) {
        Ok(a) if a < raw.choices.len() => a,
        _ => {
            return block_err(
                line_of_key("answer"),
                format!(
                    "answer = {} is out of range: it is a 0-based index into {} choices",
                    raw.answer,
                    raw.choices.len()
                ),
            )
        }
    };
    if raw.why.trim().is_empty() {
        return block_err(line_of_key("why"), "the explanation `why` is empty");
    }
    // The question, the choices and the explanation may hold `$...$` maths, as lesson text does.
    let fields = std::iter::once(("q", "the question", &raw.q))
        .chain(raw.choices.iter().map(|c| ("choices", "a choice", c)))
        .chain(std::iter::once(("why", "the explanation", &raw.why)));
    for (key, what, text) in fields {
        if let Err(e) = check_inline_maths(text) {
            return block_err(line_of_key(key), format!("{what}: {e}"));
        }
    }
    Ok(Quiz {
        q: raw.q,
        choices: raw.choices,
        answer,
        why: raw.why,
    })
}

/// Check the `$...$` maths of a one-line Markdown text (a quiz's question, choice or
/// explanation): every formula parses and no `$` is left unclosed.
pub fn check_inline_maths(text: &str) -> Result<(), String> {
    for event in Parser::new_ext(text, markdown_options()) {
        if let Event::InlineMath(m) | Event::DisplayMath(m) = event {
            if let Err(e) = math::parse(&m) {
                return Err(format!("maths `{}`: {e}", abbreviate(&m, 60)));
            }
        }
    }
    match stray_dollar_line(text) {
        Some(_) => Err(STRAY_DOLLAR.to_string()),
        None => Ok(()),
    }
}

const STRAY_DOLLAR: &str = "a `$` opens maths that is never closed (write `\\$` for a dollar sign)";

/// The 0-based line of a `$` in `text` that the Markdown parser did not pair up as maths (so it
/// would show as a plain dollar sign), outside code; an escaped `\$` is fine.
fn stray_dollar_line(text: &str) -> Option<usize> {
    let index = LineIndex::new(text);
    let mut in_code = 0usize;
    for (event, range) in Parser::new_ext(text, markdown_options()).into_offset_iter() {
        match event {
            Event::Start(Tag::CodeBlock(_)) => in_code += 1,
            Event::End(TagEnd::CodeBlock) => in_code = in_code.saturating_sub(1),
            Event::Text(t) if in_code == 0 && t.contains('$') => {
                // An escaped `\$` arrives as text too; its backslash sits just before it.
                let src = text.get(range.clone()).unwrap_or("");
                let escaped = |i: usize| text[..range.start + i].ends_with('\\');
                if src.match_indices('$').any(|(i, _)| !escaped(i)) {
                    return Some(index.line(range.start).saturating_sub(1));
                }
            }
            _ => {}
        }
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Worked solutions behind a reveal
// ---------------------------------------------------------------------------------------------

/// A ```` ```reveal Title ```` block: a worked solution (or any aside) shown collapsed under its
/// title until the learner opens it. The body is Markdown, maths included.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reveal {
    pub title: String,
    pub body: String,
}

/// The info string of a fenced block split into its language (first word) and the rest.
pub fn split_info(info: &str) -> (&str, &str) {
    let info = info.trim();
    match info.split_once(char::is_whitespace) {
        Some((lang, rest)) => (lang, rest.trim()),
        None => (info, ""),
    }
}

/// Parse and check a reveal block from the rest of its info string (`title`) and its text: a
/// title and a body are needed, and every formula of the body must parse. The error's `line` is
/// 0-based within the body (the fence line itself is reported as line 0 of the block too).
pub fn parse_reveal(title: &str, body: &str) -> Result<Reveal, BlockError> {
    let title = title.trim();
    if title.is_empty() {
        return Err(BlockError {
            line: 0,
            message: "a reveal block needs a title after `reveal`, e.g.                       ```reveal Worked solution: the gradient"
                .into(),
        });
    }
    if body.trim().is_empty() {
        return Err(BlockError {
            line: 0,
            message: format!("the reveal block “{title}” has no text"),
        });
    }
    let scan = scan_lesson(body);
    if let Some((line, lang, _)) = scan
        .blocks
        .iter()
        .find(|b| matches!(b.1.as_str(), "quiz" | "tryit" | "reveal"))
    {
        return Err(BlockError {
            line: line.saturating_sub(1),
            message: format!(
                "a reveal block cannot hold a `{lang}` block: put it after the reveal"
            ),
        });
    }
    for (line, src, display) in &scan.math {
        if let Err(e) = math::parse(src) {
            let extra = src.chars().take(e.pos).filter(|&c| c == '\n').count();
            let kind = if *display { "display" } else { "inline" };
            return Err(BlockError {
                line: line.saturating_sub(1) + extra,
                message: format!("{kind} maths `{}`: {e}", abbreviate(src, 60)),
            });
        }
    }
    if let Some(l) = stray_dollar_line(body) {
        return Err(BlockError {
            line: l,
            message: STRAY_DOLLAR.to_string(),
        });
    }
    Ok(Reveal {
        title: title.to_string(),
        body: body.to_string(),
    })
}

/// One run of a "try it" block.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TryRun {
    pub algo: String,
    pub env: String,
    pub args: String,
}

impl TryRun {
    /// The shell command that performs this run.
    pub fn command_line(&self) -> String {
        let mut s = format!("spinup-tutor run {} --env {}", self.algo, self.env);
        if !self.args.trim().is_empty() {
            s.push(' ');
            s.push_str(self.args.trim());
        }
        s
    }
}

/// What a "try it" block does.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TryAction {
    /// Run one or more training runs (several to compare them).
    Runs(Vec<TryRun>),
    /// Open an exercise.
    Exercise(String),
}

/// A ```` ```tryit ```` block.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TryIt {
    pub title: String,
    pub action: TryAction,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRun {
    algo: String,
    env: String,
    #[serde(default)]
    args: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTryIt {
    title: String,
    run: Option<Vec<RawRun>>,
    exercise: Option<String>,
}

/// Whether an environment id is one a `tryit` block may use.
pub fn is_known_env(env: &str) -> bool {
    crate::env::native::NATIVE_IDS.contains(&env) || MUJOCO_ENVS.contains(&env)
}

/// Check that an algorithm can run on an environment (by action space).
pub fn check_algo_env(algo: &str, env: &str) -> Result<(), String> {
    if !TRYIT_ALGOS.contains(&algo) {
        return Err(format!(
            "unknown algorithm `{algo}` (one of: {})",
            TRYIT_ALGOS.join(", ")
        ));
    }
    if !is_known_env(env) {
        return Err(format!(
            "unknown environment `{env}` (native: {}; MuJoCo: {})",
            crate::env::native::NATIVE_IDS.join(", "),
            MUJOCO_ENVS.join(", ")
        ));
    }
    let discrete = DISCRETE_ENVS.contains(&env);
    let actions = crate::algos::registry::get(algo).map(|a| a.actions);
    if discrete && actions == Some(Actions::Continuous) {
        return Err(format!(
            "{algo} needs continuous actions, but {env} has a discrete action space"
        ));
    }
    if !discrete && actions == Some(Actions::Discrete) {
        return Err(format!(
            "{algo} needs discrete actions, but {env} has a continuous action space"
        ));
    }
    Ok(())
}

/// Check the flags in a run's `args`: each must be a known flag of `spinup-tutor run` followed by
/// at least one value (flags like `--hid[h]` may carry a shorthand in brackets).
fn check_args(args: &str) -> Result<(), String> {
    let mut seen_flag = false;
    let mut waiting: Option<&str> = None;
    let words = split_args(args)?;
    for w in &words {
        if let Some(flag) = w.strip_prefix("--") {
            if let Some(prev) = waiting {
                return Err(format!("flag --{prev} has no value"));
            }
            let name = flag.split('[').next().unwrap_or(flag);
            if name == "env" {
                return Err("put the environment in `env = ...`, not in args".to_string());
            }
            if !TRYIT_FLAGS.contains(&name) {
                return Err(format!("unknown flag --{name}"));
            }
            waiting = Some(name);
            seen_flag = true;
        } else if !seen_flag {
            return Err(format!("`{w}` is not a flag (flags look like --epochs 20)"));
        } else {
            // A value; several values after one flag make a grid of runs.
            waiting = None;
        }
    }
    match waiting {
        Some(flag) => Err(format!("flag --{flag} has no value")),
        None => Ok(()),
    }
}

/// Split a command line into words, honouring double and single quotes.
pub fn split_args(args: &str) -> Result<Vec<String>, String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let mut in_word = false;
    let mut quote: Option<char> = None;
    for c in args.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), c) => cur.push(c),
            (None, '"' | '\'') => {
                quote = Some(c);
                in_word = true;
            }
            (None, c) if c.is_whitespace() => {
                if in_word {
                    words.push(std::mem::take(&mut cur));
                    in_word = false;
                }
            }
            (None, c) => {
                cur.push(c);
                in_word = true;
            }
        }
    }
    if quote.is_some() {
        return Err("a quote in args is never closed".to_string());
    }
    if in_word {
        words.push(cur);
    }
    Ok(words)
}

/// Parse and check a "try it" block.
pub fn parse_tryit(src: &str) -> Result<TryIt, BlockError> {
    let raw: RawTryIt = toml_block(src)?;
    if raw.title.trim().is_empty() {
        return block_err(0, "the `title` is empty");
    }
    // Runs appear in order; find the line of the n-th `[[run]]` for messages.
    let run_line = |n: usize| {
        src.lines()
            .enumerate()
            .filter(|(_, l)| l.trim() == "[[run]]")
            .nth(n)
            .map_or(0, |(i, _)| i)
    };
    let action = match (raw.run, raw.exercise) {
        (Some(_), Some(_)) => {
            return block_err(
                0,
                "a tryit block has either [[run]] entries or `exercise`, not both",
            )
        }
        (None, None) => return block_err(0, "a tryit block needs [[run]] entries or `exercise`"),
        (None, Some(ex)) => {
            if !exercise_ids().contains(&ex.as_str()) {
                return block_err(
                    0,
                    format!(
                        "unknown exercise `{ex}` (one of: {})",
                        exercise_ids().join(", ")
                    ),
                );
            }
            TryAction::Exercise(ex)
        }
        (Some(runs), None) => {
            if runs.is_empty() {
                return block_err(0, "a tryit block needs at least one [[run]]");
            }
            let mut out = Vec::new();
            for (i, r) in runs.into_iter().enumerate() {
                if let Err(m) = check_algo_env(&r.algo, &r.env) {
                    return block_err(run_line(i), m);
                }
                if let Err(m) = check_args(&r.args) {
                    return block_err(run_line(i), format!("args: {m}"));
                }
                out.push(TryRun {
                    algo: r.algo,
                    env: r.env,
                    args: r.args,
                });
            }
            TryAction::Runs(out)
        }
    };
    Ok(TryIt {
        title: raw.title,
        action,
    })
}

// ---------------------------------------------------------------------------------------------
// Links and heading slugs
// ---------------------------------------------------------------------------------------------

/// Where a link in a lesson points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkTarget {
    /// Another lesson, optionally at a heading.
    Lesson {
        file: String,
        anchor: Option<String>,
    },
    /// A heading in the same lesson.
    Anchor(String),
    /// An exercise (`exercise:1.1`).
    Exercise(String),
    /// A key paper by number (`paper:12`).
    Paper(u32),
    /// A web page.
    External(String),
    /// Anything else (reported by validation).
    Unknown(String),
}

/// Classify a link destination.
pub fn parse_link(dest: &str) -> LinkTarget {
    let dest = dest.trim();
    if let Some(id) = dest.strip_prefix("exercise:") {
        return LinkTarget::Exercise(id.to_string());
    }
    if let Some(n) = dest.strip_prefix("paper:") {
        return match n.parse() {
            Ok(n) => LinkTarget::Paper(n),
            Err(_) => LinkTarget::Unknown(dest.to_string()),
        };
    }
    if dest.starts_with("https://") || dest.starts_with("http://") || dest.starts_with("mailto:") {
        return LinkTarget::External(dest.to_string());
    }
    if let Some(anchor) = dest.strip_prefix('#') {
        return LinkTarget::Anchor(anchor.to_string());
    }
    let (file, anchor) = match dest.split_once('#') {
        Some((f, a)) => (f, Some(a.to_string())),
        None => (dest, None),
    };
    if file.ends_with(".md") && !file.contains('/') && !file.contains(':') {
        return LinkTarget::Lesson {
            file: file.to_string(),
            anchor,
        };
    }
    LinkTarget::Unknown(dest.to_string())
}

/// A heading's GitHub-style anchor: lower case, spaces to `-`, everything that is not a letter,
/// digit, `-` or `_` removed.
pub fn slug(text: &str) -> String {
    text.trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

/// Makes slugs unique the way GitHub does: the second "Notes" heading is `notes-1`.
#[derive(Debug, Default)]
pub struct Slugger {
    seen: HashMap<String, usize>,
}

impl Slugger {
    pub fn slug(&mut self, text: &str) -> String {
        let base = slug(text);
        let n = self.seen.entry(base.clone()).or_insert(0);
        let out = if *n == 0 {
            base.clone()
        } else {
            format!("{base}-{n}")
        };
        *n += 1;
        if out != base {
            self.seen.entry(out.clone()).or_insert(1);
        }
        out
    }
}

// ---------------------------------------------------------------------------------------------
// Scanning a lesson
// ---------------------------------------------------------------------------------------------

/// 1-based line number of a byte offset.
pub fn line_of(text: &str, offset: usize) -> usize {
    let offset = offset.min(text.len());
    text.as_bytes()[..offset]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Turns byte offsets into 1-based line numbers quickly (for long files scanned event by event).
pub struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    pub fn new(text: &str) -> LineIndex {
        let mut starts = vec![0];
        starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        LineIndex { starts }
    }

    /// The 1-based line holding byte `offset`.
    pub fn line(&self, offset: usize) -> usize {
        match self.starts.binary_search(&offset) {
            Ok(i) => i + 1,
            Err(i) => i,
        }
    }
}

/// A heading found in a lesson.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HeadingRef {
    pub level: u8,
    pub text: String,
    pub slug: String,
    pub line: usize,
}

/// What [`scan_lesson`] finds: the pieces validation looks at, each with its source line.
#[derive(Debug, Default, Clone)]
pub struct LessonScan {
    pub headings: Vec<HeadingRef>,
    /// (line, destination)
    pub links: Vec<(usize, String)>,
    /// (line of the formula's start, formula, is display maths)
    pub math: Vec<(usize, String, bool)>,
    /// (line of the opening fence, language, block text)
    pub blocks: Vec<(usize, String, String)>,
    /// ```` ```reveal Title ```` blocks: (line of the opening fence, title, body).
    pub reveals: Vec<(usize, String, String)>,
}

/// Walk a lesson's Markdown once and collect headings, links, formulas and fenced blocks.
pub fn scan_lesson(text: &str) -> LessonScan {
    let mut scan = LessonScan::default();
    let mut slugger = Slugger::default();
    let mut heading: Option<(u8, usize, String)> = None;
    let mut block: Option<(usize, String, String)> = None;
    let mut block_title = String::new();
    let index = LineIndex::new(text);
    for (event, range) in Parser::new_ext(text, markdown_options()).into_offset_iter() {
        let line = index.line(range.start);
        match event {
            Event::Start(Tag::Heading { level, .. }) => {
                heading = Some((heading_level(level), line, String::new()));
            }
            Event::End(TagEnd::Heading(_)) => {
                if let Some((level, line, t)) = heading.take() {
                    let slug = slugger.slug(&t);
                    scan.headings.push(HeadingRef {
                        level,
                        text: t.trim().to_string(),
                        slug,
                        line,
                    });
                }
            }
            Event::Start(Tag::Link { dest_url, .. }) => {
                scan.links.push((line, dest_url.to_string()));
            }
            Event::Start(Tag::Image { dest_url, .. }) => {
                scan.links.push((line, dest_url.to_string()));
            }
            Event::Start(Tag::CodeBlock(kind)) => {
                let (lang, title) = match &kind {
                    CodeBlockKind::Fenced(l) => split_info(l),
                    CodeBlockKind::Indented => ("", ""),
                };
                block_title = title.to_string();
                block = Some((line, lang.to_string(), String::new()));
            }
            Event::End(TagEnd::CodeBlock) => {
                if let Some(b) = block.take() {
                    if b.1 == "reveal" {
                        scan.reveals
                            .push((b.0, std::mem::take(&mut block_title), b.2.clone()));
                    }
                    scan.blocks.push(b);
                }
            }
            Event::Text(t) | Event::Code(t) => {
                if let Some((_, _, s)) = heading.as_mut() {
                    s.push_str(&t);
                }
                if let Some((_, _, s)) = block.as_mut() {
                    s.push_str(&t);
                }
            }
            Event::InlineMath(m) => {
                if let Some((_, _, s)) = heading.as_mut() {
                    s.push_str(&m);
                }
                scan.math.push((line, m.to_string(), false));
            }
            Event::DisplayMath(m) => scan.math.push((line, m.to_string(), true)),
            _ => {}
        }
    }
    scan
}

pub fn heading_level(level: HeadingLevel) -> u8 {
    match level {
        HeadingLevel::H1 => 1,
        HeadingLevel::H2 => 2,
        HeadingLevel::H3 => 3,
        HeadingLevel::H4 => 4,
        HeadingLevel::H5 => 5,
        HeadingLevel::H6 => 6,
    }
}

/// All problems in one lesson's text.
fn check_lesson(
    course: &Course,
    slugs: &HashMap<&str, BTreeSet<String>>,
    lesson: &Lesson,
    text: &str,
) -> Vec<Problem> {
    let file = lesson.entry.file.as_str();
    let mut out = Vec::new();
    let scan = scan_lesson(text);

    // Exactly one `# Title`, first.
    let h1: Vec<&HeadingRef> = scan.headings.iter().filter(|h| h.level == 1).collect();
    match (h1.len(), scan.headings.first()) {
        (0, _) => out.push(Problem::new(file, 1, "the lesson has no `# Title` heading")),
        (1, Some(first)) if first.level != 1 => out.push(Problem::new(
            file,
            first.line,
            "the `# Title` heading must come before every other heading",
        )),
        (1, _) => {}
        (_, _) => {
            for h in &h1[1..] {
                out.push(Problem::new(
                    file,
                    h.line,
                    format!(
                        "a second `# ` heading (`{}`): use `##` below the title",
                        h.text
                    ),
                ));
            }
        }
    }

    for (line, src, display) in &scan.math {
        if let Err(e) = math::parse(src) {
            let extra = src.chars().take(e.pos).filter(|&c| c == '\n').count();
            let kind = if *display { "display" } else { "inline" };
            out.push(Problem::new(
                file,
                line + extra,
                format!("{kind} maths `{}`: {e}", abbreviate(src, 60)),
            ));
        }
    }

    let own = slugs.get(file);
    for (line, dest) in &scan.links {
        let problem = match parse_link(dest) {
            LinkTarget::External(_) => None,
            LinkTarget::Anchor(a) => {
                (!own.is_some_and(|s| s.contains(&a))).then(|| format!("no heading `#{a}` in this lesson"))
            }
            LinkTarget::Lesson { file: target, anchor } => {
                if course.lesson_by_file(&target).is_none() {
                    Some(format!("links to `{target}`, which is not in index.toml"))
                } else {
                    match (anchor, slugs.get(target.as_str())) {
                        (Some(a), Some(s)) if !s.contains(&a) => {
                            Some(format!("no heading `#{a}` in {target}"))
                        }
                        _ => None,
                    }
                }
            }
            LinkTarget::Exercise(id) => (!exercise_ids().contains(&id.as_str())).then(|| {
                format!("unknown exercise `{id}` (one of: {})", exercise_ids().join(", "))
            }),
            LinkTarget::Paper(n) => (course.paper(n).is_none())
                .then(|| format!("paper:{n} is not in papers.toml")),
            LinkTarget::Unknown(d) => Some(format!(
                "link `{d}` is neither a lesson file, #heading, exercise:ID, paper:N nor https:// URL"
            )),
        };
        if let Some(message) = problem {
            out.push(Problem::new(file, *line, message));
        }
    }

    let mut quiz_lines = Vec::new();
    for (line, lang, body) in &scan.blocks {
        let result = match lang.as_str() {
            "quiz" => {
                quiz_lines.push(*line);
                parse_quiz(body).map(|_| ())
            }
            "tryit" => parse_tryit(body).map(|_| ()),
            // Checked below, with the title from the fence line.
            "reveal" => Ok(()),
            _ => Ok(()),
        };
        if let Err(e) = result {
            out.push(Problem::new(
                file,
                line + 1 + e.line,
                format!("{lang} block: {}", e.message),
            ));
        }
    }

    for (line, title, body) in &scan.reveals {
        if let Err(e) = parse_reveal(title, body) {
            // Line 0 of the error is the fence line itself when the title or body is missing.
            let at = if title.trim().is_empty() || body.trim().is_empty() {
                *line
            } else {
                line + 1 + e.line
            };
            out.push(Problem::new(
                file,
                at,
                format!("reveal block: {}", e.message),
            ));
        }
    }

    if LESSONS_WITH_QUIZZES.contains(&lesson.entry.id.as_str()) {
        match scan
            .headings
            .iter()
            .find(|h| h.level == 2 && h.text == "Check yourself")
        {
            None => out.push(Problem::new(
                file,
                0,
                "this lesson must end with a `## Check yourself` section",
            )),
            Some(h) => {
                let n = quiz_lines.iter().filter(|&&l| l > h.line).count();
                if n < 3 {
                    out.push(Problem::new(
                        file,
                        h.line,
                        format!("`## Check yourself` has {n} quizzes; at least 3 are needed"),
                    ));
                }
            }
        }
    }
    out
}

fn abbreviate(s: &str, n: usize) -> String {
    let flat: String = s.split_whitespace().collect::<Vec<_>>().join(" ");
    if flat.chars().count() <= n {
        flat
    } else {
        let cut: String = flat.chars().take(n).collect();
        format!("{cut}…")
    }
}

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slugs_are_github_style() {
        assert_eq!(slug("Getting around the tutor"), "getting-around-the-tutor");
        assert_eq!(
            slug("Part 1: Key concepts in RL"),
            "part-1-key-concepts-in-rl"
        );
        assert_eq!(
            slug("The `run` command (and flags)"),
            "the-run-command-and-flags"
        );
        assert_eq!(slug("snake_case-ok"), "snake_case-ok");
        let mut s = Slugger::default();
        assert_eq!(s.slug("Notes"), "notes");
        assert_eq!(s.slug("Notes"), "notes-1");
        assert_eq!(s.slug("Notes"), "notes-2");
    }

    #[test]
    fn links_are_classified() {
        assert_eq!(
            parse_link("intro.md#what-this-is"),
            LinkTarget::Lesson {
                file: "intro.md".into(),
                anchor: Some("what-this-is".into())
            }
        );
        assert_eq!(parse_link("#x"), LinkTarget::Anchor("x".into()));
        assert_eq!(
            parse_link("exercise:1.1"),
            LinkTarget::Exercise("1.1".into())
        );
        assert_eq!(parse_link("paper:12"), LinkTarget::Paper(12));
        assert!(matches!(parse_link("paper:x"), LinkTarget::Unknown(_)));
        assert!(matches!(
            parse_link("https://arxiv.org"),
            LinkTarget::External(_)
        ));
        assert!(matches!(
            parse_link("../src/main.rs"),
            LinkTarget::Unknown(_)
        ));
    }

    #[test]
    fn quiz_validation() {
        let ok = "q = \"Why?\"\nchoices = [\"a\", \"b\"]\nanswer = 1\nwhy = \"Because.\"\n";
        let quiz = parse_quiz(ok).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(quiz.answer, 1);
        let out_of_range = ok.replace("answer = 1", "answer = 2");
        let e = parse_quiz(&out_of_range).unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.message.contains("out of range"));
        let one_choice = ok.replace("[\"a\", \"b\"]", "[\"a\"]");
        assert!(parse_quiz(&one_choice)
            .unwrap_err()
            .message
            .contains("at least 2"));
        let negative = ok.replace("answer = 1", "answer = -1");
        assert!(parse_quiz(&negative).is_err());
        let missing_why = "q = \"Why?\"\nchoices = [\"a\", \"b\"]\nanswer = 1\n";
        assert!(parse_quiz(missing_why).is_err());
        let extra = format!("{ok}hint = \"x\"\n");
        assert!(parse_quiz(&extra).is_err());
    }

    #[test]
    fn tryit_validation() {
        let ok = "title = \"Compare\"\n[[run]]\nalgo = \"simple_pg\"\nenv = \"CartPole-v1\"\nargs = \"--epochs 50 --seed 0\"\n[[run]]\nalgo = \"rtg_pg\"\nenv = \"CartPole-v1\"\nargs = \"--epochs 50 --hid \\\"[32,32]\\\"\"\n";
        let t = parse_tryit(ok).unwrap_or_else(|e| panic!("{e}"));
        let TryAction::Runs(runs) = &t.action else {
            panic!("expected runs")
        };
        assert_eq!(runs.len(), 2);
        assert_eq!(
            runs[0].command_line(),
            "spinup-tutor run simple_pg --env CartPole-v1 --epochs 50 --seed 0"
        );

        let sac_on_cartpole = ok.replacen("simple_pg", "sac", 1);
        let e = parse_tryit(&sac_on_cartpole).unwrap_err();
        assert!(e.message.contains("continuous"), "{}", e.message);
        assert_eq!(e.line, 1);

        let pg_on_pendulum = ok.replace("CartPole-v1", "Pendulum-v1");
        assert!(parse_tryit(&pg_on_pendulum)
            .unwrap_err()
            .message
            .contains("discrete"));

        let unknown_env = ok.replace("CartPole-v1", "Pong-v5");
        assert!(parse_tryit(&unknown_env)
            .unwrap_err()
            .message
            .contains("unknown environment"));

        let unknown_algo = ok.replacen("simple_pg", "a2c", 1);
        assert!(parse_tryit(&unknown_algo)
            .unwrap_err()
            .message
            .contains("unknown algorithm"));

        let bad_flag = ok.replacen("--seed 0", "--sead 0", 1);
        assert!(parse_tryit(&bad_flag)
            .unwrap_err()
            .message
            .contains("--sead"));

        let no_value = ok.replacen("--seed 0", "--seed", 1);
        assert!(parse_tryit(&no_value)
            .unwrap_err()
            .message
            .contains("no value"));

        let exercise = "title = \"Write the log-likelihood\"\nexercise = \"1.1\"\n";
        assert_eq!(
            parse_tryit(exercise).map(|t| t.action),
            Ok(TryAction::Exercise("1.1".into()))
        );
        assert!(parse_tryit("title = \"x\"\nexercise = \"9.1\"\n").is_err());
        assert!(parse_tryit("title = \"x\"\nexercise = \"3.1\"\n").is_ok());
        assert!(parse_tryit("title = \"x\"\n").is_err());

        let ddpg_ok = "title = \"t\"\n[[run]]\nalgo = \"ddpg\"\nenv = \"HalfCheetah-v5\"\n";
        assert!(parse_tryit(ddpg_ok).is_ok());
    }

    #[test]
    fn args_are_split_with_quotes() {
        assert_eq!(
            split_args("--hid \"[64, 64]\" --act tanh"),
            Ok(vec![
                "--hid".into(),
                "[64, 64]".into(),
                "--act".into(),
                "tanh".into()
            ])
        );
        assert!(split_args("--hid \"[64").is_err());
        // Several values form a grid.
        assert!(check_args("--seed 0 10 20").is_ok());
    }

    #[test]
    fn papers_parse_and_report_missing_fields() {
        let text = r#"
[[paper]]
number = 1
topic = "1. Model-Free RL"
subtopic = "a. Deep Q-Learning"
title = "Playing Atari"
authors = "Mnih et al"
year = 2013
algorithm = "DQN"
note = ""
url = "https://arxiv.org/abs/1312.5602"

[[paper]]
number = 2
topic = "1. Model-Free RL"
subtopic = ""
title = "No authors here"
year = 2015
algorithm = ""
note = ""
url = "https://example.org"
"#;
        let (papers, problems) = parse_papers(text);
        assert_eq!(papers.len(), 1);
        assert_eq!(papers[0].year, "2013");
        assert_eq!(problems.len(), 1, "{problems:?}");
        assert!(problems[0]
            .message
            .contains("paper 2: missing field `authors`"));
        let numbering = check_paper_numbers(&papers);
        assert!(numbering[0]
            .message
            .contains(&format!("expected {PAPER_COUNT}")));
    }

    fn course_from(files: &[(&str, &str)]) -> Course {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        for (name, text) in files {
            std::fs::write(dir.path().join(name), text).unwrap_or_else(|e| panic!("{e}"));
        }
        let course = Course::load(LessonSource::Dir(dir.path().to_path_buf()))
            .unwrap_or_else(|e| panic!("{e}"));
        drop(dir);
        course
    }

    const INDEX: &str = r#"
[[lesson]]
id = "a"
file = "a.md"
title = "A"
group = "G"

[[lesson]]
id = "b"
file = "b.md"
title = "B"
group = "G"
"#;

    #[test]
    fn validation_reports_file_and_line() {
        let a = "# A\n\nSee [b](b.md#second), [gone](b.md#nope), [self](#a), [x](c.md).\n\n$\\foo$\n\n## Next\n\n[p](paper:1) [e](exercise:9.9)\n";
        let b = "# B\n\n## Second\n\n```quiz\nq = \"?\"\nchoices = [\"x\", \"y\"]\nanswer = 5\nwhy = \"w\"\n```\n";
        let course = course_from(&[("index.toml", INDEX), ("a.md", a), ("b.md", b)]);
        let problems = course.validate();
        let text: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
        let has = |s: &str| text.iter().any(|t| t.contains(s));
        assert!(has("a.md:3: no heading `#nope` in b.md"), "{text:#?}");
        assert!(has("a.md:3: links to `c.md`"), "{text:#?}");
        assert!(
            has("a.md:5: inline maths `\\foo`: unknown command \\foo"),
            "{text:#?}"
        );
        assert!(has("a.md:9: paper:1 is not in papers.toml"), "{text:#?}");
        assert!(has("a.md:9: unknown exercise `9.9`"), "{text:#?}");
        assert!(
            has("b.md:8: quiz block: answer = 5 is out of range"),
            "{text:#?}"
        );
        assert!(has("papers.toml: missing"), "{text:#?}");
        assert!(!has("#a"), "{text:#?}");
        assert!(!has("#second"), "{text:#?}");
    }

    #[test]
    fn missing_lesson_is_reported_but_loads() {
        let course = course_from(&[("index.toml", INDEX), ("a.md", "# A\n")]);
        assert!(course.lessons[1].text.is_none());
        assert!(course
            .validate()
            .iter()
            .any(|p| p.file == "b.md" && p.message.contains("lesson file is missing")));
    }

    #[test]
    fn display_math_error_line_counts_inside_the_formula() {
        let a = "# A\n\n$$\nx = 1 \\\\\n\\bad\n$$\n";
        let course = course_from(&[("index.toml", INDEX), ("a.md", a), ("b.md", "# B\n")]);
        let problems = course.validate();
        assert!(
            problems
                .iter()
                .any(|p| p.line == 5 && p.message.contains("\\bad")),
            "{problems:#?}"
        );
    }

    #[test]
    fn quiz_fields_may_hold_maths_and_bad_maths_is_named() {
        let ok = "q = 'What is $A^{\\pi}(s,a)$?'\nchoices = ['$Q^{\\pi}(s,a) - V^{\\pi}(s)$', 'b']\nanswer = 0\nwhy = 'Since $V^{\\pi}(s) = \\mathbb{E}_{a \\sim \\pi}[Q^{\\pi}(s,a)]$.'\n";
        let quiz = parse_quiz(ok).unwrap_or_else(|e| panic!("{e}"));
        assert!(quiz.q.contains("$A^{\\pi}(s,a)$"));
        let bad_choice = ok.replace("'b'", "'$\\frob$'");
        let e = parse_quiz(&bad_choice).unwrap_err();
        assert_eq!(e.line, 1, "{e:?}");
        assert!(
            e.message
                .contains("a choice: maths `\\frob`: unknown command"),
            "{e:?}"
        );
        let unclosed = ok.replace("'Since $V", "'Since V");
        let e = parse_quiz(&unclosed).unwrap_err();
        assert_eq!(e.line, 3, "{e:?}");
        assert!(e.message.contains("never closed"), "{e:?}");
        // An escaped dollar sign is text, not maths.
        let dollars = ok.replace("'b'", "'costs \\$5'");
        assert!(parse_quiz(&dollars).is_ok(), "{:?}", parse_quiz(&dollars));
    }

    #[test]
    fn reveal_blocks_parse_and_validate() {
        assert_eq!(
            split_info("reveal Worked solution: x"),
            ("reveal", "Worked solution: x")
        );
        assert_eq!(split_info("rust"), ("rust", ""));
        let r = parse_reveal(" Worked solution ", "Since $x=1$,\n\n$$\ny = 2\n$$\n")
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(r.title, "Worked solution");
        assert!(parse_reveal("", "body")
            .unwrap_err()
            .message
            .contains("needs a title"));
        assert!(parse_reveal("T", "  \n")
            .unwrap_err()
            .message
            .contains("has no text"));
        let e = parse_reveal("T", "one\n\ntwo $\\nope$\n").unwrap_err();
        assert_eq!(e.line, 2, "{e:?}");
        assert!(e.message.contains("inline maths `\\nope`"), "{e:?}");
        let e = parse_reveal("T", "one\n\n$$\na \\\\\n\\nope\n$$\n").unwrap_err();
        assert_eq!(e.line, 4, "{e:?}");
        let e = parse_reveal("T", "a\n\nit costs $5\n").unwrap_err();
        assert_eq!(e.line, 2, "{e:?}");
        assert!(e.message.contains("never closed"), "{e:?}");
    }

    #[test]
    fn reveal_problems_name_file_and_line() {
        let a = "# A\n\n```reveal\nno title\n```\n\n```reveal Empty\n```\n\n```reveal Worked solution\nfine $x$\n\nbad $\\zzz$\n```\n\n```reveal Good one\n$$\n\\nabla_\\theta J\n$$\n```\n";
        let course = course_from(&[("index.toml", INDEX), ("a.md", a), ("b.md", "# B\n")]);
        let text: Vec<String> = course.validate().iter().map(|p| p.to_string()).collect();
        let has = |s: &str| text.iter().any(|t| t.contains(s));
        assert!(
            has("a.md:3: reveal block: a reveal block needs a title"),
            "{text:#?}"
        );
        assert!(
            has("a.md:7: reveal block: the reveal block “Empty” has no text"),
            "{text:#?}"
        );
        assert!(
            has("a.md:13: reveal block: inline maths `\\zzz`"),
            "{text:#?}"
        );
        assert_eq!(
            text.iter().filter(|t| t.contains("reveal block")).count(),
            3,
            "{text:#?}"
        );
        let scan = scan_lesson(a);
        assert_eq!(scan.reveals.len(), 4);
        assert_eq!(scan.reveals[3].1, "Good one");
    }

    #[test]
    fn lessons_know_their_quiz_answers() {
        let b = "# B\n\n```quiz\nq = \"?\"\nchoices = [\"x\", \"y\"]\nanswer = 1\nwhy = \"w\"\n```\n\n```quiz\nq = \"\"\n```\n";
        let course = course_from(&[("index.toml", INDEX), ("a.md", "# A\n"), ("b.md", b)]);
        assert_eq!(course.lessons[0].quiz_key, Vec::<Option<usize>>::new());
        assert_eq!(course.lessons[1].quiz_key, vec![Some(1), None]);
    }
}
