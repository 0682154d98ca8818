// Exercise 0.2: the Bellman optimality backup
// ===========================================
//
// WHAT TO DO
//   Write one sweep of value iteration: the Bellman optimality backup of every state.
//
//     Q(s, a) = sum over the outcomes of (s, a) of  p * (r + gamma * (1 - terminated) * V(s'))
//     V'(s)   = max over a of Q(s, a)
//     greedy(s) = an action a with Q(s, a) = V'(s)
//
//   The model is the environment's table P (Gymnasium's `env.unwrapped.P`):
//   `model.p[s][a]` lists every possible result of taking action a in state s, each with
//   `.prob` (p), `.next` (s'), `.reward` (r) and `.terminated`. Their probabilities sum to 1.
//   `model.n_states` and `model.n_actions` give the sizes; `v[s]` is the current V(s).
//
//   Return (the new values V', one per state; the greedy action of every state).
//
//   On FrozenLake-v1 with V = 0 and gamma 0.99, only state 14, left of the goal G, gets a value
//   (state 11 above G is a hole): action 2 (right) reaches G with probability 1/3, and so do
//   down and up (the ice slides them right a third of the time), so V'(14) = 1/3.
//
// WHERE IT IS EXPLAINED
//   Lesson "Foundations" (lessons/foundations.md): the Bellman optimality backup and value
//   iteration.
//
// HOW TO CHECK IT
//   spinup-tutor check 0.2            (or `--watch` to re-check on every save)
//   spinup-tutor hint 0.2             (one more hint each time)
//   The check compares one backup with a reference on grid worlds and random MDPs, then runs
//   value iteration with your backup on FrozenLake-v1, FrozenLake8x8-v1 and CliffWalking-v1 and
//   checks that the policy it finds is optimal.
//
// RUST IN FOUR LINES
//   `for s in 0..model.n_states { ... }` loops over the states; `for o in &model.p[s][a]`
//   over the outcomes of (s, a). `let mut q = vec![0.0; model.n_actions];` then `q[a] += ...`.
//   `if o.terminated { 0.0 } else { v[o.next] }` picks a value; `x.max(y)` is the larger.
//   `out.push(x)` appends to a Vec.

use spinup::grade::ex0_2::TabularModel;

/// One Bellman optimality backup of every state: (V'(s) for every s, greedy(s) for every s).
pub fn bellman_backup(model: &TabularModel, v: &[f64], gamma: f64) -> (Vec<f64>, Vec<usize>) {
    // YOUR CODE HERE
    //
    // Replace the placeholder below (zeros, so that the file compiles and the check can tell
    // you what is missing).
    let _ = (v, gamma);
    (vec![0.0; model.n_states], vec![0; model.n_states])
}

// The check calls your function through the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex0_2::serve(bellman_backup)
}
