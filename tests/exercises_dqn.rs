//! Exercise 3.6 (DQN's loss with the target network) of the Foundations lesson, end to end.
//!
//! - The worked solution passes its grader on several seeds (the learning stage with seed 0),
//!   and the untouched starting file fails with a NOT YET that says it is the stub.
//! - Every named mistake, written as a learner would write it, gets that mistake's own verdict.
//! - Correct solutions written differently pass.
//! - The learning stage's bar: the solution reaches it over seeds 0-7, and a loss with a named
//!   mistake does not (both `#[ignore]`d sweeps: `cargo test --release --test exercises_dqn --
//!   --ignored --nocapture`).

use candle_core::{DType, Device, Result, Tensor, D};
use spinup::algos::dqn::{Batch, DqnConfig, DqnLoss, DqnQNetwork};
use spinup::grade::events::{Event, Outcome};
use spinup::grade::ex3_6::{self, Mistake};
use spinup::grade::report::Request;
use std::sync::{Arc, Mutex};

#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise3_6_soln.rs"]
mod soln3_6;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise3_6.rs"]
mod stub3_6;

#[path = "common/grading.rs"]
mod grading;
use grading::{failed_checks, graded, quick};

type LossFn = fn(&DqnQNetwork, &DqnQNetwork, &Batch, &DqnConfig) -> Result<(Tensor, Tensor)>;

fn grade(f: LossFn, req: &Request) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    graded(|r| ex3_6::grade(&f, req, r))
}

#[test]
fn solution_3_6_passes_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 2, 7] {
        let (out, ev) = grade(soln3_6::compute_loss_q, &quick(seed));
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, ev) = grade(stub3_6::compute_loss_q, &quick(0));
    assert!(!out.passed);
    assert!(out.message.contains("still the stub"), "{}", out.message);
    assert!(!failed_checks(&ev).is_empty());
}

#[test]
fn solution_3_6_learns_cartpole_seed_0() {
    let req = Request {
        seed: 0,
        ..Default::default()
    };
    let (out, ev) = grade(soln3_6::compute_loss_q, &req);
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    assert!(
        out.message.contains("DQN learns CartPole"),
        "{}",
        out.message
    );
}

// ---------------------------------------------------------------------------------------------
// A learner's loss, written from parts, with the parts that can go wrong switchable
// ---------------------------------------------------------------------------------------------

/// What the learner's loss gets wrong.
#[derive(Clone, Copy, Default)]
struct Slips {
    target_from_online: bool,
    no_done_mask: bool,
    done_inverted: bool,
    not_detached: bool,
    max_over_batch: bool,
    double_argmax_from_target: bool,
    double_valued_online: bool,
    double_ignored: bool,
    no_gamma: bool,
    gamma_099: bool,
    greedy_action: bool,
    at_next_state: bool,
    always_mse: bool,
    always_huber: bool,
    half_squares: bool,
    summed: bool,
}

fn learner(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    cfg: &DqnConfig,
    s: Slips,
) -> Result<(Tensor, Tensor)> {
    let idx = data.act.to_dtype(DType::U32)?;
    let q_sa = if s.greedy_action {
        q.forward(&data.obs)?.max(1)?
    } else if s.at_next_state {
        q.forward(&data.obs2)?.gather(&idx, 1)?.squeeze(1)?
    } else {
        q.forward(&data.obs)?.gather(&idx, 1)?.squeeze(1)?
    };
    // The network that values s' (with or without gradients).
    let net = if s.target_from_online { q } else { q_targ };
    let next_all = if s.not_detached {
        net.forward(&data.obs2)?
    } else {
        net.forward_frozen(&data.obs2)?
    };
    let next = if cfg.double && !s.double_ignored {
        let chooser = if s.double_argmax_from_target {
            q_targ
        } else {
            q
        };
        let a2 = chooser.forward_frozen(&data.obs2)?.argmax_keepdim(1)?;
        let scorer = if s.double_valued_online {
            q.forward_frozen(&data.obs2)?
        } else {
            next_all
        };
        scorer.gather(&a2, 1)?.squeeze(1)?
    } else if s.max_over_batch {
        next_all.max(0)?
    } else {
        next_all.max(1)?
    };
    let mask = if s.no_done_mask {
        data.done.ones_like()?
    } else if s.done_inverted {
        data.done.clone()
    } else {
        data.done.affine(-1.0, 1.0)?
    };
    let gamma = if s.no_gamma {
        1.0
    } else if s.gamma_099 {
        0.99
    } else {
        cfg.gamma
    };
    let y = (&data.rew + (mask * gamma)?.mul(&next)?)?;
    let y = if s.not_detached { y } else { y.detach() };
    let td = (&q_sa - &y)?;
    let huber = (cfg.loss == DqnLoss::Huber || s.always_huber) && !s.always_mse;
    let per = if s.half_squares {
        (td.sqr()? * 0.5)?
    } else if huber {
        let abs = td.abs()?;
        let c = abs.clamp(0f32, 1f32)?;
        ((c.sqr()? * 0.5)? + (abs - &c)?)?
    } else {
        td.sqr()?
    };
    let loss = if s.summed {
        per.sum_all()?
    } else {
        per.mean_all()?
    };
    Ok((loss, q_sa))
}

macro_rules! slip {
    ($name:ident, $field:ident) => {
        fn $name(
            q: &DqnQNetwork,
            t: &DqnQNetwork,
            d: &Batch,
            c: &DqnConfig,
        ) -> Result<(Tensor, Tensor)> {
            learner(
                q,
                t,
                d,
                c,
                Slips {
                    $field: true,
                    ..Default::default()
                },
            )
        }
    };
}

slip!(l_target_from_online, target_from_online);
slip!(l_no_done_mask, no_done_mask);
slip!(l_done_inverted, done_inverted);
slip!(l_not_detached, not_detached);
slip!(l_max_over_batch, max_over_batch);
slip!(l_double_argmax_from_target, double_argmax_from_target);
slip!(l_double_valued_online, double_valued_online);
slip!(l_double_ignored, double_ignored);
slip!(l_no_gamma, no_gamma);
slip!(l_gamma_099, gamma_099);
slip!(l_greedy_action, greedy_action);
slip!(l_at_next_state, at_next_state);
slip!(l_always_mse, always_mse);
slip!(l_always_huber, always_huber);
slip!(l_half_squares, half_squares);
slip!(l_summed, summed);

fn l_right(q: &DqnQNetwork, t: &DqnQNetwork, d: &Batch, c: &DqnConfig) -> Result<(Tensor, Tensor)> {
    learner(q, t, d, c, Slips::default())
}

#[test]
fn the_written_out_learner_without_slips_passes() {
    for seed in [0, 3] {
        let (out, ev) = grade(l_right, &quick(seed));
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    }
}

#[test]
fn wrong_3_6_losses_get_their_named_verdicts() {
    let cases: [(LossFn, Mistake); 17] = [
        (l_target_from_online, Mistake::TargetFromOnline),
        (l_no_done_mask, Mistake::NoDoneMask),
        (l_done_inverted, Mistake::DoneInverted),
        (l_not_detached, Mistake::GradThroughTarget),
        (l_max_over_batch, Mistake::MaxOverBatch),
        (l_double_argmax_from_target, Mistake::DoubleArgmaxFromTarget),
        (l_double_ignored, Mistake::DoubleArgmaxFromTarget),
        (l_double_valued_online, Mistake::DoubleAllOnline),
        (l_no_gamma, Mistake::NoGamma),
        (l_gamma_099, Mistake::GammaHardCoded),
        (l_greedy_action, Mistake::GreedyAction),
        (l_at_next_state, Mistake::QAtNextState),
        (l_always_mse, Mistake::MseInsteadOfHuber),
        (l_always_huber, Mistake::HuberInsteadOfMse),
        (l_half_squares, Mistake::HalfSquares),
        (l_summed, Mistake::SumOverBatch),
        (l_double_always, Mistake::DoubleAlways),
    ];
    for (f, mistake) in cases {
        for seed in [0, 1] {
            let (out, ev) = grade(f, &quick(seed));
            assert!(!out.passed, "{mistake:?} passed");
            assert!(
                out.message.contains(mistake.message()),
                "{mistake:?}, seed {seed}: {}\n{:#?}",
                out.message,
                failed_checks(&ev)
            );
        }
    }
}

/// Double DQN whatever cfg.double says.
fn l_double_always(
    q: &DqnQNetwork,
    t: &DqnQNetwork,
    d: &Batch,
    c: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    let cfg = DqnConfig {
        double: true,
        ..c.clone()
    };
    learner(q, t, d, &cfg, Slips::default())
}

/// Both slips of the target at once are named as two parts.
fn l_two_slips(
    q: &DqnQNetwork,
    t: &DqnQNetwork,
    d: &Batch,
    c: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    learner(
        q,
        t,
        d,
        c,
        Slips {
            no_done_mask: true,
            no_gamma: true,
            ..Default::default()
        },
    )
}

#[test]
fn two_slips_at_once_are_both_named() {
    let (out, _) = grade(l_two_slips, &quick(0));
    assert!(!out.passed);
    assert!(out.message.contains("Two parts differ"), "{}", out.message);
    assert!(
        out.message.contains(Mistake::NoDoneMask.message()),
        "{}",
        out.message
    );
    assert!(
        out.message.contains(Mistake::NoGamma.message()),
        "{}",
        out.message
    );
}

// ---------------------------------------------------------------------------------------------
// Correct, written differently
// ---------------------------------------------------------------------------------------------

/// One-hot rows instead of gather, `where_cond` for double DQN's pick, Huber as
/// c^2 / 2 + |x| - c with c = min(|x|, 1), a mask from a comparison.
fn l_one_hot(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    cfg: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    let q_all = q.forward(&data.obs)?;
    let n_acts = q_all.dim(D::Minus1)?;
    let acts: Vec<f32> = data.act.flatten_all()?.to_vec1()?;
    let mut hot = vec![0f32; acts.len() * n_acts];
    for (i, a) in acts.iter().enumerate() {
        hot[i * n_acts + *a as usize] = 1.0;
    }
    let hot = Tensor::from_vec(hot, (acts.len(), n_acts), &Device::Cpu)?;
    let q_sa = (q_all * hot)?.sum(D::Minus1)?;
    let targ = q_targ.forward_frozen(&data.obs2)?;
    let next = if cfg.double {
        let a2 = q.forward_frozen(&data.obs2)?.argmax(D::Minus1)?;
        let a2 = a2.to_vec1::<u32>()?;
        let rows = targ.to_vec2::<f32>()?;
        let picked: Vec<f32> = rows.iter().zip(&a2).map(|(r, a)| r[*a as usize]).collect();
        Tensor::from_vec(picked, acts.len(), &Device::Cpu)?
    } else {
        targ.max_keepdim(D::Minus1)?.flatten_all()?
    };
    let live = data.done.lt(0.5)?.to_dtype(DType::F32)?;
    let y = data.rew.add(&(live.mul(&next)? * cfg.gamma)?)?.detach();
    let td = q_sa.sub(&y)?;
    let loss = match cfg.loss {
        DqnLoss::Mse => (td.sqr()?.sum_all()? / acts.len() as f64)?,
        DqnLoss::Huber => {
            let abs = td.abs()?;
            let c = abs.minimum(1f32)?;
            ((c.sqr()? * 0.5)? + abs.sub(&c)?)?.mean_all()?
        }
    };
    Ok((loss, q_sa))
}

#[test]
fn a_correct_3_6_written_differently_passes() {
    for seed in [0, 5] {
        let (out, ev) = grade(l_one_hot, &quick(seed));
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    }
}

fn l_panics(
    _q: &DqnQNetwork,
    _t: &DqnQNetwork,
    data: &Batch,
    _c: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    let v: Vec<f32> = data.rew.to_vec1()?;
    Tensor::new(v[1000], &Device::Cpu).map(|t| (t.clone(), t))
}

fn l_float_gather(
    q: &DqnQNetwork,
    t: &DqnQNetwork,
    data: &Batch,
    c: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    let q_sa = q.forward(&data.obs)?.gather(&data.act, 1)?.squeeze(1)?;
    let (loss, _) = l_right(q, t, data, c)?;
    Ok((loss, q_sa))
}

fn l_unsqueezed(
    q: &DqnQNetwork,
    t: &DqnQNetwork,
    data: &Batch,
    c: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    let idx = data.act.to_dtype(DType::U32)?;
    let q_sa = q.forward(&data.obs)?.gather(&idx, 1)?;
    let y = t.forward_frozen(&data.obs2)?.max(1)?;
    let y = (&data.rew + (data.done.affine(-1.0, 1.0)? * c.gamma)?.mul(&y)?)?.detach();
    let loss = q_sa.broadcast_sub(&y)?.sqr()?;
    Ok((loss, q_sa))
}

#[test]
fn panics_and_shape_slips_are_clear_failures() {
    let (out, _) = grade(l_panics, &quick(0));
    assert!(!out.passed);
    assert!(
        out.message.contains("panicked") && out.message.contains("index out of bounds"),
        "{}",
        out.message
    );
    let (out, _) = grade(l_float_gather, &quick(0));
    assert!(!out.passed);
    assert!(
        out.message.contains("to_dtype(DType::U32)"),
        "{}",
        out.message
    );
    let (out, _) = grade(l_unsqueezed, &quick(0));
    assert!(!out.passed);
    assert!(
        out.message.contains("[batch, batch]") || out.message.contains("squeeze"),
        "{}",
        out.message
    );
}

// ---------------------------------------------------------------------------------------------
// The learning stage's bar
// ---------------------------------------------------------------------------------------------

fn best(returns: &[f64]) -> f64 {
    returns.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

#[test]
#[ignore = "a sweep of 8 DQN runs: cargo test --release --test exercises_dqn -- --ignored --nocapture"]
fn the_solution_passes_the_learning_stage_over_seeds_0_to_7() {
    let mut bests = Vec::new();
    for seed in 0..8 {
        let f: LossFn = soln3_6::compute_loss_q;
        let returns = ex3_6::learning_run(&f, None, seed, None).unwrap();
        eprintln!("solution seed {seed}: AverageTestEpRet by epoch {returns:.1?}");
        bests.push(best(&returns));
    }
    eprintln!("best epochs {bests:.1?}, bar {}", ex3_6::BAR);
    assert!(bests.iter().all(|b| *b >= ex3_6::BAR), "{bests:?}");
}

#[test]
#[ignore = "DQN runs with mistaken losses: cargo test --release --test exercises_dqn -- --ignored --nocapture"]
fn losses_with_named_mistakes_do_not_reach_the_bar() {
    let mistaken: [(&str, LossFn); 3] = [
        ("no done mask", l_no_done_mask),
        ("done mask inverted", l_done_inverted),
        ("greedy action's Q", l_greedy_action),
    ];
    for (name, f) in mistaken {
        for seed in 0..3 {
            let returns = ex3_6::learning_run(&f, None, seed, None).unwrap();
            eprintln!("{name} seed {seed}: AverageTestEpRet by epoch {returns:.1?}");
            assert!(
                best(&returns) < ex3_6::BAR,
                "{name}, seed {seed}: {returns:?}"
            );
        }
    }
}
