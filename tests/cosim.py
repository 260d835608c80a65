"""A small FMPy master for the plant + controller loop, in the Jacobi order of
MODEL_SPEC §4.9: at t_k read y_k from the plant and u_k from the controller, step the
plant over [t_k, t_k + Ts) with u_k and the load/slack inputs at t_k, then step the
controller with (y_k, r_k)."""

from __future__ import annotations

import math

import numpy as np

from fmu import CONTROLLER, PLANT, TS, Fmu, deg, rad

KINDS = {"ANFTSMC": 0, "ESMC": 1}


def constant(value):
    return lambda k: value


def run_loop(kind: str, n_steps: int, reference, load=constant(0.0), slack_deg=constant(0.0), theta0_deg=0.0,
             bypass=None, plant_params=None, controller_params=None):
    """reference(k) -> r_k in deg; bypass(k) -> (r, dr, ddr, dddr) in deg units, or None
    for pre-filter mode. Returns a structured array recorded at k = 0..n_steps."""
    plant = Fmu.get(PLANT).instance("plant")
    ctrl = Fmu.get(CONTROLLER).instance("controller")
    plant.init(theta0=rad(theta0_deg), **(plant_params or {}))
    y0 = plant.get("theta")
    ctrl.s.setupExperiment(startTime=0.0)
    ctrl.s.enterInitializationMode()
    ctrl.set(kind=KINDS[kind], use_prefilter=bypass is None, **(controller_params or {}))
    ctrl.set(theta_meas=y0, theta_ref=rad(reference(0)))
    if bypass is not None:
        r, dr, ddr, dddr = bypass(0)
        ctrl.set(theta_ref=rad(r), dtheta_ref=rad(dr), ddtheta_ref=rad(ddr), dddtheta_ref=rad(dddr))
    ctrl.s.exitInitializationMode()

    rows = []
    for k in range(n_steps + 1):
        t = k * TS
        y, omega, temp, sigma = plant.get_reals(["theta", "omega", "T_wire", "sigma"])
        u, s = ctrl.get_reals(["current", "s"])
        r = reference(k)
        rows.append((t, deg(y), r, u, s, deg(omega), temp - 273.15, sigma / 1e6))
        if k == n_steps:
            break
        plant.set(current=u, load_mass=load(k), slack=rad(slack_deg(k)))
        plant.s.doStep(t, TS)
        ctrl.set(theta_meas=y, theta_ref=rad(r))
        if bypass is not None:
            r, dr, ddr, dddr = bypass(k)
            ctrl.set(theta_ref=rad(r), dtheta_ref=rad(dr), ddtheta_ref=rad(ddr), dddtheta_ref=rad(dddr))
        ctrl.s.doStep(t, TS)
    plant.free()
    ctrl.free()
    return np.array(rows, dtype=[(n, np.float64) for n in
                                 ("time", "theta_deg", "ref_deg", "current_A", "s", "omega_deg_s", "T_degC", "sigma_MPa")])


def sinusoid(k):
    """The Exp. d reference and its analytic derivatives at t_k (deg units)."""
    t = k * TS
    w = 2 * math.pi / 25
    return (7.5 * math.cos(w * t) + 12.5, -7.5 * w * math.sin(w * t), -7.5 * w * w * math.cos(w * t),
            7.5 * w * w * w * math.sin(w * t))
