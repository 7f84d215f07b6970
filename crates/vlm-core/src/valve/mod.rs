//! Solenoid microvalve (paper Section II-C): electromagnetic (25)-(29), fluidic (30)-(32)
//! and mechanical (33) subsystems, state-space form (34)-(35).
//!
//! # The stiff modes and how the model treats them
//! With Table III's values the valve has two modes of microsecond time scale:
//! - the fluid mode of (30), time constant `rho h^2 / (12 mu)`: 1.7 us at a 4.5 um opening
//!   and zero at the seat, so no step size is small enough near closure;
//! - the plunger's inertial mode of (33), `M / c = 8e-4 / 500 = 1.6 us`.
//!
//! Everything else the valve does happens on the scale of `L/R_c` (0.3 ms) and `c/k`
//! (37 ms). The simulator therefore uses the *reduced* model [`Valve::rates`]: both fast
//! modes are replaced by their quasi-steady (slow-manifold) values, the first-order
//! singular-perturbation approximation (Kokotovic, Khalil & O'Reilly, *Singular
//! Perturbation Methods in Control*, 1986):
//! - `u = dp_pp h^2 / (12 mu L_p)`: (30) with `u' = 0`, the plane Poiseuille mean velocity;
//! - `x' = F / c`: (33) with `M x'' = 0`, where `F` is the sum of the magnetic, fluid,
//!   spring and outlet-pressure forces.
//!
//! The full fourth-order model (34) is kept in [`full`] and integrated with the L-stable
//! Rosenbrock method in the verification tests, which show that the reduction changes the
//! delivered mass flow by less than 0.1 % (`docs/model.md`).
//!
//! # Quantities the paper leaves open (*our choices*, `docs/model.md`)
//! - The seat: the plunger closes a seat orifice of diameter `d_seat` (0.5 mm); the
//!   pressure difference acts on the seat area `A_seat`. With the paper's 1 mm inlet area in
//!   (32)-(33), 5 bar exerts 0.39 N, more than the 0.275 N that 12 V produces, so no preload
//!   could both hold the valve shut at 0 V against 5 bar into an empty chamber and let it
//!   open at 12 V against a full one.
//! - The spring preload `k (0 - x0) = 0.15 N` (1.5 times the opening force of 5 bar on the
//!   seat; 0.55 times the magnetic force at 12 V).
//! - The outlet area of the parallel-plate section, `A_out(x) = pi d_seat x`: the annular gap
//!   between plunger and seat, of height `h = x`.
//! - The pressure drop across the parallel plates is the whole drop across the valve,
//!   `dp_pp = p_in - p_out` (other losses neglected); the flow is unidirectional (paper:
//!   "incompressible, isothermal, and unidirectional"), so `m1 >= 0`.
//! - The seat (`x >= 0`) and the stroke stop (`x <= x_max`, 30 um) are unilateral
//!   constraints: at a stop, the plunger stays put while the net force presses it there.
//!   The plunger is in one of three [`PlungerMode`]s; the simulator locates the switches
//!   (lift-off, touch-down) as events, so that no step straddles one. Without event
//!   location, [`Valve::rates_constrained`] infers the mode from the state (a projection
//!   that is exact in the limit of small steps).
//! - The transient term of (32), `rho Q' (x + L_0)`, is dropped, as the paper found it
//!   negligible (and `L_0` is not given).

pub mod full;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::validate::{self, ParameterError};

/// Vacuum permeability `mu_0`, H/m (the paper's "air permeability constant").
pub const MU_0_H_M: f64 = 1.256_637_062_12e-6;

/// Valve parameters. Defaults: Table III, Table I reference geometry, or *our choice*.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ValveParams {
    /// Plunger mass `M`, kg. Table I/III: 8e-4 (Table III's cell is garbled).
    pub plunger_mass_kg: f64,
    /// Spring constant `k`, N/m. Table III: 1.35e4.
    pub spring_stiffness_n_m: f64,
    /// Viscous damping `c`, N s/m. Table III: 500.
    pub damping_n_s_m: f64,
    /// Coil resistance `R_c`, Ohm. Table III: 31 (Table I's row is swapped with N).
    pub coil_resistance_ohm: f64,
    /// Number of turns `N`. Table III: 1000.
    pub turns: f64,
    /// Inlet diameter `d_in`, m. Table III: 1e-3.
    pub inlet_diameter_m: f64,
    /// Length `L_p` of the parallel-plate section, m. Table I: 1e-3.
    pub plate_length_m: f64,
    /// Solenoid diameter `d_s`, m. Table I: 5e-3.
    pub solenoid_diameter_m: f64,
    /// Bottom iron strip length `a`, m. Table I: 4e-3.
    pub iron_strip_length_m: f64,
    /// Initial air gap `d_g0` between plunger and core, m. Table I: 2.5e-3.
    pub initial_air_gap_m: f64,
    /// Side air gap `g`, m. Table I: 3e-4.
    pub side_air_gap_m: f64,
    /// Dynamic viscosity of the liquid `mu`, Pa s. Table III: 1e-3.
    pub viscosity_pa_s: f64,
    /// Liquid density `rho_l`, kg/m^3. Table III: 1000.
    pub liquid_density_kg_m3: f64,
    /// Seat orifice diameter `d_seat`, m. *Our choice*: 0.5e-3.
    pub seat_diameter_m: f64,
    /// Spring preload force `-k x0` at the seat, N. *Our choice*: 0.15.
    pub preload_force_n: f64,
    /// Stroke limit `x_max`, m. *Our choice*: 30e-6.
    pub stroke_m: f64,
    /// Coil supply voltage `V` (PWM amplitude), V. Table III: 12.
    pub supply_voltage_v: f64,
    /// PWM frequency `f_PWM`, Hz. Table III: 200.
    pub pwm_frequency_hz: f64,
}

impl Default for ValveParams {
    fn default() -> Self {
        Self {
            plunger_mass_kg: 8e-4,
            spring_stiffness_n_m: 1.35e4,
            damping_n_s_m: 500.0,
            coil_resistance_ohm: 31.0,
            turns: 1000.0,
            inlet_diameter_m: 1e-3,
            plate_length_m: 1e-3,
            solenoid_diameter_m: 5e-3,
            iron_strip_length_m: 4e-3,
            initial_air_gap_m: 2.5e-3,
            side_air_gap_m: 3e-4,
            viscosity_pa_s: 1e-3,
            liquid_density_kg_m3: 1000.0,
            seat_diameter_m: 0.5e-3,
            preload_force_n: 0.15,
            stroke_m: 30e-6,
            supply_voltage_v: 12.0,
            pwm_frequency_hz: 200.0,
        }
    }
}

impl ValveParams {
    /// Checks every value.
    ///
    /// # Errors
    ///
    /// The first value out of its range, with its field path.
    pub fn validate(&self, prefix: &str) -> Result<(), ParameterError> {
        for (name, v) in [
            ("plunger_mass_kg", self.plunger_mass_kg),
            ("spring_stiffness_n_m", self.spring_stiffness_n_m),
            ("damping_n_s_m", self.damping_n_s_m),
            ("coil_resistance_ohm", self.coil_resistance_ohm),
            ("turns", self.turns),
            ("inlet_diameter_m", self.inlet_diameter_m),
            ("plate_length_m", self.plate_length_m),
            ("solenoid_diameter_m", self.solenoid_diameter_m),
            ("iron_strip_length_m", self.iron_strip_length_m),
            ("initial_air_gap_m", self.initial_air_gap_m),
            ("side_air_gap_m", self.side_air_gap_m),
            ("viscosity_pa_s", self.viscosity_pa_s),
            ("liquid_density_kg_m3", self.liquid_density_kg_m3),
            ("seat_diameter_m", self.seat_diameter_m),
            ("stroke_m", self.stroke_m),
            ("pwm_frequency_hz", self.pwm_frequency_hz),
        ] {
            validate::positive(prefix, name, v)?;
        }
        validate::non_negative(prefix, "preload_force_n", self.preload_force_n)?;
        validate::non_negative(prefix, "supply_voltage_v", self.supply_voltage_v)?;
        // The magnetic gap must stay open over the whole stroke.
        validate::in_range(prefix, "stroke_m", self.stroke_m, 0.0, 0.9 * self.initial_air_gap_m)?;
        validate::in_range(prefix, "pwm_frequency_hz", self.pwm_frequency_hz, 1e-3, 1e6)
    }
}

/// Contact state of the plunger: a hybrid mode of the reduced model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum PlungerMode {
    /// On the seat (`x = 0`, `x' = 0`) while the net force presses it there.
    #[default]
    Seated,
    /// Between the stops: `x' = F / c`.
    Free,
    /// Against the stroke stop (`x = x_max`, `x' = 0`) while the net force presses it there.
    AtStop,
}

/// Reduced valve state (the two slow states of (34)).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
pub struct ValveState {
    /// Plunger position `x = x1`, m (0 at the seat, opening positive).
    pub position_m: f64,
    /// Coil current `i = x3`, A.
    pub current_a: f64,
}

/// What drives the valve over an interval.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValveInputs {
    /// Coil voltage `v`, V (the PWM level: 0 or the supply voltage).
    pub voltage_v: f64,
    /// Upstream (tank) pressure `p_in`, Pa.
    pub inlet_pressure_pa: f64,
    /// Downstream (chamber) pressure `p_out`, Pa.
    pub outlet_pressure_pa: f64,
}

/// Rates and outputs of the reduced valve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ValveRates {
    /// `x' = x2`, m/s (quasi-steady, `F / c`, zero at a stop).
    pub velocity_m_s: f64,
    /// `i'`, A/s (eq. (28)).
    pub d_current_a_s: f64,
    /// Liquid mass flow `m1 = y`, kg/s (eq. (35)).
    pub mass_flow_kg_s: f64,
    /// Outlet bulk velocity `u = x4`, m/s (quasi-steady (30)).
    pub outlet_velocity_m_s: f64,
    /// Magnetic force, N (eq. (29)).
    pub magnetic_force_n: f64,
    /// Net fluid force on the plunger `F_f,pl - p_out A`, N (eq. (32), (33)).
    pub fluid_force_n: f64,
    /// Inductance `L(x)`, H (eq. (27)).
    pub inductance_h: f64,
}

/// The valve with its derived constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Valve {
    params: ValveParams,
    /// `N^2 mu_0 A_sol a`, H m.
    inductance_numerator: f64,
    /// `d_sol g / 4`, m^2.
    side_gap_term_m2: f64,
    inlet_area_m2: f64,
    seat_area_m2: f64,
    /// Perimeter of the parallel-plate gap `pi d_seat`, m.
    gap_width_m: f64,
    /// `x0`, m (negative: the spring is compressed at the seat).
    spring_rest_m: f64,
    /// `1 / (N^2 mu_0 A_sol a)`, 1/(H m).
    inverse_inductance_numerator: f64,
    /// `1 / (12 mu L_p)`, 1/(Pa s m) (eq. (30) in steady state).
    plate_conductance: f64,
    /// `rho / A_in`, kg/m^5 (the inlet momentum term of (32): `rho Q^2 / A_in`).
    inlet_momentum_kg_m5: f64,
}

impl Valve {
    /// Validates and builds.
    ///
    /// # Errors
    ///
    /// A [`ParameterError`] naming the first invalid parameter.
    pub fn new(params: ValveParams) -> Result<Self, ParameterError> {
        params.validate("valve")?;
        Ok(Self::new_unchecked(params))
    }

    /// Builds without validation.
    pub fn new_unchecked(p: ValveParams) -> Self {
        let a_sol = std::f64::consts::PI * p.solenoid_diameter_m.powi(2) / 4.0;
        let inductance_numerator = p.turns * p.turns * MU_0_H_M * a_sol * p.iron_strip_length_m;
        let inlet_area_m2 = std::f64::consts::PI * p.inlet_diameter_m.powi(2) / 4.0;
        Self {
            params: p,
            inductance_numerator,
            inverse_inductance_numerator: 1.0 / inductance_numerator,
            side_gap_term_m2: p.solenoid_diameter_m * p.side_air_gap_m / 4.0,
            inlet_area_m2,
            seat_area_m2: std::f64::consts::PI * p.seat_diameter_m.powi(2) / 4.0,
            gap_width_m: std::f64::consts::PI * p.seat_diameter_m,
            spring_rest_m: -p.preload_force_n / p.spring_stiffness_n_m,
            plate_conductance: 1.0 / (12.0 * p.viscosity_pa_s * p.plate_length_m),
            inlet_momentum_kg_m5: p.liquid_density_kg_m3 / inlet_area_m2,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &ValveParams {
        &self.params
    }

    /// Seat area `A_seat`, m^2.
    pub fn seat_area_m2(&self) -> f64 {
        self.seat_area_m2
    }

    /// Inlet area `A_in`, m^2.
    pub fn inlet_area_m2(&self) -> f64 {
        self.inlet_area_m2
    }

    /// Spring rest position `x0`, m.
    pub fn spring_rest_m(&self) -> f64 {
        self.spring_rest_m
    }

    /// Eq. (27): inductance `L(x) = N^2 mu_0 A_sol a / (a (d_g0 - x) + d_sol g / 4)`, H, and
    /// its derivative `dL/dx`, H/m.
    #[inline]
    pub fn inductance_h(&self, x_m: f64) -> (f64, f64) {
        let (l, dl, _) = self.inductance_terms(x_m);
        (l, dl)
    }

    /// Eq. (27) as [`Self::inductance_h`], with `1 / L(x)`, 1/H: `(L, dL/dx, 1/L)`, from one
    /// division (the right-hand side needs all three).
    #[inline]
    pub fn inductance_terms(&self, x_m: f64) -> (f64, f64, f64) {
        let a = self.params.iron_strip_length_m;
        let den = a * (self.params.initial_air_gap_m - x_m) + self.side_gap_term_m2;
        let inv_den = 1.0 / den;
        let l = self.inductance_numerator * inv_den;
        (l, l * a * inv_den, den * self.inverse_inductance_numerator)
    }

    /// Eq. (29): magnetic force `dL/dx i^2 / 2`, N.
    #[inline]
    pub fn magnetic_force_n(&self, x_m: f64, current_a: f64) -> f64 {
        0.5 * self.inductance_h(x_m).1 * current_a * current_a
    }

    /// Outlet area of the parallel-plate section `A_out(x) = pi d_seat h`, m^2 (eq. (31)).
    #[inline]
    pub fn outlet_area_m2(&self, x_m: f64) -> f64 {
        self.gap_width_m * self.gap_height_m(x_m)
    }

    /// Gap height `h`: the position limited to the stroke, m.
    #[inline]
    pub fn gap_height_m(&self, x_m: f64) -> f64 {
        x_m.clamp(0.0, self.params.stroke_m)
    }

    /// Pressure drop across the parallel plates, Pa (the whole valve drop; `>= 0`).
    #[inline]
    pub fn plate_pressure_drop_pa(&self, inputs: &ValveInputs) -> f64 {
        (inputs.inlet_pressure_pa - inputs.outlet_pressure_pa).max(0.0)
    }

    /// The largest liquid flow the valve can pass at inlet pressure `inlet_pressure_pa`,
    /// kg/s: fully open (at the stop) into a chamber at zero pressure, eqs. (30), (31), (35).
    pub fn max_mass_flow_kg_s(&self, inlet_pressure_pa: f64) -> f64 {
        let x = self.params.stroke_m;
        let dp = inlet_pressure_pa.max(0.0);
        self.params.liquid_density_kg_m3 * self.quasi_steady_velocity_m_s(x, dp) * self.outlet_area_m2(x)
    }

    /// Eq. (30) in steady state: `u = dp h^2 / (12 mu L_p)`, m/s.
    #[inline]
    pub fn quasi_steady_velocity_m_s(&self, x_m: f64, dp_pa: f64) -> f64 {
        let h = self.gap_height_m(x_m);
        dp_pa * h * h * self.plate_conductance
    }

    /// Eqs. (32)-(33): the fluid force on the plunger less the outlet pressure force, N:
    /// `(p_in - p_out) A_seat + rho u_in^2 A_in`, with the inlet velocity
    /// `u_in = Q / A_in`.
    #[inline]
    pub fn fluid_force_n(&self, inputs: &ValveInputs, volume_flow_m3_s: f64) -> f64 {
        // rho u_in^2 A_in = rho Q^2 / A_in.
        (inputs.inlet_pressure_pa - inputs.outlet_pressure_pa) * self.seat_area_m2
            + self.inlet_momentum_kg_m5 * volume_flow_m3_s * volume_flow_m3_s
    }

    /// Spring force `-k (x - x0)`, N.
    #[inline]
    pub fn spring_force_n(&self, x_m: f64) -> f64 {
        -self.params.spring_stiffness_n_m * (x_m - self.spring_rest_m)
    }

    /// Applies the seat and the stroke stop to a velocity: at a stop the plunger does not
    /// move further into it.
    #[inline]
    pub fn constrain_velocity(&self, x_m: f64, velocity_m_s: f64) -> f64 {
        if (x_m <= 0.0 && velocity_m_s < 0.0) || (x_m >= self.params.stroke_m && velocity_m_s > 0.0) {
            0.0
        } else {
            velocity_m_s
        }
    }

    /// The net force on the plunger, N (magnetic + fluid + spring), eq. (33) without the
    /// damping and inertia terms.
    #[inline]
    pub fn net_force_n(&self, s: &ValveState, inputs: &ValveInputs) -> f64 {
        let x = s.position_m;
        let dp = self.plate_pressure_drop_pa(inputs);
        let q = self.quasi_steady_velocity_m_s(x, dp) * self.outlet_area_m2(x);
        self.magnetic_force_n(x, s.current_a) + self.fluid_force_n(inputs, q) + self.spring_force_n(x)
    }

    /// The mode a plunger in state `s` is in: at a stop while the force presses it there,
    /// else free.
    pub fn classify(&self, s: &ValveState, inputs: &ValveInputs) -> PlungerMode {
        let f = self.net_force_n(s, inputs);
        if s.position_m <= 0.0 && f <= 0.0 {
            PlungerMode::Seated
        } else if s.position_m >= self.params.stroke_m && f >= 0.0 {
            PlungerMode::AtStop
        } else {
            PlungerMode::Free
        }
    }

    /// The event function of `mode`: positive while the mode holds, and crossing zero
    /// where it ends (lift-off from the seat, leaving the stop, or reaching either).
    #[inline]
    pub fn mode_event(&self, s: &ValveState, inputs: &ValveInputs, mode: PlungerMode) -> f64 {
        match mode {
            PlungerMode::Seated => -self.net_force_n(s, inputs),
            PlungerMode::AtStop => self.net_force_n(s, inputs),
            PlungerMode::Free => s.position_m.min(self.params.stroke_m - s.position_m),
        }
    }

    /// The reduced model with the mode inferred from the state at every evaluation
    /// ([`Self::classify`]): for fixed-step integration without event location.
    #[inline]
    pub fn rates_constrained(&self, s: &ValveState, inputs: &ValveInputs) -> ValveRates {
        let f = self.net_force_n(s, inputs);
        let v = self.constrain_velocity(s.position_m, f / self.params.damping_n_s_m);
        self.rates_with_velocity(s, inputs, v)
    }

    /// The reduced model in mode `mode`: rates of `[x, i]` and the outputs. (Always inlined:
    /// it is the hot path of every channel right-hand side, and the compiler's own choice
    /// changed with unrelated code around the call; performance.md.)
    // Measured: the compiler's own choice changed with the code around the calls.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    pub fn rates(&self, s: &ValveState, inputs: &ValveInputs, mode: PlungerMode) -> ValveRates {
        let v = match mode {
            PlungerMode::Free => self.net_force_n(s, inputs) / self.params.damping_n_s_m,
            PlungerMode::Seated | PlungerMode::AtStop => 0.0,
        };
        self.rates_with_velocity(s, inputs, v)
    }

    /// The rates with the plunger held where it is (a stuck valve): `x' = 0`, the current
    /// by eq. (28) and the flow by (30)-(31), (35) at the present opening.
    #[inline]
    pub fn rates_held(&self, s: &ValveState, inputs: &ValveInputs) -> ValveRates {
        self.rates_with_velocity(s, inputs, 0.0)
    }

    /// The liquid flow (35) through an opening of `x_m`, kg/s, for the pressures `inputs`.
    #[inline]
    pub fn mass_flow_at_kg_s(&self, x_m: f64, inputs: &ValveInputs) -> f64 {
        // The same operations, in the same order, as `rates`: the same bits.
        let dp = self.plate_pressure_drop_pa(inputs);
        let q = self.quasi_steady_velocity_m_s(x_m, dp) * self.outlet_area_m2(x_m);
        self.params.liquid_density_kg_m3 * q
    }

    // Measured: the compiler's own choice changed with the code around the calls.
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn rates_with_velocity(&self, s: &ValveState, inputs: &ValveInputs, v: f64) -> ValveRates {
        let p = &self.params;
        let x = s.position_m;
        let i = s.current_a;
        let dp = self.plate_pressure_drop_pa(inputs);
        // Eq. (30) quasi-steady, eq. (31).
        let u = self.quasi_steady_velocity_m_s(x, dp);
        let q = u * self.outlet_area_m2(x);
        let (l, dl, inv_l) = self.inductance_terms(x);
        let f_mag = 0.5 * dl * i * i;
        let f_fluid = self.fluid_force_n(inputs, q);
        // Eq. (33) with M x'' neglected: v = F / c (given by the caller, per mode).
        // Eq. (28).
        let di = (inputs.voltage_v - i * (p.coil_resistance_ohm + v * dl)) * inv_l;
        ValveRates {
            velocity_m_s: v,
            d_current_a_s: di,
            // Eq. (35).
            mass_flow_kg_s: p.liquid_density_kg_m3 * q,
            outlet_velocity_m_s: u,
            magnetic_force_n: f_mag,
            fluid_force_n: f_fluid,
            inductance_h: l,
        }
    }

    /// The static opening under a constant current, m: the root of the force balance
    /// `F_mag(x, i) + F_fluid(x) - k (x - x0) = 0` on `[0, x_max]` (0 if the valve stays
    /// shut, `x_max` if it is pressed against the stop). Found by bisection.
    pub fn static_opening_m(&self, current_a: f64, inputs: &ValveInputs) -> f64 {
        let net = |x: f64| {
            let dp = self.plate_pressure_drop_pa(inputs);
            let q = self.quasi_steady_velocity_m_s(x, dp) * self.outlet_area_m2(x);
            self.magnetic_force_n(x, current_a) + self.fluid_force_n(inputs, q) + self.spring_force_n(x)
        };
        let (mut lo, mut hi) = (0.0, self.params.stroke_m);
        if net(lo) <= 0.0 {
            return 0.0;
        }
        if net(hi) >= 0.0 {
            return hi;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if net(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}
