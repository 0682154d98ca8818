//! Tests of [`super`] (`src/algos/sac.rs`).

use super::*;
use crate::nn::{MlpQFunction, SquashedGaussianActor};
use candle_core::Device;
use std::f64::consts::PI;

/// Spinning Up's columns of SAC's progress.txt, the order the code logs them (`Alpha`, the epoch's mean alpha, only
/// with `alpha = "auto"`).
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
    "AverageLogPi",
    "StdLogPi",
    "MaxLogPi",
    "MinLogPi",
    "LossPi",
    "LossQ",
    "Alpha",
    "Time",
];

fn linear_q(w: [f32; 3]) -> MlpQFunction {
    let q = MlpQFunction::new(1, 1, &[], Activation::Relu, &mut nn::seeded_rng(0)).unwrap();
    q.params.set_flat(&w).unwrap();
    q
}

/// pi: h = relu(o), mu = 0.5 h + 0.1, log_std = -0.5 h, act_limit 2; q_i(o, a) linear.
fn small_ac(pi: [f32; 6], q1: [f32; 3], q2: [f32; 3]) -> SacActorCritic {
    let actor =
        SquashedGaussianActor::new(1, 1, &[1], Activation::Relu, 2.0, &mut nn::seeded_rng(0))
            .unwrap();
    actor.params.set_flat(&pi).unwrap();
    SacActorCritic {
        pi: actor,
        q1: linear_q(q1),
        q2: linear_q(q2),
    }
}

const PI_W: [f32; 6] = [1.0, 0.0, 0.5, 0.1, -0.5, 0.0];

/// (a, log pi(a|o)) of the actor above for noise eps, by hand.
fn sample_by_hand(o: f64, eps: f64) -> (f64, f64) {
    let h = o.max(0.0);
    let (mu, log_std) = (0.5 * h + 0.1, -0.5 * h);
    let u = mu + log_std.exp() * eps;
    let logp = -0.5 * eps * eps - log_std - 0.5 * (2.0 * PI).ln() - (1.0 - u.tanh().powi(2)).ln();
    (2.0 * u.tanh(), logp)
}

#[test]
fn q_target_has_the_entropy_term_and_uses_the_current_policy() {
    let ac = small_ac(PI_W, [0.3, -0.2, 0.1], [-0.1, 0.4, 0.0]);
    // The target's policy is never used: give it other weights.
    let ac_targ = small_ac([9.0; 6], [1.0, 1.0, 0.0], [0.5, 2.0, -0.1]);
    let (o, a, r, o2, d) = (
        [0.1f32, -0.4, 0.9],
        [0.5f32, -1.0, 1.5],
        [1.0f32, -2.0, 0.5],
        [1.0f32, 0.0, 2.0],
        [0.0f32, 1.0, 0.0],
    );
    let eps = [0.3f32, -1.2, 0.8];
    let batch = Batch::from_slices(&o, &a, &r, &o2, &d).unwrap();
    let noise = Tensor::from_slice(&eps, (3, 1), &Device::Cpu).unwrap();
    let alpha = 0.2;
    let (loss, info) =
        compute_loss_q(&ac, &ac_targ, &batch, &noise, alpha, &SacConfig::default()).unwrap();
    let mut want = 0.0;
    for i in 0..3 {
        let (a2, logp_a2) = sample_by_hand(o2[i] as f64, eps[i] as f64);
        let x = o2[i] as f64;
        let q_pi_targ = (x + a2).min(0.5 * x + 2.0 * a2 - 0.1);
        let y = r[i] as f64 + 0.99 * (1.0 - d[i] as f64) * (q_pi_targ - alpha * logp_a2);
        let (oi, ai) = (o[i] as f64, a[i] as f64);
        let (q1, q2) = (0.3 * oi - 0.2 * ai + 0.1, -0.1 * oi + 0.4 * ai);
        assert!(
            (info.q1_vals[i] as f64 - q1).abs() < 1e-6
                && (info.q2_vals[i] as f64 - q2).abs() < 1e-6
        );
        want += ((q1 - y).powi(2) + (q2 - y).powi(2)) / 3.0;
    }
    let got = loss.to_scalar::<f32>().unwrap() as f64;
    assert!((got - want).abs() < 1e-4 * want.max(1.0), "{got} vs {want}");
    // Only the Q-functions get gradients.
    let grads = loss.backward().unwrap();
    assert!(ac
        .pi
        .params
        .vars()
        .iter()
        .chain(ac_targ.params().vars())
        .all(|v| grads.get(v.as_tensor()).is_none()));
    assert!(ac
        .q_params()
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_some()));
}

#[test]
fn policy_loss_by_hand() {
    let ac = small_ac(PI_W, [0.3, -0.2, 0.1], [-0.1, 0.4, 0.0]);
    let o = [0.5f32, 1.5, 0.2];
    let eps = [-0.7f32, 0.4, 1.9];
    let batch = Batch::from_slices(&o, &[0.0; 3], &[0.0; 3], &o, &[0.0; 3]).unwrap();
    let noise = Tensor::from_slice(&eps, (3, 1), &Device::Cpu).unwrap();
    let (loss, info) = compute_loss_pi(&ac, &batch, &noise, 0.2).unwrap();
    let logp = info.logp_pi.to_vec1::<f32>().unwrap();
    let mut want = 0.0;
    for i in 0..3 {
        let (a, lp) = sample_by_hand(o[i] as f64, eps[i] as f64);
        assert!((logp[i] as f64 - lp).abs() < 1e-4, "{} vs {lp}", logp[i]);
        let x = o[i] as f64;
        let q_pi = (0.3 * x - 0.2 * a + 0.1).min(-0.1 * x + 0.4 * a);
        want += (0.2 * lp - q_pi) / 3.0;
    }
    let got = loss.to_scalar::<f32>().unwrap() as f64;
    assert!((got - want).abs() < 1e-5, "{got} vs {want}");
    let grads = loss.backward().unwrap();
    assert!(ac
        .pi
        .params
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_some()));
    // The Q-functions are frozen.
    assert!(ac
        .q_params()
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_none()));
}

#[test]
fn alpha_loss_gradient_pushes_entropy_to_the_target() {
    let mut ps = ParamSet::new();
    let log_alpha = ps.add("log_alpha", vec![0.3], &[1]).unwrap();
    let logp = Tensor::new(&[-1.0f32, 0.5], &Device::Cpu).unwrap();
    let loss = compute_loss_alpha(&log_alpha, &logp, -1.0).unwrap();
    // -mean(0.3 * (logp - 1)) = -0.3 * mean([-2, -0.5])
    assert!((loss.to_scalar::<f32>().unwrap() - 0.375).abs() < 1e-6);
    let g = ps.flat_grad(&loss.backward().unwrap()).unwrap();
    assert!((g[0] - 1.25).abs() < 1e-6, "{g:?}");
}

#[test]
fn alpha_is_a_number_or_auto() {
    let c: SacConfig = serde_json::from_str(r#"{"alpha": "auto"}"#).unwrap();
    assert_eq!(c.alpha, Alpha::Auto);
    let c: SacConfig = serde_json::from_str(r#"{"alpha": 0.05}"#).unwrap();
    assert_eq!(c.alpha, Alpha::Fixed(0.05));
    let c: SacConfig = serde_json::from_str(r#"{"alpha": "0.1"}"#).unwrap();
    assert_eq!(c.alpha, Alpha::Fixed(0.1));
    let err = serde_json::from_str::<SacConfig>(r#"{"alpha": "often"}"#)
        .unwrap_err()
        .to_string();
    assert!(err.contains("auto"), "{err}");
    assert_eq!(
        serde_json::to_value(SacConfig::default()).unwrap()["alpha"],
        0.2
    );
    assert_eq!(serde_json::to_value(Alpha::Auto).unwrap(), "auto");
    assert_eq!("AUTO".parse::<Alpha>().unwrap(), Alpha::Auto);
    assert_eq!("0.2".parse::<Alpha>().unwrap().to_string(), "0.2");
    assert!(crate::algos::registry::get("sac").is_some_and(|a| a.help("alpha").contains("auto")));
    let c = SacConfig::default();
    assert_eq!(
        (c.lr, c.alpha, c.polyak, c.gamma, c.batch_size),
        (1e-3, Alpha::Fixed(0.2), 0.995, 0.99, 100)
    );
    assert_eq!(
        (c.start_steps, c.update_after, c.update_every, c.epochs),
        (10000, 1000, 50, 100)
    );
}

#[test]
fn auto_alpha_runs_and_logs_alpha_before_time() {
    let dir = tempfile::tempdir().unwrap();
    let pendulum =
        || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("Pendulum-v1")?) };
    let cfg = SacConfig {
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![8],
            activation: Activation::Relu,
        },
        alpha: Alpha::Auto,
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
    let run = sac(
        &pendulum,
        &cfg,
        RunOptions::quiet(Some(dir.path()), "s"),
        &crate::algos::Exec::single(),
    )
    .unwrap();
    let text = std::fs::read_to_string(dir.path().join("progress.txt")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split('\t').collect();
    let want: Vec<&str> = COLUMNS.to_vec();
    assert_eq!(header, want);
    let alpha = run.column("Alpha");
    assert!(
        alpha[0] < 1.0 && alpha[1] < alpha[0],
        "alpha moves from 1: {alpha:?}"
    );
    let config: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("config.json")).unwrap())
            .unwrap();
    assert_eq!(config["alpha"], "auto");

    // A fixed alpha has no Alpha column.
    let dir = tempfile::tempdir().unwrap();
    sac(
        &pendulum,
        &SacConfig {
            alpha: Alpha::Fixed(0.2),
            epochs: 1,
            ..cfg
        },
        RunOptions::quiet(Some(dir.path()), "s"),
        &crate::algos::Exec::single(),
    )
    .unwrap();
    let text = std::fs::read_to_string(dir.path().join("progress.txt")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split('\t').collect();
    let want: Vec<&str> = COLUMNS.iter().copied().filter(|c| *c != "Alpha").collect();
    assert_eq!(header, want);
}

#[test]
fn discrete_actions_are_refused() {
    let cartpole =
        || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("CartPole-v1")?) };
    let err = sac(
        &cartpole,
        &SacConfig::default(),
        RunOptions::quiet(None, "s"),
        &crate::algos::Exec::single(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("continuous"), "{err}");
}
