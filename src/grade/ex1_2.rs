//! Grader of exercise 1.2: an MLP Gaussian policy for PPO.
//!
//! First quick structural checks of the three pieces the learner writes (the MLP builder, the
//! diagonal Gaussian's `sample`, the actor), each with a message that says what is wrong; then
//! the reference PPO trains with the learner's actor (20 epochs of 4000 steps, hidden sizes
//! [64, 64] with tanh, PPO's defaults) on `InvertedPendulum-v5` when Gymnasium has MuJoCo, else
//! the native `InvertedPendulum-rs-v0`. It passes when the mean `AverageEpRet` of the last 5
//! epochs is above 500, or one of them reaches the maximum return of 1000.

use candle_core::{Device, Module, Tensor};

use super::events::{Event, Outcome, Reporter};
use super::report::{self, format_num, shape_str, Request};
use crate::algos::ppo::{ppo, PpoConfig, PpoHooks};
use crate::algos::rollout::{ActorFn, OnPolicyHooks};
use crate::algos::{AcKwargs, Exec, RunOptions};
use crate::env::Space;
use crate::nn::{Activation, Actor, DistParams, Distribution, ParamSet, SeededRng};

pub const TITLE: &str = "Gaussian policy for PPO";

/// Epochs and steps of the learning check (Spinning Up's).
pub const EPOCHS: usize = 20;
pub const STEPS_PER_EPOCH: usize = 4000;
/// Pass when the mean AverageEpRet of the last 5 epochs is above this...
pub const BAR: f64 = 500.0;
/// ...or one of them reaches this (InvertedPendulum's maximum).
pub const MAX_RETURN: f64 = 1000.0;

/// The columns of the live epoch table.
const COLUMNS: &[&str] = &[
    "Epoch",
    "AverageEpRet",
    "MaxEpRet",
    "EpLen",
    "Entropy",
    "KL",
    "Time",
];

/// The exercise binary's `main`: grade the learner's `mlp`, `DiagonalGaussian::new` and
/// `MlpGaussianActor::new`, and exit.
pub fn serve<M, D, A, FM, FD, FA>(mlp: FM, gaussian: FD, actor: FA) -> !
where
    M: Module,
    D: Distribution,
    A: Actor + 'static,
    FM: Fn(
        &mut ParamSet,
        &str,
        &[usize],
        Activation,
        Activation,
        &mut SeededRng,
    ) -> candle_core::Result<M>,
    FD: Fn(Tensor, Tensor) -> D,
    FA: Fn(usize, usize, &[usize], Activation, &mut SeededRng) -> candle_core::Result<A>
        + Send
        + Sync
        + 'static,
{
    report::serve("1.2", |req, r| grade(&mlp, &gaussian, actor, req, r))
}

/// The environment of the learning check: `--env`, else MuJoCo's InvertedPendulum-v5 when it
/// is installed, else the native one.
pub fn default_env(req: &Request) -> String {
    if let Some(e) = &req.env {
        return e.clone();
    }
    #[cfg(feature = "gymnasium")]
    if crate::env::gym::mujoco_available().is_ok() {
        return "InvertedPendulum-v5".to_string();
    }
    "InvertedPendulum-rs-v0".to_string()
}

// ---------------------------------------------------------------------------------------------
// The MLP
// ---------------------------------------------------------------------------------------------

/// y = x W + b through `ps`'s parameters taken as (weight [in, out], bias [out]) pairs, with
/// `hidden` between layers and `out` after the last. `None` if the parameters are not laid out
/// that way.
fn manual_forward(
    ps: &ParamSet,
    x: &Tensor,
    hidden: Activation,
    out: Activation,
) -> Option<Tensor> {
    let vars = ps.vars();
    if vars.is_empty() || !vars.len().is_multiple_of(2) {
        return None;
    }
    let n = vars.len() / 2;
    let mut h = x.clone();
    for (j, pair) in vars.chunks(2).enumerate() {
        let (w, b) = (pair[0].as_tensor(), pair[1].as_tensor());
        if w.rank() != 2
            || b.rank() != 1
            || w.dims()[1] != b.dims()[0]
            || h.dims().last() != Some(&w.dims()[0])
        {
            return None;
        }
        h = h.matmul(w).ok()?.broadcast_add(b).ok()?;
        h = if j + 1 < n {
            hidden.apply(&h).ok()?
        } else {
            out.apply(&h).ok()?
        };
    }
    Some(h)
}

fn same(a: &Tensor, b: &Tensor) -> bool {
    match (report::values(a), report::values(b)) {
        (Ok(x), Ok(y)) => {
            x.len() == y.len()
                && x.iter()
                    .zip(&y)
                    .all(|(p, q)| report::close(*p, *q, 1e-4, 1e-5))
        }
        _ => false,
    }
}

/// One call of the learner's `mlp`, checked. Returns an error message or nothing.
fn check_mlp_case<M, FM>(
    mlp: &FM,
    sizes: &[usize],
    hidden: Activation,
    out_act: Activation,
    seed: u64,
) -> Result<(), String>
where
    M: Module,
    FM: Fn(
        &mut ParamSet,
        &str,
        &[usize],
        Activation,
        Activation,
        &mut SeededRng,
    ) -> candle_core::Result<M>,
{
    let mut ps = ParamSet::new();
    let mut rng = crate::nn::seeded_rng(seed);
    let net = report::call(|| mlp(&mut ps, "net", sizes, hidden, out_act, &mut rng))
        .map_err(|m| format!("mlp {m}"))?;
    let want_numel: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
    if ps.numel() == 0 {
        return Err("no parameters were registered in `params`: create each layer with `Linear::new(params, ...)` so the optimizer can find its weights".into());
    }
    if ps.numel() != want_numel {
        let layers: Vec<String> = sizes
            .windows(2)
            .map(|w| format!("{}x{} + {}", w[0], w[1], w[1]))
            .collect();
        return Err(format!(
            "the network has {} parameters, expected {want_numel} (one Linear layer per pair of neighbouring sizes: {}). Its parameters: {}",
            ps.numel(),
            layers.join(", "),
            ps.names().iter().zip(ps.vars()).map(|(n, v)| format!("{n} {}", shape_str(v.dims()))).collect::<Vec<_>>().join(", ")
        ));
    }
    // Inputs large enough that tanh saturates somewhere, so missing activations show.
    let batch = 5;
    let xs: Vec<f32> = (0..batch * sizes[0])
        .map(|i| ((i * 7919 % 23) as f32 - 11.0) * 0.6)
        .collect();
    let x = Tensor::from_vec(xs, (batch, sizes[0]), &Device::Cpu).map_err(|e| e.to_string())?;
    let y = report::call(|| net.forward(&x)).map_err(|m| format!("forward {m}"))?;
    let want_shape = [batch, sizes[sizes.len() - 1]];
    if y.dims() != want_shape {
        return Err(format!(
            "forward on a batch of shape {} returned shape {}, expected {}",
            shape_str(x.dims()),
            shape_str(y.dims()),
            shape_str(&want_shape)
        ));
    }
    if let Some(want) = manual_forward(&ps, &x, hidden, out_act) {
        if !same(&y, &want) {
            let variants = [
                (Activation::Identity, Activation::Identity, "no activation is applied between the layers: apply `activation` after every layer but the last".to_string()),
                (hidden, hidden, "the last layer gets `activation` too; after the last layer apply `output_activation` instead".to_string()),
                (hidden, Activation::Identity, "`output_activation` is ignored: apply it after the last layer".to_string()),
                (out_act, hidden, "`activation` and `output_activation` are swapped".to_string()),
                (Activation::Tanh, out_act, format!("the hidden layers use tanh although `activation` is {}: use the argument, not a fixed function", hidden.name())),
                (Activation::Tanh, Activation::Tanh, format!("every layer uses tanh; use `activation` ({}) between layers and `output_activation` ({}) after the last", hidden.name(), out_act.name())),
            ];
            for (h, o, msg) in variants {
                if (h, o) != (hidden, out_act) {
                    if let Some(v) = manual_forward(&ps, &x, h, o) {
                        if same(&y, &v) {
                            return Err(format!(
                                "the output does not match x W + b layer by layer: {msg}"
                            ));
                        }
                    }
                }
            }
            return Err("the output does not match the layers applied in order (x W + b, then the activation) with the registered weights".into());
        }
    }
    // Every parameter must get a gradient.
    let grads = report::call(|| y.sum_all()?.backward())
        .map_err(|m| format!("the backward pass through your network {m}"))?;
    for (n, v) in ps.names().iter().zip(ps.vars()) {
        if grads.get(v.as_tensor()).is_none() {
            return Err(format!(
                "parameter '{n}' gets no gradient from the output: is it used in forward?"
            ));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// The distribution
// ---------------------------------------------------------------------------------------------

fn check_sample<D, FD>(gaussian: &FD, seed: u64) -> Result<Option<String>, String>
where
    D: Distribution,
    FD: Fn(Tensor, Tensor) -> D,
{
    let n = 20_000;
    let mu_row = [1.0f32, -2.0];
    let ls = [-0.5f32, 0.3];
    let dev = &Device::Cpu;
    let mu = Tensor::from_slice(&mu_row, (1, 2), dev)
        .and_then(|t| t.broadcast_as((n, 2))?.contiguous())
        .map_err(|e| e.to_string())?;
    let log_std = Tensor::from_slice(&ls, 2, dev).map_err(|e| e.to_string())?;
    let dist = report::guard(|| gaussian(mu.clone(), log_std.clone()))
        .map_err(|m| format!("making your distribution {m}"))?;
    let mut rng = crate::nn::seeded_rng(seed);
    let a = report::call(|| dist.sample(&mut rng)).map_err(|m| format!("sample {m}"))?;
    if a.dims() != [n, 2] {
        return Err(format!("sample returned shape {}; for a mean of shape [{n}, 2] it must return one action per row, shape [{n}, 2]", shape_str(a.dims())));
    }
    let v = report::values(&a).map_err(|e| e.to_string())?;
    let mut notes = None;
    for j in 0..2 {
        let col: Vec<f64> = v.iter().skip(j).step_by(2).copied().collect();
        let (mean, std, _, _) = crate::logx::stats(&col);
        let want_std = (ls[j] as f64).exp();
        if std < 1e-6 {
            return Err("every sample equals the mean: sample must add noise, a = mu + exp(log_std) * z with z ~ N(0, 1)".into());
        }
        let rel = |s: f64, w: f64| (s - w).abs() / w;
        if rel(std, want_std) > 0.04 {
            let named = [
                ((ls[j] as f64).abs(), "the noise was scaled by log_std itself; the standard deviation is exp(log_std)"),
                ((2.0 * ls[j] as f64).exp(), "the noise was scaled by the variance exp(2 log_std); scale it by the standard deviation exp(log_std)"),
                (1.0, "the noise is not scaled: multiply z by the standard deviation exp(log_std)"),
            ];
            let why = named
                .iter()
                .find(|(s, _)| rel(std, *s) < 0.04)
                .map(|(_, m)| *m)
                .unwrap_or("the spread must be exp(log_std)");
            return Err(format!(
                "in dimension {j} (log_std {}), the samples have standard deviation {}, expected {}: {why}",
                ls[j],
                format_num(std),
                format_num(want_std)
            ));
        }
        let tol = 5.0 * want_std / (n as f64).sqrt();
        if (mean - mu_row[j] as f64).abs() > tol {
            return Err(format!("in dimension {j} the samples average {}, expected the mean {}: sample must be centred on mu", format_num(mean), mu_row[j]));
        }
    }
    // Reproducibility: the same seed must give the same actions.
    let mut rng2 = crate::nn::seeded_rng(seed);
    if let Ok(b) = report::call(|| dist.sample(&mut rng2)) {
        if !same(&a, &b) {
            notes = Some("sample does not draw from the rng it is given, so runs cannot be repeated with the same seed; use `standard_normal(shape, rng)`".to_string());
        }
    }
    Ok(notes)
}

// ---------------------------------------------------------------------------------------------
// The actor
// ---------------------------------------------------------------------------------------------

fn check_actor<A, FA>(
    actor: &FA,
    obs_dim: usize,
    act_dim: usize,
    hidden: &[usize],
    seed: u64,
) -> Result<(), String>
where
    A: Actor,
    FA: Fn(usize, usize, &[usize], Activation, &mut SeededRng) -> candle_core::Result<A>,
{
    let mut rng = crate::nn::seeded_rng(seed);
    let pi = report::call(|| actor(obs_dim, act_dim, hidden, Activation::Tanh, &mut rng))
        .map_err(|m| format!("MlpGaussianActor::new {m}"))?;
    let sizes = [&[obs_dim][..], hidden, &[act_dim]].concat();
    let net_numel: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
    let want = net_numel + act_dim;
    let ps = pi.params();
    if ps.numel() != want {
        let why = if ps.numel() == net_numel {
            "log_std is missing: register it in the actor's ParamSet with `params.add(\"log_std\", vec![-0.5; act_dim], &[act_dim])`, otherwise PPO never updates it".to_string()
        } else if ps.numel() == act_dim {
            "only log_std is registered: build the mean network with the actor's own ParamSet (`mlp(&mut params, ...)`), so PPO's optimizer can update it".to_string()
        } else if ps.numel() == 0 {
            "no parameter is registered: `params()` must return the ParamSet holding the mean network's weights and log_std".to_string()
        } else {
            format!("expected the mean network {sizes:?} ({net_numel} values) plus log_std ({act_dim} values)")
        };
        return Err(format!(
            "the actor has {} trainable values, expected {want}: {why}",
            ps.numel()
        ));
    }
    let batch = 6;
    let obs: Vec<f32> = (0..batch * obs_dim)
        .map(|i| ((i * 31 % 17) as f32 - 8.0) * 0.25)
        .collect();
    let obs = Tensor::from_vec(obs, (batch, obs_dim), &Device::Cpu).map_err(|e| e.to_string())?;
    let dist = report::call(|| pi.distribution(&obs)).map_err(|m| format!("distribution {m}"))?;
    let Some(DistParams::Gaussian { mu, log_std }) = dist.params() else {
        return Err("the distribution does not report its mean and log_std: keep the given `params()` method of DiagonalGaussian".into());
    };
    if mu.dims() != [batch, act_dim] {
        return Err(format!("for observations of shape [{batch}, {obs_dim}] the mean has shape {}, expected [{batch}, {act_dim}]: the mean network maps obs_dim inputs to act_dim outputs", shape_str(mu.dims())));
    }
    let ls = report::values(&log_std).map_err(|e| e.to_string())?;
    if !(log_std.dims() == [act_dim] || log_std.dims() == [batch, act_dim]) {
        return Err(format!("log_std has shape {}, expected [{act_dim}] (one per action dimension, the same for every state)", shape_str(log_std.dims())));
    }
    if ls.iter().any(|v| (v + 0.5).abs() > 1e-6) {
        return Err(format!("log_std starts at {}, expected -0.5 in every dimension (Spinning Up's initial value: a standard deviation of about 0.61)", report::short_list(&ls, 4)));
    }
    let mu_v = report::values(&mu).map_err(|e| e.to_string())?;
    if (1..batch).all(|i| (0..act_dim).all(|j| mu_v[i * act_dim + j] == mu_v[j])) {
        return Err("the mean is the same for every observation: it must be the output of the MLP applied to obs".into());
    }
    let mut rng = crate::nn::seeded_rng(seed + 1);
    let a = report::call(|| dist.sample(&mut rng)).map_err(|m| format!("sample {m}"))?;
    if a.dims() != [batch, act_dim] {
        return Err(format!(
            "the actor's sample has shape {}, expected [{batch}, {act_dim}]",
            shape_str(a.dims())
        ));
    }
    let logp = report::call(|| dist.log_prob(&a)).map_err(|m| format!("log_prob {m}"))?;
    if logp.dims() != [batch] {
        return Err(format!(
            "log_prob of the sampled actions has shape {}, expected [{batch}]",
            shape_str(logp.dims())
        ));
    }
    let grads = report::call(|| logp.sum_all()?.backward())
        .map_err(|m| format!("the backward pass through your log_prob {m}"))?;
    for (n, v) in ps.names().iter().zip(ps.vars()) {
        if grads.get(v.as_tensor()).is_none() {
            return Err(format!("parameter '{n}' gets no gradient from log_prob: the distribution must use the registered parameters themselves (e.g. `self.log_std.as_tensor()`), not copies"));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Grading
// ---------------------------------------------------------------------------------------------

/// Grade the learner's three pieces; `actor` is then trained by PPO unless `req.quick`.
pub fn grade<M, D, A, FM, FD, FA>(
    mlp: &FM,
    gaussian: &FD,
    actor: FA,
    req: &Request,
    r: &Reporter,
) -> Outcome
where
    M: Module,
    D: Distribution,
    A: Actor + 'static,
    FM: Fn(
        &mut ParamSet,
        &str,
        &[usize],
        Activation,
        Activation,
        &mut SeededRng,
    ) -> candle_core::Result<M>,
    FD: Fn(Tensor, Tensor) -> D,
    FA: Fn(usize, usize, &[usize], Activation, &mut SeededRng) -> candle_core::Result<A>
        + Send
        + Sync
        + 'static,
{
    r.section("Quick checks of the pieces");
    let mlp_cases: [(&[usize], Activation, Activation, &str); 3] = [
        (
            &[3, 16, 8, 2],
            Activation::Tanh,
            Activation::Identity,
            "mlp([3, 16, 8, 2], tanh, identity)",
        ),
        (
            &[4, 10, 3],
            Activation::Relu,
            Activation::Tanh,
            "mlp([4, 10, 3], relu, tanh)",
        ),
        (
            &[2, 5],
            Activation::Tanh,
            Activation::Identity,
            "mlp([2, 5]): one layer, no hidden",
        ),
    ];
    for (i, (sizes, h, o, name)) in mlp_cases.iter().enumerate() {
        if let Err(msg) = check_mlp_case(mlp, sizes, *h, *o, req.seed + i as u64) {
            r.fail(*name, msg.clone());
            return Outcome::fail(format!("{name}: {}", msg.lines().next().unwrap_or("")));
        }
        r.pass(*name, "");
    }
    match check_sample(gaussian, req.seed) {
        Ok(note) => {
            r.pass("DiagonalGaussian::sample: shape, mean and spread", "");
            if let Some(n) = note {
                r.info(format!("note: {n}"));
            }
        }
        Err(msg) => {
            r.fail("DiagonalGaussian::sample", msg.clone());
            return Outcome::fail(format!("sample: {msg}"));
        }
    }
    for (obs_dim, act_dim, hidden) in [(4usize, 2usize, vec![32usize, 32]), (3, 1, vec![8])] {
        let name = format!("MlpGaussianActor::new({obs_dim}, {act_dim}, {hidden:?}, tanh)");
        if let Err(msg) = check_actor(&actor, obs_dim, act_dim, &hidden, req.seed) {
            r.fail(&name, msg.clone());
            return Outcome::fail(format!("the actor: {msg}"));
        }
        r.pass(
            name,
            "parameters registered, log_std starts at -0.5, gradients flow",
        );
    }
    if req.quick {
        return Outcome::pass("the quick checks pass (the learning run was skipped)");
    }
    learn(actor, req, r)
}

/// Train PPO with the learner's actor and judge the last epochs.
fn learn<A, FA>(actor: FA, req: &Request, r: &Reporter) -> Outcome
where
    A: Actor + 'static,
    FA: Fn(usize, usize, &[usize], Activation, &mut SeededRng) -> candle_core::Result<A>
        + Send
        + Sync
        + 'static,
{
    let env_name = default_env(req);
    r.section(format!(
        "Training PPO with your actor: {EPOCHS} epochs x {STEPS_PER_EPOCH} steps on {env_name}"
    ));
    if let Some(note) = super::mujoco_fallback_note(req, "InvertedPendulum-v5", &env_name) {
        r.info(note);
    }
    r.info(format!(
        "passes when the mean AverageEpRet of the last 5 epochs is above {BAR}, or one of them reaches {MAX_RETURN} (the most an episode can score)"
    ));
    let make_env = {
        let name = env_name.clone();
        move || -> anyhow::Result<Box<dyn crate::env::Env>> { Ok(crate::env::make(&name)?) }
    };
    if let Err(e) = make_env() {
        return Outcome::fail(format!("cannot make the environment {env_name}: {e}"));
    }
    let cfg = PpoConfig {
        seed: req.seed,
        epochs: EPOCHS,
        steps_per_epoch: STEPS_PER_EPOCH,
        ..Default::default()
    };
    let build: Box<ActorFn> = Box::new(
        move |obs: &Space, act: &Space, kw: &AcKwargs, rng: &mut SeededRng| {
            let obs_dim = crate::nn::obs_dim(obs).map_err(candle_core::Error::msg)?;
            if act.is_discrete() {
                candle_core::bail!("exercise 1.2's Gaussian actor needs a continuous (Box) action space; pick an environment like InvertedPendulum-rs-v0");
            }
            let a = actor(
                obs_dim,
                act.flat_dim(),
                &kw.hidden_sizes,
                kw.activation,
                rng,
            )?;
            Ok(Box::new(a) as Box<dyn Actor>)
        },
    );
    let hooks = PpoHooks {
        on_policy: OnPolicyHooks {
            actor: Some(build.as_ref()),
            ..Default::default()
        },
        ..Default::default()
    };
    let run = "ppo with your actor".to_string();
    r.emit(Event::RunStart {
        run: run.clone(),
        env: env_name.clone(),
        epochs: EPOCHS,
        columns: COLUMNS.iter().map(|s| s.to_string()).collect(),
    });
    let (hook_r, hook_run) = (r.clone(), run.clone());
    let mut opts = RunOptions::quiet(None, "ex1_2");
    opts.hooks.push(Box::new(move |row| {
        hook_r.emit(Event::Epoch {
            run: hook_run.clone(),
            row: report::row_of(row),
        })
    }));
    let summary = match report::guard(|| ppo(&make_env, &cfg, opts, &Exec::single(), &hooks)) {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => {
            return Outcome::fail(format!(
                "PPO stopped with an error from your actor: {}",
                report::first_line(&format!("{e:#}"))
            ))
        }
        Err(msg) => return Outcome::fail(format!("PPO stopped: your code {msg}")),
    };
    judge(&summary.column("AverageEpRet"), r)
}

/// The pass rule on the per-epoch AverageEpRet.
pub fn judge(returns: &[f64], r: &Reporter) -> Outcome {
    let tail = &returns[returns.len().saturating_sub(5)..];
    if tail.is_empty() {
        return Outcome::fail("the run logged no epochs");
    }
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    let best = tail.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let reached_max = best >= MAX_RETURN - 1e-6;
    let ok = mean > BAR || reached_max;
    let detail = format!(
        "mean AverageEpRet of the last {} epochs {}, best {}",
        tail.len(),
        format_num(mean),
        format_num(best)
    );
    r.check("learning: last 5 epochs", ok, detail.clone());
    if ok {
        Outcome::pass(format!("PPO learns with your policy: {detail}."))
    } else {
        Outcome::fail(format!(
            "PPO did not learn well enough with your policy ({detail}; the bar is a mean above {BAR} or one epoch at {MAX_RETURN}). The quick checks pass, so compare the details with the lesson: initial log_std, the activations, and that sample uses exp(log_std)."
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{DiagGaussian, Linear, Mlp, MlpGaussianActor};
    use rand::RngCore;

    struct RefMlp(Mlp);
    impl Module for RefMlp {
        fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
            self.0.forward(x)
        }
    }
    fn ref_mlp(
        ps: &mut ParamSet,
        name: &str,
        sizes: &[usize],
        a: Activation,
        o: Activation,
        rng: &mut SeededRng,
    ) -> candle_core::Result<RefMlp> {
        Ok(RefMlp(Mlp::new(ps, name, sizes, a, o, rng)?))
    }
    fn ref_actor(
        o: usize,
        a: usize,
        h: &[usize],
        act: Activation,
        rng: &mut SeededRng,
    ) -> candle_core::Result<MlpGaussianActor> {
        MlpGaussianActor::new(o, a, h, act, rng)
    }

    #[test]
    fn the_reference_pieces_pass_the_quick_checks() {
        let (r, events) = Reporter::collecting();
        let out = grade(
            &ref_mlp,
            &DiagGaussian::new,
            ref_actor,
            &Request {
                quick: true,
                ..Default::default()
            },
            &r,
        );
        assert!(out.passed, "{out:?}\n{:?}", events.lock().unwrap());
    }

    #[test]
    fn an_mlp_without_hidden_activations_is_named() {
        struct Plain(Vec<Linear>);
        impl Module for Plain {
            fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
                let mut h = x.clone();
                for l in &self.0 {
                    h = l.forward(&h)?;
                }
                Ok(h)
            }
        }
        let plain = |ps: &mut ParamSet,
                     name: &str,
                     sizes: &[usize],
                     _a: Activation,
                     _o: Activation,
                     rng: &mut SeededRng|
         -> candle_core::Result<Plain> {
            sizes
                .windows(2)
                .enumerate()
                .map(|(j, w)| Linear::new(ps, &format!("{name}.{j}"), w[0], w[1], rng))
                .collect::<candle_core::Result<Vec<_>>>()
                .map(Plain)
        };
        let err = check_mlp_case(
            &plain,
            &[3, 16, 8, 2],
            Activation::Tanh,
            Activation::Identity,
            0,
        )
        .unwrap_err();
        assert!(
            err.contains("no activation is applied between the layers"),
            "{err}"
        );
    }

    #[test]
    fn a_sample_scaled_by_log_std_is_named() {
        struct Bad(DiagGaussian);
        impl Distribution for Bad {
            fn sample(&self, rng: &mut dyn RngCore) -> candle_core::Result<Tensor> {
                let z = crate::nn::distributions::standard_normal(self.0.mu.dims(), rng)?;
                self.0
                    .mu
                    .broadcast_add(&z.broadcast_mul(&self.0.log_std.abs()?)?)
            }
            fn log_prob(&self, a: &Tensor) -> candle_core::Result<Tensor> {
                self.0.log_prob(a)
            }
            fn entropy(&self) -> candle_core::Result<Tensor> {
                self.0.entropy()
            }
            fn mode(&self) -> candle_core::Result<Tensor> {
                self.0.mode()
            }
        }
        let err = check_sample(&|m, l| Bad(DiagGaussian::new(m, l)), 0).unwrap_err();
        assert!(err.contains("scaled by log_std itself"), "{err}");
    }

    #[test]
    fn judge_follows_spinning_ups_rule() {
        let r = Reporter::silent();
        assert!(judge(&[0.0, 0.0, 600.0, 600.0, 600.0, 600.0, 600.0], &r).passed);
        assert!(judge(&[100.0, 100.0, 1000.0, 100.0, 100.0], &r).passed);
        assert!(!judge(&[400.0; 20], &r).passed);
        assert!(!judge(&[], &r).passed);
    }
}
