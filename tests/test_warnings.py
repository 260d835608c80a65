"""The warnings a user needs, through FMPy: the current input clipped (below 0, above
i_max), the wire above T_limit and its stress above sigma_limit, each an fmi2Warning on
the step where it begins, logged under logStatusWarning with what happened, once per
excursion; over_temperature and over_stress say the same as Boolean outputs. For every FMU with a wire (the plant, the actuator)."""

import pytest

from fmu import DIST, OK, TS, WARNING, Fmu

WIRED = [DIST / "SmaFingerPlant.fmu", DIST / "SmaWireActuator.fmu"]
ZERO_C = 273.15


def warnings(inst, since):
    return [(cat, msg) for status, cat, msg in inst.log[since:] if status == WARNING]


def step(inst, current):
    """One 5 ms step at `current`: its status and the warnings it logged."""
    since = len(inst.log)
    inst.set(current=current)
    status = inst.raw_do_step(inst.t, TS)
    inst.k += 1
    inst.t = inst.k * TS
    return status, warnings(inst, since)


@pytest.mark.parametrize("path", WIRED, ids=[p.stem for p in WIRED])
def test_clipped_current_warns_once_per_excursion(path):
    inst = Fmu.get(path).instance()
    inst.init()
    i_max = inst.get("i_max")
    status, w = step(inst, -0.1)
    assert status == WARNING and len(w) == 1, w
    cat, msg = w[0]
    assert cat == "logStatusWarning"
    assert "current input negative, clipped to 0" in msg and "(-0.1)" in msg and "t = 0.000000 s" in msg, msg
    assert step(inst, -0.2) == (OK, [])  # the same excursion
    assert step(inst, 0.1) == (OK, [])
    status, w = step(inst, 5.0)
    assert status == WARNING and "current input above i_max, clipped to i_max" in w[0][1] and "(5)" in w[0][1]
    assert step(inst, 5.0) == (OK, [])
    assert step(inst, i_max) == (OK, [])  # i_max itself is not clipped
    status, w = step(inst, -0.1)  # straight from one excursion into the other
    assert status == WARNING and "negative" in w[0][1]
    status, w = step(inst, 0.5)
    assert status == WARNING and "above i_max" in w[0][1]
    inst.free()


@pytest.mark.parametrize("path", WIRED, ids=[p.stem for p in WIRED])
def test_over_temperature_warns_when_the_wire_passes_t_limit(path):
    inst = Fmu.get(path).instance()
    inst.init(sigma_limit=1e12)  # 0.4 A also passes the default sigma_limit: its own test below
    t_limit = inst.get("T_limit")
    assert abs(t_limit - (150.0 + ZERO_C)) < 1e-9  # the documented default
    var = inst.fmu.vars["T_limit"]
    assert var.unit == "K" and var.displayUnit == "degC"
    crossings = []
    for heat in (True, False, True):
        for _ in range(int(4.0 / TS)):
            before = inst.get("T_wire")
            status, w = step(inst, 0.4 if heat else 0.0)
            after, over = inst.get("T_wire", "over_temperature")
            assert over == (after > t_limit)
            if before <= t_limit < after:
                assert status == WARNING and len(w) == 1, (inst.t, w)
                cat, msg = w[0]
                assert cat == "logStatusWarning" and "wire temperature above T_limit" in msg, msg
                value = float(msg.rsplit("(", 1)[1].rstrip(")"))
                assert 150.0 < value < after - ZERO_C + 1e-9, msg  # in degC, at its substep
                crossings.append(inst.t)
            else:
                assert status == OK and w == [], (inst.t, w)
    assert len(crossings) == 2, crossings  # once per excursion: heating, cooling, heating again
    inst.free()


@pytest.mark.parametrize("path", WIRED, ids=[p.stem for p in WIRED])
def test_t_limit_is_a_parameter_the_user_sets(path):
    inst = Fmu.get(path).instance()
    inst.init(T_limit=60.0 + ZERO_C)
    for _ in range(int(2.0 / TS)):
        status, w = step(inst, 0.2)
        if w:
            break
    assert w and inst.get("T_wire") > 60.0 + ZERO_C and inst.get("T_wire") < 61.0 + ZERO_C
    inst.free()
    bad = Fmu.get(path).instance()
    bad.s.setupExperiment(startTime=0.0)
    bad.s.enterInitializationMode()
    bad.set(T_limit=20.0 + ZERO_C)
    assert bad.raw("fmi2ExitInitializationMode") >= 3
    assert "T_limit = 20 degC <= Ta = 24 degC" in bad.messages(), bad.messages()
    bad.free()


@pytest.mark.parametrize("path", WIRED, ids=[p.stem for p in WIRED])
def test_over_stress_warns_when_the_wire_passes_sigma_limit(path):
    """sigma_limit / over_stress as T_limit / over_temperature (model reference §1.10): the
    plant's wire pulls against the return spring, the actuator's (tendon held at 0) isometric."""
    inst = Fmu.get(path).instance()
    inst.init()
    var = inst.fmu.vars["sigma_limit"]
    assert abs(inst.get("sigma_limit") - 600e6) < 1e-6 and var.unit == "Pa" and var.displayUnit == "MPa"
    inst.free()
    limit = 300e6
    inst = Fmu.get(path).instance()
    inst.init(sigma_limit=limit)
    crossings, peak = [], 0.0
    for heat in (True, False, True):
        for _ in range(int(4.0 / TS)):
            before = inst.get("sigma")
            status, w = step(inst, 0.3 if heat else 0.0)
            after, over = inst.get("sigma", "over_stress")
            peak = max(peak, after)
            assert over == (after > limit), (inst.t, after, over)
            stress = [m for _, m in w if "wire stress above sigma_limit" in m]
            if before <= limit < after:
                assert status == WARNING and len(stress) == 1, (inst.t, w)
                value = float(stress[0].rsplit("(", 1)[1].rstrip(")"))
                assert limit / 1e6 < value <= after / 1e6 + 1e-9, stress  # in MPa, at its substep
                crossings.append(inst.t)
            else:
                assert stress == [], (inst.t, w)
    assert len(crossings) == 2, (crossings, peak)  # once per excursion: heating, cooling, heating again
    inst.free()


@pytest.mark.parametrize("path", WIRED, ids=[p.stem for p in WIRED])
def test_sigma_limit_given_in_mpa_is_refused(path):
    bad = Fmu.get(path).instance()
    bad.s.setupExperiment(startTime=0.0)
    bad.s.enterInitializationMode()
    bad.set(sigma_limit=600.0)
    assert bad.raw("fmi2ExitInitializationMode") >= 3
    assert "sigma_limit = 600 Pa: must be >= 1 MPa" in bad.messages(), bad.messages()
    bad.free()


@pytest.mark.parametrize("path", WIRED, ids=[p.stem for p in WIRED])
def test_a_wire_that_starts_above_sigma_limit_is_warned_about_at_initialization(path):
    """No step sees the excursion begin, so fmi2ExitInitializationMode says it (fmi2Warning)."""
    start = {"sigma_limit": 50e6} if "Plant" in path.stem else {"sigma_limit": 300e6, "x_tendon": -0.002}
    inst = Fmu.get(path).instance()
    inst.s.setupExperiment(startTime=0.0)
    inst.s.enterInitializationMode()
    inst.set(**start)
    assert inst.raw("fmi2ExitInitializationMode") == WARNING
    msg = inst.messages()
    assert "the wire starts above sigma_limit" in msg, msg
    assert inst.get("over_stress") and inst.get("sigma") > start["sigma_limit"]
    status, w = step(inst, 0.0)  # not said again while it lasts
    assert not [m for _, m in w if "sigma_limit" in m], w
    inst.free()
    ok = Fmu.get(path).instance()
    ok.s.setupExperiment(startTime=0.0)
    ok.s.enterInitializationMode()
    assert ok.raw("fmi2ExitInitializationMode") == OK  # the defaults start below it
    assert not ok.get("over_stress")
    ok.free()
