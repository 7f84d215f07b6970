//! `vlm.sweep`: many variants of one scenario, in parallel on rayon with the GIL released.
//!
//! Each run is independent and deterministic, and `par_iter().map().collect()` keeps the
//! input order, so the results do not depend on the thread count. A run that fails leaves
//! NaN in its numeric fields and the reason in `error`; the batch never drops a run.

use std::num::NonZeroUsize;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyList, PyString};
use rayon::prelude::*;
use serde_json::Value;
use vlm_core::scenario::{RecorderParams, Scenario};
use vlm_core::system::model::TANK_LIQUID;
use vlm_core::system::simulation::EnergySummary;
use vlm_core::system::{CheckedScenario, RunSummary, Simulation};
use vlm_core::thruster::nozzle::STANDARD_GRAVITY_M_S2;

use crate::errors::RunError;
use crate::interrupt::{self, Cancellable};
use crate::json;
use crate::run::Recording;
use crate::scenario::{self, Override, PyScenario};

/// Names of the window fields, in the order of [`Window::values`].
pub const WINDOW_FIELDS: [&str; 5] = [
    "window.start_s",
    "window.thrust_n",
    "window.specific_impulse_s",
    "window.nozzle_mass_flow_kg_s",
    "window.valve_mass_flow_kg_s",
];

/// Worker threads per available CPU at most (`threads` above it is clamped): the runs are
/// CPU-bound, so more threads than CPUs only add switching; a few per CPU are allowed so that
/// an explicit request on a machine that reports fewer CPUs than it has still runs as asked.
pub const MAX_THREADS_PER_CPU: usize = 4;

/// The CPUs this process may use (`std::thread::available_parallelism`, 1 if unknown).
fn cpus() -> usize {
    std::thread::available_parallelism().map_or(1, NonZeroUsize::get)
}

/// Reads `threads`: `None`, or an int >= 1 (a Python int of any size, or anything with
/// `__index__` such as a numpy integer; values too large for `usize` are clamped later).
///
/// # Errors
///
/// `ValueError` for an int < 1, `TypeError` for a bool or anything without `__index__`.
fn threads_arg(threads: Option<&Bound<'_, PyAny>>) -> PyResult<Option<usize>> {
    let Some(obj) = threads.filter(|t| !t.is_none()) else { return Ok(None) };
    let not_an_int = || {
        PyTypeError::new_err(format!("threads: expected an int >= 1 or None, got {}", json::type_name(obj)))
    };
    if obj.is_instance_of::<PyBool>() || !obj.hasattr("__index__")? {
        return Err(not_an_int());
    }
    let n = obj.call_method0("__index__")?;
    if !n.is_instance_of::<PyInt>() {
        return Err(not_an_int());
    }
    if n.le(0)? {
        let limit = MAX_THREADS_PER_CPU * cpus();
        return Err(PyValueError::new_err(format!(
            "threads = {n}: must be >= 1 (or None for one per CPU); values above {limit} \
             ({MAX_THREADS_PER_CPU} per CPU) or above the number of runs are clamped to them"
        )));
    }
    Ok(Some(n.extract::<usize>().unwrap_or(usize::MAX)))
}

/// The number of worker threads of a sweep of `n_runs` runs: `threads` (default: one per
/// CPU), at most [`MAX_THREADS_PER_CPU`] per CPU and at most one per run, at least 1.
pub fn pool_size(threads: Option<usize>, n_runs: usize) -> usize {
    let cpus = cpus();
    threads.unwrap_or(cpus).min(MAX_THREADS_PER_CPU * cpus).min(n_runs).max(1)
}

/// Running totals at one PWM period boundary (exact: they are integrated states).
#[derive(Debug, Clone, Copy)]
struct Totals {
    time_s: f64,
    impulse_n_s: f64,
    expelled_kg: f64,
    tank_kg: f64,
}

impl Totals {
    fn of(sim: &Simulation) -> Self {
        let y = sim.state();
        Self {
            time_s: sim.time_s(),
            impulse_n_s: sim.model().total_impulse_n_s(y),
            expelled_kg: sim.model().total_expelled_kg(y),
            tank_kg: y[TANK_LIQUID],
        }
    }
}

/// Means over `[start, end]` of every thruster together, from the integrated totals.
fn window_values(start: Option<Totals>, end: Totals) -> [f64; 5] {
    let Some(a) = start else { return [f64::NAN; 5] };
    let dt = end.time_s - a.time_s;
    if dt <= 0.0 {
        return [a.time_s, f64::NAN, f64::NAN, f64::NAN, f64::NAN];
    }
    let impulse = end.impulse_n_s - a.impulse_n_s;
    let expelled = end.expelled_kg - a.expelled_kg;
    let isp = if expelled > 0.0 { impulse / (expelled * STANDARD_GRAVITY_M_S2) } else { f64::NAN };
    [a.time_s, impulse / dt, isp, expelled / dt, (a.tank_kg - end.tank_kg) / dt]
}

/// The recorded signals of one run: the sample times, then one column per requested
/// signal (empty when none were asked for).
type Traces = Vec<Vec<f64>>;

/// One run's outcome: its summary, window means, warnings and recorded signals, or why it
/// failed.
type Outcome = Result<(RunSummary, [f64; 5], String, Traces), RunError>;

/// What a sweep records of each run: the signals (names of `Run.signals`) at a rate.
#[derive(Debug, Clone)]
struct Recorded {
    names: Vec<String>,
    rate_hz: f64,
}

/// One run: the summary, the window means and, with `recorded`, the signals asked for.
fn run_one(
    base: &Value,
    overrides: &[(&Override, &Value)],
    window_start_s: Option<f64>,
    recorded: Option<&Recorded>,
    cancel: &AtomicBool,
) -> Outcome {
    let interrupted =
        || RunError::Interrupted("the sweep was interrupted before this run finished".to_owned());
    if cancel.load(Ordering::Relaxed) {
        return Err(interrupted());
    }
    let mut sc = scenario::apply(base, overrides)?;
    // Without signals nothing is recorded; the summary does not depend on the recorder.
    let rate_hz = recorded.map_or(1e-6, |r| r.rate_hz);
    sc.recorder = RecorderParams { rate_hz, pwm_edges: false, ..sc.recorder };
    let checked = CheckedScenario::new(sc)?;
    let warnings = checked.warnings().iter().map(ToString::to_string).collect::<Vec<_>>().join("; ");
    let mut sim = Simulation::new(&checked)?;
    let sc = checked.scenario();
    let mut recording = match recorded {
        Some(_) => Some(Recording::new(sc)?),
        None => None,
    };
    let start = Instant::now();
    let tol = 1e-9 / sc.valve.pwm_frequency_hz;
    let mut window_start = None;
    loop {
        if let Some(t0) = window_start_s
            && window_start.is_none()
            && sim.time_s() >= t0 - tol
        {
            window_start = Some(Totals::of(&sim));
        }
        if sim.finished() {
            break;
        }
        if cancel.load(Ordering::Relaxed) {
            return Err(interrupted());
        }
        // `step`, not `step_period`: the period that ends the run records its last sample.
        match recording.as_mut() {
            Some(r) => sim.step(&mut r.observer(cancel))?,
            None => sim.step_period(&mut Cancellable { cancel })?,
        }
    }
    let summary = sim.summary(start.elapsed().as_secs_f64());
    let traces = match (recording, recorded) {
        (Some(r), Some(want)) => {
            r.check()?;
            let mut columns = vec![r.times().to_vec()];
            for name in &want.names {
                columns.push(r.column(name).unwrap_or_default());
            }
            columns
        }
        _ => Vec::new(),
    };
    Ok((summary, window_values(window_start, Totals::of(&sim)), warnings, traces))
}

/// The scalar fields of the summary, in the order of its JSON object, and whether each is
/// text.
/// The scalars of the nested `energy` object are `energy.<field>` (NaN for a run without
/// energy accounting); its per-thruster list is not swept. Those of `fast` are
/// `fast.<field>` (NaN for a run with exact stepping; `fast.within_contract` 1 or 0).
fn scalar_fields() -> Vec<(String, bool)> {
    let example = RunSummary {
        energy: Some(EnergySummary::default()),
        fast: Some(vlm_core::system::simulation::FastSummary::default()),
        ..RunSummary::default()
    };
    let mut out = Vec::new();
    if let Ok(Value::Object(map)) = serde_json::to_value(example) {
        for (k, v) in map {
            match v {
                Value::Array(_) => {}
                Value::Object(inner) => {
                    for (ik, iv) in inner {
                        if !iv.is_array() && !iv.is_object() {
                            out.push((format!("{k}.{ik}"), iv.is_string()));
                        }
                    }
                }
                v => out.push((k, v.is_string())),
            }
        }
    }
    out
}

/// Field `field` of a summary, `energy.<f>` inside `energy`.
fn summary_field<'a>(s: &'a Value, field: &str) -> Option<&'a Value> {
    match field.split_once('.') {
        Some((outer, inner)) => s.get(outer)?.get(inner),
        None => s.get(field),
    }
}

/// Reads one override column: a sequence (not a str) of JSON-like values.
fn column(path: &str, values: &Bound<'_, PyAny>) -> PyResult<Vec<Result<Value, RunError>>> {
    if values.is_instance_of::<PyString>() || values.hasattr("decode")? {
        return Err(PyTypeError::new_err(format!(
            "overrides['{path}']: expected a sequence of values (one per run), got a string"
        )));
    }
    let iter = values.try_iter().map_err(|_| {
        PyTypeError::new_err(format!(
            "overrides['{path}']: expected a sequence of values (one per run), got {}",
            json::type_name(values)
        ))
    })?;
    let mut out = Vec::new();
    for (i, item) in iter.enumerate() {
        out.push(json::to_json(&format!("{path}[run {i}]"), &item?)?);
    }
    Ok(out)
}

/// Runs one variant of `scenario` per element of the override sequences, in parallel.
///
/// `overrides` maps dotted paths (as `Scenario.with_overrides` takes them) to equal-length
/// sequences; run `i` uses element `i` of each. The GIL is released while the runs go
/// (other Python threads keep running); Ctrl-C stops the sweep within milliseconds and
/// raises `KeyboardInterrupt`.
///
/// Returns a dict of numpy arrays, one element per run, in input order:
/// - one per scalar field of the run summary (float64, NaN where the run failed; `name` is
///   a str array), those of its `energy` and `fast` objects as `energy.<field>` and
///   `fast.<field>` (NaN where the run has no such object);
/// - `error`: "" where the run succeeded, else the exception class and message
///   (`"ScenarioError: valve.turns = -1: must be finite and > 0"`);
/// - `warning`: "" or the variant's `Scenario.warnings()` joined by "; " (valid values
///   that give wrong results, e.g. an unstable RK4 step; the run goes ahead, and no
///   Python warning is issued per variant);
/// - with `window_start_s`: `window.start_s` (the first PWM period boundary at or after it),
///   and the means from there to the end of the run of every thruster together:
///   `window.thrust_n`, `window.specific_impulse_s` (impulse / (expelled mass g0)),
///   `window.nozzle_mass_flow_kg_s` and `window.valve_mass_flow_kg_s` (the tank's outflow),
///   computed from the integrated impulse and masses (exact, not sampled).
///
/// - with `signals` (names of `Run.signals`): each run recorded at `log_rate_hz` (default
///   100 Hz, at most the PWM frequency), `signal.time_s` and `signal.<name>` as 2-D arrays
///   of one row per run (NaN after a shorter run's last sample, and in a failed run's row).
///
/// The wall-clock fields (`wall_time_s`, `real_time_factor`) are the only ones that vary
/// between identical runs.
///
/// `threads`: the number of worker threads (an int >= 1; default: one per CPU). It is
/// clamped to the number of runs and to 4 per CPU (`std::thread::available_parallelism`),
/// so `threads=10**6` runs on at most that many threads; the results do not depend on it.
///
/// `progress`: a callable `progress(done, failed)` (runs finished, of which failed), called
/// from the calling thread with the GIL while the runs go (at most every 20 ms, when the
/// counts changed) and once at the end with the final counts. An exception it raises stops
/// the sweep like Ctrl-C and is raised by `sweep` (the `vlm.sweep` wrapper builds its
/// progress bar on it).
///
/// Raises `ScenarioError` for a path that does not exist, `ValueError` for sequences of
/// unequal length, an empty `overrides`, `threads` < 1, a bad `window_start_s`, a signal
/// that no run records (naming the ones that exist) or a `log_rate_hz` above the PWM rate,
/// `TypeError` for values that are not sequences of JSON-like values, a `threads` that is
/// not an int or a `progress` that is not callable.
#[pyfunction]
#[pyo3(signature = (scenario, overrides, *, threads = None, window_start_s = None, progress = None, signals = None, log_rate_hz = None))]
#[allow(clippy::too_many_arguments, reason = "a Python function's keyword arguments")]
pub fn sweep<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyScenario>,
    overrides: &Bound<'py, PyAny>,
    threads: Option<&Bound<'py, PyAny>>,
    window_start_s: Option<f64>,
    progress: Option<&Bound<'py, PyAny>>,
    signals: Option<Vec<String>>,
    log_rate_hz: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let threads = threads_arg(threads)?;
    let progress = progress.filter(|p| !p.is_none());
    if let Some(p) = progress
        && !p.is_callable()
    {
        return Err(PyTypeError::new_err(format!(
            "progress: expected a callable progress(done, failed) or None, got {}",
            json::type_name(p)
        )));
    }
    if let Some(t0) = window_start_s
        && !(t0.is_finite() && t0 >= 0.0)
    {
        return Err(PyValueError::new_err(format!("window_start_s = {t0}: must be finite and >= 0")));
    }
    let recorded = recorded_signals(&scenario.get().inner, signals, log_rate_hz)?;
    let base = scenario::to_value(&scenario.get().inner);
    let mut paths = Vec::new();
    let mut columns = Vec::new();
    for (path, values) in scenario::mapping_items(overrides)? {
        let o = Override::parse(&path)?;
        o.check(&base)?;
        columns.push(column(&path, &values)?);
        paths.push(o);
    }
    if paths.is_empty() {
        return Err(PyValueError::new_err(
            "overrides is empty: give at least one path with one value per run (or use vlm.simulate)",
        ));
    }
    let n_runs = columns[0].len();
    for (o, c) in paths.iter().zip(&columns) {
        if c.len() != n_runs {
            return Err(PyValueError::new_err(format!(
                "overrides: every sequence must have the same length; '{}' has {}, '{}' has {n_runs}",
                o.path,
                c.len(),
                paths[0].path
            )));
        }
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .thread_name(|i| format!("vlm-sweep-{i}"))
        .num_threads(pool_size(threads, n_runs))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start the sweep's threads: {e}")))?;

    // (runs done, of which failed), read together: one uncontended lock per run (tens of
    // nanoseconds; a run that fails on its value takes microseconds, a simulation more).
    let counts = Mutex::new((0_usize, 0_usize));
    let mut reported = (0, 0);
    let mut report = |final_call: bool| -> PyResult<()> {
        let Some(p) = progress else { return Ok(()) };
        let now = *counts.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        if final_call || now != reported {
            reported = now;
            p.call1(now)?;
        }
        Ok(())
    };
    let run_variant = |i: usize, cancel: &AtomicBool| {
        let mut row = Vec::with_capacity(paths.len());
        for (o, c) in paths.iter().zip(&columns) {
            match &c[i] {
                Ok(v) => row.push((o, v)),
                Err(e) => return Err(e.clone()),
            }
        }
        catch_unwind(AssertUnwindSafe(|| run_one(&base, &row, window_start_s, recorded.as_ref(), cancel)))
            .unwrap_or_else(|payload| {
                Err(RunError::simulation(format!(
                    "vlm internal error (panic): {}",
                    interrupt::panic_message(payload.as_ref())
                )))
            })
    };
    let work = |cancel: &AtomicBool| {
        pool.install(|| {
            (0..n_runs)
                .into_par_iter()
                .map(|i| {
                    let result = run_variant(i, cancel);
                    let mut c = counts.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
                    c.0 += 1;
                    c.1 += usize::from(result.is_err());
                    drop(c);
                    result
                })
                .collect::<Vec<_>>()
        })
    };
    let results = interrupt::run_with_poll(py, work, || report(false))?;
    report(true)?;
    result_dict(py, &results, window_start_s.is_some(), recorded.as_ref())
}

/// Checks the signals a sweep records against those of the scenario's runs (a run of the
/// scenario's thrusters; variants keep the thruster count) and the rate.
fn recorded_signals(
    scenario: &Scenario,
    signals: Option<Vec<String>>,
    log_rate_hz: Option<f64>,
) -> PyResult<Option<Recorded>> {
    let Some(names) = signals else {
        if log_rate_hz.is_some() {
            return Err(PyValueError::new_err("log_rate_hz: only with signals= (what the sweep records)"));
        }
        return Ok(None);
    };
    if names.is_empty() {
        return Err(PyValueError::new_err(
            "signals = []: give at least one name of Run.signals (or leave it out)",
        ));
    }
    let known = Recording::new(scenario)?;
    for name in &names {
        if !known.names().iter().any(|n| n == name) {
            return Err(PyValueError::new_err(format!(
                "signals: '{name}' is not a signal of this scenario's runs (Run.signals has: {})",
                known.names().join(", ")
            )));
        }
    }
    let f_pwm_hz = scenario.valve.pwm_frequency_hz;
    let rate_hz = match log_rate_hz {
        Some(r) => {
            RecorderParams::check_requested_rate("log_rate_hz", r, f_pwm_hz)
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            r
        }
        None => crate::run::DEFAULT_LOG_RATE_HZ.min(f_pwm_hz),
    };
    Ok(Some(Recorded { names, rate_hz }))
}

/// The dict of arrays `sweep` returns (see there), from the runs' outcomes in input order.
fn result_dict<'py>(
    py: Python<'py>,
    results: &[Outcome],
    window: bool,
    recorded: Option<&Recorded>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let summaries: Vec<Option<Value>> = results
        .iter()
        .map(|r| r.as_ref().ok().map(|(s, _, _, _)| serde_json::to_value(s).unwrap_or(Value::Null)))
        .collect();
    for (field, is_text) in scalar_fields() {
        if is_text {
            let names: Vec<&str> = summaries
                .iter()
                .map(|s| {
                    s.as_ref().and_then(|s| summary_field(s, &field)).and_then(Value::as_str).unwrap_or("")
                })
                .collect();
            out.set_item(&field, str_array(py, &names)?)?;
        } else {
            let values: Vec<f64> = summaries
                .iter()
                .map(|s| {
                    s.as_ref()
                        .and_then(|s| summary_field(s, &field))
                        .and_then(|v| v.as_f64().or_else(|| v.as_bool().map(f64::from)))
                        .unwrap_or(f64::NAN)
                })
                .collect();
            out.set_item(&field, PyArray1::from_vec(py, values))?;
        }
    }
    if window {
        for (k, name) in WINDOW_FIELDS.iter().enumerate() {
            let values: Vec<f64> =
                results.iter().map(|r| r.as_ref().map_or(f64::NAN, |(_, w, _, _)| w[k])).collect();
            out.set_item(*name, PyArray1::from_vec(py, values))?;
        }
    }
    let errors: Vec<String> =
        results.iter().map(|r| r.as_ref().err().map(RunError::describe).unwrap_or_default()).collect();
    let errors: Vec<&str> = errors.iter().map(String::as_str).collect();
    out.set_item("error", str_array(py, &errors)?)?;
    let warnings: Vec<&str> =
        results.iter().map(|r| r.as_ref().map_or("", |(_, _, w, _)| w.as_str())).collect();
    out.set_item("warning", str_array(py, &warnings)?)?;
    if let Some(want) = recorded {
        let width =
            results.iter().filter_map(|r| r.as_ref().ok()).map(|(_, _, _, t)| t[0].len()).max().unwrap_or(0);
        let names = std::iter::once("time_s").chain(want.names.iter().map(String::as_str));
        for (j, name) in names.enumerate() {
            let rows: Vec<Vec<f64>> = results
                .iter()
                .map(|r| {
                    let mut row = r.as_ref().map_or_else(|_| Vec::new(), |(_, _, _, t)| t[j].clone());
                    row.resize(width, f64::NAN);
                    row
                })
                .collect();
            let array = PyArray2::from_vec2(py, &rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            out.set_item(format!("signal.{name}"), array)?;
        }
    }
    Ok(out)
}

/// A numpy str array (dtype `<U`), also when empty.
fn str_array<'py>(py: Python<'py>, items: &[&str]) -> PyResult<Bound<'py, PyAny>> {
    let numpy = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", numpy.getattr("str_")?)?;
    numpy.getattr("array")?.call((PyList::new(py, items)?,), Some(&kwargs))
}
