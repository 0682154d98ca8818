//! Grader of exercise 3.1: the simplest policy gradient's loss (Part 3).
//!
//! The learner writes
//!
//! - `batch_weights(rews, dones, weighting)`: the weight of every action of a buffer of
//!   episodes, either its episode's whole return R(tau) or its (undiscounted) reward-to-go;
//! - `compute_loss(pi, obs, act, weights)`: the "loss" -mean_t log pi(a_t|s_t) w_t whose
//!   gradient is minus the policy-gradient estimate.
//!
//! Grading has three stages:
//!
//! 1. `batch_weights` against references computed here in f64 on buffers of several episodes
//!    (the ones of exercise 0.1), in both weightings.
//! 2. `compute_loss` on fixed policies (categorical with 2 and 3 actions, a diagonal Gaussian)
//!    and batches of several sizes: its value and its gradient with respect to the policy's
//!    parameters must match the project's own loss
//!    ([`crate::algos::pg_math::simple_pg::compute_loss`]), and in one batch the weights are
//!    reward-to-go minus a learned baseline V(s), still attached to the baseline network: no
//!    gradient may reach that network.
//! 3. (not with `quick`) Training a categorical policy on CartPole-v1 with the learner's two
//!    functions in Part 3's training loop (reward-to-go weights, [`EPOCHS`] epochs of
//!    [`BATCH_SIZE`] steps, hidden [32], Adam at 1e-2): the mean `AverageEpRet` of the last 5
//!    epochs must be above [`BAR`] (a random policy scores about 22).
//!
//! On a mismatch the grader evaluates the common mistakes and names the one the output agrees
//! with.

use std::time::Instant;

use candle_core::{Device, Tensor};
use rand::Rng;

use super::events::{Event, Outcome, Reporter};
use super::report::{self, format_num, shape_str, Request};
use crate::algos::pg_math::simple_pg;
use crate::nn::{self, Activation, Actor, Adam, MlpCategoricalActor, MlpCritic, MlpGaussianActor};

pub const TITLE: &str = "The simplest policy gradient's loss";

/// The learning stage's settings.
pub const EPOCHS: usize = 50;
pub const BATCH_SIZE: usize = 5000;
pub const LR: f64 = 1e-2;
pub const HIDDEN: [usize; 1] = [32];
/// The bar on the mean AverageEpRet of the last 5 epochs.
pub const BAR: f64 = 150.0;
pub const ENV: &str = "CartPole-v1";

/// Which weight every action gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Weighting {
    /// R(tau): the whole episode's (undiscounted) return, the same for every step of it.
    EpisodeReturn,
    /// The rewards from step t to the end of its episode (undiscounted).
    RewardToGo,
}

impl std::fmt::Display for Weighting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Weighting::EpisodeReturn => "Weighting::EpisodeReturn",
            Weighting::RewardToGo => "Weighting::RewardToGo",
        })
    }
}

/// The exercise binary's `main`: grade the two functions and exit.
pub fn serve<W, L>(batch_weights: W, compute_loss: L) -> !
where
    W: Fn(&[f32], &[bool], Weighting) -> Vec<f32>,
    L: Fn(&dyn Actor, &Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    report::serve("3.1", |req, r| grade(&batch_weights, &compute_loss, req, r))
}

// ---------------------------------------------------------------------------------------------
// Stage 1: the weights
// ---------------------------------------------------------------------------------------------

/// The mistakes of `batch_weights`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightMistake {
    /// R(tau) given where reward-to-go was asked.
    EpisodeReturnForRewardToGo,
    /// Reward-to-go given where R(tau) was asked.
    RewardToGoForEpisodeReturn,
    /// R(tau) of the whole buffer, not of each episode.
    BufferTotal,
    /// Reward-to-go running across episode boundaries.
    RewardToGoAcrossEpisodes,
    /// The rewards so far (a prefix sum) instead of those still to come.
    RewardSoFar,
    /// Reward-to-go that leaves out the current reward.
    RewardToGoWithoutCurrent,
    /// Discounted with gamma = 0.99 (Part 3's weights are undiscounted).
    DiscountedReturn,
    DiscountedRewardToGo,
}

impl WeightMistake {
    pub fn message(self) -> &'static str {
        match self {
            WeightMistake::EpisodeReturnForRewardToGo => "with Weighting::RewardToGo every step got its whole episode's return R(tau). Reward-to-go counts only the rewards from step t to the end of its episode: an action cannot change the rewards that came before it.",
            WeightMistake::RewardToGoForEpisodeReturn => "with Weighting::EpisodeReturn the weights are rewards-to-go. The simplest policy gradient weights every action of an episode by the same number, the episode's whole return R(tau).",
            WeightMistake::BufferTotal => "every step got the sum of the WHOLE buffer's rewards. R(tau) is the return of the step's own episode: sum each episode separately (an episode ends at every t with dones[t] true).",
            WeightMistake::RewardToGoAcrossEpisodes => "the reward-to-go runs across episode boundaries: the last steps of an episode also count the next episode's rewards. Start from 0 again at every step with dones[t] true.",
            WeightMistake::RewardSoFar => "the weights are the rewards collected SO FAR (summed from the episode's start up to t). Reward-to-go looks ahead: the sum of r_t, r_{t+1}, ... to the episode's end.",
            WeightMistake::RewardToGoWithoutCurrent => "the reward-to-go leaves out the current reward: the weight of step t is r_t + r_{t+1} + ... + r_T, starting at t itself.",
            WeightMistake::DiscountedReturn => "the episode returns are discounted (by gamma = 0.99). Part 3's R(tau) is the plain, undiscounted sum of the episode's rewards.",
            WeightMistake::DiscountedRewardToGo => "the rewards-to-go are discounted (by gamma = 0.99). Part 3's reward-to-go is the plain, undiscounted sum of the rewards still to come.",
        }
    }
}

fn segments(dones: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = 0;
    for (t, &d) in dones.iter().enumerate() {
        if d || t + 1 == dones.len() {
            out.push((start, t + 1));
            start = t + 1;
        }
    }
    out
}

/// The weights, in f64, as `w` says for one episode (`x` its rewards).
fn per_episode(rews: &[f32], dones: &[bool], w: impl Fn(&[f64]) -> Vec<f64>) -> Vec<f64> {
    let x: Vec<f64> = rews.iter().map(|&v| v as f64).collect();
    segments(dones)
        .into_iter()
        .flat_map(|(s, e)| w(&x[s..e]))
        .collect()
}

fn suffix(x: &[f64], g: f64) -> Vec<f64> {
    super::ex0_1::reference_cumsum(x, g)
}

/// The reference weights.
pub fn reference_weights(rews: &[f32], dones: &[bool], weighting: Weighting) -> Vec<f64> {
    match weighting {
        Weighting::EpisodeReturn => per_episode(rews, dones, |x| vec![x.iter().sum(); x.len()]),
        Weighting::RewardToGo => per_episode(rews, dones, |x| suffix(x, 1.0)),
    }
}

/// What each mistake gives for this weighting.
pub fn weight_mistakes(
    rews: &[f32],
    dones: &[bool],
    weighting: Weighting,
) -> Vec<(WeightMistake, Vec<f64>)> {
    let all: Vec<f64> = rews.iter().map(|&v| v as f64).collect();
    let ep_ret = |g: f64| {
        per_episode(rews, dones, move |x| {
            vec![suffix(x, g).first().copied().unwrap_or(0.0); x.len()]
        })
    };
    match weighting {
        Weighting::EpisodeReturn => vec![
            (
                WeightMistake::RewardToGoForEpisodeReturn,
                reference_weights(rews, dones, Weighting::RewardToGo),
            ),
            (
                WeightMistake::BufferTotal,
                vec![all.iter().sum(); all.len()],
            ),
            (WeightMistake::DiscountedReturn, ep_ret(0.99)),
        ],
        Weighting::RewardToGo => vec![
            (
                WeightMistake::EpisodeReturnForRewardToGo,
                reference_weights(rews, dones, Weighting::EpisodeReturn),
            ),
            (WeightMistake::RewardToGoAcrossEpisodes, suffix(&all, 1.0)),
            (
                WeightMistake::RewardSoFar,
                per_episode(rews, dones, |x| {
                    let mut acc = 0.0;
                    x.iter()
                        .map(|v| {
                            acc += v;
                            acc
                        })
                        .collect()
                }),
            ),
            (
                WeightMistake::RewardToGoWithoutCurrent,
                per_episode(rews, dones, |x| {
                    let y = suffix(x, 1.0);
                    (0..x.len())
                        .map(|t| y.get(t + 1).copied().unwrap_or(0.0))
                        .collect()
                }),
            ),
            (
                WeightMistake::DiscountedRewardToGo,
                per_episode(rews, dones, |x| suffix(x, 0.99)),
            ),
        ],
    }
}

fn agrees(got: &[f64], want: &[f64], tol: f64) -> bool {
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|(g, w)| report::close(*g, *w, 0.0, tol))
}

/// One buffer in one weighting: `Err((summary, detail))` on a mismatch.
fn check_weights<W>(f: &W, rews: &[f32], dones: &[bool], weighting: Weighting) -> Result<(), String>
where
    W: Fn(&[f32], &[bool], Weighting) -> Vec<f32>,
{
    let got =
        report::guard(|| f(rews, dones, weighting)).map_err(|m| format!("batch_weights {m}"))?;
    let want = reference_weights(rews, dones, weighting);
    if got.len() != want.len() {
        return Err(format!(
            "batch_weights returned {} weights for {} steps: one weight per step, in the buffer's order.",
            got.len(),
            want.len()
        ));
    }
    let got: Vec<f64> = got.iter().map(|&v| v as f64).collect();
    let tol = 1e-5 + 1e-5 * rews.iter().map(|v| v.abs() as f64).sum::<f64>();
    let bad: Vec<usize> = (0..got.len())
        .filter(|&t| !report::close(got[t], want[t], 0.0, tol))
        .collect();
    let Some(&t0) = bad.first() else {
        return Ok(());
    };
    if got.iter().all(|v| *v == 0.0) {
        return Err(format!("Every weight is 0 with {weighting}: is batch_weights still the stub? Replace the placeholder under YOUR CODE HERE."));
    }
    if let Some((m, _)) = weight_mistakes(rews, dones, weighting)
        .into_iter()
        .find(|(_, v)| agrees(&got, v, tol.max(1e-4)))
    {
        return Err(format!("Looks like {}", m.message()));
    }
    Err(format!(
        "With {weighting}, {} of {} weights differ; at t = {t0}: expected {}, got {}",
        bad.len(),
        got.len(),
        format_num(want[t0]),
        format_num(got[t0])
    ))
}

// ---------------------------------------------------------------------------------------------
// Stage 2: the loss
// ---------------------------------------------------------------------------------------------

/// The mistakes of `compute_loss`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossMistake {
    /// +mean(log pi * w): gradient ascent direction given to a minimiser.
    MissingMinus,
    /// The gradient reaches the weights.
    WeightsNotDetached,
    /// -sum instead of -mean.
    SumInsteadOfMean,
    /// log pi of the greedy action (argmax or the mean), not of the action taken.
    GreedyAction,
    /// The log-probabilities of all actions summed, whatever was taken.
    AllActions,
    /// pi(a|s) instead of log pi(a|s).
    ProbabilityNotLog,
    /// mean(log pi) * mean(w).
    ProductOfMeans,
}

impl LossMistake {
    pub fn message(self) -> &'static str {
        match self {
            LossMistake::MissingMinus => "the minus sign is missing: the optimiser MINIMISES the loss, so the loss must be -mean(log pi(a|s) * w) for a descent step on it to be an ascent step on the expected return.",
            LossMistake::WeightsNotDetached => "a gradient reaches the weights: here they are reward-to-go minus a learned baseline V(s), and your loss sends a gradient into the baseline's network. The weights are constants of this loss: use `weights.detach()`.",
            LossMistake::SumInsteadOfMean => "the loss sums over the batch instead of averaging: the policy gradient estimate is a MEAN over the collected steps (use `mean_all`), otherwise its size grows with the batch.",
            LossMistake::GreedyAction => "the log-probability is of the greedy action (argmax of the logits, or the mean), not of the action that was taken: use `pi.distribution(obs)?.log_prob(act)?` with the batch's `act`.",
            LossMistake::AllActions => "the log-probabilities of ALL actions are summed for every step, whatever action was taken. Only the action actually taken counts: `log_prob(act)` picks its entry.",
            LossMistake::ProbabilityNotLog => "the loss uses the probability pi(a|s) where the log-probability log pi(a|s) belongs: the gradient of log pi is what the derivation gives (grad pi / pi).",
            LossMistake::ProductOfMeans => "the loss is mean(log pi) * mean(w): the product must be taken step by step first (log pi(a_t|s_t) * w_t), then averaged.",
        }
    }
}

const LOSS_MISTAKES: &[LossMistake] = &[
    LossMistake::MissingMinus,
    LossMistake::SumInsteadOfMean,
    LossMistake::GreedyAction,
    LossMistake::AllActions,
    LossMistake::ProbabilityNotLog,
    LossMistake::ProductOfMeans,
];

/// A policy and a batch for the loss.
pub struct LossCase {
    pub name: String,
    pub pi: Box<dyn Actor>,
    pub obs: Tensor,
    pub act: Tensor,
    /// The weights as handed to the learner (attached to `baseline`'s graph when it is set).
    pub weights: Tensor,
    pub baseline: Option<MlpCritic>,
    pub discrete: bool,
}

/// The policies and batches of stage 2.
pub fn loss_cases(seed: u64) -> candle_core::Result<Vec<LossCase>> {
    let mut rng = nn::seeded_rng(seed.wrapping_add(3131));
    let dev = &Device::Cpu;
    let mut out = Vec::new();
    // (obs_dim, n_acts or act_dim, discrete, batch, weighting, baseline)
    let specs = [
        (
            4usize,
            2usize,
            true,
            6usize,
            Weighting::EpisodeReturn,
            false,
        ),
        (4, 3, true, 40, Weighting::RewardToGo, false),
        (3, 2, false, 25, Weighting::RewardToGo, false),
        (6, 2, true, 300, Weighting::EpisodeReturn, false),
        (4, 2, true, 50, Weighting::RewardToGo, true),
    ];
    for (obs_dim, k, discrete, n, weighting, baseline) in specs {
        let pi: Box<dyn Actor> = if discrete {
            Box::new(MlpCategoricalActor::new(
                obs_dim,
                k,
                &[16],
                Activation::Tanh,
                &mut rng,
            )?)
        } else {
            Box::new(MlpGaussianActor::new(
                obs_dim,
                k,
                &[16],
                Activation::Tanh,
                &mut rng,
            )?)
        };
        let o: Vec<f32> = (0..n * obs_dim)
            .map(|_| rng.random_range(-2.0f32..2.0))
            .collect();
        let obs = Tensor::from_vec(o, (n, obs_dim), dev)?;
        let act = pi.distribution(&obs)?.sample(&mut rng)?;
        // Episodes of random lengths with rewards in [0, 2].
        let mut dones = Vec::with_capacity(n);
        while dones.len() < n {
            let l = rng.random_range(1..=12).min(n - dones.len());
            dones.extend((0..l).map(|i| i + 1 == l));
        }
        let rews: Vec<f32> = (0..n)
            .map(|_| (rng.random_range(0.0f32..2.0) * 10.0).round() / 10.0)
            .collect();
        let w: Vec<f32> = reference_weights(&rews, &dones, weighting)
            .iter()
            .map(|&v| v as f32)
            .collect();
        let w = Tensor::from_vec(w, n, dev)?;
        let (weights, critic) = if baseline {
            let v = MlpCritic::new(obs_dim, &[8], Activation::Tanh, &mut rng)?;
            ((&w - v.forward(&obs)?)?, Some(v))
        } else {
            (w, None)
        };
        let kind = if discrete {
            format!("categorical policy over {k} actions")
        } else {
            format!("Gaussian policy with {k} action dimensions")
        };
        let wname = match (weighting, baseline) {
            (_, true) => "reward-to-go minus a learned baseline V(s)",
            (Weighting::EpisodeReturn, _) => "R(tau)",
            (Weighting::RewardToGo, _) => "reward-to-go",
        };
        out.push(LossCase {
            name: format!("{kind}, batch {n}, weights {wname}"),
            pi,
            obs,
            act,
            weights,
            baseline: critic,
            discrete,
        });
    }
    Ok(out)
}

/// The loss as a mistake computes it (`None`: the reference, the project's own loss).
fn loss_variant(case: &LossCase, m: Option<LossMistake>) -> candle_core::Result<Tensor> {
    let w = case.weights.detach();
    let Some(m) = m else {
        return simple_pg::compute_loss(case.pi.as_ref(), &case.obs, &case.act, &w)
            .map_err(|e| candle_core::Error::Msg(e.to_string()));
    };
    let dist = case.pi.distribution(&case.obs)?;
    let logp = dist.log_prob(&case.act)?;
    match m {
        LossMistake::MissingMinus => (&logp * &w)?.mean_all(),
        LossMistake::WeightsNotDetached => (&logp * &case.weights)?.mean_all()?.neg(),
        LossMistake::SumInsteadOfMean => (&logp * &w)?.sum_all()?.neg(),
        LossMistake::GreedyAction => (dist.log_prob(&dist.mode()?)? * &w)?.mean_all()?.neg(),
        LossMistake::AllActions => (all_logps(case)? * &w)?.mean_all()?.neg(),
        LossMistake::ProbabilityNotLog => (logp.exp()? * &w)?.mean_all()?.neg(),
        LossMistake::ProductOfMeans => (logp.mean_all()? * w.mean_all()?)?.neg(),
    }
}

/// sum_a log pi(a|s) per row, with gradients (categorical policies).
fn all_logps(case: &LossCase) -> candle_core::Result<Tensor> {
    let n = case.obs.dim(0)?;
    let k = {
        let d = case.pi.distribution(&case.obs.narrow(0, 0, 1)?)?;
        match d.params() {
            Some(nn::DistParams::Categorical { logp_all }) => logp_all.dim(1)?,
            _ => candle_core::bail!("not categorical"),
        }
    };
    let dist = case.pi.distribution(&case.obs)?;
    let mut total = Tensor::zeros(n, candle_core::DType::F32, &Device::Cpu)?;
    for a in 0..k {
        let act = Tensor::full(a as f32, n, &Device::Cpu)?;
        total = (total + dist.log_prob(&act)?)?;
    }
    Ok(total)
}

fn flat_grad(loss: &Tensor, params: &nn::ParamSet) -> candle_core::Result<Vec<f32>> {
    params.flat_grad(&loss.backward()?)
}

fn scalar(t: &Tensor) -> Result<f64, String> {
    report::values(t).map_err(|e| e.to_string()).and_then(|v| {
        v.first()
            .copied()
            .ok_or_else(|| "an empty tensor".to_string())
    })
}

fn grads_close(got: &[f32], want: &[f32]) -> bool {
    let scale = want.iter().fold(0f32, |m, g| m.max(g.abs())) as f64;
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|(a, b)| (*a as f64 - *b as f64).abs() <= 1e-6 + 1e-3 * scale)
}

/// Check the learner's loss on one case.
fn check_loss<L>(f: &L, case: &LossCase) -> Result<(), String>
where
    L: Fn(&dyn Actor, &Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    let loss = report::call(|| f(case.pi.as_ref(), &case.obs, &case.act, &case.weights))
        .map_err(|m| format!("compute_loss {m}"))?;
    if !loss.dims().is_empty() {
        let n = case.obs.dim(0).unwrap_or(0);
        let why = if loss.dims() == [n] {
            " It has one number per step: average them with `mean_all()` (that is the estimate's 1/|D| sum)."
        } else {
            " Average the per-step products log pi(a|s) * w with `mean_all()`."
        };
        return Err(format!(
            "the loss has shape {}, expected a single number (shape []).{why}",
            shape_str(loss.dims())
        ));
    }
    let got = scalar(&loss)?;
    let params = case.pi.params();
    let want_t = loss_variant(case, None).map_err(|e| e.to_string())?;
    let want = scalar(&want_t)?;
    let want_g = flat_grad(&want_t, params).map_err(|e| e.to_string())?;
    let grads = report::call(|| loss.backward())
        .map_err(|m| format!("the backward pass through your loss {m}"))?;
    let reaches = params
        .vars()
        .iter()
        .any(|v| grads.get(v.as_tensor()).is_some());
    let got_g = params.flat_grad(&grads).map_err(|e| e.to_string())?;
    let value_ok = report::close(got, want, 1e-4, 1e-6);
    let grad_ok = grads_close(&got_g, &want_g);
    if !(value_ok && grad_ok) {
        if got == 0.0 && want != 0.0 && !reaches {
            return Err(format!("the loss is 0 (the reference is {}) and no gradient reaches the policy: is compute_loss still the stub? Replace the placeholder under YOUR CODE HERE.", format_num(want)));
        }
        for &m in LOSS_MISTAKES {
            let Ok(t) = loss_variant(case, Some(m)) else {
                continue;
            };
            let (Ok(v), Ok(g)) = (scalar(&t), flat_grad(&t, params)) else {
                continue;
            };
            if report::close(got, v, 1e-4, 1e-6) && grads_close(&got_g, &g) {
                return Err(format!(
                    "the loss is {}, the reference {}. Looks like {}",
                    format_num(got),
                    format_num(want),
                    m.message()
                ));
            }
        }
        if value_ok && !reaches {
            return Err("the loss has the right value but no gradient reaches the policy's parameters: compute it from `pi.distribution(obs)?.log_prob(act)?` with tensor operations all the way (going through a Vec or `to_scalar` cuts the gradient).".into());
        }
        if value_ok {
            return Err("the loss has the right value but its gradient differs from the reference: the value matches only by accident, or part of it is detached. Compute it as -mean(log pi(a|s) * w).".into());
        }
        return Err(format!(
            "the loss is {}, the reference {} (-mean(log pi(a|s) * w)).",
            format_num(got),
            format_num(want)
        ));
    }
    if let Some(v) = &case.baseline {
        let leaks = v.params.vars().iter().any(|var| {
            grads
                .get(var.as_tensor())
                .and_then(|g| report::values(g).ok())
                .is_some_and(|g| g.iter().any(|x| *x != 0.0))
        });
        if leaks {
            return Err(format!(
                "Looks like {}",
                LossMistake::WeightsNotDetached.message()
            ));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Stage 3: learning on CartPole-v1
// ---------------------------------------------------------------------------------------------

/// The columns of the live epoch table.
const COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "MaxEpRet",
    "EpLen",
    "LossPi",
    "Time",
];

/// Part 3's training loop with the learner's weights and loss: collect whole episodes until
/// `BATCH_SIZE` steps, one gradient step on the loss, repeat. Returns AverageEpRet per epoch.
fn learn<W, L>(
    batch_weights: &W,
    compute_loss: &L,
    req: &Request,
    r: &Reporter,
) -> Result<Vec<f64>, String>
where
    W: Fn(&[f32], &[bool], Weighting) -> Vec<f32>,
    L: Fn(&dyn Actor, &Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    let env_name = req.env.clone().unwrap_or_else(|| ENV.to_string());
    let mut env = crate::env::make(&env_name)
        .map_err(|e| format!("cannot make the environment {env_name}: {e}"))?;
    let crate::env::Space::Discrete(n_acts) = env.action_space().clone() else {
        return Err(format!(
            "{env_name} has continuous actions; the check trains a categorical policy, so pick an environment with discrete actions (CartPole-v1, Acrobot-v1)"
        ));
    };
    let obs_dim = nn::obs_dim(env.observation_space())?;
    nn::single_threaded();
    let mut rng = nn::seeded_rng(req.seed);
    let e = |e: candle_core::Error| report::first_line(&e.to_string()).to_string();
    let pi = MlpCategoricalActor::new(obs_dim, n_acts, &HIDDEN, Activation::Tanh, &mut rng)
        .map_err(e)?;
    let mut opt = Adam::new(pi.params(), LR);
    let run = "simplest policy gradient with your loss".to_string();
    r.emit(Event::RunStart {
        run: run.clone(),
        env: env_name.clone(),
        epochs: EPOCHS,
        columns: COLUMNS.iter().map(|s| s.to_string()).collect(),
    });
    let start = Instant::now();
    let mut obs = env.reset(Some(req.seed)).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for epoch in 0..EPOCHS {
        let (mut b_obs, mut b_act, mut b_rew, mut b_done) = (vec![], vec![], vec![], vec![]);
        let (mut ep_ret, mut ep_len, mut rets, mut lens) = (0.0, 0usize, vec![], vec![]);
        loop {
            b_obs.extend_from_slice(&obs);
            let (a, _) = pi.sample_one(&obs, &mut rng).map_err(e)?;
            let step = env
                .step(&crate::algos::to_action(env.action_space(), &a))
                .map_err(|e| e.to_string())?;
            b_act.push(a[0]);
            b_rew.push(step.reward as f32);
            ep_ret += step.reward;
            ep_len += 1;
            obs = step.obs;
            let done = step.terminated || step.truncated;
            b_done.push(done);
            if done {
                rets.push(ep_ret);
                lens.push(ep_len as f64);
                (ep_ret, ep_len) = (0.0, 0);
                obs = env.reset(None).map_err(|e| e.to_string())?;
                if b_act.len() >= BATCH_SIZE {
                    break;
                }
            }
        }
        let n = b_act.len();
        let w = report::guard(|| batch_weights(&b_rew, &b_done, Weighting::RewardToGo))
            .map_err(|m| format!("batch_weights {m}"))?;
        if w.len() != n {
            return Err(format!(
                "batch_weights returned {} weights for {n} steps",
                w.len()
            ));
        }
        let dev = &Device::Cpu;
        let obs_t = Tensor::from_vec(b_obs, (n, obs_dim), dev).map_err(e)?;
        let act_t = Tensor::from_vec(b_act, n, dev).map_err(e)?;
        let w_t = Tensor::from_vec(w, n, dev).map_err(e)?;
        let loss = report::call(|| compute_loss(&pi, &obs_t, &act_t, &w_t))
            .map_err(|m| format!("compute_loss {m}"))?;
        let grad = report::call(|| pi.params().flat_grad(&loss.backward()?))
            .map_err(|m| format!("the backward pass through your loss {m}"))?;
        opt.step(pi.params(), &grad).map_err(e)?;
        let mean = rets.iter().sum::<f64>() / rets.len() as f64;
        let max = rets.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mean_len = lens.iter().sum::<f64>() / lens.len() as f64;
        let loss_v = scalar(&loss).unwrap_or(f64::NAN);
        let row = vec![
            ("Epoch".to_string(), epoch as f64),
            ("AverageEpRet".to_string(), mean),
            ("MaxEpRet".to_string(), max),
            ("EpLen".to_string(), mean_len),
            ("LossPi".to_string(), loss_v),
            ("Time".to_string(), start.elapsed().as_secs_f64()),
        ];
        r.emit(Event::Epoch {
            run: run.clone(),
            row: report::row_of(&row),
        });
        out.push(mean);
    }
    Ok(out)
}

/// The pass rule of the learning stage.
pub fn judge(returns: &[f64], r: &Reporter) -> Outcome {
    let tail = &returns[returns.len().saturating_sub(5)..];
    if tail.is_empty() {
        return Outcome::fail("the run logged no epochs");
    }
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    let first = returns[0];
    let detail = format!(
        "mean AverageEpRet of the last {} epochs {} (the first epoch: {})",
        tail.len(),
        format_num(mean),
        format_num(first)
    );
    let ok = mean > BAR;
    r.check("learning: last 5 epochs", ok, detail.clone());
    if ok {
        Outcome::pass(format!(
            "your loss trains a CartPole policy: {detail}, above the bar of {BAR}."
        ))
    } else if mean < first {
        Outcome::fail(format!("the policy got WORSE while training with your loss ({detail}): a descent step on it lowers the return, as if the sign were flipped."))
    } else {
        Outcome::fail(format!(
            "the policy did not learn well enough with your loss ({detail}; the bar is {BAR})."
        ))
    }
}

/// Grade the learner's two functions.
pub fn grade<W, L>(batch_weights: &W, compute_loss: &L, req: &Request, r: &Reporter) -> Outcome
where
    W: Fn(&[f32], &[bool], Weighting) -> Vec<f32>,
    L: Fn(&dyn Actor, &Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    r.section("batch_weights: R(tau) and reward-to-go over buffers of several episodes");
    let buffers = super::ex0_1::buffer_cases(req.seed);
    let mut failed = 0;
    let mut first = None;
    let mut total = 0;
    for weighting in [Weighting::EpisodeReturn, Weighting::RewardToGo] {
        for b in &buffers {
            total += 1;
            let name = format!(
                "{weighting}, {}",
                b.name(true).split(", gamma").next().unwrap_or("")
            );
            match check_weights(batch_weights, &b.x, &b.dones, weighting) {
                Ok(()) => {
                    r.pass(name, "");
                }
                Err(msg) => {
                    failed += 1;
                    r.fail(name, msg.clone());
                    first.get_or_insert(msg);
                }
            }
        }
    }
    if let Some(msg) = first {
        return Outcome::fail(format!(
            "batch_weights: {failed} of {total} buffers differ from the reference. {msg}"
        ));
    }

    r.section("compute_loss: value and gradient against the reference");
    let cases = match loss_cases(req.seed) {
        Ok(c) => c,
        Err(e) => return Outcome::fail(format!("could not make the test policies: {e}")),
    };
    let mut failed = 0;
    let mut first = None;
    for case in &cases {
        match check_loss(compute_loss, case) {
            Ok(()) => {
                r.pass(&case.name, "value and gradient match");
            }
            Err(msg) => {
                failed += 1;
                r.fail(&case.name, msg.clone());
                first.get_or_insert(msg);
            }
        }
    }
    if let Some(msg) = first {
        return Outcome::fail(format!(
            "compute_loss: {failed} of {} batches differ from the reference. {msg}",
            cases.len()
        ));
    }
    if req.quick {
        return Outcome::pass("the quick checks pass (the learning run was skipped)");
    }

    let env = req.env.clone().unwrap_or_else(|| ENV.to_string());
    r.section(format!(
        "Training a policy on {env} with your functions: {EPOCHS} epochs of {BATCH_SIZE} steps, reward-to-go weights"
    ));
    r.info(format!(
        "passes when the mean AverageEpRet of the last 5 epochs is above {BAR} (a random policy scores about 22)"
    ));
    match learn(batch_weights, compute_loss, req, r) {
        Ok(rets) => judge(&rets, r),
        Err(msg) => Outcome::fail(format!("training stopped: {msg}")),
    }
}
