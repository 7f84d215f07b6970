"""Monte Carlo of chip-to-chip dispersion: how the spread of four MEMS chips' throats,
valve strokes and heater gains spreads the attitude error and the propellant use of the
paper's attitude manoeuvre.

Each variant draws, per thruster, a throat area, a valve stroke and a heater gain from
normal distributions about the paper's values (``--sigma``, relative; the default 3 % is
an illustrative manufacturing tolerance, not a measured one), and flies the paper's first
two slews (``--duration`` s from the attitude phase). The draws go into one ``vlm.sweep``
through per-thruster paths such as ``thrusters.2.thruster.throat_area_m2``.

    python examples/monte_carlo_dispersion.py --runs 200 --plot out/dispersion.png

Needs the vlm module and numpy; ``--plot`` needs matplotlib (the ``plot`` extra).
Prints the mean and spread of the final attitude error and the propellant used, and the
correlation of each drawn parameter with them.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

import vlm

#: Per-thruster parameters drawn, with their paper values' paths in the shared parameters.
PARAMETERS = ("thruster.throat_area_m2", "valve.stroke_m", "thruster.heater.gain_k_w_s")


def scenario(duration_s: float) -> vlm.Scenario:
    """The paper's attitude slews (roll 20 deg, then pitch 20 deg) from t = 0."""
    text = vlm.Scenario.paper().to_json()
    sc = vlm.Scenario.from_json(text).with_overrides({"duration_s": duration_s})
    commands = [
        {"kind": "attitude", "at_s": 0.0, "roll_deg": 20.0, "pitch_deg": 0.0, "yaw_deg": 0.0},
        {"kind": "attitude", "at_s": duration_s / 2, "roll_deg": 20.0, "pitch_deg": 20.0, "yaw_deg": 0.0},
    ]
    return sc.with_overrides({"commands": commands})


def draws(sc: vlm.Scenario, runs: int, sigma: float, seed: int) -> dict[str, np.ndarray]:
    """Per-thruster values, normal about the shared value with relative spread `sigma`."""
    rng = np.random.default_rng(seed)
    out: dict[str, np.ndarray] = {}
    for c in range(4):
        for p in PARAMETERS:
            nominal = float(sc.get(p))
            out[f"thrusters.{c}.{p}"] = nominal * (1.0 + sigma * rng.standard_normal(runs))
    return out


def progress_lines(every: float = 0.1) -> Callable[[int, int, int], None]:
    """A ``vlm.sweep`` progress callback that prints a line to stderr at every `every` of the
    runs (the sweep's own bar needs tqdm and a terminal; this also shows in a log)."""
    shown = [-1]

    def report(done: int, failed: int, total: int) -> None:
        step = max(1, round(total * every))
        if done // step != shown[0] or done == total:
            shown[0] = done // step
            print(f"  {done}/{total} runs ({failed} failed)", file=sys.stderr, flush=True)

    return report


def main(argv: list[str] | None = None) -> dict[str, np.ndarray]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--sigma", type=float, default=0.03, help="relative spread (default 0.03)")
    ap.add_argument("--duration", type=float, default=160.0, help="simulated s (default 160)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--plot", type=Path, help="write the spread as a PNG here (needs matplotlib)")
    args = ap.parse_args(argv)
    sc = scenario(args.duration)
    inputs = draws(sc, args.runs, args.sigma, args.seed)
    print(f"sweeping {args.runs} runs of {args.duration:g} s on {args.threads} threads ...", file=sys.stderr, flush=True)
    r = vlm.sweep(sc, inputs, threads=args.threads, progress=progress_lines())
    failed = [e for e in r["error"] if e]
    if failed:
        raise SystemExit(f"{len(failed)} runs failed, the first: {failed[0]}")
    # The largest final error of the two slews, deg, and the propellant drawn from the tank, kg.
    error = np.asarray(r["attitude_final_error_max_deg"])
    used = np.asarray(r["propellant_used_kg"])
    print(f"{args.runs} runs, sigma {args.sigma:.1%} per chip parameter")
    print(f"final attitude error: mean {error.mean():.4f} deg, std {error.std():.4f} deg, max {error.max():.4f} deg")
    print(f"propellant used: mean {used.mean() * 1e6:.3f} mg, std {used.std() * 1e6:.4f} mg")
    for name, x in inputs.items():
        print(f"  corr({name}) with error {np.corrcoef(x, error)[0, 1]:+.2f}, with propellant {np.corrcoef(x, used)[0, 1]:+.2f}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
        ax[0].hist(error, bins=20)
        ax[0].set_xlabel("final attitude error (deg)")
        ax[1].hist(used * 1e6, bins=20)
        ax[1].set_xlabel("propellant used (mg)")
        for a in ax:
            a.set_ylabel("runs")
        fig.suptitle(f"Chip-to-chip dispersion, {args.runs} runs, sigma {args.sigma:.0%}")
        fig.tight_layout()
        args.plot.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.plot, dpi=120)
        print(f"wrote {args.plot}")
    return {"error_deg": error, "propellant_used_kg": used, **inputs}


if __name__ == "__main__":
    main()
