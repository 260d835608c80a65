#!/usr/bin/env bash
# Every test of the project, from a fresh clone: formatting and lints, the cross-build
# tools and Wine (packaging/setup-cross.sh --wine), the PythonFMU hand model, packaging of
# every FMU (linux64, win64, darwin64) and SSP system into dist/, the Python package, the
# Rust unit/property/fuzz/concurrency/no-allocation tests, then the pytest suite on the
# packaged files (FMPy, libcosim, PythonFMU, conformance, documentation, experiment files,
# the static checks of every platform's binaries and the win64 runs under Wine, the Python
# package and its parameter studies on Dask), and the conformance table.
#
#   bash tests/run.sh           everything (what CI runs)
#   bash tests/run.sh --quick   the developer loop: this machine's binaries only, no lints,
#                               5 s of fuzzing per FMU, the pytest tests not marked slow
#                               (no Wine, no other platforms' binaries, no Dask sweeps)
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
case "${1:-}" in
  "") ;;
  --quick) quick=1 ;;
  *) echo "usage: bash tests/run.sh [--quick]" >&2; exit 2 ;;
esac
source tests/venv.sh
t_all=$SECONDS
t_stage=$SECONDS
stage() {  # the previous stage's time, then the next stage's name
  if [ -n "${current:-}" ]; then echo "    ($current: $((SECONDS - t_stage)) s)"; fi
  current="$1"
  t_stage=$SECONDS
  echo "==> $1"
}
if [ $quick = 0 ]; then
  stage "cargo fmt --check"
  cargo fmt --all --check
  stage "cargo clippy -D warnings"
  cargo clippy --workspace --all-targets --release -q -- -D warnings
  stage "cross-build tools and Wine (packaging/setup-cross.sh --wine)"
  bash packaging/setup-cross.sh --wine
fi
stage "HandMechanics.fmu (PythonFMU: the other exporter's hand for SmaWireHand.ssp)"
"$PYTHON" tests/foreign/build_mechanics.py target/foreign
if [ $quick = 0 ]; then
  stage "packaging (dist/*.fmu with linux64 (glibc 2.17), win64 and darwin64 binaries; dist/*.ssp)"
  cargo run --release -q -p packaging -- build --extra-fmu target/foreign/HandMechanics.fmu
else
  stage "packaging, this machine's binaries only (dist/*.fmu, dist/*.ssp)"
  cargo run --release -q -p packaging -- build --host-only --extra-fmu target/foreign/HandMechanics.fmu
fi
stage "Python package of the master (maturin develop --release into .venv)"
# its pip lists every requirement already satisfied: the log is shown only on a failure
VIRTUAL_ENV="$PWD/.venv" "$PWD/.venv/bin/maturin" develop --release -q -m python/Cargo.toml \
  > target/maturin.log 2>&1 || { cat target/maturin.log; exit 1; }
if [ $quick = 1 ]; then
  export SMAFMU_FUZZ_SECONDS="${SMAFMU_FUZZ_SECONDS:-5}"
fi
stage "cargo test (fuzzing: ${SMAFMU_FUZZ_SECONDS:-60} s of CPU per FMU)"
cargo test --workspace --release -q
stage "FMPy / libcosim tests"
rm -rf target/conformance/python
if [ $quick = 0 ]; then
  "$PYTHON" -m pytest tests -q -p no:cacheprovider --junitxml=target/conformance/pytest.xml
  stage "conformance table (target/conformance/TABLE.md)"
  "$PYTHON" tests/conformance_table.py
else
  "$PYTHON" -m pytest tests -q -p no:cacheprovider -m "not slow"
fi
stage "done"
echo "==> all tests passed in $((SECONDS - t_all)) s$([ $quick = 1 ] && echo ' (quick loop)')"
