//! Lints for the shell commands shown in the lessons, so that a learner can paste them.
//!
//! 1. In a shell code block (```` ```bash ````, `sh`, `shell`, `zsh`, `console`), every `[` or `]`
//!    must be inside quotes (or escaped with `\`): zsh treats unquoted brackets as a glob and
//!    stops with "no matches found" on `--hid[h]` or `[64,64]`. The same holds for the `args` of
//!    a `tryit` block, which the TUI shows as a command line.
//! 2. Every `spinup-tutor run ...` command in a shell block splits with the tutor's own argument
//!    splitter ([`lessons::split_args`]), names a known algorithm on a known environment
//!    ([`lessons::check_algo_env`]), and is accepted by the parser of `spinup-tutor run` itself
//!    ([`spinup::run::parse_run_args`]): no unknown flag, no flag without a value.
//!
//! A command shown on purpose to be refused (`spinup-tutor run ddpg --env CartPole-v1`, to show
//! that DDPG needs continuous actions) is marked as such, by a `# refused` comment on its line or
//! by prose right after the block that begins "It refuses"; the lint then checks that the
//! tutor really does refuse it. A command whose algorithm is a shell variable (`"$algo"`) is only
//! checked for brackets.
//!
//! Failures name the file and line. Usage synopses (`spinup-tutor run ALGO [flags]`) belong in a
//! ```` ```text ```` block, since they are not commands to paste.

use std::path::{Path, PathBuf};

use pulldown_cmark::{CodeBlockKind, Event, Parser, Tag, TagEnd};
use spinup::lessons;

const SHELL_INFOS: &[&str] = &["bash", "sh", "shell", "zsh", "console"];

fn lessons_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("lessons")
}

fn lesson_files() -> Vec<PathBuf> {
    let dir = lessons_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .filter(|p| p.file_name().is_some_and(|n| n != "README.md"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "only {} lessons found", files.len());
    files
}

/// A fenced code block: its info string, its text, the 1-based line of its first text line, and
/// the start of the prose that follows it.
struct Block {
    info: String,
    text: String,
    line: usize,
    after: String,
}

fn code_blocks(src: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut cur: Option<Block> = None;
    for (ev, range) in Parser::new_ext(src, lessons::markdown_options()).into_offset_iter() {
        match ev {
            Event::Start(Tag::CodeBlock(CodeBlockKind::Fenced(info))) => {
                cur = Some(Block {
                    info: info.split_whitespace().next().unwrap_or("").to_string(),
                    text: String::new(),
                    line: lessons::line_of(src, range.start) + 1,
                    after: String::new(),
                });
            }
            Event::Text(t) => {
                if let Some(b) = cur.as_mut() {
                    b.text.push_str(&t);
                }
            }
            Event::End(TagEnd::CodeBlock) => {
                if let Some(mut b) = cur.take() {
                    b.after = src[range.end.min(src.len())..]
                        .trim_start()
                        .chars()
                        .take(200)
                        .collect();
                    out.push(b);
                }
            }
            _ => {}
        }
    }
    out
}

/// The commands of a shell block: lines joined at a trailing `\`, with the line each starts on
/// (0-based within the block). A leading `$ ` prompt is dropped.
fn commands(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    let mut pending: Option<(usize, String)> = None;
    for (i, line) in text.lines().enumerate() {
        let (start, mut acc) = pending.take().unwrap_or((i, String::new()));
        let l = line.trim();
        let l = l.strip_prefix("$ ").unwrap_or(l);
        if let Some(body) = l.strip_suffix('\\') {
            acc.push_str(body);
            acc.push(' ');
            pending = Some((start, acc));
        } else {
            acc.push_str(l);
            if !acc.trim().is_empty() {
                out.push((start, acc));
            }
        }
    }
    out.extend(pending);
    out
}

/// The first `[` or `]` outside quotes (and outside a `#` comment), as its byte offset.
fn unquoted_bracket(cmd: &str) -> Option<usize> {
    let mut quote: Option<char> = None;
    let mut escaped = false;
    let mut prev_blank = true;
    for (i, c) in cmd.char_indices() {
        if escaped {
            escaped = false;
            prev_blank = false;
            continue;
        }
        match (quote, c) {
            (Some('\''), '\'') => quote = None,
            (Some('\''), _) => {}
            (Some('"'), '"') => quote = None,
            (Some('"'), '\\') => escaped = true,
            (Some(_), _) => {}
            (None, '\\') => escaped = true,
            (None, '\'' | '"') => quote = Some(c),
            (None, '#') if prev_blank => return None,
            (None, '[' | ']') => return Some(i),
            _ => {}
        }
        prev_blank = c.is_whitespace();
    }
    None
}

/// Problems with one `spinup-tutor run` command line (the words after `spinup-tutor run`).
fn run_problems(cmd: &str) -> Vec<String> {
    let Some(at) = cmd.find("spinup-tutor run ") else {
        return vec![];
    };
    // Stop at a shell operator that ends the command.
    let rest = &cmd[at + "spinup-tutor run ".len()..];
    let rest = rest.split(['|', ';', '&']).next().unwrap_or(rest);
    let rest = match rest.find(" #") {
        Some(p) => &rest[..p],
        None => rest,
    };
    let words = match lessons::split_args(rest) {
        Ok(w) => w,
        Err(e) => return vec![format!("`{cmd}`: {e}")],
    };
    let Some(algo) = words.first() else {
        return vec![format!("`{cmd}`: no algorithm after `spinup-tutor run`")];
    };
    if algo.starts_with('$') {
        return vec![];
    }
    let mut problems = Vec::new();
    if !lessons::TRYIT_ALGOS.contains(&algo.as_str()) {
        problems.push(format!(
            "`{cmd}`: unknown algorithm `{algo}` (one of: {})",
            lessons::TRYIT_ALGOS.join(", ")
        ));
        return problems;
    }
    // The environments: the values after --env / --env_name.
    let mut envs = Vec::new();
    let mut in_env = false;
    for w in &words[1..] {
        if w.starts_with("--") {
            in_env = w == "--env" || w == "--env_name";
        } else if in_env {
            envs.push(w.clone());
        }
    }
    for env in &envs {
        if let Err(m) = lessons::check_algo_env(algo, env) {
            problems.push(format!("`{cmd}`: {m}"));
        }
    }
    if let Err(e) = spinup::run::parse_run_args(&words) {
        problems.push(format!("`{cmd}`: spinup-tutor run would refuse it: {e:#}"));
    }
    problems
}

/// Whether a command is shown on purpose as one the tutor refuses: a `# refused` comment on its
/// line, or prose right after its block that begins by saying so ("It refuses: ...").
fn expected_refusal(cmd: &str, after: &str) -> bool {
    if let Some(p) = cmd.find(" #") {
        if cmd[p..].to_lowercase().contains("refused") {
            return true;
        }
    }
    let after = after.to_lowercase();
    [
        "it refuses",
        "it is refused",
        "this is refused",
        "the tutor refuses",
    ]
    .iter()
    .any(|start| after.starts_with(start))
}

/// Every problem in one lesson's text, as `file:line: message`.
fn lint(file: &str, src: &str) -> Vec<String> {
    let mut problems = Vec::new();
    for b in code_blocks(src) {
        if SHELL_INFOS.contains(&b.info.as_str()) {
            for (i, cmd) in commands(&b.text) {
                let line = b.line + i;
                if let Some(p) = unquoted_bracket(&cmd) {
                    problems.push(format!(
                        "{file}:{line}: unquoted `{}` in `{cmd}`: zsh reads it as a glob; quote the word ('--hid[h]', \"[64,64]\")",
                        &cmd[p..p + 1]
                    ));
                }
                let found = run_problems(&cmd);
                if expected_refusal(&cmd, &b.after) {
                    if found.is_empty() && cmd.contains("spinup-tutor run ") {
                        problems.push(format!(
                            "{file}:{line}: `{cmd}` is presented as refused, but spinup-tutor run accepts it"
                        ));
                    }
                } else {
                    for m in found {
                        problems.push(format!("{file}:{line}: {m}"));
                    }
                }
            }
        } else if b.info == "tryit" {
            for (i, l) in b.text.lines().enumerate() {
                let l = l.trim();
                let Some(v) = l.strip_prefix("args") else {
                    continue;
                };
                let Some(v) = v.trim_start().strip_prefix('=') else {
                    continue;
                };
                let args: String = match toml::from_str::<toml::Table>(&format!("a = {}", v.trim()))
                {
                    Ok(t) => t
                        .get("a")
                        .and_then(|x| x.as_str())
                        .unwrap_or_default()
                        .to_string(),
                    Err(e) => {
                        problems.push(format!("{file}:{}: tryit args: {e}", b.line + i));
                        continue;
                    }
                };
                if let Some(p) = unquoted_bracket(&args) {
                    problems.push(format!(
                        "{file}:{}: tryit args `{args}` has an unquoted `{}`: the TUI shows it as a command line, quote the word",
                        b.line + i,
                        &args[p..p + 1]
                    ));
                }
            }
        }
    }
    problems
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn shell_commands_in_every_lesson_are_safe_to_paste() {
    let mut problems = Vec::new();
    let mut run_commands = 0;
    for path in lesson_files() {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        let src = read(&path);
        problems.extend(lint(&name, &src));
        run_commands += code_blocks(&src)
            .iter()
            .filter(|b| SHELL_INFOS.contains(&b.info.as_str()))
            .flat_map(|b| commands(&b.text))
            .filter(|(_, c)| c.contains("spinup-tutor run "))
            .count();
    }
    assert!(
        problems.is_empty(),
        "{} problem(s) in lesson shell commands:\n  {}",
        problems.len(),
        problems.join("\n  ")
    );
    // The lint must have had something to look at.
    assert!(
        run_commands >= 10,
        "only {run_commands} `spinup-tutor run` commands found in shell blocks"
    );
}

#[test]
fn the_lint_catches_unquoted_brackets() {
    let bad = "```bash\nspinup-tutor run ppo --env CartPole-v1 --hid[h] \"[32]\" \"[64]\"\n```\n";
    let p = lint("x.md", bad);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].starts_with("x.md:2: unquoted `[`"), "{p:?}");

    let bad_value = "text\n\n```sh\nspinup-tutor run ppo --env CartPole-v1 --hid [64,64]\n```\n";
    let p = lint("x.md", bad_value);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].starts_with("x.md:4:"), "{p:?}");

    // A continuation line keeps the line of the command's start.
    let cont =
        "```bash\nspinup-tutor run trpo --env Hopper-v5 \\\n    --train_v_iters[v] 0 80\n```\n";
    let p = lint("x.md", cont);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].contains("x.md:2:"), "{p:?}");

    let tryit =
        "```tryit\ntitle = \"t\"\n[[run]]\nalgo = \"ppo\"\nenv = \"CartPole-v1\"\nargs = \"--hid[h] '[32]'\"\n```\n";
    let p = lint("x.md", tryit);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].contains("tryit args"), "{p:?}");
}

#[test]
fn the_lint_accepts_quoted_and_escaped_brackets_and_other_blocks() {
    let good = "```bash\nspinup-tutor run ppo --env CartPole-v1 '--hid[h]' '[32]' \"[64,64]\" \\\n    --seed 0 10\nls data/\\[a\\]\necho done # [a comment]\n```\n\n```text\nspinup-tutor run ALGO [flags]\n```\n\n```tryit\ntitle = \"t\"\n[[run]]\nalgo = \"ppo\"\nenv = \"CartPole-v1\"\nargs = \"'--hid[h]' '[32]' '[64]'\"\n```\n";
    let p = lint("x.md", good);
    assert!(p.is_empty(), "{p:?}");
}

#[test]
fn the_lint_checks_run_commands_with_the_tutors_own_parser() {
    let unknown_algo = "```bash\nspinup-tutor run a2c --env CartPole-v1\n```\n";
    let p = lint("x.md", unknown_algo);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].contains("unknown algorithm `a2c`"), "{p:?}");

    let wrong_space = "```bash\nspinup-tutor run sac --env CartPole-v1\n```\n";
    let p = lint("x.md", wrong_space);
    assert!(
        p.iter().any(|m| m.contains("needs continuous actions")),
        "{p:?}"
    );

    let unknown_flag = "```bash\nspinup-tutor run ppo --env CartPole-v1 --clip_ration 0.1\n```\n";
    let p = lint("x.md", unknown_flag);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].contains("would refuse it"), "{p:?}");

    let no_value = "```bash\nspinup-tutor run ppo --env CartPole-v1 --epochs\n```\n";
    assert_eq!(lint("x.md", no_value).len(), 1);

    let open_quote = "```bash\nspinup-tutor run ppo --env CartPole-v1 '--hid[h] [32]\n```\n";
    let p = lint("x.md", open_quote);
    assert!(p.iter().any(|m| m.contains("never closed")), "{p:?}");

    let ok = "```bash\nspinup-tutor run ppo --env CartPole-v1 --epochs 3 --seed 0 10 20 --exp_name c\nspinup-tutor run ppo --resume data/c/c_s0\n```\n";
    let p = lint("x.md", ok);
    assert!(p.is_empty(), "{p:?}");
}

#[test]
fn commands_shown_as_refused_must_really_be_refused() {
    let marked =
        "```bash\nspinup-tutor run ddpg --env CartPole-v1   # refused: discrete actions\n```\n";
    assert!(lint("x.md", marked).is_empty());
    let by_prose = "```bash\nspinup-tutor run ddpg --env CartPole-v1\n```\n\nIt refuses: CartPole's actions are discrete.\n";
    assert!(lint("x.md", by_prose).is_empty());
    let not_refused =
        "```bash\nspinup-tutor run ddpg --env Pendulum-v1\n```\n\nIt refuses, you will see.\n";
    let p = lint("x.md", not_refused);
    assert_eq!(p.len(), 1, "{p:?}");
    assert!(p[0].contains("presented as refused"), "{p:?}");
    // Prose further on does not excuse a broken command.
    let later = "```bash\nspinup-tutor run ddpg --env CartPole-v1\n```\n\nIt runs. Later on, a command that refuses is shown.\n";
    assert_eq!(lint("x.md", later).len(), 1);
    // A shell variable in place of the algorithm is not checked.
    let var = "```bash\nsur() { spinup-tutor run \"$1\" --dt \"$@\"; }\n```\n";
    assert!(lint("x.md", var).is_empty(), "{:?}", lint("x.md", var));
}

/// The `ExperimentGrid` program of guide_running.md, with the same calls; `run_one` is compiled
/// but not called (it would train six PPO runs).
fn grid_program_lines(train: bool) -> anyhow::Result<Vec<String>> {
    use spinup::algos::RunOptions;
    use spinup::run::grid::{output_dir, variant_to_json, ExperimentGrid, Value};
    use spinup::run::{default_config, run_one};

    fn overlay(base: &mut serde_json::Value, over: &serde_json::Value) {
        if let (Some(b), Some(o)) = (base.as_object_mut(), over.as_object()) {
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) if slot.is_object() && v.is_object() => overlay(slot, v),
                    _ => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
    }

    let mut eg = ExperimentGrid::new("ppo_bench");
    eg.add(
        "seed",
        vec![Value::Int(0), Value::Int(10), Value::Int(20)],
        None,
        false,
    );
    eg.add("epochs", vec![Value::Int(10)], None, false);
    let sizes = vec![Value::parse("[32]"), Value::parse("[64,64]")];
    eg.add("ac_kwargs:hidden_sizes", sizes, Some("h"), false);

    let now = chrono::Local::now().naive_local();
    let mut lines = Vec::new();
    eg.run(|name, variant| {
        let mut config = default_config("ppo")?;
        overlay(&mut config, &variant_to_json(variant));
        let seed = config["seed"].as_i64();
        let dir = output_dir("data".as_ref(), name, seed, false, now);
        lines.push(format!(
            "=== {name} (seed {}) -> {}",
            seed.unwrap_or(0),
            dir.display()
        ));
        assert_eq!(config["epochs"], 10);
        assert_eq!(
            config["ac_kwargs"]["activation"], "tanh",
            "the overlay keeps the defaults"
        );
        if train {
            let opts = RunOptions {
                output_dir: Some(dir),
                exp_name: name.to_string(),
                verbose: false,
                ..Default::default()
            };
            run_one("ppo", "CartPole-v1", &config, opts)?;
        }
        Ok(())
    })?;
    Ok(lines)
}

#[test]
fn the_experiment_grid_program_of_the_running_page_prints_what_the_page_says() {
    let lines = grid_program_lines(false).expect("the grid program runs");
    let src = read(&lessons_dir().join("guide_running.md"));
    let shown: Vec<String> = code_blocks(&src)
        .iter()
        .filter(|b| b.info == "text")
        .flat_map(|b| b.text.lines().map(str::to_string).collect::<Vec<_>>())
        .filter(|l| l.starts_with("=== ppo_bench"))
        .collect();
    assert_eq!(
        shown, lines,
        "guide_running.md shows other lines than the program prints"
    );
    // The page's program uses the same calls as this test.
    for call in [
        "ExperimentGrid::new(\"ppo_bench\")",
        "Value::parse(\"[64,64]\")",
        "eg.add(\"ac_kwargs:hidden_sizes\", sizes, Some(\"h\"), false);",
        "variant_to_json(variant)",
        "output_dir(\"data\".as_ref(), name, seed, false, now)",
        "run_one(\"ppo\", \"CartPole-v1\", &config, opts)?;",
    ] {
        assert!(
            src.contains(call),
            "guide_running.md no longer has `{call}`"
        );
    }
}
