//! The chip's thermal model in a run (`thruster.thermal`, docs/model.md §4c): eq. (23) as
//! printed, or an energy balance `C T' = P - G (T - T_amb) - P_prop` whose propellant heat
//! comes from the steady-flow enthalpies of [`crate::energy`] (IF97), tabulated once per
//! thruster. It lives with the thruster whose parameters hold it; [`crate::energy`] below it
//! knows only water.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::ThrusterParams;
use crate::energy::enthalpy_rise;
use crate::validate::{self, ParameterError};
use crate::water;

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
