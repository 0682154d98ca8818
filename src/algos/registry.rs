//! The one table of algorithms: everything the rest of the tutor needs to know about each (`run`,
//! its `--help`, the TUI's form, the lessons' checks and the tests read it from here). Adding an
//! algorithm means adding its file and one entry below.

use anyhow::Result;
use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value as Json;

use super::{ddpg, pg_math, ppo, sac, td3, trpo, vpg, EnvFn, Exec, RunOptions, RunSummary};
use crate::env::Space;

/// Whether the data an algorithm learns from comes from its current policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Policy {
    On,
    Off,
}

/// The action spaces an algorithm accepts (every algorithm here takes Box observations).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actions {
    /// Discrete or Box.
    Any,
    /// Box only.
    Continuous,
    /// Discrete only.
    Discrete,
}

/// One algorithm's entry.
pub struct Algorithm {
    /// The name `spinup-tutor run` takes.
    pub name: &'static str,
    /// One line for `spinup-tutor run --help`.
    pub summary: &'static str,
    pub policy: Policy,
    /// Runs as several data-parallel workers (`--cpu N`, mpirun).
    pub data_parallel: bool,
    pub actions: Actions,
    /// Writes checkpoints and can be resumed (`--resume`).
    pub resumable: bool,
    /// The environment the TUI's form starts with.
    pub default_env: &'static str,
    /// The config type's defaults, as nested JSON.
    pub default_config: fn() -> Json,
    /// `config` read into the config type and written back, or why it does not fit.
    pub typed_config: fn(&Json) -> std::result::Result<Json, serde_json::Error>,
    /// The entry point: a complete config as JSON, the run's options and workers.
    pub run: fn(&EnvFn, &Json, RunOptions, &Exec) -> Result<RunSummary>,
}

fn defaults<T: Default + Serialize>() -> Json {
    let mut v = serde_json::to_value(T::default()).unwrap_or(Json::Null);
    crate::config::tidy_f32(&mut v);
    v
}

fn typed<T: DeserializeOwned + Serialize>(
    c: &Json,
) -> std::result::Result<Json, serde_json::Error> {
    let mut v = serde_json::to_value(serde_json::from_value::<T>(c.clone())?)?;
    crate::config::tidy_f32(&mut v);
    Ok(v)
}

fn cfg<T: DeserializeOwned>(c: &Json) -> Result<T> {
    Ok(serde_json::from_value(c.clone())?)
}

/// Every algorithm, in the order menus list them.
pub const ALGORITHMS: &[Algorithm] = &[
    Algorithm {
        name: "vpg",
        summary: "Vanilla Policy Gradient with GAE-lambda advantages (on-policy; Discrete or Box actions).",
        policy: Policy::On,
        data_parallel: true,
        actions: Actions::Any,
        resumable: true,
        default_env: "CartPole-v1",
        default_config: defaults::<vpg::VpgConfig>,
        typed_config: typed::<vpg::VpgConfig>,
        run: |env_fn, c, opts, exec| vpg::vpg(env_fn, &cfg(c)?, opts, exec, &Default::default()),
    },
    Algorithm {
        name: "trpo",
        summary: "Trust Region Policy Optimization (on-policy; Discrete or Box actions). --algo npg gives the Natural Policy Gradient.",
        policy: Policy::On,
        data_parallel: true,
        actions: Actions::Any,
        resumable: true,
        default_env: "CartPole-v1",
        default_config: defaults::<trpo::TrpoConfig>,
        typed_config: typed::<trpo::TrpoConfig>,
        run: |env_fn, c, opts, exec| trpo::trpo(env_fn, &cfg(c)?, opts, exec, &Default::default()),
    },
    Algorithm {
        name: "ppo",
        summary: "Proximal Policy Optimization, clipped objective with early stopping on KL (on-policy; Discrete or Box actions).",
        policy: Policy::On,
        data_parallel: true,
        actions: Actions::Any,
        resumable: true,
        default_env: "CartPole-v1",
        default_config: defaults::<ppo::PpoConfig>,
        typed_config: typed::<ppo::PpoConfig>,
        run: |env_fn, c, opts, exec| ppo::ppo(env_fn, &cfg(c)?, opts, exec, &Default::default()),
    },
    Algorithm {
        name: "ddpg",
        summary: "Deep Deterministic Policy Gradient (off-policy; Box actions only).",
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Continuous,
        resumable: true,
        default_env: "Pendulum-v1",
        default_config: defaults::<ddpg::DdpgConfig>,
        typed_config: typed::<ddpg::DdpgConfig>,
        run: |env_fn, c, opts, exec| ddpg::ddpg(env_fn, &cfg(c)?, opts, exec, &Default::default()),
    },
    Algorithm {
        name: "td3",
        summary: "Twin Delayed DDPG (off-policy; Box actions only).",
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Continuous,
        resumable: true,
        default_env: "Pendulum-v1",
        default_config: defaults::<td3::Td3Config>,
        typed_config: typed::<td3::Td3Config>,
        run: |env_fn, c, opts, exec| td3::td3(env_fn, &cfg(c)?, opts, exec, &Default::default()),
    },
    Algorithm {
        name: "sac",
        summary: "Soft Actor-Critic (off-policy; Box actions only). --alpha auto tunes the entropy coefficient (an addition beyond Spinning Up, off by default).",
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Continuous,
        resumable: true,
        default_env: "Pendulum-v1",
        default_config: defaults::<sac::SacConfig>,
        typed_config: typed::<sac::SacConfig>,
        run: |env_fn, c, opts, exec| sac::sac(env_fn, &cfg(c)?, opts, exec),
    },
    Algorithm {
        name: "simple_pg",
        summary: "The simplest policy gradient of Part 3: weights R(tau) (Discrete actions).",
        policy: Policy::On,
        data_parallel: false,
        actions: Actions::Discrete,
        resumable: false,
        default_env: "CartPole-v1",
        default_config: defaults::<pg_math::PgConfig>,
        typed_config: typed::<pg_math::PgConfig>,
        run: |env_fn, c, opts, _| pg_math::simple_pg::simple_pg(env_fn, &cfg(c)?, opts),
    },
    Algorithm {
        name: "rtg_pg",
        summary: "Reward-to-go policy gradient of Part 3 (Discrete actions).",
        policy: Policy::On,
        data_parallel: false,
        actions: Actions::Discrete,
        resumable: false,
        default_env: "CartPole-v1",
        default_config: defaults::<pg_math::PgConfig>,
        typed_config: typed::<pg_math::PgConfig>,
        run: |env_fn, c, opts, _| pg_math::rtg_pg::rtg_pg(env_fn, &cfg(c)?, opts),
    },
];

/// The algorithm called `name`.
pub fn get(name: &str) -> Option<&'static Algorithm> {
    ALGORITHMS.iter().find(|a| a.name == name)
}

/// Every algorithm's name, in the table's order.
pub const NAMES: [&str; ALGORITHMS.len()] = {
    let mut names = [""; ALGORITHMS.len()];
    let mut i = 0;
    while i < names.len() {
        names[i] = ALGORITHMS[i].name;
        i += 1;
    }
    names
};

impl Algorithm {
    /// Whether it can act in `space`; the error says what to use instead.
    pub fn action_space_ok(&self, space: &Space) -> std::result::Result<(), String> {
        let algo = self.name;
        match (self.actions, space) {
            (Actions::Continuous, Space::Discrete(n)) => Err(format!(
                "{algo} needs a continuous (Box) action space, but this environment has Discrete({n}) actions: \
                 try vpg, trpo or ppo, or a continuous environment such as Pendulum-v1"
            )),
            (Actions::Discrete, Space::Box { .. }) => Err(format!(
                "{algo} needs a discrete action space (e.g. CartPole-v1); for continuous actions try vpg or ppo"
            )),
            _ => Ok(()),
        }
    }

    /// Why it cannot run with `--cpu` above 1.
    pub fn not_parallel(&self) -> String {
        let algo = self.name;
        match self.policy {
            Policy::Off => format!("{algo} is off-policy and runs in one process; --cpu must be 1 (and no mpirun), as in Spinning Up"),
            Policy::On => format!("{algo} runs in one process; --cpu must be 1 (and no mpirun); vpg, trpo and ppo can use several"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_every_default_config_reads_back() {
        for (i, n) in NAMES.iter().enumerate() {
            assert!(!NAMES[..i].contains(n), "{n} twice");
        }
        for a in ALGORITHMS {
            let d = (a.default_config)();
            assert!(d.is_object(), "{}", a.name);
            assert_eq!((a.typed_config)(&d).unwrap(), d, "{}", a.name);
            assert!(d.get("seed").is_some(), "{}", a.name);
        }
        assert!(get("ppo").is_some_and(|a| a.data_parallel && a.policy == Policy::On));
        assert!(get("dqn").is_none());
    }
}
