"""Your own attitude controller, in numpy, flying vlm's thrusters through the stepping API.

The paper's slew (roll 20 deg) flown three ways on the same thrusters, valves, chambers and
tank: by vlm's own PD law (37) and allocation; by a PD law written here in numpy at the
torque-demand level (vlm allocates the torque); and by the same PD law with an allocation
written here too, at the thrust level (vlm's valve loops follow the references). The first
two agree bit for bit (tests/python/test_stepping.py checks it to the integrator's
tolerance); the third is the paper's minimum-thrust scheme too while no thrust reaches its
limit, and clips instead of scaling where one does. The plot shows the attitude error and
the propellant of each.

    python examples/python_controller.py --duration 60 --out controller.png
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

import numpy as np

import vlm

ROLL_DEG = 20.0


def target_quaternion(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """ZYX Euler angles to `[w, x, y, z]` (body to inertial), as vlm's attitude commands."""
    (sy, cy), (sp, cp), (sr, cr) = ((math.sin(0.5 * math.radians(a)), math.cos(0.5 * math.radians(a))) for a in (yaw_deg, pitch_deg, roll_deg))
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def product(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array([
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    ])


class PaperPd:
    """The paper's PD law (37), `M = kp * q_e,vec - kr * omega` with `q_e = q^-1 q_t` on the
    shortest path, written with the same floating-point operations as vlm's."""

    def __init__(self, scenario: vlm.Scenario, target: np.ndarray) -> None:
        gains = scenario.get("attitude_control.gains")
        self.kp = np.array(gains["kp"], dtype=float)
        self.kr = np.array(gains["kr"], dtype=float)
        self.target = target

    def torque(self, state: dict[str, float]) -> np.ndarray:
        q = np.array([state[f"attitude.quaternion[{i}]"] for i in range(4)])
        w = np.array([state[f"attitude.rate_rad_s[{i}]"] for i in range(3)])
        # |q|^2 summed as vlm's build sums it (two lanes, then across): the same bits.
        ns = (q[0] * q[0] + q[2] * q[2]) + (q[1] * q[1] + q[3] * q[3])
        inv = np.array([q[0], -q[1], -q[2], -q[3]]) / ns
        qe = product(inv, self.target)
        if qe[0] < 0.0:  # the shortest path
            qe = -qe
        return self.kp * qe[1:] - self.kr * w


def clipped_pseudo_inverse(scenario: vlm.Scenario) -> Callable[[np.ndarray], np.ndarray]:
    """An allocation of our own: `F = B^+ M` shifted along the null space so that the
    smallest thrust is zero, then clipped to the thrust limit (not the paper's scaling)."""
    b = np.array(vlm.attitude_matrices(scenario)["torque_matrix_m"])
    pinv = np.linalg.pinv(b)
    null = np.linalg.svd(b)[2][-1]
    null = null / null[np.argmax(np.abs(null))]
    f_max = float(scenario.get("attitude_control.max_thrust_n"))

    def allocate(torque: np.ndarray) -> np.ndarray:
        f = pinv @ torque
        if np.all(null > 0):
            f = f + np.max(-f / null) * null
        return np.clip(f, 0.0, f_max)

    return allocate


def fly(scenario: vlm.Scenario, level: str) -> vlm.Run:
    """The slew with vlm's controller (`builtin`) or ours at the `torque` or `thrust` level."""
    if level == "builtin":
        cmd = [{"kind": "attitude", "at_s": 0.0, "roll_deg": ROLL_DEG, "pitch_deg": 0.0, "yaw_deg": 0.0}]
        return vlm.simulate(scenario.with_overrides({"commands": cmd}))
    sim = vlm.Simulation(scenario.with_overrides({"commands": []}))
    pd = PaperPd(scenario, target_quaternion(ROLL_DEG, 0.0, 0.0))
    allocate = clipped_pseudo_inverse(scenario)
    while not sim.finished:
        torque = pd.torque(sim.state)
        if level == "torque":
            sim.command("torque", torque_n_m=[float(m) for m in torque])
        else:
            sim.command("thrust", thrust_n=[float(f) for f in allocate(torque)])
        sim.step()
    return sim.to_run()


def error_deg(run: vlm.Run) -> np.ndarray:
    """Angle between the attitude and the roll target, deg."""
    target = target_quaternion(ROLL_DEG, 0.0, 0.0)
    q = np.stack([run.signals[f"attitude.quaternion.{c}"] for c in "wxyz"], axis=1)
    dot = np.clip(np.abs(q @ target) / np.linalg.norm(q, axis=1), 0.0, 1.0)
    return np.degrees(2.0 * np.arccos(dot))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="simulated time, s")
    ap.add_argument("--out", default="python_controller.png", help="the figure")
    args = ap.parse_args()
    sc = vlm.Scenario.paper().with_overrides({"duration_s": args.duration})
    runs = {level: fly(sc, level) for level in ("builtin", "torque", "thrust")}
    for level, run in runs.items():
        s = run.summary
        print(
            f"{level:8s} final error {error_deg(run)[-1]:8.4f} deg  propellant {s['propellant_expelled_kg'] * 1e6:8.3f} mg"
            f"  impulse {s['total_impulse_n_s']:.6e} N s"
        )
    d = np.max(np.abs(error_deg(runs["torque"]) - error_deg(runs["builtin"])))
    print(f"torque level against vlm's own controller: largest attitude difference {d:.2e} deg")
    plot(runs, args.out)


def plot(runs: dict[str, vlm.Run], out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    labels: dict[str, Any] = {"builtin": "vlm's PD + allocation", "torque": "numpy PD, vlm allocation", "thrust": "numpy PD + allocation"}
    for level, run in runs.items():
        ax1.plot(run.t, error_deg(run), label=labels[level], ls="--" if level == "torque" else "-")
        ax2.plot(run.t, run.signals["propellant_expelled_kg"] * 1e6, label=labels[level])
    ax1.set_ylabel("attitude error, deg")
    ax2.set_ylabel("propellant expelled, mg")
    ax2.set_xlabel("time, s")
    ax1.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
