//! Event location on an accepted step's dense output: the run loop's (partitioned and
//! period-map stepping) and the datasheet runner's.

use nalgebra::SVector;

use super::DenseOutput;

/// Whether the sign pattern of the event functions changed between two states.
#[inline]
pub fn crossed<const M: usize>(g0: &[f64; M], g1: &[f64; M]) -> bool {
    g0.iter().zip(g1).any(|(a, b)| (*a >= 0.0) != (*b >= 0.0))
}

/// Locates the earliest sign change of the event functions inside an accepted step, on
/// the step's dense output (order 4 for DOPRI5, 2 for the Rosenbrock method): each function
/// that changed sign is solved by [`super::roots::regula_falsi`] (Anderson-Bjorck) to a bracket
/// of `1e-13 s + 1e-15 t`. Returns the earliest time just after a change (so that the
/// state there has the new sign) and the interpolated state.
pub fn locate<const N: usize, const M: usize, D: DenseOutput<N>>(
    step: &D,
    g_start: &[f64; M],
    g_end: &[f64; M],
    events: &dyn Fn(f64, &SVector<f64, N>) -> [f64; M],
) -> (f64, SVector<f64, N>) {
    let mut y = SVector::<f64, N>::zeros();
    let mut t_event = step.t_end_s();
    for j in 0..M {
        if (g_start[j] >= 0.0) == (g_end[j] >= 0.0) {
            continue;
        }
        let t_later = t_event;
        let (_, b) = super::roots::regula_falsi(
            |t| {
                step.interpolate_into(t, &mut y);
                events(t, &y)[j]
            },
            (step.t_start_s(), g_start[j]),
            (step.t_end_s(), g_end[j]),
            // Done when converged, or when this change is known to come after one found.
            |a, b| (b - a).abs() <= 1e-13 + 1e-15 * b.abs() || a >= t_later,
            100,
        );
        t_event = t_event.min(b);
    }
    if t_event == step.t_end_s() {
        y = step.y_end();
    } else {
        step.interpolate_into(t_event, &mut y);
    }
    (t_event, y)
}
