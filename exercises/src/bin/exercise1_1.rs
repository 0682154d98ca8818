// Exercise 1.1: Gaussian log-likelihood
// ======================================
//
// WHAT TO DO
//   Write `gaussian_likelihood` below. It receives a batch of samples `x`, the means `mu` of
//   the diagonal Gaussian distributions they came from, and their log standard deviations
//   `log_std`, and returns the log-likelihood of each sample: one number per row.
//
//     x, mu    shape [batch, dim]   (one row per sample, one column per action dimension)
//     log_std  shape [dim] (the same for every row) or [batch, dim]
//     result   shape [batch]
//
//   For one row with k = dim dimensions and sigma = exp(log_std):
//
//     log p(x) = -1/2 * ( sum_i ((x_i - mu_i) / sigma_i)^2  +  sum_i 2 log(sigma_i)  +  k log(2 pi) )
//
// WHERE IT IS EXPLAINED
//   Lesson "Part 1: Key concepts in RL", section "Diagonal Gaussian policies"
//   (lessons/rl_intro1_key_concepts.md), with a worked example.
//
// HOW TO CHECK IT
//   spinup-tutor check 1.1            (or `--watch` to re-check on every save)
//   spinup-tutor hint 1.1             (one more hint each time)
//
// RUST AND CANDLE IN FOUR LINES
//   `let y = x.broadcast_sub(mu)?;` subtracts elementwise; the broadcast_ forms (add, sub, mul,
//   div) also accept shapes that differ, like [batch, dim] and [dim]. `?` passes errors on.
//   `t.exp()?`, `t.sqr()?` work elementwise; `(t * -0.5)?` multiplies by a number and
//   `t.affine(1.0, c)?` adds the number c. `t.sum(D::Minus1)?` sums over the last axis and
//   removes it. `x.dim(D::Minus1)?` is the size of the last axis; LOG_2PI is log(2 pi).

use candle_core::{Result, Tensor, D};
#[allow(unused_imports)]
use spinup::nn::distributions::LOG_2PI;

/// The log-likelihood of each row of `x` under N(mu, exp(log_std)^2), shape [batch].
pub fn gaussian_likelihood(x: &Tensor, mu: &Tensor, log_std: &Tensor) -> Result<Tensor> {
    // YOUR CODE HERE
    //
    // Replace the placeholder below (a row of zeros, so that the file compiles and the check
    // can tell you what is missing).
    let _ = (mu, log_std);
    x.zeros_like()?.sum(D::Minus1)
}

// The check calls your function through the grader; there is nothing to change below.
fn main() {
    spinup::grade::ex1_1::serve(gaussian_likelihood)
}
