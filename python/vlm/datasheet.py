"""The thruster datasheet as numpy tables: :func:`characterize`.

The numbers come from ``vlm-core`` (``vlm_core::characterize``; definitions in
docs/model.md section 13): single pulses (impulse bit against on-time), the minimum
on-time and minimum impulse bit, the step response (steady thrust and Isp, valve opening
and closing delays, 10-90 % rise and fall times, the build-up and tail-off traces) and the
steady thrust, mass flow and Isp against PWM duty, at several tank pressures. The same
document is what ``vlm characterize --json`` prints.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from vlm._vlm import Scenario, characterize_json

__all__ = ["Datasheet", "characterize"]

Array = npt.NDArray[np.float64]

_PULSE_FIELDS = (
    "impulse_n_s",
    "expelled_kg",
    "drawn_kg",
    "residual_kg",
    "specific_impulse_s",
    "peak_thrust_n",
    "lift_off_s",
    "reseated_s",
    "end_s",
)
_DUTY_FIELDS = ("thrust_n", "mass_flow_kg_s", "valve_flow_kg_s", "specific_impulse_s", "time_s")
_STEP_FIELDS = (
    "off_at_s",
    "steady_thrust_n",
    "steady_mass_flow_kg_s",
    "steady_valve_flow_kg_s",
    "steady_specific_impulse_s",
    "steady_chamber_pressure_pa",
    "steady_chamber_liquid_kg",
    "opening_delay_s",
    "thrust_delay_s",
    "rise_time_s",
    "closing_delay_s",
    "thrust_off_delay_s",
    "fall_time_s",
)


def _num(x: Any) -> float:
    """A JSON number, or NaN for the ``null`` that stands for NaN."""
    return float("nan") if x is None else float(x)


@dataclass(frozen=True)
class Datasheet:
    """The datasheet of one thruster (arrays indexed ``[pressure, ...]``, SI units).

    - ``tank_pressure_pa`` (P,), ``on_time_s`` (N,), ``duty`` (D,): the grids;
    - ``pulses``: field -> (P, N) array (``impulse_n_s``, ``expelled_kg``, ``drawn_kg``,
      ``residual_kg``, ``specific_impulse_s``, ``peak_thrust_n``, ``lift_off_s``,
      ``reseated_s``, ``end_s``);
    - ``duty_sweep``: field -> (P, D) array (``thrust_n``, ``mass_flow_kg_s``,
      ``valve_flow_kg_s``, ``specific_impulse_s``, ``time_s``) and ``settled`` (bool);
    - ``summary``: field -> (P,) array: the step response's scalars (``steady_thrust_n``,
      ``steady_specific_impulse_s``, ``opening_delay_s``, ``rise_time_s``,
      ``closing_delay_s``, ``fall_time_s``, ...), ``minimum_on_time_s``,
      ``minimum_impulse_bit_n_s`` and ``minimum_impulse_bit_on_time_s``;
    - ``build_up`` / ``tail_off``: per pressure an (n, 2) array of ``(t, thrust)`` after the
      command's start / end;
    - ``raw``: the JSON document itself.
    """

    tank_pressure_pa: Array
    on_time_s: Array
    duty: Array
    pulses: dict[str, Array]
    duty_sweep: dict[str, Array]
    summary: dict[str, Array]
    build_up: list[Array]
    tail_off: list[Array]
    raw: dict[str, Any]

    @classmethod
    def from_json(cls, text: str) -> Datasheet:
        """The datasheet of a JSON document (``vlm characterize --json``, datasheet.json)."""
        raw: dict[str, Any] = json.loads(text)
        ps = raw["pressures"]
        opts = raw["options"]
        pulses = {f: np.array([[_num(p[f]) for p in a["pulses"]] for a in ps]) for f in _PULSE_FIELDS}
        duty: dict[str, Array] = {f: np.array([[_num(d[f]) for d in a["duty"]] for a in ps]) for f in _DUTY_FIELDS}
        duty["settled"] = np.array([[bool(d["settled"]) for d in a["duty"]] for a in ps])
        summary = {f: np.array([_num(a["step"][f]) for a in ps]) for f in _STEP_FIELDS}
        summary["settled"] = np.array([bool(a["step"]["settled"]) for a in ps])
        summary["minimum_on_time_s"] = np.array([_num(a["minimum_on_time_s"]) for a in ps])
        summary["minimum_impulse_bit_n_s"] = np.array([_num(a["minimum_impulse_bit"]["impulse_n_s"]) for a in ps])
        summary["minimum_impulse_bit_on_time_s"] = np.array([_num(a["minimum_impulse_bit"]["on_time_s"]) for a in ps])
        return cls(
            tank_pressure_pa=np.array([float(a["tank_pressure_pa"]) for a in ps]),
            on_time_s=np.array(opts["on_times_s"], dtype=np.float64),
            duty=np.array(opts["duties"], dtype=np.float64),
            pulses=pulses,
            duty_sweep=duty,
            summary=summary,
            build_up=[np.array(a["step"]["build_up"], dtype=np.float64).reshape(-1, 2) for a in ps],
            tail_off=[np.array(a["step"]["tail_off"], dtype=np.float64).reshape(-1, 2) for a in ps],
            raw=raw,
        )


def characterize(
    scenario: Scenario | None = None,
    *,
    thruster: int = 0,
    tank_pressures_pa: Sequence[float] | None = None,
    on_times_s: Sequence[float] | None = None,
    duties: Sequence[float] | None = None,
    rtol: float | None = None,
) -> Datasheet:
    """The datasheet of thruster ``thruster`` of ``scenario`` (default: the paper's).

    Grids left ``None`` take the full datasheet's: 49 on-times from 0.1 to 100 ms
    (log-spaced), duties 0.02, 0.03, 0.05 to 1 by 0.05, and the tank's pressure full, half
    used and 90 % used (each given pressure must lie between the tank's empty and full
    pressures).
    Raises :class:`vlm.ScenarioError` for a bad option (naming it) and
    :class:`vlm.SimulationError` for a numerical failure.
    """
    sc = Scenario.paper() if scenario is None else scenario
    text = characterize_json(
        sc,
        thruster,
        None if tank_pressures_pa is None else [float(p) for p in tank_pressures_pa],
        None if on_times_s is None else [float(t) for t in on_times_s],
        None if duties is None else [float(d) for d in duties],
        rtol,
    )
    return Datasheet.from_json(text)
