//! Where the tutor keeps things, in one place for every layer (the grader, the runs and the
//! TUI all ask here):
//!
//! - the **tutor's home**, for the learner's progress (`progress.json`, `exercises.json`) and
//!   the grader's cached runs: `$SPINUP_TUTOR_HOME` if set, else
//!   `$XDG_DATA_HOME/spinup-tutor`, else `~/.local/share/spinup-tutor`;
//! - the **data directory** of training runs, `data` under the working folder unless
//!   `--data_dir` says otherwise (as in Spinning Up).

use std::path::{Path, PathBuf};

/// The default data directory of training runs, relative to the working folder.
pub const DEFAULT_DATA_DIR: &str = "data";

/// Whether `dir` is the default data directory (then commands need no `--data_dir`).
pub fn is_default_data_dir(dir: &Path) -> bool {
    dir == Path::new(DEFAULT_DATA_DIR)
}

/// The tutor's home (see the module documentation), if one can be worked out.
pub fn tutor_home() -> Option<PathBuf> {
    let non_empty = |name: &str| std::env::var_os(name).filter(|v| !v.is_empty());
    if let Some(home) = non_empty("SPINUP_TUTOR_HOME") {
        return Some(PathBuf::from(home));
    }
    if let Some(xdg) = non_empty("XDG_DATA_HOME") {
        return Some(PathBuf::from(xdg).join("spinup-tutor"));
    }
    non_empty("HOME").map(|h| PathBuf::from(h).join(".local/share/spinup-tutor"))
}

/// The tutor's home, or a folder in the system's temporary directory when there is none.
pub fn tutor_home_or_temp() -> PathBuf {
    tutor_home().unwrap_or_else(|| std::env::temp_dir().join("spinup-tutor"))
}
