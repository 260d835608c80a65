"""Tuning a controller (`smafmu tune`, `python -m smafmu.tune`, python/smafmu/tune.py):

* a tuning spec's mistakes are refused with the file and the field, a parameter that the
  system does not have with close names, a metric row that no file has with the rows;
* a small tuning improves on its start, writes every candidate with its status, and the
  tuned set (tuned.ssv, valid against the SSP schema) reproduces the report's metrics
  exactly in a fresh run;
* a candidate that an FMU refuses is recorded with the FMU's message, and a search whose
  every candidate breaks a constraint recommends nothing;
* a killed client resumes and computes no candidate twice, and ends where an
  uninterrupted tuning ends;
* the heavy finger (model reference §12.2): the defaults fail Exp. b, the tuned sets meet
  the target; the paper's finger: the tuner finds the §2.11 choices again or a lower cost.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

import pytest

import smafmu
from smafmu import tune
from smafmu.spec import SpecError
from fmu import DIST, ROOT
from test_ssp_schema import problems

EXP_B = ROOT / "packaging" / "experiments" / "finger" / "exp_b.toml"
HEAVY = ROOT / "packaging" / "tuning" / "heavy_finger.toml"
PAPER = ROOT / "packaging" / "tuning" / "paper_finger.toml"
SMAFMU = ROOT / "target" / "release" / "smafmu"


def small_spec(tmp_path, body="", search='method = "coordinate"\nrounds = 2', name="small"):
    """Exp. b of the paper's finger, ANFTSMC only, two parameters on small grids."""
    p = tmp_path / f"{name}.toml"
    p.write_text(
        f"""
name = "{name}"
experiments = ["{EXP_B}"]
dist = "{DIST}"
controllers = ["ANFTSMC"]
chunk = 2

[[parameter]]
name = "g_hat"
range = [1000.0, 16000.0]
scale = "log"
grid = [2000.0, 8000.0]

[[parameter]]
name = "omega_r"
range = [0.5, 4.0]
scale = "log"
grid = [0.5, 2.0]

[[term]]
metric = "steps: mean settling time (unsettled = window length)"
ref = 1.0

[[term]]
metric = "steps: mean steady-state error"
ref = 0.1
{body}
[search]
{search}
"""
    )
    return p


def identification_csv(tmp_path, angle=lambda deg: deg):
    """Exp. a's identification run recorded through the plant FMU, as a user records one
    (u = 0.2 - 0.2 cos(2 pi t / 40) A for 80 s at 5 ms): time, current, angle(deg)."""
    import numpy as np

    r = smafmu.simulate(DIST / "SmaFingerPlant.fmu", 80.0, step=0.005,
                        stimuli={"SmaFingerPlant.current": {"sinusoid": {"amplitude": -0.2, "offset": 0.2, "period": 40.0}}},
                        record=["SmaFingerPlant.theta", "SmaFingerPlant.current"])
    rec = tmp_path / "rec.csv"
    np.savetxt(rec, np.c_[r["time"], r["SmaFingerPlant.current"], angle(np.degrees(r["SmaFingerPlant.theta"]))],
               delimiter=",", header="time_s,current_A,angle_deg", comments="")
    return rec


def read_ssv(path):
    ns = {"ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
    out = {}
    for p in ET.parse(path).getroot().iterfind(".//ssv:Parameter", ns):
        (v,) = list(p)
        kind = v.tag.rsplit("}", 1)[1]
        out[p.attrib["name"]] = float(v.attrib["value"]) if kind == "Real" else int(v.attrib["value"])
    return out


def test_spec_errors_name_the_field(tmp_path):
    cases = {
        'bogus = 1\n': "unknown field 'bogus'",
        '[[parameter]]\nname = "g_hat"\nrange = [1.0, 2.0]\n': 'parameter "g_hat": given twice',
        '[[parameter]]\nname = "l1"\nrange = [0.0, 2.0]\nscale = "log"\n': "a log scale needs a range above 0",
        '[[parameter]]\nname = "l1"\nrange = [2.0, 1.0]\n': "low must be below high",
        '[[parameter]]\nname = "l1"\nrange = [1.0, 2.0]\ngrid = [3.0]\n': "grid value 3 outside its range",
        '[[constraint]]\nmetric = "steps: mean overshoot"\n': "give max, min or both",
        '[start]\nTa = "24 degC"\n': "start value Ta = '24 degC': give it as a plain number in the FMU's unit",
    }
    for body, want in cases.items():
        p = small_spec(tmp_path, body)
        with pytest.raises(SpecError, match=want.replace("(", r"\(").replace("[", r"\[")):
            tune.load(p)


def test_unknown_parameters_and_metrics_are_refused_with_what_exists(tmp_path):
    p = small_spec(tmp_path, '[[parameter]]\nname = "g_hatt"\nrange = [1.0, 2.0]\n')
    with pytest.raises(SpecError, match=r"controller\.g_hatt.*did you mean 'controller\.g_hat'"):
        tune.prepare(tune.load(p))
    p = small_spec(tmp_path, '[[term]]\nmetric = "steps: mean overshot"\n')
    with pytest.raises(SpecError, match=r"no metric row of that name \(rows: exp_b: 'steps: mean overshoot'"):
        tune.prepare(tune.load(p))
    p = small_spec(tmp_path, '[[parameter]]\nname = "use_prefilter"\nrange = [0.0, 1.0]\n')
    with pytest.raises(SpecError, match="is a Boolean: the tuner tunes Real and Integer parameters"):
        tune.prepare(tune.load(p))
    p = small_spec(tmp_path, '[[parameter]]\nname = "K"\nrange = [0.1, 1.0]\ncontrollers = ["ESMC"]\n')
    with pytest.raises(SpecError, match="no run ESMC is tuned"):
        tune.prepare(tune.load(p))


def test_a_small_tuning_improves_and_its_set_reproduces_its_metrics(tmp_path):
    spec = small_spec(tmp_path)
    out = tmp_path / "out"
    res = tune.run(spec, out=out, workers=0, progress=False)
    c = "ANFTSMC"
    cost = lambda row: res.judged[row["id"]][0]  # noqa: E731
    assert res.feasible(c)
    assert cost(res.after[c]) <= cost(res.before[c])
    # the start is the system's own values, read from the run
    assert res.start[c] == {"g_hat": 4000.0, "omega_r": 1.0}
    # the path: the best cost never rises, and it ends at the tuned candidate's cost
    best = [s.best for s in res.path if s.best is not None]
    assert best == sorted(best, reverse=True)
    assert best[-1] == cost(res.after[c])
    # every candidate is in candidates.csv once, with its status
    lines = (out / "candidates.csv").read_text().splitlines()
    ids = [ln.split(",")[0] for ln in lines[1:]]
    assert len(ids) == len(set(ids)) == len(tune.read_candidates(out)) == res.computed
    assert res.computed >= 5
    # tuned.ssv: valid SSP, the tuned values exactly, and a fresh run gives the same metrics
    data = (out / "tuned.ssv").read_bytes()
    assert problems(data, "ssv", "tuned.ssv") == []
    vals = read_ssv(out / "tuned.ssv")
    assert vals == res.tuned[c]
    e = smafmu.Experiment(EXP_B, dist=DIST)
    rows = e.run(c, start_values={f"controller.{k}": v for k, v in vals.items()})
    fresh = {f"exp_b: {r['name']}": r["value"] for r in rows}
    assert fresh == res.after[c]["metrics"]
    summary = json.loads((out / "result.json").read_text())
    assert summary["controllers"][c]["metrics_after"] == fresh
    report = (out / "REPORT.md").read_text()
    assert "## ANFTSMC" in report and "cost_path.png" in report
    # a second run of the same spec computes nothing and gives the same result
    again = tune.run(spec, out=out, workers=0, progress=False)
    assert again.computed == 0 and again.tuned == res.tuned


def test_a_refused_candidate_is_recorded_with_the_fmus_message(tmp_path):
    # beta3 = 2.2 breaks the controller's rule 1 < beta3 < 2: that candidate's every run errors
    body = '[[parameter]]\nname = "beta3"\nrange = [1.2, 2.5]\ngrid = [1.3, 2.2]\n'
    spec = small_spec(tmp_path, body)
    out = tmp_path / "out"
    res = tune.run(spec, out=out, workers=0, progress=False)
    failed = [r for r in tune.read_candidates(out) if r["messages"]]
    assert failed and all(r["values"]["beta3"] == 2.2 for r in failed)
    assert all("beta3" in m for r in failed for m in r["messages"])
    csv = (out / "candidates.csv").read_text()
    assert ",failed," in csv and "beta3" in csv
    assert res.feasible("ANFTSMC") and res.tuned["ANFTSMC"]["beta3"] in (1.3, 1.4)
    assert "refused (by an FMU or the master" in (out / "REPORT.md").read_text()


def test_no_feasible_candidate_recommends_nothing(tmp_path):
    body = '[[constraint]]\nmetric = "steps: mean overshoot"\nmax = -1.0\n'
    spec = small_spec(tmp_path, body)
    out = tmp_path / "out"
    res = tune.run(spec, out=out, workers=0, progress=False)
    assert not res.feasible("ANFTSMC")
    assert not (out / "tuned.ssv").exists() and not (out / "tuned_ANFTSMC.ssv").exists()
    assert all(r[1] == "violated" for r in res.judged.values())
    assert all("max -1" in "; ".join(r[2]) for r in res.judged.values())
    assert "No feasible candidate was found for ANFTSMC" in (out / "REPORT.md").read_text()
    r = subprocess.run(
        [sys.executable, "-m", "smafmu.tune", str(spec), "--workers", "0", "--out", str(out), "--no-progress"],
        capture_output=True, text=True, timeout=300,
    )
    assert r.returncode == 3 and "no feasible candidate" in r.stderr


def test_smafmu_tune_runs_the_tuner(tmp_path):
    if not SMAFMU.exists():
        pytest.skip("target/release/smafmu is built by tests/run.sh")
    spec = small_spec(tmp_path)
    env = {**os.environ, "SMAFMU_PYTHON": sys.executable}
    r = subprocess.run([str(SMAFMU), "tune", str(spec), "--workers", "0", "--out", str(tmp_path / "o"), "--no-progress"],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "ANFTSMC: J" in r.stdout and (tmp_path / "o" / "tuned.ssv").exists()
    # from the project's root with no virtual environment active: its own .venv
    bare = {k: v for k, v in os.environ.items() if k not in ("SMAFMU_PYTHON", "VIRTUAL_ENV")}
    r = subprocess.run([str(SMAFMU), "tune", str(spec), "--workers", "0", "--out", str(tmp_path / "o2"), "--no-progress"],
                       capture_output=True, text=True, env=bare, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o2" / "tuned.ssv").read_bytes() == (tmp_path / "o" / "tuned.ssv").read_bytes()
    env["SMAFMU_PYTHON"] = "/nonexistent/python"
    r = subprocess.run([str(SMAFMU), "tune", str(spec)], capture_output=True, text=True, env=env)
    assert r.returncode == 1 and "cannot run /nonexistent/python" in r.stderr and "SMAFMU_PYTHON" in r.stderr


@pytest.mark.slow
def test_a_killed_client_resumes_and_computes_no_candidate_twice(tmp_path):
    spec = small_spec(tmp_path, search='method = ["coordinate", "cmaes"]\nevaluations = 40\npopulation = 6')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "smafmu.tune", str(spec), "--workers", "2", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    log = out / "candidates.jsonl"
    deadline = time.time() + 120
    try:
        while time.time() < deadline and proc.poll() is None:
            if log.exists() and log.read_text().count("\n") >= 8:
                break
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    first = {r["id"] for r in tune.read_candidates(out)}
    assert 8 <= len(first) < 40, f"the kill should land mid-tuning ({len(first)} candidates)"
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = tune.read_candidates(out)
    ids = [x["id"] for x in rows]
    assert len(ids) == len(set(ids)), "a candidate was computed twice"
    assert {x["id"] for x in rows if x["session"] == 1} == first
    man = json.loads((out / "manifest.json").read_text())
    assert man["sessions"][1]["candidates_computed"] == len(ids) - len(first)
    # the same end as an uninterrupted tuning, serial
    want = tune.run(spec, out=tmp_path / "serial", workers=0, progress=False, report=False)
    assert json.loads((out / "result.json").read_text())["controllers"]["ANFTSMC"]["tuned"] == want.tuned["ANFTSMC"]
    assert sorted(ids) == sorted(x["id"] for x in tune.read_candidates(tmp_path / "serial"))


@pytest.mark.slow
def test_the_heavy_finger_defaults_fail_and_the_tuned_sets_meet_the_target(tmp_path):
    out = tmp_path / "heavy"
    res = tune.run(HEAVY, out=out, workers=2, progress=False)
    steps = [f"exp_b_heavy: step {i} ({d}): overshoot" for i, d in
             enumerate(["up 0-10 deg", "up 10-20 deg", "up 20-30 deg", "down 30-20 deg", "down 20-10 deg", "up 10-20 deg"], 1)]
    sse = "exp_b_heavy: steps: mean steady-state error"
    limits = json.loads((out / "result.json").read_text())["passive_return"]
    for c in ("ANFTSMC", "ESMC"):
        b, a = res.before[c]["metrics"], res.after[c]["metrics"]
        # the defaults (§12.2 measured): overshoot, overheating and overstress, no step settled
        why = "; ".join(res.judged[res.before[c]["id"]][2])
        assert "plant.over_temperature" in why and "plant.over_stress" in why
        assert max(b[s] for s in steps) > 5.0
        assert b["exp_b_heavy: steps: steps not settled"] == 6
        # the target: no flag, every overshoot below 10 % of its 10 deg step, half the error
        assert res.feasible(c) and res.after[c]["flags"] == {}
        assert max(a[s] for s in steps) < 1.0
        assert a[sse] <= 0.5 * b[sse]
        assert a["exp_b_heavy: hottest wire"] < 150.0 and a["exp_b_heavy: largest wire stress"] < 600.0
        # no down-step comes down faster than the spring alone can bring it
        for lim, i in zip(limits, (4, 5)):
            t = a[f"exp_b_heavy: step {i} ({'down 30-20 deg' if i == 4 else 'down 20-10 deg'}): settling time"]
            assert t is None or t >= lim["seconds"] - 0.01
        # the tuned set in a fresh run gives the report's metrics exactly
        vals = read_ssv(out / f"tuned_{c}.ssv")
        e = smafmu.Experiment(HEAVY.parent.parent / "experiments" / "heavy_finger" / "exp_b.toml", dist=DIST)
        rows = e.run(c, start_values={f"controller.{k}": v for k, v in vals.items()})
        assert {f"exp_b_heavy: {r['name']}": r["value"] for r in rows} == a
    # the spring's torque falls as the finger comes down: the time lies between the step at
    # the start's rate and at the band's
    for x in limits:
        dist_deg = x["from_deg"] - x["to_deg"] - x["band_deg"]
        assert dist_deg / x["rate_start_deg_s"] < x["seconds"] < dist_deg / x["rate_end_deg_s"]
    report = (out / "REPORT.md").read_text()
    assert "The passive return limit" in report and "before_after_exp_b_heavy.png" in report


@pytest.mark.slow
def test_the_tuner_finds_the_papers_choices_again_or_a_lower_cost(tmp_path):
    res = tune.run(PAPER, out=tmp_path / "paper", workers=2, progress=False)
    chosen = {"etheta_source": 0, "g_hat": 4000.0, "omega_r": 1.0, "ea_min": 1.0, "sat_reading": 0, "psi": 2.0, "s_delta": 0.1}
    cost = {c: (res.judged[res.before[c]["id"]][0], res.judged[res.after[c]["id"]][0]) for c in ("ANFTSMC", "ESMC")}
    # ANFTSMC: the §2.11 choices are coordinate-wise optimal under the §2.11 cost, found again
    assert res.tuned["ANFTSMC"] == chosen, res.tuned["ANFTSMC"]
    assert cost["ANFTSMC"][1] == cost["ANFTSMC"][0]
    # ESMC: the shared choices held; its own K either 0.3 again or one of a lower J(ESMC),
    # which the report shows (README: K = 0.1, 9.69 against 10.08)
    esmc = res.tuned["ESMC"]
    assert {k: esmc[k] for k in chosen if k in esmc} == {k: v for k, v in chosen.items() if k in esmc}
    assert esmc["K"] == 0.3 or cost["ESMC"][1] < cost["ESMC"][0]
    summary = json.loads((tmp_path / "paper" / "result.json").read_text())["controllers"]["ESMC"]
    assert summary["tuned"]["K"] == esmc["K"] and summary["cost_after"] == cost["ESMC"][1]
    print("ESMC K", esmc["K"], "J", cost["ESMC"])


def test_the_first_guess_of_the_projects_own_identification_run_is_the_defaults_and_runs(tmp_path):
    if not SMAFMU.exists():
        pytest.skip("target/release/smafmu is built by tests/run.sh")
    import numpy as np

    rec = identification_csv(tmp_path)
    out = tmp_path / "identify"
    p = subprocess.run([str(SMAFMU), "identify", str(rec), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "first guess for the controller" in p.stdout
    guess = read_ssv(out / "first_guess.ssv")
    assert guess.keys() == {"g_hat", "omega_r", "eps_a"}
    for k, want in {"g_hat": 4000.0, "omega_r": 1.0, "eps_a": 0.1}.items():
        assert abs(guess[k] / want - 1) < 1e-6, (k, guess[k])
    assert json.loads((out / "nominal_model.json").read_text())["first_guess"]["g_hat"] == guess["g_hat"]
    # inside the heavy finger's tuning ranges, and a finite cost as a tuner's start
    ranges = {p.name: (p.lo, p.hi) for p in tune.load(HEAVY).params}
    for k, v in guess.items():
        assert ranges[k][0] <= v <= ranges[k][1], (k, v, ranges[k])
    res = tune.run(small_spec(tmp_path, search='method = "coordinate"\nrounds = 1'), out=tmp_path / "t", workers=0,
                   progress=False, start_from=out / "first_guess.ssv", report=False)
    c = res.judged[res.before["ANFTSMC"]["id"]][0]
    assert c is not None and np.isfinite(c)
    assert res.start["ANFTSMC"]["g_hat"] == guess["g_hat"]


def test_a_refused_identification_writes_no_first_guess(tmp_path):
    if not SMAFMU.exists():
        pytest.skip("target/release/smafmu is built by tests/run.sh")
    # the finger driven backwards: more current, less angle (an inverted angle column)
    rec = identification_csv(tmp_path, angle=lambda deg: 60.0 - deg)
    out = tmp_path / "identify"
    out.mkdir()
    (out / "first_guess.ssv").write_text("stale")
    p = subprocess.run([str(SMAFMU), "identify", str(rec), "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "WARNING: the identified input gain" in p.stdout and "no first guess" in p.stdout
    assert not (out / "first_guess.ssv").exists()
    assert json.loads((out / "nominal_model.json").read_text())["first_guess"] is None


def test_flags_are_recorded_only_in_the_systems_that_have_them(tmp_path):
    # a second experiment on the controller alone (a single FMU, its component named after
    # the file): it has no over_temperature or over_stress, and its runs must still count
    fmu = tmp_path / "controller.fmu"
    shutil.copy(DIST / "AnftsmcController.fmu", fmu)
    exp = tmp_path / "open.toml"
    exp.write_text(f"""
id = "open"
title = "the controller alone"
system = "{fmu}"
duration = "2 s"
controllers = ["ANFTSMC"]

[[stimulus]]
target = "controller.theta_ref"
unit = "deg"
constant = 10

[[metric]]
name = "largest current"
kind = "max"
signal = "controller.current"
""")
    spec = small_spec(tmp_path, '[[term]]\nmetric = "largest current"\nref = 1.0\n')
    spec.write_text(spec.read_text().replace(f'experiments = ["{EXP_B}"]', f'experiments = ["{EXP_B}", "{exp}"]'))
    prep = tune.prepare(tune.load(spec))
    assert prep.flags_per_exp == (("*.over_temperature", "*.over_stress"), ())
    res = tune.run(spec, out=tmp_path / "out", workers=0, progress=False, report=False)
    assert res.feasible("ANFTSMC")
    assert all(not r["messages"] for r in tune.read_candidates(tmp_path / "out"))
    # a flag the spec names itself that matches nothing is refused (a typo would switch the
    # wire's protection off)
    spec.write_text('flags = ["*.over_temprature"]\n' + spec.read_text())
    with pytest.raises(SpecError, match="'\\*.over_temprature' matches no Boolean output"):
        tune.prepare(tune.load(spec))
