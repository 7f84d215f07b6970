//! Reading scenario files and checking the output path, before any simulation work.

use std::fs::{self, File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};

use vlm_core::scenario::Scenario;

use crate::error::InputError;

/// Display name of the built-in paper scenario in messages and logs.
pub const BUILT_IN: &str = "<built-in paper scenario>";

/// A scenario and where it came from.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The scenario, defaults filled in, validated.
    pub scenario: Scenario,
    /// The file as given on the command line, or [`BUILT_IN`].
    pub source: String,
}

/// Loads and validates `path`, or the built-in paper scenario without a path.
///
/// # Errors
///
/// A missing or unreadable file, a directory, bad JSON, a wrong type, an unknown field, a
/// value out of range: each names the file and, where known, the field path.
pub fn load(path: Option<&Path>) -> Result<Loaded, InputError> {
    let Some(path) = path else {
        return Ok(Loaded { scenario: Scenario::paper(), source: BUILT_IN.to_owned() });
    };
    if path.is_dir() {
        return Err(InputError::Directory { path: path.to_owned() });
    }
    let text =
        fs::read_to_string(path).map_err(|source| InputError::Read { path: path.to_owned(), source })?;
    let source = path.display().to_string();
    let scenario = parse(&source, &text)?;
    Ok(Loaded { scenario, source })
}

/// Parses a scenario document (missing fields take the paper's values) and validates it
/// ([`Scenario::from_json`]), naming `source` in the error.
///
/// # Errors
///
/// [`InputError::Scenario`]: the core's error, wrapped with `source`.
pub fn parse(source: &str, text: &str) -> Result<Scenario, InputError> {
    Scenario::from_json(text).map_err(|e| InputError::scenario(source, e))
}

/// Where a run's log goes: written to `temp`, renamed to `out` after a complete run, or
/// to `partial` after a failed or interrupted one.
#[derive(Debug, Clone)]
pub struct OutputPlan {
    /// The requested output path.
    pub out: PathBuf,
    /// Beside `out`: `.<name>.<pid>.tmp`.
    pub temp: PathBuf,
    /// Beside `out`: `<stem>.partial.mcap`.
    pub partial: PathBuf,
}

/// The default log path without `-o`: `out/<scenario name>.mcap` (name characters other
/// than letters, digits, `-`, `_` and `.` become `_`).
pub fn default_output(scenario_name: &str) -> PathBuf {
    let mut name: String = scenario_name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') { c } else { '_' })
        .collect();
    if name.is_empty() || name.starts_with('.') {
        name.insert_str(0, "scenario");
    }
    Path::new("out").join(format!("{name}.mcap"))
}

/// Checks that `out` can be written and creates the temporary file beside it.
/// `create_parent`: create a missing parent directory (the default `out/`).
///
/// # Errors
///
/// [`InputError::Output`]: `out` is a directory, its directory is missing or not a
/// directory, or the temporary file cannot be created there.
pub fn prepare_output(out: &Path, create_parent: bool) -> Result<(OutputPlan, File), InputError> {
    let err = |reason: String| InputError::Output { path: out.to_owned(), reason };
    if out.is_dir() {
        return Err(err("is a directory".to_owned()));
    }
    let Some(file_name) = out.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return Err(err("names no file".to_owned()));
    };
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    };
    if create_parent && !parent.exists() {
        fs::create_dir_all(&parent)
            .map_err(|e| err(format!("cannot create directory {}: {e}", parent.display())))?;
    }
    if !parent.exists() {
        return Err(err(format!("directory {} does not exist", parent.display())));
    }
    if !parent.is_dir() {
        return Err(err(format!("{} is not a directory", parent.display())));
    }
    let temp = parent.join(format!(".{file_name}.{}.tmp", std::process::id()));
    let stem = file_name.strip_suffix(".mcap").unwrap_or(&file_name);
    let partial = parent.join(format!("{stem}.partial.mcap"));
    let file = OpenOptions::new()
        .write(true)
        .read(true)
        .create(true)
        .truncate(true)
        .open(&temp)
        .map_err(|e| err(describe_io(&e, &parent)))?;
    Ok((OutputPlan { out: out.to_owned(), temp, partial }, file))
}

fn describe_io(e: &io::Error, dir: &Path) -> String {
    match e.kind() {
        io::ErrorKind::PermissionDenied => format!("no permission to write in {}", dir.display()),
        _ => format!("cannot create a file in {}: {e}", dir.display()),
    }
}
