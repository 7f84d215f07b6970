"""vlm.calibrate: synthetic recovery with its coverage, a parameter the data cannot see,
closed-form fits of the operating points, and bad input refused before any run.

The truths: for the traces, data made by vlm itself from known parameters plus Gaussian
noise of a known standard deviation; for the operating points, the closed-form weighted
least-squares solution (the nozzle's flow and the heater power are linear in the fitted
discharge coefficient and loss conductance).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest

import vlm
import vlm.calibration as cal

#: The test stand: one thruster, open loop, two pulses and a duty ramp, 2 s.
COMMANDS: list[dict[str, Any]] = [
    {"kind": "duty", "at_s": 0.0, "duty": [1.0]},
    {"kind": "duty", "at_s": 0.05, "duty": [0.0]},
    {"kind": "duty", "at_s": 0.4, "duty": [1.0]},
    {"kind": "duty", "at_s": 0.6, "duty": [0.0]},
    *({"kind": "duty", "at_s": 1.0 + 0.1 * k, "duty": [0.1 * (k + 1)]} for k in range(8)),
]
DURATION_S = 2.0
TRUTH = {"thruster.discharge_coefficient": 0.8, "thruster.vaporization.rate_1_s": 60.0}
PARAMETERS: dict[str, Any] = {
    "thruster.discharge_coefficient": (0.3, 1.0),
    "thruster.vaporization.rate_1_s": {"bounds": (10.0, 500.0), "log": True},
}


def stand() -> vlm.Scenario:
    sc = vlm.Scenario.from_file(vlm_scenarios() / "one_thruster.json")
    return sc.with_overrides({"duration_s": DURATION_S, "commands": COMMANDS})


def vlm_scenarios() -> Any:
    from pathlib import Path

    return Path(__file__).resolve().parents[2] / "scenarios"


def synthetic(seed: int, sigma_n: float) -> cal.Trace:
    """Thrust at 100 Hz from vlm at TRUTH, plus noise."""
    run = vlm.simulate(stand().with_overrides(TRUTH), log_rate_hz=100.0)
    rng = np.random.default_rng(seed)
    f = run.signals["thruster0.thrust_n"]
    return cal.Trace(run.t, {"thruster0.thrust_n": f + rng.normal(0.0, sigma_n, f.shape)}, {"thruster0.thrust_n": sigma_n})


def test_the_fit_recovers_known_parameters_within_their_standard_errors() -> None:
    """Coverage over 20 seeds: each fitted value within two standard errors of the truth in
    95.4 % of cases if the errors are right. With 40 checks, fewer than 34 inside has a
    binomial probability of 0.4 % (the seeds are fixed: the test is deterministic); and the
    mean |error| / SE must be that of a normal deviate, 0.80, within [0.5, 1.1] (standard
    errors that were inflated would pass the coverage alone)."""
    peak = float(np.max(vlm.simulate(stand().with_overrides(TRUTH)).signals["thruster0.thrust_n"]))
    inside, ratios = 0, []
    for seed in range(20):
        fit = vlm.calibrate(stand(), synthetic(seed, 0.02 * peak), PARAMETERS)
        assert fit.not_determined == [] and fit.status > 0, fit.message
        for path, truth in TRUTH.items():
            z = abs(fit.values[path] - truth) / fit.standard_errors[path]
            inside += z <= 2.0
            ratios.append(z)
    assert inside >= 34, (inside, ratios)
    assert 0.5 <= float(np.mean(ratios)) <= 1.1, ratios


def test_a_parameter_the_data_cannot_see_is_named_not_fitted() -> None:
    """The reduced valve (model.md §5) has no plunger inertia: its mass does not reach the
    thrust. It is held at its start, named, and given no standard error; the others fit."""
    peak = float(np.max(vlm.simulate(stand().with_overrides(TRUTH)).signals["thruster0.thrust_n"]))
    params = {**PARAMETERS, "valve.plunger_mass_kg": (1e-4, 1e-2)}
    with pytest.warns(UserWarning, match="do not determine valve.plunger_mass_kg"):
        fit = vlm.calibrate(stand(), synthetic(1, 0.02 * peak), params)
    assert fit.not_determined == ["valve.plunger_mass_kg"]
    assert fit.values["valve.plunger_mass_kg"] == stand().get("valve.plunger_mass_kg")
    assert math.isinf(fit.standard_errors["valve.plunger_mass_kg"])
    assert abs(fit.values["thruster.discharge_coefficient"] - 0.8) < 3 * fit.standard_errors["thruster.discharge_coefficient"]
    assert np.isnan(fit.correlation[2, 0]) and fit.correlation[0, 0] == pytest.approx(1.0)


def test_the_result_carries_residuals_history_and_the_fitted_scenario() -> None:
    peak = float(np.max(vlm.simulate(stand().with_overrides(TRUTH)).signals["thruster0.thrust_n"]))
    fit = vlm.calibrate(stand(), synthetic(3, 0.02 * peak), PARAMETERS)
    r = fit.residuals["trace"]
    assert fit.cost == pytest.approx(0.5 * float(r @ r), rel=1e-12)
    # Normalised residuals of a good fit: unit variance (chi-square per point near 1).
    assert 0.8 < float(np.mean(r**2)) < 1.2
    assert fit.cost_history[0] > fit.cost_history[-1] and min(fit.cost_history) == pytest.approx(fit.cost, rel=1e-9)
    assert fit.scenario.get("thruster.discharge_coefficient") == fit.values["thruster.discharge_coefficient"]
    assert fit.runs >= 3 * len(fit.cost_history) // 1 - 0  # every evaluation: the point and 2 perturbations
    c = fit.correlation
    assert c.shape == (2, 2) and np.allclose(c, c.T) and np.allclose(np.diag(c), 1.0)


def closed_form(values: np.ndarray, unit_model: np.ndarray, relative_sigma: float) -> tuple[float, float]:
    """The weighted least-squares scale `a` of `a * unit_model` to `values` with sigma
    `relative_sigma * values`, and its standard error."""
    u = unit_model / values
    a = float(np.sum(u) / np.sum(u * u))
    return a, relative_sigma / math.sqrt(float(np.sum(u * u)))


def test_one_discharge_coefficient_for_both_measured_chips_is_the_closed_form() -> None:
    rows = vlm.measured.compare(results=["nozzle"])
    measured = np.array([r["mass_flow_kg_s"] for r in rows])
    unit = np.array([r["model_mass_flow_kg_s"] for r in rows])  # at Cd = 1
    cd, se = closed_form(measured, unit, 0.05)
    fit = vlm.calibrate(
        vlm.measured.chip_nozzle(1e-9),
        cal.OperatingPoints(quantities=["mass_flow_kg_s"], relative_sigma={"mass_flow_kg_s": 0.05}),
        {"thruster.discharge_coefficient": (0.05, 1.0)},
    )
    assert fit.values["thruster.discharge_coefficient"] == pytest.approx(cd, rel=1e-6)
    assert fit.standard_errors["thruster.discharge_coefficient"] == pytest.approx(se, rel=1e-4)


def test_the_loss_conductance_fits_the_measured_heater_powers_in_closed_form() -> None:
    rows = vlm.measured.compare(results=["nozzle", "heater_power"])
    sc = vlm.measured.chip_nozzle(1e-9).with_overrides({"thruster.thermal.model": "energy_balance"})
    fit = vlm.calibrate(
        sc,
        cal.OperatingPoints(quantities=["heater_power_w"], relative_sigma={"heater_power_w": 0.05}),
        {"thruster.thermal.loss_conductance_w_k": {"bounds": (1e-4, 1.0), "start": 0.01}},
    )
    # P = P0 + G dT, linear in G: the closed form of the weighted fit.
    t_amb = sc.get("thruster.heater.ambient_temperature_k")
    p0, dt, p = [], [], []
    for r in rows:
        t_chip = r["temperature_k"]
        if t_chip is None:
            t_chip = vlm.nozzle(vlm.measured.chip_nozzle(r["throat_area_m2"]), r["inlet_pressure_pa"])["chamber_temperature_k"]
        no_loss = vlm.required_heater_power(r["mass_flow_kg_s"], r["inlet_pressure_pa"], vlm.measured.INLET_TEMPERATURE_K, 0.0, r["temperature_k"])
        p0.append(no_loss["total_w"])
        dt.append(t_chip - t_amb)
        p.append(r["heater_power_w"])
    w = 1.0 / (0.05 * np.array(p)) ** 2
    a, b = np.array(dt), np.array(p) - np.array(p0)
    g = float(np.sum(w * a * b) / np.sum(w * a * a))
    assert fit.values["thruster.thermal.loss_conductance_w_k"] == pytest.approx(g, rel=1e-6)


def no_runs(*args: Any, **kwargs: Any) -> Any:
    raise AssertionError("a model run was started for bad input")


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: cal.Trace([0.0, 0.1], {"thruster0.thrust_n": [1e-4, math.nan]}, {"thruster0.thrust_n": 1e-5}), r"values\['thruster0.thrust_n'\]\[1\] = nan"),
        (lambda: cal.Trace([], {"thruster0.thrust_n": []}, {"thruster0.thrust_n": 1e-5}), "the trace is empty"),
        (lambda: vlm.calibrate(stand(), cal.Trace([0.0, 3.0], {"thruster0.thrust_n": [0.0, 0.0]}, {"thruster0.thrust_n": 1e-5}), PARAMETERS), r"ends at 3.0 s, after the scenario's duration_s = 2.0 s"),
        (lambda: vlm.calibrate(stand(), synthetic_stub(), {"thruster.nope": (0.0, 1.0)}), "thruster.nope"),
        (lambda: vlm.calibrate(stand(), synthetic_stub(), {"thruster.nozzle_flow_model": (0.0, 1.0)}), r"'thruster.nozzle_flow_model'\]: the scenario's value 'linearized' is not a number"),
        (lambda: vlm.calibrate(stand(), synthetic_stub(), {"thruster.discharge_coefficient": (0.1, 0.5)}), r"start value 1.0 lies outside the bounds \(0.1, 0.5\)"),
        (lambda: vlm.calibrate(stand(), synthetic_stub(), {"thruster.discharge_coefficient": {"bounds": (-1.0, 2.0), "log": True}}), "log scale needs bounds > 0"),
        (lambda: vlm.calibrate(stand(), synthetic_stub(), {}), "parameters is empty"),
        (lambda: vlm.calibrate(stand(), synthetic_stub(), {"thruster.discharge_coefficient": (0.3, 1.2)}), r"the bound 1.2 is not a valid value: .*must be in \[0.001, 1\]"),
    ],
)
def test_bad_input_is_refused_naming_it_before_any_run(make: Any, match: str, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(cal, "sweep", no_runs)
    with pytest.raises((ValueError, vlm.ScenarioError), match=match):
        make()


def synthetic_stub() -> cal.Trace:
    return cal.Trace([0.0, 0.5, 1.0], {"thruster0.thrust_n": [0.0, 1e-4, 2e-4]}, {"thruster0.thrust_n": 1e-5})


def test_a_trace_reads_from_csv_and_refuses_an_empty_cell(tmp_path: Any) -> None:
    good = tmp_path / "stand.csv"
    good.write_text("time,F\n0.0,0.0\n0.5,1e-4\n")
    t = cal.Trace.from_csv(good, time_column="time", columns={"F": "thruster0.thrust_n"}, sigma={"thruster0.thrust_n": 1e-5})
    assert t.end_s == 0.5 and list(t.values) == ["thruster0.thrust_n"]
    bad = tmp_path / "bad.csv"
    bad.write_text("time,F\n0.0,0.0\n0.5,\n")
    with pytest.raises(ValueError, match=r"values\['thruster0.thrust_n'\]\[1\] = nan"):
        cal.Trace.from_csv(bad, time_column="time", columns={"F": "thruster0.thrust_n"}, sigma={"thruster0.thrust_n": 1e-5})


def test_binning_averages_the_points_of_one_model_sample() -> None:
    t = cal.Trace([0.0, 0.001, 0.002, 0.005], {"x": [1.0, 2.0, 3.0, 4.0]}, {"x": 0.3})
    idx, mean, sigma = t.binned(0.005)["x"]
    assert list(idx) == [0, 1] and list(mean) == [2.0, 4.0]
    assert sigma == pytest.approx([0.3 / math.sqrt(3), 0.3])


def test_a_signal_no_run_records_is_an_error_naming_the_signals() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="'thruster7.thrust_n' is not a signal"):
            vlm.sweep(stand(), {"thruster.discharge_coefficient": [0.9]}, signals=["thruster7.thrust_n"])
