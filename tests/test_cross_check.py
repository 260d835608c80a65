"""`smafmu run` (the Rust master) and the FMPy master of tests/cosim.py co-simulate the same
experiment files through the same packaged FMUs: their trajectories must be bit-identical."""

import csv
import subprocess
import time

import numpy as np
import pytest

from cosim import EXPERIMENTS, load_experiment, run_experiment
from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"
CLOSED_LOOP = sorted(p.stem for p in (EXPERIMENTS / "finger").glob("*.toml")
                     if load_experiment(p.stem).get("kind") is None)
COLUMNS = ["plant.theta", "plant.omega", "plant.T_wire", "plant.R_m", "plant.sigma", "plant.taut", "plant.tau_wire",
           "controller.current", "controller.s", "controller.theta_d", "controller.theta1_hat",
           "controller.theta2_hat"]


@pytest.fixture(scope="module")
def rust_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results") / "finger"
    t0 = time.perf_counter()
    subprocess.run([str(SMAFMU), "run", str(EXPERIMENTS / "finger"), "--dist", str(DIST), "--out", str(out),
                    "--no-plots"], check=True)
    print(f"Rust master, whole finger set: {time.perf_counter() - t0:.2f} s")
    return out


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) for r in rows]) for c in rows[0]}


def test_there_are_closed_loop_experiments():
    assert {"exp_b", "exp_c", "exp_d_sinusoid", "exp_d_step"} <= set(CLOSED_LOOP)


@pytest.mark.parametrize("kind", ["ANFTSMC", "ESMC"])
@pytest.mark.parametrize("name", CLOSED_LOOP)
def test_fmpy_master_reproduces_the_rust_master_bit_for_bit(rust_results, name, kind):
    t0 = time.perf_counter()
    py = run_experiment(name, kind, COLUMNS)
    elapsed = time.perf_counter() - t0
    rs = read_csv(rust_results / f"{name}_{kind}.csv")
    for c in COLUMNS:
        assert len(rs[c]) == len(py[c])
        diff = np.flatnonzero(rs[c] != py[c])
        assert diff.size == 0, f"{name}/{kind}: {c} differs first at k = {diff[0]}: {rs[c][diff[0]]!r} vs {py[c][diff[0]]!r}"
    print(f"{name}/{kind}: {len(py[COLUMNS[0]]) - 1} steps identical; FMPy master {elapsed:.2f} s")


def test_report_numbers_come_from_the_runs(rust_results):
    """REPORT.md's control-TV and RMSE cells equal what the CSVs give when recomputed here."""
    report = (rust_results / "REPORT.md").read_text()
    for title in ["Exp. a", "Exp. b", "Exp. c", "Exp. d"]:
        assert title in report
    for key in ["AnftsmcController", "SmaFingerPlant"]:
        assert key in report

    def cells(section, metric):
        part = report.split(section, 1)[1]
        line = next(l for l in part.splitlines() if l.startswith(f"| {metric} |"))
        return [float(x) for x in line.split("|")[3:5]]

    tv = [np.abs(np.diff(read_csv(rust_results / f"exp_b_{k}.csv")["controller.current"])).sum() for k in ("ANFTSMC", "ESMC")]
    assert cells("## Exp. b", "control total variation") == pytest.approx(tv, abs=5e-5)
    rmse = []
    for k in ("ANFTSMC", "ESMC"):
        d = read_csv(rust_results / f"exp_d_sinusoid_{k}.csv")
        e = (np.degrees(d["plant.theta"]) - np.degrees(d["controller.theta_ref"]))[5000:]
        rmse.append(float(np.sqrt(np.mean(e * e))))
    assert cells("## Exp. d: index finger, sinusoidal", "RMSE (t >= 25 s)") == pytest.approx(rmse, abs=5e-5)
