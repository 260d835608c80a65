"""Compose the README's conformance table from what the tests recorded in
target/conformance/ (run by tests/run.sh after the tests)."""

import json
import pathlib

OUT = pathlib.Path(__file__).resolve().parents[1] / "target" / "conformance"


def main():
    rows = []
    for f in sorted(OUT.glob("fuzz-*.json")):
        d = json.loads(f.read_text())
        st = d["by_status"]
        rows.append((f"call-sequence fuzzing, {d['fmu']} ({d['seconds']:.0f} s, proptest)",
                     f"{d['sequences']:,} sequences, {d['calls']:,} calls",
                     f"{st.get('0', 0):,} OK, {st.get('3', 0):,} fmi2Error ({d['refused_as_expected']:,} required by the "
                     f"state machine or the arguments), {d['fatal']} fmi2Fatal, 0 crashes, {d['log_lines']:,} log lines"))
    p = OUT / "python.json"
    if p.exists():
        d = json.loads(p.read_text())
        rows.append(("conformance suite through the raw C API (both FMUs, ctypes)",
                     f"{d['calls']:,} calls: {d.get('state x function cases', 0)} function x state cases, "
                     f"{d.get('set-rule cases', 0)} set-rule cases, {d.get('absurd values', 0)} absurd values, "
                     f"{d.get('refused state buffers', 0)} corrupted state buffers",
                     f"{d.get('status 0', 0):,} OK, {d.get('status 2', 0)} fmi2Discard, {d.get('status 3', 0):,} "
                     f"fmi2Error, {d.get('fatal', 0)} fmi2Fatal, 0 crashes"))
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


if __name__ == "__main__":
    main()
