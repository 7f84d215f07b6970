//! The CLI's errors and the exit code each maps to.
//!
//! | code | meaning |
//! |---|---|
//! | 0 | success |
//! | 1 | the simulation failed (numerical failure), or the log could not be written mid-run |
//! | 2 | bad input or usage: a scenario file, a flag or the output path (nothing was run) |
//! | 130 | interrupted by Ctrl-C (SIGINT); the log of what was simulated is kept |

use std::io;
use std::path::PathBuf;

use thiserror::Error;
use vlm_core::scenario::ScenarioError;

/// Exit code: success.
pub const EXIT_OK: u8 = 0;
/// Exit code: the simulation failed.
pub const EXIT_FAILED: u8 = 1;
/// Exit code: bad input or usage.
pub const EXIT_USAGE: u8 = 2;
/// Exit code: interrupted by SIGINT (128 + 2, the shell convention).
pub const EXIT_INTERRUPTED: u8 = 130;

/// A scenario file, flag or output path that cannot be used. Every message names the file
/// (or flag), the field path, the value and what is allowed, as far as they are known.
#[derive(Debug, Error)]
pub enum InputError {
    /// The file cannot be read (missing, no permission, not UTF-8).
    #[error("{}: cannot read the scenario file: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: io::Error,
    },
    /// The path names a directory.
    #[error("{}: is a directory, not a scenario file", path.display())]
    Directory {
        /// The path.
        path: PathBuf,
    },
    /// The scenario in `file` is not valid: the core's [`ScenarioError`], wrapped with the
    /// file (bad JSON syntax, a wrong type, an unknown field, an array for an object, a
    /// renamed field, a value out of range). The message puts the file first, then the
    /// line and column where the JSON has them, the field path, the value and what is
    /// allowed.
    #[error("{}", scenario_message(file, source))]
    Scenario {
        /// The file (or the built-in scenario's name).
        file: String,
        /// What is wrong with it.
        source: ScenarioError,
    },
    /// A command-line value out of range.
    #[error("{flag} = {value}: must be {allowed}")]
    Flag {
        /// The flag, e.g. `--log-rate`.
        flag: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// The output path cannot be written.
    #[error("{}: cannot write the log: {reason}", path.display())]
    Output {
        /// The output path.
        path: PathBuf,
        /// Why.
        reason: String,
    },
}

impl InputError {
    /// A scenario error found in `file`.
    pub fn scenario(file: &str, source: impl Into<ScenarioError>) -> Self {
        Self::Scenario { file: file.to_owned(), source: source.into() }
    }
}

/// The CLI's wording of a scenario error: the file leads, as a compiler's `file:line:col:`.
fn scenario_message(file: &str, e: &ScenarioError) -> String {
    match e {
        ScenarioError::Json { line, column, field, message } => {
            let field = if field.is_empty() || field == "." { String::new() } else { format!("{field}: ") };
            format!("{file}:{line}:{column}: {field}{message}")
        }
        ScenarioError::Shape { field, found } => {
            let field = if field.is_empty() { "(top level)" } else { field.as_str() };
            format!("{file}: {field}: expected a JSON object with named fields, found {found}")
        }
        ScenarioError::Renamed { .. } | ScenarioError::Parameter(_) => format!("{file}: {e}"),
    }
}

/// Anything that ends a command with a non-zero exit code.
#[derive(Debug, Error)]
pub enum CliError {
    /// Bad input or usage (exit code 2).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The simulation failed (exit code 1).
    #[error("{message}")]
    Simulation {
        /// The core's message (names the simulated time and the state component).
        message: String,
    },
    /// Writing the log failed during or after the run (exit code 1).
    #[error("{}: writing the log failed: {reason}", path.display())]
    Log {
        /// The file being written.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Stopped by SIGINT (exit code 130).
    #[error("interrupted at t = {time_s} s")]
    Interrupted {
        /// Simulated time reached, s.
        time_s: f64,
    },
}

impl CliError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Input(_) => EXIT_USAGE,
            Self::Simulation { .. } | Self::Log { .. } => EXIT_FAILED,
            Self::Interrupted { .. } => EXIT_INTERRUPTED,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vlm_core::validate::ParameterError;

    #[test]
    fn a_scenario_error_is_wrapped_with_its_file_not_restated() {
        let core = ScenarioError::Parameter(ParameterError::new("valve.turns", -3, "> 0"));
        let e = InputError::scenario("my.json", core.clone());
        assert_eq!(e.to_string(), "my.json: valve.turns = -3: must be > 0");
        let source = std::error::Error::source(&e).and_then(|s| s.downcast_ref::<ScenarioError>());
        assert_eq!(source, Some(&core));
        let json =
            ScenarioError::Json { line: 3, column: 7, field: "tank".into(), message: "unknown field".into() };
        assert_eq!(InputError::scenario("a.json", json).to_string(), "a.json:3:7: tank: unknown field");
    }
}
