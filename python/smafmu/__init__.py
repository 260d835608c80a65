"""The SMA finger and hand co-simulation master, in Python.

Every run goes through the project's Rust master (the ``cosim`` crate, the same code as
``smafmu simulate`` and ``smafmu run``), in this process, with the GIL released while it
runs:

* :func:`simulate` runs an SSP system once and returns ``{"time": ..., "component.variable":
  ...}``, one numpy array each, one value per sample k = 0..N.
* :class:`System` loads a system once (FMUs unpacked, libraries loaded, instances made) and
  resets it between runs; each run is bit for bit a fresh one.
* :class:`Experiment` and :func:`run_experiment` run an experiment file's runs with extra
  start values and return its metric rows, computed in Rust as in ``smafmu run``.
* :mod:`smafmu.sweep` runs grids and seeded Monte-Carlo studies of experiment files on Dask.

Errors of the master and of the FMUs raise :class:`SimulationError` (a RuntimeError) with
their message; malformed arguments raise ValueError or TypeError.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Literal, Mapping, Sequence, overload

from . import _native
from ._native import (
    Experiment,
    SimulationError,
    System,
    __version__,
    run_experiment,
)

if TYPE_CHECKING:
    from ._native import Info, Recording, StartValue, Stimulus, StrPath


@overload
def simulate(
    system: StrPath | System,
    stop_time: float | None = None,
    *,
    step: float | None = None,
    start_values: Mapping[str, StartValue] | None = None,
    stimuli: Mapping[str, Stimulus] | None = None,
    record: Sequence[str] | str | None = None,
    component_steps: Mapping[str, float] | None = None,
    with_info: Literal[False] = False,
) -> Recording: ...
@overload
def simulate(
    system: StrPath | System,
    stop_time: float | None = None,
    *,
    step: float | None = None,
    start_values: Mapping[str, StartValue] | None = None,
    stimuli: Mapping[str, Stimulus] | None = None,
    record: Sequence[str] | str | None = None,
    component_steps: Mapping[str, float] | None = None,
    with_info: Literal[True],
) -> tuple[Recording, Info]: ...
def simulate(
    system: StrPath | System,
    stop_time: float | None = None,
    *,
    step: float | None = None,
    start_values: Mapping[str, StartValue] | None = None,
    stimuli: Mapping[str, Stimulus] | None = None,
    record: Sequence[str] | str | None = None,
    component_steps: Mapping[str, float] | None = None,
    with_info: bool = False,
) -> Recording | tuple[Recording, Info]:
    """Run a system once and return its recording.

    ``simulate(system, stop_time=None, *, step=None, start_values=None, stimuli=None,
    record=None, component_steps=None, with_info=False)``; ``System(path).simulate(...)``
    takes the same arguments but the system, and reuses the loaded system.

    Arguments:

    * ``system``: an ``.ssp`` archive, a folder with ``SystemStructure.ssd``, an ``.ssd``
      file or one ``.fmu`` (a system of one component named after the file), as a path;
      or a :class:`System` (loaded once, reset between runs).
    * ``stop_time``: end time in s (default: the system's DefaultExperiment stop time).
    * ``step``: the base communication step in s (default: the system's OSP base step).
    * ``start_values``: ``{"component.variable": value}``, set before initialization,
      after the system's own bindings; ``*`` in the name matches several
      (``"plant_*.Ta"``). A value is a bool (for Boolean variables: ``True``/``False``), an
      int, a float in the variable's SI unit (K, rad,
      kg: a bare ``22`` for ``plant.Ta`` would mean 22 K, not 22 degC, and is refused: every
      temperature parameter's minimum is 173.15 K), a string ``"<number> <unit>"`` (``"24 degC"``,
      ``"5 deg"``, ``"50 g"``) or a tuple ``(number, "unit")``.
    * ``stimuli``: ``{"component.input": stimulus}``, an input driven over time: a number
      (a constant), or a dict with an optional ``"unit"`` and one shape: ``constant``,
      ``steps`` (``{"levels": [...], "every": s}``), ``pulses`` (``[{"from": s, "to": s,
      "value": x}]``), ``sinusoid`` (``amplitude``, ``offset``, ``period``,
      ``derivative``), ``table`` (``at``, ``values``, ``before``) or ``samples`` (one value
      per base step). Times are seconds or strings such as ``"500 ms"``.
    * ``record``: the variables to record, a pattern or a list of them (``*`` allowed;
      default: every output of every component).
    * ``component_steps``: ``{"component pattern": s}``, a component's own communication
      step, a whole multiple of the base step (default: the system's step hints).
    * ``with_info``: also return a dict of ``units`` (per column: unit, display unit),
      ``warnings``, ``components`` (name, model, guid, step) and ``base_step``.

    Returns ``{"time": array, "component.variable": array, ...}``: one numpy float64
    array per column, one value per base step k = 0..N at t_k, in SI units (rad, K, A,
    N.m), Booleans as 0/1; with ``with_info``, ``(recording, info)``.

    Raises :class:`SimulationError` (a RuntimeError) when the master or an FMU refuses
    (the message names the variable), ValueError or TypeError for malformed arguments.

    Example::

        import smafmu

        r = smafmu.simulate(
            "dist/SmaFingerLoop.ssp",
            10.0,
            start_values={"controller.theta_ref": "25 deg", "plant.Ta": "24 degC",
                          "controller.use_prefilter": False},
            record=["plant.theta", "plant.T_wire"],
        )
        r["time"][-1], r["plant.theta"][-1]   # 10.0 s, the angle in rad

        loop = smafmu.System("dist/SmaFingerLoop.ssp")   # load once, run many times
        for kind in (0, 1):
            r = loop.simulate(10.0, start_values={"controller.kind": kind})
    """
    # a thin Python function only for its docstring (help(smafmu.simulate)): a native
    # function's text comes from its Rust doc comment; arguments and errors are the native's
    kw: dict[str, Any] = dict(step=step, start_values=start_values, stimuli=stimuli, record=record,
                              component_steps=component_steps)
    if with_info:
        return _native.simulate(system, stop_time, with_info=True, **kw)
    return _native.simulate(system, stop_time, **kw)


__all__ = [
    "Experiment",
    "SimulationError",
    "System",
    "__version__",
    "run_experiment",
    "simulate",
]
