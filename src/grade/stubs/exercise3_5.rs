// Exercise 3.5: SAC's losses
// ==========================
//
// WHAT TO DO
//   Write the three functions below: the mathematics of Soft Actor-Critic.
//
//   squashed_sample(mu, log_std, eps, act_limit)       all of shape [batch, act_dim]
//     u = mu + exp(log_std) * eps,   a = act_limit * tanh(u)                   (reparameterised)
//     logp = log N(u; mu, sigma) - sum_i log(1 - tanh(u_i)^2)                  shape [batch]
//     Compute the correction in the numerically stable form
//       log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)),
//     which stays finite where tanh(u) rounds to 1 (the check uses |u| up to 40).
//     (Spinning Up leaves out the constant log(act_limit); so do we.)
//
//   compute_loss_q(nets, data, noise, alpha, gamma)
//     a2, logp2 = squashed_sample at obs2 with the given noise (the CURRENT policy, nets.pi);
//     y = r + gamma (1 - d) (min(Q1_targ, Q2_targ)(obs2, a2) - alpha logp2), detached;
//     loss = mean (Q1(obs, act) - y)^2 + mean (Q2(obs, act) - y)^2
//
//   compute_loss_pi(nets, data, noise, alpha)
//     a, logp = squashed_sample at obs with the given noise;
//     loss = mean(alpha logp - min(Q1, Q2)(obs, a))
//
//   `nets.pi.distribution(&obs)?` gives the policy's `mu` and `log_std` (already clamped) and
//   its `act_limit`; `nets.q1.forward(&obs, &act)?` gives Q-values of shape [batch], and
//   `forward_frozen` the same with Q's parameters held constant (for the policy loss).
//
// WHERE IT IS EXPLAINED
//   The SAC lesson (lessons/algo_sac.md): "Key equations" (entropy-regularised Q target,
//   the squashed Gaussian policy, the policy loss) and "Pseudocode", steps 12 to 14.
//
// HOW TO CHECK IT
//   spinup-tutor check 3.5            squashed_sample on several batches (large u included),
//                                     then both losses and their gradients on fixed networks
//   spinup-tutor hint 3.5
//
// RUST AND CANDLE IN FOUR LINES
//   `(&a + &b)?`, `(&a - &b)?`, `a.mul(&b)?`, `a.minimum(&b)?` work elementwise; `(t * 2.0)?`
//   scales and `t.affine(m, c)?` is m t + c. `t.exp()?`, `t.sqr()?`; `softplus(&t)?` and
//   `tanh(&t)?` are imported below. `t.sum(D::Minus1)?` sums the last axis; `t.mean_all()?`
//   averages to one number. `gaussian_log_prob(&u, &mu, &log_std)?` is exercise 1.1's answer.

#[allow(unused_imports)]
use candle_core::{Result, Tensor, D};
#[allow(unused_imports)]
use spinup::grade::ex3_5::{SacBatch, SacNets};
#[allow(unused_imports)]
use spinup::nn::act::{softplus, tanh};
#[allow(unused_imports)]
use spinup::nn::gaussian_log_prob;

/// A reparameterised sample of the tanh-squashed Gaussian and its log-probability:
/// (a [batch, act_dim], logp [batch]).
pub fn squashed_sample(
    mu: &Tensor,
    log_std: &Tensor,
    eps: &Tensor,
    act_limit: f64,
) -> Result<(Tensor, Tensor)> {
    // YOUR CODE HERE (the placeholders are zeros).
    let _ = (log_std, eps, act_limit);
    let a = mu.zeros_like()?;
    let logp = mu.zeros_like()?.sum(D::Minus1)?;
    Ok((a, logp))
}

/// SAC's Q loss with the entropy-regularised target.
pub fn compute_loss_q(
    nets: &SacNets,
    data: &SacBatch,
    noise: &Tensor,
    alpha: f64,
    gamma: f64,
) -> Result<Tensor> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);
    let q1 = nets.q1.forward(o, a)?;
    let q2 = nets.q2.forward(o, a)?;
    // YOUR CODE HERE (the placeholder is a zero loss).
    let _ = (r, o2, d, noise, alpha, gamma, q2);
    q1.sum_all()? * 0.0
}

/// SAC's policy loss, mean(alpha logp - min(Q1, Q2)(s, a~)).
pub fn compute_loss_pi(
    nets: &SacNets,
    data: &SacBatch,
    noise: &Tensor,
    alpha: f64,
) -> Result<Tensor> {
    let o = &data.obs;
    // YOUR CODE HERE (the placeholder is a zero loss).
    let _ = (nets, noise, alpha);
    Tensor::new(0f32, o.device())
}

// The check hands your three functions to the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex3_5::serve(squashed_sample, compute_loss_q, compute_loss_pi)
}
