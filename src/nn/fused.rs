//! The whole MLP as one autodiff operation, forward and backward written by hand.
//!
//! Composed from candle's primitive ops, a batch-4000 MLP step allocates and accumulates a
//! gradient tensor for every intermediate result; with small layers that bookkeeping costs more
//! than the matrix products. This op keeps every layer's output a_j from the forward pass and runs
//! backpropagation directly:
//!
//!   forward:  z_{j+1} = a_j W_j + b_j,   a_{j+1} = f(z_{j+1})        (a_0 = x)
//!   backward: d_{j+1} = dL/da_{j+1} * f'(z_{j+1}),
//!             dL/dW_j = a_j^T d_{j+1},   dL/db_j = sum over rows of d_{j+1},
//!             dL/da_j = d_{j+1} W_j^T
//!
//! f' is computed from the layer's output a = f(z) for every supported activation (tanh:
//! 1 - a^2; relu: [a > 0]; sigmoid: a(1 - a); elu: a + 1 below 0; softplus: 1 - e^{-a}), so
//! only outputs are kept. The parameters of all layers live in one flat vector, layer by layer
//! (W_j row-major [in, out], then b_j). Tests compare both passes with the same network built from
//! candle's ops and with central finite differences.

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};
use gemm::{gemm, Parallelism};

use super::act::{bias_tanh_in_place, tanh_in_place};
use super::Activation;

/// Offsets of each layer's W and b in the flat parameter vector.
pub fn layer_offsets(sizes: &[usize]) -> Vec<(usize, usize)> {
    let mut at = 0;
    sizes
        .windows(2)
        .map(|w| {
            let (wo, bo) = (at, at + w[0] * w[1]);
            at = bo + w[1];
            (wo, bo)
        })
        .collect()
}

pub fn num_params(sizes: &[usize]) -> usize {
    sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
}

pub struct MlpOp {
    pub sizes: Vec<usize>,
    pub activation: Activation,
    pub output_activation: Activation,
    /// a_1 .. a_L from the forward pass, for the backward pass.
    outputs: Mutex<Vec<Vec<f32>>>,
}

impl MlpOp {
    pub fn new(sizes: Vec<usize>, activation: Activation, output_activation: Activation) -> MlpOp {
        MlpOp {
            sizes,
            activation,
            output_activation,
            outputs: Mutex::new(Vec::new()),
        }
    }

    fn act_of(&self, layer: usize) -> Activation {
        if layer + 2 == self.sizes.len() {
            self.output_activation
        } else {
            self.activation
        }
    }
}

pub(crate) fn apply_act(act: Activation, z: &mut [f32]) {
    match act {
        Activation::Identity => {}
        Activation::Tanh => tanh_in_place(z),
        Activation::Relu => z.iter_mut().for_each(|v| *v = v.max(0.0)),
        Activation::LeakyRelu => z
            .iter_mut()
            .for_each(|v| *v = if *v > 0.0 { *v } else { 0.01 * *v }),
        Activation::Sigmoid => z.iter_mut().for_each(|v| *v = 1.0 / (1.0 + (-*v).exp())),
        Activation::Elu => z
            .iter_mut()
            .for_each(|v| *v = if *v > 0.0 { *v } else { v.exp_m1() }),
        Activation::Softplus => z
            .iter_mut()
            .for_each(|v| *v = v.max(0.0) + (-v.abs()).exp().ln_1p()),
    }
}

/// d <- d * f'(z), with f'(z) expressed through a = f(z).
/// db += the column sums of d ([rows, db.len()]), compiled for AVX2 where the CPU has it (the
/// same additions in the same order either way).
fn column_sums(db: &mut [f32], d: &[f32]) {
    #[inline(always)]
    fn sums(db: &mut [f32], d: &[f32]) {
        for row in d.chunks_exact(db.len()) {
            for (s, g) in db.iter_mut().zip(row) {
                *s += g;
            }
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn sums_avx2(db: &mut [f32], d: &[f32]) {
        sums(db, d)
    }
    if db.is_empty() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if super::det::simd_path() >= super::det::SimdPath::Avx2 {
        // SAFETY: the CPU supports the feature the function is compiled for.
        return unsafe { sums_avx2(db, d) };
    }
    sums(db, d)
}

/// d *= act'(z), from the layer's output a = act(z); compiled for AVX2 where the CPU has it
/// (element-wise, so the result is the same either way).
fn mul_act_grad(act: Activation, a: &[f32], d: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn avx2(act: Activation, a: &[f32], d: &mut [f32]) {
        mul_act_grad_portable(act, a, d)
    }
    #[cfg(target_arch = "x86_64")]
    if super::det::simd_path() >= super::det::SimdPath::Avx2 {
        // SAFETY: the CPU supports the feature the function is compiled for.
        return unsafe { avx2(act, a, d) };
    }
    mul_act_grad_portable(act, a, d)
}

#[inline(always)]
fn mul_act_grad_portable(act: Activation, a: &[f32], d: &mut [f32]) {
    let zip = d.iter_mut().zip(a);
    match act {
        Activation::Identity => {}
        Activation::Tanh => zip.for_each(|(g, a)| *g *= 1.0 - a * a),
        Activation::Relu => zip.for_each(|(g, a)| *g = if *a > 0.0 { *g } else { 0.0 }),
        Activation::LeakyRelu => zip.for_each(|(g, a)| *g *= if *a > 0.0 { 1.0 } else { 0.01 }),
        Activation::Sigmoid => zip.for_each(|(g, a)| *g *= a * (1.0 - a)),
        Activation::Elu => zip.for_each(|(g, a)| *g *= if *a > 0.0 { 1.0 } else { a + 1.0 }),
        Activation::Softplus => zip.for_each(|(g, a)| *g *= -(-a).exp_m1()),
    }
}

/// dst[m, n] = (acc ? dst : 0) + lhs[m, k] * rhs[k, n], all row-major unless transposed.
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul(
    dst: &mut [f32],
    acc: bool,
    lhs: &[f32],
    lhs_t: bool,
    rhs: &[f32],
    rhs_t: bool,
    m: usize,
    n: usize,
    k: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !acc {
            dst.iter_mut().for_each(|v| *v = 0.0);
        }
        return;
    }
    assert!(dst.len() >= m * n, "fused mlp: matrix sizes");
    if super::det::deterministic() {
        return super::det::matmul(dst, acc, lhs, lhs_t, rhs, rhs_t, m, n, k);
    }
    // SAFETY: dst holds m*n elements (checked above; gemm_into checks lhs and rhs).
    unsafe { gemm_into(dst.as_mut_ptr(), acc, lhs, lhs_t, rhs, rhs_t, m, n, k) }
}

/// lhs [m, k] times rhs [k, n] (either given transposed) into a new vector: the product writes
/// every element and reads none, so the vector needs no zeroing first.
#[allow(clippy::too_many_arguments)]
fn matmul_new(
    lhs: &[f32],
    lhs_t: bool,
    rhs: &[f32],
    rhs_t: bool,
    m: usize,
    n: usize,
    k: usize,
) -> Vec<f32> {
    if m == 0 || n == 0 || k == 0 {
        return vec![0f32; m * n];
    }
    if super::det::deterministic() {
        let mut dst = vec![0f32; m * n];
        super::det::matmul(&mut dst, false, lhs, lhs_t, rhs, rhs_t, m, n, k);
        return dst;
    }
    let mut dst: Vec<f32> = Vec::with_capacity(m * n);
    // SAFETY: dst has room for m*n elements and, with read_dst = false, gemm writes each of
    // them without reading any, so all m*n are initialised before `set_len`.
    unsafe {
        gemm_into(
            dst.spare_capacity_mut().as_mut_ptr().cast::<f32>(),
            false,
            lhs,
            lhs_t,
            rhs,
            rhs_t,
            m,
            n,
            k,
        );
        dst.set_len(m * n);
    }
    dst
}

/// The one call into gemm: dst (row-major [m, n], written through `dst`) = (read_dst ? dst : 0)
/// + lhs * rhs, with lhs an [m, k] and rhs a [k, n] matrix, each row-major or given transposed.
///
/// # Safety
/// `dst` must be valid for m*n writes (and reads when `read_dst`); m, n, k > 0.
#[allow(clippy::too_many_arguments)]
unsafe fn gemm_into(
    dst: *mut f32,
    read_dst: bool,
    lhs: &[f32],
    lhs_t: bool,
    rhs: &[f32],
    rhs_t: bool,
    m: usize,
    n: usize,
    k: usize,
) {
    assert!(
        lhs.len() >= m * k && rhs.len() >= k * n,
        "fused mlp: matrix sizes"
    );
    // Strides (column, row) of lhs as an [m, k] matrix and rhs as a [k, n] matrix.
    let (lcs, lrs) = if lhs_t {
        (m as isize, 1)
    } else {
        (1, k as isize)
    };
    let (rcs, rrs) = if rhs_t {
        (k as isize, 1)
    } else {
        (1, n as isize)
    };
    // SAFETY: the caller vouches for dst; lhs and rhs hold m*k and k*n elements with these
    // strides (checked above).
    unsafe {
        gemm(
            m,
            n,
            k,
            dst,
            1,
            n as isize,
            read_dst,
            lhs.as_ptr(),
            lcs,
            lrs,
            rhs.as_ptr(),
            rcs,
            rrs,
            if read_dst { 1.0 } else { 0.0 },
            1.0,
            false,
            false,
            false,
            Parallelism::None,
        )
    }
}

/// a = act(z + b) for z of shape [rows, b.len()].
fn bias_act(act: Activation, z: &mut [f32], b: &[f32]) {
    if act == Activation::Tanh {
        return bias_tanh_in_place(z, b);
    }
    for row in z.chunks_exact_mut(b.len().max(1)) {
        for (v, bi) in row.iter_mut().zip(b) {
            *v += bi;
        }
    }
    apply_act(act, z);
}

fn contiguous<'a>(s: &'a CpuStorage, l: &Layout, what: &str) -> Result<&'a [f32]> {
    let CpuStorage::F32(v) = s else {
        candle_core::bail!("fused mlp: {what} must be f32")
    };
    let Some((a, b)) = l.contiguous_offsets() else {
        candle_core::bail!("fused mlp: {what} must be contiguous")
    };
    Ok(&v[a..b])
}

impl CustomOp2 for MlpOp {
    fn name(&self) -> &'static str {
        "fused-mlp"
    }

    fn cpu_fwd(
        &self,
        xs: &CpuStorage,
        xl: &Layout,
        ps: &CpuStorage,
        pl: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let x = contiguous(xs, xl, "input")?;
        let p = contiguous(ps, pl, "parameters")?;
        let n0 = self.sizes[0];
        let dims = xl.dims();
        if dims.len() != 2 || dims[1] != n0 {
            candle_core::bail!(
                "fused mlp: input of shape {dims:?}, the network takes [batch, {n0}]"
            );
        }
        if p.len() != num_params(&self.sizes) {
            candle_core::bail!(
                "fused mlp: {} parameters, sizes {:?} need {}",
                p.len(),
                self.sizes,
                num_params(&self.sizes)
            );
        }
        let batch = dims[0];
        let mut outputs: Vec<Vec<f32>> = Vec::with_capacity(self.sizes.len() - 1);
        for (j, (wo, bo)) in layer_offsets(&self.sizes).into_iter().enumerate() {
            let (fan_in, fan_out) = (self.sizes[j], self.sizes[j + 1]);
            let a_prev: &[f32] = if j == 0 { x } else { outputs[j - 1].as_slice() };
            // z = a_prev W, then a = act(z + b) in one pass.
            let mut z = matmul_new(a_prev, false, &p[wo..bo], false, batch, fan_out, fan_in);
            bias_act(self.act_of(j), &mut z, &p[bo..bo + fan_out]);
            outputs.push(z);
        }
        let y = outputs.last().cloned().unwrap_or_default();
        let out_dim = *self.sizes.last().unwrap_or(&0);
        if let Ok(mut cache) = self.outputs.lock() {
            *cache = outputs;
        }
        Ok((CpuStorage::F32(y), Shape::from((batch, out_dim))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        params: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let outputs = self
            .outputs
            .lock()
            .map_err(|_| candle_core::Error::Msg("fused mlp: poisoned cache".into()))?;
        // Read x and the parameters where they are stored, without copies.
        let (x, params) = (x.contiguous()?, params.contiguous()?);
        let (xs, xl) = x.storage_and_layout();
        let (ps, pl) = params.storage_and_layout();
        let (candle_core::Storage::Cpu(xs), candle_core::Storage::Cpu(ps)) = (&*xs, &*ps) else {
            candle_core::bail!("fused mlp: tensors must be on the CPU")
        };
        let (xv, pv) = (
            contiguous(xs, xl, "input")?,
            contiguous(ps, pl, "parameters")?,
        );
        let mut d = grad_res.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let batch = x.dims()[0];
        let offsets = layer_offsets(&self.sizes);
        // Only what autodiff can use: no dL/dparams for constant (detached) parameters, as in
        // `Mlp::forward_frozen`, and no dL/dx for a constant input (a batch of data).
        let (need_dp, need_dx) = (params.track_op(), x.track_op());
        let mut dp = vec![0f32; if need_dp { pv.len() } else { 0 }];
        let layers = self.sizes.len() - 1;
        for j in (0..layers).rev() {
            let (fan_in, fan_out) = (self.sizes[j], self.sizes[j + 1]);
            let (wo, bo) = offsets[j];
            mul_act_grad(self.act_of(j), &outputs[j], &mut d);
            let a_prev: &[f32] = if j == 0 {
                xv
            } else {
                outputs[j - 1].as_slice()
            };
            if need_dp {
                // dW = a_prev^T d, db = column sums of d.
                matmul(
                    &mut dp[wo..bo],
                    false,
                    a_prev,
                    true,
                    &d,
                    false,
                    fan_in,
                    fan_out,
                    batch,
                );
                column_sums(&mut dp[bo..bo + fan_out], &d);
            }
            if j == 0 && !need_dx {
                break;
            }
            // dL/da_prev = d W^T.
            d = matmul_new(&d, false, &pv[wo..bo], true, batch, fan_in, fan_out);
        }
        let dx = if need_dx {
            Some(Tensor::from_vec(d, x.shape(), x.device())?)
        } else {
            None
        };
        let dparams = if need_dp {
            Some(Tensor::from_vec(dp, params.shape(), params.device())?)
        } else {
            None
        };
        Ok((dx, dparams))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{seeded_rng, Mlp, ParamSet};
    use candle_core::{Device, Var};

    fn check(act: Activation, out: Activation) {
        let mut ps = ParamSet::new();
        let mut rng = seeded_rng(1);
        let mlp = Mlp::new(&mut ps, "m", &[3, 5, 4, 2], act, out, &mut rng).unwrap();
        let xv: Vec<f32> = (0..18).map(|i| ((i * 7 % 13) as f32 - 6.0) / 3.0).collect();
        let x =
            Var::from_tensor(&Tensor::from_vec(xv.clone(), (6, 3), &Device::Cpu).unwrap()).unwrap();
        let w = Tensor::from_vec(
            (0..12).map(|i| (i % 5) as f32 - 2.0).collect::<Vec<f32>>(),
            (6, 2),
            &Device::Cpu,
        )
        .unwrap();
        let loss = |y: Tensor| (y * &w).unwrap().sum_all().unwrap();

        // Same values and gradients as candle's own ops.
        let fused = loss(mlp.forward(x.as_tensor()).unwrap());
        let plain = loss(mlp.forward_unfused(x.as_tensor()).unwrap());
        let (fv, pv) = (
            fused.to_scalar::<f32>().unwrap(),
            plain.to_scalar::<f32>().unwrap(),
        );
        assert!(
            (fv - pv).abs() < 1e-4 * (1.0 + pv.abs()),
            "{act}: {fv} vs {pv}"
        );
        let gf = fused.backward().unwrap();
        let gp = plain.backward().unwrap();
        let (dpf, dpp) = (ps.flat_grad(&gf).unwrap(), ps.flat_grad(&gp).unwrap());
        for (a, b) in dpf.iter().zip(&dpp) {
            assert!(
                (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                "{act}: dparam {a} vs {b}"
            );
        }
        let dxf = gf
            .get(x.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let dxp = gp
            .get(x.as_tensor())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        for (a, b) in dxf.iter().zip(&dxp) {
            assert!(
                (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                "{act}: dx {a} vs {b}"
            );
        }

        // Central finite differences on every parameter.
        let theta = ps.flat().unwrap();
        let h = 1e-2f32;
        let eval = |t: &[f32]| -> f64 {
            ps.set_flat(t).unwrap();
            loss(mlp.forward(x.as_tensor()).unwrap())
                .to_scalar::<f32>()
                .unwrap() as f64
        };
        for i in 0..theta.len() {
            let mut p = theta.clone();
            let mut m = theta.clone();
            p[i] += h;
            m[i] -= h;
            let fd = (eval(&p) - eval(&m)) / (2.0 * h as f64);
            assert!(
                (fd - dpf[i] as f64).abs() < 5e-3 * (1.0 + fd.abs()),
                "{act}: param {i}: fd {fd} vs {}",
                dpf[i]
            );
        }
        ps.set_flat(&theta).unwrap();
    }

    #[test]
    fn frozen_forward_gives_input_gradients_only() {
        let mut ps = ParamSet::new();
        let mlp = Mlp::new(
            &mut ps,
            "m",
            &[3, 5, 2],
            Activation::Relu,
            Activation::Tanh,
            &mut seeded_rng(2),
        )
        .unwrap();
        let xv: Vec<f32> = (0..12).map(|i| ((i * 5 % 7) as f32 - 3.0) / 2.0).collect();
        let x =
            Var::from_tensor(&Tensor::from_vec(xv.clone(), (4, 3), &Device::Cpu).unwrap()).unwrap();
        let live = mlp.forward(x.as_tensor()).unwrap().sum_all().unwrap();
        let frozen = mlp
            .forward_frozen(x.as_tensor())
            .unwrap()
            .sum_all()
            .unwrap();
        assert_eq!(
            live.to_scalar::<f32>().unwrap(),
            frozen.to_scalar::<f32>().unwrap()
        );
        let (gl, gf) = (live.backward().unwrap(), frozen.backward().unwrap());
        let dx = |g: &candle_core::backprop::GradStore| {
            g.get(x.as_tensor())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        assert_eq!(dx(&gl), dx(&gf));
        assert!(gl.get(mlp.params.as_tensor()).is_some());
        assert!(gf.get(mlp.params.as_tensor()).is_none());
        // A constant input gets no gradient; the parameters still do.
        let data = Tensor::from_vec(xv, (4, 3), &Device::Cpu).unwrap();
        let g = mlp
            .forward(&data)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        assert!(g.get(&data).is_none());
        assert_eq!(ps.flat_grad(&g).unwrap(), ps.flat_grad(&gl).unwrap());
    }

    #[test]
    fn fused_mlp_matches_candle_and_finite_differences() {
        check(Activation::Tanh, Activation::Identity);
        check(Activation::Relu, Activation::Tanh);
        check(Activation::Elu, Activation::Identity);
        check(Activation::Sigmoid, Activation::Softplus);
        check(Activation::LeakyRelu, Activation::Identity);
    }
}
