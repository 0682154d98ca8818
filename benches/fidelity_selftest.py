"""Checks of benches/fidelity.py's statistics and run bookkeeping, with plain asserts.

  .venv/bin/python benches/fidelity_selftest.py
"""

import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fidelity as fd  # noqa: E402


def close(a, b, tol=1e-9):
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def raises(fn, *args):
    try:
        fn(*args)
    except ValueError:
        return True
    return False


def test_auc_and_final():
    assert close(fd.auc([1, 2, 3, 4]), 2.5)
    assert close(fd.auc([-5.0]), -5.0)
    # E = 20: the last 5 epochs.
    curve = list(range(20))
    assert close(fd.final_return(curve), np.mean([15, 16, 17, 18, 19]))
    # E = 5: the last max(1, 5 // 4) = 1 epoch.
    assert close(fd.final_return([1, 2, 3, 4, 10]), 10.0)
    # E = 7: the last 1; E = 8: the last 2; E = 3: the last 1.
    assert close(fd.final_return([0] * 6 + [7]), 7.0)
    assert close(fd.final_return([0] * 6 + [4, 8]), 6.0)
    assert close(fd.final_return([9, 1, 2]), 2.0)
    assert raises(fd.auc, [])
    assert raises(fd.final_return, [])


def test_bootstrap_ci():
    # Constant data: the interval is the point.
    m, lo, hi = fd.bootstrap_ci([3.0] * 10)
    assert (m, lo, hi) == (3.0, 3.0, 3.0)
    # One value: the interval is that value.
    assert fd.bootstrap_ci([7.5]) == (7.5, 7.5, 7.5)
    # The mean is the sample mean; the interval holds it and lies within the data's range.
    x = [431.6, 493.6, 500.0, 482.0, 427.5, 478.6, 462.7, 476.1, 454.0, 497.8]
    m, lo, hi = fd.bootstrap_ci(x)
    assert close(m, np.mean(x))
    assert min(x) < lo < m < hi < max(x), (lo, m, hi)
    # Fixed generator: the same interval every call; another seed gives (slightly) another one.
    assert fd.bootstrap_ci(x) == (m, lo, hi)
    assert fd.bootstrap_ci(x, seed=1) != (m, lo, hi)
    # Its width is that of the normal approximation 2 * 1.96 * s / sqrt(n) (bootstrap uses the
    # plug-in s, ddof 0) within 15%.
    width = 2 * 1.96 * np.std(x) / np.sqrt(len(x))
    assert 0.85 * width < hi - lo < 1.15 * width, (hi - lo, width)
    # A wider level gives a wider interval.
    _, lo99, hi99 = fd.bootstrap_ci(x, level=0.99)
    assert lo99 < lo and hi99 > hi
    # Coverage: for normal samples of 10, the 95% interval holds the true mean in roughly 90-96%
    # of 400 draws (the percentile bootstrap is a little narrow at n = 10).
    rng = np.random.default_rng(0)
    hits = 0
    for i in range(400):
        _, a, b = fd.bootstrap_ci(rng.normal(5.0, 2.0, size=10), resamples=2000, seed=i)
        hits += a <= 5.0 <= b
    assert 0.86 * 400 <= hits <= 0.97 * 400, hits
    assert raises(fd.bootstrap_ci, [])
    assert raises(fd.bootstrap_ci, [1.0, float("nan")])


def test_overlap_and_below():
    a, b = (0, 1.0, 2.0), (0, 1.5, 3.0)
    assert fd.overlap(a, b) and fd.overlap(b, a)
    assert fd.overlap((0, 1.0, 2.0), (0, 2.0, 3.0))  # touching ends share a point
    assert not fd.overlap((0, 1.0, 2.0), (0, 2.1, 3.0))
    assert not fd.overlap((0, 2.1, 3.0), (0, 1.0, 2.0))
    assert fd.overlap((0, 0.0, 10.0), (0, 4.0, 5.0))  # one inside the other
    assert fd.wholly_below((0, 1.0, 2.0), (0, 2.1, 3.0))
    assert not fd.wholly_below((0, 2.1, 3.0), (0, 1.0, 2.0))
    assert not fd.wholly_below((0, 1.0, 2.0), (0, 2.0, 3.0))
    assert not fd.wholly_below((0, 1.0, 2.0), (0, 1.5, 3.0))


def test_summarise():
    low = [[100.0 + s] * 8 for s in range(10)]
    high = [[400.0 + s] * 8 for s in range(10)]
    r = fd.summarise(low, high)
    assert r["ours"]["n"] == 10 and r["ref"]["n"] == 10
    assert close(r["ours"]["auc"][0], 104.5) and close(r["ref"]["final"][0], 404.5)
    assert r["flag"] and not r["final_overlap"] and not r["auc_overlap"]
    # Ours above the reference: not flagged.
    r = fd.summarise(high, low)
    assert not r["flag"] and not r["final_overlap"]
    # The same curves on both sides: overlapping, not flagged.
    r = fd.summarise(high, high)
    assert r["final_overlap"] and r["auc_overlap"] and not r["flag"]
    # A curve that ends low but had a high area: final flags it, AUC need not.
    ours = [[500.0] * 6 + [0.0, 0.0] for _ in range(5)]
    ref = [[300.0] * 8 for _ in range(5)]
    r = fd.summarise(ours, ref)
    assert r["flag"] and not r["auc_overlap"] and r["ours"]["auc"][0] > r["ref"]["auc"][0]
    # One side missing: no comparison.
    r = fd.summarise([], high)
    assert r["ours"] is None and "flag" not in r


def write_run(d, cfg, header, rows):
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump(cfg, f)
    with open(os.path.join(d, "progress.txt"), "w") as f:
        f.write("\t".join(header) + "\n")
        for r in rows:
            f.write("\t".join(map(str, r)) + "\n")


def test_complete_curve():
    with tempfile.TemporaryDirectory() as tmp:
        d = os.path.join(tmp, "run")
        cfg = dict(epochs=3, steps_per_epoch=100, seed=2)
        write_run(d, cfg, ["Epoch", "AverageEpRet"], [[0, 10], [1, 20], [2, 30]])
        assert fd.complete_curve(d, "ppo", 3, 100, 2) == [10.0, 20.0, 30.0]
        # Other settings, or an off-policy algo wanting AverageTestEpRet: not this run.
        assert fd.complete_curve(d, "ppo", 4, 100, 2) is None
        assert fd.complete_curve(d, "ppo", 3, 200, 2) is None
        assert fd.complete_curve(d, "ppo", 3, 100, 3) is None
        assert fd.complete_curve(d, "td3", 3, 100, 2) is None
        # Interrupted: two of three rows, the last cut off mid-write.
        with open(os.path.join(d, "progress.txt"), "w") as f:
            f.write("Epoch\tAverageEpRet\n0\t10\n1\t20\n2")
        assert fd.complete_curve(d, "ppo", 3, 100, 2) is None
        # An off-policy run must hold the expected test_start_seed.
        header = ["Epoch", "AverageTestEpRet"]
        write_run(d, dict(cfg, test_start_seed=1000000), header, [[1, -900], [2, -300], [3, -150]])
        assert fd.complete_curve(d, "td3", 3, 100, 2, 1000000) == [-900.0, -300.0, -150.0]
        assert fd.complete_curve(d, "td3", 3, 100, 2, None) is None
        # A NaN return (an epoch without a finished episode) does not count as complete.
        write_run(d, cfg, ["Epoch", "AverageEpRet"], [[0, 10], [1, "nan"], [2, 30]])
        assert fd.complete_curve(d, "ppo", 3, 100, 2) is None
        assert fd.complete_curve(os.path.join(tmp, "none"), "ppo", 3, 100, 2) is None


def main():
    tests = [v for k, v in sorted(globals().items()) if k.startswith("test_")]
    for t in tests:
        t()
        print(f"ok {t.__name__}")
    print(f"{len(tests)} checks passed")


if __name__ == "__main__":
    main()
