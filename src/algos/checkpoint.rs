//! Checkpoints, for resuming an interrupted run (`spinup-tutor run ... --resume DIR`).
//!
//! After every epoch, once that epoch's row is in `progress.txt`, worker 0 writes
//! `rs_save/checkpoint.safetensors`: the networks' parameters, the optimizers' state (Adam's m, v
//! and step count), the replay buffer of the off-policy algorithms, and a JSON description
//! (algorithm, environment, config, workers, epochs done, time spent, generator positions) in the
//! file's metadata. The file is written beside its final name and renamed over it, so a run
//! killed at any moment leaves either the previous checkpoint or the new one, never a torn one.
//!
//! Resuming cuts `progress.txt` back to its header plus the epochs the checkpoint records (a run
//! killed between writing a row and writing the checkpoint has one row too many), loads the
//! state and continues with the next epoch.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context, Result};
use serde::{Deserialize, Serialize};
use serde_json::Value as Json;

use crate::nn::{Adam, ParamSet, SeededRng};

/// Bumped when the layout changes; older checkpoints are refused with a message.
pub const VERSION: u32 = 1;

/// Where a run directory keeps its checkpoint.
pub fn path(dir: &Path) -> PathBuf {
    dir.join("rs_save").join("checkpoint.safetensors")
}

/// The description stored in checkpoint file `p`, refused when another format version wrote it.
fn parse_info(text: &str, p: &Path) -> Result<CheckpointInfo> {
    let version = serde_json::from_str::<Json>(text)
        .ok()
        .and_then(|v| v.get("version").and_then(Json::as_u64));
    if version != Some(VERSION as u64) {
        bail!("{} was written by another version of spinup-tutor (format {version:?}, this one reads {VERSION}); it cannot be resumed", p.display());
    }
    serde_json::from_str(text)
        .map_err(|e| anyhow!("{} is not a spinup-tutor checkpoint: {e}", p.display()))
}

/// What a checkpoint says about its run (stored as JSON in the file's metadata).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CheckpointInfo {
    pub version: u32,
    pub algo: String,
    pub env: String,
    /// Number of data-parallel workers the run uses.
    pub cpu: usize,
    /// Epochs finished (each with its row in progress.txt) when the checkpoint was written.
    pub epochs_done: usize,
    pub epochs: usize,
    /// Seconds of training so far, so that the `Time` column continues.
    pub elapsed: f64,
    /// The algorithm's hyperparameters, as in config.json (without `exp_name`).
    pub config: Json,
    /// Algorithm-specific scalars: Adam step counts, generator positions, step counters.
    pub state: BTreeMap<String, Json>,
}

/// A checkpoint: its description and named f32 arrays.
#[derive(Clone, Debug)]
pub struct Checkpoint {
    pub info: CheckpointInfo,
    pub arrays: BTreeMap<String, Vec<f32>>,
}

impl Checkpoint {
    pub fn new(
        algo: &str,
        env: &str,
        cpu: usize,
        epochs_done: usize,
        epochs: usize,
        elapsed: f64,
        config: Json,
    ) -> Checkpoint {
        let info = CheckpointInfo {
            version: VERSION,
            algo: algo.to_string(),
            env: env.to_string(),
            cpu,
            epochs_done,
            epochs,
            elapsed,
            config,
            state: BTreeMap::new(),
        };
        Checkpoint {
            info,
            arrays: BTreeMap::new(),
        }
    }

    pub fn put(&mut self, name: &str, values: Vec<f32>) {
        self.arrays.insert(name.to_string(), values);
    }

    pub fn get(&self, name: &str) -> Result<&[f32]> {
        self.arrays
            .get(name)
            .map(Vec::as_slice)
            .ok_or_else(|| anyhow!("the checkpoint has no '{name}'"))
    }

    /// All values of `params`, in their flat order.
    pub fn put_params(&mut self, name: &str, params: &ParamSet) -> Result<()> {
        self.put(name, params.flat()?);
        Ok(())
    }

    /// Load saved values into `params` (the network must have the same sizes).
    pub fn load_params(&self, name: &str, params: &ParamSet) -> Result<()> {
        params
            .set_flat(self.get(name)?)
            .with_context(|| format!("the checkpoint's '{name}' does not fit the network"))
    }

    /// An Adam optimizer's state: m and v as arrays, the rest as JSON.
    pub fn put_adam(&mut self, name: &str, opt: &Adam) {
        self.put(&format!("{name}.m"), opt.m.clone());
        self.put(&format!("{name}.v"), opt.v.clone());
        let scalars = serde_json::json!({ "lr": opt.lr, "beta1": opt.beta1, "beta2": opt.beta2, "eps": opt.eps, "t": opt.t });
        self.info.state.insert(name.to_string(), scalars);
    }

    pub fn adam(&self, name: &str) -> Result<Adam> {
        let s = self.state(name)?;
        let num = |k: &str| {
            s.get(k)
                .and_then(Json::as_f64)
                .ok_or_else(|| anyhow!("the checkpoint's '{name}' has no {k}"))
        };
        Ok(Adam {
            lr: num("lr")?,
            beta1: num("beta1")?,
            beta2: num("beta2")?,
            eps: num("eps")?,
            t: s.get("t")
                .and_then(Json::as_u64)
                .ok_or_else(|| anyhow!("the checkpoint's '{name}' has no t"))?,
            m: self.get(&format!("{name}.m"))?.to_vec(),
            v: self.get(&format!("{name}.v"))?.to_vec(),
        })
    }

    pub fn put_state(&mut self, name: &str, value: Json) {
        self.info.state.insert(name.to_string(), value);
    }

    pub fn state(&self, name: &str) -> Result<&Json> {
        self.info
            .state
            .get(name)
            .ok_or_else(|| anyhow!("the checkpoint has no '{name}'"))
    }

    /// A random generator's exact position (ChaCha: seed, stream, word position).
    pub fn put_rng(&mut self, name: &str, rng: &SeededRng) {
        let seed: Vec<u8> = rng.get_seed().to_vec();
        let value = serde_json::json!({ "seed": seed, "stream": rng.get_stream(), "word_pos": rng.get_word_pos().to_string() });
        self.put_state(name, value);
    }

    pub fn rng(&self, name: &str) -> Result<SeededRng> {
        use rand::SeedableRng;
        let s = self.state(name)?;
        let bad = || anyhow!("the checkpoint's generator '{name}' is unreadable");
        let seed: Vec<u8> = serde_json::from_value(s.get("seed").cloned().ok_or_else(bad)?)?;
        let seed: [u8; 32] = seed.try_into().map_err(|_| bad())?;
        let mut rng = SeededRng::from_seed(seed);
        rng.set_stream(s.get("stream").and_then(Json::as_u64).ok_or_else(bad)?);
        rng.set_word_pos(
            s.get("word_pos")
                .and_then(Json::as_str)
                .and_then(|w| w.parse().ok())
                .ok_or_else(bad)?,
        );
        Ok(rng)
    }

    /// Write `rs_save/checkpoint.safetensors` in `dir` atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        let bytes: BTreeMap<&str, Vec<u8>> = self
            .arrays
            .iter()
            .map(|(k, v)| (k.as_str(), v.iter().flat_map(|x| x.to_le_bytes()).collect()))
            .collect();
        let mut views = Vec::with_capacity(bytes.len());
        for (k, b) in &bytes {
            let view =
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![b.len() / 4], b)
                    .map_err(|e| anyhow!("checkpoint array '{k}': {e}"))?;
            views.push((*k, view));
        }
        let meta = HashMap::from([(
            "spinup_checkpoint".to_string(),
            serde_json::to_string(&self.info)?,
        )]);
        let data = safetensors::tensor::serialize(views, Some(meta))
            .map_err(|e| anyhow!("cannot encode the checkpoint: {e}"))?;
        let p = path(dir);
        crate::logx::write_atomic(&p, &data)
            .with_context(|| format!("cannot write {}", p.display()))
    }

    /// What the checkpoint of `dir` says about its run, or `None` when it has none, read from
    /// the file's header only (not its arrays, which hold a whole replay buffer for the
    /// off-policy algorithms): cheap enough to ask about every run in the way of a launch.
    pub fn load_info(dir: &Path) -> Result<Option<CheckpointInfo>> {
        use std::io::Read;
        let p = path(dir);
        let mut file = match std::fs::File::open(&p) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(anyhow!("cannot read {}: {e}", p.display())),
        };
        let unreadable = |e: &dyn std::fmt::Display| {
            anyhow!("{} is not a spinup-tutor checkpoint: {e}", p.display())
        };
        // A safetensors file starts with the header's length (u64, little-endian), then the
        // header: JSON whose `__metadata__` holds the description.
        let mut len = [0u8; 8];
        file.read_exact(&mut len).map_err(|e| unreadable(&e))?;
        let len = u64::from_le_bytes(len);
        if len > 100_000_000 {
            return Err(unreadable(&"its header is too long"));
        }
        let mut header = vec![0u8; len as usize];
        file.read_exact(&mut header).map_err(|e| unreadable(&e))?;
        let header: Json = serde_json::from_slice(&header).map_err(|e| unreadable(&e))?;
        let text = header
            .get("__metadata__")
            .and_then(|m| m.get("spinup_checkpoint"))
            .and_then(Json::as_str)
            .ok_or_else(|| unreadable(&"no description"))?;
        Ok(Some(parse_info(text, &p)?))
    }

    /// The checkpoint of run directory `dir`, or `None` when it has none.
    pub fn load(dir: &Path) -> Result<Option<Checkpoint>> {
        let p = path(dir);
        let data = match std::fs::read(&p) {
            Ok(d) => d,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(anyhow!("cannot read {}: {e}", p.display())),
        };
        let unreadable = |e: &dyn std::fmt::Display| {
            anyhow!("{} is not a spinup-tutor checkpoint: {e}", p.display())
        };
        let (_, meta) =
            safetensors::SafeTensors::read_metadata(&data).map_err(|e| unreadable(&e))?;
        let text = meta
            .metadata()
            .as_ref()
            .and_then(|m| m.get("spinup_checkpoint"))
            .ok_or_else(|| unreadable(&"no description"))?;
        let info = parse_info(text, &p)?;
        let st = safetensors::SafeTensors::deserialize(&data).map_err(|e| unreadable(&e))?;
        let mut arrays = BTreeMap::new();
        for name in st.names() {
            let t = st.tensor(name).map_err(|e| unreadable(&e))?;
            let v: Vec<f32> = t
                .data()
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect();
            arrays.insert(name.to_string(), v);
        }
        Ok(Some(Checkpoint { info, arrays }))
    }

    /// Refuse to continue with another algorithm, environment, worker count or config; the
    /// message names every difference.
    pub fn check_matches(&self, algo: &str, env: &str, cpu: usize, config: &Json) -> Result<()> {
        let i = &self.info;
        let mut diffs = Vec::new();
        if i.algo != algo {
            diffs.push(format!("the run is {}, not {algo}", i.algo));
        }
        if i.env != env {
            diffs.push(format!("the run's environment is {}, not {env}", i.env));
        }
        if i.cpu != cpu {
            diffs.push(format!(
                "the run uses --cpu {}, not {cpu} (the workers' seeds and batches would change)",
                i.cpu
            ));
        }
        diffs.extend(config_differences(&i.config, config));
        if !diffs.is_empty() {
            bail!("cannot resume: {}", diffs.join("; "));
        }
        Ok(())
    }
}

/// A piece of a run's state that a checkpoint keeps under a name.
pub trait Saved {
    fn save(&self, name: &str, ck: &mut Checkpoint) -> Result<()>;
    fn restore(&mut self, name: &str, ck: &Checkpoint) -> Result<()>;
}

impl Saved for ParamSet {
    fn save(&self, name: &str, ck: &mut Checkpoint) -> Result<()> {
        ck.put_params(name, self)
    }
    fn restore(&mut self, name: &str, ck: &Checkpoint) -> Result<()> {
        ck.load_params(name, self)
    }
}

impl Saved for Adam {
    fn save(&self, name: &str, ck: &mut Checkpoint) -> Result<()> {
        ck.put_adam(name, self);
        Ok(())
    }
    fn restore(&mut self, name: &str, ck: &Checkpoint) -> Result<()> {
        *self = ck.adam(name)?;
        Ok(())
    }
}

impl Saved for SeededRng {
    fn save(&self, name: &str, ck: &mut Checkpoint) -> Result<()> {
        ck.put_rng(name, self);
        Ok(())
    }
    fn restore(&mut self, name: &str, ck: &Checkpoint) -> Result<()> {
        *self = ck.rng(name)?;
        Ok(())
    }
}

/// A run's resumable state: `parts` names each field once, and both saving and restoring go
/// through that one list.
pub trait RunState {
    fn parts(&mut self) -> Vec<(&'static str, &mut dyn Saved)>;

    /// Continue from `resume` when given: the state as it left it, and the epochs done and
    /// seconds spent (`(0, 0.0)` for a new run).
    fn resume(&mut self, resume: Option<&Checkpoint>) -> Result<(usize, f64)> {
        let Some(ck) = resume else {
            return Ok((0, 0.0));
        };
        for (name, part) in self.parts() {
            part.restore(name, ck)?;
        }
        Ok((ck.info.epochs_done, ck.info.elapsed))
    }
}

/// Writes one run's checkpoints; what they say about the run is set once.
pub struct Saver {
    algo: &'static str,
    env: String,
    cpu: usize,
    epochs: usize,
    config: Json,
}

impl Saver {
    pub fn new(algo: &'static str, env: &str, cpu: usize, epochs: usize, config: Json) -> Saver {
        let env = env.to_string();
        Saver {
            algo,
            env,
            cpu,
            epochs,
            config,
        }
    }

    /// Save `state` in `dir` after `epochs_done` epochs (nothing without a directory).
    pub fn save(
        &self,
        dir: Option<&Path>,
        epochs_done: usize,
        elapsed: f64,
        state: &mut dyn RunState,
    ) -> Result<()> {
        let Some(dir) = dir else { return Ok(()) };
        let (algo, env, config) = (self.algo, &self.env, self.config.clone());
        let mut ck = Checkpoint::new(
            algo,
            env,
            self.cpu,
            epochs_done,
            self.epochs,
            elapsed,
            config,
        );
        for (name, part) in state.parts() {
            part.save(name, &mut ck)?;
        }
        ck.save(dir)
    }
}

/// The hyperparameters whose values differ, as `--key: the run has A, now B`.
pub fn config_differences(run: &Json, now: &Json) -> Vec<String> {
    let strip = |j: &Json| -> Vec<(String, Json)> {
        crate::config::flatten(j)
            .into_iter()
            .filter(|(k, _)| k != "exp_name")
            .collect()
    };
    let (a, b) = (strip(run), strip(now));
    let mut diffs = Vec::new();
    for (k, va) in &a {
        match b.iter().find(|(kb, _)| kb == k) {
            Some((_, vb)) if !same_value(va, vb) => {
                diffs.push(format!("--{k}: the run has {}, now {}", show(va), show(vb)))
            }
            None => diffs.push(format!("--{k}: the run has {}, now nothing", show(va))),
            _ => {}
        }
    }
    for (k, vb) in &b {
        if !a.iter().any(|(ka, _)| ka == k) {
            diffs.push(format!("--{k}: the run has nothing, now {}", show(vb)));
        }
    }
    diffs
}

/// A hyperparameter value for a message: an f32 setting stored as f64 (0.9900000095367432)
/// is shown as the f32 it is (0.99).
pub fn show(v: &Json) -> String {
    match v.as_f64() {
        Some(x) if v.is_f64() && (x as f32) as f64 == x => format!("{}", x as f32),
        _ => v.to_string(),
    }
}

/// JSON numbers compare by value (3 == 3.0), up to the last digits that a round trip through
/// JSON text may change (serde_json's parser is not exact in the last bit).
pub fn same_value(a: &Json, b: &Json) -> bool {
    match (a, b) {
        (Json::Number(_), Json::Number(_)) => {
            let (x, y) = (
                a.as_f64().unwrap_or(f64::NAN),
                b.as_f64().unwrap_or(f64::NAN),
            );
            x == y || (x - y).abs() <= 1e-12 * x.abs().max(y.abs())
        }
        (Json::Array(xs), Json::Array(ys)) => {
            xs.len() == ys.len() && xs.iter().zip(ys).all(|(x, y)| same_value(x, y))
        }
        _ => a == b,
    }
}

/// Cut `dir/progress.txt` back to its header and its first `epochs` rows (atomically).
/// Returns the header and those rows; with `epochs` = 0 the file is removed.
#[allow(clippy::type_complexity)]
pub fn truncate_progress(
    dir: &Path,
    epochs: usize,
) -> Result<(Vec<String>, Vec<Vec<(String, f64)>>)> {
    let p = dir.join("progress.txt");
    if epochs == 0 {
        match std::fs::remove_file(&p) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => bail!("cannot remove {}: {e}", p.display()),
        }
        return Ok((Vec::new(), Vec::new()));
    }
    let text =
        std::fs::read_to_string(&p).with_context(|| format!("cannot read {}", p.display()))?;
    let mut lines = text.split('\n');
    let header: Vec<String> = lines
        .next()
        .unwrap_or("")
        .split('\t')
        .map(str::to_string)
        .collect();
    if header.iter().all(|h| h.is_empty()) {
        bail!(
            "{} has no header, but the checkpoint records {epochs} epochs",
            p.display()
        );
    }
    let mut rows = Vec::with_capacity(epochs);
    let mut kept = format!("{}\n", header.join("\t"));
    for line in lines.take(epochs) {
        let vals: Vec<&str> = line.split('\t').collect();
        if vals.len() != header.len() {
            break;
        }
        rows.push(
            header
                .iter()
                .cloned()
                .zip(
                    vals.iter()
                        .map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN)),
                )
                .collect(),
        );
        kept.push_str(line);
        kept.push('\n');
    }
    if rows.len() < epochs {
        bail!("{} has {} complete rows, but the checkpoint records {epochs} epochs: it cannot be resumed", p.display(), rows.len());
    }
    crate::logx::write_atomic(&p, kept.as_bytes())?;
    Ok((header, rows))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngCore, SeedableRng};

    #[test]
    fn a_checkpoint_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let mut ck = Checkpoint::new(
            "ppo",
            "CartPole-v1",
            2,
            3,
            10,
            1.5,
            serde_json::json!({"gamma": 0.99}),
        );
        ck.put("theta", vec![1.0, -2.5, f32::MIN_POSITIVE]);
        ck.put("empty", vec![]);
        let mut ps = ParamSet::new();
        ps.add("w", vec![0.5, 0.25], &[2]).unwrap();
        let mut opt = Adam::new(&ps, 0.1);
        opt.step(&ps, &[1.0, -1.0]).unwrap();
        ck.put_adam("opt", &opt);
        let mut rng = crate::nn::seeded_rng(7);
        rng.set_stream(3);
        rng.next_u32();
        ck.put_rng("rng", &rng);
        ck.save(dir.path()).unwrap();

        let back = Checkpoint::load(dir.path()).unwrap().unwrap();
        assert_eq!(back.info, ck.info);
        assert_eq!(back.arrays, ck.arrays);
        let opt2 = back.adam("opt").unwrap();
        assert_eq!(
            (opt2.t, opt2.m.clone(), opt2.v.clone(), opt2.lr),
            (opt.t, opt.m.clone(), opt.v.clone(), opt.lr)
        );
        let mut rng2 = back.rng("rng").unwrap();
        assert_eq!(rng2.next_u64(), rng.next_u64());
        assert!(Checkpoint::load(&dir.path().join("nothing"))
            .unwrap()
            .is_none());
        let _ = crate::nn::SeededRng::seed_from_u64(0);
    }

    #[test]
    fn differences_are_named() {
        let ck = Checkpoint::new(
            "ppo",
            "CartPole-v1",
            1,
            3,
            10,
            0.0,
            serde_json::json!({"gamma": 0.99, "epochs": 10, "ac_kwargs": {"hidden_sizes": [64, 64]}}),
        );
        assert!(ck
            .check_matches(
                "ppo",
                "CartPole-v1",
                1,
                &serde_json::json!({"gamma": 0.99, "epochs": 10.0, "ac_kwargs": {"hidden_sizes": [64, 64]}, "exp_name": "x"})
            )
            .is_ok());
        let err = ck
            .check_matches("vpg", "CartPole-v1", 2, &serde_json::json!({"gamma": 0.9, "epochs": 10, "ac_kwargs": {"hidden_sizes": [32]}}))
            .unwrap_err()
            .to_string();
        for needle in [
            "the run is ppo, not vpg",
            "--cpu 1, not 2",
            "--gamma: the run has 0.99, now 0.9",
            "--ac_kwargs:hidden_sizes",
        ] {
            assert!(err.contains(needle), "{needle} missing: {err}");
        }
    }

    #[test]
    fn progress_is_cut_back_to_the_recorded_epochs() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("progress.txt");
        std::fs::write(&p, "Epoch\tAverageEpRet\n0\t10\n1\t20.5\n2\t3").unwrap();
        let (h, rows) = truncate_progress(dir.path(), 2).unwrap();
        assert_eq!(h, vec!["Epoch", "AverageEpRet"]);
        assert_eq!(rows[1][1], ("AverageEpRet".to_string(), 20.5));
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "Epoch\tAverageEpRet\n0\t10\n1\t20.5\n"
        );
        assert!(truncate_progress(dir.path(), 3).is_err());
        truncate_progress(dir.path(), 0).unwrap();
        assert!(!p.exists());
    }
}
