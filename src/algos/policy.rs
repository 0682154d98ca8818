//! Loading a saved policy and watching it act: the engine of `test-policy`.
//!
//! Every algorithm saves `rs_save/model.json` (a [`ModelInfo`]: algorithm, environment, spaces,
//! network sizes) beside `rs_save/model.safetensors` (the parameters). [`load_policy`] rebuilds
//! the algorithm's network from the first and fills it from the second:
//!
//! | algo           | network             | saved parameter names (prefixes)  |
//! |----------------|---------------------|-----------------------------------|
//! | vpg, trpo, ppo | [`MlpActorCritic`]  | `pi.*`, `v.*`                     |
//! | ddpg           | [`DdpgActorCritic`] | `pi.*`, `q.*`                     |
//! | td3            | [`Td3ActorCritic`]  | `pi.*`, `q1.*`, `q2.*`            |
//! | sac            | [`SacActorCritic`]  | `pi.*`, `q1.*`, `q2.*`            |
//!
//! Each network's `params()` gives the exact names; every one must be in the file, with its shape.
//!
//! [`run_policy`] then runs episodes and prints, as Spinning Up's `test_policy` does,
//! `Episode k \t EpRet x \t EpLen n` for each and a summary table.

use std::collections::HashMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use candle_core::{Device, Tensor};
use rand::RngCore;

use super::ddpg::DdpgActorCritic;
use super::sac::SacActorCritic;
use super::td3::Td3ActorCritic;
use super::{obs_row, to_action, ModelInfo};
use crate::env::{Env, Space};
use crate::nn::{self, MlpActorCritic, MlpDetActor, ParamSet, SquashedGaussianActor};

/// Why a saved policy could not be loaded or run (the CLI exits with status 2 for these).
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("{0}")]
    MissingDir(String),
    #[error("{0}")]
    MissingModel(String),
    #[error("{0}")]
    CorruptModel(String),
    #[error("{0}")]
    DoesNotFit(String),
}

/// A policy rebuilt from a run's saved model.
pub struct LoadedPolicy {
    info: ModelInfo,
    net: PolicyNet,
    obs_dim: usize,
}

enum PolicyNet {
    /// vpg, trpo, ppo: a categorical or Gaussian actor.
    OnPolicy(MlpActorCritic),
    /// ddpg, td3: a = act_limit tanh(MLP(o)).
    Deterministic(MlpDetActor),
    /// sac: a squashed Gaussian.
    Sac(SquashedGaussianActor),
}

impl LoadedPolicy {
    /// The environment id the model was trained on.
    pub fn env_id(&self) -> &str {
        &self.info.env
    }

    /// Everything `model.json` says about the model.
    pub fn info(&self) -> &ModelInfo {
        &self.info
    }

    /// The action for one observation. `deterministic` takes the distribution's mode (the mean
    /// action act_limit tanh(mu) for SAC); DDPG and TD3 policies are deterministic anyway.
    pub fn act(
        &self,
        obs: &[f32],
        deterministic: bool,
        rng: &mut dyn RngCore,
    ) -> anyhow::Result<Vec<f32>> {
        if obs.len() != self.obs_dim {
            return Err(PolicyError::DoesNotFit(format!(
                "the {} policy takes observations of {} values, got {}",
                self.info.algo,
                self.obs_dim,
                obs.len()
            ))
            .into());
        }
        let a = match &self.net {
            PolicyNet::OnPolicy(ac) => ac.act(obs, deterministic, rng)?,
            PolicyNet::Deterministic(pi) => pi
                .forward(&obs_row(obs)?)?
                .flatten_all()?
                .to_vec1::<f32>()?,
            PolicyNet::Sac(pi) => {
                let dist = pi.distribution(&obs_row(obs)?)?;
                let a = if deterministic {
                    dist.mean_action()?
                } else {
                    dist.rsample(rng)?.0
                };
                a.flatten_all()?.to_vec1::<f32>()?
            }
        };
        Ok(a)
    }

    /// Whether `env` has the spaces the policy was trained with.
    pub fn check_env(&self, env: &dyn Env) -> anyhow::Result<()> {
        let (o, a) = (env.observation_space(), env.action_space());
        let obs_ok = !o.is_discrete() && o.flat_dim() == self.obs_dim;
        let act_ok = match (&self.info.action_space, a) {
            (Space::Discrete(n), Space::Discrete(m)) => n == m,
            (Space::Box { .. }, Space::Box { .. }) => {
                self.info.action_space.flat_dim() == a.flat_dim()
            }
            _ => false,
        };
        if !obs_ok || !act_ok {
            return Err(PolicyError::DoesNotFit(format!(
                "the model does not fit {}: it was trained on {} with observations {} and actions {}, \
                 but this environment has observations {o} and actions {a}",
                env.id(),
                self.info.env,
                self.info.observation_space,
                self.info.action_space
            ))
            .into());
        }
        Ok(())
    }
}

/// Load the policy saved in `run_dir/rs_save/`: the latest (`model.*`) when `itr` < 0, else the
/// snapshot `model{itr}.*`.
pub fn load_policy(run_dir: &Path, itr: i64) -> anyhow::Result<LoadedPolicy> {
    if !run_dir.is_dir() {
        return Err(PolicyError::MissingDir(format!(
            "no run directory at {}: give the output directory of a run (the folder with progress.txt and rs_save/)",
            run_dir.display()
        ))
        .into());
    }
    let save_dir = run_dir.join("rs_save");
    if !save_dir.is_dir() {
        let mut msg = format!(
            "{} has no saved model (no rs_save/ folder in it).",
            run_dir.display()
        );
        let runs = runs_below(run_dir);
        if !runs.is_empty() {
            let names: Vec<String> = runs
                .iter()
                .take(5)
                .map(|p| p.display().to_string())
                .collect();
            msg.push_str(&format!(
                " Runs with a saved model below it: {}",
                names.join(", ")
            ));
        } else {
            msg.push_str(
                " Runs of vpg, trpo, ppo, ddpg, td3 and sac save their model every save_freq epochs and at the end; the Part 3 examples simple_pg and rtg_pg save none.",
            );
        }
        return Err(PolicyError::MissingModel(msg).into());
    }
    let stem = if itr >= 0 {
        format!("model{itr}")
    } else {
        "model".to_string()
    };
    let json_path = save_dir.join(format!("{stem}.json"));
    let st_path = save_dir.join(format!("{stem}.safetensors"));
    for p in [&json_path, &st_path] {
        if !p.is_file() {
            let mut msg = format!("{} is missing.", p.display());
            let itrs = snapshot_itrs(&save_dir);
            if !itrs.is_empty() {
                let list: Vec<String> = itrs.iter().map(|i| i.to_string()).collect();
                msg.push_str(&format!(
                    " Snapshots saved in this run: --itr {}",
                    list.join(", ")
                ));
            }
            if itr >= 0 && save_dir.join("model.json").is_file() {
                msg.push_str(" (the latest model is loaded without --itr)");
            }
            if itr < 0 && save_dir.join("checkpoint.safetensors").is_file() {
                msg.push_str(&format!(
                    " The run stopped before its first model save (models are saved every save_freq epochs and at the end); continue it with `spinup-tutor run ALGO --resume {}`.",
                    run_dir.display()
                ));
            }
            return Err(PolicyError::MissingModel(msg).into());
        }
    }

    let text = std::fs::read_to_string(&json_path).map_err(|e| {
        PolicyError::CorruptModel(format!("cannot read {}: {e}", json_path.display()))
    })?;
    let info = parse_model_info(&text).map_err(|e| {
        PolicyError::CorruptModel(format!(
            "{} is not a valid model description: {e}",
            json_path.display()
        ))
    })?;

    let does_not_fit = |why: String| {
        PolicyError::DoesNotFit(format!(
            "the model in {} does not fit: {why}",
            save_dir.display()
        ))
    };
    let obs_dim = nn::obs_dim(&info.observation_space).map_err(does_not_fit)?;
    let hid = &info.ac_kwargs.hidden_sizes;
    let act = info.ac_kwargs.activation;
    // The initial values are overwritten by the saved ones.
    let mut rng = nn::seeded_rng(0);
    let off_policy_action = || nn::box_action(&info.action_space, &info.algo).map_err(does_not_fit);
    let (params, net) = match info.algo.as_str() {
        "vpg" | "trpo" | "npg" | "ppo" => {
            let ac = MlpActorCritic::new(&info.observation_space, &info.action_space, hid, act, &mut rng)?;
            (ac.params(), PolicyNet::OnPolicy(ac))
        }
        "ddpg" => {
            let (act_dim, act_limit) = off_policy_action()?;
            let ac = DdpgActorCritic::new(obs_dim, act_dim, act_limit, &info.ac_kwargs, &mut rng)?;
            (ac.params(), PolicyNet::Deterministic(ac.pi))
        }
        "td3" => {
            let (act_dim, act_limit) = off_policy_action()?;
            let ac = Td3ActorCritic::new(obs_dim, act_dim, act_limit, &info.ac_kwargs, &mut rng)?;
            (ac.params().clone(), PolicyNet::Deterministic(ac.pi))
        }
        "sac" => {
            let (act_dim, act_limit) = off_policy_action()?;
            let ac = SacActorCritic::new(obs_dim, act_dim, act_limit, &info.ac_kwargs, &mut rng)?;
            (ac.params(), PolicyNet::Sac(ac.pi))
        }
        other => {
            return Err(PolicyError::CorruptModel(format!(
                "{} names the algorithm '{other}', which this version cannot rebuild (known: vpg, trpo, ppo, ddpg, td3, sac)",
                json_path.display()
            ))
            .into())
        }
    };
    load_params(&params, &st_path, &info)?;
    Ok(LoadedPolicy { info, net, obs_dim })
}

/// Read `model.json`. JSON has no infinity, so unbounded space limits were written as `null`:
/// they are read back as -inf in `low` and +inf in `high`.
fn parse_model_info(text: &str) -> serde_json::Result<ModelInfo> {
    let mut v: serde_json::Value = serde_json::from_str(text)?;
    for space in ["observation_space", "action_space"] {
        if let Some(b) = v.get_mut(space).and_then(|s| s.get_mut("Box")) {
            for (key, inf) in [("low", f64::NEG_INFINITY), ("high", f64::INFINITY)] {
                if let Some(serde_json::Value::Array(xs)) = b.get_mut(key) {
                    for x in xs.iter_mut().filter(|x| x.is_null()) {
                        // serde_json cannot hold inf as a number; a huge float becomes inf in f32.
                        *x = serde_json::json!(inf.signum() * f64::MAX);
                    }
                }
            }
        }
    }
    serde_json::from_value(v)
}

/// Fill `params` from a safetensors file: every name must be there with the same shape.
fn load_params(params: &ParamSet, path: &Path, info: &ModelInfo) -> Result<(), PolicyError> {
    let map: HashMap<String, Tensor> =
        candle_core::safetensors::load(path, &Device::Cpu).map_err(|e| {
            PolicyError::CorruptModel(format!(
                "cannot read the parameters in {}: {e}",
                path.display()
            ))
        })?;
    let sizes = format!(
        "{} with hidden sizes {:?}",
        info.algo, info.ac_kwargs.hidden_sizes
    );
    for (name, var) in params.names().iter().zip(params.vars()) {
        let t = map.get(name).ok_or_else(|| {
            PolicyError::DoesNotFit(format!(
                "the model does not fit: {} has no parameter '{name}', which the {sizes} network needs",
                path.display()
            ))
        })?;
        if t.dims() != var.dims() {
            return Err(PolicyError::DoesNotFit(format!(
                "the model does not fit: parameter '{name}' in {} has shape {:?}, the {sizes} network expects {:?}",
                path.display(),
                t.dims(),
                var.dims()
            )));
        }
        let t = t
            .to_dtype(candle_core::DType::F32)
            .and_then(|t| var.set(&t));
        t.map_err(|e| {
            PolicyError::CorruptModel(format!("parameter '{name}' in {}: {e}", path.display()))
        })?;
    }
    Ok(())
}

/// The snapshot numbers `i` of `model{i}.json` files in `save_dir`, sorted.
fn snapshot_itrs(save_dir: &Path) -> Vec<u64> {
    let mut itrs: Vec<u64> = std::fs::read_dir(save_dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            name.strip_prefix("model")?
                .strip_suffix(".json")?
                .parse()
                .ok()
        })
        .collect();
    itrs.sort_unstable();
    itrs
}

/// Directories up to two levels below `dir` that hold `rs_save/model.json` (for a hint when the
/// experiment's folder is given instead of one run's).
fn runs_below(dir: &Path) -> Vec<PathBuf> {
    let mut found = Vec::new();
    let subdirs = |d: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| p.is_dir())
            .collect();
        v.sort();
        v
    };
    for d in subdirs(dir) {
        if d.join("rs_save").join("model.json").is_file() {
            found.push(d.clone());
        }
        for d2 in subdirs(&d) {
            if d2.join("rs_save").join("model.json").is_file() {
                found.push(d2);
            }
        }
    }
    found
}

/// Seconds per frame for real-time rendering: the environment's time step where known.
pub fn frame_period(env_id: &str) -> f64 {
    match env_id.strip_prefix("gym:").unwrap_or(env_id) {
        "CartPole-v1" => 0.02,
        "Acrobot-v1" => 0.2,
        "MountainCar-v0" | "MountainCarContinuous-v0" => 1.0 / 30.0,
        "Pendulum-v1" => 0.05,
        "InvertedPendulum-rs-v0" | "InvertedPendulum-v5" | "InvertedPendulum-v4" => 0.04,
        _ => 1.0 / 50.0,
    }
}

/// Run `num_episodes` episodes of `policy` in `env`, printing each episode's return and length and
/// then a summary to `out`; returns (EpRet, EpLen) per episode.
///
/// An episode ends when the environment terminates or truncates it, or after `max_ep_len` steps
/// (0: no limit of our own). With `render`, and when stdout is a terminal, each step is drawn
/// with `env.render_text()` at the environment's real-time speed.
pub fn run_policy(
    env: &mut dyn Env,
    policy: &LoadedPolicy,
    max_ep_len: usize,
    num_episodes: usize,
    render: bool,
    deterministic: bool,
    out: &mut dyn Write,
) -> anyhow::Result<Vec<(f64, usize)>> {
    policy.check_env(env)?;
    let animate = render && std::io::stdout().is_terminal();
    let dt = Duration::from_secs_f64(frame_period(env.id()));
    let mut rng = nn::seeded_rng(rand::random());
    let mut results: Vec<(f64, usize)> = Vec::with_capacity(num_episodes);
    let mut lines: Vec<String> = Vec::new();
    if animate {
        // Clear the screen once; later frames only move the cursor home and redraw.
        write!(out, "\x1b[2J")?;
    }
    for n in 0..num_episodes {
        let mut o = env.reset(None)?;
        let (mut ep_ret, mut ep_len) = (0f64, 0usize);
        let mut next_frame = Instant::now();
        loop {
            if animate {
                draw_frame(
                    out,
                    env,
                    &format!(
                        "episode {}/{num_episodes}  step {ep_len}  return {ep_ret:.2}",
                        n + 1
                    ),
                    &lines,
                )?;
                next_frame += dt;
                std::thread::sleep(next_frame.saturating_duration_since(Instant::now()));
            }
            let a = policy.act(&o, deterministic, &mut rng)?;
            let s = env.step(&to_action(env.action_space(), &a))?;
            ep_ret += s.reward;
            ep_len += 1;
            o = s.obs;
            if s.terminated || s.truncated || (max_ep_len > 0 && ep_len == max_ep_len) {
                break;
            }
        }
        let line = format!("Episode {n} \t EpRet {ep_ret:.3} \t EpLen {ep_len}");
        if animate {
            lines.push(line);
            draw_frame(
                out,
                env,
                &format!(
                    "episode {}/{num_episodes}  done: return {ep_ret:.2} in {ep_len} steps",
                    n + 1
                ),
                &lines,
            )?;
            std::thread::sleep(dt * 10);
        } else {
            writeln!(out, "{line}")?;
        }
        results.push((ep_ret, ep_len));
    }
    if animate {
        // Leave the plain log on the screen.
        write!(out, "\x1b[H\x1b[2J")?;
        for line in &lines {
            writeln!(out, "{line}")?;
        }
    }
    if !results.is_empty() {
        let rets: Vec<f64> = results.iter().map(|r| r.0).collect();
        let (mean, std, min, max) = crate::logx::stats(&rets);
        let ep_len = results.iter().map(|r| r.1 as f64).sum::<f64>() / results.len() as f64;
        let row: Vec<(String, f64)> = [
            ("AverageEpRet", mean),
            ("StdEpRet", std),
            ("MaxEpRet", max),
            ("MinEpRet", min),
            ("EpLen", ep_len),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        writeln!(out, "{}", crate::logx::format_table(&row))?;
    }
    out.flush()?;
    Ok(results)
}

/// Redraw in place: a status line, the frame, then the last episode lines.
fn draw_frame(
    out: &mut dyn Write,
    env: &dyn Env,
    status: &str,
    lines: &[String],
) -> std::io::Result<()> {
    let mut s = format!("\x1b[H{}  {status}\x1b[K\n", env.id());
    for l in env.render_text().lines() {
        s.push_str(l);
        s.push_str("\x1b[K\n");
    }
    s.push('\n');
    for l in &lines[lines.len().saturating_sub(5)..] {
        s.push_str(l);
        s.push_str("\x1b[K\n");
    }
    s.push_str("\x1b[J");
    out.write_all(s.as_bytes())?;
    out.flush()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algos::{ddpg, ppo, sac, td3, AcKwargs, RunOptions};
    use crate::nn::Activation;

    fn cartpole() -> anyhow::Result<Box<dyn Env>> {
        Ok(crate::env::make("CartPole-v1")?)
    }

    fn pendulum() -> anyhow::Result<Box<dyn Env>> {
        Ok(crate::env::make("Pendulum-v1")?)
    }

    fn small() -> AcKwargs {
        AcKwargs {
            hidden_sizes: vec![16, 16],
            activation: Activation::Relu,
        }
    }

    fn kind(e: &anyhow::Error) -> &PolicyError {
        e.downcast_ref::<PolicyError>()
            .unwrap_or_else(|| panic!("not a PolicyError: {e:#}"))
    }

    #[test]
    fn ppo_run_is_loaded_and_run() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = ppo::PpoConfig {
            steps_per_epoch: 200,
            epochs: 1,
            train_pi_iters: 2,
            train_v_iters: 2,
            ..Default::default()
        };
        ppo::ppo(
            &cartpole,
            &cfg,
            RunOptions::quiet(Some(dir.path()), "ppo"),
            &crate::algos::Exec::single(),
            &Default::default(),
        )
        .unwrap();
        let policy = load_policy(dir.path(), -1).unwrap();
        assert_eq!(policy.env_id(), "CartPole-v1");
        assert_eq!(policy.info().algo, "ppo");
        let mut env = cartpole().unwrap();
        let mut out = Vec::new();
        let res = run_policy(env.as_mut(), &policy, 0, 3, true, true, &mut out).unwrap();
        assert_eq!(res.len(), 3);
        let text = String::from_utf8(out).unwrap();
        assert!(text.contains("Episode 0 \t EpRet "), "{text}");
        assert!(text.contains("Episode 2 \t EpRet "), "{text}");
        assert!(
            text.contains("AverageEpRet") && text.contains("EpLen"),
            "{text}"
        );
        assert!(
            !text.contains("\x1b["),
            "no animation when stdout is not a terminal"
        );
        // max_ep_len cuts episodes.
        let res = run_policy(env.as_mut(), &policy, 5, 2, false, false, &mut Vec::new()).unwrap();
        assert!(res.iter().all(|r| r.1 <= 5));
        // Model and environment must agree.
        let err = run_policy(
            pendulum().unwrap().as_mut(),
            &policy,
            0,
            1,
            false,
            false,
            &mut Vec::new(),
        )
        .unwrap_err();
        assert!(matches!(kind(&err), PolicyError::DoesNotFit(_)), "{err}");
        assert!(err.to_string().contains("does not fit"), "{err}");
    }

    #[test]
    fn off_policy_runs_are_loaded_and_run() {
        for algo in ["ddpg", "td3", "sac"] {
            let dir = tempfile::tempdir().unwrap();
            let opts = RunOptions::quiet(Some(dir.path()), algo);
            let (spe, start, after, every, batch, tests) = (150, 50, 50, 50, 16, 1);
            match algo {
                "ddpg" => {
                    let cfg = ddpg::DdpgConfig {
                        ac_kwargs: small(),
                        steps_per_epoch: spe,
                        epochs: 1,
                        start_steps: start,
                        update_after: after,
                        update_every: every,
                        batch_size: batch,
                        num_test_episodes: tests,
                        ..Default::default()
                    };
                    ddpg::ddpg(
                        &pendulum,
                        &cfg,
                        opts,
                        &crate::algos::Exec::single(),
                        &Default::default(),
                    )
                    .unwrap();
                }
                "td3" => {
                    let cfg = td3::Td3Config {
                        ac_kwargs: small(),
                        steps_per_epoch: spe,
                        epochs: 1,
                        start_steps: start,
                        update_after: after,
                        update_every: every,
                        batch_size: batch,
                        num_test_episodes: tests,
                        ..Default::default()
                    };
                    td3::td3(
                        &pendulum,
                        &cfg,
                        opts,
                        &crate::algos::Exec::single(),
                        &Default::default(),
                    )
                    .unwrap();
                }
                _ => {
                    let cfg = sac::SacConfig {
                        ac_kwargs: small(),
                        steps_per_epoch: spe,
                        epochs: 1,
                        start_steps: start,
                        update_after: after,
                        update_every: every,
                        batch_size: batch,
                        num_test_episodes: tests,
                        ..Default::default()
                    };
                    sac::sac(&pendulum, &cfg, opts, &crate::algos::Exec::single()).unwrap();
                }
            }
            let policy = load_policy(dir.path(), -1).unwrap_or_else(|e| panic!("{algo}: {e:#}"));
            assert_eq!(policy.info().algo, algo);
            assert_eq!(policy.info().epoch, 1);
            let mut rng = nn::seeded_rng(1);
            let o = [0.5f32, -0.5, 1.0];
            let a = policy.act(&o, true, &mut rng).unwrap();
            assert_eq!(a.len(), 1);
            assert!(a[0].abs() <= 2.0, "{algo}: {a:?}");
            // Deterministic actions repeat.
            assert_eq!(a, policy.act(&o, true, &mut rng).unwrap(), "{algo}");
            assert!(policy.act(&[0.0; 4], true, &mut rng).is_err());
            let mut out = Vec::new();
            let res = run_policy(
                pendulum().unwrap().as_mut(),
                &policy,
                20,
                2,
                false,
                false,
                &mut out,
            )
            .unwrap();
            assert_eq!(
                res.iter().map(|r| r.1).collect::<Vec<_>>(),
                vec![20, 20],
                "{algo}"
            );
            let text = String::from_utf8(out).unwrap();
            assert_eq!(
                text.lines().filter(|l| l.starts_with("Episode ")).count(),
                2,
                "{text}"
            );
            // A discrete-action env does not fit.
            let err = run_policy(
                cartpole().unwrap().as_mut(),
                &policy,
                0,
                1,
                false,
                false,
                &mut Vec::new(),
            )
            .unwrap_err();
            assert!(
                matches!(kind(&err), PolicyError::DoesNotFit(_)),
                "{algo}: {err}"
            );
        }
    }

    #[test]
    fn missing_and_corrupt_models_are_clear_errors() {
        let dir = tempfile::tempdir().unwrap();
        // No such directory.
        let err = load_policy(&dir.path().join("nope"), -1).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::MissingDir(_)), "{err}");
        assert!(err.to_string().contains("no run directory"), "{err}");
        // A directory without rs_save/.
        let err = load_policy(dir.path(), -1).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::MissingModel(_)), "{err}");

        // A real run to break in different ways.
        let run = dir.path().join("exp").join("exp_s0");
        let cfg = ppo::PpoConfig {
            steps_per_epoch: 100,
            epochs: 1,
            train_pi_iters: 1,
            train_v_iters: 1,
            ..Default::default()
        };
        ppo::ppo(
            &cartpole,
            &cfg,
            RunOptions::quiet(Some(&run), "exp"),
            &crate::algos::Exec::single(),
            &Default::default(),
        )
        .unwrap();
        // The experiment's folder instead of the run's: the run is suggested.
        let err = load_policy(&dir.path().join("exp"), -1).err().unwrap();
        assert!(err.to_string().contains("exp_s0"), "{err}");
        // A snapshot that was not saved.
        let err = load_policy(&run, 7).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::MissingModel(_)), "{err}");
        assert!(err.to_string().contains("model7.json"), "{err}");
        // Snapshots are found by number.
        let save = run.join("rs_save");
        std::fs::copy(save.join("model.json"), save.join("model3.json")).unwrap();
        std::fs::copy(
            save.join("model.safetensors"),
            save.join("model3.safetensors"),
        )
        .unwrap();
        assert!(load_policy(&run, 3).is_ok());
        let err = load_policy(&run, 4).err().unwrap();
        assert!(err.to_string().contains("--itr 3"), "{err}");

        // Corrupt JSON.
        let good_json = std::fs::read_to_string(save.join("model.json")).unwrap();
        std::fs::write(save.join("model.json"), "{ not json").unwrap();
        let err = load_policy(&run, -1).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::CorruptModel(_)), "{err}");
        // Other sizes than the saved tensors.
        let mut info = parse_model_info(&good_json).unwrap();
        assert_eq!(
            info.observation_space,
            cartpole().unwrap().observation_space().clone(),
            "infinite bounds survive"
        );
        info.ac_kwargs.hidden_sizes = vec![7];
        std::fs::write(
            save.join("model.json"),
            serde_json::to_string(&info).unwrap(),
        )
        .unwrap();
        let err = load_policy(&run, -1).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::DoesNotFit(_)), "{err}");
        assert!(err.to_string().contains("does not fit"), "{err}");
        // Another algorithm's layout: names are missing.
        info.ac_kwargs.hidden_sizes = vec![64, 64];
        info.algo = "td3".into();
        std::fs::write(
            save.join("model.json"),
            serde_json::to_string(&info).unwrap(),
        )
        .unwrap();
        let err = load_policy(&run, -1).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::DoesNotFit(_)), "{err}");
        // An unknown algorithm.
        info.algo = "dqn".into();
        std::fs::write(
            save.join("model.json"),
            serde_json::to_string(&info).unwrap(),
        )
        .unwrap();
        let err = load_policy(&run, -1).err().unwrap();
        assert!(err.to_string().contains("dqn"), "{err}");
        // Corrupt parameters.
        std::fs::write(save.join("model.json"), &good_json).unwrap();
        std::fs::write(save.join("model.safetensors"), b"garbage").unwrap();
        let err = load_policy(&run, -1).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::CorruptModel(_)), "{err}");
        // Missing parameters file.
        std::fs::remove_file(save.join("model.safetensors")).unwrap();
        let err = load_policy(&run, -1).err().unwrap();
        assert!(matches!(kind(&err), PolicyError::MissingModel(_)), "{err}");
    }

    #[test]
    fn frame_periods_follow_the_envs() {
        assert_eq!(frame_period("CartPole-v1"), 0.02);
        assert_eq!(frame_period("Pendulum-v1"), 0.05);
        assert_eq!(frame_period("gym:LunarLander-v3"), 0.02);
    }
}
