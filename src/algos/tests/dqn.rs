use super::*;

/// A linear Q-network (no hidden layer) Q(s, .) = s W + b with W row-major [obs_dim, n_acts].
fn linear_q(w: &[f32], b: &[f32]) -> DqnQNetwork {
    let kw = AcKwargs {
        hidden_sizes: vec![],
        activation: Activation::Relu,
    };
    let q = DqnQNetwork::new(2, 2, &kw, &mut nn::seeded_rng(0)).unwrap();
    q.params().set_flat(&[w, b].concat()).unwrap();
    q
}

/// Two transitions, both with s' = (1, 2): r = 1 not terminal, and r = 1.5 terminal.
fn batch() -> Batch {
    Batch::from_slices(
        &[0.5, -1.0, 2.0, 0.0],
        &[1.0, 0.0],
        &[1.0, 1.5],
        &[1.0, 2.0, 1.0, 2.0],
        &[0.0, 1.0],
    )
    .unwrap()
}

fn close(got: &[f32], want: &[f32]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 1e-5, "{got:?} vs {want:?}");
    }
}

#[test]
fn the_double_target_differs_from_the_plain_one_where_it_should() {
    // Online: W = I, b = 0, so Q(s', .) = (1, 2) and the online argmax is action 1.
    let q = linear_q(&[1.0, 0.0, 0.0, 1.0], &[0.0, 0.0]);
    // Target: W = [[1, 3], [2, 0]], so Q_targ(s', .) = (1 + 4, 3 + 0) = (5, 3).
    let q_targ = linear_q(&[1.0, 3.0, 2.0, 0.0], &[0.0, 0.0]);
    let data = batch();
    let plain = bellman_target(&q, &q_targ, &data, 0.5, false).unwrap();
    let double = bellman_target(&q, &q_targ, &data, 0.5, true).unwrap();
    // Plain: 1 + 0.5 max(5, 3) = 3.5; double: 1 + 0.5 Q_targ(s', 1) = 1 + 1.5 = 2.5.
    // The terminal transition's target is r = 1.5 either way.
    assert_eq!(plain.to_vec1::<f32>().unwrap(), vec![3.5, 1.5]);
    assert_eq!(double.to_vec1::<f32>().unwrap(), vec![2.5, 1.5]);

    // Where both networks agree on the argmax the two targets are the same.
    let agree = linear_q(&[0.0, 1.0, 1.0, 0.0], &[0.0, 0.0]); // Q(s', .) = (2, 1): argmax 0
    let double = bellman_target(&agree, &q_targ, &data, 0.5, true).unwrap();
    assert_eq!(double.to_vec1::<f32>().unwrap(), vec![3.5, 1.5]);
}

#[test]
fn the_loss_is_by_hand_and_only_the_online_network_gets_gradients() {
    let q = linear_q(&[1.0, 0.0, 0.0, 1.0], &[0.0, 0.0]);
    let q_targ = linear_q(&[1.0, 3.0, 2.0, 0.0], &[0.0, 0.0]);
    let data = batch();
    // Q(s, a): s = (0.5, -1), a = 1 -> -1; s = (2, 0), a = 0 -> 2. Targets 3.5 and 1.5
    // (gamma 0.5). TD errors -4.5 and 0.5.
    let mut cfg = DqnConfig {
        gamma: 0.5,
        loss: DqnLoss::Mse,
        ..Default::default()
    };
    let (loss, q_vals) = compute_loss_q(&q, &q_targ, &data, &cfg).unwrap();
    assert_eq!(q_vals, vec![-1.0, 2.0]);
    close(&[loss.to_scalar::<f32>().unwrap()], &[(20.25 + 0.25) / 2.0]);
    let grads = loss.backward().unwrap();
    assert!(grads.get(q.params().vars()[0].as_tensor()).is_some());
    assert!(
        grads.get(q_targ.params().vars()[0].as_tensor()).is_none(),
        "no gradient may reach the target network"
    );
    // dL/dQ(s,a) = TD error (mean of squares: 2 x / 2); W[i][a] gets s_i times it:
    // row 0 (a = 1): -4.5 * (0.5, -1) on W[.][1]; row 1 (a = 0): 0.5 * (2, 0) on W[.][0];
    // the biases get the errors. Layout: W00, W01, W10, W11, b0, b1.
    let g = q.params().flat_grad(&grads).unwrap();
    close(&g, &[1.0, -2.25, 0.0, 4.5, 0.5, -4.5]);

    // Huber: |-4.5| - 0.5 = 4 and 0.5^2 / 2 = 0.125, mean 2.0625.
    cfg.loss = DqnLoss::Huber;
    let (loss, _) = compute_loss_q(&q, &q_targ, &data, &cfg).unwrap();
    close(&[loss.to_scalar::<f32>().unwrap()], &[2.0625]);
    // Its gradient is the TD error clipped to [-1, 1], over the batch size.
    let g = q.params().flat_grad(&loss.backward().unwrap()).unwrap();
    // (-1 and 0.5, over 2: -0.5 and 0.25.)
    close(&g, &[0.5, -0.25, 0.0, 0.5, 0.25, -0.5]);
}

#[test]
fn epsilon_falls_linearly_then_stays() {
    // 100k steps, epsilon from 1 to 0.05 over the first 50k.
    let cfg = DqnConfig {
        steps_per_epoch: 10000,
        epochs: 10,
        epsilon_start: 1.0,
        epsilon_end: 0.05,
        epsilon_decay_frac: 0.5,
        ..Default::default()
    };
    assert_eq!(cfg.epsilon(0), 1.0);
    assert!((cfg.epsilon(25_000) - 0.525).abs() < 1e-12);
    assert!((cfg.epsilon(50_000) - 0.05).abs() < 1e-12);
    assert!((cfg.epsilon(90_000) - 0.05).abs() < 1e-12);
    let none = DqnConfig {
        epsilon_decay_frac: 0.0,
        ..cfg
    };
    assert_eq!(none.epsilon(0), 0.05);
}

#[test]
fn argmax_takes_the_first_of_ties() {
    assert_eq!(argmax(&[1.0, 3.0, 3.0]), 1);
    assert_eq!(argmax(&[f32::NAN, -1.0]), 1);
    assert_eq!(argmax(&[2.0]), 0);
}

#[test]
fn box_actions_are_refused_with_the_alternatives() {
    let space = Space::Box {
        low: vec![-2.0],
        high: vec![2.0],
        shape: vec![1],
    };
    let e = discrete_actions(&space).unwrap_err().to_string();
    assert!(
        e.contains("ddpg") && e.contains("td3") && e.contains("sac"),
        "{e}"
    );
    let bad = DqnConfig {
        polyak: 1.0,
        update_every: 0,
        ..Default::default()
    };
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("polyak") && e.contains("update_every"), "{e}");
}

/// progress.txt's columns, in the order they are logged (Spinning Up's off-policy layout).
#[test]
fn the_columns_are_logged_in_their_order() {
    let cfg = DqnConfig {
        steps_per_epoch: 200,
        epochs: 1,
        start_steps: 100,
        batch_size: 16,
        num_test_episodes: 1,
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![8],
            activation: Activation::Relu,
        },
        ..Default::default()
    };
    let env = || -> Result<Box<dyn crate::env::Env>> { Ok(crate::env::make("CartPole-v1")?) };
    let run = dqn(
        &env,
        &cfg,
        RunOptions::quiet(None, "dqn-columns"),
        &Exec::default(),
        &Default::default(),
    )
    .unwrap();
    let keys: Vec<&str> = run.rows[0].iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        keys,
        [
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
            "AverageQVals",
            "StdQVals",
            "MaxQVals",
            "MinQVals",
            "LossQ",
            "Epsilon",
            "Time",
        ]
    );
}
