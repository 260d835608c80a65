"""Compose the README's conformance table from what the tests recorded in
target/conformance/ (run by tests/run.sh after the tests). Crashes are counted, not
assumed: the fuzzers count child processes killed by a signal, and the conformance
suite runs each test in a forked process whose crash pytest-forked reports (read here
from the JUnit XML of the run)."""

import json
import pathlib
import sys
import xml.etree.ElementTree as ET
from collections import Counter

OUT = pathlib.Path(__file__).resolve().parents[1] / "target" / "conformance"


def pytest_crashes(junit):
    """(tests run, tests that crashed) in the conformance suite of a JUnit XML file."""
    if not junit.exists():
        return 0, None
    root = ET.parse(junit).getroot()
    run = crashed = 0
    for case in root.iter("testcase"):
        if "test_conformance" not in (case.get("classname") or ""):
            continue
        run += 1
        for bad in list(case.findall("failure")) + list(case.findall("error")):
            if "CRASHED" in (bad.get("message") or "") + (bad.text or ""):
                crashed += 1
    return run, crashed


def main():
    rows = []
    for f in sorted(OUT.glob("fuzz-*.json")):
        d = json.loads(f.read_text())
        st = d["by_status"]
        rows.append((f"call-sequence fuzzing, {d['fmu']} ({d['seconds']:.0f} s, proptest, {d['children']} child processes)",
                     f"{d['sequences']:,} sequences, {d['calls']:,} calls",
                     f"{st.get('0', 0):,} OK, {st.get('1', 0):,} fmi2Warning, {st.get('3', 0):,} fmi2Error "
                     f"({d['refused_as_expected']:,} required by the state machine or the arguments), "
                     f"{d['required_ok']:,} calls that had to succeed did, {d['fatal']} fmi2Fatal, "
                     f"{d['crashes']} crashes, {d['log_lines']:,} log lines"))
    parts = sorted((OUT / "python").glob("*.json"))
    run, crashed = pytest_crashes(OUT / "pytest.xml")
    if parts:
        d = Counter()
        for p in parts:
            d.update({k: v for k, v in json.loads(p.read_text()).items() if isinstance(v, int)})
        crash_text = "crashes not counted (no JUnit XML)" if crashed is None else f"{crashed} crashes in {run} forked tests"
        rows.append(("conformance suite through the raw C API (every FMU, ctypes)",
                     f"{d['calls']:,} calls: {d.get('state x function cases', 0)} function x state cases, "
                     f"{d.get('set-rule cases', 0)} set-rule cases, {d.get('absurd values', 0)} absurd values, "
                     f"{d.get('refused state buffers', 0)} corrupted state buffers, "
                     f"{d.get('forged-handle calls', 0)} forged handles, {d.get('oversized nvr', 0)} oversized arrays, "
                     f"{d.get('re-entrant calls', 0)} re-entrant calls",
                     f"{d.get('status 0', 0):,} OK, {d.get('status 2', 0)} fmi2Discard, {d.get('status 3', 0):,} "
                     f"fmi2Error, {d.get('fatal', 0)} fmi2Fatal, {crash_text}"))
    s = OUT / "soak.json"
    if s.exists():
        runs = json.loads(s.read_text())["runs"]
        a = runs[0]
        rows.append(("1-hour closed-loop soak, 3 runs in 3 processes",
                     f"{a['steps']:,} steps each, {a['events']} random set-point/load/slack events",
                     f"{a['nan']} NaN, {a['time_mismatches']} steps off k*Ts, RSS {a['rss_start_kib']} -> "
                     f"{a['rss_end_kib']} KiB, same seed same digest: {runs[0]['digest'] == runs[1]['digest']}, "
                     f"{a['wall_s']:.1f} s wall"))
    text = "| what was tried | how much | what happened |\n|---|---|---|\n"
    text += "".join(f"| {a} | {b} | {c} |\n" for a, b, c in rows)
    (OUT / "TABLE.md").write_text(text)
    print(text)
    if crashed:
        sys.exit(f"{crashed} conformance tests crashed")


if __name__ == "__main__":
    main()
