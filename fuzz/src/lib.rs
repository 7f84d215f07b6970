//! The checks behind the fuzz targets in `fuzz/fuzz_targets/`, shared with the stable
//! replay test `crates/vlm-core/tests/fuzz_corpus.rs`, which includes this file as a module
//! (`#[path]`): it may use only `std`, `vlm_core` and `serde_json`.
//!
//! Both targets feed a scenario document through the whole front end and, when it is
//! valid, through a short run ([`check_document`]). A panic anywhere is a finding, and so is
//! a broken contract, checked with `assert!`:
//!
//! - a document that [`Scenario::from_json`] accepts also passes [`Scenario::validate`],
//!   is accepted by [`Scenario::from_value`] with the same result, and survives
//!   [`Scenario::to_json`] and back unchanged;
//! - a valid scenario (after [`bound_run`]) sets up ([`Simulation::new`]) and its run either
//!   completes, with finite totals and at its duration, or stops with
//!   [`SimulationError::Integration`] (or at the step cap of [`bound_run`]), never with
//!   another error.
//!
//! libFuzzer's `-timeout` and `-rss_limit_mb` catch hangs and runaway memory.

use std::sync::OnceLock;

use serde_json::{Number, Value};
use vlm_core::scenario::Scenario;
use vlm_core::system::simulation::Discard;
use vlm_core::system::{CheckedScenario, Simulation, SimulationError};

/// What a fuzz target calls with each input.
pub type Target = fn(&[u8]) -> Outcome;

/// The fuzz targets by name (`fuzz/corpus/<name>`, `fuzz/artifacts/<name>`) and the function
/// each one calls with its input.
pub const TARGETS: [(&str, Target); 2] =
    [("scenario_json", scenario_json), ("scenario_overrides", scenario_overrides)];

/// How far a document got; the replay test counts them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Outcome {
    /// Not UTF-8 (the raw target only).
    NotUtf8,
    /// Rejected by [`Scenario::from_json`] (syntax, type, unknown field, shape or range) or by
    /// the run's check ([`CheckedScenario::new`]: an allocation that does not suit the layout).
    Rejected,
    /// Valid; the run stopped with a numerical failure ([`SimulationError::Integration`]).
    RunFailed,
    /// Valid; the run was stopped after [`MAX_STEP_ATTEMPTS`] (a legitimately long run).
    Capped,
    /// Valid; the run completed.
    Ran,
}

/// Longest simulated time of a run, s.
pub const MAX_DURATION_S: f64 = 0.05;
/// Most PWM periods of a run (a high `valve.pwm_frequency_hz` has many in 0.05 s).
pub const MAX_PWM_PERIODS: f64 = 20.0;
/// Lowest PWM frequency, Hz: one period fits in [`MAX_DURATION_S`].
pub const MIN_PWM_FREQUENCY_HZ: f64 = 1.0 / MAX_DURATION_S;
/// Smallest `integrator.max_step_s` and `integrator.rk4_step_s`, s.
pub const MIN_STEP_S: f64 = 1e-5;
/// A run stops after the PWM period in which its step attempts (accepted and rejected, all
/// channels) pass this: some 140 times the paper scenario's 0.05 s (728 attempts).
pub const MAX_STEP_ATTEMPTS: u64 = 100_000;

/// The `scenario_json` target: the input, as UTF-8, is a scenario document.
pub fn scenario_json(data: &[u8]) -> Outcome {
    match std::str::from_utf8(data) {
        Ok(text) => check_document(text),
        Err(_) => Outcome::NotUtf8,
    }
}

/// The `scenario_overrides` target: the input is a list of edits of the paper scenario's
/// document ([`overridden_paper`]); raw bytes rarely make a valid scenario, this mostly does.
pub fn scenario_overrides(data: &[u8]) -> Outcome {
    check_document(&overridden_paper(data).to_string())
}

/// Parses, validates, lists the warnings of and (when valid) runs one scenario document,
/// asserting the contracts listed in the module documentation.
///
/// # Panics
///
/// On a broken contract (or wherever vlm-core panics).
pub fn check_document(text: &str) -> Outcome {
    let scenario = match Scenario::from_json(text) {
        Ok(s) => s,
        Err(e) => {
            // The message is built for the user; it must not panic either.
            let _ = e.to_string();
            return Outcome::Rejected;
        }
    };
    if let Err(e) = scenario.validate() {
        panic!("from_json accepted a scenario that validate() rejects: {e}");
    }
    let value: Value = serde_json::from_str(text).expect("from_json accepted a document that is not JSON");
    assert_eq!(Scenario::from_value(&value).as_ref(), Ok(&scenario), "from_value disagrees with from_json");
    assert_eq!(
        Scenario::from_json(&scenario.to_json()).as_ref(),
        Ok(&scenario),
        "to_json -> from_json changed the scenario"
    );
    // The run's check (the allocator of the layout) may still refuse valid data, with a
    // message; what it accepts must set up.
    let checked = match CheckedScenario::new(scenario) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.to_string();
            return Outcome::Rejected;
        }
    };
    for w in checked.warnings() {
        let _ = w.to_string();
    }
    let mut bounded = checked.into_scenario();
    bound_run(&mut bounded);
    let bounded = match CheckedScenario::new(bounded) {
        Ok(c) => c,
        Err(e) => panic!("bound_run made the scenario invalid: {e}"),
    };
    let mut sim = match Simulation::new(&bounded) {
        Ok(sim) => sim,
        Err(e) => panic!("a checked scenario does not set up: {e}"),
    };
    // `run` period by period, to stop a long one (see `bound_run`); once finished, `run`
    // itself records the last sample and returns the summary.
    while !sim.finished() {
        match sim.step_period(&mut Discard) {
            Ok(()) => {}
            Err(e @ SimulationError::Integration { .. }) => {
                let _ = e.to_string();
                return Outcome::RunFailed;
            }
            Err(e) => panic!("a valid scenario's run failed with {e:?}"),
        }
        let stats = sim.stats();
        if stats.accepted_steps + stats.rejected_steps > MAX_STEP_ATTEMPTS {
            return Outcome::Capped;
        }
    }
    match sim.run(&mut Discard) {
        Ok(s) => {
            let totals = [
                ("simulated_time_s", s.simulated_time_s),
                ("total_impulse_n_s", s.total_impulse_n_s),
                ("propellant_expelled_kg", s.propellant_expelled_kg),
                ("propellant_used_kg", s.propellant_used_kg),
                ("final_tank_pressure_pa", s.final_tank_pressure_pa),
                ("final_tank_propellant_kg", s.final_tank_propellant_kg),
            ];
            for (name, v) in totals {
                assert!(v.is_finite(), "the run completed with {name} = {v}");
            }
            let d = bounded.scenario().duration_s;
            assert!(
                (s.simulated_time_s - d).abs() <= 1e-12 * d,
                "the run stopped at {} s of {d} s",
                s.simulated_time_s
            );
            Outcome::Ran
        }
        Err(e @ SimulationError::Integration { .. }) => {
            let _ = e.to_string();
            Outcome::RunFailed
        }
        Err(e) => panic!("a valid scenario's run failed with {e:?}"),
    }
}

/// Bounds the work of a run, so that a run takes milliseconds, not seconds: the fuzzers look
/// for panics, hangs and runaway memory, not for long legitimate runs. Each clamp keeps a
/// valid scenario valid:
///
/// - `duration_s` at most [`MAX_DURATION_S`] (0.05 s) and at most [`MAX_PWM_PERIODS`] (20)
///   PWM periods: the run loop does a fixed amount of work per period (four channels, each
///   integrated to its falling edge and on to the period's end), so periods are the first
///   measure of a run's length; a PWM frequency of 1 MHz would have 50,000 in 0.05 s;
/// - `valve.pwm_frequency_hz` at least [`MIN_PWM_FREQUENCY_HZ`] (20 Hz): one period fits
///   in the run, and the step budget of a segment stays vlm-core's fixed 50,000 steps
///   (`STEPS_PER_SEGMENT`; vlm-core raises it to `2 / (f_PWM max_step_s)` for long periods).
///   Raising it keeps `recorder.rate_hz <= pwm_frequency_hz` valid;
/// - `integrator.max_step_s` and `integrator.rk4_step_s` at least [`MIN_STEP_S`] (1e-5 s,
///   half the default RK4 step): both force a number of steps per simulated second, and
///   `max_step_s` also sets the step budget above. At these floors they force at most
///   4 channels x 0.05 s / 1e-5 s = 20,000 steps, where the paper scenario's 0.05 s takes
///   728 attempts.
///
/// And [`check_document`] stops the run after the period in which its step attempts pass
/// [`MAX_STEP_ATTEMPTS`] (100,000): parameters that make the model absurdly stiff, within
/// vlm-core's step budget, can cost ~600,000 attempts (seconds) for the first 5 ms period.
/// One period is the finest grain (the observer is polled once per period), so such a
/// period still runs to its end; libFuzzer's `-timeout` is set above it.
///
/// Not bounded: the tolerances (`rtol >= 1e-13`, `atol_scale >= 1e-6` by validation; an
/// order-5 method takes some `rtol^(-1/5)` steps, 25x more at 1e-13 than at 1e-6); the recorder costs one model evaluation per
/// sample (at most one per period, plus one per PWM edge with `pwm_edges`), and the
/// observer keeps nothing; the commands are bounded by the input's length.
pub fn bound_run(s: &mut Scenario) {
    s.valve.pwm_frequency_hz = s.valve.pwm_frequency_hz.max(MIN_PWM_FREQUENCY_HZ);
    s.duration_s = s.duration_s.min(MAX_DURATION_S).min(MAX_PWM_PERIODS / s.valve.pwm_frequency_hz);
    s.integrator.max_step_s = s.integrator.max_step_s.max(MIN_STEP_S);
    s.integrator.rk4_step_s = s.integrator.rk4_step_s.max(MIN_STEP_S);
}

/// Reads the input of [`overridden_paper`]; past its end every read is 0.
struct Reader<'a> {
    data: &'a [u8],
}

impl Reader<'_> {
    fn u8(&mut self) -> u8 {
        match self.data.split_first() {
            Some((b, rest)) => {
                self.data = rest;
                *b
            }
            None => 0,
        }
    }

    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }

    fn u64(&mut self) -> u64 {
        let mut b = [0; 8];
        for x in &mut b {
            *x = self.u8();
        }
        u64::from_le_bytes(b)
    }
}

/// Most edits of one input.
const MAX_EDITS: usize = 64;

/// Enumerations whose string values may replace one another.
const STRING_GROUPS: [&[&str]; 3] =
    [&["dopri5", "rosenbrock", "rk4"], &["linearized", "antoine"], &["flow_consistent", "saturation"]];

/// Whole values for the tagged and optional parts of the format (JSON pointer, value).
fn fragments() -> [(&'static str, Value); 9] {
    use serde_json::json;
    [
        ("/heater_drive", json!({"mode": "constant_power", "power_w": 0.05})),
        ("/heater_drive", json!({"mode": "constant_voltage", "voltage_v": 1.0})),
        (
            "/heater_drive",
            json!({"mode": "set_point", "temperature_k": 400.0, "gain_w_k": 0.01, "max_power_w": 0.25}),
        ),
        (
            "/thruster/linearization",
            json!({"explicit": {"alpha1": 0.048, "beta1": 626.99, "alpha2": 0.0023, "beta2": 62.17}}),
        ),
        ("/thruster/linearization", json!({"taylor": {"p_s_pa": 3.0e5}})),
        ("/thruster/knee_pressure_pa", json!(5.0e4)),
        ("/thruster/knee_pressure_pa", Value::Null),
        ("/valve_control/integral_limit_v", Value::Null),
        ("/valve_control/integral_limit_v", json!(1.0)),
    ]
}

/// A command of each kind at `at_s`.
fn command(kind: u8, at_s: f64) -> Value {
    use serde_json::json;
    match kind % 3 {
        0 => json!({"kind": "thrust", "at_s": at_s, "thrust_n": [1e-3, 5e-4, 0.0, 1.25e-3]}),
        1 => json!({"kind": "duty", "at_s": at_s, "duty": [0.5, 1.0, 0.0, 0.25]}),
        _ => json!({"kind": "attitude", "at_s": at_s, "roll_deg": 10.0, "pitch_deg": -5.0, "yaw_deg": 30.0}),
    }
}

/// The leaves of a document that edits change, as JSON pointers.
#[derive(Default)]
struct Leaves {
    numbers: Vec<String>,
    bools: Vec<String>,
    /// With the index of their group in [`STRING_GROUPS`].
    strings: Vec<(String, usize)>,
    /// Object members, which removing leaves at their default.
    members: Vec<String>,
}

impl Leaves {
    fn of(v: &Value) -> Self {
        let mut leaves = Self::default();
        leaves.walk(v, &mut String::new());
        leaves
    }

    fn walk(&mut self, v: &Value, at: &mut String) {
        match v {
            Value::Number(_) => self.numbers.push(at.clone()),
            Value::Bool(_) => self.bools.push(at.clone()),
            Value::String(s) => {
                if let Some(g) = STRING_GROUPS.iter().position(|g| g.contains(&s.as_str())) {
                    self.strings.push((at.clone(), g));
                }
            }
            Value::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    let len = at.len();
                    at.push('/');
                    at.push_str(&i.to_string());
                    self.walk(item, at);
                    at.truncate(len);
                }
            }
            Value::Object(map) => {
                for (k, item) in map {
                    let len = at.len();
                    at.push('/');
                    at.push_str(&k.replace('~', "~0").replace('/', "~1"));
                    self.members.push(at.clone());
                    self.walk(item, at);
                    at.truncate(len);
                }
            }
            Value::Null => {}
        }
    }
}

fn pick<T>(items: &[T], i: usize) -> Option<&T> {
    if items.is_empty() { None } else { items.get(i % items.len()) }
}

/// A new value for a number that was `old` (an integer if `old` is one), from a mode byte
/// and eight bytes of payload: scaled, nudged, negated, zeroed, raw bits, powers of ten.
fn new_number(old: &Number, mode: u8, payload: u64) -> Option<Number> {
    let signed_byte = f64::from((payload as u8).cast_signed());
    if old.is_u64() || old.is_i64() {
        let old = old.as_i64().unwrap_or(i64::MAX);
        return Some(match mode % 5 {
            0 => Number::from(payload % 8),
            1 => Number::from(payload as u32),
            2 => Number::from(payload),
            3 => Number::from(old.saturating_add(i64::from((payload as u8).cast_signed()))),
            _ => Number::from(-i64::from(payload as u8)),
        });
    }
    let x = old.as_f64().unwrap_or(0.0);
    let v = match mode % 10 {
        0 => x * signed_byte.div_euclid(4.0).exp2(),
        1 => x * (1.0 + 0.5 * f64::from((payload as u16).cast_signed()) / 32768.0),
        2 => f64::from_bits(payload),
        3 => 0.0,
        4 => -x,
        5 => f64::from((payload as u32).cast_signed()),
        6 => 10f64.powf(signed_byte % 40.0),
        7 => f64::from_bits(x.to_bits().wrapping_add(u64::from(payload as u8)).wrapping_sub(128)),
        8 => x * 10f64.powf(signed_byte / 16.0),
        _ => -(10f64.powf(signed_byte % 40.0)),
    };
    Number::from_f64(v)
}

/// The paper scenario's document (every field written out) after the edits that `data`
/// encodes, one after another: each edit is an opcode byte followed by its operands (bytes
/// past the end read as 0):
///
/// - a number (opcodes 0-7 and 15 mod 16): which (u16), how (u8), payload (u64), see
///   [`new_number`];
/// - 8: toggle a boolean (u8); 9: another value of an enumeration (u8, u8);
/// - 10: a tagged or optional part replaced whole (u8): the heater drive's modes, the
///   linearisation's sources, `knee_pressure_pa` and `integral_limit_v` set or `null`;
/// - 11: a field removed (u16), which then takes its default;
/// - 12: the command times scaled by `2^-k` (u8), to bring them into the run;
/// - 13: a command of a kind (u8) inserted at `at_s = n 1e-5 s` (u16), in time order;
/// - 14: a command removed (u8).
pub fn overridden_paper(data: &[u8]) -> Value {
    static PAPER: OnceLock<(Value, Leaves)> = OnceLock::new();
    let (paper, paper_leaves) = PAPER.get_or_init(|| {
        let doc = serde_json::to_value(Scenario::paper()).unwrap_or(Value::Null);
        let leaves = Leaves::of(&doc);
        (doc, leaves)
    });
    let mut doc = paper.clone();
    // The leaves change only with the document's structure (edits 10 to 14): the paper's
    // until then.
    let (mut own_leaves, mut restructured) = (None, false);
    let mut r = Reader { data };
    for _ in 0..MAX_EDITS {
        if r.data.is_empty() {
            break;
        }
        if restructured {
            own_leaves = Some(Leaves::of(&doc));
        }
        let leaves = own_leaves.as_ref().unwrap_or(paper_leaves);
        let op = r.u8() % 16;
        restructured = (10..=14).contains(&op);
        match op {
            8 => {
                if let Some(Value::Bool(b)) =
                    pick(&leaves.bools, r.u8().into()).and_then(|p| doc.pointer_mut(p))
                {
                    *b = !*b;
                }
            }
            9 => {
                let (i, j) = (r.u8(), r.u8());
                if let Some((p, g)) = pick(&leaves.strings, i.into()) {
                    let group = STRING_GROUPS[*g];
                    if let Some(v) = doc.pointer_mut(p) {
                        *v = Value::from(group[usize::from(j) % group.len()]);
                    }
                }
            }
            10 => {
                let all = fragments();
                if let Some((p, v)) = pick(&all, r.u8().into())
                    && let Some(slot) = doc.pointer_mut(p)
                {
                    *slot = v.clone();
                }
            }
            11 => {
                if let Some(p) = pick(&leaves.members, r.u16().into())
                    && let Some((parent, key)) = p.rsplit_once('/')
                    && let Some(Value::Object(map)) = doc.pointer_mut(parent)
                {
                    map.remove(&key.replace("~1", "/").replace("~0", "~"));
                }
            }
            12..=14 => {
                let Some(Value::Array(commands)) = doc.get_mut("commands") else { continue };
                edit_commands(commands, op, &mut r);
            }
            _ => {
                let (i, mode, payload) = (r.u16(), r.u8(), r.u64());
                if let Some(Value::Number(n)) =
                    pick(&leaves.numbers, i.into()).and_then(|p| doc.pointer_mut(p))
                    && let Some(new) = new_number(n, mode, payload)
                {
                    *n = new;
                }
            }
        }
    }
    doc
}

fn edit_commands(commands: &mut Vec<Value>, op: u8, r: &mut Reader<'_>) {
    let at = |c: &Value| c.get("at_s").and_then(Value::as_f64).unwrap_or(0.0);
    match op {
        12 => {
            let scale = (-f64::from(r.u8() % 32)).exp2();
            for c in commands.iter_mut() {
                let new = Number::from_f64(at(c) * scale);
                if let (Some(slot), Some(n)) = (c.get_mut("at_s"), new) {
                    *slot = Value::Number(n);
                }
            }
        }
        13 => {
            let (kind, n) = (r.u8(), r.u16());
            let at_s = f64::from(n) * 1e-5;
            let i = commands.iter().position(|c| at(c) > at_s).unwrap_or(commands.len());
            commands.insert(i, command(kind, at_s));
        }
        _ => {
            let i = usize::from(r.u8());
            if !commands.is_empty() {
                commands.remove(i % commands.len());
            }
        }
    }
}
