//! Chip temperature (23) and heater resistance (24).
//!
//! Eq. (23) is the transfer function `T(s) / P(s) = K / (s + 1/tau)` of the chip
//! temperature *rise* over its surroundings. In the time domain, with `T_amb` the ambient
//! (initial, unheated) temperature:
//!
//! `dT_n/dt = -(T_n - T_amb) / tau + K P`,
//!
//! so a constant power `P` settles at `T_amb + K tau P`. The paper does not couple the
//! vaporisation enthalpy into (23); neither do we (its `K` and `tau` were identified with
//! the thruster firing).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::validate::{self, ParameterError};

/// Parameters of the chip temperature (23) and the heater resistance (24).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct HeaterParams {
    /// Time constant `tau` of eq. (23), s, in [1e-3, 1e7]. Paper text: 119.5 s (Table I
    /// reference: 120).
    pub time_constant_s: f64,
    /// Gain `K` of eq. (23), K/(W s). Paper text: 28.5 (Table I reference: 30).
    pub gain_k_w_s: f64,
    /// Ambient temperature `T_amb` that (23) relaxes to without power, K. *Our choice*:
    /// 293.15 K.
    pub ambient_temperature_k: f64,
    /// Heater resistance `R_0` at `T_0`, Ohm (eq. (24)). Not in the paper; *our choice*:
    /// 20 Ohm (MEMS thin-film heaters of ref. 8 of the paper are tens of Ohm).
    pub resistance_ohm: f64,
    /// Reference temperature `T_0` of `R_0`, K. *Our choice*: 293.15 K.
    pub reference_temperature_k: f64,
    /// Temperature coefficient `alpha` of eq. (24), 1/K. Table III: 1e-3 (text: 1.09e-3).
    pub resistance_coefficient_1_k: f64,
}

impl Default for HeaterParams {
    fn default() -> Self {
        Self {
            time_constant_s: 119.5,
            gain_k_w_s: 28.5,
            ambient_temperature_k: 293.15,
            resistance_ohm: 20.0,
            reference_temperature_k: 293.15,
            resistance_coefficient_1_k: 1e-3,
        }
    }
}

impl HeaterParams {
    /// Checks every value.
    ///
    /// # Errors
    ///
    /// The first value out of its range, with its field path.
    pub fn validate(&self, prefix: &str) -> Result<(), ParameterError> {
        // A lumped chip (23) responds in no less than a millisecond. A shorter time constant
        // is a stiff mode that no chip has, which an explicit method crawls through (at
        // 1e-12 s, 0.2 s simulated did not finish in 20 s).
        validate::in_range(prefix, "time_constant_s", self.time_constant_s, 1e-3, 1e7)?;
        validate::positive(prefix, "gain_k_w_s", self.gain_k_w_s)?;
        validate::positive(prefix, "ambient_temperature_k", self.ambient_temperature_k)?;
        validate::positive(prefix, "resistance_ohm", self.resistance_ohm)?;
        validate::positive(prefix, "reference_temperature_k", self.reference_temperature_k)?;
        validate::finite(prefix, "resistance_coefficient_1_k", self.resistance_coefficient_1_k)
    }

    /// Steady-state rise per watt, `K tau`, K/W.
    pub fn steady_gain_k_w(&self) -> f64 {
        self.gain_k_w_s * self.time_constant_s
    }

    /// The constant power, W, that holds the chip at `temperature_k` in steady state.
    pub fn holding_power_w(&self, temperature_k: f64) -> f64 {
        ((temperature_k - self.ambient_temperature_k) / self.steady_gain_k_w()).max(0.0)
    }

    /// Eq. (24): heater resistance at chip temperature `t_k`, Ohm:
    /// `R = alpha R_0 (T - T_0) + R_0`.
    #[inline]
    pub fn resistance_at_ohm(&self, t_k: f64) -> f64 {
        self.resistance_ohm * (1.0 + self.resistance_coefficient_1_k * (t_k - self.reference_temperature_k))
    }

    /// The inverse of eq. (24): the chip temperature that a measured resistance indicates, K
    /// (how the thruster's integrated heater doubles as its temperature sensor, ref. 8 of the paper).
    pub fn temperature_from_resistance_k(&self, r_ohm: f64) -> f64 {
        self.reference_temperature_k + (r_ohm / self.resistance_ohm - 1.0) / self.resistance_coefficient_1_k
    }
}

/// Eq. (23) in the time domain: `dT_n/dt`, K/s, at chip temperature `t_k` and heater power
/// `power_w`.
#[inline]
pub fn d_chip_temperature_k_s(p: &HeaterParams, t_k: f64, power_w: f64) -> f64 {
    -(t_k - p.ambient_temperature_k) / p.time_constant_s + p.gain_k_w_s * power_w
}
