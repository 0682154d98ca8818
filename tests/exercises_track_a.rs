//! Exercises 0.1, 3.1 and 3.2 of the hands-on track, end to end (engineer E1's part of issue 17).
//!
//! - Every worked solution passes its grader on several seeds, and every untouched starting file
//!   (the pristine copies in `src/grade/stubs/`) fails with a NOT YET that says what is missing.
//!   The files are compiled into this test with `#[path]` modules and handed to the graders
//!   in-process.
//! - For every named mistake, a learner's function that makes it, and the verdict it must get.
//! - Correct solutions written differently from the worked one pass.
//! - The learning stages (3.1 on CartPole-v1, 3.2 through PPO) with seed 0.

use std::sync::{Arc, Mutex};

use spinup::grade::events::{Event, Outcome, Reporter};
use spinup::grade::ex0_1;
use spinup::grade::report::Request;

#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise0_1_soln.rs"]
mod soln0_1;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise0_1.rs"]
mod stub0_1;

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
// 0.1
// ---------------------------------------------------------------------------------------------

type Dc = fn(&[f32], f32) -> Vec<f32>;
type Rtg = fn(&[f32], &[bool], f32) -> Vec<f32>;

fn grade_0_1(dc: Dc, rtg: Rtg, seed: u64) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    graded(|r| ex0_1::grade(&dc, &rtg, &quick(seed), r))
}

#[test]
fn solution_0_1_passes_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 2, 7] {
        let (out, ev) = grade_0_1(soln0_1::discount_cumsum, soln0_1::reward_to_go, seed);
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, ev) = grade_0_1(stub0_1::discount_cumsum, stub0_1::reward_to_go, 0);
    assert!(!out.passed);
    assert!(
        out.message.contains("discount_cumsum still the stub"),
        "{}",
        out.message
    );
    assert!(!failed_checks(&ev).is_empty());
    // discount_cumsum written, reward_to_go still the stub.
    let (out, _) = grade_0_1(soln0_1::discount_cumsum, stub0_1::reward_to_go, 0);
    assert!(
        out.message.contains("reward_to_go still the stub"),
        "{}",
        out.message
    );
}

/// Correct, but written differently: powers of gamma, forward loops, episodes split by
/// `split_inclusive`.
fn dc_by_powers(x: &[f32], g: f32) -> Vec<f32> {
    (0..x.len())
        .map(|t| {
            x[t..]
                .iter()
                .enumerate()
                .map(|(k, v)| g.powi(k as i32) * v)
                .sum()
        })
        .collect()
}

fn rtg_by_episodes(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    let idx: Vec<usize> = (0..rews.len()).collect();
    idx.split_inclusive(|&t| dones[t])
        .flat_map(|ep| dc_by_powers(&rews[ep[0]..=ep[ep.len() - 1]], g))
        .collect()
}

fn rtg_one_pass(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    let mut out = vec![0.0; rews.len()];
    let mut acc = 0.0;
    for t in (0..rews.len()).rev() {
        if dones[t] {
            acc = 0.0;
        }
        acc = rews[t] + g * acc;
        out[t] = acc;
    }
    out
}

#[test]
fn correct_0_1_solutions_written_differently_pass() {
    for seed in [0, 3] {
        let (out, ev) = grade_0_1(dc_by_powers, rtg_by_episodes, seed);
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
        let (out, ev) = grade_0_1(soln0_1::discount_cumsum, rtg_one_pass, seed);
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    }
}

fn dc_forward(x: &[f32], g: f32) -> Vec<f32> {
    let mut acc = 0.0;
    x.iter()
        .map(|v| {
            acc = v + g * acc;
            acc
        })
        .collect()
}

fn dc_pushed_backwards(x: &[f32], g: f32) -> Vec<f32> {
    let mut out = Vec::new();
    let mut acc = 0.0;
    for t in (0..x.len()).rev() {
        acc = x[t] + g * acc;
        out.push(acc);
    }
    out
}

fn dc_gamma_one_step_off(x: &[f32], g: f32) -> Vec<f32> {
    let mut out = vec![0.0; x.len()];
    let mut acc = 0.0;
    for t in (0..x.len()).rev() {
        acc = g * (x[t] + acc);
        out[t] = acc;
    }
    out
}

fn dc_skips_current(x: &[f32], g: f32) -> Vec<f32> {
    let mut out = vec![0.0; x.len()];
    let mut acc = 0.0;
    for t in (0..x.len()).rev() {
        out[t] = acc;
        acc = x[t] + g * acc;
    }
    out
}

fn dc_absolute_exponent(x: &[f32], g: f32) -> Vec<f32> {
    (0..x.len())
        .map(|t| (t..x.len()).map(|k| g.powi(k as i32) * x[k]).sum())
        .collect()
}

fn dc_undiscounted(x: &[f32], _g: f32) -> Vec<f32> {
    dc_by_powers(x, 1.0)
}

fn dc_wrong_length(x: &[f32], g: f32) -> Vec<f32> {
    let mut y = soln0_1::discount_cumsum(x, g);
    y.push(0.0);
    y
}

fn dc_panics(x: &[f32], _g: f32) -> Vec<f32> {
    vec![x[x.len() + 2]]
}

#[test]
fn wrong_discount_cumsums_are_named() {
    use ex0_1::Mistake;
    let cases: [(Dc, Mistake); 6] = [
        (dc_forward, Mistake::SummedForward),
        (dc_pushed_backwards, Mistake::Reversed),
        (dc_gamma_one_step_off, Mistake::GammaOneStepOff),
        (dc_skips_current, Mistake::SkipsCurrentReward),
        (dc_absolute_exponent, Mistake::ExponentFromBufferStart),
        (dc_undiscounted, Mistake::Undiscounted),
    ];
    for (f, mistake) in cases {
        let (out, _) = grade_0_1(f, soln0_1::reward_to_go, 0);
        assert!(!out.passed, "{mistake:?} passed");
        assert!(
            out.message.contains(mistake.message()),
            "{mistake:?}: {}",
            out.message
        );
    }
    let (out, _) = grade_0_1(dc_wrong_length, soln0_1::reward_to_go, 0);
    assert!(
        out.message.contains("returned 4 values for 3 inputs"),
        "{}",
        out.message
    );
    let (out, _) = grade_0_1(dc_panics, soln0_1::reward_to_go, 0);
    assert!(
        out.message.contains("panicked") && out.message.contains("index out of bounds"),
        "{}",
        out.message
    );
}

fn rtg_no_reset(rews: &[f32], _dones: &[bool], g: f32) -> Vec<f32> {
    soln0_1::discount_cumsum(rews, g)
}

fn rtg_reset_early(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    let mut out = vec![0.0; rews.len()];
    let mut acc = 0.0;
    for t in (0..rews.len()).rev() {
        acc = rews[t] + g * acc;
        out[t] = acc;
        if dones[t] {
            acc = 0.0;
        }
    }
    out
}

/// Splits into episodes and applies `f` to each.
fn per_episode(rews: &[f32], dones: &[bool], f: impl Fn(&[f32]) -> Vec<f32>) -> Vec<f32> {
    let mut out = Vec::new();
    let mut start = 0;
    for t in 0..rews.len() {
        if dones[t] {
            out.extend(f(&rews[start..=t]));
            start = t + 1;
        }
    }
    out
}

fn rtg_buffer_exponent(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    // gamma^k with k the index in the buffer.
    let mut out = Vec::new();
    let mut start = 0;
    for t in 0..rews.len() {
        if dones[t] {
            for i in start..=t {
                out.push((i..=t).map(|k| g.powi(k as i32) * rews[k]).sum());
            }
            start = t + 1;
        }
    }
    out
}

fn rtg_episode_exponent(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    per_episode(rews, dones, |ep| dc_absolute_exponent(ep, g))
}

fn rtg_whole_episode(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    per_episode(rews, dones, |ep| {
        let r0 = soln0_1::discount_cumsum(ep, g)[0];
        vec![r0; ep.len()]
    })
}

fn rtg_undiscounted(rews: &[f32], dones: &[bool], _g: f32) -> Vec<f32> {
    per_episode(rews, dones, |ep| soln0_1::discount_cumsum(ep, 1.0))
}

fn rtg_forward(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    per_episode(rews, dones, |ep| dc_forward(ep, g))
}

fn rtg_gamma_off(rews: &[f32], dones: &[bool], g: f32) -> Vec<f32> {
    per_episode(rews, dones, |ep| dc_gamma_one_step_off(ep, g))
}

#[test]
fn wrong_reward_to_gos_are_named() {
    use ex0_1::Mistake;
    let cases: [(Rtg, Mistake); 8] = [
        (rtg_no_reset, Mistake::NoResetAtBoundaries),
        (rtg_reset_early, Mistake::ResetOneStepEarly),
        (rtg_buffer_exponent, Mistake::ExponentFromBufferStart),
        (rtg_episode_exponent, Mistake::ExponentFromEpisodeStart),
        (rtg_whole_episode, Mistake::WholeEpisodeReturn),
        (rtg_undiscounted, Mistake::Undiscounted),
        (rtg_forward, Mistake::SummedForward),
        (rtg_gamma_off, Mistake::GammaOneStepOff),
    ];
    let mut verdicts = std::collections::HashSet::new();
    for (f, mistake) in cases {
        let (out, _) = grade_0_1(soln0_1::discount_cumsum, f, 0);
        assert!(!out.passed, "{mistake:?} passed");
        assert!(
            out.message.contains(mistake.message()),
            "{mistake:?}: {}",
            out.message
        );
        assert!(out.message.starts_with("reward_to_go:"), "{}", out.message);
        verdicts.insert(out.message);
    }
    assert_eq!(verdicts.len(), cases.len(), "two mistakes share a verdict");
}
