//! The scenario format: everything a run needs, as plain serde structs whose defaults are
//! the paper's simulation (Section V, Table III). A scenario file holds only what differs.
//!
//! [`Scenario::paper`] (= `Scenario::default()`) is the built-in paper scenario:
//! - 0-180 s: a sequence of equal thrust commands to all four valve loops, from 0.25 mN to
//!   the maximum 1.25 mN and back, with a pause (attitude control off; equal thrusts give
//!   no torque);
//! - 180-600 s: attitude commands, slews about each body axis with holds, then back to the
//!   initial attitude.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use thiserror::Error;

pub mod builtin;
mod layout;

pub use layout::{
    OverrideError, ResolveError, ResolvedThruster, ThrusterSpec, merge, paper_thrusters, resolve,
    rewrite_geometry,
};

use crate::attitude::{AllocationMethod, AttitudeError, AttitudePd, MAX_THRUSTERS, RigidBodyParams};
use crate::control::{HeaterDrive, ThrustPiParams};
use crate::faults::Fault;
use crate::saturation::SaturationCurve;

/// Chip temperatures of the measurements behind the vapour-volume fit (16)-(17), K
/// (paper Section II-B2: 383-413 K).
pub const FIT_16_TEMPERATURE_K: (f64, f64) = (383.0, 413.0);
use crate::tank::TankParams;
use crate::thruster::ThrusterParams;
use crate::validate::{self, ParameterError};
use crate::valve::ValveParams;

/// What went wrong with a scenario.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScenarioError {
    /// A value out of range.
    #[error(transparent)]
    Parameter(#[from] ParameterError),
    /// The text is not a valid scenario document: bad JSON syntax, a wrong type, an unknown
    /// field, a number out of range for f64.
    #[error("{}", json_message(*line, *column, field, message))]
    Json {
        /// Line, 1-based (0 for a document given as a JSON value).
        line: usize,
        /// Column, 1-based (0 for a JSON value).
        column: usize,
        /// Dotted path of the field where deserialisation stopped (empty at the top level).
        field: String,
        /// serde's message, with a hint where one helps.
        message: String,
    },
    /// A field of an older scenario format, with how to rewrite it.
    #[error("{field}: {message}")]
    Renamed {
        /// The old field.
        field: String,
        /// What replaced it and the rewrite of the given value.
        message: String,
    },
    /// A JSON array where the scenario has an object (serde would fill it positionally).
    #[error(
        "{}: expected a JSON object with named fields, found {found}",
        if field.is_empty() { "(top level)" } else { field.as_str() }
    )]
    Shape {
        /// Dotted field path.
        field: String,
        /// What was found.
        found: &'static str,
    },
}

impl ScenarioError {
    fn json(field: &str, e: &serde_json::Error, text: Option<&str>) -> Self {
        let (line, column) = (e.line(), e.column());
        let full = e.to_string();
        let suffix = format!(" at line {line} column {column}");
        let mut message = full.strip_suffix(&suffix).unwrap_or(&full).to_owned();
        message.push_str(&hint(&message, text.unwrap_or(""), line, column));
        Self::Json { line, column, field: known_path(field), message }
    }
}

fn json_message(line: usize, column: usize, field: &str, message: &str) -> String {
    if line == 0 {
        // A document given as a value: no position, the field path leads.
        return if field.is_empty() { message.to_owned() } else { format!("{field}: {message}") };
    }
    let at = format!(" at line {line}, column {column}");
    let field = if field.is_empty() { String::new() } else { format!(" (field {field})") };
    format!("invalid scenario JSON{at}{field}: {message}")
}

/// The path without the segments serde_path_to_error could not name (`?`).
fn known_path(path: &str) -> String {
    let mut p = path;
    while let Some(rest) = p.strip_suffix(".?").or_else(|| p.strip_suffix('?')) {
        p = rest;
    }
    if p == "." { String::new() } else { p.to_owned() }
}

/// A hint for serde messages that do not say what is allowed.
fn hint(message: &str, text: &str, line: usize, column: usize) -> String {
    if message.starts_with("number out of range") {
        return " (numbers must be finite: JSON has no NaN or infinity, and this one overflows f64)"
            .to_owned();
    }
    if message.starts_with("expected value") {
        let rest = text
            .lines()
            .nth(line.saturating_sub(1))
            .and_then(|l| l.get(column.saturating_sub(1)..))
            .unwrap_or("")
            .trim_start_matches('-');
        for word in ["NaN", "nan", "Infinity", "infinity", "inf"] {
            if rest.starts_with(word) {
                return format!(" (`{word}` is not a JSON number: numbers must be finite)");
            }
        }
    }
    String::new()
}

/// Checks that every object of the scenario is an object in the document (not an array),
/// walking both values; `field` is left at the offending path.
fn same_shape(
    given: &serde_json::Value,
    canonical: &serde_json::Value,
    field: &mut String,
) -> Result<(), &'static str> {
    use serde_json::Value;
    match (given, canonical) {
        (Value::Object(g), Value::Object(c)) => {
            for (k, v) in g {
                if let Some(cv) = c.get(k) {
                    let len = field.len();
                    if !field.is_empty() {
                        field.push('.');
                    }
                    field.push_str(k);
                    same_shape(v, cv, field)?;
                    field.truncate(len);
                }
            }
            Ok(())
        }
        (Value::Array(g), Value::Array(c)) => {
            for (i, (v, cv)) in g.iter().zip(c).enumerate() {
                let len = field.len();
                field.push('[');
                field.push_str(&i.to_string());
                field.push(']');
                same_shape(v, cv, field)?;
                field.truncate(len);
            }
            Ok(())
        }
        (Value::Array(_), Value::Object(_)) => Err("an array"),
        (_, Value::Object(_)) if field.is_empty() => Err("a non-object value"),
        _ => Ok(()),
    }
}

/// Whose body the thrusters push.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum BodyModel {
    /// vlm's rigid body (8): attitude dynamics and the attitude controller (37).
    #[default]
    Rigid,
    /// Another simulator's body: vlm integrates the tank, valves, chambers and chips only;
    /// the attitude stays at `initial` (no dynamics, no attitude controller), and each sample
    /// gives every thruster's force and torque and the exact impulse so far, for the other
    /// simulator's body to take.
    External,
}

impl BodyModel {
    /// Whether this is vlm's own rigid body.
    pub fn is_rigid(&self) -> bool {
        *self == Self::Rigid
    }
}

/// One timed command; each holds until the next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    /// Thrust references for the valve loops, N, one per thruster (attitude control off).
    Thrust {
        /// Start time, s.
        at_s: f64,
        /// Reference thrust of each thruster, N (as many as `thrusters`).
        thrust_n: Vec<f64>,
    },
    /// Open-loop PWM duties, one per valve, bypassing the PI loops (attitude control
    /// off): for valve characterisation and single-pulse studies.
    Duty {
        /// Start time, s.
        at_s: f64,
        /// Duty of each valve, in [0, 1] (as many as `thrusters`).
        duty: Vec<f64>,
    },
    /// A fault of one thruster from this time on (docs/model.md, faults); the controllers
    /// are not told.
    Fault {
        /// Start time, s.
        at_s: f64,
        /// Index of the thruster in `thrusters`.
        thruster: usize,
        /// What fails.
        fault: Fault,
        /// Whether fault detection isolates the thruster at once: the allocation then stops
        /// using it (its limit becomes 0, and the least-squares method takes over from the
        /// closed form, which needs all four). Default `false`: nobody knows, the
        /// controllers go on as if it were healthy.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        isolated: bool,
    },
    /// An attitude target as ZYX Euler angles, deg: the PD law (37) and the allocation set
    /// the thrust references.
    Attitude {
        /// Start time, s.
        at_s: f64,
        /// Roll (about body x), deg.
        roll_deg: f64,
        /// Pitch (about y), deg.
        pitch_deg: f64,
        /// Yaw (about z), deg.
        yaw_deg: f64,
    },
    /// A body torque demand, N m, body axes: the allocation sets the thrust references
    /// (the PD law is bypassed), at the attitude law's rate.
    Torque {
        /// Start time, s.
        at_s: f64,
        /// Torque demand `[x, y, z]`, N m.
        torque_n_m: [f64; 3],
    },
    /// Open-loop valve on-times for the next PWM period, one per valve, bypassing the PI
    /// loops: valve `i` is driven for `on_time_s[i]` (at most one period) from the start of
    /// the period, then shut until the next command (the way a flight computer drives a
    /// valve; Basilisk's thruster on-time command, period by period).
    OnTime {
        /// Start time, s.
        at_s: f64,
        /// On-time of each valve in the period, s, in [0, 1 / valve.pwm_frequency_hz] (as
        /// many as `thrusters`).
        on_time_s: Vec<f64>,
    },
    /// The heater drive of one thruster from this time on (a constant power or voltage, or
    /// any controller of `heater_drive`); without `drive`, the thruster's own drive of the
    /// scenario again.
    Heater {
        /// Start time, s.
        at_s: f64,
        /// Index of the thruster in `thrusters`.
        thruster: usize,
        /// The drive; left out: the scenario's own for this thruster.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        drive: Option<HeaterDrive>,
    },
}

/// `$body` with `$at` bound to the `at_s` of whichever kind `$command` is (the one list of
/// the kinds for both accessors).
macro_rules! with_at_s {
    ($command:expr, $at:ident => $body:expr) => {
        match $command {
            Command::Thrust { at_s: $at, .. }
            | Command::Duty { at_s: $at, .. }
            | Command::Attitude { at_s: $at, .. }
            | Command::Fault { at_s: $at, .. }
            | Command::Torque { at_s: $at, .. }
            | Command::OnTime { at_s: $at, .. }
            | Command::Heater { at_s: $at, .. } => $body,
        }
    };
}

impl Command {
    /// Start time, s.
    pub fn at_s(&self) -> f64 {
        with_at_s!(self, at => *at)
    }

    /// The same command at time `t_s`.
    #[must_use]
    pub fn at(mut self, t_s: f64) -> Self {
        with_at_s!(&mut self, at => *at = t_s);
        self
    }
}

/// Attitude controller settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct AttitudeControlParams {
    /// Gains of the PD law (37).
    pub gains: AttitudePd,
    /// Thrust limit of the allocation, N, for every thruster without its own
    /// (`thrusters[i].max_thrust_n`). Paper: 1.25e-3.
    pub max_thrust_n: f64,
    /// The PD law runs every this many PWM periods (1: at the PWM rate, 200 Hz).
    pub period_divider: u32,
    /// How the PD law's torque becomes thrusts (docs/model.md, allocation): `auto` (the
    /// paper's closed form for four thrusters that positively span R^3, bounded least
    /// squares otherwise), `minimum_thrust` or `least_squares`.
    pub allocation: AllocationMethod,
}

impl Default for AttitudeControlParams {
    fn default() -> Self {
        Self {
            gains: AttitudePd::default(),
            max_thrust_n: 1.25e-3,
            period_divider: 1,
            allocation: AllocationMethod::Auto,
        }
    }
}

impl Scenario {
    /// Whether a run accounts for energy: `recorder.energy`, or a thruster whose chip has
    /// the energy balance (`thermal.model = "energy_balance"`).
    pub fn energy_accounting(&self) -> bool {
        use crate::thruster::ChipThermalModel;
        self.recorder.energy
            || self.thruster.thermal.model == ChipThermalModel::EnergyBalance
            || self
                .resolved_thrusters()
                .is_ok_and(|r| r.iter().any(|t| t.thruster.thermal.model == ChipThermalModel::EnergyBalance))
    }
}

/// Initial conditions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct InitialConditions {
    /// Initial roll, deg.
    pub roll_deg: f64,
    /// Initial pitch, deg.
    pub pitch_deg: f64,
    /// Initial yaw, deg.
    pub yaw_deg: f64,
    /// Initial body rate, rad/s.
    pub rate_rad_s: [f64; 3],
    /// Initial chip temperature, K (chambers start dry and evacuated). Default 400 K: the
    /// thrusters are preheated, as they would be before firing.
    pub chip_temperature_k: f64,
}

impl Default for InitialConditions {
    fn default() -> Self {
        Self { roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0, rate_rad_s: [0.0; 3], chip_temperature_k: 400.0 }
    }
}

/// A valid scenario value that will give wrong results: see [`Scenario::warnings`].
#[derive(Debug, Clone, PartialEq, Serialize)]
#[non_exhaustive]
pub struct ScenarioWarning {
    /// Dotted path of the field.
    pub field: String,
    /// Its value (NaN for a field that is not a number).
    pub value: f64,
    /// What goes wrong, and the value that would not.
    pub message: String,
}

impl ScenarioWarning {
    /// A warning on `field` (its dotted path) with its value and what goes wrong.
    pub fn new(field: &str, value: f64, message: String) -> Self {
        Self { field: field.to_owned(), value, message }
    }
}

impl std::fmt::Display for ScenarioWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.value.is_nan() {
            // A warning about a field that is not a number (the value is in the message).
            write!(f, "{}: {}", self.field, self.message)
        } else {
            write!(f, "{} = {}: {}", self.field, self.value, self.message)
        }
    }
}

/// Integration method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Dormand-Prince 5(4), adaptive.
    #[default]
    Dopri5,
    /// Rosenbrock 2(3), L-stable, adaptive.
    Rosenbrock,
    /// Classical RK4 with a fixed step.
    Rk4,
}

/// How the state is split among integrators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Coupling {
    /// Each channel on its own integrator with the tank pressure lagged by one period,
    /// the body after them under the period's mean torque (fast; docs/model.md §10).
    #[default]
    Partitioned,
    /// The whole state on one integrator between the PWM edges: the tank pressure, the
    /// thrust torques and the body exactly coupled at every instant; no event location
    /// (plunger contacts are handled by the constrained valve rates). The reference the
    /// partitioned stepping is measured against (docs/validation.md); several times slower.
    Coupled,
}

/// How PWM periods are advanced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Stepping {
    /// Every channel integrated over every period, edges and events located (the
    /// reference).
    #[default]
    Exact,
    /// Most periods taken from a model of each channel's PWM period map, fitted to the
    /// periods integrated and checked against them (docs/model.md §10c); within 1e-4 of the
    /// total impulse of exact stepping (the accuracy contract, docs/validation.md §13).
    /// Partitioned coupling only: with `coupled` or `recorder.pwm_edges` every period is
    /// exact, with a warning.
    Fast,
}

/// Integrator settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct IntegratorParams {
    /// Method.
    pub method: Method,
    /// Relative tolerance (adaptive methods).
    pub rtol: f64,
    /// Multiplies the per-component absolute tolerances
    /// (`system::model::absolute_tolerance`, listed in `docs/model.md`).
    pub atol_scale: f64,
    /// Largest step, s.
    pub max_step_s: f64,
    /// Step of the fixed-step method, s (an upper bound: every PWM segment is divided into
    /// equal steps no longer than this).
    pub rk4_step_s: f64,
    /// How the state is split among integrators (default `partitioned`).
    pub coupling: Coupling,
    /// `exact` (default) or `fast` (docs/model.md §10c).
    pub stepping: Stepping,
}

impl Default for IntegratorParams {
    fn default() -> Self {
        Self {
            method: Method::Dopri5,
            rtol: 1e-6,
            atol_scale: 1.0,
            max_step_s: 5e-3,
            rk4_step_s: 2e-5,
            coupling: Coupling::Partitioned,
            stepping: Stepping::Exact,
        }
    }
}

/// Recorder settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RecorderParams {
    /// Sampling rate, Hz: rounded to a whole number of PWM periods (samples are taken at
    /// period boundaries, where the controllers sample too). Default 100 Hz.
    pub rate_hz: f64,
    /// Also sample at every PWM edge (valve detail).
    pub pwm_edges: bool,
    /// Account for energy (the heaters', the coils', the chips' loss and the propellant's
    /// heat, as quadratures; the summary's `energy`) with eq. (23) too; on by itself with
    /// `thermal.model = "energy_balance"`. The trajectory is the same bits either way.
    pub energy: bool,
}

impl Default for RecorderParams {
    fn default() -> Self {
        Self { rate_hz: 100.0, pwm_edges: false, energy: false }
    }
}

/// How often the recorder samples: every `every_periods` PWM periods, i.e. at `rate_hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decimation {
    /// PWM periods between two samples (at least 1).
    pub every_periods: u64,
    /// The rate that gives, Hz (`f_pwm / every_periods`).
    pub rate_hz: f64,
}

impl RecorderParams {
    /// The one decimation rule of the recorder (the core's run loop, the CLI's log and
    /// Python's signals all use it): `rate_hz` rounded to a whole number of PWM periods of
    /// `1 / f_pwm_hz`, at least one. A rate above the PWM frequency samples every period
    /// (the scenario's field is valid then, with a warning: [`Scenario::warnings`]).
    pub fn decimation(&self, f_pwm_hz: f64) -> Decimation {
        let every_periods = ((f_pwm_hz / self.rate_hz).round() as u64).max(1);
        Decimation { every_periods, rate_hz: f_pwm_hz / every_periods as f64 }
    }

    /// Checks a rate that a caller asks for explicitly (`vlm run --log-rate`), named `field`:
    /// it must be one the recorder can meet, at most one sample per PWM period of
    /// `1 / f_pwm_hz`.
    ///
    /// # Errors
    ///
    /// A [`ParameterError`] naming `field`, the value and the allowed range.
    pub fn check_requested_rate(field: &str, rate_hz: f64, f_pwm_hz: f64) -> Result<(), ParameterError> {
        if rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= f_pwm_hz {
            return Ok(());
        }
        Err(ParameterError::new(
            field,
            rate_hz,
            format!("finite, > 0 and <= the PWM frequency {f_pwm_hz} Hz (valve.pwm_frequency_hz)"),
        ))
    }
}

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name, for logs.
    pub name: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// The shared tank.
    pub tank: TankParams,
    /// The valve of every thruster (each may override fields: `thrusters[i].valve`).
    pub valve: ValveParams,
    /// The thruster (chamber, nozzle, heater) of every thruster (overrides:
    /// `thrusters[i].thruster`).
    pub thruster: ThrusterParams,
    /// The spacecraft.
    pub spacecraft: RigidBodyParams,
    /// Whose body the thrusters push: vlm's rigid body (`rigid`, the default), or another
    /// simulator's (`external`: the propulsion alone, docs/model.md §9, propulsion-only mode).
    #[serde(default, skip_serializing_if = "BodyModel::is_rigid")]
    pub body: BodyModel,
    /// The thrusters (1 to 16): where each sits and points, and what it overrides of the
    /// shared `valve`, `thruster` and `heater_drive`. All draw from the one tank.
    pub thrusters: Vec<ThrusterSpec>,
    /// Heater drive of every thruster (overrides: `thrusters[i].heater_drive`).
    pub heater_drive: HeaterDrive,
    /// The valves' PI thrust controllers (38).
    pub valve_control: ThrustPiParams,
    /// The attitude controller (37).
    pub attitude_control: AttitudeControlParams,
    /// Initial conditions.
    pub initial: InitialConditions,
    /// Timed commands, in increasing time; the first at 0 s.
    pub commands: Vec<Command>,
    /// Integrator.
    pub integrator: IntegratorParams,
    /// Recorder.
    pub recorder: RecorderParams,
}

impl Default for Scenario {
    fn default() -> Self {
        Self::paper()
    }
}

fn thrust(at_s: f64, mn: f64) -> Command {
    Command::Thrust { at_s, thrust_n: vec![mn * 1e-3; 4] }
}

fn attitude(at_s: f64, roll_deg: f64, pitch_deg: f64, yaw_deg: f64) -> Command {
    Command::Attitude { at_s, roll_deg, pitch_deg, yaw_deg }
}

impl Scenario {
    /// The paper's scenario (Section V) with Table III's parameters.
    pub fn paper() -> Self {
        Self {
            name: "paper".to_owned(),
            duration_s: 600.0,
            tank: TankParams::default(),
            valve: ValveParams::default(),
            thruster: ThrusterParams::default(),
            spacecraft: RigidBodyParams::default(),
            body: BodyModel::Rigid,
            thrusters: paper_thrusters(),
            heater_drive: HeaterDrive::default(),
            valve_control: ThrustPiParams::default(),
            attitude_control: AttitudeControlParams::default(),
            initial: InitialConditions::default(),
            commands: vec![
                thrust(0.0, 0.5),
                thrust(20.0, 1.0),
                thrust(40.0, 1.25),
                thrust(60.0, 0.75),
                thrust(80.0, 0.25),
                thrust(100.0, 0.0),
                thrust(120.0, 1.25),
                thrust(140.0, 0.5),
                thrust(160.0, 0.0),
                attitude(180.0, 20.0, 0.0, 0.0),
                attitude(260.0, 20.0, 20.0, 0.0),
                attitude(340.0, 20.0, 20.0, 30.0),
                attitude(440.0, 0.0, 0.0, 0.0),
            ],
            integrator: IntegratorParams::default(),
            recorder: RecorderParams::default(),
        }
    }

    /// Parses a scenario document (missing fields take the paper's values) and validates it.
    ///
    /// # Errors
    ///
    /// [`ScenarioError::Json`] for malformed JSON, a wrong type or an unknown field, with the
    /// line, column and field path; [`ScenarioError::Shape`] for an array where an object
    /// belongs (serde would read it positionally); [`ScenarioError::Parameter`] for a value
    /// out of range.
    pub fn from_json(text: &str) -> Result<Self, ScenarioError> {
        if let Ok(given) = serde_json::from_str::<serde_json::Value>(text) {
            Self::check_renamed(&given)?;
        }
        let mut de = serde_json::Deserializer::from_str(text);
        let scenario: Self = serde_path_to_error::deserialize(&mut de)
            .map_err(|e| ScenarioError::json(&e.path().to_string(), e.inner(), Some(text)))?;
        de.end().map_err(|e| ScenarioError::json("", &e, Some(text)))?;
        let given: serde_json::Value =
            serde_json::from_str(text).map_err(|e| ScenarioError::json("", &e, Some(text)))?;
        scenario.check_shape(&given)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// [`Self::from_json`] for a document given as a JSON value (e.g. after programmatic
    /// overrides); the errors have no line and column.
    ///
    /// # Errors
    ///
    /// As [`Self::from_json`].
    pub fn from_value(value: &serde_json::Value) -> Result<Self, ScenarioError> {
        Self::check_renamed(value)?;
        let scenario: Self = serde_path_to_error::deserialize(value).map_err(|e| ScenarioError::Json {
            line: 0,
            column: 0,
            field: known_path(&e.path().to_string()),
            message: e.inner().to_string(),
        })?;
        scenario.check_shape(value)?;
        scenario.validate()?;
        Ok(scenario)
    }

    fn check_shape(&self, given: &serde_json::Value) -> Result<(), ScenarioError> {
        let canonical = serde_json::to_value(self).unwrap_or(serde_json::Value::Null);
        let mut field = String::new();
        same_shape(given, &canonical, &mut field).map_err(|found| ScenarioError::Shape { field, found })
    }

    /// The JSON Schema (draft 2020-12) of the scenario format, generated from these types:
    /// field names, types, defaults, documentation, and `additionalProperties: false`
    /// wherever unknown fields are rejected. Editors use it to complete and check files.
    pub fn json_schema() -> serde_json::Value {
        schemars::schema_for!(Scenario).to_value()
    }

    /// The scenario as pretty JSON, every field filled in.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Checks every value, naming the field path of the first bad one.
    ///
    /// # Errors
    ///
    /// The first value out of its range, with its field path.
    pub fn validate(&self) -> Result<(), ParameterError> {
        validate::in_range("", "duration_s", self.duration_s, 1e-6, 1e9)?;
        self.tank.validate("tank")?;
        self.valve.validate("valve")?;
        self.thruster.validate("thruster")?;
        if (self.tank.liquid_density_kg_m3 - self.thruster.liquid_density_kg_m3).abs() > 0.0
            || (self.valve.liquid_density_kg_m3 - self.thruster.liquid_density_kg_m3).abs() > 0.0
        {
            return Err(ParameterError::new(
                "valve.liquid_density_kg_m3",
                self.valve.liquid_density_kg_m3,
                format!(
                    "equal to tank.liquid_density_kg_m3 and thruster.liquid_density_kg_m3 ({}, {}): one propellant",
                    self.tank.liquid_density_kg_m3, self.thruster.liquid_density_kg_m3
                ),
            ));
        }
        crate::attitude::RigidBody::new(self.spacecraft.clone())
            .map_err(|e| attitude_error("spacecraft", &e))?;
        self.validate_thrusters()?;
        self.heater_drive.validate("heater_drive")?;
        self.valve_control.validate("valve_control")?;
        let ac = &self.attitude_control;
        for (i, (kp, kr)) in ac.gains.kp.iter().zip(ac.gains.kr.iter()).enumerate() {
            validate::non_negative("attitude_control.gains", &format!("kp[{i}]"), *kp)?;
            validate::non_negative("attitude_control.gains", &format!("kr[{i}]"), *kr)?;
        }
        validate::positive("attitude_control", "max_thrust_n", ac.max_thrust_n)?;
        if ac.period_divider == 0 {
            return Err(ParameterError::new("attitude_control.period_divider", 0, ">= 1"));
        }
        let ini = &self.initial;
        for (name, v) in [("roll_deg", ini.roll_deg), ("pitch_deg", ini.pitch_deg), ("yaw_deg", ini.yaw_deg)]
        {
            validate::in_range("initial", name, v, -360.0, 360.0)?;
        }
        for (i, w) in ini.rate_rad_s.iter().enumerate() {
            validate::in_range("initial", &format!("rate_rad_s[{i}]"), *w, -10.0, 10.0)?;
        }
        validate::in_range("initial", "chip_temperature_k", ini.chip_temperature_k, 200.0, 1000.0)?;
        self.validate_commands()?;
        self.validate_body()?;
        let ip = &self.integrator;
        validate::in_range("integrator", "rtol", ip.rtol, 1e-13, 1e-1)?;
        validate::in_range("integrator", "atol_scale", ip.atol_scale, 1e-6, 1e6)?;
        validate::positive("integrator", "max_step_s", ip.max_step_s)?;
        validate::in_range("integrator", "rk4_step_s", ip.rk4_step_s, 1e-9, 1.0)?;
        // At most once per PWM period; a higher rate records every period (a warning).
        validate::in_range("recorder", "rate_hz", self.recorder.rate_hz, 1e-6, 1e6)?;
        Ok(())
    }

    /// Values that are valid but will give wrong results, for a front end to show before
    /// running (the run itself goes ahead), as far as the data tell: values outside the
    /// range the model was derived for, settings that have no effect. Call on a validated
    /// scenario. The warnings that need the models (an RK4 step beyond its stability limit,
    /// a valve that cannot hold the tank pressure) are the system's
    /// (`system::CheckedScenario::warnings`, which includes these).
    pub fn warnings(&self) -> Vec<ScenarioWarning> {
        let mut out = Vec::new();
        self.range_warnings(&mut out);
        out
    }

    /// Valid values outside the range the model was derived for (part of
    /// [`Self::warnings`]).
    fn range_warnings(&self, out: &mut Vec<ScenarioWarning>) {
        let mut warn = |field: &str, value: f64, message: String| {
            out.push(ScenarioWarning { field: field.to_owned(), value, message });
        };
        if self.integrator.stepping == Stepping::Fast {
            if self.integrator.coupling == Coupling::Coupled {
                warn(
                    "integrator.stepping",
                    f64::NAN,
                    "\"fast\" has no effect with integrator.coupling = \"coupled\": every period is \
                     integrated exactly (fast stepping replays one channel's periods)"
                        .to_owned(),
                );
            }
            if self.recorder.pwm_edges {
                warn(
                    "integrator.stepping",
                    f64::NAN,
                    "\"fast\" has no effect with recorder.pwm_edges = true: every period is \
                     integrated exactly to sample its edges"
                        .to_owned(),
                );
            }
        }
        // The chamber can reach the tank pressure: beyond the Antoine fit's range (11) the
        // saturation temperature is an extrapolation (and beyond 22 MPa water has no
        // saturation at all).
        let p_t = self.tank.initial_pressure_pa;
        let (_, p_max) = self.thruster.antoine.pressure_range_pa();
        if self.thruster.saturation == SaturationCurve::If97 {
            if p_t > crate::water::CRITICAL_PRESSURE_PA {
                warn(
                    "tank.initial_pressure_pa",
                    p_t,
                    format!(
                        "above the critical pressure of water, {:.4e} Pa: IF97 has no saturation \
                         line there and the chamber's saturation temperature is held at {} K; the \
                         paper's model is for 1-5 bar",
                        crate::water::CRITICAL_PRESSURE_PA,
                        crate::water::CRITICAL_TEMPERATURE_K
                    ),
                );
            }
        } else if p_t > p_max {
            warn(
                "tank.initial_pressure_pa",
                p_t,
                format!(
                    "above {p_max:.4e} Pa, the upper end of the Antoine fit (11) \
                     ({} K): the chamber's saturation temperature is extrapolated; the paper's \
                     model is for 1-5 bar",
                    self.thruster.antoine.max_temperature_k
                ),
            );
        }
        // The vapour-volume fit (16)-(17) was measured for chips at 383-413 K.
        let (t_lo, t_hi) = FIT_16_TEMPERATURE_K;
        let t0 = self.initial.chip_temperature_k;
        if !(t_lo..=t_hi).contains(&t0) {
            warn(
                "initial.chip_temperature_k",
                t0,
                format!("outside {t_lo}-{t_hi} K, the chip temperatures of the vapour-volume fit (16)-(17)"),
            );
        }
        if let HeaterDrive::SetPoint { temperature_k, .. }
        | HeaterDrive::SupplyLimited { temperature_k, .. }
        | HeaterDrive::Pi { temperature_k, .. } = self.heater_drive
            && !(t_lo..=t_hi).contains(&temperature_k)
        {
            warn(
                "heater_drive.temperature_k",
                temperature_k,
                format!("outside {t_lo}-{t_hi} K, the chip temperatures of the vapour-volume fit (16)-(17)"),
            );
        }
        // The recorder samples at PWM period starts: at most once a period.
        let f_pwm = self.valve.pwm_frequency_hz;
        if self.recorder.rate_hz > f_pwm {
            warn(
                "recorder.rate_hz",
                self.recorder.rate_hz,
                format!(
                    "above valve.pwm_frequency_hz = {f_pwm} Hz: the recorder samples once per PWM \
                     period, so at {f_pwm} Hz"
                ),
            );
        }
    }

    /// Each thruster's parameters: its shared ones with its overrides merged in (module
    /// [`layout`]), in `thrusters` order.
    ///
    /// # Errors
    /// A [`ParameterError`] naming the override under `thrusters[i]` that does not read.
    pub fn resolved_thrusters(&self) -> Result<Vec<ResolvedThruster>, ParameterError> {
        self.thrusters
            .iter()
            .enumerate()
            .map(|(i, t)| {
                resolve(i, t, &self.valve, &self.thruster, &self.heater_drive).map_err(|e| match e {
                    ResolveError::Parameter(p) => p,
                    ResolveError::Override(o) => ParameterError::new(
                        o.field,
                        "(override)",
                        format!("an override that reads like the shared parameter ({})", o.message),
                    ),
                })
            })
            .collect()
    }

    fn validate_thrusters(&self) -> Result<(), ParameterError> {
        let n = self.thrusters.len();
        if !(1..=MAX_THRUSTERS).contains(&n) {
            return Err(ParameterError::new(
                "thrusters",
                format!("({n} thrusters)"),
                format!("a list of 1 to {MAX_THRUSTERS} thrusters"),
            ));
        }
        for (i, t) in self.thrusters.iter().enumerate() {
            let prefix = format!("thrusters[{i}]");
            for (k, v) in t.position_m.iter().enumerate() {
                validate::in_range(&prefix, &format!("position_m[{k}]"), *v, -100.0, 100.0)?;
            }
            for (k, v) in t.direction.iter().enumerate() {
                validate::in_range(&prefix, &format!("direction[{k}]"), *v, -1e6, 1e6)?;
            }
            let norm = t.direction_vector().norm();
            if norm.is_nan() || norm <= 1e-9 {
                return Err(ParameterError::new(
                    validate::path(&prefix, "direction"),
                    format!("{:?}", t.direction),
                    "a non-zero vector (the direction of the force on the body)",
                ));
            }
            if let Some(f) = t.max_thrust_n {
                validate::positive(&prefix, "max_thrust_n", f)?;
            }
        }
        for (i, r) in self.resolved_thrusters()?.iter().enumerate() {
            let prefix = format!("thrusters[{i}]");
            if !self.thrusters[i].valve.is_empty() {
                r.valve.validate(&format!("{prefix}.valve"))?;
            }
            if !self.thrusters[i].thruster.is_empty() {
                r.thruster.validate(&format!("{prefix}.thruster"))?;
            }
            if !self.thrusters[i].heater_drive.is_empty() {
                r.heater_drive.validate(&format!("{prefix}.heater_drive"))?;
            }
            let rho = self.tank.liquid_density_kg_m3;
            for (field, value) in [
                ("valve.liquid_density_kg_m3", r.valve.liquid_density_kg_m3),
                ("thruster.liquid_density_kg_m3", r.thruster.liquid_density_kg_m3),
            ] {
                if (value - rho).abs() > 0.0 {
                    return Err(ParameterError::new(
                        format!("{prefix}.{field}"),
                        value,
                        format!("equal to tank.liquid_density_kg_m3 ({rho}): one propellant"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The error for a document written before thruster lists (`geometry`), with its
    /// rewrite.
    fn check_renamed(given: &serde_json::Value) -> Result<(), ScenarioError> {
        let Some(g) = given.get("geometry") else { return Ok(()) };
        let rewrite = rewrite_geometry(g).unwrap_or_else(|| {
            "\"thrusters\": [{\"position_m\": [x, y, z], \"direction\": [x, y, z]}, ...]".to_owned()
        });
        Err(ScenarioError::Renamed {
            field: "geometry".to_owned(),
            message: format!(
                "`geometry` was replaced by `thrusters`, a list with one entry per thruster \
                 (docs/model.md, the thruster layout); replace the `geometry` object with\n  {rewrite}"
            ),
        })
    }

    fn validate_commands(&self) -> Result<(), ParameterError> {
        let mut last = f64::NEG_INFINITY;
        for (i, c) in self.commands.iter().enumerate() {
            let prefix = format!("commands[{i}]");
            let at = c.at_s();
            validate::in_range(&prefix, "at_s", at, 0.0, 1e9)?;
            if at <= last {
                return Err(ParameterError::new(
                    validate::path(&prefix, "at_s"),
                    at,
                    format!("> {last} (commands in increasing time)"),
                ));
            }
            last = at;
            self.validate_command(&prefix, c)?;
        }
        Ok(())
    }

    /// With `body = "external"`: no initial rate (there are no dynamics to carry it), and
    /// partitioned stepping (the coupled integrator's error control spans the attitude,
    /// which would move the propulsion's steps). Attitude commands are refused with the
    /// commands ([`Self::validate_command`]).
    fn validate_body(&self) -> Result<(), ParameterError> {
        if self.body.is_rigid() {
            return Ok(());
        }
        let why = "body = \"external\" has no attitude dynamics";
        if let Some(k) = self.initial.rate_rad_s.iter().position(|w| *w != 0.0) {
            return Err(ParameterError::new(
                format!("initial.rate_rad_s[{k}]"),
                self.initial.rate_rad_s[k],
                format!("0: {why}"),
            ));
        }
        if self.integrator.coupling == Coupling::Coupled {
            return Err(ParameterError::new(
                "integrator.coupling",
                "coupled",
                "\"partitioned\" with body = \"external\" (the coupled integrator's error control spans the attitude)",
            ));
        }
        Ok(())
    }

    /// Checks one command's values against this scenario (its thrusters), naming the
    /// field under `prefix` (`commands[3]` in a scenario, `command` at run time); the time
    /// is the caller's to check.
    ///
    /// # Errors
    ///
    /// The first value out of its range, or a list with a length other than one per
    /// thruster, with its field path.
    pub fn validate_command(&self, prefix: &str, c: &Command) -> Result<(), ParameterError> {
        let n = self.thrusters.len();
        let thruster_index = |thruster: usize| {
            if thruster < n {
                return Ok(());
            }
            Err(ParameterError::new(
                validate::path(prefix, "thruster"),
                thruster,
                format!("an index into `thrusters`, 0 to {}", n - 1),
            ))
        };
        match c {
            Command::Thrust { thrust_n, .. } => {
                per_thruster(prefix, "thrust_n", thrust_n.len(), n)?;
                for (k, f) in thrust_n.iter().enumerate() {
                    validate::in_range(prefix, &format!("thrust_n[{k}]"), *f, 0.0, 1.0)?;
                }
            }
            Command::Duty { duty, .. } => {
                per_thruster(prefix, "duty", duty.len(), n)?;
                for (k, d) in duty.iter().enumerate() {
                    validate::in_range(prefix, &format!("duty[{k}]"), *d, 0.0, 1.0)?;
                }
            }
            Command::OnTime { on_time_s, .. } => {
                per_thruster(prefix, "on_time_s", on_time_s.len(), n)?;
                let period_s = 1.0 / self.valve.pwm_frequency_hz;
                for (k, t) in on_time_s.iter().enumerate() {
                    // (One period, to the round-off of 1 / f_PWM.)
                    if !(t.is_finite() && (0.0..=period_s * (1.0 + 1e-12)).contains(t)) {
                        return Err(ParameterError::new(
                            validate::path(prefix, &format!("on_time_s[{k}]")),
                            t,
                            format!("in [0, {period_s}] s: at most one PWM period (valve.pwm_frequency_hz)"),
                        ));
                    }
                }
            }
            Command::Attitude { .. } if !self.body.is_rigid() => {
                return Err(ParameterError::new(
                    validate::path(prefix, "kind"),
                    "attitude",
                    "a command the propulsion takes (torque, thrust, duty, on_time, heater, fault): \
                     body = \"external\" has no attitude controller",
                ));
            }
            Command::Attitude { roll_deg, pitch_deg, yaw_deg, .. } => {
                for (name, v) in [("roll_deg", roll_deg), ("pitch_deg", pitch_deg), ("yaw_deg", yaw_deg)] {
                    validate::in_range(prefix, name, *v, -360.0, 360.0)?;
                }
            }
            Command::Torque { torque_n_m, .. } => {
                for (k, m) in torque_n_m.iter().enumerate() {
                    validate::in_range(prefix, &format!("torque_n_m[{k}]"), *m, -1.0, 1.0)?;
                }
            }
            Command::Fault { thruster, fault, .. } => {
                thruster_index(*thruster)?;
                let stroke_m =
                    self.resolved_thrusters().map_or(self.valve.stroke_m, |r| r[*thruster].valve.stroke_m);
                fault.validate(&format!("{prefix}.fault"), stroke_m)?;
            }
            Command::Heater { thruster, drive, .. } => {
                thruster_index(*thruster)?;
                if let Some(d) = drive {
                    d.validate(&validate::path(prefix, "drive"))?;
                }
            }
        }
        Ok(())
    }
}

/// A per-thruster list must have one value per thruster.
fn per_thruster(prefix: &str, field: &str, len: usize, n: usize) -> Result<(), ParameterError> {
    if len == n {
        return Ok(());
    }
    Err(ParameterError::new(
        validate::path(prefix, field),
        format!("({len} values)"),
        format!("{n} values, one per thruster in `thrusters`"),
    ))
}

fn attitude_error(field: &str, e: &AttitudeError) -> ParameterError {
    match e {
        AttitudeError::InvalidMass(m) => ParameterError::new(format!("{field}.mass_kg"), m, "finite and > 0"),
        AttitudeError::InvalidInertia(reason) => ParameterError::new(
            format!("{field}.inertia_kg_m2"),
            "(matrix)",
            format!("symmetric positive definite with the triangle inequality ({reason})"),
        ),
        AttitudeError::InvalidThruster { index, reason } => ParameterError::new(
            format!("{field}[{index}]"),
            "(thruster)",
            format!("a finite position and a non-zero finite direction ({reason})"),
        ),
    }
}
