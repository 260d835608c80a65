"""What the project's master hands a foreign FMU: real allocateMemory/freeMemory callbacks
(FMI 2.0 requires both; CallbackProbe allocates its instance through them, as FMUs of
other exporters do, so a NULL crashes the host) and a resource location that is a proper
file URI (RFC 8089, percent-encoded), so an FMU finds resources/ even when the temporary
folder's name holds a space, '%' or '#'. Each run is a separate process: before the fix
`smafmu` died of SIGSEGV, and the Python package took the interpreter with it.
The same FMU under Wine is in test_wine.py."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import pytest

from fmu import ROOT

sys.path.insert(0, str(ROOT / "tests" / "foreign"))
import build_probe  # noqa: E402

SMAFMU = ROOT / "target" / "release" / "smafmu"


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    return build_probe.build(tmp_path_factory.mktemp("probe"))


@pytest.fixture
def odd_tmp(tmp_path):
    """A TMPDIR whose name needs percent-encoding (and would decode wrongly without it)."""
    d = tmp_path / "tmp dir %41 #1"
    d.mkdir()
    return d


def values(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return rows


def test_smafmu_simulate_gives_a_foreign_fmu_memory_and_its_resources(probe, odd_tmp, tmp_path):
    out = tmp_path / "probe.csv"
    env = dict(os.environ, TMPDIR=str(odd_tmp))
    r = subprocess.run([SMAFMU, "simulate", probe, "--out", out], env=env, capture_output=True, text=True)
    assert r.returncode == 0, f"smafmu simulate died ({r.returncode}): {r.stderr}"
    rows = values(out)
    assert len(rows) == 6
    assert {float(row["CallbackProbe.resource_value"]) for row in rows} == {float(build_probe.VALUE)}
    assert float(rows[-1]["CallbackProbe.y"]) == pytest.approx(0.05)


def test_python_package_gives_a_foreign_fmu_memory_and_its_resources(probe, odd_tmp):
    code = (
        "import smafmu, sys\n"
        f"r = smafmu.simulate({str(probe)!r}, 0.05)\n"
        "print(sorted(set(float(x) for x in r['CallbackProbe.resource_value'])))\n"
    )
    env = dict(os.environ, TMPDIR=str(odd_tmp))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.returncode == 0, f"the Python process died ({r.returncode}): {r.stderr}"
    assert r.stdout.strip() == f"[{float(build_probe.VALUE)}]"
