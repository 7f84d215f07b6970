//! The channels over one PWM period in partitioned stepping: each on its own integrator
//! through its own edges (or in lock-step where PWM edges are recorded), stopping at every
//! plunger and chamber event.

use super::channel_run::ChannelRun;
use super::{
    CH_STATES, CH_STATES_ENERGY, ChannelHeld, Const, CurrentReference, DimMin, Engine, IntegrationError,
    MAX_THRUSTERS, Observer, PlungerMode, SVector, SegmentStart, SimulationError, Stats, Stepper,
    TANK_LIQUID, TankOverPeriod, Valve, ch, event_slot, model, sharing,
};
use crate::system::channel::Channel;

impl<const C: usize> Engine<C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    /// Every channel over the period through its own falling edge only (nothing is read
    /// between the period's ends, so no channel is split at another's edge): shared with
    /// an identical channel ([`sharing`]), taken from its fit ([`fast`]), or integrated.
    pub(super) fn integrate_channels_own_edges(
        &mut self,
        t0: f64,
        t1: f64,
        falls: &[f64; MAX_THRUSTERS],
        voltage: &[f64; MAX_THRUSTERS],
        tank: &TankOverPeriod,
        yc: &mut [SVector<f64, C>; MAX_THRUSTERS],
    ) -> Result<(), SimulationError> {
        let n = self.n;
        // Nothing is read between the period's ends: each channel runs through its own
        // falling edge only, never split at another channel's. A channel identical to an
        // earlier one in everything that decides its period takes that one's result.
        let source = self.period_sources(yc);
        let mut work = [Stats::default(); MAX_THRUSTERS];
        let mut events = [0u64; MAX_THRUSTERS];
        for c in 0..n {
            if source[c] != sharing::NONE {
                let s = source[c];
                self.repeat_period(c, s, yc, work[s], events[s]);
                continue;
            }
            let start = yc[c];
            if self.try_replay(c, &mut yc[c], tank.p0_pa) {
                continue;
            }
            let (stats0, events0) = (self.channels[c].stepper.stats(), self.events_located);
            let te = falls[c];
            if te.is_finite() {
                self.integrate_channel_named(c, SegmentStart::Period, t0, te, voltage[c], tank, &mut yc[c])?;
                self.integrate_channel_named(c, SegmentStart::FallingEdge, te, t1, 0.0, tank, &mut yc[c])?;
            } else {
                self.integrate_channel_named(c, SegmentStart::Period, t0, t1, voltage[c], tank, &mut yc[c])?;
            }
            work[c] = self.channels[c].stepper.stats().since(stats0);
            events[c] = self.events_located - events0;
            self.record_exact(c, &start, &yc[c], tank.p0_pa, events[c]);
        }

        Ok(())
    }

    /// The period with every channel stopped at every channel's falling edge, where the
    /// recorder samples every channel (`recorder.pwm_edges`).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn integrate_channels_lockstep(
        &mut self,
        t0: f64,
        t1: f64,
        edges: &[(f64, usize)],
        mut voltage: [f64; MAX_THRUSTERS],
        tank: &TankOverPeriod,
        yc: &mut [SVector<f64, C>; MAX_THRUSTERS],
        m_tank0: f64,
        observer: &mut dyn Observer,
    ) -> Result<(), SimulationError> {
        let mut ta = t0;
        let mut starts = [SegmentStart::Period; MAX_THRUSTERS];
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
    pub(super) fn sync_channels(&mut self, yc: &[SVector<f64, C>; MAX_THRUSTERS], m_tank0: f64) {
        let mut drawn = 0.0;
        for (c, v) in yc.iter().enumerate().take(self.n) {
            self.model.store_channel_vector(&mut self.y, c, v);
            if C > CH_STATES {
                for k in 0..4 {
                    self.channels[c].energy_j[k] = v[ch::HEATER_ENERGY + k];
                }
            }
            drawn += v[ch::DRAWN];
        }
        self.y[TANK_LIQUID] = m_tank0 - drawn;
    }

    /// Integrates every channel over `[ta, tb]` (constant coil voltages).
    pub(super) fn integrate_channels(
        &mut self,
        ta: f64,
        tb: f64,
        voltage: &[f64; MAX_THRUSTERS],
        starts: &mut [SegmentStart; MAX_THRUSTERS],
        tank: &TankOverPeriod,
        yc: &mut [SVector<f64, C>; MAX_THRUSTERS],
    ) -> Result<(), SimulationError> {
        if tb <= ta {
            return Ok(());
        }
        for c in 0..self.n {
            let start = std::mem::replace(&mut starts[c], SegmentStart::Split);
            self.integrate_channel_named(c, start, ta, tb, voltage[c], tank, &mut yc[c])?;
        }
        Ok(())
    }

    /// Channel `c` over `[ta, tb]` ([`integrate_channel`] of its run-time state, split where
    /// the tank runs dry), with a failure named after the channel's component.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn integrate_channel_named(
        &mut self,
        c: usize,
        start: SegmentStart,
        ta: f64,
        tb: f64,
        voltage_v: f64,
        tank: &TankOverPeriod,
        y: &mut SVector<f64, C>,
    ) -> Result<(), SimulationError> {
        if tb <= ta {
            return Ok(());
        }
        let name =
            |e: IntegrationError| SimulationError::from_integration(&e, |i| channel_component_name(c, i));
        let (run, chan, events) = (&mut self.channels[c], self.model.channel(c), &mut self.events_located);
        let dry = tank.dry_at_s;
        if ta < dry && dry < tb {
            // The tank runs dry inside the segment: the valve flow stops there.
            let before = Segment { start, ta, tb: dry, voltage_v, tank };
            integrate_channel(run, chan, events, &before, y).map_err(name)?;
            let after = Segment { start: SegmentStart::Split, ta: dry, tb, voltage_v, tank };
            return integrate_channel(run, chan, events, &after, y).map_err(name);
        }
        integrate_channel(run, chan, events, &Segment { start, ta, tb, voltage_v, tank }, y).map_err(name)
    }
}

/// A segment of one channel's period: from `ta` to `tb` at the coil voltage `voltage_v`, the
/// tank as given, started by `start`.
struct Segment<'a> {
    start: SegmentStart,
    ta: f64,
    tb: f64,
    voltage_v: f64,
    tank: &'a TankOverPeriod,
}

/// One channel over a segment, stopping at every event (plunger lift-off and touch-down, the
/// kinks of the chamber model) to switch its plunger mode and restart its integrator there;
/// `events_located` counts them. `y` is in physical coordinates; each segment is integrated
/// with the coil current relative to the closed form of [`CurrentReference`] started at the
/// segment's beginning.
fn integrate_channel<const C: usize>(
    run: &mut ChannelRun<C>,
    chan: &Channel,
    events_located: &mut u64,
    segment: &Segment<'_>,
    y: &mut SVector<f64, C>,
) -> Result<(), IntegrationError>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    {
        let Segment { start, ta, tb, voltage_v, tank } = *segment;
        let held = |mode: Option<PlungerMode>, current: CurrentReference| ChannelHeld {
            channel: chan,
            voltage_v,
            mode,
            p_tank0_pa: tank.p0_pa,
            p_tank_rate_pa_s: tank.rate_pa_s,
            t0_s: tank.t0_s,
            tank_has_liquid: tank.feeds_at(ta),
            current,
        };
        // Without event location: from `t` to `tb` with the mode inferred at each evaluation.
        let unlocated = |stepper: &mut Stepper<C>, t: f64, y: &mut SVector<f64, C>| {
            let cref = CurrentReference::new(&chan.valve, t, y, voltage_v);
            let mut z = cref.to_deviation(t, y);
            stepper.advance(&held(None, cref), t, tb, &mut z)?;
            *y = cref.to_physical(tb, &z);
            project_onto_stops(&chan.valve, y);
            Ok::<(), IntegrationError>(())
        };
        let stepper = &mut run.stepper;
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
            if let Some(h) = slot.and_then(|k| run.step_memory[k]) {
                stepper.set_proposal(h);
            }
            let cref = CurrentReference::new(&chan.valve, t, y, voltage_v);
            let sys = held(Some(mode), cref);
            let events = |t_e: f64, ze: &SVector<f64, C>| {
                chan.events(&cref.to_physical(t_e, ze), voltage_v, mode, sys.tank_pressure_pa(t_e))
            };
            let mut z = cref.to_deviation(t, y);
            let hit = stepper.advance_until(&sys, t, tb, &mut z, &events)?;
            if let (Some(k), Some(h)) = (slot, stepper.first_step()) {
                run.step_memory[k] = Some(h);
            }
            let Some(te) = hit else {
                *y = cref.to_physical(tb, &z);
                run.mode = mode;
                return Ok(());
            };
            *y = cref.to_physical(te, &z);
            *events_located += 1;
            t = te;
            stepper.discontinuity();
            project_onto_stops(&chan.valve, y);
            mode = classify(&sys, t, y);
            slot = Some(event_slot(mode));
        }
        // Too many events: finish the segment with the mode inferred at each evaluation.
        unlocated(stepper, t, y)?;
        run.mode = classify(&held(None, CurrentReference::NONE), tb, y);
        Ok(())
    }
}

pub(super) fn classify<const C: usize>(sys: &ChannelHeld<'_>, t: f64, y: &SVector<f64, C>) -> PlungerMode {
    let chamber = crate::thruster::ChamberState {
        liquid_mass_kg: y[model::channel::LIQUID],
        vapour_mass_kg: y[model::channel::VAPOUR],
        chip_temperature_k: y[model::channel::CHIP_TEMPERATURE],
    };
    let vin = crate::valve::ValveInputs {
        voltage_v: sys.voltage_v,
        inlet_pressure_pa: sys.tank_pressure_pa(t),
        outlet_pressure_pa: sys.channel.thruster.pressure_pa(&chamber),
    };
    let vs = crate::valve::ValveState {
        position_m: y[model::channel::POSITION],
        current_a: y[model::channel::CURRENT],
    };
    sys.channel.valve.classify(&vs, &vin)
}

/// Puts the plunger back inside `[0, x_max]`. Inside a step the seat and the stop are
/// handled by the mode (or, without event location, by [`Valve::rates_constrained`]); a
/// step that crosses a stop leaves the position a little beyond it (nanometres), where it
/// would delay the next lift-off. The projection is applied where the integrator restarts.
pub(super) fn project_onto_stops<const C: usize>(valve: &Valve, y: &mut SVector<f64, C>) {
    let stroke = valve.params().stroke_m;
    y[model::channel::POSITION] = y[model::channel::POSITION].clamp(0.0, stroke);
}

/// The name of component `i` of channel `c`'s integration state (for error messages).
pub(super) fn channel_component_name(c: usize, i: usize) -> String {
    const NAMES: [&str; CH_STATES_ENERGY] = [
        "valve.position_m",
        // The integration variable: the current's deviation from its closed form.
        "valve.current_deviation_a",
        "chamber.liquid_mass_kg",
        "chamber.vapour_mass_kg",
        "chamber.chip_temperature_k",
        "expelled_mass_kg",
        "impulse_n_s",
        "drawn_mass_kg",
        "heater_energy_j",
        "coil_energy_j",
        "loss_energy_j",
        "propellant_energy_j",
    ];
    NAMES.get(i).map_or_else(|| format!("channel[{c}].state[{i}]"), |n| format!("channel[{c}].{n}"))
}
