//! The one table of algorithms: everything the rest of the tutor needs to know about each (`run`,
//! its `--help`, the TUI's form, the lessons' checks and the tests read it from here). Adding an
//! algorithm means adding its file and one entry below.

use anyhow::Result;
use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value as Json;

use super::{ddpg, dqn, pg_math, policy_iteration, ppo, q_learning, rollout, sac, sarsa};
use super::{tabular, td3, trpo, value_iteration, vpg};
use super::{EnvFn, Exec, RunOptions, RunSummary, SavedPolicyFn};
use crate::env::Space;

/// Whether the data an algorithm learns from comes from its current policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Policy {
    On,
    Off,
}

/// The action spaces an algorithm accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Actions {
    /// Discrete or Box.
    Any,
    /// Box only.
    Continuous,
    /// Discrete only.
    Discrete,
}

/// The observation spaces an algorithm accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Observations {
    /// Box only (the networks take vectors).
    Box,
    /// Box, or Discrete given to the networks one-hot encoded (vpg, trpo, ppo).
    BoxOrOneHot,
    /// Discrete only: a table with one row per state (q_learning, sarsa).
    Discrete,
    /// Discrete, with the environment's model `P` (value_iteration, policy_iteration): the
    /// native grid worlds.
    Model,
}

/// The part of the course an algorithm belongs to (the TUI's Algorithms screen lists them by
/// it, in this order).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Section {
    /// The six reference algorithms, each with its own lesson.
    Reference,
    /// The simple policy gradients of Part 3 of the introduction.
    Part3,
    /// The tabular methods of the Foundations lesson.
    Tabular,
    /// Deep Q-learning, from the Foundations lesson.
    DeepQ,
}

/// The doc comments of a config struct's fields, keyed as [`crate::config::flatten`] names the
/// keys (`gamma`, `ac_kwargs:hidden_sizes`). `build.rs` writes one impl per `...Config` struct of
/// `src/algos/` (and `AcKwargs`) from the `///` lines above each field; their first line is the
/// field's help in `run ALGO --help`, the TUI's form and its Algorithms screen.
pub trait FieldDocs {
    const FIELD_DOCS: &'static [(&'static str, &'static str)];
}

include!(concat!(env!("OUT_DIR"), "/config_docs.rs"));

/// One algorithm's entry.
pub struct Algorithm {
    /// The name `spinup-tutor run` takes.
    pub name: &'static str,
    /// One line for `spinup-tutor run --help`.
    pub summary: &'static str,
    /// Its full name (the TUI's Algorithms screen).
    pub title: &'static str,
    /// What sets it apart beyond its policy and spaces, said after them, if anything.
    pub traits: Option<&'static str>,
    /// The lesson that teaches it, and a word of the heading to open it at.
    pub lesson: (&'static str, Option<&'static str>),
    pub section: Section,
    pub policy: Policy,
    /// Runs as several data-parallel workers (`--cpu N`, mpirun).
    pub data_parallel: bool,
    pub actions: Actions,
    pub observations: Observations,
    /// Writes checkpoints and can be resumed (`--resume`).
    pub resumable: bool,
    /// The environment the TUI's form starts with.
    pub default_env: &'static str,
    /// The config type's defaults, as nested JSON.
    pub default_config: fn() -> Json,
    /// The config type's field docs ([`FieldDocs`]), read by [`Algorithm::help`].
    pub field_docs: &'static [(&'static str, &'static str)],
    /// `config` read into the config type and written back, or why it does not fit.
    pub typed_config: fn(&Json) -> std::result::Result<Json, serde_json::Error>,
    /// The entry point: a complete config as JSON, the run's options and workers.
    pub run: fn(&EnvFn, &Json, RunOptions, &Exec) -> Result<RunSummary>,
    /// Rebuilds the policy a run saved (`test-policy`); `None` when its runs save no model.
    pub saved_policy: Option<SavedPolicyFn>,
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
        summary: "Vanilla Policy Gradient with GAE-lambda advantages (on-policy; Discrete or Box actions; a Discrete observation is one-hot encoded).",
        title: "Vanilla Policy Gradient",
        traits: None,
        lesson: ("algo_vpg.md", None),
        section: Section::Reference,
        policy: Policy::On,
        data_parallel: true,
        actions: Actions::Any,
        observations: Observations::BoxOrOneHot,
        resumable: true,
        default_env: "CartPole-v1",
        default_config: defaults::<vpg::VpgConfig>,
        field_docs: <vpg::VpgConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<vpg::VpgConfig>,
        run: |env_fn, c, opts, exec| vpg::vpg(env_fn, &cfg(c)?, opts, exec, &Default::default()),
        saved_policy: Some(rollout::saved_policy),
    },
    Algorithm {
        name: "trpo",
        summary: "Trust Region Policy Optimization (on-policy; Discrete or Box actions; a Discrete observation is one-hot encoded). --algo npg gives the Natural Policy Gradient.",
        title: "Trust Region Policy Optimization",
        traits: None,
        lesson: ("algo_trpo.md", None),
        section: Section::Reference,
        policy: Policy::On,
        data_parallel: true,
        actions: Actions::Any,
        observations: Observations::BoxOrOneHot,
        resumable: true,
        default_env: "CartPole-v1",
        default_config: defaults::<trpo::TrpoConfig>,
        field_docs: <trpo::TrpoConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<trpo::TrpoConfig>,
        run: |env_fn, c, opts, exec| trpo::trpo(env_fn, &cfg(c)?, opts, exec, &Default::default()),
        saved_policy: Some(rollout::saved_policy),
    },
    Algorithm {
        name: "ppo",
        summary: "Proximal Policy Optimization, clipped objective with early stopping on KL (on-policy; Discrete or Box actions; a Discrete observation is one-hot encoded).",
        title: "Proximal Policy Optimization",
        traits: None,
        lesson: ("algo_ppo.md", None),
        section: Section::Reference,
        policy: Policy::On,
        data_parallel: true,
        actions: Actions::Any,
        observations: Observations::BoxOrOneHot,
        resumable: true,
        default_env: "CartPole-v1",
        default_config: defaults::<ppo::PpoConfig>,
        field_docs: <ppo::PpoConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<ppo::PpoConfig>,
        run: |env_fn, c, opts, exec| ppo::ppo(env_fn, &cfg(c)?, opts, exec, &Default::default()),
        saved_policy: Some(rollout::saved_policy),
    },
    Algorithm {
        name: "ddpg",
        summary: "Deep Deterministic Policy Gradient (off-policy; Box actions only).",
        title: "Deep Deterministic Policy Gradient",
        traits: None,
        lesson: ("algo_ddpg.md", None),
        section: Section::Reference,
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Continuous,
        observations: Observations::Box,
        resumable: true,
        default_env: "Pendulum-v1",
        default_config: defaults::<ddpg::DdpgConfig>,
        field_docs: <ddpg::DdpgConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<ddpg::DdpgConfig>,
        run: |env_fn, c, opts, exec| ddpg::ddpg(env_fn, &cfg(c)?, opts, exec, &Default::default()),
        saved_policy: Some(ddpg::saved_policy),
    },
    Algorithm {
        name: "td3",
        summary: "Twin Delayed DDPG (off-policy; Box actions only).",
        title: "Twin Delayed DDPG",
        traits: None,
        lesson: ("algo_td3.md", None),
        section: Section::Reference,
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Continuous,
        observations: Observations::Box,
        resumable: true,
        default_env: "Pendulum-v1",
        default_config: defaults::<td3::Td3Config>,
        field_docs: <td3::Td3Config as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<td3::Td3Config>,
        run: |env_fn, c, opts, exec| td3::td3(env_fn, &cfg(c)?, opts, exec, &Default::default()),
        saved_policy: Some(td3::saved_policy),
    },
    Algorithm {
        name: "sac",
        summary: "Soft Actor-Critic (off-policy; Box actions only). --alpha auto tunes the entropy coefficient (an addition beyond Spinning Up, off by default).",
        title: "Soft Actor-Critic",
        traits: None,
        lesson: ("algo_sac.md", None),
        section: Section::Reference,
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Continuous,
        observations: Observations::Box,
        resumable: true,
        default_env: "Pendulum-v1",
        default_config: defaults::<sac::SacConfig>,
        field_docs: <sac::SacConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<sac::SacConfig>,
        run: |env_fn, c, opts, exec| sac::sac(env_fn, &cfg(c)?, opts, exec),
        saved_policy: Some(sac::saved_policy),
    },
    Algorithm {
        name: "simple_pg",
        summary: "The simplest policy gradient of Part 3: weights R(tau) (Discrete actions).",
        title: "The simplest policy gradient (Part 3)",
        traits: None,
        lesson: ("rl_intro3_policy_optimization.md", Some("implementing the simplest")),
        section: Section::Part3,
        policy: Policy::On,
        data_parallel: false,
        actions: Actions::Discrete,
        observations: Observations::Box,
        resumable: false,
        default_env: "CartPole-v1",
        default_config: defaults::<pg_math::PgConfig>,
        field_docs: <pg_math::PgConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<pg_math::PgConfig>,
        run: |env_fn, c, opts, _| pg_math::simple_pg::simple_pg(env_fn, &cfg(c)?, opts),
        saved_policy: None,
    },
    Algorithm {
        name: "rtg_pg",
        summary: "Reward-to-go policy gradient of Part 3 (Discrete actions).",
        title: "Reward-to-go policy gradient (Part 3)",
        traits: None,
        lesson: ("rl_intro3_policy_optimization.md", Some("reward-to-go")),
        section: Section::Part3,
        policy: Policy::On,
        data_parallel: false,
        actions: Actions::Discrete,
        observations: Observations::Box,
        resumable: false,
        default_env: "CartPole-v1",
        default_config: defaults::<pg_math::PgConfig>,
        field_docs: <pg_math::PgConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<pg_math::PgConfig>,
        run: |env_fn, c, opts, _| pg_math::rtg_pg::rtg_pg(env_fn, &cfg(c)?, opts),
        saved_policy: None,
    },
    Algorithm {
        name: "dqn",
        summary: "Deep Q-Network with a target network and epsilon-greedy exploration (off-policy; Discrete actions only). --double gives double DQN.",
        title: "Deep Q-Network (double DQN with --double)",
        traits: Some("replay and a target network"),
        lesson: ("foundations.md", Some("dqn: two fixes")),
        section: Section::DeepQ,
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Discrete,
        observations: Observations::Box,
        resumable: true,
        default_env: "CartPole-v1",
        default_config: defaults::<dqn::DqnConfig>,
        field_docs: <dqn::DqnConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<dqn::DqnConfig>,
        run: |env_fn, c, opts, exec| dqn::dqn(env_fn, &cfg(c)?, opts, exec, &Default::default()),
        saved_policy: Some(dqn::saved_policy),
    },
    Algorithm {
        name: "value_iteration",
        summary: "Value iteration: Bellman optimality sweeps on the model P of a finite MDP (the native grid worlds, or Gymnasium's toy-text ones such as Taxi-v4; planning, Discrete states and actions).",
        title: "Value iteration",
        traits: None,
        lesson: ("foundations.md", Some("value iteration")),
        section: Section::Tabular,
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Discrete,
        observations: Observations::Model,
        resumable: false,
        default_env: "FrozenLake-v1",
        default_config: defaults::<value_iteration::ValueIterationConfig>,
        field_docs: <value_iteration::ValueIterationConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<value_iteration::ValueIterationConfig>,
        run: |env_fn, c, opts, exec| value_iteration::value_iteration(env_fn, &cfg(c)?, opts, exec),
        saved_policy: Some(tabular::saved_policy),
    },
    Algorithm {
        name: "policy_iteration",
        summary: "Policy iteration: evaluate the policy, improve it greedily, until it is stable; on the model P of a finite MDP (the native grid worlds, or Gymnasium's toy-text ones such as Taxi-v4; planning).",
        title: "Policy iteration",
        traits: None,
        lesson: ("foundations.md", Some("policy iteration")),
        section: Section::Tabular,
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Discrete,
        observations: Observations::Model,
        resumable: false,
        default_env: "FrozenLake-v1",
        default_config: defaults::<policy_iteration::PolicyIterationConfig>,
        field_docs: <policy_iteration::PolicyIterationConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<policy_iteration::PolicyIterationConfig>,
        run: |env_fn, c, opts, exec| policy_iteration::policy_iteration(env_fn, &cfg(c)?, opts, exec),
        saved_policy: Some(tabular::saved_policy),
    },
    Algorithm {
        name: "q_learning",
        summary: "Tabular Q-learning, epsilon-greedy with linear decay (off-policy; Discrete states and actions: grid worlds, Taxi-v4).",
        title: "Tabular Q-learning",
        traits: None,
        lesson: ("foundations.md", Some("q-learning")),
        section: Section::Tabular,
        policy: Policy::Off,
        data_parallel: false,
        actions: Actions::Discrete,
        observations: Observations::Discrete,
        resumable: false,
        default_env: "FrozenLake-v1",
        default_config: defaults::<q_learning::QLearningConfig>,
        field_docs: <q_learning::QLearningConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<q_learning::QLearningConfig>,
        run: |env_fn, c, opts, exec| q_learning::q_learning(env_fn, &cfg(c)?, opts, exec),
        saved_policy: Some(tabular::saved_policy),
    },
    Algorithm {
        name: "sarsa",
        summary: "Tabular SARSA, epsilon-greedy with linear decay (on-policy TD control; Discrete states and actions).",
        title: "Tabular SARSA",
        traits: None,
        lesson: ("foundations.md", Some("sarsa")),
        section: Section::Tabular,
        policy: Policy::On,
        data_parallel: false,
        actions: Actions::Discrete,
        observations: Observations::Discrete,
        resumable: false,
        default_env: "CliffWalking-v1",
        default_config: defaults::<sarsa::SarsaConfig>,
        field_docs: <sarsa::SarsaConfig as FieldDocs>::FIELD_DOCS,
        typed_config: typed::<sarsa::SarsaConfig>,
        run: |env_fn, c, opts, exec| sarsa::sarsa(env_fn, &cfg(c)?, opts, exec),
        saved_policy: Some(tabular::saved_policy),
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
    /// The short help of hyperparameter `key` (a key of [`crate::config::flatten`]): the first
    /// line of its field's doc comment; "" for a key the config does not have.
    pub fn help(&self, key: &str) -> &'static str {
        self.doc(key).lines().next().unwrap_or("")
    }

    /// The whole doc comment of hyperparameter `key`'s field ("" when there is none).
    pub fn doc(&self, key: &str) -> &'static str {
        self.field_docs
            .iter()
            .find(|(k, _)| *k == key)
            .map_or("", |(_, d)| d)
    }

    /// Whether it can act in `space`; the error says what to use instead.
    pub fn action_space_ok(&self, space: &Space) -> std::result::Result<(), String> {
        let algo = self.name;
        match (self.actions, space) {
            (Actions::Continuous, Space::Discrete(n)) => Err(format!(
                "{algo} needs a continuous (Box) action space, but this environment has Discrete({n}) actions: \
                 try vpg, trpo or ppo, or a continuous environment such as Pendulum-v1"
            )),
            (Actions::Discrete, Space::Box { .. }) if self.policy == Policy::Off => Err(format!(
                "{algo} needs a discrete action space (e.g. CartPole-v1), but this environment's actions are continuous (Box): \
                 for continuous actions use ddpg, td3 or sac (Q-learning's continuous-action relatives)"
            )),
            (Actions::Discrete, Space::Box { .. }) => Err(format!(
                "{algo} needs a discrete action space (e.g. CartPole-v1); for continuous actions try vpg or ppo"
            )),
            _ => Ok(()),
        }
    }

    /// Whether it can learn from `env`'s observations; the error says what would work.
    pub fn observations_ok(&self, env: &dyn crate::env::Env) -> std::result::Result<(), String> {
        let (algo, id) = (self.name, env.id());
        let space = env.observation_space();
        match (self.observations, space) {
            (Observations::Box, Space::Discrete(n)) => Err(format!(
                "{algo} needs Box observations (vectors of numbers), but {id} has Discrete({n}) observations \
                 (one state index): try vpg, trpo or ppo (they one-hot encode a Discrete observation), \
                 q_learning or sarsa (tabular), or an environment with Box observations such as Pendulum-v1"
            )),
            (Observations::Discrete | Observations::Model, Space::Box { .. }) => Err(format!(
                "{algo} is tabular: it needs Discrete observations (one state index, as in FrozenLake-v1, \
                 CliffWalking-v1 or Taxi-v4), but {id} has {space} observations: try vpg, trpo or ppo"
            )),
            (Observations::Model, Space::Discrete(_)) => match env.tabular_model() {
                Ok(_) => Ok(()),
                Err(why) => Err(format!(
                    "{algo} plans with the environment's model P, which the native grid worlds \
                     (FrozenLake-v1, FrozenLake8x8-v1, CliffWalking-v1) and Gymnasium's toy-text \
                     environments (gym:FrozenLake-v1, Taxi-v4, ...) expose, but {why}: use q_learning or \
                     sarsa, which learn from experience instead"
                )),
            },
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
        assert!(get("dqn").is_some_and(|a| a.policy == Policy::Off && a.resumable));
    }

    #[test]
    fn every_hyperparameter_has_a_help_line_from_its_doc_comment() {
        for a in ALGORITHMS {
            let keys = crate::config::flatten(&(a.default_config)());
            assert!(keys.len() >= 5, "{}: {keys:?}", a.name);
            for (k, _) in &keys {
                let help = a.help(k);
                assert!(
                    !help.trim().is_empty(),
                    "{}: --{k} has no help: give its config field a /// comment",
                    a.name
                );
                // Shown as plain text in a terminal: no rustdoc markup, one line of help.
                assert!(!help.contains('`'), "{}: --{k}: {help}", a.name);
                assert!(
                    help.chars().count() <= 90,
                    "{}: --{k} too long: {help}",
                    a.name
                );
            }
            for (field, doc) in a.field_docs {
                assert!(
                    !doc.trim().is_empty(),
                    "{}: field {field} has no doc comment",
                    a.name
                );
            }
        }
        let td3 = get("td3").unwrap();
        assert_eq!(
            td3.help("noise_clip"),
            "Limit c of the smoothing noise: it is clipped to [-c, c]."
        );
        assert!(td3
            .help("ac_kwargs:hidden_sizes")
            .starts_with("Hidden layer sizes"));
        // The rest of a doc comment is not help; it stays in the full doc.
        let alpha = get("sac").unwrap().doc("alpha");
        assert!(alpha.lines().count() > 1 && alpha.contains("target_entropy = -act_dim"));
        assert_eq!(td3.help("no_such_key"), "");
    }
}
