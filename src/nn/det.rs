//! Deterministic numerics: the same bits on every x86-64 machine.
//!
//! By default the matrix products go through the `gemm` crate (our fused MLP) or candle's CPU
//! matmul (which also uses `gemm`), and `gemm` picks its kernel when the program runs: AVX-512,
//! AVX2 with FMA, or plain SSE code. Each kernel sums the products of a dot product in its own
//! order and with or without fused multiply-adds, so the same seeded run gives different numbers
//! on machines with different vector units (PPO CartPole seed 0: 431.6 on an AVX-512 Xeon, 457.1
//! on an AVX2 EPYC). Our own tanh and Adam kernels also choose by CPU.
//!
//! [`set_deterministic`]`(true)` (the `--deterministic` option of `spinup-tutor run`) makes every
//! floating-point result independent of the vector unit:
//!
//! - matrix products go through [`matmul`] below: element (i, j) is
//!   `((0 + a[i,0] b[0,j]) + a[i,1] b[1,j]) + ...`, a plain multiply then an add for each k in
//!   increasing order, never a fused multiply-add. The loops are vectorised across the output
//!   columns j only, so that a vector lane computes exactly what the scalar code computes.
//!   (A fused `f32::mul_add` would be as exact, but without FMA hardware it is a slow library
//!   call; plain mul then add costs the same on every path.)
//! - tanh uses one formula with plain multiplies and adds in every lane (see `act.rs`).
//! - Adam's update is element-wise with IEEE-exact square roots and divisions (Rust never
//!   fuses a multiply and an add on its own), so it is the same on every path already.
//!
//! `SPINUP_SIMD=scalar|avx2|avx512` forces which vector code our own kernels run (the fused MLP's
//! helpers, tanh, Adam, the deterministic matmul), capped at what the CPU has; the tests use it
//! to run each path on one machine. It does not reach `gemm`'s own dispatch, which is why the
//! default mode's matrix products stay machine-dependent.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

static DETERMINISTIC: AtomicBool = AtomicBool::new(false);

/// Turn deterministic numerics on or off for the whole process (see the module docs). Set it
/// before a run starts; networks built before keep working and follow the new setting.
pub fn set_deterministic(on: bool) {
    DETERMINISTIC.store(on, Ordering::Relaxed);
}

/// Whether deterministic numerics are on.
pub fn deterministic() -> bool {
    DETERMINISTIC.load(Ordering::Relaxed)
}

/// The vector code our own kernels run, from least to most capable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdPath {
    /// Baseline x86-64 (SSE2) or non-x86 code.
    Scalar,
    /// AVX2 (with FMA where a default-mode kernel uses it).
    Avx2,
    /// AVX-512F.
    Avx512,
}

impl SimdPath {
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Scalar => "scalar",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }

    pub fn parse(s: &str) -> Option<SimdPath> {
        match s.trim().to_ascii_lowercase().as_str() {
            "scalar" | "none" | "sse2" => Some(SimdPath::Scalar),
            "avx2" => Some(SimdPath::Avx2),
            "avx512" | "avx512f" | "avx-512" => Some(SimdPath::Avx512),
            _ => None,
        }
    }

    /// The most capable path this CPU supports.
    pub fn detected() -> SimdPath {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return SimdPath::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return SimdPath::Avx2;
            }
        }
        SimdPath::Scalar
    }

    /// Every path this CPU can run, least capable first.
    pub fn available() -> Vec<SimdPath> {
        [SimdPath::Scalar, SimdPath::Avx2, SimdPath::Avx512]
            .into_iter()
            .filter(|p| *p <= SimdPath::detected())
            .collect()
    }
}

/// What `SPINUP_SIMD` asks for: `Ok(None)` when unset or empty, an error naming the problem when
/// the value is unknown or asks for a vector unit this CPU does not have. The command line checks
/// this before a run; [`simd_path`] falls back to the detected path on an error.
pub fn simd_override() -> Result<Option<SimdPath>, String> {
    let Some(v) = std::env::var_os("SPINUP_SIMD") else {
        return Ok(None);
    };
    let v = v.to_string_lossy();
    if v.trim().is_empty() {
        return Ok(None);
    }
    let Some(p) = SimdPath::parse(&v) else {
        return Err(format!(
            "SPINUP_SIMD='{v}' is not a vector path: use scalar, avx2 or avx512 (or unset it)"
        ));
    };
    if p > SimdPath::detected() {
        return Err(format!(
            "SPINUP_SIMD={} asks for a vector unit this CPU does not have (it has {}): use {} or unset it",
            p.name(),
            SimdPath::detected().name(),
            SimdPath::available()
                .iter()
                .map(|p| p.name())
                .collect::<Vec<_>>()
                .join(" or ")
        ));
    }
    Ok(Some(p))
}

/// The path our kernels run: `SPINUP_SIMD` if it names one this CPU has, else the detected one.
/// Read once per process.
pub fn simd_path() -> SimdPath {
    static PATH: OnceLock<SimdPath> = OnceLock::new();
    *PATH.get_or_init(|| {
        simd_override()
            .ok()
            .flatten()
            .unwrap_or_else(SimdPath::detected)
    })
}

/// dst[m, n] = (acc ? dst : 0) + lhs[m, k] rhs[k, n], each operand row-major or given
/// transposed (`lhs_t`: lhs is stored as [k, m]; `rhs_t`: rhs is stored as [n, k]), with the
/// fixed arithmetic of the module docs, on the path [`simd_path`] selects.
#[allow(clippy::too_many_arguments)]
pub fn matmul(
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
    matmul_on(simd_path(), dst, acc, lhs, lhs_t, rhs, rhs_t, m, n, k)
}

/// [`matmul`] on a given path (capped at what the CPU has), for tests and benchmarks.
#[allow(clippy::too_many_arguments)]
pub fn matmul_on(
    path: SimdPath,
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
    assert!(
        dst.len() >= m * n && lhs.len() >= m * k && rhs.len() >= k * n,
        "deterministic matmul: matrix sizes"
    );
    if m == 0 || n == 0 {
        return;
    }
    // rhs as a row-major [k, n] matrix, so that the inner loops run over contiguous columns
    // (a copy changes no value).
    let transposed;
    let b: &[f32] = if rhs_t {
        let mut t = vec![0f32; k * n];
        for (j, col) in rhs.chunks_exact(k.max(1)).take(n).enumerate() {
            for (kk, v) in col.iter().enumerate() {
                t[kk * n + j] = *v;
            }
        }
        transposed = t;
        &transposed
    } else {
        rhs
    };
    let path = path.min(SimdPath::detected());
    #[cfg(target_arch = "x86_64")]
    {
        if path == SimdPath::Avx512 {
            // SAFETY: the CPU supports AVX-512F (path is capped at the detected one).
            return unsafe { kernel_avx512(dst, acc, lhs, lhs_t, b, m, n, k) };
        }
        if path == SimdPath::Avx2 {
            // SAFETY: the CPU supports AVX2 (path is capped at the detected one).
            return unsafe { kernel_avx2(dst, acc, lhs, lhs_t, b, m, n, k) };
        }
    }
    let _ = path;
    kernel(dst, acc, lhs, lhs_t, b, m, n, k)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn kernel_avx2(
    dst: &mut [f32],
    acc: bool,
    lhs: &[f32],
    lhs_t: bool,
    b: &[f32],
    m: usize,
    n: usize,
    k: usize,
) {
    kernel(dst, acc, lhs, lhs_t, b, m, n, k)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
unsafe fn kernel_avx512(
    dst: &mut [f32],
    acc: bool,
    lhs: &[f32],
    lhs_t: bool,
    b: &[f32],
    m: usize,
    n: usize,
    k: usize,
) {
    kernel(dst, acc, lhs, lhs_t, b, m, n, k)
}

/// Columns per accumulator block: 64 floats stay in vector registers on every path.
const BLOCK: usize = 64;

/// s += a * row, element by element (a multiply, then an add: the compiler never fuses them).
#[inline(always)]
fn axpy(s: &mut [f32], a: f32, row: &[f32]) {
    for (s, r) in s.iter_mut().zip(row) {
        *s += a * r;
    }
}

/// The one loop nest of every path (b is row-major [k, n]). Each output element's sum runs over
/// k in increasing order from 0; the two loop orders below differ only in which element they
/// visit when, never in an element's own sequence of operations.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn kernel(
    dst: &mut [f32],
    acc: bool,
    lhs: &[f32],
    lhs_t: bool,
    b: &[f32],
    m: usize,
    n: usize,
    k: usize,
) {
    let finish = |d: &mut [f32], s: &[f32]| {
        if acc {
            d.iter_mut().zip(s).for_each(|(d, s)| *d += s);
        } else {
            d.copy_from_slice(s);
        }
    };
    if lhs_t {
        // lhs stored [k, m] (e.g. a layer's inputs for dW = a^T d): one pass over k, with the
        // whole [m, n] sum in memory (small: a weight matrix).
        let mut s = vec![0f32; m * n];
        for kk in 0..k {
            let a_row = &lhs[kk * m..kk * m + m];
            let b_row = &b[kk * n..kk * n + n];
            for (i, &a) in a_row.iter().enumerate() {
                axpy(&mut s[i * n..i * n + n], a, b_row);
            }
        }
        finish(&mut dst[..m * n], &s);
        return;
    }
    // lhs row-major [m, k] (e.g. a batch times W): each output row in blocks of columns, the
    // block's sums held in a local array.
    let mut s = [0f32; BLOCK];
    for i in 0..m {
        let a_row = &lhs[i * k..i * k + k];
        let mut j0 = 0;
        while j0 < n {
            let w = (n - j0).min(BLOCK);
            let s = &mut s[..w];
            s.iter_mut().for_each(|v| *v = 0.0);
            for (kk, &a) in a_row.iter().enumerate() {
                axpy(s, a, &b[kk * n + j0..kk * n + j0 + w]);
            }
            finish(&mut dst[i * n + j0..i * n + j0 + w], s);
            j0 += w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(len: usize, seed: u32) -> Vec<f32> {
        (0..len)
            .map(|i| {
                let h = (i as u32).wrapping_mul(2_654_435_761).wrapping_add(seed);
                ((h >> 8) % 2001) as f32 / 1000.0 - 1.0
            })
            .collect()
    }

    /// lhs[m,k] rhs[k,n] in f64, from operands in the given storage orders.
    #[allow(clippy::too_many_arguments)]
    fn naive(
        lhs: &[f32],
        lhs_t: bool,
        rhs: &[f32],
        rhs_t: bool,
        m: usize,
        n: usize,
        k: usize,
    ) -> Vec<f64> {
        let mut out = vec![0f64; m * n];
        for i in 0..m {
            for j in 0..n {
                out[i * n + j] = (0..k)
                    .map(|kk| {
                        let a = if lhs_t {
                            lhs[kk * m + i]
                        } else {
                            lhs[i * k + kk]
                        };
                        let b = if rhs_t {
                            rhs[j * k + kk]
                        } else {
                            rhs[kk * n + j]
                        };
                        a as f64 * b as f64
                    })
                    .sum();
            }
        }
        out
    }

    #[test]
    fn matches_f64_product_and_is_the_same_on_every_path() {
        let shapes = [
            (1, 1, 1),
            (3, 5, 7),
            (17, 1, 9),
            (1, 67, 13),
            (33, 65, 4),
            (129, 130, 3),
            (5, 200, 61),
            (4, 3, 0),
        ];
        for &(m, n, k) in &shapes {
            for (lhs_t, rhs_t) in [(false, false), (true, false), (false, true), (true, true)] {
                let lhs = data(m * k, 1 + m as u32);
                let rhs = data(k * n, 7 + n as u32);
                let want = naive(&lhs, lhs_t, &rhs, rhs_t, m, n, k);
                let mut first: Option<Vec<f32>> = None;
                for path in SimdPath::available() {
                    for acc in [false, true] {
                        let init = data(m * n, 3);
                        let mut out = init.clone();
                        matmul_on(path, &mut out, acc, &lhs, lhs_t, &rhs, rhs_t, m, n, k);
                        for (idx, (o, w)) in out.iter().zip(&want).enumerate() {
                            let w = if acc { w + init[idx] as f64 } else { *w };
                            let tol = 1e-6 * (k as f64 + 2.0);
                            assert!(
                                (*o as f64 - w).abs() <= tol,
                                "{m}x{n}x{k} t=({lhs_t},{rhs_t}) {path:?}: {o} vs {w}"
                            );
                        }
                        if acc {
                            continue;
                        }
                        match &first {
                            None => first = Some(out),
                            Some(f) => {
                                let same =
                                    f.iter().zip(&out).all(|(a, b)| a.to_bits() == b.to_bits());
                                assert!(
                                    same,
                                    "{m}x{n}x{k} t=({lhs_t},{rhs_t}): {path:?} differs from scalar"
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn simd_names_round_trip() {
        for p in [SimdPath::Scalar, SimdPath::Avx2, SimdPath::Avx512] {
            assert_eq!(SimdPath::parse(p.name()), Some(p));
        }
        assert_eq!(SimdPath::parse("avx3"), None);
        assert!(SimdPath::available().contains(&SimdPath::Scalar));
        assert!(SimdPath::available().contains(&simd_path()));
    }
}
