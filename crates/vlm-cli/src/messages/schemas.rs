//! The JSON Schemas of the log: the `vlm.*` ones generated from the serde value of a default
//! message, so they always describe exactly the fields written, each field with its
//! description ([`describe`]); the Foxglove ones from [`super::foxglove`].

use serde::Serialize;
use serde_json::{Map, Value, json};

use super::DIALECT;
use super::foxglove::{frame_transform_schema, log_schema};
use super::payloads::{AttitudeMsg, ControlMsg, TankMsg, ThrusterMsg, TotalsMsg, ValveMsg};

/// Description of a field, by name (units are in the names too).
pub fn describe(field: &str) -> Option<&'static str> {
    Some(match field {
        "time_s" => "Simulated time since the start of the run, s",
        "pressure_pa" => "Tank pressure (N2 blanket, isothermal, eq. 36), Pa",
        "propellant_kg" => "Liquid propellant left in the tank, kg",
        "thrust_n" => "Thrust, eq. (1), N",
        "thrust_command_n" => "Thrust reference of the valve loop (PI, eq. 38), N",
        "valve_mass_flow_kg_s" => "Liquid mass flow through the valve into the chamber, eq. (35), kg/s",
        "vaporization_kg_s" => "Vaporisation rate in the chamber, eq. (18), kg/s",
        "nozzle_mass_flow_kg_s" => "Mass flow through the nozzle, eq. (15), kg/s",
        "specific_impulse_s" => "Instantaneous specific impulse F / (m3 g0), s",
        "chamber_pressure_pa" => "Chamber pressure, Pa",
        "chamber_temperature_k" => "Chamber gas temperature, K",
        "chip_temperature_k" => "Chip (heater) temperature, eq. (23), K",
        "heater_power_w" => "Heater power, W",
        "heater_resistance_ohm" => "Heater resistance, eq. (24), Ohm",
        "vapour_volume_m3" => "Vapour volume in the chamber, m^3",
        "chamber_liquid_kg" => "Liquid mass in the chamber, kg",
        "chamber_vapour_kg" => "Vapour mass in the chamber, kg",
        "mass_flow_kg_s" => "Liquid mass flow through the valve, eq. (35), kg/s",
        "voltage_v" => "Coil voltage at this instant, V",
        "duty" => "PWM duty of the current period, in [0, 1]",
        "current_a" => "Coil current, A",
        "plunger_position_m" => "Plunger position from the seat, m",
        "plunger_velocity_m_s" => "Plunger velocity, m/s",
        "magnetic_force_n" => "Magnetic force on the plunger, N",
        "quaternion" => "Attitude quaternion [w, x, y, z], body to inertial",
        "rate_rad_s" => "Body rate [x, y, z] in body axes, rad/s",
        "euler_deg" => "ZYX Euler angles [roll, pitch, yaw], deg",
        "target_quaternion" => {
            "Commanded attitude quaternion [w, x, y, z] (identity when attitude control is off)"
        }
        "target_euler_deg" => "Commanded ZYX Euler angles [roll, pitch, yaw], deg",
        "error_deg" => "Angle between the attitude and the commanded attitude, deg",
        "torque_n_m" => "Torque of the four thrusters in body axes, eq. (9), N m",
        "torque_command_n_m" => {
            "Torque commanded by the attitude PD law (37) in body axes (zero when off), N m"
        }
        "total_thrust_n" => "Sum of the four thrusts, N",
        "total_impulse_n_s" => "Impulse of the four thrusters so far, N s",
        "propellant_expelled_kg" => "Propellant expelled through the nozzles so far, kg",
        "mean_specific_impulse_s" => "Specific impulse of the run so far, eq. (7), s",
        "coil_power_w" => "Electrical power into the valve coil, V i, W",
        "total_electrical_power_w" => "Electrical power of every heater and valve coil at this instant, W",
        _ => return None,
    })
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

/// The JSON Schema of message type `T`, generated from its default value.
fn generated<T: Serialize + Default>(title: &str, description: &str) -> Value {
    generated_from(&T::default(), title, description)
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
    SchemaDef { name: "vlm.Tank", schema: generated::<TankMsg>("vlm.Tank", "The shared propellant tank") }
}

/// Schema of `/thruster/<c>`.
pub fn thruster_schema() -> SchemaDef {
    SchemaDef {
        name: "vlm.Thruster",
        schema: generated::<ThrusterMsg>(
            "vlm.Thruster",
            "One thruster: thrust, mass flows, chamber and heater state",
        ),
    }
}

/// Schema of `/valve/<c>`.
pub fn valve_schema() -> SchemaDef {
    SchemaDef {
        name: "vlm.Valve",
        schema: generated::<ValveMsg>(
            "vlm.Valve",
            "One solenoid microvalve: drive, coil, plunger and liquid flow",
        ),
    }
}

/// Schema of `/attitude`.
pub fn attitude_schema() -> SchemaDef {
    SchemaDef {
        name: "vlm.Attitude",
        schema: generated::<AttitudeMsg>(
            "vlm.Attitude",
            "Spacecraft attitude, rate, commanded attitude and error",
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
        schema: generated::<TotalsMsg>(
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
