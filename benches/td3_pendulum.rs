//! Wall time of TD3 on native Pendulum-v1, 5 epochs x 4000 steps, seed 0, Spinning Up's defaults
//! (run: `cargo bench --bench td3_pendulum`).
//!
//! The reference is Spinning Up's PyTorch TD3 on this machine: about 129 s for the same run
//! (6.6 ms per update). The target is at most a third of that. The machine's speed drifts, so
//! for a ratio from one session time `python benches/reference/td3_pytorch.py` (a PyTorch TD3
//! of the same shape) right before or after this bench, and compare the speed probes.

use std::time::Instant;

mod common;

use spinup::algos::td3::{td3, Td3Config};
use spinup::algos::Exec;
use spinup::algos::RunOptions;

const PYTORCH_SECONDS: f64 = 129.0;

/// CPU time of this process: on a busy machine it shows what the wall time would be on an idle one.
fn cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own.
    unsafe { libc::clock_gettime(libc::CLOCK_PROCESS_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

fn main() -> anyhow::Result<()> {
    let pendulum =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("Pendulum-v1")?) };
    let cfg = Td3Config {
        epochs: 5,
        seed: 0,
        ..Default::default()
    };
    let probe_before = common::probe_text();
    let (t, cpu0) = (Instant::now(), cpu_seconds());
    let run = td3(
        &pendulum,
        &cfg,
        RunOptions::quiet(None, "td3-bench"),
        &Exec::single(),
        &Default::default(),
    )?;
    let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - cpu0);

    // One round of update_every gradient steps every update_every env steps from update_after on.
    let total = cfg.steps_per_epoch * cfg.epochs;
    let rounds = (cfg.update_after..total)
        .filter(|t| t % cfg.update_every == 0)
        .count();
    let updates = rounds * cfg.update_every;
    let test_ret = run.column("AverageTestEpRet");
    println!(
        "td3 Pendulum-v1 {}x{} seed 0: {wall:.1} s wall ({cpu:.1} s CPU), {updates} updates",
        cfg.epochs, cfg.steps_per_epoch
    );
    println!(
        "  time per update (whole run / updates): {:.2} ms",
        wall * 1e3 / updates as f64
    );
    println!(
        "  ratio to Spinning Up's PyTorch TD3 ({PYTORCH_SECONDS:.0} s): {:.3} (target <= 0.333)",
        wall / PYTORCH_SECONDS
    );
    println!("  AverageTestEpRet by epoch: {test_ret:.1?}");
    println!(
        "  machine speed probe (one-thread [100,256]x[256,256] product): {probe_before} before, {} after",
        common::probe_text()
    );
    Ok(())
}
