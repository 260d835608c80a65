"""Model Exchange (the Model Exchange section of docs/model-reference.md, §11): every FMU as
ME, integrated by FMPy's CVode, against the reference solution of §11.5, its own CS interface, and the
check values of §9 (controller); and the closed loop of SmaFingerLoop.ssp as ME against its CS Jacobi loop.

Every FMU must have a <ModelExchange> element (a test fails without it). The CS halves
(the §11.5 convergence figures of the CS plant, the drive of the 100-slack test) run today.

How FMPy 0.3.32's `simulate_fmu(fmi_type="ModelExchange")` drives an FMU (fmpy/simulation.py,
fmpy/sundials/__init__.py), which the tests rely on:

* CVode's right-hand side only calls fmi2SetTime, fmi2SetContinuousStates, fmi2GetDerivatives: it
  does NOT set the inputs. Inputs are set by CVode's root function (each root evaluation, i.e. at
  every internal step's end and during root finding; only where numberOfEventIndicators > 0), after
  each step to an output point (continuous inputs only), and in event mode at an input event. So
  the inputs here are piecewise constant, with each change an input event, except the actuator's
  tendon motion (see its test).
* Every event (input, time, state or step event) gives two result rows at the same time: one before
  the event is handled (`record_events=True`, the default) and one after. A state event's time is
  CVode's root location; an input or time event lies on the output grid.
* An input step in the table at exactly t_k is re-applied with its left value by the root function at
  the restart at t_k (interpolate(..., after_event=False) takes the first of the repeated rows); a
  step given as a repeated row at t_k - 1e-13 is merged (math.isclose, rel 1e-9) with the output
  point t_k into one input event there, and every later evaluation sees the new value (§11.5).
"""

from __future__ import annotations

import functools
import math
import re
import sys
import zipfile
from ctypes import byref, c_double, c_int, c_void_p

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
)
from fmpy.logging import addLoggerProxy
from fmpy.ssp.ssd import read_ssd
from fmpy.sundials import CVodeSolver
from fmpy.sundials.cvode import CVode
from fmpy.sundials.libraries import sundials_cvode

import cosim
import fmu as fmu_mod
from fmu import CONTROLLER, DIST, PLANT, ROOT, TS, Fmu, deg, rad

# the drives, the reference tables and the runs of §11.5 live once, in the main job's script
# (packaging/model_exchange.py writes results/model_exchange/ and REPORT.md's section from them)
sys.path.insert(0, str(ROOT / "packaging"))
import model_exchange as mx  # noqa: E402
from model_exchange import (  # noqa: E402
    CS_FIGURES,
    EPS,
    PLANT_INPUTS,
    PLANT_OUT,
    REF_CASE1,
    REF_CASE2,
    SLACK_CASE1,
    TABLE_ROUNDING,
    ZERO_C,
    changes,
    drive_case1,
    drive_case2,
    event_instants,
    held_table,
    input_step_times,
    max_dtheta,
    max_dtheta_table,
    row_at,
    state_events,
)

ACTUATOR = DIST / "SmaWireActuator.fmu"
GRASP = DIST / "GraspObject.fmu"
COMMAND = DIST / "HandCommand.fmu"
assert TS == mx.TS


def has_me(path) -> bool:
    return "<ModelExchange" in zipfile.ZipFile(path).read("modelDescription.xml").decode()


def need_me(path):
    # every FMU of the project provides Model Exchange: a missing interface is a failure
    assert has_me(path), f"{path.name} has no <ModelExchange> in its modelDescription (§11)"


# the 100-slack drive: 0.25 A for 1 s of every 4 s. Measured with the CS plant (n_sub 5 and 50):
# one slack/taut pair per period, slack 2.200..2.205 s and taut again 3.545..3.615 s into the period
# (0.39 s before the next pulse: the wire comes taut again by cooling, not by the next pulse),
# T at most 137.45 degC (13 K below T_limit: no T_limit event). 100 periods = 400 s.
PULSE_A, PULSE_ON, PULSE_PERIOD, PULSES = 0.25, 1.0, 4.0, 100
SLACK_PHASE, TAUT_PHASE = (2.15, 2.25), (3.50, 3.70)


def drive_pulses():
    times, values = [], []
    for j in range(PULSES):
        times += [j * PULSE_PERIOD, j * PULSE_PERIOD + PULSE_ON]
        values += [PULSE_A, 0.0]
    return held_table(times, values, stop=PULSES * PULSE_PERIOD), PULSES * PULSE_PERIOD


def cs_plant(inp, stop, n_sub, output=PLANT_OUT):
    return mx.cs_plant(PLANT, inp, stop, n_sub, output)


# ------------------------------------------------------------------------------------------------
# an ME instance whose log messages are kept (tests/fmu.py's one logger dispatcher, by environment)
class LogSink:
    def __init__(self):
        self.log: list[tuple[int, str, str]] = []

    def _logger(self, env, name, status, category, message):
        self.log.append((status, (category or b"").decode(), (message or b"").decode("utf-8", "replace")))


def me_instance(path, name="me", categories=("logEvents", "logStatusWarning", "logStatusError")):
    f = Fmu.get(path)
    sink = LogSink()
    env = next(fmu_mod._NEXT_ENV)
    fmu_mod._LIVE[env] = sink
    cb = fmi2CallbackFunctions()
    cb.logger = fmu_mod._DISPATCH
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmu_mod.calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(fmu_mod.free)
    cb.componentEnvironment = env
    addLoggerProxy(byref(cb))
    m = FMU2Model(guid=f.md.guid, unzipDirectory=f.dir, modelIdentifier=f.md.modelExchange.modelIdentifier,
                  instanceName=name)
    m.instantiate(callbacks=cb, loggingOn=True)
    m.setDebugLogging(True, list(categories))
    m._keep = (cb, sink)  # the callbacks live as long as the instance
    return m, sink


def me_simulate(path, stop, inp=None, start_values=None, output=None, output_interval=mx.ME_INTERVAL, rtol=mx.RTOL):
    """FMPy's ME simulation with CVode (model_exchange.me_plant) on an instance whose log is kept;
    returns (result, log messages)."""
    m, sink = me_instance(path)
    try:
        res = mx.me_plant(Fmu.get(path).dir, stop, inp, start_values=start_values, output=output,
                          output_interval=output_interval, rtol=rtol, fmu_instance=m,
                          model_description=Fmu.get(path).md)
    finally:
        m.freeInstance()
    return res, sink.log


@functools.lru_cache(maxsize=None)
def me_case(case):
    inp, stop = mx.DRIVES[case]()
    return me_simulate(PLANT, stop, inp, output=PLANT_OUT)


# ------------------------------------------------------------------------------------------------
# events in a result
def event_messages(log):
    """The FMU's messages about an event (they start "t = <time> s:"), as (time, text)."""
    out = []
    for _, _, msg in log:
        m = re.match(r"\s*t = ([-+0-9.eE]+) s: (.*)", msg)
        if m:
            out.append((float(m.group(1)), m.group(2)))
    return out


def check_events_logged_once(log, instants, what):
    """Every state event has exactly one message at its time, and no message is repeated. Other
    messages (a branch change at an input event, ...) are allowed."""
    msgs = event_messages(log)
    seen = set()
    for tm, m in msgs:
        assert (tm, m) not in seen, f"{what}: an event reported twice: t = {tm:.6f} s: {m}"
        seen.add((tm, m))
    for t in instants:
        at = [m for tm, m in msgs if abs(tm - t) <= 2e-6]
        assert len(at) == 1, f"{what}: {len(at)} messages for the event at t = {t:.6f}: {at}"
    others = [(tm, m) for tm, m in msgs if all(abs(tm - t) > 2e-6 for t in instants)]
    if others:
        print(f"{what}: other event messages: {others[:5]}{' ...' if len(others) > 5 else ''} ({len(others)})")


def table_errors(res, table):
    """max |dT| (K), |dR|, |dtheta| (deg), |domega| (deg/s), |dsigma| (MPa) over the tabulated times."""
    worst = np.zeros(5)
    lines = []
    for t, ref, got in mx.table_rows(res, table):
        d = np.abs(np.subtract(got, ref))
        worst = np.maximum(worst, d)
        lines.append(f"  t={t:5.1f}  dT={d[0]:.1e} K  dR={d[1]:.1e}  dtheta={d[2]:.1e} deg  domega={d[3]:.1e} deg/s  "
                     f"dsigma={d[4]:.1e} MPa")
    return worst, "\n".join(lines)


# ================================================================================================
# the interface of §11.1/§11.2 as declared
def test_plant_model_exchange_interface():
    need_me(PLANT)
    md = read_model_description(str(PLANT), validate=True)
    me = md.modelExchange
    assert me.modelIdentifier == md.coSimulation.modelIdentifier
    assert me.needsCompletedIntegratorStep, "completedIntegratorStepNotNeeded must stay false (§11.1)"
    assert me.providesDirectionalDerivative
    states = [u.variable.derivative.name for u in md.derivatives]
    assert states == ["T_wire", "theta", "omega", "R_m", "delta"]
    assert [u.variable.name for u in md.derivatives] == [f"der({s})" for s in states]
    assert md.numberOfContinuousStates == 5 and md.numberOfEventIndicators == 4
    nominal = {u.variable.derivative.name: float(u.variable.derivative.nominal or 1.0) for u in md.derivatives}
    assert nominal == {"T_wire": 300.0, "theta": 1.0, "omega": 10.0, "R_m": 1.0, "delta": 0.1}
    inputs = {v.name for v in md.modelVariables if v.causality == "input"}
    assert inputs == set(PLANT_INPUTS)
    for u in md.outputs:  # no feed-through: outputs depend on states only (§11.1)
        assert all(d.causality != "input" for d in (u.dependencies or [])), u.variable.name
    der_T = next(u for u in md.derivatives if u.variable.name == "der(T_wire)")
    assert der_T.dependencies is not None, "ModelStructure lists the dependencies of every derivative (§11.1)"
    assert "theta" not in {d.name for d in der_T.dependencies}, "dT/dt does not depend on theta (§11.1)"


def test_actuator_model_exchange_interface():
    need_me(ACTUATOR)
    md = read_model_description(str(ACTUATOR), validate=True)
    assert md.modelExchange.needsCompletedIntegratorStep
    assert [u.variable.derivative.name for u in md.derivatives] == ["T_wire", "R_m"]
    assert md.numberOfEventIndicators >= 2


@pytest.mark.parametrize("path", [CONTROLLER, GRASP, COMMAND], ids=lambda p: p.stem)
def test_sampled_fmus_have_no_states(path):
    need_me(path)
    md = read_model_description(str(path), validate=True)
    assert md.modelExchange.modelIdentifier == md.coSimulation.modelIdentifier
    assert md.numberOfContinuousStates == 0 and md.numberOfEventIndicators == 0


def test_plant_directional_derivatives_match_finite_differences():
    """§11.1: d(der x)/dx, d(der x)/du and dy/dx exact to rounding, at states along case 1 (the
    mode and memories in force). Compared with central differences where the forward and backward
    differences agree (no mode or slack switch inside the difference step)."""
    need_me(PLANT)
    md = Fmu.get(PLANT).md
    var = Fmu.get(PLANT).vars
    ders = [u.variable for u in md.derivatives]
    states = [d.derivative for d in ders]
    outs = [u.variable for u in md.outputs if u.variable.type == "Real"]
    inputs = [var[n] for n in PLANT_INPUTS]
    inp, _ = drive_case1()
    pts, _ = me_simulate(PLANT, 4.0, inp, output=[s_.name for s_ in states], output_interval=0.25)
    m, _ = me_instance(PLANT, "jacobian")
    nx = len(states)
    compared = skipped = 0
    worst = 0.0
    try:
        m.setupExperiment(startTime=0.0)
        m.enterInitializationMode()
        m.exitInitializationMode()
        event_iteration(m)
        m.enterContinuousTimeMode()

        def f(x, u, which):
            m.setContinuousStates((c_double * nx)(*x), nx)
            m.setReal([v.valueReference for v in inputs], list(u))
            if which == "der":
                dx = (c_double * nx)()
                m.getDerivatives(dx, nx)
                return np.array(dx[:])
            return np.array(m.getReal([v.valueReference for v in outs]))

        for t in (0.25, 0.75, 1.25, 1.75, 2.5, 3.0, 3.75):
            r = row_at(pts, t)
            x0 = np.array([r[s_.name] for s_ in states])
            # inputs inside their ranges on both sides of the difference step (load_mass >= 0,
            # the current not at its clip at 0)
            u0 = np.array([0.25 if t < 2.0 else 0.05, 0.02, 0.0, 0.0])
            m.setTime(t)
            for which, unknowns in (("der", ders), ("out", outs)):
                knowns = states + (inputs if which == "der" else [])
                for j, kv in enumerate(knowns):
                    f(x0, u0, which)
                    ad = np.array(m.getDirectionalDerivative([v.valueReference for v in unknowns],
                                                             [kv.valueReference], [1.0]))
                    if j < nx:
                        h = 1e-6 * float(kv.nominal or 1.0)
                        e = np.zeros(nx)
                        e[j] = h
                        fp, f0, fm = f(x0 + e, u0, which), f(x0, u0, which), f(x0 - e, u0, which)
                    else:
                        h = 1e-6 * max(1.0, abs(u0[j - nx]))
                        e = np.zeros(4)
                        e[j - nx] = h
                        fp, f0, fm = f(x0, u0 + e, which), f(x0, u0, which), f(x0, u0 - e, which)
                    central, fwd, bwd = (fp - fm) / (2 * h), (fp - f0) / h, (f0 - fm) / h
                    scale = np.abs(central) + 1e-9 * np.max(np.abs(central)) + 1e-12
                    kink = np.abs(fwd - bwd) > 1e-3 * scale + 1e-6 * np.max(np.abs(central) + 1e-12)
                    ok = ~kink
                    skipped += int(np.sum(kink))
                    compared += int(np.sum(ok))
                    dev = np.abs(ad - central)[ok] / scale[ok]
                    if dev.size:
                        worst = max(worst, float(dev.max()))
                    bad = [(unknowns[i].name, kv.name, ad[i], central[i]) for i in np.flatnonzero(ok)
                           if abs(ad[i] - central[i]) > 1e-5 * scale[i] + 1e-8 * np.max(np.abs(central))]
                    assert not bad, f"t = {t}: d{which}/d{kv.name}: (unknown, known, directional, central): {bad}"
    finally:
        m.freeInstance()
    print(f"directional derivatives: {compared} entries compared (worst relative {worst:.1e}), {skipped} at a kink")
    assert compared > 4 * skipped


# ================================================================================================
# 1. case 1 of §11.5
def test_case1_against_the_reference_solution():
    need_me(PLANT)
    res, log = me_case("case1")
    worst, lines = table_errors(res, REF_CASE1)
    print("ME case 1 against §11.5:\n" + lines)
    assert worst[0] <= 1e-4 and worst[1] <= 1e-6 and worst[2] <= 1e-4, lines

    inp, _ = drive_case1()
    events = state_events(res, input_step_times(inp))
    taut = changes(res, "taut")
    over = changes(res, "over_temperature")
    print("state events:", [f"{t:.6f}" for t in events], "taut:", taut, "over_temperature:", over)
    assert len(events) == 4, f"4 state events (2 slack switches, 2 T_limit crossings), got {events}"
    assert all(at_event for _, _, at_event in taut + over), "taut/over_temperature change only at events"
    assert [v for _, v, _ in taut] == [False, True]
    for (t, _, _), want in zip(taut, SLACK_CASE1):
        assert abs(t - want) <= 1e-4, f"slack switch at {t:.6f} s, §11.5: {want} s"
    assert [v for _, v, _ in over] == [True, False]
    assert over[0][0] < 2.0 < over[1][0]
    assert sorted(t for t, _, _ in taut + over) == pytest.approx(sorted(events), abs=0)
    check_events_logged_once(log, events, "case 1")


# 2. case 2 of §11.5
@pytest.mark.slow  # 8000 input events through FMPy's Python loop
def test_case2_against_the_reference_solution():
    need_me(PLANT)
    res, log = me_case("case2")
    worst, lines = table_errors(res, REF_CASE2)
    print("ME case 2 against §11.5:\n" + lines)
    assert worst[0] <= 1e-4 and worst[1] <= 1e-6 and worst[2] <= 1e-4, lines
    inp, _ = drive_case2()
    events = state_events(res, input_step_times(inp))
    taut = changes(res, "taut")
    print("state events:", [f"{t:.6f}" for t in events])
    assert len(events) == 4 and len(taut) == 4, (events, taut)
    assert [v for _, v, _ in taut] == [False, True, False, True]
    assert all(at_event for _, _, at_event in taut)
    assert changes(res, "over_temperature") == [], "T stays below T_limit in case 2"
    assert sorted(t for t, _, _ in taut) == pytest.approx(sorted(events), abs=0)
    check_events_logged_once(log, events, "case 2")


# 3. the CS plant converges to the ME result (§11.5)
def cs_errors(case, n_subs=mx.N_SUBS):
    return mx.cs_runs(PLANT, case, n_subs)


@pytest.mark.parametrize("case", ["case1", pytest.param("case2", marks=pytest.mark.slow)])
def test_cs_plant_matches_the_stated_convergence_figures(case):
    """Runs today: the CS plant against the §11.5 tables reproduces §11.5's CS figures (to the
    tables' rounding of theta, 5e-8 deg), and the CS run sees the same slack switches."""
    table = {"case1": REF_CASE1, "case2": REF_CASE2}[case]
    runs = cs_errors(case)
    got = {n: max_dtheta_table(r, table) for n, r in runs.items()}
    print(f"CS {case} against the §11.5 table, max |dtheta|: " +
          ", ".join(f"n_sub {n}: {e:.2e} deg (§11.5: {CS_FIGURES[case][n]:.1e})" for n, e in got.items()))
    for n, e in got.items():
        want = CS_FIGURES[case][n]
        assert abs(e - want) <= 0.05 * want + TABLE_ROUNDING, (n, e, want)
    for r in runs.values():
        assert len(changes(r, "taut")) == {"case1": 2, "case2": 4}[case]


@pytest.mark.parametrize("case", ["case1", pytest.param("case2", marks=pytest.mark.slow)])
def test_cs_plant_converges_to_the_model_exchange_result(case):
    need_me(PLANT)
    table = {"case1": REF_CASE1, "case2": REF_CASE2}[case]
    me, _ = me_case(case)
    runs = cs_errors(case)
    err = {n: max_dtheta(r, me, table) for n, r in runs.items()}
    print(f"CS {case} against ME (FMPy CVode, rtol 1e-10), max |dtheta|: " +
          ", ".join(f"n_sub {n}: {e:.2e} deg (§11.5 vs its reference: {CS_FIGURES[case][n]:.1e})" for n, e in err.items()))
    # §11.5: the n_sub = 5 error is the unlocated switches; 200 is far closer in both cases
    assert err[200] < err[5] / 10, err
    assert err[50] < err[5], err
    if case == "case2":
        assert err[200] < err[50] / 5, err  # 6.5e-4 -> 2.0e-5 in §11.5
    # and the sizes are those of §11.5 (ME within 1e-4 deg of the reference)
    assert abs(err[5] - CS_FIGURES[case][5]) <= 0.2 * CS_FIGURES[case][5] + 1e-4


# 4. at rest: no event
REST_VARIANTS = {
    "default": {},
    # CA != CM and As < Ms: the bands overlap, the third indicator (direct branch change) is live;
    # at rest its driving rates are exactly 0 (T_limit = Ta, the other resting zero, is refused:
    # T_limit must lie above Ta)
    "CA_ne_CM": {"CA": 8.0e6},
    "bands_overlap": {"CA": 8.0e6, "As": 330.0},
}


@pytest.mark.parametrize("variant", list(REST_VARIANTS))
def test_at_rest_there_is_no_event(variant):
    need_me(PLANT)
    res, log = me_simulate(PLANT, 100.0, None, start_values=REST_VARIANTS[variant], output=PLANT_OUT,
                           output_interval=0.1)
    assert len(event_instants(res)) == 0, f"events at rest: {event_instants(res)[:10]}"
    assert changes(res, "taut") == [] and changes(res, "over_temperature") == []
    assert bool(res["taut"][0])
    assert np.all(res["theta"] == res["theta"][0]) or np.max(np.abs(res["theta"])) < 1e-12
    assert event_messages(log) == [], event_messages(log)[:5]


# 4b. a direct heating <-> cooling change, where the bands overlap
# CA (10.3 MPa/K) > CM and As 56.85 degC < Ms: the bands overlap, and at xi_A = 0 the cooling rate is
# xi_M = T_dot (1 - CA/CM) < 0 while the wire heats, so a direct change happens wherever the wire is
# stretched fast enough: 0.16 A throughout, a 0.2 kg load from t = 2 s (the finger swings down).
# Measured (ME): heating -> cooling 0.94 ms after the load step (outside the cooling band), cooling ->
# heating at 3.0231 s inside both bands (R_dot jumps from +2.5e-3/s to about 0). CS against ME, max
# |dtheta| over 0.1 s samples: n_sub 5 2.2e-3 deg, 50 8.3e-6, 200 7.9e-7 (with the entered branch's
# memory anchored one importer step back, as before the rule of §11.1, n_sub 50 and 200 both stood
# 2.0e-3 deg away: ME converged to another solution).
DIRECT = {"CM": 8.0e6, "As": 330.0}
DIRECT_I, DIRECT_LOAD, DIRECT_AT, DIRECT_STOP = 0.16, 0.2, 2.0, 4.0


def drive_direct():
    inp = held_table([0.0, DIRECT_AT], [0.0, DIRECT_LOAD], stop=DIRECT_STOP, name="load_mass")
    inp["current"] = DIRECT_I
    return inp


def phase_arguments(row, sv):
    """(xA, xM) of §1.5 at a result row, with the plant's parameters and the start values sv."""
    p = {v.name: float(v.start) for v in Fmu.get(PLANT).md.modelVariables
         if v.name in ("As", "Af", "Ms", "Mf", "CA", "CM")}
    p.update(sv)
    t, s = float(row["T_wire"]), float(row["sigma"])
    xa = math.pi / (p["Af"] - p["As"]) * (t - p["As"] - s / p["CA"])
    xm = math.pi / (p["Ms"] - p["Mf"]) * (t - p["Mf"] - s / p["CM"])
    return xa, xm


@pytest.mark.slow  # 4 s of ME and 3 x 4 s of CS
def test_a_direct_branch_change_is_located_where_the_bands_overlap():
    need_me(PLANT)
    inp = drive_direct()
    out = PLANT_OUT + ["branch"]
    res, log = me_simulate(PLANT, DIRECT_STOP, inp, start_values=DIRECT, output=out)
    events = state_events(res, input_step_times(inp))
    t, b = res["time"], res["branch"]
    idx = np.flatnonzero(np.diff(b) != 0) + 1
    switches = [(float(t[i]), int(b[i - 1]), int(b[i])) for i in idx]
    print(f"direct branch changes (ME): {switches}; state events {events}")
    # two direct changes, each one a located state event and nothing else an event
    assert [(a, c) for _, a, c in switches] == [(1, -1), (-1, 1)], switches
    assert len(events) == 2, events
    assert [s[0] for s in switches] == pytest.approx(events, abs=0)
    assert DIRECT_AT < events[0] < DIRECT_AT + 0.01 and 2.5 < events[1] < 3.5, events
    check_events_logged_once(log, events, "direct branch change")
    # the second lies inside both bands: R_dot jumps there (cooling rate on the left, the heating
    # rate, starting from 0, on the right), which is what makes the event necessary
    i = np.flatnonzero(t == events[1])
    xa, xm = phase_arguments(res[i[-1]], DIRECT)
    assert 0.0 < xa < math.pi and 0.0 < xm < math.pi, (xa, xm)
    left = (res["R_m"][i[0]] - res["R_m"][i[0] - 1]) / (t[i[0]] - t[i[0] - 1])
    right = (res["R_m"][i[-1] + 2] - res["R_m"][i[-1] + 1]) / (t[i[-1] + 2] - t[i[-1] + 1])
    print(f"at t = {events[1]:.6f} s: xA {xa:.3f}, xM {xm:.3f}, dR/dt left {left:.2e}/s, right {right:.2e}/s")
    assert left > 1e-3 and abs(right) < left / 10, (left, right)
    # the CS plant, whose substeps do not locate the change, converges towards the ME result
    samples = np.round(np.arange(0.1, DIRECT_STOP + 1e-9, 0.1), 10)
    err = {}
    for n in (5, 50, 200):
        cs = mx.cs_plant(PLANT, inp, DIRECT_STOP, n, out, start_values=DIRECT)
        err[n] = (max_dtheta(cs, res, samples),
                  max(abs(float(row_at(cs, s)["R_m"]) - float(row_at(res, s)["R_m"])) for s in samples))
        ch = np.flatnonzero(np.diff(cs["branch"]) != 0) + 1
        # the CS change falls in the communication step that holds the ME event
        assert [int(cs["branch"][j]) for j in ch] == [-1, 1], n
        for j, te in zip(ch, events):
            assert cs["time"][j] - TS - 1e-9 <= te <= cs["time"][j] + 1e-9, (n, cs["time"][j], te)
    print("CS against ME: " + ", ".join(f"n_sub {n}: dtheta {a:.1e} deg, dR {r:.1e}" for n, (a, r) in err.items()))
    assert err[200][0] < err[50][0] < err[5][0], err
    assert err[200][0] < 1e-5 and err[200][1] < 1e-7, err


# 4c. sigma_limit: over_stress changes at located events, like over_temperature
def test_over_stress_changes_at_located_events():
    need_me(PLANT)
    limit = 400e6  # case 1 peaks near 520 MPa (§9)
    inp, stop = drive_case1()
    res, log = me_simulate(PLANT, stop, inp, start_values={"sigma_limit": limit}, output=PLANT_OUT + ["over_stress"])
    events = state_events(res, input_step_times(inp))
    sw = changes(res, "over_stress")
    assert [v for _, v, _ in sw] == [True, False], sw
    assert all(at_event for _, _, at_event in sw), sw
    for t, _, _ in sw:
        assert any(abs(t - e) <= 1e-12 for e in events), (t, events)
        i = np.flatnonzero(res["time"] == t)
        sig = float(res["sigma"][i[-1]])
        assert abs(sig - limit) < 1e3, (t, sig)  # located to well within 1 kPa of the limit
    warned = [m for st, _, m in log if "wire stress above sigma_limit" in m]
    assert len(warned) == 1, warned
    base = state_events(me_case("case1")[0], input_step_times(inp))
    assert len(events) == len(base) + 2, (events, base)
    print(f"over_stress from {sw[0][0]:.6f} s to {sw[1][0]:.6f} s; state events {len(base)} -> {len(events)}")


# 5. 100 slack/taut pairs
def cs_pulse_switches(n_sub=5):
    inp, stop = drive_pulses()
    r = cs_plant(inp, stop, n_sub, output=["taut", "T_wire"])
    return changes(r, "taut"), float(np.max(r["T_wire"]))


def check_pulse_switches(sw, tol=0.0):
    assert len(sw) == 2 * PULSES, len(sw)
    assert [v for _, v, _ in sw] == [False, True] * PULSES
    for j in range(PULSES):
        (ts, _, _), (tt, _, _) = sw[2 * j], sw[2 * j + 1]
        ps, pt = ts - j * PULSE_PERIOD, tt - j * PULSE_PERIOD
        assert SLACK_PHASE[0] - tol <= ps <= SLACK_PHASE[1] + tol, (j, ps)
        assert TAUT_PHASE[0] - tol <= pt <= TAUT_PHASE[1] + tol, (j, pt)


@pytest.mark.slow  # 400 s of CS
def test_the_pulse_drive_makes_100_slack_pairs_in_cs():
    sw, tmax = cs_pulse_switches()
    check_pulse_switches(sw)
    assert tmax - ZERO_C < 145.0


@pytest.mark.slow  # 400 s of ME with 200 input and 200 state events
def test_100_slack_pairs_in_model_exchange():
    need_me(PLANT)
    inp, stop = drive_pulses()
    res, log = me_simulate(PLANT, stop, inp, output=PLANT_OUT, output_interval=0.01)
    events = state_events(res, input_step_times(inp))
    sw = changes(res, "taut")
    assert all(at_event for _, _, at_event in sw)
    check_pulse_switches(sw)
    assert len(events) == 2 * PULSES, f"{len(events)} state events"
    assert sorted(t for t, _, _ in sw) == pytest.approx(events, abs=0)
    assert changes(res, "over_temperature") == []
    check_events_logged_once(log, events, "100 pulses")
    cs, _ = cs_pulse_switches()
    worst = max(abs(a[0] - b[0]) for a, b in zip(sw, cs))
    print(f"ME switch times vs CS (n_sub 5, 5 ms grid): max {worst:.4f} s")
    assert worst <= 2 * TS


# 6. SmaWireActuator: ME against CS at n_sub = 1000
ACT_X, ACT_LAG, ACT_W, ACT_STOP = 0.008, 1.0, 2.0 * math.pi / 20.0, 20.0
ACT_NSUB = 1000


def act_x(t):
    return ACT_X * (1.0 - np.cos(ACT_W * (t - ACT_LAG))) / 2.0


def act_v(t):
    return ACT_X * ACT_W * np.sin(ACT_W * (t - ACT_LAG)) / 2.0


def act_current(k):
    return 0.1 - 0.1 * np.cos(ACT_W * k * TS)


def actuator_cs():
    inst = Fmu.get(ACTUATOR).instance("act-cs")
    inst.init(n_sub=ACT_NSUB)
    out = []
    n = int(round(ACT_STOP / TS))
    for k in range(n + 1):
        out.append(inst.get_reals(["F_wire", "T_wire", "R_m", "sigma"]) + [inst.get("taut")])
        if k == n:
            break
        t = k * TS
        inst.set(current=act_current(k), x_tendon=act_x(t), v_tendon=act_v(t))
        inst.step(TS)
    inst.free()
    return np.array(out)


def actuator_input():
    """current held over each 5 ms (steps at t_k - EPS); x and v smooth, sampled every 1 ms (FMPy
    interpolates linearly: error X w^2 h^2 / 8 = 1e-10 m)."""
    n = int(round(ACT_STOP / TS))
    per = int(round(TS / 1e-3))
    rows = []  # (time, index of the current held)
    for m in range(int(round(ACT_STOP / 1e-3)) + 1):
        k = m // per
        if m % per == 0 and k > 0:
            rows += [(k * TS - EPS, k - 1), (k * TS - EPS, k)]
        rows.append((m * 1e-3, min(k, n)))
    t = np.array([r[0] for r in rows])
    arr = np.zeros(t.size, dtype=[("time", np.double), ("current", np.double), ("x_tendon", np.double),
                                  ("v_tendon", np.double)])
    arr["time"] = t
    arr["current"] = act_current(np.array([r[1] for r in rows]))
    arr["x_tendon"] = act_x(t)
    arr["v_tendon"] = act_v(t)
    assert np.all(np.diff(t) >= 0)
    return arr


def test_actuator_input_table_holds_the_cs_current():
    tab = actuator_input()
    n = int(round(ACT_STOP / TS))
    for k in (0, 1, 7, n - 1):
        i = np.flatnonzero(np.abs(tab["time"] - (k * TS + 2e-3)) < 1e-9)
        assert tab["current"][i[0] - 1] == act_current(k) or tab["current"][i[0]] == act_current(k)
    pairs = np.flatnonzero(np.diff(tab["time"]) == 0)
    assert len(pairs) == n
    for i in pairs[:5]:
        k = int(round((tab["time"][i] + EPS) / TS))
        assert (tab["current"][i], tab["current"][i + 1]) == (act_current(k - 1), act_current(k))


@pytest.mark.slow  # 4000 input events
def me_actuator(rtol=1e-10):
    """SmaWireActuator as ME under one CVode (BDF, its 2 states, its 3 event indicators as root
    functions), with the tendon inputs set inside every right-hand side and root evaluation, as a
    tool integrating the wire with its own mechanics does: on [t_k, t_k+1) the current is u_k and
    the tendon moves as x(t) = x_k + v_k (t - t_k) with v_k (the CS actuator's first-order hold).
    Each t_k is a stop of CVode where the held inputs change (an event iteration, a restart).
    fmi2CompletedIntegratorStep after every accepted step. Returns the outputs at t_k, k = 0..N,
    and the times of the located state events."""
    f = Fmu.get(ACTUATOR)
    v = f.vars
    a, _sink = me_instance(ACTUATOR, "act-me")
    n = int(round(ACT_STOP / TS))
    vr = {name: v[name].valueReference for name in ("current", "x_tendon", "v_tendon")}
    out_vrs = [v[name].valueReference for name in ("F_wire", "T_wire", "R_m", "sigma")]
    taut_vr = v["taut"].valueReference
    held = {"k": 0}

    def set_inputs(t):
        k = held["k"]
        tk = k * TS
        a.setReal([vr["current"], vr["x_tendon"], vr["v_tendon"]],
                  [float(act_current(k)), float(act_x(tk) + act_v(tk) * (t - tk)), float(act_v(tk))])

    def set_time(t):
        a.setTime(t)
        set_inputs(t)

    rows, events = [], []
    try:
        a.setupExperiment(startTime=0.0)
        a.enterInitializationMode()
        set_inputs(0.0)
        a.exitInitializationMode()
        event_iteration(a)
        a.enterContinuousTimeMode()
        solver = CVodeSolver(nx=2, nz=Fmu.get(ACTUATOR).md.numberOfEventIndicators, get_x=a.getContinuousStates, set_x=a.setContinuousStates,
                             get_dx=a.getDerivatives, get_z=a.getEventIndicators,
                             get_nominals=a.getNominalsOfContinuousStates, set_time=set_time, input=_NoInput(),
                             startTime=0.0, maxStep=TS, relativeTolerance=rtol, maxNumSteps=100000)
        tret = c_double(0.0)

        def record():
            rows.append(list(a.getReal(out_vrs)) + [a.getBoolean([taut_vr])[0]])

        record()
        t, k = 0.0, 0
        while k < n:
            t_next = (k + 1) * TS
            _set_stop_time(solver.cvode_mem, t_next)
            flag = CVode(solver.cvode_mem, t_next, solver.x, byref(tret), CV_ONE_STEP)
            assert flag in (CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN), f"CVode flag {flag} at t = {t}"
            t = tret.value
            set_time(t)
            a.setContinuousStates(solver.px, 2)
            enter, term = a.completedIntegratorStep()
            assert not term
            if flag == CV_ROOT_RETURN or enter:
                events.append(t)
            if flag == CV_TSTOP_RETURN:
                k += 1
                held["k"] = k
            if flag in (CV_ROOT_RETURN, CV_TSTOP_RETURN) or enter:
                a.enterEventMode()
                set_time(t)
                event_iteration(a)
                a.enterContinuousTimeMode()
                solver.reset(t)
            if flag == CV_TSTOP_RETURN:
                record()
        a.terminate()
    finally:
        a.freeInstance()
    return np.array(rows), events


def test_actuator_model_exchange_matches_its_cs_at_high_n_sub():
    """Tolerances: the CS actuator converges in first order in n_sub (max differences n_sub 50 vs 800:
    4.6e-4 N, 2.8e-5 in R; 200 vs 800: 9.2e-5 N, 5.7e-6), so at n_sub = 1000 it is within about
    2.5e-5 N and 1.5e-6 in R of its limit. The ME run integrates the same inputs (the current held,
    the tendon's first-order hold over each 5 ms, set in every right-hand side), so the two differ by
    the CS actuator's error and CVode's: limits 1e-3 N, 5e-5 in R, 1e-4 K (CVode's T error at rtol
    1e-10, as for the plant's reference tables). (FMPy's simulate_fmu sets
    inputs only at its root-function calls and output points, so under it a moving tendon is held
    over each solver step: not a test of the FMU.)"""
    need_me(ACTUATOR)
    me_rows, events = me_actuator()
    cs = actuator_cs()
    # from t_1: at t_0 the CS run reads its outputs before it sets the first tendon input
    d = np.abs(me_rows[1:, :4] - cs[1:, :4]).max(axis=0)
    print(f"actuator ME vs CS n_sub {ACT_NSUB}: max |dF| {d[0]:.2e} N, |dT| {d[1]:.2e} K, |dR| {d[2]:.2e}, "
          f"|dsigma| {d[3] / 1e6:.2e} MPa; state events at {[round(e, 5) for e in events]}")
    assert d[0] <= 1e-3 and d[1] <= 1e-4 and d[2] <= 5e-5, d
    n = int(round(ACT_STOP / TS))
    cs_t = np.arange(n + 1) * TS
    cs_sw = cs_t[1:][np.diff(cs[:, 4]) != 0]
    me_sw = cs_t[1:][np.diff(me_rows[:, 4]) != 0]
    assert len(cs_sw) == 4 and len(events) == 4, (events, cs_sw)
    # taut changes only at the located events, within the 5 ms sample of the CS switch
    assert max(abs(a - b) for a, b in zip(events, cs_sw)) <= TS
    assert np.array_equal(me_sw, cs_sw), (me_sw, cs_sw)


# 7. the sampled FMUs
KIND = {"ANFTSMC": 0, "ESMC": 1}
CTRL_OUT = ["current", "u_raw", "s", "theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat"]
CTRL_CASES = [("ANFTSMC", "pre-filter"), ("ANFTSMC", "bypass"), ("ESMC", "pre-filter"), ("ESMC", "bypass")]


def set_by_name(m, md_vars, values):
    for name, v in values.items():
        var = md_vars[name]
        if var.type == "Real":
            m.setReal([var.valueReference], [float(v)])
        elif var.type == "Integer":
            m.setInteger([var.valueReference], [int(v)])
        else:
            m.setBoolean([var.valueReference], [bool(v)])


def get_by_name(m, md_vars, names):
    out = []
    for name in names:
        var = md_vars[name]
        g = {"Real": m.getReal, "Integer": m.getInteger}.get(var.type, m.getBoolean)
        out.append(g([var.valueReference])[0])
    return out


def event_iteration(m):
    while True:
        need, term, _, _, defined, nxt = m.newDiscreteStates()
        assert not term
        if not need:
            return defined, nxt


def me_sampled_run(path, n, params, inputs, outputs, order="continuous"):
    """Drive a sampled ME FMU by hand as an importer does: init with params and inputs(0), then at
    each time event t_k = k Ts: fmi2SetTime(t_k), the inputs for [t_k, t_k+1) (set in continuous-time
    mode before fmi2EnterEventMode, as FMPy and fmuCheck do, the discrete ones in event mode; or all
    in event mode), the event iteration.
    Returns the outputs after each event (row 0: after initialization). Also checks the time events
    are exactly t0 + k Ts, that the outputs do not change between events, and that
    fmi2CompletedIntegratorStep asks for no event."""
    md_vars = Fmu.get(path).vars
    m, sink = me_instance(path, f"{path.stem}-me")
    try:
        m.setupExperiment(startTime=0.0)
        m.enterInitializationMode()
        set_by_name(m, md_vars, params)
        set_by_name(m, md_vars, inputs(0))
        m.exitInitializationMode()
        defined, nxt = event_iteration(m)
        m.enterContinuousTimeMode()
        rows = [get_by_name(m, md_vars, outputs)]
        for k in range(1, n + 1):
            t_k = 0.0 + k * TS
            assert defined and nxt == t_k, f"next event {nxt!r} (defined {defined}), want t0 + {k} Ts = {t_k!r}"
            m.setTime(t_k - TS / 2)  # mid-interval: outputs held
            assert get_by_name(m, md_vars, outputs) == rows[-1]
            enter, term = m.completedIntegratorStep()
            assert not enter and not term
            m.setTime(t_k)
            values = inputs(k)
            # FMI 2.0: in continuous-time mode only continuous Real inputs may be set; discrete
            # ones (object, posture, contact_i) in event mode
            early = {n: v for n, v in values.items()
                     if order == "continuous" and md_vars[n].type == "Real" and md_vars[n].variability == "continuous"}
            set_by_name(m, md_vars, early)
            m.enterEventMode()
            set_by_name(m, md_vars, {n: v for n, v in values.items() if n not in early})
            defined, nxt = event_iteration(m)
            m.enterContinuousTimeMode()
            rows.append(get_by_name(m, md_vars, outputs))
        m.terminate()
    finally:
        m.freeInstance()
    return rows, sink.log


def cs_sampled_run(path, n, params, inputs, outputs):
    """The same inputs through CS: row k+1 after the doStep from t_k on inputs(k)."""
    inst = Fmu.get(path).instance(f"{path.stem}-cs")
    inst.s.setupExperiment(startTime=0.0)
    inst.s.enterInitializationMode()
    inst.set(**params)
    inst.set(**inputs(0))
    inst.s.exitInitializationMode()
    rows = [list(inst.get(*outputs)) if len(outputs) > 1 else [inst.get(*outputs)]]
    for k in range(n):
        inst.set(**inputs(k))
        inst.s.doStep(k * TS, TS)
        rows.append(list(inst.get(*outputs)) if len(outputs) > 1 else [inst.get(*outputs)])
    inst.free()
    return rows


def ctrl_inputs(mode):
    from test_controller_fmu import scripted

    def inputs(k):
        y, ref = scripted(mode, k)
        return {"theta_meas": rad(y), "theta_ref": rad(ref[0]), "dtheta_ref": rad(ref[1]),
                "ddtheta_ref": rad(ref[2]), "dddtheta_ref": rad(ref[3])}
    return inputs


def ctrl_params(kind, mode):
    return {"kind": KIND[kind], "use_prefilter": mode == "pre-filter"}


def check_controller_rows(case, rows_fn):
    from test_controller_fmu import check_table
    worst = 0.0
    for k, want in check_table()[case]:
        got = rows_fn(k)
        for g, w, name in zip(got, want, CTRL_OUT):
            assert abs(g - w) <= 1e-9 * abs(w) + 1e-12, f"{case} k={k} {name}: got {g!r}, want {w!r}"
            worst = max(worst, abs(g - w) / abs(w) if abs(w) > 1e-3 else abs(g - w))
    return worst


def to_deg_units(v):
    return [v[0], v[1], v[2]] + [deg(x) for x in v[3:]]


@pytest.mark.parametrize("order", ["continuous", "event"])
@pytest.mark.parametrize("case", CTRL_CASES, ids=lambda c: "/".join(c))
def test_controller_model_exchange_reproduces_the_check_values(case, order):
    need_me(CONTROLLER)
    kind, mode = case
    rows, log = me_sampled_run(CONTROLLER, 400, ctrl_params(kind, mode), ctrl_inputs(mode), CTRL_OUT, order)
    worst = check_controller_rows(case, lambda k: to_deg_units(rows[k]))
    cs = cs_sampled_run(CONTROLLER, 400, ctrl_params(kind, mode), ctrl_inputs(mode), CTRL_OUT)
    assert rows == cs, "ME outputs equal the CS outputs sample for sample"
    print(f"{case} ({order}): worst relative deviation {worst:.2e}")


def test_controller_model_exchange_through_fmpy_simulate():
    """The same with FMPy's own ME loop: the inputs as a table with a step at t_k - EPS, the time
    events of the FMU merged with the output points k Ts; the row after each event is row k."""
    need_me(CONTROLLER)
    case = ("ANFTSMC", "pre-filter")
    scripted_inputs = ctrl_inputs(case[1])
    n = 400

    def inputs(k):
        return {**scripted_inputs(k), "current_applied": 0.0}  # unused (use_current_input false)
    names = list(inputs(0))
    rows = [(0.0, *inputs(0).values())]
    for k in range(1, n + 1):
        a, b = inputs(k - 1), inputs(k)
        rows += [(k * TS - EPS, *a.values()), (k * TS - EPS, *b.values())]
    rows.append(((n + 1) * TS, *inputs(n).values()))
    inp = np.array(rows, dtype=[("time", np.double)] + [(c, np.double) for c in names])
    res, _ = me_simulate(CONTROLLER, n * TS, inp, start_values=ctrl_params(*case), output=CTRL_OUT,
                         output_interval=TS)
    worst = check_controller_rows(case, lambda k: to_deg_units([row_at(res, k * TS)[c] for c in CTRL_OUT]))
    print(f"FMPy simulate_fmu ME {case}: worst relative deviation {worst:.2e}")


def grasp_inputs(k):
    """Fingers closing over 2 s on a sphere (object 2), then a table-tennis ball (3) from 2.5 s, with
    a deterministic wobble; omega the derivative of theta."""
    t = k * TS
    obj = 2 if t < 2.5 else 3
    out = {"object": obj}
    for i in range(1, 6):
        a = 1.3 * (0.4 + 0.12 * i)
        ph = 0.3 * i
        th = a * min(1.0, t / 2.0) * (1.0 + 0.05 * math.sin(7.0 * t + ph))
        om = (a / 2.0 if t < 2.0 else 0.0) * (1.0 + 0.05 * math.sin(7.0 * t + ph)) + \
            a * min(1.0, t / 2.0) * 0.35 * math.cos(7.0 * t + ph)
        out[f"theta_{i}"] = th
        out[f"omega_{i}"] = om
    return out


def command_inputs(k):
    """Postures 0, 4 (spherical grip) from 0.5 s, 3 (cylindrical) from 2 s; fingers following the
    references loosely; touch sensors closing one after another and one releasing."""
    t = k * TS
    posture = 0 if t < 0.5 else 4 if t < 2.0 else 3
    out = {"posture": posture}
    for i in range(1, 6):
        out[f"theta_{i}"] = 0.9 * min(1.0, max(0.0, t - 0.5)) * (0.5 + 0.1 * i)
        out[f"contact_{i}"] = (1.0 + 0.15 * i <= t < 1.8) or (t >= 2.3 + 0.1 * i)
    return out


SAMPLED = {
    "GraspObject": (GRASP, grasp_inputs, ["tau_1", "contact_1", "tau_2", "contact_2", "tau_3", "contact_3", "tau_4",
                                          "contact_4", "tau_5", "contact_5", "held", "grip_min"]),
    "HandCommand": (COMMAND, command_inputs, [f"theta_ref_{i}" for i in range(1, 6)]),
}


@pytest.mark.parametrize("order", ["continuous", "event"])
@pytest.mark.parametrize("name", list(SAMPLED))
def test_sampled_fmu_model_exchange_equals_its_cs_sample_for_sample(name, order):
    path, inputs, outputs = SAMPLED[name]
    need_me(path)
    n = 800
    me, _ = me_sampled_run(path, n, {}, inputs, outputs, order)
    cs = cs_sampled_run(path, n, {}, inputs, outputs)
    for k, (a, b) in enumerate(zip(me, cs)):
        assert a == b, f"{name} k={k}: ME {a} != CS {b}"


@pytest.mark.parametrize("name", list(SAMPLED))
def test_sampled_cs_drives_are_not_trivial(name):
    """Runs today: the CS half of the drives above moves every output."""
    path, inputs, outputs = SAMPLED[name]
    cs = np.array(cs_sampled_run(path, 800, {}, inputs, outputs), dtype=float)
    moving = [o for o, col in zip(outputs, cs.T) if np.ptp(col) > 0]
    print(f"{name}: outputs that move: {moving}")
    assert len(moving) >= len(outputs) - 1, moving


# 8. the closed loop as ME: plant and controller of SmaFingerLoop.ssp integrated together, Exp. b
LOOP_SSP = DIST / "SmaFingerLoop.ssp"
EXP_B_LEVELS = (10.0, 20.0, 30.0, 20.0, 10.0, 20.0)  # deg, 10 s each (Exp. b)
EXP_B_END = 60.0
CV_ONE_STEP, CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN = 2, 0, 1, 2
_set_stop_time = sundials_cvode.CVodeSetStopTime
_set_stop_time.argtypes, _set_stop_time.restype = [c_void_p, c_double], c_int


def exp_b_ref(k):
    """r_k in rad: level[floor(k / 2000)], the last level held at k = N."""
    return rad(EXP_B_LEVELS[min(k // 2000, len(EXP_B_LEVELS) - 1)])


class _NoInput:
    """CVodeSolver's root function applies an input table; the loop sets the inputs itself."""

    def apply(self, *args, **kw):
        pass


def me_closed_loop(stop=EXP_B_END, kind=0, rtol=1e-10):
    """Plant and controller of SmaFingerLoop.ssp as ME, integrated together by one CVode (BDF, the
    plant's 5 states, its 3 event indicators as root functions) in one-step mode:

    * time events: the controller's nextEventTime (asserted to be exactly k·Ts), reached as CVode's
      stop time. There, as the Jacobi master at t_k: the controller's inputs are set from the plant's
      theta(t_k) and r_k, both FMUs enter event mode, the controller's event iteration gives u_k, the
      plant's current is set to it (in event mode), the plant's event iteration, both back to
      continuous time, CVode restarted;
    * state events: a sign change of the plant's event indicators, located by CVode's root finding;
      the plant's event iteration at the root, CVode restarted;
    * fmi2CompletedIntegratorStep of both after every accepted CVode step (a step event requested
      there is handled as a state event of the plant).

    Recorded at k = 0..N as the Jacobi master records: the plant's outputs at t_k, the reference r_k
    and the current u_k applied on [t_k, t_k+1)."""
    ssd = read_ssd(str(LOOP_SSP))
    d = extract(str(LOOP_SSP))
    src = {c.name: f"{d}/{c.source}" for c in ssd.system.elements}
    pv = Fmu.get(src["plant"]).vars
    cv = Fmu.get(src["controller"]).vars
    p, p_sink = me_instance(src["plant"], "plant")
    c, c_sink = me_instance(src["controller"], "controller")
    params = [(q.name, q.value) for q in ssd.system.parameterBindings[0].parameterValues[0].parameters]
    n = int(round(stop / TS))
    rec = {k: np.empty(n + 1) for k in ("theta", "current", "theta_d", "theta_ref")}
    info = {"state_events": [], "time_events": 0, "steps": 0, "step_events": 0}
    try:
        for m in (p, c):
            m.setupExperiment(startTime=0.0)
            m.enterInitializationMode()
        for name, value in params:  # the system's parameter set (controller.theta_ref = 20 deg)
            comp, var = name.split(".", 1)
            set_by_name({"plant": p, "controller": c}[comp], {"plant": pv, "controller": cv}[comp], {var: value})
        set_by_name(c, cv, {"kind": kind, "theta_ref": exp_b_ref(0)})
        last = None
        for _ in range(4):  # settle the connections in initialization mode
            th, = get_by_name(p, pv, ["theta"])
            u, = get_by_name(c, cv, ["current"])
            set_by_name(c, cv, {"theta_meas": th})
            set_by_name(p, pv, {"current": u})
            if last == (th, u):
                break
            last = (th, u)
        for m in (p, c):
            m.exitInitializationMode()
        event_iteration(p)
        defined, t_next = event_iteration(c)
        for m in (p, c):
            m.enterContinuousTimeMode()

        nx, nz = 5, Fmu.get(PLANT).md.numberOfEventIndicators
        solver = CVodeSolver(nx=nx, nz=nz, get_x=p.getContinuousStates, set_x=p.setContinuousStates,
                             get_dx=p.getDerivatives, get_z=p.getEventIndicators,
                             get_nominals=p.getNominalsOfContinuousStates, set_time=p.setTime, input=_NoInput(),
                             startTime=0.0, maxStep=TS, relativeTolerance=rtol, maxNumSteps=100000)
        tret = c_double(0.0)

        def record(k):
            rec["theta"][k], = get_by_name(p, pv, ["theta"])
            rec["current"][k], rec["theta_d"][k] = get_by_name(c, cv, ["current", "theta_d"])
            rec["theta_ref"][k] = exp_b_ref(k)

        def plant_event(t):
            p.enterEventMode()
            event_iteration(p)
            p.enterContinuousTimeMode()
            solver.reset(t)

        record(0)
        t, k = 0.0, 0
        while k < n:
            assert defined and t_next == (k + 1) * TS, \
                f"next event {t_next!r} (defined {defined}), want {(k + 1) * TS!r}"
            _set_stop_time(solver.cvode_mem, t_next)
            flag = CVode(solver.cvode_mem, t_next, solver.x, byref(tret), CV_ONE_STEP)
            assert flag in (CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN), f"CVode flag {flag} at t = {t}"
            t = tret.value
            p.setTime(t)
            p.setContinuousStates(solver.px, nx)
            c.setTime(t)
            info["steps"] += 1
            step_event = False
            for m in (p, c):
                enter, term = m.completedIntegratorStep()
                assert not term
                step_event |= enter
            if flag == CV_ROOT_RETURN:
                info["state_events"].append(t)
            info["step_events"] += int(step_event)
            if flag == CV_ROOT_RETURN or step_event:
                plant_event(t)
            if flag == CV_TSTOP_RETURN:
                assert t == t_next, (t, t_next)
                k += 1
                th, = get_by_name(p, pv, ["theta"])
                set_by_name(c, cv, {"theta_meas": th, "theta_ref": exp_b_ref(k)})
                c.enterEventMode()
                p.enterEventMode()
                defined, t_next = event_iteration(c)
                u, = get_by_name(c, cv, ["current"])
                set_by_name(p, pv, {"current": u})
                event_iteration(p)
                for m in (p, c):
                    m.enterContinuousTimeMode()
                solver.reset(t)
                info["time_events"] += 1
                record(k)
        for m in (p, c):
            m.terminate()
    finally:
        p.freeInstance()
        c.freeInstance()
    rec["info"] = {**info, "plant_log": p_sink.log, "controller_log": c_sink.log}
    return rec


def cs_closed_loop(stop=EXP_B_END, n_sub=200, kind=0):
    """The same system through CS, with tests/cosim.py's Jacobi master (the Rust master's operations)."""
    m = cosim.Master(LOOP_SSP)
    spec = {"target": "controller.theta_ref", "unit": "deg",
            "steps": {"levels": list(EXP_B_LEVELS), "every": "10 s"}}
    cols = m.run(stop, start=[("controller.kind", kind, None), ("plant.n_sub", n_sub, None)],
                 stimuli=[("controller.theta_ref", cosim.stimulus(spec))],
                 record=["plant.theta", "controller.current", "controller.theta_d", "controller.theta_ref"])
    return {"theta": cols["plant.theta"], "current": cols["controller.current"], "theta_d": cols["controller.theta_d"],
            "theta_ref": cols["controller.theta_ref"]}


def exp_b_metrics(rec, stop=EXP_B_END, band=0.5, steady=2.0):
    """Exp. b's metrics as cosim/src/metrics.rs computes them, per 10 s step: RMSE of theta - r,
    overshoot, settling time (0.5 deg band; None: not settled), steady-state error (last 2 s); the
    control TV over the run and the RMS of theta - theta_d."""
    y, r = deg(rec["theta"]), deg(rec["theta_ref"])
    out = {}
    levels = [0.0, *EXP_B_LEVELS]
    for j in range(min(6, int(round(stop / 10.0)))):
        a, b = int(round(10.0 * j / TS)), int(round(10.0 * (j + 1) / TS))
        r_old, r_new = levels[j], levels[j + 1]
        w = np.arange(a, b)
        out[f"step {j + 1} RMSE"] = float(np.sqrt(np.mean((y[w] - r[w]) ** 2)))
        over = np.max(y[w] - r_new) if r_new >= r_old else np.max(r_new - y[w])
        out[f"step {j + 1} overshoot"] = float(max(0.0, over))
        outside = np.flatnonzero(np.abs(y[w] - r_new) > band)
        if outside.size == 0:
            st = 0.0
        elif outside[-1] == len(w) - 1:
            st = None
        else:
            st = (a + outside[-1] + 1) * TS - a * TS
        out[f"step {j + 1} settling time"] = st
        tail = w[w * TS >= b * TS - steady]
        out[f"step {j + 1} steady-state error"] = float(np.mean(np.abs(y[tail] - r_new)))
    out["control TV"] = float(np.sum(np.abs(np.diff(rec["current"]))))
    out["RMS theta - theta_d"] = float(np.sqrt(np.mean((y - deg(rec["theta_d"])) ** 2)))
    return out


def metrics_agree(a, b, rel=1e-3):
    """Relative agreement of two metric values (settling times: both None, or within rel)."""
    if a is None or b is None:
        return a is b
    return abs(a - b) <= rel * max(abs(a), abs(b)) + 1e-12


@pytest.mark.slow  # 12000 time events and 150000 CVode steps in a Python master (20-45 s), and the CS loop
@pytest.mark.parametrize("kind", ["ANFTSMC", "ESMC"])
def test_closed_loop_model_exchange_matches_the_jacobi_cs_loop(kind):
    """Exp. b (multi-step set point, pre-filter mode, plant from rest, 60 s) on SmaFingerLoop.ssp with
    both FMUs as ME in one CVode, against the CS Jacobi loop of the same .ssp at the plant's
    n_sub = 200: the controller's time events at exactly k Ts make the ME loop sample, hold and delay
    as the Jacobi master does (§11.3), so the two differ only by the plant's integration. Every
    Exp. b metric (per step: RMSE, overshoot, settling time, steady-state error; the control TV, the
    RMS against the filtered reference) agrees within 0.1 %."""
    need_me(PLANT)
    need_me(CONTROLLER)
    me = me_closed_loop(kind=KIND[kind])
    cs = cs_closed_loop(n_sub=200, kind=KIND[kind])
    info = me["info"]
    n = int(round(EXP_B_END / TS))
    assert info["time_events"] == n
    assert np.array_equal(me["theta_ref"], cs["theta_ref"])
    d_theta = float(np.max(np.abs(deg(me["theta"] - cs["theta"]))))
    d_u = float(np.max(np.abs(me["current"] - cs["current"])))
    print(f"{kind}: ME loop {info['steps']} CVode steps, {info['time_events']} time events, "
          f"{len(info['state_events'])} state events, {info['step_events']} step events; "
          f"max |dtheta| ME - CS(n_sub 200) {d_theta:.2e} deg, max |du| {d_u:.2e} A")
    mm, mc = exp_b_metrics(me), exp_b_metrics(cs)
    worst = 0.0
    for name in mm:
        a, b = mm[name], mc[name]
        rel = 0.0 if a is None or b is None or max(abs(a), abs(b)) == 0 else abs(a - b) / max(abs(a), abs(b))
        worst = max(worst, rel)
        shown = ["not settled" if v is None else f"{v:.6g}" for v in (a, b)]
        print(f"  {name:32s} ME {shown[0]:>12}  CS {shown[1]:>12}  rel {rel:.1e}")
    bad = {k: (mm[k], mc[k]) for k in mm if not metrics_agree(mm[k], mc[k])}
    assert not bad, f"metrics that differ by more than 0.1 %: {bad}"
    print(f"  worst relative difference {worst:.1e}")
    # the sanity of the loop itself: it tracks (steps 2..6 settle in 10 s)
    assert all(mm[f"step {j} settling time"] is not None for j in range(2, 7)), mm
