//! The system's flat state, its typed views, and the right-hand side.
//!
//! # State layout ([`Layout`]: `8 + 7 n` components for `n` thrusters, SI units)
//! | index | component |
//! |---|---|
//! | 0 | tank liquid mass `m_l`, kg (the tank pressure is its closed form, eq. (36)) |
//! | 1 + 5c + 0 | channel c: plunger position `x`, m |
//! | 1 + 5c + 1 | channel c: coil current `i`, A |
//! | 1 + 5c + 2 | channel c: chamber liquid mass, kg |
//! | 1 + 5c + 3 | channel c: chamber vapour mass `m_v`, kg |
//! | 1 + 5c + 4 | channel c: chip temperature `T_n`, K |
//! | 1 + 5n .. 5 + 5n | attitude quaternion `[w, x, y, z]`, body to inertial |
//! | 5 + 5n .. 8 + 5n | body rate `omega`, rad/s |
//! | 8 + 5n + c | channel c: propellant expelled through the nozzle, kg (integral of `m3`) |
//! | 8 + 6n + c | channel c: impulse, N s (integral of `F`) |
//!
//! For the paper's four thrusters that is 36 components (the attitude at 21, the rate at
//! 25, the expelled masses at 28 and the impulses at 32). The last `2 n` are quadratures:
//! they are integrated with the same method and error control as the dynamics, so the mass
//! balance and eq. (7) need no after-the-fact numerical quadrature.
//!
//! The state is stored in a vector of fixed capacity ([`State`], [`MAX_STATES`]
//! components, [`MAX_THRUSTERS`] thrusters) of which the first [`Layout::len`] are used:
//! no allocation, whatever the layout.

use super::channel::Channel;
use super::sample::{ChannelSample, Sample};
use crate::attitude::{RigidBody, quaternion};
use crate::faults::PlungerHold;
use crate::integrators::{OdeSystem, roots};
use crate::tank::Tank;
use crate::thruster::ChamberState;
use crate::thruster::vaporization;
use crate::valve::{PlungerMode, Valve, ValveInputs, ValveRates, ValveState};
use nalgebra::{SVector, Vector3, Vector4};

/// Most valve + thruster channels of one system: the one capacity constant, the
/// allocation's (a layer below), which the fixed-size per-channel storage shares.
pub use crate::attitude::MAX_THRUSTERS;
/// Number of state components for `n` channels.
pub const fn state_len(n: usize) -> usize {
    8 + 7 * n
}
/// Capacity of the flat state ([`MAX_THRUSTERS`] channels).
pub const MAX_STATES: usize = state_len(MAX_THRUSTERS);
/// The flat state: the first [`Layout::len`] components are used, the rest stay zero.
pub type State = SVector<f64, MAX_STATES>;

/// Index of the tank liquid mass.
pub const TANK_LIQUID: usize = 0;
/// Index of the first channel component.
pub const CHANNEL_BASE: usize = 1;
/// Components per channel.
pub const CHANNEL_STRIDE: usize = 5;
/// Offsets inside a channel.
pub mod channel {
    /// Plunger position, m.
    pub const POSITION: usize = 0;
    /// Coil current, A.
    pub const CURRENT: usize = 1;
    /// Chamber liquid mass, kg.
    pub const LIQUID: usize = 2;
    /// Chamber vapour mass, kg.
    pub const VAPOUR: usize = 3;
    /// Chip temperature, K.
    pub const CHIP_TEMPERATURE: usize = 4;
}

/// Components of one channel's own integration state (partitioned stepping, see
/// [`super::simulation`]): `[x, i, m_l, m_v, T_n, expelled, impulse, drawn]`, the last the
/// propellant drawn from the tank over the current PWM period, kg.
pub const CH_STATES: usize = 8;
/// One channel's integration state.
pub type ChannelVector = SVector<f64, CH_STATES>;
/// Components of a channel's integration state with energy accounting: the eight of
/// [`CH_STATES`] and the energies of [`ch::HEATER_ENERGY`] to [`ch::PROPELLANT_ENERGY`].
pub const CH_STATES_ENERGY: usize = 12;
/// Offsets inside a [`ChannelVector`] beyond the five of [`channel`].
pub mod ch {
    /// Propellant expelled through the nozzle, kg.
    pub const EXPELLED: usize = 5;
    /// Impulse, N s.
    pub const IMPULSE: usize = 6;
    /// Propellant drawn from the tank, kg.
    pub const DRAWN: usize = 7;
    /// With energy accounting ([`super::CH_STATES_ENERGY`] components): the heater's
    /// electrical energy, J.
    pub const HEATER_ENERGY: usize = 8;
    /// The valve coil's electrical energy `integral V i dt`, J.
    pub const COIL_ENERGY: usize = 9;
    /// The chip's heat lost to its surroundings, J.
    pub const LOSS_ENERGY: usize = 10;
    /// The heat the propellant took from the chip, J (0 under eq. (23) as printed).
    pub const PROPELLANT_ENERGY: usize = 11;
}

/// Index of component `offset` of channel `c` (the same for every layout).
#[inline]
pub const fn channel_index(c: usize, offset: usize) -> usize {
    CHANNEL_BASE + CHANNEL_STRIDE * c + offset
}

/// Where each component of the flat state sits, for `n` channels (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    channels: usize,
}

impl Layout {
    /// The paper's four thrusters.
    pub const PAPER: Self = Self { channels: 4 };

    /// The layout of `channels` channels (1 to [`MAX_THRUSTERS`]; clamped into that range).
    pub const fn new(channels: usize) -> Self {
        let channels = if channels == 0 {
            1
        } else if channels > MAX_THRUSTERS {
            MAX_THRUSTERS
        } else {
            channels
        };
        Self { channels }
    }

    /// Number of channels.
    #[inline]
    pub const fn channels(self) -> usize {
        self.channels
    }

    /// Number of state components used, `8 + 7 n`.
    #[inline]
    pub const fn len(self) -> usize {
        state_len(self.channels)
    }

    /// Never empty (at least one channel); for clippy's `len` convention.
    #[inline]
    pub const fn is_empty(self) -> bool {
        false
    }

    /// Index of the quaternion's first (scalar) component, `1 + 5 n`.
    #[inline]
    pub const fn attitude(self) -> usize {
        CHANNEL_BASE + CHANNEL_STRIDE * self.channels
    }

    /// Index of the first body-rate component.
    #[inline]
    pub const fn rate(self) -> usize {
        self.attitude() + 4
    }

    /// Index of channel `c`'s expelled mass.
    #[inline]
    pub const fn expelled(self, c: usize) -> usize {
        self.attitude() + 7 + c
    }

    /// Index of channel `c`'s impulse.
    #[inline]
    pub const fn impulse(self, c: usize) -> usize {
        self.attitude() + 7 + self.channels + c
    }

    /// Human-readable name (with unit) of state component `i`, for error messages.
    pub fn state_name(self, i: usize) -> String {
        const CH: [&str; 5] = [
            "valve.position_m",
            "valve.current_a",
            "chamber.liquid_mass_kg",
            "chamber.vapour_mass_kg",
            "chamber.chip_temperature_k",
        ];
        let n = self.channels;
        let a = self.attitude();
        if i == TANK_LIQUID {
            "tank.liquid_mass_kg".to_owned()
        } else if i < a {
            format!("channel[{}].{}", (i - 1) / 5, CH[(i - 1) % 5])
        } else if i < a + 4 {
            format!("attitude.quaternion[{}]", i - a)
        } else if i < a + 7 {
            format!("attitude.rate_rad_s[{}]", i - a - 4)
        } else if i < a + 7 + n {
            format!("channel[{}].expelled_mass_kg", i - a - 7)
        } else if i < a + 7 + 2 * n {
            format!("channel[{}].impulse_n_s", i - a - 7 - n)
        } else {
            format!("state[{i}]")
        }
    }

    /// Absolute tolerance of each component at `atol_scale = 1`, in the component's unit:
    /// about 1e-7 of the smallest magnitude that matters (one short pulse into a dry chamber
    /// holds ~1e-11 kg of vapour and delivers ~1e-6 N s), so that the relative tolerance
    /// governs everywhere a result is read, down to single pulses.
    pub fn absolute_tolerance(self) -> State {
        let mut s = State::zeros();
        s[TANK_LIQUID] = 1e-10;
        let ca = channel_absolute_tolerance();
        for c in 0..self.channels {
            for k in 0..CHANNEL_STRIDE {
                s[channel_index(c, k)] = ca[k];
            }
            s[self.expelled(c)] = ca[ch::EXPELLED];
            s[self.impulse(c)] = ca[ch::IMPULSE];
        }
        for i in self.attitude()..self.rate() {
            s[i] = 1e-10;
        }
        for i in self.rate()..self.rate() + 3 {
            s[i] = 1e-11;
        }
        s
    }
}

/// The absolute tolerances of one channel's integration state ([`ChannelVector`]) at
/// `atol_scale = 1` (see [`Layout::absolute_tolerance`]); the drawn mass has the expelled
/// mass's.
pub fn channel_absolute_tolerance() -> ChannelVector {
    ChannelVector::from([1e-13, 1e-9, 1e-17, 1e-18, 1e-6, 1e-15, 1e-13, 1e-15])
}

/// Where a thruster sits and points: the attitude's eq. (9) type, re-exported here where
/// the model holds one per channel.
pub use crate::attitude::Mounting;

/// The assembled physical model: everything but the controllers' sampled state.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct Model {
    /// The shared tank.
    pub tank: Tank,
    /// The spacecraft.
    pub body: RigidBody,
    /// The valve + thruster channels, each with its own parameters.
    channels: Vec<Channel>,
    /// Where each thruster sits and points.
    mountings: Vec<Mounting>,
    layout: Layout,
}

/// Event functions per channel (see [`Channel::events`]).
pub const EVENTS_PER_CHANNEL: usize = 4;

/// The model with the coil voltages and plunger modes held over an interval: an
/// [`OdeSystem`] over the first `S` = [`Layout::len`] components.
#[derive(Debug, Clone, Copy)]
pub struct Held<'a> {
    /// The model.
    pub model: &'a Model,
    /// Coil voltage of each valve over the interval, V (the first `n` are used).
    pub voltage_v: [f64; MAX_THRUSTERS],
    /// Plunger modes over the interval (events end it), or `None` to infer them from the
    /// state at every evaluation ([`Valve::rates_constrained`]).
    pub modes: Option<[PlungerMode; MAX_THRUSTERS]>,
    /// Whether the tank still feeds liquid to the valves (false once it has run dry).
    pub tank_feeds: bool,
}

impl Model {
    /// Assembles the model from its channels and where each thruster sits (the same number
    /// of each, 1 to [`MAX_THRUSTERS`]; more are dropped).
    pub fn new(tank: Tank, body: RigidBody, channels: Vec<Channel>, mountings: Vec<Mounting>) -> Self {
        let n = channels.len().min(mountings.len()).clamp(1, MAX_THRUSTERS);
        let mut channels = channels;
        let mut mountings = mountings;
        channels.truncate(n);
        mountings.truncate(n);
        Self { tank, body, channels, mountings, layout: Layout::new(n) }
    }

    /// Where each component of the state sits.
    #[inline]
    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// The channels.
    #[inline]
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Channel `c`.
    #[inline]
    pub fn channel(&self, c: usize) -> &Channel {
        &self.channels[c]
    }

    /// Channel `c`, to change (a fault).
    #[inline]
    pub fn channel_mut(&mut self, c: usize) -> &mut Channel {
        &mut self.channels[c]
    }

    /// Where each thruster sits and points.
    #[inline]
    pub fn mountings(&self) -> &[Mounting] {
        &self.mountings
    }

    /// The chamber state of channel `c`.
    #[inline]
    pub fn chamber<const S: usize>(y: &SVector<f64, S>, c: usize) -> ChamberState {
        ChamberState {
            liquid_mass_kg: y[channel_index(c, channel::LIQUID)],
            vapour_mass_kg: y[channel_index(c, channel::VAPOUR)],
            chip_temperature_k: y[channel_index(c, channel::CHIP_TEMPERATURE)],
        }
    }

    /// The valve state of channel `c`.
    #[inline]
    pub fn valve_state<const S: usize>(y: &SVector<f64, S>, c: usize) -> ValveState {
        ValveState {
            position_m: y[channel_index(c, channel::POSITION)],
            current_a: y[channel_index(c, channel::CURRENT)],
        }
    }

    /// The quaternion.
    #[inline]
    pub fn quaternion<const S: usize>(&self, y: &SVector<f64, S>) -> Vector4<f64> {
        y.fixed_rows::<4>(self.layout.attitude()).into_owned()
    }

    /// The body rate.
    #[inline]
    pub fn rate<const S: usize>(&self, y: &SVector<f64, S>) -> Vector3<f64> {
        y.fixed_rows::<3>(self.layout.rate()).into_owned()
    }

    /// Total impulse of the thrusters, N s.
    pub fn total_impulse_n_s(&self, y: &State) -> f64 {
        (0..self.layout.channels).map(|c| y[self.layout.impulse(c)]).sum()
    }

    /// Total propellant expelled through the nozzles, kg.
    pub fn total_expelled_kg(&self, y: &State) -> f64 {
        (0..self.layout.channels).map(|c| y[self.layout.expelled(c)]).sum()
    }

    /// The initial state: tank full, chambers dry and evacuated, valves shut with no
    /// current, chips at `chip_temperature_k`, attitude `q0` and rate `omega0`.
    pub fn initial_state(&self, chip_temperature_k: f64, q0: &Vector4<f64>, omega0: &Vector3<f64>) -> State {
        let mut y = State::zeros();
        y[TANK_LIQUID] = self.tank.params().initial_propellant_kg;
        for c in 0..self.layout.channels {
            y[channel_index(c, channel::CHIP_TEMPERATURE)] = chip_temperature_k;
        }
        y.fixed_rows_mut::<4>(self.layout.attitude()).copy_from(q0);
        y.fixed_rows_mut::<3>(self.layout.rate()).copy_from(omega0);
        y
    }

    /// Propellant in the tank and the chambers plus what has left through the nozzles, kg:
    /// constant in exact arithmetic.
    pub fn propellant_total_kg(&self, y: &State) -> f64 {
        let mut m = y[TANK_LIQUID];
        for (c, ch) in self.channels.iter().enumerate() {
            m += ch.thruster.propellant_mass_kg(&Self::chamber(y, c)) + y[self.layout.expelled(c)];
        }
        m
    }

    /// The thrust of each channel, N, at state `y` (the first `n` entries).
    pub fn thrusts_n(&self, y: &State) -> [f64; MAX_THRUSTERS] {
        let mut f = [0.0; MAX_THRUSTERS];
        for (c, ch) in self.channels.iter().enumerate() {
            let th = &ch.thruster;
            let p1 = th.pressure_pa(&Self::chamber(y, c));
            f[c] = th.nozzle().evaluate(th.vapour(), p1).thrust_n;
        }
        f
    }

    /// Tank pressure, Pa (0 once the tank is empty of liquid: nothing more is fed).
    #[inline]
    pub fn tank_pressure_pa<const S: usize>(&self, y: &SVector<f64, S>) -> f64 {
        self.tank.pressure_pa(y[TANK_LIQUID].max(0.0))
    }

    /// Evaluates the right-hand side over the first `S` = [`Layout::len`] components and,
    /// if `sample` is given, fills in every output. `tank_feeds`: whether the tank still
    /// feeds liquid (false once it has run dry; it then holds only a residual below the
    /// location tolerance).
    #[inline]
    pub fn evaluate<const S: usize>(
        &self,
        y: &SVector<f64, S>,
        voltage_v: &[f64; MAX_THRUSTERS],
        modes: Option<&[PlungerMode; MAX_THRUSTERS]>,
        tank_feeds: bool,
        dydt: &mut SVector<f64, S>,
        mut sample: Option<&mut Sample>,
    ) {
        let lay = self.layout;
        let p_tank = self.tank_pressure_pa(y);
        let tank_has_liquid = tank_feeds && y[TANK_LIQUID] > 0.0;
        let mut torque = Vector3::zeros();
        let mut m1_total = 0.0;
        for (c, chan) in self.channels.iter().enumerate() {
            let yc: ChannelVector = Self::channel_vector(lay, y, c);
            let mut dc = ChannelVector::zeros();
            let mode = modes.map(|m| m[c]);
            let ch_sample = sample.as_deref_mut().map(|s| &mut s.channel_samples[c]);
            let f = if chan.energy.is_some() {
                // The energy balance lives in the 12-component instance (its quadratures
                // are not needed here).
                let wide: SVector<f64, CH_STATES_ENERGY> = Self::channel_vector(lay, y, c);
                let mut d_wide = SVector::<f64, CH_STATES_ENERGY>::zeros();
                let f =
                    chan.rates(&wide, voltage_v[c], mode, p_tank, tank_has_liquid, &mut d_wide, ch_sample);
                dc.copy_from(&d_wide.fixed_rows::<CH_STATES>(0));
                f
            } else {
                chan.rates(&yc, voltage_v[c], mode, p_tank, tank_has_liquid, &mut dc, ch_sample)
            };
            let base = channel_index(c, 0);
            for k in 0..CHANNEL_STRIDE {
                dydt[base + k] = dc[k];
            }
            dydt[lay.expelled(c)] = dc[ch::EXPELLED];
            dydt[lay.impulse(c)] = dc[ch::IMPULSE];
            m1_total += dc[ch::DRAWN];
            // Eq. (9).
            torque += self.mountings[c].torque_arm_m * f;
        }
        dydt[TANK_LIQUID] = -m1_total;
        self.body.write_derivatives(y, lay.attitude(), &torque, dydt);
        if let Some(s) = sample {
            let n = lay.channels;
            s.channel_count = n;
            s.tank = super::sample::TankSample { pressure_pa: p_tank, propellant_kg: y[TANK_LIQUID] };
            let q = self.quaternion(y);
            let w = self.rate(y);
            let e = quaternion::to_euler_zyx(&q);
            s.attitude.quaternion = [q[0], q[1], q[2], q[3]];
            s.attitude.rate_rad_s = [w[0], w[1], w[2]];
            s.attitude.euler_deg =
                [e.roll_rad.to_degrees(), e.pitch_rad.to_degrees(), e.yaw_rad.to_degrees()];
            s.attitude.torque_n_m = [torque[0], torque[1], torque[2]];
            s.totals.total_thrust_n = s.channel_samples[..n].iter().map(|c| c.thruster.thrust_n).sum();
            s.totals.total_electrical_power_w =
                s.channel_samples[..n].iter().map(|c| c.thruster.heater_power_w + c.valve.coil_power_w).sum();
            s.totals.total_impulse_n_s = (0..n).map(|c| y[lay.impulse(c)]).sum();
            let (mut force, mut linear, mut angular) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
            for (c, m) in self.mountings.iter().enumerate().take(n) {
                let th = &mut s.channel_samples[c].thruster;
                let impulse = y[lay.impulse(c)];
                let f = m.direction * th.thrust_n;
                th.force_n = f.into();
                th.torque_about_cm_n_m = (m.torque_arm_m * th.thrust_n).into();
                th.impulse_n_s = impulse;
                force += f;
                linear += m.direction * impulse;
                angular += m.torque_arm_m * impulse;
            }
            s.totals.total_force_n = force.into();
            s.totals.total_impulse_vector_n_s = linear.into();
            s.totals.total_angular_impulse_n_m_s = angular.into();
            s.totals.propellant_expelled_kg = (0..n).map(|c| y[lay.expelled(c)]).sum();
            s.totals.mean_specific_impulse_s = if s.totals.propellant_expelled_kg > 0.0 {
                s.totals.total_impulse_n_s
                    / (s.totals.propellant_expelled_kg * crate::thruster::nozzle::STANDARD_GRAVITY_M_S2)
            } else {
                0.0
            };
        }
    }

    /// Channel `c`'s integration state, with nothing drawn yet.
    #[inline]
    pub fn channel_vector<const S: usize, const C: usize>(
        lay: Layout,
        y: &SVector<f64, S>,
        c: usize,
    ) -> SVector<f64, C> {
        let base = channel_index(c, 0);
        let mut v = SVector::<f64, C>::zeros();
        for k in 0..CHANNEL_STRIDE {
            v[k] = y[base + k];
        }
        v[ch::EXPELLED] = y[lay.expelled(c)];
        v[ch::IMPULSE] = y[lay.impulse(c)];
        v
    }

    /// Writes channel `c`'s integration state back (all but the drawn mass).
    #[inline]
    pub fn store_channel_vector<const C: usize>(&self, y: &mut State, c: usize, v: &SVector<f64, C>) {
        let base = channel_index(c, 0);
        for k in 0..CHANNEL_STRIDE {
            y[base + k] = v[k];
        }
        y[self.layout.expelled(c)] = v[ch::EXPELLED];
        y[self.layout.impulse(c)] = v[ch::IMPULSE];
    }
}

/// Width of the bracket, relative to the tank pressure, within which
/// [`chamber_pressure_for_thrust_pa`] takes the chamber pressure as found (its midpoint is the
/// answer): 1e-12, the width the solve has used since the feed-forward was added (5e-7 Pa at
/// 5 bar, some 8600 rounding steps of the pressure there, so the bracket's ends are evaluated
/// well clear of the thrust's own rounding).
const THRUST_INVERSE_RELATIVE_WIDTH: f64 = 1e-12;

/// Secant rounds [`chamber_pressure_for_thrust_pa`] tries before it hands its bracket to
/// regula falsi: an affine thrust (an ambient pressure) needs two, the curved thrust of the
/// exhaust at `T_sat(p1)` three to five (the secant's order is 1.6; test
/// `the_thrust_inverse_is_the_root_in_few_evaluations`).
const THRUST_INVERSE_SECANT_ROUNDS: usize = 8;

/// The chamber pressure `p1` in `(0, p_t)` at which the thrust `f_at(p1)` is `thrust_n`, given
/// `f_max = f_at(p_t) > thrust_n`, as the midpoint of a bracket of width
/// [`THRUST_INVERSE_RELATIVE_WIDTH`] `p_t` (or less) that holds the root.
///
/// The first guess is the closed form of a thrust proportional to the chamber pressure,
/// `p1 = p_t F / F(p_t)`: exact up to rounding for the default flow-consistent nozzle in
/// vacuum (`F = C_F p1 A_t`, docs/model.md §2). Each guess is checked by the two pressures
/// half the width either side of it; where they straddle the root (always, for that nozzle)
/// the guess is the answer, after two thrust evaluations. Otherwise the next guess is the
/// secant through a pressure checked in this round and one of the round before (the tank's,
/// first): exact for an affine thrust, such as one with an ambient pressure. After
/// [`THRUST_INVERSE_SECANT_ROUNDS`] regula falsi goes on from the bracket found. The secant
/// never uses the thrust at 0, which the nozzle sets to 0 while an ambient pressure makes it
/// negative just above. Before this, regula falsi from `[0, p_t]` often hit the root with its
/// first secant and then took 20-40 more evaluations to bring the far end of its bracket in
/// (test `the_thrust_inverse_is_the_root_in_few_evaluations`; docs/performance.md).
fn chamber_pressure_for_thrust_pa(
    f_at: impl Fn(f64) -> f64,
    thrust_n: f64,
    p_tank_pa: f64,
    f_max: f64,
) -> f64 {
    let g = |p: f64| f_at(p) - thrust_n;
    let width = THRUST_INVERSE_RELATIVE_WIDTH * p_tank_pa;
    // The bracket: `below` has a negative value, `above` a non-negative one.
    let mut below = (0.0, -thrust_n);
    let mut above = (p_tank_pa, f_max - thrust_n);
    // The point the last round checked (the tank's, first), for the secant with this
    // round's; not the two of one round, which are only the width apart.
    let mut older = above;
    let mut guess = p_tank_pa * (thrust_n / f_max);
    for _ in 0..THRUST_INVERSE_SECANT_ROUNDS {
        if !(guess > below.0 && guess < above.0) {
            break;
        }
        let lo = (guess - 0.5 * width).max(below.0);
        let hi = (guess + 0.5 * width).min(above.0);
        let g_lo = if lo > below.0 { g(lo) } else { below.1 };
        let newer = if g_lo >= 0.0 {
            above = (lo, g_lo);
            above
        } else {
            let g_hi = if hi < above.0 { g(hi) } else { above.1 };
            if g_hi >= 0.0 {
                return 0.5 * (lo + hi);
            }
            below = (hi, g_hi);
            below
        };
        guess = newer.0 - newer.1 * (newer.0 - older.0) / (newer.1 - older.1);
        older = newer;
    }
    let (a, b) = roots::regula_falsi(g, below, above, |a, b| (b - a).abs() <= width, 100);
    0.5 * (a + b)
}

impl Channel {
    /// The model-based feed-forward duty for thrust `thrust_n` at tank pressure `p_tank_pa`:
    /// the static inverse of the thruster and valve models.
    ///
    /// 1. the chamber pressure `p1` that gives the thrust (eq. (1)-(6); closed form for a
    ///    thrust proportional to `p1`, checked by a bracket, else regula falsi:
    ///    [`chamber_pressure_for_thrust_pa`]);
    /// 2. the liquid flow that balances the nozzle flow there, `m1 = m3(p1)`;
    /// 3. the opening that passes it, from (30)-(31) in steady state:
    ///    `x^3 = 12 mu L_p m1 / (rho pi d_seat (p_t - p1))`;
    /// 4. the mean magnetic force that holds that opening against spring and fluid (33);
    /// 5. the duty that gives that mean force: with the current rising and falling with
    ///    `tau = L/R`, the mean of `i^2` over a period is `(V/R)^2 (D - tau f_PWM)`.
    pub fn feedforward_duty(&self, thrust_n: f64, p_tank_pa: f64) -> f64 {
        if thrust_n <= 0.0 {
            return 0.0;
        }
        let th = &self.thruster;
        let f_at = |p: f64| th.nozzle().evaluate(th.vapour(), p).thrust_n;
        let f_max = f_at(p_tank_pa);
        // NaN where the model has no thrust at the tank pressure (the exhaust at T_sat(p)
        // beyond the Antoine range): no bracket to invert in, no feed-forward.
        if f_max.is_nan() {
            return 0.0;
        }
        if f_max <= thrust_n {
            return 1.0;
        }
        let p1 = chamber_pressure_for_thrust_pa(f_at, thrust_n, p_tank_pa, f_max);
        let m1 = th.nozzle().mass_flow_kg_s(th.vapour(), p1);
        let v = &self.valve;
        let vp = v.params();
        let dp = p_tank_pa - p1;
        let x = (12.0 * vp.viscosity_pa_s * vp.plate_length_m * m1
            / (vp.liquid_density_kg_m3 * std::f64::consts::PI * vp.seat_diameter_m * dp))
            .cbrt();
        let inputs = ValveInputs { voltage_v: 0.0, inlet_pressure_pa: p_tank_pa, outlet_pressure_pa: p1 };
        let f_fluid = v.fluid_force_n(&inputs, m1 / vp.liquid_density_kg_m3);
        let needed = -v.spring_force_n(x) - f_fluid;
        let i_full = vp.supply_voltage_v / vp.coil_resistance_ohm;
        let full = v.magnetic_force_n(x, i_full);
        let (l, _) = v.inductance_h(x);
        let tau_f = l / vp.coil_resistance_ohm * vp.pwm_frequency_hz;
        (needed / full + tau_f).clamp(0.0, 1.0)
    }

    /// One channel's right-hand side: the valve (mode `mode`, or inferred from the state),
    /// the chamber, the nozzle and the heater at tank pressure `p_tank_pa`. Fills `d`
    /// (including the quadratures) and, if given, the channel's sample; returns the thrust.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn rates<const C: usize>(
        &self,
        yc: &SVector<f64, C>,
        voltage_v: f64,
        mode: Option<PlungerMode>,
        p_tank_pa: f64,
        tank_has_liquid: bool,
        d: &mut SVector<f64, C>,
        sample: Option<&mut ChannelSample>,
    ) -> f64 {
        let heater = &self.thruster.params().heater;
        let faults = &self.faults;
        let chamber =
            ChamberState { liquid_mass_kg: yc[2], vapour_mass_kg: yc[3], chip_temperature_k: yc[4] };
        let p1 = self.thruster.pressure_pa(&chamber);
        let vin = ValveInputs { voltage_v, inlet_pressure_pa: p_tank_pa, outlet_pressure_pa: p1 };
        let vs = ValveState { position_m: yc[0], current_a: yc[1] };
        let vr = if faults.any() {
            self.faulty_valve_rates(&vs, &vin, mode)
        } else {
            match mode {
                Some(m) => self.valve.rates(&vs, &vin, m),
                None => self.valve.rates_constrained(&vs, &vin),
            }
        };
        let m1 = if tank_has_liquid { vr.mass_flow_kg_s } else { 0.0 };
        let power = if faults.any() && faults.heater_failed {
            0.0
        } else {
            self.heater.power_w(heater, chamber.chip_temperature_k)
        };
        let cr = self.thruster.rates_at_pressure(&chamber, p1, m1, power);
        d[channel::POSITION] = vr.velocity_m_s;
        d[channel::CURRENT] = vr.d_current_a_s;
        d[channel::LIQUID] = cr.d_liquid_mass_kg_s;
        d[channel::VAPOUR] = cr.d_vapour_mass_kg_s;
        d[channel::CHIP_TEMPERATURE] = cr.d_chip_temperature_k_s;
        d[ch::EXPELLED] = cr.nozzle.mass_flow_kg_s;
        d[ch::IMPULSE] = cr.nozzle.thrust_n;
        d[ch::DRAWN] = m1;
        // A chip with the energy balance is always integrated with the 12-component vector
        // (`Simulation` picks that engine; `Model::evaluate` widens the vector for it), so
        // the 8-component instance has no energy path at all.
        if C > CH_STATES {
            self.energy_rates(yc, voltage_v, power, p1, m1, cr.vaporization_kg_s, d);
        }
        if let Some(ch) = sample {
            ch.thruster.thrust_n = cr.nozzle.thrust_n;
            ch.thruster.valve_mass_flow_kg_s = m1;
            ch.valve.mass_flow_kg_s = m1;
            ch.thruster.vaporization_kg_s = cr.vaporization_kg_s;
            ch.thruster.nozzle_mass_flow_kg_s = cr.nozzle.mass_flow_kg_s;
            ch.thruster.specific_impulse_s = cr.nozzle.specific_impulse_s();
            ch.thruster.chamber_pressure_pa = p1;
            ch.thruster.chamber_temperature_k = if p1 > 0.0 { cr.nozzle.chamber_temperature_k } else { 0.0 };
            ch.thruster.chip_temperature_k = chamber.chip_temperature_k;
            ch.thruster.heater_power_w = power;
            ch.thruster.heater_resistance_ohm = heater.resistance_at_ohm(chamber.chip_temperature_k);
            ch.thruster.vapour_volume_m3 = cr.vapour_volume_m3;
            ch.thruster.chamber_liquid_kg = chamber.liquid_mass_kg;
            ch.thruster.chamber_vapour_kg = chamber.vapour_mass_kg;
            ch.valve.voltage_v = voltage_v;
            ch.valve.current_a = yc[channel::CURRENT];
            ch.valve.plunger_position_m = yc[channel::POSITION];
            ch.valve.plunger_velocity_m_s = vr.velocity_m_s;
            ch.valve.magnetic_force_n = vr.magnetic_force_n;
            ch.valve.coil_power_w = voltage_v * yc[channel::CURRENT];
        }
        cr.nozzle.thrust_n
    }

    /// The chip's energy balance (docs/model.md §4c) in place of (23), and the energy
    /// quadratures when the vector has them; out of line, so that the paper's right-hand
    /// side stays as it was.
    #[allow(clippy::too_many_arguments)]
    #[cold]
    #[inline(never)]
    fn energy_rates<const C: usize>(
        &self,
        yc: &SVector<f64, C>,
        voltage_v: f64,
        power_w: f64,
        p1_pa: f64,
        m1_kg_s: f64,
        m2_kg_s: f64,
        d: &mut SVector<f64, C>,
    ) {
        let t_k = yc[channel::CHIP_TEMPERATURE];
        if let Some(e) = &self.energy {
            let p_prop = e.propellant_power_w(p1_pa, m1_kg_s, m2_kg_s);
            d[channel::CHIP_TEMPERATURE] = e.d_temperature_k_s(t_k, power_w, p_prop);
            if C > CH_STATES {
                d[ch::LOSS_ENERGY] = e.loss_w(t_k);
                d[ch::PROPELLANT_ENERGY] = p_prop;
            }
        } else if C > CH_STATES {
            // Eq. (23) as an energy balance of heat capacity 1/K: what the heater does not
            // store is lost, `(T - T_amb) / (K tau)`; the propellant takes nothing.
            let heater = &self.thruster.params().heater;
            d[ch::LOSS_ENERGY] =
                (t_k - heater.ambient_temperature_k) / (heater.gain_k_w_s * heater.time_constant_s);
            d[ch::PROPELLANT_ENERGY] = 0.0;
        }
        if C > CH_STATES {
            d[ch::HEATER_ENERGY] = power_w;
            d[ch::COIL_ENERGY] = voltage_v * yc[channel::CURRENT];
        }
    }

    /// The valve's rates under the channel's faults ([`crate::faults`]); out of line, so that
    /// the healthy channel's right-hand side stays as it was.
    #[cold]
    #[inline(never)]
    fn faulty_valve_rates(
        &self,
        vs: &ValveState,
        vin: &ValveInputs,
        mode: Option<PlungerMode>,
    ) -> ValveRates {
        let f = &self.faults;
        // An open coil carries no current: the state's current is held at 0 from the fault.
        let vs = ValveState { current_a: if f.coil_open { 0.0 } else { vs.current_a }, ..*vs };
        let vin_coil = ValveInputs { voltage_v: if f.coil_open { 0.0 } else { vin.voltage_v }, ..*vin };
        let mut vr = match (f.plunger, mode) {
            (PlungerHold::Stuck, _) => self.valve.rates_held(&vs, &vin_coil),
            (PlungerHold::Free, Some(m)) => self.valve.rates(&vs, &vin_coil, m),
            (PlungerHold::Free, None) => self.valve.rates_constrained(&vs, &vin_coil),
        };
        if f.coil_open {
            vr.d_current_a_s = 0.0;
        }
        if f.leak_gap_m > vs.position_m {
            vr.mass_flow_kg_s = self.valve.mass_flow_at_kg_s(f.leak_gap_m, vin);
        }
        vr
    }

    /// One channel's event functions: where one changes sign, the right-hand side has a kink
    /// or a switch, and the simulator ends the step there.
    /// - `[0]`: the plunger mode's own event ([`Valve::mode_event`]): lift-off, touch-down;
    /// - `[1]`: `p1 - p_knee`, the knee of the saturated-vapour terms;
    /// - `[2]`: `V_tot - V_av`, where the vapour-volume target of (17) saturates;
    /// - `[3]`: the unlimited vaporisation rate of (18), where the no-condensation limit
    ///   starts or stops acting.
    pub fn events<const C: usize>(
        &self,
        yc: &SVector<f64, C>,
        voltage_v: f64,
        mode: PlungerMode,
        p_tank_pa: f64,
    ) -> [f64; EVENTS_PER_CHANNEL] {
        if self.faults.any() {
            return self.faulty_events(yc, voltage_v, mode, p_tank_pa);
        }
        // The valve flow of `rates` (which does not depend on the mode), without the rest.
        self.event_values(yc, voltage_v, p_tank_pa, |vs, vin| {
            (self.valve.mass_flow_at_kg_s(vs.position_m, vin), self.valve.mode_event(vs, vin, mode))
        })
    }

    /// [`Self::events`] under the channel's faults: a stuck plunger has no contact events, an
    /// open coil no current (out of line, like [`Self::faulty_valve_rates`]).
    #[cold]
    #[inline(never)]
    fn faulty_events<const C: usize>(
        &self,
        yc: &SVector<f64, C>,
        voltage_v: f64,
        mode: PlungerMode,
        p_tank_pa: f64,
    ) -> [f64; EVENTS_PER_CHANNEL] {
        self.event_values(yc, voltage_v, p_tank_pa, |vs, vin| {
            let vs = ValveState { current_a: if self.faults.coil_open { 0.0 } else { vs.current_a }, ..*vs };
            let m1 = self.faulty_valve_rates(&vs, vin, Some(mode)).mass_flow_kg_s;
            let g = if self.faults.plunger == PlungerHold::Stuck {
                1.0
            } else {
                self.valve.mode_event(&vs, vin, mode)
            };
            (m1, g)
        })
    }

    /// The event functions of [`Self::events`], with `valve` giving the valve flow and the
    /// plunger mode's event at the valve state and inputs.
    // Measured: left to the compiler, the healthy path costs 0.2 % more (performance.md).
    #[allow(clippy::inline_always)]
    #[inline(always)]
    fn event_values<const C: usize>(
        &self,
        yc: &SVector<f64, C>,
        voltage_v: f64,
        p_tank_pa: f64,
        valve: impl Fn(&ValveState, &ValveInputs) -> (f64, f64),
    ) -> [f64; EVENTS_PER_CHANNEL] {
        let th = &self.thruster;
        let p = th.params();
        let chamber =
            ChamberState { liquid_mass_kg: yc[2], vapour_mass_kg: yc[3], chip_temperature_k: yc[4] };
        let p1 = th.pressure_pa(&chamber);
        let vin = ValveInputs { voltage_v, inlet_pressure_pa: p_tank_pa, outlet_pressure_pa: p1 };
        let vs = ValveState { position_m: yc[0], current_a: yc[1] };
        let v_av = vaporization::average_vapour_volume_m3(&p.vaporization, chamber.chip_temperature_k, p1);
        let (m1, g_mode) = valve(&vs, &vin);
        [
            g_mode,
            p1 - th.vapour().knee_pa(),
            p.chamber_volume_m3 - v_av,
            vaporization::unlimited_vaporization_kg_s(p, v_av, th.vapour_volume_m3(&chamber), m1),
        ]
    }
}

/// The coil current of eq. (28) while the plunger is held still (`x' = 0`): the RL circuit
/// `L(x_a) i' = V - R_c i`, whose solution from `i(t_a) = i_a` is
/// `i_ref(t) = i_a + (V / R_c - i_a) (1 - exp(-(t - t_a) R_c / L(x_a)))`.
///
/// Partitioned stepping integrates the *deviation* `delta = i - i_ref(t)` in place of `i`
/// (a change of variables in the spirit of exponential integrators; Hochbruck & Ostermann,
/// "Exponential integrators", *Acta Numerica* 19 (2010) 209-286): each channel segment
/// (between PWM edges and plunger events) starts a new reference at its own start, so
/// `delta(t_a) = 0`. While the plunger is seated or against the stop, eq. (28) *is* this
/// linear equation, `delta' = -delta R_c / L` and `delta` stays exactly zero: the 0.3 ms
/// current transient after each PWM edge is carried by the closed form and no longer bounds
/// the step size. While the plunger moves, `delta` carries the back-EMF `i v dL/dx` and
/// the change of `L(x)`, which are small and slow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurrentReference {
    /// Start of the reference `t_a`, s.
    pub t_a_s: f64,
    /// Current at `t_a`, A.
    pub i_a_a: f64,
    /// Coil voltage `V`, V.
    pub voltage_v: f64,
    /// Coil resistance `R_c`, Ohm.
    pub resistance_ohm: f64,
    /// `1 / L(x_a)`, 1/H (eq. (27) at the position at `t_a`, as the valve model computes
    /// it).
    pub inverse_inductance_1_h: f64,
    /// `V / R_c`, A (derived).
    i_inf_a: f64,
    /// `R_c / L(x_a)`, 1/s (derived).
    decay_rate_1_s: f64,
}

impl CurrentReference {
    /// No reference: `i_ref = 0` and `i_ref' = 0`, the integration variable is the current
    /// itself.
    pub const NONE: Self = Self {
        t_a_s: 0.0,
        i_a_a: 0.0,
        voltage_v: 0.0,
        resistance_ohm: 0.0,
        inverse_inductance_1_h: 0.0,
        i_inf_a: 0.0,
        decay_rate_1_s: 0.0,
    };

    /// The reference through the channel state `y` (physical coordinates) at `t_a_s`.
    #[inline]
    pub fn new<const C: usize>(valve: &Valve, t_a_s: f64, y: &SVector<f64, C>, voltage_v: f64) -> Self {
        let resistance_ohm = valve.params().coil_resistance_ohm;
        let (_, _, inverse_inductance_1_h) = valve.inductance_terms(y[channel::POSITION]);
        Self {
            t_a_s,
            i_a_a: y[channel::CURRENT],
            voltage_v,
            resistance_ohm,
            inverse_inductance_1_h,
            i_inf_a: voltage_v / resistance_ohm,
            decay_rate_1_s: resistance_ohm * inverse_inductance_1_h,
        }
    }

    /// `i_ref(t)`, A. Exactly `i_a` at `t_a`.
    #[inline]
    pub fn current_a(&self, t_s: f64) -> f64 {
        if t_s == self.t_a_s {
            return self.i_a_a;
        }
        // `exp`, not `exp_m1`: the absolute rounding error is an ulp of `V / R_c` either way
        // (1e-16 A), and `exp` costs a quarter as much (the profile of the attitude phase
        // had `exp_m1` at a quarter of the run time).
        let decay = (-(t_s - self.t_a_s) * self.decay_rate_1_s).exp();
        self.i_inf_a + (self.i_a_a - self.i_inf_a) * decay
    }

    /// `i_ref'` where the reference is `i_ref`, A/s: eq. (28) with `x' = 0` at `L(x_a)`,
    /// written as the valve model writes it, so that the seated deviation rate is exactly 0.
    #[inline]
    pub fn rate_a_s(&self, i_ref_a: f64) -> f64 {
        (self.voltage_v - i_ref_a * self.resistance_ohm) * self.inverse_inductance_1_h
    }

    /// The integration vector (current replaced by its deviation) of the physical `y` at `t_s`.
    #[inline]
    pub fn to_deviation<const C: usize>(&self, t_s: f64, y: &SVector<f64, C>) -> SVector<f64, C> {
        let mut z = *y;
        z[channel::CURRENT] -= self.current_a(t_s);
        z
    }

    /// The physical channel state of the integration vector `z` at `t_s`.
    #[inline]
    pub fn to_physical<const C: usize>(&self, t_s: f64, z: &SVector<f64, C>) -> SVector<f64, C> {
        let mut y = *z;
        y[channel::CURRENT] += self.current_a(t_s);
        y
    }
}

/// One channel with its coil voltage and plunger mode held over an interval and the tank
/// pressure a linear function of time, `p_t(t) = p_t0 + p_t' (t - t0)`: an [`OdeSystem`]
/// for partitioned stepping, in the coordinates of [`CurrentReference`] (the current
/// component is the deviation from `current`).
#[derive(Debug, Clone, Copy)]
pub struct ChannelHeld<'a> {
    /// The channel.
    pub channel: &'a Channel,
    /// Coil voltage, V.
    pub voltage_v: f64,
    /// Plunger mode over the interval, or `None` to infer it from the state.
    pub mode: Option<PlungerMode>,
    /// Tank pressure at `t0_s`, Pa.
    pub p_tank0_pa: f64,
    /// Tank pressure rate, Pa/s.
    pub p_tank_rate_pa_s: f64,
    /// Reference time of the tank pressure, s.
    pub t0_s: f64,
    /// Whether the tank still holds liquid.
    pub tank_has_liquid: bool,
    /// The closed-form current the integration vector is relative to.
    pub current: CurrentReference,
}

impl ChannelHeld<'_> {
    /// Tank pressure at `t_s`, Pa.
    #[inline]
    pub fn tank_pressure_pa(&self, t_s: f64) -> f64 {
        self.p_tank0_pa + self.p_tank_rate_pa_s * (t_s - self.t0_s)
    }
}

impl<const C: usize> OdeSystem<C> for ChannelHeld<'_> {
    #[inline]
    fn rhs(&self, t_s: f64, z: &SVector<f64, C>, dzdt: &mut SVector<f64, C>) {
        let i_ref = self.current.current_a(t_s);
        let mut y = *z;
        y[channel::CURRENT] += i_ref;
        self.channel.rates(
            &y,
            self.voltage_v,
            self.mode,
            self.tank_pressure_pa(t_s),
            self.tank_has_liquid,
            dzdt,
            None,
        );
        dzdt[channel::CURRENT] -= self.current.rate_a_s(i_ref);
    }
}

impl<const S: usize> OdeSystem<S> for Held<'_> {
    #[inline]
    fn rhs(&self, _t_s: f64, y: &SVector<f64, S>, dydt: &mut SVector<f64, S>) {
        self.model.evaluate(y, &self.voltage_v, self.modes.as_ref(), self.tank_feeds, dydt, None);
    }
}

#[cfg(test)]
mod tests {
    use std::cell::Cell;

    use super::{THRUST_INVERSE_RELATIVE_WIDTH, chamber_pressure_for_thrust_pa};
    use crate::scenario::Scenario;
    use crate::system::Simulation;
    use crate::thruster::ExhaustTemperature;

    /// The feed-forward's thrust inverse against the root found by bisection down to
    /// neighbouring floats: within half its bracket, in two thrust evaluations for the
    /// default nozzle (thrust proportional to `p1`), and in a few secant steps for the
    /// nozzles where the closed form is only a guess (an ambient pressure; the exhaust at
    /// `T_sat(p1)`).
    #[test]
    fn the_thrust_inverse_is_the_root_in_few_evaluations() {
        for (ambient_pa, exhaust, max_evaluations) in [
            (0.0, ExhaustTemperature::FlowConsistent, 2),
            (1e4, ExhaustTemperature::FlowConsistent, 4),
            (0.0, ExhaustTemperature::Saturation, 8),
        ] {
            let mut sc = Scenario::paper();
            sc.thruster.ambient_pressure_pa = ambient_pa;
            sc.thruster.exhaust_temperature = exhaust;
            let sim = Simulation::try_from(&sc).expect("a valid scenario");
            let th = &sim.model().channel(0).thruster;
            let p_t = sc.tank.initial_pressure_pa;
            let f_at = |p: f64| th.nozzle().evaluate(th.vapour(), p).thrust_n;
            let f_max = f_at(p_t);
            for fraction in [1e-3, 0.05, 0.3, 0.5, 0.77, 0.999] {
                let thrust = fraction * f_max;
                let n = Cell::new(0);
                let counted = |p: f64| {
                    n.set(n.get() + 1);
                    f_at(p)
                };
                let p1 = chamber_pressure_for_thrust_pa(counted, thrust, p_t, f_max);
                // Truth: bisection of the same thrust until the bracket's ends are
                // neighbouring floats (thrust rises with the pressure).
                let (mut lo, mut hi) = (0.0_f64, p_t);
                while hi - lo > 2.0 * f64::EPSILON * hi {
                    let mid = 0.5 * (lo + hi);
                    if f_at(mid) < thrust { lo = mid } else { hi = mid }
                }
                // Tolerance: the answer is the midpoint of a bracket of the stated width
                // that holds the root, plus the truth's own two rounding steps.
                let tol = 0.5 * THRUST_INVERSE_RELATIVE_WIDTH * p_t + 2.0 * f64::EPSILON * p_t;
                assert!((p1 - lo).abs() <= tol, "{exhaust:?}, {ambient_pa} Pa, {fraction}: {p1} vs {lo}");
                // Regression limits: measured 2 (every case of the default nozzle), 4 (the
                // ambient pressure) and 5-7 (the saturation exhaust temperature); limits 2,
                // 4 and 8. Regula falsi from [0, p_t], as before, took 3-7 or, where one
                // end of its bracket stalled, 29-46 in the same cases.
                assert!(
                    n.get() <= max_evaluations,
                    "{exhaust:?}, {ambient_pa} Pa, {fraction}: {} evaluations",
                    n.get()
                );
            }
        }
    }
}
