"""The paper's sensitivity analysis (Silva et al. 2018, Section III, Tables I and II).

Method, as in the paper: every combination of the minimum and maximum of each Table I
parameter (2^10 runs for the thruster model, 2^11 for the valve model) is run and compared
with the reference run (every parameter at its Table I reference value). The cost is the
output's deviation from the reference; Table II is the Spearman rank correlation between
each parameter and the change in the output; the worst case is the largest deviation.
The runs go through :func:`vlm.sweep`; the statistics use ``scipy.stats.spearmanr`` when
SciPy is installed and an equivalent average-rank correlation in numpy otherwise.

The runs (our choice; the paper does not say which scenario it used), see
:func:`reference_scenario`:

- one thruster (channel 0) under its closed valve loop, PI (38) with the model
  feed-forward, holding a thrust command of 1.0 mN for 3 s (the other three thrusters
  off), from a dry chamber; the thruster outputs are the means over the last second, from
  the integrated impulse and masses: thrust and specific impulse (impulse / (expelled
  mass g0)); the valve output is its mean mass flow over the whole run (the propellant
  drawn from the tank / 3 s). Over the last second alone the valve flow is the nozzle flow
  (held by the loop) plus the slow change of the liquid stored in the chamber; over the
  run it measures how fast the valve delivers. The valve study also reports the thrust
  over the last second, which shows the runs whose valve cannot hold the command;
- closed loop, as in the paper (its thrust moves by 0.1 % at most while its specific
  impulse moves by 2.8 %): the controller holds the thrust, so a parameter shows up in the
  specific impulse and the mass flow that the thrust costs;
- the heater delivers a constant power, equal to the power that holds the chip at its
  initial 400 K with the reference tau and K (eq. (23)). With the default set-point drive
  (which feeds forward the holding power computed from tau and K) tau and K would have no
  effect at all by construction;
- the linearisation coefficients are Table I's explicit values (alpha1 = 0.048, ...), and
  tau = 120 s, K = 30 K/(W s) (Table I's reference column, not the text's 119.5 and 28.5).

Table I lists N = 31 turns and R_c = 1 kOhm; its two rows are swapped (Table III:
N = 1000, R_c = 31 Ohm), so N and R_c vary by +-10 % around Table III's values.

``python -m vlm.sensitivity [--out DIR] [--threads N] [--quick] [--exhaust-temperature
saturation]`` prints Table II side by
side with the paper's values and writes ``sensitivity.md`` and ``sensitivity.json``.
"""

from __future__ import annotations

import dataclasses
import importlib
import itertools
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from vlm._vlm import Scenario, sweep

__all__ = [
    "HOLDING_TOLERANCE",
    "PAPER_TABLE_II",
    "PAPER_WORST_CASE",
    "THRUSTER_OUTPUTS",
    "THRUSTER_PARAMETERS",
    "VALVE_OUTPUTS",
    "VALVE_PARAMETERS",
    "Analysis",
    "Output",
    "Parameter",
    "Study",
    "WorstCase",
    "analyze",
    "full_factorial",
    "main",
    "rank_correlation",
    "reference_scenario",
    "run_study",
    "to_json",
    "to_markdown",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Parameter:
    """One row of Table I: a scenario path and its minimum, reference and maximum."""

    symbol: str
    path: str
    minimum: float
    reference: float
    maximum: float
    unit: str
    description: str


@dataclass(frozen=True)
class Output:
    """A model output: its key, the :func:`vlm.sweep` field it is read from, a label.

    With ``per_second``, the field is a run total (e.g. ``propellant_used_kg``) and the
    output is its mean rate over the run (divided by ``simulated_time_s``).
    """

    key: str
    field: str
    label: str
    per_second: bool = False


# Table I, thruster model (paper order). SI units.
THRUSTER_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("a_T", "thruster.vaporization.a_t_m3_k", 1.62e-11, 1.63e-11, 1.64e-11, "m^3/K", "vaporisation (16)"),
    Parameter("a_p", "thruster.vaporization.a_p_m3_pa", -7.56e-15, -7.45e-15, -7.33e-15, "m^3/Pa", "vaporisation (16)"),
    Parameter("b", "thruster.vaporization.b_m3", -5.20e-10, -4.36e-10, -3.52e-10, "m^3", "vaporisation (16)"),
    Parameter("A", "thruster.vaporization.rate_1_s", 70.0, 75.0, 80.0, "1/s", "vaporisation (17)"),
    Parameter("alpha1", "thruster.alpha1", 0.046, 0.048, 0.05, "K^-1/2", "nozzle (15)"),
    Parameter("beta1", "thruster.beta1", 197.22, 626.99, 1075.32, "Pa K^-1/2", "nozzle (15)"),
    Parameter("alpha2", "thruster.alpha2", 0.0021, 0.0023, 0.0025, "K^-1", "pressure (20)"),
    Parameter("beta2", "thruster.beta2", 20.43, 62.17, 104.29, "Pa K^-1", "pressure (20)"),
    Parameter("tau", "thruster.heater.time_constant_s", 100.0, 120.0, 140.0, "s", "temperature (23)"),
    Parameter("K", "thruster.heater.gain_k_w_s", 25.0, 30.0, 35.0, "K/(W s)", "temperature (23)"),
)

# Table I, valve model (paper order), +-10 % around the reference; N and R_c around
# Table III's values (Table I's two rows are swapped).
VALVE_PARAMETERS: tuple[Parameter, ...] = (
    Parameter("L_p", "valve.plate_length_m", 0.90e-3, 1.00e-3, 1.10e-3, "m", "parallel-plate length (Fig. 6)"),
    Parameter("d_i", "valve.inlet_diameter_m", 0.90e-3, 1.00e-3, 1.10e-3, "m", "inlet diameter (Fig. 6)"),
    Parameter("d_s", "valve.solenoid_diameter_m", 4.50e-3, 5.00e-3, 5.50e-3, "m", "solenoid diameter (Fig. 6)"),
    Parameter("N", "valve.turns", 900.0, 1000.0, 1100.0, "1", "number of turns"),
    Parameter("R_c", "valve.coil_resistance_ohm", 27.9, 31.0, 34.1, "Ohm", "coil resistance"),
    Parameter("a", "valve.iron_strip_length_m", 3.60e-3, 4.00e-3, 4.40e-3, "m", "iron strip length (Fig. 6)"),
    Parameter("d_g0", "valve.initial_air_gap_m", 2.25e-3, 2.50e-3, 2.75e-3, "m", "initial air gap (Fig. 6)"),
    Parameter("g", "valve.side_air_gap_m", 2.70e-4, 3.00e-4, 3.30e-4, "m", "side air gap (Fig. 6)"),
    Parameter("M", "valve.plunger_mass_kg", 7.20e-4, 8.00e-4, 8.80e-4, "kg", "plunger mass"),
    Parameter("c", "valve.damping_n_s_m", 450.0, 500.0, 550.0, "N s/m", "viscous damping"),
    Parameter("k", "valve.spring_stiffness_n_m", 12150.0, 13500.0, 14850.0, "N/m", "spring stiffness"),
)

THRUSTER_OUTPUTS: tuple[Output, ...] = (
    Output("thrust", "window.thrust_n", "thrust"),
    Output("specific_impulse", "window.specific_impulse_s", "specific impulse"),
)
# The valve's output is the mass it delivers over the whole run (its mean flow): over the
# last second alone the mean valve flow is the nozzle flow plus the slow change of the liquid
# stored in the chamber, which the valve parameters hardly affect. The thrust over the last
# second shows whether the loop still holds the command.
VALVE_OUTPUTS: tuple[Output, ...] = (
    Output("valve_mass_flow", "propellant_used_kg", "valve mass flow (mean over the run)", per_second=True),
    Output("thrust", "window.thrust_n", "thrust (valve study)"),
)
# A run "holds the command" when its thrust over the last second is within this fraction of
# the reference run's.
HOLDING_TOLERANCE = 0.01

# Table II of the paper: rank correlations, in the paper's row order.
PAPER_TABLE_II: dict[str, dict[str, dict[str, float]]] = {
    "thruster": {
        "thrust": {
            "beta1": 0.625, "beta2": 0.115, "alpha1": 0.108, "alpha2": -0.106, "tau": 0.085,
            "K": 0.075, "b": -0.066, "A": -0.066, "a_p": 0.018, "a_T": 0.006,
        },
        "specific_impulse": {
            "beta1": 0.747, "beta2": 0.088, "alpha1": 0.048, "alpha2": 0.011, "tau": 0.091,
            "K": 0.092, "b": -0.010, "A": 0.045, "a_p": 0.042, "a_T": 0.027,
        },
    },
    "valve": {
        "valve_mass_flow": {
            "N": 0.055, "R_c": -0.052, "c": -0.051, "d_g0": -0.049, "k": -0.046, "L_p": -0.044,
            "g": -0.039, "d_s": -0.038, "M": -0.023, "d_i": -0.011, "a": -0.008,
        },
    },
}
# Section III: the largest deviation from the reference, as a fraction.
PAPER_WORST_CASE: dict[str, float] = {"thrust": 0.001, "specific_impulse": 0.028, "valve_mass_flow": 0.0002}

# The parameters of the quick mode (the paper's strongest ones; 2^3 runs per model).
QUICK_THRUSTER = ("alpha1", "beta1", "beta2")
QUICK_VALVE = ("N", "R_c", "c")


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
    every = THRUSTER_PARAMETERS + VALVE_PARAMETERS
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


def full_factorial(parameters: Sequence[Parameter]) -> FloatArray:
    """Every combination of each parameter's minimum and maximum: shape (2^k, k).

    Row ``i`` sets parameter ``j`` to its maximum where bit ``k - 1 - j`` of ``i`` is set
    (the first parameter varies slowest).
    """
    levels = [(p.minimum, p.maximum) for p in parameters]
    rows = list(itertools.product(*levels))
    return np.array(rows, dtype=np.float64).reshape(len(rows), len(parameters))


def _average_ranks(a: FloatArray) -> FloatArray:
    """Ranks 1..n, ties sharing their average rank (as scipy.stats.rankdata)."""
    _, inverse, counts = np.unique(a, return_inverse=True, return_counts=True)
    ends = np.cumsum(counts)
    average = ends - (counts - 1) / 2.0
    return np.asarray(average[inverse.reshape(-1)], dtype=np.float64)


def rank_correlation(x: npt.ArrayLike, y: npt.ArrayLike, *, method: str = "auto") -> float:
    """Spearman's rank correlation of ``x`` and ``y`` (ties get average ranks).

    ``method``: ``"scipy"`` (``scipy.stats.spearmanr``), ``"numpy"`` (the Pearson
    correlation of the average ranks, the same number) or ``"auto"`` (SciPy if installed).
    NaN if either is constant or has fewer than two values.
    """
    xa = np.asarray(x, dtype=np.float64).ravel()
    ya = np.asarray(y, dtype=np.float64).ravel()
    if xa.shape != ya.shape:
        raise ValueError(f"x and y must have the same length, got {xa.size} and {ya.size}")
    if method not in ("auto", "scipy", "numpy"):
        raise ValueError(f"method = {method!r}: must be 'auto', 'scipy' or 'numpy'")
    if xa.size < 2 or np.all(xa == xa[0]) or np.all(ya == ya[0]):
        return math.nan
    if method in ("auto", "scipy"):
        try:
            stats = importlib.import_module("scipy.stats")
        except ImportError:
            if method == "scipy":
                raise
        else:
            return float(stats.spearmanr(xa, ya)[0])
    rx, ry = _average_ranks(xa), _average_ranks(ya)
    return float(np.corrcoef(rx, ry)[0, 1])


@dataclass(frozen=True)
class WorstCase:
    """The run with the largest deviation of one output from the reference."""

    deviation: float
    run: int
    setting: dict[str, float]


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


def _worst(design: FloatArray, params: tuple[Parameter, ...], change: FloatArray, rows: npt.NDArray[np.bool_]) -> WorstCase | None:
    if not np.any(rows):
        return None
    idx = int(np.flatnonzero(rows)[np.argmax(np.abs(change[rows]))])
    return WorstCase(
        deviation=float(abs(change[idx])),
        run=idx,
        setting={p.symbol: float(design[idx, j]) for j, p in enumerate(params)},
    )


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
        worst = _worst(design, params, change, good)
        if worst is not None:
            study.worst_case[o.key] = worst
        if study.holding is not None:
            worst = _worst(design, params, change, good & study.holding)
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
    thruster = THRUSTER_PARAMETERS
    valve = VALVE_PARAMETERS
    if quick:
        thruster = tuple(p for p in THRUSTER_PARAMETERS if p.symbol in QUICK_THRUSTER)
        valve = tuple(p for p in VALVE_PARAMETERS if p.symbol in QUICK_VALVE)
    t0 = time.perf_counter()
    kw: dict[str, Any] = {"scenario": scenario, "window_start_s": window, "threads": threads, "method": method}
    th = run_study("thruster", thruster, THRUSTER_OUTPUTS, **kw)
    va = run_study("valve", valve, VALVE_OUTPUTS, **kw)
    return Analysis(th, va, scenario, window, time.perf_counter() - t0)


def _fmt(x: float | None, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "—"
    return f"{x:+.{digits}f}"


def _percent(x: float | None) -> str:
    if x is None or math.isnan(x):
        return "—"
    return f"{100.0 * x:.3g} %"


def _rows(study: Study) -> list[Parameter]:
    """The study's parameters in the paper's Table II order (then any others)."""
    paper = PAPER_TABLE_II.get(study.name, {})
    order = list(next(iter(paper.values()), {}).keys())
    ranked = sorted(study.parameters, key=lambda p: order.index(p.symbol) if p.symbol in order else len(order))
    return ranked


def to_markdown(analysis: Analysis) -> str:
    """Table II (ours beside the paper's) and the worst cases, as Markdown."""
    out: list[str] = []
    th, va = analysis.thruster, analysis.valve
    sc = analysis.scenario
    f_mn = 1e3 * float(sc.get("commands[0].thrust_n[0]"))
    out.append("## Table II: rank correlation between each parameter and the change in the output")
    out.append("")
    out.append(
        f"Spearman rank correlation over every min/max combination of Table I; scenario "
        f"`{sc.name}`: thruster 0 holds {f_mn:g} mN in closed loop for {sc.duration_s:g} s "
        f"(the others off), heater at constant power, exhaust temperature "
        f"`{sc.get('thruster.exhaust_temperature')}`. Thrust and Isp: means from "
        f"{analysis.window_start_s:g} s to the end; valve mass flow: mean over the whole run "
        f"(see `vlm.sensitivity`)."
    )
    out.append("")
    out.append(f"### Thruster model ({len(th.design)} runs + reference, {th.failed} failed)")
    out.append("")
    out.append("| par. | thrust (ours) | thrust (paper) | Isp (ours) | Isp (paper) |")
    out.append("|---|---:|---:|---:|---:|")
    paper_th = PAPER_TABLE_II["thruster"]
    for p in _rows(th):
        out.append(
            f"| {p.symbol} | {_fmt(th.correlation['thrust'][p.symbol])} | {_fmt(paper_th['thrust'].get(p.symbol))} "
            f"| {_fmt(th.correlation['specific_impulse'][p.symbol])} "
            f"| {_fmt(paper_th['specific_impulse'].get(p.symbol))} |"
        )
    out.append("")
    out.append(f"### Valve model ({len(va.design)} runs + reference, {va.failed} failed)")
    out.append("")
    has_thrust = "thrust" in va.correlation
    out.append("| par. | mass flow (ours) | mass flow (paper) |" + (" thrust, last second (ours) |" if has_thrust else ""))
    out.append("|---|---:|---:|" + ("---:|" if has_thrust else ""))
    paper_va = PAPER_TABLE_II["valve"]["valve_mass_flow"]
    for p in _rows(va):
        extra = f" {_fmt(va.correlation['thrust'][p.symbol])} |" if has_thrust else ""
        out.append(
            f"| {p.symbol} | {_fmt(va.correlation['valve_mass_flow'][p.symbol])} | {_fmt(paper_va.get(p.symbol))} |"
            + extra
        )
    out.append("")
    out.append("### Worst-case deviation from the reference")
    out.append("")
    out.append(
        "| study | output | reference | worst case (ours) | worst case (paper) "
        "| worst case, runs that hold the thrust (ours) | worst run |"
    )
    out.append("|---|---|---:|---:|---:|---:|---|")
    units = {"thrust": ("mN", 1e3), "specific_impulse": ("s", 1.0), "valve_mass_flow": ("mg/s", 1e6)}
    for study in (th, va):
        for o in study.outputs:
            unit, scale = units.get(o.key, ("", 1.0))
            w = study.worst_case.get(o.key)
            wh = study.worst_case_holding.get(o.key)
            at = ", ".join(f"{k}={v:.4g}" for k, v in w.setting.items()) if w else "—"
            paper = PAPER_WORST_CASE.get(o.key) if study.name == "thruster" or o.key != "thrust" else None
            out.append(
                f"| {study.name} | {o.label} | {scale * study.reference[o.key]:.6g} {unit} "
                f"| {_percent(w.deviation if w else None)} | {_percent(paper)} "
                f"| {_percent(wh.deviation if wh else None)} | {at} |"
            )
    out.append("")
    for study in (th, va):
        if study.holding is not None:
            out.append(
                f"- {study.name} study: {study.not_holding} of {len(study.design)} runs do not hold the "
                f"thrust command to {100 * HOLDING_TOLERANCE:g} % over the last second."
            )
    out.append(
        f"- {len(th.design) + len(va.design) + 2} runs in {analysis.wall_time_s:.1f} s wall "
        f"(thruster {th.wall_time_s:.1f} s, valve {va.wall_time_s:.1f} s)."
    )
    return "\n".join(out) + "\n"


def _study_json(study: Study) -> dict[str, Any]:
    return {
        "parameters": [dataclasses.asdict(p) for p in study.parameters],
        "outputs": [dataclasses.asdict(o) for o in study.outputs],
        "runs": len(study.design),
        "design": "full_factorial(parameters): run i sets parameter j to its maximum where bit k-1-j of i is set",
        "failed": study.failed,
        "errors": [e for e in study.errors if e],
        "not_holding_thrust": study.not_holding if study.holding is not None else None,
        "reference": study.reference,
        "rank_correlation": study.correlation,
        "paper_rank_correlation": PAPER_TABLE_II.get(study.name, {}),
        "worst_case": {k: dataclasses.asdict(w) for k, w in study.worst_case.items()},
        "worst_case_holding_thrust": {k: dataclasses.asdict(w) for k, w in study.worst_case_holding.items()},
        "paper_worst_case": {o.key: PAPER_WORST_CASE.get(o.key) for o in study.outputs},
        "relative_change": {k: [float(f"{x:.6g}") for x in v] for k, v in study.relative_change.items()},
        "wall_time_s": study.wall_time_s,
    }


def _no_nan(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _no_nan(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_no_nan(v) for v in x]
    return x


def to_json(analysis: Analysis) -> dict[str, Any]:
    """The analysis as JSON-ready data (NaN as ``null``)."""
    data: dict[str, Any] = _no_nan(
        {
            "method": "full factorial of Table I min/max; Spearman rank correlation with the relative change",
            "window_start_s": analysis.window_start_s,
            "scenario": json.loads(analysis.scenario.to_json()),
            "thruster": _study_json(analysis.thruster),
            "valve": _study_json(analysis.valve),
            "wall_time_s": analysis.wall_time_s,
        }
    )
    return data


def main(argv: Sequence[str] | None = None, *, echo: Callable[[str], None] = print) -> int:
    """``python -m vlm.sensitivity``: runs the analysis, prints Table II, writes the files."""
    import argparse
    from pathlib import Path

    parser = argparse.ArgumentParser(
        prog="python -m vlm.sensitivity",
        description="The paper's sensitivity analysis (Table II): 2^10 thruster and 2^11 valve runs.",
    )
    parser.add_argument("--out", type=Path, default=Path("out/sensitivity"), help="output directory (default: %(default)s)")
    parser.add_argument("--threads", type=int, default=None, help="worker threads (default: one per CPU)")
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run (default: %(default)s)")
    parser.add_argument("--quick", action="store_true", help="three parameters per model (2^3 runs each)")
    parser.add_argument(
        "--exhaust-temperature",
        choices=("flow_consistent", "saturation"),
        default="flow_consistent",
        help="the chamber temperature in the exhaust velocity (2): implied by the flow term, or "
        "T_sat(p1) of (11) as the paper's literal reading (default: %(default)s)",
    )
    parser.add_argument(
        "--fast", action="store_true", help="fast stepping (integrator.stepping = \"fast\", docs/model.md §10c)"
    )
    args = parser.parse_args(argv)
    analysis = analyze(
        duration_s=args.duration,
        threads=args.threads,
        quick=args.quick,
        exhaust_temperature=args.exhaust_temperature,
        stepping="fast" if args.fast else "exact",
    )
    text = to_markdown(analysis)
    echo(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "sensitivity.md").write_text(text, encoding="utf-8")
    (args.out / "sensitivity.json").write_text(json.dumps(to_json(analysis), indent=2) + "\n", encoding="utf-8")
    echo(f"wrote {args.out / 'sensitivity.md'} and {args.out / 'sensitivity.json'}")
    return 0
