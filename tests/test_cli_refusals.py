"""Mistakes on the `smafmu` command line that used to pass silently or with a wrong
message: each is refused, and the message says what was wrong."""

import subprocess

import pytest

from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"


def smafmu(*args, cwd=None):
    return subprocess.run([str(SMAFMU), *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("args,message", [
    (["simulate", DIST / "SmaFingerLoop.ssp", "--stop", "-1"], "-1 s: a time must be finite and > 0"),
    (["simulate", DIST / "SmaFingerLoop.ssp", "--stop", "0.1", "--step", "-0.005"], "-0.005 s: a time must be"),
    (["simulate", DIST / "SmaFingerLoop.ssp", "--stop", "0.1", "--component-step", "controller=-0.01"],
     "--component-step controller=-0.01: -0.01 s: a time must be finite and > 0"),
    (["soak", "--dist", DIST, "--seconds", "-1"], "-1 s: a time must be finite and > 0"),
    (["identify", ROOT / "identify" / "examples" / "synthetic_rig.csv", "--lambda", "-1"],
     "-1 rad/s: a bandwidth must be finite and > 0"),
    (["identify", ROOT / "identify" / "examples" / "synthetic_rig.csv", "--discard", "-2"], "-2 s: must be finite and >= 0"),
])
def test_a_negative_number_is_refused_with_a_reason(tmp_path, args, message):
    out = {"simulate": ["--out", tmp_path / "x.csv"], "identify": ["--out", tmp_path / "id"]}.get(args[0], [])
    r = smafmu(*args, *out)
    assert r.returncode != 0, r.stdout
    assert message in r.stderr and "unexpected argument" not in r.stderr, r.stderr
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("target,connection", [
    ("controller.theta_meas", "plant.theta -> controller.theta_meas"),
    ("plant.current", "controller.current -> plant.current"),
])
def test_a_start_value_on_a_connected_input_is_refused(tmp_path, target, connection):
    # the connection would overwrite the value before the first step: the --set did nothing
    r = smafmu("simulate", DIST / "SmaFingerLoop.ssp", "--stop", "0.1", "--set", f"{target}=0.1",
               "--out", tmp_path / "x.csv")
    assert r.returncode != 0, r.stdout
    assert target in r.stderr and connection in r.stderr, r.stderr
    assert not (tmp_path / "x.csv").exists()


def test_a_start_value_on_an_unconnected_input_still_runs(tmp_path):
    r = smafmu("simulate", DIST / "SmaFingerLoop.ssp", "--stop", "0.1", "--set", "plant.load_mass=50 g",
               "--record", "plant.load_mass", "--out", tmp_path / "x.csv")
    assert r.returncode == 0, r.stderr
    rows = (tmp_path / "x.csv").read_text().splitlines()
    assert rows[0] == "time,plant.load_mass" and float(rows[1].split(",")[1]) == 0.05, rows[:2]
