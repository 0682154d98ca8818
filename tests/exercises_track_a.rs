//! Exercises 0.1, 3.1 and 3.2 of the hands-on track, end to end (engineer E1's part of issue 17).
//!
//! - Every worked solution passes its grader on several seeds, and every untouched starting file
//!   (the pristine copies in `src/grade/stubs/`) fails with a NOT YET that says what is missing.
//!   The files are compiled into this test with `#[path]` modules and handed to the graders
//!   in-process.
//! - For every named mistake, a learner's function that makes it, and the verdict it must get.
//! - Correct solutions written differently from the worked one pass.
//! - The learning stages (3.1 on CartPole-v1, 3.2 through PPO) with seed 0.
//!
//! The meta-test over the whole track (every stub fails, every solution passes) is in
//! `tests/exercises.rs`.

use std::sync::{Arc, Mutex};

use candle_core::{Result, Tensor};
use spinup::grade::events::{Event, Outcome};
use spinup::grade::ex0_1;
use spinup::grade::ex3_1::{self, Weighting};
use spinup::grade::ex3_2::{self, Path, PathEnd};
use spinup::grade::report::Request;
use spinup::nn::Actor;

#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise0_1_soln.rs"]
mod soln0_1;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise3_1_soln.rs"]
mod soln3_1;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise3_2_soln.rs"]
mod soln3_2;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise0_1.rs"]
mod stub0_1;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise3_1.rs"]
mod stub3_1;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise3_2.rs"]
mod stub3_2;

#[path = "common/grading.rs"]
mod grading;
use grading::{failed_checks, graded, quick};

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
    for f in failed_checks(&ev) {
        assert!(f.contains("still the stub"), "{f}");
    }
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
    for (t, &done) in dones.iter().enumerate() {
        if done {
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

// ---------------------------------------------------------------------------------------------
// 3.1
// ---------------------------------------------------------------------------------------------

type Weights = fn(&[f32], &[bool], Weighting) -> Vec<f32>;
type Loss = fn(&dyn Actor, &Tensor, &Tensor, &Tensor) -> Result<Tensor>;

fn grade_3_1(w: Weights, l: Loss, req: &Request) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    graded(|r| ex3_1::grade(&w, &l, req, r))
}

#[test]
fn solution_3_1_passes_the_quick_checks_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 2] {
        let (out, ev) = grade_3_1(soln3_1::batch_weights, soln3_1::compute_loss, &quick(seed));
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, _) = grade_3_1(stub3_1::batch_weights, stub3_1::compute_loss, &quick(0));
    assert!(!out.passed);
    assert!(
        out.message.contains("batch_weights still the stub"),
        "{}",
        out.message
    );
    let (out, _) = grade_3_1(soln3_1::batch_weights, stub3_1::compute_loss, &quick(0));
    assert!(!out.passed);
    assert!(
        out.message.contains("compute_loss still the stub"),
        "{}",
        out.message
    );
}

/// Correct, written differently: one backward pass for both weightings; the loss as a sum
/// divided by the batch size.
fn weights_one_pass(rews: &[f32], dones: &[bool], w: Weighting) -> Vec<f32> {
    let n = rews.len();
    let mut rtg = vec![0.0; n];
    let mut acc = 0.0;
    for t in (0..n).rev() {
        if dones[t] {
            acc = 0.0;
        }
        acc += rews[t];
        rtg[t] = acc;
    }
    if w == Weighting::RewardToGo {
        return rtg;
    }
    // R(tau) is the reward-to-go of the episode's first step.
    let mut out = vec![0.0; n];
    let mut first = 0;
    for t in 0..n {
        if t == 0 || dones[t - 1] {
            first = t;
        }
        out[t] = rtg[first];
    }
    out
}

fn loss_as_sum(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    let n = obs.dim(0)? as f64;
    let logp = pi.distribution(obs)?.log_prob(act)?;
    (logp.neg()? * w.detach())?.sum_all()?.affine(1.0 / n, 0.0)
}

#[test]
fn correct_3_1_solutions_written_differently_pass() {
    let (out, ev) = grade_3_1(weights_one_pass, loss_as_sum, &quick(4));
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
}

fn w_always_episode_return(r: &[f32], d: &[bool], _w: Weighting) -> Vec<f32> {
    soln3_1::batch_weights(r, d, Weighting::EpisodeReturn)
}
fn w_always_rtg(r: &[f32], d: &[bool], _w: Weighting) -> Vec<f32> {
    soln3_1::batch_weights(r, d, Weighting::RewardToGo)
}
fn w_buffer_total(r: &[f32], d: &[bool], w: Weighting) -> Vec<f32> {
    match w {
        Weighting::EpisodeReturn => vec![r.iter().sum(); r.len()],
        Weighting::RewardToGo => soln3_1::batch_weights(r, d, w),
    }
}
fn w_rtg_across(r: &[f32], d: &[bool], w: Weighting) -> Vec<f32> {
    match w {
        Weighting::EpisodeReturn => soln3_1::batch_weights(r, d, w),
        Weighting::RewardToGo => soln0_1::discount_cumsum(r, 1.0),
    }
}
fn w_so_far(r: &[f32], d: &[bool], w: Weighting) -> Vec<f32> {
    match w {
        Weighting::EpisodeReturn => soln3_1::batch_weights(r, d, w),
        Weighting::RewardToGo => {
            let mut acc = 0.0;
            (0..r.len())
                .map(|t| {
                    if t > 0 && d[t - 1] {
                        acc = 0.0;
                    }
                    acc += r[t];
                    acc
                })
                .collect()
        }
    }
}
fn w_rtg_without_current(r: &[f32], d: &[bool], w: Weighting) -> Vec<f32> {
    match w {
        Weighting::EpisodeReturn => soln3_1::batch_weights(r, d, w),
        Weighting::RewardToGo => {
            let rtg = soln3_1::batch_weights(r, d, w);
            (0..r.len()).map(|t| rtg[t] - r[t]).collect()
        }
    }
}
fn w_discounted_return(r: &[f32], d: &[bool], w: Weighting) -> Vec<f32> {
    match w {
        Weighting::EpisodeReturn => {
            let rtg = soln0_1::reward_to_go(r, d, 0.99);
            let mut out = vec![0.0; r.len()];
            let mut first = 0;
            for t in 0..r.len() {
                if t == 0 || d[t - 1] {
                    first = t;
                }
                out[t] = rtg[first];
            }
            out
        }
        Weighting::RewardToGo => soln3_1::batch_weights(r, d, w),
    }
}
fn w_discounted_rtg(r: &[f32], d: &[bool], w: Weighting) -> Vec<f32> {
    match w {
        Weighting::EpisodeReturn => soln3_1::batch_weights(r, d, w),
        Weighting::RewardToGo => soln0_1::reward_to_go(r, d, 0.99),
    }
}

#[test]
fn wrong_3_1_weights_are_named() {
    use ex3_1::WeightMistake as M;
    let cases: [(Weights, M); 8] = [
        (w_always_episode_return, M::EpisodeReturnForRewardToGo),
        (w_always_rtg, M::RewardToGoForEpisodeReturn),
        (w_buffer_total, M::BufferTotal),
        (w_rtg_across, M::RewardToGoAcrossEpisodes),
        (w_so_far, M::RewardSoFar),
        (w_rtg_without_current, M::RewardToGoWithoutCurrent),
        (w_discounted_return, M::DiscountedReturn),
        (w_discounted_rtg, M::DiscountedRewardToGo),
    ];
    let mut verdicts = std::collections::HashSet::new();
    for (f, m) in cases {
        let (out, _) = grade_3_1(f, soln3_1::compute_loss, &quick(0));
        assert!(!out.passed, "{m:?} passed");
        assert!(out.message.contains(m.message()), "{m:?}: {}", out.message);
        verdicts.insert(m.message());
    }
    assert_eq!(verdicts.len(), cases.len());
}

fn logp(pi: &dyn Actor, obs: &Tensor, act: &Tensor) -> Result<Tensor> {
    pi.distribution(obs)?.log_prob(act)
}
fn l_no_minus(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    (logp(pi, obs, act)? * w.detach())?.mean_all()
}
fn l_not_detached(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    (logp(pi, obs, act)? * w)?.mean_all()?.neg()
}
fn l_sum(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    (logp(pi, obs, act)? * w.detach())?.sum_all()?.neg()
}
fn l_greedy(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    let _ = act;
    let dist = pi.distribution(obs)?;
    (dist.log_prob(&dist.mode()?)? * w.detach())?
        .mean_all()?
        .neg()
}
fn l_all_actions(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    let _ = act;
    // log_softmax of the logits, summed over the actions.
    let dist = pi.distribution(obs)?;
    let n = obs.dim(0)?;
    let mut total = Tensor::zeros(n, candle_core::DType::F32, &candle_core::Device::Cpu)?;
    for a in 0..2 {
        let act = Tensor::full(a as f32, n, &candle_core::Device::Cpu)?;
        total = (total + dist.log_prob(&act)?)?;
    }
    (total * w.detach())?.mean_all()?.neg()
}
fn l_prob(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    (logp(pi, obs, act)?.exp()? * w.detach())?.mean_all()?.neg()
}
fn l_product_of_means(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    (logp(pi, obs, act)?.mean_all()? * w.detach().mean_all()?)?.neg()
}
fn l_not_reduced(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    (logp(pi, obs, act)? * w.detach())?.neg()
}
fn l_through_a_vec(pi: &dyn Actor, obs: &Tensor, act: &Tensor, w: &Tensor) -> Result<Tensor> {
    let v = soln3_1::compute_loss(pi, obs, act, w)?.to_scalar::<f32>()?;
    Tensor::new(v, &candle_core::Device::Cpu)
}

#[test]
fn wrong_3_1_losses_are_named() {
    use ex3_1::LossMistake as M;
    let cases: [(Loss, M); 7] = [
        (l_no_minus, M::MissingMinus),
        (l_not_detached, M::WeightsNotDetached),
        (l_sum, M::SumInsteadOfMean),
        (l_greedy, M::GreedyAction),
        (l_all_actions, M::AllActions),
        (l_prob, M::ProbabilityNotLog),
        (l_product_of_means, M::ProductOfMeans),
    ];
    let mut verdicts = std::collections::HashSet::new();
    for (f, m) in cases {
        let (out, ev) = grade_3_1(soln3_1::batch_weights, f, &quick(0));
        assert!(!out.passed, "{m:?} passed");
        assert!(
            out.message.contains(m.message()),
            "{m:?}: {} {:?}",
            out.message,
            failed_checks(&ev)
        );
        verdicts.insert(m.message());
    }
    assert_eq!(verdicts.len(), cases.len());
    let (out, _) = grade_3_1(soln3_1::batch_weights, l_not_reduced, &quick(0));
    assert!(
        out.message
            .contains("has shape [6], expected a single number"),
        "{}",
        out.message
    );
    let (out, _) = grade_3_1(soln3_1::batch_weights, l_through_a_vec, &quick(0));
    assert!(
        out.message
            .contains("no gradient reaches the policy's parameters"),
        "{}",
        out.message
    );
}

fn learn_3_1(w: Weights, l: Loss, seed: u64) -> (Outcome, Vec<f64>, f64) {
    let t = std::time::Instant::now();
    let req = Request {
        seed,
        ..Default::default()
    };
    let (out, ev) = grade_3_1(w, l, &req);
    let rets: Vec<f64> = ev
        .lock()
        .unwrap()
        .iter()
        .filter_map(|e| match e {
            Event::Epoch { row, .. } => row.get("AverageEpRet"),
            _ => None,
        })
        .collect();
    let secs = t.elapsed().as_secs_f64();
    eprintln!(
        "3.1 seed {seed}: {} in {secs:.1} s; AverageEpRet {:?}",
        out.message,
        rets.iter().map(|r| r.round()).collect::<Vec<_>>()
    );
    (out, rets, secs)
}

#[test]
fn solution_3_1_learns_cartpole_seed_0() {
    let (out, rets, _) = learn_3_1(soln3_1::batch_weights, soln3_1::compute_loss, 0);
    assert_eq!(rets.len(), ex3_1::EPOCHS);
    assert!(out.passed, "{out:?}");
}

#[test]
#[ignore = "5 learning runs; run with --ignored"]
fn solution_3_1_learns_for_seeds_0_to_4() {
    let fails: Vec<String> = (0..5)
        .filter_map(|s| {
            let (o, _, _) = learn_3_1(soln3_1::batch_weights, soln3_1::compute_loss, s);
            (!o.passed).then(|| format!("seed {s}: {}", o.message))
        })
        .collect();
    assert!(fails.is_empty(), "{fails:#?}");
}

// ---------------------------------------------------------------------------------------------
// 3.2
// ---------------------------------------------------------------------------------------------

type Norm = fn(&[f32]) -> Vec<f32>;

fn grade_3_2(
    f: impl Fn(&Path, f32, f32) -> (Vec<f32>, Vec<f32>) + Clone + Send + Sync + 'static,
    n: impl Fn(&[f32]) -> Vec<f32> + Clone + Send + Sync + 'static,
    seed: u64,
) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    graded(|r| ex3_2::grade(&f, &n, &quick(seed), r))
}

#[test]
fn solution_3_2_passes_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 2, 9] {
        let (out, ev) = grade_3_2(soln3_2::finish_path, soln3_2::normalize_advantages, seed);
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, ev) = grade_3_2(stub3_2::finish_path, stub3_2::normalize_advantages, 0);
    assert!(!out.passed);
    // Every path says so, the one-step ones too (per-path normalisation also gives 0 there).
    for f in failed_checks(&ev) {
        assert!(f.contains("still the stub"), "{f}");
    }
    assert!(
        out.message.contains("finish_path still the stub"),
        "{}",
        out.message
    );
    let (out, _) = grade_3_2(soln3_2::finish_path, stub3_2::normalize_advantages, 0);
    assert!(
        out.message.contains("normalize_advantages still the stub"),
        "{}",
        out.message
    );
}

/// The learner's finish_path with one part written wrong (`Learner::default()` is right).
#[derive(Clone, Copy, Default)]
struct Learner {
    no_boot_on_cut: bool,
    boot_terminal: bool,
    swap: bool,
    delta_no_gamma: bool,
    delta_no_next: bool,
    sum_gamma_only: bool,
    sum_lambda_only: bool,
    adv_is_delta: bool,
    norm_per_path: bool,
    ret_no_boot: bool,
    ret_boot_terminal: bool,
    ret_adv_plus_v: bool,
    ret_undiscounted: bool,
    ret_gamma_lambda: bool,
}

impl Learner {
    fn finish(&self, p: &Path, gamma: f32, lam: f32) -> (Vec<f32>, Vec<f32>) {
        let (g, l) = if self.swap {
            (lam, gamma)
        } else {
            (gamma, lam)
        };
        let cut = p.end != PathEnd::Terminated;
        let boot = if cut {
            !self.no_boot_on_cut
        } else {
            self.boot_terminal
        };
        let last = if boot { p.v_last } else { 0.0 };
        let n = p.rews.len();
        let next = |t: usize| if t + 1 < n { p.vals[t + 1] } else { last };
        let deltas: Vec<f32> = (0..n)
            .map(|t| {
                let nv = if self.delta_no_next {
                    0.0
                } else if self.delta_no_gamma {
                    next(t)
                } else {
                    g * next(t)
                };
                p.rews[t] + nv - p.vals[t]
            })
            .collect();
        let ret_last = if self.ret_no_boot {
            0.0
        } else if self.ret_boot_terminal {
            p.v_last
        } else {
            last
        };
        let ret_d = if self.ret_undiscounted {
            1.0
        } else if self.ret_gamma_lambda {
            gamma * lam
        } else {
            g
        };
        let mut rews = p.rews.to_vec();
        rews.push(ret_last);
        let mut ret = soln0_1::discount_cumsum(&rews, ret_d);
        ret.pop();
        let mut adv = if self.adv_is_delta {
            deltas
        } else if self.sum_gamma_only {
            soln0_1::discount_cumsum(&deltas, g)
        } else if self.sum_lambda_only {
            soln0_1::discount_cumsum(&deltas, l)
        } else {
            soln0_1::discount_cumsum(&deltas, g * l)
        };
        if self.ret_adv_plus_v {
            ret = (0..n).map(|t| adv[t] + p.vals[t]).collect();
        }
        if self.norm_per_path {
            adv = soln3_2::normalize_advantages(&adv);
        }
        (adv, ret)
    }
}

/// Correct, written differently: the sums as explicit powers, the sample std.
fn finish_by_powers(p: &Path, g: f32, l: f32) -> (Vec<f32>, Vec<f32>) {
    let n = p.rews.len();
    let last = if p.end == PathEnd::Terminated {
        0.0
    } else {
        p.v_last
    };
    let v = |t: usize| if t < n { p.vals[t] } else { last };
    let delta = |t: usize| p.rews[t] + g * v(t + 1) - v(t);
    let adv = (0..n)
        .map(|t| {
            (t..n)
                .map(|k| (g * l).powi((k - t) as i32) * delta(k))
                .sum()
        })
        .collect();
    let ret = (0..n)
        .map(|t| {
            (t..n)
                .map(|k| g.powi((k - t) as i32) * p.rews[k])
                .sum::<f32>()
                + g.powi((n - t) as i32) * last
        })
        .collect();
    (adv, ret)
}

fn norm_sample_std(adv: &[f32]) -> Vec<f32> {
    let n = adv.len() as f32;
    let mean = adv.iter().sum::<f32>() / n;
    let var = adv.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / (n - 1.0).max(1.0);
    adv.iter()
        .map(|a| (a - mean) / (var.sqrt() + 1e-8))
        .collect()
}

#[test]
fn correct_3_2_solutions_written_differently_pass() {
    for seed in [0, 5] {
        let (out, ev) = grade_3_2(finish_by_powers, norm_sample_std, seed);
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
        let right = Learner::default();
        let (out, ev) = grade_3_2(
            move |p: &Path, g, l| right.finish(p, g, l),
            soln3_2::normalize_advantages,
            seed,
        );
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    }
}

#[test]
fn wrong_3_2_implementations_are_named() {
    use ex3_2::Mistake as M;
    let d = Learner::default();
    let cases: [(Learner, M); 14] = [
        (Learner { swap: true, ..d }, M::LambdaGammaSwapped),
        (
            Learner {
                no_boot_on_cut: true,
                ..d
            },
            M::NoBootstrapOnTruncation,
        ),
        (
            Learner {
                boot_terminal: true,
                ..d
            },
            M::BootstrapsTerminal,
        ),
        (
            Learner {
                delta_no_gamma: true,
                ..d
            },
            M::DeltaWithoutGamma,
        ),
        (
            Learner {
                delta_no_next: true,
                ..d
            },
            M::DeltaWithoutNextValue,
        ),
        (
            Learner {
                sum_gamma_only: true,
                ..d
            },
            M::SumDiscountedByGammaOnly,
        ),
        (
            Learner {
                sum_lambda_only: true,
                ..d
            },
            M::SumDiscountedByLambdaOnly,
        ),
        (
            Learner {
                adv_is_delta: true,
                ..d
            },
            M::AdvantageIsDelta,
        ),
        (
            Learner {
                norm_per_path: true,
                ..d
            },
            M::NormalisedPerEpisode,
        ),
        (
            Learner {
                ret_no_boot: true,
                ..d
            },
            M::TargetsNotBootstrapped,
        ),
        (
            Learner {
                ret_boot_terminal: true,
                ..d
            },
            M::TargetsBootstrapTerminal,
        ),
        (
            Learner {
                ret_adv_plus_v: true,
                ..d
            },
            M::TargetsAreLambdaReturns,
        ),
        (
            Learner {
                ret_undiscounted: true,
                ..d
            },
            M::TargetsUndiscounted,
        ),
        (
            Learner {
                ret_gamma_lambda: true,
                ..d
            },
            M::TargetsDiscountedByGammaLambda,
        ),
    ];
    let mut verdicts = std::collections::HashSet::new();
    for (learner, m) in cases {
        let (out, ev) = grade_3_2(
            move |p: &Path, g, l| learner.finish(p, g, l),
            soln3_2::normalize_advantages,
            0,
        );
        assert!(!out.passed, "{m:?} passed");
        assert!(
            out.message.contains(m.message()),
            "{m:?}: {} {:?}",
            out.message,
            failed_checks(&ev)
        );
        verdicts.insert(m.message());
    }
    assert_eq!(verdicts.len(), cases.len());
}

fn n_identity(a: &[f32]) -> Vec<f32> {
    a.to_vec()
}
fn n_centred(a: &[f32]) -> Vec<f32> {
    let m = a.iter().sum::<f32>() / a.len() as f32;
    a.iter().map(|x| x - m).collect()
}
fn n_scaled(a: &[f32]) -> Vec<f32> {
    let m = a.iter().sum::<f32>() / a.len() as f32;
    let s = (a.iter().map(|x| (x - m).powi(2)).sum::<f32>() / a.len() as f32).sqrt();
    a.iter().map(|x| x / (s + 1e-8)).collect()
}
fn n_variance(a: &[f32]) -> Vec<f32> {
    let m = a.iter().sum::<f32>() / a.len() as f32;
    let v = a.iter().map(|x| (x - m).powi(2)).sum::<f32>() / a.len() as f32;
    a.iter().map(|x| (x - m) / (v + 1e-8)).collect()
}
fn n_no_epsilon(a: &[f32]) -> Vec<f32> {
    let m = a.iter().sum::<f32>() / a.len() as f32;
    let s = (a.iter().map(|x| (x - m).powi(2)).sum::<f32>() / a.len() as f32).sqrt();
    a.iter().map(|x| (x - m) / s).collect()
}

#[test]
fn wrong_3_2_normalisations_are_named() {
    use ex3_2::Mistake as M;
    let cases: [(Norm, M); 4] = [
        (n_identity, M::NotNormalised),
        (n_centred, M::OnlyCentred),
        (n_scaled, M::OnlyScaled),
        (n_variance, M::DividedByVariance),
    ];
    for (f, m) in cases {
        let (out, _) = grade_3_2(soln3_2::finish_path, f, 0);
        assert!(!out.passed, "{m:?} passed");
        assert!(out.message.contains(m.message()), "{m:?}: {}", out.message);
    }
    let (out, _) = grade_3_2(soln3_2::finish_path, n_no_epsilon, 0);
    assert!(out.message.contains("add 1e-8"), "{}", out.message);
}

/// The grader's reference is the project's own buffer: VPG's finish_path and get, on an epoch of
/// several paths (a terminal one, one cut by the time limit, one cut by the epoch's end).
#[test]
fn the_3_2_reference_agrees_with_the_projects_buffer() {
    use spinup::algos::comm::SingleComm;
    use spinup::algos::rollout::GaeBuffer;
    let (gamma, lam) = (0.99f32, 0.95f32);
    let paths = [
        (
            vec![1.0f32, 0.5, 2.0, 1.0],
            vec![3.0f32, 2.5, 2.0, 1.0],
            PathEnd::Terminated,
            5.0f32,
        ),
        (
            vec![1.0; 6],
            vec![4.0, 4.1, 4.2, 3.9, 4.0, 4.3],
            PathEnd::TimeLimit,
            4.4,
        ),
        (
            vec![0.0, 1.0, 1.0],
            vec![1.0, 2.0, 0.5],
            PathEnd::EpochCut,
            2.5,
        ),
    ];
    let mut buf = GaeBuffer::new(1, 1, 13, gamma, lam);
    let (mut adv, mut ret) = (Vec::new(), Vec::new());
    for (rews, vals, end, v_last) in &paths {
        for t in 0..rews.len() {
            buf.store(&[0.0], &[0.0], rews[t], vals[t], 0.0);
        }
        // The algorithms' rule: bootstrap unless terminated.
        buf.finish_path(if *end == PathEnd::Terminated {
            0.0
        } else {
            *v_last
        })
        .unwrap();
        let case = ex3_2::Case {
            rews: rews.clone(),
            vals: vals.clone(),
            end: *end,
            v_last: *v_last,
            gamma,
            lam,
        };
        let (a, r) = ex3_2::reference(&case);
        adv.extend(a);
        ret.extend(r);
    }
    let want_adv = ex3_2::reference_normalised(&adv);
    let batch = buf.get(&SingleComm).unwrap();
    let got_adv = batch.adv.to_vec1::<f32>().unwrap();
    let got_ret = batch.ret.to_vec1::<f32>().unwrap();
    for i in 0..want_adv.len() {
        assert!(
            (got_adv[i] as f64 - want_adv[i]).abs() < 1e-4,
            "adv {i}: {got_adv:?} {want_adv:?}"
        );
        assert!(
            (got_ret[i] as f64 - ret[i]).abs() < 1e-4,
            "ret {i}: {got_ret:?} {ret:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The graders' own tables
// ---------------------------------------------------------------------------------------------

fn agrees(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn the_0_1_worked_examples_and_mistakes_are_distinct() {
    use ex0_1::{buffer_cases, cumsum_cases, mistakes, reference_cumsum, reference_rtg, Mistake};
    assert_eq!(
        reference_cumsum(&[1.0, 2.0, 3.0], 0.5),
        vec![2.75, 3.5, 3.0]
    );
    let b = &buffer_cases(0)[0];
    assert_eq!(b.ep_lens(), vec![3, 4]);
    assert_eq!(
        reference_rtg(b),
        vec![1.75, 1.5, 1.0, 2.625, 1.25, 2.5, 3.0]
    );
    // The project's own discount_cumsum agrees with the grader's reference.
    for c in cumsum_cases(1) {
        let got: Vec<f64> = spinup::algos::discount_cumsum(&c.x, c.gamma)
            .iter()
            .map(|&v| v as f64)
            .collect();
        let want = reference_cumsum(
            &c.x.iter().map(|&v| v as f64).collect::<Vec<_>>(),
            c.gamma as f64,
        );
        assert!(agrees(&got, &want, c.tol()), "{}", c.name(false));
    }
    let mut names = std::collections::HashSet::new();
    for seed in 0..3 {
        for buffer in [false, true] {
            let cases = if buffer {
                buffer_cases(seed)
            } else {
                cumsum_cases(seed)
            };
            let all: Vec<Vec<(Mistake, Vec<f64>)>> =
                cases.iter().map(|c| mistakes(c, buffer)).collect();
            for a in 0..all[0].len() {
                names.insert(all[0][a].0.message());
                let differs = cases.iter().zip(&all).any(|(c, ms)| {
                    let want = if buffer {
                        reference_rtg(c)
                    } else {
                        reference_cumsum(
                            &c.x.iter().map(|&v| v as f64).collect::<Vec<_>>(),
                            c.gamma as f64,
                        )
                    };
                    !agrees(&ms[a].1, &want, c.tol().max(1e-4))
                });
                assert!(differs, "{:?} is the reference", all[0][a].0);
                for b in a + 1..all[0].len() {
                    let same = cases
                        .iter()
                        .zip(&all)
                        .all(|(c, ms)| agrees(&ms[a].1, &ms[b].1, c.tol().max(1e-4)));
                    assert!(!same, "{:?} and {:?}", all[0][a].0, all[0][b].0);
                }
            }
        }
    }
    assert_eq!(names.len(), 10, "every 0.1 mistake has its own verdict");
}

#[test]
fn the_3_2_worked_example_and_mistakes_are_distinct() {
    let (a, r) = ex3_2::reference(&ex3_2::cases(0)[0]);
    // delta = [1 + 0.9 * 1.5 - 2, 1 + 0.9 * 1 - 1.5, 1 - 1] = [0.35, 0.4, 0]; gamma lambda = 0.45.
    assert!(agrees(&a, &[0.35 + 0.45 * 0.4, 0.4, 0.0], 1e-6), "{a:?}");
    assert!(agrees(&r, &[2.71, 1.9, 1.0], 1e-6), "{r:?}");
    let mut names = std::collections::HashSet::new();
    for seed in 0..3 {
        let cs = ex3_2::cases(seed);
        let outs: Vec<_> = cs.iter().map(ex3_2::mistake_outputs).collect();
        for i in 0..outs[0].len() {
            names.insert(outs[0][i].0.message());
            assert!(
                cs.iter().zip(&outs).any(|(c, o)| {
                    let (ra, rr) = ex3_2::reference(c);
                    !(agrees(&o[i].1 .0, &ra, 1e-4) && agrees(&o[i].1 .1, &rr, 1e-4))
                }),
                "{:?} is the reference",
                outs[0][i].0
            );
            for j in i + 1..outs[0].len() {
                let same = outs.iter().all(|o| {
                    agrees(&o[i].1 .0, &o[j].1 .0, 1e-4) && agrees(&o[i].1 .1, &o[j].1 .1, 1e-4)
                });
                assert!(!same, "{:?} and {:?}", outs[0][i].0, outs[0][j].0);
            }
        }
    }
    assert_eq!(
        names.len(),
        outs_len(),
        "every 3.2 mistake has its own verdict"
    );
}

fn outs_len() -> usize {
    ex3_2::mistake_outputs(&ex3_2::cases(0)[0]).len()
}

/// `spinup-tutor list` shows the whole track in course order, with status and lesson; every
/// exercise has hints; `check ID --json` knows the new ids.
#[test]
fn list_shows_the_track_in_course_order_with_lessons() {
    let exe = env!("CARGO_BIN_EXE_spinup-tutor");
    let home = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(exe)
        .arg("list")
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<&str> = text.lines().collect();
    let track = spinup::grade::track();
    assert_eq!(track.len(), spinup::grade::EXERCISES.len());
    let mut last = 0;
    for ex in &track {
        let i = rows
            .iter()
            .position(|l| l.starts_with(&format!("{} ", ex.id)))
            .unwrap_or_else(|| panic!("{} missing:\n{text}", ex.id));
        assert!(i > last, "{} out of order:\n{text}", ex.id);
        last = i;
        assert!(rows[i].contains(ex.title), "{text}");
        assert!(rows[i].contains("not started"), "{text}");
        assert!(rows[i].contains(&spinup::grade::lesson_title(ex)), "{text}");
        let n = spinup::grade::hints::hints(ex.id).len();
        assert!(n >= 3, "{}: {n} hints", ex.id);
    }
    let at = |id: &str| track.iter().position(|e| e.id == id).unwrap();
    assert!(at("0.1") < at("1.1") && at("1.1") < at("3.1") && at("3.1") < at("3.2"));
    assert!(at("3.2") < at("2.1") && at("2.1") < at("1.2") && at("2.2") < at("1.3"));
    assert!(
        text.contains("Part 3: Intro to policy optimization"),
        "{text}"
    );
    for id in ["0.1", "3.1", "3.2"] {
        let out = std::process::Command::new(exe)
            .args(["hint", id])
            .env("SPINUP_TUTOR_HOME", home.path())
            .output()
            .unwrap();
        assert!(
            String::from_utf8_lossy(&out.stdout).contains("Hint 1 of 4"),
            "{id}"
        );
    }
}
