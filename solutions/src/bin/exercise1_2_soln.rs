// Exercise 1.2, worked solution: a Gaussian policy for PPO.

use candle_core::{Module, Result, Tensor, Var};
use rand::RngCore;
use spinup::nn::distributions::standard_normal;
use spinup::nn::{Activation, Actor, DistParams, Distribution, Linear, ParamSet, SeededRng};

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
    let mut layers: Vec<Linear> = Vec::new();
    for (j, w) in sizes.windows(2).enumerate() {
        layers.push(Linear::new(
            params,
            &format!("{name}.{j}"),
            w[0],
            w[1],
            rng,
        )?);
    }
    if layers.is_empty() {
        candle_core::bail!("an MLP needs at least an input and an output size, got {sizes:?}");
    }
    Ok(Mlp {
        layers,
        activation,
        output_activation,
    })
}

impl Module for Mlp {
    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let last = self.layers.len() - 1;
        let mut h = x.clone();
        for (j, layer) in self.layers.iter().enumerate() {
            h = layer.forward(&h)?;
            // Hidden layers get `activation`, the last one `output_activation`.
            h = if j < last {
                self.activation.apply(&h)?
            } else {
                self.output_activation.apply(&h)?
            };
        }
        Ok(h)
    }
}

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
    /// a = mu + sigma * z, z ~ N(0, I): one action per row of `mu`.
    fn sample(&self, rng: &mut dyn RngCore) -> Result<Tensor> {
        let z = standard_normal(self.mu.dims(), rng)?;
        let sigma = self.log_std.exp()?;
        self.mu.broadcast_add(&z.broadcast_mul(&sigma)?)
    }

    fn log_prob(&self, act: &Tensor) -> Result<Tensor> {
        spinup::nn::gaussian_log_prob(act, &self.mu, &self.log_std)
    }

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

    fn params(&self) -> Option<DistParams> {
        Some(DistParams::Gaussian {
            mu: self.mu.clone(),
            log_std: self.log_std.clone(),
        })
    }
}

/// The policy: mu = MLP(obs), and a learned log_std that does not depend on the state.
pub struct MlpGaussianActor {
    pub mu_net: Mlp,
    pub log_std: Var,
    params: ParamSet,
}

impl MlpGaussianActor {
    pub fn new(
        obs_dim: usize,
        act_dim: usize,
        hidden: &[usize],
        activation: Activation,
        rng: &mut SeededRng,
    ) -> Result<MlpGaussianActor> {
        let mut params = ParamSet::new();
        // A trainable vector, one entry per action dimension: sigma = exp(-0.5) ~ 0.61 at first.
        let log_std = params.add("log_std", vec![-0.5; act_dim], &[act_dim])?;
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(act_dim);
        let mu_net = mlp(
            &mut params,
            "mu_net",
            &sizes,
            activation,
            Activation::Identity,
            rng,
        )?;
        Ok(MlpGaussianActor {
            mu_net,
            log_std,
            params,
        })
    }
}

impl Actor for MlpGaussianActor {
    fn distribution(&self, obs: &Tensor) -> Result<Box<dyn Distribution>> {
        let mu = self.mu_net.forward(obs)?;
        // The parameter itself (not a copy), so that gradients reach it.
        Ok(Box::new(DiagonalGaussian::new(
            mu,
            self.log_std.as_tensor().clone(),
        )))
    }

    fn params(&self) -> &ParamSet {
        &self.params
    }
}

fn main() {
    spinup::grade::ex1_2::serve(mlp, DiagonalGaussian::new, MlpGaussianActor::new)
}
