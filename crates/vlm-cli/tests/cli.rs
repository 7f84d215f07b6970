//! The `vlm` binary end to end: exit codes, error messages naming the file and the field,
//! and the MCAP log read back with the `mcap` crate.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::thread;
use std::time::{Duration, Instant};

const VLM: &str = env!("CARGO_BIN_EXE_vlm");

/// A fresh empty directory under the system temp dir.
fn temp_dir(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "vlm-cli-{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    d
}

fn vlm(args: &[&str], cwd: &Path) -> Output {
    Command::new(VLM).args(args).current_dir(cwd).stdin(Stdio::null()).output().unwrap()
}

/// A simulated duration that no run can reach in a test: 1e9 s is 2e11 PWM periods of 5 ms,
/// each at least one integrator step (well over 100 ns of work), so hours of work at the
/// very least. A test whose point is that the work stops early (bad output path, SIGINT)
/// uses it, so that finishing first is impossible rather than unlikely.
const ENDLESS_S: f64 = 1e9;

/// Waits for `child` and collects its output, or kills it and panics after `limit`: a
/// generous bound for work that takes milliseconds, far below what an endless run takes.
fn output_within(child: Child, limit: Duration, what: &str) -> Output {
    let pid = child.id();
    let (tx, rx) = mpsc::channel();
    thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    let Ok(output) = rx.recv_timeout(limit) else {
        let _ = Command::new("kill").args(["-KILL", &pid.to_string()]).status();
        panic!("{what}: still running after {limit:?} (killed)");
    };
    output.unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `vlm check` and `vlm run` on a scenario with `text` both exit 2 and name the file and
/// every one of `needles`; `run` writes nothing.
fn assert_bad_scenario(text: &str, needles: &[&str]) {
    let dir = temp_dir("bad");
    fs::write(dir.join("bad.json"), text).unwrap();
    for args in [&["check", "bad.json"][..], &["run", "bad.json", "-o", "out.mcap", "--quiet"][..]] {
        let o = vlm(args, &dir);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?} on {text}: {err}");
        assert!(err.contains("bad.json"), "message does not name the file: {err}");
        for n in needles {
            assert!(err.contains(n), "message does not name `{n}`: {err}");
        }
        assert_eq!(err.lines().count(), 1, "one message: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let left: Vec<_> = fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(left, vec![std::ffi::OsString::from("bad.json")], "a bad input left files behind");
    fs::remove_dir_all(&dir).unwrap();
}

/// A short scenario (the paper's parameters, `duration_s` and `commands` replaced).
fn short_scenario(duration_s: f64, extra: &str) -> String {
    format!(
        r#"{{"name": "short", "duration_s": {duration_s}, "commands": [
            {{"kind": "thrust", "at_s": 0.0, "thrust_n": [0.0005, 0.0005, 0.0005, 0.0005]}},
            {{"kind": "attitude", "at_s": 0.5, "roll_deg": 5.0, "pitch_deg": 0.0, "yaw_deg": 0.0}}
        ]{extra}}}"#
    )
}

// ---- bad input: exit code 2, one message naming the file, the field, the value -------

#[test]
fn malformed_json_names_line_and_column() {
    assert_bad_scenario("{\n  \"duration_s\": 2.0,\n  \"tank\": {\n}", &["bad.json:4:", "EOF while parsing"]);
    assert_bad_scenario("{\"duration_s\": 2.0,, }", &["bad.json:1:20"]);
}

#[test]
fn wrong_type_names_field_and_value() {
    assert_bad_scenario(
        r#"{"tank": {"initial_pressure_pa": "high"}}"#,
        &["tank.initial_pressure_pa", "\"high\"", "expected f64"],
    );
    assert_bad_scenario(
        r#"{"commands": [{"kind": "thrust", "at_s": 0, "thrust_n": [1e-3, 0]}]}"#,
        &["commands[0].thrust_n", "(2 values)", "4 values, one per thruster"],
    );
}

/// A scenario written before thruster lists (`geometry`) gets the rewrite in the error.
#[test]
fn old_geometry_field_gets_its_rewrite() {
    let dir = temp_dir("geometry");
    let text = r#"{"geometry": {"position_m": [[0.025, 0.02, 0.07], [-0.025, -0.02, 0.07], [0.02, 0.025, -0.07], [-0.02, -0.025, -0.07]], "direction": [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]]}}"#;
    fs::write(dir.join("old.json"), text).unwrap();
    let o = vlm(&["check", "old.json"], &dir);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    for n in [
        "old.json",
        "geometry",
        "replaced by `thrusters`",
        r#"{"position_m": [0.025,0.02,0.07], "direction": [-1,0,0]}"#,
    ] {
        assert!(err.contains(n), "message does not name `{n}`: {err}");
    }
    // The rewrite, pasted in place of `geometry`, is a valid scenario.
    let start = err.find("\"thrusters\"").unwrap();
    fs::write(dir.join("new.json"), format!("{{{}}}", &err[start..].trim_end())).unwrap();
    let o = vlm(&["check", "new.json"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn unknown_field_is_an_error() {
    assert_bad_scenario(
        r#"{"tank": {"pressure_pa": 5e5}}"#,
        &["tank.pressure_pa", "unknown field `pressure_pa`", "initial_pressure_pa"],
    );
    assert_bad_scenario(r#"{"durations": 1}"#, &["unknown field `durations`"]);
    assert_bad_scenario(
        r#"{"commands": [{"kind": "fly", "at_s": 0}]}"#,
        &["commands[0].kind", "unknown variant `fly`"],
    );
}

#[test]
fn array_where_an_object_is_expected() {
    assert_bad_scenario("[]", &["top level", "found an array"]);
    assert_bad_scenario(r#"{"tank": [1, 2, 3, 4]}"#, &["tank:", "found an array"]);
}

#[test]
fn negative_area_and_mass() {
    assert_bad_scenario(
        r#"{"thruster": {"throat_area_m2": -2e-9}}"#,
        &["thruster.throat_area_m2", "-0.000000002", "> 0"],
    );
    assert_bad_scenario(r#"{"spacecraft": {"mass_kg": -0.5}}"#, &["spacecraft.mass_kg", "-0.5"]);
    assert_bad_scenario(r#"{"tank": {"initial_propellant_kg": -1}}"#, &["tank.initial_propellant_kg", "-1"]);
}

/// Found by a sweep of extreme values over every numeric field: a chip time constant of
/// 1e-12 s was accepted and then crawled (a stiff mode no chip has).
#[test]
fn chip_time_constant_out_of_range() {
    assert_bad_scenario(
        r#"{"thruster": {"heater": {"time_constant_s": 1e-12}}}"#,
        &["thruster.heater.time_constant_s", "0.000000000001", "[0.001, 10000000]"],
    );
}

#[test]
fn zero_or_negative_duration() {
    assert_bad_scenario(r#"{"duration_s": 0}"#, &["duration_s = 0", "must be in ["]);
    assert_bad_scenario(r#"{"duration_s": -5}"#, &["duration_s = -5"]);
}

#[test]
fn pressure_outside_the_antoine_range() {
    assert_bad_scenario(
        r#"{"thruster": {"knee_pressure_pa": 1e9}}"#,
        &["thruster.knee_pressure_pa", "1000000000", "must be in ["],
    );
    assert_bad_scenario(
        r#"{"thruster": {"linearization": {"taylor": {"p_s_pa": 1000}}}}"#,
        &["thruster.linearization.taylor.p_s_pa", "1000", "must be in ["],
    );
}

#[test]
fn duty_above_one() {
    assert_bad_scenario(
        r#"{"commands": [{"kind": "duty", "at_s": 0, "duty": [1.5, 0, 0, 0]}]}"#,
        &["commands[0].duty[0] = 1.5", "in [0, 1]"],
    );
}

#[test]
fn infinite_and_nan_numbers() {
    // JSON has no NaN or infinity literal; 1e999 overflows f64.
    assert_bad_scenario(
        r#"{"tank": {"volume_m3": 1e999}}"#,
        &["tank.volume_m3", "number out of range", "finite"],
    );
    assert_bad_scenario(r#"{"duration_s": -1e999}"#, &["duration_s", "finite"]);
    assert_bad_scenario(r#"{"tank": {"volume_m3": NaN}}"#, &["tank.volume_m3", "NaN", "finite"]);
    assert_bad_scenario(r#"{"duration_s": Infinity}"#, &["duration_s", "Infinity", "finite"]);
}

#[test]
fn missing_file_and_directory() {
    let dir = temp_dir("missing");
    for args in [&["check", "nope.json"][..], &["run", "nope.json", "--no-log"][..]] {
        let o = vlm(args, &dir);
        assert_eq!(o.status.code(), Some(2));
        assert!(stderr(&o).contains("nope.json: cannot read"), "{}", stderr(&o));
    }
    fs::create_dir(dir.join("sub")).unwrap();
    let o = vlm(&["run", "sub", "--no-log"], &dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("sub: is a directory"), "{}", stderr(&o));
}

#[test]
fn unwritable_output_path_is_rejected_before_running() {
    let dir = temp_dir("unwritable");
    fs::write(dir.join("s.json"), short_scenario(ENDLESS_S, "")).unwrap();
    fs::create_dir(dir.join("adir")).unwrap();
    fs::write(dir.join("afile"), "x").unwrap();
    for (out, needle) in [
        ("adir", "is a directory"),
        ("afile/x.mcap", "not a directory"),
        ("missing/x.mcap", "does not exist"),
    ] {
        let child = Command::new(VLM)
            .args(["run", "s.json", "-o", out])
            .current_dir(&dir)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Before running: the check takes milliseconds, the endless run hours; 120 s is
        // far from both (a loaded machine's process start-up included).
        let o = output_within(child, Duration::from_secs(120), out);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{out}: {err}");
        assert!(err.contains(out) && err.contains(needle), "{out}: {err}");
        assert!(stdout(&o).is_empty(), "no summary: nothing ran");
    }
}

#[test]
fn bad_log_rate() {
    let dir = temp_dir("lograte");
    for rate in ["0", "-1", "500", "inf", "NaN"] {
        let o = vlm(&["run", "--no-log", "--log-rate", rate], &dir);
        assert_eq!(o.status.code(), Some(2), "{rate}");
        assert!(stderr(&o).contains("--log-rate"), "{}", stderr(&o));
    }
    let o = vlm(&["run", "--no-log", "--log-rate", "fast"], &dir);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn usage_errors_exit_2_and_help_exits_0() {
    let dir = temp_dir("usage");
    assert_eq!(vlm(&[], &dir).status.code(), Some(2));
    assert_eq!(vlm(&["fly"], &dir).status.code(), Some(2));
    assert_eq!(vlm(&["run", "--bogus"], &dir).status.code(), Some(2));
    assert_eq!(vlm(&["scenario", "moon"], &dir).status.code(), Some(2));
    assert_eq!(vlm(&["check"], &dir).status.code(), Some(2));
    let help = vlm(&["run", "--help"], &dir);
    assert_eq!(help.status.code(), Some(0));
    assert!(stdout(&help).contains("--log-rate"));
    assert!(stdout(&help).contains("130"));
    assert_eq!(vlm(&["--version"], &dir).status.code(), Some(0));
}

// ---- good input ----------------------------------------------------------------------

#[test]
fn scenario_paper_prints_every_field_and_round_trips() {
    let dir = temp_dir("paper");
    let o = vlm(&["scenario", "paper"], &dir);
    assert_eq!(o.status.code(), Some(0));
    let text = stdout(&o);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for key in ["name", "duration_s", "tank", "valve", "thruster", "commands", "integrator", "recorder"] {
        assert!(v.get(key).is_some(), "{key}");
    }
    assert_eq!(v["duration_s"], 600.0);
    fs::write(dir.join("p.json"), &text).unwrap();
    let c = vlm(&["check", "p.json"], &dir);
    assert_eq!(c.status.code(), Some(0), "{}", stderr(&c));
    assert!(stdout(&c).contains("p.json: ok"));
}

#[test]
fn schema_describes_the_format_and_rejects_unknown_fields() {
    let dir = temp_dir("schema");
    let o = vlm(&["schema"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert!(v["$schema"].as_str().unwrap_or("").contains("json-schema.org"));
    assert_eq!(v["additionalProperties"], serde_json::Value::Bool(false));
    for key in ["tank", "valve", "thruster", "commands", "integrator"] {
        assert!(v["properties"].get(key).is_some(), "{key}");
    }
}

#[test]
fn shipped_scenarios_are_valid() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut checked = 0;
    for entry in fs::read_dir(root.join("scenarios")).unwrap() {
        let f = entry.unwrap().path();
        if f.extension().is_none_or(|e| e != "json") {
            continue;
        }
        let o = vlm(&["check", f.to_str().unwrap()], &root);
        assert_eq!(o.status.code(), Some(0), "{}: {}", f.display(), stderr(&o));
        checked += 1;
    }
    assert!(checked >= 8, "{checked} shipped scenarios");
    // scenarios/paper.json is exactly what `vlm scenario paper` prints.
    let printed = stdout(&vlm(&["scenario", "paper"], &root));
    let shipped = fs::read_to_string(root.join("scenarios/paper.json")).unwrap();
    assert_eq!(printed, shipped);
}

/// `vlm scenario NAME` prints every built-in scenario in full: the file's scenario with every
/// field filled in (it parses back to the same scenario as the file), and an unknown name is
/// a usage error that lists the names.
#[test]
fn every_shipped_scenario_is_built_in() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = temp_dir("builtin");
    for name in ["single_thruster_step", "paper_energy", "eight_thrusters_dispersion_fault"] {
        let printed = stdout(&vlm(&["scenario", name], &root));
        let file = fs::read_to_string(root.join(format!("scenarios/{name}.json"))).unwrap();
        let from_file = vlm_core::scenario::Scenario::from_json(&file).unwrap();
        assert_eq!(vlm_core::scenario::Scenario::from_json(&printed).unwrap(), from_file, "{name}");
        assert_eq!(printed, format!("{}\n", from_file.to_json()), "{name}");
        // And it runs as written (shortened).
        let mut v: serde_json::Value = serde_json::from_str(&printed).unwrap();
        v["duration_s"] = 0.05.into();
        fs::write(dir.join("s.json"), v.to_string()).unwrap();
        let o = vlm(&["run", "s.json", "--no-log", "--quiet"], &dir);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
    }
    let o = vlm(&["scenario", "nope"], &root);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("nope") && err.contains("paper_energy") && err.contains("single_thruster_step"),
        "{err}"
    );
}

/// Every shipped layout runs from the CLI, with one thruster and valve topic per thruster
/// and each thruster's frame on /tf.
#[test]
fn shipped_layouts_run_with_a_topic_pair_per_thruster() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for (name, n) in [
        ("one_thruster", 1),
        ("two_thruster_yaw_couple", 2),
        ("six_thrusters", 6),
        ("eight_thrusters_dispersion_fault", 8),
    ] {
        let dir = temp_dir(name);
        let text = fs::read_to_string(root.join(format!("scenarios/{name}.json"))).unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["duration_s"] = 0.5.into();
        fs::write(dir.join("s.json"), v.to_string()).unwrap();
        let o = vlm(&["run", "--log-encoding", "json", "s.json", "-o", "s.mcap", "--quiet"], &dir);
        assert_eq!(o.status.code(), Some(0), "{name}: {}", stderr(&o));
        let (_, messages, _) = read_log(&dir.join("s.mcap"));
        let topics: std::collections::BTreeSet<&str> = messages.iter().map(|m| m.0.as_str()).collect();
        for c in 0..n {
            assert!(topics.contains(format!("/thruster/{c}").as_str()), "{name}: {topics:?}");
            assert!(topics.contains(format!("/valve/{c}").as_str()), "{name}: {topics:?}");
        }
        assert!(!topics.contains(format!("/thruster/{n}").as_str()), "{name}");
        let frames = messages.iter().filter(|m| m.0 == "/tf" && m.3["parent_frame_id"] == "body").count();
        assert_eq!(frames, n, "{name}");
        let control = messages.iter().find(|m| m.0 == "/control").unwrap();
        assert_eq!(control.3["thrust_command_n"].as_array().unwrap().len(), n, "{name}");
        fs::remove_dir_all(&dir).unwrap();
    }
}

/// A message read back: topic, sequence, log time, the decoded JSON.
type Logged = (String, u32, u64, serde_json::Value);

fn read_log(path: &Path) -> (mcap::Summary, Vec<Logged>, Vec<u8>) {
    let bytes = fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
    let mut messages = Vec::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        messages.push((m.channel.topic.clone(), m.sequence, m.log_time, v));
    }
    (summary, messages, bytes)
}

fn metadata(bytes: &[u8], summary: &mcap::Summary, name: &str) -> BTreeMap<String, String> {
    let index = summary.metadata_indexes.iter().find(|i| i.name == name).expect(name);
    mcap::read::metadata(bytes, index).unwrap().metadata
}

#[test]
fn run_writes_a_complete_log() {
    let dir = temp_dir("run");
    fs::write(dir.join("s.json"), short_scenario(1.0, "")).unwrap();
    let o = vlm(&["run", "--log-encoding", "json", "s.json", "-o", "log.mcap", "--json", "--quiet"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_str(stdout(&o).trim()).unwrap();
    assert_eq!(summary["simulated_time_s"], 1.0);
    assert!(summary["total_impulse_n_s"].as_f64().unwrap() > 0.0);
    let names: Vec<_> =
        fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(
        names.iter().all(|n| Path::new(n).extension().is_none_or(|e| e != "tmp")),
        "temporary file left: {names:?}"
    );

    let (s, messages, bytes) = read_log(&dir.join("log.mcap"));
    let stats = s.stats.as_ref().unwrap();
    assert_eq!(stats.message_count as usize, messages.len());
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut last: BTreeMap<String, (u32, u64)> = BTreeMap::new();
    for (topic, seq, t, _) in &messages {
        *counts.entry(topic.clone()).or_default() += 1;
        if let Some((s0, t0)) = last.get(topic) {
            assert_eq!(*seq, s0 + 1, "{topic}: sequence");
            assert!(t >= t0, "{topic}: log time decreased");
        } else {
            assert_eq!(*seq, 0);
        }
        last.insert(topic.clone(), (*seq, *t));
    }
    for (id, n) in &stats.channel_message_counts {
        assert_eq!(counts[&s.channels[id].topic], *n);
    }
    // 1 s at 100 Hz: t = 0, 0.01, ..., 0.99 and the final sample at 1 s.
    for topic in ["/tank", "/thruster/0", "/thruster/3", "/valve/2", "/attitude", "/control", "/totals"] {
        assert_eq!(counts[topic], 101, "{topic}");
    }
    // /tf: the attitude with every sample, and each thruster's frame once at t = 0.
    assert_eq!(counts["/tf"], 101 + 4);
    let frames: Vec<&serde_json::Value> =
        messages.iter().filter(|m| m.0 == "/tf" && m.3["parent_frame_id"] == "body").map(|m| &m.3).collect();
    assert_eq!(frames.len(), 4);
    // Thruster 1 of the paper layout: at (-0.025, -0.02, 0.07), pushing along +x (no rotation).
    assert_eq!(frames[1]["child_frame_id"], "thruster_1");
    assert_eq!(frames[1]["translation"]["x"], -0.025);
    assert_eq!(frames[1]["rotation"]["w"], 1.0);
    // Thruster 2 pushes along -y: a quarter turn about -z maps x onto -y.
    let half = std::f64::consts::FRAC_1_SQRT_2;
    assert!((frames[2]["rotation"]["z"].as_f64().unwrap() + half).abs() < 1e-11);
    assert_eq!(stats.message_end_time, 1_000_000_000);
    let tf = messages.iter().find(|m| m.0 == "/tf" && m.3["parent_frame_id"] != "body").unwrap();
    assert_eq!(tf.3["parent_frame_id"], "inertial");
    assert_eq!(tf.3["child_frame_id"], "body");
    assert_eq!(tf.3["rotation"]["w"], 1.0);
    let logs: Vec<_> = messages
        .iter()
        .filter(|m| m.0 == "/log")
        .map(|m| m.3["message"].as_str().unwrap().to_owned())
        .collect();
    assert!(logs.first().unwrap().contains("started"), "{logs:?}");
    assert!(logs.iter().any(|l| l.contains("attitude command")), "{logs:?}");
    assert!(logs.last().unwrap().contains("completed"), "{logs:?}");
    let start = metadata(&bytes, &s, "vlm.run");
    assert_eq!(start["version"], env!("CARGO_PKG_VERSION"));
    assert!(start["start_time_utc"].ends_with('Z'));
    let end = metadata(&bytes, &s, "vlm.summary");
    assert_eq!(end["status"], "completed");
    assert_eq!(end["simulated_time_s"], "1.0");
    assert_eq!(s.attachment_indexes.len(), 1);
    let a = mcap::read::attachment(&bytes, &s.attachment_indexes[0]).unwrap();
    assert_eq!(a.name, "scenario.json");
    let attached: serde_json::Value = serde_json::from_slice(&a.data).unwrap();
    assert_eq!(attached["duration_s"], 1.0);
    assert_eq!(attached["tank"]["initial_pressure_pa"], 500000.0, "defaults filled in");
    for schema in s.schemas.values() {
        let v: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(v["type"], "object", "{}", schema.name);
    }
}

#[test]
fn log_rate_and_pwm_detail() {
    let dir = temp_dir("rate");
    fs::write(dir.join("s.json"), short_scenario(0.5, "")).unwrap();
    let o = vlm(
        &[
            "run",
            "--log-encoding",
            "json",
            "s.json",
            "-o",
            "r.mcap",
            "--log-rate",
            "20",
            "--pwm-detail",
            "--quiet",
        ],
        &dir,
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let (_, messages, _) = read_log(&dir.join("r.mcap"));
    let count = |t: &str| messages.iter().filter(|m| m.0 == t).count();
    // State: t = 0, 0.05, ..., 0.45 and the end; valves: 100 period starts, the falling
    // edges (duties strictly between 0 and 1) and the end.
    assert_eq!(count("/tank"), 11);
    assert_eq!(count("/tf"), 11 + 4);
    assert!(count("/valve/0") > 101 + 50, "{}", count("/valve/0"));
    let volts: Vec<f64> =
        messages.iter().filter(|m| m.0 == "/valve/0").map(|m| m.3["voltage_v"].as_f64().unwrap()).collect();
    assert!(volts.contains(&0.0) && volts.contains(&12.0));
}

#[test]
fn existing_output_is_replaced_only_after_success() {
    let dir = temp_dir("replace");
    fs::write(dir.join("s.json"), short_scenario(0.2, "")).unwrap();
    fs::write(dir.join("out.mcap"), "old").unwrap();
    let o = vlm(&["run", "s.json", "-o", "out.mcap", "-q"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_ne!(fs::read(dir.join("out.mcap")).unwrap(), b"old");
}

#[test]
fn default_output_is_out_slash_name() {
    let dir = temp_dir("default");
    fs::write(dir.join("s.json"), short_scenario(0.1, "")).unwrap();
    let o = vlm(&["run", "s.json"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(dir.join("out/short.mcap").is_file());
    assert!(stdout(&o).contains("run summary: short (completed)"), "{}", stdout(&o));
    assert!(stderr(&o).contains("out/short.mcap"));
}

#[test]
fn numerical_failure_exits_1_and_keeps_a_finished_log() {
    let dir = temp_dir("failure");
    // A step bound below the integrator's 1e-14 s floor: the first step underflows, after
    // the first sample has been recorded.
    let extra = r#", "integrator": {"max_step_s": 1e-15}"#;
    fs::write(dir.join("s.json"), short_scenario(1.0, extra)).unwrap();
    fs::write(dir.join("out.mcap"), "old").unwrap();
    let o = vlm(&["run", "--log-encoding", "json", "s.json", "-o", "out.mcap"], &dir);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("numerical failure at t = "), "{err}");
    assert!(err.contains("out.partial.mcap"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(fs::read(dir.join("out.mcap")).unwrap(), b"old", "OUT left as it was");
    let (s, messages, bytes) = read_log(&dir.join("out.partial.mcap"));
    let last_log = messages.iter().rfind(|m| m.0 == "/log").unwrap();
    assert_eq!(last_log.3["level"], 4);
    assert!(last_log.3["message"].as_str().unwrap().contains("numerical failure"));
    assert_eq!(metadata(&bytes, &s, "vlm.summary")["status"], "failed");
}

#[cfg(unix)]
#[test]
fn sigint_exits_130_and_keeps_a_finished_log() {
    let dir = temp_dir("sigint");
    fs::write(dir.join("s.json"), short_scenario(ENDLESS_S, "")).unwrap();
    let child = Command::new(VLM)
        .args(["run", "--log-encoding", "json", "s.json", "-o", "out.mcap"])
        .current_dir(&dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until the run has observably produced samples. The log's preamble (header,
    // metadata, the scenario attachment, the schemas: 4.5 kB here) is written at the start;
    // past 64 KiB the temporary log holds chunks of samples too. The deadline only bounds a
    // run that never starts (it takes milliseconds); an endless run cannot finish before
    // the signal.
    let t0 = Instant::now();
    let written = |e: &fs::DirEntry| {
        e.file_name().to_string_lossy().ends_with(".tmp") && e.metadata().is_ok_and(|m| m.len() > 64 * 1024)
    };
    while !fs::read_dir(&dir).unwrap().any(|e| written(&e.unwrap())) {
        assert!(t0.elapsed() < Duration::from_secs(120), "the run did not start writing samples");
        thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(kill.success());
    // The run polls the flag once per PWM period (microseconds of work) and then finishes
    // the log: milliseconds; 60 s bounds it on a loaded machine, far below the endless run.
    let o = output_within(child, Duration::from_secs(60), "vlm run after SIGINT");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    assert!(!dir.join("out.mcap").exists());
    let (s, messages, bytes) = read_log(&dir.join("out.partial.mcap"));
    assert!(messages.iter().any(|m| m.0 == "/tank"));
    let last_log = messages.iter().rfind(|m| m.0 == "/log").unwrap();
    assert!(last_log.3["message"].as_str().unwrap().contains("interrupted"));
    assert_eq!(metadata(&bytes, &s, "vlm.summary")["status"], "interrupted");
}

#[test]
fn a_log_rate_between_periods_is_rounded_with_a_warning() {
    let dir = temp_dir("round");
    fs::write(dir.join("s.json"), short_scenario(0.5, "")).unwrap();
    let o = vlm(&["run", "--log-encoding", "json", "s.json", "-o", "r.mcap", "--log-rate", "30"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("warning: log rate 30 Hz rounded to 28.571428571428573 Hz"),
        "{}",
        stderr(&o)
    );
    let (_, messages, _) = read_log(&dir.join("r.mcap"));
    // Every 7 periods (35 ms): t = 0, 35, ..., 490 ms and the end.
    assert_eq!(messages.iter().filter(|m| m.0 == "/tank").count(), 16);
    let warning = messages.iter().find(|m| m.0 == "/log" && m.3["level"] == 3).expect("a warning on /log");
    assert!(warning.3["message"].as_str().unwrap().contains("rounded"));
}

#[test]
fn check_reports_every_bad_file() {
    let dir = temp_dir("checkmany");
    fs::write(dir.join("good.json"), short_scenario(1.0, "")).unwrap();
    fs::write(dir.join("bad1.json"), r#"{"duration_s": -1}"#).unwrap();
    fs::write(dir.join("bad2.json"), "{").unwrap();
    let o = vlm(&["check", "bad1.json", "good.json", "bad2.json"], &dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(stdout(&o).contains("good.json: ok"));
    let err = stderr(&o);
    assert!(err.contains("bad1.json: duration_s = -1") && err.contains("bad2.json:1:"), "{err}");
}

/// A valid but unstable RK4 step: `check` accepts the file and warns; `run` warns on stderr
/// and on `/log`, and completes.
#[test]
fn an_unstable_rk4_step_is_warned_about() {
    let dir = temp_dir("rk4warn");
    let extra = r#", "integrator": {"method": "rk4", "rk4_step_s": 0.001}"#;
    fs::write(dir.join("s.json"), short_scenario(0.2, extra)).unwrap();
    let o = vlm(&["check", "s.json"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("s.json: ok"));
    let err = stderr(&o);
    assert!(
        err.starts_with("warning: s.json: integrator.rk4_step_s = 0.001: RK4 is unstable above"),
        "{err}"
    );
    let o = vlm(&["run", "--log-encoding", "json", "s.json", "-o", "r.mcap"], &dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: integrator.rk4_step_s = 0.001"), "{}", stderr(&o));
    let (_, messages, _) = read_log(&dir.join("r.mcap"));
    let warning = messages.iter().find(|m| m.0 == "/log" && m.3["level"] == 3).expect("a warning on /log");
    assert!(warning.3["message"].as_str().unwrap().contains("rk4_step_s"));
    // The default step draws no warning.
    fs::write(dir.join("ok.json"), short_scenario(0.2, r#", "integrator": {"method": "rk4"}"#)).unwrap();
    let o = vlm(&["check", "ok.json"], &dir);
    assert_eq!((o.status.code(), stderr(&o)), (Some(0), String::new()));
    fs::remove_dir_all(&dir).unwrap();
}

/// The default log is protobuf: one `/state` message a sample (no `/valves` without
/// `--pwm-detail`), `/tf` and `/log` with Foxglove's schemas, every schema a
/// `FileDescriptorSet` naming its message, and the `vlm.*` numbers as `float` at the paper's
/// tolerance. Its content is checked field by field against the JSON log in
/// `tests/python/test_protobuf_log.py`, through the `mcap` package's protobuf decoder.
#[test]
fn the_default_log_is_protobuf_with_a_message_per_sample() {
    use prost::Message as _;
    let dir = temp_dir("protobuf");
    fs::write(dir.join("s.json"), short_scenario(1.0, "")).unwrap();
    for (args, valves) in [(&["--quiet"][..], 0), (&["--quiet", "--pwm-detail"][..], 1)] {
        let o = vlm(&[&["run", "s.json", "-o", "p.mcap"][..], args].concat(), &dir);
        assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
        let bytes = fs::read(dir.join("p.mcap")).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary section");
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        for (id, n) in &summary.stats.as_ref().unwrap().channel_message_counts {
            let ch = &summary.channels[id];
            assert_eq!(ch.message_encoding, "protobuf", "{}", ch.topic);
            let schema = ch.schema.as_ref().expect("a schema");
            assert_eq!(schema.encoding, "protobuf", "{}", ch.topic);
            let set = prost_types::FileDescriptorSet::decode(&schema.data[..]).unwrap();
            let (package, name) = schema.name.rsplit_once('.').unwrap();
            let file = set.file.last().unwrap();
            assert_eq!(file.package(), package, "{}", schema.name);
            assert!(file.message_type.iter().any(|m| m.name() == name), "{}", schema.name);
            counts.insert(ch.topic.clone(), *n);
        }
        assert_eq!(counts["/state"], 101, "1 s at 100 Hz and the final sample");
        assert_eq!(counts["/tf"], 101 + 4, "the body with every sample, the thrusters once");
        assert_eq!(counts.get("/valves").map_or(0, |n| u64::from(*n > 101)), valves, "{counts:?}");
        assert!(counts["/log"] >= 3, "start, the attitude command, the end");
        let start = metadata(&bytes, &summary, "vlm.run");
        assert_eq!(start["message_encoding"], "protobuf, vlm.* numbers as float");
    }
    // A precision is a protobuf choice: with JSON it is a usage error naming the flag.
    let o = vlm(&["run", "s.json", "--no-log", "--log-encoding", "json", "--log-precision", "double"], &dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("--log-precision = double: must be auto with --log-encoding json"),
        "{}",
        stderr(&o)
    );
}
