"""Tests of vlm.linearize (issue 14 item 1): the period map, its fixed point and its
Jacobian against the paper's own linear models, against the nonlinear simulation, and the
finite differences against themselves at half the step.

The runs are short (1 s of one thruster at 200 samples/s; the simulator runs them in tens
of milliseconds) and the period maps take microseconds to milliseconds each: the module
takes about a second.
"""

from __future__ import annotations

import importlib
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import vlm
from vlm import LinearModel, PeriodMap, Scenario, linearize

# Above the knee of the saturated-vapour terms (p1 = 1.86 bar > 0.995 bar), where the
# paper's linear nozzle (15) and pressure (20) models hold as printed.
D0 = 0.5
T_STEP_S = 0.5


@pytest.fixture(scope="module")
def paper() -> Scenario:
    return Scenario.paper()


@pytest.fixture(scope="module")
def model(paper: Scenario) -> LinearModel:
    return linearize(paper, duty=D0)


def _duty_run(paper: Scenario, steps: list[tuple[float, float]], duration_s: float = 1.0) -> vlm.Run:
    cmds: list[dict[str, Any]] = [{"kind": "duty", "at_s": 0.0, "duty": [D0, 0.0, 0.0, 0.0]}]
    cmds += [{"kind": "duty", "at_s": at, "duty": [d, 0.0, 0.0, 0.0]} for at, d in steps]
    sc = paper.with_overrides({"duration_s": duration_s, "commands": cmds})
    return vlm.simulate(sc, log_rate_hz=200.0)


def test_names_shapes_and_operating_point(model: LinearModel) -> None:
    assert model.A.shape == (5, 5) and model.B.shape == (5, 3)
    assert model.C.shape == (7, 5) and model.D.shape == (7, 3)
    assert model.state_names[4] == "chamber.chip_temperature_k"
    assert model.input_names == ("duty", "heater_power_w", "tank_pressure_pa")
    assert model.output_names[0] == "thrust_n" and "mean_nozzle_mass_flow_kg_s" in model.output_names
    assert model.dt == 0.005
    assert model.u0[0] == D0 and model.u0[2] == 5e5
    # The fixed point: one more period returns it (Newton's residual, and independently).
    pm = PeriodMap(Scenario.paper(), rtol=1e-10, atol_scale=1e-3)
    nxt = pm.advance(model.x0, D0, float(model.u0[1]), 5e5)["state"]
    scale = np.maximum(np.abs(model.x0), [3e-7, 4e-3, 4e-8, 6e-11, 4.0])
    # Newton stops below 1e-11 relative; the period map's own reproducibility is exact.
    assert np.max(np.abs(nxt - model.x0) / scale) < 1e-10
    assert model.fixed_point_residual < 1e-10
    # The set-point heater holds the chip at 400 K with its holding power (T - T_amb)/(K tau).
    assert model.x0[4] == pytest.approx(400.0, rel=1e-12, abs=0)
    assert model.u0[1] == pytest.approx((400.0 - 293.15) / (28.5 * 119.5), rel=1e-9, abs=0)


def test_finite_differences_converge(model: LinearModel) -> None:
    # Halving every step: the largest change (each column in units of its variable's scale,
    # relative to its row's largest) is the coil current's dependence on the duty, through
    # its decay exp(-(1 - d) T R / L) in the off-time: central differences truncate it by
    # h^2 a^2 / 6 with a = T R / L = 17 (L / R = 0.3 ms) and h = 5e-4, 1.2e-5, of which
    # halving removes 3/4: 8.7e-6 predicted, 8.3e-6 measured. Limit 1.5e-5.
    assert model.step_halving_change < 1.5e-5
    again = linearize(Scenario.paper(), duty=D0, relative_step=4e-3)
    big = np.abs(np.hstack([model.A, model.B])).max(axis=1, keepdims=True)
    # A step four times larger: the O(h^2) truncation 16x; below 1e-4 of each row's
    # largest entry (measured 8e-8; the current's row is dominated by its own entry).
    assert np.max(np.abs(np.hstack([again.A - model.A, again.B - model.B])) / big) < 1e-4


def test_chip_temperature_is_the_papers_eq_23(model: LinearModel) -> None:
    # Eq. (23), T(s)/P(s) = K / (s + 1/tau), on a zero-order hold of period T: the pole
    # exp(-T/tau) and the input gain K tau (1 - exp(-T/tau)); DC gain K tau.
    k, tau, t = 28.5, 119.5, 0.005
    i_t, i_p = 4, 1
    assert model.A[i_t, i_t] == pytest.approx(np.exp(-t / tau), rel=1e-9, abs=0)
    assert model.B[i_t, i_p] == pytest.approx(k * tau * (1 - np.exp(-t / tau)), rel=1e-6, abs=0)
    g = model.select(["heater_power_w"], ["chip_temperature_k"]).dc_gain()
    assert g[0, 0] == pytest.approx(k * tau, rel=1e-6, abs=0)
    # Under eq. (23) the chip does not see the flow, nor the chamber the chip's power.
    assert np.all(model.A[i_t, :4] == 0.0) and model.B[i_t, 0] == 0.0


def test_nozzle_and_pressure_gains_are_the_papers_linearisations(model: LinearModel) -> None:
    # Eq. (15): m3 = (alpha1 p1 + beta1) A_t Gamma, linear in p1, so the DC gains of the
    # period means from any input keep m3/p1 = alpha1 A_t Gamma; eq. (20) with the chamber
    # full of vapour: dp1/dm_v = R_s / (V_tot alpha2). alpha1, alpha2: the Taylor
    # coefficients at p_s = 3 bar (vlm.saturation.linearize, eqs. (12)-(14), (20)-(22)).
    lin = vlm.saturation.linearize(3e5)
    k, r_s, a_t, v_tot = 1.33, 461.5, 2e-9, 4e-9
    gamma = np.sqrt(k / r_s * (2 / (k + 1)) ** ((k + 1) / (k - 1)))
    g = model.dc_gain()
    m3 = g[model.index("output", "mean_nozzle_mass_flow_kg_s"), 0]
    p1 = g[model.index("output", "mean_chamber_pressure_pa"), 0]
    assert m3 / p1 == pytest.approx(lin["alpha1"] * a_t * gamma, rel=1e-6, abs=0)
    assert model.x0[2] == 0.0  # no liquid left at the period start: V = V_tot
    dp_dmv = model.C[model.index("output", "chamber_pressure_pa"), 3]
    assert dp_dmv == pytest.approx(r_s / (v_tot * lin["alpha2"]), rel=1e-6, abs=0)


def _agreement(model: LinearModel, paper: Scenario, dd: float) -> tuple[float, float, float]:
    """The linear model's step of `dd` in duty against the simulator's (+dd and -dd, each
    minus the run without the step): the largest error of the +dd and -dd responses and of
    their antisymmetric part, relative to the largest +dd response."""
    base = _duty_run(paper, [])
    up = _duty_run(paper, [(T_STEP_S, D0 + dd)])
    dn = _duty_run(paper, [(T_STEP_S, D0 - dd)])
    k0 = int(round(T_STEP_S / 0.005))
    name = "thruster0.thrust_n"
    a = up.signals[name][k0:] - base.signals[name][k0:]
    b = dn.signals[name][k0:] - base.signals[name][k0:]
    lin = model.step("duty", dd, len(a))[:, model.index("output", "thrust_n")]
    scale = float(np.abs(a).max())
    return (
        float(np.abs(a - lin).max()) / scale,
        float(np.abs(-b - lin).max()) / scale,
        float(np.abs(0.5 * (a - b) - lin).max()) / scale,
    )


def test_duty_step_against_the_simulator(model: LinearModel, paper: Scenario) -> None:
    # A small step (0.005 around 0.5): the antisymmetric part of the +- responses is the
    # linear response up to third order. Measured 1.1e-4 of the response (the simulator's
    # rtol 1e-6 on a difference of 2.6 % of the thrust: ~4e-5), each response alone
    # 0.13 % (the second-order term); limits ~5x and ~4x the measured.
    up, dn, odd = _agreement(model, paper, 0.005)
    assert odd < 5e-4
    assert max(up, dn) < 5e-3
    # The brief's 0.02 step: measured 0.60 % (up) and 0.40 % (down) of the response, the
    # second-order term (0.50 %) of a thrust that is convex in the duty, and 0.11 % for the
    # antisymmetric part (third order: 4x the 0.01 step's 0.030 %); limits 1.25x.
    up, dn, odd = _agreement(model, paper, 0.02)
    assert up < 0.0075 and dn < 0.005 and odd < 0.0014


def test_mean_thrust_against_the_simulators_impulse(model: LinearModel, paper: Scenario) -> None:
    # The period-mean thrust is the impulse over each period divided by T: the simulator's
    # total impulse differenced, after a +0.005 step (steady state before it).
    dd = 0.005
    base = _duty_run(paper, [])
    up = _duty_run(paper, [(T_STEP_S, D0 + dd)])
    k0 = int(round(T_STEP_S / 0.005))
    f = np.diff(up.signals["total_impulse_n_s"] - base.signals["total_impulse_n_s"])[k0:] / 0.005
    lin = model.step("duty", dd, len(f))[:, model.index("output", "mean_thrust_n")]
    # Before the step the run is at the periodic steady state of its tank pressure, which
    # has fallen by 14 Pa since t = 0 (-6e-5 of the thrust): the operating point moved by
    # the model's own DC gain from the tank pressure agrees to 2.3e-6 (the run's rtol 1e-6);
    # limit 1e-5.
    j = model.index("output", "mean_thrust_n")
    mean0 = np.diff(base.signals["total_impulse_n_s"])[k0 - 1] / 0.005
    dp_t = base.signals["tank.pressure_pa"][k0 - 1] - model.u0[2]
    expected = model.y0[j] + model.dc_gain()[j, 2] * dp_t
    assert mean0 == pytest.approx(expected, rel=1e-5, abs=0)
    assert abs(mean0 / model.y0[j] - 1) > 1e-5  # (the tank's share is visible)
    # Second order in dd as above (measured 0.15 %): limit ~3x.
    assert np.max(np.abs(f - lin)) < 0.005 * np.max(np.abs(f))


def test_attitude_plant_is_the_double_integrator(paper: Scenario) -> None:
    att = linearize(paper, plant="attitude")
    assert att.dt is None
    j = np.diag([1e-3, 1e-3, 2.083e-4])
    arms = np.array([[0.0, 0.0, -0.07, 0.07], [-0.07, 0.07, 0.0, 0.0], [0.02, 0.02, -0.02, -0.02]])
    np.testing.assert_allclose(att.B[3:], np.linalg.solve(j, arms), rtol=1e-12, atol=1e-12)
    # Thruster 0 to the pitch angle: -0.07 / (J_y s^2), at any frequency.
    sys = att.to_control()
    for w in (0.1, 1.0, 10.0):
        g = sys(1j * w)[att.index("output", "attitude.angle_rad.y"), 0]
        assert g == pytest.approx(-0.07 / (1e-3 * (1j * w) ** 2), rel=1e-12, abs=0)


def test_attitude_plant_against_the_simulator(paper: Scenario) -> None:
    # Thruster 0 fired open loop for 1 s; the plant driven by the simulator's own period
    # mean thrusts (its impulse differenced: what its rigid body sees) on a zero-order hold.
    att = linearize(paper, plant="attitude")
    run = _duty_run(paper, [], duration_s=1.0)
    t = 0.005
    f = np.diff(run.signals["total_impulse_n_s"]) / t
    signal: Any = importlib.import_module("scipy.signal")
    ad, bd, *_ = signal.cont2discrete((att.A, att.B, att.C, att.D), t, method="zoh")
    x = np.zeros(6)
    xs = [x]
    for fk in f:
        x = ad @ x + bd[:, 0] * fk
        xs.append(x)
    lin = np.array(xs)
    w = np.stack([run.signals[f"attitude.rate_rad_s.{a}"] for a in "xyz"], axis=1)
    # The torque's axes (y, z): the same to 1e-4 (measured 2.8e-5; the neglected terms are
    # of second order in the rates).
    np.testing.assert_allclose(w[:, 1:], lin[:, 4:], rtol=0, atol=1e-4 * np.abs(w).max())
    # Roll gets only the neglected gyroscopic term, J_x w_x' = (J_y - J_z) w_y w_z: the
    # linear plant's error is that term's integral (to 1 %, the rates' own second order).
    gyro = np.concatenate([[0.0], np.cumsum((1e-3 - 2.083e-4) / 1e-3 * w[:-1, 1] * w[:-1, 2] * t)])
    assert np.all(lin[:, 3] == 0.0)
    np.testing.assert_allclose(w[:, 0], gyro, rtol=0, atol=0.01 * np.abs(gyro).max())


def test_to_control_and_to_scipy_carry_the_model(model: LinearModel) -> None:
    sys = model.to_control()
    assert sys.dt == 0.005
    assert list(sys.state_labels) == [n.replace(".", "_") for n in model.state_names]
    assert sys.state_labels[0] == "valve_position_m"
    assert list(sys.input_labels) == list(model.input_names)
    assert list(sys.output_labels) == list(model.output_names)
    control: Any = importlib.import_module("control")
    np.testing.assert_allclose(control.dcgain(sys), model.dc_gain(), rtol=1e-9)
    sp = model.to_scipy()
    assert sp.dt == 0.005
    np.testing.assert_array_equal(sp.A, model.A)
    # scipy's discrete step of the duty input against LinearModel.step.
    _, yout = importlib.import_module("scipy.signal").dstep(
        (model.A, model.B[:, :1], model.C, model.D[:, :1], model.dt), n=20
    )
    np.testing.assert_allclose(yout[0], model.step("duty", 1.0, 20), rtol=1e-12, atol=1e-300)


def test_operating_point_by_thrust(paper: Scenario) -> None:
    m = linearize(paper, thrust_n=0.5e-3)
    assert m.y0[m.index("output", "mean_thrust_n")] == pytest.approx(0.5e-3, rel=1e-6, abs=0)
    assert 0.4 < m.u0[0] < 1.0


def test_bad_input_is_named(paper: Scenario) -> None:
    with pytest.raises(ValueError, match="exactly one of duty and thrust_n"):
        linearize(paper)
    with pytest.raises(ValueError, match="duty = 1.0"):
        linearize(paper, duty=1.0)
    with pytest.raises(ValueError, match="plant = 'rotor'"):
        linearize(paper, plant="rotor")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="relative_step"):
        linearize(paper, duty=0.4, relative_step=0.5)
    with pytest.raises(ValueError, match="thruster = 7"):
        PeriodMap(paper, 7)
    pm = PeriodMap(paper)
    with pytest.raises(ValueError, match="duty = 1.5"):
        pm.advance(pm.initial_state(), 1.5)
    with pytest.raises(ValueError, match="heater_power_w = -1"):
        pm.advance(pm.initial_state(), 0.5, -1.0)
    with pytest.raises(ValueError, match="expected 5 values"):
        pm.advance([0.0, 0.0], 0.5)
    with pytest.raises(ValueError, match="input 'volts'"):
        linearize(paper, duty=0.4).index("input", "volts")


def test_a_missing_python_control_says_what_to_install(model: LinearModel, monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.import_module

    def fake(name: str, package: str | None = None) -> Any:
        if name == "control":
            raise ImportError("No module named 'control'")
        return real(name, package)

    monkeypatch.setattr(importlib, "import_module", fake)
    with pytest.raises(ImportError, match=r"vlm-propulsion\[control\]"):
        model.to_control()


def test_the_pi_design_example_flies_as_designed() -> None:
    # examples/design_valve_pi.py: a PI designed with python-control on the linear model,
    # flown in vlm. The design keeps its margins by construction; what is checked is that
    # vlm's closed-loop step of 10 % of the thrust follows the design's prediction (measured
    # 0.78 % of the step at most: the second-order term of the step, as in
    # test_duty_step_against_the_simulator; limit ~2.5x) and meets the paper's valve-loop
    # requirements (Section V: response under 0.1 s, overshoot under 20 %).
    root = Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("design_valve_pi", root / "examples" / "design_valve_pi.py")
    assert spec is not None and spec.loader is not None
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    out = example.main([])
    assert out["phase_margin_deg"] >= 60.0 and out["gain_margin_db"] >= 10.0
    assert out["settled_error_before_step"] < 1e-3  # measured 2.5e-5: F0 held before the step
    assert out["max_deviation"] < 0.02
    assert out["rise_time_simulated_s"] < 0.1 and out["overshoot_simulated"] < 0.2
    assert abs(out["rise_time_simulated_s"] - out["rise_time_predicted_s"]) <= 0.005  # one period


def test_energy_balance_and_a_pi_heater_hold_their_set_point() -> None:
    # Under the energy balance the chip sees the propellant's heat (A couples T to the
    # chamber); a sampled PI heater holds its set point in steady state, so the operating
    # point is the power that holds 400 K, and one period from it returns it.
    root = Path(__file__).resolve().parents[2]
    sc = Scenario.from_file(root / "scenarios" / "paper_energy.json").with_overrides(
        {"heater_drive": {"mode": "pi", "temperature_k": 400.0, "kp_w_k": 1.0, "ki_w_k_s": 0.1, "supply_voltage_v": 13.0}}
    )
    m = linearize(sc, duty=0.5)
    assert m.x0[4] == pytest.approx(400.0, rel=1e-12, abs=0)
    assert m.fixed_point_residual < 1e-10 and m.step_halving_change < 1e-5
    # The heater supplies the propellant's heat: far above (23)'s 31 mW holding power.
    assert 1.0 < m.u0[1] < 2.0
    assert abs(m.A[4, 3]) > 1e6  # kelvin per kilogram of vapour: the propellant's heat
    nxt = PeriodMap(sc, rtol=1e-10, atol_scale=1e-3).advance(m.x0, 0.5, float(m.u0[1]))["state"]
    assert abs(nxt[4] - 400.0) < 1e-8
