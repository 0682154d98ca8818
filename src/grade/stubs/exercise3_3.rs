// Exercise 3.3: PPO-clip's policy loss
// ====================================
//
// WHAT TO DO
//   Write `ppo_clip_loss` below: the loss PPO minimises for its policy, and the two numbers it
//   logs beside it. For a batch of n samples collected by the old policy:
//
//     logp      log pi(a_i|s_i) under the policy being trained, shape [n] (takes gradients)
//     logp_old  log pi_old(a_i|s_i), stored when the samples were collected, shape [n]
//     adv       the advantage estimates A_i, shape [n]
//
//     r_i  = exp(logp_i - logp_old_i)                      the probability ratio
//     loss = -1/n sum_i min( r_i A_i,  clip(r_i, 1 - eps, 1 + eps) A_i )      eps = clip_ratio
//
//   and, as plain numbers in `PpoInfo`:
//     approx_kl = mean(logp_old - logp)                   (PPO stops early when it grows)
//     clip_frac = the fraction of samples with r_i > 1 + eps or r_i < 1 - eps
//
//   The check hands you a `logp_old` that is still attached to logp's graph (as when the old
//   log-probabilities come out of the same network): treat it as the constant it is.
//
// WHERE IT IS EXPLAINED
//   The PPO lesson (lessons/algo_ppo.md): "Key equations" and "Pseudocode", step 6.
//
// HOW TO CHECK IT
//   spinup-tutor check 3.3            (or `--watch` to re-check on every save)
//   spinup-tutor hint 3.3             (one more hint each time)
//   The check compares your loss with a reference, then trains PPO on CartPole-v1 with it
//   (about half a minute).
//
// RUST AND CANDLE IN FOUR LINES
//   `(&a - &b)?`, `a.mul(&b)?` and `a.minimum(&b)?` work elementwise; `t.exp()?` too.
//   `t.clamp(lo, hi)?` clips every element; `t.mean_all()?` averages to one number (shape []);
//   `t.neg()?` flips the sign; `t.detach()` cuts the gradient. `t.gt(x)?` / `t.lt(x)?` compare
//   with a number (1 where true, as u8: `.to_dtype(DType::F32)?` makes it countable), and
//   `t.to_scalar::<f32>()? as f64` reads a one-number tensor.

#[allow(unused_imports)]
use candle_core::{DType, Result, Tensor};
use spinup::grade::ex3_3::PpoInfo;

/// PPO-clip's policy loss (a scalar tensor), with the approximate KL and the clip fraction.
pub fn ppo_clip_loss(
    logp: &Tensor,
    logp_old: &Tensor,
    adv: &Tensor,
    clip_ratio: f64,
) -> Result<(Tensor, PpoInfo)> {
    // YOUR CODE HERE
    //
    // Replace the placeholders below (a zero loss and zero diagnostics, so that the file
    // compiles and the check can tell you what is missing).
    let _ = (logp_old, adv, clip_ratio);
    let loss = (logp.sum_all()? * 0.0)?;
    let info = PpoInfo {
        approx_kl: 0.0,
        clip_frac: 0.0,
    };
    Ok((loss, info))
}

// The check calls your function through the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex3_3::serve(ppo_clip_loss)
}
