#!/usr/bin/env bash
# The main job from a fresh clone: build and package both FMUs into dist/, then
# co-simulate the paper's experiments through them and write results/ (CSVs, PNG plots,
# REPORT.md). Needs only the Rust toolchain.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q -p packaging -- all
