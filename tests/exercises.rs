//! The graded exercises, end to end.
//!
//! - Every worked solution passes its grader, and every untouched starting file (the pristine
//!   copies in `src/grade/stubs/`) fails it with a helpful message rather than a panic. The
//!   files are compiled into this test with `#[path]` modules and handed to the graders
//!   in-process.
//! - Deliberately wrong implementations of 1.1 and 1.3, one per named mistake, each fail with
//!   that mistake's message.
//! - A compile error in an exercise is reported cleanly by `check`'s build step (exit 1, the
//!   compiler's message shown), on a scratch copy of the exercises crate: the real file is
//!   never touched.
//! - The learning runs with seed 0 (1.2 on InvertedPendulum-rs-v0, 1.3 on Pendulum-v1).
//!
//! The 5-seed sweeps on both the native and the MuJoCo environments are `#[ignore]`d; run them
//! with
//!
//! ```text
//! cargo test --release --test exercises -- --ignored --nocapture
//! ```
//!
//! (the MuJoCo ones print a note and return early when Gymnasium with MuJoCo is not installed).

use candle_core::{Result, Tensor, D};
use spinup::algos::td3::{Batch, QInfo, Td3ActorCritic, Td3Config};
use spinup::grade::events::{Event, Outcome, Reporter};
use spinup::grade::report::Request;
use spinup::grade::{ex1_1, ex1_2, ex1_3, ex2_2};
use spinup::nn::distributions::LOG_2PI;

#[path = "common/deps.rs"]
mod deps;

#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise1_1_soln.rs"]
mod soln1_1;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise1_2_soln.rs"]
mod soln1_2;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise1_3_soln.rs"]
mod soln1_3;
#[allow(dead_code, unused_imports)]
#[path = "../solutions/src/bin/exercise2_2_soln.rs"]
mod soln2_2;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise1_1.rs"]
mod stub1_1;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise1_2.rs"]
mod stub1_2;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise1_3.rs"]
mod stub1_3;
#[allow(dead_code, unused_imports)]
#[path = "../src/grade/stubs/exercise2_2.rs"]
mod stub2_2;

#[path = "common/grading.rs"]
mod grading;
use grading::{failed_checks, graded, quick};

// ---------------------------------------------------------------------------------------------
// 1.1
// ---------------------------------------------------------------------------------------------

#[test]
fn solution_1_1_passes_and_the_stub_fails_with_a_message() {
    for seed in [0, 1, 2] {
        let (out, ev) = graded(|r| ex1_1::grade(&soln1_1::gaussian_likelihood, &quick(seed), r));
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, ev) = graded(|r| ex1_1::grade(&stub1_1::gaussian_likelihood, &quick(0), r));
    assert!(!out.passed);
    assert!(out.message.contains("still the stub"), "{}", out.message);
    assert!(!failed_checks(&ev).is_empty());
}

/// (x - mu) / sigma, per element.
fn z(x: &Tensor, mu: &Tensor, ls: &Tensor) -> Result<Tensor> {
    x.broadcast_sub(mu)?.broadcast_div(&ls.exp()?)
}

fn no_constant(x: &Tensor, mu: &Tensor, ls: &Tensor) -> Result<Tensor> {
    (z(x, mu, ls)?.sqr()? * -0.5)?
        .broadcast_sub(ls)?
        .sum(D::Minus1)
}

fn divides_by_log_std(x: &Tensor, mu: &Tensor, ls: &Tensor) -> Result<Tensor> {
    let zz = x.broadcast_sub(mu)?.broadcast_div(ls)?;
    let k = x.dim(D::Minus1)? as f64;
    (zz.sqr()? * -0.5)?
        .broadcast_sub(ls)?
        .sum(D::Minus1)?
        .affine(1.0, -0.5 * k * LOG_2PI)
}

fn std_in_log_term(x: &Tensor, mu: &Tensor, ls: &Tensor) -> Result<Tensor> {
    let k = x.dim(D::Minus1)? as f64;
    (z(x, mu, ls)?.sqr()? * -0.5)?
        .broadcast_sub(&ls.exp()?)?
        .sum(D::Minus1)?
        .affine(1.0, -0.5 * k * LOG_2PI)
}

fn sums_over_the_batch(x: &Tensor, mu: &Tensor, ls: &Tensor) -> Result<Tensor> {
    let k = x.dim(D::Minus1)? as f64;
    (z(x, mu, ls)?.sqr()? * -0.5)?
        .broadcast_sub(ls)?
        .sum(0)?
        .affine(1.0, -0.5 * k * LOG_2PI)
}

fn keeps_the_axis(x: &Tensor, mu: &Tensor, ls: &Tensor) -> Result<Tensor> {
    let k = x.dim(D::Minus1)? as f64;
    (z(x, mu, ls)?.sqr()? * -0.5)?
        .broadcast_sub(ls)?
        .sum_keepdim(D::Minus1)?
        .affine(1.0, -0.5 * k * LOG_2PI)
}

fn panics(_x: &Tensor, _mu: &Tensor, _ls: &Tensor) -> Result<Tensor> {
    let v: Vec<f32> = Vec::new();
    Tensor::new(v[5], &candle_core::Device::Cpu)
}

#[test]
fn wrong_1_1_implementations_are_named() {
    use ex1_1::Mistake;
    type F = fn(&Tensor, &Tensor, &Tensor) -> Result<Tensor>;
    let cases: [(F, Mistake); 5] = [
        (no_constant, Mistake::NoConstant),
        (divides_by_log_std, Mistake::DividedByLogStd),
        (std_in_log_term, Mistake::StdInLogTerm),
        (sums_over_the_batch, Mistake::WrongAxis),
        (keeps_the_axis, Mistake::KeptLastAxis),
    ];
    for (f, mistake) in cases {
        let (out, _) = graded(|r| ex1_1::grade(&f, &quick(0), r));
        assert!(!out.passed, "{mistake:?} passed");
        assert!(
            out.message.contains(mistake.message()),
            "{mistake:?}: {}",
            out.message
        );
    }
    // Sums over the batch when batch == dim: the shape is right, the values name the mistake.
    let (_, ev) = graded(|r| ex1_1::grade(&sums_over_the_batch, &quick(0), r));
    let fails = failed_checks(&ev);
    assert!(
        fails
            .iter()
            .any(|m| m.contains("batch 7 x dim 7") && m.contains(Mistake::WrongAxis.message())),
        "{fails:#?}"
    );
}

#[test]
fn a_panic_in_1_1_is_a_failed_check() {
    let (out, _) = graded(|r| ex1_1::grade(&panics, &quick(0), r));
    assert!(!out.passed);
    assert!(
        out.message.contains("panicked") && out.message.contains("index out of bounds"),
        "{}",
        out.message
    );
}

#[test]
fn check_1_1_answers_quickly() {
    let t = std::time::Instant::now();
    let (out, _) = graded(|r| ex1_1::grade(&soln1_1::gaussian_likelihood, &quick(0), r));
    assert!(out.passed);
    let s = t.elapsed().as_secs_f64();
    eprintln!("1.1 grading took {s:.3} s");
    assert!(s < 2.0, "{s} s");
}

// ---------------------------------------------------------------------------------------------
// 1.2
// ---------------------------------------------------------------------------------------------

#[test]
fn solution_1_2_passes_the_quick_checks_and_the_stub_fails_with_a_message() {
    let (out, ev) = graded(|r| {
        ex1_2::grade(
            &soln1_2::mlp,
            &soln1_2::DiagonalGaussian::new,
            soln1_2::MlpGaussianActor::new,
            &quick(0),
            r,
        )
    });
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    let (out, _) = graded(|r| {
        ex1_2::grade(
            &stub1_2::mlp,
            &stub1_2::DiagonalGaussian::new,
            stub1_2::MlpGaussianActor::new,
            &quick(0),
            r,
        )
    });
    assert!(!out.passed);
    assert!(
        out.message.contains("mlp is not written yet"),
        "{}",
        out.message
    );
    // With mlp written but the rest still the stub: the sample is named.
    let (out, _) = graded(|r| {
        ex1_2::grade(
            &soln1_2::mlp,
            &stub1_2::DiagonalGaussian::new,
            stub1_2::MlpGaussianActor::new,
            &quick(0),
            r,
        )
    });
    assert!(
        out.message.contains("every sample equals the mean"),
        "{}",
        out.message
    );
    let (out, _) = graded(|r| {
        ex1_2::grade(
            &soln1_2::mlp,
            &soln1_2::DiagonalGaussian::new,
            stub1_2::MlpGaussianActor::new,
            &quick(0),
            r,
        )
    });
    assert!(
        out.message.contains("MlpGaussianActor::new") && out.message.contains("not written yet"),
        "{}",
        out.message
    );
}

fn learn_1_2(seed: u64, env: &str) -> (Outcome, Vec<f64>, f64) {
    let t = std::time::Instant::now();
    let req = Request {
        seed,
        env: Some(env.to_string()),
        ..Default::default()
    };
    let (out, ev) = graded(|r| {
        ex1_2::grade(
            &soln1_2::mlp,
            &soln1_2::DiagonalGaussian::new,
            soln1_2::MlpGaussianActor::new,
            &req,
            r,
        )
    });
    let rets: Vec<f64> = ev
        .lock()
        .unwrap()
        .iter()
        .filter_map(|e| match e {
            Event::Epoch { row, .. } => row.get("AverageEpRet"),
            _ => None,
        })
        .collect();
    let secs = t.elapsed().as_secs_f64();
    eprintln!(
        "1.2 {env} seed {seed}: {} in {secs:.1} s; AverageEpRet {:?}",
        out.message,
        rets.iter().map(|r| r.round()).collect::<Vec<_>>()
    );
    (out, rets, secs)
}

#[test]
fn solution_1_2_learns_inverted_pendulum_native_seed_0() {
    let (out, rets, _) = learn_1_2(0, "InvertedPendulum-rs-v0");
    assert_eq!(rets.len(), ex1_2::EPOCHS);
    assert!(out.passed, "{out:?}");
}

#[test]
#[ignore = "5 seeds of 20 epochs; run with --ignored"]
fn solution_1_2_learns_for_seeds_0_to_4_native() {
    let fails: Vec<String> = (0..5)
        .filter_map(|s| {
            Some(learn_1_2(s, "InvertedPendulum-rs-v0"))
                .filter(|(o, _, _)| !o.passed)
                .map(|(o, _, _)| format!("seed {s}: {}", o.message))
        })
        .collect();
    assert!(fails.is_empty(), "{fails:#?}");
}

fn mujoco_or_note(what: &str) -> bool {
    deps::require(
        &format!("Gymnasium with MuJoCo (for {what})"),
        spinup::env::gym::mujoco_available(),
    )
}

#[test]
#[ignore = "5 seeds of 20 epochs on MuJoCo; run with --ignored"]
fn solution_1_2_learns_for_seeds_0_to_4_mujoco() {
    if !mujoco_or_note("1.2 on InvertedPendulum-v5") {
        return;
    }
    let fails: Vec<String> = (0..5)
        .filter_map(|s| {
            Some(learn_1_2(s, "InvertedPendulum-v5"))
                .filter(|(o, _, _)| !o.passed)
                .map(|(o, _, _)| format!("seed {s}: {}", o.message))
        })
        .collect();
    assert!(fails.is_empty(), "{fails:#?}");
}

// ---------------------------------------------------------------------------------------------
// 1.3
// ---------------------------------------------------------------------------------------------

type LossQ =
    fn(&Td3ActorCritic, &Td3ActorCritic, &Batch, &Tensor, &Td3Config) -> Result<(Tensor, QInfo)>;

#[test]
fn solution_1_3_passes_stage_one_and_the_stub_fails_with_a_message() {
    for seed in [0, 5] {
        let (out, ev) = graded(|r| {
            ex1_3::grade(
                &soln1_3::compute_loss_q,
                &soln1_3::compute_loss_pi,
                &quick(seed),
                r,
            )
        });
        assert!(out.passed, "seed {seed}: {out:?} {:?}", failed_checks(&ev));
    }
    let (out, _) = graded(|r| {
        ex1_3::grade(
            &stub1_3::compute_loss_q,
            &stub1_3::compute_loss_pi,
            &quick(0),
            r,
        )
    });
    assert!(!out.passed);
    assert!(
        out.message.contains("loss_q is 0") && out.message.contains("stub"),
        "{}",
        out.message
    );
    let (out, _) = graded(|r| {
        ex1_3::grade(
            &soln1_3::compute_loss_q,
            &stub1_3::compute_loss_pi,
            &quick(0),
            r,
        )
    });
    assert!(out.message.contains("loss_pi is 0"), "{}", out.message);
}

/// The solution's Q loss with one part written wrong, as a learner might.
struct Wrong {
    clip_noise: bool,
    clip_action: bool,
    use_min: bool,
    done_mask: bool,
    gamma: bool,
}

const RIGHT: Wrong = Wrong {
    clip_noise: true,
    clip_action: true,
    use_min: true,
    done_mask: true,
    gamma: true,
};

fn wrong_loss_q(
    w: &Wrong,
    ac: &Td3ActorCritic,
    ac_targ: &Td3ActorCritic,
    data: &Batch,
    noise: &Tensor,
    cfg: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    let (o, a, r, o2, d) = (&data.obs, &data.act, &data.rew, &data.obs2, &data.done);
    let q1 = ac.q1.forward(o, a)?;
    let q2 = ac.q2.forward(o, a)?;
    let mut eps = (noise * cfg.target_noise)?;
    if w.clip_noise {
        eps = eps.clamp(-cfg.noise_clip, cfg.noise_clip)?;
    }
    let mut a2 = (ac_targ.pi.forward(o2)? + eps)?;
    if w.clip_action {
        a2 = a2.clamp(-ac_targ.pi.act_limit, ac_targ.pi.act_limit)?;
    }
    let t1 = ac_targ.q1.forward(o2, &a2)?;
    let t2 = ac_targ.q2.forward(o2, &a2)?;
    let qt = if w.use_min { t1.minimum(&t2)? } else { t1 };
    let mask = if w.done_mask {
        d.affine(-1.0, 1.0)?
    } else {
        d.ones_like()?
    };
    let g = if w.gamma { cfg.gamma } else { 1.0 };
    let backup = (r + (mask * g)?.mul(&qt)?)?.detach();
    let loss = ((&q1 - &backup)?.sqr()?.mean_all()? + (&q2 - &backup)?.sqr()?.mean_all()?)?;
    Ok((
        loss,
        QInfo {
            q1_vals: q1.to_vec1()?,
            q2_vals: q2.to_vec1()?,
        },
    ))
}

fn no_noise_clip(
    ac: &Td3ActorCritic,
    t: &Td3ActorCritic,
    b: &Batch,
    n: &Tensor,
    c: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    wrong_loss_q(
        &Wrong {
            clip_noise: false,
            ..RIGHT
        },
        ac,
        t,
        b,
        n,
        c,
    )
}
fn no_action_clip(
    ac: &Td3ActorCritic,
    t: &Td3ActorCritic,
    b: &Batch,
    n: &Tensor,
    c: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    wrong_loss_q(
        &Wrong {
            clip_action: false,
            ..RIGHT
        },
        ac,
        t,
        b,
        n,
        c,
    )
}
fn q1_only(
    ac: &Td3ActorCritic,
    t: &Td3ActorCritic,
    b: &Batch,
    n: &Tensor,
    c: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    wrong_loss_q(
        &Wrong {
            use_min: false,
            ..RIGHT
        },
        ac,
        t,
        b,
        n,
        c,
    )
}
fn no_done_mask(
    ac: &Td3ActorCritic,
    t: &Td3ActorCritic,
    b: &Batch,
    n: &Tensor,
    c: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    wrong_loss_q(
        &Wrong {
            done_mask: false,
            ..RIGHT
        },
        ac,
        t,
        b,
        n,
        c,
    )
}
fn no_gamma(
    ac: &Td3ActorCritic,
    t: &Td3ActorCritic,
    b: &Batch,
    n: &Tensor,
    c: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    wrong_loss_q(
        &Wrong {
            gamma: false,
            ..RIGHT
        },
        ac,
        t,
        b,
        n,
        c,
    )
}
fn right(
    ac: &Td3ActorCritic,
    t: &Td3ActorCritic,
    b: &Batch,
    n: &Tensor,
    c: &Td3Config,
) -> Result<(Tensor, QInfo)> {
    wrong_loss_q(&RIGHT, ac, t, b, n, c)
}

/// Q1 evaluated at pi(s) is maximised, not minimised.
fn ascending_pi(ac: &Td3ActorCritic, data: &Batch) -> Result<Tensor> {
    ac.q1
        .forward(&data.obs, &ac.pi.forward(&data.obs)?)?
        .mean_all()
}

#[test]
fn wrong_1_3_implementations_are_named_by_part() {
    let cases: [(LossQ, &str); 5] = [
        (no_noise_clip, "The part that differs: noise clipping"),
        (no_action_clip, "The part that differs: action clipping"),
        (q1_only, "The part that differs: min of the two Qs"),
        (no_done_mask, "The part that differs: done mask"),
        (no_gamma, "The part that differs: gamma"),
    ];
    for (f, part) in cases {
        let (out, _) = graded(|r| ex1_3::grade(&f, &soln1_3::compute_loss_pi, &quick(0), r));
        assert!(!out.passed, "{part}: passed");
        assert!(out.message.contains(part), "{part}: {}", out.message);
    }
    // The helper itself, with nothing wrong, passes: the mistakes above are the only difference.
    let (out, _) = graded(|r| ex1_3::grade(&right, &soln1_3::compute_loss_pi, &quick(0), r));
    assert!(out.passed, "{out:?}");
    let (out, _) = graded(|r| ex1_3::grade(&right, &ascending_pi, &quick(0), r));
    assert!(
        out.message.contains("the sign is flipped"),
        "{}",
        out.message
    );
}

fn learn_1_3(seed: u64, env: &str) -> (Outcome, f64) {
    let t = std::time::Instant::now();
    let req = Request {
        seed,
        env: Some(env.to_string()),
        ..Default::default()
    };
    let (out, ev) =
        graded(|r| ex1_3::grade(&soln1_3::compute_loss_q, &soln1_3::compute_loss_pi, &req, r));
    let rets: Vec<f64> = ev
        .lock()
        .unwrap()
        .iter()
        .filter_map(|e| match e {
            Event::Epoch { row, .. } => row.get("AverageTestEpRet"),
            _ => None,
        })
        .collect();
    let secs = t.elapsed().as_secs_f64();
    eprintln!(
        "1.3 {env} seed {seed}: {} in {secs:.1} s; AverageTestEpRet {:?}",
        out.message,
        rets.iter().map(|r| r.round()).collect::<Vec<_>>()
    );
    (out, secs)
}

#[test]
fn solution_1_3_learns_pendulum_seed_0() {
    let (out, _) = learn_1_3(0, "Pendulum-v1");
    assert!(out.passed, "{out:?}");
}

#[test]
#[ignore = "5 seeds of 5 short epochs on Pendulum-v1; run with --ignored"]
fn solution_1_3_learns_for_seeds_0_to_4_native() {
    let fails: Vec<String> = (0..5)
        .filter_map(|s| {
            Some(learn_1_3(s, "Pendulum-v1"))
                .filter(|(o, _)| !o.passed)
                .map(|(o, _)| format!("seed {s}: {}", o.message))
        })
        .collect();
    assert!(fails.is_empty(), "{fails:#?}");
}

#[test]
#[ignore = "5 seeds of 10 epochs on HalfCheetah; run with --ignored"]
fn solution_1_3_learns_for_seeds_0_to_4_mujoco() {
    if !mujoco_or_note("1.3 on HalfCheetah-v5") {
        return;
    }
    let fails: Vec<String> = (0..5)
        .filter_map(|s| {
            Some(learn_1_3(s, "HalfCheetah-v5"))
                .filter(|(o, _)| !o.passed)
                .map(|(o, _)| format!("seed {s}: {}", o.message))
        })
        .collect();
    assert!(fails.is_empty(), "{fails:#?}");
}

// ---------------------------------------------------------------------------------------------
// 2.2
// ---------------------------------------------------------------------------------------------

#[test]
fn solution_2_2_passes_and_the_bugged_stub_fails_with_a_message() {
    let (out, ev) = graded(|r| ex2_2::grade(&soln2_2::build_actor_critic, &quick(0), r));
    assert!(out.passed, "{out:?} {:?}", failed_checks(&ev));
    let (out, _) = graded(|r| ex2_2::grade(&stub2_2::build_actor_critic, &quick(0), r));
    assert!(!out.passed);
    assert!(
        out.message.contains("mean squared Bellman error"),
        "{}",
        out.message
    );
}

// ---------------------------------------------------------------------------------------------
// The starting files
// ---------------------------------------------------------------------------------------------

/// The exercise files in the repository are the pristine stubs: each file equals its copy in
/// `src/grade/stubs/`, in the working tree or, where a learner has edited it, as committed in
/// git's HEAD. Outside a git checkout an edited file fails the test.
#[test]
fn exercise_files_match_the_embedded_stubs() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut checked = 0;
    for ex in spinup::grade::EXERCISES {
        let (Some(file), Some(stub)) = (ex.file(), ex.stub) else {
            continue;
        };
        checked += 1;
        let working = std::fs::read_to_string(root.join(&file)).unwrap_or_default();
        if working == stub {
            continue;
        }
        let committed = std::process::Command::new("git")
            .arg("-C")
            .arg(root)
            .arg("show")
            .arg(format!("HEAD:{}", file.display()))
            .output()
            .ok()
            .filter(|out| out.status.success())
            .map(|out| String::from_utf8_lossy(&out.stdout).into_owned());
        assert!(
            committed.as_deref() == Some(stub),
            "{} differs from its copy in src/grade/stubs/ (in the working tree{}): keep the \
             two identical",
            file.display(),
            if committed.is_some() {
                " and as committed"
            } else {
                "; no git checkout to compare with"
            }
        );
    }
    assert!(checked >= 4, "only {checked} exercise files were compared");
}

// ---------------------------------------------------------------------------------------------
// A compile error
// ---------------------------------------------------------------------------------------------

/// The `[profile.*]` sections of the workspace's Cargo.toml, so that the scratch workspace
/// builds with the same settings (and reuses the compiled dependencies).
fn profile_sections(manifest: &str) -> String {
    let mut out = String::new();
    let mut in_profile = false;
    for line in manifest.lines() {
        if line.starts_with('[') {
            in_profile = line.starts_with("[profile");
        }
        if in_profile {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// A scratch workspace: a copy of `exercises/` depending on this package, with `file` written
/// as its exercise1_1.rs.
fn scratch_workspace(file: &str) -> tempfile::TempDir {
    scratch_workspace_with(&[("exercise1_1", file)])
}

/// A scratch workspace: a copy of `exercises/` depending on this package, holding only the
/// given binaries (name, source).
fn scratch_workspace_with(bins: &[(&str, &str)]) -> tempfile::TempDir {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = tempfile::tempdir().unwrap();
    let ws = tmp.path();
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    std::fs::write(
        ws.join("Cargo.toml"),
        format!(
            "[workspace]\nmembers = [\"exercises\"]\nresolver = \"2\"\n\n{}",
            profile_sections(&manifest)
        ),
    )
    .unwrap();
    std::fs::copy(root.join("Cargo.lock"), ws.join("Cargo.lock")).unwrap();
    std::fs::create_dir_all(ws.join("exercises/src/bin")).unwrap();
    let member = std::fs::read_to_string(root.join("exercises/Cargo.toml")).unwrap();
    let member = member.replace(
        "path = \"..\"",
        &format!("path = {:?}", root.display().to_string()),
    );
    std::fs::write(ws.join("exercises/Cargo.toml"), member).unwrap();
    std::fs::copy(
        root.join("exercises/build.rs"),
        ws.join("exercises/build.rs"),
    )
    .unwrap();
    for (bin, text) in bins {
        std::fs::write(ws.join(format!("exercises/src/bin/{bin}.rs")), text).unwrap();
    }
    tmp
}

/// `spinup-tutor check 1.1` on a scratch workspace (a copy of `exercises/` with an error put
/// into exercise1_1.rs, depending on this package): exit 1, the compiler's message shown,
/// NOT YET, and the real exercise file untouched.
#[test]
fn a_compile_error_is_reported_cleanly() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let real = root.join("exercises/src/bin/exercise1_1.rs");
    let before = std::fs::read(&real).unwrap();

    let stub = spinup::grade::find("1.1").and_then(|e| e.stub).unwrap();
    let broken = stub.replace(
        "    x.zeros_like()?.sum(D::Minus1)\n",
        "    let oops: u32 = x.zeros_like()?;\n    x.zeros_like()?.sum(D::Minus1)\n",
    );
    assert_ne!(broken, stub, "the error was not injected");
    let tmp = scratch_workspace(&broken);
    let ws = tmp.path();

    // Build into the same target directory as this test, so compiled dependencies are reused.
    let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let target = exe.parent().and_then(|p| p.parent()).unwrap().to_path_buf();
    let out = std::process::Command::new(&exe)
        .args(["check", "1.1"])
        .env("SPINUP_TUTOR_WORKSPACE", ws)
        .env("SPINUP_TUTOR_HOME", ws.join("home"))
        .env("CARGO_TARGET_DIR", &target)
        .env("NO_COLOR", "1")
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(1),
        "stdout:\n{stdout}\nstderr:\n{stderr}"
    );
    assert!(
        stderr.contains("error[E0308]") && stderr.contains("exercise1_1.rs"),
        "the compiler's message is shown:\n{stderr}"
    );
    assert!(
        stdout.contains("NOT YET") && stdout.contains("does not compile yet"),
        "{stdout}"
    );
    assert!(
        !stdout.contains("panicked") && !stderr.contains("panicked"),
        "{stdout}\n{stderr}"
    );
    assert_eq!(
        std::fs::read(&real).unwrap(),
        before,
        "the real exercise file must not change"
    );
    // The progress records an attempt, not a pass.
    let state = std::fs::read_to_string(ws.join("home/exercises.json")).unwrap();
    assert!(
        state.contains("\"checks\": 1") && state.contains("\"passed\": false"),
        "{state}"
    );

    // The same with --json: one event per line, the diagnostics as build events.
    let out = std::process::Command::new(&exe)
        .args(["check", "1.1", "--json"])
        .env("SPINUP_TUTOR_WORKSPACE", ws)
        .env("SPINUP_TUTOR_HOME", ws.join("home"))
        .env("CARGO_TARGET_DIR", &target)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let events: Vec<Event> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| Event::parse(l).unwrap_or_else(|| panic!("not an event: {l}")))
        .collect();
    assert!(
        matches!(events.first(), Some(Event::Start { exercise, .. }) if exercise == "1.1"),
        "{events:?}"
    );
    assert!(
        matches!(events.last(), Some(Event::Verdict { passed: false, .. })),
        "{events:?}"
    );
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::Build { line } if line.contains("error[E0308]"))),
        "{events:?}"
    );
    assert_eq!(std::fs::read(&real).unwrap(), before);
}

/// With `RUST_BACKTRACE=1` set, a panic on a candle error in the learner's code (whose message
/// carries candle's backtrace) is reported by its message and place, with no frames.
#[test]
fn a_panic_in_the_learners_code_shows_no_backtrace() {
    let stub = spinup::grade::find("1.1").and_then(|e| e.stub).unwrap();
    let panicking = stub.replace(
        "    x.zeros_like()?.sum(D::Minus1)\n",
        "    x.broadcast_sub(&mu.t().unwrap()).unwrap().sum(D::Minus1)\n",
    );
    assert_ne!(panicking, stub, "the panic was not injected");
    let tmp = scratch_workspace(&panicking);
    let ws = tmp.path();
    let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let target = exe.parent().and_then(|p| p.parent()).unwrap().to_path_buf();
    let out = std::process::Command::new(&exe)
        .args(["check", "1.1"])
        .env("SPINUP_TUTOR_WORKSPACE", ws)
        .env("SPINUP_TUTOR_HOME", ws.join("home"))
        .env("CARGO_TARGET_DIR", &target)
        .env("NO_COLOR", "1")
        .env("RUST_BACKTRACE", "1")
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(
        stdout.contains("gaussian_likelihood panicked") && stdout.contains("shape mismatch"),
        "{stdout}"
    );
    for shown in [&stdout, &stderr] {
        assert!(
            !shown.contains("candle_core::")
                && !shown.contains("stack backtrace")
                && !shown.contains("lang_start"),
            "a backtrace reached the learner:\n{shown}"
        );
    }
}

/// `check --json` prints one event per line, starting with `start` and ending with `verdict`,
/// and unknown ids are a usage error (exit 2).
#[test]
fn check_json_and_usage_errors() {
    let exe = env!("CARGO_BIN_EXE_spinup-tutor");
    let home = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(exe)
        .args(["check", "9.9"])
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no exercise '9.9'"));
    let out = std::process::Command::new(exe)
        .args(["hint", "1.1"])
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stdout).contains("Hint 1 of 4"));
    let out = std::process::Command::new(exe)
        .args(["hint", "1.1"])
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("Hint 2 of 4"),
        "hints progress"
    );
    let out = std::process::Command::new(exe)
        .args(["solution", "1.1"])
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "no solution before a pass");
    let out = std::process::Command::new(exe)
        .args(["solution", "1.1", "--force"])
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("pub fn gaussian_likelihood"));
    let out = std::process::Command::new(exe)
        .args(["list"])
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("1.1") && text.contains("2.2") && text.contains("Gaussian log-likelihood"),
        "{text}"
    );
    let out = std::process::Command::new(exe)
        .args(["reset", "2.1", "--yes"])
        .env("SPINUP_TUTOR_HOME", home.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "2.1 has no file to reset");
}

// ---------------------------------------------------------------------------------------------
// The meta-test over the whole track
// ---------------------------------------------------------------------------------------------

/// Run an exercise program with the quick request (and RUST_BACKTRACE=1): its verdict, exit
/// code, stdout and stderr.
fn run_quick(exe: &std::path::Path) -> (Option<(bool, String)>, Option<i32>, String, String) {
    let request = serde_json::to_string(&quick(0)).unwrap();
    let out = std::process::Command::new(exe)
        .env(spinup::grade::report::REQUEST_VAR, &request)
        .env("RUST_BACKTRACE", "1")
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", exe.display()));
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let verdict = stdout
        .lines()
        .filter_map(Event::parse)
        .find_map(|e| match e {
            Event::Verdict { passed, message } => Some((passed, message)),
            _ => None,
        });
    (verdict, out.status.code(), stdout, stderr)
}

/// The meta-test: every exercise of `grade::EXERCISES`, whoever added it and however many
/// there are, is checked here without being named.
///
/// - With code: its starting file, as the tutor embeds it (what `reset` puts back), built as
///   the learner's binary and run with the quick request, ends with a NOT YET verdict that
///   says something, exit code 1, and no panic or backtrace even with RUST_BACKTRACE=1; its
///   worked solution passes with exit code 0. Where the learner has edited an exercise file,
///   the embedded stub is built in a scratch workspace instead (under another binary name, so
///   the learner's own binary is not overwritten).
/// - Without code (2.1): it has questions; the answer key gets every one right and any other
///   answer does not pass.
///
/// The full checks of the solutions, learning stages included, run (and are timed) in
/// `cargo bench --bench exercise_checks`, which fails when a solution does not pass.
#[test]
fn every_stub_fails_and_every_solution_passes() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = std::path::PathBuf::from(env!("CARGO_BIN_EXE_spinup-tutor"));
    let bins_dir = exe.parent().unwrap().to_path_buf();
    let target = bins_dir.parent().unwrap().to_path_buf();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let build = |dir: &std::path::Path, packages: &[&str]| {
        let mut cmd = std::process::Command::new(&cargo);
        cmd.args(["build", "--release", "-q", "--bins"]);
        for p in packages {
            cmd.args(["-p", p]);
        }
        let ok = cmd
            .current_dir(dir)
            .env("CARGO_TARGET_DIR", &target)
            .status()
            .unwrap();
        assert!(
            ok.success(),
            "{packages:?} do not build in {}",
            dir.display()
        );
    };
    build(root, &["exercises", "solutions"]);

    // The stubs as embedded in the tutor; the edited exercise files get a scratch build.
    let mut stub_exes = std::collections::HashMap::new();
    let mut edited = Vec::new();
    for ex in spinup::grade::EXERCISES {
        let (Some(bin), Some(file), Some(stub)) = (ex.bin, ex.file(), ex.stub) else {
            continue;
        };
        let working = std::fs::read_to_string(root.join(&file)).unwrap_or_default();
        if working == stub {
            stub_exes.insert(ex.id, bins_dir.join(bin));
        } else {
            edited.push((ex.id, format!("pristine_{bin}"), stub));
        }
    }
    let _scratch = (!edited.is_empty()).then(|| {
        let files: Vec<(&str, &str)> = edited.iter().map(|(_, b, s)| (b.as_str(), *s)).collect();
        let tmp = scratch_workspace_with(&files);
        build(tmp.path(), &["exercises"]);
        for (id, bin, _) in &edited {
            stub_exes.insert(*id, bins_dir.join(bin));
        }
        tmp
    });

    let mut checked = Vec::new();
    for ex in spinup::grade::EXERCISES {
        let Some(bin) = ex.bin else {
            // No code: an experiment and questions.
            assert!(ex.stub.is_none(), "{}: a stub but no binary", ex.id);
            let qs = spinup::grade::questions(ex.id);
            assert!(!qs.is_empty(), "{}: neither code nor questions", ex.id);
            let letter = |i: usize| format!("{}\n", (b'a' + i as u8) as char);
            let right: String = qs.iter().map(|q| letter(q.answer)).collect();
            let wrong: String = qs
                .iter()
                .map(|q| letter((q.answer + 1) % q.choices.len()))
                .collect();
            let r = Reporter::silent();
            let ask = |input: &str| spinup::grade::quiz::ask(qs, &mut input.as_bytes(), &r);
            assert_eq!(ask(&right), qs.len(), "{}: the answer key", ex.id);
            assert!(ask(&wrong) < qs.len(), "{}: wrong answers passed", ex.id);
            assert_eq!(ask(""), 0, "{}: no answers", ex.id);
            checked.push(ex.id);
            continue;
        };
        assert!(ex.stub.is_some(), "{}: a binary without a stub", ex.id);
        let stub_exe = &stub_exes[ex.id];
        let soln_exe = bins_dir.join(format!("{bin}_soln"));
        for (exe, want_pass) in [(stub_exe, false), (&soln_exe, true)] {
            let name = format!("{} ({})", ex.id, exe.display());
            let (verdict, code, stdout, stderr) = run_quick(exe);
            let Some((passed, message)) = verdict else {
                panic!("{name}: no verdict\nstdout:\n{stdout}\nstderr:\n{stderr}");
            };
            assert_eq!(passed, want_pass, "{name}: {message}");
            assert_eq!(code, Some(i32::from(!want_pass)), "{name}");
            if !want_pass {
                assert!(
                    message.len() > 20,
                    "{name}: the verdict says nothing: {message}"
                );
                for text in [&stdout, &stderr] {
                    assert!(
                        !text.contains("stack backtrace") && !text.contains("RUST_BACKTRACE"),
                        "{name} shows a backtrace:\n{text}"
                    );
                }
                assert!(!message.contains("panicked"), "{name}: {message}");
            }
        }
        checked.push(ex.id);
    }
    assert_eq!(checked.len(), spinup::grade::EXERCISES.len());
    assert!(checked.len() >= 11, "only {checked:?}");
}

// ---------------------------------------------------------------------------------------------
// The experiments of problem set 2 (native settings)
// ---------------------------------------------------------------------------------------------

/// The native setting of 2.1 shows the effect: the mean performance of the last 5 epochs with
/// a fitted value function is clearly above the one without.
#[test]
#[ignore = "six TRPO runs (a few minutes); run with --ignored"]
fn native_2_1_shows_the_value_function_effect() {
    use spinup::grade::{ex2_1, runs};
    let data = tempfile::tempdir().unwrap();
    let s = ex2_1::setting(None, false);
    let exp = ex2_1::experiment(&s);
    let t = std::time::Instant::now();
    let train = |run: &runs::RunSpec, opts: spinup::algos::RunOptions| ex2_1::train(&s, run, opts);
    exp.run_missing(data.path(), runs::threads(), &Reporter::silent(), &train)
        .unwrap();
    let perf = exp.final_performance(data.path(), 5).unwrap();
    eprintln!(
        "2.1 {} x {} epochs: {perf:?} in {:.0} s",
        s.env,
        s.epochs,
        t.elapsed().as_secs_f64()
    );
    let (v0, v80) = (perf[0].1, perf[1].1);
    assert!(v80 > v0 + 40.0, "{perf:?}");
}

/// The native setting of 2.2 shows the bug: the correct DDPG ends far above the bugged one.
#[test]
#[ignore = "six DDPG runs (a few minutes); run with --ignored"]
fn native_2_2_shows_the_bug() {
    use spinup::grade::runs;
    let data = tempfile::tempdir().unwrap();
    let s = ex2_2::setting(None, false);
    let exp = ex2_2::experiment(&s);
    let t = std::time::Instant::now();
    let train = |run: &runs::RunSpec, opts: spinup::algos::RunOptions| ex2_2::train(&s, run, opts);
    exp.run_missing(data.path(), runs::threads(), &Reporter::silent(), &train)
        .unwrap();
    let perf = exp.final_performance(data.path(), 2).unwrap();
    eprintln!(
        "2.2 {}: {perf:?} in {:.0} s",
        s.env,
        t.elapsed().as_secs_f64()
    );
    let (bugged, correct) = (perf[0].1, perf[1].1);
    assert!(correct > bugged + 200.0, "{perf:?}");
}
