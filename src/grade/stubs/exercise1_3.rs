// Exercise 1.3: the TD3 computation
// =================================
//
// WHAT TO DO
//   All of TD3 is given (the networks, the replay buffer, exploration, the training loop: see
//   `spinup::algos::td3` and `spinup::grade::ex1_3::td3_with_losses`) except its mathematics.
//   Write the two loss functions below:
//     compute_loss_q   target policy smoothing (clipped noise, then clipping the target action
//                      to the action limits), the clipped double-Q backup with the done mask,
//                      and the two mean-squared errors, added together;
//     compute_loss_pi  the policy loss, -mean Q1(s, pi(s)).
//   The noise comes in as `noise ~ N(0, 1)` of shape [batch, act_dim] (drawn by the caller, so
//   the check can fix it): scale it by cfg.target_noise yourself.
//
// WHERE IT IS EXPLAINED
//   The TD3 lesson (lessons/algo_td3.md): "Key equations" and "Pseudocode", step 3 b-e.
//
// HOW TO CHECK IT
//   spinup-tutor check 1.3           stage 1 compares your losses and their gradients with the
//                                    reference on fixed batches; stage 2 trains TD3 with them
//                                    (5 short epochs on Pendulum-v1, a few seconds;
//                                    --env HalfCheetah-v5 runs Spinning Up's setting)
//   spinup-tutor check 1.3 --use-soln   the same with the reference losses, for comparison
//   spinup-tutor hint 1.3
//
// RUST AND CANDLE IN FOUR LINES
//   `net.forward(&x)?` runs a network: `ac_targ.pi.forward(o2)?` gives actions [batch, act_dim],
//   `ac.q1.forward(o, a)?` Q-values [batch]. `(t * 0.5)?` scales, `t.clamp(lo, hi)?` clips,
//   `a.minimum(&b)?` takes elementwise minima, `d.affine(-1.0, 1.0)?` is 1 - d, `(&a + &b)?`,
//   `(&a - &b)?` and `a.mul(&b)?` work elementwise. `t.sqr()?.mean_all()?` is a mean of
//   squares; `t.detach()` cuts the gradient; `t.neg()?` flips the sign.

use candle_core::{Result, Tensor};
use spinup::algos::td3::{Batch, QInfo, Td3ActorCritic, Td3Config};

/// TD3's Q loss, loss_q1 + loss_q2, and the Q values for logging.
pub fn compute_loss_q(
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    noise: &Tensor,
    cfg: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    // Every tensor of the batch: obs and obs2 [batch, obs_dim], act [batch, act_dim],
    // rew and done [batch] (done is 1.0 where s' is terminal).
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);

    let q1 = ac.q1.forward(o, a)?;
    let q2 = ac.q2.forward(o, a)?;

    // YOUR CODE HERE
    //   1. the target action a2: ac_targ.pi at o2, plus the clipped, scaled noise, clipped to
    //      [-act_limit, act_limit] with act_limit = ac_targ.pi.act_limit;
    //   2. the backup y = r + gamma (1 - d) min(Q1_targ(o2, a2), Q2_targ(o2, a2)), detached;
    //   3. loss_q1, loss_q2: mean squared errors of q1 and q2 against y.
    let _ = (ac_targ, r, o2, d, noise, cfg);
    // Placeholders so that the file compiles; replace them.
    let loss_q1 = (q1.sqr()?.mean_all()? * 0.0)?;
    let loss_q2 = (q2.sqr()?.mean_all()? * 0.0)?;

    let loss_q = (loss_q1 + loss_q2)?;
    // Given: the Q values, logged as Q1Vals and Q2Vals.
    let info = QInfo {
        q1_vals: q1.flatten_all()?.to_vec1::<f32>()?,
        q2_vals: q2.flatten_all()?.to_vec1::<f32>()?,
    };
    Ok((loss_q, info))
}

/// TD3's policy loss, -mean Q1(s, pi(s)).
pub fn compute_loss_pi(ac: &Td3ActorCritic, data: &Batch) -> Result<Tensor> {
    let o = &data.obs;
    // YOUR CODE HERE (the placeholder is a zero loss).
    let _ = (ac, o);
    Tensor::new(0f32, o.device())
}

// The check hands your two functions to the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex1_3::serve(compute_loss_q, compute_loss_pi)
}
