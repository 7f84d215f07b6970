"""Linear models of a scenario for control design: ``vlm.linearize``.

Two plants (docs/model.md §10b):

- ``plant="channel"``: one valve + thruster channel across the PWM. The channel state at a
  PWM period start, ``x_k = [x, i, m_l, m_v, T_n]``, is carried to the next period start
  by the period map ``x_{k+1} = Phi(x_k, u_k)`` (:class:`vlm.PeriodMap`: one period
  integrated as the simulator integrates it, falling edge and plunger contacts located),
  with inputs ``u = [duty, heater_power_w, tank_pressure_pa]`` held over the period. The
  operating point is the map's fixed point ``Phi(x*, u0) = x*`` (a periodic steady state),
  found by running periods and then Newton's method. ``A = dPhi/dx``, ``B = dPhi/du`` and
  the output matrices are central finite differences at the fixed point. The model is
  discrete with sample time ``T = 1 / f_PWM``: ``x_{k+1} - x* = A (x_k - x*) + B (u_k -
  u0)``, ``y_k - y0 = C (x_k - x*) + D (u_k - u0)``. Outputs: the thrust and chamber
  pressure at the period start (what the valve's PI samples; ``D = 0``), the period means
  of thrust, chamber pressure, valve and nozzle mass flow (the impulse and the masses over
  the period divided by ``T``), and the chip temperature.
- ``plant="attitude"``: the rigid body (8), (10) about a rest attitude (rates zero), per
  body axis ``J theta'' = tau`` with ``tau = B F`` the layout's torque matrix (9) times the
  thrusts: continuous, states the small rotation angles and the body rates.

``LinearModel.to_control()`` gives a python-control ``StateSpace`` (the optional
dependency ``control``), ``LinearModel.to_scipy()`` a ``scipy.signal`` ``StateSpace``
(discrete: ``dlti``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from vlm._extras import require
from vlm._vlm import PeriodMap, Scenario, SimulationError, attitude_matrices

__all__ = ["LinearModel", "linearize", "CHANNEL_INPUTS", "CHANNEL_OUTPUTS"]

_F = npt.NDArray[np.float64]

#: Inputs of the channel plant, held over a PWM period.
CHANNEL_INPUTS = ("duty", "heater_power_w", "tank_pressure_pa")
#: Outputs of the channel plant.
CHANNEL_OUTPUTS = (
    "thrust_n",
    "chamber_pressure_pa",
    "mean_thrust_n",
    "mean_chamber_pressure_pa",
    "mean_valve_mass_flow_kg_s",
    "mean_nozzle_mass_flow_kg_s",
    "chip_temperature_k",
)
_MEANS = (
    "mean_thrust_n",
    "mean_chamber_pressure_pa",
    "mean_valve_mass_flow_kg_s",
    "mean_nozzle_mass_flow_kg_s",
)

#: The magnitude of each channel state component below which its finite-difference step is
#: not made smaller: a hundredth of its scale (stroke 30 um, coil current V/R 0.39 A, the
#: chamber's liquid 4e-6 kg and vapour ~6e-9 kg at 3 bar, a chip at 400 K).
_STATE_FLOOR = np.array([3e-7, 4e-3, 4e-8, 6e-11, 4.0])


@dataclass(frozen=True)
class LinearModel:
    """A linear state-space model about an operating point.

    ``x' = A (x - x0) + B (u - u0)`` (continuous, ``dt is None``) or
    ``x_{k+1} - x0 = A (x_k - x0) + B (u_k - u0)`` (discrete, sample time ``dt`` s), and
    ``y - y0 = C (x - x0) + D (u - u0)``; SI units as in the names.
    """

    A: _F
    B: _F
    C: _F
    D: _F
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    x0: _F
    u0: _F
    y0: _F
    dt: float | None
    #: How the model was obtained, and its step sizes.
    method: str
    #: Finite-difference check: the largest change of an entry of [A B; C D] when every
    #: step is halved, relative to the largest entry of its row, each column in units of its
    #: variable's scale (NaN: analytic model).
    step_halving_change: float = float("nan")
    #: Newton residual of the fixed point, per state, relative to the state's scale.
    fixed_point_residual: float = float("nan")
    extra: dict[str, Any] = field(default_factory=dict)

    def index(self, kind: Literal["state", "input", "output"], name: str) -> int:
        """Position of a state, input or output by name (``ValueError`` if unknown)."""
        names = {"state": self.state_names, "input": self.input_names, "output": self.output_names}[kind]
        if name not in names:
            raise ValueError(f"{kind} {name!r}: not one of {list(names)}")
        return names.index(name)

    def select(self, inputs: Sequence[str], outputs: Sequence[str]) -> LinearModel:
        """The model with only the named inputs and outputs (all states)."""
        iu = [self.index("input", n) for n in inputs]
        iy = [self.index("output", n) for n in outputs]
        return LinearModel(
            A=self.A,
            B=self.B[:, iu],
            C=self.C[iy, :],
            D=self.D[np.ix_(iy, iu)],
            state_names=self.state_names,
            input_names=tuple(inputs),
            output_names=tuple(outputs),
            x0=self.x0,
            u0=self.u0[iu],
            y0=self.y0[iy],
            dt=self.dt,
            method=self.method,
            step_halving_change=self.step_halving_change,
            fixed_point_residual=self.fixed_point_residual,
            extra=self.extra,
        )

    def dc_gain(self) -> _F:
        """Steady-state gain (outputs x inputs): ``C (I - A)^-1 B + D`` (discrete) or
        ``D - C A^-1 B`` (continuous)."""
        n = self.A.shape[0]
        if self.dt is None:
            return np.asarray(self.D - self.C @ np.linalg.solve(self.A, self.B), dtype=np.float64)
        return np.asarray(self.C @ np.linalg.solve(np.eye(n) - self.A, self.B) + self.D, dtype=np.float64)

    def step(self, input_name: str, amplitude: float, periods: int) -> _F:
        """Discrete models: the output deviations (``periods`` x outputs) at the period
        starts ``k = 0 .. periods-1`` for a step of ``amplitude`` in ``input_name`` applied
        from ``k = 0``, from the operating point."""
        if self.dt is None:
            raise ValueError("step: a discrete model only (use to_scipy() / to_control() for a continuous one)")
        j = self.index("input", input_name)
        x = np.zeros(self.A.shape[0])
        u = np.zeros(self.B.shape[1])
        u[j] = amplitude
        out = np.empty((periods, self.C.shape[0]))
        for k in range(periods):
            out[k] = self.C @ x + self.D @ u
            x = self.A @ x + self.B @ u
        return out

    def to_scipy(self) -> Any:
        """A ``scipy.signal.StateSpace`` (with ``dt`` for a discrete model: a ``dlti``)."""
        signal: Any = require("scipy.signal", "scipy", "LinearModel.to_scipy")
        if self.dt is None:
            return signal.StateSpace(self.A, self.B, self.C, self.D)
        return signal.StateSpace(self.A, self.B, self.C, self.D, dt=self.dt)

    def to_control(self) -> Any:
        """A python-control ``StateSpace`` with the state, input and output names (sample
        time ``dt``, or continuous). python-control reserves ``.`` in signal names (for
        subsystems): each ``.`` of a name is ``_`` there (``valve.position_m`` ->
        ``valve_position_m``)."""
        control: Any = require("control", "control", "LinearModel.to_control")
        dt: float = 0.0 if self.dt is None else self.dt
        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            dt,
            states=[_control_name(n) for n in self.state_names],
            inputs=[_control_name(n) for n in self.input_names],
            outputs=[_control_name(n) for n in self.output_names],
        )


def _control_name(name: str) -> str:
    return name.replace(".", "_")


def linearize(
    scenario: Scenario,
    *,
    plant: Literal["channel", "attitude"] = "channel",
    thruster: int = 0,
    duty: float | None = None,
    thrust_n: float | None = None,
    heater_power_w: float | None = None,
    tank_pressure_pa: float | None = None,
    relative_step: float = 1e-3,
    rtol: float = 1e-10,
    atol_scale: float = 1e-3,
) -> LinearModel:
    """The linear model of ``scenario``'s ``plant`` about an operating point.

    Channel plant (thruster ``thruster``): the operating point is the periodic steady state
    at ``duty`` (or the duty whose steady mean thrust is ``thrust_n``; one of the two),
    ``heater_power_w`` (default: the steady power of the scenario's heater drive; a sampled
    PI drive holds its set point, so the power that holds it there) and
    ``tank_pressure_pa`` (default: the scenario's initial). The period map is integrated at
    ``rtol`` (absolute tolerances the simulator's times ``atol_scale``) and differentiated
    by central differences with steps ``relative_step`` times each value's magnitude
    (docs/model.md §10b says why 1e-3). Returns a discrete model, ``dt = 1 / f_PWM``.

    Attitude plant: the rigid body about a rest attitude, continuous (``dt = None``);
    inputs the thrusts of the layout's thrusters.
    """
    if plant == "attitude":
        return _attitude(scenario)
    if plant != "channel":
        raise ValueError(f"plant = {plant!r}: must be 'channel' or 'attitude'")
    if (duty is None) == (thrust_n is None):
        raise ValueError("linearize: give exactly one of duty and thrust_n for the channel's operating point")
    if not (isinstance(relative_step, float | int) and 1e-6 <= relative_step <= 1e-1):
        raise ValueError(f"relative_step = {relative_step}: must be in [1e-6, 0.1]")
    pm = PeriodMap(scenario, thruster, rtol=rtol, atol_scale=atol_scale)
    p_t = pm.tank_pressure_pa if tank_pressure_pa is None else float(tank_pressure_pa)
    if duty is not None and not 0.0 < duty < 1.0:
        raise ValueError(f"duty = {duty}: must be in (0, 1) (open: the derivative needs both sides)")
    drive = _drive_mode(scenario, thruster)
    x = pm.initial_state()
    if duty is None:
        assert thrust_n is not None
        d0, x, power = _duty_for_thrust(pm, thrust_n, heater_power_w, drive, scenario, thruster, p_t)
    else:
        d0 = float(duty)
        x, power = _fixed_point_with_heater(pm, x, d0, heater_power_w, drive, scenario, thruster, p_t)
    u0 = np.array([d0, power, p_t])
    x, residual = _newton(pm, x, u0, relative_step)
    jac, y0 = _jacobian(pm, x, u0, relative_step)
    jac_half, _ = _jacobian(pm, x, u0, relative_step / 2)
    # Each column in units of its variable's scale (the step's `max(|z|, floor)`), so that
    # no input's unit hides a change of the others in a row.
    col = _steps(x, u0, 1.0)
    row_scale = np.maximum(np.abs(jac * col).max(axis=1, keepdims=True), np.finfo(float).tiny)
    halving_entries = np.abs((jac - jac_half) * col) / row_scale
    halving = float(np.max(halving_entries))
    n = 5
    return LinearModel(
        A=jac[:n, :n],
        B=jac[:n, n:],
        C=jac[n:, :n],
        D=jac[n:, n:],
        state_names=tuple(pm.state_names),
        input_names=CHANNEL_INPUTS,
        output_names=CHANNEL_OUTPUTS,
        x0=x,
        u0=u0,
        y0=y0,
        dt=pm.period_s,
        method=(
            "discrete period map of one PWM period (vlm.PeriodMap, rtol "
            f"{rtol:g}, atol_scale {atol_scale:g}), central differences with steps "
            f"{relative_step:g} x max(|value|, floor) at its fixed point"
        ),
        step_halving_change=halving,
        fixed_point_residual=residual,
        # Per entry of [A B; C D], the change that `step_halving_change` is the largest of.
        extra={"thruster": thruster, "heater_drive": drive, "step_halving": halving_entries},
    )


def _drive_field(scenario: Scenario, thruster: int, key: str) -> Any:
    """A field of thruster ``thruster``'s heater drive (its override, else the shared one)."""
    own = scenario.get(f"thrusters[{thruster}].heater_drive")
    if isinstance(own, dict) and key in own:
        return own[key]
    return scenario.get(f"heater_drive.{key}")


def _drive_mode(scenario: Scenario, thruster: int) -> str:
    return str(_drive_field(scenario, thruster, "mode"))


def _outputs(pm: PeriodMap, x: _F, u: _F) -> tuple[_F, _F]:
    """The map's next state and the outputs at ``(x, u)``."""
    r = pm.advance(x, float(u[0]), float(u[1]), float(u[2]))
    s = pm.sampled(x, float(u[2]))
    means = [float(r[k]) for k in _MEANS]  # type: ignore[literal-required]
    y = np.array([s["thrust_n"], s["chamber_pressure_pa"], *means, float(x[4])], dtype=np.float64)
    return np.asarray(r["state"], dtype=np.float64), y


def _steps(x: _F, u: _F, relative_step: float) -> _F:
    floor = np.concatenate([_STATE_FLOOR, [1e-2, 1e-3, 1e3]])
    h: _F = relative_step * np.maximum(np.abs(np.concatenate([x, u])), floor)
    return h


def _jacobian(pm: PeriodMap, x: _F, u: _F, relative_step: float) -> tuple[_F, _F]:
    """Central differences of ``[Phi; g]`` in ``[x; u]``: the (5+7) x (5+3) Jacobian and
    ``g(x, u)``. A component at its lower bound (a seated plunger, no current) is
    differenced one-sided forward, second order (three points)."""
    z0 = np.concatenate([x, u])
    h = _steps(x, u, relative_step)
    nx = len(x)
    f0 = np.concatenate(_outputs(pm, x, u))
    jac = np.empty((len(f0), len(z0)))
    for j in range(len(z0)):
        def at(dz: float) -> _F:
            z = z0.copy()
            z[j] += dz
            return np.concatenate(_outputs(pm, z[:nx], z[nx:]))

        if j < 4 and z0[j] - h[j] < 0.0:
            # Forward, second order: (-3 f0 + 4 f(h) - f(2h)) / (2h).
            jac[:, j] = (-3.0 * f0 + 4.0 * at(h[j]) - at(2.0 * h[j])) / (2.0 * h[j])
        else:
            jac[:, j] = (at(h[j]) - at(-h[j])) / (2.0 * h[j])
    return jac, f0[nx:]


def _newton(pm: PeriodMap, x: _F, u: _F, relative_step: float) -> tuple[_F, float]:
    """Newton's method on ``Phi(x, u) - x = 0`` from ``x``; returns the fixed point and the
    largest residual relative to each state's scale."""
    scale = np.maximum(np.abs(x), _STATE_FLOOR)
    for _ in range(8):
        fx, _ = _outputs(pm, x, u)
        r = fx - x
        res = float(np.max(np.abs(r) / scale))
        if res < 1e-11:
            return x, res
        jac, _ = _jacobian(pm, x, u, relative_step)
        # In units of each state's scale: the raw matrix spans 1e-7 to 1e7 (kelvin per
        # kilogram of vapour), which would hide the chip's slow direction (A - I = -4e-5).
        a = (jac[:5, :5] - np.eye(5)) * scale / scale[:, None]
        dx = scale * np.linalg.lstsq(a, -r / scale, rcond=1e-12)[0]
        # Plunger position, current and the chamber's masses are not negative: a fixed point
        # on that bound (a dry chamber) stays on it.
        x = x + dx
        x[:4] = np.maximum(x[:4], 0.0)
        scale = np.maximum(np.abs(x), _STATE_FLOOR)
    fx, _ = _outputs(pm, x, u)
    res = float(np.max(np.abs(fx - x) / scale))
    if res > 1e-8:
        raise SimulationError(f"linearize: no periodic steady state found (relative residual {res:.2e})")
    return x, res


def _settle(pm: PeriodMap, x: _F, duty: float, power: float | None, p_t: float, periods: int) -> tuple[_F, float]:
    mean_power = 0.0
    for _ in range(periods):
        r = pm.advance(x, duty, power, p_t)
        x = np.asarray(r["state"], dtype=np.float64)
        mean_power = float(r["mean_heater_power_w"])
    return x, mean_power


def _fixed_point_with_heater(
    pm: PeriodMap,
    x: _F,
    duty: float,
    heater_power_w: float | None,
    drive: str,
    scenario: Scenario,
    thruster: int,
    p_t: float,
) -> tuple[_F, float]:
    """A state near the periodic steady state at ``duty`` and the heater power held there."""
    if heater_power_w is not None:
        x, _ = _settle(pm, x, duty, float(heater_power_w), p_t, 60)
        return x, float(heater_power_w)
    if drive == "pi":
        # The PI holds its set point: the power that keeps the chip there, by Newton on T
        # (from 0.1 W, the order of the holding power of (23) at 400 K, 31 mW).
        t_set = float(_drive_field(scenario, thruster, "temperature_k"))
        x[4] = t_set
        power = 0.1
        x, _ = _settle(pm, x, duty, power, p_t, 60)
        for _ in range(6):
            x[4] = t_set
            t1 = pm.advance(x, duty, power, p_t)["state"][4]
            dp = 1e-3 * max(power, 1e-3)
            t2 = pm.advance(x, duty, power + dp, p_t)["state"][4]
            power -= (t1 - t_set) / ((t2 - t1) / dp)
        x[4] = t_set
        return x, power
    # The drive's own law in the loop: settle the chamber, Newton on the whole state with
    # the law (the heater power follows the chip temperature), then hold that power.
    x, _ = _settle(pm, x, duty, None, p_t, 60)
    for _ in range(8):
        f1 = pm.advance(x, duty, None, p_t)
        r = np.asarray(f1["state"]) - x
        if abs(r[4]) < 1e-10 * x[4]:
            break
        dt = 1e-3
        x2 = x.copy()
        x2[4] += dt
        f2 = pm.advance(x2, duty, None, p_t)
        slope = (f2["state"][4] - x2[4] - r[4]) / dt
        x[4] -= r[4] / slope
        x, _ = _settle(pm, x, duty, None, p_t, 2)
    power = float(pm.advance(x, duty, None, p_t)["mean_heater_power_w"])
    return x, power


def _duty_for_thrust(
    pm: PeriodMap,
    thrust_n: float,
    heater_power_w: float | None,
    drive: str,
    scenario: Scenario,
    thruster: int,
    p_t: float,
) -> tuple[float, _F, float]:
    """The duty whose periodic steady state has mean thrust ``thrust_n`` (secant method on
    the fixed points), with that state and the heater power."""
    if not thrust_n > 0.0:
        raise ValueError(f"thrust_n = {thrust_n}: must be > 0")

    def mean_thrust(d: float) -> tuple[float, _F, float]:
        x, power = _fixed_point_with_heater(pm, pm.initial_state(), d, heater_power_w, drive, scenario, thruster, p_t)
        u = np.array([d, power, p_t])
        x, _ = _newton(pm, x, u, 1e-3)
        return float(pm.advance(x, d, power, p_t)["mean_thrust_n"]), x, power

    d_a, d_b = 0.3, 0.6
    f_a, _, _ = mean_thrust(d_a)
    f_b, x, power = mean_thrust(d_b)
    for _ in range(20):
        if f_b == f_a:
            break
        d_new = min(max(d_b + (thrust_n - f_b) * (d_b - d_a) / (f_b - f_a), 0.02), 0.98)
        d_a, f_a = d_b, f_b
        d_b = d_new
        f_b, x, power = mean_thrust(d_b)
        if abs(f_b - thrust_n) <= 1e-9 * thrust_n:
            return d_b, x, power
    if abs(f_b - thrust_n) > 1e-6 * thrust_n:
        raise ValueError(f"thrust_n = {thrust_n}: no duty in (0, 1) reaches it in steady state (last {f_b:.4g} N)")
    return d_b, x, power


def _attitude(scenario: Scenario) -> LinearModel:
    """The rigid body about rest: ``theta' = omega``, ``J omega' = B F`` (the gyroscopic
    term ``omega x J omega`` is of second order at zero rate and drops out)."""
    m = attitude_matrices(scenario)
    inertia = np.asarray(m["inertia_kg_m2"], dtype=np.float64)
    torque = np.asarray(m["torque_matrix_m"], dtype=np.float64)
    n = torque.shape[1]
    a = np.zeros((6, 6))
    a[:3, 3:] = np.eye(3)
    b = np.zeros((6, n))
    b[3:, :] = np.linalg.solve(inertia, torque)
    c = np.eye(6)
    axes = ("x", "y", "z")
    return LinearModel(
        A=a,
        B=b,
        C=c,
        D=np.zeros((6, n)),
        state_names=tuple(f"attitude.angle_rad.{s}" for s in axes) + tuple(f"attitude.rate_rad_s.{s}" for s in axes),
        input_names=tuple(f"thruster{c}.thrust_n" for c in range(n)),
        output_names=tuple(f"attitude.angle_rad.{s}" for s in axes) + tuple(f"attitude.rate_rad_s.{s}" for s in axes),
        x0=np.zeros(6),
        u0=np.zeros(n),
        y0=np.zeros(6),
        dt=None,
        method="analytic: rigid body (8), (10) about rest (rates zero), small rotation angles",
        extra={"inertia_kg_m2": inertia, "torque_matrix_m": torque},
    )
