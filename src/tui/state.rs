//! The learner's progress, saved between sessions.
//!
//! One small JSON file, `progress.json`, in the tutor's home ([`crate::paths::tutor_home`]:
//! `$SPINUP_TUTOR_HOME` if set, else `$XDG_DATA_HOME/spinup-tutor`, else
//! `~/.local/share/spinup-tutor`). It is written atomically (to a temporary file in the same
//! directory, then renamed over the old one), so a crash mid-write never leaves half a file.

use std::collections::{BTreeMap, BTreeSet};
use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Everything remembered about the learner.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Progress {
    /// Format version, for future changes.
    pub version: u32,
    /// Ids of lessons read to the end (or marked read).
    pub lessons_read: BTreeSet<String>,
    /// Reading position per lesson id.
    pub positions: BTreeMap<String, Position>,
    /// Numbers of papers marked as read.
    pub papers_read: BTreeSet<u32>,
    /// The lesson open most recently, for "continue where you left off".
    pub last_lesson: Option<String>,
    /// Quiz answers per lesson id: quiz number → chosen choice (the latest, as shown).
    pub quiz_answers: BTreeMap<String, BTreeMap<usize, usize>>,
    /// The first answer to each quiz per lesson id: only it counts towards progress, since a
    /// wrong first answer shows the explanation (added in version 2; see [`Progress::migrate`]).
    pub quiz_first: BTreeMap<String, BTreeMap<usize, usize>>,
}

impl Progress {
    /// Bring progress saved by an older version up to date. Version 1 kept only the latest
    /// answer of each quiz: it is taken as the first (the best that can be known).
    pub fn migrate(&mut self) {
        for (lesson, answers) in &self.quiz_answers {
            let first = self.quiz_first.entry(lesson.clone()).or_default();
            for (&quiz, &choice) in answers {
                first.entry(quiz).or_insert(choice);
            }
        }
        self.quiz_first.retain(|_, m| !m.is_empty());
        self.version = self.version.max(PROGRESS_VERSION);
    }
}

/// Where a lesson was left: the Markdown source line of the block at the top of the view, and
/// how many rendered lines into that block. Source lines do not change with the terminal width,
/// so the position survives a resize.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Position {
    pub source_line: usize,
    pub offset: usize,
}

pub const PROGRESS_VERSION: u32 = 2;
const FILE_NAME: &str = "progress.json";

/// The tutor's home, where `progress.json` is kept (see [`crate::paths::tutor_home`]).
pub fn data_dir() -> Option<PathBuf> {
    crate::paths::tutor_home()
}

/// Where progress is loaded from and saved to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Store {
    path: PathBuf,
}

impl Store {
    /// `progress.json` in [`data_dir`].
    pub fn default_location() -> Option<Store> {
        data_dir().map(|d| Store {
            path: d.join(FILE_NAME),
        })
    }

    /// A store at an explicit file path.
    pub fn at(path: impl Into<PathBuf>) -> Store {
        Store { path: path.into() }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Load progress. A missing file is a fresh start; an unreadable one is set aside as
    /// `progress.json.bad` and also gives a fresh start, with a warning to show the learner.
    pub fn load(&self) -> (Progress, Option<String>) {
        let text = match std::fs::read_to_string(&self.path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return (fresh(), None);
            }
            Err(e) => {
                let msg = format!(
                    "cannot read {}: {e}; progress will not be kept",
                    self.path.display()
                );
                return (fresh(), Some(msg));
            }
        };
        match serde_json::from_str::<Progress>(&text) {
            Ok(mut p) => {
                p.migrate();
                (p, None)
            }
            Err(e) => {
                let bad = self.path.with_extension("json.bad");
                let kept = std::fs::rename(&self.path, &bad).is_ok();
                let msg = if kept {
                    format!(
                        "{} was damaged ({e}); starting afresh, old file kept as {}",
                        self.path.display(),
                        bad.display()
                    )
                } else {
                    format!("{} was damaged ({e}); starting afresh", self.path.display())
                };
                (fresh(), Some(msg))
            }
        }
    }

    /// Save progress atomically: write a temporary file next to the real one, flush it to disk,
    /// then rename it into place.
    pub fn save(&self, progress: &Progress) -> std::io::Result<()> {
        let dir = self.path.parent().unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir)?;
        let json = serde_json::to_string_pretty(progress).map_err(std::io::Error::other)?;
        let tmp = dir.join(format!(".{FILE_NAME}.{}.tmp", std::process::id()));
        let result = (|| {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(json.as_bytes())?;
            f.write_all(b"\n")?;
            f.sync_all()?;
            std::fs::rename(&tmp, &self.path)
        })();
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        result
    }
}

fn fresh() -> Progress {
    Progress {
        version: PROGRESS_VERSION,
        ..Progress::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_atomic_save() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let store = Store::at(dir.path().join("sub/progress.json"));
        let (p, warn) = store.load();
        assert_eq!(p, fresh());
        assert!(warn.is_none());
        let mut p = p;
        p.lessons_read.insert("intro".into());
        p.positions.insert(
            "rl1".into(),
            Position {
                source_line: 42,
                offset: 1,
            },
        );
        p.papers_read.insert(7);
        p.last_lesson = Some("rl1".into());
        p.quiz_answers.entry("rl1".into()).or_default().insert(2, 1);
        p.quiz_first.entry("rl1".into()).or_default().insert(2, 0);
        store.save(&p).unwrap_or_else(|e| panic!("{e}"));
        let (back, warn) = store.load();
        assert_eq!(back, p);
        assert!(warn.is_none());
        // No temporary file is left behind.
        let names: Vec<String> = std::fs::read_dir(dir.path().join("sub"))
            .unwrap_or_else(|e| panic!("{e}"))
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .collect();
        assert_eq!(names, vec!["progress.json".to_string()]);
    }

    #[test]
    fn damaged_file_is_set_aside() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join("progress.json");
        std::fs::write(&path, "{ not json").unwrap_or_else(|e| panic!("{e}"));
        let (p, warn) = Store::at(&path).load();
        assert_eq!(p, fresh());
        assert!(warn.is_some_and(|w| w.contains("damaged")));
        assert!(dir.path().join("progress.json.bad").exists());
    }

    #[test]
    fn version_1_quiz_answers_become_first_answers() {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let path = dir.path().join("progress.json");
        let old = r#"{"version":1,"lessons_read":["rl1"],"quiz_answers":{"rl1":{"0":2,"3":1}}}"#;
        std::fs::write(&path, old).unwrap_or_else(|e| panic!("{e}"));
        let (p, warn) = Store::at(&path).load();
        assert!(warn.is_none(), "{warn:?}");
        assert_eq!(p.version, PROGRESS_VERSION);
        assert!(p.lessons_read.contains("rl1"));
        assert_eq!(p.quiz_answers["rl1"][&3], 1);
        assert_eq!(p.quiz_first["rl1"], BTreeMap::from([(0, 2), (3, 1)]));
        // A first answer already known is kept.
        let mut q = p.clone();
        q.quiz_answers.get_mut("rl1").map(|m| m.insert(0, 1));
        q.migrate();
        assert_eq!(q.quiz_first["rl1"][&0], 2);
    }

    #[test]
    fn unknown_fields_and_missing_fields_are_tolerated() {
        let p: Progress = serde_json::from_str(r#"{"papers_read":[3],"future":true}"#)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(p.papers_read.contains(&3));
    }
}
