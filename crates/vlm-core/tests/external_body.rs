//! Propulsion-only mode (issue 23 item 3): `body = "external"` integrates the tank, valves,
//! chambers and chips only, and gives every thruster's force, torque and exact impulse for
//! another simulator's body.

use nalgebra::Vector3;
use vlm_core::scenario::{BodyModel, Command, Scenario};
use vlm_core::system::{Simulation, TotalsSample};

mod keep;
use keep::Keep;

fn run(s: &Scenario) -> Keep {
    let mut keep = Keep::default();
    Simulation::try_from(s).unwrap().run(&mut keep).unwrap();
    keep
}

fn external(mut s: Scenario) -> Scenario {
    s.body = BodyModel::External;
    s
}

#[test]
fn the_propulsion_is_the_same_with_vlms_body_and_without_bit_for_bit() {
    // The thrust phase of the paper, and a torque demand through vlm's allocation: the
    // channels never see the body (partitioned stepping), so the propulsion must not move.
    let mut paper = Scenario::paper();
    paper.duration_s = 25.0;
    paper.commands.retain(|c| matches!(c, Command::Thrust { .. }));
    let mut torque = Scenario::paper();
    torque.duration_s = 5.0;
    torque.commands = vec![Command::Torque { at_s: 0.0, torque_n_m: [2e-6, -1e-6, 5e-7] }];
    for (name, s) in [("thrust phase", paper), ("torque demand", torque)] {
        let (rigid, ext) = (run(&s), run(&external(s.clone())));
        assert_eq!(rigid.samples.len(), ext.samples.len(), "{name}");
        for (a, b) in rigid.samples.iter().zip(&ext.samples) {
            assert_eq!(a.channels(), b.channels(), "{name} at {} s", a.time_s);
            assert_eq!(a.tank, b.tank, "{name} at {} s", a.time_s);
            assert_eq!(a.totals, b.totals, "{name} at {} s", a.time_s);
        }
        // Without the body the attitude stays where it started.
        let last = ext.samples.last().unwrap();
        assert_eq!(last.attitude.quaternion, [1.0, 0.0, 0.0, 0.0], "{name}");
        assert_eq!(last.attitude.rate_rad_s, [0.0; 3], "{name}");
        if name == "torque demand" {
            // (The paper's symmetric thrust phase gives no torque at all.)
            assert_ne!(rigid.samples.last().unwrap().attitude.rate_rad_s, [0.0; 3]);
        }
    }
}

#[test]
fn each_thrusters_force_torque_and_impulse_add_up() {
    let mut s = external(Scenario::paper());
    s.duration_s = 2.0;
    s.commands = vec![Command::Duty { at_s: 0.0, duty: vec![0.6, 0.0, 0.3, 0.0] }];
    let keep = run(&s);
    let mounts: Vec<_> = s.thrusters.iter().map(|t| (t.direction_vector(), t.position())).collect();
    for x in &keep.samples {
        let mut force = Vector3::zeros();
        let (mut linear, mut angular) = (Vector3::zeros(), Vector3::zeros());
        for (c, ch) in x.channels().iter().enumerate() {
            let e = mounts[c].0.normalize();
            let arm = mounts[c].1.cross(&e);
            let t = &ch.thruster;
            // Exactly the thrust along the thruster, its arm, its quadrature.
            assert_eq!(t.force_n, <[f64; 3]>::from(e * t.thrust_n));
            assert_eq!(t.torque_about_cm_n_m, <[f64; 3]>::from(arm * t.thrust_n));
            force += e * t.thrust_n;
            linear += e * t.impulse_n_s;
            angular += arm * t.impulse_n_s;
        }
        let TotalsSample { total_force_n, total_impulse_vector_n_s, total_angular_impulse_n_m_s, .. } =
            x.totals;
        assert_eq!(total_force_n, <[f64; 3]>::from(force));
        assert_eq!(total_impulse_vector_n_s, <[f64; 3]>::from(linear));
        assert_eq!(total_angular_impulse_n_m_s, <[f64; 3]>::from(angular));
        // The torque sum is eq. (9)'s, as the attitude part has it.
        let torque: Vector3<f64> =
            x.channels().iter().map(|c| Vector3::from(c.thruster.torque_about_cm_n_m)).sum();
        assert!((torque - Vector3::from(x.attitude.torque_n_m)).norm() <= 1e-15 * torque.norm().max(1e-30));
    }
    assert!(keep.samples.last().unwrap().totals.total_impulse_n_s > 0.0);
}

#[test]
fn the_angular_impulse_is_what_vlms_own_body_takes() {
    // Truth: vlm's rigid body (8), started at rest, integrated by its own error-controlled
    // stepper from the period-mean torques. The body-frame angular momentum I w equals the
    // angular impulse up to the body's turn theta (the frames part by theta, and the
    // gyroscopic term w x I w is of that order): limit 2 theta of it, theta from the run.
    let mut s = Scenario::paper();
    s.duration_s = 0.3;
    s.commands = vec![Command::Duty { at_s: 0.0, duty: vec![0.8, 0.0, 0.0, 0.0] }];
    let rigid = run(&s);
    let ext = run(&external(s.clone()));
    let i = s.spacecraft.inertia_kg_m2;
    let (a, b) = (rigid.samples.last().unwrap(), ext.samples.last().unwrap());
    let momentum = i * Vector3::from(a.attitude.rate_rad_s);
    let angular = Vector3::from(b.totals.total_angular_impulse_n_m_s);
    let theta = 2.0 * a.attitude.quaternion[0].clamp(-1.0, 1.0).acos();
    assert!(angular.norm() > 0.0 && theta > 0.0 && theta < 1e-2, "theta {theta}");
    let gap = (momentum - angular).norm() / angular.norm();
    assert!(gap <= 2.0 * theta, "{momentum:?} against {angular:?}: {gap:e} relative, theta {theta:e}");
}

#[test]
fn what_needs_a_body_is_refused_with_the_field() {
    let mut s = external(Scenario::paper());
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("commands[9].kind") && e.contains("no attitude controller"), "{e}");
    s.commands.truncate(9);
    s.validate().unwrap();
    s.initial.rate_rad_s = [0.0, 1e-3, 0.0];
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("initial.rate_rad_s[1]"), "{e}");
    s.initial.rate_rad_s = [0.0; 3];
    s.integrator.coupling = vlm_core::scenario::Coupling::Coupled;
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("integrator.coupling"), "{e}");
    // At run time too.
    s.integrator.coupling = vlm_core::scenario::Coupling::Partitioned;
    s.duration_s = 0.1;
    let mut sim = Simulation::try_from(&s).unwrap();
    let e = sim.command(Command::Attitude { at_s: 0.0, roll_deg: 1.0, pitch_deg: 0.0, yaw_deg: 0.0 });
    assert!(e.unwrap_err().to_string().contains("command.kind"));
    // The scenario file says it in one word.
    let text = r#"{"body": "external", "commands": []}"#;
    assert_eq!(Scenario::from_json(text).unwrap().body, BodyModel::External);
}
