//! End-to-end tests of `spinup-tutor plot` on the run directories in `tests/fixtures/`
//! (see `tests/fixtures/README.md` for how they were made).

use std::collections::HashSet;
use std::fs::File;
use std::path::{Path, PathBuf};

use clap::Parser;
use spinup::plot::{self, Estimator, PlotArgs, PERFORMANCE};

/// `tests/fixtures/`, found next to this file (so that the test also works when this file is
/// compiled from another crate).
fn fixtures() -> PathBuf {
    let here = Path::new(file!());
    let tests_dir = here.parent().expect("this file is in a directory");
    if tests_dir.is_absolute() {
        tests_dir.join("fixtures")
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(tests_dir)
            .join("fixtures")
    }
}

/// The arguments of a command line `spinup-tutor plot ARGS...`.
fn parse_args(args: &[&str]) -> PlotArgs {
    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        plot: PlotArgs,
    }
    let argv = std::iter::once("plot").chain(args.iter().copied());
    Cli::try_parse_from(argv).expect("valid arguments").plot
}

/// Decode a PNG: (width, height, number of distinct colours, contains this colour).
fn png_summary(path: &Path, colour: [u8; 3]) -> (u32, u32, usize, bool) {
    let decoder = png::Decoder::new(File::open(path).expect("png written"));
    let mut reader = decoder.read_info().expect("valid png");
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).expect("png frame");
    let channels = info.color_type.samples();
    assert!(
        channels >= 3,
        "expected an RGB(A) image, got {:?}",
        info.color_type
    );
    let colours: HashSet<[u8; 3]> = pixels[..info.buffer_size()]
        .chunks(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let found = colours.contains(&colour);
    (info.width, info.height, colours.len(), found)
}

/// The first colour of the palette (seaborn's blue), used by the first curve.
const FIRST_CURVE: [u8; 3] = [0x4C, 0x72, 0xB0];

#[test]
fn defaults_are_spinning_ups() {
    let args = parse_args(&["data/ppo"]);
    assert_eq!(args.logdir, ["data/ppo"]);
    assert_eq!(args.xaxis, "TotalEnvInteracts");
    assert_eq!(args.value, [PERFORMANCE]);
    assert_eq!(args.smooth, 1);
    assert_eq!(args.est, Estimator::Mean);
    assert!(!args.count && !args.term && args.legend.is_empty() && args.output.is_none());

    let args = parse_args(&[
        "a",
        "b",
        "-l",
        "A",
        "B",
        "-x",
        "Epoch",
        "-y",
        "LossPi",
        "LossV",
        "--count",
        "-s",
        "3",
        "--select",
        "s0",
        "--exclude",
        "big",
        "--est",
        "max",
        "-o",
        "out.svg",
        "--term",
    ]);
    assert_eq!(args.logdir, ["a", "b"]);
    assert_eq!(args.legend, ["A", "B"]);
    assert_eq!(args.value, ["LossPi", "LossV"]);
    assert_eq!((args.smooth, args.est), (3, Estimator::Max));
    assert_eq!(args.output, Some(PathBuf::from("out.svg")));
    assert!(args.count && args.term);
}

#[test]
fn tutor_runs_to_png_and_svg() {
    let out = tempfile::tempdir().unwrap();
    let logdir = format!("{}/", fixtures().join("tutor_runs").display());
    let png_out = out.path().join("curves.png");

    // Two values: one file each, with the value name appended.
    let mut args = parse_args(&[&logdir, "-y", "Performance", "LossV", "-s", "2"]);
    args.output = Some(png_out.clone());
    let written = plot::plot(&args).expect("plot succeeds");
    assert_eq!(
        written,
        [
            out.path().join("curves_Performance.png"),
            out.path().join("curves_LossV.png")
        ]
    );
    for file in &written {
        let (w, h, colours, has_curve) = png_summary(file, FIRST_CURVE);
        assert_eq!((w, h), plot::IMAGE_SIZE);
        assert!(colours > 20, "{}: only {colours} colours", file.display());
        assert!(has_curve, "{}: no pixel of the first curve", file.display());
    }

    let svg_out = out.path().join("curves.svg");
    args.value = vec![PERFORMANCE.to_string()];
    args.output = Some(svg_out.clone());
    assert_eq!(plot::plot(&args).unwrap(), std::slice::from_ref(&svg_out));
    let svg = std::fs::read_to_string(&svg_out).unwrap();
    assert!(svg.starts_with("<svg"), "{}", &svg[..svg.len().min(200)]);
    for text in [
        "ppo_cartpole",
        "vpg_cartpole",
        "TotalEnvInteracts",
        "Performance",
    ] {
        assert!(svg.contains(text), "SVG lacks {text}");
    }
    assert!(
        svg.contains("<polyline") || svg.contains("<path"),
        "SVG has no line"
    );
}

#[test]
fn killed_run_is_read_up_to_its_torn_line() {
    let runs_dir = fixtures().join("tutor_runs");
    let torn = plot::read_progress(runs_dir.join("vpg_cartpole/vpg_cartpole_s1/progress.txt"))
        .expect("a torn last line is skipped");
    assert_eq!(torn.len(), 7);
    let full = plot::read_progress(runs_dir.join("vpg_cartpole/vpg_cartpole_s0/progress.txt"))
        .expect("a trailing blank line is fine");
    assert_eq!(full.len(), 12);

    // The group curve goes on to epoch 12 with the seed that finished.
    let runs = plot::load_runs(&[runs_dir.join("vpg_cartpole")], &[]).unwrap();
    let fig = plot::build_figure(&runs, "Epoch", PERFORMANCE, 1, false, Estimator::Mean).unwrap();
    let curve = &fig.curves[0];
    assert_eq!(curve.label, "vpg_cartpole");
    assert_eq!(curve.points.len(), 12);
    let ret0 = full.column("AverageEpRet").unwrap();
    let ret1 = torn.column("AverageEpRet").unwrap();
    assert!((curve.points[0].1 - (ret0[0] + ret1[0]) / 2.0).abs() < 1e-9);
    assert!((curve.points[11].1 - ret0[11]).abs() < 1e-9);
    // Past the killed run's last row there is a single seed: no spread.
    assert_eq!(curve.lower[11], curve.points[11]);
}

#[test]
fn spinning_up_layout_and_performance_column() {
    let root = fixtures().join("spinup_runs");
    // A directory with a trailing slash is used as it is and searched recursively.
    let logdirs = plot::find_logdirs(&[format!("{}/", root.display())], &[], &[]).unwrap();
    assert_eq!(logdirs.len(), 1);
    let runs = plot::load_runs(&logdirs, &[]).unwrap();
    let names: Vec<&str> = runs.iter().map(|r| r.condition.as_str()).collect();
    assert_eq!(
        names,
        [
            "ppo_cartpole",
            "ppo_cartpole",
            "sac_pendulum",
            "sac_pendulum"
        ]
    );

    // Performance is AverageEpRet for PPO and AverageTestEpRet for SAC.
    assert_eq!(runs[0].progress.performance_column(), Some("AverageEpRet"));
    assert_eq!(
        runs[2].progress.performance_column(),
        Some("AverageTestEpRet")
    );
    let fig = plot::build_figure(
        &runs,
        "TotalEnvInteracts",
        PERFORMANCE,
        1,
        false,
        Estimator::Mean,
    )
    .unwrap();
    let sac = &fig.curves[1];
    let test0 = runs[2].progress.column("AverageTestEpRet").unwrap();
    let test1 = runs[3].progress.column("AverageTestEpRet").unwrap();
    assert_eq!(sac.points.len(), 10);
    assert_eq!(sac.points[0].0, 4000.0);
    assert!((sac.points[0].1 - (test0[0] + test1[0]) / 2.0).abs() < 1e-9);

    // The whole command, with prefix completion of the experiment directories.
    let out = tempfile::tempdir().unwrap();
    let png_out = out.path().join("spinup.png");
    let ppo = root.join("ppo").display().to_string();
    let sac = root.join("sac").display().to_string();
    let completed = plot::find_logdirs(&[&ppo, &sac], &[], &[]).unwrap();
    assert_eq!(
        completed,
        [root.join("ppo_cartpole"), root.join("sac_pendulum")]
    );
    let mut args = parse_args(&[&ppo, &sac]);
    args.legend = vec!["PPO".into(), "SAC".into()];
    args.output = Some(png_out.clone());
    assert_eq!(plot::plot(&args).unwrap(), std::slice::from_ref(&png_out));
    let (w, h, colours, has_curve) = png_summary(&png_out, FIRST_CURVE);
    assert_eq!((w, h), plot::IMAGE_SIZE);
    assert!(colours > 20 && has_curve);

    // --count: one curve per seed, labelled like Spinning Up's Condition2.
    let fig = plot::build_figure(&runs, "Epoch", "LossPi", 3, true, Estimator::Mean).unwrap();
    let labels: Vec<&str> = fig.curves.iter().map(|c| c.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "ppo_cartpole-0",
            "ppo_cartpole-1",
            "sac_pendulum-2",
            "sac_pendulum-3"
        ]
    );
}

#[test]
fn errors_are_messages_not_panics() {
    let root = fixtures().join("spinup_runs");
    let out = tempfile::tempdir().unwrap();
    let mut args = parse_args(&[&root.join("ppo").display().to_string()]);
    args.output = Some(out.path().join("x.png"));

    args.legend = vec!["A".into(), "B".into()];
    let err = plot::plot(&args).unwrap_err().to_string();
    assert!(err.contains("--legend gives 2 names"), "{err}");
    args.legend.clear();

    args.xaxis = "Steps".into();
    let err = plot::plot(&args).unwrap_err().to_string();
    assert!(
        err.contains("no column 'Steps'") && err.contains("TotalEnvInteracts"),
        "{err}"
    );
    args.xaxis = "Epoch".into();

    args.value = vec!["AverageTestEpRet".into()];
    let err = plot::plot(&args).unwrap_err().to_string();
    assert!(err.contains("AverageTestEpRet"), "{err}");
    args.value = vec![PERFORMANCE.into()];

    args.output = Some(out.path().join("x.jpg"));
    let err = plot::plot(&args).unwrap_err().to_string();
    assert!(err.contains(".png or .svg"), "{err}");

    args.output = Some(out.path().join("no/such/dir/x.png"));
    let err = plot::plot(&args).unwrap_err().to_string();
    assert!(err.contains("no directory"), "{err}");

    args.logdir = vec![root.join("nothing_like_this").display().to_string()];
    let err = plot::plot(&args).unwrap_err().to_string();
    assert!(err.contains("matches no directory"), "{err}");

    // Nothing was written by the failed commands.
    assert_eq!(std::fs::read_dir(out.path()).unwrap().count(), 0);
}

#[test]
fn terminal_only_writes_no_file() {
    let root = fixtures().join("tutor_runs");
    let mut args = parse_args(&[&format!("{}/", root.display()), "--term", "--count"]);
    args.value = vec![PERFORMANCE.into(), "Entropy".into()];
    assert!(plot::plot(&args).unwrap().is_empty());
}

/// The binary under test: Cargo's when this file is a test of the main crate, else
/// `SPINUP_TUTOR_BIN` (a build of the library alone has no binary).
fn binary() -> Option<PathBuf> {
    option_env!("CARGO_BIN_EXE_spinup-tutor")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("SPINUP_TUTOR_BIN").map(PathBuf::from))
        .filter(|p| p.exists())
}

#[test]
fn the_command_reports_each_file_once() {
    let exe = binary().expect("cargo builds the spinup-tutor binary for integration tests");
    let out = tempfile::tempdir().unwrap();
    let logdir = format!("{}/", fixtures().join("tutor_runs").display());
    let png_out = out.path().join("x.png");
    let output = std::process::Command::new(exe)
        .arg("plot")
        .arg(&logdir)
        .arg("-o")
        .arg(&png_out)
        .args(["-y", "Performance", "LossV"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        output.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&output.stderr)
    );
    for file in ["x_Performance.png", "x_LossV.png"] {
        let line = format!("wrote {}", out.path().join(file).display());
        let times = stdout.lines().filter(|l| *l == line).count();
        assert_eq!(times, 1, "'{line}' printed {times} times:\n{stdout}");
    }
    assert_eq!(stdout.matches("wrote ").count(), 2, "{stdout}");
}

#[test]
fn a_zero_window_is_refused_and_piped_charts_have_no_colour_codes() {
    let exe = binary().expect("cargo builds the spinup-tutor binary for integration tests");
    let logdir = format!("{}/", fixtures().join("tutor_runs").display());
    let out = std::process::Command::new(&exe)
        .args(["plot", &logdir, "--smooth", "0", "--term"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("1 or more"));

    // stdout is a pipe here, not a terminal: the chart is drawn without escape sequences.
    let out = std::process::Command::new(&exe)
        .args(["plot", &logdir, "--term"])
        .env_remove("NO_COLOR")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains('│') || text.contains('|'), "a chart: {text}");
    assert!(!text.contains('\x1b'), "colour codes in piped output");
}

/// The RGB pixels of a PNG: (width, height, pixel at (x, y)).
fn png_pixels(path: &Path) -> (u32, u32, impl Fn(i32, i32) -> [u8; 3]) {
    let decoder = png::Decoder::new(File::open(path).expect("png written"));
    let mut reader = decoder.read_info().expect("valid png");
    let mut pixels = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut pixels).expect("png frame");
    let (w, channels) = (info.width, info.color_type.samples());
    let at = move |x: i32, y: i32| {
        let i = (y as usize * w as usize + x as usize) * channels;
        [pixels[i], pixels[i + 1], pixels[i + 2]]
    };
    (info.width, info.height, at)
}

#[test]
fn value_map_png_of_a_value_iteration_run() {
    use spinup::algos::value_iteration::{value_iteration, ValueIterationConfig};
    use spinup::algos::{Exec, RunOptions};
    use spinup::plot::value_map::{heat_rgb, Layout, ValueMap, GOAL_RGB, PIT_RGB};

    let tmp = tempfile::tempdir().unwrap();
    let run_dir = tmp.path().join("vi_s0");
    let env_fn =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("FrozenLake-v1")?) };
    let opts = RunOptions::quiet(Some(&run_dir), "vi");
    let cfg = ValueIterationConfig::default();
    value_iteration(&env_fn, &cfg, opts, &Exec::default()).unwrap();
    let m = ValueMap::read_last(&run_dir.join("value_map.jsonl"))
        .unwrap()
        .unwrap();

    let png = tmp.path().join("map.png");
    let dir = run_dir.display().to_string();
    let args = parse_args(&[&dir, "--value-map", "-o", &png.display().to_string()]);
    assert_eq!(plot::plot(&args).unwrap(), std::slice::from_ref(&png));
    let (w, h, at) = png_pixels(&png);
    assert_eq!((w, h), plot::IMAGE_SIZE);

    // A cell's colour, away from its arrow and value: its lower-left corner.
    let lay = Layout::of(&m);
    let colour = |i: usize| {
        let (x0, _, _, y1) = lay.cell_rect(&m, i);
        at(x0 + 3, y1 - 4)
    };
    let open: Vec<usize> = (0..m.v.len()).filter(|&i| !m.is_mark(i)).collect();
    let by_value = |a: &usize, b: &usize| m.v[*a].total_cmp(&m.v[*b]);
    let high = open.iter().copied().max_by(by_value).unwrap();
    let low = open.iter().copied().min_by(by_value).unwrap();
    assert!(m.v[high] > m.v[low] + 0.3, "{:?}", m.v);
    let rgb = |(r, g, b): (u8, u8, u8)| [r, g, b];
    assert_eq!(
        colour(high),
        rgb(heat_rgb(1.0)),
        "cell {high}, the highest V"
    );
    assert_eq!(colour(low), rgb(heat_rgb(0.0)), "cell {low}, the lowest V");
    assert_ne!(colour(high), colour(low));
    // The holes and the goal of FrozenLake's 4x4 map (SFFF FHFH FFFH HFFG).
    for hole in [5, 7, 11, 12] {
        assert_eq!(colour(hole), rgb(PIT_RGB), "hole {hole}");
    }
    assert_eq!(colour(15), rgb(GOAL_RGB), "the goal");
    // The greedy arrow is drawn in the cell: dark or light ink at the centre of the upper half.
    let (x0, y0, x1, _) = lay.cell_rect(&m, high);
    let inked =
        (y0 + lay.cell / 4..y0 + lay.cell / 2).any(|y| at((x0 + x1) / 2, y) != colour(high));
    assert!(inked, "no arrow in cell {high}");

    // --epoch 1: the map after the first sweep, in its own colours: a cell whose value moved a
    // long way in the range since then is drawn differently.
    let all = ValueMap::read_all(&run_dir.join("value_map.jsonl")).unwrap();
    let m1 = all.iter().find(|m| m.epoch == 1).unwrap();
    let moved = open
        .iter()
        .copied()
        .find(|&i| (m1.level(i) - m.level(i)).abs() > 0.3)
        .expect("a cell whose value changed after the first sweep");
    let first = tmp.path().join("first.png");
    let first_name = first.display().to_string();
    plot::plot(&parse_args(&[
        &dir,
        "--value-map",
        "--epoch",
        "1",
        "-o",
        &first_name,
    ]))
    .unwrap();
    let (_, _, at1) = png_pixels(&first);
    let (x0, _, _, y1) = lay.cell_rect(m1, moved);
    assert_eq!(at1(x0 + 3, y1 - 4), rgb(heat_rgb(m1.level(moved))));
    assert_eq!(colour(moved), rgb(heat_rgb(m.level(moved))));
    assert_ne!(at1(x0 + 3, y1 - 4), colour(moved), "cell {moved}");

    // The cliff walk: the cliff is marked (dark, like the holes), though it is not terminal.
    use spinup::algos::q_learning::{q_learning, QLearningConfig};
    let cliff_dir = tmp.path().join("ql_s0");
    let cliff_env = || -> anyhow::Result<Box<dyn spinup::env::Env>> {
        Ok(spinup::env::make("CliffWalking-v1")?)
    };
    let cfg = QLearningConfig {
        epochs: 2,
        steps_per_epoch: 2000,
        ..Default::default()
    };
    let opts = RunOptions::quiet(Some(&cliff_dir), "ql");
    q_learning(&cliff_env, &cfg, opts, &Exec::default()).unwrap();
    let cm = ValueMap::read_last(&cliff_dir.join("value_map.jsonl"))
        .unwrap()
        .unwrap();
    assert_eq!((cm.rows, cm.cols), (4, 12));
    let cliff_png = tmp.path().join("cliff.png");
    let name = cliff_png.display().to_string();
    let cliff_run = cliff_dir.display().to_string();
    plot::plot(&parse_args(&[&cliff_run, "--value-map", "-o", &name])).unwrap();
    let (_, _, atc) = png_pixels(&cliff_png);
    let cl = Layout::of(&cm);
    for i in 37..47 {
        assert!(cm.is_mark(i) && !cm.terminal[i], "cell {i} is the cliff");
        let (x0, _, _, y1) = cl.cell_rect(&cm, i);
        assert_eq!(atc(x0 + 3, y1 - 4), rgb(PIT_RGB), "cliff cell {i}");
    }
}

#[test]
fn value_map_errors_are_messages() {
    let out = tempfile::tempdir().unwrap();
    let png = out.path().join("map.png").display().to_string();
    // A run without value_map.jsonl (PPO).
    let ppo = fixtures().join("tutor_runs");
    let ppo_run = std::fs::read_dir(&ppo)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.is_dir())
        .unwrap();
    let err = plot::plot(&parse_args(&[
        &ppo_run.display().to_string(),
        "--value-map",
        "-o",
        &png,
    ]))
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("has no value_map.jsonl") && err.contains("value_iteration"),
        "{err}"
    );

    // A run directory with a map, and an epoch it does not have.
    let run = out.path().join("vi");
    std::fs::create_dir(&run).unwrap();
    std::fs::copy(
        fixtures().join("value_map/frozenlake4x4_value_map.jsonl"),
        run.join("value_map.jsonl"),
    )
    .unwrap();
    let dir = run.display().to_string();
    let err = plot::plot(&parse_args(&[
        &dir,
        "--value-map",
        "--epoch",
        "7",
        "-o",
        &png,
    ]))
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("has no sweep 7") && err.contains("sweep 0 to 570"),
        "{err}"
    );
    let err = plot::plot(&parse_args(&[&dir, "--value-map", "--term"]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("leave out --term"), "{err}");
    let err = plot::plot(&parse_args(&[&dir, &dir, "--value-map", "-o", &png]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("one run directory"), "{err}");
    std::fs::write(
        run.join("value_map.jsonl"),
        "{\"epoch\": 0, \"rows\": 0}\n{\"epoch\"",
    )
    .unwrap();
    let err = plot::plot(&parse_args(&[&dir, "--value-map", "-o", &png]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("value_map.jsonl:1:"), "{err}");
    assert_eq!(
        std::fs::read_dir(out.path()).unwrap().count(),
        1,
        "only the run directory"
    );

    // Through the binary: a non-zero exit, the message, no panic or backtrace.
    let exe = binary().expect("cargo builds the spinup-tutor binary for integration tests");
    let missing = out.path().join("nothing_here").display().to_string();
    let o = std::process::Command::new(exe)
        .args(["plot", &missing, "--value-map"])
        .env("RUST_BACKTRACE", "1")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(stderr.contains("is not a directory"), "{stderr}");
    assert!(
        !stderr.contains("panicked") && !stderr.contains("backtrace"),
        "{stderr}"
    );
}

/// Value and policy iteration take no environment steps: their default chart is the max
/// Bellman residual per sweep (or iteration), on a log scale with labels at whole decades, in
/// the file and in the terminal; `--logy` asks for a log scale elsewhere and refuses negative
/// values.
#[test]
fn planning_runs_plot_their_residual_on_a_log_scale() {
    use spinup::algos::policy_iteration::{policy_iteration, PolicyIterationConfig};
    use spinup::algos::value_iteration::{value_iteration, ValueIterationConfig};
    use spinup::algos::{Exec, RunOptions};

    let tmp = tempfile::tempdir().unwrap();
    let env_fn =
        || -> anyhow::Result<Box<dyn spinup::env::Env>> { Ok(spinup::env::make("FrozenLake-v1")?) };
    let vi = tmp.path().join("vi/vi_s0");
    value_iteration(
        &env_fn,
        &ValueIterationConfig::default(),
        RunOptions::quiet(Some(&vi), "vi"),
        &Exec::default(),
    )
    .unwrap();
    let svg = tmp.path().join("vi.svg");
    let dir = format!("{}/", tmp.path().join("vi").display());
    let args = parse_args(&[&dir, "-o", &svg.display().to_string()]);
    plot::plot(&args).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(text.contains("MaxResidual (log scale)"), "no log title");
    // SVG text elements hold their text on a line of its own.
    let label = |s: &str| text.contains(&format!(">\n{s}\n</text>"));
    assert!(label("Sweep"), "x axis is the sweep");
    // The residual falls from about 1 to below 1e-8 (the tolerance): decade labels only.
    assert!(
        label("1e-8") && label("1e-5") && label("0.01") && label("1"),
        "{text}"
    );
    assert!(!label("0.5") && !label("5e-5"), "a label between decades");

    let pi = tmp.path().join("pi/pi_s0");
    policy_iteration(
        &env_fn,
        &PolicyIterationConfig::default(),
        RunOptions::quiet(Some(&pi), "pi"),
        &Exec::default(),
    )
    .unwrap();
    let dir = format!("{}/", tmp.path().join("pi").display());
    let mut args = parse_args(&[&dir, "--term"]);
    args.output = Some(tmp.path().join("pi.png"));
    plot::plot(&args).unwrap();
    assert!(tmp.path().join("pi.png").exists());

    // Elsewhere a log scale is asked for, and refused for a column that goes negative.
    let ppo = format!("{}/", fixtures().join("tutor_runs").display());
    let out = tmp.path().join("lossv.svg");
    let args = parse_args(&[
        &ppo,
        "-y",
        "LossV",
        "--logy",
        "-o",
        &out.display().to_string(),
    ]);
    plot::plot(&args).unwrap();
    assert!(std::fs::read_to_string(&out)
        .unwrap()
        .contains("LossV (log scale)"));
    let args = parse_args(&[
        &ppo,
        "-y",
        "LossPi",
        "--logy",
        "-o",
        &out.display().to_string(),
    ]);
    let err = plot::plot(&args).unwrap_err().to_string();
    assert!(
        err.contains("--logy needs positive values") && err.contains("LossPi"),
        "{err}"
    );
}
