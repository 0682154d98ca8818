// Exercise 0.1: discounted returns and reward-to-go
// =================================================
//
// WHAT TO DO
//   Write the two functions below. They work on plain lists of numbers (no tensors yet).
//
//   discount_cumsum(x, gamma)   the discounted sum of what is still to come, for every step:
//
//       y_t = x_t + gamma x_{t+1} + gamma^2 x_{t+2} + ... + gamma^(n-1-t) x_{n-1}
//
//     e.g. discount_cumsum(&[1.0, 2.0, 3.0], 0.5) == [2.75, 3.5, 3.0]. With gamma = 1 it is the
//     reward-to-go of Part 3; the returns, the value targets and GAE of the algorithms are all
//     built on it.
//
//   reward_to_go(rews, dones, gamma)   the same over a buffer that holds several episodes one
//     after another. dones[t] is true at the LAST step of each episode (the last entry is
//     always true). Each step's sum stops at the end of its own episode:
//
//       rews  [1, 1, 1, 2, 0, 1, 3]   dones [F, F, T, F, F, F, T]   gamma 0.5
//       ->    [1.75, 1.5, 1, 2.625, 1.25, 2.5, 3]
//
//   Both return one value per input, in the same order. An empty input gives an empty result.
//
// WHERE IT IS EXPLAINED
//   Lesson "Part 1: Key concepts in RL" (lessons/rl_intro1_key_concepts.md), "Reward and
//   return"; reward-to-go in "Part 3: Intro to policy optimization".
//
// HOW TO CHECK IT
//   spinup-tutor check 0.1            (or `--watch` to re-check on every save)
//   spinup-tutor hint 0.1             (one more hint each time)
//
// RUST IN FOUR LINES
//   `vec![0.0f32; n]` is n zeros; `x.len()` the length. `for t in (0..n).rev() { ... }` walks
//   from the last index down to 0. `let mut acc = 0.0f32;` then `acc = x[t] + gamma * acc;`
//   updates a running sum. `out[t] = acc;` stores at index t; `out.extend(...)` appends a list.

/// y_t = sum over k >= t of gamma^(k - t) x_k, for every t.
pub fn discount_cumsum(x: &[f32], gamma: f32) -> Vec<f32> {
    // YOUR CODE HERE
    //
    // Replace the placeholder below (zeros, so that the file compiles and the check can tell
    // you what is missing).
    let _ = gamma;
    vec![0.0; x.len()]
}

/// The discounted reward-to-go of every step, each sum stopping at the end of its episode.
pub fn reward_to_go(rews: &[f32], dones: &[bool], gamma: f32) -> Vec<f32> {
    // YOUR CODE HERE (you may call discount_cumsum on each episode)
    let _ = (dones, gamma);
    vec![0.0; rews.len()]
}

// The check calls your functions through the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex0_1::serve(discount_cumsum, reward_to_go)
}
