//! Saturated water vapour: the Antoine equation (11) and the linearisations (12)-(14) and
//! (20)-(22) of the paper.
//!
//! The chamber gas is assumed saturated (paper, Section II-B1), so its temperature is a
//! function of its pressure alone, `T = T_sat(p)`. Two terms of that function enter the
//! thruster model:
//!
//! - the *flow term* `phi1(p) = p / sqrt(T(p))` of the choked nozzle flow (3), (12);
//! - the *density term* `phi2(p) = p / T(p) = rho_v R_s` of the ideal gas law (19), (20).
//!
//! The paper replaces both by their first-order Taylor polynomials at `p_s` (3 bar):
//! `phi1 ~ alpha1 p + beta1`, `phi2 ~ alpha2 p + beta2`. The closed form printed as (13)
//! lacks a factor 1/2 on its `B / ln 10` term and (22) is garbled; [`Linearization::taylor`]
//! computes the coefficients from the derivative of `T(p)` instead (see `docs/model.md`).
//!
//! Both terms are only meaningful where the saturated-vapour assumption and the Antoine fit
//! hold (372.15-647.15 K, about 1-220 bar). The chamber passes through lower pressures at
//! start-up and shut-down, so below a *knee* pressure `p_k` (default: the lower end of the
//! Antoine range, 0.995 bar) both terms continue as an ideal gas at the knee's temperature:
//! `phi(p) = phi(p_k) p / p_k`. That keeps them continuous, monotone and zero at zero
//! pressure (no nozzle flow out of an empty chamber), in both the exact and the linearised
//! modes.
//!
//! The curve `T_sat(p)` itself is selectable ([`SaturationCurve`], `thruster.saturation`):
//! the paper's Antoine fit (11) (default), or the IAPWS-IF97 saturation-temperature equation
//! (31) of region 4 ([`crate::water`]). Everything above applies to either: with `if97` the
//! exact terms use the IF97 `T_sat(p)`, and the Taylor coefficients are those of the IF97
//! terms at `p_s`, by the same derivation with `T'` the slope of eq. (31). The knee stays at
//! its default, the lower end of the Antoine range, unless `knee_pressure_pa` is set.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::water;

/// Rounding steps of `ln p` within which the Newton iteration of the pressure model (19)
/// counts as converged ([`SaturatedVapour::pressure_from_density_term`]).
const NEWTON_ROUNDING_STEPS: f64 = 4.0;

/// Coefficients of the Antoine equation (11), `T = B / (A - log10 p) + C`, with `p` in Pa
/// and `T` in K.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Antoine {
    /// `A` of eq. (11), dimensionless (for `p` in Pa). Paper: 10.27.
    pub a: f64,
    /// `B` of eq. (11), K. Paper: 1810.94 K.
    pub b_k: f64,
    /// `C` of eq. (11), K. Paper: 28.67 K.
    pub c_k: f64,
    /// Lower end of the temperature range in which the fit holds, K. Paper: 372.15 K.
    pub min_temperature_k: f64,
    /// Upper end of that range, K. Paper: 647.15 K.
    pub max_temperature_k: f64,
}

impl Default for Antoine {
    fn default() -> Self {
        Self::WATER
    }
}

impl Antoine {
    /// The paper's coefficients for water (Section II-B1, after eq. (11)).
    pub const WATER: Self =
        Self { a: 10.27, b_k: 1810.94, c_k: 28.67, min_temperature_k: 372.15, max_temperature_k: 647.15 };

    /// Eq. (11): saturation temperature, K, at pressure `p_pa` (Pa, > 0).
    #[inline]
    pub fn temperature_k(&self, p_pa: f64) -> f64 {
        self.b_k / (self.a - p_pa.log10()) + self.c_k
    }

    /// The inverse of eq. (11): saturation pressure, Pa, at temperature `t_k` (K, > C).
    #[inline]
    pub fn pressure_pa(&self, t_k: f64) -> f64 {
        10f64.powf(self.a - self.b_k / (t_k - self.c_k))
    }

    /// `dT/dp` of eq. (11), K/Pa: `B / ((A - log10 p)^2 p ln 10)`.
    #[inline]
    pub fn dtemperature_dpressure_k_pa(&self, p_pa: f64) -> f64 {
        let u = self.a - p_pa.log10();
        self.b_k / (u * u * p_pa * std::f64::consts::LN_10)
    }

    /// Pressure range, Pa, in which the fit holds (the images of the temperature range).
    pub fn pressure_range_pa(&self) -> (f64, f64) {
        (self.pressure_pa(self.min_temperature_k), self.pressure_pa(self.max_temperature_k))
    }

    /// Exact flow term `p / sqrt(T(p))`, Pa K^-1/2, eq. (12) left-hand side.
    #[inline]
    pub fn flow_term(&self, p_pa: f64) -> f64 {
        p_pa / self.temperature_k(p_pa).sqrt()
    }

    /// Exact density term `p / T(p)`, Pa/K, eq. (19).
    #[inline]
    pub fn density_term(&self, p_pa: f64) -> f64 {
        p_pa / self.temperature_k(p_pa)
    }
}

/// First-order Taylor coefficients of the flow and density terms at `p_s`: eqs. (12)-(14)
/// and (20)-(22).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Linearization {
    /// `alpha1`, K^-1/2: slope of `p / sqrt(T)`, eq. (13) (corrected).
    pub alpha1: f64,
    /// `beta1`, Pa K^-1/2: intercept of `p / sqrt(T)`, eq. (14).
    pub beta1: f64,
    /// `alpha2`, K^-1: slope of `p / T`, eq. (21).
    pub alpha2: f64,
    /// `beta2`, Pa K^-1: intercept of `p / T`, eq. (22) (corrected).
    pub beta2: f64,
}

impl Linearization {
    /// The coefficients quoted in the paper (Section II-B, Table I reference values).
    pub const PAPER: Self = Self { alpha1: 0.048, beta1: 626.99, alpha2: 0.0023, beta2: 62.17 };

    /// The Taylor coefficients at `p_s_pa` of the exact terms of `antoine`.
    ///
    /// With `T' = dT/dp`:
    /// - `alpha1 = d/dp (p T^-1/2) = T^-1/2 - p T' / (2 T^3/2)`, `beta1 = p_s / sqrt(T) - alpha1 p_s`;
    /// - `alpha2 = d/dp (p / T) = 1/T - p T' / T^2`, `beta2 = p_s / T - alpha2 p_s`.
    ///
    /// Written with `u = A - log10 p_s`, `alpha1 = (B u + C u^2 - B / (2 ln 10)) /
    /// ((C + B/u)^3/2 u^2)`: the paper's eq. (13) prints `B / ln 10` without the 1/2.
    pub fn taylor(antoine: &Antoine, p_s_pa: f64) -> Self {
        let t = antoine.temperature_k(p_s_pa);
        let p_dt = p_s_pa * antoine.dtemperature_dpressure_k_pa(p_s_pa);
        Self::from_curve_at(p_s_pa, t, p_dt)
    }

    /// [`Self::taylor`] for the IAPWS-IF97 saturation line: the same derivation with
    /// `T = T_sat(p_s)` of IF97 eq. (31) and `T'` its slope
    /// ([`crate::water::dsaturation_temperature_dpressure_k_pa`]).
    pub fn taylor_if97(p_s_pa: f64) -> Self {
        let t = water::saturation_temperature_k(p_s_pa);
        let p_dt = p_s_pa * water::dsaturation_temperature_dpressure_k_pa(p_s_pa);
        Self::from_curve_at(p_s_pa, t, p_dt)
    }

    /// The coefficients at `p_s_pa` of a curve with `T(p_s) = t` and `p_s T'(p_s) = p_dt`.
    fn from_curve_at(p_s_pa: f64, t: f64, p_dt: f64) -> Self {
        let alpha1 = (1.0 - 0.5 * p_dt / t) / t.sqrt();
        let alpha2 = (1.0 - p_dt / t) / t;
        Self {
            alpha1,
            beta1: p_s_pa / t.sqrt() - alpha1 * p_s_pa,
            alpha2,
            beta2: p_s_pa / t - alpha2 * p_s_pa,
        }
    }

    /// Linearised flow term `alpha1 p + beta1`, Pa K^-1/2, eq. (12) right-hand side.
    #[inline]
    pub fn flow_term(&self, p_pa: f64) -> f64 {
        self.alpha1 * p_pa + self.beta1
    }

    /// Linearised density term `alpha2 p + beta2`, Pa/K (the relation behind eq. (20)).
    #[inline]
    pub fn density_term(&self, p_pa: f64) -> f64 {
        self.alpha2 * p_pa + self.beta2
    }
}

/// Which form of a saturated-vapour term the model uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum VapourModel {
    /// The paper's first-order Taylor polynomials, eqs. (15) and (20).
    #[default]
    Linearized,
    /// The exact form, eqs. (3) and (19) with `T = T_sat(p)` of the selected
    /// [`SaturationCurve`]: (11) by default, IF97 (31) with `saturation = "if97"` (the
    /// variant keeps its historical name).
    Antoine,
}

/// Which saturation line `T_sat(p)` the chamber and nozzle use (`thruster.saturation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum SaturationCurve {
    /// The paper's Antoine fit (11) with `thruster.antoine`'s coefficients (default).
    #[default]
    Antoine,
    /// The IAPWS-IF97 saturation-temperature equation (31) of region 4 (module `water`,
    /// through the `seuif97` crate), valid 611.213 Pa-22.064 MPa; held at the critical
    /// temperature above 22.064 MPa, where water has no saturation line.
    If97,
}

impl SaturationCurve {
    /// The pressure range, Pa, in which the curve holds: the Antoine fit's
    /// ([`Antoine::pressure_range_pa`]) or IF97 region 4's.
    pub fn pressure_range_pa(self, antoine: &Antoine) -> (f64, f64) {
        match self {
            Self::Antoine => antoine.pressure_range_pa(),
            Self::If97 => (water::MIN_SATURATION_PRESSURE_PA, water::CRITICAL_PRESSURE_PA),
        }
    }
}

/// IF97 `T_sat(p)`, K, with the pressure clamped to the range of eq. (31): a total function
/// for the solvers (below 611 Pa it is never used: the knee is higher).
#[inline]
fn if97_temperature_k(p_pa: f64) -> f64 {
    water::saturation_temperature_k(
        p_pa.clamp(water::MIN_SATURATION_PRESSURE_PA, water::CRITICAL_PRESSURE_PA),
    )
}

/// The slope of [`if97_temperature_k`], K/Pa (zero where the pressure is clamped).
#[inline]
fn if97_dtemperature_dpressure_k_pa(p_pa: f64) -> f64 {
    if (water::MIN_SATURATION_PRESSURE_PA..=water::CRITICAL_PRESSURE_PA).contains(&p_pa) {
        water::dsaturation_temperature_dpressure_k_pa(p_pa)
    } else {
        0.0
    }
}

/// Where the linearisation coefficients come from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LinearizationSource {
    /// Taylor coefficients of the Antoine terms at `p_s_pa` (the paper's method; default
    /// 3 bar).
    Taylor {
        /// Linearisation pressure `p_s`, Pa.
        p_s_pa: f64,
    },
    /// Explicit coefficients (e.g. Table I's minimum or maximum for a sensitivity study).
    Explicit(Linearization),
}

impl Default for LinearizationSource {
    fn default() -> Self {
        Self::Taylor { p_s_pa: 3.0e5 }
    }
}

impl LinearizationSource {
    /// The coefficients for the given Antoine fit.
    pub fn resolve(&self, antoine: &Antoine) -> Linearization {
        match *self {
            Self::Taylor { p_s_pa } => Linearization::taylor(antoine, p_s_pa),
            Self::Explicit(lin) => lin,
        }
    }

    /// The coefficients for the given saturation curve: Taylor coefficients of the Antoine
    /// terms ([`Self::resolve`]) or of the IF97 ones ([`Linearization::taylor_if97`]).
    pub fn resolve_for(&self, curve: SaturationCurve, antoine: &Antoine) -> Linearization {
        match (*self, curve) {
            (Self::Taylor { p_s_pa }, SaturationCurve::If97) => Linearization::taylor_if97(p_s_pa),
            _ => self.resolve(antoine),
        }
    }
}

/// The saturated-vapour relations used by one thruster: the flow term for the nozzle and the
/// density term (and its inverse) for the chamber pressure, each in its selected form, with
/// the ideal-gas continuation below the knee pressure (see the module documentation).
///
/// Built once from the parameters; every method is allocation-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SaturatedVapour {
    antoine: Antoine,
    curve: SaturationCurve,
    lin: Linearization,
    flow_model: VapourModel,
    pressure_model: VapourModel,
    knee_pa: f64,
    /// `phi1(p_k) / p_k`, K^-1/2.
    flow_slope_below_knee: f64,
    /// `phi2(p_k) / p_k`, K^-1.
    density_slope_below_knee: f64,
    /// `phi2(p_k)`, Pa/K.
    density_at_knee: f64,
    /// `1 / density_slope_below_knee`, K.
    inverse_density_slope_below_knee: f64,
    /// `1 / alpha2`, K.
    inverse_alpha2: f64,
}

impl SaturatedVapour {
    /// Builds the relations on the Antoine curve (11). `knee_pa` must be positive and the
    /// selected forms increasing above it (the caller validates: see
    /// [`crate::thruster::ThrusterParams::validate`]).
    pub fn new(
        antoine: Antoine,
        lin: Linearization,
        flow_model: VapourModel,
        pressure_model: VapourModel,
        knee_pa: f64,
    ) -> Self {
        Self::with_curve(antoine, SaturationCurve::Antoine, lin, flow_model, pressure_model, knee_pa)
    }

    /// [`Self::new`] on the saturation curve `curve` (`antoine` is used only by
    /// [`SaturationCurve::Antoine`]).
    pub fn with_curve(
        antoine: Antoine,
        curve: SaturationCurve,
        lin: Linearization,
        flow_model: VapourModel,
        pressure_model: VapourModel,
        knee_pa: f64,
    ) -> Self {
        let mut s = Self {
            antoine,
            curve,
            lin,
            flow_model,
            pressure_model,
            knee_pa,
            flow_slope_below_knee: 0.0,
            density_slope_below_knee: 0.0,
            density_at_knee: 0.0,
            inverse_density_slope_below_knee: 0.0,
            inverse_alpha2: 1.0 / lin.alpha2,
        };
        s.flow_slope_below_knee = s.flow_term_above_knee(knee_pa) / knee_pa;
        s.density_at_knee = s.density_term_above_knee(knee_pa);
        s.density_slope_below_knee = s.density_at_knee / knee_pa;
        s.inverse_density_slope_below_knee = knee_pa / s.density_at_knee;
        s
    }

    /// The Antoine fit.
    pub fn antoine(&self) -> &Antoine {
        &self.antoine
    }

    /// The saturation curve in use.
    pub fn curve(&self) -> SaturationCurve {
        self.curve
    }

    /// `T_sat(p)` of the selected curve, K (no knee: see [`Self::saturation_temperature_k`]).
    #[inline]
    pub fn curve_temperature_k(&self, p_pa: f64) -> f64 {
        match self.curve {
            SaturationCurve::Antoine => self.antoine.temperature_k(p_pa),
            SaturationCurve::If97 => if97_temperature_k(p_pa),
        }
    }

    /// `dT_sat/dp` of the selected curve, K/Pa.
    #[inline]
    pub fn curve_dtemperature_dpressure_k_pa(&self, p_pa: f64) -> f64 {
        match self.curve {
            SaturationCurve::Antoine => self.antoine.dtemperature_dpressure_k_pa(p_pa),
            SaturationCurve::If97 => if97_dtemperature_dpressure_k_pa(p_pa),
        }
    }

    /// The linearisation coefficients in use (also in the exact mode, for reporting).
    pub fn linearization(&self) -> &Linearization {
        &self.lin
    }

    /// The knee pressure, Pa.
    pub fn knee_pa(&self) -> f64 {
        self.knee_pa
    }

    #[inline]
    fn flow_term_above_knee(&self, p_pa: f64) -> f64 {
        match (self.flow_model, self.curve) {
            (VapourModel::Linearized, _) => self.lin.flow_term(p_pa),
            (VapourModel::Antoine, SaturationCurve::Antoine) => self.antoine.flow_term(p_pa),
            (VapourModel::Antoine, SaturationCurve::If97) => p_pa / if97_temperature_k(p_pa).sqrt(),
        }
    }

    #[inline]
    fn density_term_above_knee(&self, p_pa: f64) -> f64 {
        match (self.pressure_model, self.curve) {
            (VapourModel::Linearized, _) => self.lin.density_term(p_pa),
            (VapourModel::Antoine, SaturationCurve::Antoine) => self.antoine.density_term(p_pa),
            (VapourModel::Antoine, SaturationCurve::If97) => p_pa / if97_temperature_k(p_pa),
        }
    }

    /// The flow term `p / sqrt(T)` of eq. (3)/(12), Pa K^-1/2, for chamber pressure
    /// `p_pa >= 0`.
    #[inline]
    pub fn flow_term(&self, p_pa: f64) -> f64 {
        if p_pa >= self.knee_pa {
            self.flow_term_above_knee(p_pa)
        } else {
            self.flow_slope_below_knee * p_pa.max(0.0)
        }
    }

    /// The gas temperature implied by the flow term, K: `T = (p / phi1(p))^2`. In the exact
    /// mode above the knee this is `T_sat(p)`.
    #[inline]
    pub fn flow_temperature_k(&self, p_pa: f64) -> f64 {
        let r = self.flow_temperature_sqrt(p_pa);
        r * r
    }

    /// `sqrt(T)` of [`Self::flow_temperature_k`], K^1/2: `p / phi1(p)` itself (no square
    /// root needed).
    #[inline]
    pub fn flow_temperature_sqrt(&self, p_pa: f64) -> f64 {
        let p = p_pa.max(self.knee_pa * 1e-9);
        p / self.flow_term(p)
    }

    /// The saturation temperature `T_sat(p)` of eq. (11) (or IF97 (31)), K, held at its knee
    /// value below the knee pressure (where the ideal-gas continuation keeps the temperature
    /// constant).
    #[inline]
    pub fn saturation_temperature_k(&self, p_pa: f64) -> f64 {
        self.curve_temperature_k(p_pa.max(self.knee_pa))
    }

    /// The density term `p / T`, Pa/K (eq. (19)/(20) relation), for `p_pa >= 0`.
    #[inline]
    pub fn density_term(&self, p_pa: f64) -> f64 {
        if p_pa >= self.knee_pa {
            self.density_term_above_knee(p_pa)
        } else {
            self.density_slope_below_knee * p_pa.max(0.0)
        }
    }

    /// The slope `d(p/T)/dp` of [`Self::density_term`], 1/K: `alpha2` in the linearised form,
    /// `(1 - p T_sat'(p) / T_sat) / T_sat` in the exact one, `phi2(p_k) / p_k` below the knee.
    pub fn density_term_slope_1_k(&self, p_pa: f64) -> f64 {
        if p_pa < self.knee_pa {
            return self.density_slope_below_knee;
        }
        match self.pressure_model {
            VapourModel::Linearized => self.lin.alpha2,
            VapourModel::Antoine => {
                let t = self.curve_temperature_k(p_pa);
                (1.0 - p_pa * self.curve_dtemperature_dpressure_k_pa(p_pa) / t) / t
            }
        }
    }

    /// Eq. (20) (linearised) or (19) with (11) or IF97 (31) (exact): the pressure, Pa, at
    /// which the density term equals `y = m R_s / V` (Pa/K). Zero for `y <= 0`.
    // Inlined with the exact mode's Newton solve out of line: every channel right-hand side
    // calls it, and the compiler did not inline the whole (docs/performance.md).
    #[inline]
    pub fn pressure_from_density_term(&self, y_pa_k: f64) -> f64 {
        if y_pa_k <= 0.0 {
            return 0.0;
        }
        if y_pa_k <= self.density_at_knee {
            return y_pa_k * self.inverse_density_slope_below_knee;
        }
        match self.pressure_model {
            // Eq. (20): p = (m R_s / V - beta2) / alpha2.
            VapourModel::Linearized => (y_pa_k - self.lin.beta2) * self.inverse_alpha2,
            VapourModel::Antoine => self.exact_pressure_from_density_term(y_pa_k),
        }
    }

    /// Eq. (19) solved for the pressure with the selected curve, above the knee.
    #[inline(never)]
    fn exact_pressure_from_density_term(&self, y_pa_k: f64) -> f64 {
        match self.curve {
            SaturationCurve::Antoine => {
                let an = &self.antoine;
                self.invert_density(
                    y_pa_k,
                    an.max_temperature_k,
                    |p| an.temperature_k(p),
                    |p| an.dtemperature_dpressure_k_pa(p),
                )
            }
            SaturationCurve::If97 => self.invert_density(
                y_pa_k,
                water::CRITICAL_TEMPERATURE_K,
                if97_temperature_k,
                if97_dtemperature_dpressure_k_pa,
            ),
        }
    }

    /// Solves `p / T_sat(p) = y` for `p > p_k` by Newton's method on `ln p`, safeguarded by
    /// bisection, for the curve `t_k(p)` with slope `dt_k(p)` and highest temperature
    /// `max_temperature_k`. `p / T_sat(p)` is increasing for (11) wherever
    /// `A - log10 p > 1 / ln 10`, i.e. everywhere below about 5e9 Pa, and for IF97 (31)
    /// (held at `T_c` above the critical pressure) everywhere.
    fn invert_density(
        &self,
        y: f64,
        max_temperature_k: f64,
        t_k: impl Fn(f64) -> f64,
        dt_k: impl Fn(f64) -> f64,
    ) -> f64 {
        let mut lo = self.knee_pa.ln();
        // An upper bracket: p / T is at least p / T_max in the valid range.
        let mut hi = (y * max_temperature_k.max(1000.0)).max(self.knee_pa * 2.0).ln();
        // Start from the ideal gas at the temperature of the last knee-normalised guess.
        let mut s = (y * t_k(y * 400.0).clamp(300.0, 700.0)).ln().clamp(lo, hi);
        for _ in 0..60 {
            let p = s.exp();
            let t = t_k(p);
            let g = p / t - y;
            if g > 0.0 {
                hi = s;
            } else {
                lo = s;
            }
            // d(p/T)/d(ln p) = p (1/T - p T' / T^2).
            let dg = p * (1.0 - p * dt_k(p) / t) / t;
            let mut next = s - g / dg;
            // Converged when Newton's step is within a few rounding steps of `ln p` (one
            // is 1.8e-15 near 3 bar): quadratic convergence leaves an error far below that.
            // This comes before the bracket's safeguard: the converged point is usually an
            // end of the bracket itself (the last iterate that moved it), and a step onto
            // it was taken for a step outside and bisected: 20-29 iterations a call where
            // 4 do (test `density_inversion_converges_in_a_few_newton_steps`). The bound
            // was also below one rounding step (1e-15 absolute), met only at an exact fixed
            // point.
            if (next - s).abs() <= NEWTON_ROUNDING_STEPS * f64::EPSILON * s.abs() {
                s = next;
                break;
            }
            if next <= lo || next >= hi || !next.is_finite() {
                next = 0.5 * (lo + hi);
            }
            s = next;
        }
        s.exp()
    }
}

#[cfg(test)]
mod tests {
    use std::cell::Cell;

    use super::{
        Antoine, Linearization, SaturatedVapour, SaturationCurve, VapourModel,
        if97_dtemperature_dpressure_k_pa, if97_temperature_k,
    };
    use crate::water;

    /// The Newton inversion of (19) stops at its converged step: 4-5 evaluations of the
    /// curve a call over 1-5 bar, for Antoine and IF97, where the loop took 20-29 iterations
    /// on average (and up to its 60) when it ran on until its bracket collapsed; and it
    /// returns the pressure to round-off. Truth: `density_term` is the closed-form forward relation, so the round
    /// trip must give back `p`.
    #[test]
    fn density_inversion_converges_in_a_few_newton_steps() {
        let an = Antoine::WATER;
        for curve in [SaturationCurve::Antoine, SaturationCurve::If97] {
            let v = SaturatedVapour::with_curve(
                an,
                curve,
                Linearization::taylor(&an, 3e5),
                VapourModel::Antoine,
                VapourModel::Antoine,
                an.pressure_range_pa().0,
            );
            let mut most = 0;
            for k in 0..=400 {
                let p = 1e5 + 1e3 * f64::from(k);
                let y = v.density_term(p);
                let n = Cell::new(0);
                let back = match curve {
                    SaturationCurve::Antoine => v.invert_density(
                        y,
                        an.max_temperature_k,
                        |q| {
                            n.set(n.get() + 1);
                            an.temperature_k(q)
                        },
                        |q| an.dtemperature_dpressure_k_pa(q),
                    ),
                    SaturationCurve::If97 => v.invert_density(
                        y,
                        water::CRITICAL_TEMPERATURE_K,
                        |q| {
                            n.set(n.get() + 1);
                            if97_temperature_k(q)
                        },
                        if97_dtemperature_dpressure_k_pa,
                    ),
                };
                // Tolerance: the stop's 4 rounding steps of `ln p` (12 near 3 bar) are
                // 1e-14 of p, far more than quadratic convergence leaves; measured at most
                // 1.0e-15 (Antoine) and 2.1e-15 (IF97), limit 5e-15.
                assert!((back - p).abs() <= 5e-15 * p, "{curve:?}: {p} -> {back}");
                most = most.max(n.get());
            }
            // Regression limit: measured 4-5 evaluations of the curve (the first guess's
            // and 3-4 Newton steps) at every pressure for both curves; limit 6.
            assert!(most <= 6, "{curve:?}: up to {most} evaluations of the curve");
        }
    }
}
