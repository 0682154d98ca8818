//! The bars of the tabular algorithms (issue #18), checked against exact computations on the
//! grid worlds' model P rather than only against sampled episodes:
//!
//! - value iteration on the slippery 4x4 lake finds an optimal policy: its exact value (the
//!   linear system (I - gamma P_pi) V = r_pi, solved here) is improved by no action, and its
//!   success rate over 1000 episodes is within 0.02 of the optimum;
//! - policy iteration finds a policy of the same value;
//! - Q-learning gets within 0.05 of the optimum in 200k steps (seeds 0, 1, 2), measured as the
//!   exact success probability of its greedy policy;
//! - on the cliff walk with epsilon = 0.1, SARSA earns more on-line than Q-learning, while
//!   Q-learning's greedy path is the optimal one along the cliff.
//!
//! "The optimum" is the exact probability, from the start state, of reaching the goal within the
//! lake's time limit of 100 steps under the best policy (finite-horizon dynamic programming on P),
//! which is what a success rate over time-limited episodes estimates.

use std::path::Path;

use spinup::algos::policy_iteration::{policy_iteration, PolicyIterationConfig};
use spinup::algos::q_learning::{q_learning, QLearningConfig};
use spinup::algos::sarsa::sarsa;
use spinup::algos::value_iteration::{value_iteration, ValueIterationConfig};
use spinup::algos::{Exec, RunOptions};
use spinup::env::native::grid::TabularModel;
use spinup::env::{self, Action, Env, EnvResult, Space, Step};

fn lake() -> anyhow::Result<Box<dyn Env>> {
    Ok(env::make("FrozenLake-v1")?)
}

fn cliff() -> anyhow::Result<Box<dyn Env>> {
    Ok(env::make("CliffWalking-v1")?)
}

fn model(id: &str) -> TabularModel {
    env::make(id).unwrap().grid_world().unwrap().model().clone()
}

/// The last line of a run's value_map.jsonl.
fn final_map(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("value_map.jsonl")).unwrap();
    serde_json::from_str(text.lines().last().unwrap()).unwrap()
}

fn greedy_of(map: &serde_json::Value) -> Vec<usize> {
    map["greedy"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_u64().unwrap() as usize)
        .collect()
}

/// Solve A x = b by Gaussian elimination with partial pivoting.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap();
        a.swap(col, pivot);
        b.swap(col, pivot);
        assert!(a[col][col].abs() > 1e-12, "singular system");
        for row in col + 1..n {
            let f = a[row][col] / a[col][col];
            let pivot_row = a[col].clone();
            for (x, p) in a[row].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row][k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row][row];
    }
    x
}

/// The exact V^pi of a deterministic policy: (I - gamma P_pi) V = r_pi, where a terminating
/// outcome has no future.
fn exact_value(m: &TabularModel, policy: &[usize], gamma: f64) -> Vec<f64> {
    let n = m.n_states;
    let mut a = vec![vec![0.0; n]; n];
    let mut b = vec![0.0; n];
    for s in 0..n {
        a[s][s] += 1.0;
        for o in &m.p[s][policy[s]] {
            b[s] += o.prob * o.reward;
            if !o.terminated {
                a[s][o.next] -= gamma * o.prob;
            }
        }
    }
    solve(a, b)
}

fn q_of(m: &TabularModel, v: &[f64], s: usize, a: usize, gamma: f64) -> f64 {
    m.p[s][a]
        .iter()
        .map(|o| o.prob * (o.reward + if o.terminated { 0.0 } else { gamma * v[o.next] }))
        .sum()
}

/// The probability of reaching the goal (a terminating step with reward > 0) within `horizon`
/// steps from the start: under `policy`, or under the best (time-dependent) policy with `None`.
fn success_within(m: &TabularModel, policy: Option<&[usize]>, horizon: usize) -> f64 {
    let n = m.n_states;
    let mut p = vec![0.0; n];
    for _ in 0..horizon {
        let step = |s: usize, a: usize, p: &[f64]| -> f64 {
            m.p[s][a]
                .iter()
                .map(|o| {
                    o.prob
                        * if o.terminated {
                            f64::from(u8::from(o.reward > 0.0))
                        } else {
                            p[o.next]
                        }
                })
                .sum()
        };
        p = (0..n)
            .map(|s| match policy {
                Some(pi) => step(s, pi[s], &p),
                None => (0..m.n_actions).map(|a| step(s, a, &p)).fold(0.0, f64::max),
            })
            .collect();
    }
    (0..n).map(|s| m.initial[s] * p[s]).sum()
}

#[test]
fn value_iteration_finds_an_optimal_policy_of_the_slippery_lake() {
    let m = model("FrozenLake-v1");
    let optimum = success_within(&m, None, 100);
    // The well-known figure for the 4x4 slippery lake with its 100-step limit.
    assert!((0.70..0.78).contains(&optimum), "{optimum}");

    let dir = tempfile::tempdir().unwrap();
    let cfg = ValueIterationConfig::default();
    let summary = value_iteration(
        &lake,
        &cfg,
        RunOptions::quiet(Some(dir.path()), "vi"),
        &Exec::default(),
    )
    .unwrap();
    let residuals = summary.column("MaxResidual");
    assert!(*residuals.last().unwrap() < cfg.tol, "{residuals:?}");
    // A gamma-contraction: the residual never grows.
    assert!(residuals.windows(2).all(|w| w[1] <= w[0] + 1e-15));

    let map = final_map(dir.path());
    let pi = greedy_of(&map);
    let v_exact = exact_value(&m, &pi, cfg.gamma);
    let v_vi: Vec<f64> = map["v"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for s in 0..m.n_states {
        assert!(
            (v_vi[s] - v_exact[s]).abs() < 1e-6,
            "V({s}): {} vs exact {}",
            v_vi[s],
            v_exact[s]
        );
        for a in 0..m.n_actions {
            let q = q_of(&m, &v_exact, s, a, cfg.gamma);
            assert!(
                q <= v_exact[s] + 1e-9,
                "action {a} improves state {s}: {q} > {}",
                v_exact[s]
            );
        }
    }
    // The policy is optimal for the time-limited task too, and 1000 played episodes show it.
    let exact_success = success_within(&m, Some(&pi), 100);
    assert!(
        optimum - exact_success < 0.005,
        "{exact_success} vs optimum {optimum}"
    );
    let played = summary.column("SuccessRate");
    let played = *played.last().unwrap();
    eprintln!(
        "value_iteration: optimum {optimum:.4}, exact {exact_success:.4}, played {played:.3}"
    );
    assert!(
        (played - optimum).abs() <= 0.02,
        "played {played}, optimum {optimum}"
    );
    assert_eq!(
        summary
            .column("SuccessRate")
            .iter()
            .filter(|x| x.is_finite())
            .count(),
        1
    );

    // Policy iteration reaches a policy of the same value.
    let dir_pi = tempfile::tempdir().unwrap();
    let pi_summary = policy_iteration(
        &lake,
        &PolicyIterationConfig::default(),
        RunOptions::quiet(Some(dir_pi.path()), "pi"),
        &Exec::default(),
    )
    .unwrap();
    assert_eq!(*pi_summary.column("PolicyChanges").last().unwrap(), 0.0);
    assert!(
        pi_summary.rows.len() < 20,
        "policy iteration takes a handful of iterations"
    );
    let v_pi = exact_value(&m, &greedy_of(&final_map(dir_pi.path())), cfg.gamma);
    for s in 0..m.n_states {
        assert!((v_pi[s] - v_exact[s]).abs() < 1e-6, "state {s}");
    }
}

#[test]
fn q_learning_gets_within_0_05_of_the_optimum_in_200k_steps() {
    let m = model("FrozenLake-v1");
    let optimum = success_within(&m, None, 100);
    let cfg = QLearningConfig::default();
    assert!(cfg.steps_per_epoch * cfg.epochs <= 200_000);
    for seed in [0, 1, 2] {
        let dir = tempfile::tempdir().unwrap();
        let summary = q_learning(
            &lake,
            &QLearningConfig {
                seed,
                ..cfg.clone()
            },
            RunOptions::quiet(Some(dir.path()), "q"),
            &Exec::default(),
        )
        .unwrap();
        assert!(*summary.column("TotalEnvInteracts").last().unwrap() <= 200_000.0);
        let pi = greedy_of(&final_map(dir.path()));
        let exact = success_within(&m, Some(&pi), 100);
        eprintln!("q_learning seed {seed}: exact success {exact:.4}, optimum {optimum:.4}");
        assert!(
            optimum - exact <= 0.05,
            "seed {seed}: {exact} vs optimum {optimum}"
        );
        // Exploration decays as configured.
        let eps = summary.column("Epsilon");
        assert!(eps.windows(2).all(|w| w[1] <= w[0]) && *eps.last().unwrap() == cfg.epsilon_end);
    }
}

/// The return of following `greedy` from the start of the (deterministic) cliff walk, and the
/// cells visited; `None` if it does not reach the goal in 100 steps.
fn cliff_path(greedy: &[usize]) -> Option<(f64, Vec<usize>)> {
    let mut e = env::make("CliffWalking-v1").unwrap();
    let mut s = e.reset(Some(0)).unwrap()[0] as usize;
    let (mut ret, mut cells) = (0.0, vec![s]);
    for _ in 0..100 {
        let st = e.step(&Action::Discrete(greedy[s])).unwrap();
        ret += st.reward;
        s = st.obs[0] as usize;
        cells.push(s);
        if st.terminated {
            return Some((ret, cells));
        }
    }
    None
}

#[test]
fn sarsa_walks_safer_and_earns_more_on_line_than_q_learning_on_the_cliff() {
    let cfg = QLearningConfig {
        epsilon_start: 0.1,
        epsilon_end: 0.1,
        steps_per_epoch: 5000,
        epochs: 20,
        ..Default::default()
    };
    for seed in [0, 1, 2, 3] {
        let cfg = QLearningConfig {
            seed,
            ..cfg.clone()
        };
        let (dq, ds) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let q = q_learning(
            &cliff,
            &cfg,
            RunOptions::quiet(Some(dq.path()), "q"),
            &Exec::default(),
        )
        .unwrap();
        let s = sarsa(
            &cliff,
            &cfg,
            RunOptions::quiet(Some(ds.path()), "s"),
            &Exec::default(),
        )
        .unwrap();
        // On-line (exploring) return over the second half of training.
        let (q_ret, s_ret) = (
            q.last_mean("AverageEpRet", 10),
            s.last_mean("AverageEpRet", 10),
        );
        eprintln!("cliff seed {seed}: on-line SARSA {s_ret:.2}, Q-learning {q_ret:.2}");
        assert!(
            s_ret > q_ret,
            "seed {seed}: SARSA {s_ret} <= Q-learning {q_ret}"
        );

        // Q-learning's greedy path: the optimal 13 steps, along the edge (row 2).
        let (ret, cells) =
            cliff_path(&greedy_of(&final_map(dq.path()))).expect("Q reaches the goal");
        assert_eq!(ret, -13.0, "seed {seed}: {cells:?}");
        assert!(
            cells[1..cells.len() - 1].iter().all(|&c| c / 12 == 2),
            "{cells:?}"
        );
        // SARSA's greedy path keeps off the edge: longer, never falling.
        let (ret, cells) =
            cliff_path(&greedy_of(&final_map(ds.path()))).expect("SARSA reaches the goal");
        eprintln!("cliff seed {seed}: SARSA's greedy path returns {ret}");
        assert!(
            ret < -13.0 && ret > -100.0,
            "seed {seed}: SARSA's path {ret} {cells:?}"
        );
    }
}

#[test]
fn the_saved_table_plays_in_test_policy() {
    let dir = tempfile::tempdir().unwrap();
    value_iteration(
        &cliff,
        &ValueIterationConfig::default(),
        RunOptions::quiet(Some(dir.path()), "vi"),
        &Exec::default(),
    )
    .unwrap();
    let policy = spinup::algos::policy::load_policy(dir.path(), -1).unwrap();
    assert_eq!(policy.info().algo, "value_iteration");
    let mut e = cliff().unwrap();
    let mut out = Vec::new();
    let res =
        spinup::algos::policy::run_policy(e.as_mut(), &policy, 0, 2, true, true, &mut out).unwrap();
    assert_eq!(res, vec![(-13.0, 13), (-13.0, 13)]);
    // Another grid does not fit the table.
    let err = spinup::algos::policy::run_policy(
        lake().unwrap().as_mut(),
        &policy,
        0,
        1,
        false,
        true,
        &mut Vec::new(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("does not fit"), "{err}");
}

/// A Discrete-observation environment without a model (like Gymnasium's Taxi seen from Rust).
struct NoModel(Space, Space);

impl Env for NoModel {
    fn id(&self) -> &str {
        "NoModel-v0"
    }
    fn observation_space(&self) -> &Space {
        &self.0
    }
    fn action_space(&self) -> &Space {
        &self.1
    }
    fn reset(&mut self, _seed: Option<u64>) -> EnvResult<Vec<f32>> {
        Ok(vec![0.0])
    }
    fn step(&mut self, _a: &Action) -> EnvResult<Step> {
        Ok(Step {
            obs: vec![1.0],
            reward: 1.0,
            terminated: true,
            truncated: false,
        })
    }
    fn render_text(&self) -> String {
        String::new()
    }
    fn max_episode_steps(&self) -> Option<usize> {
        Some(10)
    }
}

#[test]
fn planning_without_a_model_and_tables_on_boxes_are_refused() {
    let no_model = || -> anyhow::Result<Box<dyn Env>> {
        Ok(Box::new(NoModel(Space::Discrete(2), Space::Discrete(2))))
    };
    let err = value_iteration(
        &no_model,
        &Default::default(),
        RunOptions::default(),
        &Exec::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("model P") && err.contains("q_learning"),
        "{err}"
    );
    let err = policy_iteration(
        &no_model,
        &Default::default(),
        RunOptions::default(),
        &Exec::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("model P"), "{err}");
    // Q-learning needs no model: it learns on it.
    let cfg = QLearningConfig {
        steps_per_epoch: 50,
        epochs: 1,
        test_episodes: 2,
        ..Default::default()
    };
    let s = q_learning(&no_model, &cfg, RunOptions::default(), &Exec::default()).unwrap();
    assert_eq!(s.column("AverageEpRet"), vec![1.0]);
    // A Box observation is no table index.
    let cartpole = || -> anyhow::Result<Box<dyn Env>> { Ok(env::make("CartPole-v1")?) };
    let err = q_learning(&cartpole, &cfg, RunOptions::default(), &Exec::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("Discrete observations"), "{err}");
    let err = value_iteration(
        &cartpole,
        &Default::default(),
        RunOptions::default(),
        &Exec::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("model P"), "{err}");
}

#[test]
fn plot_draws_the_tabular_runs_from_their_columns() {
    let tmp = tempfile::tempdir().unwrap();
    let (vi, q) = (tmp.path().join("vi/vi_s0"), tmp.path().join("q/q_s0"));
    value_iteration(
        &lake,
        &Default::default(),
        RunOptions::quiet(Some(&vi), "vi"),
        &Exec::default(),
    )
    .unwrap();
    let cfg = QLearningConfig {
        steps_per_epoch: 2000,
        epochs: 3,
        ..Default::default()
    };
    q_learning(
        &lake,
        &cfg,
        RunOptions::quiet(Some(&q), "q"),
        &Exec::default(),
    )
    .unwrap();
    let plot = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_spinup-tutor"))
            .arg("plot")
            .args(args)
            .current_dir(tmp.path())
            .output()
            .unwrap()
    };
    // The planner's default x axis is its sweep counter; Q-learning's its steps.
    for (dir, value, png) in [
        ("vi", "MaxResidual", "vi_MaxResidual.png"),
        ("q", "SuccessRate", "q_SuccessRate.png"),
        ("q", "Epsilon", "q_Epsilon.png"),
    ] {
        let out = plot(&[dir, "-y", value, "-o", png]);
        let text = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{dir} {value}: {text}");
        assert!(tmp.path().join(png).is_file(), "{png}");
    }
    let out = plot(&["vi", "-y", "MeanV", "--term"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("the x axis is Sweep"));
}
