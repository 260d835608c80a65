#!/usr/bin/env bash
# The main job from a fresh clone: build and package the FMUs and SSP systems into dist/,
# then co-simulate the paper's experiments through them and write results/ (CSVs, PNG
# plots, REPORT.md), then the plant as Model Exchange against its reference solution
# (results/model_exchange, a section of results/REPORT.md), then the grasp study, Exp. f
# (results/exp_f, on Dask, linked from results/REPORT.md), then the controller tuned for the
# heavy finger (results/heavy_finger, smafmu tune). Every .fmu carries linux64
# (glibc 2.17), win64 and darwin64 binaries; the tools for those come from
# packaging/setup-cross.sh (Debian packages, rustup targets, the ziglang wheel,
# cargo-zigbuild). `--host-only`: only this machine's platform, no set-up (the only
# option). Needs the Rust toolchain and Python 3.11 (.venv holds FMPy, PythonFMU for the
# foreign hand model of SmaWireHand.ssp, and what the parameter studies use). For other
# folders or single sets, run `smafmu all --help` / `smafmu run --help`.
set -euo pipefail
cd "$(dirname "$0")/.."
for arg in "$@"; do
  if [ "$arg" != "--host-only" ]; then
    echo "packaging/main.sh: unknown option $arg (the only option is --host-only)" >&2
    exit 2
  fi
done
source tests/venv.sh
case " $* " in
  *" --host-only "*) ;;
  *) bash packaging/setup-cross.sh ;;
esac
echo "==> HandMechanics.fmu (PythonFMU hand model for SmaWireHand.ssp)"
"$PYTHON" tests/foreign/build_mechanics.py target/foreign
echo "==> building, packaging and running the experiments"
cargo run --release -p packaging -- all --extra-fmu target/foreign/HandMechanics.fmu "$@"
# after `all`, which writes results/REPORT.md afresh: this appends its own section to it
echo "==> Model Exchange: the plant in FMPy's CVode against the reference solution"
"$PYTHON" packaging/model_exchange.py --dist dist --out results
echo "==> Exp. f, the grasp study (50 trials, both controllers, Dask LocalCluster)"
bash python/sweep.sh packaging/sweeps/exp_f.toml --trials 50 --out results/exp_f --fresh --no-progress
echo "==> the heavy finger: both controllers tuned for another hand (results/heavy_finger, Dask LocalCluster)"
bash python/tune.sh packaging/tuning/heavy_finger.toml --out results/heavy_finger --fresh --no-progress
