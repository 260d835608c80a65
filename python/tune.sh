#!/usr/bin/env bash
# A tuning from a fresh clone: prepare .venv (tests/venv.sh), build and install the Python
# package of the master into it (maturin, release profile), then run
# `python -m smafmu.tune "$@"` (what `smafmu tune` runs). packaging/main.sh tunes the heavy
# finger with it.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/venv.sh
VIRTUAL_ENV="$PWD/.venv" "$PWD/.venv/bin/maturin" develop --release -q -m python/Cargo.toml
exec "$PYTHON" -m smafmu.tune "$@"
