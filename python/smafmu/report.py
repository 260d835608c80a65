"""A sweep's summary, plots and REPORT.md, from its table (every number from the rows)."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .sweep import Outcome, Plan


def _finite(xs: list[Any]) -> np.ndarray:
    a = np.array([x for x in xs if x is not None], dtype=float)
    return a[np.isfinite(a)]


def stats(xs: list[Any]) -> dict[str, float | int | None]:
    """n (finite values), mean, sd, min, 5th, 50th and 95th percentile, max."""
    a = _finite(xs)
    if a.size == 0:
        return {"n": 0, "mean": None, "sd": None, "min": None, "p5": None, "median": None, "p95": None, "max": None}
    q = np.percentile(a, [5, 50, 95])
    return {
        "n": int(a.size),
        "mean": float(a.mean()),
        "sd": float(a.std(ddof=1)) if a.size > 1 else 0.0,
        "min": float(a.min()),
        "p5": float(q[0]),
        "median": float(q[1]),
        "p95": float(q[2]),
        "max": float(a.max()),
    }


def summary(p: Plan, table: Any) -> dict[str, Any]:
    """Per controller: trials, failures, success rate (if the spec names a success column)
    and each metric's distribution; with `compare`, the fraction of trials in which the
    first controller is better, metric by metric."""
    rows = table.to_pylist()
    spec = p.spec
    out: dict[str, Any] = {"spec": spec.name, "trials": spec.trials, "seed": spec.seed, "controllers": {}}
    by: dict[str, list[dict[str, Any]]] = {c: [] for c in p.controllers}
    for r in rows:
        by.setdefault(r["controller"], []).append(r)
    for c, rs in by.items():
        ok = [r for r in rs if r["status"] == "ok"]
        d: dict[str, Any] = {"trials": len(rs), "ok": len(ok), "failed": len(rs) - len(ok)}
        if spec.success:
            s = sum(1 for r in ok if _true(r.get(spec.success)))
            d["successes"] = s
            d["success_rate"] = s / len(rs) if rs else None
            d["success_rate_of_ok"] = s / len(ok) if ok else None
        d["metrics"] = {m[0]: stats([r[m[0]] for r in ok]) for m in p.metrics}
        out["controllers"][c] = d
    if spec.compare:
        a, b = spec.compare
        ra = {r["trial"]: r for r in by.get(a, [])}
        rb = {r["trial"]: r for r in by.get(b, [])}
        both = sorted(t for t in ra if t in rb and ra[t]["status"] == "ok" and rb[t]["status"] == "ok")
        cmp: dict[str, Any] = {"first": a, "second": b, "paired_trials": len(both), "metrics": {}}
        for col, _, _, better in p.metrics:
            if better == "none":
                continue
            sign = 1.0 if better == "lower" else -1.0
            win = tie = 0
            for t in both:
                x, y = _worst(ra[t][col], sign), _worst(rb[t][col], sign)
                if x == y:
                    tie += 1
                elif sign * x < sign * y:
                    win += 1
            n = len(both)
            cmp["metrics"][col] = {
                "better": better,
                "first_better": win / n if n else None,
                "tie": tie / n if n else None,
                "second_better": (n - win - tie) / n if n else None,
            }
        out["compare"] = cmp
    return out


def grid(p: Plan, table: Any) -> list[dict[str, Any]]:
    """A grid sweep's metrics against its grid: one entry per grid point (the values of
    every `grid` vary, in the spec's order, the first varying fastest as trials walk the
    grid), controller and metric, with the stats over the point's trials that ran (one
    trial per point, or several when the trials repeat the grid or other draws vary)."""
    gv = [v for v in p.spec.vary if v.kind == "grid"]
    if not gv:
        return []
    rows = table.to_pylist()
    by: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((r["controller"],) + tuple(r[v.name] for v in gv), []).append(r)
    out = []
    for point in _points(gv):
        for c in p.controllers:
            rs = by.get((c,) + point, [])
            ok = [r for r in rs if r["status"] == "ok"]
            for col, _, _, _ in p.metrics:
                out.append(
                    {
                        **{v.name: x for v, x in zip(gv, point)},
                        "controller": c,
                        "metric": col,
                        "trials": len(rs),
                        "failed": len(rs) - len(ok),
                        **stats([r[col] for r in ok]),
                    }
                )
    return out


def _points(gv: list[Any]) -> list[tuple[Any, ...]]:
    """Every grid point, in trial order (the first grid vary fastest)."""
    n = 1
    for v in gv:
        n *= len(v.params)
    pts = []
    for g in range(n):
        pt = []
        for v in gv:
            pt.append(v.params[g % len(v.params)])
            g //= len(v.params)
        pts.append(tuple(pt))
    return pts


def _label(v: Any, x: Any) -> str:
    return f"{x} ({v.labels[v.params.index(x)]})" if v.labels else str(x)


def _true(v: Any) -> bool:
    return v is not None and not (isinstance(v, float) and math.isnan(v)) and v != 0


def _worst(v: Any, sign: float) -> float:
    """A missing value (not settled, never held) counts as the worst."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return math.inf * sign
    return float(v)


def _g(x: Any) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def plots(oc: Outcome, summ: dict[str, Any]) -> list[str]:
    """PNGs: success rate per controller, box plots of every metric per controller,
    histograms, and the comparison's fractions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = oc.plan
    rows = oc.table.to_pylist()
    files = []
    ctrls = list(p.controllers)
    colors = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple"]
    if p.spec.success:
        fig, ax = plt.subplots(figsize=(4 + len(ctrls), 3.2))
        rates = [summ["controllers"][c].get("success_rate") or 0.0 for c in ctrls]
        bars = ax.bar(ctrls, [100 * r for r in rates], color=colors[: len(ctrls)])
        for b, r in zip(bars, rates):
            ax.text(b.get_x() + b.get_width() / 2, 100 * r + 1, f"{100 * r:.0f} %", ha="center")
        ax.set_ylim(0, 110)
        ax.set_ylabel("success rate (%)")
        ax.set_title(f"{p.spec.name}: success ({p.spec.success}), {p.spec.trials} trials")
        fig.tight_layout()
        fig.savefig(oc.out / "success.png", dpi=110)
        plt.close(fig)
        files.append("success.png")
    cols = [m[0] for m in p.metrics]
    if cols:
        n = len(cols)
        nc = min(3, n)
        nr = math.ceil(n / nc)
        for kind in ("box", "hist"):
            fig, axes = plt.subplots(nr, nc, figsize=(4.2 * nc, 3.0 * nr), squeeze=False)
            for k, col in enumerate(cols):
                ax = axes[k // nc][k % nc]
                data = [_finite([r[col] for r in rows if r["controller"] == c and r["status"] == "ok"]) for c in ctrls]
                if kind == "box":
                    ax.boxplot([d if d.size else [np.nan] for d in data], tick_labels=ctrls)
                else:
                    allv = np.concatenate([d for d in data if d.size]) if any(d.size for d in data) else np.array([0.0])
                    lo, hi = float(allv.min()), float(allv.max())
                    bins = np.linspace(lo, hi if hi > lo else lo + 1e-9, 16)
                    for i, (c, d) in enumerate(zip(ctrls, data)):
                        if d.size:
                            ax.hist(d, bins=bins, alpha=0.55, label=c, color=colors[i % len(colors)])
                    if any(ctrls):
                        ax.legend(fontsize=7)
                ax.set_title(col, fontsize=9)
            for k in range(n, nr * nc):
                axes[k // nc][k % nc].axis("off")
            fig.suptitle(f"{p.spec.name}: metric distributions per controller ({kind})")
            fig.tight_layout()
            name = f"metrics_{kind}.png"
            fig.savefig(oc.out / name, dpi=100)
            plt.close(fig)
            files.append(name)
    gv = [v for v in p.spec.vary if v.kind == "grid"]
    if cols and gv:
        files += _grid_plots(oc, gv, cols, ctrls, colors, plt)
    if "compare" in summ and summ["compare"]["metrics"]:
        cm = summ["compare"]["metrics"]
        fig, ax = plt.subplots(figsize=(7, 0.45 * len(cm) + 1.5))
        names = list(cm)
        y = np.arange(len(names))
        fb = [100 * (cm[k]["first_better"] or 0) for k in names]
        ti = [100 * (cm[k]["tie"] or 0) for k in names]
        ax.barh(y, fb, color="tab:blue", label=f"{summ['compare']['first']} better")
        ax.barh(y, ti, left=fb, color="lightgray", label="tie")
        ax.barh(y, [100 - a - b for a, b in zip(fb, ti)], left=[a + b for a, b in zip(fb, ti)], color="tab:orange",
                label=f"{summ['compare']['second']} better")
        ax.set_yticks(y, names, fontsize=8)
        ax.set_xlim(0, 100)
        ax.set_xlabel("% of draws")
        ax.legend(fontsize=7, loc="lower right")
        ax.set_title(f"{p.spec.name}: which controller is better, draw by draw")
        fig.tight_layout()
        fig.savefig(oc.out / "compare.png", dpi=100)
        plt.close(fig)
        files.append("compare.png")
    return files


def _grid_plots(oc: Outcome, gv: list[Any], cols: list[str], ctrls: list[str], colors: list[str], plt: Any) -> list[str]:
    """One figure per grid vary: every metric against its values, a line per controller
    (the mean over the other grid values and draws, bars from min to max where a value
    holds several trials)."""
    rows = [r for r in oc.table.to_pylist() if r["status"] == "ok"]
    files = []
    n = len(cols)
    nc = min(3, n)
    nr = math.ceil(n / nc)
    for v in gv:
        numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v.params)
        xs = list(v.params) if numeric else list(range(len(v.params)))
        fig, axes = plt.subplots(nr, nc, figsize=(4.2 * nc, 3.0 * nr), squeeze=False)
        for k, col in enumerate(cols):
            ax = axes[k // nc][k % nc]
            for i, c in enumerate(ctrls):
                s = [stats([r[col] for r in rows if r["controller"] == c and r[v.name] == x]) for x in v.params]
                mean = np.array([np.nan if d["mean"] is None else d["mean"] for d in s])
                lo = np.array([np.nan if d["min"] is None else d["min"] for d in s])
                hi = np.array([np.nan if d["max"] is None else d["max"] for d in s])
                ax.errorbar(xs, mean, yerr=[mean - lo, hi - mean], marker="o", capsize=3, label=c,
                            color=colors[i % len(colors)])
            if not numeric:
                ax.set_xticks(xs, [_label(v, x) for x in v.params], fontsize=7)
            ax.set_xlabel(f"{v.name}" + (f" ({v.unit})" if v.unit else ""), fontsize=8)
            ax.set_title(col, fontsize=9)
            if any(ctrls):  # an experiment of one unnamed run has no label to show
                ax.legend(fontsize=7)
        for k in range(n, nr * nc):
            axes[k // nc][k % nc].axis("off")
        fig.suptitle(f"{oc.plan.spec.name}: metrics against {v.name}")
        fig.tight_layout()
        name = f"grid_{_safe(v.name)}.png"
        fig.savefig(oc.out / name, dpi=100)
        plt.close(fig)
        files.append(name)
    return files


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def _grid_section(p: Plan, g: list[dict[str, Any]]) -> list[str]:
    """REPORT.md's metric-against-parameter tables: per metric, a row per grid point and a
    column per controller (the mean, with min–max where a point holds several trials)."""
    gv = [v for v in p.spec.vary if v.kind == "grid"]
    r = [
        "## Metrics against the grid",
        "",
        "Each metric at each grid point, per controller (over the point's trials that ran: the value, or the "
        "mean and [min, max] where the point holds several; – where none ran). All of it is in `grid.csv`.",
        "",
    ]
    cell = {(tuple(e[v.name] for v in gv), e["controller"], e["metric"]): e for e in g}
    points = _points(gv)
    shown = points[:60]  # a long grid's full table is grid.csv; REPORT.md stays readable
    if len(points) > len(shown):
        r += [f"(The first {len(shown)} of {len(points)} grid points; all of them in `grid.csv` and the plots.)", ""]
    for col, _, _, better in p.metrics:
        r += [f"`{col}` ({'lower' if better == 'lower' else 'higher' if better == 'higher' else 'no direction'} is better):", ""]
        r += ["| " + " | ".join(f"`{v.name}`" for v in gv) + " | " + " | ".join(c or "value" for c in p.controllers) + " |",
              "|" + "---|" * (len(gv) + len(p.controllers))]
        for pt in shown:
            vals = []
            for c in p.controllers:
                e = cell[(pt, c, col)]
                if e["n"] == 0:
                    vals.append("–" + (f" ({e['failed']} failed)" if e["failed"] else ""))
                elif e["n"] == 1:
                    vals.append(_g(e["mean"]))
                else:
                    vals.append(f"{_g(e['mean'])} [{_g(e['min'])}, {_g(e['max'])}]")
            r.append("| " + " | ".join(_label(v, x) for v, x in zip(gv, pt)) + " | " + " | ".join(vals) + " |")
        r.append("")
    return r


def write(oc: Outcome) -> None:
    """summary.json, summary.csv, the plots and REPORT.md into the output folder."""
    p = oc.plan
    spec = p.spec
    summ = summary(p, oc.table)
    (oc.out / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
    lines = ["controller,metric,n,mean,sd,min,p5,median,p95,max"]
    for c, d in summ["controllers"].items():
        for m, s in d["metrics"].items():
            lines.append(",".join([c, m] + ["" if s[k] is None else repr(s[k]) for k in ("n", "mean", "sd", "min", "p5", "median", "p95", "max")]))
    (oc.out / "summary.csv").write_text("\n".join(lines) + "\n")
    g = grid(p, oc.table)
    if g:
        import csv
        import io

        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=list(g[0]), lineterminator="\n")
        w.writeheader()
        w.writerows({k: "" if x is None else x for k, x in e.items()} for e in g)
        (oc.out / "grid.csv").write_text(buf.getvalue())
    files = plots(oc, summ)
    man = json.loads((oc.out / "manifest.json").read_text())  # its sessions
    r = [f"# {spec.title}", ""]
    if spec.description:
        r += [spec.description, ""]
    r += [
        f"Spec `{spec.path.name}` (`{spec.name}`), seed {spec.seed}, {spec.trials} trials × "
        f"{len(p.controllers)} controllers ({', '.join(p.controllers)}), chunks of {spec.chunk} trials. "
        f"Experiment files: {', '.join(f'`{e.name}`' for e in spec.experiments)}. Every trial runs every "
        "controller of every file on the same draws through the Rust master; its metrics are the files' "
        "metrics, computed by `cosim::evaluate`.",
        "",
        "Files: `results.parquet` and `results.csv` (one row per trial and controller: draws, metrics, status, "
        "message), `summary.json` / `summary.csv`, " + ("`grid.csv` (each metric at each grid point), " if g else "")
        + "`manifest.json` and `chunks.jsonl` (the chunks and their log), "
        + ", ".join(f"`{f}`" for f in files)
        + ".",
        "",
        "## Draws",
        "",
        "Each trial's values come from its own generator, PCG64(SeedSequence(seed, spawn_key=(trial,))), "
        "so a row depends only on the spec, the seed and the trial index.",
        "",
        "| column | distribution | set on |",
        "|---|---|---|",
    ]
    for v in spec.vary:
        targets = ", ".join(f"`{t}`" for t in v.targets)
        if v.with_:
            targets += "; derived: " + ", ".join(f"`{t}` = {list(vals)}" for t, vals in v.with_)
        r.append(f"| `{v.name}` | {v.describe()} | {targets} |")
    r += ["", "## Results per controller", ""]
    head = "| controller | trials | failed |"
    sep = "|---|---|---|"
    if spec.success:
        head += f" success (`{spec.success}`) |"
        sep += "---|"
    r += [head, sep]
    for c, d in summ["controllers"].items():
        line = f"| {c} | {d['trials']} | {d['failed']} |"
        if spec.success:
            line += f" {d['successes']} / {d['trials']} = **{100 * (d['success_rate'] or 0):.1f} %** |"
        r.append(line)
    r += ["", "Metric distributions over the trials that ran (n: finite values; a missing value is "
          "“not settled”, “never held”):", ""]
    r += ["| metric | controller | n | mean | sd | min | 5 % | median | 95 % | max |", "|---|---|---|---|---|---|---|---|---|---|"]
    for col, ei, name, _ in p.metrics:
        for c, d in summ["controllers"].items():
            s = d["metrics"][col]
            r.append(
                f"| `{col}` | {c} | {s['n']} | " + " | ".join(_g(s[k]) for k in ("mean", "sd", "min", "p5", "median", "p95", "max")) + " |"
            )
    r += ["", "Columns and the metric rows they hold:", "", "| column | experiment | metric row | better |", "|---|---|---|---|"]
    for col, ei, name, better in p.metrics:
        r.append(f"| `{col}` | {p.exp_ids[ei]} | {name.replace('|', chr(92) + '|')} | {better} |")
    if "compare" in summ:
        cm = summ["compare"]
        a, b = cm["first"], cm["second"]
        r += [
            "",
            f"## {a} against {b}, draw by draw",
            "",
            f"Over the {cm['paired_trials']} draws where both ran: the fraction in which {a} is better "
            "(a missing value counts as the worst).",
            "",
            f"| metric | better is | {a} better | tie | {b} better |",
            "|---|---|---|---|---|",
        ]
        for col, m in cm["metrics"].items():
            r.append(
                f"| `{col}` | {m['better']} | **{100 * (m['first_better'] or 0):.1f} %** | {100 * (m['tie'] or 0):.1f} % | {100 * (m['second_better'] or 0):.1f} % |"
            )
    if g:
        r += [""] + _grid_section(p, g)
    r += ["", "## Plots", ""]
    for f in files:
        r += [f"![{f}]({f})", ""]
    failed = [x for x in oc.table.to_pylist() if x["status"] != "ok"]
    r += ["## Failed trials", ""]
    if not failed:
        r += ["None.", ""]
    else:
        r += [f"{len(failed)} rows; the first {min(len(failed), 20)}:", "", "| trial | controller | message |", "|---|---|---|"]
        for x in failed[:20]:
            r.append(f"| {x['trial']} | {x['controller']} | {x['message'].replace('|', '/')} |")
        r.append("")
    # a trial the table holds: the first failed one (the one worth a look), else the last
    k = failed[0]["trial"] if failed else spec.trials - 1
    try:
        rel = os.path.relpath(spec.path)
    except ValueError:
        rel = str(spec.path)
    r += [
        "## Reproducing one trial",
        "",
        f"Any row can be recomputed alone, in one process, and compared with the stored one (trials 0 to "
        f"{spec.trials - 1}; here trial {k}" + (", the first that failed" if failed else "") + "):",
        "",
        "```sh",
        f"python -m smafmu.sweep {rel} --only-trial {k} --out {oc.out}   # add --signals DIR for its recordings",
        "```",
        "",
        "or `smafmu.sweep.rerun(spec, row)` in Python.",
        "",
        "## This run",
        "",
        "| session | mode | chunks computed | reused | wall (s) | trials/s |",
        "|---|---|---|---|---|---|",
    ]
    for s in man["sessions"]:
        r.append(
            f"| {s['session']} | {s['mode']} | {s.get('chunks_computed', '–')}"
            + (f" of {s['chunks_to_compute']} (interrupted)" if s.get("interrupted") else "")
            + f" | {s['chunks_reused']} | "
            f"{s.get('wall_s', '–')} | {s.get('trials_per_s') or '–'} |"
        )
    r.append("")
    (oc.out / "REPORT.md").write_text("\n".join(r))
