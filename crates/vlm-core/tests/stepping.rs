//! The stepping API (issue 23 item 1): a run advanced by its caller with
//! `Simulation::step` / `advance_to` gives `Simulation::run`'s samples and summary bit for
//! bit (the truth: the same scenario run in one call), and refuses what it cannot do.

use vlm_core::scenario::{Command, Scenario};
use vlm_core::system::{RunSummary, Simulation, SimulationError};

mod keep;
use keep::Keep;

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

/// The paper's run of `duration_s`, at t = 0.
fn paper_run(duration_s: f64) -> Simulation {
    let mut s = Scenario::paper();
    s.duration_s = duration_s;
    Simulation::try_from(&s).unwrap()
}

#[test]
fn a_request_off_the_grid_in_the_past_or_after_the_end_is_refused_before_any_step() {
    let mut sim = paper_run(0.1);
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
    let mut sim = paper_run(0.0123);
    let mut keep = Keep::default();
    sim.advance_to(0.01, &mut keep).unwrap();
    let e = sim.advance_to(0.012, &mut keep).unwrap_err().to_string();
    assert!(e.contains("nearest grid times are 0.01 s and 0.0123 s"), "{e}");
    sim.advance_to(0.0123, &mut keep).unwrap();
    assert!(sim.finished());
    assert_eq!(keep.samples.last().unwrap().time_s, 0.0123);
}

/// Every kind of command, at every level: given at run time they give the run the same
/// commands give as a schedule, bit for bit (issue 23 item 2; the truth: the scheduled run).
fn every_level() -> Vec<Command> {
    use vlm_core::control::HeaterDrive;
    use vlm_core::faults::Fault;
    vec![
        Command::Thrust { at_s: 0.0, thrust_n: vec![5e-4; 4] },
        Command::Attitude { at_s: 0.3, roll_deg: 5.0, pitch_deg: -3.0, yaw_deg: 2.0 },
        Command::Torque { at_s: 0.6, torque_n_m: [1e-6, -2e-6, 5e-7] },
        Command::Heater { at_s: 0.7, thruster: 1, drive: Some(HeaterDrive::ConstantPower { power_w: 0.4 }) },
        Command::Duty { at_s: 0.9, duty: vec![0.3, 0.0, 0.5, 0.0] },
        Command::OnTime { at_s: 1.1, on_time_s: vec![0.0023, 0.0, 0.002, 0.005] },
        Command::Fault { at_s: 1.2, thruster: 2, fault: Fault::CoilOpenCircuit, isolated: true },
        Command::Heater { at_s: 1.25, thruster: 1, drive: None },
        Command::Attitude { at_s: 1.3, roll_deg: 0.0, pitch_deg: 0.0, yaw_deg: 0.0 },
    ]
}

#[test]
fn commands_at_run_time_are_the_same_commands_as_a_schedule_bit_for_bit() {
    for fast in [false, true] {
        let mut s = Scenario::paper();
        s.duration_s = 1.5;
        if fast {
            s.integrator.stepping = vlm_core::scenario::Stepping::Fast;
        }
        s.commands = every_level();
        let mut scheduled = Keep::default();
        let reference = Simulation::try_from(&s).unwrap().run(&mut scheduled).unwrap();
        let mut live = s.clone();
        live.commands.clear();
        let mut sim = Simulation::try_from(&live).unwrap();
        let mut stepped = Keep::default();
        for cmd in every_level() {
            sim.advance_to(cmd.at_s(), &mut stepped).unwrap();
            sim.command(cmd.at(f64::NAN)).unwrap();
        }
        while !sim.finished() {
            sim.step(&mut stepped).unwrap();
        }
        assert_eq!(stepped.events, scheduled.events, "fast {fast}");
        assert_eq!(stepped.samples, scheduled.samples, "fast {fast}");
        assert_eq!(without_wall_time(&sim.summary(0.0)), without_wall_time(&reference), "fast {fast}");
        assert_eq!(sim.scenario().commands, s.commands, "the run's scenario keeps them");
    }
}

#[test]
fn an_on_time_drives_its_period_then_the_valve_shuts() {
    let mut s = Scenario::paper();
    s.duration_s = 0.05;
    s.commands = vec![Command::OnTime { at_s: 0.01, on_time_s: vec![0.0023, 0.0, 0.005, 0.0] }];
    s.recorder.rate_hz = s.valve.pwm_frequency_hz;
    let mut keep = Keep::default();
    Simulation::try_from(&s).unwrap().run(&mut keep).unwrap();
    let duty = |t: f64, c: usize| {
        keep.samples.iter().find(|x| (x.time_s - t).abs() < 1e-12).unwrap().channels()[c].valve.duty
    };
    // 2.3 ms of a 5 ms period is duty 0.46; 5 ms is the whole period; then shut.
    for (t, d0, d2) in [(0.005, 0.0, 0.0), (0.01, 0.0023 / 0.005, 1.0), (0.015, 0.0, 0.0), (0.03, 0.0, 0.0)] {
        assert!((duty(t, 0) - d0).abs() <= 1e-15, "t = {t}: {} against {d0}", duty(t, 0));
        assert_eq!(duty(t, 2), d2, "t = {t}");
        assert_eq!(duty(t, 1), 0.0);
    }
    // Longer than a period: refused, naming the field and the period.
    let e = Scenario::from_json(
        r#"{"commands": [{"kind": "on_time", "at_s": 0, "on_time_s": [0.0051, 0, 0, 0]}]}"#,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("commands[0].on_time_s[0]") && e.contains("one PWM period"), "{e}");
}

#[test]
fn a_command_of_the_wrong_shape_or_range_names_its_field_and_changes_nothing() {
    let mut s = Scenario::paper();
    s.duration_s = 0.02;
    s.commands.clear();
    let mut sim = Simulation::try_from(&s).unwrap();
    let bad = [
        (Command::Duty { at_s: 0.0, duty: vec![0.5; 3] }, "command.duty"),
        (Command::Thrust { at_s: 0.0, thrust_n: vec![5e-4, -1.0, 0.0, 0.0] }, "command.thrust_n[1]"),
        (Command::OnTime { at_s: 0.0, on_time_s: vec![0.0, 0.0, f64::NAN, 0.0] }, "command.on_time_s[2]"),
        (Command::Torque { at_s: 0.0, torque_n_m: [0.0, 2.0, 0.0] }, "command.torque_n_m[1]"),
        (Command::Heater { at_s: 0.0, thruster: 4, drive: None }, "command.thruster"),
    ];
    for (cmd, field) in bad {
        let e = sim.command(cmd).unwrap_err().to_string();
        assert!(e.contains(field), "{field}: {e}");
    }
    assert!(sim.scenario().commands.is_empty());
    sim.advance_to(0.02, &mut Keep::default()).unwrap();
    let e = sim.command(Command::Duty { at_s: 0.0, duty: vec![0.5; 4] }).unwrap_err().to_string();
    assert!(e.contains("has finished"), "{e}");
}

#[test]
fn the_new_command_kinds_read_from_a_scenario_file() {
    let text = r#"{"commands": [
        {"kind": "torque", "at_s": 0.0, "torque_n_m": [1e-6, 0, 0]},
        {"kind": "on_time", "at_s": 0.1, "on_time_s": [0.004, 0, 0, 0]},
        {"kind": "heater", "at_s": 0.2, "thruster": 0, "drive": {"mode": "constant_voltage", "voltage_v": 3.0}},
        {"kind": "heater", "at_s": 0.3, "thruster": 0}
    ]}"#;
    let s = Scenario::from_json(text).unwrap();
    assert!(matches!(s.commands[2], Command::Heater { drive: Some(_), .. }));
    assert!(matches!(s.commands[3], Command::Heater { drive: None, .. }));
    let e = Scenario::from_json(r#"{"commands": [{"kind": "on_time", "at_s": 0, "on_time_s": [1, 2]}]}"#)
        .unwrap_err()
        .to_string();
    assert!(e.contains("commands[0].on_time_s"), "{e}");
}

/// A run that failed numerically cannot be stepped, advanced or commanded on: each call
/// says when and why it failed, and the state stays the failed period's (the damping of
/// 1e-9 N s/m is `system.rs`'s absurdly stiff plunger, which fails in the first period).
#[test]
fn a_failed_run_refuses_to_go_on_naming_its_failure() {
    let mut sc = Scenario::paper();
    sc.duration_s = 0.2;
    sc.valve.damping_n_s_m = 1e-9;
    let mut sim = Simulation::try_from(&sc).expect("valid");
    let failure = sim.step(&mut Keep::default()).expect_err("fails");
    let SimulationError::Integration { time_s, .. } = failure else { panic!("{failure:?}") };
    let t = sim.time_s();
    for e in [
        sim.step(&mut Keep::default()).expect_err("refused"),
        sim.advance_to(0.1, &mut Keep::default()).expect_err("refused"),
        sim.command(Command::Duty { at_s: 0.0, duty: vec![0.5; 4] }).expect_err("refused"),
    ] {
        let text = e.to_string();
        assert!(matches!(e, SimulationError::Request { .. }), "{e:?}");
        assert!(text.contains(&format!("the run failed at t = {time_s} s")), "{text}");
        assert!(text.contains("channel[0].valve.position_m"), "{text}");
    }
    assert_eq!(sim.time_s(), t);
}
