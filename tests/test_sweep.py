"""Parameter studies on Dask (`python -m smafmu.sweep`, python/smafmu/sweep.py): every test
on a LocalCluster of 2 worker processes and a small N.

* serial (no Dask) and distributed runs give the same table, bit for bit;
* a worker killed mid-sweep costs a retry: the sweep completes with every trial once;
* a client killed mid-sweep resumes on the next run, and no chunk is computed twice (the
  manifest's log);
* a draw that an FMU refuses is a row with status "failed" and the FMU's message;
* Exp. f's success rate is a function of its seed alone;
* results are never mixed: the resume key covers the native library and numpy's version
  (and a mismatch names what changed), a torn last line of chunks.jsonl costs only its own
  chunk, read_table checks each chunk's SHA-256, a missing metric is not "ok", and two runs
  on one folder at once are refused.
"""

import dataclasses
import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

import smafmu
from smafmu import _native, sweep
from smafmu.spec import SpecError
from fmu import DIST, ROOT

GRASP = ROOT / "packaging" / "experiments" / "hand" / "grasp.toml"
EXP_F = ROOT / "packaging" / "sweeps" / "exp_f.toml"
EXP_G = ROOT / "packaging" / "sweeps" / "exp_g.toml"


def grasp_spec(tmp_path, trials, chunk, extra="", name="grasp_small"):
    """A small grasp study (the structure of Exp. f)."""
    p = tmp_path / f"{name}.toml"
    p.write_text(
        f"""
name = "{name}"
experiments = ["{GRASP}"]
dist = "{DIST}"
trials = {trials}
seed = 7
chunk = {chunk}
success = "held"
compare = ["ANFTSMC", "ESMC"]

[[vary]]
name = "object"
target = "object.object"
choice = [1, 2, 3]
with = {{ "command.posture" = [3, 4, 5] }}

[[vary]]
name = "Ta_degC"
targets = ["plant_*.Ta"]
uniform = [20.0, 30.0]
unit = "degC"

[[vary]]
name = "h"
targets = ["plant_*.h"]
normal = {{ mean = 150.0, sd = 10.0, clip = [120.0, 180.0] }}
{extra}

[[metric]]
column = "held"
name = "held"

[[metric]]
column = "grip_min_Nm"
name = "smallest grip at 15 s"
better = "higher"
"""
    )
    return p


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def table_bytes(out):
    return (out / "results.csv").read_bytes(), pq.read_table(out / "results.parquet")


def test_serial_and_distributed_give_the_same_table(tmp_path, client):
    spec = grasp_spec(tmp_path, trials=8, chunk=2)
    a = sweep.run(spec, out=tmp_path / "serial", workers=0, progress=False)
    b = sweep.run(spec, out=tmp_path / "dask", client=client, progress=False)
    assert a.mode.startswith("serial") and b.mode == "dask client"
    ca, ta = table_bytes(tmp_path / "serial")
    cb, tb = table_bytes(tmp_path / "dask")
    assert ca == cb and ta.equals(tb)
    rows = ta.to_pylist()
    assert [(r["trial"], r["controller"]) for r in rows] == [(t, c) for t in range(8) for c in ("ANFTSMC", "ESMC")]
    # both controllers on the same draws
    for t in range(8):
        x, y = rows[2 * t], rows[2 * t + 1]
        assert (x["object"], x["Ta_degC"], x["h"]) == (y["object"], y["Ta_degC"], y["h"])
        assert 20 <= x["Ta_degC"] <= 30 and 120 <= x["h"] <= 180
    # a larger sweep with the same seed extends the table: its first trials are the same
    c = sweep.run(spec, out=tmp_path / "dask", client=client, trials=12, progress=False)
    assert c.reused == 4 and c.computed == 2
    assert c.table.slice(0, 16).equals(tb)
    for f in ("REPORT.md", "summary.json", "summary.csv", "success.png", "metrics_box.png", "metrics_hist.png", "compare.png"):
        assert (tmp_path / "dask" / f).is_file(), f


def test_a_resume_at_another_trial_count_reads_each_trial_once(tmp_path):
    # 9 trials in chunks of 2 end with the chunk 8-9; 12 trials need 8-10 instead, and
    # both are in the folder afterwards: the table is that of the 12 trials' own chunks
    spec = grasp_spec(tmp_path, trials=9, chunk=2)
    out = tmp_path / "out"
    nine = sweep.run(spec, out=out, workers=0, progress=False, report=False)
    twelve = sweep.run(spec, out=out, workers=0, trials=12, progress=False, report=False)
    assert twelve.reused == 4 and twelve.computed == 2
    assert {"00000008-00000009", "00000008-00000010"} <= set(sweep.read_manifest(out)["chunks"])
    keys = [(r["trial"], r["controller"]) for r in twelve.table.to_pylist()]
    assert keys == [(t, c) for t in range(12) for c in ("ANFTSMC", "ESMC")]
    assert twelve.table.slice(0, 18).equals(nine.table)
    # the stored table follows the last session; back to 9 trials, the 8-9 chunk is read again
    again = sweep.run(spec, out=out, workers=0, progress=False, report=False)
    assert again.computed == 0 and again.table.equals(nine.table)
    # a trial re-run alone is compared with the rows of its own spec only
    other = tmp_path / "other.toml"
    other.write_text(spec.read_text().replace("seed = 7", "seed = 8"))
    r = subprocess.run([sys.executable, "-m", "smafmu.sweep", str(other), "--only-trial", "1", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "holds the rows of another spec" in r.stderr, r.stderr
    r = subprocess.run([sys.executable, "-m", "smafmu.sweep", str(spec), "--only-trial", "8", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr.count("identical to the stored row") == 2, r.stderr
    # a folder with chunks missing (an interrupted sweep) still compares the trials it has
    (out / "chunks" / "00000000-00000002.parquet").unlink()
    r = subprocess.run([sys.executable, "-m", "smafmu.sweep", str(spec), "--only-trial", "3", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0 and r.stderr.count("identical to the stored row") == 2, r.stderr
    r = subprocess.run([sys.executable, "-m", "smafmu.sweep", str(spec), "--only-trial", "1", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "holds no chunk with trial 1" in r.stderr, r.stderr
    assert json.loads(r.stdout.splitlines()[0])["trial"] == 1


def test_a_sweep_of_a_single_fmu(tmp_path):
    # the component of a single-FMU system is named after the file: the bundle keeps the name
    p = tmp_path / "plant_h.toml"
    p.write_text(f"""
name = "plant_h"
experiments = ["{ROOT / 'packaging' / 'experiments' / 'examples' / 'SmaFingerPlant.toml'}"]
dist = "{DIST}"
trials = 3
seed = 3
chunk = 2

[[vary]]
name = "h"
targets = ["SmaFingerPlant.h"]
uniform = [100.0, 200.0]

[[metric]]
column = "T_max_degC"
name = "hottest wire"
""")
    got = sweep.run(p, out=tmp_path / "out", workers=0, progress=False, report=False)
    rows = got.table.to_pylist()
    assert [r["status"] for r in rows] == ["ok"] * 3, rows
    # stiller air, hotter wire: the draw reaches the FMU
    by_h = sorted(rows, key=lambda r: r["h"])
    assert by_h[0]["T_max_degC"] > by_h[-1]["T_max_degC"] > 40, by_h


def test_a_killed_worker_costs_a_retry_and_every_trial_appears_once(tmp_path):
    from distributed import Client, LocalCluster

    spec = grasp_spec(tmp_path, trials=24, chunk=2)
    want = sweep.run(spec, out=tmp_path / "serial", workers=0, progress=False).table
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    c = Client(cluster)
    try:
        pids = list(c.run(os.getpid).values())
        killed = []

        def kill_one(res):
            if not killed:
                victim = next(p for p in pids if not res["worker"].endswith(f":{p}"))
                os.kill(victim, signal.SIGKILL)  # the other worker, busy with its next chunk
                killed.append(victim)

        got = sweep.run(spec, out=tmp_path / "dask", client=c, progress=False, on_chunk=kill_one)
        assert killed
        # the worker process is gone (its nanny started a new one)
        time.sleep(0.5)
        with pytest.raises(ProcessLookupError):
            os.kill(killed[0], 0)
    finally:
        c.close()
        cluster.close()
    keys = [(r["trial"], r["controller"]) for r in got.table.to_pylist()]
    assert len(keys) == len(set(keys)) == 48
    assert got.table.equals(want)
    man = sweep.read_manifest(tmp_path / "dask")
    assert sorted(e["chunk"] for e in man["log"]) == sorted(man["chunks"]) and len(man["chunks"]) == 12
    assert man["sessions"][-1]["lost"] == []


def test_a_killed_client_resumes_and_computes_no_chunk_twice(tmp_path):
    spec = grasp_spec(tmp_path, trials=60, chunk=2)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "smafmu.sweep", str(spec), "--workers", "2", "--out", str(out), "--no-progress"]
    # its own session, so that the client and its local cluster are killed together
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    man = out / "chunks.jsonl"
    deadline = time.time() + 120
    written = 0
    try:
        while time.time() < deadline and proc.poll() is None:
            if man.exists():
                written = man.read_text().count("\n")
                if written >= 3:
                    break
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    first = sweep.read_manifest(out)
    done_first = set(first["chunks"])
    assert 3 <= len(done_first) < 30, f"the kill should land mid-sweep ({len(done_first)} of 30 chunks)"
    # the rerun resumes: only the missing chunks are computed
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    d = sweep.read_manifest(out)
    log = [e["chunk"] for e in d["log"]]
    assert len(log) == len(set(log)) == 30, "a chunk was computed twice"
    assert {e["chunk"] for e in d["log"] if e["session"] == 1} == done_first
    assert d["sessions"][1]["chunks_reused"] == len(done_first)
    assert d["sessions"][1]["chunks_to_compute"] == 30 - len(done_first)
    t = pq.read_table(out / "results.parquet")
    keys = [(x["trial"], x["controller"]) for x in t.to_pylist()]
    assert len(keys) == len(set(keys)) == 120
    want = sweep.run(spec, out=tmp_path / "serial", workers=0, progress=False, report=False).table
    assert t.equals(want)


def test_a_refused_draw_is_recorded_not_fatal(tmp_path, client):
    # Ta up to 40 degC: above Mf = 35.86 degC the plant refuses its parameters; a radius
    # scale up to 2.5 puts the finger joint inside the object for some draws
    extra = """
[[vary]]
name = "radius_scale"
target = "object.radius_scale"
uniform = [1.0, 2.5]
"""
    spec = grasp_spec(tmp_path, trials=12, chunk=3, extra=extra).read_text()
    spec = spec.replace("uniform = [20.0, 30.0]", "uniform = [28.0, 40.0]")
    p = tmp_path / "failing.toml"
    p.write_text(spec)
    got = sweep.run(p, out=tmp_path / "out", client=client, progress=False)
    rows = got.table.to_pylist()
    assert len(rows) == 24
    failed = [r for r in rows if r["status"] == "failed"]
    ok = [r for r in rows if r["status"] == "ok"]
    assert failed and ok
    for r in failed:
        hot = r["Ta_degC"] >= 35.86
        assert ("the rest state would not be fully martensitic" in r["message"]) == hot, r
        assert r["message"].startswith("grasp: "), r["message"]
        assert "inside the object" in r["message"] or hot
        assert r["held"] != r["held"]  # NaN
    for r in ok:
        assert r["Ta_degC"] < 35.86 and r["message"] == ""
    # a trial that ran after refused ones on the same worker is the trial alone
    for r in ok[:2]:
        alone = sweep.rerun(p, r)
        assert alone == [r]
    summ = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summ["controllers"]["ANFTSMC"]["failed"] == len(failed) // 2
    assert "## Failed trials" in (tmp_path / "out" / "REPORT.md").read_text()


def test_exp_f_success_rate_is_reproducible_from_its_seed(tmp_path, client):
    a = sweep.run(EXP_F, out=tmp_path / "a", client=client, trials=10, progress=False)
    b = sweep.run(EXP_F, out=tmp_path / "b", workers=0, trials=10, progress=False)
    assert a.table.equals(b.table)
    sa = json.loads((tmp_path / "a" / "summary.json").read_text())
    sb = json.loads((tmp_path / "b" / "summary.json").read_text())
    for c in ("ANFTSMC", "ESMC"):
        assert sa["controllers"][c]["success_rate"] == sb["controllers"][c]["success_rate"]
    cols = a.table.column_names
    for c in ("trial", "controller", "object", "radius_scale", "distance_scale", "angle_offset_deg", "Ta_degC", "h",
              "held", "t_held_s", "grip_min_Nm", "T_max_degC", "status"):
        assert c in cols
    rows = a.table.to_pylist()
    assert {r["object"] for r in rows} <= {1, 2, 3}
    assert all(0.95 <= r["radius_scale"] <= 1.05 and -3 <= r["angle_offset_deg"] <= 3 for r in rows)
    # one trial alone from the command line, compared with its stored rows
    r = subprocess.run([sys.executable, "-m", "smafmu.sweep", str(EXP_F), "--only-trial", "7", "--out", str(tmp_path / "a")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("identical to the stored row") == 2
    assert json.loads(r.stdout.splitlines()[0])["trial"] == 7


def test_a_system_that_cannot_travel_to_the_workers_is_refused(tmp_path):
    import zipfile

    folder = tmp_path / "hand"
    zipfile.ZipFile(DIST / "SmaHand.ssp").extractall(folder)
    exp = tmp_path / "grasp.toml"
    exp.write_text(GRASP.read_text().replace('system = "SmaHand.ssp"', f'system = "{folder}"'))
    spec = grasp_spec(tmp_path, 2, 1).read_text().replace(str(GRASP), str(exp))
    p = tmp_path / "folder.toml"
    p.write_text(spec)
    with pytest.raises(SpecError, match="cannot be shipped to the workers"):
        sweep.plan(sweep.load(p))


def test_exp_g_spec_resolves_its_metrics(tmp_path):
    p, _ = sweep.plan(sweep.load(EXP_G))
    assert p.controllers == ("ANFTSMC", "ESMC") and p.exp_ids == ("exp_b", "exp_d_step")
    assert len(p.metrics) == 11
    sv = p.spec.start_values(3)
    assert sv["plant.CA"] == sv["plant.CM"] and sv["plant.CA"][1] == "MPa/K"
    assert 0 <= sv["plant.load_mass"] <= 0.1


def test_spec_errors_name_the_field(tmp_path):
    base = grasp_spec(tmp_path, 4, 2).read_text()
    for bad, msg in [
        (base.replace("seed = 7", "seed = 7\ntrails = 3"), "unknown keys"),
        (base.replace('name = "smallest grip at 15 s"', 'name = "smallest grip"'), "no metric row"),
        (base.replace("uniform = [20.0, 30.0]", "uniform = [20.0]"), "uniform = \\[low, high\\]"),
        (base.replace('with = { "command.posture" = [3, 4, 5] }', 'with = { "command.posture" = [3, 4] }'), "one value per"),
    ]:
        p = tmp_path / "bad.toml"
        p.write_text(bad)
        with pytest.raises(SpecError, match=msg):
            sweep.plan(sweep.load(p))
    out = tmp_path / "o"
    sweep.run(grasp_spec(tmp_path, 2, 1), out=out, workers=0, progress=False, report=False)
    other = tmp_path / "seed8.toml"
    other.write_text(grasp_spec(tmp_path, 2, 1).read_text().replace("seed = 7", "seed = 8"))
    with pytest.raises(sweep.SweepError, match="--fresh"):
        sweep.run(other, out=out, workers=0, progress=False)
    assert sweep.run(other, out=out, workers=0, progress=False, fresh=True, report=False).computed == 2


def test_the_key_covers_the_native_library_and_numpy(tmp_path, monkeypatch):
    spec = grasp_spec(tmp_path, trials=2, chunk=1)
    out = tmp_path / "out"
    sweep.run(spec, out=out, workers=0, progress=False, report=False)
    lib = Path(_native.__file__)
    # a rebuilt library (one byte more) as the loaded file: the chunks are not reused
    rebuilt = tmp_path / lib.name
    rebuilt.write_bytes(lib.read_bytes() + b"\0")
    with monkeypatch.context() as m:
        m.setattr(_native, "__file__", str(rebuilt))
        with pytest.raises(sweep.SweepError, match="the native library changed since these chunks were written") as e:
            sweep.run(spec, out=out, workers=0, progress=False, report=False)
        assert "numpy" not in str(e.value) and "another spec" not in str(e.value) and "--fresh" in str(e.value)
    parts = sweep.read_manifest(out)["key_parts"]
    assert parts["native"] == hashlib.sha256(lib.read_bytes()).hexdigest()
    assert parts["numpy"] == np.__version__
    real = np.__version__
    with monkeypatch.context() as m:
        m.setattr(np, "__version__", "1.26.4")
        with pytest.raises(sweep.SweepError, match=re.escape(f"numpy {real} -> 1.26.4")) as e:
            sweep.run(spec, out=out, workers=0, progress=False, report=False)
        assert "native library" not in str(e.value)
        # --fresh is the way out
        assert sweep.run(spec, out=out, workers=0, progress=False, report=False, fresh=True).computed == 2
    with pytest.raises(sweep.SweepError, match=re.escape(f"numpy 1.26.4 -> {real}")):
        sweep.run(spec, out=out, workers=0, progress=False, report=False)
    # a manifest of before the key had parts is refused too, not taken for a match
    sweep.run(spec, out=out, workers=0, progress=False, report=False, fresh=True)
    d = json.loads((out / "manifest.json").read_text())
    d["key"] = d.pop("key_parts")["spec"]
    (out / "manifest.json").write_text(json.dumps(d))
    with pytest.raises(sweep.SweepError, match="predates"):
        sweep.run(spec, out=out, workers=0, progress=False, report=False)
    # --only-trial compares keys the same way
    r = subprocess.run([sys.executable, "-m", "smafmu.sweep", str(spec), "--only-trial", "1", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "predates" in r.stderr, r.stderr


def test_a_worker_of_another_build_refuses_its_tasks(tmp_path, client, monkeypatch):
    # the client's library, as its loaded file, is not the workers' (which import the real one)
    lib = Path(_native.__file__)
    rebuilt = tmp_path / lib.name
    rebuilt.write_bytes(lib.read_bytes() + b"\0")
    monkeypatch.setattr(_native, "__file__", str(rebuilt))
    spec = grasp_spec(tmp_path, trials=2, chunk=1)
    with pytest.raises(sweep.SweepError, match="chunks were lost.*runs another native library"):
        sweep.run(spec, out=tmp_path / "out", client=client, progress=False, report=False)
    assert sweep.read_manifest(tmp_path / "out")["log"] == []


def test_a_torn_last_record_costs_only_its_chunk(tmp_path):
    spec = grasp_spec(tmp_path, trials=4, chunk=2)
    out = tmp_path / "out"
    sweep.run(spec, out=out, workers=0, progress=False, report=False)
    log = out / "chunks.jsonl"
    lines = log.read_text().splitlines(keepends=True)
    assert len(lines) == 2
    # the client killed while appending the second chunk's line
    log.write_text(lines[0] + lines[1][: len(lines[1]) // 2])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = sweep.run(spec, out=out, workers=0, trials=6, progress=False, report=False)
    text = log.read_text()
    bad = []
    for line in text.splitlines():
        try:
            json.loads(line)
        except ValueError:
            bad.append(line)
    assert not bad and text.endswith("\n"), text
    recs = [json.loads(line) for line in text.splitlines()]
    assert [(r["chunk"], r["session"]) for r in recs] == [
        ("00000000-00000002", 1), ("00000002-00000004", 2), ("00000004-00000006", 2)]
    assert got.reused == 1 and got.computed == 2
    assert any(issubclass(w.category, sweep.SweepWarning) and "torn" in str(w.message) for w in caught), caught
    again = sweep.run(spec, out=out, workers=0, trials=6, progress=False, report=False)
    assert again.computed == 0 and again.table.equals(got.table)


def test_read_table_checks_each_chunk_against_its_sha256(tmp_path):
    spec = grasp_spec(tmp_path, trials=4, chunk=2)
    out = tmp_path / "out"
    want = sweep.run(spec, out=out, workers=0, progress=False, report=False).table
    first, second = out / "chunks" / "00000000-00000002.parquet", out / "chunks" / "00000002-00000004.parquet"
    # a valid chunk file with the wrong rows
    second.write_bytes(first.read_bytes())
    with pytest.raises(sweep.SweepError, match=re.escape(str(second)) + ": its SHA-256"):
        sweep.read_table(out)
    # the next run computes it again
    again = sweep.run(spec, out=out, workers=0, progress=False, report=False)
    assert again.computed == 1 and again.table.equals(want) and sweep.read_table(out).equals(want)


def test_a_missing_metric_is_not_ok(tmp_path):
    p, bundle = sweep.plan(sweep.load(grasp_spec(tmp_path, trials=2, chunk=1)))
    exps = sweep._experiments(bundle)
    ghost = dataclasses.replace(p, metrics=p.metrics + (("ghost", 0, "no such row", "lower"),))
    plain = sweep.trial_rows(p, exps, 0)
    rows = sweep.trial_rows(ghost, exps, 0)
    assert [r["status"] for r in plain] == ["ok", "ok"], plain
    for r, q in zip(rows, plain):
        assert r["status"] == "failed" and r["message"] == 'grasp: missing metric "no such row"', r
        assert r["ghost"] != r["ghost"]  # NaN
        # the metrics the run has are kept
        assert all(r[c] == q[c] or (r[c] != r[c] and q[c] != q[c]) for c in ("held", "grip_min_Nm"))


def test_a_second_run_on_one_out_is_refused(tmp_path):
    spec = grasp_spec(tmp_path, trials=20, chunk=1)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "smafmu.sweep", str(spec), "--workers", "0", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = out / "chunks.jsonl"
    try:
        deadline = time.time() + 120
        while time.time() < deadline and proc.poll() is None:
            if log.exists() and log.read_text().count("\n") >= 1:
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the first run should still be running"
        holder = re.escape(f"{out} is in use by another sweep run (pid {proc.pid} ")
        with pytest.raises(sweep.SweepError, match=holder):
            sweep.run(spec, out=out, workers=0, progress=False, report=False)
        # nor may --fresh delete the running sweep's chunks
        with pytest.raises(sweep.SweepError, match=holder):
            sweep.run(spec, out=out, workers=0, progress=False, report=False, fresh=True)
        assert (out / "manifest.json").is_file() and log.is_file()
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    # the killed run's lock file is left behind and blocks nothing
    assert (out / ".sweep.lock").read_text().split()[0] == str(proc.pid)
    got = sweep.run(spec, out=out, workers=0, trials=2, progress=False, report=False)
    assert got.reused >= 1
