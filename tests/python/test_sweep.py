"""Tests of vlm.sweep: agreement with single runs, thread independence, failures kept in
place, the released GIL, Ctrl-C, window means, SALib."""

from __future__ import annotations

import importlib
import json
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import vlm
from vlm import Scenario, simulate, sweep

# Fields that measure the wall clock, the only ones that differ between identical runs.
WALL_CLOCK = {"wall_time_s", "real_time_factor"}


def short(duration_s: float = 0.5) -> Scenario:
    return Scenario.paper().with_overrides(
        {
            "name": "sweep",
            "duration_s": duration_s,
            "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [0.5e-3, 0.25e-3, 0.0, 0.75e-3]}],
        }
    )


def variants(n: int) -> dict[str, npt.NDArray[np.float64]]:
    """``n`` variants along two parameters."""
    return {
        "valve.turns": np.linspace(900.0, 1100.0, n),
        "commands[0].thrust_n[0]": np.linspace(0.2e-3, 1.2e-3, n)[::-1].copy(),
    }


@pytest.fixture(scope="module")
def singles() -> list[dict[str, Any]]:
    sc = short()
    v = variants(32)
    out = []
    for i in range(32):
        run = simulate(sc.with_overrides({k: float(a[i]) for k, a in v.items()}))
        out.append(run.summary)
    return out


@pytest.mark.parametrize("threads", [1, 2])
def test_sweep_equals_single_runs(singles: list[dict[str, Any]], threads: int) -> None:
    result = sweep(short(), variants(32), threads=threads)
    assert set(result) >= {"error", "total_impulse_n_s", "name"}
    np.testing.assert_array_equal(result["error"], [""] * 32)
    scalar = [k for k, v in singles[0].items() if not isinstance(v, list) and k != "energy"]
    # The energy summary's scalars are `energy.<field>` (NaN: these runs do not account),
    # fast stepping's are `fast.<field>` (NaN: these runs step exactly).
    energy = {k for k in result if k.startswith(("energy.", "fast."))}
    assert {"fast.max_impulse_error", "fast.within_contract"} <= energy
    assert energy >= {"energy.electrical_energy_j", "energy.energy_per_impulse_j_n_s"}
    assert all(np.all(np.isnan(result[k])) for k in energy)
    assert set(result) == set(scalar) | {"error", "warning"} | energy
    np.testing.assert_array_equal(result["warning"], [""] * 32)
    fast = sweep(short().with_overrides({"integrator.stepping": "fast"}), variants(2), threads=threads)
    np.testing.assert_array_equal(fast["fast.within_contract"], [1.0, 1.0])
    assert np.all(fast["fast.exact_channel_periods"] > 0)
    for field in scalar:
        if field in WALL_CLOCK:
            continue
        expected = np.array([s[field] for s in singles])
        np.testing.assert_array_equal(result[field], expected, err_msg=field)
        assert len(result[field]) == 32
    # The variants differ: the thrust command of channel 0 changes the impulse.
    assert len(np.unique(result["total_impulse_n_s"])) == 32


def test_results_do_not_depend_on_the_thread_count() -> None:
    v = variants(6)
    a = sweep(short(0.3), v, threads=1)
    b = sweep(short(0.3), v, threads=2)
    c = sweep(short(0.3), v)
    for field in a:
        if field not in WALL_CLOCK:
            np.testing.assert_array_equal(a[field], b[field], err_msg=field)
            np.testing.assert_array_equal(a[field], c[field], err_msg=field)


def test_failed_runs_stay_in_place() -> None:
    turns = [1000.0, -1.0, 1100.0, float("nan"), 900.0]
    result = sweep(short(0.2), {"valve.turns": turns}, threads=2)
    err = result["error"]
    assert err[0] == err[2] == err[4] == ""
    assert err[1].startswith("ScenarioError: ") and "valve.turns = -1" in err[1]
    assert err[3].startswith("ScenarioError: ") and "finite" in err[3]
    impulse = result["total_impulse_n_s"]
    assert np.isnan(impulse[1]) and np.isnan(impulse[3])
    assert np.all(np.isfinite(impulse[[0, 2, 4]]))
    ok = sweep(short(0.2), {"valve.turns": [1100.0]})
    assert ok["total_impulse_n_s"][0] == impulse[2]


def test_simulation_failures_are_reported_per_run() -> None:
    # The second run's step bound is below the integrator's 1e-14 s floor.
    result = sweep(short(0.5), {"integrator.max_step_s": [5e-3, 1e-15]})
    assert result["error"][0] == ""
    assert result["error"][1].startswith("SimulationError: numerical failure at t = ")


def test_argument_errors() -> None:
    sc = short(0.2)
    with pytest.raises(ValueError, match="same length"):
        sweep(sc, {"valve.turns": [1.0, 2.0], "valve.damping_n_s_m": [1.0]})
    with pytest.raises(vlm.ScenarioError, match="unknown path 'valve.turnz'"):
        sweep(sc, {"valve.turnz": [1.0]})
    with pytest.raises(ValueError, match="empty"):
        sweep(sc, {})
    with pytest.raises(ValueError, match="threads"):
        sweep(sc, {"valve.turns": [1.0]}, threads=0)
    with pytest.raises(ValueError, match="window_start_s"):
        sweep(sc, {"valve.turns": [1.0]}, window_start_s=-1.0)
    with pytest.raises(TypeError, match="sequence"):
        sweep(sc, {"name": "abc"})
    with pytest.raises(TypeError, match="sequence"):
        sweep(sc, {"valve.turns": 1000.0})  # type: ignore[dict-item]


def test_empty_sweep_returns_empty_arrays() -> None:
    result = sweep(short(0.2), {"valve.turns": []})
    assert all(len(v) == 0 for v in result.values())
    assert result["error"].dtype.kind == "U"
    assert result["total_impulse_n_s"].dtype == np.float64


def test_window_means_agree_with_the_recorded_totals() -> None:
    sc = short(1.0)
    run = simulate(sc, log_rate_hz=200.0)
    result = sweep(sc, {"name": ["w"]}, window_start_s=0.4)
    sig, t = run.signals, run.t
    i = int(np.flatnonzero(np.isclose(t, 0.4))[0])
    dt = t[-1] - t[i]
    impulse = sig["total_impulse_n_s"][-1] - sig["total_impulse_n_s"][i]
    expelled = sig["propellant_expelled_kg"][-1] - sig["propellant_expelled_kg"][i]
    drawn = sig["tank.propellant_kg"][i] - sig["tank.propellant_kg"][-1]
    # Truth: the same integrated totals, read at the same period boundary from the recorder
    # and by the sweep. Tolerance: rounding (the window start to 1e-12 s; the means to 1e-12
    # relative, measured within it with abs=0).
    assert result["window.start_s"][0] == pytest.approx(0.4, abs=1e-12)
    assert result["window.thrust_n"][0] == pytest.approx(impulse / dt, rel=1e-12, abs=0.0)
    assert result["window.nozzle_mass_flow_kg_s"][0] == pytest.approx(expelled / dt, rel=1e-12, abs=0.0)
    assert result["window.valve_mass_flow_kg_s"][0] == pytest.approx(drawn / dt, rel=1e-12, abs=0.0)
    assert result["window.specific_impulse_s"][0] == pytest.approx(impulse / (expelled * 9.80665), rel=1e-12, abs=0.0)
    # The loops hold 0.5 + 0.25 + 0 + 0.75 mN (all in the dry-chamber regime: fast).
    # Regression limit on the loops' error over the window: measured -0.088 %, limit 1 %.
    assert result["window.thrust_n"][0] == pytest.approx(1.5e-3, rel=0.01, abs=0.0)


def test_window_after_the_end_gives_nan() -> None:
    result = sweep(short(0.2), {"name": ["w"]}, window_start_s=5.0)
    assert np.isnan(result["window.thrust_n"][0])
    assert result["error"][0] == ""


# ---- Ctrl-C, the released GIL, the pool size: in a child process -------------------------
#
# These tests must not depend on the machine's speed or load. The work is endless (1e9
# simulated seconds), so it cannot finish before the interrupt: at zero thrust a run goes at
# about 840x real time here, so 1e9 s is some 14 days of work, and every PWM period (2e11 of
# them) costs at least one integrator step whatever the machine. Ctrl-C (a real SIGINT) is
# sent only once the work has observably started: the extension's worker thread `vlm-run`
# exists in /proc/PID/task. The child runs in its own process so that a sweep that ignored
# Ctrl-C or held the GIL fails the test at a deadline instead of hanging the suite.

# A run at zero thrust: nothing flows, the tank never empties, nothing ends the run early.
CHILD = r"""
import json, os, signal, sys, threading, time
# A process started in the background by a non-interactive shell inherits SIGINT ignored,
# and Python then installs no KeyboardInterrupt handler: this child must have one whatever
# started the test run (CI, nohup, a script with `&`).
signal.signal(signal.SIGINT, signal.default_int_handler)
args = json.loads(sys.argv[1])
if args["pin_cpu"]:
    # One CPU: std::thread::available_parallelism() is then 1 (a cgroup quota only lowers it).
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
import vlm

def say(**event):
    print(json.dumps(event), flush=True)

sc = vlm.Scenario.paper().with_overrides(
    {"name": "endless", "duration_s": 1e9, "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [0.0] * 4}]}
)

def worker_started():
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                if f.read().strip() == "vlm-run":
                    return True
        except OSError:
            pass
    return False

def probe():
    # Pure Python: it can only run while the main thread, inside the sweep, has released
    # the GIL. A fixed amount of work, done while the endless sweep is under way.
    while not worker_started():
        time.sleep(0.001)
    n = 0
    for _ in range(200_000):
        n += 1
    say(event="probe_done", n=n)

if args["gil_probe"]:
    threading.Thread(target=probe, daemon=True).start()
try:
    if args["call"] == "sweep":
        vlm.sweep(sc, {"valve.turns": [1000.0] * args["variants"]}, threads=args["threads"])
    else:
        # One sample per 1000 simulated s: the recorder's memory stays small.
        vlm.simulate(sc, log_rate_hz=1e-3)
except KeyboardInterrupt as e:
    say(event="end", raised="KeyboardInterrupt", message=str(e))
else:
    say(event="end", raised=None)
"""

# Deadlines that bound what takes milliseconds (start-up of a Python process, the end of a
# run after Ctrl-C) on a loaded machine, and are far below the endless work (days).
START_S = 120.0
STOP_S = 60.0


def thread_names(pid: int) -> list[str]:
    names = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            names.append((task / "comm").read_text().strip())
        except OSError:
            pass  # the thread ended meanwhile
    return names


@dataclass
class ChildRun:
    events: list[dict[str, Any]]
    pool: int  # the most `vlm-sweep-*` threads seen at once
    stop_s: float  # from SIGINT to the child's report that the call raised


def interrupted_child(
    call: str, *, variants: int = 2, threads: int | None = None, pin_cpu: bool = False, gil_probe: bool = False, pool: int = 0
) -> ChildRun:
    """Runs the endless `call` in a child; once its worker thread exists (and, with
    `gil_probe`, once the probe has done its work; with `pool`, once that many sweep threads
    exist), sends SIGINT and collects what the child said."""
    args = {"call": call, "variants": variants, "threads": threads, "pin_cpu": pin_cpu, "gil_probe": gil_probe}
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, json.dumps(args)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: queue.Queue[str] = queue.Queue()

    def read() -> None:
        for line in proc.stdout or []:
            lines.put(line)

    threading.Thread(target=read, daemon=True).start()
    events: list[dict[str, Any]] = []

    def wait_for(condition: Callable[[], bool], what: str, limit_s: float) -> None:
        deadline = time.monotonic() + limit_s
        while not condition():
            if proc.poll() is not None:
                raise AssertionError(f"the child ended before {what}: {proc.stderr.read() if proc.stderr else ''}")
            assert time.monotonic() < deadline, f"no {what} after {limit_s} s"
            try:
                events.append(json.loads(lines.get(timeout=0.01)))
            except queue.Empty:
                pass

    def sweep_threads() -> int:
        return sum(1 for n in thread_names(proc.pid) if n.startswith("vlm-sweep-"))

    seen = 0
    try:
        wait_for(lambda: "vlm-run" in thread_names(proc.pid), "worker thread", START_S)
        if gil_probe:
            wait_for(lambda: any(e["event"] == "probe_done" for e in events), "probe result", START_S)
        if pool:
            # Thread names are set by each thread as it starts: wait for the expected count,
            # then keep looking for a while for any beyond it.
            wait_for(lambda: sweep_threads() >= pool, f"{pool} sweep threads", START_S)
            until = time.monotonic() + 0.5
            while time.monotonic() < until:
                seen = max(seen, sweep_threads())
                time.sleep(0.01)
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        wait_for(lambda: any(e["event"] == "end" for e in events), "end of the call after SIGINT", STOP_S)
        stop_s = time.monotonic() - t0
        proc.wait(timeout=STOP_S)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return ChildRun(events=events, pool=seen, stop_s=stop_s)


def test_ctrl_c_stops_a_long_sweep_promptly() -> None:
    child = interrupted_child("sweep", variants=2, threads=2)
    (end,) = [e for e in child.events if e["event"] == "end"]
    assert end["raised"] == "KeyboardInterrupt", end
    # Promptness: every run polls the cancel flag once per PWM period (microseconds of
    # work) and the waiting thread checks for signals every 20 ms, so the call ends within
    # tens of milliseconds; 10 s leaves a factor of 100 for a loaded machine, and the work
    # itself is days.
    assert child.stop_s < 10.0, child.stop_s


def test_ctrl_c_stops_a_long_simulation_promptly() -> None:
    child = interrupted_child("simulate")
    (end,) = [e for e in child.events if e["event"] == "end"]
    assert end["raised"] == "KeyboardInterrupt", end
    # As for the sweep: tens of milliseconds expected, 10 s allowed, days of work otherwise.
    assert child.stop_s < 10.0, child.stop_s


def test_gil_is_released_during_a_sweep() -> None:
    """A pure-Python thread in the child does a fixed amount of work while the endless
    sweep runs (SIGINT is sent only after it reported): it could not if the sweep held the
    GIL, and the child would then reach the deadline instead."""
    child = interrupted_child("sweep", variants=4, threads=2, gil_probe=True)
    kinds = [e["event"] for e in child.events]
    assert kinds == ["probe_done", "end"], child.events
    assert child.events[0]["n"] == 200_000
    assert child.events[1]["raised"] == "KeyboardInterrupt"


@pytest.mark.parametrize(
    ("variants", "threads", "expected"),
    [
        (2, 10**6, 2),  # at most one thread per run
        (7, 10**6, 4),  # at most 4 per CPU (the child is pinned to one CPU)
        (7, 10**30, 4),  # larger than any usize: clamped likewise
        (7, 3, 3),  # below both bounds: as asked
        (7, None, 1),  # the default: one per CPU
    ],
)
def test_the_sweeps_thread_count_is_bounded(variants: int, threads: int | None, expected: int) -> None:
    """The pool's threads are named `vlm-sweep-<i>`: their number is read from /proc."""
    child = interrupted_child("sweep", variants=variants, threads=threads, pin_cpu=True, pool=expected)
    assert child.pool == expected
    assert child.events[-1]["raised"] == "KeyboardInterrupt"


def test_a_huge_thread_count_on_one_variant_runs_like_one_thread() -> None:
    """threads=10**6 once started 10**6 threads; bounded, it is one run on one thread."""
    sc = short(0.05)
    huge = sweep(sc, {"valve.turns": [1000.0]}, threads=10**6)
    one = sweep(sc, {"valve.turns": [1000.0]}, threads=1)
    assert huge["error"][0] == ""
    for field in one:
        if field not in WALL_CLOCK:
            np.testing.assert_array_equal(huge[field], one[field], err_msg=field)


def test_bad_thread_counts_name_the_argument_and_the_range() -> None:
    sc = short(0.05)
    for bad in (0, -1, -(10**30)):
        with pytest.raises(ValueError, match=rf"threads = {bad}: must be >= 1 .*clamped"):
            sweep(sc, {"valve.turns": [1.0]}, threads=bad)
    for wrong in (True, 1.5, "2"):
        with pytest.raises(TypeError, match="threads: expected an int >= 1 or None"):
            sweep(sc, {"valve.turns": [1.0]}, threads=wrong)  # type: ignore[arg-type]
    # Integers of other types (numpy) are ints.
    assert sweep(sc, {"valve.turns": [1000.0]}, threads=np.int64(2))["error"][0] == ""


def test_salib_sample_matrix_goes_straight_in() -> None:
    sample: Any = importlib.import_module("SALib.sample.morris")
    analyze: Any = importlib.import_module("SALib.analyze.morris")
    names = ["valve.turns", "thruster.beta1"]
    bounds = [[900.0, 1100.0], [400.0, 800.0]]
    problem = {"num_vars": 2, "names": names, "bounds": bounds}
    x = sample.sample(problem, N=2, num_levels=4, seed=1)
    result = sweep(short(0.3), dict(zip(names, x.T)))
    assert np.all(result["error"] == "")
    y = result["mean_specific_impulse_s"]
    assert y.shape == (x.shape[0],)
    si = analyze.analyze(problem, x, y, num_levels=4)
    assert list(si["names"]) == names
    # Truth (Morris' definition, computed here from X and Y): each trajectory is 3 rows, and
    # consecutive rows differ in one parameter; the elementary effect is the change of Y per
    # change of that parameter as a fraction of its range. Tolerance: rounding only.
    effects: list[list[float]] = [[], []]
    for r in range(0, len(x), 3):
        for k in range(r, r + 2):
            changed = np.flatnonzero(x[k + 1] != x[k])
            assert len(changed) == 1, x[k : k + 2]
            j = int(changed[0])
            step = (x[k + 1, j] - x[k, j]) / (bounds[j][1] - bounds[j][0])
            effects[j].append(float((y[k + 1] - y[k]) / step))
    for j in range(2):
        assert si["mu_star"][j] == pytest.approx(np.mean(np.abs(effects[j])), rel=1e-12, abs=0.0)
        assert si["mu"][j] == pytest.approx(np.mean(effects[j]), rel=1e-12, abs=0.0)
    # Physics: the loop holds the thrust, so it holds the chamber pressure (the momentum
    # thrust does not depend on beta1), where a larger beta1 is more mass flow (eq. (15)):
    # every elementary effect of beta1 on the Isp is negative.
    assert all(e < 0.0 for e in effects[1]), effects
    # The valve's turns act on the Isp only through the chamber's small transients: beta1
    # dominates. Regression limit: measured ratio of mu_star 212; asserted > 10.
    assert si["mu_star"][1] > 10.0 * si["mu_star"][0], si["mu_star"]


def test_sweep_returns_each_variants_warnings() -> None:
    """The `warning` array holds each variant's Scenario.warnings(): here an RK4 step above
    the stability limit (57 us for the paper's chamber at 5 bar) in the second variant only."""
    sc = short().with_overrides({"integrator.method": "rk4", "duration_s": 0.05})
    result = sweep(sc, {"integrator.rk4_step_s": [2e-5, 1e-4]})
    assert result["warning"].dtype.kind == "U"
    assert result["warning"][0] == ""
    assert result["warning"][1].startswith("integrator.rk4_step_s = 0.0001: RK4 is unstable above")
    np.testing.assert_array_equal(result["error"], ["", ""])


def test_an_absurdly_stiff_variant_fails_quickly_and_the_sweep_goes_on() -> None:
    """A damping of 1e-9 N s/m makes the inertia-free plunger a 1e13 1/s mode: the variant
    runs out of its step budget and fails with a message naming the component, instead of
    holding up the sweep."""
    result = sweep(short(0.1), {"valve.damping_n_s_m": [500.0, 1e-9, 550.0]}, threads=1)
    assert result["error"][0] == "" and result["error"][2] == ""
    err = str(result["error"][1])
    assert err.startswith("SimulationError: numerical failure at t = "), err
    assert "channel[0].valve.position_m" in err and "50000 steps" in err, err
    assert np.isfinite(result["total_impulse_n_s"][[0, 2]]).all()
