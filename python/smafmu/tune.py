"""Tuning a controller on a user's own system: ``python -m smafmu.tune SPEC.toml`` (and
``smafmu tune SPEC.toml``).

A tuning spec (docs/tuning.md) names experiment files (``smafmu run``'s format; their
systems may be any SSP or single FMU: our plant, a user's mechanics with our actuator), the component whose parameters are tuned, the parameters with their ranges,
the cost J = sum of w_i * m_i / ref_i over the files' metric rows, the constraints, and the
search: coordinate descent over a grid per parameter (the procedure by which the project
fixed its own defaults) and CMA-ES (the ``cma`` package) over the Real parameters.

Every candidate is a run of every experiment file. Candidates are evaluated in parallel
by the sweep engine's machinery (:mod:`smafmu.sweep`: the files shipped with the tasks,
each worker loading the systems once, a LocalCluster or ``--scheduler``). Each evaluated
candidate is appended to ``candidates.jsonl`` as it arrives; the searches are
deterministic, so a resumed tuning replays them and computes no candidate twice. A
candidate whose run errors or breaks a constraint is kept with the reason, never dropped.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as _dt
import hashlib
import json
import math
import os
import re
import socket
import sys
import time
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from . import _native
from . import sweep as _sweep
from .spec import Spec, SpecError, Vary

__all__ = ["TuneError", "TuneSpec", "Param", "Term", "Constraint", "load", "run", "read_candidates", "main"]

#: Changes when the meaning of a line of candidates.jsonl changes.
FORMAT = 1

#: The Boolean outputs that say the wire was hurt (plant and actuator): a candidate whose
#: run sets any of them is infeasible.
DEFAULT_FLAGS = ("*.over_temperature", "*.over_stress")

#: Feasible costs are finite; this ranks an infeasible candidate behind every feasible one
#: for CMA-ES (which needs a number), the violations counted so that fewer rank first.
_INFEASIBLE = 1e12


class TuneError(RuntimeError):
    """A tuning that could not run or finish (the candidates evaluated are kept)."""


class TuneWarning(UserWarning):
    """Something a tuning should be told about (a default flag that checks nothing)."""


#: SmaFingerPlant's parameters (and input) the passive return limit reads.
PASSIVE_NAMES = ("c", "r", "r_l", "F_l0", "k_s", "L_m", "g", "load_mass")


# ---------------------------------------------------------------------------------------
# The spec


@dataclass(frozen=True)
class Param:
    name: str
    lo: float
    hi: float
    scale: str  # "log" or "linear"
    grid: tuple[float, ...] | None
    #: None: shared by every controller (tuned on the first); else the runs it belongs to
    controllers: tuple[str, ...] | None
    #: "Real", "Integer" or "Boolean", from the component's modelDescription.xml
    type: str = "Real"

    def to_unit(self, v: float) -> float:
        # a start outside the range (a gain that is off, 0 or inf) is taken at its nearest end
        v = min(max(float(v), self.lo), self.hi)
        if self.scale == "log":
            return (math.log(v) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, x: float) -> float:
        x = min(max(float(x), 0.0), 1.0)
        if self.scale == "log":
            return float(math.exp(math.log(self.lo) + x * (math.log(self.hi) - math.log(self.lo))))
        return float(self.lo + x * (self.hi - self.lo))

    def values(self) -> tuple[Any, ...]:
        """The coordinate search's candidates: `grid`, else 5 points across the range."""
        if self.grid is not None:
            return self.grid
        if self.type != "Real":
            return tuple(range(int(self.lo), int(self.hi) + 1))
        return tuple(self.from_unit(i / 4) for i in range(5))


@dataclass(frozen=True)
class Term:
    metric: str
    experiment: str | None
    weight: float
    ref: float
    missing: float | None
    column: str = ""  # "<experiment id>: <row>", resolved by prepare()


@dataclass(frozen=True)
class Constraint:
    metric: str
    experiment: str | None
    max: float | None
    min: float | None
    column: str = ""


@dataclass(frozen=True)
class TuneSpec:
    path: Path
    name: str
    title: str
    description: str
    experiments: tuple[Path, ...]
    dist: Path | None
    component: str
    controllers: tuple[str, ...] | None
    #: candidates per task; 0: each batch split evenly over the workers (one task each)
    chunk: int
    start: dict[str, Any]
    params: tuple[Param, ...]
    terms: tuple[Term, ...]
    constraints: tuple[Constraint, ...]
    flags: tuple[str, ...]
    methods: tuple[str, ...]
    rounds: int
    evaluations: int
    population: int
    sigma: float
    seed: int
    plot: tuple[str, ...]
    plot_reference: str | None
    passive_return: dict[str, Any] | None
    text: str = field(repr=False, default="")
    #: the spec names its own flags (a pattern matching nothing is then refused)
    flags_given: bool = False

    def run_key(self) -> dict[str, Any]:
        """What a candidate's rows depend on besides its values and the files: changing the
        cost, the constraints or the search keeps every candidate evaluated."""
        return {"component": self.component, "start": self.start, "flags": list(self.flags)}


TOP = {
    "name", "title", "description", "experiments", "dist", "component", "controllers", "chunk",
    "start", "start_from", "parameter", "term", "constraint", "flags", "search", "plot",
    "plot_reference", "passive_return",
}
PARAM_KEYS = {"name", "range", "scale", "grid", "controllers"}
TERM_KEYS = {"metric", "experiment", "weight", "ref", "missing"}
CONSTRAINT_KEYS = {"metric", "experiment", "max", "min"}
SEARCH_KEYS = {"method", "rounds", "evaluations", "population", "sigma", "seed"}
METHODS = ("coordinate", "cmaes")


def _only(d: dict[str, Any], keys: set[str], where: str) -> None:
    bad = sorted(set(d) - keys)
    if bad:
        raise SpecError(f"{where}: unknown field {bad[0]!r} (fields: {', '.join(sorted(keys))})")


def _num(x: Any, where: str, positive: bool = False) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise SpecError(f"{where}: {x!r} is not a finite number")
    if positive and x <= 0:
        raise SpecError(f"{where}: {x!r} must be > 0")
    return float(x)


def _int(x: Any, where: str, lo: int = 1) -> int:
    if isinstance(x, bool) or not isinstance(x, int) or x < lo:
        raise SpecError(f"{where}: {x!r} must be a whole number >= {lo}")
    return x


def _read_ssv(path: Path) -> dict[str, Any]:
    """The parameters of an SSP parameter set file (name -> value)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise SpecError(f"parameter set {str(path)!r}: {e}") from None
    out: dict[str, Any] = {}
    for p in root.iter():
        if not p.tag.endswith("}Parameter"):
            continue
        for v in p:
            kind = v.tag.rsplit("}", 1)[-1]
            raw = v.attrib.get("value")
            if raw is None:
                continue
            if kind == "Real":
                if v.attrib.get("unit"):
                    out[p.attrib["name"]] = (float(raw), v.attrib["unit"])
                else:
                    out[p.attrib["name"]] = float(raw)
            elif kind == "Integer":
                out[p.attrib["name"]] = int(raw)
            elif kind == "Boolean":
                out[p.attrib["name"]] = raw == "true"
            else:
                raise SpecError(f"{path}: parameter {p.attrib['name']}: ssv:{kind} is not read by the tuner")
    return out


def _check_start(start: dict[str, Any], where: str) -> None:
    for k, v in start.items():
        # tuned.ssv repeats these beside the tuned values, in the FMU's units
        if isinstance(v, tuple) or not isinstance(v, (bool, int, float)):
            raise SpecError(
                f"{where}: start value {k} = {v!r}: give it as a plain number in the FMU's unit "
                "(Boolean or Integer as such), without a unit"
            )


def load(path: str | Path) -> TuneSpec:
    """Read and check a tuning spec. Paths in it are relative to its folder."""
    path = Path(path).resolve()
    try:
        text = path.read_text()
        d = tomllib.loads(text)
    except OSError as e:
        raise SpecError(f"{path}: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: {e}") from None
    where = str(path)
    _only(d, TOP, where)
    here = path.parent
    exps = d.get("experiments")
    if not isinstance(exps, list) or not exps or not all(isinstance(x, str) for x in exps):
        raise SpecError(f"{where}: experiments: a list of experiment files is needed")
    experiments = tuple((here / x).resolve() for x in exps)
    for x in experiments:
        if not x.is_file():
            raise SpecError(f"{where}: experiments: {x} does not exist")
    comp = d.get("component", "controller")
    if not isinstance(comp, str) or not comp or "*" in comp:
        raise SpecError(f"{where}: component: one component's name (no pattern)")
    ctrls = d.get("controllers")
    if ctrls is not None and (not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) for c in ctrls)):
        raise SpecError(f"{where}: controllers: a list of run labels")
    start: dict[str, Any] = {}
    if "start_from" in d:
        start.update(_read_ssv((here / str(d["start_from"])).resolve()))
    st = d.get("start", {})
    if not isinstance(st, dict):
        raise SpecError(f"{where}: start: a table of parameter = value")
    start.update(st)
    _check_start(start, where)
    params = []
    seen = set()
    raw_params = d.get("parameter", [])
    if not isinstance(raw_params, list) or not raw_params or not all(isinstance(x, dict) for x in raw_params):
        raise SpecError(f"{where}: at least one [[parameter]] table is needed")
    for key in ("term", "constraint"):
        if key in d and not (isinstance(d[key], list) and all(isinstance(x, dict) for x in d[key])):
            raise SpecError(f"{where}: {key}: tables, written [[{key}]]")
    if "search" in d and not isinstance(d["search"], dict):
        raise SpecError(f"{where}: search: a table, written [search]")
    for i, p in enumerate(raw_params):
        w = f"{where}: parameter {i + 1}"
        _only(p, PARAM_KEYS, w)
        name = p.get("name")
        if not isinstance(name, str) or not name:
            raise SpecError(f"{w}: name: the component's variable")
        w = f"{where}: parameter \"{name}\""
        if name in seen:
            raise SpecError(f"{w}: given twice")
        seen.add(name)
        rng = p.get("range")
        if not isinstance(rng, list) or len(rng) != 2:
            raise SpecError(f"{w}: range: [low, high] is needed")
        lo, hi = _num(rng[0], f"{w}: range"), _num(rng[1], f"{w}: range")
        if not lo < hi:
            raise SpecError(f"{w}: range [{lo:g}, {hi:g}]: low must be below high")
        scale = p.get("scale", "linear")
        if scale not in ("log", "linear"):
            raise SpecError(f"{w}: scale = {scale!r}: \"log\" or \"linear\"")
        if scale == "log" and lo <= 0:
            raise SpecError(f"{w}: a log scale needs a range above 0 (have [{lo:g}, {hi:g}])")
        grid = p.get("grid")
        if grid is not None:
            if not isinstance(grid, list) or not grid:
                raise SpecError(f"{w}: grid: a list of values")
            gv = tuple(_num(g, f"{w}: grid") if not isinstance(g, int) or isinstance(g, bool) else g for g in grid)
            for g in gv:
                if not lo <= g <= hi:
                    raise SpecError(f"{w}: grid value {g:g} outside its range [{lo:g}, {hi:g}]")
            grid = gv
        pc = p.get("controllers")
        if pc is not None and (not isinstance(pc, list) or not pc or not all(isinstance(c, str) for c in pc)):
            raise SpecError(f"{w}: controllers: a list of run labels")
        params.append(Param(name, lo, hi, scale, grid, tuple(pc) if pc else None))
    terms = []
    for i, t in enumerate(d.get("term", [])):
        w = f"{where}: term {i + 1}"
        _only(t, TERM_KEYS, w)
        if not isinstance(t.get("metric"), str):
            raise SpecError(f"{w}: metric: a metric row's name")
        terms.append(
            Term(
                t["metric"],
                t.get("experiment"),
                _num(t.get("weight", 1.0), f"{w}: weight"),
                _num(t.get("ref", 1.0), f"{w}: ref", positive=True),
                None if t.get("missing") is None else _num(t["missing"], f"{w}: missing"),
            )
        )
    if not terms:
        raise SpecError(f"{where}: at least one [[term]] is needed (the cost)")
    cons = []
    for i, c in enumerate(d.get("constraint", [])):
        w = f"{where}: constraint {i + 1}"
        _only(c, CONSTRAINT_KEYS, w)
        if not isinstance(c.get("metric"), str):
            raise SpecError(f"{w}: metric: a metric row's name")
        if "max" not in c and "min" not in c:
            raise SpecError(f"{w}: give max, min or both")
        if "max" in c and "min" in c and _num(c["min"], f"{w}: min") > _num(c["max"], f"{w}: max"):
            raise SpecError(f"{w}: min {c['min']} is above max {c['max']}: no value can hold")
        cons.append(
            Constraint(
                c["metric"],
                c.get("experiment"),
                None if "max" not in c else _num(c["max"], f"{w}: max"),
                None if "min" not in c else _num(c["min"], f"{w}: min"),
            )
        )
    flags = d.get("flags", list(DEFAULT_FLAGS))
    if not isinstance(flags, list) or not all(isinstance(f, str) for f in flags):
        raise SpecError(f"{where}: flags: a list of Boolean output patterns")
    if "dist" in d and not isinstance(d["dist"], str):
        raise SpecError(f"{where}: dist: a folder's path")
    s = d.get("search", {})
    _only(s, SEARCH_KEYS, f"{where}: search")
    methods = s.get("method", ["coordinate"])
    if isinstance(methods, str):
        methods = [methods]
    if not isinstance(methods, list) or not methods:
        raise SpecError(f"{where}: search.method: one or more of {', '.join(METHODS)} (an empty list searches nothing)")
    for m in methods:
        if m not in METHODS:
            raise SpecError(f"{where}: search.method {m!r}: one or more of {', '.join(METHODS)}")
    plot = d.get("plot", [])
    if not isinstance(plot, list) or not all(isinstance(x, str) for x in plot):
        raise SpecError(f"{where}: plot: a list of component.variable")
    pr = d.get("passive_return")
    if pr is not None:
        _only(pr, {"plant", "steps", "band"}, f"{where}: passive_return")
        steps = pr.get("steps")
        if not isinstance(steps, list) or not all(isinstance(x, list) and len(x) == 2 for x in steps):
            raise SpecError(f"{where}: passive_return.steps: a list of [from_deg, to_deg]")
        for a, b in steps:
            if not _num(a, f"{where}: passive_return.steps") > _num(b, f"{where}: passive_return.steps"):
                raise SpecError(f"{where}: passive_return.steps [{a}, {b}]: a return is a down-step (from > to)")
            if not (-90.0 < b and a < 90.0):
                raise SpecError(f"{where}: passive_return.steps [{a}, {b}]: angles between -90 and 90 deg")
        pr = {"plant": str(pr.get("plant", "plant")), "steps": steps, "band": _num(pr.get("band", 0.02), f"{where}: passive_return.band", True)}
    dist = d.get("dist")
    return TuneSpec(
        path=path,
        name=str(d.get("name", path.stem)),
        title=str(d.get("title", f"Tuning {path.stem}")),
        description=str(d.get("description", "")).strip(),
        experiments=experiments,
        dist=(here / dist).resolve() if isinstance(dist, str) else None,
        component=comp,
        controllers=tuple(ctrls) if ctrls else None,
        chunk=_int(d.get("chunk", 0), f"{where}: chunk", lo=0),
        start=start,
        params=tuple(params),
        terms=tuple(terms),
        constraints=tuple(cons),
        flags=tuple(flags),
        methods=tuple(methods),
        rounds=_int(s.get("rounds", 3), f"{where}: search.rounds"),
        evaluations=_int(s.get("evaluations", 200), f"{where}: search.evaluations"),
        population=_int(s.get("population", 8), f"{where}: search.population", 2),
        sigma=_num(s.get("sigma", 0.25), f"{where}: search.sigma", positive=True),
        seed=_int(s.get("seed", 1), f"{where}: search.seed"),
        plot=tuple(plot),
        plot_reference=d.get("plot_reference"),
        passive_return=pr,
        text=text,
        flags_given="flags" in d,
    )


# ---------------------------------------------------------------------------------------
# Resolving the spec against its files


_components = _sweep._components  # component -> variable -> {type, causality, unit}


@dataclass
class Prepared:
    spec: TuneSpec
    plan: _sweep.Plan
    bundle: dict[str, Any]
    controllers: tuple[str, ...]
    exp_ids: tuple[str, ...]
    #: every metric column "<experiment id>: <row>", in the files' order
    columns: tuple[str, ...]
    params: tuple[Param, ...]
    flags: tuple[str, ...]
    flag_note: str
    #: column -> unit of each recorded variable (for the plots)
    units: dict[str, str]
    key: str
    key_parts: dict[str, str]
    terms: tuple[Term, ...] = ()
    constraints: tuple[Constraint, ...] = ()
    #: the tuned component's variables' types (Real, Integer, Boolean)
    var_types: dict[str, str] = field(default_factory=dict)
    #: the flag patterns each experiment's system has
    flags_per_exp: tuple[tuple[str, ...], ...] = ()


def _resolve(what: str, metric: str, experiment: str | None, ids: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    if experiment is not None and experiment not in ids:
        raise SpecError(f"{what} \"{metric}\": no experiment \"{experiment}\" (have {', '.join(ids)})")
    where = [i for i in range(len(ids)) if (experiment is None or ids[i] == experiment) and metric in rows[i]]
    if not where:
        have = "; ".join(f"{ids[i]}: {', '.join(repr(n) for n in rows[i])}" for i in range(len(ids)))
        raise SpecError(f"{what} \"{metric}\": no metric row of that name (rows: {have})")
    if len(where) > 1:
        raise SpecError(f"{what} \"{metric}\": a row of several experiments: name one with experiment = ...")
    return f"{ids[where[0]]}: {metric}"


def prepare(spec: TuneSpec, dist: str | Path | None = None) -> Prepared:
    """Load the experiment files once through the sweep engine (which checks every tuned
    parameter against the system, with close names), and resolve the terms, constraints,
    parameter types and flags."""
    targets = tuple(Vary(p.name, (f"{spec.component}.{p.name}",), "value", (0.0,)) for p in spec.params)
    targets += tuple(Vary(f"start {k}", (f"{spec.component}.{k}",), "value", (0.0,)) for k in spec.start)
    sspec = Spec(
        path=spec.path,
        name=spec.name,
        title=spec.title,
        description="",
        experiments=spec.experiments,
        dist=spec.dist,
        trials=1,
        seed=0,
        controllers=spec.controllers,
        chunk=1,
        vary=targets,
        metrics=None,
        success=None,
        compare=None,
    )
    try:
        p, bundle = _sweep.plan(sspec, dist)
    except SpecError as e:
        # the sweep names its placeholders "vary": say what the tuning spec calls them
        msg = re.sub(r'vary "start ([^"]+)": target', r'start value "\1": variable', str(e))
        raise SpecError(re.sub(r'vary "([^"]+)": target', r'parameter "\1": variable', msg)) from None
    ids = p.exp_ids
    rows: list[list[str]] = [[] for _ in ids]
    for _, i, name, _ in p.metrics:
        rows[i].append(name)
    columns = tuple(f"{ids[i]}: {n}" for i in range(len(ids)) for n in rows[i])
    terms = tuple(
        Term(t.metric, t.experiment, t.weight, t.ref, t.missing, _resolve(f"{spec.path}: term", t.metric, t.experiment, ids, rows))
        for t in spec.terms
    )
    cons = tuple(
        Constraint(c.metric, c.experiment, c.max, c.min, _resolve(f"{spec.path}: constraint", c.metric, c.experiment, ids, rows))
        for c in spec.constraints
    )
    # the component's variable types and units, and which flags exist, in every system
    comps_all = [_components(k.split("/", 1)[1], v) for k, v in bundle["systems"].items()]
    params = []
    for prm in spec.params:
        types = {c[spec.component][prm.name]["type"] for c in comps_all if spec.component in c and prm.name in c[spec.component]}
        if not types:
            raise SpecError(f"{spec.path}: parameter \"{prm.name}\": no system has {spec.component}.{prm.name}")
        if len(types) > 1:
            raise SpecError(f"{spec.path}: parameter \"{prm.name}\" is a {' in one system, a '.join(sorted(types))} in another")
        (ty,) = types
        if ty not in ("Real", "Integer"):
            raise SpecError(f"{spec.path}: parameter \"{prm.name}\" is a {ty}: the tuner tunes Real and Integer parameters")
        if ty == "Integer" and (prm.lo != int(prm.lo) or prm.hi != int(prm.hi)):
            raise SpecError(f"{spec.path}: parameter \"{prm.name}\" is an Integer: its range must be whole numbers")
        if ty == "Integer" and prm.grid is not None and not all(float(g) == int(g) for g in prm.grid):
            raise SpecError(f"{spec.path}: parameter \"{prm.name}\" is an Integer: its grid must be whole numbers")
        if prm.controllers:
            bad = [c for c in prm.controllers if c not in p.controllers]
            if bad:
                raise SpecError(f"{spec.path}: parameter \"{prm.name}\": no run {bad[0]} is tuned (runs: {', '.join(p.controllers)})")
        grid = prm.grid
        if grid is not None:
            grid = tuple(int(g) for g in grid) if ty == "Integer" else tuple(float(g) for g in grid)
        params.append(Param(prm.name, prm.lo, prm.hi, prm.scale, grid, prm.controllers, ty))
    if "cmaes" in spec.methods and not any(x.type == "Real" for x in params):
        raise SpecError(f"{spec.path}: search.method cmaes needs at least one Real parameter")
    if "coordinate" not in spec.methods:
        ints = [x.name for x in params if x.type != "Real"]
        if ints:
            raise SpecError(
                f"{spec.path}: parameter \"{ints[0]}\" is an Integer, which only the coordinate search moves: "
                "add \"coordinate\" to search.method"
            )
    # each experiment records the flag patterns its own system has (the master refuses a
    # record pattern that matches nothing)
    exp_comps = [_components(x["system"].split("/", 1)[1], bundle["systems"][x["system"]]) for x in bundle["experiments"]]

    def hits(pattern: str, comps: dict[str, dict[str, dict[str, str]]]) -> bool:
        return any(
            _sweep._glob(pattern, f"{cn}.{vn}") and info["type"] == "Boolean" and info["causality"] == "output"
            for cn, vars_ in comps.items()
            for vn, info in vars_.items()
        )

    per_exp = tuple(tuple(f for f in spec.flags if hits(f, c)) for c in exp_comps)
    flags = [f for f in spec.flags if any(f in fl for fl in per_exp)]
    missing = [f for f in spec.flags if f not in flags]
    note = ""
    if missing:
        if spec.flags_given:
            # a typo here would switch the wire's protection off without a word
            raise SpecError(
                f"{spec.path}: flags: {', '.join(repr(m) for m in missing)} matches no Boolean output of the systems"
            )
        note = (
            f"no component of the systems has a Boolean output matching {', '.join(missing)}: "
            "that constraint checks nothing here"
        )
        warnings.warn(f"{spec.path}: {note}", TuneWarning, stacklevel=2)
    for i, c in enumerate(exp_comps):
        names = list(spec.plot) + ([spec.plot_reference] if spec.plot_reference else [])
        if spec.passive_return:
            names += [f"{spec.passive_return['plant']}.{n}" for n in PASSIVE_NAMES]
        for n in names:
            comp, _, var = n.partition(".")
            if comp not in c or var not in c[comp]:
                import difflib

                have = [f"{cn}.{vn}" for cn, vs in c.items() for vn in vs]
                close = difflib.get_close_matches(n, have, 3)
                what = "passive_return.plant" if spec.passive_return and n.startswith(spec.passive_return["plant"] + ".") and n not in spec.plot else "plot"
                raise SpecError(
                    f"{spec.path}: {what}: the system of {ids[i]} has no {n}"
                    + (f" (did you mean {', '.join(repr(x) for x in close)}?)" if close else "")
                )
    units: dict[str, str] = {}
    for c in comps_all:
        for cn, vars_ in c.items():
            for vn, info in vars_.items():
                units[f"{cn}.{vn}"] = info["unit"]
    key_parts = dict(p.key_parts)
    # the candidates' rows depend on the files (not on the sweep's draws: its key part
    # "spec" hashes the placeholder varies too, so hash the files' bytes afresh)
    files = {f"experiment {i} {x['name']}": hashlib.sha256(x["text"]).hexdigest() for i, x in enumerate(bundle["experiments"])}
    files.update({f"system {k}": hashlib.sha256(v).hexdigest() for k, v in bundle["systems"].items()})
    key_parts["spec"] = hashlib.sha256(json.dumps({"format": FORMAT, "files": files}, sort_keys=True).encode()).hexdigest()
    key_parts["run"] = hashlib.sha256(json.dumps(spec.run_key(), sort_keys=True, default=repr).encode()).hexdigest()
    key = _sweep._key_of(key_parts)
    var_types = {vn: info["type"] for c in comps_all if spec.component in c for vn, info in c[spec.component].items()}
    return Prepared(spec, p, bundle, p.controllers, ids, columns, tuple(params), tuple(flags), note, units, key, key_parts,
                    terms, cons, var_types, per_exp)


# ---------------------------------------------------------------------------------------
# One candidate


def _candidate_id(controller: str, values: dict[str, Any]) -> str:
    d = {"controller": controller, "values": {k: repr(v) for k, v in sorted(values.items())}}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:20]


def evaluate_task(pp: dict[str, Any], bundle: dict[str, Any], items: list[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
    """One task (on a worker, or in this process): every experiment file run for each
    candidate; its metric rows, the times the flags first went true, and the refusals."""
    _sweep._check_worker(pp["plan"])
    exps = _sweep._experiments(bundle)
    out = []
    for controller, values in items:
        t0 = time.perf_counter()
        sv = dict(pp["start"])
        sv.update({f"{pp['component']}.{k}": v for k, v in values.items()})
        metrics: dict[str, Any] = {}
        flagged: dict[str, float] = {}
        messages = []
        for i, e in enumerate(exps):
            eid = pp["exp_ids"][i]
            try:
                mine = pp["flags"][i]
                rows, rec = e.run(controller, start_values=sv, record=list(mine), with_results=True)
            except _native.SimulationError as err:
                msg = str(err)
                for prefix in (f"{e.path} ({controller}): ", f"{e.path}: "):
                    if msg.startswith(prefix):
                        msg = msg[len(prefix):]
                messages.append(f"{eid}: {msg}")
                continue
            for r in rows:
                v = r["value"]
                metrics[f"{eid}: {r['name']}"] = None if v is None else float(v)
            for name, arr in rec.items():
                if name != "time" and any(_sweep._glob(f, name) for f in mine):
                    hit = np.flatnonzero(np.asarray(arr) != 0)
                    if hit.size:
                        flagged[f"{eid}: {name}"] = float(rec["time"][hit[0]])
        out.append(
            {
                "id": _candidate_id(controller, values),
                "controller": controller,
                "values": values,
                "metrics": metrics,
                "flags": flagged,
                "messages": messages,
                "worker": f"{socket.gethostname()}:{os.getpid()}",
                "wall_s": round(time.perf_counter() - t0, 4),
            }
        )
    return out


def judge(prep: Prepared, row: dict[str, Any]) -> tuple[float | None, str, list[str]]:
    """A candidate's cost J = sum w * m / ref, its status ("ok", "violated" or "failed")
    and why: a feasible candidate breaks no constraint, sets no flag and ran."""
    why: list[str] = []
    if row["messages"]:
        return None, "failed", list(row["messages"])
    m = row["metrics"]
    cost = 0.0
    for t in prep.terms:
        v = m.get(t.column)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            if t.missing is None:
                why.append(f"{t.column} has no value (give the term a `missing` value to count it)")
                continue
            v = t.missing
        cost += t.weight * v / t.ref
    for c in prep.constraints:
        v = m.get(c.column)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            why.append(f"{c.column} has no value (a constraint on it cannot hold)")
        elif c.max is not None and v > c.max:
            why.append(f"{c.column} = {v:.6g} > max {c.max:g}")
        elif c.min is not None and v < c.min:
            why.append(f"{c.column} = {v:.6g} < min {c.min:g}")
    for name, t in row["flags"].items():
        why.append(f"{name} true from t = {t:g} s")
    if why and any("has no value (give" in w for w in why):
        return None, "violated", why
    return cost, ("violated" if why else "ok"), why


# ---------------------------------------------------------------------------------------
# The journal


def _what_changed(d: dict[str, Any], parts: dict[str, str]) -> str:
    """Why the candidates of manifest `d` are not those this run would compute."""
    if d.get("format") != FORMAT:
        return f"another journal format ({d.get('format')}; this smafmu.tune writes {FORMAT})"
    was = d.get("key_parts") or {}
    why = []
    if was.get("spec") != parts["spec"]:
        why.append("other experiment or system files")
    if was.get("run") != parts["run"]:
        why.append("another component, start (start, start_from, --start-from) or flags")
    if was.get("native") != parts["native"]:
        why.append(
            f"another build of the native library (smafmu {was.get('native_version')} sha256 "
            f"{str(was.get('native'))[:12]} then, {parts['native_version']} sha256 {parts['native'][:12]} now)"
        )
    if was.get("numpy") != parts["numpy"]:
        why.append(f"another numpy ({was.get('numpy')} -> {parts['numpy']})")
    return " and ".join(why) or "another key"


class Journal:
    """`candidates.jsonl` (one line per candidate evaluated, appended, flushed and synced as
    it arrives) and `manifest.json` (the key and its parts, one entry per session)."""

    def __init__(self, out: Path, prep: Prepared, fresh: bool):
        self.out = out
        self.path = out / "manifest.json"
        self.log_path = out / "candidates.jsonl"
        if fresh:
            self.path.unlink(missing_ok=True)
            self.log_path.unlink(missing_ok=True)
        if self.path.exists():
            d = json.loads(self.path.read_text())
            if d.get("key") != prep.key or d.get("format") != FORMAT:
                why = _what_changed(d, prep.key_parts)
                raise TuneError(
                    f"{out} holds the candidates of {why} (manifest key {str(d.get('key'))[:12]}, this run "
                    f"{prep.key[:12]}): pass --fresh to discard them, or choose another --out"
                )
            _sweep._drop_torn_record(self.log_path)
        else:
            self.log_path.unlink(missing_ok=True)
            d = {
                "format": FORMAT,
                "spec": str(prep.spec.path),
                "name": prep.spec.name,
                "key": prep.key,
                "key_parts": prep.key_parts,
                "sessions": [],
            }
        self.d = d
        self.rows: dict[str, dict[str, Any]] = {}
        if self.log_path.exists():
            for line in self.log_path.read_text().splitlines():
                try:
                    r = json.loads(line)
                except ValueError:
                    continue
                self.rows.setdefault(r["id"], r)
        self._save()

    def start_session(self, mode: str) -> int:
        n = len(self.d["sessions"]) + 1
        self.d["sessions"].append(
            {"session": n, "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), "mode": mode,
             "candidates_known": len(self.rows)}
        )
        self._save()
        return n

    def end_session(self, **info: Any) -> None:
        self.d["sessions"][-1].update(info)
        self._save()

    def add(self, row: dict[str, Any], session: int) -> None:
        row = {**row, "session": session}
        with open(self.log_path, "a") as f:
            f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.rows.setdefault(row["id"], row)

    def _save(self) -> None:
        _sweep._write_atomic(self.path, (json.dumps(self.d, indent=1) + "\n").encode())


def read_candidates(out: str | Path) -> list[dict[str, Any]]:
    """Every line of `<out>/candidates.jsonl`, in the order written."""
    rows = []
    for line in (Path(out) / "candidates.jsonl").read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            continue
    return rows


# ---------------------------------------------------------------------------------------
# Evaluating batches


class Evaluator:
    """Evaluates batches of candidates: from the journal when known, else on the client's
    workers (or in this process with workers = 0), appending each as it arrives."""

    def __init__(self, prep: Prepared, journal: Journal, session: int, workers: int | None,
                 scheduler: str | None, client: Any, progress: bool,
                 on_candidate: Callable[[dict[str, Any]], None] | None):
        self.prep, self.journal, self.session = prep, journal, session
        self.workers, self.scheduler, self.client = workers, scheduler, client
        self.own: tuple[Any, Any] | None = None
        self.progress = progress
        self.on_candidate = on_candidate
        self.computed = 0
        self.reused = 0
        self.compute_s = 0.0
        self.mode = "serial (this process)" if workers == 0 and client is None and scheduler is None else "dask"
        self.pp = {
            "plan": prep.plan,
            "start": {f"{prep.spec.component}.{k}": v for k, v in prep.spec.start.items()},
            "component": prep.spec.component,
            "flags": prep.flags_per_exp,
            "exp_ids": prep.exp_ids,
        }
        self._scattered: tuple[Any, Any] | None = None
        self._counted: set[str] = set()

    def _client(self) -> Any:
        if self.client is None and self.own is None:
            if self.scheduler is not None:
                from distributed import Client

                self.own = (Client(self.scheduler), None)
                self.mode = f"dask scheduler {self.scheduler}"
            else:
                n = self.workers or os.cpu_count() or 1
                self.own = _sweep._local_cluster(n)
                self.mode = f"dask LocalCluster, {n} worker processes x 1 thread"
        if self.client is not None and self.mode == "dask":
            self.mode = "dask client"
        return self.client if self.client is not None else self.own[0]  # type: ignore[index]

    def close(self) -> None:
        if self.own is not None:
            self.own[0].close()
            if self.own[1] is not None:
                self.own[1].close()
            self.own = None

    def __call__(self, batch: list[tuple[str, dict[str, Any]]]) -> list[dict[str, Any]]:
        ids = [_candidate_id(c, v) for c, v in batch]
        todo, seen = [], set()
        for i, item in zip(ids, batch):
            if i in self.journal.rows:
                continue
            if i not in seen:
                seen.add(i)
                todo.append(item)
        self.reused += len({i for i in ids if i in self.journal.rows and self.journal.rows[i].get("session") != self.session} - self._counted)
        self._counted.update(i for i in ids if i in self.journal.rows)
        if todo:
            t0 = time.perf_counter()
            if self.workers == 0 and self.client is None and self.scheduler is None:
                for a in range(0, len(todo), self.prep.spec.chunk or len(todo)):
                    self._take(evaluate_task(self.pp, self.prep.bundle, todo[a:a + (self.prep.spec.chunk or len(todo))]))
            else:
                from distributed import as_completed

                client = self._client()
                # a batch (a CMA-ES generation, a coordinate's grid) is a few candidates of
                # about the same cost: one task per worker balances it with the least overhead
                n = max(1, len(client.scheduler_info()["workers"]))
                size = self.prep.spec.chunk or -(-len(todo) // n)
                tasks = [todo[a:a + size] for a in range(0, len(todo), size)]
                if self._scattered is None:
                    # in a list: a dict given to scatter is read as {key: value}, and its keys
                    # ("plan", "systems", ...) would be shared by every evaluator on the client,
                    # so that one's release cancels another's tasks; hash=False: keys of this
                    # evaluator's own for the same reason
                    (pf_, bf_) = client.scatter([self.pp, self.prep.bundle], broadcast=True, hash=False)
                    self._scattered = (pf_, bf_)
                pf, bf = self._scattered
                futures = [client.submit(evaluate_task, pf, bf, t, pure=False, retries=1) for t in tasks]
                for f in as_completed(futures):
                    self._take(f.result())
                    f.release()
            self.compute_s += time.perf_counter() - t0
        return [self.journal.rows[i] for i in ids]

    def _take(self, rows: list[dict[str, Any]]) -> None:
        for r in rows:
            if r["id"] not in self.journal.rows:
                self.journal.add(r, self.session)
                self.computed += 1
                if self.on_candidate is not None:
                    self.on_candidate(r)


# ---------------------------------------------------------------------------------------
# The searches


@dataclass
class Step:
    """One point of the cost's path: after `evaluations` candidates of this controller,
    the best feasible cost so far."""

    controller: str
    phase: str
    evaluations: int
    best: float | None
    candidate: str


class Search:
    def __init__(self, prep: Prepared, evaluate: Evaluator):
        self.prep, self.evaluate = prep, evaluate
        self.path: list[Step] = []
        self.best: dict[str, tuple[float | None, dict[str, Any], str]] = {}
        self.count: dict[str, int] = {}
        #: candidate id -> (cost, status, why)
        self.judged: dict[str, tuple[float | None, str, list[str]]] = {}
        self._seen: set[tuple[str, str]] = set()
        self._ineligible: set[str] = set()

    def run_batch(
        self, controller: str, phase: str, batch: list[dict[str, Any]], eligible: bool = True
    ) -> list[tuple[float | None, str]]:
        """Evaluate a batch; `eligible` = False: measured (the path shows it) but never the
        run's result (a later run's start, whose shared values are not the first run's)."""
        rows = self.evaluate([(controller, v) for v in batch])
        out = []
        for v, r in zip(batch, rows):
            new = (controller, r["id"]) not in self._seen
            self._seen.add((controller, r["id"]))
            j = self.judged[r["id"]] = judge(self.prep, r)
            cost, status, _ = j
            out.append((cost if status == "ok" else None, status))
            if not new and not (eligible and r["id"] in self._ineligible):
                continue
            if not eligible:
                self._ineligible.add(r["id"])
            elif not new:
                # seen before as another run's start: now it may be the result; no new path point
                self._ineligible.discard(r["id"])
                b = self.best.get(controller)
                if status == "ok" and cost is not None and (b is None or b[0] is None or cost < b[0]):
                    self.best[controller] = (cost, dict(v), r["id"])
                continue
            self.count[controller] = self.count.get(controller, 0) + 1
            b = self.best.get(controller)
            if not eligible:
                pass
            elif status == "ok" and cost is not None and (b is None or b[0] is None or cost < b[0]):
                self.best[controller] = (cost, dict(v), r["id"])
            elif b is None:
                self.best[controller] = (None, dict(v), r["id"])
            bb = self.best.get(controller)
            self.path.append(Step(controller, phase, self.count[controller], bb[0] if bb else None, r["id"]))
        return out

    def coordinate(self, controller: str, x: dict[str, Any], params: Sequence[Param], rounds: int) -> dict[str, Any]:
        """Coordinate descent: per parameter in turn, every grid value with the others held;
        the best feasible one is kept (the current value on a tie); rounds until one
        changes nothing."""
        cur = self.run_batch(controller, "start", [dict(x)])[0][0]
        for r in range(1, rounds + 1):
            changed = False
            for p in params:
                vals = list(p.values())
                if x[p.name] not in vals:
                    vals.append(x[p.name])
                batch = [{**x, p.name: v} for v in vals]
                res = self.run_batch(controller, f"coordinate round {r}: {p.name}", batch)
                best_i = None
                for i, (c, _) in enumerate(res):
                    if c is not None and (best_i is None or c < res[best_i][0]):  # type: ignore[operator]
                        best_i = i
                if best_i is not None and (cur is None or res[best_i][0] < cur) and batch[best_i][p.name] != x[p.name]:  # type: ignore[operator]
                    x = batch[best_i]
                    cur = res[best_i][0]
                    changed = True
            if not changed:
                break
        return x

    def cmaes(self, controller: str, x: dict[str, Any], params: Sequence[Param]) -> dict[str, Any]:
        """CMA-ES (the cma package) over the Real parameters in [0, 1] coordinates (log or
        linear by each parameter's scale), from x, with a population evaluated per batch."""
        import cma

        real = [p for p in params if p.type == "Real"]
        spec = self.prep.spec
        x0 = [min(max(p.to_unit(float(x[p.name])), 0.0), 1.0) for p in real]
        opts = {
            "seed": spec.seed,
            "popsize": spec.population,
            "bounds": [0.0, 1.0],
            "verbose": -9,
            "maxfevals": spec.evaluations,
            "tolfun": 1e-9,
        }
        if len(real) == 1:
            # cma 4.0 caps the stds at a third of the bounds' range by rescaling a
            # per-coordinate vector that it never sets up in one dimension (ValueError
            # "not yet initialized"): no cap there; the bounds still hold
            opts["maxstd"] = math.inf
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            es = cma.CMAEvolutionStrategy(x0, spec.sigma, opts)
        best_x, best_c = dict(x), self.best.get(controller, (None,))[0]
        g = 0
        while not es.stop() and es.countevals < spec.evaluations:
            g += 1
            us = es.ask()
            batch = [{**x, **{p.name: p.from_unit(u[i]) for i, p in enumerate(real)}} for u in us]
            res = self.run_batch(controller, f"cmaes generation {g}", batch)
            fit = []
            for (c, status), v, row_id in zip(res, batch, [_candidate_id(controller, b) for b in batch]):
                if c is None:
                    nviol = len(self.judged[row_id][2])
                    fit.append(_INFEASIBLE * (1 + nviol))
                else:
                    fit.append(c)
                    if best_c is None or c < best_c:
                        best_c, best_x = c, v
            es.tell(us, fit)
        return best_x


# ---------------------------------------------------------------------------------------
# Running a tuning


@dataclass
class Result:
    out: Path
    prep: Prepared
    start: dict[str, dict[str, Any]]
    tuned: dict[str, dict[str, Any]]
    before: dict[str, dict[str, Any]]
    after: dict[str, dict[str, Any]]
    path: list[Step]
    judged: dict[str, tuple[float | None, str, list[str]]]
    computed: int
    reused: int
    wall_s: float
    compute_s: float
    mode: str
    #: runs the before/after plots could not draw, with why
    not_drawn: list[str] = field(default_factory=list)

    @property
    def start_label(self) -> str:
        """What the report calls the values the search started from (REPORT.md's first
        paragraph says what they are)."""
        return "start"

    def feasible(self, controller: str) -> bool:
        """Whether the search found a candidate that meets every constraint."""
        return self.judged[self.after[controller]["id"]][1] == "ok"


def _start_point(prep: Prepared, controller: str, params: Sequence[Param]) -> dict[str, Any]:
    """The tuned parameters' values in the run as the files (and `start`) give them: read
    from a recording of the run at t = 0, so that the tuning starts where the user is."""
    e = _sweep._experiments(prep.bundle)[0]
    comp = prep.spec.component
    sv = {f"{comp}.{k}": v for k, v in prep.spec.start.items()}
    try:
        _, rec = e.run(controller, start_values=sv, record=[f"{comp}.{p.name}" for p in params], with_results=True)
    except _native.SimulationError as err:
        raise SpecError(f"{prep.spec.path}: the start values do not run ({controller}): {err}") from None
    out: dict[str, Any] = {}
    for p in params:
        v = float(rec[f"{comp}.{p.name}"][0])
        out[p.name] = int(v) if p.type == "Integer" else v
    return out


def run(
    spec: TuneSpec | str | Path,
    *,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    dist: str | Path | None = None,
    fresh: bool = False,
    progress: bool = True,
    report: bool = True,
    on_candidate: Callable[[dict[str, Any]], None] | None = None,
    start_from: str | Path | None = None,
) -> Result:
    """Run (or resume) a tuning: writes candidates.jsonl, manifest.json, candidates.csv,
    path.csv, tuned.ssv (and tuned_<controller>.ssv), result.json, the plots and REPORT.md
    into `out` (default results/<name>)."""
    if not isinstance(spec, TuneSpec):
        spec = load(spec)
    if start_from is not None:
        # given here, it wins over the spec's own start (a first guess from `smafmu identify`)
        extra = _read_ssv(Path(start_from))
        _check_start(extra, str(start_from))
        spec = dataclasses.replace(spec, start={**spec.start, **extra})
    prep = prepare(spec, dist)
    out = Path(out) if out else Path("results") / spec.name
    out.mkdir(parents=True, exist_ok=True)
    with _sweep._OutLock(out):
        journal = Journal(out, prep, fresh)
        session = journal.start_session("pending")
        ev = Evaluator(prep, journal, session, workers, scheduler, client, progress, on_candidate)
        search = Search(prep, ev)
        t0 = time.perf_counter()
        starts: dict[str, dict[str, Any]] = {}
        tuned: dict[str, dict[str, Any]] = {}
        interrupted = False
        try:
            shared = [p for p in prep.params if p.controllers is None]
            for n, c in enumerate(prep.controllers):
                mine = [p for p in prep.params if p.controllers is not None and c in p.controllers]
                params = (shared if n == 0 else []) + mine
                x = _start_point(prep, c, shared + mine)
                starts[c] = dict(x)
                # the start, measured first: the report's "before"; a later run's own start
                # has its own shared values, so it cannot be that run's result
                search.run_batch(c, "start", [dict(x)], eligible=(n == 0))
                if n > 0:
                    x.update({p.name: tuned[prep.controllers[0]][p.name] for p in shared})
                if not params:
                    search.run_batch(c, "shared values held", [dict(x)])
                    best = search.best.get(c)
                    tuned[c] = dict(best[1]) if best and best[0] is not None else dict(starts[c])
                    continue
                for m in spec.methods:
                    if m == "coordinate":
                        x = search.coordinate(c, x, params, spec.rounds)
                    else:
                        x = search.cmaes(c, x, params)
                best = search.best.get(c)
                # no feasible candidate: nothing is recommended (the report says so)
                tuned[c] = dict(best[1]) if best and best[0] is not None else dict(starts[c])
        except KeyboardInterrupt:
            interrupted = True
            raise
        finally:
            wall = time.perf_counter() - t0
            journal.d["sessions"][-1]["mode"] = ev.mode
            journal.end_session(
                wall_s=round(wall, 3),
                candidates_computed=ev.computed,
                candidates_reused=ev.reused,
                candidates_per_s=round(ev.computed / ev.compute_s, 3) if ev.compute_s > 0 and ev.computed else None,
                **({"interrupted": True} if interrupted else {}),
            )
            ev.close()
        before = {c: journal.rows[_candidate_id(c, starts[c])] for c in prep.controllers}
        after = {c: journal.rows[_candidate_id(c, tuned[c])] for c in prep.controllers}
        res = Result(out, prep, starts, tuned, before, after, search.path, search.judged, ev.computed, ev.reused, wall, ev.compute_s, ev.mode)
        _write_outputs(res)
        if report:
            _write_report(res)
        return res


# ---------------------------------------------------------------------------------------
# What a tuning writes


_fmt = _sweep._fmt  # a CSV cell, as the sweep writes them


def _g(v: Any) -> str:
    """A value for a table that people read."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "–" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def _xs_double(x: float) -> str:
    """An xs:double: repr's 17 digits, and INF, -INF, NaN as XML Schema spells them."""
    if math.isnan(x):
        return "NaN"
    if math.isinf(x):
        return "INF" if x > 0 else "-INF"
    return repr(x)


def write_ssv(path: Path, name: str, values: dict[str, Any], types: dict[str, str]) -> None:
    """An SSP 1.0 parameter set (.ssv) for the tuned component: its variables' names,
    Reals written with repr (17 significant digits: read back, the same double)."""
    from xml.sax.saxutils import quoteattr

    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        f'version="1.0" name={quoteattr(name)}>',
        "  <ssv:Parameters>",
    ]
    for k, v in values.items():
        t = types.get(k, "Real")
        if t == "Integer":
            body = f'<ssv:Integer value="{int(v)}"/>'
        elif t == "Boolean":
            body = f'<ssv:Boolean value="{str(bool(v)).lower()}"/>'
        else:
            body = f'<ssv:Real value="{_xs_double(float(v))}"/>'
        lines.append(f"    <ssv:Parameter name={quoteattr(k)}>{body}</ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    _sweep._write_atomic(path, "\n".join(lines).encode())


def _write_outputs(res: Result) -> None:
    import csv
    import io

    prep, out = res.prep, res.out
    # in the search's order (the journal's is the order of arrival from the workers), then
    # what the journal holds from other searches on the same files, by run and id
    journal = {r["id"]: r for r in read_candidates(out)}
    order = list(dict.fromkeys(s.candidate for s in res.path))
    rows = [journal[i] for i in order if i in journal]
    rows += sorted((r for i, r in journal.items() if i not in set(order)), key=lambda r: (r["controller"], r["id"]))
    seen: set[str] = set()
    cols = sorted({t.column for t in prep.terms} | {c.column for c in prep.constraints}, key=prep.columns.index)
    names = [p.name for p in prep.params]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["candidate", "controller", *names, "cost", "status", "why", *cols, "session"])
    for r in rows:
        if r["id"] in seen:
            continue
        seen.add(r["id"])
        cost, status, why = res.judged.get(r["id"]) or judge(prep, r)
        w.writerow(
            [r["id"], r["controller"], *[_fmt(r["values"].get(n)) for n in names], _fmt(cost), status, "; ".join(why),
             *[_fmt(r["metrics"].get(c)) for c in cols], r.get("session", "")]
        )
    _sweep._write_atomic(out / "candidates.csv", buf.getvalue().encode())
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["controller", "evaluation", "phase", "best_cost", "candidate", "cost", "status"])
    for s in res.path:
        jc, st, _ = res.judged[s.candidate]
        w.writerow([s.controller, s.evaluations, s.phase, _fmt(s.best), s.candidate, _fmt(jc), st])
    _sweep._write_atomic(out / "path.csv", buf.getvalue().encode())
    types = {**prep.var_types, **{p.name: p.type for p in prep.params}}
    for n, c in enumerate(prep.controllers):
        files = [out / f"tuned_{c}.ssv"] + ([out / "tuned.ssv"] if n == 0 else [])
        if not res.feasible(c):
            # a set that breaks a constraint is not a result: no file to apply by mistake
            for f in files:
                f.unlink(missing_ok=True)
            continue
        vals = {**prep.spec.start, **res.tuned[c]}
        for f in files:
            write_ssv(f, f"{prep.spec.name} {c}", vals, types)
    summary = {
        "spec": str(prep.spec.path),
        "component": prep.spec.component,
        "controllers": {
            c: {
                "start": res.start[c],
                "tuned": res.tuned[c],
                "cost_before": res.judged[res.before[c]["id"]][0],
                "cost_after": res.judged[res.after[c]["id"]][0],
                "status_before": res.judged[res.before[c]["id"]][1],
                "status_after": res.judged[res.after[c]["id"]][1],
                "why_before": res.judged[res.before[c]["id"]][2],
                "why_after": res.judged[res.after[c]["id"]][2],
                "metrics_before": res.before[c]["metrics"],
                "metrics_after": res.after[c]["metrics"],
                "candidate_before": res.before[c]["id"],
                "candidate_after": res.after[c]["id"],
                "evaluations": max((s.evaluations for s in res.path if s.controller == c), default=0),
                "feasible": res.feasible(c),
            }
            for c in prep.controllers
        },
        "computed": res.computed,
        "reused": res.reused,
        "wall_s": round(res.wall_s, 3),
        "passive_return": passive_return(res) if prep.spec.passive_return else None,
    }
    _sweep._write_atomic(out / "result.json", (json.dumps(summary, indent=1) + "\n").encode())


def passive_return(res: Result) -> list[dict[str, Any]]:
    """How fast the finger can come down at all: the wire only pulls, so on a down-step the
    finger returns on its spring against the damping, at best with the wire slack. For
    SmaFingerPlant (model reference §1.4, the slack wire applying no torque, inertia
    neglected: J0/(c r^2) is far below a second), c r^2 dθ/dt = -τ_l(θ): the time from each
    step's start down to its 2 % band, integrated numerically over θ."""
    prep = res.prep
    pr = prep.spec.passive_return
    assert pr is not None
    pl = pr["plant"]
    names = list(PASSIVE_NAMES)
    e = _sweep._experiments(prep.bundle)[0]
    try:
        _, rec = e.run(prep.controllers[0], record=[f"{pl}.{n}" for n in names], with_results=True)
    except _native.SimulationError as err:
        raise TuneError(f"passive_return: {pl} is not a SmaFingerPlant of the system: {err}") from None
    v = {n: float(rec[f"{pl}.{n}"][0]) for n in names}
    out = []
    for a_deg, b_deg in pr["steps"]:
        band = pr["band"] * (a_deg - b_deg)
        th = np.linspace(math.radians(b_deg + band), math.radians(a_deg), 4001)
        tau = ((v["F_l0"] + v["k_s"] * v["r_l"] * np.sin(th)) * v["r_l"] + v["load_mass"] * v["g"] * v["L_m"]) * np.cos(th)
        dt = v["c"] * v["r"] ** 2 / tau
        t = float(np.trapezoid(dt, th))
        out.append({
            "from_deg": a_deg, "to_deg": b_deg, "band_deg": band, "seconds": t,
            "rate_start_deg_s": math.degrees(1 / dt[-1]), "rate_end_deg_s": math.degrees(1 / dt[0]),
        })
    return out


def _display(unit: str) -> tuple[str, Callable[[np.ndarray], np.ndarray]]:
    if unit == "rad":
        return "deg", np.degrees
    if unit == "K":
        return "degC", lambda x: x - 273.15
    if unit == "Pa":
        return "MPa", lambda x: x / 1e6
    return unit, lambda x: x


def _plots(res: Result) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    prep, out = res.prep, res.out
    files = []
    fig, ax = plt.subplots(figsize=(8, 4))
    for n, c in enumerate(prep.controllers):
        colour = f"C{n}"
        pts = [(s.evaluations, s.best) for s in res.path if s.controller == c and s.best is not None]
        if pts:
            ax.step([p[0] for p in pts], [p[1] for p in pts], where="post", label=c, color=colour)
        cand = [(s.evaluations, float(res.judged[s.candidate][0] or 0.0)) for s in res.path
                if s.controller == c and res.judged[s.candidate][1] == "ok"]
        if cand:
            ax.plot([p[0] for p in cand], [p[1] for p in cand], ".", alpha=0.3, color=colour)
    ax.set_yscale("log")
    ax.set_xlabel("candidates evaluated")
    ax.set_ylabel("J (best feasible so far; dots: each feasible candidate)")
    ax.set_title(f"{prep.spec.title}: the cost's path")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend()
    else:
        ax.text(0.5, 0.5, "no feasible candidate", transform=ax.transAxes, ha="center")
    fig.tight_layout()
    fig.savefig(out / "cost_path.png", dpi=110)
    plt.close(fig)
    files.append("cost_path.png")
    if not prep.spec.plot:
        return files
    exps = _sweep._experiments(prep.bundle)
    sv0 = {f"{prep.spec.component}.{k}": v for k, v in prep.spec.start.items()}
    extra = list(prep.spec.plot) + ([prep.spec.plot_reference] if prep.spec.plot_reference else [])
    for i, e in enumerate(exps):
        sig = list(prep.spec.plot)
        fig, axes = plt.subplots(len(sig), 1, figsize=(9, 2.4 * len(sig)), sharex=True, squeeze=False)
        for c in prep.controllers:
            for label, vals, ls in ((res.start_label, res.start[c], ":"), ("tuned", res.tuned[c], "-")):
                sv = {**sv0, **{f"{prep.spec.component}.{k}": v for k, v in vals.items()}}
                try:
                    _, rec = e.run(c, start_values=sv, record=extra, with_results=True)
                except _native.SimulationError as err:
                    # a start an FMU refuses has no response to draw: the report says so
                    res.not_drawn.append(f"{prep.exp_ids[i]}, {c} {label}: {err}")
                    continue
                for k, s in enumerate(sig):
                    unit, conv = _display(prep.units.get(s, ""))
                    axes[k][0].plot(rec["time"], conv(np.asarray(rec[s], dtype=float)), ls, label=f"{c} {label}")
                    axes[k][0].set_ylabel(f"{s} [{unit}]" if unit else s)
                    if k == 0 and prep.spec.plot_reference and c == prep.controllers[0] and label == "tuned":
                        ru, rc = _display(prep.units.get(prep.spec.plot_reference, ""))
                        axes[0][0].plot(rec["time"], rc(np.asarray(rec[prep.spec.plot_reference], dtype=float)), "k-", lw=0.8, label="reference")
        axes[0][0].legend(fontsize=7, ncol=3)
        axes[-1][0].set_xlabel("t [s]")
        for a in axes[:, 0]:
            a.grid(True, alpha=0.3)
        fig.suptitle(f"{prep.exp_ids[i]}: {res.start_label} (dotted) and tuned (solid)")
        fig.tight_layout()
        name = f"before_after_{prep.exp_ids[i]}.png"
        fig.savefig(out / name, dpi=100)
        plt.close(fig)
        files.append(name)
    return files


def _write_report(res: Result) -> None:
    prep, spec = res.prep, res.prep.spec
    files = _plots(res)
    L = [f"# {spec.title}", ""]
    if spec.description:
        L += [spec.description, ""]
    L += [
        f"Tuning spec `{spec.path.name}`; experiments: {', '.join(f'`{p.name}`' for p in spec.experiments)}; "
        f"tuned component `{spec.component}`; runs tuned: {', '.join(prep.controllers)}. The search starts from "
        + ("the system's own values (the FMUs' defaults and the experiment files' settings)." if not spec.start else
           "the system's values with the spec's start: " + ", ".join(f"{k} = {_g(v)}" for k, v in spec.start.items()) + "."),
        "",
        "## The cost and the constraints",
        "",
        "J = Σ w·m/ref over these metric rows (a candidate is feasible when it ran without an error, "
        "broke no constraint and set no flag):",
        "",
        "| metric row | weight | ref | value when missing |",
        "|---|---|---|---|",
    ]
    L += [f"| {t.column} | {t.weight:g} | {t.ref:g} | {_g(t.missing)} |" for t in prep.terms]
    L += ["", "| constraint | min | max |", "|---|---|---|"]
    L += [f"| {c.column} | {_g(c.min)} | {_g(c.max)} |" for c in prep.constraints]
    L += [f"| {f} (a Boolean output) | – | never true |" for f in prep.flags]
    L += ["| every run ran (no refusal by an FMU or the master) | – | – |", ""]
    if prep.flag_note:
        L += [f"Note: {prep.flag_note}.", ""]
    meth = " then ".join(
        {"coordinate": f"coordinate descent over each parameter's grid (at most {spec.rounds} rounds)",
         "cmaes": f"CMA-ES over the Real parameters (population {spec.population}, σ0 = {spec.sigma:g} in [0, 1] "
                  f"coordinates, at most {spec.evaluations} candidates, seed {spec.seed})"}[m]
        for m in spec.methods
    )
    L += ["## The search", "", f"{meth}; each run's shared parameters are tuned on the first run ({prep.controllers[0]}), "
          "each run's own parameters on it with the shared ones held.", "",
          "| parameter | type | range | scale | grid | runs |", "|---|---|---|---|---|---|"]
    for p in prep.params:
        L.append(f"| {p.name} | {p.type} | [{p.lo:g}, {p.hi:g}] | {p.scale} | {', '.join(_g(v) for v in p.values())} | "
                 f"{', '.join(p.controllers) if p.controllers else 'all (shared)'} |")
    L.append("")
    for c in prep.controllers:
        b, a = res.before[c], res.after[c]
        jb, ja = res.judged[b["id"]], res.judged[a["id"]]
        n = max((s.evaluations for s in res.path if s.controller == c), default=0)
        sl = res.start_label
        L += [f"## {c}", "", f"{n} distinct candidates. J: {sl} {_g(jb[0])} ({jb[1]}), tuned {_g(ja[0])} ({ja[1]}).", ""]
        L += [f"| parameter | {sl} | tuned |", "|---|---|---|"]
        L += [f"| {k} | {_g(res.start[c].get(k))} | {_g(v)} |" for k, v in res.tuned[c].items()]
        L += ["", f"| metric row | {sl} | tuned |", "|---|---|---|"]
        for col in prep.columns:
            L.append(f"| {col} | {_g(b['metrics'].get(col))} | {_g(a['metrics'].get(col))} |")
        L += ["", f"{sl.capitalize()}: {'; '.join(jb[2]) or 'feasible'}.", ""]
        if res.feasible(c):
            L += [f"Tuned: feasible, every constraint holds; `tuned_{c}.ssv`.", ""]
        else:
            L += [f"**No feasible candidate was found for {c}**: no parameter set is written for it, and the "
                  f"table's \"tuned\" column repeats the {sl}. Widen the ranges, relax a constraint, or give "
                  "the search more candidates.", ""]
    if spec.passive_return:
        pr = passive_return(res)
        L += ["## The passive return limit", "",
              "The wire only pulls: on a down-step the finger comes back on its spring against the damping. With the "
              "wire slack (the fastest any controller can let it return), c·r²·dθ/dt = −τ_l(θ); the time to come "
              "down into the band:", "", "| step | band | time | rate at the start, at the band |", "|---|---|---|---|"]
        for x in pr:
            L.append(f"| {x['from_deg']:g} → {x['to_deg']:g} deg | {x['band_deg']:.3g} deg | {x['seconds']:.2f} s | "
                     f"{x['rate_start_deg_s']:.2f}, {x['rate_end_deg_s']:.2f} deg/s |")
        L.append("")
    rows = read_candidates(res.out)
    uniq = {r["id"]: r for r in rows}
    st = [res.judged[i][1] if i in res.judged else judge(prep, r)[1] for i, r in uniq.items()]
    L += ["## Candidates", "", f"{len(uniq)} evaluated in all: {st.count('ok')} feasible, {st.count('violated')} breaking a "
          f"constraint, {st.count('failed')} refused (by an FMU or the master; every one is in `candidates.csv` with why).", ""]
    failed = [(i, r) for i, r in uniq.items() if (res.judged.get(i) or judge(prep, r))[1] == "failed"][:5]
    if failed:
        L += ["Refused candidates (the first 5):", ""]
        L += [f"* `{i}` ({r['controller']}, {', '.join(f'{k} = {_g(v)}' for k, v in r['values'].items())}): {'; '.join(r['messages'])}" for i, r in failed]
        L.append("")
    L += ["## Files", "",
          "* `tuned.ssv` (the first run's set) and `tuned_<run>.ssv`: SSP parameter sets for the component "
          f"`{spec.component}`, to bind on it (`<ssd:ParameterBinding source=\"tuned.ssv\"/>`) or to apply as start values;",
          "* `candidates.csv`: every candidate, its cost, status and why; `path.csv`: the cost's path; "
          "`result.json`: the values and metrics before and after;",
          "* `candidates.jsonl`, `manifest.json`: the journal a resumed tuning reads (run the same command again).", ""]
    L += [f"![{f}]({f})" for f in files]
    L.append("")
    if res.not_drawn:
        L += ["Not drawn (the run was refused):", ""] + [f"* {x}" for x in res.not_drawn] + [""]
    sessions = json.loads((res.out / "manifest.json").read_text())["sessions"]
    L += ["## Sessions", "", "| session | mode | computed | reused | wall | candidates/s |", "|---|---|---|---|---|---|"]
    for s in sessions:
        L.append(f"| {s['session']} | {s.get('mode')} | {s.get('candidates_computed')} | {s.get('candidates_reused')} | "
                 f"{_g(s.get('wall_s'))} s{' (interrupted)' if s.get('interrupted') else ''} | {_g(s.get('candidates_per_s'))} |")
    L.append("")
    _sweep._write_atomic(res.out / "REPORT.md", "\n".join(L).encode())


# ---------------------------------------------------------------------------------------
# Command line


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m smafmu.tune",
        description="Tune a controller's parameters on your own system (coordinate descent, CMA-ES) on Dask.",
    )
    ap.add_argument("spec", type=Path, help="the tuning spec (TOML), e.g. packaging/tuning/heavy_finger.toml")
    ap.add_argument("--out", type=Path, help="output folder (default results/<name>)")
    ap.add_argument("--workers", type=int, help="LocalCluster size (default: one per core); 0: no Dask, this process")
    ap.add_argument("--scheduler", help="an existing Dask scheduler, tcp://HOST:PORT")
    ap.add_argument("--dist", type=Path, help="where the systems are (default: the spec's dist, else ./dist)")
    ap.add_argument("--fresh", action="store_true", help="discard the candidates of an earlier run in --out")
    ap.add_argument("--start-from", type=Path, metavar="SSV",
                    help="start from this parameter set (e.g. the first_guess.ssv of smafmu identify), over the spec's start")
    ap.add_argument("--no-progress", action="store_true", help="no progress line")
    a = ap.parse_args(argv)
    if a.workers is not None and a.workers < 0:
        ap.error(f"--workers {a.workers}: 0 or more")
    count = [0]

    def tick(_: dict[str, Any]) -> None:
        count[0] += 1
        if not a.no_progress and sys.stderr.isatty():
            print(f"\rsmafmu.tune: {count[0]} candidates computed", end="", file=sys.stderr, flush=True)

    try:
        res = run(a.spec, out=a.out, workers=a.workers, scheduler=a.scheduler, dist=a.dist, fresh=a.fresh,
                  progress=not a.no_progress, on_candidate=tick, start_from=a.start_from)
    except KeyboardInterrupt:
        print("\nsmafmu.tune: interrupted; the candidates computed are kept: run the same command again to resume",
              file=sys.stderr)
        return 130
    except (SpecError, TuneError, _sweep.SweepError) as e:
        print(f"smafmu.tune: {e}", file=sys.stderr)
        return 1
    if count[0] and not a.no_progress and sys.stderr.isatty():
        print(file=sys.stderr)
    for c in res.prep.controllers:
        jb, ja = res.judged[res.before[c]["id"]], res.judged[res.after[c]["id"]]
        if res.feasible(c):
            print(f"{c}: J {_g(jb[0])} ({jb[1]}) -> {_g(ja[0])} (ok); "
                  + ", ".join(f"{k} = {_g(v)}" for k, v in res.tuned[c].items()))
        else:
            print(f"{c}: no feasible candidate (the {res.start_label}: {jb[1]}); no parameter set written", file=sys.stderr)
    print(f"{res.computed} candidates computed, {res.reused} reused, {res.wall_s:.1f} s; {res.out}/REPORT.md")
    return 0 if all(res.feasible(c) for c in res.prep.controllers) else 3


if __name__ == "__main__":
    raise SystemExit(main())
