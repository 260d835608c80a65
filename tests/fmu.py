"""Thin helpers over FMPy's FMI 2.0 API for the tests and the Python master.

Values are looked up by name in each FMU's modelDescription (never by hard-coded
value reference). `Instance.raw` calls an FMI function and returns its status
instead of raising, for tests of refused calls.
"""

from __future__ import annotations

import itertools
import math
import os
import pathlib
import weakref
from ctypes import byref, c_double, c_int, c_uint, c_void_p

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    printLogMessage,
)
from fmpy.logging import addLoggerProxy

ROOT = pathlib.Path(__file__).resolve().parents[1]
DIST = pathlib.Path(os.environ.get("SMAFMU_DIST", ROOT / "dist"))
PLANT = DIST / "SmaFingerPlant.fmu"
CONTROLLER = DIST / "AnftsmcController.fmu"
# Every FMU the project ships: the generic tests (validation, conformance, state) run on
# each, present and future.
ALL_FMUS = sorted(DIST.glob("*.fmu"))
TS = 0.005

OK, WARNING, DISCARD, ERROR, FATAL = range(5)


class Fmu:
    """An extracted FMU and its variables by name."""

    _cache: dict[pathlib.Path, "Fmu"] = {}

    def __init__(self, path: pathlib.Path):
        self.path = pathlib.Path(path)
        self.md = read_model_description(str(self.path))
        self.dir = extract(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}

    @classmethod
    def get(cls, path) -> "Fmu":
        path = pathlib.Path(path)
        if path not in cls._cache:
            cls._cache[path] = Fmu(path)
        return cls._cache[path]

    def instance(self, name="inst", logging_on=False, categories=None) -> "Instance":
        return Instance(self, name, logging_on, categories)


# FMPy's logger proxy (its logging library runs the message through vsnprintf, as a C
# host does) forwards to ONE Python logger per process, the one of the last
# addLoggerProxy call. So every Instance registers this one dispatcher, which lives as long
# as the process, and tells the instances apart by their componentEnvironment; a message
# of an instance FMPy made itself (simulate_fmu) goes to FMPy's own printer. A logger per
# Instance sent every message to the newest instance, and once that one was collected,
# the next message called freed memory.
_LIVE: "weakref.WeakValueDictionary[int, Instance]" = weakref.WeakValueDictionary()
_NEXT_ENV = itertools.count(1)


def _dispatch(env, name, status, category, message):
    inst = _LIVE.get(env or 0)
    if inst is not None:
        inst._logger(env, name, status, category, message)
    else:
        printLogMessage(env, name, status, category, message)


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)


class Instance:
    """One FMU instance with a logger that records every message."""

    def __init__(self, fmu: Fmu, name: str, logging_on: bool, categories):
        self.fmu = fmu
        self.log: list[tuple[int, str, str]] = []
        env = next(_NEXT_ENV)
        _LIVE[env] = self
        cb = fmi2CallbackFunctions()
        cb.logger = _DISPATCH
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        cb.componentEnvironment = env
        addLoggerProxy(byref(cb))  # formats the printf-style message in C
        self._cb = cb
        self.s = FMU2Slave(
            guid=fmu.md.guid,
            unzipDirectory=fmu.dir,
            modelIdentifier=fmu.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.s.instantiate(callbacks=cb, loggingOn=logging_on)
        if categories is not None:
            self.s.setDebugLogging(True, categories)
        self.t0 = 0.0
        self.t = 0.0
        self.k = 0

    _logger_hook = None

    def _logger(self, env, name, status, category, message):
        self.log.append((status, (category or b"").decode(), (message or b"").decode("utf-8", "replace")))
        if self._logger_hook is not None:  # raw bytes, for tests of the message path itself
            self._logger_hook((name, message))

    def messages(self, status=None) -> str:
        return "\n".join(m for s, _, m in self.log if status is None or s == status)

    # --- values by name ---------------------------------------------------------
    def vr(self, name):
        return self.fmu.vars[name].valueReference

    def set(self, **values):
        for name, v in values.items():
            t = self.fmu.vars[name].type
            if t == "Real":
                self.s.setReal([self.vr(name)], [float(v)])
            elif t == "Integer":
                self.s.setInteger([self.vr(name)], [int(v)])
            else:
                self.s.setBoolean([self.vr(name)], [bool(v)])

    def get(self, *names):
        out = []
        for name in names:
            t = self.fmu.vars[name].type
            if t == "Real":
                out.append(self.s.getReal([self.vr(name)])[0])
            elif t == "Integer":
                out.append(self.s.getInteger([self.vr(name)])[0])
            else:
                out.append(self.s.getBoolean([self.vr(name)])[0])
        return out[0] if len(out) == 1 else out

    def get_reals(self, names):
        return self.s.getReal([self.vr(n) for n in names])

    # --- lifecycle ----------------------------------------------------------------
    def init(self, start=0.0, **params):
        self.s.setupExperiment(startTime=start)
        self.s.enterInitializationMode()
        self.set(**params)
        self.s.exitInitializationMode()
        self.t0 = start
        self.t = start
        self.k = 0
        return self

    def step(self, h=TS):
        """One fmi2DoStep of h from the current time; time is start + k·h, counted from the
        last change of h (as the FMUs count it), never a running sum."""
        if h != getattr(self, "_h", h):
            self.t0, self.k = self.t, 0
        self._h = h
        self.s.doStep(self.t, h)
        self.k += 1
        self.t = self.t0 + self.k * h

    def raw(self, fname, *args) -> int:
        """Call an FMI function by name and return its status (no exception). Functions
        FMPy does not bind for a slave (the Model Exchange ones) come from the library."""
        f = self.s._functions.get(fname)
        if f is None:
            f = getattr(self.s.dll, fname)
            f.restype = c_int
            return f(c_void_p(self.s.component), *args)
        return f(self.s.component, *args)

    def raw_set_real(self, name, value) -> int:
        vr = (c_uint * 1)(self.vr(name))
        v = (c_double * 1)(value)
        return self.raw("fmi2SetReal", vr, 1, v)

    def raw_do_step(self, t, h) -> int:
        return self.raw("fmi2DoStep", t, h, 1)

    def free(self):
        self.s.freeInstance()


# The same operations as Rust's f64::to_degrees / to_radians, so that this master and the
# Rust runner hand the FMUs bit-identical numbers.
def deg(x):
    return x * (180.0 / math.pi)


def rad(x):
    return x * (math.pi / 180.0)
