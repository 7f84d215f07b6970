//! The heat the propellant takes and the heater power of a steady operating point
//! (`vlm_core::energy`), and a scenario's nozzle at a given chamber pressure: what anyone
//! needs to repeat docs/validation.md's comparison with measured chips.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use vlm_core::energy;
use vlm_core::system::Simulation;

use crate::errors::RunError;
use crate::scenario::PyScenario;

fn finite(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() { Ok(v) } else { Err(PyValueError::new_err(format!("{name} = {v}: must be finite"))) }
}

/// The heater power, W, a chip needs to take `mass_flow_kg_s` of water in as liquid at
/// `inlet_temperature_k` and give it out as vapour at `exit_temperature_k` (saturated
/// vapour when `None` or not above saturation), at `pressure_pa`, while losing `loss_w` to
/// its surroundings: `P = loss + m (h_vapour(T_out, p) - h_liquid(T_in, p))`, IAPWS-IF97
/// enthalpies (docs/model.md §4b).
///
/// Returns a dict of W: `liquid_w` (warming to saturation), `latent_w`, `superheat_w`,
/// `propellant_w` (their sum), `loss_w` and `total_w`. NaN entries mean IF97's liquid or
/// vapour region does not reach the state (an inlet at or above saturation).
#[pyfunction]
#[pyo3(signature = (mass_flow_kg_s, pressure_pa, inlet_temperature_k, loss_w = 0.0, exit_temperature_k = None))]
pub fn required_heater_power(
    py: Python<'_>,
    mass_flow_kg_s: f64,
    pressure_pa: f64,
    inlet_temperature_k: f64,
    loss_w: f64,
    exit_temperature_k: Option<f64>,
) -> PyResult<Bound<'_, PyDict>> {
    let m = finite("mass_flow_kg_s", mass_flow_kg_s)?;
    if m < 0.0 {
        return Err(PyValueError::new_err(format!("mass_flow_kg_s = {m}: must be >= 0")));
    }
    let p = finite("pressure_pa", pressure_pa)?;
    if p <= 0.0 {
        return Err(PyValueError::new_err(format!("pressure_pa = {p}: must be > 0")));
    }
    let t_in = finite("inlet_temperature_k", inlet_temperature_k)?;
    let loss = finite("loss_w", loss_w)?;
    if let Some(t) = exit_temperature_k {
        finite("exit_temperature_k", t)?;
    }
    let h = energy::required_heater_power(m, p, t_in, exit_temperature_k, loss);
    let d = PyDict::new(py);
    d.set_item("liquid_w", h.liquid_w)?;
    d.set_item("latent_w", h.latent_w)?;
    d.set_item("superheat_w", h.superheat_w)?;
    d.set_item("propellant_w", h.propellant_w())?;
    d.set_item("loss_w", h.loss_w)?;
    d.set_item("total_w", h.total_w())?;
    Ok(d)
}

/// The nozzle of thruster `thruster` of `scenario` at chamber pressure `chamber_pressure_pa`:
/// a dict with `mass_flow_kg_s`, `thrust_n`, `specific_impulse_s` and `chamber_temperature_k`
/// (eqs. (1)-(7), (15), with the scenario's nozzle flow model, saturation curve, exhaust
/// temperature and discharge coefficient).
#[pyfunction]
#[pyo3(signature = (scenario, chamber_pressure_pa, thruster = 0))]
pub fn nozzle<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
    chamber_pressure_pa: f64,
    thruster: usize,
) -> PyResult<Bound<'py, PyDict>> {
    let p1 = finite("chamber_pressure_pa", chamber_pressure_pa)?;
    let sim = Simulation::try_from(&scenario.get().inner).map_err(RunError::from)?;
    crate::channel::check_thruster(thruster, sim.model().channels().len())?;
    let th = &sim.model().channel(thruster).thruster;
    let out = th.nozzle().evaluate(th.vapour(), p1);
    let d = PyDict::new(py);
    d.set_item("mass_flow_kg_s", out.mass_flow_kg_s)?;
    d.set_item("thrust_n", out.thrust_n)?;
    d.set_item("specific_impulse_s", out.specific_impulse_s())?;
    d.set_item("chamber_temperature_k", out.chamber_temperature_k)?;
    Ok(d)
}
