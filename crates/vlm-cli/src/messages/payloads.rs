//! The `vlm.*` payloads: one message per part of a sample (`/tank`, `/thruster/<c>`,
//! `/valve/<c>`, `/attitude`, `/control`, `/totals`), built from the core's [`Sample`], with
//! the floats rounded to [`SIGNIFICANT_DIGITS`].

use serde::Serialize;
use vlm_core::system::{ChannelSample, Sample};

/// Significant digits of the logged floats. The integrator's relative tolerance is 1e-6
/// (1e-13 at the tightest the scenario allows): the digits dropped are below its error, and
/// the shorter numbers keep the paper scenario's log near 40 MB instead of 50 MB (full
/// precision: the run summary and the attached scenario).
pub const SIGNIFICANT_DIGITS: i32 = 12;

/// `v` rounded to [`SIGNIFICANT_DIGITS`] (the nearest double to the rounded decimal, so
/// that serde_json prints at most that many digits).
pub fn r(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = v.abs().log10().floor() as i32;
    let p = SIGNIFICANT_DIGITS - 1 - e;
    // 10^p is exact up to 10^22; beyond, through the decimal text.
    if !(-22..=22).contains(&p) {
        return format!("{v:.*e}", (SIGNIFICANT_DIGITS - 1) as usize).parse().unwrap_or(v);
    }
    let scale = 10f64.powi(p.abs());
    if p >= 0 { (v * scale).round() / scale } else { (v / scale).round() * scale }
}

fn ra<const N: usize>(a: [f64; N]) -> [f64; N] {
    a.map(r)
}

/// `/tank`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct TankMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Tank pressure, Pa.
    pub pressure_pa: f64,
    /// Liquid propellant in the tank, kg.
    pub propellant_kg: f64,
}

/// `/thruster/<c>`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ThrusterMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Thrust, N.
    pub thrust_n: f64,
    /// Thrust reference of the valve loop, N.
    pub thrust_command_n: f64,
    /// Liquid flow into the chamber through the valve, kg/s.
    pub valve_mass_flow_kg_s: f64,
    /// Vaporisation rate, kg/s.
    pub vaporization_kg_s: f64,
    /// Nozzle mass flow, kg/s.
    pub nozzle_mass_flow_kg_s: f64,
    /// Instantaneous specific impulse, s.
    pub specific_impulse_s: f64,
    /// Chamber pressure, Pa.
    pub chamber_pressure_pa: f64,
    /// Chamber gas temperature, K.
    pub chamber_temperature_k: f64,
    /// Chip temperature, K.
    pub chip_temperature_k: f64,
    /// Heater power, W.
    pub heater_power_w: f64,
    /// Heater resistance, Ohm.
    pub heater_resistance_ohm: f64,
    /// Vapour volume, m^3.
    pub vapour_volume_m3: f64,
    /// Liquid in the chamber, kg.
    pub chamber_liquid_kg: f64,
    /// Vapour in the chamber, kg.
    pub chamber_vapour_kg: f64,
}

impl ThrusterMsg {
    /// Channel `c` of a sample.
    pub fn new(time_s: f64, ch: &ChannelSample) -> Self {
        Self {
            time_s,
            thrust_n: r(ch.thrust_n),
            thrust_command_n: r(ch.thrust_command_n),
            valve_mass_flow_kg_s: r(ch.valve_mass_flow_kg_s),
            vaporization_kg_s: r(ch.vaporization_kg_s),
            nozzle_mass_flow_kg_s: r(ch.nozzle_mass_flow_kg_s),
            specific_impulse_s: r(ch.specific_impulse_s),
            chamber_pressure_pa: r(ch.chamber_pressure_pa),
            chamber_temperature_k: r(ch.chamber_temperature_k),
            chip_temperature_k: r(ch.chip_temperature_k),
            heater_power_w: r(ch.heater_power_w),
            heater_resistance_ohm: r(ch.heater_resistance_ohm),
            vapour_volume_m3: r(ch.vapour_volume_m3),
            chamber_liquid_kg: r(ch.chamber_liquid_kg),
            chamber_vapour_kg: r(ch.chamber_vapour_kg),
        }
    }
}

/// `/valve/<c>`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct ValveMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Coil voltage, V.
    pub voltage_v: f64,
    /// PWM duty of the current period.
    pub duty: f64,
    /// Coil current, A.
    pub current_a: f64,
    /// Plunger position, m.
    pub plunger_position_m: f64,
    /// Plunger velocity, m/s.
    pub plunger_velocity_m_s: f64,
    /// Magnetic force, N.
    pub magnetic_force_n: f64,
    /// Liquid flow through the valve, kg/s.
    pub mass_flow_kg_s: f64,
    /// Electrical power into the coil, `V i`, W.
    pub coil_power_w: f64,
}

impl ValveMsg {
    /// Channel `c` of a sample.
    pub fn new(time_s: f64, ch: &ChannelSample) -> Self {
        Self {
            time_s,
            voltage_v: r(ch.voltage_v),
            duty: r(ch.duty),
            current_a: r(ch.current_a),
            plunger_position_m: r(ch.plunger_position_m),
            plunger_velocity_m_s: r(ch.plunger_velocity_m_s),
            magnetic_force_n: r(ch.magnetic_force_n),
            mass_flow_kg_s: r(ch.valve_mass_flow_kg_s),
            coil_power_w: r(ch.coil_power_w),
        }
    }
}

/// `/attitude`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct AttitudeMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// `[w, x, y, z]`, body to inertial.
    pub quaternion: [f64; 4],
    /// Body rate, rad/s.
    pub rate_rad_s: [f64; 3],
    /// ZYX Euler angles `[roll, pitch, yaw]`, deg.
    pub euler_deg: [f64; 3],
    /// Commanded quaternion `[w, x, y, z]`.
    pub target_quaternion: [f64; 4],
    /// Commanded Euler angles, deg.
    pub target_euler_deg: [f64; 3],
    /// Angle between attitude and target, deg.
    pub error_deg: f64,
    /// Torque of the thrusters, N m.
    pub torque_n_m: [f64; 3],
}

/// `/control`.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ControlMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Torque commanded by the PD law, N m.
    pub torque_command_n_m: [f64; 3],
    /// Part of the commanded torque the allocation could not deliver, N m.
    pub unmet_torque_n_m: [f64; 3],
    /// Thrust reference of each valve loop, N (one per thruster).
    pub thrust_command_n: Vec<f64>,
}

/// `/totals`.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct TotalsMsg {
    /// Simulated time, s.
    pub time_s: f64,
    /// Sum of the four thrusts, N.
    pub total_thrust_n: f64,
    /// Impulse so far, N s.
    pub total_impulse_n_s: f64,
    /// Propellant expelled so far, kg.
    pub propellant_expelled_kg: f64,
    /// Specific impulse so far, s.
    pub mean_specific_impulse_s: f64,
    /// Electrical power of every heater and coil now, W.
    pub total_electrical_power_w: f64,
}

/// The state topics of one sample, as messages.
pub fn tank(s: &Sample) -> TankMsg {
    TankMsg { time_s: s.time_s, pressure_pa: r(s.tank.pressure_pa), propellant_kg: r(s.tank.propellant_kg) }
}

/// `/attitude` of a sample.
pub fn attitude(s: &Sample) -> AttitudeMsg {
    let a = &s.attitude;
    AttitudeMsg {
        time_s: s.time_s,
        quaternion: ra(a.quaternion),
        rate_rad_s: ra(a.rate_rad_s),
        euler_deg: ra(a.euler_deg),
        target_quaternion: ra(a.target_quaternion),
        target_euler_deg: ra(a.target_euler_deg),
        error_deg: r(a.error_deg),
        torque_n_m: ra(a.torque_n_m),
    }
}

/// `/control` of a sample.
pub fn control(s: &Sample) -> ControlMsg {
    ControlMsg {
        time_s: s.time_s,
        torque_command_n_m: ra(s.attitude.torque_command_n_m),
        unmet_torque_n_m: ra(s.attitude.unmet_torque_n_m),
        thrust_command_n: s.channels().iter().map(|c| r(c.thrust_command_n)).collect(),
    }
}

/// `/totals` of a sample.
pub fn totals(s: &Sample) -> TotalsMsg {
    TotalsMsg {
        time_s: s.time_s,
        total_thrust_n: r(s.total_thrust_n),
        total_impulse_n_s: r(s.total_impulse_n_s),
        propellant_expelled_kg: r(s.propellant_expelled_kg),
        mean_specific_impulse_s: r(s.mean_specific_impulse_s),
        total_electrical_power_w: r(s.total_electrical_power_w),
    }
}
