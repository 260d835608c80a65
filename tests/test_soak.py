"""A 1-hour simulated closed loop (720 000 steps) with random set points, loads and slack
pulses, twice, in two processes: no NaN, time exactly k*Ts at every step, resident
memory that does not grow, and bit-identical outputs (same digest)."""

import json
import subprocess

from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"
OUT = ROOT / "target" / "conformance"


def soak(seed):
    out = subprocess.run([str(SMAFMU), "soak", "--dist", str(DIST), "--seconds", "3600", "--seed", str(seed)],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def test_one_hour_soak_is_clean_and_deterministic_across_processes():
    a, b = soak(7), soak(7)
    other = soak(8)
    assert a["steps"] == 720_000
    assert a["nan"] == 0 and a["time_mismatches"] == 0
    assert a["events"] > 300  # set points, loads and slack pulses actually happened
    assert a["rss_end_kib"] - a["rss_start_kib"] <= 256, a
    assert a["digest"] == b["digest"], "two processes, same inputs: outputs must be bit-identical"
    assert other["digest"] != a["digest"]
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "soak.json").write_text(json.dumps({"runs": [a, b, other]}, indent=1))
