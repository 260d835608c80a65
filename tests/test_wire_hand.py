"""The wire alone driving a hand model of another exporter: dist/SmaWireHand.ssp, five
SmaWireActuator FMUs pulling the joints of HandMechanics (a PythonFMU, the placeholder for
a user's own hand model), with the controllers, command and object of SmaHand.

- Against SmaHand (the monolithic plants) on the cylindrical grip: the difference is the
  co-simulation coupling of wire force and joint (the force is held over each step), so it
  shrinks as the wire and the mechanics step faster (5, 1, 0.5 ms) with the controllers,
  command and object still at 5 ms.
- FMPy's SSP master runs the same file and gives smafmu's bits (after the first step it
  leaves out); libcosim's agrees to rounding, also at a 1 ms base step with the file's
  step hints (multi-rate)."""

import csv
import json
import os
import sys
import sysconfig

import numpy as np
import pytest

from fmu import DIST, ROOT
from test_ssp import FINGERS, SMAFMU, fmpy_run, libcosim_run

SSP = DIST / "SmaWireHand.ssp"
OUT = ROOT / "target" / "conformance"


def python_host_env():
    """smafmu is not a Python process: give the PythonFMU its interpreter and packages."""
    env = dict(os.environ)
    env["LD_PRELOAD"] = os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY"))
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p.endswith("site-packages"))
    return env


def simulate(path, tmp, step, record, stop=15.0):
    import subprocess
    out = tmp / f"{path.stem}_{step}.csv"
    args = [str(SMAFMU), "simulate", str(path), "--stop", str(stop), "--step", str(step), "--out", str(out)]
    for r in record:
        args += ["--record", r]
    subprocess.run(args, check=True, capture_output=True, env=python_host_env())
    with open(out) as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) for r in rows]) for c in rows[0]}


def test_the_wire_hand_is_shipped_with_its_placeholder():
    from fmpy.ssp.ssd import read_ssd
    s = read_ssd(str(SSP))
    models = {c.name: c.source for c in s.system.elements}
    assert models["mechanics"] == "resources/HandMechanics.fmu"
    assert {f"act_{f}" for f in FINGERS} | {f"ctrl_{f}" for f in FINGERS} | {"command", "object"} <= set(models)
    assert len(s.system.connections) == 55


# The convergence order shows in the first 3 s of the grip (the fingers close, the first
# contacts come at about 2.8 s); 15 s at 0.5 ms cost minutes and showed nothing more.
CONVERGENCE_STOP = 3.0


def test_difference_to_smahand_is_coupling_error(tmp_path):
    hand = simulate(DIST / "SmaHand.ssp", tmp_path, 0.005,
                    [f"plant_{f}.theta" for f in FINGERS] + [f"object.tau_{i}" for i in range(1, 6)],
                    stop=CONVERGENCE_STOP)
    rows = {}
    for step in (0.005, 0.001, 0.0005):
        wire = simulate(SSP, tmp_path, step, ["mechanics.theta_*", "object.tau_*"], stop=CONVERGENCE_STOP)
        m = int(round(0.005 / step))
        dtheta = {}
        for i, f in enumerate(FINGERS, 1):
            a, b = hand[f"plant_{f}.theta"], wire[f"mechanics.theta_{i}"][::m]
            assert len(a) == len(b)
            dtheta[f] = float(np.degrees(np.max(np.abs(a - b))))
        grip = lambda r, i: -r[f"object.tau_{i}"][-1] * 1e3
        dgrip = {f: abs(grip(hand, i) - grip({k: v[::m] for k, v in wire.items()}, i))
                 for i, f in enumerate(FINGERS, 1)}
        rows[step] = {"stop_s": CONVERGENCE_STOP, "max_dtheta_deg": dtheta, "grip_diff_at_end_mNm": dgrip}
        print(f"step {step * 1e3:.1f} ms: max |dtheta| (deg)", {f: f"{v:.3f}" for f, v in dtheta.items()},
              f"| grip difference at {CONVERGENCE_STOP:g} s (mN.m)", {f: f"{v:.3f}" for f, v in dgrip.items()})
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "wire_hand_convergence.json").write_text(json.dumps({str(k): v for k, v in rows.items()}, indent=1))
    worst = [max(rows[s]["max_dtheta_deg"].values()) for s in (0.005, 0.001, 0.0005)]
    assert worst[0] > worst[1] > worst[2], worst
    assert worst[2] < 0.5 * worst[0], worst
    grip = [max(rows[s]["grip_diff_at_end_mNm"].values()) for s in (0.005, 0.001, 0.0005)]
    assert grip[1] < grip[0] and grip[2] < grip[0], grip


def in_own_process(fn, *args, **kwargs):
    """PythonFMU 0.7.0 FMUs crash when a process instantiates them from a second
    extraction (FMPy's and libcosim's SSP masters extract anew each run): a process a run."""
    import multiprocessing
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        return pool.apply(fn, args, kwargs)


def test_fmpy_runs_the_wire_hand_and_differs_only_by_its_first_step(tmp_path):
    ours = simulate(SSP, tmp_path, 0.005, ["mechanics.theta_*"])
    n = len(ours["time"]) - 1
    settled = in_own_process(fmpy_run, SSP, 15.0, transfer_after_init=True)
    plain = in_own_process(fmpy_run, SSP, 15.0)
    worst = 0.0
    for i in range(1, 6):
        col = f"mechanics.theta_{i}"
        a = ours[col][1:]
        assert np.array_equal(a, np.asarray(settled[col][:n], dtype=float)), col
        worst = max(worst, float(np.degrees(np.max(np.abs(a - np.asarray(plain[col][:n], dtype=float))))))
    # as shipped FMPy starts with F_wire = 0 and theta_ref = 0 for one step
    print(f"FMPy simulate_ssp against smafmu simulate, SmaWireHand: max |dtheta| = {worst:.3g} deg")
    assert 0 < worst < 1.0


@pytest.mark.parametrize("step_ns", [5_000_000, 1_000_000])
def test_libcosim_runs_the_wire_hand_to_rounding(tmp_path, step_ns):
    """libcosim passes each doStep the difference t_(k+1) - t_k of its double time points,
    which wanders by a few ulps around 5 ms. Our FMUs put such a step on their 5 ms grid;
    HandMechanics, like most models, integrates with the step it is given, so here the two
    masters agree to rounding, not to the bit. At a 1 ms base step libcosim reads the
    file's step hints (controllers, command and object every 5 ms) as smafmu does."""
    step = step_ns / 1e9
    record = [f"mechanics.theta_{i}" for i in range(1, 6)] + [f"ctrl_{f}.current" for f in FINGERS]
    ours = simulate(SSP, tmp_path, step, record, stop=3.0)
    theirs = in_own_process(libcosim_run, SSP, 3.0, record, step_ns=step_ns)
    worst = {}
    for col in record:
        vals, steps = theirs[col]
        # libcosim observes a component on its own ticks: its step numbers index our rows
        assert len(vals) == (round(3.0 / step) if "theta" in col else 600), col
        assert steps[-1] == round(3.0 / step), col
        a = ours[col][steps]
        worst[col] = float(np.max(np.abs(a - vals)))
    theta = max(v for k, v in worst.items() if "theta" in k)
    current = max(v for k, v in worst.items() if "current" in k)
    print(f"libcosim against smafmu, SmaWireHand at {step * 1e3:g} ms: max |dtheta| = {theta:.2g} rad, "
          f"max |dcurrent| = {current:.2g} A")
    assert theta < 1e-12 and current < 1e-11, worst
    if step_ns == 1_000_000:
        # the controllers hold their current between their 5 ms ticks in both masters
        c = ours["ctrl_index.current"][:3000].reshape(-1, 5)  # rows: ticks 5m .. 5m + 4
        assert np.all(c == c[:, :1]) and len(np.unique(c[:, 0])) > 100
