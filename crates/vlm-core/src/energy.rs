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
