"""The Python package of the master (python/, PyO3): `smafmu.simulate`, `smafmu.System`,
`smafmu.Experiment`, `smafmu.run_experiment`. It must be the same master as `smafmu
simulate` and `smafmu run` (the same bits), a loaded system must repeat fresh runs bit for
bit (also after a refused run), and every error must arrive as a Python exception with
the master's message."""

import csv
import subprocess
import sys
import threading

import numpy as np
import pytest

import smafmu
from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"
LOOP = DIST / "SmaFingerLoop.ssp"
HAND = DIST / "SmaHand.ssp"
GRASP = ROOT / "packaging" / "experiments" / "hand" / "grasp.toml"


def read_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return {n: np.array([float(r[i]) for r in rows[1:]]) for i, n in enumerate(rows[0])}


def test_simulate_is_the_command_line_master_bit_for_bit(tmp_path):
    out = tmp_path / "loop.csv"
    subprocess.run(
        [SMAFMU, "simulate", LOOP, "--stop", "3", "--set", "plant.theta0=5 deg", "--set", "controller.kind=1",
         "--set", "plant.Ta=24.5 degC", "--out", out],
        check=True, capture_output=True,
    )
    cli = read_csv(out)
    py = smafmu.simulate(LOOP, 3.0, start_values={"plant.theta0": "5 deg", "controller.kind": 1, "plant.Ta": (24.5, "degC")})
    assert list(py) == list(cli)
    assert len(py["time"]) == 601 and py["time"][-1] == 3.0
    for k in cli:
        assert py[k].dtype == np.float64
        assert np.array_equal(py[k], cli[k]), k


def test_start_values_units_globs_and_types():
    rec = ["plant_*.theta", "ctrl_*.kind", "object.object", "command.posture"]
    a = smafmu.simulate(HAND, 0.5, start_values={"ctrl_*.kind": 1, "object.object": 2, "command.posture": 4,
                                                  "plant_*.Ta": "26 degC"}, record=rec)
    assert [n for n in a if n.startswith("ctrl_")] == [f"ctrl_{f}.kind" for f in ("thumb", "index", "middle", "ring", "little")]
    assert all(a[f"ctrl_{f}.kind"][0] == 1 for f in ("thumb", "little"))
    assert a["object.object"][0] == 2 and a["command.posture"][-1] == 4
    b = smafmu.simulate(HAND, 0.5, start_values={"plant_*.Ta": 26 + 273.15, "ctrl_*.kind": 1, "object.object": 2,
                                                  "command.posture": 4}, record=rec)
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    r = smafmu.simulate(LOOP, 0.1, start_values={"controller.use_prefilter": False}, record="controller.use_prefilter")
    assert list(r) == ["time", "controller.use_prefilter"] and r["controller.use_prefilter"][0] == 0.0


def test_stimuli_shapes_by_sample():
    n = 200  # 1 s of 5 ms samples
    samples = np.linspace(0.0, 0.02, n + 1)
    r = smafmu.simulate(
        LOOP,
        1.0,
        stimuli={
            "controller.theta_ref": {"steps": {"levels": [10, 20], "every": "500 ms"}, "unit": "deg"},
            "plant.load_mass": {"pulses": [{"from": 0.1, "to": 0.2, "value": 0.05}, (0.15, 0.3, 0.01)]},
            "plant.slack": {"samples": samples},
        },
        record=["controller.theta_ref", "plant.load_mass", "plant.slack"],
    )
    ref = np.degrees(r["controller.theta_ref"])
    assert np.allclose(ref[:100], 10) and np.allclose(ref[100:], 20)
    m = r["plant.load_mass"]
    assert m[19] == 0 and m[20] == 0.05 and m[30] == 0.05 + 0.01 and m[40] == 0.01 and m[60] == 0
    assert np.array_equal(r["plant.slack"], samples)
    t = smafmu.simulate(LOOP, 1.0, stimuli={"plant.load_mass": {"table": {"at": [0.5], "values": [0.1], "before": 0.02}},
                                             "controller.theta_ref": {"sinusoid": {"amplitude": 1, "offset": 10, "period": 1.0}, "unit": "deg"}},
                        record=["plant.load_mass", "controller.theta_ref"])
    assert t["plant.load_mass"][99] == 0.02 and t["plant.load_mass"][100] == 0.1
    assert np.isclose(np.degrees(t["controller.theta_ref"][0]), 11.0)
    c = smafmu.simulate(LOOP, 0.05, stimuli={"plant.load_mass": 0.07}, record="plant.load_mass")
    assert np.all(c["plant.load_mass"] == 0.07)


def test_errors_are_python_exceptions_with_the_message():
    with pytest.raises(smafmu.SimulationError, match="has no variable \"nope\"") as e:
        smafmu.simulate(LOOP, 0.1, start_values={"plant.nope": 1.0})
    assert isinstance(e.value, RuntimeError)
    with pytest.raises(smafmu.SimulationError, match="Ta = .* >= Mf"):
        smafmu.simulate(LOOP, 0.1, start_values={"plant.Ta": "40 degC"})
    with pytest.raises(smafmu.SimulationError, match="no such system file"):
        smafmu.simulate(DIST / "Nothing.ssp", 0.1)
    with pytest.raises(ValueError, match="exactly one of"):
        smafmu.simulate(LOOP, 0.1, stimuli={"plant.load_mass": {"constant": 1, "samples": [1]}})
    with pytest.raises(ValueError, match="not a whole number"):
        smafmu.simulate(LOOP, 0.1, stimuli={"plant.load_mass": {"pulses": [(0.0012, 0.05, 0.1)]}})
    with pytest.raises(ValueError, match="unknown key"):
        smafmu.simulate(LOOP, 0.1, stimuli={"plant.load_mass": {"constnt": 1}})
    with pytest.raises(TypeError):
        smafmu.simulate(LOOP, 0.1, start_values={"plant.h": [1, 2]})
    with pytest.raises(smafmu.SimulationError, match="unit \"furlong\""):
        smafmu.simulate(LOOP, 0.1, start_values={"plant.theta0": "5 furlong"})


def test_a_loaded_system_repeats_fresh_runs_also_after_a_failure():
    rec = ["plant_*.theta", "object.held", "object.grip_min"]
    sv = {"object.object": 3, "command.posture": 5, "plant_*.h": 170.0}
    fresh = smafmu.simulate(HAND, 4.0, start_values=sv, record=rec)
    s = smafmu.System(HAND)
    assert s.components[0] == "plant_thumb" and s.base_step == 0.005 and len(s.components) == 12
    assert s.components_of("GraspObject") == ["object"]
    for _ in range(2):
        got = s.simulate(4.0, start_values=sv, record=rec)
        assert all(np.array_equal(got[k], fresh[k]) for k in fresh)
        with pytest.raises(smafmu.SimulationError, match="inside the object"):
            s.simulate(4.0, start_values={**sv, "object.radius_scale": 3.0}, record=rec)
    got = smafmu.simulate(s, 4.0, start_values=sv, record=rec)
    assert all(np.array_equal(got[k], fresh[k]) for k in fresh)
    data, info = s.simulate(0.1, record="plant_index.theta", with_info=True)
    assert info["units"]["plant_index.theta"] == ("rad", "deg") and info["base_step"] == 0.005
    assert [c["model"] for c in info["components"]][:2] == ["SmaFingerPlant", "AnftsmcController"]


def test_threads_share_a_system_safely():
    s = smafmu.System(LOOP)
    want = s.simulate(2.0, start_values={"controller.kind": 1})
    out = []

    def work():
        for _ in range(3):
            out.append(s.simulate(2.0, start_values={"controller.kind": 1}))

    ts = [threading.Thread(target=work) for _ in range(3)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert len(out) == 9
    assert all(all(np.array_equal(o[k], want[k]) for k in want) for o in out)


def test_run_experiment_gives_the_files_metrics():
    rows = smafmu.run_experiment(GRASP, dist=DIST)
    assert [r["run"] for r in rows] == ["ANFTSMC"] * 4 + ["ESMC"] * 4
    assert [r["name"] for r in rows[:4]] == ["held", "held from", "smallest grip at 15 s", "hottest wire"]
    e = smafmu.Experiment(GRASP, dist=DIST)
    assert e.runs == ["ANFTSMC", "ESMC"] and e.id == "grasp" and e.duration == 15.0
    sv = {"object.object": 2, "command.posture": 4, "plant_*.Ta": "22 degC"}
    got, data = e.run("ESMC", start_values=sv, with_results=True, record=["object.held"])
    assert got == smafmu.run_experiment(GRASP, dist=DIST, controller="ESMC", start_values=sv)
    # the same numbers from the recording, in Python
    held = data["object.held"]
    k13 = 2600
    v = {r["name"]: r["value"] for r in got}
    assert v["held"] == float(held[k13:3000].all())
    assert v["smallest grip at 15 s"] == data["object.grip_min"][3000]
    t_wire = max(data[k].max() for k in data if k.endswith(".T_wire"))
    assert v["hottest wire"] == t_wire - 273.15
    with pytest.raises(ValueError, match="no run \"PID\""):
        e.run("PID")
    with pytest.raises(ValueError, match="name the run"):
        e.run()


def test_the_package_type_checks():
    """The stub (smafmu/_native.pyi) and the package's sources agree under mypy."""
    r = subprocess.run([sys.executable, "-m", "mypy", "smafmu", "--ignore-missing-imports", "--no-incremental"],
                       cwd=ROOT / "python", capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (ROOT / "python" / "smafmu" / "py.typed").is_file()


@pytest.mark.parametrize("stop", [1e9, 1e7])
def test_a_stop_time_typo_is_an_error_naming_the_memory_not_an_abort(stop, tmp_path):
    """smafmu.simulate(p, 1e9) aborted the interpreter (the recording was preallocated
    infallibly); now it is an exception naming the stop time and the memory. In a child
    process, so that the old behaviour shows as a dead process, not a dead test run."""
    code = ("import smafmu\n"
            "try:\n"
            f"    smafmu.simulate({str(LOOP)!r}, {stop!r})\n"
            "except Exception as e:\n"
            "    print('refused:', e)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"the interpreter died ({r.returncode}): {r.stderr[-2000:]}"
    assert r.stdout.startswith("refused:"), r.stdout
    assert f"stop time {int(stop)} s" in r.stdout and "GiB" in r.stdout, r.stdout
    cli = subprocess.run([SMAFMU, "simulate", LOOP, "--stop", repr(stop), "--out", tmp_path / "x.csv"],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 1 and "GiB" in cli.stderr, (cli.returncode, cli.stderr)
