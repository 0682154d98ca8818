#!/usr/bin/env bash
# The whole test suite, as the README gives it: prepares the project's Python environment for
# the Gymnasium bridge tests (a git-ignored .venv with gymnasium[mujoco]; quick when present),
# then runs every test of the workspace in release mode (the learning tests need optimised code).
#
# If the Python environment cannot be made, the suite stops here with exit code 1: a green run
# must show that the bridge works. To test the native-only tutor on purpose, outside CI:
#   SPINUP_TUTOR_NATIVE_ONLY=1 scripts/test-all.sh
# (no .venv is made; the Gymnasium, MuJoCo and MPI tests then print "skipping: ..." notes).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

if [ "${SPINUP_TUTOR_NATIVE_ONLY:-}" = 1 ]; then
    if [ -n "${CI:-}" ]; then
        echo "test-all: SPINUP_TUTOR_NATIVE_ONLY=1 is not allowed in CI, which must test the Gymnasium bridge" >&2
        exit 1
    fi
    if [ -e "$root/.venv" ]; then
        echo "test-all: SPINUP_TUTOR_NATIVE_ONLY=1, but $root/.venv exists, so the Python side is wanted;" >&2
        echo "test-all: remove .venv to test the native-only tutor, or unset SPINUP_TUTOR_NATIVE_ONLY" >&2
        exit 1
    fi
    echo "test-all: native-only run (SPINUP_TUTOR_NATIVE_ONLY=1): the Gymnasium, MuJoCo and MPI tests will be skipped"
elif ! bash scripts/setup-python.sh; then
    echo "test-all: could not prepare .venv (above: why), so the Gymnasium bridge cannot be tested." >&2
    echo "test-all: fix the Python setup, or run 'SPINUP_TUTOR_NATIVE_ONLY=1 scripts/test-all.sh' to test the native-only tutor" >&2
    exit 1
fi
cargo test --workspace --release "$@"
