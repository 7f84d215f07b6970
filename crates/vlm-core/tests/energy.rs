//! The chip's energy balance (`thruster.thermal.model = "energy_balance"`) and energy
//! accounting: conservation of energy to round-off, the limit of eq. (23), the steady state
//! against the steady-flow energy equation (model.md §4b), and the supply-limited heater.

use std::path::PathBuf;

use vlm_core::control::HeaterDrive;
use vlm_core::energy::enthalpy_rise;
use vlm_core::scenario::{Command, Scenario};
use vlm_core::system::simulation::Observer;
use vlm_core::system::{RunSummary, Sample, Simulation};
use vlm_core::thruster::ChipThermalModel;

fn shipped(name: &str) -> Scenario {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenarios").join(format!("{name}.json"));
    Scenario::from_json(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

#[derive(Default)]
struct Keep(Vec<Sample>);
impl Observer for Keep {
    fn sample(&mut self, s: &Sample) {
        self.0.push(*s);
    }
}

fn run(sc: &Scenario) -> (RunSummary, Vec<Sample>) {
    let mut k = Keep::default();
    let s = Simulation::try_from(sc).unwrap().run(&mut k).unwrap();
    (s, k.0)
}

/// Heater energy in = heat stored + lost + carried away by the propellant, per chip, to
/// 1e-9 relative (the requirement; the energies are quadratures of the same steps,
/// so round-off is what is left: the 600 s scenario measured 1.3e-12).
#[test]
fn the_chip_energy_balance_conserves_energy() {
    let mut sc = shipped("paper_energy");
    sc.duration_s = 30.0;
    let (s, _) = run(&sc);
    let e = s.energy.expect("energy accounting is on with the energy balance");
    assert!(e.balance_relative_error < 1e-9, "{}", e.balance_relative_error);
    for (c, t) in e.thrusters.iter().enumerate() {
        let residual = t.heater_energy_j - t.stored_heat_j - t.loss_energy_j - t.propellant_heat_j;
        assert!(residual.abs() <= 1e-9 * t.heater_energy_j, "thruster {c}: {t:?}");
        // The propellant takes most of it: 0.5-1.25 mN take ~1-3 W, the loss is 30 mW.
        assert!(t.propellant_heat_j > 5.0 * t.loss_energy_j, "thruster {c}: {t:?}");
    }
    assert!(e.mean_electrical_power_w > 0.0 && e.peak_electrical_power_w >= e.mean_electrical_power_w);
    assert!(
        (e.energy_per_impulse_j_n_s - e.electrical_energy_j / s.total_impulse_n_s).abs()
            <= 1e-12 * e.energy_per_impulse_j_n_s
    );
}

/// Energy accounting does not move the trajectory: the quadratures sit outside the error
/// norm, so the steps, and every result, are the same bits.
#[test]
fn energy_accounting_leaves_the_paper_run_bit_identical() {
    let mut sc = Scenario::paper();
    sc.duration_s = 20.0;
    let (a, sa) = run(&sc);
    sc.recorder.energy = true;
    let (b, sb) = run(&sc);
    assert!(a.energy.is_none());
    let e = b.energy.clone().unwrap();
    let strip = |mut s: RunSummary| {
        s.energy = None;
        s.wall_time_s = 0.0;
        s.real_time_factor = 0.0;
        s
    };
    // (As JSON: NaN fields, a tank that never ran dry, compare equal there.)
    let json = |s: RunSummary| serde_json::to_string(&strip(s)).unwrap();
    assert_eq!(json(a), json(b));
    assert_eq!(sa, sb);
    // Under (23) the balance holds too, with heat capacity 1/K and no propellant heat.
    assert!(e.balance_relative_error < 1e-9, "{}", e.balance_relative_error);
    assert!(e.thrusters.iter().all(|t| t.propellant_heat_j == 0.0));
}

/// With no flow the energy balance of heat capacity `1/K` and loss conductance `1/(K tau)`
/// is eq. (23), rearranged: the same temperatures to round-off.
#[test]
fn without_flow_the_energy_balance_is_eq_23() {
    let mut sc = Scenario::paper();
    sc.duration_s = 20.0;
    sc.commands = vec![Command::Duty { at_s: 0.0, duty: vec![0.0; 4] }];
    sc.heater_drive = HeaterDrive::ConstantPower { power_w: 0.05 };
    let (_, paper) = run(&sc);
    sc.thruster.thermal.model = ChipThermalModel::EnergyBalance;
    let (_, balance) = run(&sc);
    for (x, y) in paper.iter().zip(&balance) {
        let (a, b) =
            (x.channels()[0].thruster.chip_temperature_k, y.channels()[0].thruster.chip_temperature_k);
        // The integrator's tolerance on T (rtol 1e-6 of 400 K, atol 1e-6 K) bounds the
        // difference of two arrangements of one equation: limit 1e-6 K (measured ~1e-12).
        assert!((a - b).abs() < 1e-6, "t = {}: {a} vs {b}", x.time_s);
    }
    assert!(paper.last().unwrap().channels()[0].thruster.chip_temperature_k > 400.5);
}

/// At steady thrust the heater supplies the loss and the steady-flow energy equation (E1)
/// of model.md §4b for the nozzle flow at the chamber pressure: the dynamic balance's
/// stationary point.
#[test]
fn at_steady_thrust_the_heater_supplies_the_steady_flow_energy() {
    let mut sc = shipped("paper_energy");
    sc.duration_s = 20.0;
    sc.commands = vec![Command::Thrust { at_s: 0.0, thrust_n: vec![1.0e-3; 4] }];
    let (_, samples) = run(&sc);
    let late: Vec<&Sample> = samples.iter().filter(|s| s.time_s >= 15.0).collect();
    let n = late.len() as f64;
    let mean = |f: &dyn Fn(&Sample) -> f64| late.iter().map(|s| f(s)).sum::<f64>() / n;
    let heater = mean(&|s| s.channels()[0].thruster.heater_power_w);
    let m3 = mean(&|s| s.channels()[0].thruster.nozzle_mass_flow_kg_s);
    let p1 = mean(&|s| s.channels()[0].thruster.chamber_pressure_pa);
    let t = mean(&|s| s.channels()[0].thruster.chip_temperature_k);
    let h = &sc.thruster.heater;
    let loss = (t - h.ambient_temperature_k) / (h.gain_k_w_s * h.time_constant_s);
    let rise = enthalpy_rise(p1, sc.thruster.thermal.feed_temperature_k, None).total_j_kg();
    let steady = loss + m3 * rise;
    // Means over 5 s of 100 Hz samples at PWM period starts, where the chamber's liquid and
    // vapour swing within each period (m1, m2 and m3 differ there): measured 0.13 %,
    // limit 2 %.
    assert!((heater - steady).abs() < 0.02 * steady, "heater {heater} W, steady-flow {steady} W");
}

/// A heater on an 8 V supply (2.9 W at 400 K through eq. (24)'s 22 Ohm) cannot give a
/// 1.25 mN chip its 3.2 W: the power sits at `V^2 / R(T)` and the chip cools; once it is
/// colder than its feed the run stops with the reason (the model has no limit there).
#[test]
fn a_supply_limited_heater_saturates_at_v_squared_over_r() {
    let mut sc = shipped("paper_energy");
    sc.duration_s = 3.0;
    sc.heater_drive =
        HeaterDrive::SupplyLimited { temperature_k: 400.0, gain_w_k: 1.0, supply_voltage_v: 8.0 };
    sc.commands = vec![Command::Thrust { at_s: 0.0, thrust_n: vec![1.25e-3; 4] }];
    let (_, samples) = run(&sc);
    let last = samples.last().unwrap().channels()[0];
    let r = sc.thruster.heater.resistance_at_ohm(last.thruster.chip_temperature_k);
    assert!(
        (last.thruster.heater_power_w - 64.0 / r).abs() <= 1e-12 * last.thruster.heater_power_w,
        "{last:?}"
    );
    assert!(last.thruster.chip_temperature_k < 390.0, "{}", last.thruster.chip_temperature_k);
    sc.duration_s = 60.0;
    let err = Simulation::try_from(&sc).unwrap().run(&mut vlm_core::system::simulation::Discard).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("channel[0].chamber.chip_temperature_k") && text.contains("below its feed temperature"),
        "{text}"
    );
}

fn pi_run(supply_voltage_v: f64, flow_s: f64) -> Vec<Sample> {
    let mut sc = shipped("paper_energy");
    sc.duration_s = flow_s + 20.0;
    sc.heater_drive = HeaterDrive::Pi { temperature_k: 400.0, kp_w_k: 1.0, ki_w_k_s: 5.0, supply_voltage_v };
    sc.commands = vec![
        Command::Thrust { at_s: 0.0, thrust_n: vec![1.25e-3; 4] },
        Command::Thrust { at_s: flow_s, thrust_n: vec![0.0; 4] },
    ];
    run(&sc).1
}

/// The sampled PI heater controller removes the set-point law's droop under flow, and its
/// conditional integration keeps a saturated supply from winding it up.
#[test]
fn a_pi_heater_holds_the_set_point_under_flow_without_windup() {
    let at = |s: &[Sample], t: f64| s.iter().rev().find(|x| x.time_s <= t).unwrap().channels()[0];
    let peak_after = |s: &[Sample], t: f64| {
        s.iter()
            .filter(|x| x.time_s > t)
            .map(|x| x.channels()[0].thruster.chip_temperature_k)
            .fold(f64::MIN, f64::max)
    };
    let samples = pi_run(13.0, 20.0);
    // The proportional law leaves 3.2 K at 1.25 mN (validation.md §10); the PI, none: within
    // 0.01 K of 400 K after 20 s of flow (the integrator's time constant is 0.2 s).
    let hot = at(&samples, 19.99);
    assert!((hot.thruster.chip_temperature_k - 400.0).abs() < 0.01, "{}", hot.thruster.chip_temperature_k);
    assert!(hot.thruster.heater_power_w > 3.0, "{}", hot.thruster.heater_power_w);
    // When the flow stops the integral's power, about the propellant's heat, is suddenly in
    // excess; the proportional term balances it at `I / k_p` above the set point and the
    // integral then removes it: the peak stays below `400 K + P / k_p` (k_p = 1 W/K).
    assert!(
        peak_after(&samples, 20.0) < 400.0 + hot.thruster.heater_power_w,
        "{}",
        peak_after(&samples, 20.0)
    );
    assert!((at(&samples, 39.99).thruster.chip_temperature_k - 400.0).abs() < 0.01);
    // An 8 V supply (2.9 W at 400 K) saturates for 3 s of 1.25 mN: the chip cools with the
    // heater at V^2/R(T). Without anti-windup the integral would grow by k_i e T, some
    // 200 W over those 3 s, and hold the heater at full power long after the flow stops;
    // with it the integral holds no more than the supply gives, and the peak stays below
    // `400 K + V^2 / (R(400 K) k_p)`.
    let weak = pi_run(8.0, 3.0);
    let cold = at(&weak, 2.99);
    let h = shipped("paper_energy").thruster.heater;
    assert!(
        (cold.thruster.heater_power_w - 64.0 / h.resistance_at_ohm(cold.thruster.chip_temperature_k)).abs()
            < 1e-9
    );
    assert!(cold.thruster.chip_temperature_k < 390.0, "{}", cold.thruster.chip_temperature_k);
    let peak = peak_after(&weak, 3.0);
    assert!(peak < 400.0 + 64.0 / h.resistance_at_ohm(400.0), "windup: {peak}");
}

/// The coupled reference integrates the chip's energy balance too (its right-hand side takes
/// the energy path for such a chip): the chip dips under flow as in partitioned stepping.
#[test]
fn the_coupled_reference_uses_the_energy_balance() {
    let mut sc = shipped("paper_energy");
    sc.duration_s = 1.0;
    sc.commands = vec![Command::Thrust { at_s: 0.0, thrust_n: vec![1.25e-3; 4] }];
    let (_, partitioned) = run(&sc);
    sc.integrator.coupling = vlm_core::scenario::Coupling::Coupled;
    let (s, coupled) = run(&sc);
    assert!(s.energy.is_none(), "no accounting in the coupled reference");
    let (a, b) = (partitioned.last().unwrap().channels()[0], coupled.last().unwrap().channels()[0]);
    assert!(b.thruster.chip_temperature_k < 399.0, "{}", b.thruster.chip_temperature_k);
    // The two steppings agree to their tolerance (validation.md §7: well below 0.01 K).
    assert!((a.thruster.chip_temperature_k - b.thruster.chip_temperature_k).abs() < 0.01, "{a:?} {b:?}");
}
