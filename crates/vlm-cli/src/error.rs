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
use vlm_core::validate::ParameterError;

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
    /// Not a valid scenario document: bad JSON syntax, a wrong type, an unknown field, a
    /// number out of range for f64.
    #[error("{file}:{line}:{column}: {}{message}", field_prefix(field))]
    Json {
        /// The file (or the built-in scenario's name).
        file: String,
        /// Dotted field path where serde stopped (empty at the top level).
        field: String,
        /// Line, 1-based.
        line: usize,
        /// Column, 1-based.
        column: usize,
        /// serde's message, with a hint where one helps.
        message: String,
    },
    /// A JSON array where the scenario has an object (serde would fill it positionally).
    #[error("{file}: {}: expected a JSON object with named fields, found {found}", if field.is_empty() { "(top level)" } else { field })]
    Shape {
        /// The file.
        file: String,
        /// Dotted field path.
        field: String,
        /// What was found.
        found: &'static str,
    },
    /// A field of an older scenario format, with its rewrite.
    #[error("{file}: {field}: {message}")]
    Renamed {
        /// The file.
        file: String,
        /// The old field.
        field: String,
        /// What replaced it and how to rewrite it.
        message: String,
    },
    /// A value out of its range (the core's validation).
    #[error("{file}: {error}")]
    Parameter {
        /// The file (or the built-in scenario's name).
        file: String,
        /// The field, value and allowed range.
        error: ParameterError,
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

fn field_prefix(field: &str) -> String {
    if field.is_empty() || field == "." { String::new() } else { format!("{field}: ") }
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
