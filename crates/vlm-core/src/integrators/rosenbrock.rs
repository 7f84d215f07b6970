//! L-stable linearly implicit Rosenbrock-W method of order 2(3) for stiff problems.
//!
//! The formula of MATLAB's `ode23s`: L. F. Shampine and M. W. Reichelt, "The MATLAB ODE
//! Suite", *SIAM J. Sci. Comput.* 18 (1997) 1-22, Section 3.1 (a modified Rosenbrock
//! formula of Wolfbrandt's type). With `W = I - h d J`, `J ~ df/dy`, `T ~ df/dt`:
//!
//! ```text
//! F0 = f(t, y)
//! k1 = W^-1 (F0 + h d T)
//! F1 = f(t + h/2, y + h/2 k1)
//! k2 = W^-1 (F1 - k1) + k1
//! y_new = y + h k2                                        (order 2, advanced)
//! F2 = f(t + h, y_new)
//! k3 = W^-1 (F2 - e32 (k2 - F1) - 2 (k1 - F0) + h d T)
//! err = h/6 (k1 - 2 k2 + k3)                              (order-3 error estimate)
//! d = 1 / (2 + sqrt 2),  e32 = 6 + sqrt 2
//! ```
//!
//! Properties (Shampine & Reichelt 1997):
//!
//! - the solution is of order 2 and it stays order 2 for any approximation `J` (a
//!   W-method), so a finite-difference Jacobian costs no order; the error estimate is the
//!   difference to a 3rd-order result and needs a good `J`;
//! - L-stable: the stability function is `R(z) = (1 + (1 - 2d) z) / (1 - d z)^2` (the
//!   `z^2` term of the numerator vanishes for `d = 1 - 1/sqrt 2`), so `R(-inf) = 0`;
//! - FSAL: `F2` is `F0` of the next step, two new right-hand-side evaluations and three
//!   solves with one LU factorisation of `W` per attempt;
//! - a continuous extension of order 2 from `k1`, `k2` (`ntrp23s` of the MATLAB suite):
//!   `y(t + s h) = y + h (s (1 - s) / (1 - 2d) k1 + s (s - 2d) / (1 - 2d) k2)`.
//!
//! Stiff accuracy: in the stiff limit of problems like Prothero-Robinson
//! ([`crate::test_models::ProtheroRobinson`]) the local error drops to `O(h^2)` (the
//! order reduction of Rosenbrock methods, Hairer & Wanner II, Section IV.15), so the
//! steps there scale like `tol^(1/2)`: still accuracy-limited and independent of the
//! stiffness, but smaller than on a non-stiff problem of the same smoothness.
//!
//! Jacobian policy: `J` and `T` are evaluated once at the start point of every step and
//! kept for the retries of a rejected step (same point, only `W` is refactored with the
//! smaller `h`); after an accepted step they are re-evaluated. The default
//! [`FiniteDifference`] strategy costs `N + 1` right-hand-side evaluations for that
//! (`N` for `J`, one for `T`); [`Analytic`] asks the system ([`Jacobian`]).
//!
//! Step-size control: elementary, `h_new = h * clamp(0.9 err^(-1/3), 0.2, 5)`, no growth
//! right after a rejection. The error norm is the RMS of scaled errors documented on
//! [`Tolerances`]. A singular `W` is a rejection with the step halved; only when that
//! reaches `tol.min_step_s` is it reported as [`IntegrationError::SingularMatrix`].

// Exact float comparisons are intended here: landing on `t1`, recognising the FSAL point.
#![allow(clippy::float_cmp)]

use nalgebra::{Const, DimMin, SMatrix, SVector};

use super::adaptive::{self, Course, Method, Trial};
use super::{
    DenseOutput, IntegrationError, Jacobian, OdeSystem, Stats, Tolerances, assert_finite_interval,
    first_non_finite, stage_time,
};

/// `d = 1 / (2 + sqrt 2)` (Shampine & Reichelt 1997, Section 3.1).
const D: f64 = 0.292_893_218_813_452_5; // = 1 - 1/sqrt(2)
/// `e32 = 6 + sqrt 2` (Shampine & Reichelt 1997, Section 3.1).
const E32: f64 = 7.414_213_562_373_095;
/// Safety factor on the step proposal.
const SAFETY: f64 = 0.9;
/// Smallest ratio `h_new / h`.
const FAC_MIN: f64 = 0.2;
/// Largest ratio `h_new / h`.
const FAC_MAX: f64 = 5.0;
/// Step reduction after a singular iteration matrix.
const FAC_SINGULAR: f64 = 0.5;

/// Where a Jacobian is wanted: the step start and what is known there.
#[derive(Debug, Clone, Copy)]
pub struct LinearisationPoint<'a, const N: usize> {
    /// Time, s.
    pub t_s: f64,
    /// State.
    pub y: &'a SVector<f64, N>,
    /// `f(t, y)`.
    pub f: &'a SVector<f64, N>,
    /// The signed step about to be tried, s: a difference in time must stay inside it.
    pub h_s: f64,
    /// The integrator's tolerances (scale of the difference increments).
    pub tol: &'a Tolerances<N>,
}

/// How [`Rosenbrock23`] obtains `J = df/dy` and `T = df/dt`.
pub trait JacobianStrategy<const N: usize, S: OdeSystem<N> + ?Sized> {
    /// Writes `J` into `jac` and `T` into `dfdt` at `at`; returns the number of
    /// right-hand-side evaluations spent.
    fn evaluate(
        &self,
        sys: &S,
        at: &LinearisationPoint<'_, N>,
        jac: &mut SMatrix<f64, N, N>,
        dfdt: &mut SVector<f64, N>,
    ) -> u64;
}

/// Forward-difference Jacobian, for any [`OdeSystem`].
///
/// Column `j` is `(f(t, y + delta_j e_j) - f(t, y)) / delta_j` with
/// `delta_j = sqrt(eps) * max(|y_j|, atol_j / rtol)` (`atol_j / rtol` is the magnitude
/// below which the error norm treats the component as absolute; `atol_j` if `rtol == 0`,
/// and 1 if that is zero too), rounded so that `y_j + delta_j` is exact. `df/dt` is the
/// forward difference over `delta_t = min(sqrt(eps) * max(|t|, |h|), |h|)` in the
/// direction of the step, so it never evaluates outside the step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FiniteDifference;

/// The system's own Jacobian ([`Jacobian`]); `df/dt` by a forward difference (as in
/// [`FiniteDifference`]) when [`Jacobian::time_derivative`] returns `false`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Analytic;

fn fd_time_derivative<const N: usize, S: OdeSystem<N> + ?Sized>(
    sys: &S,
    at: &LinearisationPoint<'_, N>,
    dfdt: &mut SVector<f64, N>,
) -> u64 {
    let h_abs = at.h_s.abs();
    let dt = (f64::EPSILON.sqrt() * at.t_s.abs().max(h_abs)).min(h_abs);
    let tp = at.t_s + dt.copysign(at.h_s);
    let dt = tp - at.t_s;
    if dt == 0.0 {
        dfdt.fill(0.0);
        return 0;
    }
    sys.rhs(tp, at.y, dfdt);
    *dfdt -= at.f;
    *dfdt /= dt;
    1
}

impl<const N: usize, S: OdeSystem<N> + ?Sized> JacobianStrategy<N, S> for FiniteDifference {
    fn evaluate(
        &self,
        sys: &S,
        at: &LinearisationPoint<'_, N>,
        jac: &mut SMatrix<f64, N, N>,
        dfdt: &mut SVector<f64, N>,
    ) -> u64 {
        let sqrt_eps = f64::EPSILON.sqrt();
        let mut yp = *at.y;
        let mut fp = SVector::<f64, N>::zeros();
        for j in 0..N {
            let yj = at.y[j];
            let threshold = if at.tol.rtol > 0.0 { at.tol.atol[j] / at.tol.rtol } else { at.tol.atol[j] };
            let mut scale = yj.abs().max(threshold);
            if !(scale > 0.0 && scale.is_finite()) {
                scale = 1.0;
            }
            yp[j] = yj + sqrt_eps * scale;
            let delta = yp[j] - yj;
            sys.rhs(at.t_s, &yp, &mut fp);
            jac.set_column(j, &((fp - at.f) / delta));
            yp[j] = yj;
        }
        N as u64 + fd_time_derivative(sys, at, dfdt)
    }
}

impl<const N: usize, S: Jacobian<N> + ?Sized> JacobianStrategy<N, S> for Analytic {
    fn evaluate(
        &self,
        sys: &S,
        at: &LinearisationPoint<'_, N>,
        jac: &mut SMatrix<f64, N, N>,
        dfdt: &mut SVector<f64, N>,
    ) -> u64 {
        sys.jacobian(at.t_s, at.y, jac);
        if sys.time_derivative(at.t_s, at.y, dfdt) { 0 } else { fd_time_derivative(sys, at, dfdt) }
    }
}

/// One accepted step of [`Rosenbrock23`] and its continuous extension of order 2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RosenbrockDenseStep<const N: usize> {
    t_old_s: f64,
    t_new_s: f64,
    h_s: f64,
    y: SVector<f64, N>,
    k1: SVector<f64, N>,
    k2: SVector<f64, N>,
    y_new: SVector<f64, N>,
}

impl<const N: usize> RosenbrockDenseStep<N> {
    /// Signed size of the step, s.
    pub fn step_s(&self) -> f64 {
        self.h_s
    }

    /// State at the start of the step.
    pub fn y_start(&self) -> SVector<f64, N> {
        self.y
    }
}

impl<const N: usize> DenseOutput<N> for RosenbrockDenseStep<N> {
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
        // MATLAB ntrp23s (Shampine & Reichelt 1997).
        let s = (t_s - self.t_old_s) / self.h_s;
        let p1 = s * (1.0 - s) / (1.0 - 2.0 * D);
        let p2 = s * (s - 2.0 * D) / (1.0 - 2.0 * D);
        *out = self.y + (self.k1 * p1 + self.k2 * p2) * self.h_s;
    }
}

/// Adaptive Rosenbrock-W 2(3) integrator for stiff problems (`ode23s`; see the
/// [module](self) documentation).
///
/// Keeps the step-size proposal and the FSAL derivative between calls, reusing the
/// derivative only when a call starts at exactly the time and state where the previous
/// one ended; call [`Rosenbrock23::reset`] (or [`Rosenbrock23::invalidate_derivative`])
/// when the right-hand side changes there. No heap allocation: the Jacobian and the LU
/// factors are fixed-size nalgebra matrices.
///
/// The methods that solve need `Const<N>: DimMin<Const<N>, Output = Const<N>>` (nalgebra's
/// fixed-size LU); it holds for every concrete `N`, generic callers repeat the bound.
#[derive(Debug, Clone, PartialEq)]
pub struct Rosenbrock23<const N: usize> {
    /// Tolerances and step limits.
    pub tol: Tolerances<N>,
    /// Counters, summed over calls.
    pub stats: Stats,
    /// The step-size proposal, the first step's proposal and the FSAL derivative.
    course: Course<N>,
}

impl<const N: usize> Rosenbrock23<N> {
    /// The method's `d = 1 / (2 + sqrt 2)`: `W = I - h d J`.
    pub const D: f64 = D;
    /// The method's `e32 = 6 + sqrt 2`.
    pub const E32: f64 = E32;

    /// A fresh integrator with tolerances `tol`.
    #[must_use]
    pub fn new(tol: Tolerances<N>) -> Self {
        Self { tol, stats: Stats::default(), course: Course::default() }
    }

    /// Forgets the step-size proposal and the FSAL derivative (after a discontinuity of
    /// the right-hand side). The counters are kept.
    pub fn reset(&mut self) {
        self.course.h_next_s = None;
        self.course.invalidate_derivative();
    }

    adaptive::course_methods!();

    /// Whether `other` continues exactly as `self` from the same state: everything but the
    /// counters is equal (tolerances, proposal, FSAL derivative).
    #[must_use]
    pub fn same_course(&self, other: &Self) -> bool {
        self.course == other.course && self.tol == other.tol
    }
}

/// What one trial step produced.
enum Attempt {
    /// The stages were computed.
    Done,
    /// `W` is singular.
    Singular,
}

impl<const N: usize> Rosenbrock23<N>
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    /// Integrates `y` from `t0_s` to `t1_s` (backwards if `t1_s < t0_s`) with a
    /// [`FiniteDifference`] Jacobian.
    ///
    /// Lands exactly on `t1_s`: the last step is shortened (or stretched by at most 1 %)
    /// and no right-hand-side evaluation lies beyond `t1_s`.
    ///
    /// # Errors
    ///
    /// - [`IntegrationError::StepSizeUnderflow`] when the error control requires a step
    ///   below `tol.min_step_s` (or one that no longer advances the time), naming the
    ///   component with the largest scaled error and its value at the step start;
    /// - [`IntegrationError::NonFinite`] when `y`, `f` or the Jacobian at a step start is
    ///   not finite, or a trial step still yields non-finite values at the smallest step;
    /// - [`IntegrationError::SingularMatrix`] when `W = I - h d J` stays singular down to
    ///   the smallest step.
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
        self.integrate_with(sys, &FiniteDifference, t0_s, t1_s, y, |_| {})
    }

    /// As [`Rosenbrock23::integrate`], calling `observer` after every accepted step.
    ///
    /// # Errors
    ///
    /// As [`Rosenbrock23::integrate`].
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite.
    pub fn integrate_with_observer<S: OdeSystem<N>, F: FnMut(&RosenbrockDenseStep<N>)>(
        &mut self,
        sys: &S,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        observer: F,
    ) -> Result<(), IntegrationError> {
        self.integrate_with(sys, &FiniteDifference, t0_s, t1_s, y, observer)
    }

    /// As [`Rosenbrock23::integrate_with_observer`] with a chosen Jacobian strategy
    /// (e.g. [`Analytic`]).
    ///
    /// # Errors
    ///
    /// As [`Rosenbrock23::integrate`].
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite.
    #[allow(clippy::too_many_lines)]
    pub fn integrate_with<S, J, F>(
        &mut self,
        sys: &S,
        jacobian: &J,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        mut observer: F,
    ) -> Result<(), IntegrationError>
    where
        S: OdeSystem<N>,
        J: JacobianStrategy<N, S>,
        F: FnMut(&RosenbrockDenseStep<N>),
    {
        self.run(sys, jacobian, t0_s, t1_s, y, &mut |s: &RosenbrockDenseStep<N>| {
            observer(s);
            false
        })
        .map(|_| ())
    }

    /// As [`Rosenbrock23::integrate`], but `stop` sees every accepted step and may end the
    /// integration there by returning `true` (see `Dopri5::integrate_until`).
    ///
    /// # Errors
    ///
    /// As [`Rosenbrock23::integrate`].
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite.
    pub fn integrate_until<S: OdeSystem<N>, F: FnMut(&RosenbrockDenseStep<N>) -> bool>(
        &mut self,
        sys: &S,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        mut stop: F,
    ) -> Result<Option<RosenbrockDenseStep<N>>, IntegrationError> {
        self.run(sys, &FiniteDifference, t0_s, t1_s, y, &mut stop)
    }

    fn run<S, J, F>(
        &mut self,
        sys: &S,
        jacobian: &J,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        observer: &mut F,
    ) -> Result<Option<RosenbrockDenseStep<N>>, IntegrationError>
    where
        S: OdeSystem<N>,
        J: JacobianStrategy<N, S>,
        F: FnMut(&RosenbrockDenseStep<N>) -> bool,
    {
        let mut method = RosenbrockStep {
            jacobian,
            current: false,
            f0: SVector::zeros(),
            jac: SMatrix::zeros(),
            dfdt: SVector::zeros(),
            st: Stages::default(),
        };
        adaptive::run::<N, S, _, F, true>(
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

    /// Integrates with `n_steps` equal steps and no error control (for convergence and
    /// stability studies), with a fresh Jacobian at every step, calling `observer` after
    /// every step. Uses and updates the FSAL derivative and the counters, not the
    /// step-size proposal.
    ///
    /// # Errors
    ///
    /// [`IntegrationError::NonFinite`] at the end of the first step with a non-finite
    /// state or derivative (or at a step start for a non-finite Jacobian);
    /// [`IntegrationError::SingularMatrix`] for a singular `W`.
    ///
    /// # Panics
    ///
    /// If `t0_s` or `t1_s` is not finite or `n_steps == 0`.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate_fixed<S, J, F>(
        &mut self,
        sys: &S,
        jacobian: &J,
        t0_s: f64,
        t1_s: f64,
        y: &mut SVector<f64, N>,
        n_steps: usize,
        mut observer: F,
    ) -> Result<(), IntegrationError>
    where
        S: OdeSystem<N>,
        J: JacobianStrategy<N, S>,
        F: FnMut(&RosenbrockDenseStep<N>),
    {
        assert_finite_interval(t0_s, t1_s);
        assert!(n_steps > 0, "integrate_fixed needs at least one step");
        let mut f0 = self.course.derivative_at(sys, t0_s, y, &mut self.stats)?;
        let h = (t1_s - t0_s) / n_steps as f64;
        let mut jac = SMatrix::<f64, N, N>::zeros();
        let mut dfdt = SVector::<f64, N>::zeros();
        let mut st = Stages::<N>::default();
        for i in 0..n_steps {
            let t = t0_s + i as f64 * h;
            let t_new = if i + 1 == n_steps { t1_s } else { t0_s + (i + 1) as f64 * h };
            let h_i = t_new - t;
            linearise(sys, jacobian, &self.tol, &mut self.stats, t, y, &f0, h_i, &mut jac, &mut dfdt)?;
            if let Attempt::Singular =
                attempt(sys, t, h_i, t_new, y, &f0, &jac, &dfdt, &mut st, &mut self.stats)
            {
                return Err(IntegrationError::SingularMatrix { time_s: t, step_s: h_i });
            }
            for v in [&st.y_new, &st.f2] {
                if let Some((component, value)) = first_non_finite(v) {
                    return Err(IntegrationError::NonFinite { time_s: t_new, component, value });
                }
            }
            self.stats.accepted_steps += 1;
            observer(&RosenbrockDenseStep {
                t_old_s: t,
                t_new_s: t_new,
                h_s: h_i,
                y: *y,
                k1: st.k1,
                k2: st.k2,
                y_new: st.y_new,
            });
            *y = st.y_new;
            f0 = st.f2;
        }
        self.course.keep_derivative(t1_s, y, &f0);
        Ok(())
    }
}

/// Evaluates `J` and `T` at the step start and checks them for finiteness.
#[allow(clippy::too_many_arguments)]
fn linearise<const N: usize, S: OdeSystem<N>, J: JacobianStrategy<N, S>>(
    sys: &S,
    jacobian: &J,
    tol: &Tolerances<N>,
    stats: &mut Stats,
    t_s: f64,
    y: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    h_s: f64,
    jac: &mut SMatrix<f64, N, N>,
    dfdt: &mut SVector<f64, N>,
) -> Result<(), IntegrationError> {
    let at = LinearisationPoint { t_s, y, f: f0, h_s, tol };
    stats.rhs_evaluations += jacobian.evaluate(sys, &at, jac, dfdt);
    stats.jacobian_evaluations += 1;
    for (idx, v) in jac.iter().enumerate() {
        if !v.is_finite() {
            // Column-major storage: the row is the component of f.
            return Err(IntegrationError::NonFinite { time_s: t_s, component: idx % N, value: *v });
        }
    }
    if let Some((component, value)) = first_non_finite(dfdt) {
        return Err(IntegrationError::NonFinite { time_s: t_s, component, value });
    }
    Ok(())
}

/// A step of the method under [`adaptive::run`]: the Jacobian strategy, the linearisation at
/// the step start (made once per accepted step, reused by its rejected trials), the
/// derivative at the start and the stages.
struct RosenbrockStep<'a, const N: usize, J> {
    jacobian: &'a J,
    /// Whether `jac` and `dfdt` belong to the current step start.
    current: bool,
    f0: SVector<f64, N>,
    jac: SMatrix<f64, N, N>,
    dfdt: SVector<f64, N>,
    st: Stages<N>,
}

impl<const N: usize, S, J> Method<N, S> for RosenbrockStep<'_, N, J>
where
    S: OdeSystem<N>,
    J: JacobianStrategy<N, S>,
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    type Dense = RosenbrockDenseStep<N>;
    const INITIAL_STEP_ORDER: i32 = 3;

    #[inline]
    fn set_start_derivative(&mut self, f: SVector<f64, N>) {
        self.f0 = f;
    }

    #[inline]
    fn start_derivative(&self) -> &SVector<f64, N> {
        &self.f0
    }

    #[inline]
    fn attempt(
        &mut self,
        sys: &S,
        y: &SVector<f64, N>,
        at: &mut Trial<'_, N>,
    ) -> Result<bool, IntegrationError> {
        let Trial { t, h, t_new, .. } = *at;
        if !self.current {
            linearise(
                sys,
                self.jacobian,
                at.tol,
                at.stats,
                t,
                y,
                &self.f0,
                h,
                &mut self.jac,
                &mut self.dfdt,
            )?;
            self.current = true;
        }
        let outcome = attempt(sys, t, h, t_new, y, &self.f0, &self.jac, &self.dfdt, &mut self.st, at.stats);
        Ok(matches!(outcome, Attempt::Done))
    }

    #[inline]
    fn y_new(&self) -> &SVector<f64, N> {
        &self.st.y_new
    }

    #[inline]
    fn error(&self) -> &SVector<f64, N> {
        &self.st.err
    }

    #[inline]
    fn first_non_finite_stage(&self) -> Option<(usize, f64)> {
        let st = &self.st;
        [&st.y_new, &st.k1, &st.k2, &st.k3, &st.f1, &st.f2].into_iter().find_map(first_non_finite)
    }

    #[inline]
    fn dense(&self, t: f64, t_new: f64, h: f64, y: &SVector<f64, N>) -> RosenbrockDenseStep<N> {
        RosenbrockDenseStep {
            t_old_s: t,
            t_new_s: t_new,
            h_s: h,
            y: *y,
            k1: self.st.k1,
            k2: self.st.k2,
            y_new: self.st.y_new,
        }
    }

    #[inline]
    fn advance(&mut self) {
        self.f0 = self.st.f2;
        self.current = false;
    }

    #[inline]
    fn accepted_step(&mut self, e: f64, h_try: f64, after_rejection: bool) -> (f64, f64) {
        let fac = (SAFETY * e.powf(-1.0 / 3.0)).clamp(FAC_MIN, FAC_MAX);
        let proposal = h_try * fac;
        let h_new = if after_rejection { h_try * fac.min(1.0) } else { proposal };
        (proposal, h_new)
    }

    #[inline]
    fn rejected_step(&self, e: f64, h_try: f64, singular: bool) -> f64 {
        if singular {
            h_try * FAC_SINGULAR
        } else if e.is_finite() {
            h_try * (SAFETY * e.powf(-1.0 / 3.0)).max(FAC_MIN)
        } else {
            h_try * FAC_MIN
        }
    }
}

/// Stage values of one trial step.
#[derive(Debug, Clone, Copy)]
struct Stages<const N: usize> {
    k1: SVector<f64, N>,
    k2: SVector<f64, N>,
    k3: SVector<f64, N>,
    f1: SVector<f64, N>,
    f2: SVector<f64, N>,
    y_new: SVector<f64, N>,
    err: SVector<f64, N>,
}

impl<const N: usize> Default for Stages<N> {
    fn default() -> Self {
        let z = SVector::zeros();
        Self { k1: z, k2: z, k3: z, f1: z, f2: z, y_new: z, err: z }
    }
}

/// One trial step of the `ode23s` formula (module documentation) from `(t, y)` with
/// `f0 = f(t, y)`, Jacobian `jac` and `dfdt`.
#[allow(clippy::too_many_arguments)]
fn attempt<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t: f64,
    h: f64,
    t_new: f64,
    y: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    jac: &SMatrix<f64, N, N>,
    dfdt: &SVector<f64, N>,
    st: &mut Stages<N>,
    stats: &mut Stats,
) -> Attempt
where
    Const<N>: DimMin<Const<N>, Output = Const<N>>,
{
    let hd = h * D;
    let w = SMatrix::<f64, N, N>::identity() - jac * hd;
    let lu = w.lu();
    let hd_t = dfdt * hd;
    st.k1 = f0 + hd_t;
    if !lu.solve_mut(&mut st.k1) {
        return Attempt::Singular;
    }
    sys.rhs(stage_time(t, 0.5, h, t_new), &(y + st.k1 * (0.5 * h)), &mut st.f1);
    stats.rhs_evaluations += 1;
    st.k2 = st.f1 - st.k1;
    if !lu.solve_mut(&mut st.k2) {
        return Attempt::Singular;
    }
    st.k2 += st.k1;
    st.y_new = y + st.k2 * h;
    sys.rhs(t_new, &st.y_new, &mut st.f2);
    stats.rhs_evaluations += 1;
    st.k3 = st.f2 - (st.k2 - st.f1) * E32 - (st.k1 - f0) * 2.0 + hd_t;
    if !lu.solve_mut(&mut st.k3) {
        return Attempt::Singular;
    }
    st.err = (st.k1 - st.k2 * 2.0 + st.k3) * (h / 6.0);
    Attempt::Done
}
