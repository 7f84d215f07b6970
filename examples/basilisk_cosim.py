"""vlm's thrusters inside Basilisk, flown by Basilisk's own flight software, beside Basilisk's
ideal thrusters.

The paper's PocketQube (0.5 kg, its inertia and four-thruster layout) slews 20 deg in roll
from rest. Basilisk owns the body (``spacecraft``) and the flight software: ``inertial3D``
(the target), ``simpleNav`` (no noise), ``attTrackingError``, ``mrpFeedback`` (the paper's
roll-axis gains, ``K = 2 kp`` since the MRP is half the quaternion's vector part at small
angles, ``P = kr``, no integral), ``thrForceMapping`` (on-pulsing) and ``thrFiringRemainder``
(on-times per control period). The same flight software fires, side by side,

- **vlm**: ``vlm.basilisk.VlmThrusters``, the valves, chambers, chips and tank of vlm's
  paper scenario in propulsion-only mode, into an ``extForceTorque`` effector;
- **ideal**: Basilisk's ``thrusterDynamicEffector`` with on/off thrusters of vlm's steady
  thrust and specific impulse at the tank's pressure (``vlm.characterize``), no ramps, and a
  fuel tank for the propellant.

Both thruster sets are given to the flight software with the same full thrust, so every
difference in the attitude and the propellant is the propulsion's: the valve's opening delay,
the chamber's build-up and tail-off, the tank's blow-down. The flight software runs at 10 Hz
(``--fsw-step``), the body and the thrusters at vlm's PWM period, 5 ms.

    python examples/basilisk_cosim.py --duration 80 --out basilisk_cosim.png

docs/validation.md §14 has the figures (generated from :func:`compare` by docs/tables.py).
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

import vlm
from vlm.basilisk import VlmThrusters

ROLL_DEG = 20.0
#: A step at which Basilisk's ideal thrusters come near the on-times the flight software asks
#: for: the effector loses about 0.7 of an integration step per pulse (docs/validation.md §14,
#: :func:`ideal_pulse_fraction`): 73 % of a 5 ms pulse at a 5 ms step, 4 % at 0.25 ms.
IDEAL_FINE_STEP_S = 2.5e-4
G0_M_S2 = 9.80665


@dataclass
class Flight:
    """One slew: times, attitude error (deg), propellant used (kg) at each FSW step, the
    total impulse (N s), the specific impulse the thrusters had (s) and the wall time of the
    Basilisk run, s."""

    t_s: np.ndarray
    error_deg: np.ndarray
    propellant_kg: np.ndarray
    impulse_n_s: float
    isp_s: float
    wall_s: float


def _steady(scenario: vlm.Scenario) -> dict[str, Any]:
    sheet = vlm.characterize(scenario, tank_pressures_pa=[scenario.get("tank.initial_pressure_pa")], on_times_s=[1e-3], duties=[1.0])
    return {k: float(v[0]) for k, v in sheet.summary.items()}


def full_thrust_n(scenario: vlm.Scenario) -> float:
    """The steady thrust of a valve held open at the tank's initial pressure, N (the datasheet's)."""
    return float(_steady(scenario)["steady_thrust_n"])


def steady_isp_s(scenario: vlm.Scenario) -> float:
    """The steady specific impulse there, s."""
    return float(_steady(scenario)["steady_specific_impulse_s"])


def fly(
    scenario: vlm.Scenario,
    thrusters: str,
    duration_s: float,
    fsw_step_s: float,
    step_s: float | None = None,
    thruster_messages: bool = True,
) -> Flight:
    """Basilisk's slew with ``thrusters`` = ``"vlm"`` or ``"ideal"`` (module docs), the body
    and the thrusters at ``step_s`` (default: vlm's PWM period); ``thruster_messages`` as
    :class:`vlm.basilisk.VlmThrusters` takes it."""
    from Basilisk.architecture import messaging
    from Basilisk.fswAlgorithms import attTrackingError, inertial3D, mrpFeedback, thrFiringRemainder, thrForceMapping
    from Basilisk.simulation import extForceTorque, fuelTank, simpleNav, spacecraft, thrusterDynamicEffector
    from Basilisk.utilities import SimulationBaseClass, fswSetupThrusters, macros

    period_s = 1.0 / float(scenario.get("valve.pwm_frequency_hz")) if step_s is None else step_s
    f_max_n, isp_s = full_thrust_n(scenario), steady_isp_s(scenario)
    layout = scenario.get("thrusters")

    sim = SimulationBaseClass.SimBaseClass()
    proc = sim.CreateNewProcess("cosim")
    proc.addTask(sim.CreateNewTask("dynamics", macros.sec2nano(period_s)), 100)
    proc.addTask(sim.CreateNewTask("fsw", macros.sec2nano(fsw_step_s)), 50)

    hub = spacecraft.Spacecraft()
    hub.ModelTag = "pocketqube"
    hub.hub.mHub = float(scenario.get("spacecraft.mass_kg"))
    inertia = scenario.get("spacecraft.inertia_kg_m2")
    hub.hub.IHubPntBc_B = inertia
    sim.AddModelToTask("dynamics", hub, None, 100)

    # Flight software (the fsw task runs after the dynamics task at a common time).
    target = inertial3D.inertial3D()
    target.sigma_R0N = [math.tan(math.radians(ROLL_DEG) / 4.0), 0.0, 0.0]
    nav = simpleNav.SimpleNav()
    nav.scStateInMsg.subscribeTo(hub.scStateOutMsg)
    error = attTrackingError.attTrackingError()
    error.attNavInMsg.subscribeTo(nav.attOutMsg)
    error.attRefInMsg.subscribeTo(target.attRefOutMsg)
    vehicle = messaging.VehicleConfigMsgPayload()
    vehicle.ISCPntB_B = [x for row in inertia for x in row]
    vehicle_msg = messaging.VehicleConfigMsg().write(vehicle)
    gains = scenario.get("attitude_control.gains")
    control = mrpFeedback.mrpFeedback()
    control.guidInMsg.subscribeTo(error.attGuidOutMsg)
    control.vehConfigInMsg.subscribeTo(vehicle_msg)
    control.K = 2.0 * gains["kp"][0]
    control.P = gains["kr"][0]
    control.Ki = -1.0
    fswSetupThrusters.clearSetup()
    for t in layout:
        d = np.asarray(t["direction"], float)
        fswSetupThrusters.create(t["position_m"], list(d / np.linalg.norm(d)), f_max_n)
    thr_config = fswSetupThrusters.writeConfigMessage()
    mapping = thrForceMapping.thrForceMapping()
    mapping.cmdTorqueInMsg.subscribeTo(control.cmdTorqueOutMsg)
    mapping.thrConfigInMsg.subscribeTo(thr_config)
    mapping.vehConfigInMsg.subscribeTo(vehicle_msg)
    mapping.controlAxes_B = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    mapping.thrForceSign = 1
    firing = thrFiringRemainder.thrFiringRemainder()
    firing.thrForceInMsg.subscribeTo(mapping.thrForceCmdOutMsg)
    firing.thrConfInMsg.subscribeTo(thr_config)
    firing.thrMinFireTime = 0.0
    for priority, model in enumerate((firing, mapping, control, error, nav, target)):
        sim.AddModelToTask("fsw", model, None, 10 + priority)

    keep: Any
    if thrusters == "vlm":
        vlm_thrusters = VlmThrusters(
            scenario, period_s, duration_s=duration_s, max_thrust_n=f_max_n, thruster_messages=thruster_messages
        )
        vlm_thrusters.onTimeInMsg.subscribeTo(firing.onTimeOutMsg)
        push = extForceTorque.ExtForceTorque()
        push.cmdForceBodyInMsg.subscribeTo(vlm_thrusters.cmdForceOutMsg)
        push.cmdTorqueInMsg.subscribeTo(vlm_thrusters.cmdTorqueOutMsg)
        hub.addDynamicEffector(push)
        sim.AddModelToTask("dynamics", vlm_thrusters, None, 50)
        sim.AddModelToTask("dynamics", push, None, 40)
        keep = vlm_thrusters
    else:
        ideal = thrusterDynamicEffector.ThrusterDynamicEffector()
        for t in layout:
            cfg = thrusterDynamicEffector.THRSimConfig()
            d = np.asarray(t["direction"], float)
            cfg.thrLoc_B = t["position_m"]
            cfg.thrDir_B = list(d / np.linalg.norm(d))
            cfg.MaxThrust = f_max_n
            cfg.steadyIsp = isp_s
            cfg.MinOnTime = 0.0
            ideal.addThruster(cfg)
        ideal.cmdsInMsg.subscribeTo(firing.onTimeOutMsg)
        tank = fuelTank.FuelTank()
        tank_model = fuelTank.FuelTankModelConstantVolume()
        tank_model.propMassInit = float(scenario.get("tank.initial_propellant_kg"))
        tank_model.radiusTankInit = 0.01
        tank.setTankModel(tank_model)
        tank.setR_TB_B([[0.0], [0.0], [0.0]])
        tank.setUpdateOnly(True)
        tank.addThrusterSet(ideal)
        hub.addStateEffector(tank)
        hub.addDynamicEffector(ideal)
        sim.AddModelToTask("dynamics", ideal, None, 50)
        sim.AddModelToTask("dynamics", tank, None, 40)
        keep = tank

    att_log = nav.attOutMsg.recorder(macros.sec2nano(fsw_step_s))
    sim.AddModelToTask("fsw", att_log)
    if thrusters == "ideal":
        tank_log = keep.fuelTankOutMsg.recorder(macros.sec2nano(fsw_step_s))
        sim.AddModelToTask("fsw", tank_log)
    sim.InitializeSimulation()
    sim.ConfigureStopTime(macros.sec2nano(duration_s))
    start = time.perf_counter()
    sim.ExecuteSimulation()
    wall_s = time.perf_counter() - start

    t_s = np.array(att_log.times()) * 1e-9
    sigma = np.array(att_log.sigma_BN)
    # The angle between the body and the target, deg: 4 atan |sigma_BR| for the MRP error.
    target_q = np.array([math.cos(math.radians(ROLL_DEG) / 2), math.sin(math.radians(ROLL_DEG) / 2), 0.0, 0.0])
    s2 = np.sum(sigma * sigma, axis=1)
    q = np.column_stack([(1 - s2) / (1 + s2), 2 * sigma / (1 + s2)[:, None]])
    error_deg = np.degrees(2.0 * np.arccos(np.clip(np.abs(q @ target_q), 0.0, 1.0)))
    if thrusters == "vlm":
        run = keep.simulation.to_run()
        propellant_kg = np.interp(t_s, run.t, run.signals["propellant_expelled_kg"])
        summary = keep.simulation.summary()
        impulse_n_s, isp_s = float(summary["total_impulse_n_s"]), float(summary["mean_specific_impulse_s"])
    else:
        propellant_kg = tank_model.propMassInit - np.array(tank_log.fuelMass)
        # Ideal thrusters: every kilogram leaves at the steady specific impulse.
        impulse_n_s, isp_s = float(propellant_kg[-1]) * isp_s * G0_M_S2, isp_s
    return Flight(t_s, error_deg, propellant_kg, impulse_n_s, isp_s, wall_s)


def ideal_pulse_fraction(on_time_s: float, step_s: float, pulses: int = 10, period_s: float = 0.1) -> float:
    """The share of its commanded impulse (``MaxThrust`` times the on-time) that Basilisk's
    ideal thruster (no ramps) gives a 1 kg hub for a train of ``pulses`` on-times of
    ``on_time_s``, one every ``period_s``, at the integration step ``step_s``: 1 is exact."""
    from Basilisk.architecture import messaging
    from Basilisk.simulation import spacecraft, thrusterDynamicEffector
    from Basilisk.utilities import SimulationBaseClass, macros

    sim = SimulationBaseClass.SimBaseClass()
    sim.CreateNewProcess("p").addTask(sim.CreateNewTask("t", macros.sec2nano(step_s)))
    hub = spacecraft.Spacecraft()
    hub.hub.mHub = 1.0
    ideal = thrusterDynamicEffector.ThrusterDynamicEffector()
    cfg = thrusterDynamicEffector.THRSimConfig()
    cfg.thrLoc_B, cfg.thrDir_B, cfg.MaxThrust, cfg.steadyIsp, cfg.MinOnTime = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0, 100.0, 0.0
    ideal.addThruster(cfg)
    hub.addDynamicEffector(ideal)
    command = messaging.THRArrayOnTimeCmdMsg()
    ideal.cmdsInMsg.subscribeTo(command)
    sim.AddModelToTask("t", hub, None, 100)
    sim.AddModelToTask("t", ideal, None, 50)
    sim.InitializeSimulation()
    velocity = hub.dynManager.getStateObject(hub.hub.nameOfHubVelocity)
    t_ns = 0
    for _ in range(pulses):
        payload = messaging.THRArrayOnTimeCmdMsgPayload()
        payload.OnTimeRequest = [on_time_s]
        command.write(payload, t_ns)
        t_ns += macros.sec2nano(period_s)
        sim.ConfigureStopTime(t_ns)
        sim.ExecuteSimulation()
    return float(np.array(velocity.getState()).ravel()[0]) / (pulses * on_time_s)


#: The flights compared: (thrusters, body and thruster step in s or None for vlm's PWM period).
FLIGHTS: dict[str, tuple[str, float | None]] = {
    "vlm": ("vlm", None),
    "ideal": ("ideal", None),
    "ideal_fine": ("ideal", IDEAL_FINE_STEP_S),
}


def compare(duration_s: float = 80.0, fsw_step_s: float = 0.1) -> dict[str, Any]:
    """The flights of :data:`FLIGHTS` and the figures of docs/validation.md §14."""
    sc = vlm.Scenario.paper()
    flights = {k: fly(sc, kind, duration_s, fsw_step_s, step) for k, (kind, step) in FLIGHTS.items()}

    def settle_s(f: Flight) -> float:
        """When the error last drops below 5 % of the slew (1 deg), or NaN if it does not."""
        above = np.nonzero(f.error_deg > 0.05 * ROLL_DEG)[0]
        return float(f.t_s[above[-1] + 1]) if len(above) and above[-1] + 1 < len(f.t_s) else math.nan

    v = flights["vlm"]
    return {
        "flights": flights,
        "final_error_deg": {k: float(f.error_deg[-1]) for k, f in flights.items()},
        "settle_s": {k: settle_s(f) for k, f in flights.items()},
        "propellant_kg": {k: float(f.propellant_kg[-1]) for k, f in flights.items()},
        "impulse_n_s": {k: f.impulse_n_s for k, f in flights.items()},
        "isp_s": {k: f.isp_s for k, f in flights.items()},
        "max_error_difference_deg": {k: float(np.max(np.abs(v.error_deg - f.error_deg))) for k, f in flights.items() if k != "vlm"},
        "wall_s": {k: f.wall_s for k, f in flights.items()},
        "duration_s": duration_s,
        "full_thrust_n": full_thrust_n(sc),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=80.0, help="simulated time, s")
    ap.add_argument("--fsw-step", type=float, default=0.1, help="the flight software's step, s")
    ap.add_argument("--out", default="basilisk_cosim.png", help="the figure")
    args = ap.parse_args()
    r = compare(args.duration, args.fsw_step)
    for k, (kind, step) in FLIGHTS.items():
        step_ms = 1e3 * (step if step is not None else 1.0 / float(vlm.Scenario.paper().get("valve.pwm_frequency_hz")))
        print(
            f"{kind:5s} thrusters at {step_ms:5.2f} ms: final error {r['final_error_deg'][k]:7.4f} deg,"
            f" settled (1 deg) at {r['settle_s'][k]:6.2f} s, propellant {r['propellant_kg'][k] * 1e6:7.3f} mg,"
            f" Basilisk run {r['wall_s'][k]:6.2f} s ({args.duration / r['wall_s'][k]:5.0f}x real time)"
        )
    for k, d in r["max_error_difference_deg"].items():
        print(f"largest attitude difference, vlm against {k}: {d:.3f} deg")
    plot(r, args.out)


def plot(r: dict[str, Any], out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, sharex=True, figsize=(7, 8))
    labels = {
        "vlm": "vlm's thrusters (valve, chamber, tank), 5 ms",
        "ideal": "Basilisk's ideal thrusters, 5 ms",
        "ideal_fine": f"Basilisk's ideal thrusters, {IDEAL_FINE_STEP_S * 1e3:g} ms",
    }
    v = r["flights"]["vlm"]
    for k, f in r["flights"].items():
        ax1.plot(f.t_s, f.error_deg, label=labels[k])
        ax2.plot(f.t_s, f.propellant_kg * 1e6, label=labels[k])
        if k != "vlm":
            ax3.plot(v.t_s, v.error_deg - f.error_deg, label=f"vlm - {labels[k]}")
    ax1.set_ylabel("attitude error, deg")
    ax2.set_ylabel("propellant used, mg")
    ax3.set_ylabel("error difference, deg")
    ax3.legend(fontsize=8)
    ax3.set_xlabel("time, s")
    ax1.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
