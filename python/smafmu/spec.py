"""Sweep spec files (TOML): what a parameter study runs, varies and measures.

A spec names experiment files (``smafmu run``'s format), the variables to vary with their
distributions, the metrics (by the experiment files' metric row names), the trial count,
the seed and the controllers. docs/parameter-studies.md is the reference.

Every trial's draws are a pure function of (seed, trial): each trial has its own
generator, ``PCG64(SeedSequence(seed, spawn_key=(trial,)))``, never a shared one, so the
same spec and seed give the same table whatever the number of workers or the order in
which trials run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: Changes when the meaning of a chunk changes (resume refuses chunks of another format).
FORMAT = 1

DISTRIBUTIONS = ("uniform", "normal", "choice", "grid", "value")
TOP_KEYS = {
    "name",
    "title",
    "description",
    "experiments",
    "dist",
    "trials",
    "seed",
    "controllers",
    "chunk",
    "success",
    "compare",
    "vary",
    "metric",
}
VARY_KEYS = {"name", "target", "targets", "unit", "weights", "labels", "with", *DISTRIBUTIONS}
METRIC_KEYS = {"column", "name", "experiment", "better"}


class SpecError(ValueError):
    """A spec file that cannot be run: the message names the file and the field."""


@dataclass(frozen=True)
class Vary:
    """One varied quantity: a column of the table, set on one or more targets."""

    name: str
    targets: tuple[str, ...]
    kind: str
    #: uniform: (low, high); normal: (mean, sd, low, high) with optional clip bounds;
    #: choice/grid: the values; value: (the value,)
    params: tuple[Any, ...]
    unit: str | None = None
    weights: tuple[float, ...] | None = None
    labels: tuple[str, ...] | None = None
    #: derived settings: target -> one value per choice/grid value
    with_: tuple[tuple[str, tuple[Any, ...]], ...] = ()

    def describe(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        p = self.params
        if self.kind == "uniform":
            s = f"uniform [{p[0]:g}, {p[1]:g}]{u}"
        elif self.kind == "normal":
            s = f"normal, mean {p[0]:g}{u}, sd {p[1]:g}"
            if p[2] is not None or p[3] is not None:
                s += f", clipped to [{p[2]}, {p[3]}]"
        elif self.kind == "value":
            s = f"fixed {p[0]}{u}"
        else:
            vals = [
                f"{v} ({self.labels[i]})" if self.labels else str(v) for i, v in enumerate(p)
            ]
            s = f"{self.kind} of {', '.join(vals)}{u}"
            if self.weights:
                s += f", weights {', '.join(f'{w:g}' for w in self.weights)}"
        return s


@dataclass(frozen=True)
class MetricCol:
    """A column of the table: an experiment file's metric row, by its name."""

    column: str
    name: str
    #: the id of the experiment file whose row it is (None: the only one that has it)
    experiment: str | None = None
    #: "lower", "higher" or "none": which way is better, for `compare`
    better: str = "lower"


@dataclass(frozen=True)
class Spec:
    path: Path
    name: str
    title: str
    description: str
    experiments: tuple[Path, ...]
    dist: Path | None
    trials: int
    seed: int
    controllers: tuple[str, ...] | None
    chunk: int
    vary: tuple[Vary, ...]
    metrics: tuple[MetricCol, ...] | None
    success: str | None
    compare: tuple[str, str] | None
    text: str = field(repr=False, default="")

    @property
    def grid_size(self) -> int:
        n = 1
        for v in self.vary:
            if v.kind == "grid":
                n *= len(v.params)
        return n

    def with_trials(self, n: int) -> Spec:
        if n < 1:
            raise SpecError(f"{self.path}: trials = {n}: at least 1")
        return dataclasses.replace(self, trials=n)

    # -----------------------------------------------------------------------------
    # draws

    def draws(self, trial: int) -> dict[str, Any]:
        """The draws of one trial, by column name (a pure function of seed and trial)."""
        return self._draw(trial)[0]

    def _draw(self, trial: int) -> tuple[dict[str, Any], dict[str, int]]:
        if trial < 0:
            raise ValueError(f"trial {trial}: trials count from 0")
        rng = np.random.Generator(
            np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(trial,)))
        )
        out: dict[str, Any] = {}
        index: dict[str, int] = {}
        g = trial
        for v in self.vary:
            p = v.params
            if v.kind == "uniform":
                out[v.name] = float(rng.uniform(p[0], p[1]))
            elif v.kind == "normal":
                x = float(rng.normal(p[0], p[1]))
                if p[2] is not None:
                    x = max(x, float(p[2]))
                if p[3] is not None:
                    x = min(x, float(p[3]))
                out[v.name] = x
            elif v.kind == "choice":
                if v.weights:
                    i = int(rng.choice(len(p), p=np.asarray(v.weights) / sum(v.weights)))
                else:
                    i = int(rng.integers(len(p)))
                out[v.name] = p[i]
                index[v.name] = i
            elif v.kind == "grid":
                i = g % len(p)
                g //= len(p)
                out[v.name] = p[i]
                index[v.name] = i
            else:
                out[v.name] = p[0]
        return out, index

    def start_values(self, trial: int) -> dict[str, Any]:
        """The start values a trial adds to every run: each draw on its targets (a Real
        with a unit as (value, unit), exactly), then the settings derived from it."""
        d, index = self._draw(trial)
        sv: dict[str, Any] = {}
        for v in self.vary:
            x = d[v.name]
            for t in v.targets:
                sv[t] = (float(x), v.unit) if v.unit else x
            for t, vals in v.with_:
                sv[t] = vals[index[v.name]]
        return sv

    # -----------------------------------------------------------------------------

    def key(self, files: dict[str, bytes]) -> str:
        """What a chunk's rows depend on, hashed: the spec's settings (not the trial
        count, the title or the description) and the bytes of the experiment and system
        files. Chunks of another key are never reused."""
        d = {
            "format": FORMAT,
            "seed": self.seed,
            "chunk": self.chunk,
            "controllers": self.controllers,
            "vary": [v.__dict__ for v in self.vary],
            "metrics": [m.__dict__ for m in self.metrics] if self.metrics else None,
            "files": {k: hashlib.sha256(b).hexdigest() for k, b in sorted(files.items())},
        }
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()


def _number(x: Any, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise SpecError(f"{where}: {x!r} is not a finite number")
    return float(x)


def load(path: str | Path, dist: str | Path | None = None) -> Spec:
    """Read and check a spec file. Paths in it are relative to its folder."""
    path = Path(path).resolve()
    try:
        text = path.read_text()
    except OSError as e:
        raise SpecError(f"{path}: {e}") from e
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: {e}") from e
    where = str(path)
    unknown = set(d) - TOP_KEYS
    if unknown:
        raise SpecError(f"{where}: unknown keys {sorted(unknown)} (known: {sorted(TOP_KEYS)})")
    exps = d.get("experiments")
    if isinstance(exps, str):
        exps = [exps]
    if not exps or not all(isinstance(x, str) for x in exps):
        raise SpecError(f"{where}: experiments = [\"file.toml\", ...] is required")
    experiments = tuple((path.parent / x).resolve() for x in exps)
    for ep in experiments:
        if not ep.is_file():
            raise SpecError(f"{where}: experiments: {ep}: no such file")
    dist_path = Path(dist).resolve() if dist else None
    if dist_path is None and "dist" in d:
        dist_path = (path.parent / d["dist"]).resolve()
    seed = d.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(f"{where}: seed = {seed!r}: a non-negative integer")
    chunk = d.get("chunk", 10)
    if isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1:
        raise SpecError(f"{where}: chunk = {chunk!r}: trials per chunk, an integer >= 1")
    controllers = d.get("controllers")
    if controllers is not None:
        if isinstance(controllers, str):
            controllers = [controllers]
        if not controllers or not all(isinstance(c, str) for c in controllers):
            raise SpecError(f"{where}: controllers = [\"ANFTSMC\", ...]: run labels")
        controllers = tuple(controllers)
    vary = []
    names: set[str] = set()
    for i, v in enumerate(d.get("vary", [])):
        w = f"{where}: vary[{i}]"
        if not isinstance(v, dict):
            raise SpecError(f"{w}: a table")
        unknown = set(v) - VARY_KEYS
        if unknown:
            raise SpecError(f"{w}: unknown keys {sorted(unknown)} (known: {sorted(VARY_KEYS)})")
        name = v.get("name")
        if not isinstance(name, str) or not name:
            raise SpecError(f"{w}: name = \"column\" is required")
        w = f"{where}: vary \"{name}\""
        if name in names or name in ("trial", "controller", "status", "message"):
            raise SpecError(f"{w}: the column name is taken")
        names.add(name)
        targets: Any = v.get("targets", v.get("target", []))
        if isinstance(targets, str):
            targets = [targets]
        if "target" in v and "targets" in v:
            raise SpecError(f"{w}: give target or targets, not both")
        if not isinstance(targets, list) or not all(isinstance(t, str) and "." in t for t in targets):
            raise SpecError(f"{w}: targets are \"component.variable\" patterns")
        kinds = [k for k in DISTRIBUTIONS if k in v]
        if len(kinds) != 1:
            raise SpecError(f"{w}: give exactly one of {', '.join(DISTRIBUTIONS)}")
        kind = kinds[0]
        raw = v[kind]
        unit = v.get("unit")
        if unit is not None and not isinstance(unit, str):
            raise SpecError(f"{w}: unit is a string such as \"degC\"")
        weights = labels = None
        if kind == "uniform":
            if not isinstance(raw, list) or len(raw) != 2:
                raise SpecError(f"{w}: uniform = [low, high]")
            lo, hi = _number(raw[0], w), _number(raw[1], w)
            if not lo <= hi:
                raise SpecError(f"{w}: uniform = [{lo}, {hi}]: low <= high")
            params: tuple[Any, ...] = (lo, hi)
        elif kind == "normal":
            if isinstance(raw, list) and len(raw) == 2:
                raw = {"mean": raw[0], "sd": raw[1]}
            if not isinstance(raw, dict) or set(raw) - {"mean", "sd", "clip"} or "mean" not in raw or "sd" not in raw:
                raise SpecError(f"{w}: normal = {{mean = m, sd = s, clip = [low, high]}} (clip optional)")
            clip = raw.get("clip", [None, None])
            if not isinstance(clip, list) or len(clip) != 2:
                raise SpecError(f"{w}: clip = [low, high]")
            sd = _number(raw["sd"], w)
            if sd < 0:
                raise SpecError(f"{w}: sd >= 0")
            params = (
                _number(raw["mean"], w),
                sd,
                None if clip[0] is None else _number(clip[0], w),
                None if clip[1] is None else _number(clip[1], w),
            )
        elif kind in ("choice", "grid"):
            if not isinstance(raw, list) or not raw:
                raise SpecError(f"{w}: {kind} = [values...]")
            params = tuple(raw)
            if "weights" in v:
                if kind != "choice":
                    raise SpecError(f"{w}: weights go with choice")
                ws = v["weights"]
                if not isinstance(ws, list) or len(ws) != len(raw):
                    raise SpecError(f"{w}: one weight per choice")
                weights = tuple(_number(x, w) for x in ws)
                if any(x < 0 for x in weights) or sum(weights) <= 0:
                    raise SpecError(f"{w}: weights >= 0, not all 0")
        else:
            params = (raw,)
        if "labels" in v:
            labels = tuple(str(x) for x in v["labels"])
            if kind not in ("choice", "grid") or len(labels) != len(params):
                raise SpecError(f"{w}: labels: one per choice/grid value")
        with_ = []
        for t, vals in v.get("with", {}).items():
            if kind not in ("choice", "grid"):
                raise SpecError(f"{w}: with (derived settings) goes with choice or grid")
            if not isinstance(vals, list) or len(vals) != len(params):
                raise SpecError(f"{w}: with.\"{t}\": one value per {kind} value ({len(params)})")
            with_.append((t, tuple(vals)))
        if unit is not None and kind in ("choice", "grid", "value"):
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in params):
                raise SpecError(f"{w}: a unit needs numbers")
        vary.append(
            Vary(name, tuple(targets), kind, params, unit, weights, labels, tuple(with_))
        )
    metrics: tuple[MetricCol, ...] | None = None
    if "metric" in d:
        mlist: list[MetricCol] = []
        cols: set[str] = set()
        for i, m in enumerate(d["metric"]):
            w = f"{where}: metric[{i}]"
            if not isinstance(m, dict):
                raise SpecError(f"{w}: a table")
            unknown = set(m) - METRIC_KEYS
            if unknown:
                raise SpecError(f"{w}: unknown keys {sorted(unknown)} (known: {sorted(METRIC_KEYS)})")
            if not isinstance(m.get("name"), str):
                raise SpecError(f"{w}: name = \"the experiment file's metric row\" is required")
            col = m.get("column", m["name"])
            if not isinstance(col, str):
                raise SpecError(f"{w}: column is a string")
            if col in cols or col in names or col in ("trial", "controller", "status", "message"):
                raise SpecError(f"{w}: column \"{col}\" is taken")
            cols.add(col)
            better = m.get("better", "lower")
            if better not in ("lower", "higher", "none"):
                raise SpecError(f"{w}: better = \"lower\", \"higher\" or \"none\"")
            mlist.append(MetricCol(col, m["name"], m.get("experiment"), better))
        metrics = tuple(mlist)
    grid = 1
    for v in vary:
        if v.kind == "grid":
            grid *= len(v.params)
    trials = d.get("trials", grid if grid > 1 else None)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise SpecError(f"{where}: trials = N (>= 1) is required")
    success = d.get("success")
    if success is not None and not isinstance(success, str):
        raise SpecError(f"{where}: success = \"column\" (a trial succeeds where it is 1)")
    compare = d.get("compare")
    if compare is not None:
        if not (isinstance(compare, list) and len(compare) == 2 and all(isinstance(c, str) for c in compare)):
            raise SpecError(f"{where}: compare = [\"ANFTSMC\", \"ESMC\"]: two run labels")
        compare = (compare[0], compare[1])
    return Spec(
        path=path,
        name=str(d.get("name", path.stem)),
        title=str(d.get("title", path.stem)),
        description=str(d.get("description", "")).strip(),
        experiments=experiments,
        dist=dist_path,
        trials=trials,
        seed=seed,
        controllers=controllers,
        chunk=chunk,
        vary=tuple(vary),
        metrics=metrics,
        success=success,
        compare=compare,
        text=text,
    )
