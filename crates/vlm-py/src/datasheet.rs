//! `vlm._vlm.characterize`: the thruster datasheet ([`vlm_core::characterize`]) as a JSON
//! document, which `vlm.datasheet` turns into numpy tables.

use pyo3::prelude::*;
use vlm_core::characterize::{self, CharacterizeError, DatasheetOptions};

use crate::errors::RunError;
use crate::scenario::PyScenario;

/// The datasheet of thruster `thruster` of `scenario` as JSON (the document `vlm
/// characterize --json` prints). `None` grids take the full datasheet's
/// (`DatasheetOptions::full`); the GIL is released while it computes.
#[pyfunction]
#[pyo3(signature = (scenario, thruster = 0, tank_pressures_pa = None, on_times_s = None, duties = None, rtol = None))]
pub fn characterize_json(
    py: Python<'_>,
    scenario: &Bound<'_, PyScenario>,
    thruster: usize,
    tank_pressures_pa: Option<Vec<f64>>,
    on_times_s: Option<Vec<f64>>,
    duties: Option<Vec<f64>>,
    rtol: Option<f64>,
) -> PyResult<String> {
    let sc = scenario.get().inner.clone();
    let mut o = DatasheetOptions::full();
    o.thruster = thruster;
    if let Some(p) = tank_pressures_pa {
        o.tank_pressures_pa = p;
    }
    if let Some(t) = on_times_s {
        o.on_times_s = t;
    }
    if let Some(d) = duties {
        o.duties = d;
    }
    if let Some(r) = rtol {
        o.rtol = r;
    }
    let result = py.detach(move || characterize::characterize(&sc, &o));
    let sheet = result.map_err(|e| match e {
        CharacterizeError::Parameter(p) => RunError::from(p),
        other => RunError::simulation(other.to_string()),
    })?;
    serde_json::to_string(&sheet).map_err(|e| RunError::simulation(e.to_string()).into())
}
