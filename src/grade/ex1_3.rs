//! Grader of exercise 1.3: TD3's computation graph.
//!
//! The learner writes `compute_loss_q` (target policy smoothing with clipped noise, clipping
//! the target action, the clipped double-Q backup with the done mask, and both mean-squared
//! errors) and `compute_loss_pi`. Grading has two stages:
//!
//! 1. On fixed networks and batches, with the target noise supplied by the grader, the
//!    learner's losses and their gradients must match the reference
//!    ([`crate::algos::td3::compute_loss_q`] and [`crate::algos::td3::compute_loss_pi`]).
//!    Each case exercises one part (no noise and no terminal states; terminal states; large
//!    noise; target actions at the limits; the policy loss), and on a mismatch the grader
//!    evaluates deliberately wrong variants of the reference to name the part that differs.
//! 2. A short learning run of the reference TD3 with the learner's two losses plugged in (see
//!    [`td3_with_losses`]): hidden sizes [128, 128], episodes capped at 150 steps, natively on
//!    Pendulum-v1 for 5 epochs of 2000 steps ([`PENDULUM`], bar: -250), or with
//!    `--env HalfCheetah-v5` Spinning Up's 10 epochs of 4000 steps ([`SPINNING_UP`], bar: 300).
//!    The score is the last epoch's `AverageTestEpRet`.

use std::cell::RefCell;

use anyhow::bail;
use candle_core::{Device, Tensor};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::events::{Event, Outcome, Reporter};
use super::report::{self, format_num, shape_str, Request};
use crate::algos::td3::{self, Batch, QInfo, Td3ActorCritic, Td3Config};
use crate::algos::{AcKwargs, EnvFn, Exec, RunOptions, RunSummary};
use crate::nn::{self, Activation, ParamSet};

pub const TITLE: &str = "The TD3 losses";

/// The learning run's network and episode cap (Spinning Up's for this exercise).
pub const HIDDEN: [usize; 2] = [128, 128];
pub const MAX_EP_LEN: usize = 150;
/// Spinning Up's length of the run: 10 epochs of 4000 steps (TD3's default), the first 10000
/// steps uniformly random. Used on HalfCheetah, which needs them (about a minute).
pub const EPOCHS: usize = 10;

/// How long the learning run is: epochs, steps per epoch, uniformly random steps first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule {
    pub epochs: usize,
    pub steps_per_epoch: usize,
    pub start_steps: usize,
}

/// Spinning Up's schedule (HalfCheetah, and any environment without a shorter one).
pub const SPINNING_UP: Schedule = Schedule {
    epochs: EPOCHS,
    steps_per_epoch: 4000,
    start_steps: 10000,
};

/// The native Pendulum-v1's schedule: 10000 steps, 3000 of them random, which keeps the check
/// under 30 s. Measured over seeds 0-7 (2026-12-17, reference losses): the last epoch's
/// AverageTestEpRet was between -158 and -122 (bar -250); the full 40000 steps give no better.
pub const PENDULUM: Schedule = Schedule {
    epochs: 5,
    steps_per_epoch: 2000,
    start_steps: 3000,
};

/// The schedule of the learning run on `env`.
pub fn schedule(env: &str) -> Schedule {
    match env.trim_start_matches("gym:") {
        "Pendulum-v1" => PENDULUM,
        _ => SPINNING_UP,
    }
}

/// The columns of the live epoch table.
const COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "AverageTestEpRet",
    "AverageQ1Vals",
    "LossPi",
    "LossQ",
    "Time",
];

/// The exercise binary's `main`: grade the learner's two losses and exit.
pub fn serve<FQ, FP>(loss_q: FQ, loss_pi: FP) -> !
where
    FQ: Fn(
            &Td3ActorCritic,
            &Td3ActorCritic,
            &Batch,
            &Tensor,
            &Td3Config,
        ) -> candle_core::Result<(Tensor, QInfo)>
        + Clone
        + 'static,
    FP: Fn(&Td3ActorCritic, &Batch) -> candle_core::Result<Tensor> + Clone + 'static,
{
    report::serve("1.3", |req, r| grade(&loss_q, &loss_pi, req, r))
}

/// The environment and the bar of the learning stage: `--env` (with a bar for the ones we
/// know), else the native Pendulum-v1 (a check of a few seconds; Spinning Up's HalfCheetah-v5
/// run takes about a minute and is one `--env HalfCheetah-v5` away).
pub fn env_and_bar(req: &Request) -> (String, Option<f64>) {
    let name = req.env.clone().unwrap_or_else(|| "Pendulum-v1".to_string());
    let bar = match name.trim_start_matches("gym:") {
        "HalfCheetah-v5" | "HalfCheetah-v4" => Some(300.0),
        "Pendulum-v1" => Some(-250.0),
        // Episodes are cut at 150 steps; the maximum is 150.
        "InvertedPendulum-v5" | "InvertedPendulum-v4" | "InvertedPendulum-rs-v0" => Some(149.0),
        _ => None,
    };
    (name, bar)
}

// ---------------------------------------------------------------------------------------------
// The reference, and its deliberately wrong variants
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Noise {
    Correct,
    Unscaled,
    Unclipped,
    ClipThenScale,
    Absent,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ActClip {
    Limit,
    Absent,
    One,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Reduce {
    Min,
    Q1,
    Q2,
    Max,
    Mean,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Done {
    Mask,
    Absent,
    Inverted,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sum {
    Both,
    Q1Only,
    Mean,
}

/// How the Q loss is computed; the default is the reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct QVariant {
    noise: Noise,
    act_clip: ActClip,
    reduce: Reduce,
    done: Done,
    gamma: bool,
    targ_pi: bool,
    targ_q: bool,
    sum: Sum,
    defaults: bool,
}

const REFERENCE: QVariant = QVariant {
    noise: Noise::Correct,
    act_clip: ActClip::Limit,
    reduce: Reduce::Min,
    done: Done::Mask,
    gamma: true,
    targ_pi: true,
    targ_q: true,
    sum: Sum::Both,
    defaults: false,
};

/// One wrong variant of the Q loss, with the part it gets wrong and what to do instead.
struct Mistake {
    variant: QVariant,
    part: &'static str,
    fix: &'static str,
}

fn q_mistakes() -> Vec<Mistake> {
    let v = |f: fn(&mut QVariant)| {
        let mut x = REFERENCE;
        f(&mut x);
        x
    };
    vec![
        Mistake { variant: v(|x| x.noise = Noise::Absent), part: "noise", fix: "no smoothing noise reaches the target action: add clip(target_noise * noise, -noise_clip, noise_clip) to pi_targ(s')" },
        Mistake { variant: v(|x| x.noise = Noise::Unscaled), part: "noise", fix: "the noise is not scaled: the grader hands in noise ~ N(0, 1), multiply it by cfg.target_noise before clipping" },
        Mistake { variant: v(|x| x.noise = Noise::Unclipped), part: "noise clipping", fix: "the noise is not clipped: clamp target_noise * noise to [-noise_clip, noise_clip]" },
        Mistake { variant: v(|x| x.noise = Noise::ClipThenScale), part: "noise clipping", fix: "the noise was clipped before it was scaled: scale by target_noise first, then clamp to [-noise_clip, noise_clip]" },
        Mistake { variant: v(|x| x.act_clip = ActClip::Absent), part: "action clipping", fix: "the noisy target action is not clipped: clamp pi_targ(s') + noise to [-act_limit, act_limit]" },
        Mistake { variant: v(|x| x.act_clip = ActClip::One), part: "action clipping", fix: "the target action is clipped to [-1, 1]; the limit is ac_targ.pi.act_limit" },
        Mistake { variant: v(|x| x.reduce = Reduce::Q1), part: "min of the two Qs", fix: "the backup uses Q1_targ only: take the elementwise minimum of Q1_targ and Q2_targ (`minimum`)" },
        Mistake { variant: v(|x| x.reduce = Reduce::Q2), part: "min of the two Qs", fix: "the backup uses Q2_targ only: take the elementwise minimum of Q1_targ and Q2_targ" },
        Mistake { variant: v(|x| x.reduce = Reduce::Max), part: "min of the two Qs", fix: "the backup takes the maximum of the two target Qs; clipped double-Q takes the minimum" },
        Mistake { variant: v(|x| x.reduce = Reduce::Mean), part: "min of the two Qs", fix: "the backup averages the two target Qs; clipped double-Q takes their minimum" },
        Mistake { variant: v(|x| x.done = Done::Absent), part: "done mask", fix: "terminal transitions still bootstrap: multiply the discounted target Q by (1 - d)" },
        Mistake { variant: v(|x| x.done = Done::Inverted), part: "done mask", fix: "the mask is inverted: multiply by (1 - d), which is 0 where s' is terminal" },
        Mistake { variant: v(|x| x.gamma = false), part: "gamma", fix: "the target Q is not discounted: y = r + gamma (1 - d) min Q_targ" },
        Mistake { variant: v(|x| x.defaults = true), part: "gamma and noise settings", fix: "the default hyperparameters are hard-coded: use cfg.gamma, cfg.target_noise and cfg.noise_clip" },
        Mistake { variant: v(|x| x.targ_pi = false), part: "target networks", fix: "the target action comes from the main policy: use ac_targ.pi" },
        Mistake { variant: v(|x| x.targ_q = false), part: "target networks", fix: "the backup uses the main Q-functions: use ac_targ.q1 and ac_targ.q2" },
        Mistake { variant: v(|x| x.sum = Sum::Q1Only), part: "both MSE losses", fix: "only Q1's loss is returned: loss_q = loss_q1 + loss_q2" },
        Mistake { variant: v(|x| x.sum = Sum::Mean), part: "both MSE losses", fix: "the two losses are averaged; TD3 adds them: loss_q = loss_q1 + loss_q2" },
    ]
}

/// The Q loss computed the way `v` says.
fn loss_q_variant(
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    noise: &Tensor,
    cfg: &Td3Config,
    v: &QVariant,
) -> candle_core::Result<Tensor> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);
    let (gamma, sigma, c) = if v.defaults {
        (0.99, 0.2, 0.5)
    } else {
        (cfg.gamma, cfg.target_noise, cfg.noise_clip)
    };
    let q1 = ac.q1.forward(o, a)?;
    let q2 = ac.q2.forward(o, a)?;
    let pi = if v.targ_pi { &ac_targ.pi } else { &ac.pi };
    let pi_targ = pi.forward(o2)?;
    let eps = match v.noise {
        Noise::Correct => (noise * sigma)?.clamp(-c, c)?,
        Noise::Unscaled => noise.clamp(-c, c)?,
        Noise::Unclipped => (noise * sigma)?,
        Noise::ClipThenScale => (noise.clamp(-c, c)? * sigma)?,
        Noise::Absent => noise.zeros_like()?,
    };
    let limit = ac_targ.pi.act_limit;
    let a2 = match v.act_clip {
        ActClip::Limit => (pi_targ + eps)?.clamp(-limit, limit)?,
        ActClip::Absent => (pi_targ + eps)?,
        ActClip::One => (pi_targ + eps)?.clamp(-1.0, 1.0)?,
    };
    let qnet = if v.targ_q { ac_targ } else { ac };
    let t1 = qnet.q1.forward(o2, &a2)?;
    let t2 = qnet.q2.forward(o2, &a2)?;
    let qt = match v.reduce {
        Reduce::Min => t1.minimum(&t2)?,
        Reduce::Q1 => t1,
        Reduce::Q2 => t2,
        Reduce::Max => t1.maximum(&t2)?,
        Reduce::Mean => ((t1 + t2)? * 0.5)?,
    };
    let mask = match v.done {
        Done::Mask => d.affine(-1.0, 1.0)?,
        Done::Absent => d.ones_like()?,
        Done::Inverted => d.clone(),
    };
    let g = if v.gamma { gamma } else { 1.0 };
    let backup = (r + (mask * g)?.mul(&qt)?)?.detach();
    let l1 = (&q1 - &backup)?.sqr()?.mean_all()?;
    let l2 = (&q2 - &backup)?.sqr()?.mean_all()?;
    match v.sum {
        Sum::Both => l1 + l2,
        Sum::Q1Only => Ok(l1),
        Sum::Mean => (l1 + l2)? * 0.5,
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum PiVariant {
    Reference,
    UsesQ2,
    MinOfQs,
    Ascent,
    TargetPolicy,
    StoredAction,
    Summed,
}

fn loss_pi_variant(
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    v: PiVariant,
) -> candle_core::Result<Tensor> {
    let o = &data.obs;
    let a = match v {
        PiVariant::TargetPolicy => ac_targ.pi.forward(o)?,
        PiVariant::StoredAction => data.act.clone(),
        _ => ac.pi.forward(o)?,
    };
    let q = match v {
        PiVariant::UsesQ2 => ac.q2.forward(o, &a)?,
        PiVariant::MinOfQs => ac.q1.forward(o, &a)?.minimum(&ac.q2.forward(o, &a)?)?,
        _ => ac.q1.forward(o, &a)?,
    };
    match v {
        PiVariant::Ascent => q.mean_all(),
        PiVariant::Summed => q.sum_all()?.neg(),
        _ => q.mean_all()?.neg(),
    }
}

fn pi_fix(v: PiVariant) -> &'static str {
    match v {
        PiVariant::Reference => "",
        PiVariant::UsesQ2 => "the policy loss uses Q2; TD3's policy loss uses Q1 (the second Q-function only serves the target)",
        PiVariant::MinOfQs => "the policy loss takes the minimum of the two Qs; TD3 uses Q1 alone here (the minimum is for the target)",
        PiVariant::Ascent => "the sign is flipped: minimise -mean Q1(s, pi(s)) so that gradient descent raises Q",
        PiVariant::TargetPolicy => "the policy loss evaluates the target policy; use the main policy ac.pi, which is the one being trained",
        PiVariant::StoredAction => "Q1 is evaluated at the stored action a; it must be at the policy's action pi(s), or no gradient reaches the policy",
        PiVariant::Summed => "the loss sums over the batch; take the mean",
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 1: fixed networks and batches
// ---------------------------------------------------------------------------------------------

const OBS_DIM: usize = 3;
const ACT_DIM: usize = 2;
const BATCH: usize = 48;
const ACT_LIMIT: f64 = 2.0;

/// The networks and the configuration of the fixed checks. The target networks have their own
/// random weights (in training they trail the main ones), so that using the wrong one shows.
pub struct Fixture {
    pub ac: Td3ActorCritic,
    pub ac_targ: Td3ActorCritic,
    pub cfg: Td3Config,
}

impl Fixture {
    pub fn new(seed: u64) -> candle_core::Result<Fixture> {
        let mut rng = nn::seeded_rng(seed.wrapping_add(1313));
        let kw = AcKwargs {
            hidden_sizes: vec![32, 32],
            activation: Activation::Relu,
        };
        let ac = Td3ActorCritic::new(OBS_DIM, ACT_DIM, ACT_LIMIT, &kw, &mut rng)?;
        let ac_targ = Td3ActorCritic::new(OBS_DIM, ACT_DIM, ACT_LIMIT, &kw, &mut rng)?;
        // The two target Qs close to each other, so that neither is above the other on every
        // sample: then the minimum differs from Q1, Q2, their maximum and their mean.
        let near: Vec<f32> = ac_targ
            .q1
            .params
            .flat()?
            .iter()
            .map(|w| {
                let z: f32 = StandardNormal.sample(&mut rng);
                w + 0.05 * z
            })
            .collect();
        ac_targ.q2.params.set_flat(&near)?;
        // Not the defaults, so that hard-coded values show.
        let cfg = Td3Config {
            gamma: 0.9,
            target_noise: 0.3,
            noise_clip: 0.4,
            ..Default::default()
        };
        Ok(Fixture { ac, ac_targ, cfg })
    }
}

/// One fixed check of the Q loss: a batch, the noise, and what it tests.
pub struct QCase {
    pub name: &'static str,
    pub part: &'static str,
    pub batch: Batch,
    pub noise: Tensor,
}

/// Observation scale, noise scale and fraction of terminal states of each case.
pub fn q_cases(seed: u64) -> candle_core::Result<Vec<QCase>> {
    let mut rng = nn::seeded_rng(seed.wrapping_add(77));
    let mut make = |name,
                    part,
                    obs2_scale: f32,
                    noise_scale: f32,
                    done_frac: f64|
     -> candle_core::Result<QCase> {
        let n = BATCH;
        let normal = |rng: &mut nn::SeededRng, k: usize, s: f32| -> Vec<f32> {
            (0..k)
                .map(|_| {
                    let z: f32 = StandardNormal.sample(&mut *rng);
                    s * z
                })
                .collect()
        };
        let obs = normal(&mut rng, n * OBS_DIM, 1.0);
        let act: Vec<f32> = (0..n * ACT_DIM)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect();
        let rew = normal(&mut rng, n, 1.0);
        let obs2 = normal(&mut rng, n * OBS_DIM, obs2_scale);
        let done: Vec<f32> = (0..n)
            .map(|_| if rng.random_bool(done_frac) { 1.0 } else { 0.0 })
            .collect();
        // Uniform in [-6, 6]: well past the clip limit after scaling.
        let noise: Vec<f32> = (0..n * ACT_DIM)
            .map(|_| noise_scale * rng.random_range(-6.0f32..6.0))
            .collect();
        let batch = Batch::from_slices(&obs, &act, &rew, &obs2, &done)
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        Ok(QCase {
            name,
            part,
            batch,
            noise: Tensor::from_vec(noise, (n, ACT_DIM), &Device::Cpu)?,
        })
    };
    Ok(vec![
        make("Q loss, no noise and no terminal states", "the clipped double-Q backup (gamma, min of the two target Qs, target networks) and the two MSE losses", 1.0, 0.0, 0.0)?,
        make("Q loss with terminal states", "the done mask", 1.0, 0.0, 0.4)?,
        make("Q loss with target noise", "target policy smoothing: scaling and clipping the noise", 1.0, 1.0, 0.3)?,
        make("Q loss with target actions at the limits", "clipping the noisy target action to the action limits", 10.0, 1.0, 0.3)?,
    ])
}

fn flat_grad(loss: &Tensor, params: &ParamSet) -> candle_core::Result<Vec<f32>> {
    params.flat_grad(&loss.backward()?)
}

/// `Err(message)` when the gradients differ.
fn compare_grads(got: &[f32], want: &[f32]) -> Result<(), String> {
    let scale = want.iter().fold(0f32, |m, g| m.max(g.abs())) as f64;
    let worst = got
        .iter()
        .zip(want)
        .map(|(a, b)| (*a as f64 - *b as f64).abs())
        .fold(0.0, f64::max);
    if got.len() != want.len() || worst > 1e-5 + 2e-3 * scale {
        return Err(format!(
            "the largest gradient entry differs by {} (largest reference entry {})",
            format_num(worst),
            format_num(scale)
        ));
    }
    Ok(())
}

fn scalar(t: &Tensor) -> Result<f64, String> {
    report::values(t).map_err(|e| e.to_string()).and_then(|v| {
        v.first()
            .copied()
            .ok_or_else(|| "an empty tensor".to_string())
    })
}

/// Check the learner's Q loss on one case. `Err` is the message.
fn check_q_case<FQ>(loss_q: &FQ, fx: &Fixture, case: &QCase) -> Result<(), String>
where
    FQ: Fn(
        &Td3ActorCritic,
        &Td3ActorCritic,
        &Batch,
        &Tensor,
        &Td3Config,
    ) -> candle_core::Result<(Tensor, QInfo)>,
{
    let (ac, ac_targ, cfg) = (&fx.ac, &fx.ac_targ, &fx.cfg);
    let (loss, info) = report::call(|| loss_q(ac, ac_targ, &case.batch, &case.noise, cfg))
        .map_err(|m| format!("compute_loss_q {m}"))?;
    if !loss.dims().is_empty() {
        let hint = match loss.dims() {
            [a, b] if *a == BATCH && *b == BATCH => " The loss has shape [batch, batch]: two tensors of shapes [batch] and [batch, 1] broadcast against each other. Check the shapes of q1, q2 and the backup; all should be [batch].",
            _ => " Take the mean of the squared errors over the batch (`mean_all`).",
        };
        return Err(format!(
            "loss_q has shape {}, expected a single number (shape []).{hint}",
            shape_str(loss.dims())
        ));
    }
    let got = scalar(&loss)?;
    let want_t = loss_q_variant(ac, ac_targ, &case.batch, &case.noise, cfg, &REFERENCE)
        .map_err(|e| e.to_string())?;
    let want = scalar(&want_t)?;
    if got == 0.0 && want != 0.0 {
        return Err(format!("loss_q is 0 (the reference is {}): is compute_loss_q still the stub? Write the parts under YOUR CODE HERE.", format_num(want)));
    }
    if !report::close(got, want, 1e-4, 1e-6) {
        let mistakes = q_mistakes();
        let matches = |v: &QVariant| {
            loss_q_variant(ac, ac_targ, &case.batch, &case.noise, cfg, v)
                .ok()
                .and_then(|t| scalar(&t).ok())
                .is_some_and(|x| report::close(got, x, 1e-4, 1e-6))
        };
        if let Some(m) = mistakes.iter().find(|m| matches(&m.variant)) {
            return Err(format!(
                "loss_q is {}, the reference {}. The part that differs: {}. {}.",
                format_num(got),
                format_num(want),
                m.part,
                m.fix
            ));
        }
        // Two mistakes at once?
        for (i, a) in mistakes.iter().enumerate() {
            for b in &mistakes[i + 1..] {
                let mut v = a.variant;
                merge(&mut v, &b.variant);
                if v != a.variant && v != b.variant && matches(&v) {
                    return Err(format!(
                        "loss_q is {}, the reference {}. Two parts differ:\n- {}: {}.\n- {}: {}.",
                        format_num(got),
                        format_num(want),
                        a.part,
                        a.fix,
                        b.part,
                        b.fix
                    ));
                }
            }
        }
        return Err(format!("loss_q is {}, the reference {}. This case tests {}; compare that part with the TD3 pseudocode.", format_num(got), format_num(want), case.part));
    }
    // The Q values reported for logging.
    let q1 = report::values(
        &ac.q1
            .forward(&case.batch.obs, &case.batch.act)
            .map_err(|e| e.to_string())?,
    )
    .map_err(|e| e.to_string())?;
    if info.q1_vals.len() != BATCH
        || info
            .q1_vals
            .iter()
            .zip(&q1)
            .any(|(a, b)| !report::close(*a as f64, *b, 1e-4, 1e-5))
    {
        return Err("the QInfo's q1_vals are not Q1(s, a) of the batch (keep the given `QInfo { q1_vals, q2_vals }` lines)".into());
    }
    // Gradients with respect to the Q-functions' parameters.
    let params = ac.q_params();
    let g_got = flat_grad(&loss, params).map_err(|e| e.to_string())?;
    let g_want = flat_grad(&want_t, params).map_err(|e| e.to_string())?;
    compare_grads(&g_got, &g_want).map_err(|m| {
        format!("the value of loss_q matches, but its gradient with respect to Q1 and Q2 does not: {m}. Is something detached that should not be (q1, q2), or the backup not detached?")
    })
}

/// Copy the non-reference fields of `b` into `a`.
fn merge(a: &mut QVariant, b: &QVariant) {
    if b.noise != REFERENCE.noise {
        a.noise = b.noise;
    }
    if b.act_clip != REFERENCE.act_clip {
        a.act_clip = b.act_clip;
    }
    if b.reduce != REFERENCE.reduce {
        a.reduce = b.reduce;
    }
    if b.done != REFERENCE.done {
        a.done = b.done;
    }
    a.gamma &= b.gamma;
    a.targ_pi &= b.targ_pi;
    a.targ_q &= b.targ_q;
    if b.sum != REFERENCE.sum {
        a.sum = b.sum;
    }
    a.defaults |= b.defaults;
}

fn check_pi<FP>(loss_pi: &FP, fx: &Fixture, batch: &Batch) -> Result<(), String>
where
    FP: Fn(&Td3ActorCritic, &Batch) -> candle_core::Result<Tensor>,
{
    let loss =
        report::call(|| loss_pi(&fx.ac, batch)).map_err(|m| format!("compute_loss_pi {m}"))?;
    if !loss.dims().is_empty() {
        return Err(format!(
            "loss_pi has shape {}, expected a single number: take the mean over the batch",
            shape_str(loss.dims())
        ));
    }
    let got = scalar(&loss)?;
    let want_t = loss_pi_variant(&fx.ac, &fx.ac_targ, batch, PiVariant::Reference)
        .map_err(|e| e.to_string())?;
    let want = scalar(&want_t)?;
    if got == 0.0 && want != 0.0 {
        return Err(format!(
            "loss_pi is 0 (the reference is {}): is compute_loss_pi still the stub?",
            format_num(want)
        ));
    }
    if !report::close(got, want, 1e-4, 1e-6) {
        use PiVariant::*;
        for v in [UsesQ2, MinOfQs, Ascent, TargetPolicy, StoredAction, Summed] {
            if loss_pi_variant(&fx.ac, &fx.ac_targ, batch, v)
                .ok()
                .and_then(|t| scalar(&t).ok())
                .is_some_and(|x| report::close(got, x, 1e-4, 1e-6))
            {
                return Err(format!(
                    "loss_pi is {}, the reference {}: {}.",
                    format_num(got),
                    format_num(want),
                    pi_fix(v)
                ));
            }
        }
        return Err(format!(
            "loss_pi is {}, the reference {}: it should be -mean Q1(s, pi(s)).",
            format_num(got),
            format_num(want)
        ));
    }
    let params = &fx.ac.pi.params;
    let g_got = flat_grad(&loss, params).map_err(|e| e.to_string())?;
    let g_want = flat_grad(&want_t, params).map_err(|e| e.to_string())?;
    compare_grads(&g_got, &g_want).map_err(|m| format!("the value of loss_pi matches, but its gradient with respect to the policy does not: {m}. The action must come from ac.pi(obs) without detaching it."))
}

// ---------------------------------------------------------------------------------------------
// Grading
// ---------------------------------------------------------------------------------------------

pub fn grade<FQ, FP>(loss_q: &FQ, loss_pi: &FP, req: &Request, r: &Reporter) -> Outcome
where
    FQ: Fn(
            &Td3ActorCritic,
            &Td3ActorCritic,
            &Batch,
            &Tensor,
            &Td3Config,
        ) -> candle_core::Result<(Tensor, QInfo)>
        + Clone
        + 'static,
    FP: Fn(&Td3ActorCritic, &Batch) -> candle_core::Result<Tensor> + Clone + 'static,
{
    r.section("Stage 1: your losses on fixed networks and batches");
    r.info(format!(
        "networks with hidden sizes [32, 32], act_limit {ACT_LIMIT}, batch {BATCH}; gamma 0.9, target_noise 0.3, noise_clip 0.4; the noise is given"
    ));
    let (fx, cases) = match (Fixture::new(req.seed), q_cases(req.seed)) {
        (Ok(f), Ok(c)) => (f, c),
        (Err(e), _) | (_, Err(e)) => {
            return Outcome::fail(format!(
                "internal error: cannot build the fixed checks: {e}"
            ))
        }
    };
    for case in &cases {
        if let Err(msg) = check_q_case(loss_q, &fx, case) {
            r.fail(case.name, msg.clone());
            return Outcome::fail(format!(
                "{}: {}",
                case.name,
                msg.lines().next().unwrap_or("")
            ));
        }
        r.pass(case.name, "value and gradients match");
    }
    if let Err(msg) = check_pi(loss_pi, &fx, &cases[0].batch) {
        r.fail("policy loss", msg.clone());
        return Outcome::fail(format!("policy loss: {msg}"));
    }
    r.pass("policy loss", "value and gradient match");
    if req.quick {
        return Outcome::pass("stage 1 passes (the learning run was skipped)");
    }

    let (env_name, bar) = env_and_bar(req);
    let sched = schedule(&env_name);
    r.section(format!(
        "Stage 2: TD3 with your losses on {env_name}: hidden {HIDDEN:?}, episodes of at most {MAX_EP_LEN} steps, {} epochs of {} steps (the first {} random)",
        sched.epochs, sched.steps_per_epoch, sched.start_steps
    ));
    if req.env.is_none() {
        r.info("Spinning Up ran this exercise on HalfCheetah: `--env HalfCheetah-v5` does (10 epochs of 4000 steps, about a minute; needs Gymnasium with MuJoCo, see `spinup-tutor doctor`)");
    }
    match bar {
        Some(b) => r.info(format!(
            "passes when the last epoch's AverageTestEpRet is above {b}"
        )),
        None => r.info(format!(
            "there is no bar for {env_name}: stage 1 decides, and the curve is for you to judge"
        )),
    }
    let cfg = Td3Config {
        seed: req.seed,
        epochs: sched.epochs,
        steps_per_epoch: sched.steps_per_epoch,
        start_steps: sched.start_steps,
        max_ep_len: MAX_EP_LEN,
        ac_kwargs: AcKwargs {
            hidden_sizes: HIDDEN.to_vec(),
            ..Td3Config::default().ac_kwargs
        },
        ..Default::default()
    };
    let run = if req.use_soln {
        "td3 (reference losses)"
    } else {
        "td3 with your losses"
    }
    .to_string();
    r.emit(Event::RunStart {
        run: run.clone(),
        env: env_name.clone(),
        epochs: sched.epochs,
        columns: COLUMNS.iter().map(|s| s.to_string()).collect(),
    });
    let (hook_r, hook_run) = (r.clone(), run.clone());
    let mut opts = RunOptions::quiet(None, "ex1_3");
    opts.hooks.push(Box::new(move |row| {
        hook_r.emit(Event::Epoch {
            run: hook_run.clone(),
            row: report::row_of(row),
        })
    }));
    let make_env = {
        let name = env_name.clone();
        move || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make(&name)?) }
    };
    let summary = match report::guard(|| td3_with_losses(&make_env, &cfg, opts, loss_q, loss_pi)) {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            return Outcome::fail(format!(
                "TD3 stopped with an error: {}",
                report::first_line(&format!("{e:#}"))
            ))
        }
        Err(msg) => return Outcome::fail(format!("TD3 stopped: your code {msg}")),
    };
    let last = summary
        .column("AverageTestEpRet")
        .last()
        .copied()
        .unwrap_or(f64::NAN);
    match bar {
        Some(b) => {
            let ok = last > b;
            r.check(
                "learning: last epoch's AverageTestEpRet",
                ok,
                format!("{} (bar {b})", format_num(last)),
            );
            if ok {
                Outcome::pass(format!("your losses match the reference and TD3 learns with them: AverageTestEpRet {} after {} epochs.", format_num(last), sched.epochs))
            } else {
                Outcome::fail(format!(
                    "the losses match the reference on the fixed checks, yet the run ended at AverageTestEpRet {} (bar {b}). Runs vary: try another --seed, or compare with `spinup-tutor check 1.3 --use-soln`.",
                    format_num(last)
                ))
            }
        }
        None => Outcome::pass(format!(
            "your losses match the reference; the run on {env_name} ended at AverageTestEpRet {}.",
            format_num(last)
        )),
    }
}

// ---------------------------------------------------------------------------------------------
// TD3 with the learner's losses
// ---------------------------------------------------------------------------------------------

/// The learner's Q loss, as TD3 calls it.
type DynLossQ = Box<
    dyn Fn(
        &Td3ActorCritic,
        &Td3ActorCritic,
        &Batch,
        &Tensor,
        &Td3Config,
    ) -> candle_core::Result<(Tensor, QInfo)>,
>;
/// The learner's policy loss, as TD3 calls it.
type DynLossPi = Box<dyn Fn(&Td3ActorCritic, &Batch) -> candle_core::Result<Tensor>>;

thread_local! {
    // The reference TD3 takes its losses as plain function pointers; these hold the learner's
    // functions for the two trampolines below while a run is going (TD3 runs on one thread).
    static LOSS_Q: RefCell<Option<DynLossQ>> = RefCell::new(None);
    static LOSS_PI: RefCell<Option<DynLossPi>> = RefCell::new(None);
}

fn trampoline_q(
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    noise: &Tensor,
    cfg: &Td3Config,
) -> anyhow::Result<(Tensor, QInfo)> {
    LOSS_Q.with(|f| match f.borrow().as_ref() {
        Some(f) => {
            let (loss, info) = f(ac, ac_targ, data, noise, cfg)?;
            if !loss.dims().is_empty() {
                bail!(
                    "compute_loss_q returned shape {:?}; the loss must be a single number",
                    loss.dims()
                );
            }
            Ok((loss, info))
        }
        None => bail!("internal error: no Q loss installed"),
    })
}

fn trampoline_pi(ac: &Td3ActorCritic, data: &Batch) -> anyhow::Result<Tensor> {
    LOSS_PI.with(|f| match f.borrow().as_ref() {
        Some(f) => Ok(f(ac, data)?),
        None => bail!("internal error: no policy loss installed"),
    })
}

/// The reference TD3 ([`crate::algos::td3::td3`] with its exercise hooks) with the
/// learner's two loss functions plugged in.
pub fn td3_with_losses<FQ, FP>(
    env_fn: &EnvFn,
    cfg: &Td3Config,
    opts: RunOptions,
    compute_loss_q: &FQ,
    compute_loss_pi: &FP,
) -> anyhow::Result<RunSummary>
where
    FQ: Fn(
            &Td3ActorCritic,
            &Td3ActorCritic,
            &Batch,
            &Tensor,
            &Td3Config,
        ) -> candle_core::Result<(Tensor, QInfo)>
        + Clone
        + 'static,
    FP: Fn(&Td3ActorCritic, &Batch) -> candle_core::Result<Tensor> + Clone + 'static,
{
    LOSS_Q.with(|f| *f.borrow_mut() = Some(Box::new(compute_loss_q.clone())));
    LOSS_PI.with(|f| *f.borrow_mut() = Some(Box::new(compute_loss_pi.clone())));
    let hooks = td3::Td3Hooks {
        loss_q: Some(trampoline_q),
        loss_pi: Some(trampoline_pi),
    };
    let result = td3::td3(env_fn, cfg, opts, &Exec::single(), &hooks);
    LOSS_Q.with(|f| *f.borrow_mut() = None);
    LOSS_PI.with(|f| *f.borrow_mut() = None);
    result
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algos::td3;

    fn ref_q(
        ac: &Td3ActorCritic,
        t: &Td3ActorCritic,
        b: &Batch,
        n: &Tensor,
        c: &Td3Config,
    ) -> candle_core::Result<(Tensor, QInfo)> {
        td3::compute_loss_q(ac, t, b, n, c).map_err(|e| candle_core::Error::Msg(e.to_string()))
    }
    fn ref_pi(ac: &Td3ActorCritic, b: &Batch) -> candle_core::Result<Tensor> {
        td3::compute_loss_pi(ac, b).map_err(|e| candle_core::Error::Msg(e.to_string()))
    }

    #[test]
    fn the_reference_passes_stage_one() {
        for seed in 0..3 {
            let (r, events) = Reporter::collecting();
            let out = grade(
                &ref_q,
                &ref_pi,
                &Request {
                    seed,
                    quick: true,
                    ..Default::default()
                },
                &r,
            );
            assert!(
                out.passed,
                "seed {seed}: {out:?}\n{:?}",
                events.lock().unwrap()
            );
        }
    }

    #[test]
    fn the_variant_reference_is_the_reference() {
        let fx = Fixture::new(0).unwrap();
        for case in q_cases(0).unwrap() {
            let a = scalar(
                &loss_q_variant(
                    &fx.ac,
                    &fx.ac_targ,
                    &case.batch,
                    &case.noise,
                    &fx.cfg,
                    &REFERENCE,
                )
                .unwrap(),
            )
            .unwrap();
            let b = scalar(
                &ref_q(&fx.ac, &fx.ac_targ, &case.batch, &case.noise, &fx.cfg)
                    .unwrap()
                    .0,
            )
            .unwrap();
            assert!(report::close(a, b, 1e-6, 1e-7), "{}: {a} vs {b}", case.name);
        }
    }

    #[test]
    fn every_mistake_shows_in_some_case_and_is_named_first_there() {
        let fx = Fixture::new(0).unwrap();
        let cases = q_cases(0).unwrap();
        for m in q_mistakes() {
            // The first case where the mistake changes the loss must name this mistake's part.
            let v = m.variant;
            let mistaken = |ac: &Td3ActorCritic,
                            t: &Td3ActorCritic,
                            b: &Batch,
                            n: &Tensor,
                            c: &Td3Config|
             -> candle_core::Result<(Tensor, QInfo)> {
                let l = loss_q_variant(ac, t, b, n, c, &v)?;
                let q1 = ac.q1.forward(&b.obs, &b.act)?.to_vec1::<f32>()?;
                let q2 = ac.q2.forward(&b.obs, &b.act)?.to_vec1::<f32>()?;
                Ok((
                    l,
                    QInfo {
                        q1_vals: q1,
                        q2_vals: q2,
                    },
                ))
            };
            let failure = cases
                .iter()
                .find_map(|c| check_q_case(&mistaken, &fx, c).err());
            let msg = failure.unwrap_or_else(|| panic!("{:?} passes every case", m.variant));
            assert!(msg.contains(m.fix), "{:?}: {msg}", m.variant);
        }
    }
}
