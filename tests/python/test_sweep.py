"""Tests of vlm.sweep: agreement with single runs, thread independence, failures kept in
place, the released GIL, Ctrl-C, window means, SALib."""

from __future__ import annotations

import _thread
import threading
import time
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
    scalar = [k for k, v in singles[0].items() if not isinstance(v, list)]
    assert set(result) == set(scalar) | {"error", "warning"}
    np.testing.assert_array_equal(result["warning"], [""] * 32)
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
    assert result["window.start_s"][0] == pytest.approx(0.4, abs=1e-12)
    assert result["window.thrust_n"][0] == pytest.approx(impulse / dt, rel=1e-12)
    assert result["window.nozzle_mass_flow_kg_s"][0] == pytest.approx(expelled / dt, rel=1e-12)
    assert result["window.valve_mass_flow_kg_s"][0] == pytest.approx(drawn / dt, rel=1e-12)
    assert result["window.specific_impulse_s"][0] == pytest.approx(impulse / (expelled * 9.80665), rel=1e-12)
    # The loops hold 0.5 + 0.25 + 0 + 0.75 mN (all in the dry-chamber regime: fast).
    assert result["window.thrust_n"][0] == pytest.approx(1.5e-3, rel=0.01)


def test_window_after_the_end_gives_nan() -> None:
    result = sweep(short(0.2), {"name": ["w"]}, window_start_s=5.0)
    assert np.isnan(result["window.thrust_n"][0])
    assert result["error"][0] == ""


def test_gil_is_released_during_a_sweep() -> None:
    ticks = 0
    stop = threading.Event()

    def count() -> None:
        nonlocal ticks
        while not stop.is_set():
            ticks += 1

    worker = threading.Thread(target=count)
    worker.start()
    try:
        time.sleep(0.05)
        before = ticks
        t0 = time.perf_counter()
        sweep(short(3.0), {"valve.turns": [1000.0] * 8}, threads=2)
        elapsed = time.perf_counter() - t0
        during = ticks - before
    finally:
        stop.set()
        worker.join()
    # A pure-Python loop needs the GIL: it could only tick at the 5 ms switch points
    # (a few thousand ticks at most) if the sweep held it.
    assert elapsed > 0.05
    assert during > 100_000 * elapsed


def test_ctrl_c_stops_a_long_sweep_promptly() -> None:
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            # 2 x 60 simulated seconds: about 4 s of work on two threads.
            sweep(short(60.0), {"valve.turns": [1000.0, 1000.0]}, threads=2)
    finally:
        timer.cancel()
    assert time.perf_counter() - t0 < 1.5


def test_ctrl_c_stops_a_long_simulation_promptly() -> None:
    timer = threading.Timer(0.3, _thread.interrupt_main)
    timer.start()
    t0 = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            simulate(short(120.0))
    finally:
        timer.cancel()
    assert time.perf_counter() - t0 < 1.5


def test_salib_sample_matrix_goes_straight_in() -> None:
    pytest.importorskip("SALib")
    sample = pytest.importorskip("SALib.sample.morris")
    analyze = pytest.importorskip("SALib.analyze.morris")
    names = ["valve.turns", "thruster.beta1"]
    problem = {"num_vars": 2, "names": names, "bounds": [[900.0, 1100.0], [400.0, 800.0]]}
    x = sample.sample(problem, N=2, num_levels=4, seed=1)
    result = sweep(short(0.3), dict(zip(names, x.T)))
    assert np.all(result["error"] == "")
    y = result["mean_specific_impulse_s"]
    assert y.shape == (x.shape[0],)
    si = analyze.analyze(problem, x, y, num_levels=4)
    assert list(si["names"]) == names
    # At the same chamber pressure a larger beta1 means more mass flow for the same
    # thrust (the momentum thrust does not depend on beta1): beta1 matters for Isp.
    assert si["mu_star"][1] > 0.0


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
