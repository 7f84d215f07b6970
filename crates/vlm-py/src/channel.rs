//! `vlm.ChannelModel`: one valve + thruster channel for outside tools (SciPy integrators,
//! linearisation for control design), and vlm's own integration of it for cross-checks.

use nalgebra::SVector;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray1, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use vlm_core::integrators::dopri5::Dopri5;
use vlm_core::integrators::{OdeSystem, Tolerances};
use vlm_core::system::model::{ch, channel_absolute_tolerance};
use vlm_core::system::{CHANNEL_STATE_NAMES, CHANNEL_STATES, Channel, Simulation};

use crate::errors::{RunError, SimulationError};
use crate::json;
use crate::scenario::PyScenario;

type ChannelState = SVector<f64, CHANNEL_STATES>;

/// The channel state and three quadratures: valve mass, expelled mass, impulse.
const AUGMENTED: usize = CHANNEL_STATES + 3;

/// The channel under a constant coil voltage and tank pressure, with the quadratures.
struct Held<'a> {
    channel: &'a Channel,
    voltage_v: f64,
    tank_pressure_pa: f64,
}

impl OdeSystem<AUGMENTED> for Held<'_> {
    fn rhs(&self, _t_s: f64, y: &SVector<f64, AUGMENTED>, dydt: &mut SVector<f64, AUGMENTED>) {
        let x: ChannelState = y.fixed_rows::<CHANNEL_STATES>(0).into_owned();
        let mut d = ChannelState::zeros();
        let out = self.channel.rhs(&x, self.voltage_v, self.tank_pressure_pa, &mut d);
        dydt.fixed_rows_mut::<CHANNEL_STATES>(0).copy_from(&d);
        dydt[CHANNEL_STATES] = out.valve_mass_flow_kg_s;
        dydt[CHANNEL_STATES + 1] = out.nozzle_mass_flow_kg_s;
        dydt[CHANNEL_STATES + 2] = out.thrust_n;
    }
}

/// Reads a state vector: a float64 numpy array of shape (5,), or a sequence of 5 numbers.
pub(crate) fn state_arg(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<ChannelState> {
    if let Ok(untyped) = obj.cast::<PyUntypedArray>() {
        let Ok(array) = untyped.cast::<PyArray1<f64>>() else {
            if untyped.cast::<numpy::PyArrayDyn<f64>>().is_ok() {
                return Err(PyValueError::new_err(format!(
                    "{name}: expected shape ({CHANNEL_STATES},), got {:?}",
                    untyped.shape()
                )));
            }
            return Err(PyValueError::new_err(format!(
                "{name}: expected a numpy array of dtype float64, got dtype {}",
                untyped.dtype()
            )));
        };
        let ro: PyReadonlyArray1<'_, f64> = array.readonly();
        let view = ro.as_array();
        if view.len() != CHANNEL_STATES {
            return Err(PyValueError::new_err(format!(
                "{name}: expected shape ({CHANNEL_STATES},), got ({},)",
                view.len()
            )));
        }
        return Ok(ChannelState::from_iterator(view.iter().copied()));
    }
    let values: Vec<f64> = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{name}: expected a numpy float64 array of shape ({CHANNEL_STATES},), got {}",
            json::type_name(obj)
        ))
    })?;
    if values.len() != CHANNEL_STATES {
        return Err(PyValueError::new_err(format!(
            "{name}: expected {CHANNEL_STATES} values, got {}",
            values.len()
        )));
    }
    Ok(ChannelState::from_column_slice(&values))
}

pub(crate) fn finite_arg(name: &str, v: f64, non_negative: bool) -> PyResult<f64> {
    if !v.is_finite() || (non_negative && v < 0.0) {
        let what = if non_negative { "finite and >= 0" } else { "finite" };
        return Err(PyValueError::new_err(format!("{name} = {v}: must be {what}")));
    }
    Ok(v)
}

/// One valve + thruster channel of a scenario: valve (25)-(35), chamber (15)-(20), chip
/// temperature (23) with the scenario's heater drive, and the tank pressure as an input.
///
/// The state (SI units, names in `state_names`) is `[x, i, m_l, m_v, T_n]`: plunger
/// position, coil current, chamber liquid mass, chamber vapour mass, chip temperature. The
/// right-hand side is autonomous (`t` is accepted for SciPy's signature) and infers the
/// plunger's contact with the seat and the stop from the state, so it is a plain function
/// of `(y, voltage_v, tank_pressure_pa)`:
/// `scipy.integrate.solve_ivp(model.rhs, (0, 0.2), model.initial_state(), args=(12.0, 5e5))`.
///
/// At the seat and the stop the right-hand side is only piecewise smooth in `x` (the
/// plunger's velocity is cut off there), and the chamber terms have kinks (the knee of the
/// vapour terms, the limits of (17)-(18)). Explicit methods pass these with their error
/// control. Implicit methods with a finite-difference Jacobian (SciPy's Radau, BDF) can
/// keep a seated plunger on its seat long after lift-off, because the Jacobian taken there
/// is huge; start them from an open valve (or integrate the lift-off with an explicit
/// method).
#[pyclass(name = "ChannelModel", module = "vlm._vlm", frozen)]
pub struct PyChannelModel {
    channel: Channel,
    chip_temperature_k: f64,
}

// `&self` on getters that need no state: Python methods; the Python signature of `integrate`.
#[allow(clippy::unused_self, clippy::too_many_arguments)]
#[pymethods]
impl PyChannelModel {
    /// Channel `thruster` of `scenario` (its valve, thruster and heater drive parameters,
    /// with that thruster's overrides merged in).
    #[new]
    #[pyo3(signature = (scenario, thruster = 0))]
    fn new(scenario: &Bound<'_, PyScenario>, thruster: usize) -> PyResult<Self> {
        let scenario = scenario.get();
        let sim = Simulation::try_from(&scenario.inner).map_err(RunError::from)?;
        check_thruster(thruster, sim.model().channels().len())?;
        Ok(Self {
            channel: sim.model().channel(thruster).clone(),
            chip_temperature_k: scenario.inner.initial.chip_temperature_k,
        })
    }

    /// Names (with units) of the state components.
    #[getter]
    fn state_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        PyList::new(py, CHANNEL_STATE_NAMES)
    }

    /// The start state of a run: valve shut without current, chamber dry and evacuated,
    /// chip at `chip_temperature_k` (default: the scenario's `initial.chip_temperature_k`).
    #[pyo3(signature = (chip_temperature_k = None))]
    fn initial_state<'py>(
        &self,
        py: Python<'py>,
        chip_temperature_k: Option<f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t =
            finite_arg("chip_temperature_k", chip_temperature_k.unwrap_or(self.chip_temperature_k), true)?;
        Ok(PyArray1::from_slice(py, Channel::initial_state(t).as_slice()))
    }

    /// `dy/dt` at state `y` (float64 array of shape (5,)) under coil voltage `voltage_v`, V,
    /// and tank pressure `tank_pressure_pa`, Pa. Shape and dtype errors raise `ValueError`.
    fn rhs<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        y: &Bound<'py, PyAny>,
        voltage_v: f64,
        tank_pressure_pa: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let _ = t;
        let y = state_arg("y", y)?;
        let v = finite_arg("voltage_v", voltage_v, false)?;
        let p = finite_arg("tank_pressure_pa", tank_pressure_pa, true)?;
        let mut d = ChannelState::zeros();
        self.channel.rhs(&y, v, p, &mut d);
        Ok(PyArray1::from_slice(py, d.as_slice()))
    }

    /// The algebraic outputs at state `y`: `valve_mass_flow_kg_s`, `nozzle_mass_flow_kg_s`,
    /// `thrust_n`, `chamber_pressure_pa`.
    fn outputs<'py>(
        &self,
        py: Python<'py>,
        y: &Bound<'py, PyAny>,
        voltage_v: f64,
        tank_pressure_pa: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let y = state_arg("y", y)?;
        let v = finite_arg("voltage_v", voltage_v, false)?;
        let p = finite_arg("tank_pressure_pa", tank_pressure_pa, true)?;
        let mut d = ChannelState::zeros();
        let o = self.channel.rhs(&y, v, p, &mut d);
        let out = PyDict::new(py);
        out.set_item("valve_mass_flow_kg_s", o.valve_mass_flow_kg_s)?;
        out.set_item("nozzle_mass_flow_kg_s", o.nozzle_mass_flow_kg_s)?;
        out.set_item("thrust_n", o.thrust_n)?;
        out.set_item("chamber_pressure_pa", o.chamber_pressure_pa)?;
        Ok(out)
    }

    /// Integrates the channel from `y0` (default: `initial_state()`) over `[0, t_end_s]` at
    /// constant `voltage_v` and `tank_pressure_pa` with vlm's Dormand-Prince 5(4) at
    /// relative tolerance `rtol` (absolute tolerances: the simulator's per-component ones
    /// times `atol_scale`), with the valve mass `integral(m1)`, the expelled mass
    /// `integral(m3)` and the impulse `integral(F)` as quadratures of the same error
    /// control.
    ///
    /// Returns `{"y": final state, "valve_mass_kg", "expelled_mass_kg", "impulse_n_s",
    /// "steps", "rhs_evaluations"}`. Raises `SimulationError` if the integration fails.
    #[pyo3(signature = (t_end_s, voltage_v, tank_pressure_pa, *, y0 = None, rtol = 1e-10, atol_scale = 1e-3))]
    fn integrate<'py>(
        &self,
        py: Python<'py>,
        t_end_s: f64,
        voltage_v: f64,
        tank_pressure_pa: f64,
        y0: Option<&Bound<'py, PyAny>>,
        rtol: f64,
        atol_scale: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let t_end = finite_arg("t_end_s", t_end_s, true)?;
        let v = finite_arg("voltage_v", voltage_v, false)?;
        let p = finite_arg("tank_pressure_pa", tank_pressure_pa, true)?;
        if !(rtol.is_finite() && (1e-14..=1e-1).contains(&rtol)) {
            return Err(PyValueError::new_err(format!("rtol = {rtol}: must be in [1e-14, 0.1]")));
        }
        if !(atol_scale.is_finite() && atol_scale > 0.0) {
            return Err(PyValueError::new_err(format!("atol_scale = {atol_scale}: must be finite and > 0")));
        }
        let x0 = match y0 {
            Some(obj) => state_arg("y0", obj)?,
            None => Channel::initial_state(self.chip_temperature_k),
        };
        let channel = self.channel.clone();
        let result = py.detach(move || {
            let mut tol = Tolerances::<AUGMENTED>::uniform(rtol, 0.0);
            let ch_atol = channel_absolute_tolerance();
            for k in 0..CHANNEL_STATES {
                tol.atol[k] = ch_atol[k] * atol_scale;
            }
            tol.atol[CHANNEL_STATES] = 1e-15 * atol_scale;
            tol.atol[CHANNEL_STATES + 1] = ch_atol[ch::EXPELLED] * atol_scale;
            tol.atol[CHANNEL_STATES + 2] = ch_atol[ch::IMPULSE] * atol_scale;
            let mut y = SVector::<f64, AUGMENTED>::zeros();
            y.fixed_rows_mut::<CHANNEL_STATES>(0).copy_from(&x0);
            let mut solver = Dopri5::new(tol);
            let sys = Held { channel: &channel, voltage_v: v, tank_pressure_pa: p };
            solver.integrate(&sys, 0.0, t_end, &mut y).map(|()| (y, solver.stats))
        });
        let (y, stats) = result.map_err(|e| {
            SimulationError::new_err(format!(
                "ChannelModel.integrate: {e} (state components: {})",
                CHANNEL_STATE_NAMES.join(", ")
            ))
        })?;
        let out = PyDict::new(py);
        out.set_item("y", PyArray1::from_slice(py, &y.as_slice()[..CHANNEL_STATES]))?;
        out.set_item("valve_mass_kg", y[CHANNEL_STATES])?;
        out.set_item("expelled_mass_kg", y[CHANNEL_STATES + 1])?;
        out.set_item("impulse_n_s", y[CHANNEL_STATES + 2])?;
        out.set_item("steps", stats.accepted_steps)?;
        out.set_item("rhs_evaluations", stats.rhs_evaluations)?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!("ChannelModel(state_names={CHANNEL_STATE_NAMES:?})")
    }
}

/// `thruster` must index one of the scenario's `n` thrusters.
pub(crate) fn check_thruster(thruster: usize, n: usize) -> PyResult<()> {
    if thruster < n {
        return Ok(());
    }
    Err(pyo3::exceptions::PyValueError::new_err(format!(
        "thruster = {thruster}: must be an index into the scenario's thrusters, 0 to {}",
        n - 1
    )))
}
