"""Calibrating a thruster to a thrust-stand test with vlm.calibrate.

A synthetic test stands in for your hardware: vlm's one-thruster scenario, driven open loop
through two pulses and a duty ramp, is run with "true" values of three parameters that a
datasheet does not give (the nozzle's discharge coefficient, the chamber's vaporisation
rate, the valve's damping), and Gaussian noise of 2 % of the peak thrust is added to its
thrust at 1 kHz, as a thrust stand would record it. vlm.calibrate then fits the three from
the paper's values, and the script prints the fitted values with their standard errors and
correlations and plots data, fit and residuals.

With your own test: ``vlm.calibration.Trace.from_csv("stand.csv", time_column="t_s",
columns={"thrust_N": "thruster0.thrust_n"}, sigma={"thruster0.thrust_n": 2e-5},
commands=[...your schedule...])``.

    python examples/calibrate_thrust_stand.py --duration 10 --out calibration.png
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np

import vlm
from vlm.calibration import Trace

#: The values the synthetic test is made with (the paper's: 1, 75 1/s, 500 N s/m).
TRUTH = {
    "thruster.discharge_coefficient": 0.85,
    "thruster.vaporization.rate_1_s": 55.0,
    "valve.damping_n_s_m": 800.0,
}
PARAMETERS: dict[str, Any] = {
    "thruster.discharge_coefficient": (0.3, 1.0),
    "thruster.vaporization.rate_1_s": {"bounds": (5.0, 500.0), "log": True},
    "valve.damping_n_s_m": {"bounds": (50.0, 5000.0), "log": True},
}


def schedule(duration_s: float) -> list[dict[str, Any]]:
    """Two pulses (50 and 200 ms), then a duty ramp 0.1 .. 1 in ten steps to the end."""
    cmds: list[dict[str, Any]] = [
        {"kind": "duty", "at_s": 0.0, "duty": [1.0]},
        {"kind": "duty", "at_s": 0.05, "duty": [0.0]},
        {"kind": "duty", "at_s": 0.1 * duration_s, "duty": [1.0]},
        {"kind": "duty", "at_s": 0.1 * duration_s + 0.2, "duty": [0.0]},
    ]
    start, n = 0.3 * duration_s, 10
    for k in range(n):
        cmds.append({"kind": "duty", "at_s": round(start + k * (0.7 * duration_s) / n, 3), "duty": [0.1 * (k + 1)]})
    return cmds


def stand(duration_s: float) -> vlm.Scenario:
    path = Path(__file__).resolve().parents[1] / "scenarios" / "one_thruster.json"
    sc = vlm.Scenario.from_file(path) if path.is_file() else vlm.Scenario.builtin("one_thruster")
    return sc.with_overrides({"duration_s": duration_s, "commands": schedule(duration_s)})


def synthetic_test(sc: vlm.Scenario, seed: int = 7) -> tuple[Trace, float]:
    """The stand's record: vlm's thrust at TRUTH at 1 kHz (interpolated from every PWM
    period) plus noise of 2 % of the peak. Returns the trace and its noise, N."""
    run = vlm.simulate(sc.with_overrides(TRUTH), log_rate_hz=float(sc.get("valve.pwm_frequency_hz")))
    t = np.arange(0.0, sc.duration_s, 1e-3)
    f = np.interp(t, run.t, run.signals["thruster0.thrust_n"])
    sigma = 0.02 * float(f.max())
    noisy = f + np.random.default_rng(seed).normal(0.0, sigma, t.shape)
    return Trace(t, {"thruster0.thrust_n": noisy}, {"thruster0.thrust_n": sigma}, name="stand"), sigma


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="the test's length, s")
    ap.add_argument("--out", default="calibration.png", help="the figure")
    args = ap.parse_args()
    sc = stand(args.duration)
    trace, sigma = synthetic_test(sc)
    start = time.perf_counter()
    fit = vlm.calibrate(sc, trace, PARAMETERS)
    wall_s = time.perf_counter() - start
    print(f"calibrated in {wall_s:.1f} s: {len(fit.cost_history)} evaluations, {fit.runs} runs ({fit.message})")
    for path in fit.paths:
        v, se = fit.values[path], fit.standard_errors[path]
        print(f"  {path:32s} {v:12.6g} +- {se:.3g}   truth {TRUTH[path]:g}   ({(v - TRUTH[path]) / se:+.2f} SE)")
    print("correlations:\n" + np.array2string(fit.correlation, precision=3))
    r = fit.residuals["stand"]
    print(f"chi-square per point {float(np.mean(r**2)):.3f} over {len(r)} model samples; not determined: {fit.not_determined or 'none'}")
    plot(sc, trace, fit, sigma, args.out)


def plot(sc: vlm.Scenario, trace: Trace, fit: Any, sigma: float, out: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = vlm.simulate(fit.scenario, log_rate_hz=float(sc.get("valve.pwm_frequency_hz")))
    start = vlm.simulate(sc, log_rate_hz=float(sc.get("valve.pwm_frequency_hz")))
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6), height_ratios=[3, 1])
    ax1.plot(np.asarray(trace.t_s), np.asarray(trace.values["thruster0.thrust_n"]) * 1e3, ".", ms=1, color="0.6", label="test (synthetic, 1 kHz)")
    ax1.plot(start.t, start.signals["thruster0.thrust_n"] * 1e3, "--", label="vlm, the paper's values")
    ax1.plot(run.t, run.signals["thruster0.thrust_n"] * 1e3, label="vlm, calibrated")
    ax1.set_ylabel("thrust, mN")
    ax1.legend(loc="upper left")
    r = fit.residuals["stand"]
    idx, _, _ = trace.binned(1.0 / float(sc.get("valve.pwm_frequency_hz")))["thruster0.thrust_n"]
    ax2.plot(idx / float(sc.get("valve.pwm_frequency_hz")), r, ".", ms=2)
    ax2.set_ylabel("residual / sigma")
    ax2.set_xlabel("time, s")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"wrote {out} (noise {sigma * 1e3:.4f} mN)")


if __name__ == "__main__":
    main()
