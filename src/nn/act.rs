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

/// tanh over a slice: `out[i] = tanh(src[i])`.
///
/// For |x| < 0.3 an odd Taylor polynomial (terms to x^11) is used; above it,
/// tanh|x| = (1 - e)/(1 + e) with e = exp(-2|x|) from [`exp_neg`]. The two results are blended
/// with a select, so both are computed for every element. On x86-64 with AVX2 and FMA the
/// computation runs 8 lanes at a time ([`tanh8`]); elsewhere the same formulas run one element
/// at a time.
pub fn tanh_slice(src: &[f32], out: &mut [f32]) {
    let n = src.len().min(out.len());
    out[..n].copy_from_slice(&src[..n]);
    tanh_in_place(&mut out[..n]);
}

/// [`tanh_slice`] overwriting its input.
pub fn tanh_in_place(z: &mut [f32]) {
    bias_tanh_in_place(z, &[]);
}

/// z <- tanh(z + b) for z of shape [rows, b.len()] (row-major), a layer's bias and activation
/// in one pass. An empty `b` means no bias (and z is one row).
pub fn bias_tanh_in_place(z: &mut [f32], b: &[f32]) {
    if z.is_empty() {
        return;
    }
    if !b.is_empty() && !z.len().is_multiple_of(b.len()) {
        // Not whole rows: add what lines up and leave nothing unprocessed.
        for (i, v) in z.iter_mut().enumerate() {
            *v = tanh_portable(*v + b[i % b.len()]);
        }
        return;
    }
    let path = super::det::simd_path();
    if super::det::deterministic() {
        return tanh_rows_deterministic(path, z, b);
    }
    #[cfg(target_arch = "x86_64")]
    if path == super::det::SimdPath::Avx512 {
        // SAFETY: the CPU supports the features the function is compiled for (`simd_path` is
        // never above the detected path).
        unsafe { tanh_rows_avx512(z, b) };
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if path == super::det::SimdPath::Avx2 {
        // SAFETY: as above; the AVX2 path implies FMA.
        unsafe { tanh_rows_avx2(z, b) };
        return;
    }
    tanh_rows_portable(z, b)
}

#[inline(always)]
fn tanh_rows_portable(z: &mut [f32], b: &[f32]) {
    let n = if b.is_empty() { z.len() } else { b.len() };
    for row in z.chunks_exact_mut(n) {
        for (i, v) in row.iter_mut().enumerate() {
            *v = tanh_portable(if b.is_empty() { *v } else { *v + b[i] });
        }
    }
}

/// Deterministic mode: [`tanh_portable`]'s plain multiplies and adds in every lane, compiled
/// for the wider vector units where `path` allows (the compiler vectorises the same
/// operations without fusing any, so every path gives the same bits).
fn tanh_rows_deterministic(path: super::det::SimdPath, z: &mut [f32], b: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn avx2(z: &mut [f32], b: &[f32]) {
        tanh_rows_portable(z, b)
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn avx512(z: &mut [f32], b: &[f32]) {
        tanh_rows_portable(z, b)
    }
    #[cfg(target_arch = "x86_64")]
    match path {
        // SAFETY: `simd_path` is never above what the CPU supports.
        super::det::SimdPath::Avx512 => return unsafe { avx512(z, b) },
        // SAFETY: as above.
        super::det::SimdPath::Avx2 => return unsafe { avx2(z, b) },
        super::det::SimdPath::Scalar => {}
    }
    let _ = path;
    tanh_rows_portable(z, b)
}

/// Each row in whole vectors of 8, then its tail padded to a vector, so that every element
/// goes through the same instructions (the result never depends on an element's position).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tanh_rows_avx2(z: &mut [f32], b: &[f32]) {
    use std::arch::x86_64::*;
    let n = if b.is_empty() { z.len() } else { b.len() };
    for row in z.chunks_exact_mut(n) {
        let mut i = 0;
        while i + 8 <= n {
            // SAFETY: row[i..i + 8] and b[i..i + 8] (when there is a bias) hold 8 floats each.
            unsafe {
                let mut v = _mm256_loadu_ps(row.as_ptr().add(i));
                if !b.is_empty() {
                    v = _mm256_add_ps(v, _mm256_loadu_ps(b.as_ptr().add(i)));
                }
                _mm256_storeu_ps(row.as_mut_ptr().add(i), tanh8(v));
            }
            i += 8;
        }
        if i < n {
            let (mut buf, mut bias) = ([0f32; 8], [0f32; 8]);
            buf[..n - i].copy_from_slice(&row[i..]);
            // SAFETY: `buf` and `bias` hold 8 floats each.
            unsafe {
                let mut v = _mm256_loadu_ps(buf.as_ptr());
                if !b.is_empty() {
                    bias[..n - i].copy_from_slice(&b[i..]);
                    v = _mm256_add_ps(v, _mm256_loadu_ps(bias.as_ptr()));
                }
                _mm256_storeu_ps(buf.as_mut_ptr(), tanh8(v));
            }
            row[i..].copy_from_slice(&buf[..n - i]);
        }
    }
}

/// Each row 16 lanes at a time, its tail through a masked load and store. The formulas of
/// [`tanh8`], with a reciprocal estimate in place of the division (results within 2 ulp of the
/// AVX2 path's).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tanh_rows_avx512(z: &mut [f32], b: &[f32]) {
    use std::arch::x86_64::*;
    let n = if b.is_empty() { z.len() } else { b.len() };
    for row in z.chunks_exact_mut(n) {
        let mut i = 0;
        while i < n {
            let len = (n - i).min(16);
            let mask: __mmask16 = ((1u32 << len) - 1) as __mmask16;
            // SAFETY: the mask covers only row[i..i + len] and b[i..i + len].
            unsafe {
                let mut v = _mm512_maskz_loadu_ps(mask, row.as_ptr().add(i));
                if !b.is_empty() {
                    v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(mask, b.as_ptr().add(i)));
                }
                _mm512_mask_storeu_ps(row.as_mut_ptr().add(i), mask, tanh16(v));
            }
            i += len;
        }
    }
}

/// tanh of 16 lanes (see [`tanh8`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn tanh16(x: std::arch::x86_64::__m512) -> std::arch::x86_64::__m512 {
    use std::arch::x86_64::*;
    let bits = _mm512_castps_si512(x);
    let sign = _mm512_and_si512(bits, _mm512_set1_epi32(i32::MIN));
    let abs = _mm512_castsi512_ps(_mm512_andnot_si512(_mm512_set1_epi32(i32::MIN), bits));
    let one = _mm512_set1_ps(1.0);
    let ax = _mm512_min_ps(abs, _mm512_set1_ps(20.0));

    let x2 = _mm512_mul_ps(ax, ax);
    let mut p = _mm512_set1_ps(-1382.0 / 155925.0);
    for c in [62.0 / 2835.0, -17.0 / 315.0, 2.0 / 15.0, -1.0 / 3.0, 1.0] {
        p = _mm512_fmadd_ps(p, x2, _mm512_set1_ps(c));
    }
    let poly = _mm512_mul_ps(ax, p);

    const LN2: f32 = std::f32::consts::LN_2;
    const MAGIC: f32 = 12_582_912.0;
    let y = _mm512_add_ps(ax, ax);
    let shifted = _mm512_fmadd_ps(y, _mm512_set1_ps(1.0 / LN2), _mm512_set1_ps(MAGIC));
    let n = _mm512_sub_ps(shifted, _mm512_set1_ps(MAGIC));
    let n_int = _mm512_sub_epi32(
        _mm512_castps_si512(shifted),
        _mm512_set1_epi32(MAGIC.to_bits() as i32),
    );
    let r = _mm512_fmsub_ps(n, _mm512_set1_ps(LN2), y);
    let mut q = _mm512_set1_ps(1.0 / 5040.0);
    for c in [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        q = _mm512_fmadd_ps(q, r, _mm512_set1_ps(c));
    }
    let scale = _mm512_castsi512_ps(_mm512_slli_epi32::<23>(_mm512_sub_epi32(
        _mm512_set1_epi32(127),
        n_int,
    )));
    let e = _mm512_mul_ps(q, scale);
    // (1 - e) / (1 + e) with 1/(1 + e) from the 14-bit reciprocal estimate and one Newton step
    // r <- r + r (1 - d r) (relative error about 2^-28, below f32's rounding; a division
    // would cost more than the rest of the formula).
    let d = _mm512_add_ps(one, e);
    let r0 = _mm512_rcp14_ps(d);
    let r = _mm512_fmadd_ps(r0, _mm512_fnmadd_ps(d, r0, one), r0);
    let big = _mm512_mul_ps(_mm512_sub_ps(one, e), r);

    let t = _mm512_mask_blend_ps(
        _mm512_cmp_ps_mask::<_CMP_LT_OQ>(ax, _mm512_set1_ps(0.3)),
        big,
        poly,
    );
    let signed = _mm512_castsi512_ps(_mm512_or_si512(_mm512_castps_si512(t), sign));
    _mm512_mask_blend_ps(_mm512_cmp_ps_mask::<_CMP_UNORD_Q>(x, x), signed, x)
}

/// tanh of 8 lanes: [`tanh_portable`]'s formulas with fused multiply-adds.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
fn tanh8(x: std::arch::x86_64::__m256) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    let sign_bit = _mm256_set1_ps(-0.0);
    let one = _mm256_set1_ps(1.0);
    let ax = _mm256_min_ps(_mm256_andnot_ps(sign_bit, x), _mm256_set1_ps(20.0));

    // Small |x|: ax (1 + x2 (c1 + x2 (c2 + ...))).
    let x2 = _mm256_mul_ps(ax, ax);
    let mut p = _mm256_set1_ps(-1382.0 / 155925.0);
    for c in [62.0 / 2835.0, -17.0 / 315.0, 2.0 / 15.0, -1.0 / 3.0, 1.0] {
        p = _mm256_fmadd_ps(p, x2, _mm256_set1_ps(c));
    }
    let poly = _mm256_mul_ps(ax, p);

    // e = exp(-y), y = 2|x|, as 2^-n e^r (see `exp_neg`).
    const LN2: f32 = std::f32::consts::LN_2;
    const MAGIC: f32 = 12_582_912.0;
    let y = _mm256_add_ps(ax, ax);
    let shifted = _mm256_fmadd_ps(y, _mm256_set1_ps(1.0 / LN2), _mm256_set1_ps(MAGIC));
    let n = _mm256_sub_ps(shifted, _mm256_set1_ps(MAGIC));
    let n_int = _mm256_sub_epi32(
        _mm256_castps_si256(shifted),
        _mm256_set1_epi32(MAGIC.to_bits() as i32),
    );
    let r = _mm256_fmsub_ps(n, _mm256_set1_ps(LN2), y); // n ln2 - y
    let mut q = _mm256_set1_ps(1.0 / 5040.0);
    for c in [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        q = _mm256_fmadd_ps(q, r, _mm256_set1_ps(c));
    }
    let scale = _mm256_castsi256_ps(_mm256_slli_epi32::<23>(_mm256_sub_epi32(
        _mm256_set1_epi32(127),
        n_int,
    )));
    let e = _mm256_mul_ps(q, scale);
    let big = _mm256_div_ps(_mm256_sub_ps(one, e), _mm256_add_ps(one, e));

    let t = _mm256_blendv_ps(
        big,
        poly,
        _mm256_cmp_ps::<_CMP_LT_OQ>(ax, _mm256_set1_ps(0.3)),
    );
    let signed = _mm256_or_ps(t, _mm256_and_ps(x, sign_bit));
    // NaN stays NaN.
    _mm256_blendv_ps(signed, x, _mm256_cmp_ps::<_CMP_UNORD_Q>(x, x))
}

/// tanh of one element, without SIMD.
#[inline(always)]
fn tanh_portable(x: f32) -> f32 {
    let ax = x.abs().min(20.0); // tanh(20) is 1 in f32
                                // Taylor series of tanh around 0: x - x^3/3 + 2x^5/15 - 17x^7/315 + 62x^9/2835 - 1382x^11/155925
    let x2 = ax * ax;
    let poly = ax
        * (1.0
            + x2 * (-1.0 / 3.0
                + x2 * (2.0 / 15.0
                    + x2 * (-17.0 / 315.0 + x2 * (62.0 / 2835.0 + x2 * (-1382.0 / 155925.0))))));
    let e = exp_neg(2.0 * ax);
    let big = (1.0 - e) / (1.0 + e);
    let t = if ax < 0.3 { poly } else { big };
    // Put x's sign on t with bit operations (copysign would be a libm call); NaN stays NaN.
    let signed = f32::from_bits(t.to_bits() | (x.to_bits() & 0x8000_0000));
    if x.is_nan() {
        x
    } else {
        signed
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

    #[test]
    fn fast_tanh_does_not_depend_on_position() {
        // The vector path and the padded tail give every element the same instructions.
        let xs: Vec<f32> = (0..203).map(|i| (i as f32 - 101.0) * 0.037).collect();
        let mut whole = vec![0f32; xs.len()];
        tanh_slice(&xs, &mut whole);
        for shift in 1..8 {
            let mut part = vec![0f32; xs.len() - shift];
            tanh_slice(&xs[shift..], &mut part);
            assert_eq!(&whole[shift..], &part[..], "shift {shift}");
        }
        let mut single = [xs[5]];
        tanh_in_place(&mut single);
        assert_eq!(single[0], whole[5]);
        // The AVX2 and AVX-512 paths agree to 2 ulp.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            let mut avx2 = xs.clone();
            avx2.extend([f32::NAN, -0.0, 1e-30, 25.0, -0.3, 0.3]);
            let mut any = avx2.clone();
            unsafe { tanh_rows_avx2(&mut avx2, &[]) };
            tanh_in_place(&mut any);
            for (a, b) in avx2.iter().zip(&any) {
                assert!(
                    (a.is_nan() && b.is_nan()) || (a - b).abs() <= 2.0 * f32::EPSILON * a.abs(),
                    "{a} vs {b}"
                );
            }
        }
        // The portable formulas agree with the vector ones to rounding.
        for (x, y) in xs.iter().zip(&whole) {
            assert!((tanh_portable(*x) - y).abs() <= 2.0 * f32::EPSILON, "x={x}");
        }
    }

    #[test]
    fn deterministic_tanh_is_the_same_on_every_path() {
        use crate::nn::det::SimdPath;
        let mut xs: Vec<f32> = (0..1037).map(|i| (i as f32 - 518.0) * 0.0173).collect();
        xs.extend([f32::NAN, -0.0, 1e-30, 25.0, -0.3, 0.3, 0.29999998]);
        let b: Vec<f32> = (0..xs.len()).map(|j| (j % 5) as f32 * 0.01).collect();
        let mut first: Option<Vec<f32>> = None;
        for path in SimdPath::available() {
            let mut z = xs.clone();
            tanh_rows_deterministic(path, &mut z, &b);
            for ((x, bi), y) in xs.iter().zip(&b).zip(&z) {
                let want = ((*x + bi) as f64).tanh();
                assert!(
                    (x.is_nan() && y.is_nan())
                        || (*y as f64 - want).abs() <= 1e-6 * want.abs().max(1e-30),
                    "{path:?}: tanh({x} + {bi}) = {y}, want {want}"
                );
            }
            let bits: Vec<u32> = z.iter().map(|v| v.to_bits()).collect();
            match &first {
                None => first = Some(z),
                Some(f) => assert_eq!(
                    f.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    bits,
                    "{path:?} differs from the scalar path"
                ),
            }
        }
    }

    #[test]
    fn bias_and_tanh_in_one_pass() {
        for n in [1usize, 5, 16, 37, 64] {
            let rows = 7;
            let z: Vec<f32> = (0..rows * n)
                .map(|i| ((i * 13 % 29) as f32 - 14.0) * 0.11)
                .collect();
            let b: Vec<f32> = (0..n).map(|j| (j as f32 - 2.0) * 0.07).collect();
            let mut fused = z.clone();
            bias_tanh_in_place(&mut fused, &b);
            let mut want: Vec<f32> = z.iter().enumerate().map(|(i, v)| v + b[i % n]).collect();
            tanh_in_place(&mut want);
            assert_eq!(fused, want, "n = {n}");
        }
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
