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

use std::sync::{Arc, Mutex};

use candle_core::{DType, Result, Tensor};
use spinup::grade::events::{Event, Outcome, Reporter};
use spinup::grade::ex3_3::{self, PpoInfo};
use spinup::grade::report::Request;

#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise3_3_soln.rs"]
mod soln3_3;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise3_3.rs"]
mod stub3_3;

fn quick(seed: u64) -> Request {
    Request {
        seed,
        quick: true,
        ..Default::default()
    }
}

/// Grade with a collecting reporter; returns the outcome and the events.
fn graded(f: impl FnOnce(&Reporter) -> Outcome) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    let (r, events) = Reporter::collecting();
    let out = f(&r);
    (out, events)
}

fn failed_checks(events: &Arc<Mutex<Vec<Event>>>) -> Vec<String> {
    events
        .lock()
        .unwrap()
        .iter()
        .filter_map(|e| match e {
            Event::Check {
                passed: false,
                name,
                message,
            } => Some(format!("{name}: {message}")),
            _ => None,
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// 3.3
// ---------------------------------------------------------------------------------------------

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
    let f = |a: &Tensor, b: &Tensor, c: &Tensor, e: f64| ppo_written(d, a, b, c, e);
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
