//! One channel on its own at a constant tank pressure, under a commanded coil voltage, with
//! the plunger contacts and the chamber's kinks located as events: the same scheme as the
//! run loop's partitioned stepping (docs/model.md §9-10: DOPRI5, the coil current relative to
//! its closed form [`CurrentReference`], the plunger mode switched at located events), with
//! the thrust recorded on the steps' dense output.

use nalgebra::{Const, DimMin, SVector};

use crate::integrators::dopri5::{DenseStep, Dopri5};
use crate::integrators::{DenseOutput, IntegrationError, Tolerances, events};
use crate::system::Channel;
use crate::system::model::{ChannelHeld, CurrentReference, channel, channel_absolute_tolerance};
use crate::thruster::ChamberState;
use crate::valve::{PlungerMode, ValveInputs, ValveState};

/// Interior points per accepted step at which the thrust is recorded (besides its end).
const INTERIOR_SAMPLES: usize = 3;
/// Most events located in one call of [`Runner::advance`] before it gives up.
const MAX_EVENTS: usize = 10_000;

/// The integration settings of a characterisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RunnerSettings {
    pub rtol: f64,
    pub atol_scale: f64,
    pub max_step_s: f64,
}

/// One channel's integration from a dry, evacuated start, with its thrust history.
pub(crate) struct Runner<'a, const C: usize> {
    chan: &'a Channel,
    p_tank_pa: f64,
    stepper: Dopri5<C>,
    /// Physical channel vector (the quadratures from 0 at the start).
    pub y: SVector<f64, C>,
    /// Time, s (0 at the start).
    pub t: f64,
    mode: PlungerMode,
    /// First lift-off of the plunger from its seat, s.
    pub lift_off_s: Option<f64>,
    /// The last time the plunger came to rest on its seat, s.
    pub reseated_s: Option<f64>,
    /// `(t, thrust)` at every step end and [`INTERIOR_SAMPLES`] points inside each step.
    pub trace: Vec<(f64, f64)>,
}

impl<'a, const C: usize> Runner<'a, C>
where
    Const<C>: DimMin<Const<C>, Output = Const<C>>,
{
    pub(crate) fn new(chan: &'a Channel, p_tank_pa: f64, chip_temperature_k: f64, s: RunnerSettings) -> Self {
        let mut tol = Tolerances::<C>::uniform(s.rtol, 0.0);
        for (k, a) in channel_absolute_tolerance().iter().enumerate() {
            tol.atol[k] = a * s.atol_scale;
        }
        // Energies (with the chip's energy balance) are quadratures outside the error norm.
        tol.error_components = crate::system::model::CH_STATES;
        let vp = chan.valve.params();
        let ci = channel::CURRENT;
        tol.atol[ci] = tol.atol[ci].max(s.rtol * vp.supply_voltage_v / vp.coil_resistance_ohm);
        tol.max_step_s = s.max_step_s;
        tol.max_steps = 1_000_000;
        let mut y = SVector::<f64, C>::zeros();
        y[channel::CHIP_TEMPERATURE] = chip_temperature_k;
        Self {
            chan,
            p_tank_pa,
            stepper: Dopri5::new(tol),
            y,
            t: 0.0,
            mode: PlungerMode::Seated,
            lift_off_s: None,
            reseated_s: None,
            trace: vec![(0.0, 0.0)],
        }
    }

    /// The thrust at the physical channel vector `y`, N.
    pub(crate) fn thrust_n(&self, y: &SVector<f64, C>, voltage_v: f64) -> f64 {
        let mut d = SVector::<f64, C>::zeros();
        self.chan.rates(y, voltage_v, None, self.p_tank_pa, true, &mut d, None)
    }

    /// The chamber pressure at the physical channel vector `y`, Pa.
    pub(crate) fn chamber_pressure_pa(&self, y: &SVector<f64, C>) -> f64 {
        self.chan.thruster.pressure_pa(&chamber(y))
    }

    /// Whether the plunger is on its seat.
    pub(crate) fn seated(&self) -> bool {
        self.mode == PlungerMode::Seated
    }

    fn classify(&self, y: &SVector<f64, C>, voltage_v: f64) -> PlungerMode {
        let vin = ValveInputs {
            voltage_v,
            inlet_pressure_pa: self.p_tank_pa,
            outlet_pressure_pa: self.chamber_pressure_pa(y),
        };
        self.chan.valve.classify(&valve_state(y), &vin)
    }

    /// Integrates to `t_end_s` under the coil voltage `voltage_v`.
    pub(crate) fn advance(&mut self, t_end_s: f64, voltage_v: f64) -> Result<(), IntegrationError> {
        if t_end_s <= self.t {
            return Ok(());
        }
        let chan = self.chan;
        let p_t = self.p_tank_pa;
        let mut t = self.t;
        let mut y = self.y;
        // The voltage changed: a new segment.
        self.stepper.invalidate_derivative();
        let mut mode = self.classify(&y, voltage_v);
        self.note_mode(mode, t);
        for _ in 0..MAX_EVENTS {
            let cref = CurrentReference::new(&chan.valve, t, &y, voltage_v);
            let sys = ChannelHeld {
                channel: chan,
                voltage_v,
                mode: Some(mode),
                p_tank0_pa: p_t,
                p_tank_rate_pa_s: 0.0,
                t0_s: 0.0,
                tank_has_liquid: true,
                current: cref,
            };
            let events =
                |te: f64, ze: &SVector<f64, C>| chan.events(&cref.to_physical(te, ze), voltage_v, mode, p_t);
            let mut z = cref.to_deviation(t, &y);
            let mut g_start = events(t, &z);
            let mut hit: Option<(f64, SVector<f64, C>)> = None;
            let trace = &mut self.trace;
            let thrust = |ts: f64, zs: &SVector<f64, C>| {
                let mut d = SVector::<f64, C>::zeros();
                chan.rates(&cref.to_physical(ts, zs), voltage_v, Some(mode), p_t, true, &mut d, None)
            };
            self.stepper.integrate_until(&sys, t, t_end_s, &mut z, |step: &DenseStep<C>| {
                let g_end = events(step.t_end_s(), &step.y_end());
                let crossed = events::crossed(&g_start, &g_end);
                let (t_stop, y_stop) = if crossed {
                    events::locate(step, &g_start, &g_end, &events)
                } else {
                    (step.t_end_s(), step.y_end())
                };
                let t0 = step.t_start_s();
                let mut yi = SVector::<f64, C>::zeros();
                for k in 1..=INTERIOR_SAMPLES {
                    let ts = t0 + (t_stop - t0) * k as f64 / (INTERIOR_SAMPLES + 1) as f64;
                    step.interpolate_into(ts, &mut yi);
                    trace.push((ts, thrust(ts, &yi)));
                }
                trace.push((t_stop, thrust(t_stop, &y_stop)));
                if crossed {
                    hit = Some((t_stop, y_stop));
                } else {
                    g_start = g_end;
                }
                crossed
            })?;
            let Some((te, ze)) = hit else {
                y = cref.to_physical(t_end_s, &z);
                break;
            };
            y = cref.to_physical(te, &ze);
            t = te;
            self.stepper.invalidate_derivative();
            let stroke = chan.valve.params().stroke_m;
            y[channel::POSITION] = y[channel::POSITION].clamp(0.0, stroke);
            mode = self.classify(&y, voltage_v);
            self.note_mode(mode, t);
        }
        self.y = y;
        self.t = t_end_s;
        self.mode = mode;
        Ok(())
    }

    fn note_mode(&mut self, mode: PlungerMode, t: f64) {
        if self.mode == PlungerMode::Seated && mode != PlungerMode::Seated && self.lift_off_s.is_none() {
            self.lift_off_s = Some(t);
        }
        if self.mode != PlungerMode::Seated && mode == PlungerMode::Seated {
            self.reseated_s = Some(t);
        }
        self.mode = mode;
    }
}

fn chamber<const C: usize>(y: &SVector<f64, C>) -> ChamberState {
    ChamberState {
        liquid_mass_kg: y[channel::LIQUID],
        vapour_mass_kg: y[channel::VAPOUR],
        chip_temperature_k: y[channel::CHIP_TEMPERATURE],
    }
}

fn valve_state<const C: usize>(y: &SVector<f64, C>) -> ValveState {
    ValveState { position_m: y[channel::POSITION], current_a: y[channel::CURRENT] }
}
