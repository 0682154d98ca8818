//! The native environments against trajectories recorded from Gymnasium.
//!
//! `tests/fixtures/record_gym_trajectories.py` played a few episodes of each Gymnasium
//! environment and saved, per episode, the exact internal state after `reset`, the actions
//! taken, and every `(obs, reward, terminated, truncated)` that came back. Here each native
//! environment is put into the same initial state and given the same actions; observations
//! and rewards must agree to 1e-5 (relative for values above 1) and the flags exactly.
//!
//! `gym_InvertedPendulum-v5.json` comes from MuJoCo and checks that `InvertedPendulum-rs-v0`
//! moves like MuJoCo's `InvertedPendulum-v5` (away from the ends of the rail, where MuJoCo's
//! soft limit and our hard stop differ; the recorded episodes stay clear of them).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use spinup::env::native::{make_native, NativeEnv};
use spinup::env::Action;

const TOLERANCE: f64 = 1e-5;

#[derive(Deserialize)]
struct Fixture {
    env_id: String,
    native_id: String,
    gymnasium_version: String,
    max_episode_steps: usize,
    state_layout: String,
    episodes: Vec<Episode>,
}

#[derive(Deserialize)]
struct Episode {
    seed: u64,
    policy: String,
    /// Readable copy of `initial_state_bits`.
    initial_state: Vec<f64>,
    /// The float64 bit patterns of Gymnasium's state, to restore it exactly.
    initial_state_bits: Vec<u64>,
    initial_obs: Vec<f64>,
    actions: Vec<RecordedAction>,
    steps: Vec<RecordedStep>,
    /// "terminated", "truncated", or "cut" (recording stopped early).
    ended: String,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum RecordedAction {
    Discrete(usize),
    Continuous(Vec<f32>),
}

#[derive(Deserialize)]
struct RecordedStep {
    obs: Vec<f64>,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

fn fixtures_dir() -> PathBuf {
    // `file!()` is relative to the package root, or absolute when this file is compiled from
    // elsewhere; either way its folder holds `fixtures/`.
    let this_file = Path::new(file!());
    let this_file = if this_file.is_absolute() {
        this_file.to_path_buf()
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(this_file)
    };
    this_file
        .parent()
        .map(|dir| dir.join("fixtures"))
        .unwrap_or_else(|| PathBuf::from("tests/fixtures"))
}

fn load(name: &str) -> Fixture {
    let path = fixtures_dir().join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|err| {
        panic!(
            "cannot read {}: {err}\nRegenerate the fixtures with \
             `.venv/bin/python tests/fixtures/record_gym_trajectories.py`",
            path.display()
        )
    });
    serde_json::from_str(&text).unwrap_or_else(|err| panic!("{}: bad JSON: {err}", path.display()))
}

fn close(ours: f64, theirs: f64) -> bool {
    (ours - theirs).abs() <= TOLERANCE * theirs.abs().max(1.0)
}

/// Replays one episode: the largest difference seen, or where it first disagrees.
fn replay_episode(
    env: &mut dyn NativeEnv,
    fixture: &Fixture,
    episode: &Episode,
) -> Result<f64, String> {
    // The recorded state, bit for bit. (Its readable copy can be one unit in the last place
    // off once parsed: serde_json's default float parsing is not exactly rounded.)
    let state: Vec<f64> = episode
        .initial_state_bits
        .iter()
        .map(|&b| f64::from_bits(b))
        .collect();
    let agree = state.len() == episode.initial_state.len()
        && state
            .iter()
            .zip(&episode.initial_state)
            .all(|(a, b)| close(*a, *b));
    assert!(agree, "initial_state and initial_state_bits differ");

    env.reset(Some(episode.seed)).expect("reset");
    if let Err(err) = env.set_state(&state) {
        return Err(format!("set_state({state:?}) failed: {err}"));
    }
    let mut largest = compare_obs(&env.observe(), &episode.initial_obs)
        .map_err(|msg| format!("initial observation: {msg}"))?;
    assert_eq!(
        episode.actions.len(),
        episode.steps.len(),
        "one action per step"
    );

    for (t, (action, expected)) in episode.actions.iter().zip(&episode.steps).enumerate() {
        let action = match action {
            RecordedAction::Discrete(i) => Action::Discrete(*i),
            RecordedAction::Continuous(v) => Action::Continuous(v.clone()),
        };
        let where_ = format!("step {} (action {action:?})", t + 1);
        let step = env
            .step(&action)
            .map_err(|err| format!("{where_}: step failed: {err}"))?;
        let obs_difference =
            compare_obs(&step.obs, &expected.obs).map_err(|msg| format!("{where_}: {msg}"))?;
        largest = largest.max(obs_difference);
        if !close(step.reward, expected.reward) {
            return Err(format!(
                "{where_}: reward = {} but Gymnasium gave {}",
                step.reward, expected.reward
            ));
        }
        largest = largest.max((step.reward - expected.reward).abs());
        if step.terminated != expected.terminated {
            return Err(format!(
                "{where_}: terminated = {} but Gymnasium gave {} (obs {:?})",
                step.terminated, expected.terminated, step.obs
            ));
        }
        if step.truncated != expected.truncated {
            return Err(format!(
                "{where_}: truncated = {} but Gymnasium gave {} (time limit {})",
                step.truncated, expected.truncated, fixture.max_episode_steps
            ));
        }
    }
    Ok(largest)
}

/// The largest difference between two observations, or a message naming the first value
/// out of tolerance.
fn compare_obs(ours: &[f32], theirs: &[f64]) -> Result<f64, String> {
    if ours.len() != theirs.len() {
        return Err(format!(
            "obs has {} values, Gymnasium's has {}",
            ours.len(),
            theirs.len()
        ));
    }
    let mut largest: f64 = 0.0;
    for (i, (&a, &b)) in ours.iter().zip(theirs).enumerate() {
        // Our observations are float32, so measure against Gymnasium's rounded to float32.
        let difference = (a as f64 - b as f32 as f64).abs();
        if !close(a as f64, b) {
            return Err(format!(
                "obs[{i}] = {a} but Gymnasium gave {b} (difference {difference:.3e}); \
                 whole obs {ours:?} vs {theirs:?}"
            ));
        }
        largest = largest.max(difference);
    }
    Ok(largest)
}

fn replay(file: &str) {
    let fixture = load(file);
    assert!(
        !fixture.gymnasium_version.is_empty(),
        "{file}: no gymnasium version"
    );
    let mut env = make_native(&fixture.native_id)
        .unwrap_or_else(|err| panic!("{file}: cannot make {}: {err}", fixture.native_id));
    assert_eq!(
        env.max_episode_steps(),
        Some(fixture.max_episode_steps),
        "{}: time limit differs from Gymnasium's {}",
        fixture.native_id,
        fixture.env_id
    );
    assert!(!fixture.episodes.is_empty(), "{file}: no episodes");

    let mut failures = Vec::new();
    let mut largest: f64 = 0.0;
    let mut steps = 0;
    for (i, episode) in fixture.episodes.iter().enumerate() {
        let last = episode.steps.last().expect("episodes have steps");
        match episode.ended.as_str() {
            "terminated" => assert!(last.terminated, "{file} episode {i}"),
            "truncated" => assert!(last.truncated, "{file} episode {i}"),
            _ => {}
        }
        steps += episode.steps.len();
        match replay_episode(env.as_mut(), &fixture, episode) {
            Ok(difference) => largest = largest.max(difference),
            Err(msg) => failures.push(format!(
                "{} vs Gymnasium {} {} (state [{}]), episode {i} (seed {}, policy {}): {msg}",
                fixture.native_id,
                fixture.gymnasium_version,
                fixture.env_id,
                fixture.state_layout,
                episode.seed,
                episode.policy
            )),
        }
    }
    assert!(failures.is_empty(), "{file}:\n{}", failures.join("\n"));
    // Shown with `cargo test -- --nocapture`. (Differences of one unit in the last place
    // come from reading the JSON: serde_json's default float parsing is not exactly rounded.)
    eprintln!(
        "{}: {} episodes, {steps} steps agree with Gymnasium {} {}; largest difference {largest:.1e}",
        fixture.native_id,
        fixture.episodes.len(),
        fixture.gymnasium_version,
        fixture.env_id
    );
}

#[test]
fn cartpole_matches_gymnasium() {
    replay("gym_CartPole-v1.json");
}

#[test]
fn acrobot_matches_gymnasium() {
    replay("gym_Acrobot-v1.json");
}

#[test]
fn mountain_car_matches_gymnasium() {
    replay("gym_MountainCar-v0.json");
}

#[test]
fn continuous_mountain_car_matches_gymnasium() {
    replay("gym_MountainCarContinuous-v0.json");
}

#[test]
fn pendulum_matches_gymnasium() {
    replay("gym_Pendulum-v1.json");
}

#[test]
fn inverted_pendulum_rs_matches_mujoco_inverted_pendulum_v5() {
    replay("gym_InvertedPendulum-v5.json");
}

/// The fixtures include episodes ending both ways where the environment allows it, so the
/// flags are really exercised.
#[test]
fn fixtures_cover_terminations_and_truncations() {
    let ends = |file: &str| -> Vec<String> {
        load(file).episodes.into_iter().map(|ep| ep.ended).collect()
    };
    for file in [
        "gym_CartPole-v1.json",
        "gym_MountainCar-v0.json",
        "gym_MountainCarContinuous-v0.json",
    ] {
        let ends = ends(file);
        assert!(ends.iter().any(|e| e == "terminated"), "{file}: {ends:?}");
        assert!(ends.iter().any(|e| e == "truncated"), "{file}: {ends:?}");
    }
    assert!(ends("gym_Acrobot-v1.json")
        .iter()
        .any(|e| e == "terminated"));
    assert!(ends("gym_Pendulum-v1.json")
        .iter()
        .any(|e| e == "truncated"));
    assert!(ends("gym_InvertedPendulum-v5.json")
        .iter()
        .any(|e| e == "terminated"));
}
