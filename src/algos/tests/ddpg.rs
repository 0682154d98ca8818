//! Tests of [`super`] (`src/algos/ddpg.rs`).

use super::*;
use candle_core::Device;

/// pi(o) = 2 tanh(w o + b), q(o, a) = wo o + wa a + b on 1-d observations and actions.
fn linear_ac(pi: [f32; 2], q: [f32; 3]) -> DdpgActorCritic {
    let kw = AcKwargs {
        hidden_sizes: vec![],
        activation: Activation::Relu,
    };
    let ac = DdpgActorCritic::new(1, 1, 2.0, &kw, &mut nn::seeded_rng(0)).unwrap();
    ac.params().set_flat(&[&pi[..], &q[..]].concat()).unwrap();
    ac
}

/// The same networks, but Q keeps its trailing axis: shape [batch, 1].
struct UnflattenedQ(DdpgActorCritic);

impl DdpgModel for UnflattenedQ {
    fn pi(&self, obs: &Tensor) -> candle_core::Result<Tensor> {
        self.0.pi.forward(obs)
    }
    fn q(&self, obs: &Tensor, act: &Tensor) -> candle_core::Result<Tensor> {
        self.0.q.q_net.forward(&Tensor::cat(&[obs, act], 1)?)
    }
    fn pi_params(&self) -> &ParamSet {
        &self.0.pi.params
    }
    fn q_params(&self) -> &ParamSet {
        &self.0.q.params
    }
}

const O: [f32; 3] = [0.1, -0.4, 0.9];
const A: [f32; 3] = [0.5, -1.0, 1.5];
const R: [f32; 3] = [1.0, -2.0, 0.5];
const O2: [f32; 3] = [3.0, 0.5, -0.2];
const D: [f32; 3] = [0.0, 1.0, 0.0];

fn q_by_hand(o: f64, a: f64) -> f64 {
    0.3 * o - 0.2 * a + 0.1
}

fn q_targ_by_hand(o2: f64) -> f64 {
    // q_targ(o2, pi_targ(o2)) with pi_targ(o) = 2 tanh(0.5 o), q_targ = o + a - 0.2
    o2 + 2.0 * (0.5 * o2).tanh() - 0.2
}

#[test]
fn q_loss_by_hand() {
    let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1]);
    let ac_targ = linear_ac([0.5, 0.0], [1.0, 1.0, -0.2]);
    let batch = Batch::from_slices(&O, &A, &R, &O2, &D).unwrap();
    let (loss, info) = compute_loss_q(&ac, &ac_targ, &batch, &DdpgConfig::default()).unwrap();
    let mut want = 0.0;
    for i in 0..3 {
        let y = R[i] as f64 + 0.99 * (1.0 - D[i] as f64) * q_targ_by_hand(O2[i] as f64);
        let q = q_by_hand(O[i] as f64, A[i] as f64);
        assert!((info.q_vals[i] as f64 - q).abs() < 1e-6);
        want += (q - y).powi(2) / 3.0;
    }
    let got = loss.to_scalar::<f32>().unwrap() as f64;
    assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
    // The targets get no gradient.
    let grads = loss.backward().unwrap();
    assert!(ac_targ
        .params()
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_none()));
    assert!(ac
        .q
        .params
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_some()));
}

#[test]
fn q_of_shape_batch_by_one_broadcasts_silently_like_pytorch() {
    let ac = UnflattenedQ(linear_ac([0.7, 0.1], [0.3, -0.2, 0.1]));
    let ac_targ = UnflattenedQ(linear_ac([0.5, 0.0], [1.0, 1.0, -0.2]));
    let batch = Batch::from_slices(&O, &A, &R, &O2, &D).unwrap();
    // No error: the [3, 1] Q-values meet the [3] rewards and make a [3, 3] backup.
    let (loss, info) = compute_loss_q(&ac, &ac_targ, &batch, &DdpgConfig::default()).unwrap();
    assert_eq!(info.q_vals.len(), 3);
    let mut want = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            // backup[i][j] = r_j + gamma (1 - d_j) q_targ_i
            let y = R[j] as f64 + 0.99 * (1.0 - D[j] as f64) * q_targ_by_hand(O2[i] as f64);
            want += (q_by_hand(O[i] as f64, A[i] as f64) - y).powi(2) / 9.0;
        }
    }
    let got = loss.to_scalar::<f32>().unwrap() as f64;
    assert!((got - want).abs() < 1e-5 * want.max(1.0), "{got} vs {want}");
    let (right, _) = compute_loss_q(&ac.0, &ac_targ.0, &batch, &DdpgConfig::default()).unwrap();
    assert!((right.to_scalar::<f32>().unwrap() as f64 - got).abs() > 1e-2);
    // The policy loss does not notice.
    let l_bug = compute_loss_pi(&ac, &batch)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    let l_ok = compute_loss_pi(&ac.0, &batch)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    assert!((l_bug - l_ok).abs() < 1e-6);
}

#[test]
fn policy_loss_is_minus_mean_q() {
    let ac = linear_ac([0.7, 0.1], [0.3, -0.2, 0.1]);
    let batch = Batch::from_slices(&O, &A, &R, &O2, &D).unwrap();
    let loss = compute_loss_pi(&ac, &batch).unwrap();
    let want = -O
        .iter()
        .map(|&o| q_by_hand(o as f64, 2.0 * (0.7 * o as f64 + 0.1).tanh()))
        .sum::<f64>()
        / 3.0;
    assert!((loss.to_scalar::<f32>().unwrap() as f64 - want).abs() < 1e-6);
    // Only pi gets gradients: Q is frozen.
    let grads = loss.backward().unwrap();
    assert!(ac
        .pi
        .params
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_some()));
    assert!(ac
        .q
        .params
        .vars()
        .iter()
        .all(|v| grads.get(v.as_tensor()).is_none()));
}

#[test]
fn a_learner_model_runs_and_saves_pi_and_q() {
    let dir = tempfile::tempdir().unwrap();
    let pendulum =
        || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("Pendulum-v1")?) };
    let bugged = |o: &Space,
                  a: &Space,
                  kw: &AcKwargs,
                  rng: &mut nn::SeededRng|
     -> candle_core::Result<Box<dyn DdpgModel>> {
        let od = nn::obs_dim(o).map_err(candle_core::Error::msg)?;
        let (ad, lim) = nn::box_action(a, "t").map_err(candle_core::Error::msg)?;
        Ok(Box::new(UnflattenedQ(DdpgActorCritic::new(
            od, ad, lim, kw, rng,
        )?)))
    };
    let cfg = DdpgConfig {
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
    let hooks = DdpgHooks {
        actor_critic: Some(&bugged),
    };
    let run = ddpg(
        &pendulum,
        &cfg,
        RunOptions::quiet(Some(dir.path()), "t"),
        &crate::algos::Exec::single(),
        &hooks,
    )
    .unwrap();
    assert!(run.column("LossQ")[0].is_finite());
    let header = std::fs::read_to_string(dir.path().join("progress.txt")).unwrap();
    assert_eq!(
        header
            .lines()
            .next()
            .unwrap()
            .split('\t')
            .collect::<Vec<_>>(),
        COLUMNS
    );
    let saved =
        candle_core::safetensors::load(dir.path().join("rs_save/model.safetensors"), &Device::Cpu)
            .unwrap();
    let mut names: Vec<&String> = saved.keys().collect();
    names.sort();
    let want = DdpgActorCritic::new(3, 1, 2.0, &cfg.ac_kwargs, &mut nn::seeded_rng(0))
        .unwrap()
        .params();
    let mut want: Vec<&String> = want.names().iter().collect();
    want.sort();
    assert_eq!(names, want);
    assert!(
        names.iter().any(|n| n.starts_with("pi.")) && names.iter().any(|n| n.starts_with("q."))
    );
    assert!(names
        .iter()
        .all(|n| n.starts_with("pi.") || n.starts_with("q.")));
}

#[test]
fn defaults_are_spinning_ups() {
    let c = DdpgConfig::default();
    assert_eq!(
        (c.steps_per_epoch, c.epochs, c.replay_size, c.batch_size),
        (4000, 100, 1_000_000, 100)
    );
    assert_eq!(
        (c.start_steps, c.update_after, c.update_every),
        (10000, 1000, 50)
    );
    assert_eq!(
        (c.gamma, c.polyak, c.pi_lr, c.q_lr, c.act_noise),
        (0.99, 0.995, 1e-3, 1e-3, 0.1)
    );
    assert_eq!(
        (c.num_test_episodes, c.max_ep_len, c.save_freq),
        (10, 1000, 1)
    );
}
