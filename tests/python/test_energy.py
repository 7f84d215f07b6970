"""The chip's energy balance and energy accounting from Python and the CLI (docs/model.md
§4c): the option read from JSON, the summary's energies, the coil power signals, and the
figure script."""

from __future__ import annotations

import importlib.util
import json
import subprocess
from pathlib import Path

import pytest

import vlm
from test_cli import vlm_bin

ROOT = Path(__file__).resolve().parents[2]


def energy_scenario(duration_s: float) -> vlm.Scenario:
    return vlm.Scenario.from_file(ROOT / "scenarios" / "paper_energy.json").with_overrides({"duration_s": duration_s})


def test_the_energy_option_runs_from_python_with_its_summary() -> None:
    sc = energy_scenario(5.0)
    assert sc.get("thruster.thermal.model") == "energy_balance"
    run = vlm.simulate(sc)
    e = run.summary["energy"]
    assert e is not None and len(e["thrusters"]) == 4
    assert e["balance_relative_error"] < 1e-9
    t = e["thrusters"][0]
    assert t["heater_energy_j"] == pytest.approx(t["stored_heat_j"] + t["loss_energy_j"] + t["propellant_heat_j"], rel=1e-9)
    # Signals: the coil's V i on the valve, the total on the totals.
    assert "valve0.coil_power_w" in run.signals and "total_electrical_power_w" in run.signals
    # Without the option (and without recorder.energy) there is no energy summary.
    assert vlm.simulate(vlm.Scenario.paper().with_overrides({"duration_s": 0.1})).summary["energy"] is None
    assert vlm.simulate(
        vlm.Scenario.paper().with_overrides({"duration_s": 0.1, "recorder.energy": True})
    ).summary["energy"] is not None


def test_the_energy_option_runs_from_the_cli(tmp_path: Path) -> None:
    doc = json.loads((ROOT / "scenarios" / "paper_energy.json").read_text(encoding="utf-8"))
    doc["duration_s"] = 2.0
    (tmp_path / "e.json").write_text(json.dumps(doc), encoding="utf-8")
    out = subprocess.run(
        [str(vlm_bin()), "run", "e.json", "--no-log", "--json", "--quiet"],
        cwd=tmp_path, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=600, check=False,
    )
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["energy"]["balance_relative_error"] < 1e-9
    table = subprocess.run(
        [str(vlm_bin()), "run", "e.json", "--no-log", "--quiet"],
        cwd=tmp_path, capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=600, check=False,
    )
    assert "power and energy" in table.stdout and "J per N s" in table.stdout


def test_the_energy_figure_script_writes_its_png(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    spec = importlib.util.spec_from_file_location("energy_figure", ROOT / "examples" / "energy_figure.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    # A short run keeps the test quick; the figure in docs/ is the 180 s one.
    png = tmp_path / "e.png"
    mod.main(["--out", str(png), "--duration", "3"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
