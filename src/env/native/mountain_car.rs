//! `MountainCar-v0`: an under-powered car must rock back and forth to climb a hill.
//!
//! After Moore (1990), as in Gymnasium's `mountain_car.py`.
//!
//! * State and observation `[position, velocity]`; the road's height is
//!   `sin(3 position) * 0.45 + 0.55`.
//! * Actions: `0` accelerate left, `1` don't accelerate, `2` accelerate right.
//! * Reward: -1 per step.
//! * Terminated when `position >= 0.5` (the flag) with `velocity >= 0`; truncated after
//!   200 steps.
//! * Start: position uniform in `[-0.6, -0.4)`, velocity 0.
//!
//! One step (the time step is folded into the constants):
//!
//! ```text
//! velocity += (action - 1) * 0.001 - 0.0025 * cos(3 position),  clipped to [-0.07, 0.07]
//! position += velocity,                                         clipped to [-1.2, 0.6]
//! ```
//!
//! and hitting the left wall (position -1.2) while moving left stops the car.

use rand_chacha::ChaCha8Rng;

use super::text_art::{cell, Canvas};
use super::{discrete_action, state_array, uniform, Dynamics};
use crate::env::{Action, EnvResult, Space};

pub(crate) const MIN_POSITION: f64 = -1.2;
pub(crate) const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.5;
const GOAL_VELOCITY: f64 = 0.0;
const FORCE: f64 = 0.001;
const GRAVITY: f64 = 0.0025;

pub struct MountainCar {
    /// `[position, velocity]`.
    state: [f64; 2],
    observation_space: Space,
    action_space: Space,
}

impl MountainCar {
    pub fn new() -> Self {
        MountainCar {
            state: [0.0; 2],
            observation_space: Space::Box {
                low: vec![MIN_POSITION as f32, -MAX_SPEED as f32],
                high: vec![MAX_POSITION as f32, MAX_SPEED as f32],
                shape: vec![2],
            },
            action_space: Space::Discrete(3),
        }
    }
}

impl Default for MountainCar {
    fn default() -> Self {
        Self::new()
    }
}

impl Dynamics for MountainCar {
    fn id(&self) -> &'static str {
        "MountainCar-v0"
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
        self.state = [uniform(rng, -0.6, -0.4), 0.0];
    }

    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)> {
        let action = discrete_action(self.id(), 3, action)?;
        let [mut position, mut velocity] = self.state;
        // (action - 1) is -1, 0 or +1.
        let push = (action as f64 - 1.0) * FORCE;
        velocity += push + (3.0 * position).cos() * (-GRAVITY);
        velocity = velocity.clamp(-MAX_SPEED, MAX_SPEED);
        position += velocity;
        position = position.clamp(MIN_POSITION, MAX_POSITION);
        // The left wall is inelastic.
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        let terminated = position >= GOAL_POSITION && velocity >= GOAL_VELOCITY;
        self.state = [position, velocity];
        Ok((-1.0, terminated))
    }

    fn observe(&self) -> Vec<f32> {
        self.state.iter().map(|&v| v as f32).collect()
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        self.state = state_array(self.id(), "position, velocity", state)?;
        Ok(())
    }

    fn render_text(&self) -> String {
        let [position, velocity] = self.state;
        format!(
            "{}\nposition {position:+.3}  velocity {velocity:+.4}  (flag at {GOAL_POSITION})",
            draw_hill(position, GOAL_POSITION)
        )
    }
}

/// The road `sin(3x) * 0.45 + 0.55` over `[-1.2, 0.6]`, the car at `position` and a flag at
/// `goal`. Shared with `MountainCarContinuous-v0`.
pub(crate) fn draw_hill(position: f64, goal: f64) -> String {
    const WIDTH: usize = 60;
    const HEIGHT: usize = 10;
    let height = |x: f64| (3.0 * x).sin() * 0.45 + 0.55;
    let col_of = |x: f64| (x - MIN_POSITION) / (MAX_POSITION - MIN_POSITION) * (WIDTH - 1) as f64;
    // Heights 0.1 ..= 1.0 map to rows 9 ..= 2, leaving room for the car and the flag.
    let row_of = |y: f64| 2.0 + (1.0 - y) / 0.9 * (HEIGHT - 3) as f64;
    let mut canvas = Canvas::new(WIDTH, HEIGHT);
    for col in 0..WIDTH {
        let x = MIN_POSITION + col as f64 / (WIDTH - 1) as f64 * (MAX_POSITION - MIN_POSITION);
        canvas.put(col as i64, cell(row_of(height(x))), '.');
    }
    let (goal_col, goal_row) = (cell(col_of(goal)), cell(row_of(height(goal))));
    canvas.put(goal_col, goal_row - 1, '|');
    canvas.put(goal_col, goal_row - 2, '|');
    canvas.put(goal_col + 1, goal_row - 2, '>');
    let car_col = cell(col_of(position));
    canvas.put(car_col, cell(row_of(height(position))) - 1, '@');
    canvas.render()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::native::{make_native, NativeEnv};

    fn car() -> Box<dyn NativeEnv> {
        make_native("MountainCar-v0").expect("MountainCar-v0")
    }

    #[test]
    fn spaces_are_gymnasiums() {
        let env = car();
        assert_eq!(env.action_space(), &Space::Discrete(3));
        assert_eq!(
            env.observation_space(),
            &Space::Box {
                low: vec![-1.2, -0.07],
                high: vec![0.6, 0.07],
                shape: vec![2]
            }
        );
    }

    #[test]
    fn start_is_in_the_valley_at_rest() {
        let mut env = car();
        for seed in 0..20 {
            env.reset(Some(seed)).expect("reset");
            let s = env.state();
            assert!((-0.6..-0.4).contains(&s[0]) && s[1] == 0.0, "{s:?}");
        }
    }

    #[test]
    fn the_left_wall_stops_the_car() {
        let mut env = car();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[-1.19, -0.05]).expect("set_state");
        let step = env.step(&Action::Discrete(0)).expect("step");
        assert_eq!(env.state(), vec![-1.2, 0.0]);
        assert_eq!(step.reward, -1.0);
    }

    #[test]
    fn reaching_the_flag_terminates() {
        let mut env = car();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.49, 0.02]).expect("set_state");
        assert!(env.step(&Action::Discrete(2)).expect("step").terminated);
    }

    #[test]
    fn render_shows_car_and_flag() {
        let mut env = car();
        env.reset(Some(0)).expect("reset");
        let frame = env.render_text();
        assert!(frame.contains('@') && frame.contains('>'), "{frame}");
    }
}
