//! `Acrobot-v1`: swing a two-link pendulum up by applying torque at the middle joint only.
//!
//! After Sutton & Barto, *Reinforcement Learning: An Introduction* (1998), section 11.3, as
//! implemented by RLPy and Gymnasium's `acrobot.py` ("book" dynamics, no torque noise).
//!
//! * State `[theta1, theta2, dtheta1, dtheta2]`: the angle of the first link from hanging
//!   straight down, the angle of the second link relative to the first, and their velocities.
//! * Observation `[cos theta1, sin theta1, cos theta2, sin theta2, dtheta1, dtheta2]`.
//! * Actions: `0`, `1`, `2` apply a torque of -1, 0, +1 N·m at the joint between the links.
//! * Reward: -1 per step, 0 on the step that reaches the goal.
//! * Terminated when the free end is more than one link length above the fixed pivot:
//!   `-cos(theta1) - cos(theta1 + theta2) > 1`; truncated after 500 steps.
//! * Start: all four state values uniform in `[-0.1, 0.1)`, stored as float32 as Gymnasium does.
//!
//! Each step integrates the equations of motion over `dt = 0.2 s` with one classical
//! fourth-order Runge–Kutta step (RK4), then wraps both angles into `[-pi, pi]` and clips the
//! velocities to `|dtheta1| <= 4 pi`, `|dtheta2| <= 9 pi`.

use std::f64::consts::PI;

use rand_chacha::ChaCha8Rng;

use super::text_art::{cell, Canvas};
use super::{discrete_action, py_square, state_array, uniform, Dynamics};
use crate::env::{Action, EnvResult, Space};

/// Seconds integrated per step.
const DT: f64 = 0.2;
const LINK_LENGTH_1: f64 = 1.0;
const LINK_LENGTH_2: f64 = 1.0;
const LINK_MASS_1: f64 = 1.0;
const LINK_MASS_2: f64 = 1.0;
/// Distance from each link's joint to its centre of mass.
const LINK_COM_POS_1: f64 = 0.5;
const LINK_COM_POS_2: f64 = 0.5;
/// Moment of inertia of each link about its centre of mass.
const LINK_MOI: f64 = 1.0;
const GRAVITY: f64 = 9.8;
const MAX_VEL_1: f64 = 4.0 * PI;
const MAX_VEL_2: f64 = 9.0 * PI;
const AVAILABLE_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];

pub struct Acrobot {
    /// `[theta1, theta2, dtheta1, dtheta2]`.
    state: [f64; 4],
    /// The torque of the last step, for rendering.
    last_torque: f64,
    observation_space: Space,
    action_space: Space,
}

impl Acrobot {
    pub fn new() -> Self {
        let high = [1.0, 1.0, 1.0, 1.0, MAX_VEL_1 as f32, MAX_VEL_2 as f32];
        Acrobot {
            state: [0.0; 4],
            last_torque: 0.0,
            observation_space: Space::Box {
                low: high.iter().map(|h| -h).collect(),
                high: high.to_vec(),
                shape: vec![6],
            },
            action_space: Space::Discrete(3),
        }
    }

    fn is_terminal(&self) -> bool {
        let [theta1, theta2, _, _] = self.state;
        -theta1.cos() - (theta2 + theta1).cos() > 1.0
    }
}

impl Default for Acrobot {
    fn default() -> Self {
        Self::new()
    }
}

/// The time derivative of `[theta1, theta2, dtheta1, dtheta2]` under joint torque `a`.
///
/// With `d1`, `d2` the terms of the inertia matrix and `phi1`, `phi2` the Coriolis, centrifugal
/// and gravity terms (Sutton & Barto's notation):
///
/// ```text
/// d1 = m1 lc1² + m2 (l1² + lc2² + 2 l1 lc2 cos θ2) + I1 + I2
/// d2 = m2 (lc2² + l1 lc2 cos θ2) + I2
/// φ2 = m2 lc2 g cos(θ1 + θ2 - π/2)
/// φ1 = -m2 l1 lc2 θ̇2² sin θ2 - 2 m2 l1 lc2 θ̇2 θ̇1 sin θ2 + (m1 lc1 + m2 l1) g cos(θ1 - π/2) + φ2
/// θ̈2 = (a + d2/d1 φ1 - m2 l1 lc2 θ̇1² sin θ2 - φ2) / (m2 lc2² + I2 - d2²/d1)
/// θ̈1 = -(d2 θ̈2 + φ1) / d1
/// ```
///
/// Squares of variables go through [`py_square`] as in Gymnasium (constants are exact).
fn derivatives(s: [f64; 4], a: f64) -> [f64; 4] {
    let (m1, m2) = (LINK_MASS_1, LINK_MASS_2);
    let l1 = LINK_LENGTH_1;
    let (lc1, lc2) = (LINK_COM_POS_1, LINK_COM_POS_2);
    let (i1, i2) = (LINK_MOI, LINK_MOI);
    let g = GRAVITY;
    let [theta1, theta2, dtheta1, dtheta2] = s;

    let d1 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * theta2.cos()) + i1 + i2;
    let d2 = m2 * (lc2 * lc2 + l1 * lc2 * theta2.cos()) + i2;
    let phi2 = m2 * lc2 * g * (theta1 + theta2 - PI / 2.0).cos();
    let phi1 = -m2 * l1 * lc2 * py_square(dtheta2) * theta2.sin()
        - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * theta2.sin()
        + (m1 * lc1 + m2 * l1) * g * (theta1 - PI / 2.0).cos()
        + phi2;
    // The "book" version (the NIPS paper's version drops the θ̇1² term).
    let ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * py_square(dtheta1) * theta2.sin() - phi2)
        / (m2 * lc2 * lc2 + i2 - py_square(d2) / d1);
    let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    [dtheta1, dtheta2, ddtheta1, ddtheta2]
}

/// One classical Runge–Kutta step of length `dt` for `ds/dt = derivatives(s, a)`:
/// `s + dt/6 (k1 + 2 k2 + 2 k3 + k4)`.
fn rk4_step(s: [f64; 4], a: f64, dt: f64) -> [f64; 4] {
    let shifted = |k: [f64; 4], h: f64| -> [f64; 4] { std::array::from_fn(|i| s[i] + h * k[i]) };
    let k1 = derivatives(s, a);
    let k2 = derivatives(shifted(k1, dt / 2.0), a);
    let k3 = derivatives(shifted(k2, dt / 2.0), a);
    let k4 = derivatives(shifted(k3, dt), a);
    std::array::from_fn(|i| s[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Shift `x` by whole periods `max - min` until it lies in `[min, max]`.
fn wrap(mut x: f64, min: f64, max: f64) -> f64 {
    let period = max - min;
    if !x.is_finite() {
        return x;
    }
    if (x - min).abs() > 1e6 * period {
        // Far away (only possible through set_state): jump close first, or the loops below
        // would take forever. Normal steps move an angle by less than one period.
        x = min + (x - min).rem_euclid(period);
    }
    while x > max {
        x -= period;
    }
    while x < min {
        x += period;
    }
    x
}

impl Dynamics for Acrobot {
    fn id(&self) -> &'static str {
        "Acrobot-v1"
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        500
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) {
        for value in self.state.iter_mut() {
            // Gymnasium draws in float64 and then stores float32 (`.astype(np.float32)`).
            *value = uniform(rng, -0.1, 0.1) as f32 as f64;
        }
        self.last_torque = 0.0;
    }

    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)> {
        let torque = AVAILABLE_TORQUE[discrete_action(self.id(), 3, action)?];
        let [theta1, theta2, dtheta1, dtheta2] = rk4_step(self.state, torque, DT);
        self.state = [
            wrap(theta1, -PI, PI),
            wrap(theta2, -PI, PI),
            dtheta1.clamp(-MAX_VEL_1, MAX_VEL_1),
            dtheta2.clamp(-MAX_VEL_2, MAX_VEL_2),
        ];
        self.last_torque = torque;
        let terminated = self.is_terminal();
        let reward = if terminated { 0.0 } else { -1.0 };
        Ok((reward, terminated))
    }

    fn observe(&self) -> Vec<f32> {
        let [theta1, theta2, dtheta1, dtheta2] = self.state;
        [
            theta1.cos(),
            theta1.sin(),
            theta2.cos(),
            theta2.sin(),
            dtheta1,
            dtheta2,
        ]
        .iter()
        .map(|&v| v as f32)
        .collect()
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        self.state = state_array(self.id(), "theta1, theta2, dtheta1, dtheta2", state)?;
        Ok(())
    }

    fn render_text(&self) -> String {
        let [theta1, theta2, dtheta1, dtheta2] = self.state;
        // 5 columns and 2.5 rows per metre; the pivot sits in the middle.
        const WIDTH: usize = 41;
        const HEIGHT: usize = 11;
        let (cols_per_m, rows_per_m) = (5.0, 2.5);
        let pivot = (20.0, 5.0);
        // x to the right, y up; theta1 = 0 hangs straight down.
        let to_cell = |x: f64, y: f64| (pivot.0 + x * cols_per_m, pivot.1 - y * rows_per_m);
        let joint = (LINK_LENGTH_1 * theta1.sin(), -LINK_LENGTH_1 * theta1.cos());
        let tip = (
            joint.0 + LINK_LENGTH_2 * (theta1 + theta2).sin(),
            joint.1 - LINK_LENGTH_2 * (theta1 + theta2).cos(),
        );

        let mut canvas = Canvas::new(WIDTH, HEIGHT);
        // The goal line: the tip must rise above one link length over the pivot.
        let goal_row = cell(to_cell(0.0, 1.0).1);
        for col in (0..WIDTH as i64).step_by(2) {
            canvas.put(col, goal_row, '.');
        }
        canvas.text(WIDTH as i64 - 4, goal_row, "goal");
        let (joint_cell, tip_cell) = (to_cell(joint.0, joint.1), to_cell(tip.0, tip.1));
        canvas.segment(pivot, joint_cell);
        canvas.segment(joint_cell, tip_cell);
        canvas.put(pivot.0 as i64, pivot.1 as i64, '@');
        canvas.put(cell(joint_cell.0), cell(joint_cell.1), 'o');
        canvas.put(cell(tip_cell.0), cell(tip_cell.1), '*');

        format!(
            "{}\nθ1 {:+.0}°  θ2 {:+.0}°  ω1 {dtheta1:+.2}  ω2 {dtheta2:+.2}  torque {:+.0}  tip {:+.2} m",
            canvas.render(),
            theta1.to_degrees(),
            theta2.to_degrees(),
            self.last_torque,
            tip.1
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::native::{make_native, NativeEnv};

    fn acrobot() -> Box<dyn NativeEnv> {
        make_native("Acrobot-v1").expect("Acrobot-v1")
    }

    #[test]
    fn spaces_are_gymnasiums() {
        let env = acrobot();
        assert_eq!(env.action_space(), &Space::Discrete(3));
        let Space::Box { high, shape, .. } = env.observation_space() else {
            panic!("observation space should be a box");
        };
        assert_eq!(shape, &vec![6]);
        assert_eq!(high[4], (4.0 * PI) as f32);
        assert_eq!(high[5], (9.0 * PI) as f32);
    }

    #[test]
    fn initial_state_is_float32_and_small() {
        let mut env = acrobot();
        env.reset(Some(7)).expect("reset");
        for v in env.state() {
            assert!((-0.1..0.1).contains(&v));
            assert_eq!(v, v as f32 as f64);
        }
    }

    #[test]
    fn angles_wrap_and_velocities_are_bounded() {
        assert_eq!(wrap(3.0 * PI / 2.0, -PI, PI), -PI / 2.0);
        assert_eq!(wrap(-5.0 * PI / 2.0, -PI, PI), -PI / 2.0);
        assert_eq!(wrap(1.0, -PI, PI), 1.0);
        assert!(wrap(f64::INFINITY, -PI, PI).is_infinite());
        assert!(wrap(1e300, -PI, PI).abs() <= PI);
        let mut env = acrobot();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[3.1, 3.1, 100.0, -100.0])
            .expect("set_state");
        env.step(&Action::Discrete(1)).expect("step");
        let s = env.state();
        assert!(s[0].abs() <= PI && s[1].abs() <= PI);
        assert!(s[2].abs() <= MAX_VEL_1 && s[3].abs() <= MAX_VEL_2);
    }

    #[test]
    fn reaching_up_terminates_with_zero_reward() {
        let mut env = acrobot();
        env.reset(Some(0)).expect("reset");
        // Both links pointing straight up.
        env.set_state(&[PI, 0.0, 0.0, 0.0]).expect("set_state");
        let step = env.step(&Action::Discrete(1)).expect("step");
        assert!(step.terminated);
        assert_eq!(step.reward, 0.0);
        env.set_state(&[0.0; 4]).expect("set_state");
        let step = env.step(&Action::Discrete(1)).expect("step");
        assert!(!step.terminated);
        assert_eq!(step.reward, -1.0);
    }

    #[test]
    fn render_shows_links_and_goal() {
        let mut env = acrobot();
        env.reset(Some(0)).expect("reset");
        let frame = env.render_text();
        assert!(frame.contains('@') && frame.contains('*') && frame.contains("goal"));
    }
}
