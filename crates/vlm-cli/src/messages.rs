//! The log's message types (JSON-encoded) and their JSON Schemas.
//!
//! The `vlm.*` schemas are generated from the serde value of a default message, so they
//! always describe exactly the fields written; each field gets a description from
//! [`describe`]. The two Foxglove schemas are written out to match Foxglove's well-known
//! `foxglove.FrameTransform` and `foxglove.Log`.

use serde::Serialize;
use serde_json::{Map, Value, json};
use vlm_core::system::{ChannelSample, Sample};

/// JSON Schema dialect of every schema.
const DIALECT: &str = "https://json-schema.org/draft/2020-12/schema";

/// Significant digits of the logged floats. The integrator's relative tolerance is 1e-6
/// (1e-13 at the tightest the scenario allows): the digits dropped are below its error, and
/// the shorter numbers keep the paper scenario's log near 40 MB instead of 50 MB (full
/// precision: the run summary and the attached scenario).
pub const SIGNIFICANT_DIGITS: i32 = 12;

/// `v` rounded to [`SIGNIFICANT_DIGITS`] (the nearest double to the rounded decimal, so
/// that serde_json prints at most that many digits).
pub fn r(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = v.abs().log10().floor() as i32;
    let p = SIGNIFICANT_DIGITS - 1 - e;
    // 10^p is exact up to 10^22; beyond, through the decimal text.
    if !(-22..=22).contains(&p) {
        return format!("{v:.*e}", (SIGNIFICANT_DIGITS - 1) as usize).parse().unwrap_or(v);
    }
    let scale = 10f64.powi(p.abs());
    if p >= 0 { (v * scale).round() / scale } else { (v / scale).round() * scale }
}

fn ra<const N: usize>(a: [f64; N]) -> [f64; N] {
    a.map(r)
}

/// A Foxglove `Time`: whole seconds and nanoseconds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Time {
    /// Seconds.
    pub sec: u32,
    /// Nanoseconds, in `[0, 1e9)`.
    pub nsec: u32,
}

impl Time {
    /// From nanoseconds since the start of the run.
    pub fn from_ns(ns: u64) -> Self {
        Self { sec: u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX), nsec: (ns % 1_000_000_000) as u32 }
    }
}

/// `/tank`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct TankMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Tank pressure, Pa.
    pub pressure_pa: f64,
    /// Liquid propellant in the tank, kg.
    pub propellant_kg: f64,
}

/// `/thruster/<c>`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ThrusterMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Thrust, N.
    pub thrust_n: f64,
    /// Thrust reference of the valve loop, N.
    pub thrust_command_n: f64,
    /// Liquid flow into the chamber through the valve, kg/s.
    pub valve_mass_flow_kg_s: f64,
    /// Vaporisation rate, kg/s.
    pub vaporization_kg_s: f64,
    /// Nozzle mass flow, kg/s.
    pub nozzle_mass_flow_kg_s: f64,
    /// Instantaneous specific impulse, s.
    pub specific_impulse_s: f64,
    /// Chamber pressure, Pa.
    pub chamber_pressure_pa: f64,
    /// Chamber gas temperature, K.
    pub chamber_temperature_k: f64,
    /// Chip temperature, K.
    pub chip_temperature_k: f64,
    /// Heater power, W.
    pub heater_power_w: f64,
    /// Heater resistance, Ohm.
    pub heater_resistance_ohm: f64,
    /// Vapour volume, m^3.
    pub vapour_volume_m3: f64,
    /// Liquid in the chamber, kg.
    pub chamber_liquid_kg: f64,
    /// Vapour in the chamber, kg.
    pub chamber_vapour_kg: f64,
}

impl ThrusterMsg {
    /// Channel `c` of a sample.
    pub fn new(time_s: f64, ch: &ChannelSample) -> Self {
        Self {
            time_s,
            thrust_n: r(ch.thrust_n),
            thrust_command_n: r(ch.thrust_command_n),
            valve_mass_flow_kg_s: r(ch.valve_mass_flow_kg_s),
            vaporization_kg_s: r(ch.vaporization_kg_s),
            nozzle_mass_flow_kg_s: r(ch.nozzle_mass_flow_kg_s),
            specific_impulse_s: r(ch.specific_impulse_s),
            chamber_pressure_pa: r(ch.chamber_pressure_pa),
            chamber_temperature_k: r(ch.chamber_temperature_k),
            chip_temperature_k: r(ch.chip_temperature_k),
            heater_power_w: r(ch.heater_power_w),
            heater_resistance_ohm: r(ch.heater_resistance_ohm),
            vapour_volume_m3: r(ch.vapour_volume_m3),
            chamber_liquid_kg: r(ch.chamber_liquid_kg),
            chamber_vapour_kg: r(ch.chamber_vapour_kg),
        }
    }
}

/// `/valve/<c>`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ValveMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Coil voltage, V.
    pub voltage_v: f64,
    /// PWM duty of the current period.
    pub duty: f64,
    /// Coil current, A.
    pub current_a: f64,
    /// Plunger position, m.
    pub plunger_position_m: f64,
    /// Plunger velocity, m/s.
    pub plunger_velocity_m_s: f64,
    /// Magnetic force, N.
    pub magnetic_force_n: f64,
    /// Liquid flow through the valve, kg/s.
    pub mass_flow_kg_s: f64,
    /// Electrical power into the coil, `V i`, W.
    pub coil_power_w: f64,
}

impl ValveMsg {
    /// Channel `c` of a sample.
    pub fn new(time_s: f64, ch: &ChannelSample) -> Self {
        Self {
            time_s,
            voltage_v: r(ch.voltage_v),
            duty: r(ch.duty),
            current_a: r(ch.current_a),
            plunger_position_m: r(ch.plunger_position_m),
            plunger_velocity_m_s: r(ch.plunger_velocity_m_s),
            magnetic_force_n: r(ch.magnetic_force_n),
            mass_flow_kg_s: r(ch.valve_mass_flow_kg_s),
            coil_power_w: r(ch.coil_power_w),
        }
    }
}

/// `/attitude`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct AttitudeMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// `[w, x, y, z]`, body to inertial.
    pub quaternion: [f64; 4],
    /// Body rate, rad/s.
    pub rate_rad_s: [f64; 3],
    /// ZYX Euler angles `[roll, pitch, yaw]`, deg.
    pub euler_deg: [f64; 3],
    /// Commanded quaternion `[w, x, y, z]`.
    pub target_quaternion: [f64; 4],
    /// Commanded Euler angles, deg.
    pub target_euler_deg: [f64; 3],
    /// Angle between attitude and target, deg.
    pub error_deg: f64,
    /// Torque of the thrusters, N m.
    pub torque_n_m: [f64; 3],
}

/// `/control`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ControlMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Torque commanded by the PD law, N m.
    pub torque_command_n_m: [f64; 3],
    /// Part of the commanded torque the allocation could not deliver, N m.
    pub unmet_torque_n_m: [f64; 3],
    /// Thrust reference of each valve loop, N (one per thruster).
    pub thrust_command_n: Vec<f64>,
}

/// `/totals`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct TotalsMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Sum of the four thrusts, N.
    pub total_thrust_n: f64,
    /// Impulse so far, N s.
    pub total_impulse_n_s: f64,
    /// Propellant expelled so far, kg.
    pub propellant_expelled_kg: f64,
    /// Specific impulse so far, s.
    pub mean_specific_impulse_s: f64,
    /// Electrical power of every heater and coil now, W.
    pub total_electrical_power_w: f64,
}

/// A Foxglove `Vector3`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// A Foxglove `Quaternion` (x, y, z, w order).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w (scalar part).
    pub w: f64,
}

/// `/tf`: `foxglove.FrameTransform`.
#[derive(Debug, Clone, Serialize)]
pub struct FrameTransform {
    /// Time of the transform.
    pub timestamp: Time,
    /// Parent frame: the inertial frame (the attitude), or the body (a thruster).
    pub parent_frame_id: String,
    /// Child frame: the spacecraft body, or `thruster_<c>`.
    pub child_frame_id: String,
    /// Zero for the body (centred in the inertial frame); a thruster's position, m.
    pub translation: Vector3,
    /// The body-to-inertial attitude.
    pub rotation: Quaternion,
}

/// Parent frame of `/tf`.
pub const INERTIAL_FRAME: &str = "inertial";
/// Child frame of `/tf`.
pub const BODY_FRAME: &str = "body";

impl FrameTransform {
    /// The attitude of a sample; `q` is `[w, x, y, z]`, body to inertial.
    pub fn new(time_ns: u64, q: [f64; 4]) -> Self {
        Self {
            timestamp: Time::from_ns(time_ns),
            parent_frame_id: INERTIAL_FRAME.to_owned(),
            child_frame_id: BODY_FRAME.to_owned(),
            translation: Vector3::default(),
            rotation: Quaternion { x: r(q[1]), y: r(q[2]), z: r(q[3]), w: r(q[0]) },
        }
    }

    /// Thruster `c`'s frame in the body frame: its origin at the thruster's position
    /// `position_m` (m) and its x axis along `direction` (the force on the body; the
    /// exhaust leaves along -x), by the shortest rotation from the body's x axis.
    pub fn thruster(time_ns: u64, c: usize, position_m: [f64; 3], direction: [f64; 3]) -> Self {
        let n = (direction[0].powi(2) + direction[1].powi(2) + direction[2].powi(2)).sqrt();
        let e = direction.map(|v| v / n);
        // q = [1 + x.e, x cross e] normalised; opposite to x: half a turn about z.
        let (w, x, y, z) = (1.0 + e[0], 0.0, -e[2], e[1]);
        let norm = (w * w + x * x + y * y + z * z).sqrt();
        let q = if norm < 1e-12 { [0.0, 0.0, 0.0, 1.0] } else { [w / norm, x / norm, y / norm, z / norm] };
        Self {
            timestamp: Time::from_ns(time_ns),
            parent_frame_id: BODY_FRAME.to_owned(),
            child_frame_id: format!("thruster_{c}"),
            translation: Vector3 { x: r(position_m[0]), y: r(position_m[1]), z: r(position_m[2]) },
            rotation: Quaternion { x: r(q[1]), y: r(q[2]), z: r(q[3]), w: r(q[0]) },
        }
    }
}

/// `foxglove.Log` levels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Level {
    /// Scenario start, command changes, the end of a run.
    Info = 2,
    /// Something to look at (a rounded log rate, an interruption).
    Warning = 3,
    /// The run failed.
    Error = 4,
}

/// `/log`: `foxglove.Log`.
#[derive(Debug, Clone, Serialize)]
pub struct LogMsg<'a> {
    /// Simulated time of the event.
    pub timestamp: Time,
    /// 1 debug, 2 info, 3 warning, 4 error, 5 fatal.
    pub level: u8,
    /// The event.
    pub message: &'a str,
    /// Who logged it: `vlm` (the run) or `scenario` (a command taking effect).
    pub name: &'a str,
    /// The scenario file.
    pub file: &'a str,
    /// 0 (unknown).
    pub line: u32,
}

/// The state topics of one sample, as messages.
pub fn tank(s: &Sample) -> TankMsg {
    TankMsg { time_s: s.time_s, pressure_pa: r(s.tank.pressure_pa), propellant_kg: r(s.tank.propellant_kg) }
}

/// `/attitude` of a sample.
pub fn attitude(s: &Sample) -> AttitudeMsg {
    let a = &s.attitude;
    AttitudeMsg {
        time_s: s.time_s,
        quaternion: ra(a.quaternion),
        rate_rad_s: ra(a.rate_rad_s),
        euler_deg: ra(a.euler_deg),
        target_quaternion: ra(a.target_quaternion),
        target_euler_deg: ra(a.target_euler_deg),
        error_deg: r(a.error_deg),
        torque_n_m: ra(a.torque_n_m),
    }
}

/// `/control` of a sample.
pub fn control(s: &Sample) -> ControlMsg {
    ControlMsg {
        time_s: s.time_s,
        torque_command_n_m: ra(s.attitude.torque_command_n_m),
        unmet_torque_n_m: ra(s.attitude.unmet_torque_n_m),
        thrust_command_n: s.channels().iter().map(|c| r(c.thrust_command_n)).collect(),
    }
}

/// `/totals` of a sample.
pub fn totals(s: &Sample) -> TotalsMsg {
    TotalsMsg {
        time_s: s.time_s,
        total_thrust_n: r(s.total_thrust_n),
        total_impulse_n_s: r(s.total_impulse_n_s),
        propellant_expelled_kg: r(s.propellant_expelled_kg),
        mean_specific_impulse_s: r(s.mean_specific_impulse_s),
        total_electrical_power_w: r(s.total_electrical_power_w),
    }
}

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

fn time_schema(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999},
        },
        "required": ["sec", "nsec"],
    })
}

/// `foxglove.FrameTransform`.
fn frame_transform_schema() -> Value {
    let num = |d: &str| json!({"type": "number", "description": d});
    json!({
        "$schema": DIALECT,
        "title": "foxglove.FrameTransform",
        "description": "A transform between two reference frames in 3D space: here the spacecraft body in the inertial frame",
        "type": "object",
        "properties": {
            "timestamp": time_schema("Timestamp of transform (simulated time)"),
            "parent_frame_id": {"type": "string", "description": "Name of the parent frame"},
            "child_frame_id": {"type": "string", "description": "Name of the child frame"},
            "translation": {
                "type": "object",
                "title": "foxglove.Vector3",
                "description": "Translation component of the transform, m",
                "properties": {"x": num("x coordinate length"), "y": num("y coordinate length"), "z": num("z coordinate length")},
                "required": ["x", "y", "z"],
            },
            "rotation": {
                "type": "object",
                "title": "foxglove.Quaternion",
                "description": "Rotation component of the transform (body to inertial)",
                "properties": {"x": num("x value"), "y": num("y value"), "z": num("z value"), "w": num("w value")},
                "required": ["x", "y", "z", "w"],
            },
        },
        "required": ["timestamp", "parent_frame_id", "child_frame_id", "translation", "rotation"],
    })
}

/// `foxglove.Log`.
fn log_schema() -> Value {
    let levels: Vec<Value> =
        [(0, "UNKNOWN"), (1, "DEBUG"), (2, "INFO"), (3, "WARNING"), (4, "ERROR"), (5, "FATAL")]
            .iter()
            .map(|(v, t)| json!({"title": t, "const": v}))
            .collect();
    json!({
        "$schema": DIALECT,
        "title": "foxglove.Log",
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": time_schema("Timestamp of log message (simulated time)"),
            "level": {"title": "foxglove.LogLevel", "description": "Log level", "oneOf": levels},
            "message": {"type": "string", "description": "Log message"},
            "name": {"type": "string", "description": "Process or node name"},
            "file": {"type": "string", "description": "Filename"},
            "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
        },
        "required": ["timestamp", "level", "message", "name", "file", "line"],
    })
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_schema_lists_every_field_of_a_message() {
        let s = thruster_schema().schema;
        let msg = serde_json::to_value(ThrusterMsg::default()).unwrap();
        let props = s["properties"].as_object().unwrap();
        for key in msg.as_object().unwrap().keys() {
            assert!(props.contains_key(key), "{key}");
            assert_eq!(props[key]["type"], "number");
            assert!(props[key]["description"].is_string(), "{key} has no description");
        }
        assert_eq!(s["required"].as_array().unwrap().len(), props.len());
    }

    #[test]
    fn floats_keep_twelve_significant_digits() {
        assert_eq!(r(9.607594690106538e-7).to_string(), "0.000000960759469011");
        assert_eq!(r(304.99227690062935), 304.992276901);
        assert_eq!(r(4.1136804335024082e-22), 4.11368043350e-22);
        assert_eq!(r(-0.00011262232060827484), -0.000112622320608);
        assert_eq!(r(12.0), 12.0);
        assert_eq!(r(0.0), 0.0);
        assert_eq!(r(1.5e300), 1.5e300);
        for v in [0.1234567890123456, 98765.43210987654, 2.0e-13, 7.77e-30] {
            let text = serde_json::to_string(&r(v)).unwrap();
            let digits = text.trim_start_matches("0.").chars().filter(char::is_ascii_digit).count();
            assert!(digits <= 14, "{v} -> {text}");
        }
    }

    #[test]
    fn arrays_have_fixed_length() {
        let s = attitude_schema().schema;
        assert_eq!(s["properties"]["quaternion"]["minItems"], 4);
        assert_eq!(s["properties"]["quaternion"]["maxItems"], 4);
        assert_eq!(s["properties"]["quaternion"]["items"]["type"], "number");
    }

    #[test]
    fn frame_transform_uses_xyzw_order() {
        let tf = FrameTransform::new(1_500_000_000, [0.5, 0.1, 0.2, 0.3]);
        let v = serde_json::to_value(tf).unwrap();
        assert_eq!(v["timestamp"], json!({"sec": 1, "nsec": 500_000_000}));
        assert_eq!(v["rotation"], json!({"x": 0.1, "y": 0.2, "z": 0.3, "w": 0.5}));
        assert_eq!(v["parent_frame_id"], INERTIAL_FRAME);
    }
}
