#!/usr/bin/env bash
# The main job from a fresh clone: build and package the FMUs and SSP systems into dist/,
# then co-simulate the paper's experiments through them and write results/ (CSVs, PNG
# plots, REPORT.md). Needs the Rust toolchain and Python 3.11 (a venv is made in .venv for
# the PythonFMU hand of SmaWireHand.ssp and for the parameter studies).
set -euo pipefail
cd "$(dirname "$0")/.."
source tests/venv.sh
echo "==> HandMechanics.fmu (PythonFMU hand model for SmaWireHand.ssp)"
"$PYTHON" tests/foreign/build_mechanics.py target/foreign
echo "==> building, packaging and running the experiments"
cargo run --release -p packaging -- all --extra-fmu target/foreign/HandMechanics.fmu
