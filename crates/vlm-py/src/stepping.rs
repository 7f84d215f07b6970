//! `vlm.Simulation`: a run that its caller advances, PWM period by PWM period, reading its
//! state and samples in between (the core's `Simulation::step` / `advance_to`).

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use serde_json::Value;
use vlm_core::scenario::Command;
use vlm_core::system::Simulation;

use crate::errors::RunError;
use crate::interrupt;
use crate::json;
use crate::run::{LogRate, PyRun, Recording, checked_with_warnings, summary_dict};
use crate::scenario::PyScenario;

/// A run advanced by its caller: `step()` (one PWM period) or `advance_to(t_s)` (to a time
/// on the PWM grid). Stepping to the end with no commands of the caller gives exactly
/// `vlm.simulate`'s samples and summary.
#[pyclass(name = "Simulation", module = "vlm._vlm")]
pub struct PySimulation {
    sim: Simulation,
    recording: Recording,
    /// The signal names as Python strings, made once (a sample read every period would
    /// otherwise make them again each time).
    names: Vec<Py<PyString>>,
    /// Wall time spent stepping so far, s.
    wall_s: f64,
}

impl PySimulation {
    /// Runs `work` on the simulation and its recording with the GIL released (Ctrl-C stops
    /// it within a PWM period and raises `KeyboardInterrupt`).
    fn advance<F>(&mut self, py: Python<'_>, work: F) -> PyResult<()>
    where
        F: FnOnce(&mut Simulation, &mut Recording, &AtomicBool) -> Result<(), RunError> + Send,
    {
        let start = Instant::now();
        let (sim, recording) = (&mut self.sim, &mut self.recording);
        let result = interrupt::run(py, move |cancel| {
            work(sim, recording, cancel)?;
            recording.check()
        });
        self.wall_s += start.elapsed().as_secs_f64();
        Ok(result??)
    }
}

#[pymethods]
impl PySimulation {
    /// A run of `scenario` at t = 0, recording at `log_rate_hz` as `vlm.simulate` does
    /// (left out: 100 Hz, or every period of a slower PWM; `None`: the scenario's
    /// recorder). Raises `ScenarioError` for a scenario that fails its check and issues a
    /// `UserWarning` for each of `Scenario.warnings()`, as `vlm.simulate` does.
    #[new]
    #[pyo3(signature = (scenario, *, log_rate_hz = LogRate::Default), text_signature = "(scenario, *, log_rate_hz=100.0)")]
    fn new(py: Python<'_>, scenario: &Bound<'_, PyScenario>, log_rate_hz: LogRate) -> PyResult<Self> {
        let mut sc = scenario.get().inner.clone();
        log_rate_hz.apply(&mut sc)?;
        let checked = checked_with_warnings(py, sc.clone())?;
        let recording = Recording::new(&sc)?;
        let sim = Simulation::new(&checked).map_err(RunError::from)?;
        let names = recording.names().iter().map(|n| PyString::intern(py, n).unbind()).collect();
        Ok(Self { sim, recording, names, wall_s: 0.0 })
    }

    /// Advances one PWM period (`period_s`). Raises `ValueError` once the run has finished,
    /// `SimulationError` on a numerical failure.
    fn step(&mut self, py: Python<'_>) -> PyResult<()> {
        // One period is short: the GIL is released for it on this thread (no worker thread,
        // whose start would cost more than the period; Ctrl-C is seen between two calls).
        let start = Instant::now();
        let (sim, recording) = (&mut self.sim, &mut self.recording);
        let result = py.detach(|| {
            let cancel = AtomicBool::new(false);
            sim.step(&mut recording.observer(&cancel)).map_err(RunError::from)?;
            recording.check()
        });
        self.wall_s += start.elapsed().as_secs_f64();
        Ok(result?)
    }

    /// Advances to `t_s`, a time on the PWM grid (`k * period_s`, or the run's end) at or
    /// after `time_s`. Raises `ValueError` for a time off the grid (naming the nearest two
    /// grid times), in the past or after the end, before any step.
    fn advance_to(&mut self, py: Python<'_>, t_s: f64) -> PyResult<()> {
        self.advance(py, |sim, recording, cancel| Ok(sim.advance_to(t_s, &mut recording.observer(cancel))?))
    }

    /// Gives a command at run time, in the scenario's command format without `at_s`
    /// (`{"kind": "duty", "duty": [...]}`, or the kind and its fields as keywords:
    /// `command("thrust", thrust_n=[...])`): it takes effect at the start of the next period,
    /// exactly as the same command scheduled at `time_s` would, and is logged as the
    /// scheduled ones are (`Run.events`). Kinds: `attitude` (roll_deg, pitch_deg, yaw_deg),
    /// `torque` (torque_n_m), `thrust` (thrust_n), `duty` (duty), `on_time` (on_time_s),
    /// `heater` (thruster, drive), `fault` (thruster, fault, isolated). Raises
    /// `ScenarioError` naming the field for a wrong shape or a value out of range, and
    /// `ValueError` once the run has finished.
    #[pyo3(signature = (kind, /, **fields))]
    fn command(&mut self, kind: &Bound<'_, PyAny>, fields: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
        let mut doc = if let Ok(name) = kind.extract::<String>() {
            let mut map = serde_json::Map::new();
            map.insert("kind".to_owned(), Value::String(name));
            Value::Object(map)
        } else {
            json::to_json("command", kind)??
        };
        if let Some(f) = fields {
            let extra = json::to_json("command", f.as_any())??;
            if let (Value::Object(m), Value::Object(e)) = (&mut doc, extra) {
                m.extend(e);
            }
        }
        let Value::Object(map) = &mut doc else {
            return Err(RunError::scenario_field(
                "command",
                "command: a dict with a \"kind\" and its fields",
            )
            .into());
        };
        if map.contains_key("at_s") {
            return Err(RunError::scenario_field(
                "command.at_s",
                format!(
                    "command.at_s: a command at run time takes effect now (t = {} s), at the next period; \
                     leave at_s out (schedule later ones in the scenario's commands)",
                    self.sim.time_s()
                ),
            )
            .into());
        }
        map.insert("at_s".to_owned(), Value::from(self.sim.time_s()));
        let command: Command = serde_path_to_error::deserialize(&doc).map_err(|e| {
            let path = e.path().to_string();
            let field =
                if path == "." || path.is_empty() { "command".to_owned() } else { format!("command.{path}") };
            RunError::scenario_field(&field, format!("{field}: {}", e.inner()))
        })?;
        Ok(self.sim.command(command).map_err(RunError::from)?)
    }

    /// Simulated time now, s.
    #[getter]
    fn time_s(&self) -> f64 {
        self.sim.time_s()
    }

    /// Whether the run has reached its duration.
    #[getter]
    fn finished(&self) -> bool {
        self.sim.finished()
    }

    /// The PWM period, s: the step of `step()` and the grid of `advance_to`.
    #[getter]
    fn period_s(&self) -> f64 {
        self.sim.period_s()
    }

    /// The integration state now, `{name: value}` (a new dict each time): the tank's liquid
    /// mass, each channel's valve and chamber states, the attitude quaternion and rate, and
    /// each channel's expelled mass and impulse so far, names with their units
    /// (`channel[0].chamber.chip_temperature_k`, `attitude.rate_rad_s[2]`, ...).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let layout = self.sim.model().layout();
        let y = self.sim.state();
        let out = PyDict::new(py);
        for i in 0..layout.len() {
            out.set_item(layout.state_name(i), y[i])?;
        }
        Ok(out)
    }

    /// The last recorded sample, `{name: value}` with the names of `Run.signals` and its
    /// time as `time_s` (a new dict each time), or `None` before the first. Samples are taken
    /// at the start of a PWM period at the recorder's rate, and at the end of the run.
    #[getter]
    fn sample<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some((t, row)) = self.recording.last() else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("time_s", t)?;
        for (name, v) in self.names.iter().zip(row) {
            out.set_item(name.bind(py), *v)?;
        }
        Ok(Some(out))
    }

    /// The run summary so far (the fields of `vlm run --json`; at the end, `vlm.simulate`'s).
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let summary = self.sim.summary(self.wall_s);
        summary_dict(py, &serde_json::to_value(&summary).unwrap_or(Value::Null))
    }

    /// What has been recorded so far as a `vlm.Run` (samples, events, the summary so far;
    /// its `scenario` holds the commands given at run time in its `commands`, so that it
    /// runs again to the same result).
    fn to_run(&self, py: Python<'_>) -> PyResult<PyRun> {
        self.recording.to_run(py, &self.sim.summary(self.wall_s), self.sim.scenario().clone())
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation(scenario={:?}, time_s={}, duration_s={}, finished={})",
            self.sim.scenario().name,
            self.sim.time_s(),
            self.sim.scenario().duration_s,
            self.sim.finished()
        )
    }
}
