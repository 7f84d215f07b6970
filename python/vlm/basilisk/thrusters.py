"""vlm's thrusters inside a Basilisk simulation: :class:`VlmThrusters`, a Basilisk module.

Basilisk owns the orbit, the environment, the spacecraft body and the flight software; vlm
owns the propulsion: the tank, the valves, the chambers and the chips of a scenario, run in
vlm's propulsion-only mode (docs/model.md §9, ``"body": "external"``). At every task step the
module

1. reads the thrusters' on-times from ``onTimeInMsg`` (a ``THRArrayOnTimeCmdMsg``, what
   ``thrFiringRemainder`` and ``thrFiringSchmitt`` write), with Basilisk's meaning: a new
   message fires thruster ``i`` for ``OnTimeRequest[i]`` seconds from the task time, replacing
   what was left of the previous command;
2. drives vlm's valves with it period by period (vlm's ``on_time`` command: what is left of
   the request, at most one PWM period, from each period start) and advances vlm by the task
   step;
3. writes the step's **exact mean** force and torque on the body, in body axes, to
   ``cmdForceOutMsg`` (``CmdForceBodyMsg``) and ``cmdTorqueOutMsg`` (``CmdTorqueBodyMsg``) for
   an ``extForceTorque`` effector: the difference of vlm's impulse quadratures over the step
   divided by the step (not a sample of the force), so that the body takes exactly vlm's
   linear and angular impulse;
4. writes one ``THROutputMsg`` per thruster (``thrusterOutMsgs``): the step's mean thrust,
   force and torque, its thrust factor against the full thrust (``max_thrust_n``), position
   and direction, for Basilisk's logs.

It also writes ``thrConfigOutMsg`` (a ``THRArrayConfigMsg``: positions, directions and the
full thrust) for flight software such as ``thrForceMapping`` and ``thrFiringRemainder``.

**Frames and timing.** vlm's thruster positions are taken from Basilisk's body point ``B``
(the torque written is about ``B``; with the hub's centre of mass at ``B``, about the centre
of mass as in vlm). The force written at task time ``t_k`` is the mean over
``[t_k, t_k + dt]``: Basilisk applies it over that interval when the spacecraft runs before
this module and this module before the ``extForceTorque`` effector in the task (higher
priority first; the spacecraft integrates up to ``t_k`` in its own update). Flight software
that runs before this module at ``t_k`` acts at ``t_k``. The task step must be a whole
number of vlm's PWM periods: vlm's valves switch at period starts. vlm's run lasts the
scenario's ``duration_s`` (or the one given): the call at that time (Basilisk's last, at its
stop time) writes no force, since nothing after it is simulated, and a call after it raises.

**Errors.** A message that commands a thruster the scenario does not have, or an on-time
that is negative or not finite, raises ``ValueError`` naming the entry, and the vlm run is left
as it was; Basilisk prints the error and ``ExecuteSimulation`` raises. The module's ``simulation``
(a :class:`vlm.Simulation`) remains usable: its state, samples, summary and ``to_run()`` (the
whole co-simulated propulsion run with vlm's signals), and its ``command`` for the levels
Basilisk has no message for (heaters, faults).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

import vlm
from vlm._extras import require

_basilisk_messaging: Any = require("Basilisk.architecture.messaging", "basilisk", "vlm.basilisk.VlmThrusters")
from Basilisk.architecture import sysModel  # noqa: E402
from Basilisk.utilities import fswSetupThrusters  # noqa: E402

messaging: Any = _basilisk_messaging

__all__ = ["VlmThrusters", "propulsion_scenario"]

#: Command kinds that drive the valves: Basilisk's on-times take that level, so the
#: scenario's own commands of these kinds are dropped by :func:`propulsion_scenario`.
_DRIVE_KINDS = frozenset({"attitude", "torque", "thrust", "duty", "on_time"})


def propulsion_scenario(scenario: vlm.Scenario, duration_s: float | None = None) -> vlm.Scenario:
    """``scenario`` in propulsion-only mode for another simulator's body: ``"body":
    "external"``, no initial rate (the body's state is the other simulator's), and only the
    commands that do not drive the valves (heaters, faults), since the valves are driven from
    outside. ``duration_s`` (default: the scenario's) must cover the co-simulation."""
    doc = json.loads(scenario.to_json())
    commands = [c for c in doc.get("commands", []) if c.get("kind") not in _DRIVE_KINDS]
    overrides: dict[str, Any] = {"body": "external", "commands": commands, "initial.rate_rad_s": [0.0, 0.0, 0.0]}
    if duration_s is not None:
        overrides["duration_s"] = float(duration_s)
    return scenario.with_overrides(overrides)


class VlmThrusters(sysModel.SysModel):  # type: ignore[misc]
    """vlm's thruster system as a Basilisk module (module docs).

    ``scenario`` is any vlm scenario; the module flies :func:`propulsion_scenario` of it
    (``duration_s`` as there). ``task_step_s`` is the step of the task the module is added to,
    a whole number of the scenario's PWM periods. ``log_rate_hz`` is the rate of vlm's own
    record of the run (``simulation.to_run()``; default: one sample per task step, the least
    the module needs, and at most the PWM rate). ``max_thrust_n`` is the full thrust the
    configuration message and the thrust factors give (default: the scenario's
    ``attitude_control.max_thrust_n``); flight software that turns forces into on-times, as
    ``thrFiringRemainder`` does, needs the thrust a valve held open delivers:
    ``vlm.characterize(...).summary["steady_thrust_n"]``. ``thruster_messages=False`` leaves
    the per-thruster ``THROutputMsg`` unwritten: Basilisk's Python message fields cost about
    4 us each, and these are half of what the module costs per step (docs/performance.md).
    """

    def __init__(
        self,
        scenario: vlm.Scenario,
        task_step_s: float,
        *,
        duration_s: float | None = None,
        log_rate_hz: float | None = None,
        max_thrust_n: float | None = None,
        thruster_messages: bool = True,
    ) -> None:
        super().__init__()
        self.ModelTag = "vlmThrusters"
        self.scenario = propulsion_scenario(scenario, duration_s)
        self._n = len(self.scenario.get("thrusters"))
        self._period_s = 1.0 / float(self.scenario.get("valve.pwm_frequency_hz"))
        periods = task_step_s / self._period_s
        if not (math.isfinite(task_step_s) and task_step_s > 0.0 and abs(periods - round(periods)) <= 1e-9 * periods):
            raise ValueError(
                f"task_step_s = {task_step_s}: must be a whole number of PWM periods of {self._period_s} s"
                f" (valve.pwm_frequency_hz = {1.0 / self._period_s})"
            )
        self._periods_per_step = round(periods)
        self._step_s = self._periods_per_step * self._period_s
        self._step_ns = round(task_step_s * 1e9)
        self._log_rate_hz = 1.0 / self._step_s if log_rate_hz is None else float(log_rate_hz)
        geometry = [(np.asarray(t["position_m"], float), np.asarray(t["direction"], float)) for t in self.scenario.get("thrusters")]
        self._position_m = np.array([p for p, _ in geometry])
        self._direction = np.array([d / np.linalg.norm(d) for _, d in geometry])
        self._arm = np.cross(self._position_m, self._direction)
        self._thruster_messages = thruster_messages
        self._max_thrust_n = float(self.scenario.get("attitude_control.max_thrust_n") if max_thrust_n is None else max_thrust_n)
        if not (math.isfinite(self._max_thrust_n) and self._max_thrust_n > 0.0):
            raise ValueError(f"max_thrust_n = {self._max_thrust_n}: must be a thrust > 0 N")

        self.onTimeInMsg = messaging.THRArrayOnTimeCmdMsgReader()
        self.cmdForceOutMsg = messaging.CmdForceBodyMsg()
        self.cmdTorqueOutMsg = messaging.CmdTorqueBodyMsg()
        self.thrusterOutMsgs = [messaging.THROutputMsg() for _ in range(self._n)]
        self._force = messaging.CmdForceBodyMsgPayload()
        self._torque = messaging.CmdTorqueBodyMsgPayload()
        self._thruster_out = []
        for c in range(self._n):
            out = messaging.THROutputMsgPayload()
            out.maxThrust = self._max_thrust_n
            out.thrusterLocation = self._position_m[c].tolist()
            out.thrusterDirection = self._direction[c].tolist()
            self._thruster_out.append(out)
        fswSetupThrusters.clearSetup()
        for p, d in geometry:
            fswSetupThrusters.create([float(x) for x in p], [float(x) for x in d / np.linalg.norm(d)], self._max_thrust_n)
        self.thrConfigOutMsg = fswSetupThrusters.writeConfigMessage()
        fswSetupThrusters.clearSetup()
        self._start()

    def _start(self) -> None:
        self.simulation = vlm.Simulation(self.scenario, log_rate_hz=self._log_rate_hz)
        self._remaining_s = np.zeros(self._n)
        self._written = False
        self._thrust_written_n = [0.0] * self._n
        self._last_command_ns: int | None = None
        self._impulse = self._impulses()

    @property
    def thruster_count(self) -> int:
        """The scenario's thrusters: entries ``0..thruster_count - 1`` of the on-time message."""
        return self._n

    def Reset(self, CurrentSimNanos: int) -> None:
        """Starts vlm's run again at Basilisk's time ``CurrentSimNanos`` (which must be 0: vlm's
        runs start at t = 0)."""
        if CurrentSimNanos != 0:
            raise ValueError(f"Reset at {CurrentSimNanos * 1e-9} s: vlm's run starts at t = 0 (reset the whole simulation)")
        self._start()
        # vlm's valves are Basilisk's from the start: closed until the first on-time.
        self.simulation.command("on_time", on_time_s=[0.0] * self._n)

    def UpdateState(self, CurrentSimNanos: int) -> None:
        """Reads the on-time command, advances vlm by the task step and writes the step's
        mean force and torque (module docs)."""
        t_s = self.simulation.time_s
        if self.simulation.finished and CurrentSimNanos * 1e-9 > t_s + 0.5 * self._period_s:
            raise ValueError(
                f"UpdateState at {CurrentSimNanos * 1e-9} s: vlm's scenario ends at {t_s} s; give VlmThrusters"
                " a duration_s that covers the Basilisk run"
            )
        if abs(CurrentSimNanos * 1e-9 - t_s) > 0.5 * self._period_s:
            raise ValueError(
                f"UpdateState at {CurrentSimNanos * 1e-9} s with vlm's run at {t_s} s: the module must run"
                f" every task_step_s = {self._step_s} s from t = 0"
            )
        self._read_command()
        if self.simulation.finished:
            # Basilisk's last call at its stop time: what follows is not simulated. A call
            # after it is refused above (vlm's run is over).
            self._write(CurrentSimNanos)
            return
        for _ in range(self._periods_per_step):
            on = np.minimum(self._remaining_s, self._period_s)
            if np.any(on > 0.0):
                # An on_time command drives the valves for one period, then vlm keeps them
                # shut until the next command: periods with nothing to fire need none.
                self.simulation.command("on_time", on_time_s=[float(x) for x in on])
                self._remaining_s = np.maximum(self._remaining_s - self._period_s, 0.0)
            self.simulation.step()
        self._write(CurrentSimNanos)

    def _read_command(self) -> None:
        """Takes a new on-time message, checked whole before it changes anything."""
        if not (self.onTimeInMsg.isLinked() and self.onTimeInMsg.isWritten()):
            return
        written = int(self.onTimeInMsg.timeWritten())
        if written == self._last_command_ns:
            return
        request = np.asarray(self.onTimeInMsg().OnTimeRequest, dtype=np.float64)
        bad = [i for i, x in enumerate(request) if not (math.isfinite(x) and x >= 0.0)]
        if bad:
            i = bad[0]
            raise ValueError(f"THRArrayOnTimeCmdMsg.OnTimeRequest[{i}] = {request[i]}: an on-time must be finite and >= 0 s")
        extra = [i for i in range(self._n, len(request)) if request[i] != 0.0]
        if extra:
            i = extra[0]
            raise ValueError(
                f"THRArrayOnTimeCmdMsg.OnTimeRequest[{i}] = {request[i]} s: the scenario has {self._n} thrusters"
                f" (entries 0..{self._n - 1}); the message is for another thruster count"
            )
        self._last_command_ns = written
        self._remaining_s = request[: self._n].copy()

    def _impulses(self) -> npt.NDArray[np.float64]:
        """Per thruster the impulse so far, N s (vlm's quadratures)."""
        s = self.simulation.state
        return np.array([s[f"channel[{c}].impulse_n_s"] for c in range(self._n)])

    def _write(self, now_ns: int) -> None:
        impulse = self._impulses()
        thrust_n = (impulse - self._impulse) / self._step_s
        self._impulse = impulse
        force_b = self._direction * thrust_n[:, None]
        torque_b = self._arm * thrust_n[:, None]
        # The payloads are made once and only their changing fields set, through the field's
        # own setter: Basilisk's guard against misspelt fields (`protectSetAttr`) reads the field
        # first, which doubles the cost of what is most of the module's time at a 5 ms step.
        put = object.__setattr__
        put(self._force, "forceRequestBody", force_b.sum(axis=0).tolist())
        self.cmdForceOutMsg.write(self._force, now_ns, self.moduleID)
        put(self._torque, "torqueRequestBody", torque_b.sum(axis=0).tolist())
        self.cmdTorqueOutMsg.write(self._torque, now_ns, self.moduleID)
        for c, (msg, out) in enumerate(zip(self.thrusterOutMsgs, self._thruster_out)):
            if not self._thruster_messages:
                break
            f = float(thrust_n[c])
            if f == self._thrust_written_n[c] and self._written:
                continue  # unchanged (a thruster at rest): the message holds the same values
            self._thrust_written_n[c] = f
            put(out, "thrustFactor", f / self._max_thrust_n)
            put(out, "thrustForce", f)
            put(out, "thrustForce_B", force_b[c].tolist())
            put(out, "thrustTorquePntB_B", torque_b[c].tolist())
            msg.write(out, now_ns, self.moduleID)
        self._written = True

    def on_time_request(self) -> Sequence[float]:
        """What is left of the current on-time command per thruster, s."""
        return [float(x) for x in self._remaining_s]
