#!/usr/bin/env bash
# Optional: the fuzz, concurrency and physics tests under AddressSanitizer. The stable
# toolchain ships the ASan runtime; RUSTC_BOOTSTRAP=1 unlocks -Zsanitizer on it.
# About 4 minutes (a separate instrumented build in target/asan).
set -euo pipefail
cd "$(dirname "$0")/.."
RUSTC_BOOTSTRAP=1 RUSTFLAGS="-Zsanitizer=address" CARGO_TARGET_DIR=target/asan \
  SMAFMU_FUZZ_SECONDS="${SMAFMU_FUZZ_SECONDS:-30}" \
  cargo test --release -q --target x86_64-unknown-linux-gnu -p fmu-plant -p fmu-controller \
  --test fuzz --test concurrency --test law --test physics -- --nocapture
