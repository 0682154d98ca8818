//! `MountainCarContinuous-v0`: the mountain car with a continuous throttle.
//!
//! As in Gymnasium's `continuous_mountain_car.py`.
//!
//! * State and observation `[position, velocity]`, the same hill as `MountainCar-v0`.
//! * Action: one value, the throttle, clipped to `[-1, 1]`.
//! * Reward: `-0.1 * a^2` every step, where `a` is the action *as given* (before clipping,
//!   as in Gymnasium), plus `100` on the step that reaches the goal.
//! * Terminated when `position >= 0.45` with `velocity >= 0`; truncated after 999 steps.
//! * Start: position uniform in `[-0.6, -0.4)`, velocity 0.
//!
//! One step, with `force = clip(a, -1, 1)`:
//!
//! ```text
//! velocity += force * 0.0015 - 0.0025 * cos(3 position),  clipped to [-0.07, 0.07]
//! position += velocity,                                   clipped to [-1.2, 0.6]
//! ```
//!
//! and hitting the left wall while moving left stops the car.
//!
//! **Precision.** Gymnasium stores this environment's state as float32 after every step, so
//! numpy then computes the next step in float32 arithmetic (a Python float constant takes
//! the type of the float32 value it meets). To give the same numbers we do the same: the
//! physics is written once for a generic `Real` (f32 or f64), run in `f64` for the first
//! step after a reset (Gymnasium's reset state is float64) and in `f32` after that. Without
//! this the trajectories drift apart by up to 6e-6 over an episode.

use std::ops::{Add, Mul, Sub};

use rand_chacha::ChaCha8Rng;

use super::mountain_car::{draw_hill, MAX_POSITION, MIN_POSITION};
use super::{continuous_action, state_array, uniform, Dynamics};
use crate::env::{Action, EnvResult, Space};

const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.45;
const GOAL_VELOCITY: f64 = 0.0;
const POWER: f64 = 0.0015;
const GRAVITY: f64 = 0.0025;

pub struct ContinuousMountainCar {
    /// `[position, velocity]`.
    state: [f64; 2],
    /// Whether the state holds float32 values (after a step) or float64 ones (after a reset).
    state_is_f32: bool,
    observation_space: Space,
    action_space: Space,
}

impl ContinuousMountainCar {
    pub fn new() -> Self {
        ContinuousMountainCar {
            state: [0.0; 2],
            state_is_f32: false,
            observation_space: Space::Box {
                low: vec![MIN_POSITION as f32, -MAX_SPEED as f32],
                high: vec![MAX_POSITION as f32, MAX_SPEED as f32],
                shape: vec![2],
            },
            action_space: Space::uniform_box(-1.0, 1.0, 1),
        }
    }
}

impl Default for ContinuousMountainCar {
    fn default() -> Self {
        Self::new()
    }
}

/// `f32` or `f64`: the precision one step is computed in.
trait Real: Copy + PartialOrd + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {
    fn from_f64(x: f64) -> Self;
    fn to_f64(self) -> f64;
}

impl Real for f32 {
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
}

impl Real for f64 {
    fn from_f64(x: f64) -> Self {
        x
    }
    fn to_f64(self) -> f64 {
        self
    }
}

/// The car's physics in precision `R`; returns the new `(position, velocity, terminated)`.
/// `acceleration` is the velocity change of this step.
fn physics<R: Real>(position: f64, velocity: f64, acceleration: f64) -> (f64, f64, bool) {
    let c = R::from_f64;
    let (mut position, mut velocity) = (c(position), c(velocity));
    velocity = velocity + c(acceleration);
    if velocity > c(MAX_SPEED) {
        velocity = c(MAX_SPEED);
    }
    if velocity < c(-MAX_SPEED) {
        velocity = c(-MAX_SPEED);
    }
    position = position + velocity;
    if position > c(MAX_POSITION) {
        position = c(MAX_POSITION);
    }
    if position < c(MIN_POSITION) {
        position = c(MIN_POSITION);
    }
    // The left wall is inelastic.
    if position == c(MIN_POSITION) && velocity < c(0.0) {
        velocity = c(0.0);
    }
    let terminated = position >= c(GOAL_POSITION) && velocity >= c(GOAL_VELOCITY);
    (position.to_f64(), velocity.to_f64(), terminated)
}

impl Dynamics for ContinuousMountainCar {
    fn id(&self) -> &'static str {
        "MountainCarContinuous-v0"
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        999
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) {
        self.state = [uniform(rng, -0.6, -0.4), 0.0];
        self.state_is_f32 = false;
    }

    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)> {
        let throttle = continuous_action(self.id(), 1, action)?[0];
        let [position, velocity] = self.state;

        // force * POWER: a float32 product, unless clipping replaced the action by a Python
        // float (±1.0), in which case it is float64.
        let push = if throttle > 1.0 {
            POWER
        } else if throttle < -1.0 {
            -POWER
        } else {
            (throttle * POWER as f32) as f64
        };
        // 3 * position is computed in the state's precision; the cosine in float64.
        let three_position = if self.state_is_f32 {
            (3.0 * position as f32) as f64
        } else {
            3.0 * position
        };
        let gravity_term = GRAVITY * three_position.cos();
        let acceleration = if throttle.abs() > 1.0 {
            push - gravity_term
        } else {
            (push as f32 - gravity_term as f32) as f64
        };

        let (position, velocity, terminated) = if self.state_is_f32 {
            physics::<f32>(position, velocity, acceleration)
        } else {
            physics::<f64>(position, velocity, acceleration)
        };
        // Gymnasium keeps the new state as float32.
        self.state = [position as f32 as f64, velocity as f32 as f64];
        self.state_is_f32 = true;

        let goal_bonus = if terminated { 100.0 } else { 0.0 };
        let reward = goal_bonus - (throttle as f64).powi(2) * 0.1;
        Ok((reward, terminated))
    }

    fn observe(&self) -> Vec<f32> {
        self.state.iter().map(|&v| v as f32).collect()
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        self.state = state_array(self.id(), "position, velocity", state)?;
        self.state_is_f32 = false;
        Ok(())
    }

    fn render_text(&self) -> String {
        let [position, velocity] = self.state;
        format!(
            "{}\nposition {position:+.3}  velocity {velocity:+.4}  (goal at {GOAL_POSITION})",
            draw_hill(position, GOAL_POSITION)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::native::{make_native, NativeEnv};

    fn car() -> Box<dyn NativeEnv> {
        make_native("MountainCarContinuous-v0").expect("MountainCarContinuous-v0")
    }

    #[test]
    fn spaces_are_gymnasiums() {
        let env = car();
        assert_eq!(env.action_space(), &Space::uniform_box(-1.0, 1.0, 1));
        assert_eq!(env.observation_space().flat_dim(), 2);
    }

    #[test]
    fn throttle_is_clipped_but_the_reward_uses_the_raw_action() {
        let mut a = car();
        let mut b = car();
        a.reset(Some(0)).expect("reset");
        b.reset(Some(0)).expect("reset");
        let sa = a.step(&Action::Continuous(vec![3.0])).expect("step");
        let sb = b.step(&Action::Continuous(vec![1.0])).expect("step");
        assert_eq!(sa.obs, sb.obs);
        assert!((sa.reward - (-0.9)).abs() < 1e-12);
        assert!((sb.reward - (-0.1)).abs() < 1e-12);
    }

    #[test]
    fn reaching_the_goal_pays_100() {
        let mut env = car();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.44, 0.05]).expect("set_state");
        let step = env.step(&Action::Continuous(vec![0.5])).expect("step");
        assert!(step.terminated);
        assert!((step.reward - (100.0 - 0.025)).abs() < 1e-9);
    }

    #[test]
    fn the_state_is_kept_in_float32() {
        let mut env = car();
        env.reset(Some(5)).expect("reset");
        for _ in 0..3 {
            env.step(&Action::Continuous(vec![0.3])).expect("step");
            for v in env.state() {
                assert_eq!(v, v as f32 as f64);
            }
        }
    }
}
