//! `vlm.PeriodMap`: one channel over one PWM period (`vlm_core::system::period_map`), the
//! function `vlm.linearize` differentiates, and `attitude_matrices`, the rigid body's
//! inertia and the layout's torque matrix, for the attitude plant.

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use vlm_core::system::period_map::PeriodMap;
use vlm_core::system::{CHANNEL_STATE_NAMES, Channel, Simulation};

use crate::channel::{check_thruster, finite_arg, state_arg};
use crate::errors::RunError;
use crate::scenario::PyScenario;

/// One valve + thruster channel of a scenario over one PWM period: the state at a period
/// start (`state_names`: `[x, i, m_l, m_v, T_n]`, SI) carried to the next period start at
/// duty `d`, with the heater power and the tank pressure held over the period, integrated as
/// the simulator integrates a channel (the falling edge at `d T` a segment end, the plunger
/// contacts and the chamber model's kinks located), at relative tolerance `rtol` and the
/// simulator's absolute tolerances times `atol_scale` (default: the scenario's).
#[pyclass(name = "PeriodMap", module = "vlm._vlm", frozen)]
pub struct PyPeriodMap {
    map: PeriodMap,
    chip_temperature_k: f64,
    tank_pressure_pa: f64,
}

#[allow(clippy::unused_self)]
#[pymethods]
impl PyPeriodMap {
    #[new]
    #[pyo3(signature = (scenario, thruster = 0, *, rtol = None, atol_scale = None))]
    fn new(
        scenario: &Bound<'_, PyScenario>,
        thruster: usize,
        rtol: Option<f64>,
        atol_scale: Option<f64>,
    ) -> PyResult<Self> {
        let sc = &scenario.get().inner;
        let n = Simulation::try_from(sc).map_err(RunError::from)?.model().channels().len();
        check_thruster(thruster, n)?;
        if let Some(r) = rtol
            && !(r.is_finite() && (1e-14..=1e-1).contains(&r))
        {
            return Err(PyValueError::new_err(format!("rtol = {r}: must be in [1e-14, 0.1]")));
        }
        if let Some(a) = atol_scale
            && !(a.is_finite() && a > 0.0)
        {
            return Err(PyValueError::new_err(format!("atol_scale = {a}: must be finite and > 0")));
        }
        let map = PeriodMap::new(sc, thruster, rtol, atol_scale).map_err(RunError::from)?;
        Ok(Self {
            map,
            chip_temperature_k: sc.initial.chip_temperature_k,
            tank_pressure_pa: sc.tank.initial_pressure_pa,
        })
    }

    /// Names (with units) of the state components.
    #[getter]
    fn state_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, CHANNEL_STATE_NAMES)
    }

    /// The PWM period `T`, s.
    #[getter]
    fn period_s(&self) -> f64 {
        self.map.period_s()
    }

    /// The scenario's initial tank pressure, Pa (the default of `advance`).
    #[getter]
    fn tank_pressure_pa(&self) -> f64 {
        self.tank_pressure_pa
    }

    /// The coil's supply voltage, V (a duty `d` is a mean coil voltage `d V`).
    #[getter]
    fn supply_voltage_v(&self) -> f64 {
        self.map.channel().valve.params().supply_voltage_v
    }

    /// The start state of a run: valve shut without current, chamber dry and evacuated,
    /// chip at the scenario's `initial.chip_temperature_k`.
    fn initial_state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, Channel::initial_state(self.chip_temperature_k).as_slice())
    }

    /// The thrust, N, and the chamber pressure, Pa, at state `x` (what the valve's PI
    /// samples at a period start): `{"thrust_n", "chamber_pressure_pa"}`.
    #[pyo3(signature = (x, tank_pressure_pa = None))]
    fn sampled<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        tank_pressure_pa: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = state_arg("x", x)?;
        let p = finite_arg("tank_pressure_pa", tank_pressure_pa.unwrap_or(self.tank_pressure_pa), true)?;
        let (f, p1) = self.map.thrust_and_pressure(&x, p);
        let out = PyDict::new(py);
        out.set_item("thrust_n", f)?;
        out.set_item("chamber_pressure_pa", p1)?;
        Ok(out)
    }

    /// One period from `x` at `duty` (in [0, 1]) with `heater_power_w` held (None: the
    /// scenario's heater law; a sampled PI drive needs a power) and `tank_pressure_pa`
    /// (None: the scenario's initial). Returns `{"state", "mean_thrust_n",
    /// "mean_valve_mass_flow_kg_s", "mean_nozzle_mass_flow_kg_s", "mean_chamber_pressure_pa",
    /// "mean_chip_temperature_k", "mean_heater_power_w", "events"}`. Raises
    /// `SimulationError` if the integration fails, `ValueError` for an argument out of range.
    #[pyo3(signature = (x, duty, heater_power_w = None, tank_pressure_pa = None))]
    fn advance<'py>(
        &self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        duty: f64,
        heater_power_w: Option<f64>,
        tank_pressure_pa: Option<f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let x = state_arg("x", x)?;
        if !(duty.is_finite() && (0.0..=1.0).contains(&duty)) {
            return Err(PyValueError::new_err(format!("duty = {duty}: must be in [0, 1]")));
        }
        let power = heater_power_w.map(|p| finite_arg("heater_power_w", p, true)).transpose()?;
        let p = finite_arg("tank_pressure_pa", tank_pressure_pa.unwrap_or(self.tank_pressure_pa), true)?;
        let map = &self.map;
        let o = py.detach(|| map.advance(&x, duty, power, p)).map_err(RunError::from)?;
        let out = PyDict::new(py);
        out.set_item("state", PyArray1::from_slice(py, o.state.as_slice()))?;
        out.set_item("mean_thrust_n", o.mean_thrust_n)?;
        out.set_item("mean_valve_mass_flow_kg_s", o.mean_valve_mass_flow_kg_s)?;
        out.set_item("mean_nozzle_mass_flow_kg_s", o.mean_nozzle_mass_flow_kg_s)?;
        out.set_item("mean_chamber_pressure_pa", o.mean_chamber_pressure_pa)?;
        out.set_item("mean_chip_temperature_k", o.mean_chip_temperature_k)?;
        out.set_item("mean_heater_power_w", o.mean_heater_power_w)?;
        out.set_item("events", o.events)?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("PeriodMap(period_s={}, state_names={CHANNEL_STATE_NAMES:?})", self.map.period_s())
    }
}

/// The rigid body's inertia, kg m^2 (3 x 3, body axes), and the layout's torque matrix `B`
/// of eq. (9), m (3 x n: column `c` is thruster `c`'s `d x e`), of `scenario`:
/// `{"inertia_kg_m2": [[...]], "torque_matrix_m": [[...]]}` (row-major lists).
#[pyfunction]
pub fn attitude_matrices<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
) -> PyResult<Bound<'py, PyDict>> {
    let sim = Simulation::try_from(&scenario.get().inner).map_err(RunError::from)?;
    let model = sim.model();
    let j = model.body.inertia_kg_m2();
    let inertia: Vec<Vec<f64>> = (0..3).map(|r| (0..3).map(|c| j[(r, c)]).collect()).collect();
    let torque: Vec<Vec<f64>> =
        (0..3).map(|r| model.mountings().iter().map(|m| m.torque_arm_m[r]).collect()).collect();
    let out = PyDict::new(py);
    out.set_item("inertia_kg_m2", inertia)?;
    out.set_item("torque_matrix_m", torque)?;
    Ok(out)
}
