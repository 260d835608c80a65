"""The controller's thermal guard (docs/model-reference.md §2.12) through FMPy: off by
default (the §9 check values unchanged, guard_active never true), the estimate T_hat
held at T_guard in a closed loop with the plant, whose wire (the same heat balance)
stays below T_guard too; the guard's state across get/set/serialize FMU state; the
refusals of its parameters. (Bit for bit against the FMU before the guard: measured once
when the guard came, 4000 samples of both kinds; fmu-controller/tests/guard.rs checks
that the guard off never changes u.)"""

import math

import numpy as np
import pytest

from fmu import CONTROLLER, ERROR, OK, PLANT, TS, Fmu, deg, rad
from test_controller_fmu import KIND, OUT, check_table, outputs_deg, scripted, set_inputs

ZERO_C = 273.15
TA = 24.0 + ZERO_C
T_GUARD = 100.0 + ZERO_C
CASES = [("ANFTSMC", "pre-filter"), ("ANFTSMC", "bypass"), ("ESMC", "pre-filter"), ("ESMC", "bypass")]


def test_guard_variables():
    v = Fmu.get(CONTROLLER).vars
    assert v["T_guard"].start in ("INF", "inf") or math.isinf(float(v["T_guard"].start))
    assert float(v["T_guard"].start) == math.inf
    assert v["T_guard"].causality == "parameter" and v["T_guard"].unit == "K"
    assert v["guard_active"].type == "Boolean" and v["guard_active"].causality == "output"
    assert v["guard_active"].variability == "discrete"
    assert v["T_hat"].causality == "local" and v["T_hat"].unit == "K" and v["T_hat"].displayUnit == "degC"
    for name, value in [("Rc", 126.0), ("h", 150.0), ("cp", 837.0), ("Ta", TA)]:
        assert float(v[name].start) == value, name
    # the plant's bits: surface pi*d, mass rho*(pi*d*d/4)
    d = 1.0e-4
    assert float(v["Ac"].start) == math.pi * d
    assert float(v["m_wire"].start) == 6450.0 * (math.pi * d * d / 4.0)


def scripted_run(path, kind, mode, n=400):
    """tests/test_controller_fmu.py's §9 run, with guard_active and T_hat recorded."""
    inst = Fmu.get(path).instance(f"{kind}-{mode}")
    inst.s.setupExperiment(startTime=0.0)
    inst.s.enterInitializationMode()
    inst.set(kind=KIND[kind], use_prefilter=(mode == "pre-filter"))
    set_inputs(inst, *scripted(mode, 0))
    inst.s.exitInitializationMode()
    rows, flags, t_hat = [outputs_deg(inst)], [inst.get("guard_active")], [inst.get("T_hat")]
    for k in range(n):
        set_inputs(inst, *scripted(mode, k))
        inst.s.doStep(k * TS, TS)
        rows.append(outputs_deg(inst))
        flags.append(inst.get("guard_active"))
        t_hat.append(inst.get("T_hat"))
    inst.free()
    return np.array(rows), flags, np.array(t_hat)


@pytest.mark.parametrize("case", CASES, ids=lambda c: "/".join(c))
def test_guard_off_by_default_keeps_the_check_values(case):
    rows, flags, t_hat = scripted_run(CONTROLLER, *case)
    for k, want in check_table()[case]:
        for got, w, name in zip(rows[k], want, OUT):
            assert abs(got - w) <= 1e-9 * abs(w) + 1e-12, f"k={k} {name}: got {got!r}, want {w!r}"
    assert not any(flags)
    # the estimate runs with the guard off: it starts at Ta and follows the commanded current
    assert t_hat[0] == TA and np.all(t_hat >= TA)


def loop(t_guard, theta_ref_deg, seconds, kind="ANFTSMC", on_step=None):
    """Controller + plant, Jacobi at Ts: the plant's current is the controller's output u_k
    held over [t_k, t_k + Ts), the controller's measurement the plant's theta at t_k."""
    ctrl = Fmu.get(CONTROLLER).instance("ctrl", logging_on=True, categories=["logEvents"])
    plant = Fmu.get(PLANT).instance("plant")
    for inst in (ctrl, plant):
        inst.s.setupExperiment(startTime=0.0)
        inst.s.enterInitializationMode()
    ctrl.set(kind=KIND[kind], theta_ref=rad(theta_ref_deg))
    if t_guard is not None:
        ctrl.set(T_guard=t_guard)
    ctrl.set(theta_meas=plant.get("theta"))
    plant.set(current=ctrl.get("current"))
    for inst in (ctrl, plant):
        inst.s.exitInitializationMode()
    rec = {n: [] for n in ("t_hat", "active", "t_wire", "u", "theta")}
    n = int(round(seconds / TS))
    for k in range(n + 1):
        u, theta = ctrl.get("current"), plant.get("theta")
        rec["t_hat"].append(ctrl.get("T_hat"))
        rec["active"].append(ctrl.get("guard_active"))
        rec["t_wire"].append(plant.get("T_wire"))
        rec["u"].append(u)
        rec["theta"].append(theta)
        if k == n:
            break
        plant.set(current=u)
        ctrl.set(theta_meas=theta)
        if on_step is not None:
            on_step(k, ctrl)
        plant.s.doStep(k * TS, TS)
        ctrl.s.doStep(k * TS, TS)
    log = ctrl.messages()
    ctrl.free()
    plant.free()
    return {k: np.array(v) for k, v in rec.items()}, log


@pytest.mark.parametrize("kind", ["ANFTSMC", "ESMC"])
def test_guard_holds_the_wire_below_t_guard_in_closed_loop(kind):
    free, _ = loop(None, 80.0, 20.0, kind)
    assert free["t_wire"].max() > T_GUARD + 20.0, "the reference must overheat the wire without the guard"
    assert not free["active"].any()
    res, log = loop(T_GUARD, 80.0, 20.0, kind)
    above = res["t_hat"].max() - T_GUARD
    peak = res["t_wire"].max()
    model = np.abs(res["t_hat"] - res["t_wire"]).max()
    print(f"{kind}: worst T_hat - T_guard = {above:.3e} K, plant peak T_wire = {peak - ZERO_C:.6f} degC "
          f"({peak - T_GUARD:+.3e} K), max |T_hat - T_wire| = {model:.3e} K, "
          f"guard active in {int(res['active'].sum())} of {len(res['active'])} samples")
    assert above <= 1e-9
    assert res["active"].any()
    assert peak < T_GUARD + 0.5
    # held at the limit, not far below it
    assert res["t_hat"].max() > T_GUARD - 1e-9
    assert np.all((res["u"] >= 0.0) & (res["u"] <= 0.4))
    assert "thermal guard limiting the output current" in log, log[-2000:]


def test_guard_releases_when_the_demand_falls():
    def lower(k, ctrl):
        if k == 2000:
            ctrl.set(theta_ref=rad(5.0))

    res, log = loop(T_GUARD, 80.0, 20.0, on_step=lower)
    assert res["active"][:2000].any() and not res["active"][-1000:].any()
    assert "thermal guard no longer limiting the output current" in log


def test_guard_state_travels_with_the_fmu_state():
    f = Fmu.get(CONTROLLER)
    inst = f.instance()
    inst.init(T_guard=T_GUARD, theta_ref=rad(80.0))

    def chunk(n, k0):
        rows = []
        for k in range(k0, k0 + n):
            inst.set(theta_meas=rad(5.0 * math.sin(k / 300.0)))
            inst.s.doStep(k * TS, TS)
            rows.append(inst.get_reals(["current", "T_hat", "u_raw"]) + [inst.get("guard_active")])
        return np.array(rows)

    first = chunk(2000, 0)
    assert first[-1, 3], "the guard must be active when the state is taken"
    state = inst.s.getFMUstate()
    blob = inst.s.serializeFMUstate(state)
    a = chunk(500, 2000)
    inst.s.setFMUstate(state)
    assert np.array_equal(a, chunk(500, 2000))
    inst.s.setFMUstate(inst.s.deSerializeFMUstate(blob))
    assert np.array_equal(a, chunk(500, 2000))
    inst.free()


def exit_init(**params):
    inst = Fmu.get(CONTROLLER).instance()
    inst.s.setupExperiment(startTime=0.0)
    inst.s.enterInitializationMode()
    inst.set(**params)
    status = inst.raw("fmi2ExitInitializationMode")
    msg = inst.messages()
    inst.free()
    return status, msg


def test_guard_parameters_are_refused_with_their_rule():
    # below Ta in K (a Celsius value given as kelvin): refused at initialization
    status, msg = exit_init(T_guard=250.0)
    assert status == ERROR and "T_guard = 250 K" in msg and "T_guard is in K" in msg, msg
    assert exit_init(T_guard=T_GUARD)[0] == OK
    # below the minimum of any temperature (-100 degC): refused when set, with the hint
    for name, value, hint in [("T_guard", 150.0, "did you mean 150 degC"), ("Ta", 24.0, "did you mean 24 degC"),
                              ("T_guard", math.nan, "must be finite")]:
        inst = Fmu.get(CONTROLLER).instance()
        assert inst.raw_set_real(name, value) == ERROR, name
        assert f"{name} (vr" in inst.messages() and hint in inst.messages(), inst.messages()
        inst.free()
    status, msg = exit_init(Rc=-126.0)
    assert status == ERROR and "Rc = -126: must be > 0" in msg, msg
    status, msg = exit_init(m_wire=0.0)
    assert status == ERROR and "m_wire = 0: must be > 0" in msg, msg


def test_the_report_says_when_the_guard_acted(tmp_path):
    """`smafmu run`'s REPORT.md lists each run whose controller's guard limited the current
    (it is no fmi2Warning, and its events are logged only when asked), and says nothing of
    the guard when it stayed off."""
    import subprocess

    from fmu import DIST, ROOT

    smafmu = ROOT / "target" / "release" / "smafmu"
    if not smafmu.exists():
        pytest.skip("target/release/smafmu is built by tests/run.sh")
    for name, start in (("on", '"controller.T_guard" = "100 degC"'), ("off", '"plant.h" = 150.0')):
        exp = tmp_path / f"guard_{name}.toml"
        exp.write_text(f"""
id = "guard_{name}"
title = "a 40 deg set point"
system = "SmaFingerLoop.ssp"
duration = "10 s"
controllers = ["ANFTSMC"]
start = {{ {start} }}

[[stimulus]]
target = "controller.theta_ref"
unit = "deg"
constant = 40

[[metric]]
name = "hottest wire"
kind = "max"
signal = "plant.T_wire"
""")
        out = tmp_path / name
        r = subprocess.run([str(smafmu), "run", str(exp), "--dist", str(DIST), "--out", str(out), "--no-plots"],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        report = (out / "REPORT.md").read_text()
        if name == "on":
            assert "The controllers' thermal guard acted" in report
            assert "ANFTSMC: controller: the thermal guard limited the current (guard_active) from t = " in report
        else:
            assert "thermal guard" not in report
