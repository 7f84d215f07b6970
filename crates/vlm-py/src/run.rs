//! `vlm.simulate` and `vlm.Run`: one closed-loop run with its recorded signals.

use std::ffi::CString;
use std::sync::atomic::{AtomicBool, Ordering};

use numpy::{PyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::{PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use serde_json::Value;
use vlm_core::scenario::{RecorderParams, Scenario};
use vlm_core::system::{CheckedScenario, Observer, RunSummary, Sample, Simulation};

use crate::errors::RunError;
use crate::flatten::{Flattener, Layout};
use crate::interrupt;
use crate::json;
use crate::scenario::PyScenario;

/// The samples and events of a run as they are recorded: a row-major table of signals.
pub struct Recording {
    layout: Layout,
    flat: Flattener,
    t: Vec<f64>,
    rows: Vec<f64>,
    events: Vec<(f64, String)>,
    error: Option<String>,
}

impl Recording {
    /// An empty recording of a run with `scenario`'s channels.
    ///
    /// # Errors
    ///
    /// If the sample cannot be flattened (a programming error: a map inside `Sample`).
    pub fn new(scenario: &Scenario) -> Result<Self, RunError> {
        // The column names of a sample with this scenario's channels.
        let template = Sample { channel_count: scenario.thrusters.len(), ..Sample::default() };
        let layout = Layout::of(&template).map_err(|e| RunError::simulation(format!("recorder: {e}")))?;
        Ok(Self {
            layout,
            flat: Flattener::default(),
            t: Vec::new(),
            rows: Vec::new(),
            events: Vec::new(),
            error: None,
        })
    }

    /// The observer that records into `self`, stopping the run when `cancel` is set.
    pub fn observer<'a>(&'a mut self, cancel: &'a AtomicBool) -> Recorder<'a> {
        Recorder { recording: self, cancel }
    }

    /// An error of the recorder, as the run's.
    ///
    /// # Errors
    ///
    /// The first sample that could not be flattened.
    pub fn check(&self) -> Result<(), RunError> {
        self.error.as_ref().map_or(Ok(()), |e| Err(RunError::simulation(format!("recorder: {e}"))))
    }

    /// The signal names, in column order.
    pub fn names(&self) -> &[String] {
        &self.layout.names
    }

    /// The times of the samples, s.
    pub fn times(&self) -> &[f64] {
        &self.t
    }

    /// The recorded values of signal `name`, or `None` if there is no such signal.
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let n = self.layout.names.len();
        let j = self.layout.names.iter().position(|x| x == name)?;
        Some((0..self.t.len()).map(|i| self.rows[i * n + j]).collect())
    }

    /// The last recorded sample: its time and its row (in [`Self::names`] order).
    pub fn last(&self) -> Option<(f64, &[f64])> {
        let n = self.layout.names.len();
        let t = *self.t.last()?;
        Some((t, &self.rows[self.rows.len() - n..]))
    }

    /// The recorded run as a `vlm.Run`, with `summary` and the `scenario` that was run.
    ///
    /// # Errors
    ///
    /// A Python error building the arrays.
    pub fn to_run(&self, py: Python<'_>, summary: &RunSummary, scenario: Scenario) -> PyResult<PyRun> {
        let names = &self.layout.names;
        let n_signals = names.len();
        let n_samples = self.t.len();
        let signals = PyDict::new(py);
        for (j, name) in names.iter().enumerate() {
            let column: Vec<f64> = (0..n_samples).map(|i| self.rows[i * n_signals + j]).collect();
            signals.set_item(name, frozen_array(py, column)?)?;
        }
        Ok(PyRun {
            t: frozen_array(py, self.t.clone())?.unbind(),
            signals: signals.unbind(),
            summary: serde_json::to_value(summary).unwrap_or(Value::Null),
            scenario,
            events: self.events.clone(),
            fields: names.iter().cloned().zip(self.layout.fields.iter().copied()).collect(),
        })
    }
}

/// Records every sample of a run into a [`Recording`].
pub struct Recorder<'a> {
    recording: &'a mut Recording,
    cancel: &'a AtomicBool,
}

impl Observer for Recorder<'_> {
    fn sample(&mut self, sample: &Sample) {
        let r = &mut *self.recording;
        if let Err(e) = r.flat.flatten(sample) {
            r.error.get_or_insert_with(|| e.to_string());
            return;
        }
        let values = &r.flat.values;
        r.t.push(values.get(r.layout.time).copied().unwrap_or(f64::NAN));
        r.rows.extend(r.layout.keep.iter().map(|&i| values.get(i).copied().unwrap_or(f64::NAN)));
    }

    fn event(&mut self, time_s: f64, message: &str) {
        self.recording.events.push((time_s, message.to_owned()));
    }

    fn keep_going(&mut self) -> bool {
        self.recording.error.is_none() && !self.cancel.load(Ordering::Relaxed)
    }
}

fn record(checked: &CheckedScenario, cancel: &AtomicBool) -> Result<(Recording, RunSummary), RunError> {
    let mut recording = Recording::new(checked.scenario())?;
    let mut sim = Simulation::new(checked)?;
    let result = sim.run(&mut recording.observer(cancel));
    recording.check()?;
    Ok((recording, result?))
}

/// A summary as Python data: the fields of `vlm run --json`; a NaN (e.g. a rise time that
/// was never reached), which JSON writes as `null`, is `float('nan')` at the top level,
/// except `energy`, a dict or `None` (a run without energy accounting).
pub fn summary_dict<'py>(py: Python<'py>, summary: &Value) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    if let Value::Object(map) = summary {
        for (k, v) in map {
            if v.is_null() && k != "energy" {
                dict.set_item(k, f64::NAN)?;
            } else {
                dict.set_item(k, json::to_python(py, v)?)?;
            }
        }
    }
    Ok(dict)
}

/// A read-only float64 array.
pub fn frozen_array(py: Python<'_>, values: Vec<f64>) -> PyResult<Bound<'_, PyArray1<f64>>> {
    let a = PyArray1::from_vec(py, values);
    a.call_method1("setflags", ((), false))?;
    Ok(a)
}

/// The result of `vlm.simulate`: sample times, signals and the run summary.
#[pyclass(name = "Run", module = "vlm._vlm", frozen)]
pub struct PyRun {
    t: Py<PyArray1<f64>>,
    signals: Py<PyDict>,
    summary: Value,
    scenario: Scenario,
    events: Vec<(f64, String)>,
    /// Signal name -> the core's sample field it is (or a component of).
    fields: Vec<(String, &'static str)>,
}

#[pymethods]
impl PyRun {
    /// Sample times, s (read-only float64 array).
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyArray1<f64>> {
        self.t.clone_ref(py)
    }

    /// Signal name -> read-only float64 array, one value per sample (a new dict each time;
    /// the arrays are shared). Names carry their SI unit; see `vlm.simulate` for the scheme.
    #[getter]
    fn signals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.signals.bind(py).copy()
    }

    /// The run summary (a new dict each time): the fields of `vlm run --json`.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        summary_dict(py, &self.summary)
    }

    /// The scenario that was run (with the recorder settings used).
    #[getter]
    fn scenario(&self) -> PyScenario {
        PyScenario { inner: self.scenario.clone() }
    }

    /// Scenario events (commands taking effect) as `(time_s, message)` pairs.
    #[getter]
    fn events<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let list = PyList::empty(py);
        for (t, m) in &self.events {
            list.append(PyTuple::new(
                py,
                [t.into_pyobject(py)?.into_any(), m.into_pyobject(py)?.into_any()],
            )?)?;
        }
        Ok(list)
    }

    /// The signals as a `pandas.DataFrame` indexed by time (index name `t_s`). Needs pandas
    /// (the `pandas` extra); raises `ImportError` naming the extra without it (the message of
    /// `vlm._extras.require`, the one home of the extras' messages).
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pandas =
            py.import("vlm._extras")?.getattr("require")?.call1(("pandas", "pandas", "Run.to_pandas()"))?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("name", "t_s")?;
        let index = pandas.getattr("Index")?.call((self.t.bind(py),), Some(&kwargs))?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("index", index)?;
        pandas.getattr("DataFrame")?.call((self.signals.bind(py).copy()?,), Some(&kwargs))
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.t.bind(py).len()
    }

    /// What signal `name` is, with its unit: the doc of the core's sample field (the one
    /// place each field is documented; the log's schemas say the same). Raises `KeyError`
    /// for a name that is not one of `signals`.
    fn describe(&self, name: &str) -> PyResult<String> {
        let (_, field) = self
            .fields
            .iter()
            .find(|(n, _)| n == name)
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err(name.to_owned()))?;
        vlm_core::system::sample::describe(field)
            .ok_or_else(|| pyo3::exceptions::PyKeyError::new_err(name.to_owned()))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Run(scenario={:?}, samples={}, signals={}, simulated_time_s={})",
            self.scenario.name,
            self.t.bind(py).len(),
            self.signals.bind(py).len(),
            self.summary.get("simulated_time_s").and_then(Value::as_f64).unwrap_or(f64::NAN)
        )
    }
}

/// `scenario` checked for a run, with a `UserWarning` issued for each of its warnings
/// (`Scenario.warnings()`: valid values that will give wrong results).
///
/// # Errors
///
/// `ScenarioError` for a scenario that fails the check; an exception a warning filter
/// raises.
pub fn checked_with_warnings(py: Python<'_>, scenario: Scenario) -> PyResult<CheckedScenario> {
    let checked = CheckedScenario::new(scenario).map_err(RunError::from)?;
    let user_warning = py.get_type::<PyUserWarning>();
    for w in checked.warnings() {
        let message = CString::new(w.to_string()).unwrap_or_default();
        PyErr::warn(py, &user_warning, &message, 1)?;
    }
    Ok(checked)
}

/// `log_rate_hz` of `vlm.simulate`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LogRate {
    /// Left out: [`DEFAULT_LOG_RATE_HZ`], or every PWM period where the PWM is slower (a
    /// default must not fail on a scenario with a slow PWM, the trap issue 10 removed).
    Default,
    /// `None`: the scenario's `recorder` settings.
    Scenario,
    /// A rate the caller asks for: one the recorder must meet (at most the PWM frequency).
    Hz(f64),
}

/// The recorder rate `vlm.simulate` uses when `log_rate_hz` is left out, Hz.
pub const DEFAULT_LOG_RATE_HZ: f64 = 100.0;

impl<'a, 'py> FromPyObject<'a, 'py> for LogRate {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        if obj.is_none() { Ok(Self::Scenario) } else { Ok(Self::Hz(obj.extract()?)) }
    }
}

impl LogRate {
    /// `scenario` with this recorder rate.
    ///
    /// # Errors
    ///
    /// `ValueError` naming `log_rate_hz`, its value and the allowed range, for a rate the
    /// recorder cannot meet (the check of `vlm run --log-rate`, the core's
    /// `RecorderParams::check_requested_rate`).
    pub fn apply(self, scenario: &mut Scenario) -> PyResult<()> {
        let f_pwm_hz = scenario.valve.pwm_frequency_hz;
        match self {
            Self::Scenario => {}
            Self::Default => scenario.recorder.rate_hz = DEFAULT_LOG_RATE_HZ.min(f_pwm_hz),
            Self::Hz(rate) => {
                RecorderParams::check_requested_rate("log_rate_hz", rate, f_pwm_hz)
                    .map_err(|e| PyValueError::new_err(e.to_string()))?;
                scenario.recorder.rate_hz = rate;
            }
        }
        Ok(())
    }
}

/// Runs `scenario` to its end and returns the recorded signals and the summary.
///
/// `log_rate_hz` sets the recorder rate (rounded to a whole number of PWM periods); it must
/// be at most the PWM frequency (200 Hz in the paper: one sample per period). Left out, it
/// is 100 Hz, or every period where the PWM is slower; `None` keeps the scenario's
/// `recorder` settings (e.g. `pwm_edges`).
/// The GIL is released while the simulation runs; Ctrl-C stops it within milliseconds and
/// raises `KeyboardInterrupt`.
///
/// Signal names (`Run.signals`; `Run.describe(name)` says what each is): `tank.<f>` (the
/// tank's fields: `pressure_pa`, `propellant_kg`); `thruster{c}.<f>` (`thrust_n`,
/// `thrust_command_n`, `chamber_pressure_pa`, `nozzle_mass_flow_kg_s`, ...) and
/// `valve{c}.<f>` (`voltage_v`, `duty`, `current_a`, `mass_flow_kg_s`, ...) of channel `c`;
/// `attitude.euler_deg.roll` (`.pitch`, `.yaw`), `attitude.quaternion.w` (`.x`, `.y`,
/// `.z`), `attitude.rate_rad_s.x`, ...; `total_thrust_n`, `total_impulse_n_s`,
/// `propellant_expelled_kg`, `mean_specific_impulse_s`, `total_electrical_power_w`. The
/// fields are those of the core's sample parts (`vlm-core`'s `system::sample`), the same as
/// the log's `vlm.*` messages.
///
/// Raises `ScenarioError` for a scenario that fails validation, `SimulationError` (naming
/// the time and the state component) when the integration fails, `ValueError` for a bad
/// `log_rate_hz`. Issues a `UserWarning` for each of `Scenario.warnings()` (a valid value
/// that will give wrong results) and runs anyway, and one after a fast-stepping run whose
/// fit's estimated error exceeds the accuracy contract (`summary["fast"]`).
#[pyfunction]
#[pyo3(signature = (scenario, *, log_rate_hz = LogRate::Default), text_signature = "(scenario, *, log_rate_hz=100.0)")]
pub fn simulate(py: Python<'_>, scenario: &Bound<'_, PyScenario>, log_rate_hz: LogRate) -> PyResult<PyRun> {
    let mut sc = scenario.get().inner.clone();
    log_rate_hz.apply(&mut sc)?;
    let checked = checked_with_warnings(py, sc.clone())?;
    let user_warning = py.get_type::<PyUserWarning>();
    let (recording, summary) = interrupt::run(py, move |cancel| record(&checked, cancel))??;
    if let Some(w) = summary.fast.as_ref().and_then(|f| f.contract_warning(summary.total_impulse_n_s)) {
        let message = CString::new(w).unwrap_or_default();
        PyErr::warn(py, &user_warning, &message, 1)?;
    }
    recording.to_run(py, &summary, sc)
}

/// The core's sample parts and their fields, `{part: [(field, numbers, description), ...]}`
/// (for the test that the log, the signals and the core agree field for field).
#[pyfunction]
pub fn _sample_parts(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    for (part, fields) in vlm_core::system::sample::PARTS {
        let list: Vec<(&str, usize, String)> =
            fields.iter().map(|f| (f.name, f.len, f.description())).collect();
        out.set_item(part, list)?;
    }
    Ok(out)
}
