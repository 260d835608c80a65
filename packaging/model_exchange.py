"""The plant as Model Exchange against its reference solution (the Model Exchange section of
docs/model-reference.md): SmaFingerPlant.fmu integrated by FMPy's CVode on the two drives of the
reference solution, its values at the tabulated times against the reference tables, its located
events, and the CS plant at n_sub = 5, 50, 200 against both.

    python packaging/model_exchange.py [--dist dist] [--out results]

writes <out>/model_exchange/ (case1_me.csv, case2_me.csv, convergence.csv, model_exchange.png) and
the section "## Model Exchange" of <out>/REPORT.md (replaced when it is there, appended when not).
`bash packaging/main.sh` runs it after `smafmu all`, which writes REPORT.md afresh.

The drives, the tables and the runs live here once; tests/test_model_exchange.py imports them.

How FMPy 0.3.32's ME loop sees an input table: inputs are piecewise constant between rows, and a
step given as a repeated row at exactly t_k is re-applied with its left value at the restart after
the input event, so every step here is a repeated row at t_k - EPS: FMPy merges it with the output
point t_k into one input event there (math.isclose, rel 1e-9), and every later evaluation sees the
new value. Every event (input, time, state) gives two result rows at the same time, before and
after its handling.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import re
import sys
import time

import numpy as np
from fmpy import simulate_fmu

ROOT = pathlib.Path(__file__).resolve().parents[1]
TS = 0.005  # the communication step of the CS plant (s)
EPS = 1e-13  # an input step at t_k is a repeated row at t_k - EPS
ZERO_C = 273.15
RTOL = 1e-10  # CVode's relative tolerance for the tables (1e-9 leaves 2e-4 K, 8e-5 deg)
ME_INTERVAL = 1e-3  # output interval of the ME runs (s): FMPy calls fmi2CompletedIntegratorStep there
N_SUBS = (5, 50, 200)

# ------------------------------------------------------------------------------------------------
# the reference tables: t (s) -> (T degC, R, theta deg, omega deg/s, sigma MPa)
REF_CASE1 = {
    0.5: (95.2445318, 0.907838043, 1.8145244, 27.029977, 198.211658),
    1.0: (136.1156473, 0.147700287, 33.2430058, 88.574525, 520.049830),
    2.0: (173.0130790, 8.0e-11, 50.7593002, 0.055676, 131.734750),
    3.0: (73.0404331, 0.004634815, 50.6043569, -1.986024, 122.832797),
    4.0: (40.1392818, 0.936559257, 24.0209290, -31.162978, 0.0),
    6.0: (25.7480104, 0.999999999, 0.0025586, -0.003031, 76.389054),
}
REF_CASE2 = {
    5.0: (39.9456103, 1.000000000, 0.0191034, 0.014725, 76.513838),
    10.0: (123.7372823, -5.2e-11, 50.6760098, 0.164562, 132.327452),
    15.0: (68.0217367, 0.044710094, 49.1864690, -8.793224, 96.227908),
    20.0: (24.7207600, 1.000000000, 0.0010464, -0.001163, 76.392520),
    30.0: (123.7372931, -4.3e-12, 50.6760103, 0.164557, 132.327433),
    40.0: (24.7207600, 1.000000000, 0.0010464, -0.001163, 76.392520),
}
TABLES = {"case1": REF_CASE1, "case2": REF_CASE2}
SLACK_CASE1 = (3.44245, 4.87090)  # the reference's slack switches in case 1: slack, taut again (s)
# the reference's max |dtheta| (deg) of the CS plant over the tabulated times, by n_sub
CS_FIGURES = {"case1": {5: 2.0e-4, 50: 9.5e-8, 200: 3.8e-7}, "case2": {5: 1.4e-3, 50: 6.5e-4, 200: 2.0e-5}}
TABLE_ROUNDING = 5e-8  # theta is tabulated to 1e-7 deg
TITLES = {"case1": "Case 1: 0.25 A for t < 2 s, then 0 A, 6 s",
          "case2": "Case 2: u_k = 0.1 − 0.1·cos(2π·k·Ts/20) A, held over each 5 ms, 40 s"}

PLANT_INPUTS = ("current", "load_mass", "slack", "tau_ext")
PLANT_OUT = ["theta", "omega", "T_wire", "R_m", "sigma", "taut", "over_temperature", "tau_wire", "F_wire"]


def deg(x):
    return np.degrees(x)


# ------------------------------------------------------------------------------------------------
# the drives, as FMPy input tables (structured arrays for `input=`)
def held_table(times, values, stop, name="current", others=PLANT_INPUTS):
    """A piecewise-constant input: values[k] on [times[k], times[k+1]), each change a repeated row at
    times[k] - EPS; the other inputs of `others` at 0."""
    rows = [(times[0], values[0])]
    for k in range(1, len(times)):
        if values[k] != values[k - 1]:
            rows += [(times[k] - EPS, values[k - 1]), (times[k] - EPS, values[k])]
    rows.append((stop, values[-1]))
    cols = [name] + [o for o in others if o != name]
    arr = np.zeros(len(rows), dtype=[("time", np.double)] + [(c, np.double) for c in cols])
    arr["time"] = [r[0] for r in rows]
    arr[name] = [r[1] for r in rows]
    assert np.all(np.diff(arr["time"]) >= 0)
    return arr


def drive_case1():
    """0.25 A for t < 2 s, then 0 (the plant's open-loop check drive), 6 s."""
    return held_table([0.0, 2.0], [0.25, 0.0], stop=6.0), 6.0


def case2_currents(n=8000):
    k = np.arange(n + 1)
    return k * TS, 0.1 - 0.1 * np.cos(2.0 * math.pi * k * TS / 20.0)


def drive_case2():
    """u_k = 0.1 - 0.1 cos(2 pi k Ts / 20) A held over each 5 ms (the actuator's drive), 40 s."""
    t, u = case2_currents()
    return held_table(t, u, stop=40.0), 40.0


DRIVES = {"case1": drive_case1, "case2": drive_case2}


def input_step_times(inp):
    """The times of the steps of an input table (the repeated rows, at t_k - EPS)."""
    t = inp["time"]
    return list(t[1:][np.diff(t) == 0] + EPS)


# ------------------------------------------------------------------------------------------------
# the runs
def me_plant(plant, stop, inp=None, start_values=None, output=PLANT_OUT, output_interval=ME_INTERVAL, rtol=RTOL,
             fmu_instance=None, model_description=None):
    """The plant (or any ME FMU) in FMPy's ME loop with CVode. With `fmu_instance` (an FMU2Model
    instantiated by the caller, who frees it), `plant` is the extracted folder."""
    return simulate_fmu(str(plant), fmi_type="ModelExchange", solver="CVode", relative_tolerance=rtol,
                        output_interval=output_interval, stop_time=stop, input=inp,
                        start_values=start_values or {}, output=output,
                        model_description=model_description, fmu_instance=fmu_instance)


def me_case(plant, case, **kw):
    inp, stop = DRIVES[case]()
    return me_plant(plant, stop, inp, **kw)


def cs_plant(plant, inp, stop, n_sub, output=PLANT_OUT, start_values=None):
    """The CS plant on the same table, 5 ms communication steps of n_sub RK4 substeps."""
    return simulate_fmu(str(plant), fmi_type="CoSimulation", stop_time=stop, output_interval=TS, input=inp,
                        start_values={**(start_values or {}), "n_sub": n_sub}, output=output)


def cs_runs(plant, case, n_subs=N_SUBS, output=PLANT_OUT):
    inp, stop = DRIVES[case]()
    return {n: cs_plant(plant, inp, stop, n, output) for n in n_subs}


# ------------------------------------------------------------------------------------------------
# reading a result
def event_instants(res):
    """Times FMPy recorded as events: two rows at the same time."""
    t = res["time"]
    return t[1:][np.diff(t) == 0]


def changes(res, name):
    """(time, new value, at an event row) of every change of a Boolean column."""
    t, v = res["time"], res[name].astype(int)
    idx = np.flatnonzero(np.diff(v) != 0) + 1
    return [(float(t[i]), bool(v[i]), bool(t[i] == t[i - 1])) for i in idx]


def state_events(res, input_times=()):
    """Event instants that are neither an input step nor a time event of the grid."""
    it = np.asarray(sorted(input_times), dtype=float)
    out = []
    for t in event_instants(res):
        if it.size and np.min(np.abs(it - t)) <= 1e-9 * max(1.0, abs(t)):
            continue
        out.append(float(t))
    return out


def row_at(res, t):
    """The last row at time t (after the event handling where t is an event)."""
    i = np.flatnonzero(np.abs(res["time"] - t) <= 1e-9 * max(1.0, t))
    assert i.size, f"no result row at t = {t}"
    return res[i[-1]]


def table_values(res, t):
    """(T degC, R, theta deg, omega deg/s, sigma MPa) of a result at time t, as the tables give them."""
    r = row_at(res, t)
    return (float(r["T_wire"]) - ZERO_C, float(r["R_m"]), float(deg(r["theta"])), float(deg(r["omega"])),
            float(r["sigma"]) / 1e6)


def table_rows(res, table):
    """[(t, reference tuple, result tuple)] over the tabulated times."""
    return [(t, ref, table_values(res, t)) for t, ref in table.items()]


def max_dtheta(a, b, times):
    return max(abs(float(deg(row_at(a, t)["theta"])) - float(deg(row_at(b, t)["theta"]))) for t in times)


def max_dtheta_table(res, table):
    return max(abs(float(deg(row_at(res, t)["theta"])) - v[2]) for t, v in table.items())


# ------------------------------------------------------------------------------------------------
# the files
def write_csv(path, res):
    names = res.dtype.names
    cols = [res[n].astype(float) for n in names]
    with open(path, "w") as f:
        f.write(",".join(names) + "\n")
        for row in zip(*cols):
            f.write(",".join(repr(float(x)) for x in row) + "\n")


def plot(path, me, cs5, slack_times, zoom_at):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(11, 8.5), constrained_layout=True)
    gs = fig.add_gridspec(3, 2, height_ratios=[1, 1, 1.1])
    ax_th = fig.add_subplot(gs[0, :])
    ax_r = fig.add_subplot(gs[1, :], sharex=ax_th)
    ax_z = fig.add_subplot(gs[2, 0])
    ax_d = fig.add_subplot(gs[2, 1])
    t_me, t_cs = me["time"], cs5["time"]
    for ax, name, f, unit in ((ax_th, "theta", deg, "deg"), (ax_r, "R_m", lambda x: x, "-")):
        ax.plot(t_me, f(me[name]), lw=1.6, color="tab:blue", label="ME, CVode (rtol 1e-10)")
        ax.plot(t_cs, f(cs5[name]), lw=0.9, ls="--", color="tab:orange", label="CS, n_sub = 5 (5 ms steps)")
        for j, ts in enumerate(slack_times):
            ax.axvline(ts, color="0.4", lw=0.7, ls=":", label="slack events (ME, located)" if j == 0 else None)
        ax.set_ylabel(f"{'θ' if name == 'theta' else 'R'} ({unit})")
        ax.grid(alpha=0.3)
    ax_th.set_title("SmaFingerPlant on the case-2 drive (0.1 − 0.1·cos(2πt/20) A, held 5 ms): Model Exchange "
                    "against Co-Simulation")
    ax_th.legend(loc="upper right", fontsize=8)
    ax_r.set_xlabel("t (s)")
    ax_r.set_xlim(0, t_me[-1])

    # CS - ME at the CS samples
    me_grid = np.array([row_at(me, t)["theta"] for t in t_cs])
    dth = deg(cs5["theta"] - me_grid)

    # zoom: the difference near one slack switch, at every CS sample, and theta there
    lo, hi = zoom_at - 0.06, zoom_at + 0.06
    c = (t_cs >= lo) & (t_cs <= hi)
    ax_z.plot(t_cs[c], dth[c], "o-", ms=3.5, lw=1.0, color="tab:red", label="θ(CS, n_sub = 5) − θ(ME)")
    ax_z.axvline(zoom_at, color="0.4", lw=0.8, ls=":", label=f"slack event (ME) {zoom_at:.5f} s")
    ax_z.set_title(f"zoom near the slack switch at {zoom_at:.3f} s: the CS plant does not locate it", fontsize=10)
    ax_z.set_xlabel("t (s)")
    ax_z.set_ylabel("Δθ (deg)")
    ax_z.grid(alpha=0.3)
    ax_z.legend(fontsize=8, loc="center left")
    axt = ax_z.twinx()
    m = (t_me >= lo) & (t_me <= hi)
    axt.plot(t_me[m], deg(me["theta"][m]), lw=1.0, color="tab:blue", alpha=0.5)
    axt.set_ylabel("θ ME (deg, thin blue)", color="tab:blue")

    ax_d.plot(t_cs, dth, lw=0.8, color="tab:red")
    for ts in slack_times:
        ax_d.axvline(ts, color="0.4", lw=0.7, ls=":")
    ax_d.set_title("θ(CS, n_sub = 5) − θ(ME) at the 5 ms samples", fontsize=10)
    ax_d.set_xlabel("t (s)")
    ax_d.set_ylabel("Δθ (deg)")
    ax_d.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ------------------------------------------------------------------------------------------------
# the REPORT section
SECTION = "## Model Exchange"


def replace_section(report: pathlib.Path, text: str):
    """Put `text` (which starts with SECTION) in REPORT.md in place of its earlier version, or
    append it; everything else in the file stays as it is."""
    old = report.read_text() if report.exists() else ""
    pat = re.compile(r"^" + re.escape(SECTION) + r"[ \t]*\n.*?(?=^## |\Z)", re.M | re.S)
    if pat.search(old):
        new = pat.sub(lambda _: text.rstrip("\n") + "\n\n", old, count=1)
    else:
        new = old.rstrip("\n") + ("\n\n" if old else "") + text.rstrip("\n") + "\n"
    report.write_text(new.rstrip("\n") + "\n")


def g(x, digits=7):
    return f"{x:.{digits}f}"


def e(x):
    return f"{x:.1e}"


def case_table(rows):
    s = ["| t (s) | T ref (°C) | T ME (°C) | ΔT (K) | R ref | R ME | ΔR | θ ref (deg) | θ ME (deg) "
         "| Δθ (deg) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for t, ref, got in rows:
        s.append(f"| {t:g} | {g(ref[0])} | {g(got[0])} | {e(got[0] - ref[0])} | {ref[1]:.9g} | {got[1]:.9g} | "
                 f"{e(got[1] - ref[1])} | {g(ref[2])} | {g(got[2])} | {e(got[2] - ref[2])} |")
    return "\n".join(s)


def events_text(case, res, inp):
    ev = state_events(res, input_step_times(inp))
    taut = changes(res, "taut")
    over = changes(res, "over_temperature")
    parts = []
    for t, v, _ in taut:
        parts.append(f"{'taut again' if v else 'slack'} at {t:.6f} s")
    slack = "; ".join(parts) if parts else "none"
    if case == "case1":
        slack += f" (reference, to 10 µs: {SLACK_CASE1[0]:.5f} s and {SLACK_CASE1[1]:.5f} s; differences " + ", ".join(
            f"{(t - w) * 1e6:+.1f} µs" for (t, _, _), w in zip(taut, SLACK_CASE1)) + ")"
    if over:
        lim = "; ".join(f"{'above' if v else 'below again'} at {t:.6f} s" for t, v, _ in over)
    else:
        lim = "not crossed"
    return (f"{len(ev)} state events, every one located by CVode's root finding on the FMU's event indicators. "
            f"Slack switches (σ_trial = 0): {slack}. T_limit (150 °C): {lim}.")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dist", type=pathlib.Path, default=ROOT / "dist", help="folder of SmaFingerPlant.fmu")
    ap.add_argument("--out", type=pathlib.Path, default=ROOT / "results",
                    help="results folder: writes <out>/model_exchange/ and a section of <out>/REPORT.md")
    a = ap.parse_args(argv)
    plant = a.dist / "SmaFingerPlant.fmu"
    out = a.out / "model_exchange"
    out.mkdir(parents=True, exist_ok=True)

    me, cs, wall, inputs = {}, {}, {}, {}
    for case in ("case1", "case2"):
        inputs[case], _ = DRIVES[case]()
        t0 = time.perf_counter()
        me[case] = me_case(plant, case)
        wall[case] = time.perf_counter() - t0
        cs[case] = cs_runs(plant, case)
        write_csv(out / f"{case}_me.csv", me[case])
        print(f"model_exchange: {case}: ME {wall[case]:.1f} s of wall time, {len(me[case])} rows", flush=True)

    conv = []
    for case in ("case1", "case2"):
        table = TABLES[case]
        for n in N_SUBS:
            conv.append((case, n, max_dtheta(cs[case][n], me[case], table), max_dtheta_table(cs[case][n], table),
                         CS_FIGURES[case][n]))
    with open(out / "convergence.csv", "w") as f:
        f.write("case,n_sub,max_dtheta_vs_me_deg,max_dtheta_vs_reference_deg,reference_stated_deg\n")
        for c in conv:
            f.write(f"{c[0]},{c[1]},{c[2]!r},{c[3]!r},{c[4]!r}\n")

    slack2 = [t for t, _, _ in changes(me["case2"], "taut")]
    # the zoom: the slack switch where CS n_sub = 5 is furthest from ME within 50 ms
    t_cs = cs["case2"][5]["time"]
    d = np.abs(deg(cs["case2"][5]["theta"] - np.array([row_at(me["case2"], t)["theta"] for t in t_cs])))
    zoom = max(slack2, key=lambda ts: d[np.abs(t_cs - ts) <= 0.05].max()) if slack2 else 10.0
    plot(out / "model_exchange.png", me["case2"], cs["case2"][5], slack2, zoom)

    s = [SECTION, "",
         f"Written by `packaging/model_exchange.py`: `SmaFingerPlant.fmu` as Model Exchange, integrated by FMPy's "
         f"CVode (BDF, rtol {RTOL:g}, absolute tolerance rtol × each state's nominal, output every "
         f"{ME_INTERVAL * 1e3:g} ms, state events located by CVode's root finding on the FMU's event indicators, "
         f"`fmi2CompletedIntegratorStep` after every step to an output point or an event), on the two drives of the "
         f"reference solution in the Model Exchange section of docs/model-reference.md (an independent "
         f"implementation with event-located adaptive integration). Plant from rest, default parameters; every "
         f"step of the current is an input event. Wall time: {wall['case1']:.1f} s (case 1), {wall['case2']:.1f} s "
         f"(case 2).", ""]
    for case in ("case1", "case2"):
        rows = table_rows(me[case], TABLES[case])
        worst = np.max(np.abs([np.subtract(got, ref) for _, ref, got in rows]), axis=0)
        s += [f"### {TITLES[case]}", "", case_table(rows), "",
              f"Largest differences: {worst[0]:.1e} K in T, {worst[1]:.1e} in R, {worst[2]:.1e} deg in θ "
              f"(within the reference's 1e-4 K, 1e-6, 1e-4 deg: "
              f"{'yes' if worst[0] <= 1e-4 and worst[1] <= 1e-6 and worst[2] <= 1e-4 else 'NO'}). "
              + events_text(case, me[case], inputs[case]), ""]
    s += ["### The CS plant against it", "",
          "Max |Δθ| over the tabulated times of the CS plant (5 ms communication steps, n_sub RK4 substeps each), "
          "against this ME run and against the reference tables (θ tabulated to 1e-7 deg):", "",
          "| case | n_sub | max \\|Δθ\\| vs ME (deg) | max \\|Δθ\\| vs the reference (deg) |",
          "|---|---|---|---|"]
    for case, n, vs_me, vs_ref, _ in conv:
        s.append(f"| {case[-1]} | {n} | {vs_me:.1e} | {vs_ref:.1e} |")
    me_err = {case: max_dtheta_table(me[case], TABLES[case]) for case in me}
    s += ["", "At n_sub = 5 the CS error is the unlocated branch and slack switches inside the 1 ms substeps, "
          "not RK4's order; the located ME events have none. The ME run itself is within "
          f"{me_err['case1']:.1e} deg (case 1) and {me_err['case2']:.1e} deg (case 2) of the reference: where the CS "
          "plant comes closer to the reference than that, the column against ME shows the ME run's own error.", "",
          "![model_exchange](model_exchange/model_exchange.png)", "",
          "Recordings (SI units at the FMI boundary; an event gives two rows at the same time, before and after "
          "it): [`case1_me.csv`](model_exchange/case1_me.csv), [`case2_me.csv`](model_exchange/case2_me.csv), "
          "[`convergence.csv`](model_exchange/convergence.csv)", ""]
    replace_section(a.out / "REPORT.md", "\n".join(s))
    print(f"model_exchange: wrote {out} and the section '{SECTION}' of {a.out / 'REPORT.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
