"""HandMechanics.fmu, the "foreign" hand-mechanics FMU built with PythonFMU
(tests/foreign/hand_mechanics.py): it builds reproducibly, validates in FMPy, does the
physics of docs/model-reference.md §1.4/§5–§3 with numbers, reruns bit for bit after fmi2Reset and
after fmi2Set/DeSerializeFMUstate, and runs in libcosim.

The FMU is built into a temporary folder (never dist/, whose every .fmu the generic FMU
tests take as one of the project's own)."""

from __future__ import annotations

import hashlib
import importlib.util
import math
import re
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from fmu import Fmu

FOREIGN = Path(__file__).resolve().parent / "foreign"
N = 5
# §1.4 defaults and §5 inertias
R, R_L, F_L0, K_S, C, L_M, G = 0.015, 0.010, 0.90, 200.0, 128.0, 0.015, 9.81
J0 = (6.0e-5, 4.0e-5, 4.5e-5, 4.0e-5, 3.0e-5)
K_C, C_C = 0.05, 1.0e-3


def build(out: Path) -> Path:
    """The build script in its own process, as a user runs it."""
    subprocess.run([sys.executable, str(FOREIGN / "build_mechanics.py"), str(out)], check=True,
                   capture_output=True, text=True)
    return out / "HandMechanics.fmu"


@pytest.fixture(scope="module")
def builds(tmp_path_factory):
    return build(tmp_path_factory.mktemp("a")), build(tmp_path_factory.mktemp("b"))


@pytest.fixture(scope="module")
def fmu(builds):
    return Fmu(builds[0])


def sha256(p):
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def source_module():
    """The slave's source under another module name: the FMU itself imports
    `hand_mechanics` from its resources, which this must not shadow."""
    spec = importlib.util.spec_from_file_location("hand_mechanics_source", FOREIGN / "hand_mechanics.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def tau_l(theta, m_l=0.0):
    return ((F_L0 + K_S * R_L * math.sin(theta)) * R_L + m_l * G * L_M) * math.cos(theta)


def root(f, lo, hi):
    """Bisection for a sign change of f on [lo, hi], to the last bit."""
    flo = f(lo)
    assert flo * f(hi) < 0.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if (f(mid) > 0.0) == (flo > 0.0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def run(fmu, h, t_end, params=None, inputs=None, inst=None):
    """Steps of h to t_end; inputs(k5) gives the input values over the 5 ms sample k5 (the
    same piecewise-constant drive whatever h). Returns t, theta[k, i], omega[k, i]."""
    own = inst is None
    if own:
        inst = fmu.instance("hand")
    inst.init(**(params or {}))
    th_vr = [inst.vr(f"theta_{i}") for i in range(1, N + 1)]
    om_vr = [inst.vr(f"omega_{i}") for i in range(1, N + 1)]
    n = int(round(t_end / h))
    per5 = int(round(0.005 / h)) if h <= 0.005 else 1
    ts, th, om = [0.0], [inst.s.getReal(th_vr)], [inst.s.getReal(om_vr)]
    for k in range(n):
        if inputs is not None and k % per5 == 0:
            inst.set(**inputs(k // per5))
        inst.s.doStep(k * h, h)
        ts.append((k + 1) * h)
        th.append(inst.s.getReal(th_vr))
        om.append(inst.s.getReal(om_vr))
    if own:
        inst.free()
    return np.array(ts), np.array(th), np.array(om)


def const(**values):
    return lambda k: values


def forces(f):
    return {f"F_wire_{i}": f[i - 1] for i in range(1, N + 1)}


# ---------------------------------------------------------------- build and description

def test_build_is_reproducible(builds):
    a, b = builds
    assert a.read_bytes() == b.read_bytes(), (sha256(a), sha256(b))
    md = zipfile.ZipFile(a).read("modelDescription.xml").decode()
    assert "generationDateAndTime" not in md
    guid = re.search(r'guid="([^"]+)"', md).group(1)
    assert guid == source_module().source_guid()  # a hash of the sources, not a random uuid1
    for info in zipfile.ZipFile(a).infolist():
        assert info.date_time == (1980, 1, 1, 0, 0, 0)


def test_fmpy_validates_it(builds, tmp_path):
    assert validate_fmu(str(builds[0])) == []
    # PythonFMU's own modelDescription has no InitialUnknowns; the slave's to_xml adds them
    # (every output: all are initial="calculated"). Without them FMPy says exactly this:
    d = tmp_path / "plain"
    zipfile.ZipFile(builds[0]).extractall(d)
    md = (d / "modelDescription.xml").read_text()
    (d / "modelDescription.xml").write_text(re.sub(r"\s*<InitialUnknowns>.*?</InitialUnknowns>", "", md,
                                                   flags=re.S))
    plain = tmp_path / "plain.fmu"
    with zipfile.ZipFile(plain, "w") as z:
        for f in sorted(d.rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(d).as_posix())
    outs = sorted(f"{k}_{i}" for k in ("contact", "omega", "tau_contact", "theta", "v_tendon", "x_tendon")
                  for i in range(1, N + 1))
    assert validate_fmu(str(plain)) == [
        "ModelStructure/InitialUnknowns does not contain the expected set of variables. "
        f"Expected {{{', '.join(outs)}}} but was {{}}."]


def test_interface(builds):
    md = read_model_description(str(builds[0]))
    cs = md.coSimulation
    assert md.guid.startswith("{") and cs.modelIdentifier == "HandMechanics"
    assert cs.needsExecutionTool and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize
    v = {x.name: x for x in md.modelVariables}
    want = {}
    for i in range(1, N + 1):
        want |= {f"F_wire_{i}": ("input", "continuous", "N"), f"tau_ext_{i}": ("input", "continuous", "N.m"),
                 f"J0_{i}": ("parameter", "fixed", "kg.m2"), f"load_mass_{i}": ("parameter", "fixed", "kg"),
                 f"theta0_{i}": ("parameter", "fixed", "rad"),
                 f"x_tendon_{i}": ("output", "continuous", "m"), f"v_tendon_{i}": ("output", "continuous", "m/s"),
                 f"theta_{i}": ("output", "continuous", "rad"), f"omega_{i}": ("output", "continuous", "rad/s"),
                 f"tau_contact_{i}": ("output", "continuous", "N.m"),
                 f"contact_{i}": ("output", "discrete", None)}
    want |= {"object": ("input", "discrete", None), "r": ("parameter", "fixed", "m"),
             "r_l": ("parameter", "fixed", "m"), "F_l0": ("parameter", "fixed", "N"),
             "k_s": ("parameter", "fixed", "N/m"), "c": ("parameter", "fixed", "N.s/m"),
             "L_m": ("parameter", "fixed", "m"), "g": ("parameter", "fixed", "m/s2"),
             "n_sub": ("parameter", "fixed", None), "internal_contact": ("parameter", "fixed", None),
             "k_c": ("parameter", "fixed", "N.m/rad"), "c_c": ("parameter", "fixed", "N.m.s/rad"),
             "radius_scale": ("parameter", "fixed", None), "distance_scale": ("parameter", "fixed", None),
             "angle_offset": ("parameter", "fixed", "rad")}
    assert {n: (x.causality, x.variability, x.unit) for n, x in v.items()} == want
    assert v["object"].type == "Integer" and v["n_sub"].type == "Integer" and v["contact_1"].type == "Boolean"
    starts = {n: v[n].start for n in ("r", "r_l", "F_l0", "k_s", "c", "L_m", "g", "n_sub", "internal_contact",
                                      "k_c", "c_c", "object")}
    assert starts == {"r": "0.015", "r_l": "0.01", "F_l0": "0.9", "k_s": "200", "c": "128", "L_m": "0.015",
                      "g": "9.81", "n_sub": "5", "internal_contact": "false", "k_c": "0.05", "c_c": "0.001",
                      "object": "0"}
    assert [float(v[f"J0_{i}"].start) for i in range(1, N + 1)] == list(J0)
    # sampled (§6): no output depends on an input
    assert len(md.outputs) == 6 * N and all(u.dependencies == [] for u in md.outputs)
    assert [u.variable.name for u in md.initialUnknowns] == [u.variable.name for u in md.outputs]


def test_substep_rule():
    hm = source_module().HandMechanics
    # n_sub per 5 ms, rounded up; 35 ms / 5 ms = 7.000000000000001 in doubles is snapped to 7
    assert [hm.substeps(h, 5) for h in (0.005, 0.001, 0.0005, 0.0075, 0.035, 0.015, 0.0051)] == \
        [5, 5, 5, 10, 35, 15, 10]
    assert hm.substeps(0.005, 1) == 1


# ---------------------------------------------------------------- physics

def test_preload_keeps_the_hand_at_rest(fmu):
    f = F_L0 * R_L / R  # 0.6 N: F·r = τ_l(0)
    _, th, om = run(fmu, 0.005, 2.0, inputs=const(**forces([f] * N)))
    print(f"\nat the preload: max |theta| {np.max(np.abs(th)):.3e} rad, max |omega| {np.max(np.abs(om)):.3e} rad/s")
    assert np.max(np.abs(th)) < 1e-12, np.max(np.abs(th))
    assert np.max(np.abs(om)) < 1e-10


def test_constant_force_settles_at_the_static_angle(fmu):
    f = [0.65, 0.75, 0.85, 0.95, 1.0]
    m = [0.0, 0.0, 0.0, 0.01, 0.0]  # 10 g on the ring finger
    _, th, om = run(fmu, 0.005, 50.0, params={f"load_mass_{i}": m[i - 1] for i in range(1, N + 1)},
                    inputs=const(**forces(f)))
    for i in range(N):
        # the stable root: the first one from 0 (τ_l rises there)
        want = root(lambda t: f[i] * R - tau_l(t, m[i]), 0.0, 0.6)
        print(f"\nfinger {i + 1}: F {f[i]} N, static {want:.12f} rad, FMU {th[-1, i]:.12f}, "
              f"diff {th[-1, i] - want:.2e}", end="")
        assert abs(th[-1, i] - want) < 1e-6, (i, th[-1, i], want)
        assert abs(om[-1, i]) < 1e-6
    # the load pulls the ring finger back
    assert th[-1, 3] < root(lambda t: f[3] * R - tau_l(t), 0.0, 0.6) - 0.05


def test_step_size_convergence(fmu):
    """The same 2 s drive (a wire-force step, then a torque step at 1 s) with h = 5, 1, 0.5 ms,
    i.e. RK4 substeps of 1, 0.2, 0.1 ms, each compared on the 5 ms grid with a reference of
    0.01 ms substeps (h = 0.5 ms, n_sub = 50). RK4 is of 4th order: the error falls by 2^4
    from 0.2 to 0.1 ms, and by more than 5^4 from 1 to 0.2 ms (the 1 ms substep is not yet
    asymptotic on the little finger's 1 ms fast mode)."""
    drive = lambda k: forces([1.0, 0.9, 1.05, 0.8, 0.95]) | {f"tau_ext_{i}": (-2e-3 if k >= 200 else 0.0)
                                                              for i in range(1, N + 1)}
    ref = run(fmu, 0.0005, 2.0, params={"n_sub": 50}, inputs=drive)[1][::10]
    th = {h: run(fmu, h, 2.0, inputs=drive)[1][::int(round(0.005 / h))] for h in (0.005, 0.001, 0.0005)}
    err = {h: np.max(np.abs(th[h] - ref)) for h in th}
    diff = {h: np.max(np.abs(th[h] - th[0.0005])) for h in (0.005, 0.001)}
    print(f"\nmax |theta - reference| on the 5 ms grid: h = 5 ms {err[0.005]:.3e}, 1 ms {err[0.001]:.3e}, "
          f"0.5 ms {err[0.0005]:.3e} rad; vs the 0.5 ms run: 5 ms {diff[0.005]:.3e}, 1 ms {diff[0.001]:.3e}")
    assert err[0.005] < 1e-6
    assert err[0.005] / err[0.001] > 5.0 ** 4
    assert 8.0 < err[0.001] / err[0.0005] < 32.0
    assert err[0.0005] < 1e-10


def test_internal_contact_settles_on_the_cylinder(fmu):
    f = [1.5] * N  # past the largest static wire force (1.12 N): free, every finger would flex through
    src = source_module()
    inst = fmu.instance("hand")
    _, th, om = run(fmu, 0.005, 20.0, params={"internal_contact": True}, inputs=const(object=1, **forces(f)),
                    inst=inst)
    rho, dist, ang, _ = src.OBJECTS[1]
    for i in range(N):
        tc = ang[i] + math.asin(rho / dist[i])
        want = root(lambda t: f[i] * R - tau_l(t) - K_C * (t - tc), tc, tc + 1.0)
        print(f"\nfinger {i + 1}: theta_c {tc:.9f}, contact equilibrium {want:.12f} rad, FMU {th[-1, i]:.12f}, "
              f"diff {th[-1, i] - want:.2e}", end="")
        assert abs(th[-1, i] - want) < 1e-6, (i, th[-1, i], want)
        assert bool(inst.get(f"contact_{i + 1}"))
        assert abs(inst.get(f"tau_contact_{i + 1}") + K_C * (want - tc)) < 1e-7
    # §3 check values of the contact angles (deg): thumb 21.668243, others 29.940627
    assert abs(math.degrees(ang[0] + math.asin(rho / dist[0])) - 21.668243) < 1e-6
    assert abs(math.degrees(ang[1] + math.asin(rho / dist[1])) - 29.940627) < 1e-6
    inst.free()
    # off by default: the same drive goes through the object, and no contact is reported
    off = fmu.instance("off")
    _, th_off, _ = run(fmu, 0.005, 3.0, inputs=const(object=1, **forces(f)), inst=off)
    assert th_off[-1, 1] > th[-1, 1] + 0.1
    assert not any(off.get(*[f"contact_{i}" for i in range(1, N + 1)]))
    assert off.get_reals([f"tau_contact_{i}" for i in range(1, N + 1)]) == [0.0] * N
    off.free()


# ---------------------------------------------------------------- determinism and state

def drive_mixed(k):
    t = k * 0.005
    return forces([1.2 + 0.4 * math.sin(2.0 * math.pi * t * (i + 1) / 3.0) for i in range(N)]) | {
        "tau_ext_2": -1e-3 if k >= 100 else 0.0, "object": 1 if k >= 200 else 0}


def bits(a):
    return np.asarray(a).view(np.uint64)


def test_reset_and_reruns_are_bit_identical(fmu):
    p = {"internal_contact": True, "theta0_3": 0.1, "load_mass_5": 0.02}
    inst = fmu.instance("hand")
    first = run(fmu, 0.005, 3.0, params=p, inputs=drive_mixed, inst=inst)
    inst.s.reset()
    # fmi2Reset re-creates the slave object: every variable is back at its start value
    assert inst.get("theta_3", "F_wire_1", "theta0_3", "internal_contact") == [0.0, 0.0, 0.0, False]
    again = run(fmu, 0.005, 3.0, params=p, inputs=drive_mixed, inst=inst)
    other = run(fmu, 0.005, 3.0, params=p, inputs=drive_mixed)  # a second instance
    inst.free()
    assert np.max(first[1]) > 0.4  # the drive does reach the cylinder
    for a, b in ((first, again), (first, other)):
        assert np.array_equal(bits(a[1]), bits(b[1])) and np.array_equal(bits(a[2]), bits(b[2]))


def test_fmu_state_restores_the_internal_state(fmu):
    p = {"internal_contact": True, "theta0_2": 0.05}
    inst = fmu.instance("hand")
    inst.init(**p)
    names = [f"{k}_{i}" for k in ("theta", "omega", "x_tendon", "v_tendon", "tau_contact") for i in range(1, N + 1)]

    def go(k0, k1):
        for k in range(k0, k1):
            inst.set(**drive_mixed(k))
            inst.s.doStep(k * 0.005, 0.005)
        return inst.get_reals(names)

    go(0, 300)
    state = inst.s.getFMUstate()
    blob = inst.s.serializeFMUstate(state)
    ref = go(300, 600)
    inst.s.setFMUstate(state)
    assert go(300, 600) == ref
    inst.s.setFMUstate(state)  # a saved state is not changed by the steps after it
    assert go(300, 600) == ref
    # serialized (JSON: Python floats round-trip exactly), into a fresh instance
    other = fmu.instance("other")
    other.init()
    restored = other.s.deSerializeFMUstate(blob)
    other.s.setFMUstate(restored)
    inst, keep = other, inst
    assert go(300, 600) == ref
    other.s.freeFMUstate(restored)
    keep.s.freeFMUstate(state)
    keep.free()
    other.free()


# ---------------------------------------------------------------- libcosim and cost

def test_libcosim_loads_and_steps_it(builds, fmu):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    ex = CosimExecution.from_step_size(step_size=5_000_000)  # ns
    idx = ex.add_local_slave(CosimLocalSlave(fmu_path=str(builds[0]), instance_name="hand"))
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx)}
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    f = [0.7, 0.8, 0.9, 1.0, 0.75]
    for i in range(N):
        ex.real_initial_value(idx, vr[f"F_wire_{i + 1}"], f[i])
    ex.real_initial_value(idx, vr["theta0_3"], 0.1)
    assert ex.simulate_until(int(1e9))
    got = obs.last_real_values(idx, [vr[f"theta_{i}"] for i in range(1, N + 1)])
    _, th, _ = run(fmu, 0.005, 1.0, params={"theta0_3": 0.1}, inputs=const(**forces(f)))
    assert max(abs(a - b) for a, b in zip(got, th[-1])) < 1e-12, (got, th[-1])
    assert got[1] > 0.05


@pytest.mark.parametrize("contact", [False, True])
def test_cost_of_one_step(fmu, contact):
    inst = fmu.instance("hand")
    inst.init(internal_contact=contact)
    inst.set(object=1, **forces([1.5] * N))
    n = 2000
    t0 = time.perf_counter()
    for k in range(n):
        inst.s.doStep(k * 0.005, 0.005)
    us = (time.perf_counter() - t0) / n * 1e6
    inst.free()
    print(f"\none fmi2DoStep of 5 ms (5 joints x 5 RK4 substeps, internal contact {contact}): {us:.1f} us")
    assert us < 5000.0
