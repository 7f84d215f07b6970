//! One FMU instance: the stepping API's simulation of the FMU's scenario, its inputs,
//! parameters and outputs, and the FMI state machine (instantiated, initialisation, step,
//! terminated, failed).
//!
//! The valves are the inputs' from t = 0: the scenario's own commands that drive them
//! (attitude, torque, thrust, duty, on-time) are left out by `vlm fmu`, and the first step
//! gives the inputs' level its first command. A duty or thrust input is commanded at the start
//! of a step when it changed, an on-time input at every PWM period of the step that fires;
//! a heater input (with `heater_input`) as a constant-power drive when it changed. A step
//! must be a whole number of PWM periods from the instance's time; anything else is refused
//! (the instance stays as it was). A numerical failure leaves the instance failed: every
//! call but a reset or the instance's end is refused, naming the failure.

use std::fs;
use std::path::Path;

use serde_json::Value;
use vlm_core::control::HeaterDrive;
use vlm_core::scenario::{Command, Scenario};
use vlm_core::system::{CheckedScenario, Sample, Simulation, SimulationError};

use crate::variables::{FmuSettings, InputLevel, Role, Variable, sample_numbers, variables};

/// The FMI state of an instance.
#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    /// Instantiated: parameters and inputs may be set.
    Instantiated,
    /// In initialisation mode: as instantiated.
    Initialization,
    /// Stepping.
    Step,
    /// Terminated.
    Terminated,
    /// A numerical failure ended the run (its message).
    Failed(String),
}

/// What an instance is at one moment (the FMU state of `fmi3GetFMUState`).
#[derive(Clone)]
pub struct Snapshot {
    mode: Mode,
    sim: Option<Simulation>,
    inputs: Vec<f64>,
    heater_w: Vec<f64>,
    parameters: Vec<f64>,
    given: Option<Vec<f64>>,
    heater_given: Option<Vec<f64>>,
    numbers: Vec<f64>,
    step_mean: [f64; 6],
}

/// The inputs last commanded: the valve commands and the heater powers.
type Given = (Option<Vec<f64>>, Option<Vec<f64>>);

/// An FMU instance.
pub struct Instance {
    settings: FmuSettings,
    /// The scenario of the FMU's resources (its document: parameters are set into it).
    doc: Value,
    variables: Vec<Variable>,
    now: Snapshot,
}

/// The scenario's commands that drive the valves: the FMU's inputs do.
fn drives_valves(c: &Value) -> bool {
    matches!(
        c.get("kind").and_then(Value::as_str),
        Some("attitude" | "torque" | "thrust" | "duty" | "on_time")
    )
}

impl Instance {
    /// An instance of the FMU whose resources are in `resources` (`scenario.json`,
    /// `fmu.json`), instantiated with `token`.
    ///
    /// # Errors
    ///
    /// A missing or unreadable resource, a token that is not this FMU's, a scenario that does
    /// not parse.
    pub fn new(token: &str, resources: &Path) -> Result<Self, String> {
        let read = |name: &str| {
            let path = resources.join(name);
            fs::read_to_string(&path)
                .map_err(|e| format!("cannot read the FMU's resource {}: {e}", path.display()))
        };
        let settings: FmuSettings =
            serde_json::from_str(&read("fmu.json")?).map_err(|e| format!("resources/fmu.json: {e}"))?;
        if token != settings.instantiation_token {
            return Err(format!(
                "instantiationToken '{token}' is not this FMU's ('{}'): the model description and the binary are of different FMUs",
                settings.instantiation_token
            ));
        }
        let mut doc: Value = serde_json::from_str(&read("scenario.json")?)
            .map_err(|e| format!("resources/scenario.json: {e}"))?;
        if let Some(Value::Array(cmds)) = doc.get_mut("commands") {
            cmds.retain(|c| !drives_valves(c));
        }
        let scenario =
            Scenario::from_json(&doc.to_string()).map_err(|e| format!("resources/scenario.json: {e}"))?;
        let variables = variables(&scenario, &settings);
        let mut inst = Self {
            settings,
            doc,
            variables,
            now: Snapshot {
                mode: Mode::Instantiated,
                sim: None,
                inputs: Vec::new(),
                heater_w: Vec::new(),
                parameters: Vec::new(),
                given: None,
                heater_given: None,
                numbers: Vec::new(),
                step_mean: [0.0; 6],
            },
        };
        inst.reset();
        Ok(inst)
    }

    /// Back to the start values, instantiated.
    pub fn reset(&mut self) {
        let start = |role: fn(&Role) -> bool| -> Vec<f64> {
            self.variables.iter().filter(|v| role(&v.role)).map(|v| v.start.unwrap_or(0.0)).collect()
        };
        self.now = Snapshot {
            mode: Mode::Instantiated,
            sim: None,
            inputs: start(|r| matches!(r, Role::Command(_))),
            heater_w: start(|r| matches!(r, Role::HeaterPower(_))),
            parameters: start(|r| matches!(r, Role::Parameter(_))),
            given: None,
            heater_given: None,
            numbers: Vec::new(),
            step_mean: [0.0; 6],
        };
    }

    /// The position of parameter `vr` among the parameters (their values' index).
    fn parameter_index(&self, vr: u32) -> usize {
        self.variables[..vr as usize].iter().filter(|w| matches!(w.role, Role::Parameter(_))).count()
    }

    /// The variables.
    pub fn variables(&self) -> &[Variable] {
        &self.variables
    }

    /// The mode.
    pub fn mode(&self) -> &Mode {
        &self.now.mode
    }

    fn refuse_if_failed(&self) -> Result<(), String> {
        match &self.now.mode {
            Mode::Failed(m) => {
                Err(format!("the instance has failed ({m}): only fmi3Reset or fmi3FreeInstance can follow"))
            }
            _ => Ok(()),
        }
    }

    /// Enters initialisation mode.
    ///
    /// # Errors
    ///
    /// Not instantiated.
    pub fn enter_initialization(&mut self) -> Result<(), String> {
        self.refuse_if_failed()?;
        if self.now.mode != Mode::Instantiated {
            return Err(format!(
                "fmi3EnterInitializationMode in mode {:?}: only after instantiation or a reset",
                self.now.mode
            ));
        }
        self.now.mode = Mode::Initialization;
        Ok(())
    }

    /// Leaves initialisation mode: the scenario with the parameters set is checked and its
    /// run set up at t = 0.
    ///
    /// # Errors
    ///
    /// Not in initialisation mode; a parameter the scenario refuses (naming it, its value and
    /// the allowed range).
    pub fn exit_initialization(&mut self) -> Result<(), String> {
        self.refuse_if_failed()?;
        if self.now.mode != Mode::Initialization {
            return Err(format!("fmi3ExitInitializationMode in mode {:?}", self.now.mode));
        }
        let mut doc = self.doc.clone();
        let params: Vec<(String, f64)> = self
            .variables
            .iter()
            .filter_map(|v| if let Role::Parameter(p) = &v.role { Some(p.clone()) } else { None })
            .zip(self.now.parameters.iter().copied())
            .collect();
        for (path, value) in &params {
            let mut v = &mut doc;
            for key in path.split('.') {
                v = v.get_mut(key).ok_or_else(|| format!("parameter {path}: not in the scenario"))?;
            }
            *v = Value::from(*value);
        }
        let scenario = Scenario::from_json(&doc.to_string()).map_err(|e| format!("parameter: {e}"))?;
        let checked = CheckedScenario::new(scenario).map_err(|e| format!("parameter: {e}"))?;
        let sim = Simulation::new(&checked).map_err(|e| e.to_string())?;
        self.now.numbers.clear();
        sample_numbers(&sim.sample_now(), &mut self.now.numbers);
        self.now.sim = Some(sim);
        self.now.mode = Mode::Step;
        Ok(())
    }

    /// Sets the variable `vr`.
    ///
    /// # Errors
    ///
    /// An unknown reference, an output, a parameter after initialisation, a value out of
    /// the variable's range.
    pub fn set(&mut self, vr: u32, value: f64) -> Result<(), String> {
        self.refuse_if_failed()?;
        let v = self
            .variables
            .get(vr as usize)
            .ok_or_else(|| format!("value reference {vr}: no such variable"))?;
        let in_range =
            value.is_finite() && v.min.is_none_or(|m| value >= m) && v.max.is_none_or(|m| value <= m);
        let range = || {
            format!(
                "[{}, {}]",
                v.min.map_or("-inf".to_owned(), |m| m.to_string()),
                v.max.map_or("inf".to_owned(), |m| m.to_string())
            )
        };
        match &v.role {
            Role::Command(c) | Role::HeaterPower(c) => {
                if !in_range {
                    return Err(format!("{} = {value}: must be in {} {}", v.name, range(), v.unit));
                }
                let c = *c;
                if matches!(v.role, Role::Command(_)) {
                    self.now.inputs[c] = value;
                } else {
                    self.now.heater_w[c] = value;
                }
                Ok(())
            }
            Role::Parameter(_) => {
                if !matches!(self.now.mode, Mode::Instantiated | Mode::Initialization) {
                    return Err(format!("{}: a parameter is set before fmi3ExitInitializationMode", v.name));
                }
                if !value.is_finite() {
                    return Err(format!("{} = {value}: must be finite", v.name));
                }
                let k = self.parameter_index(vr);
                self.now.parameters[k] = value;
                Ok(())
            }
            _ => Err(format!("{}: a {} cannot be set", v.name, v.causality.name())),
        }
    }

    /// The value of variable `vr`.
    ///
    /// # Errors
    ///
    /// An unknown reference.
    pub fn get(&self, vr: u32) -> Result<f64, String> {
        let v = self
            .variables
            .get(vr as usize)
            .ok_or_else(|| format!("value reference {vr}: no such variable"))?;
        let n = &self.now;
        Ok(match &v.role {
            Role::Time => n.sim.as_ref().map_or(0.0, Simulation::time_s),
            Role::Command(c) => n.inputs[*c],
            Role::HeaterPower(c) => n.heater_w[*c],
            Role::Parameter(_) => {
                let k = self.parameter_index(vr);
                n.parameters[k]
            }
            Role::Sample(i) => n.numbers.get(*i).copied().unwrap_or(f64::NAN),
            Role::StepMean(k) => n.step_mean[*k],
        })
    }

    /// Advances from `t_s` by `h_s`, a whole number of PWM periods (module docs).
    ///
    /// # Errors
    ///
    /// Not in step mode; a time that is not the instance's; a step that is not a whole number
    /// of periods or runs past the end (the instance unchanged); a numerical failure (the
    /// instance failed).
    pub fn do_step(&mut self, t_s: f64, h_s: f64) -> Result<(), String> {
        self.refuse_if_failed()?;
        if self.now.mode != Mode::Step {
            return Err(format!(
                "fmi3DoStep in mode {:?}: only after fmi3ExitInitializationMode",
                self.now.mode
            ));
        }
        let Some(sim) = self.now.sim.as_mut() else { return Err("no run".to_owned()) };
        let period_s = sim.period_s();
        let now_s = sim.time_s();
        if (t_s - now_s).abs() > 1e-9 * period_s.max(now_s) {
            return Err(format!("currentCommunicationPoint = {t_s} s: the instance is at {now_s} s"));
        }
        let periods = h_s / period_s;
        let n = periods.round();
        if !(h_s.is_finite() && n >= 1.0 && (periods - n).abs() <= 1e-9 * n) {
            return Err(format!(
                "communicationStepSize = {h_s} s: must be a whole number of PWM periods of {period_s} s (valve.pwm_frequency_hz); vlm does not resample its valves' switching"
            ));
        }
        let end_s = sim.scenario().duration_s;
        if now_s + h_s > end_s * (1.0 + 1e-12) {
            return Err(format!(
                "a step to {} s runs past the scenario's duration_s = {end_s} s",
                now_s + h_s
            ));
        }
        // On a copy: a refused command or a failure leaves the instance as it was.
        let mut next = sim.clone();
        let before = next.sample_now().totals;
        let result = Self::advance(&mut next, &self.settings, &self.now, n as u64);
        match result {
            Ok((given, heater_given)) => {
                let after_sample: Sample = next.sample_now();
                let after = after_sample.totals;
                for k in 0..3 {
                    self.now.step_mean[k] =
                        (after.total_impulse_vector_n_s[k] - before.total_impulse_vector_n_s[k]) / h_s;
                    self.now.step_mean[3 + k] =
                        (after.total_angular_impulse_n_m_s[k] - before.total_angular_impulse_n_m_s[k]) / h_s;
                }
                sample_numbers(&after_sample, &mut self.now.numbers);
                self.now.sim = Some(next);
                self.now.given = given;
                self.now.heater_given = heater_given;
                Ok(())
            }
            Err(SimulationError::Integration { .. } | SimulationError::Interrupted { .. }) => {
                let e = result.err().map(|e| e.to_string()).unwrap_or_default();
                self.now.mode = Mode::Failed(e.clone());
                Err(e)
            }
            Err(e) => Err(e.to_string()),
        }
    }

    fn advance(
        sim: &mut Simulation,
        settings: &FmuSettings,
        now: &Snapshot,
        periods: u64,
    ) -> Result<Given, SimulationError> {
        let t = sim.time_s();
        let mut given = now.given.clone();
        let mut heater_given = now.heater_given.clone();
        if settings.heater_input && heater_given.as_ref() != Some(&now.heater_w) {
            for (c, p) in now.heater_w.iter().enumerate() {
                sim.command(Command::Heater {
                    at_s: t,
                    thruster: c,
                    drive: Some(HeaterDrive::ConstantPower { power_w: *p }),
                })?;
            }
            heater_given = Some(now.heater_w.clone());
        }
        match settings.input {
            InputLevel::Duty | InputLevel::Thrust => {
                if given.as_ref() != Some(&now.inputs) {
                    let values = now.inputs.clone();
                    sim.command(if settings.input == InputLevel::Duty {
                        Command::Duty { at_s: t, duty: values }
                    } else {
                        Command::Thrust { at_s: t, thrust_n: values }
                    })?;
                    given = Some(now.inputs.clone());
                }
                // The grid time k / f of the step's end, as the run counts its periods.
                let f_hz = sim.scenario().valve.pwm_frequency_hz;
                let k_end = (t * f_hz).round() + periods as f64;
                let target = (k_end / f_hz).min(sim.scenario().duration_s);
                sim.advance_to(target, &mut vlm_core::system::simulation::Discard)?;
            }
            InputLevel::OnTime => {
                for k in 0..periods {
                    // The valves are the inputs' from the first period: shut until an on-time.
                    if now.inputs.iter().any(|x| *x > 0.0) || (given.is_none() && k == 0) {
                        sim.command(Command::OnTime { at_s: sim.time_s(), on_time_s: now.inputs.clone() })?;
                        given = Some(now.inputs.clone());
                    }
                    sim.step(&mut vlm_core::system::simulation::Discard)?;
                }
            }
        }
        Ok((given, heater_given))
    }

    /// Terminates.
    ///
    /// # Errors
    ///
    /// Not stepping.
    pub fn terminate(&mut self) -> Result<(), String> {
        self.refuse_if_failed()?;
        self.now.mode = Mode::Terminated;
        Ok(())
    }

    /// The instance now (`fmi3GetFMUState`).
    pub fn snapshot(&self) -> Snapshot {
        self.now.clone()
    }

    /// Back to `snapshot` (`fmi3SetFMUState`).
    pub fn restore(&mut self, snapshot: &Snapshot) {
        self.now = snapshot.clone();
    }
}
