"""The packaged AnftsmcController.fmu through FMPy: §9 sample by sample, timing,
reset, FMU state across processes, independence, refused parameters; and the closed
loop with the plant."""

import math
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from cosim import DIST, KINDS, Master
from fmu import CONTROLLER, ERROR, OK, TS, Fmu, deg, rad

HERE = pathlib.Path(__file__).parent
KIND = {"ANFTSMC": 0, "ESMC": 1}
OUT = ["current", "u_raw", "s", "theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat"]


def sinusoid(k):
    """The Exp. d reference and its analytic derivatives at t_k (deg units)."""
    a, w, t = 7.5, 2.0 * math.pi / 25.0, k * TS
    return (a * math.cos(w * t) + 12.5, -a * w * math.sin(w * t), -a * w * w * math.cos(w * t),
            a * w * w * w * math.sin(w * t))


def scripted(mode, k):
    t = k * TS
    if mode == "pre-filter":
        y = 0.0 if k < 20 else 2.0 * (t - 0.1)
        if k >= 200:
            y += 1.0
        return y, (10.0, 0.0, 0.0, 0.0)
    r = sinusoid(k)
    return r[0] - (0.5 if k < 200 else 0.25), r


def set_inputs(inst, y, ref):
    inst.set(theta_meas=rad(y), theta_ref=rad(ref[0]), dtheta_ref=rad(ref[1]), ddtheta_ref=rad(ref[2]),
             dddtheta_ref=rad(ref[3]))


def outputs_deg(inst):
    v = inst.get_reals(OUT)
    return [v[0], v[1], v[2]] + [deg(x) for x in v[3:]]


def scripted_run(kind, mode, n=400):
    inst = Fmu.get(CONTROLLER).instance(f"{kind}-{mode}")
    inst.s.setupExperiment(startTime=0.0)
    inst.s.enterInitializationMode()
    inst.set(kind=KIND[kind], use_prefilter=(mode == "pre-filter"))
    set_inputs(inst, *scripted(mode, 0))
    inst.s.exitInitializationMode()
    rows = [outputs_deg(inst)]
    for k in range(n):
        set_inputs(inst, *scripted(mode, k))
        inst.s.doStep(k * TS, TS)
        rows.append(outputs_deg(inst))
    inst.free()
    return np.array(rows)


def check_table():
    out = {}
    for line in (HERE / "data/check_values_9_controller.tsv").read_text().splitlines():
        if line.startswith("#"):
            continue
        c = line.split("\t")
        out.setdefault((c[0], c[1]), []).append((int(c[2]), [float(x) for x in c[3:]]))
    return out


@pytest.mark.parametrize("case", [("ANFTSMC", "pre-filter"), ("ANFTSMC", "bypass"), ("ESMC", "pre-filter"),
                                  ("ESMC", "bypass")], ids=lambda c: "/".join(c))
def test_controller_check_values_through_fmi(case):
    rows = scripted_run(*case)
    worst = 0.0
    for k, want in check_table()[case]:
        for got, w, name in zip(rows[k], want, OUT):
            err = abs(got - w)
            assert err <= 1e-9 * abs(w) + 1e-12, f"k={k} {name}: got {got!r}, want {w!r}"
            worst = max(worst, err / abs(w) if abs(w) > 1e-3 else err)
    print(f"{case}: worst relative deviation {worst:.2e}")


def test_output_changes_only_in_do_step_and_gain_bounds():
    inst = Fmu.get(CONTROLLER).instance()
    inst.init()
    inst.set(theta_ref=rad(10.0))
    for k in range(50):
        inst.step()
    before = inst.get("current")
    inst.set(theta_meas=rad(5.0))  # no feed-through: nothing changes until the next step
    assert inst.get("current") == before
    inst.step()
    assert inst.get("current") != before
    g = [inst.get("observer_gain")]
    for k in range(200):
        inst.set(theta_meas=rad(5.0 + math.sin(k / 7.0)))
        inst.step()
        g.append(inst.get("observer_gain"))
    assert 1.0 <= min(g) and max(g) <= math.exp(0.4) + 1e-15
    inst.free()


def test_step_multiple_of_ts_and_refused_steps():
    f = Fmu.get(CONTROLLER)
    a, b = f.instance("a"), f.instance("b")
    for i in (a, b):
        i.init()
        i.set(theta_ref=rad(10.0), theta_meas=rad(1.0))
    for k in range(10):
        a.s.doStep(k * TS, TS)
    for k in range(5):
        b.s.doStep(k * 2 * TS, 2 * TS)
    assert a.get_reals(OUT) == b.get_reals(OUT)
    assert b.raw_do_step(10 * TS, 0.003) == ERROR
    assert "whole multiple of Ts" in b.messages()
    a.free()
    b.free()


def closed_loop_chunk(inst, n, start_k):
    rows = []
    for j in range(n):
        k = start_k + j
        inst.set(theta_meas=rad(3.0 * math.sin(k / 40.0)), theta_ref=rad(10.0))
        inst.s.doStep(k * TS, TS)
        rows.append(inst.get_reals(OUT))
    return np.array(rows)


def test_reset_state_and_serialization_across_processes(tmp_path):
    f = Fmu.get(CONTROLLER)
    inst = f.instance()
    inst.init()
    a0 = closed_loop_chunk(inst, 300, 0)
    inst.s.reset()
    inst.init()
    assert np.array_equal(a0, closed_loop_chunk(inst, 300, 0))
    state = inst.s.getFMUstate()
    blob = inst.s.serializeFMUstate(state)
    a = closed_loop_chunk(inst, 200, 300)
    inst.s.setFMUstate(state)
    assert np.array_equal(a, closed_loop_chunk(inst, 200, 300))
    (tmp_path / "c.bin").write_bytes(blob)
    code = f"""
import sys, numpy as np
sys.path.insert(0, {str(HERE)!r})
from fmu import Fmu
import test_controller_fmu as m
inst = Fmu.get({str(CONTROLLER)!r}).instance("fresh")
inst.s.setFMUstate(inst.s.deSerializeFMUstate(open({str(tmp_path / 'c.bin')!r}, "rb").read()))
np.save({str(tmp_path / 'c.npy')!r}, m.closed_loop_chunk(inst, 200, 300))
"""
    subprocess.run([sys.executable, "-c", code], check=True, cwd=HERE)
    assert np.array_equal(a, np.load(tmp_path / "c.npy"))
    inst.free()


def test_corrupted_or_foreign_states_are_refused():
    f = Fmu.get(CONTROLLER)
    inst = f.instance()
    inst.init()
    blob = bytearray(inst.s.serializeFMUstate(inst.s.getFMUstate()))
    from fmu import PLANT
    plant = Fmu.get(PLANT).instance()
    plant.init()
    foreign = plant.s.serializeFMUstate(plant.s.getFMUstate())
    flipped = bytearray(blob)
    flipped[len(blob) // 2] ^= 0x10
    wrong_version = bytearray(blob)
    wrong_version[8] = 99
    cases = {"truncated": bytes(blob[:-5]), "bit-flipped": bytes(flipped), "other FMU": foreign,
             "wrong version": bytes(wrong_version)}
    for what, data in cases.items():
        fresh = f.instance(what)
        fresh.init()
        fresh.set(theta_ref=0.1)
        before = fresh.get_reals(OUT + ["theta_ref"])
        with pytest.raises(Exception):
            fresh.s.deSerializeFMUstate(data)
        assert fresh.get_reals(OUT + ["theta_ref"]) == before, what
        assert fresh.messages(ERROR), what
        fresh.free()
    inst.free()
    plant.free()


def test_two_instances_with_different_kinds_are_independent():
    f = Fmu.get(CONTROLLER)
    solo = {}
    for kind in (0, 1):
        i = f.instance(str(kind))
        i.init(kind=kind)
        solo[kind] = closed_loop_chunk(i, 300, 0)
        i.free()
    a, b = f.instance("a"), f.instance("b")
    a.init(kind=0)
    b.init(kind=1)
    ra, rb = [], []
    for k in range(300):
        ra.append(closed_loop_chunk(a, 1, k)[0])
        rb.append(closed_loop_chunk(b, 1, k)[0])
    assert np.array_equal(np.array(ra), solo[0]) and np.array_equal(np.array(rb), solo[1])
    assert not np.array_equal(solo[0], solo[1])
    a.free()
    b.free()


def test_refused_parameters_name_the_rule():
    f = Fmu.get(CONTROLLER)
    inst = f.instance()
    inst.s.setupExperiment(startTime=0.0)
    inst.s.enterInitializationMode()
    inst.set(beta3=2.5)
    assert inst.raw("fmi2ExitInitializationMode") == ERROR
    assert "beta3 = 2.5" in inst.messages() and "1 < beta3 < 2" in inst.messages()
    inst.s.reset()
    inst.init()
    closed_loop_chunk(inst, 10, 0)
    # a tunable gain accepted in step mode takes effect at the next sample
    inst.set(l2=2.0)
    assert inst.get("l2") == 2.0
    # an invalid tunable change is refused and leaves every value as it was
    before = inst.get_reals(OUT + ["c1"])
    assert inst.raw_set_real("c1", 1.5) == ERROR
    assert "c1 = 1.5" in inst.messages()
    assert inst.get_reals(OUT + ["c1"]) == before
    # fixed structural parameters cannot change after initialization
    inst.s.reset()
    inst.init()
    assert inst.raw_set_real("Ts", 0.01) == ERROR
    inst.free()


@pytest.mark.parametrize("kind", ["ANFTSMC", "ESMC"])
def test_closed_loop_tracks_20_deg_within_1_deg_after_15_s(kind):
    res = Master(DIST / "SmaFingerLoop.ssp").run(20.0, [("controller.kind", KINDS[kind], None)], [],
                                                ["plant.theta", "controller.current", "controller.u_raw"])
    late = np.degrees(res["plant.theta"][3000:])
    err = np.max(np.abs(late - 20.0))
    print(f"{kind}: max |theta - 20 deg| over 15-20 s = {err:.4f} deg")
    assert err < 1.0
    # u in [0, 0.4] holds by construction (the clip); what can fail is the relation: u is
    # exactly clip(u_raw), with u_raw finite, and the run exercises the clip
    u, raw = res["controller.current"], res["controller.u_raw"]
    assert np.all(np.isfinite(raw))
    assert np.array_equal(u, np.minimum(np.maximum(raw, 0.0), 0.4))
    assert ((raw > 0.4) | (raw < 0.0)).any()
