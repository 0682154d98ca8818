//! Facts stated in the introduction, Parts 1-3 and the Foundations page of the course, checked
//! against computation.
//!
//! - Every quiz that asks for a number has its answer recomputed here from the numbers in the
//!   question (with the tutor's own `discount_cumsum` where the lesson says so), and the choice at
//!   `answer` must be that number. At least a third of each page's quizzes must be such checked
//!   calculations.
//! - Worked examples in the text are recomputed and must appear with the computed value.
//! - Part 3's claim that the loss gradient is proportional to minus the policy-gradient estimate,
//!   with the factor N/S, is checked against the real `compute_loss` and autodiff.
//! - Every "prove it"/"can you show" prompt in these pages is followed by a `reveal` block.
//!
//! Failures name the page and the quiz question.

use std::path::PathBuf;

use candle_core::{Device, Tensor};
use spinup::algos::discount_cumsum;
use spinup::algos::pg_math::simple_pg::compute_loss;
use spinup::lessons::{parse_quiz, scan_lesson, Quiz};
use spinup::nn::{seeded_rng, Activation, Actor, MlpCategoricalActor};

const PAGES: &[&str] = &[
    "intro.md",
    "rl_intro1_key_concepts.md",
    "foundations.md",
    "rl_intro2_kinds_of_algorithms.md",
    "rl_intro3_policy_optimization.md",
];

fn read(page: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("lessons")
        .join(page);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()))
}

fn quizzes(page: &str) -> Vec<Quiz> {
    scan_lesson(&read(page))
        .blocks
        .iter()
        .filter(|(_, lang, _)| lang == "quiz")
        .map(|(line, _, src)| {
            parse_quiz(src).unwrap_or_else(|e| panic!("{page}:{line}: quiz does not parse: {e}"))
        })
        .collect()
}

/// A number as the lessons write it: at most `dp` decimals, trailing zeros dropped.
fn num(x: f64, dp: usize) -> String {
    let s = format!("{x:.dp$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s
    }
}

/// `$(a, b, c)$` as the lessons write a vector.
fn vector(xs: &[f64], dp: usize) -> String {
    let parts: Vec<String> = xs.iter().map(|&x| num(x, dp)).collect();
    format!("$({})$", parts.join(", "))
}

fn f32s(xs: &[f64]) -> Vec<f32> {
    xs.iter().map(|&x| x as f32).collect()
}

fn f64s(xs: &[f32]) -> Vec<f64> {
    xs.iter().map(|&x| x as f64).collect()
}

fn log_softmax(logits: &[f64]) -> Vec<f64> {
    let lse = logits.iter().map(|x| x.exp()).sum::<f64>().ln();
    logits.iter().map(|x| x - lse).collect()
}

fn diag_gaussian_logp(a: &[f64], mu: &[f64], log_std: &[f64]) -> f64 {
    let k = a.len() as f64;
    let s: f64 = (0..a.len())
        .map(|i| ((a[i] - mu[i]) / log_std[i].exp()).powi(2) + 2.0 * log_std[i])
        .sum();
    -0.5 * (s + k * (2.0 * std::f64::consts::PI).ln())
}

/// Optimal values of the two-state world of Part 1 (A: stay pays 1 and remains, go pays 0 and
/// moves to B; B pays 2 and remains), by value iteration: (V*(A), V*(B), Q*(A,stay), Q*(A,go)).
fn two_state_world(gamma: f64) -> (f64, f64, f64, f64) {
    let (mut va, mut vb) = (0.0f64, 0.0f64);
    for _ in 0..10_000 {
        let nb = 2.0 + gamma * vb;
        let na = (1.0 + gamma * va).max(gamma * vb);
        va = na;
        vb = nb;
    }
    (va, vb, 1.0 + gamma * va, gamma * vb)
}

/// GAE-lambda advantages of one finished episode, as the lesson describes them: TD residuals,
/// then `discount_cumsum` with gamma * lambda.
fn gae(rews: &[f64], vals: &[f64], last_val: f64, gamma: f64, lam: f64) -> Vec<f64> {
    let deltas: Vec<f64> = (0..rews.len())
        .map(|t| {
            let next = if t + 1 < vals.len() {
                vals[t + 1]
            } else {
                last_val
            };
            rews[t] + gamma * next - vals[t]
        })
        .collect();
    f64s(&discount_cumsum(&f32s(&deltas), (gamma * lam) as f32))
}

/// A quiz check: a substring identifying the question, and the text the answer choice must
/// contain (computed from the question's numbers).
struct Check {
    question: &'static str,
    answer_contains: String,
}

fn check_page(page: &str, checks: &[Check]) {
    let qs = quizzes(page);
    let mut problems = Vec::new();
    for c in checks {
        let found: Vec<&Quiz> = qs.iter().filter(|q| q.q.contains(c.question)).collect();
        match found.as_slice() {
            [q] => {
                let chosen = &q.choices[q.answer];
                if !chosen.contains(&c.answer_contains) {
                    problems.push(format!(
                        "{page}: quiz \"{}\": the answer key points at `{chosen}`, but the computed answer is `{}`",
                        q.q, c.answer_contains
                    ));
                }
                let others = q
                    .choices
                    .iter()
                    .enumerate()
                    .filter(|(i, ch)| *i != q.answer && ch.contains(&c.answer_contains))
                    .count();
                if others > 0 {
                    problems.push(format!(
                        "{page}: quiz \"{}\": the computed answer `{}` also appears in another choice",
                        q.q, c.answer_contains
                    ));
                }
            }
            [] => problems.push(format!(
                "{page}: no quiz question contains \"{}\" (was it reworded? update this test)",
                c.question
            )),
            _ => problems.push(format!(
                "{page}: several quiz questions contain \"{}\"",
                c.question
            )),
        }
    }
    // At least a third of the page's questions must be checked calculations.
    if checks.len() * 3 < qs.len() {
        problems.push(format!(
            "{page}: only {} of {} quiz questions are checked calculations; at least a third must be",
            checks.len(),
            qs.len()
        ));
    }
    assert!(problems.is_empty(), "\n  {}\n", problems.join("\n  "));
}

#[test]
fn part1_quiz_answers_are_the_computed_values() {
    let g = discount_cumsum(&[1.0, 0.0, 2.0], 0.5)[0] as f64;
    let logp1 = log_softmax(&[2f64.ln(), 0.0, 0.0])[1];
    let gauss = diag_gaussian_logp(&[1.0, 1.0], &[0.0, 0.0], &[0.0, 0.0]);
    let (va, _, q_stay, q_go) = two_state_world(0.5);
    assert!(
        (q_stay - q_go).abs() < 1e-9,
        "the gamma = 0.5 quiz relies on a tie"
    );
    let (p, q) = ([0.25, 0.75], [4.0, 8.0]);
    let v = p[0] * q[0] + p[1] * q[1];
    check_page(
        "rl_intro1_key_concepts.md",
        &[
            Check {
                question: "rewards $(1, 0, 2)$",
                answer_contains: format!("${}$", num(g, 3)),
            },
            Check {
                question: "logits $(\\log 2, 0, 0)$",
                answer_contains: num(logp1, 3),
            },
            Check {
                question: "log-likelihood of the action $(1, 1)$",
                answer_contains: format!("${}$", num(gauss, 3)),
            },
            Check {
                question: "which action is optimal in $A$ if $\\gamma = 0.5$",
                answer_contains: format!("Both: each is worth ${}$", num(va, 3)),
            },
            Check {
                question: "What is $A^{\\pi}(s, 0)$",
                answer_contains: format!("${}$", num(q[0] - v, 3)),
            },
        ],
    );
}

/// One outcome of an action: (probability, next state or `None` for the goal, reward).
type Outcome = (f64, Option<usize>, f64);

/// The slippery corridor of the Foundations page: cells A (0) and B (1), goal G to the right of
/// B. Actions 0 = left, 1 = right; the intended move happens with probability 0.8, the opposite
/// one with 0.2; left from A stays in A; entering G pays 1 and ends the episode.
fn corridor() -> [[[Outcome; 2]; 2]; 2] {
    [
        [
            [(0.8, Some(0), 0.0), (0.2, Some(1), 0.0)],
            [(0.8, Some(1), 0.0), (0.2, Some(0), 0.0)],
        ],
        [
            [(0.8, Some(0), 0.0), (0.2, None, 1.0)],
            [(0.8, None, 1.0), (0.2, Some(0), 0.0)],
        ],
    ]
}

/// Q(s, a) of the corridor from a value table: one Bellman backup per action.
fn corridor_q(v: [f64; 2], gamma: f64) -> [[f64; 2]; 2] {
    let m = corridor();
    let mut q = [[0.0; 2]; 2];
    for s in 0..2 {
        for a in 0..2 {
            q[s][a] = m[s][a]
                .iter()
                .map(|&(p, next, r)| p * (r + next.map_or(0.0, |n| gamma * v[n])))
                .sum();
        }
    }
    q
}

/// Value iteration on the corridor: V_k after `sweeps` sweeps from V_0 = 0.
fn corridor_vi(sweeps: usize, gamma: f64) -> [f64; 2] {
    let mut v = [0.0; 2];
    for _ in 0..sweeps {
        let q = corridor_q(v, gamma);
        v = [q[0][0].max(q[0][1]), q[1][0].max(q[1][1])];
    }
    v
}

/// Exact evaluation of a deterministic policy on the corridor (a 2x2 linear system).
fn corridor_eval(pi: [usize; 2], gamma: f64) -> [f64; 2] {
    let m = corridor();
    let mut a = [[1.0, 0.0], [0.0, 1.0]];
    let mut b = [0.0; 2];
    for s in 0..2 {
        for &(p, next, r) in &m[s][pi[s]] {
            b[s] += p * r;
            if let Some(n) = next {
                a[s][n] -= gamma * p;
            }
        }
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    [
        (b[0] * a[1][1] - a[0][1] * b[1]) / det,
        (a[0][0] * b[1] - a[1][0] * b[0]) / det,
    ]
}

#[test]
fn foundations_quiz_answers_are_the_computed_values() {
    let gamma = 0.9;
    // One optimality backup from V_1 = (0, 0.8).
    let v1 = corridor_vi(1, gamma);
    assert_eq!(num(v1[1], 4), "0.8");
    let q2 = corridor_q(v1, gamma);
    // Policy evaluation of "always left", then the improvement step's Q-values in B.
    let v_left = corridor_eval([0, 0], gamma);
    let q_left = corridor_q(v_left, gamma);
    // Contraction: sweeps for an error bound of 0.1 from an initial bound of 1/(1-gamma).
    let sweeps = ((0.1 * (1.0 - gamma)).ln() / gamma.ln()).ceil();
    // Stopping rule: residual 1e-8 at gamma 0.99.
    let stop_bound: f64 = 0.99 * 1e-8 / (1.0 - 0.99);
    // TD(0) and Q-learning updates.
    let td = 2.0 + 0.1 * (1.0 + 0.9 * 3.0 - 2.0);
    let qs = [0.2f64, 0.6, 0.1, 0.4];
    let max_next = qs.iter().cloned().fold(f64::MIN, f64::max);
    let ql = 0.5 + 0.1 * (0.99 * max_next - 0.5);
    // Epsilon-greedy over four actions; falls on the cliff's edge path (11 exposed moves).
    let greedy = 0.9 + 0.1 / 4.0;
    let fall = 1.0 - (1.0 - 0.1 / 4.0f64).powi(11);
    // The two-state divergence: w multiplied by 1 + alpha (2 gamma - 1) per update.
    let mut w = 1.0f64;
    for _ in 0..10 {
        w += 0.1 * (0.9 * 2.0 * w - w);
    }
    // Double DQN: the online net chooses, the target net scores.
    let (targ, online) = ([2.0f64, 3.0], [2.5f64, 1.5]);
    let choose = if online[0] >= online[1] { 0 } else { 1 };
    let double = 1.0 + 0.99 * targ[choose];
    // E[max] of two independent uniforms on [-1, 1], by numerical integration of x * (1 + x) / 2.
    let n = 200_000;
    let dx = 2.0 / n as f64;
    let e_max: f64 = (0..n)
        .map(|i| {
            let x = -1.0 + (i as f64 + 0.5) * dx;
            x * (1.0 + x) / 2.0 * dx
        })
        .sum();
    assert!((e_max - 1.0 / 3.0).abs() < 1e-6);
    check_page(
        "foundations.md",
        &[
            Check {
                question: "what is $Q_2(A, \\text{right})$",
                answer_contains: format!("${}$", num(q2[0][1], 4)),
            },
            Check {
                question: "does the improvement step compare",
                answer_contains: format!(
                    "$({},\\ {})$",
                    num(q_left[1][1], 4),
                    num(q_left[1][0], 4)
                ),
            },
            Check {
                question: "How many sweeps does the contraction bound need",
                answer_contains: format!("${}$", num(sweeps, 0)),
            },
            Check {
                question: "guaranteed distance of the final table",
                // The page writes the bound as 9.9 x 10^-7; the assert below checks the value.
                answer_contains: "$9.9 \\times 10^{-7}$".to_string(),
            },
            Check {
                question: "what does the TD(0) update set",
                answer_contains: format!("${}$", num(td, 4)),
            },
            Check {
                question: "What is the new $Q(s,a)$",
                answer_contains: format!("${}$", num(ql, 4)),
            },
            Check {
                question: "How often does it take its greedy action",
                answer_contains: format!("${}$", num(greedy, 4)),
            },
            Check {
                question: "fraction of $\\epsilon$-greedy traversals fall",
                answer_contains: format!("About ${}$", num(fall, 2)),
            },
            Check {
                question: "what is $w$ after 10 TD updates",
                answer_contains: format!("About ${}$", num(w, 2)),
            },
            Check {
                question: "What is the double-DQN target",
                answer_contains: format!("${}$", num(double, 4)),
            },
        ],
    );
    assert!((stop_bound - 9.9e-7).abs() < 1e-12, "{stop_bound}");
}

/// The corridor's tables on the Foundations page (value-iteration sweeps, policy evaluation,
/// policy iteration) and its other worked numbers, recomputed.
#[test]
fn foundations_worked_examples_match_computation() {
    let page = read("foundations.md");
    let squash = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let text = squash(&page);
    let mut missing = Vec::new();
    let mut expect = |s: String| {
        if !text.contains(&squash(&s)) {
            missing.push(format!("foundations.md: expected the computed value `{s}`"));
        }
    };
    let gamma = 0.9;
    for k in 1..=3 {
        let q = corridor_q(corridor_vi(k - 1, gamma), gamma);
        let v = corridor_vi(k, gamma);
        expect(format!(
            "| {k} | ${}$ | ${}$ | ${}$ | ${}$ | ${}$ | ${}$ |",
            num(q[0][0], 4),
            num(q[0][1], 4),
            num(q[1][0], 4),
            num(q[1][1], 4),
            num(v[0], 4),
            num(v[1], 4)
        ));
    }
    let v_star = corridor_vi(10_000, gamma);
    let q_star = corridor_q(v_star, gamma);
    expect(format!(
        "| $\\infty$ | ${}$ | ${}$ | ${}$ | ${}$ | ${}$ | ${}$ |",
        num(q_star[0][0], 4),
        num(q_star[0][1], 4),
        num(q_star[1][0], 4),
        num(q_star[1][1], 4),
        num(v_star[0], 4),
        num(v_star[1], 4)
    ));
    // Policy evaluation of "always left" and the two rows of policy iteration.
    let v_left = corridor_eval([0, 0], gamma);
    expect(format!(
        "$V(A) \\approx {}$ and $V(B) \\approx {}$",
        num(v_left[0], 4),
        num(v_left[1], 4)
    ));
    let q_left = corridor_q(v_left, gamma);
    assert!(q_left[0][1] > q_left[0][0] && q_left[1][1] > q_left[1][0]);
    expect(format!(
        "| 1 | (left, left) | ${}$ | ${}$ | (right, right) |",
        num(v_left[0], 4),
        num(v_left[1], 4)
    ));
    let v_right = corridor_eval([1, 1], gamma);
    let q_right = corridor_q(v_right, gamma);
    assert!(q_right[0][1] > q_right[0][0] && q_right[1][1] > q_right[1][0]);
    assert!((v_right[0] - v_star[0]).abs() < 1e-9 && (v_right[1] - v_star[1]).abs() < 1e-9);
    expect(format!(
        "| 2 | (right, right) | ${}$ | ${}$ |",
        num(v_right[0], 4),
        num(v_right[1], 4)
    ));
    // Contraction speed: sweeps for a tenfold cut.
    let tenfold = |g: f64| (0.1f64.ln() / g.ln()).ceil();
    expect(format!(
        "shrinks tenfold every {} sweeps",
        num(tenfold(0.9), 0)
    ));
    expect(format!("a tenfold cut takes {}", num(tenfold(0.99), 0)));
    // Monte Carlo and TD updates, the Q-learning and SARSA updates.
    expect(format!("$2 + 0.1\\,(5 - 2) = {}$", num(2.0 + 0.1 * 3.0, 4)));
    expect(format!(
        "$2 + 0.1\\,(1 + 0.9 \\times 3 - 2) = {}$",
        num(2.0 + 0.1 * (1.0 + 2.7 - 2.0), 4)
    ));
    expect(format!(
        "$0.5 + 0.1\\,(0.594 - 0.5) = {}$",
        num(0.5 + 0.1 * (0.99 * 0.6 - 0.5), 4)
    ));
    expect(format!(
        "its new value ${}$",
        num(0.5 + 0.1 * (0.99 * 0.4 - 0.5), 4)
    ));
    // The deadly-triad factor and the DQN targets.
    expect(format!(
        "multiplies $w$ by ${}$",
        num(1.0 + 0.1 * (2.0 * 0.9 - 1.0), 4)
    ));
    expect(format!(
        "$y = 1 + 0.99 \\times 3.0 = {}$",
        num(1.0 + 0.99 * 3.0, 4)
    ));
    expect(format!(
        "$y = 1 + 0.99 \\times 2.0 = {}$",
        num(1.0 + 0.99 * 2.0, 4)
    ));
    assert!(missing.is_empty(), "\n  {}\n", missing.join("\n  "));
}

#[test]
fn part2_quiz_answers_are_the_computed_values() {
    let target = 1.0 + 0.99 * 2f64.max(5.0);
    // MPC re-plans at every step of the episode.
    let (episode, _window) = (200, 10);
    // A grid runs every combination: 2 discount factors x 3 seeds.
    let runs = ["0.99", "0.5"].len() * ["0", "1", "2"].len();
    check_page(
        "rl_intro2_kinds_of_algorithms.md",
        &[
            Check {
                question: "$Q_{\\theta}(s^{\\prime}, \\cdot) = (2, 5)$",
                answer_contains: format!("${}$", num(target, 3)),
            },
            Check {
                question: "plans 10 steps ahead in a 200-step",
                answer_contains: format!("${episode}$"),
            },
            Check {
                question: "--gamma 0.99 0.5 --seed 0 1 2",
                answer_contains: format!("${runs}$"),
            },
        ],
    );
    // The grid quiz's command must give exactly those values.
    let qs = quizzes("rl_intro2_kinds_of_algorithms.md");
    let grid = qs
        .iter()
        .find(|q| q.q.contains("--seed 0 1 2"))
        .expect("the grid quiz");
    assert!(grid.q.contains("--gamma 0.99 0.5 --seed 0 1 2"));
}

#[test]
fn part3_quiz_answers_are_the_computed_values() {
    let rtg = f64s(&discount_cumsum(&[2.0, 0.0, 1.0], 1.0));
    let drtg = f64s(&discount_cumsum(&[1.0, 1.0, 1.0, 1.0], 0.5));
    // Two episodes of 10 and 30 steps: the loss gradient is -(N/S) g_hat.
    let (n, s) = (2.0, 10.0 + 30.0);
    let factor = s / n;
    // Softmax grad-log-prob of action 0: e_0 - p.
    let p = [0.2, 0.8];
    let grad = [1.0 - p[0], 0.0 - p[1]];
    // GAE: residuals (1, -2), gamma * lambda = 0.5.
    let a0 = discount_cumsum(&[1.0, -2.0], 0.5)[0] as f64;
    check_page(
        "rl_intro3_policy_optimization.md",
        &[
            Check {
                question: "rewards $(2, 0, 1)$",
                answer_contains: vector(&rtg, 3),
            },
            Check {
                question: "rewards $(1, 1, 1, 1)$",
                answer_contains: vector(&drtg, 3),
            },
            Check {
                question: "two episodes, of 10 and 30 steps",
                answer_contains: format!("$-\\hat{{g}}/{}$", num(factor, 3)),
            },
            Check {
                question: "$p = (0.2, 0.8)$",
                answer_contains: vector(&grad, 3),
            },
            Check {
                question: "$\\delta_0 = 1$, $\\delta_1 = -2$",
                answer_contains: format!("${}$", num(a0, 3)),
            },
        ],
    );
}

/// The worked examples in the text, recomputed: each value must appear in the page.
#[test]
fn worked_examples_match_computation() {
    let mut missing = Vec::new();
    // Compare with every run of whitespace as one space, so line wrapping does not matter.
    let squash = |s: &str| s.split_whitespace().collect::<Vec<_>>().join(" ");
    let mut expect = |page: &str, text: String| {
        if !squash(&read(page)).contains(&squash(&text)) {
            missing.push(format!("{page}: expected the computed value `{text}`"));
        }
    };
    let p1 = "rl_intro1_key_concepts.md";
    // Returns of (1, 1, 1) with gamma 0.9, backwards.
    let g = f64s(&discount_cumsum(&[1.0, 1.0, 1.0], 0.9));
    expect(p1, format!("$G_1 = 1 + 0.9 \\times 1 = {}$", num(g[1], 3)));
    expect(
        p1,
        format!("$G_0 = 1 + 0.9 \\times 1.9 = {}$", num(g[0], 3)),
    );
    // Categorical example: logits (2, 1, 0).
    let lp = log_softmax(&[2.0, 1.0, 0.0]);
    expect(p1, format!("$\\log 0.245 \\approx {}$", num(lp[1], 3)));
    // Gaussian example.
    let gl = diag_gaussian_logp(&[0.5, -1.0], &[0.0, 0.0], &[0.0, 0.5f64.ln()]);
    expect(p1, format!("$\\log \\pi_\\theta(a|s) \\approx {:.3}$", gl));
    // Two-state world with gamma 0.9.
    let (va, vb, q_stay, q_go) = two_state_world(0.9);
    expect(p1, format!("$V^*(B) = 2 / (1 - 0.9) = {}$", num(vb, 3)));
    expect(p1, format!("$V^*(A) = {}$", num(va, 3)));
    expect(p1, format!("= 1 + 16.2 = {}$", num(q_stay, 3)));
    expect(p1, format!("0.9 \\times 20 = {}$", num(q_go, 3)));
    // Advantage example.
    expect(p1, "$A^{\\pi}(s, 0) = -3$".to_string());

    let p3 = "rl_intro3_policy_optimization.md";
    // GAE example: gamma 0.9, lambda 0.8, rewards (1, 1, 1), V = (2, 1.5, 1), then 0.
    let a = gae(&[1.0, 1.0, 1.0], &[2.0, 1.5, 1.0], 0.0, 0.9, 0.8);
    expect(p3, format!("= {}$.", num(a[0], 3)));
    expect(
        p3,
        format!("$\\hat{{A}}_1 = 0.4 + 0.72 \\times 0 = {}$", num(a[1], 3)),
    );
    // Reward-to-go of the CartPole 4-step episode and of discount_cumsum's own test.
    let r = f64s(&discount_cumsum(&[1.0; 4], 1.0));
    expect(
        p3,
        format!(
            "(\\hat{{R}}_0, \\hat{{R}}_1, \\hat{{R}}_2, \\hat{{R}}_3) = ({})",
            r.iter().map(|x| num(*x, 0)).collect::<Vec<_>>().join(", ")
        ),
    );
    let r = f64s(&discount_cumsum(&[1.0, 2.0, 3.0], 1.0));
    expect(
        p3,
        format!(
            "give\n$({})$",
            r.iter().map(|x| num(*x, 0)).collect::<Vec<_>>().join(", ")
        ),
    );
    assert!(missing.is_empty(), "\n  {}\n", missing.join("\n  "));
}

/// Part 3 says the gradient of `compute_loss` is -(N/S) g_hat: check it with the real loss.
#[test]
fn loss_gradient_is_n_over_s_times_minus_g_hat() {
    let mut rng = seeded_rng(3);
    let pi = MlpCategoricalActor::new(3, 2, &[8], Activation::Tanh, &mut rng).expect("actor");
    // Two episodes of 3 and 5 steps, with returns 3 and 5: N = 2 trajectories, S = 8 steps.
    let lens = [3usize, 5];
    let (n, s) = (lens.len(), lens.iter().sum::<usize>());
    let obs: Vec<f32> = (0..s * 3)
        .map(|i| ((i * 37 % 11) as f32 - 5.0) / 7.0)
        .collect();
    let act: Vec<f32> = (0..s).map(|i| (i % 2) as f32).collect();
    let weights: Vec<f32> = lens
        .iter()
        .flat_map(|&l| std::iter::repeat_n(l as f32, l))
        .collect();
    let dev = Device::Cpu;
    let obs_t = Tensor::from_slice(&obs, (s, 3), &dev).unwrap();
    let act_t = Tensor::from_slice(&act, s, &dev).unwrap();
    let w_t = Tensor::from_slice(&weights, s, &dev).unwrap();

    let loss = compute_loss(&pi, &obs_t, &act_t, &w_t).expect("loss");
    let grad_loss = pi
        .params()
        .flat_grad(&loss.backward().unwrap())
        .expect("grad");

    // g_hat = (1/N) sum over trajectories of sum_t grad log pi(a_t|s_t) R(tau).
    let logp = pi.distribution(&obs_t).unwrap().log_prob(&act_t).unwrap();
    let g_obj = ((logp * &w_t).unwrap().sum_all().unwrap() / n as f64).unwrap();
    let g_hat = pi
        .params()
        .flat_grad(&g_obj.backward().unwrap())
        .expect("grad");

    let factor = n as f32 / s as f32;
    let mut worst = 0f32;
    for (gl, g) in grad_loss.iter().zip(&g_hat) {
        worst = worst.max((gl + factor * g).abs());
    }
    assert!(
        worst < 1e-5,
        "grad of compute_loss differs from -(N/S) g_hat by {worst}"
    );
    // And it is not -g_hat itself (the factor is 1/4 here), which the lesson must not claim.
    let norm: f32 = g_hat.iter().map(|g| g * g).sum::<f32>().sqrt();
    assert!(norm > 1e-3, "degenerate test batch");
    let off: f32 = grad_loss
        .iter()
        .zip(&g_hat)
        .map(|(gl, g)| (gl + g).powi(2))
        .sum::<f32>()
        .sqrt();
    assert!(off > 0.5 * norm);

    let text = read("rl_intro3_policy_optimization.md");
    assert!(
        text.contains("**proportional to** $-\\hat{g}$, not equal to it"),
        "Part 3 must say the loss gradient is proportional to -g_hat"
    );
    assert!(text.contains("-\\frac{N}{S}\\, \\hat{g}"));
    for wrong in [
        "exactly $-\\hat{g}$",
        "equals $-\\hat{g}$",
        "is $-\\hat{g}$",
    ] {
        assert!(!text.contains(wrong), "Part 3 still says `{wrong}`");
    }
}

/// Every prompt that asks the learner to prove or show something is followed, before the next
/// heading, by a `reveal` block holding the worked solution.
#[test]
fn every_prove_it_prompt_has_a_reveal() {
    const PROMPTS: &[&str] = &[
        "try to prove",
        "can you prove",
        "prove it yourself",
        "prove them yourself",
        "try to show",
        "can you show",
        "can you see why",
        "can you think",
        "exercise for the reader",
    ];
    let mut problems = Vec::new();
    for page in PAGES {
        let text = read(page);
        let mut in_fence = false;
        let mut pending: Option<(usize, String)> = None;
        for (i, line) in text.lines().enumerate() {
            let t = line.trim_start();
            if t.starts_with("```") {
                if !in_fence && t.starts_with("```reveal") {
                    pending = None;
                }
                in_fence = !in_fence;
                continue;
            }
            if in_fence {
                continue;
            }
            if t.starts_with('#') {
                if let Some((l, p)) = pending.take() {
                    problems.push(format!(
                        "{page}:{l}: `{p}` has no reveal block before the next heading"
                    ));
                }
                continue;
            }
            let lower = t.to_lowercase();
            if let Some(p) = PROMPTS.iter().find(|p| lower.contains(*p)) {
                // Quizzes are fenced, so only prose prompts reach here.
                pending.get_or_insert((i + 1, p.to_string()));
            }
        }
        if let Some((l, p)) = pending {
            problems.push(format!("{page}:{l}: `{p}` has no reveal block after it"));
        }
    }
    assert!(problems.is_empty(), "\n  {}\n", problems.join("\n  "));
}

/// Part 1 opens with three CartPole steps "computed with CartPole's physics": recompute them with
/// the tutor's CartPole from the same start and pushes, and find every row in the page.
#[test]
fn part1_cartpole_table_is_the_real_physics() {
    use spinup::env::native::cartpole::CartPole;
    use spinup::env::native::Dynamics;
    use spinup::env::Action;

    let text = read("rl_intro1_key_concepts.md");
    let mut env = CartPole::new();
    env.set_state(&[0.01, -0.02, 0.03, 0.04])
        .expect("set_state");
    let pushes = [(1usize, "right"), (0, "left"), (0, "left")];
    let row = |s: &[f64]| {
        let parts: Vec<String> = s.iter().map(|v| format!("{v:.3}")).collect();
        format!("$({})$", parts.join(",\\ "))
    };
    let mut problems = Vec::new();
    for (t, (a, name)) in pushes.iter().enumerate() {
        let line = format!("| {t} | {} | {name} | $1$ |", row(&env.state()));
        if !text.contains(&line) {
            problems.push(format!("missing row `{line}`"));
        }
        let (reward, terminated) = env.step(&Action::Discrete(*a)).expect("step");
        assert_eq!(reward, 1.0);
        assert!(!terminated);
    }
    let last = format!("| 3 | {} |", row(&env.state()));
    if !text.contains(&last) {
        problems.push(format!("missing row `{last}`"));
    }
    assert!(
        problems.is_empty(),
        "rl_intro1_key_concepts.md: {}",
        problems.join("; ")
    );
}
