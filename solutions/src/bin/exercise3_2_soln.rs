// Exercise 3.2, worked solution: GAE-lambda advantages and value targets.
//
// With last = V(s_T) on a cut path and 0 after a terminal state, the TD residuals are
// delta_t = r_t + gamma V(s_{t+1}) - V(s_t); the advantages are their discounted sums with
// discount gamma * lambda, and the value targets the discounted sums of the rewards with
// `last` appended. Both sums are one backward pass.

use spinup::grade::ex3_2::{Path, PathEnd};

/// y_t = sum over k >= t of d^(k - t) x_k.
fn discount_cumsum(x: &[f32], d: f32) -> Vec<f32> {
    let mut out = vec![0.0; x.len()];
    let mut acc = 0.0;
    for t in (0..x.len()).rev() {
        acc = x[t] + d * acc;
        out[t] = acc;
    }
    out
}

/// The GAE-lambda advantages and the value targets of one path (not normalised).
pub fn finish_path(path: &Path, gamma: f32, lam: f32) -> (Vec<f32>, Vec<f32>) {
    // Bootstrap only when the path was cut: a terminal state's future is worth 0.
    let last = match path.end {
        PathEnd::Terminated => 0.0,
        PathEnd::TimeLimit | PathEnd::EpochCut => path.v_last,
    };
    let mut vals = path.vals.to_vec();
    vals.push(last);
    let deltas: Vec<f32> = (0..path.rews.len())
        .map(|t| path.rews[t] + gamma * vals[t + 1] - vals[t])
        .collect();
    let adv = discount_cumsum(&deltas, gamma * lam);
    let mut rews = path.rews.to_vec();
    rews.push(last);
    let mut ret = discount_cumsum(&rews, gamma);
    ret.pop();
    (adv, ret)
}

/// The advantages of the whole buffer, shifted to mean 0 and scaled to std 1.
pub fn normalize_advantages(adv: &[f32]) -> Vec<f32> {
    let n = adv.len().max(1) as f32;
    let mean = adv.iter().sum::<f32>() / n;
    let std = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f32>() / n).sqrt();
    adv.iter().map(|a| (a - mean) / (std + 1e-8)).collect()
}

fn main() {
    spinup::grade::ex3_2::serve(finish_path, normalize_advantages)
}
