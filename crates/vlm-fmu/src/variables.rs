//! The FMU's variables for a scenario: the one table that `modelDescription.xml` lists and
//! the binary serves (the binary builds it again from the scenario in its resources, so the
//! two cannot differ). The outputs are every field of the sample parts, named as Python's
//! `Run.signals` names them and described by the fields' docs (the log's table, so the FMU,
//! the log and Python cannot drift); the units follow from the SI units in the names
//! ([`unit_of`]).

use serde::{Deserialize, Serialize};
use serde_json::Value;
use vlm_core::scenario::{BodyModel, Scenario};
use vlm_core::system::sample::{FieldDoc, SamplePart, component_name};
use vlm_core::system::{AttitudeSample, TankSample, ThrusterSample, TotalsSample, ValveSample};

/// The level at which the FMU's inputs command the valves (docs/model.md §8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InputLevel {
    /// A PWM duty per valve, in [0, 1], held over the step (open loop).
    Duty,
    /// An on-time per valve for every PWM period of the step, s (open loop).
    OnTime,
    /// A thrust reference per thruster, N (vlm's valve loops follow it).
    Thrust,
}

impl InputLevel {
    /// The input's name after `thruster<c>.`, with its unit.
    pub fn field(self) -> &'static str {
        match self {
            Self::Duty => "duty",
            Self::OnTime => "on_time_s",
            Self::Thrust => "thrust_reference_n",
        }
    }
}

/// What `vlm fmu` chose, stored in the FMU's `resources/fmu.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FmuSettings {
    /// The command level of the inputs.
    pub input: InputLevel,
    /// A heater power input per thruster (a constant-power drive), instead of the scenario's
    /// own heater drive.
    pub heater_input: bool,
    /// The model description's `instantiationToken`.
    pub instantiation_token: String,
}

/// A variable's causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// The time.
    Independent,
    /// Set before the run (initialisation).
    Parameter,
    /// Set before each step.
    Input,
    /// Computed.
    Output,
}

impl Causality {
    /// The model description's word.
    pub fn name(self) -> &'static str {
        match self {
            Self::Independent => "independent",
            Self::Parameter => "parameter",
            Self::Input => "input",
            Self::Output => "output",
        }
    }
}

/// What a variable is, for the binary.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// The simulated time.
    Time,
    /// Thruster `c`'s valve command (at the FMU's input level).
    Command(usize),
    /// Thruster `c`'s heater power.
    HeaterPower(usize),
    /// A scenario parameter at this path.
    Parameter(String),
    /// Number `i` of the sample's numbers ([`sample_numbers`]).
    Sample(usize),
    /// Component `k` of the mean force (`k < 3`) or torque (`k >= 3`) over the last step.
    StepMean(usize),
}

/// One FMU variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Its name (`thruster0.thrust_n`).
    pub name: String,
    /// Its value reference.
    pub value_reference: u32,
    /// Its causality.
    pub causality: Causality,
    /// Its unit ([`UNITS`]).
    pub unit: &'static str,
    /// Its description.
    pub description: String,
    /// Its start value (inputs and parameters).
    pub start: Option<f64>,
    /// Its bounds, where they are known.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
    /// What it is.
    pub role: Role,
}

/// The scenario parameters an importing tool may set, where the scenario has them (the
/// heater's set point only with a set-point heater drive).
pub const PARAMETERS: &[(&str, &str)] = &[
    ("tank.initial_pressure_pa", "Tank pressure at t = 0"),
    ("tank.initial_propellant_kg", "Propellant in the tank at t = 0"),
    ("initial.chip_temperature_k", "Chip temperature of every thruster at t = 0"),
    ("heater_drive.temperature_k", "The heaters' set-point temperature"),
    ("heater_drive.max_power_w", "The heaters' power limit"),
];

/// The units of the FMU, with their SI base-unit exponents (kg, m, s, A, K, rad) and the
/// factor to SI: name, exponents, factor. The fields' names end in these (`_n_m_s`: N.m.s).
pub const UNITS: &[(&str, [i32; 6], f64)] = &[
    ("1", [0, 0, 0, 0, 0, 0], 1.0),
    ("s", [0, 0, 1, 0, 0, 0], 1.0),
    ("N", [1, 1, -2, 0, 0, 0], 1.0),
    ("N.s", [1, 1, -1, 0, 0, 0], 1.0),
    ("N.m", [1, 2, -2, 0, 0, 0], 1.0),
    ("N.m.s", [1, 2, -1, 0, 0, 0], 1.0),
    ("Pa", [1, -1, -2, 0, 0, 0], 1.0),
    ("K", [0, 0, 0, 0, 1, 0], 1.0),
    ("kg", [1, 0, 0, 0, 0, 0], 1.0),
    ("kg/s", [1, 0, -1, 0, 0, 0], 1.0),
    ("m", [0, 1, 0, 0, 0, 0], 1.0),
    ("m/s", [0, 1, -1, 0, 0, 0], 1.0),
    ("rad/s", [0, 0, -1, 0, 0, 1], 1.0),
    ("deg", [0, 0, 0, 0, 0, 1], std::f64::consts::PI / 180.0),
    ("W", [1, 2, -3, 0, 0, 0], 1.0),
    ("V", [1, 2, -3, -1, 0, 0], 1.0),
    ("A", [0, 0, 0, 1, 0, 0], 1.0),
    ("Ohm", [1, 2, -3, -2, 0, 0], 1.0),
];

/// The unit of a field from its name's SI suffix (`chamber_pressure_pa`: Pa), "1" for a
/// name without one (a duty, a quaternion).
pub fn unit_of(name: &str) -> &'static str {
    const SUFFIXES: &[(&str, &str)] = &[
        ("_n_m_s", "N.m.s"),
        ("_n_s", "N.s"),
        ("_n_m", "N.m"),
        ("_kg_s", "kg/s"),
        ("_rad_s", "rad/s"),
        ("_m_s", "m/s"),
        ("_pa", "Pa"),
        ("_kg", "kg"),
        ("_ohm", "Ohm"),
        ("_deg", "deg"),
        ("_n", "N"),
        ("_k", "K"),
        ("_w", "W"),
        ("_v", "V"),
        ("_a", "A"),
        ("_m", "m"),
        ("_s", "s"),
    ];
    SUFFIXES.iter().find(|(s, _)| name.ends_with(s)).map_or("1", |(_, u)| u)
}

/// The sample parts in the order of [`sample_numbers`]: (prefix of the names, the part's
/// fields, whether it is exposed). The attitude is exposed with vlm's own body only.
fn parts(n: usize, rigid: bool) -> Vec<(String, &'static [FieldDoc], bool)> {
    let mut out = vec![("tank.".to_owned(), TankSample::FIELDS, true)];
    for c in 0..n {
        out.push((format!("thruster{c}."), ThrusterSample::FIELDS, true));
        out.push((format!("valve{c}."), ValveSample::FIELDS, true));
    }
    out.push(("attitude.".to_owned(), AttitudeSample::FIELDS, rigid));
    out.push((String::new(), TotalsSample::FIELDS, true));
    out
}

/// The numbers of a sample, in the order the [`Role::Sample`] indices count them.
pub fn sample_numbers(s: &vlm_core::system::Sample, out: &mut Vec<f64>) {
    out.clear();
    s.tank.push_numbers(out);
    for ch in s.channels() {
        ch.thruster.push_numbers(out);
        ch.valve.push_numbers(out);
    }
    s.attitude.push_numbers(out);
    s.totals.push_numbers(out);
}

/// A parameter's value in the scenario's document, if it has one there.
pub fn parameter_value(doc: &Value, path: &str) -> Option<f64> {
    path.split('.').try_fold(doc, |v, k| v.get(k)).and_then(Value::as_f64)
}

/// Appends `v` with the next value reference.
fn push(vars: &mut Vec<Variable>, v: Variable) {
    let vr = vars.len() as u32;
    vars.push(Variable { value_reference: vr, ..v });
}

/// A variable without start or bounds.
fn var(name: String, causality: Causality, unit: &'static str, description: String, role: Role) -> Variable {
    Variable {
        name,
        value_reference: 0,
        causality,
        unit,
        description,
        start: None,
        min: None,
        max: None,
        role,
    }
}

/// The inputs: each thruster's valve command (and heater power).
fn inputs(vars: &mut Vec<Variable>, scenario: &Scenario, settings: &FmuSettings) {
    let period_s = 1.0 / scenario.valve.pwm_frequency_hz;
    for c in 0..scenario.thrusters.len() {
        let field = settings.input.field();
        let (description, max) = match settings.input {
            InputLevel::Duty => ("PWM duty of the valve, held over the step (open loop)".to_owned(), 1.0),
            InputLevel::OnTime => (
                format!(
                    "On-time of the valve in every PWM period of the step, at most one period ({period_s} s)"
                ),
                period_s,
            ),
            InputLevel::Thrust => (
                "Thrust reference of the valve's PI loop, held over the step".to_owned(),
                scenario.attitude_control.max_thrust_n,
            ),
        };
        let command = var(
            format!("thruster{c}.{field}"),
            Causality::Input,
            unit_of(field),
            description,
            Role::Command(c),
        );
        push(vars, Variable { start: Some(0.0), min: Some(0.0), max: Some(max), ..command });
        if settings.heater_input {
            let heater = var(
                format!("thruster{c}.heater_power_input_w"),
                Causality::Input,
                "W",
                "Heater power (a constant-power drive), held over the step".to_owned(),
                Role::HeaterPower(c),
            );
            push(vars, Variable { start: Some(0.0), min: Some(0.0), ..heater });
        }
    }
}

/// The outputs: every number of the exposed sample parts, then the step means.
fn outputs(vars: &mut Vec<Variable>, scenario: &Scenario) {
    let rigid = scenario.body == BodyModel::Rigid;
    let mut index = 0;
    for (prefix, fields, exposed) in parts(scenario.thrusters.len(), rigid) {
        for f in fields {
            for k in 0..f.len {
                if exposed {
                    let name = if f.len == 1 {
                        format!("{prefix}{}", f.name)
                    } else {
                        format!("{prefix}{}.{}", f.name, component_name(f.name, k))
                    };
                    push(
                        vars,
                        var(name, Causality::Output, unit_of(f.name), f.description(), Role::Sample(index)),
                    );
                }
                index += 1;
            }
        }
    }
    for k in 0..6 {
        let (what, unit, axis) = if k < 3 { ("force_n", "N", k) } else { ("torque_n_m", "N.m", k - 3) };
        let description = format!(
            "Mean {} on the body over the last step, body axes (the impulse over the step divided by the step: exact)",
            if k < 3 { "force" } else { "torque about the centre of mass" }
        );
        let name = format!("step.mean_{what}.{}", component_name(what, axis));
        push(vars, var(name, Causality::Output, unit, description, Role::StepMean(k)));
    }
}

/// The variables of an FMU of `scenario` with `settings`: the time, the inputs, the
/// parameters the scenario has, the outputs.
pub fn variables(scenario: &Scenario, settings: &FmuSettings) -> Vec<Variable> {
    let mut vars = Vec::new();
    push(
        &mut vars,
        var("time".to_owned(), Causality::Independent, "s", "Simulated time".to_owned(), Role::Time),
    );
    inputs(&mut vars, scenario, settings);
    let doc = serde_json::to_value(scenario).unwrap_or(Value::Null);
    for (path, description) in PARAMETERS {
        if let Some(v) = parameter_value(&doc, path) {
            let p = var(
                (*path).to_owned(),
                Causality::Parameter,
                unit_of(path),
                (*description).to_owned(),
                Role::Parameter((*path).to_owned()),
            );
            push(&mut vars, Variable { start: Some(v), ..p });
        }
    }
    outputs(&mut vars, scenario);
    vars
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_output_has_a_unit_that_is_defined() {
        let settings =
            FmuSettings { input: InputLevel::OnTime, heater_input: true, instantiation_token: String::new() };
        for v in variables(&Scenario::paper(), &settings) {
            assert!(UNITS.iter().any(|(u, _, _)| *u == v.unit), "{}: {}", v.name, v.unit);
        }
    }

    #[test]
    fn the_outputs_are_the_sample_numbers_in_order() {
        let sc = Scenario::paper();
        let settings =
            FmuSettings { input: InputLevel::Duty, heater_input: false, instantiation_token: String::new() };
        let vars = variables(&sc, &settings);
        let mut numbers = Vec::new();
        sample_numbers(&vlm_core::system::Sample { channel_count: 4, ..Default::default() }, &mut numbers);
        let last =
            vars.iter().filter_map(|v| if let Role::Sample(i) = v.role { Some(i) } else { None }).max();
        assert_eq!(last, Some(numbers.len() - 1));
        let thrust = vars.iter().find(|v| v.name == "thruster2.thrust_n").expect("thrust output");
        assert_eq!(thrust.unit, "N");
        assert!(vars.iter().any(|v| v.name == "attitude.quaternion.w"));
        assert!(vars.iter().any(|v| v.name == "total_force_n.z"));
    }
}
