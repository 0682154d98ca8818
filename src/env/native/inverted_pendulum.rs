//! `InvertedPendulum-rs-v0`: a continuous cart-pole standing in for MuJoCo's
//! `InvertedPendulum-v5` when MuJoCo is not installed.
//!
//! * State and observation `[x, angle, x_dot, angle_dot]` (MuJoCo's `qpos` then `qvel`): cart
//!   position on the rail (m), pole angle from upright (rad, positive = top leaning towards
//!   +x), and their velocities.
//! * Action: one value in `[-3, 3]` (clipped), multiplied by a gear of 100: a force of up to
//!   300 N on the cart, as MuJoCo's `<motor gear="100" ctrlrange="-3 3">`.
//! * Reward: 1 for every step that does not terminate, as in `InvertedPendulum-v5`
//!   (`reward = int(not terminated)`), so the return counts the steps the pole stayed up.
//! * Terminated when `|angle| > 0.2` rad or any value is not finite; truncated after 1000 steps.
//! * Start: all four values uniform in `[-0.01, 0.01)`, MuJoCo's `reset_noise_scale`.
//!
//! # The physics
//!
//! A cart of mass `M` slides on a horizontal rail; a rigid pole of mass `m` hangs on a hinge
//! at the cart's centre. The pole's centre of mass is a distance `r` from the hinge, at an
//! angle `delta` from the pole's axis, and the pole's moment of inertia about its centre of
//! mass is `I`. Both joints have viscous damping (`b_x`, `b_a`). With `q = angle + delta` and
//! push `F`, Lagrange's equations give
//!
//! ```text
//! (M + m) x_acc  + m r cos(q) angle_acc = F + m r sin(q) angle_dot² - b_x x_dot
//! m r cos(q) x_acc + (I + m r²) angle_acc = m g r sin(q)            - b_a angle_dot
//! ```
//!
//! a 2x2 linear system solved in closed form in `derivatives`. We integrate it with the
//! classical Runge–Kutta method (RK4) in sub-steps of 0.02 s, two per environment step, so one
//! step lasts 0.04 s: exactly MuJoCo's `timestep="0.02"`, `integrator="RK4"`, `frame_skip=2`.
//!
//! All constants are those MuJoCo derives from `inverted_pendulum.xml` (capsules of density
//! 1000 kg/m³): a 10.47 kg cart, a 0.6 m pole of 5.02 kg with `I` = 0.1887 kg m², damping 1
//! on both joints, g = 9.81 m/s². The pole is drawn from (0, 0, 0) to (0.001, 0, 0.6), so its
//! centre of mass sits 0.5 mm off the vertical: `delta` = 0.0017 rad. With these values our
//! steps agree with MuJoCo's to about 1e-8 while the cart is away from the ends of the rail.
//!
//! The rail ends at `x = ±1` (MuJoCo's slider `range="-1 1"`). MuJoCo enforces that limit
//! with a soft constraint; we use a hard stop: after each sub-step the position is clamped to
//! the rail and a velocity pointing further out is set to zero (an inelastic bump, with no
//! kick passed on to the pole).
//!
//! # Why these choices
//!
//! The task must be learnable by PPO in the tutor's budget (20 epochs of 4000 steps), which
//! holds for MuJoCo's InvertedPendulum; copying its dynamics and time step keeps that. The
//! pole is heavy and long, so it falls slowly (19 steps from 0.01 rad to past 0.2 rad with no
//! push); the motor is strong (up to 300 N on 15.5 kg, so one step of full push changes the
//! angular velocity by about 2 rad/s); and the damping keeps the system from ringing. A linear feedback on the four observations
//! balances it forever (see the tests), so a small Gaussian policy can represent a perfect
//! solution. As a check, a Spinning-Up-style PPO (64x64 tanh networks, 80 full-batch Adam
//! iterations per epoch, target KL 0.01) run on a Python copy of these equations reached an
//! average return of 1000 by epoch 13 to 15 for each of three seeds.

use rand_chacha::ChaCha8Rng;

use super::text_art::{cell, Canvas};
use super::{continuous_action, state_array, uniform, Dynamics};
use crate::env::{Action, EnvResult, Space};

const GRAVITY: f64 = 9.81;
/// Cart mass `M` (kg): a capsule of radius 0.1 m and half-length 0.1 m.
const CART_MASS: f64 = 10.471_975_511_965_98;
/// Pole mass `m` (kg): a capsule of radius 0.049 m, 0.6 m long.
const POLE_MASS: f64 = 5.018_591_641_363_306;
/// The pole's moment of inertia `I` about its centre of mass, around the hinge axis (kg m²).
const POLE_INERTIA: f64 = 0.188_749_766_873_088_5;
/// Where the pole's centre of mass sits, seen from the hinge: 0.3 m up, 0.5 mm to the side.
const POLE_COM_UP: f64 = 0.3;
const POLE_COM_SIDE: f64 = 0.0005;
/// Viscous damping of the slider (N s/m) and of the hinge (N m s/rad).
const CART_DAMPING: f64 = 1.0;
const HINGE_DAMPING: f64 = 1.0;
/// Newtons per unit of action.
const GEAR: f64 = 100.0;
const MAX_ACTION: f32 = 3.0;
/// Integration sub-step (s) and sub-steps per environment step.
const SUB_STEP: f64 = 0.02;
const SUB_STEPS: usize = 2;
/// The rail's ends (m).
const RAIL_LIMIT: f64 = 1.0;
/// Drawn length of the pole (m).
const POLE_LENGTH: f64 = 0.6;
/// Terminate once the pole leans further than this (rad).
const MAX_ANGLE: f64 = 0.2;
const RESET_NOISE: f64 = 0.01;

pub struct InvertedPendulum {
    /// `[x, angle, x_dot, angle_dot]`.
    state: [f64; 4],
    last_action: f32,
    observation_space: Space,
    action_space: Space,
}

impl InvertedPendulum {
    pub fn new() -> Self {
        InvertedPendulum {
            state: [0.0; 4],
            last_action: 0.0,
            observation_space: Space::uniform_box(f32::NEG_INFINITY, f32::INFINITY, 4),
            action_space: Space::uniform_box(-MAX_ACTION, MAX_ACTION, 1),
        }
    }
}

impl Default for InvertedPendulum {
    fn default() -> Self {
        Self::new()
    }
}

/// The time derivative of `[x, angle, x_dot, angle_dot]` under a push of `force` newtons.
fn derivatives(s: [f64; 4], force: f64) -> [f64; 4] {
    let [_, angle, x_dot, angle_dot] = s;
    let r = POLE_COM_UP.hypot(POLE_COM_SIDE);
    let delta = POLE_COM_SIDE.atan2(POLE_COM_UP);
    let (sin_q, cos_q) = (angle + delta).sin_cos();
    let (total_mass, mr) = (CART_MASS + POLE_MASS, POLE_MASS * r);

    // Mass matrix [[a, b], [b, c]] and right-hand side [f1, f2] of the equations above.
    let (a, b, c) = (total_mass, mr * cos_q, POLE_INERTIA + mr * r);
    let f1 = force + mr * sin_q * angle_dot * angle_dot - CART_DAMPING * x_dot;
    let f2 = mr * GRAVITY * sin_q - HINGE_DAMPING * angle_dot;
    // Cramer's rule; the determinant is at least M (I + m r²) > 0, so this never divides by 0.
    let det = a * c - b * b;
    let x_acc = (c * f1 - b * f2) / det;
    let angle_acc = (a * f2 - b * f1) / det;
    [x_dot, angle_dot, x_acc, angle_acc]
}

/// One classical Runge–Kutta step of length `h`.
fn rk4_step(s: [f64; 4], force: f64, h: f64) -> [f64; 4] {
    let shifted = |k: [f64; 4], t: f64| -> [f64; 4] { std::array::from_fn(|i| s[i] + t * k[i]) };
    let k1 = derivatives(s, force);
    let k2 = derivatives(shifted(k1, h / 2.0), force);
    let k3 = derivatives(shifted(k2, h / 2.0), force);
    let k4 = derivatives(shifted(k3, h), force);
    std::array::from_fn(|i| s[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// The hard stops at the ends of the rail.
fn apply_rail_limits(s: &mut [f64; 4]) {
    if s[0] > RAIL_LIMIT {
        s[0] = RAIL_LIMIT;
        s[2] = s[2].min(0.0);
    } else if s[0] < -RAIL_LIMIT {
        s[0] = -RAIL_LIMIT;
        s[2] = s[2].max(0.0);
    }
}

impl Dynamics for InvertedPendulum {
    fn id(&self) -> &'static str {
        "InvertedPendulum-rs-v0"
    }

    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn max_episode_steps(&self) -> usize {
        1000
    }

    fn reset(&mut self, rng: &mut ChaCha8Rng) {
        for value in self.state.iter_mut() {
            *value = uniform(rng, -RESET_NOISE, RESET_NOISE);
        }
        self.last_action = 0.0;
    }

    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)> {
        let action = continuous_action(self.id(), 1, action)?[0].clamp(-MAX_ACTION, MAX_ACTION);
        let force = GEAR * action as f64;
        for _ in 0..SUB_STEPS {
            self.state = rk4_step(self.state, force, SUB_STEP);
            apply_rail_limits(&mut self.state);
        }
        self.last_action = action;
        let terminated =
            self.state.iter().any(|v| !v.is_finite()) || self.state[1].abs() > MAX_ANGLE;
        let reward = if terminated { 0.0 } else { 1.0 };
        Ok((reward, terminated))
    }

    fn observe(&self) -> Vec<f32> {
        self.state.iter().map(|&v| v as f32).collect()
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        self.state = state_array(self.id(), "x, angle, x_dot, angle_dot", state)?;
        Ok(())
    }

    fn render_text(&self) -> String {
        let [x, angle, x_dot, angle_dot] = self.state;
        // The rail from -1 to 1 m spans columns 5..=55: 25 columns (12.5 rows) per metre.
        const WIDTH: usize = 61;
        const HEIGHT: usize = 10;
        let (cols_per_m, rows_per_m) = (25.0, 12.5);
        let rail_col = |x: f64| 30.0 + x * cols_per_m;
        let mut canvas = Canvas::new(WIDTH, HEIGHT);
        let (cart_col, pivot_row) = (rail_col(x.clamp(-RAIL_LIMIT, RAIL_LIMIT)), 7.0);
        let tip = (
            cart_col + POLE_LENGTH * angle.sin() * cols_per_m,
            pivot_row - POLE_LENGTH * angle.cos() * rows_per_m,
        );
        canvas.segment((cart_col, pivot_row - 1.0), tip);
        let c = cell(cart_col);
        canvas.text(c - 2, 8, "[___]");
        canvas.put(c, 7, 'O');
        canvas.hline(
            rail_col(-RAIL_LIMIT) as i64,
            rail_col(RAIL_LIMIT) as i64,
            9,
            '=',
        );
        canvas.put(rail_col(-RAIL_LIMIT) as i64 - 1, 9, '|');
        canvas.put(rail_col(RAIL_LIMIT) as i64 + 1, 9, '|');
        format!(
            "{}\nx {x:+.3} m  v {x_dot:+.2}  angle {:+.1}°  ang.vel {angle_dot:+.2}  push {:+.0} N",
            canvas.render(),
            angle.to_degrees(),
            GEAR * self.last_action as f64
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::native::{make_native, NativeEnv};

    fn pendulum() -> Box<dyn NativeEnv> {
        make_native("InvertedPendulum-rs-v0").expect("InvertedPendulum-rs-v0")
    }

    /// A hand-written linear controller: push towards the side the pole leans to, more when it
    /// is falling that way, and a little away from the middle so the cart drifts back.
    fn pd_controller(obs: &[f32]) -> f32 {
        let [x, angle, x_dot, angle_dot] = [obs[0], obs[1], obs[2], obs[3]];
        (1.0 * x + 10.0 * angle + 1.0 * x_dot + 1.0 * angle_dot).clamp(-3.0, 3.0)
    }

    #[test]
    fn spaces() {
        let env = pendulum();
        assert_eq!(env.action_space(), &Space::uniform_box(-3.0, 3.0, 1));
        assert_eq!(env.observation_space().flat_dim(), 4);
    }

    #[test]
    fn reset_noise_is_small() {
        let mut env = pendulum();
        for seed in 0..10 {
            let obs = env.reset(Some(seed)).expect("reset");
            assert!(obs.iter().all(|v| v.abs() < 0.01), "{obs:?}");
        }
    }

    #[test]
    fn a_big_angle_terminates() {
        let mut env = pendulum();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.0, 0.25, 0.0, 0.0]).expect("set_state");
        let step = env.step(&Action::Continuous(vec![0.0])).expect("step");
        assert!(step.terminated && !step.truncated);
        assert_eq!(step.reward, 0.0);
        env.set_state(&[0.0, f64::NAN, 0.0, 0.0])
            .expect("set_state");
        assert!(
            env.step(&Action::Continuous(vec![0.0]))
                .expect("step")
                .terminated
        );
    }

    #[test]
    fn without_control_the_pole_falls() {
        let mut env = pendulum();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.0, 0.01, 0.0, 0.0]).expect("set_state");
        let mut steps = 0;
        loop {
            steps += 1;
            let step = env.step(&Action::Continuous(vec![0.0])).expect("step");
            assert_eq!(step.reward, if step.terminated { 0.0 } else { 1.0 });
            if step.terminated {
                break;
            }
            assert!(steps < 100, "the pole should fall");
        }
        // MuJoCo's InvertedPendulum-v5 falls from this state in 19 steps.
        assert_eq!(steps, 19);
    }

    #[test]
    fn a_pd_controller_balances_it_for_1000_steps() {
        let mut env = pendulum();
        for seed in 0..5 {
            let mut obs = env.reset(Some(seed)).expect("reset");
            let mut total = 0.0;
            for t in 1..=1000 {
                let step = env
                    .step(&Action::Continuous(vec![pd_controller(&obs)]))
                    .expect("step");
                total += step.reward;
                assert!(!step.terminated, "seed {seed}: fell at step {t}");
                assert_eq!(step.truncated, t == 1000);
                obs = step.obs;
            }
            assert_eq!(total, 1000.0);
            assert!(obs[0].abs() < 0.1 && obs[1].abs() < 0.01, "{obs:?}");
        }
    }

    #[test]
    fn the_rail_stops_the_cart() {
        let mut env = pendulum();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.99, 0.0, 2.0, 0.0]).expect("set_state");
        env.step(&Action::Continuous(vec![3.0])).expect("step");
        let s = env.state();
        assert_eq!(s[0], 1.0);
        assert_eq!(s[2], 0.0);
        // Pushing back moves it off the end again.
        env.set_state(&[1.0, 0.0, 0.0, 0.0]).expect("set_state");
        env.step(&Action::Continuous(vec![-1.0])).expect("step");
        assert!(env.state()[0] < 1.0);
    }

    #[test]
    fn pushing_right_moves_the_cart_right_and_tips_the_pole_left() {
        let mut env = pendulum();
        env.reset(Some(0)).expect("reset");
        env.set_state(&[0.0; 4]).expect("set_state");
        let obs = env.step(&Action::Continuous(vec![3.0])).expect("step").obs;
        // MuJoCo gives [0.01995, -0.04605, 0.99462, -2.27862] here.
        let mujoco = [0.019_950_12, -0.046_046_5, 0.994_624_8, -2.278_621];
        for (ours, theirs) in obs.iter().zip(mujoco) {
            assert!((ours - theirs).abs() < 1e-5, "{obs:?}");
        }
    }
}
