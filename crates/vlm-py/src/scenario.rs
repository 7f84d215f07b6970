//! `vlm.Scenario`: an immutable wrapper of `vlm_core::scenario::Scenario`, and the dotted-path
//! overrides that [`crate::sweep`] shares.
//!
//! # Overrides
//! An override is a dotted path into the scenario's JSON document (`Scenario.to_json()`) and
//! a new value: `thruster.vaporization.a_t_m3_k`, `valve.turns`, `commands[0].thrust_n[1]`
//! (or `commands.0.thrust_n.1`). The overrides are applied to the JSON value, which is then
//! parsed and validated like a scenario file, so every check of `Scenario::from_json`
//! applies.
//!
//! The linearisation coefficients are either Taylor coefficients at a pressure
//! (`thruster.linearization = {"taylor": {"p_s_pa": 3e5}}`, the default) or explicit
//! (`{"explicit": {"alpha1": ..., "beta1": ..., "alpha2": ..., "beta2": ...}}`). The paths
//! `thruster.alpha1`, `thruster.beta1`, `thruster.alpha2`, `thruster.beta2` (short aliases)
//! and `thruster.linearization.explicit.<name>` set one coefficient: if the scenario's
//! linearisation is still a Taylor one, it is first switched to explicit coefficients equal
//! to the Taylor values (after the other overrides, so a `p_s_pa` override is honoured), and
//! the coefficients not overridden keep those values.

use std::path::PathBuf;

use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyTypeError, PyValueError,
};
use pyo3::prelude::*;
use pyo3::types::{PyMapping, PyString, PyTuple};
use serde_json::Value;
use vlm_core::scenario::{Scenario, builtin};
use vlm_core::system::CheckedScenario;
use vlm_core::thruster::ThrusterParams;

use crate::errors::RunError;
use crate::json::{self, Step};

/// The four coefficient names of an explicit linearisation.
const COEFFICIENTS: [&str; 4] = ["alpha1", "beta1", "alpha2", "beta2"];

/// One override, ready to apply.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// The path as the user wrote it (for messages).
    pub path: String,
    /// The canonical path (aliases resolved).
    pub steps: Vec<Step>,
    /// Whether it sets an explicit linearisation coefficient.
    pub linearization: bool,
    /// For `thrusters.<i>.<valve|thruster|heater_drive>.<field...>`: the path of the shared
    /// parameter it overrides (`<valve|thruster|heater_drive>.<field...>`). The override
    /// objects hold only what differs, so the field is created there when set and read
    /// from the shared parameter until it is.
    pub shared: Option<Vec<Step>>,
}

/// The shared-parameter path of a per-thruster override path, if it is one.
fn shared_path(steps: &[Step]) -> Option<Vec<Step>> {
    match steps {
        [Step::Key(t), Step::Index(_), Step::Key(group), rest @ ..]
            if t == "thrusters"
                && !rest.is_empty()
                && matches!(group.as_str(), "valve" | "thruster" | "heater_drive") =>
        {
            Some(steps[2..].to_vec())
        }
        _ => None,
    }
}

impl Override {
    /// Parses a path, resolving the `thruster.alpha1`-style aliases.
    pub fn parse(path: &str) -> Result<Self, RunError> {
        let mut steps = json::parse_path(path)?;
        let key = |s: &Step, k: &str| matches!(s, Step::Key(x) if x == k);
        if steps.len() == 2 && key(&steps[0], "thruster") && COEFFICIENTS.iter().any(|c| key(&steps[1], c)) {
            let coefficient = steps.pop().unwrap_or(Step::Index(0));
            steps.push(Step::Key("linearization".to_owned()));
            steps.push(Step::Key("explicit".to_owned()));
            steps.push(coefficient);
        }
        let linearization = steps.len() >= 3
            && key(&steps[0], "thruster")
            && key(&steps[1], "linearization")
            && key(&steps[2], "explicit");
        if linearization && (steps.len() != 4 || !COEFFICIENTS.iter().any(|c| key(&steps[3], c))) {
            return Err(RunError::scenario_field(
                path,
                format!(
                    "unknown path '{path}': an explicit linearisation has the fields {}",
                    COEFFICIENTS.join(", ")
                ),
            ));
        }
        let shared = shared_path(&steps);
        Ok(Self { path: path.to_owned(), steps, linearization, shared })
    }

    /// Checks that the path exists in `base` (a scenario's JSON value).
    pub fn check(&self, base: &Value) -> Result<(), RunError> {
        if self.linearization {
            // Exists once the linearisation is explicit (checked in `parse`).
            return json::get(base, &self.path, &self.steps[..2]).map(|_| ());
        }
        if let Some(shared) = &self.shared {
            // The thruster must exist, and the field must be one of the shared parameter's.
            json::get(base, &self.path, &self.steps[..2])?;
            return json::get(base, &self.path, shared).map(|_| ());
        }
        json::get(base, &self.path, &self.steps).map(|_| ())
    }

    /// The value at this path in `doc`: a per-thruster override not set falls back to the
    /// shared parameter.
    pub fn value<'a>(&self, doc: &'a Value) -> Result<&'a Value, RunError> {
        if let Some(shared) = &self.shared
            && json::get(doc, &self.path, &self.steps).is_err()
        {
            json::get(doc, &self.path, &self.steps[..2])?;
            return json::get(doc, &self.path, shared);
        }
        json::get(doc, &self.path, &self.steps)
    }

    /// Sets this path in `doc` to `value` (creating the per-thruster override's fields).
    pub fn set(&self, doc: &mut Value, value: Value) -> Result<(), RunError> {
        if self.shared.is_some() {
            return json::set_creating(doc, &self.path, &self.steps, 3, value);
        }
        json::set(doc, &self.path, &self.steps, value)
    }
}

/// Applies `(override, value)` pairs to `base` (a scenario's JSON value), then parses and
/// validates the result.
pub fn apply(base: &Value, overrides: &[(&Override, &Value)]) -> Result<Scenario, RunError> {
    let mut doc = base.clone();
    for (o, v) in overrides.iter().filter(|(o, _)| !o.linearization) {
        o.set(&mut doc, (*v).clone())?;
    }
    if overrides.iter().any(|(o, _)| o.linearization) {
        make_linearization_explicit(&mut doc)?;
        for (o, v) in overrides.iter().filter(|(o, _)| o.linearization) {
            json::set(&mut doc, &o.path, &o.steps, (*v).clone())?;
        }
    }
    parse_value(&doc)
}

/// Replaces a Taylor linearisation in `doc` by explicit coefficients of the same values.
fn make_linearization_explicit(doc: &mut Value) -> Result<(), RunError> {
    let Some(thruster) = doc.get("thruster") else {
        return Err(RunError::scenario_field("thruster", "unknown path 'thruster'"));
    };
    if thruster.get("linearization").and_then(|l| l.get("explicit")).is_some() {
        return Ok(());
    }
    // The document must be valid before the Taylor point's coefficients are taken: an
    // out-of-range `p_s_pa` would otherwise leave absurd explicit coefficients behind and
    // vanish with the Taylor form, unchecked.
    parse_value(doc)?;
    let params: ThrusterParams = serde_path_to_error::deserialize(thruster.clone()).map_err(|e| {
        RunError::scenario_field(
            &format!("thruster.{}", e.path()),
            format!("thruster.{}: {}", e.path(), e.inner()),
        )
    })?;
    let lin = params.linearization_coefficients();
    let explicit = serde_json::json!({"explicit": {
        "alpha1": lin.alpha1, "beta1": lin.beta1, "alpha2": lin.alpha2, "beta2": lin.beta2,
    }});
    let steps = [Step::Key("thruster".to_owned()), Step::Key("linearization".to_owned())];
    json::set(doc, "thruster.linearization", &steps, explicit)
}

/// Parses and validates a scenario's JSON value ([`Scenario::from_value`]), and checks it
/// for a run ([`CheckedScenario::new`]: the allocation suits the layout), so that a Python
/// `Scenario` is one that runs.
pub fn parse_value(doc: &Value) -> Result<Scenario, RunError> {
    let scenario = Scenario::from_value(doc).map_err(RunError::from)?;
    Ok(CheckedScenario::new(scenario).map_err(RunError::from)?.into_scenario())
}

/// Parses and validates a scenario document ([`Scenario::from_json`]: field paths, line and
/// column, arrays refused where objects belong), and checks it for a run as
/// [`parse_value`] does.
pub fn parse_text(text: &str) -> Result<Scenario, RunError> {
    let scenario = Scenario::from_json(text).map_err(RunError::from)?;
    Ok(CheckedScenario::new(scenario).map_err(RunError::from)?.into_scenario())
}

/// The scenario as a JSON value with every field, also those `to_json` leaves out at their
/// default (`body`), so that `get` and `with_overrides` reach them.
pub fn to_value(scenario: &Scenario) -> Value {
    let mut value = serde_json::to_value(scenario).unwrap_or(Value::Null);
    if let Value::Object(map) = &mut value
        && !map.contains_key("body")
    {
        let body = serde_json::to_value(scenario.body).unwrap_or(Value::Null);
        map.insert("body".to_owned(), body);
    }
    value
}

/// Reads the `(path, value)` pairs of an overrides mapping.
pub fn mapping_items<'py>(overrides: &Bound<'py, PyAny>) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
    let Ok(mapping) = overrides.cast::<PyMapping>() else {
        return Err(PyTypeError::new_err(format!(
            "overrides: expected a mapping of dotted paths to values, got {}",
            json::type_name(overrides)
        )));
    };
    let mut out = Vec::new();
    for item in mapping.items()?.iter() {
        let pair = item.cast_into::<PyTuple>()?;
        let key = pair.get_item(0)?;
        let Ok(path) = key.cast::<PyString>() else {
            return Err(PyTypeError::new_err(format!(
                "overrides: keys must be str (dotted paths), got {}",
                json::type_name(&key)
            )));
        };
        out.push((path.to_str()?.to_owned(), pair.get_item(1)?));
    }
    Ok(out)
}

/// A simulation scenario: the paper's by default, or parsed from JSON.
///
/// Immutable: `with_overrides` returns a new scenario. Two scenarios are equal when every
/// field is.
#[pyclass(name = "Scenario", module = "vlm._vlm", frozen)]
#[derive(Debug, Clone)]
pub struct PyScenario {
    /// The scenario (validated).
    pub inner: Scenario,
}

#[pymethods]
impl PyScenario {
    /// The paper's scenario (Section V, Table III): 600 s, a thrust sequence to 180 s, then
    /// attitude commands.
    #[staticmethod]
    fn paper() -> Self {
        Self { inner: Scenario::paper() }
    }

    /// A scenario shipped with vlm (the repository's `scenarios/<name>.json`, built into the
    /// module): `Scenario.builtin("paper_energy")`. `Scenario.builtin_names()` lists them;
    /// another name raises `ValueError` listing them.
    #[staticmethod]
    fn builtin(name: &str) -> PyResult<Self> {
        match Scenario::builtin(name) {
            Some(parsed) => Ok(Self { inner: parsed.map_err(|e| RunError::from(e).prefixed(name))? }),
            None => Err(PyValueError::new_err(format!(
                "name = '{name}': not a built-in scenario; the built-in scenarios are {}",
                builtin::names().collect::<Vec<_>>().join(", ")
            ))),
        }
    }

    /// The names of the built-in scenarios (see `builtin`), in alphabetical order.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        builtin::names().collect()
    }

    /// Parses and validates a scenario document; fields left out take the paper's values.
    ///
    /// Raises `ScenarioError` naming the line, column and field path of a malformed
    /// document or unknown field, or the field path and value of a value out of range.
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        let text = text.to_owned();
        Ok(Self { inner: py.detach(move || parse_text(&text))? })
    }

    /// Reads and parses a scenario file (see `from_json`). A file that cannot be read raises
    /// `OSError` (`FileNotFoundError`, ...); a bad document raises `ScenarioError` naming
    /// the file.
    #[staticmethod]
    #[allow(clippy::needless_pass_by_value)] // pyo3 extracts an owned path (str or os.PathLike)
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(&path).map_err(|e| {
            let args = (e.raw_os_error().unwrap_or(0), e.to_string(), shown.clone());
            match e.kind() {
                std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(args),
                std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(args),
                std::io::ErrorKind::IsADirectory => PyIsADirectoryError::new_err(args),
                _ => PyOSError::new_err(args),
            }
        })?;
        let inner = parse_text(&text).map_err(|e| e.prefixed(&shown))?;
        Ok(Self { inner })
    }

    /// The scenario as pretty-printed JSON, every field filled in. `Scenario.from_json`
    /// of it gives an equal scenario.
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// A new scenario with the values at the given dotted paths replaced, e.g.
    /// `{"valve.turns": 1100, "thruster.vaporization.rate_1_s": 80.0}`.
    ///
    /// Paths are into the JSON document of `to_json()`; list elements as `commands[0]` or
    /// `commands.0`. `thruster.alpha1`, `thruster.beta1`, `thruster.alpha2` and
    /// `thruster.beta2` set one linearisation coefficient: a Taylor linearisation is first
    /// replaced by explicit coefficients of the same values, so the other three keep them.
    ///
    /// Raises `ScenarioError` for an unknown path (naming the fields that exist there) or a
    /// bad value (naming the path and the value), `TypeError` for a value that is not
    /// JSON-like.
    fn with_overrides(&self, overrides: &Bound<'_, PyAny>) -> PyResult<Self> {
        let base = to_value(&self.inner);
        let mut parsed = Vec::new();
        for (path, value) in mapping_items(overrides)? {
            let o = Override::parse(&path)?;
            o.check(&base)?;
            let v = json::to_json(&path, &value)??;
            parsed.push((o, v));
        }
        let pairs: Vec<(&Override, &Value)> = parsed.iter().map(|(o, v)| (o, v)).collect();
        Ok(Self { inner: apply(&base, &pairs)? })
    }

    /// The value at a dotted path (as `with_overrides` takes them), as Python data.
    /// `thruster.alpha1` etc. give the coefficient in use (the Taylor value by default).
    fn get<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
        let o = Override::parse(path)?;
        let mut doc = to_value(&self.inner);
        if o.linearization {
            make_linearization_explicit(&mut doc)?;
        }
        json::to_python(py, o.value(&doc)?)
    }

    /// Values that are valid but will give wrong results, one message each (naming the
    /// field, the value and the value that would not), e.g. an RK4 step beyond the method's
    /// stability limit. `simulate` issues each as a `UserWarning`; `sweep` returns them in its
    /// `warning` array.
    fn warnings(&self) -> PyResult<Vec<String>> {
        let checked = CheckedScenario::new(self.inner.clone()).map_err(RunError::from)?;
        Ok(checked.warnings().iter().map(ToString::to_string).collect())
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Simulated duration, s.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.inner.duration_s
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<Self>().is_ok_and(|o| o.get().inner == self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, duration_s={}, commands={})",
            self.inner.name,
            self.inner.duration_s,
            self.inner.commands.len()
        )
    }

    /// Pickling: a scenario is rebuilt from its JSON.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let from_json = py.get_type::<Self>().getattr("from_json")?;
        Ok((from_json, (self.inner.to_json(),)))
    }
}
