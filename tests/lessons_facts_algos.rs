//! Facts that the algorithm pages state about the code, checked against the code itself:
//! the GAE sum of algo_vpg.md (to T-t, with its worked example), every page's hyperparameter
//! table against the config's `Default`, what PPO's `ClipFrac` counts and which clipped samples
//! still get a gradient, TRPO's central-difference Hessian-vector product with its step
//! eps = 0.01/|v|, and SAC's log-probability without -sum log(act_limit).

use std::collections::BTreeMap;
use std::path::PathBuf;

use candle_core::{Device, Tensor};
use serde_json::Value;

use spinup::algos::comm::SingleComm;
use spinup::algos::ppo::{compute_loss_pi, PpoConfig};
use spinup::algos::rollout::{GaeBatch, GaeBuffer};
use spinup::algos::trpo;
use spinup::algos::vpg::VpgConfig;
use spinup::algos::{ddpg::DdpgConfig, discount_cumsum, sac::SacConfig, td3::Td3Config};
use spinup::nn::{self, Activation, Actor, MlpCategoricalActor, MlpGaussianActor};

fn lesson(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("lessons")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The text of the section that starts at the heading line `heading`, up to the next heading of
/// the same or a higher level.
fn section<'a>(text: &'a str, heading: &str) -> &'a str {
    let level = heading.chars().take_while(|&c| c == '#').count();
    let start = text
        .find(&format!("\n{heading}\n"))
        .unwrap_or_else(|| panic!("no heading `{heading}`"))
        + 1;
    let body = &text[start + heading.len() + 1..];
    let end = body
        .lines()
        .scan(0usize, |pos, line| {
            let here = *pos;
            *pos += line.len() + 1;
            Some((here, line))
        })
        .find(|(_, line)| {
            let hashes = line.chars().take_while(|&c| c == '#').count();
            hashes > 0 && hashes <= level && line[hashes..].starts_with(' ')
        })
        .map_or(body.len(), |(pos, _)| pos);
    &body[..end]
}

// ---------------------------------------------------------------------------------------------
// GAE: the page's formula, its sum limit, and its worked example
// ---------------------------------------------------------------------------------------------

/// GAE by the page's formula: A_t = sum_{l=0}^{last} (gamma lam)^l delta_{t+l}, where the steps
/// are t = 0..=T and `last` is T - t (or T - t - 1 with `short`, the old page's mistake).
fn gae_by_formula(
    rew: &[f32],
    val: &[f32],
    last_val: f32,
    g: f32,
    lam: f32,
    short: bool,
) -> Vec<f32> {
    let big_t = rew.len() - 1;
    let v = |t: usize| if t <= big_t { val[t] } else { last_val };
    let delta: Vec<f32> = (0..=big_t).map(|t| rew[t] + g * v(t + 1) - v(t)).collect();
    (0..=big_t)
        .map(|t| {
            let top = if short {
                (big_t - t).saturating_sub(1)
            } else {
                big_t - t
            };
            if short && t == big_t {
                return 0.0; // the empty sum
            }
            (0..=top)
                .map(|l| (g * lam).powi(l as i32) * delta[t + l])
                .sum()
        })
        .collect()
}

/// Rewards-to-go with the bootstrap appended, as the page defines the value targets.
fn rtg_by_formula(rew: &[f32], last_val: f32, g: f32) -> Vec<f32> {
    let n = rew.len();
    (0..n)
        .map(|t| {
            (t..n).map(|k| g.powi((k - t) as i32) * rew[k]).sum::<f32>()
                + g.powi((n - t) as i32) * last_val
        })
        .collect()
}

fn normalise(x: &[f32]) -> Vec<f32> {
    let n = x.len() as f64;
    let mean = x.iter().map(|&a| a as f64).sum::<f64>() / n;
    let std = (x.iter().map(|&a| (a as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
    x.iter()
        .map(|&a| ((a as f64 - mean) / (std + 1e-8)) as f32)
        .collect()
}

fn close(a: &[f32], b: &[f32], tol: f32) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn the_page_states_the_gae_sum_to_t_minus_t() {
    let page = lesson("algo_vpg.md");
    assert!(
        page.contains(r"\hat{A}_t = \sum_{l=0}^{T-t} (\gamma \lambda)^l \, \delta_{t+l}"),
        "algo_vpg.md should state the GAE sum with upper limit T-t"
    );
    assert!(
        !page.contains(r"\sum_{l=0}^{T-t-1}"),
        "algo_vpg.md still has a GAE sum to T-t-1"
    );
}

#[test]
fn the_worked_gae_example_matches_the_formula_and_discount_cumsum() {
    // The page's three-step example: gamma 0.9, lam 0.5, rewards (1, 0, 2), values (1.5, 1, 1.2).
    let (g, lam) = (0.9f32, 0.5f32);
    let (rew, val) = ([1.0f32, 0.0, 2.0], [1.5f32, 1.0, 1.2]);
    let page = lesson("algo_vpg.md");

    // Terminated (last_val 0): A = (0.598, 0.44, 0.8), R = (2.62, 1.8, 2.0).
    let adv = gae_by_formula(&rew, &val, 0.0, g, lam, false);
    assert!(close(&adv, &[0.598, 0.44, 0.8], 1e-5), "{adv:?}");
    let ret = rtg_by_formula(&rew, 0.0, g);
    assert!(close(&ret, &[2.62, 1.8, 2.0], 1e-5), "{ret:?}");
    // Cut off with V(s_3) = 1.0: A = (0.78025, 0.845, 1.7), R = (3.349, 2.61, 2.9).
    let adv_cut = gae_by_formula(&rew, &val, 1.0, g, lam, false);
    assert!(close(&adv_cut, &[0.78025, 0.845, 1.7], 1e-5), "{adv_cut:?}");
    let ret_cut = rtg_by_formula(&rew, 1.0, g);
    assert!(close(&ret_cut, &[3.349, 2.61, 2.9], 1e-4), "{ret_cut:?}");
    for number in [
        "0.598", "0.44", "0.80", "2.62", "0.78025", "0.845", "3.349", "2.61",
    ] {
        assert!(
            page.contains(number),
            "algo_vpg.md lost the worked value {number}"
        );
    }
    // The quiz's distractor 0.436 is what the sum to T-t-1 gives for A_0.
    let short = gae_by_formula(&rew, &val, 0.0, g, lam, true);
    assert!((short[0] - 0.436).abs() < 1e-5, "{short:?}");

    // discount_cumsum over the TD errors is the same sum.
    let v = [1.5f32, 1.0, 1.2, 0.0];
    let deltas: Vec<f32> = (0..3).map(|t| rew[t] + g * v[t + 1] - v[t]).collect();
    assert!(close(&discount_cumsum(&deltas, g * lam), &adv, 1e-6));
}

#[test]
fn the_buffer_computes_the_pages_gae_and_targets() {
    // Two trajectories in one epoch: one terminates, one is cut off; the buffer's batch must hold
    // the page's advantages (normalised over the batch) and rewards-to-go.
    let (g, lam) = (0.9f32, 0.5f32);
    let paths: [(&[f32], &[f32], f32); 2] = [
        (&[1.0, 0.0, 2.0], &[1.5, 1.0, 1.2], 0.0),
        (&[0.5, -1.0, 0.25, 3.0], &[0.2, 0.7, -0.4, 1.1], 0.9),
    ];
    let mut buf = GaeBuffer::new(1, 1, 7, g, lam);
    let (mut want_adv, mut want_ret, mut want_short) = (Vec::new(), Vec::new(), Vec::new());
    for (rew, val, last) in paths {
        for (r, v) in rew.iter().zip(val) {
            buf.store(&[0.0], &[0.0], *r, *v, 0.0);
        }
        buf.finish_path(last).unwrap();
        want_adv.extend(gae_by_formula(rew, val, last, g, lam, false));
        want_short.extend(gae_by_formula(rew, val, last, g, lam, true));
        want_ret.extend(rtg_by_formula(rew, last, g));
    }
    let batch = buf.get(&SingleComm).unwrap();
    let adv = batch.adv.to_vec1::<f32>().unwrap();
    let ret = batch.ret.to_vec1::<f32>().unwrap();
    assert!(close(&ret, &want_ret, 1e-5), "ret {ret:?} vs {want_ret:?}");
    assert!(
        close(&adv, &normalise(&want_adv), 1e-4),
        "adv {adv:?} vs {:?}",
        normalise(&want_adv)
    );
    assert!(
        !close(&adv, &normalise(&want_short), 1e-2),
        "the buffer should not match the sum to T-t-1"
    );
}

// ---------------------------------------------------------------------------------------------
// Hyperparameter tables against the configs' defaults
// ---------------------------------------------------------------------------------------------

/// The rows `| `--flag` | default | ... |` of the page's `### Hyperparameters` table.
fn table_defaults(page: &str) -> BTreeMap<String, String> {
    section(page, "### Hyperparameters")
        .lines()
        .filter_map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            let flag = cells.get(1)?.strip_prefix("`--")?.strip_suffix('`')?;
            Some((
                flag.to_string(),
                cells.get(2)?.trim_matches('`').to_string(),
            ))
        })
        .collect()
}

/// The config's defaults as flag -> JSON value, with `ac_kwargs` as `hid` and `act`.
fn config_flags(config: Value) -> BTreeMap<String, Value> {
    let mut out = BTreeMap::new();
    for (k, v) in config.as_object().expect("a config is a JSON object") {
        if k == "ac_kwargs" {
            out.insert("hid".to_string(), v["hidden_sizes"].clone());
            out.insert("act".to_string(), v["activation"].clone());
        } else {
            out.insert(k.clone(), v.clone());
        }
    }
    out
}

fn same_default(page: &str, code: &Value) -> bool {
    match code {
        Value::Number(n) => {
            let want = n.as_f64().unwrap_or(f64::NAN);
            page.parse::<f64>()
                .is_ok_and(|got| (got - want).abs() <= 1e-6 * want.abs().max(1e-12))
        }
        Value::String(s) => page == s,
        // `[64,64]` and the like: the table's text read as JSON.
        other => serde_json::from_str::<Value>(page).is_ok_and(|v| v == *other),
    }
}

fn check_table(file: &str, config: Value) {
    let table = table_defaults(&lesson(file));
    let code = config_flags(config);
    let mut problems = Vec::new();
    for (flag, want) in &code {
        match table.get(flag) {
            None => problems.push(format!(
                "--{flag} (default {want}) is missing from the table"
            )),
            Some(got) if !same_default(got, want) => problems.push(format!(
                "--{flag}: the table says {got}, the code's default is {want}"
            )),
            Some(_) => {}
        }
    }
    for flag in table.keys() {
        if !code.contains_key(flag) && !["env", "cpu"].contains(&flag.as_str()) {
            problems.push(format!("--{flag} is in the table but not in the config"));
        }
    }
    assert!(problems.is_empty(), "{file}:\n{}", problems.join("\n"));
}

#[test]
fn hyperparameter_tables_list_the_code_defaults() {
    fn json(v: impl serde::Serialize) -> Value {
        serde_json::to_value(v).unwrap()
    }
    check_table("algo_vpg.md", json(VpgConfig::default()));
    check_table("algo_trpo.md", json(trpo::TrpoConfig::default()));
    check_table("algo_ppo.md", json(PpoConfig::default()));
    check_table("algo_ddpg.md", json(DdpgConfig::default()));
    check_table("algo_td3.md", json(Td3Config::default()));
    check_table("algo_sac.md", json(SacConfig::default()));
}

// ---------------------------------------------------------------------------------------------
// PPO: what ClipFrac counts, and which clipped samples still get a gradient
// ---------------------------------------------------------------------------------------------

/// A one-state, two-action batch whose ratios are `ratios` and advantages `advs`.
fn ppo_batch(pi: &dyn Actor, ratios: &[f32], advs: &[f32]) -> GaeBatch {
    let dev = &Device::Cpu;
    let n = ratios.len();
    let obs = Tensor::from_vec(vec![0.3f32; n], (n, 1), dev).unwrap();
    let act = Tensor::from_vec(vec![1f32; n], (n, 1), dev).unwrap();
    let logp = pi.distribution(&obs).unwrap().log_prob(&act).unwrap();
    let logp_old: Vec<f32> = logp
        .to_vec1::<f32>()
        .unwrap()
        .iter()
        .zip(ratios)
        .map(|(l, r)| l - r.ln())
        .collect();
    GaeBatch {
        obs,
        act,
        ret: Tensor::zeros(n, candle_core::DType::F32, dev).unwrap(),
        adv: Tensor::from_slice(advs, n, dev).unwrap(),
        logp_old: Tensor::from_vec(logp_old, n, dev).unwrap(),
    }
}

#[test]
fn clipfrac_counts_both_sides_and_clipped_samples_on_the_wrong_side_keep_their_gradient() {
    let mut rng = nn::seeded_rng(3);
    let pi = MlpCategoricalActor::new(1, 2, &[8], Activation::Tanh, &mut rng).unwrap();
    let ratios = [0.5f32, 0.9, 1.1, 1.5, 0.5, 0.9, 1.1, 1.5];
    let advs = [2f32, 2.0, 2.0, 2.0, -2.0, -2.0, -2.0, -2.0];

    // The page's eight-sample quiz: ClipFrac 0.5.
    let (_, info) = compute_loss_pi(&pi, &ppo_batch(&pi, &ratios, &advs), 0.2, None).unwrap();
    assert!(
        (info.clipfrac - 0.5).abs() < 1e-6,
        "ClipFrac {}",
        info.clipfrac
    );

    // One sample at a time: only r = 1.5 with A > 0 and r = 0.5 with A < 0 are flat.
    let flat: Vec<(f32, f32)> = ratios
        .iter()
        .zip(&advs)
        .filter(|(r, a)| {
            let data = ppo_batch(&pi, &[**r], &[**a]);
            let (loss, _) = compute_loss_pi(&pi, &data, 0.2, None).unwrap();
            let g = pi.params().flat_grad(&loss.backward().unwrap()).unwrap();
            g.iter().all(|x| *x == 0.0)
        })
        .map(|(r, a)| (*r, *a))
        .collect();
    assert_eq!(flat, vec![(1.5, 2.0), (0.5, -2.0)]);

    let page = lesson("algo_ppo.md");
    let row = section(&page, "### What gets logged")
        .lines()
        .find(|l| l.starts_with("| `ClipFrac`"))
        .expect("algo_ppo.md logs ClipFrac");
    assert!(
        row.contains("either side") && row.contains("whatever the sign of its advantage"),
        "ClipFrac's row should say it counts both sides whatever the advantage: {row}"
    );
    assert!(
        !row.contains("no longer contribute gradient"),
        "ClipFrac's row repeats the old error: {row}"
    );
}

// ---------------------------------------------------------------------------------------------
// TRPO: Hv by central differences of KL gradients, eps = 0.01 / |v|
// ---------------------------------------------------------------------------------------------

#[test]
fn trpo_hessian_vector_product_is_the_pages_central_difference() {
    let dev = &Device::Cpu;
    let mut rng = nn::seeded_rng(5);
    let pi = MlpGaussianActor::new(3, 2, &[6], Activation::Tanh, &mut rng).unwrap();
    let obs = Tensor::from_vec(
        (0..15).map(|i| (i as f32 * 0.37).sin()).collect::<Vec<_>>(),
        (5, 3),
        dev,
    )
    .unwrap();
    let old = trpo::old_distribution(&pi, &obs).unwrap();
    let theta = pi.params().flat().unwrap();
    let v: Vec<f32> = (0..theta.len())
        .map(|i| ((i * 7 % 11) as f32 - 5.0) * 0.1)
        .collect();
    let damping = 0.1f32;
    let hv = trpo::hessian_vector_product(&pi, &obs, &old, &v, damping).unwrap();
    assert_eq!(
        pi.params().flat().unwrap(),
        theta,
        "the parameters are put back"
    );

    // The page's formula, computed here: probes at theta +- eps v with eps = 0.01 / |v|.
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    let eps = 1e-2 / norm;
    let grad_at = |sign: f32| {
        let moved: Vec<f32> = theta
            .iter()
            .zip(&v)
            .map(|(t, x)| t + sign * eps * x)
            .collect();
        pi.params().set_flat(&moved).unwrap();
        let kl = trpo::compute_kl(&pi, &obs, &old).unwrap();
        pi.params().flat_grad(&kl.backward().unwrap()).unwrap()
    };
    let (gp, gm) = (grad_at(1.0), grad_at(-1.0));
    pi.params().set_flat(&theta).unwrap();
    let want: Vec<f32> = gp
        .iter()
        .zip(&gm)
        .zip(&v)
        .map(|((p, m), x)| (p - m) / (2.0 * eps) + damping * x)
        .collect();
    let scale = want.iter().fold(0f32, |m, x| m.max(x.abs()));
    assert!(
        hv.iter()
            .zip(&want)
            .all(|(a, b)| (a - b).abs() <= 1e-5 * scale),
        "hv {hv:?}\nwant {want:?}"
    );

    // Because eps scales with 1/|v|, 10 v probes the very same points: Hv scales by exactly 10.
    let v10: Vec<f32> = v.iter().map(|x| 10.0 * x).collect();
    let hv10 = trpo::hessian_vector_product(&pi, &obs, &old, &v10, damping).unwrap();
    assert!(
        hv10.iter()
            .zip(&hv)
            .all(|(a, b)| (a - 10.0 * b).abs() <= 1e-4 * scale * 10.0),
        "H(10 v) should be 10 Hv"
    );
}

// ---------------------------------------------------------------------------------------------
// SAC: the log-probability leaves out -sum log(act_limit); the auto target is -act_dim
// ---------------------------------------------------------------------------------------------

#[test]
fn sac_log_prob_leaves_out_the_action_limit_term() {
    let dev = &Device::Cpu;
    let (mu, log_std, xi) = ([0.3f32, -0.8], [-0.4f32, 0.1], [0.5f32, -1.2]);
    let limit = 2.0f64;
    let dist = nn::SquashedGaussian::new(
        Tensor::from_slice(&mu, (1, 2), dev).unwrap(),
        Tensor::from_slice(&log_std, (1, 2), dev).unwrap(),
        limit,
    )
    .unwrap();
    let (a, logp) = dist
        .rsample_with_noise(&Tensor::from_slice(&xi, (1, 2), dev).unwrap())
        .unwrap();
    let logp = logp.to_vec1::<f32>().unwrap()[0] as f64;
    let a = a.flatten_all().unwrap().to_vec1::<f32>().unwrap();

    // The page's change of variables, with and without the -sum log(act_limit) term.
    let mut without = 0f64;
    for (((m, ls), x), ai) in mu.iter().zip(&log_std).zip(&xi).zip(&a) {
        let (m, ls, x) = (*m as f64, *ls as f64, *x as f64);
        let u = m + ls.exp() * x;
        assert!((*ai as f64 - limit * u.tanh()).abs() < 1e-5);
        without += -0.5 * x * x
            - ls
            - 0.5 * (2.0 * std::f64::consts::PI).ln()
            - (1.0 - u.tanh().powi(2)).ln();
    }
    let with = without - 2.0 * limit.ln();
    assert!(
        (logp - without).abs() < 1e-4,
        "code {logp}, page's formula without the term {without}"
    );
    assert!(
        (logp - with).abs() > 1.0,
        "the code should not include -sum log(act_limit)"
    );

    // The doc comment of SacConfig::alpha, the text of `run sac --help` and the TUI.
    let alpha_doc = spinup::algos::registry::get("sac").unwrap().doc("alpha");
    assert!(
        alpha_doc.contains("target_entropy = -act_dim"),
        "{alpha_doc}"
    );
    let page = lesson("algo_sac.md");
    assert!(
        page.contains("**leaves out") && page.contains(r"$-\sum_i \log a_{\text{limit}}$"),
        "algo_sac.md should say that the log-probability leaves out -sum log(act_limit)"
    );
    assert!(
        page.contains("`-act_dim`"),
        "algo_sac.md should name the code's target entropy"
    );
}
