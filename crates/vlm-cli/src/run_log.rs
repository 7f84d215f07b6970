//! The log of one run, from its start to its file: the one home of what `vlm run` and a
//! stepped run from Python (`vlm.Simulation(..., log=...)`) both write.
//!
//! The log is written to a temporary file beside OUT (`.<name>.<pid>.tmp`) and renamed:
//! - to OUT after a complete run (replacing an existing OUT);
//! - to `<OUT stem>.partial.mcap` after a numerical failure, an interruption or a run its
//!   caller stopped before the end: a finished, valid log of what was simulated, ending with
//!   an error (or warning) event on `/log`. OUT itself is left as it was, so it only ever
//!   holds a complete run;
//! - not at all if the process is killed (SIGKILL, an abort): the temporary file stays,
//!   without summary section or footer, and a streaming reader recovers it up to its last
//!   complete chunk, since every chunk is flushed to the file as it completes
//!   ([`crate::mcap_log`]).

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use mcap::McapError;
use vlm_core::scenario::{IntegratorParams, Method, Scenario};
use vlm_core::system::{RunSummary, Sample};

use crate::error::CliError;
use crate::input::{self, OutputPlan};
pub use crate::mcap_log::Encoding;
use crate::mcap_log::{self, LogStart, McapLog};
use crate::messages::Level;
pub use crate::messages::protobuf::Precision;

/// Relative mass-balance error above which the end of the log carries a warning.
const MASS_BALANCE_WARNING: f64 = 1e-6;

/// Nanoseconds of simulated time `t` (s), as the core computes `Sample::time_ns`.
pub(crate) fn ns(time_s: f64) -> u64 {
    (time_s.max(0.0) * 1e9).round() as u64
}

/// How a run ended.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// It reached its duration.
    Completed,
    /// A numerical failure at `time_s`.
    Failed {
        /// When, s.
        time_s: f64,
        /// The error.
        message: String,
    },
    /// Ctrl-C at `time_s`.
    Interrupted {
        /// When, s.
        time_s: f64,
    },
    /// Its caller stopped it at `time_s`, before the end (a stepped run closed early).
    Stopped {
        /// When, s.
        time_s: f64,
    },
    /// Writing the log failed.
    LogFailed(String),
}

impl Outcome {
    /// The `status` of the summary metadata.
    pub fn status(&self) -> &'static str {
        match self {
            Self::Completed => "completed",
            Self::Failed { .. } => "failed",
            Self::Interrupted { .. } => "interrupted",
            Self::Stopped { .. } => "stopped",
            Self::LogFailed(_) => "log write failed",
        }
    }
}

/// Removes the temporary log on drop unless disarmed (an error or a panic on the way).
struct TempFile {
    path: PathBuf,
    armed: bool,
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if self.armed {
            let _ = fs::remove_file(&self.path);
        }
    }
}

/// What the front end says about the run in the `vlm.run` metadata and the first events.
#[derive(Debug, Clone)]
pub struct LogSettings<'a> {
    /// The scenario file as given, or the built-in scenario's name.
    pub source: &'a str,
    /// The rate of the state topics, Hz.
    pub state_rate_hz: f64,
    /// The valves are logged at every PWM period start and edge too (`--pwm-detail`),
    /// else at the state rate.
    pub valve_detail: bool,
    /// Notes shown before the run, logged as warnings at t = 0.
    pub warnings: &'a [String],
    /// The message encoding ([`encoding`] resolves the user's choice).
    pub encoding: Encoding,
}

/// The user's choice of the log's number precision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PrecisionChoice {
    /// [`auto_precision`] of the scenario's integrator.
    #[default]
    Auto,
    /// `float`.
    Single,
    /// `double`.
    Double,
}

/// The smallest relative tolerance of an adaptive integrator whose results the log keeps
/// as `float`: 16 unit roundoffs of IEEE single (16 * 2^-24 = 9.5e-7), so that rounding to
/// `float` moves a value by at most 1/16 of the error the integrator admits per step. The
/// paper's `rtol` = 1e-6 is just above it.
pub const SINGLE_PRECISION_MIN_RTOL: f64 = 16.0 / (1u32 << 24) as f64;

/// The precision a log of `integrator`'s results needs: `float` for an adaptive method at
/// `rtol` >= [`SINGLE_PRECISION_MIN_RTOL`] (its results carry no more digits than a float
/// holds), `double` for a tighter tolerance or the fixed-step method (which states no
/// tolerance).
pub fn auto_precision(integrator: &IntegratorParams) -> Precision {
    let adaptive = integrator.method != Method::Rk4;
    if adaptive && integrator.rtol >= SINGLE_PRECISION_MIN_RTOL {
        Precision::Single
    } else {
        Precision::Double
    }
}

/// The encoding of a log of `scenario`: JSON (`json`) or protobuf in the chosen precision.
pub fn encoding(json: bool, precision: PrecisionChoice, scenario: &Scenario) -> Encoding {
    match (json, precision) {
        (true, _) => Encoding::Json,
        (false, PrecisionChoice::Auto) => Encoding::Protobuf(auto_precision(&scenario.integrator)),
        (false, PrecisionChoice::Single) => Encoding::Protobuf(Precision::Single),
        (false, PrecisionChoice::Double) => Encoding::Protobuf(Precision::Double),
    }
}

/// A log being written (module docs).
pub struct RunLog {
    plan: OutputPlan,
    log: McapLog,
    temp: TempFile,
}

impl RunLog {
    /// Checks `out` (creating a missing parent directory with `create_parent`), creates the
    /// temporary file beside it and starts the log: `vlm.run` metadata, the scenario
    /// attachment, the schemas and channels, the first `/log` events.
    ///
    /// # Errors
    ///
    /// [`CliError::Input`] for an output path that cannot be written, [`CliError::Log`] for
    /// an I/O error.
    pub fn start(
        out: &Path,
        create_parent: bool,
        scenario: &Scenario,
        settings: &LogSettings<'_>,
    ) -> Result<Self, CliError> {
        let (plan, file) = input::prepare_output(out, create_parent)?;
        let temp = TempFile { path: plan.temp.clone(), armed: true };
        let log = open_log(file, &plan.temp, scenario, settings)?;
        Ok(Self { plan, log, temp })
    }

    /// The log itself, for a writer on another thread.
    pub(crate) fn mcap(&mut self) -> &mut McapLog {
        &mut self.log
    }

    /// The file being written until [`Self::finish`] renames it.
    pub fn temporary_path(&self) -> &Path {
        &self.plan.temp
    }

    /// Writes every topic of one sample.
    ///
    /// # Errors
    ///
    /// [`CliError::Log`] for an I/O error.
    pub fn sample(&mut self, s: &Sample) -> Result<(), CliError> {
        self.log.write_sample(s, true).map_err(|e| self.error(&e))
    }

    /// Writes a scenario event (a command taking effect) on `/log`.
    ///
    /// # Errors
    ///
    /// [`CliError::Log`] for an I/O error.
    pub fn event(&mut self, time_s: f64, message: &str) -> Result<(), CliError> {
        self.log.log(ns(time_s), Level::Info, "scenario", message).map_err(|e| self.error(&e))
    }

    fn error(&self, e: &McapError) -> CliError {
        CliError::Log { path: self.plan.temp.clone(), reason: mcap_log::describe(e) }
    }

    /// Writes the closing event and the summary, finishes the log and renames it: to OUT
    /// after a complete run, to the partial name otherwise. Returns the note for the user.
    ///
    /// # Errors
    ///
    /// [`CliError::Log`]: an I/O error, or `outcome` is [`Outcome::LogFailed`] (the
    /// temporary file is removed).
    pub fn finish(mut self, summary: &RunSummary, outcome: &Outcome) -> Result<String, CliError> {
        let plan = self.plan.clone();
        let note = finish_log(&plan, self.log, summary, outcome)?;
        self.temp.armed = false;
        Ok(note)
    }
}

/// Days since 1970-01-01 to a civil date (H. Hinnant's `civil_from_days`).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d)
}

/// RFC 3339 UTC time of `t`, to the millisecond.
fn utc(t: SystemTime) -> String {
    let d = t.duration_since(UNIX_EPOCH).unwrap_or_default();
    let secs = i64::try_from(d.as_secs()).unwrap_or(i64::MAX);
    let (y, m, day) = civil_from_days(secs.div_euclid(86_400));
    let sod = secs.rem_euclid(86_400);
    format!(
        "{y:04}-{m:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        sod / 3600,
        (sod / 60) % 60,
        sod % 60,
        d.subsec_millis()
    )
}

fn unix_ns(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH).map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// The run summary as metadata: each top-level field as its JSON text (strings bare).
fn summary_metadata(summary: &RunSummary, outcome: &Outcome, end: SystemTime) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    if let Ok(serde_json::Value::Object(fields)) = serde_json::to_value(summary) {
        for (k, v) in fields {
            let text = match v {
                serde_json::Value::String(s) => s,
                other => other.to_string(),
            };
            m.insert(k, text);
        }
    }
    m.insert("status".to_owned(), outcome.status().to_owned());
    match outcome {
        Outcome::Failed { message, .. } | Outcome::LogFailed(message) => {
            m.insert("error".to_owned(), message.clone());
        }
        Outcome::Interrupted { time_s } => {
            m.insert("error".to_owned(), format!("interrupted by SIGINT at t = {time_s} s"));
        }
        Outcome::Stopped { time_s } => {
            m.insert("error".to_owned(), format!("stopped by its caller at t = {time_s} s"));
        }
        Outcome::Completed => {}
    }
    m.insert("end_time_utc".to_owned(), utc(end));
    m
}

/// Starts the log: `vlm.run` metadata, the scenario attachment, the first `/log` events.
fn open_log(
    file: fs::File,
    temp: &Path,
    scenario: &Scenario,
    settings: &LogSettings<'_>,
) -> Result<McapLog, CliError> {
    let log_err = |e: &McapError| CliError::Log { path: temp.to_owned(), reason: mcap_log::describe(e) };
    let start_wall = SystemTime::now();
    let mut metadata = BTreeMap::new();
    for (k, v) in [
        ("software", "vlm".to_owned()),
        ("version", env!("CARGO_PKG_VERSION").to_owned()),
        ("mcap_library", mcap::LIBRARY_IDENTIFIER.to_owned()),
        ("start_time_utc", utc(start_wall)),
        ("start_time_unix_ns", unix_ns(start_wall).to_string()),
        ("scenario_name", scenario.name.clone()),
        ("scenario_source", settings.source.to_owned()),
        ("command_line", std::env::args().collect::<Vec<_>>().join(" ")),
        ("state_rate_hz", settings.state_rate_hz.to_string()),
        (
            "valve_rate",
            if settings.valve_detail { "every PWM period and edge" } else { "the state rate" }.to_owned(),
        ),
        ("time_base", "log_time = publish_time = simulated time in ns from 0".to_owned()),
        ("message_encoding", settings.encoding.describe().to_owned()),
    ] {
        metadata.insert(k.to_owned(), v);
    }
    let scenario_json = scenario.to_json();
    let start = LogStart {
        metadata,
        scenario_json: &scenario_json,
        start_unix_ns: unix_ns(start_wall),
        source: settings.source,
        thrusters: scenario
            .thrusters
            .iter()
            .map(|t| {
                let e = t.direction_vector().normalize();
                (t.position_m, [e[0], e[1], e[2]])
            })
            .collect(),
        encoding: settings.encoding,
        valve_detail: settings.valve_detail,
    };
    let mut log = McapLog::create(file, &start).map_err(|e| log_err(&e))?;
    let started = format!(
        "scenario '{}' started: {} s, {} commands, state topics at {} Hz",
        scenario.name,
        scenario.duration_s,
        scenario.commands.len(),
        settings.state_rate_hz
    );
    log.log(0, Level::Info, "vlm", &started).map_err(|e| log_err(&e))?;
    for note in settings.warnings {
        log.log(0, Level::Warning, "vlm", note).map_err(|e| log_err(&e))?;
    }
    Ok(log)
}

fn file_size(path: &Path) -> String {
    fs::metadata(path).map_or_else(|_| "?".to_owned(), |m| format!("{:.1} MB", m.len() as f64 / 1e6))
}

/// Writes the closing event and the summary, finishes the log and renames it: to OUT after
/// a complete run, to the partial name otherwise. Returns the note for stderr.
fn finish_log(
    plan: &OutputPlan,
    mut l: McapLog,
    summary: &RunSummary,
    outcome: &Outcome,
) -> Result<String, CliError> {
    let end_ns = ns(summary.simulated_time_s);
    let closing = match outcome {
        Outcome::Completed => {
            let r = l.log(
                end_ns,
                Level::Info,
                "vlm",
                &format!("run completed at t = {} s", summary.simulated_time_s),
            );
            if summary.mass_balance_relative_error > MASS_BALANCE_WARNING {
                r.and_then(|()| {
                    l.log(
                        end_ns,
                        Level::Warning,
                        "vlm",
                        &format!("mass balance relative error {:e}", summary.mass_balance_relative_error),
                    )
                })
            } else {
                r
            }
        }
        Outcome::Failed { time_s, message } => l.log(ns(*time_s), Level::Error, "vlm", message),
        Outcome::Interrupted { time_s } => {
            l.log(ns(*time_s), Level::Warning, "vlm", &format!("interrupted by SIGINT at t = {time_s} s"))
        }
        Outcome::Stopped { time_s } => l.log(
            ns(*time_s),
            Level::Warning,
            "vlm",
            &format!("stopped by its caller at t = {time_s} s, before the end"),
        ),
        Outcome::LogFailed(reason) => {
            return Err(CliError::Log { path: plan.out.clone(), reason: reason.clone() });
        }
    };
    closing
        .and_then(|()| l.finish(summary_metadata(summary, outcome, SystemTime::now())))
        .map_err(|e| CliError::Log { path: plan.out.clone(), reason: mcap_log::describe(&e) })?;
    let target = if matches!(outcome, Outcome::Completed) { &plan.out } else { &plan.partial };
    fs::rename(&plan.temp, target).map_err(|e| CliError::Log {
        path: target.clone(),
        reason: format!("cannot rename {} to it: {e}", plan.temp.display()),
    })?;
    Ok(if matches!(outcome, Outcome::Completed) {
        format!("log: {} ({})", plan.out.display(), file_size(&plan.out))
    } else {
        let out = if plan.out.exists() { "left as it was" } else { "not written" };
        format!(
            "log of the run up to t = {} s: {} ({}); {} {out}",
            summary.simulated_time_s,
            plan.partial.display(),
            file_size(&plan.partial),
            plan.out.display()
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn utc_formats_known_instants() {
        assert_eq!(utc(UNIX_EPOCH), "1970-01-01T00:00:00.000Z");
        // 2024-02-29T12:34:56.789Z (a leap day).
        let t = UNIX_EPOCH + Duration::from_millis(1_709_210_096_789);
        assert_eq!(utc(t), "2024-02-29T12:34:56.789Z");
    }

    #[test]
    fn the_paper_integrator_logs_floats_and_a_tighter_one_doubles() {
        let paper = IntegratorParams::default();
        assert_eq!(auto_precision(&paper), Precision::Single);
        assert_eq!(auto_precision(&IntegratorParams { rtol: 1e-8, ..paper }), Precision::Double);
        assert_eq!(auto_precision(&IntegratorParams { method: Method::Rk4, ..paper }), Precision::Double);
        // The threshold: 16 unit roundoffs of a float.
        assert_eq!(SINGLE_PRECISION_MIN_RTOL, 16.0 * f64::from(f32::EPSILON) / 2.0);
    }

    #[test]
    fn ns_rounds_like_the_core() {
        assert_eq!(ns(0.005 * 3.0), 15_000_000);
        assert_eq!(ns(600.0), 600_000_000_000);
    }
}
