//! The JSON Schemas of the log: the `vlm.*` ones generated from the serde value of a default
//! message, so they always describe exactly the fields written, each field with its
//! description ([`describe`], from the core's one definition of a sample); the Foxglove ones from [`super::foxglove`].

use serde::Serialize;
use serde_json::{Map, Value, json};

use super::DIALECT;
use super::foxglove::{frame_transform_schema, log_schema};
use super::payloads::{ControlMsg, Stamped};
use vlm_core::system::{AttitudeSample, SamplePart, TankSample, ThrusterSample, TotalsSample, ValveSample};

/// Description of a field, by name: the log's time stamp, or a sample field (its doc in
/// vlm-core's `system::sample`, the one place the fields are documented).
pub fn describe(field: &str) -> Option<String> {
    match field {
        "time_s" => Some("Simulated time since the start of the run, s.".to_owned()),
        _ => vlm_core::system::sample::describe(field),
    }
}

/// A JSON Schema describing `value`'s shape (objects with all their fields required and no
/// others, fixed-length arrays, numbers, integers, booleans, strings).
fn schema_of_value(value: &Value, field: Option<&str>) -> Value {
    let mut schema = match value {
        Value::Object(m) => {
            let mut props = Map::new();
            for (k, v) in m {
                props.insert(k.clone(), schema_of_value(v, Some(k)));
            }
            json!({
                "type": "object",
                "properties": props,
                "required": m.keys().collect::<Vec<_>>(),
                "additionalProperties": false,
            })
        }
        Value::Array(a) => {
            let items = a.first().map_or_else(|| json!({}), |v| schema_of_value(v, None));
            json!({"type": "array", "items": items, "minItems": a.len(), "maxItems": a.len()})
        }
        Value::Number(n) if n.is_f64() => json!({"type": "number"}),
        Value::Number(n) if n.is_u64() => json!({"type": "integer", "minimum": 0}),
        Value::Number(_) => json!({"type": "integer"}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Null => json!({"type": "null"}),
    };
    if let (Some(d), Value::Object(m)) = (field.and_then(describe), &mut schema) {
        m.insert("description".to_owned(), Value::from(d));
    }
    schema
}

/// The JSON Schema of the message of sample part `P`, generated from its default value.
fn generated<P: SamplePart>(title: &str, description: &str) -> Value {
    generated_from(&Stamped { time_s: 0.0, part: &P::default() }, title, description)
}

/// [`generated`] from an example message (arrays take its lengths).
fn generated_from<T: Serialize>(example: &T, title: &str, description: &str) -> Value {
    let value = serde_json::to_value(example).unwrap_or(Value::Null);
    let mut schema = schema_of_value(&value, None);
    if let Value::Object(m) = &mut schema {
        m.insert("$schema".to_owned(), Value::from(DIALECT));
        m.insert("title".to_owned(), Value::from(title));
        m.insert("description".to_owned(), Value::from(description));
    }
    schema
}

/// One schema of the log: its name and JSON Schema text.
#[derive(Debug, Clone)]
pub struct SchemaDef {
    /// Schema name (`vlm.Tank`, `foxglove.Log`, ...).
    pub name: &'static str,
    /// The JSON Schema.
    pub schema: Value,
}

/// Schema of `/tank`.
pub fn tank_schema() -> SchemaDef {
    SchemaDef { name: "vlm.Tank", schema: generated::<TankSample>("vlm.Tank", "The shared propellant tank") }
}

/// Schema of `/thruster/<c>`.
pub fn thruster_schema() -> SchemaDef {
    SchemaDef {
        name: "vlm.Thruster",
        schema: generated::<ThrusterSample>(
            "vlm.Thruster",
            "One thruster: thrust, mass flows, chamber and heater state",
        ),
    }
}

/// Schema of `/valve/<c>`.
pub fn valve_schema() -> SchemaDef {
    SchemaDef {
        name: "vlm.Valve",
        schema: generated::<ValveSample>(
            "vlm.Valve",
            "One solenoid microvalve: drive, coil, plunger and liquid flow",
        ),
    }
}

/// Schema of `/attitude`.
pub fn attitude_schema() -> SchemaDef {
    SchemaDef {
        name: "vlm.Attitude",
        schema: generated::<AttitudeSample>(
            "vlm.Attitude",
            "Spacecraft attitude, rate, commanded attitude, error and torques",
        ),
    }
}

/// Schema of `/control`.
pub fn control_schema(thrusters: usize) -> SchemaDef {
    let example = ControlMsg { thrust_command_n: vec![0.0; thrusters], ..ControlMsg::default() };
    SchemaDef {
        name: "vlm.Control",
        schema: generated_from(
            &example,
            "vlm.Control",
            "Controller outputs: torque command and thrust references (the duties are on /valve)",
        ),
    }
}

/// Schema of `/totals`.
pub fn totals_schema() -> SchemaDef {
    SchemaDef {
        name: "vlm.Totals",
        schema: generated::<TotalsSample>(
            "vlm.Totals",
            "Propulsion totals: thrust, impulse, propellant, specific impulse",
        ),
    }
}

/// Schema of `/tf`.
pub fn tf_schema() -> SchemaDef {
    SchemaDef { name: "foxglove.FrameTransform", schema: frame_transform_schema() }
}

/// Schema of `/log`.
pub fn log_schema_def() -> SchemaDef {
    SchemaDef { name: "foxglove.Log", schema: log_schema() }
}
