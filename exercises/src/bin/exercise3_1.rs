// Exercise 3.1: the simplest policy gradient's loss
// =================================================
//
// WHAT TO DO
//   Part 3 derives the policy gradient estimate
//
//     g = 1/|D| sum over the collected steps t of  grad log pi(a_t|s_t) * w_t
//
//   and turns it into a "loss" whose gradient is -g, so that an optimiser that minimises it
//   climbs the expected return. Write the two pieces:
//
//   batch_weights(rews, dones, weighting)   the weight w_t of every step of a buffer holding
//     several episodes one after another (dones[t] is true at the last step of each episode):
//       Weighting::EpisodeReturn  R(tau), the sum of ALL the rewards of the step's episode;
//       Weighting::RewardToGo     the sum of the rewards from step t to the end of its episode.
//     Both undiscounted, as in Part 3. One weight per step, in order.
//
//   compute_loss(pi, obs, act, weights)   -mean over the batch of log pi(a_t|s_t) * w_t, a
//     single number. obs is [batch, obs_dim]; act holds the actions that were taken ([batch]
//     for a categorical policy, [batch, act_dim] for a Gaussian one); weights is [batch]. The
//     weights are constants of this loss: they may come out of a computation that carries
//     gradients (a learned baseline, say), and no gradient may flow into them.
//
// WHERE IT IS EXPLAINED
//   Lesson "Part 3: Intro to policy optimization" (lessons/rl_intro3_policy_optimization.md):
//   "Implementing the simplest policy gradient" and "Implementing reward-to-go policy gradient".
//
// HOW TO CHECK IT
//   spinup-tutor check 3.1     compares both functions (values and gradients) with the
//                              reference, then trains a CartPole-v1 policy with them
//   spinup-tutor hint 3.1
//
// RUST AND CANDLE IN FOUR LINES
//   `pi.distribution(obs)?` is the policy's distribution for every row; `.log_prob(act)?` gives
//   log pi(a|s) per row, shape [batch]. `(&a * &b)?` multiplies elementwise, `t.mean_all()?`
//   averages everything into one number, `t.neg()?` flips the sign, `t.detach()` cuts the
//   gradient. For the weights: `for t in (0..n).rev()` walks backwards; `vec![x; n]` repeats x.

use candle_core::{Result, Tensor};
use spinup::grade::ex3_1::Weighting;
use spinup::nn::Actor;

/// The weight of every step: its episode's return, or its reward-to-go.
pub fn batch_weights(rews: &[f32], dones: &[bool], weighting: Weighting) -> Vec<f32> {
    // YOUR CODE HERE
    //
    // Replace the placeholder below (zeros, so that the file compiles and the check can tell
    // you what is missing).
    let _ = (dones, weighting);
    vec![0.0; rews.len()]
}

/// -mean(log pi(a|s) * w): its gradient is minus the policy gradient estimate.
pub fn compute_loss(
    pi: &dyn Actor,
    obs: &Tensor,
    act: &Tensor,
    weights: &Tensor,
) -> Result<Tensor> {
    // YOUR CODE HERE
    //
    // The placeholder is the number 0, which has no gradient at all.
    let _ = (pi, obs, act);
    weights.zeros_like()?.sum_all()?.detach().affine(0.0, 0.0)
}

// The check calls your functions through the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex3_1::serve(batch_weights, compute_loss)
}
