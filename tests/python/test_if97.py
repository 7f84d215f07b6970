"""The saturation-curve option ``thruster.saturation`` ("antoine", the default, or "if97":
IAPWS-IF97 region 4 through the ``seuif97`` crate) from Python and from the ``vlm`` command.

The CLI tests use ``$VLM_BIN`` or ``target/debug/vlm`` (as test_cli.py does) and are skipped
without it.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

import vlm
from vlm import Scenario, ScenarioError

ROOT = Path(__file__).resolve().parents[2]


def test_paper_scenario_uses_the_antoine_curve_by_default() -> None:
    assert Scenario.paper().get("thruster.saturation") == "antoine"


def test_if97_override_runs_and_moves_the_specific_impulse() -> None:
    base = Scenario.paper().with_overrides({"duration_s": 5.0})
    if97 = base.with_overrides({"thruster.saturation": "if97"})
    assert if97.get("thruster.saturation") == "if97"
    assert if97 != base
    a = vlm.simulate(base, log_rate_hz=None).summary
    b = vlm.simulate(if97, log_rate_hz=None).summary
    assert b["mass_balance_relative_error"] < 1e-9
    # The loops hold the thrust; the IF97 line is 0.14-0.45 K above Antoine's at 1-5 bar.
    assert b["total_impulse_n_s"] == pytest.approx(a["total_impulse_n_s"], rel=5e-3)
    assert b["mean_specific_impulse_s"] == pytest.approx(a["mean_specific_impulse_s"], rel=5e-3)
    assert b["mean_specific_impulse_s"] != a["mean_specific_impulse_s"]


def test_unknown_curve_names_the_field() -> None:
    with pytest.raises(ScenarioError, match=r"thruster\.saturation"):
        Scenario.paper().with_overrides({"thruster.saturation": "iapws95"})


def test_coefficient_alias_starts_from_the_if97_taylor_values() -> None:
    # Setting one coefficient makes the linearisation explicit with the Taylor values of the
    # selected curve: with if97 those of the IF97 terms at 3 bar (beta2 61.862 Pa/K, not
    # the Antoine 62.155).
    sc = Scenario.paper().with_overrides({"thruster.saturation": "if97", "thruster.beta1": 600.0})
    assert sc.get("thruster.linearization.explicit.beta1") == 600.0
    assert sc.get("thruster.linearization.explicit.beta2") == pytest.approx(61.8623, abs=1e-3)
    antoine = Scenario.paper().with_overrides({"thruster.beta1": 600.0})
    assert antoine.get("thruster.linearization.explicit.beta2") == pytest.approx(62.1548, abs=1e-3)


def vlm_bin() -> Path:
    env = os.environ.get("VLM_BIN")
    path = Path(env) if env else ROOT / "target" / "debug" / "vlm"
    if not path.is_file():
        pytest.fail(f"the vlm binary is not built ({path}): cargo build -p vlm-cli", pytrace=False)
    return path


def test_cli_runs_a_scenario_file_with_the_if97_curve(tmp_path: Path) -> None:
    shipped = ROOT / "scenarios" / "paper_if97.json"
    check = subprocess.run(
        [str(vlm_bin()), "check", str(shipped)], capture_output=True, text=True, check=False
    )
    assert check.returncode == 0, check.stderr
    doc = json.loads(shipped.read_text())
    assert doc["thruster"]["saturation"] == "if97"
    doc["duration_s"] = 2.0
    (tmp_path / "short.json").write_text(json.dumps(doc))
    run = subprocess.run(
        [str(vlm_bin()), "run", "short.json", "--json", "--no-log", "-q"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["name"] == "paper_if97"
    assert summary["simulated_time_s"] == pytest.approx(2.0)
    assert summary["total_impulse_n_s"] > 0.0
