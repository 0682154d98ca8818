// Exercise 1.1, worked solution: Gaussian log-likelihood.
//
// With z = (x - mu) / sigma, each dimension contributes -1/2 (z^2 + 2 log sigma + log 2 pi);
// the dimensions are independent, so their log-densities add up over the last axis.

use candle_core::{Result, Tensor, D};
use spinup::nn::distributions::LOG_2PI;

/// The log-likelihood of each row of `x` under N(mu, exp(log_std)^2), shape [batch].
pub fn gaussian_likelihood(x: &Tensor, mu: &Tensor, log_std: &Tensor) -> Result<Tensor> {
    // (x - mu) / sigma, elementwise; log_std may be [dim] or [batch, dim].
    let z = x.broadcast_sub(mu)?.broadcast_div(&log_std.exp()?)?;
    // -1/2 z^2 - log sigma for every element, summed over the action dimensions.
    let per_dim = (z.sqr()? * -0.5)?.broadcast_sub(log_std)?;
    let summed = per_dim.sum(D::Minus1)?;
    // The normalising constant, the same for every row: -k/2 log 2 pi.
    let k = x.dim(D::Minus1)? as f64;
    summed.affine(1.0, -0.5 * k * LOG_2PI)
}

fn main() {
    spinup::grade::ex1_1::serve(gaussian_likelihood)
}
