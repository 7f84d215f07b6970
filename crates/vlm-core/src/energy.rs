//! The heat the propellant takes: water fed as liquid and leaving the chip as vapour, and
//! the heater power a steady operating point needs (docs/model.md §4b). Water properties
//! are IAPWS-IF97 ([`crate::water`]).
//!
//! A steady chip at chamber pressure `p` takes the mass flow `m` as compressed liquid at the
//! inlet temperature `T_in` and gives it out as vapour at the exit temperature `T_out`
//! (saturated when `T_out` is not above `T_sat(p)`), so by the steady-flow energy equation
//! (kinetic energy in the chamber neglected: at the chamber's velocities, metres per second,
//! it is 1e-6 of the enthalpy change) the heater supplies
//!
//! `P = P_loss + m (h_2(T_out, p) - h_1(T_in, p))`
//!
//! split into the liquid's warming to saturation `h'(p) - h_1(T_in, p)`, the latent heat
//! `h''(p) - h'(p)` and the vapour's superheat `h_2(T_out, p) - h''(p)`, with `h_1` and `h_2`
//! the IF97 region 1 and 2 enthalpies (eqs. (7), (15)) and `h'`, `h''` their values on the
//! saturation line. The pressure is taken as uniform through the chip (the pressure drop
//! along the channels changes `h_1` by `v dp`, 0.05 % of the total at 5 bar, and `h''` by
//! less).

use crate::water;

/// The specific heat the propellant takes, J/kg, by stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnthalpyRise {
    /// The liquid warmed from the inlet temperature to saturation, `h'(p) - h_1(T_in, p)`.
    pub liquid_j_kg: f64,
    /// The latent heat, `h''(p) - h'(p)`.
    pub latent_j_kg: f64,
    /// The vapour superheated from saturation to the exit temperature, `h_2(T_out, p) - h''(p)`
    /// (0 when the exit temperature is not above saturation).
    pub superheat_j_kg: f64,
}

impl EnthalpyRise {
    /// The whole rise, J/kg.
    pub fn total_j_kg(&self) -> f64 {
        self.liquid_j_kg + self.latent_j_kg + self.superheat_j_kg
    }
}

/// The enthalpy rise of water taken in as liquid at `inlet_temperature_k` and given out as
/// vapour at `exit_temperature_k` (saturated vapour for `None` or a temperature not above
/// `T_sat(p)`), all at `pressure_pa`. NaN where IF97's regions 1 and 2 do not reach (an inlet
/// at or above saturation, a pressure beyond 16.5 MPa).
pub fn enthalpy_rise(
    pressure_pa: f64,
    inlet_temperature_k: f64,
    exit_temperature_k: Option<f64>,
) -> EnthalpyRise {
    let h_in = water::region1_state(inlet_temperature_k, pressure_pa).enthalpy_j_kg;
    let h_l = water::saturated_liquid_enthalpy_j_kg(pressure_pa);
    let h_v = water::saturated_vapour_enthalpy_j_kg(pressure_pa);
    let t_sat = water::saturation_temperature_k(pressure_pa);
    let superheat_j_kg = match exit_temperature_k {
        Some(t) if t > t_sat => water::region2_state(t, pressure_pa).enthalpy_j_kg - h_v,
        Some(t) if t.is_nan() => f64::NAN,
        _ => 0.0,
    };
    EnthalpyRise { liquid_j_kg: h_l - h_in, latent_j_kg: h_v - h_l, superheat_j_kg }
}

/// The heater power of a steady operating point, W, by what it goes into.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeaterPower {
    /// Into the liquid's warming to saturation, W.
    pub liquid_w: f64,
    /// Into vaporisation, W.
    pub latent_w: f64,
    /// Into the vapour's superheat, W.
    pub superheat_w: f64,
    /// Lost to the surroundings, W (as given).
    pub loss_w: f64,
}

impl HeaterPower {
    /// What the propellant takes, W.
    pub fn propellant_w(&self) -> f64 {
        self.liquid_w + self.latent_w + self.superheat_w
    }

    /// The heater power, W.
    pub fn total_w(&self) -> f64 {
        self.propellant_w() + self.loss_w
    }
}

/// The heater power a chip needs to take `mass_flow_kg_s` of water in at
/// `inlet_temperature_k` and give it out as vapour at `exit_temperature_k` (saturated for
/// `None`) at `pressure_pa`, while losing `loss_w` to its surroundings (module docs).
pub fn required_heater_power(
    mass_flow_kg_s: f64,
    pressure_pa: f64,
    inlet_temperature_k: f64,
    exit_temperature_k: Option<f64>,
    loss_w: f64,
) -> HeaterPower {
    let rise = enthalpy_rise(pressure_pa, inlet_temperature_k, exit_temperature_k);
    HeaterPower {
        liquid_w: mass_flow_kg_s * rise.liquid_j_kg,
        latent_w: mass_flow_kg_s * rise.latent_j_kg,
        superheat_w: mass_flow_kg_s * rise.superheat_j_kg,
        loss_w,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the IAPWS-IF97 values at 0.5 MPa printed in steam tables (e.g. Wagner &
    /// Kretzschmar, *International Steam Tables*, 2nd ed., Springer 2008): saturated liquid
    /// 640.09 kJ/kg, saturated vapour 2748.1 kJ/kg, T_sat 424.98 K; compressed liquid at
    /// 20 C, 0.5 MPa 84.31 kJ/kg; superheated vapour at 200 C, 0.5 MPa 2855.9 kJ/kg. The
    /// tables print 5 significant digits: tolerance 0.05 kJ/kg (liquid), 0.1 kJ/kg (vapour).
    #[test]
    fn the_enthalpy_rise_matches_the_steam_tables() {
        let r = enthalpy_rise(5e5, 293.15, Some(473.15));
        assert!((r.liquid_j_kg - (640.09e3 - 84.31e3)).abs() < 0.1e3, "{r:?}");
        assert!((r.latent_j_kg - (2748.1e3 - 640.09e3)).abs() < 0.15e3, "{r:?}");
        assert!((r.superheat_j_kg - (2855.9e3 - 2748.1e3)).abs() < 0.2e3, "{r:?}");
        // Saturated exit: no superheat; below saturation, none either.
        assert_eq!(enthalpy_rise(5e5, 293.15, None).superheat_j_kg, 0.0);
        assert_eq!(enthalpy_rise(5e5, 293.15, Some(400.0)).superheat_j_kg, 0.0);
        // An inlet above saturation is not liquid: NaN, not a number that looks right.
        assert!(enthalpy_rise(5e5, 430.0, None).liquid_j_kg.is_nan());
    }

    #[test]
    fn the_heater_power_adds_the_loss_to_what_the_flow_takes() {
        let p = required_heater_power(1.2e-6, 5e5, 293.15, None, 0.5);
        let rise = enthalpy_rise(5e5, 293.15, None).total_j_kg();
        assert_eq!(p.propellant_w(), p.liquid_w + p.latent_w + p.superheat_w);
        assert!((p.propellant_w() - 1.2e-6 * rise).abs() <= 1e-15 * p.propellant_w() + 1e-18);
        assert_eq!(p.total_w(), p.propellant_w() + 0.5);
        // About 3 W to vaporise 1.2 mg/s from 20 C at 5 bar (docs/model.md §4).
        assert!((p.propellant_w() - 3.2).abs() < 0.1, "{}", p.propellant_w());
    }
}

// ---- the chip's energy balance in a run (docs/model.md §4c) -----------------------------

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::thruster::ThrusterParams;
use crate::validate::{self, ParameterError};

/// Which equation gives the chip temperature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ChipThermalModel {
    /// Eq. (23) as printed: `T' = -(T - T_amb) / tau + K P`, no load from the propellant.
    #[default]
    Paper,
    /// `C T' = P - G (T - T_amb) - P_prop`: the heater's power less the loss to the
    /// surroundings and the heat the propellant takes (module docs, docs/model.md §4c).
    EnergyBalance,
}

/// The chip's thermal model (`thruster.thermal`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ChipThermalParams {
    /// `paper` (eq. (23), the default) or `energy_balance`.
    pub model: ChipThermalModel,
    /// Heat capacity `C` of the chip, J/K (default: `1 / K` of (23), 0.0351 J/K).
    pub heat_capacity_j_k: Option<f64>,
    /// Loss conductance `G` to the surroundings, W/K (default: `1 / (K tau)` of (23),
    /// 2.94e-4 W/K).
    pub loss_conductance_w_k: Option<f64>,
    /// Temperature of the liquid reaching the chip, K (*our choice*: 293.15 K, the
    /// ambient of (23); the tank model is isothermal and has no temperature of its own).
    pub feed_temperature_k: f64,
}

impl Default for ChipThermalParams {
    fn default() -> Self {
        Self {
            model: ChipThermalModel::Paper,
            heat_capacity_j_k: None,
            loss_conductance_w_k: None,
            feed_temperature_k: 293.15,
        }
    }
}

impl ChipThermalParams {
    /// Checks every value under `prefix`.
    ///
    /// # Errors
    /// The first value out of its range.
    pub fn validate(&self, prefix: &str) -> Result<(), ParameterError> {
        if let Some(c) = self.heat_capacity_j_k {
            validate::in_range(prefix, "heat_capacity_j_k", c, 1e-6, 1e6)?;
        }
        if let Some(g) = self.loss_conductance_w_k {
            validate::in_range(prefix, "loss_conductance_w_k", g, 0.0, 1e3)?;
        }
        validate::in_range(prefix, "feed_temperature_k", self.feed_temperature_k, 274.0, 370.0)
    }
}

/// Points of the enthalpy tables, evenly spaced in `ln p`.
const TABLE_POINTS: usize = 1024;
/// The tables' pressure range, Pa: IF97's triple-point pressure to 16 MPa (regions 1 and 2
/// on the saturation line; the chamber never comes near the top).
const TABLE_PA: (f64, f64) = (water::MIN_SATURATION_PRESSURE_PA, 16.0e6);

/// The chip's energy balance with the IF97 enthalpies it needs, tabulated once (per
/// thruster, when the run is set up) so that the right-hand side pays an interpolation
/// (about 10 ns) rather than IF97's 330 ns per evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct ChipEnergy {
    /// Heat capacity `C`, J/K.
    pub heat_capacity_j_k: f64,
    /// Loss conductance `G`, W/K.
    pub loss_conductance_w_k: f64,
    /// Ambient temperature `T_amb`, K.
    pub ambient_temperature_k: f64,
    /// `(h'(p) - h_1(T_feed, p), h''(p) - h'(p))` at the grid points, J/kg.
    table: Vec<[f64; 2]>,
    ln_p0: f64,
    inv_step: f64,
}

impl ChipEnergy {
    /// The energy balance of thruster parameters `p`, or `None` for eq. (23).
    pub fn of(p: &ThrusterParams) -> Option<Self> {
        let t = &p.thermal;
        if t.model != ChipThermalModel::EnergyBalance {
            return None;
        }
        let k = p.heater.gain_k_w_s;
        let c = t.heat_capacity_j_k.unwrap_or(1.0 / k);
        let g = t.loss_conductance_w_k.unwrap_or(1.0 / (k * p.heater.time_constant_s));
        let (lo, hi) = (TABLE_PA.0.ln(), TABLE_PA.1.ln());
        let step = (hi - lo) / (TABLE_POINTS - 1) as f64;
        let p_feed_min = water::saturation_pressure_pa(t.feed_temperature_k);
        let table = (0..TABLE_POINTS)
            .map(|i| {
                let p_pa = (lo + step * i as f64).exp().clamp(TABLE_PA.0, TABLE_PA.1);
                // Below the feed's own saturation pressure the liquid would boil on entry:
                // it is taken at that pressure (a kPa, the chamber's first instants).
                let r = enthalpy_rise(p_pa.max(p_feed_min), t.feed_temperature_k, None);
                [r.liquid_j_kg, r.latent_j_kg]
            })
            .collect();
        Some(Self {
            heat_capacity_j_k: c,
            loss_conductance_w_k: g,
            ambient_temperature_k: p.heater.ambient_temperature_k,
            table,
            ln_p0: lo,
            inv_step: 1.0 / step,
        })
    }

    /// `(h'(p) - h_1(T_feed, p), h''(p) - h'(p))`, J/kg, by linear interpolation in `ln p`
    /// (held at the ends of the table: an evacuated chamber takes the triple point's).
    #[inline]
    pub fn specific_heats_j_kg(&self, p_pa: f64) -> (f64, f64) {
        let x =
            ((p_pa.max(TABLE_PA.0).ln() - self.ln_p0) * self.inv_step).clamp(0.0, (TABLE_POINTS - 1) as f64);
        let i = (x as usize).min(TABLE_POINTS - 2);
        let f = x - i as f64;
        let (a, b) = (self.table[i], self.table[i + 1]);
        (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
    }

    /// The heat the propellant takes, W: the liquid `m1` warmed from the feed temperature to
    /// saturation at the chamber pressure `p1_pa` as it enters, and the vaporised `m2` its
    /// latent heat; the vapour leaves saturated (the chamber gas is at saturation, paper
    /// II-B1), so there is no superheat.
    #[inline]
    pub fn propellant_power_w(&self, p1_pa: f64, m1_kg_s: f64, m2_kg_s: f64) -> f64 {
        let (liquid, latent) = self.specific_heats_j_kg(p1_pa);
        m1_kg_s * liquid + m2_kg_s * latent
    }

    /// The loss to the surroundings at chip temperature `t_k`, W.
    #[inline]
    pub fn loss_w(&self, t_k: f64) -> f64 {
        self.loss_conductance_w_k * (t_k - self.ambient_temperature_k)
    }

    /// `T'`, K/s: `(P - G (T - T_amb) - P_prop) / C`.
    #[inline]
    pub fn d_temperature_k_s(&self, t_k: f64, heater_w: f64, propellant_w: f64) -> f64 {
        (heater_w - self.loss_w(t_k) - propellant_w) / self.heat_capacity_j_k
    }
}
