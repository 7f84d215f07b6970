//! The `vlm` command inside the extension module, for the Python package's `vlm` console
//! script (`python/vlm/_cli.py`): a wheel carries one native library, and this way it
//! carries the command too, built from the same `vlm-cli` code as the `vlm` binary.

use std::ffi::OsString;

use pyo3::prelude::*;

/// Runs the `vlm` command with `argv` (`argv[0]` is the program's name) with the GIL released
/// and returns its exit code. It prints to the process's stdout and stderr, installs the
/// command's panic hook and, during a run, its SIGINT handler: it is meant to be the whole
/// process (the console script), not a call from a running Python program.
#[pyfunction]
#[allow(clippy::needless_pass_by_value)] // pyo3 extracts an owned list
pub fn _cli_main(py: Python<'_>, argv: Vec<OsString>) -> u8 {
    py.detach(move || vlm_cli::main(argv))
}
