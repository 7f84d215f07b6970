"""Thruster layouts from Python: per-thruster override and sweep paths, the shipped
multi-thruster scenario files, and the Monte Carlo example of chip-to-chip dispersion."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import vlm

ROOT = Path(__file__).resolve().parents[2]


def test_a_per_thruster_path_reads_the_shared_value_until_set() -> None:
    sc = vlm.Scenario.paper()
    shared = sc.get("thruster.throat_area_m2")
    assert sc.get("thrusters.2.thruster.throat_area_m2") == shared
    changed = sc.with_overrides({"thrusters.2.thruster.throat_area_m2": 1.1 * shared})
    assert changed.get("thrusters.2.thruster.throat_area_m2") == 1.1 * shared
    assert changed.get("thrusters.1.thruster.throat_area_m2") == shared
    # Nested objects too.
    deep = sc.with_overrides({"thrusters[0].thruster.heater.gain_k_w_s": 27.0})
    assert deep.get("thrusters.0.thruster.heater.gain_k_w_s") == 27.0
    assert deep.get("thruster.heater.gain_k_w_s") == sc.get("thruster.heater.gain_k_w_s")


def test_per_thruster_paths_are_checked_against_the_shared_fields() -> None:
    sc = vlm.Scenario.paper()
    with pytest.raises(vlm.ScenarioError, match="throat_area_m2"):
        sc.with_overrides({"thrusters.2.thruster.throat_aera_m2": 2e-9})
    with pytest.raises(vlm.ScenarioError, match="index 7 out of range"):
        sc.with_overrides({"thrusters.7.thruster.throat_area_m2": 2e-9})
    with pytest.raises(vlm.ScenarioError, match=r"thrusters\[1\]\.thruster\.throat_area_m2"):
        sc.with_overrides({"thrusters.1.thruster.throat_area_m2": -1.0})


def test_a_sweep_over_one_thruster_changes_that_thruster_only() -> None:
    sc = vlm.Scenario.paper().with_overrides({"duration_s": 3.0})
    a0 = sc.get("thruster.throat_area_m2")
    r = vlm.sweep(sc, {"thrusters.2.thruster.throat_area_m2": np.array([a0, 1.2 * a0])}, threads=2)
    assert list(r["error"]) == ["", ""]
    # The same run at the shared value is the plain scenario's, bit for bit.
    base = vlm.simulate(sc, log_rate_hz=None).summary
    assert r["total_impulse_n_s"][0] == base["total_impulse_n_s"]
    # A larger throat at the same thrust commands: the loop holds the thrust (so the
    # impulse barely moves) at a lower chamber pressure.
    assert r["total_impulse_n_s"][1] != r["total_impulse_n_s"][0]
    run = vlm.simulate(sc.with_overrides({"thrusters.2.thruster.throat_area_m2": 1.2 * a0}))
    p = run.signals["thruster2.chamber_pressure_pa"][-1]
    q = run.signals["thruster1.chamber_pressure_pa"][-1]
    assert p < q


@pytest.mark.parametrize(
    ("name", "thrusters"),
    [
        ("one_thruster", 1),
        ("two_thruster_yaw_couple", 2),
        ("six_thrusters", 6),
        ("eight_thrusters_dispersion_fault", 8),
        ("sixteen_thrusters", 16),
    ],
)
def test_shipped_layouts_run_from_python_with_a_signal_set_per_thruster(name: str, thrusters: int) -> None:
    sc = vlm.Scenario.from_file(ROOT / "scenarios" / f"{name}.json").with_overrides({"duration_s": 2.0})
    run = vlm.simulate(sc)
    names = set(run.signals)
    for c in range(thrusters):
        assert f"thruster{c}.thrust_n" in names and f"valve{c}.current_a" in names
    assert f"thruster{thrusters}.thrust_n" not in names
    assert run.summary["mass_balance_relative_error"] < 1e-12


def test_the_eight_thruster_fault_is_logged_as_an_event() -> None:
    sc = vlm.Scenario.from_file(ROOT / "scenarios" / "eight_thrusters_dispersion_fault.json")
    run = vlm.simulate(sc.with_overrides({"duration_s": 61.0}), log_rate_hz=1.0)
    (t, message), = [(t, m) for t, m in run.events if "fault" in m]
    assert t == 60.0 and "thruster 2: valve stuck closed, isolated" in message
    # From then on thruster 2 draws nothing.
    i = np.searchsorted(run.t, 60.0)
    assert np.all(run.signals["valve2.mass_flow_kg_s"][i:] == 0.0)


def test_the_monte_carlo_example_spreads_error_and_propellant(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("mc", ROOT / "examples" / "monte_carlo_dispersion.py")
    assert spec and spec.loader
    mc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mc)
    png = tmp_path / "spread.png"
    out = mc.main(["--runs", "6", "--duration", "20", "--threads", "2", "--plot", str(png)])
    # The figure (matplotlib, the `plot` extra, installed by make test): a PNG file.
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    error, used = out["error_deg"], out["propellant_used_kg"]
    assert error.shape == (6,) and used.shape == (6,)
    assert np.all(np.isfinite(error)) and np.all(used > 0)
    # Dispersed chips: the runs differ.
    assert np.std(used) > 0 and np.std(error) > 0
    assert not math.isnan(float(np.mean(error)))
