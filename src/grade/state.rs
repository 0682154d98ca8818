//! The learner's exercise progress: `exercises.json` in the data directory (the same directory
//! as the TUI's `progress.json`, see [`crate::paths::tutor_home`]).
//!
//! ```json
//! {"version": 1, "exercises": {"1.1": {"checks": 3, "passed": true, "passed_at": "2025-01-01 10:00", "last_checked": "...", "last_message": "...", "hints_shown": 1}}}
//! ```
//!
//! It is written atomically (temporary file, then rename), so a crash never leaves half a file;
//! a file that cannot be read is set aside as `exercises.json.bad` and progress starts afresh.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub const FILE_NAME: &str = "exercises.json";
pub const VERSION: u32 = 1;

/// What is remembered about one exercise.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Record {
    /// How many times it was checked (without `--use-soln`).
    pub checks: u32,
    pub passed: bool,
    pub passed_at: Option<String>,
    pub last_checked: Option<String>,
    /// The verdict line of the last check.
    pub last_message: Option<String>,
    /// How many hints have been shown.
    pub hints_shown: usize,
}

/// Every exercise's record.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct ExerciseState {
    pub version: u32,
    pub exercises: BTreeMap<String, Record>,
}

impl ExerciseState {
    pub fn record(&self, id: &str) -> Record {
        self.exercises.get(id).cloned().unwrap_or_default()
    }

    pub fn record_mut(&mut self, id: &str) -> &mut Record {
        self.exercises.entry(id.to_string()).or_default()
    }

    /// Note a check's result.
    pub fn checked(&mut self, id: &str, passed: bool, message: &str) {
        let now = now();
        let r = self.record_mut(id);
        r.checks += 1;
        r.last_checked = Some(now.clone());
        r.last_message = Some(message.to_string());
        if passed && !r.passed {
            r.passed = true;
            r.passed_at = Some(now);
        }
    }
}

fn now() -> String {
    chrono::Local::now().format("%Y-%m-%d %H:%M:%S").to_string()
}

/// Where the state is kept.
#[derive(Debug, Clone)]
pub struct StateFile {
    path: PathBuf,
}

impl StateFile {
    /// `exercises.json` in the data directory, if there is one.
    pub fn default_location() -> Option<StateFile> {
        crate::paths::tutor_home().map(|d| StateFile {
            path: d.join(FILE_NAME),
        })
    }

    pub fn at(path: impl Into<PathBuf>) -> StateFile {
        StateFile { path: path.into() }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The saved state; a fresh one when the file is missing or unreadable.
    pub fn load(&self) -> ExerciseState {
        let Ok(text) = std::fs::read_to_string(&self.path) else {
            return ExerciseState {
                version: VERSION,
                ..Default::default()
            };
        };
        match serde_json::from_str::<ExerciseState>(&text) {
            Ok(s) => s,
            Err(_) => {
                let _ = std::fs::rename(&self.path, self.path.with_extension("json.bad"));
                ExerciseState {
                    version: VERSION,
                    ..Default::default()
                }
            }
        }
    }

    pub fn save(&self, state: &ExerciseState) -> std::io::Result<()> {
        let mut s = state.clone();
        s.version = VERSION;
        let text = serde_json::to_string_pretty(&s).map_err(std::io::Error::other)?;
        crate::logx::write_atomic(&self.path, text.as_bytes())
    }

    /// Load, change and save in one go; the error of saving is returned as text.
    pub fn update(&self, f: impl FnOnce(&mut ExerciseState)) -> Result<(), String> {
        let mut s = self.load();
        f(&mut s);
        self.save(&s)
            .map_err(|e| format!("cannot save progress to {}: {e}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trips_and_passes_stick() {
        let dir = tempfile::tempdir().unwrap();
        let f = StateFile::at(dir.path().join("sub/exercises.json"));
        assert_eq!(f.load().exercises.len(), 0);
        f.update(|s| s.checked("1.1", false, "not yet")).unwrap();
        f.update(|s| s.checked("1.1", true, "passed")).unwrap();
        f.update(|s| s.checked("1.1", false, "broke it again"))
            .unwrap();
        let r = f.load().record("1.1");
        assert_eq!(r.checks, 3);
        assert!(r.passed && r.passed_at.is_some());
        assert_eq!(r.last_message.as_deref(), Some("broke it again"));
        let names: Vec<_> = std::fs::read_dir(dir.path().join("sub"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 1, "no temporary file left: {names:?}");
    }

    #[test]
    fn an_unreadable_file_is_set_aside() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("exercises.json");
        std::fs::write(&p, "{not json").unwrap();
        let f = StateFile::at(&p);
        assert_eq!(f.load().exercises.len(), 0);
        assert!(dir.path().join("exercises.json.bad").exists());
    }
}
