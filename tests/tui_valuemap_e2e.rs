//! End-to-end test of the value map in a real terminal: the `spinup-tutor` binary in a tmux
//! pane of 80x24, driven with `send-keys` and read with `capture-pane`. A value iteration run
//! on FrozenLake-v1 is launched from the Experiments form, and `v` in the Runs tab shows its
//! state values with the greedy action in each cell (then `v` goes back to the chart of its
//! residual per sweep). Everything happens in a temporary folder (HOME, SPINUP_TUTOR_HOME, the
//! data directory). Without tmux the test is skipped with a note, except under `CI`.

use std::path::PathBuf;

#[path = "common/tmux.rs"]
mod tmux;
use tmux::{start_tutor, tmux_or_skip};

#[test]
fn v_in_the_runs_tab_shows_the_value_map_of_a_value_iteration_run() {
    if !tmux_or_skip("tui_valuemap_e2e") {
        return;
    }
    let tmp = tempfile::tempdir().expect("a temporary folder");
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let socket = format!("spinup-valuemap-e2e-{}", std::process::id());
    let tmux = start_tutor(tmp.path(), &bin, "vmap", socket);

    // The form, its Algorithm field moved on (→) until it is value_iteration: the
    // environment becomes FrozenLake-v1, the algorithm's default.
    tmux.keys(&["e"]);
    tmux.wait_text("New experiment: ppo", 10);
    for _ in 0..20 {
        if tmux.screen().contains("New experiment: value_iteration") {
            break;
        }
        tmux.keys(&["Right"]);
    }
    let s = tmux.wait_text("New experiment: value_iteration", 10);
    assert!(s.contains("FrozenLake-v1"), "{s}");
    // Launch; the run converges in a second or two.
    tmux.keys(&["r"]);
    let s = tmux.wait_for("the run to finish", 60, |s| s.contains("1 done"));
    assert!(s.contains("value_iteration on FrozenLake-v1"), "{s}");
    // Its chart: the residual per sweep.
    assert!(s.contains("Convergence") && s.contains("Sweep"), "{s}");

    // v: the value map in place of the chart, FrozenLake's 4x4 grid with its four holes,
    // the goal, the start, a greedy arrow in every other cell and the values.
    tmux.keys(&["v"]);
    let s = tmux.wait_text("arrows: greedy action", 10);
    assert!(
        s.contains("value_iteration on FrozenLake-v1 · sweep"),
        "the map's title:\n{s}"
    );
    assert!(!s.contains("Convergence"), "the chart is still shown:\n{s}");
    // The rows inside the map's box, above its range and legend.
    let grid: Vec<&str> = s
        .lines()
        .skip_while(|l| !l.contains("value_iteration on FrozenLake-v1 · sweep"))
        .skip(1)
        .take_while(|l| !l.contains("V from"))
        .collect();
    let arrows = grid
        .iter()
        .flat_map(|l| l.chars())
        .filter(|c| "↑↓←→".contains(*c))
        .count();
    // 16 cells: 4 holes and the goal have no arrow.
    assert_eq!(arrows, 11, "one arrow per non-terminal cell:\n{s}");
    let marks = |c: char| {
        grid.iter()
            .flat_map(|l| l.split(|ch: char| ch == '│' || ch.is_whitespace()))
            .filter(|w| *w == c.to_string())
            .count()
    };
    assert_eq!(marks('H'), 4, "the holes:\n{s}");
    assert_eq!(marks('G'), 1, "the goal:\n{s}");
    assert!(
        s.contains("S←"),
        "the start, with its greedy action (Left):\n{s}"
    );
    assert!(s.contains(".54"), "the start's value V(s0) = 0.54:\n{s}");
    // v again: back to the chart.
    tmux.keys(&["v"]);
    tmux.wait_text("Convergence", 10);
    tmux.keys(&["q", "q"]);
}
