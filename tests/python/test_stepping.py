"""The stepping API (issue 23 item 1): `vlm.Simulation` advanced by its caller gives exactly
`vlm.simulate`'s run (the truth: the same scenario run in one call), and refuses what it
cannot do with a message that says why."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import vlm

WALL = ("wall_time_s", "real_time_factor")


def same_summary(a: dict[str, object], b: dict[str, object]) -> None:
    keys = set(a) - set(WALL)
    assert keys == set(b) - set(WALL)
    for k in keys:
        x, y = a[k], b[k]
        if isinstance(x, float) and math.isnan(x):
            assert isinstance(y, float) and math.isnan(y), k
        else:
            assert x == y, k


def two_thrusters() -> vlm.Scenario:
    doc = json.loads(vlm.Scenario.builtin("two_thruster_yaw_couple").to_json())
    doc["duration_s"] = 1.5
    return vlm.Scenario.from_json(json.dumps(doc))


@pytest.mark.parametrize(
    "scenario",
    [vlm.Scenario.paper().with_overrides({"duration_s": 1.5}), two_thrusters()],
    ids=["paper", "two_thruster_yaw_couple"],
)
def test_stepping_period_by_period_is_simulate_bit_for_bit(scenario: vlm.Scenario) -> None:
    ref = vlm.simulate(scenario)
    sim = vlm.Simulation(scenario)
    steps = 0
    while not sim.finished:
        sim.step()
        steps += 1
    assert steps == round(scenario.duration_s / sim.period_s)
    run = sim.to_run()
    same_summary(run.summary, ref.summary)
    same_summary(sim.summary(), ref.summary)
    np.testing.assert_array_equal(run.t, ref.t)
    assert list(run.signals) == list(ref.signals)
    for name, values in ref.signals.items():
        np.testing.assert_array_equal(run.signals[name], values, err_msg=name)
    assert run.events == ref.events
    # The last sample is the last row of the signals.
    last = sim.sample
    assert last is not None and last["time_s"] == ref.t[-1]
    for name, values in ref.signals.items():
        assert last[name] == values[-1], name


def test_advance_to_in_pieces_is_the_same_run() -> None:
    sc = vlm.Scenario.paper().with_overrides({"duration_s": 1.0})
    ref = vlm.simulate(sc)
    sim = vlm.Simulation(sc)
    assert sim.sample is None and sim.time_s == 0.0
    for t in (0.25, 0.25, 0.5, 0.995, 1.0):
        sim.advance_to(t)
        assert sim.time_s == t
    assert sim.finished
    same_summary(sim.summary(), ref.summary)
    np.testing.assert_array_equal(sim.to_run().signals["thruster0.thrust_n"], ref.signals["thruster0.thrust_n"])


def test_the_state_is_the_integration_state_with_named_components() -> None:
    sim = vlm.Simulation(vlm.Scenario.paper().with_overrides({"duration_s": 0.5}))
    before = sim.state
    # 8 + 7 n components for n = 4 (docs/model.md §9).
    assert len(before) == 36
    assert before["tank.liquid_mass_kg"] == pytest.approx(0.03)
    sim.advance_to(0.5)
    after = sim.state
    # Truth: conservation of mass, the tank's loss is in the chambers or through the nozzles,
    # to round-off: the tank's 30 g is stored to its ulp (3.5e-18 kg), rounded once a period
    # at most, so the limit is one ulp per period (100 periods: 3.5e-16 kg; measured 6.6e-18
    # kg against 1.03e-6 kg drawn).
    def held(s: dict[str, float]) -> float:
        return sum(s[f"channel[{c}].chamber.liquid_mass_kg"] + s[f"channel[{c}].chamber.vapour_mass_kg"] for c in range(4))

    drawn = before["tank.liquid_mass_kg"] - after["tank.liquid_mass_kg"]
    expelled = sum(after[f"channel[{c}].expelled_mass_kg"] for c in range(4))
    assert drawn > 0.0
    periods = round(0.5 / sim.period_s)
    ulp = math.ulp(before["tank.liquid_mass_kg"])
    assert abs(drawn - (held(after) - held(before)) - expelled) <= periods * ulp
    assert sim.summary()["propellant_expelled_kg"] == pytest.approx(expelled, rel=1e-15)


def test_requests_the_run_cannot_carry_out_are_errors_that_say_why() -> None:
    sim = vlm.Simulation(vlm.Scenario.paper().with_overrides({"duration_s": 0.1}))
    with pytest.raises(ValueError, match=r"not on the PWM grid of 0.005 s: the nearest grid times are 0.01 s and 0.015 s"):
        sim.advance_to(0.0125)
    assert sim.time_s == 0.0, "a refused request does not step"
    with pytest.raises(ValueError, match="after the end of the run"):
        sim.advance_to(0.2)
    sim.advance_to(0.05)
    with pytest.raises(ValueError, match="before the run's time"):
        sim.advance_to(0.02)
    sim.advance_to(0.1)
    with pytest.raises(ValueError, match="has finished"):
        sim.step()
    with pytest.raises(ValueError, match="log_rate_hz"):
        vlm.Simulation(vlm.Scenario.paper(), log_rate_hz=400.0)


SCHEDULE = [
    {"kind": "thrust", "at_s": 0.0, "thrust_n": [5e-4] * 4},
    {"kind": "attitude", "at_s": 0.2, "roll_deg": 5.0, "pitch_deg": 0.0, "yaw_deg": -2.0},
    {"kind": "torque", "at_s": 0.4, "torque_n_m": [1e-6, -2e-6, 0.0]},
    {"kind": "heater", "at_s": 0.5, "thruster": 3, "drive": {"mode": "constant_power", "power_w": 0.3}},
    {"kind": "duty", "at_s": 0.6, "duty": [0.2, 0.0, 0.7, 0.0]},
    {"kind": "on_time", "at_s": 0.8, "on_time_s": [0.0023, 0.0, 0.002, 0.005]},
    {"kind": "fault", "at_s": 0.9, "thruster": 1, "fault": {"type": "heater_failed"}},
]


def test_commands_at_run_time_are_the_schedule_bit_for_bit() -> None:
    base = vlm.Scenario.paper().with_overrides({"duration_s": 1.0})
    ref = vlm.simulate(base.with_overrides({"commands": SCHEDULE}))
    sim = vlm.Simulation(base.with_overrides({"commands": []}))
    for cmd in SCHEDULE:
        sim.advance_to(float(cmd["at_s"]))  # type: ignore[arg-type]
        fields = {k: v for k, v in cmd.items() if k != "at_s"}
        if cmd["kind"] == "thrust":
            sim.command("thrust", thrust_n=fields["thrust_n"])  # the keyword form
        else:
            sim.command(fields)
    sim.advance_to(1.0)
    run = sim.to_run()
    same_summary(run.summary, ref.summary)
    assert run.events == ref.events
    for name, values in ref.signals.items():
        np.testing.assert_array_equal(run.signals[name], values, err_msg=name)
    assert json.loads(run.scenario.to_json())["commands"] == json.loads(ref.scenario.to_json())["commands"]


def test_a_bad_command_names_its_field() -> None:
    sim = vlm.Simulation(vlm.Scenario.paper().with_overrides({"duration_s": 0.05, "commands": []}))
    with pytest.raises(vlm.ScenarioError, match="command.duty") as e:
        sim.command("duty", duty=[0.5] * 3)
    assert e.value.field == "command.duty"
    with pytest.raises(vlm.ScenarioError, match=r"command.thrust_n\[0\]"):
        sim.command({"kind": "thrust", "thrust_n": [2.0, 0.0, 0.0, 0.0]})
    with pytest.raises(vlm.ScenarioError, match=r"command.on_time_s\[1\].*one PWM period"):
        sim.command("on_time", on_time_s=[0.0, 0.006, 0.0, 0.0])
    with pytest.raises(vlm.ScenarioError, match="command.at_s"):
        sim.command({"kind": "duty", "at_s": 0.0, "duty": [0.5] * 4})
    with pytest.raises(vlm.ScenarioError, match="command") as e:
        sim.command("warp", speed=9.0)
    with pytest.raises(vlm.ScenarioError, match="command"):
        sim.command("duty", dutty=[0.5] * 4)
    sim.advance_to(0.05)
    with pytest.raises(ValueError, match="has finished"):
        sim.command("duty", duty=[0.5] * 4)


def load_example(name: str) -> Any:
    path = Path(__file__).resolve().parents[2] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_python_pd_at_the_torque_level_reproduces_the_built_in_controller() -> None:
    # Issue 23 item 5. Truth: vlm's own PD law (37) and allocation on the same slew; the
    # example's numpy PD computes the same torque (the same operations), and vlm allocates it.
    ex = load_example("python_controller")
    sc = vlm.Scenario.paper().with_overrides({"duration_s": 5.0})
    builtin, ours = ex.fly(sc, "builtin"), ex.fly(sc, "torque")
    np.testing.assert_array_equal(ours.t, builtin.t)
    # Everything the propulsion and the body do. Measured: equal bit for bit (the example sums
    # |q|^2 in the order vlm's build does). Limit: the integrator's rtol, 1e-6 of each
    # signal's range, since a torque one ulp off (another summation order: measured 4e-8 of
    # the torque's range after 5 s) moves the adaptive steps, whose results agree to the
    # tolerance they are computed to. The target and error signals differ by design: at the
    # torque level vlm has no target.
    rtol = float(sc.get("integrator.rtol"))
    for name, values in builtin.signals.items():
        if "target" in name or "error_deg" in name or "unmet" in name:
            continue
        scale = max(float(np.max(np.abs(values))), 1e-300)
        assert float(np.max(np.abs(ours.signals[name] - values))) <= rtol * scale, name
    assert abs(ours.summary["total_impulse_n_s"] / builtin.summary["total_impulse_n_s"] - 1) <= rtol
