// Exercise 1.2: a Gaussian policy for PPO
// =======================================
//
// WHAT TO DO
//   Build the policy ("actor") that PPO trains on a continuous-action task. Fill in the three
//   places marked YOUR CODE HERE:
//     1. `mlp`: a multi-layer perceptron, one `Linear` layer per pair of neighbouring sizes,
//        and its `forward`: `activation` after every layer but the last, `output_activation`
//        after the last.
//     2. `DiagonalGaussian::sample`: a = mu + exp(log_std) * z with z ~ N(0, 1).
//     3. `MlpGaussianActor::new` and `distribution`: an MLP from observations to the mean
//        action, plus a vector of log standard deviations that does not depend on the state,
//        registered as a trainable parameter and starting at -0.5.
//   The log-likelihood (your exercise 1.1) and the entropy are given.
//
// WHERE IT IS EXPLAINED
//   "Part 1: Key concepts in RL", section "Diagonal Gaussian policies"
//   (lessons/rl_intro1_key_concepts.md), and the PPO lesson (lessons/algo_ppo.md).
//
// HOW TO CHECK IT
//   spinup-tutor check 1.2      quick checks of each piece, then PPO trains with your actor
//                               for 20 epochs on an inverted pendulum (about half a minute)
//   spinup-tutor hint 1.2
//
// RUST AND CANDLE IN FOUR LINES
//   `Linear::new(params, "name", n_in, n_out, rng)?` makes a layer and registers its weights
//   in `params`; `layer.forward(&x)?` computes x W + b. `activation.apply(&h)?` applies an
//   activation. `for (j, w) in sizes.windows(2).enumerate()` visits (sizes[j], sizes[j + 1]).
//   `params.add("log_std", vec![-0.5; n], &[n])?` registers a new parameter (a `Var`);
//   `var.as_tensor()` is its current value. `v.push(x)` appends to a Vec.

use candle_core::{Module, Result, Tensor, Var};
use rand::RngCore;
#[allow(unused_imports)]
use spinup::nn::distributions::standard_normal;
use spinup::nn::{Activation, Actor, DistParams, Distribution, Linear, ParamSet, SeededRng};

// ---------------------------------------------------------------------------------------------
// 1. The MLP
// ---------------------------------------------------------------------------------------------

/// A stack of fully connected layers.
pub struct Mlp {
    pub layers: Vec<Linear>,
    pub activation: Activation,
    pub output_activation: Activation,
}

/// An MLP with layer sizes `sizes` = [input, hidden..., output], its weights registered in
/// `params` under `name.0`, `name.1`, ...
pub fn mlp(
    params: &mut ParamSet,
    name: &str,
    sizes: &[usize],
    activation: Activation,
    output_activation: Activation,
    rng: &mut SeededRng,
) -> Result<Mlp> {
    #[allow(unused_mut)]
    let mut layers: Vec<Linear> = Vec::new();
    // YOUR CODE HERE: one Linear layer for each pair of neighbouring sizes.
    let _ = (&params, name, sizes, &rng);
    if layers.is_empty() {
        candle_core::bail!("mlp is not written yet (exercise 1.2, YOUR CODE HERE)");
    }
    Ok(Mlp {
        layers,
        activation,
        output_activation,
    })
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        // YOUR CODE HERE: apply the layers in order, with the activations.
        Ok(x.clone())
    }
}

// ---------------------------------------------------------------------------------------------
// 2. The diagonal Gaussian distribution
// ---------------------------------------------------------------------------------------------

/// N(mu, diag(exp(log_std))^2): `mu` of shape [batch, act_dim], `log_std` of shape [act_dim].
pub struct DiagonalGaussian {
    pub mu: Tensor,
    pub log_std: Tensor,
}

impl DiagonalGaussian {
    pub fn new(mu: Tensor, log_std: Tensor) -> DiagonalGaussian {
        DiagonalGaussian { mu, log_std }
    }
}

impl Distribution for DiagonalGaussian {
    /// One action per row of `mu`, shape [batch, act_dim].
    fn sample(&self, rng: &mut dyn RngCore) -> Result<Tensor> {
        // YOUR CODE HERE: draw z with `standard_normal(self.mu.dims(), rng)?`, then scale and shift.
        let _ = &rng;
        Ok(self.mu.clone())
    }

    // Given: the log-likelihood of exercise 1.1, shape [batch].
    fn log_prob(&self, act: &Tensor) -> Result<Tensor> {
        spinup::nn::gaussian_log_prob(act, &self.mu, &self.log_std)
    }

    // Given: the entropy sum_i (1/2 + 1/2 log 2 pi + log sigma_i), shape [batch].
    fn entropy(&self) -> Result<Tensor> {
        let c = 0.5 + 0.5 * spinup::nn::distributions::LOG_2PI;
        self.log_std
            .broadcast_as(self.mu.shape())?
            .affine(1.0, c)?
            .sum(candle_core::D::Minus1)
    }

    fn mode(&self) -> Result<Tensor> {
        Ok(self.mu.clone())
    }

    // Given: PPO's logger and the check read the parameters through this.
    fn params(&self) -> Option<DistParams> {
        Some(DistParams::Gaussian {
            mu: self.mu.clone(),
            log_std: self.log_std.clone(),
        })
    }
}

// ---------------------------------------------------------------------------------------------
// 3. The actor
// ---------------------------------------------------------------------------------------------

/// The policy: mu = MLP(obs), and a learned log_std that does not depend on the state.
pub struct MlpGaussianActor {
    pub mu_net: Mlp,
    pub log_std: Var,
    params: ParamSet,
}

impl MlpGaussianActor {
    /// A policy for `obs_dim`-dimensional observations and `act_dim`-dimensional actions, with
    /// hidden layers of sizes `hidden` and `activation` between them.
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        activation: Activation,
        rng: &mut SeededRng,
    ) -> Result<MlpGaussianActor> {
        #[allow(unused_mut)]
        let mut params = ParamSet::new();
        // YOUR CODE HERE: register log_std (starting at -0.5) in `params`, and build `mu_net`
        // with `mlp` and the same `params`: sizes [obs_dim, hidden..., act_dim], no output
        // activation (Activation::Identity).
        let _ = (obs_dim, act_dim, hidden, activation, &rng, &params);
        candle_core::bail!(
            "MlpGaussianActor::new is not written yet (exercise 1.2, YOUR CODE HERE)"
        )
    }
}

impl Actor for MlpGaussianActor {
    fn distribution(&self, obs: &Tensor) -> Result<Box<dyn Distribution>> {
        // YOUR CODE HERE: the DiagonalGaussian for these observations.
        let _ = obs;
        candle_core::bail!(
            "MlpGaussianActor::distribution is not written yet (exercise 1.2, YOUR CODE HERE)"
        )
    }

    fn params(&self) -> &ParamSet {
        &self.params
    }
}

// The check hands your three pieces to the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex1_2::serve(mlp, DiagonalGaussian::new, MlpGaussianActor::new)
}
