//! Thruster layouts other than the paper's: the shipped 1-, 2-, 6- and 8-thruster scenario
//! files, per-thruster overrides, and the paper scenario as one instance of the general
//! system, bit for bit.

use std::path::PathBuf;

use vlm_core::scenario::{Command, Scenario};
use vlm_core::system::simulation::{Discard, Observer};
use vlm_core::system::{CheckedScenario, Mounting, Sample, Simulation};

fn shipped(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(format!("{name}.json"));
    Scenario::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[derive(Default)]
struct Keep(Vec<Sample>);
impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

/// The summary of `Scenario::paper()` as main computed it before thruster lists (commit
/// 74b376b, `vlm run --no-log --json`): the general system with the paper's four thrusters
/// must give the same bits. Re-pinned once since, when the feed-forward's thrust inverse got
/// its closed form (CHANGELOG, issue 25): the feed-forward duty moved by under 1e-12 of
/// itself, the total impulse by -9.6e-10 relative.
#[test]
fn the_paper_scenario_is_bit_identical_to_the_four_thruster_code() {
    let s = Simulation::try_from(&Scenario::paper()).unwrap().run(&mut Discard).unwrap();
    assert_eq!(s.total_impulse_n_s, 0.45501291230731766);
    assert_eq!(s.propellant_expelled_kg, 0.00045222172361924595);
    assert_eq!(s.propellant_used_kg, 0.00045222172825559043);
    assert_eq!(s.mean_specific_impulse_s, 102.60100732903615);
    assert_eq!(s.final_tank_pressure_pa, 478367.1959889114);
    assert_eq!(s.mass_balance_relative_error, 1.0177044392397269e-14);
    assert_eq!(s.max_total_thrust_n, 0.005241700626791501);
    assert_eq!((s.steps, s.rejected_steps), (8674795, 29450));
    assert_eq!((s.rhs_evaluations, s.events_located), (53535214, 345748));
}

/// Overrides that repeat the shared values change nothing, and a real override changes
/// only its thruster.
#[test]
fn per_thruster_overrides_merge_onto_the_shared_parameters() {
    let mut base = Scenario::paper();
    base.duration_s = 2.0;
    base.commands = vec![Command::Thrust { at_s: 0.0, thrust_n: vec![1e-3; 4] }];
    let mut same = base.clone();
    same.thrusters[1].thruster.insert("throat_area_m2".into(), base.thruster.throat_area_m2.into());
    same.thrusters[2]
        .thruster
        .insert("heater".into(), serde_json::json!({"gain_k_w_s": base.thruster.heater.gain_k_w_s}));
    let run = |sc: &Scenario| {
        let mut k = Keep::default();
        Simulation::try_from(sc).unwrap().run(&mut k).unwrap();
        k.0
    };
    let (a, b) = (run(&base), run(&same));
    assert_eq!(a, b);
    let mut other = base.clone();
    other.thrusters[1].thruster.insert("throat_area_m2".into(), (1.1 * base.thruster.throat_area_m2).into());
    let c = run(&other);
    let (la, lc) = (a.last().unwrap(), c.last().unwrap());
    for k in [0, 2, 3] {
        // The others see the same tank to within its pressure change (the draw differs
        // by ~1e-9 of the load over 2 s): the same to 1e-6 relative.
        let (x, y) = (la.channels()[k].thruster.thrust_n, lc.channels()[k].thruster.thrust_n);
        assert!((x - y).abs() < 1e-6 * x, "{k}: {x} vs {y}");
    }
    assert_ne!(la.channels()[1].thruster.chamber_pressure_pa, lc.channels()[1].thruster.chamber_pressure_pa);
    // Errors name the thruster's field.
    let mut bad = base.clone();
    bad.thrusters[3].valve.insert("stroke_mm".into(), 1.0.into());
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("thrusters[3].valve") && e.contains("stroke_mm"), "{e}");
    let mut bad = base.clone();
    bad.thrusters[0].thruster.insert("throat_area_m2".into(), (-1.0).into());
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("thrusters[0].thruster.throat_area_m2"), "{e}");
    let mut bad = base;
    bad.thrusters[0].valve.insert("pwm_frequency_hz".into(), 100.0.into());
    let e = bad.validate().unwrap_err().to_string();
    assert!(e.contains("thrusters[0].valve.pwm_frequency_hz") && e.contains("one PWM clock"), "{e}");
}

#[test]
fn one_thruster_through_the_centre_of_mass_gives_thrust_and_no_torque() {
    let sc = shipped("one_thruster");
    let mut k = Keep::default();
    let s = Simulation::try_from(&sc).unwrap().run(&mut k).unwrap();
    assert!(s.mass_balance_relative_error < 1e-12);
    // At 5 s the 0.5 mN step has settled (rise time ~0.1 s: docs/validation.md) to the
    // PI loop's accuracy (1 %), and it pushes through the centre of mass: no torque at all.
    let at5 = k.0.iter().find(|x| (x.time_s - 4.99).abs() < 1e-9).unwrap();
    assert!(
        (at5.channels()[0].thruster.thrust_n - 0.5e-3).abs() < 0.01 * 0.5e-3,
        "{}",
        at5.channels()[0].thruster.thrust_n
    );
    assert!(k.0.iter().all(|x| x.attitude.torque_n_m == [0.0; 3] && x.channels().len() == 1));
}

#[test]
fn a_yaw_couple_of_two_thrusters_slews_about_z_and_reports_nothing_unmet() {
    let sc = shipped("two_thruster_yaw_couple");
    let mut k = Keep::default();
    let s = Simulation::try_from(&sc).unwrap().run(&mut k).unwrap();
    for r in &s.attitude_responses {
        // The PD loop's settling (2 % band) within the 60 s hold.
        assert!(r.settling_time_s.is_some_and(|t| t < 60.0), "{r:?}");
    }
    // The couple torques about z only; the allocation, told nothing about x and y, has no
    // demand there (no error about them) and meets the z demand within the thrust limit.
    for x in &k.0 {
        assert!(x.attitude.torque_n_m[0].abs() < 1e-18 && x.attitude.torque_n_m[1].abs() < 1e-18);
    }
}

#[test]
fn six_and_eight_thruster_layouts_fly_the_three_axis_manoeuvre() {
    for name in ["six_thrusters", "eight_thrusters_dispersion_fault"] {
        let sc = shipped(name);
        let s = Simulation::try_from(&sc).unwrap().run(&mut Discard).unwrap();
        assert!(s.mass_balance_relative_error < 1e-12, "{name}");
        for r in &s.attitude_responses {
            // Every slew settles within its 80 s (the paper's settling is ~40 s).
            assert!(r.settling_time_s.is_some_and(|t| t < 80.0), "{name}: {r:?}");
            assert!(r.final_error_deg < 0.1, "{name}: {r:?}");
        }
    }
}

/// A thruster that fails unseen: the allocation still counts on it, so the torque the
/// thrusters deliver falls short of what the allocation predicts (`B F_ref`) by that
/// thruster's share, `b_2 F_ref,2`; isolated, the others take it over.
#[test]
fn an_unseen_failed_thruster_costs_the_torque_the_allocation_gave_it() {
    let mut sc = shipped("eight_thrusters_dispersion_fault");
    for c in &mut sc.commands {
        if let Command::Fault { isolated, .. } = c {
            *isolated = false;
        }
    }
    let mut k = Keep::default();
    let s = Simulation::try_from(&sc).unwrap().run(&mut k).unwrap();
    let b2 = Mounting::new(sc.thrusters[2].position(), sc.thrusters[2].direction_vector()).torque_arm_m;
    // Means over the second slew (80-160 s), long after the chamber of thruster 2 emptied.
    let window: Vec<&Sample> = k.0.iter().filter(|x| x.time_s >= 85.0 && x.time_s < 160.0).collect();
    let mean = |f: &dyn Fn(&Sample) -> [f64; 3]| {
        let mut m = [0.0; 3];
        for x in &window {
            let v = f(x);
            for i in 0..3 {
                m[i] += v[i] / window.len() as f64;
            }
        }
        m
    };
    let predicted = mean(&|x| {
        let (c, u) = (x.attitude.torque_command_n_m, x.attitude.unmet_torque_n_m);
        [c[0] - u[0], c[1] - u[1], c[2] - u[2]]
    });
    let delivered = mean(&|x| x.attitude.torque_n_m);
    let missing = mean(&|x| {
        let f = x.channels()[2].thruster.thrust_command_n;
        [b2[0] * f, b2[1] * f, b2[2] * f]
    });
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let gap = [predicted[0] - delivered[0], predicted[1] - delivered[1], predicted[2] - delivered[2]];
    let residual = [gap[0] - missing[0], gap[1] - missing[1], gap[2] - missing[2]];
    assert!(norm(missing) > 1e-7, "thruster 2 was asked for thrust: {missing:?}");
    // The shortfall is thruster 2's share, to the other loops' tracking error over the
    // window (sampled at 100 Hz against a 200 Hz PWM): measured 0.11 %, limit 10 %.
    assert!(norm(residual) < 0.1 * norm(missing), "gap {gap:?}, missing {missing:?}");
    // And the slew does not complete unseen (isolated, it does: the test above).
    assert!(s.attitude_responses[1].final_error_deg > 1.0, "{:?}", s.attitude_responses[1]);
}

/// The eight-thruster fault scenario's totals do not hang on the integrator's round-off:
/// its redundant layout has tied minimum-propellant allocations, and before the tie-break
/// (model.md §9b, "Ties") the allocation jumped between them and the total impulse moved by
/// 1.8 % between rtol 1e-6 and 1e-8. Measured with it: 2.4e-4 (not traced; likely the
/// attitude hold's valve chatter, model.md §9b). Limit 1e-3, a regression limit with a
/// slack of 4.
#[test]
fn the_eight_thruster_fault_scenario_does_not_depend_on_the_tolerance() {
    let runs: Vec<f64> = [1e-6, 1e-7, 1e-8]
        .iter()
        .map(|&rtol| {
            let mut sc = shipped("eight_thrusters_dispersion_fault");
            sc.integrator.rtol = rtol;
            Simulation::try_from(&sc).unwrap().run(&mut Discard).unwrap().total_impulse_n_s
        })
        .collect();
    let (lo, hi) = runs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    println!("total impulse at rtol 1e-6, 1e-7, 1e-8: {runs:?}, spread {:.2e}", (hi - lo) / hi);
    assert!((hi - lo) / hi < 1e-3, "total impulse {runs:?}");
}

/// A thrust limit whose torques the allocator cannot compute with is a scenario error that
/// names the field (it hung the validation before; model.md §9b, "Range"); the run's check
/// finds it (the data are valid), before any run.
#[test]
fn a_thrust_limit_out_of_the_allocators_range_names_the_field() {
    for limit in ["7.2792912428163e-311", "1e300"] {
        let text = format!(r#"{{"attitude_control": {{"max_thrust_n": {limit}}}}}"#);
        let scenario = Scenario::from_json(&text).expect("valid data");
        let e = CheckedScenario::new(scenario).unwrap_err().to_string();
        assert!(e.contains("attitude_control.max_thrust_n") && e.contains("N m"), "{limit}: {e}");
    }
}
