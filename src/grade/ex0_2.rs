//! Grader of exercise 0.2: the Bellman optimality backup inside value iteration (Foundations).
//!
//! The learner writes `bellman_backup(model, v, gamma)`: for every state s,
//!
//! ```text
//! Q(s, a) = sum over the outcomes (p, s', r, terminated) of (s, a) of p (r + gamma (1 - terminated) V(s'))
//! V'(s)   = max_a Q(s, a),      greedy(s) = an action reaching that max
//! ```
//!
//! and returns `(V', greedy)`. The model is a [`TabularModel`] (Gymnasium's `P`), as the grid
//! worlds of [`crate::env::native::grid`] expose it.
//!
//! Grading has two stages:
//!
//! 1. One backup against a reference computed here, on FrozenLake-v1 (slippery and not), a
//!    custom lake, FrozenLake8x8-v1, CliffWalking-v1 and random MDPs with unequal transition
//!    probabilities, with values V that are not zero at the terminal states (so that
//!    bootstrapping from them shows) and several discounts. On a mismatch the grader computes
//!    what the common mistakes give and names the one the output agrees with.
//! 2. (not with `quick`) Value iteration with the learner's backup, from V = 0 until the largest
//!    change of a sweep is below [`TOL`], on FrozenLake-v1, FrozenLake8x8-v1 and
//!    CliffWalking-v1 with gamma [`GAMMA`]: the greedy policy it ends with must be optimal, i.e.
//!    its exact value (policy evaluation on the model) equals the optimal value at every state
//!    within 1e-6. Its success rate over 1000 episodes (with the time limit) is shown beside the
//!    optimal policy's.

use rand::Rng as _;

use super::events::{Outcome, Reporter};
use super::report::{self, format_num, Request};
pub use crate::env::native::grid::{GridWorld, Outcome as Transition, TabularModel};

pub const TITLE: &str = "The Bellman optimality backup";

/// The discount of the value-iteration stage.
pub const GAMMA: f64 = 0.99;
/// Value iteration stops when the largest change of a sweep is below this.
pub const TOL: f64 = 1e-8;
/// And gives up after this many sweeps.
pub const MAX_SWEEPS: usize = 5000;
/// The grid worlds of the value-iteration stage.
pub const ENVS: [&str; 3] = ["FrozenLake-v1", "FrozenLake8x8-v1", "CliffWalking-v1"];

/// The exercise binary's `main`: grade the function and exit.
pub fn serve<F>(bellman_backup: F) -> !
where
    F: Fn(&TabularModel, &[f64], f64) -> (Vec<f64>, Vec<usize>),
{
    report::serve("0.2", |req, r| grade(&bellman_backup, req, r))
}

// ---------------------------------------------------------------------------------------------
// References (shared with exercise 0.3)
// ---------------------------------------------------------------------------------------------

/// Q(s, a) for every state and action, in f64.
pub fn q_table(m: &TabularModel, v: &[f64], gamma: f64) -> Vec<Vec<f64>> {
    q_table_with(m, v, |o, v| {
        o.prob * (o.reward + gamma * mask(o) * v[o.next])
    })
}

fn mask(o: &Transition) -> f64 {
    if o.terminated {
        0.0
    } else {
        1.0
    }
}

/// Q(s, a) with each outcome's term given by `term`, summed over the outcomes.
fn q_table_with(
    m: &TabularModel,
    v: &[f64],
    term: impl Fn(&Transition, &[f64]) -> f64,
) -> Vec<Vec<f64>> {
    m.p.iter()
        .map(|acts| {
            acts.iter()
                .map(|outs| outs.iter().map(|o| term(o, v)).sum())
                .collect()
        })
        .collect()
}

fn row_max(row: &[f64]) -> f64 {
    row.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// The first action with the largest value.
pub fn argmax(row: &[f64]) -> usize {
    let mut best = 0;
    for (a, &x) in row.iter().enumerate() {
        if x > row[best] {
            best = a;
        }
    }
    best
}

/// The reference backup: (V', greedy).
pub fn reference(m: &TabularModel, v: &[f64], gamma: f64) -> (Vec<f64>, Vec<usize>) {
    let q = q_table(m, v, gamma);
    (
        q.iter().map(|r| row_max(r)).collect(),
        q.iter().map(|r| argmax(r)).collect(),
    )
}

/// Value iteration with the reference backup: the optimal values and a greedy policy.
pub fn optimal(m: &TabularModel, gamma: f64) -> (Vec<f64>, Vec<usize>) {
    let mut v = vec![0.0; m.n_states];
    for _ in 0..100_000 {
        let (v2, _) = reference(m, &v, gamma);
        let delta = max_change(&v, &v2);
        v = v2;
        if delta < 1e-12 {
            break;
        }
    }
    let pi = reference(m, &v, gamma).1;
    (v, pi)
}

/// The exact discounted value of a deterministic policy (iterative policy evaluation to 1e-12).
pub fn evaluate(m: &TabularModel, pi: &[usize], gamma: f64) -> Vec<f64> {
    let mut v = vec![0.0; m.n_states];
    for _ in 0..1_000_000 {
        let v2: Vec<f64> = (0..m.n_states)
            .map(|s| {
                m.p[s][pi[s]]
                    .iter()
                    .map(|o| o.prob * (o.reward + gamma * mask(o) * v[o.next]))
                    .sum()
            })
            .collect();
        let delta = max_change(&v, &v2);
        v = v2;
        if delta < 1e-12 {
            break;
        }
    }
    v
}

/// The probability that a deterministic policy, started from the initial distribution, ends an
/// episode with a positive reward (reaches the goal) within `horizon` steps.
pub fn success_probability(m: &TabularModel, pi: &[usize], horizon: usize) -> f64 {
    // w[s]: the probability of success from s with k steps left.
    let mut w = vec![0.0; m.n_states];
    for _ in 0..horizon {
        w = (0..m.n_states)
            .map(|s| {
                m.p[s][pi[s]]
                    .iter()
                    .map(|o| {
                        let later = if o.terminated { 0.0 } else { w[o.next] };
                        let now = if o.terminated && o.reward > 0.0 {
                            1.0
                        } else {
                            0.0
                        };
                        o.prob * (now + later)
                    })
                    .sum()
            })
            .collect();
    }
    m.initial.iter().zip(&w).map(|(p, x)| p * x).sum()
}

/// The fraction of `episodes` simulated episodes (at most `horizon` steps each) in which a
/// deterministic policy reaches a terminal state with a positive reward, and their mean return.
pub fn simulate(
    m: &TabularModel,
    pi: &[usize],
    horizon: usize,
    episodes: usize,
    seed: u64,
) -> (f64, f64) {
    let mut rng = crate::nn::seeded_rng(seed);
    let draw = |probs: &mut dyn Iterator<Item = f64>, u: f64| {
        let mut total = 0.0;
        let mut last = 0;
        for (i, p) in probs.enumerate() {
            total += p;
            last = i;
            if total > u {
                return i;
            }
        }
        last
    };
    let (mut wins, mut ret) = (0usize, 0.0);
    for _ in 0..episodes {
        let mut s = draw(&mut m.initial.iter().copied(), rng.random());
        for _ in 0..horizon {
            let outs = &m.p[s][pi[s]];
            let o = outs[draw(&mut outs.iter().map(|o| o.prob), rng.random())];
            ret += o.reward;
            s = o.next;
            if o.terminated {
                wins += usize::from(o.reward > 0.0);
                break;
            }
        }
    }
    (wins as f64 / episodes as f64, ret / episodes as f64)
}

fn max_change(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------------------------
// The cases
// ---------------------------------------------------------------------------------------------

/// One backup to check: a model, values and a discount.
pub struct Case {
    pub name: String,
    pub model: TabularModel,
    pub v: Vec<f64>,
    pub gamma: f64,
}

/// A random lake of `nrow` x `ncol` with S at the top left, G at the bottom right and some
/// holes.
fn random_lake(nrow: usize, ncol: usize, rng: &mut impl rand::Rng) -> Vec<String> {
    (0..nrow)
        .map(|r| {
            (0..ncol)
                .map(|c| match (r, c) {
                    (0, 0) => 'S',
                    _ if r == nrow - 1 && c == ncol - 1 => 'G',
                    _ if rng.random_bool(0.2) => 'H',
                    _ => 'F',
                })
                .collect()
        })
        .collect()
}

/// A random MDP: every (s, a) has one to four outcomes with unequal probabilities, random
/// rewards, and some terminal.
pub fn random_mdp(n_states: usize, n_actions: usize, rng: &mut impl rand::Rng) -> TabularModel {
    let p = (0..n_states)
        .map(|_| {
            (0..n_actions)
                .map(|_| {
                    let k = rng.random_range(1..=4);
                    let w: Vec<f64> = (0..k).map(|_| rng.random_range(0.1..1.0)).collect();
                    let total: f64 = w.iter().sum();
                    w.iter()
                        .map(|x| Transition {
                            prob: x / total,
                            next: rng.random_range(0..n_states),
                            reward: (rng.random_range(-1.0..2.0f64) * 100.0).round() / 100.0,
                            terminated: rng.random_bool(0.25),
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    let mut initial = vec![0.0; n_states];
    initial[0] = 1.0;
    TabularModel {
        n_states,
        n_actions,
        p,
        initial,
    }
}

/// The backups of stage 1.
pub fn cases(seed: u64) -> Vec<Case> {
    let mut rng = crate::nn::seeded_rng(seed.wrapping_mul(0x2545_F491).wrapping_add(20));
    let mut out = Vec::new();
    let values = |n: usize, rng: &mut crate::nn::SeededRng| -> Vec<f64> {
        (0..n)
            .map(|_| (rng.random_range(-1.0..2.0f64) * 1000.0).round() / 1000.0)
            .collect()
    };
    let lake = |name: &'static str, desc: &[&str], slippery: bool| {
        GridWorld::frozen_lake(name, desc, slippery, 100).map(|g| g.model().clone())
    };
    let l4: Vec<&str> = crate::env::native::grid::LAKE_4X4.to_vec();
    let l8: Vec<&str> = crate::env::native::grid::LAKE_8X8.to_vec();
    let custom = random_lake(5, 6, &mut rng);
    let custom: Vec<&str> = custom.iter().map(String::as_str).collect();
    let mut push = |name: String, model: TabularModel, v: Vec<f64>, gamma: f64| {
        out.push(Case {
            name,
            model,
            v,
            gamma,
        })
    };
    if let Ok(m) = lake("FrozenLake-v1", &l4, true) {
        push(
            "FrozenLake-v1 (slippery), V = 0, gamma 0.99".into(),
            m.clone(),
            vec![0.0; 16],
            0.99,
        );
        let v = values(16, &mut rng);
        push(
            "FrozenLake-v1 (slippery), random V, gamma 0.9".into(),
            m,
            v,
            0.9,
        );
    }
    if let Ok(m) = lake("FrozenLake-v1", &l4, false) {
        let v = values(16, &mut rng);
        push(
            "FrozenLake-v1 (not slippery), random V, gamma 0.95".into(),
            m,
            v,
            0.95,
        );
    }
    if let Ok(m) = lake("FrozenLake-v1", &custom, true) {
        let v = values(m.n_states, &mut rng);
        push(
            format!(
                "a 5 x 6 lake {} (slippery), random V, gamma 0.99",
                custom.join("/")
            ),
            m,
            v,
            0.99,
        );
    }
    if let Ok(m) = lake("FrozenLake8x8-v1", &l8, true) {
        let v = values(64, &mut rng);
        push(
            "FrozenLake8x8-v1 (slippery), random V, gamma 0.99".into(),
            m,
            v,
            0.99,
        );
    }
    let cliff = GridWorld::cliff_walking().model().clone();
    let v = values(48, &mut rng)
        .iter()
        .map(|x| x * 10.0 - 5.0)
        .collect();
    push("CliffWalking-v1, random V, gamma 0.9".into(), cliff, v, 0.9);
    for (n, k, g) in [(7usize, 3usize, 0.9), (11, 2, 0.5), (5, 6, 0.99)] {
        let m = random_mdp(n, k, &mut rng);
        let v = values(n, &mut rng);
        push(
            format!("a random MDP with {n} states, {k} actions, unequal probabilities, gamma {g}"),
            m,
            v,
            g,
        );
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The mistakes
// ---------------------------------------------------------------------------------------------

/// The common mistakes the grader recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mistake {
    /// The outcomes' terms summed without their probabilities.
    NoProbabilities,
    /// Only the first outcome of each (s, a) used, as if the world were deterministic.
    FirstOutcomeOnly,
    /// r + V(s'): no discount.
    NoGamma,
    /// r + gamma V(s') even when the outcome is terminal.
    BootstrapsFromTerminal,
    /// max over the states for each action: one value per action instead of one per state.
    MaxOverStates,
    /// max over the outcomes (the luckiest next state) instead of their expectation.
    MaxOverOutcomes,
    /// The mean over the actions (evaluating the uniform random policy) instead of the max.
    MeanOverActions,
    /// The greedy action is the argmin.
    GreedyArgmin,
}

impl Mistake {
    pub fn message(self) -> &'static str {
        match self {
            Mistake::NoProbabilities => "the outcomes are added up without their probabilities: on a slippery lake each action has three possible results and the backup counted all three in full. Q(s,a) is an EXPECTATION over the outcomes: multiply each term r + gamma V(s') by its p before summing.",
            Mistake::FirstOutcomeOnly => "only the first outcome of each action is used, as if the world were deterministic. model.p[s][a] lists every possible result (p, s', r, terminated); Q(s,a) is the probability-weighted sum over all of them.",
            Mistake::NoGamma => "there is no discount: the backup uses r + V(s'). The future counts gamma times less than the present: r + gamma V(s').",
            Mistake::BootstrapsFromTerminal => "the backup bootstraps from terminal states: after an outcome with terminated = true the episode is over, so nothing follows it. Its term is r alone: p (r + gamma (1 - terminated) V(s')).",
            Mistake::MaxOverStates => "the max is taken over the wrong axis: you returned one value per ACTION (the best state for each action). V'(s) is the max over the actions a of Q(s, a), one value per state.",
            Mistake::MaxOverOutcomes => "the max is taken over the outcomes (the luckiest next state) instead of averaging them: the agent chooses its action, not where the ice sends it. Take the expectation over the outcomes, then the max over the actions.",
            Mistake::MeanOverActions => "V'(s) is the mean of Q(s, a) over the actions: that evaluates the uniformly random policy. The optimality backup takes the MAX over the actions.",
            Mistake::GreedyArgmin => "the greedy actions are those with the SMALLEST Q(s, a): greedy(s) must be an action whose Q(s, a) equals V'(s), the max.",
        }
    }
}

/// What each value mistake gives on `case` (the greedy mistakes are checked separately).
pub fn mistakes(case: &Case) -> Vec<(Mistake, Vec<f64>)> {
    let (m, v, g) = (&case.model, &case.v[..], case.gamma);
    let maxes = |q: Vec<Vec<f64>>| q.iter().map(|r| row_max(r)).collect::<Vec<f64>>();
    let q = q_table(m, v, g);
    let per_action: Vec<f64> = (0..m.n_actions)
        .map(|a| q.iter().map(|r| r[a]).fold(f64::NEG_INFINITY, f64::max))
        .collect();
    let first_only: Vec<Vec<f64>> =
        m.p.iter()
            .map(|acts| {
                acts.iter()
                    .map(|outs| {
                        outs.first()
                            .map_or(0.0, |o| o.reward + g * mask(o) * v[o.next])
                    })
                    .collect()
            })
            .collect();
    let luckiest: Vec<f64> =
        m.p.iter()
            .map(|acts| {
                acts.iter()
                    .flat_map(|outs| outs.iter().map(|o| o.reward + g * mask(o) * v[o.next]))
                    .fold(f64::NEG_INFINITY, f64::max)
            })
            .collect();
    vec![
        (
            Mistake::NoProbabilities,
            maxes(q_table_with(m, v, |o, v| {
                o.reward + g * mask(o) * v[o.next]
            })),
        ),
        (Mistake::FirstOutcomeOnly, maxes(first_only)),
        (
            Mistake::NoGamma,
            maxes(q_table_with(m, v, |o, v| {
                o.prob * (o.reward + mask(o) * v[o.next])
            })),
        ),
        (
            Mistake::BootstrapsFromTerminal,
            maxes(q_table_with(m, v, |o, v| {
                o.prob * (o.reward + g * v[o.next])
            })),
        ),
        (Mistake::MaxOverStates, per_action),
        (Mistake::MaxOverOutcomes, luckiest),
        (
            Mistake::MeanOverActions,
            q.iter()
                .map(|r| r.iter().sum::<f64>() / r.len() as f64)
                .collect(),
        ),
    ]
}

fn agrees(got: &[f64], want: &[f64], tol: f64) -> bool {
    got.len() == want.len() && got.iter().zip(want).all(|(a, b)| (a - b).abs() <= tol)
}

/// The tolerance of a value.
fn tol(case: &Case) -> f64 {
    1e-9 + 1e-9 * case.v.iter().map(|x| x.abs()).fold(1.0, f64::max)
}

/// Check one backup: `Err((summary, detail))` on a mismatch.
pub fn check_case(got: (Vec<f64>, Vec<usize>), case: &Case) -> Result<(), (String, String)> {
    let (vals, greedy) = got;
    let m = &case.model;
    let (want, _) = reference(m, &case.v, case.gamma);
    let tol = tol(case);
    let named = |vals: &[f64]| {
        mistakes(case)
            .into_iter()
            .find(|(_, mv)| !agrees(mv, &want, tol) && agrees(vals, mv, 1e-6))
            .map(|(mk, _)| mk)
    };
    if vals.len() != m.n_states {
        if let Some(mk) = named(&vals) {
            return Err((format!("Looks like {}", mk.message()), String::new()));
        }
        return Err((
            format!(
                "bellman_backup returned {} values for {} states: one value V'(s) per state, in the states' order.",
                vals.len(),
                m.n_states
            ),
            String::new(),
        ));
    }
    let bad: Vec<usize> = (0..m.n_states)
        .filter(|&s| !report::close(vals[s], want[s], 0.0, tol))
        .collect();
    if let Some(&s0) = bad.first() {
        let summary = if vals.iter().all(|x| *x == 0.0) && greedy.iter().all(|a| *a == 0) {
            "Every value is 0: is bellman_backup still the stub? Replace the placeholder under YOUR CODE HERE.".to_string()
        } else if let Some(mk) = named(&vals) {
            format!("Looks like {}", mk.message())
        } else if vals.iter().any(|x| !x.is_finite()) {
            "Some values are NaN or infinite.".to_string()
        } else {
            format!(
                "{} of {} values differ; at state {s0}: expected {}, got {}",
                bad.len(),
                vals.len(),
                format_num(want[s0]),
                format_num(vals[s0])
            )
        };
        let q = q_table(m, &case.v, case.gamma);
        let outs: Vec<String> = m.p[s0]
            .iter()
            .enumerate()
            .map(|(a, o)| {
                let parts: Vec<String> = o
                    .iter()
                    .map(|o| {
                        format!(
                            "(p {}, s' {}, r {}, terminated {}, V(s') {})",
                            format_num(o.prob),
                            o.next,
                            format_num(o.reward),
                            o.terminated,
                            format_num(case.v[o.next])
                        )
                    })
                    .collect();
                format!(
                    "  a = {a}: {}  -> Q = {}",
                    parts.join(" "),
                    format_num(q[s0][a])
                )
            })
            .collect();
        let detail = format!(
            "At state {s0} (gamma {}):\n{}\n  expected V'({s0}) = {}, got {}",
            case.gamma,
            outs.join("\n"),
            format_num(want[s0]),
            format_num(vals[s0])
        );
        return Err((summary, detail));
    }
    if greedy.len() != m.n_states {
        return Err((
            format!(
                "the values are right, but bellman_backup returned {} greedy actions for {} states: one action per state.",
                greedy.len(),
                m.n_states
            ),
            String::new(),
        ));
    }
    let q = q_table(m, &case.v, case.gamma);
    if let Some(s) = (0..m.n_states).find(|&s| greedy[s] >= m.n_actions) {
        return Err((
            format!(
                "greedy[{s}] is {}, but there are only {} actions (0 to {}).",
                greedy[s],
                m.n_actions,
                m.n_actions - 1
            ),
            String::new(),
        ));
    }
    let wrong: Vec<usize> = (0..m.n_states)
        .filter(|&s| q[s][greedy[s]] < want[s] - tol)
        .collect();
    if let Some(&s) = wrong.first() {
        let argmin = wrong.iter().all(|&s| {
            let lo = q[s].iter().copied().fold(f64::INFINITY, f64::min);
            (q[s][greedy[s]] - lo).abs() <= tol
        });
        let summary = if argmin {
            format!("Looks like {}", Mistake::GreedyArgmin.message())
        } else {
            format!(
                "the values are right, but at {} states the greedy action does not reach the max: greedy(s) must be an action with Q(s, a) = V'(s)."
                , wrong.len()
            )
        };
        let row: Vec<f64> = q[s].clone();
        return Err((
            summary,
            format!(
                "At state {s}: Q(s, .) = {}, your greedy action {}",
                report::short_list(&row, 8),
                greedy[s]
            ),
        ));
    }
    Ok(())
}

/// The value mistake that every case's values agree with (and that differs from the reference
/// on at least one of them), if there is one.
fn named_by_all(cs: &[Case], values: &[Option<Vec<f64>>]) -> Option<Mistake> {
    let per_case: Vec<Vec<(Mistake, Vec<f64>)>> = cs.iter().map(mistakes).collect();
    let n = per_case.first()?.len();
    (0..n)
        .find(|&i| {
            let mut differs = false;
            let all = cs.iter().zip(values).zip(&per_case).all(|((c, got), ms)| {
                let Some(got) = got else { return false };
                let want = reference(&c.model, &c.v, c.gamma).0;
                differs |= !agrees(&ms[i].1, &want, tol(c));
                agrees(got, &ms[i].1, 1e-6)
            });
            all && differs
        })
        .map(|i| per_case[0][i].0)
}

// ---------------------------------------------------------------------------------------------
// Stage 2: value iteration
// ---------------------------------------------------------------------------------------------

/// Value iteration with the learner's backup: (values, greedy, sweeps, last residual).
fn value_iteration<F>(
    f: &F,
    m: &TabularModel,
    gamma: f64,
) -> Result<(Vec<f64>, Vec<usize>, usize, f64), String>
where
    F: Fn(&TabularModel, &[f64], f64) -> (Vec<f64>, Vec<usize>),
{
    let mut v = vec![0.0; m.n_states];
    let mut greedy = vec![0; m.n_states];
    let mut residual = f64::INFINITY;
    for sweep in 1..=MAX_SWEEPS {
        let (v2, g2) =
            report::guard(|| f(m, &v, gamma)).map_err(|e| format!("bellman_backup {e}"))?;
        if v2.len() != m.n_states || g2.len() != m.n_states {
            return Err(format!(
                "bellman_backup returned {} values and {} actions for {} states",
                v2.len(),
                g2.len(),
                m.n_states
            ));
        }
        if v2.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "the values became NaN or infinite at sweep {sweep}"
            ));
        }
        residual = max_change(&v, &v2);
        v = v2;
        greedy = g2;
        if residual < TOL {
            return Ok((v, greedy, sweep, residual));
        }
    }
    Ok((v, greedy, MAX_SWEEPS, residual))
}

/// The episode length of a grid world: its time limit (CliffWalking-v1 has none; its episodes
/// are simulated up to 1000 steps).
pub fn horizon(id: &str) -> usize {
    match id {
        "FrozenLake8x8-v1" => 200,
        "CliffWalking-v1" => 1000,
        _ => 100,
    }
}

/// Stage 2 on one grid world: `Ok(summary)` or `Err(summary)`.
fn plan<F>(f: &F, id: &str, r: &Reporter) -> Result<(), String>
where
    F: Fn(&TabularModel, &[f64], f64) -> (Vec<f64>, Vec<usize>),
{
    let world = crate::env::native::grid_world(id).map_err(|e| e.to_string())?;
    let m = world.model();
    let horizon = horizon(id);
    let (_, greedy, sweeps, residual) = value_iteration(f, m, GAMMA)?;
    if residual >= TOL {
        let msg = format!("value iteration did not converge in {MAX_SWEEPS} sweeps (the last one still changed a value by {}): does every backup shrink the differences by gamma?", format_num(residual));
        r.fail(id, msg.clone());
        return Err(format!("{id}: {msg}"));
    }
    if let Some(s) = greedy.iter().position(|a| *a >= m.n_actions) {
        let msg = format!("greedy[{s}] = {} is not an action", greedy[s]);
        r.fail(id, msg.clone());
        return Err(format!("{id}: {msg}"));
    }
    let (v_star, pi_star) = optimal(m, GAMMA);
    let v_pi = evaluate(m, &greedy, GAMMA);
    let worse: Vec<usize> = (0..m.n_states)
        .filter(|&s| v_pi[s] < v_star[s] - 1e-6)
        .collect();
    let (rate, ret) = simulate(m, &greedy, horizon, 1000, 7);
    let (rate_star, ret_star) = simulate(m, &pi_star, horizon, 1000, 7);
    let start = m.initial.iter().position(|p| *p > 0.0).unwrap_or(0);
    let shown = if id == "CliffWalking-v1" {
        format!(
            "mean return {} over 1000 episodes (the optimal policy: {})",
            format_num(ret),
            format_num(ret_star)
        )
    } else {
        format!(
            "success rate {:.3} over 1000 episodes of at most {horizon} steps (the optimal policy: {:.3})",
            rate, rate_star
        )
    };
    if let Some(&s) = worse.first() {
        let msg = format!(
            "after {sweeps} sweeps the greedy policy is not optimal: at {} states its exact value is below the optimum (at state {s}: {} instead of {}); {shown}",
            worse.len(),
            format_num(v_pi[s]),
            format_num(v_star[s])
        );
        r.fail(id, msg.clone());
        return Err(format!("{id}: {msg}"));
    }
    let msg = format!(
        "converged in {sweeps} sweeps; the greedy policy is optimal at all {} states (V(start) = {}); {shown}",
        m.n_states,
        format_num(v_pi[start])
    );
    r.pass(id, msg);
    Ok(())
}

/// Grade the learner's backup.
pub fn grade<F>(bellman_backup: &F, req: &Request, r: &Reporter) -> Outcome
where
    F: Fn(&TabularModel, &[f64], f64) -> (Vec<f64>, Vec<usize>),
{
    r.section("bellman_backup: one sweep against the reference on grid worlds and random MDPs");
    let cs = cases(req.seed);
    let mut failed = 0;
    let mut first = None;
    // The values of every case, to name a mistake by all of them together: on one case two
    // mistakes can give the same numbers (on a lake with V = 0, summing the outcomes without
    // their probabilities and taking only the first outcome often agree).
    let mut all_values = Vec::new();
    for case in &cs {
        let res = match report::guard(|| bellman_backup(&case.model, &case.v, case.gamma)) {
            Ok(got) => {
                all_values.push(Some(got.0.clone()));
                check_case(got, case)
            }
            Err(e) => {
                all_values.push(None);
                Err((format!("bellman_backup {e}"), String::new()))
            }
        };
        match res {
            Ok(()) => {
                r.pass(&case.name, "");
            }
            Err((summary, detail)) => {
                failed += 1;
                let full = if detail.is_empty() || first.is_some() {
                    summary.clone()
                } else {
                    format!("{summary}\n{detail}")
                };
                r.fail(&case.name, full);
                first.get_or_insert(summary);
            }
        }
    }
    if let Some(msg) = first {
        let msg = match named_by_all(&cs, &all_values) {
            Some(m) => format!("Looks like {}", m.message()),
            None => msg,
        };
        return Outcome::fail(format!(
            "bellman_backup: {failed} of {} cases differ from the reference. {msg}",
            cs.len()
        ));
    }
    if req.quick {
        return Outcome::pass("the quick checks pass (value iteration was skipped)");
    }
    r.section(format!(
        "Value iteration with your backup from V = 0, gamma {GAMMA}, until no value changes by {TOL}"
    ));
    r.info("passes when the greedy policy it ends with is optimal at every state (its exact value, by policy evaluation on the model, equals the optimal value)");
    for id in ENVS {
        if let Err(msg) = plan(bellman_backup, id, r) {
            return Outcome::fail(format!("value iteration with your backup: {msg}"));
        }
    }
    Outcome::pass(format!(
        "your backup matches the reference on all {} cases, and value iteration with it finds the optimal policy of {}.",
        cs.len(),
        ENVS.join(", ")
    ))
}
