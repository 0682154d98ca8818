//! Grader of exercise 3.3: PPO-clip's policy loss, with the approximate KL and the clip fraction.
//!
//! The learner writes `ppo_clip_loss(logp, logp_old, adv, clip_ratio)`, returning
//!
//! L = -1/n sum_i min( r_i A_i, clip(r_i, 1 - eps, 1 + eps) A_i ),   r_i = exp(logp_i - logp_old_i)
//!
//! as a scalar tensor, with [`PpoInfo`]: approx_kl = mean(logp_old - logp) and clip_frac, the
//! fraction of samples whose ratio lies outside [1 - eps, 1 + eps].
//!
//! The grader builds seeded batches of several sizes and clip ratios (0.1, 0.2, 0.3), with
//! advantages of both signs and ratios inside and on both sides of the clip range (never within
//! 1e-3 of its edges, so that float32 rounding cannot move a sample across). `logp` is a leaf
//! that takes gradients; `logp_old` is handed over still attached to the same graph (as when the
//! old log-probabilities come out of the same network at the start of the update), so a loss
//! that does not detach it has the wrong gradient. The reference is computed here in f64 from
//! the equations; on a mismatch the grader computes the common mistakes on the same batch and
//! names the one the learner's numbers agree with.
//!
//! Then (not with `quick`) PPO trains on CartPole-v1 with the learner's loss in its update (the
//! algorithm's `clip_loss` hook, the entropy term staying PPO's own; see
//! [`super::onpolicy_stage`]): the mean AverageEpRet of the last 5 epochs must be above the
//! stage's bar, and the learner's approx_kl drives PPO's early stopping as ours does.

use candle_core::{Device, Tensor, Var};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::events::{Outcome, Reporter};
use super::report::{self, format_num, shape_str, Request};

pub const TITLE: &str = "PPO-clip policy loss";

/// The diagnostics PPO logs beside its policy loss (and uses for early stopping).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PpoInfo {
    /// mean(logp_old - logp), an estimate of KL(pi_old || pi).
    pub approx_kl: f64,
    /// The fraction of samples whose ratio is outside [1 - clip_ratio, 1 + clip_ratio].
    pub clip_frac: f64,
}

/// The learner's function: (logp, logp_old, adv, clip_ratio) -> (loss, info).
pub trait ClipLoss:
    Fn(&Tensor, &Tensor, &Tensor, f64) -> candle_core::Result<(Tensor, PpoInfo)>
{
}
impl<F> ClipLoss for F where
    F: Fn(&Tensor, &Tensor, &Tensor, f64) -> candle_core::Result<(Tensor, PpoInfo)>
{
}

/// The exercise binary's `main`: grade `f` and exit.
pub fn serve<F: ClipLoss + Clone + Send + Sync + 'static>(f: F) -> ! {
    report::serve("3.3", |req, r| grade(&f, req, r))
}

// ---------------------------------------------------------------------------------------------
// Cases and the reference
// ---------------------------------------------------------------------------------------------

/// One test batch.
pub struct Case {
    pub n: usize,
    pub clip_ratio: f64,
    pub logp: Vec<f32>,
    /// logp - delta, as the attached tensor computes it.
    pub logp_old: Vec<f32>,
    pub adv: Vec<f32>,
    /// logp - logp_old, kept to rebuild the attached `logp_old`.
    delta: Vec<f32>,
}

impl Case {
    /// Log-ratios: a third close to 0, the rest spread over both sides of the clip range.
    pub fn random(n: usize, clip_ratio: f64, rng: &mut impl Rng) -> Case {
        let mut logp = Vec::with_capacity(n);
        let mut delta = Vec::with_capacity(n);
        let mut adv = Vec::with_capacity(n);
        for i in 0..n {
            let lp_old: f32 = rng.random_range(-3.0..-0.05);
            let d: f32 = loop {
                let d: f32 = match i % 3 {
                    0 => rng.random_range(-0.5..0.5) * clip_ratio as f32,
                    1 => rng.random_range(-0.7..-0.02),
                    _ => rng.random_range(0.02..0.6),
                };
                let r = (d as f64).exp();
                if (r - (1.0 - clip_ratio)).abs() > 1e-3 && (r - (1.0 + clip_ratio)).abs() > 1e-3 {
                    break d;
                }
            };
            let a: f32 = loop {
                let a: f32 = StandardNormal.sample(rng);
                if a.abs() > 0.05 {
                    break a;
                }
            };
            logp.push(lp_old + d);
            delta.push(d);
            adv.push(a);
        }
        // The first rows are fixed: ratios above, below and inside the clip range with
        // advantages of both signs (3 above, 2 below, 1 inside), so that even a small batch
        // tells the mistakes apart.
        let kinds = [
            (0.4f32, 1.0f32),
            (-0.4, -1.0),
            (0.4, -1.0),
            (-0.4, 1.0),
            (0.5, 0.7),
            (0.05, 1.3),
        ];
        for (i, (d, a)) in kinds.iter().enumerate().take(n) {
            let lp_old = logp[i] - delta[i];
            delta[i] = *d;
            logp[i] = lp_old + d;
            adv[i] = a * (1.0 + i as f32 * 0.25);
        }
        let logp_old = logp.iter().zip(&delta).map(|(l, d)| l - d).collect();
        Case {
            n,
            clip_ratio,
            logp,
            logp_old,
            adv,
            delta,
        }
    }

    pub fn name(&self) -> String {
        format!("batch {}, clip_ratio {}", self.n, self.clip_ratio)
    }

    /// The tensors handed to the learner: `logp` (a leaf that takes gradients), `logp_old`
    /// (attached to `logp`'s graph), `adv`.
    pub fn tensors(&self) -> candle_core::Result<(Var, Tensor, Tensor)> {
        let dev = &Device::Cpu;
        let logp = Var::from_slice(&self.logp, self.n, dev)?;
        let delta = Tensor::from_slice(&self.delta, self.n, dev)?;
        let logp_old = (logp.as_tensor() - delta)?;
        let adv = Tensor::from_slice(&self.adv, self.n, dev)?;
        Ok((logp, logp_old, adv))
    }

    fn f64s(v: &[f32]) -> Vec<f64> {
        v.iter().map(|&x| x as f64).collect()
    }

    /// The correct values.
    pub fn reference(&self) -> Values {
        compute(self, &Variant::REFERENCE)
    }
}

/// Loss, approximate KL, clip fraction and d loss / d logp, in f64.
#[derive(Clone, Debug)]
pub struct Values {
    pub loss: f64,
    pub kl: f64,
    pub clip_frac: f64,
    pub grad: Vec<f64>,
}

/// How the loss is computed; [`Variant::REFERENCE`] is right.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Variant {
    /// Mistake in the loss, or None.
    loss: Option<Mistake>,
    kl: Option<Mistake>,
    frac: Option<Mistake>,
}

impl Variant {
    const REFERENCE: Variant = Variant {
        loss: None,
        kl: None,
        frac: None,
    };
}

fn compute(c: &Case, v: &Variant) -> Values {
    use Mistake::*;
    let (lp, lo, adv) = (
        Case::f64s(&c.logp),
        Case::f64s(&c.logp_old),
        Case::f64s(&c.adv),
    );
    let n = c.n as f64;
    let eps = if v.loss == Some(HardCodedClip) {
        0.2
    } else {
        c.clip_ratio
    };
    let (lo_c, hi_c) = (1.0 - eps, 1.0 + eps);
    let mut loss = 0.0;
    let mut grad = vec![0.0; c.n];
    for i in 0..c.n {
        let d = lp[i] - lo[i];
        let (r, dr) = match v.loss {
            // d r / d logp
            Some(RatioInverted) => ((-d).exp(), -(-d).exp()),
            Some(NoExp) => (d, 1.0),
            Some(NotDetached) => (d.exp(), 0.0),
            _ => (d.exp(), d.exp()),
        };
        let a = adv[i];
        let unclipped = r * a;
        let clipped = r.clamp(lo_c, hi_c) * a;
        let inside = r > lo_c && r < hi_c;
        // (term, d term / d r)
        let (term, dterm) = match v.loss {
            Some(MaxInsteadOfMin) => {
                if unclipped >= clipped {
                    (unclipped, a)
                } else {
                    (clipped, if inside { a } else { 0.0 })
                }
            }
            Some(ClippedAdvantage) => {
                let ca = a.clamp(lo_c, hi_c);
                if unclipped <= r * ca {
                    (unclipped, a)
                } else {
                    (r * ca, ca)
                }
            }
            Some(ClippedAdvantageNoRatio) => {
                let ca = a.clamp(lo_c, hi_c);
                if unclipped <= ca {
                    (unclipped, a)
                } else {
                    (ca, 0.0)
                }
            }
            Some(UnclippedOnly) => (unclipped, a),
            Some(ClippedOnly) => (clipped, if inside { a } else { 0.0 }),
            _ => {
                if unclipped <= clipped {
                    (unclipped, a)
                } else {
                    (clipped, if inside { a } else { 0.0 })
                }
            }
        };
        loss += term;
        grad[i] = dterm * dr;
    }
    let (scale, sign) = match v.loss {
        Some(Summed) => (1.0, -1.0),
        Some(NoMinus) => (1.0 / n, 1.0),
        _ => (1.0 / n, -1.0),
    };
    let loss = sign * scale * loss;
    for g in &mut grad {
        *g *= sign * scale;
    }
    let kl_sum: f64 = (0..c.n).map(|i| lo[i] - lp[i]).sum();
    let kl = match v.kl {
        Some(KlWrongSign) => -kl_sum / n,
        Some(KlSummed) => kl_sum,
        _ => kl_sum / n,
    };
    let ratios: Vec<f64> = (0..c.n).map(|i| (lp[i] - lo[i]).exp()).collect();
    let (lo_c, hi_c) = (1.0 - c.clip_ratio, 1.0 + c.clip_ratio);
    let count = |f: &dyn Fn(f64) -> bool| ratios.iter().filter(|&&r| f(r)).count() as f64;
    let clip_frac = match v.frac {
        Some(FracUpperOnly) => count(&|r| r > hi_c) / n,
        Some(FracLowerOnly) => count(&|r| r < lo_c) / n,
        Some(FracInside) => count(&|r| r >= lo_c && r <= hi_c) / n,
        Some(FracCount) => count(&|r| r > hi_c || r < lo_c),
        _ => count(&|r| r > hi_c || r < lo_c) / n,
    };
    Values {
        loss,
        kl,
        clip_frac,
        grad,
    }
}

/// The cases every function is checked on, small ones first.
pub fn cases(seed: u64) -> Vec<Case> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(33));
    [
        (6, 0.2),
        (1, 0.2),
        (32, 0.1),
        (100, 0.2),
        (257, 0.3),
        (1000, 0.2),
        (4000, 0.15),
    ]
    .into_iter()
    .map(|(n, eps)| Case::random(n, eps, &mut rng))
    .collect()
}

// ---------------------------------------------------------------------------------------------
// Mistakes
// ---------------------------------------------------------------------------------------------

/// The common mistakes the grader recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    MaxInsteadOfMin,
    ClippedAdvantage,
    ClippedAdvantageNoRatio,
    RatioInverted,
    NotDetached,
    KlWrongSign,
    FracUpperOnly,
    FracLowerOnly,
    FracInside,
    NoMinus,
    Summed,
    UnclippedOnly,
    ClippedOnly,
    NoExp,
    HardCodedClip,
    KlSummed,
    FracCount,
    NotReduced,
}

impl Mistake {
    pub const LOSS: &'static [Mistake] = &[
        Mistake::MaxInsteadOfMin,
        Mistake::ClippedAdvantage,
        Mistake::ClippedAdvantageNoRatio,
        Mistake::RatioInverted,
        Mistake::NoMinus,
        Mistake::Summed,
        Mistake::UnclippedOnly,
        Mistake::ClippedOnly,
        Mistake::NoExp,
        Mistake::HardCodedClip,
    ];
    pub const KL: &'static [Mistake] = &[Mistake::KlWrongSign, Mistake::KlSummed];
    pub const FRAC: &'static [Mistake] = &[
        Mistake::FracUpperOnly,
        Mistake::FracLowerOnly,
        Mistake::FracInside,
        Mistake::FracCount,
    ];

    /// The sentence shown when the learner's numbers agree with this mistake.
    pub fn message(self) -> &'static str {
        match self {
            Mistake::MaxInsteadOfMin => "the loss takes the max of the clipped and unclipped terms where PPO takes the min: the min is what makes the objective a pessimistic bound, so a ratio that moved past the clip range can no longer raise it.",
            Mistake::ClippedAdvantage => "the advantage was clipped instead of the ratio: clip r = exp(logp - logp_old) to [1 - clip_ratio, 1 + clip_ratio] and multiply the clipped ratio by the plain advantage A.",
            Mistake::ClippedAdvantageNoRatio => "the clipped term is clip(A, 1 - eps, 1 + eps), the advantage clipped and no ratio: PPO clips the ratio, clip(r, 1 - eps, 1 + eps) A, and keeps the advantage as it is.",
            Mistake::RatioInverted => "the ratio is inverted: you computed pi_old / pi = exp(logp_old - logp); PPO's ratio is r = pi / pi_old = exp(logp - logp_old), the new policy over the old.",
            Mistake::NotDetached => "the loss has the right value but no gradient reaches logp where the ratio is not clipped: logp_old was not detached, so the gradient of logp - logp_old cancels. Use `logp_old.detach()`: the old log-probabilities are constants of the update.",
            Mistake::KlWrongSign => "approx_kl has the wrong sign: you computed mean(logp - logp_old); the estimate of KL(pi_old || pi) over samples from pi_old is mean(logp_old - logp).",
            Mistake::FracUpperOnly => "clip_frac counts only the ratios above 1 + clip_ratio: the ones below 1 - clip_ratio are clipped too. Count r > 1 + eps or r < 1 - eps.",
            Mistake::FracLowerOnly => "clip_frac counts only the ratios below 1 - clip_ratio: the ones above 1 + clip_ratio are clipped too. Count r > 1 + eps or r < 1 - eps.",
            Mistake::FracInside => "clip_frac counts the ratios inside [1 - clip_ratio, 1 + clip_ratio], the unclipped ones: the clip fraction is the share outside that range (r > 1 + eps or r < 1 - eps).",
            Mistake::NoMinus => "the loss is missing its minus sign: PPO maximises the clipped surrogate, so the loss that gradient descent minimises is -mean(min(...)).",
            Mistake::Summed => "the loss sums over the batch where it should average: take the mean, so that the step size does not grow with the batch.",
            Mistake::UnclippedOnly => "the loss is the plain surrogate -mean(r A), with no clipping: take the min of r A and clip(r, 1 - eps, 1 + eps) A.",
            Mistake::ClippedOnly => "the loss uses only the clipped term clip(r, 1 - eps, 1 + eps) A: PPO takes the min of that and the unclipped r A.",
            Mistake::NoExp => "the ratio is logp - logp_old itself: the ratio of probabilities is exp(logp - logp_old).",
            Mistake::HardCodedClip => "the clip range is hard-coded at 0.2: use the clip_ratio argument (the check also uses 0.1, 0.15 and 0.3).",
            Mistake::KlSummed => "approx_kl sums over the batch: it is a mean, mean(logp_old - logp), comparable with target_kl whatever the batch size.",
            Mistake::FracCount => "clip_frac is a count of clipped samples: divide by the batch size to get a fraction between 0 and 1.",
            Mistake::NotReduced => "the loss still has one value per sample: take the mean over the batch (and the minus sign) to get a single number.",
        }
    }
}

fn variant_of(m: Mistake) -> Variant {
    let mut v = Variant::REFERENCE;
    if Mistake::KL.contains(&m) {
        v.kl = Some(m);
    } else if Mistake::FRAC.contains(&m) {
        v.frac = Some(m);
    } else {
        v.loss = Some(m);
    }
    v
}

// ---------------------------------------------------------------------------------------------
// Checking one case
// ---------------------------------------------------------------------------------------------

fn close_loss(got: f64, want: f64) -> bool {
    report::close(got, want, 1e-4, 1e-6)
}

fn scalar(t: &Tensor) -> Result<f64, String> {
    report::values(t)
        .map_err(|e| e.to_string())
        .and_then(|v| v.first().copied().ok_or_else(|| "an empty tensor".into()))
}

fn check_case<F: ClipLoss>(f: &F, case: &Case) -> Result<(), String> {
    let (logp, logp_old, adv) = case
        .tensors()
        .map_err(|e| format!("internal error: cannot make the test tensors: {e}"))?;
    let (loss, info) = report::call(|| f(logp.as_tensor(), &logp_old, &adv, case.clip_ratio))
        .map_err(|m| format!("ppo_clip_loss {m}"))?;
    let want = case.reference();
    if !loss.dims().is_empty() {
        let dims = loss.dims().to_vec();
        let why = if dims == [case.n] && case.n > 1 {
            Mistake::NotReduced.message()
        } else {
            "the loss must be a single number (shape []): use `mean_all()`, or `squeeze` the extra axes."
        };
        return Err(format!("the loss has shape {}: {why}", shape_str(&dims)));
    }
    let got = scalar(&loss)?;
    if !close_loss(got, want.loss) {
        if got == 0.0 && info == PpoInfo::default() {
            return Err(format!("the loss is 0 and so are approx_kl and clip_frac (the reference loss is {}): is ppo_clip_loss still the stub? Replace the placeholder under YOUR CODE HERE.", format_num(want.loss)));
        }
        let matches: Vec<Mistake> = Mistake::LOSS
            .iter()
            .copied()
            .filter(|&m| {
                let v = compute(case, &variant_of(m));
                !close_loss(v.loss, want.loss) && close_loss(got, v.loss)
            })
            .collect();
        if let [m] = matches[..] {
            return Err(format!(
                "the loss is {}, the reference {}. Looks like {}",
                format_num(got),
                format_num(want.loss),
                m.message()
            ));
        }
        if !got.is_finite() {
            return Err(format!("the loss is {got}: look for a log or a division that meets 0, or an exp of a large number."));
        }
        return Err(format!(
            "the loss is {}, the reference {}: L = -mean(min(r A, clip(r, 1 - eps, 1 + eps) A)) with r = exp(logp - logp_old).",
            format_num(got),
            format_num(want.loss)
        ));
    }
    if !report::close(info.approx_kl, want.kl, 1e-4, 1e-6) {
        let matches: Vec<Mistake> = Mistake::KL
            .iter()
            .copied()
            .filter(|&m| {
                report::close(info.approx_kl, compute(case, &variant_of(m)).kl, 1e-4, 1e-6)
            })
            .collect();
        if let [m] = matches[..] {
            return Err(format!(
                "the loss matches; approx_kl is {}, the reference {}. Looks like {}",
                format_num(info.approx_kl),
                format_num(want.kl),
                m.message()
            ));
        }
        let hint = if info.approx_kl == 0.0 {
            " (still the placeholder?)"
        } else {
            ""
        };
        return Err(format!(
            "the loss matches; approx_kl is {}{hint}, the reference {}: approx_kl = mean(logp_old - logp).",
            format_num(info.approx_kl),
            format_num(want.kl)
        ));
    }
    if !report::close(info.clip_frac, want.clip_frac, 1e-6, 1e-6) {
        let matches: Vec<Mistake> = Mistake::FRAC
            .iter()
            .copied()
            .filter(|&m| {
                report::close(
                    info.clip_frac,
                    compute(case, &variant_of(m)).clip_frac,
                    1e-6,
                    1e-6,
                )
            })
            .collect();
        if let [m] = matches[..] {
            return Err(format!(
                "the loss and approx_kl match; clip_frac is {}, the reference {}. Looks like {}",
                format_num(info.clip_frac),
                format_num(want.clip_frac),
                m.message()
            ));
        }
        let hint = if info.clip_frac == 0.0 {
            " (still the placeholder?)"
        } else {
            ""
        };
        return Err(format!(
            "the loss and approx_kl match; clip_frac is {}{hint}, the reference {}: the fraction of samples with r > 1 + clip_ratio or r < 1 - clip_ratio.",
            format_num(info.clip_frac),
            format_num(want.clip_frac)
        ));
    }
    // Gradient with respect to logp.
    let grads = report::call(|| loss.backward())
        .map_err(|m| format!("the backward pass through your loss {m}"))?;
    let Some(g) = grads.get(logp.as_tensor()) else {
        return Err("the loss has the right value but no gradient reaches logp: compute it with tensor operations from logp (going through numbers with to_scalar or to_vec cuts the graph), or PPO cannot learn from it.".into());
    };
    let g = report::values(g).map_err(|e| e.to_string())?;
    let gclose = |a: &[f64], b: &[f64]| {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| report::close(*x, *y, 1e-3, 1e-6 / case.n as f64))
    };
    if !gclose(&g, &want.grad) {
        let nd = compute(case, &variant_of(Mistake::NotDetached));
        if gclose(&g, &nd.grad) {
            return Err(Mistake::NotDetached.message().to_string());
        }
        let i = (0..case.n)
            .find(|&i| !report::close(g[i], want.grad[i], 1e-3, 1e-6 / case.n as f64))
            .unwrap_or(0);
        return Err(format!(
            "the loss has the right value but not the right gradient: d loss / d logp[{i}] is {}, expected {}. Only the unclipped samples (and the ones where the min picks r A) should pass a gradient.",
            format_num(g[i]),
            format_num(want.grad[i])
        ));
    }
    Ok(())
}

/// Grade the learner's function.
pub fn grade<F: ClipLoss + Clone + Send + Sync + 'static>(
    f: &F,
    req: &Request,
    r: &Reporter,
) -> Outcome {
    r.section("Comparing ppo_clip_loss with the reference: loss, approx_kl, clip_frac and d loss / d logp");
    r.info("logp_old comes in attached to logp's graph, as when the old log-probabilities are computed by the same network");
    let cases = cases(req.seed);
    for case in &cases {
        match check_case(f, case) {
            Ok(()) => {
                r.pass(case.name(), "value, KL, clip fraction and gradient match");
            }
            Err(msg) => {
                r.fail(case.name(), msg.clone());
                return Outcome::fail(format!("{}: {msg}", case.name()));
            }
        }
    }
    let checked = format!(
        "ppo_clip_loss matches the reference on all {} batches: value, approx_kl, clip_frac and gradient",
        cases.len()
    );
    if req.quick {
        return Outcome::pass(format!("{checked} (the learning run was skipped)."));
    }
    let what = "clipped policy loss";
    super::onpolicy_stage::announce(what, req, r);
    // (PPO's hook takes an owned function: a copy of the learner's.)
    let f = f.clone();
    let clip = move |logp: &Tensor, logp_old: &Tensor, adv: &Tensor, eps: f32| {
        let (loss, info) = f(logp, logp_old, adv, eps as f64)?;
        Ok((loss, info.approx_kl as f32, info.clip_frac as f32))
    };
    let hooks = crate::algos::ppo::PpoHooks {
        clip_loss: Some(&clip),
        ..Default::default()
    };
    match super::onpolicy_stage::run(what, &hooks, req, r) {
        Ok(rets) => {
            let out = super::onpolicy_stage::judge(what, &rets, r);
            if out.passed {
                Outcome::pass(format!("{checked}. {}", out.message))
            } else {
                out
            }
        }
        Err(msg) => Outcome::fail(format!("training stopped: {msg}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The loss as PPO's own code computes it (candle, float32).
    pub fn reference(
        logp: &Tensor,
        logp_old: &Tensor,
        adv: &Tensor,
        eps: f64,
    ) -> candle_core::Result<(Tensor, PpoInfo)> {
        let logp_old = logp_old.detach();
        let ratio = (logp - &logp_old)?.exp()?;
        let clip_adv = (ratio.clamp(1.0 - eps, 1.0 + eps)? * adv)?;
        let loss = ratio.mul(adv)?.minimum(&clip_adv)?.mean_all()?.neg()?;
        let kl = (&logp_old - logp)?.mean_all()?.to_scalar::<f32>()? as f64;
        let out = (ratio.gt(1.0 + eps)?.to_dtype(candle_core::DType::F32)?
            + ratio.lt(1.0 - eps)?.to_dtype(candle_core::DType::F32)?)?;
        let frac = out.mean_all()?.to_scalar::<f32>()? as f64;
        Ok((
            loss,
            PpoInfo {
                approx_kl: kl,
                clip_frac: frac,
            },
        ))
    }

    #[test]
    fn the_reference_passes_on_several_seeds() {
        for seed in 0..4 {
            let (r, events) = Reporter::collecting();
            let out = grade(
                &reference,
                &Request {
                    seed,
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

    fn all() -> Vec<Mistake> {
        [Mistake::LOSS, Mistake::KL, Mistake::FRAC].concat()
    }

    #[test]
    fn every_mistake_differs_from_the_reference_on_every_case() {
        for case in cases(0) {
            let want = case.reference();
            for m in all() {
                let v = compute(&case, &variant_of(m));
                let same = close_loss(v.loss, want.loss)
                    && report::close(v.kl, want.kl, 1e-4, 1e-6)
                    && report::close(v.clip_frac, want.clip_frac, 1e-6, 1e-6);
                // HardCodedClip is invisible where clip_ratio is 0.2; FracCount on a batch of 1.
                // A batch of one sample cannot show every mistake.
                let expected_same =
                    (m == Mistake::HardCodedClip && case.clip_ratio == 0.2) || case.n == 1;
                if !expected_same {
                    assert!(!same, "{m:?} is indistinguishable on {}", case.name());
                }
            }
            let nd = compute(&case, &variant_of(Mistake::NotDetached));
            assert!(close_loss(nd.loss, want.loss));
            if case.n > 1 {
                assert_ne!(nd.grad, want.grad);
            }
        }
    }

    #[test]
    fn no_two_mistakes_of_a_kind_compute_the_same_thing() {
        let cs = cases(0);
        for group in [Mistake::LOSS, Mistake::KL, Mistake::FRAC] {
            for (i, &a) in group.iter().enumerate() {
                for &b in &group[i + 1..] {
                    let same = cs.iter().all(|c| {
                        let (va, vb) = (compute(c, &variant_of(a)), compute(c, &variant_of(b)));
                        close_loss(va.loss, vb.loss)
                            && report::close(va.kl, vb.kl, 1e-4, 1e-6)
                            && report::close(va.clip_frac, vb.clip_frac, 1e-6, 1e-6)
                    });
                    assert!(!same, "{a:?} and {b:?}");
                }
            }
        }
        let msgs: Vec<&str> = all().iter().map(|m| m.message()).collect();
        for (i, m) in msgs.iter().enumerate() {
            assert!(!msgs[i + 1..].contains(m), "{m}");
        }
    }

    #[test]
    fn the_f64_reference_agrees_with_the_float32_loss() {
        for case in cases(3) {
            let (lp, lo, adv) = case.tensors().unwrap();
            let (loss, info) = reference(lp.as_tensor(), &lo, &adv, case.clip_ratio).unwrap();
            let want = case.reference();
            assert!(
                close_loss(scalar(&loss).unwrap(), want.loss),
                "{}",
                case.name()
            );
            assert!(report::close(info.approx_kl, want.kl, 1e-4, 1e-6));
            assert!(report::close(info.clip_frac, want.clip_frac, 1e-6, 1e-6));
        }
    }
}
