//! Grader of exercise 3.4: TRPO's step.
//!
//! The learner writes `conjugate_gradient` (solve A x = b using only products A v) and
//! `trpo_step`, which, on a [`TrpoProblem`], computes x ~ (H + damping I)^-1 g by conjugate
//! gradient on the Fisher-vector product, the step size alpha = sqrt(2 delta / x^T H x), and the
//! backtracking line search theta_j = theta_old + coeff^j alpha x that accepts the first j whose
//! KL is at most delta and whose surrogate improves (or restores theta_old when none does).
//!
//! Everything here is float64 and exact: the policy of the checks is a softmax policy with
//! linear logits on a fixed batch (states, actions drawn from the old policy, advantages), whose
//! surrogate, gradient, mean KL and Fisher matrix (the Hessian of the mean KL at theta_old) are
//! computed in closed form. The grader records every parameter vector the learner's step tries.
//!
//! 1. `conjugate_gradient` on symmetric positive definite systems of several sizes, with as many
//!    iterations as unknowns (the exact solution) and with fewer (the CG iterate is unique, so
//!    every correct CG gives the same one).
//! 2. `trpo_step` on three problems per seed: one whose full step is accepted, one that needs
//!    backtracking, one whose line search fails. On a mismatch the grader runs deliberately
//!    wrong steps on the same problem and names the one whose result the learner's agrees with.
//! 3. A learning stage: 15 TRPO steps with the learner's step on a contextual bandit (fresh
//!    samples from the current policy each step); the expected reward must rise and no accepted
//!    step may leave the trust region.

use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::events::{Outcome, Reporter};
use super::report::{self, format_num, short_list, Request};

pub const TITLE: &str = "TRPO's step";

/// The settings of one TRPO step (Spinning Up's names).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepSettings {
    /// The KL limit of the trust region.
    pub delta: f64,
    /// Added to the Fisher matrix: CG solves (H + damping I) x = g.
    pub damping: f64,
    pub cg_iters: usize,
    pub backtrack_iters: usize,
    pub backtrack_coeff: f64,
}

impl Default for StepSettings {
    fn default() -> Self {
        StepSettings {
            delta: 0.01,
            damping: 0.1,
            cg_iters: 10,
            backtrack_iters: 10,
            backtrack_coeff: 0.8,
        }
    }
}

/// What TRPO's step can ask of the policy. The check hands in one of these.
pub trait TrpoProblem {
    /// The policy's parameters now (theta_old before the step moves them).
    fn theta(&self) -> Vec<f64>;
    /// Move the policy to `theta`.
    fn set_theta(&mut self, theta: &[f64]);
    /// g: the gradient of the surrogate advantage at theta_old.
    fn grad(&self) -> Vec<f64>;
    /// H v: the Fisher matrix (the Hessian of the mean KL at theta_old) times v, no damping.
    fn fisher_vector_product(&self, v: &[f64]) -> Vec<f64>;
    /// The surrogate advantage L(theta_old, theta) = mean(pi_theta / pi_old * A) at the current
    /// parameters (TRPO maximises it).
    fn surrogate(&self) -> f64;
    /// The mean KL(pi_old || pi_theta) at the current parameters.
    fn kl(&self) -> f64;
}

/// The exercise binary's `main`: grade the learner's two functions and exit.
pub fn serve<C, S>(cg: C, step: S) -> !
where
    C: Fn(&dyn Fn(&[f64]) -> Vec<f64>, &[f64], usize) -> Vec<f64>,
    S: Fn(&mut dyn TrpoProblem, &StepSettings) -> Option<usize>,
{
    report::serve("3.4", |req, r| grade(&cg, &step, req, r))
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

// ---------------------------------------------------------------------------------------------
// The softmax policy problem
// ---------------------------------------------------------------------------------------------

/// The advantage of an action: `adv_fn(state, action, pi_old(.|state))`.
pub type AdvantageFn = dyn Fn(&[f64], usize, &[f64]) -> f64;

/// A softmax policy with logits W [1, s]: `k` actions, `d` features plus a bias.
#[derive(Clone)]
pub struct SoftmaxProblem {
    k: usize,
    d1: usize,
    states: Vec<Vec<f64>>,
    actions: Vec<usize>,
    adv: Vec<f64>,
    theta_old: Vec<f64>,
    p_old: Vec<Vec<f64>>,
    theta: Vec<f64>,
    /// Every parameter vector set by the step, in order.
    pub tried: Vec<Vec<f64>>,
}

fn softmax(logits: &[f64]) -> Vec<f64> {
    let m = logits.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = logits.iter().map(|l| (l - m).exp()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|x| x / s).collect()
}

impl SoftmaxProblem {
    fn probs(&self, theta: &[f64], s: &[f64]) -> Vec<f64> {
        let logits: Vec<f64> = (0..self.k)
            .map(|a| dot(&theta[a * self.d1..(a + 1) * self.d1], s))
            .collect();
        softmax(&logits)
    }

    /// A problem with `n` states of `d` features scaled by `scale`, actions sampled from the
    /// policy at theta_old, and advantages `adv_fn(state, action, pi_old(.|state))` plus noise.
    pub fn new(
        n: usize,
        k: usize,
        d: usize,
        scale: f64,
        theta_old: Vec<f64>,
        adv_fn: &AdvantageFn,
        rng: &mut impl Rng,
    ) -> SoftmaxProblem {
        let d1 = d + 1;
        let mut p = SoftmaxProblem {
            k,
            d1,
            states: Vec::new(),
            actions: Vec::new(),
            adv: Vec::new(),
            theta: theta_old.clone(),
            theta_old,
            p_old: Vec::new(),
            tried: Vec::new(),
        };
        for _ in 0..n {
            let mut s: Vec<f64> = (0..d)
                .map(|_| {
                    let z: f64 = StandardNormal.sample(rng);
                    scale * z
                })
                .collect();
            s.push(1.0);
            let probs = p.probs(&p.theta_old, &s);
            let u: f64 = rng.random();
            let mut acc = 0.0;
            let mut a = k - 1;
            for (i, pi) in probs.iter().enumerate() {
                acc += pi;
                if u < acc {
                    a = i;
                    break;
                }
            }
            let z: f64 = StandardNormal.sample(rng);
            p.adv.push(adv_fn(&s, a, &probs) + 0.3 * z);
            p.actions.push(a);
            p.p_old.push(probs);
            p.states.push(s);
        }
        p
    }

    /// A random problem of the checks.
    pub fn random(n: usize, k: usize, d: usize, scale: f64, rng: &mut impl Rng) -> SoftmaxProblem {
        let theta: Vec<f64> = (0..k * (d + 1))
            .map(|_| rng.random_range(-0.5..0.5))
            .collect();
        let w: Vec<f64> = (0..k * (d + 1))
            .map(|_| StandardNormal.sample(&mut *rng))
            .collect();
        let d1 = d + 1;
        let adv = move |s: &[f64], a: usize, _: &[f64]| dot(&w[a * d1..(a + 1) * d1], s);
        SoftmaxProblem::new(n, k, d, scale, theta, &adv, rng)
    }

    /// A confident old policy (large logits) whose advantages favour its rare actions: the
    /// natural-gradient step raises rare actions' logits, where the true KL grows faster than
    /// its quadratic model, so the full step of a large delta leaves the trust region.
    pub fn confident(n: usize, k: usize, d: usize, rng: &mut impl Rng) -> SoftmaxProblem {
        let theta: Vec<f64> = (0..k * (d + 1))
            .map(|_| rng.random_range(-2.0..2.0))
            .collect();
        let adv = |_: &[f64], a: usize, p: &[f64]| if p[a] < 0.3 { 1.0 } else { -0.3 };
        SoftmaxProblem::new(n, k, d, 1.0, theta, &adv, rng)
    }

    pub fn theta_old(&self) -> &[f64] {
        &self.theta_old
    }

    /// The current parameters' probabilities of every state.
    fn surrogate_at(&self, theta: &[f64]) -> f64 {
        let n = self.states.len() as f64;
        (0..self.states.len())
            .map(|i| {
                let a = self.actions[i];
                self.probs(theta, &self.states[i])[a] / self.p_old[i][a] * self.adv[i]
            })
            .sum::<f64>()
            / n
    }

    fn kl_at(&self, theta: &[f64]) -> f64 {
        let n = self.states.len() as f64;
        (0..self.states.len())
            .map(|i| {
                let p = self.probs(theta, &self.states[i]);
                self.p_old[i]
                    .iter()
                    .zip(&p)
                    .map(|(po, pn)| po * (po.ln() - pn.ln()))
                    .sum::<f64>()
            })
            .sum::<f64>()
            / n
    }
}

impl TrpoProblem for SoftmaxProblem {
    fn theta(&self) -> Vec<f64> {
        self.theta.clone()
    }
    fn set_theta(&mut self, theta: &[f64]) {
        self.theta = theta.to_vec();
        self.tried.push(theta.to_vec());
    }
    fn grad(&self) -> Vec<f64> {
        // d/dW_a ratio at theta_old = (1[a = a_i] - p_a) s.
        let n = self.states.len() as f64;
        let mut g = vec![0.0; self.theta.len()];
        for i in 0..self.states.len() {
            for a in 0..self.k {
                let e = if a == self.actions[i] { 1.0 } else { 0.0 };
                let c = self.adv[i] * (e - self.p_old[i][a]) / n;
                for j in 0..self.d1 {
                    g[a * self.d1 + j] += c * self.states[i][j];
                }
            }
        }
        g
    }
    fn fisher_vector_product(&self, v: &[f64]) -> Vec<f64> {
        // H = mean_i J_i^T (diag p - p p^T) J_i with J_i v = V s_i.
        let n = self.states.len() as f64;
        let mut out = vec![0.0; v.len().min(self.theta.len())];
        if v.len() != self.theta.len() {
            return out;
        }
        for i in 0..self.states.len() {
            let s = &self.states[i];
            let p = &self.p_old[i];
            let u: Vec<f64> = (0..self.k)
                .map(|a| dot(&v[a * self.d1..(a + 1) * self.d1], s))
                .collect();
            let pu = dot(p, &u);
            for a in 0..self.k {
                let w = p[a] * (u[a] - pu) / n;
                for j in 0..self.d1 {
                    out[a * self.d1 + j] += w * s[j];
                }
            }
        }
        out
    }
    fn surrogate(&self) -> f64 {
        self.surrogate_at(&self.theta)
    }
    fn kl(&self) -> f64 {
        self.kl_at(&self.theta)
    }
}

// ---------------------------------------------------------------------------------------------
// The reference and its wrong variants
// ---------------------------------------------------------------------------------------------

/// The mistakes the grader recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    /// CG: r <- r + alpha A p.
    ResidualSign,
    /// CG: beta = r_old.r_old / r_new.r_new.
    BetaInverted,
    /// CG: p <- r (steepest descent).
    DirectionNotConjugate,
    NoDamping,
    /// alpha = sqrt(delta).
    SqrtDelta,
    /// alpha = sqrt(delta / xHx).
    MissingTwo,
    /// alpha = 2 delta / xHx.
    MissingSqrt,
    NoKlCheck,
    /// theta_j = theta_{j-1} + coeff^j alpha x.
    WrongBase,
    /// theta_j = coeff^j (theta_old + alpha x).
    ScaledParameters,
    NotRestored,
    Downhill,
}

impl Mistake {
    pub const CG: &'static [Mistake] = &[
        Mistake::ResidualSign,
        Mistake::BetaInverted,
        Mistake::DirectionNotConjugate,
    ];
    pub const STEP: &'static [Mistake] = &[
        Mistake::NoDamping,
        Mistake::SqrtDelta,
        Mistake::MissingTwo,
        Mistake::MissingSqrt,
        Mistake::NoKlCheck,
        Mistake::WrongBase,
        Mistake::ScaledParameters,
        Mistake::NotRestored,
        Mistake::Downhill,
    ];

    pub fn message(self) -> &'static str {
        match self {
            Mistake::ResidualSign => "the residual update has the wrong sign: after x <- x + alpha p, the residual r = b - A x becomes r - alpha A p, not r + alpha A p.",
            Mistake::BetaInverted => "beta is upside down: the new direction is p <- r + beta p with beta = (r_new . r_new) / (r_old . r_old), the new residual's squared norm over the old one's.",
            Mistake::DirectionNotConjugate => "the search direction is just the residual (p <- r): that is steepest descent, which needs many more steps. Conjugate gradient keeps p <- r + beta p, beta = (r_new . r_new) / (r_old . r_old).",
            Mistake::NoDamping => "the damping is missing: CG must solve (H + damping I) x = g, so the product you give it is H v + damping * v. Without it a nearly singular Fisher matrix makes x huge.",
            Mistake::SqrtDelta => "the step is scaled by sqrt(delta): the quadratic model of the KL, 1/2 (alpha x)^T H (alpha x) = delta, gives alpha = sqrt(2 delta / (x^T H x)), which depends on x.",
            Mistake::MissingTwo => "the step size is sqrt(delta / x^T H x), missing the 2: the KL's quadratic model has a 1/2, so 1/2 alpha^2 x^T H x = delta gives alpha = sqrt(2 delta / x^T H x).",
            Mistake::MissingSqrt => "the step size is 2 delta / x^T H x, without the square root: alpha = sqrt(2 delta / (x^T H x)).",
            Mistake::NoKlCheck => "a step was accepted without checking the KL: the line search must reject any theta_j whose mean KL(pi_old || pi_theta) is above delta, even when the surrogate improves (the quadratic model of the KL is only an approximation).",
            Mistake::WrongBase => "the backtracking starts from the wrong parameters: each try must be theta_old + coeff^j alpha x from the ORIGINAL theta_old, but yours adds the step to the parameters of the previous try.",
            Mistake::ScaledParameters => "the backtracking shrinks the parameters, not the step: try theta_old + coeff^j alpha x, not coeff^j (theta_old + alpha x).",
            Mistake::NotRestored => "when no step passes the line search, the parameters stay at the last try: put theta_old back (and return None).",
            Mistake::Downhill => "the step goes downhill: x = H^-1 g points up the surrogate, which TRPO maximises, so theta = theta_old + alpha x (with a plus).",
        }
    }
}

/// Conjugate gradient, correct or with one mistake.
fn cg_variant(
    avp: &dyn Fn(&[f64]) -> Vec<f64>,
    b: &[f64],
    iters: usize,
    m: Option<Mistake>,
) -> Vec<f64> {
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut p = b.to_vec();
    let mut rr = dot(&r, &r);
    for _ in 0..iters {
        if rr < 1e-30 {
            break;
        }
        let z = avp(&p);
        let alpha = rr / dot(&p, &z);
        for i in 0..x.len() {
            x[i] += alpha * p[i];
            if m == Some(Mistake::ResidualSign) {
                r[i] += alpha * z[i];
            } else {
                r[i] -= alpha * z[i];
            }
        }
        let rr_new = dot(&r, &r);
        let beta = match m {
            Some(Mistake::BetaInverted) => rr / rr_new,
            Some(Mistake::DirectionNotConjugate) => 0.0,
            _ => rr_new / rr,
        };
        for i in 0..p.len() {
            p[i] = r[i] + beta * p[i];
        }
        rr = rr_new;
    }
    x
}

/// The reference conjugate gradient.
pub fn reference_cg(avp: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64], iters: usize) -> Vec<f64> {
    cg_variant(avp, b, iters, None)
}

/// TRPO's step, correct or with one mistake. `undamped_xhx` computes x^T H x without the
/// damping (both are accepted as right).
fn step_variant(
    p: &mut SoftmaxProblem,
    s: &StepSettings,
    m: Option<Mistake>,
    undamped_xhx: bool,
) -> Option<usize> {
    use Mistake::*;
    let theta_old = p.theta();
    let g = p.grad();
    let damping = if m == Some(NoDamping) { 0.0 } else { s.damping };
    let x = {
        let pp = p.clone();
        let hv = move |v: &[f64]| -> Vec<f64> {
            pp.fisher_vector_product(v)
                .iter()
                .zip(v)
                .map(|(h, vi)| h + damping * vi)
                .collect()
        };
        reference_cg(&hv, &g, s.cg_iters)
    };
    let hx = p.fisher_vector_product(&x);
    let xhx = dot(&x, &hx)
        + if undamped_xhx {
            0.0
        } else {
            damping * dot(&x, &x)
        };
    let alpha = match m {
        Some(SqrtDelta) => s.delta.sqrt(),
        Some(MissingTwo) => (s.delta / xhx).sqrt(),
        Some(MissingSqrt) => 2.0 * s.delta / xhx,
        _ => (2.0 * s.delta / xhx).sqrt(),
    };
    let sign = if m == Some(Downhill) { -1.0 } else { 1.0 };
    let surr_old = p.surrogate();
    let mut base = theta_old.clone();
    for j in 0..s.backtrack_iters {
        let c = s.backtrack_coeff.powi(j as i32);
        let theta: Vec<f64> = match m {
            Some(WrongBase) => base
                .iter()
                .zip(&x)
                .map(|(t, xi)| t + c * alpha * xi)
                .collect(),
            Some(ScaledParameters) => theta_old
                .iter()
                .zip(&x)
                .map(|(t, xi)| c * (t + alpha * xi))
                .collect(),
            _ => theta_old
                .iter()
                .zip(&x)
                .map(|(t, xi)| t + sign * c * alpha * xi)
                .collect(),
        };
        p.set_theta(&theta);
        base = theta;
        let kl_ok = m == Some(NoKlCheck) || p.kl() <= s.delta;
        let better = p.surrogate() >= surr_old;
        if kl_ok && better {
            return Some(j);
        }
    }
    if m != Some(NotRestored) {
        p.set_theta(&theta_old);
    }
    None
}

// ---------------------------------------------------------------------------------------------
// Stage 1: conjugate gradient
// ---------------------------------------------------------------------------------------------

/// A symmetric positive definite n x n matrix M^T M / n + c I, and a right-hand side.
fn spd_system(n: usize, c: f64, rng: &mut impl Rng) -> (Vec<Vec<f64>>, Vec<f64>) {
    let m: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..n).map(|_| StandardNormal.sample(&mut *rng)).collect())
        .collect();
    let a: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| {
                    (0..n).map(|k| m[k][i] * m[k][j]).sum::<f64>() / n as f64
                        + if i == j { c } else { 0.0 }
                })
                .collect()
        })
        .collect();
    let b = (0..n).map(|_| StandardNormal.sample(&mut *rng)).collect();
    (a, b)
}

fn check_cg<C>(cg: &C, seed: u64, r: &Reporter) -> Result<(), String>
where
    C: Fn(&dyn Fn(&[f64]) -> Vec<f64>, &[f64], usize) -> Vec<f64>,
{
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(34));
    for (n, iters, c) in [
        (3, 3, 0.5),
        (10, 10, 0.2),
        (12, 4, 0.1),
        (30, 30, 0.5),
        (40, 8, 0.3),
    ] {
        let (a, b) = spd_system(n, c, &mut rng);
        let avp = |v: &[f64]| -> Vec<f64> { a.iter().map(|row| dot(row, v)).collect() };
        let name = format!("conjugate_gradient: {n} unknowns, {iters} iterations");
        let got = report::guard(|| cg(&avp, &b, iters))
            .map_err(|m| format!("{name}: conjugate_gradient {m}"))?;
        let want = reference_cg(&avp, &b, iters);
        let ok_vec = |u: &[f64], v: &[f64]| {
            u.len() == v.len()
                && u.iter()
                    .zip(v)
                    .all(|(x, y)| report::close(*x, *y, 1e-6, 1e-8))
        };
        if ok_vec(&got, &want) {
            r.pass(
                &name,
                if iters == n {
                    "the exact solution"
                } else {
                    "the same CG iterate"
                },
            );
            continue;
        }
        let msg = if got.len() != b.len() {
            format!(
                "x has {} numbers, expected {} (one per unknown).",
                got.len(),
                b.len()
            )
        } else if got.iter().all(|v| *v == 0.0) {
            "x is all zeros: is conjugate_gradient still the stub? Replace the placeholder under YOUR CODE HERE.".to_string()
        } else if let Some(m) = Mistake::CG
            .iter()
            .find(|&&m| ok_vec(&got, &cg_variant(&avp, &b, iters, Some(m))))
        {
            format!("Looks like {}", m.message())
        } else {
            let res: Vec<f64> = avp(&got).iter().zip(&b).map(|(ax, bi)| bi - ax).collect();
            format!(
                "x = {} differs from the reference {}; the residual b - A x of yours has norm {}. Start from x = 0, r = p = b, and take exactly `iters` steps.",
                short_list(&got, 4),
                short_list(&want, 4),
                format_num(dot(&res, &res).sqrt())
            )
        };
        r.fail(&name, msg.clone());
        return Err(format!("{name}: {msg}"));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Stage 2: the step on fixed problems
// ---------------------------------------------------------------------------------------------

/// One fixed problem for the step.
pub struct StepCase {
    pub name: String,
    pub problem: SoftmaxProblem,
    pub settings: StepSettings,
}

/// Three problems: the full step accepted, backtracking needed, the line search failing.
pub fn step_cases(seed: u64) -> Vec<StepCase> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(35));
    let mut out = Vec::new();
    let easy = SoftmaxProblem::random(200, 3, 4, 1.0, &mut rng);
    out.push(StepCase {
        name: "full step accepted (200 states, 3 actions, delta 0.01)".into(),
        problem: easy,
        settings: StepSettings::default(),
    });
    // A problem where the quadratic model of the KL is poor: large features and a large delta.
    // Search for a delta whose full step is rejected and a later one accepted.
    let mut found = None;
    'outer: for _ in 0..4 {
        let prob = SoftmaxProblem::confident(150, 3, 3, &mut rng);
        for delta in [0.5, 1.0, 2.0] {
            let s = StepSettings {
                delta,
                damping: 0.01,
                cg_iters: 10,
                backtrack_iters: 10,
                backtrack_coeff: 0.8,
            };
            let j0 = step_variant(&mut prob.clone(), &s, None, false);
            let j1 = step_variant(&mut prob.clone(), &s, None, true);
            let nokl = step_variant(&mut prob.clone(), &s, Some(Mistake::NoKlCheck), false);
            if matches!(j0, Some(2..=6)) && j0 == j1 && nokl == Some(0) {
                found = Some((prob, s, j0.unwrap_or(0)));
                break 'outer;
            }
        }
    }
    if let Some((prob, s, j)) = found {
        out.push(StepCase {
            name: format!("backtracking needed (large features, delta {})", s.delta),
            problem: prob.clone(),
            settings: s,
        });
        out.push(StepCase {
            name: format!("line search fails (the same problem with {j} backtracking steps)"),
            problem: prob,
            settings: StepSettings {
                backtrack_iters: j,
                ..s
            },
        });
    }
    out
}

fn vec_close(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| report::close(*x, *y, 1e-5, 1e-8))
}

/// The outcome of a step: the returned j and the final parameters.
fn run_step<S>(
    step: &S,
    case: &StepCase,
) -> Result<(Option<usize>, Vec<f64>, SoftmaxProblem), String>
where
    S: Fn(&mut dyn TrpoProblem, &StepSettings) -> Option<usize>,
{
    let mut p = case.problem.clone();
    let j = report::guard(|| step(&mut p, &case.settings)).map_err(|m| format!("trpo_step {m}"))?;
    let theta = p.theta();
    Ok((j, theta, p))
}

fn check_step_case<S>(step: &S, case: &StepCase) -> Result<String, String>
where
    S: Fn(&mut dyn TrpoProblem, &StepSettings) -> Option<usize>,
{
    let (j, theta, p) = run_step(step, case)?;
    let mut refs = Vec::new();
    for undamped in [false, true] {
        let mut q = case.problem.clone();
        let jr = step_variant(&mut q, &case.settings, None, undamped);
        refs.push((jr, q.theta()));
    }
    if refs.iter().any(|(jr, t)| *jr == j && vec_close(&theta, t)) {
        let what = match j {
            Some(j) => format!("accepted at j = {j}"),
            None => "no step accepted, theta_old restored".into(),
        };
        return Ok(what);
    }
    let (jr, tr) = refs[0].clone();
    if p.tried.is_empty() {
        return Err(match jr {
            Some(_) => "the parameters were never changed (no call to set_theta): is trpo_step still the stub? Replace the placeholder under YOUR CODE HERE.".into(),
            None => "the parameters were never changed (no call to set_theta): the line search must try theta_old + coeff^j alpha x and check KL and surrogate at each.".into(),
        });
    }
    for &m in Mistake::STEP {
        let mut q = case.problem.clone();
        let jm = step_variant(&mut q, &case.settings, Some(m), false);
        let tm = q.theta();
        if (jm != jr || !vec_close(&tm, &tr)) && jm == j && vec_close(&theta, &tm) {
            return Err(format!("Looks like {}", m.message()));
        }
    }
    // The first try tells the direction and the step size apart from the line search.
    let mut q = case.problem.clone();
    step_variant(&mut q, &case.settings, None, false);
    let first_ref = &q.tried[0];
    let first = &p.tried[0];
    let old = case.problem.theta_old();
    let d_ref: Vec<f64> = first_ref.iter().zip(old).map(|(a, b)| a - b).collect();
    let d: Vec<f64> = first.iter().zip(old).map(|(a, b)| a - b).collect();
    let norm = |v: &[f64]| dot(v, v).sqrt();
    let cos = dot(&d, &d_ref) / (norm(&d) * norm(&d_ref) + 1e-300);
    let jtxt = |j: Option<usize>| match j {
        Some(j) => format!("j = {j}"),
        None => "None (failed)".into(),
    };
    Err(format!(
        "your step returned {} with theta = {}; the reference returned {} with theta = {}. Your first try moved theta_old by a vector of length {} (the reference {}) at cosine {} to the reference's direction.",
        jtxt(j),
        short_list(&theta, 3),
        jtxt(jr),
        short_list(&tr, 3),
        format_num(norm(&d)),
        format_num(norm(&d_ref)),
        format_num(cos)
    ))
}

// ---------------------------------------------------------------------------------------------
// Stage 3: learning on a contextual bandit
// ---------------------------------------------------------------------------------------------

pub const LEARN_STEPS: usize = 15;

/// Expected reward of the policy theta over fixed evaluation states.
fn expected_reward(theta: &[f64], w: &[f64], states: &[Vec<f64>], k: usize, d1: usize) -> f64 {
    let tmp = SoftmaxProblem {
        k,
        d1,
        states: Vec::new(),
        actions: Vec::new(),
        adv: Vec::new(),
        theta_old: theta.to_vec(),
        p_old: Vec::new(),
        theta: theta.to_vec(),
        tried: Vec::new(),
    };
    states
        .iter()
        .map(|s| {
            let p = tmp.probs(theta, s);
            (0..k)
                .map(|a| p[a] * dot(&w[a * d1..(a + 1) * d1], s))
                .sum::<f64>()
        })
        .sum::<f64>()
        / states.len() as f64
}

fn learn<S>(step: &S, seed: u64, r: &Reporter) -> Result<String, String>
where
    S: Fn(&mut dyn TrpoProblem, &StepSettings) -> Option<usize>,
{
    let (k, d) = (4, 5);
    let d1 = d + 1;
    let mut rng = crate::nn::seeded_rng(seed.wrapping_add(3434));
    let w: Vec<f64> = (0..k * d1)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    let eval: Vec<Vec<f64>> = (0..500)
        .map(|_| {
            let mut s: Vec<f64> = (0..d).map(|_| StandardNormal.sample(&mut rng)).collect();
            s.push(1.0);
            s
        })
        .collect();
    let mut theta = vec![0.0; k * d1];
    let start = expected_reward(&theta, &w, &eval, k, d1);
    let settings = StepSettings::default();
    let mut accepted = 0;
    for it in 0..LEARN_STEPS {
        // Advantages: reward minus the policy's expected reward in that state.
        let wc = w.clone();
        let adv = move |s: &[f64], a: usize, p: &[f64]| {
            let q: Vec<f64> = (0..k).map(|b| dot(&wc[b * d1..(b + 1) * d1], s)).collect();
            q[a] - dot(p, &q)
        };
        let mut prob = SoftmaxProblem::new(400, k, d, 1.0, theta.clone(), &adv, &mut rng);
        let j = report::guard(|| step(&mut prob, &settings))
            .map_err(|m| format!("trpo_step {m} (learning step {it})"))?;
        let kl = prob.kl_at(&prob.theta);
        if kl > settings.delta * (1.0 + 1e-9) {
            return Err(format!("learning step {it}: the step left the policy at a mean KL of {} from the old one, above delta = {}.", format_num(kl), settings.delta));
        }
        if j.is_some() {
            accepted += 1;
        }
        theta = prob.theta();
    }
    let end = expected_reward(&theta, &w, &eval, k, d1);
    let best = {
        // The best possible: the best action in every state.
        eval.iter()
            .map(|s| {
                (0..k)
                    .map(|a| dot(&w[a * d1..(a + 1) * d1], s))
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .sum::<f64>()
            / eval.len() as f64
    };
    let gained = (end - start) / (best - start);
    r.info(format!(
        "expected reward {} -> {} after {LEARN_STEPS} steps ({accepted} accepted); the best policy gets {}",
        format_num(start),
        format_num(end),
        format_num(best)
    ));
    if gained < 0.15 {
        return Err(format!("after {LEARN_STEPS} steps the expected reward went from {} to {} (the best policy gets {}): the steps do not improve the policy enough.", format_num(start), format_num(end), format_num(best)));
    }
    Ok(format!(
        "expected reward {} -> {} ({}% of the way to the best policy)",
        format_num(start),
        format_num(end),
        (gained * 100.0).round()
    ))
}

// ---------------------------------------------------------------------------------------------
// Grading
// ---------------------------------------------------------------------------------------------

pub fn grade<C, S>(cg: &C, step: &S, req: &Request, r: &Reporter) -> Outcome
where
    C: Fn(&dyn Fn(&[f64]) -> Vec<f64>, &[f64], usize) -> Vec<f64>,
    S: Fn(&mut dyn TrpoProblem, &StepSettings) -> Option<usize>,
{
    r.section("Stage 1: conjugate_gradient on symmetric positive definite systems");
    if let Err(msg) = check_cg(cg, req.seed, r) {
        return Outcome::fail(msg);
    }
    r.section("Stage 2: trpo_step on a softmax policy (exact Fisher-vector products, float64)");
    let cases = step_cases(req.seed);
    for case in &cases {
        match check_step_case(step, case) {
            Ok(what) => {
                r.pass(&case.name, what);
            }
            Err(msg) => {
                r.fail(&case.name, msg.clone());
                return Outcome::fail(format!("{}: {msg}", case.name));
            }
        }
    }
    r.section(format!("Stage 3: {LEARN_STEPS} TRPO steps with your trpo_step on a contextual bandit (4 actions, fresh samples each step)"));
    match learn(step, req.seed, r) {
        Ok(msg) => {
            r.pass("learning", msg.clone());
            Outcome::pass(format!("conjugate_gradient and trpo_step match the reference on every check, and TRPO learns with them: {msg}."))
        }
        Err(msg) => {
            r.fail("learning", msg.clone());
            Outcome::fail(msg)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ref_step(p: &mut dyn TrpoProblem, s: &StepSettings) -> Option<usize> {
        // The same algorithm written against the trait.
        let theta_old = p.theta();
        let g = p.grad();
        let x = {
            let hv = |v: &[f64]| -> Vec<f64> {
                p.fisher_vector_product(v)
                    .iter()
                    .zip(v)
                    .map(|(h, vi)| h + s.damping * vi)
                    .collect()
            };
            reference_cg(&hv, &g, s.cg_iters)
        };
        let hx: Vec<f64> = p
            .fisher_vector_product(&x)
            .iter()
            .zip(&x)
            .map(|(h, xi)| h + s.damping * xi)
            .collect();
        let alpha = (2.0 * s.delta / dot(&x, &hx)).sqrt();
        let old = p.surrogate();
        for j in 0..s.backtrack_iters {
            let c = s.backtrack_coeff.powi(j as i32);
            let t: Vec<f64> = theta_old
                .iter()
                .zip(&x)
                .map(|(a, b)| a + c * alpha * b)
                .collect();
            p.set_theta(&t);
            if p.kl() <= s.delta && p.surrogate() >= old {
                return Some(j);
            }
        }
        p.set_theta(&theta_old);
        None
    }

    #[test]
    fn the_reference_passes_on_several_seeds() {
        for seed in 0..4 {
            let (r, events) = Reporter::collecting();
            let out = grade(
                &reference_cg,
                &ref_step,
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
    fn every_seed_has_the_three_kinds_of_step() {
        for seed in 0..6 {
            let cases = step_cases(seed);
            assert_eq!(cases.len(), 3, "seed {seed}");
            let js: Vec<Option<usize>> = cases
                .iter()
                .map(|c| step_variant(&mut c.problem.clone(), &c.settings, None, false))
                .collect();
            assert_eq!(js[0], Some(0), "seed {seed}");
            assert!(matches!(js[1], Some(2..)), "seed {seed}: {js:?}");
            assert_eq!(js[2], None, "seed {seed}");
        }
    }

    #[test]
    fn the_fisher_product_is_the_kl_hessian() {
        // Central second differences of the exact KL along v against v^T H v.
        let mut rng = crate::nn::seeded_rng(1);
        let p = SoftmaxProblem::random(50, 3, 2, 1.0, &mut rng);
        let v: Vec<f64> = (0..9).map(|i| (i as f64 * 0.37).sin()).collect();
        let h = 1e-4;
        let at = |c: f64| {
            let t: Vec<f64> = p.theta_old.iter().zip(&v).map(|(a, b)| a + c * b).collect();
            p.kl_at(&t)
        };
        let second = (at(h) - 2.0 * at(0.0) + at(-h)) / (h * h);
        let vhv = dot(&v, &p.fisher_vector_product(&v));
        assert!(
            (second - vhv).abs() < 1e-4 * vhv.abs().max(1.0),
            "{second} vs {vhv}"
        );
        // And the gradient by finite differences of the surrogate.
        let g = p.grad();
        let e = 1e-6;
        for i in 0..9 {
            let mut tp = p.theta_old.clone();
            tp[i] += e;
            let mut tm = p.theta_old.clone();
            tm[i] -= e;
            let fd = (p.surrogate_at(&tp) - p.surrogate_at(&tm)) / (2.0 * e);
            assert!((fd - g[i]).abs() < 1e-6, "{i}: {fd} vs {}", g[i]);
        }
    }

    #[test]
    fn every_step_mistake_is_named_on_some_case() {
        for seed in 0..3 {
            let cases = step_cases(seed);
            for &m in Mistake::STEP {
                let named = cases.iter().any(|c| {
                    let mut q = c.problem.clone();
                    let jm = step_variant(&mut q, &c.settings, Some(m), false);
                    let mut rq = c.problem.clone();
                    let jr = step_variant(&mut rq, &c.settings, None, false);
                    jm != jr || !vec_close(&q.theta(), &rq.theta())
                });
                assert!(named, "seed {seed}: {m:?} never differs from the reference");
            }
        }
    }
}
