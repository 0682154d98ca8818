//! Grader of exercise 3.5: SAC's losses.
//!
//! The learner writes
//!
//! - `squashed_sample(mu, log_std, eps, act_limit)`: u = mu + sigma eps, a = act_limit tanh(u)
//!   and log pi(a|s) = log N(u; mu, sigma) - sum_i log(1 - tanh(u_i)^2), with the correction in
//!   the stable form 2 (log 2 - u - softplus(-2 u));
//! - `compute_loss_q`: the entropy-regularised target
//!   y = r + gamma (1 - d) (min_j Q_targ,j(s', a~') - alpha log pi(a~'|s')), a~' ~ pi(.|s') from
//!   the current policy, and the two mean-squared errors;
//! - `compute_loss_pi`: mean(alpha log pi(a~|s) - min_j Q_j(s, a~)).
//!
//! Stage 1 compares `squashed_sample` with the reference (computed here in f64) on seeded
//! batches of several shapes and action limits, one of them with pre-activations up to |u| = 40
//! where the direct log(1 - tanh(u)^2) is log 0; then its gradients with respect to mu and
//! log_std with those of the project's [`crate::nn::SquashedGaussian`]. Stages 2 and 3 compare
//! the two losses and their gradients with the reference on fixed networks and batches (the
//! noise is given), and on a mismatch name the mistake whose value the learner's agrees with.
//! There is no learning stage: a SAC run that shows learning takes minutes, not seconds; the
//! losses are what the exercise is about, and they are checked exactly.

use candle_core::{Device, Tensor, Var};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::events::{Outcome, Reporter};
use super::report::{self, format_num, shape_str, Request};
use crate::nn::distributions::LOG_2PI;
use crate::nn::{self, Activation, MlpQFunction, ParamSet, SquashedGaussianActor};

pub const TITLE: &str = "SAC's losses";

/// The networks SAC's losses use: the policy, the two Q-functions and their targets.
pub struct SacNets {
    pub pi: SquashedGaussianActor,
    pub q1: MlpQFunction,
    pub q2: MlpQFunction,
    pub q1_targ: MlpQFunction,
    pub q2_targ: MlpQFunction,
}

/// A batch of transitions: `obs`, `obs2` [batch, obs_dim], `act` [batch, act_dim], `rew` and
/// `done` [batch] (`done` is 1.0 where s' is terminal).
pub struct SacBatch {
    pub obs: Tensor,
    pub act: Tensor,
    pub rew: Tensor,
    pub obs2: Tensor,
    pub done: Tensor,
}

/// (mu, log_std, eps, act_limit) -> (a, logp).
pub trait SampleFn:
    Fn(&Tensor, &Tensor, &Tensor, f64) -> candle_core::Result<(Tensor, Tensor)>
{
}
impl<F> SampleFn for F where
    F: Fn(&Tensor, &Tensor, &Tensor, f64) -> candle_core::Result<(Tensor, Tensor)>
{
}
/// (nets, batch, noise, alpha, gamma) -> loss_q.
pub trait LossQFn:
    Fn(&SacNets, &SacBatch, &Tensor, f64, f64) -> candle_core::Result<Tensor>
{
}
impl<F> LossQFn for F where
    F: Fn(&SacNets, &SacBatch, &Tensor, f64, f64) -> candle_core::Result<Tensor>
{
}
/// (nets, batch, noise, alpha) -> loss_pi.
pub trait LossPiFn: Fn(&SacNets, &SacBatch, &Tensor, f64) -> candle_core::Result<Tensor> {}
impl<F> LossPiFn for F where F: Fn(&SacNets, &SacBatch, &Tensor, f64) -> candle_core::Result<Tensor> {}

/// The exercise binary's `main`: grade the learner's three functions and exit.
pub fn serve<S: SampleFn, Q: LossQFn, P: LossPiFn>(sample: S, loss_q: Q, loss_pi: P) -> ! {
    report::serve("3.5", |req, r| grade(&sample, &loss_q, &loss_pi, req, r))
}

// ---------------------------------------------------------------------------------------------
// Mistakes
// ---------------------------------------------------------------------------------------------

/// The mistakes the grader recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    // squashed_sample
    NoCorrection,
    UnstableCorrection,
    EpsilonCorrection,
    CorrectionSign,
    ActionNotScaled,
    // compute_loss_q
    TargetActionAtS,
    AlphaSignQ,
    NoEntropyInTarget,
    NoMinInTarget,
    MainQInTarget,
    NoDoneMask,
    TargetNotDetached,
    // compute_loss_pi
    AlphaSignPi,
    NoMinInPolicyLoss,
    MeanOfQsInPolicyLoss,
    PolicyLossSignFlipped,
    StoredActionInPolicyLoss,
}

impl Mistake {
    pub fn message(self) -> &'static str {
        use Mistake::*;
        match self {
            NoCorrection => "the tanh correction is missing: a = tanh(u) squeezes the Gaussian, so by the change of variables log pi(a|s) = log N(u; mu, sigma) - sum_i log(1 - tanh(u_i)^2).",
            UnstableCorrection => "the correction is right for moderate u but not finite for large |u|: computed as log(1 - tanh(u)^2), it is log(0) once tanh(u) rounds to 1 (|u| above about 9 in float32). Use the identity log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)), finite for every u.",
            EpsilonCorrection => "the correction adds a small constant inside the log, log(1 - tanh(u)^2 + eps): finite, but far off for large |u| (it stops near log eps). Use the exact, stable form 2 (log 2 - u - softplus(-2 u)).",
            CorrectionSign => "the correction has the wrong sign: log pi(a|s) = log N(u; mu, sigma) MINUS sum_i log(1 - tanh(u_i)^2) (the squashing concentrates the density, so log pi is larger than log N).",
            ActionNotScaled => "the action is tanh(u), not scaled: a = act_limit * tanh(u), so that it spans the action space [-act_limit, act_limit].",
            TargetActionAtS => "the target's action comes from the policy at s, not at s': the backup looks one step ahead, so a~' ~ pi(.|s') is sampled at obs2 (and both Q_targ(s', a~') and log pi(a~'|s') are evaluated there).",
            AlphaSignQ => "the entropy term in the Q target has the wrong sign: y = r + gamma (1 - d) (min Q_targ(s', a~') - alpha log pi(a~'|s')), an entropy BONUS, so alpha log pi is subtracted.",
            NoEntropyInTarget => "the Q target has no entropy term: SAC's target is soft, y = r + gamma (1 - d) (min Q_targ(s', a~') - alpha log pi(a~'|s')).",
            NoMinInTarget => "the Q target uses Q1_targ only: take the minimum of the two target Q-functions (clipped double-Q).",
            MainQInTarget => "the Q target uses the main Q-functions q1, q2: the backup is computed with the target networks q1_targ and q2_targ.",
            NoDoneMask => "terminal transitions still bootstrap: multiply the soft target value by (1 - d).",
            TargetNotDetached => "the loss has the right value but its gradient also flows through the target: detach y (the backup is a constant for the Q update).",
            AlphaSignPi => "the entropy term of the policy loss has the wrong sign: the loss is mean(alpha log pi(a~|s) - min Q(s, a~)), so a policy that keeps its entropy high (log pi low) is rewarded.",
            NoMinInPolicyLoss => "the policy loss uses Q1 only: SAC's policy loss takes min(Q1, Q2)(s, a~) (unlike TD3's, which uses Q1).",
            MeanOfQsInPolicyLoss => "the policy loss averages Q1 and Q2: it takes their minimum, min(Q1, Q2)(s, a~).",
            PolicyLossSignFlipped => "the policy loss has the wrong sign: gradient descent on mean(alpha log pi(a~|s) - min Q(s, a~)) raises Q and the entropy; you minimise its negative.",
            StoredActionInPolicyLoss => "the policy loss evaluates Q at the stored action a: it must be at a~ = act_limit tanh(mu + sigma xi) from the current policy (with the given noise), or no gradient reaches the policy through Q.",
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 1: the squashed sample
// ---------------------------------------------------------------------------------------------

/// One test batch for `squashed_sample`.
pub struct SampleCase {
    pub batch: usize,
    pub dim: usize,
    pub act_limit: f64,
    pub large: bool,
    pub mu: Vec<f32>,
    pub log_std: Vec<f32>,
    pub eps: Vec<f32>,
}

impl SampleCase {
    fn random(batch: usize, dim: usize, act_limit: f64, large: bool, rng: &mut impl Rng) -> Self {
        let n = batch * dim;
        let mu = (0..n)
            .map(|i| {
                if large && i % 2 == 0 {
                    // Pre-activations far into tanh's flat tails, both sides.
                    let s = if i % 4 == 0 { 1.0 } else { -1.0 };
                    s * rng.random_range(10.0..40.0)
                } else {
                    rng.random_range(-2.0..2.0)
                }
            })
            .collect();
        let log_std = (0..n).map(|_| rng.random_range(-3.0..0.5)).collect();
        let eps = (0..n).map(|_| StandardNormal.sample(&mut *rng)).collect();
        SampleCase {
            batch,
            dim,
            act_limit,
            large,
            mu,
            log_std,
            eps,
        }
    }

    pub fn name(&self) -> String {
        format!(
            "squashed_sample: batch {} x dim {}, act_limit {}{}",
            self.batch,
            self.dim,
            self.act_limit,
            if self.large {
                ", pre-activations up to |u| = 40"
            } else {
                ""
            }
        )
    }

    fn tensors(&self) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
        let dev = &Device::Cpu;
        let s = (self.batch, self.dim);
        Ok((
            Tensor::from_slice(&self.mu, s, dev)?,
            Tensor::from_slice(&self.log_std, s, dev)?,
            Tensor::from_slice(&self.eps, s, dev)?,
        ))
    }

    /// u in f64 (from the f32 inputs).
    fn u(&self, i: usize) -> f64 {
        self.mu[i] as f64 + (self.log_std[i] as f64).exp() * self.eps[i] as f64
    }

    /// (a, logp) with the sample mistake `m` (None: the reference), in f64.
    fn values(&self, m: Option<Mistake>) -> (Vec<f64>, Vec<f64>) {
        let mut a = Vec::with_capacity(self.batch * self.dim);
        let mut logp = Vec::with_capacity(self.batch);
        for b in 0..self.batch {
            let mut lp = 0.0;
            for j in 0..self.dim {
                let i = b * self.dim + j;
                let u = self.u(i);
                let (ls, e) = (self.log_std[i] as f64, self.eps[i] as f64);
                // log N(u; mu, sigma) with (u - mu) / sigma = eps.
                let log_n = -0.5 * e * e - ls - 0.5 * LOG_2PI;
                let stable = 2.0 * (std::f64::consts::LN_2 - u - softplus(-2.0 * u));
                let t = u.tanh() as f32 as f64;
                let corr = match m {
                    Some(Mistake::NoCorrection) => 0.0,
                    Some(Mistake::UnstableCorrection) => (1.0 - t * t).ln(),
                    Some(Mistake::EpsilonCorrection) => (1.0 - t * t + 1e-6).ln(),
                    Some(Mistake::CorrectionSign) => -stable,
                    _ => stable,
                };
                lp += log_n - corr;
                let limit = if m == Some(Mistake::ActionNotScaled) {
                    1.0
                } else {
                    self.act_limit
                };
                a.push(limit * u.tanh());
            }
            logp.push(lp);
        }
        (a, logp)
    }
}

fn softplus(x: f64) -> f64 {
    if x > 30.0 {
        x
    } else {
        x.exp().ln_1p()
    }
}

pub fn sample_cases(seed: u64) -> Vec<SampleCase> {
    let mut rng = nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(35));
    [
        (5, 2, 2.0, false),
        (1, 1, 1.0, false),
        (64, 3, 1.0, false),
        (12, 6, 2.0, true),
        (256, 4, 0.5, false),
    ]
    .into_iter()
    .map(|(b, d, l, large)| SampleCase::random(b, d, l, large, &mut rng))
    .collect()
}

fn close_all(got: &[f64], want: &[f64], rtol: f64, atol: f64) -> bool {
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|(g, w)| report::close(*g, *w, rtol, atol))
}

fn check_sample<S: SampleFn>(f: &S, case: &SampleCase) -> Result<(), String> {
    let (mu, ls, eps) = case
        .tensors()
        .map_err(|e| format!("internal error: cannot make the test tensors: {e}"))?;
    let (a, logp) = report::call(|| f(&mu, &ls, &eps, case.act_limit))
        .map_err(|m| format!("squashed_sample {m}"))?;
    if a.dims() != [case.batch, case.dim] {
        return Err(format!(
            "the action has shape {}, expected {} (one action per row, like mu)",
            shape_str(a.dims()),
            shape_str(&[case.batch, case.dim])
        ));
    }
    if logp.dims() != [case.batch] {
        return Err(format!(
            "logp has shape {}, expected {}: one log-probability per row, summed over the action dimensions (the correction too)",
            shape_str(logp.dims()),
            shape_str(&[case.batch])
        ));
    }
    let ga = report::values(&a).map_err(|e| e.to_string())?;
    let gl = report::values(&logp).map_err(|e| e.to_string())?;
    let (wa, wl) = case.values(None);
    let a_ok = close_all(&ga, &wa, 1e-5, 1e-5);
    let l_ok = close_all(&gl, &wl, 1e-4, 1e-3);
    if a_ok && l_ok {
        return Ok(());
    }
    if gl.iter().all(|v| *v == 0.0) && ga.iter().all(|v| *v == 0.0) {
        return Err("the action and logp are all zeros: is squashed_sample still the stub? Replace the placeholder under YOUR CODE HERE.".into());
    }
    if !a_ok {
        let (na, _) = case.values(Some(Mistake::ActionNotScaled));
        if close_all(&ga, &na, 1e-5, 1e-5) && case.act_limit != 1.0 {
            return Err(format!("Looks like {}", Mistake::ActionNotScaled.message()));
        }
        let i = (0..ga.len())
            .find(|&i| !report::close(ga[i], wa[i], 1e-5, 1e-5))
            .unwrap_or(0);
        return Err(format!(
            "action {i} is {}, expected {}: u = mu + exp(log_std) * eps and a = act_limit * tanh(u).",
            format_num(ga[i]),
            format_num(wa[i])
        ));
    }
    // logp differs: which mistake?
    let bad: Vec<usize> = (0..case.batch)
        .filter(|&b| !report::close(gl[b], wl[b], 1e-4, 1e-3))
        .collect();
    if case.large {
        // Right where |u| is moderate, off only in the rows with large pre-activations.
        let ul = case.values(Some(Mistake::UnstableCorrection)).1;
        let unstable_like = bad
            .iter()
            .all(|&b| !gl[b].is_finite() || !ul[b].is_finite());
        if unstable_like && bad.iter().any(|&b| !gl[b].is_finite()) {
            return Err(format!(
                "logp is {} in row {} (the reference {}). Looks like {}",
                gl[bad[0]],
                bad[0],
                format_num(wl[bad[0]]),
                Mistake::UnstableCorrection.message()
            ));
        }
    }
    for m in [
        Mistake::NoCorrection,
        Mistake::CorrectionSign,
        Mistake::EpsilonCorrection,
    ] {
        let (_, ml) = case.values(Some(m));
        if !close_all(&ml, &wl, 1e-4, 1e-3) && close_all(&gl, &ml, 1e-4, 1e-3) {
            return Err(format!("Looks like {}", m.message()));
        }
    }
    let b = bad[0];
    if !gl[b].is_finite() {
        return Err(format!("logp is {} in row {b} (the reference {}): the correction must be finite for every u; use 2 (log 2 - u - softplus(-2 u)).", gl[b], format_num(wl[b])));
    }
    Err(format!(
        "{} of {} rows of logp differ; row {b}: expected {}, got {}. log pi(a|s) = log N(u; mu, sigma) - sum_i 2 (log 2 - u_i - softplus(-2 u_i)).",
        bad.len(),
        case.batch,
        format_num(wl[b]),
        format_num(gl[b])
    ))
}

/// The gradients of sum(logp) + sum(a) with respect to mu and log_std, against the project's
/// SquashedGaussian (the reparameterisation must keep them).
fn check_sample_gradients<S: SampleFn>(f: &S, case: &SampleCase) -> Result<(), String> {
    let (mu, ls, eps) = case.tensors().map_err(|e| e.to_string())?;
    let grads_of = |out: candle_core::Result<(Tensor, Tensor)>,
                    mu: &Var,
                    ls: &Var|
     -> Result<(Vec<f64>, Vec<f64>), String> {
        let (a, lp) = out.map_err(|e| report::first_line(&e.to_string()).to_string())?;
        let total = (a.sum_all().and_then(|x| x + lp.sum_all()?))
            .map_err(|e| report::first_line(&e.to_string()).to_string())?;
        let g = report::call(|| total.backward())
            .map_err(|m| format!("the backward pass through your result {m}"))?;
        let (Some(gm), Some(gs)) = (g.get(mu.as_tensor()), g.get(ls.as_tensor())) else {
            return Err("no gradient reaches mu or log_std: compute u, a and logp with tensor operations from mu and log_std (the reparameterisation trick), or the policy cannot learn".into());
        };
        Ok((
            report::values(gm).map_err(|e| e.to_string())?,
            report::values(gs).map_err(|e| e.to_string())?,
        ))
    };
    let (mv, sv) = (
        Var::from_tensor(&mu).map_err(|e| e.to_string())?,
        Var::from_tensor(&ls).map_err(|e| e.to_string())?,
    );
    let got = report::guard(|| f(mv.as_tensor(), sv.as_tensor(), &eps, case.act_limit))
        .map_err(|m| format!("squashed_sample {m}"))?;
    let (gm, gs) = grads_of(got, &mv, &sv)?;
    let (mr, sr) = (
        Var::from_tensor(&mu).map_err(|e| e.to_string())?,
        Var::from_tensor(&ls).map_err(|e| e.to_string())?,
    );
    let want = nn::SquashedGaussian::new(
        mr.as_tensor().clone(),
        sr.as_tensor().clone(),
        case.act_limit,
    )
    .and_then(|d| d.rsample_with_noise(&eps));
    let (wm, ws) = grads_of(want, &mr, &sr)?;
    if !close_all(&gm, &wm, 1e-3, 1e-4) {
        return Err("the values match, but the gradient with respect to mu does not: is something detached, or u not computed as mu + exp(log_std) * eps?".into());
    }
    if !close_all(&gs, &ws, 1e-3, 1e-4) {
        return Err("the values match, but the gradient with respect to log_std does not: u = mu + exp(log_std) * eps must stay a function of log_std (the reparameterisation trick), and log N(u) must use that u.".into());
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Stages 2 and 3: the losses on fixed networks
// ---------------------------------------------------------------------------------------------

const OBS_DIM: usize = 3;
const ACT_DIM: usize = 2;
const BATCH: usize = 40;
const ACT_LIMIT: f64 = 2.0;
const ALPHA: f64 = 0.3;
const GAMMA: f64 = 0.95;

/// The fixed networks and batches of stages 2 and 3.
pub struct Fixture {
    pub nets: SacNets,
    pub batches: Vec<(String, SacBatch, Tensor)>,
}

fn normal(rng: &mut nn::SeededRng, n: usize, s: f32) -> Vec<f32> {
    (0..n)
        .map(|_| {
            let z: f32 = StandardNormal.sample(&mut *rng);
            s * z
        })
        .collect()
}

impl Fixture {
    pub fn new(seed: u64) -> candle_core::Result<Fixture> {
        let mut rng = nn::seeded_rng(seed.wrapping_add(3535));
        let hid = [32, 32];
        let act = Activation::Relu;
        let pi = SquashedGaussianActor::new(OBS_DIM, ACT_DIM, &hid, act, ACT_LIMIT, &mut rng)?;
        let q1 = MlpQFunction::new(OBS_DIM, ACT_DIM, &hid, act, &mut rng)?;
        let q2 = MlpQFunction::new(OBS_DIM, ACT_DIM, &hid, act, &mut rng)?;
        let q1_targ = MlpQFunction::new(OBS_DIM, ACT_DIM, &hid, act, &mut rng)?;
        let q2_targ = MlpQFunction::new(OBS_DIM, ACT_DIM, &hid, act, &mut rng)?;
        // Each target close to its Q-function and the two targets close to each other, so that
        // neither Q is above the other on every sample.
        for (targ, src) in [(&q1_targ, &q1), (&q2_targ, &q1)] {
            let near: Vec<f32> = src
                .params
                .flat()?
                .iter()
                .map(|w| {
                    let z: f32 = StandardNormal.sample(&mut rng);
                    w + 0.08 * z
                })
                .collect();
            targ.params.set_flat(&near)?;
        }
        let near: Vec<f32> = q1
            .params
            .flat()?
            .iter()
            .map(|w| {
                let z: f32 = StandardNormal.sample(&mut rng);
                w + 0.08 * z
            })
            .collect();
        q2.params.set_flat(&near)?;
        let nets = SacNets {
            pi,
            q1,
            q2,
            q1_targ,
            q2_targ,
        };
        let dev = &Device::Cpu;
        let mut batches = Vec::new();
        for (name, obs2_scale, done_frac) in [
            ("no terminal states", 1.0f32, 0.0),
            ("a third of the next states terminal", 1.0, 0.33),
            ("next states far from the current ones", 3.0, 0.2),
        ] {
            let n = BATCH;
            let obs = normal(&mut rng, n * OBS_DIM, 1.0);
            let act: Vec<f32> = (0..n * ACT_DIM)
                .map(|_| rng.random_range(-2.0..2.0))
                .collect();
            let rew = normal(&mut rng, n, 1.0);
            let obs2 = normal(&mut rng, n * OBS_DIM, obs2_scale);
            let done: Vec<f32> = (0..n)
                .map(|_| if rng.random_bool(done_frac) { 1.0 } else { 0.0 })
                .collect();
            let noise = normal(&mut rng, n * ACT_DIM, 1.0);
            batches.push((
                name.to_string(),
                SacBatch {
                    obs: Tensor::from_slice(&obs, (n, OBS_DIM), dev)?,
                    act: Tensor::from_slice(&act, (n, ACT_DIM), dev)?,
                    rew: Tensor::from_slice(&rew, n, dev)?,
                    obs2: Tensor::from_slice(&obs2, (n, OBS_DIM), dev)?,
                    done: Tensor::from_slice(&done, n, dev)?,
                },
                Tensor::from_slice(&noise, (n, ACT_DIM), dev)?,
            ));
        }
        Ok(Fixture { nets, batches })
    }
}

/// The reference sample: the project's SquashedGaussian.
fn ref_sample(
    nets: &SacNets,
    obs: &Tensor,
    noise: &Tensor,
) -> candle_core::Result<(Tensor, Tensor)> {
    nets.pi.distribution(obs)?.rsample_with_noise(noise)
}

/// SAC's Q loss, right or with one mistake.
fn loss_q_variant(
    nets: &SacNets,
    b: &SacBatch,
    noise: &Tensor,
    alpha: f64,
    gamma: f64,
    m: Option<Mistake>,
) -> candle_core::Result<Tensor> {
    use Mistake::*;
    let q1 = nets.q1.forward(&b.obs, &b.act)?;
    let q2 = nets.q2.forward(&b.obs, &b.act)?;
    let at = if m == Some(TargetActionAtS) {
        &b.obs
    } else {
        &b.obs2
    };
    let (a2, logp2) = ref_sample(nets, at, noise)?;
    let (t1, t2) = if m == Some(MainQInTarget) {
        (&nets.q1, &nets.q2)
    } else {
        (&nets.q1_targ, &nets.q2_targ)
    };
    let qt1 = t1.forward(&b.obs2, &a2)?;
    let qt = if m == Some(NoMinInTarget) {
        qt1
    } else {
        qt1.minimum(&t2.forward(&b.obs2, &a2)?)?
    };
    let soft = match m {
        Some(AlphaSignQ) => (qt + (logp2 * alpha)?)?,
        Some(NoEntropyInTarget) => qt,
        _ => (qt - (logp2 * alpha)?)?,
    };
    let mask = if m == Some(NoDoneMask) {
        b.done.ones_like()?
    } else {
        b.done.affine(-1.0, 1.0)?
    };
    let y = (&b.rew + (mask * gamma)?.mul(&soft)?)?;
    let y = if m == Some(TargetNotDetached) {
        y
    } else {
        y.detach()
    };
    let l1 = (&q1 - &y)?.sqr()?.mean_all()?;
    let l2 = (&q2 - &y)?.sqr()?.mean_all()?;
    l1 + l2
}

/// SAC's policy loss, right or with one mistake.
fn loss_pi_variant(
    nets: &SacNets,
    b: &SacBatch,
    noise: &Tensor,
    alpha: f64,
    m: Option<Mistake>,
) -> candle_core::Result<Tensor> {
    use Mistake::*;
    let (a, logp) = ref_sample(nets, &b.obs, noise)?;
    let a = if m == Some(StoredActionInPolicyLoss) {
        b.act.clone()
    } else {
        a
    };
    let q1 = nets.q1.forward_frozen(&b.obs, &a)?;
    let q2 = nets.q2.forward_frozen(&b.obs, &a)?;
    let q = match m {
        Some(NoMinInPolicyLoss) => q1,
        Some(MeanOfQsInPolicyLoss) => ((q1 + q2)? * 0.5)?,
        _ => q1.minimum(&q2)?,
    };
    let per = match m {
        Some(AlphaSignPi) => ((&logp * -alpha)? - q)?,
        Some(PolicyLossSignFlipped) => (q - (&logp * alpha)?)?,
        _ => ((&logp * alpha)? - q)?,
    };
    per.mean_all()
}

const Q_MISTAKES: &[Mistake] = &[
    Mistake::TargetActionAtS,
    Mistake::AlphaSignQ,
    Mistake::NoEntropyInTarget,
    Mistake::NoMinInTarget,
    Mistake::MainQInTarget,
    Mistake::NoDoneMask,
];
const PI_MISTAKES: &[Mistake] = &[
    Mistake::AlphaSignPi,
    Mistake::NoMinInPolicyLoss,
    Mistake::MeanOfQsInPolicyLoss,
    Mistake::PolicyLossSignFlipped,
    Mistake::StoredActionInPolicyLoss,
];

fn scalar(t: &Tensor) -> Result<f64, String> {
    report::values(t)
        .map_err(|e| e.to_string())
        .and_then(|v| v.first().copied().ok_or_else(|| "an empty tensor".into()))
}

fn flat_grad(loss: &Tensor, params: &ParamSet) -> Result<Vec<f32>, String> {
    let g = report::call(|| loss.backward())
        .map_err(|m| format!("the backward pass through your loss {m}"))?;
    params.flat_grad(&g).map_err(|e| e.to_string())
}

fn grads_close(a: &[f32], b: &[f32]) -> bool {
    let scale = b.iter().map(|x| x.abs()).fold(0f32, f32::max) as f64;
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (*x as f64 - *y as f64).abs() <= 1e-3 * scale + 1e-6)
}

fn check_loss_q<Q: LossQFn>(f: &Q, fx: &Fixture, i: usize) -> Result<(), String> {
    let (_, b, noise) = &fx.batches[i];
    let loss = report::call(|| f(&fx.nets, b, noise, ALPHA, GAMMA))
        .map_err(|m| format!("compute_loss_q {m}"))?;
    if !loss.dims().is_empty() {
        return Err(format!(
            "loss_q has shape {}, expected a single number: the mean squared errors are means over the batch, added together",
            shape_str(loss.dims())
        ));
    }
    let got = scalar(&loss)?;
    let want_t =
        loss_q_variant(&fx.nets, b, noise, ALPHA, GAMMA, None).map_err(|e| e.to_string())?;
    let want = scalar(&want_t)?;
    if !report::close(got, want, 1e-4, 1e-6) {
        if got == 0.0 {
            return Err(format!(
                "loss_q is 0 (the reference is {}): is compute_loss_q still the stub?",
                format_num(want)
            ));
        }
        for &m in Q_MISTAKES {
            let v = loss_q_variant(&fx.nets, b, noise, ALPHA, GAMMA, Some(m))
                .and_then(|t| t.to_scalar::<f32>())
                .map(|x| x as f64)
                .map_err(|e| e.to_string())?;
            if !report::close(v, want, 1e-4, 1e-6) && report::close(got, v, 1e-4, 1e-6) {
                return Err(format!(
                    "loss_q is {}, the reference {}. Looks like {}",
                    format_num(got),
                    format_num(want),
                    m.message()
                ));
            }
        }
        return Err(format!("loss_q is {}, the reference {}: y = r + gamma (1 - d) (min(Q1_targ, Q2_targ)(s', a~') - alpha log pi(a~'|s')), a~' from your squashed_sample at obs2 with the given noise; loss = mean (Q1(s, a) - y)^2 + mean (Q2(s, a) - y)^2.", format_num(got), format_num(want)));
    }
    // The gradient reaches the Q-functions only through Q(s, a): the target is a constant.
    let mut all = ParamSet::new();
    all.extend("q1", &fx.nets.q1.params);
    all.extend("q2", &fx.nets.q2.params);
    all.extend("pi", &fx.nets.pi.params);
    let g_got = flat_grad(&loss, &all)?;
    let g_want = flat_grad(&want_t, &all)?;
    if !grads_close(&g_got, &g_want) {
        let nd = loss_q_variant(
            &fx.nets,
            b,
            noise,
            ALPHA,
            GAMMA,
            Some(Mistake::TargetNotDetached),
        )
        .map_err(|e| e.to_string())?;
        if grads_close(&g_got, &flat_grad(&nd, &all)?) {
            return Err(Mistake::TargetNotDetached.message().to_string());
        }
        return Err("the value of loss_q matches, but its gradient does not: only q1(obs, act) and q2(obs, act) should carry a gradient (is the target detached? is q1 or q2 detached?)".into());
    }
    Ok(())
}

fn check_loss_pi<P: LossPiFn>(f: &P, fx: &Fixture, i: usize) -> Result<(), String> {
    let (_, b, noise) = &fx.batches[i];
    let loss = report::call(|| f(&fx.nets, b, noise, ALPHA))
        .map_err(|m| format!("compute_loss_pi {m}"))?;
    if !loss.dims().is_empty() {
        return Err(format!(
            "loss_pi has shape {}, expected a single number: take the mean over the batch",
            shape_str(loss.dims())
        ));
    }
    let got = scalar(&loss)?;
    let want_t = loss_pi_variant(&fx.nets, b, noise, ALPHA, None).map_err(|e| e.to_string())?;
    let want = scalar(&want_t)?;
    if !report::close(got, want, 1e-4, 1e-6) {
        if got == 0.0 {
            return Err(format!(
                "loss_pi is 0 (the reference is {}): is compute_loss_pi still the stub?",
                format_num(want)
            ));
        }
        for &m in PI_MISTAKES {
            let v = loss_pi_variant(&fx.nets, b, noise, ALPHA, Some(m))
                .and_then(|t| t.to_scalar::<f32>())
                .map(|x| x as f64)
                .map_err(|e| e.to_string())?;
            if !report::close(v, want, 1e-4, 1e-6) && report::close(got, v, 1e-4, 1e-6) {
                return Err(format!(
                    "loss_pi is {}, the reference {}. Looks like {}",
                    format_num(got),
                    format_num(want),
                    m.message()
                ));
            }
        }
        return Err(format!("loss_pi is {}, the reference {}: loss_pi = mean(alpha log pi(a~|s) - min(Q1, Q2)(s, a~)), a~ and log pi from your squashed_sample at obs with the given noise.", format_num(got), format_num(want)));
    }
    let g_got = flat_grad(&loss, &fx.nets.pi.params)?;
    let g_want = flat_grad(&want_t, &fx.nets.pi.params)?;
    if !grads_close(&g_got, &g_want) {
        return Err("the value of loss_pi matches, but its gradient with respect to the policy does not: the action a~ and log pi must come from the policy's mu and log_std at obs without detaching anything.".into());
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Grading
// ---------------------------------------------------------------------------------------------

pub fn grade<S: SampleFn, Q: LossQFn, P: LossPiFn>(
    sample: &S,
    loss_q: &Q,
    loss_pi: &P,
    req: &Request,
    r: &Reporter,
) -> Outcome {
    r.section("Stage 1: squashed_sample against the reference (values, then gradients)");
    let cases = sample_cases(req.seed);
    for case in &cases {
        if let Err(msg) = check_sample(sample, case) {
            r.fail(case.name(), msg.clone());
            return Outcome::fail(format!("{}: {msg}", case.name()));
        }
        r.pass(case.name(), "a and logp match");
    }
    if let Err(msg) = check_sample_gradients(sample, &cases[0]) {
        r.fail("gradients reach mu and log_std", msg.clone());
        return Outcome::fail(msg);
    }
    r.pass("gradients reach mu and log_std", "");
    let fx = match Fixture::new(req.seed) {
        Ok(f) => f,
        Err(e) => {
            return Outcome::fail(format!(
                "internal error: cannot build the fixed checks: {e}"
            ))
        }
    };
    r.section("Stage 2: compute_loss_q on fixed networks and batches");
    r.info(format!("networks with hidden sizes [32, 32], act_limit {ACT_LIMIT}, batch {BATCH}; alpha {ALPHA}, gamma {GAMMA}; the noise is given"));
    for i in 0..fx.batches.len() {
        let name = format!("loss_q: {}", fx.batches[i].0);
        if let Err(msg) = check_loss_q(loss_q, &fx, i) {
            r.fail(&name, msg.clone());
            return Outcome::fail(format!("{name}: {msg}"));
        }
        r.pass(&name, "value and gradient match");
    }
    r.section("Stage 3: compute_loss_pi on the same networks");
    for i in 0..fx.batches.len() {
        let name = format!("loss_pi: {}", fx.batches[i].0);
        if let Err(msg) = check_loss_pi(loss_pi, &fx, i) {
            r.fail(&name, msg.clone());
            return Outcome::fail(format!("{name}: {msg}"));
        }
        r.pass(&name, "value and gradient match");
    }
    Outcome::pass(format!("squashed_sample matches the reference on {} batches (large pre-activations included) and both losses match in value and gradient on {} fixed batches.", cases.len(), fx.batches.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(
        mu: &Tensor,
        ls: &Tensor,
        eps: &Tensor,
        l: f64,
    ) -> candle_core::Result<(Tensor, Tensor)> {
        nn::SquashedGaussian::new(mu.clone(), ls.clone(), l)?.rsample_with_noise(eps)
    }
    fn lq(n: &SacNets, b: &SacBatch, e: &Tensor, a: f64, g: f64) -> candle_core::Result<Tensor> {
        loss_q_variant(n, b, e, a, g, None)
    }
    fn lp(n: &SacNets, b: &SacBatch, e: &Tensor, a: f64) -> candle_core::Result<Tensor> {
        loss_pi_variant(n, b, e, a, None)
    }

    #[test]
    fn the_reference_passes_on_several_seeds() {
        for seed in 0..3 {
            let (r, events) = Reporter::collecting();
            let out = grade(
                &sample,
                &lq,
                &lp,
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

    #[test]
    fn every_loss_mistake_differs_on_every_batch_and_from_the_others() {
        let fx = Fixture::new(0).unwrap();
        for (name, b, noise) in &fx.batches {
            let want = scalar(&lq(&fx.nets, b, noise, ALPHA, GAMMA).unwrap()).unwrap();
            let vals: Vec<f64> = Q_MISTAKES
                .iter()
                .map(|&m| {
                    scalar(&loss_q_variant(&fx.nets, b, noise, ALPHA, GAMMA, Some(m)).unwrap())
                        .unwrap()
                })
                .collect();
            for (i, v) in vals.iter().enumerate() {
                // The done mask only shows where some next state is terminal.
                if Q_MISTAKES[i] == Mistake::NoDoneMask && name == "no terminal states" {
                    continue;
                }
                assert!(
                    !report::close(*v, want, 1e-3, 1e-5),
                    "{:?} on {name}",
                    Q_MISTAKES[i]
                );
            }
            let want = scalar(&lp(&fx.nets, b, noise, ALPHA).unwrap()).unwrap();
            for &m in PI_MISTAKES {
                let v =
                    scalar(&loss_pi_variant(&fx.nets, b, noise, ALPHA, Some(m)).unwrap()).unwrap();
                assert!(!report::close(v, want, 1e-3, 1e-5), "{m:?} on {name}");
            }
        }
    }

    #[test]
    fn the_large_case_is_finite_in_the_reference_and_not_in_the_direct_form() {
        let cases = sample_cases(0);
        let large = cases.iter().find(|c| c.large).unwrap();
        let (_, want) = large.values(None);
        assert!(want.iter().all(|v| v.is_finite()));
        let (_, direct) = large.values(Some(Mistake::UnstableCorrection));
        assert!(direct.iter().any(|v| !v.is_finite()));
    }
}
