"""The stability limit of the explicit coupling of SmaWireActuator.fmu to a joint
(docs/using-the-fmus.md, "Driving your own hand model", "Stability of the explicit coupling").

The joint is the finger of the model reference (§1.4: J0 = 4e-5 kg·m², the return spring, no
load) with a light damping c_θ, integrated here exactly enough (RK4, 0.05 ms substeps, the wire
force held over each communication step) that the only error is the coupling. Jacobi at step h:
at t_k read F_wire, send x = r·θ_k and v = r·θ̇_k, step both from t_k. No current: the wire is
cold martensite, elastic, with torsional stiffness k_w = E·A·r²/L0 on the joint, and it acts
about half a step late, a negative damping of about k_w·h/2.

- At c_θ = 5.76e-4 N·m·s/rad (2 % of the finger's 0.0288; HandMechanics `c` = 2.56 N·s/m) a
  1° release oscillates for good at 5 ms (a limit cycle of about 8.4° peak to peak, bounded by
  the wire going slack) and dies out at 2.5 ms.
- The limit: at 5 ms the oscillation decays only for c_θ > 7.85e-4 N·m·s/rad, 1.17 × the
  estimate k_w·h/2 = 6.69e-4; at c_θ = 5.76e-4 only for h < 3.89 ms (estimate 2·c_θ/k_w = 4.30 ms).
- The first check the docs recommend, a run at half the step, flags the unstable coupling
  (the two runs differ by more than the motion) and one near the limit (22 % of the motion), and
  passes a well-damped one (below the docs' 5 %).
- The worked example, SmaWireHand.ssp through `smafmu simulate`, run at h and h/2 as the docs
  show: 0.97° on the default grasp, tens of degrees on the lightly damped open hand."""

import csv
import math

import numpy as np
import pytest

from fmu import DIST, Fmu

ACTUATOR = DIST / "SmaWireActuator.fmu"
SSP = DIST / "SmaWireHand.ssp"

# the finger of the model reference, §1.4
J0, R_PULLEY, R_L, F_L0, K_S = 4.0e-5, 0.015, 0.010, 0.90, 200.0
C_FINGER = 128.0 * R_PULLEY**2  # 0.0288 N·m·s/rad
C_LIGHT = 0.02 * C_FINGER  # 5.76e-4: the documented unstable configuration at 5 ms
C_LIMIT_5MS = 7.85e-4  # the documented limit at 5 ms for J0
H_LIMIT = 3.89e-3  # the documented largest stable step for C_LIGHT
SUBSTEP = 5e-5


def tau_spring(th):
    return (F_L0 + K_S * R_L * math.sin(th)) * R_L * math.cos(th)


def joint_step(th, om, torque, h, c, j):
    """RK4 over h with the wire torque held; substeps of at most 0.05 ms (ω_n·dt < 0.005)."""
    n = max(1, math.ceil(h / SUBSTEP - 1e-9))
    dt = h / n

    def acc(t_, o_):
        return (torque - tau_spring(t_) - c * o_) / j

    for _ in range(n):
        a1 = acc(th, om)
        t2, o2 = th + dt / 2 * om, om + dt / 2 * a1
        a2 = acc(t2, o2)
        t3, o3 = th + dt / 2 * o2, om + dt / 2 * a2
        a3 = acc(t3, o3)
        t4, o4 = th + dt * o3, om + dt * a3
        a4 = acc(t4, o4)
        th, om = th + dt / 6 * (om + 2 * o2 + 2 * o3 + o4), om + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return th, om


def couple(h, c, stop, theta0_deg=1.0, j=J0):
    """The Jacobi loop at step h from a release at rest at theta0: the samples t_k, θ_k, F_k."""
    inst = Fmu.get(ACTUATOR).instance("wire")
    th, om = math.radians(theta0_deg), 0.0
    inst.init(x_tendon=R_PULLEY * th, v_tendon=0.0, current=0.0)
    n = round(stop / h)
    ts, ths, fs = np.arange(n) * h, np.empty(n), np.empty(n)
    for k in range(n):
        f = inst.get("F_wire")
        ths[k], fs[k] = th, f
        inst.set(x_tendon=R_PULLEY * th, v_tendon=R_PULLEY * om)
        inst.step(h)
        th, om = joint_step(th, om, f * R_PULLEY, h, c, j)
    inst.free()
    return ts, np.degrees(ths), fs


def peak_to_peak(ts, deg, width):
    return np.array([np.ptp(deg[(ts >= a - 1e-9) & (ts < a + width - 1e-9)]) for a in np.arange(0, ts[-1], width)])


def growth_rate(h, c, j=J0, stop=1.5):
    """The envelope's exponential rate (1/s) of a small release (0.05°, the wire stays taut, so the
    loop is linear): a straight line through the log of the largest |θ| in 0.15 s windows."""
    ts, deg, f = couple(h, c, stop, theta0_deg=0.05, j=j)
    assert (f > 0).all(), "the wire went slack: not the small-signal rate"
    starts = np.arange(0.3, stop - 0.15 + 1e-9, 0.15)
    peaks = [np.abs(deg[(ts >= a) & (ts < a + 0.15)]).max() for a in starts]
    return np.polyfit(starts, np.log(peaks), 1)[0]


def wire_stiffness():
    """k_w = E·A·r²/L0 from the FMU's own parameters (N·m/rad on the joint)."""
    inst = Fmu.get(ACTUATOR).instance("params")
    inst.init()
    e, d, l0 = inst.get("E", "d", "L0")
    inst.free()
    return e * math.pi * d * d / 4 * R_PULLEY**2 / l0


def test_the_stiffness_of_the_estimate():
    kw = wire_stiffness()
    assert kw == pytest.approx(0.2677, rel=1e-3)
    assert kw * 0.005 / 2 == pytest.approx(6.69e-4, rel=1e-3)


def test_at_5_ms_a_lightly_damped_joint_oscillates_for_good_and_at_half_the_step_it_settles():
    ts, deg, f = couple(0.005, C_LIGHT, 3.0)
    pp = peak_to_peak(ts, deg, 0.5)  # 5.73 8.03 8.34 8.33 8.48 8.45 (deg)
    assert pp[0] > 2.0  # the 1° release has already grown
    assert pp[-1] >= pp[1] > 6.0  # and it does not decay: the last windows are the largest
    assert abs(pp[-1] / pp[-2] - 1) < 0.05, pp  # a limit cycle, of about 8.4° peak to peak
    assert 7.0 < pp[-1] < 10.0, pp
    last = ts >= 2.5
    # bounded by the wire going slack: the joint swings beyond the wire's free length (1.93°)
    assert deg[last].max() > 3.0 and deg[last].min() < -2.5
    assert 0.3 < np.mean(f[last] == 0.0) < 0.6

    ts2, deg2, f2 = couple(0.0025, C_LIGHT, 3.0)
    pp2 = peak_to_peak(ts2, deg2, 0.5)  # 1.9 0.43 0.10 0.025 0.0056 0.0014
    assert pp2[0] < 2.0
    assert (pp2[1:] / pp2[:-1] < 0.3).all(), pp2  # decays by about 4 every 0.5 s
    assert pp2[-1] < 0.005
    assert (f2 > 0).all()  # the wire never goes slack


def test_the_limit_in_damping_at_5_ms_and_the_delayed_spring_estimate():
    below, above = growth_rate(0.005, 0.95 * C_LIMIT_5MS), growth_rate(0.005, 1.05 * C_LIMIT_5MS)
    assert below > 0.3 and above < -0.3, (below, above)  # +0.50/s and -0.52/s
    c_crit = 0.95 * C_LIMIT_5MS + 0.10 * C_LIMIT_5MS * below / (below - above)
    assert c_crit == pytest.approx(C_LIMIT_5MS, rel=0.01)
    # the estimate k_w·h/2 is a lower bound, 15 % short at this inertia (ω_n·h = 0.42)
    estimate = wire_stiffness() * 0.005 / 2
    assert 1.12 < c_crit / estimate < 1.22, c_crit / estimate


def test_the_limit_in_step_for_the_lightly_damped_joint():
    inside, outside = growth_rate(0.0035, C_LIGHT), growth_rate(0.0042, C_LIGHT)
    assert inside < -0.5 and outside > 0.4, (inside, outside)  # -0.86/s and +0.70/s
    h_crit = 0.0035 + 0.0007 * inside / (inside - outside)
    assert h_crit == pytest.approx(H_LIMIT, rel=0.02)
    estimate = 2 * C_LIGHT / wire_stiffness()  # 4.30 ms: 10 % too long
    assert 1.05 < estimate / h_crit < 1.15


def half_step_difference(h, c, stop=3.0):
    """The check of the docs: the largest |θ_h − θ_h/2| over the common samples t_k, and the same
    relative to the angle range of the h/2 run."""
    _, a, _ = couple(h, c, stop)
    _, b, _ = couple(h / 2, c, stop)
    b = b[::2]
    diff = np.max(np.abs(a - b))
    return diff, diff / np.ptp(b)


def test_comparing_against_half_the_step_detects_the_unstable_coupling():
    # below the limit: the two runs differ by more than the whole motion of the h/2 run
    diff, rel = half_step_difference(0.005, C_LIGHT)
    assert diff > 4.0 and rel > 1.0, (diff, rel)  # 4.76°, 2.5 × the motion
    # stable but near the limit (c_θ = 1.3 × the 5 ms limit): the oscillation at 5 ms decays at a
    # quarter of the joint's own rate c_θ/(2J), and the check flags that too (22 %)
    diff, rel = half_step_difference(0.005, 1.3 * C_LIMIT_5MS)
    assert rel > 0.1, (diff, rel)
    # well damped (30 % and 100 % of the finger's damping): it passes, inside the 5 % of the docs
    diff, rel = half_step_difference(0.005, 0.3 * C_FINGER)
    assert rel < 0.04, (diff, rel)  # 2.1 %
    diff, rel = half_step_difference(0.005, C_FINGER)
    assert rel < 0.01, (diff, rel)  # 0.45 %


def simulate_wire_hand(tmp, step, *sets, stop=3.0):
    import subprocess

    from test_ssp import SMAFMU
    from test_wire_hand import python_host_env

    out = tmp / f"hand_{step}.csv"
    args = [str(SMAFMU), "simulate", str(SSP), "--stop", str(stop), "--step", str(step),
            "--record", "mechanics.theta_*", "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    subprocess.run(args, check=True, capture_output=True, env=python_host_env())
    with open(out) as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) for r in rows]) for c in rows[0] if c != "time"}


@pytest.mark.parametrize("case", ["grasp", "light"])
def test_the_worked_example_at_the_step_and_at_half_of_it(case, tmp_path):
    """The snippet of the docs: SmaWireHand.ssp at 5 ms and 2.5 ms (the controllers, command and
    object stay at 5 ms), the largest angle difference over 3 s and the angle range."""
    sets = () if case == "grasp" else ("mechanics.c=2.56", "command.posture=0", "object.object=0",
                                        "mechanics.theta0_*=1 deg")
    (tmp_path / "h").mkdir()
    (tmp_path / "h2").mkdir()
    a = simulate_wire_hand(tmp_path / "h", 0.005, *sets)
    b = simulate_wire_hand(tmp_path / "h2", 0.0025, *sets)
    diff = max(np.degrees(np.max(np.abs(a[n] - b[n][::2]))) for n in a)
    motion = max(np.degrees(np.ptp(b[n])) for n in b)
    if case == "grasp":  # the default hand: 0.97° on a 35° closing, inside the 5 % of the docs
        assert 0.5 < diff < 1.5 and diff / motion < 0.05, (diff, motion)
    else:  # c_θ = 5.76e-4 below the limit: the 5 ms run leaves 0°, the 2.5 ms run settles there
        assert diff > 20.0 and diff / motion > 5.0, (diff, motion)  # 52°, 27 × the motion
        assert max(np.degrees(np.max(np.abs(b[n][400:600]))) for n in b) < 0.2  # 0.14° at 1 s
        assert max(np.degrees(np.max(np.abs(b[n][1000:]))) for n in b) < 0.02  # 0.0099° at 2.5 s
        flexed = [n for n in a if np.degrees(np.min(a[n][-100:])) > 10.0]  # the 5 ms run, last 0.5 s
        assert len(flexed) >= 3, {n: np.degrees(a[n][-100:]).min() for n in a}
