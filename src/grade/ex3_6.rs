//! Grader of exercise 3.6: DQN's loss with the target network (Foundations).
//!
//! The learner writes `compute_loss_q(q, q_targ, data, cfg)`: Q(s, a) of the online network at
//! the actions taken, the target y = r + gamma (1 - d) max_a' Q_targ(s', a') held constant (or,
//! with `cfg.double`, the online network's argmax valued by the target network), and the mean
//! of Huber's or the squared TD error as `cfg.loss` says. It returns the loss and Q(s, a).
//!
//! Grading has two stages:
//!
//! 1. On fixed networks (the target network with weights of its own, so that using the wrong
//!    one shows) and [`cases`] of several batch sizes, action counts and done patterns (none,
//!    some, all terminal), both losses, double DQN off and on: the loss must match the
//!    reference ([`crate::algos::dqn::compute_loss_q`]), the returned Q(s, a) must be the
//!    online network's at the actions taken, the gradient with respect to the online network
//!    must match, and the target network must get none. On a mismatch the grader evaluates
//!    the named mistakes ([`Mistake`]) and names the one the learner's loss agrees with.
//! 2. (not with `quick`) DQN ([`crate::algos::dqn::dqn`] through its exercise hook) with the
//!    learner's loss on CartPole-v1, [`EPOCHS`] epochs of [`STEPS_PER_EPOCH`] steps: the best
//!    epoch's AverageTestEpRet must reach [`BAR`] (a uniformly random policy scores about 22).

use candle_core::{DType, Tensor};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::events::{Event, Outcome, Reporter};
use super::report::{self, format_num, shape_str, Request};
use crate::algos::dqn::{self, Batch, DqnConfig, DqnHooks, DqnLoss, DqnQNetwork};
use crate::algos::{AcKwargs, Exec, RunOptions};
use crate::nn::{self, Activation, ParamSet};

pub const TITLE: &str = "DQN's loss with the target network";

/// The learning stage: environment, epochs, steps per epoch and the bar on the best epoch's
/// AverageTestEpRet.
pub const ENV: &str = "CartPole-v1";
pub const EPOCHS: usize = 3;
pub const STEPS_PER_EPOCH: usize = 4000;
pub const BAR: f64 = 100.0;
/// Greedy test episodes at the end of each epoch.
pub const TEST_EPISODES: usize = 5;

/// The columns of the live epoch table.
const COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "AverageTestEpRet",
    "AverageQVals",
    "LossQ",
    "Epsilon",
    "Time",
];

/// The learner's function: (q, q_targ, batch, cfg) -> (loss, Q(s, a) of the batch).
pub trait LossFn:
    Fn(&DqnQNetwork, &DqnQNetwork, &Batch, &DqnConfig) -> candle_core::Result<(Tensor, Tensor)>
{
}
impl<F> LossFn for F where
    F: Fn(&DqnQNetwork, &DqnQNetwork, &Batch, &DqnConfig) -> candle_core::Result<(Tensor, Tensor)>
{
}

/// The exercise binary's `main`: grade the learner's loss and exit.
pub fn serve<F>(compute_loss_q: F) -> !
where
    F: LossFn + Sync,
{
    report::serve("3.6", |req, r| grade(&compute_loss_q, req, r))
}

// ---------------------------------------------------------------------------------------------
// The named mistakes
// ---------------------------------------------------------------------------------------------

/// A mistake the grader names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    /// The target's values come from the online network at s' instead of the target network.
    TargetFromOnline,
    /// Terminal transitions bootstrap: no (1 - d).
    NoDoneMask,
    /// Multiplied by d instead of (1 - d).
    DoneInverted,
    /// The target is not held constant: the target network gets gradients.
    GradThroughTarget,
    /// max over the batch axis (axis 0) instead of over the actions.
    MaxOverBatch,
    /// Double DQN whose argmax comes from the target network (which is plain DQN's max).
    DoubleArgmaxFromTarget,
    /// Double DQN with both the argmax and the value from the online network.
    DoubleAllOnline,
    /// Double DQN when cfg.double is false.
    DoubleAlways,
    /// No discount.
    NoGamma,
    /// gamma 0.99 hard-coded.
    GammaHardCoded,
    /// Q(s, a) of the greedy action max_a Q(s, a) instead of the action taken.
    GreedyAction,
    /// Q(s', a) of the online network instead of Q(s, a).
    QAtNextState,
    /// The squared error although cfg.loss is Huber.
    MseInsteadOfHuber,
    /// Huber although cfg.loss is MSE.
    HuberInsteadOfMse,
    /// mean(x^2 / 2): Huber without its linear part, or half the squared error.
    HalfSquares,
    /// Summed over the batch instead of averaged.
    SumOverBatch,
}

impl Mistake {
    pub fn message(self) -> &'static str {
        match self {
            Mistake::TargetFromOnline => "the target takes its values from the online network at s' (`q`), not from the target network: y = r + gamma (1 - d) max_a' Q_targ(s', a') with `q_targ.forward_frozen(&data.obs2)`. The slowly moving target network is what keeps DQN from chasing its own updates.",
            Mistake::NoDoneMask => "terminal transitions still bootstrap: when d = 1 the episode ended at s', so y is r alone. Multiply the discounted future by (1 - d): `data.done.affine(-1.0, 1.0)?` is 1 - d.",
            Mistake::DoneInverted => "the done mask is inverted: it multiplies the future by d, which keeps it only where s' is terminal. Use (1 - d) (`data.done.affine(-1.0, 1.0)?`).",
            Mistake::GradThroughTarget => "the target network gets gradients: the target y must be a constant. Compute it with `q_targ.forward_frozen(...)` (or call `.detach()` on y), so that the gradient flows only through the online network's Q(s, a).",
            Mistake::MaxOverBatch => "the max is taken over the batch axis (axis 0), one number per action; it must be over the actions, one number per transition: `max(1)` (or `max(D::Minus1)`) on the [batch, n_acts] values.",
            Mistake::DoubleArgmaxFromTarget => "with cfg.double the target is plain DQN's max_a' Q_targ(s', a'): the argmax comes from the target network, or cfg.double is ignored. Double DQN picks a' = argmax_a' Q(s', a') with the ONLINE network and values it with the target network: Q_targ(s', a').",
            Mistake::DoubleAllOnline => "with cfg.double the target is valued by the online network: a' = argmax Q(s', .) is right, but its value must come from the target network, Q_targ(s', a') (`gather` on q_targ's values).",
            Mistake::DoubleAlways => "the target is double DQN's although cfg.double is false: without it the target is r + gamma (1 - d) max_a' Q_targ(s', a').",
            Mistake::NoGamma => "the target has no discount: y = r + gamma (1 - d) max_a' Q_targ(s', a'), with gamma = cfg.gamma.",
            Mistake::GammaHardCoded => "the discount is hard-coded as 0.99: use cfg.gamma (the check uses 0.9).",
            Mistake::GreedyAction => "Q(s, a) is the largest value of each row, the greedy action's: the loss is about the action the agent TOOK, a = data.act. Gather that column: `q.forward(&data.obs)?.gather(&data.act.to_dtype(DType::U32)?, 1)?.squeeze(1)?`.",
            Mistake::QAtNextState => "Q(s, a) is computed at s' (data.obs2): the online network's prediction is for the state the action was taken in, data.obs.",
            Mistake::MseInsteadOfHuber => "the loss is the mean squared error although cfg.loss is Huber: l(x) = x^2 / 2 for |x| <= 1 and |x| - 1/2 beyond (match on cfg.loss).",
            Mistake::HuberInsteadOfMse => "the loss is Huber's although cfg.loss is Mse: then it is the mean of the squared TD errors (match on cfg.loss).",
            Mistake::HalfSquares => "the loss is the mean of x^2 / 2 for every TD error x: Huber's loss is that only for |x| <= 1 and |x| - 1/2 beyond, and the squared error (cfg.loss Mse) has no 1/2.",
            Mistake::SumOverBatch => "the loss is summed over the batch: take the mean (`mean_all`), so that its size does not change with the batch size.",
        }
    }
}

/// Every named mistake, in the order the grader tries them.
pub const MISTAKES: &[Mistake] = &[
    Mistake::TargetFromOnline,
    Mistake::NoDoneMask,
    Mistake::DoneInverted,
    Mistake::MaxOverBatch,
    Mistake::DoubleArgmaxFromTarget,
    Mistake::DoubleAllOnline,
    Mistake::DoubleAlways,
    Mistake::NoGamma,
    Mistake::GammaHardCoded,
    Mistake::GreedyAction,
    Mistake::QAtNextState,
    Mistake::MseInsteadOfHuber,
    Mistake::HuberInsteadOfMse,
    Mistake::HalfSquares,
    Mistake::SumOverBatch,
];

/// Which network values s', and how the next action is picked.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Next {
    /// The reference: plain max of Q_targ, or double as cfg says.
    AsConfig,
    /// max of the online network's values (plain), or online argmax and value (double).
    Online,
    /// Plain DQN's max of Q_targ even with cfg.double.
    PlainAlways,
    /// Double DQN even without cfg.double.
    DoubleAlways,
    /// The max over the batch axis.
    MaxOverBatch,
    /// Right without cfg.double; with it, the online network's argmax valued by itself.
    DoubleValuedOnline,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mask {
    Correct,
    Absent,
    Inverted,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pred {
    Taken,
    Greedy,
    NextState,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    AsConfig,
    AlwaysMse,
    AlwaysHuber,
    HalfSquares,
}

/// How the loss is computed; [`REFERENCE`] is the right way.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Variant {
    next: Next,
    mask: Mask,
    gamma: Option<f64>,
    pred: Pred,
    kind: Kind,
    sum: bool,
}

const REFERENCE: Variant = Variant {
    next: Next::AsConfig,
    mask: Mask::Correct,
    gamma: None,
    pred: Pred::Taken,
    kind: Kind::AsConfig,
    sum: false,
};

fn variant_of(m: Mistake) -> Variant {
    let mut v = REFERENCE;
    match m {
        Mistake::TargetFromOnline => v.next = Next::Online,
        Mistake::DoubleAllOnline => v.next = Next::DoubleValuedOnline,
        Mistake::NoDoneMask => v.mask = Mask::Absent,
        Mistake::DoneInverted => v.mask = Mask::Inverted,
        Mistake::MaxOverBatch => v.next = Next::MaxOverBatch,
        Mistake::DoubleArgmaxFromTarget => v.next = Next::PlainAlways,
        Mistake::DoubleAlways => v.next = Next::DoubleAlways,
        Mistake::NoGamma => v.gamma = Some(1.0),
        Mistake::GammaHardCoded => v.gamma = Some(0.99),
        Mistake::GreedyAction => v.pred = Pred::Greedy,
        Mistake::QAtNextState => v.pred = Pred::NextState,
        Mistake::MseInsteadOfHuber => v.kind = Kind::AlwaysMse,
        Mistake::HuberInsteadOfMse => v.kind = Kind::AlwaysHuber,
        Mistake::HalfSquares => v.kind = Kind::HalfSquares,
        Mistake::SumOverBatch => v.sum = true,
        Mistake::GradThroughTarget => {}
    }
    v
}

/// Whether mistake `m` can show on a case with these settings (the double-DQN mistakes only
/// with cfg.double, and so on), so that a value matching it is named as it.
fn applies(m: Mistake, cfg: &DqnConfig) -> bool {
    match m {
        Mistake::TargetFromOnline => !cfg.double,
        Mistake::DoubleAllOnline | Mistake::DoubleArgmaxFromTarget => cfg.double,
        Mistake::DoubleAlways | Mistake::MaxOverBatch => !cfg.double,
        Mistake::MseInsteadOfHuber => cfg.loss == DqnLoss::Huber,
        Mistake::HuberInsteadOfMse => cfg.loss == DqnLoss::Mse,
        _ => true,
    }
}

/// Copy the non-reference parts of `b` into `a`.
fn merge(a: &mut Variant, b: &Variant) {
    if b.next != REFERENCE.next {
        a.next = b.next;
    }
    if b.mask != REFERENCE.mask {
        a.mask = b.mask;
    }
    if b.gamma.is_some() {
        a.gamma = b.gamma;
    }
    if b.pred != REFERENCE.pred {
        a.pred = b.pred;
    }
    if b.kind != REFERENCE.kind {
        a.kind = b.kind;
    }
    a.sum |= b.sum;
}

/// The loss computed the way `v` says (the target always detached).
fn loss_variant(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    cfg: &DqnConfig,
    v: &Variant,
) -> candle_core::Result<Tensor> {
    let idx = data.act.to_dtype(DType::U32)?;
    let q_sa = match v.pred {
        Pred::Taken => q.forward(&data.obs)?.gather(&idx, 1)?.squeeze(1)?,
        Pred::Greedy => q.forward(&data.obs)?.max(1)?,
        Pred::NextState => q.forward(&data.obs2)?.gather(&idx, 1)?.squeeze(1)?,
    };
    let targ_next = q_targ.forward_frozen(&data.obs2)?;
    let online_next = q.forward_frozen(&data.obs2)?;
    let double = |values: &Tensor| -> candle_core::Result<Tensor> {
        let a2 = online_next.argmax_keepdim(1)?;
        values.gather(&a2, 1)?.squeeze(1)
    };
    let next = match (v.next, cfg.double) {
        (Next::AsConfig | Next::DoubleValuedOnline, false) | (Next::PlainAlways, _) => {
            targ_next.max(1)?
        }
        (Next::AsConfig, true) | (Next::DoubleAlways, _) => double(&targ_next)?,
        (Next::Online, false) => online_next.max(1)?,
        (Next::Online | Next::DoubleValuedOnline, true) => double(&online_next)?,
        (Next::MaxOverBatch, _) => targ_next.max(0)?,
    };
    let mask = match v.mask {
        Mask::Correct => data.done.affine(-1.0, 1.0)?,
        Mask::Absent => data.done.ones_like()?,
        Mask::Inverted => data.done.clone(),
    };
    let gamma = v.gamma.unwrap_or(cfg.gamma);
    let y = (&data.rew + (mask * gamma)?.mul(&next)?)?.detach();
    let td = (&q_sa - &y)?;
    let kind = match (v.kind, cfg.loss) {
        (Kind::AsConfig, DqnLoss::Mse) | (Kind::AlwaysMse, _) => Kind::AlwaysMse,
        (Kind::AsConfig, DqnLoss::Huber) | (Kind::AlwaysHuber, _) => Kind::AlwaysHuber,
        (Kind::HalfSquares, _) => Kind::HalfSquares,
    };
    let per = match kind {
        Kind::AlwaysMse => td.sqr()?,
        Kind::HalfSquares => (td.sqr()? * 0.5)?,
        _ => {
            let abs = td.abs()?;
            let small = abs.clamp(0f32, 1f32)?;
            ((small.sqr()? * 0.5)? + (abs - &small)?)?
        }
    };
    if v.sum {
        per.sum_all()
    } else {
        per.mean_all()
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 1: fixed networks and batches
// ---------------------------------------------------------------------------------------------

const OBS_DIM: usize = 4;

/// One fixed check: the networks (their action count), the batch and the settings.
pub struct Case {
    pub name: String,
    pub q: DqnQNetwork,
    pub q_targ: DqnQNetwork,
    pub batch: Batch,
    pub cfg: DqnConfig,
}

/// The done pattern of a case.
#[derive(Clone, Copy)]
enum Dones {
    None,
    Some,
    All,
}

/// The fixed checks: batch sizes, action counts, done patterns, both losses, double DQN off
/// and on. One case has as many actions as transitions, so that a max over the wrong axis
/// still has the right shape and shows in the values.
pub fn cases(seed: u64) -> candle_core::Result<Vec<Case>> {
    let mut rng = nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(36));
    let specs = [
        (32usize, 2usize, Dones::None, DqnLoss::Mse, false),
        (32, 2, Dones::Some, DqnLoss::Huber, false),
        (6, 6, Dones::Some, DqnLoss::Mse, false),
        (17, 3, Dones::All, DqnLoss::Huber, false),
        (40, 4, Dones::None, DqnLoss::Huber, true),
        (40, 4, Dones::Some, DqnLoss::Mse, true),
        (5, 5, Dones::Some, DqnLoss::Huber, true),
        (1, 3, Dones::None, DqnLoss::Mse, true),
    ];
    let kw = AcKwargs {
        hidden_sizes: vec![16, 16],
        activation: Activation::Relu,
    };
    let mut out = Vec::new();
    for (n, n_acts, dones, loss, double) in specs {
        let q = DqnQNetwork::new(OBS_DIM, n_acts, &kw, &mut rng)?;
        let q_targ = DqnQNetwork::new(OBS_DIM, n_acts, &kw, &mut rng)?;
        let mut normal = |k: usize, s: f32| -> Vec<f32> {
            (0..k)
                .map(|_| {
                    let z: f32 = StandardNormal.sample(&mut rng);
                    s * z
                })
                .collect()
        };
        let obs = normal(n * OBS_DIM, 1.5);
        let obs2 = normal(n * OBS_DIM, 1.5);
        // Rewards spread so that some TD errors are below 1 in size and some above.
        let rew = normal(n, 1.5);
        let act: Vec<f32> = (0..n).map(|_| rng.random_range(0..n_acts) as f32).collect();
        let mut done: Vec<f32> = (0..n)
            .map(|_| match dones {
                Dones::None => 0.0,
                Dones::All => 1.0,
                Dones::Some => f32::from(rng.random_bool(0.35)),
            })
            .collect();
        if matches!(dones, Dones::Some) && n > 1 {
            // At least one of each.
            done[0] = 1.0;
            done[n - 1] = 0.0;
        }
        let batch = Batch::from_slices(&obs, &act, &rew, &obs2, &done)
            .map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let cfg = DqnConfig {
            gamma: 0.9,
            loss,
            double,
            ..Default::default()
        };
        let name = format!(
            "batch {n}, {n_acts} actions, {}, {}, double {}",
            match dones {
                Dones::None => "no terminal states",
                Dones::Some => "some terminal states",
                Dones::All => "every state terminal",
            },
            match loss {
                DqnLoss::Huber => "Huber",
                DqnLoss::Mse => "MSE",
            },
            if double { "on" } else { "off" }
        );
        out.push(Case {
            name,
            q,
            q_targ,
            batch,
            cfg,
        });
    }
    Ok(out)
}

fn scalar(t: &Tensor) -> Result<f64, String> {
    report::values(t).map_err(|e| e.to_string()).and_then(|v| {
        v.first()
            .copied()
            .ok_or_else(|| "an empty tensor".to_string())
    })
}

fn grads_of(loss: &Tensor, params: &[&ParamSet]) -> Result<Vec<Vec<f32>>, String> {
    let g = loss.backward().map_err(|e| e.to_string())?;
    params
        .iter()
        .map(|p| p.flat_grad(&g).map_err(|e| e.to_string()))
        .collect()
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

/// Why one case failed.
#[derive(Debug)]
pub enum CaseFailure {
    /// A named mistake, and the numbers that show it.
    Named(Mistake, String),
    /// Two named mistakes at once, and the numbers.
    Pair(Mistake, Mistake, String),
    /// Anything else: the message.
    Other(String),
    /// The untouched stub.
    Stub(String),
}

impl CaseFailure {
    pub fn message(&self) -> String {
        match self {
            CaseFailure::Named(m, detail) => format!("Looks like {} ({detail})", m.message()),
            CaseFailure::Pair(a, b, detail) => format!(
                "{detail}. Two parts differ:\n- {}\n- {}",
                a.message(),
                b.message()
            ),
            CaseFailure::Other(s) | CaseFailure::Stub(s) => s.clone(),
        }
    }
}

/// Check the learner's loss on one case.
pub fn check_case<F: LossFn>(f: &F, c: &Case) -> Result<(), CaseFailure> {
    let (q, q_targ, data, cfg) = (&c.q, &c.q_targ, &c.batch, &c.cfg);
    let n = data.rew.dims1().unwrap_or(0);
    let (loss, q_sa) = report::call(|| f(q, q_targ, data, cfg)).map_err(|m| {
        let hint = if m.contains("shape mismatch") || m.contains("unexpected rank") {
            " Print the shapes with `dims()`: Q(s, a) and the target must both be [batch]; `gather(&idx, 1)` gives [batch, 1] (`squeeze(1)` drops the 1), `max(1)` gives [batch]."
        } else if m.contains("dtype") || m.contains("DType") {
            " `gather` needs integer indices: the actions are stored as floats, so convert them with `data.act.to_dtype(DType::U32)?`."
        } else {
            ""
        };
        CaseFailure::Other(format!("compute_loss_q {m}.{hint}"))
    })?;
    let want_t = loss_variant(q, q_targ, data, cfg, &REFERENCE)
        .map_err(|e| CaseFailure::Other(format!("internal error: {e}")))?;
    let want = scalar(&want_t).map_err(CaseFailure::Other)?;
    let q_vals = report::values(&q_sa).unwrap_or_default();
    if loss.dims().is_empty()
        && scalar(&loss).is_ok_and(|x| x == 0.0)
        && q_vals.iter().all(|x| *x == 0.0)
        && want != 0.0
    {
        return Err(CaseFailure::Stub(format!("the loss is 0 and every Q(s, a) is 0 (the reference loss is {}): is compute_loss_q still the stub? Write it under YOUR CODE HERE.", format_num(want))));
    }
    if !loss.dims().is_empty() {
        let hint = match loss.dims() {
            [a, b] if *a == n && *b == n => " It is [batch, batch]: a [batch] tensor and a [batch, 1] one were broadcast against each other. `squeeze(1)` the gathered Q(s, a).",
            _ => " Take the mean over the batch (`mean_all`).",
        };
        return Err(CaseFailure::Other(format!(
            "the loss has shape {}, expected a single number (shape []).{hint}",
            shape_str(loss.dims())
        )));
    }
    let got = scalar(&loss).map_err(CaseFailure::Other)?;
    if !report::close(got, want, 1e-4, 1e-6) {
        let value = |v: &Variant| {
            loss_variant(q, q_targ, data, cfg, v)
                .ok()
                .and_then(|t| scalar(&t).ok())
        };
        let shows = |v: &Variant| value(v).is_some_and(|x| !report::close(x, want, 1e-4, 1e-6));
        let matches = |v: &Variant| value(v).is_some_and(|x| report::close(got, x, 1e-4, 1e-6));
        let detail = format!(
            "loss {}, the reference {}",
            format_num(got),
            format_num(want)
        );
        let named: Vec<Mistake> = MISTAKES
            .iter()
            .copied()
            .filter(|m| applies(*m, cfg) && shows(&variant_of(*m)))
            .collect();
        // The closest of the mistakes that match (two may be near each other).
        let best = named
            .iter()
            .filter_map(|m| {
                value(&variant_of(*m))
                    .filter(|x| report::close(got, *x, 1e-4, 1e-6))
                    .map(|x| (*m, (x - got).abs()))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((m, _)) = best {
            return Err(CaseFailure::Named(m, detail));
        }
        for (i, a) in named.iter().enumerate() {
            for b in &named[i + 1..] {
                let mut v = variant_of(*a);
                merge(&mut v, &variant_of(*b));
                if v != variant_of(*a) && v != variant_of(*b) && matches(&v) {
                    return Err(CaseFailure::Pair(*a, *b, detail));
                }
            }
        }
        let what = if !got.is_finite() {
            "the loss is NaN or infinite"
        } else {
            "the loss differs from the reference"
        };
        return Err(CaseFailure::Other(format!(
            "{what} ({detail}). Compare each part with the DQN target y = r + gamma (1 - d) max_a' Q_targ(s', a') and the loss cfg.loss asks for."
        )));
    }
    // The Q(s, a) returned for the QVals statistics.
    let want_q = report::values(
        &q.forward(&data.obs)
            .and_then(|x| x.gather(&data.act.to_dtype(DType::U32)?, 1)?.squeeze(1))
            .map_err(|e| CaseFailure::Other(e.to_string()))?,
    )
    .map_err(|e| CaseFailure::Other(e.to_string()))?;
    if q_vals.len() != want_q.len()
        || q_vals
            .iter()
            .zip(&want_q)
            .any(|(a, b)| !report::close(*a, *b, 1e-4, 1e-5))
    {
        return Err(CaseFailure::Other(format!(
            "the loss matches, but the Q(s, a) returned (shape {}) are not the online network's values at the actions taken, shape [{n}]: return the tensor your loss is built from, `q_sa`.",
            shape_str(q_sa.dims())
        )));
    }
    // Gradients: the online network's must match, the target network must get none.
    let got_g = grads_of(&loss, &[q.params(), q_targ.params()]).map_err(CaseFailure::Other)?;
    let want_g = grads_of(&want_t, &[q.params()]).map_err(CaseFailure::Other)?;
    if got_g[1].iter().any(|g| *g != 0.0) {
        return Err(CaseFailure::Named(
            Mistake::GradThroughTarget,
            "the loss's value is right".into(),
        ));
    }
    compare_grads(&got_g[0], &want_g[0]).map_err(|m| {
        CaseFailure::Other(format!("the value of the loss matches, but its gradient with respect to the online network does not: {m}. Is Q(s, a) detached, or computed with `forward_frozen`? It must carry the gradient; only the target is constant."))
    })
}

// ---------------------------------------------------------------------------------------------
// Stage 2: DQN with the learner's loss
// ---------------------------------------------------------------------------------------------

/// The DQN settings of the learning stage.
pub fn config(seed: u64) -> DqnConfig {
    DqnConfig {
        seed,
        epochs: EPOCHS,
        steps_per_epoch: STEPS_PER_EPOCH,
        // Spelled out, so that tuning dqn's defaults for its 100k-step CartPole runs leaves
        // this short stage (and the bar calibrated on it) as it is.
        replay_size: 50_000,
        q_lr: 1e-3,
        q_lr_end: None,
        batch_size: 64,
        start_steps: 1000,
        update_every: 1,
        polyak: 0.995,
        epsilon_end: 0.05,
        epsilon_decay_frac: 0.3,
        num_test_episodes: TEST_EPISODES,
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![64, 64],
            activation: Activation::Relu,
        },
        ..Default::default()
    }
}

/// DQN on `env` (CartPole-v1 by default) with the learner's loss through DQN's exercise hook:
/// the AverageTestEpRet of every epoch, or why it stopped. `on_row` sees each epoch's row.
pub fn learning_run<F>(
    f: &F,
    env: Option<&str>,
    seed: u64,
    on_row: Option<crate::logx::RowHook>,
) -> Result<Vec<f64>, String>
where
    F: LossFn + Sync,
{
    let env_name = env.unwrap_or(ENV).to_string();
    let make_env = {
        let name = env_name.clone();
        move || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make(&name)?) }
    };
    if let Err(e) = make_env() {
        return Err(format!("cannot make the environment {env_name}: {e}"));
    }
    let hook = |q: &DqnQNetwork,
                q_targ: &DqnQNetwork,
                data: &Batch,
                cfg: &DqnConfig|
     -> anyhow::Result<(Tensor, Vec<f32>)> {
        let (loss, q_sa) = f(q, q_targ, data, cfg)?;
        if !loss.dims().is_empty() {
            anyhow::bail!(
                "compute_loss_q returned shape {}; the loss must be a single number",
                shape_str(loss.dims())
            );
        }
        Ok((loss, q_sa.flatten_all()?.to_vec1::<f32>()?))
    };
    let hooks = DqnHooks {
        loss_q: Some(&hook),
    };
    let mut opts = RunOptions::quiet(None, "ex3_6");
    if let Some(h) = on_row {
        opts.hooks.push(h);
    }
    let cfg = config(seed);
    match report::guard(|| dqn::dqn(&make_env, &cfg, opts, &Exec::single(), &hooks)) {
        Ok(Ok(s)) => Ok(s.column("AverageTestEpRet")),
        Ok(Err(e)) => Err(format!(
            "DQN stopped with an error: {}",
            report::first_line(&format!("{e:#}"))
        )),
        Err(msg) => Err(format!("DQN stopped: your code {msg}")),
    }
}

// ---------------------------------------------------------------------------------------------
// Grading
// ---------------------------------------------------------------------------------------------

pub fn grade<F>(compute_loss_q: &F, req: &Request, r: &Reporter) -> Outcome
where
    F: LossFn + Sync,
{
    r.section("Stage 1: your loss on fixed networks and batches");
    r.info("online and target networks with weights of their own (hidden [16, 16]), gamma 0.9; the loss, Q(s, a), the online network's gradient and the target network's (none) are compared with the reference");
    let cs = match cases(req.seed) {
        Ok(c) => c,
        Err(e) => {
            return Outcome::fail(format!(
                "internal error: cannot build the fixed checks: {e}"
            ))
        }
    };
    let mut failures = Vec::new();
    for c in &cs {
        match check_case(compute_loss_q, c) {
            Ok(()) => {
                r.pass(&c.name, "loss, Q(s, a) and gradients match");
            }
            Err(f) => {
                r.fail(&c.name, f.message());
                failures.push(f);
            }
        }
    }
    // The verdict names mistakes when some case could (an error on one case, e.g. a shape
    // that only fits when the batch size equals the action count, says less), two at once
    // before one (a case without terminal states cannot show a missing done mask).
    let find = |want: fn(&CaseFailure) -> bool| failures.iter().find(|f| want(f));
    let first = find(|f| matches!(f, CaseFailure::Stub(_)))
        .or_else(|| find(|f| matches!(f, CaseFailure::Pair(..))))
        .or_else(|| find(|f| matches!(f, CaseFailure::Named(..))))
        .or(failures.first());
    if let Some(f) = first {
        let msg = f.message();
        let mut chars = msg.chars();
        let msg: String = chars
            .next()
            .map(|c| c.to_uppercase().chain(chars).collect())
            .unwrap_or_default();
        return Outcome::fail(format!(
            "compute_loss_q: {} of {} cases differ from the reference. {msg}",
            failures.len(),
            cs.len(),
        ));
    }
    if req.quick {
        return Outcome::pass("stage 1 passes (the learning run was skipped)");
    }

    let env = req.env.clone().unwrap_or_else(|| ENV.to_string());
    r.section(format!(
        "Stage 2: DQN with your loss on {env}: {EPOCHS} epochs of {STEPS_PER_EPOCH} steps, hidden [64, 64], Huber, polyak 0.995"
    ));
    r.info(format!(
        "passes when the best epoch's AverageTestEpRet ({TEST_EPISODES} greedy episodes) reaches {BAR} (a uniformly random policy scores about 22)"
    ));
    let run = if req.use_soln {
        "dqn (the worked solution's loss)"
    } else {
        "dqn with your loss"
    }
    .to_string();
    r.emit(Event::RunStart {
        run: run.clone(),
        env: env.clone(),
        epochs: EPOCHS,
        columns: COLUMNS.iter().map(|s| s.to_string()).collect(),
    });
    let (hook_r, hook_run) = (r.clone(), run.clone());
    let on_row: crate::logx::RowHook = Box::new(move |row| {
        hook_r.emit(Event::Epoch {
            run: hook_run.clone(),
            row: report::row_of(row),
        })
    });
    let returns = match learning_run(compute_loss_q, Some(&env), req.seed, Some(on_row)) {
        Ok(x) => x,
        Err(msg) => return Outcome::fail(msg),
    };
    judge(&returns, r)
}

/// The pass rule of the learning stage on the per-epoch AverageTestEpRet.
pub fn judge(returns: &[f64], r: &Reporter) -> Outcome {
    let Some(best) = returns
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .reduce(f64::max)
    else {
        return Outcome::fail("the run logged no epochs");
    };
    let detail = format!(
        "the best epoch's AverageTestEpRet is {} (by epoch: {})",
        format_num(best),
        returns
            .iter()
            .map(|x| format_num(*x))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let ok = best >= BAR;
    r.check("learning: best epoch", ok, detail.clone());
    if ok {
        Outcome::pass(format!(
            "your loss matches the reference and DQN learns CartPole with it: {detail}, at or above the bar of {BAR}."
        ))
    } else {
        Outcome::fail(format!(
            "the loss matches the reference on the fixed checks, yet DQN did not learn well enough ({detail}; the bar is {BAR}). Runs vary: try another --seed, or compare with `spinup-tutor check 3.6 --use-soln`."
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::Device;

    fn reference(
        q: &DqnQNetwork,
        t: &DqnQNetwork,
        b: &Batch,
        c: &DqnConfig,
    ) -> candle_core::Result<(Tensor, Tensor)> {
        let (loss, q_vals) =
            dqn::compute_loss_q(q, t, b, c).map_err(|e| candle_core::Error::Msg(e.to_string()))?;
        let n = q_vals.len();
        Ok((loss, Tensor::from_vec(q_vals, n, &Device::Cpu)?))
    }

    #[test]
    fn the_reference_passes_stage_one() {
        for seed in 0..3 {
            let (r, events) = Reporter::collecting();
            let out = grade(
                &reference,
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
    fn the_variant_reference_is_the_algorithm() {
        for c in cases(0).unwrap() {
            let a = scalar(&loss_variant(&c.q, &c.q_targ, &c.batch, &c.cfg, &REFERENCE).unwrap())
                .unwrap();
            let b = scalar(&reference(&c.q, &c.q_targ, &c.batch, &c.cfg).unwrap().0).unwrap();
            assert!(report::close(a, b, 1e-6, 1e-7), "{}: {a} vs {b}", c.name);
        }
    }

    #[test]
    fn every_value_mistake_gets_its_own_verdict() {
        for &m in MISTAKES {
            let v = variant_of(m);
            let mistaken = |q: &DqnQNetwork,
                            t: &DqnQNetwork,
                            b: &Batch,
                            c: &DqnConfig|
             -> candle_core::Result<(Tensor, Tensor)> {
                let l = loss_variant(q, t, b, c, &v)?;
                let idx = b.act.to_dtype(DType::U32)?;
                Ok((l, q.forward(&b.obs)?.gather(&idx, 1)?.squeeze(1)?))
            };
            for seed in 0..3 {
                let req = Request {
                    seed,
                    quick: true,
                    ..Default::default()
                };
                let out = grade(&mistaken, &req, &Reporter::silent());
                assert!(!out.passed, "{m:?} passed");
                assert!(
                    out.message.contains(m.message()),
                    "{m:?}, seed {seed}: {}",
                    out.message
                );
            }
        }
    }
}
