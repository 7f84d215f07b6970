//! Thruster faults (`{"kind": "fault", ...}` commands, `vlm_core::faults`): each against the
//! physics it stands for, with truths independent of the model's code where there are
//! some (the laminar slot flow of eqs. (30)-(31), (35) in closed form; the exponential decay
//! of eq. (23) with no power; the choked-flow law's proportionality to the throat area).

use vlm_core::faults::Fault;
use vlm_core::scenario::{Command, Scenario};
use vlm_core::system::{Sample, Simulation};

mod keep;
use keep::Keep;

fn run(sc: &Scenario) -> Keep {
    let mut sim = Simulation::try_from(sc).expect("valid");
    let mut keep = Keep::default();
    sim.run(&mut keep).expect("runs");
    keep
}

fn scenario(duration_s: f64, commands: Vec<Command>) -> Scenario {
    let mut sc = Scenario::paper();
    sc.duration_s = duration_s;
    sc.commands = commands;
    sc
}

fn duty(at_s: f64, d: [f64; 4]) -> Command {
    Command::Duty { at_s, duty: d.to_vec() }
}

fn fault(at_s: f64, thruster: usize, fault: Fault) -> Command {
    Command::Fault { at_s, thruster, fault, isolated: false }
}

/// Eqs. (30)-(31), (35) in closed form: laminar flow through the annular slot of height
/// `h` between seat and plunger, `m = rho pi d_seat h^3 (p_t - p_1) / (12 mu L_p)`.
fn slot_flow_kg_s(sc: &Scenario, h_m: f64, dp_pa: f64) -> f64 {
    let v = &sc.valve;
    v.liquid_density_kg_m3 * std::f64::consts::PI * v.seat_diameter_m * h_m.powi(3) * dp_pa
        / (12.0 * v.viscosity_pa_s * v.plate_length_m)
}

#[test]
fn a_valve_stuck_closed_passes_nothing_while_its_coil_still_switches() {
    let sc = scenario(1.0, vec![duty(0.0, [0.9, 0.0, 0.0, 0.0]), fault(0.5, 0, Fault::ValveStuckClosed)]);
    let k = run(&sc);
    assert!(
        k.events.iter().any(|(t, m)| *t == 0.5 && m.contains("thruster 0: valve stuck closed")),
        "{:?}",
        k.events
    );
    let before = k.samples.iter().filter(|s| s.time_s > 0.3 && s.time_s < 0.5);
    assert!(before.clone().all(|s| s.channels()[0].thruster.valve_mass_flow_kg_s > 0.0));
    let after: Vec<&Sample> = k.samples.iter().filter(|s| s.time_s >= 0.5).collect();
    assert!(!after.is_empty());
    for s in &after {
        let c = &s.channels()[0];
        // Exactly: the plunger is held on the seat, where the slot has no height.
        assert_eq!(c.valve.plunger_position_m, 0.0, "t = {}", s.time_s);
        assert_eq!(c.thruster.valve_mass_flow_kg_s, 0.0, "t = {}", s.time_s);
        // The coil is intact: at each period start the PWM has it driven, carrying current.
        assert!(c.valve.current_a > 0.0, "t = {}", s.time_s);
    }
}

#[test]
fn a_valve_stuck_open_passes_what_its_opening_and_the_pressures_allow() {
    let h = 1.0e-5;
    // Unpowered valves: only the stuck one passes liquid.
    let sc = scenario(2.0, vec![duty(0.0, [0.0; 4]), fault(0.2, 1, Fault::ValveStuckOpen { position_m: h })]);
    let k = run(&sc);
    let mut checked = 0;
    for s in k.samples.iter().filter(|s| s.time_s >= 0.2) {
        let c = &s.channels()[1];
        assert_eq!(c.valve.plunger_position_m, h);
        let dp = s.tank.pressure_pa - c.thruster.chamber_pressure_pa;
        let truth = slot_flow_kg_s(&sc, h, dp);
        // Closed form against the valve model's own arithmetic: round-off (1e-12 relative).
        assert!(
            (c.thruster.valve_mass_flow_kg_s - truth).abs() <= 1e-12 * truth,
            "t = {}: {} vs {truth}",
            s.time_s,
            c.thruster.valve_mass_flow_kg_s
        );
        for other in [0, 2, 3] {
            assert_eq!(s.channels()[other].thruster.valve_mass_flow_kg_s, 0.0);
        }
        checked += 1;
    }
    assert!(checked > 100);
    // The liquid goes somewhere: the thruster fires without being commanded.
    let last = k.samples.last().unwrap();
    assert!(last.channels()[1].thruster.thrust_n > 1e-4, "{}", last.channels()[1].thruster.thrust_n);
}

#[test]
fn an_open_coil_drops_its_current_and_the_spring_closes_the_valve() {
    let sc = scenario(1.0, vec![duty(0.0, [0.9, 0.9, 0.0, 0.0]), fault(0.5, 0, Fault::CoilOpenCircuit)]);
    let k = run(&sc);
    let after: Vec<&Sample> = k.samples.iter().filter(|s| s.time_s >= 0.5).collect();
    for s in &after {
        assert_eq!(s.channels()[0].valve.current_a, 0.0, "t = {}", s.time_s);
        assert_eq!(s.channels()[0].valve.magnetic_force_n, 0.0);
    }
    // Closed within a PWM period or two (the valve closes in well under 1 ms when the
    // current falls: docs/validation.md), and shut from then on; valve 1 goes on.
    for s in after.iter().filter(|s| s.time_s >= 0.52) {
        assert_eq!(s.channels()[0].valve.plunger_position_m, 0.0, "t = {}", s.time_s);
        assert_eq!(s.channels()[0].thruster.valve_mass_flow_kg_s, 0.0);
        assert!(s.channels()[1].thruster.valve_mass_flow_kg_s > 0.0);
    }
}

#[test]
fn a_failed_heater_lets_the_chip_cool_by_eq_23_without_power() {
    // No propellant: eq. (23) with P = 0 is T(t) = T_amb + (T_0 - T_amb) exp(-(t - t_f) / tau).
    let sc = scenario(20.0, vec![duty(0.0, [0.0; 4]), fault(1.0, 2, Fault::HeaterFailed)]);
    let k = run(&sc);
    let h = &sc.thruster.heater;
    let t_f = 1.0;
    let t0 = k.samples.iter().find(|s| s.time_s == t_f).unwrap().channels()[2].thruster.chip_temperature_k;
    let mut checked = 0;
    for s in k.samples.iter().filter(|s| s.time_s > t_f) {
        let truth = h.ambient_temperature_k
            + (t0 - h.ambient_temperature_k) * (-(s.time_s - t_f) / h.time_constant_s).exp();
        // The integrator's tolerance: rtol 1e-6 of ~400 K is 4e-4 K; limit 1e-3 K.
        assert!((s.channels()[2].thruster.chip_temperature_k - truth).abs() < 1e-3, "t = {}", s.time_s);
        assert_eq!(s.channels()[2].thruster.heater_power_w, 0.0);
        // The others keep their set point (400 K, within the P controller's droop).
        assert!((s.channels()[0].thruster.chip_temperature_k - 400.0).abs() < 0.1);
        checked += 1;
    }
    assert!(checked > 1000);
    let last = k.samples.last().unwrap();
    assert!(last.channels()[2].thruster.chip_temperature_k < t0 - 10.0);
}

#[test]
fn a_blocked_throat_passes_less_vapour_at_the_same_chamber_pressure() {
    // Choked flow (eq. (3)/(15)) is proportional to the throat area at a given chamber
    // pressure and temperature: m3 / p1 scales by the area factor exactly when the chamber
    // temperature is the same, and the chamber temperature is the saturation temperature
    // of p1 (flow-consistent exhaust), so the ratio is compared at the same p1 via the
    // thruster's own law for the unblocked and blocked throats.
    let factor = 0.5;
    let sc = scenario(
        4.0,
        vec![duty(0.0, [0.3, 0.3, 0.0, 0.0]), fault(2.0, 0, Fault::ThroatBlocked { area_factor: factor })],
    );
    let k = run(&sc);
    let last = k.samples.last().unwrap();
    let (a, b) = (&last.channels()[0], &last.channels()[1]);
    // Same duty, same valve, same tank: the blocked chamber holds a higher pressure.
    assert!(
        a.thruster.chamber_pressure_pa > 1.2 * b.thruster.chamber_pressure_pa,
        "{} vs {}",
        a.thruster.chamber_pressure_pa,
        b.thruster.chamber_pressure_pa
    );
    let th = vlm_core::thruster::Thruster::new(sc.thruster.clone()).unwrap();
    let m3_open = th.nozzle().mass_flow_kg_s(th.vapour(), a.thruster.chamber_pressure_pa);
    // The logged flow at that pressure is the area factor times the open throat's (round-off).
    assert!(
        (a.thruster.nozzle_mass_flow_kg_s - factor * m3_open).abs() <= 1e-12 * m3_open,
        "{} vs {}",
        a.thruster.nozzle_mass_flow_kg_s,
        factor * m3_open
    );
}

#[test]
fn a_seat_leak_feeds_the_closed_valve_s_chamber_by_the_slot_law() {
    let gap = 2.0e-6;
    let sc = scenario(3.0, vec![duty(0.0, [0.0; 4]), fault(0.1, 3, Fault::SeatLeak { gap_m: gap })]);
    let k = run(&sc);
    let mut checked = 0;
    for s in k.samples.iter().filter(|s| s.time_s >= 0.1) {
        let c = &s.channels()[3];
        assert_eq!(c.valve.plunger_position_m, 0.0);
        let truth = slot_flow_kg_s(&sc, gap, s.tank.pressure_pa - c.thruster.chamber_pressure_pa);
        // Round-off (1e-12 relative).
        assert!(
            (c.thruster.valve_mass_flow_kg_s - truth).abs() <= 1e-12 * truth.max(1e-30),
            "t = {}",
            s.time_s
        );
        checked += 1;
    }
    assert!(checked > 100);
    // The mass balance still closes (every fault keeps the bookkeeping exact).
    let mut sim = Simulation::try_from(&sc).unwrap();
    let summary = sim.run(&mut vlm_core::system::simulation::Discard).unwrap();
    assert!(summary.mass_balance_relative_error < 1e-12, "{}", summary.mass_balance_relative_error);
    assert!(summary.propellant_used_kg > 0.0);
}

#[test]
fn fault_commands_are_validated_with_the_field_named() {
    let mut sc = scenario(1.0, vec![duty(0.0, [0.0; 4]), fault(0.5, 4, Fault::HeaterFailed)]);
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("commands[1].thruster") && e.contains("0 to 3"), "{e}");
    sc.commands[1] = fault(0.5, 0, Fault::ValveStuckOpen { position_m: 1e-3 });
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("commands[1].fault.position_m"), "{e}");
    sc.commands[1] = fault(0.5, 0, Fault::ThroatBlocked { area_factor: 0.0 });
    let e = sc.validate().unwrap_err().to_string();
    assert!(e.contains("commands[1].fault.area_factor"), "{e}");
    // From JSON, as a user writes it.
    let text = r#"{"duration_s": 0.1, "commands": [{"kind": "duty", "at_s": 0, "duty": [0, 0, 0, 0]},
        {"kind": "fault", "at_s": 0.05, "thruster": 2, "fault": {"type": "seat_leak", "gap_m": 1e-6}}]}"#;
    let sc = Scenario::from_json(text).unwrap();
    assert_eq!(sc.commands[1], fault(0.05, 2, Fault::SeatLeak { gap_m: 1e-6 }));
}
