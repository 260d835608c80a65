"""Throughput of the tuner (run on demand, not a test):

    .venv/bin/python python/bench_tune.py [--spec packaging/tuning/heavy_finger.toml] [--candidates 96]

1. candidates per second in this process (workers = 0, no Dask), and on a LocalCluster of
   1 and of 2 worker processes, warm (each worker has loaded the systems once): the same
   --candidates fresh candidates (drawn in the spec's [0, 1] coordinates from a fixed seed)
   evaluated as one batch, journal lines included; the best of --repeat; with the mean time
   of one candidate's runs on its worker (`*_run_s`: it grows when two workers share the
   machine) and the share of the workers' wall time spent in the runs (`*_busy`: the rest is
   the tuner's and Dask's overhead);
2. the whole tuning of the spec, from nothing (--fresh), on 2 workers: its wall time and
   candidates.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from smafmu import sweep, tune


def batch(prep: tune.Prepared, n: int, seed: int) -> list[tuple[str, dict]]:
    rng = np.random.default_rng(seed)
    c = prep.controllers[0]
    real = [p for p in prep.params if p.type == "Real" and (p.controllers is None or c in p.controllers)]
    return [(c, {p.name: p.from_unit(rng.uniform()) for p in real}) for _ in range(n)]


def rate(prep: tune.Prepared, workers: int, n: int, repeat: int, client=None) -> tuple[float, float, float]:
    """Candidates per second, the mean time of one candidate's runs (on its worker), and
    the share of the workers' wall time spent in the runs, of the fastest repeat."""
    best = (float("inf"), 0.0, 0.0)
    for r in range(repeat):
        with tempfile.TemporaryDirectory() as d:
            j = tune.Journal(Path(d), prep, fresh=True)
            ev = tune.Evaluator(prep, j, j.start_session("bench"), workers, None, client, False, None)
            # warm: every worker has loaded the systems and holds the scattered data
            nw = 1 if client is None else len(client.scheduler_info()["workers"])
            ev(batch(prep, max(prep.spec.chunk, 1) * nw * 2, 10_000 + r))
            items = batch(prep, n, r)
            t0 = time.perf_counter()
            rows = ev(items)
            dt = time.perf_counter() - t0
            if os.environ.get("BENCH_TUNE_DEBUG"):
                print(f"workers {workers}: {dt:.3f} s, the runs themselves {sum(r['wall_s'] for r in rows):.3f} s")
            runs = sum(r["wall_s"] for r in rows)
            if dt < best[0]:
                best = (dt, runs / n, runs / (dt * nw))
            ev.close()
    return n / best[0], best[1], best[2]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spec", default="packaging/tuning/heavy_finger.toml")
    ap.add_argument("--candidates", type=int, default=96)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--chunk", type=int, help="candidates per task (default: the spec's)")
    ap.add_argument("--json", type=Path, help="also write the figures here")
    a = ap.parse_args()
    spec = tune.load(a.spec)
    if a.chunk:
        import dataclasses

        spec = dataclasses.replace(spec, chunk=a.chunk)
    prep = tune.prepare(spec)
    out = {"spec": a.spec, "chunk": spec.chunk, "candidates": a.candidates, "load_average": os.getloadavg()[0]}
    out["serial_per_s"], out["serial_run_s"], _ = rate(prep, 0, a.candidates, a.repeat)
    for w in (1, 2):
        client, cluster = sweep._local_cluster(w)
        try:
            out[f"workers_{w}_per_s"], out[f"workers_{w}_run_s"], out[f"workers_{w}_busy"] = rate(
                prep, w, a.candidates, a.repeat, client=client
            )
        finally:
            client.close()
            cluster.close()
    out["speedup_2_over_1"] = out["workers_2_per_s"] / out["workers_1_per_s"]
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        res = tune.run(spec, out=Path(d), workers=2, fresh=True, progress=False, report=False)
        out["tuning_wall_s"] = time.perf_counter() - t0
        out["tuning_candidates"] = res.computed
    for k, v in out.items():
        print(f"{k}: {v:.3f}" if isinstance(v, float) else f"{k}: {v}")
    if a.json:
        a.json.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
