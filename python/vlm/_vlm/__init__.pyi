# Stubs of the extension module vlm._vlm (crates/vlm-py/src/).
# A package of stubs (not one _vlm.pyi) so that the submodule vlm._vlm.saturation has
# its own stub file; the compiled _vlm.*.so beside this folder is what Python imports.
# Checked against the built module by `python -m mypy.stubtest` (make test).

import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Literal, TypedDict, final

import numpy as np
import numpy.typing as npt

from . import saturation as saturation

# pyo3's `PyModule::add` (and add_class / add_function) lists every name it adds in `__all__`.
__all__ = [
    "__version__",
    "VlmError",
    "ScenarioError",
    "SimulationError",
    "Scenario",
    "Run",
    "Simulation",
    "ChannelModel",
    "PeriodMap",
    "simulate",
    "sweep",
    "required_heater_power",
    "nozzle",
    "attitude_matrices",
    "characterize_json",
    "_cli_main",
    "_sample_parts",
    "saturation",
]

__version__: str

_FloatArray = npt.NDArray[np.float64]

class VlmError(Exception):
    """Base class of every error raised by vlm."""

class ScenarioError(VlmError):
    """A scenario or parameter set is invalid (unknown field, value out of range)."""

    field: str | None
    value: str | None
    allowed: str | None

class SimulationError(VlmError):
    """A simulation could not be carried out (integrator failure, non-finite state)."""

    time_s: float | None
    component: str | None

@final
class Scenario:
    @staticmethod
    def paper() -> Scenario: ...
    @staticmethod
    def builtin(name: str) -> Scenario: ...
    @staticmethod
    def builtin_names() -> list[str]: ...
    @staticmethod
    def from_json(text: str) -> Scenario: ...
    @staticmethod
    def from_file(path: str | os.PathLike[str]) -> Scenario: ...
    def to_json(self) -> str: ...
    def with_overrides(self, overrides: Mapping[str, Any]) -> Scenario: ...
    def get(self, path: str) -> Any: ...
    def warnings(self) -> list[str]: ...
    @property
    def name(self) -> str: ...
    @property
    def duration_s(self) -> float: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...

@final
class Run:
    @property
    def t(self) -> _FloatArray: ...
    @property
    def signals(self) -> dict[str, _FloatArray]: ...
    @property
    def summary(self) -> dict[str, Any]: ...
    @property
    def scenario(self) -> Scenario: ...
    @property
    def events(self) -> list[tuple[float, str]]: ...
    # A pandas.DataFrame (pandas is an optional dependency).
    def to_pandas(self) -> Any: ...
    def describe(self, name: str) -> str: ...
    def __len__(self) -> int: ...

@final
class Simulation:
    def __new__(
        cls,
        scenario: Scenario,
        *,
        log_rate_hz: float | None = 100.0,
        log: str | os.PathLike[str] | None = None,
        log_encoding: Literal["protobuf", "json"] = "protobuf",
        log_precision: Literal["auto", "single", "double"] = "auto",
    ) -> Simulation: ...
    def step(self) -> None: ...
    def advance_to(self, t_s: float) -> None: ...
    def command(self, kind: str | Mapping[str, Any], /, **fields: Any) -> None: ...
    @property
    def time_s(self) -> float: ...
    @property
    def finished(self) -> bool: ...
    @property
    def period_s(self) -> float: ...
    @property
    def state(self) -> dict[str, float]: ...
    @property
    def sample(self) -> dict[str, float] | None: ...
    def summary(self) -> dict[str, Any]: ...
    def to_run(self) -> Run: ...
    def close(self) -> None: ...
    @property
    def log_note(self) -> str | None: ...
    def __enter__(self) -> Simulation: ...
    def __exit__(self, kind: object, value: object, tb: object, /) -> None: ...

class _ChannelOutputs(TypedDict):
    valve_mass_flow_kg_s: float
    nozzle_mass_flow_kg_s: float
    thrust_n: float
    chamber_pressure_pa: float

class _ChannelIntegration(TypedDict):
    y: _FloatArray
    valve_mass_kg: float
    expelled_mass_kg: float
    impulse_n_s: float
    steps: int
    rhs_evaluations: int

@final
class ChannelModel:
    def __new__(cls, scenario: Scenario, thruster: int = 0) -> ChannelModel: ...
    @property
    def state_names(self) -> list[str]: ...
    def initial_state(self, chip_temperature_k: float | None = None) -> _FloatArray: ...
    def rhs(
        self, t: float, y: _FloatArray | Sequence[float], voltage_v: float, tank_pressure_pa: float
    ) -> _FloatArray: ...
    def outputs(
        self, y: _FloatArray | Sequence[float], voltage_v: float, tank_pressure_pa: float
    ) -> _ChannelOutputs: ...
    def integrate(
        self,
        t_end_s: float,
        voltage_v: float,
        tank_pressure_pa: float,
        *,
        y0: _FloatArray | Sequence[float] | None = None,
        rtol: float = 1e-10,
        atol_scale: float = 1e-3,
    ) -> _ChannelIntegration: ...

def simulate(scenario: Scenario, *, log_rate_hz: float | None = 100.0) -> Run: ...
# threads: worker threads, an int >= 1 (ValueError below 1, TypeError for a bool or a
# non-int) or None for one per CPU; clamped to the number of runs and to 4 per CPU
# (the CPUs this process may use, std::thread::available_parallelism). Results do not
# depend on it. progress: called as progress(done, failed) while the runs go and at the end
# (vlm.sweep, python/vlm/_sweep.py, builds its progress bar and its chunks on this one).
def sweep(
    scenario: Scenario,
    overrides: Mapping[str, Sequence[Any] | npt.NDArray[Any]],
    *,
    threads: int | None = None,
    window_start_s: float | None = None,
    progress: Callable[[int, int], object] | None = None,
    signals: Sequence[str] | None = None,
    log_rate_hz: float | None = None,
) -> dict[str, npt.NDArray[Any]]: ...

class _HeaterPower(TypedDict):
    liquid_w: float
    latent_w: float
    superheat_w: float
    propellant_w: float
    loss_w: float
    total_w: float

def required_heater_power(
    mass_flow_kg_s: float,
    pressure_pa: float,
    inlet_temperature_k: float,
    loss_w: float = 0.0,
    exit_temperature_k: float | None = None,
) -> _HeaterPower: ...

class _NozzleOutput(TypedDict):
    mass_flow_kg_s: float
    thrust_n: float
    specific_impulse_s: float
    chamber_temperature_k: float

def nozzle(scenario: Scenario, chamber_pressure_pa: float, thruster: int = 0) -> _NozzleOutput: ...

class _PeriodOutcome(TypedDict):
    state: _FloatArray
    mean_thrust_n: float
    mean_valve_mass_flow_kg_s: float
    mean_nozzle_mass_flow_kg_s: float
    mean_chamber_pressure_pa: float
    mean_chip_temperature_k: float
    mean_heater_power_w: float
    events: int

class _Sampled(TypedDict):
    thrust_n: float
    chamber_pressure_pa: float

@final
class PeriodMap:
    def __new__(
        cls,
        scenario: Scenario,
        thruster: int = 0,
        *,
        rtol: float | None = None,
        atol_scale: float | None = None,
    ) -> PeriodMap: ...
    @property
    def state_names(self) -> list[str]: ...
    @property
    def period_s(self) -> float: ...
    @property
    def tank_pressure_pa(self) -> float: ...
    @property
    def supply_voltage_v(self) -> float: ...
    def initial_state(self) -> _FloatArray: ...
    def sampled(
        self, x: _FloatArray | Sequence[float], tank_pressure_pa: float | None = None
    ) -> _Sampled: ...
    def advance(
        self,
        x: _FloatArray | Sequence[float],
        duty: float,
        heater_power_w: float | None = None,
        tank_pressure_pa: float | None = None,
    ) -> _PeriodOutcome: ...

class _AttitudeMatrices(TypedDict):
    inertia_kg_m2: list[list[float]]
    torque_matrix_m: list[list[float]]

def attitude_matrices(scenario: Scenario) -> _AttitudeMatrices: ...
def characterize_json(
    scenario: Scenario,
    thruster: int = 0,
    tank_pressures_pa: Sequence[float] | None = None,
    on_times_s: Sequence[float] | None = None,
    duties: Sequence[float] | None = None,
    rtol: float | None = None,
) -> str: ...
def _cli_main(argv: Sequence[str]) -> int: ...
def _sample_parts() -> dict[str, list[tuple[str, int, str]]]: ...
