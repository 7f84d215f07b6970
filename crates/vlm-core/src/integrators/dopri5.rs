//! Dormand & Prince 5(4) with PI step-size control and dense output of order 4.
//!
//! J. R. Dormand and P. J. Prince, "A family of embedded Runge-Kutta formulae",
//! *J. Comput. Appl. Math.* 6 (1980) 19-26. The implementation follows E. Hairer's code
//! DOPRI5 (Hairer, Norsett & Wanner, *Solving Ordinary Differential Equations I*, 2nd ed.,
//! Springer 1993, Section II.5 and the appendix):
//!
//! - seven stages, the last one *first same as last* (FSAL): six new right-hand-side
//!   evaluations per step; the derivative at the end of an accepted step is the first
//!   stage of the next one, also across calls of [`Dopri5::integrate`];
//! - local extrapolation: the 5th-order result is advanced, the 4th-order embedded one only
//!   estimates the error, whose norm is the RMS of scaled errors documented on
//!   [`Tolerances`];
//! - PI ("Lund-stabilised") step-size control, `h_new = h / fac` with
//!   `fac = err^(1/5 - 0.75 beta) / err_old^beta / safety` clamped to `1/facmax..1/facmin`
//!   (HNW II, Section IV.2, and DOPRI5), `beta = 0.04`, `safety = 0.9`,
//!   `facmin = 0.2`, `facmax = 10`; after a rejection the step may not grow;
//! - initial step guess of HNW I, Section II.4;
//! - the continuous extension of order 4 of DOPRI5 (HNW I, Section II.6, dense output
//!   coefficients from Shampine, "Some practical Runge-Kutta formulas",
//!   *Math. Comp.* 46 (1986) 135-150, as in DOPRI5's subroutine CONTD5).

// Exact float comparisons are intended here: landing on `t1`, recognising the FSAL point.
#![allow(clippy::float_cmp)]

use nalgebra::SVector;

use super::adaptive::{self, Course, Method, Trial};
use super::{
    DenseOutput, IntegrationError, OdeSystem, Stats, Tolerances, assert_finite_interval, first_non_finite,
    stage_time,
};

// Butcher tableau of Dormand & Prince (1980), HNW I, Table II.5.2 ("DOPRI5").
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
// c6 = c7 = 1.
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// Row 7 = weights b of the 5th-order solution (b2 = 0, b7 = 0): FSAL.
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// e = b - b_hat, b_hat = (5179/57600, 0, 7571/16695, 393/640, -92097/339200, 187/2100, 1/40)
// the 4th-order weights (HNW I, Table II.5.2; e_i as in DOPRI5).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output of order 4 (Shampine 1986; HNW I, Section II.6; DOPRI5 `D1..D7`, d2 = 0).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// PI controller: weight of the previous error (HNW II, Section IV.2; DOPRI5 `BETA`).
const BETA: f64 = 0.04;
/// Exponent of the current error, `1/5 - 0.75 beta` (DOPRI5 `EXPO1`).
const EXPO1: f64 = 0.2 - 0.75 * BETA;
/// Safety factor on the step proposal.
const SAFETY: f64 = 0.9;
/// Smallest ratio `h_new / h`.
const FAC_MIN: f64 = 0.2;
/// Largest ratio `h_new / h`.
const FAC_MAX: f64 = 10.0;
/// Initial (and after [`Dopri5::reset`]) memory of the PI controller (DOPRI5 `FACOLD`).
const FACOLD_INIT: f64 = 1e-4;
/// Floor of that memory (DOPRI5: `FACOLD = MAX(ERR, 1.0D-4)`).
const FACOLD_MIN: f64 = 1e-4;

/// One accepted DOPRI5 step and its continuous extension of order 4.
///
/// `y(t_old + theta h) = r1 + theta (r2 + (1 - theta) (r3 + theta (r4 + (1 - theta) r5)))`
/// (DOPRI5's CONTD5). Exact at both ends of the step; the local error inside the step is
/// `O(h^5)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseStep<const N: usize> {
    t_old_s: f64,
    t_new_s: f64,
    h_s: f64,
    r: [SVector<f64, N>; 5],
    y_new: SVector<f64, N>,
}

impl<const N: usize> DenseStep<N> {
    /// Signed size of the step, s.
    pub fn step_s(&self) -> f64 {
        self.h_s
    }

    /// State at the start of the step.
    pub fn y_start(&self) -> SVector<f64, N> {
        self.r[0]
    }

    fn new(
        t_old_s: f64,
        t_new_s: f64,
        h_s: f64,
        y: &SVector<f64, N>,
        y_new: &SVector<f64, N>,
        k: &[SVector<f64, N>; 7],
    ) -> Self {
        let ydiff = y_new - y;
        let bspl = k[0] * h_s - ydiff;
        let r4 = ydiff - k[6] * h_s - bspl;
        let r5 = (k[0] * D1 + k[2] * D3 + k[3] * D4 + k[4] * D5 + k[5] * D6 + k[6] * D7) * h_s;
        Self { t_old_s, t_new_s, h_s, r: [*y, ydiff, bspl, r4, r5], y_new: *y_new }
    }
}

impl<const N: usize> DenseOutput<N> for DenseStep<N> {
    fn t_start_s(&self) -> f64 {
        self.t_old_s
    }

    fn t_end_s(&self) -> f64 {
        self.t_new_s
    }

    fn y_end(&self) -> SVector<f64, N> {
        self.y_new
    }

    fn interpolate_into(&self, t_s: f64, out: &mut SVector<f64, N>) {
        if t_s == self.t_new_s {
            *out = self.y_new;
            return;
        }
        let theta = (t_s - self.t_old_s) / self.h_s;
        let theta1 = 1.0 - theta;
        let [r1, r2, r3, r4, r5] = &self.r;
        *out = r1 + (r2 + (r3 + (r4 + r5 * theta1) * theta) * theta1) * theta;
    }
}

/// Adaptive Dormand-Prince 5(4) integrator (see the [module](self) documentation).
///
/// Keeps the step-size proposal, the PI controller's memory and the FSAL derivative
/// between calls, so integrating event to event costs no restart as long as the state is
/// continued unchanged. The FSAL derivative is reused only when a call starts at exactly
/// the time and state where the previous one ended; if the right-hand side itself changes
/// at that time (a valve opens), call [`Dopri5::reset`] (or at least
/// [`Dopri5::invalidate_derivative`]) first. No heap allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct Dopri5<const N: usize> {
    /// Tolerances and step limits.
    pub tol: Tolerances<N>,
    /// Counters, summed over calls.
    pub stats: Stats,
    /// The step-size proposal, the first step's proposal and the FSAL derivative.
    course: Course<N>,
    /// `facold^BETA`, the PI controller's memory of the last accepted error
    /// (`facold = max(err, 1e-4)`, DOPRI5), kept raised to its power so that a step costs
    /// one `ln` and two `exp` instead of two `powf`.
    facold_beta: f64,
}

impl<const N: usize> Dopri5<N> {
    /// A fresh integrator with tolerances `tol`.
    #[must_use]
    pub fn new(tol: Tolerances<N>) -> Self {
        Self { tol, stats: Stats::default(), course: Course::default(), facold_beta: FACOLD_INIT.powf(BETA) }
    }

    /// Forgets the step-size proposal, the controller memory and the FSAL derivative
    /// (after a discontinuity of the right-hand side). The counters are kept.
    pub fn reset(&mut self) {
        self.course.h_next_s = None;
        self.facold_beta = FACOLD_INIT.powf(BETA);
        self.course.invalidate_derivative();
    }

    adaptive::course_methods!();

    /// Whether `other` continues exactly as `self` from the same state: everything but the
    /// counters is equal (tolerances, proposal, controller memory, FSAL derivative).
    #[must_use]
    pub fn same_course(&self, other: &Self) -> bool {
        self.course == other.course
            && self.facold_beta.to_bits() == other.facold_beta.to_bits()
            && self.tol == other.tol
    }

    /// Integrates `y` from `t0_s` to `t1_s` (backwards if `t1_s < t0_s`).
    ///
    /// Lands exactly on `t1_s`: the last step is shortened (or stretched by at most 1 %
    /// instead of leaving a sliver) and no right-hand-side evaluation lies beyond `t1_s`.
    ///
    /// # Errors
    ///
    /// - [`IntegrationError::StepSizeUnderflow`] when the error control requires a step
    ///   below `tol.min_step_s` (or one that no longer advances the time), naming the
    ///   component with the largest scaled error and its value at the step start;
    /// - [`IntegrationError::NonFinite`] when `y` at `t0_s` or `f(t0_s, y)` is not finite,
    ///   or when a trial step still yields non-finite values at the smallest step.
    ///
    /// On error, `y` holds the last accepted state.
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite.
    pub fn integrate<S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
    ) -> Result<(), IntegrationError> {
        self.run::<S, _, false>(sys, t0_s, t1_s, y, &mut |_: &DenseStep<N>| false).map(|_| ())
    }

    /// As [`Dopri5::integrate`], calling `observer` after every accepted step with the
    /// step's [`DenseStep`] (interpolate with [`DenseOutput`]).
    ///
    /// # Errors
    ///
    /// As [`Dopri5::integrate`].
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite.
    pub fn integrate_with_observer<S: OdeSystem<N>, F: FnMut(&DenseStep<N>)>(
        &mut self,
        sys: &S,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        mut observer: F,
    ) -> Result<(), IntegrationError> {
        self.run::<S, _, true>(sys, t0_s, t1_s, y, &mut |s: &DenseStep<N>| {
            observer(s);
            false
        })
        .map(|_| ())
    }

    /// As [`Dopri5::integrate`], but `stop` sees every accepted step and may end the
    /// integration there by returning `true`: then `y` holds the state at the end of that
    /// step and the step is returned, so that the caller can locate an event inside it with
    /// [`DenseOutput::interpolate`] and restart from there. `Ok(None)`: `t1_s` reached.
    ///
    /// # Errors
    ///
    /// As [`Dopri5::integrate`].
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite.
    pub fn integrate_until<S: OdeSystem<N>, F: FnMut(&DenseStep<N>) -> bool>(
        &mut self,
        sys: &S,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        mut stop: F,
    ) -> Result<Option<DenseStep<N>>, IntegrationError> {
        self.run::<S, _, true>(sys, t0_s, t1_s, y, &mut stop)
    }

    /// Integrates with `n_steps` equal steps and no error control (for convergence
    /// studies and diagnostics), calling `observer` after every step. Uses and updates
    /// the FSAL derivative and the counters, not the step-size proposal.
    ///
    /// # Errors
    ///
    /// [`IntegrationError::NonFinite`] at the end of the first step with a non-finite
    /// state or derivative (or at `t0_s`).
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite or `n_steps == 0`.
    pub fn integrate_fixed<S: OdeSystem<N>, F: FnMut(&DenseStep<N>)>(
        &mut self,
        sys: &S,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        n_steps: usize,
        mut observer: F,
    ) -> Result<(), IntegrationError> {
        assert_finite_interval(t0_s, t1_s);
        assert!(n_steps > 0, "integrate_fixed needs at least one step");
        let mut k = [SVector::<f64, N>::zeros(); 7];
        k[0] = self.course.derivative_at(sys, t0_s, y, &mut self.stats)?;
        let h = (t1_s - t0_s) / n_steps as f64;
        let mut y_new = SVector::zeros();
        let mut err = SVector::zeros();
        for i in 0..n_steps {
            let t = t0_s + i as f64 * h;
            let t_new = if i + 1 == n_steps { t1_s } else { t0_s + (i + 1) as f64 * h };
            let h_i = t_new - t;
            attempt(sys, t, h_i, t_new, y, &mut k, &mut y_new, &mut err, &mut self.stats);
            for v in [&y_new, &k[6]] {
                if let Some((component, value)) = first_non_finite(v) {
                    return Err(IntegrationError::NonFinite { time_s: t_new, component, value });
                }
            }
            self.stats.accepted_steps += 1;
            observer(&DenseStep::new(t, t_new, h_i, y, &y_new, &k));
            *y = y_new;
            k[0] = k[6];
        }
        self.course.keep_derivative(t1_s, y, &k[0]);
        Ok(())
    }

    fn run<S: OdeSystem<N>, F: FnMut(&DenseStep<N>) -> bool, const DENSE: bool>(
        &mut self,
        sys: &S,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        observer: &mut F,
    ) -> Result<Option<DenseStep<N>>, IntegrationError> {
        let mut method = Dopri5Step {
            k: [SVector::zeros(); 7],
            y_new: SVector::zeros(),
            err: SVector::zeros(),
            facold_beta: &mut self.facold_beta,
        };
        adaptive::run::<N, S, _, F, DENSE>(
            &mut self.course,
            &self.tol,
            &mut self.stats,
            &mut method,
            sys,
            t0_s,
            t1_s,
            y,
            observer,
        )
    }
}

/// A step of the method under [`adaptive::run`]: the stages `k` (`k[0]` the derivative at
/// the start, `k[6]` at the end), the new state and the error estimate, and the PI
/// controller's memory.
struct Dopri5Step<'a, const N: usize> {
    k: [SVector<f64, N>; 7],
    y_new: SVector<f64, N>,
    err: SVector<f64, N>,
    facold_beta: &'a mut f64,
}

impl<const N: usize, S: OdeSystem<N>> Method<N, S> for Dopri5Step<'_, N> {
    type Dense = DenseStep<N>;
    const INITIAL_STEP_ORDER: i32 = 5;

    #[inline]
    fn set_start_derivative(&mut self, f: SVector<f64, N>) {
        self.k[0] = f;
    }

    #[inline]
    fn start_derivative(&self) -> &SVector<f64, N> {
        &self.k[0]
    }

    #[inline]
    fn attempt(
        &mut self,
        sys: &S,
        y: &SVector<f64, N>,
        at: &mut Trial<'_, N>,
    ) -> Result<bool, IntegrationError> {
        attempt(sys, at.t, at.h, at.t_new, y, &mut self.k, &mut self.y_new, &mut self.err, at.stats);
        Ok(true)
    }

    #[inline]
    fn y_new(&self) -> &SVector<f64, N> {
        &self.y_new
    }

    #[inline]
    fn error(&self) -> &SVector<f64, N> {
        &self.err
    }

    #[inline]
    fn first_non_finite_stage(&self) -> Option<(usize, f64)> {
        let k = &self.k;
        [&self.y_new, &k[1], &k[2], &k[3], &k[4], &k[5], &k[6]].into_iter().find_map(first_non_finite)
    }

    #[inline]
    fn dense(&self, t: f64, t_new: f64, h: f64, y: &SVector<f64, N>) -> DenseStep<N> {
        DenseStep::new(t, t_new, h, y, &self.y_new, &self.k)
    }

    #[inline]
    fn advance(&mut self) {
        self.k[0] = self.k[6];
    }

    #[inline]
    fn accepted_step(&mut self, e: f64, h_try: f64, after_rejection: bool) -> (f64, f64) {
        // err^EXPO1 and (next step's) max(err, 1e-4)^BETA from one logarithm.
        let ln_e = e.ln();
        let fac11 = (EXPO1 * ln_e).exp();
        let fac = (fac11 / *self.facold_beta / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
        let proposal = h_try / fac;
        let h_new = if after_rejection { proposal.min(h_try) } else { proposal };
        *self.facold_beta = (BETA * ln_e.max(FACOLD_MIN.ln())).exp();
        (proposal, h_new)
    }

    #[inline]
    fn rejected_step(&self, e: f64, h_try: f64, _singular: bool) -> f64 {
        if e.is_finite() { h_try / (e.powf(EXPO1) / SAFETY).min(1.0 / FAC_MIN) } else { h_try * FAC_MIN }
    }
}

/// One trial step from `(t, y)` with `k[0] = f(t, y)`: fills `k[1..7]` (`k[6]` is the
/// derivative at `(t_new, y_new)`), the 5th-order `y_new` and the error estimate `err`.
#[allow(clippy::too_many_arguments)]
#[inline]
fn attempt<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t: f64,
    h: f64,
    t_new: f64,
    y: &SVector<f64, N>,
    k: &mut [SVector<f64, N>; 7],
    y_new: &mut SVector<f64, N>,
    err: &mut SVector<f64, N>,
    stats: &mut Stats,
) {
    let mut ys = y + k[0] * (h * A21);
    sys.rhs(stage_time(t, C2, h, t_new), &ys, &mut k[1]);
    ys = y + (k[0] * A31 + k[1] * A32) * h;
    sys.rhs(stage_time(t, C3, h, t_new), &ys, &mut k[2]);
    ys = y + (k[0] * A41 + k[1] * A42 + k[2] * A43) * h;
    sys.rhs(stage_time(t, C4, h, t_new), &ys, &mut k[3]);
    ys = y + (k[0] * A51 + k[1] * A52 + k[2] * A53 + k[3] * A54) * h;
    sys.rhs(stage_time(t, C5, h, t_new), &ys, &mut k[4]);
    ys = y + (k[0] * A61 + k[1] * A62 + k[2] * A63 + k[3] * A64 + k[4] * A65) * h;
    sys.rhs(t_new, &ys, &mut k[5]);
    *y_new = y + (k[0] * A71 + k[2] * A73 + k[3] * A74 + k[4] * A75 + k[5] * A76) * h;
    sys.rhs(t_new, y_new, &mut k[6]);
    *err = (k[0] * E1 + k[2] * E3 + k[3] * E4 + k[4] * E5 + k[5] * E6 + k[6] * E7) * h;
    stats.rhs_evaluations += 6;
}
