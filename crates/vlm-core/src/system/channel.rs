//! One valve + thruster channel on its own, with the tank pressure as an input: for outside
//! tools (SciPy integrators, linearisation for control design) and for single-channel
//! studies.
//!
//! State (5 components, SI): `[x, i, m_l, m_v, T_n]` (plunger position, coil current,
//! chamber liquid mass, chamber vapour mass, chip temperature), the same components and
//! equations as one channel of [`super::model`]. The plunger's contact mode is inferred from
//! the state at every evaluation ([`crate::valve::Valve::rates_constrained`]), so the
//! right-hand side is a plain function of `(y, v, p_t)`.

use nalgebra::SVector;

use crate::control::HeaterDrive;
use crate::faults::ChannelFaults;
use crate::thruster::ChipEnergy;
use crate::thruster::{ChamberState, Thruster};
use crate::valve::{Valve, ValveInputs, ValveState};

/// Number of state components of a channel.
pub const CHANNEL_STATES: usize = 5;

/// Names (with units) of the channel's state components.
pub const CHANNEL_STATE_NAMES: [&str; CHANNEL_STATES] = [
    "valve.position_m",
    "valve.current_a",
    "chamber.liquid_mass_kg",
    "chamber.vapour_mass_kg",
    "chamber.chip_temperature_k",
];

/// What one channel delivers at a state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChannelOutputs {
    /// Liquid flow through the valve `m1`, kg/s.
    pub valve_mass_flow_kg_s: f64,
    /// Nozzle mass flow `m3`, kg/s.
    pub nozzle_mass_flow_kg_s: f64,
    /// Thrust, N.
    pub thrust_n: f64,
    /// Chamber pressure, Pa.
    pub chamber_pressure_pa: f64,
}

/// One channel: valve, thruster and heater drive.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// The valve.
    pub valve: Valve,
    /// The thruster.
    pub thruster: Thruster,
    /// The heater drive.
    pub heater: HeaterDrive,
    /// Active faults ([`crate::faults`]); none by default.
    pub faults: ChannelFaults,
    /// The chip's energy balance (`thruster.thermal.model = "energy_balance"`, docs/model.md
    /// §4c) in place of eq. (23); `None`: (23) as printed.
    pub energy: Option<ChipEnergy>,
}

impl Channel {
    /// A healthy channel of `valve`, `thruster` and `heater`, with the chip's thermal model
    /// of the thruster's parameters.
    pub fn new(valve: Valve, thruster: Thruster, heater: HeaterDrive) -> Self {
        let energy = ChipEnergy::of(thruster.params());
        Self { valve, thruster, heater, faults: ChannelFaults::default(), energy }
    }

    /// The start state: valve shut without current, chamber dry and evacuated, chip at
    /// `chip_temperature_k`.
    pub fn initial_state(chip_temperature_k: f64) -> SVector<f64, CHANNEL_STATES> {
        SVector::from([0.0, 0.0, 0.0, 0.0, chip_temperature_k])
    }

    /// The right-hand side at state `y` under coil voltage `voltage_v` and tank pressure
    /// `tank_pressure_pa`, and the outputs there.
    pub fn rhs(
        &self,
        y: &SVector<f64, CHANNEL_STATES>,
        voltage_v: f64,
        tank_pressure_pa: f64,
        dydt: &mut SVector<f64, CHANNEL_STATES>,
    ) -> ChannelOutputs {
        let chamber = ChamberState { liquid_mass_kg: y[2], vapour_mass_kg: y[3], chip_temperature_k: y[4] };
        let p1 = self.thruster.pressure_pa(&chamber);
        let vin = ValveInputs { voltage_v, inlet_pressure_pa: tank_pressure_pa, outlet_pressure_pa: p1 };
        let vr = self.valve.rates_constrained(&ValveState { position_m: y[0], current_a: y[1] }, &vin);
        let power = self.heater.power_w(&self.thruster.params().heater, chamber.chip_temperature_k);
        let cr = self.thruster.rates_at_pressure(&chamber, p1, vr.mass_flow_kg_s, power);
        dydt[0] = vr.velocity_m_s;
        dydt[1] = vr.d_current_a_s;
        dydt[2] = cr.d_liquid_mass_kg_s;
        dydt[3] = cr.d_vapour_mass_kg_s;
        dydt[4] = match &self.energy {
            Some(e) => e.d_temperature_k_s(
                chamber.chip_temperature_k,
                power,
                e.propellant_power_w(p1, vr.mass_flow_kg_s, cr.vaporization_kg_s),
            ),
            None => cr.d_chip_temperature_k_s,
        };
        ChannelOutputs {
            valve_mass_flow_kg_s: vr.mass_flow_kg_s,
            nozzle_mass_flow_kg_s: cr.nozzle.mass_flow_kg_s,
            thrust_n: cr.nozzle.thrust_n,
            chamber_pressure_pa: p1,
        }
    }
}
