//! What the Gymnasium bridge costs: HalfCheetah-v5 stepped with random actions through
//! `GymEnv` (Rust → pyo3 → Python), against a plain Python loop stepping the very same
//! environment object inside the same interpreter.
//!
//!     cargo bench --bench gym_overhead
//!
//! Prints microseconds per step for both and their ratio (target: within 1.2x). Needs
//! Python's `gymnasium[mujoco]`; without it the bench says so and exits.

use std::ffi::CString;
use std::time::Instant;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spinup::env::gym::{self, GymEnv};
use spinup::env::{Action, Env};

const ID: &str = "HalfCheetah-v5";
const STEPS: usize = 5_000;
const ROUNDS: usize = 5;

/// Seconds for `STEPS` steps through the bridge.
fn rust_loop(env: &mut GymEnv, rng: &mut ChaCha8Rng) -> f64 {
    let dim = env.action_space().flat_dim();
    let start = Instant::now();
    for _ in 0..STEPS {
        let action = Action::Continuous((0..dim).map(|_| rng.random_range(-1.0..=1.0)).collect());
        let step = env.step(&action).expect("step");
        if step.terminated || step.truncated {
            env.reset(None).expect("reset");
        }
    }
    start.elapsed().as_secs_f64()
}

/// Seconds for `STEPS` steps of the same loop written in Python. With `drawn_in_advance`
/// the random actions are made before the clock starts, so only stepping is timed: the
/// strictest comparison for the bridge, which makes its actions inside the timed loop.
fn python_loop(env: &GymEnv, drawn_in_advance: bool) -> f64 {
    let (before, draw) = if drawn_in_advance {
        (
            format!(
                "actions = list(rng.uniform(low, high, ({STEPS}, low.size)).astype(np.float32))"
            ),
            "actions.pop()",
        )
    } else {
        (String::new(), "rng.uniform(low, high).astype(np.float32)")
    };
    let code = format!(
        "
import time
import numpy as np
rng = np.random.default_rng(0)
low, high = env.action_space.low, env.action_space.high
{before}
start = time.perf_counter()
for _ in range({STEPS}):
    action = {draw}
    obs, reward, terminated, truncated, info = env.step(action)
    if terminated or truncated:
        env.reset()
seconds = time.perf_counter() - start
"
    );
    Python::attach(|py| -> PyResult<f64> {
        let code = CString::new(code)?;
        let locals = PyDict::new(py);
        locals.set_item("env", env.python_env().bind(py))?;
        py.run(&code, Some(&locals), None)?;
        locals
            .get_item("seconds")?
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err("seconds"))?
            .extract()
    })
    .expect("Python loop")
}

fn main() {
    if let Err(why) = gym::mujoco_available() {
        eprintln!("skipping the {ID} benchmark: {why}");
        return;
    }
    let mut env = gym::make(ID).expect("make HalfCheetah-v5");
    env.reset(Some(0)).expect("reset");
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    // Warm up both paths (imports, caches, CPU frequency).
    rust_loop(&mut env, &mut rng);
    python_loop(&env, false);

    // Interleave the loops so that all see the same machine conditions; keep each one's best.
    let (mut rust, mut python, mut python_stepping) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for _ in 0..ROUNDS {
        rust = rust.min(rust_loop(&mut env, &mut rng));
        python = python.min(python_loop(&env, false));
        python_stepping = python_stepping.min(python_loop(&env, true));
    }
    let per_step = |seconds: f64| seconds / STEPS as f64 * 1e6;
    println!("{ID}, {STEPS} random steps, best of {ROUNDS} rounds:");
    println!(
        "  through the bridge (Rust):              {:8.2} us/step",
        per_step(rust)
    );
    println!(
        "  Python loop:                            {:8.2} us/step",
        per_step(python)
    );
    println!(
        "  Python loop, actions drawn in advance:  {:8.2} us/step",
        per_step(python_stepping)
    );
    println!(
        "  ratio bridge / Python loop: {:.3}x; bridge / stepping alone: {:.3}x (target <= 1.2x)",
        rust / python,
        rust / python_stepping
    );
}
