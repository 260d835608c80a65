#!/usr/bin/env bash
# A parameter study from a fresh clone: prepare .venv (tests/venv.sh), build and install
# the Python package of the master into it (maturin, release profile), then run
# `python -m smafmu.sweep "$@"`. packaging/main.sh runs Exp. f with it.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/venv.sh
VIRTUAL_ENV="$PWD/.venv" "$PWD/.venv/bin/maturin" develop --release -q -m python/Cargo.toml
exec "$PYTHON" -m smafmu.sweep "$@"
