//! The log's message types and their schemas, by concern: [`protobuf`] (the default
//! encoding: the `vlm.State` and `vlm.Valves` messages and Foxglove's, with their
//! `FileDescriptorSet`s), and for the JSON encoding (`--log-encoding json`):
//! [`payloads`] (the `vlm.*` message of each part of a sample, the core's part serialised
//! as it is, and the rounding of its floats), [`foxglove`] (Foxglove's `Time`, `FrameTransform` and `Log`, with their
//! schemas), [`schemas`] (the generated `vlm.*` schemas and the field descriptions) and
//! [`layout`] (the topic names, and a Foxglove layout of them).
//!
//! The `vlm.*` schemas are generated from the serde value of a default message, so they
//! always describe exactly the fields written; each field gets a description from
//! [`schemas::describe`] (the core's field docs). The two Foxglove schemas are written out to match Foxglove's well-known
//! `foxglove.FrameTransform` and `foxglove.Log`.

pub mod foxglove;
pub mod layout;
pub mod payloads;
pub mod protobuf;
pub mod schemas;

pub use foxglove::{FrameTransform, Level, LogMsg, Time};
pub use payloads::{Stamped, control};
pub use schemas::{
    SchemaDef, attitude_schema, control_schema, log_schema_def, tank_schema, tf_schema, thruster_schema,
    totals_schema, valve_schema,
};

/// JSON Schema dialect of every schema.
const DIALECT: &str = "https://json-schema.org/draft/2020-12/schema";

#[cfg(test)]
mod tests {
    use super::foxglove::INERTIAL_FRAME;
    use super::payloads::r;
    use super::*;
    use serde_json::json;

    #[test]
    fn generated_schema_lists_every_field_of_a_message() {
        let s = thruster_schema().schema;
        let part = vlm_core::system::ThrusterSample::default();
        let msg = serde_json::to_value(Stamped { time_s: 0.0, part: &part }).unwrap();
        let props = s["properties"].as_object().unwrap();
        for (key, value) in msg.as_object().unwrap() {
            assert!(props.contains_key(key), "{key}");
            // A number, or a fixed-length array of numbers (a vector in body axes).
            match value.as_array() {
                Some(a) => {
                    assert_eq!(props[key]["type"], "array", "{key}");
                    assert_eq!(props[key]["items"]["type"], "number", "{key}");
                    assert_eq!(props[key]["maxItems"], a.len(), "{key}");
                }
                None => assert_eq!(props[key]["type"], "number", "{key}"),
            }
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
