//! Classical fixed-step Runge-Kutta method of order 4.
//!
//! W. Kutta, "Beitrag zur naherungsweisen Integration totaler Differentialgleichungen",
//! *Zeitschrift fur Mathematik und Physik* 46 (1901) 435-453. Butcher tableau
//! (Hairer, Norsett & Wanner, *Solving ODEs I*, Table II.1.2, left):
//!
//! ```text
//!   0  |
//!  1/2 | 1/2
//!  1/2 |  0   1/2
//!   1  |  0    0    1
//! -----+--------------------
//!      | 1/6  1/3  1/3  1/6
//! ```
//!
//! No error control: the global error is `O(h^4)`. Used as a cheap reference and for
//! non-stiff paths whose time scales are known in advance.

use nalgebra::SVector;

use super::{IntegrationError, OdeSystem, Stats, assert_finite_interval, first_non_finite};

/// The real stability boundary of RK4: `y' = -lambda y` is stable for steps
/// `h <= REAL_STABILITY_LIMIT / lambda`. The negative real root of `R(z) = 1` with the
/// stability function `R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24` (Hairer & Wanner II, Fig.
/// IV.2.1).
pub const REAL_STABILITY_LIMIT: f64 = 2.785_293_563_405_282;

/// Advances `y` from `t_s` by one RK4 step of size `h_s` (4 right-hand-side evaluations).
///
/// No check for non-finite values: see [`integrate`] for that.
pub fn step<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t_s: f64,
    y: &mut SVector<f64, N>,
    h_s: f64,
    stats: &mut Stats,
) {
    step_ending_at(sys, t_s, t_s + h_s, y, h_s, stats);
}

/// One step of size `h_s` whose last stage is evaluated at `t_end_s` (`~ t_s + h_s`).
fn step_ending_at<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t_s: f64,
    t_end_s: f64,
    y: &mut SVector<f64, N>,
    h_s: f64,
    stats: &mut Stats,
) {
    let mut k1 = SVector::<f64, N>::zeros();
    let mut k2 = SVector::<f64, N>::zeros();
    let mut k3 = SVector::<f64, N>::zeros();
    let mut k4 = SVector::<f64, N>::zeros();
    let half = 0.5 * h_s;
    // Stages of the tableau above (c = 0, 1/2, 1/2, 1; a_21 = a_32 = 1/2, a_43 = 1).
    sys.rhs(t_s, y, &mut k1);
    sys.rhs(t_s + half, &(*y + k1 * half), &mut k2);
    sys.rhs(t_s + half, &(*y + k2 * half), &mut k3);
    sys.rhs(t_end_s, &(*y + k3 * h_s), &mut k4);
    // Weights b = (1/6, 1/3, 1/3, 1/6).
    *y += (k1 + (k2 + k3) * 2.0 + k4) * (h_s / 6.0);
    stats.accepted_steps += 1;
    stats.rhs_evaluations += 4;
}

/// Integrates `y` from `t0_s` to `t1_s` with `ceil((t1 - t0) / h_max)` equal RK4 steps.
///
/// Step `i` starts at `t0 + i h` (computed, not accumulated) and the last one ends exactly
/// at `t1_s`, so no right-hand-side evaluation lies beyond `t1_s`. The state is checked
/// after every step. A ratio `(t1 - t0) / h_max` within `1e-12` (relative) above an
/// integer does not add a step. `t1_s < t0_s` integrates backwards; `t1_s == t0_s` does
/// nothing.
///
/// # Errors
///
/// [`IntegrationError::NonFinite`] with the time at the end of the first step whose
/// state has a NaN or infinite component (or at `t0_s` if the initial state has one); `y`
/// then holds that state.
///
/// # Panics
///
/// If `t0_s` or `t1_s` is not finite, or `h_max_s` is not a positive finite number.
pub fn integrate<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t0_s: f64,
    t1_s: f64,
    y: &mut SVector<f64, N>,
    h_max_s: f64,
    stats: &mut Stats,
) -> Result<(), IntegrationError> {
    assert_finite_interval(t0_s, t1_s);
    assert!(
        h_max_s > 0.0 && h_max_s.is_finite(),
        "RK4 step bound must be positive and finite, got {h_max_s}"
    );
    if let Some((component, value)) = first_non_finite(y) {
        return Err(IntegrationError::NonFinite { time_s: t0_s, component, value });
    }
    let span = t1_s - t0_s;
    if span == 0.0 {
        return Ok(());
    }
    let ratio = span.abs() / h_max_s;
    let n = (ratio * (1.0 - 1e-12)).ceil().max(1.0);
    let h = span / n;
    let n_steps = n as u64;
    for i in 0..n_steps {
        let t = t0_s + i as f64 * h;
        let t_next = if i + 1 == n_steps { t1_s } else { t0_s + (i + 1) as f64 * h };
        // The final stage of the last step is evaluated at `t1` exactly.
        step_ending_at(sys, t, t_next, y, t_next - t, stats);
        if let Some((component, value)) = first_non_finite(y) {
            return Err(IntegrationError::NonFinite { time_s: t_next, component, value });
        }
    }
    Ok(())
}
