//! Exercise 2.1: value function fitting in TRPO (no code).
//!
//! `spinup-tutor check 2.1` runs TRPO with `train_v_iters` 0 (the value function stays at its
//! random initialisation) and 80 (Spinning Up's default), 3 seeds each, plots both groups, and
//! asks the [`QUESTIONS`]. With MuJoCo the setting is Spinning Up's (Hopper-v5, 250 epochs of
//! 4000 steps, seeds 0 10 20); natively it is Acrobot-v1 for 30 epochs, where the difference
//! is clear within a few minutes. Measured (seeds 0, 10, 20): with the fitted value function
//! every seed reaches about -100 (last 5 epochs: -98 on average), without it the runs lag 10 to
//! 20 epochs behind and one seed never leaves -500 (last 5 epochs: -252 on average).
//! CartPole-v1 is no good here: with its time limit the true value is close to 100 in almost
//! every state, so a fitted value function hardly differs from a constant baseline.

use super::quiz::Question;
use super::runs::{Experiment, RunSpec};
use crate::algos::trpo::{trpo, TrpoConfig};
use crate::algos::{Exec, RunOptions, RunSummary};

pub const TITLE: &str = "Value function fitting in TRPO";

/// The experiment's settings.
pub struct Setting {
    pub env: String,
    pub epochs: usize,
    pub steps_per_epoch: usize,
    pub seeds: Vec<u64>,
    pub v_iters: [usize; 2],
}

/// Spinning Up's setting for Hopper (MuJoCo), else the native one; `--env` picks the
/// environment (Hopper-* gets Spinning Up's 250 epochs, any other 30).
pub fn setting(env_override: Option<&str>, mujoco: bool) -> Setting {
    let env = env_override.map(str::to_string).unwrap_or_else(|| {
        if mujoco {
            "Hopper-v5".into()
        } else {
            "Acrobot-v1".into()
        }
    });
    let epochs = if env.contains("Hopper") { 250 } else { 30 };
    Setting {
        env,
        epochs,
        steps_per_epoch: 4000,
        seeds: vec![0, 10, 20],
        v_iters: [0, 80],
    }
}

pub fn group(v_iters: usize) -> String {
    format!("train_v_iters_{v_iters}")
}

pub fn experiment(s: &Setting) -> Experiment {
    let runs = s
        .v_iters
        .iter()
        .flat_map(|&v| {
            s.seeds.iter().map(move |&seed| RunSpec {
                group: group(v),
                seed,
            })
        })
        .collect();
    let settings = serde_json::json!({
        "version": 1, "env": s.env, "epochs": s.epochs, "steps_per_epoch": s.steps_per_epoch, "seeds": s.seeds, "v_iters": s.v_iters,
    });
    Experiment {
        name: "ex2_1".into(),
        settings,
        runs,
    }
}

/// One run of the experiment.
pub fn train(s: &Setting, run: &RunSpec, opts: RunOptions) -> anyhow::Result<RunSummary> {
    let v_iters = if run.group == group(s.v_iters[0]) {
        s.v_iters[0]
    } else {
        s.v_iters[1]
    };
    let cfg = TrpoConfig {
        seed: run.seed,
        epochs: s.epochs,
        steps_per_epoch: s.steps_per_epoch,
        train_v_iters: v_iters,
        ..Default::default()
    };
    let name = s.env.clone();
    let env_fn =
        move || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make(&name)?) };
    trpo(&env_fn, &cfg, opts, &Exec::single(), &Default::default())
}

pub const QUESTIONS: &[Question] = &[
    Question {
        question: "Look at the plot. How do the two groups of runs compare?",
        choices: &[
            "They are indistinguishable: TRPO's trust region makes the value function irrelevant",
            "train_v_iters 0 learns faster, because no time is spent on the value function",
            "train_v_iters 80 learns faster and ends higher; the runs without value fitting lag behind, and some may hardly learn at all",
            "train_v_iters 0 never learns anything at all",
        ],
        answer: 2,
        why: "With a fitted value function every seed climbs quickly; without it the runs still improve on average (the policy gradient stays unbiased in expectation), but much more slowly and less reliably.",
        nudge: "Compare the two mean curves epoch by epoch, and the width of their shaded bands (the spread over seeds).",
    },
    Question {
        question: "With train_v_iters = 0, what is the value function that TRPO uses for its advantage estimates?",
        choices: &[
            "The network's random initial guess, the same all run long: it never learns anything about the returns",
            "Exactly zero everywhere",
            "The rewards-to-go of the current batch",
            "A value function fitted once at the start of the run",
        ],
        answer: 0,
        why: "The value network is still built and still used in GAE, but no gradient step ever touches it, so V(s) stays an arbitrary function of the state with no relation to the returns.",
        nudge: "train_v_iters is the number of gradient steps on V per epoch. What happens to a network that gets none?",
    },
    Question {
        question: "Why does the poorly fitted value function hurt TRPO?",
        choices: &[
            "It loosens the KL constraint, so the policy steps become too large",
            "GAE's advantage estimates become much noisier (and, with lambda < 1, biased), so each policy gradient estimate points in a worse direction and every trust-region step improves the policy less",
            "The value loss is added to the policy loss and drowns it out",
            "It changes the rewards the environment hands out",
        ],
        answer: 1,
        why: "The advantage A(s, a) = sum of discounted TD residuals r + gamma V(s') - V(s) relies on V. A good V removes most of the return's variance (it acts as a baseline) and makes the lambda-weighted sum accurate; an arbitrary V leaves the noise in and adds bias, so the same 4000 samples give a poorer gradient.",
        nudge: "Where does V enter the policy update? Think of the advantage estimates and of what a baseline is for.",
    },
];

/// What `spinup-tutor solution 2.1` shows.
pub const SOLUTION: &str = "\
Exercise 2.1: what the experiment shows

With train_v_iters = 80 (the default), TRPO fits its value function by 80 gradient steps per
epoch, and the runs improve quickly and reliably (natively, on Acrobot-v1, every seed is near -100
within 20 epochs). With train_v_iters = 0 the value network keeps its random initial weights. The
runs may still learn, since the policy gradient stays correct in expectation, but far more
slowly and less reliably (on Acrobot one of the three seeds never gets off -500 in 30 epochs).

Why: the value function enters the policy update through the advantage estimates. GAE sums the
TD residuals r + gamma V(s') - V(s). With a good V they have a small variance and the sum is
close to the true advantage; with an arbitrary V the estimates carry almost all of the return's
variance and, for lambda < 1, a bias. TRPO then takes its trust-region steps along a noisier
gradient direction, so each step improves the policy less and sometimes makes it worse.

The lesson: the quality of the learned value function is one of the most important factors in
the performance of policy gradient methods, even though nothing fails when it is poor.
";
