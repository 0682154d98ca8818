//! Grader of exercise 1.1: the log-likelihood of samples under diagonal Gaussians.
//!
//! The learner's `gaussian_likelihood(x, mu, log_std)` is compared with the reference on seeded
//! random batches of several sizes and dimensions, with `log_std` of shape `[dim]` (shared by
//! every row, as in a PPO policy) and `[batch, dim]`, means in [-10, 10] and log standard
//! deviations in [-5, 2]. The reference is computed in f64:
//!
//! log p(x) = -1/2 sum_i ( ((x_i - mu_i) / sigma_i)^2 + 2 log sigma_i + log 2 pi )
//!
//! and a row matches when |got - want| <= 1e-5 + 1e-5 * scale, where scale is the larger of
//! |want| and the sum of the magnitudes of the terms (so that float32 rounding of a sum of large
//! terms is not taken for a mistake). When the output does not match, the grader computes the
//! results of the common mistakes and names the one the output agrees with.

use candle_core::{Device, Tensor, Var};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::events::{Outcome, Reporter};
use super::report::{self, format_num, shape_str, short_list, Request};
use crate::nn::distributions::LOG_2PI;

pub const TITLE: &str = "Gaussian log-likelihood";

const RTOL: f64 = 1e-5;
const ATOL: f64 = 1e-5;

/// The exercise binary's `main`: grade `f` and exit.
pub fn serve<F>(f: F) -> !
where
    F: Fn(&Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    report::serve("1.1", |req, r| grade(&f, req, r))
}

/// One test batch: `x`, `mu` of shape [batch, dim], `log_std` of [dim] or [batch, dim].
pub struct Case {
    pub batch: usize,
    pub dim: usize,
    pub per_row: bool,
    pub x: Vec<f32>,
    pub mu: Vec<f32>,
    pub log_std: Vec<f32>,
}

impl Case {
    /// Random values from `rng`: means in [-10, 10], log stds in [-5, 2], samples mostly from
    /// the distribution itself and some rows up to 4 standard deviations away.
    pub fn random(batch: usize, dim: usize, per_row: bool, rng: &mut impl Rng) -> Case {
        let n_ls = if per_row { batch * dim } else { dim };
        let mu: Vec<f32> = (0..batch * dim)
            .map(|_| rng.random_range(-10.0..10.0))
            .collect();
        let log_std: Vec<f32> = (0..n_ls).map(|_| rng.random_range(-5.0..2.0)).collect();
        let mut x = Vec::with_capacity(batch * dim);
        for i in 0..batch {
            let far = rng.random_bool(0.1);
            for j in 0..dim {
                let z: f32 = if far {
                    rng.random_range(-4.0..4.0)
                } else {
                    StandardNormal.sample(rng)
                };
                let ls = if per_row {
                    log_std[i * dim + j]
                } else {
                    log_std[j]
                };
                x.push(mu[i * dim + j] + ls.exp() * z);
            }
        }
        Case {
            batch,
            dim,
            per_row,
            x,
            mu,
            log_std,
        }
    }

    pub fn name(&self) -> String {
        let ls = if self.per_row {
            "[batch, dim]"
        } else {
            "[dim]"
        };
        format!(
            "batch {} x dim {}, log_std of shape {ls}",
            self.batch, self.dim
        )
    }

    fn ls(&self, i: usize, j: usize) -> f64 {
        (if self.per_row {
            self.log_std[i * self.dim + j]
        } else {
            self.log_std[j]
        }) as f64
    }

    fn at(&self, v: &[f32], i: usize, j: usize) -> f64 {
        v[i * self.dim + j] as f64
    }

    /// The tensors handed to the learner's function.
    pub fn tensors(&self) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
        let dev = &Device::Cpu;
        let x = Tensor::from_slice(&self.x, (self.batch, self.dim), dev)?;
        let mu = Tensor::from_slice(&self.mu, (self.batch, self.dim), dev)?;
        let ls = if self.per_row {
            Tensor::from_slice(&self.log_std, (self.batch, self.dim), dev)?
        } else {
            Tensor::from_slice(&self.log_std, self.dim, dev)?
        };
        Ok((x, mu, ls))
    }

    /// Per row: the sum over dimensions of `term(x - mu, log_std)`, in f64.
    fn row_sums(&self, term: impl Fn(f64, f64) -> f64) -> Vec<f64> {
        (0..self.batch)
            .map(|i| {
                (0..self.dim)
                    .map(|j| {
                        term(
                            self.at(&self.x, i, j) - self.at(&self.mu, i, j),
                            self.ls(i, j),
                        )
                    })
                    .sum()
            })
            .collect()
    }

    /// The correct log-likelihoods, and the magnitude of what each row sums.
    pub fn reference(&self) -> (Vec<f64>, Vec<f64>) {
        let want = self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) + 2.0 * ls + LOG_2PI));
        let mags = self.row_sums(|d, ls| 0.5 * (d / ls.exp()).powi(2) + ls.abs() + 0.5 * LOG_2PI);
        let scale = want
            .iter()
            .zip(&mags)
            .map(|(w, m)| w.abs().max(*m))
            .collect();
        (want, scale)
    }

    /// What each common mistake computes, with its name.
    pub fn mistakes(&self) -> Vec<(Mistake, Vec<f64>)> {
        let k = self.dim as f64;
        let correct = |d: f64, ls: f64| -0.5 * ((d / ls.exp()).powi(2) + 2.0 * ls + LOG_2PI);
        let mut out = vec![
            (
                Mistake::NoConstant,
                self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) + 2.0 * ls)),
            ),
            (
                Mistake::ConstantOnce,
                self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) + 2.0 * ls))
                    .iter()
                    .map(|v| v - 0.5 * LOG_2PI)
                    .collect(),
            ),
            (
                Mistake::DividedByLogStd,
                self.row_sums(|d, ls| -0.5 * ((d / ls).powi(2) + 2.0 * ls + LOG_2PI)),
            ),
            (
                Mistake::StdInLogTerm,
                self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) + 2.0 * ls.exp() + LOG_2PI)),
            ),
            (
                Mistake::StdNotSquared,
                self.row_sums(|d, ls| -0.5 * (d * d / ls.exp() + 2.0 * ls + LOG_2PI)),
            ),
            (
                Mistake::NotDividedBySigma,
                self.row_sums(|d, ls| -0.5 * (d * d + 2.0 * ls + LOG_2PI)),
            ),
            (
                Mistake::LogTermFactor2,
                self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) + ls + LOG_2PI)),
            ),
            (
                Mistake::LogTermNoHalf,
                self.row_sums(|d, ls| -0.5 * (d / ls.exp()).powi(2) - 2.0 * ls - 0.5 * LOG_2PI),
            ),
            (
                Mistake::NoLogStdTerm,
                self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) + LOG_2PI)),
            ),
            (
                Mistake::LogTermWrongSign,
                self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) - 2.0 * ls + LOG_2PI)),
            ),
            (
                Mistake::ConstantWrongSign,
                self.row_sums(|d, ls| -0.5 * ((d / ls.exp()).powi(2) + 2.0 * ls - LOG_2PI)),
            ),
            (Mistake::SignFlipped, self.row_sums(|d, ls| -correct(d, ls))),
            (
                Mistake::MeanOverDims,
                self.row_sums(correct).iter().map(|v| v / k).collect(),
            ),
        ];
        // Summing over the batch instead of the dimensions gives one number per dimension; it
        // has the right shape only when batch == dim.
        if self.batch == self.dim {
            let by_dim: Vec<f64> = (0..self.dim)
                .map(|j| {
                    (0..self.batch)
                        .map(|i| {
                            correct(
                                self.at(&self.x, i, j) - self.at(&self.mu, i, j),
                                self.ls(i, j),
                            )
                        })
                        .sum()
                })
                .collect();
            out.push((Mistake::WrongAxis, by_dim));
        }
        out
    }
}

/// The common mistakes the grader recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    NoConstant,
    ConstantOnce,
    DividedByLogStd,
    StdInLogTerm,
    StdNotSquared,
    NotDividedBySigma,
    LogTermFactor2,
    LogTermNoHalf,
    NoLogStdTerm,
    LogTermWrongSign,
    ConstantWrongSign,
    SignFlipped,
    MeanOverDims,
    WrongAxis,
    KeptLastAxis,
    NotSummed,
    SummedEverything,
}

impl Mistake {
    /// The message shown when the output agrees with this mistake.
    pub fn message(self) -> &'static str {
        match self {
            Mistake::NoConstant => "missing the k*log(2*pi) term: your values are exactly 1/2 k log(2 pi) too high. Every dimension contributes a log(2 pi) inside the -1/2 (...).",
            Mistake::ConstantOnce => "the log(2*pi) term is there once, but it belongs once per dimension: the constant is -1/2 k log(2 pi), with k the number of dimensions (the size of the last axis).",
            Mistake::DividedByLogStd => "using log std where the std is meant: you divided (x - mu) by log_std. The standard deviation is sigma = exp(log_std).",
            Mistake::StdInLogTerm => "using std where log std is meant: the normalising term is 2 log(sigma) = 2 * log_std, but you added 2 * exp(log_std).",
            Mistake::StdNotSquared => "(x - mu)^2 was divided by sigma, not by sigma^2: square the whole ((x - mu) / sigma).",
            Mistake::NotDividedBySigma => "(x - mu)^2 was not divided by sigma^2: the squared term is ((x - mu) / sigma)^2 with sigma = exp(log_std).",
            Mistake::LogTermFactor2 => "the log sigma term is missing its factor 2: inside the -1/2 (...) it is 2 log sigma (that is, -log sigma once the -1/2 is applied).",
            Mistake::LogTermNoHalf => "the 2 log sigma term was not multiplied by the -1/2: after the -1/2 it contributes -log sigma per dimension, not -2 log sigma.",
            Mistake::NoLogStdTerm => "the normalising term is missing: besides ((x - mu) / sigma)^2 and log(2 pi), each dimension has 2 log sigma inside the -1/2 (...), that is -log_std once the -1/2 is applied. It is what makes the density integrate to 1 for every sigma.",
            Mistake::LogTermWrongSign => "the log sigma term has the wrong sign: a wider Gaussian (larger sigma) spreads its density thinner, so each dimension contributes -log sigma = -log_std.",
            Mistake::ConstantWrongSign => "the constant has the wrong sign: it is -1/2 k log(2 pi), subtracted, because a density's normaliser divides by sqrt(2 pi) per dimension.",
            Mistake::SignFlipped => "the sign is flipped: a log-likelihood of a continuous density is -1/2 (...), so it is usually negative for samples far from the mean.",
            Mistake::MeanOverDims => "you averaged over the dimensions; the log-likelihood of independent dimensions is their sum (use sum over the last axis, not mean).",
            Mistake::WrongAxis => "summing over the wrong axis: you summed over the batch (axis 0). Sum over the last axis, the action dimensions, so that each row keeps its own number.",
            Mistake::KeptLastAxis => "shape [batch, 1] instead of [batch]: the sum kept the summed axis (`sum_keepdim`). Use `.sum(D::Minus1)` (or `squeeze` the last axis) so that the result has one number per row.",
            Mistake::NotSummed => "the result still has the dimension axis: sum the per-dimension terms over the last axis to get one number per row.",
            Mistake::SummedEverything => "the result is one number: you summed over every axis. Sum over the last axis only, to get one number per row.",
        }
    }
}

/// The shape mistake, if the output's shape names one.
fn shape_mistake(case: &Case, dims: &[usize]) -> Option<Mistake> {
    let (b, k) = (case.batch, case.dim);
    match dims {
        [x, 1] if *x == b => Some(Mistake::KeptLastAxis),
        [x, y] if *x == b && *y == k => Some(Mistake::NotSummed),
        [] => Some(Mistake::SummedEverything),
        [x] if *x == k && k != b => Some(Mistake::WrongAxis),
        [1, x] if *x == k => Some(Mistake::WrongAxis),
        _ => None,
    }
}

/// The cases every learner's function is checked on: small ones first, so that a message
/// about the first failure is easy to read.
pub fn cases(seed: u64) -> Vec<Case> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(11));
    [
        (4, 2, false),
        (1, 1, false),
        (16, 3, true),
        (7, 7, false),
        (64, 6, true),
        (256, 10, false),
        (12, 12, true),
        (1000, 4, true),
    ]
    .into_iter()
    .map(|(b, d, per_row)| Case::random(b, d, per_row, &mut rng))
    .collect()
}

/// What one case found.
enum CaseResult {
    Ok,
    /// The check failed: one line saying why, then (possibly empty) the rows that differ.
    Failed {
        summary: String,
        detail: String,
    },
}

impl CaseResult {
    fn failed(summary: impl Into<String>) -> CaseResult {
        CaseResult::Failed {
            summary: summary.into(),
            detail: String::new(),
        }
    }
}

fn check_case<F>(f: &F, case: &Case) -> CaseResult
where
    F: Fn(&Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    let (x, mu, ls) = match case.tensors() {
        Ok(t) => t,
        Err(e) => return CaseResult::failed(format!("could not make the test tensors: {e}")),
    };
    let out = match report::call(|| f(&x, &mu, &ls)) {
        Ok(t) => t,
        Err(msg) => return CaseResult::failed(format!("gaussian_likelihood {msg}")),
    };
    let dims = out.dims().to_vec();
    let want_shape = [case.batch];
    if dims != want_shape {
        let why = match shape_mistake(case, &dims) {
            Some(m) => m.message().to_string(),
            None => "the result must have one number per row of x.".to_string(),
        };
        return CaseResult::failed(format!(
            "the result has shape {}, expected {}: {why}",
            shape_str(&dims),
            shape_str(&want_shape)
        ));
    }
    let got = match report::values(&out) {
        Ok(v) => v,
        Err(e) => return CaseResult::failed(format!("cannot read the result as numbers: {e}")),
    };
    let (want, scale) = case.reference();
    let bad: Vec<usize> = (0..case.batch)
        .filter(|&i| !report::close(got[i], want[i], 0.0, ATOL + RTOL * scale[i]))
        .collect();
    if bad.is_empty() {
        return CaseResult::Ok;
    }
    let named = case.mistakes().into_iter().find(|(_, v)| {
        v.len() == got.len()
            && (0..got.len()).all(|i| report::close(got[i], v[i], 1e-4, 1e-4 * (1.0 + scale[i])))
    });
    let i0 = bad[0];
    let summary = match named {
        Some((m, _)) => format!("Looks like {}", m.message()),
        None if got.iter().all(|v| *v == 0.0) => "Every value is 0: is the function still the stub? Replace the placeholder under YOUR CODE HERE.".to_string(),
        None if got.iter().any(|v| !v.is_finite()) => "Some values are NaN or infinite: look for a log of a negative number, or a division by zero.".to_string(),
        None => format!(
            "{} of {} rows differ; row {i0}: expected {}, got {}",
            bad.len(),
            case.batch,
            format_num(want[i0]),
            format_num(got[i0])
        ),
    };
    let mut detail = format!(
        "{} of {} rows differ. The first ones:",
        bad.len(),
        case.batch
    );
    for &i in bad.iter().take(3) {
        let row =
            |v: &[f32]| -> Vec<f64> { (0..case.dim).map(|j| v[i * case.dim + j] as f64).collect() };
        let ls: Vec<f64> = (0..case.dim).map(|j| case.ls(i, j)).collect();
        detail.push_str(&format!(
            "\n  row {i}: x = {}, mu = {}, log_std = {}\n          expected {}, got {}",
            short_list(&row(&case.x), 4),
            short_list(&row(&case.mu), 4),
            short_list(&ls, 4),
            format_num(want[i]),
            format_num(got[i])
        ));
    }
    CaseResult::Failed { summary, detail }
}

/// Gradients must reach `mu` and `log_std` (PPO's policy update needs them):
/// d/dmu_i = z_i / sigma_i and d/dlog_std_i = z_i^2 - 1, with z = (x - mu) / sigma.
fn check_gradients<F>(f: &F, case: &Case) -> Result<(), String>
where
    F: Fn(&Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    let (x, mu, ls) = case.tensors().map_err(|e| e.to_string())?;
    let mu = Var::from_tensor(&mu).map_err(|e| e.to_string())?;
    let ls = Var::from_tensor(&ls).map_err(|e| e.to_string())?;
    let out = report::call(|| f(&x, mu.as_tensor(), ls.as_tensor()))
        .map_err(|m| format!("gaussian_likelihood {m}"))?;
    let grads = report::call(|| out.sum_all()?.backward())
        .map_err(|m| format!("the backward pass through your result {m}"))?;
    let (Some(g_mu), Some(g_ls)) = (grads.get(mu.as_tensor()), grads.get(ls.as_tensor())) else {
        return Err("no gradient reaches mu or log_std: the result must be computed with tensor operations all the way (going through a Vec and back cuts the gradient), otherwise PPO cannot learn from it".into());
    };
    let (g_mu, g_ls) = (
        report::values(g_mu).map_err(|e| e.to_string())?,
        report::values(g_ls).map_err(|e| e.to_string())?,
    );
    for i in 0..case.batch {
        for j in 0..case.dim {
            let sigma = case.ls(i, j).exp();
            let z = (case.at(&case.x, i, j) - case.at(&case.mu, i, j)) / sigma;
            let want_mu = z / sigma;
            let got_mu = g_mu[i * case.dim + j];
            if !report::close(got_mu, want_mu, 1e-3, 1e-3) {
                return Err(format!(
                    "the gradient with respect to mu[{i}][{j}] is {}, expected {}",
                    format_num(got_mu),
                    format_num(want_mu)
                ));
            }
        }
    }
    let want_ls: f64 = (0..case.batch)
        .map(|i| {
            (0..case.dim)
                .map(|j| {
                    ((case.at(&case.x, i, j) - case.at(&case.mu, i, j)) / case.ls(i, j).exp())
                        .powi(2)
                        - 1.0
                })
                .sum::<f64>()
        })
        .sum();
    let got_ls: f64 = g_ls.iter().sum();
    if !report::close(got_ls, want_ls, 1e-3, 1e-3) {
        return Err(format!(
            "the gradients with respect to log_std sum to {}, expected {}",
            format_num(got_ls),
            format_num(want_ls)
        ));
    }
    Ok(())
}

/// Grade the learner's function.
pub fn grade<F>(f: &F, req: &Request, r: &Reporter) -> Outcome
where
    F: Fn(&Tensor, &Tensor, &Tensor) -> candle_core::Result<Tensor>,
{
    r.section("Comparing gaussian_likelihood with the reference on random batches");
    let cases = cases(req.seed);
    let mut failed = 0;
    let mut first: Option<String> = None;
    for case in &cases {
        match check_case(f, case) {
            CaseResult::Ok => {
                r.pass(case.name(), "");
            }
            CaseResult::Failed { summary, detail } => {
                failed += 1;
                // The first failure in full; the others in one line each.
                if first.is_none() {
                    let full = if detail.is_empty() {
                        summary.clone()
                    } else {
                        format!("{summary}\n{detail}")
                    };
                    r.fail(case.name(), full);
                    first = Some(summary);
                } else {
                    r.fail(case.name(), summary);
                }
            }
        }
    }
    if failed > 0 {
        let head = first.unwrap_or_default();
        return Outcome::fail(format!(
            "{failed} of {} batches differ from the reference. {head}",
            cases.len()
        ));
    }
    r.section("Gradients");
    match check_gradients(f, &cases[0]) {
        Ok(()) => {
            r.pass("gradients reach mu and log_std", "");
        }
        Err(msg) => {
            r.fail("gradients reach mu and log_std", msg.clone());
            return Outcome::fail(msg);
        }
    }
    Outcome::pass(format!("gaussian_likelihood matches the reference on all {} batches (tolerance rtol {RTOL:e}, atol {ATOL:e}).", cases.len()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reference(x: &Tensor, mu: &Tensor, ls: &Tensor) -> candle_core::Result<Tensor> {
        crate::nn::gaussian_log_prob(x, mu, ls)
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

    #[test]
    fn float32_reference_is_within_tolerance_of_float64() {
        for case in cases(7) {
            let (x, mu, ls) = case.tensors().unwrap();
            let got = report::values(&reference(&x, &mu, &ls).unwrap()).unwrap();
            let (want, scale) = case.reference();
            for i in 0..case.batch {
                assert!(
                    (got[i] - want[i]).abs() <= ATOL + RTOL * scale[i],
                    "{}: row {i}",
                    case.name()
                );
            }
        }
    }

    #[test]
    fn every_named_mistake_differs_from_the_reference() {
        for case in cases(0).iter().filter(|c| c.batch > 1) {
            let (want, scale) = case.reference();
            for (m, v) in case.mistakes() {
                let same = (0..case.batch)
                    .all(|i| report::close(v[i], want[i], 1e-4, 1e-4 * (1.0 + scale[i])));
                assert!(!same, "{m:?} is indistinguishable on {}", case.name());
            }
        }
    }

    #[test]
    fn no_two_mistakes_compute_the_same_thing() {
        // Otherwise the first match would name the wrong one.
        let cs = cases(0);
        let all: Vec<Vec<(Mistake, Vec<f64>)>> = cs.iter().map(|c| c.mistakes()).collect();
        for a in 0..all[0].len() {
            for b in a + 1..all[0].len() {
                let same_everywhere = cs.iter().zip(&all).all(|(c, ms)| {
                    let (_, scale) = c.reference();
                    match (ms.get(a), ms.get(b)) {
                        (Some((_, va)), Some((_, vb))) => (0..c.batch)
                            .all(|i| report::close(va[i], vb[i], 1e-4, 1e-4 * (1.0 + scale[i]))),
                        _ => true,
                    }
                });
                assert!(!same_everywhere, "{:?} and {:?}", all[0][a].0, all[0][b].0);
            }
        }
    }

    /// The learner's most common slip: leaving out the 2 log sigma term.
    fn no_log_std(x: &Tensor, mu: &Tensor, ls: &Tensor) -> candle_core::Result<Tensor> {
        let z = x.broadcast_sub(mu)?.broadcast_div(&ls.exp()?)?;
        let k = x.dim(candle_core::D::Minus1)? as f64;
        (z.sqr()? * -0.5)?
            .sum(candle_core::D::Minus1)?
            .affine(1.0, -0.5 * k * LOG_2PI)
    }

    /// Off by a factor on one row only: no mistake of the list.
    fn odd(x: &Tensor, mu: &Tensor, ls: &Tensor) -> candle_core::Result<Tensor> {
        let y = crate::nn::gaussian_log_prob(x, mu, ls)?;
        y.affine(1.5, 0.25)
    }

    #[test]
    fn a_missing_log_std_term_is_named_and_every_verdict_is_a_sentence() {
        let (r, events) = Reporter::collecting();
        let out = grade(&no_log_std, &Request::default(), &r);
        assert!(!out.passed);
        assert!(
            out.message.contains("the normalising term is missing"),
            "{}",
            out.message
        );
        // Unnamed wrong values: the verdict quotes a row, and no line ends with an empty list.
        let (r2, events2) = Reporter::collecting();
        let out = grade(&odd, &Request::default(), &r2);
        assert!(!out.passed);
        assert!(
            out.message.contains("expected") && out.message.contains("got"),
            "{}",
            out.message
        );
        assert!(!out.message.trim_end().ends_with(':'), "{}", out.message);
        for ev in events
            .lock()
            .unwrap()
            .iter()
            .chain(events2.lock().unwrap().iter())
        {
            if let crate::grade::events::Event::Check { message, .. } = ev {
                assert!(
                    !message.trim_end().ends_with("The first ones:"),
                    "{message}"
                );
            }
        }
    }
}
