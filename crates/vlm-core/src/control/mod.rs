//! Control laws: the valve's PI thrust controller (38) with its PWM stage, and the heater
//! drive. (The attitude PD law (37) and the thrust allocation live in
//! [`crate::attitude`].)
//!
//! All controllers are sampled: they run at the instants the scheduler of
//! [`crate::system`] gives them (the PWM period boundaries) and hold their outputs in
//! between, as on real hardware.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::thruster::HeaterParams;
use crate::validate::{self, ParameterError};

/// Gains and options of the valve's PI thrust controller, eq. (38):
/// `v = K_p e + K_i integral(e) dt`, with `e = F_ref - F` in N and `v` in V.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ThrustPiParams {
    /// Proportional gain `K_p`, V/N. Paper: 200.
    pub kp_v_n: f64,
    /// Integral gain `K_i`, V/(N s). Paper: 9500.
    pub ki_v_n_s: f64,
    /// Constant voltage added to the PI output, V. 0 in the paper.
    pub bias_v: f64,
    /// Add the model-based feed-forward duty (the static inverse of the valve and nozzle
    /// models, [`crate::system::Model::feedforward_duty`]) to the PI output. Not in the
    /// paper (*our retuning*).
    pub model_feedforward: bool,
    /// Conditional-integration anti-windup: the integral is frozen while the output is
    /// saturated and the error would drive it further into saturation.
    pub anti_windup: bool,
    /// Limit of the integral term `|K_i integral(e)|`, V. With feed-forward the integral only
    /// corrects the model's error, and a bound keeps it from winding up while the valve is
    /// shut and cannot act (e.g. while stored liquid boils off). `None`: no limit (paper).
    pub integral_limit_v: Option<f64>,
}

impl Default for ThrustPiParams {
    fn default() -> Self {
        Self::RETUNED
    }
}

impl ThrustPiParams {
    /// The paper's gains (Section V) in SI units, without feed-forward.
    pub const PAPER: Self = Self {
        kp_v_n: 200.0,
        ki_v_n_s: 9500.0,
        bias_v: 0.0,
        model_feedforward: false,
        anti_windup: true,
        integral_limit_v: None,
    };

    /// Our retuning (the default): model feed-forward plus PI (`docs/model.md`).
    pub const RETUNED: Self = Self {
        kp_v_n: 2500.0,
        ki_v_n_s: 25000.0,
        bias_v: 0.0,
        model_feedforward: true,
        anti_windup: true,
        integral_limit_v: Some(1.0),
    };

    /// Checks every value.
    ///
    /// # Errors
    ///
    /// The first value out of its range, with its field path.
    pub fn validate(&self, prefix: &str) -> Result<(), ParameterError> {
        validate::non_negative(prefix, "kp_v_n", self.kp_v_n)?;
        validate::non_negative(prefix, "ki_v_n_s", self.ki_v_n_s)?;
        validate::finite(prefix, "bias_v", self.bias_v)?;
        if let Some(l) = self.integral_limit_v {
            validate::non_negative(prefix, "integral_limit_v", l)?;
        }
        Ok(())
    }
}

/// The sampled PI controller (38) of one valve and its PWM stage.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ThrustPi {
    params: ThrustPiParams,
    /// `integral(e) dt`, N s.
    integral_n_s: f64,
}

/// One sample of [`ThrustPi`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PiOutput {
    /// Commanded voltage after saturation, V (in `[0, V_supply]`).
    pub voltage_v: f64,
    /// PWM duty `v / V_supply`, in `[0, 1]`.
    pub duty: f64,
    /// Thrust error `e`, N.
    pub error_n: f64,
    /// `true` if the output was limited.
    pub saturated: bool,
}

impl ThrustPi {
    /// A controller with zero integral.
    pub fn new(params: ThrustPiParams) -> Self {
        Self { params, integral_n_s: 0.0 }
    }

    /// The integral state, N s.
    pub fn integral_n_s(&self) -> f64 {
        self.integral_n_s
    }

    /// One sample: error `reference_n - measured_n`, held for `period_s`; the PWM amplitude
    /// is `supply_v`. The integral advances by forward Euler over the coming period (the
    /// discrete form of (38) on a zero-order hold).
    /// `feedforward_v` is added to the output (0 without feed-forward).
    pub fn sample(
        &mut self,
        reference_n: f64,
        measured_n: f64,
        feedforward_v: f64,
        period_s: f64,
        supply_v: f64,
    ) -> PiOutput {
        let p = &self.params;
        let e = reference_n - measured_n;
        let v_raw = feedforward_v + p.bias_v + p.kp_v_n * e + p.ki_v_n_s * self.integral_n_s;
        let v = v_raw.clamp(0.0, supply_v);
        let saturated = v != v_raw;
        let winding_up = (v_raw > supply_v && e > 0.0) || (v_raw < 0.0 && e < 0.0);
        if !(p.anti_windup && winding_up) {
            self.integral_n_s += e * period_s;
        }
        if let (Some(limit), true) = (p.integral_limit_v, p.ki_v_n_s > 0.0) {
            let max = limit / p.ki_v_n_s;
            self.integral_n_s = self.integral_n_s.clamp(-max, max);
        }
        PiOutput {
            voltage_v: v,
            duty: if supply_v > 0.0 { v / supply_v } else { 0.0 },
            error_n: e,
            saturated,
        }
    }
}

/// How the heater power of each thruster is set. The paper does not say; the default holds
/// the chip at 400 K, inside the 383-413 K range over which the vaporisation model (16) was
/// measured.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", tag = "mode", deny_unknown_fields)]
pub enum HeaterDrive {
    /// A constant power, W.
    ConstantPower {
        /// Heater power, W.
        power_w: f64,
    },
    /// A constant voltage across the heater: `P = V^2 / R(T)` with `R(T)` from eq. (24).
    ConstantVoltage {
        /// Heater voltage, V.
        voltage_v: f64,
    },
    /// A proportional temperature controller with the steady holding power as feed-forward:
    /// `P = clamp(P_hold + g (T_set - T), 0, P_max)`, `P_hold = (T_set - T_amb) / (K tau)`.
    /// With the feed-forward the steady temperature equals the set point exactly.
    SetPoint {
        /// Set point, K.
        temperature_k: f64,
        /// Proportional gain, W/K.
        gain_w_k: f64,
        /// Power limit, W.
        max_power_w: f64,
    },
    /// [`Self::SetPoint`]'s law from a supply of voltage `V` switched across the heater: the
    /// power is at most what the supply can drive through the heater's resistance,
    /// `P = clamp(P_hold + g (T_set - T), 0, V^2 / R(T))`, `R(T)` from eq. (24), so a hot chip
    /// gets less (docs/model.md §4c).
    SupplyLimited {
        /// Set point, K.
        temperature_k: f64,
        /// Proportional gain, W/K.
        gain_w_k: f64,
        /// Supply voltage, V.
        supply_voltage_v: f64,
    },
    /// A sampled PI temperature controller with anti-windup (docs/model.md §4c): at each PWM
    /// period start `t_k` it sets `P_k = clamp(P_hold + k_p e_k + I_k, 0, V^2 / R(T_k))`,
    /// `e_k = T_set - T(t_k)`, and integrates `I_{k+1} = I_k + k_i e_k T` unless the
    /// command is saturated and the error would drive it further (conditional
    /// integration); over the period the heater gets `min(P_k, V^2 / R(T))` from its
    /// supply.
    Pi {
        /// Set point, K.
        temperature_k: f64,
        /// Proportional gain, W/K.
        kp_w_k: f64,
        /// Integral gain, W/(K s).
        ki_w_k_s: f64,
        /// Supply voltage, V.
        supply_voltage_v: f64,
    },
    /// A held power from a supply of voltage `V`: `P = min(power_w, V^2 / R(T))` (what the
    /// sampled [`Self::Pi`] holds over each period).
    LimitedPower {
        /// Commanded power, W.
        power_w: f64,
        /// Supply voltage, V.
        supply_voltage_v: f64,
    },
}

impl Default for HeaterDrive {
    fn default() -> Self {
        Self::SetPoint { temperature_k: 400.0, gain_w_k: 0.01, max_power_w: 0.25 }
    }
}

impl HeaterDrive {
    /// Checks every value.
    ///
    /// # Errors
    ///
    /// The first value out of its range, with its field path.
    pub fn validate(&self, prefix: &str) -> Result<(), ParameterError> {
        match *self {
            Self::ConstantPower { power_w } => validate::non_negative(prefix, "power_w", power_w),
            Self::ConstantVoltage { voltage_v } => validate::finite(prefix, "voltage_v", voltage_v),
            Self::SetPoint { temperature_k, gain_w_k, max_power_w } => {
                validate::in_range(prefix, "temperature_k", temperature_k, 200.0, 1000.0)?;
                validate::non_negative(prefix, "gain_w_k", gain_w_k)?;
                validate::non_negative(prefix, "max_power_w", max_power_w)
            }
            Self::SupplyLimited { temperature_k, gain_w_k, supply_voltage_v } => {
                validate::in_range(prefix, "temperature_k", temperature_k, 200.0, 1000.0)?;
                validate::non_negative(prefix, "gain_w_k", gain_w_k)?;
                validate::in_range(prefix, "supply_voltage_v", supply_voltage_v, 0.0, 1e3)
            }
            Self::Pi { temperature_k, kp_w_k, ki_w_k_s, supply_voltage_v } => {
                validate::in_range(prefix, "temperature_k", temperature_k, 200.0, 1000.0)?;
                validate::in_range(prefix, "kp_w_k", kp_w_k, 0.0, 1e6)?;
                validate::in_range(prefix, "ki_w_k_s", ki_w_k_s, 0.0, 1e6)?;
                validate::in_range(prefix, "supply_voltage_v", supply_voltage_v, 0.0, 1e3)
            }
            Self::LimitedPower { power_w, supply_voltage_v } => {
                validate::in_range(prefix, "power_w", power_w, 0.0, 1e6)?;
                validate::in_range(prefix, "supply_voltage_v", supply_voltage_v, 0.0, 1e3)
            }
        }
    }

    /// Heater power, W, at chip temperature `t_k` (continuous in `t_k`). Always inlined: it
    /// is in every channel right-hand side (performance.md).
    // Measured: the compiler's own choice changed with the code around the calls.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    pub fn power_w(&self, heater: &HeaterParams, t_k: f64) -> f64 {
        match *self {
            Self::ConstantPower { power_w } => power_w,
            Self::ConstantVoltage { voltage_v } => voltage_v * voltage_v / heater.resistance_at_ohm(t_k),
            Self::SetPoint { temperature_k, gain_w_k, max_power_w } => {
                (heater.holding_power_w(temperature_k) + gain_w_k * (temperature_k - t_k))
                    .clamp(0.0, max_power_w)
            }
            Self::SupplyLimited { temperature_k, gain_w_k, supply_voltage_v } => {
                let max_w = supply_voltage_v * supply_voltage_v / heater.resistance_at_ohm(t_k);
                (heater.holding_power_w(temperature_k) + gain_w_k * (temperature_k - t_k)).clamp(0.0, max_w)
            }
            // Before its first sample the PI commands nothing (the run loop holds its
            // command in `LimitedPower`).
            Self::Pi { .. } => 0.0,
            Self::LimitedPower { power_w, supply_voltage_v } => {
                power_w.min(supply_voltage_v * supply_voltage_v / heater.resistance_at_ohm(t_k)).max(0.0)
            }
        }
    }
}

/// The state of a sampled PI heater controller ([`HeaterDrive::Pi`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeaterPi {
    /// The integral term, W.
    pub integral_w: f64,
}

impl HeaterPi {
    /// The command at chip temperature `t_k` for a `period_s` sample of `drive` (a
    /// [`HeaterDrive::Pi`]; anything else commands its own power law), W, and the
    /// integrator's update (conditional integration against windup).
    pub fn sample(&mut self, drive: &HeaterDrive, heater: &HeaterParams, t_k: f64, period_s: f64) -> f64 {
        let HeaterDrive::Pi { temperature_k, kp_w_k, ki_w_k_s, supply_voltage_v } = *drive else {
            return drive.power_w(heater, t_k);
        };
        let max_w = supply_voltage_v * supply_voltage_v / heater.resistance_at_ohm(t_k);
        let e = temperature_k - t_k;
        let u = heater.holding_power_w(temperature_k) + kp_w_k * e + self.integral_w;
        let command = u.clamp(0.0, max_w);
        let winding_up = (u > max_w && e > 0.0) || (u < 0.0 && e < 0.0);
        if !winding_up {
            self.integral_w += ki_w_k_s * e * period_s;
        }
        command
    }
}
