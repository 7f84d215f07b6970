//! The PWM period map of one valve + thruster channel, `x_{k+1} = Phi(x_k, d_k, P_k, p_t)`:
//! the channel state at the start of one PWM period carried to the start of the next under
//! duty `d_k`, heater power `P_k` and tank pressure `p_t`, with the period means of what the
//! channel delivers. It is what `vlm.linearize` differentiates (docs/model.md §10b).
//!
//! One period is integrated exactly as the run loop integrates a channel in partitioned
//! stepping ([`super::simulation`]): the coil on over `[0, d T]` and off over `[d T, T]`
//! (the falling edge is a segment end, never inside a step), each segment with the coil
//! current relative to its closed form ([`CurrentReference`]), the plunger's contact events
//! and the chamber model's kinks located on the dense output and restarted from, and the
//! plunger projected onto its stops where the integrator restarts. What differs from a run:
//! the tank pressure is an input held constant over the period (in a run it falls by about
//! 1e-5 relative per period), the heater power is an input held constant (or the scenario's
//! own heater law), every call starts its integrator afresh (no step-size memory: the map is
//! a deterministic function of its arguments, which finite differences need), and the
//! tolerances are the caller's. A call allocates (its integrator, a copy of the channel):
//! it is a tool for linearisation, outside the run loop.

use nalgebra::SVector;

use super::channel::{CHANNEL_STATES, Channel};
use super::model::{self, CH_STATES, ChannelHeld, CurrentReference, ch, channel_absolute_tolerance};
use super::simulation::{Simulation, SimulationError};
use super::stepping::Stepper;
use crate::control::HeaterDrive;
use crate::integrators::{IntegrationError, OdeSystem, Tolerances};
use crate::scenario::{IntegratorParams, Scenario};
use crate::thruster::ChamberState;
use crate::valve::{PlungerMode, Valve, ValveInputs, ValveState};

/// Components of the map's integration vector: the channel vector with the energies
/// ([`model::CH_STATES_ENERGY`]) and two more quadratures, `integral p1 dt` and
/// `integral T_n dt`.
const MAP_STATES: usize = model::CH_STATES_ENERGY + 2;
/// Index of `integral p1 dt`, Pa s.
const PRESSURE_INTEGRAL: usize = model::CH_STATES_ENERGY;
/// Index of `integral T_n dt`, K s.
const TEMPERATURE_INTEGRAL: usize = model::CH_STATES_ENERGY + 1;

type MapVector = SVector<f64, MAP_STATES>;

/// The channel state of the map, `[x, i, m_l, m_v, T_n]` ([`super::CHANNEL_STATE_NAMES`]).
pub type PeriodState = SVector<f64, CHANNEL_STATES>;

/// One period of the map: the state at its end and the means over it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodOutcome {
    /// The channel state at the period's end.
    pub state: PeriodState,
    /// Mean thrust, N (the impulse over the period divided by `T`).
    pub mean_thrust_n: f64,
    /// Mean liquid flow through the valve `m1`, kg/s.
    pub mean_valve_mass_flow_kg_s: f64,
    /// Mean nozzle mass flow `m3`, kg/s.
    pub mean_nozzle_mass_flow_kg_s: f64,
    /// Mean chamber pressure `p1`, Pa.
    pub mean_chamber_pressure_pa: f64,
    /// Mean chip temperature, K.
    pub mean_chip_temperature_k: f64,
    /// Mean heater power, W.
    pub mean_heater_power_w: f64,
    /// Events located in the period (plunger contacts, chamber-model kinks).
    pub events: u64,
}

/// The period map of one channel of a scenario.
#[derive(Debug, Clone)]
pub struct PeriodMap {
    channel: Channel,
    /// The scenario's heater drive of this channel (used when no power is given).
    drive: HeaterDrive,
    integrator: IntegratorParams,
    tolerances: Tolerances<MAP_STATES>,
    period_s: f64,
    supply_v: f64,
}

/// The channel with its coil voltage and plunger mode held, and the two mean quadratures.
struct WithMeans<'a> {
    held: ChannelHeld<'a>,
}

impl OdeSystem<MAP_STATES> for WithMeans<'_> {
    #[inline]
    fn rhs(&self, t_s: f64, z: &MapVector, dzdt: &mut MapVector) {
        OdeSystem::<MAP_STATES>::rhs(&self.held, t_s, z, dzdt);
        let chamber = ChamberState { liquid_mass_kg: z[2], vapour_mass_kg: z[3], chip_temperature_k: z[4] };
        dzdt[PRESSURE_INTEGRAL] = self.held.channel.thruster.pressure_pa(&chamber);
        dzdt[TEMPERATURE_INTEGRAL] = z[model::channel::CHIP_TEMPERATURE];
    }
}

impl PeriodMap {
    /// The map of channel `thruster` of `scenario` (its valve, thruster and heater drive with
    /// that thruster's overrides merged in), integrated with the scenario's method at
    /// relative tolerance `rtol` and the simulator's absolute tolerances times `atol_scale`
    /// (`None`: the scenario's values).
    ///
    /// # Errors
    ///
    /// [`SimulationError::Scenario`] if the scenario is invalid or `thruster` is not one of
    /// its thrusters, or `rtol` / `atol_scale` are out of range (the message names them).
    pub fn new(
        scenario: &Scenario,
        thruster: usize,
        rtol: Option<f64>,
        atol_scale: Option<f64>,
    ) -> Result<Self, SimulationError> {
        let sim = Simulation::try_from(scenario)?;
        let n = sim.model().channels().len();
        let bad = |field: &str, value: String, allowed: &str| {
            SimulationError::Scenario(crate::scenario::ScenarioError::from(
                crate::validate::ParameterError::new(format!("period_map.{field}"), value, allowed),
            ))
        };
        if thruster >= n {
            return Err(bad("thruster", thruster.to_string(), &format!("must be 0 to {}", n - 1)));
        }
        let mut ip = scenario.integrator;
        if let Some(r) = rtol {
            if !(r.is_finite() && (1e-14..=1e-1).contains(&r)) {
                return Err(bad("rtol", r.to_string(), "must be in [1e-14, 0.1]"));
            }
            ip.rtol = r;
        }
        if let Some(a) = atol_scale {
            if !(a.is_finite() && a > 0.0) {
                return Err(bad("atol_scale", a.to_string(), "must be finite and > 0"));
            }
            ip.atol_scale = a;
        }
        let channel = sim.model().channel(thruster).clone();
        let f_pwm_hz = scenario.valve.pwm_frequency_hz;
        let supply_v = channel.valve.params().supply_voltage_v;
        // The run loop's channel tolerances (`Engine::channel_stepper`), the quadratures
        // outside the error norm.
        let mut tol = Tolerances::<MAP_STATES>::uniform(ip.rtol, 0.0);
        for (k, a) in channel_absolute_tolerance().iter().enumerate() {
            tol.atol[k] = a * ip.atol_scale;
        }
        tol.error_components = CH_STATES;
        let i_scale_a = supply_v / channel.valve.params().coil_resistance_ohm;
        let ci = model::channel::CURRENT;
        tol.atol[ci] = tol.atol[ci].max(ip.rtol * i_scale_a);
        tol.max_step_s = ip.max_step_s;
        tol.max_steps = 50_000u64.max((2.0 / (f_pwm_hz * ip.max_step_s)).ceil() as u64);
        Ok(Self {
            drive: channel.heater,
            channel,
            integrator: ip,
            tolerances: tol,
            period_s: 1.0 / f_pwm_hz,
            supply_v,
        })
    }

    /// The PWM period `T`, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// The channel.
    pub fn channel(&self) -> &Channel {
        &self.channel
    }

    /// The thrust, N, and the chamber pressure, Pa, at state `x` (what the valve's PI
    /// controller samples at a period start).
    pub fn thrust_and_pressure(&self, x: &PeriodState, tank_pressure_pa: f64) -> (f64, f64) {
        let mut d = PeriodState::zeros();
        let o = self.channel.rhs(x, 0.0, tank_pressure_pa, &mut d);
        (o.thrust_n, o.chamber_pressure_pa)
    }

    /// One period from state `x` at duty `duty` (in `[0, 1]`) with heater power
    /// `heater_power_w` held over it (`None`: the scenario's heater law, a function of the
    /// chip temperature; a sampled PI drive has no law of its own and needs a power) and the
    /// tank pressure `tank_pressure_pa`.
    ///
    /// # Errors
    ///
    /// [`SimulationError::Integration`] if the integration fails (naming the time in the
    /// period and the component); [`SimulationError::Scenario`] for an argument out of range.
    pub fn advance(
        &self,
        x: &PeriodState,
        duty: f64,
        heater_power_w: Option<f64>,
        tank_pressure_pa: f64,
    ) -> Result<PeriodOutcome, SimulationError> {
        let bad = |field: &str, value: f64, allowed: &str| {
            SimulationError::Scenario(crate::scenario::ScenarioError::from(
                crate::validate::ParameterError::new(format!("period_map.{field}"), value, allowed),
            ))
        };
        if !(duty.is_finite() && (0.0..=1.0).contains(&duty)) {
            return Err(bad("duty", duty, "must be in [0, 1]"));
        }
        if !(tank_pressure_pa.is_finite() && tank_pressure_pa >= 0.0) {
            return Err(bad("tank_pressure_pa", tank_pressure_pa, "must be finite and >= 0"));
        }
        let mut channel = self.channel.clone();
        match heater_power_w {
            Some(p) if p.is_finite() && p >= 0.0 => {
                channel.heater = HeaterDrive::ConstantPower { power_w: p }
            }
            Some(p) => return Err(bad("heater_power_w", p, "must be finite and >= 0")),
            None if matches!(self.drive, HeaterDrive::Pi { .. }) => {
                return Err(bad(
                    "heater_power_w",
                    f64::NAN,
                    "the scenario's heater drive is a sampled PI (no power law of its own): give a power",
                ));
            }
            None => {}
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(bad(super::CHANNEL_STATE_NAMES[i], x[i], "the state must be finite"));
        }
        let mut y = MapVector::zeros();
        y.fixed_rows_mut::<CHANNEL_STATES>(0).copy_from(x);
        let stroke = channel.valve.params().stroke_m;
        y[model::channel::POSITION] = y[model::channel::POSITION].clamp(0.0, stroke);
        let t_fall = duty * self.period_s;
        let mut stepper = Stepper::<MAP_STATES>::new(&self.integrator, self.tolerances);
        let mut events = 0;
        let name = |e: &IntegrationError| {
            SimulationError::from_period_map(e, |i| {
                super::CHANNEL_STATE_NAMES
                    .get(i)
                    .map_or_else(|| format!("quadrature[{i}]"), |s| (*s).to_owned())
            })
        };
        if duty > 0.0 {
            let end = t_fall.min(self.period_s);
            events +=
                integrate_segment(&channel, &mut stepper, 0.0, end, self.supply_v, tank_pressure_pa, &mut y)
                    .map_err(|e| name(&e))?;
        }
        if t_fall < self.period_s {
            events += integrate_segment(
                &channel,
                &mut stepper,
                t_fall,
                self.period_s,
                0.0,
                tank_pressure_pa,
                &mut y,
            )
            .map_err(|e| name(&e))?;
        }
        let t = self.period_s;
        Ok(PeriodOutcome {
            state: y.fixed_rows::<CHANNEL_STATES>(0).into_owned(),
            mean_thrust_n: y[ch::IMPULSE] / t,
            mean_valve_mass_flow_kg_s: y[ch::DRAWN] / t,
            mean_nozzle_mass_flow_kg_s: y[ch::EXPELLED] / t,
            mean_chamber_pressure_pa: y[PRESSURE_INTEGRAL] / t,
            mean_chip_temperature_k: y[TEMPERATURE_INTEGRAL] / t,
            mean_heater_power_w: y[ch::HEATER_ENERGY] / t,
            events,
        })
    }
}

impl SimulationError {
    /// An integration failure of the period map, with the component named by `name`.
    fn from_period_map(e: &IntegrationError, name: impl Fn(usize) -> String) -> Self {
        let (time_s, component, value) = match *e {
            IntegrationError::StepSizeUnderflow { time_s, component, value, .. }
            | IntegrationError::TooManySteps { time_s, component, value, .. }
            | IntegrationError::NonFinite { time_s, component, value } => (time_s, component, value),
            IntegrationError::SingularMatrix { time_s, .. } => (time_s, usize::MAX, f64::NAN),
        };
        let component = if component == usize::MAX { "iteration matrix".to_owned() } else { name(component) };
        Self::Integration {
            time_s,
            component: format!("period map: {component}"),
            value,
            reason: e.to_string(),
        }
    }
}

/// The plunger mode at `y` under `voltage_v` and tank pressure `p_t` ([`Valve::classify`]).
fn classify(channel: &Channel, y: &MapVector, voltage_v: f64, p_t: f64) -> PlungerMode {
    let chamber = ChamberState { liquid_mass_kg: y[2], vapour_mass_kg: y[3], chip_temperature_k: y[4] };
    let vin = ValveInputs {
        voltage_v,
        inlet_pressure_pa: p_t,
        outlet_pressure_pa: channel.thruster.pressure_pa(&chamber),
    };
    let vs = ValveState { position_m: y[model::channel::POSITION], current_a: y[model::channel::CURRENT] };
    channel.valve.classify(&vs, &vin)
}

/// Puts the plunger back inside `[0, x_max]` where the integrator restarts (as the run loop
/// does).
fn project(valve: &Valve, y: &mut MapVector) {
    let stroke = valve.params().stroke_m;
    y[model::channel::POSITION] = y[model::channel::POSITION].clamp(0.0, stroke);
}

/// One segment `[ta, tb]` at constant coil voltage, stopping at every event to switch the
/// plunger mode and restart (the run loop's `integrate_channel`). Returns the events
/// located.
fn integrate_segment(
    channel: &Channel,
    stepper: &mut Stepper<MAP_STATES>,
    ta: f64,
    tb: f64,
    voltage_v: f64,
    p_t: f64,
    y: &mut MapVector,
) -> Result<u64, IntegrationError> {
    let held = |mode: Option<PlungerMode>, current: CurrentReference| WithMeans {
        held: ChannelHeld {
            channel,
            voltage_v,
            mode,
            p_tank0_pa: p_t,
            p_tank_rate_pa_s: 0.0,
            t0_s: 0.0,
            tank_has_liquid: true,
            current,
        },
    };
    stepper.discontinuity();
    if !stepper.locates_events() {
        let cref = CurrentReference::new(&channel.valve, ta, y, voltage_v);
        let mut z = cref.to_deviation(ta, y);
        stepper.advance(&held(None, cref), ta, tb, &mut z)?;
        *y = cref.to_physical(tb, &z);
        project(&channel.valve, y);
        return Ok(0);
    }
    let mut t = ta;
    let mut mode = classify(channel, y, voltage_v, p_t);
    let mut located = 0;
    for _ in 0..1000 {
        let cref = CurrentReference::new(&channel.valve, t, y, voltage_v);
        let sys = held(Some(mode), cref);
        let events =
            |t_e: f64, ze: &MapVector| channel.events(&cref.to_physical(t_e, ze), voltage_v, mode, p_t);
        let mut z = cref.to_deviation(t, y);
        let hit = stepper.advance_until(&sys, t, tb, &mut z, &events)?;
        let Some(te) = hit else {
            *y = cref.to_physical(tb, &z);
            return Ok(located);
        };
        *y = cref.to_physical(te, &z);
        located += 1;
        t = te;
        stepper.discontinuity();
        project(&channel.valve, y);
        mode = classify(channel, y, voltage_v, p_t);
    }
    // Too many events: finish with the mode inferred at each evaluation.
    let cref = CurrentReference::new(&channel.valve, t, y, voltage_v);
    let mut z = cref.to_deviation(t, y);
    stepper.advance(&held(None, cref), t, tb, &mut z)?;
    *y = cref.to_physical(tb, &z);
    project(&channel.valve, y);
    Ok(located)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_map_is_the_run_loop_over_one_period() {
        // One thruster at an open-loop duty from the dry start: the run's channel state
        // after the first period against the map's, bit for bit (the same integration; in
        // the first period the run's tank pressure is constant too, its previous draw being
        // zero).
        let mut sc = Scenario::paper();
        sc.duration_s = 0.005;
        sc.commands = vec![crate::scenario::Command::Duty { at_s: 0.0, duty: vec![0.4, 0.0, 0.0, 0.0] }];
        let mut sim = Simulation::try_from(&sc).unwrap();
        sim.step_period(&mut super::super::simulation::Discard).unwrap();
        let map = PeriodMap::new(&sc, 0, None, None).unwrap();
        let p_t = sc.tank.initial_pressure_pa;
        let x0 = Channel::initial_state(sc.initial.chip_temperature_k);
        let out = map.advance(&x0, 0.4, None, p_t).unwrap();
        let y = sim.state();
        for k in 0..CHANNEL_STATES {
            assert_eq!(
                out.state[k],
                y[model::channel_index(0, k)],
                "{}",
                super::super::CHANNEL_STATE_NAMES[k]
            );
        }
        let lay = sim.model().layout();
        // The impulse quadrature too (divided by T and multiplied back: an ulp).
        let impulse = y[lay.impulse(0)];
        assert!((out.mean_thrust_n * map.period_s() - impulse).abs() <= 4.0 * f64::EPSILON * impulse);
        assert!(out.mean_thrust_n > 0.0 && out.events > 0);
    }

    #[test]
    fn bad_arguments_are_named() {
        let sc = Scenario::paper();
        assert!(PeriodMap::new(&sc, 9, None, None).unwrap_err().to_string().contains("thruster"));
        let map = PeriodMap::new(&sc, 0, Some(1e-9), None).unwrap();
        let x0 = Channel::initial_state(400.0);
        let e = map.advance(&x0, 1.5, None, 5e5).unwrap_err().to_string();
        assert!(e.contains("duty") && e.contains("1.5"), "{e}");
        let e = map.advance(&x0, 0.5, Some(-1.0), 5e5).unwrap_err().to_string();
        assert!(e.contains("heater_power_w"), "{e}");
    }
}
