//! `ExperimentGrid`: every combination of a set of hyperparameter values, with Spinning Up's
//! naming rules, usable from a learner's own Rust program.
//!
//! ```
//! use spinup::run::grid::{ExperimentGrid, Value};
//! let mut eg = ExperimentGrid::new("ppo-pyt-bench");
//! eg.add("env_name", vec![Value::from("CartPole-v1")], Some(""), true);
//! eg.add("seed", vec![Value::Int(0), Value::Int(10)], None, false);
//! eg.add("ac_kwargs:hidden_sizes", vec![Value::from(vec![32]), Value::from(vec![64, 64])], Some("hid"), false);
//! assert_eq!(eg.variants().len(), 4);
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use serde_json::Map;

/// A hyperparameter value as written on the command line.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    List(Vec<Value>),
}

impl From<&str> for Value {
    fn from(s: &str) -> Value {
        Value::Str(s.to_string())
    }
}

impl From<Vec<i64>> for Value {
    fn from(v: Vec<i64>) -> Value {
        Value::List(v.into_iter().map(Value::Int).collect())
    }
}

impl Value {
    /// Parse a command-line token: booleans, integers, floats, lists in [..] or (..), else a string.
    pub fn parse(token: &str) -> Value {
        let t = token.trim();
        match t {
            "True" | "true" => return Value::Bool(true),
            "False" | "false" => return Value::Bool(false),
            _ => {}
        }
        if let Ok(i) = t.parse::<i64>() {
            return Value::Int(i);
        }
        if let Ok(f) = t.parse::<f64>() {
            return Value::Float(f);
        }
        let bracketed =
            (t.starts_with('[') && t.ends_with(']')) || (t.starts_with('(') && t.ends_with(')'));
        if bracketed && t.len() >= 2 {
            let inner = &t[1..t.len() - 1];
            if inner.trim().is_empty() {
                return Value::List(vec![]);
            }
            return Value::List(
                inner
                    .split(',')
                    .filter(|p| !p.trim().is_empty())
                    .map(Value::parse)
                    .collect(),
            );
        }
        Value::Str(t.trim_matches(|c| c == '"' || c == '\'').to_string())
    }

    pub fn to_json(&self) -> serde_json::Value {
        match self {
            Value::Bool(b) => (*b).into(),
            Value::Int(i) => (*i).into(),
            Value::Float(f) => serde_json::Number::from_f64(*f)
                .map(serde_json::Value::Number)
                .unwrap_or(serde_json::Value::Null),
            // Python's None (Spinning Up's command line evaluates it) or JSON's null: an
            // optional hyperparameter switched off, e.g. `--q_lr_end null`.
            Value::Str(s) if s == "None" || s == "null" => serde_json::Value::Null,
            Value::Str(s) => s.clone().into(),
            Value::List(v) => serde_json::Value::Array(v.iter().map(Value::to_json).collect()),
        }
    }

    /// Spinning Up's `valid_str`: lists joined by '-', lower case, other characters turned into '-'.
    pub fn valid_str(&self) -> String {
        match self {
            Value::List(v) => v.iter().map(Value::valid_str).collect::<Vec<_>>().join("-"),
            other => valid_str(&other.to_string()),
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Bool(true) => write!(f, "True"),
            Value::Bool(false) => write!(f, "False"),
            Value::Int(i) => write!(f, "{i}"),
            Value::Float(x) => write!(f, "{x:?}"),
            Value::Str(s) => write!(f, "{s}"),
            Value::List(v) => write!(
                f,
                "[{}]",
                v.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }
    }
}

/// Lower-case, keeping letters, digits, '-' and '_', every other character replaced by '-'.
pub fn valid_str(s: &str) -> String {
    s.to_lowercase()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// The first three letters and digits of each ':'-separated part, joined by '-'
/// (`ac_kwargs:activation` -> `ac-act`).
pub fn default_shorthand(key: &str) -> String {
    key.split(':')
        .map(|part| {
            part.chars()
                .take(3)
                .filter(|c| c.is_ascii_alphanumeric())
                .collect::<String>()
        })
        .collect::<Vec<_>>()
        .join("-")
}

#[derive(Clone, Debug)]
struct Param {
    key: String,
    values: Vec<Value>,
    shorthand: String,
    in_name: bool,
}

/// One experiment of the grid: a value for every key, in the order the keys were added.
pub type Variant = Vec<(String, Value)>;

#[derive(Clone, Debug)]
pub struct ExperimentGrid {
    pub name: String,
    params: Vec<Param>,
}

impl ExperimentGrid {
    pub fn new(name: &str) -> ExperimentGrid {
        ExperimentGrid {
            name: name.to_string(),
            params: Vec::new(),
        }
    }

    /// Add a hyperparameter with its values. `shorthand` names it in directory names (default:
    /// [`default_shorthand`]); `in_name` puts it in the name even with a single value.
    pub fn add(&mut self, key: &str, values: Vec<Value>, shorthand: Option<&str>, in_name: bool) {
        let shorthand = shorthand
            .map(str::to_string)
            .unwrap_or_else(|| default_shorthand(key));
        self.params.push(Param {
            key: key.to_string(),
            values,
            shorthand,
            in_name,
        });
    }

    pub fn keys(&self) -> Vec<&str> {
        self.params.iter().map(|p| p.key.as_str()).collect()
    }

    /// Every combination of values (the first key varies slowest).
    pub fn variants(&self) -> Vec<Variant> {
        let mut out: Vec<Variant> = vec![vec![]];
        for p in &self.params {
            let mut next = Vec::with_capacity(out.len() * p.values.len());
            for v in &out {
                for val in &p.values {
                    let mut w = v.clone();
                    w.push((p.key.clone(), val.clone()));
                    next.push(w);
                }
            }
            out = next;
        }
        if self.params.iter().any(|p| p.values.is_empty()) {
            return vec![];
        }
        out
    }

    /// The experiment name of a variant: the grid's name, then `_<shorthand><value>` for every
    /// parameter with several values (or `in_name`), except the seed, so that runs differing only
    /// in seed share a name. Booleans appear as `_<shorthand>` when true and not at all when false.
    pub fn variant_name(&self, variant: &Variant) -> String {
        let mut name = self.name.clone();
        for p in &self.params {
            if (p.values.len() > 1 || p.in_name) && p.key != "seed" {
                let Some((_, val)) = variant.iter().find(|(k, _)| *k == p.key) else {
                    continue;
                };
                let param_name = valid_str(&p.shorthand);
                let all_bools = p.values.iter().all(|v| matches!(v, Value::Bool(_)));
                if all_bools {
                    if *val == Value::Bool(true) {
                        name.push('_');
                        name.push_str(&param_name);
                    }
                } else {
                    name.push('_');
                    name.push_str(&param_name);
                    name.push_str(&val.valid_str());
                }
            }
        }
        name.trim_start_matches('_').to_string()
    }

    /// Run `thunk(exp_name, variant)` for every variant in series.
    pub fn run<F: FnMut(&str, &Variant) -> anyhow::Result<()>>(
        &self,
        mut thunk: F,
    ) -> anyhow::Result<()> {
        for v in self.variants() {
            thunk(&self.variant_name(&v), &v)?;
        }
        Ok(())
    }
}

/// A variant as nested JSON: `ac_kwargs:hidden_sizes` becomes `{"ac_kwargs": {"hidden_sizes": ..}}`.
pub fn variant_to_json(variant: &Variant) -> serde_json::Value {
    let mut root = Map::new();
    for (key, val) in variant {
        let parts: Vec<&str> = key.split(':').collect();
        let mut node = &mut root;
        for part in &parts[..parts.len() - 1] {
            let entry = node
                .entry(part.to_string())
                .or_insert_with(|| serde_json::Value::Object(Map::new()));
            if !entry.is_object() {
                *entry = serde_json::Value::Object(Map::new());
            }
            let serde_json::Value::Object(m) = entry else {
                unreachable!("made an object just above")
            };
            node = m;
        }
        node.insert(parts[parts.len() - 1].to_string(), val.to_json());
    }
    serde_json::Value::Object(root)
}

/// Spinning Up's output directory for one run:
/// `data_dir/[YYYY-MM-DD_]exp_name/[YYYY-MM-DD_HH-MM-SS-]exp_name_s<seed>`.
pub fn output_dir(
    data_dir: &Path,
    exp_name: &str,
    seed: Option<i64>,
    datestamp: bool,
    now: chrono::NaiveDateTime,
) -> PathBuf {
    let ymd = if datestamp {
        now.format("%Y-%m-%d_").to_string()
    } else {
        String::new()
    };
    let mut path = data_dir.join(format!("{ymd}{exp_name}"));
    if let Some(seed) = seed {
        let sub = if datestamp {
            format!("{}-{exp_name}_s{seed}", now.format("%Y-%m-%d_%H-%M-%S"))
        } else {
            format!("{exp_name}_s{seed}")
        };
        path = path.join(sub);
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suffixes_of_the_spinning_up_example() {
        // --hid[h] [300] [128,128] --act tanh relu
        let mut eg = ExperimentGrid::new("");
        eg.add(
            "ac_kwargs:hidden_sizes",
            vec![Value::parse("[300]"), Value::parse("[128,128]")],
            Some("h"),
            false,
        );
        eg.add(
            "ac_kwargs:activation",
            vec![Value::parse("tanh"), Value::parse("relu")],
            None,
            false,
        );
        let mut names: Vec<String> = eg
            .variants()
            .iter()
            .map(|v| format!("_{}", eg.variant_name(v)))
            .collect();
        names.sort();
        assert_eq!(
            names,
            vec![
                "_h128-128_ac-actrelu",
                "_h128-128_ac-acttanh",
                "_h300_ac-actrelu",
                "_h300_ac-acttanh"
            ]
        );
    }

    #[test]
    fn none_and_null_switch_an_optional_hyperparameter_off() {
        for t in ["None", "null"] {
            assert_eq!(Value::parse(t).to_json(), serde_json::Value::Null, "{t}");
        }
        assert_eq!(Value::parse("none").to_json(), serde_json::json!("none"));
        let json = variant_to_json(&vec![("q_lr_end".into(), Value::parse("null"))]);
        assert_eq!(json, serde_json::json!({"q_lr_end": null}));
    }

    #[test]
    fn seed_never_names_and_floats_use_dashes() {
        let mut eg = ExperimentGrid::new("cmd_ppo");
        eg.add(
            "seed",
            vec![Value::Int(0), Value::Int(10), Value::Int(20)],
            None,
            false,
        );
        eg.add(
            "pi_lr",
            vec![Value::parse("0.1"), Value::parse("0.01")],
            None,
            false,
        );
        eg.add("gamma", vec![Value::parse("0.99")], None, false);
        let vs = eg.variants();
        assert_eq!(vs.len(), 6);
        // Only letters and digits of the first three characters: "pi_" shears to "pi".
        assert_eq!(eg.variant_name(&vs[0]), "cmd_ppo_pi0-1");
        assert_eq!(default_shorthand("pi_lr"), "pi");
    }

    #[test]
    fn bools_and_in_name() {
        let mut eg = ExperimentGrid::new("x");
        eg.add(
            "flag",
            vec![Value::Bool(true), Value::Bool(false)],
            Some("f"),
            false,
        );
        eg.add("env_name", vec![Value::from("CartPole-v1")], Some(""), true);
        let names: Vec<String> = eg.variants().iter().map(|v| eg.variant_name(v)).collect();
        assert_eq!(names, vec!["x_f_cartpole-v1", "x_cartpole-v1"]);
    }

    #[test]
    fn nested_keys_become_nested_json() {
        let v: Variant = vec![
            ("ac_kwargs:hidden_sizes".into(), Value::parse("[64,64]")),
            ("gamma".into(), Value::Float(0.9)),
        ];
        let j = variant_to_json(&v);
        assert_eq!(j["ac_kwargs"]["hidden_sizes"], serde_json::json!([64, 64]));
        assert_eq!(j["gamma"], 0.9);
    }

    #[test]
    fn output_dir_naming() {
        let now = chrono::NaiveDate::from_ymd_opt(2026, 12, 13)
            .unwrap()
            .and_hms_opt(9, 5, 7)
            .unwrap();
        let d = output_dir(Path::new("data"), "cmd_ppo", Some(0), false, now);
        assert_eq!(d, Path::new("data/cmd_ppo/cmd_ppo_s0"));
        let d = output_dir(Path::new("data"), "cmd_ppo", Some(10), true, now);
        assert_eq!(
            d,
            Path::new("data/2026-12-13_cmd_ppo/2026-12-13_09-05-07-cmd_ppo_s10")
        );
    }
}
