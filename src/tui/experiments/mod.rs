//! The experiments screen, in three tabs:
//!
//! - **New**: a form for one launch of a reference algorithm ([`super::form`]). Launching plans
//!   the runs exactly as `spinup-tutor run` would and hands them to the [`Lab`], which trains
//!   them in background threads.
//! - **Runs**: the experiments of this session, each with a live chart of Performance against
//!   TotalEnvInteracts (one line per seed, with a min/max band), the latest epoch's diagnostics,
//!   an ETA, stop, and "save the plot as PNG".
//! - **Past runs**: every run found in the data directory, grouped by experiment name; select
//!   several to compare them in one chart ([`super::history`]).
//!
//! One job per file: [`state`] (what the screen holds and how it follows the lab), `plan`
//! (turning the form or a "try it" demo into runs), `keys` (keys and the mouse to state changes
//! and [`Action`]s), `draw` (the tab bar and the boxes over it) and one file per tab for its
//! own keys and drawing (`new_tab`, `runs_tab`, `past_tab`).

mod draw;
mod keys;
mod layout;
mod new_tab;
mod past_tab;
mod plan;
mod runs_tab;
pub mod state;

pub use draw::draw;
pub use keys::{handle_key, handle_mouse};
pub use past_tab::resumed_experiment;
pub use plan::tryit_experiment;
pub use state::{env_choices, Experiments, Pending, Tab};

#[cfg(doc)]
use super::{jobs::Lab, Action};

pub const KEYS: &[(&str, &str)] = &[
    ("Tab  Shift-Tab  1 2 3", "tabs: New, Runs, Past runs"),
    (
        "↑ ↓  j k  wheel",
        "move between fields, experiments or past runs",
    ),
    ("/", "find a field, an experiment or a past run by name"),
    ("q  Esc", "back (runs go on in the background)"),
    ("New tab", ""),
    (
        "← →  h l",
        "change a choice (algorithm, environment, activation, yes/no)",
    ),
    (
        "Enter",
        "edit a field: Enter keeps it, Esc undoes, Ctrl-U clears",
    ),
    ("Delete", "put the field back to its default"),
    ("r", "launch (or Enter on the Start button)"),
    ("Runs tab", ""),
    ("← →  h l", "diagnostics of the previous / next seed"),
    (
        "s",
        "stop after the current epoch (finished epochs are kept)",
    ),
    ("p", "save the chart as a PNG next to the runs"),
    (
        "d",
        "every logged column over all epochs (↑↓ scroll) / back to the chart",
    ),
    (
        "v",
        "value map of a tabular run (two runs side by side), live / back to the chart",
    ),
    ("Past runs tab", ""),
    (
        "Space",
        "select a run, or on a name all its seeds, to compare",
    ),
    ("Enter", "chart over the whole pane / back to the list"),
    (
        "c  r  p",
        "clear the selection / look again / save the comparison PNG",
    ),
    (
        "R",
        "resume the run under the cursor if it was interrupted (from its last checkpoint)",
    ),
    ("u", "why some runs could not be read (any key closes it)"),
];

/// From this width on the New tab shows its information beside the form, not below it.
const WIDE: u16 = 110;
/// The least rows of the information box below the form: its top border and 5 lines.
const INFO_MIN_HEIGHT: u16 = 6;
/// Rows of fields the form keeps (narrow screens) when the information box below it grows to
/// list every problem in full (an unknown environment's list of native ids, say).
const FORM_MIN_ROWS: u16 = 5;

const FOOTER_NEW: &[(&str, &str)] = &[
    ("↑↓", "field"),
    ("←→", "choose"),
    ("Enter", "edit"),
    ("r", "launch"),
    ("Tab", "runs"),
    ("q", "back"),
];

const FOOTER_RUNS: &[(&str, &str)] = &[
    ("↑↓", "experiment"),
    ("←→", "seed"),
    ("s", "stop"),
    ("p", "save PNG"),
    ("d", "diagnostics"),
    ("Tab", "past"),
    ("q", "back"),
];

const FOOTER_PAST: &[(&str, &str)] = &[
    ("↑↓", "move"),
    ("Space", "select"),
    ("Enter", "zoom"),
    ("R", "resume"),
    ("p", "save PNG"),
    ("q", "back"),
];
