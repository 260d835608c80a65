"""A small FMPy master for the plant + controller loop, in the Jacobi order of
MODEL_SPEC §4.9: at t_k read y_k from the plant and u_k from the controller, step the
plant over [t_k, t_k + Ts) with u_k and the load/slack inputs at t_k, then step the
controller with (y_k, r_k).

It reads the same experiment files (packaging/experiments/*.toml) as the Rust runner
and performs the same floating-point operations, so the two masters can be compared
bit for bit."""

from __future__ import annotations

import math
import tomllib

import numpy as np

from fmu import CONTROLLER, PLANT, ROOT, TS, Fmu, deg, rad

KINDS = {"ANFTSMC": 0, "ESMC": 1}
EXPERIMENTS = ROOT / "packaging" / "experiments"
COLUMNS = ("time", "theta_deg", "ref_deg", "theta_d_deg", "current_A", "s", "omega_deg_s", "T_degC", "R",
           "sigma_MPa")


def load_experiment(name):
    return tomllib.loads((EXPERIMENTS / f"{name}.toml").read_text())


def reference(sc, k):
    """r_k and, for a sinusoid, its analytic derivatives (deg units), as the Rust runner."""
    ref = sc["reference"]
    t = k * TS
    if ref["kind"] == "constant":
        return (ref["deg"], 0.0, 0.0, 0.0)
    if ref["kind"] == "steps":
        levels = ref["levels_deg"]
        return (levels[min(k // ref["samples_per_level"], len(levels) - 1)], 0.0, 0.0, 0.0)
    a, w = ref["amplitude_deg"], 2.0 * math.pi / ref["period_s"]
    return (a * math.cos(w * t) + ref["offset_deg"], -a * w * math.sin(w * t), -a * w * w * math.cos(w * t),
            a * w * w * w * math.sin(w * t))


def pulse(pulses, k):
    return sum(p["value"] for p in pulses if p["from_k"] <= k < p["to_k"])


def run_scenario(sc, kind, duration_s=None):
    """One closed-loop run; returns a structured array recorded at k = 0..N."""
    n = int(round((duration_s or sc["duration_s"]) / TS))
    bypass = sc.get("reference_mode", "prefilter") == "bypass"
    plant = Fmu.get(PLANT).instance("plant")
    ctrl = Fmu.get(CONTROLLER).instance("controller")
    plant.s.setupExperiment(startTime=0.0)
    plant.s.enterInitializationMode()
    plant.set(theta0=rad(sc.get("theta0_deg", 0.0)), **sc.get("plant", {}))
    plant.s.exitInitializationMode()
    y0 = plant.get("theta")
    ctrl.s.setupExperiment(startTime=0.0)
    ctrl.s.enterInitializationMode()
    ctrl.set(kind=KINDS[kind], use_prefilter=not bypass, **sc.get("controller", {}))
    r0 = reference(sc, 0)
    ctrl.set(theta_meas=y0, theta_ref=rad(r0[0]), dtheta_ref=rad(r0[1]), ddtheta_ref=rad(r0[2]),
             dddtheta_ref=rad(r0[3]))
    ctrl.s.exitInitializationMode()

    p_out = [plant.vr(v) for v in ("theta", "omega", "T_wire", "R_m", "sigma")]
    c_out = [ctrl.vr(v) for v in ("current", "s", "theta_d")]
    p_in = [plant.vr(v) for v in ("current", "load_mass", "slack")]
    c_in = [ctrl.vr(v) for v in ("theta_meas", "theta_ref", "dtheta_ref", "ddtheta_ref", "dddtheta_ref")]
    n_in = 5 if bypass else 2
    loads, slacks = sc.get("load", []), sc.get("slack", [])
    rows = []
    for k in range(n + 1):
        t = k * TS
        y, omega, temp, rm, sigma = plant.s.getReal(p_out)
        u, s, td = ctrl.s.getReal(c_out)
        r = reference(sc, k)
        rows.append((t, deg(y), r[0], deg(td), u, s, deg(omega), temp - 273.15, rm, sigma / 1e6))
        if k == n:
            break
        plant.s.setReal(p_in, [u, pulse(loads, k), rad(pulse(slacks, k))])
        plant.s.doStep(t, TS)
        ctrl.s.setReal(c_in[:n_in], [y, rad(r[0]), rad(r[1]), rad(r[2]), rad(r[3])][:n_in])
        ctrl.s.doStep(t, TS)
    plant.free()
    ctrl.free()
    return np.array(rows, dtype=[(c, np.float64) for c in COLUMNS])


def sinusoid(k):
    """The Exp. d reference and its analytic derivatives at t_k (deg units)."""
    return reference({"reference": {"kind": "sinusoid", "amplitude_deg": 7.5, "offset_deg": 12.5, "period_s": 25.0}}, k)
