//! The closed-loop system: conservation over the paper scenario, PWM edges resolved exactly,
//! integrator agreement, the paper's claims, and determinism.

use std::sync::OnceLock;

use nalgebra::SVector;
use vlm_core::attitude::AttitudePd;
use vlm_core::control::ThrustPiParams;
use vlm_core::integrators::{OdeSystem, Stats, Tolerances, dopri5::Dopri5, rk4};
use vlm_core::scenario::{Command, Method, Scenario};
use vlm_core::system::{CheckedScenario, Observer, RunSummary, Sample, Simulation, SimulationError};
use vlm_core::tank::{Tank, TankParams};

/// Keeps what the tests below need from every recorded sample.
#[derive(Default)]
struct Keep {
    samples: Vec<Sample>,
}

impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.samples.push(*s);
    }
}

fn run(scenario: &Scenario) -> (RunSummary, Vec<Sample>) {
    let mut sim = Simulation::try_from(scenario).expect("valid scenario");
    let mut keep = Keep::default();
    let summary = sim.run(&mut keep).expect("runs");
    (summary, keep.samples)
}

/// The default (paper) scenario, run once and shared by the tests that check it.
fn paper() -> &'static (RunSummary, Vec<Sample>) {
    static RUN: OnceLock<(RunSummary, Vec<Sample>)> = OnceLock::new();
    RUN.get_or_init(|| run(&Scenario::paper()))
}

#[test]
fn propellant_is_conserved_to_round_off_over_the_paper_scenario() {
    let (s, samples) = paper();
    // Measured 4.5e-4 kg expelled (limit 1e-4).
    assert!(s.propellant_expelled_kg > 1e-4, "the thrusters fired: {}", s.propellant_expelled_kg);
    // Truth: conservation of mass; every flow leaves one store and enters another, so only
    // round-off remains: measured 1.6e-14 here and 1.8e-14 at the worst of the 60001
    // samples. Limit 1e-12 (was 1e-9): 3 sqrt(N) u, round-off's random walk over the run's
    // N = 8.7e6 steps (u = 1.1e-16).
    assert!(s.mass_balance_relative_error < 1e-12, "{:e}", s.mass_balance_relative_error);
    // Tank + chambers + expelled at every sample, too.
    let m0 = Scenario::paper().tank.initial_propellant_kg;
    for x in samples {
        let chambers: f64 =
            x.channels().iter().map(|c| c.thruster.chamber_liquid_kg + c.thruster.chamber_vapour_kg).sum();
        let total = x.tank.propellant_kg + chambers + x.totals.propellant_expelled_kg;
        assert!(((total - m0) / m0).abs() < 1e-12, "at {} s", x.time_s);
    }
}

#[test]
fn equal_thrust_commands_produce_no_net_torque() {
    let (_, samples) = paper();
    for x in samples.iter().filter(|x| x.time_s < 180.0) {
        let t = x.attitude.torque_n_m;
        // Truth: symmetry; equal thrusts give no torque, hence no rate. Measured exactly 0;
        // the limits allow round-off (1e-18 N m is 1e-14 of one thruster's 8.8e-5 N m).
        assert!(t.iter().all(|v| v.abs() < 1e-18), "torque {t:?} at {} s", x.time_s);
        assert!(x.attitude.rate_rad_s.iter().all(|w| w.abs() < 1e-15));
    }
}

/// Section V: thrust reaches the commanded level within 0.1 s with less than 20 % overshoot.
///
/// With the mass-conserving vaporisation model the chamber holds liquid above about 0.88 mN
/// (where V_av of eq. (16) drops below the chamber volume), which changes the plant:
/// - steps within the dry regime (and from zero) meet the requirement with the retuned gains;
/// - steps up into the wet regime need the chamber to store liquid, a mode of 2.5 s time
///   constant; the retuned loop reaches them in under 0.2 s (measured 0.13 and 0.185 s);
/// - steps down from the wet regime wait for the stored liquid to boil off with the valve
///   shut: about 0.85 s, a physical bound no valve controller can beat (docs/model.md).
#[test]
fn valve_loops_meet_the_paper_requirement_where_the_physics_allows() {
    let (s, _) = paper();
    let wet = 0.88e-3;
    assert!(!s.valve_steps.is_empty());
    for v in &s.valve_steps {
        let rise = v.rise_time_s.expect("every step reached its band");
        let (lo, hi) = (v.from_n.min(v.to_n), v.from_n.max(v.to_n));
        if hi <= wet || (v.from_n == 0.0 && v.to_n <= wet) {
            // Requirement (the paper's, above): measured rise at most 0.02 s, overshoot at
            // most 16.9 %.
            assert!(rise <= 0.1, "{v:?}");
            assert!(v.overshoot < 0.2, "{v:?}");
        } else if v.to_n > v.from_n {
            // Regression limits: measured rise at most 0.185 s and overshoot at most 19.93 %
            // (the paper's 20 % is met, but with too little margin to assert it).
            assert!(rise <= 0.2, "{v:?}");
            assert!(v.overshoot <= 0.21, "{v:?}");
        } else {
            // Boil-off bound: at least the time the nozzle needs to expel the liquid stored
            // at the higher thrust (0.87 mg at 1.25 mN, nozzle flow under 1.25 mg/s: 0.7 s),
            // rounded down to 0.5 s; the upper limit is a regression limit. Measured 0.850 to
            // 0.855 s.
            assert!(rise > 0.5 && rise < 1.5, "{v:?}");
            let _ = lo;
        }
    }
}

/// The paper's gains without feed-forward are kept as an option; in our model they are slow
/// (the integral has to wind up to the valve's opening duty). Recorded, not required.
#[test]
fn paper_valve_gains_are_available_and_slow() {
    let mut sc = Scenario::paper();
    sc.duration_s = 5.0;
    sc.valve_control = ThrustPiParams::PAPER;
    let (s, _) = run(&sc);
    let rise = s.valve_steps[0].rise_time_s.expect("reaches the band");
    println!("paper gains, 0 -> 0.5 mN: rise time {rise} s");
    // Regression limit: measured 1.75 s.
    assert!(rise > 0.5, "{rise}");
}

/// Section V: the attitude responds in under 20 s with no overshoot. With the paper's gains
/// every axis is overdamped; the 90 % response takes 20-23 s in our model (recorded), the
/// 2 % settling time 32-38 s, and nothing overshoots by more than 2 % of the step.
#[test]
fn attitude_responds_without_overshoot_with_the_paper_gains() {
    let (s, _) = paper();
    assert_eq!(s.attitude_responses.len(), 4);
    for r in &s.attitude_responses {
        let t90 = r.response_time_s.expect("reaches 90 %");
        let t2 = r.settling_time_s.expect("settles");
        println!(
            "attitude step {:.1} deg at {} s: 90 % in {t90:.2} s, 2 % in {t2:.2} s, overshoot {:.2e}",
            r.initial_error_deg, r.at_s, r.overshoot
        );
        // Regression limit, not the paper's 20 s: measured 20.25 to 22.28 s.
        assert!(t90 < 25.0, "{r:?}");
        // Requirement (the paper's): no overshoot, read as none beyond the 2 % settling band;
        // measured 0.
        assert!(r.overshoot < 0.02, "{r:?}");
        // Regression limit: measured at worst 2.6e-4 of the step; limit 2e-3 (was 5e-2, which
        // a standing offset of 1 deg would have passed).
        assert!(r.final_error_deg < 2e-3 * r.initial_error_deg, "{r:?}");
    }
}

/// The critically damped option reaches 90 % of every slew within 20 s without overshoot.
#[test]
fn tuned_attitude_gains_meet_the_20_s_requirement() {
    let mut sc = Scenario::paper();
    sc.attitude_control.gains = AttitudePd::CRITICALLY_DAMPED;
    sc.commands.retain(|c| matches!(c, Command::Attitude { .. }));
    for c in &mut sc.commands {
        if let Command::Attitude { at_s, .. } = c {
            *at_s -= 180.0;
        }
    }
    sc.duration_s = 420.0;
    let (s, _) = run(&sc);
    for r in &s.attitude_responses {
        let t90 = r.response_time_s.expect("reaches 90 %");
        // Requirement (the paper's): under 20 s, no overshoot (as above); measured 17.52 s at
        // most and overshoot 5.6e-8.
        assert!(t90 < 20.0, "{r:?}");
        assert!(r.overshoot < 0.02, "{r:?}");
    }
}

/// One PWM pulse of a fixed width into a dry chamber: the impulse it delivers converges with
/// the tolerance to a fine-step RK4 reference, because the pulse edges are interval ends
/// rather than snapped to steps and the plunger's lift-off and touch-down are located as
/// events. (Snapping a 4.5 ms pulse to a 1 ms step grid would change it by up to 20 %.)
#[test]
fn single_pulse_impulse_is_independent_of_the_tolerance() {
    let pulse = |integrator: vlm_core::scenario::IntegratorParams| {
        let mut sc = Scenario::paper();
        sc.duration_s = 0.3;
        sc.commands = vec![
            Command::Duty { at_s: 0.0, duty: vec![0.9, 0.0, 0.0, 0.0] },
            Command::Duty { at_s: 0.005, duty: vec![0.0; 4] },
        ];
        sc.integrator = integrator;
        run(&sc).0.total_impulse_n_s
    };
    let base = Scenario::paper().integrator;
    let reference =
        pulse(vlm_core::scenario::IntegratorParams { method: Method::Rk4, rk4_step_s: 2e-7, ..base });
    // The pulse fired: measured 1.2035e-6 N s.
    assert!(reference > 1e-6);
    // Regression limits: 10 rtol down to 1e-8 (measured 6.2e-4, 8.2e-7, 1.6e-8); at 1e-10 the
    // RK4 reference's own error, ~3e-10 (it converges at first order in its step: 5.8e-10
    // from 4e-7 to 2e-7 s, 2.9e-10 from 2e-7 to 1e-7 s), sets the limit (measured 1.2e-11).
    for (rtol, bound) in [(1e-4, 1e-3), (1e-6, 1e-5), (1e-8, 1e-7), (1e-10, 1e-8)] {
        // Both tolerances tighten together: with the absolute ones fixed, the plunger
        // position (1e-13 m, 6e-8 of a 1.7 um opening) would set a floor.
        let atol_scale = rtol / base.rtol;
        let i = pulse(vlm_core::scenario::IntegratorParams { rtol, atol_scale, ..base });
        let rel = (i / reference - 1.0).abs();
        println!("single pulse, rtol {rtol:e}: impulse {i:.12e} N s, relative difference {rel:.2e}");
        assert!(rel <= bound, "rtol {rtol:e}: relative difference {rel:e}");
    }
}

/// A 10 s closed-loop run: the adaptive and the stiff methods agree with a fine-step RK4
/// reference on total impulse to 1e-6: DOPRI5 at rtol 1e-7, the second-order Rosenbrock
/// method (whose global error per unit of tolerance is larger) at 1e-8, each with the
/// absolute tolerances scaled with the relative one.
#[test]
fn adaptive_and_stiff_methods_agree_with_a_fine_step_reference() {
    let base = {
        let mut sc = Scenario::paper();
        sc.duration_s = 10.0;
        sc.commands = vec![
            Command::Thrust { at_s: 0.0, thrust_n: vec![0.5e-3, 0.7e-3, 0.5e-3, 0.7e-3] },
            Command::Thrust { at_s: 5.0, thrust_n: vec![1.0e-3, 0.3e-3, 1.0e-3, 0.3e-3] },
        ];
        sc
    };
    let with = |method: Method, rtol: f64, h: f64| {
        let mut sc = base.clone();
        sc.integrator.method = method;
        sc.integrator.atol_scale = rtol / sc.integrator.rtol;
        sc.integrator.rtol = rtol;
        sc.integrator.rk4_step_s = h;
        run(&sc).0
    };
    let reference = with(Method::Rk4, 0.0 + 1e-6, 2.5e-6).total_impulse_n_s;
    let coarser = with(Method::Rk4, 1e-6, 5e-6).total_impulse_n_s;
    // The reference must be good to well under the 1e-6 asked below: 1e-8 (measured 3.1e-12).
    assert!((coarser / reference - 1.0).abs() < 1e-8, "reference converged: {coarser} vs {reference}");
    let dp = with(Method::Dopri5, 1e-7, 0.0 + 1e-5);
    let ros = with(Method::Rosenbrock, 1e-8, 1e-5);
    println!(
        "impulse: RK4 {reference:.12e}, DOPRI5 {:.12e} ({} steps), Rosenbrock {:.12e} ({} steps)",
        dp.total_impulse_n_s, dp.steps, ros.total_impulse_n_s, ros.steps
    );
    // Regression limits: measured 2.3e-8 and 5.2e-7.
    assert!((dp.total_impulse_n_s / reference - 1.0).abs() < 1e-6);
    assert!((ros.total_impulse_n_s / reference - 1.0).abs() < 1e-6);
}

#[test]
fn the_same_scenario_gives_bit_identical_results() {
    let mut sc = Scenario::paper();
    sc.duration_s = 20.0;
    let (a, sa) = run(&sc);
    let (b, sb) = run(&sc);
    assert_eq!(a.total_impulse_n_s.to_bits(), b.total_impulse_n_s.to_bits());
    assert_eq!(a.steps, b.steps);
    assert_eq!(sa.len(), sb.len());
    for (x, y) in sa.iter().zip(&sb) {
        assert_eq!(serde_json::to_string(x).expect("json"), serde_json::to_string(y).expect("json"));
    }
}

/// Blow-down of the tank under a constant outflow, `p(t) = p0 V0 / (V0 + m1 t / rho)`: a
/// smooth sub-problem with an analytic solution. RK4 and DOPRI5 (fixed steps) show their
/// orders 4 and 5.
#[test]
fn integrators_show_their_order_on_the_tank_blow_down() {
    struct Blowdown(Tank, f64);
    impl OdeSystem<2> for Blowdown {
        fn rhs(&self, _t: f64, y: &SVector<f64, 2>, d: &mut SVector<f64, 2>) {
            d[0] = self.0.pressure_rate_pa_s(y[1], self.1);
            d[1] = -self.1;
        }
    }
    let tank = Tank::new(TankParams::default()).expect("valid");
    let m1 = 2e-5;
    let sys = Blowdown(tank, m1);
    let p = tank.params();
    let t_end = 1000.0;
    let v0 = p.volume_m3 - p.initial_propellant_kg / p.liquid_density_kg_m3;
    let exact = p.initial_pressure_pa * v0 / (v0 + m1 * t_end / p.liquid_density_kg_m3);
    let y0 = SVector::<f64, 2>::from([p.initial_pressure_pa, p.initial_propellant_kg]);
    let order = |errors: &[(f64, f64)]| {
        let (h0, e0) = errors[0];
        let (h1, e1) = errors[errors.len() - 1];
        (e0 / e1).ln() / (h0 / h1).ln()
    };
    let mut rk = Vec::new();
    let mut dp = Vec::new();
    for n in [10_u32, 20, 40, 80] {
        let h = t_end / f64::from(n);
        let mut y = y0;
        rk4::integrate(&sys, 0.0, t_end, &mut y, h, &mut Stats::default()).expect("integrates");
        rk.push((h, (y[0] - exact).abs()));
        let mut y = y0;
        let mut d = Dopri5::new(Tolerances::uniform(1e-6, 1e-6));
        d.integrate_fixed(&sys, 0.0, t_end, &mut y, n as usize, |_| {}).expect("integrates");
        dp.push((h, (y[0] - exact).abs()));
    }
    let (o4, o5) = (order(&rk), order(&dp));
    println!("tank blow-down: RK4 order {o4:.3}, DOPRI5 order {o5:.3}");
    // Truth: orders 4 and 5 (measured 3.984 and 5.177).
    assert!((o4 - 4.0).abs() < 0.2, "{o4}");
    assert!((o5 - 5.0).abs() < 0.3, "{o5}");
}

#[test]
fn scenario_round_trips_through_json_and_rejects_bad_values() {
    let s = Scenario::paper();
    let back = Scenario::from_json(&s.to_json()).expect("round trip");
    assert_eq!(back, s);
    let partial =
        Scenario::from_json(r#"{"duration_s": 10, "tank": {"initial_pressure_pa": 4e5}}"#).expect("partial");
    assert_eq!(partial.duration_s, 10.0);
    assert_eq!(partial.tank.initial_pressure_pa, 4e5);
    assert_eq!(partial.valve, s.valve);
    let e = Scenario::from_json(r#"{"tank": {"volume": 1}}"#).unwrap_err();
    assert!(e.to_string().contains("volume"), "{e}");
    let e = Scenario::from_json(r#"{"commands": [{"kind": "duty", "at_s": 0, "duty": [1.5, 0, 0, 0]}]}"#)
        .unwrap_err();
    assert!(e.to_string().contains("commands[0].duty[0]"), "{e}");
    let e = Scenario::from_json(r#"{"duration_s": -1}"#).unwrap_err();
    assert!(e.to_string().contains("duration_s"), "{e}");
}

/// Regression: with `recorder.pwm_edges`, four channels switching at the same instant used
/// to be recorded four times.
#[test]
fn coinciding_pwm_edges_are_recorded_once() {
    let mut sc = Scenario::paper();
    sc.duration_s = 0.2;
    sc.recorder.pwm_edges = true;
    sc.recorder.rate_hz = 200.0;
    let (_, samples) = run(&sc);
    // More than the 40 periods' samples (measured 81).
    assert!(samples.len() > 40);
    for w in samples.windows(2) {
        assert!(w[1].time_ns > w[0].time_ns, "{} then {}", w[0].time_s, w[1].time_s);
    }
}

/// Recording every PWM edge stops each channel at the other channels' edges too (extra
/// interval ends, restarts); without it each channel runs through its own edge only. The
/// two segmentations agree to the tolerance: here four channels at different thrusts, so
/// that the edges do not coincide.
#[test]
fn recording_pwm_edges_changes_results_only_within_the_tolerance() {
    let mut sc = Scenario::paper();
    sc.duration_s = 3.0;
    sc.commands = vec![Command::Thrust { at_s: 0.0, thrust_n: vec![0.3e-3, 0.5e-3, 0.8e-3, 1.1e-3] }];
    let (plain, _) = run(&sc);
    sc.recorder.pwm_edges = true;
    let (edges, samples) = run(&sc);
    // Measured 2701 samples, and 63930 steps against 60260.
    assert!(samples.len() > 4 * 600, "edges recorded: {}", samples.len());
    assert!(edges.steps > plain.steps, "{} vs {} steps", edges.steps, plain.steps);
    let rel = |a: f64, b: f64| (a / b - 1.0).abs();
    let di = rel(edges.total_impulse_n_s, plain.total_impulse_n_s);
    let dm = rel(edges.propellant_expelled_kg, plain.propellant_expelled_kg);
    println!("pwm edges recorded: impulse {di:.2e}, expelled {dm:.2e} relative");
    // Regression limits at rtol 1e-6: measured 1.2e-7 each, limit 10 rtol.
    assert!(di < 1e-5 && dm < 1e-5, "impulse {di:e}, expelled {dm:e}");
}

/// Regression: an invalid spacecraft mass used to read "must be invalid spacecraft mass".
#[test]
fn invalid_spacecraft_mass_names_the_allowed_range() {
    let e = Scenario::from_json(r#"{"spacecraft": {"mass_kg": -1}}"#).unwrap_err();
    let text = e.to_string();
    assert!(text.contains("spacecraft.mass_kg = -1: must be finite and > 0"), "{text}");
}

/// The generated JSON Schema covers the whole format: every top-level field of the paper
/// scenario is a property, unknown fields are rejected, and nested types are described.
#[test]
fn json_schema_describes_the_scenario_format() {
    let schema = Scenario::json_schema();
    let props = schema["properties"].as_object().expect("properties");
    let paper = serde_json::to_value(Scenario::paper()).expect("json");
    for key in paper.as_object().expect("object").keys() {
        assert!(props.contains_key(key), "schema lacks {key}");
    }
    assert_eq!(schema["additionalProperties"], serde_json::Value::Bool(false));
    let text = schema.to_string();
    for name in ["throat_area_m2", "pwm_frequency_hz", "initial_pressure_pa", "rtol", "at_s", "roll_deg"] {
        assert!(text.contains(name), "schema lacks {name}");
    }
}

/// Deserialisation errors name the field path; arrays are refused where objects belong
/// (serde alone would fill a struct from an array positionally: `[]` was the paper scenario).
#[test]
fn from_json_names_the_field_and_refuses_arrays_for_objects() {
    let e = Scenario::from_json("{\n  \"tank\": {\"initial_pressure_pa\": \"high\"}\n}").unwrap_err();
    let text = e.to_string();
    assert!(text.contains("line 2") && text.contains("tank.initial_pressure_pa"), "{text}");
    assert!(Scenario::from_json("3").is_err());
    for doc in ["[]", r#"{"tank": [5e5, 0.03, 4e-5, 1000]}"#] {
        let e = Scenario::from_json(doc).unwrap_err();
        assert!(matches!(e, vlm_core::scenario::ScenarioError::Shape { .. }), "{doc}: {e}");
    }
    let mut v = serde_json::to_value(Scenario::paper()).expect("json");
    v["valve"]["turns"] = serde_json::json!("many");
    let e = Scenario::from_value(&v).unwrap_err();
    assert!(e.to_string().starts_with("valve.turns: invalid type"), "{e}");
}

/// The closed-form coil current of partitioned stepping (`CurrentReference`): it solves
/// eq. (28) with the plunger held (checked against the analytic RL step response and by
/// differencing), starts exactly at the given current, and while the plunger is seated the
/// deviation it leaves to the integrator has exactly zero rate.
#[test]
fn the_current_reference_is_the_seated_rl_solution() {
    use vlm_core::system::model::{ChannelHeld, ChannelVector, CurrentReference, channel};
    use vlm_core::valve::PlungerMode;
    let sc = Scenario::paper();
    let sim = Simulation::try_from(&sc).expect("valid");
    let model = sim.model().channel(0);
    let p = model.valve.params();
    let (l0, _) = model.valve.inductance_h(0.0);
    let mut y = ChannelVector::zeros();
    y[channel::CURRENT] = 0.05;
    y[channel::CHIP_TEMPERATURE] = 400.0;
    let t_a = 0.123;
    let cref = CurrentReference::new(&model.valve, t_a, &y, p.supply_voltage_v);
    assert_eq!(cref.current_a(t_a), 0.05);
    let i_inf = p.supply_voltage_v / p.coil_resistance_ohm;
    let tau = l0 / p.coil_resistance_ohm;
    for dt in [1e-5, 1e-4, 3e-4, 1e-3, 5e-3] {
        let analytic = i_inf + (0.05 - i_inf) * (-dt / tau).exp();
        let i = cref.current_a(t_a + dt);
        // (The time t_a + dt itself is rounded to ~1e-17 s.) Round-off: measured 4.1e-15 A.
        assert!((i - analytic).abs() < 1e-13, "dt {dt}: {i} vs {analytic}");
        // (28) with x' = 0: L i' = V - R i, by a central difference, good to ~1e-9 here at
        // h = 1e-8 s (measured 1.6e-9 relative at worst); limit 1e-6.
        let h = 1e-8;
        let di = (cref.current_a(t_a + dt + h) - cref.current_a(t_a + dt - h)) / (2.0 * h);
        let rhs = cref.rate_a_s(i);
        assert!((di - rhs).abs() < 1e-6 * rhs.abs().max(1.0), "dt {dt}: {di} vs {rhs}");
    }
    let z = cref.to_deviation(t_a + 1e-3, &cref.to_physical(t_a + 1e-3, &y));
    // Round-off (measured 1.4e-17, limit 1e-15).
    assert!((z - y).norm() < 1e-15);
    // Seated: the deviation's rate is exactly zero at any time of the segment.
    let held = ChannelHeld {
        channel: model,
        voltage_v: p.supply_voltage_v,
        mode: Some(PlungerMode::Seated),
        p_tank0_pa: 5e5,
        p_tank_rate_pa_s: 0.0,
        t0_s: 0.0,
        tank_has_liquid: true,
        current: cref,
    };
    let mut z0 = cref.to_deviation(t_a, &y);
    assert_eq!(z0[channel::CURRENT], 0.0);
    let mut dz = ChannelVector::zeros();
    for dt in [0.0, 2e-4, 1e-3] {
        held.rhs(t_a + dt, &z0, &mut dz);
        assert_eq!(dz[channel::CURRENT], 0.0, "dt {dt}");
    }
    // And an integration through the seated segment reproduces the closed form exactly.
    let mut d = Dopri5::new(Tolerances::uniform(1e-6, 1e-12));
    d.integrate(&held, t_a, t_a + 1e-3, &mut z0).expect("integrates");
    assert_eq!(z0[channel::CURRENT], 0.0);
}

/// `CheckedScenario::warnings` flags an RK4 step beyond the stability limit of the chamber's
/// liquid-vapour mode, and the limit is the real one: with a chamber holding liquid
/// (1 mN), RK4 just below it agrees with DOPRI5 and at 1.5 times it does not.
#[test]
fn rk4_step_warning_marks_the_real_stability_limit() {
    let warnings = |s: &Scenario| CheckedScenario::new(s.clone()).expect("valid").warnings();
    let mut sc = Scenario::paper();
    assert!(warnings(&sc).is_empty(), "DOPRI5 is never flagged");
    sc.integrator.method = Method::Rk4;
    assert!(warnings(&sc).is_empty(), "the default RK4 step, 20 us, is stable");
    sc.integrator.rk4_step_s = 5e-3;
    assert!(sc.warnings().is_empty(), "the data alone do not show it: the models do");
    let w = warnings(&sc);
    assert_eq!(w.len(), 1);
    assert_eq!(w[0].field, "integrator.rk4_step_s");
    assert_eq!(w[0].value, 5e-3);
    assert!(w[0].to_string().contains("liquid-vapour"), "{}", w[0]);
    // The limit at 5 bar and 400 K: 2.785 / 4.86e4 1/s (the chamber test's rate), to the 3
    // digits of 5.73e-5 (half a unit: 8.7e-4; measured 1.7e-4; limit 1e-3, was 1e-2).
    let limit_s: f64 =
        w[0].message.split_whitespace().nth(4).and_then(|v| v.parse().ok()).expect("limit in the message");
    assert!((limit_s / 5.73e-5 - 1.0).abs() < 1e-3, "{limit_s}");

    // Chambers holding liquid at about 4 bar (1.25 mN needs 3.97 bar), where the limit is
    // about 75 us: between 0.95 and 1.5 times the 5 bar limit.
    sc.duration_s = 6.0;
    sc.commands = vec![Command::Thrust { at_s: 0.0, thrust_n: vec![1.25e-3, 1.0e-3, 0.0, 0.0] }];
    let impulse = |method: Method, h: f64| {
        let mut s = sc.clone();
        s.integrator.method = method;
        s.integrator.rk4_step_s = h;
        run(&s).0.total_impulse_n_s
    };
    let reference = impulse(Method::Dopri5, 1e-5);
    let below = impulse(Method::Rk4, 0.95 * limit_s);
    let above = impulse(Method::Rk4, 1.5 * limit_s);
    println!("impulse: DOPRI5 {reference:.9e}, RK4 below {below:.9e}, above {above:.9e}");
    // Regression limits: measured 7.7e-7 below the limit and 2.2e-3 above it.
    assert!((below / reference - 1.0).abs() < 1e-5, "{below} vs {reference}");
    assert!((above / reference - 1.0).abs() > 1e-4, "{above} vs {reference}");
}

/// Parameters that make the model absurdly stiff stop with an error naming the time, the
/// component and the cause, within the step budget of one segment, instead of crawling. A
/// damping of 1e-9 N s/m makes the inertia-free plunger `x' = F / c` a mode of ~1e13 1/s
/// (found by running every scenario field at extreme values; before the budget such runs
/// did not finish 0.2 s in 20 s).
#[test]
fn an_absurdly_stiff_model_fails_clearly_instead_of_crawling() {
    let mut sc = Scenario::paper();
    sc.duration_s = 0.2;
    sc.valve.damping_n_s_m = 1e-9;
    let err = Simulation::try_from(&sc).expect("valid").run(&mut Keep::default()).expect_err("fails");
    match &err {
        SimulationError::Integration { time_s, component, reason, .. } => {
            // In the first 5 ms PWM period (measured 1.7e-4 s; limit two periods).
            assert!(*time_s < 0.01, "{err}");
            assert_eq!(component, "channel[0].valve.position_m", "{err}");
            assert!(reason.starts_with("50000 steps"), "{err}");
            assert!(reason.contains("rosenbrock"), "{err}");
        }
        other => panic!("expected a numerical failure, got {other:?}"),
    }
}
