//! The log's protobuf encoding (the default): the wire format written by hand for the few
//! shapes the log has, and the schemas as `FileDescriptorSet`s built with `prost-types`.
//!
//! | topic | message | content |
//! |---|---|---|
//! | `/state` | `vlm.State` | `time_s`, `tank` (`vlm.Tank`), `thrusters` (one `vlm.Thruster` per thruster), `attitude` (`vlm.Attitude`), `totals` (`vlm.Totals`), `valves` (one `vlm.Valve` per thruster) |
//! | `/valves` | `vlm.Valves` | with `--pwm-detail` only: `time_s`, `valves`, at every PWM period start and edge |
//! | `/tf` | `foxglove.FrameTransform` | as in the JSON log |
//! | `/log` | `foxglove.Log` | as in the JSON log |
//!
//! The topics of the JSON log but `/tf` and `/log` always travel together (one sample at the
//! state rate), so they are one message here. The JSON log's `/control` is not repeated: its
//! torque command and unmet torque are `attitude`'s fields of the same name, its thrust
//! commands the thrusters' `thrust_command_n`. One message per sample instead of one per part
//! and thruster is most of what makes the log small: every message costs a 16-byte entry in
//! the MCAP message index and a 31-byte record header, more than its compressed data.
//!
//! Each `vlm.*` message is generated from the core's field table of its sample part
//! (`SamplePart::FIELDS`): field `k` of the table is protobuf field `k + 1`, a number a
//! `double` or a `float` ([`Precision`]), a vector a packed `repeated` one; each field's doc
//! travels in the descriptor's source info, so a reader sees the descriptions and units.
//! The Foxglove messages follow Foxglove's published `.proto` files (`foxglove/FrameTransform.proto`,
//! `foxglove/Log.proto`, with `google/protobuf/timestamp.proto`), so Foxglove's 3D and Log
//! panels take them as their own.

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::source_code_info::Location;
use prost_types::{
    DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto,
    FileDescriptorProto, FileDescriptorSet, SourceCodeInfo,
};
use vlm_core::system::{AttitudeSample, SamplePart, TankSample, ThrusterSample, TotalsSample, ValveSample};

use super::foxglove::{FrameTransform, LogMsg, Time};

/// The floating-point type of the `vlm.*` fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Precision {
    /// `float` (IEEE single: relative rounding error at most 2^-24 = 6.0e-8).
    Single,
    /// `double` (the values exactly as computed).
    Double,
}

impl Precision {
    /// Bytes of one number on the wire.
    const fn width(self) -> usize {
        match self {
            Self::Single => 4,
            Self::Double => 8,
        }
    }
}

/// The `vlm.*` package's file.
const VLM_FILE: &str = "vlm/log.proto";
/// Google's timestamp, which Foxglove's messages use for time.
const TIMESTAMP_FILE: &str = "google/protobuf/timestamp.proto";

// Wire types (protobuf encoding guide, "Message Structure").
const VARINT: u8 = 0;
const I64: u8 = 1;
const LEN: u8 = 2;
const I32: u8 = 5;

fn varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

fn tag(buf: &mut Vec<u8>, field: u32, wire: u8) {
    varint(buf, (u64::from(field) << 3) | u64::from(wire));
}

fn double(buf: &mut Vec<u8>, field: u32, v: f64) {
    tag(buf, field, I64);
    buf.extend_from_slice(&v.to_le_bytes());
}

fn string(buf: &mut Vec<u8>, field: u32, s: &str) {
    tag(buf, field, LEN);
    varint(buf, s.len() as u64);
    buf.extend_from_slice(s.as_bytes());
}

/// A length-delimited field written by `body`: the length is inserted once the body is
/// written (one byte reserved; shifted for a body of 128 bytes or more).
fn nested(buf: &mut Vec<u8>, field: u32, body: impl FnOnce(&mut Vec<u8>)) {
    tag(buf, field, LEN);
    let at = buf.len();
    buf.push(0);
    body(buf);
    let len = buf.len() - at - 1;
    if len < 0x80 {
        buf[at] = len as u8;
    } else {
        let mut prefix = [0u8; 10];
        let mut n = 0;
        let mut v = len as u64;
        while v >= 0x80 {
            prefix[n] = (v as u8) | 0x80;
            v >>= 7;
            n += 1;
        }
        prefix[n] = v as u8;
        n += 1;
        buf.splice(at..=at, prefix[..n].iter().copied());
    }
}

/// The numbers of `values` in `precision`, as they are written.
fn numbers(buf: &mut Vec<u8>, values: &[f64], precision: Precision) {
    for &v in values {
        match precision {
            Precision::Single => buf.extend_from_slice(&(v as f32).to_le_bytes()),
            Precision::Double => buf.extend_from_slice(&v.to_le_bytes()),
        }
    }
}

/// Writes the fields of one sample part: field `k + 1` for `P::FIELDS[k]`, its numbers taken
/// from `scratch` (filled here by `SamplePart::push_numbers`).
fn part<P: SamplePart>(buf: &mut Vec<u8>, p: &P, precision: Precision, scratch: &mut Vec<f64>) {
    scratch.clear();
    p.push_numbers(scratch);
    let mut at = 0;
    for (k, f) in P::FIELDS.iter().enumerate() {
        let number = k as u32 + 1;
        let values = &scratch[at..at + f.len];
        at += f.len;
        if f.len == 1 {
            tag(buf, number, if precision == Precision::Single { I32 } else { I64 });
        } else {
            tag(buf, number, LEN);
            varint(buf, (f.len * precision.width()) as u64);
        }
        numbers(buf, values, precision);
    }
}

/// Encodes a `vlm.State` (module docs) into `buf` (cleared first).
pub fn state(buf: &mut Vec<u8>, s: &vlm_core::system::Sample, precision: Precision, scratch: &mut Vec<f64>) {
    buf.clear();
    double(buf, 1, s.time_s);
    nested(buf, 2, |b| part(b, &s.tank, precision, scratch));
    for c in s.channels() {
        nested(buf, 3, |b| part(b, &c.thruster, precision, scratch));
    }
    nested(buf, 4, |b| part(b, &s.attitude, precision, scratch));
    nested(buf, 5, |b| part(b, &s.totals, precision, scratch));
    for c in s.channels() {
        nested(buf, 6, |b| part(b, &c.valve, precision, scratch));
    }
}

/// Encodes a `vlm.Valves` (module docs) into `buf` (cleared first).
pub fn valves(buf: &mut Vec<u8>, s: &vlm_core::system::Sample, precision: Precision, scratch: &mut Vec<f64>) {
    buf.clear();
    double(buf, 1, s.time_s);
    for c in s.channels() {
        nested(buf, 2, |b| part(b, &c.valve, precision, scratch));
    }
}

fn timestamp(buf: &mut Vec<u8>, field: u32, t: Time) {
    nested(buf, field, |b| {
        tag(b, 1, VARINT);
        varint(b, u64::from(t.sec));
        tag(b, 2, VARINT);
        varint(b, u64::from(t.nsec));
    });
}

/// Encodes a `foxglove.FrameTransform` into `buf` (cleared first).
pub fn frame_transform(buf: &mut Vec<u8>, tf: &FrameTransform) {
    buf.clear();
    timestamp(buf, 1, tf.timestamp);
    string(buf, 2, &tf.parent_frame_id);
    string(buf, 3, &tf.child_frame_id);
    let (p, q) = (tf.translation, tf.rotation);
    nested(buf, 4, |b| {
        double(b, 1, p.x);
        double(b, 2, p.y);
        double(b, 3, p.z);
    });
    nested(buf, 5, |b| {
        double(b, 1, q.x);
        double(b, 2, q.y);
        double(b, 3, q.z);
        double(b, 4, q.w);
    });
}

/// Encodes a `foxglove.Log` into `buf` (cleared first).
pub fn log(buf: &mut Vec<u8>, m: &LogMsg<'_>) {
    buf.clear();
    timestamp(buf, 1, m.timestamp);
    tag(buf, 2, VARINT);
    varint(buf, u64::from(m.level));
    string(buf, 3, m.message);
    string(buf, 4, m.name);
    string(buf, 5, m.file);
    tag(buf, 6, I32);
    buf.extend_from_slice(&m.line.to_le_bytes());
}

// ---- schemas ----

/// A field of a descriptor: `type_name` for a message or enum field.
fn field(name: &str, number: i32, ty: Type, repeated: bool, type_name: Option<&str>) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.to_owned()),
        number: Some(number),
        label: Some(if repeated { Label::Repeated } else { Label::Optional } as i32),
        r#type: Some(ty as i32),
        type_name: type_name.map(str::to_owned),
        json_name: Some(name.to_owned()),
        ..FieldDescriptorProto::default()
    }
}

fn message(name: &str, fields: Vec<FieldDescriptorProto>) -> DescriptorProto {
    DescriptorProto { name: Some(name.to_owned()), field: fields, ..DescriptorProto::default() }
}

fn file(name: &str, package: &str, deps: &[&str], messages: Vec<DescriptorProto>) -> FileDescriptorProto {
    FileDescriptorProto {
        name: Some(name.to_owned()),
        package: Some(package.to_owned()),
        dependency: deps.iter().map(|d| (*d).to_owned()).collect(),
        message_type: messages,
        syntax: Some("proto3".to_owned()),
        ..FileDescriptorProto::default()
    }
}

/// A comment on the element at `path` of a file (descriptor.proto's `SourceCodeInfo`).
fn comment(path: Vec<i32>, text: &str) -> Location {
    Location {
        path,
        span: vec![0, 0, 0],
        leading_comments: Some(format!(" {text}\n")),
        ..Location::default()
    }
}

// Field numbers of descriptor.proto, for `SourceCodeInfo` paths.
const FILE_MESSAGE_TYPE: i32 = 4;
const MESSAGE_FIELD: i32 = 2;

/// The message of sample part `P` and the comments of it and its fields (message `index`
/// of the file).
fn part_message<P: SamplePart>(
    name: &str,
    doc: &str,
    index: i32,
    precision: Precision,
    comments: &mut Vec<Location>,
) -> DescriptorProto {
    let ty = if precision == Precision::Single { Type::Float } else { Type::Double };
    comments.push(comment(vec![FILE_MESSAGE_TYPE, index], doc));
    let fields = P::FIELDS
        .iter()
        .zip(0..)
        .map(|(f, k)| {
            comments.push(comment(vec![FILE_MESSAGE_TYPE, index, MESSAGE_FIELD, k], &f.description()));
            field(f.name, k + 1, ty, f.len > 1, None)
        })
        .collect();
    message(name, fields)
}

/// `vlm/log.proto`: the `vlm.*` messages (module docs), in `precision`.
fn vlm_file(precision: Precision) -> FileDescriptorProto {
    let mut comments = Vec::new();
    let mut messages = vec![
        part_message::<TankSample>("Tank", "The shared propellant tank", 0, precision, &mut comments),
        part_message::<ThrusterSample>(
            "Thruster",
            "One thruster: thrust, mass flows, chamber and heater state",
            1,
            precision,
            &mut comments,
        ),
        part_message::<ValveSample>(
            "Valve",
            "One solenoid microvalve: drive, coil, plunger and liquid flow",
            2,
            precision,
            &mut comments,
        ),
        part_message::<AttitudeSample>(
            "Attitude",
            "Spacecraft attitude, rate, commanded attitude, error and torques",
            3,
            precision,
            &mut comments,
        ),
        part_message::<TotalsSample>(
            "Totals",
            "Propulsion totals: thrust, impulse, propellant, specific impulse",
            4,
            precision,
            &mut comments,
        ),
    ];
    let time = || field("time_s", 1, Type::Double, false, None);
    let msg = |name: &str, repeated: bool, number: i32, field_name: &str| {
        field(field_name, number, Type::Message, repeated, Some(&format!(".vlm.{name}")))
    };
    messages.push(message(
        "State",
        vec![
            time(),
            msg("Tank", false, 2, "tank"),
            msg("Thruster", true, 3, "thrusters"),
            msg("Attitude", false, 4, "attitude"),
            msg("Totals", false, 5, "totals"),
            msg("Valve", true, 6, "valves"),
        ],
    ));
    comments.push(comment(
        vec![FILE_MESSAGE_TYPE, 5],
        "One sample: tank, every thruster and every valve (in the scenario's thruster order), attitude, totals",
    ));
    messages.push(message("Valves", vec![time(), msg("Valve", true, 2, "valves")]));
    comments.push(comment(
        vec![FILE_MESSAGE_TYPE, 6],
        "Every valve, in the scenario's thruster order, at every PWM period start and edge (--pwm-detail)",
    ));
    let fields: [(i32, &[&str]); 2] = [
        (
            5,
            &[
                "The tank.",
                "Each thruster, in the scenario's order.",
                "The spacecraft's attitude and the controller's torques.",
                "The propulsion totals.",
                "Each valve, in the scenario's thruster order.",
            ],
        ),
        (6, &["Each valve, in the scenario's thruster order."]),
    ];
    for (m, docs) in fields {
        comments.push(comment(
            vec![FILE_MESSAGE_TYPE, m, MESSAGE_FIELD, 0],
            "Simulated time since the start of the run, s.",
        ));
        for (k, doc) in (1..).zip(docs) {
            comments.push(comment(vec![FILE_MESSAGE_TYPE, m, MESSAGE_FIELD, k], doc));
        }
    }
    FileDescriptorProto {
        source_code_info: Some(SourceCodeInfo { location: comments }),
        ..file(VLM_FILE, "vlm", &[], messages)
    }
}

fn timestamp_file() -> FileDescriptorProto {
    file(
        TIMESTAMP_FILE,
        "google.protobuf",
        &[],
        vec![message(
            "Timestamp",
            vec![field("seconds", 1, Type::Int64, false, None), field("nanos", 2, Type::Int32, false, None)],
        )],
    )
}

fn xyz(names: &[&str]) -> Vec<FieldDescriptorProto> {
    names.iter().zip(1..).map(|(n, k)| field(n, k, Type::Double, false, None)).collect()
}

fn frame_transform_files() -> Vec<FileDescriptorProto> {
    let stamp = Some(".google.protobuf.Timestamp");
    vec![
        timestamp_file(),
        file("foxglove/Vector3.proto", "foxglove", &[], vec![message("Vector3", xyz(&["x", "y", "z"]))]),
        file(
            "foxglove/Quaternion.proto",
            "foxglove",
            &[],
            vec![message("Quaternion", xyz(&["x", "y", "z", "w"]))],
        ),
        file(
            "foxglove/FrameTransform.proto",
            "foxglove",
            &["foxglove/Quaternion.proto", "foxglove/Vector3.proto", TIMESTAMP_FILE],
            vec![message(
                "FrameTransform",
                vec![
                    field("timestamp", 1, Type::Message, false, stamp),
                    field("parent_frame_id", 2, Type::String, false, None),
                    field("child_frame_id", 3, Type::String, false, None),
                    field("translation", 4, Type::Message, false, Some(".foxglove.Vector3")),
                    field("rotation", 5, Type::Message, false, Some(".foxglove.Quaternion")),
                ],
            )],
        ),
    ]
}

fn log_files() -> Vec<FileDescriptorProto> {
    let levels = ["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"];
    let level = EnumDescriptorProto {
        name: Some("Level".to_owned()),
        value: levels
            .iter()
            .zip(0..)
            .map(|(n, v)| EnumValueDescriptorProto {
                name: Some((*n).to_owned()),
                number: Some(v),
                options: None,
            })
            .collect(),
        ..EnumDescriptorProto::default()
    };
    let log = DescriptorProto {
        enum_type: vec![level],
        ..message(
            "Log",
            vec![
                field("timestamp", 1, Type::Message, false, Some(".google.protobuf.Timestamp")),
                field("level", 2, Type::Enum, false, Some(".foxglove.Log.Level")),
                field("message", 3, Type::String, false, None),
                field("name", 4, Type::String, false, None),
                field("file", 5, Type::String, false, None),
                field("line", 6, Type::Fixed32, false, None),
            ],
        )
    };
    vec![timestamp_file(), file("foxglove/Log.proto", "foxglove", &[TIMESTAMP_FILE], vec![log])]
}

fn encoded(files: Vec<FileDescriptorProto>) -> Vec<u8> {
    FileDescriptorSet { file: files }.encode_to_vec()
}

/// The schema of `vlm.State` and `vlm.Valves`: `vlm/log.proto` in `precision`.
pub fn vlm_schema(precision: Precision) -> Vec<u8> {
    encoded(vec![vlm_file(precision)])
}

/// The schema of `foxglove.FrameTransform`, with the files it imports.
pub fn frame_transform_schema() -> Vec<u8> {
    encoded(frame_transform_files())
}

/// The schema of `foxglove.Log`, with the file it imports.
pub fn log_schema() -> Vec<u8> {
    encoded(log_files())
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost_types::FileDescriptorSet;

    /// Reads one field: (number, wire type, payload).
    fn fields(mut b: &[u8]) -> Vec<(u64, u8, Vec<u8>)> {
        fn read_varint(b: &mut &[u8]) -> u64 {
            let (mut v, mut s) = (0u64, 0);
            loop {
                let byte = b[0];
                *b = &b[1..];
                v |= u64::from(byte & 0x7f) << s;
                s += 7;
                if byte < 0x80 {
                    return v;
                }
            }
        }
        let mut out = Vec::new();
        while !b.is_empty() {
            let key = read_varint(&mut b);
            let wire = (key & 7) as u8;
            let n = match wire {
                VARINT => {
                    let v = read_varint(&mut b);
                    out.push((key >> 3, wire, v.to_le_bytes().to_vec()));
                    continue;
                }
                I64 => 8,
                I32 => 4,
                LEN => read_varint(&mut b) as usize,
                _ => panic!("wire type {wire}"),
            };
            out.push((key >> 3, wire, b[..n].to_vec()));
            b = &b[n..];
        }
        out
    }

    #[test]
    fn a_long_nested_message_gets_a_two_byte_length() {
        let mut buf = Vec::new();
        nested(&mut buf, 3, |b| b.extend_from_slice(&[7u8; 300]));
        // tag (3 << 3 | 2), then 300 = 0b10_0101100 as the varint 0xac 0x02.
        assert_eq!(&buf[..3], &[0x1a, 0xac, 0x02]);
        assert_eq!(buf.len(), 3 + 300);
        assert_eq!(fields(&buf), vec![(3, LEN, vec![7u8; 300])]);
    }

    #[test]
    fn a_part_is_its_field_table_in_order() {
        let p = AttitudeSample { quaternion: [1.0, 0.25, -0.5, 2.0], error_deg: 3.5, ..Default::default() };
        let (mut buf, mut scratch) = (Vec::new(), Vec::new());
        part(&mut buf, &p, Precision::Double, &mut scratch);
        let read = fields(&buf);
        assert_eq!(read.len(), AttitudeSample::FIELDS.len());
        for (k, (f, (number, wire, data))) in AttitudeSample::FIELDS.iter().zip(&read).enumerate() {
            assert_eq!(*number, k as u64 + 1, "{}", f.name);
            assert_eq!(*wire, if f.len == 1 { I64 } else { LEN }, "{}", f.name);
            assert_eq!(data.len(), 8 * f.len, "{}", f.name);
        }
        let q = AttitudeSample::FIELDS.iter().position(|f| f.name == "quaternion").unwrap();
        let got: Vec<f64> = read[q].2.chunks(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(got, [1.0, 0.25, -0.5, 2.0]);
        // Single precision: 4 bytes a number, the nearest float.
        buf.clear();
        part(&mut buf, &p, Precision::Single, &mut scratch);
        let e = AttitudeSample::FIELDS.iter().position(|f| f.name == "error_deg").unwrap();
        let read = fields(&buf);
        assert_eq!(read[e].1, I32);
        assert_eq!(f32::from_le_bytes(read[e].2[..].try_into().unwrap()), 3.5);
    }

    #[test]
    fn schemas_decode_and_name_their_dependencies() {
        for (bytes, names) in [
            (vlm_schema(Precision::Single), vec![VLM_FILE]),
            (
                frame_transform_schema(),
                vec![
                    TIMESTAMP_FILE,
                    "foxglove/Vector3.proto",
                    "foxglove/Quaternion.proto",
                    "foxglove/FrameTransform.proto",
                ],
            ),
            (log_schema(), vec![TIMESTAMP_FILE, "foxglove/Log.proto"]),
        ] {
            let set = FileDescriptorSet::decode(bytes.as_slice()).unwrap();
            let got: Vec<&str> = set.file.iter().map(FileDescriptorProto::name).collect();
            assert_eq!(got, names);
            // Every import is in the set before the file that imports it.
            for (i, f) in set.file.iter().enumerate() {
                for d in &f.dependency {
                    assert!(got[..i].contains(&d.as_str()), "{} imports {d}", f.name());
                }
            }
        }
        let set = FileDescriptorSet::decode(vlm_schema(Precision::Double).as_slice()).unwrap();
        let thruster = set.file[0].message_type.iter().find(|m| m.name() == "Thruster").unwrap();
        assert_eq!(thruster.field.len(), ThrusterSample::FIELDS.len());
        assert!(thruster.field.iter().all(|f| f.r#type() == Type::Double));
    }
}
