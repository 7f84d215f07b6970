//! A Foxglove layout for a run's log (`vlm layout [FILE]`): a 3D panel that follows the body
//! frame (with the thruster frames of `/tf`), a thrust plot and a chamber-pressure plot of
//! every thruster, the tank, the attitude error, and the Log panel on `/log`. The topic names
//! are the log's own ([`topics`]), the fields the sample parts' (checked against the core's
//! field tables in the tests, and against real logs of both encodings in
//! `tests/python/test_layout.py`).
//!
//! The layout is Foxglove's layout JSON (what its "Import from file" reads): `configById`
//! with one entry per panel (`<Type>!<id>`; `Plot` plots message paths such as
//! `/state.thrusters[0].thrust_n` in a protobuf log or `/thruster/0.thrust_n` in a JSON one,
//! [`Part::path`], against the log time, `3D` follows a frame, `RosOut` is the Log panel), and `layout`, the
//! tree of splits.

use serde_json::{Value, json};

use super::foxglove::BODY_FRAME;

/// The log's topic names, one home for the writer and the layout.
pub mod topics {
    /// One sample of the state (protobuf encoding).
    pub const STATE: &str = "/state";
    /// Every valve (protobuf encoding).
    pub const VALVES: &str = "/valves";
    /// The tank.
    pub const TANK: &str = "/tank";
    /// The attitude.
    pub const ATTITUDE: &str = "/attitude";
    /// The controller's torque and thrust commands.
    pub const CONTROL: &str = "/control";
    /// The totals.
    pub const TOTALS: &str = "/totals";
    /// Foxglove frame transforms.
    pub const TF: &str = "/tf";
    /// Foxglove log events.
    pub const LOG: &str = "/log";

    /// Thruster `c`'s chamber and nozzle.
    pub fn thruster(c: usize) -> String {
        format!("/thruster/{c}")
    }

    /// Valve `c`.
    pub fn valve(c: usize) -> String {
        format!("/valve/{c}")
    }
}

/// The sample part a plot series shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Thruster `c`.
    Thruster(usize),
    /// The tank.
    Tank,
    /// The attitude.
    Attitude,
}

impl Part {
    /// The Foxglove message path of `field` of this part in a log of the JSON encoding
    /// (`json`: a topic per part and thruster) or of protobuf (the parts inside `/state`).
    pub fn path(self, json: bool, field: &str) -> String {
        match (self, json) {
            (Self::Thruster(c), true) => format!("{}.{field}", topics::thruster(c)),
            (Self::Thruster(c), false) => format!("{}.thrusters[{c}].{field}", topics::STATE),
            (Self::Tank, true) => format!("{}.{field}", topics::TANK),
            (Self::Tank, false) => format!("{}.tank.{field}", topics::STATE),
            (Self::Attitude, true) => format!("{}.{field}", topics::ATTITUDE),
            (Self::Attitude, false) => format!("{}.attitude.{field}", topics::STATE),
        }
    }
}

/// What the plots of the layout show: (panel id, title, the parts and field of its series).
pub fn plots(thrusters: usize) -> Vec<(&'static str, &'static str, Vec<Part>, &'static str)> {
    let each = || (0..thrusters).map(Part::Thruster).collect::<Vec<_>>();
    vec![
        ("Plot!thrust", "thrust per thruster, N", each(), "thrust_n"),
        ("Plot!chamber", "chamber pressure per thruster, Pa", each(), "chamber_pressure_pa"),
        ("Plot!tank", "tank pressure, Pa", vec![Part::Tank], "pressure_pa"),
        ("Plot!propellant", "tank propellant, kg", vec![Part::Tank], "propellant_kg"),
        ("Plot!attitude", "attitude error, deg", vec![Part::Attitude], "error_deg"),
    ]
}

/// The layout of a log with `thrusters` thrusters, in the JSON encoding (`json`) or
/// protobuf (module docs).
pub fn layout(thrusters: usize, json: bool) -> Value {
    let mut config = serde_json::Map::new();
    config.insert(
        "3D!body".to_owned(),
        json!({
            "followTf": BODY_FRAME,
            "followMode": "follow-pose",
            "scene": {"transforms": {"showLabel": true, "axisScale": 0.5}},
            "topics": {(topics::TF): {"visible": true}},
        }),
    );
    let mut plot_ids = Vec::new();
    for (id, title, parts, field) in plots(thrusters) {
        let series: Vec<Value> = parts
            .iter()
            .map(|p| json!({"value": p.path(json, field), "enabled": true, "timestampMethod": "receiveTime"}))
            .collect();
        config.insert(
            id.to_owned(),
            json!({"title": title, "paths": series, "showLegend": true, "legendDisplay": "floating", "isSynced": true, "xAxisVal": "timestamp"}),
        );
        plot_ids.push(id);
    }
    config.insert(
        "RosOut!log".to_owned(),
        json!({"searchTerms": [], "minLogLevel": 1, "topicToRender": topics::LOG}),
    );
    // Left: the 3D view over the Log panel; right: the plots stacked.
    let mut right = Value::String(plot_ids[plot_ids.len() - 1].to_owned());
    for id in plot_ids[..plot_ids.len() - 1].iter().rev() {
        right = json!({"first": id, "second": right, "direction": "column", "splitPercentage": 100.0 / 5.0});
    }
    json!({
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "first": {"first": "3D!body", "second": "RosOut!log", "direction": "column", "splitPercentage": 65.0},
            "second": right,
            "direction": "row",
            "splitPercentage": 45.0,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use vlm_core::system::sample::SamplePart;
    use vlm_core::system::{AttitudeSample, TankSample, ThrusterSample};

    /// Every field a plot names is a field of its sample part.
    #[test]
    fn the_plots_name_fields_of_the_sample_parts() {
        let has =
            |fields: &[vlm_core::system::sample::FieldDoc], name: &str| fields.iter().any(|f| f.name == name);
        for (_, _, parts, field) in plots(3) {
            for part in parts {
                let ok = match part {
                    Part::Thruster(_) => has(ThrusterSample::FIELDS, field),
                    Part::Tank => has(TankSample::FIELDS, field),
                    Part::Attitude => has(AttitudeSample::FIELDS, field),
                };
                assert!(ok, "{part:?}.{field}");
            }
        }
    }

    #[test]
    fn paths_follow_the_encoding() {
        assert_eq!(Part::Thruster(2).path(false, "thrust_n"), "/state.thrusters[2].thrust_n");
        assert_eq!(Part::Thruster(2).path(true, "thrust_n"), "/thruster/2.thrust_n");
        assert_eq!(Part::Tank.path(false, "pressure_pa"), "/state.tank.pressure_pa");
        assert_eq!(Part::Attitude.path(true, "error_deg"), "/attitude.error_deg");
    }

    fn ids(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) => out.push(s.clone()),
            Value::Object(m) => {
                ids(&m["first"], out);
                ids(&m["second"], out);
            }
            _ => panic!("{v}"),
        }
    }

    #[test]
    fn every_panel_of_the_tree_is_configured() {
        let l = layout(2, false);
        let mut found = Vec::new();
        ids(&l["layout"], &mut found);
        let config = l["configById"].as_object().expect("object");
        assert_eq!(found.len(), config.len());
        for id in found {
            assert!(config.contains_key(&id), "{id}");
        }
    }
}
