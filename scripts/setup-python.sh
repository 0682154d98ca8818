#!/usr/bin/env bash
# Make the project's Python environment for the Gymnasium bridge: a virtualenv at .venv in the
# workspace root (git-ignored) with `gymnasium[mujoco]`. The tutor uses it automatically
# (unless another virtualenv is active), and so do the bridge tests.
#
#   scripts/setup-python.sh          # create or complete .venv; quick when it is ready
#
# The virtualenv is made from the Python the tutor is built with: $PYO3_PYTHON if set, else
# `python3` on PATH (pyo3's own choice when no virtualenv is active). It must be the same
# Python version as the build, otherwise the tutor ignores it.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
python="${PYO3_PYTHON:-python3}"
packages="gymnasium[mujoco]"

if ! command -v "$python" >/dev/null 2>&1; then
    echo "setup-python: no '$python' found. Install Python 3 (e.g. apt-get install python3 python3-venv)," >&2
    echo "or point PYO3_PYTHON at an interpreter." >&2
    exit 1
fi
want="$("$python" -c 'import sys; print("%d.%d" % sys.version_info[:2])')"

if [ -x "$venv/bin/python" ]; then
    have="$("$venv/bin/python" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || echo broken)"
    if [ "$have" != "$want" ]; then
        echo "setup-python: $venv is Python $have, the build uses Python $want: recreating it"
        "$python" -m venv --clear "$venv"
    elif "$venv/bin/python" -c "import gymnasium, mujoco" >/dev/null 2>&1; then
        echo "setup-python: $venv is ready (Python $have, gymnasium and mujoco installed)"
        exit 0
    fi
else
    echo "setup-python: creating $venv with $("$python" -c 'import sys; print(sys.executable)') (Python $want)"
    if ! "$python" -m venv "$venv"; then
        echo "setup-python: '$python -m venv' failed; on Debian/Ubuntu: apt-get install python3-venv" >&2
        exit 1
    fi
fi

echo "setup-python: installing $packages into $venv"
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check "$packages"
"$venv/bin/python" -c "import gymnasium, mujoco; print('setup-python: gymnasium', gymnasium.__version__, '/ mujoco', mujoco.__version__)"
