//! Wall time of PPO on CartPole-v1 with Spinning Up's defaults, 20 epochs x 4000 steps, seed 0,
//! one thread (run: `cargo bench --bench ppo_cartpole`).
//!
//! Spinning Up's PyTorch PPO takes about 48-65 s for the same run on this project's reference
//! machine (2-core Intel Xeon, one thread); the target is at most a fifth of that.

use std::time::Instant;

mod common;

use spinup::algos::ppo::{ppo, PpoConfig};
use spinup::algos::Exec;
use spinup::algos::RunOptions;

const SPINNING_UP_SECONDS: (f64, f64) = (48.0, 65.0);

fn main() {
    let env_fn =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("CartPole-v1")?) };
    let cfg = PpoConfig {
        seed: 0,
        epochs: 20,
        ..Default::default()
    };
    let probe_before = common::probe_text();
    let t = Instant::now();
    let run = match ppo(
        &env_fn,
        &cfg,
        RunOptions::quiet(None, "bench"),
        &Exec::single(),
        &Default::default(),
    ) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("ppo failed: {e:#}");
            std::process::exit(1);
        }
    };
    let secs = t.elapsed().as_secs_f64();
    println!(
        "PPO CartPole-v1 20x4000 seed 0: {secs:.1} s (last-5 AverageEpRet {:.1}); \
         Spinning Up PyTorch {:.0}-{:.0} s: ratio {:.2}-{:.2} of its time",
        run.last_mean("AverageEpRet", 5),
        SPINNING_UP_SECONDS.0,
        SPINNING_UP_SECONDS.1,
        secs / SPINNING_UP_SECONDS.1,
        secs / SPINNING_UP_SECONDS.0
    );
    println!(
        "  machine speed probe (one-thread [100,256]x[256,256] product): {probe_before} before, {} after",
        common::probe_text()
    );
}
