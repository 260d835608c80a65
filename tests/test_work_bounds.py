"""One call never runs for hours, and a non-finite control law is never a current: through
FMPy, a step needing more than the per-call bound (10^7 RK4 substeps in the wire models,
10^7 samples in the controller) is fmi2Error naming the bound; Ts and beta1 outside the
ranges of docs/model-reference.md §2.10 are refused; a u_raw that overflows is fmi2Error,
not u_min."""

from __future__ import annotations

import math
import time

import pytest

from fmu import CONTROLLER, DIST, ERROR, OK, PLANT, Fmu

ACTUATOR = DIST / "SmaWireActuator.fmu"


def fresh(path, name, **params):
    inst = Fmu.get(path).instance(name)
    return inst.init(**params)


@pytest.mark.parametrize("path", [PLANT, ACTUATOR], ids=["plant", "actuator"])
def test_wire_step_beyond_the_substep_bound_is_refused_at_once(path):
    inst = fresh(path, "bound", n_sub=10000)
    t0 = time.perf_counter()
    assert inst.raw_do_step(0.0, 3600.0) == ERROR  # 7.2e9 substeps
    assert time.perf_counter() - t0 < 1.0
    assert "10000000" in inst.messages() and "substeps" in inst.messages()
    # within the bound it runs: 1 s at n_sub = 10000 is 2e6 substeps
    inst2 = fresh(path, "bound-ok", n_sub=10000)
    assert inst2.raw_do_step(0.0, 1.0) == OK


@pytest.mark.parametrize("ts,h", [(0.005, 1e9), (1e-5, 1000.0)])
def test_controller_step_beyond_the_sample_bound_is_refused_at_once(ts, h):
    inst = fresh(CONTROLLER, "bound", Ts=ts)
    t0 = time.perf_counter()
    assert inst.raw_do_step(0.0, h) == ERROR
    assert time.perf_counter() - t0 < 1.0
    assert "10000000" in inst.messages() and "samples" in inst.messages()


@pytest.mark.parametrize("name,value,rule", [("Ts", 1e-12, "Ts"), ("Ts", 2.0, "Ts"), ("beta1", 50.0, "beta1")])
def test_controller_refuses_ts_and_exponents_outside_their_ranges(name, value, rule):
    inst = Fmu.get(CONTROLLER).instance("range")
    inst.s.setupExperiment(startTime=0.0)
    inst.s.enterInitializationMode()
    assert inst.raw_set_real(name, value) == ERROR
    assert rule in inst.messages()


def test_a_non_finite_u_raw_is_an_error_not_u_min():
    """Observer gains that make the forward-Euler ESO diverge (every value inside its
    declared range): u_raw overflows a few samples before the observer state does. The
    clip used to turn that into u_min or u_max and the step passed as OK."""
    inst = fresh(CONTROLLER, "overflow", alpha1=1e9, alpha2=1e9, alpha3=1e9, alpha4=1e9, eps_a=1e-3)
    inst.set(theta_meas=0.2)
    for k in range(200):
        st = inst.raw_do_step(inst.t, 0.005)
        if st != OK:
            break
        assert math.isfinite(inst.get("u_raw")), k
        inst.k += 1
        inst.t = inst.k * 0.005
    assert st == ERROR
    assert "non-finite u_raw" in inst.messages()
    # the state the step started from is kept, and it is still finite: the law overflowed first
    assert math.isfinite(inst.get("theta1_hat")) and math.isfinite(inst.get("current"))
