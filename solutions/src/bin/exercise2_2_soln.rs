// Exercise 2.2, worked solution: the silent bug in DDPG, fixed.
//
// The bug: the critic's MLP ends in one output unit, so `q` returned shape [batch, 1]. DDPG
// builds its target y = r + gamma (1 - d) Q_targ from tensors of shape [batch]; with a [batch, 1]
// Q, `r + ...` and then `Q - y` broadcast to [batch, batch], and the "mean squared Bellman error"
// becomes the mean over all pairs (i, j) of (Q(s_i, a_i) - y_j)^2. Every Q value is then pulled
// towards the average target of the whole batch, the critic cannot rank actions, and the
// policy, which follows the critic's gradient, learns little. The fix is one squeeze.
//
// Bonus: with batch_size = 1 the broadcast [1, 1] - [1] has a single entry, the correct error,
// so the bug would have no effect at all.

use candle_core::{Result, Tensor, D};
use spinup::algos::ddpg::DdpgModel;
use spinup::algos::AcKwargs;
use spinup::env::Space;
use spinup::nn::{self, Activation, Mlp, MlpDetActor, ParamSet, SeededRng};

/// DDPG's actor-critic: a deterministic policy pi(s) = act_limit * tanh(MLP(s)) and a critic
/// Q(s, a) = MLP(concat(s, a)).
pub struct ActorCritic {
    pub pi: MlpDetActor,
    pub q_net: Mlp,
    pub q_params: ParamSet,
}

/// Builds the actor-critic for the environment's spaces (DDPG calls it twice: once for the
/// networks, once for their targets).
pub fn build_actor_critic(
    obs_space: &Space,
    act_space: &Space,
    ac_kwargs: &AcKwargs,
    rng: &mut SeededRng,
) -> Result<Box<dyn DdpgModel>> {
    let obs_dim = nn::obs_dim(obs_space).map_err(candle_core::Error::msg)?;
    let (act_dim, act_limit) =
        nn::box_action(act_space, "ddpg").map_err(candle_core::Error::msg)?;
    let hidden = &ac_kwargs.hidden_sizes;
    let pi = MlpDetActor::new(
        obs_dim,
        act_dim,
        hidden,
        ac_kwargs.activation,
        act_limit,
        rng,
    )?;
    // The critic: [obs_dim + act_dim] -> hidden layers -> one output unit.
    let mut q_params = ParamSet::new();
    let sizes = [&[obs_dim + act_dim][..], hidden, &[1]].concat();
    let q_net = Mlp::new(
        &mut q_params,
        "q_net",
        &sizes,
        ac_kwargs.activation,
        Activation::Identity,
        rng,
    )?;
    Ok(Box::new(ActorCritic {
        pi,
        q_net,
        q_params,
    }))
}

impl DdpgModel for ActorCritic {
    fn pi(&self, obs: &Tensor) -> Result<Tensor> {
        self.pi.forward(obs)
    }

    fn q(&self, obs: &Tensor, act: &Tensor) -> Result<Tensor> {
        let x = Tensor::cat(&[obs, act], D::Minus1)?;
        // [batch, 1] -> [batch]: one Q value per sample, as DDPG's loss needs.
        self.q_net.forward(&x)?.squeeze(D::Minus1)
    }

    fn pi_params(&self) -> &ParamSet {
        &self.pi.params
    }

    fn q_params(&self) -> &ParamSet {
        &self.q_params
    }
}

fn main() {
    spinup::grade::ex2_2::serve(build_actor_critic)
}
