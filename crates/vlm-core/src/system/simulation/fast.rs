//! Fast stepping (`integrator.stepping = "fast"`): a local model of each channel's PWM
//! period map, fitted to the periods integrated and checked against them (docs/model.md
//! §10c).
//!
//! Over one PWM period a channel is a map from its inputs — the duty `D`, the tank pressure
//! at the period start `p_t`, and its start vector `s` (plunger position and coil current,
//! chamber liquid and vapour, chip temperature) — to the increment `Δ` of every component
//! of its vector over the period (those five, and the expelled mass, the impulse, the mass
//! drawn and, with energy accounting, the energies). The controllers and the commands
//! choose the inputs; the map is the physics alone. Near the inputs a channel visits, the
//! map is smooth as long as the plunger goes through the same sequence of contacts: in the
//! paper's attitude phase, where the valves chatter between duty 0 and their crack duty and
//! every pulse starts from a seated plunger, the impulse of the firing periods is a
//! quadratic in `D` plus a linear term in the start vapour mass to 2e-5 of itself (the fit
//! of 1744 integrated periods, docs/model.md §10c).
//!
//! Fast stepping keeps, per channel and regime (duty 0, between 0 and 1, and 1: three
//! different sequences of PWM edges), the last [`WINDOW`] integrated periods, and fits to
//! them by least squares `Δ = Σ_j c_j φ_j(x)` with the features `1`, the seven inputs
//! normalised to the window's range, and the duty squared (a local quadratic response
//! surface: Box & Draper, *Response Surfaces, Mixtures, and Ridge Analyses*, 2007, ch. 3).
//! An input whose spread over the window is below its resolution (the integrator's error
//! scale `atol + rtol |s|` for the start components) is left out of the fit, and a query
//! must then lie within a bound of the window's value. A period whose inputs lie within the
//! window's range (widened by [`EXTRAPOLATION`] of it on each side) is not integrated: its
//! increment is the fit's.
//!
//! **Error control.** At most `limit` periods of a channel in a row are taken from its fit;
//! then one is integrated, and before that period joins the window the fit's prediction of
//! it is compared with it: an out-of-sample error, the true one-period error of the fit at
//! the inputs the run has reached. The channel's limit halves when a check finds an error
//! over a budget (the impulse increment's [`IMPULSE_BUDGET`], relative with a floor of
//! [`IMPULSE_FLOOR`] of the channel's largest period impulse; the chamber masses'
//! [`MASS_BUDGET`]; the chip's [`CHIP_BUDGET_K`]) and doubles, up to [`MAX_CHAIN`], when the
//! impulse's error is below a quarter of its budget. The largest errors found are in the
//! summary (`fast`). A window is fitted only if each of its periods is predicted by the
//! others within the same budgets (leave-one-out), and a query must not lie further from
//! the window's periods, in leverage, than the channel's trust region allows: it starts at
//! [`LEVERAGE_FACTOR`] times the window's largest leverage, a check within the budgets at
//! or beyond half of it (checks are evaluated up to [`LEVERAGE_FACTOR_MAX`]) with the
//! impulse's error below a quarter of its budget doubles it, up to [`LEVERAGE_FACTOR_MAX`],
//! and a check over a budget or a command resets it.
//!
//! Always integrated: the period of each command, periods that could empty the tank and
//! every period after it ran dry, periods of a window whose integrated periods differ in
//! their number of plunger events (a change of contact regime), and runs with coupled
//! stepping or PWM-edge recording. A fault clears its channel's windows.

use nalgebra::{Const, DimMin, SMatrix, SVector};
use serde::Serialize;

use super::{Engine, PerChannel};
use crate::control::HeaterDrive;
use crate::system::model::{self, CH_STATES, CHANNEL_STRIDE, MAX_THRUSTERS, ch, channel_absolute_tolerance};
use crate::valve::PlungerMode;

/// Integrated periods per channel and regime that the fit is made of.
pub const WINDOW: usize = 24;
/// How far beyond the window's range of each input a query may lie, as a fraction of the
/// range (duty, tank pressure, plunger position, coil current, chamber liquid, chamber
/// vapour, chip temperature). The tank pressure falls and the chip temperature drifts
/// monotonically, so a query lies beyond the window in them: the newest period of the
/// window is at most `limit + 1` periods old while the window spans [`WINDOW`] times that,
/// and half the window's range is some 12 of those steps. The duty dithers about its
/// drift in a steady loop and steps from one firing period to the next in the attitude
/// hold: a quarter (a tenth integrated 65 % more periods of the paper scenario, with the
/// same errors against exact stepping, docs/model.md §10c); the plunger, the current and
/// the vapour a quarter too. The chamber's liquid a quarter only where it is far from
/// running out ([`LIQUID_CLEARANCE`]), and not at all near it: the map has a kink there
/// the window may not have seen (the chamber running out of liquid changes its
/// vaporisation within two periods, model.md §10c).
pub const EXTRAPOLATION: [f64; INPUTS] = [0.25, 0.5, 0.25, 0.25, 0.25, 0.25, 0.5];
/// The chamber's liquid is extrapolated beyond the window's range only if the query's
/// liquid is at least this many window ranges of it above zero: a window that moves by a
/// quarter of its range per query cannot then reach the dry chamber's kink before checks
/// have followed it there (with `limit` periods between checks, the window spans `WINDOW`
/// checks; 4 ranges are 96 checks away). Near the kink the liquid is not extrapolated:
/// extrapolating its decrease past the window shifted the moment the chamber ran dry by a
/// period and cost 2e-4 of a two-thruster slew's total impulse (model.md §10c).
pub const LIQUID_CLEARANCE: f64 = 4.0;
/// How far beyond the window's points a query may lie at first, in leverage: the largest
/// leverage of the window's periods times this (leverage grows as the square of the
/// distance from the centre of the data, so 2 is 1.41 times the outermost period's
/// distance). Each channel's factor is a trust region that the out-of-sample checks move
/// between this and [`LEVERAGE_FACTOR_MAX`] (Conn, Gould & Toint, *Trust-Region Methods*,
/// SIAM 2000, ch. 6: the region grows where the model predicted the truth well and shrinks
/// where it did not).
pub const LEVERAGE_FACTOR: f64 = 2.0;
/// The largest leverage factor a channel's checks may earn (twice the outermost period's
/// distance). In closed loop the feedback ties the inputs to each other (the start current
/// follows the last duty, the chamber masses follow the duty history), so a window spans a
/// thin slab of the input space and the next period lies just off it: in the sensitivity
/// analysis's step responses the queries refused at a factor of 2 had a leverage of 2.3-11
/// times the window's largest (median 4.7). *Measured choice* (benches/python/
/// bench_sensitivity.py, docs/performance.md): with 4 the analysis's outputs stay within
/// the exact analysis's own error in its correlations; with 8 it took 14 % less time but moved
/// 22 printed correlations by up to 0.0069, five times the exact analysis's own 0.0013.
pub const LEVERAGE_FACTOR_MAX: f64 = 4.0;
/// The largest distance of the duty from the window's when the window holds one duty
/// (absolute): at the paper's duties (0.25-0.8, crack duty about 0.25) it moves a period's
/// impulse by at most `5e-5` of itself.
pub const DUTY_BOUND: f64 = 2e-6;
/// The largest change of duty from the channel's last period of the same regime for a
/// period to be taken from the fit: quicker changes are transients of the loops (a slew's
/// start, a thrust step), where the inputs leave the window's range faster than checks
/// follow. The attitude phase's chattering channels change their firing duty by about
/// 1e-3 from one firing period to the next.
pub const DUTY_STEP: f64 = 2e-3;
/// Likewise for the tank pressure, relative (the valve flow goes as the square root of the
/// pressure difference).
pub const PRESSURE_BOUND: f64 = 1e-5;
/// Likewise for each start component, in units of the integrator's error scale
/// `atol + rtol |s|`.
pub const START_BOUND: f64 = 30.0;
/// The largest relative change of a heater drive's held power (the `pi` drive) from the
/// window's newest period.
pub const HEATER_BOUND: f64 = 1e-5;
/// The accuracy fast stepping promises for the total impulse, relative (issue 13's
/// contract; tested against exact stepping on the scenarios of `tests/fast.rs`).
pub const CONTRACT_IMPULSE: f64 = 1e-4;
/// The one-period error of the impulse increment, relative, that the chain limit is
/// controlled to: half of the accuracy contract's `1e-4` of the total impulse.
pub const IMPULSE_BUDGET: f64 = 5e-5;
/// The floor of the impulse error's denominator, relative to the channel's largest impulse
/// in one integrated period so far (a period of nearly no impulse has no relative error to
/// speak of: what matters is the error against the run's impulse).
pub const IMPULSE_FLOOR: f64 = 1e-2;
/// The error of the chamber's liquid and vapour masses at the end of one period a fit may
/// make, relative to their values there. The chamber pressure follows the vapour mass, and
/// the valve's PI loop samples the thrust from it: a bias of the sampled thrust is a bias
/// of the delivered thrust of the same size, so the budget is that of the impulse
/// ([`IMPULSE_BUDGET`]) rather than the contract's 1 % of pressure.
pub const MASS_BUDGET: f64 = 2e-5;
/// The floor of the masses' error denominator, relative to the channel's largest mass
/// at a period end so far.
pub const MASS_FLOOR: f64 = 1e-3;
/// The error of the chip temperature over one period a fit may make, K (the contract's
/// 0.01 K with a margin of 100).
pub const CHIP_BUDGET_K: f64 = 1e-4;
/// The most periods of a channel taken from its fit in a row.
pub const MAX_CHAIN: u32 = 32;
/// The chain limit a channel starts with.
const FIRST_CHAIN: u32 = 1;
/// At most this many periods join a window without a refit (each of them predicted by the
/// fit within its budgets first).
const REFIT_EVERY: usize = 6;
/// Inputs of the period map: duty, tank pressure, the five start components.
const INPUTS: usize = 2 + CHANNEL_STRIDE;
/// The chamber liquid's index among the inputs.
const LIQUID_INPUT: usize = 2 + model::channel::LIQUID;
/// Features of the fit: 1, the inputs, the duty squared.
const FEATURES: usize = INPUTS + 2;
/// Regimes: duty 0, between 0 and 1, 1.
const REGIMES: usize = 3;
/// Ridge of the normal equations (of normalised features, whose diagonal is ~`WINDOW`):
/// keeps near-collinear inputs (the start vapour mass follows the duty history) solvable
/// without changing a well-posed fit beyond round-off.
const RIDGE: f64 = 1e-10;

/// What fast stepping did over a run (the summary's `fast`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FastSummary {
    /// Channel periods integrated.
    pub exact_channel_periods: u64,
    /// Channel periods taken from the fit.
    pub replayed_channel_periods: u64,
    /// Channel periods copied from an identical channel (both modes do this; bit-exact).
    pub shared_channel_periods: u64,
    /// Integrated periods that checked a fit (out of sample).
    pub checks: u64,
    /// The largest error of a checked fit's impulse increment, relative to the increment
    /// (or to `IMPULSE_FLOOR`, 1 %, of the channel's largest period impulse if that is more).
    pub max_impulse_error: f64,
    /// The largest error of a checked fit's chip temperature at the period end, K.
    pub max_chip_temperature_error_k: f64,
    /// Checks whose impulse error exceeded `IMPULSE_BUDGET` (5e-5).
    pub checks_over_impulse_budget: u64,
    /// The sum over the replayed periods of their impulse error, estimated from the checks
    /// (each check's error times the periods replayed before it, no cancellation), N s.
    pub estimated_impulse_error_n_s: f64,
    /// Whether that estimate is within `CONTRACT_IMPULSE` (1e-4) of the run's total impulse
    /// (the CLI and the Python module warn when it is not: [`Self::contract_warning`]).
    pub within_contract: bool,
    /// Checks that found an error over any budget (the impulse's, the chamber masses'
    /// `MASS_BUDGET`, the chip's `CHIP_BUDGET_K`, docs/model.md §10c): each halves the
    /// channel's limit.
    pub checks_over_budget: u64,
}

impl FastSummary {
    /// The warning for a run whose fit's estimated impulse error exceeds the contract
    /// (`None` when it is within it).
    #[must_use]
    pub fn contract_warning(&self, total_impulse_n_s: f64) -> Option<String> {
        (!self.within_contract).then(|| {
            format!(
                "fast stepping's estimated impulse error, {:.3e} N s, exceeds {CONTRACT_IMPULSE} of the \
                 total impulse {total_impulse_n_s:.6e} N s: run this scenario with exact stepping \
                 (integrator.stepping = \"exact\", or vlm run without --fast)",
                self.estimated_impulse_error_n_s
            )
        })
    }
}

/// One integrated period of one channel.
#[derive(Debug, Clone, Copy)]
struct Sample<const C: usize> {
    x: [f64; INPUTS],
    increment: SVector<f64, C>,
    events: u64,
}

/// The range of a full window's inputs, in which its fit may be queried.
#[derive(Debug, Clone, Copy)]
struct Span {
    center: [f64; INPUTS],
    half: [f64; INPUTS],
    /// Whether the input's spread exceeds its resolution (it is a feature of the fit).
    used: [bool; INPUTS],
    /// The bound of an input left out of the fit.
    bound: [f64; INPUTS],
    /// The number of plunger events of the window's periods (one regime of contacts).
    events: u64,
}

impl Span {
    /// Whether `x` lies within the span, widened by [`EXTRAPOLATION`] (the liquid's only
    /// [`LIQUID_CLEARANCE`] ranges from running out).
    fn contains(&self, x: &[f64; INPUTS]) -> bool {
        (0..INPUTS).all(|j| {
            let d = (x[j] - self.center[j]).abs();
            if !self.used[j] {
                return d <= self.bound[j];
            }
            let widen = if j == LIQUID_INPUT && x[j] < LIQUID_CLEARANCE * 2.0 * self.half[j] {
                0.0
            } else {
                EXTRAPOLATION[j]
            };
            d <= (1.0 + widen) * self.half[j]
        })
    }
}

/// The fit of one window.
#[derive(Debug, Clone, Copy)]
struct Fit<const C: usize> {
    span: Span,
    coef: SMatrix<f64, FEATURES, C>,
    /// The inverse of the normal equations' matrix: the leverage of a point `x` is
    /// `φ(x)ᵀ M φ(x)`.
    inverse: SMatrix<f64, FEATURES, FEATURES>,
    /// The largest leverage of the window's periods.
    max_leverage: f64,
}

/// One channel's integrated periods of one regime and their fit.
#[derive(Debug, Clone, Copy)]
struct Window<const C: usize> {
    samples: [Option<Sample<C>>; WINDOW],
    next: usize,
    fit: Option<Fit<C>>,
    /// Whether the fit must be made again before it is used (a period it had not
    /// predicted joined the window).
    stale: bool,
    /// Periods in the window that the fit was made without (each predicted by it within
    /// the budgets).
    unfitted: usize,
    /// Periods to wait before a window that gave no fit is fitted again.
    retry_in: usize,
    /// The newest sample's end mode and heater drive.
    mode: PlungerMode,
    heater: HeaterDrive,
    /// The duty of the channel's last period of this regime, integrated or not.
    last_duty: f64,
    /// The span of the window's periods (`None` until it is full, or when its periods
    /// differ in their contacts), kept as periods join.
    span: Option<Span>,
}

impl<const C: usize> Window<C> {
    const EMPTY: Self = Self {
        samples: [None; WINDOW],
        next: 0,
        fit: None,
        stale: false,
        unfitted: 0,
        retry_in: 0,
        mode: PlungerMode::Seated,
        heater: HeaterDrive::ConstantPower { power_w: 0.0 },
        last_duty: f64::NAN,
        span: None,
    };
}

fn regime(duty: f64) -> usize {
    if duty <= 0.0 {
        0
    } else if duty < 1.0 {
        1
    } else {
        2
    }
}

fn features<const C: usize>(fit: &Fit<C>, x: &[f64; INPUTS]) -> SVector<f64, FEATURES> {
    features_of(&fit.span.center, &fit.span.half, fit.span.used, x)
}

fn features_of(
    center: &[f64; INPUTS],
    half: &[f64; INPUTS],
    used: [bool; INPUTS],
    x: &[f64; INPUTS],
) -> SVector<f64, FEATURES> {
    let mut phi = SVector::<f64, FEATURES>::zeros();
    phi[0] = 1.0;
    for j in 0..INPUTS {
        if used[j] {
            phi[1 + j] = (x[j] - center[j]) / half[j];
        }
    }
    if used[0] {
        phi[FEATURES - 1] = phi[1] * phi[1];
    }
    phi
}

/// Per-channel windows and chain limits.
#[derive(Debug, Clone)]
pub(super) struct FastStepping<const C: usize> {
    windows: Box<PerChannel<[Window<C>; REGIMES]>>,
    /// Periods taken from the fit since the channel's last integrated one.
    chain: PerChannel<u32>,
    /// The channel's chain limit.
    limit: PerChannel<u32>,
    /// The channel's leverage factor (the trust region of its fits).
    leverage: PerChannel<f64>,
    /// `atol` of each start component.
    atol: [f64; CHANNEL_STRIDE],
    rtol: f64,
    /// Per channel, the largest impulse of one integrated period so far, N s.
    impulse_scale: PerChannel<f64>,
    /// Per channel, the largest chamber liquid and vapour masses at a period end so far, kg.
    mass_scale: PerChannel<[f64; 2]>,
    /// Per channel, whether its windows, chain, limit and leverage are as [`Self::forget`]
    /// left them (nothing has been recorded or replayed since), so that forgetting again
    /// changes nothing: a channel following its twin is forgotten every period, and its
    /// windows are kilobytes.
    forgotten: PerChannel<bool>,
    pub(super) summary: FastSummary,
}

impl<const C: usize> FastStepping<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    pub(super) fn new(rtol: f64, atol_scale: f64) -> Self {
        let mut atol = [0.0; CHANNEL_STRIDE];
        for (a, t) in atol.iter_mut().zip(channel_absolute_tolerance().iter()) {
            *a = t * atol_scale;
        }
        debug_assert!(C >= CH_STATES);
        Self {
            windows: Box::new([[Window::EMPTY; REGIMES]; MAX_THRUSTERS]),
            chain: [0; MAX_THRUSTERS],
            limit: [FIRST_CHAIN; MAX_THRUSTERS],
            leverage: [LEVERAGE_FACTOR; MAX_THRUSTERS],
            atol,
            rtol,
            impulse_scale: [0.0; MAX_THRUSTERS],
            mass_scale: [[0.0; 2]; MAX_THRUSTERS],
            forgotten: [true; MAX_THRUSTERS],
            summary: FastSummary::default(),
        }
    }

    /// A command starts a transient: every channel checks its fit after one period again,
    /// within the first trust region.
    pub(super) fn restart_chains(&mut self) {
        self.limit = [FIRST_CHAIN; MAX_THRUSTERS];
        self.leverage = [LEVERAGE_FACTOR; MAX_THRUSTERS];
    }

    /// Forgets channel `c`'s periods (its physics changed, or it stopped following a twin).
    pub(super) fn forget(&mut self, c: usize) {
        if self.forgotten[c] {
            return;
        }
        self.forgotten[c] = true;
        self.windows[c] = [Window::EMPTY; REGIMES];
        self.chain[c] = 0;
        self.limit[c] = FIRST_CHAIN;
        self.leverage[c] = LEVERAGE_FACTOR;
    }

    /// The inputs of a period.
    fn inputs(duty: f64, p_tank_pa: f64, start: &SVector<f64, C>) -> [f64; INPUTS] {
        let mut x = [0.0; INPUTS];
        x[0] = duty;
        x[1] = p_tank_pa;
        for k in 0..CHANNEL_STRIDE {
            x[2 + k] = start[k];
        }
        x
    }

    /// The resolution of input `j` at value `v`: spreads below it are noise, not signal.
    fn resolution(&self, j: usize, v: f64) -> f64 {
        match j {
            0 => DUTY_BOUND,
            1 => PRESSURE_BOUND * v.abs(),
            _ => START_BOUND * (self.atol[j - 2] + self.rtol * v.abs()),
        }
    }

    /// The fit's increment at `x` and the query's leverage relative to the window's largest,
    /// if `x` lies where the fit holds with leverage factor `leverage`.
    fn predict(
        &mut self,
        c: usize,
        x: &[f64; INPUTS],
        heater: &HeaterDrive,
        leverage: f64,
    ) -> Option<(SVector<f64, C>, PlungerMode, f64)> {
        // (A refit below changes the window.)
        self.forgotten[c] = false;
        let r = regime(x[0]);
        let w = &self.windows[c][r];
        // A duty in quick change is a transient of the loops: the map's inputs move faster
        // than the window follows them.
        let steady = (x[0] - w.last_duty).abs() <= DUTY_STEP;
        if !steady || !same_heater(heater, &w.heater) {
            return None;
        }
        // A fit is (re)made only for a query within the window's span: in a transient the
        // inputs leave the span one period after the other, and a fit of the window could
        // not be used (the span costs a pass over the window, a fit 40 times that).
        let refit_may_help =
            w.retry_in == 0 && (w.stale || w.unfitted > 0) && w.span.is_some_and(|s| s.contains(x));
        // Fitted when first needed after a period the fit had not predicted joined the
        // window (in a transient, periods join one after the other and none is asked for).
        if w.stale && refit_may_help {
            self.refresh(c, r);
        }
        let lookup = |w: &Window<C>| {
            w.fit.as_ref().and_then(|fit| Self::query(fit, x, leverage)).map(|(inc, h)| (inc, w.mode, h))
        };
        let found = lookup(&self.windows[c][r]);
        if found.is_none() && self.windows[c][r].unfitted > 0 && refit_may_help {
            // The fit leaves out the newest periods: fitted with them, it may cover `x`.
            self.refresh(c, r);
            return lookup(&self.windows[c][r]);
        }
        found
    }

    fn refresh(&mut self, c: usize, r: usize) {
        let fit = self.refit(c, &self.windows[c][r]);
        let w = &mut self.windows[c][r];
        // A window that gives no fit is tried again only after REFIT_EVERY more periods
        // (it fails for a reason a single period rarely removes: mixed contact regimes, a
        // transient inside it).
        w.retry_in = if fit.is_none() { REFIT_EVERY } else { 0 };
        w.fit = fit;
        w.stale = false;
        w.unfitted = 0;
    }

    /// The fit's increment at `x` and its leverage relative to the window's largest, if `x`
    /// lies where the fit holds with leverage factor `leverage`.
    fn query(fit: &Fit<C>, x: &[f64; INPUTS], leverage: f64) -> Option<(SVector<f64, C>, f64)> {
        if !fit.span.contains(x) {
            return None;
        }
        // No hidden extrapolation: the query's leverage at most `leverage` times the
        // window's largest.
        let phi = features(fit, x);
        let ratio = (phi.transpose() * fit.inverse * phi)[0] / fit.max_leverage;
        if ratio > leverage {
            return None;
        }
        Some((fit.coef.transpose() * phi, ratio))
    }

    /// The span of window `w`'s periods: `None` unless it is full and of one regime of
    /// contacts.
    fn span_of(&self, w: &Window<C>) -> Option<Span> {
        let mut events = None;
        let mut lo = [f64::INFINITY; INPUTS];
        let mut hi = [f64::NEG_INFINITY; INPUTS];
        for s in &w.samples {
            let s = s.as_ref()?;
            if *events.get_or_insert(s.events) != s.events {
                return None;
            }
            for j in 0..INPUTS {
                lo[j] = lo[j].min(s.x[j]);
                hi[j] = hi[j].max(s.x[j]);
            }
        }
        let mut span = Span {
            center: [0.0; INPUTS],
            half: [0.0; INPUTS],
            used: [false; INPUTS],
            bound: [0.0; INPUTS],
            events: events?,
        };
        for j in 0..INPUTS {
            span.center[j] = 0.5 * (lo[j] + hi[j]);
            span.half[j] = 0.5 * (hi[j] - lo[j]);
            let res = self.resolution(j, span.center[j]);
            span.used[j] = 2.0 * span.half[j] > res;
            span.bound[j] = res;
        }
        Some(span)
    }

    /// Refits window `w` of channel `c`: `None` unless it is full and of one regime of
    /// contacts.
    fn refit(&self, c: usize, w: &Window<C>) -> Option<Fit<C>> {
        let span = w.span?;
        let Span { center, half, used, .. } = span;
        let mut a = SMatrix::<f64, FEATURES, FEATURES>::zeros();
        let mut b = SMatrix::<f64, FEATURES, C>::zeros();
        for s in w.samples.iter().flatten() {
            let phi = features_of(&center, &half, used, &s.x);
            a += phi * phi.transpose();
            b += phi * s.increment.transpose();
        }
        // Features left out have a zero column: a unit diagonal gives them a zero coefficient.
        for k in 0..FEATURES {
            let active = k == 0 || (k <= INPUTS && used[k - 1]) || (k == FEATURES - 1 && used[0]);
            if active {
                a[(k, k)] += RIDGE * WINDOW as f64;
            } else {
                a[(k, k)] = 1.0;
            }
        }
        let chol = a.cholesky()?;
        let coef = chol.solve(&b);
        let inverse = chol.inverse();
        if !coef.iter().chain(inverse.iter()).all(|v| v.is_finite()) {
            return None;
        }
        let mut fit = Fit { span, coef, inverse, max_leverage: 0.0 };
        // The fit must predict each of its periods from the others: the leave-one-out
        // residual `r_i / (1 - h_i)` of least squares (h_i the period's leverage; Cook &
        // Weisberg, *Residuals and Influence in Regression*, 1982, §2.2) within the budgets,
        // so a window across a transient, or one where the map is not quadratic in the
        // duty, is not used.
        for s in w.samples.iter().flatten() {
            let phi = features(&fit, &s.x);
            let h = (phi.transpose() * fit.inverse * phi)[0];
            let leverage_below_one = h < 1.0;
            if !leverage_below_one {
                return None;
            }
            fit.max_leverage = fit.max_leverage.max(h);
            let fitted = fit.coef.transpose() * phi;
            let loo = s.increment + (fitted - s.increment) / (1.0 - h);
            if !self.within_budget(c, &s.x, &loo, &s.increment) {
                return None;
            }
        }
        Some(fit)
    }

    /// Whether `predicted` is within the budgets of `increment` for channel `c`: the
    /// impulse to [`IMPULSE_BUDGET`] (relative, with its floor), the chamber's vapour and
    /// liquid to [`MASS_BUDGET`] of their end values (the chamber pressure, the contract's
    /// 1 %, with a margin of 20), the chip temperature to [`CHIP_BUDGET_K`].
    fn within_budget(
        &self,
        c: usize,
        x: &[f64; INPUTS],
        predicted: &SVector<f64, C>,
        increment: &SVector<f64, C>,
    ) -> bool {
        let di = increment[ch::IMPULSE];
        let e_imp = (predicted[ch::IMPULSE] - di).abs()
            / di.abs().max(IMPULSE_FLOOR * self.impulse_scale[c]).max(f64::MIN_POSITIVE);
        let chip = model::channel::CHIP_TEMPERATURE;
        e_imp <= IMPULSE_BUDGET
            && (predicted[chip] - increment[chip]).abs() <= CHIP_BUDGET_K
            && [model::channel::LIQUID, model::channel::VAPOUR].iter().all(|&k| {
                let end = (x[2 + k] + increment[k]).abs();
                let scale = end.max(MASS_FLOOR * self.mass_scale[c][k - model::channel::LIQUID]);
                (predicted[k] - increment[k]).abs() <= MASS_BUDGET * scale + self.atol[k]
            })
    }

    /// Records channel `c`'s integrated period, after checking the fit against it.
    #[allow(clippy::too_many_arguments)]
    fn record(
        &mut self,
        c: usize,
        start: &SVector<f64, C>,
        end: &SVector<f64, C>,
        duty: f64,
        p_tank_pa: f64,
        heater: HeaterDrive,
        mode: PlungerMode,
        events: u64,
    ) {
        self.summary.exact_channel_periods += 1;
        self.forgotten[c] = false;
        let x = Self::inputs(duty, p_tank_pa, start);
        let increment = end - start;
        let di = increment[ch::IMPULSE];
        self.impulse_scale[c] = self.impulse_scale[c].max(di.abs());
        for (m, k) in self.mass_scale[c].iter_mut().zip([model::channel::LIQUID, model::channel::VAPOUR]) {
            *m = m.max(end[k].abs());
        }
        let mut passed = false;
        // The check evaluates the fit up to the largest trust region, so that it can
        // widen the channel's: a check beyond the channel's factor measures the error
        // where the fit would be used next.
        if let Some((predicted, _, ratio)) = self.predict(c, &x, &heater, LEVERAGE_FACTOR_MAX) {
            let e_imp = (predicted[ch::IMPULSE] - di).abs()
                / di.abs().max(IMPULSE_FLOOR * self.impulse_scale[c]).max(f64::MIN_POSITIVE);
            let t = model::channel::CHIP_TEMPERATURE;
            let e_chip = (predicted[t] - increment[t]).abs();
            let s = &mut self.summary;
            // Each replayed period since the last integrated one is taken to have erred as
            // much as this one, without cancellation: an upper estimate of their sum.
            s.estimated_impulse_error_n_s += (predicted[ch::IMPULSE] - di).abs() * f64::from(self.chain[c]);
            s.checks += 1;
            s.max_impulse_error = s.max_impulse_error.max(e_imp);
            s.max_chip_temperature_error_k = s.max_chip_temperature_error_k.max(e_chip);
            if e_imp > IMPULSE_BUDGET {
                s.checks_over_impulse_budget += 1;
            }
            if self.within_budget(c, &x, &predicted, &increment) {
                passed = ratio <= self.leverage[c];
                if e_imp < 0.25 * IMPULSE_BUDGET {
                    self.limit[c] = (self.limit[c] * 2).min(MAX_CHAIN);
                    // A check near the edge of the trust region (or beyond it) that the
                    // fit passes with the same margin widens the region.
                    if ratio > 0.5 * self.leverage[c] {
                        self.leverage[c] = (2.0 * self.leverage[c]).min(LEVERAGE_FACTOR_MAX);
                    }
                }
            } else {
                self.summary.checks_over_budget += 1;
                self.limit[c] = (self.limit[c] / 2).max(1);
                self.leverage[c] = LEVERAGE_FACTOR;
            }
        }
        self.chain[c] = 0;
        let r = regime(duty);
        let w = &mut self.windows[c][r];
        w.samples[w.next] = Some(Sample { x, increment, events });
        w.next = (w.next + 1) % WINDOW;
        let span = self.span_of(&self.windows[c][r]);
        let w = &mut self.windows[c][r];
        w.span = span;
        w.mode = mode;
        w.heater = heater;
        w.last_duty = duty;
        w.retry_in = w.retry_in.saturating_sub(1);
        // A period the fit predicted within its budgets leaves it as good as it was: it is
        // refitted with the newest periods only every [`REFIT_EVERY`] of them (or when a
        // query falls outside it).
        if passed && w.fit.is_some_and(|f| f.span.events == events) && w.unfitted + 1 < REFIT_EVERY {
            w.unfitted += 1;
        } else {
            w.stale = true;
            w.fit = None;
        }
    }
}

/// Equal drives, or held powers within [`HEATER_BOUND`].
fn same_heater(a: &HeaterDrive, b: &HeaterDrive) -> bool {
    match (a, b) {
        (
            HeaterDrive::LimitedPower { power_w: pa, supply_voltage_v: va },
            HeaterDrive::LimitedPower { power_w: pb, supply_voltage_v: vb },
        ) => va == vb && (pa - pb).abs() <= HEATER_BOUND * pb.abs(),
        _ => a == b,
    }
}

impl<const C: usize> Engine<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    /// Takes channel `c`'s period from its fit if fast stepping allows it; returns whether
    /// it did.
    pub(super) fn try_replay(&mut self, c: usize, yc: &mut SVector<f64, C>, p_tank_pa: f64) -> bool {
        if !self.replay_this_period {
            return false;
        }
        let Some(fast) = self.fast.as_mut() else { return false };
        if fast.chain[c] >= fast.limit[c] {
            return false;
        }
        let heater = self.model.channel(c).heater;
        let x = FastStepping::<C>::inputs(self.channels[c].duty, p_tank_pa, yc);
        let Some((increment, mode, _)) = fast.predict(c, &x, &heater, fast.leverage[c]) else { return false };
        let (pos, l, v) = (model::channel::POSITION, model::channel::LIQUID, model::channel::VAPOUR);
        let stroke = self.model.channel(c).valve.params().stroke_m;
        let atol = fast.atol;
        let end = |k: usize| yc[k] + increment[k];
        // A period that would take the state out of its domain, or the chamber's liquid to
        // within one period's change of running out (a kink of the chamber model, (16)-(18),
        // inside the period, which the window has not seen), is integrated.
        let leaves = end(pos) < -atol[pos]
            || end(pos) > stroke + atol[pos]
            || end(v) < -atol[v]
            || end(l) < -atol[l]
            || (yc[l] > atol[l] && end(l) < increment[l].abs());
        if leaves {
            return false;
        }
        let before = (yc[l], yc[v]);
        *yc += increment;
        yc[pos] = yc[pos].clamp(0.0, stroke);
        yc[l] = yc[l].max(0.0);
        yc[v] = yc[v].max(0.0);
        // Mass is conserved exactly, not to the fit's accuracy: the channel draws from the
        // tank what its chamber gained and its nozzle expelled.
        yc[ch::DRAWN] = (yc[l] - before.0) + (yc[v] - before.1) + increment[ch::EXPELLED];
        if C > CH_STATES {
            // Energy too: the heater supplies what the chip stored, lost and gave the
            // propellant (the balance of docs/model.md §4c, exact to round-off as when
            // integrated).
            let capacity = super::heat_capacity_j_k(self.model.channel(c));
            let t = model::channel::CHIP_TEMPERATURE;
            yc[ch::HEATER_ENERGY] = yc[ch::HEATER_ENERGY] - increment[ch::HEATER_ENERGY]
                + capacity * increment[t]
                + increment[ch::LOSS_ENERGY]
                + increment[ch::PROPELLANT_ENERGY];
        }
        self.channels[c].mode = mode;
        fast.forgotten[c] = false;
        fast.windows[c][regime(x[0])].last_duty = x[0];
        fast.chain[c] += 1;
        fast.summary.replayed_channel_periods += 1;
        true
    }

    /// Keeps channel `c`'s integrated period (fast stepping only).
    pub(super) fn record_exact(
        &mut self,
        c: usize,
        start: &SVector<f64, C>,
        end: &SVector<f64, C>,
        p_tank_pa: f64,
        events: u64,
    ) {
        let (duty, heater, mode) =
            (self.channels[c].duty, self.model.channel(c).heater, self.channels[c].mode);
        if let Some(fast) = self.fast.as_mut() {
            fast.record(c, start, end, duty, p_tank_pa, heater, mode, events);
        }
    }

    /// The summary's `fast` (fast stepping only).
    pub(super) fn fast_summary(&self, total_impulse_n_s: f64) -> Option<FastSummary> {
        self.fast.as_ref().map(|f| FastSummary {
            shared_channel_periods: self.shared_channel_periods,
            within_contract: f.summary.estimated_impulse_error_n_s
                <= CONTRACT_IMPULSE * total_impulse_n_s.abs(),
            ..f.summary
        })
    }
}
