"""The paper's sensitivity analysis (Table II) with exact and with fast stepping.

Both studies of :mod:`vlm.sensitivity` (2^10 thruster and 2^11 valve runs, each with its
reference run, 3 s step responses of one thruster) are run three ways, one after the other
in each repetition, so that the load of a shared machine falls on all alike:

1. ``exact``: exact stepping at the scenario's tolerance (``integrator.rtol = 1e-6``), the
   analysis as ``python -m vlm.sensitivity`` runs it;
2. ``exact, rtol/10``: the same at a ten times tighter tolerance. It is the yardstick: how
   far the exact analysis is from itself, that is, how much of the printed Table II is
   integration error;
3. ``fast``: fast stepping (``integrator.stepping = "fast"``, docs/model.md §10c) at the
   scenario's tolerance.

It then prints how finely the exact analysis's outputs are resolved, which is what "at
unchanged printed correlations" asks of any other configuration: per output, the median
gap between neighbouring values of the relative change, the number of distinct values, and
in how many of 20 draws relative noise of 1e-8, 1e-7 and 1e-6 on the outputs moves a
printed correlation (numpy's generator, seed 1).

For each it prints, as Markdown rows: the wall time of both studies (median over the
repetitions), the process's CPU time for the analysis (all threads; after a short warm-up
analysis, so that no import is in it), the speed-up against ``exact`` (median of the per-repetition ratios), the
largest difference from ``exact`` of each output's relative change from its reference (the
quantity Table II ranks), the number of Table II correlations that differ from ``exact`` at
the three decimals printed, and the largest difference of a correlation.

Run: ``.venv/bin/python benches/python/bench_sensitivity.py`` (``make bench``, module from a
release build; about a minute per repetition on two threads). ``--quick`` (``make test``'s
smoke run): the analysis's quick mode (three parameters per study, 2^3 runs each) of 0.5 s
runs, once, so that the bench is known to run, not to measure.

Wall times are comparable only within one session: the same code took 18.5 s on
2026-12-15 and 25-51 s on 2026-12-22 (docs/performance.md, "Table II's wall time"), with the
same instruction count; the header line gives the load average at the start.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from dataclasses import dataclass

import numpy as np

import vlm
from vlm.sensitivity import (
    QUICK_THRUSTER,
    QUICK_VALVE,
    THRUSTER_OUTPUTS,
    THRUSTER_PARAMETERS,
    VALVE_OUTPUTS,
    VALVE_PARAMETERS,
    Study,
    rank_correlation,
    reference_scenario,
    run_study,
)


@dataclass
class Analysis:
    thruster: Study
    valve: Study

    @property
    def wall_time_s(self) -> float:
        return self.thruster.wall_time_s + self.valve.wall_time_s

    def studies(self) -> tuple[Study, Study]:
        return (self.thruster, self.valve)


def run(scenario: vlm.Scenario, quick: bool, threads: int | None) -> Analysis:
    thruster = THRUSTER_PARAMETERS
    valve = VALVE_PARAMETERS
    if quick:
        thruster = tuple(p for p in THRUSTER_PARAMETERS if p.symbol in QUICK_THRUSTER)
        valve = tuple(p for p in VALVE_PARAMETERS if p.symbol in QUICK_VALVE)
    window = max(0.0, scenario.duration_s - 1.0)
    kw = {"scenario": scenario, "window_start_s": window, "threads": threads}
    return Analysis(
        run_study("thruster", thruster, THRUSTER_OUTPUTS, **kw),  # type: ignore[arg-type]
        run_study("valve", valve, VALVE_OUTPUTS, **kw),  # type: ignore[arg-type]
    )


def compare(a: Analysis, b: Analysis) -> tuple[dict[str, float], int, float]:
    """Largest |difference| of each output's relative change, the printed correlations
    that differ, and the largest |difference| of a correlation (b against a)."""
    change: dict[str, float] = {}
    moved = 0
    worst = 0.0
    for sa, sb in zip(a.studies(), b.studies(), strict=True):
        for key, ca in sa.relative_change.items():
            d = np.abs(np.asarray(sb.relative_change[key]) - np.asarray(ca))
            change[f"{sa.name}.{key}"] = float(np.nanmax(d))
            for symbol, ra in sa.correlation[key].items():
                rb = sb.correlation[key][symbol]
                if math.isnan(ra) and math.isnan(rb):
                    continue
                moved += f"{ra:+.3f}" != f"{rb:+.3f}"
                worst = max(worst, abs(ra - rb))
    return change, moved, worst


def resolution(a: Analysis, draws: int = 20) -> None:
    """How finely the outputs of ``a`` are resolved (see the module docs)."""
    rng = np.random.default_rng(1)
    print()
    print("| output | median gap of neighbouring changes | distinct values | draws moved at 1e-8 / 1e-7 / 1e-6 noise |")
    print("|---|---:|---:|---:|")
    for study in a.studies():
        ok = np.array([not e for e in study.errors], dtype=bool)
        for key, change in study.relative_change.items():
            c = np.asarray(change)[ok]
            printed = {p.symbol: f"{study.correlation[key][p.symbol]:+.3f}" for p in study.parameters}
            moved = []
            for sigma in (1e-8, 1e-7, 1e-6):
                count = 0
                for _ in range(draws):
                    noisy = c + sigma * rng.standard_normal(c.size) * (1.0 + c)
                    count += any(
                        f"{rank_correlation(study.design[ok, j], noisy):+.3f}" != printed[p.symbol]
                        for j, p in enumerate(study.parameters)
                    )
                moved.append(f"{count}/{draws}")
            gap = float(np.median(np.diff(np.sort(c)))) if c.size > 1 else math.nan
            print(f"| {study.name}.{key} | {gap:.1e} | {np.unique(c).size} of {c.size} | {' / '.join(moved)} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    base = reference_scenario(duration_s=0.5 if args.quick else 3.0)
    rtol = float(base.get("integrator.rtol"))
    configurations = {
        "exact": base,
        "exact, rtol/10": base.with_overrides({"integrator.rtol": rtol / 10.0}),
        "fast": base.with_overrides({"integrator.stepping": "fast"}),
    }
    walls: dict[str, list[float]] = {k: [] for k in configurations}
    cpus: dict[str, list[float]] = {k: [] for k in configurations}
    ratios: dict[str, list[float]] = {k: [] for k in configurations}
    last: dict[str, Analysis] = {}
    load = os.getloadavg()[0]
    # The one-time work of the first analysis (imports) outside the timed CPU.
    run(base.with_overrides({"duration_s": 0.05}), True, args.threads)
    for _ in range(args.repeats):
        for name, scenario in configurations.items():
            cpu0 = time.process_time()
            last[name] = run(scenario, args.quick, args.threads)
            cpus[name].append(time.process_time() - cpu0)
            walls[name].append(last[name].wall_time_s)
        for name in configurations:
            ratios[name].append(walls["exact"][-1] / walls[name][-1])
    keys = list(compare(last["exact"], last["exact"])[0])
    print(
        f"sensitivity analysis, {len(last['exact'].thruster.design)} + {len(last['exact'].valve.design)} runs "
        f"(+2 references) of {base.duration_s:g} s, threads={args.threads}, "
        f"median of {args.repeats}; load average {load:.2f} at the start (wall time depends on the host and its "
        "load, the CPU time, all threads, less so: compare runs of one session only)"
    )
    print()
    print(
        "| configuration | wall | CPU | speed-up | "
        + " | ".join(f"max abs diff of {k}" for k in keys)
        + " | printed correlations moved | max abs diff of a correlation |"
    )
    print("|---|---:|---:|---:|" + "---:|" * len(keys) + "---:|---:|")
    for name in configurations:
        change, moved, worst = compare(last["exact"], last[name])
        print(
            f"| {name} | {statistics.median(walls[name]):.2f} s | {statistics.median(cpus[name]):.2f} s | "
            f"{statistics.median(ratios[name]):.2f}x | "
            + " | ".join(f"{change[k]:.2e}" for k in keys)
            + f" | {moved} | {worst:.4f} |"
        )
    resolution(last["exact"], draws=2 if args.quick else 20)


if __name__ == "__main__":
    main()
