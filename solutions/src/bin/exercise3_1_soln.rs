// Exercise 3.1, worked solution: the simplest policy gradient's loss.
//
// The weights: each episode of the buffer on its own, either its total reward for every step
// (R(tau)) or the sums from each step to the episode's end (reward-to-go, walking backwards).
// The loss: log pi(a|s) of the actions taken, times the weights (detached: they are
// constants), averaged over the batch, with a minus sign so that descending it ascends the
// return.

use candle_core::{Result, Tensor};
use spinup::grade::ex3_1::Weighting;
use spinup::nn::Actor;

/// The weight of every step: its episode's return, or its reward-to-go.
pub fn batch_weights(rews: &[f32], dones: &[bool], weighting: Weighting) -> Vec<f32> {
    let mut out = Vec::with_capacity(rews.len());
    let mut start = 0;
    for t in 0..rews.len() {
        if !(dones[t] || t + 1 == rews.len()) {
            continue;
        }
        let episode = &rews[start..=t];
        match weighting {
            Weighting::EpisodeReturn => {
                let ret: f32 = episode.iter().sum();
                out.extend(std::iter::repeat_n(ret, episode.len()));
            }
            Weighting::RewardToGo => {
                let mut rtg = vec![0.0; episode.len()];
                let mut acc = 0.0;
                for i in (0..episode.len()).rev() {
                    acc += episode[i];
                    rtg[i] = acc;
                }
                out.extend(rtg);
            }
        }
        start = t + 1;
    }
    out
}

/// -mean(log pi(a|s) * w): its gradient is minus the policy gradient estimate.
pub fn compute_loss(
    pi: &dyn Actor,
    obs: &Tensor,
    act: &Tensor,
    weights: &Tensor,
) -> Result<Tensor> {
    let logp = pi.distribution(obs)?.log_prob(act)?;
    (logp * weights.detach())?.mean_all()?.neg()
}

fn main() {
    spinup::grade::ex3_1::serve(batch_weights, compute_loss)
}
