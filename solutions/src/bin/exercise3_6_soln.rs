// Exercise 3.6, worked solution: DQN's loss with the target network.
//
// Three pieces. The prediction Q(s, a) is the online network's value of the action that was
// actually taken, one column of each row picked with `gather`. The target is built from the
// target network at s' and detached: it is a regression label, and letting the gradient move
// it would make the network chase its own estimates (the target network is the second of
// DQN's two fixes, replay being the first). Double DQN splits the max into its two halves:
// the online network picks a', the target network says what a' is worth. Then the loss on
// the TD error, Huber's (quadratic near 0, linear beyond 1, so that one large error cannot
// blow up a step) or the plain squared error.

use candle_core::{DType, Result, Tensor};
use spinup::algos::dqn::{Batch, DqnConfig, DqnLoss, DqnQNetwork};

/// DQN's loss for one batch, and Q(s, a) of the online network.
pub fn compute_loss_q(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    cfg: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    // Q(s, a): the column of the action taken in each row, [batch].
    let act = data.act.to_dtype(DType::U32)?;
    let q_sa = q.forward(&data.obs)?.gather(&act, 1)?.squeeze(1)?;

    // The target, from the target network at s', a constant.
    let q_targ_next = q_targ.forward_frozen(&data.obs2)?;
    let next_value = if cfg.double {
        // The online network chooses a', the target network values it.
        let a2 = q.forward_frozen(&data.obs2)?.argmax_keepdim(1)?;
        q_targ_next.gather(&a2, 1)?.squeeze(1)?
    } else {
        q_targ_next.max(1)?
    };
    let not_done = data.done.affine(-1.0, 1.0)?;
    let y = (&data.rew + (not_done * cfg.gamma)?.mul(&next_value)?)?.detach();

    // The loss on the TD error.
    let td = (&q_sa - &y)?;
    let loss = match cfg.loss {
        DqnLoss::Mse => td.sqr()?.mean_all()?,
        DqnLoss::Huber => {
            let abs = td.abs()?;
            let quadratic = (td.sqr()? * 0.5)?;
            let linear = (&abs - 0.5)?;
            abs.le(1.0)?.where_cond(&quadratic, &linear)?.mean_all()?
        }
    };
    Ok((loss, q_sa))
}

fn main() {
    spinup::grade::ex3_6::serve(compute_loss_q)
}
