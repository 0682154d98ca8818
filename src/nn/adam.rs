//! Adam (Kingma & Ba, 2014) over a [`ParamSet`]'s flat parameter vector.
//!
//! m <- b1 m + (1 - b1) g,  v <- b2 v + (1 - b2) g^2,
//! theta <- theta - lr * m_hat / (sqrt(v_hat) + eps),  m_hat = m / (1 - b1^t), v_hat = v / (1 - b2^t).
//!
//! Written over flat vectors rather than with candle-nn's optimiser so that its state can be saved
//! in a checkpoint and the gradient can be averaged across workers before the step.

use std::cell::RefCell;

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
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            t: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// One step of gradient *descent* on `params` with gradient `grad`, written into the
    /// parameters' storage in place (the same values as [`Adam::step_flat`] on `params.flat()`).
    pub fn step(&mut self, params: &ParamSet, grad: &[f32]) -> candle_core::Result<()> {
        if grad.len() != self.m.len() || params.numel() != self.m.len() {
            candle_core::bail!(
                "adam: {} gradient values for {} parameters, the optimizer has {}",
                grad.len(),
                params.numel(),
                self.m.len()
            );
        }
        let k = self.next_coefficients();
        let mut at = 0;
        for var in params.vars() {
            let n = var.elem_count();
            let op = InPlaceStep {
                k,
                m: RefCell::new(&mut self.m[at..at + n]),
                v: RefCell::new(&mut self.v[at..at + n]),
                g: &grad[at..at + n],
            };
            var.as_tensor().inplace_op1(&op)?;
            at += n;
        }
        Ok(())
    }

    pub fn step_flat(&mut self, theta: &mut [f32], grad: &[f32]) {
        let k = self.next_coefficients();
        step_slice(k, theta, &mut self.m, &mut self.v, grad);
    }

    /// Count the step and return its bias-corrected coefficients.
    fn next_coefficients(&mut self) -> Coefficients {
        self.t += 1;
        let bc1 = 1.0 - self.beta1.powi(self.t as i32);
        let bc2 = 1.0 - self.beta2.powi(self.t as i32);
        Coefficients {
            b1: self.beta1 as f32,
            b2: self.beta2 as f32,
            step: (self.lr / bc1) as f32,
            bc2_sqrt: bc2.sqrt() as f32,
            eps: self.eps as f32,
        }
    }
}

#[derive(Clone, Copy)]
struct Coefficients {
    b1: f32,
    b2: f32,
    step: f32,
    bc2_sqrt: f32,
    eps: f32,
}

/// The update of one stretch of parameters (iterators, so that the loop vectorises; with
/// AVX-512 when the CPU has it, for the square roots and divisions). Element-wise, with no
/// multiply fused into an add and IEEE-exact square roots and divisions, so both paths give
/// the same bits (deterministic mode needs nothing more here).
fn step_slice(k: Coefficients, theta: &mut [f32], m: &mut [f32], v: &mut [f32], grad: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    if super::det::simd_path() == super::det::SimdPath::Avx512 {
        // SAFETY: the CPU supports the feature the function is compiled for.
        unsafe { step_slice_avx512(k, theta, m, v, grad) };
        return;
    }
    step_slice_portable(k, theta, m, v, grad)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn step_slice_avx512(
    k: Coefficients,
    theta: &mut [f32],
    m: &mut [f32],
    v: &mut [f32],
    grad: &[f32],
) {
    step_slice_portable(k, theta, m, v, grad)
}

#[inline(always)]
fn step_slice_portable(
    k: Coefficients,
    theta: &mut [f32],
    m: &mut [f32],
    v: &mut [f32],
    grad: &[f32],
) {
    for (((th, m), v), &g) in theta
        .iter_mut()
        .zip(m.iter_mut())
        .zip(v.iter_mut())
        .zip(grad)
    {
        *m = k.b1 * *m + (1.0 - k.b1) * g;
        *v = k.b2 * *v + (1.0 - k.b2) * g * g;
        *th -= k.step * *m / (v.sqrt() / k.bc2_sqrt + k.eps);
    }
}

/// [`step_slice`] on one parameter tensor's storage.
struct InPlaceStep<'a> {
    k: Coefficients,
    m: RefCell<&'a mut [f32]>,
    v: RefCell<&'a mut [f32]>,
    g: &'a [f32],
}

impl candle_core::InplaceOp1 for InPlaceStep<'_> {
    fn name(&self) -> &'static str {
        "adam-step"
    }

    fn cpu_fwd(
        &self,
        storage: &mut candle_core::CpuStorage,
        layout: &candle_core::Layout,
    ) -> candle_core::Result<()> {
        let candle_core::CpuStorage::F32(data) = storage else {
            candle_core::bail!("adam: parameters must be f32")
        };
        let Some((start, end)) = layout.contiguous_offsets() else {
            candle_core::bail!("adam: parameters must be contiguous")
        };
        let (mut m, mut v) = (self.m.borrow_mut(), self.v.borrow_mut());
        if end - start != self.g.len() {
            candle_core::bail!(
                "adam: a parameter of {} values got {} gradient values",
                end - start,
                self.g.len()
            );
        }
        step_slice(self.k, &mut data[start..end], &mut m, &mut v, self.g);
        Ok(())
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
    fn in_place_step_equals_the_flat_step() {
        let mut ps = ParamSet::new();
        ps.add("a", vec![0.5, -1.0, 2.0, 0.0], &[2, 2]).unwrap();
        ps.add("b", vec![3.0, 1e-3], &[2]).unwrap();
        let (mut opt, mut flat_opt) = (Adam::new(&ps, 0.01), Adam::new(&ps, 0.01));
        let mut theta = ps.flat().unwrap();
        for k in 0..5 {
            let g: Vec<f32> = (0..6).map(|i| ((i * 7 + k * 3) % 5) as f32 - 2.0).collect();
            opt.step(&ps, &g).unwrap();
            flat_opt.step_flat(&mut theta, &g);
            assert_eq!(ps.flat().unwrap(), theta);
        }
        assert_eq!((opt.m, opt.v, opt.t), (flat_opt.m, flat_opt.v, flat_opt.t));
        assert!(Adam::new(&ps, 0.1).step(&ps, &[0.0; 5]).is_err());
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
