//! A machine-speed probe printed beside the timed runs.
//!
//! The reference VM does not run at one speed: over a day the same binary has taken 35 s and
//! 53 s for the TD3 benchmark, with every part of the run slowing alike. The probe times one
//! fixed single-threaded matrix product (a TD3 hidden layer: [100, 256] x [256, 256]) before and
//! after the run, so that figures taken at different times can be told apart by the state the
//! machine was in. It is the best of 5 rounds of 200 products.

use std::time::Instant;

use candle_core::{Device, Tensor};

/// GFLOP/s of the probe product, or None if candle fails (the bench then says so).
pub fn speed_probe() -> Option<f64> {
    spinup::nn::single_threaded();
    let dev = Device::Cpu;
    let x = Tensor::randn(0f32, 1.0, (100, 256), &dev).ok()?;
    let w = Tensor::randn(0f32, 1.0, (256, 256), &dev).ok()?;
    let mut best = f64::MAX;
    for _ in 0..5 {
        let t = Instant::now();
        for _ in 0..200 {
            x.matmul(&w).ok()?;
        }
        best = best.min(t.elapsed().as_secs_f64() / 200.0);
    }
    Some(2.0 * 100.0 * 256.0 * 256.0 / best * 1e-9)
}

/// "probe 123 GFLOP/s" or a note that the probe failed.
pub fn probe_text() -> String {
    match speed_probe() {
        Some(g) => format!("{g:.0} GFLOP/s"),
        None => "failed".into(),
    }
}
