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

from ._native import (
    Experiment,
    SimulationError,
    System,
    __version__,
    run_experiment,
    simulate,
)

__all__ = [
    "Experiment",
    "SimulationError",
    "System",
    "__version__",
    "run_experiment",
    "simulate",
]
