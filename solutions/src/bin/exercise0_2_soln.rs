// Exercise 0.2, worked solution: the Bellman optimality backup.
//
// For every state, the value of each action is the expectation over its outcomes of the
// reward plus the discounted value of where it leads; a terminal outcome has no future, so its
// next value does not count. The new value of the state is the best action's value, and that
// action is the greedy one.

use spinup::grade::ex0_2::TabularModel;

/// One Bellman optimality backup of every state: (V'(s) for every s, greedy(s) for every s).
pub fn bellman_backup(model: &TabularModel, v: &[f64], gamma: f64) -> (Vec<f64>, Vec<usize>) {
    let mut values = Vec::with_capacity(model.n_states);
    let mut greedy = Vec::with_capacity(model.n_states);
    for s in 0..model.n_states {
        let mut best = (f64::NEG_INFINITY, 0);
        for a in 0..model.n_actions {
            let mut q = 0.0;
            for o in &model.p[s][a] {
                let future = if o.terminated { 0.0 } else { v[o.next] };
                q += o.prob * (o.reward + gamma * future);
            }
            if q > best.0 {
                best = (q, a);
            }
        }
        values.push(best.0);
        greedy.push(best.1);
    }
    (values, greedy)
}

fn main() {
    spinup::grade::ex0_2::serve(bellman_backup)
}
