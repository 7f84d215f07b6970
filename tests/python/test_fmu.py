"""The FMU of `vlm fmu`, through an independent importer (FMPy): the model description
validates, a simulation under a duty schedule is `vlm.simulate`'s bit for bit, a closed loop
through FMPy's step API is the stepping API's, states roll back, and bad calls return an
error status with a message naming what is wrong, without crashing the importer.

The truth is vlm itself: the same scenario with the same commands as a schedule
(`vlm.simulate`) or given at run time (`vlm.Simulation`). The tolerance 1e-12 relative is
the issue's requirement; the FMU runs the same code on the same inputs, and the measured
difference is 0.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_cli import vlm

import fmpy
import vlm as vlm_py
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

DUTIES = [(0.0, 0.3), (1.0, 0.6), (2.0, 0.0)]
DURATION_S = 3.0
PERIOD_S = 0.005


def propulsion(tmp: Path, extra: dict[str, Any] | None = None) -> Path:
    """The paper's propulsion system (vlm's body left out), as a scenario file."""
    doc = json.loads(vlm("scenario", "paper", cwd=tmp).stdout)
    doc.update({"duration_s": DURATION_S, "body": "external", "commands": [], **(extra or {})})
    doc["initial"]["rate_rad_s"] = [0.0, 0.0, 0.0]
    path = tmp / "propulsion.json"
    path.write_text(json.dumps(doc))
    return path


def build(tmp: Path, *args: str, scenario: Path | None = None) -> Path:
    out = tmp / "thrusters.fmu"
    p = vlm("fmu", str(scenario or propulsion(tmp)), "-o", str(out), *args, cwd=tmp)
    assert p.returncode == 0, p.stderr
    return out


@pytest.fixture(scope="module")
def fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build(tmp_path_factory.mktemp("fmu"))


class Log:
    """The FMU's log messages, through FMPy's callback."""

    def __init__(self) -> None:
        self.messages: list[tuple[int, str]] = []

    def __call__(self, env: Any, status: int, category: bytes, message: bytes) -> None:
        self.messages.append((status, message.decode()))

    def last(self) -> str:
        return self.messages[-1][1] if self.messages else ""


def slave(path: Path, log: Log, guid: str | None = None, unzip: str | None = None) -> tuple[FMU3Slave, dict[str, int]]:
    md = fmpy.read_model_description(str(path))
    s = FMU3Slave(
        guid=md.guid if guid is None else guid,
        unzipDirectory=unzip or fmpy.extract(str(path)),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="vlm",
    )
    s.instantiate(logMessage=log)
    return s, {v.name: v.valueReference for v in md.modelVariables}


def test_the_model_description_validates_and_declares_si_units(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []
    md = fmpy.read_model_description(str(fmu))
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["thruster0.thrust_n"] == "N" and units["tank.pressure_pa"] == "Pa"
    assert units["thruster3.chip_temperature_k"] == "K" and units["step.mean_torque_n_m.z"] == "N.m"
    assert not any(n.startswith("attitude.") for n in units), "no attitude without vlm's body"


def test_simulate_fmu_under_a_duty_schedule_is_vlm_simulate_bit_for_bit(fmu: Path, tmp_path: Path) -> None:
    names = [f"thruster{c}.duty" for c in range(4)]
    rows: list[tuple[float, ...]] = []
    for k, (t, d) in enumerate(DUTIES):
        if k > 0:
            rows.append((t, *[DUTIES[k - 1][1]] * 4))  # a step change: both values at t
        rows.append((t, *[d] * 4))
    rows.append((DURATION_S, *[0.0] * 4))
    signals = np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])
    outputs = ["thruster0.thrust_n", "thruster2.thrust_n", "total_impulse_n_s", "propellant_expelled_kg", "tank.propellant_kg"]
    res = fmpy.simulate_fmu(str(fmu), stop_time=DURATION_S, step_size=PERIOD_S, output_interval=PERIOD_S, input=signals, output=outputs)
    doc = json.loads(propulsion(tmp_path).read_text())
    doc["commands"] = [{"kind": "duty", "at_s": t, "duty": [d] * 4} for t, d in DUTIES]
    run = vlm_py.simulate(vlm_py.Scenario.from_json(json.dumps(doc)), log_rate_hz=1.0 / PERIOD_S)
    assert len(res) == len(run.t) and np.allclose(res["time"], run.t, rtol=0, atol=1e-9)  # FMPy adds up its steps
    for name in outputs:
        want = run.signals[name]
        assert np.max(np.abs(res[name] - want)) <= 1e-12 * np.max(np.abs(want)), name


def test_a_loop_closed_through_fmpy_is_the_stepping_apis(fmu: Path) -> None:
    """A bang-bang loop of the caller on the duties: the same duties, thrusts and impulse
    through the FMU as through vlm.Simulation."""
    log = Log()
    s, vr = slave(fmu, log)
    s.enterInitializationMode()
    s.exitInitializationMode()
    sc = vlm_py.Scenario.from_json((Path(fmpy.extract(str(fmu))) / "resources" / "scenario.json").read_text())
    sim = vlm_py.Simulation(sc.with_overrides({"commands": []}), log_rate_hz=200.0)
    thrust_vr = [vr[f"thruster{c}.thrust_n"] for c in range(4)]
    duty_vr = [vr[f"thruster{c}.duty"] for c in range(4)]
    t, duty = 0.0, 0.0
    through_fmu, through_api = [], []
    for k in range(400):
        f_fmu = s.getFloat64([thrust_vr[0]])[0]
        duty = 1.0 if f_fmu < 4e-4 else 0.0
        s.setFloat64(duty_vr, [duty] * 4)
        s.doStep(t, PERIOD_S)
        sim.command("duty", duty=[duty] * 4)
        sim.step()
        t += PERIOD_S
        through_fmu.append(s.getFloat64([vr["total_impulse_n_s"]])[0])
        through_api.append(sum(sim.state[f"channel[{c}].impulse_n_s"] for c in range(4)))
    s.terminate()
    s.freeInstance()
    assert np.allclose(through_fmu, through_api, rtol=1e-12, atol=0.0)


def test_fmu_state_rolls_back_and_reset_starts_again(fmu: Path) -> None:
    log = Log()
    s, vr = slave(fmu, log)
    s.enterInitializationMode()
    s.exitInitializationMode()
    duty = [vr[f"thruster{c}.duty"] for c in range(4)]
    impulse = vr["total_impulse_n_s"]
    s.setFloat64(duty, [0.5] * 4)
    s.doStep(0.0, 0.1)
    state = s.getFMUState()
    s.doStep(0.1, 0.2)
    first = s.getFloat64([impulse])[0]
    s.setFMUState(state)
    assert s.getFloat64([vr["time"]])[0] == pytest.approx(0.1)
    s.doStep(0.1, 0.2)
    assert s.getFloat64([impulse])[0] == first
    s.freeFMUState(state)
    s.reset()
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.setFloat64(duty, [0.5] * 4)
    s.doStep(0.0, 0.1)
    s.doStep(0.1, 0.2)
    assert s.getFloat64([impulse])[0] == first
    s.terminate()
    s.freeInstance()


def test_a_step_off_the_pwm_grid_is_an_error_and_the_instance_goes_on(fmu: Path) -> None:
    log = Log()
    s, vr = slave(fmu, log)
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(Exception):
        s.doStep(0.0, 0.0123)
    assert "communicationStepSize = 0.0123 s: must be a whole number of PWM periods of 0.005 s" in log.last()
    s.doStep(0.0, 0.01)  # the next valid call works
    assert s.getFloat64([vr["time"]])[0] == pytest.approx(0.01)
    s.freeInstance()


def test_bad_values_and_calls_are_errors_naming_them(fmu: Path, tmp_path: Path) -> None:
    log = Log()
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave(fmu, log, guid="{00000000-0000-0000-0000-000000000000}")
    assert "instantiationToken '{00000000-0000-0000-0000-000000000000}' is not this FMU's" in log.last()
    empty = tmp_path / "no-resources"
    (empty / "binaries").mkdir(parents=True)
    with pytest.raises(Exception, match="Failed to instantiate"):
        unzip = Path(fmpy.extract(str(fmu)))
        for f in (unzip / "resources").iterdir():
            f.unlink()
        (unzip / "resources").rmdir()
        slave(fmu, log, unzip=str(unzip))
    assert "no such folder (the FMU's resources are missing)" in log.last()

    s, vr = slave(fmu, log)
    s.setFloat64([vr["tank.initial_pressure_pa"]], [-1.0])
    s.enterInitializationMode()
    with pytest.raises(Exception):
        s.exitInitializationMode()
    assert "tank.initial_pressure_pa" in log.last() and "-1" in log.last(), log.last()
    s.freeInstance()

    s, vr = slave(fmu, log)
    s.enterInitializationMode()
    s.exitInitializationMode()
    with pytest.raises(Exception):
        s.setFloat64([vr["thruster0.duty"]], [1.5])
    assert "thruster0.duty = 1.5: must be in [0, 1]" in log.last()
    with pytest.raises(Exception):
        s.fmi3SetFloat64(s.component, (fmpy.fmi3.fmi3ValueReference * 2)(vr["thruster0.duty"], vr["thruster1.duty"]), 2, (fmpy.fmi3.fmi3Float64 * 3)(0.1, 0.2, 0.3), 3)
    assert "nValues = 3 for nvr = 2" in log.last()
    with pytest.raises(Exception):
        s.setFloat64([vr["thruster0.thrust_n"]], [1.0])
    assert "thruster0.thrust_n: a output cannot be set" in log.last()
    s.freeInstance()


def test_a_numerical_failure_ends_the_instance_and_says_so(tmp_path: Path) -> None:
    stiff = propulsion(tmp_path)
    doc = json.loads(stiff.read_text())
    doc["valve"]["damping_n_s_m"] = 1e-9  # the absurdly stiff plunger of tests/system.rs
    stiff.write_text(json.dumps(doc))
    path = build(tmp_path, scenario=stiff)
    log = Log()
    s, vr = slave(path, log)
    s.enterInitializationMode()
    s.exitInitializationMode()
    s.setFloat64([vr[f"thruster{c}.duty"] for c in range(4)], [1.0] * 4)
    with pytest.raises(Exception):
        s.doStep(0.0, 0.05)
    assert "channel[0].valve.position_m" in log.last()
    with pytest.raises(Exception):
        s.doStep(0.0, 0.05)
    assert "the instance has failed" in log.last() and "only fmi3Reset or fmi3FreeInstance" in log.last()
    s.freeInstance()


def test_the_fmu_command_refuses_a_bad_scenario_naming_it(tmp_path: Path) -> None:
    (tmp_path / "bad.json").write_text(json.dumps({"valve": {"turns": -1}}))
    p = vlm("fmu", "bad.json", "-o", "x.fmu", cwd=tmp_path)
    assert p.returncode == 2 and "valve.turns" in p.stderr
    assert not (tmp_path / "x.fmu").exists()
