"""Throughput of the sweep engine (run on demand, not a test):

    .venv/bin/python python/bench_sweep.py [--trials 200] [--chunk 10] [--spec packaging/sweeps/exp_f.toml]

1. the single-process master: the same trials run one after another in this process
   (smafmu.Experiment reused, no Dask, no files): its per-trial cost c;
2. the sweep on a LocalCluster of 1 worker and of 2 workers (processes, one thread each),
   warm (each worker has loaded its systems once), timed from the first task submitted to
   the last chunk written, chunk files and manifest included;
3. the client's cost per chunk written (its file and its line in chunks.jsonl);
and projects a 64-worker cluster from c, the per-chunk overhead and the client's cost.
Each figure is the best of --repeat runs (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import tempfile
import time
from pathlib import Path

from smafmu import sweep


def best_of(n, f):
    return min(f() for _ in range(n))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--spec", default="packaging/sweeps/exp_f.toml")
    ap.add_argument("--trials", type=int, default=200)
    ap.add_argument("--chunk", type=int, default=10)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", type=Path, help="also write the figures here")
    ap.add_argument("--quiet-load", type=float, default=None,
                    help="first wait (up to 10 min) until the 1-minute load average is below this")
    a = ap.parse_args()
    if a.quiet_load is not None:
        t_end = time.time() + 600
        while os.getloadavg()[0] > a.quiet_load and time.time() < t_end:
            time.sleep(5)
        print(f"load average {os.getloadavg()[0]:.2f}")
    spec = sweep.load(a.spec).with_trials(a.trials)
    import dataclasses

    spec = dataclasses.replace(spec, chunk=a.chunk)
    p, bundle = sweep.plan(spec)
    exps = sweep._experiments(bundle)
    n = a.trials
    runs_per_trial = len(p.controllers) * len(exps)

    cpu_serial = []

    def serial():
        t0, c0 = time.perf_counter(), time.process_time()
        for t in range(n):
            sweep.trial_rows(p, exps, t)
        cpu_serial.append(time.process_time() - c0)
        return time.perf_counter() - t0

    t_serial = best_of(a.repeat, serial)
    c = t_serial / n
    c_cpu = min(cpu_serial) / n
    print(f"single-process master: {n} trials ({runs_per_trial} runs each) in {t_serial:.3f} s: "
          f"{n / t_serial:.2f} trials/s, c = {1e3 * c:.2f} ms per trial (CPU {1e3 * c_cpu:.2f} ms)")

    # the client's cost per chunk: write n/chunk chunks of real rows
    res = sweep.run_chunk(p, bundle, 0, a.chunk)
    with tempfile.TemporaryDirectory() as d:
        man = sweep.Manifest(Path(d), p, fresh=True)
        t0 = time.perf_counter()
        k = max(1, n // a.chunk)
        for i in range(k):
            man.write_chunk({**res, "a": i * a.chunk, "b": (i + 1) * a.chunk}, 1)
        w = (time.perf_counter() - t0) / k
    print(f"client: {1e3 * w:.2f} ms per chunk written (its file and its log line, {k} chunks)")

    figures = {"trials": n, "chunk": a.chunk, "serial_s": t_serial, "c_s": c, "c_cpu_s": c_cpu, "client_write_s": w}
    for workers in (1, 2):
        client, cluster = sweep._local_cluster(workers)  # as python -m smafmu.sweep makes it
        try:
            with tempfile.TemporaryDirectory() as d:
                # warm-up: every worker loads the systems (its per-process cache)
                sweep.run(spec, out=Path(d) / "warm", client=client, trials=2 * workers * a.chunk,
                          progress=False, report=False)
                walls, wcpu, ccpu = [], [], []
                for r in range(a.repeat):
                    out = Path(d) / f"r{r}"
                    w0 = sum(client.run(time.process_time).values())
                    c0 = time.process_time()
                    sweep.run(spec, out=out, client=client, progress=False, report=False)
                    ccpu.append(time.process_time() - c0)
                    wcpu.append(sum(client.run(time.process_time).values()) - w0)
                    walls.append(json.loads((out / "manifest.json").read_text())["sessions"][-1]["wall_s"])
                wall = min(walls)
        finally:
            client.close()
            cluster.close()
        rate = n / wall
        figures[f"w{workers}_s"] = wall
        figures[f"w{workers}_worker_cpu_per_trial_s"] = min(wcpu) / n
        figures[f"w{workers}_client_cpu_per_trial_s"] = min(ccpu) / n
        print(f"  CPU per trial: workers {1e3 * min(wcpu) / n:.2f} ms (serial {1e3 * c_cpu:.2f} ms), "
              f"client and scheduler {1e3 * min(ccpu) / n:.2f} ms")
        print(f"{workers} worker(s): {n} trials in {wall:.3f} s (best of {a.repeat}, "
              f"runs {', '.join(f'{x:.2f}' for x in walls)}): {rate:.2f} trials/s, "
              f"{rate / workers:.2f} per worker = {100 * rate / workers * c:.1f} % of the single-process master")
    s = figures["w1_s"] / figures["w2_s"]
    print(f"2 workers / 1 worker: {s:.2f}x (wall; the load average was {os.getloadavg()[0]:.2f})")
    # what the wall times show only on an otherwise idle machine: the CPU the sweep spends
    wc, cc = figures["w2_worker_cpu_per_trial_s"], figures["w2_client_cpu_per_trial_s"]
    figures["cpu_efficiency_per_worker"] = c_cpu / wc
    figures["cpu_speedup_2_on_2_cores"] = 2 * c_cpu / (wc + cc)
    print(f"from CPU time: a worker spends {100 * wc / c_cpu:.1f} % of the single-process master's CPU per trial; "
          f"2 workers and the client on 2 idle cores: {2 * c_cpu / (wc + cc):.2f}x the single-process master")
    chunks = math.ceil(n / a.chunk)
    # per-chunk overhead of a worker beyond its trials (scheduling, transfer, the client)
    o = max(0.0, figures["w1_s"] / chunks - a.chunk * c)
    figures["overhead_per_chunk_s"] = o
    print(f"overhead per chunk (1 worker): {1e3 * o:.1f} ms, {100 * o / (a.chunk * c):.1f} % of a chunk's trials")
    for P in (64,):
        per_worker = 1 / (c + o / a.chunk)
        worker_bound = P * per_worker
        client_bound = a.chunk / w
        rate = min(worker_bound, client_bound)
        figures[f"projected_{P}"] = rate
        print(f"projection, {P} workers: min({P} x {per_worker:.2f} trials/s per worker = {worker_bound:.0f}, "
              f"client {client_bound:.0f} trials/s at {1e3 * w:.2f} ms per chunk of {a.chunk}) "
              f"= {rate:.0f} trials/s; Exp. f at N = 10000 in {10000 / rate:.0f} s")
    if a.json:
        a.json.write_text(json.dumps(figures, indent=1) + "\n")


if __name__ == "__main__":
    main()
