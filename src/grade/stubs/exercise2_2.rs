// Exercise 2.2: a silent bug in DDPG
// ==================================
//
// WHAT TO DO
//   The actor-critic below is used by DDPG (the hook of `spinup::algos::ddpg::ddpg`). It contains a
//   bug: nothing crashes, DDPG runs, and yet it learns far worse than it should.
//     1. Run `spinup-tutor check 2.2`. It first trains DDPG with this bugged actor-critic and
//        with the correct one (3 seeds each, a few minutes; the runs are kept, so they happen
//        only once) and plots both. How big is the difference?
//     2. Find the bug, without reading the correct network code in src/nn/ or src/algos/.
//        Think about how DDPG's loss uses what the critic returns (see the hint in the lesson).
//     3. Fix it in this file and run the check again. It tests your fixed actor-critic in DDPG's
//        loss on fixed batches, then asks two questions (the last is Spinning Up's bonus: which
//        hyperparameter choice would have hidden the bug?).
//
// WHERE IT IS EXPLAINED
//   The DDPG lesson (lessons/algo_ddpg.md), and the exercise guide (lessons/guide_exercises.md,
//   "Exercise 2.2"), whose hint shows DDPG's loss.
//
// HOW TO CHECK IT
//   spinup-tutor check 2.2
//   spinup-tutor hint 2.2
//
// RUST AND CANDLE IN THREE LINES
//   `t.dims()` is a tensor's shape, e.g. [64, 3]; `println!("{:?}", t.dims());` prints it (the
//   check shows what you print). `Tensor::cat(&[a, b], D::Minus1)?` joins along the last axis.
//   Stuck? `spinup-tutor hint 2.2` gives one hint at a time.

#[allow(unused_imports)]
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
        self.q_net.forward(&x)
    }

    fn pi_params(&self) -> &ParamSet {
        &self.pi.params
    }

    fn q_params(&self) -> &ParamSet {
        &self.q_params
    }
}

// The check hands your builder to the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex2_2::serve(build_actor_critic)
}
