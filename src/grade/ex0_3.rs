//! Grader of exercise 0.3: the tabular Q-learning update with epsilon-greedy exploration
//! (Foundations).
//!
//! The learner writes
//!
//! - `epsilon_greedy(q_row, epsilon, rng)`: with probability epsilon a uniformly random action,
//!   otherwise a greedy one, ties between greedy actions broken uniformly at random;
//! - `q_learning_update(q, t, lr, gamma)`: for the transition t = (s, a, r, s', a', done),
//!   `Q(s,a) += lr (r + gamma (1 - done) max_b Q(s',b) - Q(s,a))`, returning the TD error
//!   (the bracket). `a'` is the action the agent takes next (SARSA's target would use it;
//!   Q-learning's does not).
//!
//! Grading has three stages:
//!
//! 1. `q_learning_update` on random Q tables and transitions (terminal and not, several learning
//!    rates and discounts) against a reference computed here: the whole table afterwards and the
//!    TD error returned.
//! 2. `epsilon_greedy`, statistically: [`DRAWS`] calls on each of several rows (ties, a unique
//!    max, epsilon 0, 0.2, 0.3 and 1) with a seeded generator; every action's frequency must be
//!    within 5 standard deviations (plus 0.005) of its probability.
//! 3. (not with `quick`) Q-learning with both functions: on FrozenLake-v1 (slippery) for
//!    [`LAKE_STEPS`] steps, epsilon from 1 to 0.05 over the first half, lr falling linearly from
//!    [`LAKE_LR`] to [`LAKE_LR_END`] (so that the estimates settle), gamma 0.99, the
//!    greedy policy's exact probability of reaching the goal within the time limit (computed
//!    on the model) must be within [`LAKE_MARGIN`] of the optimal policy's; on CliffWalking-v1
//!    for [`CLIFF_STEPS`] steps with epsilon 0.1, lr 0.5, the greedy policy must walk the optimal
//!    13-step path along the cliff (return -13).
//!
//! On a mismatch the grader names the mistake the output agrees with.

use rand::{Rng as _, RngCore};

use super::events::{Outcome, Reporter};
use super::ex0_2::{self, TabularModel};
use super::report::{self, format_num, short_list, Request};

pub const TITLE: &str = "The tabular Q-learning update";

/// Calls of epsilon_greedy per row in stage 2.
pub const DRAWS: usize = 20_000;
/// Steps of Q-learning on FrozenLake-v1.
pub const LAKE_STEPS: usize = 300_000;
/// Its learning rate, falling linearly to [`LAKE_LR_END`] over the run.
pub const LAKE_LR: f64 = 0.1;
pub const LAKE_LR_END: f64 = 0.005;
/// How far below the optimal success probability the learnt greedy policy may be.
pub const LAKE_MARGIN: f64 = 0.05;
/// Steps of Q-learning on CliffWalking-v1.
pub const CLIFF_STEPS: usize = 30_000;

/// One transition, and the action the agent takes next.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The state the action was taken in.
    pub s: usize,
    /// The action taken.
    pub a: usize,
    /// The reward received.
    pub r: f64,
    /// The state reached.
    pub s2: usize,
    /// The action the agent takes next, in s2 (chosen with epsilon_greedy before this update).
    pub a2: usize,
    /// Whether s2 is terminal (the episode ended there). A time limit that cuts the episode
    /// does NOT set it: s2 still has a future.
    pub done: bool,
}

/// The exercise binary's `main`: grade the two functions and exit.
pub fn serve<E, U>(epsilon_greedy: E, q_learning_update: U) -> !
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
    U: Fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64,
{
    report::serve("0.3", |req, r| {
        grade(&epsilon_greedy, &q_learning_update, req, r)
    })
}

// ---------------------------------------------------------------------------------------------
// Stage 1: the update
// ---------------------------------------------------------------------------------------------

/// One update to check.
#[derive(Clone, Debug)]
pub struct UpdateCase {
    pub q: Vec<Vec<f64>>,
    pub t: Transition,
    pub lr: f64,
    pub gamma: f64,
}

impl UpdateCase {
    pub fn name(&self) -> String {
        format!(
            "{} states x {} actions, {}, lr {}, gamma {}",
            self.q.len(),
            self.q[0].len(),
            if self.t.done {
                "s' terminal"
            } else {
                "s' not terminal"
            },
            self.lr,
            self.gamma
        )
    }
}

fn row_max(row: &[f64]) -> f64 {
    row.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// The updates of stage 1.
pub fn update_cases(seed: u64) -> Vec<UpdateCase> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x9E37_79B9).wrapping_add(30));
    let mut out = Vec::new();
    let specs = [
        (16usize, 4usize, false, 0.1, 0.99),
        (16, 4, true, 0.1, 0.99),
        (6, 2, false, 0.5, 0.9),
        (6, 3, true, 0.5, 0.9),
        (48, 4, false, 1.0, 0.95),
        (10, 4, false, 0.25, 0.5),
        (10, 4, true, 0.25, 0.5),
        (64, 4, false, 0.05, 0.99),
    ];
    for (n, k, done, lr, gamma) in specs {
        let q: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..k)
                    .map(|_| (rng.random_range(-1.0..2.0f64) * 1000.0).round() / 1000.0)
                    .collect()
            })
            .collect();
        let s = rng.random_range(0..n);
        let mut s2 = rng.random_range(0..n);
        if s2 == s {
            s2 = (s + 1) % n;
        }
        let a = rng.random_range(0..k);
        // a' is never the greedy action at s', so that SARSA's target shows.
        let best = ex0_2::argmax(&q[s2]);
        let a2 = (best + 1 + rng.random_range(0..k - 1)) % k;
        let r = (rng.random_range(-1.0..1.0f64) * 100.0).round() / 100.0;
        out.push(UpdateCase {
            q,
            t: Transition {
                s,
                a,
                r,
                s2,
                a2,
                done,
            },
            lr,
            gamma,
        });
    }
    out
}

/// The reference: the updated Q(s, a) and the TD error.
pub fn reference(c: &UpdateCase) -> (f64, f64) {
    let t = &c.t;
    let future = if t.done { 0.0 } else { row_max(&c.q[t.s2]) };
    let old = c.q[t.s][t.a];
    let delta = t.r + c.gamma * future - old;
    (old + c.lr * delta, delta)
}

/// The mistakes of the update.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpdateMistake {
    /// r + gamma Q(s', a'): SARSA's target.
    SarsaTarget,
    /// r + gamma max Q(s') even when s' is terminal.
    NoDoneMask,
    /// Q(s,a) <- lr * target: the learning rate on the target only, the old value dropped.
    LrOnTargetOnly,
    /// Q(s,a) <- Q(s,a) + lr * target: the old value not subtracted inside the bracket.
    NoMinusOld,
    /// Q(s,a) <- (1 - lr) Q(s,a) + target: the learning rate on the old value only.
    LrOnOldOnly,
    /// r + max Q(s'): no discount.
    NoGamma,
    /// The entry of (s', a) or (s', a') was changed instead of (s, a).
    WrongEntry,
    /// The TD error returned with the wrong sign.
    TdErrorSign,
}

impl UpdateMistake {
    pub fn message(self) -> &'static str {
        match self {
            UpdateMistake::SarsaTarget => "the target uses Q(s', a'), the value of the action the agent takes next: that is SARSA's target. Q-learning bootstraps from the BEST action at s' whatever the agent does next: r + gamma max_b Q(s', b).",
            UpdateMistake::NoDoneMask => "the target bootstraps from a terminal state: when done is true the episode is over at s', so the target is r alone. Multiply the future by (1 - done): r + gamma (1 - done) max_b Q(s', b).",
            UpdateMistake::LrOnTargetOnly => "the new Q(s, a) is lr times the target: the learning rate was applied to the target only and the old estimate thrown away. The update moves the old value a step lr TOWARDS the target: Q(s,a) + lr (target - Q(s,a)).",
            UpdateMistake::NoMinusOld => "the update adds lr times the target to Q(s, a): the old value is missing inside the bracket. The step is lr times the TD error, target - Q(s, a), so that Q stops moving once it equals the target.",
            UpdateMistake::LrOnOldOnly => "the new Q(s, a) is (1 - lr) Q(s, a) + target: the learning rate scales the old value but not the target. Both are weighted: (1 - lr) Q(s, a) + lr target, i.e. Q(s,a) + lr (target - Q(s,a)).",
            UpdateMistake::NoGamma => "the target has no discount: r + max_b Q(s', b). The future counts gamma times less: r + gamma max_b Q(s', b).",
            UpdateMistake::WrongEntry => "the update changed the entry of s' instead of the one of (s, a). The transition tells what was done where: the action t.a was taken in t.s, so q[t.s][t.a] is the entry to move.",
            UpdateMistake::TdErrorSign => "the table is right but the returned TD error has the wrong sign: it is target - Q(s, a) (before the update), positive when the outcome was better than expected.",
        }
    }
}

/// What each value mistake makes of the updated entry (the entry's coordinates, the value).
fn update_mistakes(c: &UpdateCase) -> Vec<(UpdateMistake, f64)> {
    let t = &c.t;
    let old = c.q[t.s][t.a];
    let future = if t.done { 0.0 } else { row_max(&c.q[t.s2]) };
    let target = t.r + c.gamma * future;
    let sarsa = t.r + c.gamma * if t.done { 0.0 } else { c.q[t.s2][t.a2] };
    let unmasked = t.r + c.gamma * row_max(&c.q[t.s2]);
    let undiscounted = t.r + future;
    vec![
        (UpdateMistake::SarsaTarget, old + c.lr * (sarsa - old)),
        (UpdateMistake::NoDoneMask, old + c.lr * (unmasked - old)),
        (UpdateMistake::LrOnTargetOnly, c.lr * target),
        (UpdateMistake::NoMinusOld, old + c.lr * target),
        (UpdateMistake::LrOnOldOnly, (1.0 - c.lr) * old + target),
        (UpdateMistake::NoGamma, old + c.lr * (undiscounted - old)),
    ]
}

/// Check one update: `Err((summary, detail))` on a mismatch.
fn check_update<U>(f: &U, c: &UpdateCase) -> Result<(), (String, String)>
where
    U: Fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64,
{
    let mut q = c.q.clone();
    let delta = report::guard(|| f(&mut q, &c.t, c.lr, c.gamma))
        .map_err(|e| (format!("q_learning_update {e}"), String::new()))?;
    let t = &c.t;
    let (want, want_delta) = reference(c);
    let tol = 1e-9;
    if q.len() != c.q.len() || q.iter().zip(&c.q).any(|(a, b)| a.len() != b.len()) {
        return Err((
            "q_learning_update changed the shape of the table: update one entry in place.".into(),
            String::new(),
        ));
    }
    let changed: Vec<(usize, usize)> = (0..q.len())
        .flat_map(|s| (0..q[s].len()).map(move |a| (s, a)))
        .filter(|&(s, a)| q[s][a] != c.q[s][a])
        .collect();
    let detail = format!(
        "transition s {} a {} r {} s' {} a' {} done {}; lr {}, gamma {}\n  Q(s, .) = {}\n  Q(s', .) = {}\n  expected Q(s, a) afterwards {}, TD error {}; got Q(s, a) {}, TD error {}",
        t.s,
        t.a,
        format_num(t.r),
        t.s2,
        t.a2,
        t.done,
        c.lr,
        c.gamma,
        short_list(&c.q[t.s], 8),
        short_list(&c.q[t.s2], 8),
        format_num(want),
        format_num(want_delta),
        format_num(q[t.s][t.a]),
        format_num(delta)
    );
    if changed.is_empty() && (want - c.q[t.s][t.a]).abs() > tol {
        if delta == 0.0 {
            return Err(("The table is unchanged and the TD error is 0: is q_learning_update still the stub? Replace the placeholder under YOUR CODE HERE.".into(), detail));
        }
        return Err((
            "the table is unchanged: q_learning_update must write the new value into q[t.s][t.a]."
                .into(),
            detail,
        ));
    }
    if changed.iter().any(|&(s, a)| (s, a) != (t.s, t.a)) {
        let only_s2 = changed.iter().all(|&(s, _)| s == t.s2);
        let summary = if only_s2 {
            format!("Looks like {}", UpdateMistake::WrongEntry.message())
        } else {
            format!(
                "the update changed {} entries, {:?} among them: only q[t.s][t.a] = q[{}][{}] may change.",
                changed.len(),
                changed.iter().find(|e| **e != (t.s, t.a)).copied().unwrap_or_default(),
                t.s,
                t.a
            )
        };
        return Err((summary, detail));
    }
    let got = q[t.s][t.a];
    if (got - want).abs() > tol {
        let named = update_mistakes(c)
            .into_iter()
            .find(|(_, v)| (v - want).abs() > tol && (v - got).abs() <= 1e-9);
        let summary = match named {
            Some((m, _)) => format!("Looks like {}", m.message()),
            None if !got.is_finite() => "the new Q(s, a) is NaN or infinite.".into(),
            None => format!(
                "the new Q(s, a) is {}, the reference {}.",
                format_num(got),
                format_num(want)
            ),
        };
        return Err((summary, detail));
    }
    if (delta - want_delta).abs() > 1e-9 {
        let summary = if (delta + want_delta).abs() <= 1e-9 {
            format!("Looks like {}", UpdateMistake::TdErrorSign.message())
        } else {
            format!(
                "the table is right but the returned TD error is {}, the reference {}: return target - Q(s, a), with Q(s, a) from BEFORE the update.",
                format_num(delta),
                format_num(want_delta)
            )
        };
        return Err((summary, detail));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Stage 2: epsilon-greedy
// ---------------------------------------------------------------------------------------------

/// The mistakes of epsilon_greedy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GreedyMistake {
    /// Ties between greedy actions always go to the first of them (action 0 on a fresh table).
    TiesToFirst,
    /// Ties always go to the last of them (what `max_by` returns).
    TiesToLast,
    /// A random action with probability 1 - epsilon instead of epsilon.
    EpsilonInverted,
    /// The random action is drawn among the non-greedy actions only.
    ExploresOnlyNonGreedy,
    /// Never random: epsilon ignored.
    NeverExplores,
    /// The action with the smallest value.
    Argmin,
}

impl GreedyMistake {
    pub fn message(self) -> &'static str {
        match self {
            GreedyMistake::TiesToFirst => "ties between greedy actions always go to the first of them. On a fresh table every Q(s, .) is 0, so the 'greedy' agent always picks action 0 (left on FrozenLake) and explores only through epsilon. Break ties uniformly at random: collect every action whose value equals the max and pick one of them with the rng.",
            GreedyMistake::TiesToLast => "ties between greedy actions always go to the last of them (`max_by` and `max_by_key` return the LAST maximum). On a fresh table that is always the same action. Break ties uniformly at random among all actions with the max value.",
            GreedyMistake::EpsilonInverted => "the random action comes with probability 1 - epsilon: the test is the wrong way round. With epsilon = 0.05 the agent should act greedily 95% of the time: explore when rng.random::<f64>() < epsilon.",
            GreedyMistake::ExploresOnlyNonGreedy => "the random action is drawn among the NON-greedy actions only. Epsilon-greedy draws it uniformly among ALL actions, so the greedy action has probability 1 - epsilon + epsilon / n_actions.",
            GreedyMistake::NeverExplores => "the choice is always greedy: epsilon is ignored. With probability epsilon the action must be uniformly random over all actions, or the agent never tries what it does not already believe in.",
            GreedyMistake::Argmin => "the greedy action is the one with the SMALLEST value: greedy means the largest Q(s, a).",
        }
    }
}

/// One row of stage 2.
pub struct GreedyCase {
    pub row: Vec<f64>,
    pub epsilon: f64,
}

pub fn greedy_cases() -> Vec<GreedyCase> {
    let c = |row: &[f64], epsilon: f64| GreedyCase {
        row: row.to_vec(),
        epsilon,
    };
    vec![
        c(&[0.0, 0.0, 0.0, 0.0], 0.0),
        c(&[0.1, 0.5, -0.2, 0.3], 0.0),
        c(&[0.1, 0.5, -0.2, 0.3], 0.2),
        c(&[1.0, 1.0, 0.0], 0.3),
        c(&[-2.0, 0.0, 0.0, -1.0, 0.0], 0.0),
        c(&[2.0, -1.0], 1.0),
    ]
}

/// The action probabilities of epsilon-greedy (`None`) or of a mistake.
fn greedy_probs(c: &GreedyCase, m: Option<GreedyMistake>) -> Vec<f64> {
    let n = c.row.len();
    let best = row_max(&c.row);
    let worst = c.row.iter().copied().fold(f64::INFINITY, f64::min);
    let ties: Vec<usize> = (0..n).filter(|&a| c.row[a] == best).collect();
    let one_hot = |a: usize| {
        (0..n)
            .map(|b| f64::from(u8::from(a == b)))
            .collect::<Vec<_>>()
    };
    let mix = |greedy: Vec<f64>, eps: f64| -> Vec<f64> {
        greedy
            .iter()
            .map(|g| (1.0 - eps) * g + eps / n as f64)
            .collect()
    };
    let uniform_ties: Vec<f64> = (0..n)
        .map(|a| {
            if ties.contains(&a) {
                1.0 / ties.len() as f64
            } else {
                0.0
            }
        })
        .collect();
    let e = c.epsilon;
    match m {
        None => mix(uniform_ties, e),
        Some(GreedyMistake::TiesToFirst) => mix(one_hot(ties[0]), e),
        Some(GreedyMistake::TiesToLast) => mix(one_hot(ties[ties.len() - 1]), e),
        Some(GreedyMistake::EpsilonInverted) => mix(uniform_ties, 1.0 - e),
        Some(GreedyMistake::ExploresOnlyNonGreedy) => {
            let others = n - ties.len();
            (0..n)
                .map(|a| {
                    if ties.contains(&a) {
                        (1.0 - e) / ties.len() as f64 + if others == 0 { e / n as f64 } else { 0.0 }
                    } else {
                        e / others as f64
                    }
                })
                .collect()
        }
        Some(GreedyMistake::NeverExplores) => uniform_ties,
        Some(GreedyMistake::Argmin) => {
            let lows: Vec<usize> = (0..n).filter(|&a| c.row[a] == worst).collect();
            mix(
                (0..n)
                    .map(|a| {
                        if lows.contains(&a) {
                            1.0 / lows.len() as f64
                        } else {
                            0.0
                        }
                    })
                    .collect(),
                e,
            )
        }
    }
}

const GREEDY_MISTAKES: [GreedyMistake; 6] = [
    GreedyMistake::TiesToFirst,
    GreedyMistake::TiesToLast,
    GreedyMistake::EpsilonInverted,
    GreedyMistake::ExploresOnlyNonGreedy,
    GreedyMistake::NeverExplores,
    GreedyMistake::Argmin,
];

/// Whether frequencies from `n` draws fit the probabilities `p`.
fn fits(freq: &[f64], p: &[f64], n: usize) -> bool {
    freq.len() == p.len()
        && freq.iter().zip(p).all(|(f, p)| {
            let sd = (p * (1.0 - p) / n as f64).sqrt();
            (f - p).abs() <= 5.0 * sd + 0.005
        })
}

/// The action frequencies of `DRAWS` calls, or the failure.
fn frequencies<E>(f: &E, c: &GreedyCase, seed: u64) -> Result<Vec<f64>, String>
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
{
    let mut rng = crate::nn::seeded_rng(seed);
    let n = c.row.len();
    let mut counts = vec![0usize; n];
    let draws = report::guard(|| {
        let mut out = Vec::with_capacity(DRAWS);
        for _ in 0..DRAWS {
            out.push(f(&c.row, c.epsilon, &mut rng));
        }
        out
    })
    .map_err(|e| format!("epsilon_greedy {e}"))?;
    for a in draws {
        if a >= n {
            return Err(format!(
                "epsilon_greedy returned action {a} for a row of {n} actions (0 to {}).",
                n - 1
            ));
        }
        counts[a] += 1;
    }
    Ok(counts.iter().map(|&k| k as f64 / DRAWS as f64).collect())
}

fn check_greedy<E>(f: &E, c: &GreedyCase, seed: u64) -> Result<(), String>
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
{
    let freq = frequencies(f, c, seed)?;
    let want = greedy_probs(c, None);
    if fits(&freq, &want, DRAWS) {
        return Ok(());
    }
    let named = GREEDY_MISTAKES.iter().find(|&&m| {
        let p = greedy_probs(c, Some(m));
        !fits(&p, &want, DRAWS) && fits(&freq, &p, DRAWS)
    });
    let shown = format!(
        "the frequencies of the actions over {DRAWS} calls are {}, expected {}",
        short_list(&freq, 8),
        short_list(&want, 8)
    );
    match named {
        Some(m) => Err(format!("Looks like {} ({shown})", m.message())),
        None => Err(format!("{shown}.")),
    }
}

// ---------------------------------------------------------------------------------------------
// Stage 3: Q-learning
// ---------------------------------------------------------------------------------------------

/// Q-learning with the learner's functions on `id` for `steps` steps; returns the Q table and
/// the returns of the episodes.
#[allow(clippy::too_many_arguments)]
fn q_learning<E, U>(
    eg: &E,
    upd: &U,
    id: &str,
    steps: usize,
    eps: &dyn Fn(usize) -> f64,
    lr: &dyn Fn(usize) -> f64,
    gamma: f64,
    seed: u64,
) -> Result<(Vec<Vec<f64>>, Vec<f64>), String>
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
    U: Fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64,
{
    // The native grid world (`env::make` would still send these ids to Gymnasium).
    let mut env = crate::env::native::make(id).map_err(|e| e.to_string())?;
    let (crate::env::Space::Discrete(n_s), crate::env::Space::Discrete(n_a)) =
        (env.observation_space().clone(), env.action_space().clone())
    else {
        return Err(format!("{id} is not a tabular environment"));
    };
    let mut rng = crate::nn::seeded_rng(seed.wrapping_add(303));
    let mut q = vec![vec![0.0; n_a]; n_s];
    let state = |obs: &[f32]| obs.first().map_or(0, |x| *x as usize);
    let act = |q: &[Vec<f64>], s: usize, e: f64, rng: &mut crate::nn::SeededRng| {
        report::guard(|| eg(&q[s], e, rng))
            .map_err(|m| format!("epsilon_greedy {m}"))
            .and_then(|a| {
                (a < n_a)
                    .then_some(a)
                    .ok_or_else(|| format!("epsilon_greedy returned action {a} of {n_a}"))
            })
    };
    let mut s = state(&env.reset(Some(seed)).map_err(|e| e.to_string())?);
    let mut a = act(&q, s, eps(0), &mut rng)?;
    let (mut rets, mut ret) = (Vec::new(), 0.0);
    for step in 0..steps {
        let out = env
            .step(&crate::env::Action::Discrete(a))
            .map_err(|e| e.to_string())?;
        let s2 = state(&out.obs);
        ret += out.reward;
        let a2 = act(&q, s2, eps(step + 1), &mut rng)?;
        let t = Transition {
            s,
            a,
            r: out.reward,
            s2,
            a2,
            done: out.terminated,
        };
        let delta = report::guard(|| upd(&mut q, &t, lr(step), gamma))
            .map_err(|m| format!("q_learning_update {m}"))?;
        if !delta.is_finite() || q[s].iter().any(|x| !x.is_finite()) {
            return Err(format!("the Q table became NaN or infinite at step {step}"));
        }
        if out.terminated || out.truncated {
            rets.push(ret);
            ret = 0.0;
            s = state(&env.reset(None).map_err(|e| e.to_string())?);
            a = act(&q, s, eps(step + 1), &mut rng)?;
        } else {
            (s, a) = (s2, a2);
        }
    }
    Ok((q, rets))
}

fn greedy_policy(q: &[Vec<f64>]) -> Vec<usize> {
    q.iter().map(|r| ex0_2::argmax(r)).collect()
}

/// The return of the deterministic greedy path on a deterministic world, and whether it ends.
fn greedy_path(m: &TabularModel, pi: &[usize], max_steps: usize) -> (f64, bool, usize) {
    let mut s = m.initial.iter().position(|p| *p > 0.0).unwrap_or(0);
    let mut ret = 0.0;
    for k in 0..max_steps {
        let o = m.p[s][pi[s]][0];
        ret += o.reward;
        s = o.next;
        if o.terminated {
            return (ret, true, k + 1);
        }
    }
    (ret, false, max_steps)
}

/// The settings of the FrozenLake-v1 run.
#[derive(Clone, Copy, Debug)]
pub struct LakeSettings {
    pub steps: usize,
    /// The learning rate falls linearly from `lr` to `lr_end` over the run.
    pub lr: f64,
    pub lr_end: f64,
    pub gamma: f64,
    pub eps_end: f64,
    /// The fraction of the steps over which epsilon falls linearly from 1 to `eps_end`.
    pub decay_frac: f64,
}

/// The settings of the check.
pub const LAKE: LakeSettings = LakeSettings {
    steps: LAKE_STEPS,
    lr: LAKE_LR,
    lr_end: LAKE_LR_END,
    gamma: 0.99,
    eps_end: 0.05,
    decay_frac: 0.5,
};

/// Q-learning on FrozenLake-v1 with the learner's functions: (the greedy policy's exact success
/// probability within the time limit, the optimal policy's, episodes, the success rate of the
/// last 1000 training episodes).
pub fn lake_run<E, U>(
    eg: &E,
    upd: &U,
    s: &LakeSettings,
    seed: u64,
) -> Result<(f64, f64, usize, f64), String>
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
    U: Fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64,
{
    let id = "FrozenLake-v1";
    let decay = (s.steps as f64 * s.decay_frac).max(1.0);
    let eps = |t: usize| 1.0 - (1.0 - s.eps_end) * (t as f64 / decay).min(1.0);
    let n = s.steps as f64;
    let lr = |t: usize| s.lr + (s.lr_end - s.lr) * (t as f64 / n).min(1.0);
    let (q, rets) = q_learning(eg, upd, id, s.steps, &eps, &lr, s.gamma, seed)?;
    let world = crate::env::native::grid_world(id).map_err(|e| e.to_string())?;
    let m = world.model();
    let (_, pi_star) = ex0_2::optimal(m, s.gamma);
    let got = ex0_2::success_probability(m, &greedy_policy(&q), 100);
    let best = ex0_2::success_probability(m, &pi_star, 100);
    let tail = &rets[rets.len().saturating_sub(1000)..];
    let online = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    Ok((got, best, rets.len(), online))
}

fn learn_lake<E, U>(eg: &E, upd: &U, seed: u64, r: &Reporter) -> Result<(), String>
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
    U: Fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64,
{
    let id = "FrozenLake-v1";
    let (got, best, episodes, online) = lake_run(eg, upd, &LAKE, seed)?;
    let msg = format!(
        "after {LAKE_STEPS} steps ({episodes} episodes) the greedy policy reaches the goal with probability {got:.3} (exactly, on the model; the optimal policy {best:.3}); the last 1000 training episodes succeeded {online:.3} of the time"
    );
    if got >= best - LAKE_MARGIN {
        r.pass(id, msg);
        Ok(())
    } else {
        r.fail(id, msg.clone());
        Err(format!(
            "{id}: {msg}, more than {LAKE_MARGIN} below the optimum."
        ))
    }
}

fn learn_cliff<E, U>(eg: &E, upd: &U, seed: u64, r: &Reporter) -> Result<(), String>
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
    U: Fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64,
{
    let id = "CliffWalking-v1";
    let (q, rets) = q_learning(eg, upd, id, CLIFF_STEPS, &|_| 0.1, &|_| 0.5, 0.99, seed)?;
    let world = crate::env::native::grid_world(id).map_err(|e| e.to_string())?;
    let (ret, ended, len) = greedy_path(world.model(), &greedy_policy(&q), 200);
    let tail = &rets[rets.len().saturating_sub(100)..];
    let online = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    let walk = if ended {
        format!(
            "the greedy policy walks to the goal in {len} steps (return {})",
            format_num(ret)
        )
    } else {
        "the greedy policy does not reach the goal within 200 steps".to_string()
    };
    let msg = format!(
        "after {CLIFF_STEPS} steps ({} episodes, the last 100 with epsilon 0.1 averaging {}), {walk}",
        rets.len(),
        format_num(online)
    );
    if ended && ret >= -13.0 {
        r.pass(id, format!("{msg}: the optimal path along the cliff"));
        Ok(())
    } else {
        r.fail(id, msg.clone());
        Err(format!(
            "{id}: {msg}; Q-learning's greedy policy should take the optimal 13-step path along the cliff edge (return -13)."
        ))
    }
}

/// Grade the learner's two functions.
pub fn grade<E, U>(
    epsilon_greedy: &E,
    q_learning_update: &U,
    req: &Request,
    r: &Reporter,
) -> Outcome
where
    E: Fn(&[f64], f64, &mut dyn RngCore) -> usize,
    U: Fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64,
{
    r.section("q_learning_update: one transition on random Q tables");
    let cs = update_cases(req.seed);
    let mut first = None;
    let mut failed = 0;
    for c in &cs {
        match check_update(q_learning_update, c) {
            Ok(()) => {
                r.pass(c.name(), "");
            }
            Err((summary, detail)) => {
                failed += 1;
                let full = if first.is_none() {
                    format!("{summary}\n{detail}")
                } else {
                    summary.clone()
                };
                r.fail(c.name(), full);
                first.get_or_insert(summary);
            }
        }
    }
    if let Some(msg) = first {
        return Outcome::fail(format!(
            "q_learning_update: {failed} of {} updates differ from the reference. {msg}",
            cs.len()
        ));
    }

    r.section(format!(
        "epsilon_greedy: the frequency of every action over {DRAWS} calls"
    ));
    let gs = greedy_cases();
    // The stub first: always action 0, even where action 0 is not greedy and epsilon is 0 (on
    // a row of ties alone it would look like a tie-breaking mistake).
    let always_zero = gs.iter().enumerate().all(|(i, c)| {
        frequencies(epsilon_greedy, c, req.seed.wrapping_add(i as u64))
            .is_ok_and(|f| f.first() == Some(&1.0))
    });
    if always_zero {
        let msg = "epsilon_greedy returns action 0 on every row, whatever the values and epsilon: is it still the stub? Replace the placeholder under YOUR CODE HERE.";
        r.fail("every row", msg);
        return Outcome::fail(format!("epsilon_greedy: {msg}"));
    }
    let mut first = None;
    let mut failed = 0;
    for (i, c) in gs.iter().enumerate() {
        let name = format!("Q(s, .) = {}, epsilon {}", short_list(&c.row, 8), c.epsilon);
        match check_greedy(epsilon_greedy, c, req.seed.wrapping_add(i as u64)) {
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
    if let Some(msg) = first {
        return Outcome::fail(format!(
            "epsilon_greedy: {failed} of {} rows give the wrong action frequencies. {msg}",
            gs.len()
        ));
    }
    if req.quick {
        return Outcome::pass("the quick checks pass (the learning runs were skipped)");
    }

    r.section("Q-learning with your two functions");
    r.info(format!(
        "FrozenLake-v1 (slippery): {LAKE_STEPS} steps, lr from {LAKE_LR} down to {LAKE_LR_END}, gamma 0.99, epsilon from 1 to 0.05 over the first half; passes when the greedy policy's success probability is within {LAKE_MARGIN} of the optimum. CliffWalking-v1: {CLIFF_STEPS} steps, lr 0.5, epsilon 0.1; passes when the greedy policy walks the optimal path."
    ));
    if let Err(msg) = learn_lake(epsilon_greedy, q_learning_update, req.seed, r) {
        return Outcome::fail(format!("Q-learning with your functions: {msg}"));
    }
    if let Err(msg) = learn_cliff(epsilon_greedy, q_learning_update, req.seed, r) {
        return Outcome::fail(format!("Q-learning with your functions: {msg}"));
    }
    Outcome::pass(format!(
        "your update matches the reference on all {} transitions, epsilon_greedy draws with the right probabilities, and Q-learning with them solves FrozenLake-v1 and CliffWalking-v1.",
        cs.len()
    ))
}
