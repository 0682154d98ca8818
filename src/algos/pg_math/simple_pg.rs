//! The simplest policy gradient.
//!
//! $$ \hat{g} = \frac{1}{|\mathcal{D}|} \sum_{\tau \in \mathcal{D}} \sum_{t=0}^{T}
//!    \nabla_\theta \log \pi_\theta(a_t|s_t) R(\tau) $$
//!
//! The "loss" below, -mean(log pi(a|s) * R(tau)), is not a loss in the usual sense: its value says
//! nothing about how good the policy is. It is built so that its gradient is -g_hat for the data
//! just collected, and one step of gradient descent on it is one step of policy gradient ascent.

use std::time::Instant;

use anyhow::{bail, Result};
use candle_core::{Device, Tensor};

use super::PgConfig;
use crate::algos::{to_action, EnvFn, RunOptions, RunSummary};
use crate::env::Space;
use crate::nn::{self, Actor, Adam, MlpCategoricalActor};

/// The policy-gradient loss: -mean(log pi(a|s) * weight).
pub fn compute_loss(
    pi: &dyn Actor,
    obs: &Tensor,
    act: &Tensor,
    weights: &Tensor,
) -> Result<Tensor> {
    let logp = pi.distribution(obs)?.log_prob(act)?;
    Ok((logp * weights)?.mean_all()?.neg()?)
}

/// Train a categorical policy with the simplest policy gradient.
pub fn simple_pg(env_fn: &EnvFn, cfg: &PgConfig, mut opts: RunOptions) -> Result<RunSummary> {
    train(env_fn, cfg, &mut opts, "simple_pg", |ep_rews| {
        vec![ep_rews.iter().sum(); ep_rews.len()]
    })
}

/// The training loop shared by `simple_pg` and `rtg_pg`; `weights` turns one episode's rewards
/// into the weight of each of its actions.
pub(super) fn train(
    env_fn: &EnvFn,
    cfg: &PgConfig,
    opts: &mut RunOptions,
    name: &str,
    weights: fn(&[f32]) -> Vec<f32>,
) -> Result<RunSummary> {
    let mut logger = opts.logger()?;
    logger.save_config(&serde_json::to_value(cfg)?)?;
    nn::single_threaded();
    let mut rng = nn::seeded_rng(cfg.seed);

    // A discrete action space and a vector observation, as CartPole.
    let mut env = env_fn()?;
    let act_space = env.action_space().clone();
    let Space::Discrete(n_acts) = act_space else {
        bail!(
            "{name} needs a discrete action space (e.g. CartPole-v1), but {} has {act_space}",
            env.id()
        )
    };
    let obs_dim = crate::algos::check_obs_space(env.observation_space(), name)?;

    // The policy network: logits = MLP(obs), a ~ Categorical(logits).
    let pi = MlpCategoricalActor::new(
        obs_dim,
        n_acts,
        &cfg.ac_kwargs.hidden_sizes,
        cfg.ac_kwargs.activation,
        &mut rng,
    )?;
    let mut optimizer = Adam::new(pi.params(), cfg.lr);

    let start = Instant::now();
    let mut total_steps = 0usize;
    let mut obs = env.reset(Some(cfg.seed))?;
    for epoch in 0..cfg.epochs {
        // One epoch: collect whole episodes with the current policy until batch_size steps.
        let (mut batch_obs, mut batch_acts, mut batch_weights) =
            (Vec::new(), Vec::new(), Vec::new());
        let mut ep_rews: Vec<f32> = Vec::new();
        loop {
            batch_obs.extend_from_slice(&obs);
            let o = Tensor::from_slice(&obs, (1, obs_dim), &Device::Cpu)?;
            let a = pi.distribution(&o)?.sample(&mut rng)?.to_vec1::<f32>()?[0];
            let step = env.step(&to_action(&act_space, &[a]))?;
            batch_acts.push(a);
            ep_rews.push(step.reward as f32);
            obs = step.obs;
            if step.terminated || step.truncated {
                logger.store("EpRet", &[ep_rews.iter().map(|&r| r as f64).sum()]);
                logger.store("EpLen", &[ep_rews.len() as f64]);
                batch_weights.extend(weights(&ep_rews));
                ep_rews.clear();
                obs = env.reset(None)?;
                if batch_acts.len() > cfg.batch_size {
                    break;
                }
            }
        }

        // One step of policy gradient.
        let n = batch_acts.len();
        let obs_t = Tensor::from_vec(batch_obs, (n, obs_dim), &Device::Cpu)?;
        let act_t = Tensor::from_vec(batch_acts, n, &Device::Cpu)?;
        let w_t = Tensor::from_vec(batch_weights, n, &Device::Cpu)?;
        let loss = compute_loss(&pi, &obs_t, &act_t, &w_t)?;
        let grads = loss.backward()?;
        optimizer.step(pi.params(), &pi.params().flat_grad(&grads)?)?;

        total_steps += n;
        logger.log_value("Epoch", epoch as f64);
        logger.log_tabular("EpRet", true, false);
        logger.log_tabular("EpLen", false, true);
        logger.log_value("TotalEnvInteracts", total_steps as f64);
        logger.log_value("LossPi", loss.to_scalar::<f32>()? as f64);
        logger.log_value("Time", start.elapsed().as_secs_f64());
        logger.dump_tabular()?;
        if opts.stop_requested() {
            break;
        }
    }
    Ok(RunSummary {
        rows: logger.rows.clone(),
    })
}
