// Exercise 3.6: DQN's loss with the target network
// ================================================
//
// WHAT TO DO
//   All of DQN is given (the Q-network, the replay buffer, epsilon-greedy exploration, the
//   target network's updates, the training loop: see `spinup::algos::dqn`) except its loss.
//   Write compute_loss_q for a batch of transitions (s, a, r, s', d):
//
//     Q(s, a)  the ONLINE network's value of the action taken: one column of q(s), per row;
//     y        = r + gamma (1 - d) max_a' Q_targ(s', a'), from the TARGET network, held
//                constant (no gradient may flow through it);
//              with cfg.double (double DQN): a' = argmax_a' Q(s', a') picked by the ONLINE
//                network, valued by the target network: y = r + gamma (1 - d) Q_targ(s', a');
//     loss     the mean over the batch of l(Q(s, a) - y), where l is, as cfg.loss says,
//                DqnLoss::Mse    l(x) = x^2
//                DqnLoss::Huber  l(x) = x^2 / 2 for |x| <= 1, |x| - 1/2 beyond.
//
//   Return the loss (a single number) and Q(s, a) (shape [batch], logged as QVals).
//
//   Example (MSE, gamma 0.5): Q(s, .) = (-1, 3) and a = 0, so Q(s, a) = -1; Q_targ(s', .) =
//   (5, 3), r = 1, d = 0: y = 1 + 0.5 * 5 = 3.5, the TD error is -4.5 and l = 20.25. With
//   double DQN and Q(s', .) = (1, 2) the online network picks a' = 1: y = 1 + 0.5 * 3 = 2.5.
//
// WHERE IT IS EXPLAINED
//   Lesson "Foundations" (lessons/foundations.md): DQN, its two fixes (replay and the target
//   network), and overestimation with double DQN.
//
// HOW TO CHECK IT
//   spinup-tutor check 3.6           stage 1 compares your loss, Q(s, a) and the gradients
//                                    with the reference on fixed batches; stage 2 trains DQN
//                                    with your loss on CartPole-v1 (a few seconds)
//   spinup-tutor check 3.6 --use-soln   the same with the worked solution
//   spinup-tutor hint 3.6
//
// RUST AND CANDLE IN FIVE LINES
//   `q.forward(&data.obs)?` gives Q(s, .) of shape [batch, n_acts] with gradients;
//   `q_targ.forward_frozen(&data.obs2)?` the same with the parameters held constant.
//   The actions are stored as floats [batch, 1]: `data.act.to_dtype(DType::U32)?` makes them
//   indices, and `values.gather(&idx, 1)?.squeeze(1)?` picks one column per row, [batch].
//   `t.max(1)?` is the max of each row, `t.argmax_keepdim(1)?` its index [batch, 1];
//   `data.done.affine(-1.0, 1.0)?` is 1 - d; `t.detach()` cuts the gradient; `t.abs()?`,
//   `t.clamp(0f32, 1f32)?`, `t.sqr()?` and `t.mean_all()?` work as their names say.

use candle_core::{DType, Result, Tensor};
use spinup::algos::dqn::{Batch, DqnConfig, DqnLoss, DqnQNetwork};

/// DQN's loss for one batch, and Q(s, a) of the online network.
pub fn compute_loss_q(
    q: &DqnQNetwork,
    q_targ: &DqnQNetwork,
    data: &Batch,
    cfg: &DqnConfig,
) -> Result<(Tensor, Tensor)> {
    // The batch: obs and obs2 [batch, obs_dim], act [batch, 1] (action indices as floats),
    // rew and done [batch] (done is 1.0 where s' is terminal).
    let n = data.rew.dim(0)?;

    // YOUR CODE HERE
    //   1. q_sa: the online network's Q(s, a) at the actions taken, shape [batch];
    //   2. y: the target (plain, or double DQN when cfg.double), held constant;
    //   3. loss: the mean of l(q_sa - y), l as cfg.loss says.
    let _ = (q, q_targ, cfg, DqnLoss::Huber, DType::U32);
    // Placeholders so that the file compiles; replace them.
    let q_sa = Tensor::zeros(n, DType::F32, data.rew.device())?;
    let loss = Tensor::new(0f32, data.rew.device())?;

    Ok((loss, q_sa))
}

// The check hands your function to the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex3_6::serve(compute_loss_q)
}
