//! Learning checks for DQN on native CartPole-v1 with its defaults: 25 epochs of 4000 steps
//! (100k environment steps), in deterministic mode so that every x86-64 machine gives the same
//! numbers. The measure is each seed's mean AverageTestEpRet (10 greedy
//! episodes per epoch) over the last 5 epochs (the last 20k steps). Issue #18's bar: the median
//! over seeds 0-4 reaches 450 (CartPole-v1's episodes end at 500); as one seed's luck matters,
//! the median over seeds 0-9 must reach it too. Double DQN: a median of 200 over seeds 0-2. The
//! seeds' results, and the 20-seed sweep behind the defaults, are in the README's benchmark page.

use spinup::algos::dqn::{dqn, DqnConfig};
use spinup::algos::{Exec, RunOptions};

fn cartpole() -> anyhow::Result<Box<dyn spinup::env::Env>> {
    Ok(spinup::env::make("CartPole-v1")?)
}

/// One seed's last-5-epoch mean AverageTestEpRet.
fn last5(name: &str, cfg: &DqnConfig, seed: u64) -> f64 {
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
    run.last_mean("AverageTestEpRet", 5)
}

/// Each seed's last-5-epoch mean AverageTestEpRet, and their median, in deterministic mode
/// (`--deterministic`): the bar has little room over seeds (in the 20-seed sweep behind the
/// defaults 12 of 20 seeds reach 450), so the test pins the numbers every x86-64 machine gives
/// instead of the ones this machine's vector unit happens to give. The seeds run two at a time.
fn last5_by_seed(name: &str, cfg: &DqnConfig, seeds: &[u64]) -> (Vec<f64>, f64) {
    spinup::nn::set_deterministic(true);
    let half = seeds.len().div_ceil(2);
    let res: Vec<f64> = std::thread::scope(|s| {
        let lanes: Vec<_> = seeds
            .chunks(half.max(1))
            .map(|lane| {
                s.spawn(move || {
                    lane.iter()
                        .map(|&seed| last5(name, cfg, seed))
                        .collect::<Vec<f64>>()
                })
            })
            .collect();
        lanes.into_iter().flat_map(|h| h.join().unwrap()).collect()
    });
    let mut sorted = res.clone();
    sorted.sort_by(f64::total_cmp);
    let n = sorted.len();
    let median = if n % 2 == 1 {
        sorted[n / 2]
    } else {
        (sorted[n / 2 - 1] + sorted[n / 2]) / 2.0
    };
    eprintln!("{name}: last-5-epoch means {res:.1?}, median {median:.1}");
    (res, median)
}

/// Issue #18's bar, over seeds 0-4 and, so that it does not rest on five draws, over 0-9.
#[test]
fn dqn_cartpole_learns_over_ten_seeds() {
    let cfg = DqnConfig::default();
    assert_eq!(
        cfg.steps_per_epoch * cfg.epochs,
        100_000,
        "within 100k env steps"
    );
    let seeds: Vec<u64> = (0..10).collect();
    let (res, median10) = last5_by_seed("dqn", &cfg, &seeds);
    let mut first5 = res[..5].to_vec();
    first5.sort_by(f64::total_cmp);
    let median5 = first5[2];
    assert!(
        median5 >= 450.0,
        "dqn: median last-5-epoch AverageTestEpRet over seeds 0-4 {median5:.1} < 450 ({res:.1?})"
    );
    // An even count: the mean of the middle two.
    assert!(
        median10 >= 450.0,
        "dqn: median over seeds 0-9 {median10:.1} < 450 ({res:.1?})"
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
