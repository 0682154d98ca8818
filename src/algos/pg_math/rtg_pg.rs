//! Reward-to-go policy gradient: an action can only change rewards that come after it, so weight
//! it by those alone.
//!
//! $$ \hat{g} = \frac{1}{|\mathcal{D}|} \sum_{\tau \in \mathcal{D}} \sum_{t=0}^{T}
//!    \nabla_\theta \log \pi_\theta(a_t|s_t) \sum_{t'=t}^{T} R(s_{t'}, a_{t'}, s_{t'+1}) $$
//!
//! The estimate has the same expectation as the simplest one (the dropped past rewards contribute
//! zero in expectation, by the EGLP lemma) but lower variance, so it learns faster.

use anyhow::Result;

use super::simple_pg::train;
use super::PgConfig;
use crate::algos::{EnvFn, RunOptions, RunSummary};

/// \hat{R}_t = sum_{t' >= t} r_{t'}: the rewards still to come after step t (undiscounted).
pub fn reward_to_go(rews: &[f32]) -> Vec<f32> {
    crate::algos::discount_cumsum(rews, 1.0)
}

/// Train a categorical policy with the reward-to-go policy gradient.
pub fn rtg_pg(env_fn: &EnvFn, cfg: &PgConfig, mut opts: RunOptions) -> Result<RunSummary> {
    train(env_fn, cfg, &mut opts, "rtg_pg", reward_to_go)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reward_to_go_sums_the_future() {
        assert_eq!(reward_to_go(&[1.0, 2.0, 3.0]), vec![6.0, 5.0, 3.0]);
    }
}
