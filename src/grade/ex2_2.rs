//! Exercise 2.2: a silent bug in DDPG.
//!
//! `exercise2_2.rs` holds an actor-critic whose Q-function returns shape `[batch, 1]` where DDPG
//! needs `[batch]`. Nothing fails: in DDPG's loss the Bellman backup `r + gamma (1 - d) Q_targ`
//! broadcasts to `[batch, batch]`, and so does `Q - backup`, so the "mean squared Bellman
//! error" becomes the mean over all pairs (i, j) of (Q(s_i, a_i) - y_j)^2, which pulls every Q
//! value towards the batch's average target.
//!
//! `spinup-tutor check 2.2`:
//! 1. runs DDPG with the bugged and with the correct actor-critic, 3 seeds each, and plots both
//!    (cached in the data directory, like 2.1; see [`experiment`]);
//! 2. checks the learner's fixed actor-critic: the critic's output has shape `[batch]`, and
//!    DDPG's Q loss with it equals the mean squared Bellman error of the same networks on fixed
//!    batches, gradients included ([`grade`], run inside the exercise binary);
//! 3. asks the questions of [`QUESTIONS`], the last one Spinning Up's bonus.

use candle_core::{Tensor, D};
use rand::Rng;
use rand_distr::{Distribution as _, StandardNormal};

use super::events::{Outcome, Reporter};
use super::quiz::Question;
use super::report::{self, format_num, shape_str, Request};
use super::runs::{Experiment, RunSpec};
use crate::algos::ddpg::{self, Batch, DdpgActorCritic, DdpgConfig, DdpgModel};
use crate::algos::{AcKwargs, Exec, RunOptions, RunSummary};
use crate::env::Space;
use crate::nn::{self, Activation, Mlp, MlpDetActor, ParamSet, SeededRng};

pub const TITLE: &str = "A silent bug in DDPG";

/// The exercise binary's `main`: grade the learner's actor-critic builder and exit.
pub fn serve<F>(build: F) -> !
where
    F: Fn(&Space, &Space, &AcKwargs, &mut SeededRng) -> candle_core::Result<Box<dyn DdpgModel>>,
{
    report::serve("2.2", |req, r| grade(&build, req, r))
}

// ---------------------------------------------------------------------------------------------
// The bugged actor-critic (the same as the exercise's starting file)
// ---------------------------------------------------------------------------------------------

/// The actor-critic of the starting file, bug included: `q` returns `[batch, 1]`.
pub struct BuggedActorCritic {
    pub pi: MlpDetActor,
    pub q_net: Mlp,
    pub q_params: ParamSet,
}

impl BuggedActorCritic {
    pub fn build(
        obs_space: &Space,
        act_space: &Space,
        kw: &AcKwargs,
        rng: &mut SeededRng,
    ) -> candle_core::Result<Box<dyn DdpgModel>> {
        let obs_dim = nn::obs_dim(obs_space).map_err(candle_core::Error::msg)?;
        let (act_dim, act_limit) =
            nn::box_action(act_space, "ddpg").map_err(candle_core::Error::msg)?;
        let pi = MlpDetActor::new(
            obs_dim,
            act_dim,
            &kw.hidden_sizes,
            kw.activation,
            act_limit,
            rng,
        )?;
        let mut q_params = ParamSet::new();
        let sizes = [&[obs_dim + act_dim][..], &kw.hidden_sizes, &[1]].concat();
        let q_net = Mlp::new(
            &mut q_params,
            "q_net",
            &sizes,
            kw.activation,
            Activation::Identity,
            rng,
        )?;
        Ok(Box::new(BuggedActorCritic {
            pi,
            q_net,
            q_params,
        }))
    }
}

impl DdpgModel for BuggedActorCritic {
    fn pi(&self, obs: &Tensor) -> candle_core::Result<Tensor> {
        self.pi.forward(obs)
    }
    fn q(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor> {
        self.q_net.forward(&Tensor::cat(&[obs, act], D::Minus1)?)
    }
    fn pi_params(&self) -> &ParamSet {
        &self.pi.params
    }
    fn q_params(&self) -> &ParamSet {
        &self.q_params
    }
}

// ---------------------------------------------------------------------------------------------
// The experiment
// ---------------------------------------------------------------------------------------------

/// The experiment's settings: Spinning Up's on HalfCheetah-v5 with MuJoCo, else a native
/// setting on Pendulum-v1 where the difference shows as clearly: the same networks and batches,
/// 6 epochs of 3000 steps (the six runs take about a minute and a half on two cores). Measured
/// (seeds 0, 10, 20): the last epoch's AverageTestEpRet is -137 on average with the correct
/// actor-critic and -812 with the bugged one, which never gets far beyond random actions.
pub struct Setting {
    pub env: String,
    pub cfg: DdpgConfig,
    pub seeds: Vec<u64>,
}

pub fn setting(env_override: Option<&str>, mujoco: bool) -> Setting {
    let mujoco_env = |e: &str| {
        e.contains("Cheetah") || e.contains("Hopper") || e.contains("Walker") || e.contains("Ant")
    };
    let env = env_override.map(str::to_string).unwrap_or_else(|| {
        if mujoco {
            "HalfCheetah-v5".into()
        } else {
            "Pendulum-v1".into()
        }
    });
    let cfg = if mujoco_env(&env) {
        // Spinning Up's exercise: HalfCheetah, hid [300], 10 epochs of 5000 steps.
        DdpgConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![300],
                activation: Activation::Relu,
            },
            steps_per_epoch: 5000,
            epochs: 10,
            max_ep_len: 150,
            batch_size: 64,
            polyak: 0.95,
            start_steps: 5000,
            ..Default::default()
        }
    } else {
        // Native: Pendulum-v1, the same networks and batches, shorter.
        DdpgConfig {
            ac_kwargs: AcKwargs {
                hidden_sizes: vec![300],
                activation: Activation::Relu,
            },
            steps_per_epoch: 3000,
            epochs: 6,
            max_ep_len: 150,
            batch_size: 64,
            polyak: 0.95,
            start_steps: 3000,
            num_test_episodes: 5,
            ..Default::default()
        }
    };
    Setting {
        env,
        cfg,
        seeds: vec![0, 10, 20],
    }
}

pub const GROUPS: [&str; 2] = ["bugged", "correct"];

/// The six runs of the setting, and the settings that key the cache.
pub fn experiment(s: &Setting) -> Experiment {
    let runs = GROUPS
        .iter()
        .flat_map(|g| {
            s.seeds.iter().map(move |&seed| RunSpec {
                group: g.to_string(),
                seed,
            })
        })
        .collect();
    let settings =
        serde_json::json!({ "version": 1, "env": s.env, "ddpg": s.cfg, "seeds": s.seeds });
    Experiment {
        name: "ex2_2".into(),
        settings,
        runs,
    }
}

/// One run of the experiment.
pub fn train(s: &Setting, run: &RunSpec, opts: RunOptions) -> anyhow::Result<RunSummary> {
    let cfg = DdpgConfig {
        seed: run.seed,
        ..s.cfg.clone()
    };
    let name = s.env.clone();
    let env_fn =
        move || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make(&name)?) };
    let hooks = ddpg::DdpgHooks {
        actor_critic: Some(if run.group == "bugged" {
            &BuggedActorCritic::build
        } else {
            &DdpgActorCritic::build
        }),
    };
    ddpg::ddpg(&env_fn, &cfg, opts, &Exec::single(), &hooks)
}

// ---------------------------------------------------------------------------------------------
// Checking the learner's fix
// ---------------------------------------------------------------------------------------------

fn random_batch(
    n: usize,
    obs_dim: usize,
    act_dim: usize,
    rng: &mut SeededRng,
) -> anyhow::Result<Batch> {
    let mut normal =
        |k: usize| -> Vec<f32> { (0..k).map(|_| StandardNormal.sample(&mut *rng)).collect() };
    let obs = normal(n * obs_dim);
    let obs2 = normal(n * obs_dim);
    let rew = normal(n);
    let act: Vec<f32> = (0..n * act_dim)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let done: Vec<f32> = (0..n)
        .map(|_| if rng.random_bool(0.3) { 1.0 } else { 0.0 })
        .collect();
    Batch::from_slices(&obs, &act, &rew, &obs2, &done)
}

/// The mean squared Bellman error of `ac` against `ac_targ` on `data`, every Q value taken as
/// one number per sample whatever the shape the critic returns.
fn reference_loss(
    ac: &dyn DdpgModel,
    ac_targ: &dyn DdpgModel,
    data: &Batch,
    gamma: f64,
) -> candle_core::Result<Tensor> {
    let q = ac.q(&data.obs, &data.act)?.flatten_all()?;
    let q_targ = ac_targ
        .q(&data.obs2, &ac_targ.pi(&data.obs2)?)?
        .flatten_all()?;
    let backup = (&data.rew + (data.done.affine(-1.0, 1.0)? * gamma)?.mul(&q_targ)?)?.detach();
    (q - backup)?.sqr()?.mean_all()
}

fn check_fix<F>(build: &F, obs_dim: usize, act_dim: usize, seed: u64) -> Result<(), String>
where
    F: Fn(&Space, &Space, &AcKwargs, &mut SeededRng) -> candle_core::Result<Box<dyn DdpgModel>>,
{
    let obs_space = Space::uniform_box(f32::NEG_INFINITY, f32::INFINITY, obs_dim);
    let act_space = Space::uniform_box(-2.0, 2.0, act_dim);
    let kw = AcKwargs {
        hidden_sizes: vec![16, 16],
        activation: Activation::Relu,
    };
    let mut rng = nn::seeded_rng(seed.wrapping_add(2202));
    let ac = report::call(|| build(&obs_space, &act_space, &kw, &mut rng))
        .map_err(|m| format!("building the actor-critic (your code) {m}"))?;
    let ac_targ = report::call(|| build(&obs_space, &act_space, &kw, &mut rng))
        .map_err(|m| format!("building the actor-critic (your code) {m}"))?;
    let n = 8;
    let data = random_batch(n, obs_dim, act_dim, &mut rng).map_err(|e| e.to_string())?;
    let a = report::call(|| ac.pi(&data.obs)).map_err(|m| format!("pi {m}"))?;
    if a.dims() != [n, act_dim] {
        return Err(format!(
            "pi returns shape {} for {n} observations, expected [{n}, {act_dim}]",
            shape_str(a.dims())
        ));
    }
    // The critic's shape first, in the exercise's terms: anything but [n] (or the starting
    // file's [n, 1], which the loss check below is about) cannot be one Q value per sample.
    let q = report::call(|| ac.q(&data.obs, &data.act)).map_err(|m| format!("q {m}"))?;
    if q.dims() != [n] && q.dims() != [n, 1] {
        return Err(critic_shape_message(q.dims(), n));
    }
    let cfg = DdpgConfig::default();
    let (loss, _) =
        match report::guard(|| ddpg::compute_loss_q(ac.as_ref(), ac_targ.as_ref(), &data, &cfg)) {
            Ok(Ok(x)) => x,
            Ok(Err(e)) => {
                return Err(format!(
                    "DDPG's Q loss fails with your actor-critic ({}). Your critic returns shape {} for a batch of {n}; DDPG's loss needs one Q value per sample, shape [{n}]",
                    report::first_line(&e.to_string()),
                    shape_str(q.dims())
                ))
            }
            Err(m) => return Err(format!("DDPG's Q loss with your actor-critic {m}")),
        };
    let want = reference_loss(ac.as_ref(), ac_targ.as_ref(), &data, cfg.gamma)
        .map_err(|e| e.to_string())?;
    let (got_v, want_v) = (
        report::values(&loss).map_err(|e| e.to_string())?,
        report::values(&want).map_err(|e| e.to_string())?,
    );
    let (g, w) = (
        got_v.first().copied().unwrap_or(f64::NAN),
        want_v.first().copied().unwrap_or(f64::NAN),
    );
    if !report::close(g, w, 1e-4, 1e-6) {
        return Err(format!(
            "on a fixed batch of {n} transitions, DDPG's Q loss with your actor-critic is {}, but the mean squared Bellman error of these very networks is {}. \
             The loss is computed from what your critic returns: look at what it hands back, and at what DDPG's loss does with it (`spinup-tutor hint 2.2`).",
            format_num(g),
            format_num(w)
        ));
    }
    if q.dims() != [n] {
        return Err(critic_shape_message(q.dims(), n));
    }
    let params = ac.q_params();
    let grads = |t: &Tensor| {
        t.backward()
            .and_then(|g| params.flat_grad(&g))
            .map_err(|e| e.to_string())
    };
    let (gg, gw) = (grads(&loss)?, grads(&want)?);
    let scale = gw.iter().fold(0f32, |m, x| m.max(x.abs())) as f64;
    if gg.len() != gw.len()
        || gg
            .iter()
            .zip(&gw)
            .any(|(a, b)| (*a as f64 - *b as f64).abs() > 1e-5 + 2e-3 * scale)
    {
        return Err("the loss value is right but its gradient with respect to the critic is not: is the critic's output detached?".into());
    }
    Ok(())
}

/// What is wrong with a critic that returns `dims` for a batch of `n`.
fn critic_shape_message(dims: &[usize], n: usize) -> String {
    let what = match dims {
        [] => " (a single number for the whole batch)".to_string(),
        d if d.iter().product::<usize>() == n => format!(" ({n} numbers, but not as a vector)"),
        d if d.first() == Some(&n) => {
            format!(" ({} numbers per sample)", d[1..].iter().product::<usize>())
        }
        _ => String::new(),
    };
    format!(
        "the critic returns shape {}{what} for a batch of {n} observation-action pairs; DDPG needs one Q value per sample, shape [{n}]",
        shape_str(dims)
    )
}

/// Grade the learner's actor-critic builder (the code part of 2.2).
pub fn grade<F>(build: &F, req: &Request, r: &Reporter) -> Outcome
where
    F: Fn(&Space, &Space, &AcKwargs, &mut SeededRng) -> candle_core::Result<Box<dyn DdpgModel>>,
{
    r.section("Your actor-critic in DDPG's loss, on fixed batches");
    for (obs_dim, act_dim) in [(3usize, 1usize), (5, 2)] {
        let name = format!(
            "obs_dim {obs_dim}, act_dim {act_dim}: Q loss equals the mean squared Bellman error"
        );
        if let Err(msg) = check_fix(build, obs_dim, act_dim, req.seed) {
            r.fail(&name, msg.clone());
            return Outcome::fail(msg.lines().next().unwrap_or("").to_string());
        }
        r.pass(
            name,
            "critic output of shape [batch], value and gradients match",
        );
    }
    Outcome::pass("the bug is fixed: DDPG's loss now sees one Q value per sample.")
}

// ---------------------------------------------------------------------------------------------
// The questions
// ---------------------------------------------------------------------------------------------

pub const QUESTIONS: &[Question] = &[
    Question {
        question: "With the bug, the critic returns Q of shape [B, 1] while the backup r + gamma (1 - d) Q_targ is built from tensors of shape [B]. What does DDPG's Q loss then compute?",
        choices: &[
            "The correct loss, only multiplied by the batch size B",
            "The mean over all B x B pairs (i, j) of (Q(s_i, a_i) - y_j)^2, so each Q value is pulled towards the average target of the whole batch",
            "The loss of the first sample of the batch only",
            "Nothing: the program stops with a shape error",
        ],
        answer: 1,
        why: "[B, 1] - [B] broadcasts to [B, B]. Minimising the mean over all pairs drives every Q(s_i, a_i) to the batch's mean target, so the critic cannot tell good actions from bad ones, and the policy, which climbs the critic's gradient, learns little. No error is raised, which is what makes the bug silent.",
        nudge: "Work out the shapes: what does [B, 1] - [B] give with broadcasting, and what does the mean then average over?",
    },
    Question {
        question: "Bonus: which hyperparameter choice would have hidden the effect of the bug completely?",
        choices: &[
            "A smaller Q learning rate (q_lr)",
            "polyak = 0, so the target networks copy the main ones at once",
            "batch_size = 1",
            "gamma = 0, so the target Q drops out of the backup",
        ],
        answer: 2,
        why: "With one sample per batch, [1, 1] - [1] broadcasts to [1, 1]: the single entry is exactly that sample's Bellman error, so the loss is the correct one (if a slow way to train). With gamma = 0 the backup is still r of shape [B], and [B, 1] - [B] still pairs every Q with every reward.",
        nudge: "Look for the setting in which [B, 1] - [B] has exactly as many entries as the correct [B]-shaped difference.",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_correct_actor_critic_passes_and_the_bugged_one_fails_without_panicking() {
        let r = Reporter::silent();
        let req = Request::default();
        assert!(grade(&DdpgActorCritic::build, &req, &r).passed);
        let out = grade(&BuggedActorCritic::build, &req, &r);
        assert!(!out.passed);
        assert!(
            out.message.contains("mean squared Bellman error"),
            "{}",
            out.message
        );
    }

    /// The starting file's critic, reduced to one number for the whole batch.
    struct ScalarCritic(Box<dyn DdpgModel>);

    impl DdpgModel for ScalarCritic {
        fn pi(&self, obs: &Tensor) -> candle_core::Result<Tensor> {
            self.0.pi(obs)
        }
        fn q(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor> {
            self.0.q(obs, act)?.mean_all()
        }
        fn pi_params(&self) -> &ParamSet {
            self.0.pi_params()
        }
        fn q_params(&self) -> &ParamSet {
            self.0.q_params()
        }
    }

    #[test]
    fn a_critic_of_another_shape_is_named_in_the_exercises_terms() {
        let scalar = |o: &Space, a: &Space, kw: &AcKwargs, rng: &mut SeededRng| {
            Ok(
                Box::new(ScalarCritic(BuggedActorCritic::build(o, a, kw, rng)?))
                    as Box<dyn DdpgModel>,
            )
        };
        let out = grade(&scalar, &Request::default(), &Reporter::silent());
        assert!(!out.passed);
        assert!(
            out.message
                .contains("the critic returns shape [] (a single number")
                && out.message.contains("shape [8]")
                && !out.message.contains("shape mismatch"),
            "{}",
            out.message
        );
    }

    #[test]
    fn the_bug_broadcasts_to_batch_by_batch_and_vanishes_at_batch_size_one() {
        let obs_space = Space::uniform_box(f32::NEG_INFINITY, f32::INFINITY, 3);
        let act_space = Space::uniform_box(-2.0, 2.0, 1);
        let kw = AcKwargs {
            hidden_sizes: vec![8],
            activation: Activation::Relu,
        };
        let mut rng = nn::seeded_rng(0);
        let ac = BuggedActorCritic::build(&obs_space, &act_space, &kw, &mut rng).unwrap();
        let targ = BuggedActorCritic::build(&obs_space, &act_space, &kw, &mut rng).unwrap();
        let cfg = DdpgConfig::default();
        for n in [1usize, 6] {
            let data = random_batch(n, 3, 1, &mut rng).unwrap();
            let (bugged, _) =
                ddpg::compute_loss_q(ac.as_ref(), targ.as_ref(), &data, &cfg).unwrap();
            let right = reference_loss(ac.as_ref(), targ.as_ref(), &data, cfg.gamma).unwrap();
            let (b, w) = (
                bugged.to_scalar::<f32>().unwrap(),
                right.to_scalar::<f32>().unwrap(),
            );
            if n == 1 {
                assert!((b - w).abs() < 1e-5, "batch 1: {b} vs {w}");
            } else {
                assert!((b - w).abs() > 1e-3, "batch {n}: the bug should show");
            }
        }
    }

    #[test]
    fn settings_follow_spinning_up_with_mujoco() {
        let s = setting(None, true);
        assert_eq!(s.env, "HalfCheetah-v5");
        assert_eq!(
            (
                s.cfg.epochs,
                s.cfg.steps_per_epoch,
                s.cfg.batch_size,
                s.cfg.max_ep_len
            ),
            (10, 5000, 64, 150)
        );
        assert_eq!(s.cfg.ac_kwargs.hidden_sizes, vec![300]);
        let n = setting(None, false);
        assert_eq!(n.env, "Pendulum-v1");
        assert_eq!(experiment(&n).runs.len(), 6);
    }
}
