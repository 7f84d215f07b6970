"""Tests of vlm.Scenario: construction, JSON round trips, dotted-path overrides, errors."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import vlm
from vlm import Scenario, ScenarioError
from vlm.saturation import linearize


def test_paper_scenario_matches_the_paper() -> None:
    sc = Scenario.paper()
    assert sc.name == "paper"
    assert sc.duration_s == 600.0
    # Table III values.
    assert sc.get("valve.turns") == 1000.0
    assert sc.get("valve.coil_resistance_ohm") == 31.0
    assert sc.get("tank.initial_propellant_kg") == 30e-3
    assert sc.get("thruster.throat_area_m2") == 2e-9


def test_the_shipped_scenario_files_are_built_in() -> None:
    root = Path(__file__).resolve().parents[2] / "scenarios"
    names = Scenario.builtin_names()
    assert names == sorted(p.stem for p in root.glob("*.json"))
    for name in names:
        assert Scenario.builtin(name) == Scenario.from_file(root / f"{name}.json"), name
    assert Scenario.builtin("paper") == Scenario.paper()
    with pytest.raises(ValueError, match=r"name = 'nope': not a built-in scenario; the built-in scenarios are .*paper_energy"):
        Scenario.builtin("nope")


def test_json_round_trip() -> None:
    sc = Scenario.paper()
    text = sc.to_json()
    back = Scenario.from_json(text)
    assert back == sc
    assert back.to_json() == text
    assert json.loads(text)["valve"]["turns"] == 1000.0


def test_from_json_fills_in_the_paper_values() -> None:
    sc = Scenario.from_json('{"name": "short", "duration_s": 2.5}')
    assert sc.name == "short"
    assert sc.duration_s == 2.5
    assert sc.with_overrides({"name": "paper", "duration_s": 600.0}) == Scenario.paper()


def test_from_file(tmp_path: Path) -> None:
    path = tmp_path / "s.json"
    path.write_text('{"duration_s": 1.0}')
    assert Scenario.from_file(path).duration_s == 1.0
    assert Scenario.from_file(str(path)).duration_s == 1.0


def test_from_file_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        Scenario.from_file(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"duration_s": -1.0}')
    with pytest.raises(ScenarioError, match=r"bad\.json.*duration_s = -1"):
        Scenario.from_file(bad)


def test_scenarios_are_immutable_and_picklable() -> None:
    sc = Scenario.paper()
    changed = sc.with_overrides({"duration_s": 3.0})
    assert sc.duration_s == 600.0
    assert changed.duration_s == 3.0
    assert changed != sc
    assert pickle.loads(pickle.dumps(changed)) == changed
    with pytest.raises(AttributeError):
        sc.duration_s = 1.0  # type: ignore[misc]


def test_overrides_replace_values_at_dotted_paths() -> None:
    sc = Scenario.paper().with_overrides(
        {
            "valve.turns": 1100,
            "thruster.vaporization.rate_1_s": 80.0,
            "commands[1].thrust_n[2]": 0.3e-3,
            "commands.2.at_s": 41.0,
            "recorder.pwm_edges": True,
        }
    )
    assert sc.get("valve.turns") == 1100.0
    assert sc.get("thruster.vaporization.rate_1_s") == 80.0
    assert sc.get("commands[1].thrust_n") == [1e-3, 1e-3, 0.3e-3, 1e-3]
    assert sc.get("commands[2].at_s") == 41.0
    assert sc.get("recorder.pwm_edges") is True


def test_overrides_take_numpy_scalars_and_whole_objects() -> None:
    sc = Scenario.paper().with_overrides(
        {
            "valve.turns": np.float64(900.0),
            "attitude_control.period_divider": np.int64(2),
            "heater_drive": {"mode": "constant_power", "power_w": 0.03},
            "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": np.array([1e-3, 0.0, 0.0, 0.0])}],
        }
    )
    assert sc.get("valve.turns") == 900.0
    assert sc.get("attitude_control.period_divider") == 2
    assert sc.get("heater_drive") == {"mode": "constant_power", "power_w": 0.03}
    assert sc.get("commands") == [{"kind": "thrust", "at_s": 0.0, "thrust_n": [1e-3, 0.0, 0.0, 0.0]}]


def test_linearisation_aliases_switch_to_explicit_coefficients() -> None:
    paper = Scenario.paper()
    taylor = linearize(3e5)
    # The default linearisation is Taylor at 3 bar; the aliases read its values (truth:
    # vlm.saturation.linearize, itself checked against eq. (11) by hand in
    # test_saturation.py; tolerance: one rounding through the JSON document, 1e-15).
    assert paper.get("thruster.linearization") == {"taylor": {"p_s_pa": 3e5}}
    for name in ("alpha1", "beta1", "alpha2", "beta2"):
        assert paper.get(f"thruster.{name}") == pytest.approx(taylor[name], rel=1e-15, abs=0.0)
    sc = paper.with_overrides({"thruster.beta1": 700.0})
    lin = sc.get("thruster.linearization")
    assert set(lin) == {"explicit"}
    assert lin["explicit"]["beta1"] == 700.0
    assert lin["explicit"]["alpha1"] == pytest.approx(taylor["alpha1"], rel=1e-15, abs=0.0)
    assert lin["explicit"]["beta2"] == pytest.approx(taylor["beta2"], rel=1e-15, abs=0.0)
    # The long form is the same override.
    assert paper.with_overrides({"thruster.linearization.explicit.beta1": 700.0}) == sc


def test_linearisation_alias_starts_from_an_overridden_taylor_point() -> None:
    sc = Scenario.paper().with_overrides({"thruster.linearization.taylor.p_s_pa": 2e5, "thruster.alpha2": 0.002})
    lin = sc.get("thruster.linearization")["explicit"]
    at_2bar = linearize(2e5)
    assert lin["alpha2"] == 0.002
    assert lin["alpha1"] == pytest.approx(at_2bar["alpha1"], rel=1e-15, abs=0.0)
    assert lin["beta1"] == pytest.approx(at_2bar["beta1"], rel=1e-15, abs=0.0)


def test_a_linearisation_alias_does_not_hide_a_bad_taylor_point() -> None:
    """Found by test_fuzz.py: switching to explicit coefficients used to take the Taylor
    coefficients of an out-of-range p_s (1e300 Pa gave beta1 = 4e295) and drop p_s with the
    Taylor form, so the bad value was never reported."""
    with pytest.raises(ScenarioError, match=r"thruster\.linearization\.taylor\.p_s_pa = 1000.*must be in"):
        Scenario.paper().with_overrides({"thruster.linearization.taylor.p_s_pa": 1e300, "thruster.alpha1": 0.05})


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"thruster.beta1x": 1.0}, r"unknown path 'thruster\.beta1x'.*no field 'beta1x'"),
        ({"valve.turns.x": 1.0}, r"unknown path 'valve\.turns\.x'"),
        ({"commands[99].at_s": 1.0}, r"unknown path 'commands\[99\]\.at_s'.*out of range"),
        ({"thruster.linearization.explicit.gamma": 1.0}, r"explicit linearisation has the fields"),
        ({"": 1.0}, r"invalid path"),
        ({"valve.turns": -5.0}, r"valve\.turns = -5: must be"),
        ({"thruster.vaporization.rate_1_s": 0.0}, r"thruster\.vaporization\.rate_1_s = 0"),
        ({"valve.turns": "many"}, r"valve\.turns: invalid type: string \"many\""),
        ({"valve.turns": math.nan}, r"valve\.turns = NaN: must be a finite number"),
        ({"thruster.beta1": math.inf}, r"thruster\.beta1 = inf"),
        ({"commands[0].kind": "warp"}, r"commands\[0\].*unknown variant `warp`"),
        ({"commands[1].at_s": 0.0}, r"commands\[1\]\.at_s = 0: must be > 0"),
    ],
)
def test_bad_overrides_raise_scenario_error(overrides: dict[str, Any], message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        Scenario.paper().with_overrides(overrides)


def test_override_type_errors() -> None:
    with pytest.raises(TypeError, match="mapping"):
        Scenario.paper().with_overrides([("valve.turns", 1.0)])  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="keys must be str"):
        Scenario.paper().with_overrides({1: 2.0})  # type: ignore[dict-item]
    with pytest.raises(TypeError, match="cannot use a value of type"):
        Scenario.paper().with_overrides({"valve.turns": object()})


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"duration_s": 1.0,', r"invalid scenario JSON at line 1, column \d+"),
        ('{"valve": {"turnz": 3}}', r"field valve\.turnz.*unknown field `turnz`"),
        ('{"tank": {"volume_m3": "big"}}', r"field tank\.volume_m3.*invalid type"),
        ('{"duration_s": NaN}', r"numbers must be finite"),
        ('{"valve": {"coil_resistance_ohm": 0.0}}', r"valve\.coil_resistance_ohm = 0: must be finite and > 0"),
    ],
)
def test_bad_documents_raise_scenario_error(text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        Scenario.from_json(text)


def test_errors_derive_from_vlm_error() -> None:
    with pytest.raises(vlm.VlmError, match="JSON object"):
        Scenario.from_json("[]")
    with pytest.raises(vlm.VlmError):
        Scenario.from_json('"paper"')
