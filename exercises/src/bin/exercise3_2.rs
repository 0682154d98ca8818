// Exercise 3.2: GAE-lambda advantages and value targets
// =====================================================
//
// WHAT TO DO
//   VPG, TRPO and PPO store every step of an epoch in a buffer. When a path ends (the episode
//   terminated, the time limit cut it, or the epoch ran out of steps) the buffer computes, for
//   each of its steps, the GAE-lambda advantage and the value target. Write that step, and the
//   normalisation the buffer applies before the update:
//
//   finish_path(path, gamma, lam) -> (advantages, value_targets), one of each per step:
//
//     last    = 0 if path.end is PathEnd::Terminated (nothing comes after a terminal state),
//               path.v_last otherwise (TimeLimit or EpochCut: the critic's estimate V(s_T) of
//               what the path did not get to see)
//     delta_t = r_t + gamma V(s_{t+1}) - V(s_t)        with V(s_T) = last
//     A_t     = delta_t + (gamma lam) delta_{t+1} + (gamma lam)^2 delta_{t+2} + ...
//     R_t     = r_t + gamma r_{t+1} + ... + gamma^(T-1-t) r_{T-1} + gamma^(T-t) last
//
//     path.rews[t] is r_t, path.vals[t] is V(s_t); path.rews.len() is T. Do not normalise here.
//
//   normalize_advantages(adv) -> (A - mean(A)) / (std(A) + 1e-8), over the whole buffer.
//
// WHERE IT IS EXPLAINED
//   Lesson "Vanilla Policy Gradient (VPG)" (lessons/algo_vpg.md), and "Generalized advantage
//   estimation in brief" in "Part 3: Intro to policy optimization".
//
// HOW TO CHECK IT
//   spinup-tutor check 3.2
//   spinup-tutor hint 3.2
//   The check compares both functions with a reference, then trains PPO on CartPole-v1 with
//   them in its buffer (about half a minute).
//
// RUST IN FOUR LINES
//   `match path.end { PathEnd::Terminated => ..., _ => ... }` chooses by the kind of end.
//   `let mut v = path.vals.to_vec(); v.push(last);` copies the values and appends one.
//   `for t in (0..n).rev() { ... }` walks backwards; `vec![0.0f32; n]` is n zeros.
//   `x.iter().sum::<f32>() / n as f32` is a mean; `y.sqrt()` a square root.

use spinup::grade::ex3_2::{Path, PathEnd};

/// The GAE-lambda advantages and the value targets of one path (not normalised).
pub fn finish_path(path: &Path, gamma: f32, lam: f32) -> (Vec<f32>, Vec<f32>) {
    // YOUR CODE HERE
    //
    // Replace the placeholders below (zeros, so that the file compiles and the check can tell
    // you what is missing).
    let _ = (gamma, lam, PathEnd::Terminated);
    let n = path.rews.len();
    (vec![0.0; n], vec![0.0; n])
}

/// The advantages of the whole buffer, shifted to mean 0 and scaled to std 1.
pub fn normalize_advantages(adv: &[f32]) -> Vec<f32> {
    // YOUR CODE HERE
    vec![0.0; adv.len()]
}

// The check calls your functions through the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex3_2::serve(finish_path, normalize_advantages)
}
