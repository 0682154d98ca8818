//! Exercises 0.2 (the Bellman optimality backup) and 0.3 (the tabular Q-learning update with
//! epsilon-greedy) of the Foundations lesson, end to end.
//!
//! - The worked solutions pass their graders on several seeds, learning stages included (value
//!   iteration and Q-learning on the native grid worlds take well under a second), and the
//!   untouched starting files fail with a NOT YET that says they are the stub.
//! - For every named mistake, a learner's function that makes it, and the verdict it must get.
//! - Correct solutions written differently pass.

use rand::{Rng, RngCore};
use spinup::grade::events::{Event, Outcome};
use spinup::grade::ex0_2::{self, TabularModel};
use spinup::grade::ex0_3::{self, GreedyMistake, Transition, UpdateMistake};
use spinup::grade::report::Request;
use std::sync::{Arc, Mutex};

#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise0_2_soln.rs"]
mod soln0_2;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise0_3_soln.rs"]
mod soln0_3;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise0_2.rs"]
mod stub0_2;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise0_3.rs"]
mod stub0_3;

#[path = "common/grading.rs"]
mod grading;
use grading::{failed_checks, graded, quick};

fn full(seed: u64) -> Request {
    Request {
        seed,
        ..Default::default()
    }
}

// ---------------------------------------------------------------------------------------------
// 0.2
// ---------------------------------------------------------------------------------------------

type Backup = fn(&TabularModel, &[f64], f64) -> (Vec<f64>, Vec<usize>);

fn grade_0_2(f: Backup, req: &Request) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    graded(|r| ex0_2::grade(&f, req, r))
}

#[test]
fn solution_0_2_passes_with_value_iteration_and_the_stub_fails() {
    for seed in [0, 1, 2, 5] {
        let (out, ev) = grade_0_2(soln0_2::bellman_backup, &full(seed));
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
        assert!(out.message.contains("optimal policy"), "{}", out.message);
    }
    let (out, ev) = grade_0_2(stub0_2::bellman_backup, &full(0));
    assert!(!out.passed);
    assert!(out.message.contains("still the stub"), "{}", out.message);
    assert!(!failed_checks(&ev).is_empty());
}

/// A backup written from parts: `term(outcome, v, gamma)` per outcome, `combine` over the
/// outcomes of one action, and `pick` over the actions of one state.
fn backup_with(
    m: &TabularModel,
    v: &[f64],
    g: f64,
    term: impl Fn(&ex0_2::Transition, &[f64], f64) -> f64,
    combine: impl Fn(Vec<f64>) -> f64,
    pick: impl Fn(&[f64]) -> (f64, usize),
) -> (Vec<f64>, Vec<usize>) {
    let mut vals = Vec::new();
    let mut greedy = Vec::new();
    for s in 0..m.n_states {
        let q: Vec<f64> = (0..m.n_actions)
            .map(|a| combine(m.p[s][a].iter().map(|o| term(o, v, g)).collect()))
            .collect();
        let (x, a) = pick(&q);
        vals.push(x);
        greedy.push(a);
    }
    (vals, greedy)
}

fn fut(o: &ex0_2::Transition, v: &[f64]) -> f64 {
    if o.terminated {
        0.0
    } else {
        v[o.next]
    }
}
fn right_term(o: &ex0_2::Transition, v: &[f64], g: f64) -> f64 {
    o.prob * (o.reward + g * fut(o, v))
}
fn sum(x: Vec<f64>) -> f64 {
    x.iter().sum()
}
fn best(q: &[f64]) -> (f64, usize) {
    let a = ex0_2::argmax(q);
    (q[a], a)
}

fn b_no_probabilities(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    backup_with(m, v, g, |o, v, g| o.reward + g * fut(o, v), sum, best)
}
fn b_first_outcome(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    backup_with(m, v, g, |o, v, g| o.reward + g * fut(o, v), |x| x[0], best)
}
fn b_no_gamma(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    backup_with(
        m,
        v,
        g,
        |o, v, _| o.prob * (o.reward + fut(o, v)),
        sum,
        best,
    )
}
fn b_bootstraps_terminal(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    backup_with(
        m,
        v,
        g,
        |o, v, g| o.prob * (o.reward + g * v[o.next]),
        sum,
        best,
    )
}
fn b_max_over_states(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    // Q laid out as q[a][s], then the max of each row: one value per action.
    let q: Vec<Vec<f64>> = (0..m.n_actions)
        .map(|a| {
            (0..m.n_states)
                .map(|s| m.p[s][a].iter().map(|o| right_term(o, v, g)).sum())
                .collect()
        })
        .collect();
    let vals = q.iter().map(|r| best(r).0).collect();
    let greedy = q.iter().map(|r| best(r).1).collect();
    (vals, greedy)
}
fn b_max_over_outcomes(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    backup_with(
        m,
        v,
        g,
        |o, v, g| o.reward + g * fut(o, v),
        |x| x.into_iter().fold(f64::NEG_INFINITY, f64::max),
        best,
    )
}
fn b_mean_over_actions(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    backup_with(m, v, g, right_term, sum, |q| {
        (q.iter().sum::<f64>() / q.len() as f64, best(q).1)
    })
}
fn b_argmin(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    backup_with(m, v, g, right_term, sum, |q| {
        let lo = (0..q.len()).fold(0, |b, a| if q[a] < q[b] { a } else { b });
        (best(q).0, lo)
    })
}

#[test]
fn wrong_0_2_backups_get_their_named_verdicts() {
    use ex0_2::Mistake;
    let cases: [(Backup, Mistake); 8] = [
        (b_no_probabilities, Mistake::NoProbabilities),
        (b_first_outcome, Mistake::FirstOutcomeOnly),
        (b_no_gamma, Mistake::NoGamma),
        (b_bootstraps_terminal, Mistake::BootstrapsFromTerminal),
        (b_max_over_states, Mistake::MaxOverStates),
        (b_max_over_outcomes, Mistake::MaxOverOutcomes),
        (b_mean_over_actions, Mistake::MeanOverActions),
        (b_argmin, Mistake::GreedyArgmin),
    ];
    let mut seen = std::collections::HashSet::new();
    for (f, mistake) in cases {
        for seed in [0, 3] {
            let (out, _) = grade_0_2(f, &quick(seed));
            assert!(!out.passed, "{mistake:?} passed");
            assert!(
                out.message.contains(mistake.message()),
                "{mistake:?} (seed {seed}): {}",
                out.message
            );
        }
        assert!(
            seen.insert(mistake.message()),
            "{mistake:?}: a shared message"
        );
    }
}

/// Correct, written differently: the max via iterators, greedy ties to the last action.
fn b_iterators(m: &TabularModel, v: &[f64], g: f64) -> (Vec<f64>, Vec<usize>) {
    let q: Vec<Vec<f64>> =
        m.p.iter()
            .map(|acts| {
                acts.iter()
                    .map(|outs| {
                        outs.iter()
                            .map(|o| o.prob * o.reward + o.prob * g * fut(o, v))
                            .sum()
                    })
                    .collect()
            })
            .collect();
    let greedy: Vec<usize> = q
        .iter()
        .map(|r| {
            (0..r.len())
                .max_by(|&a, &b| r[a].partial_cmp(&r[b]).unwrap())
                .unwrap()
        })
        .collect();
    (q.iter().zip(&greedy).map(|(r, &a)| r[a]).collect(), greedy)
}

#[test]
fn a_correct_0_2_written_differently_passes() {
    for seed in [0, 4] {
        let (out, ev) = grade_0_2(b_iterators, &full(seed));
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    }
}

fn b_panics(m: &TabularModel, v: &[f64], _g: f64) -> (Vec<f64>, Vec<usize>) {
    (vec![v[m.n_states + 3]], vec![])
}

#[test]
fn a_panic_in_0_2_is_a_failed_check() {
    let (out, _) = grade_0_2(b_panics, &quick(0));
    assert!(!out.passed);
    assert!(out.message.contains("panicked"), "{}", out.message);
}

#[test]
fn the_0_2_mistakes_differ_from_the_reference_and_from_each_other() {
    // On the first seed's cases, every mistake differs from the reference on some case, and no
    // two mistakes give the same values everywhere.
    let cs = ex0_2::cases(0);
    let outs: Vec<_> = cs.iter().map(ex0_2::mistakes).collect();
    let close = |a: &[f64], b: &[f64]| {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
    };
    for i in 0..outs[0].len() {
        assert!(
            cs.iter()
                .zip(&outs)
                .any(|(c, o)| !close(&o[i].1, &ex0_2::reference(&c.model, &c.v, c.gamma).0)),
            "{:?}",
            outs[0][i].0
        );
        for j in i + 1..outs[0].len() {
            assert!(
                !outs.iter().all(|o| close(&o[i].1, &o[j].1)),
                "{:?} {:?}",
                outs[0][i].0,
                outs[0][j].0
            );
        }
    }
    // The worked example of the file: V'(14) = 1/3 on FrozenLake-v1 from V = 0.
    let lake = spinup::env::native::grid_world("FrozenLake-v1").unwrap();
    let (v, g) = ex0_2::reference(lake.model(), &[0.0; 16], 0.99);
    // (Down, right and up each reach G with probability 1/3 there; 11, above G, is a hole.)
    assert!(
        (v[14] - 1.0 / 3.0).abs() < 1e-12
            && g[14] != 0
            && v.iter().filter(|x| **x != 0.0).count() == 1,
        "{v:?} {g:?}"
    );
    // The optimal success rate of FrozenLake-v1 (100 steps, gamma 0.99) is about 0.74.
    let (_, pi) = ex0_2::optimal(lake.model(), 0.99);
    let p = ex0_2::success_probability(lake.model(), &pi, 100);
    assert!((0.72..0.76).contains(&p), "{p}");
}

// ---------------------------------------------------------------------------------------------
// 0.3
// ---------------------------------------------------------------------------------------------

type Eg = fn(&[f64], f64, &mut dyn RngCore) -> usize;
type Upd = fn(&mut [Vec<f64>], &Transition, f64, f64) -> f64;

fn grade_0_3(e: Eg, u: Upd, req: &Request) -> (Outcome, Arc<Mutex<Vec<Event>>>) {
    graded(|r| ex0_3::grade(&e, &u, req, r))
}

#[test]
fn solution_0_3_passes_with_q_learning_and_the_stub_fails() {
    for seed in [0, 1, 2, 9] {
        let (out, ev) = grade_0_3(
            soln0_3::epsilon_greedy,
            soln0_3::q_learning_update,
            &full(seed),
        );
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, _) = grade_0_3(
        stub0_3::epsilon_greedy,
        stub0_3::q_learning_update,
        &full(0),
    );
    assert!(!out.passed);
    assert!(
        out.message.contains("q_learning_update still the stub"),
        "{}",
        out.message
    );
    // The update written, epsilon_greedy still the stub.
    let (out, _) = grade_0_3(
        stub0_3::epsilon_greedy,
        soln0_3::q_learning_update,
        &full(0),
    );
    assert!(!out.passed);
    assert!(out.message.contains("still the stub"), "{}", out.message);
}

fn max_of(row: &[f64]) -> f64 {
    row.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

fn u_sarsa(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let future = if t.done { 0.0 } else { q[t.s2][t.a2] };
    let d = t.r + g * future - q[t.s][t.a];
    q[t.s][t.a] += lr * d;
    d
}
fn u_no_mask(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let d = t.r + g * max_of(&q[t.s2]) - q[t.s][t.a];
    q[t.s][t.a] += lr * d;
    d
}
fn target(q: &[Vec<f64>], t: &Transition, g: f64) -> f64 {
    t.r + g * if t.done { 0.0 } else { max_of(&q[t.s2]) }
}
fn u_lr_on_target(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let y = target(q, t, g);
    let d = y - q[t.s][t.a];
    q[t.s][t.a] += lr * y - q[t.s][t.a];
    d
}
fn u_no_minus_old(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let y = target(q, t, g);
    q[t.s][t.a] += lr * y;
    y
}
fn u_lr_on_old(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let y = target(q, t, g);
    let d = y - q[t.s][t.a];
    q[t.s][t.a] = (1.0 - lr) * q[t.s][t.a] + y;
    d
}
fn u_no_gamma(q: &mut [Vec<f64>], t: &Transition, lr: f64, _g: f64) -> f64 {
    let d = target(q, t, 1.0) - q[t.s][t.a];
    q[t.s][t.a] += lr * d;
    d
}
fn u_wrong_entry(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let d = target(q, t, g) - q[t.s][t.a];
    q[t.s2][t.a] += lr * d;
    d
}
fn u_td_sign(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let d = target(q, t, g) - q[t.s][t.a];
    q[t.s][t.a] += lr * d;
    -d
}

#[test]
fn wrong_0_3_updates_get_their_named_verdicts() {
    let cases: [(Upd, UpdateMistake); 8] = [
        (u_sarsa, UpdateMistake::SarsaTarget),
        (u_no_mask, UpdateMistake::NoDoneMask),
        (u_lr_on_target, UpdateMistake::LrOnTargetOnly),
        (u_no_minus_old, UpdateMistake::NoMinusOld),
        (u_lr_on_old, UpdateMistake::LrOnOldOnly),
        (u_no_gamma, UpdateMistake::NoGamma),
        (u_wrong_entry, UpdateMistake::WrongEntry),
        (u_td_sign, UpdateMistake::TdErrorSign),
    ];
    let mut seen = std::collections::HashSet::new();
    for (u, mistake) in cases {
        for seed in [0, 2] {
            let (out, _) = grade_0_3(soln0_3::epsilon_greedy, u, &quick(seed));
            assert!(!out.passed, "{mistake:?} passed");
            assert!(
                out.message.contains(mistake.message()),
                "{mistake:?} (seed {seed}): {}",
                out.message
            );
        }
        assert!(seen.insert(mistake.message()), "{mistake:?}");
    }
}

fn ties(row: &[f64]) -> Vec<usize> {
    let b = max_of(row);
    (0..row.len()).filter(|&a| row[a] == b).collect()
}
fn e_ties_first(row: &[f64], e: f64, rng: &mut dyn RngCore) -> usize {
    if rng.random::<f64>() < e {
        return rng.random_range(0..row.len());
    }
    ties(row)[0]
}
fn e_ties_last(row: &[f64], e: f64, rng: &mut dyn RngCore) -> usize {
    if rng.random::<f64>() < e {
        return rng.random_range(0..row.len());
    }
    (0..row.len())
        .max_by(|&a, &b| row[a].partial_cmp(&row[b]).unwrap())
        .unwrap()
}
fn e_inverted(row: &[f64], e: f64, rng: &mut dyn RngCore) -> usize {
    if rng.random::<f64>() > e {
        return rng.random_range(0..row.len());
    }
    let t = ties(row);
    t[rng.random_range(0..t.len())]
}
fn e_only_non_greedy(row: &[f64], e: f64, rng: &mut dyn RngCore) -> usize {
    let t = ties(row);
    let others: Vec<usize> = (0..row.len()).filter(|a| !t.contains(a)).collect();
    if rng.random::<f64>() < e && !others.is_empty() {
        return others[rng.random_range(0..others.len())];
    }
    t[rng.random_range(0..t.len())]
}
fn e_never_explores(row: &[f64], _e: f64, rng: &mut dyn RngCore) -> usize {
    let t = ties(row);
    t[rng.random_range(0..t.len())]
}
fn e_argmin(row: &[f64], e: f64, rng: &mut dyn RngCore) -> usize {
    if rng.random::<f64>() < e {
        return rng.random_range(0..row.len());
    }
    let lo = row.iter().copied().fold(f64::INFINITY, f64::min);
    let t: Vec<usize> = (0..row.len()).filter(|&a| row[a] == lo).collect();
    t[rng.random_range(0..t.len())]
}

#[test]
fn wrong_0_3_epsilon_greedies_get_their_named_verdicts() {
    let cases: [(Eg, GreedyMistake); 6] = [
        (e_ties_first, GreedyMistake::TiesToFirst),
        (e_ties_last, GreedyMistake::TiesToLast),
        (e_inverted, GreedyMistake::EpsilonInverted),
        (e_only_non_greedy, GreedyMistake::ExploresOnlyNonGreedy),
        (e_never_explores, GreedyMistake::NeverExplores),
        (e_argmin, GreedyMistake::Argmin),
    ];
    for (e, mistake) in cases {
        for seed in [0, 5] {
            let (out, _) = grade_0_3(e, soln0_3::q_learning_update, &quick(seed));
            assert!(!out.passed, "{mistake:?} passed");
            assert!(
                out.message.contains(mistake.message()),
                "{mistake:?} (seed {seed}): {}",
                out.message
            );
        }
    }
}

/// Correct, written differently: ties by reservoir sampling, exploration by random_bool.
fn e_reservoir(row: &[f64], e: f64, rng: &mut dyn RngCore) -> usize {
    if rng.random_bool(e) {
        return rng.random_range(0..row.len());
    }
    let mut best = 0;
    let mut seen = 0;
    for a in 0..row.len() {
        if row[a] > row[best] {
            best = a;
            seen = 1;
        } else if row[a] == row[best] {
            seen += 1;
            if rng.random_range(0..seen) == 0 {
                best = a;
            }
        }
    }
    best
}
fn u_blend(q: &mut [Vec<f64>], t: &Transition, lr: f64, g: f64) -> f64 {
    let y = target(q, t, g);
    let d = y - q[t.s][t.a];
    q[t.s][t.a] = (1.0 - lr) * q[t.s][t.a] + lr * y;
    d
}

#[test]
fn a_correct_0_3_written_differently_passes() {
    for seed in [0, 3] {
        let (out, ev) = grade_0_3(e_reservoir, u_blend, &full(seed));
        assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    }
}

fn e_out_of_range(row: &[f64], _e: f64, _rng: &mut dyn RngCore) -> usize {
    row.len()
}

#[test]
fn an_action_out_of_range_is_a_clear_failure() {
    let (out, _) = grade_0_3(e_out_of_range, soln0_3::q_learning_update, &quick(0));
    assert!(!out.passed);
    assert!(out.message.contains("returned action 4"), "{}", out.message);
}
