//! The exception tree `VlmError` > `ScenarioError`, `SimulationError`, and the conversions
//! from `vlm-core`'s error enums.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyKeyboardInterrupt, PyValueError};
use pyo3::prelude::*;
use vlm_core::scenario::ScenarioError as CoreScenarioError;
use vlm_core::system::SimulationError as CoreSimulationError;
use vlm_core::validate::ParameterError;

create_exception!(vlm, VlmError, PyException, "Base class of every error raised by vlm.");
create_exception!(
    vlm,
    ScenarioError,
    VlmError,
    "A scenario or parameter set is invalid (unknown field, value out of range)."
);
create_exception!(
    vlm,
    SimulationError,
    VlmError,
    "A simulation could not be carried out (integrator failure, non-finite state)."
);

/// What a scenario error knows of the field it is about (each `None` where it is not known):
/// the `field`, `value` and `allowed` attributes of the Python `ScenarioError`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Culprit {
    /// Dotted field path, as the user wrote it.
    pub field: Option<String>,
    /// The offending value, as written.
    pub value: Option<String>,
    /// What is allowed.
    pub allowed: Option<String>,
}

/// A failure of one run, as owned Rust data (it crosses threads in a sweep); turned into a
/// Python exception (single runs) or an `error` string (sweeps) at the boundary.
#[derive(Debug, Clone, PartialEq)]
pub enum RunError {
    /// Bad input: the message names the field path and the value.
    Scenario {
        /// The whole message.
        message: String,
        /// Its field, value and allowed range, where known.
        culprit: Culprit,
    },
    /// The run failed: the message names the time and the state component.
    Simulation {
        /// The whole message.
        message: String,
        /// Simulated time of the failure, s, where known.
        time_s: Option<f64>,
        /// The state component involved, where known.
        component: Option<String>,
    },
    /// Stopped by Ctrl-C.
    Interrupted(String),
    /// A request the run cannot carry out (a time off the PWM grid, a step past the end):
    /// `ValueError`.
    Request(String),
}

impl RunError {
    /// A scenario error whose field is not known apart from the message.
    pub fn scenario(message: impl Into<String>) -> Self {
        Self::Scenario { message: message.into(), culprit: Culprit::default() }
    }

    /// A scenario error about `field` (the message names it too).
    pub fn scenario_field(field: &str, message: impl Into<String>) -> Self {
        Self::Scenario {
            message: message.into(),
            culprit: Culprit { field: Some(field.to_owned()), ..Culprit::default() },
        }
    }

    /// A failure of the run with no time or component to name.
    pub fn simulation(message: impl Into<String>) -> Self {
        Self::Simulation { message: message.into(), time_s: None, component: None }
    }

    /// The same error with `prefix: ` before its message (e.g. the file it came from).
    #[must_use]
    pub fn prefixed(self, prefix: &str) -> Self {
        match self {
            Self::Scenario { message, culprit } => {
                Self::Scenario { message: format!("{prefix}: {message}"), culprit }
            }
            Self::Simulation { message, time_s, component } => {
                Self::Simulation { message: format!("{prefix}: {message}"), time_s, component }
            }
            Self::Interrupted(m) => Self::Interrupted(format!("{prefix}: {m}")),
            Self::Request(m) => Self::Request(format!("{prefix}: {m}")),
        }
    }

    /// The exception class name followed by the message, for a sweep's `error` array.
    pub fn describe(&self) -> String {
        match self {
            Self::Scenario { message, .. } => format!("ScenarioError: {message}"),
            Self::Simulation { message, .. } => format!("SimulationError: {message}"),
            Self::Interrupted(m) => format!("KeyboardInterrupt: {m}"),
            Self::Request(m) => format!("ValueError: {m}"),
        }
    }
}

/// Sets the class attributes `names` to `None` on the exception classes, so that every
/// instance has them (each raise sets the ones it knows) and the stubs can declare them.
pub fn add_attributes(py: Python<'_>) -> PyResult<()> {
    for name in ["field", "value", "allowed"] {
        py.get_type::<ScenarioError>().setattr(name, py.None())?;
    }
    for name in ["time_s", "component"] {
        py.get_type::<SimulationError>().setattr(name, py.None())?;
    }
    Ok(())
}

impl From<RunError> for PyErr {
    fn from(e: RunError) -> Self {
        Python::attach(|py| {
            let err = match &e {
                RunError::Scenario { message, .. } => ScenarioError::new_err(message.clone()),
                RunError::Simulation { message, .. } => SimulationError::new_err(message.clone()),
                RunError::Interrupted(m) => return PyKeyboardInterrupt::new_err(m.clone()),
                RunError::Request(m) => return PyValueError::new_err(m.clone()),
            };
            let value = err.value(py);
            // Setting an attribute on a fresh exception instance cannot fail; if it did, the
            // exception is still raised with its message.
            let _ = match e {
                RunError::Scenario { culprit, .. } => value
                    .setattr("field", culprit.field)
                    .and_then(|()| value.setattr("value", culprit.value))
                    .and_then(|()| value.setattr("allowed", culprit.allowed)),
                RunError::Simulation { time_s, component, .. } => {
                    value.setattr("time_s", time_s).and_then(|()| value.setattr("component", component))
                }
                RunError::Interrupted(_) | RunError::Request(_) => Ok(()),
            };
            err
        })
    }
}

impl From<CoreScenarioError> for RunError {
    fn from(e: CoreScenarioError) -> Self {
        let message = e.to_string();
        let culprit = match e {
            CoreScenarioError::Parameter(p) => {
                Culprit { field: Some(p.field), value: Some(p.value), allowed: Some(p.allowed) }
            }
            CoreScenarioError::Json { field, .. } | CoreScenarioError::Renamed { field, .. } => {
                Culprit { field: (!field.is_empty()).then_some(field), ..Culprit::default() }
            }
            CoreScenarioError::Shape { field, found } => Culprit {
                field: (!field.is_empty()).then_some(field),
                value: Some(found.to_owned()),
                allowed: Some("a JSON object with named fields".to_owned()),
            },
        };
        Self::Scenario { message, culprit }
    }
}

impl From<ParameterError> for RunError {
    fn from(e: ParameterError) -> Self {
        CoreScenarioError::Parameter(e).into()
    }
}

impl From<CoreSimulationError> for RunError {
    fn from(e: CoreSimulationError) -> Self {
        match e {
            CoreSimulationError::Scenario(s) => s.into(),
            e @ CoreSimulationError::Interrupted { .. } => Self::Interrupted(e.to_string()),
            e @ CoreSimulationError::Request { .. } => Self::Request(e.to_string()),
            CoreSimulationError::Integration { time_s, ref component, .. } => {
                let component = Some(component.clone());
                Self::Simulation { message: e.to_string(), time_s: Some(time_s), component }
            }
        }
    }
}
