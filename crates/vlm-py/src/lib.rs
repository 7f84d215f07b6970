//! Python bindings of `vlm-core`: the extension module `vlm._vlm`.
//!
//! A thin adapter (STYLE.md): each function converts its Python arguments to owned Rust
//! values, releases the GIL (`py.detach`) while `vlm-core` computes, and converts the
//! result back. The public package `vlm` (`python/vlm`) re-exports from here; the type
//! stubs live in `python/vlm/_vlm/` and are checked by `mypy.stubtest` (`make test`).
//!
//! Module layout:
//! - `vlm._vlm`: `__version__`, the exception tree `VlmError(Exception)`,
//!   `ScenarioError(VlmError)`, `SimulationError(VlmError)` ([`errors`]); `Scenario` and its
//!   dotted-path overrides ([`scenario`]); `simulate` and `Run` ([`run`], with the signal
//!   naming of [`flatten`]); `Simulation`, a run its caller steps ([`stepping`]); `sweep` ([`sweep`], on rayon); `ChannelModel` ([`channel`]);
//!   `PeriodMap` and `attitude_matrices` ([`period_map`], for `vlm.linearize`); `_cli_main`,
//!   the `vlm` command for the console script ([`cli`]).
//!   Long runs go through [`interrupt`], which keeps Ctrl-C working with the GIL released.
//! - `vlm._vlm.saturation`: the Antoine equation (11) and its linearisation (12)-(14),
//!   (20)-(22), vectorised over numpy float64 arrays ([`saturation`]).

mod channel;
mod cli;
mod datasheet;
mod energy;
mod errors;
mod flatten;
mod interrupt;
mod json;
mod period_map;
mod run;
mod saturation;
mod scenario;
mod stepping;
mod sweep;

use pyo3::prelude::*;
use pyo3::types::PyModule;

pub use errors::{ScenarioError, SimulationError, VlmError};

/// The extension module `vlm._vlm`.
#[pymodule]
fn _vlm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("VlmError", py.get_type::<VlmError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    errors::add_attributes(py)?;
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<run::PyRun>()?;
    m.add_class::<stepping::PySimulation>()?;
    m.add_class::<channel::PyChannelModel>()?;
    m.add_class::<period_map::PyPeriodMap>()?;
    m.add_function(wrap_pyfunction!(run::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(energy::required_heater_power, m)?)?;
    m.add_function(wrap_pyfunction!(energy::nozzle, m)?)?;
    m.add_function(wrap_pyfunction!(period_map::attitude_matrices, m)?)?;
    m.add_function(wrap_pyfunction!(datasheet::characterize_json, m)?)?;
    m.add_function(wrap_pyfunction!(cli::_cli_main, m)?)?;
    m.add_function(wrap_pyfunction!(run::_sample_parts, m)?)?;

    // The full dotted name makes `__name__` right, and `add_submodule` binds it as
    // `saturation`. A submodule of an extension module is no package: registering it in
    // `sys.modules` is what lets `import vlm._vlm.saturation` (and the stubs) find it.
    let sat = PyModule::new(py, "vlm._vlm.saturation")?;
    // `setattr`, not `add`: `add` would also list `__doc__` in `__all__`.
    sat.setattr("__doc__", "Saturated water vapour: the Antoine equation (11) and its linearisation.")?;
    sat.add_function(wrap_pyfunction!(saturation::antoine_temperature, &sat)?)?;
    sat.add_function(wrap_pyfunction!(saturation::linearize, &sat)?)?;
    m.add_submodule(&sat)?;
    py.import("sys")?.getattr("modules")?.set_item("vlm._vlm.saturation", &sat)?;
    Ok(())
}
