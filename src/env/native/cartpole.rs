//! `CartPole-v1`: balance a pole on a cart that is pushed left or right.
//!
//! The cart-pole of Barto, Sutton & Anderson (1983), as in Gymnasium's `cartpole.py`.
//!
//! * State `[x, x_dot, theta, theta_dot]`: cart position (m) and velocity, pole angle from
//!   upright (rad, positive = leaning right) and angular velocity.
//! * Actions: `0` pushes the cart left with 10 N, `1` pushes it right.
//! * Reward: `+1` for every step, including the one that terminates.
//! * Terminated when `|x| > 2.4` or `|theta| > 12°`; truncated after 500 steps.
//! * Start: every state variable uniform in `[-0.05, 0.05)`.
//!
//! Equations of motion (frictionless; Florian 2007, "Correct equations for the dynamics of the
//! cart-pole system"), with `l` the *half* length of the pole and `F` the push:
//!
//! ```text
//! temp       = (F + m_pole * l * theta_dot^2 * sin(theta)) / (m_cart + m_pole)
//! theta_acc  = (g * sin(theta) - cos(theta) * temp)
//!              / (l * (4/3 - m_pole * cos(theta)^2 / (m_cart + m_pole)))
//! x_acc      = temp - m_pole * l * theta_acc * cos(theta) / (m_cart + m_pole)
//! ```
//!
//! integrated with explicit Euler over `tau = 0.02 s`: positions move with the *old*
//! velocities, then the velocities are updated.

use rand_chacha::ChaCha8Rng;

use super::text_art::{cell, Canvas};
use super::{discrete_action, state_array, uniform, Dynamics};
use crate::env::{Action, EnvResult, Space};

const GRAVITY: f64 = 9.8;
const MASS_CART: f64 = 1.0;
const MASS_POLE: f64 = 0.1;
const TOTAL_MASS: f64 = MASS_POLE + MASS_CART;
/// Half the pole's length (the distance from the hinge to the pole's centre of mass).
const HALF_LENGTH: f64 = 0.5;
const POLE_MASS_LENGTH: f64 = MASS_POLE * HALF_LENGTH;
const FORCE_MAG: f64 = 10.0;
/// Seconds per step.
const TAU: f64 = 0.02;
/// 12 degrees.
const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
const X_THRESHOLD: f64 = 2.4;

pub struct CartPole {
    /// `[x, x_dot, theta, theta_dot]`.
    state: [f64; 4],
    /// `None` while the episode runs; counts the steps taken after termination (Gymnasium's
    /// `steps_beyond_terminated`), which earn no reward.
    steps_beyond_terminated: Option<usize>,
    observation_space: Space,
    action_space: Space,
}

impl CartPole {
    pub fn new() -> Self {
        // Observations may go twice as far as the termination thresholds.
        let high = [
            (X_THRESHOLD * 2.0) as f32,
            f32::INFINITY,
            (THETA_THRESHOLD * 2.0) as f32,
            f32::INFINITY,
        ];
        CartPole {
            state: [0.0; 4],
            steps_beyond_terminated: None,
            observation_space: Space::Box {
                low: high.iter().map(|h| -h).collect(),
                high: high.to_vec(),
                shape: vec![4],
            },
            action_space: Space::Discrete(2),
        }
    }
}

impl Default for CartPole {
    fn default() -> Self {
        Self::new()
    }
}

impl Dynamics for CartPole {
    fn id(&self) -> &'static str {
        "CartPole-v1"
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
            *value = uniform(rng, -0.05, 0.05);
        }
        self.steps_beyond_terminated = None;
    }

    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)> {
        let push_right = discrete_action(self.id(), 2, action)? == 1;
        let [x, x_dot, theta, theta_dot] = self.state;
        let force = if push_right { FORCE_MAG } else { -FORCE_MAG };
        let (sin_theta, cos_theta) = theta.sin_cos();

        let temp = (force + POLE_MASS_LENGTH * (theta_dot * theta_dot) * sin_theta) / TOTAL_MASS;
        let theta_acc = (GRAVITY * sin_theta - cos_theta * temp)
            / (HALF_LENGTH * (4.0 / 3.0 - MASS_POLE * (cos_theta * cos_theta) / TOTAL_MASS));
        let x_acc = temp - POLE_MASS_LENGTH * theta_acc * cos_theta / TOTAL_MASS;

        // Explicit Euler.
        self.state = [
            x + TAU * x_dot,
            x_dot + TAU * x_acc,
            theta + TAU * theta_dot,
            theta_dot + TAU * theta_acc,
        ];

        let [x, _, theta, _] = self.state;
        let terminated = !(-X_THRESHOLD..=X_THRESHOLD).contains(&x)
            || !(-THETA_THRESHOLD..=THETA_THRESHOLD).contains(&theta);

        let reward = if !terminated {
            1.0
        } else if let Some(beyond) = self.steps_beyond_terminated.as_mut() {
            // Stepping on after termination is undefined in Gymnasium; it pays nothing.
            *beyond += 1;
            0.0
        } else {
            // The terminating step still earns its +1.
            self.steps_beyond_terminated = Some(0);
            1.0
        };
        Ok((reward, terminated))
    }

    fn observe(&self) -> Vec<f32> {
        self.state.iter().map(|&v| v as f32).collect()
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        self.state = state_array(self.id(), "x, x_dot, theta, theta_dot", state)?;
        self.steps_beyond_terminated = None;
        Ok(())
    }

    fn render_text(&self) -> String {
        let [x, x_dot, theta, theta_dot] = self.state;
        // The track from -2.4 to 2.4 m spans the 60 columns.
        const WIDTH: usize = 60;
        const HEIGHT: usize = 10;
        let cols_per_m = WIDTH as f64 / (2.0 * X_THRESHOLD);
        let rows_per_m = cols_per_m / 2.0;
        let mut canvas = Canvas::new(WIDTH, HEIGHT);

        let cart_col = (x + X_THRESHOLD) * cols_per_m;
        let pivot_row = 7.0;
        // The pole, 2 * HALF_LENGTH long, leaning right for positive theta.
        let pole = 2.0 * HALF_LENGTH;
        let tip = (
            cart_col + pole * theta.sin() * cols_per_m,
            pivot_row - pole * theta.cos() * rows_per_m,
        );
        canvas.segment((cart_col, pivot_row - 1.0), tip);
        canvas.put(cell(tip.0), cell(tip.1), 'o');
        let c = cell(cart_col);
        canvas.text(c - 3, 8, "[_____]");
        canvas.put(c, 7, 'O');
        canvas.hline(0, WIDTH as i64 - 1, 9, '=');
        canvas.put(0, 8, '|');
        canvas.put(WIDTH as i64 - 1, 8, '|');

        format!(
            "{}\nx {x:+.3} m  v {x_dot:+.3} m/s  angle {:+.1}°  ang.vel {theta_dot:+.3} rad/s",
            canvas.render(),
            theta.to_degrees()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::native::{make_native, NativeEnv};

    fn cartpole() -> Box<dyn NativeEnv> {
        make_native("CartPole-v1").expect("CartPole-v1")
    }

    #[test]
    fn spaces_are_gymnasiums() {
        let env = cartpole();
        assert_eq!(env.action_space(), &Space::Discrete(2));
        let Space::Box { low, high, shape } = env.observation_space() else {
            panic!("observation space should be a box");
        };
        assert_eq!(shape, &vec![4]);
        assert_eq!(high[0], 4.8);
        assert!((high[2] - 0.41887903).abs() < 1e-7);
        assert!(high[1].is_infinite() && high[3].is_infinite());
        assert_eq!(low[0], -4.8);
    }

    #[test]
    fn initial_state_is_small() {
        let mut env = cartpole();
        for seed in 0..20 {
            env.reset(Some(seed)).expect("reset");
            assert!(env.state().iter().all(|v| (-0.05..0.05).contains(v)));
        }
    }

    #[test]
    fn reward_is_one_including_the_terminating_step_then_zero() {
        let mut env = cartpole();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.0, 0.0, 0.2, 0.5]).expect("set_state");
        let step = env.step(&Action::Discrete(0)).expect("step");
        assert!(step.terminated && !step.truncated);
        assert_eq!(step.reward, 1.0);
        let step = env.step(&Action::Discrete(0)).expect("step");
        assert!(step.terminated);
        assert_eq!(step.reward, 0.0);
    }

    #[test]
    fn leaving_the_track_terminates() {
        let mut env = cartpole();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[2.399, 1.0, 0.0, 0.0]).expect("set_state");
        assert!(env.step(&Action::Discrete(1)).expect("step").terminated);
    }

    #[test]
    fn pushing_right_accelerates_the_cart_right_and_tips_the_pole_left() {
        let mut env = cartpole();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.0; 4]).expect("set_state");
        env.step(&Action::Discrete(1)).expect("step");
        let s = env.state();
        assert!(s[1] > 0.0 && s[3] < 0.0, "{s:?}");
    }

    #[test]
    fn render_shows_cart_pole_and_numbers() {
        let mut env = cartpole();
        env.reset(Some(0)).expect("reset");
        let frame = env.render_text();
        assert!(
            frame.contains("[_____]") && frame.contains("angle"),
            "{frame}"
        );
    }
}
