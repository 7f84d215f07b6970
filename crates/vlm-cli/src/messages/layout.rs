//! A Foxglove layout for a run's log (`vlm layout [FILE]`): a 3D panel that follows the body
//! frame (with the thruster frames of `/tf`), a thrust plot and a chamber-pressure plot of
//! every thruster, the tank, the attitude error, and the Log panel on `/log`. The topic names
//! are the log's own ([`topics`]), the fields the sample parts' (checked against the core's
//! field tables in the tests, and against a real log in `tests/python/test_cli.py`).
//!
//! The layout is Foxglove's layout JSON (what its "Import from file" reads): `configById`
//! with one entry per panel (`<Type>!<id>`; `Plot` plots message paths `/<topic>.<field>`
//! against the log time, `3D` follows a frame, `RosOut` is the Log panel), and `layout`, the
//! tree of splits.

use serde_json::{Value, json};

use super::foxglove::BODY_FRAME;

/// The log's topic names, one home for the writer and the layout.
pub mod topics {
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

/// What the plots of the layout show: (panel id, title, message paths).
pub fn plots(thrusters: usize) -> Vec<(String, String, Vec<String>)> {
    let per_thruster =
        |field: &str| (0..thrusters).map(|c| format!("{}.{field}", topics::thruster(c))).collect();
    vec![
        ("Plot!thrust".to_owned(), "thrust per thruster, N".to_owned(), per_thruster("thrust_n")),
        (
            "Plot!chamber".to_owned(),
            "chamber pressure per thruster, Pa".to_owned(),
            per_thruster("chamber_pressure_pa"),
        ),
        (
            "Plot!tank".to_owned(),
            "tank pressure, Pa".to_owned(),
            vec![format!("{}.pressure_pa", topics::TANK)],
        ),
        (
            "Plot!propellant".to_owned(),
            "tank propellant, kg".to_owned(),
            vec![format!("{}.propellant_kg", topics::TANK)],
        ),
        (
            "Plot!attitude".to_owned(),
            "attitude error, deg".to_owned(),
            vec![format!("{}.error_deg", topics::ATTITUDE)],
        ),
    ]
}

/// The layout of a log with `thrusters` thrusters (module docs).
pub fn layout(thrusters: usize) -> Value {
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
    for (id, title, paths) in plots(thrusters) {
        let series: Vec<Value> = paths
            .iter()
            .map(|p| json!({"value": p, "enabled": true, "timestampMethod": "receiveTime"}))
            .collect();
        config.insert(
            id.clone(),
            json!({"title": title, "paths": series, "showLegend": true, "legendDisplay": "floating", "isSynced": true, "xAxisVal": "timestamp"}),
        );
        plot_ids.push(id);
    }
    config.insert(
        "RosOut!log".to_owned(),
        json!({"searchTerms": [], "minLogLevel": 1, "topicToRender": topics::LOG}),
    );
    // Left: the 3D view over the Log panel; right: the plots stacked.
    let mut right = Value::String(plot_ids[plot_ids.len() - 1].clone());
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

    /// Every field a plot names is a field of its topic's sample part.
    #[test]
    fn the_plots_name_fields_of_the_sample_parts() {
        let has =
            |fields: &[vlm_core::system::sample::FieldDoc], name: &str| fields.iter().any(|f| f.name == name);
        for (_, _, paths) in plots(3) {
            for path in paths {
                let (topic, field) = path.rsplit_once('.').expect("topic.field");
                let ok = if topic.starts_with("/thruster/") {
                    has(ThrusterSample::FIELDS, field)
                } else if topic == topics::TANK {
                    has(TankSample::FIELDS, field)
                } else if topic == topics::ATTITUDE {
                    has(AttitudeSample::FIELDS, field)
                } else {
                    false
                };
                assert!(ok, "{path}");
            }
        }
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
        let l = layout(2);
        let mut found = Vec::new();
        ids(&l["layout"], &mut found);
        let config = l["configById"].as_object().expect("object");
        assert_eq!(found.len(), config.len());
        for id in found {
            assert!(config.contains_key(&id), "{id}");
        }
    }
}
