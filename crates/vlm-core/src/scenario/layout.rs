//! The thruster layout of a scenario: a list of thrusters, each with where it sits and
//! points and optional overrides of the shared valve, thruster and heater-drive parameters.
//!
//! # Overrides (deep merge)
//!
//! `thrusters[i].valve`, `.thruster` and `.heater_drive` hold only what differs from the
//! scenario's shared `valve`, `thruster` and `heater_drive`: the override is merged onto the
//! shared value's JSON, object by object (a nested object such as `thruster.heater` merges
//! field by field too), and the result is read and validated like the shared value, with
//! errors naming `thrusters[i]....`. Two exceptions, because a merge would mix two variants:
//! - an object whose `mode` differs from the shared one (the heater drive's variants)
//!   replaces it;
//! - an object with a single key that the shared object lacks (an externally tagged enum
//!   such as `thruster.linearization`, `{"taylor": {...}}` against `{"secant": {...}}`)
//!   replaces it.
//!
//! Every thruster draws from the one tank, and every valve runs on the one PWM clock
//! (`valve.pwm_frequency_hz` cannot be overridden), so the system keeps one period grid.

use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::attitude::ThrusterGeometry;
use crate::control::HeaterDrive;
use crate::thruster::ThrusterParams;
use crate::validate::ParameterError;
use crate::valve::ValveParams;

/// One thruster of the layout.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ThrusterSpec {
    /// Thrust application point relative to the centre of mass, body axes, m.
    pub position_m: [f64; 3],
    /// Direction of the force on the spacecraft (opposite to the exhaust), body axes; any
    /// non-zero length (normalised where used).
    pub direction: [f64; 3],
    /// Thrust limit of the allocation for this thruster, N (default:
    /// `attitude_control.max_thrust_n`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_thrust_n: Option<f64>,
    /// Overrides of the shared `valve` (only the fields that differ).
    #[serde(default)]
    #[schemars(with = "Map<String, Value>")]
    pub valve: Map<String, Value>,
    /// Overrides of the shared `thruster` (only the fields that differ; nested objects merge).
    #[serde(default)]
    #[schemars(with = "Map<String, Value>")]
    pub thruster: Map<String, Value>,
    /// Overrides of the shared `heater_drive` (a different `mode` replaces it).
    #[serde(default)]
    #[schemars(with = "Map<String, Value>")]
    pub heater_drive: Map<String, Value>,
}

impl ThrusterSpec {
    /// A thruster with the shared parameters.
    pub fn at(position_m: [f64; 3], direction: [f64; 3]) -> Self {
        Self {
            position_m,
            direction,
            max_thrust_n: None,
            valve: Map::new(),
            thruster: Map::new(),
            heater_drive: Map::new(),
        }
    }

    /// Position as a vector, m.
    pub fn position(&self) -> Vector3<f64> {
        Vector3::from(self.position_m)
    }

    /// Direction as a vector (as written, not normalised).
    pub fn direction_vector(&self) -> Vector3<f64> {
        Vector3::from(self.direction)
    }
}

/// The paper's four thrusters ([`ThrusterGeometry::default`], Fig. 2 reconstructed).
pub fn paper_thrusters() -> Vec<ThrusterSpec> {
    let g = ThrusterGeometry::default();
    (0..4)
        .map(|i| {
            let d = g.position_m[i];
            let e = g.direction[i];
            ThrusterSpec::at([d[0], d[1], d[2]], [e[0], e[1], e[2]])
        })
        .collect()
}

/// One thruster's parameters after its overrides are merged onto the shared ones.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedThruster {
    /// The valve.
    pub valve: ValveParams,
    /// The thruster.
    pub thruster: ThrusterParams,
    /// The heater drive.
    pub heater_drive: HeaterDrive,
}

/// Merges `over` onto `base` (module docs).
pub fn merge(base: &mut Value, over: &Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            let tag_differs = matches!((b.get("mode"), o.get("mode")), (Some(x), Some(y)) if x != y);
            let other_variant = o.len() == 1 && b.len() == 1 && o.keys().next() != b.keys().next();
            if tag_differs || other_variant {
                b.clone_from(o);
                return;
            }
            for (k, v) in o {
                match b.get_mut(k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        (b, o) => b.clone_from(o),
    }
}

/// What went wrong resolving a thruster's overrides: the field path and serde's message.
#[derive(Debug, Clone, PartialEq)]
pub struct OverrideError {
    /// Dotted path of the field, from `thrusters[i]`.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

fn resolve_one<T: Clone + Serialize + for<'de> Deserialize<'de>>(
    shared: &T,
    over: &Map<String, Value>,
    prefix: &str,
) -> Result<T, OverrideError> {
    if over.is_empty() {
        return Ok(shared.clone());
    }
    let mut v = serde_json::to_value(shared)
        .map_err(|e| OverrideError { field: prefix.to_owned(), message: e.to_string() })?;
    merge(&mut v, &Value::Object(over.clone()));
    serde_path_to_error::deserialize(&v).map_err(|e| {
        let inner = e.path().to_string();
        let field =
            if inner == "." || inner.is_empty() { prefix.to_owned() } else { format!("{prefix}.{inner}") };
        OverrideError { field, message: e.inner().to_string() }
    })
}

/// Resolves thruster `i` of `spec` against the shared parameters.
///
/// # Errors
/// An [`OverrideError`] naming the field under `thrusters[i]` that does not read (an unknown
/// field, a wrong type), or a [`ParameterError`] for the PWM frequency, which all valves
/// share.
pub fn resolve(
    i: usize,
    spec: &ThrusterSpec,
    valve: &ValveParams,
    thruster: &ThrusterParams,
    heater_drive: &HeaterDrive,
) -> Result<ResolvedThruster, ResolveError> {
    let prefix = format!("thrusters[{i}]");
    if let Some(f) = spec.valve.get("pwm_frequency_hz") {
        return Err(ResolveError::Parameter(ParameterError::new(
            format!("{prefix}.valve.pwm_frequency_hz"),
            f,
            format!(
                "not overridden per thruster: every valve runs on one PWM clock, set \
                 valve.pwm_frequency_hz (now {} Hz)",
                valve.pwm_frequency_hz
            ),
        )));
    }
    Ok(ResolvedThruster {
        valve: resolve_one(valve, &spec.valve, &format!("{prefix}.valve")).map_err(ResolveError::Override)?,
        thruster: resolve_one(thruster, &spec.thruster, &format!("{prefix}.thruster"))
            .map_err(ResolveError::Override)?,
        heater_drive: resolve_one(heater_drive, &spec.heater_drive, &format!("{prefix}.heater_drive"))
            .map_err(ResolveError::Override)?,
    })
}

/// Why a thruster's parameters do not resolve.
#[derive(Debug, Clone, PartialEq)]
pub enum ResolveError {
    /// An override that does not read.
    Override(OverrideError),
    /// A value out of range.
    Parameter(ParameterError),
}

/// The rewrite of a scenario written before thruster lists: `geometry` with four positions
/// and four directions becomes `thrusters`, one entry per thruster. `None` if `geometry`
/// does not have that shape.
pub fn rewrite_geometry(geometry: &Value) -> Option<String> {
    let pos = geometry.get("position_m")?.as_array()?;
    let dir = geometry.get("direction")?.as_array()?;
    let fmt = |v: &Value| serde_json::to_string(v).unwrap_or_default();
    let entries: Vec<String> = pos
        .iter()
        .zip(dir)
        .map(|(p, d)| format!("    {{\"position_m\": {}, \"direction\": {}}}", fmt(p), fmt(d)))
        .collect();
    Some(format!("\"thrusters\": [\n{}\n  ]", entries.join(",\n")))
}
