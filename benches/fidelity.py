"""Fidelity benchmark (issue #16): does this project's algorithm learn as well as a PyTorch
reference of Spinning Up's shape, over many seeds?

For each case it runs `spinup-tutor run ALGO ...` (our side) and
`benches/reference/spinup_torch.py ALGO ...` (the reference) on the same env and seeds, then
reports per case and side the mean and 95% bootstrap interval (10,000 resamples of the seeds,
fixed generator) of
  - the area under the learning curve: the mean over epochs of AverageEpRet (on-policy) or
    AverageTestEpRet (off-policy), and
  - the final return: the mean of the same column over the last max(1, E // 4) epochs,
whether the two sides' intervals overlap, and flags a case whose final-return interval on our
side lies wholly below the reference's.

Runs whose progress.txt is complete (all epochs, same settings) are skipped, so an interrupted
benchmark resumes where it stopped; `--no-run` only reports what is on disk.

  .venv/bin/python benches/fidelity.py -j 2 --report fidelity.md          # everything, 10 seeds
  .venv/bin/python benches/fidelity.py --cases ppo-cartpole --seeds 0 1 --epochs 2 \
      --steps_per_epoch 1000                                              # a smoke run
"""

import argparse
import concurrent.futures
import datetime
import json
import math
import os
import platform
import shlex
import subprocess
import sys
import threading

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REF_SCRIPT = os.path.join(ROOT, "benches", "reference", "spinup_torch.py")
TEST_START_SEED = 1000000
BOOT_RESAMPLES = 10000
BOOT_SEED = 20261217

# name, algo, env (both sides), epochs, steps_per_epoch
CASES = [
    ("ppo-cartpole", "ppo", "CartPole-v1", 20, 4000),
    ("ppo-invpend", "ppo", "InvertedPendulum-v5", 20, 4000),
    ("vpg-cartpole", "vpg", "CartPole-v1", 20, 4000),
    ("td3-pendulum", "td3", "Pendulum-v1", 5, 4000),
    ("sac-pendulum", "sac", "Pendulum-v1", 5, 4000),
    ("ddpg-pendulum", "ddpg", "Pendulum-v1", 5, 4000),
]
OFF_POLICY = ("ddpg", "td3", "sac")


# ----------------------------------------------------------------------------------------------
# Statistics (tested by benches/fidelity_selftest.py)


def metric_column(algo):
    return "AverageTestEpRet" if algo in OFF_POLICY else "AverageEpRet"


def auc(curve):
    """Area under the learning curve, as the mean return over the epochs."""
    c = np.asarray(curve, dtype=np.float64)
    if c.size == 0:
        raise ValueError("auc of an empty learning curve")
    return float(c.mean())


def final_return(curve):
    """Mean return over the last max(1, E // 4) of the E epochs."""
    c = np.asarray(curve, dtype=np.float64)
    if c.size == 0:
        raise ValueError("final return of an empty learning curve")
    k = max(1, c.size // 4)
    return float(c[-k:].mean())


def bootstrap_ci(xs, resamples=BOOT_RESAMPLES, level=0.95, seed=BOOT_SEED):
    """(mean, low, high): the sample mean and the percentile bootstrap interval of the mean,
    from `resamples` resamples with replacement drawn by a generator with a fixed seed."""
    x = np.asarray(xs, dtype=np.float64)
    if x.size == 0:
        raise ValueError("bootstrap interval of no values")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"bootstrap interval of non-finite values: {x.tolist()}")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, x.size, size=(resamples, x.size))
    means = x[idx].mean(axis=1)
    tail = (1.0 - level) / 2.0 * 100.0
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return float(x.mean()), float(lo), float(hi)


def overlap(a, b):
    """Whether the intervals (_, lo, hi) a and b share at least one point."""
    return a[1] <= b[2] and b[1] <= a[2]


def wholly_below(a, b):
    """Whether interval a lies entirely below interval b."""
    return a[2] < b[1]


def summarise(curves_ours, curves_ref):
    """Per side: AUC and final-return intervals (None for a side without runs); and the
    comparisons where both sides have runs."""
    out = {}
    for side, curves in (("ours", curves_ours), ("ref", curves_ref)):
        if curves:
            out[side] = dict(
                n=len(curves),
                auc=bootstrap_ci([auc(c) for c in curves]),
                final=bootstrap_ci([final_return(c) for c in curves]),
                finals=[final_return(c) for c in curves],
            )
        else:
            out[side] = None
    if out["ours"] and out["ref"]:
        o, r = out["ours"], out["ref"]
        out["auc_overlap"] = overlap(o["auc"], r["auc"])
        out["final_overlap"] = overlap(o["final"], r["final"])
        out["flag"] = wholly_below(o["final"], r["final"])
    return out


# ----------------------------------------------------------------------------------------------
# Runs on disk


def read_progress(path):
    """Columns of a tab-separated progress.txt as {name: [float]}; None if missing or empty."""
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        lines = [ln.rstrip("\n") for ln in f if ln.strip()]
    if not lines:
        return None
    head = lines[0].split("\t")
    cols = {h: [] for h in head}
    for ln in lines[1:]:
        cells = ln.split("\t")
        if len(cells) != len(head):
            break  # a row cut off by an interrupted write
        for h, v in zip(head, cells):
            try:
                cols[h].append(float(v))
            except ValueError:
                cols[h].append(float("nan"))
    return cols


def run_dir(data_dir, side, case, seed):
    return os.path.join(data_dir, side, case, f"{case}_s{seed}")


def side_dir(args, side, case, env, seed):
    """Where one side's run of CASE with SEED goes (ours under ours_name)."""
    if side == "ours":
        name = ours_name(case, args.ours_env_map.get(case, env))
        return os.path.join(args.data_dir, "ours", name, f"{name}_s{seed}")
    return run_dir(args.data_dir, side, case, seed)


def ours_name(case, env):
    """Our side's experiment name: the case, or for another env than the case's own (see
    --ours-env) the case with that env, so that runs on different envs never count as each
    other's."""
    case_env = next(c[2] for c in CASES if c[0] == case)
    if env == case_env:
        return case
    return f"{case}__{env.replace(':', '-').replace('/', '-')}"


def complete_curve(rdir, algo, epochs, spe, seed, test_start_seed=None):
    """The run's learning curve if it finished all epochs with these settings, else None."""
    try:
        with open(os.path.join(rdir, "config.json")) as f:
            cfg = json.load(f)
    except (OSError, ValueError):
        return None
    if (cfg.get("epochs"), cfg.get("steps_per_epoch"), cfg.get("seed")) != (epochs, spe, seed):
        return None
    if cfg.get("test_start_seed") != test_start_seed:
        return None
    cols = read_progress(os.path.join(rdir, "progress.txt"))
    col = metric_column(algo)
    if not cols or col not in cols or len(cols[col]) < epochs:
        return None
    curve = cols[col][:epochs]
    if not all(math.isfinite(v) for v in curve):
        return None
    return curve


# ----------------------------------------------------------------------------------------------
# Commands


def ours_supports_test_seed(binary, algo, cache={}):
    if algo not in cache:
        try:
            h = subprocess.run([binary, "run", algo, "--help"], capture_output=True, text=True,
                               timeout=60)
            cache[algo] = "test_start_seed" in h.stdout + h.stderr
        except (OSError, subprocess.TimeoutExpired):
            cache[algo] = False
    return cache[algo]


def expected_test_seed(args, side, algo):
    """The test_start_seed a run's config.json must hold to count for this benchmark."""
    if algo not in OFF_POLICY:
        return None
    if side == "ref" or ours_supports_test_seed(args.bin, algo):
        return TEST_START_SEED
    return None


def ours_command(args, case, algo, env, epochs, spe, seed):
    cmd = [args.bin, "run", algo, "--env", env, "--epochs", str(epochs),
           "--steps_per_epoch", str(spe), "--seed", str(seed),
           "--data_dir", os.path.join(args.data_dir, "ours"), "--exp_name", ours_name(case, env)]
    if algo in OFF_POLICY and ours_supports_test_seed(args.bin, algo):
        cmd += ["--test_start_seed", str(TEST_START_SEED)]
    return cmd


def ref_command(args, case, algo, env, epochs, spe, seed):
    cmd = [args.python, REF_SCRIPT, algo, "--env", env, "--epochs", str(epochs),
           "--steps_per_epoch", str(spe), "--seed", str(seed),
           "--out", run_dir(args.data_dir, "ref", case, seed)]
    if algo in OFF_POLICY:
        cmd += ["--test_start_seed", str(TEST_START_SEED)]
    return cmd


def show(cmd):
    return " ".join(shlex.quote(c) for c in cmd)


_print_lock = threading.Lock()


def say(msg):
    with _print_lock:
        print(msg, flush=True)


def execute(job):
    side, case, seed, cmd, logs, overwrite = job
    if overwrite:
        cmd = cmd + ["--overwrite"]
    os.makedirs(logs, exist_ok=True)
    log_path = os.path.join(logs, f"{side}_{case}_s{seed}.log")
    say(f"start {side} {case} seed {seed}: {show(cmd)}")
    with open(log_path, "w") as log:
        try:
            rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT).returncode
        except OSError as e:
            log.write(f"could not start: {e}\n")
            rc = -1
    if rc != 0:
        with open(log_path) as f:
            tail = f.read()[-1500:]
        say(f"FAILED {side} {case} seed {seed} (exit {rc}); log {log_path}:\n{tail}")
    else:
        say(f"done  {side} {case} seed {seed}")
    return rc


# ----------------------------------------------------------------------------------------------
# Report


def machine():
    model, cpus = platform.processor() or platform.machine(), os.cpu_count()
    flags = ""
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for ln in out.splitlines():
            k, _, v = ln.partition(":")
            if k.strip() == "Model name":
                model = v.strip()
            elif k.strip() == "CPU(s)":
                cpus = v.strip()
            elif k.strip() == "Flags":
                fl = v.split()
                flags = "AVX-512" if "avx512f" in fl else "AVX2" if "avx2" in fl else "no AVX2"
    except (OSError, subprocess.TimeoutExpired):
        pass
    return f"{model}, {cpus} cores" + (f", {flags}" if flags else "")


def fmt_ci(s, key):
    if s is None:
        return "-"
    m, lo, hi = s[key]
    return f"{m:.1f} [{lo:.1f}, {hi:.1f}]"


def yes_no(v):
    return "-" if v is None else ("yes" if v else "no")


def versions(args, cases):
    """Our binary's --version and the reference's torch and gymnasium versions (from a run)."""
    parts = []
    try:
        v = subprocess.run([args.bin, "--version"], capture_output=True, text=True, timeout=30)
        if v.returncode == 0 and v.stdout.strip():
            parts.append(v.stdout.strip())
    except (OSError, subprocess.TimeoutExpired):
        pass
    for case, *_ in cases:
        for seed in args.seeds:
            try:
                rdir = run_dir(args.data_dir, "ref", case, seed)
                with open(os.path.join(rdir, "config.json")) as f:
                    cfg = json.load(f)
                return ", ".join(parts + [f"reference torch {cfg['torch']}, "
                                          f"gymnasium {cfg['gymnasium']}"])
            except (OSError, ValueError, KeyError):
                continue
    return ", ".join(parts) or "unknown"


def report(args, cases, results, notes):
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    L = ["# Fidelity report", "",
         f"Date: {now}. Machine: {machine()}. Seeds: {' '.join(map(str, args.seeds))}. "
         f"Versions: {versions(args, cases)}.",
         "",
         "AUC: mean over the epochs of AverageEpRet (on-policy) or AverageTestEpRet "
         "(off-policy). Final: mean of the last max(1, E // 4) epochs. Each cell: mean over "
         f"seeds [95% bootstrap interval, {BOOT_RESAMPLES} resamples]. Flag: our final-return "
         "interval lies wholly below the reference's.", "",
         "| Case | Algo | Env | E x steps | Seeds ours / ref | AUC ours | AUC ref | AUC overlap "
         "| Final ours | Final ref | Final overlap | Flag |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for (case, algo, env, epochs, spe), r in zip(cases, results):
        o, f = r["ours"], r["ref"]
        flag = r.get("flag")
        L.append(f"| {case} | {algo} | {env} | {epochs} x {spe} | {o['n'] if o else 0} / "
                 f"{f['n'] if f else 0} | {fmt_ci(o, 'auc')} | {fmt_ci(f, 'auc')} | "
                 f"{yes_no(r.get('auc_overlap'))} | {fmt_ci(o, 'final')} | {fmt_ci(f, 'final')} | "
                 f"{yes_no(r.get('final_overlap'))} | "
                 f"{'**below**' if flag else ('-' if flag is None else 'ok')} |")
    L += ["", "Final return per seed (in seed order, missing runs left out):", ""]
    for (case, *_), r in zip(cases, results):
        for side in ("ours", "ref"):
            if r[side]:
                L.append(f"- {case} {side}: " + ", ".join(f"{v:.1f}" for v in r[side]["finals"]))
    L += ["", "Commands (SEED is each seed in turn):", "", "```",
          show([sys.executable] + sys.argv)]
    for case, algo, env, epochs, spe in cases:
        if args.side in ("ours", "both"):
            L.append(show(ours_command(args, case, algo, args.ours_env_map.get(case, env), epochs, spe, "SEED")))
        if args.side in ("ref", "both"):
            L.append(show(ref_command(args, case, algo, env, epochs, spe, "SEED")))
    L += ["```"]
    if notes:
        L += ["", "Notes:", ""] + [f"- {n}" for n in notes]
    return "\n".join(L) + "\n"


# ----------------------------------------------------------------------------------------------


def parse_args(argv):
    names = [c[0] for c in CASES]
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", nargs="+", default=names, metavar="CASE",
                   help=f"cases to run (default all): {', '.join(names)}")
    p.add_argument("--seeds", nargs="+", type=int, default=list(range(10)))
    p.add_argument("--epochs", type=int, help="override every case's epochs (smoke runs)")
    p.add_argument("--steps_per_epoch", type=int, help="override every case's steps per epoch")
    p.add_argument("--side", choices=["ours", "ref", "both"], default="both")
    p.add_argument("-j", "--jobs", type=int, default=1, help="runs at once (default 1)")
    p.add_argument("--data_dir", default=os.path.join(ROOT, "data", "fidelity"),
                   help="where the runs go (default data/fidelity)")
    p.add_argument("--bin", default=os.path.join(ROOT, "target", "release", "spinup-tutor"),
                   help="the spinup-tutor binary (default target/release/spinup-tutor)")
    p.add_argument("--python", default=sys.executable,
                   help="Python with torch and gymnasium for the reference (default this one)")
    p.add_argument("--ours-env", action="append", default=[], metavar="CASE=ENV",
                   help="our side's env for CASE, e.g. ppo-invpend=InvertedPendulum-rs-v0")
    p.add_argument("--report", metavar="FILE", help="also write the Markdown report here")
    p.add_argument("--no-run", action="store_true", help="report the runs on disk, run nothing")
    a = p.parse_args(argv)
    unknown = [c for c in a.cases if c not in names]
    if unknown:
        p.error(f"unknown case(s) {', '.join(unknown)}; choose from {', '.join(names)}")
    if a.jobs < 1:
        p.error("-j must be at least 1")
    for v, flag in ((a.epochs, "--epochs"), (a.steps_per_epoch, "--steps_per_epoch")):
        if v is not None and v < 1:
            p.error(f"{flag} must be at least 1")
    if len(set(a.seeds)) != len(a.seeds) or min(a.seeds) < 0:
        p.error("--seeds must be distinct non-negative integers")
    a.ours_env_map = {}
    for item in a.ours_env:
        case, eq, env = item.partition("=")
        if not eq or case not in names or not env:
            p.error(f"--ours-env wants CASE=ENV with CASE one of {', '.join(names)}, got {item!r}")
        a.ours_env_map[case] = env
    # Off-policy agents are tested from fixed start states, reset(seed=1000000 + j). A native
    # environment draws its start state from its own generator, so the same seed gives another
    # state than Gymnasium's: our side runs Gymnasium's env through the bridge (gym:ID) so that
    # both sides are tested from the very same states. (On native Pendulum-v1 our TD3 scores
    # about -190 on its ten fixed states, on Gymnasium's ten -143, like the reference.)
    for case, algo, env, *_ in CASES:
        if algo in OFF_POLICY:
            a.ours_env_map.setdefault(case, "gym:" + env)
    a.data_dir = os.path.abspath(a.data_dir)
    a.bin = os.path.abspath(a.bin)
    if not a.no_run and a.side in ("ours", "both") and not os.access(a.bin, os.X_OK):
        p.error(f"no spinup-tutor binary at {a.bin}: run `cargo build --release` or pass --bin")
    if not a.no_run and a.side in ("ref", "both"):
        probe = subprocess.run([a.python, "-c", "import torch, gymnasium, scipy"],
                               capture_output=True, text=True)
        if probe.returncode != 0:
            p.error(f"{a.python} cannot import torch, gymnasium and scipy "
                    f"({probe.stderr.strip().splitlines()[-1:]}); pass --python "
                    "with a Python that has them (e.g. .venv/bin/python)")
    return a


def main(argv):
    args = parse_args(argv)
    cases = []
    for name, algo, env, epochs, spe in CASES:
        if name in args.cases:
            cases.append((name, algo, env, args.epochs or epochs, args.steps_per_epoch or spe))
    sides = ["ours", "ref"] if args.side == "both" else [args.side]
    notes = []
    if any(c[1] in OFF_POLICY for c in cases) and "ref" in sides:
        notes.append(f"The reference's off-policy test episode j starts from "
                     f"reset(seed={TEST_START_SEED} + j) in every epoch.")
    for case, algo, *_ in cases:
        if algo in OFF_POLICY and "ours" in sides and os.access(args.bin, os.X_OK):
            if ours_supports_test_seed(args.bin, algo):
                notes.append(f"{case}: our side's test episodes start from the same fixed states "
                             f"(--test_start_seed {TEST_START_SEED}).")
            else:
                notes.append(f"{case}: our side's test start states are NOT fixed (`run {algo} "
                             "--help` has no test_start_seed yet): its test env is seeded once "
                             "with seed + 10000, so test-state luck is not ruled out on our side.")
    for case, algo, env, *_ in cases:
        ours_env = args.ours_env_map.get(case, env)
        if ours_env != env and "ours" in sides:
            why = (" (Gymnasium's own, so that the fixed test start states are the reference's)"
                   if ours_env == "gym:" + env else "")
            notes.append(f"{case}: our side runs {ours_env}{why}.")
    for n in notes:
        say("note: " + n)

    jobs, checks = [], []
    for case, algo, env, epochs, spe in cases:
        for side in sides:
            for seed in args.seeds:
                rdir = side_dir(args, side, case, env, seed)
                tss = expected_test_seed(args, side, algo)
                if complete_curve(rdir, algo, epochs, spe, seed, tss) is not None:
                    continue
                if side == "ours":
                    cmd = ours_command(args, case, algo, args.ours_env_map.get(case, env),
                                       epochs, spe, seed)
                else:
                    cmd = ref_command(args, case, algo, env, epochs, spe, seed)
                logs = os.path.join(args.data_dir, "logs")
                jobs.append((side, case, seed, cmd, logs, side == "ours" and os.path.exists(rdir)))
                checks.append((rdir, algo, epochs, spe, seed, tss))
    failed = 0
    if jobs and not args.no_run:
        say(f"{len(jobs)} run(s) to do, {args.jobs} at a time; logs in "
            f"{os.path.join(args.data_dir, 'logs')}")
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            rcs = list(pool.map(execute, jobs))
        failed = sum(rc != 0 for rc in rcs)
        for rc, job, check in zip(rcs, jobs, checks):
            if rc == 0 and complete_curve(*check) is None:
                failed += 1
                say(f"error: {job[0]} {job[1]} seed {job[2]} finished but its run in {check[0]} "
                    "does not count: config.json or progress.txt lacks the epochs, steps, seed "
                    f"or test_start_seed ({check[5]}) asked for, or a return is not finite")
    elif jobs:
        say(f"{len(jobs)} run(s) missing or incomplete (not run: --no-run)")

    results = []
    for case, algo, env, epochs, spe in cases:
        curves = {}
        for side in ("ours", "ref"):
            curves[side] = []
            for seed in args.seeds:
                c = complete_curve(side_dir(args, side, case, env, seed), algo, epochs, spe,
                                   seed, expected_test_seed(args, side, algo))
                if c is not None:
                    curves[side].append(c)
        results.append(summarise(curves["ours"], curves["ref"]))
    text = report(args, cases, results, notes)
    print(text)
    if args.report:
        with open(args.report, "w") as f:
            f.write(text)
        say(f"report written to {args.report}")
    if failed:
        say(f"error: {failed} run(s) failed; see the logs above. Rerun the same command to retry "
            "them (complete runs are kept).")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
