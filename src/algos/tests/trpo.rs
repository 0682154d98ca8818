//! Tests of [`super`] (`src/algos/trpo.rs`).

use super::*;
use crate::env::Space;
use crate::nn::MlpActorCritic;
use candle_core::Device;

/// On a tiny categorical policy, the finite-difference H v equals F v with the dense Fisher
/// matrix F = mean_s sum_a p(a|s) grad log p(a|s) grad log p(a|s)^T, the Hessian of the mean
/// KL at theta_old.
#[test]
fn hessian_vector_product_matches_dense_fisher() {
    let mut rng = nn::seeded_rng(3);
    let ac = MlpActorCritic::new(
        &Space::uniform_box(-1.0, 1.0, 3),
        &Space::Discrete(3),
        &[4],
        Activation::Tanh,
        &mut rng,
    )
    .unwrap();
    let pi = ac.pi.as_ref();
    let obs_v: Vec<f32> = (0..15)
        .map(|i| ((i * 37 % 11) as f32 - 5.0) / 4.0)
        .collect();
    let obs = Tensor::from_slice(&obs_v, (5, 3), &Device::Cpu).unwrap();
    let old = old_distribution(pi, &obs).unwrap();
    let n = pi.params().numel();

    // Dense Fisher from per-(s, a) score vectors.
    let mut fisher = vec![0f64; n * n];
    let probs = pi.distribution(&obs).unwrap().params().unwrap();
    let DistParams::Categorical { logp_all } = probs else {
        panic!("categorical expected")
    };
    let p = logp_all.exp().unwrap().to_vec2::<f32>().unwrap();
    for (s, p_s) in p.iter().enumerate().take(5) {
        let o = obs.narrow(0, s, 1).unwrap();
        for (a, &p_sa) in p_s.iter().enumerate().take(3) {
            let lp = pi
                .distribution(&o)
                .unwrap()
                .log_prob(&Tensor::new(&[a as f32], &Device::Cpu).unwrap())
                .unwrap();
            let score = pi
                .params()
                .flat_grad(&lp.sum_all().unwrap().backward().unwrap())
                .unwrap();
            for i in 0..n {
                for j in 0..n {
                    fisher[i * n + j] += p_sa as f64 * score[i] as f64 * score[j] as f64 / 5.0;
                }
            }
        }
    }
    let v: Vec<f32> = (0..n).map(|i| ((i * 13 % 7) as f32 - 3.0) / 3.0).collect();
    let hv = hessian_vector_product(pi, &obs, &old, &v, 0.0).unwrap();
    let mut max_err = 0f64;
    let mut max_val = 0f64;
    for i in 0..n {
        let fv: f64 = (0..n).map(|j| fisher[i * n + j] * v[j] as f64).sum();
        max_err = max_err.max((fv - hv[i] as f64).abs());
        max_val = max_val.max(fv.abs());
    }
    assert!(
        max_err < 2e-3 * max_val + 1e-5,
        "max error {max_err}, max |Fv| {max_val}"
    );
}

/// pi_old must stay put while the parameters move: the KL of a Gaussian policy whose
/// log_std alone changes is then positive.
#[test]
fn the_old_distribution_does_not_move_with_the_parameters() {
    let mut rng = nn::seeded_rng(0);
    let ac = MlpActorCritic::new(
        &Space::uniform_box(-1.0, 1.0, 2),
        &Space::uniform_box(-1.0, 1.0, 1),
        &[4],
        Activation::Tanh,
        &mut rng,
    )
    .unwrap();
    let pi = ac.pi.as_ref();
    let obs = Tensor::new(&[[0.1f32, -0.3], [0.5, 0.2]], &Device::Cpu).unwrap();
    let old = old_distribution(pi, &obs).unwrap();
    let mut theta = pi.params().flat().unwrap();
    theta[0] += 0.5; // log_std comes first in the Gaussian actor's parameters
    pi.params().set_flat(&theta).unwrap();
    let kl = compute_kl(pi, &obs, &old)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap();
    // KL between N(0, s^2) and N(0, (s e^0.5)^2) per dimension: 0.5 + (e^-1 - 1) / 2.
    let want = 0.5 + ((-1f32).exp() - 1.0) / 2.0;
    assert!((kl - want).abs() < 1e-5, "{kl} vs {want}");
}

#[test]
fn conjugate_gradient_solves_a_small_system() {
    // A = [[4, 1], [1, 3]], b = [1, 2] -> x = [1/11, 7/11]
    let a = |v: &[f32]| -> Result<Vec<f32>> { Ok(vec![4.0 * v[0] + v[1], v[0] + 3.0 * v[1]]) };
    let x = conjugate_gradient(a, &[1.0, 2.0], 10).unwrap();
    assert!(
        (x[0] - 1.0 / 11.0).abs() < 1e-5 && (x[1] - 7.0 / 11.0).abs() < 1e-5,
        "{x:?}"
    );
}
