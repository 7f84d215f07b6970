//! `vlm characterize`: the thruster datasheet ([`vlm_core::characterize`]) as JSON and CSV
//! tables, a summary on stdout, and PNG plots ([`crate::plots`]).

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use vlm_core::characterize::{self, Datasheet, DatasheetOptions, Pulse};

use crate::error::{CliError, InputError};
use crate::input;
use crate::run::print_stdout;

/// What `vlm characterize` was asked for.
#[derive(Debug)]
pub struct CharacterizeOptions {
    /// Scenario file; `None`: the paper's.
    pub file: Option<PathBuf>,
    /// Directory of the tables [default: out/<scenario name>-datasheet].
    pub output: Option<PathBuf>,
    /// Directory of the PNG plots (none without it).
    pub plots: Option<PathBuf>,
    /// Print the datasheet as JSON on stdout instead of the summary.
    pub json: bool,
    /// Which thruster.
    pub thruster: usize,
    /// Tank pressures, Pa (empty: the scenario tank's defaults).
    pub tank_pressures_pa: Vec<f64>,
    /// A reduced grid (7 on-times, 6 duties).
    pub quick: bool,
}

/// The options of the reduced grid of `--quick` (and the tests).
pub fn quick_options() -> DatasheetOptions {
    let mut o = DatasheetOptions::full();
    o.on_times_s = vec![1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1];
    o.duties = vec![0.05, 0.2, 0.4, 0.6, 0.8, 1.0];
    o
}

fn write_file(path: &Path, text: &str) -> Result<(), CliError> {
    fs::write(path, text).map_err(|e| CliError::Log { path: path.to_owned(), reason: e.to_string() })
}

/// Runs the command.
///
/// # Errors
///
/// [`CliError::Input`] for a bad file or option, [`CliError::Simulation`] for a numerical
/// failure, [`CliError::Log`] when a table or plot cannot be written.
pub fn run(o: &CharacterizeOptions) -> Result<(), CliError> {
    let loaded = input::load(o.file.as_deref())?;
    let mut opts = if o.quick { quick_options() } else { DatasheetOptions::full() };
    opts.thruster = o.thruster;
    opts.tank_pressures_pa.clone_from(&o.tank_pressures_pa);
    let sheet = characterize::characterize(&loaded.scenario, &opts).map_err(|e| match e {
        characterize::CharacterizeError::Parameter(error) => {
            CliError::Input(InputError::scenario(&loaded.source, error))
        }
        other => CliError::Simulation { message: format!("{}: {other}", loaded.source) },
    })?;
    let dir = o
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{}-datasheet", sheet.scenario)));
    fs::create_dir_all(&dir).map_err(|e| CliError::Log { path: dir.clone(), reason: e.to_string() })?;
    let json = serde_json::to_string_pretty(&sheet)
        .map_err(|e| CliError::Log { path: dir.clone(), reason: e.to_string() })?;
    write_file(&dir.join("datasheet.json"), &json)?;
    write_file(&dir.join("pulses.csv"), &pulses_csv(&sheet))?;
    write_file(&dir.join("duty.csv"), &duty_csv(&sheet))?;
    write_file(&dir.join("summary.csv"), &summary_csv(&sheet))?;
    write_file(&dir.join("step.csv"), &step_csv(&sheet))?;
    if let Some(p) = &o.plots {
        fs::create_dir_all(p).map_err(|e| CliError::Log { path: p.clone(), reason: e.to_string() })?;
        crate::plots::write_all(&sheet, p).map_err(|(path, reason)| CliError::Log { path, reason })?;
    }
    if o.json {
        print_stdout(&format!("{json}\n"));
    } else {
        print_stdout(&summary_text(&sheet, &dir, o.plots.as_deref()));
    }
    Ok(())
}

/// A CSV number: shortest round-trip form, empty for NaN.
fn num(x: f64) -> String {
    if x.is_nan() { String::new() } else { format!("{x:e}") }
}

const PULSE_HEADER: &str = "tank_pressure_pa,on_time_s,impulse_n_s,expelled_kg,drawn_kg,residual_kg,specific_impulse_s,peak_thrust_n,lift_off_s,reseated_s,end_s";

fn pulse_row(out: &mut String, p_t: f64, p: &Pulse) {
    let _ = writeln!(
        out,
        "{},{},{},{},{},{},{},{},{},{},{}",
        num(p_t),
        num(p.on_time_s),
        num(p.impulse_n_s),
        num(p.expelled_kg),
        num(p.drawn_kg),
        num(p.residual_kg),
        num(p.specific_impulse_s),
        num(p.peak_thrust_n),
        num(p.lift_off_s),
        num(p.reseated_s),
        num(p.end_s)
    );
}

fn pulses_csv(s: &Datasheet) -> String {
    let mut out = format!("{PULSE_HEADER}\n");
    for a in &s.pressures {
        for p in &a.pulses {
            pulse_row(&mut out, a.tank_pressure_pa, p);
        }
    }
    out
}

fn duty_csv(s: &Datasheet) -> String {
    let mut out = String::from(
        "tank_pressure_pa,duty,thrust_n,mass_flow_kg_s,valve_flow_kg_s,specific_impulse_s,settled,time_s\n",
    );
    for a in &s.pressures {
        for d in &a.duty {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{},{}",
                num(a.tank_pressure_pa),
                num(d.duty),
                num(d.thrust_n),
                num(d.mass_flow_kg_s),
                num(d.valve_flow_kg_s),
                num(d.specific_impulse_s),
                d.settled,
                num(d.time_s)
            );
        }
    }
    out
}

fn summary_csv(s: &Datasheet) -> String {
    let mut out = String::from(
        "tank_pressure_pa,steady_thrust_n,steady_specific_impulse_s,steady_mass_flow_kg_s,steady_chamber_pressure_pa,\
         minimum_on_time_s,minimum_impulse_bit_on_time_s,minimum_impulse_bit_n_s,opening_delay_s,thrust_delay_s,\
         rise_time_s,closing_delay_s,thrust_off_delay_s,fall_time_s,settled\n",
    );
    for a in &s.pressures {
        let st = &a.step;
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            num(a.tank_pressure_pa),
            num(st.steady_thrust_n),
            num(st.steady_specific_impulse_s),
            num(st.steady_mass_flow_kg_s),
            num(st.steady_chamber_pressure_pa),
            num(a.minimum_on_time_s),
            num(a.minimum_impulse_bit.on_time_s),
            num(a.minimum_impulse_bit.impulse_n_s),
            num(st.opening_delay_s),
            num(st.thrust_delay_s),
            num(st.rise_time_s),
            num(st.closing_delay_s),
            num(st.thrust_off_delay_s),
            num(st.fall_time_s),
            st.settled
        );
    }
    out
}

fn step_csv(s: &Datasheet) -> String {
    let mut out = String::from("tank_pressure_pa,phase,time_s,thrust_n\n");
    for a in &s.pressures {
        for (phase, v) in [("build_up", &a.step.build_up), ("tail_off", &a.step.tail_off)] {
            for (t, f) in v {
                let _ = writeln!(out, "{},{phase},{},{}", num(a.tank_pressure_pa), num(*t), num(*f));
            }
        }
    }
    out
}

fn summary_text(s: &Datasheet, dir: &Path, plots: Option<&Path>) -> String {
    let mut out = format!(
        "Datasheet of thruster {} of '{}' ({} V coil, PWM {} Hz, chip at {} K)\n",
        s.options.thruster, s.scenario, s.supply_voltage_v, s.pwm_frequency_hz, s.chip_temperature_k
    );
    let _ = writeln!(
        out,
        "{:>10} {:>10} {:>8} {:>10} {:>12} {:>9} {:>9} {:>9} {:>9}",
        "p_tank", "F_steady", "Isp", "t_on,min", "MIB", "open", "rise", "close", "fall"
    );
    let _ = writeln!(
        out,
        "{:>10} {:>10} {:>8} {:>10} {:>12} {:>9} {:>9} {:>9} {:>9}",
        "bar", "mN", "s", "ms", "N s", "ms", "ms", "ms", "ms"
    );
    for a in &s.pressures {
        let st = &a.step;
        let _ = writeln!(
            out,
            "{:>10.3} {:>10.4} {:>8.2} {:>10.4} {:>12.3e} {:>9.3} {:>9.2} {:>9.2} {:>9.1}",
            a.tank_pressure_pa / 1e5,
            st.steady_thrust_n * 1e3,
            st.steady_specific_impulse_s,
            a.minimum_on_time_s * 1e3,
            a.minimum_impulse_bit.impulse_n_s,
            st.opening_delay_s * 1e3,
            st.rise_time_s * 1e3,
            st.closing_delay_s * 1e3,
            st.fall_time_s * 1e3
        );
    }
    let _ = writeln!(
        out,
        "tables: {}/{{datasheet.json,summary.csv,pulses.csv,duty.csv,step.csv}}",
        dir.display()
    );
    if let Some(p) = plots {
        let _ = writeln!(out, "plots: {}/*.png", p.display());
    }
    out
}
