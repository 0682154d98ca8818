//! The native grid worlds (`src/env/native/grid.rs`) against Gymnasium 1.4's own, recorded in
//! `tests/fixtures/gym_grid_worlds.json` by `tests/fixtures/record_grid_worlds.py`: the same
//! model table entry by entry (probabilities, next states, rewards, terminal flags, in
//! Gymnasium's order), the same initial-state distribution and time limit, and every recorded
//! episode replayed step by step.
//!
//! A deterministic world must produce each recorded step itself. On a slippery lake the two
//! generators differ (numpy against ChaCha8), so there each recorded outcome must be one that
//! the native table gives positive probability, with the same reward and flags; the native
//! environment is then put into the recorded state and the episode goes on.

use serde_json::Value;
use spinup::env::native::grid::GridWorld;
use spinup::env::native::{self, NativeEnv, TimeLimit};
use spinup::env::{Action, Env, Space};

fn fixture() -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/gym_grid_worlds.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn world(case: &Value) -> GridWorld {
    let id = case["id"].as_str().unwrap();
    match case["kwargs"].get("is_slippery").and_then(Value::as_bool) {
        Some(false) => {
            GridWorld::frozen_lake("FrozenLake-v1", &native::grid::LAKE_4X4, false, 100).unwrap()
        }
        _ => native::grid_world(id).unwrap(),
    }
}

fn name(case: &Value) -> String {
    format!("{} {}", case["id"].as_str().unwrap(), case["kwargs"])
}

#[test]
fn the_models_equal_gymnasiums_entry_by_entry() {
    let fx = fixture();
    assert_eq!(fx["gymnasium"], "1.4.0");
    let cases = fx["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 4);
    for case in cases {
        let w = world(case);
        let m = w.model();
        let what = name(case);
        assert_eq!(
            m.n_states as u64,
            case["n_states"].as_u64().unwrap(),
            "{what}"
        );
        assert_eq!(
            m.n_actions as u64,
            case["n_actions"].as_u64().unwrap(),
            "{what}"
        );
        let initial: Vec<f64> = case["initial"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert_eq!(m.initial, initial, "{what}: initial-state distribution");
        for (s, per_action) in case["p"].as_array().unwrap().iter().enumerate() {
            for (a, outcomes) in per_action.as_array().unwrap().iter().enumerate() {
                let theirs = outcomes.as_array().unwrap();
                let ours = &m.p[s][a];
                assert_eq!(ours.len(), theirs.len(), "{what}: P[{s}][{a}]");
                for (o, t) in ours.iter().zip(theirs) {
                    let t = t.as_array().unwrap();
                    assert!(
                        (o.prob - t[0].as_f64().unwrap()).abs() < 1e-15
                            && o.next as u64 == t[1].as_u64().unwrap()
                            && o.reward == t[2].as_f64().unwrap()
                            && o.terminated == t[3].as_bool().unwrap(),
                        "{what}: P[{s}][{a}]: ours {o:?}, Gymnasium's {t:?}"
                    );
                }
            }
        }
        let env = TimeLimit::new(w);
        assert_eq!(
            env.max_episode_steps().map(|n| n as u64),
            case["max_episode_steps"].as_u64(),
            "{what}: time limit"
        );
        assert_eq!(env.observation_space(), &Space::Discrete(m_states(case)));
        assert_eq!(env.action_space(), &Space::Discrete(4));
    }
}

fn m_states(case: &Value) -> usize {
    case["n_states"].as_u64().unwrap() as usize
}

#[test]
fn recorded_episodes_replay() {
    let fx = fixture();
    let mut truncations = 0;
    let mut terminations = 0;
    for case in fx["cases"].as_array().unwrap() {
        let what = name(case);
        let model = world(case).model().clone();
        let deterministic = model.p.iter().flatten().all(|o| o.len() == 1);
        for ep in case["episodes"].as_array().unwrap() {
            let seed = ep["seed"].as_u64().unwrap();
            let mut env = TimeLimit::new(world(case));
            let obs = env.reset(Some(seed)).unwrap();
            let start = ep["reset_obs"].as_u64().unwrap() as usize;
            assert!(
                model.initial[start] > 0.0,
                "{what}: Gymnasium started in {start}"
            );
            assert_eq!(obs.len(), 1);
            assert!(model.initial[obs[0] as usize] > 0.0);
            env.set_state(&[start as f64]).unwrap();
            let mut s = start;
            for (i, step) in ep["steps"].as_array().unwrap().iter().enumerate() {
                let a = step["action"].as_u64().unwrap() as usize;
                let (next, reward) = (
                    step["obs"].as_u64().unwrap() as usize,
                    step["reward"].as_f64().unwrap(),
                );
                let (term, trunc) = (
                    step["terminated"].as_bool().unwrap(),
                    step["truncated"].as_bool().unwrap(),
                );
                let got = env.step(&Action::Discrete(a)).unwrap();
                let at = format!("{what} seed {seed} step {i}: from {s} by {a}");
                assert_eq!(got.truncated, trunc, "{at}: truncated");
                if deterministic {
                    assert_eq!(
                        (got.obs[0] as usize, got.reward, got.terminated),
                        (next, reward, term),
                        "{at}"
                    );
                } else {
                    assert!(
                        model.p[s][a].iter().any(|o| o.prob > 0.0
                            && o.next == next
                            && o.reward == reward
                            && o.terminated == term),
                        "{at}: Gymnasium's outcome ({next}, {reward}, {term}) is not in our table"
                    );
                    env.set_state(&[next as f64]).unwrap();
                }
                truncations += trunc as usize;
                terminations += term as usize;
                s = next;
            }
        }
    }
    // The fixture covers both ways an episode ends.
    assert!(
        truncations >= 2 && terminations >= 3,
        "{truncations} {terminations}"
    );
}

#[test]
fn the_lake_never_truncates_the_cliff_and_the_lake_does_at_its_limit() {
    // Bumping into the top-left corner on the deterministic lake: truncated at step 100.
    let lake =
        GridWorld::frozen_lake("FrozenLake-v1", &native::grid::LAKE_4X4, false, 100).unwrap();
    let mut env = TimeLimit::new(lake);
    env.reset(Some(0)).unwrap();
    for i in 1..=100 {
        let step = env.step(&Action::Discrete(0)).unwrap();
        assert_eq!(step.truncated, i == 100, "step {i}");
    }
    // The cliff walk has no time limit: 5000 steps into the wall, never truncated.
    let mut cliff = TimeLimit::new(GridWorld::cliff_walking());
    cliff.reset(Some(0)).unwrap();
    assert_eq!(cliff.max_episode_steps(), None);
    for _ in 0..5000 {
        assert!(!cliff.step(&Action::Discrete(3)).unwrap().truncated);
    }
}

#[test]
fn the_grid_ids_are_made_natively() {
    for id in native::GRID_IDS {
        let env = native::make_native(id).unwrap();
        assert_eq!(env.id(), *id);
        assert!(env.observation_space().is_discrete());
    }
    let err = native::grid_world("Taxi-v4").err().unwrap().to_string();
    assert!(
        err.contains("not a grid world") && err.contains("CliffWalking-v1"),
        "{err}"
    );
}
