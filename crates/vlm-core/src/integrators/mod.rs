//! Numerical integrators over fixed-size nalgebra states.
//!
//! Every method advances an [`OdeSystem`] whose right-hand side is smooth between events;
//! the caller (the assembled [`crate::system`]) integrates from event to event, so no
//! step ever straddles a PWM edge or a controller sample.
//!
//! - [`rk4`]: classical fixed-step Runge-Kutta of order 4.
//! - [`dopri5`]: Dormand & Prince 5(4) with PI step-size control and dense output.
//! - [`rosenbrock`]: an L-stable linearly implicit method for the stiff paths.
//!
//! The two error-controlled methods run under one driver (`adaptive`: the step loop, the
//! landing on the end, the FSAL derivative, event following, rejections, the step budget);
//! each is a `Method` there (trial step, error estimate, dense output, controller).

use nalgebra::{SMatrix, SVector};
use thiserror::Error;

mod adaptive;
pub mod dopri5;
pub mod events;
pub mod rk4;
pub mod roots;
pub mod rosenbrock;

/// A first-order ODE system `y' = f(t, y)` with a state of `N` components.
///
/// The right-hand side must be free of allocation: it is called in the step loop.
pub trait OdeSystem<const N: usize> {
    /// Writes `f(t, y)` into `dydt`.
    fn rhs(&self, t_s: f64, y: &SVector<f64, N>, dydt: &mut SVector<f64, N>);
}

/// Tolerances and limits of the adaptive methods.
///
/// The scaled error of component `j` is `err_j / (atol_j + rtol * max(|y_j|, |y_new_j|))`
/// (Hairer, Norsett & Wanner, *Solving ODEs I*, eq. II.4.10); a step is accepted when the
/// root-mean-square of the scaled errors is at most 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances<const N: usize> {
    /// Relative tolerance (dimensionless).
    pub rtol: f64,
    /// Absolute tolerance per state component, in that component's unit.
    pub atol: SVector<f64, N>,
    /// Smallest step allowed, s. A step that would have to be smaller is an error
    /// ([`IntegrationError::StepSizeUnderflow`]) instead of a stall.
    pub min_step_s: f64,
    /// Largest step allowed, s.
    pub max_step_s: f64,
    /// Most step attempts (accepted and rejected) one call may make: more is
    /// [`IntegrationError::TooManySteps`] instead of a crawl (CVODE's `mxstep`).
    pub max_steps: u64,
    /// How many leading components enter the error norm (`N` by default). The others are
    /// quadratures integrated at the same steps without error control (CVODE's
    /// `errconQ = false`): their derivatives depend on the state but feed back into
    /// nothing, so they cannot change the steps, and a linear invariant between them and
    /// the controlled components (an energy balance) holds to round-off whatever the step.
    pub error_components: usize,
}

impl<const N: usize> Tolerances<N> {
    /// The same absolute tolerance for every component.
    #[must_use]
    pub fn uniform(rtol: f64, atol: f64) -> Self {
        Self {
            rtol,
            atol: SVector::repeat(atol),
            min_step_s: 1e-14,
            max_step_s: f64::INFINITY,
            max_steps: u64::MAX,
            error_components: N,
        }
    }
}

/// Counters of one integration, summed over calls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub accepted_steps: u64,
    /// Rejected steps.
    pub rejected_steps: u64,
    /// Right-hand-side evaluations (including those for Jacobians).
    pub rhs_evaluations: u64,
    /// Jacobian evaluations (implicit methods only).
    pub jacobian_evaluations: u64,
}

impl Stats {
    /// The counters of both.
    #[must_use]
    pub fn plus(self, o: Self) -> Self {
        Self {
            accepted_steps: self.accepted_steps + o.accepted_steps,
            rejected_steps: self.rejected_steps + o.rejected_steps,
            rhs_evaluations: self.rhs_evaluations + o.rhs_evaluations,
            jacobian_evaluations: self.jacobian_evaluations + o.jacobian_evaluations,
        }
    }

    /// The counters since `earlier` (a copy of the same counters taken before).
    #[must_use]
    pub fn since(self, earlier: Self) -> Self {
        Self {
            accepted_steps: self.accepted_steps - earlier.accepted_steps,
            rejected_steps: self.rejected_steps - earlier.rejected_steps,
            rhs_evaluations: self.rhs_evaluations - earlier.rhs_evaluations,
            jacobian_evaluations: self.jacobian_evaluations - earlier.jacobian_evaluations,
        }
    }
}

/// A failure of an integrator: where in time and in the state it happened.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IntegrationError {
    /// The error control asked for a step below the floor.
    #[error(
        "step size underflow at t = {time_s} s: step {step_s:e} s below the floor; \
         state component {component} (= {value:e}) dominates the error"
    )]
    StepSizeUnderflow {
        /// Simulated time, s.
        time_s: f64,
        /// The step that was refused, s.
        step_s: f64,
        /// Index of the state component with the largest scaled error.
        component: usize,
        /// Its value.
        value: f64,
    },
    /// The state or its derivative became NaN or infinite.
    #[error("non-finite state at t = {time_s} s: component {component} = {value}")]
    NonFinite {
        /// Simulated time, s.
        time_s: f64,
        /// Index of the first non-finite component.
        component: usize,
        /// Its value.
        value: f64,
    },
    /// One call used up its step budget ([`Tolerances::max_steps`]) before reaching its end:
    /// the steps the error control needs are far smaller than the interval (a problem far
    /// stiffer than the method suits, or an error that cannot be met).
    #[error(
        "{steps} steps without reaching the end of the interval at t = {time_s} s (last step \
         {step_s:e} s); state component {component} (= {value:e}) dominates the error"
    )]
    TooManySteps {
        /// Simulated time reached, s.
        time_s: f64,
        /// Step attempts made.
        steps: u64,
        /// The last step tried, s.
        step_s: f64,
        /// Index of the state component with the largest scaled error.
        component: usize,
        /// Its value.
        value: f64,
    },
    /// A linear solve of an implicit method found a singular matrix.
    #[error("singular iteration matrix at t = {time_s} s (step {step_s:e} s)")]
    SingularMatrix {
        /// Simulated time, s.
        time_s: f64,
        /// The step, s.
        step_s: f64,
    },
}

/// Index and value of the first non-finite component, if any.
pub fn first_non_finite<const N: usize>(y: &SVector<f64, N>) -> Option<(usize, f64)> {
    y.iter().enumerate().find(|(_, v)| !v.is_finite()).map(|(i, v)| (i, *v))
}

/// The weighted error of a trial step: RMS of the scaled errors and the worst component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScaledError {
    /// Root-mean-square of the scaled errors (a step is acceptable when at most 1).
    pub rms: f64,
    /// Index of the component with the largest scaled error (0 if `N == 0`).
    pub worst_component: usize,
}

impl<const N: usize> Tolerances<N> {
    /// The scale `atol_j + rtol * max(|y_old_j|, |y_new_j|)` of component `j`.
    #[must_use]
    pub fn scale(&self, j: usize, y_old: &SVector<f64, N>, y_new: &SVector<f64, N>) -> f64 {
        self.atol[j] + self.rtol * y_old[j].abs().max(y_new[j].abs())
    }

    /// The error norm documented on [`Tolerances`]: RMS over `j` of
    /// `err_j / (atol_j + rtol * max(|y_old_j|, |y_new_j|))`.
    ///
    /// A zero scale (both tolerances zero and a zero component) counts as an infinite
    /// scaled error unless the error is zero too. A NaN in `err` gives a NaN norm.
    #[must_use]
    pub fn scaled_error(
        &self,
        err: &SVector<f64, N>,
        y_old: &SVector<f64, N>,
        y_new: &SVector<f64, N>,
    ) -> ScaledError {
        let mut sum = 0.0;
        let mut worst = 0.0;
        let mut worst_component = 0;
        let mut add = |j: usize| {
            let sk = self.scale(j, y_old, y_new);
            let e = err[j].abs();
            let r = if sk > 0.0 {
                e / sk
            } else if e == 0.0 {
                0.0
            } else {
                f64::INFINITY
            };
            sum += r * r;
            // A NaN error names its component too.
            if r > worst || (r.is_nan() && !worst.is_nan()) {
                worst = r;
                worst_component = j;
            }
        };
        // Two loops, so that the usual case (every component) keeps its constant bound.
        let n = if self.error_components >= N {
            for j in 0..N {
                add(j);
            }
            N
        } else {
            for j in 0..self.error_components {
                add(j);
            }
            self.error_components
        };
        ScaledError { rms: (sum / n.max(1) as f64).sqrt(), worst_component }
    }
}

/// A step's continuous extension: `y(t)` anywhere inside one accepted step.
///
/// Handed to the observers of the adaptive methods after every accepted step, so a
/// recorder can sample at fixed times without forcing the step sizes.
pub trait DenseOutput<const N: usize> {
    /// Time at the start of the step, s.
    fn t_start_s(&self) -> f64;
    /// Time at the end of the step, s.
    fn t_end_s(&self) -> f64;
    /// State at the end of the step (exactly the value the integrator continues from).
    fn y_end(&self) -> SVector<f64, N>;
    /// Writes the interpolated state at `t_s` into `out`.
    ///
    /// Meant for `t_s` inside `[t_start_s, t_end_s]`; outside it extrapolates.
    fn interpolate_into(&self, t_s: f64, out: &mut SVector<f64, N>);
    /// The interpolated state at `t_s` (see [`DenseOutput::interpolate_into`]).
    fn interpolate(&self, t_s: f64) -> SVector<f64, N> {
        let mut out = SVector::zeros();
        self.interpolate_into(t_s, &mut out);
        out
    }
}

/// Initial step guess of Hairer, Norsett & Wanner, *Solving ODEs I*, Section II.4
/// ("Starting Step Size", as in subroutine HINIT of DOPRI5), for a method whose local
/// error estimate behaves like `h^err_order`.
///
/// `f0 = f(t0, y0)`; costs one right-hand-side evaluation (at `t0 + h`, with
/// `|h| <= |t1 - t0|`, so it never leaves the interval). Returns `|h|`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn initial_step<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    tol: &Tolerances<N>,
    t0_s: f64,
    t1_s: f64,
    y0: &SVector<f64, N>,
    f0: &SVector<f64, N>,
    err_order: i32,
    stats: &mut Stats,
) -> f64 {
    let span = (t1_s - t0_s).abs();
    let h_cap = span.min(tol.max_step_s);
    let dir = (t1_s - t0_s).signum();
    let d0 = tol.scaled_error(y0, y0, y0).rms;
    let d1 = tol.scaled_error(f0, y0, y0).rms;
    let mut h0 = if d0 < 1e-5 || d1 < 1e-5 { 1e-6 } else { 0.01 * d0 / d1 };
    h0 = h0.min(h_cap);
    let y1 = y0 + f0 * (dir * h0);
    let mut f1 = SVector::zeros();
    sys.rhs(t0_s + dir * h0, &y1, &mut f1);
    stats.rhs_evaluations += 1;
    let d2 = tol.scaled_error(&(f1 - f0), y0, y0).rms / h0;
    let dmax = d1.max(d2);
    let h1 = if dmax <= 1e-15 || !dmax.is_finite() {
        if dmax.is_finite() { (h0 * 1e-3).max(1e-6) } else { h0 * 1e-3 }
    } else {
        (0.01 / dmax).powf(1.0 / f64::from(err_order))
    };
    (100.0 * h0).min(h1).min(h_cap).max(tol.min_step_s)
}

/// `t + c h`, kept inside the step even when `t + h` rounds past `t_new`.
#[inline]
pub(crate) fn stage_time(t_s: f64, c: f64, h_s: f64, t_new_s: f64) -> f64 {
    let t = t_s + c * h_s;
    if h_s >= 0.0 { t.min(t_new_s) } else { t.max(t_new_s) }
}

/// Asserts finite interval ends (a programming error otherwise).
#[inline]
pub(crate) fn assert_finite_interval(t0_s: f64, t1_s: f64) {
    assert!(t0_s.is_finite() && t1_s.is_finite(), "integration interval must be finite: [{t0_s}, {t1_s}]");
}

/// An [`OdeSystem`] that supplies its own Jacobian, for the implicit methods
/// ([`rosenbrock::Analytic`]); without it they difference the right-hand side.
pub trait Jacobian<const N: usize>: OdeSystem<N> {
    /// Writes `df/dy` at `(t, y)` into `jac`: `jac[(i, j)] = d f_i / d y_j`.
    fn jacobian(&self, t_s: f64, y: &SVector<f64, N>, jac: &mut SMatrix<f64, N, N>);

    /// Writes `df/dt` at `(t, y)` into `dfdt` and returns `true`; the default returns
    /// `false` and the integrator then takes a forward difference in time (one more
    /// right-hand-side evaluation). An autonomous system writes zeros and returns `true`.
    fn time_derivative(&self, t_s: f64, y: &SVector<f64, N>, dfdt: &mut SVector<f64, N>) -> bool {
        let _ = (t_s, y, dfdt);
        false
    }
}

/// The error for a step that cannot be made small enough at `t_s`: non-finite values if
/// the last rejection was for those, else a step-size underflow naming the component
/// with the largest scaled error and its value in `y`.
/// [`IntegrationError::TooManySteps`] after `steps` attempts, at `t_s` with last step `h_s`.
pub(crate) fn too_many_steps<const N: usize>(
    t_s: f64,
    steps: u64,
    h_s: f64,
    component: usize,
    y: &SVector<f64, N>,
) -> IntegrationError {
    let value = if N == 0 { f64::NAN } else { y[component] };
    IntegrationError::TooManySteps { time_s: t_s, steps, step_s: h_s, component, value }
}

pub(crate) fn failure<const N: usize>(
    t_s: f64,
    h_s: f64,
    component: usize,
    y: &SVector<f64, N>,
    non_finite: Option<(usize, f64)>,
) -> IntegrationError {
    match non_finite {
        Some((component, value)) => IntegrationError::NonFinite { time_s: t_s, component, value },
        None => IntegrationError::StepSizeUnderflow {
            time_s: t_s,
            step_s: h_s,
            component,
            value: if N == 0 { f64::NAN } else { y[component] },
        },
    }
}
