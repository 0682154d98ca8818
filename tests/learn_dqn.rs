//! Learning checks for DQN on native CartPole-v1 with its defaults: 10 epochs of 10000 steps
//! (100k environment steps), seeds 0-4. The measure is each seed's mean AverageTestEpRet (10
//! greedy episodes per epoch) over the last 5 epochs; the median over the seeds must reach 450
//! for DQN (CartPole-v1's episodes end at 500; issue #18's bar, still open), and 200 for double
//! DQN over seeds 0-2. The seeds' results are in the README's benchmark page.

use spinup::algos::dqn::{dqn, DqnConfig};
use spinup::algos::{Exec, RunOptions};

fn cartpole() -> anyhow::Result<Box<dyn spinup::env::Env>> {
    Ok(spinup::env::make("CartPole-v1")?)
}

/// Each seed's last-5-epoch mean AverageTestEpRet, and their median.
fn last5_by_seed(name: &str, cfg: &DqnConfig, seeds: &[u64]) -> (Vec<f64>, f64) {
    let mut res = Vec::new();
    for &seed in seeds {
        let t = std::time::Instant::now();
        let cfg = DqnConfig {
            seed,
            ..cfg.clone()
        };
        let run = dqn(
            &cartpole,
            &cfg,
            RunOptions::quiet(None, name),
            &Exec::default(),
            &Default::default(),
        )
        .unwrap();
        let test_ret = run.column("AverageTestEpRet");
        assert_eq!(test_ret.len(), cfg.epochs, "{name}: one row per epoch");
        eprintln!(
            "{name} seed {seed}: AverageTestEpRet by epoch {test_ret:.0?} in {:.1}s",
            t.elapsed().as_secs_f64()
        );
        res.push(run.last_mean("AverageTestEpRet", 5));
    }
    let mut sorted = res.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    eprintln!("{name}: last-5-epoch means {res:.1?}, median {median:.1}");
    (res, median)
}

/// Issue #18's bar. Not met yet with any settings tried (README, Benchmarks: DQN): the runs
/// reach 500 and then fall back, so the last five epochs' mean stays below 450 for some seeds.
/// Run it with `cargo test --release --test learn_dqn -- --ignored`.
#[test]
#[ignore = "open: issue #18's bar (median >= 450) is not met yet; see the README's DQN benchmark"]
fn dqn_cartpole_learns_over_five_seeds() {
    let cfg = DqnConfig::default();
    assert_eq!(
        cfg.steps_per_epoch * cfg.epochs,
        100_000,
        "within 100k env steps"
    );
    let (_, median) = last5_by_seed("dqn", &cfg, &[0, 1, 2, 3, 4]);
    assert!(
        median >= 450.0,
        "dqn: median last-5-epoch AverageTestEpRet {median:.1} < 450"
    );
}

#[test]
fn double_dqn_cartpole_learns() {
    let cfg = DqnConfig {
        double: true,
        ..Default::default()
    };
    let (_, median) = last5_by_seed("double dqn", &cfg, &[0, 1, 2]);
    // A uniform-random policy scores about 22 and a constant one about 9.
    assert!(
        median >= 200.0,
        "double dqn: median last-5-epoch AverageTestEpRet {median:.1} < 200"
    );
}
