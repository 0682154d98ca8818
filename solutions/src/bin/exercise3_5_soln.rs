// Exercise 3.5, worked solution: SAC's losses.
//
// The policy samples u from a Gaussian and squashes it, a = act_limit tanh(u). The density of a
// follows by the change of variables: log pi(a) = log N(u) - sum log |d tanh(u) / du|, and
// d tanh(u) / du = 1 - tanh(u)^2. Written as 2 (log 2 - u - softplus(-2 u)) it never takes the
// log of 0. The Q target is "soft": the next action is drawn from the current policy at s' and
// pays an entropy bonus -alpha log pi; the policy maximises min Q plus the same bonus.

use candle_core::{Result, Tensor, D};
use spinup::grade::ex3_5::{SacBatch, SacNets};
use spinup::nn::act::{softplus, tanh};
use spinup::nn::gaussian_log_prob;

/// A reparameterised sample of the tanh-squashed Gaussian and its log-probability:
/// (a [batch, act_dim], logp [batch]).
pub fn squashed_sample(
    mu: &Tensor,
    log_std: &Tensor,
    eps: &Tensor,
    act_limit: f64,
) -> Result<(Tensor, Tensor)> {
    // u = mu + sigma eps keeps u a differentiable function of mu and log_std.
    let u = (mu + eps.mul(&log_std.exp()?)?)?;
    let logp_u = gaussian_log_prob(&u, mu, log_std)?;
    // log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)), per dimension, summed.
    let corr = (u.affine(-1.0, std::f64::consts::LN_2)? - softplus(&(&u * -2.0)?)?)?;
    let logp = (logp_u - (corr * 2.0)?.sum(D::Minus1)?)?;
    let a = (tanh(&u)? * act_limit)?;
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
    // The next action from the current policy at s', and its log-probability.
    let dist = nets.pi.distribution(o2)?;
    let (a2, logp2) = squashed_sample(&dist.mu, &dist.log_std, noise, dist.act_limit)?;
    // Clipped double-Q with the target networks, minus the entropy term.
    let q_targ = nets
        .q1_targ
        .forward(o2, &a2)?
        .minimum(&nets.q2_targ.forward(o2, &a2)?)?;
    let soft_value = (q_targ - (logp2 * alpha)?)?;
    let not_done = d.affine(-1.0, 1.0)?;
    let y = (r + (not_done * gamma)?.mul(&soft_value)?)?.detach();
    let loss_q1 = (&q1 - &y)?.sqr()?.mean_all()?;
    let loss_q2 = (&q2 - &y)?.sqr()?.mean_all()?;
    loss_q1 + loss_q2
}

/// SAC's policy loss, mean(alpha logp - min(Q1, Q2)(s, a~)).
pub fn compute_loss_pi(
    nets: &SacNets,
    data: &SacBatch,
    noise: &Tensor,
    alpha: f64,
) -> Result<Tensor> {
    let o = &data.obs;
    let dist = nets.pi.distribution(o)?;
    let (a, logp) = squashed_sample(&dist.mu, &dist.log_std, noise, dist.act_limit)?;
    // The Q-functions are held constant: only the policy learns from this loss.
    let q = nets
        .q1
        .forward_frozen(o, &a)?
        .minimum(&nets.q2.forward_frozen(o, &a)?)?;
    ((logp * alpha)? - q)?.mean_all()
}

fn main() {
    spinup::grade::ex3_5::serve(squashed_sample, compute_loss_q, compute_loss_pi)
}
