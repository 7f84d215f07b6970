//! The stepping API (issue 23 item 1): a run advanced by its caller with
//! `Simulation::step` / `advance_to` gives `Simulation::run`'s samples and summary bit for
//! bit (the truth: the same scenario run in one call), and refuses what it cannot do.

use vlm_core::scenario::Scenario;
use vlm_core::system::simulation::Observer;
use vlm_core::system::{RunSummary, Sample, Simulation, SimulationError};

#[derive(Default)]
struct Keep {
    samples: Vec<Sample>,
    events: Vec<(f64, String)>,
}

impl Observer for Keep {
    fn sample(&mut self, sample: &Sample) {
        self.samples.push(*sample);
    }
    fn event(&mut self, time_s: f64, message: &str) {
        self.events.push((time_s, message.to_owned()));
    }
}

fn without_wall_time(s: &RunSummary) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap();
    let m = v.as_object_mut().unwrap();
    m.remove("wall_time_s");
    m.remove("real_time_factor");
    v
}

fn shipped(name: &str) -> Scenario {
    Scenario::builtin(name).expect("built in").expect("parses")
}

#[test]
fn stepping_to_the_end_is_run_bit_for_bit() {
    for (name, duration_s) in
        [("paper", 2.0), ("two_thruster_yaw_couple", 1.5), ("eight_thrusters_dispersion_fault", 1.0)]
    {
        let mut s = shipped(name);
        s.duration_s = duration_s;
        let mut whole = Keep::default();
        let reference = Simulation::try_from(&s).unwrap().run(&mut whole).unwrap();
        let mut sim = Simulation::try_from(&s).unwrap();
        let mut stepped = Keep::default();
        let mut steps = 0_u64;
        while !sim.finished() {
            sim.step(&mut stepped).unwrap();
            steps += 1;
        }
        assert_eq!(steps as f64, (duration_s / sim.period_s()).round(), "{name}");
        assert_eq!(stepped.samples, whole.samples, "{name}");
        assert_eq!(stepped.events, whole.events, "{name}");
        assert_eq!(without_wall_time(&sim.summary(0.0)), without_wall_time(&reference), "{name}");
    }
}

#[test]
fn advance_to_grid_times_is_the_same_run() {
    let mut s = Scenario::paper();
    s.duration_s = 1.0;
    let mut whole = Keep::default();
    let reference = Simulation::try_from(&s).unwrap().run(&mut whole).unwrap();
    let mut sim = Simulation::try_from(&s).unwrap();
    let mut pieces = Keep::default();
    for t in [0.0, 0.3, 0.3, 0.995, 1.0] {
        sim.advance_to(t, &mut pieces).unwrap();
        assert_eq!(sim.time_s(), t);
    }
    assert!(sim.finished());
    assert_eq!(pieces.samples, whole.samples);
    assert_eq!(without_wall_time(&sim.summary(0.0)), without_wall_time(&reference));
}

#[test]
fn a_request_off_the_grid_in_the_past_or_after_the_end_is_refused_before_any_step() {
    let mut s = Scenario::paper();
    s.duration_s = 0.1;
    let mut sim = Simulation::try_from(&s).unwrap();
    let mut keep = Keep::default();
    let e = sim.advance_to(0.0125, &mut keep).unwrap_err().to_string();
    assert!(
        e.contains("not on the PWM grid of 0.005 s: the nearest grid times are 0.01 s and 0.015 s"),
        "{e}"
    );
    assert_eq!(sim.time_s(), 0.0);
    assert!(keep.samples.is_empty());
    let e = sim.advance_to(0.2, &mut keep).unwrap_err();
    assert!(matches!(e, SimulationError::Request { .. }) && e.to_string().contains("after the end"), "{e}");
    sim.advance_to(0.05, &mut keep).unwrap();
    let e = sim.advance_to(0.02, &mut keep).unwrap_err().to_string();
    assert!(e.contains("before the run's time"), "{e}");
    sim.advance_to(0.1, &mut keep).unwrap();
    let e = sim.step(&mut keep).unwrap_err().to_string();
    assert!(e.contains("has finished"), "{e}");
}

#[test]
fn a_duration_off_the_grid_ends_on_the_duration() {
    // 0.0123 s is 2.46 periods: the grid is 0, 5 ms, 10 ms and the end.
    let mut s = Scenario::paper();
    s.duration_s = 0.0123;
    let mut sim = Simulation::try_from(&s).unwrap();
    let mut keep = Keep::default();
    sim.advance_to(0.01, &mut keep).unwrap();
    let e = sim.advance_to(0.012, &mut keep).unwrap_err().to_string();
    assert!(e.contains("nearest grid times are 0.01 s and 0.0123 s"), "{e}");
    sim.advance_to(0.0123, &mut keep).unwrap();
    assert!(sim.finished());
    assert_eq!(keep.samples.last().unwrap().time_s, 0.0123);
}
