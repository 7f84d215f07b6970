"""Python-side benchmarks (`make bench` runs them after criterion), printed as Markdown rows.

1. ``sweep``: 256 short single-channel closed-loop runs through ``vlm.sweep`` with
   ``threads=1`` and ``threads=2`` (median of 3), and the speed-up.
2. ``fast sweep``: 12 variants of the paper scenario's first 200 s with fast stepping
   (``integrator.stepping = "fast"``) with ``threads=1`` and ``threads=2`` (median of 3):
   fast stepping keeps the sweep's parallel speed-up.
3. ``scipy``: one valve + thruster channel (8 V DC, 5 bar, 0.2 s from an open valve) at
   rtol 1e-8: ``scipy.integrate.solve_ivp`` (Radau, LSODA) on ``vlm.ChannelModel.rhs``
   against vlm's own integration of the same channel (``ChannelModel.integrate``, DOPRI5
   in Rust), wall time and delivered mass.
4. ``stepping``: the paper scenario stepped from Python one PWM period at a time
   (``vlm.Simulation.step``), reading one sample per period (``sim.sample``), against
   ``vlm.simulate`` of the same scenario (median of 3): the API's cost beside the physics
   (issue 23 asks for at least half ``simulate``'s speed).
5. ``basilisk``: the paper's slew of ``examples/basilisk_cosim.py`` in Basilisk at a 5 ms
   step on vlm's thrusters (``vlm.basilisk.VlmThrusters``, with and without the
   per-thruster messages) against Basilisk alone with its ideal thrusters at 5 ms and at
   the 0.25 ms they need (median of 3), each Basilisk run timed alone.
6. ``calibration``: ``examples/calibrate_thrust_stand.py``'s fit of three parameters to a
   synthetic 10 s thrust-stand trace (median of 3; issue 26 asks for under a minute on two
   cores).
7. ``fmu``: the FMU of the paper's propulsion system stepped at 5 ms through FMPy against the
   stepping API (the cost per step of each, issue 24).

Run: ``.venv/bin/python benches/python/bench_python.py`` (``make bench`` installs the
module from a release build first; numbers depend on the build profile, see
docs/performance.md). ``--quick`` (``make test``'s smoke run): 32 sweep runs, one
repetition each, so that the benches are known to run, not to measure.
"""

from __future__ import annotations

import argparse
import statistics
import time
from typing import Any

import numpy as np

import vlm

TANK_PA = 5e5


def median_sweep_times(sc: vlm.Scenario, overrides: dict[str, np.ndarray], repeats: int) -> dict[int, float]:
    """Median wall time of ``vlm.sweep`` over ``repeats``, for 1 and 2 threads."""
    medians = {}
    for threads in (1, 2):
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = vlm.sweep(sc, overrides, threads=threads)
            times.append(time.perf_counter() - t0)
            assert all(e == "" for e in r["error"])
        medians[threads] = statistics.median(times)
    return medians


def sweep_bench(runs: int, repeats: int) -> None:
    sc = vlm.Scenario.paper().with_overrides(
        {
            "duration_s": 0.5,
            "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [0.5e-3, 0.0, 0.0, 0.0]}],
        }
    )
    medians = median_sweep_times(sc, {"thruster.alpha1": np.linspace(0.046, 0.05, runs)}, repeats)
    for threads in (1, 2):
        print(f"| sweep, {runs} runs of 0.5 s, threads = {threads} | {medians[threads]:.3f} s | "
              f"{runs / medians[threads]:.0f} runs/s |")
    print(f"| sweep speed-up, 2 threads over 1 | {medians[1] / medians[2]:.2f}x | |")


def fast_sweep_bench(variants: int, duration_s: float, repeats: int) -> None:
    sc = vlm.Scenario.paper().with_overrides({"duration_s": duration_s, "integrator.stepping": "fast"})
    medians = median_sweep_times(sc, {"thruster.alpha1": np.linspace(0.046, 0.05, variants)}, repeats)
    for threads in (1, 2):
        print(f"| fast-stepping sweep, {variants} paper runs of {duration_s:g} s, threads = {threads} "
              f"| {medians[threads]:.3f} s | |")
    print(f"| fast-stepping sweep speed-up, 2 threads over 1 | {medians[1] / medians[2]:.2f}x | |")


def scipy_bench(repeats: int) -> None:
    import scipy.integrate as si

    model = vlm.ChannelModel(vlm.Scenario.paper())
    voltage, t_end, rtol = 8.0, 0.2, 1e-8
    y0 = model.integrate(0.02, voltage, TANK_PA, rtol=1e-12)["y"]

    def ours() -> float:
        return float(model.integrate(t_end, voltage, TANK_PA, y0=y0, rtol=rtol)["valve_mass_kg"])

    def f(t: float, z: np.ndarray) -> np.ndarray:
        y = z[:5]
        out = model.outputs(y, voltage, TANK_PA)
        return np.concatenate([model.rhs(t, y, voltage, TANK_PA), [out["valve_mass_flow_kg_s"]]])

    z0 = np.concatenate([y0, [0.0]])
    atol = np.array([1e-16, 1e-12, 1e-20, 1e-21, 1e-9, 1e-18])

    def scipy(method: str) -> tuple[float, int]:
        sol = si.solve_ivp(f, (0.0, t_end), z0, method=method, rtol=rtol, atol=atol)
        assert sol.success, sol.message
        return float(sol.y[5, -1]), int(sol.nfev)

    def timed(fn):  # median of `repeats`
        ts, out = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            out = fn()
            ts.append(time.perf_counter() - t0)
        return statistics.median(ts), out

    t_vlm, m_vlm = timed(ours)
    print(f"| one channel, 0.2 s, rtol 1e-8: vlm (DOPRI5, Rust) | {t_vlm * 1e3:.2f} ms | mass {m_vlm:.9e} kg |")
    for method in ("Radau", "LSODA"):
        t_s, (m_s, nfev) = timed(lambda: scipy(method))
        print(f"| same: SciPy {method} on ChannelModel.rhs ({nfev} rhs calls) | {t_s * 1e3:.1f} ms "
              f"({t_s / t_vlm:.0f}x vlm) | mass rel. diff {abs(m_s / m_vlm - 1):.1e} |")


def stepping_bench(duration_s: float, repeats: int) -> None:
    sc = vlm.Scenario.paper().with_overrides({"duration_s": duration_s})

    def stepped() -> None:
        sim = vlm.Simulation(sc)
        while not sim.finished:
            sim.step()
            assert sim.sample is not None

    def timed(f: object) -> float:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f()  # type: ignore[operator]
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    t_sim = timed(lambda: vlm.simulate(sc))
    t_step = timed(stepped)
    print(f"| paper scenario {duration_s:g} s: vlm.simulate | {t_sim:.3f} s | {duration_s / t_sim:.0f}x real time |")
    print(f"| same, stepped from Python, one sample read per period | {t_step:.3f} s | "
          f"{t_sim / t_step:.2f} of simulate's speed |")


def basilisk_bench(duration_s: float, repeats: int) -> None:
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
    import basilisk_cosim as cosim

    sc = vlm.Scenario.paper()

    def median_wall(kind: str, step_s: float | None, messages: bool = True) -> float:
        return statistics.median(cosim.fly(sc, kind, duration_s, 0.1, step_s, messages).wall_s for _ in range(repeats))

    t_vlm = median_wall("vlm", None)
    t_quiet = median_wall("vlm", None, messages=False)
    t_ideal = median_wall("ideal", None)
    t_fine = median_wall("ideal", cosim.IDEAL_FINE_STEP_S)
    print(f"| Basilisk slew {duration_s:g} s, 5 ms: vlm's thrusters in the loop | {t_vlm:.3f} s | {duration_s / t_vlm:.0f}x real time |")
    print(f"| same, without the per-thruster THROutputMsg | {t_quiet:.3f} s | {duration_s / t_quiet:.0f}x real time |")
    print(f"| same, Basilisk alone, ideal thrusters at 5 ms | {t_ideal:.3f} s | {duration_s / t_ideal:.0f}x real time |")
    print(f"| same, Basilisk alone, ideal thrusters at 0.25 ms | {t_fine:.3f} s | {duration_s / t_fine:.0f}x real time |")


def calibration_bench(duration_s: float, repeats: int) -> None:
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))
    import calibrate_thrust_stand as stand

    sc = stand.stand(duration_s)
    trace, _ = stand.synthetic_test(sc)
    times, runs = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        fit = vlm.calibrate(sc, trace, stand.PARAMETERS)
        times.append(time.perf_counter() - t0)
        runs = fit.runs
    print(f"| calibration, 3 parameters, {duration_s:g} s trace at 1 kHz | {statistics.median(times):.2f} s | {runs} runs, {len(fit.cost_history)} evaluations |")


def fmu_bench(duration_s: float, repeats: int) -> None:
    """The FMU (``vlm fmu`` of the paper's propulsion system, duty inputs) stepped at 5 ms by
    FMPy's step API, against ``vlm.Simulation`` stepped period by period, the same duty."""
    import json
    import subprocess
    import tempfile
    from pathlib import Path

    import fmpy
    from fmpy.fmi3 import FMU3Slave

    root = Path(__file__).resolve().parents[2]
    vlm_bin = next((p for p in (root / "target" / "release" / "vlm", root / "target" / "debug" / "vlm") if p.is_file()), None)
    if vlm_bin is None:
        raise SystemExit("fmu_bench: build the vlm command and the FMU binary first (cargo build -p vlm-cli -p vlm-fmu)")
    sc = vlm.Scenario.paper().with_overrides({"duration_s": duration_s, "body": "external", "commands": [], "initial.rate_rad_s": [0.0, 0.0, 0.0]})
    with tempfile.TemporaryDirectory() as d:
        Path(d, "s.json").write_text(sc.to_json())
        subprocess.run([str(vlm_bin), "fmu", "s.json", "-o", "s.fmu"], cwd=d, check=True, capture_output=True)
        fmu = str(Path(d, "s.fmu"))
        md = fmpy.read_model_description(fmu)
        unzip = fmpy.extract(fmu)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        duty = [vr[f"thruster{c}.duty"] for c in range(4)]
        n = round(duration_s / 0.005)

        def through_fmu() -> None:
            s = FMU3Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="b")
            s.instantiate()
            s.enterInitializationMode()
            s.exitInitializationMode()
            for k in range(n):
                s.setFloat64(duty, [0.5] * 4)
                s.doStep(k * 0.005, 0.005)
                s.getFloat64([vr["total_impulse_n_s"]])
            s.terminate()
            s.freeInstance()

        def through_api() -> None:
            sim = vlm.Simulation(sc)
            sim.command("duty", duty=[0.5] * 4)
            while not sim.finished:
                sim.step()
                sim.state

        t_fmu = statistics.median(_timed(through_fmu) for _ in range(repeats))
        t_api = statistics.median(_timed(through_api) for _ in range(repeats))
    print(f"| paper propulsion {duration_s:g} s, duty 0.5: stepping API, one period a step | {t_api:.3f} s | {1e6 * t_api / n:.0f} us a step |")
    print(f"| same through the FMU and FMPy's step API, 5 ms steps | {t_fmu:.3f} s | {1e6 * t_fmu / n:.0f} us a step |")


def _timed(f: Any) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: 32 sweep runs, 2 fast ones of 2 s, no repetitions")
    args = parser.parse_args()
    print("| benchmark | median | notes |")
    print("|---|---|---|")
    sweep_bench(runs=32 if args.quick else 256, repeats=1 if args.quick else 3)
    fast_sweep_bench(variants=2 if args.quick else 12, duration_s=2.0 if args.quick else 200.0, repeats=1 if args.quick else 3)
    scipy_bench(repeats=1 if args.quick else 3)
    stepping_bench(duration_s=2.0 if args.quick else 60.0, repeats=1 if args.quick else 3)
    basilisk_bench(duration_s=1.0 if args.quick else 80.0, repeats=1 if args.quick else 3)
    calibration_bench(duration_s=2.0 if args.quick else 10.0, repeats=1 if args.quick else 3)
    fmu_bench(duration_s=0.5 if args.quick else 60.0, repeats=1 if args.quick else 3)
