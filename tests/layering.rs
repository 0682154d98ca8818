//! The library's layers, lowest first, and the rule that holds them: a module names only
//! modules of its own layer or below, and no two modules name each other.
//!
//! Read from the source text: every `crate::a::b` and `super::b` path outside comments and
//! outside `#[cfg(test)]` code. A new top-level module must be given its layer in [`LAYERS`].

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// Top-level modules of `src/`, by layer (lowest first). Modules in one row may use each other
/// (but never both ways).
const LAYERS: &[&[&str]] = &[
    // Small helpers that know nothing of RL: configuration values, paths, text.
    &["config", "paths", "text"],
    &["env"],
    &["nn"],
    &["logx"],
    &["plot"],
    &["algos"],
    &["run"],
    &["grade"],
    &["math", "lessons", "tryit"],
    &["doctor"],
    &["tui"],
    &["cli"],
];

fn layer_of(module: &str) -> Option<usize> {
    LAYERS.iter().position(|row| row.contains(&module))
}

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let p = entry.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The file's module path below `src/`: `src/tui/jobs.rs` -> ["tui", "jobs"],
/// `src/tui/mod.rs` -> ["tui"], `src/plot.rs` -> ["plot"].
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|c| c.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts
        .last()
        .is_some_and(|p| p == "mod" || p == "lib" || p == "main")
    {
        parts.pop();
    }
    parts
}

/// The code of a file that the library itself compiles: comments and `#[cfg(test)]` items
/// (from the attribute to the end of the file, where this project keeps its test modules)
/// left out.
fn library_code(text: &str) -> String {
    let mut out = String::new();
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("#[cfg(test)]") {
            break;
        }
        if t.starts_with("//") {
            continue;
        }
        let code = match line.find("//") {
            // A `//` inside a string (a URL, say) is rare here; cutting there only drops text.
            Some(i) => &line[..i],
            None => line,
        };
        out.push_str(code);
        out.push('\n');
    }
    out
}

/// The identifiers that follow `prefix` in `code` (`crate::` -> "tui", "run", ...).
fn names_after<'a>(code: &'a str, prefix: &str) -> Vec<(&'a str, Option<&'a str>)> {
    let ident = |s: &'a str| -> &'a str {
        let end = s
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(s.len());
        &s[..end]
    };
    let mut found = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().last();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_') {
            continue;
        }
        let first = ident(rest);
        let second = rest[first.len()..]
            .strip_prefix("::")
            .map(ident)
            .filter(|s| !s.is_empty());
        if !first.is_empty() {
            found.push((first, second));
        }
    }
    found
}

struct Graph {
    /// module path (joined with ::) -> the module paths it names.
    edges: BTreeMap<String, BTreeSet<String>>,
}

fn graph() -> Graph {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in files {
        let me = module_path(&src, &file);
        if me.is_empty() {
            continue; // lib.rs / main.rs
        }
        let code = library_code(&std::fs::read_to_string(&file).unwrap());
        let mut names = BTreeSet::new();
        for (a, b) in names_after(&code, "crate::") {
            names.insert(match b {
                Some(b) => format!("{a}::{b}"),
                None => a.to_string(),
            });
        }
        // `super::x` from a file names its sibling `x` (from a mod.rs, its child).
        let parent: Vec<String> = if file.ends_with("mod.rs") {
            me.clone()
        } else {
            me[..me.len() - 1].to_vec()
        };
        if !parent.is_empty() {
            for (a, _) in names_after(&code, "super::") {
                names.insert(format!("{}::{a}", parent.join("::")));
            }
        }
        edges.entry(me.join("::")).or_default().extend(names);
    }
    Graph { edges }
}

fn top(module: &str) -> &str {
    module.split("::").next().unwrap_or(module)
}

#[test]
fn every_module_names_only_its_own_layer_or_below() {
    let g = graph();
    let mut problems = Vec::new();
    for (from, tos) in &g.edges {
        let Some(lf) = layer_of(top(from)) else {
            problems.push(format!(
                "src/{} is a top-level module without a layer: add it to LAYERS in tests/layering.rs",
                top(from)
            ));
            continue;
        };
        for to in tos {
            match layer_of(top(to)) {
                Some(lt) if lt > lf => problems.push(format!(
                    "{from} (layer {lf}: {:?}) names {to} (layer {lt}: {:?}), a higher layer",
                    LAYERS[lf], LAYERS[lt]
                )),
                _ => {}
            }
        }
    }
    problems.sort();
    problems.dedup();
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_layers_the_redesign_cut_stay_cut() {
    let g = graph();
    let mut problems = Vec::new();
    for (from, tos) in &g.edges {
        let lower = [
            "env", "nn", "algos", "logx", "plot", "grade", "run", "lessons",
        ];
        if lower.contains(&top(from)) && tos.iter().any(|t| top(t) == "tui") {
            problems.push(format!("{from} names crate::tui"));
        }
        if top(from) == "algos" && tos.iter().any(|t| top(t) == "run") {
            problems.push(format!("{from} names crate::run"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn no_two_modules_name_each_other() {
    let g = graph();
    // Between top-level modules.
    let mut tops: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for (from, tos) in &g.edges {
        for to in tos {
            if top(from) != top(to) {
                tops.entry(top(from)).or_default().insert(top(to));
            }
        }
    }
    let mut problems = Vec::new();
    for (a, bs) in &tops {
        for b in bs {
            if a < b && tops.get(b).is_some_and(|s| s.contains(a)) {
                problems.push(format!("crate::{a} and crate::{b} name each other"));
            }
        }
    }
    // Between files of one module (siblings, such as tui::check and tui::jobs).
    let names = |m: &str| -> BTreeSet<String> {
        g.edges
            .get(m)
            .map(|s| {
                s.iter()
                    .map(|t| {
                        // `tui::jobs::Msg` and `tui::jobs` both name the file tui::jobs.
                        if g.edges.contains_key(t) {
                            t.clone()
                        } else {
                            t.rsplit_once("::")
                                .map_or(t.clone(), |(h, _)| h.to_string())
                        }
                    })
                    .collect()
            })
            .unwrap_or_default()
    };
    for a in g.edges.keys() {
        for b in names(a) {
            if a < &b
                && a.contains("::")
                && b.contains("::")
                && top(a) == top(&b)
                && names(&b).contains(a)
            {
                problems.push(format!("{a} and {b} name each other"));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_reader_sees_paths_in_code_and_not_in_comments() {
    let code = library_code(
        "use crate::run::flatten; // crate::tui::x\n/// crate::grade in a doc\nfn f() { super::jobs::Msg }\n#[cfg(test)]\nmod tests { use crate::tui; }\n",
    );
    let found = names_after(&code, "crate::");
    assert_eq!(found, vec![("run", Some("flatten"))]);
    assert_eq!(names_after(&code, "super::"), vec![("jobs", Some("Msg"))]);
    assert_eq!(names_after("notcrate::x", "crate::"), vec![]);
}
