//! The one adaptive driver of the error-controlled methods: the step loop, its landing on the
//! interval's end, the FSAL derivative kept between calls, event following (a step observer
//! that may stop the integration), the rejection and failure handling and the step budget.
//! A method ([`Method`]: Dormand-Prince 5(4), Rosenbrock 2(3)) supplies the trial step, its
//! error estimate, its dense output and its step-size controller, as diffsol's `Rk` does for
//! its tableaux.

use nalgebra::SVector;

use super::{
    IntegrationError, OdeSystem, Stats, Tolerances, assert_finite_interval, failure, first_non_finite,
    initial_step, too_many_steps,
};

/// A last step may be stretched by this factor to land on the end instead of leaving a
/// sliver behind.
const STRETCH: f64 = 1.01;

/// The derivative at the end of the last call (first stage of the next step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fsal<const N: usize> {
    t_s: f64,
    y: SVector<f64, N>,
    f: SVector<f64, N>,
}

/// What an adaptive integrator carries from one call to the next: the step-size proposal,
/// the proposal after the first accepted step of the last call, and the FSAL derivative.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct Course<const N: usize> {
    /// The step size (magnitude, s) the next call tries first, if known.
    pub h_next_s: Option<f64>,
    /// The proposal after the first accepted step of the last call.
    pub first_step_s: Option<f64>,
    fsal: Option<Fsal<N>>,
}

impl<const N: usize> Course<N> {
    /// Forgets the FSAL derivative.
    pub fn invalidate_derivative(&mut self) {
        self.fsal = None;
    }

    /// Stores `f`, the derivative at `(t_s, y)`, for a call that starts there.
    pub fn keep_derivative(&mut self, t_s: f64, y: &SVector<f64, N>, f: &SVector<f64, N>) {
        self.fsal = Some(Fsal { t_s, y: *y, f: *f });
    }

    /// `f(t0, y)`: the stored FSAL derivative if it belongs to exactly this point, else a
    /// new evaluation. Checks `y` and `f` for finiteness.
    pub fn derivative_at<S: OdeSystem<N>>(
        &self,
        sys: &S,
        t0_s: f64,
        y: &SVector<f64, N>,
        stats: &mut Stats,
    ) -> Result<SVector<f64, N>, IntegrationError> {
        if let Some((component, value)) = first_non_finite(y) {
            return Err(IntegrationError::NonFinite { time_s: t0_s, component, value });
        }
        if let Some(fsal) = &self.fsal
            && fsal.t_s == t0_s
            && fsal.y == *y
        {
            return Ok(fsal.f);
        }
        let mut f = SVector::zeros();
        sys.rhs(t0_s, y, &mut f);
        stats.rhs_evaluations += 1;
        if let Some((component, value)) = first_non_finite(&f) {
            return Err(IntegrationError::NonFinite { time_s: t0_s, component, value });
        }
        Ok(f)
    }
}

/// One trial step's span and what it may use: from `t` by `h` (signed) to `t_new`, with the
/// tolerances and the counters.
pub(super) struct Trial<'a, const N: usize> {
    pub t: f64,
    pub h: f64,
    pub t_new: f64,
    pub tol: &'a Tolerances<N>,
    pub stats: &'a mut Stats,
}

/// An error-controlled one-step method under [`run`]: its trial step with its error
/// estimate, its dense output, and its step-size controller.
pub(super) trait Method<const N: usize, S: OdeSystem<N>> {
    /// One accepted step with its interpolant.
    type Dense;
    /// The order [`initial_step`] estimates the first step for.
    const INITIAL_STEP_ORDER: i32;

    /// Sets the derivative at the step start, `f(t, y)`.
    fn set_start_derivative(&mut self, f: SVector<f64, N>);
    /// The derivative at the step start.
    fn start_derivative(&self) -> &SVector<f64, N>;
    /// One trial step from `(at.t, y)` of size `at.h` to `at.t_new`: the new state and the
    /// error estimate. `Ok(false)`: the step's matrix is singular (no estimate).
    ///
    /// # Errors
    /// A failure to set the step up (a non-finite Jacobian).
    fn attempt(
        &mut self,
        sys: &S,
        y: &SVector<f64, N>,
        at: &mut Trial<'_, N>,
    ) -> Result<bool, IntegrationError>;
    /// The trial step's new state.
    fn y_new(&self) -> &SVector<f64, N>;
    /// The trial step's error estimate.
    fn error(&self) -> &SVector<f64, N>;
    /// The first non-finite value among the trial step's stages, if any.
    fn first_non_finite_stage(&self) -> Option<(usize, f64)>;
    /// The trial step from `(t, y)` as an accepted step.
    fn dense(&self, t: f64, t_new: f64, h: f64, y: &SVector<f64, N>) -> Self::Dense;
    /// The trial step was accepted: its end becomes the next step's start.
    fn advance(&mut self);
    /// The controller on an accepted step of scaled error `e` and size `h_try`: the proposal
    /// it makes, and the next step (which after a rejection may not grow).
    fn accepted_step(&mut self, e: f64, h_try: f64, after_rejection: bool) -> (f64, f64);
    /// The controller on a rejected step (`singular`: no error estimate): the next size.
    fn rejected_step(&self, e: f64, h_try: f64, singular: bool) -> f64;
}

/// Integrates `y` from `t0_s` to `t1_s` with `method`, landing exactly on `t1_s`. With
/// `DENSE`, `observer` sees every accepted step and may stop the integration there by
/// returning `true` (the step is returned; `y` is its end). On error, `y` holds the last
/// accepted state.
#[allow(clippy::too_many_arguments, clippy::too_many_lines)]
#[inline]
pub(super) fn run<const N: usize, S, M, F, const DENSE: bool>(
    course: &mut Course<N>,
    tol: &Tolerances<N>,
    stats: &mut Stats,
    method: &mut M,
    sys: &S,
    t0_s: f64,
    t1_s: f64,
    y: &mut SVector<f64, N>,
    observer: &mut F,
) -> Result<Option<M::Dense>, IntegrationError>
where
    S: OdeSystem<N>,
    M: Method<N, S>,
    F: FnMut(&M::Dense) -> bool,
{
    assert_finite_interval(t0_s, t1_s);
    method.set_start_derivative(course.derivative_at(sys, t0_s, y, stats)?);
    if t1_s == t0_s {
        return Ok(None);
    }
    let tol = *tol;
    let dir = (t1_s - t0_s).signum();
    course.first_step_s = None;
    let mut h_abs = match course.h_next_s {
        Some(h) => h,
        None => {
            initial_step(sys, &tol, t0_s, t1_s, y, method.start_derivative(), M::INITIAL_STEP_ORDER, stats)
        }
    };
    let mut t = t0_s;
    let mut rejected = false;
    let mut worst_component = 0;
    // Set when the last rejection was for non-finite values: an underflow is then
    // reported as what it is, a state or derivative that cannot be evaluated.
    let mut non_finite: Option<(usize, f64)> = None;
    let mut attempts: u64 = 0;
    loop {
        let remaining = (t1_s - t).abs();
        let mut h_try = h_abs.min(tol.max_step_s);
        if attempts == tol.max_steps {
            return Err(too_many_steps(t, attempts, h_try, worst_component, y));
        }
        attempts += 1;
        // A step that would reach t1 in floating point is the last one, even when the
        // remaining span exceeds the step bound by a rounding error (otherwise the next
        // iteration would face a zero-length remainder).
        let t_reached = t + dir * h_try;
        let reaches = if dir > 0.0 { t_reached >= t1_s } else { t_reached <= t1_s };
        let last = reaches || (remaining <= STRETCH * h_try && remaining <= tol.max_step_s);
        if last {
            h_try = remaining;
        } else if h_try < tol.min_step_s {
            return Err(failure(t, h_try, worst_component, y, non_finite));
        }
        let h = dir * h_try;
        let t_new = if last { t1_s } else { t + h };
        if t_new == t {
            return Err(failure(t, h_try, worst_component, y, non_finite));
        }
        let singular = !method.attempt(sys, y, &mut Trial { t, h, t_new, tol: &tol, stats: &mut *stats })?;
        let e = if singular {
            f64::INFINITY
        } else {
            let se = tol.scaled_error(method.error(), y, method.y_new());
            worst_component = se.worst_component;
            se.rms
        };
        if e <= 1.0 {
            // Accepted (a NaN error compares false and is rejected below).
            let (proposal, h_new) = method.accepted_step(e, h_try, rejected);
            if course.first_step_s.is_none() && !last {
                // The controller's proposal after the first step (a landing step is cut
                // to the interval and says nothing about the step size).
                course.first_step_s = Some(proposal);
            }
            rejected = false;
            stats.accepted_steps += 1;
            let mut stopped = None;
            if DENSE {
                let step = method.dense(t, t_new, h, y);
                if observer(&step) {
                    stopped = Some(step);
                }
            }
            *y = *method.y_new();
            method.advance();
            t = t_new;
            if let Some(step) = stopped {
                course.h_next_s = Some(h_new.min(tol.max_step_s));
                course.keep_derivative(t, y, method.start_derivative());
                return Ok(Some(step));
            }
            if last {
                // A landing step shorter than the proposal says little about the
                // proposal: keep it unless even the short step was hard.
                let keep = if h_new >= h_try { h_new.max(h_abs) } else { h_new };
                course.h_next_s = Some(keep.min(tol.max_step_s));
                break;
            }
            h_abs = h_new.min(tol.max_step_s);
        } else {
            stats.rejected_steps += 1;
            rejected = true;
            non_finite = if singular { None } else { method.first_non_finite_stage() };
            h_abs = method.rejected_step(e, h_try, singular);
            if h_abs < tol.min_step_s {
                if singular {
                    return Err(IntegrationError::SingularMatrix { time_s: t, step_s: h });
                }
                return Err(failure(t, h_abs, worst_component, y, non_finite));
            }
        }
    }
    course.keep_derivative(t1_s, y, method.start_derivative());
    Ok(None)
}

/// The inherent methods every adaptive integrator has on its [`Course`] and counters (one
/// definition; invoked inside `impl Dopri5<N>` and `impl Rosenbrock23<N>`, whose structs
/// have the fields `course` and `stats`).
macro_rules! course_methods {
    () => {
        /// Forgets only the FSAL derivative: the next call re-evaluates `f(t0, y0)` but keeps
        /// the step-size proposal.
        pub fn invalidate_derivative(&mut self) {
            self.course.invalidate_derivative();
        }

        /// The step size (magnitude, s) the next call will try first, if known.
        pub fn proposed_step_s(&self) -> Option<f64> {
            self.course.h_next_s
        }

        /// Replaces the step size the next call tries first (`None`: estimate one).
        pub fn set_proposed_step_s(&mut self, h_s: Option<f64>) {
            self.course.h_next_s = h_s;
        }

        /// The step size the controller proposed after the first accepted step of the last
        /// call (magnitude, s), if that step was not cut short to land on the interval end.
        pub fn first_step_s(&self) -> Option<f64> {
            self.course.first_step_s
        }

        /// Takes over `other`'s course (everything but the counters), adding `work` to the
        /// counters: what `self` would have become doing `other`'s integration.
        pub fn follow(&mut self, other: &Self, work: Stats) {
            let stats = self.stats.plus(work);
            self.clone_from(other);
            self.stats = stats;
        }
    };
}
pub(super) use course_methods;
