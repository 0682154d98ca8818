//! Wall time of PPO on CartPole-v1 (Spinning Up's defaults, 20 epochs x 4000 steps, seed 0) with
//! two data-parallel worker threads (`--cpu 2`) against one (run: `cargo bench --bench ppo_cpu`).
//!
//! Two workers each collect 2000 steps per epoch and average their gradients before every step,
//! so on two free cores the epoch should take a little over half as long. The ratio printed is
//! time(--cpu 2) / time(--cpu 1); on a loaded machine it says more about the load than the code.

use std::time::Instant;

use spinup::algos::ppo::{ppo, PpoConfig};
use spinup::algos::{Exec, RunOptions};

fn main() {
    let env_fn =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("CartPole-v1")?) };
    let cfg = PpoConfig {
        seed: 0,
        epochs: 20,
        ..Default::default()
    };
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let mut secs = Vec::new();
    for cpu in [1, 2] {
        let t = Instant::now();
        let run = match ppo(
            &env_fn,
            &cfg,
            RunOptions::quiet(None, "bench"),
            &Exec {
                cpu,
                ..Default::default()
            },
            &Default::default(),
        ) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("ppo --cpu {cpu} failed: {e:#}");
                std::process::exit(1);
            }
        };
        let s = t.elapsed().as_secs_f64();
        println!(
            "PPO CartPole-v1 20x4000 seed 0, --cpu {cpu}: {s:.1} s (last-5 AverageEpRet {:.1})",
            run.last_mean("AverageEpRet", 5)
        );
        secs.push(s);
    }
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into());
    println!(
        "wall-time ratio --cpu 2 / --cpu 1: {:.2} ({cores} cores, load average {load} at the end)",
        secs[1] / secs[0]
    );
}
