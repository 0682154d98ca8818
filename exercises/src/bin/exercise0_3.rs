// Exercise 0.3: the tabular Q-learning update with epsilon-greedy exploration
// ===========================================================================
//
// WHAT TO DO
//   Write the two pieces of tabular Q-learning. The Q table is `q[s][a]`, one row per state.
//
//   epsilon_greedy(q_row, epsilon, rng)   the action to take in a state whose row is q_row:
//     with probability epsilon a uniformly random action (any of the q_row.len() actions),
//     otherwise a greedy one, an action with the largest value. When several actions share the
//     largest value, pick one of them uniformly at random. Use the rng you are given.
//
//   q_learning_update(q, t, lr, gamma)   learn from one transition t (fields t.s, t.a, t.r,
//     t.s2, t.a2, t.done):
//
//       target   = t.r + gamma * (1 - done) * max over b of q[t.s2][b]
//       td_error = target - q[t.s][t.a]
//       q[t.s][t.a] += lr * td_error
//
//     and return td_error. t.a2 is the action the agent takes next in s2 (the training loop
//     has already chosen it); t.done is true only when s2 is terminal, not when a time limit
//     cut the episode.
//
//   Example: q[3] = [0, 0.5], q[7] = [1, 2], t = (s 3, a 1, r 1, s2 7, a2 0, done false),
//   lr 0.1, gamma 0.9: target = 1 + 0.9 * 2 = 2.8, td_error = 2.3, q[3][1] becomes 0.73.
//
// WHERE IT IS EXPLAINED
//   Lesson "Foundations" (lessons/foundations.md): Q-learning, and exploration with
//   epsilon-greedy.
//
// HOW TO CHECK IT
//   spinup-tutor check 0.3            (or `--watch` to re-check on every save)
//   spinup-tutor hint 0.3             (one more hint each time)
//   The check compares the update with a reference, counts the actions epsilon_greedy picks,
//   then runs Q-learning with both on FrozenLake-v1 and CliffWalking-v1.
//
// RUST IN FOUR LINES
//   `rng.random::<f64>()` is uniform in [0, 1); `rng.random_range(0..n)` a uniform index.
//   `q_row.iter().copied().fold(f64::NEG_INFINITY, f64::max)` is the largest value.
//   `(0..n).filter(|&a| q_row[a] == best).collect::<Vec<usize>>()` lists the actions with it.
//   `q[t.s][t.a] += x;` changes one entry of the table.

use rand::{Rng, RngCore};
use spinup::grade::ex0_3::Transition;

/// Epsilon-greedy: a uniformly random action with probability epsilon, else a greedy one (ties
/// broken uniformly at random).
pub fn epsilon_greedy(q_row: &[f64], epsilon: f64, rng: &mut dyn RngCore) -> usize {
    // YOUR CODE HERE
    //
    // Replace the placeholder below (action 0, so that the file compiles and the check can
    // tell you what is missing).
    let _ = (q_row, epsilon, rng.random::<f64>());
    0
}

/// The Q-learning update of one transition; returns the TD error.
pub fn q_learning_update(q: &mut [Vec<f64>], t: &Transition, lr: f64, gamma: f64) -> f64 {
    // YOUR CODE HERE
    let _ = (q, t, lr, gamma);
    0.0
}

// The check calls your functions through the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex0_3::serve(epsilon_greedy, q_learning_update)
}
