"""SmaWireActuator.fmu through FMPy, with input a hand model could send it: a wire pushed
into compression goes slack (sigma = 0, F_wire = 0, taut false) and taut again; NaN and
out-of-range tendon motion are refused with fmi2Error and a message, the values kept;
large but legal motion warns; and no input sequence makes an output NaN."""

import math

import numpy as np
import pytest

from fmu import DIST, ERROR, OK, TS, WARNING, Fmu

ACTUATOR = DIST / "SmaWireActuator.fmu"
OUTPUTS = ["F_wire", "T_wire", "R_m", "sigma", "sigma_trial"]


def ready():
    inst = Fmu.get(ACTUATOR).instance()
    inst.init()
    return inst


def step(inst, **inputs):
    inst.set(**inputs)
    status = inst.raw_do_step(inst.t, TS)
    inst.k += 1
    inst.t = inst.k * TS
    return status


def test_a_wire_pushed_into_compression_goes_slack_and_comes_back():
    inst = ready()
    e, l0 = inst.get("E", "L0")
    sigma_ref = inst.get("sigma_ref")
    assert inst.get("taut") and inst.get("sigma") == pytest.approx(sigma_ref)
    # shortened beyond its free length: sigma_trial = sigma_ref - E x / L0 < 0
    x_free = sigma_ref * l0 / e
    assert step(inst, x_tendon=2 * x_free, v_tendon=0.0) == OK
    assert inst.get("sigma") == 0.0 and inst.get("F_wire") == 0.0 and not inst.get("taut")
    assert inst.get("sigma_trial") < 0
    assert all(math.isfinite(v) for v in inst.get_reals(OUTPUTS))
    # held slack for a while (no current): still slack, nothing drifts to NaN
    for _ in range(100):
        assert step(inst, x_tendon=2 * x_free, v_tendon=0.0) == OK
    assert not inst.get("taut") and inst.get("R_m") == 1.0
    # back to the reference length: taut at sigma_ref again
    assert step(inst, x_tendon=0.0, v_tendon=0.0) == OK
    assert inst.get("taut") and inst.get("sigma") == pytest.approx(sigma_ref, rel=1e-12)
    inst.free()


@pytest.mark.parametrize("name,value", [("x_tendon", math.nan), ("x_tendon", 2.0), ("x_tendon", -math.inf),
                                        ("v_tendon", math.nan), ("v_tendon", 1e3), ("current", math.nan)])
def test_nan_and_absurd_tendon_motion_are_refused(name, value):
    inst = ready()
    assert step(inst, x_tendon=1e-4, v_tendon=0.0, current=0.1) == OK
    before = inst.get(name)
    assert inst.raw_set_real(name, value) == ERROR
    msg = inst.messages()
    assert name in msg, msg
    # on this instance, the refused value was never taken (fmi2GetReal is allowed in the error state)
    assert inst.get(name) == before == (1e-4 if name == "x_tendon" else 0.0 if name == "v_tendon" else 0.1)
    # the instance is now in the error state, and says how to go on
    assert inst.raw_do_step(inst.t, TS) == ERROR
    last = inst.messages().splitlines()[-1]
    assert "fmi2Reset" in last and "fmi2FreeInstance" in last, last
    inst.free()


def test_large_legal_motion_warns_and_stays_finite():
    inst = ready()
    l0 = inst.get("L0")
    since = len(inst.log)
    status = step(inst, x_tendon=0.2 * l0, v_tendon=0.0)
    assert status == WARNING, inst.messages()
    assert any("beyond 10 %" in m for s, _, m in inst.log[since:] if s == WARNING)
    assert all(math.isfinite(v) for v in inst.get_reals(OUTPUTS))
    inst.free()


def test_no_input_sequence_makes_an_output_nan():
    rng = np.random.default_rng(20261216)
    inst = ready()
    area = math.pi * inst.get("d") ** 2 / 4
    for k in range(2000):
        x = float(rng.uniform(-1.0, 1.0)) if k % 50 == 0 else float(rng.normal(0, 1e-3))
        v = float(rng.uniform(-100.0, 100.0)) if k % 37 == 0 else float(rng.normal(0, 0.05))
        i = float(rng.uniform(-1.0, 5.0)) if k % 41 == 0 else float(rng.uniform(0.0, 0.4))
        status = step(inst, x_tendon=x, v_tendon=v, current=i)
        assert status in (OK, WARNING), (k, inst.messages().splitlines()[-1:])
        values = inst.get_reals(OUTPUTS)
        assert all(math.isfinite(v) for v in values), (k, values)
        f, _, r, sigma, trial = values
        # F >= 0, sigma >= 0 and R in [0, 1] hold by construction (a max and a clamp); what
        # can fail is how they are made: sigma is the taut trial stress or 0, and F is sigma times
        # the wire's area
        taut = inst.get("taut")
        assert (taut and sigma == trial) or (not taut and sigma == 0.0 and trial <= 0.0), (k, taut, sigma, trial)
        assert f == pytest.approx(sigma * area, rel=1e-12, abs=0.0), (k, f, sigma)
        assert 0.0 <= r <= 1.0
    inst.free()
