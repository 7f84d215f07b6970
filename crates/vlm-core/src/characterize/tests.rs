//! The datasheet against independent truths (docs/validation.md §12).

use super::*;
use crate::thruster::nozzle;

fn opts(on_times_s: Vec<f64>, duties: Vec<f64>) -> DatasheetOptions {
    let mut o = DatasheetOptions::full();
    o.on_times_s = on_times_s;
    o.duties = duties;
    o
}

fn channel_of(sc: &Scenario) -> Channel {
    let r = sc.resolved_thrusters().unwrap().swap_remove(0);
    Channel::new(Valve::new_unchecked(r.valve), Thruster::new_unchecked(r.thruster), r.heater_drive)
}

/// The supersonic exit Mach number of `area_ratio` by plain bisection on (4), independent
/// of the nozzle module's Newton iteration.
fn exit_mach(area_ratio: f64, g: f64) -> f64 {
    let f = |m: f64| {
        ((2.0 / (g + 1.0)) * (1.0 + 0.5 * (g - 1.0) * m * m)).powf((g + 1.0) / (2.0 * (g - 1.0))) / m
            - area_ratio
    };
    let (mut lo, mut hi) = (1.0, 50.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

#[test]
fn steady_thrust_is_the_ideal_nozzles_and_flows_balance() {
    // Truth: at steady state the thrust is C_F p1 A_t with the vacuum thrust coefficient of
    // the isentropic relations (Sutton & Biblarz (3-30)), and the valve passes what the
    // nozzle expels.
    let sc = Scenario::paper();
    let mut o = opts(vec![1e-3], vec![1.0]);
    o.tank_pressures_pa = vec![5e5, 1.5e5];
    let d = characterize(&sc, &o).unwrap();
    let tp = &sc.thruster;
    let g = tp.gamma;
    let me = exit_mach(tp.area_ratio, g);
    let pe_p1 = (1.0 + 0.5 * (g - 1.0) * me * me).powf(-g / (g - 1.0));
    let cf = (2.0 * g * g / (g - 1.0)
        * (2.0 / (g + 1.0)).powf((g + 1.0) / (g - 1.0))
        * (1.0 - pe_p1.powf((g - 1.0) / g)))
    .sqrt()
        + pe_p1 * tp.area_ratio;
    for a in &d.pressures {
        let s = &a.step;
        assert!(s.settled, "{s:?}");
        let ideal = cf * s.steady_chamber_pressure_pa * tp.throat_area_m2 * tp.discharge_coefficient;
        // The thrust coefficient by bisection to 1e-15 against the nozzle's Newton: 1e-9.
        println!(
            "p_t {}: F_ss / (C_F p1 A_t) - 1 = {:e}",
            a.tank_pressure_pa,
            s.steady_thrust_n / ideal - 1.0
        );
        assert!((s.steady_thrust_n / ideal - 1.0).abs() < 1e-9, "{} vs {ideal}", s.steady_thrust_n);
        // Steady within steady_tolerance (1e-4 of the thrust per window): the flows too.
        let imbalance = (s.steady_valve_flow_kg_s / s.steady_mass_flow_kg_s - 1.0).abs();
        println!(
            "  m1/m3 - 1 = {imbalance:e}, duty-1 sweep / step - 1 = {:e}",
            a.duty.last().unwrap().thrust_n / s.steady_thrust_n - 1.0
        );
        assert!(imbalance < 1e-2, "valve {} nozzle {}", s.steady_valve_flow_kg_s, s.steady_mass_flow_kg_s);
        // The duty-1 sweep point is the same steady state (both to 1e-4 of the thrust).
        let duty1 = a.duty.last().unwrap();
        assert!((duty1.thrust_n / s.steady_thrust_n - 1.0).abs() < 5e-4, "{duty1:?}");
    }
}

#[test]
fn minimum_on_time_is_the_closed_form_lift_off_of_the_coil_current() {
    // Truth: on the seat the plunger is held (x = 0), so the current is the RL rise
    // i(t) = V/R (1 - exp(-t R / L(0))) and the plunger lifts when the magnetic force (29),
    // dL/dx i^2 / 2, plus the tank pressure on the seat orifice reaches the preload (the
    // chamber evacuated, no flow yet). Inverted in closed form from the parameters.
    let sc = Scenario::paper();
    let v = &sc.valve;
    let mu0 = 4e-7 * std::f64::consts::PI;
    let a_sol = std::f64::consts::PI * v.solenoid_diameter_m.powi(2) / 4.0;
    let denom = v.iron_strip_length_m * v.initial_air_gap_m + v.solenoid_diameter_m * v.side_air_gap_m / 4.0;
    let l0 = v.turns.powi(2) * mu0 * a_sol * v.iron_strip_length_m / denom;
    let dldx = l0 * v.iron_strip_length_m / denom;
    let a_seat = std::f64::consts::PI * v.seat_diameter_m.powi(2) / 4.0;
    let chan = channel_of(&sc);
    for p_t in [5e5, 2.5e5] {
        let i_star = (2.0 * (v.preload_force_n - p_t * a_seat) / dldx).sqrt();
        let t_star =
            -l0 / v.coil_resistance_ohm * (1.0 - i_star * v.coil_resistance_ohm / v.supply_voltage_v).ln();
        let s = Setup {
            chan: chan.clone(),
            chip_temperature_k: 400.0,
            settings: RunnerSettings { rtol: 1e-8, atol_scale: 1.0, max_step_s: 1e-3 },
            supply_v: v.supply_voltage_v,
            f_pwm_hz: v.pwm_frequency_hz,
        };
        let t_min = minimum_on_time::<CH_STATES>(&s, p_t).unwrap();
        println!("p_t {p_t}: t_min {t_min} s, closed form {t_star} s");
        // Bisection to 1e-9 s; the located lift-off to 1e-13 s: 2e-9 s.
        assert!((t_min - t_star).abs() < 2e-9, "p_t {p_t}: {t_min} vs closed form {t_star}");
        // Just below it the valve stays shut and the impulse is exactly 0.
        let below = single_pulse(&sc, &DatasheetOptions::full(), p_t, t_star * (1.0 - 1e-6)).unwrap();
        assert!(below.impulse_n_s == 0.0 && below.lift_off_s.is_nan(), "{below:?}");
    }
}

#[test]
fn long_pulses_follow_the_linear_asymptote_and_conserve_mass() {
    // Truth: once the thrust is steady, each extra second of on-time adds F_ss x 1 s of
    // impulse (the linear asymptote I = F_ss t_on + c), and every pulse's propellant
    // balances: drawn = expelled + what is left in the chamber.
    let sc = Scenario::paper();
    let mut o = opts(vec![1e-3], vec![1.0]);
    o.tank_pressures_pa = vec![5e5];
    let d = characterize(&sc, &o).unwrap();
    let f_ss = d.pressures[0].step.steady_thrust_n;
    let t_hold = d.pressures[0].step.off_at_s;
    let p1 = single_pulse(&sc, &o, 5e5, t_hold + 0.5).unwrap();
    let p2 = single_pulse(&sc, &o, 5e5, t_hold + 1.5).unwrap();
    let slope = (p2.impulse_n_s - p1.impulse_n_s) / 1.0;
    println!("slope / F_ss - 1 = {:e}", slope / f_ss - 1.0);
    // The thrust is steady to steady_tolerance (1e-4): the slope agrees to 1e-4.
    assert!((slope / f_ss - 1.0).abs() < 1e-4, "slope {slope} vs F_ss {f_ss}");
    for p in [p1, p2, single_pulse(&sc, &o, 5e5, 5e-3).unwrap(), single_pulse(&sc, &o, 5e5, 3e-2).unwrap()] {
        let balance = (p.drawn_kg - p.expelled_kg - p.residual_kg).abs() / p.drawn_kg;
        println!(
            "t_on {}: mass balance {balance:e}, residual/expelled {:e}, Isp {}",
            p.on_time_s,
            p.residual_kg / p.expelled_kg,
            p.specific_impulse_s
        );
        // The quadratures share the integration and its tolerance (rtol 1e-8).
        assert!(balance < 1e-8, "{p:?}: {balance}");
        // The tail ends below 1e-4 of the peak thrust: what is left is that small.
        assert!(p.residual_kg < 1e-3 * p.expelled_kg, "{p:?}");
        // The mean specific impulse of a pulse is that of the chamber pressures it passed
        // through, at most the ideal nozzle's at the tank pressure.
        let isp_max = chan_isp(&sc, 5e5);
        assert!(p.specific_impulse_s > 0.9 * isp_max && p.specific_impulse_s <= isp_max, "{p:?} {isp_max}");
    }
}

fn chan_isp(sc: &Scenario, p1: f64) -> f64 {
    let c = channel_of(sc);
    c.thruster.nozzle().evaluate(c.thruster.vapour(), p1).specific_impulse_s()
}

#[test]
fn a_dry_tail_off_decays_with_the_chambers_vent_time_constant() {
    // Truth: below the knee the flow and density terms are linear in p (the ideal-gas
    // continuation, model.md §1), so a dry chamber with the valve shut vents as an exact
    // exponential, tau = V phi2(p_k) / (R_s C_d A_t Gamma phi1(p_k)) (from m_v' = -m3).
    let sc = Scenario::paper();
    let mut o = opts(vec![1e-3], vec![1.0]);
    o.tank_pressures_pa = vec![1.5e5];
    let d = characterize(&sc, &o).unwrap();
    let tail = &d.pressures[0].step.tail_off;
    let c = channel_of(&sc);
    let tp = c.thruster.params();
    let vap = c.thruster.vapour();
    let pk = vap.knee_pa();
    let gamma_fn = nozzle::choked_flow_factor(tp.gamma, tp.gas_constant_j_kg_k);
    let tau = tp.chamber_volume_m3 * vap.density_term(pk)
        / (tp.gas_constant_j_kg_k
            * tp.discharge_coefficient
            * tp.throat_area_m2
            * gamma_fn
            * vap.flow_term(pk));
    // Two points late in the tail (thrust far below the knee's), the valve long shut.
    let f_knee = c.thruster.nozzle().evaluate(vap, pk).thrust_n;
    let late: Vec<_> = tail.iter().filter(|p| p.1 < 0.05 * f_knee && p.1 > 0.0).collect();
    let (a, b) = (late[0], late[late.len() - 1]);
    let measured = (b.0 - a.0) / (a.1 / b.1).ln();
    println!("vent tau: measured {measured} s, closed form {tau} s");
    // The dense output's 4th order at rtol 1e-8: 1e-5.
    assert!((measured / tau - 1.0).abs() < 1e-5, "measured {measured} s vs tau {tau} s");
}

#[test]
fn bad_options_are_named() {
    let sc = Scenario::paper();
    let mut o = DatasheetOptions::full();
    o.thruster = 4;
    let e = characterize(&sc, &o).unwrap_err().to_string();
    assert!(e.contains("thruster") && e.contains('4') && e.contains("0 to 3"), "{e}");
    let mut o = DatasheetOptions::full();
    o.duties = vec![0.5, 1.5];
    let e = characterize(&sc, &o).unwrap_err().to_string();
    assert!(e.contains("duties[1]") && e.contains("1.5"), "{e}");
    // The paper's tank: 5 bar full, 10 cm^3 of ullage in 40 cm^3, so 1.25 bar empty.
    for bad in [-1.0, 6e5, 1.2e5, f64::NAN] {
        let mut o = DatasheetOptions::full();
        o.tank_pressures_pa = vec![2e5, bad];
        let e = characterize(&sc, &o).unwrap_err().to_string();
        assert!(e.contains("tank_pressures_pa[1]") && e.contains("125000 to 500000 Pa"), "{e}");
    }
}
