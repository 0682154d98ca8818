//! Multi-layer perceptrons with sizes chosen at run time.

use candle_core::{Result, Tensor, Var};
use rand::Rng;

use super::{Activation, ParamSet};

/// y = x W + b, with W of shape [in, out].
#[derive(Clone)]
pub struct Linear {
    pub weight: Var,
    pub bias: Var,
}

impl Linear {
    /// PyTorch's default initialisation: W and b uniform in ±1/sqrt(fan_in).
    pub fn new(
        params: &mut ParamSet,
        name: &str,
        fan_in: usize,
        fan_out: usize,
        rng: &mut (impl Rng + ?Sized),
    ) -> Result<Linear> {
        let bound = 1.0 / (fan_in as f32).sqrt();
        let w: Vec<f32> = (0..fan_in * fan_out)
            .map(|_| rng.random_range(-bound..bound))
            .collect();
        let b: Vec<f32> = (0..fan_out)
            .map(|_| rng.random_range(-bound..bound))
            .collect();
        let weight = params.add(format!("{name}.weight"), w, &[fan_in, fan_out])?;
        let bias = params.add(format!("{name}.bias"), b, &[fan_out])?;
        Ok(Linear { weight, bias })
    }

    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let w = self.weight.as_tensor();
        if super::det::deterministic()
            && x.rank() == 2
            && x.dtype() == candle_core::DType::F32
            && x.device().is_cpu()
        {
            // candle's matmul picks its kernel by CPU; this one gives the same bits everywhere.
            let y = x.contiguous()?.apply_op2(&w.contiguous()?, DetMatmul)?;
            return add_bias(&y, self.bias.as_tensor());
        }
        add_bias(&x.matmul(w)?, self.bias.as_tensor())
    }

    pub fn in_dim(&self) -> usize {
        self.weight.dims()[0]
    }

    pub fn out_dim(&self) -> usize {
        self.weight.dims()[1]
    }
}

/// An MLP: affine layers with `activation` between them and `output_activation` after the last.
///
/// All weights live in one flat parameter (see [`super::fused`]): layer j's W_j ([in, out],
/// row-major) then b_j. `forward` runs the fused op; `forward_unfused` builds the same function
/// from candle's primitive ops (used by the tests, and for inputs the fused op does not take).
#[derive(Clone)]
pub struct Mlp {
    pub params: Var,
    sizes: Vec<usize>,
    pub activation: Activation,
    pub output_activation: Activation,
}

impl Mlp {
    /// `sizes` = [input, hidden..., output], as Spinning Up's `mlp(sizes, activation)`.
    /// Each layer is initialised as PyTorch's `nn.Linear`: W and b uniform in ±1/sqrt(fan_in).
    pub fn new(
        params: &mut ParamSet,
        name: &str,
        sizes: &[usize],
        activation: Activation,
        output_activation: Activation,
        rng: &mut (impl Rng + ?Sized),
    ) -> Result<Mlp> {
        if sizes.len() < 2 || sizes.contains(&0) {
            candle_core::bail!(
                "an MLP needs an input and an output size, all positive, got {sizes:?}"
            );
        }
        let mut flat = Vec::with_capacity(super::fused::num_params(sizes));
        for w in sizes.windows(2) {
            let bound = 1.0 / (w[0] as f32).sqrt();
            flat.extend((0..w[0] * w[1]).map(|_| rng.random_range(-bound..bound)));
            flat.extend((0..w[1]).map(|_| rng.random_range(-bound..bound)));
        }
        let n = flat.len();
        let var = params.add(name.to_string(), flat, &[n])?;
        Ok(Mlp {
            params: var,
            sizes: sizes.to_vec(),
            activation,
            output_activation,
        })
    }

    /// MLP(x) for x of shape [batch, input].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        if x.rank() != 2 || x.dtype() != candle_core::DType::F32 || !x.device().is_cpu() {
            return self.forward_unfused(x);
        }
        let op =
            super::fused::MlpOp::new(self.sizes.clone(), self.activation, self.output_activation);
        x.contiguous()?.apply_op2(self.params.as_tensor(), op)
    }

    /// MLP(x) with the parameters held constant: gradients flow to `x` only, and none are
    /// computed for the parameters (Spinning Up freezes the Q-networks this way, with
    /// `requires_grad = False`, during the policy step of DDPG, TD3 and SAC).
    pub fn forward_frozen(&self, x: &Tensor) -> Result<Tensor> {
        if x.rank() != 2 || x.dtype() != candle_core::DType::F32 || !x.device().is_cpu() {
            // Not the fused op's input: the parameters' gradients are computed, and unused.
            return self.forward(x);
        }
        let params = self.params.as_tensor().detach();
        let op =
            super::fused::MlpOp::new(self.sizes.clone(), self.activation, self.output_activation);
        x.contiguous()?.apply_op2(&params, op)
    }

    /// MLP(x) for one input row, without candle tensors or gradients: what acting in the
    /// environment needs once per step. The same layers and activation kernels as `forward`
    /// (sums may round differently in the last bit).
    pub fn forward_one(&self, x: &[f32]) -> Result<Vec<f32>> {
        if x.len() != self.sizes[0] {
            candle_core::bail!(
                "an MLP with input size {} got an observation of {} values",
                self.sizes[0],
                x.len()
            );
        }
        let (storage, layout) = self.params.as_tensor().storage_and_layout();
        let (candle_core::Storage::Cpu(candle_core::CpuStorage::F32(data)), Some((a, b))) =
            (&*storage, layout.contiguous_offsets())
        else {
            drop(storage);
            let row = Tensor::from_slice(x, (1, x.len()), &candle_core::Device::Cpu)?;
            return self.forward(&row)?.flatten_all()?.to_vec1::<f32>();
        };
        let p = &data[a..b];
        let offsets = super::fused::layer_offsets(&self.sizes);
        let last = offsets.len() - 1;
        let mut h = x.to_vec();
        for (j, (wo, bo)) in offsets.into_iter().enumerate() {
            let fan_out = self.sizes[j + 1];
            let mut z = p[bo..bo + fan_out].to_vec();
            layer_one(&mut z, &h, &p[wo..bo]);
            let act = if j < last {
                self.activation
            } else {
                self.output_activation
            };
            super::fused::apply_act(act, &mut z);
            h = z;
        }
        Ok(h)
    }

    /// The same function from candle's primitive ops.
    pub fn forward_unfused(&self, x: &Tensor) -> Result<Tensor> {
        let mut h = x.clone();
        let offsets = super::fused::layer_offsets(&self.sizes);
        let last = offsets.len() - 1;
        for (j, (wo, bo)) in offsets.into_iter().enumerate() {
            let (fan_in, fan_out) = (self.sizes[j], self.sizes[j + 1]);
            let w = self
                .params
                .as_tensor()
                .narrow(0, wo, fan_in * fan_out)?
                .reshape((fan_in, fan_out))?;
            let b = self.params.as_tensor().narrow(0, bo, fan_out)?;
            h = h.broadcast_matmul(&w)?.broadcast_add(&b)?;
            h = if j < last {
                self.activation.apply(&h)?
            } else {
                self.output_activation.apply(&h)?
            };
        }
        Ok(h)
    }

    /// [input, hidden..., output].
    pub fn sizes(&self) -> Vec<usize> {
        self.sizes.clone()
    }
}

/// z += h W for one row h and W of shape [h.len(), z.len()] (row-major): z = b + sum_i h_i W[i, :],
/// a row of W at a time, so the inner loop runs over contiguous memory. Compiled for AVX2 where
/// the CPU has it (the same multiplies and adds in the same order, so the same result).
fn layer_one(z: &mut [f32], h: &[f32], w: &[f32]) {
    #[inline(always)]
    fn rows(z: &mut [f32], h: &[f32], w: &[f32]) {
        for (hi, w_row) in h.iter().zip(w.chunks_exact(z.len())) {
            for (zj, wij) in z.iter_mut().zip(w_row) {
                *zj += hi * wij;
            }
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn rows_avx2(z: &mut [f32], h: &[f32], w: &[f32]) {
        rows(z, h, w)
    }
    if z.is_empty() {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if super::det::simd_path() >= super::det::SimdPath::Avx2 {
        // SAFETY: the CPU supports the feature the function is compiled for.
        return unsafe { rows_avx2(z, h, w) };
    }
    rows(z, h, w)
}

/// x + b for x of shape [batch, n] and b of shape [n].
///
/// candle's `broadcast_add` reduces the bias gradient with a strided sum over the batch, which
/// costs more than the matrix product itself at batch 4000; this op sums rows directly:
/// dL/db = sum over rows of dL/dy, dL/dx = dL/dy.
pub fn add_bias(x: &Tensor, b: &Tensor) -> Result<Tensor> {
    if x.rank() != 2 || x.dtype() != candle_core::DType::F32 {
        return x.broadcast_add(b);
    }
    x.apply_op2(b, BiasAdd)
}

struct BiasAdd;

impl candle_core::CustomOp2 for BiasAdd {
    fn name(&self) -> &'static str {
        "bias-add"
    }

    fn cpu_fwd(
        &self,
        s1: &candle_core::CpuStorage,
        l1: &candle_core::Layout,
        s2: &candle_core::CpuStorage,
        l2: &candle_core::Layout,
    ) -> Result<(candle_core::CpuStorage, candle_core::Shape)> {
        use candle_core::CpuStorage::F32;
        let (F32(x), F32(b)) = (s1, s2) else {
            candle_core::bail!("bias-add expects f32")
        };
        let (Some((xs, xe)), Some((bs, be))) = (l1.contiguous_offsets(), l2.contiguous_offsets())
        else {
            candle_core::bail!("bias-add expects contiguous inputs")
        };
        let (x, b) = (&x[xs..xe], &b[bs..be]);
        let n = b.len();
        if n == 0 || x.len() % n != 0 {
            candle_core::bail!(
                "bias-add: bias of {n} values does not fit rows of {:?}",
                l1.shape()
            );
        }
        let mut out = Vec::with_capacity(x.len());
        for row in x.chunks_exact(n) {
            out.extend(row.iter().zip(b).map(|(xi, bi)| xi + bi));
        }
        Ok((F32(out), l1.shape().clone()))
    }

    fn bwd(
        &self,
        _x: &Tensor,
        _b: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        Ok((
            Some(grad.clone()),
            Some(grad.contiguous()?.apply_op1_no_bwd(&SumRows)?),
        ))
    }
}

/// x W for x [m, k] and W [k, n] through [`super::det::matmul`], with its backward pass
/// dL/dx = g W^T, dL/dW = x^T g through the same kernel (deterministic mode's `Linear`).
struct DetMatmul;

fn f32_contiguous<'a>(
    s: &'a candle_core::CpuStorage,
    l: &candle_core::Layout,
) -> Result<&'a [f32]> {
    let candle_core::CpuStorage::F32(v) = s else {
        candle_core::bail!("deterministic matmul expects f32")
    };
    let Some((a, b)) = l.contiguous_offsets() else {
        candle_core::bail!("deterministic matmul expects contiguous inputs")
    };
    Ok(&v[a..b])
}

/// lhs (or lhs^T) times rhs (or rhs^T) as a new [m, n] tensor.
#[allow(clippy::too_many_arguments)]
fn det_product(
    lhs: &Tensor,
    lhs_t: bool,
    rhs: &Tensor,
    rhs_t: bool,
    m: usize,
    n: usize,
    k: usize,
) -> Result<Tensor> {
    let (lhs, rhs) = (lhs.contiguous()?, rhs.contiguous()?);
    let mut out = vec![0f32; m * n];
    {
        let (ls, ll) = lhs.storage_and_layout();
        let (rs, rl) = rhs.storage_and_layout();
        let (candle_core::Storage::Cpu(ls), candle_core::Storage::Cpu(rs)) = (&*ls, &*rs) else {
            candle_core::bail!("deterministic matmul: tensors must be on the CPU")
        };
        let (a, b) = (f32_contiguous(ls, ll)?, f32_contiguous(rs, rl)?);
        super::det::matmul(&mut out, false, a, lhs_t, b, rhs_t, m, n, k);
    }
    Tensor::from_vec(out, (m, n), lhs.device())
}

impl candle_core::CustomOp2 for DetMatmul {
    fn name(&self) -> &'static str {
        "deterministic-matmul"
    }

    fn cpu_fwd(
        &self,
        s1: &candle_core::CpuStorage,
        l1: &candle_core::Layout,
        s2: &candle_core::CpuStorage,
        l2: &candle_core::Layout,
    ) -> Result<(candle_core::CpuStorage, candle_core::Shape)> {
        let (x, w) = (f32_contiguous(s1, l1)?, f32_contiguous(s2, l2)?);
        let (xd, wd) = (l1.dims(), l2.dims());
        if xd.len() != 2 || wd.len() != 2 || xd[1] != wd[0] {
            candle_core::bail!("deterministic matmul: shapes {xd:?} and {wd:?} do not multiply")
        }
        let (m, k, n) = (xd[0], xd[1], wd[1]);
        let mut out = vec![0f32; m * n];
        super::det::matmul(&mut out, false, x, false, w, false, m, n, k);
        Ok((
            candle_core::CpuStorage::F32(out),
            candle_core::Shape::from((m, n)),
        ))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (m, k) = x.dims2()?;
        let n = w.dims2()?.1;
        let dx = det_product(grad, false, w, true, m, k, n)?;
        let dw = det_product(x, true, grad, false, k, n, m)?;
        Ok((Some(dx), Some(dw)))
    }
}

/// Column sums of a [batch, n] matrix, accumulated row by row (contiguous reads).
struct SumRows;

impl candle_core::CustomOp1 for SumRows {
    fn name(&self) -> &'static str {
        "sum-rows"
    }

    fn cpu_fwd(
        &self,
        s: &candle_core::CpuStorage,
        l: &candle_core::Layout,
    ) -> Result<(candle_core::CpuStorage, candle_core::Shape)> {
        let candle_core::CpuStorage::F32(g) = s else {
            candle_core::bail!("sum-rows expects f32")
        };
        let Some((start, end)) = l.contiguous_offsets() else {
            candle_core::bail!("sum-rows expects a contiguous input")
        };
        let n = l.dims()[1];
        let mut db = vec![0f32; n];
        for row in g[start..end].chunks_exact(n) {
            for (d, gi) in db.iter_mut().zip(row) {
                *d += gi;
            }
        }
        Ok((
            candle_core::CpuStorage::F32(db),
            candle_core::Shape::from(n),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn bias_add_gradients_match_finite_differences() {
        let dev = Device::Cpu;
        let x =
            Var::from_tensor(&Tensor::new(&[[0.5f32, -1.0, 2.0], [0.1, 0.2, -0.3]], &dev).unwrap())
                .unwrap();
        let b = Var::from_tensor(&Tensor::new(&[0.3f32, -0.7, 1.1], &dev).unwrap()).unwrap();
        let w = Tensor::new(&[[1.0f32, 2.0, -1.0], [0.5, -0.5, 3.0]], &dev).unwrap();
        let f = |x: &Tensor, b: &Tensor| -> f64 {
            (add_bias(x, b).unwrap().tanh().unwrap() * &w)
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap() as f64
        };
        let loss = (add_bias(x.as_tensor(), b.as_tensor())
            .unwrap()
            .tanh()
            .unwrap()
            * &w)
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        let gb = grads.get(b.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        let bv = b.as_tensor().to_vec1::<f32>().unwrap();
        let h = 1e-2f32;
        for i in 0..3 {
            let mut p = bv.clone();
            let mut m = bv.clone();
            p[i] += h;
            m[i] -= h;
            let fd = (f(x.as_tensor(), &Tensor::new(p.as_slice(), &dev).unwrap())
                - f(x.as_tensor(), &Tensor::new(m.as_slice(), &dev).unwrap()))
                / (2.0 * h as f64);
            assert!(
                (fd - gb[i] as f64).abs() < 1e-3 * (1.0 + fd.abs()),
                "db[{i}]: fd {fd} vs {}",
                gb[i]
            );
        }
        let gx = grads.get(x.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        let xv = x.as_tensor().to_vec2::<f32>().unwrap();
        for r in 0..2 {
            for c in 0..3 {
                let mut p = xv.clone();
                let mut m = xv.clone();
                p[r][c] += h;
                m[r][c] -= h;
                let fd = (f(&Tensor::new(p, &dev).unwrap(), b.as_tensor())
                    - f(&Tensor::new(m, &dev).unwrap(), b.as_tensor()))
                    / (2.0 * h as f64);
                assert!((fd - gx[r][c] as f64).abs() < 1e-3 * (1.0 + fd.abs()));
            }
        }
    }

    #[test]
    fn mlp_sizes_and_shapes() {
        let mut ps = ParamSet::new();
        let mut rng = crate::nn::seeded_rng(0);
        let m = Mlp::new(
            &mut ps,
            "m",
            &[3, 8, 2],
            Activation::Tanh,
            Activation::Identity,
            &mut rng,
        )
        .unwrap();
        assert_eq!(m.sizes(), vec![3, 8, 2]);
        assert_eq!(ps.numel(), 3 * 8 + 8 + 8 * 2 + 2);
        assert!(Mlp::new(
            &mut ps,
            "bad",
            &[3],
            Activation::Tanh,
            Activation::Identity,
            &mut rng
        )
        .is_err());
        let y = m
            .forward(&Tensor::zeros((5, 3), candle_core::DType::F32, &Device::Cpu).unwrap())
            .unwrap();
        assert_eq!(y.dims(), &[5, 2]);
    }
}
