//! The shortcuts of partitioned stepping (the tank pressure lagged by one period, each
//! channel on its own integrator, the body after them under the period's mean torque)
//! against one tightly toleranced integration of the whole coupled state
//! (`integrator.coupling = "coupled"`): the paper scenario's first 200 s, which hold the
//! whole thrust sequence (0-180 s) and the first 20 s of the roll manoeuvre at 180 s.
//! docs/validation.md §7 has the table these assertions bound.

use vlm_core::scenario::{Coupling, Scenario};
use vlm_core::system::simulation::Observer;
use vlm_core::system::{RunSummary, Sample, Simulation};

#[derive(Default)]
struct Keep(Vec<Sample>);
impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

fn run(coupling: Coupling, rtol: f64) -> (RunSummary, Vec<Sample>) {
    let mut s = Scenario::paper();
    s.duration_s = 200.0;
    s.integrator.coupling = coupling;
    s.integrator.rtol = rtol;
    let mut keep = Keep::default();
    let summary = Simulation::try_from(&s).unwrap().run(&mut keep).unwrap();
    (summary, keep.0)
}

/// The largest differences between two runs' samples: attitude (deg), chamber pressure
/// relative to the largest chamber pressure of the run, chip temperature (K).
fn sample_differences(a: &[Sample], b: &[Sample]) -> (f64, f64, f64) {
    assert_eq!(a.len(), b.len());
    let p_max = b
        .iter()
        .flat_map(|x| x.channels().iter().map(|c| c.thruster.chamber_pressure_pa))
        .fold(0.0, f64::max);
    let (mut att, mut p, mut t) = (0.0_f64, 0.0_f64, 0.0_f64);
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.time_s, y.time_s);
        let qx = nalgebra::Vector4::from(x.attitude.quaternion);
        let qy = nalgebra::Vector4::from(y.attitude.quaternion);
        att = att.max(vlm_core::attitude::quaternion::angle_between(&qx, &qy).to_degrees());
        for (cx, cy) in x.channels().iter().zip(y.channels()) {
            p = p.max((cx.thruster.chamber_pressure_pa - cy.thruster.chamber_pressure_pa).abs() / p_max);
            t = t.max((cx.thruster.chip_temperature_k - cy.thruster.chip_temperature_k).abs());
        }
    }
    (att, p, t)
}

#[test]
fn partitioned_stepping_agrees_with_the_fully_coupled_integration() {
    let (reference, ref_samples) = run(Coupling::Coupled, 1e-9);
    let rel = |a: f64, b: f64| ((a - b) / b).abs();
    // Regression limits fitted to our own output, per rtol of the partitioned run: measured
    // (impulse, attitude deg, chamber pressure) = (4.3e-7, 5.3e-5, 6.6e-5) at 1e-6 and
    // (1.7e-8, 5.3e-5, 5.2e-7) at 1e-9; each limit is the measured value times 3. The
    // attitude difference does not shrink with rtol: it is the body's mean torque per
    // 5 ms period, the one shortcut that is not a tolerance.
    for (rtol, limits) in [(1e-6, (1.3e-6, 1.6e-4, 2.0e-4)), (1e-9, (5.2e-8, 1.6e-4, 1.6e-6))] {
        let (part, samples) = run(Coupling::Partitioned, rtol);
        let d_impulse = rel(part.total_impulse_n_s, reference.total_impulse_n_s);
        let d_propellant = rel(part.propellant_used_kg, reference.propellant_used_kg);
        let (d_att_deg, d_p, d_t_k) = sample_differences(&samples, &ref_samples);
        eprintln!(
            "coupled-table rtol {rtol:e}: impulse {d_impulse:.2e}, propellant {d_propellant:.2e}, \
             attitude {d_att_deg:.2e} deg, chamber pressure {d_p:.2e}, chip {d_t_k:.2e} K \
             (steps {} vs {})",
            part.steps, reference.steps
        );
        // Limits: the accuracy contract of docs/performance.md for a reduced mode (impulse
        // and propellant 1e-4 relative, attitude 0.01 deg, chamber pressure 1 % at every
        // sample, chip temperature 0.01 K), which the exact mode must meet with room to
        // spare. The measured values are in docs/validation.md §7.
        assert!(d_impulse < 1e-4, "impulse {d_impulse:e}");
        assert!(d_propellant < 1e-4, "propellant {d_propellant:e}");
        assert!(d_att_deg < 0.01, "attitude {d_att_deg:e} deg");
        assert!(d_p < 0.01, "chamber pressure {d_p:e}");
        assert!(d_t_k < 0.01, "chip temperature {d_t_k:e} K");
        assert!(
            d_impulse < limits.0 && d_propellant < limits.0,
            "regression: {d_impulse:e}, {d_propellant:e}"
        );
        assert!(d_att_deg < limits.1, "regression: attitude {d_att_deg:e} deg");
        assert!(d_p < limits.2, "regression: chamber pressure {d_p:e}");
    }
}
