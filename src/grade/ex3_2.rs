//! Grader of exercise 3.2: GAE-lambda advantages and value targets (the on-policy buffer's
//! finish-path step).
//!
//! The learner writes
//!
//! - `finish_path(path, gamma, lam)`: for one path (the rewards and values of its steps, how it
//!   ended, and V(s_T) of the state after its last step) the GAE-lambda advantages and the value
//!   targets:
//!
//!   last = 0 if the path ended in a terminal state, else V(s_T) (a time limit or the end of the
//!   epoch cut it: the future it did not see is estimated by the critic);
//!   delta_t = r_t + gamma V(s_{t+1}) - V(s_t) with V(s_T) = last;
//!   A_t = sum_l (gamma lam)^l delta_{t+l};  R_t = sum_l gamma^l r_{t+l} + gamma^(T-t) last;
//!
//! - `normalize_advantages(adv)`: over the whole buffer, (A - mean) / (std + 1e-8).
//!
//! Both are compared with references computed here in f64 from those equations, on paths of
//! several lengths and each kind of end, with several gamma and lambda (0 and 1 included) and
//! seeds; the reference agrees with the project's rollout buffer (tested in
//! `tests/exercises_track_a.rs`). On a mismatch the grader evaluates the common mistakes and
//! names the one the output agrees with. The standard deviation may be the population one (as
//! the algorithms use) or the sample one.
//!
//! Then (not with `quick`) PPO trains on CartPole-v1 with both functions in its buffer (the
//! algorithm's `finish_path` and `normalize` hooks; see [`super::onpolicy_stage`]): a path whose
//! bootstrap value is 0 is handed over as `Terminated`, any other as `EpochCut` with that
//! value. The mean AverageEpRet of the last 5 epochs must be above the stage's bar.

use rand::Rng;

use super::events::{Outcome, Reporter};
use super::report::{self, format_num, short_list, Request};

pub const TITLE: &str = "GAE-lambda advantages and value targets";

/// How a path ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathEnd {
    /// The last step reached a terminal state (the pole fell): nothing comes after it.
    Terminated,
    /// The environment's time limit cut the episode; the state after it was not terminal.
    TimeLimit,
    /// The epoch's steps ran out in the middle of an episode.
    EpochCut,
}

/// One path of the buffer.
#[derive(Clone, Copy, Debug)]
pub struct Path<'a> {
    /// r_0 .. r_{T-1}.
    pub rews: &'a [f32],
    /// V(s_0) .. V(s_{T-1}), the critic's values of the states the steps started from.
    pub vals: &'a [f32],
    pub end: PathEnd,
    /// V(s_T): the critic's value of the state reached after the last step (whatever the end).
    pub v_last: f32,
}

/// The exercise binary's `main`: grade the two functions and exit.
pub fn serve<F, N>(finish_path: F, normalize_advantages: N) -> !
where
    F: Fn(&Path, f32, f32) -> (Vec<f32>, Vec<f32>) + Clone + Send + Sync + 'static,
    N: Fn(&[f32]) -> Vec<f32> + Clone + Send + Sync + 'static,
{
    report::serve("3.2", |req, r| {
        grade(&finish_path, &normalize_advantages, req, r)
    })
}

// ---------------------------------------------------------------------------------------------
// The reference and the mistakes
// ---------------------------------------------------------------------------------------------

/// A path owned, with its discounts.
#[derive(Clone, Debug)]
pub struct Case {
    pub rews: Vec<f32>,
    pub vals: Vec<f32>,
    pub end: PathEnd,
    pub v_last: f32,
    pub gamma: f32,
    pub lam: f32,
}

impl Case {
    pub fn path(&self) -> Path<'_> {
        Path {
            rews: &self.rews,
            vals: &self.vals,
            end: self.end,
            v_last: self.v_last,
        }
    }

    pub fn name(&self) -> String {
        let end = match self.end {
            PathEnd::Terminated => "ends in a terminal state",
            PathEnd::TimeLimit => "cut by the time limit",
            PathEnd::EpochCut => "cut by the end of the epoch",
        };
        format!(
            "path of {} steps {end}, gamma {}, lambda {}",
            self.rews.len(),
            self.gamma,
            self.lam
        )
    }

    pub fn tol(&self) -> f64 {
        let s: f64 = self
            .rews
            .iter()
            .chain(&self.vals)
            .map(|v| v.abs() as f64)
            .sum::<f64>()
            + self.v_last.abs() as f64;
        1e-5 + 1e-5 * s
    }
}

/// How a variant computes; `REFERENCE` is the right way.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Variant {
    /// Bootstrap on cuts / on terminal states.
    boot_cut: bool,
    boot_terminal: bool,
    /// The discount in delta's gamma V(s'): `None` drops V(s') altogether.
    delta_next: Option<Next>,
    /// The discount of the advantages' sum.
    adv_discount: Disc,
    /// Normalised per path.
    per_path_norm: bool,
    ret: Ret,
    ret_boot: RetBoot,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Next {
    Gamma,
    Lambda,
    One,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Disc {
    GammaLambda,
    Gamma,
    Lambda,
    /// A = delta (no sum).
    Zero,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Ret {
    Gamma,
    Lambda,
    One,
    GammaLambda,
    AdvPlusValue,
}

/// How the value targets bootstrap, apart from the advantages.
#[derive(Clone, Copy, Debug, PartialEq)]
enum RetBoot {
    /// As the advantages do.
    Same,
    /// Never.
    Never,
    /// Also at terminal states.
    Always,
}

const REFERENCE: Variant = Variant {
    boot_cut: true,
    boot_terminal: false,
    delta_next: Some(Next::Gamma),
    adv_discount: Disc::GammaLambda,
    per_path_norm: false,
    ret: Ret::Gamma,
    ret_boot: RetBoot::Same,
};

/// The common mistakes the grader recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    LambdaGammaSwapped,
    NoBootstrapOnTruncation,
    BootstrapsTerminal,
    DeltaWithoutGamma,
    DeltaWithoutNextValue,
    SumDiscountedByGammaOnly,
    SumDiscountedByLambdaOnly,
    AdvantageIsDelta,
    NormalisedPerEpisode,
    TargetsNotBootstrapped,
    TargetsBootstrapTerminal,
    TargetsAreLambdaReturns,
    TargetsUndiscounted,
    TargetsDiscountedByGammaLambda,
    NotNormalised,
    OnlyCentred,
    OnlyScaled,
    DividedByVariance,
}

impl Mistake {
    pub fn message(self) -> &'static str {
        match self {
            Mistake::LambdaGammaSwapped => "lambda and gamma are swapped: the TD residual discounts the next value by gamma (delta_t = r_t + gamma V(s_{t+1}) - V(s_t)); lambda only enters the sum of the residuals, whose discount is gamma * lambda.",
            Mistake::NoBootstrapOnTruncation => "a path cut by the time limit or by the end of the epoch is treated as if it had ended in a terminal state: its last step needs V(s_T), the critic's estimate of the rewards it did not get to see. Use last = v_last unless path.end is PathEnd::Terminated.",
            Mistake::BootstrapsTerminal => "a terminal state is bootstrapped: after a terminal state no reward can come, so its value is 0, whatever the critic says. Use last = 0 when path.end is PathEnd::Terminated, and v_last only for TimeLimit and EpochCut.",
            Mistake::DeltaWithoutGamma => "the TD residual is missing its gamma: delta_t = r_t + gamma V(s_{t+1}) - V(s_t), and your residual adds V(s_{t+1}) undiscounted.",
            Mistake::DeltaWithoutNextValue => "the TD residual has no gamma V(s_{t+1}) at all: delta_t = r_t + gamma V(s_{t+1}) - V(s_t), with V(s_T) = last for the path's last step.",
            Mistake::SumDiscountedByGammaOnly => "the residuals are summed with discount gamma alone, which makes every advantage R_t - V(s_t) (GAE with lambda = 1, the noisiest estimate): GAE discounts them by gamma * lambda (A_t = sum_l (gamma lambda)^l delta_{t+l}).",
            Mistake::SumDiscountedByLambdaOnly => "the residuals are summed with discount lambda alone: GAE discounts them by gamma * lambda (A_t = sum_l (gamma lambda)^l delta_{t+l}).",
            Mistake::AdvantageIsDelta => "each advantage is that step's TD residual alone (as if lambda were 0): GAE sums the residuals still to come, A_t = sum_l (gamma lambda)^l delta_{t+l}.",
            Mistake::NormalisedPerEpisode => "the advantages of each path are normalised on their own (mean 0 and std 1 per episode). finish_path returns them as they are; normalize_advantages normalises them once, over the whole buffer, so that episodes with better outcomes keep larger advantages.",
            Mistake::TargetsNotBootstrapped => "the advantages bootstrap correctly but the value targets do not: on a path cut by the time limit or the epoch's end, R_t also needs gamma^(T-t) V(s_T) (discount_cumsum of the rewards with last appended, then drop the last entry).",
            Mistake::TargetsBootstrapTerminal => "the value targets bootstrap a terminal state: after it nothing comes, so R_t is the discounted sum of the path's rewards alone.",
            Mistake::TargetsAreLambdaReturns => "the value targets are A_t + V(s_t) (the lambda-return). This exercise, like the project's buffer, uses the discounted reward-to-go R_t = sum_l gamma^l r_{t+l} + gamma^(T-t) last.",
            Mistake::TargetsUndiscounted => "the value targets are undiscounted: R_t = sum_l gamma^l r_{t+l} + gamma^(T-t) last, discounted by gamma.",
            Mistake::TargetsDiscountedByGammaLambda => "the value targets are discounted by gamma * lambda: lambda belongs to the advantages only; R_t is discounted by gamma.",
            Mistake::NotNormalised => "normalize_advantages returns the advantages unchanged: subtract their mean and divide by their standard deviation (plus 1e-8), over the whole buffer.",
            Mistake::OnlyCentred => "the advantages are centred but not scaled: after subtracting the mean, divide by the standard deviation (plus 1e-8).",
            Mistake::OnlyScaled => "the advantages are divided by their standard deviation but not centred: subtract their mean first.",
            Mistake::DividedByVariance => "the advantages are divided by their variance: divide by the standard deviation, its square root.",
        }
    }
}

fn path_mistakes() -> Vec<(Mistake, Variant)> {
    let v = |f: fn(&mut Variant)| {
        let mut x = REFERENCE;
        f(&mut x);
        x
    };
    vec![
        (Mistake::NoBootstrapOnTruncation, v(|x| x.boot_cut = false)),
        (Mistake::BootstrapsTerminal, v(|x| x.boot_terminal = true)),
        (
            Mistake::LambdaGammaSwapped,
            v(|x| {
                x.delta_next = Some(Next::Lambda);
                x.ret = Ret::Lambda;
            }),
        ),
        (
            Mistake::DeltaWithoutGamma,
            v(|x| x.delta_next = Some(Next::One)),
        ),
        (Mistake::DeltaWithoutNextValue, v(|x| x.delta_next = None)),
        (
            Mistake::SumDiscountedByGammaOnly,
            v(|x| x.adv_discount = Disc::Gamma),
        ),
        (
            Mistake::SumDiscountedByLambdaOnly,
            v(|x| x.adv_discount = Disc::Lambda),
        ),
        (
            Mistake::AdvantageIsDelta,
            v(|x| x.adv_discount = Disc::Zero),
        ),
        (Mistake::NormalisedPerEpisode, v(|x| x.per_path_norm = true)),
        (
            Mistake::TargetsNotBootstrapped,
            v(|x| x.ret_boot = RetBoot::Never),
        ),
        (
            Mistake::TargetsBootstrapTerminal,
            v(|x| x.ret_boot = RetBoot::Always),
        ),
        (
            Mistake::TargetsAreLambdaReturns,
            v(|x| x.ret = Ret::AdvPlusValue),
        ),
        (Mistake::TargetsUndiscounted, v(|x| x.ret = Ret::One)),
        (
            Mistake::TargetsDiscountedByGammaLambda,
            v(|x| x.ret = Ret::GammaLambda),
        ),
    ]
}

fn cumsum(x: &[f64], g: f64) -> Vec<f64> {
    super::ex0_1::reference_cumsum(x, g)
}

/// (x - mean) / (std + 1e-8), with the population (`ddof` 0) or sample (1) std.
fn normalise(x: &[f64], ddof: usize) -> Vec<f64> {
    let n = x.len() as f64;
    if x.is_empty() {
        return vec![];
    }
    let mean = x.iter().sum::<f64>() / n;
    let ss: f64 = x.iter().map(|v| (v - mean).powi(2)).sum();
    let denom = (n - ddof as f64).max(1.0);
    let std = (ss / denom).sqrt();
    x.iter().map(|v| (v - mean) / (std + 1e-8)).collect()
}

/// The advantages and value targets as `v` computes them, in f64.
fn compute(case: &Case, v: &Variant) -> Outputs {
    let (g, l) = (case.gamma as f64, case.lam as f64);
    let r: Vec<f64> = case.rews.iter().map(|&x| x as f64).collect();
    let vals: Vec<f64> = case.vals.iter().map(|&x| x as f64).collect();
    let n = r.len();
    let boot = match case.end {
        PathEnd::Terminated => v.boot_terminal,
        PathEnd::TimeLimit | PathEnd::EpochCut => v.boot_cut,
    };
    let last = if boot { case.v_last as f64 } else { 0.0 };
    let next = |t: usize| if t + 1 < n { vals[t + 1] } else { last };
    let deltas: Vec<f64> = (0..n)
        .map(|t| {
            let nv = match v.delta_next {
                Some(Next::Gamma) => g * next(t),
                Some(Next::Lambda) => l * next(t),
                Some(Next::One) => next(t),
                None => 0.0,
            };
            r[t] + nv - vals[t]
        })
        .collect();
    let ret_last = match v.ret_boot {
        RetBoot::Same => last,
        RetBoot::Never => 0.0,
        RetBoot::Always => case.v_last as f64,
    };
    let rets_with = |d: f64| {
        let mut x = r.clone();
        x.push(ret_last);
        let mut y = cumsum(&x, d);
        y.pop();
        y
    };
    let mc_ret = rets_with(g);
    let mut adv = match v.adv_discount {
        Disc::GammaLambda => cumsum(&deltas, g * l),
        Disc::Gamma => cumsum(&deltas, g),
        Disc::Lambda => cumsum(&deltas, l),
        Disc::Zero => deltas.clone(),
    };
    let ret = match v.ret {
        Ret::Gamma => mc_ret,
        Ret::Lambda => rets_with(l),
        Ret::One => rets_with(1.0),
        Ret::GammaLambda => rets_with(g * l),
        Ret::AdvPlusValue => (0..n).map(|t| adv[t] + vals[t]).collect(),
    };
    if v.per_path_norm {
        adv = normalise(&adv, 0);
    }
    (adv, ret)
}

/// The advantages and the value targets of one path, in f64.
pub type Outputs = (Vec<f64>, Vec<f64>);

/// The reference advantages (not normalised) and value targets of one path.
pub fn reference(case: &Case) -> Outputs {
    compute(case, &REFERENCE)
}

/// The reference normalisation over a buffer (population std, as the algorithms use).
pub fn reference_normalised(adv: &[f64]) -> Vec<f64> {
    normalise(adv, 0)
}

// ---------------------------------------------------------------------------------------------
// The cases
// ---------------------------------------------------------------------------------------------

fn random_case(n: usize, end: PathEnd, gamma: f32, lam: f32, rng: &mut impl Rng) -> Case {
    let round = |x: f32| (x * 100.0).round() / 100.0;
    Case {
        rews: (0..n)
            .map(|_| round(rng.random_range(0.0f32..2.0)))
            .collect(),
        vals: (0..n)
            .map(|_| round(rng.random_range(-1.0f32..6.0)))
            .collect(),
        end,
        v_last: round(rng.random_range(2.0f32..8.0)),
        gamma,
        lam,
    }
}

/// The paths of stage 1: short ones first (easy to read), every kind of end, lambda 0 and 1.
pub fn cases(seed: u64) -> Vec<Case> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x2545_F491).wrapping_add(32));
    let mut out = vec![Case {
        rews: vec![1.0, 1.0, 1.0],
        vals: vec![2.0, 1.5, 1.0],
        end: PathEnd::Terminated,
        v_last: 4.0,
        gamma: 0.9,
        lam: 0.5,
    }];
    let mut c = out[0].clone();
    c.end = PathEnd::TimeLimit;
    out.push(c);
    use PathEnd::*;
    for (n, end, g, l) in [
        (6usize, EpochCut, 0.99f32, 0.95f32),
        (1, Terminated, 0.99, 0.95),
        (1, TimeLimit, 0.99, 0.95),
        (12, Terminated, 0.9, 0.0),
        (12, TimeLimit, 0.9, 1.0),
        (30, EpochCut, 0.95, 0.8),
        (200, TimeLimit, 0.99, 0.97),
        (200, Terminated, 0.99, 0.97),
    ] {
        out.push(random_case(n, end, g, l, &mut rng));
    }
    out
}

/// The buffers of stage 2: advantages of several paths one after another.
pub fn norm_cases(seed: u64) -> Vec<Vec<f32>> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x2545_F491).wrapping_add(33));
    let mut out = vec![vec![1.0, 2.0, 3.0, 6.0]];
    for n in [7usize, 50, 1000] {
        let shift = rng.random_range(-3.0f32..3.0);
        let scale = rng.random_range(0.5f32..4.0);
        out.push(
            (0..n)
                .map(|_| shift + scale * rng.random_range(-1.0f32..1.0))
                .collect(),
        );
    }
    // All equal: the std is 0, and the 1e-8 keeps the result finite (all zeros).
    out.push(vec![1.5; 5]);
    out
}

// ---------------------------------------------------------------------------------------------
// Checking
// ---------------------------------------------------------------------------------------------

fn agrees(got: &[f64], want: &[f64], tol: f64) -> bool {
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|(g, w)| report::close(*g, *w, 0.0, tol))
}

fn first_diff(got: &[f64], want: &[f64], tol: f64) -> Option<usize> {
    (0..got.len()).find(|&t| !report::close(got[t], want[t], 0.0, tol))
}

fn check_path<F>(f: &F, case: &Case) -> Result<(), (String, String)>
where
    F: Fn(&Path, f32, f32) -> (Vec<f32>, Vec<f32>),
{
    let (adv, ret) = report::guard(|| f(&case.path(), case.gamma, case.lam))
        .map_err(|m| (format!("finish_path {m}"), String::new()))?;
    let n = case.rews.len();
    if adv.len() != n || ret.len() != n {
        return Err((
            format!(
                "finish_path returned {} advantages and {} value targets for a path of {n} steps: one of each per step.",
                adv.len(),
                ret.len()
            ),
            String::new(),
        ));
    }
    let adv: Vec<f64> = adv.iter().map(|&v| v as f64).collect();
    let ret: Vec<f64> = ret.iter().map(|&v| v as f64).collect();
    let (want_a, want_r) = reference(case);
    let tol = case.tol();
    let adv_ok = agrees(&adv, &want_a, tol);
    let ret_ok = agrees(&ret, &want_r, tol);
    if adv_ok && ret_ok {
        return Ok(());
    }
    // The stub (all zeros) first: on a one-step path some mistakes give zeros too.
    let all_zero = adv.iter().chain(&ret).all(|v| *v == 0.0);
    let variants = if all_zero {
        Vec::new()
    } else {
        mistake_outputs(case)
    };
    let mtol = tol.max(1e-4);
    // Both outputs agreeing with one mistake first; then the advantages alone, then the targets.
    let named = variants
        .iter()
        .find(|(_, (a, r))| agrees(&adv, a, mtol) && agrees(&ret, r, mtol))
        .or_else(|| {
            variants
                .iter()
                .find(|(_, (a, _))| !adv_ok && agrees(&adv, a, mtol) && !agrees(a, &want_a, mtol))
        })
        .or_else(|| {
            variants
                .iter()
                .find(|(_, (a, r))| adv_ok && agrees(a, &want_a, mtol) && agrees(&ret, r, mtol))
        });
    let (what, got, want) = if adv_ok {
        ("value targets", &ret, &want_r)
    } else {
        ("advantages", &adv, &want_a)
    };
    let t0 = first_diff(got, want, tol).unwrap_or(0);
    let summary = match named {
        Some((m, _)) => format!("Looks like {}", m.message()),
        None if all_zero => "Every advantage and value target is 0: is finish_path still the stub? Replace the placeholder under YOUR CODE HERE.".to_string(),
        None if adv.iter().chain(&ret).any(|v| !v.is_finite()) => "Some values are NaN or infinite.".to_string(),
        None => format!(
            "The {what} differ; at t = {t0}: expected {}, got {}",
            format_num(want[t0]),
            format_num(got[t0])
        ),
    };
    let lo = t0.saturating_sub(1);
    let hi = (lo + 5).min(n);
    let f = |v: &[f32]| v[lo..hi].iter().map(|&x| x as f64).collect::<Vec<_>>();
    let detail = format!(
        "At steps {lo}..{}: rewards {}, values {}; v_last {}\n  {what}: expected {}\n  {:width$}  got      {}",
        hi - 1,
        short_list(&f(&case.rews), 5),
        short_list(&f(&case.vals), 5),
        format_num(case.v_last as f64),
        short_list(&want[lo..hi], 5),
        "",
        short_list(&got[lo..hi], 5),
        width = what.len()
    );
    Err((summary, detail))
}

fn check_norm<N>(f: &N, adv: &[f32]) -> Result<(), String>
where
    N: Fn(&[f32]) -> Vec<f32>,
{
    let got = report::guard(|| f(adv)).map_err(|m| format!("normalize_advantages {m}"))?;
    if got.len() != adv.len() {
        return Err(format!(
            "normalize_advantages returned {} values for {}: one per advantage.",
            got.len(),
            adv.len()
        ));
    }
    let got: Vec<f64> = got.iter().map(|&v| v as f64).collect();
    let x: Vec<f64> = adv.iter().map(|&v| v as f64).collect();
    let tol = 1e-4;
    if got.iter().any(|v| !v.is_finite()) {
        return Err("Some values are NaN or infinite: when all advantages are equal their std is 0; add 1e-8 to it before dividing.".into());
    }
    if agrees(&got, &normalise(&x, 0), tol) || agrees(&got, &normalise(&x, 1), tol) {
        return Ok(());
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    let var1 = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0);
    let mistakes: Vec<(Mistake, Vec<Vec<f64>>)> = vec![
        (Mistake::NotNormalised, vec![x.clone()]),
        (
            Mistake::OnlyCentred,
            vec![x.iter().map(|v| v - mean).collect()],
        ),
        (
            Mistake::OnlyScaled,
            [var, var1]
                .iter()
                .map(|s| x.iter().map(|v| v / (s.sqrt() + 1e-8)).collect())
                .collect(),
        ),
        (
            Mistake::DividedByVariance,
            [var, var1]
                .iter()
                .map(|s| x.iter().map(|v| (v - mean) / (s + 1e-8)).collect())
                .collect(),
        ),
    ];
    for (m, vs) in mistakes {
        if vs.iter().any(|v| agrees(&got, v, tol)) {
            return Err(format!("Looks like {}", m.message()));
        }
    }
    if got.iter().all(|v| *v == 0.0) {
        return Err("Every value is 0: is normalize_advantages still the stub?".into());
    }
    let want = normalise(&x, 0);
    let t0 = first_diff(&got, &want, tol).unwrap_or(0);
    Err(format!(
        "At index {t0}: expected {}, got {} ((A - mean) / (std + 1e-8) over the whole buffer).",
        format_num(want[t0]),
        format_num(got[t0])
    ))
}

/// Grade the learner's two functions.
pub fn grade<F, N>(
    finish_path: &F,
    normalize_advantages: &N,
    req: &Request,
    r: &Reporter,
) -> Outcome
where
    F: Fn(&Path, f32, f32) -> (Vec<f32>, Vec<f32>) + Clone + Send + Sync + 'static,
    N: Fn(&[f32]) -> Vec<f32> + Clone + Send + Sync + 'static,
{
    r.section("finish_path: GAE-lambda advantages and value targets of one path");
    let cs = cases(req.seed);
    let mut failed = 0;
    let mut first = None;
    for case in &cs {
        match check_path(finish_path, case) {
            Ok(()) => {
                r.pass(case.name(), "");
            }
            Err((summary, detail)) => {
                failed += 1;
                let full = if first.is_none() && !detail.is_empty() {
                    format!("{summary}\n{detail}")
                } else {
                    summary.clone()
                };
                r.fail(case.name(), full);
                first.get_or_insert(summary);
            }
        }
    }
    if let Some(s) = first {
        return Outcome::fail(format!(
            "finish_path: {failed} of {} paths differ from the reference. {s}",
            cs.len()
        ));
    }
    r.section("normalize_advantages over a whole buffer");
    let ns = norm_cases(req.seed);
    let mut failed = 0;
    let mut first = None;
    for adv in &ns {
        let name = if adv.len() == 5 && adv.iter().all(|v| *v == adv[0]) {
            "5 equal advantages (std 0)".to_string()
        } else {
            format!("{} advantages", adv.len())
        };
        match check_norm(normalize_advantages, adv) {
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
    if let Some(s) = first {
        return Outcome::fail(format!(
            "normalize_advantages: {failed} of {} buffers differ from the reference. {s}",
            ns.len()
        ));
    }
    let checked = format!(
        "finish_path matches the reference on all {} paths and normalize_advantages on all {} buffers",
        cs.len(),
        ns.len()
    );
    if req.quick {
        return Outcome::pass(format!("{checked} (the learning run was skipped)."));
    }
    let what = "finish_path and normalize_advantages";
    super::onpolicy_stage::announce(what, req, r);
    // The buffer hands over (rewards, values with the bootstrap value appended): 0 after a
    // terminal state, the critic's V(s_T) when a time limit or the epoch's end cut the path.
    // (The algorithm's hooks take owned functions: a copy of each of the learner's.)
    let (fp, na) = (finish_path.clone(), normalize_advantages.clone());
    let finish = move |rews: &[f32], vals: &[f32], gamma: f32, lam: f32| {
        let n = rews.len();
        let v_last = vals.get(n).copied().unwrap_or(0.0);
        let path = Path {
            rews,
            vals: &vals[..n.min(vals.len())],
            end: if v_last == 0.0 {
                PathEnd::Terminated
            } else {
                PathEnd::EpochCut
            },
            v_last,
        };
        fp(&path, gamma, lam)
    };
    let normalize = move |adv: &[f32]| na(adv);
    let hooks = crate::algos::ppo::PpoHooks {
        on_policy: crate::algos::rollout::OnPolicyHooks {
            finish_path: Some(&finish),
            normalize: Some(&normalize),
            ..Default::default()
        },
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

/// What every named mistake of `finish_path` gives on `case`.
pub fn mistake_outputs(case: &Case) -> Vec<(Mistake, Outputs)> {
    path_mistakes()
        .into_iter()
        .map(|(m, v)| (m, compute(case, &v)))
        .collect()
}
