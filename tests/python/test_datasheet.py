"""The thruster datasheet (vlm.characterize, vlm characterize) and its Basilisk export.

The physics checks of the datasheet itself (steady thrust against the isentropic nozzle,
minimum on-time against the closed-form coil current, the linear asymptote, mass balance,
the vent time constant) are in crates/vlm-core/src/characterize/tests.rs; here: the Python
tables, the CLI files, and Basilisk's thruster effector against vlm's impulse bits.
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import vlm
from vlm import basilisk

ROOT = Path(__file__).resolve().parents[2]
P_TANK = 5e5
# The comparison's pulse train: from just above the minimum on-time to the datasheet's
# longest pulse.
ON_TIMES = [5e-3, 1e-2, 2e-2, 5e-2, 1e-1]


@pytest.fixture(scope="module")
def sheet() -> vlm.Datasheet:
    return vlm.characterize(tank_pressures_pa=[P_TANK, 2e5], on_times_s=[1e-4, 1e-3, *ON_TIMES], duties=[0.3, 0.6, 1.0])


@pytest.fixture(scope="module")
def full_grid() -> vlm.Datasheet:
    """The full on-time grid (49 from 0.1 to 100 ms), on which the export is calibrated."""
    return vlm.characterize(tank_pressures_pa=[P_TANK, 2e5], duties=[1.0])


def test_tables_have_the_grids_shapes(sheet: vlm.Datasheet) -> None:
    assert sheet.tank_pressure_pa.tolist() == [P_TANK, 2e5]
    assert sheet.pulses["impulse_n_s"].shape == (2, 7)
    assert sheet.duty_sweep["thrust_n"].shape == (2, 3)
    assert sheet.summary["steady_thrust_n"].shape == (2,)
    assert all(b.shape[1] == 2 and len(b) > 10 for b in sheet.build_up + sheet.tail_off)
    # 0.1 ms is below the minimum on-time at both pressures: the valve stays shut.
    assert (sheet.pulses["impulse_n_s"][:, 0] == 0).all()
    assert np.isnan(sheet.pulses["lift_off_s"][:, 0]).all()
    assert (sheet.summary["minimum_on_time_s"] > 1e-4).all()
    # Impulse grows with on-time and with tank pressure.
    imp = sheet.pulses["impulse_n_s"]
    assert (np.diff(imp[:, 1:], axis=1) > 0).all() and (imp[0, 1:] > imp[1, 1:]).all()
    # The duty-1 point of the sweep and the step response are the same steady state
    # (each steady to 1e-4 of the thrust).
    np.testing.assert_allclose(sheet.duty_sweep["thrust_n"][:, -1], sheet.summary["steady_thrust_n"], rtol=5e-4)


def test_bad_options_name_the_field() -> None:
    with pytest.raises(vlm.ScenarioError, match=r"thruster.*7.*0 to 3"):
        vlm.characterize(thruster=7, on_times_s=[1e-3], duties=[1.0])
    with pytest.raises(vlm.ScenarioError, match=r"on_times_s\[0\]"):
        vlm.characterize(on_times_s=[-1.0], duties=[1.0])


def test_cli_writes_the_tables_and_plots(tmp_path: Path) -> None:
    exe = Path(os.environ.get("VLM_BIN", ROOT / "target" / "debug" / "vlm"))
    assert exe.is_file(), f"the vlm binary is not built ({exe})"
    out = tmp_path / "sheet"
    plots = tmp_path / "plots"
    proc = subprocess.run(
        [str(exe), "characterize", "--quick", "--tank-pressure", "5e5", "-o", str(out), "--plots", str(plots)],
        capture_output=True,
        text=True,
        timeout=600,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, proc.stderr
    assert "F_steady" in proc.stdout and "5.000" in proc.stdout
    doc = json.loads((out / "datasheet.json").read_text())
    with open(out / "summary.csv", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1
    assert float(rows[0]["steady_thrust_n"]) == doc["pressures"][0]["step"]["steady_thrust_n"]
    with open(out / "pulses.csv", encoding="utf-8") as f:
        assert len(list(csv.DictReader(f))) == 7
    for name in ["impulse_bit", "duty", "isp", "build_up", "tail_off"]:
        assert (plots / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The Python module reads the CLI's document.
    again = vlm.Datasheet.from_json((out / "datasheet.json").read_text())
    assert again.summary["steady_thrust_n"][0] == doc["pressures"][0]["step"]["steady_thrust_n"]
    bad = subprocess.run(
        [str(exe), "characterize", "--quick", "--thruster", "9", "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        stdin=subprocess.DEVNULL,
    )
    assert bad.returncode == 2 and "thruster" in bad.stderr and "0 to 3" in bad.stderr


def test_export_ramps_are_monotone_and_round_trip(sheet: vlm.Datasheet, tmp_path: Path) -> None:
    path = tmp_path / "thruster.json"
    basilisk.write(sheet, path)
    doc = basilisk.read(path)
    assert doc["format"] == basilisk.FORMAT
    assert [e["tank_pressure_pa"] for e in doc["pressures"]] == [2e5, P_TANK]
    for e in doc["pressures"]:
        on = np.array(e["on_ramp"])
        off = np.array(e["off_ramp"])
        assert (np.diff(on[:, 0]) > 0).all() and (np.diff(on[:, 1]) > 0).all()
        assert (np.diff(off[:, 0]) > 0).all() and (np.diff(off[:, 1]) < 0).all()
        assert on[0, 1] == 0 and on[-1, 1] == 1 and off[0, 1] == 1 and off[-1, 1] == 0
    # Interpolation between the tabulated pressures, and a clear error outside them.
    cfg = basilisk.thruster_config(doc, 3.5e5)
    f = sheet.summary["steady_thrust_n"]
    assert cfg.MaxThrust == pytest.approx(0.5 * (f[0] + f[1]), rel=1e-12)
    with pytest.raises(ValueError, match="tank_pressure_pa = 600000.0"):
        basilisk.thruster_config(doc, 6e5)


def test_basilisk_impulse_per_pulse_agrees_with_vlm(sheet: vlm.Datasheet, full_grid: vlm.Datasheet) -> None:
    """Basilisk's thrusterDynamicEffector with the export, fired with the pulse train.

    Truth: vlm's impulse bits (the physics), at on-times between the tabulated ones except
    10 and 100 ms. What limits the agreement, measured (validation.md §12):
    - the interpolation between tabulated on-times (16 per decade): the off-ramp is exact
      for a tabulated single pulse; 2.2 % at 5 ms (steep: I ~ 1.8e-6 N s there, 1.1e-5 at
      10 ms), 0.5 % at 20 ms, below 0.01 % at 10, 50 and 100 ms: bound 3 %;
    - the step: the effector ends a pulse at its integration stages (RK4: t, t + h/2,
      t + h), which at 1 ms against 0.1 ms changes these impulses by at most 0.03 %.
    """
    doc = basilisk.export(full_grid)
    vlm_imp = sheet.pulses["impulse_n_s"][0, 2:]
    coarse = basilisk.pulse_impulses(doc, ON_TIMES, step_s=1e-3, tank_pressure_pa=P_TANK)
    rel = coarse / vlm_imp - 1
    print("on-times", ON_TIMES, "vlm", vlm_imp, "Basilisk at 1 ms", coarse, "relative", rel)
    assert np.abs(rel).max() < 0.03, rel
    # On the tabulated 10 and 100 ms the export is exact up to the step (measured 1e-4).
    assert abs(rel[1]) < 1e-3 and abs(rel[4]) < 1e-3, rel


def test_basilisk_step_quantises_short_pulses_away(full_grid: vlm.Datasheet) -> None:
    """At a 5 ms step, a pulse shorter than half a step delivers nothing in Basilisk: the
    command is read at a task step t, the effector evaluates the thrust at the RK4 stages
    t, t + h/2 and t + h, the on-ramp's factor is 0 at t (the valve's dead time), and at
    t + h/2 the command has ended (the off-ramp starts from factor 0). vlm's impulse there
    is at most 1.2 % of a step at full thrust (9e-8 N s at 2.4 ms against 7.7e-6 N s)."""
    doc = basilisk.export(full_grid)
    short = [5e-4, 1e-3, 2.4e-3]
    vlm_imp = vlm.characterize(tank_pressures_pa=[P_TANK], on_times_s=short, duties=[1.0]).pulses["impulse_n_s"][0]
    step_worth = full_grid.summary["steady_thrust_n"][0] * 5e-3
    assert (vlm_imp > 0).all() and (vlm_imp < 0.015 * step_worth).all()
    at_5ms = basilisk.pulse_impulses(doc, short, step_s=5e-3, tank_pressure_pa=P_TANK)
    assert (at_5ms == 0).all(), at_5ms
