//! `vlm.Simulation`: a run that its caller advances, PWM period by PWM period, reading its
//! state and samples in between (the core's `Simulation::step` / `advance_to`), and writing
//! the MCAP log of `vlm run` as it goes (`vlm_cli::run_log`, the CLI's own).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use serde_json::Value;
use vlm_cli::CliError;
use vlm_cli::run_log::{self, LogSettings, Outcome, PrecisionChoice, RunLog};
use vlm_core::scenario::{Command, RecorderParams};
use vlm_core::system::{Observer, Sample, Simulation, SimulationError};

use crate::errors::RunError;
use crate::interrupt;
use crate::json;
use crate::run::{LogRate, PyRun, Recorder, Recording, checked_with_warnings, summary_dict};
use crate::scenario::PyScenario;

/// The log of a stepped run while it is written, and the first error writing it.
struct StepLog {
    log: RunLog,
    error: Option<CliError>,
}

/// The recorder and, with a log, the log writer: every sample and event goes to both.
struct Sinks<'a> {
    recorder: Recorder<'a>,
    log: Option<&'a mut StepLog>,
}

impl Observer for Sinks<'_> {
    fn sample(&mut self, sample: &Sample) {
        self.recorder.sample(sample);
        if let Some(l) = self.log.as_deref_mut()
            && l.error.is_none()
        {
            l.error = l.log.sample(sample).err();
        }
    }

    fn event(&mut self, time_s: f64, message: &str) {
        self.recorder.event(time_s, message);
        if let Some(l) = self.log.as_deref_mut()
            && l.error.is_none()
        {
            l.error = l.log.event(time_s, message).err();
        }
    }

    fn keep_going(&mut self) -> bool {
        self.recorder.keep_going() && self.log.as_deref().is_none_or(|l| l.error.is_none())
    }
}

fn sinks<'a>(
    recording: &'a mut Recording,
    log: &'a mut Option<StepLog>,
    cancel: &'a AtomicBool,
) -> Sinks<'a> {
    Sinks { recorder: recording.observer(cancel), log: log.as_mut() }
}

fn log_error(e: &CliError) -> PyErr {
    PyOSError::new_err(e.to_string())
}

/// A run advanced by its caller: `step()` (one PWM period) or `advance_to(t_s)` (to a time
/// on the PWM grid). Stepping to the end with no commands of the caller gives exactly
/// `vlm.simulate`'s samples and summary.
#[pyclass(name = "Simulation", module = "vlm._vlm")]
pub struct PySimulation {
    sim: Simulation,
    recording: Recording,
    /// The log being written (`log=`), until the run ends or is closed.
    log: Option<StepLog>,
    /// What became of the log: its path and size, or why it is partial.
    log_note: Option<String>,
    /// The signal names as Python strings, made once (a sample read every period would
    /// otherwise make them again each time).
    names: Vec<Py<PyString>>,
    /// Wall time spent stepping so far, s.
    wall_s: f64,
}

impl PySimulation {
    /// Runs `work` on the simulation, its recording and its log with the GIL released
    /// (Ctrl-C stops it within a PWM period and raises `KeyboardInterrupt`).
    fn advance<F>(&mut self, py: Python<'_>, work: F) -> PyResult<()>
    where
        F: FnOnce(&mut Simulation, &mut Sinks<'_>) -> Result<(), SimulationError> + Send,
    {
        let start = Instant::now();
        let (sim, recording, log) = (&mut self.sim, &mut self.recording, &mut self.log);
        let result = interrupt::run(py, move |cancel| {
            let r = work(sim, &mut sinks(recording, log, cancel));
            (r, recording.check())
        });
        self.wall_s += start.elapsed().as_secs_f64();
        let (result, recorded) = result?;
        self.after_advance(result)?;
        Ok(recorded?)
    }

    /// The log's part of a step's end: a write error ends the log (removed) and is raised as
    /// `OSError`; the run's end or a numerical failure finishes it (to its file, or to the
    /// partial one with the error on `/log`). An interruption leaves it open: the run goes on.
    fn after_advance(&mut self, result: Result<(), SimulationError>) -> PyResult<()> {
        if let Some(e) = self.log.as_mut().and_then(|l| l.error.take()) {
            let reason = e.to_string();
            self.finish_log(&Outcome::LogFailed(reason));
            return Err(log_error(&e));
        }
        match &result {
            Ok(()) if self.sim.finished() => self.finish_log(&Outcome::Completed),
            Err(e @ SimulationError::Integration { time_s, .. }) => {
                self.finish_log(&Outcome::Failed { time_s: *time_s, message: e.to_string() });
            }
            _ => {}
        }
        Ok(result.map_err(RunError::from)?)
    }

    /// Finishes the log, if one is open, keeping the note (or the error) for `log_note`.
    fn finish_log(&mut self, outcome: &Outcome) {
        if let Some(l) = self.log.take() {
            let summary = self.sim.summary(self.wall_s);
            self.log_note = Some(match l.log.finish(&summary, outcome) {
                Ok(note) => note,
                Err(e) => e.to_string(),
            });
        }
    }
}

impl Drop for PySimulation {
    /// A run dropped before its end keeps the log of what was simulated, as a partial log.
    fn drop(&mut self) {
        self.finish_log(&Outcome::Stopped { time_s: self.sim.time_s() });
    }
}

#[pymethods]
impl PySimulation {
    /// A run of `scenario` at t = 0, recording at `log_rate_hz` as `vlm.simulate` does
    /// (left out: 100 Hz, or every period of a slower PWM; `None`: the scenario's
    /// recorder). Raises `ScenarioError` for a scenario that fails its check and issues a
    /// `UserWarning` for each of `Scenario.warnings()`, as `vlm.simulate` does.
    ///
    /// With `log` (a path), the run writes the MCAP log of `vlm run` there as it goes, every
    /// recorded sample on every topic and the commands given at run time on `/log`: to a
    /// temporary file beside it, renamed to `log` when the run reaches its end, or to
    /// `<stem>.partial.mcap` after a numerical failure or when the run is closed (`close()`,
    /// the end of a `with` block, or the object going away) before its end. `OSError` for a
    /// path that cannot be written (before any step) or a write that fails. `log_encoding`
    /// and `log_precision` are `vlm run`'s `--log-encoding` (`"protobuf"` or `"json"`) and
    /// `--log-precision` (`"auto"`, `"single"` or `"double"`; protobuf only); `ValueError`
    /// for another value.
    #[new]
    #[pyo3(
        signature = (scenario, *, log_rate_hz = LogRate::Default, log = None, log_encoding = "protobuf", log_precision = "auto"),
        text_signature = "(scenario, *, log_rate_hz=100.0, log=None, log_encoding='protobuf', log_precision='auto')"
    )]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyScenario>,
        log_rate_hz: LogRate,
        log: Option<PathBuf>,
        log_encoding: &str,
        log_precision: &str,
    ) -> PyResult<Self> {
        let json = match log_encoding {
            "protobuf" => false,
            "json" => true,
            other => {
                return Err(PyValueError::new_err(format!(
                    "log_encoding = {other:?}: must be \"protobuf\" or \"json\""
                )));
            }
        };
        let precision = match (log_precision, json) {
            ("auto", _) => PrecisionChoice::Auto,
            ("single", false) => PrecisionChoice::Single,
            ("double", false) => PrecisionChoice::Double,
            (other, _) => {
                return Err(PyValueError::new_err(format!(
                    "log_precision = {other:?}: must be \"auto\", \"single\" or \"double\" (and \"auto\" with log_encoding=\"json\", whose log keeps 12 significant digits)"
                )));
            }
        };
        let mut sc = scenario.get().inner.clone();
        log_rate_hz.apply(&mut sc)?;
        let checked = checked_with_warnings(py, sc.clone())?;
        let recording = Recording::new(&sc)?;
        let sim = Simulation::new(&checked).map_err(RunError::from)?;
        let names = recording.names().iter().map(|n| PyString::intern(py, n).unbind()).collect();
        let log = match log {
            None => None,
            Some(path) => {
                let f_pwm_hz = sc.valve.pwm_frequency_hz;
                let state_rate_hz = RecorderParams { ..sc.recorder }.decimation(f_pwm_hz).rate_hz;
                let warnings: Vec<String> = checked.warnings().iter().map(ToString::to_string).collect();
                let source = format!("vlm.Simulation ({})", sc.name);
                let settings = LogSettings {
                    source: &source,
                    state_rate_hz,
                    valve_detail: false,
                    warnings: &warnings,
                    encoding: run_log::encoding(json, precision, checked.scenario()),
                };
                let log =
                    RunLog::start(&path, false, checked.scenario(), &settings).map_err(|e| log_error(&e))?;
                Some(StepLog { log, error: None })
            }
        };
        Ok(Self { sim, recording, log, log_note: None, names, wall_s: 0.0 })
    }

    /// Advances one PWM period (`period_s`). Raises `ValueError` once the run has finished,
    /// `SimulationError` on a numerical failure.
    fn step(&mut self, py: Python<'_>) -> PyResult<()> {
        // One period is short: the GIL is released for it on this thread (no worker thread,
        // whose start would cost more than the period; Ctrl-C is seen between two calls).
        let start = Instant::now();
        let (sim, recording, log) = (&mut self.sim, &mut self.recording, &mut self.log);
        let (result, recorded) = py.detach(|| {
            let cancel = AtomicBool::new(false);
            let r = sim.step(&mut sinks(recording, log, &cancel));
            (r, recording.check())
        });
        self.wall_s += start.elapsed().as_secs_f64();
        self.after_advance(result)?;
        Ok(recorded?)
    }

    /// Advances to `t_s`, a time on the PWM grid (`k * period_s`, or the run's end) at or
    /// after `time_s`. Raises `ValueError` for a time off the grid (naming the nearest two
    /// grid times), in the past or after the end, before any step.
    fn advance_to(&mut self, py: Python<'_>, t_s: f64) -> PyResult<()> {
        self.advance(py, |sim, sinks| sim.advance_to(t_s, sinks))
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

    /// Ends the run's log now: a run before its end keeps what was simulated as
    /// `<stem>.partial.mcap` (ending with a warning on `/log`); nothing to do without a log or
    /// after the end. The run itself can still be read (`state`, `summary()`, `to_run()`).
    fn close(&mut self) {
        self.finish_log(&Outcome::Stopped { time_s: self.sim.time_s() });
    }

    /// What became of the log: `None` while it is written (or without one), then where it
    /// went and its size, or why it is partial.
    #[getter]
    fn log_note(&self) -> Option<String> {
        self.log_note.clone()
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    fn __exit__(
        &mut self,
        _kind: Option<Bound<'_, PyAny>>,
        _value: Option<Bound<'_, PyAny>>,
        _tb: Option<Bound<'_, PyAny>>,
    ) {
        self.close();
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
