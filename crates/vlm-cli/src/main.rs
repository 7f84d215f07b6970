//! The `vlm` binary: [`vlm_cli::main`] with the process's arguments.

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(vlm_cli::main(std::env::args_os()))
}
