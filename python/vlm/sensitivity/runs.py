"""The runs of the sensitivity analysis: the reference scenario, one :func:`vlm.sweep` per
study (the reference and every min/max combination), and the statistics of each output."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from vlm._vlm import Scenario, sweep
from vlm.sensitivity import sampling
from vlm.sensitivity.sampling import FloatArray, Output, Parameter, full_factorial
from vlm.sensitivity.statistics import WorstCase, rank_correlation, worst_case

__all__ = ["HOLDING_TOLERANCE", "Analysis", "Study", "analyze", "reference_scenario", "run_study"]

# A run "holds the command" when its thrust over the last second is within this fraction of
# the reference run's.
HOLDING_TOLERANCE = 0.01


def reference_scenario(
    duration_s: float = 3.0, thrust_n: float = 1.0e-3, exhaust_temperature: str = "flow_consistent"
) -> Scenario:
    """The reference run: every Table I parameter at its reference value.

    Channel 0 holds ``thrust_n`` under its closed valve loop for ``duration_s``; the other
    thrusters are off. The heater power is constant, the power that holds the chip at its
    initial temperature with the reference tau and K (see the module documentation).
    ``exhaust_temperature`` is ``thruster.exhaust_temperature``: which chamber temperature
    the exhaust velocity uses (``"flow_consistent"``, the default, or ``"saturation"``, the
    paper's literal reading; docs/model.md section 2).
    """
    every = sampling.THRUSTER_PARAMETERS + sampling.VALVE_PARAMETERS
    refs: dict[str, Any] = {p.path: p.reference for p in every}
    base = Scenario.paper().with_overrides(
        {
            "name": "sensitivity",
            "duration_s": duration_s,
            "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [thrust_n, 0.0, 0.0, 0.0]}],
            "thruster.exhaust_temperature": exhaust_temperature,
            **refs,
        }
    )
    chip_k = float(base.get("initial.chip_temperature_k"))
    ambient_k = float(base.get("thruster.heater.ambient_temperature_k"))
    tau = float(base.get("thruster.heater.time_constant_s"))
    gain = float(base.get("thruster.heater.gain_k_w_s"))
    power_w = (chip_k - ambient_k) / (gain * tau)
    return base.with_overrides({"heater_drive": {"mode": "constant_power", "power_w": power_w}})


@dataclass
class Study:
    """One model's analysis: the design, the outputs, the correlations, the worst cases."""

    name: str
    parameters: tuple[Parameter, ...]
    outputs: tuple[Output, ...]
    design: FloatArray
    reference: dict[str, float]
    values: dict[str, FloatArray]
    errors: list[str]
    wall_time_s: float
    relative_change: dict[str, FloatArray] = field(default_factory=dict)
    correlation: dict[str, dict[str, float]] = field(default_factory=dict)
    worst_case: dict[str, WorstCase] = field(default_factory=dict)
    # The same, over the runs that hold the thrust command (when thrust is an output).
    holding: npt.NDArray[np.bool_] | None = None
    worst_case_holding: dict[str, WorstCase] = field(default_factory=dict)

    @property
    def failed(self) -> int:
        """Runs that failed (their outputs are NaN and left out of the statistics)."""
        return sum(1 for e in self.errors if e)

    @property
    def not_holding(self) -> int:
        """Runs whose thrust over the last second is off the reference by more than
        ``HOLDING_TOLERANCE`` (0 if thrust is not an output)."""
        return 0 if self.holding is None else int(np.count_nonzero(~self.holding))


def run_study(
    name: str,
    parameters: Sequence[Parameter],
    outputs: Sequence[Output],
    *,
    scenario: Scenario | None = None,
    window_start_s: float | None = None,
    threads: int | None = None,
    method: str = "auto",
) -> Study:
    """Runs the reference and every min/max combination of ``parameters`` in one sweep.

    ``scenario`` is the reference run (default :func:`reference_scenario`); the window
    outputs are means from ``window_start_s`` (default: the last second) to the end of
    each run. Run ``i`` of the study is row ``i`` of :func:`full_factorial`.
    """
    params = tuple(parameters)
    base = scenario if scenario is not None else reference_scenario()
    start = window_start_s if window_start_s is not None else max(0.0, base.duration_s - 1.0)
    design = full_factorial(params)
    reference_row = np.array([[p.reference for p in params]], dtype=np.float64)
    rows = np.vstack([reference_row, design])
    overrides = {p.path: rows[:, j] for j, p in enumerate(params)}
    t0 = time.perf_counter()
    result = sweep(base, overrides, threads=threads, window_start_s=start)
    wall = time.perf_counter() - t0
    errors = [str(e) for e in result["error"]]
    if errors[0]:
        raise RuntimeError(f"the reference run of the {name} study failed: {errors[0]}")

    def read(o: Output) -> FloatArray:
        v = np.asarray(result[o.field], dtype=np.float64)
        if o.per_second:
            v = v / np.asarray(result["simulated_time_s"], dtype=np.float64)
        return v

    columns = {o.key: read(o) for o in outputs}
    study = Study(
        name=name,
        parameters=params,
        outputs=tuple(outputs),
        design=design,
        reference={k: float(v[0]) for k, v in columns.items()},
        values={k: v[1:] for k, v in columns.items()},
        errors=errors[1:],
        wall_time_s=wall,
    )
    ok = np.array([not e for e in study.errors], dtype=bool)
    for o in study.outputs:
        change = (study.values[o.key] - study.reference[o.key]) / study.reference[o.key]
        study.relative_change[o.key] = change
    if "thrust" in study.relative_change:
        study.holding = ok & (np.abs(study.relative_change["thrust"]) <= HOLDING_TOLERANCE)
    for o in study.outputs:
        change = study.relative_change[o.key]
        good = ok & np.isfinite(change)
        study.correlation[o.key] = {
            p.symbol: rank_correlation(design[good, j], change[good], method=method) for j, p in enumerate(params)
        }
        worst = worst_case(design, params, change, good)
        if worst is not None:
            study.worst_case[o.key] = worst
        if study.holding is not None:
            worst = worst_case(design, params, change, good & study.holding)
            if worst is not None:
                study.worst_case_holding[o.key] = worst
    return study


@dataclass
class Analysis:
    """Both studies and the scenario they ran."""

    thruster: Study
    valve: Study
    scenario: Scenario
    window_start_s: float
    wall_time_s: float


def analyze(
    *,
    duration_s: float = 3.0,
    thrust_n: float = 1.0e-3,
    threads: int | None = None,
    quick: bool = False,
    method: str = "auto",
    exhaust_temperature: str = "flow_consistent",
    stepping: str = "exact",
) -> Analysis:
    """The full analysis (2^10 + 2^11 runs, plus a reference for each), or with ``quick``
    the three strongest parameters of each model in the paper (2^3 + 2^3 runs).
    ``exhaust_temperature`` selects the nozzle's ``T_1`` (see :func:`reference_scenario`);
    ``stepping`` is ``integrator.stepping`` (``"fast"``: docs/model.md §10c)."""
    scenario = reference_scenario(duration_s, thrust_n, exhaust_temperature)
    if stepping != "exact":
        scenario = scenario.with_overrides({"integrator.stepping": stepping})
    window = max(0.0, duration_s - 1.0)
    thruster = sampling.THRUSTER_PARAMETERS
    valve = sampling.VALVE_PARAMETERS
    if quick:
        thruster = tuple(p for p in sampling.THRUSTER_PARAMETERS if p.symbol in sampling.QUICK_THRUSTER)
        valve = tuple(p for p in sampling.VALVE_PARAMETERS if p.symbol in sampling.QUICK_VALVE)
    t0 = time.perf_counter()
    kw: dict[str, Any] = {"scenario": scenario, "window_start_s": window, "threads": threads, "method": method}
    th = run_study("thruster", thruster, sampling.THRUSTER_OUTPUTS, **kw)
    va = run_study("valve", valve, sampling.VALVE_OUTPUTS, **kw)
    return Analysis(th, va, scenario, window, time.perf_counter() - t0)
