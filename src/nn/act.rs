//! Activation functions, with a fast `tanh` for the hot path.
//!
//! candle's built-in `tanh` calls libm once per element (about 19 ns each on this machine), which
//! dominates a batch-4000 training step. [`tanh`] below computes the same function with a
//! branch-free kernel the compiler vectorises, and carries its own backward pass:
//!
//! $$ \frac{d}{dx}\tanh(x) = 1 - \tanh^2(x) $$
//!
//! so the gradient is computed from the forward result alone. Both are checked against central
//! finite differences in the tests at the bottom of this file.

use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor};

/// The activations a network can use, chosen at run time (`--act tanh`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Activation {
    Tanh,
    Relu,
    Elu,
    Sigmoid,
    Softplus,
    LeakyRelu,
    Identity,
}

impl Activation {
    pub const NAMES: &'static [&'static str] = &[
        "tanh",
        "relu",
        "elu",
        "sigmoid",
        "softplus",
        "leaky_relu",
        "identity",
    ];

    /// Parse a name as Spinning Up's command line accepts it (`tanh`, `nn.ReLU`, `torch.nn.Tanh`).
    pub fn parse(name: &str) -> std::result::Result<Activation, String> {
        let short = name.rsplit('.').next().unwrap_or(name).to_ascii_lowercase();
        Ok(match short.as_str() {
            "tanh" => Activation::Tanh,
            "relu" => Activation::Relu,
            "elu" => Activation::Elu,
            "sigmoid" => Activation::Sigmoid,
            "softplus" => Activation::Softplus,
            "leaky_relu" | "leakyrelu" => Activation::LeakyRelu,
            "identity" | "linear" | "none" => Activation::Identity,
            _ => {
                return Err(format!(
                    "unknown activation '{name}': use one of {}",
                    Activation::NAMES.join(", ")
                ))
            }
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Activation::Tanh => "tanh",
            Activation::Relu => "relu",
            Activation::Elu => "elu",
            Activation::Sigmoid => "sigmoid",
            Activation::Softplus => "softplus",
            Activation::LeakyRelu => "leaky_relu",
            Activation::Identity => "identity",
        }
    }

    pub fn apply(self, x: &Tensor) -> Result<Tensor> {
        match self {
            Activation::Tanh => tanh(x),
            Activation::Relu => x.relu(),
            Activation::Elu => x.elu(1.0),
            Activation::Sigmoid => candle_nn::ops::sigmoid(x),
            Activation::Softplus => softplus(x),
            Activation::LeakyRelu => candle_nn::ops::leaky_relu(x, 0.01),
            Activation::Identity => Ok(x.clone()),
        }
    }
}

impl std::fmt::Display for Activation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// softplus(x) = log(1 + e^x), computed stably as max(x, 0) + log(1 + e^{-|x|}).
pub fn softplus(x: &Tensor) -> Result<Tensor> {
    let pos = x.relu()?;
    let tail = x.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?;
    pos + tail
}

/// Fast element-wise tanh with an analytic backward pass.
pub fn tanh(x: &Tensor) -> Result<Tensor> {
    if x.dtype() != candle_core::DType::F32 || !x.device().is_cpu() {
        return x.tanh();
    }
    // Strided views (e.g. transposes) are copied to a contiguous layout first.
    x.contiguous()?.apply_op1(FastTanh)
}

struct FastTanh;

impl CustomOp1 for FastTanh {
    fn name(&self) -> &'static str {
        "fast-tanh"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let CpuStorage::F32(data) = storage else {
            candle_core::bail!("fast-tanh expects f32 input")
        };
        let mut out = vec![0f32; layout.shape().elem_count()];
        match layout.contiguous_offsets() {
            Some((start, end)) => tanh_slice(&data[start..end], &mut out),
            None => candle_core::bail!("fast-tanh expects a contiguous input"),
        }
        Ok((CpuStorage::F32(out), layout.shape().clone()))
    }

    // d tanh(x)/dx = 1 - tanh(x)^2, from the forward result `res`.
    fn bwd(&self, _arg: &Tensor, res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(res.contiguous()?.apply_op2_no_bwd(
            &grad_res.contiguous()?,
            &TanhBackward,
        )?))
    }
}

/// dx = dy * (1 - y^2) in one pass over y = tanh(x) and dy.
struct TanhBackward;

impl candle_core::CustomOp2 for TanhBackward {
    fn name(&self) -> &'static str {
        "fast-tanh-backward"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (CpuStorage::F32(y), CpuStorage::F32(g)) = (s1, s2) else {
            candle_core::bail!("fast-tanh-backward expects f32")
        };
        let (Some((ys, ye)), Some((gs, ge))) = (l1.contiguous_offsets(), l2.contiguous_offsets())
        else {
            candle_core::bail!("fast-tanh-backward expects contiguous inputs")
        };
        let dx: Vec<f32> = y[ys..ye]
            .iter()
            .zip(&g[gs..ge])
            .map(|(y, g)| g * (1.0 - y * y))
            .collect();
        Ok((CpuStorage::F32(dx), l1.shape().clone()))
    }
}

/// tanh over a slice, written so that the loop vectorises (no branches, no libm calls).
///
/// For |x| < 0.3 an odd Taylor polynomial (terms to x^11) is used; above it,
/// tanh|x| = (1 - e)/(1 + e) with e = exp(-2|x|) from [`exp_neg`]. The two results are blended
/// with a select, so both are computed for every element.
pub fn tanh_slice(src: &[f32], out: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the features the function is compiled for.
        unsafe { tanh_slice_avx2(src, out) };
        return;
    }
    tanh_slice_portable(src, out)
}

/// The same loop compiled for AVX2 + FMA (8 lanes), chosen at run time.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tanh_slice_avx2(src: &[f32], out: &mut [f32]) {
    tanh_slice_portable(src, out)
}

#[inline(always)]
fn tanh_slice_portable(src: &[f32], out: &mut [f32]) {
    for (o, &x) in out.iter_mut().zip(src) {
        let ax = x.abs().min(20.0); // tanh(20) is 1 in f32
                                    // Taylor series of tanh around 0: x - x^3/3 + 2x^5/15 - 17x^7/315 + 62x^9/2835 - 1382x^11/155925
        let x2 = ax * ax;
        let poly = ax
            * (1.0
                + x2 * (-1.0 / 3.0
                    + x2 * (2.0 / 15.0
                        + x2 * (-17.0 / 315.0
                            + x2 * (62.0 / 2835.0 + x2 * (-1382.0 / 155925.0))))));
        let e = exp_neg(2.0 * ax);
        let big = (1.0 - e) / (1.0 + e);
        let t = if ax < 0.3 { poly } else { big };
        // Put x's sign on t with bit operations (copysign would be a libm call); NaN stays NaN.
        let signed = f32::from_bits(t.to_bits() | (x.to_bits() & 0x8000_0000));
        #[allow(clippy::eq_op)]
        let is_nan = x != x;
        *o = if is_nan { x } else { signed };
    }
}

/// e^{-y} for y in [0, 40], branch-free.
///
/// Range reduction: e^{-y} = 2^{-n} e^{-r} with n = round(y / ln 2) and r = y - n ln 2 in
/// [-ln2/2, ln2/2]; e^{-r} from its Taylor polynomial to degree 7 (error < 2e-8 there); 2^{-n} built
/// directly in the float's exponent bits.
#[inline(always)]
fn exp_neg(y: f32) -> f32 {
    const LN2: f32 = std::f32::consts::LN_2;
    // Round y/ln2 to the nearest integer n by adding 1.5 * 2^23: the float's low mantissa bits
    // then hold n as an integer (no float-to-int conversion, which would stop vectorisation).
    const MAGIC: f32 = 12_582_912.0;
    let shifted = y * (1.0 / LN2) + MAGIC;
    let n_int = shifted.to_bits() as i32 - MAGIC.to_bits() as i32;
    let n = shifted - MAGIC;
    let r = -(y - n * LN2); // e^{-y} = 2^{-n} e^{r}, r in [-ln2/2, ln2/2]
    let p = 1.0
        + r * (1.0
            + r * (0.5
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    let scale = f32::from_bits(((127 - n_int) as u32) << 23);
    p * scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{Device, Var};

    #[test]
    fn fast_tanh_matches_libm() {
        let mut worst = 0f64;
        let xs: Vec<f32> = (-40000..=40000).map(|i| i as f32 * 2.5e-4).collect();
        let mut out = vec![0f32; xs.len()];
        tanh_slice(&xs, &mut out);
        for (x, y) in xs.iter().zip(&out) {
            let want = (*x as f64).tanh();
            let err = (*y as f64 - want).abs() / want.abs().max(1e-30);
            worst = worst.max(if want == 0.0 { y.abs() as f64 } else { err });
        }
        assert!(worst < 1e-6, "worst relative error {worst}");
        let mut o = [0f32; 4];
        tanh_slice(&[1e-30, 50.0, -50.0, f32::NAN], &mut o);
        assert_eq!(o[0], 1e-30);
        assert_eq!(o[1], 1.0);
        assert_eq!(o[2], -1.0);
        assert!(o[3].is_nan());
    }

    /// Central finite differences of sum(w * act(x)) against the backward pass.
    fn check_grad(act: Activation) {
        let dev = Device::Cpu;
        let xs: Vec<f32> = (0..41).map(|i| -3.0 + 0.15 * i as f32 + 0.013).collect();
        let ws: Vec<f32> = (0..41).map(|i| ((i * 7 % 11) as f32 - 5.0) / 5.0).collect();
        let x = Var::from_tensor(&Tensor::new(xs.as_slice(), &dev).unwrap()).unwrap();
        let w = Tensor::new(ws.as_slice(), &dev).unwrap();
        let f = |t: &Tensor| -> f64 {
            let y = act.apply(t).unwrap();
            (y * &w)
                .unwrap()
                .sum_all()
                .unwrap()
                .to_scalar::<f32>()
                .unwrap() as f64
        };
        let loss = (act.apply(x.as_tensor()).unwrap() * &w)
            .unwrap()
            .sum_all()
            .unwrap();
        let grads = loss.backward().unwrap();
        let g = grads.get(x.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        let h = 1e-2f32;
        for i in 0..xs.len() {
            let mut p = xs.clone();
            let mut m = xs.clone();
            p[i] += h;
            m[i] -= h;
            let fp = f(&Tensor::new(p.as_slice(), &dev).unwrap());
            let fm = f(&Tensor::new(m.as_slice(), &dev).unwrap());
            let fd = (fp - fm) / (2.0 * h as f64);
            assert!(
                (fd - g[i] as f64).abs() < 2e-3 * (1.0 + fd.abs()),
                "{act}: x={} fd={fd} analytic={}",
                xs[i],
                g[i]
            );
        }
    }

    #[test]
    fn tanh_gradient_matches_finite_differences() {
        check_grad(Activation::Tanh);
    }

    #[test]
    fn softplus_gradient_matches_finite_differences() {
        check_grad(Activation::Softplus);
    }

    #[test]
    fn strided_input_is_handled() {
        let dev = Device::Cpu;
        let t = Tensor::arange(0f32, 6.0, &dev)
            .unwrap()
            .reshape((2, 3))
            .unwrap();
        let tt = t.t().unwrap();
        let fast = tanh(&tt).unwrap().to_vec2::<f32>().unwrap();
        let slow = tt.tanh().unwrap().to_vec2::<f32>().unwrap();
        for (a, b) in fast.iter().flatten().zip(slow.iter().flatten()) {
            assert!((a - b).abs() < 1e-6);
        }
    }

    #[test]
    fn parse_accepts_spinning_up_spellings() {
        assert_eq!(Activation::parse("nn.ReLU").unwrap(), Activation::Relu);
        assert_eq!(
            Activation::parse("torch.nn.Tanh").unwrap(),
            Activation::Tanh
        );
        assert!(Activation::parse("swishy").unwrap_err().contains("tanh"));
    }
}
