//! The thruster datasheet (docs/model.md §13): what a GNC engineer asks the propulsion team
//! for, computed from the physics of one channel (valve, chamber, nozzle, heater) of a
//! scenario at constant tank pressures.
//!
//! - single pulses: impulse bit, propellant, valve lift-off and reseat against on-time;
//! - the minimum on-time (the shortest command that lifts the plunger) and the minimum
//!   impulse bit;
//! - the step response (command held on until steady, then off): steady thrust and specific
//!   impulse, valve opening and closing delays, thrust rise and fall times (10-90 %), and the
//!   normalised build-up and tail-off profiles;
//! - steady thrust, mass flow and specific impulse against PWM duty.
//!
//! Every run starts from the scenario's initial channel state (valve shut without current,
//! chamber dry and evacuated, chip at `initial.chip_temperature_k`) and holds the tank
//! pressure constant (a pulse draws micrograms from a tank of grams). Pure computation: the
//! file formats are the CLI's and the Python module's.

mod runner;

use nalgebra::{Const, DimMin};
use serde::Serialize;
use thiserror::Error;

use crate::control::HeaterDrive;
use crate::integrators::IntegrationError;
use crate::scenario::Scenario;
use crate::system::Channel;
use crate::system::model::{CH_STATES, CH_STATES_ENERGY, ch, channel};
use crate::tank::Tank;
use crate::thruster::Thruster;
use crate::validate::ParameterError;
use crate::valve::Valve;
use runner::{Runner, RunnerSettings};

/// Standard gravity in (7), m/s^2.
pub const G0_M_S2: f64 = 9.806_65;

/// What to compute, and how finely.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DatasheetOptions {
    /// Which of the scenario's thrusters (index into `thrusters`).
    pub thruster: usize,
    /// Tank pressures, Pa, each within [`tank_pressure_range_pa`] of the scenario's tank;
    /// empty: [`default_tank_pressures_pa`].
    pub tank_pressures_pa: Vec<f64>,
    /// Single-pulse on-times, s (each in (0, 10 s]).
    pub on_times_s: Vec<f64>,
    /// PWM duties of the steady-thrust sweep (each in (0, 1]).
    pub duties: Vec<f64>,
    /// The impulse of a pulse is integrated until, after the plunger has reseated, the
    /// thrust is below this fraction of the pulse's peak thrust.
    pub tail_fraction: f64,
    /// Most simulated time after the command ends, s (a longer tail is an error).
    pub max_tail_s: f64,
    /// Most simulated time the step response holds the valve on before calling the thrust
    /// steady, s.
    pub max_hold_s: f64,
    /// Most simulated time per duty of the sweep, s.
    pub max_duty_time_s: f64,
    /// Relative steadiness required of the step response's thrust and of each duty's mean
    /// thrust (the change over the last averaging window, with its extrapolated remainder).
    pub steady_tolerance: f64,
    /// The minimum impulse bit is the impulse at the minimum on-time plus this margin, s
    /// (docs/model.md §13: the impulse goes to 0 continuously at the minimum on-time).
    pub mib_margin_s: f64,
    /// Relative tolerance of the integration (DOPRI5 with located events).
    pub rtol: f64,
    /// Largest step, s (also bounds the time resolution of the recorded thrust).
    pub max_step_s: f64,
}

impl DatasheetOptions {
    /// The full datasheet: 49 on-times from 0.1 ms to 100 ms (log-spaced, 16 per decade),
    /// duties 0.05 to 1 in steps of 0.05 with 0.02 and 0.03 added, the default tank
    /// pressures.
    pub fn full() -> Self {
        let on_times_s = (0..49).map(|k| 1e-4 * 10f64.powf(3.0 * f64::from(k) / 48.0)).collect();
        let mut duties = vec![0.02, 0.03];
        duties.extend((1..=20).map(|k| 0.05 * f64::from(k)));
        Self {
            thruster: 0,
            tank_pressures_pa: Vec::new(),
            on_times_s,
            duties,
            tail_fraction: 1e-4,
            max_tail_s: 20.0,
            max_hold_s: 5.0,
            max_duty_time_s: 30.0,
            steady_tolerance: 1e-4,
            mib_margin_s: 1e-4,
            rtol: 1e-8,
            max_step_s: 1e-3,
        }
    }

    fn validate(&self, scenario: &Scenario) -> Result<(), ParameterError> {
        let n = scenario.thrusters.len();
        if self.thruster >= n {
            return Err(ParameterError::new(
                "thruster",
                self.thruster.to_string(),
                format!("an index of the scenario's thrusters, 0 to {}", n - 1),
            ));
        }
        let (lo, hi) = tank_pressure_range_pa(scenario);
        for (i, p) in self.tank_pressures_pa.iter().enumerate() {
            check_tank_pressure(&format!("tank_pressures_pa[{i}]"), *p, lo, hi)?;
        }
        if self.on_times_s.is_empty() {
            return Err(ParameterError::new("on_times_s", "[]", "at least one on-time"));
        }
        for (i, t) in self.on_times_s.iter().enumerate() {
            crate::validate::in_range("", &format!("on_times_s[{i}]"), *t, 1e-7, 10.0)?;
        }
        for (i, d) in self.duties.iter().enumerate() {
            if !(*d > 0.0 && *d <= 1.0) {
                return Err(ParameterError::new(format!("duties[{i}]"), d.to_string(), "a duty in (0, 1]"));
            }
        }
        crate::validate::in_range("", "tail_fraction", self.tail_fraction, 1e-9, 0.5)?;
        crate::validate::in_range("", "max_tail_s", self.max_tail_s, 1e-3, 1e3)?;
        crate::validate::in_range("", "max_hold_s", self.max_hold_s, 1e-2, 1e3)?;
        crate::validate::in_range("", "max_duty_time_s", self.max_duty_time_s, 1e-2, 1e4)?;
        crate::validate::in_range("", "steady_tolerance", self.steady_tolerance, 1e-9, 0.1)?;
        crate::validate::in_range("", "mib_margin_s", self.mib_margin_s, 0.0, 1.0)?;
        crate::validate::in_range("", "rtol", self.rtol, 1e-12, 1e-3)?;
        crate::validate::in_range("", "max_step_s", self.max_step_s, 1e-7, 1.0)?;
        Ok(())
    }
}

/// The tank pressures the scenario's tank passes through, Pa: from its initial pressure
/// down to the pressure with all of its propellant used (eq. (36)).
pub fn tank_pressure_range_pa(scenario: &Scenario) -> (f64, f64) {
    let tank = Tank::new_unchecked(scenario.tank);
    (tank.pressure_pa(0.0), tank.pressure_pa(scenario.tank.initial_propellant_kg))
}

fn check_tank_pressure(field: &str, p: f64, lo: f64, hi: f64) -> Result<(), ParameterError> {
    // A relative slack of 1e-12 for pressures computed from the same closed form.
    if p.is_finite() && p >= lo * (1.0 - 1e-12) && p <= hi * (1.0 + 1e-12) {
        Ok(())
    } else {
        Err(ParameterError::new(
            field,
            p.to_string(),
            format!("a pressure the scenario's tank passes through, {lo:.0} to {hi:.0} Pa (empty to full)"),
        ))
    }
}

/// The default tank pressures: the scenario tank's at its initial fill, with half of its
/// propellant used, and with 90 % used (near depletion), Pa (eq. (36)).
pub fn default_tank_pressures_pa(scenario: &Scenario) -> Vec<f64> {
    let tank = Tank::new_unchecked(scenario.tank);
    let m0 = scenario.tank.initial_propellant_kg;
    [1.0, 0.5, 0.1].iter().map(|f| tank.pressure_pa(f * m0)).collect()
}

/// A failure of the characterisation.
#[derive(Debug, Clone, Error)]
pub enum CharacterizeError {
    /// A bad scenario or option.
    #[error("{0}")]
    Parameter(#[from] ParameterError),
    /// A numerical failure, with what was being computed.
    #[error("{what}: {source}")]
    Integration {
        /// What was being computed.
        what: String,
        /// The integrator's error.
        source: IntegrationError,
    },
    /// A pulse's tail-off did not end within `max_tail_s`.
    #[error(
        "{what}: the thrust had not decayed below the tail fraction {max_tail_s} s after the command ended"
    )]
    TailTooLong {
        /// What was being computed.
        what: String,
        /// The limit, s.
        max_tail_s: f64,
    },
}

/// One single pulse.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pulse {
    /// Command on-time, s.
    pub on_time_s: f64,
    /// Impulse bit: the integral of the thrust from the command's start to the end of the
    /// tail-off, N s.
    pub impulse_n_s: f64,
    /// Propellant through the nozzle over the same interval, kg.
    pub expelled_kg: f64,
    /// Propellant drawn from the tank, kg.
    pub drawn_kg: f64,
    /// Propellant still in the chamber at the end of the tail-off, kg.
    pub residual_kg: f64,
    /// Mean specific impulse of the pulse, `impulse / (expelled g0)`, s (NaN if nothing flowed).
    pub specific_impulse_s: f64,
    /// Peak thrust, N.
    pub peak_thrust_n: f64,
    /// Plunger lift-off after the command's start, s (NaN: the valve did not open).
    pub lift_off_s: f64,
    /// Plunger back on its seat after the command's start, s (NaN: it did not open).
    pub reseated_s: f64,
    /// End of the tail-off, s.
    pub end_s: f64,
}

/// The response to the command held on until the thrust is steady, then off.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepResponse {
    /// When the command ended (the hold), s.
    pub off_at_s: f64,
    /// Whether the thrust met `steady_tolerance` before `max_hold_s`.
    pub settled: bool,
    /// Steady thrust (duty 1), N.
    pub steady_thrust_n: f64,
    /// Nozzle mass flow there, kg/s.
    pub steady_mass_flow_kg_s: f64,
    /// Valve flow there, kg/s.
    pub steady_valve_flow_kg_s: f64,
    /// Steady specific impulse `F / (m3 g0)`, s.
    pub steady_specific_impulse_s: f64,
    /// Chamber pressure there, Pa.
    pub steady_chamber_pressure_pa: f64,
    /// Chamber liquid there, kg.
    pub steady_chamber_liquid_kg: f64,
    /// Opening delay: command on to plunger lift-off, s.
    pub opening_delay_s: f64,
    /// Command on to 10 % of the steady thrust, s.
    pub thrust_delay_s: f64,
    /// Rise time, 10 % to 90 % of the steady thrust, s.
    pub rise_time_s: f64,
    /// Closing delay: command off to plunger reseat, s.
    pub closing_delay_s: f64,
    /// Command off to 90 % of the steady thrust, s.
    pub thrust_off_delay_s: f64,
    /// Fall time, 90 % to 10 % of the steady thrust, s.
    pub fall_time_s: f64,
    /// Thrust after the command's start, `(t, F)`, up to the command's end: the build-up.
    pub build_up: Vec<(f64, f64)>,
    /// Thrust after the command's end, `(t - off_at_s, F)`: the tail-off.
    pub tail_off: Vec<(f64, f64)>,
}

/// One duty of the steady-thrust sweep (periodic steady state at the PWM frequency).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DutyPoint {
    /// PWM duty.
    pub duty: f64,
    /// Mean thrust over the last averaging window, N.
    pub thrust_n: f64,
    /// Mean nozzle mass flow, kg/s.
    pub mass_flow_kg_s: f64,
    /// Mean valve flow, kg/s.
    pub valve_flow_kg_s: f64,
    /// `thrust / (mass flow g0)`, s (NaN when nothing flows).
    pub specific_impulse_s: f64,
    /// Whether the mean thrust met `steady_tolerance` within `max_duty_time_s`.
    pub settled: bool,
    /// Simulated time, s.
    pub time_s: f64,
}

/// The datasheet at one tank pressure.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AtPressure {
    /// Tank pressure, Pa.
    pub tank_pressure_pa: f64,
    /// Single pulses, in the order of the on-times.
    pub pulses: Vec<Pulse>,
    /// The shortest command on-time that lifts the plunger off its seat, s (NaN: none up to
    /// 20 coil time constants, the current's full value).
    pub minimum_on_time_s: f64,
    /// The pulse at `minimum_on_time_s + mib_margin_s`.
    pub minimum_impulse_bit: Pulse,
    /// The step response.
    pub step: StepResponse,
    /// The duty sweep.
    pub duty: Vec<DutyPoint>,
}

/// The datasheet.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Datasheet {
    /// The scenario's name.
    pub scenario: String,
    /// The options it was computed with (tank pressures filled in).
    pub options: DatasheetOptions,
    /// PWM frequency of the duty sweep, Hz.
    pub pwm_frequency_hz: f64,
    /// Coil supply voltage, V.
    pub supply_voltage_v: f64,
    /// Chip temperature at the start of every run, K.
    pub chip_temperature_k: f64,
    /// One entry per tank pressure.
    pub pressures: Vec<AtPressure>,
}

/// The characterised channel, its start temperature and the integration settings.
struct Setup {
    chan: Channel,
    chip_temperature_k: f64,
    settings: RunnerSettings,
    supply_v: f64,
    f_pwm_hz: f64,
}

fn setup(scenario: &Scenario, opts: &DatasheetOptions) -> Result<Setup, CharacterizeError> {
    scenario.validate()?;
    opts.validate(scenario)?;
    let r = scenario.resolved_thrusters()?.swap_remove(opts.thruster);
    // A sampled PI heater has no run loop here to sample it: its set point is held by the
    // set-point law from the same supply (docs/model.md §13).
    let heater = match r.heater_drive {
        HeaterDrive::Pi { temperature_k, kp_w_k, supply_voltage_v, .. } => {
            HeaterDrive::SupplyLimited { temperature_k, gain_w_k: kp_w_k, supply_voltage_v }
        }
        h => h,
    };
    let chan = Channel::new(Valve::new_unchecked(r.valve), Thruster::new_unchecked(r.thruster), heater);
    Ok(Setup {
        supply_v: r.valve.supply_voltage_v,
        f_pwm_hz: scenario.valve.pwm_frequency_hz,
        chan,
        chip_temperature_k: scenario.initial.chip_temperature_k,
        settings: RunnerSettings {
            rtol: opts.rtol,
            atol_scale: scenario.integrator.atol_scale,
            max_step_s: opts.max_step_s,
        },
    })
}

/// The datasheet of thruster `opts.thruster` of `scenario`.
///
/// # Errors
///
/// [`CharacterizeError::Parameter`] for a bad scenario or option (naming it),
/// [`CharacterizeError::Integration`] or [`CharacterizeError::TailTooLong`] on a numerical
/// failure, naming the run.
pub fn characterize(scenario: &Scenario, opts: &DatasheetOptions) -> Result<Datasheet, CharacterizeError> {
    let s = setup(scenario, opts)?;
    let mut opts = opts.clone();
    if opts.tank_pressures_pa.is_empty() {
        opts.tank_pressures_pa = default_tank_pressures_pa(scenario);
    }
    let pressures = opts
        .tank_pressures_pa
        .iter()
        .map(|&p| {
            if s.chan.energy.is_some() {
                at_pressure::<CH_STATES_ENERGY>(&s, &opts, p)
            } else {
                at_pressure::<CH_STATES>(&s, &opts, p)
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Datasheet {
        scenario: scenario.name.clone(),
        pwm_frequency_hz: s.f_pwm_hz,
        supply_voltage_v: s.supply_v,
        chip_temperature_k: s.chip_temperature_k,
        options: opts,
        pressures,
    })
}

/// One single pulse of `on_time_s` at tank pressure `p_t` (public for tests and the
/// Basilisk comparison's reference).
///
/// # Errors
///
/// As [`characterize`].
pub fn single_pulse(
    scenario: &Scenario,
    opts: &DatasheetOptions,
    p_tank_pa: f64,
    on_time_s: f64,
) -> Result<Pulse, CharacterizeError> {
    let s = setup(scenario, opts)?;
    crate::validate::in_range("", "on_time_s", on_time_s, 1e-7, 10.0)?;
    let (lo, hi) = tank_pressure_range_pa(scenario);
    check_tank_pressure("tank_pressure_pa", p_tank_pa, lo, hi)?;
    if s.chan.energy.is_some() {
        pulse::<CH_STATES_ENERGY>(&s, opts, p_tank_pa, on_time_s)
    } else {
        pulse::<CH_STATES>(&s, opts, p_tank_pa, on_time_s)
    }
}

fn at_pressure<const C: usize>(
    s: &Setup,
    opts: &DatasheetOptions,
    p: f64,
) -> Result<AtPressure, CharacterizeError>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    let pulses = opts.on_times_s.iter().map(|&t| pulse::<C>(s, opts, p, t)).collect::<Result<Vec<_>, _>>()?;
    let minimum_on_time_s = minimum_on_time::<C>(s, p)?;
    // A valve that 20 coil time constants at full current cannot open (a preload above the
    // magnetic force) has no minimum on-time: NaN, and a minimum impulse bit of NaN.
    let minimum_impulse_bit = if minimum_on_time_s.is_finite() {
        pulse::<C>(s, opts, p, minimum_on_time_s + opts.mib_margin_s)?
    } else {
        Pulse {
            on_time_s: f64::NAN,
            impulse_n_s: f64::NAN,
            expelled_kg: f64::NAN,
            drawn_kg: f64::NAN,
            residual_kg: f64::NAN,
            specific_impulse_s: f64::NAN,
            peak_thrust_n: f64::NAN,
            lift_off_s: f64::NAN,
            reseated_s: f64::NAN,
            end_s: f64::NAN,
        }
    };
    let step = step_response::<C>(s, opts, p)?;
    let duty = opts.duties.iter().map(|&d| duty_point::<C>(s, opts, p, d)).collect::<Result<Vec<_>, _>>()?;
    Ok(AtPressure { tank_pressure_pa: p, pulses, minimum_on_time_s, minimum_impulse_bit, step, duty })
}

fn integration(what: impl Fn() -> String) -> impl Fn(IntegrationError) -> CharacterizeError {
    move |source| CharacterizeError::Integration { what: what(), source }
}

/// Runs the tail-off after the command ended at `t_off` until the plunger is seated and the
/// thrust is below `tail_fraction` of `peak_n` (while liquid boils off, the thrust stays up).
fn tail<const C: usize>(
    r: &mut Runner<'_, C>,
    opts: &DatasheetOptions,
    t_off: f64,
    peak_n: f64,
    what: &dyn Fn() -> String,
) -> Result<(), CharacterizeError>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    let mut dt = 1e-3;
    loop {
        let te = r.t + dt;
        r.advance(te, 0.0).map_err(integration(what))?;
        let f = r.thrust_n(&r.y, 0.0);
        if r.seated() && f <= opts.tail_fraction * peak_n {
            return Ok(());
        }
        if r.t - t_off > opts.max_tail_s {
            return Err(CharacterizeError::TailTooLong { what: what(), max_tail_s: opts.max_tail_s });
        }
        dt = (dt * 1.5).min(0.05);
    }
}

fn pulse<const C: usize>(
    s: &Setup,
    opts: &DatasheetOptions,
    p: f64,
    on_time_s: f64,
) -> Result<Pulse, CharacterizeError>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    let what = || format!("single pulse of {on_time_s} s at a tank pressure of {p} Pa");
    let mut r = Runner::<C>::new(&s.chan, p, s.chip_temperature_k, s.settings);
    r.advance(on_time_s, s.supply_v).map_err(integration(what))?;
    let opened = r.lift_off_s.is_some() || !r.seated();
    if opened {
        // The peak so far bounds the tail's criterion from below; the thrust can still
        // rise after the command ends (the plunger keeps opening while the current decays).
        let peak = r.trace.iter().map(|x| x.1).fold(0.0, f64::max);
        tail(&mut r, opts, on_time_s, peak.max(f64::MIN_POSITIVE), &what)?;
    } else {
        // The plunger never left its seat under the command; the current decays with
        // L/R after it: integrate 20 time constants to see that it stays shut.
        let vp = s.chan.valve.params();
        let (l, _) = s.chan.valve.inductance_h(0.0);
        r.advance(on_time_s + 20.0 * l / vp.coil_resistance_ohm, 0.0).map_err(integration(what))?;
        if r.lift_off_s.is_some() {
            let peak = r.trace.iter().map(|x| x.1).fold(0.0, f64::max);
            tail(&mut r, opts, on_time_s, peak.max(f64::MIN_POSITIVE), &what)?;
        }
    }
    let peak = r.trace.iter().map(|x| x.1).fold(0.0, f64::max);
    let impulse = r.y[ch::IMPULSE];
    let expelled = r.y[ch::EXPELLED];
    Ok(Pulse {
        on_time_s,
        impulse_n_s: impulse,
        expelled_kg: expelled,
        drawn_kg: r.y[ch::DRAWN],
        residual_kg: r.y[channel::LIQUID] + r.y[channel::VAPOUR],
        specific_impulse_s: if expelled > 0.0 { impulse / (expelled * G0_M_S2) } else { f64::NAN },
        peak_thrust_n: peak,
        lift_off_s: r.lift_off_s.unwrap_or(f64::NAN),
        reseated_s: if r.lift_off_s.is_some() { r.reseated_s.unwrap_or(f64::NAN) } else { f64::NAN },
        end_s: r.t,
    })
}

/// The shortest on-time that lifts the plunger: bisection on whether a pulse of that
/// on-time lifts it (the magnetic force grows monotonically with the on-time while the
/// current rises), to 1e-9 s.
fn minimum_on_time<const C: usize>(s: &Setup, p: f64) -> Result<f64, CharacterizeError>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    let vp = s.chan.valve.params();
    let (l, _) = s.chan.valve.inductance_h(0.0);
    let tau = l / vp.coil_resistance_ohm;
    let lifts = |t_on: f64| -> Result<bool, CharacterizeError> {
        let what = || format!("minimum on-time at a tank pressure of {p} Pa (pulse of {t_on} s)");
        let mut r = Runner::<C>::new(&s.chan, p, s.chip_temperature_k, s.settings);
        r.advance(t_on, s.supply_v).map_err(integration(what))?;
        if r.lift_off_s.is_some() {
            return Ok(true);
        }
        // After the falling edge the current only decays: no later lift-off (checked).
        r.advance(t_on + 5.0 * tau, 0.0).map_err(integration(what))?;
        Ok(r.lift_off_s.is_some())
    };
    let (mut lo, mut hi) = (0.0, 20.0 * tau);
    if !lifts(hi)? {
        return Ok(f64::NAN);
    }
    while hi - lo > 1e-9 {
        let mid = 0.5 * (lo + hi);
        if lifts(mid)? {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Ok(hi)
}

/// The first time after `after` at which the trace crosses `level` in the direction
/// `rising`, by linear interpolation between recorded points.
fn crossing(trace: &[(f64, f64)], after: f64, level: f64, rising: bool) -> f64 {
    for w in trace.windows(2) {
        let ((t0, f0), (t1, f1)) = (w[0], w[1]);
        if t1 < after {
            continue;
        }
        let hit = if rising { f0 < level && f1 >= level } else { f0 > level && f1 <= level };
        if hit {
            return if f1 == f0 { t1 } else { t0 + (level - f0) * (t1 - t0) / (f1 - f0) };
        }
    }
    f64::NAN
}

fn step_response<const C: usize>(
    s: &Setup,
    opts: &DatasheetOptions,
    p: f64,
) -> Result<StepResponse, CharacterizeError>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    let what = || format!("step response at a tank pressure of {p} Pa");
    let mut r = Runner::<C>::new(&s.chan, p, s.chip_temperature_k, s.settings);
    // Held on in windows of 50 ms until the thrust changes by less than the tolerance over
    // one window, with the geometric remainder of the last two changes included.
    let window = 0.05;
    let mut f_prev = 0.0;
    let mut change_prev = f64::INFINITY;
    let mut settled = false;
    while r.t < opts.max_hold_s {
        r.advance(r.t + window, s.supply_v).map_err(integration(what))?;
        let f = r.thrust_n(&r.y, s.supply_v);
        let change = (f - f_prev).abs();
        let ratio = if change_prev.is_finite() && change_prev > 0.0 { change / change_prev } else { 1.0 };
        let remainder = if ratio < 1.0 { change * ratio / (1.0 - ratio) } else { f64::INFINITY };
        if r.t >= 0.2 && change.max(remainder) <= opts.steady_tolerance * f {
            settled = true;
            break;
        }
        f_prev = f;
        change_prev = change;
    }
    let t_off = r.t;
    let y = r.y;
    let mut d = nalgebra::SVector::<f64, C>::zeros();
    let f_ss = s.chan.rates(&y, s.supply_v, None, p, true, &mut d, None);
    let m3 = d[ch::EXPELLED];
    let m1 = d[ch::DRAWN];
    let p1 = r.chamber_pressure_pa(&y);
    let lift_off = r.lift_off_s.unwrap_or(f64::NAN);
    let n_on = r.trace.len();
    tail(&mut r, opts, t_off, f_ss, &what)?;
    let tr = &r.trace;
    let t10 = crossing(tr, 0.0, 0.1 * f_ss, true);
    let t90 = crossing(tr, 0.0, 0.9 * f_ss, true);
    let t90d = crossing(tr, t_off, 0.9 * f_ss, false);
    let t10d = crossing(tr, t_off, 0.1 * f_ss, false);
    let reseat = r.reseated_s.map_or(f64::NAN, |t| t - t_off);
    Ok(StepResponse {
        off_at_s: t_off,
        settled,
        steady_thrust_n: f_ss,
        steady_mass_flow_kg_s: m3,
        steady_valve_flow_kg_s: m1,
        steady_specific_impulse_s: f_ss / (m3 * G0_M_S2),
        steady_chamber_pressure_pa: p1,
        steady_chamber_liquid_kg: y[channel::LIQUID],
        opening_delay_s: lift_off,
        thrust_delay_s: t10,
        rise_time_s: t90 - t10,
        closing_delay_s: reseat,
        thrust_off_delay_s: t90d - t_off,
        fall_time_s: t10d - t90d,
        build_up: thin(&tr[..n_on], f_ss),
        tail_off: thin(&tr[n_on..], f_ss).iter().map(|&(t, f)| (t - t_off, f)).collect(),
    })
}

/// The trace with points kept at least [`TRACE_SPACING_S`] apart unless the thrust moved by
/// more than [`TRACE_STEP`] of `scale` (and always the first and last).
fn thin(trace: &[(f64, f64)], scale: f64) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::with_capacity(trace.len().min(10_000));
    for (k, &(t, f)) in trace.iter().enumerate() {
        let keep = match out.last() {
            None => true,
            Some(&(tl, fl)) => {
                k + 1 == trace.len() || t - tl >= TRACE_SPACING_S || (f - fl).abs() >= TRACE_STEP * scale
            }
        };
        if keep {
            out.push((t, f));
        }
    }
    out
}

/// Spacing of the step response's stored traces, s.
const TRACE_SPACING_S: f64 = 2e-4;
/// Thrust change (relative to the steady thrust) that keeps a trace point regardless.
const TRACE_STEP: f64 = 2e-3;

fn duty_point<const C: usize>(
    s: &Setup,
    opts: &DatasheetOptions,
    p: f64,
    duty: f64,
) -> Result<DutyPoint, CharacterizeError>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    let what = || format!("duty {duty} at {} Hz at a tank pressure of {p} Pa", s.f_pwm_hz);
    let mut r = Runner::<C>::new(&s.chan, p, s.chip_temperature_k, s.settings);
    let period = 1.0 / s.f_pwm_hz;
    // Averaging windows of 0.1 s (a whole number of periods).
    let per_window = ((0.1 * s.f_pwm_hz).round() as u64).max(1);
    let n_max = (opts.max_duty_time_s * s.f_pwm_hz).ceil() as u64;
    let mut k = 0u64;
    let (mut i0, mut e0, mut d0) = (0.0, 0.0, 0.0);
    let mut f_prev = f64::NAN;
    let mut change_prev = f64::INFINITY;
    let mut out = DutyPoint {
        duty,
        thrust_n: 0.0,
        mass_flow_kg_s: 0.0,
        valve_flow_kg_s: 0.0,
        specific_impulse_s: f64::NAN,
        settled: false,
        time_s: 0.0,
    };
    // Only the last window's trace matters; the recorded thrust is not needed here.
    while k < n_max {
        for _ in 0..per_window {
            let t0 = k as f64 * period;
            // The period grid from the integer k, as the run loop's.
            if duty < 1.0 {
                r.advance(t0 + duty * period, s.supply_v).map_err(integration(what))?;
                r.advance((k + 1) as f64 * period, 0.0).map_err(integration(what))?;
            } else {
                r.advance((k + 1) as f64 * period, s.supply_v).map_err(integration(what))?;
            }
            k += 1;
        }
        r.trace.clear();
        let w = per_window as f64 * period;
        let f = (r.y[ch::IMPULSE] - i0) / w;
        let m3 = (r.y[ch::EXPELLED] - e0) / w;
        let m1 = (r.y[ch::DRAWN] - d0) / w;
        (i0, e0, d0) = (r.y[ch::IMPULSE], r.y[ch::EXPELLED], r.y[ch::DRAWN]);
        out.thrust_n = f;
        out.mass_flow_kg_s = m3;
        out.valve_flow_kg_s = m1;
        out.specific_impulse_s = if m3 > 0.0 { f / (m3 * G0_M_S2) } else { f64::NAN };
        out.time_s = r.t;
        let change = (f - f_prev).abs();
        let ratio = if change_prev.is_finite() && change_prev > 0.0 { change / change_prev } else { 1.0 };
        let remainder = if ratio < 1.0 { change * ratio / (1.0 - ratio) } else { f64::INFINITY };
        if f == 0.0 && f_prev == 0.0 && r.seated() && r.lift_off_s.is_none() {
            // The valve never opens at this duty.
            out.settled = true;
            break;
        }
        if change.max(remainder) <= opts.steady_tolerance * f.abs() {
            out.settled = true;
            break;
        }
        f_prev = f;
        change_prev = change;
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
