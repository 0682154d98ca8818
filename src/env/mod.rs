//! Environments with Gymnasium's semantics.
//!
//! An environment is reset with an optional seed and stepped with an action; every step returns
//! the next observation, the reward, and the two episode-ending flags Gymnasium uses:
//! `terminated` (the MDP reached a terminal state, so there is no value beyond it) and
//! `truncated` (the episode was cut short, usually by a time limit, so the state still has value).

use std::fmt;

#[cfg(feature = "gymnasium")]
pub mod gym;
pub mod native;

/// An observation or action space.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Space {
    /// Integers `0..n`.
    Discrete(usize),
    /// A box of real vectors, bounded element-wise by `low` and `high` (which may be infinite).
    Box {
        low: Vec<f32>,
        high: Vec<f32>,
        shape: Vec<usize>,
    },
}

impl Space {
    /// A box with the same bounds in every dimension.
    pub fn uniform_box(low: f32, high: f32, dim: usize) -> Space {
        Space::Box {
            low: vec![low; dim],
            high: vec![high; dim],
            shape: vec![dim],
        }
    }

    /// Number of scalars in one element of the space (1 for Discrete).
    pub fn flat_dim(&self) -> usize {
        match self {
            Space::Discrete(_) => 1,
            Space::Box { shape, .. } => shape.iter().product(),
        }
    }

    pub fn is_discrete(&self) -> bool {
        matches!(self, Space::Discrete(_))
    }
}

impl fmt::Display for Space {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Space::Discrete(n) => write!(f, "Discrete({n})"),
            Space::Box { shape, .. } => write!(f, "Box(shape={shape:?})"),
        }
    }
}

/// An action handed to [`Env::step`].
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    Discrete(usize),
    Continuous(Vec<f32>),
}

/// What one environment step returns (Gymnasium's 5-tuple without `info`).
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    pub obs: Vec<f32>,
    pub reward: f64,
    pub terminated: bool,
    pub truncated: bool,
}

/// Errors an environment reports to the learner.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("{0}")]
    UnknownId(String),
    #[error("bad action for {env}: {msg}")]
    BadAction { env: String, msg: String },
    #[error("{0}")]
    Backend(String),
}

pub type EnvResult<T> = Result<T, EnvError>;

/// The environment interface, after Gymnasium's `Env`.
pub trait Env: Send {
    /// The id the environment was made with, e.g. `CartPole-v1`.
    fn id(&self) -> &str;
    fn observation_space(&self) -> &Space;
    fn action_space(&self) -> &Space;
    /// Start a new episode. `Some(seed)` re-seeds the environment's random generator;
    /// `None` keeps drawing from it.
    fn reset(&mut self, seed: Option<u64>) -> EnvResult<Vec<f32>>;
    /// Advance one step. Time limits (Gymnasium's `TimeLimit`) are applied inside.
    fn step(&mut self, action: &Action) -> EnvResult<Step>;
    /// One frame as a few lines of text, for `test-policy` and the TUI.
    fn render_text(&self) -> String;
    /// The time limit of an episode, as in Gymnasium's registration.
    fn max_episode_steps(&self) -> Option<usize>;
    /// The grid world behind this environment, with its whole model `P`, when it is one of the
    /// native grid worlds (value maps and grid renderings need it); `None` for the others,
    /// including Gymnasium's own grid worlds.
    fn grid_world(&self) -> Option<&native::grid::GridWorld> {
        None
    }
    /// The whole model `P` of a finite MDP, for planning algorithms (value and policy
    /// iteration): a native grid world's, or a Gymnasium toy-text environment's
    /// `env.unwrapped.P` read through the bridge. `Err` says why there is none.
    fn tabular_model(&self) -> Result<&native::grid::TabularModel, String> {
        match self.grid_world() {
            Some(g) => Ok(g.model()),
            None => Err(format!("{} exposes no model P", self.id())),
        }
    }
}

/// A Discrete(n) observation `[i]` as the one-hot vector of length n that networks take
/// (`e_i`). Box observations pass through a [`OneHot`] unchanged.
pub fn one_hot_obs(n: usize, obs: &[f32]) -> EnvResult<Vec<f32>> {
    let bad = || {
        EnvError::Backend(format!(
            "a Discrete({n}) observation is one whole number in 0..{n}, got {obs:?}"
        ))
    };
    let [i] = obs else { return Err(bad()) };
    if !(i.fract() == 0.0 && *i >= 0.0 && (*i as usize) < n) {
        return Err(bad());
    }
    let mut v = vec![0.0; n];
    v[*i as usize] = 1.0;
    Ok(v)
}

/// The space networks see for `space`: a Discrete(n) observation becomes the box [0, 1]^n of
/// its one-hot vectors; a Box stays as it is.
pub fn one_hot_space(space: &Space) -> Space {
    match space {
        Space::Discrete(n) => Space::uniform_box(0.0, 1.0, *n),
        other => other.clone(),
    }
}

/// An environment whose Discrete observations are given one-hot encoded, for the algorithms
/// whose networks take vectors (vpg, trpo, ppo). Everything else is the wrapped environment's.
pub struct OneHot {
    inner: Box<dyn Env>,
    n: usize,
    space: Space,
}

/// `env` with one-hot observations if they are Discrete; otherwise `env` itself.
pub fn one_hot(env: Box<dyn Env>) -> Box<dyn Env> {
    match env.observation_space() {
        Space::Discrete(n) => {
            let n = *n;
            Box::new(OneHot {
                space: one_hot_space(&Space::Discrete(n)),
                inner: env,
                n,
            })
        }
        Space::Box { .. } => env,
    }
}

impl Env for OneHot {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &Space {
        &self.space
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> EnvResult<Vec<f32>> {
        one_hot_obs(self.n, &self.inner.reset(seed)?)
    }
    fn step(&mut self, action: &Action) -> EnvResult<Step> {
        let s = self.inner.step(action)?;
        Ok(Step {
            obs: one_hot_obs(self.n, &s.obs)?,
            ..s
        })
    }
    fn render_text(&self) -> String {
        self.inner.render_text()
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.inner.max_episode_steps()
    }
    fn grid_world(&self) -> Option<&native::grid::GridWorld> {
        self.inner.grid_world()
    }
    fn tabular_model(&self) -> Result<&native::grid::TabularModel, String> {
        self.inner.tabular_model()
    }
}

/// Make an environment from its id.
///
/// - a native id (see [`native::NATIVE_IDS`], the grid worlds included) runs the Rust version;
/// - `gym:ID` always runs Gymnasium's `ID` in Python, even when a native version exists
///   (useful to compare the two);
/// - any other id is looked up in Gymnasium (feature `gymnasium`, on by default).
///
/// An id known to neither gives one message listing the native ids and close matches.
pub fn make(id: &str) -> EnvResult<Box<dyn Env>> {
    // `gym_id` is the Gymnasium id, `requested` what the caller wrote (maybe with `gym:`).
    #[cfg(feature = "gymnasium")]
    fn make_gymnasium(gym_id: &str, _requested: &str) -> EnvResult<Box<dyn Env>> {
        Ok(Box::new(gym::make(gym_id)?))
    }

    #[cfg(not(feature = "gymnasium"))]
    fn make_gymnasium(gym_id: &str, requested: &str) -> EnvResult<Box<dyn Env>> {
        let mut msg = match native::unknown_id(requested) {
            EnvError::UnknownId(msg) => msg,
            other => other.to_string(),
        };
        msg.push_str(&format!(
            "\nThis spinup-tutor was built without the Gymnasium bridge, so only native \
             environments run. To use '{gym_id}', rebuild with the default features \
             (`cargo build --release`) and install Gymnasium (`pip install gymnasium`)."
        ));
        Err(EnvError::UnknownId(msg))
    }

    match id.strip_prefix("gym:") {
        Some(gym_id) => make_gymnasium(gym_id, id),
        None if native::is_native(id) => native::make(id),
        None => make_gymnasium(id, id),
    }
}
