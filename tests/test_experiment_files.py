"""A user's own experiment files through `smafmu run`, as a user runs them.

- The complete example of docs/experiment-files.md, saved in a temporary folder and run
  end to end: its metrics recomputed here from its CSVs, its report true to the run (the
  file, the overrides, the stimuli, the GUIDs of the FMUs that ran, the controller that
  ran), nothing written outside its output folder, nothing overwritten silently.
- One refusal per kind of mistake, each naming the file, the line and the field, with
  nothing written."""

import csv
import math
import os
import re
import subprocess

import numpy as np
import pytest
from fmpy import read_model_description

from fmu import DIST, ROOT

SMAFMU = ROOT / "target" / "release" / "smafmu"
TS = 0.005


def documented_example():
    text = (ROOT / "docs" / "experiment-files.md").read_text()
    part = text[text.index("## A complete example"):]
    return re.search(r"```toml\n(.*?)```", part, re.S).group(1)


def smafmu_run(cwd, *args, tmpdir=None):
    env = dict(os.environ)
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    return subprocess.run([str(SMAFMU), "run", *map(str, args), "--dist", str(DIST)], cwd=cwd, env=env,
                          capture_output=True, text=True)


def files_under(root):
    return {p.relative_to(root) for p in root.rglob("*") if p.is_file()}


def read_csv(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) for r in rows]) for c in rows[0]}


def report_metrics(report):
    """metric name -> {run: value} from the report's metrics tables."""
    out, header = {}, None
    for line in report.splitlines():
        cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
        if cells[:2] == ["metric", "unit"]:
            header = cells
        elif header and len(cells) == len(header) and not cells[0].startswith("---"):
            out[cells[0]] = {run: cells[i] for i, run in enumerate(header) if i >= 2}
        elif not line.strip():
            header = None
    return out


@pytest.fixture(scope="module")
def user_run(tmp_path_factory):
    home = tmp_path_factory.mktemp("user")
    (home / "my").mkdir()
    (home / "my" / "staircase.toml").write_text(documented_example())
    tmpdir = home / "tmpdir"
    tmpdir.mkdir()
    before = files_under(home)
    r = smafmu_run(home, "my/staircase.toml", tmpdir=tmpdir)
    assert r.returncode == 0, r.stderr
    return home, home / "results" / "my", before, r, tmpdir


def test_the_run_writes_only_into_its_output_folder(user_run):
    home, out, before, r, tmpdir = user_run
    assert out.is_dir(), r.stdout
    new = files_under(home) - before
    assert new and all(p.parts[:2] == ("results", "my") for p in new), sorted(map(str, new))
    assert not any(tmpdir.iterdir()), "the run left files in the temporary directory"
    names = {p.name for p in out.iterdir()}
    assert {"REPORT.md", "staircase_ANFTSMC.csv", "staircase_ESMC.csv", "staircase.png", ".smafmu-results"} == names


def test_nothing_is_overwritten_silently(user_run, tmp_path):
    home, out, _, _, _ = user_run
    report = (out / "REPORT.md").read_bytes()
    again = smafmu_run(home, "my/staircase.toml")
    assert again.returncode != 0 and "--overwrite" in again.stderr, again.stderr
    assert (out / "REPORT.md").read_bytes() == report
    # a folder the runner did not write is never cleared, even with --overwrite
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("keep me")
    refused = smafmu_run(home, "my/staircase.toml", "--out", foreign, "--overwrite")
    assert refused.returncode != 0 and "does not hold results of smafmu run" in refused.stderr
    assert (foreign / "thesis.tex").read_text() == "keep me"


def test_the_metrics_are_those_of_the_runs(user_run):
    _, out, _, _, _ = user_run
    table = report_metrics((out / "REPORT.md").read_text())
    for run, kind in [("ANFTSMC", 0), ("ESMC", 1)]:
        c = read_csv(out / f"staircase_{run}.csv")
        assert np.all(c["controller.kind"] == kind), run  # the label follows what ran
        t, y, r, u = c["time"], np.degrees(c["plant.theta"]), np.degrees(c["controller.theta_ref"]), c["controller.current"]
        k36 = int(round(36 / TS))
        expect = {
            "peak |e| under the load": np.max(np.abs(y[k36:] - r[k36:])),
            "control total variation": np.sum(np.abs(np.diff(u))),
            "hottest wire": np.max(c["plant.T_wire"]) - 273.15,
            "martensite fraction before the load": c["plant.R_m"][k36],
        }
        # the step metric over its five windows, as docs/experiment-files.md defines it
        over, sse = [], []
        for a, b in [(0, 8), (8, 16), (16, 24), (24, 32), (32, 36)]:
            ka, kb = int(round(a / TS)), int(round(b / TS))
            r_new = r[ka]
            r_old = y[0] if ka == 0 else r[ka - 1]
            w = y[ka:kb]
            over.append(max(0.0, np.max(w - r_new)) if r_new >= r_old else max(0.0, np.max(r_new - w)))
            sse.append(np.mean(np.abs(y[kb - int(round(2 / TS)):kb] - r_new)))
        expect["staircase: mean overshoot"] = np.mean(over)
        expect["staircase: mean steady-state error"] = np.mean(sse)
        for name, want in expect.items():
            got = float(table[name][run])
            assert math.isclose(got, want, abs_tol=6e-5, rel_tol=1e-6), (run, name, got, want)
        # the load pulse really ran, in grams converted to kg, and the warmer room
        assert np.max(c["plant.load_mass"]) == pytest.approx(0.1) and c["plant.load_mass"][k36 - 1] == 0
        assert c["plant.T_wire"][0] == pytest.approx(28 + 273.15)


def test_the_report_says_what_ran(user_run):
    _, out, _, _, _ = user_run
    report = (out / "REPORT.md").read_text()
    assert "my/staircase.toml" in report and "packaging/experiments" not in report
    for setting in ["start plant.h: `120`", "start plant.Ta: `28 degC`", "start controller.omega_r: `2`",
                    "stimulus controller.theta_ref: `steps 5, 10, 15, 20, 25 deg, 8 s each`",
                    "stimulus plant.load_mass: `pulses: 100 g from 36 s to 38 s (0 elsewhere)`"]:
        assert setting in report, setting
    for fmu in ["SmaFingerPlant", "AnftsmcController"]:
        guid = read_model_description(str(DIST / f"{fmu}.fmu")).guid
        assert guid in report, fmu
    assert "| metric | unit | ANFTSMC | ESMC | lower |" in report
    for link in re.findall(r"\]\(([^)]+)\)", report):
        assert (out / link).is_file(), link


REFUSALS = [
    # (what a user got wrong, the text replaced, its replacement, the field named, the message)
    ("unknown key", 'band = "0.5 deg"', 'bnd = "0.5 deg"', None, "unknown field `bnd`"),
    ("wrong type", 'duration = "40 s"', "duration = true", None, "did not match any variant"),
    ("non-integer Integer", '"plant.h" = 120.0', '"plant.n_sub" = 2.5', 'start."plant.n_sub"', "2.5 is not an integer"),
    ("contradiction", '"plant.h" = 120.0', '"controller.kind" = 1', 'start."controller.kind"', "contradicts `controllers`"),
    ("contradiction by pattern", '"plant.h" = 120.0', '"control*kind" = 1', 'start."control*kind"',
     "matches controller.kind, which contradicts `controllers`"),
    ("event off the sample grid", 'every = "8 s"', 'every = "8.0025 s"', 'stimulus "controller.theta_ref"',
     "not a whole number of 5 ms steps"),
    ("unknown metric kind", 'kind = "peak_error"', 'kind = "peak"', 'metric "peak |e| under the load"', 'kind "peak": use'),
    ("missing reference", 'kind = "control_tv"', 'kind = "step"', 'metric "control total variation"', "needs a reference"),
    ("window past the end", 'window = ["36 s", "end"]', 'window = ["36 s", "50 s"]', 'metric "peak |e| under the load"',
     "from < to <= duration"),
    ("missing field", 'duration = "40 s"\n', "", "duration", "missing"),
    ("two shapes", "steps = { levels", "constant = 3\nsteps = { levels", 'stimulus "controller.theta_ref"', "only one of"),
    ("unit that does not convert", 'unit = "g"', 'unit = "deg"', 'stimulus "plant.load_mass"', 'unit "deg" does not convert'),
    ("no such variable", 'signal = "plant.R_m"', 'signal = "plant.R_mm"', 'metric "martensite fraction before the load"',
     'SmaFingerPlant has no variable "R_mm"'),
    ("no such component", '"plant.h" = 120.0', '"plnt.h" = 120.0', 'start."plnt.h"', 'no component "plnt"'),
    ("value on an output", '"plant.h" = 120.0', '"plant.theta" = 0.1', 'start."plant.theta"', "is an output"),
    ("stimulus on a connected input", 'target = "plant.load_mass"', 'target = "plant.current"', 'stimulus "plant.current"',
     "connected to controller.current"),
    ("unknown controller", 'controllers = ["ANFTSMC", "ESMC"]', 'controllers = ["ANFTSMC", "PID"]', "controllers",
     '"PID": use ANFTSMC or ESMC'),
    ("start value on a connected input", '"plant.h" = 120.0', '"plant.current" = 0.1', 'start."plant.current"',
     "fed by the connection controller.current -> plant.current"),
    ("misspelt claim metric", 'metric = "peak |e| under the load"', 'metric = "peak |e| under load"',
     'claim "ANFTSMC holds the angle better under load"', '"peak |e| under load" names no metric row'),
    ("misspelt exact claim metric", 'metric = "peak |e| under the load"', 'metric = "peak |e| under the |"',
     'claim "ANFTSMC holds the angle better under load"', '"peak |e| under the" names no metric row'),
    ("claim with one run", 'controllers = ["ANFTSMC", "ESMC"]', 'controllers = ["ANFTSMC"]', "claim",
     "a claim compares the first two runs, and this file has 1 run"),
]


@pytest.mark.parametrize("what,old,new,field,message", REFUSALS, ids=[r[0] for r in REFUSALS])
def test_a_mistake_is_refused_with_its_line_and_field(tmp_path, what, old, new, field, message):
    text = documented_example()
    assert old in text, old
    bad = text.replace(old, new, 1)
    (tmp_path / "my.toml").write_text(bad)
    r = smafmu_run(tmp_path, "my.toml", "--out", "out")
    assert r.returncode != 0, (what, r.stdout)
    err = r.stderr
    assert "my.toml" in err and message in err, (what, err)
    if field is not None:
        m = re.search(r"line (\d+), field (.+?): ", err)
        assert m and m.group(2) == field, (what, err)
        line = bad.splitlines()[int(m.group(1)) - 1]
        needle = field.split('"')[1] if '"' in field and not field.startswith(("metric", "stimulus", "claim")) else None
        assert needle is None or needle in line, (what, line)
    else:
        assert re.search(r"line \d+", err), (what, err)
    assert not (tmp_path / "out").exists(), what


WILDCARD = """
id = "wild"
title = "start values by pattern"
system = "SmaHand.ssp"
duration = "0.5 s"
record = ["plant_*.T_wire"]

[start]
"plant_*.Ta" = "25 degC"
"""


def test_a_start_pattern_sets_every_variable_it_matches(tmp_path):
    (tmp_path / "wild.toml").write_text(WILDCARD)
    r = smafmu_run(tmp_path, "wild.toml", "--out", "out", "--no-plots")
    assert r.returncode == 0, r.stderr
    (csv_file,) = (tmp_path / "out").glob("*.csv")
    c = read_csv(csv_file)
    temps = [k for k in c if k.endswith(".T_wire")]
    assert len(temps) == 5, temps
    for k in temps:
        assert c[k][0] == pytest.approx(25 + 273.15, abs=1e-12), k
    assert "start plant_*.Ta: `25 degC`" in (tmp_path / "out" / "REPORT.md").read_text()


@pytest.mark.parametrize("key,message", [
    ('"plant_*.theta" = 0.1', r'"plant_[a-z]+\.theta" is an output'),
    ('"plnt_*.h" = 120.0', r'"plnt_\*\.h" matches no variable of the system'),
    ('"plant_*.n_sub" = 2.5', r'2\.5 is not an integer: "plant_[a-z]+\.n_sub" is an Integer'),
])
def test_a_start_pattern_is_checked_for_each_variable_it_matches(tmp_path, key, message):
    (tmp_path / "wild.toml").write_text(WILDCARD.replace('"plant_*.Ta" = "25 degC"', key))
    r = smafmu_run(tmp_path, "wild.toml", "--out", "out")
    assert r.returncode != 0 and re.search(message, r.stderr), r.stderr
    assert re.search(r"line \d+, field start\.", r.stderr), r.stderr
    assert not (tmp_path / "out").exists()


def test_the_identification_table_takes_a_zero_coefficient(tmp_path):
    # a nominal model with a0 = 0: the relative difference is undefined, the absolute one is shown
    text = (ROOT / "packaging" / "experiments" / "finger" / "exp_a.toml").read_text()
    old = "nominal = [-3.136569,"
    assert old in text
    (tmp_path / "exp_a.toml").write_text(text.replace(old, "nominal = [0.0,"))
    r = smafmu_run(tmp_path, "exp_a.toml", "--out", "out", "--no-plots")
    assert r.returncode == 0, r.stderr
    report = (tmp_path / "out" / "REPORT.md").read_text()
    row = next(line for line in report.splitlines() if line.startswith("| a0 |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "0" and cells[3].endswith("(absolute)"), row
    assert float(cells[3].split()[0]) == pytest.approx(float(cells[2]), rel=0.02), row  # printed to 2 digits
    assert "inf" not in row.lower() and "nan" not in row.lower(), row


def test_the_line_of_a_window_or_claim_mistake_is_its_own(tmp_path):
    # the line named is the one to edit, not the metric's or the claim's first line
    text = documented_example()
    for old, new, on_line in [('window = ["36 s", "end"]', 'window = ["36 s", "50 s"]', "window = "),
                              ('metric = "peak |e| under the load"', 'metric = "peak |e| under load"',
                               'metric = "peak |e| under load"')]:
        bad = text.replace(old, new, 1)
        (tmp_path / "my.toml").write_text(bad)
        r = smafmu_run(tmp_path, "my.toml", "--out", "out")
        m = re.search(r"line (\d+), field", r.stderr)
        assert r.returncode != 0 and m, r.stderr
        assert on_line in bad.splitlines()[int(m.group(1)) - 1], (r.stderr, on_line)


RAMP = """
id = "ramp"
title = "a ramp of the set point"
system = "SmaFingerLoop.ssp"
duration = "3 s"

[[stimulus]]
target = "controller.theta_ref"
unit = "deg"
ramp = { from = "0.5 s", to = "2 s", initial = 5, final = 20 }
"""


def test_a_ramp_stimulus(tmp_path):
    (tmp_path / "ramp.toml").write_text(RAMP)
    r = smafmu_run(tmp_path, "ramp.toml", "--out", "out", "--no-plots")
    assert r.returncode == 0, r.stderr
    (csv_file,) = (tmp_path / "out").glob("*.csv")
    c = read_csv(csv_file)
    k = np.arange(len(c["time"]))
    want = np.radians(np.clip(5 + 15 * (k - 100) / 300, 5, 20))
    assert len(k) == 601 and np.max(np.abs(c["controller.theta_ref"] - want)) < 1e-15
    assert c["controller.theta_ref"][100] == math.radians(5) and c["controller.theta_ref"][400] == math.radians(20)
    report = (tmp_path / "out" / "REPORT.md").read_text()
    assert "stimulus controller.theta_ref: `ramp from 5 deg at 0.5 s to 20 deg at 2 s (held before and after)`" \
        in report, report
    # its times are events: on the sample grid, and in order
    for bad, message in [('to = "2 s"', "not a whole number of 5 ms steps"), ('from = "0.5 s", to = "2 s"', "from < to")]:
        replaced = RAMP.replace(bad, {'to = "2 s"': 'to = "2.0025 s"'}.get(bad, 'from = "2 s", to = "0.5 s"'))
        (tmp_path / "bad.toml").write_text(replaced)
        r = smafmu_run(tmp_path, "bad.toml", "--out", "bad")
        assert r.returncode != 0 and message in r.stderr and 'field stimulus "controller.theta_ref"' in r.stderr, r.stderr


def test_a_users_claims_are_claims_and_the_papers_are_the_papers(user_run, tmp_path):
    _, out, _, r, _ = user_run
    report = (out / "REPORT.md").read_text()
    assert "| claim | metric | in this simulation |" in report and "the paper reports" not in report
    shipped = ROOT / "packaging" / "experiments" / "finger" / "exp_b.toml"
    r2 = smafmu_run(tmp_path, shipped, "--out", "out", "--no-plots")
    assert r2.returncode == 0, r2.stderr
    assert "| the paper reports | metric | in this simulation |" in (tmp_path / "out" / "REPORT.md").read_text()
    # one file, two runs: counted in words that fit
    assert "running 1 experiment file of my" in r.stdout and "2 runs in" in r.stdout, r.stdout
    assert "running 1 experiment file of finger" in r2.stdout, r2.stdout


def test_outside_the_checkout_the_refusal_suggests_dist(tmp_path):
    # the default --dist is dist/ of the working directory, which a user's folder lacks
    (tmp_path / "my.toml").write_text(documented_example())
    r = subprocess.run([str(SMAFMU), "run", "my.toml", "--out", "out"], cwd=tmp_path, capture_output=True, text=True)
    assert r.returncode != 0 and re.search(r"my\.toml: line \d+, field system: ", r.stderr), r.stderr
    assert '"SmaFingerLoop.ssp" is not in dist' in r.stderr and "pass --dist" in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()
