//! Live parity: every native classic-control environment against Gymnasium's own, running in
//! Python through the bridge.
//!
//! Both start from the same state (Gymnasium's `env.unwrapped.state`, copied into the native
//! environment with `set_state`), take the same actions, and must agree on every observation
//! and reward to 1e-5 and on both episode-ending flags. Actions are drawn uniformly from the
//! action space. (Not beyond it: the bridge clips continuous actions to the bounds before
//! Gymnasium sees them, while MountainCarContinuous, in Python as natively, charges its action
//! penalty on the unclipped action.)
//!
//! Needs Python's `gymnasium`; without it the tests fail, unless the learner chose the
//! native-only tutor (`tests/common/deps.rs`).
#![cfg(feature = "gymnasium")]

use pyo3::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spinup::env::gym::{self, GymEnv};
use spinup::env::native::{self, NativeEnv};
use spinup::env::{Action, Env, Space};

#[path = "common/deps.rs"]
mod deps;

const TOLERANCE: f64 = 1e-5;
const STEPS_PER_ENV: usize = 1500;

/// Gymnasium's `env.unwrapped.state`, flattened to f64s.
fn python_state(env: &GymEnv) -> Vec<f64> {
    Python::attach(|py| -> PyResult<Vec<f64>> {
        let numpy = py.import("numpy")?;
        let state = env
            .python_env()
            .bind(py)
            .getattr("unwrapped")?
            .getattr("state")?;
        numpy
            .call_method1("asarray", (state, "float64"))?
            .call_method0("ravel")?
            .call_method0("tolist")?
            .extract()
    })
    .expect("reading env.unwrapped.state")
}

fn random_action(space: &Space, rng: &mut ChaCha8Rng) -> Action {
    match space {
        Space::Discrete(n) => Action::Discrete(rng.random_range(0..*n)),
        Space::Box { low, high, .. } => Action::Continuous(
            low.iter()
                .zip(high)
                .map(|(lo, hi)| rng.random_range(*lo..=*hi))
                .collect(),
        ),
    }
}

/// Every other episode, a policy that pumps energy into the system (push along the velocity),
/// so that the goal-reaching terminations of the mountain cars and Acrobot are compared too.
fn pumping_action(id: &str, obs: &[f32]) -> Option<Action> {
    let along = |velocity: f32| velocity >= 0.0;
    match id {
        "MountainCar-v0" => Some(Action::Discrete(if along(obs[1]) { 2 } else { 0 })),
        "MountainCarContinuous-v0" => Some(Action::Continuous(vec![if along(obs[1]) {
            1.0
        } else {
            -1.0
        }])),
        // Acrobot: torque the second joint along its own velocity.
        "Acrobot-v1" => Some(Action::Discrete(if along(obs[5]) { 2 } else { 0 })),
        _ => None,
    }
}

fn assert_close(id: &str, step: usize, what: &str, ours: &[f32], theirs: &[f32]) {
    assert_eq!(ours.len(), theirs.len(), "{id} step {step}: {what} length");
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        assert!(
            (f64::from(*a) - f64::from(*b)).abs() <= TOLERANCE,
            "{id} step {step}: {what}[{i}] native {a} vs Gymnasium {b}\n native {ours:?}\n gym    {theirs:?}"
        );
    }
}

/// Reset Gymnasium with `seed` and start the native env from the same state.
fn start_both(id: &str, gym_env: &mut GymEnv, ours: &mut dyn NativeEnv, seed: u64) {
    let gym_obs = gym_env.reset(Some(seed)).expect("Gymnasium reset");
    // A native reset restarts its time limit; set_state then copies Gymnasium's start state.
    ours.reset(Some(seed)).expect("native reset");
    ours.set_state(&python_state(gym_env))
        .expect("native set_state");
    assert_close(id, 0, "reset observation", &ours.observe(), &gym_obs);
}

fn check_parity(id: &str) {
    let mut gym_env = gym::make(id).unwrap_or_else(|e| panic!("Gymnasium {id}: {e}"));
    let mut ours = native::make_native(id).unwrap_or_else(|e| panic!("native {id}: {e}"));
    assert_eq!(
        ours.action_space(),
        gym_env.action_space(),
        "{id}: action space"
    );
    assert_eq!(
        ours.observation_space(),
        gym_env.observation_space(),
        "{id}: observation space"
    );
    assert_eq!(
        ours.max_episode_steps(),
        gym_env.max_episode_steps(),
        "{id}: time limit"
    );

    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let mut seed = 0;
    start_both(id, &mut gym_env, ours.as_mut(), seed);
    let (mut episodes, mut terminations) = (1, 0);
    let mut obs = ours.observe();
    for step in 1..=STEPS_PER_ENV {
        let action = match pumping_action(id, &obs) {
            Some(action) if episodes % 2 == 0 => action,
            _ => random_action(ours.action_space(), &mut rng),
        };
        let theirs = gym_env.step(&action).expect("Gymnasium step");
        let mine = ours.step(&action).expect("native step");
        assert_close(id, step, "observation", &mine.obs, &theirs.obs);
        assert!(
            (mine.reward - theirs.reward).abs() <= TOLERANCE,
            "{id} step {step}: reward native {} vs Gymnasium {}",
            mine.reward,
            theirs.reward
        );
        assert_eq!(
            mine.terminated, theirs.terminated,
            "{id} step {step}: terminated"
        );
        assert_eq!(
            mine.truncated, theirs.truncated,
            "{id} step {step}: truncated"
        );
        obs = mine.obs;
        if theirs.terminated || theirs.truncated {
            terminations += usize::from(theirs.terminated);
            episodes += 1;
            seed += 1;
            start_both(id, &mut gym_env, ours.as_mut(), seed);
            obs = ours.observe();
        }
    }
    eprintln!(
        "{id}: {STEPS_PER_ENV} steps over {episodes} episodes ({terminations} terminated) match"
    );
}

macro_rules! parity_tests {
    ($($name:ident => $id:literal),* $(,)?) => {$(
        #[test]
        fn $name() {
            if !deps::gymnasium() {
                return;
            }
            check_parity($id);
        }
    )*};
}

parity_tests! {
    cartpole_matches_gymnasium => "CartPole-v1",
    acrobot_matches_gymnasium => "Acrobot-v1",
    mountain_car_matches_gymnasium => "MountainCar-v0",
    mountain_car_continuous_matches_gymnasium => "MountainCarContinuous-v0",
    pendulum_matches_gymnasium => "Pendulum-v1",
}
