//! `Pendulum-v1`: swing a pendulum up and hold it upright with a limited torque.
//!
//! As in Gymnasium's `pendulum.py` (default gravity `g = 10.0`).
//!
//! * State `[theta, theta_dot]`: angle from upright (rad, counter-clockwise positive, not
//!   wrapped) and angular velocity.
//! * Observation `[cos theta, sin theta, theta_dot]`.
//! * Action: one torque, clipped to `[-2, 2]`.
//! * Reward: `-(angle² + 0.1 theta_dot² + 0.001 u²)` with `angle` = theta normalised into
//!   `[-pi, pi)` and `u` the clipped torque; at best 0 (upright, still, no torque).
//! * Never terminates; truncated after 200 steps.
//! * Start: theta uniform in `[-pi, pi)`, theta_dot uniform in `[-1, 1)`.
//!
//! A uniform rod of mass `m = 1` and length `l = 1` on a pivot, stepped with semi-implicit
//! Euler over `dt = 0.05 s`:
//!
//! ```text
//! theta_dot += (3 g / (2 l) * sin(theta) + 3 / (m l²) * u) * dt,  clipped to [-8, 8]
//! theta     += theta_dot * dt                                    (with the new theta_dot)
//! ```
//!
//! **Precision.** The torque arrives as float32 and numpy keeps `u²` and `3 u` in float32;
//! we do the same, and square as Python does (`py_square` in `mod.rs`), so the numbers agree with
//! Gymnasium's to the last bit.

use std::f64::consts::PI;

use rand_chacha::ChaCha8Rng;

use super::text_art::{cell, Canvas};
use super::{continuous_action, py_square, py_square_f32, state_array, uniform, Dynamics};
use crate::env::{Action, EnvResult, Space};

const MAX_SPEED: f64 = 8.0;
const MAX_TORQUE: f32 = 2.0;
const DT: f64 = 0.05;
const GRAVITY: f64 = 10.0;
const MASS: f64 = 1.0;
const LENGTH: f64 = 1.0;

pub struct Pendulum {
    /// `[theta, theta_dot]`.
    state: [f64; 2],
    /// The clipped torque of the last step, for rendering.
    last_torque: Option<f32>,
    observation_space: Space,
    action_space: Space,
}

impl Pendulum {
    pub fn new() -> Self {
        let high = vec![1.0, 1.0, MAX_SPEED as f32];
        Pendulum {
            state: [0.0; 2],
            last_torque: None,
            observation_space: Space::Box {
                low: high.iter().map(|h| -h).collect(),
                high,
                shape: vec![3],
            },
            action_space: Space::uniform_box(-MAX_TORQUE, MAX_TORQUE, 1),
        }
    }
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

/// The angle `x` moved by whole turns into `[-pi, pi)`.
fn angle_normalize(x: f64) -> f64 {
    // Python's `%` (like `rem_euclid` for a positive divisor) never returns a negative value.
    (x + PI).rem_euclid(2.0 * PI) - PI
}

impl Dynamics for Pendulum {
    fn id(&self) -> &'static str {
        "Pendulum-v1"
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        200
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) {
        self.state = [uniform(rng, -PI, PI), uniform(rng, -1.0, 1.0)];
        self.last_torque = None;
    }

    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)> {
        let u = continuous_action(self.id(), 1, action)?[0].clamp(-MAX_TORQUE, MAX_TORQUE);
        let [theta, theta_dot] = self.state;

        // The cost of the state we are leaving and of the torque applied.
        let torque_cost = (0.001_f32 * py_square_f32(u)) as f64;
        let cost = py_square(angle_normalize(theta)) + 0.1 * py_square(theta_dot) + torque_cost;

        let gravity_acc = 3.0 * GRAVITY / (2.0 * LENGTH) * theta.sin();
        let torque_acc = (3.0 / (MASS * LENGTH * LENGTH)) as f32 * u;
        let new_theta_dot =
            (theta_dot + (gravity_acc + torque_acc as f64) * DT).clamp(-MAX_SPEED, MAX_SPEED);
        let new_theta = theta + new_theta_dot * DT;

        self.state = [new_theta, new_theta_dot];
        self.last_torque = Some(u);
        Ok((-cost, false))
    }

    fn observe(&self) -> Vec<f32> {
        let [theta, theta_dot] = self.state;
        vec![theta.cos() as f32, theta.sin() as f32, theta_dot as f32]
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        self.state = state_array(self.id(), "theta, theta_dot", state)?;
        Ok(())
    }

    fn render_text(&self) -> String {
        let [theta, theta_dot] = self.state;
        // 8 columns and 4 rows per metre; the rod is 1 m long.
        const WIDTH: usize = 21;
        const HEIGHT: usize = 9;
        let pivot = (10.0, 4.0);
        // Counter-clockwise positive, 0 = upright: the tip is at (-sin, cos).
        let tip = (pivot.0 - theta.sin() * 8.0, pivot.1 - theta.cos() * 4.0);
        let mut canvas = Canvas::new(WIDTH, HEIGHT);
        canvas.segment(pivot, tip);
        canvas.put(pivot.0 as i64, pivot.1 as i64, '@');
        canvas.put(cell(tip.0), cell(tip.1), 'O');
        let torque = match self.last_torque {
            Some(u) if u > 0.0 => format!("{u:+.2} (counter-clockwise)"),
            Some(u) if u < 0.0 => format!("{u:+.2} (clockwise)"),
            Some(u) => format!("{u:+.2}"),
            None => "none yet".to_string(),
        };
        format!(
            "{}\nangle {:+.0}° from upright  ang.vel {theta_dot:+.2}  torque {torque}",
            canvas.render(),
            angle_normalize(theta).to_degrees()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::native::{make_native, NativeEnv};

    fn pendulum() -> Box<dyn NativeEnv> {
        make_native("Pendulum-v1").expect("Pendulum-v1")
    }

    #[test]
    fn spaces_are_gymnasiums() {
        let env = pendulum();
        assert_eq!(env.action_space(), &Space::uniform_box(-2.0, 2.0, 1));
        let Space::Box { high, .. } = env.observation_space() else {
            panic!("observation space should be a box");
        };
        assert_eq!(high, &vec![1.0, 1.0, 8.0]);
    }

    #[test]
    fn angle_normalize_matches_pythons_modulo() {
        assert!((angle_normalize(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((angle_normalize(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert_eq!(angle_normalize(0.5), 0.5 + PI - PI);
        assert_eq!(angle_normalize(PI), -PI);
    }

    #[test]
    fn upright_and_still_costs_nothing_and_torque_is_clipped() {
        let mut env = pendulum();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.0, 0.0]).expect("set_state");
        let step = env.step(&Action::Continuous(vec![0.0])).expect("step");
        assert_eq!(step.reward, 0.0);
        assert!(!step.terminated);
        assert_eq!(step.obs, vec![1.0, 0.0, 0.0]);

        env.set_state(&[0.0, 0.0]).expect("set_state");
        let big = env.step(&Action::Continuous(vec![50.0])).expect("step");
        env.set_state(&[0.0, 0.0]).expect("set_state");
        let max = env.step(&Action::Continuous(vec![2.0])).expect("step");
        assert_eq!(big, max);
        assert!((max.reward + 0.004).abs() < 1e-9);
    }
}
