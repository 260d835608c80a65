"""Parameter studies on Dask: ``python -m smafmu.sweep SPEC.toml``.

A spec file (see :mod:`smafmu.spec` and docs/parameter-studies.md) names experiment files,
the variables to vary, the metrics, the trial count and the seed. Each trial draws its
values from its own generator keyed by (seed, trial) and runs every controller of every
experiment file on them through the Rust master; its rows hold its draws, its metrics
(computed in Rust by the experiment files' definitions) and its status.

Trials run in chunks of consecutive trials, one Dask task each, on a LocalCluster (one
worker process per core, one thread each) or on an existing scheduler (``--scheduler``).
Each worker loads every system once and resets it between runs. Each finished chunk is
written to ``chunks/`` and recorded in ``chunks.jsonl`` (with ``manifest.json``) as it
finishes, so an
interrupted sweep resumes from the chunks already written; a killed worker costs a retry
of its task; a trial whose draw an FMU refuses is a row with status "failed" and the
FMU's message. A resume reuses chunks only if the spec, its files, the native library and
numpy's version are those that wrote them; one run at a time writes to a folder (a lock).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import functools
import hashlib
import json
import math
import os
import re
import shutil
import signal
import socket
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from . import _native
from .spec import FORMAT, MetricCol, Spec, SpecError, load

__all__ = [
    "Plan",
    "SweepError",
    "SweepWarning",
    "Outcome",
    "load",
    "plan",
    "run",
    "rerun",
    "read_table",
    "read_manifest",
    "main",
]


class SweepError(RuntimeError):
    """A sweep that could not run or did not finish (the chunks written are kept)."""


class SweepWarning(UserWarning):
    """Something a sweep repaired on its own (a torn record of chunks.jsonl dropped)."""


@functools.lru_cache(maxsize=None)
def _file_sha256(path: str) -> str:
    # once per process and path: the library loaded stays loaded even if the file is
    # rebuilt in place, so the first hash is the one of the code that runs
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _environment() -> dict[str, str]:
    """What besides the spec and its files makes a row: the master's code (the metrics are
    computed in Rust) and numpy, whose Generator/PCG64/SeedSequence make the draws."""
    return {
        "native": _file_sha256(os.path.abspath(_native.__file__)),
        "native_version": str(getattr(_native, "__version__", "")),
        "numpy": str(np.__version__),
    }


def _key_of(parts: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def _what_changed(d: dict[str, Any], parts: dict[str, str]) -> str:
    """Why the chunks of manifest `d` are not those this run would compute, component by
    component, as "a, b and c" to follow "holds chunks of"."""
    if d.get("format") != FORMAT:
        return f"another format ({d.get('format')}; this smafmu.sweep writes {FORMAT})"
    was = d.get("key_parts")
    if not isinstance(was, dict):
        # a manifest of before the key covered the environment: only its spec part can be told
        why = ["an unknown native library and numpy (the manifest predates their record in the key)"]
        if d.get("key") != parts["spec"]:
            why.insert(0, "another spec, seed or set of files")
        return " and ".join(why)
    why = []
    if was.get("spec") != parts["spec"]:
        why.append("another spec, seed or set of files")
    if was.get("native") != parts["native"]:
        why.append(
            "another build of the native library (the native library changed since these chunks were "
            f"written: smafmu {was.get('native_version')} sha256 {str(was.get('native'))[:12]} then, "
            f"{parts['native_version']} sha256 {parts['native'][:12]} now)"
        )
    if was.get("numpy") != parts["numpy"]:
        why.append(f"another numpy (numpy {was.get('numpy')} -> {parts['numpy']}: numpy makes the draws)")
    return " and ".join(why) or "another key"


# ---------------------------------------------------------------------------------------
# The files a trial needs, shipped with the tasks


def _bundle(spec: Spec, dist: Path) -> dict[str, Any]:
    """The experiment files and the system files they run, as bytes: what every worker
    needs, sent with the tasks, so a worker on another machine needs no shared folder."""
    exps: list[dict[str, Any]] = []
    systems: dict[str, bytes] = {}
    for p in spec.experiments:
        e = _native.Experiment(p, dist=dist)
        sys_path = Path(e.system)
        # the system travels to the workers as one file's bytes: an .ssd or a folder
        # would arrive without the FMUs it names
        if sys_path.suffix.lower() not in (".ssp", ".fmu") or not sys_path.is_file():
            raise SpecError(
                f"{p}: system {sys_path}: a sweep runs an .ssp archive or a single .fmu "
                "(an .ssd file or a folder cannot be shipped to the workers); pack it as an .ssp"
            )
        data = sys_path.read_bytes()
        # a target no run can set fails every trial alike: refuse it before anything runs
        _check_targets(spec, e.id, sys_path, _variables(sys_path.name, data))
        digest = hashlib.sha256(data).hexdigest()[:16]
        # the file keeps its name (a single .fmu names its component after it); the
        # digest is its folder
        sname = f"{digest}/{sys_path.name}"
        systems[sname] = data
        exps.append({"name": p.name, "text": p.read_bytes(), "system": sname})
    files: dict[str, bytes] = {f"experiment {i} {x['name']}": x["text"] for i, x in enumerate(exps)}
    files.update({f"system {k}": v for k, v in systems.items()})
    parts = {"spec": spec.key(files), **_environment()}
    return {"key": _key_of(parts), "key_parts": parts, "experiments": exps, "systems": systems}


def _model_info(fmu: bytes) -> dict[str, dict[str, str]]:
    """An FMU's variables from its modelDescription.xml: name -> {type, causality, unit}."""
    import io
    import xml.etree.ElementTree as ET
    import zipfile

    with zipfile.ZipFile(io.BytesIO(fmu)) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    out = {}
    for v in root.iter("ScalarVariable"):
        t = next(iter(v), None)
        out[v.attrib["name"]] = {
            "type": t.tag if t is not None else "Real",
            # FMI 2: causality defaults to "local"
            "causality": v.attrib.get("causality", "local"),
            "unit": (t.attrib.get("unit", "") if t is not None else ""),
        }
    return out


def _components(name: str, data: bytes) -> dict[str, dict[str, dict[str, str]]]:
    """component -> its variables' info (as _model_info) of a system file's bytes: an
    .ssp's components (SystemStructure.ssd and the FMUs it names), or a single .fmu's one
    component, named after the file as the master names it."""
    import io
    import xml.etree.ElementTree as ET
    import zipfile

    if name.lower().endswith(".fmu"):
        return {Path(name).stem: _model_info(data)}
    out: dict[str, dict[str, dict[str, str]]] = {}
    models: dict[str, dict[str, dict[str, str]]] = {}
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        for el in root.iter():
            if not el.tag.endswith("}Component") or "name" not in el.attrib:
                continue
            src = el.attrib.get("source", "")
            if src not in models:
                models[src] = _model_info(z.read(src))
            out[el.attrib["name"]] = models[src]
    return out


def _variables(name: str, data: bytes) -> dict[str, dict[str, str]]:
    """component -> its variables (name -> causality) of a system file's bytes."""
    return {c: {v: i["causality"] for v, i in vs.items()} for c, vs in _components(name, data).items()}


def _glob(pattern: str, text: str) -> bool:
    # the master's patterns: `*` matches any run of characters, nothing else is special
    return re.fullmatch(".*".join(re.escape(p) for p in pattern.split("*")), text, re.S) is not None


def _check_targets(spec: Spec, exp_id: str, sys_path: Path, comps: dict[str, dict[str, str]]) -> None:
    """Refuse a vary target (or a derived `with` target) that matches no variable of an
    experiment's system, or matches one that cannot be given a value, naming the vary,
    the target and close names."""
    import difflib

    every = [f"{c}.{v}" for c, vs in comps.items() for v in vs]
    for v in spec.vary:
        for field_, t in [("target", t) for t in v.targets] + [("with", t) for t, _ in v.with_]:
            where = f'{spec.path}: vary "{v.name}": {field_} "{t}" ({exp_id}, system {sys_path.name})'
            matched = [n for n in every if _glob(t, n)]
            if not matched:
                cpat, _, vpat = t.partition(".")
                cs = [c for c in comps if _glob(cpat, c)]
                if not cs:
                    close = difflib.get_close_matches(cpat, list(comps), n=3)
                    raise SpecError(
                        f'{where}: the system has no component "{cpat}"'
                        + (f" (did you mean {', '.join(repr(x) for x in close)}?)" if close else "")
                        + f" (components: {', '.join(comps)})"
                    )
                names = sorted({n for c in cs for n in comps[c]})
                close = difflib.get_close_matches(vpat, names, n=3)
                who = f'component "{cs[0]}" has' if len(cs) == 1 else f'the components "{cpat}" matches ({", ".join(cs)}) have'
                raise SpecError(
                    f'{where}: {who} no variable "{vpat}"'
                    + (f" (did you mean {', '.join(repr(f'{cpat}.{x}') for x in close)}?)" if close else "")
                )
            fixed = [n for n in matched if comps[n.split(".", 1)[0]][n.split(".", 1)[1]] not in ("parameter", "input")]
            # the master sets every variable a pattern matches: one it cannot set fails the run
            if fixed:
                n = fixed[0]
                kind = comps[n.split(".", 1)[0]][n.split(".", 1)[1]]
                raise SpecError(
                    f"{where}: {n} is {'an' if kind[0] in 'aeiou' else 'a'} {kind} and cannot be given a value "
                    "(only parameters and inputs)"
                    + (f"; the pattern matches {len(matched)} variables" if len(matched) > 1 else "")
                )


def _materialize(bundle: dict[str, Any]) -> Path:
    """Write a bundle's files below the temporary folder (once per machine and bundle)."""
    root = Path(tempfile.gettempdir()) / f"smafmu-sweep-{bundle['key'][:16]}"
    for name, data in bundle["systems"].items():
        _write_once(root / "systems" / name, data)
    for i, e in enumerate(bundle["experiments"]):
        _write_once(root / f"exp{i}" / e["name"], e["text"])
    return root


def _write_once(path: Path, data: bytes) -> None:
    if path.is_file() and path.read_bytes() == data:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


#: Per process: the loaded experiments of the bundles seen (a worker loads each once).
_LOADED: dict[str, list[_native.Experiment]] = {}


def _experiments(bundle: dict[str, Any]) -> list[_native.Experiment]:
    key = bundle["key"]
    if key not in _LOADED:
        root = _materialize(bundle)
        _LOADED.clear()  # one study at a time per process: free the previous one's FMUs
        _LOADED[key] = [
            _native.Experiment(
                root / f"exp{i}" / e["name"],
                dist=root / "systems",
                system=root / "systems" / e["system"],
            )
            for i, e in enumerate(bundle["experiments"])
        ]
    return _LOADED[key]


# ---------------------------------------------------------------------------------------
# What a trial computes


@dataclass(frozen=True)
class Plan:
    """A spec resolved against its experiment files: the controllers, and for every
    metric column the experiment and row it is read from. Sent to every task."""

    spec: Spec
    key: str
    controllers: tuple[str, ...]
    exp_ids: tuple[str, ...]
    #: (column, experiment index, row name, better)
    metrics: tuple[tuple[str, int, str, str], ...]
    #: column -> "int64", "float64", "bool" or "string"
    draw_types: tuple[tuple[str, str], ...]
    #: what `key` hashes, kept apart so that a mismatch can name what changed
    key_parts: dict[str, str] = field(default_factory=dict)

    @property
    def columns(self) -> list[str]:
        return (
            ["trial", "controller"]
            + [c for c, _ in self.draw_types]
            + [m[0] for m in self.metrics]
            + ["status", "message"]
        )

    def chunks(self) -> list[tuple[int, int]]:
        n, c = self.spec.trials, self.spec.chunk
        return [(a, min(a + c, n)) for a in range(0, n, c)]


def _draw_type(values: Iterable[Any], kind: str) -> str:
    if kind in ("uniform", "normal"):
        return "float64"
    vals = list(values)
    if all(isinstance(v, bool) for v in vals):
        return "bool"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return "int64"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return "float64"
    return "string"


def _dist(spec: Spec, dist: str | Path | None) -> Path:
    """Where the systems are: --dist, else the spec's `dist`, else ./dist."""
    return Path(dist) if dist else (spec.dist or Path("dist"))


def plan(spec: Spec, dist: str | Path | None = None) -> tuple[Plan, dict[str, Any]]:
    """Resolve a spec: load its experiment files, run each once with its own values to
    learn its metric rows, and map the spec's metric columns onto them."""
    dist = _dist(spec, dist)
    try:
        bundle = _bundle(spec, dist)
    except _native.SimulationError as err:
        raise SpecError(f"{spec.path}: {err}") from err
    exps = _experiments(bundle)
    controllers = spec.controllers or tuple(exps[0].runs)
    for e in exps:
        missing = [c for c in controllers if c not in e.runs]
        if missing:
            raise SpecError(
                f"{spec.path}: {e.id} has no run {', '.join(missing)} (runs: {', '.join(e.runs)})"
            )
    names: list[list[str]] = []
    for e in exps:
        try:
            rows = e.run(controllers[0])
        except _native.SimulationError as err:
            raise SpecError(
                f"{spec.path}: {e.id} does not run with its own values: {err}"
            ) from err
        names.append([r["name"] for r in rows])
    ids = tuple(e.id for e in exps)
    metrics: list[tuple[str, int, str, str]] = []
    wanted: Sequence[MetricCol]
    if spec.metrics is None:
        wanted = [
            MetricCol(n if len(exps) == 1 else f"{ids[i]}: {n}", n, ids[i])
            for i in range(len(exps))
            for n in names[i]
        ]
    else:
        wanted = spec.metrics
    for m in wanted:
        where = [
            i
            for i in range(len(exps))
            if (m.experiment is None or m.experiment == ids[i]) and m.name in names[i]
        ]
        if m.experiment is not None and m.experiment not in ids:
            raise SpecError(f"{spec.path}: metric \"{m.column}\": no experiment \"{m.experiment}\" (have {', '.join(ids)})")
        if not where:
            have = "; ".join(f"{ids[i]}: {', '.join(repr(n) for n in names[i])}" for i in range(len(exps)))
            raise SpecError(
                f"{spec.path}: metric \"{m.column}\": no metric row \"{m.name}\" (rows: {have})"
            )
        if len(where) > 1:
            raise SpecError(
                f"{spec.path}: metric \"{m.column}\": \"{m.name}\" is a row of several experiments: name one with experiment = ..."
            )
        metrics.append((m.column, where[0], m.name, m.better))
    draw_types = tuple((v.name, _draw_type(v.params, v.kind)) for v in spec.vary)
    p = Plan(spec, bundle["key"], tuple(controllers), ids, tuple(metrics), draw_types, bundle["key_parts"])
    return p, bundle


def trial_rows(p: Plan, exps: list[_native.Experiment], trial: int) -> list[dict[str, Any]]:
    """The rows of one trial, one per controller: a pure function of (plan, trial)."""
    draws = p.spec.draws(trial)
    starts = p.spec.start_values(trial)
    rows = []
    for c in p.controllers:
        row: dict[str, Any] = {"trial": trial, "controller": c, **draws}
        for col, _, _, _ in p.metrics:
            row[col] = math.nan
        messages = []
        for i, e in enumerate(exps):
            try:
                got = e.run(c, start_values=starts)
            except _native.SimulationError as err:
                msg = str(err)
                # the worker's copy of the file is no business of the table
                for prefix in (f"{e.path} ({c}): ", f"{e.path}: "):
                    if msg.startswith(prefix):
                        msg = msg[len(prefix):]
                messages.append(f"{p.exp_ids[i]}: {msg}")
                continue
            values = {r["name"]: r["value"] for r in got}
            for col, ei, name, _ in p.metrics:
                if ei == i:
                    if name not in values:
                        # an absent row is not a metric without a value (None, a NaN of "ok")
                        messages.append(f"{p.exp_ids[i]}: missing metric \"{name}\"")
                        continue
                    v = values[name]
                    row[col] = math.nan if v is None else float(v)
        row["status"] = "failed" if messages else "ok"
        row["message"] = "; ".join(messages)
        rows.append(row)
    return rows


def run_chunk(p: Plan, bundle: dict[str, Any], a: int, b: int) -> dict[str, Any]:
    """One task: trials a..b-1 (on a worker, or in this process)."""
    t0 = time.perf_counter()
    _check_worker(p)
    exps = _experiments(bundle)
    rows = [r for t in range(a, b) for r in trial_rows(p, exps, t)]
    # the chunk file is made here, on the worker: the client only writes its bytes
    data = _table_bytes(_arrow_table(p, rows))
    return {
        "a": a,
        "b": b,
        "parquet": data,
        "rows": len(rows),
        "failed": sum(r["status"] != "ok" for r in rows),
        "wall_s": time.perf_counter() - t0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def _check_worker(p: Plan) -> None:
    """Refuse a task on a worker whose native library or numpy is not the client's: its
    rows would carry the client's key without being the client's rows."""
    env = _environment()
    want = p.key_parts
    diff = []
    if "native" in want and want["native"] != env["native"]:
        diff.append(
            f"native library smafmu {env['native_version']} sha256 {env['native'][:12]} "
            f"(the client's: {want.get('native_version')} sha256 {want['native'][:12]})"
        )
    if "numpy" in want and want["numpy"] != env["numpy"]:
        diff.append(f"numpy {env['numpy']} (the client's: {want['numpy']})")
    if diff:
        raise SweepError(
            f"worker {socket.gethostname()}:{os.getpid()} runs another {' and another '.join(diff)}: "
            "install the client's build on every worker"
        )


# ---------------------------------------------------------------------------------------
# Chunks and the manifest


def _chunk_name(a: int, b: int) -> str:
    return f"{a:08d}-{b:08d}"


def _arrow_table(p: Plan, rows: list[dict[str, Any]]):
    import pyarrow as pa

    types = {
        "trial": pa.int64(),
        "controller": pa.string(),
        "status": pa.string(),
        "message": pa.string(),
    }
    for c, t in p.draw_types:
        types[c] = {"int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_()}.get(
            t, pa.string()
        )
    for m in p.metrics:
        types[m[0]] = pa.float64()
    cols = {}
    for c in p.columns:
        vals = [r[c] for r in rows]
        if types[c] == pa.string():
            vals = [str(v) for v in vals]
        cols[c] = pa.array(vals, type=types[c])
    return pa.table(cols)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _table_bytes(table) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


class Manifest:
    """The manifest of an output folder: `manifest.json` (the key and its parts: spec and
    files, native library, numpy; the chunk size, the columns, one entry per session) and
    `chunks.jsonl`, appended one line per chunk written (its trial range, file, rows,
    failures, SHA-256, session, worker, time). The log is append-only, so writing a chunk
    costs the same at the first chunk and the ten-thousandth, and a resumed sweep can show
    that it recomputed nothing."""

    def __init__(self, out: Path, p: Plan, fresh: bool):
        self.out = out
        self.path = out / "manifest.json"
        self.log_path = out / "chunks.jsonl"
        self.chunks_dir = out / "chunks"
        if fresh and self.path.exists():
            self.path.unlink()
            self.log_path.unlink(missing_ok=True)
            shutil.rmtree(self.chunks_dir, ignore_errors=True)
        if self.path.exists():
            d = json.loads(self.path.read_text())
            if d.get("key") != p.key or d.get("format") != FORMAT:
                raise SweepError(
                    f"{out} holds chunks of {_what_changed(d, p.key_parts)} (manifest key "
                    f"{str(d.get('key'))[:12]}, this run {p.key[:12]}): mixing them with new ones would "
                    "mix results; pass --fresh to discard them, or choose another --out"
                )
            if d.get("chunk") != p.spec.chunk:
                raise SweepError(f"{out}: its chunks hold {d.get('chunk')} trials, the spec {p.spec.chunk}")
            _drop_torn_record(self.log_path)
        else:
            self.log_path.unlink(missing_ok=True)
            d = {
                "format": FORMAT,
                "spec": str(p.spec.path),
                "name": p.spec.name,
                "key": p.key,
                "key_parts": p.key_parts,
                "seed": p.spec.seed,
                "chunk": p.spec.chunk,
                "columns": p.columns,
                "sessions": [],
            }
        self.d = d
        self.chunks, self.log = _read_log(self.log_path)
        self.failed = sum(c["failed"] for c in self.chunks.values())
        self.chunks_dir.mkdir(parents=True, exist_ok=True)
        if not self.path.exists():
            self.save()

    def done(self, a: int, b: int) -> bool:
        c = self.chunks.get(_chunk_name(a, b))
        if not c:
            return False
        f = self.out / c["file"]
        return f.is_file() and hashlib.sha256(f.read_bytes()).hexdigest() == c["sha256"]

    def start_session(self, mode: str, trials: int, todo: int, reused: int) -> int:
        n = len(self.d["sessions"]) + 1
        self.d["trials"] = trials
        self.d["sessions"].append(
            {
                "session": n,
                "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                "mode": mode,
                "trials": trials,
                "chunks_to_compute": todo,
                "chunks_reused": reused,
            }
        )
        self.save()
        return n

    def end_session(self, **info: Any) -> None:
        self.d["sessions"][-1].update(info)
        self.save()

    def write_chunk(self, res: dict[str, Any], session: int) -> None:
        """The chunk's file (atomically: a temporary name, then renamed), then its line."""
        a, b = res["a"], res["b"]
        name = _chunk_name(a, b)
        data = res["parquet"]
        rel = f"chunks/{name}.parquet"
        _write_atomic(self.out / rel, data)
        entry = {
            "chunk": name,
            "trials": [a, b],
            "file": rel,
            "rows": res["rows"],
            "failed": res["failed"],
            "sha256": hashlib.sha256(data).hexdigest(),
            "session": session,
            "worker": res.get("worker"),
            "wall_s": round(res.get("wall_s", 0.0), 4),
        }
        with open(self.log_path, "a") as f:
            f.write(json.dumps(entry) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.chunks[name] = entry
        self.log.append(entry)
        self.failed += res["failed"]

    def save(self) -> None:
        _write_atomic(self.path, (json.dumps(self.d, indent=1) + "\n").encode())


def _drop_torn_record(path: Path) -> None:
    """Cut chunks.jsonl back to its last newline: a record torn by a kill would otherwise
    swallow the next one appended to it (its chunk is then computed again)."""
    if not path.is_file():
        return
    with open(path, "rb+") as f:
        size = f.seek(0, os.SEEK_END)
        if size == 0:
            return
        f.seek(size - 1)
        if f.read(1) == b"\n":
            return
        f.seek(0)
        keep = f.read().rfind(b"\n") + 1
        f.truncate(keep)
        f.flush()
        os.fsync(f.fileno())
    warnings.warn(
        f"{path}: dropped a torn last record ({size - keep} bytes, cut short by a kill); its chunk is computed again",
        SweepWarning,
        stacklevel=3,
    )


def _read_chunk(out: Path, c: dict[str, Any]):
    """A chunk's table, after checking its file against the SHA-256 that chunks.jsonl holds."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    f = out / c["file"]
    data = f.read_bytes()
    if hashlib.sha256(data).hexdigest() != c.get("sha256"):
        raise SweepError(
            f"{f}: its SHA-256 is not the one chunks.jsonl recorded for it (the file changed after it "
            "was written): run the sweep again to compute it anew"
        )
    return pq.read_table(pa.BufferReader(data))


def _read_log(path: Path) -> tuple[dict[str, dict[str, Any]], list[dict[str, Any]]]:
    log = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                log.append(json.loads(line))
            except ValueError:  # a line cut short by a kill: its chunk is computed again
                continue
    return {e["chunk"]: e for e in log}, log


def read_manifest(out: str | Path) -> dict[str, Any]:
    """manifest.json with `chunks` (chunk name -> its entry, the last written) and `log`
    (every chunk write, in order) from chunks.jsonl."""
    out = Path(out)
    d = json.loads((out / "manifest.json").read_text())
    d["chunks"], d["log"] = _read_log(out / "chunks.jsonl")
    return d


def read_table(out: str | Path, p: Plan | None = None, trials: int | None = None):
    """The table of a sweep's output folder for `trials` trials (default: those of its
    last session): the chunks of that plan only, so that the chunks an earlier session
    cut at another trial count (8-9 beside 8-12) are not read twice; rows sorted by trial
    and controller. A chunk file whose SHA-256 is not its record's is refused."""
    import pyarrow as pa

    out = Path(out)
    d = read_manifest(out)
    n = trials if trials is not None else d.get("trials")
    size = d.get("chunk")
    if not isinstance(n, int) or not isinstance(size, int) or size < 1:
        raise SweepError(f"{out}: its manifest gives no trial count and chunk size")
    parts, missing = [], []
    for a in range(0, n, size):
        name = _chunk_name(a, min(a + size, n))
        c = d["chunks"].get(name)
        if c is None or not (out / c["file"]).is_file():
            missing.append(name)
            continue
        parts.append(_read_chunk(out, c))
    if missing:
        raise SweepError(
            f"{out}: {len(missing)} chunks of the {n} trials are missing ({missing[0]}...): run the sweep to compute them"
        )
    t = pa.concat_tables(parts)
    order = {c: i for i, c in enumerate(p.controllers)} if p else {}
    ctrl = t.column("controller").to_pylist()
    rank = np.array([order.get(c, len(order)) for c in ctrl])
    idx = np.lexsort((rank, t.column("trial").to_numpy()))
    return t.take(pa.array(idx))


# ---------------------------------------------------------------------------------------
# Running a sweep


@dataclass
class Outcome:
    out: Path
    plan: Plan
    table: Any  # pyarrow.Table
    computed: int
    reused: int
    wall_s: float
    workers: int
    mode: str


if sys.platform == "win32":
    import msvcrt
else:
    import fcntl


class _OutLock:
    """One run at a time per output folder: an exclusive, non-blocking lock on
    `<out>/.sweep.lock`, which holds the holder's pid and host. The lock (flock on POSIX,
    msvcrt.locking on Windows) belongs to the open file, so it dies with its process: a
    lock file left by a killed run blocks nothing. The file is never deleted (deleting it
    would let two runs lock two different files)."""

    #: Windows locks bytes, and a locked byte cannot be read: lock one far past the pid
    _WIN_OFFSET = 1 << 30

    def __init__(self, out: Path):
        self.path = out / ".sweep.lock"
        self.fd: int | None = None

    def __enter__(self) -> _OutLock:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            if sys.platform == "win32":
                os.lseek(fd, self._WIN_OFFSET, os.SEEK_SET)
                msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
            else:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.lseek(fd, 0, os.SEEK_SET)
            holder = os.read(fd, 200).decode(errors="replace").split()
            os.close(fd)
            who = f"pid {holder[0]} on {holder[1]}" if len(holder) >= 2 else "a process that has not written its pid yet"
            raise SweepError(
                f"{self.path.parent} is in use by another sweep run ({who}, holding {self.path}): "
                "wait for it to finish, or choose another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
        self.fd = fd
        return self

    def __exit__(self, *exc: object) -> None:
        if self.fd is None:
            return
        if sys.platform == "win32":
            os.lseek(self.fd, self._WIN_OFFSET, os.SEEK_SET)
            msvcrt.locking(self.fd, msvcrt.LK_UNLCK, 1)
        else:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)
        self.fd = None


def _local_cluster(workers: int):
    import logging

    import dask
    from distributed import Client, LocalCluster

    # what a worker does beside its task, made rarer: the statistical profiler (every 10 ms)
    # off, the event-loop tick (20 ms) and the system monitor (0.5 s) slower: an idle
    # worker then costs 0.9 % of a core instead of 2.4 % (client 2 % instead of 4.8 %)
    dask.config.set(
        {
            "distributed.worker.profile.enabled": False,
            "distributed.admin.tick.interval": "1s",
            "distributed.admin.system-monitor.interval": "5s",
        }
    )
    # Ctrl-C in a terminal reaches the whole process group: the workers ignore it (each
    # would print a traceback), the client stops them. SIG_IGN survives the exec of the
    # spawned workers; the plugin covers the workers a nanny restarts later.
    import threading

    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        with warnings.catch_warnings():
            # the scheduler's HTTP server (no dashboard) moves off a busy 8787: nothing to tell
            warnings.filterwarnings("ignore", message="Port .* is already in use", category=UserWarning)
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    client = Client(cluster)
    client.register_plugin(_ignore_sigint_plugin())
    return client, cluster


def _ignore_sigint_plugin() -> Any:
    """A Dask worker plugin: the worker process ignores SIGINT (see _local_cluster);
    defined here so that importing smafmu.sweep does not import distributed."""
    from distributed.diagnostics.plugin import WorkerPlugin

    class IgnoreSigint(WorkerPlugin):
        name = "smafmu-ignore-sigint"

        def setup(self, worker: Any) -> None:
            import threading

            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return IgnoreSigint()


def run(
    spec: Spec | str | Path,
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    dist: str | Path | None = None,
    trials: int | None = None,
    fresh: bool = False,
    progress: bool = True,
    report: bool = True,
    on_chunk: Callable[[dict[str, Any]], None] | None = None,
) -> Outcome:
    """Run (or resume) a sweep. `workers` = 0 runs every chunk in this process, without
    Dask; otherwise on `client`, on the scheduler at `scheduler`, or on a LocalCluster of
    `workers` processes (default: one per core). Writes chunks, the manifest, the tables,
    the summary, the plots and REPORT.md into `out` (default results/<spec name>); a
    second run on the same `out` while one is running is refused."""
    if not isinstance(spec, Spec):
        spec = load(spec, dist)
    if trials is not None:
        spec = spec.with_trials(trials)
    out = Path(out) if out else Path("results") / spec.name
    # a spec refused here (a vary target that does not exist) leaves no folder behind
    p, bundle = plan(spec, dist)
    out.mkdir(parents=True, exist_ok=True)
    # before anything is read or deleted (--fresh), and until the last table is written
    with _OutLock(out):
        return _run_locked(p, bundle, out, workers, scheduler, client, fresh, progress, report, on_chunk)


def _run_locked(
    p: Plan,
    bundle: dict[str, Any],
    out: Path,
    workers: int | None,
    scheduler: str | None,
    client: Any,
    fresh: bool,
    progress: bool,
    report: bool,
    on_chunk: Callable[[dict[str, Any]], None] | None,
) -> Outcome:
    spec = p.spec
    man = Manifest(out, p, fresh)
    chunks = p.chunks()
    todo = [c for c in chunks if not man.done(*c)]
    reused = len(chunks) - len(todo)
    own = None
    if workers == 0 and client is None and scheduler is None:
        mode, nworkers = "serial (this process)", 1
    elif client is not None:
        mode, nworkers = "dask client", len(client.scheduler_info()["workers"])
    elif scheduler is not None:
        from distributed import Client

        client = Client(scheduler)
        own = (client, None)
        mode, nworkers = f"dask scheduler {scheduler}", len(client.scheduler_info()["workers"])
    else:
        nworkers = workers or os.cpu_count() or 1
        mode = f"dask LocalCluster, {nworkers} worker processes x 1 thread"
        if todo:
            client, cluster = _local_cluster(nworkers)
            own = (client, cluster)
    session = man.start_session(mode, spec.trials, len(todo), reused)
    todo_trials = sum(b - a for a, b in todo)
    bar = _bar(progress, todo_trials, spec.name)
    failed_chunks: list[str] = []
    interrupted = False
    t0 = time.perf_counter()

    def done(res: dict[str, Any]) -> None:
        man.write_chunk(res, session)
        if bar is not None:
            bar.update(res["b"] - res["a"])
            bar.set_postfix(failed=man.failed, refresh=False)
        if on_chunk is not None:
            on_chunk(res)

    try:
        if todo and client is None:
            for a, b in todo:
                done(run_chunk(p, bundle, a, b))
        elif todo:
            from distributed import as_completed

            # in a list: a dict given to scatter is read as {key: value}, so the bundle's keys
            # ("systems", ...) would name the data on the cluster, shared with any other run on
            # the same client; hash=False: keys of this run's own
            pf, bf = client.scatter([p, bundle], broadcast=True, hash=False)
            futures = [
                client.submit(
                    run_chunk, pf, bf, a, b, key=f"smafmu-sweep-{p.key[:12]}-{_chunk_name(a, b)}", retries=1
                )
                for a, b in todo
            ]
            for f in as_completed(futures):
                try:
                    res = f.result()
                except Exception as e:  # a task lost for good: keep going, report at the end
                    failed_chunks.append(f"{f.key}: {type(e).__name__}: {e}")
                    continue
                done(res)
                f.release()
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        wall = time.perf_counter() - t0
        if bar is not None:
            bar.close()
        # what was written, not what was planned: an interrupted session computed only
        # the chunks chunks.jsonl holds for it
        # from the file: a Ctrl-C may land between a line's write and its record in memory
        written = [e for e in _read_log(man.log_path)[1] if e.get("session") == session]
        trials_done = sum(e["trials"][1] - e["trials"][0] for e in written)
        man.end_session(
            wall_s=round(wall, 3),
            chunks_computed=len(written),
            trials_computed=trials_done,
            lost=failed_chunks,
            trials_per_s=round(trials_done / wall, 3) if wall > 0 and written else None,
            **({"interrupted": True} if interrupted else {}),
        )
        if own is not None:
            own[0].close()
            if own[1] is not None:
                own[1].close()
    if failed_chunks:
        raise SweepError(
            f"{len(failed_chunks)} chunks were lost ({failed_chunks[0]}...); run again to compute them"
        )
    table = read_table(out, p, spec.trials)
    oc = Outcome(out, p, table, len(todo), reused, wall, nworkers, mode)
    _write_tables(oc)
    if report:
        from . import report as _report

        _report.write(oc)
    return oc


def _bar(progress: bool, total: int, name: str):
    if not progress or total == 0:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="trial", desc=name, smoothing=0.05, file=sys.stderr)


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)
    return str(v)


def _write_tables(oc: Outcome) -> None:
    import csv
    import io

    import pyarrow.parquet as pq

    pq.write_table(oc.table, oc.out / "results.parquet")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = oc.table.column_names
    w.writerow(cols)
    data = [oc.table.column(c).to_pylist() for c in cols]
    for row in zip(*data):
        w.writerow([_fmt(v) for v in row])
    (oc.out / "results.csv").write_text(buf.getvalue())


# ---------------------------------------------------------------------------------------
# One trial alone


def rerun(
    spec: Spec | str | Path,
    trial: int | dict[str, Any],
    *,
    controller: str | None = None,
    dist: str | Path | None = None,
    with_results: bool = False,
) -> list[dict[str, Any]] | tuple[list[dict[str, Any]], dict[str, dict[str, Any]]]:
    """Run one trial alone, in this process: its rows (as in the table), and with
    `with_results` also every run's recording by "experiment id/controller". `trial` is
    the trial index or a row of the table (its "trial" and "controller" are used)."""
    if not isinstance(spec, Spec):
        spec = load(spec, dist)
    if isinstance(trial, dict):
        controller = controller or trial.get("controller")
        trial = int(trial["trial"])
    if trial >= spec.trials:
        spec = spec.with_trials(trial + 1)
    p, bundle = plan(spec, dist)
    if controller is not None:
        if controller not in p.controllers:
            raise SpecError(f"no controller {controller} (have {', '.join(p.controllers)})")
        p = replace(p, controllers=(controller,))
    exps = _experiments(bundle)
    rows = trial_rows(p, exps, trial)
    if not with_results:
        return rows
    recs: dict[str, dict[str, Any]] = {}
    starts = spec.start_values(trial)
    for c in p.controllers:
        for i, e in enumerate(exps):
            try:
                _, data = e.run(c, start_values=starts, with_results=True)
            except _native.SimulationError:
                continue
            recs[f"{p.exp_ids[i]}/{c}"] = data
    return rows, recs


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return a == b


# ---------------------------------------------------------------------------------------
# Command line


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m smafmu.sweep",
        description="Run a parameter study (grid or seeded Monte Carlo) of experiment files on Dask.",
    )
    ap.add_argument("spec", type=Path, help="the sweep spec file (TOML), e.g. packaging/sweeps/exp_f.toml")
    ap.add_argument("--trials", type=int, help="override the spec's trial count")
    ap.add_argument(
        "--workers",
        type=int,
        help="worker processes of the local cluster (default: one per core; 0: no Dask, this process)",
    )
    ap.add_argument("--scheduler", help="run on an existing Dask cluster: tcp://HOST:PORT")
    ap.add_argument("--out", type=Path, help="output folder (default: results/<spec name>)")
    ap.add_argument("--dist", type=Path, help="where the systems' .ssp files are (default: the spec's, else dist)")
    ap.add_argument("--fresh", action="store_true", help="discard the chunks of an earlier run in --out")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--only-trial", type=int, metavar="K", help="re-run trial K alone and compare with its stored rows")
    ap.add_argument("--controller", help="with --only-trial: only this controller")
    ap.add_argument("--signals", type=Path, metavar="DIR", help="with --only-trial: write each run's recording as CSV into DIR")
    a = ap.parse_args(argv)
    spec = None
    try:
        spec = load(a.spec, a.dist)
        if a.trials is not None:
            spec = spec.with_trials(a.trials)
        if a.only_trial is not None:
            return _only_trial(spec, a)
        oc = run(
            spec,
            out=a.out,
            workers=a.workers,
            scheduler=a.scheduler,
            dist=a.dist,
            fresh=a.fresh,
            progress=not a.no_progress,
        )
    except (SpecError, SweepError, _native.SimulationError) as e:
        print(f"smafmu.sweep: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        # Ctrl-C: one line, what was kept and how to go on, not a traceback
        print(f"smafmu.sweep: interrupted; {_kept(a.out or (Path('results') / spec.name if spec else None))}",
              file=sys.stderr)
        return 130
    status = oc.table.column("status").to_pylist()
    print(
        f"{spec.name}: {spec.trials} trials x {len(oc.plan.controllers)} controllers, "
        f"{status.count('failed')} rows failed; {oc.computed} chunks computed, {oc.reused} reused, "
        f"{oc.wall_s:.1f} s ({oc.mode}); wrote {oc.out / 'REPORT.md'}"
    )
    return 0


def _kept(out: Path | None) -> str:
    """What an interrupted run leaves: the chunks written, and how to resume."""
    try:
        d = read_manifest(out) if out is not None else None
    except (OSError, ValueError):
        d = None
    if not d or not d.get("sessions"):
        return "nothing was written"
    last = d["sessions"][-1]
    n = last.get("chunks_computed", 0)
    return (
        f"{n} chunk{'s' if n != 1 else ''} computed in this run, {len(d['chunks'])} in {out} in all: "
        "run the same command again to resume"
    )


def _stored_rows(out: Path, trial: int) -> tuple[dict[str, dict[str, Any]], str]:
    """The rows of `trial` in a sweep's folder, by controller: from the chunk that holds it
    (the last written, if chunks of several trial counts hold it), and where they are."""
    d = read_manifest(out)
    holding = [c for c in d["log"] if c["trials"][0] <= trial < c["trials"][1] and (out / c["file"]).is_file()]
    if not holding:
        return {}, ""
    c = holding[-1]
    rows = [r for r in _read_chunk(out, c).to_pylist() if r["trial"] == trial]
    return {r["controller"]: r for r in rows}, str(out / c["file"])


def _only_trial(spec: Spec, a: argparse.Namespace) -> int:
    out = a.out or Path("results") / spec.name
    stored: dict[str, dict[str, Any]] = {}
    where = ""
    if (out / "manifest.json").exists():
        d = read_manifest(out)
        own = _bundle(spec, _dist(spec, a.dist))
        if d.get("key") != own["key"]:
            raise SweepError(
                f"{out} holds the rows of {_what_changed(d, own['key_parts'])} (manifest key "
                f"{str(d.get('key'))[:12]}, this run {own['key'][:12]}): there is nothing to compare "
                f"trial {a.only_trial} with; give the --out of this spec's sweep"
            )
        stored, where = _stored_rows(out, a.only_trial)
        if not stored:
            print(f"  {out} holds no chunk with trial {a.only_trial} yet: nothing to compare with", file=sys.stderr)
    res = rerun(spec, a.only_trial, controller=a.controller, dist=a.dist, with_results=a.signals is not None)
    rows, recs = res if isinstance(res, tuple) else (res, {})
    same = True
    for r in rows:
        print(json.dumps({k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}))
        s = stored.get(r["controller"])
        if s is not None:
            diff = [k for k in r if not _same(r[k], s.get(k))]
            if diff:
                same = False
                print(f"  differs from the stored row in {out}: {', '.join(diff)}", file=sys.stderr)
            else:
                print(f"  identical to the stored row in {where}", file=sys.stderr)
    if a.signals is not None:
        import csv

        a.signals.mkdir(parents=True, exist_ok=True)
        for name, data in recs.items():
            f = a.signals / f"trial{a.only_trial}_{name.replace('/', '_')}.csv"
            with open(f, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(list(data))
                for row in zip(*[v.tolist() for v in data.values()]):
                    w.writerow([repr(x) for x in row])
            print(f"  wrote {f}", file=sys.stderr)
    return 0 if same else 2


if __name__ == "__main__":
    # run the importable module's main, so that what the tasks pickle is
    # smafmu.sweep.run_chunk (which every worker can import), not __main__.run_chunk
    from smafmu.sweep import main as _main

    sys.exit(_main())
