"""An independent Jacobi master on FMPy's FMU2Slave, for cross-checks of `smafmu run` and
`smafmu simulate`: it reads the same .ssp files (connections and the system-level
parameter set through fmpy.ssp.ssd) and the same experiment files (start values, stimuli
by sample index), initializes like the Rust master (connections settled in
initialization mode), then at every t_k reads every output, sets every input and steps
every FMU. Same operations on the same numbers, so the two masters must agree bit for
bit."""

from __future__ import annotations

import math
import tomllib

import numpy as np
from fmpy.ssp.ssd import read_ssd

from fmu import DIST, ROOT, TS, Fmu

EXPERIMENTS = ROOT / "packaging" / "experiments"
KINDS = {"ANFTSMC": 0, "ESMC": 1}


def rad(x):
    return x * (math.pi / 180.0)


TO_SI = {None: lambda x: x, "kg": lambda x: x, "A": lambda x: x, "deg": rad, "deg/s": rad, "deg/s2": rad,
         "deg/s3": rad, "degC": lambda x: x + 273.15, "g": lambda x: x / 1000.0}


def seconds(q):
    if isinstance(q, (int, float)):
        return float(q)
    x, _, u = q.partition(" ")
    return float(x) / (1000.0 if u.strip() == "ms" else 1.0)


def sample(q):
    return int(round(seconds(q) / TS))


def quantity(v):
    """A start value as (python value, unit)."""
    if isinstance(v, str):
        x, _, u = v.partition(" ")
        return float(x), u.strip() or None
    return v, None


def stimulus(spec):
    """k, t -> value in SI, with the Rust master's operations."""
    conv = TO_SI[spec.get("unit")]
    if "constant" in spec:
        c = float(spec["constant"])
        return lambda k, t: conv(c)
    if "steps" in spec:
        lv, every = [float(x) for x in spec["steps"]["levels"]], sample(spec["steps"]["every"])
        return lambda k, t: conv(lv[min(k // every, len(lv) - 1)])
    if "pulses" in spec:
        ps = [(sample(p["from"]), sample(p["to"]), float(p["value"])) for p in spec["pulses"]]

        def f(k, t):
            s = -0.0  # Rust's f64 Sum starts from -0.0
            for a, b, v in ps:
                if a <= k < b:
                    s += v
            return conv(s)
        return f
    if "sinusoid" in spec:
        s = spec["sinusoid"]
        a, off, w, d = float(s["amplitude"]), float(s["offset"]), 2.0 * math.pi / seconds(s["period"]), s.get("derivative", 0)
        forms = [lambda t: a * math.cos(w * t) + off, lambda t: -a * w * math.sin(w * t),
                 lambda t: -a * w * w * math.cos(w * t), lambda t: a * w * w * w * math.sin(w * t)]
        return lambda k, t: conv(forms[d](t))
    if "table" in spec:
        at, vals = [sample(x) for x in spec["table"]["at"]], [float(x) for x in spec["table"]["values"]]
        before = float(spec["table"].get("before", 0.0))

        def g(k, t):
            v = before
            for a, x in zip(at, vals):
                if a <= k:
                    v = x
            return conv(v)
        return g
    raise ValueError(f"unsupported stimulus {spec}")


class Master:
    """The components of an .ssp, instantiated through FMPy."""

    def __init__(self, ssp):
        self.ssd = read_ssd(str(ssp))
        from fmpy import extract
        self.dir = extract(str(ssp))
        self.comps = {}
        for c in self.ssd.system.elements:
            fmu = Fmu.get(f"{self.dir}/{c.source}")
            self.comps[c.name] = fmu.instance(c.name)
        self.links = [(c.startElement, c.startConnector, c.endElement, c.endConnector)
                      for c in self.ssd.system.connections]
        pb = self.ssd.system.parameterBindings
        self.params = [(p.name, p.value) for p in pb[0].parameterValues[0].parameters] if pb else []

    def var(self, comp, name):
        return self.comps[comp].fmu.vars[name]

    def set_value(self, comp, name, value, unit=None):
        v = self.var(comp, name)
        inst = self.comps[comp]
        if v.type == "Real":
            inst.s.setReal([v.valueReference], [TO_SI[unit](float(value))])
        elif v.type == "Integer":
            inst.s.setInteger([v.valueReference], [int(value)])
        else:
            inst.s.setBoolean([v.valueReference], [bool(value)])

    def get_value(self, comp, name):
        v = self.var(comp, name)
        s = self.comps[comp].s
        if v.type == "Real":
            return s.getReal([v.valueReference])[0]
        if v.type == "Integer":
            return s.getInteger([v.valueReference])[0]
        return bool(s.getBoolean([v.valueReference])[0])

    def run(self, stop, start=(), stimuli=(), record=()):
        """start: (comp.var, value, unit); stimuli: (comp.var, f(k, t)); record: comp.var."""
        for inst in self.comps.values():
            inst.s.setupExperiment(startTime=0.0)
            inst.s.enterInitializationMode()
        for name, value in self.params:
            c, v = name.split(".", 1)
            t = self.var(c, v).type
            self.set_value(c, v, {"Real": float, "Integer": int}.get(t, lambda x: x in ("true", True))(value))
        for path, value, unit in start:
            c, v = path.split(".", 1)
            targets = [n for n in self.comps if n == c or (c.endswith("*") and n.startswith(c[:-1]))]
            for n in targets:
                self.set_value(n, v, value, unit)
        stims = [(p.split(".", 1), f) for p, f in stimuli]
        for (c, v), f in stims:
            self.set_value(c, v, f(0, 0.0))
        last = {}
        for _ in range(len(self.comps) + 2):  # settle the connections in initialization mode
            changed = False
            for a, av, b, bv in self.links:
                x = self.get_value(a, av)
                if last.get((b, bv)) != x or (b, bv) not in last:
                    last[(b, bv)] = x
                    self.set_value(b, bv, x)
                    changed = True
            if not changed:
                break
        for inst in self.comps.values():
            inst.s.exitInitializationMode()
        n = int(round(stop / TS))
        cols = {r: np.empty(n + 1) for r in record}
        rec = [(r, *r.split(".", 1)) for r in record]
        for k in range(n + 1):
            t = k * TS
            values = [(b, bv, self.get_value(a, av)) for a, av, b, bv in self.links]
            for b, bv, x in values:
                self.set_value(b, bv, x)
            for (c, v), f in stims:
                self.set_value(c, v, f(k, t))
            for r, c, v in rec:
                cols[r][k] = float(self.get_value(c, v))
            if k == n:
                break
            for inst in self.comps.values():
                inst.s.doStep(t, TS)
        for inst in self.comps.values():
            inst.free()
        return cols


def load_experiment(name, group="finger"):
    return tomllib.loads((EXPERIMENTS / group / f"{name}.toml").read_text())


def run_experiment(name, controller, record, group="finger"):
    """One run of an experiment file with one controller kind, recorded at k = 0..N."""
    sc = load_experiment(name, group)
    m = Master(DIST / sc["system"])
    start = [(k, *quantity(v)) for k, v in sc.get("start", {}).items()]
    start.append(("controller.kind", KINDS[controller], None))
    stimuli = [(s["target"], stimulus(s)) for s in sc.get("stimulus", [])]
    return m.run(seconds(sc["duration"]), start, stimuli, record)
