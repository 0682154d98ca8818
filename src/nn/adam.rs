//! Adam (Kingma & Ba, 2014) over a [`ParamSet`]'s flat parameter vector.
//!
//! m <- b1 m + (1 - b1) g,  v <- b2 v + (1 - b2) g^2,
//! theta <- theta - lr * m_hat / (sqrt(v_hat) + eps),  m_hat = m / (1 - b1^t), v_hat = v / (1 - b2^t).
//!
//! Written over flat vectors rather than with candle-nn's optimiser so that its state can be saved
//! in a checkpoint and the gradient can be averaged across workers before the step.

use serde::{Deserialize, Serialize};

use super::ParamSet;

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Adam {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub t: u64,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl Adam {
    /// PyTorch's defaults: betas (0.9, 0.999), eps 1e-8.
    pub fn new(params: &ParamSet, lr: f64) -> Adam {
        let n = params.numel();
        Adam { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, t: 0, m: vec![0.0; n], v: vec![0.0; n] }
    }

    /// One step of gradient *descent* on `params` with gradient `grad`.
    pub fn step(&mut self, params: &ParamSet, grad: &[f32]) -> candle_core::Result<()> {
        let mut theta = params.flat()?;
        self.step_flat(&mut theta, grad);
        params.set_flat(&theta)
    }

    pub fn step_flat(&mut self, theta: &mut [f32], grad: &[f32]) {
        self.t += 1;
        let (b1, b2) = (self.beta1 as f32, self.beta2 as f32);
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        let step = (self.lr / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let eps = self.eps as f32;
        for i in 0..theta.len() {
            let g = grad[i];
            self.m[i] = b1 * self.m[i] + (1.0 - b1) * g;
            self.v[i] = b2 * self.v[i] + (1.0 - b2) * g * g;
            theta[i] -= step * self.m[i] / (self.v[i].sqrt() / bc2_sqrt + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_step_moves_each_weight_by_lr() {
        // With bias correction the first Adam step is lr * sign(g) (up to eps).
        let mut ps = ParamSet::new();
        ps.add("w", vec![1.0, -2.0, 0.5], &[3]).unwrap();
        let mut opt = Adam::new(&ps, 0.1);
        opt.step(&ps, &[3.0, -0.01, 0.0]).unwrap();
        let th = ps.flat().unwrap();
        assert!((th[0] - 0.9).abs() < 1e-6);
        assert!((th[1] + 1.9).abs() < 1e-5);
        assert!((th[2] - 0.5).abs() < 1e-7);
    }

    #[test]
    fn minimises_a_quadratic() {
        let mut ps = ParamSet::new();
        ps.add("w", vec![5.0, -3.0], &[2]).unwrap();
        let mut opt = Adam::new(&ps, 0.05);
        for _ in 0..2000 {
            let th = ps.flat().unwrap();
            let g: Vec<f32> = th.iter().map(|x| 2.0 * (x - 1.0)).collect();
            opt.step(&ps, &g).unwrap();
        }
        for x in ps.flat().unwrap() {
            assert!((x - 1.0).abs() < 1e-2, "{x}");
        }
    }
}
