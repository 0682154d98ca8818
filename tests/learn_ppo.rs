//! Learning checks for PPO (bars from the foundation issue).

use spinup::algos::ppo::{ppo, PpoConfig};
use spinup::algos::Exec;
use spinup::algos::RunOptions;

fn cartpole() -> anyhow::Result<Box<dyn spinup::env::Env>> {
    Ok(spinup::env::make("CartPole-v1")?)
}

/// The bar over seeds 0-9 (20 epochs of 4000 steps each): at least 8 seeds with a last-5 mean
/// AverageEpRet of 450 or more, and a median of at least 450. That is what Spinning Up's
/// PyTorch PPO does on this task (benches/reference/ppo_pytorch_seeds.py: 8 or 9 of 10 seeds,
/// median about 480); any one seed may land below 450 on a correct implementation, so a bar
/// over given seeds would test luck. Every seed runs before the verdict.
#[test]
fn ppo_cartpole_learns_over_seeds_0_to_9() {
    let mut last5 = Vec::new();
    for seed in 0..10 {
        let cfg = PpoConfig {
            seed,
            epochs: 20,
            ..Default::default()
        };
        let t = std::time::Instant::now();
        let run = ppo(
            &cartpole,
            &cfg,
            RunOptions::quiet(None, "ppo"),
            &Exec::single(),
            &Default::default(),
        )
        .unwrap();
        let value = run.last_mean("AverageEpRet", 5);
        eprintln!(
            "seed {seed}: last-5 mean AverageEpRet {value:.1} in {:.1}s",
            t.elapsed().as_secs_f64()
        );
        last5.push(value);
    }
    let passing = last5.iter().filter(|v| **v >= 450.0).count();
    let mut sorted = last5.clone();
    sorted.sort_by(f64::total_cmp);
    let median = (sorted[4] + sorted[5]) / 2.0;
    let summary = format!(
        "last-5 means {:?}: {passing} of 10 at 450 or more, median {median:.1}",
        last5
            .iter()
            .map(|v| (v * 10.0).round() / 10.0)
            .collect::<Vec<_>>()
    );
    eprintln!("{summary}");
    assert!(passing >= 8 && median >= 450.0, "{summary}");
}
