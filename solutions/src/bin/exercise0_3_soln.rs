// Exercise 0.3, worked solution: the tabular Q-learning update with epsilon-greedy.
//
// Exploration first: with probability epsilon any action, otherwise one of the actions with
// the largest value, ties drawn at random (on a fresh table every action ties, and always
// taking the first one would make the agent's greedy moves all the same). The update moves
// Q(s, a) a step lr towards the target r + gamma max_b Q(s', b), where a terminal s' has no
// future.

use rand::{Rng, RngCore};
use spinup::grade::ex0_3::Transition;

/// Epsilon-greedy: a uniformly random action with probability epsilon, else a greedy one (ties
/// broken uniformly at random).
pub fn epsilon_greedy(q_row: &[f64], epsilon: f64, rng: &mut dyn RngCore) -> usize {
    if rng.random::<f64>() < epsilon {
        return rng.random_range(0..q_row.len());
    }
    let best = q_row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let ties: Vec<usize> = (0..q_row.len()).filter(|&a| q_row[a] == best).collect();
    ties[rng.random_range(0..ties.len())]
}

/// The Q-learning update of one transition; returns the TD error.
pub fn q_learning_update(q: &mut [Vec<f64>], t: &Transition, lr: f64, gamma: f64) -> f64 {
    let future = if t.done {
        0.0
    } else {
        q[t.s2].iter().copied().fold(f64::NEG_INFINITY, f64::max)
    };
    let td_error = t.r + gamma * future - q[t.s][t.a];
    q[t.s][t.a] += lr * td_error;
    td_error
}

fn main() {
    spinup::grade::ex0_3::serve(epsilon_greedy, q_learning_update)
}
