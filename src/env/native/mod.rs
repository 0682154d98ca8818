//! Environments written in Rust, step for step the same as Gymnasium's.
//!
//! Each environment lives in its own file and implements [`Dynamics`]: the bare physics
//! (what Gymnasium calls the *unwrapped* environment). [`TimeLimit`] wraps it into an
//! [`Env`], adding what `gymnasium.make` adds: the episode time limit, the random generator
//! that draws initial states, and the rule that `reset` must come before the first `step`.
//!
//! | id                         | file                          | time limit |
//! |----------------------------|-------------------------------|-----------:|
//! | `CartPole-v1`              | `cartpole.rs`                 | 500        |
//! | `Acrobot-v1`               | `acrobot.rs`                  | 500        |
//! | `MountainCar-v0`           | `mountain_car.rs`             | 200        |
//! | `MountainCarContinuous-v0` | `continuous_mountain_car.rs`  | 999        |
//! | `Pendulum-v1`              | `pendulum.rs`                 | 200        |
//! | `InvertedPendulum-rs-v0`   | `inverted_pendulum.rs`        | 1000       |
//! | `FrozenLake-v1`            | `grid.rs`                     | 100        |
//! | `FrozenLake8x8-v1`         | `grid.rs`                     | 200        |
//! | `CliffWalking-v1`          | `grid.rs`                     | none       |
//!
//! The first five are checked against trajectories recorded from Gymnasium itself, and the
//! last against MuJoCo's `InvertedPendulum-v5` (`tests/fixtures/gym_*.json`, replayed by
//! `tests/env_fixtures.rs`). Random initial states cannot match Gymnasium's (it uses numpy's
//! generator, we use ChaCha8 seeded with `seed_from_u64`), so the test starts both from the
//! same state with [`NativeEnv::set_state`] and compares every step after it.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::{Action, Env, EnvError, EnvResult, Space, Step};

pub mod acrobot;
pub mod cartpole;
pub mod continuous_mountain_car;
pub mod grid;
pub mod inverted_pendulum;
pub mod mountain_car;
pub mod pendulum;
mod text_art;

/// The ids [`make`] knows, in the order they are listed to the learner.
pub const NATIVE_IDS: &[&str] = &[
    "CartPole-v1",
    "Acrobot-v1",
    "MountainCar-v0",
    "MountainCarContinuous-v0",
    "Pendulum-v1",
    "InvertedPendulum-rs-v0",
    "FrozenLake-v1",
    "FrozenLake8x8-v1",
    "CliffWalking-v1",
];

/// The grid worlds of [`grid`] (the last of [`NATIVE_IDS`]): Discrete observations, and a
/// model `P` that [`crate::env::Env::grid_world`] exposes.
pub const GRID_IDS: &[&str] = &["FrozenLake-v1", "FrozenLake8x8-v1", "CliffWalking-v1"];

/// The bare dynamics of an environment: Gymnasium's `env.unwrapped`.
///
/// It knows nothing about time limits or seeding; [`TimeLimit`] adds those.
pub trait Dynamics: Send {
    /// The registered id, e.g. `CartPole-v1`.
    fn id(&self) -> &'static str;
    fn observation_space(&self) -> &Space;
    fn action_space(&self) -> &Space;
    /// Gymnasium's `max_episode_steps` for this id.
    fn max_episode_steps(&self) -> usize;
    /// Draw a fresh initial state from `rng`.
    fn reset(&mut self, rng: &mut ChaCha8Rng);
    /// Advance one step and return `(reward, terminated)`.
    fn step(&mut self, action: &Action) -> EnvResult<(f64, bool)>;
    /// [`Dynamics::step`] for dynamics whose steps are random (a slippery lake): they draw from
    /// the environment's generator `rng`. The others ignore it.
    fn step_with(&mut self, action: &Action, _rng: &mut ChaCha8Rng) -> EnvResult<(f64, bool)> {
        self.step(action)
    }
    /// `false` for an environment Gymnasium registers without a time limit (CliffWalking-v1):
    /// its episodes are never truncated.
    fn has_time_limit(&self) -> bool {
        true
    }
    /// The observation of the current state, as the float32 vector Gymnasium returns.
    fn observe(&self) -> Vec<f32>;
    /// The internal state, laid out as Gymnasium's `env.unwrapped.state`.
    fn state(&self) -> Vec<f64>;
    /// Overwrite the internal state (same layout as [`Dynamics::state`]).
    fn set_state(&mut self, state: &[f64]) -> EnvResult<()>;
    /// One frame as text art.
    fn render_text(&self) -> String;
    /// The grid world itself, for the dynamics that are one.
    fn as_grid(&self) -> Option<&grid::GridWorld> {
        None
    }
}

/// An [`Env`] whose exact internal state can be read and written, for tests and teaching.
pub trait NativeEnv: Env {
    /// The internal state, laid out as Gymnasium's `env.unwrapped.state`
    /// (for `InvertedPendulum-rs-v0`: `[x, angle, x_dot, angle_dot]`, MuJoCo's `qpos, qvel`).
    fn state(&self) -> Vec<f64>;
    /// Overwrite the internal state. This also counts as having reset: `step` may follow.
    /// The step counter of the time limit is left as it is.
    fn set_state(&mut self, state: &[f64]) -> EnvResult<()>;
    /// The observation of the current state.
    fn observe(&self) -> Vec<f32>;
}

/// Gymnasium's `TimeLimit` and `OrderEnforcing` wrappers around some [`Dynamics`], plus the
/// environment's random generator (Gymnasium's `env.np_random`).
pub struct TimeLimit<D: Dynamics> {
    inner: D,
    max_episode_steps: usize,
    elapsed_steps: usize,
    rng: ChaCha8Rng,
    /// `false` until the first `reset` (or `set_state`); stepping before that is an error.
    has_state: bool,
}

impl<D: Dynamics> TimeLimit<D> {
    pub fn new(inner: D) -> Self {
        let max_episode_steps = inner.max_episode_steps();
        TimeLimit {
            inner,
            max_episode_steps,
            elapsed_steps: 0,
            rng: unseeded_rng(),
            has_state: false,
        }
    }

    /// The wrapped dynamics.
    pub fn unwrapped(&self) -> &D {
        &self.inner
    }

    /// Steps taken since the last reset.
    pub fn elapsed_steps(&self) -> usize {
        self.elapsed_steps
    }
}

/// Like Gymnasium, an environment that was never seeded draws its seed from the OS.
fn unseeded_rng() -> ChaCha8Rng {
    ChaCha8Rng::try_from_os_rng().unwrap_or_else(|_| {
        // No OS randomness (very unusual): fall back to the clock.
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        ChaCha8Rng::seed_from_u64(nanos)
    })
}

impl<D: Dynamics> Env for TimeLimit<D> {
    fn id(&self) -> &str {
        self.inner.id()
    }

    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }

    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }

    fn reset(&mut self, seed: Option<u64>) -> EnvResult<Vec<f32>> {
        if let Some(seed) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(seed);
        }
        self.inner.reset(&mut self.rng);
        self.elapsed_steps = 0;
        self.has_state = true;
        Ok(self.inner.observe())
    }

    fn step(&mut self, action: &Action) -> EnvResult<Step> {
        if !self.has_state {
            return Err(EnvError::BadAction {
                env: self.inner.id().to_string(),
                msg: "step() was called before reset(); call reset() to start an episode"
                    .to_string(),
            });
        }
        let (reward, terminated) = self.inner.step_with(action, &mut self.rng)?;
        // Gymnasium's TimeLimit: truncate once the step count reaches the limit. Both flags
        // can be true on the same step.
        self.elapsed_steps += 1;
        let truncated = self.inner.has_time_limit() && self.elapsed_steps >= self.max_episode_steps;
        Ok(Step {
            obs: self.inner.observe(),
            reward,
            terminated,
            truncated,
        })
    }

    fn render_text(&self) -> String {
        if self.has_state {
            self.inner.render_text()
        } else {
            format!("{}: call reset() to start an episode", self.inner.id())
        }
    }

    fn max_episode_steps(&self) -> Option<usize> {
        self.inner
            .has_time_limit()
            .then_some(self.max_episode_steps)
    }

    fn grid_world(&self) -> Option<&grid::GridWorld> {
        self.inner.as_grid()
    }
}

impl<D: Dynamics> NativeEnv for TimeLimit<D> {
    fn state(&self) -> Vec<f64> {
        self.inner.state()
    }

    fn set_state(&mut self, state: &[f64]) -> EnvResult<()> {
        self.inner.set_state(state)?;
        self.has_state = true;
        Ok(())
    }

    fn observe(&self) -> Vec<f32> {
        self.inner.observe()
    }
}

/// Make a native environment from its id (one of [`NATIVE_IDS`]).
pub fn make(id: &str) -> EnvResult<Box<dyn Env>> {
    make_native(id).map(|env| env as Box<dyn Env>)
}

/// Like [`make`], but the result also gives access to the internal state ([`NativeEnv`]).
pub fn make_native(id: &str) -> EnvResult<Box<dyn NativeEnv>> {
    let env: Box<dyn NativeEnv> = match id {
        "CartPole-v1" => Box::new(TimeLimit::new(cartpole::CartPole::new())),
        "Acrobot-v1" => Box::new(TimeLimit::new(acrobot::Acrobot::new())),
        "MountainCar-v0" => Box::new(TimeLimit::new(mountain_car::MountainCar::new())),
        "MountainCarContinuous-v0" => Box::new(TimeLimit::new(
            continuous_mountain_car::ContinuousMountainCar::new(),
        )),
        "Pendulum-v1" => Box::new(TimeLimit::new(pendulum::Pendulum::new())),
        "InvertedPendulum-rs-v0" => {
            Box::new(TimeLimit::new(inverted_pendulum::InvertedPendulum::new()))
        }
        "FrozenLake-v1" | "FrozenLake8x8-v1" | "CliffWalking-v1" => {
            Box::new(TimeLimit::new(grid_world(id)?))
        }
        _ => return Err(unknown_id(id)),
    };
    Ok(env)
}

/// The grid world of a grid id (`FrozenLake-v1`, `FrozenLake8x8-v1`, `CliffWalking-v1`) with
/// Gymnasium's default settings, for planning algorithms that need its model
/// ([`grid::GridWorld::model`]).
pub fn grid_world(id: &str) -> EnvResult<grid::GridWorld> {
    match id {
        "FrozenLake-v1" => grid::GridWorld::frozen_lake("FrozenLake-v1", &grid::LAKE_4X4, true, 100),
        "FrozenLake8x8-v1" => {
            grid::GridWorld::frozen_lake("FrozenLake8x8-v1", &grid::LAKE_8X8, true, 200)
        }
        "CliffWalking-v1" => Ok(grid::GridWorld::cliff_walking()),
        _ => Err(EnvError::UnknownId(format!(
            "'{id}' is not a grid world; the grid worlds are FrozenLake-v1, FrozenLake8x8-v1 and CliffWalking-v1"
        ))),
    }
}

/// Whether `id` names a native environment.
pub fn is_native(id: &str) -> bool {
    NATIVE_IDS.contains(&id)
}

/// The error for an id we do not know: lists the native ids, suggests close matches and
/// points to the Gymnasium bridge.
pub fn unknown_id(id: &str) -> EnvError {
    let mut msg = format!("unknown environment id '{id}'.");
    if let Some(rest) = id.strip_prefix("gym:") {
        msg.push_str(&format!(
            " The 'gym:' prefix asks for Gymnasium's own '{rest}', which needs the \
             Gymnasium bridge: this build or this machine does not provide it."
        ));
    } else {
        let suggestions = close_matches(id);
        if !suggestions.is_empty() {
            let quoted: Vec<String> = suggestions.iter().map(|s| format!("'{s}'")).collect();
            msg.push_str(&format!(" Did you mean {}?", quoted.join(" or ")));
        }
    }
    msg.push_str(&format!(
        "\nNative environments: {}.\nOther Gymnasium environments are reached through the \
         Gymnasium bridge: write 'gym:ID' (e.g. 'gym:LunarLander-v3'), or use any Gymnasium \
         id directly when Python has the `gymnasium` package installed \
         (`pip install gymnasium`).",
        NATIVE_IDS.join(", ")
    ));
    EnvError::UnknownId(msg)
}

/// Native ids within a small edit distance of `id` (ignoring case), closest first.
fn close_matches(id: &str) -> Vec<&'static str> {
    let wanted = id.to_lowercase();
    let mut scored: Vec<(usize, &'static str)> = NATIVE_IDS
        .iter()
        .filter_map(|&known| {
            let known_lower = known.to_lowercase();
            let distance = strsim::levenshtein(&wanted, &known_lower);
            // Allow about one typo per four characters, or a missing/different "-vN" suffix.
            let same_name = known_lower.split("-v").next() == wanted.split("-v").next();
            let close = distance <= (known.len() / 4).max(2) || same_name;
            close.then_some((distance, known))
        })
        .collect();
    scored.sort();
    scored.into_iter().map(|(_, known)| known).collect()
}

// ---------------------------------------------------------------------------------------------
// Helpers shared by the environment files.

/// The index of a discrete action in `0..n`, or a `BadAction` error.
pub(crate) fn discrete_action(env: &str, n: usize, action: &Action) -> EnvResult<usize> {
    match action {
        Action::Discrete(i) if *i < n => Ok(*i),
        Action::Discrete(i) => Err(bad_action(
            env,
            format!("action {i} is out of range: the action space is Discrete({n}), so use 0..{n}"),
        )),
        Action::Continuous(v) => Err(bad_action(
            env,
            format!("expected a discrete action in 0..{n}, got the continuous action {v:?}"),
        )),
    }
}

/// The values of a continuous action of length `dim`, all finite, or a `BadAction` error.
/// Values outside the action space's bounds are allowed: the environment clips them.
pub(crate) fn continuous_action<'a>(
    env: &str,
    dim: usize,
    action: &'a Action,
) -> EnvResult<&'a [f32]> {
    match action {
        Action::Continuous(v) if v.len() != dim => Err(bad_action(
            env,
            format!("expected {dim} action value(s), got {}: {v:?}", v.len()),
        )),
        Action::Continuous(v) if v.iter().any(|x| !x.is_finite()) => Err(bad_action(
            env,
            format!("action values must be finite numbers, got {v:?}"),
        )),
        Action::Continuous(v) => Ok(v),
        Action::Discrete(i) => Err(bad_action(
            env,
            format!("expected a continuous action of {dim} value(s), got the discrete action {i}"),
        )),
    }
}

fn bad_action(env: &str, msg: String) -> EnvError {
    EnvError::BadAction {
        env: env.to_string(),
        msg,
    }
}

/// `state` as an array of `N` values, or an error naming what was expected.
pub(crate) fn state_array<const N: usize>(
    env: &str,
    layout: &str,
    state: &[f64],
) -> EnvResult<[f64; N]> {
    state.try_into().map_err(|_| {
        EnvError::Backend(format!(
            "{env}: set_state expects {N} values [{layout}], got {}",
            state.len()
        ))
    })
}

/// `x ** 2` as Python and numpy compute it for a single float: C's `pow(x, 2.0)`, which for
/// about one value in a thousand differs from `x * x` in the last bit. Gymnasium squares this
/// way, so we do too wherever it does. (`black_box` keeps the compiler from turning
/// `pow(x, 2.0)` back into `x * x`.)
pub(crate) fn py_square(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

/// [`py_square`] for a float32 (numpy's `np.float32 ** 2` calls C's `powf`).
pub(crate) fn py_square_f32(x: f32) -> f32 {
    x.powf(std::hint::black_box(2.0))
}

/// Uniform sample in `[low, high)`, as numpy's `uniform(low, high)`.
pub(crate) fn uniform(rng: &mut ChaCha8Rng, low: f64, high: f64) -> f64 {
    use rand::Rng;
    rng.random_range(low..high)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn all_native_ids_are_constructible_with_their_time_limits() {
        let expected = [
            ("CartPole-v1", Some(500)),
            ("Acrobot-v1", Some(500)),
            ("MountainCar-v0", Some(200)),
            ("MountainCarContinuous-v0", Some(999)),
            ("Pendulum-v1", Some(200)),
            ("InvertedPendulum-rs-v0", Some(1000)),
            ("FrozenLake-v1", Some(100)),
            ("FrozenLake8x8-v1", Some(200)),
            ("CliffWalking-v1", None),
        ];
        assert_eq!(NATIVE_IDS.len(), expected.len());
        for (id, limit) in expected {
            assert!(is_native(id));
            let env = make(id).expect("native id should be constructible");
            assert_eq!(env.id(), id);
            assert_eq!(env.max_episode_steps(), limit, "{id}");
            assert_eq!(env.grid_world().is_some(), GRID_IDS.contains(&id), "{id}");
            let native = make_native(id).expect("native id should be constructible");
            assert_eq!(native.id(), id);
        }
    }

    #[test]
    fn every_env_truncates_exactly_at_its_time_limit() {
        for &id in NATIVE_IDS {
            let mut env = make_native(id).expect("native id");
            env.reset(Some(0)).expect("reset");
            let Some(limit) = env.max_episode_steps() else {
                assert_eq!(
                    id, "CliffWalking-v1",
                    "only the cliff walk has no time limit"
                );
                continue;
            };
            let start = env.state();
            for step in 1..=limit {
                // Hold the system at its start so no termination gets in the way.
                env.set_state(&start).expect("set_state");
                let action = neutral_action(env.action_space());
                let result = env.step(&action).expect("step");
                assert_eq!(result.truncated, step == limit, "{id} at step {step}");
            }
            // A reset starts the count again.
            env.reset(None).expect("reset");
            let action = neutral_action(env.action_space());
            assert!(!env.step(&action).expect("step").truncated, "{id}");
        }
    }

    fn neutral_action(space: &Space) -> Action {
        match space {
            Space::Discrete(n) => Action::Discrete(n / 2),
            Space::Box { shape, .. } => Action::Continuous(vec![0.0; shape.iter().product()]),
        }
    }

    #[test]
    fn seeded_reset_is_deterministic_and_unseeded_reset_moves_on() {
        for &id in NATIVE_IDS {
            let mut a = make_native(id).expect("native id");
            let mut b = make_native(id).expect("native id");
            let first = a.reset(Some(42)).expect("reset");
            assert_eq!(first, b.reset(Some(42)).expect("reset"), "{id}");
            let first_state = a.state();
            assert_eq!(first_state, b.state(), "{id}");
            let action = neutral_action(a.action_space());
            for _ in 0..5 {
                assert_eq!(
                    a.step(&action).expect("step"),
                    b.step(&action).expect("step")
                );
            }
            // The next unseeded reset continues the same random stream in both.
            assert_eq!(a.reset(None).expect("reset"), b.reset(None).expect("reset"));
            assert_eq!(a.state(), b.state(), "{id}");
            if GRID_IDS.contains(&id) {
                // A grid world always starts on its one start tile.
                continue;
            }
            assert_ne!(a.state(), first_state, "{id}");
            // Another seed gives another start.
            assert_ne!(a.reset(Some(43)).expect("reset"), first, "{id}");
        }
    }

    #[test]
    fn step_before_reset_is_an_error_not_a_panic() {
        for &id in NATIVE_IDS {
            let mut env = make(id).expect("native id");
            let action = neutral_action(env.action_space());
            assert!(
                matches!(env.step(&action), Err(EnvError::BadAction { .. })),
                "{id}"
            );
            assert!(env.render_text().contains("reset"));
        }
    }

    #[test]
    fn bad_actions_are_errors() {
        for &id in NATIVE_IDS {
            let mut env = make(id).expect("native id");
            env.reset(Some(1)).expect("reset");
            let bad: Vec<Action> = match env.action_space() {
                Space::Discrete(n) => vec![
                    Action::Discrete(*n),
                    Action::Discrete(usize::MAX),
                    Action::Continuous(vec![0.0]),
                ],
                Space::Box { .. } => vec![
                    Action::Continuous(vec![]),
                    Action::Continuous(vec![0.0, 0.0]),
                    Action::Continuous(vec![f32::NAN]),
                    Action::Continuous(vec![f32::INFINITY]),
                    Action::Discrete(0),
                ],
            };
            for action in bad {
                match env.step(&action) {
                    Err(EnvError::BadAction { env: name, msg }) => {
                        assert_eq!(name, id);
                        assert!(!msg.is_empty());
                    }
                    other => panic!("{id}: {action:?} gave {other:?}"),
                }
            }
            // The episode can go on after a rejected action.
            let ok = neutral_action(env.action_space());
            assert!(env.step(&ok).is_ok(), "{id}");
        }
    }

    #[test]
    fn set_state_checks_the_length() {
        for &id in NATIVE_IDS {
            let mut env = make_native(id).expect("native id");
            env.reset(Some(0)).expect("reset");
            let n = env.state().len();
            assert!(env.set_state(&vec![0.0; n + 1]).is_err(), "{id}");
            assert!(env.set_state(&vec![0.0; n]).is_ok(), "{id}");
            assert_eq!(env.state(), vec![0.0; n], "{id}");
        }
    }

    #[test]
    fn observations_match_the_observation_space() {
        for &id in NATIVE_IDS {
            let mut env = make(id).expect("native id");
            let obs = env.reset(Some(3)).expect("reset");
            let space = env.observation_space().clone();
            assert_eq!(obs.len(), space.flat_dim(), "{id}");
            if let Space::Box { low, high, .. } = &space {
                for (i, x) in obs.iter().enumerate() {
                    assert!(low[i] <= *x && *x <= high[i], "{id}: obs[{i}] = {x}");
                }
            }
        }
    }

    #[test]
    fn render_text_is_small() {
        for &id in NATIVE_IDS {
            let mut env = make(id).expect("native id");
            env.reset(Some(0)).expect("reset");
            let frame = env.render_text();
            let lines: Vec<&str> = frame.lines().collect();
            assert!(lines.len() >= 3 && lines.len() <= 13, "{id}:\n{frame}");
            for line in &lines {
                assert!(line.chars().count() <= 64, "{id}: line too wide: {line}");
            }
        }
    }

    #[test]
    fn diverged_states_neither_hang_nor_panic() {
        // A grid world's state is a cell index, which set_state checks (grid.rs's tests).
        for &id in NATIVE_IDS.iter().filter(|id| !GRID_IDS.contains(id)) {
            let mut env = make_native(id).expect("native id");
            env.reset(Some(0)).expect("reset");
            let n = env.state().len();
            for bad in [f64::NAN, f64::INFINITY, -1e300] {
                env.set_state(&vec![bad; n]).expect("set_state");
                let action = neutral_action(env.action_space());
                let _ = env.step(&action).expect("a finite action is accepted");
                let frame = env.render_text();
                assert!(!frame.is_empty(), "{id}");
            }
        }
    }

    #[test]
    fn unknown_id_lists_native_ids_and_suggests_close_ones() {
        let err = make("CartPol-v1").err().expect("unknown id");
        assert!(matches!(err, EnvError::UnknownId(_)));
        let msg = err.to_string();
        assert!(msg.contains("Did you mean 'CartPole-v1'"), "{msg}");
        for id in NATIVE_IDS {
            assert!(msg.contains(id), "{msg}");
        }
        assert!(
            msg.contains("gym:ID") && msg.contains("pip install gymnasium"),
            "{msg}"
        );

        let msg = make("cartpole").err().expect("unknown id").to_string();
        assert!(msg.contains("Did you mean 'CartPole-v1'"), "{msg}");
        let msg = make("MountainCar-v1")
            .err()
            .expect("unknown id")
            .to_string();
        assert!(msg.contains("'MountainCar-v0'"), "{msg}");
        let msg = make_native("HalfCheetah-v5")
            .err()
            .expect("unknown")
            .to_string();
        assert!(!msg.contains("Did you mean"), "{msg}");
        assert!(msg.contains("Gymnasium bridge"), "{msg}");
        let msg = make("gym:CartPole-v1").err().expect("unknown").to_string();
        assert!(msg.contains("'gym:' prefix"), "{msg}");
    }

    #[test]
    fn close_matches_allow_a_typo_or_another_version() {
        assert_eq!(close_matches("pendlum-v1"), ["Pendulum-v1"]);
        assert_eq!(close_matches("Pendulum-v1"), ["Pendulum-v1"]);
        assert_eq!(close_matches("cartpole-v0"), ["CartPole-v1"]);
        assert!(close_matches("HalfCheetah-v5").is_empty());
    }
}
