// Exercise 3.3, worked solution: PPO-clip's policy loss.
//
// The ratio compares the new policy with the one that collected the data. Clipping it to
// [1 - eps, 1 + eps] and taking the min with the unclipped term gives a pessimistic surrogate:
// once a sample's ratio has moved past the range in the direction its advantage favours, the
// sample stops contributing a gradient, so one batch cannot push the policy too far.

use candle_core::{DType, Result, Tensor};
use spinup::grade::ex3_3::PpoInfo;

/// PPO-clip's policy loss (a scalar tensor), with the approximate KL and the clip fraction.
pub fn ppo_clip_loss(
    logp: &Tensor,
    logp_old: &Tensor,
    adv: &Tensor,
    clip_ratio: f64,
) -> Result<(Tensor, PpoInfo)> {
    // The old log-probabilities are data, not a function of the parameters being trained.
    let logp_old = logp_old.detach();
    // r = pi(a|s) / pi_old(a|s), computed from the log-probabilities.
    let ratio = (logp - &logp_old)?.exp()?;
    let surr = ratio.mul(adv)?;
    let clip_surr = ratio.clamp(1.0 - clip_ratio, 1.0 + clip_ratio)?.mul(adv)?;
    // Gradient descent minimises, PPO maximises: the loss is minus the mean clipped objective.
    let loss = surr.minimum(&clip_surr)?.mean_all()?.neg()?;

    // Diagnostics, as plain numbers: mean(logp_old - logp) estimates KL(pi_old || pi) because
    // the samples were drawn from pi_old.
    let approx_kl = (&logp_old - logp)?.mean_all()?.to_scalar::<f32>()? as f64;
    let above = ratio.gt(1.0 + clip_ratio)?.to_dtype(DType::F32)?;
    let below = ratio.lt(1.0 - clip_ratio)?.to_dtype(DType::F32)?;
    let clip_frac = (above + below)?.mean_all()?.to_scalar::<f32>()? as f64;
    Ok((
        loss,
        PpoInfo {
            approx_kl,
            clip_frac,
        },
    ))
}

fn main() {
    spinup::grade::ex3_3::serve(ppo_clip_loss)
}
