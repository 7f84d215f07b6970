//! The event-driven run loop.
//!
//! Time advances PWM period by PWM period (`k = 0, 1, ...`, `t_k = k / f_PWM` computed from
//! the integer `k`, never accumulated). At each `t_k`:
//!
//! 1. commands whose time has come take effect (sample-and-hold: a command at `t` acts from
//!    the first controller sample at or after `t`);
//! 2. the attitude PD law (37) and the allocation run (every `period_divider` periods);
//! 3. each valve's PI controller (38) samples its thrust error and sets the duty of the
//!    coming period;
//! 4. the recorder samples (every `f_PWM / rate_hz` periods);
//! 5. the system is integrated from `t_k` to `t_k+1` in segments that end exactly at the
//!    PWM falling edges `t_k + D_c / f_PWM`. No step straddles an edge, and the integrator
//!    forgets its derivative (FSAL) at each edge, where the right-hand side jumps.
//!
//! **Partitioned stepping.** Within a period the four channels interact only through the
//! tank pressure, which changes by about 1e-5 relative per period. Each channel therefore
//! has its own integrator (state [`ChannelVector`]: valve, chamber, quadratures and the
//! propellant drawn), its own events and its own step size, with the tank pressure linear in
//! time over the period at the previous period's draw rate. The tank's liquid is reduced by
//! exactly what the channels drew (so the mass balance is exact to round-off), and the rigid
//! body is advanced once per period under the period's mean torque, `B` times the impulse
//! increments over the period (so the torque impulse is exact).

use std::time::Instant;

use nalgebra::{Const, DimMin, SVector, Vector3, Vector4};
use serde::Serialize;
use thiserror::Error;

use super::model::{
    self, CH_STATES, CHANNELS, ChannelHeld, ChannelVector, CurrentReference, EXPELLED, IMPULSE, Model,
    Sample, State, TANK_LIQUID, ch,
};
use crate::attitude::{EulerZyx, RigidBody, quaternion};
use crate::control::ThrustPi;
use crate::integrators::{
    DenseOutput, IntegrationError, OdeSystem, Stats, Tolerances, dopri5::Dopri5, rk4, roots,
    rosenbrock::Rosenbrock23,
};
use crate::scenario::{Command, Method, Scenario, ScenarioError};
use crate::tank::Tank;
use crate::thruster::Thruster;
use crate::thruster::nozzle::STANDARD_GRAVITY_M_S2;
use crate::valve::{PlungerMode, Valve};

/// Why a run stopped early.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimulationError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The integrator failed.
    #[error("numerical failure at t = {time_s} s in {component} (value {value:e}): {reason}")]
    Integration {
        /// Simulated time, s.
        time_s: f64,
        /// Name of the state component involved.
        component: String,
        /// Its value.
        value: f64,
        /// The integrator's message.
        reason: String,
    },
    /// The observer asked to stop (e.g. Ctrl-C).
    #[error("interrupted at t = {time_s} s")]
    Interrupted {
        /// Simulated time reached, s.
        time_s: f64,
    },
}

impl SimulationError {
    fn from_integration(e: &IntegrationError, name: impl Fn(usize) -> String) -> Self {
        let (time_s, component, value) = match *e {
            IntegrationError::StepSizeUnderflow { time_s, component, value, .. }
            | IntegrationError::TooManySteps { time_s, component, value, .. }
            | IntegrationError::NonFinite { time_s, component, value } => (time_s, component, value),
            IntegrationError::SingularMatrix { time_s, .. } => (time_s, usize::MAX, f64::NAN),
        };
        let component = if component == usize::MAX { "iteration matrix".to_owned() } else { name(component) };
        // The time and the component are in the message already; the reason says what happened.
        let reason = match *e {
            IntegrationError::StepSizeUnderflow { step_s, .. } => {
                format!("step size underflow (a step of {step_s:e} s is below the floor)")
            }
            IntegrationError::NonFinite { .. } => "the state or its derivative is not finite".to_owned(),
            IntegrationError::TooManySteps { steps, step_s, .. } => format!(
                "{steps} steps (the last {step_s:e} s) without finishing one PWM segment: the \
                 parameters make the model far stiffer than the method suits; check this \
                 component's parameters, or try integrator.method = \"rosenbrock\""
            ),
            IntegrationError::SingularMatrix { step_s, .. } => {
                format!("singular iteration matrix at a step of {step_s:e} s")
            }
        };
        Self::Integration { time_s, component, value, reason }
    }
}

/// Receives what a run produces, as it is produced.
pub trait Observer {
    /// A recorded sample.
    fn sample(&mut self, _sample: &Sample) {}
    /// A scenario event (a command taking effect), with its time.
    fn event(&mut self, _time_s: f64, _message: &str) {}
    /// Polled once per PWM period: `false` stops the run with
    /// [`SimulationError::Interrupted`].
    fn keep_going(&mut self) -> bool {
        true
    }
}

/// An observer that keeps nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct Discard;
impl Observer for Discard {}

/// Response of one valve loop to one thrust-command change.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ValveStep {
    /// Time of the change, s.
    pub at_s: f64,
    /// Channel.
    pub channel: usize,
    /// Reference before, N.
    pub from_n: f64,
    /// Reference after, N.
    pub to_n: f64,
    /// Time until the thrust first comes within 10 % of the step of the new reference, s
    /// (`None` if it never does before the next command).
    pub rise_time_s: Option<f64>,
    /// Largest excursion beyond the new reference, as a fraction of the step.
    pub overshoot: f64,
}

/// Response to one attitude command.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AttitudeResponse {
    /// Time of the command, s.
    pub at_s: f64,
    /// Angle between attitude and target when the command starts, deg.
    pub initial_error_deg: f64,
    /// Time until the error first falls to 10 % of its initial value (90 % of the change), s.
    pub response_time_s: Option<f64>,
    /// Time after which the error stays within 2 % of its initial value, s.
    pub settling_time_s: Option<f64>,
    /// Largest travel past the target along the initial error axis, fraction of the step.
    pub overshoot: f64,
    /// Error at the end of the command's hold, deg.
    pub final_error_deg: f64,
}

/// The run summary.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct RunSummary {
    /// Scenario name.
    pub name: String,
    /// Simulated time reached, s.
    pub simulated_time_s: f64,
    /// Total impulse of the four thrusters, N s.
    pub total_impulse_n_s: f64,
    /// Propellant expelled through the nozzles, kg.
    pub propellant_expelled_kg: f64,
    /// Propellant drawn from the tank, kg.
    pub propellant_used_kg: f64,
    /// Specific impulse of the run, eq. (7), s.
    pub mean_specific_impulse_s: f64,
    /// Largest total thrust seen at a sample, N.
    pub max_total_thrust_n: f64,
    /// Tank pressure at the end, Pa.
    pub final_tank_pressure_pa: f64,
    /// Propellant left in the tank, kg.
    pub final_tank_propellant_kg: f64,
    /// `|initial - (tank + chambers + expelled)| / initial`.
    pub mass_balance_relative_error: f64,
    /// Valve-loop responses to each thrust-command change.
    pub valve_steps: Vec<ValveStep>,
    /// Largest valve-loop rise time, s (NaN if some step never rose).
    pub valve_rise_time_max_s: f64,
    /// Largest valve-loop overshoot, fraction.
    pub valve_overshoot_max: f64,
    /// Attitude responses to each attitude command.
    pub attitude_responses: Vec<AttitudeResponse>,
    /// Largest attitude response time (90 %), s (NaN if some command never got there).
    pub attitude_response_time_max_s: f64,
    /// Largest 2 % settling time, s (NaN if some command never settled).
    pub attitude_settling_time_max_s: f64,
    /// Largest attitude overshoot, fraction.
    pub attitude_overshoot_max: f64,
    /// Accepted integrator steps.
    pub steps: u64,
    /// Rejected integrator steps.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations.
    pub rhs_evaluations: u64,
    /// Jacobian evaluations.
    pub jacobian_evaluations: u64,
    /// Events located (plunger contact switches and chamber-model kinks).
    pub events_located: u64,
    /// PWM periods simulated.
    pub pwm_periods: u64,
    /// Wall-clock time of the run, s.
    pub wall_time_s: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
}

#[derive(Clone)]
enum Stepper<const N: usize> {
    Dopri5(Box<Dopri5<N>>),
    Rosenbrock(Box<Rosenbrock23<N>>),
    Rk4 { step_s: f64, stats: Stats },
}

/// Whether the sign pattern of the event functions changed between two states.
#[inline]
fn crossed<const M: usize>(g0: &[f64; M], g1: &[f64; M]) -> bool {
    g0.iter().zip(g1).any(|(a, b)| (*a >= 0.0) != (*b >= 0.0))
}

/// Locates the earliest sign change of the event functions inside an accepted step, on
/// the step's dense output (order 4 for DOPRI5, 2 for the Rosenbrock method): each function
/// that changed sign is solved by [`roots::regula_falsi`] (Anderson-Bjorck) to a bracket
/// of `1e-13 s + 1e-15 t`. Returns the earliest time just after a change (so that the
/// state there has the new sign) and the interpolated state.
fn locate<const N: usize, const M: usize, D: DenseOutput<N>>(
    step: &D,
    g_start: &[f64; M],
    g_end: &[f64; M],
    events: &dyn Fn(f64, &SVector<f64, N>) -> [f64; M],
) -> (f64, SVector<f64, N>) {
    let mut y = SVector::<f64, N>::zeros();
    let mut t_event = step.t_end_s();
    for j in 0..M {
        if (g_start[j] >= 0.0) == (g_end[j] >= 0.0) {
            continue;
        }
        let t_later = t_event;
        let (_, b) = roots::regula_falsi(
            |t| {
                step.interpolate_into(t, &mut y);
                events(t, &y)[j]
            },
            (step.t_start_s(), g_start[j]),
            (step.t_end_s(), g_end[j]),
            // Done when converged, or when this change is known to come after one found.
            |a, b| (b - a).abs() <= 1e-13 + 1e-15 * b.abs() || a >= t_later,
            100,
        );
        t_event = t_event.min(b);
    }
    if t_event == step.t_end_s() {
        y = step.y_end();
    } else {
        step.interpolate_into(t_event, &mut y);
    }
    (t_event, y)
}

/// Watches the accepted steps of an integration for a sign change of the event functions.
struct EventDetector<'a, const N: usize, const M: usize> {
    /// Event values at the start of the current step.
    g_start: [f64; M],
    /// The located event: the time just after it and the state there.
    hit: Option<(f64, SVector<f64, N>)>,
    events: &'a dyn Fn(f64, &SVector<f64, N>) -> [f64; M],
}

impl<const N: usize, const M: usize> EventDetector<'_, N, M> {
    /// `true` (stop the integration) if the step contains an event, which is then located.
    fn stops_at<D: DenseOutput<N>>(&mut self, step: &D) -> bool {
        let g_end = (self.events)(step.t_end_s(), &step.y_end());
        if crossed(&self.g_start, &g_end) {
            self.hit = Some(locate(step, &self.g_start, &g_end, self.events));
            true
        } else {
            self.g_start = g_end;
            false
        }
    }
}

impl<const N: usize> Stepper<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    fn new(ip: &crate::scenario::IntegratorParams, tol: Tolerances<N>) -> Self {
        match ip.method {
            Method::Dopri5 => Self::Dopri5(Box::new(Dopri5::new(tol))),
            Method::Rosenbrock => Self::Rosenbrock(Box::new(Rosenbrock23::new(tol))),
            Method::Rk4 => Self::Rk4 { step_s: ip.rk4_step_s, stats: Stats::default() },
        }
    }

    fn advance<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0: f64,
        t1: f64,
        y: &mut SVector<f64, N>,
    ) -> Result<(), IntegrationError> {
        match self {
            Self::Dopri5(s) => s.integrate(sys, t0, t1, y),
            Self::Rosenbrock(s) => s.integrate(sys, t0, t1, y),
            Self::Rk4 { step_s, stats } => rk4::integrate(sys, t0, t1, y, *step_s, stats),
        }
    }

    /// Advances from `t0` towards `t1`, stopping at the first sign change of `events`.
    /// Returns the event time, with `y` the state just after it, or `None` at `t1`.
    fn advance_until<S: OdeSystem<N>, const M: usize>(
        &mut self,
        sys: &S,
        t0: f64,
        t1: f64,
        y: &mut SVector<f64, N>,
        events: &dyn Fn(f64, &SVector<f64, N>) -> [f64; M],
    ) -> Result<Option<f64>, IntegrationError> {
        let mut detector = EventDetector { g_start: events(t0, y), hit: None, events };
        match self {
            Self::Dopri5(s) => {
                s.integrate_until(sys, t0, t1, y, |step| detector.stops_at(step))?;
            }
            Self::Rosenbrock(s) => {
                s.integrate_until(sys, t0, t1, y, |step| detector.stops_at(step))?;
            }
            Self::Rk4 { step_s, stats } => rk4::integrate(sys, t0, t1, y, *step_s, stats)?,
        }
        Ok(detector.hit.map(|(t, y_event)| {
            *y = y_event;
            t
        }))
    }

    /// Sets the step size the next call tries first (adaptive methods).
    fn set_proposal(&mut self, h_s: f64) {
        match self {
            Self::Dopri5(s) => s.set_proposed_step_s(Some(h_s)),
            Self::Rosenbrock(s) => s.set_proposed_step_s(Some(h_s)),
            Self::Rk4 { .. } => {}
        }
    }

    /// The first accepted (not interval-cut) step of the last call (adaptive methods).
    fn first_step(&self) -> Option<f64> {
        match self {
            Self::Dopri5(s) => s.first_step_s(),
            Self::Rosenbrock(s) => s.first_step_s(),
            Self::Rk4 { .. } => None,
        }
    }

    fn locates_events(&self) -> bool {
        !matches!(self, Self::Rk4 { .. })
    }

    fn discontinuity(&mut self) {
        match self {
            Self::Dopri5(s) => s.invalidate_derivative(),
            Self::Rosenbrock(s) => s.invalidate_derivative(),
            Self::Rk4 { .. } => {}
        }
    }

    fn stats(&self) -> Stats {
        match self {
            Self::Dopri5(s) => s.stats,
            Self::Rosenbrock(s) => s.stats,
            Self::Rk4 { stats, .. } => *stats,
        }
    }
}

/// The step budget of one channel segment ([`Tolerances::max_steps`]) unless `max_step_s`
/// asks for more.
const STEPS_PER_SEGMENT: u64 = 50_000;

/// What starts a channel segment: the key of the step-size memory
/// ([`Simulation::integrate_channel`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SegmentStart {
    /// The start of a PWM period (rising edge, or no edge at zero duty).
    Period,
    /// The channel's falling edge.
    FallingEdge,
    /// Another channel's edge (recorded PWM edges): the segment continues the last one.
    Split,
}

impl SegmentStart {
    /// Its slot in the step-size memory (none for a split: the step continues).
    fn memory_slot(self) -> Option<usize> {
        match self {
            Self::Period => Some(0),
            Self::FallingEdge => Some(1),
            Self::Split => None,
        }
    }
}

/// Slots of the step-size memory: period start, falling edge, and an event into each
/// plunger mode ([`event_slot`]).
const STEP_MEMORY_SLOTS: usize = 5;

/// The step-size memory's slot of a segment that starts at an event into `mode`.
fn event_slot(mode: PlungerMode) -> usize {
    match mode {
        PlungerMode::Seated => 2,
        PlungerMode::Free => 3,
        PlungerMode::AtStop => 4,
    }
}

/// The tank pressure over one PWM period, as the channels see it: linear in time from the
/// pressure at the period start with the rate of the previous period's draw.
#[derive(Debug, Clone, Copy)]
struct TankOverPeriod {
    p0_pa: f64,
    rate_pa_s: f64,
    t0_s: f64,
    has_liquid: bool,
}

#[derive(Debug, Clone)]
struct ActiveAttitude {
    index: usize,
    target: Vector4<f64>,
    axis: Vector3<f64>,
    initial_rad: f64,
}

/// A simulation of one scenario, advanced PWM period by PWM period. Cloning it forks the
/// run (state, controllers, integrator and metrics).
#[derive(Clone)]
pub struct Simulation {
    scenario: Scenario,
    model: Model,
    y: State,
    period_index: u64,
    n_periods: u64,
    f_pwm_hz: f64,
    pis: [ThrustPi; CHANNELS],
    /// One integrator per channel (partitioned stepping).
    steppers: [Stepper<CH_STATES>; CHANNELS],
    /// Per channel, the first step size that succeeded after each kind of segment start
    /// the last time it occurred ([`SegmentStart`], [`event_slot`]): the PWM loop repeats
    /// itself, so last period's step after (say) the falling edge is the best first guess
    /// for this period's.
    step_memory: [[Option<f64>; STEP_MEMORY_SLOTS]; CHANNELS],
    /// Propellant drawn from the tank per second over the last period, kg/s.
    tank_draw_rate_kg_s: f64,
    next_command: usize,
    attitude_target: Option<Vector4<f64>>,
    thrust_ref_n: [f64; CHANNELS],
    /// Open-loop duties, when a duty command is active.
    open_loop_duty: Option<[f64; CHANNELS]>,
    torque_cmd_n_m: Vector3<f64>,
    duty: [f64; CHANNELS],
    /// Plunger modes (hybrid state of the valves).
    modes: [PlungerMode; CHANNELS],
    /// Events located so far.
    events_located: u64,
    record_every: u64,
    initial_propellant_kg: f64,
    // Metrics.
    valve_steps: Vec<ValveStep>,
    open_valve_steps: Vec<usize>,
    attitude_responses: Vec<AttitudeResponse>,
    active_attitude: Option<ActiveAttitude>,
    max_total_thrust_n: f64,
    sample: Sample,
}

impl Simulation {
    /// Validates the scenario and sets up the run at t = 0.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Scenario`] if the scenario is invalid.
    pub fn new(scenario: &Scenario) -> Result<Self, SimulationError> {
        scenario.validate().map_err(ScenarioError::from)?;
        let s = scenario.clone();
        let model = Model::new(
            Tank::new_unchecked(s.tank),
            Valve::new_unchecked(s.valve),
            Thruster::new_unchecked(s.thruster.clone()),
            RigidBody::new(s.spacecraft.clone()).map_err(|e| {
                ScenarioError::from(crate::validate::ParameterError::new(
                    "spacecraft",
                    "(body)",
                    e.to_string(),
                ))
            })?,
            s.geometry.clone(),
            s.heater_drive,
        );
        let ini = &s.initial;
        let q0 = EulerZyx {
            roll_rad: ini.roll_deg.to_radians(),
            pitch_rad: ini.pitch_deg.to_radians(),
            yaw_rad: ini.yaw_deg.to_radians(),
        }
        .to_quaternion();
        let omega0 = Vector3::from(ini.rate_rad_s);
        let y = model.initial_state(ini.chip_temperature_k, &q0, &omega0);
        let f_pwm_hz = s.valve.pwm_frequency_hz;
        let ip = s.integrator;
        let mut tol = Tolerances::<CH_STATES>::uniform(ip.rtol, 0.0);
        tol.atol = model::channel_absolute_tolerance() * ip.atol_scale;
        // The integration variable is the current's deviation from the closed form
        // (`CurrentReference`), near zero while the current itself is not: its error is
        // the current's error, measured against the coil's scale `rtol V / R_c`.
        let i_scale_a = s.valve.supply_voltage_v / s.valve.coil_resistance_ohm;
        let ci = model::channel::CURRENT;
        tol.atol[ci] = tol.atol[ci].max(ip.rtol * i_scale_a);
        tol.max_step_s = ip.max_step_s;
        // A segment is at most one PWM period; the paper scenario needs at most ~60 steps
        // there. The budget leaves a factor of 800 (and twice what max_step_s imposes), so
        // that only a model made absurdly stiff by its parameters runs out of it, with an
        // error naming the time and the component instead of a crawl.
        tol.max_steps = STEPS_PER_SEGMENT.max((2.0 / (f_pwm_hz * ip.max_step_s)).ceil() as u64);
        let stepper = Stepper::new(&ip, tol);
        let record_every = ((f_pwm_hz / s.recorder.rate_hz).round() as u64).max(1);
        let n_periods = (s.duration_s * f_pwm_hz).ceil() as u64;
        Ok(Self {
            pis: [ThrustPi::new(s.valve_control); CHANNELS],
            initial_propellant_kg: model.propellant_total_kg(&y),
            scenario: s,
            model,
            y,
            period_index: 0,
            n_periods,
            f_pwm_hz,
            steppers: [stepper.clone(), stepper.clone(), stepper.clone(), stepper],
            step_memory: [[None; STEP_MEMORY_SLOTS]; CHANNELS],
            tank_draw_rate_kg_s: 0.0,
            next_command: 0,
            attitude_target: None,
            thrust_ref_n: [0.0; CHANNELS],
            open_loop_duty: None,
            torque_cmd_n_m: Vector3::zeros(),
            duty: [0.0; CHANNELS],
            modes: [PlungerMode::Seated; CHANNELS],
            events_located: 0,
            record_every,
            valve_steps: Vec::new(),
            open_valve_steps: Vec::new(),
            attitude_responses: Vec::new(),
            active_attitude: None,
            max_total_thrust_n: 0.0,
            sample: Sample::default(),
        })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The current state.
    pub fn state(&self) -> &State {
        &self.y
    }

    /// Simulated time now, s.
    pub fn time_s(&self) -> f64 {
        self.time_of(self.period_index)
    }

    fn time_of(&self, k: u64) -> f64 {
        (k as f64 / self.f_pwm_hz).min(self.scenario.duration_s)
    }

    /// Whether the run has reached its duration.
    pub fn finished(&self) -> bool {
        self.period_index >= self.n_periods
    }

    /// Integrator counters so far.
    pub fn stats(&self) -> Stats {
        self.steppers.iter().map(Stepper::stats).fold(Stats::default(), |a, b| Stats {
            accepted_steps: a.accepted_steps + b.accepted_steps,
            rejected_steps: a.rejected_steps + b.rejected_steps,
            rhs_evaluations: a.rhs_evaluations + b.rhs_evaluations,
            jacobian_evaluations: a.jacobian_evaluations + b.jacobian_evaluations,
        })
    }

    /// Runs to the end (or until the observer stops it), then returns the summary.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Integration`] on a numerical failure (naming the time and the
    /// state component), [`SimulationError::Interrupted`] if the observer stops the run.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<RunSummary, SimulationError> {
        let start = Instant::now();
        while !self.finished() {
            if !observer.keep_going() {
                return Err(SimulationError::Interrupted { time_s: self.time_s() });
            }
            self.step_period(observer)?;
        }
        self.record(observer, self.time_s());
        Ok(self.summary(start.elapsed().as_secs_f64()))
    }

    fn apply_commands(&mut self, t: f64, observer: &mut dyn Observer) {
        let tol = 1e-9 / self.f_pwm_hz;
        while let Some(cmd) = self.scenario.commands.get(self.next_command) {
            if cmd.at_s() > t + tol {
                break;
            }
            let cmd = cmd.clone();
            self.next_command += 1;
            match cmd {
                Command::Duty { duty, .. } => {
                    self.attitude_target = None;
                    self.finish_attitude();
                    self.open_valve_steps.clear();
                    self.torque_cmd_n_m = Vector3::zeros();
                    self.thrust_ref_n = [0.0; CHANNELS];
                    self.open_loop_duty = Some(duty);
                    self.pis = [ThrustPi::new(self.scenario.valve_control); CHANNELS];
                    observer.event(t, &format!("open-loop duty {duty:?}"));
                }
                Command::Thrust { thrust_n, .. } => {
                    self.open_loop_duty = None;
                    self.attitude_target = None;
                    self.finish_attitude();
                    self.torque_cmd_n_m = Vector3::zeros();
                    self.open_valve_steps.clear();
                    for (c, f) in thrust_n.iter().enumerate() {
                        if (*f - self.thrust_ref_n[c]).abs() > 0.0 {
                            self.open_valve_steps.push(self.valve_steps.len());
                            self.valve_steps.push(ValveStep {
                                at_s: t,
                                channel: c,
                                from_n: self.thrust_ref_n[c],
                                to_n: *f,
                                rise_time_s: None,
                                overshoot: 0.0,
                            });
                        }
                    }
                    self.thrust_ref_n = thrust_n;
                    observer.event(t, &format!("thrust command {thrust_n:?} N"));
                }
                Command::Attitude { roll_deg, pitch_deg, yaw_deg, .. } => {
                    self.open_loop_duty = None;
                    self.open_valve_steps.clear();
                    self.finish_attitude();
                    let target = EulerZyx {
                        roll_rad: roll_deg.to_radians(),
                        pitch_rad: pitch_deg.to_radians(),
                        yaw_rad: yaw_deg.to_radians(),
                    }
                    .to_quaternion();
                    let q = Model::quaternion(&self.y);
                    let (axis, angle) = quaternion::to_axis_angle(&quaternion::error(&q, &target));
                    self.attitude_target = Some(target);
                    self.active_attitude = Some(ActiveAttitude {
                        index: self.attitude_responses.len(),
                        target,
                        axis,
                        initial_rad: angle,
                    });
                    self.attitude_responses.push(AttitudeResponse {
                        at_s: t,
                        initial_error_deg: angle.to_degrees(),
                        response_time_s: None,
                        settling_time_s: None,
                        overshoot: 0.0,
                        final_error_deg: angle.to_degrees(),
                    });
                    observer.event(
                        t,
                        &format!(
                            "attitude command roll {roll_deg} deg, pitch {pitch_deg} deg, yaw {yaw_deg} deg"
                        ),
                    );
                }
            }
        }
    }

    fn finish_attitude(&mut self) {
        self.active_attitude = None;
    }

    fn update_metrics(&mut self, t: f64, thrust: &[f64; CHANNELS]) {
        for &i in &self.open_valve_steps {
            let s = &mut self.valve_steps[i];
            let f = thrust[s.channel];
            let step = s.to_n - s.from_n;
            if s.rise_time_s.is_none() && (f - s.to_n).abs() <= 0.1 * step.abs() {
                s.rise_time_s = Some(t - s.at_s);
            }
            s.overshoot = s.overshoot.max((f - s.to_n) * step.signum() / step.abs());
        }
        if let Some(a) = &self.active_attitude {
            let q = Model::quaternion(&self.y);
            let qe = quaternion::error(&q, &a.target);
            let (axis, angle) = quaternion::to_axis_angle(&qe);
            let r = &mut self.attitude_responses[a.index];
            r.final_error_deg = angle.to_degrees();
            if a.initial_rad > 0.0 {
                let t_rel = t - r.at_s;
                if r.response_time_s.is_none() && angle <= 0.1 * a.initial_rad {
                    r.response_time_s = Some(t_rel);
                }
                if angle > 0.02 * a.initial_rad {
                    r.settling_time_s = None;
                } else if r.settling_time_s.is_none() {
                    r.settling_time_s = Some(t_rel);
                }
                // Past the target: the remaining rotation points against the initial one.
                let along = axis.dot(&a.axis) * angle;
                r.overshoot = r.overshoot.max(-along / a.initial_rad);
            }
        }
    }

    fn record(&mut self, observer: &mut dyn Observer, t: f64) {
        let voltages = self.voltages_at_start();
        self.fill_sample(t, &voltages);
        observer.sample(&self.sample);
    }

    fn voltages_at_start(&self) -> [f64; CHANNELS] {
        let v = self.scenario.valve.supply_voltage_v;
        self.duty.map(|d| if d > 0.0 { v } else { 0.0 })
    }

    fn fill_sample(&mut self, t: f64, voltages: &[f64; CHANNELS]) {
        let mut d = State::zeros();
        let mut sample = self.sample;
        self.model.evaluate(&self.y, voltages, Some(&self.modes), &mut d, Some(&mut sample));
        sample.time_s = t;
        sample.time_ns = Self::time_ns(t);
        for c in 0..CHANNELS {
            sample.channels[c].thrust_command_n = self.thrust_ref_n[c];
            sample.channels[c].duty = self.duty[c];
        }
        let target = self.attitude_target.unwrap_or_else(quaternion::identity);
        let e = quaternion::to_euler_zyx(&target);
        sample.attitude.target_quaternion = [target[0], target[1], target[2], target[3]];
        sample.attitude.target_euler_deg =
            [e.roll_rad.to_degrees(), e.pitch_rad.to_degrees(), e.yaw_rad.to_degrees()];
        sample.attitude.error_deg =
            quaternion::angle_between(&Model::quaternion(&self.y), &target).to_degrees();
        sample.attitude.torque_command_n_m =
            [self.torque_cmd_n_m[0], self.torque_cmd_n_m[1], self.torque_cmd_n_m[2]];
        self.sample = sample;
    }

    fn time_ns(t: f64) -> u64 {
        // Exact at period boundaries: k * 1e9 / f rounded.
        (t * 1e9).round() as u64
    }

    /// Advances one PWM period (controllers, recorder, integration over the edges).
    ///
    /// # Errors
    ///
    /// [`SimulationError::Integration`] on a numerical failure (naming the time and the
    /// state component), [`SimulationError::Interrupted`] if the observer stops the run.
    pub fn step_period(&mut self, observer: &mut dyn Observer) -> Result<(), SimulationError> {
        let k = self.period_index;
        let t0 = self.time_of(k);
        let t1 = self.time_of(k + 1);
        let period_s = 1.0 / self.f_pwm_hz;
        self.apply_commands(t0, observer);
        // Attitude PD law (37) and allocation.
        if let Some(target) = self.attitude_target
            && k.is_multiple_of(u64::from(self.scenario.attitude_control.period_divider))
        {
            let q = Model::quaternion(&self.y);
            let w = Model::rate(&self.y);
            let ac = &self.scenario.attitude_control;
            self.torque_cmd_n_m = ac.gains.torque(&q, &target, &w);
            let alloc = self.model.geometry.allocate(&self.torque_cmd_n_m, ac.max_thrust_n);
            self.thrust_ref_n = [alloc.thrust_n[0], alloc.thrust_n[1], alloc.thrust_n[2], alloc.thrust_n[3]];
        }
        // Valve PI loops (38): measured thrust from the chamber state at t_k.
        let thrust = self.model.thrusts_n(&self.y);
        let supply = self.scenario.valve.supply_voltage_v;
        let p_tank = self.model.tank_pressure_pa(&self.y);
        for c in 0..CHANNELS {
            if let Some(d) = self.open_loop_duty {
                self.duty[c] = d[c];
                continue;
            }
            let ff = if self.scenario.valve_control.model_feedforward {
                supply * self.model.feedforward_duty(self.thrust_ref_n[c], p_tank)
            } else {
                0.0
            };
            self.duty[c] = self.pis[c].sample(self.thrust_ref_n[c], thrust[c], ff, period_s, supply).duty;
        }
        self.update_metrics(t0, &thrust);
        self.max_total_thrust_n = self.max_total_thrust_n.max(thrust.iter().sum());
        if k.is_multiple_of(self.record_every) {
            self.record(observer, t0);
        }
        self.integrate_period(t0, t1, observer)?;
        self.period_index += 1;
        Ok(())
    }

    fn integrate_period(
        &mut self,
        t0: f64,
        t1: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), SimulationError> {
        let period_s = 1.0 / self.f_pwm_hz;
        let supply = self.scenario.valve.supply_voltage_v;
        let mut voltage = [0.0; CHANNELS];
        // Falling edges, sorted; a duty of 0 has no on-time, a duty of 1 no edge.
        let mut edges = [(f64::INFINITY, 0usize); CHANNELS];
        for c in 0..CHANNELS {
            if self.duty[c] > 0.0 {
                voltage[c] = supply;
            }
            let te = t0 + self.duty[c] * period_s;
            edges[c] = (if self.duty[c] > 0.0 && te < t1 { te } else { f64::INFINITY }, c);
        }
        // Each channel's own falling edge (infinite: none this period).
        let falls: [f64; CHANNELS] = std::array::from_fn(|c| edges[c].0);
        edges.sort_by(|a, b| a.0.total_cmp(&b.0));
        // The channels interact within a period only through the tank pressure, which
        // changes by ~1e-5 relative per period: each channel is integrated on its own
        // with the pressure linear in time at the previous period's draw rate.
        let m_tank0 = self.y[TANK_LIQUID];
        let tank = TankOverPeriod {
            p0_pa: self.model.tank_pressure_pa(&self.y),
            rate_pa_s: self.model.tank.pressure_rate_pa_s(m_tank0.max(0.0), self.tank_draw_rate_kg_s),
            t0_s: t0,
            has_liquid: m_tank0 > 0.0,
        };
        let impulse0: [f64; CHANNELS] = std::array::from_fn(|c| self.y[IMPULSE + c]);
        let mut yc: [ChannelVector; CHANNELS] = std::array::from_fn(|c| Model::channel_vector(&self.y, c));
        // The voltages switched on at t0 and the tank model changed: every channel restarts.
        for st in &mut self.steppers {
            st.discontinuity();
        }
        if self.scenario.recorder.pwm_edges {
            self.integrate_channels_lockstep(t0, t1, &edges, voltage, &tank, &mut yc, m_tank0, observer)?;
        } else {
            // Nothing is read between the period's ends: each channel runs through its own
            // falling edge only, never split at another channel's.
            for c in 0..CHANNELS {
                let te = falls[c];
                if te.is_finite() {
                    self.integrate_channel_named(c, SegmentStart::Period, t0, te, supply, &tank, &mut yc[c])?;
                    self.integrate_channel_named(
                        c,
                        SegmentStart::FallingEdge,
                        te,
                        t1,
                        0.0,
                        &tank,
                        &mut yc[c],
                    )?;
                } else {
                    self.integrate_channel_named(
                        c,
                        SegmentStart::Period,
                        t0,
                        t1,
                        voltage[c],
                        &tank,
                        &mut yc[c],
                    )?;
                }
            }
        }
        self.sync_channels(&yc, m_tank0);
        let drawn: f64 = yc.iter().map(|v| v[ch::DRAWN]).sum();
        self.tank_draw_rate_kg_s = drawn / (t1 - t0);
        self.advance_attitude(t0, t1, &impulse0);
        Ok(())
    }

    /// The period with every channel stopped at every channel's falling edge, where the
    /// recorder samples all four (`recorder.pwm_edges`).
    #[allow(clippy::too_many_arguments)]
    fn integrate_channels_lockstep(
        &mut self,
        t0: f64,
        t1: f64,
        edges: &[(f64, usize); CHANNELS],
        mut voltage: [f64; CHANNELS],
        tank: &TankOverPeriod,
        yc: &mut [ChannelVector; CHANNELS],
        m_tank0: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), SimulationError> {
        let mut ta = t0;
        let mut starts = [SegmentStart::Period; CHANNELS];
        for &(te, c) in edges {
            if !te.is_finite() {
                break;
            }
            self.integrate_channels(ta, te, &voltage, &mut starts, tank, yc)?;
            self.sync_channels(yc, m_tank0);
            ta = ta.max(te);
            voltage[c] = 0.0;
            starts[c] = SegmentStart::FallingEdge;
            // Channels whose edges coincide are switched together and recorded once.
            let next_same = edges.iter().any(|(t2, c2)| *t2 == te && *c2 != c && voltage[*c2] > 0.0);
            if !next_same {
                self.fill_sample(te, &voltage);
                observer.sample(&self.sample);
            }
        }
        self.integrate_channels(ta, t1, &voltage, &mut starts, tank, yc)?;
        Ok(())
    }

    /// Writes the channel states back into the flat state and the tank's liquid.
    fn sync_channels(&mut self, yc: &[ChannelVector; CHANNELS], m_tank0: f64) {
        let mut drawn = 0.0;
        for (c, v) in yc.iter().enumerate() {
            Model::store_channel_vector(&mut self.y, c, v);
            drawn += v[ch::DRAWN];
        }
        self.y[TANK_LIQUID] = m_tank0 - drawn;
    }

    /// The rigid body over one period under the period's mean thruster torque,
    /// `B (impulse increments) / T`: the torque impulse, and so the change of angular
    /// momentum, is exact; the torque's timing inside the 5 ms period is not resolved (the
    /// attitude moves by microradians in that time). One RK4 step of (8) and (10).
    fn advance_attitude(&mut self, t0: f64, t1: f64, impulse0: &[f64; CHANNELS]) {
        let dt = t1 - t0;
        if dt <= 0.0 {
            return;
        }
        let mut torque = Vector3::zeros();
        for (c, i0) in impulse0.iter().enumerate() {
            torque += self.model.torque_matrix().column(c) * ((self.y[IMPULSE + c] - i0) / dt);
        }
        let body = &self.model.body;
        let mut att: SVector<f64, 7> = self.y.fixed_rows::<7>(model::ATTITUDE).into_owned();
        let f = |a: &SVector<f64, 7>| body.state_derivative(a, &torque);
        let k1 = f(&att);
        let k2 = f(&(att + k1 * (0.5 * dt)));
        let k3 = f(&(att + k2 * (0.5 * dt)));
        let k4 = f(&(att + k3 * dt));
        att += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        self.y.fixed_rows_mut::<7>(model::ATTITUDE).copy_from(&att);
    }

    /// Integrates every channel over `[ta, tb]` (constant coil voltages).
    fn integrate_channels(
        &mut self,
        ta: f64,
        tb: f64,
        voltage: &[f64; CHANNELS],
        starts: &mut [SegmentStart; CHANNELS],
        tank: &TankOverPeriod,
        yc: &mut [ChannelVector; CHANNELS],
    ) -> Result<(), SimulationError> {
        if tb <= ta {
            return Ok(());
        }
        for c in 0..CHANNELS {
            let start = std::mem::replace(&mut starts[c], SegmentStart::Split);
            self.integrate_channel_named(c, start, ta, tb, voltage[c], tank, &mut yc[c])?;
        }
        Ok(())
    }

    /// [`Self::integrate_channel`] with a failure named after the channel's component.
    #[allow(clippy::too_many_arguments)]
    fn integrate_channel_named(
        &mut self,
        c: usize,
        start: SegmentStart,
        ta: f64,
        tb: f64,
        voltage_v: f64,
        tank: &TankOverPeriod,
        y: &mut ChannelVector,
    ) -> Result<(), SimulationError> {
        if tb <= ta {
            return Ok(());
        }
        self.integrate_channel(c, start, ta, tb, voltage_v, tank, y)
            .map_err(|e| SimulationError::from_integration(&e, |i| channel_component_name(c, i)))
    }

    /// One channel over `[ta, tb]`, stopping at every event (plunger lift-off and
    /// touch-down, the kinks of the chamber model) to switch its plunger mode and restart
    /// its integrator there. `y` is in physical coordinates; each segment is integrated
    /// with the coil current relative to the closed form of [`CurrentReference`] started
    /// at the segment's beginning.
    #[allow(clippy::too_many_arguments)]
    fn integrate_channel(
        &mut self,
        c: usize,
        start: SegmentStart,
        ta: f64,
        tb: f64,
        voltage_v: f64,
        tank: &TankOverPeriod,
        y: &mut ChannelVector,
    ) -> Result<(), IntegrationError> {
        let model = &self.model;
        let held = |mode: Option<PlungerMode>, current: CurrentReference| ChannelHeld {
            model,
            voltage_v,
            mode,
            p_tank0_pa: tank.p0_pa,
            p_tank_rate_pa_s: tank.rate_pa_s,
            t0_s: tank.t0_s,
            tank_has_liquid: tank.has_liquid,
            current,
        };
        // Without event location: from `t` to `tb` with the mode inferred at each evaluation.
        let unlocated = |stepper: &mut Stepper<CH_STATES>, t: f64, y: &mut ChannelVector| {
            let cref = CurrentReference::new(&model.valve, t, y, voltage_v);
            let mut z = cref.to_deviation(t, y);
            stepper.advance(&held(None, cref), t, tb, &mut z)?;
            *y = cref.to_physical(tb, &z);
            project_onto_stops(model, y);
            Ok::<(), IntegrationError>(())
        };
        let stepper = &mut self.steppers[c];
        // A new reference changes the integration variable: the stored derivative is stale.
        stepper.discontinuity();
        if !stepper.locates_events() {
            return unlocated(stepper, ta, y);
        }
        let mut t = ta;
        let mut mode = classify(&held(None, CurrentReference::NONE), t, y);
        let mut slot = start.memory_slot();
        // Bound the number of events in one segment: a chattering contact must not stall.
        for _ in 0..1000 {
            if let Some(h) = slot.and_then(|k| self.step_memory[c][k]) {
                stepper.set_proposal(h);
            }
            let cref = CurrentReference::new(&model.valve, t, y, voltage_v);
            let sys = held(Some(mode), cref);
            let events = |t_e: f64, ze: &ChannelVector| {
                model.channel_events(&cref.to_physical(t_e, ze), voltage_v, mode, sys.tank_pressure_pa(t_e))
            };
            let mut z = cref.to_deviation(t, y);
            let hit = stepper.advance_until(&sys, t, tb, &mut z, &events)?;
            if let (Some(k), Some(h)) = (slot, stepper.first_step()) {
                self.step_memory[c][k] = Some(h);
            }
            let Some(te) = hit else {
                *y = cref.to_physical(tb, &z);
                self.modes[c] = mode;
                return Ok(());
            };
            *y = cref.to_physical(te, &z);
            self.events_located += 1;
            t = te;
            stepper.discontinuity();
            project_onto_stops(model, y);
            mode = classify(&sys, t, y);
            slot = Some(event_slot(mode));
        }
        // Too many events: finish the segment with the mode inferred at each evaluation.
        unlocated(stepper, t, y)?;
        self.modes[c] = classify(&held(None, CurrentReference::NONE), tb, y);
        Ok(())
    }

    /// The summary of the run so far.
    pub fn summary(&self, wall_time_s: f64) -> RunSummary {
        let y = &self.y;
        let impulse: f64 = (0..CHANNELS).map(|c| y[IMPULSE + c]).sum();
        let expelled: f64 = (0..CHANNELS).map(|c| y[EXPELLED + c]).sum();
        let stats = self.stats();
        let t = self.time_s();
        let max_opt = |it: &mut dyn Iterator<Item = Option<f64>>| {
            it.fold(0.0_f64, |m, v| match v {
                Some(v) => m.max(v),
                None => f64::NAN,
            })
        };
        RunSummary {
            name: self.scenario.name.clone(),
            simulated_time_s: t,
            total_impulse_n_s: impulse,
            propellant_expelled_kg: expelled,
            propellant_used_kg: self.scenario.tank.initial_propellant_kg - y[TANK_LIQUID],
            mean_specific_impulse_s: if expelled > 0.0 {
                impulse / (expelled * STANDARD_GRAVITY_M_S2)
            } else {
                0.0
            },
            max_total_thrust_n: self.max_total_thrust_n,
            final_tank_pressure_pa: self.model.tank.pressure_pa(y[TANK_LIQUID].max(0.0)),
            final_tank_propellant_kg: y[TANK_LIQUID],
            mass_balance_relative_error: (self.model.propellant_total_kg(y) - self.initial_propellant_kg)
                .abs()
                / self.initial_propellant_kg,
            valve_rise_time_max_s: max_opt(&mut self.valve_steps.iter().map(|s| s.rise_time_s)),
            valve_overshoot_max: self.valve_steps.iter().map(|s| s.overshoot).fold(0.0, f64::max),
            valve_steps: self.valve_steps.clone(),
            attitude_response_time_max_s: max_opt(
                &mut self.attitude_responses.iter().map(|r| r.response_time_s),
            ),
            attitude_settling_time_max_s: max_opt(
                &mut self.attitude_responses.iter().map(|r| r.settling_time_s),
            ),
            attitude_overshoot_max: self.attitude_responses.iter().map(|r| r.overshoot).fold(0.0, f64::max),
            attitude_responses: self.attitude_responses.clone(),
            steps: stats.accepted_steps,
            rejected_steps: stats.rejected_steps,
            rhs_evaluations: stats.rhs_evaluations,
            jacobian_evaluations: stats.jacobian_evaluations,
            events_located: self.events_located,
            pwm_periods: self.period_index,
            wall_time_s,
            real_time_factor: if wall_time_s > 0.0 { t / wall_time_s } else { f64::INFINITY },
        }
    }
}

/// The plunger mode of a channel at state `y` and time `t` ([`Valve::classify`]).
fn classify(sys: &ChannelHeld<'_>, t: f64, y: &ChannelVector) -> PlungerMode {
    let chamber = crate::thruster::ChamberState {
        liquid_mass_kg: y[model::channel::LIQUID],
        vapour_mass_kg: y[model::channel::VAPOUR],
        chip_temperature_k: y[model::channel::CHIP_TEMPERATURE],
    };
    let vin = crate::valve::ValveInputs {
        voltage_v: sys.voltage_v,
        inlet_pressure_pa: sys.tank_pressure_pa(t),
        outlet_pressure_pa: sys.model.thruster.pressure_pa(&chamber),
    };
    let vs = crate::valve::ValveState {
        position_m: y[model::channel::POSITION],
        current_a: y[model::channel::CURRENT],
    };
    sys.model.valve.classify(&vs, &vin)
}

/// Puts the plunger back inside `[0, x_max]`. Inside a step the seat and the stop are
/// handled by the mode (or, without event location, by [`Valve::rates_constrained`]); a
/// step that crosses a stop leaves the position a little beyond it (nanometres), where it
/// would delay the next lift-off. The projection is applied where the integrator restarts.
fn project_onto_stops(model: &Model, y: &mut ChannelVector) {
    let stroke = model.valve.params().stroke_m;
    y[model::channel::POSITION] = y[model::channel::POSITION].clamp(0.0, stroke);
}

/// The name of component `i` of channel `c`'s integration state (for error messages).
fn channel_component_name(c: usize, i: usize) -> String {
    const NAMES: [&str; CH_STATES] = [
        "valve.position_m",
        // The integration variable: the current's deviation from its closed form.
        "valve.current_deviation_a",
        "chamber.liquid_mass_kg",
        "chamber.vapour_mass_kg",
        "chamber.chip_temperature_k",
        "expelled_mass_kg",
        "impulse_n_s",
        "drawn_mass_kg",
    ];
    NAMES.get(i).map_or_else(|| format!("channel[{c}].state[{i}]"), |n| format!("channel[{c}].{n}"))
}
