//! Tests of [`super`] (`src/algos/td3.rs`).

use super::*;
use candle_core::Device;

/// Spinning Up's columns of TD3's progress.txt, the order the code logs them.
const COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "StdEpRet",
    "MaxEpRet",
    "MinEpRet",
    "AverageTestEpRet",
    "StdTestEpRet",
    "MaxTestEpRet",
    "MinTestEpRet",
    "EpLen",
    "TestEpLen",
    "TotalEnvInteracts",
    "AverageQ1Vals",
    "StdQ1Vals",
    "MaxQ1Vals",
    "MinQ1Vals",
    "AverageQ2Vals",
    "StdQ2Vals",
    "MaxQ2Vals",
    "MinQ2Vals",
    "LossPi",
    "LossQ",
    "Time",
];

fn linear_kwargs() -> AcKwargs {
    AcKwargs {
        hidden_sizes: vec![],
        activation: Activation::Relu,
    }
}

/// An actor-critic on 1-d observations and actions whose networks are linear:
/// pi(o) = 2 tanh(w o + b), q_i(o, a) = wo o + wa a + b.
fn linear_ac(pi: [f32; 2], q1: [f32; 3], q2: [f32; 3]) -> Td3ActorCritic {
    let ac = Td3ActorCritic::new(1, 1, 2.0, &linear_kwargs(), &mut nn::seeded_rng(0)).unwrap();
    ac.params()
        .set_flat(&[&pi[..], &q1[..], &q2[..]].concat())
        .unwrap();
    ac
}

#[test]
fn q_target_smooths_clips_and_takes_the_min() {
    // Targets: pi_targ(o) = 2 tanh(o); q1_targ = o + a; q2_targ = 0.5 o + 2 a - 0.1.
    let ac_targ = linear_ac([1.0, 0.0], [1.0, 1.0, 0.0], [0.5, 2.0, -0.1]);
    // Current Q-functions: q1 = 0.3 o - 0.2 a + 0.1, q2 = -0.1 o + 0.4 a.
    let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1], [-0.1, 0.4, 0.0]);
    let (o, a, r, o2, d) = (
        [0.1f32, -0.4, 0.9],
        [0.5f32, -1.0, 1.5],
        [1.0f32, -2.0, 0.5],
        [3.0f32, 0.5, -0.2],
        [0.0f32, 1.0, 0.0],
    );
    let batch = Batch::from_slices(&o, &a, &r, &o2, &d).unwrap();
    // eps * 0.2: 1.0 (clipped to 0.5), -0.2, 0.
    let noise = Tensor::new(&[[5.0f32], [-1.0], [0.0]], &Device::Cpu).unwrap();
    let cfg = Td3Config::default();
    let (loss, info) = compute_loss_q(&ac, &ac_targ, &batch, &noise, &cfg).unwrap();

    // By hand. Row 0: 2 tanh(3) + 0.5 = 2.49 is clipped to the limit 2; q1_targ = 5 < q2_targ = 5.4.
    // Row 1: terminal, y = r. Row 2: a2 = 2 tanh(-0.2); q2_targ < q1_targ.
    let a2_2 = 2.0 * (-0.2f64).tanh();
    let y = [
        1.0 + 0.99 * 5.0,
        -2.0,
        0.5 + 0.99 * (0.5 * -0.2 + 2.0 * a2_2 - 0.1),
    ];
    assert!(
        (-0.2 + a2_2) > (0.5 * -0.2 + 2.0 * a2_2 - 0.1),
        "row 2 takes q2"
    );
    let mut want = 0.0;
    for i in 0..3 {
        let (oi, ai) = (o[i] as f64, a[i] as f64);
        let q1 = 0.3 * oi - 0.2 * ai + 0.1;
        let q2 = -0.1 * oi + 0.4 * ai;
        assert!((info.q1_vals[i] as f64 - q1).abs() < 1e-6);
        assert!((info.q2_vals[i] as f64 - q2).abs() < 1e-6);
        want += ((q1 - y[i]).powi(2) + (q2 - y[i]).powi(2)) / 3.0;
    }
    let got = loss.to_scalar::<f32>().unwrap() as f64;
    assert!(
        (got - want).abs() < 1e-4 * want.abs().max(1.0),
        "{got} vs {want}"
    );

    // Gradients reach the Q-functions only: never the policy nor the targets.
    let grads = loss.backward().unwrap();
    for v in ac.q1.params.vars().iter().chain(ac.q2.params.vars()) {
        assert!(grads.get(v.as_tensor()).is_some());
    }
    for v in ac_targ.params().vars().iter().chain(ac.pi.params.vars()) {
        assert!(grads.get(v.as_tensor()).is_none());
    }
}

#[test]
fn smoothing_noise_is_scaled_then_clipped() {
    // With q1_targ = q2_targ = a, the target is r + gamma a2, exposing a2.
    let ac_targ = linear_ac([0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 0.0]);
    let ac = linear_ac([0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
    let zeros = [0.0f32; 4];
    let batch = Batch::from_slices(&zeros, &zeros, &zeros, &zeros, &zeros).unwrap();
    // pi_targ = 0; a2 = clip(clip(0.2 eps, -0.5, 0.5), -2, 2).
    let eps = [1.0f32, -1.0, 10.0, -10.0];
    let noise = Tensor::from_slice(&eps, (4, 1), &Device::Cpu).unwrap();
    let cfg = Td3Config {
        gamma: 1.0,
        ..Default::default()
    };
    let (loss, _) = compute_loss_q(&ac, &ac_targ, &batch, &noise, &cfg).unwrap();
    // loss = 2 mean(y^2) with y = a2 = [0.2, -0.2, 0.5, -0.5].
    let want = 2.0 * (0.04 + 0.04 + 0.25 + 0.25) / 4.0;
    assert!((loss.to_scalar::<f32>().unwrap() as f64 - want).abs() < 1e-6);
}

#[test]
fn policy_loss_is_minus_mean_q1() {
    // pi(o) = 2 tanh(0.7 o + 0.1); q1 = 0.3 o - 0.2 a + 0.1 (q2 is not used).
    let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1], [5.0, 5.0, 5.0]);
    let o = [0.1f32, -0.4, 0.9];
    let batch = Batch::from_slices(&o, &[0.0; 3], &[0.0; 3], &o, &[0.0; 3]).unwrap();
    let loss_pi = compute_loss_pi(&ac, &batch).unwrap();
    let grads = loss_pi.backward().unwrap();
    // Only the policy gets gradients: Q1 is frozen, Q2 unused.
    assert!(ac
        .pi
        .params
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_some()));
    assert!(ac
        .q_params()
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_none()));
    let loss = loss_pi.to_scalar::<f32>().unwrap() as f64;
    let want = -o
        .iter()
        .map(|&x| {
            let x = x as f64;
            0.3 * x - 0.2 * 2.0 * (0.7 * x + 0.1).tanh() + 0.1
        })
        .sum::<f64>()
        / 3.0;
    assert!((loss - want).abs() < 1e-6, "{loss} vs {want}");
}

#[test]
fn polyak_update_and_copy() {
    let ac = linear_ac([1.0, 2.0], [3.0, 4.0, 5.0], [6.0, 7.0, 8.0]);
    let targ = linear_ac([0.0; 2], [0.0; 3], [0.0; 3]);
    targ.params().copy_from(ac.params()).unwrap();
    assert_eq!(targ.params().flat().unwrap(), ac.params().flat().unwrap());
    // Copies do not share storage: changing the network leaves the target alone.
    ac.params().set_flat(&[10.0; 8]).unwrap();
    assert_eq!(targ.params().flat().unwrap()[0], 1.0);
    // theta_targ <- 0.995 theta_targ + 0.005 theta
    targ.params().polyak_from(ac.params(), 0.995).unwrap();
    let want: Vec<f32> = (1..=8).map(|x| 0.995 * x as f32 + 0.005 * 10.0).collect();
    for (g, w) in targ.params().flat().unwrap().iter().zip(&want) {
        assert!((g - w).abs() < 1e-5, "{g} vs {w}");
    }
}

#[test]
fn saved_names_are_documented() {
    let ac = Td3ActorCritic::new(
        3,
        1,
        2.0,
        &Td3Config::default().ac_kwargs,
        &mut nn::seeded_rng(0),
    )
    .unwrap();
    let ps = ac.params();
    for prefix in ["pi.", "q1.", "q2."] {
        assert!(
            ps.names().iter().any(|n| n.starts_with(prefix)),
            "{prefix}: {:?}",
            ps.names()
        );
    }
    assert!(ps
        .names()
        .iter()
        .all(|n| n.starts_with("pi.") || n.starts_with("q1.") || n.starts_with("q2.")));
    // q(o, a) takes concat(o, a): 3 + 1 inputs.
    assert_eq!(
        ac.q1.params.numel(),
        4 * 256 + 256 + 256 * 256 + 256 + 256 + 1
    );
    assert_eq!(
        ac.pi.params.numel(),
        3 * 256 + 256 + 256 * 256 + 256 + 256 + 1
    );
}

#[test]
fn defaults_are_spinning_ups_and_configs_are_strict() {
    let c = Td3Config::default();
    assert_eq!(
        (c.steps_per_epoch, c.epochs, c.replay_size, c.batch_size),
        (4000, 100, 1_000_000, 100)
    );
    assert_eq!(
        (
            c.start_steps,
            c.update_after,
            c.update_every,
            c.policy_delay
        ),
        (10000, 1000, 50, 2)
    );
    assert_eq!(
        (c.gamma, c.polyak, c.pi_lr, c.q_lr),
        (0.99, 0.995, 1e-3, 1e-3)
    );
    assert_eq!((c.act_noise, c.target_noise, c.noise_clip), (0.1, 0.2, 0.5));
    assert_eq!(
        (c.num_test_episodes, c.max_ep_len, c.save_freq),
        (10, 1000, 1)
    );
    assert_eq!(c.ac_kwargs.hidden_sizes, vec![256, 256]);
    let c: Td3Config = serde_json::from_str(r#"{"policy_delay": 3}"#).unwrap();
    assert_eq!(c.policy_delay, 3);
    assert!(serde_json::from_str::<Td3Config>(r#"{"policy_dalay": 3}"#).is_err());
    assert!(Td3Config {
        update_every: 0,
        ..Default::default()
    }
    .validate()
    .is_err());
}

#[test]
fn td3_uses_the_loss_functions_of_its_hooks() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static Q_CALLS: AtomicUsize = AtomicUsize::new(0);
    static PI_CALLS: AtomicUsize = AtomicUsize::new(0);
    fn loss_q(
        ac: &Td3ActorCritic,
        targ: &Td3ActorCritic,
        b: &Batch,
        noise: &Tensor,
        cfg: &Td3Config,
    ) -> Result<(Tensor, QInfo)> {
        Q_CALLS.fetch_add(1, Ordering::Relaxed);
        compute_loss_q(ac, targ, b, noise, cfg)
    }
    fn loss_pi(ac: &Td3ActorCritic, b: &Batch) -> Result<Tensor> {
        PI_CALLS.fetch_add(1, Ordering::Relaxed);
        compute_loss_pi(ac, b)
    }
    let pendulum =
        || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("Pendulum-v1")?) };
    let cfg = Td3Config {
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![8],
            activation: Activation::Relu,
        },
        steps_per_epoch: 100,
        epochs: 1,
        start_steps: 50,
        update_after: 50,
        update_every: 50,
        batch_size: 8,
        num_test_episodes: 1,
        max_ep_len: 20,
        ..Default::default()
    };
    let hooks = Td3Hooks {
        loss_q: Some(loss_q),
        loss_pi: Some(loss_pi),
    };
    td3(
        &pendulum,
        &cfg,
        RunOptions::quiet(None, "t"),
        &crate::algos::Exec::single(),
        &hooks,
    )
    .unwrap();
    // Updates at t = 50 only: 50 Q steps, 25 policy steps (policy_delay 2).
    assert_eq!(
        (
            Q_CALLS.load(Ordering::Relaxed),
            PI_CALLS.load(Ordering::Relaxed)
        ),
        (50, 25)
    );
}

#[test]
fn discrete_actions_are_refused() {
    let cartpole =
        || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("CartPole-v1")?) };
    let err = td3(
        &cartpole,
        &Td3Config::default(),
        RunOptions::quiet(None, "t"),
        &crate::algos::Exec::single(),
        &Default::default(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        err.contains("continuous") && err.contains("Discrete(2)"),
        "{err}"
    );
}

#[test]
fn progress_columns_are_in_spinning_ups_order() {
    let dir = tempfile::tempdir().unwrap();
    let pendulum =
        || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("Pendulum-v1")?) };
    let cfg = Td3Config {
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![8],
            activation: Activation::Relu,
        },
        steps_per_epoch: 100,
        epochs: 2,
        start_steps: 50,
        update_after: 50,
        update_every: 25,
        batch_size: 8,
        num_test_episodes: 1,
        max_ep_len: 30,
        ..Default::default()
    };
    let run = td3(
        &pendulum,
        &cfg,
        RunOptions::quiet(Some(dir.path()), "t"),
        &crate::algos::Exec::single(),
        &Default::default(),
    )
    .unwrap();
    let text = std::fs::read_to_string(dir.path().join("progress.txt")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split('\t').collect();
    assert_eq!(header, COLUMNS);
    assert_eq!(run.column("Epoch"), vec![1.0, 2.0]);
    assert_eq!(run.column("TotalEnvInteracts"), vec![100.0, 200.0]);
    assert_eq!(run.column("EpLen"), vec![30.0, 30.0]);
    assert_eq!(run.column("TestEpLen"), vec![30.0, 30.0]);
    assert!(run.column("LossQ").iter().all(|x| x.is_finite()));
    assert!(dir.path().join("rs_save/model.safetensors").is_file());
}

/// The seed and first observation of each reset of one environment.
type ResetLog = std::sync::Arc<std::sync::Mutex<Vec<(Option<u64>, Vec<f32>)>>>;

/// Pendulum that records the seed and first observation of every reset into `log`.
struct RecordResets {
    inner: Box<dyn crate::env::Env>,
    log: ResetLog,
}

impl crate::env::Env for RecordResets {
    fn id(&self) -> &str {
        self.inner.id()
    }
    fn observation_space(&self) -> &crate::env::Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &crate::env::Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> crate::env::EnvResult<Vec<f32>> {
        let o = self.inner.reset(seed)?;
        self.log.lock().unwrap().push((seed, o.clone()));
        Ok(o)
    }
    fn step(&mut self, action: &Action) -> crate::env::EnvResult<crate::env::Step> {
        self.inner.step(action)
    }
    fn render_text(&self) -> String {
        self.inner.render_text()
    }
    fn max_episode_steps(&self) -> Option<usize> {
        self.inner.max_episode_steps()
    }
}

/// The resets of the test environment (the second one made) in a short TD3 run.
fn test_env_resets(seed: u64, test_start_seed: Option<u64>) -> Vec<(Option<u64>, Vec<f32>)> {
    use std::sync::{Arc, Mutex};
    let logs: Mutex<Vec<ResetLog>> = Mutex::new(Vec::new());
    let env_fn = || -> anyhow::Result<Box<dyn crate::env::Env>> {
        let log = Arc::new(Mutex::new(Vec::new()));
        logs.lock().unwrap().push(log.clone());
        Ok(Box::new(RecordResets {
            inner: crate::env::make("Pendulum-v1")?,
            log,
        }))
    };
    let cfg = Td3Config {
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![8],
            activation: Activation::Relu,
        },
        seed,
        steps_per_epoch: 60,
        epochs: 2,
        start_steps: 30,
        update_after: 30,
        update_every: 30,
        batch_size: 8,
        num_test_episodes: 3,
        max_ep_len: 5,
        test_start_seed,
        ..Default::default()
    };
    td3(
        &env_fn,
        &cfg,
        RunOptions::quiet(None, "t"),
        &crate::algos::Exec::single(),
        &Default::default(),
    )
    .unwrap();
    let logs = logs.into_inner().unwrap();
    assert_eq!(logs.len(), 2, "td3 makes a training and a test environment");
    let resets = logs[1].lock().unwrap().clone();
    resets
}

#[test]
fn test_start_seed_fixes_the_test_start_states() {
    const B: u64 = 1_000_000;
    let a = test_env_resets(0, Some(B));
    let b = test_env_resets(1, Some(B));
    // Both epochs test from reset(B), reset(B + 1), reset(B + 2), whatever the training seed.
    let seeds: Vec<_> = a.iter().map(|(s, _)| *s).collect();
    let want: Vec<_> = [0, 1, 2, 0, 1, 2].iter().map(|j| Some(B + j)).collect();
    assert_eq!(seeds, want);
    assert_eq!(
        a, b,
        "the same start observations for training seeds 0 and 1"
    );
    assert_eq!(a[..3], a[3..], "the same start states in every epoch");
    assert_ne!(a[0].1, a[1].1, "each test episode has its own start state");

    // Without it: seeded once with seed + 10000, then the env's own stream.
    let c = test_env_resets(0, None);
    let seeds: Vec<_> = c.iter().map(|(s, _)| *s).collect();
    assert_eq!(seeds, [Some(10_000), None, None, None, None, None, None]);
    let d = test_env_resets(1, None);
    assert_ne!(c[1].1, d[1].1, "test starts follow the training seed");
    assert_ne!(c[1].1, c[4].1, "and differ between epochs");
}

#[test]
fn test_start_seed_is_in_the_config() {
    let c: Td3Config = serde_json::from_str(r#"{"test_start_seed": 1000000}"#).unwrap();
    assert_eq!(c.test_start_seed, Some(1_000_000));
    // config.json holds null when it is not set (what benches/fidelity.py compares with None).
    let json = serde_json::to_value(Td3Config::default()).unwrap();
    assert_eq!(json["test_start_seed"], serde_json::Value::Null);
}

#[test]
fn shared_test_loop_seeds_as_dqn_asks() {
    use crate::algos::core::test_agent;
    let log = ResetLog::default();
    let mut env = RecordResets {
        inner: crate::env::make("CartPole-v1").unwrap(),
        log: log.clone(),
    };
    let mut logger = EpochLogger::new(None, "t").unwrap();
    let left = |_: &[f32]| Ok(Action::Discrete(0));
    // DQN's way without test_start_seed: episode 0 from the epoch's seed, then the env's stream.
    test_agent(&mut env, &mut logger, 3, 500, None, Some(10_003), left).unwrap();
    // With it, the first seed is not used.
    test_agent(&mut env, &mut logger, 2, 500, Some(7), Some(10_003), left).unwrap();
    let seeds: Vec<_> = log.lock().unwrap().iter().map(|(s, _)| *s).collect();
    assert_eq!(seeds, [Some(10_003), None, None, Some(7), Some(8)]);
    assert_eq!(logger.stored("TestEpRet").len(), 5);
    assert_eq!(logger.stored("TestEpLen").len(), 5);
}
