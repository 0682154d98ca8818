//! Wall time of DQN on native CartPole-v1 with its defaults (10 epochs x 10000 steps, seed 0),
//! and of the same run on Gymnasium's CartPole-v1 through the bridge
//! (run: `cargo bench --bench dqn_cartpole`).
//!
//! The reference is `benches/reference/dqn_pytorch.py`, a PyTorch DQN of CleanRL's shape with
//! the same settings on Gymnasium's CartPole-v1, one thread. Run it right before or after this
//! bench (the machine's speed drifts; compare the speed probes) and divide: the target is at
//! most 1/5 of its time. The README's benchmark page has the figures.

use std::time::Instant;

mod common;

use spinup::algos::dqn::{dqn, DqnConfig};
use spinup::algos::{Exec, RunOptions};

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

fn timed(env_id: &'static str, cfg: &DqnConfig) -> anyhow::Result<()> {
    let env_fn =
        move || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make(env_id)?) };
    let (t, cpu0) = (Instant::now(), cpu_seconds());
    let run = dqn(
        &env_fn,
        cfg,
        RunOptions::quiet(None, "dqn-bench"),
        &Exec::default(),
        &Default::default(),
    )?;
    let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - cpu0);
    let total = cfg.steps_per_epoch * cfg.epochs;
    let updates = (cfg.start_steps..total)
        .filter(|t| t % cfg.update_every == 0)
        .count();
    println!(
        "dqn {env_id} {}x{} seed {}: {wall:.2} s wall ({cpu:.2} s CPU), {updates} updates, {:.3} ms per update (whole run / updates)",
        cfg.epochs,
        cfg.steps_per_epoch,
        cfg.seed,
        wall * 1e3 / updates.max(1) as f64
    );
    println!(
        "  AverageTestEpRet by epoch: {:.0?}",
        run.column("AverageTestEpRet")
    );
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let cfg = DqnConfig::default();
    let probe_before = common::probe_text();
    timed("CartPole-v1", &cfg)?;
    if cfg!(feature = "gymnasium") {
        // Gymnasium's own CartPole, as the PyTorch reference uses it.
        if let Err(e) = timed("gym:CartPole-v1", &cfg) {
            println!("  (Gymnasium CartPole-v1 not timed: {e})");
        }
    }
    println!(
        "  machine speed probe (one-thread [100,256]x[256,256] product): {probe_before} before, {} after",
        common::probe_text()
    );
    println!("  reference: python benches/reference/dqn_pytorch.py (same settings), right before or after");
    Ok(())
}
