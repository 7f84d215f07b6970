"""vlm's thrusters inside Basilisk (vlm.basilisk.VlmThrusters): the body takes exactly vlm's
impulse, step by step, and bad messages are refused with the run left as it was.

The truth for the momentum test is vlm alone: the same on-times given to vlm as a command
schedule (the scenario's ``commands``, split into PWM periods here, independently of the
module) and vlm's own impulse quadratures (the totals of its samples). Basilisk's spacecraft
integrates a constant force over each step exactly, so the only difference allowed is
round-off: the tolerance 1e-9 relative is the issue's requirement; measured: 1.1e-15 (linear)
and 7.6e-16 (angular) at both task steps. The hub's inertia is 1e9 kg m2 so that it turns by
less than 1e-14 rad and the body axes stay the inertial ones (a turning body rotates the force
between the two: at 1e6 kg m2 that alone is 1.1e-12).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

import vlm

from Basilisk.architecture import messaging, sysModel
from Basilisk.simulation import extForceTorque, spacecraft
from Basilisk.utilities import SimulationBaseClass, macros

from vlm.basilisk import VlmThrusters
from vlm.basilisk.thrusters import propulsion_scenario

PERIOD_S = 5e-3
# (time, on-times), on the grid of both task steps tested: a short pulse, pulses longer than a period, a command that replaces one
# still firing (at 0.24 s), and a fourth thruster left alone.
PULSES: list[tuple[float, list[float]]] = [
    (0.02, [3e-3, 0.0, 7e-3, 0.0]),
    (0.10, [0.0, 12e-3, 0.0, 5e-3]),
    (0.20, [60e-3, 0.0, 0.0, 0.0]),
    (0.24, [2e-3, 0.0, 9e-3, 0.0]),
]
DURATION_S = 1.0


class PulseTrain(sysModel.SysModel):  # type: ignore[misc]
    """Writes an on-time message at each of the given task times (as flight software does)."""

    def __init__(self, pulses: list[tuple[float, list[float]]]) -> None:
        super().__init__()
        self.onTimeOutMsg = messaging.THRArrayOnTimeCmdMsg()
        self.pulses = {round(t * 1e9): on for t, on in pulses}

    def UpdateState(self, CurrentSimNanos: int) -> None:
        on = self.pulses.get(CurrentSimNanos)
        if on is not None:
            p = messaging.THRArrayOnTimeCmdMsgPayload()
            p.OnTimeRequest = on
            self.onTimeOutMsg.write(p, CurrentSimNanos, self.moduleID)


def scenario() -> vlm.Scenario:
    return vlm.Scenario.paper().with_overrides({"duration_s": DURATION_S})


def cosim(task_step_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, VlmThrusters]:
    """Times, hub momentum and hub angular momentum (inertial) after each task step."""
    sim = SimulationBaseClass.SimBaseClass()
    step_ns = macros.sec2nano(task_step_s)
    sim.CreateNewProcess("p").addTask(sim.CreateNewTask("dyn", step_ns))
    hub = spacecraft.Spacecraft()
    hub.hub.mHub = 1.0
    hub.hub.IHubPntBc_B = (1e9 * np.eye(3)).tolist()
    ext = extForceTorque.ExtForceTorque()
    hub.addDynamicEffector(ext)
    pulses = PulseTrain(PULSES)
    thrusters = VlmThrusters(scenario(), task_step_s)
    thrusters.onTimeInMsg.subscribeTo(pulses.onTimeOutMsg)
    ext.cmdForceBodyInMsg.subscribeTo(thrusters.cmdForceOutMsg)
    ext.cmdTorqueInMsg.subscribeTo(thrusters.cmdTorqueOutMsg)
    # The order of the module docs: the body, the flight software, vlm, the effector.
    for priority, model in enumerate((ext, thrusters, pulses, hub)):
        sim.AddModelToTask("dyn", model, None, 10 + priority)
    sim.InitializeSimulation()
    velocity = hub.dynManager.getStateObject(hub.hub.nameOfHubVelocity)
    omega = hub.dynManager.getStateObject(hub.hub.nameOfHubOmega)
    n = round(DURATION_S / task_step_s)
    t, p, h = [], [], []
    for k in range(1, n + 1):
        sim.ConfigureStopTime(k * step_ns)
        sim.ExecuteSimulation()
        t.append(k * task_step_s)
        p.append(np.array(velocity.getState()).ravel() * 1.0)
        h.append(1e9 * np.array(omega.getState()).ravel())
    return np.array(t), np.array(p), np.array(h), thrusters


def vlm_alone() -> vlm.Run:
    """The same pulses as vlm's own schedule: per PWM period, what is left of the latest
    request, at most a period (Basilisk's on-time semantics)."""
    commands: list[dict[str, Any]] = []
    remaining = np.zeros(4)
    starts = {round(t / PERIOD_S): on for t, on in PULSES}
    for k in range(round(DURATION_S / PERIOD_S)):
        if k in starts:
            remaining = np.array(starts[k])
        on = np.minimum(remaining, PERIOD_S)
        if k == 0 or np.any(on > 0):
            commands.append({"kind": "on_time", "at_s": k * PERIOD_S, "on_time_s": on.tolist()})
        remaining = np.maximum(remaining - PERIOD_S, 0.0)
    sc = propulsion_scenario(scenario()).with_overrides({"commands": commands})
    return vlm.simulate(sc, log_rate_hz=1.0 / PERIOD_S)


@pytest.fixture(scope="module")
def alone() -> vlm.Run:
    return vlm_alone()


def at(run: vlm.Run, name: str, times: np.ndarray) -> np.ndarray:
    """``run``'s signal ``name[0..2]`` at ``times`` (sample times of the run)."""
    idx = np.searchsorted(run.t, times - 1e-12)
    assert np.allclose(run.t[idx], times, rtol=0, atol=1e-12)
    return np.stack([run.signals[f"{name}.{c}"][idx] for c in "xyz"], axis=1)


@pytest.mark.parametrize("task_step_s", [5e-3, 20e-3])
def test_the_body_takes_exactly_vlms_impulse_at_every_step(alone: vlm.Run, task_step_s: float) -> None:
    t, p, h, thrusters = cosim(task_step_s)
    linear = at(alone, "total_impulse_vector_n_s", t)
    angular = at(alone, "total_angular_impulse_n_m_s", t)
    assert np.max(np.abs(linear[-1])) > 1e-7 and np.max(np.abs(angular[-1])) > 1e-9  # it fired
    assert np.max(np.abs(p - linear)) <= 1e-9 * np.max(np.abs(linear[-1]))
    assert np.max(np.abs(h - angular)) <= 1e-9 * np.max(np.abs(angular[-1]))
    # And vlm's own record of the co-simulation is vlm alone's propulsion.
    run = thrusters.simulation.to_run()
    assert run.summary["propellant_expelled_kg"] == pytest.approx(alone.summary["propellant_expelled_kg"], rel=1e-12)


def pulses_into_vlm(pulses: list[tuple[float, list[float]]]) -> tuple[Any, VlmThrusters]:
    """A Basilisk simulation of a pulse train into the module alone, set up to run 50 ms."""
    sim = SimulationBaseClass.SimBaseClass()
    sim.CreateNewProcess("p").addTask(sim.CreateNewTask("dyn", macros.sec2nano(PERIOD_S)))
    train = PulseTrain(pulses)
    thrusters = VlmThrusters(scenario(), PERIOD_S)
    thrusters.onTimeInMsg.subscribeTo(train.onTimeOutMsg)
    sim.AddModelToTask("dyn", train, None, 20)
    sim.AddModelToTask("dyn", thrusters, None, 10)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(0.05))
    thrusters.pulse_train = train  # kept alive with the module (Basilisk holds no reference)
    return sim, thrusters


def test_the_thruster_messages_are_the_steps_means() -> None:
    """The THROutputMsg of each thruster sums to the force and torque messages, and the
    config message carries the scenario's layout."""
    sim, thrusters = pulses_into_vlm([(0.0, [5e-3, 5e-3, 0.0, 2e-3])])
    sim.ExecuteSimulation()
    outs = [m.read() for m in thrusters.thrusterOutMsgs]
    force = np.sum([o.thrustForce_B for o in outs], axis=0)
    torque = np.sum([o.thrustTorquePntB_B for o in outs], axis=0)
    assert np.allclose(force, thrusters.cmdForceOutMsg.read().forceRequestBody, rtol=1e-14, atol=0)
    assert np.allclose(torque, thrusters.cmdTorqueOutMsg.read().torqueRequestBody, rtol=1e-14, atol=0)
    assert outs[0].thrustForce > 0 and outs[2].thrustForce == 0.0
    layout = scenario().get("thrusters")
    config = thrusters.thrConfigOutMsg.read()
    assert config.numThrusters == 4
    for c in range(4):
        thr = messaging.ThrustConfigArray_getitem(config.thrusters, c)
        assert list(thr.rThrust_B) == layout[c]["position_m"]
        assert list(thr.tHatThrust_B) == pytest.approx(layout[c]["direction"], abs=1e-15)
        assert thr.maxThrust == scenario().get("attitude_control.max_thrust_n")


def module_at_rest() -> tuple[VlmThrusters, Any]:
    thrusters = VlmThrusters(scenario(), PERIOD_S)
    cmd = messaging.THRArrayOnTimeCmdMsg()
    thrusters.onTimeInMsg.subscribeTo(cmd)
    thrusters.Reset(0)
    return thrusters, cmd


@pytest.mark.parametrize(
    ("on_times", "match"),
    [
        ([0.0, 0.0, 0.0, 0.0, 3e-3], r"OnTimeRequest\[4\] = 0.003 s: the scenario has 4 thrusters"),
        ([0.0, -1e-3], r"OnTimeRequest\[1\] = -0.001: an on-time must be finite and >= 0 s"),
        ([math.nan], r"OnTimeRequest\[0\] = nan"),
    ],
)
def test_a_bad_message_is_refused_and_the_run_is_left_as_it_was(on_times: list[float], match: str) -> None:
    thrusters, cmd = module_at_rest()
    bad = messaging.THRArrayOnTimeCmdMsgPayload()
    bad.OnTimeRequest = on_times
    cmd.write(bad, 0)
    with pytest.raises(ValueError, match=match):
        thrusters.UpdateState(0)
    assert thrusters.simulation.time_s == 0.0 and thrusters.on_time_request() == [0.0] * 4
    good = messaging.THRArrayOnTimeCmdMsgPayload()
    good.OnTimeRequest = [3e-3, 0.0, 0.0, 0.0]
    cmd.write(good, 0)
    thrusters.UpdateState(0)  # the next valid call works
    assert thrusters.simulation.time_s == pytest.approx(PERIOD_S, rel=1e-15)


def test_inside_basilisk_a_bad_message_stops_the_simulation_with_its_name(capfd: pytest.CaptureFixture[str]) -> None:
    sim, thrusters = pulses_into_vlm([(0.01, [0.0] * 6 + [1e-3])])
    with pytest.raises(RuntimeError):
        sim.ExecuteSimulation()
    assert "OnTimeRequest[6] = 0.001 s: the scenario has 4 thrusters" in capfd.readouterr().err
    assert thrusters.simulation.time_s == pytest.approx(0.01, rel=1e-12)


@pytest.mark.parametrize(
    ("task_step_s", "match"),
    [(7e-3, r"task_step_s = 0.007: must be a whole number of PWM periods of 0.005 s"), (0.0, r"task_step_s = 0.0")],
)
def test_a_task_step_off_the_pwm_grid_is_refused(task_step_s: float, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        VlmThrusters(scenario(), task_step_s)


def test_a_module_in_a_task_of_another_rate_is_refused() -> None:
    thrusters, _ = module_at_rest()
    thrusters.UpdateState(0)
    with pytest.raises(ValueError, match=r"the module must run every task_step_s = 0.005 s"):
        thrusters.UpdateState(macros.sec2nano(0.02))


def test_the_scenarios_own_valve_commands_give_way_to_basilisks() -> None:
    sc = propulsion_scenario(vlm.Scenario.paper(), duration_s=2.0)
    assert sc.get("body") == "external" and sc.duration_s == 2.0
    assert all(c["kind"] in ("heater", "fault") for c in sc.get("commands"))
