//! The "new experiment" form: fields with defaults, turned into the words `spinup-tutor run`
//! takes.
//!
//! The form never checks values itself. [`Form::words`] builds the command line (only values
//! that differ from the defaults, so the learner sees the shortest equivalent command) and
//! [`Form::plan`] hands it to [`crate::run::parse_run_args`] and [`crate::run::plan`], which
//! validate exactly as the command line does and give the runs with their output directories.
//!
//! The command line stops at the first thing wrong. So that the learner sees every problem at
//! once, a form that does not plan is checked again one changed field at a time (each on top
//! of the defaults); each field that fails alone is a [`Problem`] of its own.

use std::path::Path;

use serde_json::Value as Json;

use crate::lessons::split_args;
use crate::nn::Activation;
use crate::run::{self, PlannedRun};

/// How a field is edited.
#[derive(Debug, Clone, PartialEq)]
pub enum Kind {
    /// Typed text (numbers, lists like `[64,64]`, several values separated by spaces).
    Text,
    /// One of a list, chosen with ← →; `free` also allows typing another value.
    Choice { options: Vec<String>, free: bool },
    /// Yes or no.
    Toggle,
}

/// One row of the form.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The flag without `--` (`env`, `epochs`, `hid`, `pi_lr`, ...); `algo` is the algorithm.
    pub key: String,
    pub label: String,
    pub value: String,
    pub default: String,
    pub kind: Kind,
    pub help: String,
}

impl Field {
    fn new(key: &str, label: &str, default: String, kind: Kind, help: &str) -> Field {
        Field {
            key: key.to_string(),
            label: label.to_string(),
            value: default.clone(),
            default,
            kind,
            help: help.to_string(),
        }
    }

    pub fn is_default(&self) -> bool {
        self.value.trim() == self.default.trim()
    }

    /// Move a choice or toggle by one option.
    pub fn cycle(&mut self, forward: bool) {
        match &self.kind {
            Kind::Choice { options, .. } if !options.is_empty() => {
                let n = options.len();
                let i = options.iter().position(|o| *o == self.value);
                let next = match (i, forward) {
                    (Some(i), true) => (i + 1) % n,
                    (Some(i), false) => (i + n - 1) % n,
                    (None, _) => 0,
                };
                self.value = options[next].clone();
            }
            Kind::Toggle => {
                self.value = if self.value == "yes" { "no" } else { "yes" }.to_string();
            }
            _ => {}
        }
    }

    /// Whether Enter edits the value as text.
    pub fn is_text(&self) -> bool {
        matches!(self.kind, Kind::Text | Kind::Choice { free: true, .. })
    }
}

/// A JSON default as the learner would type it: `0.99`, `[64,64]`, `tanh`.
pub fn show_value(v: &Json) -> String {
    match v {
        Json::String(s) => s.clone(),
        Json::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            // f32 hyperparameters arrive as f64 (0.99 becomes 0.9900000095367432).
            let short = x as f32;
            if f64::from(short) == x {
                format!("{short}")
            } else {
                format!("{x}")
            }
        }
        other => other.to_string(),
    }
}

/// Environments suited to an algorithm's action space, first the best default.
pub fn default_env(algo: &str) -> &'static str {
    crate::algos::registry::get(algo).map_or("CartPole-v1", |a| a.default_env)
}

/// Keys the form shows in its first part, not among "hyperparameters".
const COMMON: &[&str] = &[
    "seed",
    "epochs",
    "steps_per_epoch",
    "batch_size",
    "ac_kwargs:hidden_sizes",
    "ac_kwargs:activation",
];

/// Something wrong with the form, in the command line's words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The field it is about (its key), or `None` for the form as a whole.
    pub key: Option<String>,
    pub message: String,
}

impl Problem {
    fn of_field(f: &Field, message: String) -> Problem {
        Problem {
            key: Some(f.key.clone()),
            message,
        }
    }
}

/// The problem about field `key`, if there is one.
pub fn problem_for<'a>(problems: &'a [Problem], key: &str) -> Option<&'a Problem> {
    problems.iter().find(|p| p.key.as_deref() == Some(key))
}

/// The form.
#[derive(Debug, Clone)]
pub struct Form {
    pub fields: Vec<Field>,
    /// The focused row; `fields.len()` is the Start button.
    pub focus: usize,
    /// While a field is typed into: its value before editing (Esc puts it back).
    pub editing: Option<String>,
    /// First row in view.
    pub scroll: usize,
    /// The outcome of the last validation.
    pub error: Option<String>,
}

impl Form {
    /// A form for `algo` with its defaults; `envs` are the environment ids offered.
    pub fn new(algo: &str, envs: &[String]) -> Form {
        let mut form = Form {
            fields: Vec::new(),
            focus: 0,
            editing: None,
            scroll: 0,
            error: None,
        };
        form.rebuild(algo, envs, None);
        form
    }

    /// The algorithm chosen.
    pub fn algo(&self) -> String {
        self.get("algo").unwrap_or("ppo").to_string()
    }

    pub fn get(&self, key: &str) -> Option<&str> {
        self.fields
            .iter()
            .find(|f| f.key == key)
            .map(|f| f.value.as_str())
    }

    /// Set a field's value (tests and presets); false if there is no such field.
    pub fn set(&mut self, key: &str, value: &str) -> bool {
        match self.fields.iter_mut().find(|f| f.key == key) {
            Some(f) => {
                f.value = value.to_string();
                true
            }
            None => false,
        }
    }

    /// Make the fields for `algo`, keeping the values of `old` where the field still exists.
    fn rebuild(&mut self, algo: &str, envs: &[String], old: Option<&[Field]>) {
        let defaults = run::default_config(algo).unwrap_or(Json::Null);
        let flat = run::flatten(&defaults);
        let default_of = |key: &str| {
            flat.iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| show_value(v))
        };
        let mut fields = vec![
            Field::new(
                "algo",
                "Algorithm",
                algo.to_string(),
                Kind::Choice {
                    options: run::ALGOS.iter().map(|s| s.to_string()).collect(),
                    free: false,
                },
                "the reference algorithm to run (← → to change)",
            ),
            Field::new(
                "env",
                "Environment",
                default_env(algo).to_string(),
                Kind::Choice {
                    options: envs.to_vec(),
                    free: true,
                },
                "environment id: ← → for the list, Enter to type another (Gymnasium ids too)",
            ),
            Field::new(
                "exp_name",
                "Experiment name",
                format!("cmd_{algo}"),
                Kind::Text,
                "names the folder data/NAME/NAME_sSEED the run is written to",
            ),
        ];
        // The first line of each config field's doc comment.
        let help = |key: &str| crate::algos::registry::get(algo).map_or("", |a| a.help(key));
        let mut common = |key: &str, flag: &str, label: &str| {
            if let Some(d) = default_of(key) {
                let kind = if key == "ac_kwargs:activation" {
                    Kind::Choice {
                        options: Activation::NAMES.iter().map(|s| s.to_string()).collect(),
                        free: false,
                    }
                } else {
                    Kind::Text
                };
                fields.push(Field::new(flag, label, d, kind, help(key)));
            }
        };
        common("epochs", "epochs", "Epochs");
        common("steps_per_epoch", "steps_per_epoch", "Steps per epoch");
        // The simplest policy gradients call their steps per epoch `batch_size`; elsewhere it is
        // the minibatch of an update.
        let batch_label = if matches!(algo, "simple_pg" | "rtg_pg") {
            "Steps per epoch"
        } else {
            "Batch size"
        };
        common("batch_size", "batch_size", batch_label);
        common("seed", "seed", "Seeds");
        common("ac_kwargs:hidden_sizes", "hid", "Hidden sizes");
        common("ac_kwargs:activation", "act", "Activation");
        for (key, v) in &flat {
            if COMMON.contains(&key.as_str()) {
                continue;
            }
            fields.push(Field::new(key, key, show_value(v), Kind::Text, help(key)));
        }
        fields.push(Field::new(
            "parallel",
            "Runs at once",
            "1".to_string(),
            Kind::Text,
            "how many of the runs (seeds) train at the same time (--parallel)",
        ));
        fields.push(Field::new(
            "datestamp",
            "Date in folder names",
            "no".to_string(),
            Kind::Toggle,
            "put the date and time in the run folders, so a new run never replaces an old one",
        ));
        if let Some(old) = old {
            for f in &mut fields {
                if matches!(f.key.as_str(), "algo" | "exp_name" | "env") {
                    continue;
                }
                if let Some(o) = old.iter().find(|o| o.key == f.key && !o.is_default()) {
                    f.value = o.value.clone();
                }
            }
            // Keep the environment unless it does not suit the new algorithm (native ones
            // are quick to make and ask; Gymnasium ones are checked on launch).
            if let Some(env) = old.iter().find(|o| o.key == "env") {
                // Both spaces: CartPole's Discrete actions suit value iteration, its Box
                // observations do not.
                let suits = !crate::env::native::is_native(&env.value)
                    || crate::env::make(&env.value).is_ok_and(|e| {
                        crate::algos::registry::get(algo).is_none_or(|a| {
                            a.action_space_ok(e.action_space()).is_ok()
                                && a.observations_ok(e.as_ref()).is_ok()
                        })
                    });
                if suits {
                    if let Some(f) = fields.iter_mut().find(|f| f.key == "env") {
                        f.value = env.value.clone();
                    }
                }
            }
        }
        self.fields = fields;
        self.focus = self.focus.min(self.fields.len());
        self.error = None;
    }

    /// Switch to another algorithm (keeping what still applies).
    pub fn set_algo(&mut self, algo: &str, envs: &[String]) {
        let old = std::mem::take(&mut self.fields);
        self.rebuild(algo, envs, Some(&old));
    }

    /// Offer other environment ids (when the Gymnasium status becomes known).
    pub fn set_envs(&mut self, envs: &[String]) {
        if let Some(f) = self.fields.iter_mut().find(|f| f.key == "env") {
            if let Kind::Choice { options, .. } = &mut f.kind {
                *options = envs.to_vec();
            }
        }
    }

    /// The words after `spinup-tutor run`: the algorithm, `--env`, then every flag whose value
    /// differs from its default. `data_dir` is added unless it is `data`. `Err` lists every
    /// field whose value cannot be written as words (empty, or an unclosed quote).
    pub fn words(&self, data_dir: &Path) -> Result<Vec<String>, Vec<Problem>> {
        let mut words = vec![self.algo(), "--env".to_string()];
        words.push(self.get("env").unwrap_or("").trim().to_string());
        let mut problems = Vec::new();
        for f in self.changed_flags() {
            match flag_words(f) {
                Ok(w) => words.extend(w),
                Err(message) => problems.push(Problem::of_field(f, message)),
            }
        }
        if !problems.is_empty() {
            return Err(problems);
        }
        words.extend(data_dir_words(data_dir));
        Ok(words)
    }

    /// The fields after the algorithm and environment whose values differ from the defaults.
    fn changed_flags(&self) -> impl Iterator<Item = &Field> {
        self.fields
            .iter()
            .filter(|f| !matches!(f.key.as_str(), "algo" | "env") && !f.is_default())
    }

    /// The equivalent shell command, or the problems that stop it being written.
    pub fn command_line(&self, data_dir: &Path) -> Result<String, Vec<Problem>> {
        let words = self.words(data_dir)?;
        Ok(format!("spinup-tutor run {}", quote_words(&words)))
    }

    /// Validate as `spinup-tutor run` does and give the runs; also the `parallel` setting.
    /// `Err` lists every problem found (see the module documentation).
    pub fn plan(&self, data_dir: &Path) -> Result<(Vec<PlannedRun>, usize), Vec<Problem>> {
        // A field that gives no flag (an empty one) must not hide the other fields' problems.
        let words = self.words(data_dir).map_err(|unwritable| {
            let all = self.problems_one_by_one(data_dir);
            if all.is_empty() {
                unwritable
            } else {
                all
            }
        })?;
        plan_words(&words).map_err(|whole| {
            let mut problems = self.problems_one_by_one(data_dir);
            if problems.is_empty() {
                problems.push(Problem {
                    key: None,
                    message: whole,
                });
            }
            problems
        })
    }

    /// The problems of every field but the environment (a Gymnasium id is checked on launch):
    /// the fields written as words and each changed field planned alone on the algorithm's
    /// default environment.
    pub fn plan_without_env(&self, data_dir: &Path) -> Result<(), Vec<Problem>> {
        self.words(data_dir).map_err(|unwritable| {
            let all = self.problems_one_by_one(data_dir);
            if all.is_empty() {
                unwritable
            } else {
                all
            }
        })?;
        let problems = self.problems_one_by_one(data_dir);
        if problems.is_empty() {
            Ok(())
        } else {
            Err(problems)
        }
    }

    /// Plan each changed field alone on top of the defaults (its own algorithm and data
    /// directory); the fields that fail so are the problems. A message that several fields
    /// give alike is not about any one of them (the data directory, say): it is listed once,
    /// for the whole form. A Gymnasium environment is left to the launch (making one starts
    /// Python).
    fn problems_one_by_one(&self, data_dir: &Path) -> Vec<Problem> {
        let algo = self.algo();
        let env = self.get("env").unwrap_or("").trim().to_string();
        let mut found: Vec<(&Field, String)> = Vec::new();
        for f in &self.fields {
            let is_env = f.key == "env";
            if f.key == "algo" || f.is_default() {
                continue;
            }
            if is_env && !crate::env::native::is_native(&env) {
                continue;
            }
            let check_env = if is_env {
                env.clone()
            } else {
                default_env(&algo).to_string()
            };
            let mut words = vec![algo.clone(), "--env".to_string(), check_env];
            if !is_env {
                match flag_words(f) {
                    Ok(w) => words.extend(w),
                    Err(message) => {
                        found.push((f, message));
                        continue;
                    }
                }
            }
            words.extend(data_dir_words(data_dir));
            if let Err(message) = plan_words(&words) {
                found.push((f, message));
            }
        }
        let mut problems: Vec<Problem> = Vec::new();
        for (f, message) in &found {
            let shared = found.iter().filter(|(_, m)| m == message).count() > 1;
            let problem = if shared {
                Problem {
                    key: None,
                    message: message.clone(),
                }
            } else {
                Problem::of_field(f, message.clone())
            };
            if !problems.contains(&problem) {
                problems.push(problem);
            }
        }
        problems
    }
}

/// `--key value...` for a changed field (`--dt` for the date toggle), or what is wrong.
fn flag_words(f: &Field) -> Result<Vec<String>, String> {
    if f.kind == Kind::Toggle {
        return Ok(if f.value == "yes" {
            vec!["--dt".to_string()]
        } else {
            Vec::new()
        });
    }
    let values = split_args(&f.value)?;
    if values.is_empty() {
        return Err(format!(
            "empty; type a value (the default is {}, Delete puts it back)",
            f.default
        ));
    }
    let mut words = vec![format!("--{}", f.key)];
    words.extend(values);
    Ok(words)
}

/// `--data_dir DIR`, unless it is the default `data`.
fn data_dir_words(data_dir: &Path) -> Vec<String> {
    if crate::paths::is_default_data_dir(data_dir) {
        Vec::new()
    } else {
        vec!["--data_dir".to_string(), data_dir.display().to_string()]
    }
}

/// Parse and plan the words as `spinup-tutor run` would.
fn plan_words(words: &[String]) -> Result<(Vec<PlannedRun>, usize), String> {
    let cmd = run::parse_run_args(words).map_err(|e| e.to_string())?;
    let runs = run::plan(&cmd).map_err(|e| e.to_string())?;
    Ok((runs, cmd.parallel))
}

pub use crate::text::quote_words;

#[cfg(test)]
mod tests {
    use super::*;

    fn envs() -> Vec<String> {
        crate::env::native::NATIVE_IDS
            .iter()
            .map(|s| s.to_string())
            .collect()
    }

    #[test]
    fn an_empty_field_does_not_hide_the_other_problems() {
        let mut form = Form::new("sac", &envs());
        let set = |form: &mut Form, key: &str, v: &str| {
            let f = form.fields.iter_mut().find(|f| f.key == key).unwrap();
            f.value = v.to_string();
        };
        set(&mut form, "epochs", "0");
        set(&mut form, "batch_size", "");
        let problems = form.plan(Path::new("data")).expect_err("two problems");
        let keys: Vec<_> = problems.iter().filter_map(|p| p.key.clone()).collect();
        assert!(keys.iter().any(|k| k == "epochs"), "{problems:?}");
        assert!(keys.iter().any(|k| k == "batch_size"), "{problems:?}");
    }

    #[test]
    fn no_two_fields_share_a_label() {
        for algo in run::ALGOS {
            let form = Form::new(algo, &envs());
            let mut labels: Vec<&str> = form.fields.iter().map(|f| f.label.as_str()).collect();
            let n = labels.len();
            labels.sort_unstable();
            labels.dedup();
            assert_eq!(labels.len(), n, "{algo}: {labels:?}");
        }
    }

    #[test]
    fn defaults_give_the_shortest_command() {
        let form = Form::new("ppo", &envs());
        assert_eq!(
            form.words(Path::new("data")),
            Ok(vec!["ppo".into(), "--env".into(), "CartPole-v1".into()])
        );
        assert_eq!(form.get("hid"), Some("[64,64]"));
        assert_eq!(form.get("gamma"), Some("0.99"));
        assert_eq!(form.get("act"), Some("tanh"));
    }

    #[test]
    fn changed_values_and_several_seeds_plan_one_run_each() {
        let mut form = Form::new("ppo", &envs());
        form.set("epochs", "2");
        form.set("steps_per_epoch", "500");
        form.set("seed", "0 10");
        form.set("hid", "[32]");
        let words = form.words(Path::new("/tmp/d")).unwrap();
        assert_eq!(
            quote_words(&words),
            "ppo --env CartPole-v1 --epochs 2 --steps_per_epoch 500 --seed 0 10 --hid \"[32]\" --data_dir /tmp/d"
        );
        let (runs, parallel) = form
            .plan(Path::new("/tmp/d"))
            .unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(parallel, 1);
        assert_eq!(runs.len(), 2);
        assert_eq!(
            runs[1].output_dir,
            Path::new("/tmp/d/cmd_ppo/cmd_ppo_s10").to_path_buf()
        );
        assert_eq!(runs[0].config["epochs"], serde_json::json!(2));
    }

    fn messages(problems: &[Problem]) -> String {
        problems
            .iter()
            .map(|p| format!("{:?}: {}", p.key, p.message))
            .collect::<Vec<_>>()
            .join("\n")
    }

    #[test]
    fn bad_values_are_reported_like_the_command_line() {
        let mut form = Form::new("ppo", &envs());
        form.set("epochs", "ten");
        let err = messages(&form.plan(Path::new("data")).unwrap_err());
        assert!(err.contains("--epochs ten: not a valid value"), "{err}");
        form.set("epochs", "0");
        let err = messages(&form.plan(Path::new("data")).unwrap_err());
        assert!(
            err.contains("--epochs 0: not a valid value (a whole number >= 1 expected)"),
            "{err}"
        );
        // A negative number is worded the same way: one form for every range error.
        form.set("epochs", "-1");
        let err = messages(&form.plan(Path::new("data")).unwrap_err());
        assert!(
            err.contains("--epochs -1: not a valid value (a whole number >= 1 expected)"),
            "{err}"
        );
        form.set("epochs", "");
        let err = messages(&form.plan(Path::new("data")).unwrap_err());
        assert!(err.contains("empty"), "{err}");
    }

    #[test]
    fn every_problem_is_listed_and_the_command_still_shows() {
        let mut form = Form::new("ppo", &envs());
        form.set("seed", "");
        form.set("hid", "");
        // Two empty fields: the command cannot be written, and both are named.
        let problems = form.command_line(Path::new("data")).unwrap_err();
        let keys: Vec<Option<&str>> = problems.iter().map(|p| p.key.as_deref()).collect();
        assert_eq!(
            keys,
            vec![Some("seed"), Some("hid")],
            "{}",
            messages(&problems)
        );
        assert!(problems[0].message.contains("the default is 0"));
        // Values the command line refuses: the command is written, every bad field named.
        form.set("seed", "0");
        form.set("hid", "[64,64]");
        form.set("epochs", "0");
        form.set("gamma", "1.5");
        form.set("steps_per_epoch", "many");
        let command = form.command_line(Path::new("data"));
        assert_eq!(
            command.as_deref(),
            Ok("spinup-tutor run ppo --env CartPole-v1 --epochs 0 --steps_per_epoch many --gamma 1.5")
        );
        let problems = form.plan(Path::new("data")).unwrap_err();
        let text = messages(&problems);
        assert_eq!(problems.len(), 3, "{text}");
        for key in ["epochs", "gamma", "steps_per_epoch"] {
            assert!(problem_for(&problems, key).is_some(), "{key}: {text}");
        }
        assert!(text.contains("--steps_per_epoch many"), "{text}");
    }

    #[test]
    fn a_problem_shared_by_every_field_is_the_forms() {
        let mut form = Form::new("ppo", &envs());
        form.set("epochs", "2");
        form.set("gamma", "0.9");
        // A data directory under a file: every field alone fails the same way.
        let problems = form.plan(Path::new("/dev/null/sub")).unwrap_err();
        assert_eq!(problems.len(), 1, "{}", messages(&problems));
        assert_eq!(problems[0].key, None);
    }

    #[test]
    fn switching_algorithm_keeps_what_applies() {
        let mut form = Form::new("ppo", &envs());
        form.set("epochs", "3");
        form.set_algo("vpg", &envs());
        assert_eq!(form.get("epochs"), Some("3"));
        assert_eq!(form.get("exp_name"), Some("cmd_vpg"));
        assert_eq!(form.get("clip_ratio"), None);
        form.set_algo("simple_pg", &envs());
        assert_eq!(form.get("batch_size"), Some("5000"));
        // Pendulum has continuous actions: simple_pg goes back to its default environment.
        form.set("env", "Pendulum-v1");
        form.set_algo("simple_pg", &envs());
        assert_eq!(form.get("env"), Some("CartPole-v1"));
        form.set("env", "Acrobot-v1");
        form.set_algo("ppo", &envs());
        assert_eq!(form.get("env"), Some("Acrobot-v1"));
    }
}
