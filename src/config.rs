//! Helpers for hyperparameter configs as JSON, shared by every layer that reads or writes them
//! (the logger's config.json, checkpoints, the `run` command line, the TUI form). Imports
//! nothing from the crate, so that any module may use it.

use serde_json::Value as Json;

/// `a:b:c` keys of a nested JSON object, with their values.
pub fn flatten(config: &Json) -> Vec<(String, Json)> {
    fn walk(prefix: &str, v: &Json, out: &mut Vec<(String, Json)>) {
        match v {
            Json::Object(m) if !m.is_empty() => {
                for (k, x) in m {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}:{k}")
                    };
                    walk(&key, x, out);
                }
            }
            _ => out.push((prefix.to_string(), v.clone())),
        }
    }
    let mut out = Vec::new();
    walk("", config, &mut out);
    out
}

/// Replace every number that is an f32 widened to f64 (0.9900000095367432) by the f32's own
/// shortest decimal (0.99), so that help text and config.json show the values as written.
pub fn tidy_f32(v: &mut Json) {
    match v {
        Json::Number(n) if n.is_f64() => {
            if let Some(x) = n.as_f64() {
                let f = x as f32;
                if f as f64 == x && f.is_finite() {
                    if let Some(t) = format!("{f}")
                        .parse::<f64>()
                        .ok()
                        .and_then(serde_json::Number::from_f64)
                    {
                        *n = t;
                    }
                }
            }
        }
        Json::Array(xs) => xs.iter_mut().for_each(tidy_f32),
        Json::Object(m) => m.values_mut().for_each(tidy_f32),
        _ => {}
    }
}
