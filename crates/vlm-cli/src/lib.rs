//! `vlm`: run vaporizing-liquid-microthruster scenarios and write MCAP logs.
//!
//! A thin adapter over `vlm-core`: it reads scenario files ([`input`]), runs them
//! ([`run`]), writes the log ([`mcap_log`], [`messages`]) and prints the summary
//! ([`report`]). Exit codes are listed in [`error`].
//!
//! The command is this library's [`main`]: the `vlm` binary of this crate calls it, and so
//! does the Python package's `vlm` console script (through the extension module), so that
//! `pip install` of the wheel gives the same command as `cargo install`.

mod characterize;
mod error;
mod fmu;
mod input;
mod mcap_log;
mod messages;
mod plots;
mod progress;
mod report;
mod run;
pub mod run_log;

use std::ffi::OsString;
use std::panic;
use std::path::PathBuf;

use clap::{Parser, Subcommand};
use vlm_core::scenario::{Scenario, builtin};

pub use crate::error::CliError;
use crate::error::{EXIT_FAILED, EXIT_OK, EXIT_USAGE, InputError};
use crate::run::RunOptions;
use vlm_core::system::CheckedScenario;

const AFTER_HELP: &str = "\
Exit codes: 0 success; 1 the simulation failed (numerical failure) or the log could not be
written; 2 bad input or usage (nothing is run); 130 interrupted by Ctrl-C.

Scenario files are JSON; every field has the paper's value as its default, so a file holds
only what differs (`vlm scenario paper` prints every field). Unknown fields are errors.";

const RUN_AFTER_HELP: &str = "\
The log (MCAP, zstd chunks, protobuf messages with their FileDescriptorSets, or JSON with
--log-encoding json) is written to a temporary file beside OUT and renamed to OUT only when
the run completes; an existing OUT is replaced then. After a numerical failure or Ctrl-C the
finished log of what was simulated is kept as <OUT stem>.partial.mcap (ending with an error
or warning on /log) and OUT is left as it was. Without -o the log goes to
out/<scenario name>.mcap (out/ is created).

Topics (protobuf): /state (vlm.State: tank, thrusters[c], attitude, totals), /valves
(vlm.Valves: valves[c]). Topics (JSON): /tank, /thruster/<c> and /valve/<c> for each
thruster c, /attitude, /control, /totals. Both: /tf (foxglove.FrameTransform: inertial ->
body, and body -> thruster_<c> once at t = 0), /log (foxglove.Log). Log time is simulated
time in ns from 0. `vlm layout` prints a Foxglove layout for the log.

Exit codes: 0 success, 1 simulation failed, 2 bad input or usage, 130 Ctrl-C.";

/// Simulator of vaporizing liquid microthruster (VLM) propulsion systems.
#[derive(Debug, Parser)]
#[command(
    name = "vlm",
    version,
    about = "Simulator of vaporizing liquid microthruster (VLM) propulsion systems",
    after_help = AFTER_HELP,
    propagate_version = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run a scenario: progress on stderr, the summary on stdout, an MCAP log.
    #[command(after_help = RUN_AFTER_HELP)]
    Run(RunArgs),
    /// Validate scenario files without running them.
    Check {
        /// Scenario files (JSON).
        #[arg(required = true, value_name = "FILE")]
        files: Vec<PathBuf>,
    },
    /// Print the JSON Schema of the scenario format (for editors: completion and checking).
    Schema,
    /// The thruster datasheet of one thruster of a scenario: impulse bit against on-time,
    /// minimum impulse bit, delays, rise and fall times, steady thrust and Isp against duty,
    /// at several tank pressures (JSON and CSV tables, a summary, PNG plots).
    #[command(after_help = CHARACTERIZE_AFTER_HELP)]
    Characterize(CharacterizeArgs),
    /// Print a Foxglove layout for the logs of a scenario (Layouts > Import from file): the 3D
    /// view of the body and its thrusters, thrust and chamber pressure per thruster, the
    /// tank, the attitude error, the Log panel.
    Layout {
        /// Scenario file (JSON); without it, the built-in paper scenario.
        #[arg(value_name = "FILE")]
        file: Option<PathBuf>,
        /// Write the layout to this file instead of stdout.
        #[arg(short, long, value_name = "LAYOUT.json")]
        output: Option<PathBuf>,
        /// The encoding of the logs the layout is for (`vlm run --log-encoding`).
        #[arg(long, value_enum, default_value = "protobuf", value_name = "ENCODING")]
        log_encoding: LogEncodingArg,
    },
    /// Build an FMI 3.0 co-simulation FMU of a scenario's thruster system (for Simulink,
    /// OpenModelica, FMPy, ...): its valves, chambers, chips and tank (and vlm's body when the
    /// scenario has it), with valve inputs at one command level.
    #[command(after_help = FMU_AFTER_HELP)]
    Fmu {
        /// Scenario file (JSON); without it, the built-in paper scenario.
        #[arg(value_name = "FILE")]
        file: Option<PathBuf>,
        /// The FMU's path [default: out/<scenario name>.fmu].
        #[arg(short, long, value_name = "OUT.fmu")]
        output: Option<PathBuf>,
        /// The inputs' command level: a duty per valve, an on-time per valve and PWM period,
        /// or a thrust reference per thruster (vlm's valve loops follow it).
        #[arg(long, value_enum, default_value = "duty")]
        input: FmuInput,
        /// Also a heater power input per thruster (a constant-power drive) instead of the
        /// scenario's heater drive.
        #[arg(long)]
        heater_input: bool,
    },
    /// Print a built-in scenario in full (every field), as a starting point to edit.
    #[command(after_help = SCENARIO_AFTER_HELP)]
    Scenario {
        /// Which scenario: `paper` (the paper's Section V) or another of the shipped files.
        #[arg(value_parser = clap::builder::PossibleValuesParser::new(builtin::names()))]
        name: String,
    },
}

const FMU_AFTER_HELP: &str = "\
The FMU's valves are its inputs' from t = 0: the scenario's commands that drive them
(attitude, torque, thrust, duty, on_time) are left out; heater and fault commands stay. A
communication step must be a whole number of PWM periods (valve.pwm_frequency_hz); another
is refused with an error status and a message. Variables, units and the rest: docs/model.md
section 16. The binary is the vlm-fmu library beside this program, or VLM_FMU_BINARY.";

/// `vlm run --log-encoding`, `vlm layout --log-encoding`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LogEncodingArg {
    Protobuf,
    Json,
}

/// `vlm run --log-precision`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum LogPrecisionArg {
    Auto,
    Single,
    Double,
}

impl LogPrecisionArg {
    fn choice(self) -> run_log::PrecisionChoice {
        match self {
            Self::Auto => run_log::PrecisionChoice::Auto,
            Self::Single => run_log::PrecisionChoice::Single,
            Self::Double => run_log::PrecisionChoice::Double,
        }
    }
}

/// `vlm fmu --input`.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum FmuInput {
    Duty,
    OnTime,
    Thrust,
}

const CHARACTERIZE_AFTER_HELP: &str = "\
Every run starts from the scenario's initial channel state (valve shut, chamber dry and
evacuated, chip at initial.chip_temperature_k) at a constant tank pressure. Definitions:
docs/model.md section 13. Tables: datasheet.json (everything, with the build-up and tail-off
traces), summary.csv, pulses.csv, duty.csv, step.csv. Plots (--plots): impulse_bit.png,
duty.png, isp.png, build_up.png, tail_off.png.

Exit codes: 0 success, 1 a run failed or a file could not be written, 2 bad input or usage.";

#[derive(Debug, clap::Args)]
struct CharacterizeArgs {
    /// Scenario file (JSON); without it, the built-in paper scenario.
    #[arg(value_name = "FILE")]
    file: Option<PathBuf>,
    /// Directory of the tables [default: out/<scenario name>-datasheet].
    #[arg(short, long, value_name = "DIR")]
    output: Option<PathBuf>,
    /// Also draw the PNG plots into DIR.
    #[arg(long, value_name = "DIR")]
    plots: Option<PathBuf>,
    /// Print the whole datasheet as JSON on stdout instead of the summary.
    #[arg(long)]
    json: bool,
    /// Which thruster of the scenario (index into `thrusters`).
    #[arg(long, default_value_t = 0, value_name = "N")]
    thruster: usize,
    /// A tank pressure, Pa (repeat for several) [default: the tank's initial pressure, with
    /// half and with 90 % of its propellant used].
    #[arg(long = "tank-pressure", value_name = "PA")]
    tank_pressures: Vec<f64>,
    /// A reduced grid: 7 on-times (0.1-100 ms) and 6 duties, for a quick look.
    #[arg(long)]
    quick: bool,
}

const SCENARIO_AFTER_HELP: &str = "\
The built-in scenarios are the repository's scenarios/*.json, compiled into vlm: `paper` is the
paper's Section V scenario (Table III; thrust steps, then attitude slews, 600 s), the others are
described in their `name` and the README. `vlm scenario NAME > my.json` writes one to edit.";

#[derive(Debug, clap::Args)]
#[allow(clippy::struct_excessive_bools, reason = "command-line flags")]
struct RunArgs {
    /// Scenario file (JSON); without it, the built-in paper scenario.
    #[arg(value_name = "FILE")]
    file: Option<PathBuf>,
    /// Log path [default: out/<scenario name>.mcap].
    #[arg(short, long, value_name = "OUT.mcap")]
    output: Option<PathBuf>,
    /// Write no log.
    #[arg(long, conflicts_with = "output")]
    no_log: bool,
    /// Rate of the state topics, Hz: sets the scenario's recorder.rate_hz (rounded to a
    /// whole number of PWM periods; at most the PWM frequency, 200 Hz) [default: the
    /// scenario's, 100 Hz].
    #[arg(long, value_name = "HZ", allow_negative_numbers = true)]
    log_rate: Option<f64>,
    /// Log the valves at PWM resolution: every period start and every PWM edge (the other
    /// topics stay at --log-rate).
    #[arg(long)]
    pwm_detail: bool,
    /// The log's message encoding: protobuf (one /state message a sample with every part,
    /// thruster and valve; Foxglove's own schemas for /tf and /log) or JSON (a topic per part
    /// and thruster, with JSON Schemas, as vlm wrote before protobuf became the default).
    #[arg(long, value_enum, default_value = "protobuf", value_name = "ENCODING")]
    log_encoding: LogEncodingArg,
    /// The protobuf log's numbers: single (float) or double; auto: single when the
    /// integrator is adaptive with rtol >= 16 * 2^-24 = 9.5e-7 (the paper's 1e-6), double
    /// otherwise.
    #[arg(long, value_enum, default_value = "auto", value_name = "PRECISION")]
    log_precision: LogPrecisionArg,
    /// Fast stepping: sets the scenario's integrator.stepping to "fast" (periods taken from
    /// a fitted model of each channel's PWM period map where it holds, docs/model.md §10c;
    /// several times faster, within 1e-4 of the total impulse of exact stepping).
    #[arg(long)]
    fast: bool,
    /// Print the summary as one JSON object (the core's run summary) instead of the table.
    #[arg(long)]
    json: bool,
    /// No progress bar and no notes on stderr (errors are still printed).
    #[arg(short, long)]
    quiet: bool,
}

fn check(files: &[PathBuf]) -> Result<(), CliError> {
    let mut first_error = None;
    for f in files {
        let checked = input::load(Some(f)).and_then(|l| {
            let checked = CheckedScenario::new(l.scenario).map_err(|e| InputError::scenario(&l.source, e))?;
            Ok((l.source, checked))
        });
        match checked {
            Ok((source, checked)) => {
                let scenario = checked.scenario();
                run::print_stdout(&format!(
                    "{}: ok (scenario '{}', {} s, {} commands)\n",
                    source,
                    scenario.name,
                    scenario.duration_s,
                    scenario.commands.len()
                ));
                for w in checked.warnings() {
                    run::print_stderr(&format!("warning: {source}: {w}"));
                }
            }
            Err(e) => {
                run::print_stderr(&format!("error: {e}"));
                first_error.get_or_insert(e);
            }
        }
    }
    first_error.map_or(Ok(()), |e| Err(CliError::Input(e)))
}

/// `vlm layout`: the Foxglove layout of the scenario's log, to stdout or `output`.
fn layout(
    file: Option<&std::path::Path>,
    output: Option<&std::path::Path>,
    encoding: LogEncodingArg,
) -> Result<(), CliError> {
    let loaded = input::load(file)?;
    let value = messages::layout::layout(loaded.scenario.thrusters.len(), encoding == LogEncodingArg::Json);
    let text = format!("{}\n", serde_json::to_string_pretty(&value).unwrap_or_default());
    match output {
        None => {
            run::print_stdout(&text);
            Ok(())
        }
        Some(path) => std::fs::write(path, text).map_err(|e| {
            CliError::from(InputError::Output {
                path: path.to_owned(),
                reason: format!("cannot write the layout: {e}"),
            })
        }),
    }
}

/// Runs the command; `Err` carries the exit code, its message already printed.
fn dispatch(cli: Cli) -> u8 {
    let result = match cli.command {
        Command::Run(a)
            if a.log_encoding == LogEncodingArg::Json && a.log_precision != LogPrecisionArg::Auto =>
        {
            Err(CliError::from(InputError::Flag {
                flag: "--log-precision",
                value: format!("{:?}", a.log_precision).to_lowercase(),
                allowed: "auto with --log-encoding json (the JSON log keeps 12 significant digits)"
                    .to_owned(),
            }))
        }
        Command::Run(a) => run::run(&RunOptions {
            file: a.file,
            output: a.output,
            no_log: a.no_log,
            log_rate_hz: a.log_rate,
            pwm_detail: a.pwm_detail,
            log_json: a.log_encoding == LogEncodingArg::Json,
            log_precision: a.log_precision.choice(),
            fast: a.fast,
            json: a.json,
            quiet: a.quiet,
        }),
        Command::Check { files } => match check(&files) {
            // Each bad file was reported as it was checked.
            Err(e) => return e.exit_code(),
            Ok(()) => Ok(()),
        },
        Command::Characterize(a) => characterize::run(&characterize::CharacterizeOptions {
            file: a.file,
            output: a.output,
            plots: a.plots,
            json: a.json,
            thruster: a.thruster,
            tank_pressures_pa: a.tank_pressures,
            quick: a.quick,
        }),
        Command::Schema => {
            let text = serde_json::to_string_pretty(&Scenario::json_schema())
                .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
            run::print_stdout(&format!("{text}\n"));
            Ok(())
        }
        Command::Fmu { file, output, input, heater_input } => fmu::run(&fmu::FmuOptions {
            file,
            output,
            input: match input {
                FmuInput::Duty => vlm_fmu::variables::InputLevel::Duty,
                FmuInput::OnTime => vlm_fmu::variables::InputLevel::OnTime,
                FmuInput::Thrust => vlm_fmu::variables::InputLevel::Thrust,
            },
            heater_input,
        }),
        Command::Layout { file, output, log_encoding } => {
            layout(file.as_deref(), output.as_deref(), log_encoding)
        }
        Command::Scenario { name } => {
            // clap admits only the built-in names; each parses (vlm-core's tests).
            let text = builtin::text(&name).unwrap_or_default();
            input::parse(&format!("<built-in scenario {name}>"), text)
                .map(|scenario| {
                    run::print_stdout(&format!("{}\n", scenario.to_json()));
                })
                .map_err(CliError::Input)
        }
    };
    match result {
        Ok(()) => EXIT_OK,
        Err(e) => {
            run::print_stderr(&format!("error: {e}"));
            e.exit_code()
        }
    }
}

/// The `vlm` command with the arguments `args` (the first is the program's name, as in
/// `std::env::args_os`): parses them, runs the subcommand, prints its output and returns the
/// exit code (the table in [`error`]). Installs a panic hook that prints a panic as one
/// line; a panic is caught and returned as exit code 1.
pub fn main<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() { EXIT_USAGE } else { EXIT_OK };
        }
    };
    // No panic reaches the user as a backtrace: one line, exit code 1.
    panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| (*s).to_owned())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown cause".to_owned());
        let at = info.location().map(|l| format!(" at {}:{}", l.file(), l.line())).unwrap_or_default();
        run::print_stderr(&format!("error: internal error{at}: {msg} (a bug in vlm: please report it)"));
    }));
    panic::catch_unwind(panic::AssertUnwindSafe(|| dispatch(cli))).unwrap_or(EXIT_FAILED)
}
