//! Integrator tests against analytic truths: exact solutions, the methods' theoretical
//! orders and stability functions, and published reference values.
#![allow(clippy::float_cmp)] // exact landing on `t1` is asserted bit for bit

use std::cell::Cell;

use nalgebra::{SMatrix, SVector, Vector1, Vector2, Vector3};
use vlm_core::integrators::dopri5::Dopri5;
use vlm_core::integrators::rosenbrock::{
    Analytic, FiniteDifference, JacobianStrategy, LinearisationPoint, Rosenbrock23,
};
use vlm_core::integrators::*;
use vlm_core::test_models::*;

/// Least-squares slope of `ln err` against `ln h`.
fn slope(h: &[f64], err: &[f64]) -> f64 {
    let n = h.len() as f64;
    let x: Vec<f64> = h.iter().map(|v| v.ln()).collect();
    let y: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

fn max_abs<const N: usize>(v: &SVector<f64, N>) -> f64 {
    v.amax()
}

/// Wraps a system and records the latest time at which its right-hand side was evaluated.
struct Probe<'a, S> {
    inner: &'a S,
    max_t: Cell<f64>,
    evals: Cell<u64>,
}

impl<'a, S> Probe<'a, S> {
    fn new(inner: &'a S) -> Self {
        Self { inner, max_t: Cell::new(f64::NEG_INFINITY), evals: Cell::new(0) }
    }
}

impl<const N: usize, S: OdeSystem<N>> OdeSystem<N> for Probe<'_, S> {
    fn rhs(&self, t_s: f64, y: &SVector<f64, N>, dydt: &mut SVector<f64, N>) {
        self.max_t.set(self.max_t.get().max(t_s));
        self.evals.set(self.evals.get() + 1);
        self.inner.rhs(t_s, y, dydt);
    }
}

/// `y' = 1` up to `t = 0.5`, NaN after: the right-hand side cannot be evaluated there.
struct NanAfterHalf;

impl OdeSystem<1> for NanAfterHalf {
    fn rhs(&self, t_s: f64, _y: &Vector1<f64>, dydt: &mut Vector1<f64>) {
        dydt[0] = if t_s > 0.5 { f64::NAN } else { 1.0 };
    }
}

const OSC: HarmonicOscillator = HarmonicOscillator { omega_rad_s: 1.0, x0: 1.0, v0: 0.0 };

// ---------------------------------------------------------------- tolerances / norm

#[test]
fn scaled_error_is_the_documented_rms() {
    let tol = Tolerances {
        rtol: 1e-3,
        atol: Vector2::new(1e-6, 1e-2),
        min_step_s: 1e-14,
        max_step_s: 1.0,
        max_steps: u64::MAX,
        error_components: usize::MAX,
    };
    let err = Vector2::new(3e-3, 1e-2);
    let y_old = Vector2::new(2.0, 0.0);
    let y_new = Vector2::new(-3.0, 0.0);
    // sk = (1e-6 + 1e-3 * 3, 1e-2); ratios (3e-3 / 3.001e-3, 1).
    let r0: f64 = 3e-3 / (1e-6 + 3e-3);
    let expected = f64::midpoint(r0 * r0, 1.0).sqrt();
    let se = tol.scaled_error(&err, &y_old, &y_new);
    // Truth: the formula by hand, to round-off (measured 0; limit 1e-15, ~9 ulp of 1).
    assert!((se.rms - expected).abs() < 1e-15);
    assert_eq!(se.worst_component, 1);
}

// ---------------------------------------------------------------- RK4

#[test]
fn rk4_has_order_4_on_the_harmonic_oscillator() {
    let hs = [0.2, 0.1, 0.05, 0.025, 0.0125];
    let mut errs = Vec::new();
    for &h in &hs {
        let mut y = OSC.initial_state();
        let mut stats = Stats::default();
        rk4::integrate(&OSC, 0.0, 10.0, &mut y, h, &mut stats).expect("finite");
        assert_eq!(stats.accepted_steps, (10.0 / h).round() as u64);
        errs.push(max_abs(&(y - OSC.exact(10.0))));
    }
    let p = slope(&hs, &errs);
    println!("RK4 measured order {p:.3}, errors {errs:?}");
    // Truth: order 4; the limit allows the fitted slope's pre-asymptotic bias (measured
    // 4.029).
    assert!((p - 4.0).abs() < 0.2, "RK4 order {p}");
}

#[test]
fn rk4_lands_on_t1_without_evaluating_beyond_it() {
    let t1 = 0.1 + 0.2; // 0.30000000000000004
    let probe = Probe::new(&OSC);
    let mut y = OSC.initial_state();
    let mut stats = Stats::default();
    rk4::integrate(&probe, 0.0, t1, &mut y, 0.07, &mut stats).expect("finite");
    assert_eq!(stats.accepted_steps, 5); // ceil(0.3 / 0.07)
    assert_eq!(stats.rhs_evaluations, 20);
    assert_eq!(probe.max_t.get(), t1);
    // Regression limit: RK4's error at h = 0.07, measured 3.1e-8.
    assert!(max_abs(&(y - OSC.exact(t1))) < 1e-7);
}

#[test]
fn rk4_reports_a_non_finite_state_with_its_time() {
    let mut y = Vector1::new(0.0);
    let mut stats = Stats::default();
    let r = rk4::integrate(&NanAfterHalf, 0.0, 1.0, &mut y, 0.1, &mut stats);
    // The step [0.5, 0.6] is the first with a stage after 0.5.
    match r {
        Err(IntegrationError::NonFinite { time_s, component, value }) => {
            // Round-off of the summed step times (measured 1.1e-16).
            assert!((time_s - 0.6).abs() < 1e-12, "{time_s}");
            assert_eq!(component, 0);
            assert!(value.is_nan());
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
}

// ---------------------------------------------------------------- DOPRI5

#[test]
fn dopri5_has_order_5_with_fixed_steps() {
    let ns = [25usize, 50, 100, 200];
    let hs: Vec<f64> = ns.iter().map(|&n| 10.0 / n as f64).collect();
    let mut errs = Vec::new();
    for &n in &ns {
        let mut y = OSC.initial_state();
        let mut d = Dopri5::new(Tolerances::uniform(1e-6, 1e-6));
        d.integrate_fixed(&OSC, 0.0, 10.0, &mut y, n, |_| {}).expect("finite");
        // FSAL: 6 new evaluations per step plus the first.
        assert_eq!(d.stats.rhs_evaluations, 6 * n as u64 + 1);
        errs.push(max_abs(&(y - OSC.exact(10.0))));
    }
    let p = slope(&hs, &errs);
    println!("DOPRI5 measured order {p:.3}, errors {errs:?}");
    // Truth: order 5 (measured 5.084).
    assert!((p - 5.0).abs() < 0.2, "DOPRI5 order {p}");
}

/// With local extrapolation the controlled error estimate (of the 4th-order solution)
/// is `~ C h^5 = tol` and the global error of the advanced 5th-order solution is
/// `~ T C' h^5`, i.e. proportional to the tolerance: on a log-log plot the slope of the
/// global error against `tol` is about 1 (HNW I, Section II.4, "tolerance
/// proportionality"). Checked: error falls monotonically over 8 decades of `tol`, the
/// fitted slope is 0.75..1.15, and the error stays within a small multiple of `tol`.
#[test]
fn dopri5_global_error_is_proportional_to_the_tolerance() {
    let tols = [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11];
    let mut errs = Vec::new();
    for &tol in &tols {
        let mut y = OSC.initial_state();
        let mut d = Dopri5::new(Tolerances::uniform(tol, tol));
        d.integrate(&OSC, 0.0, 10.0, &mut y).expect("smooth problem");
        let e = max_abs(&(y - OSC.exact(10.0)));
        // Regression limit: measured 2.6 to 3.2 tol, limit 30 tol.
        assert!(e < 30.0 * tol, "tol {tol:e}: error {e:e}");
        errs.push(e);
    }
    for w in errs.windows(2) {
        assert!(w[1] < w[0], "error not decreasing: {errs:?}");
    }
    let p = slope(&tols, &errs);
    println!("DOPRI5 error ~ tol^{p:.3}: {errs:?}");
    // Truth: slope 1 (HNW, above); measured 1.008.
    assert!((0.75..=1.15).contains(&p), "slope {p}");
}

/// The continuous extension of order 4 has a local error `O(h^5)` inside the step
/// (its end point, the 5th-order solution, `O(h^6)`): one step from the exact state,
/// interpolated at `theta = 0.1..0.9`, must converge with slope 5.
#[test]
fn dopri5_dense_output_has_order_4() {
    let hs = [0.8, 0.4, 0.2, 0.1, 0.05];
    let mut errs = Vec::new();
    for &h in &hs {
        let mut y = OSC.initial_state();
        let mut d = Dopri5::new(Tolerances::uniform(1e-6, 1e-6));
        let mut worst: f64 = 0.0;
        d.integrate_fixed(&OSC, 0.0, h, &mut y, 1, |step| {
            assert_eq!(step.t_start_s(), 0.0);
            assert_eq!(step.t_end_s(), h);
            assert_eq!(step.interpolate(0.0), OSC.initial_state());
            assert_eq!(step.interpolate(h), step.y_end());
            for i in 1..10 {
                let t = h * f64::from(i) / 10.0;
                worst = worst.max(max_abs(&(step.interpolate(t) - OSC.exact(t))));
            }
        })
        .expect("finite");
        errs.push(worst);
    }
    let p = slope(&hs, &errs);
    println!("DOPRI5 dense output local error ~ h^{p:.3}: {errs:?}");
    // Truth: slope 5 (measured 5.002).
    assert!((p - 5.0).abs() < 0.3, "dense local order {p}");
}

/// In an adaptive run the interpolated values between the step ends are as accurate as
/// the step ends themselves (within a small factor), so sampling does not need forced
/// steps.
#[test]
fn dopri5_dense_output_is_accurate_inside_adaptive_steps() {
    for tol in [1e-5, 1e-8] {
        let mut d = Dopri5::new(Tolerances::uniform(tol, tol));
        let mut y = OSC.initial_state();
        let mut grid_err: f64 = 0.0;
        let mut dense_err: f64 = 0.0;
        let mut samples = 0;
        d.integrate_with_observer(&OSC, 0.0, 20.0, &mut y, |step| {
            grid_err = grid_err.max(max_abs(&(step.y_end() - OSC.exact(step.t_end_s()))));
            // Fixed sample times 0.01 s apart that fall inside this step.
            let (a, b) = (step.t_start_s(), step.t_end_s());
            let mut i = (a / 0.01).ceil() as i64;
            while (i as f64) * 0.01 < b {
                let t = i as f64 * 0.01;
                dense_err = dense_err.max(max_abs(&(step.interpolate(t) - OSC.exact(t))));
                samples += 1;
                i += 1;
            }
        })
        .expect("smooth problem");
        println!("tol {tol:e}: grid error {grid_err:e}, dense error {dense_err:e}");
        // 2000 sample times (measured; one may be lost to rounding at a step end).
        // Regression limits: dense / grid error measured 1.015 and 1.004, limit 3 (+ tol);
        // 198 steps at 1e-8, limit a fifth of the samples (forced steps would be 2000).
        assert!(samples >= 1999);
        assert!(dense_err < 3.0 * grid_err + tol, "{dense_err:e} vs {grid_err:e}");
        assert!(d.stats.accepted_steps < 2000 / 5, "steps were not forced");
    }
}

#[test]
fn dopri5_lands_exactly_on_t1_and_never_evaluates_beyond() {
    let t1 = 0.1 + 0.2 + 7.0;
    let probe = Probe::new(&OSC);
    let mut d = Dopri5::new(Tolerances::uniform(1e-7, 1e-7));
    let mut y = OSC.initial_state();
    let mut last_end = f64::NAN;
    let mut prev_end = 0.0;
    d.integrate_with_observer(&probe, 0.0, t1, &mut y, |step| {
        assert_eq!(step.t_start_s(), prev_end, "steps are contiguous");
        prev_end = step.t_end_s();
        last_end = step.t_end_s();
    })
    .expect("smooth problem");
    assert_eq!(last_end, t1);
    assert!(probe.max_t.get() <= t1);
    assert_eq!(probe.max_t.get(), t1);
    // Regression limit: measured 1.6e-7 at tol 1e-7, limit 10 tol.
    assert!(max_abs(&(y - OSC.exact(t1))) < 1e-6);
    assert_eq!(probe.evals.get(), d.stats.rhs_evaluations);
}

/// Event-to-event integration: chained calls continue with the step proposal and the
/// FSAL derivative (6 evaluations per step, nothing extra per call), `reset` restarts
/// (one evaluation for `f(t0)`, one for the initial step guess).
#[test]
fn dopri5_chained_calls_reuse_the_fsal_derivative_and_the_step() {
    let mut d = Dopri5::new(Tolerances::uniform(1e-8, 1e-8));
    let mut y = OSC.initial_state();
    d.integrate(&OSC, 0.0, 1.0, &mut y).expect("smooth");
    let before = d.stats;
    let h_before = d.proposed_step_s().expect("a proposal");
    d.integrate(&OSC, 1.0, 1.5, &mut y).expect("smooth");
    let steps =
        d.stats.accepted_steps + d.stats.rejected_steps - before.accepted_steps - before.rejected_steps;
    assert_eq!(d.stats.rhs_evaluations - before.rhs_evaluations, 6 * steps);
    // It continues with the proposed step: measured 5 steps, limit 7.
    assert!(steps <= (0.5 / h_before).ceil() as u64 + 2);

    d.reset();
    let before = d.stats;
    d.integrate(&OSC, 1.5, 2.0, &mut y).expect("smooth");
    let steps =
        d.stats.accepted_steps + d.stats.rejected_steps - before.accepted_steps - before.rejected_steps;
    assert_eq!(d.stats.rhs_evaluations - before.rhs_evaluations, 6 * steps + 2);

    // Many short intervals give the same accuracy as one long call.
    let mut y = OSC.initial_state();
    let mut d = Dopri5::new(Tolerances::uniform(1e-8, 1e-8));
    for i in 0..100 {
        let t0 = f64::from(i) * 0.1;
        d.integrate(&OSC, t0, t0 + 0.1, &mut y).expect("smooth");
    }
    let t_end = 99.0 * 0.1 + 0.1;
    // Regression limit: measured 5.2e-9 at tol 1e-8 (one long call: 2.8e-8), limit 100 tol.
    assert!(max_abs(&(y - OSC.exact(t_end))) < 1e-6);
}

#[test]
fn dopri5_integrates_backwards() {
    let mut d = Dopri5::new(Tolerances::uniform(1e-9, 1e-9));
    let mut y = OSC.exact(5.0);
    d.integrate(&OSC, 5.0, -1.0, &mut y).expect("smooth");
    // Regression limit: measured 1.4e-9 at tol 1e-9, limit 100 tol.
    assert!(max_abs(&(y - OSC.exact(-1.0))) < 1e-7);
}

#[test]
fn dopri5_reports_step_size_underflow_at_a_finite_time_blow_up() {
    for min_step in [1e-14, 1e-10] {
        let mut tol = Tolerances::uniform(1e-6, 1e-6);
        tol.min_step_s = min_step;
        let mut d = Dopri5::new(tol);
        let mut y = QuadraticBlowUp.initial_state();
        let r = d.integrate(&QuadraticBlowUp, 0.0, 2.0, &mut y);
        match r {
            Err(IntegrationError::StepSizeUnderflow { time_s, step_s, component, value }) => {
                println!(
                    "min step {min_step:e}: underflow at t = {time_s}, y = {value:e}, {} steps",
                    d.stats.accepted_steps
                );
                // The numerical solution blows up at 1 + O(accumulated error), on either
                // side of 1: measured 3.2e-7 at tol 1e-6, limit 10 tol.
                assert!((time_s - 1.0).abs() < 1e-5, "{time_s}");
                assert!(step_s < min_step);
                assert_eq!(component, 0);
                // The reported value is the (huge) state there, where the method stopped
                // (measured 1.5e9 and 1.5e13).
                assert!(value > 1e6, "{value}");
                assert_eq!(y[0], value);
            }
            other => panic!("expected StepSizeUnderflow, got {other:?}"),
        }
        // Regression limit: measured 202 steps.
        assert!(d.stats.accepted_steps < 5000, "stalled");
    }
}

#[test]
fn dopri5_reports_a_right_hand_side_that_becomes_nan() {
    let mut d = Dopri5::new(Tolerances::uniform(1e-6, 1e-6));
    let mut y = Vector1::new(0.0);
    match d.integrate(&NanAfterHalf, 0.0, 1.0, &mut y) {
        Err(IntegrationError::NonFinite { time_s, component, value }) => {
            // The failing trial steps shrink to min_step_s = 1e-14 before it gives up, so it
            // stops within a few of those before 0.5 (measured 7.3e-15; limit 1e-13, was 1e-9).
            assert!((time_s - 0.5).abs() < 1e-13, "{time_s}");
            assert_eq!(component, 0);
            assert!(value.is_nan());
            // y' = 1 up to there, which DOPRI5 integrates exactly: round-off only (measured
            // 5.6e-17; limit 1e-14, was 1e-9).
            assert!((y[0] - time_s).abs() < 1e-14);
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    // A non-finite initial state is refused at once.
    let mut y = Vector1::new(f64::INFINITY);
    let r = d.integrate(&NanAfterHalf, 0.0, 1.0, &mut y);
    assert!(matches!(r, Err(IntegrationError::NonFinite { time_s: 0.0, component: 0, .. })));
}

// ---------------------------------------------------------------- Rosenbrock

/// `ode23s` advances a 2nd-order solution (Shampine & Reichelt 1997): fixed steps on the
/// oscillator and on a mildly stiff, non-autonomous Prothero-Robinson problem (which
/// exercises the `df/dt` term) converge with slope 2, with analytic and with
/// finite-difference Jacobians.
#[test]
fn rosenbrock_has_order_2_with_fixed_steps() {
    let ns = [40usize, 80, 160, 320, 640];
    let hs: Vec<f64> = ns.iter().map(|&n| 4.0 / n as f64).collect();
    let pr = ProtheroRobinson { lambda_per_s: -2.0 };
    let mut orders = Vec::new();
    for analytic in [true, false] {
        let (mut e_osc, mut e_pr) = (Vec::new(), Vec::new());
        for &n in &ns {
            let mut r2 = Rosenbrock23::new(Tolerances::uniform(1e-6, 1e-6));
            let mut r1 = Rosenbrock23::new(Tolerances::uniform(1e-6, 1e-6));
            let mut y = OSC.initial_state();
            let mut z = pr.initial_state();
            if analytic {
                r2.integrate_fixed(&OSC, &Analytic, 0.0, 4.0, &mut y, n, |_| {}).expect("finite");
                r1.integrate_fixed(&pr, &Analytic, 0.0, 4.0, &mut z, n, |_| {}).expect("finite");
            } else {
                r2.integrate_fixed(&OSC, &FiniteDifference, 0.0, 4.0, &mut y, n, |_| {}).expect("finite");
                r1.integrate_fixed(&pr, &FiniteDifference, 0.0, 4.0, &mut z, n, |_| {}).expect("finite");
            }
            e_osc.push(max_abs(&(y - OSC.exact(4.0))));
            e_pr.push(max_abs(&(z - pr.exact(4.0))));
        }
        let (p_osc, p_pr) = (slope(&hs, &e_osc), slope(&hs, &e_pr));
        println!("Rosenbrock23 (analytic J: {analytic}) order: oscillator {p_osc:.3}, PR {p_pr:.3}");
        orders.push((p_osc, p_pr));
        // Truth: order 2 (measured 1.997 and 2.000, with either Jacobian).
        assert!((p_osc - 2.0).abs() < 0.2, "oscillator order {p_osc}");
        assert!((p_pr - 2.0).abs() < 0.2, "Prothero-Robinson order {p_pr}");
    }
}

/// L-stability: for `y' = lambda y` one step has the amplification
/// `R(z) = (1 + (1 - 2d) z) / (1 - d z)^2`, `z = h lambda`, which tends to 0; at
/// `z = -1e8` it is about `-4.8e-8`.
#[test]
fn rosenbrock_is_l_stable() {
    let d = Rosenbrock23::<1>::D;
    for z in [-1e8, -1e4, -1.0] {
        let sys = ExponentialDecay { rate_per_s: -z, y0: 1.0 };
        let mut r = Rosenbrock23::new(Tolerances::uniform(1e-6, 1e-6));
        let mut y = sys.initial_state();
        r.integrate_fixed(&sys, &Analytic, 0.0, 1.0, &mut y, 1, |_| {}).expect("finite");
        let stability = (1.0 + (1.0 - 2.0 * d) * z) / ((1.0 - d * z) * (1.0 - d * z));
        println!("z = {z:e}: y1 = {:e}, R(z) = {stability:e}", y[0]);
        // Up to rounding: the cancelling z^2 terms leave an absolute error ~ eps (measured
        // 5.6e-17, 2.2e-16 and 4.7e-16 for z = -1, -1e4, -1e8; the relative term was 1e-9,
        // which would have hidden an error in R(-1) of 3e-10).
        assert!((y[0] - stability).abs() <= 1e-14 * stability.abs() + 1e-14);
        if z == -1e8 {
            println!("R(-1e8) = {:e}", y[0]);
            // Damped (the value itself, -4.8e-8, is checked above).
            assert!(y[0].abs() < 1e-6);
        }
        // With a finite-difference Jacobian (a W-method: exact only up to the
        // Jacobian's error) the damping holds as well.
        let mut r = Rosenbrock23::new(Tolerances::uniform(1e-6, 1e-6));
        let mut y = sys.initial_state();
        r.integrate_fixed(&sys, &FiniteDifference, 0.0, 1.0, &mut y, 1, |_| {}).expect("finite");
        // Regression limit: measured |y1| = |R(z)| to round-off for every z, limit 2 |R|.
        assert!(y[0].abs() < 1e-6_f64.max(2.0 * stability.abs()), "{z}: {}", y[0]);
    }
}

/// Prothero-Robinson over 10 s at `rtol = atol = 1e-6`: the smooth solution `cos t`
/// limits the Rosenbrock steps, so their number does not depend on the stiffness
/// (`lambda = -1e4 .. -1e10`), while DOPRI5 is held at its stability boundary: its
/// stability polynomial `sum_{j<=5} z^j / j! + z^6 / 600` has `|R(x)| <= 1` on the
/// negative real axis down to `x = -3.3066`, so it needs about `10 |lambda| / 3.3066`
/// steps, three million for `lambda = -1e6`.
///
/// The Rosenbrock count is a few thousand, not a few hundred: on this problem `ode23s`
/// shows the classical order reduction in the stiff limit (Prothero & Robinson 1974;
/// Hairer & Wanner II, Section IV.15): its local error is `O(h^2)` instead of `O(h^3)`,
/// so `h ~ tol^(1/2)`; the achieved error still meets the tolerance.
#[test]
fn rosenbrock_takes_accuracy_limited_steps_on_a_stiff_problem() {
    let tol = Tolerances::uniform(1e-6, 1e-6);
    let mut counts = Vec::new();
    for lambda in [-1e4, -1e6, -1e8, -1e10] {
        let pr = ProtheroRobinson { lambda_per_s: lambda };
        let mut r = Rosenbrock23::new(tol);
        let mut y = pr.initial_state();
        let mut worst: f64 = 0.0;
        r.integrate_with_observer(&pr, 0.0, 10.0, &mut y, |step| {
            worst = worst.max((step.y_end()[0] - step.t_end_s().cos()).abs());
            let tm = 0.5 * (step.t_start_s() + step.t_end_s());
            worst = worst.max((step.interpolate(tm)[0] - tm.cos()).abs());
        })
        .expect("stiff but smooth");
        println!("Rosenbrock23 PR({lambda:e}): {:?}, max error {worst:e}", r.stats);
        // Regression limits at tol 1e-6: measured at worst 5.9e-7 inside steps and 5.0e-8
        // at the end; 3582 to 3859 steps.
        assert!(worst < 2e-6, "{worst:e}");
        assert!((y[0] - 10f64.cos()).abs() < 1e-6);
        assert!(r.stats.accepted_steps < 5000, "{:?}", r.stats);
        counts.push(r.stats.accepted_steps as f64);
    }
    let (lo, hi) = counts.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), &c| (lo.min(c), hi.max(c)));
    // Regression limit: measured hi / lo = 1.077.
    assert!(hi < 1.1 * lo, "step counts depend on the stiffness: {counts:?}");

    let pr = ProtheroRobinson { lambda_per_s: -1e6 };
    let mut d = Dopri5::new(tol);
    let mut y = pr.initial_state();
    d.integrate(&pr, 0.0, 10.0, &mut y).expect("stable at small steps");
    println!("DOPRI5 PR(-1e6): {:?}", d.stats);
    // Regression limit: measured 1.6e-7 at tol 1e-6.
    assert!((y[0] - 10f64.cos()).abs() < 1e-5);
    let stability_limited = 10.0 * 1e6 / 3.3066;
    let n = d.stats.accepted_steps as f64;
    // Truth: the stability boundary above; the controller holds the step on it, measured
    // 3,024,279 steps = 1.00001 times the estimate (limits 0.99 and 1.01, were 0.95 and 1.2).
    assert!(n > 0.99 * stability_limited && n < 1.01 * stability_limited, "{n}");
    let ratio = n / counts[1];
    println!("step ratio DOPRI5 / Rosenbrock23 at lambda = -1e6: {ratio:.0}");
    // Regression limit: measured 785.
    assert!(ratio > 500.0, "{ratio}");

    // The analytic Jacobian: the same steps, no evaluations for J.
    let mut ra = Rosenbrock23::new(tol);
    let mut y = pr.initial_state();
    ra.integrate_with(&pr, &Analytic, 0.0, 10.0, &mut y, |_| {}).expect("stiff but smooth");
    // Regression limits: measured 4.1e-9 at tol 1e-6, and one step apart from the run with
    // the finite-difference Jacobian (of 3855; limit 5 %).
    assert!((y[0] - 10f64.cos()).abs() < 1e-6);
    assert!((ra.stats.accepted_steps as f64 - counts[1]).abs() < 0.05 * counts[1]);
    assert_eq!(ra.stats.jacobian_evaluations, ra.stats.accepted_steps);
    // f(t0), the initial-step guess, and 2 per attempt.
    assert_eq!(ra.stats.rhs_evaluations, 2 + 2 * (ra.stats.accepted_steps + ra.stats.rejected_steps));
}

/// Robertson to t = 40 against the published reference (Hairer & Wanner II), and the
/// exact invariant `y1 + y2 + y3 = 1`.
#[test]
fn rosenbrock_solves_robertson() {
    for analytic in [false, true] {
        let mut tol = Tolerances {
            rtol: 1e-6,
            atol: Vector3::new(1e-10, 1e-14, 1e-10),
            min_step_s: 1e-14,
            max_step_s: f64::INFINITY,
            max_steps: u64::MAX,
            error_components: usize::MAX,
        };
        tol.max_step_s = 40.0;
        let mut r = Rosenbrock23::new(tol);
        let mut y = Robertson::initial_state();
        let mut worst_sum: f64 = 0.0;
        let obs = |step: &vlm_core::integrators::rosenbrock::RosenbrockDenseStep<3>| {
            worst_sum = worst_sum.max((step.y_end().sum() - 1.0).abs());
        };
        if analytic {
            r.integrate_with(&Robertson, &Analytic, 0.0, 40.0, &mut y, obs)
        } else {
            r.integrate_with(&Robertson, &FiniteDifference, 0.0, 40.0, &mut y, obs)
        }
        .expect("Robertson is smooth");
        println!("Robertson (analytic {analytic}): y(40) = {y:?}, {:?}", r.stats);
        // Truth: the reference (10 digits); the difference is the integrator's, at rtol 1e-6:
        // measured 7.2e-8 at worst (y2), limit 10 rtol (was 1e-4, 100 rtol). The invariant
        // is kept to round-off (measured 1.8e-15, limit 1e-12). Regression limit: 837 steps.
        for (i, reference) in Robertson::REFERENCE_T40.iter().enumerate() {
            let rel = ((y[i] - reference) / reference).abs();
            assert!(rel < 1e-5, "component {i}: {} vs {reference}: {rel:e}", y[i]);
        }
        assert!(worst_sum < 1e-12, "invariant drift {worst_sum:e}");
        assert!(r.stats.accepted_steps < 2000);
    }
}

/// A Van der Pol relaxation oscillation with mu = 1000 (stiff): completes in few steps and
/// stays on the limit cycle (|x| <= ~2.01).
///
/// Truth: the cycle's amplitude is 2 + 0.779 mu^(-4/3) = 2.00008 (Dorodnitsyn's 1947 asymptotic
/// formula); measured 2.00013 at tol 1e-5, limit 2.01 (was 2.05). Regression limit: 1153
/// steps.
#[test]
fn rosenbrock_van_der_pol_smoke_test() {
    let sys = VanDerPol { mu: 1000.0 };
    let mut r = Rosenbrock23::new(Tolerances::uniform(1e-5, 1e-5));
    let mut y = Vector2::new(2.0, 0.0);
    let mut max_x: f64 = 0.0;
    r.integrate_with(&sys, &Analytic, 0.0, 3000.0, &mut y, |s| {
        max_x = max_x.max(s.y_end()[0].abs());
    })
    .expect("Van der Pol is smooth");
    println!("Van der Pol mu=1000: {:?}", r.stats);
    assert!((2.0..2.01).contains(&max_x), "{max_x}");
    assert!(r.stats.accepted_steps < 20_000);
}

#[test]
fn rosenbrock_lands_exactly_on_t1_and_reports_blow_up() {
    let pr = ProtheroRobinson { lambda_per_s: -1e3 };
    let probe = Probe::new(&pr);
    let t1 = 0.1 + 0.2 + 2.0;
    let mut r = Rosenbrock23::new(Tolerances::uniform(1e-6, 1e-6));
    let mut y = pr.initial_state();
    let mut last_end = f64::NAN;
    r.integrate_with_observer(&probe, 0.0, t1, &mut y, |s| last_end = s.t_end_s()).expect("smooth");
    assert_eq!(last_end, t1);
    assert_eq!(probe.max_t.get(), t1);
    assert_eq!(probe.evals.get(), r.stats.rhs_evaluations);
    // Regression limit: measured 5.1e-7 at tol 1e-6, limit 10 tol.
    assert!((y[0] - t1.cos()).abs() < 1e-5);

    let mut r = Rosenbrock23::new(Tolerances::uniform(1e-6, 1e-6));
    let mut y = QuadraticBlowUp.initial_state();
    match r.integrate(&QuadraticBlowUp, 0.0, 2.0, &mut y) {
        Err(IntegrationError::StepSizeUnderflow { time_s, component, value, .. }) => {
            println!("Rosenbrock23 blow-up: underflow at t = {time_s}, y = {value:e}");
            // Regression limits (the blow-up at t = 1, second order at tol 1e-6): measured
            // 4.5e-5 and y = 2.2e12.
            assert!((time_s - 1.0).abs() < 1e-3, "{time_s}");
            assert_eq!(component, 0);
            assert!(value > 1e6, "{value}");
            assert_eq!(y[0], value);
        }
        other => panic!("expected StepSizeUnderflow, got {other:?}"),
    }
}

/// The forward-difference Jacobian agrees with the analytic one of Robertson's problem
/// (entries spanning 10 orders of magnitude) to the expected `sqrt(eps)`-level accuracy.
#[test]
fn finite_difference_jacobian_matches_the_analytic_one() {
    let y = Vector3::new(0.8, 2.0e-5, 0.2);
    let mut f = Vector3::zeros();
    Robertson.rhs(0.0, &y, &mut f);
    let tol = Tolerances {
        rtol: 1e-6,
        atol: Vector3::new(1e-10, 1e-14, 1e-10),
        min_step_s: 1e-14,
        max_step_s: 1.0,
        max_steps: u64::MAX,
        error_components: usize::MAX,
    };
    let at = LinearisationPoint { t_s: 0.0, y: &y, f: &f, h_s: 1e-3, tol: &tol };
    let mut j_fd = SMatrix::<f64, 3, 3>::zeros();
    let mut t_fd = Vector3::zeros();
    let evals = FiniteDifference.evaluate(&Robertson, &at, &mut j_fd, &mut t_fd);
    assert_eq!(evals, 4);
    let mut j = SMatrix::<f64, 3, 3>::zeros();
    Robertson.jacobian(0.0, &y, &mut j);
    let scale = j.amax();
    // Truth, up to the differences' ~sqrt(eps) = 1.5e-8 of the scale: measured 5.1e-9,
    // limit 1e-6.
    assert!((j_fd - j).amax() < 1e-6 * scale, "{j_fd} vs {j}");
    assert!(t_fd.amax() == 0.0, "autonomous: {t_fd}");
}

/// A strategy whose Jacobian makes `W = I - h d J` exactly singular at the step size
/// it is evaluated for (`J = 1 / (h d)`, and `(1/d) d == 1` in binary64 for h = 1).
struct SingularAtFirstStep;

impl JacobianStrategy<1, ExponentialDecay> for SingularAtFirstStep {
    fn evaluate(
        &self,
        _sys: &ExponentialDecay,
        at: &LinearisationPoint<'_, 1>,
        jac: &mut SMatrix<f64, 1, 1>,
        dfdt: &mut Vector1<f64>,
    ) -> u64 {
        jac[(0, 0)] = 1.0 / (at.h_s * Rosenbrock23::<1>::D);
        dfdt[0] = 0.0;
        0
    }
}

#[test]
fn rosenbrock_singular_iteration_matrix() {
    assert_eq!(1.0 - Rosenbrock23::<1>::D * (1.0 / Rosenbrock23::<1>::D), 0.0);
    let sys = ExponentialDecay { rate_per_s: 1.0, y0: 1.0 };
    let mut r = Rosenbrock23::new(Tolerances::uniform(1e-6, 1e-6));
    let mut y = sys.initial_state();
    let res = r.integrate_fixed(&sys, &SingularAtFirstStep, 0.0, 1.0, &mut y, 1, |_| {});
    assert_eq!(res, Err(IntegrationError::SingularMatrix { time_s: 0.0, step_s: 1.0 }));
    assert_eq!(y[0], 1.0, "state untouched");
}

/// Regression: an interval that exceeds the step bound by one rounding error
/// (0.15 - 0.145 = 0.0050000000000000044 with `max_step_s` = 0.005) used to end with a
/// zero-length remainder and a spurious step-size underflow.
#[test]
fn interval_longer_than_max_step_by_a_rounding_error_lands_on_t1() {
    use vlm_core::integrators::rosenbrock::Rosenbrock23;
    let sys = vlm_core::test_models::ExponentialDecay { rate_per_s: 1.0, y0: 1.0 };
    let mut tol = vlm_core::integrators::Tolerances::<1>::uniform(1e-12, 1e-14);
    tol.max_step_s = 0.005;
    let mut d = vlm_core::integrators::dopri5::Dopri5::new(tol);
    let mut r = Rosenbrock23::new(tol);
    for k in 0..200_u32 {
        let (t0, t1) = (f64::from(k) / 200.0, f64::from(k + 1) / 200.0);
        let mut y = nalgebra::SVector::<f64, 1>::from([1.0]);
        d.integrate(&sys, t0, t1, &mut y).expect("dopri5 lands on t1");
        let mut y = nalgebra::SVector::<f64, 1>::from([1.0]);
        r.integrate(&sys, t0, t1, &mut y).expect("rosenbrock lands on t1");
    }
}

/// RK4's real stability boundary: on `y' = -lambda y`, 10^4 steps just inside it decay and
/// just outside it grow.
#[test]
fn rk4_real_stability_limit() {
    struct Decay(f64);
    impl OdeSystem<1> for Decay {
        fn rhs(&self, _t: f64, y: &Vector1<f64>, d: &mut Vector1<f64>) {
            d[0] = -self.0 * y[0];
        }
    }
    let lambda = 3.0e4;
    let run = |factor: f64| {
        let mut y = Vector1::new(1.0);
        let mut stats = Stats::default();
        let h = factor * rk4::REAL_STABILITY_LIMIT / lambda;
        for k in 0..10_000 {
            rk4::step(&Decay(lambda), f64::from(k) * h, &mut y, h, &mut stats);
        }
        y[0].abs()
    };
    // Truth: |R| < 1 inside, > 1 outside (measured 5.7e-19 and 1.7e18 after 10^4 steps).
    assert!(run(0.999) < 1.0, "{}", run(0.999));
    assert!(run(1.001) > 1.0, "{}", run(1.001));
    // On the boundary |R| = 1 to rounding (measured 0; limit ~2 ulp of the largest term,
    // z^2 / 2 = 3.9).
    let z = -rk4::REAL_STABILITY_LIMIT;
    assert!((1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0 - 1.0).abs() < 1e-15);
}

/// The step budget: a call that needs more step attempts than `max_steps` stops with
/// `TooManySteps` at the time it reached, for both adaptive methods; with room to spare the
/// same call succeeds.
#[test]
fn the_step_budget_stops_a_crawl() {
    struct Decay(f64);
    impl OdeSystem<1> for Decay {
        fn rhs(&self, _t: f64, y: &Vector1<f64>, d: &mut Vector1<f64>) {
            d[0] = -self.0 * y[0] + 1.0;
        }
    }
    // Stiff for DOPRI5: stability limits its steps to about 3.3 / 1e6 s, so 1 s needs
    // about 3e5 of them.
    let sys = Decay(1e6);
    let mut tol = Tolerances::uniform(1e-6, 1e-12);
    tol.max_steps = 1000;
    let mut y = Vector1::new(0.0);
    match Dopri5::new(tol).integrate(&sys, 0.0, 1.0, &mut y) {
        Err(IntegrationError::TooManySteps { time_s, steps, component, .. }) => {
            assert_eq!((steps, component), (1000, 0));
            // 1000 steps of ~3.3e-6 s reach ~3.3e-3 s (measured 3.2e-3 s), limit 0.01 s.
            assert!(time_s > 0.0 && time_s < 0.01, "{time_s}");
        }
        other => panic!("expected TooManySteps, got {other:?}"),
    }
    // The L-stable method takes few steps on the same problem, within the same budget.
    let mut y = Vector1::new(0.0);
    Rosenbrock23::new(tol).integrate(&sys, 0.0, 1.0, &mut y).expect("within budget");
    // Truth: the steady state 1 / 1e6, after 1e6 time constants; limit the atol (measured 0).
    assert!((y[0] - 1e-6).abs() < 1e-12);
    // And it too stops when its budget is smaller than it needs.
    tol.max_steps = 3;
    let mut y = Vector1::new(0.0);
    assert!(matches!(
        Rosenbrock23::new(tol).integrate(&sys, 0.0, 1.0, &mut y),
        Err(IntegrationError::TooManySteps { steps: 3, .. })
    ));
}
