#!/usr/bin/env bash
# The main job from a fresh clone: build and package both FMUs into dist/.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release -q -p packaging -- build
