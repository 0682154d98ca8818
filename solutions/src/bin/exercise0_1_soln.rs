// Exercise 0.1, worked solution: discounted returns and reward-to-go.
//
// Walking backwards, each value is the current reward plus gamma times the value of the next
// step: y_t = x_t + gamma y_{t+1}, with y_n = 0 past the end. Over a buffer of episodes, the
// running sum starts again from 0 at the last step of every episode.

/// y_t = sum over k >= t of gamma^(k - t) x_k, for every t.
pub fn discount_cumsum(x: &[f32], gamma: f32) -> Vec<f32> {
    let mut out = vec![0.0; x.len()];
    let mut acc = 0.0;
    for t in (0..x.len()).rev() {
        acc = x[t] + gamma * acc;
        out[t] = acc;
    }
    out
}

/// The discounted reward-to-go of every step, each sum stopping at the end of its episode.
pub fn reward_to_go(rews: &[f32], dones: &[bool], gamma: f32) -> Vec<f32> {
    let mut out = Vec::with_capacity(rews.len());
    let mut start = 0;
    for t in 0..rews.len() {
        // An episode ends at a done, and the buffer's last step ends the last one.
        if dones[t] || t + 1 == rews.len() {
            out.extend(discount_cumsum(&rews[start..=t], gamma));
            start = t + 1;
        }
    }
    out
}

fn main() {
    spinup::grade::ex0_1::serve(discount_cumsum, reward_to_go)
}
