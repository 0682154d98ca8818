//! One PPO update and one TD3 update against golden fixtures computed independently in float64
//! NumPy from the equations (`tests/fixtures/make_update_fixtures.py`, which explains the
//! settings). Our code runs in float32, so values are compared within
//! |ours - theirs| <= 1e-5 |theirs| + 1e-5 (the parameters after 80 Adam steps included).

use candle_core::{Device, Tensor};
use serde_json::Value as Json;
use spinup::algos::comm::SingleComm;
use spinup::algos::ppo::{self, PpoConfig};
use spinup::algos::rollout::GaeBuffer;
use spinup::algos::td3::{self, Batch, Td3ActorCritic, Td3Config, Td3Losses};
use spinup::algos::AcKwargs;
use spinup::env::Space;
use spinup::logx::EpochLogger;
use spinup::nn::{self, Activation, Adam, MlpActorCritic};

const RTOL: f64 = 1e-5;
const ATOL: f64 = 1e-5;

fn fixture(name: &str) -> Json {
    let path = format!("{}/tests/fixtures/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).expect(&path)).expect(&path)
}

fn floats(v: &Json) -> Vec<f32> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number") as f32)
        .collect()
}

fn num(v: &Json) -> f64 {
    v.as_f64().expect("a number")
}

fn close(what: &str, ours: f64, theirs: f64) {
    assert!(
        (ours - theirs).abs() <= RTOL * theirs.abs() + ATOL,
        "{what}: ours {ours}, the NumPy reference {theirs}"
    );
}

fn all_close(what: &str, ours: &[f32], theirs: &[f32]) {
    assert_eq!(ours.len(), theirs.len(), "{what}: lengths");
    for (i, (a, b)) in ours.iter().zip(theirs).enumerate() {
        close(&format!("{what}[{i}]"), *a as f64, *b as f64);
    }
}

#[test]
fn one_ppo_update_matches_numpy() {
    let f = fixture("ppo_update.json");
    let c = &f["config"];
    let hidden: Vec<usize> = serde_json::from_value(f["hidden_sizes"].clone()).unwrap();
    let (obs_dim, n_acts) = (num(&f["obs_dim"]) as usize, num(&f["n_acts"]) as usize);
    let cfg = PpoConfig {
        ac_kwargs: AcKwargs {
            hidden_sizes: hidden.clone(),
            activation: Activation::Tanh,
        },
        gamma: num(&c["gamma"]) as f32,
        lam: num(&c["lam"]) as f32,
        clip_ratio: num(&c["clip_ratio"]) as f32,
        pi_lr: num(&c["pi_lr"]),
        vf_lr: num(&c["vf_lr"]),
        train_pi_iters: num(&c["train_pi_iters"]) as usize,
        train_v_iters: num(&c["train_v_iters"]) as usize,
        target_kl: num(&c["target_kl"]) as f32,
        ..Default::default()
    };
    let obs_space = Space::Box {
        low: vec![f32::NEG_INFINITY; obs_dim],
        high: vec![f32::INFINITY; obs_dim],
        shape: vec![obs_dim],
    };
    let ac = MlpActorCritic::new(
        &obs_space,
        &Space::Discrete(n_acts),
        &hidden,
        Activation::Tanh,
        &mut nn::seeded_rng(0),
    )
    .unwrap();
    ac.pi.params().set_flat(&floats(&f["theta_pi"])).unwrap();
    ac.v.params.set_flat(&floats(&f["theta_v"])).unwrap();

    // The epoch's steps, with the trajectories closed where the fixture says.
    let (obs, act, rew, val, logp) = (
        floats(&f["obs"]),
        floats(&f["act"]),
        floats(&f["rew"]),
        floats(&f["val"]),
        floats(&f["logp"]),
    );
    let mut buf = GaeBuffer::new(obs_dim, 1, rew.len(), cfg.gamma, cfg.lam);
    let mut ends = f["path_ends"].as_array().unwrap().iter();
    let mut next_end = ends.next();
    for t in 0..rew.len() {
        buf.store(
            &obs[t * obs_dim..(t + 1) * obs_dim],
            &act[t..t + 1],
            rew[t],
            val[t],
            logp[t],
        );
        if let Some(end) = next_end.filter(|e| num(&e[0]) as usize == t + 1) {
            buf.finish_path(num(&end[1]) as f32).unwrap();
            next_end = ends.next();
        }
    }
    assert!(next_end.is_none(), "every trajectory was closed");
    let data = buf.get(&SingleComm).unwrap();
    let e = &f["expected"];
    all_close(
        "adv",
        &data.adv.to_vec1::<f32>().unwrap(),
        &floats(&e["adv"]),
    );
    all_close(
        "ret",
        &data.ret.to_vec1::<f32>().unwrap(),
        &floats(&e["ret"]),
    );

    let mut pi_optimizer = Adam::new(ac.pi.params(), cfg.pi_lr);
    let mut vf_optimizer = Adam::new(&ac.v.params, cfg.vf_lr);
    let stats = ppo::update(
        &ac,
        &data,
        &cfg,
        &mut pi_optimizer,
        &mut vf_optimizer,
        &SingleComm,
        false,
        None,
    )
    .unwrap();
    assert_eq!(
        stats.stop_iter as f64,
        num(&e["StopIter"]),
        "early stopping"
    );
    for (key, ours) in [
        ("LossPi", stats.loss_pi),
        ("LossV", stats.loss_v),
        ("KL", stats.kl),
        ("Entropy", stats.entropy),
        ("ClipFrac", stats.clip_frac),
        ("DeltaLossPi", stats.delta_loss_pi),
        ("DeltaLossV", stats.delta_loss_v),
    ] {
        close(key, ours, num(&e[key]));
    }
    all_close(
        "pi after the update",
        &ac.pi.params().flat().unwrap(),
        &floats(&e["theta_pi"]),
    );
    all_close(
        "v after the update",
        &ac.v.params.flat().unwrap(),
        &floats(&e["theta_v"]),
    );
}

#[test]
fn two_td3_updates_match_numpy() {
    let f = fixture("td3_update.json");
    let c = &f["config"];
    let hidden: Vec<usize> = serde_json::from_value(f["hidden_sizes"].clone()).unwrap();
    let (obs_dim, act_dim) = (num(&f["obs_dim"]) as usize, num(&f["act_dim"]) as usize);
    let cfg = Td3Config {
        ac_kwargs: AcKwargs {
            hidden_sizes: hidden,
            activation: Activation::Relu,
        },
        gamma: num(&c["gamma"]),
        polyak: num(&c["polyak"]),
        pi_lr: num(&c["pi_lr"]),
        q_lr: num(&c["q_lr"]),
        target_noise: num(&c["target_noise"]),
        noise_clip: num(&c["noise_clip"]),
        policy_delay: num(&c["policy_delay"]) as usize,
        ..Default::default()
    };
    let act_limit = num(&f["act_limit"]);
    let mut rng = nn::seeded_rng(0);
    let ac = Td3ActorCritic::new(obs_dim, act_dim, act_limit, &cfg.ac_kwargs, &mut rng).unwrap();
    let ac_targ =
        Td3ActorCritic::new(obs_dim, act_dim, act_limit, &cfg.ac_kwargs, &mut rng).unwrap();
    ac.params().set_flat(&floats(&f["ac"])).unwrap();
    ac_targ.params().set_flat(&floats(&f["ac_targ"])).unwrap();

    let mut pi_optimizer = Adam::new(&ac.pi.params, cfg.pi_lr);
    let mut q_optimizer = Adam::new(ac.q_params(), cfg.q_lr);
    let e = &f["expected"];
    for (timer, (b, want)) in f["batches"]
        .as_array()
        .unwrap()
        .iter()
        .zip(e["steps"].as_array().unwrap())
        .enumerate()
    {
        let data = Batch::from_slices(
            &floats(&b["obs"]),
            &floats(&b["act"]),
            &floats(&b["rew"]),
            &floats(&b["obs2"]),
            &floats(&b["done"]),
        )
        .unwrap();
        let eps = floats(&b["noise"]);
        let noise = Tensor::from_slice(&eps, (eps.len() / act_dim, act_dim), &Device::Cpu).unwrap();
        let mut logger = EpochLogger::new(None, "golden").unwrap();
        td3::update(
            &ac,
            &ac_targ,
            &data,
            &noise,
            timer,
            &cfg,
            Td3Losses::default(),
            (&mut pi_optimizer, &mut q_optimizer),
            &mut logger,
        )
        .unwrap();
        let step = format!("update {timer}");
        close(
            &format!("{step} LossQ"),
            logger.stored("LossQ")[0],
            num(&want["LossQ"]),
        );
        for key in ["Q1Vals", "Q2Vals"] {
            let ours: Vec<f32> = logger.stored(key).iter().map(|&x| x as f32).collect();
            all_close(&format!("{step} {key}"), &ours, &floats(&want[key]));
        }
        match want.get("LossPi") {
            Some(l) => close(
                &format!("{step} LossPi"),
                logger.stored("LossPi")[0],
                num(l),
            ),
            None => assert!(logger.stored("LossPi").is_empty(), "{step}: no policy step"),
        }
    }
    all_close(
        "ac after the updates",
        &ac.params().flat().unwrap(),
        &floats(&e["ac"]),
    );
    all_close(
        "ac_targ after the updates",
        &ac_targ.params().flat().unwrap(),
        &floats(&e["ac_targ"]),
    );
}
