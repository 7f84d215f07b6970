//! Reliability: no silent wrong answer from the parts outside the channels' error control
//! (the rigid body's step, the tank running dry), and failures that name time and state.

use nalgebra::{Vector3, Vector4};
use vlm_core::attitude::RigidBody;
use vlm_core::scenario::Scenario;
use vlm_core::system::simulation::{Discard, Observer};
use vlm_core::system::{CheckedScenario, Model, Sample, Simulation};

/// Keeps every recorded sample.
#[derive(Default)]
struct Keep(Vec<Sample>);
impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

/// A torque-free coast (no commands: every valve stays shut) spinning at `rate_rad_s`,
/// with PWM periods of `1 / pwm_hz`.
fn coast(pwm_hz: f64, rate_rad_s: [f64; 3], duration_s: f64) -> Scenario {
    let mut s = Scenario::paper();
    s.name = "coast".into();
    s.commands.clear();
    s.duration_s = duration_s;
    s.valve.pwm_frequency_hz = pwm_hz;
    s.recorder.rate_hz = s.recorder.rate_hz.min(pwm_hz);
    s.initial.rate_rad_s = rate_rad_s;
    s
}

fn final_attitude(s: &Scenario) -> (Vector4<f64>, Vector3<f64>) {
    let mut sim = Simulation::try_from(s).expect("valid");
    sim.run(&mut Discard).expect("runs");
    (sim.model().quaternion(sim.state()), sim.model().rate(sim.state()))
}

#[test]
fn a_fast_spin_under_long_pwm_periods_keeps_norm_energy_and_momentum() {
    // Issue 10 item 2: at 1 Hz PWM and this spin one RK4 step per period took the
    // quaternion norm to 0.65 and lost 29 % of the energy; at 0.2 Hz the state went NaN.
    let w0 = [0.5, 0.3, 2.0];
    for rtol in [1e-6, 1e-9] {
        for pwm_hz in [1.0, 0.2] {
            let mut s = coast(pwm_hz, w0, 60.0);
            s.integrator.rtol = rtol;
            let body = RigidBody::new(s.spacecraft.clone()).unwrap();
            let sim0 = Simulation::try_from(&s).unwrap();
            let q0 = sim0.model().quaternion(sim0.state());
            let (q, w) = final_attitude(&s);
            let w0v = Vector3::from(w0);
            // Truths of the torque-free rigid body: |q| = 1, energy and inertial angular
            // momentum constant. Tolerance: 20 rtol, the body's error control being local
            // (per step) and the 60 s coast ~120 rad of rotation; measured at rtol 1e-6:
            // |q| 1.2e-6, energy 5.3e-6, momentum 6.8e-6 (so the bound has a slack of 3);
            // at 1e-9 the errors fall with the tolerance, showing they are the method's.
            let bound = 20.0 * rtol;
            let norm_err = (q.norm() - 1.0).abs();
            assert!(norm_err < bound, "{pwm_hz} Hz, rtol {rtol}: |q| - 1 = {norm_err:e}");
            let e0 = body.kinetic_energy_j(&w0v);
            let de = (body.kinetic_energy_j(&w) - e0).abs() / e0;
            assert!(de < bound, "{pwm_hz} Hz, rtol {rtol}: energy changed by {de:e}");
            let h0 = body.angular_momentum_inertial(&q0, &w0v);
            let h1 = body.angular_momentum_inertial(&q, &w);
            let dh = (h1 - h0).norm() / h0.norm();
            assert!(dh < bound, "{pwm_hz} Hz, rtol {rtol}: inertial angular momentum changed by {dh:e}");
        }
    }
}

#[test]
fn a_torque_free_coast_does_not_depend_on_the_pwm_period() {
    // Truth: with no torque the body's motion is independent of how the time is cut into
    // PWM periods. The reference is the same coast at 200 Hz (12000 periods).
    let w0 = [0.5, 0.3, 2.0];
    let (q_ref, w_ref) = final_attitude(&coast(200.0, w0, 60.0));
    for pwm_hz in [1.0, 0.2, 0.05] {
        let (q, w) = final_attitude(&coast(pwm_hz, w0, 60.0));
        let angle = vlm_core::attitude::quaternion::angle_between(&q, &q_ref);
        // 120 rad of rotation at rtol 1e-6: 20 rtol of it is 2.4e-3 rad (the bound of the
        // test above); measured 1.1e-4 to 1.3e-4 rad.
        assert!(angle < 2.4e-3, "{pwm_hz} Hz: {angle:e} rad from the 200 Hz run");
        assert!((w - w_ref).norm() < 2e-5 * w_ref.norm(), "{pwm_hz} Hz: rate {w:?} vs {w_ref:?}");
    }
}

#[test]
fn a_fast_spin_is_logged_with_a_finite_attitude() {
    let mut keep = Keep::default();
    let s = coast(0.2, [0.5, 0.3, 2.0], 60.0);
    Simulation::try_from(&s).unwrap().run(&mut keep).unwrap();
    assert!(keep.0.len() >= 12);
    for x in &keep.0 {
        let n: f64 = x.attitude.quaternion.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() < 1e-5, "t = {}: |q| = {n}", x.time_s);
        assert!(x.attitude.euler_deg.iter().all(|v| v.is_finite()));
    }
}

/// Records the `/log` events.
#[derive(Default)]
struct Events(Vec<(f64, String)>);
impl Observer for Events {
    fn event(&mut self, t: f64, m: &str) {
        self.0.push((t, m.to_owned()));
    }
}

fn thrust_all(thrust_n: f64) -> Vec<vlm_core::scenario::Command> {
    vec![vlm_core::scenario::Command::Thrust { at_s: 0.0, thrust_n: vec![thrust_n; 4] }]
}

/// Runs `s` and checks what holds whenever the tank runs dry: no mass negative, the mass
/// balance exact to round-off, the empty time in the summary and on `/log`. Returns the
/// summary and the empty time.
fn runs_dry(s: &Scenario) -> (vlm_core::system::RunSummary, f64) {
    let mut ev = Events::default();
    let mut sim = Simulation::try_from(s).expect("valid");
    let summary = sim.run(&mut ev).expect("runs");
    let y = sim.state();
    assert!(y.iter().all(|v| v.is_finite()));
    assert!(summary.final_tank_propellant_kg >= 0.0, "{}", summary.final_tank_propellant_kg);
    // The residual is below the location tolerance (1e-12 of the load).
    assert!(summary.final_tank_propellant_kg <= 1e-12 * s.tank.initial_propellant_kg);
    for c in 0..4 {
        let ch = Model::chamber(y, c);
        assert!(ch.liquid_mass_kg >= 0.0 && ch.vapour_mass_kg >= 0.0, "channel {c}: {ch:?}");
    }
    // Truth: conservation of mass (tank + chambers + expelled), to round-off.
    assert!(summary.mass_balance_relative_error < 1e-13, "{}", summary.mass_balance_relative_error);
    let t_dry = summary.tank_empty_at_s;
    assert!(t_dry.is_finite() && t_dry > 0.0 && t_dry < s.duration_s, "{t_dry}");
    let logged: Vec<_> = ev.0.iter().filter(|(_, m)| m.starts_with("tank empty")).collect();
    assert_eq!(logged.len(), 1, "{:?}", ev.0);
    assert_eq!(logged[0].0, t_dry);
    (summary, t_dry)
}

#[test]
fn a_small_load_runs_dry_at_a_located_time_and_nothing_goes_negative() {
    // Issue 10 item 3: 0.1 g ended at -1.7e-8 kg before.
    let mut s = Scenario::paper();
    s.tank.initial_propellant_kg = 1e-4;
    s.duration_s = 40.0;
    let (summary, t_dry) = runs_dry(&s);
    // Everything loaded has left the tank: drawn = load - residual.
    let used = summary.propellant_used_kg;
    assert!((used - 1e-4).abs() <= 1e-16, "{used}");
    // After the tank is empty no more liquid comes: the chambers empty through the
    // nozzles, so the thrust has died out by the end.
    assert!(t_dry < 39.0);
    // The time is located inside its PWM period: recorded every period, the tank still
    // holds liquid at the last period start before t_dry (more than the location tolerance)
    // and only the residual at the first one after.
    let mut s200 = s.clone();
    s200.recorder.rate_hz = s.valve.pwm_frequency_hz;
    let mut keep = Keep::default();
    let mut sim = Simulation::try_from(&s200).unwrap();
    sim.run(&mut keep).unwrap();
    let period_s = 1.0 / s.valve.pwm_frequency_hz;
    let before = keep.0.iter().rev().find(|x| x.time_s <= t_dry).unwrap();
    let after = keep.0.iter().find(|x| x.time_s > t_dry).unwrap();
    assert!(t_dry - before.time_s < period_s && after.time_s - t_dry <= period_s);
    assert!(before.tank.propellant_kg > 1e-12 * 1e-4, "{}", before.tank.propellant_kg);
    assert!(after.tank.propellant_kg <= 1e-12 * 1e-4, "{}", after.tank.propellant_kg);
    // The last samples show no valve flow.
    let last = keep.0.last().unwrap();
    assert!(last.channels().iter().all(|c| c.thruster.valve_mass_flow_kg_s == 0.0));
    assert_eq!(last.tank.propellant_kg, summary.final_tank_propellant_kg);
}

#[test]
fn an_absurd_tank_pressure_empties_the_tank_inside_one_period_without_negative_mass() {
    // Issue 10 item 3: 1e12 Pa for 5 s ended with -0.083 kg in the tank and exit 0.
    let mut s = Scenario::paper();
    s.tank.initial_pressure_pa = 1e12;
    s.duration_s = 0.2;
    s.commands = thrust_all(1e-3);
    let (_, t_dry) = runs_dry(&s);
    assert!(t_dry < 0.2);
    // It is flagged as outside the model's range before the run.
    assert!(s.warnings().iter().any(|w| w.field == "tank.initial_pressure_pa"), "{:?}", s.warnings());
}

#[test]
fn the_paper_scenario_never_comes_near_running_dry() {
    // The depletion check costs nothing where it cannot happen: the paper's 30 g against
    // at most 4 valves fully open for a period is far from empty, so no period is
    // repeated (the summary reports no empty time).
    let mut s = Scenario::paper();
    s.duration_s = 1.0;
    let summary = Simulation::try_from(&s).unwrap().run(&mut Discard).unwrap();
    assert!(summary.tank_empty_at_s.is_nan());
}

#[test]
fn a_slow_pwm_frequency_is_reported_against_the_field_the_user_set() {
    // Issue 10 item 4: 1e-3 Hz was an error in recorder.rate_hz, a field the user had not
    // written. It is valid (the recorder then samples every period, with a warning); below
    // the range the error names valve.pwm_frequency_hz.
    let mut s = Scenario::paper();
    s.valve.pwm_frequency_hz = 1e-3;
    s.validate().expect("valid");
    let w = s.warnings();
    assert!(
        w.iter().any(|w| w.field == "recorder.rate_hz" && w.message.contains("valve.pwm_frequency_hz")),
        "{w:?}"
    );
    s.valve.pwm_frequency_hz = 1e-4;
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("valve.pwm_frequency_hz") && !e.contains("recorder"), "{e}");
}

#[test]
fn values_outside_the_models_range_are_warned_about_by_field() {
    let paper = Scenario::paper();
    let warnings = |s: &Scenario| CheckedScenario::new(s.clone()).expect("valid").warnings();
    assert!(warnings(&paper).is_empty(), "{:?}", warnings(&paper));
    let fields = |s: &Scenario| warnings(s).into_iter().map(|w| w.field).collect::<Vec<_>>();
    // The spring preload holds the paper's 5 bar (the valve is normally closed) but not
    // 10 bar: p A_seat against the preload of Table III's spring, which holds 7.64 bar.
    let mut s = paper.clone();
    s.tank.initial_pressure_pa = 10e5;
    assert_eq!(fields(&s), ["tank.initial_pressure_pa"]);
    s.tank.initial_pressure_pa = 7.5e5;
    assert!(fields(&s).is_empty());
    // Chip temperatures outside the 383-413 K of the vapour-volume fit (16).
    let mut s = paper.clone();
    s.initial.chip_temperature_k = 450.0;
    assert_eq!(fields(&s), ["initial.chip_temperature_k"]);
    s.initial.chip_temperature_k = 383.0;
    assert!(fields(&s).is_empty());
}
