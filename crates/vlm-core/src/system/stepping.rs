//! One channel's integrator and its events: the method chosen by the scenario behind one
//! interface ([`Stepper`]), the location of event-function sign changes on a step's dense
//! output, and the keys of the step-size memory of the PWM loop.

use nalgebra::{Const, DimMin, SVector};

use crate::integrators::{
    DenseOutput, IntegrationError, OdeSystem, Stats, Tolerances,
    dopri5::Dopri5,
    events::{crossed, locate},
    rk4,
    rosenbrock::Rosenbrock23,
};
use crate::scenario::Method;
use crate::valve::PlungerMode;

#[derive(Clone)]
pub(super) enum Stepper<const N: usize> {
    Dopri5(Box<Dopri5<N>>),
    Rosenbrock(Box<Rosenbrock23<N>>),
    Rk4 { step_s: f64, stats: Stats },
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
    pub(super) fn new(ip: &crate::scenario::IntegratorParams, tol: Tolerances<N>) -> Self {
        match ip.method {
            Method::Dopri5 => Self::Dopri5(Box::new(Dopri5::new(tol))),
            Method::Rosenbrock => Self::Rosenbrock(Box::new(Rosenbrock23::new(tol))),
            Method::Rk4 => Self::Rk4 { step_s: ip.rk4_step_s, stats: Stats::default() },
        }
    }

    pub(super) fn advance<S: OdeSystem<N>>(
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
    pub(super) fn advance_until<S: OdeSystem<N>, const M: usize>(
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
    pub(super) fn set_proposal(&mut self, h_s: f64) {
        match self {
            Self::Dopri5(s) => s.set_proposed_step_s(Some(h_s)),
            Self::Rosenbrock(s) => s.set_proposed_step_s(Some(h_s)),
            Self::Rk4 { .. } => {}
        }
    }

    /// The first accepted (not interval-cut) step of the last call (adaptive methods).
    pub(super) fn first_step(&self) -> Option<f64> {
        match self {
            Self::Dopri5(s) => s.first_step_s(),
            Self::Rosenbrock(s) => s.first_step_s(),
            Self::Rk4 { .. } => None,
        }
    }

    /// Whether `other` goes on exactly as `self` from the same state and inputs: the same
    /// method in the same internal state, counters aside.
    pub(super) fn same_course(&self, other: &Self) -> bool {
        match (self, other) {
            (Self::Dopri5(a), Self::Dopri5(b)) => a.same_course(b),
            (Self::Rosenbrock(a), Self::Rosenbrock(b)) => a.same_course(b),
            (Self::Rk4 { step_s: a, .. }, Self::Rk4 { step_s: b, .. }) => a.to_bits() == b.to_bits(),
            _ => false,
        }
    }

    /// Takes over `other`'s internal state (not its counters), adding `work` to the counters.
    pub(super) fn follow(&mut self, other: &Self, work: Stats) {
        match (self, other) {
            (Self::Dopri5(a), Self::Dopri5(b)) => a.follow(b, work),
            (Self::Rosenbrock(a), Self::Rosenbrock(b)) => a.follow(b, work),
            (Self::Rk4 { stats, .. }, Self::Rk4 { .. }) => *stats = stats.plus(work),
            _ => unreachable!("steppers of one run share their method"),
        }
    }

    pub(super) fn locates_events(&self) -> bool {
        !matches!(self, Self::Rk4 { .. })
    }

    pub(super) fn discontinuity(&mut self) {
        match self {
            Self::Dopri5(s) => s.invalidate_derivative(),
            Self::Rosenbrock(s) => s.invalidate_derivative(),
            Self::Rk4 { .. } => {}
        }
    }

    pub(super) fn stats(&self) -> Stats {
        match self {
            Self::Dopri5(s) => s.stats,
            Self::Rosenbrock(s) => s.stats,
            Self::Rk4 { stats, .. } => *stats,
        }
    }
}

/// What starts a channel segment: the key of the step-size memory
/// ([`Simulation::integrate_channel`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum SegmentStart {
    /// The start of a PWM period (rising edge, or no edge at zero duty).
    Period,
    /// The channel's falling edge.
    FallingEdge,
    /// Another channel's edge (recorded PWM edges): the segment continues the last one.
    Split,
}

impl SegmentStart {
    /// Its slot in the step-size memory (none for a split: the step continues).
    pub(super) fn memory_slot(self) -> Option<usize> {
        match self {
            Self::Period => Some(0),
            Self::FallingEdge => Some(1),
            Self::Split => None,
        }
    }
}

/// Slots of the step-size memory: period start, falling edge, and an event into each
/// plunger mode ([`event_slot`]).
pub(super) const STEP_MEMORY_SLOTS: usize = 5;

/// The step-size memory's slot of a segment that starts at an event into `mode`.
pub(super) fn event_slot(mode: PlungerMode) -> usize {
    match mode {
        PlungerMode::Seated => 2,
        PlungerMode::Free => 3,
        PlungerMode::AtStop => 4,
    }
}
