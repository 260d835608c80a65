#!/usr/bin/env bash
# Every test of the project, from a fresh clone: formatting and lints, the Rust unit and
# property tests, packaging of both FMUs, then the FMPy tests on the packaged .fmu files.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/venv.sh
echo "==> cargo fmt --check"
cargo fmt --all --check
echo "==> cargo clippy -D warnings"
cargo clippy --workspace --all-targets --release -q -- -D warnings
echo "==> cargo test"
cargo test --workspace --release -q
echo "==> packaging"
cargo run --release -q -p packaging -- build
echo "==> FMPy tests"
"$PYTHON" -m pytest tests -q -p no:cacheprovider
