"""Calibration of a scenario to test data: :func:`calibrate` fits scenario parameters to
thrust-stand traces (:class:`Trace`) and to measured steady operating points
(:class:`OperatingPoints`) by bounded nonlinear least squares, with standard errors, the
correlation matrix and the parameters the data cannot determine.

The method (docs/model.md §15):

- The residuals are ``(model - data) / sigma``, every trace column and every operating
  point stacked; :func:`scipy.optimize.least_squares` (trust region reflective, bounded)
  minimises half their sum of squares over the parameters, in the coordinates each is given
  in (``log=True``: its logarithm).
- Each model evaluation of a trace is a run of the scenario under the trace's command
  schedule, recorded at every PWM period. The runs of one iteration, the point and its
  forward-difference Jacobian (one run per parameter, step ``1e-3`` of the parameter's range
  in its coordinates, backwards at the upper bound), go as one parallel :func:`vlm.sweep`.
- A trace is resampled onto the model's samples: each measured point goes to the nearest
  model sample (PWM period start); the points of one sample are averaged, with the standard
  deviation of the mean (``sigma / sqrt(n)``, independent errors). Samples without data are
  left out.
- At the optimum, the covariance of the parameters is ``(J^T J)^-1`` with ``J`` the Jacobian
  of the weighted residuals (the sigmas are taken as the measurements' standard deviations:
  independent Gaussian errors, and the model locally linear over the uncertainty), the
  standard errors its diagonal's roots (a log parameter's ``x`` times its log's), the
  correlation matrix from it. ``sigma_is_absolute=False`` treats the sigmas as relative
  weights and scales the covariance by the reduced chi-square instead.
- A parameter whose Jacobian column is zero at the start (the data do not see it) is held at
  its start value; one in a direction of the Jacobian that the others nearly span (a
  singular value below ``1e-8`` of the largest, of the column-normalised Jacobian at the
  optimum) is not determined. Both are named in ``not_determined`` with a ``UserWarning``,
  and their standard errors are ``inf`` rather than a number.

Bad input (data with NaN, an empty trace, a trace longer than the scenario, a parameter path
that does not exist or is not a number, bounds that exclude the start value or that the
scenario refuses) is a ``ValueError`` (``ScenarioError`` for an unknown path) naming it,
before any run.
"""

from __future__ import annotations

import csv
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from vlm._extras import require
from vlm._sweep import sweep
from vlm._vlm import Scenario, ScenarioError, nozzle, required_heater_power

__all__ = ["Calibration", "OperatingPoints", "Parameter", "Trace", "calibrate"]

Array = npt.NDArray[np.float64]

#: Forward-difference step, as a fraction of a parameter's range in its coordinates: well
#: above the integrator's noise in the outputs (about rtol = 1e-6 relative), well below the
#: scale on which the model is nonlinear in the parameters.
FD_STEP = 1e-3
#: A singular value of the column-normalised Jacobian below this fraction of the largest
#: marks a direction the data do not determine (double precision leaves ~1e-8 of a
#: least-squares solution's digits in such a direction).
SINGULAR = 1e-8


@dataclass(frozen=True)
class Parameter:
    """A parameter to fit: its path (as :meth:`vlm.Scenario.with_overrides` takes it), its
    bounds, whether it is fitted in log scale, and its start (default: the scenario's value)."""

    path: str
    lower: float
    upper: float
    log: bool = False
    start: float | None = None


def _parameter(path: str, spec: Any) -> Parameter:
    if isinstance(spec, Parameter):
        return spec
    if isinstance(spec, Mapping):
        unknown = sorted(set(spec) - {"bounds", "log", "start"})
        if unknown or "bounds" not in spec:
            raise ValueError(f"parameters['{path}']: a (lower, upper) pair or a dict with 'bounds' and optionally 'log' and 'start', got {dict(spec)!r}")
        lo, hi = spec["bounds"]
        return Parameter(path, float(lo), float(hi), bool(spec.get("log", False)), None if spec.get("start") is None else float(spec["start"]))
    try:
        lo, hi = spec
    except (TypeError, ValueError):
        raise ValueError(f"parameters['{path}']: a (lower, upper) pair or a dict with 'bounds', got {spec!r}") from None
    return Parameter(path, float(lo), float(hi))


def _checked_parameters(scenario: Scenario, parameters: Mapping[str, Any]) -> list[tuple[Parameter, float]]:
    """Each parameter with its start value, checked (module docs, bad input)."""
    if not parameters:
        raise ValueError("parameters is empty: give at least one path with its bounds")
    out = []
    for path, spec in parameters.items():
        p = _parameter(path, spec)
        value = scenario.get(path)  # ScenarioError naming the path for one that does not exist
        start = p.start if p.start is not None else value
        if isinstance(start, bool) or not isinstance(start, (int, float)):
            raise ValueError(f"parameters['{path}']: the scenario's value {value!r} is not a number (give 'start' for an optional one)")
        start = float(start)
        if not (math.isfinite(p.lower) and math.isfinite(p.upper) and p.lower < p.upper):
            raise ValueError(f"parameters['{path}']: bounds ({p.lower}, {p.upper}) must be finite with lower < upper")
        if p.log and p.lower <= 0.0:
            raise ValueError(f"parameters['{path}']: log scale needs bounds > 0, got lower = {p.lower}")
        if not p.lower <= start <= p.upper:
            raise ValueError(f"parameters['{path}']: the start value {start} lies outside the bounds ({p.lower}, {p.upper})")
        for bound in (p.lower, p.upper):
            try:
                scenario.with_overrides({path: bound})
            except ScenarioError as e:
                raise ValueError(f"parameters['{path}']: the bound {bound} is not a valid value: {e}") from e
        out.append((p, start))
    return out


def _finite(name: str, values: Any) -> Array:
    a = np.asarray(values, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(a))
    if len(bad):
        where = f"{name}[{bad[0]}]" if a.ndim else name
        raise ValueError(f"{where} = {a.flat[bad[0]]}: data must be finite (remove or fill the point)")
    return a


@dataclass
class Trace:
    """A time series from a test: measured signals against time under a command schedule.

    ``values`` maps names of ``Run.signals`` (``thruster0.thrust_n``,
    ``thruster0.chamber_pressure_pa``, ``valve0.current_a``, ``thruster0.chip_temperature_k``,
    ...) to the measurements at ``t_s`` (s from the run's start); ``sigma`` gives each
    column's measurement standard deviation (a number or one per point, in the signal's
    unit). ``commands`` is the test's command schedule (the scenario's ``commands`` format);
    ``None`` keeps the scenario's.
    """

    t_s: Any
    values: Mapping[str, Any]
    sigma: Mapping[str, Any]
    commands: list[dict[str, Any]] | None = None
    name: str = "trace"
    _t: Array = field(init=False, repr=False)
    _values: dict[str, Array] = field(init=False, repr=False)
    _sigma: dict[str, Array] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._t = _finite(f"{self.name}.t_s", self.t_s)
        if self._t.ndim != 1 or len(self._t) == 0:
            raise ValueError(f"{self.name}: the trace is empty (t_s has no points)")
        if np.any(np.diff(self._t) < 0) or self._t[0] < 0:
            raise ValueError(f"{self.name}.t_s: times must be >= 0 and non-decreasing")
        if not self.values:
            raise ValueError(f"{self.name}: no measured columns (values is empty)")
        self._values, self._sigma = {}, {}
        for col, v in self.values.items():
            a = _finite(f"{self.name}.values['{col}']", v)
            if a.shape != self._t.shape:
                raise ValueError(f"{self.name}.values['{col}']: {a.size} points for {self._t.size} times")
            if col not in self.sigma:
                raise ValueError(f"{self.name}.sigma: no standard deviation for '{col}'")
            s = np.broadcast_to(_finite(f"{self.name}.sigma['{col}']", self.sigma[col]), a.shape).astype(np.float64)
            if np.any(s <= 0):
                raise ValueError(f"{self.name}.sigma['{col}']: standard deviations must be > 0")
            self._values[col], self._sigma[col] = a, s

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        *,
        sigma: Mapping[str, Any],
        time_column: str = "t_s",
        columns: Mapping[str, str] | None = None,
        commands: list[dict[str, Any]] | None = None,
    ) -> Trace:
        """A trace from a CSV file with a header: ``time_column`` and the measured columns,
        each named as its signal or renamed by ``columns`` (CSV name -> signal name; then only
        those are read). Empty cells are NaN, which is refused."""
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        if not rows:
            raise ValueError(f"{path}: the trace is empty (no data rows)")
        header = list(rows[0])
        if time_column not in header:
            raise ValueError(f"{path}: no time column '{time_column}' (columns: {', '.join(header)})")
        names = dict(columns) if columns is not None else {c: c for c in header if c != time_column}
        missing = [c for c in names if c not in header]
        if missing:
            raise ValueError(f"{path}: no column {missing[0]!r} (columns: {', '.join(header)})")

        def number(text: str) -> float:
            return float(text) if text.strip() else math.nan

        t = [number(r[time_column]) for r in rows]
        values = {signal: [number(r[c]) for r in rows] for c, signal in names.items()}
        return cls(t, values, sigma, commands, name=Path(path).name)

    def binned(self, period_s: float) -> dict[str, tuple[npt.NDArray[np.int64], Array, Array]]:
        """Per column: the model sample indices, the means of the points there and their
        standard deviations (module docs)."""
        k = np.rint(self._t / period_s).astype(np.int64)
        out = {}
        for col, v in self._values.items():
            idx, inverse, count = np.unique(k, return_inverse=True, return_counts=True)
            mean = np.bincount(inverse, weights=v) / count
            var = np.bincount(inverse, weights=self._sigma[col] ** 2) / count**2
            out[col] = (idx, mean, np.sqrt(var))
        return out

    @property
    def end_s(self) -> float:
        return float(self._t[-1])


#: What an operating point can measure, and how the model gives it (module docs).
POINT_QUANTITIES = ("mass_flow_kg_s", "heater_power_w")


@dataclass
class OperatingPoints:
    """Measured steady operating points, in the format of :mod:`vlm.measured` (the rows of
    ``vlm/data/measured_chips.json``, a file of yours, or records): per point the inlet
    pressure and the measured ``quantities``:

    - ``"mass_flow_kg_s"``: the flow the scenario's nozzle passes at the point's pressure
      (:func:`vlm.nozzle`), at the point's throat (``throat_width_um`` x ``channel_depth_um``)
      where given;
    - ``"heater_power_w"``: the heater power the point's measured flow needs
      (:func:`vlm.required_heater_power`) with the loss to the surroundings from the
      scenario's ``thruster.thermal.loss_conductance_w_k`` times the chip's temperature
      (measured, or saturation at the pressure) above ``thruster.heater.ambient_temperature_k``.

    ``sigma`` (SI units) or ``relative_sigma`` (a fraction of the measured value) gives each
    quantity's standard deviation.
    """

    data: Any = None
    quantities: Sequence[str] = ("mass_flow_kg_s",)
    sigma: Mapping[str, float] = field(default_factory=dict)
    relative_sigma: Mapping[str, float] = field(default_factory=dict)
    rows: list[dict[str, Any]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from vlm import measured

        unknown = [q for q in self.quantities if q not in POINT_QUANTITIES]
        if unknown or not self.quantities:
            raise ValueError(f"quantities = {list(self.quantities)!r}: each must be one of {list(POINT_QUANTITIES)}")
        results = ["nozzle"] if "heater_power_w" not in self.quantities else ["nozzle", "heater_power"]
        self.rows = measured.compare(self.data, results=results)
        if not self.rows:
            raise ValueError("the operating points are empty")
        for q in self.quantities:
            if (q in self.sigma) == (q in self.relative_sigma):
                raise ValueError(f"'{q}': give its standard deviation in sigma or in relative_sigma (one of them)")
            s = self.sigma.get(q, self.relative_sigma.get(q))
            if s is None or not (math.isfinite(s) and s > 0):
                raise ValueError(f"sigma of '{q}' = {s}: must be > 0")
            for row in self.rows:
                key = {"mass_flow_kg_s": "mass_flow_kg_s", "heater_power_w": "heater_power_w"}[q]
                if row.get(key) is None or not math.isfinite(row[key]):
                    raise ValueError(f"operating point {row['name']}: no measured {key}")

    def residuals(self, scenario: Scenario) -> Array:
        """(model - measured) / sigma of every point and quantity."""
        from vlm import measured

        out = []
        loss_g = None
        for row in self.rows:
            sc = scenario.with_overrides({"thruster.throat_area_m2": row["throat_area_m2"]})
            for q in self.quantities:
                measured_value = float(row[q])
                s = self.sigma[q] if q in self.sigma else self.relative_sigma[q] * abs(measured_value)
                if q == "mass_flow_kg_s":
                    model = nozzle(sc, row["inlet_pressure_pa"])["mass_flow_kg_s"]
                else:
                    if loss_g is None:
                        loss_g = scenario.get("thruster.thermal.loss_conductance_w_k")
                        if loss_g is None:
                            raise ValueError("heater_power_w needs thruster.thermal.loss_conductance_w_k (fit it, with a start)")
                    t_chip = row["temperature_k"]
                    if t_chip is None:
                        t_chip = nozzle(measured.chip_nozzle(row["throat_area_m2"]), row["inlet_pressure_pa"])["chamber_temperature_k"]
                    loss_w = float(loss_g) * (t_chip - float(scenario.get("thruster.heater.ambient_temperature_k")))
                    model = required_heater_power(
                        row["mass_flow_kg_s"], row["inlet_pressure_pa"], measured.INLET_TEMPERATURE_K, loss_w, row["temperature_k"]
                    )["total_w"]
                out.append((model - measured_value) / s)
        return np.array(out)


@dataclass
class Calibration:
    """The result of :func:`calibrate`.

    ``values``, ``standard_errors`` (``inf`` where not determined) by path; ``correlation``
    (in ``paths`` order); ``not_determined``, the paths the data cannot determine;
    ``residuals``, the weighted residuals at the optimum by data set (a trace's name or
    ``"operating points"``); ``cost`` (half the sum of squares) and ``cost_history``, the cost
    of every model evaluation in order; ``scenario``, the scenario with the fitted values;
    ``runs``, the model runs made; the optimiser's ``status`` and ``message``.
    """

    paths: list[str]
    values: dict[str, float]
    standard_errors: dict[str, float]
    correlation: Array
    not_determined: list[str]
    residuals: dict[str, Array]
    cost: float
    cost_history: list[float]
    scenario: Scenario
    runs: int
    status: int
    message: str


class _Problem:
    """The residuals of all data as a function of the parameters' coordinates."""

    def __init__(self, scenario: Scenario, params: list[tuple[Parameter, float]], data: Sequence[Trace | OperatingPoints], threads: int | None) -> None:
        self.scenario = scenario
        self.params = [p for p, _ in params]
        self.threads = threads
        self.traces = [d for d in data if isinstance(d, Trace)]
        self.points = [d for d in data if isinstance(d, OperatingPoints)]
        self.period_s = 1.0 / float(scenario.get("valve.pwm_frequency_hz"))
        self.bins = [t.binned(self.period_s) for t in self.traces]
        self.signals = sorted({c for t in self.traces for c in t.values})
        duration = float(scenario.duration_s)
        self.trace_runs = []
        for t in self.traces:
            if t.end_s > duration * (1 + 1e-12):
                raise ValueError(f"{t.name}: the trace ends at {t.end_s} s, after the scenario's duration_s = {duration} s")
            end = min(duration, (math.floor(t.end_s / self.period_s + 1e-9) + 1) * self.period_s)
            commands = t.commands if t.commands is not None else scenario.get("commands")
            self.trace_runs.append({"duration_s": end, "commands": commands})
        self.cache: dict[tuple[float, ...], tuple[Array, Array | None]] = {}
        self.history: list[float] = []
        #: The residuals by data set of each point evaluated (its `z` as bytes).
        self.sets: dict[bytes, dict[str, Array]] = {}
        self.runs = 0

    def to_x(self, z: Array) -> list[float]:
        return [float(math.exp(v)) if p.log else float(v) for p, v in zip(self.params, z)]

    def to_z(self, x: Sequence[float]) -> Array:
        return np.array([math.log(v) if p.log else v for p, v in zip(self.params, x)])

    def steps(self, z: Array, lo: Array, hi: Array) -> Array:
        h = FD_STEP * (hi - lo)
        return np.where(z + h > hi, -h, h)

    def evaluate(self, z: Array, columns: Sequence[int], lo: Array, hi: Array) -> tuple[Array, Array]:
        """The weighted residuals at `z` and their forward differences in the parameters
        `columns` (zero in the others): one sweep."""
        points = [z]
        h = self.steps(z, lo, hi)
        for i in columns:
            zi = z.copy()
            zi[i] += h[i]
            points.append(zi)
        sets = [self.residual_sets(m) for m in self.model(points)]
        self.sets[z.tobytes()] = sets[0]
        rows = [np.concatenate(list(d.values())) for d in sets]
        r = rows[0]
        self.history.append(0.5 * float(r @ r))
        jac = np.zeros((len(r), len(z)))
        for k, i in enumerate(columns):
            jac[:, i] = (rows[k + 1] - r) / h[i]
        return r, jac

    def model(self, points: list[Array]) -> list[dict[str, Any]]:
        """Per point: the traces' recorded signals (one parallel sweep) and the points'
        residuals."""
        xs = [self.to_x(z) for z in points]
        out: list[dict[str, Any]] = [{"x": x} for x in xs]
        if self.traces:
            overrides: dict[str, list[Any]] = {p.path: [] for p in self.params}
            overrides["duration_s"], overrides["commands"] = [], []
            for x in xs:
                for run in self.trace_runs:
                    for p, v in zip(self.params, x):
                        overrides[p.path].append(v)
                    overrides["duration_s"].append(run["duration_s"])
                    overrides["commands"].append(run["commands"])
            result = sweep(self.scenario, overrides, threads=self.threads, progress=False, signals=self.signals, log_rate_hz=1.0 / self.period_s)
            self.runs += len(overrides["duration_s"])
            failed = [e for e in result["error"] if e]
            if failed:
                raise RuntimeError(f"a model run failed during the calibration: {failed[0]}")
            n = len(self.trace_runs)
            for i in range(len(xs)):
                out[i]["signals"] = [{s: result[f"signal.{s}"][i * n + j] for s in self.signals} for j in range(n)]
        for i, x in enumerate(xs):
            if self.points:
                sc = self.scenario.with_overrides({p.path: v for p, v in zip(self.params, x)})
                out[i]["points"] = [op.residuals(sc) for op in self.points]
        return out

    def residual_sets(self, m: dict[str, Any]) -> dict[str, Array]:
        sets = {}
        for j, (trace, bins) in enumerate(zip(self.traces, self.bins)):
            parts = []
            for col, (idx, mean, sigma) in bins.items():
                model = m["signals"][j][col]
                if idx[-1] >= len(model) or not np.all(np.isfinite(model[idx])):
                    raise RuntimeError(f"{trace.name}: the model run has no sample for '{col}' at some measured times")
                parts.append((model[idx] - mean) / sigma)
            sets[trace.name] = np.concatenate(parts)
        for k, r in enumerate(m.get("points", [])):
            sets["operating points" if len(self.points) == 1 else f"operating points {k}"] = r
        return sets


def calibrate(
    scenario: Scenario,
    data: Trace | OperatingPoints | Sequence[Trace | OperatingPoints],
    parameters: Mapping[str, Any],
    *,
    sigma_is_absolute: bool = True,
    threads: int | None = None,
    max_evaluations: int = 100,
) -> Calibration:
    """Fits ``parameters`` of ``scenario`` to ``data`` (module docs).

    ``parameters`` maps paths (as :func:`vlm.sweep` takes them) to ``(lower, upper)`` bounds,
    a dict ``{"bounds": (lower, upper), "log": True, "start": x}`` or a :class:`Parameter`.
    ``data`` is a :class:`Trace`, :class:`OperatingPoints` or a list of them.
    ``max_evaluations`` bounds the optimiser's evaluations (each a point and its Jacobian,
    one sweep).
    """
    optimize: Any = require("scipy.optimize", "scipy", "vlm.calibrate")
    items = [data] if isinstance(data, (Trace, OperatingPoints)) else list(data)
    if not items:
        raise ValueError("data is empty: give a Trace, OperatingPoints or a list of them")
    for d in items:
        if not isinstance(d, (Trace, OperatingPoints)):
            raise TypeError(f"data: expected Trace or OperatingPoints, got {type(d).__name__}")
    names = [d.name for d in items if isinstance(d, Trace)]
    if len(set(names)) != len(names):
        raise ValueError(f"data: the traces' names must differ (got {names})")
    params = _checked_parameters(scenario, parameters)
    problem = _Problem(scenario, params, items, threads)
    lo = problem.to_z([p.lower for p, _ in params])
    hi = problem.to_z([p.upper for p, _ in params])
    z0 = problem.to_z([s for _, s in params])

    # The data must see each parameter: a zero column at the start is held there.
    r0, j0 = problem.evaluate(z0, range(len(z0)), lo, hi)
    scale = np.linalg.norm(j0, axis=0)
    held = scale <= 1e-12 * max(float(scale.max()), 1e-300)
    free = np.nonzero(~held)[0]
    if len(free) == 0:
        raise ValueError(f"the data do not depend on any of {[p.path for p, _ in params]}: nothing can be fitted")
    cache: dict[bytes, tuple[Array, Array]] = {z0.tobytes(): (r0, j0)}

    def full(zf: Array) -> Array:
        z: Array = z0.copy()
        z[free] = zf
        return z

    def both(zf: Array) -> tuple[Array, Array]:
        z = full(zf)
        key = z.tobytes()
        if key not in cache:
            cache[key] = problem.evaluate(z, [int(i) for i in free], lo, hi)
        return cache[key]

    fit = optimize.least_squares(
        lambda zf: both(zf)[0],
        z0[free],
        jac=lambda zf: both(zf)[1][:, free],
        bounds=(lo[free], hi[free]),
        method="trf",
        x_scale="jac",
        max_nfev=max_evaluations,
    )
    z = full(fit.x)
    r, j = both(fit.x)
    jf = j[:, free]
    # Covariance in the fitted coordinates (module docs), with the weakest directions found.
    norms = np.linalg.norm(jf, axis=0)
    jn = jf / norms
    _, sv, vt = np.linalg.svd(jn, full_matrices=False)
    weak = sv < SINGULAR * sv[0]
    cov_n = (vt.T / np.where(weak, np.inf, sv) ** 2) @ vt
    cov = cov_n / np.outer(norms, norms)
    dof = max(len(r) - len(free), 1)
    if not sigma_is_absolute:
        cov = cov * (float(r @ r) / dof)
    paths = [p.path for p, _ in params]
    not_determined = [paths[i] for i in np.nonzero(held)[0]]
    undetermined_free: set[int] = set()
    for k in np.nonzero(weak)[0]:
        for i in np.nonzero(np.abs(vt[k]) > 0.1)[0]:
            undetermined_free.add(int(i))
    not_determined += [paths[free[i]] for i in sorted(undetermined_free)]
    x = problem.to_x(z)
    se = {p: math.inf for p in paths}
    corr = np.full((len(paths), len(paths)), np.nan)
    d = np.sqrt(np.diag(cov))
    for a, ia in enumerate(free):
        pa = params[ia][0]
        if a not in undetermined_free:
            se[paths[ia]] = float(d[a] * (x[ia] if pa.log else 1.0))
        for b, ib in enumerate(free):
            if a not in undetermined_free and b not in undetermined_free:
                corr[ia, ib] = cov[a, b] / (d[a] * d[b])
    if not_determined:
        warnings.warn(
            f"vlm.calibrate: the data do not determine {', '.join(not_determined)}: held at the start or"
            " left with an infinite standard error (see Calibration.not_determined)",
            UserWarning,
            stacklevel=2,
        )
    values = dict(zip(paths, x))
    return Calibration(
        paths=paths,
        values=values,
        standard_errors=se,
        correlation=corr,
        not_determined=not_determined,
        residuals=problem.sets[z.tobytes()],
        cost=0.5 * float(r @ r),
        cost_history=problem.history,
        scenario=scenario.with_overrides(values),
        runs=problem.runs,
        status=int(fit.status),
        message=str(fit.message),
    )
