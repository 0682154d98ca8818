//! Build script. It does three things:
//!
//! 1. Embeds the lessons into the binary. Every `.md` and `.toml` file directly inside
//!    `lessons/` becomes an entry of `EMBEDDED_LESSONS` (see `src/lessons.rs`), so a binary
//!    installed with `cargo install` can show the course without the source tree. Lesson
//!    folders on disk still take precedence at run time.
//!
//! 2. With the `gymnasium` feature (on by default), which embeds a Python interpreter through
//!    pyo3 to run Gymnasium environments (see `src/env/gym.rs`), ties the binaries to the
//!    Python they were built against. pyo3 links the libpython of one Python installation,
//!    chosen when building: `PYO3_PYTHON` if set, else the active virtualenv's `python`, else
//!    `python3` on `PATH`. This script
//!    - makes the binaries load *that* libpython at run time, not another one with the same
//!      name elsewhere on the system: for a shared libpython it writes the library's directory
//!      into the binary (an rpath; check with `ldd target/release/spinup-tutor`); for a static
//!      libpython it exports the interpreter's symbols so that compiled Python modules (numpy,
//!      mujoco) can find them;
//!    - records that interpreter (path, version, installation prefix) in `SPINUP_BUILD_*`
//!      compile-time variables, so the tutor starts the same installation at run time and
//!      `spinup-tutor doctor` can report it.
//!
//!    Without the feature nothing links to Python.
//!
//! 3. Reads the doc comments of the algorithms' config structs (every `struct ...Config` and
//!    `AcKwargs` in `src/algos/`) with `syn` into `config_docs.rs`: one `FieldDocs` impl per
//!    struct (see `src/algos/registry.rs`), so that `run ALGO --help` and the TUI show the
//!    comment written beside each field instead of a second copy of it.

use std::fmt::Write as _;
use std::path::Path;

fn main() {
    embed_lessons();
    config_docs();
    #[cfg(feature = "gymnasium")]
    python::configure();
}

/// Every `.md` and `.toml` file directly inside `lessons/` becomes an entry of
/// `EMBEDDED_LESSONS` (see `src/lessons.rs`).
fn embed_lessons() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".to_string());
    let dir = Path::new(&manifest).join("lessons");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok())
                .filter(|e| e.path().is_file())
                .filter_map(|e| e.file_name().into_string().ok())
                .filter(|n| n.ends_with(".md") || n.ends_with(".toml"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    let mut out = String::from(
        "/// The lesson files compiled into the binary: (file name, contents).\n\
         pub static EMBEDDED_LESSONS: &[(&str, &str)] = &[\n",
    );
    for name in &names {
        let path = dir.join(name);
        println!("cargo:rerun-if-changed={}", path.display());
        let _ = writeln!(
            out,
            "    ({name:?}, include_str!({:?})),",
            path.display().to_string()
        );
    }
    out.push_str("];\n");
    let out_dir = std::env::var("OUT_DIR").unwrap_or_else(|_| ".".to_string());
    if let Err(e) = std::fs::write(Path::new(&out_dir).join("embedded_lessons.rs"), out) {
        panic!("cannot write embedded_lessons.rs: {e}");
    }
}

/// One config struct: its Rust path from the crate root and its fields as (name, doc, type).
struct DocStruct {
    path: String,
    name: String,
    fields: Vec<(String, String, String)>,
}

/// The doc comment of an item or field: its `///` lines, one leading space of each removed.
fn doc_of(attrs: &[syn::Attribute]) -> String {
    let lines: Vec<String> = attrs
        .iter()
        .filter(|a| a.path().is_ident("doc"))
        .filter_map(|a| match &a.meta {
            syn::Meta::NameValue(nv) => match &nv.value {
                syn::Expr::Lit(syn::ExprLit {
                    lit: syn::Lit::Str(s),
                    ..
                }) => Some(s.value()),
                _ => None,
            },
            _ => None,
        })
        .map(|l| l.strip_prefix(' ').unwrap_or(&l).trim_end().to_string())
        .collect();
    lines.join("\n").trim().to_string()
}

/// Every public `...Config` struct and `AcKwargs` with named fields in `file` (module path `module`).
fn doc_structs(file: &Path, module: &str, out: &mut Vec<DocStruct>) {
    let text = std::fs::read_to_string(file)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", file.display()));
    let ast =
        syn::parse_file(&text).unwrap_or_else(|e| panic!("cannot parse {}: {e}", file.display()));
    for item in ast.items {
        let syn::Item::Struct(s) = item else { continue };
        let name = s.ident.to_string();
        let public = matches!(s.vis, syn::Visibility::Public(_));
        if !public || !(name.ends_with("Config") || name == "AcKwargs") {
            continue;
        }
        let syn::Fields::Named(named) = &s.fields else {
            continue;
        };
        let fields = named
            .named
            .iter()
            .filter_map(|f| {
                let ident = f.ident.as_ref()?.to_string();
                let ty = match &f.ty {
                    syn::Type::Path(p) => p.path.segments.last()?.ident.to_string(),
                    _ => String::new(),
                };
                Some((ident, doc_of(&f.attrs), ty))
            })
            .collect();
        out.push(DocStruct {
            path: format!("{module}::{name}"),
            name,
            fields,
        });
    }
}

/// Writes `config_docs.rs`: `impl FieldDocs for ...Config` with every field's doc comment, keyed
/// as `crate::config::flatten` names the keys (a field whose type is another of these structs,
/// `ac_kwargs`, also gives one `ac_kwargs:FIELD` entry per field of that struct). A field
/// without a doc comment gets "" (a test of the registry names it).
fn config_docs() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".to_string());
    let dir = Path::new(&manifest).join("src").join("algos");
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut files: Vec<(std::path::PathBuf, String)> = Vec::new();
    let mut todo = vec![(dir.clone(), "crate::algos".to_string())];
    while let Some((d, module)) = todo.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.filter_map(|e| e.ok()) {
            let path = e.path();
            let Some(stem) = path.file_stem().and_then(|s| s.to_str()).map(String::from) else {
                continue;
            };
            if path.is_dir() {
                if stem != "tests" {
                    todo.push((path.clone(), format!("{module}::{stem}")));
                }
            } else if path.extension().is_some_and(|x| x == "rs") {
                let m = if stem == "mod" {
                    module.clone()
                } else {
                    format!("{module}::{stem}")
                };
                files.push((path, m));
            }
        }
    }
    files.sort();
    let mut structs = Vec::new();
    for (path, module) in &files {
        println!("cargo:rerun-if-changed={}", path.display());
        doc_structs(path, module, &mut structs);
    }
    let mut out = String::from("// Generated by build.rs from the doc comments of src/algos/.\n");
    for s in &structs {
        let _ = writeln!(
            out,
            "impl FieldDocs for {} {{\n    const FIELD_DOCS: &'static [(&'static str, &'static str)] = &[",
            s.path
        );
        for (field, doc, ty) in &s.fields {
            let _ = writeln!(out, "        ({field:?}, {doc:?}),");
            if let Some(inner) = structs.iter().find(|t| &t.name == ty) {
                for (sub, sub_doc, _) in &inner.fields {
                    let _ = writeln!(out, "        (\"{field}:{sub}\", {sub_doc:?}),");
                }
            }
        }
        out.push_str("    ];\n}\n");
    }
    let out_dir = std::env::var("OUT_DIR").unwrap_or_else(|_| ".".to_string());
    if let Err(e) = std::fs::write(Path::new(&out_dir).join("config_docs.rs"), out) {
        panic!("cannot write config_docs.rs: {e}");
    }
}

#[cfg(feature = "gymnasium")]
mod python {
    use std::process::Command;

    pub fn configure() {
        let config = pyo3_build_config::get();
        let target_os = std::env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();

        if config.shared() {
            // `-Wl,-rpath,<libdir>` for every binary, test and bench of this package.
            pyo3_build_config::add_libpython_rpath_link_args();
            // Other crates' binaries (exercises/, solutions/) do not get this package's link
            // arguments; with `links = "spinup-python"` in Cargo.toml their build scripts
            // read this as DEP_SPINUP_PYTHON_RPATH and add the same rpath.
            if let Some(lib_dir) = config.lib_dir() {
                println!("cargo:rpath={lib_dir}");
            }
        } else if target_os == "linux" {
            // libpython is linked into the binary itself: extension modules loaded later with
            // dlopen resolve `Py*` symbols against the binary, so they must be exported.
            println!("cargo:rustc-link-arg=-Wl,--export-dynamic");
        }

        let version = config.version();
        let executable = config.executable().unwrap_or_default();
        let facts = executable_facts(executable);
        let env = |name: &str, value: &str| println!("cargo:rustc-env=SPINUP_BUILD_{name}={value}");
        env("PYTHON", executable);
        env(
            "PYTHON_VERSION",
            &format!("{}.{}", version.major, version.minor),
        );
        env(
            "PYTHON_FULL_VERSION",
            facts.first().map_or("", String::as_str),
        );
        env(
            "PYTHON_BASE_PREFIX",
            facts.get(1).map_or("", String::as_str),
        );
        env("PYTHON_LIBDIR", config.lib_dir().unwrap_or_default());
        env("PYTHON_SHARED", if config.shared() { "1" } else { "0" });
        env(
            "WORKSPACE_DIR",
            &std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default(),
        );
    }

    /// The interpreter's full version and `sys.base_prefix` (its installation, even when
    /// `executable` is a virtualenv's `python`). Empty when it cannot be run (cross builds).
    fn executable_facts(executable: &str) -> Vec<String> {
        if executable.is_empty() {
            return Vec::new();
        }
        let script =
            "import platform, sys; print(platform.python_version()); print(sys.base_prefix)";
        match Command::new(executable).args(["-c", script]).output() {
            Ok(out) if out.status.success() => String::from_utf8_lossy(&out.stdout)
                .lines()
                .map(|line| line.trim().to_string())
                .collect(),
            _ => Vec::new(),
        }
    }
}
