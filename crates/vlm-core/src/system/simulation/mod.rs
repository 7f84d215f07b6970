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
//! **Partitioned stepping.** Within a period the channels interact only through the
//! tank pressure, which changes by about 1e-5 relative per period. Each channel therefore
//! has its own integrator (state [`ChannelVector`]: valve, chamber, quadratures and the
//! propellant drawn), its own events and its own step size, with the tank pressure linear in
//! time over the period at the previous period's draw rate. The tank's liquid is reduced by
//! exactly what the channels drew (so the mass balance is exact to round-off), and the rigid
//! body is advanced once per period under the period's mean torque, `B` times the impulse
//! increments over the period (so the torque impulse is exact).
//!
//! **Files.** This one: the engine's shared state (tank, body, allocation, clock,
//! recorder), its set-up, the period loop (`step_period`, `integrate_period` with the tank
//! running dry, `integrate_period_with`), the body's step and the public [`Simulation`].
//! `channel_run.rs`: one channel at run time (`ChannelRun`: its PI loops, reference, duty,
//! isolation, sharing class, integrator and step memory, plunger mode, energy accounts), one
//! per thruster in storage allocated at set-up. `commands.rs`: commands, faults,
//! isolation, allocation. `channels.rs`: the channels over a period in partitioned stepping
//! (one channel's segment is a function of its `&mut ChannelRun`). `coupled_period.rs`:
//! the coupled reference's period. `sharing.rs`: identical channels' shared periods.
//! `fast.rs`: fast stepping (docs/model.md §10c). `report.rs`: metrics, samples, summaries.

use std::time::Instant;

use nalgebra::{Const, DimMin, SVector, Vector3, Vector4};
use thiserror::Error;

use super::body::BodyStepper;
use super::channel::Channel;
use super::checked::{self, CheckedScenario};
use super::coupled::CoupledStepper;
use super::model::{
    self, CH_STATES, CH_STATES_ENERGY, ChannelHeld, CurrentReference, Held, MAX_THRUSTERS, Model, Mounting,
    State, TANK_LIQUID, ch,
};
use super::sample::Sample;
use super::stepping::{STEP_MEMORY_SLOTS, SegmentStart, Stepper, event_slot};
pub use super::summary::{AttitudeResponse, EnergySummary, RunSummary, ThrusterEnergy, ValveStep};
use crate::attitude::{Allocator, EulerZyx, RigidBody, quaternion};
use crate::control::{HeaterDrive, ThrustPi};
use crate::faults::{Fault, PlungerHold};
use crate::integrators::{IntegrationError, Stats, Tolerances};
use crate::scenario::{Command, Coupling, Scenario, ScenarioError, Stepping};
use crate::tank::Tank;
use crate::thruster::Thruster;
use crate::thruster::nozzle::STANDARD_GRAVITY_M_S2;
use crate::valve::{PlungerMode, Valve};

mod channel_run;
mod channels;
mod commands;
mod coupled_period;
mod fast;
mod report;
mod sharing;

use report::heat_capacity_j_k;

use channel_run::ChannelRun;
use fast::FastStepping;
pub use fast::{CONTRACT_IMPULSE, FastSummary};

/// Per-channel storage of fixed capacity (the first `n` entries are used).
type PerChannel<T> = [T; MAX_THRUSTERS];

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
    /// A request of the caller that the run cannot carry out (stepping past its end, a time
    /// off the PWM grid or in the past); the run is unchanged.
    #[error("at t = {time_s} s: {message}")]
    Request {
        /// Simulated time of the run, s.
        time_s: f64,
        /// What was asked and what is allowed.
        message: String,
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

/// How close to the tank's content the channels' draw must come when the tank runs dry,
/// relative to the initial propellant: what is left is a residual that stays in the tank.
const DRY_TOLERANCE: f64 = 1e-12;

/// The step budget of one channel segment ([`Tolerances::max_steps`]) unless `max_step_s`
/// asks for more.
const STEPS_PER_SEGMENT: u64 = 50_000;

/// The tank pressure over one PWM period, as the channels see it: linear in time from the
/// pressure at the period start with the rate of the previous period's draw.
#[derive(Debug, Clone, Copy)]
struct TankOverPeriod {
    p0_pa: f64,
    rate_pa_s: f64,
    t0_s: f64,
    /// When the tank runs dry in this period, s (`-inf`: dry before it, `+inf`: not in it).
    /// From then on the valves pass no liquid.
    dry_at_s: f64,
}

impl TankOverPeriod {
    /// Whether the tank still feeds liquid over a segment that starts at `t_s`.
    fn feeds_at(&self, t_s: f64) -> bool {
        t_s < self.dry_at_s
    }
}

/// What a PWM period changes besides the flat state, kept to repeat the period when the
/// tank runs dry inside it ([`Simulation::integrate_period`]).
#[derive(Clone)]
struct PeriodSnapshot<const C: usize> {
    y: State,
    /// The channels; [`ChannelRun::restore_period`] takes back what a period changes.
    channels: Vec<ChannelRun<C>>,
    coupled: Option<CoupledStepper>,
    events_located: u64,
    shared_channel_periods: u64,
    tank_draw_rate_kg_s: f64,
}

#[derive(Debug, Clone)]
struct ActiveAttitude {
    index: usize,
    target: Vector4<f64>,
    axis: Vector3<f64>,
    initial_rad: f64,
}

/// Who sets the valves' duties: the command level that holds (docs/model.md §8, command
/// levels).
#[derive(Debug, Clone, Copy, PartialEq)]
enum ValveDrive {
    /// The PI loops (38) follow the thrust references: of a thrust command, or of the
    /// allocation of the PD law's torque (attitude command) or of a torque demand.
    Closed,
    /// Open loop: each valve's duty, held (duty command).
    Duty(PerChannel<f64>),
    /// Open loop: each valve's on-time left, s (on-time command: at most one period, then
    /// shut).
    OnTime(PerChannel<f64>),
}

/// The duty of one PWM period of `period_s` for an on-time left of `left_s`, and the
/// on-time left after it: the on-time as a fraction of the period (at most 1), then none.
/// An on-time below 1e-9 of a period is no pulse (it would be a segment of round-off).
fn on_time_duty(left_s: f64, period_s: f64) -> (f64, f64) {
    if left_s <= 1e-9 * period_s {
        return (0.0, 0.0);
    }
    ((left_s / period_s).min(1.0), 0.0)
}

/// The run of one scenario with `C`-component channel vectors ([`Simulation`] picks `C`).
#[derive(Clone)]
struct Engine<const C: usize> {
    scenario: Scenario,
    model: Model,
    /// The channels as the controllers know them (no faults): the feed-forward's model.
    nominal: Vec<Channel>,
    /// Number of channels.
    n: usize,
    y: State,
    period_index: u64,
    n_periods: u64,
    f_pwm_hz: f64,
    /// The channels at run time, one per thruster (allocated once, here).
    channels: Vec<ChannelRun<C>>,
    /// The largest mean electrical power (heaters and coils) over one PWM period, W.
    peak_electrical_power_w: f64,
    /// The rigid body's integrator (error-controlled, after the channels each period).
    body_stepper: BodyStepper,
    /// With `integrator.coupling = "coupled"`: one integrator of the whole state.
    coupled: Option<CoupledStepper>,
    /// Propellant drawn from the tank per second over the last period, kg/s.
    tank_draw_rate_kg_s: f64,
    /// When the tank ran out of liquid, s (`None`: it has not).
    tank_dry_at_s: Option<f64>,
    next_command: usize,
    attitude_target: Option<Vector4<f64>>,
    /// Who sets the valves' duties (the command level that holds).
    drive: ValveDrive,
    /// A body torque demand of a torque command, N m (the PD law bypassed).
    torque_demand: Option<Vector3<f64>>,
    torque_cmd_n_m: Vector3<f64>,
    /// The part of `torque_cmd_n_m` the allocation could not deliver, N m.
    unmet_torque_n_m: Vector3<f64>,
    /// Torque to thrusts ([`crate::attitude::allocation`]).
    allocator: Allocator,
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
    /// Channel periods taken from an identical channel instead of integrated ([`sharing`]).
    shared_channel_periods: u64,
    /// Period replay (`integrator.stepping = "fast"`, [`fast`]).
    fast: Option<FastStepping<C>>,
    /// Whether this period may be replayed (no command at its start, the tank cannot run
    /// dry in it).
    replay_this_period: bool,
    /// The numerical failure that ended the run (its time and message): a failed run cannot
    /// be stepped on, since its state is the failed period's.
    failed: Option<(f64, String)>,
}

impl<const C: usize> Engine<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    /// Sets up the run of a checked scenario at t = 0.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Scenario`] if a thruster's overrides do not resolve.
    pub fn new(checked: &CheckedScenario) -> Result<Self, SimulationError> {
        let s = checked.scenario().clone();
        let resolved = s.resolved_thrusters().map_err(ScenarioError::from)?;
        let channels: Vec<Channel> = resolved
            .iter()
            .map(|r| {
                Channel::new(
                    Valve::new_unchecked(r.valve),
                    Thruster::new_unchecked(r.thruster.clone()),
                    r.heater_drive,
                )
            })
            .collect();
        let mountings: Vec<Mounting> =
            s.thrusters.iter().map(|t| Mounting::new(t.position(), t.direction_vector())).collect();
        let n = channels.len();
        let model = Model::new(
            Tank::new_unchecked(s.tank),
            RigidBody::new(s.spacecraft.clone()).map_err(|e| {
                ScenarioError::from(crate::validate::ParameterError::new(
                    "spacecraft",
                    "(body)",
                    e.to_string(),
                ))
            })?,
            channels.clone(),
            mountings,
        );
        let allocator = checked::allocator(&s, &[]).map_err(ScenarioError::from)?;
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
        let stepper = Self::channel_stepper(&s, f_pwm_hz);
        let record_every = s.recorder.decimation(f_pwm_hz).every_periods;
        let n_periods = (s.duration_s * f_pwm_hz).ceil() as u64;
        let layout = model.layout();
        let mut engine = Self {
            channels: vec![ChannelRun::new(ThrustPi::new(s.valve_control), stepper); n],
            initial_propellant_kg: model.propellant_total_kg(&y),
            scenario: s,
            model,
            nominal: channels,
            n,
            y,
            period_index: 0,
            n_periods,
            f_pwm_hz,
            peak_electrical_power_w: 0.0,
            body_stepper: BodyStepper::new(ip.rtol, ip.atol_scale, STEPS_PER_SEGMENT),
            coupled: (ip.coupling == Coupling::Coupled).then(|| {
                CoupledStepper::new(
                    layout,
                    &ip,
                    &(layout.absolute_tolerance() * ip.atol_scale),
                    ip.max_step_s,
                    STEPS_PER_SEGMENT.max((2.0 / (f_pwm_hz * ip.max_step_s)).ceil() as u64),
                )
            }),
            tank_draw_rate_kg_s: 0.0,
            tank_dry_at_s: None,
            next_command: 0,
            attitude_target: None,
            drive: ValveDrive::Closed,
            torque_demand: None,
            torque_cmd_n_m: Vector3::zeros(),
            unmet_torque_n_m: Vector3::zeros(),
            allocator,
            events_located: 0,
            record_every,
            valve_steps: Vec::new(),
            open_valve_steps: Vec::new(),
            attitude_responses: Vec::new(),
            active_attitude: None,
            max_total_thrust_n: 0.0,
            sample: Sample::default(),
            shared_channel_periods: 0,
            fast: (ip.stepping == Stepping::Fast
                && ip.coupling == Coupling::Partitioned
                && !checked.scenario().recorder.pwm_edges)
                .then(|| FastStepping::new(ip.rtol, ip.atol_scale)),
            replay_this_period: false,
            failed: None,
        };
        engine.set_parameter_classes();
        Ok(engine)
    }

    /// One channel's integrator, with the scenario's tolerances (the same for every
    /// channel: the shared valve's coil scale).
    fn channel_stepper(s: &Scenario, f_pwm_hz: f64) -> Stepper<C> {
        let ip = s.integrator;
        let mut tol = Tolerances::<C>::uniform(ip.rtol, 0.0);
        for (k, a) in model::channel_absolute_tolerance().iter().enumerate() {
            tol.atol[k] = a * ip.atol_scale;
        }
        // The energies are quadratures outside the error norm (`Tolerances::error_components`):
        // the steps are those of the run without them.
        tol.error_components = CH_STATES;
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
        Stepper::new(&ip, tol)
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
        let body = std::iter::once(self.body_stepper.stats())
            .chain(self.coupled.as_ref().map(CoupledStepper::stats));
        self.channels.iter().map(|r| r.stepper.stats()).chain(body).fold(Stats::default(), Stats::plus)
    }

    /// Runs to the end (or until the observer stops it), then returns the summary.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Integration`] on a numerical failure (naming the time and the
    /// state component), [`SimulationError::Interrupted`] if the observer stops the run.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<RunSummary, SimulationError> {
        let start = Instant::now();
        self.refuse_if_failed()?;
        while !self.finished() {
            if !observer.keep_going() {
                return Err(SimulationError::Interrupted { time_s: self.time_s() });
            }
            self.step_period_or_fail(observer)?;
        }
        self.record(observer, self.time_s());
        Ok(self.summary(start.elapsed().as_secs_f64()))
    }

    /// Advances one PWM period, as [`Self::run`] does; the period that ends the run also
    /// records its last sample (as `run` does), so that stepping to the end gives `run`'s
    /// samples, bit for bit.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Request`] if the run has finished; otherwise as
    /// [`Self::step_period`].
    pub fn step(&mut self, observer: &mut dyn Observer) -> Result<(), SimulationError> {
        self.refuse_if_failed()?;
        if self.finished() {
            return Err(SimulationError::Request {
                time_s: self.time_s(),
                message: format!(
                    "the run has finished (duration_s = {} s): no period is left to step",
                    self.scenario.duration_s
                ),
            });
        }
        self.step_period_or_fail(observer)?;
        if self.finished() {
            self.record(observer, self.time_s());
        }
        Ok(())
    }

    /// [`Self::step_period`], remembering a numerical failure: the run is over then.
    fn step_period_or_fail(&mut self, observer: &mut dyn Observer) -> Result<(), SimulationError> {
        self.step_period(observer).inspect_err(|e| {
            if let SimulationError::Integration { time_s, .. } = e {
                self.failed = Some((*time_s, e.to_string()));
            }
        })
    }

    /// [`SimulationError::Request`] once the run has failed (naming when and why).
    fn refuse_if_failed(&self) -> Result<(), SimulationError> {
        match &self.failed {
            None => Ok(()),
            Some((time_s, message)) => Err(SimulationError::Request {
                time_s: *time_s,
                message: format!(
                    "the run failed at t = {time_s} s ({message}): it cannot go on; start a new run"
                ),
            }),
        }
    }

    /// The period index of time `t_s` on the run's PWM grid (`k / f_PWM`, and `duration_s`
    /// at the end), to 1e-9 of a period.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Request`] for a time off the grid (naming the two grid times
    /// around it), before the run's time or after its end.
    pub fn period_index_at(&self, t_s: f64) -> Result<u64, SimulationError> {
        let request = |message: String| SimulationError::Request { time_s: self.time_s(), message };
        let end_s = self.scenario.duration_s;
        if !t_s.is_finite() || t_s > end_s * (1.0 + 1e-12) {
            return Err(request(format!("t_s = {t_s}: after the end of the run (duration_s = {end_s} s)")));
        }
        let x = t_s * self.f_pwm_hz;
        let k = x.round();
        let k = if (x - k).abs() <= 1e-9 {
            k as u64
        } else if (t_s - end_s).abs() <= 1e-12 * end_s {
            self.n_periods
        } else {
            let below = self.time_of(x.floor() as u64);
            let above = self.time_of(x.ceil() as u64);
            return Err(request(format!(
                "t_s = {t_s} is not on the PWM grid of {} s: the nearest grid times are {below} s and {above} s",
                1.0 / self.f_pwm_hz
            )));
        };
        let k = k.min(self.n_periods);
        if k < self.period_index {
            return Err(request(format!("t_s = {t_s}: before the run's time (it only goes forward)")));
        }
        Ok(k)
    }

    /// Steps ([`Self::step`]) until the run's time is `t_s`, a time on the PWM grid at or
    /// after the run's time (`t_s` equal to it: nothing to do).
    ///
    /// # Errors
    ///
    /// [`SimulationError::Request`] for a time [`Self::period_index_at`] refuses (before
    /// any step); [`SimulationError::Interrupted`] if the observer stops the run; as
    /// [`Self::step_period`].
    pub fn advance_to(&mut self, t_s: f64, observer: &mut dyn Observer) -> Result<(), SimulationError> {
        self.refuse_if_failed()?;
        let k = self.period_index_at(t_s)?;
        while self.period_index < k {
            if !observer.keep_going() {
                return Err(SimulationError::Interrupted { time_s: self.time_s() });
            }
            self.step(observer)?;
        }
        Ok(())
    }

    /// Gives `command` at run time: it takes effect at the start of the next period (the
    /// run's time now), after any scheduled command due then, exactly as the same command
    /// scheduled at this time would (its `at_s` is set to the run's time). The run's
    /// scenario keeps it in its `commands`.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Scenario`] naming the field under `command` for a value out of
    /// range or a list of the wrong length; [`SimulationError::Request`] once the run has
    /// finished. The run is unchanged then.
    pub fn command(&mut self, command: Command) -> Result<(), SimulationError> {
        let t = self.time_s();
        self.refuse_if_failed()?;
        if self.finished() {
            return Err(SimulationError::Request {
                time_s: t,
                message: "the run has finished: a command has no period left to act in".to_owned(),
            });
        }
        self.scenario.validate_command("command", &command).map_err(ScenarioError::from)?;
        let tol = 1e-9 / self.f_pwm_hz;
        let commands = &mut self.scenario.commands;
        let mut at = self.next_command;
        while commands.get(at).is_some_and(|c| c.at_s() <= t + tol) {
            at += 1;
        }
        commands.insert(at, command.at(t));
        Ok(())
    }

    /// The PWM period, s.
    pub fn period_s(&self) -> f64 {
        1.0 / self.f_pwm_hz
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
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
        let commands_before = self.next_command;
        self.apply_commands(t0, observer);
        let commanded = self.next_command != commands_before;
        if commanded && let Some(f) = self.fast.as_mut() {
            f.restart_chains();
        }
        // Attitude PD law (37) and allocation.
        if let Some(target) = self.attitude_target
            && k.is_multiple_of(u64::from(self.scenario.attitude_control.period_divider))
        {
            let q = self.model.quaternion(&self.y);
            let w = self.model.rate(&self.y);
            let ac = &self.scenario.attitude_control;
            self.torque_cmd_n_m = ac.gains.torque(&q, &target, &w);
            self.allocate();
        } else if let Some(torque) = self.torque_demand
            && k.is_multiple_of(u64::from(self.scenario.attitude_control.period_divider))
        {
            self.torque_cmd_n_m = torque;
            self.allocate();
        }
        // Sampled heater controllers: the command held over the period.
        for c in 0..self.n {
            let law = self.nominal[c].heater;
            if let HeaterDrive::Pi { supply_voltage_v, .. } = law {
                let t_k = self.y[model::channel_index(c, model::channel::CHIP_TEMPERATURE)];
                let chan = self.model.channel_mut(c);
                let power_w =
                    self.channels[c].heater_pi.sample(&law, &chan.thruster.params().heater, t_k, period_s);
                chan.heater = HeaterDrive::LimitedPower { power_w, supply_voltage_v };
            }
        }
        // Valve PI loops (38): measured thrust from the chamber state at t_k.
        let thrust = self.model.thrusts_n(&self.y);
        let p_tank = self.model.tank_pressure_pa(&self.y);
        // Each channel's feed-forward this period, once computed.
        let mut ff_of: PerChannel<Option<f64>> = [None; MAX_THRUSTERS];
        for c in 0..self.n {
            match &mut self.drive {
                ValveDrive::Closed => {}
                ValveDrive::Duty(d) => {
                    self.channels[c].duty = d[c];
                    continue;
                }
                ValveDrive::OnTime(left_s) => {
                    let (duty, left) = on_time_duty(left_s[c], period_s);
                    left_s[c] = left;
                    self.channels[c].duty = duty;
                    continue;
                }
            }
            let nominal = &self.nominal[c];
            let supply = nominal.valve.params().supply_voltage_v;
            let thrust_ref_n = self.channels[c].thrust_ref_n;
            let ff = if self.scenario.valve_control.model_feedforward {
                // The first channel of equal nominal parameters under the same reference has
                // the same feed-forward, bit for bit (a pure function of the two): symmetric
                // layouts under symmetric commands compute it once (`sharing`).
                let o = self.channels[c].nominal_class;
                let twin = ff_of[o]
                    .filter(|_| o < c && self.channels[o].thrust_ref_n.to_bits() == thrust_ref_n.to_bits());
                twin.unwrap_or_else(|| supply * nominal.feedforward_duty(thrust_ref_n, p_tank))
            } else {
                0.0
            };
            ff_of[c] = Some(ff);
            let run = &mut self.channels[c];
            run.duty = run.pi.sample(run.thrust_ref_n, thrust[c], ff, period_s, supply).duty;
        }
        self.update_metrics(t0, &thrust);
        self.max_total_thrust_n = self.max_total_thrust_n.max(thrust[..self.n].iter().sum());
        if k.is_multiple_of(self.record_every) {
            self.record(observer, t0);
        }
        self.replay_this_period = !commanded;
        self.integrate_period(t0, t1, observer)?;
        self.period_index += 1;
        Ok(())
    }

    /// One PWM period, with the tank running dry located inside it.
    ///
    /// The tank is empty when the channels together have drawn all of its liquid. A period
    /// that could draw that much (at most every valve at full stroke against the tank
    /// pressure over the whole period, [`Valve::max_mass_flow_kg_s`]) is first snapshotted;
    /// if its channels then draw more than the tank held, it is integrated again with the
    /// valves' liquid flow cut off at a time `t_dry`, found by the secant method (the
    /// cumulative draw rises monotonically with `t_dry`) until the draw is within
    /// [`DRY_TOLERANCE`] of the tank's content and not above it. The remainder stays in the
    /// tank as an unusable residual, so the mass balance stays exact and no mass becomes
    /// negative. From `t_dry` on the valves pass nothing (the model has no gas ingestion:
    /// docs/model.md §6).
    fn integrate_period(
        &mut self,
        t0: f64,
        t1: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), SimulationError> {
        if let Some(t_dry) = self.tank_dry_at_s {
            self.replay_this_period = false;
            return self.integrate_period_with(t0, t1, t_dry.min(t0) - 1.0, observer);
        }
        let m_tank0 = self.y[TANK_LIQUID];
        let p_tank = self.model.tank_pressure_pa(&self.y);
        let most_kg: f64 =
            self.model.channels().iter().map(|c| c.valve.max_mass_flow_kg_s(p_tank) * (t1 - t0)).sum();
        // (A NaN bound takes the careful path.)
        if most_kg < 0.5 * m_tank0 {
            // The period cannot empty the tank (a factor of 2 for the pressure's rise
            // within the period, which is nil: the pressure falls as the tank empties).
            return self.integrate_period_with(t0, t1, f64::INFINITY, observer);
        }
        self.replay_this_period = false;
        let snapshot = self.snapshot();
        let mut discard = Discard;
        self.integrate_period_with(t0, t1, f64::INFINITY, &mut discard)?;
        let drawn_full = m_tank0 - self.y[TANK_LIQUID];
        if drawn_full <= m_tank0 {
            self.restore(&snapshot);
            return self.integrate_period_with(t0, t1, f64::INFINITY, observer);
        }
        // Secant (regula falsi, Illinois) on D(t) - m_tank0 over [t0, t1]: D(t0) = 0.
        let (mut ta, mut fa) = (t0, -m_tank0);
        let (mut tb, mut fb) = (t1, drawn_full - m_tank0);
        let mut t_dry = t0;
        let mut side = 0;
        for _ in 0..200 {
            let t = (ta - fa * (tb - ta) / (fb - fa)).clamp(ta, tb);
            self.restore(&snapshot);
            self.integrate_period_with(t0, t1, t, &mut discard)?;
            let f = (m_tank0 - self.y[TANK_LIQUID]) - m_tank0;
            if f <= 0.0 {
                t_dry = t;
                if -f <= DRY_TOLERANCE * self.initial_propellant_kg.max(f64::MIN_POSITIVE)
                    || tb - t <= 1e-15 * t1.abs()
                {
                    break;
                }
                (ta, fa) = (t, f);
                if side == -1 {
                    fb *= 0.5;
                }
                side = -1;
            } else {
                (tb, fb) = (t, f);
                if side == 1 {
                    fa *= 0.5;
                }
                side = 1;
            }
        }
        self.restore(&snapshot);
        self.integrate_period_with(t0, t1, t_dry, observer)?;
        self.tank_dry_at_s = Some(t_dry);
        observer.event(
            t_dry,
            &format!(
                "tank empty at t = {t_dry} s: no more liquid reaches the valves ({:.3e} kg of residual)",
                self.y[TANK_LIQUID]
            ),
        );
        Ok(())
    }

    fn snapshot(&self) -> PeriodSnapshot<C> {
        PeriodSnapshot {
            y: self.y,
            channels: self.channels.clone(),
            coupled: self.coupled.clone(),
            events_located: self.events_located,
            shared_channel_periods: self.shared_channel_periods,
            tank_draw_rate_kg_s: self.tank_draw_rate_kg_s,
        }
    }

    fn restore(&mut self, s: &PeriodSnapshot<C>) {
        self.y = s.y;
        for (run, from) in self.channels.iter_mut().zip(&s.channels) {
            run.restore_period(from);
        }
        self.coupled.clone_from(&s.coupled);
        self.events_located = s.events_located;
        self.shared_channel_periods = s.shared_channel_periods;
        self.tank_draw_rate_kg_s = s.tank_draw_rate_kg_s;
    }

    /// One PWM period with the tank running dry at `dry_at_s` (see [`TankOverPeriod`]).
    fn integrate_period_with(
        &mut self,
        t0: f64,
        t1: f64,
        dry_at_s: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), SimulationError> {
        let period_s = 1.0 / self.f_pwm_hz;
        let n = self.n;
        let voltage = self.voltages_at_start();
        // Falling edges, sorted; a duty of 0 has no on-time, a duty of 1 no edge.
        let mut edges = [(f64::INFINITY, 0usize); MAX_THRUSTERS];
        for (c, (e, run)) in edges.iter_mut().zip(&self.channels).take(n).enumerate() {
            let d = run.duty;
            let te = t0 + d * period_s;
            *e = (if d > 0.0 && te < t1 { te } else { f64::INFINITY }, c);
        }
        // Each channel's own falling edge (infinite: none this period).
        let mut falls = [f64::INFINITY; MAX_THRUSTERS];
        for (f, e) in falls.iter_mut().zip(&edges).take(n) {
            *f = e.0;
        }
        edges[..n].sort_by(|a, b| a.0.total_cmp(&b.0));
        let edges = &edges[..n];
        if self.coupled.is_some() {
            return self.integrate_period_coupled(t0, t1, edges, voltage, dry_at_s, observer);
        }
        // The channels interact within a period only through the tank pressure, which
        // changes by ~1e-5 relative per period: each channel is integrated on its own
        // with the pressure linear in time at the previous period's draw rate.
        let m_tank0 = self.y[TANK_LIQUID];
        let tank = TankOverPeriod {
            p0_pa: self.model.tank_pressure_pa(&self.y),
            rate_pa_s: self.model.tank.pressure_rate_pa_s(m_tank0.max(0.0), self.tank_draw_rate_kg_s),
            t0_s: t0,
            dry_at_s: if m_tank0 > 0.0 { dry_at_s } else { f64::NEG_INFINITY },
        };
        let lay = self.model.layout();
        let mut impulse0 = [0.0; MAX_THRUSTERS];
        let mut yc = [SVector::<f64, C>::zeros(); MAX_THRUSTERS];
        for c in 0..n {
            impulse0[c] = self.y[lay.impulse(c)];
            yc[c] = Model::channel_vector(lay, &self.y, c);
            if C > CH_STATES {
                for k in 0..4 {
                    yc[c][ch::HEATER_ENERGY + k] = self.channels[c].energy_j[k];
                }
            }
        }
        // The voltages switched on at t0 and the tank model changed: every channel restarts.
        for run in &mut self.channels {
            run.stepper.discontinuity();
        }
        if self.scenario.recorder.pwm_edges {
            self.integrate_channels_lockstep(t0, t1, edges, voltage, &tank, &mut yc, m_tank0, observer)?;
        } else {
            self.integrate_channels_own_edges(t0, t1, &falls, &voltage, &tank, &mut yc)?;
        }
        let electrical0_j: f64 = self.channels.iter().map(|r| r.energy_j[0] + r.energy_j[1]).sum();
        self.sync_channels(&yc, m_tank0);
        if C > CH_STATES {
            let electrical1_j: f64 = self.channels.iter().map(|r| r.energy_j[0] + r.energy_j[1]).sum();
            self.peak_electrical_power_w =
                self.peak_electrical_power_w.max((electrical1_j - electrical0_j) / (t1 - t0));
        }
        let drawn: f64 = yc[..n].iter().map(|v| v[ch::DRAWN]).sum();
        self.tank_draw_rate_kg_s = drawn / (t1 - t0);
        // Propulsion only: another simulator's body takes the impulse (the samples).
        if self.scenario.body.is_rigid() {
            self.advance_attitude(t0, t1, &impulse0)?;
        }
        self.check_finite(t1)
    }

    /// Every state component finite at the end of a period, or a failure naming the first
    /// that is not: a non-finite value is never carried on (nor normalised into a valid one).
    fn check_finite(&self, t_s: f64) -> Result<(), SimulationError> {
        let lay = self.model.layout();
        if let Some(i) = self.y.iter().take(lay.len()).position(|v| !v.is_finite()) {
            return Err(SimulationError::Integration {
                time_s: t_s,
                component: lay.state_name(i),
                value: self.y[i],
                reason: "the state is not finite at the end of a PWM period".to_owned(),
            });
        }
        self.check_chips(t_s)
    }

    /// Under the energy balance, a chip colder than the liquid that feeds it is outside the
    /// model: the vaporisation (16)-(18) goes on taking its latent heat however cold the chip
    /// (nothing in it stops a chip too cold to boil), so a heater that cannot keep up would
    /// take the temperature down without bound. The run stops there, naming the thruster.
    fn check_chips(&self, t_s: f64) -> Result<(), SimulationError> {
        for (c, chan) in self.model.channels().iter().enumerate() {
            if chan.energy.is_none() {
                continue;
            }
            let i = model::channel_index(c, model::channel::CHIP_TEMPERATURE);
            let feed_k = chan.thruster.params().thermal.feed_temperature_k;
            if self.y[i] < feed_k {
                return Err(SimulationError::Integration {
                    time_s: t_s,
                    component: self.model.layout().state_name(i),
                    value: self.y[i],
                    reason: format!(
                        "the chip has cooled below its feed temperature ({feed_k} K): its heater \
                         cannot supply the heat the propellant takes, and the vaporisation model \
                         (16)-(18) has no limit for a chip too cold to boil the liquid \
                         (docs/model.md §4c); give the heater more supply voltage or the \
                         thruster less flow"
                    ),
                });
            }
        }
        Ok(())
    }

    /// The rigid body over one period under the period's mean thruster torque,
    /// `B (impulse increments) / T`: the torque impulse, and so the change of angular
    /// momentum, is exact; the torque's timing inside the 5 ms period is not resolved (the
    /// attitude moves by microradians in that time). Eqs. (8) and (10) are integrated by
    /// [`BodyStepper`] to the scenario's tolerances.
    fn advance_attitude(
        &mut self,
        t0: f64,
        t1: f64,
        impulse0: &[f64; MAX_THRUSTERS],
    ) -> Result<(), SimulationError> {
        let dt = t1 - t0;
        if dt <= 0.0 {
            return Ok(());
        }
        let lay = self.model.layout();
        let mut torque = Vector3::zeros();
        for (c, m) in self.model.mountings().iter().enumerate() {
            torque += m.torque_arm_m * ((self.y[lay.impulse(c)] - impulse0[c]) / dt);
        }
        let mut att = self.y.fixed_rows::<7>(lay.attitude()).into_owned();
        self.body_stepper
            .advance(&self.model.body, torque, t0, t1, &mut att)
            .map_err(|e| SimulationError::from_integration(&e, super::body::component_name))?;
        self.y.fixed_rows_mut::<7>(lay.attitude()).copy_from(&att);
        Ok(())
    }
}

/// A simulation of one scenario, advanced PWM period by PWM period. Cloning it forks the
/// run (state, controllers, integrator and metrics).
///
/// The channels' integration vectors have 8 components, or 12 with energy accounting (the
/// heater, coil, loss and propellant energies as quadratures outside the error norm), when
/// a thruster has `thermal.model = "energy_balance"` or the scenario asks for it
/// (`recorder.energy`): two instances of one engine, so the default pays nothing for it.
#[derive(Clone)]
pub struct Simulation {
    inner: Inner,
}

#[derive(Clone)]
enum Inner {
    Plain(Box<Engine<CH_STATES>>),
    Energy(Box<Engine<CH_STATES_ENERGY>>),
}

macro_rules! each {
    ($self:expr, $e:ident => $body:expr) => {
        match $self {
            Inner::Plain($e) => $body,
            Inner::Energy($e) => $body,
        }
    };
}

impl TryFrom<&Scenario> for Simulation {
    type Error = SimulationError;

    /// Checks `scenario` ([`CheckedScenario::new`]) and sets up its run at t = 0.
    fn try_from(scenario: &Scenario) -> Result<Self, SimulationError> {
        Self::new(&CheckedScenario::new(scenario.clone())?)
    }
}

impl Simulation {
    /// Sets up the run of a checked scenario at t = 0 (the scenario is not checked again;
    /// [`Simulation::try_from`] a [`Scenario`] checks it first).
    ///
    /// # Errors
    ///
    /// [`SimulationError::Scenario`] if a thruster's overrides do not resolve.
    pub fn new(checked: &CheckedScenario) -> Result<Self, SimulationError> {
        let scenario = checked.scenario();
        let inner = if scenario.energy_accounting() {
            Inner::Energy(Box::new(Engine::new(checked)?))
        } else {
            Inner::Plain(Box::new(Engine::new(checked)?))
        };
        Ok(Self { inner })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        each!(&self.inner, e => e.model())
    }

    /// The current state.
    pub fn state(&self) -> &State {
        each!(&self.inner, e => e.state())
    }

    /// Simulated time now, s.
    pub fn time_s(&self) -> f64 {
        each!(&self.inner, e => e.time_s())
    }

    /// Whether the run has reached its duration.
    pub fn finished(&self) -> bool {
        each!(&self.inner, e => e.finished())
    }

    /// Integrator counters so far.
    pub fn stats(&self) -> Stats {
        each!(&self.inner, e => e.stats())
    }

    /// Whether the run accounts for energy (12-component channel vectors).
    pub fn accounts_energy(&self) -> bool {
        matches!(self.inner, Inner::Energy(_))
    }

    /// Runs to the end (or until the observer stops it), then returns the summary.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Integration`] on a numerical failure (naming the time and the
    /// state component), [`SimulationError::Interrupted`] if the observer stops the run.
    pub fn run(&mut self, observer: &mut dyn Observer) -> Result<RunSummary, SimulationError> {
        each!(&mut self.inner, e => e.run(observer))
    }

    /// Advances one PWM period (controllers, recorder, integration over the edges).
    ///
    /// # Errors
    ///
    /// As [`Self::run`].
    pub fn step_period(&mut self, observer: &mut dyn Observer) -> Result<(), SimulationError> {
        each!(&mut self.inner, e => e.step_period(observer))
    }

    /// The summary of the run so far.
    pub fn summary(&self, wall_time_s: f64) -> RunSummary {
        each!(&self.inner, e => e.summary(wall_time_s))
    }

    /// Advances one PWM period for a caller that steps the run itself; stepping to the end
    /// gives [`Self::run`]'s samples and summary, bit for bit.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Request`] if the run has finished; as [`Self::run`].
    pub fn step(&mut self, observer: &mut dyn Observer) -> Result<(), SimulationError> {
        each!(&mut self.inner, e => e.step(observer))
    }

    /// Steps until the run's time is `t_s`, a time on the PWM grid (`k / f_PWM`, or the
    /// run's end) at or after the run's time.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Request`] for a time off the grid (naming the nearest two grid
    /// times), in the past or after the end, before any step; as [`Self::run`].
    pub fn advance_to(&mut self, t_s: f64, observer: &mut dyn Observer) -> Result<(), SimulationError> {
        each!(&mut self.inner, e => e.advance_to(t_s, observer))
    }

    /// Gives `command` at run time, taking effect at the start of the next period exactly as
    /// the same command scheduled at the run's time now would (docs/model.md §8, command
    /// levels).
    ///
    /// # Errors
    ///
    /// [`SimulationError::Scenario`] naming the field under `command` for a bad value;
    /// [`SimulationError::Request`] once the run has finished.
    pub fn command(&mut self, command: Command) -> Result<(), SimulationError> {
        each!(&mut self.inner, e => e.command(command))
    }

    /// The PWM period, s: the step of [`Self::step`] and the grid of [`Self::advance_to`].
    pub fn period_s(&self) -> f64 {
        each!(&self.inner, e => e.period_s())
    }

    /// The sample of the state now (the recorder takes its samples at period starts, when a
    /// sample is due; this is the one it would take at the run's time now), with the coil
    /// voltage of the current duty. Changes nothing.
    pub fn sample_now(&self) -> Sample {
        each!(&self.inner, e => e.sample_at(e.time_s(), &e.voltages_at_start()))
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        each!(&self.inner, e => e.scenario())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_state_fails_the_period_naming_time_and_component() {
        // No scenario makes the state non-finite today (the body and the channels are under
        // error control), so a NaN is planted: the body's integrator meets it first (at the
        // period start), the end-of-period check would otherwise; either names the time and
        // the component, and the run stops instead of carrying it on.
        let mut scenario = Scenario::paper();
        scenario.duration_s = 0.01;
        let mut sim = Engine::<CH_STATES>::new(&CheckedScenario::new(scenario.clone()).unwrap()).unwrap();
        sim.step_period(&mut Discard).unwrap();
        sim.y[model::Layout::PAPER.rate() + 1] = f64::NAN;
        match sim.step_period(&mut Discard) {
            Err(SimulationError::Integration { time_s, component, value, .. }) => {
                assert!((0.005..=0.01).contains(&time_s), "{time_s}");
                assert_eq!(component, "attitude.rate_rad_s[1]");
                assert!(value.is_nan());
            }
            other => panic!("expected a numerical failure, got {other:?}"),
        }
        // The end-of-period check on its own.
        sim.y[model::TANK_LIQUID] = f64::INFINITY;
        let e = sim.check_finite(0.01).unwrap_err().to_string();
        assert!(e.contains("t = 0.01 s") && e.contains("tank.liquid_mass_kg"), "{e}");
    }
}
