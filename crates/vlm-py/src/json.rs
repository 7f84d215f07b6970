//! Python objects <-> `serde_json::Value`, for scenario overrides and run summaries.

use std::fmt::Write as _;

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde_json::{Map, Number, Value};

use crate::errors::{Culprit, RunError};

/// A Python value as JSON: `None`, `bool`, `int`, `float` (finite), `str`, lists and tuples,
/// dicts with `str` keys, numpy scalars (anything with `__index__` or `__float__`) and numpy
/// arrays (through `tolist()`).
///
/// `what` names the value in error messages (e.g. the override path). A non-finite float is a
/// [`RunError::Scenario`] (JSON has no NaN); an unsupported type is a `TypeError`.
pub fn to_json(what: &str, obj: &Bound<'_, PyAny>) -> PyResult<Result<Value, RunError>> {
    if obj.is_none() {
        return Ok(Ok(Value::Null));
    }
    if let Ok(b) = obj.cast::<PyBool>() {
        return Ok(Ok(Value::Bool(b.is_true())));
    }
    if obj.is_instance_of::<PyInt>() {
        if let Ok(i) = obj.extract::<i64>() {
            return Ok(Ok(Value::from(i)));
        }
        if let Ok(u) = obj.extract::<u64>() {
            return Ok(Ok(Value::from(u)));
        }
        return Ok(Err(RunError::Scenario {
            message: format!("{what} = {obj}: an integer out of the 64-bit range"),
            culprit: Culprit {
                field: Some(what.to_owned()),
                value: Some(obj.to_string()),
                allowed: Some("an integer of 64 bits".to_owned()),
            },
        }));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(float_json(what, obj.extract::<f64>()?));
    }
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Ok(Value::String(s.to_str()?.to_owned())));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut map = Map::new();
        for (k, v) in d.iter() {
            let Ok(key) = k.cast::<PyString>() else {
                return Err(PyTypeError::new_err(format!(
                    "{what}: dict keys must be str, got {}",
                    type_name(&k)
                )));
            };
            let key = key.to_str()?.to_owned();
            match to_json(&format!("{what}.{key}"), &v)? {
                Ok(value) => map.insert(key, value),
                Err(e) => return Ok(Err(e)),
            };
        }
        return Ok(Ok(Value::Object(map)));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            match to_json(&format!("{what}[{i}]"), &item?)? {
                Ok(value) => items.push(value),
                Err(e) => return Ok(Err(e)),
            }
        }
        return Ok(Ok(Value::Array(items)));
    }
    // numpy arrays and scalars: `tolist()` gives Python lists and scalars.
    if obj.hasattr("dtype")? && obj.hasattr("tolist")? {
        let native = obj.call_method0("tolist")?;
        if !native.hasattr("dtype")? {
            return to_json(what, &native);
        }
    }
    if obj.hasattr("__index__")? {
        let i = obj.call_method0("__index__")?;
        if i.is_instance_of::<PyInt>() {
            return to_json(what, &i);
        }
    }
    if obj.hasattr("__float__")? {
        let f: f64 = obj.call_method0("__float__")?.extract()?;
        return Ok(float_json(what, f));
    }
    Err(PyTypeError::new_err(format!(
        "{what}: cannot use a value of type {} in a scenario (expected a number, bool, str, None, \
         list or dict)",
        type_name(obj)
    )))
}

fn float_json(what: &str, f: f64) -> Result<Value, RunError> {
    Number::from_f64(f).map(Value::Number).ok_or_else(|| RunError::Scenario {
        message: format!("{what} = {f}: must be a finite number (a scenario is JSON: no NaN or infinity)"),
        culprit: Culprit {
            field: Some(what.to_owned()),
            value: Some(f.to_string()),
            allowed: Some("a finite number".to_owned()),
        },
    })
}

/// The name of an object's type, for messages.
pub fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map_or_else(|_| "?".to_owned(), |n| n.to_string())
}

/// A JSON value as a Python object (`null` -> `None`, numbers -> `int` or `float`).
pub fn to_python<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(to_python(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (k, v) in map {
                dict.set_item(k, to_python(py, v)?)?;
            }
            dict.into_any()
        }
    })
}

/// One step of a path into a JSON document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// An object key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Parses a dotted path: `thruster.vaporization.a_t_m3_k`, `commands[0].thrust_n[1]` or
/// `commands.0.thrust_n.1`.
pub fn parse_path(path: &str) -> Result<Vec<Step>, RunError> {
    let bad = |why: &str| RunError::scenario_field(path, format!("invalid path '{path}': {why}"));
    if path.is_empty() {
        return Err(bad("empty"));
    }
    let mut steps = Vec::new();
    for part in path.split('.') {
        let (name, mut rest) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        if name.is_empty() && rest.is_empty() {
            return Err(bad("empty component"));
        }
        if !name.is_empty() {
            if name.bytes().all(|b| b.is_ascii_digit()) {
                steps.push(Step::Index(name.parse().map_err(|_| bad("index too large"))?));
            } else {
                steps.push(Step::Key(name.to_owned()));
            }
        }
        while !rest.is_empty() {
            let Some(close) = rest.find(']') else { return Err(bad("unclosed '['")) };
            let index =
                rest[1..close].parse::<usize>().map_err(|_| bad("index must be a non-negative integer"))?;
            steps.push(Step::Index(index));
            rest = &rest[close + 1..];
            if !rest.is_empty() && !rest.starts_with('[') {
                return Err(bad("text after ']'"));
            }
        }
    }
    Ok(steps)
}

/// Formats steps as a dotted path (indices in brackets).
pub fn format_path(steps: &[Step]) -> String {
    let mut s = String::new();
    for step in steps {
        match step {
            Step::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Step::Index(i) => {
                let _ = write!(s, "[{i}]");
            }
        }
    }
    s
}

/// The value at `steps`, or an error naming the first step that does not exist.
pub fn get<'a>(root: &'a Value, path: &str, steps: &[Step]) -> Result<&'a Value, RunError> {
    let mut v = root;
    for (depth, step) in steps.iter().enumerate() {
        v = child(v, path, &steps[..depth], step)?;
    }
    Ok(v)
}

/// Replaces the value at `steps` (which must exist).
pub fn set(root: &mut Value, path: &str, steps: &[Step], value: Value) -> Result<(), RunError> {
    let mut v = root;
    for (depth, step) in steps.iter().enumerate() {
        // Check first (immutably), then descend: the error names the parent's fields.
        child(v, path, &steps[..depth], step)?;
        v = match step {
            Step::Key(k) => v.get_mut(k.as_str()),
            Step::Index(i) => v.get_mut(*i),
        }
        .ok_or_else(|| RunError::scenario_field(path, format!("unknown path '{path}'")))?;
    }
    *v = value;
    Ok(())
}

/// Replaces the value at `steps`; the first `existing` steps must exist, and the objects
/// after them are created where missing (a per-thruster override holds only what differs).
pub fn set_creating(
    root: &mut Value,
    path: &str,
    steps: &[Step],
    existing: usize,
    value: Value,
) -> Result<(), RunError> {
    let mut v = root;
    for (depth, step) in steps.iter().enumerate() {
        if depth < existing {
            child(v, path, &steps[..depth], step)?;
        }
        v = match step {
            Step::Key(k) => {
                let Value::Object(map) = v else {
                    return Err(RunError::scenario_field(
                        path,
                        format!("unknown path '{path}': '{}' is not an object", format_path(&steps[..depth])),
                    ));
                };
                map.entry(k.clone()).or_insert_with(|| Value::Object(serde_json::Map::new()))
            }
            Step::Index(i) => {
                child(v, path, &steps[..depth], step)?;
                v.get_mut(*i)
                    .ok_or_else(|| RunError::scenario_field(path, format!("unknown path '{path}'")))?
            }
        };
    }
    *v = value;
    Ok(())
}

fn child<'a>(v: &'a Value, path: &str, parent: &[Step], step: &Step) -> Result<&'a Value, RunError> {
    let at = if parent.is_empty() { "the scenario".to_owned() } else { format!("'{}'", format_path(parent)) };
    match (v, step) {
        (Value::Object(map), Step::Key(k)) => map.get(k).ok_or_else(|| {
            let fields: Vec<&str> = map.keys().map(String::as_str).collect();
            RunError::scenario_field(
                path,
                format!("unknown path '{path}': {at} has no field '{k}' (its fields: {})", fields.join(", ")),
            )
        }),
        (Value::Array(items), Step::Index(i)) => items.get(*i).ok_or_else(|| {
            RunError::scenario_field(
                path,
                format!("unknown path '{path}': index {i} out of range ({at} has {} elements)", items.len()),
            )
        }),
        (Value::Object(_), Step::Index(i)) => Err(RunError::scenario_field(
            path,
            format!("unknown path '{path}': {at} is an object, not a list (index {i})"),
        )),
        (Value::Array(_), Step::Key(k)) => Err(RunError::scenario_field(
            path,
            format!("unknown path '{path}': {at} is a list, not an object (field '{k}')"),
        )),
        (leaf, step) => {
            let what = match step {
                Step::Key(k) => format!("field '{k}'"),
                Step::Index(i) => format!("index {i}"),
            };
            Err(RunError::scenario_field(
                path,
                format!("unknown path '{path}': {at} is the value {leaf}, it has no {what}"),
            ))
        }
    }
}
