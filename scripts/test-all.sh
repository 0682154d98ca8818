#!/usr/bin/env bash
# The whole test suite, as the README gives it: prepares the project's Python environment for
# the Gymnasium bridge tests (a git-ignored .venv with gymnasium[mujoco]; quick when present),
# then runs every test of the workspace in release mode (the learning tests need optimised code).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
if ! bash scripts/setup-python.sh; then
    echo "test-all: could not prepare .venv; the Gymnasium bridge tests will be skipped with a note" >&2
fi
cargo test --workspace --release "$@"
