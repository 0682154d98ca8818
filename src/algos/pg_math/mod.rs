//! The policy-gradient programs of Part 3 ("Intro to policy optimization"): the simplest policy
//! gradient, where every action is weighted by its whole episode's return, and the reward-to-go
//! version, where each action is weighted only by the rewards that came after it.

pub mod rtg_pg;
pub mod simple_pg;

use serde::{Deserialize, Serialize};

use crate::algos::AcKwargs;
use crate::nn::Activation;

/// The settings both programs take.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PgConfig {
    /// Sizes and activation of the policy network.
    pub ac_kwargs: AcKwargs,
    /// Seed of every random generator (several seeds: one run each).
    pub seed: u64,
    /// Policy learning rate (Adam).
    pub lr: f64,
    /// Number of epochs (one policy gradient step each).
    pub epochs: usize,
    /// Environment steps per epoch (one policy gradient step on them).
    ///
    /// The last episode runs to its end, so a batch may be longer.
    pub batch_size: usize,
}

impl Default for PgConfig {
    fn default() -> Self {
        PgConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![32],
                activation: Activation::Tanh,
            },
            seed: 0,
            lr: 1e-2,
            epochs: 50,
            batch_size: 5000,
        }
    }
}
