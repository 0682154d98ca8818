//! Checks a planned run passes before anything is created: hyperparameter ranges, network
//! sizes, the experiment name and the data directory. Each returns the problems as sentences
//! that name the flag and say what it takes.

use std::path::Path;

use serde_json::Value as Json;

/// The most weights (summed over the layers between hidden sizes) a run may ask for: 50
/// million floats is 200 MB per network before Adam's two moment estimates and the target
/// copies, already far beyond anything these algorithms are meant for on a laptop.
pub const MAX_HIDDEN_WEIGHTS: u64 = 50_000_000;

/// Hyperparameters that are whole numbers of at least 1.
pub const AT_LEAST_ONE: &[&str] = &[
    "epochs",
    "steps_per_epoch",
    "max_ep_len",
    "save_freq",
    "train_pi_iters",
    "cg_iters",
    "batch_size",
    "update_every",
    "replay_size",
    "policy_delay",
    "num_test_episodes",
];

/// What a whole-number hyperparameter takes, in the one wording every range error uses:
/// `a whole number >= 1` or `a whole number >= 0`.
pub fn whole_number_wanted(key: &str) -> &'static str {
    if AT_LEAST_ONE.contains(&key) {
        "a whole number >= 1"
    } else {
        "a whole number >= 0"
    }
}

/// Values the algorithms cannot run with, one sentence each (empty: all fine). `defaults` is the
/// algorithm's own default config: a whole number whose default is 0 there (q_learning's
/// `max_ep_len`, "the environment's own limit") may be 0.
pub fn value_problems(config: &Json, defaults: &Json) -> Vec<String> {
    let mut bad = Vec::new();
    let num = |k: &str| config.get(k).and_then(Json::as_f64);
    let int = |k: &str| config.get(k).and_then(Json::as_u64);

    // Whole numbers that must be at least 1 (worded as for any value of the wrong kind),
    // unless 0 is the algorithm's own default and so has a meaning for it.
    for k in AT_LEAST_ONE {
        if defaults.get(k).and_then(Json::as_u64) == Some(0) {
            continue;
        }
        if int(k) == Some(0) {
            bad.push(format!(
                "--{k} 0: not a valid value ({} expected)",
                whole_number_wanted(k)
            ));
        }
    }
    // Discount and averaging factors in [0, 1].
    for k in ["gamma", "lam", "polyak", "epsilon_start", "epsilon_end"] {
        if let Some(v) = num(k) {
            if !(0.0..=1.0).contains(&v) {
                bad.push(format!("--{k} must be between 0 and 1, got {v}"));
            }
        }
    }
    // Step sizes and trust-region sizes that must be positive.
    for k in [
        "pi_lr",
        "vf_lr",
        "q_lr",
        "lr",
        "clip_ratio",
        "target_kl",
        "delta",
        "tol",
    ] {
        if let Some(v) = num(k) {
            if !(v > 0.0 && v.is_finite()) {
                bad.push(format!("--{k} must be a positive number, got {v}"));
            }
        }
    }
    // Noise scales and coefficients that may be zero but not negative.
    for k in [
        "act_noise",
        "target_noise",
        "noise_clip",
        "damping_coeff",
        "alpha",
    ] {
        if let Some(v) = num(k) {
            if !(v >= 0.0 && v.is_finite()) {
                bad.push(format!("--{k} must be 0 or more, got {v}"));
            }
        }
    }
    if let Some(v) = num("backtrack_coeff") {
        if !(v > 0.0 && v < 1.0) {
            bad.push(format!(
                "--backtrack_coeff must be between 0 and 1 (exclusive), got {v}"
            ));
        }
    }
    if let Some(sizes) = config
        .get("ac_kwargs")
        .and_then(|a| a.get("hidden_sizes"))
        .and_then(Json::as_array)
    {
        let sizes: Vec<u64> = sizes.iter().filter_map(Json::as_u64).collect();
        let weights: u64 = sizes
            .windows(2)
            .map(|w| w[0].saturating_mul(w[1]))
            .fold(0u64, u64::saturating_add);
        if weights > MAX_HIDDEN_WEIGHTS {
            bad.push(format!(
                "--hid {sizes:?} asks for {weights} weights between hidden layers, more than the {MAX_HIDDEN_WEIGHTS} this tutor allows; choose smaller layers"
            ));
        }
    }
    bad
}

/// The experiment name becomes a directory name under --data_dir.
pub fn exp_name_problem(name: &str) -> Option<String> {
    if name.trim().is_empty() {
        return Some("--exp_name is empty: give the experiment a name".into());
    }
    if name.contains(['/', '\\']) || name == "." || name == ".." {
        return Some(format!(
            "--exp_name '{name}' is not a plain name (no '/', '\\', '.' or '..'): it names a directory inside --data_dir"
        ));
    }
    None
}

/// --data_dir must be a directory or creatable as one: its nearest existing ancestor must be a
/// directory.
pub fn data_dir_problem(dir: &Path) -> Option<String> {
    let mut at = Some(dir);
    while let Some(p) = at {
        if p.as_os_str().is_empty() {
            return None;
        }
        if p.exists() {
            if p.is_dir() {
                return None;
            }
            return Some(if p == dir {
                format!(
                    "--data_dir {}: this is a file, not a directory; choose another --data_dir",
                    dir.display()
                )
            } else {
                format!(
                    "--data_dir {}: {} is a file, so the directory cannot be made there; choose another --data_dir",
                    dir.display(),
                    p.display()
                )
            });
        }
        at = p.parent();
    }
    None
}

pub use crate::config::tidy_f32;

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn ranges_are_checked_and_named() {
        let ok = json!({"epochs": 50, "gamma": 0.99, "lam": 0.97, "pi_lr": 3e-4, "clip_ratio": 0.2,
                        "ac_kwargs": {"hidden_sizes": [64, 64]}});
        assert!(value_problems(&ok, &json!({})).is_empty());
        // max_ep_len 0 is refused where the default is a length, kept where 0 is the default
        // ("the environment's own limit", as in q_learning and sarsa).
        let zero_len = json!({"max_ep_len": 0});
        assert!(
            value_problems(&zero_len, &json!({"max_ep_len": 1000}))[0].contains("--max_ep_len 0")
        );
        assert!(value_problems(&zero_len, &json!({"max_ep_len": 0})).is_empty());
        let bad = json!({"epochs": 0, "gamma": 1.5, "lam": -0.1, "pi_lr": -1.0, "clip_ratio": 0.0,
                         "alpha": -1.0, "backtrack_coeff": 1.0,
                         "ac_kwargs": {"hidden_sizes": [100000, 100000]}});
        let p = value_problems(&bad, &json!({})).join("\n");
        for flag in [
            "--epochs",
            "--gamma",
            "--lam",
            "--pi_lr",
            "--clip_ratio",
            "--alpha",
            "--backtrack_coeff",
            "--hid",
        ] {
            assert!(p.contains(flag), "{flag} not named in:\n{p}");
        }
    }

    #[test]
    fn names_and_directories() {
        assert!(exp_name_problem("ppo_cartpole").is_none());
        for bad in ["", " ", "../x", "a/b", "..", "a\\b"] {
            assert!(exp_name_problem(bad).is_some(), "{bad:?} accepted");
        }
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("afile");
        std::fs::write(&file, "x").unwrap();
        assert!(data_dir_problem(tmp.path()).is_none());
        assert!(data_dir_problem(&tmp.path().join("new/deeper")).is_none());
        assert!(data_dir_problem(&file).unwrap().contains("is a file"));
        assert!(data_dir_problem(&file.join("sub"))
            .unwrap()
            .contains("is a file"));
    }

    #[test]
    fn widened_f32_values_print_as_written() {
        let mut v = json!({"gamma": 0.99f32 as f64, "lr": 1e-3f32 as f64, "exact": 0.1f64,
                           "nested": [0.2f32 as f64], "int": 3});
        tidy_f32(&mut v);
        assert_eq!(
            v.to_string(),
            r#"{"exact":0.1,"gamma":0.99,"int":3,"lr":0.001,"nested":[0.2]}"#
        );
    }
}
