//! The Foxglove well-known types the log uses: `Time`, `foxglove.FrameTransform` (`/tf`, with
//! its `Vector3` and `Quaternion`) and `foxglove.Log` (`/log`), with their JSON Schemas written
//! out to match Foxglove's.

use std::borrow::Cow;

use serde::Serialize;
use serde_json::{Value, json};

use super::DIALECT;
use super::payloads::r;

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
    pub parent_frame_id: Cow<'static, str>,
    /// Child frame: the spacecraft body, or `thruster_<c>` (borrowed for the body: the
    /// attitude's transform is made once a sample, and its names allocate nothing).
    pub child_frame_id: Cow<'static, str>,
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
            parent_frame_id: Cow::Borrowed(INERTIAL_FRAME),
            child_frame_id: Cow::Borrowed(BODY_FRAME),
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
            parent_frame_id: Cow::Borrowed(BODY_FRAME),
            child_frame_id: Cow::Owned(format!("thruster_{c}")),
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

pub(super) fn time_schema(description: &str) -> Value {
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
pub(super) fn frame_transform_schema() -> Value {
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
pub(super) fn log_schema() -> Value {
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
