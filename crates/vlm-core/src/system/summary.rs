//! What a run reports: the run summary and the metrics of the loop responses in it.

use serde::Serialize;

/// Response of one valve loop to one thrust-command change.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValveStep {
    /// Time of the change, s.
    pub at_s: f64,
    /// Channel.
    pub channel: usize,
    /// Reference before, N.
    pub from_n: f64,
    /// Reference after, N.
    pub to_n: f64,
    /// Time until the thrust first comes within 10 % of the step of the new reference, s
    /// (`None` if it never does before the next command).
    pub rise_time_s: Option<f64>,
    /// Largest excursion beyond the new reference, as a fraction of the step.
    pub overshoot: f64,
}

/// Response to one attitude command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttitudeResponse {
    /// Time of the command, s.
    pub at_s: f64,
    /// Angle between attitude and target when the command starts, deg.
    pub initial_error_deg: f64,
    /// Time until the error first falls to 10 % of its initial value (90 % of the change), s.
    pub response_time_s: Option<f64>,
    /// Time after which the error stays within 2 % of its initial value, s.
    pub settling_time_s: Option<f64>,
    /// Largest travel past the target along the initial error axis, fraction of the step.
    pub overshoot: f64,
    /// Error at the end of the command's hold, deg.
    pub final_error_deg: f64,
}

/// The run summary.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct RunSummary {
    /// Scenario name.
    pub name: String,
    /// Simulated time reached, s.
    pub simulated_time_s: f64,
    /// Total impulse of all thrusters, N s.
    pub total_impulse_n_s: f64,
    /// Propellant expelled through the nozzles, kg.
    pub propellant_expelled_kg: f64,
    /// Propellant drawn from the tank, kg.
    pub propellant_used_kg: f64,
    /// Specific impulse of the run, eq. (7), s.
    pub mean_specific_impulse_s: f64,
    /// Largest total thrust seen at a sample, N.
    pub max_total_thrust_n: f64,
    /// Tank pressure at the end, Pa.
    pub final_tank_pressure_pa: f64,
    /// Propellant left in the tank, kg (after running dry, the residual below the
    /// location tolerance, at most 1e-12 of the initial load).
    pub final_tank_propellant_kg: f64,
    /// When the tank ran out of liquid, s (NaN, `null` in JSON: it did not).
    pub tank_empty_at_s: f64,
    /// `|initial - (tank + chambers + expelled)| / initial`.
    pub mass_balance_relative_error: f64,
    /// Valve-loop responses to each thrust-command change.
    pub valve_steps: Vec<ValveStep>,
    /// Largest valve-loop rise time, s (NaN if some step never rose).
    pub valve_rise_time_max_s: f64,
    /// Largest valve-loop overshoot, fraction.
    pub valve_overshoot_max: f64,
    /// Attitude responses to each attitude command.
    pub attitude_responses: Vec<AttitudeResponse>,
    /// Largest attitude response time (90 %), s (NaN if some command never got there).
    pub attitude_response_time_max_s: f64,
    /// Largest 2 % settling time, s (NaN if some command never settled).
    pub attitude_settling_time_max_s: f64,
    /// Largest attitude overshoot, fraction.
    pub attitude_overshoot_max: f64,
    /// Largest final error of the attitude commands (each at the next command or the
    /// end), deg; NaN without attitude commands.
    pub attitude_final_error_max_deg: f64,
    /// Accepted integrator steps.
    pub steps: u64,
    /// Rejected integrator steps.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Jacobian evaluations.
    pub jacobian_evaluations: u64,
    /// Events located (plunger contact switches and chamber-model kinks).
    pub events_located: u64,
    /// PWM periods simulated.
    pub pwm_periods: u64,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// Power and energy, with energy accounting (`recorder.energy`, or a chip with the
    /// energy balance); `None` (`null`) without it and in the coupled reference.
    pub energy: Option<EnergySummary>,
    /// What fast stepping did (`integrator.stepping = "fast"`); left out otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fast: Option<super::simulation::FastSummary>,
}

/// One thruster's energies over the run, J.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct ThrusterEnergy {
    /// Electrical energy into the heater, J.
    pub heater_energy_j: f64,
    /// Electrical energy into the valve coil, `integral V i dt`, J.
    pub coil_energy_j: f64,
    /// Heat the chip lost to its surroundings, J.
    pub loss_energy_j: f64,
    /// Heat the propellant took from the chip, J (0 under eq. (23)).
    pub propellant_heat_j: f64,
    /// Change of the chip's stored heat, `C (T_end - T_0)`, J.
    pub stored_heat_j: f64,
    /// Mean heater power, W.
    pub mean_heater_power_w: f64,
    /// Mean coil power, W.
    pub mean_coil_power_w: f64,
}

/// Power and energy of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct EnergySummary {
    /// Per thruster, in `thrusters` order.
    pub thrusters: Vec<ThrusterEnergy>,
    /// Electrical energy of the heaters and coils together, J.
    pub electrical_energy_j: f64,
    /// Mean electrical power over the run, W.
    pub mean_electrical_power_w: f64,
    /// Largest mean electrical power over one PWM period, W.
    pub peak_electrical_power_w: f64,
    /// Electrical energy per delivered impulse, J/(N s) (NaN without impulse).
    pub energy_per_impulse_j_n_s: f64,
    /// Largest relative error of the chips' energy balance, `|E_heater - E_stored - E_loss -
    /// E_propellant| / E_heater` (round-off: the energies are quadratures of the same steps).
    pub balance_relative_error: f64,
}
