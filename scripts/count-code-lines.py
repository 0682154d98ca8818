#!/usr/bin/env python3
"""Code lines of each algorithm file beside Spinning Up's (issue #13's target: at most twice).

A code line is a line that is not blank and not only a comment: `//`, `///` and `//!` lines are
left out (as blank lines, comments and docstrings are in Spinning Up's counts), and so is
everything from a `#[cfg(test)]` item on (tests belong in src/algos/tests/).

    python3 scripts/count-code-lines.py          # prints the table (Markdown)
    python3 scripts/count-code-lines.py --check  # exit 1 when a file is over its target
"""

import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# Spinning Up's code lines (PyTorch files; TRPO from the TF1 file), as issue #13 gives them.
SPINNING_UP = {"vpg": 159, "trpo": 188, "ppo": 171, "ddpg": 152, "td3": 169, "sac": 169}


def code_lines(path):
    n = 0
    with open(path, encoding="utf-8") as f:
        for line in f:
            s = line.strip()
            if s.startswith("#[cfg(test)]"):
                break
            if not s or s.startswith("//"):
                continue
            n += 1
    return n


def main():
    rows, over = [], []
    for algo, theirs in SPINNING_UP.items():
        ours = code_lines(os.path.join(ROOT, "src", "algos", f"{algo}.rs"))
        rows.append((algo, ours, theirs))
        if ours > 2 * theirs:
            over.append(algo)
    print("| File | Code lines here | Spinning Up's | Target (2x) |")
    print("| --- | --- | --- | --- |")
    for algo, ours, theirs in rows:
        print(f"| `src/algos/{algo}.rs` | {ours} | {theirs} | {2 * theirs} |")
    if "--check" in sys.argv and over:
        print(f"over the target: {', '.join(over)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
