"""Tests of vlm.simulate and vlm.Run: signals, summary, errors, physics of a short run."""

from __future__ import annotations

import importlib
import json
import math
import re
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

import vlm
from vlm import Scenario, SimulationError, simulate

G0 = 9.80665


def short(duration_s: float = 1.0, thrust_mn: float = 0.5) -> Scenario:
    """Four thrusters holding ``thrust_mn`` each from a dry start."""
    f = thrust_mn * 1e-3
    return Scenario.paper().with_overrides(
        {
            "name": "short",
            "duration_s": duration_s,
            "commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [f, f, f, f]}],
        }
    )


@pytest.fixture(scope="module")
def run() -> vlm.Run:
    return simulate(short(), log_rate_hz=200.0)


def test_times_and_signals_have_one_value_per_sample(run: vlm.Run) -> None:
    t = run.t
    assert t.dtype == np.float64
    # 200 Hz over 1 s: the samples at 0, 5, ..., 995 ms and the end (truth; tolerance: the
    # rounding of k * 5 ms, 1e-12 s).
    assert len(t) == len(run) == 201
    np.testing.assert_allclose(t, np.arange(201) * 5e-3, rtol=0, atol=1e-12)
    signals = run.signals
    for name, values in signals.items():
        assert values.shape == t.shape, name
        assert values.dtype == np.float64, name


def test_signal_names_carry_units(run: vlm.Run) -> None:
    names = set(run.signals)
    for c in range(4):
        for field in ("thrust_n", "thrust_command_n", "chamber_pressure_pa", "nozzle_mass_flow_kg_s"):
            assert f"thruster{c}.{field}" in names
        for field in ("voltage_v", "duty", "current_a", "plunger_position_m", "mass_flow_kg_s"):
            assert f"valve{c}.{field}" in names
    for name in (
        "tank.pressure_pa",
        "tank.propellant_kg",
        "attitude.euler_deg.roll",
        "attitude.euler_deg.pitch",
        "attitude.euler_deg.yaw",
        "attitude.quaternion.w",
        "attitude.rate_rad_s.z",
        "total_thrust_n",
        "total_impulse_n_s",
        "propellant_expelled_kg",
    ):
        assert name in names
    assert "time_s" not in names


def test_arrays_are_read_only_and_dicts_are_copies(run: vlm.Run) -> None:
    with pytest.raises(ValueError):
        run.t[0] = 1.0
    with pytest.raises(ValueError):
        run.signals["total_thrust_n"][0] = 1.0
    s = run.signals
    s.clear()
    assert run.signals
    d = run.summary
    d["total_impulse_n_s"] = -1.0
    assert run.summary["total_impulse_n_s"] > 0.0


def test_summary_has_the_run_summary_fields(run: vlm.Run) -> None:
    s = run.summary
    for field in (
        "name",
        "simulated_time_s",
        "total_impulse_n_s",
        "propellant_expelled_kg",
        "propellant_used_kg",
        "mean_specific_impulse_s",
        "valve_steps",
        "attitude_responses",
        "pwm_periods",
    ):
        assert field in s
    assert s["name"] == "short"
    assert s["simulated_time_s"] == 1.0
    assert s["pwm_periods"] == 200
    assert len(s["valve_steps"]) == 4
    json.dumps(s)  # plain Python data


def trapezoid(t: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> float:
    return float(np.sum(np.diff(t) * 0.5 * (y[1:] + y[:-1])))


def test_summary_agrees_with_the_signals(run: vlm.Run) -> None:
    sig, s = run.signals, run.summary
    # Truth (the same integrated states, read twice): the cumulative signals at the last
    # sample are the summary's totals, exactly; the tank's loss is the propellant used, to
    # rounding (a difference of two masses ~1e3 times larger: 1e-12 relative).
    assert sig["total_impulse_n_s"][-1] == s["total_impulse_n_s"]
    assert sig["propellant_expelled_kg"][-1] == s["propellant_expelled_kg"]
    initial = sig["tank.propellant_kg"][0]
    assert initial - sig["tank.propellant_kg"][-1] == pytest.approx(s["propellant_used_kg"], rel=1e-12, abs=0.0)
    # Eq. (7), Isp = integral F dt / (g0 integral m3 dt), here from the recorded thrust and
    # nozzle mass flow by the trapezoid rule on the 200 Hz samples, independently of the
    # integrated states the summary uses. Regression limits on the coarse sampling (the
    # valves switch within each 5 ms period): impulse measured 0.52 % off, limit 3 %; mass
    # 0.48 %, limit 3 %; the errors largely cancel in the ratio: Isp 0.038 %, limit 0.2 %.
    t = run.t
    impulse = trapezoid(t, sig["total_thrust_n"])
    expelled = trapezoid(t, sum((sig[f"thruster{c}.nozzle_mass_flow_kg_s"] for c in range(4)), np.zeros_like(t)))
    assert impulse == pytest.approx(s["total_impulse_n_s"], rel=0.03, abs=0.0)
    assert expelled == pytest.approx(s["propellant_expelled_kg"], rel=0.03, abs=0.0)
    assert s["mean_specific_impulse_s"] == pytest.approx(impulse / (expelled * G0), rel=2e-3, abs=0.0)
    # Requirement-like (the valve loops hold the command): 4 x 0.5 mN over the second half.
    # Regression limit: measured 0.40 % above, limit 2 %.
    late = run.t >= 0.5
    assert np.mean(sig["total_thrust_n"][late]) == pytest.approx(2.0e-3, rel=0.02, abs=0.0)
    np.testing.assert_array_equal(sig["thruster2.thrust_command_n"], 0.5e-3)


def test_thrust_mass_flow_and_isp_follow_the_ideal_rocket_at_the_recorded_pressure(run: vlm.Run) -> None:
    """Truth: ideal-rocket theory at each sample's recorded chamber pressure p1, computed
    here from the scenario's constants (gamma = 1.33, R = 461.5 J/(kg K), A_t = 2e-9 m^2,
    area ratio 4, C_d = 1, vacuum):

    - thrust F = C_F p1 A_t with Sutton & Biblarz's thrust coefficient (3-30), the exit
      Mach number the supersonic root of the area ratio (4) (found here by bisection);
    - mass flow m3 = C_d A_t phi1(p1) sqrt(gamma / R (2/(gamma+1))^((gamma+1)/(gamma-1)))
      (eqs. (3), (15)) with phi1 = alpha1 p1 + beta1 the Taylor coefficients of (11) at
      3 bar by hand from the printed constants, continued as an ideal gas below the knee
      (docs/model.md section 1);
    - the recorded specific impulse is F / (m3 g0).

    Tolerance: rounding, and the Mach number's root to 1e-15: 1e-12 relative (measured
    4e-16 on F, 2e-16 on m3)."""
    sig = run.signals
    sc = Scenario.paper()
    gamma, r_gas = sc.get("thruster.gamma"), sc.get("thruster.gas_constant_j_kg_k")
    a_t, eps = sc.get("thruster.throat_area_m2"), sc.get("thruster.area_ratio")
    assert (gamma, r_gas, a_t, eps) == (1.33, 461.5, 2e-9, 4.0)
    assert sc.get("thruster.discharge_coefficient") == 1.0 and sc.get("thruster.ambient_pressure_pa") == 0.0

    def area_ratio(mach: float) -> float:
        return float((2.0 / (gamma + 1.0) * (1.0 + (gamma - 1.0) / 2.0 * mach**2)) ** ((gamma + 1.0) / (2.0 * (gamma - 1.0))) / mach)

    lo, hi = 1.0, 20.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if area_ratio(mid) < eps else (lo, mid)
    mach = 0.5 * (lo + hi)
    pe_p1 = (1.0 + (gamma - 1.0) / 2.0 * mach**2) ** (-gamma / (gamma - 1.0))
    c_f = math.sqrt(
        2.0 * gamma**2 / (gamma - 1.0) * (2.0 / (gamma + 1.0)) ** ((gamma + 1.0) / (gamma - 1.0)) * (1.0 - pe_p1 ** ((gamma - 1.0) / gamma))
    ) + pe_p1 * eps
    # Eq. (11) and its Taylor coefficients at 3 bar, by hand.
    a, b, c = 10.27, 1810.94, 28.67
    p_s = 3e5
    t_s = b / (a - math.log10(p_s)) + c
    dt_dp = b / ((a - math.log10(p_s)) ** 2 * p_s * math.log(10.0))
    alpha1 = t_s**-0.5 - 0.5 * p_s * t_s**-1.5 * dt_dp
    beta1 = p_s / math.sqrt(t_s) - alpha1 * p_s
    knee = 10 ** (a - b / (372.15 - c))
    flow = math.sqrt(gamma / r_gas * (2.0 / (gamma + 1.0)) ** ((gamma + 1.0) / (gamma - 1.0)))
    below_knee = 0
    for ch in range(4):
        p1 = sig[f"thruster{ch}.chamber_pressure_pa"]
        on = p1 > 0.0
        assert np.count_nonzero(on) > 150, ch
        below_knee += int(np.count_nonzero(on & (p1 < knee)))
        thrust = sig[f"thruster{ch}.thrust_n"][on]
        m3 = sig[f"thruster{ch}.nozzle_mass_flow_kg_s"][on]
        p = p1[on]
        phi1 = np.where(p >= knee, alpha1 * p + beta1, (alpha1 * knee + beta1) * p / knee)
        np.testing.assert_allclose(thrust, c_f * p * a_t, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(m3, a_t * phi1 * flow, rtol=1e-12, atol=0.0)
        np.testing.assert_allclose(sig[f"thruster{ch}.specific_impulse_s"][on], thrust / (m3 * G0), rtol=1e-12, atol=0.0)
    # Both sides of the knee are sampled (the dry chamber rises through it).
    assert below_knee > 0


def test_log_rate() -> None:
    sc = short(duration_s=0.5)
    assert len(simulate(sc, log_rate_hz=20.0).t) == 11
    # None keeps the scenario's recorder (default 100 Hz).
    assert len(simulate(sc, log_rate_hz=None).t) == 51
    assert len(simulate(sc.with_overrides({"recorder.rate_hz": 10.0}), log_rate_hz=None).t) == 6
    # Left out: 100 Hz.
    assert len(simulate(sc).t) == 51
    # The PWM frequency (200 Hz) is the most the recorder meets: one sample per period.
    assert len(simulate(sc, log_rate_hz=200.0).t) == 101
    # A rate above it is an error naming the argument and the limit (as `vlm run --log-rate`)...
    with pytest.raises(ValueError, match=r"log_rate_hz = 400.*PWM frequency 200 Hz"):
        simulate(sc, log_rate_hz=400.0)
    for bad in (0.0, -1.0, 2e6, float("nan")):
        with pytest.raises(ValueError, match="log_rate_hz"):
            simulate(sc, log_rate_hz=bad)
    # ... but the default is not: a PWM slower than 100 Hz records every period.
    slow = sc.with_overrides({"valve.pwm_frequency_hz": 20.0})
    assert len(simulate(slow).t) == 11
    with pytest.raises(ValueError, match="log_rate_hz"):
        simulate(slow, log_rate_hz=100.0)


def test_run_keeps_its_scenario_and_events() -> None:
    sc = short(duration_s=0.2).with_overrides(
        {"commands": [{"kind": "thrust", "at_s": 0.0, "thrust_n": [0.0] * 4}, {"kind": "duty", "at_s": 0.1, "duty": [0.5] * 4}]}
    )
    r = simulate(sc, log_rate_hz=50.0)
    assert r.scenario.with_overrides({"recorder.rate_hz": 100.0}) == sc
    # Truth: the commands' times, exactly (a command takes effect at a period boundary that
    # the run loop lands on).
    assert [t for t, _ in r.events] == [0.0, 0.1]
    assert "duty" in r.events[1][1]
    assert "Run(" in repr(r)


def test_integration_failure_raises_simulation_error_naming_time_and_state() -> None:
    # A step bound below the integrator's 1e-14 s floor: the first step underflows. (The
    # model's limits keep even a coarse fixed-step RK4 bounded, so a real divergence is
    # hard to provoke.)
    sc = short(duration_s=0.5).with_overrides({"integrator.max_step_s": 1e-15})
    with pytest.raises(SimulationError, match=r"at t = [0-9.]+ s in channel\[\d\]\.valve\.position_m.*underflow") as e:
        simulate(sc)
    # The time and the component as attributes, the same as in the message.
    shown = re.search(r"at t = (\S+) s", str(e.value))
    assert shown and isinstance(e.value.time_s, float) and float(shown.group(1)) == e.value.time_s
    assert e.value.component is not None and e.value.component.endswith(".valve.position_m")
    assert f" in {e.value.component} " in str(e.value)
    with pytest.raises(vlm.VlmError):
        simulate(sc)


def test_invalid_scenario_is_rejected_before_running() -> None:
    with pytest.raises(vlm.ScenarioError):
        short().with_overrides({"integrator.rtol": 0.5})


def test_a_scenario_error_carries_its_field_value_and_range() -> None:
    # A value out of range: all three, as in the message.
    with pytest.raises(vlm.ScenarioError) as e:
        short().with_overrides({"valve.turns": -3.0})
    assert (e.value.field, e.value.value) == ("valve.turns", "-3")
    assert e.value.allowed is not None and f"{e.value.field} = {e.value.value}: must be {e.value.allowed}" in str(e.value)
    # An unknown path: the field, no value or range.
    with pytest.raises(vlm.ScenarioError) as e:
        short().with_overrides({"valve.turnz": 1.0})
    assert (e.value.field, e.value.value, e.value.allowed) == ("valve.turnz", None, None)
    # A document's unknown field: its path, from the core's JSON error.
    with pytest.raises(vlm.ScenarioError) as e:
        Scenario.from_json('{"tank": {"presure_pa": 1}}')
    assert e.value.field == "tank.presure_pa" and "presure_pa" in str(e.value)
    # A number JSON cannot hold.
    with pytest.raises(vlm.ScenarioError) as e:
        short().with_overrides({"valve.turns": float("nan")})
    assert (e.value.field, e.value.value, e.value.allowed) == ("valve.turns", "NaN", "a finite number")
    # The class attributes exist (None) for errors raised without them.
    assert vlm.ScenarioError("x").field is None and vlm.SimulationError("x").time_s is None


def test_to_pandas() -> None:
    pd: Any = importlib.import_module("pandas")  # installed by `make venv`: no skip
    r = simulate(short(duration_s=0.2), log_rate_hz=100.0)
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert df.index.name == "t_s"
    assert list(df.columns) == list(r.signals)
    np.testing.assert_array_equal(df["total_thrust_n"].to_numpy(), r.signals["total_thrust_n"])


def test_an_unstable_rk4_step_warns_and_runs() -> None:
    """Scenario.warnings() names a valid value that gives wrong results (an RK4 step beyond
    the chamber's stability limit, 57 us at 5 bar); simulate() issues it as a UserWarning
    and runs anyway."""
    assert Scenario.paper().warnings() == []
    sc = short(0.2).with_overrides({"integrator.method": "rk4", "integrator.rk4_step_s": 1e-3})
    (message,) = sc.warnings()
    assert message.startswith("integrator.rk4_step_s = 0.001: RK4 is unstable above 5.731e-5 s")
    with pytest.warns(UserWarning, match=r"integrator\.rk4_step_s = 0\.001"):
        r = simulate(sc)
    # Truth: the scenario's duration, exactly (the run ends on its last period boundary).
    assert r.summary["simulated_time_s"] == 0.2
    assert short(0.2).with_overrides({"integrator.method": "rk4"}).warnings() == []
