//! The learning stage shared by exercises 3.2 and 3.3: PPO on CartPole-v1 with the learner's
//! part plugged in through the algorithm's exercise hooks ([`crate::algos::ppo::PpoHooks`]),
//! judged on the mean `AverageEpRet` of the last 5 epochs.

use super::events::{Event, Outcome, Reporter};
use super::report::{self, format_num, Request};
use crate::algos::ppo::{ppo, PpoConfig, PpoHooks};
use crate::algos::{AcKwargs, Exec, RunOptions};
use crate::nn::Activation;

/// The environment of the stage (`--env` may change it).
pub const ENV: &str = "CartPole-v1";
/// Epochs and steps of the run.
pub const EPOCHS: usize = 15;
pub const STEPS_PER_EPOCH: usize = 2000;
/// The bar on the mean AverageEpRet of the last 5 epochs (a random policy scores about 22).
pub const BAR: f64 = 150.0;

/// The columns of the live epoch table.
const COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "MaxEpRet",
    "EpLen",
    "LossPi",
    "KL",
    "ClipFrac",
    "Time",
];

/// The PPO settings of the stage.
pub fn config(seed: u64) -> PpoConfig {
    PpoConfig {
        seed,
        epochs: EPOCHS,
        steps_per_epoch: STEPS_PER_EPOCH,
        ac_kwargs: AcKwargs {
            hidden_sizes: vec![32, 32],
            activation: Activation::Tanh,
        },
        pi_lr: 1e-3,
        train_pi_iters: 40,
        train_v_iters: 40,
        target_kl: 0.02,
        ..Default::default()
    }
}

/// Run PPO with `hooks` and return the AverageEpRet of every epoch, or why it stopped.
pub fn run(what: &str, hooks: &PpoHooks, req: &Request, r: &Reporter) -> Result<Vec<f64>, String> {
    let env_name = req.env.clone().unwrap_or_else(|| ENV.to_string());
    let make_env = {
        let name = env_name.clone();
        move || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make(&name)?) }
    };
    if let Err(e) = make_env() {
        return Err(format!("cannot make the environment {env_name}: {e}"));
    }
    let cfg = config(req.seed);
    let run = format!("ppo with your {what}");
    r.emit(Event::RunStart {
        run: run.clone(),
        env: env_name.clone(),
        epochs: cfg.epochs,
        columns: COLUMNS.iter().map(|s| s.to_string()).collect(),
    });
    let (hook_r, hook_run) = (r.clone(), run.clone());
    let mut opts = RunOptions::quiet(None, "onpolicy_stage");
    opts.hooks.push(Box::new(move |row| {
        hook_r.emit(Event::Epoch {
            run: hook_run.clone(),
            row: report::row_of(row),
        })
    }));
    match report::guard(|| ppo(&make_env, &cfg, opts, &Exec::single(), hooks)) {
        Ok(Ok(s)) => Ok(s.column("AverageEpRet")),
        Ok(Err(e)) => Err(format!(
            "PPO stopped with an error: {}",
            report::first_line(&format!("{e:#}"))
        )),
        Err(msg) => Err(format!("PPO stopped: your code {msg}")),
    }
}

/// The pass rule on the per-epoch AverageEpRet.
pub fn judge(what: &str, returns: &[f64], r: &Reporter) -> Outcome {
    let tail = &returns[returns.len().saturating_sub(5)..];
    if tail.is_empty() {
        return Outcome::fail("the run logged no epochs");
    }
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    let detail = format!(
        "mean AverageEpRet of the last {} epochs {} (the first epoch: {})",
        tail.len(),
        format_num(mean),
        format_num(returns[0])
    );
    let ok = mean > BAR;
    r.check("learning: last 5 epochs", ok, detail.clone());
    if ok {
        Outcome::pass(format!(
            "PPO learns CartPole with your {what}: {detail}, above the bar of {BAR}."
        ))
    } else {
        Outcome::fail(format!(
            "PPO did not learn well enough with your {what} ({detail}; the bar is {BAR}). The value checks pass, so look at what they cannot see: the parts used on long paths, the end of a path, and the scale of the numbers."
        ))
    }
}

/// The stage's section title and rule.
pub fn announce(what: &str, req: &Request, r: &Reporter) {
    let env = req.env.clone().unwrap_or_else(|| ENV.to_string());
    r.section(format!(
        "Training PPO on {env} with your {what}: {EPOCHS} epochs of {STEPS_PER_EPOCH} steps"
    ));
    r.info(format!(
        "passes when the mean AverageEpRet of the last 5 epochs is above {BAR} (a random policy scores about 22)"
    ));
}
