//! The MEMS resistojet (paper Section II-B): nozzle, vaporisation, chamber pressure, chip
//! temperature and heater resistance.
//!
//! The chamber holds liquid and vapour. Its state is [`ChamberState`]: the liquid mass
//! `m_l`, the vapour mass `m_v` (whose balance is `m2 - m3`, needed by eq. (20)) and the chip
//! temperature `T_n` (eq. (23)). The liquid fills `m_l / rho_l` of the chamber and the vapour
//! the rest, `V = V_tot - m_l / rho_l`, the vapour volume of eqs. (16)-(20). With
//! `m_l' = m1 - m2` and `m_v' = m2 - m3` the chamber conserves mass by construction, and
//! carrying the liquid *mass* (rather than `V`) keeps the inventory exact to round-off of
//! the small liquid mass itself when the chamber is nearly dry.

pub mod nozzle;
pub mod pressure;
pub mod temperature;
pub mod thermal;
pub mod vaporization;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::saturation::{
    Antoine, Linearization, LinearizationSource, SaturatedVapour, SaturationCurve, VapourModel,
};
use crate::validate::{self, ParameterError};
pub use nozzle::{ExhaustTemperature, Nozzle, NozzleOutput};
pub use temperature::HeaterParams;
pub use thermal::{ChipEnergy, ChipThermalModel, ChipThermalParams};
pub use vaporization::VaporizationParams;

/// Parameters of one thruster. Defaults are the paper's (Table III, Section II-B) except
/// where marked *our choice* (see `docs/model.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ThrusterParams {
    /// Throat area `A_t`, m^2. Table III: 2e-9 m^2.
    pub throat_area_m2: f64,
    /// Exit-to-throat area ratio `A_e / A_t`, eq. (4). Not in the paper; *our choice* 4.0,
    /// which gives the paper's maximum thrust 1.25 mN at a chamber pressure of 3.97 bar,
    /// one bar below the 5 bar tank (the valve's pressure drop).
    pub area_ratio: f64,
    /// Discharge coefficient multiplying the ideal mass flow (paper, Section II-B1). 1.0.
    pub discharge_coefficient: f64,
    /// Ambient pressure `p_a` of eq. (1), Pa. 0 (vacuum).
    pub ambient_pressure_pa: f64,
    /// Ratio of specific heats `gamma` of the vapour. Table III: 1.33.
    pub gamma: f64,
    /// Specific gas constant `R_s` of water vapour, J/(kg K). Table III: 461.5.
    pub gas_constant_j_kg_k: f64,
    /// Chamber volume `V_tot`, m^3. Table III: 4e-9 m^3.
    pub chamber_volume_m3: f64,
    /// Liquid density `rho_l`, kg/m^3. Table III: 1000.
    pub liquid_density_kg_m3: f64,
    /// Antoine equation (11) of the saturated vapour.
    pub antoine: Antoine,
    /// Saturation line `T_sat(p)` of the chamber gas: `antoine` (eq. (11) with the
    /// coefficients above; default, the paper's) or `if97` (IAPWS-IF97 region 4, eq. (31)).
    /// It enters the exact terms, the Taylor coefficients (when `linearization` is a Taylor
    /// one) and `exhaust_temperature = saturation`. docs/model.md §1b.
    pub saturation: SaturationCurve,
    /// Source of `alpha1, beta1, alpha2, beta2`: Taylor coefficients at 3 bar by default
    /// (of the curve `saturation` selects).
    pub linearization: LinearizationSource,
    /// Form of the nozzle flow term: the paper's linearised (15) or the exact (3) (`antoine`,
    /// on the curve `saturation` selects).
    pub nozzle_flow_model: VapourModel,
    /// Form of the pressure relation: the paper's linearised (20) or the exact (19)
    /// (`antoine`, on the curve `saturation` selects).
    pub pressure_model: VapourModel,
    /// Chamber temperature `T_1` of the exhaust velocity (2) and exit temperature (5): the
    /// one implied by the flow term (*our choice*, default) or `T_sat(p1)` of (11) (or of
    /// IF97 with `saturation = "if97"`). The
    /// paper does not say; docs/model.md §2.
    pub exhaust_temperature: ExhaustTemperature,
    /// Pressure below which both terms continue as an ideal gas at constant temperature,
    /// Pa. `None`: the lower end of the Antoine range (0.995 bar), with either saturation
    /// curve. *Our choice*.
    pub knee_pressure_pa: Option<f64>,
    /// Vapour-volume model (16)-(17).
    pub vaporization: VaporizationParams,
    /// Chip temperature model (23) and heater (24).
    pub heater: HeaterParams,
    /// The chip's thermal model: eq. (23) (`paper`, default) or its energy balance with the
    /// propellant's heat (docs/model.md §4c).
    pub thermal: ChipThermalParams,
}

impl Default for ThrusterParams {
    fn default() -> Self {
        Self {
            throat_area_m2: 2e-9,
            area_ratio: 4.0,
            discharge_coefficient: 1.0,
            ambient_pressure_pa: 0.0,
            gamma: 1.33,
            gas_constant_j_kg_k: 461.5,
            chamber_volume_m3: 4e-9,
            liquid_density_kg_m3: 1000.0,
            antoine: Antoine::WATER,
            saturation: SaturationCurve::Antoine,
            linearization: LinearizationSource::default(),
            nozzle_flow_model: VapourModel::Linearized,
            pressure_model: VapourModel::Linearized,
            exhaust_temperature: ExhaustTemperature::FlowConsistent,
            knee_pressure_pa: None,
            vaporization: VaporizationParams::default(),
            heater: HeaterParams::default(),
            thermal: ChipThermalParams::default(),
        }
    }
}

impl ThrusterParams {
    /// Checks every value; `prefix` is the dotted path of these parameters in a scenario.
    ///
    /// # Errors
    ///
    /// The first value out of its range, with its field path.
    pub fn validate(&self, prefix: &str) -> Result<(), ParameterError> {
        validate::positive(prefix, "throat_area_m2", self.throat_area_m2)?;
        validate::in_range(prefix, "area_ratio", self.area_ratio, 1.0, 1.0e4)?;
        validate::in_range(prefix, "discharge_coefficient", self.discharge_coefficient, 1e-3, 1.0)?;
        validate::non_negative(prefix, "ambient_pressure_pa", self.ambient_pressure_pa)?;
        validate::in_range(prefix, "gamma", self.gamma, 1.0001, 1.67)?;
        validate::positive(prefix, "gas_constant_j_kg_k", self.gas_constant_j_kg_k)?;
        validate::positive(prefix, "chamber_volume_m3", self.chamber_volume_m3)?;
        validate::positive(prefix, "liquid_density_kg_m3", self.liquid_density_kg_m3)?;
        let an = &self.antoine;
        let ap = validate::path(prefix, "antoine");
        validate::finite(&ap, "a", an.a)?;
        validate::positive(&ap, "b_k", an.b_k)?;
        validate::finite(&ap, "c_k", an.c_k)?;
        validate::in_range(&ap, "min_temperature_k", an.min_temperature_k, an.c_k + 1.0, 1e4)?;
        validate::in_range(&ap, "max_temperature_k", an.max_temperature_k, an.min_temperature_k, 1e4)?;
        let (p_lo, p_hi) = self.saturation.pressure_range_pa(an);
        if let LinearizationSource::Taylor { p_s_pa } = self.linearization {
            validate::in_range(
                &validate::path(prefix, "linearization.taylor"),
                "p_s_pa",
                p_s_pa,
                p_lo,
                p_hi,
            )?;
        }
        let knee = self.knee_pa();
        let knee_lo = match self.saturation {
            SaturationCurve::Antoine => 1.0,
            SaturationCurve::If97 => p_lo,
        };
        validate::in_range(prefix, "knee_pressure_pa", knee, knee_lo, p_hi)?;
        let lin = self.linearization_coefficients();
        let lp = validate::path(prefix, "linearization");
        for (name, v) in
            [("alpha1", lin.alpha1), ("beta1", lin.beta1), ("alpha2", lin.alpha2), ("beta2", lin.beta2)]
        {
            validate::finite(&lp, name, v)?;
        }
        validate::positive(&lp, "alpha1", lin.alpha1)?;
        validate::positive(&lp, "alpha2", lin.alpha2)?;
        // The linearised terms must be positive at the knee (they are increasing above it).
        if lin.flow_term(knee) <= 0.0 {
            return Err(ParameterError::new(
                validate::path(&lp, "beta1"),
                lin.beta1,
                format!("> {} (alpha1 p + beta1 > 0 at the knee pressure)", -lin.alpha1 * knee),
            ));
        }
        if lin.density_term(knee) <= 0.0 {
            return Err(ParameterError::new(
                validate::path(&lp, "beta2"),
                lin.beta2,
                format!("> {} (alpha2 p + beta2 > 0 at the knee pressure)", -lin.alpha2 * knee),
            ));
        }
        self.vaporization.validate(&validate::path(prefix, "vaporization"))?;
        self.heater.validate(&validate::path(prefix, "heater"))?;
        self.thermal.validate(&validate::path(prefix, "thermal"))?;
        Ok(())
    }

    /// The knee pressure in use, Pa.
    pub fn knee_pa(&self) -> f64 {
        self.knee_pressure_pa.unwrap_or_else(|| self.antoine.pressure_range_pa().0)
    }

    /// The linearisation coefficients in use: `linearization` resolved on the selected
    /// saturation curve.
    pub fn linearization_coefficients(&self) -> Linearization {
        self.linearization.resolve_for(self.saturation, &self.antoine)
    }

    /// The saturated-vapour relations these parameters select.
    pub fn saturated_vapour(&self) -> SaturatedVapour {
        SaturatedVapour::with_curve(
            self.antoine,
            self.saturation,
            self.linearization_coefficients(),
            self.nozzle_flow_model,
            self.pressure_model,
            self.knee_pa(),
        )
    }
}

/// The state of one chamber.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct ChamberState {
    /// Liquid mass `m_l`, kg; it fills `m_l / rho_l` of the chamber.
    pub liquid_mass_kg: f64,
    /// Vapour mass `m_v`, kg (balance `m2 - m3`, eq. (20)).
    pub vapour_mass_kg: f64,
    /// Chip temperature `T_n`, K (eq. (23)).
    pub chip_temperature_k: f64,
}

/// Time derivatives and algebraic outputs of one chamber.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ChamberRates {
    /// `dm_l/dt = m1 - m2`, kg/s.
    pub d_liquid_mass_kg_s: f64,
    /// `dV/dt = -(dm_l/dt) / rho_l`, m^3/s (eq. (17) where not limited).
    pub d_vapour_volume_m3_s: f64,
    /// Vapour volume `V`, m^3.
    pub vapour_volume_m3: f64,
    /// `dm_v/dt = m2 - m3`, kg/s.
    pub d_vapour_mass_kg_s: f64,
    /// `dT_n/dt`, K/s.
    pub d_chip_temperature_k_s: f64,
    /// Vaporisation rate `m2`, kg/s (eq. (18), corrected sign, limited; see
    /// [`vaporization`]).
    pub vaporization_kg_s: f64,
    /// Chamber pressure `p_1`, Pa (eq. (20) or (19)).
    pub pressure_pa: f64,
    /// Target vapour volume `V_av` of eq. (16) before limiting, m^3.
    pub average_vapour_volume_m3: f64,
    /// Heater power actually applied, W.
    pub heater_power_w: f64,
    /// Nozzle outputs at `p_1`.
    pub nozzle: NozzleOutput,
}

/// One thruster with its derived constants, ready for the step loop.
#[derive(Debug, Clone, PartialEq)]
pub struct Thruster {
    params: ThrusterParams,
    vapour: SaturatedVapour,
    nozzle: Nozzle,
    /// `1 / rho_l`, m^3/kg.
    inverse_liquid_density_m3_kg: f64,
}

impl Thruster {
    /// Validates the parameters and builds the thruster.
    ///
    /// # Errors
    ///
    /// A [`ParameterError`] naming the first invalid parameter.
    pub fn new(params: ThrusterParams) -> Result<Self, ParameterError> {
        params.validate("thruster")?;
        Ok(Self::new_unchecked(params))
    }

    /// Builds without validation (the caller has validated, with its own field path).
    pub fn new_unchecked(params: ThrusterParams) -> Self {
        let vapour = params.saturated_vapour();
        let nozzle = Nozzle::new(&params);
        let inverse_liquid_density_m3_kg = 1.0 / params.liquid_density_kg_m3;
        Self { params, vapour, nozzle, inverse_liquid_density_m3_kg }
    }

    /// The parameters.
    pub fn params(&self) -> &ThrusterParams {
        &self.params
    }

    /// The saturated-vapour relations.
    pub fn vapour(&self) -> &SaturatedVapour {
        &self.vapour
    }

    /// The nozzle.
    pub fn nozzle(&self) -> &Nozzle {
        &self.nozzle
    }

    /// Vapour volume `V = V_tot - m_l / rho_l`, m^3.
    #[inline]
    pub fn vapour_volume_m3(&self, s: &ChamberState) -> f64 {
        self.params.chamber_volume_m3 - s.liquid_mass_kg * self.inverse_liquid_density_m3_kg
    }

    /// Rate, 1/s, of the chamber's fast liquid-vapour mode while the chamber holds liquid, at
    /// chip temperature `chip_temperature_k` and chamber pressure `p1_pa` (docs/model.md
    /// §10): `A (1 + rho_l |a_p| R_s / (V phi2'(p1)))`.
    ///
    /// A change `dm` of the vapour mass moves the pressure (20) by `R_s dm / (V phi2')`,
    /// the target volume (16) by `a_p` times that, and (17)-(18) then vaporise `rho_l A` times
    /// the target's change less: with `a_p < 0` the vapour mass relaxes at this rate (the
    /// `1` is (17)'s own relaxation of `V`). `V` is the target volume of (16) there. Where
    /// the target is limited to `f_min V_tot` or `V_tot` it does not depend on the pressure
    /// and the rate is `A`. The nozzle's and the pressure's dependence on `V` are left out:
    /// they change the rate by well under 1 % at the paper's values (test
    /// `liquid_vapour_rate_is_the_chamber_jacobians_fast_eigenvalue`).
    pub fn liquid_vapour_rate_1_s(&self, chip_temperature_k: f64, p1_pa: f64) -> f64 {
        let p = &self.params;
        let vp = &p.vaporization;
        let v_tot = p.chamber_volume_m3;
        let v = vaporization::average_vapour_volume_m3(vp, chip_temperature_k, p1_pa);
        if v >= v_tot || v <= vp.min_vapour_fraction * v_tot {
            return vp.rate_1_s;
        }
        let slope = self.vapour.density_term_slope_1_k(p1_pa);
        vp.rate_1_s
            * (1.0 + p.liquid_density_kg_m3 * vp.a_p_m3_pa.abs() * p.gas_constant_j_kg_k / (v * slope))
    }

    /// Total propellant in the chamber, kg (liquid + vapour).
    #[inline]
    pub fn propellant_mass_kg(&self, s: &ChamberState) -> f64 {
        s.liquid_mass_kg + s.vapour_mass_kg
    }

    /// The state with liquid mass `liquid_kg`, chamber pressure `p1_pa` and chip
    /// temperature `chip_temperature_k` (the vapour mass follows from (19)/(20)).
    pub fn state_at(&self, liquid_kg: f64, p1_pa: f64, chip_temperature_k: f64) -> ChamberState {
        let v = self.params.chamber_volume_m3 - liquid_kg / self.params.liquid_density_kg_m3;
        ChamberState {
            liquid_mass_kg: liquid_kg,
            vapour_mass_kg: pressure::vapour_mass_kg(&self.vapour, &self.params, p1_pa, v),
            chip_temperature_k,
        }
    }

    /// Chamber pressure, Pa, from eq. (20) or (19).
    #[inline]
    pub fn pressure_pa(&self, s: &ChamberState) -> f64 {
        pressure::chamber_pressure_pa(&self.vapour, &self.params, s.vapour_mass_kg, self.vapour_volume_m3(s))
    }

    /// A dry, evacuated chamber at chip temperature `chip_temperature_k` (start-up).
    pub fn dry_state(&self, chip_temperature_k: f64) -> ChamberState {
        ChamberState { liquid_mass_kg: 0.0, vapour_mass_kg: 0.0, chip_temperature_k }
    }

    /// The chamber's rates for liquid inflow `m1_kg_s` (from the valve) and heater power
    /// `heater_power_w`.
    #[inline]
    pub fn rates(&self, s: &ChamberState, m1_kg_s: f64, heater_power_w: f64) -> ChamberRates {
        self.rates_at_pressure(s, self.pressure_pa(s), m1_kg_s, heater_power_w)
    }

    /// [`Self::rates`] with the chamber pressure `p1_pa` already computed from `s` (by
    /// [`Self::pressure_pa`]), so that a caller that needed it first does not solve (20)
    /// twice.
    #[inline]
    pub fn rates_at_pressure(
        &self,
        s: &ChamberState,
        p1: f64,
        m1_kg_s: f64,
        heater_power_w: f64,
    ) -> ChamberRates {
        let p = &self.params;
        let v = self.vapour_volume_m3(s);
        let nozzle = self.nozzle.evaluate(&self.vapour, p1);
        let v_av = vaporization::average_vapour_volume_m3(&p.vaporization, s.chip_temperature_k, p1);
        let vap = vaporization::rates(p, v_av, v, m1_kg_s);
        ChamberRates {
            d_liquid_mass_kg_s: m1_kg_s - vap.vaporization_kg_s,
            d_vapour_volume_m3_s: vap.d_vapour_volume_m3_s,
            vapour_volume_m3: v,
            d_vapour_mass_kg_s: vap.vaporization_kg_s - nozzle.mass_flow_kg_s,
            d_chip_temperature_k_s: temperature::d_chip_temperature_k_s(
                &p.heater,
                s.chip_temperature_k,
                heater_power_w,
            ),
            vaporization_kg_s: vap.vaporization_kg_s,
            pressure_pa: p1,
            average_vapour_volume_m3: v_av,
            heater_power_w,
            nozzle,
        }
    }
}
