//! Grader of exercise 0.1: discounted returns and reward-to-go.
//!
//! The learner writes two functions over plain `f32` slices:
//!
//! - `discount_cumsum(x, gamma)`: y_t = sum_{k >= t} gamma^(k - t) x_k, the discounted sum of
//!   what is still to come (the backbone of every return, reward-to-go and GAE computation);
//! - `reward_to_go(rews, dones, gamma)`: the same, but over a buffer holding several episodes
//!   one after another, where `dones[t]` marks the last step of an episode: the sum stops at the
//!   end of each step's own episode.
//!
//! Both are compared with references computed here in f64 on sequences and buffers of several
//! lengths, discounts and seeds (one step, an empty buffer, gamma 0 and 1, a thousand steps).
//! An entry matches when |got - want| <= 1e-5 + 1e-5 * S, where S is the sum of the magnitudes
//! of the case's rewards (so that float32 rounding of a long sum is not taken for a mistake).
//! When the output differs, the grader computes what the common mistakes give and names the
//! one the output agrees with.

use rand::Rng;

use super::events::{Outcome, Reporter};
use super::report::{self, format_num, short_list, Request};

pub const TITLE: &str = "Discounted returns and reward-to-go";

/// The exercise binary's `main`: grade the two functions and exit.
pub fn serve<F, G>(discount_cumsum: F, reward_to_go: G) -> !
where
    F: Fn(&[f32], f32) -> Vec<f32>,
    G: Fn(&[f32], &[bool], f32) -> Vec<f32>,
{
    report::serve("0.1", |req, r| {
        grade(&discount_cumsum, &reward_to_go, req, r)
    })
}

// ---------------------------------------------------------------------------------------------
// The cases
// ---------------------------------------------------------------------------------------------

/// One test input: rewards, the episode ends (all `false` but the last for `discount_cumsum`)
/// and the discount.
#[derive(Clone, Debug)]
pub struct Case {
    pub x: Vec<f32>,
    pub dones: Vec<bool>,
    pub gamma: f32,
}

impl Case {
    fn new(x: Vec<f32>, ep_lens: &[usize], gamma: f32) -> Case {
        let mut dones = Vec::with_capacity(x.len());
        for &l in ep_lens {
            dones.extend((0..l).map(|i| i + 1 == l));
        }
        debug_assert_eq!(dones.len(), x.len());
        Case { x, dones, gamma }
    }

    /// Random rewards for episodes of the given lengths: mostly in [-1, 2], some whole numbers.
    fn random(ep_lens: &[usize], gamma: f32, rng: &mut impl Rng) -> Case {
        let n: usize = ep_lens.iter().sum();
        let x = (0..n)
            .map(|_| {
                if rng.random_bool(0.2) {
                    rng.random_range(0..4) as f32
                } else {
                    (rng.random_range(-1.0f32..2.0) * 100.0).round() / 100.0
                }
            })
            .collect();
        Case::new(x, ep_lens, gamma)
    }

    /// The lengths of the episodes.
    pub fn ep_lens(&self) -> Vec<usize> {
        let mut out = Vec::new();
        let mut l = 0;
        for &d in &self.dones {
            l += 1;
            if d {
                out.push(l);
                l = 0;
            }
        }
        if l > 0 {
            out.push(l);
        }
        out
    }

    pub fn name(&self, buffer: bool) -> String {
        let lens = self.ep_lens();
        if !buffer {
            return format!("{} steps, gamma {}", self.x.len(), self.gamma);
        }
        let shown: Vec<String> = lens.iter().take(6).map(|l| l.to_string()).collect();
        let more = if lens.len() > 6 {
            format!(", ... ({} episodes)", lens.len())
        } else {
            String::new()
        };
        format!(
            "buffer of {} steps, episodes of length [{}{more}], gamma {}",
            self.x.len(),
            shown.join(", "),
            self.gamma
        )
    }

    /// The tolerance of every entry.
    pub fn tol(&self) -> f64 {
        1e-5 + 1e-5 * self.x.iter().map(|v| v.abs() as f64).sum::<f64>()
    }

    fn xs(&self) -> Vec<f64> {
        self.x.iter().map(|&v| v as f64).collect()
    }

    /// The `(start, end)` ranges of the episodes.
    fn segments(&self) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        let mut start = 0;
        for l in self.ep_lens() {
            out.push((start, start + l));
            start += l;
        }
        out
    }
}

/// y_t = sum_{k >= t} g^(k - t) x_k, in f64.
pub fn reference_cumsum(x: &[f64], g: f64) -> Vec<f64> {
    let mut out = vec![0.0; x.len()];
    let mut acc = 0.0;
    for t in (0..x.len()).rev() {
        acc = x[t] + g * acc;
        out[t] = acc;
    }
    out
}

/// `f` applied to each episode of `case` separately, the pieces put back in order.
fn per_episode(case: &Case, f: impl Fn(&[f64], usize) -> Vec<f64>) -> Vec<f64> {
    let x = case.xs();
    let mut out = Vec::with_capacity(x.len());
    for (s, e) in case.segments() {
        out.extend(f(&x[s..e], s));
    }
    out
}

/// The reference reward-to-go over a buffer of episodes.
pub fn reference_rtg(case: &Case) -> Vec<f64> {
    let g = case.gamma as f64;
    per_episode(case, |x, _| reference_cumsum(x, g))
}

/// The sequences of `discount_cumsum`: one episode each.
pub fn cumsum_cases(seed: u64) -> Vec<Case> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(1));
    let mut cases = vec![Case::new(vec![1.0, 2.0, 3.0], &[3], 0.5)];
    for (n, g) in [
        (1usize, 0.9f32),
        (6, 0.9),
        (0, 0.99),
        (12, 0.99),
        (9, 1.0),
        (8, 0.0),
        (40, 0.95),
        (1000, 0.99),
    ] {
        cases.push(Case::random(&[n], g, &mut rng));
    }
    // An empty sequence has no episode.
    for c in &mut cases {
        if c.x.is_empty() {
            c.dones.clear();
        }
    }
    cases
}

/// The buffers of `reward_to_go`: several episodes each (the last one ends the buffer).
pub fn buffer_cases(seed: u64) -> Vec<Case> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x85EB_CA6B).wrapping_add(2));
    let mut cases = vec![Case::new(
        vec![1.0, 1.0, 1.0, 2.0, 0.0, 1.0, 3.0],
        &[3, 4],
        0.5,
    )];
    let mut long = Vec::new();
    while long.iter().sum::<usize>() < 1000 {
        long.push(rng.random_range(20..220));
    }
    let random_lens: Vec<usize> = (0..8).map(|_| rng.random_range(1..30)).collect();
    for (lens, g) in [
        (vec![4usize], 0.9f32),
        (vec![1, 1, 1], 0.9),
        (vec![5, 2, 6], 0.99),
        (vec![10, 1, 7, 20], 0.95),
        (vec![4, 6], 1.0),
        (random_lens, 0.9),
        (long, 0.99),
    ] {
        cases.push(Case::random(&lens, g, &mut rng));
    }
    cases
}

// ---------------------------------------------------------------------------------------------
// The mistakes
// ---------------------------------------------------------------------------------------------

/// The common mistakes the grader recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    /// y_t = sum_{k <= t} gamma^(t - k) x_k.
    SummedForward,
    /// The output is right but in reverse order.
    Reversed,
    /// gamma * (the correct value): the current reward is discounted too.
    GammaOneStepOff,
    /// y_t = the correct y_{t+1}: the current reward is left out.
    SkipsCurrentReward,
    /// sum_{k >= t} gamma^k x_k, k counted from the start of the buffer.
    ExponentFromBufferStart,
    /// sum_{k >= t} gamma^(k - start of the episode) x_k.
    ExponentFromEpisodeStart,
    /// gamma is ignored.
    Undiscounted,
    /// The sums run across episode boundaries (one discount_cumsum over the whole buffer).
    NoResetAtBoundaries,
    /// The sum is cut one step early: reset after adding the last step of an episode.
    ResetOneStepEarly,
    /// Every step gets its whole episode's discounted return.
    WholeEpisodeReturn,
}

impl Mistake {
    /// The message shown when the output agrees with this mistake.
    pub fn message(self) -> &'static str {
        match self {
            Mistake::SummedForward => "you summed forward, over the rewards that came BEFORE each step (y_t = x_t + gamma y_{t-1}). A return looks ahead: y_t = x_t + gamma y_{t+1}, so loop from the last step back to the first.",
            Mistake::Reversed => "your values are right but in reverse order: the loop runs from the last step back, and each value must be stored at its own index t (or the finished list reversed once).",
            Mistake::GammaOneStepOff => "every value is gamma times too small: gamma is applied one step too early, to the current reward as well. The current reward counts in full: y_t = x_t + gamma y_{t+1}, not gamma (x_t + y_{t+1}).",
            Mistake::SkipsCurrentReward => "each value is the next step's: y_t leaves out x_t itself (it was stored before x_t was added). The sum starts at the current step: y_t = x_t + gamma y_{t+1}.",
            Mistake::ExponentFromBufferStart => "the discount is gamma^k with k counted from the start of the buffer; it must count from the current step: y_t = sum_k gamma^(k - t) x_k, so the first reward of every sum is not discounted at all.",
            Mistake::ExponentFromEpisodeStart => "the discount is counted from the start of the episode (gamma^(k - episode start)); it must count from the current step: gamma^(k - t), so that every step's own reward has weight 1.",
            Mistake::Undiscounted => "the values are the plain, undiscounted sums: gamma is never used. Multiply what is still to come by gamma at each step back: y_t = x_t + gamma y_{t+1}.",
            Mistake::NoResetAtBoundaries => "the sums run across episode boundaries: the last step of an episode also counts the rewards of the next episode. Start from 0 again at every step where dones[t] is true (or apply discount_cumsum to each episode separately).",
            Mistake::ResetOneStepEarly => "the reset happens one step too early: it comes after the last step of an episode was added, so the step before it misses that reward and the episode's last step still adds the next episode's rewards. When walking back, set the running sum to 0 BEFORE adding x_t when dones[t] is true.",
            Mistake::WholeEpisodeReturn => "every step got its episode's whole discounted return (the sum from the episode's first step). Reward-to-go counts only what comes from step t on: sum_{k >= t} gamma^(k - t) x_k.",
        }
    }
}

/// What each mistake gives on `case`. Those of `discount_cumsum` treat the case as one episode.
pub fn mistakes(case: &Case, buffer: bool) -> Vec<(Mistake, Vec<f64>)> {
    let g = case.gamma as f64;
    let x = case.xs();
    let n = x.len();
    let forward = |x: &[f64]| {
        let mut acc = 0.0;
        x.iter()
            .map(|v| {
                acc = v + g * acc;
                acc
            })
            .collect::<Vec<f64>>()
    };
    let shifted = |x: &[f64]| {
        let y = reference_cumsum(x, g);
        (0..x.len())
            .map(|t| y.get(t + 1).copied().unwrap_or(0.0))
            .collect::<Vec<f64>>()
    };
    let absolute = |x: &[f64], offset: usize| {
        let mut out = vec![0.0; x.len()];
        let mut acc = 0.0;
        for t in (0..x.len()).rev() {
            acc += g.powi((t + offset) as i32) * x[t];
            out[t] = acc;
        }
        out
    };
    if !buffer {
        let mut rev = reference_cumsum(&x, g);
        rev.reverse();
        return vec![
            (Mistake::SummedForward, forward(&x)),
            (Mistake::Reversed, rev),
            (
                Mistake::GammaOneStepOff,
                reference_cumsum(&x, g).iter().map(|v| g * v).collect(),
            ),
            (Mistake::SkipsCurrentReward, shifted(&x)),
            (Mistake::ExponentFromBufferStart, absolute(&x, 0)),
            (Mistake::Undiscounted, reference_cumsum(&x, 1.0)),
        ];
    }
    let mut rev = reference_rtg(case);
    rev.reverse();
    // The reset placed after the addition: `acc = x + g acc; if done { acc = 0 }`.
    let mut early = vec![0.0; n];
    let mut acc = 0.0;
    for t in (0..n).rev() {
        acc = x[t] + g * acc;
        early[t] = acc;
        if case.dones[t] {
            acc = 0.0;
        }
    }
    vec![
        (Mistake::NoResetAtBoundaries, reference_cumsum(&x, g)),
        (Mistake::ResetOneStepEarly, early),
        (Mistake::SummedForward, per_episode(case, |e, _| forward(e))),
        (Mistake::Reversed, rev),
        (
            Mistake::GammaOneStepOff,
            reference_rtg(case).iter().map(|v| g * v).collect(),
        ),
        (
            Mistake::SkipsCurrentReward,
            per_episode(case, |e, _| shifted(e)),
        ),
        (
            Mistake::ExponentFromBufferStart,
            per_episode(case, |e, s| absolute(e, s)),
        ),
        (
            Mistake::ExponentFromEpisodeStart,
            per_episode(case, |e, _| absolute(e, 0)),
        ),
        (
            Mistake::Undiscounted,
            per_episode(case, |e, _| reference_cumsum(e, 1.0)),
        ),
        (
            Mistake::WholeEpisodeReturn,
            per_episode(case, |e, _| {
                let r0 = reference_cumsum(e, g).first().copied().unwrap_or(0.0);
                vec![r0; e.len()]
            }),
        ),
    ]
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

/// `Ok` or the failure: a summary line and the details.
fn check_case(
    what: &str,
    got: Vec<f32>,
    case: &Case,
    buffer: bool,
) -> Result<(), (String, String)> {
    let want = if buffer {
        reference_rtg(case)
    } else {
        reference_cumsum(&case.xs(), case.gamma as f64)
    };
    let noun = if buffer {
        "rewards in the buffer"
    } else {
        "inputs"
    };
    if got.len() != want.len() {
        return Err((
            format!(
                "{what} returned {} values for {} {noun}: it must return one value per step, in the same order.",
                got.len(),
                want.len()
            ),
            String::new(),
        ));
    }
    let got: Vec<f64> = got.iter().map(|&v| v as f64).collect();
    let tol = case.tol();
    let bad: Vec<usize> = (0..got.len())
        .filter(|&t| !report::close(got[t], want[t], 0.0, tol))
        .collect();
    if bad.is_empty() {
        return Ok(());
    }
    // The stub (all zeros) first: on a one-step case some mistakes give zeros too.
    let all_zero = got.iter().all(|v| *v == 0.0);
    let named = mistakes(case, buffer)
        .into_iter()
        .filter(|_| !all_zero)
        .find(|(_, v)| agrees(&got, v, tol.max(1e-4)));
    let t0 = bad[0];
    let summary = match named {
        Some((m, _)) => format!("Looks like {}", m.message()),
        None if all_zero => format!(
            "Every value is 0: is {what} still the stub? Replace the placeholder under YOUR CODE HERE."
        ),
        None if got.iter().any(|v| !v.is_finite()) => {
            "Some values are NaN or infinite: look for a division by zero or an overflowing power.".to_string()
        }
        None => format!(
            "{} of {} values differ; at t = {t0}: expected {}, got {}",
            bad.len(),
            got.len(),
            format_num(want[t0]),
            format_num(got[t0])
        ),
    };
    let lo = t0.saturating_sub(1);
    let hi = (lo + 6).min(got.len());
    let mut detail = format!(
        "At steps {lo}..{}: rewards {}",
        hi - 1,
        short_list(&case.xs()[lo..hi], 6)
    );
    if buffer {
        let d: Vec<&str> = case.dones[lo..hi]
            .iter()
            .map(|&d| if d { "T" } else { "F" })
            .collect();
        detail.push_str(&format!(", dones [{}]", d.join(", ")));
    }
    detail.push_str(&format!(
        "\n  expected {}\n  got      {}",
        short_list(&want[lo..hi], 6),
        short_list(&got[lo..hi], 6)
    ));
    Err((summary, detail))
}

/// Run one stage: every case through `call`; the number of failures and the first summary.
fn stage(
    r: &Reporter,
    what: &str,
    cases: &[Case],
    buffer: bool,
    call: &dyn Fn(&Case) -> Result<Vec<f32>, String>,
) -> Option<String> {
    let mut failed = 0;
    let mut first = None;
    for case in cases {
        let res = match call(case) {
            Ok(got) => check_case(what, got, case, buffer),
            Err(msg) => Err((format!("{what} {msg}"), String::new())),
        };
        match res {
            Ok(()) => {
                r.pass(case.name(buffer), "");
            }
            Err((summary, detail)) => {
                failed += 1;
                if first.is_none() {
                    let full = if detail.is_empty() {
                        summary.clone()
                    } else {
                        format!("{summary}\n{detail}")
                    };
                    r.fail(case.name(buffer), full);
                    first = Some(summary);
                } else {
                    r.fail(case.name(buffer), summary);
                }
            }
        }
    }
    first.map(|s| {
        format!(
            "{what}: {failed} of {} cases differ from the reference. {s}",
            cases.len()
        )
    })
}

/// Grade the learner's two functions.
pub fn grade<F, G>(discount_cumsum: &F, reward_to_go: &G, req: &Request, r: &Reporter) -> Outcome
where
    F: Fn(&[f32], f32) -> Vec<f32>,
    G: Fn(&[f32], &[bool], f32) -> Vec<f32>,
{
    r.section("discount_cumsum: y_t = sum over k >= t of gamma^(k-t) x_k");
    let cs = cumsum_cases(req.seed);
    let call = |c: &Case| report::guard(|| discount_cumsum(&c.x, c.gamma));
    if let Some(msg) = stage(r, "discount_cumsum", &cs, false, &call) {
        return Outcome::fail(msg);
    }
    r.section("reward_to_go over a buffer of several episodes");
    let bs = buffer_cases(req.seed);
    let call = |c: &Case| report::guard(|| reward_to_go(&c.x, &c.dones, c.gamma));
    if let Some(msg) = stage(r, "reward_to_go", &bs, true, &call) {
        return Outcome::fail(msg);
    }
    Outcome::pass(format!(
        "discount_cumsum matches the reference on all {} sequences and reward_to_go on all {} buffers.",
        cs.len(),
        bs.len()
    ))
}
