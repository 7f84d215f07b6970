"""Design the valve's PI thrust loop (38) on the linearised channel with python-control,
then fly the design in vlm and compare the closed-loop step with the design's prediction.

1. ``vlm.linearize(scenario, thrust_n=F0)``: the channel's period map about the duty whose
   steady mean thrust is ``F0``; the plant is duty -> thrust sampled at the period start
   (what the PI measures), discrete with the PWM period ``T``.
2. The controller as vlm samples it (``ThrustPi``): ``d_k = d0 + (K_p e_k + K_i I_k) / V``
   with ``I_{k+1} = I_k + e_k T``, i.e. ``C(z) = (K_p + K_i T / (z - 1)) / V``, ``d0`` given
   as the PI's constant ``bias_v = V d0`` (no model feed-forward, so that the loop is the
   one designed).
3. Design rule: the integral corner a fifth of the crossover, ``K_i = K_p w_c / 5``, and
   the fastest crossover ``w_c`` whose loop keeps a phase margin of at least 60 deg and a
   gain margin of at least 10 dB (``control.stability_margins``).
4. The scenario with those gains (``with_overrides`` of ``valve_control``) holds ``F0`` for
   1 s, then steps to ``F0 + dF``; the simulated thrust deviation is compared sample by
   sample with the closed loop's ``control.step_response`` times ``dF``.

    python examples/design_valve_pi.py [--thrust 0.5e-3] [--step 0.05e-3]

Needs the vlm module, numpy and python-control (the ``control`` extra). Also prints what
the paper's gains (K_p = 200 V/N, K_i = 9500 V/(N s)) give on the same plant.
"""

from __future__ import annotations

import argparse
import importlib
import warnings
from typing import Any

import numpy as np

import vlm

#: The design's margins: phase at least 60 deg, gain at least 10 dB.
PHASE_MARGIN_DEG = 60.0
GAIN_MARGIN_DB = 10.0
#: The integral corner as a fraction of the crossover.
INTEGRAL_CORNER = 0.2
#: When the step comes, s (the loop has settled at F0 from the dry start by then), and how
#: long it is watched.
STEP_AT_S = 1.0
WATCH_S = 0.5


def controller(ct: Any, kp: float, ki: float, period_s: float, supply_v: float) -> Any:
    """``C(z) = (K_p z + K_i T - K_p) / (V (z - 1))``: duty per N of thrust error."""
    return ct.tf([kp / supply_v, (ki * period_s - kp) / supply_v], [1.0, -1.0], period_s)


def loop_margins(ct: Any, plant: Any, kp: float, ki: float, period_s: float, supply_v: float) -> tuple[float, float, float]:
    """Gain margin (dB), phase margin (deg), crossover (rad/s) of ``C P``."""
    with warnings.catch_warnings():
        # python-control's "best" method says when it falls back from the polynomial to the
        # frequency-response evaluation, which it does here by design (a discrete loop).
        warnings.filterwarnings("ignore", message="stability_margins: Falling back")
        gm, pm, _, _, wc, _ = ct.stability_margins(controller(ct, kp, ki, period_s, supply_v) * plant)
    gm_db = float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf")
    return gm_db, float(pm), float(wc)


def design(ct: Any, plant: Any, period_s: float, supply_v: float) -> dict[str, float]:
    """The fastest crossover that keeps the margins (module doc, step 3)."""
    best: dict[str, float] = {}
    for wc in np.geomspace(2.0, 0.5 * np.pi / period_s, 80):
        z = np.exp(1j * wc * period_s)
        c = (1 + INTEGRAL_CORNER * wc * period_s / (z - 1)) / supply_v  # C(z) / K_p
        kp = 1.0 / abs(c * complex(plant(z)))
        ki = INTEGRAL_CORNER * wc * kp
        gm_db, pm, wc_got = loop_margins(ct, plant, kp, ki, period_s, supply_v)
        if pm >= PHASE_MARGIN_DEG and gm_db >= GAIN_MARGIN_DB:
            best = {"kp_v_n": kp, "ki_v_n_s": ki, "phase_margin_deg": pm, "gain_margin_db": gm_db, "crossover_rad_s": wc_got}
    if not best:
        raise RuntimeError("no crossover keeps the margins")
    return best


def step_metrics(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """10-90 % rise time, s, and overshoot (fraction) of a unit-step response ``y(t)``."""
    final = y[-1]
    t10 = t[np.argmax(y >= 0.1 * final)]
    t90 = t[np.argmax(y >= 0.9 * final)]
    return float(t90 - t10), float(max(y.max() / final - 1.0, 0.0))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--thrust", type=float, default=0.5e-3, help="operating thrust F0, N")
    ap.add_argument("--step", type=float, default=0.05e-3, help="thrust step dF, N")
    args = ap.parse_args(argv)
    ct: Any = importlib.import_module("control")

    sc = vlm.Scenario.paper()
    lin = vlm.linearize(sc, thrust_n=args.thrust)
    period_s = float(lin.dt or 0.0)
    supply_v = float(sc.get("valve.supply_voltage_v"))
    d0 = float(lin.u0[0])
    plant = lin.select(["duty"], ["thrust_n"]).to_control()
    gains = design(ct, plant, period_s, supply_v)
    paper_gm, paper_pm, paper_wc = loop_margins(ct, plant, 200.0, 9500.0, period_s, supply_v)

    # The design's closed loop, reference -> sampled thrust.
    closed = ct.feedback(controller(ct, gains["kp_v_n"], gains["ki_v_n_s"], period_s, supply_v) * plant, 1)
    n = int(round(WATCH_S / period_s)) + 1
    t_pred = np.arange(n) * period_s
    y_pred = np.asarray(ct.step_response(closed, T=t_pred).outputs).reshape(-1)

    # The same loop in vlm: F0 from the dry start, the step at STEP_AT_S.
    thruster_count = len(sc.get("thrusters"))
    f0 = [args.thrust] + [0.0] * (thruster_count - 1)
    f1 = [args.thrust + args.step] + [0.0] * (thruster_count - 1)
    flown = sc.with_overrides(
        {
            "duration_s": STEP_AT_S + WATCH_S,
            "valve_control.kp_v_n": gains["kp_v_n"],
            "valve_control.ki_v_n_s": gains["ki_v_n_s"],
            "valve_control.bias_v": supply_v * d0,
            "valve_control.model_feedforward": False,
            "valve_control.integral_limit_v": None,
            "commands": [
                {"kind": "thrust", "at_s": 0.0, "thrust_n": f0},
                {"kind": "thrust", "at_s": STEP_AT_S, "thrust_n": f1},
            ],
        }
    )
    run = vlm.simulate(flown, log_rate_hz=1.0 / period_s)
    k0 = int(round(STEP_AT_S / period_s))
    thrust = run.signals["thruster0.thrust_n"]
    y_sim = (thrust[k0 : k0 + n] - thrust[k0]) / args.step
    rise_pred, over_pred = step_metrics(t_pred, y_pred)
    rise_sim, over_sim = step_metrics(t_pred, y_sim)
    out: dict[str, Any] = {
        **gains,
        "duty0": d0,
        "paper_phase_margin_deg": paper_pm,
        "paper_gain_margin_db": paper_gm,
        "paper_crossover_rad_s": paper_wc,
        "rise_time_predicted_s": rise_pred,
        "rise_time_simulated_s": rise_sim,
        "overshoot_predicted": over_pred,
        "overshoot_simulated": over_sim,
        "settled_error_before_step": float(abs(thrust[k0] - args.thrust) / args.step),
        "max_deviation": float(np.max(np.abs(y_sim - y_pred))),
    }
    print(f"operating point: F0 = {args.thrust * 1e3:.3f} mN at duty {d0:.4f}")
    print(
        f"design: K_p = {gains['kp_v_n']:.1f} V/N, K_i = {gains['ki_v_n_s']:.0f} V/(N s); "
        f"phase margin {gains['phase_margin_deg']:.1f} deg, gain margin {gains['gain_margin_db']:.1f} dB, "
        f"crossover {gains['crossover_rad_s']:.1f} rad/s"
    )
    print(
        f"paper's K_p = 200, K_i = 9500 on this plant: phase margin {paper_pm:.1f} deg, "
        f"gain margin {paper_gm:.1f} dB, crossover {paper_wc:.1f} rad/s"
    )
    print(
        f"step of {args.step * 1e3:.3f} mN: rise time {rise_pred * 1e3:.1f} ms predicted, {rise_sim * 1e3:.1f} ms "
        f"in vlm; overshoot {over_pred:.1%} predicted, {over_sim:.1%} in vlm; largest difference "
        f"{out['max_deviation']:.2%} of the step"
    )
    return out


if __name__ == "__main__":
    main()
