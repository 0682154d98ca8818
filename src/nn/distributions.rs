//! Policy distributions: categorical, diagonal Gaussian, and tanh-squashed Gaussian.
//!
//! Every `log_prob` returns one number per batch row, summed over action dimensions.

use candle_core::{DType, Device, Result, Tensor, D};
use rand::RngCore;
use rand_distr::{Distribution as _, StandardNormal};

/// log(2 pi)
pub const LOG_2PI: f64 = 1.837_877_066_409_345_5;

/// What a stochastic policy returns for a batch of observations.
pub trait Distribution {
    /// A batch of actions: `[batch]` (category indices as f32) or `[batch, act_dim]`.
    fn sample(&self, rng: &mut dyn RngCore) -> Result<Tensor>;
    /// log pi(a|s) for each row, shape `[batch]`.
    fn log_prob(&self, act: &Tensor) -> Result<Tensor>;
    /// Entropy of each row's distribution, shape `[batch]`.
    fn entropy(&self) -> Result<Tensor>;
    /// The most likely action (argmax, or the mean), same shape as `sample`.
    fn mode(&self) -> Result<Tensor>;
    /// The distribution's parameters, detached, for an analytic KL (TRPO needs it).
    fn params(&self) -> Option<DistParams> {
        None
    }
}

/// A snapshot of a distribution's parameters.
#[derive(Clone)]
pub enum DistParams {
    Categorical { logp_all: Tensor },
    Gaussian { mu: Tensor, log_std: Tensor },
}

/// KL(old || new) per batch row, analytically.
///
/// Categorical: sum_a p_old(a) (log p_old(a) - log p_new(a)).
/// Diagonal Gaussian: sum_i [ log sigma_new - log sigma_old + (sigma_old^2 + (mu_old - mu_new)^2) / (2 sigma_new^2) - 1/2 ].
pub fn kl(old: &DistParams, new: &DistParams) -> Result<Tensor> {
    match (old, new) {
        (DistParams::Categorical { logp_all: lo }, DistParams::Categorical { logp_all: ln }) => {
            (lo.exp()? * (lo - ln)?)?.sum(D::Minus1)
        }
        (
            DistParams::Gaussian {
                mu: mo,
                log_std: so,
            },
            DistParams::Gaussian {
                mu: mn,
                log_std: sn,
            },
        ) => {
            let var_o = (so * 2.0)?.exp()?;
            let var_n = (sn * 2.0)?.exp()?;
            let num = mo.broadcast_sub(mn)?.sqr()?.broadcast_add(&var_o)?;
            let frac = num.broadcast_div(&(var_n * 2.0)?)?;
            let per_dim = frac.broadcast_add(&(sn - so)?)?.affine(1.0, -0.5)?;
            per_dim.sum(D::Minus1)
        }
        _ => candle_core::bail!("KL between different kinds of distribution"),
    }
}

/// Standard normal noise of the given shape drawn from `rng`.
pub fn standard_normal(shape: &[usize], rng: &mut dyn RngCore) -> Result<Tensor> {
    let n: usize = shape.iter().product();
    let z: Vec<f32> = (0..n).map(|_| StandardNormal.sample(rng)).collect();
    Tensor::from_vec(z, shape, &Device::Cpu)
}

/// One draw from the categorical distribution with probabilities `probs`, by inverse CDF on
/// a uniform number with 24 random bits.
pub fn sample_index(probs: &[f32], rng: &mut dyn RngCore) -> usize {
    let u: f32 = (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32;
    let mut acc = 0.0;
    for (i, pi) in probs.iter().enumerate() {
        acc += pi;
        if u < acc {
            return i;
        }
    }
    probs.len().saturating_sub(1)
}

/// log softmax of one row of logits: l_a - log sum_b exp(l_b).
pub fn log_softmax_row(logits: &[f32]) -> Vec<f32> {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let lse = m + logits.iter().map(|l| (l - m).exp()).sum::<f32>().ln();
    logits.iter().map(|l| l - lse).collect()
}

/// Categorical over the last dimension of `logits`: P(a) = softmax(logits)_a.
pub struct Categorical {
    pub logits: Tensor,
    logp_all: Tensor,
}

impl Categorical {
    pub fn new(logits: Tensor) -> Result<Categorical> {
        let logp_all = candle_nn::ops::log_softmax(&logits, D::Minus1)?;
        Ok(Categorical { logits, logp_all })
    }
}

impl Distribution for Categorical {
    fn sample(&self, rng: &mut dyn RngCore) -> Result<Tensor> {
        let probs = self.logp_all.exp()?.to_vec2::<f32>()?;
        let acts: Vec<f32> = probs.iter().map(|p| sample_index(p, rng) as f32).collect();
        let n = acts.len();
        Tensor::from_vec(acts, n, &Device::Cpu)
    }

    // log pi(a|s) = [log softmax(logits)]_a
    fn log_prob(&self, act: &Tensor) -> Result<Tensor> {
        let idx = act.flatten_all()?.to_dtype(DType::U32)?.unsqueeze(1)?;
        self.logp_all.gather(&idx, 1)?.squeeze(1)
    }

    // H = - sum_a p(a) log p(a)
    fn entropy(&self) -> Result<Tensor> {
        (self.logp_all.exp()? * &self.logp_all)?
            .sum(D::Minus1)?
            .neg()
    }

    fn mode(&self) -> Result<Tensor> {
        self.logits.argmax(D::Minus1)?.to_dtype(DType::F32)
    }

    fn params(&self) -> Option<DistParams> {
        Some(DistParams::Categorical {
            logp_all: self.logp_all.clone(),
        })
    }
}

/// Diagonal Gaussian N(mu, diag(exp(log_std)^2)); `log_std` is `[act_dim]` or `[batch, act_dim]`.
pub struct DiagGaussian {
    pub mu: Tensor,
    pub log_std: Tensor,
}

impl DiagGaussian {
    pub fn new(mu: Tensor, log_std: Tensor) -> DiagGaussian {
        DiagGaussian { mu, log_std }
    }
}

/// log N(x; mu, exp(log_std)) summed over the last axis:
/// -1/2 ( sum_i ((x_i - mu_i)/sigma_i)^2 + 2 log sigma_i ) - k/2 log 2 pi
pub fn gaussian_log_prob(x: &Tensor, mu: &Tensor, log_std: &Tensor) -> Result<Tensor> {
    let z = x.broadcast_sub(mu)?.broadcast_div(&log_std.exp()?)?;
    let per_dim = (z.sqr()? * -0.5)?.broadcast_sub(log_std)?;
    let k = x.dim(D::Minus1)? as f64;
    per_dim.sum(D::Minus1)?.affine(1.0, -0.5 * k * LOG_2PI)
}

impl Distribution for DiagGaussian {
    // a = mu + sigma * z, z ~ N(0, I)
    fn sample(&self, rng: &mut dyn RngCore) -> Result<Tensor> {
        let z = standard_normal(self.mu.dims(), rng)?;
        self.mu
            .broadcast_add(&z.broadcast_mul(&self.log_std.exp()?)?)
    }

    fn log_prob(&self, act: &Tensor) -> Result<Tensor> {
        gaussian_log_prob(act, &self.mu, &self.log_std)
    }

    // H = sum_i (1/2 + 1/2 log 2 pi + log sigma_i)
    fn entropy(&self) -> Result<Tensor> {
        let per_dim = self
            .log_std
            .broadcast_as(self.mu.shape())?
            .affine(1.0, 0.5 + 0.5 * LOG_2PI)?;
        per_dim.sum(D::Minus1)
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

pub const LOG_STD_MIN: f64 = -20.0;
pub const LOG_STD_MAX: f64 = 2.0;

/// SAC's policy: u ~ N(mu, sigma), a = act_limit * tanh(u).
pub struct SquashedGaussian {
    pub mu: Tensor,
    pub log_std: Tensor,
    pub act_limit: f64,
}

impl SquashedGaussian {
    /// `log_std` is clamped to [LOG_STD_MIN, LOG_STD_MAX].
    pub fn new(mu: Tensor, log_std: Tensor, act_limit: f64) -> Result<SquashedGaussian> {
        let log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)?;
        Ok(SquashedGaussian {
            mu,
            log_std,
            act_limit,
        })
    }

    /// Reparameterised sample with its log-probability, given the noise `eps` ~ N(0, I):
    /// u = mu + sigma eps, a = act_limit tanh(u),
    /// log pi(a|s) = log N(u; mu, sigma) - sum_i 2 (log 2 - u_i - softplus(-2 u_i)).
    /// (The correction is log(1 - tanh(u)^2) in a numerically stable form.)
    pub fn rsample_with_noise(&self, eps: &Tensor) -> Result<(Tensor, Tensor)> {
        let u = (&self.mu + eps.mul(&self.log_std.exp()?)?)?;
        let logp_u = gaussian_log_prob(&u, &self.mu, &self.log_std)?;
        let corr =
            (u.affine(-1.0, std::f64::consts::LN_2)? - super::act::softplus(&(&u * -2.0)?)?)?;
        let logp = (logp_u - (corr * 2.0)?.sum(D::Minus1)?)?;
        let a = (super::act::tanh(&u)? * self.act_limit)?;
        Ok((a, logp))
    }

    pub fn rsample(&self, rng: &mut dyn RngCore) -> Result<(Tensor, Tensor)> {
        let eps = standard_normal(self.mu.dims(), rng)?;
        self.rsample_with_noise(&eps)
    }

    /// The deterministic action act_limit * tanh(mu), used at test time.
    pub fn mean_action(&self) -> Result<Tensor> {
        super::act::tanh(&self.mu)? * self.act_limit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn t2(v: &[&[f32]]) -> Tensor {
        Tensor::new(
            v.iter().map(|r| r.to_vec()).collect::<Vec<_>>(),
            &Device::Cpu,
        )
        .unwrap()
    }

    #[test]
    fn gaussian_log_prob_by_hand() {
        // x = mu: log N = -log sigma - 1/2 log 2pi per dimension.
        let x = t2(&[&[0.5, -1.0]]);
        let ls = Tensor::new(&[0.3f32, -0.2], &Device::Cpu).unwrap();
        let lp = gaussian_log_prob(&x, &x, &ls)
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let want = -(0.3 - 0.2) - LOG_2PI;
        assert!((lp[0] as f64 - want).abs() < 1e-6);
        // One dimension, one sigma away: -1/2 - log sigma - 1/2 log 2 pi.
        let x = t2(&[&[1.0]]);
        let mu = t2(&[&[0.0]]);
        let ls = Tensor::new(&[0f32], &Device::Cpu).unwrap();
        let lp = gaussian_log_prob(&x, &mu, &ls)
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!((lp[0] as f64 - (-0.5 - 0.5 * LOG_2PI)).abs() < 1e-6);
    }

    #[test]
    fn categorical_log_prob_and_entropy() {
        let logits = t2(&[&[0.0, 0.0], &[1.0, 0.0]]);
        let d = Categorical::new(logits).unwrap();
        let lp = d
            .log_prob(&Tensor::new(&[1f32, 0.0], &Device::Cpu).unwrap())
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert!((lp[0] - 0.5f32.ln()).abs() < 1e-6);
        let p0 = (1f32.exp()) / (1f32.exp() + 1.0);
        assert!((lp[1] - p0.ln()).abs() < 1e-6);
        let h = d.entropy().unwrap().to_vec1::<f32>().unwrap();
        assert!((h[0] - 2f32.ln()).abs() < 1e-6);
    }

    #[test]
    fn categorical_samples_follow_probabilities() {
        let d = Categorical::new(t2(&[&[0.0, 2f32.ln()]])).unwrap(); // p = (1/3, 2/3)
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut ones = 0;
        for _ in 0..3000 {
            ones += d.sample(&mut rng).unwrap().to_vec1::<f32>().unwrap()[0] as usize;
        }
        assert!((ones as f64 / 3000.0 - 2.0 / 3.0).abs() < 0.03, "{ones}");
    }

    #[test]
    fn squashed_log_prob_matches_change_of_variables() {
        // log pi(a) = log N(u) - sum log(1 - tanh(u)^2), checked against the direct formula.
        let mu = t2(&[&[0.2, -0.4]]);
        let ls = t2(&[&[-0.3, 0.1]]);
        let eps = t2(&[&[0.7, -1.3]]);
        let d = SquashedGaussian::new(mu.clone(), ls.clone(), 2.0).unwrap();
        let (a, lp) = d.rsample_with_noise(&eps).unwrap();
        let u: Vec<f64> = [0.2 + 0.7 * (-0.3f64).exp(), -0.4 - 1.3 * 0.1f64.exp()].to_vec();
        let mut want = 0.0;
        for (i, ui) in u.iter().enumerate() {
            let (m, l, e) = ([0.2, -0.4][i], [-0.3, 0.1][i], [0.7, -1.3][i]);
            let _ = m;
            want += -0.5 * e * e - l - 0.5 * LOG_2PI - (1.0 - ui.tanh().powi(2)).ln();
        }
        let lp = lp.to_vec1::<f32>().unwrap()[0] as f64;
        assert!((lp - want).abs() < 1e-4, "{lp} vs {want}");
        let a = a.to_vec2::<f32>().unwrap();
        assert!((a[0][0] as f64 - 2.0 * u[0].tanh()).abs() < 1e-5);
    }

    #[test]
    fn squashed_log_std_is_clamped() {
        let d = SquashedGaussian::new(t2(&[&[0.0]]), t2(&[&[-50.0]]), 1.0).unwrap();
        assert_eq!(d.log_std.to_vec2::<f32>().unwrap()[0][0], -20.0);
    }
}
