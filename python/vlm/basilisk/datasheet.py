"""Export of the thruster datasheet to Basilisk's own thruster effector (re-exported by
:mod:`vlm.basilisk`).

:func:`export` turns a :class:`vlm.Datasheet` into a small JSON-able document (format
``vlm-basilisk-thruster/1``), one entry per tank pressure:

- ``max_thrust_n``: the steady thrust at duty 1 (Basilisk ``MaxThrust``);
- ``steady_isp_s``: the steady specific impulse there (``steadyIsp``);
- ``min_on_time_s``: the shortest command that opens the valve (``MinOnTime``: Basilisk
  ignores shorter commands, as the valve does);
- ``on_ramp``: ``[[t_s, thrust_factor], ...]`` after the command's start: the step
  response's build-up normalised by the steady thrust, made monotone (running maximum) and
  sampled where the factor passes fixed levels (Basilisk inverts the ramps,
  ``thrFactorToTime``, to restart one mid-way, so they must be monotone);
- ``off_ramp``: after the command's end, *pulse-consistent*: Basilisk's ramp factor depends
  only on the time since the edge and the factor reached, while vlm's tail-off after a short
  pulse (dry chamber, valve barely open) is not the step's (at 5 bar a chamber full of
  liquid that boils off for a second). The off-ramp is built so that a single pulse of each
  tabulated on-time, which ends at the on-ramp's factor there, tails off with exactly vlm's
  remaining impulse (:func:`_off_ramp`); between the tabulated on-times it interpolates.
  ``step_off_ramp`` keeps the step's own normalised tail-off for reference;
- ``IspFactor`` is 1 along both ramps.

:func:`write` / :func:`read` store it as JSON; :func:`thruster_config` builds a Basilisk
``THRSimConfig`` from it at a tank pressure: ``MaxThrust``, ``steadyIsp`` and
``MinOnTime`` interpolated linearly between the two nearest tabulated pressures, the ramps
of the nearest one. Basilisk is imported only there and in :func:`pulse_impulses`, when they
are called (the ``basilisk`` extra: ``pip install 'vlm-propulsion[basilisk]'``, or ``pip
install bsk``), so that ``import vlm`` stays light.

Limits of the mapping (docs/validation.md §12): the off-ramp is calibrated on single pulses
from rest, so pulses that follow each other closer than a tail-off are approximate; and the
effector honours an on-time only to its integration step.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from vlm._extras import require
from vlm.datasheet import Datasheet

__all__ = ["FORMAT", "export", "pulse_impulses", "read", "thruster_config", "write"]

FORMAT = "vlm-basilisk-thruster/1"

# Levels of the thrust factor at which a ramp is sampled: fine at both ends, where the
# delay and the slow approach to steady thrust are.
_LEVELS: npt.NDArray[np.float64] = np.unique(
    np.concatenate([10.0 ** np.arange(-12, -2), [3e-3], np.linspace(0.01, 0.99, 99), [0.995, 0.999, 0.9999]])
)


def _ramp(
    trace: npt.NDArray[np.float64], steady_n: float, rising: bool, times: Sequence[float] = ()
) -> list[list[float]]:
    """``[[t, factor], ...]`` of a monotone ramp through ``trace`` (``(t, F)`` rows), sampled
    where the factor passes the levels and (rising) at ``times``."""
    t = trace[:, 0]
    f = trace[:, 1] / steady_n
    if rising:
        mono = np.minimum(np.maximum.accumulate(f), 1.0)
        levels = _LEVELS
    else:
        mono = np.maximum(np.minimum.accumulate(np.minimum(f, 1.0)), 0.0)
        levels = 1.0 - _LEVELS
    points: list[list[float]] = [[0.0, 0.0 if rising else 1.0]]
    for level in levels:
        reached = np.nonzero(mono >= level)[0] if rising else np.nonzero(mono <= level)[0]
        if len(reached) == 0:
            break
        k = int(reached[0])
        if k == 0:
            continue
        # Linear interpolation between the recorded points around the crossing.
        f0, f1 = mono[k - 1], mono[k]
        tk = float(t[k] if f1 == f0 else t[k - 1] + (level - f0) * (t[k] - t[k - 1]) / (f1 - f0))
        if tk > points[-1][0]:
            points.append([tk, float(level)])
    if rising:
        extra = [(float(x), float(np.interp(x, t, mono))) for x in times if 0.0 < x < t[-1]]
        merged = sorted([(p[0], p[1]) for p in points] + [e for e in extra if e[1] > 0.0])
        points = [[0.0, 0.0]]
        for tk, fk in merged:
            if tk > points[-1][0] and fk > points[-1][1]:
                points.append([tk, fk])
    # The end: steady thrust (on), nothing (off), at the end of the trace.
    end = 1.0 if rising else 0.0
    points.append([max(float(t[-1]), points[-1][0] * (1 + 1e-12) + 1e-12), end])
    return points


def _off_ramp(sheet: Datasheet, k: int, on_ramp: list[list[float]]) -> list[list[float]]:
    """The pulse-consistent off-ramp at pressure index ``k`` (module docs).

    A pulse of on-time ``t_on`` from rest is the step response up to ``t_on``: it ends at the
    factor ``f = F(t_on) / F_ss`` of the build-up (a point of the on-ramp), and of vlm's
    impulse bit ``I(t_on)`` it leaves the tail ``T = I(t_on) - F_ss A(t_on)`` after the
    on-ramp's area ``A(t_on)`` (what Basilisk delivers while the command lasts). Basilisk tails off from ``f``
    along the off-ramp, delivering ``F_ss`` times the ramp's area from ``f`` down. With the
    ramp linear between the points ``(tau_j, f_j)`` (as Basilisk interpolates it), the area
    between two of them is ``(f_j + f_j+1) / 2 (tau_j+1 - tau_j)``, so
    ``tau_j+1 = tau_j + 2 (T_j - T_j+1) / (F_ss (f_j + f_j+1))`` makes every tabulated pulse's
    tail exact, from ``(0, 1)`` with the step's own tail ``T(1)`` down to ``(tau_end, 0)``.
    """
    f_ss = float(sheet.summary["steady_thrust_n"][k])
    ramp = np.array(on_ramp)
    # What Basilisk delivers over the on-ramp up to each time: F_ss times the area under the
    # linear interpolation of its points.
    t_b = ramp[:, 0]
    i_b = f_ss * np.concatenate([[0.0], np.cumsum(0.5 * (ramp[1:, 1] + ramp[:-1, 1]) * np.diff(t_b))])
    tail = sheet.tail_off[k]
    tail_step = float(np.sum(0.5 * (tail[1:, 1] + tail[:-1, 1]) * np.diff(tail[:, 0])))
    points: list[tuple[float, float]] = [(1.0, tail_step)]
    order = np.argsort(sheet.on_time_s)[::-1]
    for j in order:
        t_on = float(sheet.on_time_s[j])
        impulse = float(sheet.pulses["impulse_n_s"][k, j])
        if not impulse > 0.0 or t_on >= t_b[-1]:
            continue
        # The factor Basilisk has reached at t_on: its on-ramp there (a point of it).
        f = float(np.interp(t_on, t_b, ramp[:, 1]))
        rest = impulse - float(np.interp(t_on, t_b, i_b))
        if 0.0 < f < points[-1][0] and 0.0 < rest:
            # Monotone: a smaller factor cannot leave a larger tail (clipped if it would).
            points.append((f, min(rest, points[-1][1])))
    points.append((0.0, 0.0))
    out = [[0.0, 1.0]]
    for (fa, ta), (fb, tb) in zip(points[:-1], points[1:]):
        dtau = 2.0 * (ta - tb) / (f_ss * (fa + fb))
        tau = out[-1][0] + max(dtau, 1e-12)
        out.append([tau, fb])
    return out


def export(sheet: Datasheet) -> dict[str, Any]:
    """The Basilisk thruster definition of a datasheet (module docs)."""
    entries = []
    for k, p in enumerate(sheet.tank_pressure_pa):
        f_ss = float(sheet.summary["steady_thrust_n"][k])
        on_ramp = _ramp(sheet.build_up[k], f_ss, rising=True, times=list(sheet.on_time_s))
        entries.append(
            {
                "tank_pressure_pa": float(p),
                "max_thrust_n": f_ss,
                "steady_isp_s": float(sheet.summary["steady_specific_impulse_s"][k]),
                "min_on_time_s": float(sheet.summary["minimum_on_time_s"][k]),
                "on_ramp": on_ramp,
                "off_ramp": _off_ramp(sheet, k, on_ramp),
                "step_off_ramp": _ramp(sheet.tail_off[k], f_ss, rising=False),
            }
        )
    return {
        "format": FORMAT,
        "scenario": sheet.raw["scenario"],
        "thruster": sheet.raw["options"]["thruster"],
        "pressures": sorted(entries, key=lambda e: e["tank_pressure_pa"]),
    }


def write(sheet: Datasheet, path: str | os.PathLike[str]) -> None:
    """Writes :func:`export` of ``sheet`` to ``path`` as JSON."""
    with open(path, "w", encoding="utf-8") as f:
        json.dump(export(sheet), f, indent=1)


def read(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads an export written by :func:`write` (checks its format)."""
    with open(path, encoding="utf-8") as f:
        doc: dict[str, Any] = json.load(f)
    if doc.get("format") != FORMAT:
        raise ValueError(f"{path}: format = {doc.get('format')!r}: expected {FORMAT!r}")
    return doc


def _interpolated(doc: dict[str, Any], tank_pressure_pa: float | None) -> tuple[float, float, float, dict[str, Any]]:
    entries = doc["pressures"]
    if not entries:
        raise ValueError("pressures: the export has no entries")
    ps = np.array([e["tank_pressure_pa"] for e in entries])
    if tank_pressure_pa is None:
        e = entries[-1]
        return e["max_thrust_n"], e["steady_isp_s"], e["min_on_time_s"], e
    p = float(tank_pressure_pa)
    if not ps[0] <= p <= ps[-1]:
        raise ValueError(f"tank_pressure_pa = {p}: must lie in the tabulated range [{ps[0]}, {ps[-1]}] Pa")
    nearest = entries[int(np.argmin(np.abs(ps - p)))]

    def lerp(key: str) -> float:
        return float(np.interp(p, ps, [e[key] for e in entries]))

    return lerp("max_thrust_n"), lerp("steady_isp_s"), lerp("min_on_time_s"), nearest


def thruster_config(
    doc: dict[str, Any],
    tank_pressure_pa: float | None = None,
    position_m: Sequence[float] = (0.0, 0.0, 0.0),
    direction: Sequence[float] = (1.0, 0.0, 0.0),
) -> Any:
    """A Basilisk ``THRSimConfig`` of the export ``doc`` at ``tank_pressure_pa`` (default:
    the highest tabulated), at ``position_m`` firing along ``direction`` (body frame; the
    force on the body). Needs Basilisk (the ``basilisk`` extra)."""
    thrusterDynamicEffector: Any = require(
        "Basilisk.simulation.thrusterDynamicEffector", "basilisk", "vlm.basilisk.thruster_config"
    )
    f_max, isp, t_min, entry = _interpolated(doc, tank_pressure_pa)
    cfg = thrusterDynamicEffector.THRSimConfig()
    cfg.thrLoc_B = [float(x) for x in position_m]
    d = np.asarray(direction, dtype=np.float64)
    cfg.thrDir_B = [float(x) for x in d / np.linalg.norm(d)]
    cfg.MaxThrust = f_max
    cfg.steadyIsp = isp
    cfg.MinOnTime = t_min

    def pairs(ramp: list[list[float]]) -> Any:
        out = []
        for t, factor in ramp:
            pair = thrusterDynamicEffector.THRTimePair()
            pair.TimeDelta = float(t)
            pair.ThrustFactor = float(factor)
            pair.IspFactor = 1.0
            out.append(pair)
        return thrusterDynamicEffector.ThrusterTimeVector(out)

    cfg.ThrusterOnRamp = pairs(entry["on_ramp"])
    cfg.ThrusterOffRamp = pairs(entry["off_ramp"])
    return cfg


def pulse_impulses(
    doc: dict[str, Any],
    on_times_s: Sequence[float],
    step_s: float,
    tank_pressure_pa: float | None = None,
    gap_s: float | None = None,
) -> npt.NDArray[np.float64]:
    """Fires the pulse train ``on_times_s`` through Basilisk's ``ThrusterDynamicEffector``
    with the export ``doc`` (one thruster through the centre of mass of a 1 kg hub at rest,
    no gravity, task and integration step ``step_s``) and returns the impulse of each pulse,
    N s, as the hub's momentum change ``m dv`` over the pulse and its tail-off.

    Each command is written at a task step; the next pulse starts ``gap_s`` later (default:
    the longer of the on-time plus the off-ramp's length, plus one step).
    """
    messaging: Any = require("Basilisk.architecture.messaging", "basilisk", "vlm.basilisk.pulse_impulses")
    from Basilisk.simulation import spacecraft, thrusterDynamicEffector
    from Basilisk.utilities import SimulationBaseClass, macros

    _, _, _, entry = _interpolated(doc, tank_pressure_pa)
    tail_s = float(entry["off_ramp"][-1][0])
    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("vlm")
    step_ns = macros.sec2nano(step_s)
    proc.addTask(sim.CreateNewTask("vlm_task", step_ns))
    hub = spacecraft.Spacecraft()
    hub.ModelTag = "hub"
    hub.hub.mHub = 1.0
    hub.hub.IHubPntBc_B = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    effector = thrusterDynamicEffector.ThrusterDynamicEffector()
    effector.ModelTag = "vlm_thruster"
    cfg = thruster_config(doc, tank_pressure_pa)
    effector.addThruster(cfg)
    hub.addDynamicEffector(effector)
    payload = messaging.THRArrayOnTimeCmdMsgPayload()
    payload.OnTimeRequest = [0.0]
    cmd = messaging.THRArrayOnTimeCmdMsg().write(payload)
    effector.cmdsInMsg.subscribeTo(cmd)
    sim.AddModelToTask("vlm_task", effector)
    sim.AddModelToTask("vlm_task", hub)
    sim.InitializeSimulation()
    velocity = hub.dynManager.getStateObject(hub.hub.nameOfHubVelocity)
    t_ns = step_ns

    def run_to(t: int) -> None:
        sim.ConfigureStopTime(t)
        sim.ExecuteSimulation()

    run_to(t_ns)
    out = []
    for on in on_times_s:
        v0 = np.array(velocity.getState()).ravel()
        payload = messaging.THRArrayOnTimeCmdMsgPayload()
        payload.OnTimeRequest = [float(on)]
        cmd.write(payload, t_ns)
        gap = gap_s if gap_s is not None else float(on) + tail_s + step_s
        t_ns += int(np.ceil(gap / step_s)) * step_ns
        run_to(t_ns)
        v1 = np.array(velocity.getState()).ravel()
        out.append(float(np.linalg.norm(v1 - v0)) * hub.hub.mHub)
    return np.array(out)
