"""Type stubs of the extension module (python/src/lib.rs)."""

import os
import pathlib
from typing import Any, Literal, Mapping, Sequence, TypedDict, overload

import numpy as np
import numpy.typing as npt

__version__: str

StrPath = str | os.PathLike[str]
#: A start value: bool, int, float, "<number> <unit>" ("5 deg", "24 degC", "50 g") or (number, unit).
StartValue = bool | int | float | str | tuple[float, str]
#: A time: seconds, or "500 ms" / "2 s".
Time = float | str

class Steps(TypedDict):
    levels: Sequence[float]
    every: Time

class Pulse(TypedDict):
    # "from" is a keyword: write {"from": 1.0, "to": 2.0, "value": 0.05}
    to: Time
    value: float

class Sinusoid(TypedDict, total=False):
    amplitude: float
    offset: float
    period: Time
    derivative: int

class Table(TypedDict, total=False):
    at: Sequence[Time]
    values: Sequence[float]
    before: float

class StimulusSpec(TypedDict, total=False):
    unit: str
    constant: float
    steps: Steps
    pulses: Sequence[Mapping[str, Time | float] | tuple[Time, Time, float]]
    sinusoid: Sinusoid
    table: Table
    samples: Sequence[float] | npt.NDArray[np.float64]

Stimulus = float | StimulusSpec
Recording = dict[str, npt.NDArray[np.float64]]

class Info(TypedDict):
    units: dict[str, tuple[str | None, str | None]]
    warnings: list[str]
    components: list[dict[str, Any]]
    base_step: float

class MetricRow(TypedDict):
    run: str
    name: str
    unit: str
    value: float | None
    informative: bool

class SimulationError(RuntimeError):
    """The master or an FMU refused: the message says what and where."""

class System:
    """A system (.ssp, folder with SystemStructure.ssd, .ssd, or one .fmu) loaded once for many runs."""

    def __init__(self, path: StrPath, *, work: StrPath | None = None) -> None: ...
    @overload
    def simulate(
        self,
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
        self,
        stop_time: float | None = None,
        *,
        step: float | None = None,
        start_values: Mapping[str, StartValue] | None = None,
        stimuli: Mapping[str, Stimulus] | None = None,
        record: Sequence[str] | str | None = None,
        component_steps: Mapping[str, float] | None = None,
        with_info: Literal[True],
    ) -> tuple[Recording, Info]: ...
    @property
    def name(self) -> str: ...
    @property
    def components(self) -> list[str]: ...
    @property
    def base_step(self) -> float | None: ...
    @property
    def start_time(self) -> float: ...
    @property
    def stop_time(self) -> float | None: ...
    @property
    def path(self) -> pathlib.Path: ...
    def components_of(self, model: str) -> list[str]: ...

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

class Experiment:
    """An experiment file (smafmu run's format) with its system loaded once."""

    def __init__(
        self,
        path: StrPath,
        *,
        dist: StrPath | None = None,
        system: StrPath | None = None,
        work: StrPath | None = None,
    ) -> None: ...
    @overload
    def run(
        self,
        controller: str | None = None,
        *,
        start_values: Mapping[str, StartValue] | None = None,
        stimuli: Mapping[str, Stimulus] | None = None,
        record: Sequence[str] | str | None = None,
        with_results: Literal[False] = False,
    ) -> list[MetricRow]: ...
    @overload
    def run(
        self,
        controller: str | None = None,
        *,
        start_values: Mapping[str, StartValue] | None = None,
        stimuli: Mapping[str, Stimulus] | None = None,
        record: Sequence[str] | str | None = None,
        with_results: Literal[True],
    ) -> tuple[list[MetricRow], Recording]: ...
    @property
    def id(self) -> str: ...
    @property
    def title(self) -> str: ...
    @property
    def path(self) -> pathlib.Path: ...
    @property
    def system(self) -> pathlib.Path: ...
    @property
    def duration(self) -> float: ...
    @property
    def runs(self) -> list[str]: ...
    @property
    def metrics(self) -> list[str]: ...

def run_experiment(
    path: StrPath,
    *,
    start_values: Mapping[str, StartValue] | None = None,
    controller: str | None = None,
    stimuli: Mapping[str, Stimulus] | None = None,
    dist: StrPath | None = None,
) -> list[MetricRow]: ...
