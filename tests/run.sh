#!/usr/bin/env bash
# Every test of the project, from a fresh clone: formatting and lints, the cross-build
# tools and Wine (packaging/setup-cross.sh --wine), the PythonFMU hand model, packaging of
# every FMU (linux64, win64, darwin64) and SSP system into dist/, the Python package, the
# Rust unit/property/fuzz/concurrency/no-allocation tests, then the pytest suite on the
# packaged files (FMPy, libcosim, PythonFMU, conformance, documentation, experiment files,
# the static checks of every platform's binaries and the win64 runs under Wine, the Python
# package and its parameter studies on Dask), and the conformance table.
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/venv.sh
echo "==> cargo fmt --check"
cargo fmt --all --check
echo "==> cargo clippy -D warnings"
cargo clippy --workspace --all-targets --release -q -- -D warnings
echo "==> cross-build tools and Wine (packaging/setup-cross.sh --wine)"
bash packaging/setup-cross.sh --wine
echo "==> HandMechanics.fmu (PythonFMU: the other exporter's hand for SmaWireHand.ssp)"
"$PYTHON" tests/foreign/build_mechanics.py target/foreign
echo "==> packaging (dist/*.fmu with linux64 (glibc 2.17), win64 and darwin64 binaries; dist/*.ssp)"
cargo run --release -p packaging -- build --extra-fmu target/foreign/HandMechanics.fmu
echo "==> Python package of the master (maturin develop --release into .venv)"
VIRTUAL_ENV="$PWD/.venv" "$PWD/.venv/bin/maturin" develop --release -q -m python/Cargo.toml
echo "==> cargo test (fuzzing: ${SMAFMU_FUZZ_SECONDS:-60} s per FMU)"
cargo test --workspace --release -q
echo "==> FMPy / libcosim tests"
rm -rf target/conformance/python
"$PYTHON" -m pytest tests -q -p no:cacheprovider --junitxml=target/conformance/pytest.xml
echo "==> conformance table (target/conformance/TABLE.md)"
"$PYTHON" tests/conformance_table.py
