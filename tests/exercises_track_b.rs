//! Exercises 3.3 (PPO-clip's loss), 3.4 (TRPO's step) and 3.5 (SAC's losses), end to end.
//!
//! - The worked solutions pass their graders on several seeds, and the untouched starting files
//!   (the pristine copies in `src/grade/stubs/`) fail with a NOT YET that says what is missing.
//!   The files are compiled into this test with `#[path]` modules and handed to the graders
//!   in-process.
//! - Every named mistake of issue #17 (and the other ones the graders know), written as a
//!   learner would write it, fails with that mistake's own sentence.
//! - A correct solution written differently (loops over numbers instead of tensor operations
//!   where the grader allows it, another order of operations) passes.
//! - The binaries, built and run the way `spinup-tutor check` runs them, print no panic or
//!   backtrace for the stubs, even with RUST_BACKTRACE=1.

use candle_core::{DType, Result, Tensor, D};
use spinup::grade::events::{Event, Outcome};
use spinup::grade::ex3_3::{self, PpoInfo};
use spinup::grade::ex3_4::{self, StepSettings, TrpoProblem};
use spinup::grade::ex3_5::{self, SacBatch, SacNets};

#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise3_3_soln.rs"]
mod soln3_3;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise3_4_soln.rs"]
mod soln3_4;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise3_5_soln.rs"]
mod soln3_5;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise3_3.rs"]
mod stub3_3;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise3_4.rs"]
mod stub3_4;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise3_5.rs"]
mod stub3_5;

#[path = "common/grading.rs"]
mod grading;
use grading::{failed_checks, graded, quick};

// ---------------------------------------------------------------------------------------------
// 3.3
// ---------------------------------------------------------------------------------------------

/// A learner's squashed-sample function.
type SampleFn = dyn Fn(&Tensor, &Tensor, &Tensor, f64) -> Result<(Tensor, Tensor)>;

#[test]
fn solution_3_3_passes_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 2, 7] {
        let (out, ev) = graded(|r| ex3_3::grade(&soln3_3::ppo_clip_loss, &quick(seed), r));
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, ev) = graded(|r| ex3_3::grade(&stub3_3::ppo_clip_loss, &quick(0), r));
    assert!(!out.passed);
    assert!(out.message.contains("still the stub"), "{}", out.message);
    assert!(!failed_checks(&ev).is_empty());
}

/// Which part of the learner's 3.3 is written wrong.
#[derive(Clone, Copy, Default)]
struct Ppo {
    max: bool,
    clip_adv: bool,
    clip_adv_no_ratio: bool,
    inverted: bool,
    no_detach: bool,
    kl_sign: bool,
    frac_upper: bool,
    frac_lower: bool,
    frac_inside: bool,
    frac_count: bool,
    no_minus: bool,
    summed: bool,
    unclipped_only: bool,
    clipped_only: bool,
    no_exp: bool,
    eps_02: bool,
    kl_sum: bool,
    per_sample: bool,
}

fn ppo_written(
    w: Ppo,
    logp: &Tensor,
    logp_old: &Tensor,
    adv: &Tensor,
    clip_ratio: f64,
) -> Result<(Tensor, PpoInfo)> {
    let eps = if w.eps_02 { 0.2 } else { clip_ratio };
    let lo = if w.no_detach {
        logp_old.clone()
    } else {
        logp_old.detach()
    };
    let ratio = if w.inverted {
        (&lo - logp)?.exp()?
    } else if w.no_exp {
        (logp - &lo)?
    } else {
        (logp - &lo)?.exp()?
    };
    let surr = ratio.mul(adv)?;
    let clip_surr = if w.clip_adv {
        ratio.mul(&adv.clamp(1.0 - eps, 1.0 + eps)?)?
    } else if w.clip_adv_no_ratio {
        adv.clamp(1.0 - eps, 1.0 + eps)?
    } else {
        ratio.clamp(1.0 - eps, 1.0 + eps)?.mul(adv)?
    };
    let per = if w.max {
        surr.maximum(&clip_surr)?
    } else if w.unclipped_only {
        surr
    } else if w.clipped_only {
        clip_surr
    } else {
        surr.minimum(&clip_surr)?
    };
    let loss = if w.per_sample {
        per.neg()?
    } else if w.summed {
        per.sum_all()?.neg()?
    } else if w.no_minus {
        per.mean_all()?
    } else {
        per.mean_all()?.neg()?
    };
    let d = if w.kl_sign {
        (logp - &lo)?
    } else {
        (&lo - logp)?
    };
    let approx_kl = if w.kl_sum {
        d.sum_all()?
    } else {
        d.mean_all()?
    }
    .to_scalar::<f32>()? as f64;
    let r = (logp - &lo)?.exp()?;
    let above = r.gt(1.0 + clip_ratio)?.to_dtype(DType::F32)?;
    let below = r.lt(1.0 - clip_ratio)?.to_dtype(DType::F32)?;
    let counted = if w.frac_upper {
        above
    } else if w.frac_lower {
        below
    } else if w.frac_inside {
        ((above + below)? * -1.0)?.affine(1.0, 1.0)?
    } else {
        (above + below)?
    };
    let clip_frac = if w.frac_count {
        counted.sum_all()?
    } else {
        counted.mean_all()?
    }
    .to_scalar::<f32>()? as f64;
    Ok((
        loss,
        PpoInfo {
            approx_kl,
            clip_frac,
        },
    ))
}

#[test]
fn wrong_3_3_implementations_are_named() {
    use ex3_3::Mistake as M;
    let d = Ppo::default();
    let cases: Vec<(Ppo, M)> = vec![
        // The six of issue #17.
        (Ppo { max: true, ..d }, M::MaxInsteadOfMin),
        (
            Ppo {
                clip_adv: true,
                ..d
            },
            M::ClippedAdvantage,
        ),
        (
            Ppo {
                inverted: true,
                ..d
            },
            M::RatioInverted,
        ),
        (
            Ppo {
                no_detach: true,
                ..d
            },
            M::NotDetached,
        ),
        (Ppo { kl_sign: true, ..d }, M::KlWrongSign),
        (
            Ppo {
                frac_upper: true,
                ..d
            },
            M::FracUpperOnly,
        ),
        // Other sides of the same mistakes, and more.
        (
            Ppo {
                clip_adv_no_ratio: true,
                ..d
            },
            M::ClippedAdvantageNoRatio,
        ),
        (
            Ppo {
                frac_lower: true,
                ..d
            },
            M::FracLowerOnly,
        ),
        (
            Ppo {
                frac_inside: true,
                ..d
            },
            M::FracInside,
        ),
        (
            Ppo {
                frac_count: true,
                ..d
            },
            M::FracCount,
        ),
        (
            Ppo {
                no_minus: true,
                ..d
            },
            M::NoMinus,
        ),
        (Ppo { summed: true, ..d }, M::Summed),
        (
            Ppo {
                unclipped_only: true,
                ..d
            },
            M::UnclippedOnly,
        ),
        (
            Ppo {
                clipped_only: true,
                ..d
            },
            M::ClippedOnly,
        ),
        (Ppo { no_exp: true, ..d }, M::NoExp),
        (Ppo { eps_02: true, ..d }, M::HardCodedClip),
        (Ppo { kl_sum: true, ..d }, M::KlSummed),
        (
            Ppo {
                per_sample: true,
                ..d
            },
            M::NotReduced,
        ),
    ];
    let mut seen = Vec::new();
    for (w, mistake) in cases {
        let f = move |a: &Tensor, b: &Tensor, c: &Tensor, e: f64| ppo_written(w, a, b, c, e);
        let (out, _) = graded(|r| ex3_3::grade(&f, &quick(0), r));
        assert!(!out.passed, "{mistake:?} passed");
        assert!(
            out.message.contains(mistake.message()),
            "{mistake:?}: {}",
            out.message
        );
        assert!(
            !seen.contains(&out.message),
            "{mistake:?}: the same verdict as another mistake"
        );
        seen.push(out.message);
    }
    // The helper with nothing wrong passes: the flags above are the only difference.
    let f = move |a: &Tensor, b: &Tensor, c: &Tensor, e: f64| ppo_written(d, a, b, c, e);
    let (out, ev) = graded(|r| ex3_3::grade(&f, &quick(0), r));
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
}

/// The same loss written another way: per-sample values through a loop over numbers for the
/// diagnostics, and the min written as a select.
fn ppo_written_differently(
    logp: &Tensor,
    logp_old: &Tensor,
    adv: &Tensor,
    eps: f64,
) -> Result<(Tensor, PpoInfo)> {
    let log_ratio = logp.broadcast_sub(&logp_old.detach())?;
    let ratio = log_ratio.exp()?;
    let a = ratio.broadcast_mul(adv)?;
    let b = adv.broadcast_mul(&ratio.clamp(1.0 - eps, 1.0 + eps)?)?;
    let pick_a = a.le(&b)?;
    let obj = pick_a.where_cond(&a, &b)?;
    let n = obj.dim(0)? as f64;
    let loss = (obj.sum_all()? * (-1.0 / n))?;
    let lr: Vec<f32> = log_ratio.to_vec1()?;
    let approx_kl = -lr.iter().map(|&x| x as f64).sum::<f64>() / n;
    let clipped = lr
        .iter()
        .filter(|&&x| {
            let r = (x as f64).exp();
            r > 1.0 + eps || r < 1.0 - eps
        })
        .count();
    Ok((
        loss,
        PpoInfo {
            approx_kl,
            clip_frac: clipped as f64 / n,
        },
    ))
}

#[test]
fn a_correct_3_3_written_differently_passes() {
    for seed in [0, 3] {
        let (out, ev) = graded(|r| ex3_3::grade(&ppo_written_differently, &quick(seed), r));
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
}

fn panics_3_3(_: &Tensor, _: &Tensor, _: &Tensor, _: f64) -> Result<(Tensor, PpoInfo)> {
    let v: Vec<f32> = Vec::new();
    let x = v[3];
    Ok((
        Tensor::new(x, &candle_core::Device::Cpu)?,
        PpoInfo::default(),
    ))
}

#[test]
fn a_panic_in_3_3_is_a_failed_check() {
    let (out, _) = graded(|r| ex3_3::grade(&panics_3_3, &quick(0), r));
    assert!(!out.passed);
    assert!(
        out.message.contains("panicked") && out.message.contains("index out of bounds"),
        "{}",
        out.message
    );
}

// ---------------------------------------------------------------------------------------------
// 3.4
// ---------------------------------------------------------------------------------------------

#[test]
fn solution_3_4_passes_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 4] {
        let (out, ev) = graded(|r| {
            ex3_4::grade(
                &soln3_4::conjugate_gradient,
                &soln3_4::trpo_step,
                &quick(seed),
                r,
            )
        });
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, _) = graded(|r| {
        ex3_4::grade(
            &stub3_4::conjugate_gradient,
            &stub3_4::trpo_step,
            &quick(0),
            r,
        )
    });
    assert!(!out.passed);
    assert!(
        out.message.contains("conjugate_gradient still the stub"),
        "{}",
        out.message
    );
    // CG written, the step still the stub.
    let (out, _) = graded(|r| {
        ex3_4::grade(
            &soln3_4::conjugate_gradient,
            &stub3_4::trpo_step,
            &quick(0),
            r,
        )
    });
    assert!(!out.passed);
    assert!(
        out.message.contains("trpo_step still the stub"),
        "{}",
        out.message
    );
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Which part of the learner's conjugate gradient is written wrong.
#[derive(Clone, Copy, Default)]
struct Cg {
    residual_plus: bool,
    beta_inverted: bool,
    steepest: bool,
}

fn cg_written(w: Cg, avp: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64], iters: usize) -> Vec<f64> {
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut p = b.to_vec();
    for _ in 0..iters {
        let rr = dot(&r, &r);
        if rr < 1e-30 {
            break;
        }
        let ap = avp(&p);
        let alpha = rr / dot(&p, &ap);
        for i in 0..b.len() {
            x[i] += alpha * p[i];
            r[i] = if w.residual_plus {
                r[i] + alpha * ap[i]
            } else {
                r[i] - alpha * ap[i]
            };
        }
        let rr_new = dot(&r, &r);
        let beta = if w.steepest {
            0.0
        } else if w.beta_inverted {
            rr / rr_new
        } else {
            rr_new / rr
        };
        p = r.iter().zip(&p).map(|(ri, pi)| ri + beta * pi).collect();
    }
    x
}

#[test]
fn wrong_3_4_conjugate_gradients_are_named() {
    use ex3_4::Mistake as M;
    let d = Cg::default();
    for (w, m) in [
        (
            Cg {
                residual_plus: true,
                ..d
            },
            M::ResidualSign,
        ),
        (
            Cg {
                beta_inverted: true,
                ..d
            },
            M::BetaInverted,
        ),
        (
            Cg {
                steepest: true,
                ..d
            },
            M::DirectionNotConjugate,
        ),
    ] {
        let cg = move |a: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64], n: usize| cg_written(w, a, b, n);
        let (out, _) = graded(|r| ex3_4::grade(&cg, &soln3_4::trpo_step, &quick(0), r));
        assert!(!out.passed, "{m:?} passed");
        assert!(out.message.contains(m.message()), "{m:?}: {}", out.message);
    }
    // Written another way (the residual's norm recomputed each step, a new p each time): passes.
    let cg = |a: &dyn Fn(&[f64]) -> Vec<f64>, b: &[f64], n: usize| cg_written(d, a, b, n);
    let (out, ev) = graded(|r| ex3_4::grade(&cg, &soln3_4::trpo_step, &quick(0), r));
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
}

/// Which part of the learner's TRPO step is written wrong.
#[derive(Clone, Copy, Default)]
struct Step {
    no_damping: bool,
    sqrt_delta: bool,
    missing_two: bool,
    missing_sqrt: bool,
    no_kl_check: bool,
    wrong_base: bool,
    scaled_parameters: bool,
    not_restored: bool,
    downhill: bool,
    /// Right, written differently: x^T H x without the damping.
    undamped_xhx: bool,
}

fn step_written(w: Step, problem: &mut dyn TrpoProblem, s: &StepSettings) -> Option<usize> {
    let theta_old = problem.theta();
    let g = problem.grad();
    let damping = if w.no_damping { 0.0 } else { s.damping };
    let x = {
        let hv = |v: &[f64]| -> Vec<f64> {
            let h = problem.fisher_vector_product(v);
            (0..v.len()).map(|i| h[i] + damping * v[i]).collect()
        };
        soln3_4::conjugate_gradient(&hv, &g, s.cg_iters)
    };
    let hx = problem.fisher_vector_product(&x);
    let xhx = if w.undamped_xhx {
        dot(&x, &hx)
    } else {
        dot(&x, &hx) + damping * dot(&x, &x)
    };
    let alpha = if w.sqrt_delta {
        s.delta.sqrt()
    } else if w.missing_two {
        (s.delta / xhx).sqrt()
    } else if w.missing_sqrt {
        2.0 * s.delta / xhx
    } else {
        (2.0 * s.delta / xhx).sqrt()
    };
    let sign = if w.downhill { -1.0 } else { 1.0 };
    let before = problem.surrogate();
    let mut theta = theta_old.clone();
    for j in 0..s.backtrack_iters {
        let c = s.backtrack_coeff.powi(j as i32);
        for i in 0..theta.len() {
            theta[i] = if w.wrong_base {
                theta[i] + c * alpha * x[i]
            } else if w.scaled_parameters {
                c * (theta_old[i] + alpha * x[i])
            } else {
                theta_old[i] + sign * c * alpha * x[i]
            };
        }
        problem.set_theta(&theta);
        let kl_ok = w.no_kl_check || problem.kl() <= s.delta;
        let improved = problem.surrogate() >= before;
        if kl_ok && improved {
            return Some(j);
        }
    }
    if !w.not_restored {
        problem.set_theta(&theta_old);
    }
    None
}

#[test]
fn wrong_3_4_steps_are_named() {
    use ex3_4::Mistake as M;
    let d = Step::default();
    let cases: Vec<(Step, M)> = vec![
        // The five of issue #17 (the residual sign is in the CG test above).
        (
            Step {
                no_damping: true,
                ..d
            },
            M::NoDamping,
        ),
        (
            Step {
                sqrt_delta: true,
                ..d
            },
            M::SqrtDelta,
        ),
        (
            Step {
                no_kl_check: true,
                ..d
            },
            M::NoKlCheck,
        ),
        (
            Step {
                wrong_base: true,
                ..d
            },
            M::WrongBase,
        ),
        // More.
        (
            Step {
                missing_two: true,
                ..d
            },
            M::MissingTwo,
        ),
        (
            Step {
                missing_sqrt: true,
                ..d
            },
            M::MissingSqrt,
        ),
        (
            Step {
                scaled_parameters: true,
                ..d
            },
            M::ScaledParameters,
        ),
        (
            Step {
                not_restored: true,
                ..d
            },
            M::NotRestored,
        ),
        (
            Step {
                downhill: true,
                ..d
            },
            M::Downhill,
        ),
    ];
    let mut seen = Vec::new();
    for (w, m) in cases {
        let step = move |p: &mut dyn TrpoProblem, s: &StepSettings| step_written(w, p, s);
        let (out, _) = graded(|r| ex3_4::grade(&soln3_4::conjugate_gradient, &step, &quick(0), r));
        assert!(!out.passed, "{m:?} passed");
        assert!(out.message.contains(m.message()), "{m:?}: {}", out.message);
        assert!(
            !seen.contains(&out.message),
            "{m:?}: the same verdict as another mistake"
        );
        seen.push(out.message);
    }
    // Right, written two ways.
    for w in [
        d,
        Step {
            undamped_xhx: true,
            ..d
        },
    ] {
        let step = move |p: &mut dyn TrpoProblem, s: &StepSettings| step_written(w, p, s);
        for seed in [0, 2] {
            let (out, ev) =
                graded(|r| ex3_4::grade(&soln3_4::conjugate_gradient, &step, &quick(seed), r));
            assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
        }
    }
}

// ---------------------------------------------------------------------------------------------
// 3.5
// ---------------------------------------------------------------------------------------------

#[test]
fn solution_3_5_passes_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 3] {
        let (out, ev) = graded(|r| {
            ex3_5::grade(
                &soln3_5::squashed_sample,
                &soln3_5::compute_loss_q,
                &soln3_5::compute_loss_pi,
                &quick(seed),
                r,
            )
        });
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let stub = |s: &SampleFn, q: bool| -> Outcome {
        let lq = |n: &SacNets, b: &SacBatch, e: &Tensor, a: f64, g: f64| {
            if q {
                soln3_5::compute_loss_q(n, b, e, a, g)
            } else {
                stub3_5::compute_loss_q(n, b, e, a, g)
            }
        };
        let s = |m: &Tensor, l: &Tensor, e: &Tensor, a: f64| s(m, l, e, a);
        graded(|r| ex3_5::grade(&s, &lq, &stub3_5::compute_loss_pi, &quick(0), r)).0
    };
    let out = stub(&stub3_5::squashed_sample, false);
    assert!(!out.passed);
    assert!(
        out.message.contains("squashed_sample still the stub"),
        "{}",
        out.message
    );
    let out = stub(&soln3_5::squashed_sample, false);
    assert!(
        out.message.contains("compute_loss_q still the stub"),
        "{}",
        out.message
    );
    let out = stub(&soln3_5::squashed_sample, true);
    assert!(
        out.message.contains("compute_loss_pi still the stub"),
        "{}",
        out.message
    );
}

/// Which part of the learner's squashed sample is written wrong.
#[derive(Clone, Copy, Default)]
struct Squash {
    no_correction: bool,
    direct_log: bool,
    epsilon: bool,
    plus: bool,
    unscaled: bool,
}

fn squash_written(
    w: Squash,
    mu: &Tensor,
    log_std: &Tensor,
    eps: &Tensor,
    act_limit: f64,
) -> Result<(Tensor, Tensor)> {
    let u = (mu + eps.mul(&log_std.exp()?)?)?;
    let logp_u = spinup::nn::gaussian_log_prob(&u, mu, log_std)?;
    let t = u.tanh()?;
    // log(1 - tanh(u)^2), per dimension.
    let corr = if w.direct_log {
        t.sqr()?.affine(-1.0, 1.0)?.log()?
    } else if w.epsilon {
        t.sqr()?.affine(-1.0, 1.0 + 1e-6)?.log()?
    } else {
        ((u.affine(-1.0, std::f64::consts::LN_2)? - spinup::nn::act::softplus(&(&u * -2.0)?)?)?
            * 2.0)?
    };
    let corr = corr.sum(D::Minus1)?;
    let logp = if w.no_correction {
        logp_u
    } else if w.plus {
        (logp_u + corr)?
    } else {
        (logp_u - corr)?
    };
    let limit = if w.unscaled { 1.0 } else { act_limit };
    Ok(((t * limit)?, logp))
}

#[test]
fn wrong_3_5_squashed_samples_are_named() {
    use ex3_5::Mistake as M;
    let d = Squash::default();
    let mut seen = Vec::new();
    for (w, m) in [
        (
            Squash {
                no_correction: true,
                ..d
            },
            M::NoCorrection,
        ),
        (
            Squash {
                direct_log: true,
                ..d
            },
            M::UnstableCorrection,
        ),
        (Squash { epsilon: true, ..d }, M::EpsilonCorrection),
        (Squash { plus: true, ..d }, M::CorrectionSign),
        (
            Squash {
                unscaled: true,
                ..d
            },
            M::ActionNotScaled,
        ),
    ] {
        let s = move |a: &Tensor, b: &Tensor, c: &Tensor, l: f64| squash_written(w, a, b, c, l);
        let (out, _) = graded(|r| {
            ex3_5::grade(
                &s,
                &soln3_5::compute_loss_q,
                &soln3_5::compute_loss_pi,
                &quick(0),
                r,
            )
        });
        assert!(!out.passed, "{m:?} passed");
        assert!(out.message.contains(m.message()), "{m:?}: {}", out.message);
        assert!(
            !seen.contains(&out.message),
            "{m:?}: the same verdict as another mistake"
        );
        seen.push(out.message);
    }
    // Right, written another way (tanh through candle's own op, the correction per dimension).
    let s = |a: &Tensor, b: &Tensor, c: &Tensor, l: f64| squash_written(d, a, b, c, l);
    let (out, ev) = graded(|r| {
        ex3_5::grade(
            &s,
            &soln3_5::compute_loss_q,
            &soln3_5::compute_loss_pi,
            &quick(0),
            r,
        )
    });
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
}

/// Which part of the learner's SAC losses is written wrong.
#[derive(Clone, Copy, Default)]
struct Sac {
    target_at_s: bool,
    alpha_plus_q: bool,
    no_entropy_q: bool,
    q1_targ_only: bool,
    main_q: bool,
    no_done: bool,
    not_detached: bool,
    alpha_minus_pi: bool,
    q1_only_pi: bool,
    mean_q_pi: bool,
    flipped_pi: bool,
    stored_pi: bool,
}

fn loss_q_written(
    w: Sac,
    nets: &SacNets,
    data: &SacBatch,
    noise: &Tensor,
    alpha: f64,
    gamma: f64,
) -> Result<Tensor> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);
    let q1 = nets.q1.forward(o, a)?;
    let q2 = nets.q2.forward(o, a)?;
    let dist = nets.pi.distribution(if w.target_at_s { o } else { o2 })?;
    let (a2, logp2) = soln3_5::squashed_sample(&dist.mu, &dist.log_std, noise, dist.act_limit)?;
    let (t1, t2) = if w.main_q {
        (&nets.q1, &nets.q2)
    } else {
        (&nets.q1_targ, &nets.q2_targ)
    };
    let qt = if w.q1_targ_only {
        t1.forward(o2, &a2)?
    } else {
        t1.forward(o2, &a2)?.minimum(&t2.forward(o2, &a2)?)?
    };
    let soft = if w.no_entropy_q {
        qt
    } else if w.alpha_plus_q {
        (qt + (logp2 * alpha)?)?
    } else {
        (qt - (logp2 * alpha)?)?
    };
    let mask = if w.no_done {
        d.ones_like()?
    } else {
        d.affine(-1.0, 1.0)?
    };
    let mut y = (r + (mask * gamma)?.mul(&soft)?)?;
    if !w.not_detached {
        y = y.detach();
    }
    (&q1 - &y)?.sqr()?.mean_all()? + (&q2 - &y)?.sqr()?.mean_all()?
}

fn loss_pi_written(
    w: Sac,
    nets: &SacNets,
    data: &SacBatch,
    noise: &Tensor,
    alpha: f64,
) -> Result<Tensor> {
    let o = &data.obs;
    let dist = nets.pi.distribution(o)?;
    let (a, logp) = soln3_5::squashed_sample(&dist.mu, &dist.log_std, noise, dist.act_limit)?;
    let a = if w.stored_pi { data.act.clone() } else { a };
    let q1 = nets.q1.forward(o, &a)?;
    let q2 = nets.q2.forward(o, &a)?;
    let q = if w.q1_only_pi {
        q1
    } else if w.mean_q_pi {
        ((q1 + q2)? * 0.5)?
    } else {
        q1.minimum(&q2)?
    };
    let per = if w.alpha_minus_pi {
        ((&logp * -alpha)? - q)?
    } else if w.flipped_pi {
        (q - (&logp * alpha)?)?
    } else {
        ((&logp * alpha)? - q)?
    };
    per.mean_all()
}

#[test]
fn wrong_3_5_losses_are_named() {
    use ex3_5::Mistake as M;
    let d = Sac::default();
    let cases: Vec<(Sac, M)> = vec![
        // The ones of issue #17 (the two log-prob mistakes are in the test above).
        (
            Sac {
                target_at_s: true,
                ..d
            },
            M::TargetActionAtS,
        ),
        (
            Sac {
                alpha_plus_q: true,
                ..d
            },
            M::AlphaSignQ,
        ),
        (
            Sac {
                alpha_minus_pi: true,
                ..d
            },
            M::AlphaSignPi,
        ),
        (
            Sac {
                q1_only_pi: true,
                ..d
            },
            M::NoMinInPolicyLoss,
        ),
        // More.
        (
            Sac {
                no_entropy_q: true,
                ..d
            },
            M::NoEntropyInTarget,
        ),
        (
            Sac {
                q1_targ_only: true,
                ..d
            },
            M::NoMinInTarget,
        ),
        (Sac { main_q: true, ..d }, M::MainQInTarget),
        (Sac { no_done: true, ..d }, M::NoDoneMask),
        (
            Sac {
                not_detached: true,
                ..d
            },
            M::TargetNotDetached,
        ),
        (
            Sac {
                mean_q_pi: true,
                ..d
            },
            M::MeanOfQsInPolicyLoss,
        ),
        (
            Sac {
                flipped_pi: true,
                ..d
            },
            M::PolicyLossSignFlipped,
        ),
        (
            Sac {
                stored_pi: true,
                ..d
            },
            M::StoredActionInPolicyLoss,
        ),
    ];
    let mut seen = Vec::new();
    for (w, m) in cases {
        let lq = move |n: &SacNets, b: &SacBatch, e: &Tensor, a: f64, g: f64| {
            loss_q_written(w, n, b, e, a, g)
        };
        let lp =
            move |n: &SacNets, b: &SacBatch, e: &Tensor, a: f64| loss_pi_written(w, n, b, e, a);
        let (out, _) = graded(|r| ex3_5::grade(&soln3_5::squashed_sample, &lq, &lp, &quick(0), r));
        assert!(!out.passed, "{m:?} passed");
        assert!(out.message.contains(m.message()), "{m:?}: {}", out.message);
        assert!(
            !seen.contains(&out.message),
            "{m:?}: the same verdict as another mistake"
        );
        seen.push(out.message);
    }
    // The helpers with nothing wrong pass (Q not frozen in the policy loss is fine: only the
    // policy's gradient is used).
    let lq = move |n: &SacNets, b: &SacBatch, e: &Tensor, a: f64, g: f64| {
        loss_q_written(d, n, b, e, a, g)
    };
    let lp = move |n: &SacNets, b: &SacBatch, e: &Tensor, a: f64| loss_pi_written(d, n, b, e, a);
    let (out, ev) = graded(|r| ex3_5::grade(&soln3_5::squashed_sample, &lq, &lp, &quick(0), r));
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
}

// ---------------------------------------------------------------------------------------------
// The track as the learner runs it
// ---------------------------------------------------------------------------------------------

/// The ids this file covers; every one is in the EXERCISES table with a file and a solution,
/// and has at least three hints.
const TRACK_B: [&str; 3] = ["3.3", "3.4", "3.5"];

#[test]
fn track_b_is_in_the_exercise_table_with_files_and_hints() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for id in TRACK_B {
        let ex = spinup::grade::find(id).unwrap_or_else(|| panic!("{id} is not in EXERCISES"));
        let file = ex.file().unwrap();
        let text = std::fs::read_to_string(root.join(&file)).unwrap();
        if std::env::var_os("CI").is_some() {
            assert_eq!(Some(text.as_str()), ex.stub, "{}", file.display());
        }
        assert!(root.join(ex.solution_file().unwrap()).is_file());
        assert!(spinup::grade::hints::hints(id).len() >= 3, "{id}");
    }
}

/// `spinup-tutor check ID --json` on the untouched stubs, with RUST_BACKTRACE=1: a NOT YET
/// verdict that says what is missing, exit 1, and no panic or backtrace anywhere.
#[test]
fn the_stubs_fail_cleanly_through_check() {
    let exe = env!("CARGO_BIN_EXE_spinup-tutor");
    let home = tempfile::tempdir().unwrap();
    let target = std::path::PathBuf::from(exe)
        .parent()
        .and_then(|p| p.parent())
        .unwrap()
        .to_path_buf();
    for id in TRACK_B {
        let out = std::process::Command::new(exe)
            .args(["check", id, "--json"])
            .env("SPINUP_TUTOR_HOME", home.path())
            .env("CARGO_TARGET_DIR", &target)
            .env("RUST_BACKTRACE", "1")
            .stdin(std::process::Stdio::null())
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{id}: {stdout}\n{stderr}");
        let last = stdout.lines().rev().find_map(Event::parse);
        match last {
            Some(Event::Verdict {
                passed: false,
                message,
            }) => {
                assert!(message.contains("still the stub"), "{id}: {message}")
            }
            other => panic!("{id}: no verdict: {other:?}\n{stdout}"),
        }
        for text in [&stdout, &stderr] {
            assert!(
                !text.contains("panicked") && !text.contains("stack backtrace"),
                "{id}: {text}"
            );
        }
    }
}
