//! The neural-network toolkit: MLPs with run-time sizes, policy distributions, actor-critic
//! modules, Adam, and a fast tanh. Built on candle's tensors and autodiff.

pub mod ac;
pub mod act;
pub mod adam;
pub mod det;
pub mod distributions;
pub mod fused;
pub mod mlp;
pub mod params;

pub use ac::*;
pub use act::Activation;
pub use adam::Adam;
pub use det::{deterministic, set_deterministic, simd_path, SimdPath};
pub use distributions::{
    gaussian_log_prob, kl, Categorical, DiagGaussian, DistParams, Distribution, SquashedGaussian,
};
pub use mlp::{Linear, Mlp};
pub use params::ParamSet;

use rand::SeedableRng;

/// The random generator every part of a run draws from.
pub type SeededRng = rand_chacha::ChaCha8Rng;

pub fn seeded_rng(seed: u64) -> SeededRng {
    SeededRng::seed_from_u64(seed)
}

/// Parse a hidden-size list as given on the command line: `[64,64]`, `(64, 64)`, `64,64` or `[]`.
pub fn parse_hidden(s: &str) -> Result<Vec<usize>, String> {
    let inner = s
        .trim()
        .trim_start_matches(['[', '('])
        .trim_end_matches([']', ')']);
    if inner.trim().is_empty() {
        return Ok(vec![]);
    }
    inner
        .split(',')
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            p.trim()
                .parse::<usize>()
                .ok()
                .filter(|&n| n > 0)
                .ok_or_else(|| {
                    format!("hidden sizes must be positive integers like [64,64], got '{s}'")
                })
        })
        .collect()
}

/// Make candle's CPU kernels run on the calling thread only.
///
/// Spinning Up's reference timings are for one thread, and data-parallel workers (`--cpu N`)
/// each own a core; candle reads `RAYON_NUM_THREADS` for its matrix products. A value the user
/// set is kept.
pub fn single_threaded() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // Training allocates many 1 MB tensors per step; glibc would hand each back to the
        // kernel and page-fault it in again. Keep freed memory in the heap instead.
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        // SAFETY: mallopt only tunes allocator thresholds.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 256 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
        }
        if std::env::var_os("RAYON_NUM_THREADS").is_none() {
            // Called before any worker thread starts; nothing else reads the environment then.
            std::env::set_var("RAYON_NUM_THREADS", "1");
        }
    });
}

/// While the returned guard lives, this thread's float arithmetic treats subnormal numbers as
/// zero (x86's FTZ and DAZ flags; elsewhere nothing changes). Dropping it restores the flags.
///
/// Adam's moment estimates for weights whose gradient stays zero (dead ReLU units) decay
/// geometrically into the subnormal range, where each arithmetic operation is some 100 times
/// slower; a long off-policy run then spends most of its time in the optimizer. Values below
/// 1.2e-38 make no difference to training.
#[must_use = "the flags are restored when the guard is dropped"]
pub struct FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

pub fn flush_denormals() -> FlushDenormals {
    #[cfg(target_arch = "x86_64")]
    {
        // Bit 15: flush results to zero; bit 6: read subnormal inputs as zero.
        const FTZ_DAZ: u32 = 0x8040;
        #[allow(deprecated)]
        // SAFETY: reads and writes only this thread's floating-point control register.
        let saved = unsafe {
            let saved = std::arch::x86_64::_mm_getcsr();
            std::arch::x86_64::_mm_setcsr(saved | FTZ_DAZ);
            saved
        };
        FlushDenormals { saved }
    }
    #[cfg(not(target_arch = "x86_64"))]
    FlushDenormals {}
}

impl Drop for FlushDenormals {
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        #[allow(deprecated)]
        // SAFETY: restores this thread's floating-point control register.
        unsafe {
            std::arch::x86_64::_mm_setcsr(self.saved)
        };
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn flush_denormals_is_scoped() {
        let tiny = std::hint::black_box(1e-30f32);
        let sub = |x: f32| std::hint::black_box(x) * std::hint::black_box(1e-10f32);
        assert!(sub(tiny) > 0.0, "subnormal result without the guard");
        {
            let _g = super::flush_denormals();
            #[cfg(target_arch = "x86_64")]
            assert_eq!(sub(tiny), 0.0);
        }
        assert!(sub(tiny) > 0.0, "flags restored");
    }
}
