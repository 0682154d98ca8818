//! The progressive hints of `spinup-tutor hint ID`: each call shows one more.

/// The hints of an exercise, gentlest first.
pub fn hints(id: &str) -> &'static [&'static str] {
    match id {
        "0.1" => &[
            "Work the example of the file by hand first: for [1, 2, 3] with gamma 0.5 the last value is 3, the one before it 2 + 0.5 * 3 = 3.5, \
             the first 1 + 0.5 * 3.5 = 2.75. Each value is the current reward plus gamma times the NEXT value, so the loop runs backwards.",
            "In Rust: `let mut out = vec![0.0; x.len()]; let mut acc = 0.0;` then `for t in (0..x.len()).rev() { acc = x[t] + gamma * acc; out[t] = acc; }`. \
             Storing at `out[t]` keeps the order; pushing onto a Vec inside a reversed loop gives the values back to front.",
            "For the buffer, each episode is its own sum: the rewards of the next episode must not leak into this one. Either cut the buffer into episodes \
             (an episode ends at every t with dones[t] true) and call discount_cumsum on each slice `&rews[start..=t]`, or walk backwards once and set \
             acc = 0 BEFORE adding rews[t] whenever dones[t] is true.",
            "The discount counts from the current step: the reward of step t itself has weight 1, the next gamma, and so on, whatever t is. \
             If only the first case passes, look for gamma.powi(k) with k counted from 0 of the buffer or of the episode instead of from t. \
             The check prints the first steps that differ, with the rewards and dones around them.",
        ],
        "3.1" => &[
            "Two separate pieces. The weights are plain numbers: cut the buffer into episodes (one ends at every t with dones[t] true), then either \
             repeat the episode's total for each of its steps (R(tau)) or sum from each step to the episode's end (reward-to-go, a backward loop). \
             Exercise 0.1's reward_to_go with gamma = 1 is exactly the second.",
            "The loss in words: the log-probability of each action that was actually taken, times its weight, averaged over the batch, with a minus sign. \
             `let logp = pi.distribution(obs)?.log_prob(act)?;` gives the first part, one number per step.",
            "`(logp * weights.detach())?.mean_all()?.neg()`: `detach` makes the weights constants (no gradient may flow into a baseline network that \
             produced them), `mean_all` gives the 1/|D| average (not `sum_all`), and `neg` is the minus that turns gradient descent into ascent on the return.",
            "If the quick checks pass but the policy gets worse during training, look at the sign. If the check names the greedy action, you took the \
             log-probability of `dist.mode()` or of an argmax instead of `act`: the gradient must be of the actions the data was collected with.",
        ],
        "3.2" => &[
            "Do it in three lines of thought: decide `last` (0 after a terminal state, path.v_last when the path was cut), compute the TD residuals \
             delta_t = r_t + gamma V(s_{t+1}) - V(s_t) using `last` as V(s_T), then sum them backwards with discount gamma * lambda.",
            "Appending `last` to a copy of the values makes V(s_{t+1}) simply `vals[t + 1]` for every t, the last step included. The value targets are \
             exercise 0.1's discount_cumsum of the rewards with `last` appended (discount gamma), without its final entry.",
            "Why the end matters: a time limit or the end of the epoch stops the path in a state that still has a future, so the critic's V(s_T) stands in \
             for it; a terminal state has no future at all, so it is 0 even if the critic says otherwise. A `match` on path.end makes that explicit.",
            "normalize_advantages works on the whole buffer at once: mean, then std = sqrt(mean((A - mean)^2)), then (A - mean) / (std + 1e-8). \
             The 1e-8 keeps a buffer of equal advantages finite. finish_path must not normalise: every path on its own would lose its scale.",
        ],
        "1.1" => &[
            "Write the formula for one dimension first: log N(x; mu, sigma) = -1/2 ((x - mu)/sigma)^2 - log sigma - 1/2 log(2 pi). \
             Independent dimensions multiply their densities, so their log-densities add up: sum the per-dimension terms over the last axis.",
            "sigma is exp(log_std). With candle: `let z = x.broadcast_sub(mu)?.broadcast_div(&log_std.exp()?)?;` gives (x - mu)/sigma for every element. \
             The broadcast_ versions let log_std have shape [dim] while x has shape [batch, dim].",
            "Per element, -0.5 * (z^2 + 2 log_std + log 2pi): `(z.sqr()? * -0.5)?.broadcast_sub(log_std)?` gives the first two parts. \
             The constant is the same for every element, so it can be added after summing: k = x.dim(D::Minus1)? dimensions contribute -0.5 * k * LOG_2PI.",
            "`.sum(D::Minus1)?` sums over the last axis and drops it, giving shape [batch]; `sum_keepdim` would leave [batch, 1]. \
             `t.affine(1.0, c)?` adds a constant c to every element. Check with `spinup-tutor check 1.1` and read the first mismatching rows.",
        ],
        "1.2" => &[
            "Three pieces: `mlp` stacks Linear layers, `sample` draws a = mu + sigma * z, and the actor combines an mlp for the mean with a \
             learned log_std vector. The lesson on diagonal Gaussian policies (Part 1, Key concepts) has the picture.",
            "In `mlp`, `sizes.windows(2)` walks over neighbouring pairs (in, out): one `Linear::new(params, &format!(\"{name}.{j}\"), in, out, rng)?` each. \
             In `forward`, apply `activation` after every layer except the last, and `output_activation` after the last.",
            "In `sample`: `let z = standard_normal(self.mu.dims(), rng)?;` then `self.mu.broadcast_add(&z.broadcast_mul(&self.log_std.exp()?)?)`. \
             Draw the noise from the rng you are given, so a seed repeats a run exactly.",
            "In the actor: `let log_std = params.add(\"log_std\", vec![-0.5; act_dim], &[act_dim])?;` registers the log std so PPO trains it; \
             build the mean net with the same `params`: sizes [obs_dim, hidden..., act_dim], output_activation Identity. \
             `distribution` returns `Box::new(DiagonalGaussian::new(self.mu_net.forward(obs)?, self.log_std.as_tensor().clone()))`.",
        ],
        "1.3" => &[
            "Follow the TD3 pseudocode line by line: a target action a'(s') with clipped noise, then y = r + gamma (1 - d) min(Q1_targ, Q2_targ)(s', a'), \
             then one mean squared error per Q-function against y, added together.",
            "The noise you get is plain N(0, 1): scale it by cfg.target_noise and clamp the result to [-cfg.noise_clip, cfg.noise_clip] \
             (`(noise * cfg.target_noise)?.clamp(-c, c)?`). Add it to `ac_targ.pi.forward(o2)?`, then clamp to [-act_limit, act_limit] with \
             `act_limit = ac_targ.pi.act_limit`.",
            "Use the *target* networks for the backup: `ac_targ.q1.forward(o2, &a2)?` and `ac_targ.q2...`, combined with `.minimum(...)`. \
             `d.affine(-1.0, 1.0)?` is 1 - d. Call `.detach()` on y so that no gradient flows through the target.",
            "The Q loss is `(&q1 - &backup)?.sqr()?.mean_all()? + (&q2 - &backup)?.sqr()?.mean_all()?`. The policy loss is \
             `-mean Q1(s, pi(s))`: `ac.q1.forward(o, &ac.pi.forward(o)?)?.mean_all()?.neg()`. Every tensor of the batch has shape [batch]; if a loss is not a \
             single number, print the shapes with `dims()`.",
        ],
        "2.1" => &[
            "Run the check and look at the plot: compare where the two mean curves end and how wide their shaded bands are.",
            "train_v_iters is the number of gradient steps on the value function per epoch. With 0, the value network keeps the random weights it \
             started with, yet it is still used to compute the advantages.",
            "The advantages are GAE: sums of TD residuals r + gamma V(s') - V(s). A value function that predicts the returns well acts as a \
             baseline that removes most of the noise of the returns; a random one does not.",
        ],
        "2.2" => &[
            "Run the check and look at the plot first: the bugged and the correct DDPG differ only in how the actor-critic is built. Nothing crashes.",
            "Compare the bugged actor-critic with what DDPG's loss expects (see the `DdpgModel` trait in src/algos/ddpg.rs: it documents what `q` must \
             return). Print the shape of what `q` returns with `dims()`.",
            "DDPG computes backup = r + gamma (1 - d) Q_targ(s', mu_targ(s')) and then mean((Q - backup)^2), with r and d of shape [batch]. \
             Work out the broadcast: what is [batch, 1] - [batch]?",
            "The critic's MLP ends in one output unit, so its output has shape [batch, 1]. Squeeze that last axis (`.squeeze(D::Minus1)`) so that q \
             returns shape [batch]. For the bonus question: in which setting is [B, 1] - [B] the same as the correct [B]-shaped difference?",
        ],
        "3.3" => &[
            "Three steps: the ratio r = exp(logp - logp_old), the clipped objective min(r A, clip(r, 1 - eps, 1 + eps) A) per sample, then minus its mean. \
             The two diagnostics are plain means over the same samples.",
            "The check hands you a logp_old that is still attached to logp's graph. If you do not cut it, the gradient of logp - logp_old is 1 - 1 = 0 and PPO \
             cannot learn: start with `let logp_old = logp_old.detach();`.",
            "With candle: `let ratio = (logp - &logp_old)?.exp()?;`, `let clip_adv = ratio.clamp(1.0 - clip_ratio, 1.0 + clip_ratio)?.mul(adv)?;`, then \
             `ratio.mul(adv)?.minimum(&clip_adv)?.mean_all()?.neg()?`. It is the min, not the max: the objective must be a pessimistic bound.",
            "approx_kl = mean(logp_old - logp) (not logp - logp_old): `(&logp_old - logp)?.mean_all()?.to_scalar::<f32>()? as f64`. clip_frac counts both sides: \
             `ratio.gt(1.0 + clip_ratio)?` and `ratio.lt(1.0 - clip_ratio)?`, each `.to_dtype(DType::F32)?`, added, then `mean_all()`.",
        ],
        "3.4" => &[
            "Write conjugate_gradient first and get stage 1 to pass: it is the textbook loop, with x = 0, r = p = b, and per step alpha = r.r / p.Ap, \
             x += alpha p, r -= alpha Ap, beta = r_new.r_new / r_old.r_old, p = r + beta p. A wrong sign in the residual update is the classic slip.",
            "In trpo_step, CG needs the product with the damped matrix: build a closure `|v: &[f64]| -> Vec<f64>` that returns \
             problem.fisher_vector_product(v)[i] + s.damping * v[i], and hand `&closure` to your conjugate_gradient with g = problem.grad().",
            "The step size comes from the KL's quadratic model: 1/2 (alpha x)^T H (alpha x) = delta, so alpha = sqrt(2 delta / x^T H x), where H x is \
             the same damped product applied to x. It depends on x, not only on delta.",
            "The line search: remember theta_old = problem.theta() and surr_old = problem.surrogate() before moving. For each j, set \
             theta_old + coeff^j * alpha * x (always from theta_old, never from the previous try), then accept only if problem.kl() <= delta AND \
             problem.surrogate() >= surr_old. After the loop, set theta_old back and return None.",
        ],
        "0.2" => &[
            "Work the example of the file: on FrozenLake-v1 with V = 0, a state's actions are worth something only if one of their outcomes reaches G \
             (reward 1). From state 14, action 2 (right) slides into G with probability 1/3, so Q(14, 2) = 1/3 and V'(14) = 1/3 (down and up tie with it). Every other state stays at 0.",
            "Three nested loops: states s, actions a, outcomes o in &model.p[s][a]. For each outcome add o.prob * (o.reward + gamma * future), \
             where future is v[o.next] unless o.terminated. Keep the best q and the action that gave it; push both after the actions' loop.",
            "The probabilities matter: a slippery action has three outcomes, each with p = 1/3, and the check also uses random MDPs whose outcomes \
             have unequal probabilities, so an unweighted sum or a plain average is caught. A terminal outcome (a hole, the goal) has no future: \
             bootstrapping from it gives the hole a value it does not have.",
            "The max is over the ACTIONS of one state (one value per state comes out), and the expectation over the outcomes comes first: the agent \
             chooses a, the ice chooses where it lands. If the values pass but the greedy actions do not, check that you keep the action of the max, \
             not of the min, and that `best` starts at f64::NEG_INFINITY (values can be negative, as on CliffWalking).",
        ],
        "0.3" => &[
            "Start with q_learning_update, the file's example worked by hand: target = r + gamma * max of q[s2], td_error = target - q[s][a], \
             then q[s][a] += lr * td_error. When t.done is true, s2 is terminal and the target is just r.",
            "Q-learning's target takes the max over the next state's actions whatever the agent will do next: t.a2 is there because SARSA would use it, \
             but Q-learning does not. `q[t.s2].iter().copied().fold(f64::NEG_INFINITY, f64::max)` is the max.",
            "epsilon_greedy: `if rng.random::<f64>() < epsilon { return rng.random_range(0..q_row.len()); }` explores over ALL actions (the greedy one \
             included). Otherwise collect the actions whose value equals the largest and return one of them: `ties[rng.random_range(0..ties.len())]`.",
            "Why random ties: a fresh table is all zeros, so every action ties everywhere. An argmax that always returns the first (or, like `max_by`, \
             the last) maximum sends the greedy agent the same way in every new state; the check counts your choices over many calls and notices.",
        ],
        "3.5" => &[
            "Do squashed_sample first: u = mu + exp(log_std) * eps, a = act_limit * tanh(u), and logp = log N(u; mu, sigma) minus the sum over \
             dimensions of log(1 - tanh(u)^2). gaussian_log_prob(&u, mu, log_std) gives the first part, one number per row.",
            "For large |u|, tanh(u) is exactly 1 in float32 and log(1 - tanh(u)^2) is log 0. Use log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)): \
             `(u.affine(-1.0, LN_2)? - softplus(&(&u * -2.0)?)?)? * 2.0`, summed with `.sum(D::Minus1)?` and subtracted.",
            "compute_loss_q: `let dist = nets.pi.distribution(o2)?;` then your squashed_sample(&dist.mu, &dist.log_std, noise, dist.act_limit) gives a2 and \
             logp2 at s' (not at s). y = r + gamma (1 - d) (min(q1_targ, q2_targ)(o2, a2) - alpha logp2), `.detach()`ed; the loss is the two MSEs added.",
            "compute_loss_pi: sample at o with the given noise, q = min(q1, q2)(o, a) (use forward_frozen), loss = mean(alpha logp - q). \
             The entropy term enters with a minus in the target and a plus in the policy loss: both reward a high entropy.",
        ],
        "3.6" => &[
            "Three pieces, each a line or two: the prediction Q(s, a) from the online network at data.obs, the target y from the target network at \
             data.obs2, and the mean loss on their difference. Work the example at the top of the file by hand first: plain and double DQN differ \
             only in how the next action's value is found.",
            "Q(s, a) is one column per row: `let idx = data.act.to_dtype(DType::U32)?;` then `q.forward(&data.obs)?.gather(&idx, 1)?.squeeze(1)?`. \
             The actions are stored as floats, and gather needs integer indices; squeeze turns [batch, 1] into [batch], the shape of rew and done. \
             Return this tensor as the second value.",
            "The target: `let next = q_targ.forward_frozen(&data.obs2)?;` is [batch, n_acts]; `next.max(1)?` is each row's largest value (axis 1, the \
             actions: axis 0 would be across the batch). y = r + gamma (1 - d) max, with `data.done.affine(-1.0, 1.0)?` as 1 - d and cfg.gamma, then \
             `.detach()` so that no gradient reaches the target network.",
            "Double DQN (cfg.double): the ONLINE network picks, the target network scores. `let a2 = q.forward_frozen(&data.obs2)?.argmax_keepdim(1)?;` \
             then `next.gather(&a2, 1)?.squeeze(1)?`. For the loss, `match cfg.loss`: Mse is `td.sqr()?.mean_all()?`; Huber is x^2 / 2 where |x| <= 1 \
             and |x| - 1/2 elsewhere, e.g. `abs.le(1.0)?.where_cond(&quadratic, &linear)?`, or with c = min(|x|, 1): c^2 / 2 + (|x| - c).",
        ],
        _ => &[],
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_exercise_has_three_to_five_hints() {
        for ex in crate::grade::EXERCISES {
            let n = super::hints(ex.id).len();
            assert!((3..=5).contains(&n), "{}: {n} hints", ex.id);
        }
    }
}
