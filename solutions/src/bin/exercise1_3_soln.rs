// Exercise 1.3, worked solution: TD3's losses.

use candle_core::{Result, Tensor};
use spinup::algos::td3::{Batch, QInfo, Td3ActorCritic, Td3Config};

/// TD3's Q loss, loss_q1 + loss_q2, and the Q values for logging.
pub fn compute_loss_q(
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    noise: &Tensor,
    cfg: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);

    let q1 = ac.q1.forward(o, a)?;
    let q2 = ac.q2.forward(o, a)?;

    // Target policy smoothing: clipped noise on the target action, then the action limits.
    let act_limit = ac_targ.pi.act_limit;
    let pi_targ = ac_targ.pi.forward(o2)?;
    let epsilon = (noise * cfg.target_noise)?.clamp(-cfg.noise_clip, cfg.noise_clip)?;
    let a2 = (pi_targ + epsilon)?.clamp(-act_limit, act_limit)?;

    // Clipped double-Q: both Q-functions regress onto the smaller target value.
    let q1_targ = ac_targ.q1.forward(o2, &a2)?;
    let q2_targ = ac_targ.q2.forward(o2, &a2)?;
    let q_targ = q1_targ.minimum(&q2_targ)?;
    // y = r + gamma (1 - d) min Q_targ, a constant for the gradient step.
    let not_done = d.affine(-1.0, 1.0)?;
    let backup = (r + (not_done * cfg.gamma)?.mul(&q_targ)?)?.detach();

    // Mean squared Bellman errors.
    let loss_q1 = (&q1 - &backup)?.sqr()?.mean_all()?;
    let loss_q2 = (&q2 - &backup)?.sqr()?.mean_all()?;

    let loss_q = (loss_q1 + loss_q2)?;
    let info = QInfo {
        q1_vals: q1.flatten_all()?.to_vec1::<f32>()?,
        q2_vals: q2.flatten_all()?.to_vec1::<f32>()?,
    };
    Ok((loss_q, info))
}

/// TD3's policy loss, -mean Q1(s, pi(s)).
pub fn compute_loss_pi(ac: &Td3ActorCritic, data: &Batch) -> Result<Tensor> {
    let o = &data.obs;
    let q1_pi = ac.q1.forward(o, &ac.pi.forward(o)?)?;
    q1_pi.mean_all()?.neg()
}

fn main() {
    spinup::grade::ex1_3::serve(compute_loss_q, compute_loss_pi)
}
