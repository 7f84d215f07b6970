//! The run summary as aligned text tables (stdout of `vlm run`).

use std::fmt::Write;

use vlm_core::system::RunSummary;

/// A number with about six significant digits: fixed notation between 1e-3 and 1e6,
/// scientific outside; `n/a` for NaN (a response that never happened).
pub fn number(v: f64) -> String {
    if v.is_nan() {
        return "n/a".to_owned();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".to_owned() } else { "-inf".to_owned() };
    }
    if v == 0.0 {
        return "0".to_owned();
    }
    let a = v.abs();
    if (1e-3..1e6).contains(&a) {
        let decimals = (5 - a.log10().floor() as i32).clamp(0, 8) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.5e}")
    }
}

/// A time of a command, ms resolution (commands act at 5 ms PWM periods).
fn at(v: f64) -> String {
    format!("{v:.3}")
}

/// A thrust, N, in one notation for the whole column.
fn thrust(v: f64) -> String {
    if v == 0.0 { "0".to_owned() } else { format!("{v:.4e}") }
}

fn option(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_owned(), number)
}

/// Rows of `header.len()` cells: the columns listed in `left` left-aligned, the others
/// right-aligned.
fn grid(out: &mut String, indent: &str, header: &[&str], rows: &[Vec<String>], left: &[usize]) {
    let n = header.len();
    let mut width: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (i, cell) in r.iter().enumerate().take(n) {
            width[i] = width[i].max(cell.chars().count());
        }
    }
    let line = |out: &mut String, cells: &[String]| {
        let mut s = String::from(indent);
        for (i, cell) in cells.iter().enumerate() {
            if i > 0 {
                s.push_str("  ");
            }
            let pad = width[i] - cell.chars().count();
            if left.contains(&i) {
                s.push_str(cell);
                s.push_str(&" ".repeat(pad));
            } else {
                s.push_str(&" ".repeat(pad));
                s.push_str(cell);
            }
        }
        let _ = writeln!(out, "{}", s.trim_end());
    };
    line(out, &header.iter().map(|h| (*h).to_owned()).collect::<Vec<_>>());
    for r in rows {
        line(out, r);
    }
}

/// One row of a quantity table: the quantity, its value, its unit.
fn row(quantity: &str, value: String, unit: &str) -> Vec<String> {
    vec![quantity.to_owned(), value, unit.to_owned()]
}

/// A counter as the tables print it.
fn count(v: u64) -> String {
    v.to_string()
}

/// The summary table: one row per quantity (value, unit), then the valve-loop steps and
/// the attitude responses.
pub fn table(s: &RunSummary, status: &str) -> String {
    // "-": no such command in the run.
    let valve = |v: f64| if s.valve_steps.is_empty() { "-".to_owned() } else { number(v) };
    let att = |v: f64| if s.attitude_responses.is_empty() { "-".to_owned() } else { number(v) };
    let rows = vec![
        row("simulated time", number(s.simulated_time_s), "s"),
        row("total impulse", number(s.total_impulse_n_s), "N s"),
        row("propellant expelled", number(s.propellant_expelled_kg), "kg"),
        row("propellant used", number(s.propellant_used_kg), "kg"),
        row("mean specific impulse", number(s.mean_specific_impulse_s), "s"),
        row("max total thrust", number(s.max_total_thrust_n), "N"),
        row("final tank pressure", number(s.final_tank_pressure_pa), "Pa"),
        row("final tank propellant", number(s.final_tank_propellant_kg), "kg"),
        row(
            "tank empty at",
            if s.tank_empty_at_s.is_nan() { "-".to_owned() } else { number(s.tank_empty_at_s) },
            "s",
        ),
        row("mass balance error", number(s.mass_balance_relative_error), "(relative)"),
        row("valve rise time, max", valve(s.valve_rise_time_max_s), "s"),
        row("valve overshoot, max", valve(100.0 * s.valve_overshoot_max), "%"),
        row("attitude response time (90 %), max", att(s.attitude_response_time_max_s), "s"),
        row("attitude settling time (2 %), max", att(s.attitude_settling_time_max_s), "s"),
        row("attitude overshoot, max", att(100.0 * s.attitude_overshoot_max), "%"),
        row("integrator steps accepted", count(s.steps), ""),
        row("integrator steps rejected", count(s.rejected_steps), ""),
        row("right-hand-side evaluations", count(s.rhs_evaluations), ""),
        row("Jacobian evaluations", count(s.jacobian_evaluations), ""),
        row("events located", count(s.events_located), ""),
        row("PWM periods", count(s.pwm_periods), ""),
        row("wall time", number(s.wall_time_s), "s"),
        row("real-time factor", number(s.real_time_factor), "x"),
    ];
    let mut out = format!("run summary: {} ({status})\n", s.name);
    grid(&mut out, "  ", &["quantity", "value", "unit"], &rows, &[0, 2]);
    if let Some(e) = &s.energy {
        energy_table(&mut out, e);
    }
    if let Some(f) = &s.fast {
        fast_table(&mut out, f);
    }
    if !s.valve_steps.is_empty() {
        let _ = writeln!(out, "\nvalve-loop steps (rise: to within 10 % of the step)");
        let rows: Vec<Vec<String>> = s
            .valve_steps
            .iter()
            .map(|v| {
                vec![
                    at(v.at_s),
                    v.channel.to_string(),
                    thrust(v.from_n),
                    thrust(v.to_n),
                    option(v.rise_time_s),
                    number(100.0 * v.overshoot),
                ]
            })
            .collect();
        grid(
            &mut out,
            "  ",
            &["at_s", "channel", "from_n", "to_n", "rise_time_s", "overshoot_%"],
            &rows,
            &[],
        );
    }
    if !s.attitude_responses.is_empty() {
        let _ = writeln!(out, "\nattitude responses (response: 90 % of the change; settling: within 2 %)");
        let rows: Vec<Vec<String>> = s
            .attitude_responses
            .iter()
            .map(|a| {
                vec![
                    at(a.at_s),
                    number(a.initial_error_deg),
                    option(a.response_time_s),
                    option(a.settling_time_s),
                    number(100.0 * a.overshoot),
                    number(a.final_error_deg),
                ]
            })
            .collect();
        grid(
            &mut out,
            "  ",
            &[
                "at_s",
                "initial_error_deg",
                "response_time_s",
                "settling_time_s",
                "overshoot_%",
                "final_error_deg",
            ],
            &rows,
            &[],
        );
    }
    out
}

/// What fast stepping did.
fn fast_table(out: &mut String, f: &vlm_core::system::simulation::FastSummary) {
    let _ = writeln!(out, "\nfast stepping (docs/model.md §10c)");
    let rows = vec![
        row("channel periods integrated", count(f.exact_channel_periods), ""),
        row("channel periods from the fit", count(f.replayed_channel_periods), ""),
        row("channel periods shared with a twin", count(f.shared_channel_periods), ""),
        row("checks of the fit (out of sample)", count(f.checks), ""),
        row("largest impulse error of a check", number(f.max_impulse_error), ""),
        row("largest chip temperature error of a check", number(f.max_chip_temperature_error_k), "K"),
        row("checks over a budget", count(f.checks_over_budget), ""),
        row("estimated impulse error of the fit, sum", number(f.estimated_impulse_error_n_s), "N s"),
    ];
    grid(out, "  ", &["quantity", "value", "unit"], &rows, &[0, 2]);
}

/// The power and energy table of a run with energy accounting.
fn energy_table(out: &mut String, e: &vlm_core::system::simulation::EnergySummary) {
    let _ = writeln!(out, "\npower and energy (heaters and valve coils)");
    let mut rows: Vec<Vec<String>> = e
        .thrusters
        .iter()
        .enumerate()
        .map(|(c, t)| {
            vec![
                c.to_string(),
                number(t.mean_heater_power_w),
                number(t.mean_coil_power_w),
                number(t.heater_energy_j),
                number(t.coil_energy_j),
                number(t.propellant_heat_j),
                number(t.loss_energy_j),
            ]
        })
        .collect();
    rows.push(vec![
        "all".to_owned(),
        number(e.thrusters.iter().map(|t| t.mean_heater_power_w).sum()),
        number(e.thrusters.iter().map(|t| t.mean_coil_power_w).sum()),
        number(e.thrusters.iter().map(|t| t.heater_energy_j).sum()),
        number(e.thrusters.iter().map(|t| t.coil_energy_j).sum()),
        number(e.thrusters.iter().map(|t| t.propellant_heat_j).sum()),
        number(e.thrusters.iter().map(|t| t.loss_energy_j).sum()),
    ]);
    grid(
        out,
        "  ",
        &["thruster", "mean heater W", "mean coil W", "heater J", "coil J", "to propellant J", "lost J"],
        &rows,
        &[0],
    );
    let _ = writeln!(
        out,
        "  electrical: {} J, mean {} W, peak (over a PWM period) {} W, {} J per N s",
        number(e.electrical_energy_j),
        number(e.mean_electrical_power_w),
        number(e.peak_electrical_power_w),
        number(e.energy_per_impulse_j_n_s)
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_six_significant_digits() {
        assert_eq!(number(0.45501317447068035), "0.455013");
        assert_eq!(number(478367.18321364943), "478367");
        assert_eq!(number(102.60100307437142), "102.601");
        assert_eq!(number(4.5222200292718736e-4), "4.52222e-4");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(f64::NAN), "n/a");
    }

    #[test]
    fn table_columns_are_aligned() {
        let s = RunSummary { name: "t".to_owned(), simulated_time_s: 2.0, ..RunSummary::default() };
        let t = table(&s, "completed");
        let lines: Vec<&str> = t.lines().collect();
        // The value column ends at the same character on every row.
        let ends: Vec<usize> =
            lines[2..6].iter().map(|l| l.rfind(|c: char| c.is_ascii_digit()).unwrap_or(0)).collect();
        assert!(ends.windows(2).all(|w| w[0] == w[1]), "{t}");
        assert!(t.contains("simulated time"));
    }
}
