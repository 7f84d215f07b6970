//! The FMI 3.0 C API (`fmi3Functions.h`), exported by the cdylib. Every function checks its
//! pointers, catches any panic (none should happen; a panic must not cross into the
//! importer) and reports an error through the importer's `logMessage` callback and its
//! status. Only co-simulation is provided; the functions of model exchange, scheduled
//! execution, clocks and the other variable types exist (importers bind them all) and
//! return `fmi3Error` with a message, or `fmi3OK` for a call on no variables.

use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

use crate::instance::{Instance, Snapshot};

type Status = c_int;
const OK: Status = 0;
const ERROR: Status = 3;
const FATAL: Status = 4;

type LogMessage = Option<unsafe extern "C" fn(*mut c_void, Status, *const c_char, *const c_char)>;

/// What the importer holds as `fmi3Instance`.
struct Fmu {
    name: String,
    instance: Instance,
    environment: *mut c_void,
    log: LogMessage,
}

impl Fmu {
    fn log(&self, status: Status, message: &str) {
        log_to(self.log, self.environment, &self.name, status, message);
    }
}

fn log_to(log: LogMessage, environment: *mut c_void, name: &str, status: Status, message: &str) {
    if let Some(f) = log {
        let category = CString::new("logStatusError").unwrap_or_default();
        let text = CString::new(format!("{name}: {message}").replace('\0', " ")).unwrap_or_default();
        // SAFETY: the importer's callback, with NUL-terminated strings that live for the call.
        unsafe { f(environment, status, category.as_ptr(), text.as_ptr()) };
    }
}

fn cstr(p: *const c_char) -> Option<String> {
    if p.is_null() {
        return None;
    }
    // SAFETY: the importer passes NUL-terminated strings (checked for null above).
    Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
}

/// Runs `f` on the instance behind `instance`, turning an error into a logged `fmi3Error` and
/// a panic into `fmi3Fatal`.
fn with(instance: *mut c_void, f: impl FnOnce(&mut Fmu) -> Result<(), String>) -> Status {
    if instance.is_null() {
        return ERROR;
    }
    // SAFETY: a pointer this library returned from fmi3InstantiateCoSimulation (non-null).
    let fmu = unsafe { &mut *instance.cast::<Fmu>() };
    match catch_unwind(AssertUnwindSafe(|| f(fmu))) {
        Ok(Ok(())) => OK,
        Ok(Err(message)) => {
            fmu.log(ERROR, &message);
            ERROR
        }
        Err(_) => {
            fmu.log(FATAL, "internal error (a panic in vlm)");
            FATAL
        }
    }
}

/// A slice from an importer's array (empty for a null pointer with length 0).
fn slice<'a, T>(p: *const T, n: usize) -> Result<&'a [T], String> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err("a null array".to_owned());
    }
    // SAFETY: the importer passes `n` elements at `p` (non-null).
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

fn slice_mut<'a, T>(p: *mut T, n: usize) -> Result<&'a mut [T], String> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err("a null array".to_owned());
    }
    // SAFETY: as `slice`, writable.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// The value references of a call on scalars: `nValues` must equal `nvr`.
fn scalars<'a>(function: &str, vr: *const u32, nvr: usize, n_values: usize) -> Result<&'a [u32], String> {
    if n_values != nvr {
        return Err(format!("{function}: nValues = {n_values} for nvr = {nvr} (every variable is a scalar)"));
    }
    slice(vr, nvr)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetDebugLogging(
    instance: *mut c_void,
    _on: bool,
    _n: usize,
    _categories: *const *const c_char,
) -> Status {
    with(instance, |_| Ok(()))
}

#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments, reason = "the FMI signature")]
pub extern "C" fn fmi3InstantiateCoSimulation(
    name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    _visible: bool,
    _logging_on: bool,
    _event_mode_used: bool,
    _early_return_allowed: bool,
    _required: *const u32,
    _n_required: usize,
    environment: *mut c_void,
    log: LogMessage,
    _intermediate_update: *const c_void,
) -> *mut c_void {
    let name = cstr(name).unwrap_or_else(|| "vlm_thrusters".to_owned());
    let made = catch_unwind(AssertUnwindSafe(|| {
        let token = cstr(token).ok_or("instantiationToken is null")?;
        let resources =
            cstr(resource_path).ok_or("resourcePath is null: the FMU needs its resources folder")?;
        let dir = PathBuf::from(resources.strip_prefix("file://").unwrap_or(&resources));
        if !dir.is_dir() {
            return Err(format!(
                "resourcePath {}: no such folder (the FMU's resources are missing)",
                dir.display()
            ));
        }
        Instance::new(&token, &dir)
    }));
    match made {
        Ok(Ok(instance)) => Box::into_raw(Box::new(Fmu { name, instance, environment, log })).cast(),
        Ok(Err(message)) => {
            log_to(log, environment, &name, ERROR, &message);
            std::ptr::null_mut()
        }
        Err(_) => {
            log_to(log, environment, &name, FATAL, "internal error (a panic in vlm)");
            std::ptr::null_mut()
        }
    }
}

/// The instantiation of an interface type the FMU does not provide: null, with a message.
fn co_simulation_only(name: *const c_char, environment: *mut c_void, log: LogMessage) -> *mut c_void {
    log_to(log, environment, &cstr(name).unwrap_or_default(), ERROR, "vlm's FMU is a co-simulation FMU only");
    std::ptr::null_mut()
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3InstantiateModelExchange(
    name: *const c_char,
    _token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging_on: bool,
    environment: *mut c_void,
    log: LogMessage,
) -> *mut c_void {
    co_simulation_only(name, environment, log)
}

#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments, reason = "the FMI signature")]
pub extern "C" fn fmi3InstantiateScheduledExecution(
    name: *const c_char,
    _token: *const c_char,
    _resources: *const c_char,
    _visible: bool,
    _logging_on: bool,
    environment: *mut c_void,
    log: LogMessage,
    _clock_update: *const c_void,
    _lock: *const c_void,
    _unlock: *const c_void,
) -> *mut c_void {
    co_simulation_only(name, environment, log)
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3FreeInstance(instance: *mut c_void) {
    if !instance.is_null() {
        // SAFETY: a pointer from fmi3InstantiateCoSimulation, freed once (the importer's contract).
        drop(unsafe { Box::from_raw(instance.cast::<Fmu>()) });
    }
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterInitializationMode(
    instance: *mut c_void,
    _tolerance_defined: bool,
    _tolerance: f64,
    start_time: f64,
    _stop_time_defined: bool,
    _stop_time: f64,
) -> Status {
    with(instance, |f| {
        if start_time != 0.0 {
            return Err(format!("startTime = {start_time} s: vlm's runs start at t = 0"));
        }
        f.instance.enter_initialization()
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3ExitInitializationMode(instance: *mut c_void) -> Status {
    with(instance, |f| f.instance.exit_initialization())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterEventMode(instance: *mut c_void) -> Status {
    with(instance, |_| Err("fmi3EnterEventMode: the FMU has no event mode (hasEventMode = false)".to_owned()))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3Terminate(instance: *mut c_void) -> Status {
    with(instance, |f| f.instance.terminate())
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3Reset(instance: *mut c_void) -> Status {
    with(instance, |f| {
        f.instance.reset();
        Ok(())
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetFloat64(
    instance: *mut c_void,
    vr: *const u32,
    nvr: usize,
    values: *mut f64,
    n_values: usize,
) -> Status {
    with(instance, |f| {
        let refs = scalars("fmi3GetFloat64", vr, nvr, n_values)?;
        let out = slice_mut(values, n_values)?;
        for (r, o) in refs.iter().zip(out.iter_mut()) {
            *o = f.instance.get(*r)?;
        }
        Ok(())
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetFloat64(
    instance: *mut c_void,
    vr: *const u32,
    nvr: usize,
    values: *const f64,
    n_values: usize,
) -> Status {
    with(instance, |f| {
        let refs = scalars("fmi3SetFloat64", vr, nvr, n_values)?;
        let vals = slice(values, n_values)?;
        // All checked first: a refused value leaves every input as it was.
        let before = f.instance.snapshot();
        for (r, v) in refs.iter().zip(vals) {
            if let Err(e) = f.instance.set(*r, *v) {
                f.instance.restore(&before);
                return Err(e);
            }
        }
        Ok(())
    })
}

#[unsafe(no_mangle)]
#[allow(clippy::too_many_arguments, reason = "the FMI signature")]
pub extern "C" fn fmi3DoStep(
    instance: *mut c_void,
    current: f64,
    step: f64,
    _no_set_state_prior: bool,
    event_handling_needed: *mut bool,
    terminate_simulation: *mut bool,
    early_return: *mut bool,
    last_successful_time: *mut f64,
) -> Status {
    with(instance, |f| {
        let r = f.instance.do_step(current, step);
        let t = f.instance.get(0).unwrap_or(current);
        for (p, v) in [(event_handling_needed, false), (terminate_simulation, false), (early_return, false)] {
            if !p.is_null() {
                // SAFETY: the importer's out-parameter (non-null).
                unsafe { *p = v };
            }
        }
        if !last_successful_time.is_null() {
            // SAFETY: as above.
            unsafe { *last_successful_time = t };
        }
        r
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3EnterStepMode(instance: *mut c_void) -> Status {
    with(instance, |_| Ok(()))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetFMUState(instance: *mut c_void, state: *mut *mut c_void) -> Status {
    with(instance, |f| {
        if state.is_null() {
            return Err("fmi3GetFMUState: FMUState is null".to_owned());
        }
        let snap = Box::into_raw(Box::new(f.instance.snapshot())).cast::<c_void>();
        // SAFETY: the importer's out-parameter (non-null); a previous state there is the
        // importer's to free (it may keep several).
        unsafe { *state = snap };
        Ok(())
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetFMUState(instance: *mut c_void, state: *mut c_void) -> Status {
    with(instance, |f| {
        if state.is_null() {
            return Err("fmi3SetFMUState: FMUState is null".to_owned());
        }
        // SAFETY: a state this library made in fmi3GetFMUState (non-null).
        let snap = unsafe { &*state.cast::<Snapshot>() };
        f.instance.restore(snap);
        Ok(())
    })
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3FreeFMUState(instance: *mut c_void, state: *mut *mut c_void) -> Status {
    with(instance, |_| {
        if !state.is_null() {
            // SAFETY: the importer's pointer to a state this library made, freed once.
            let p = unsafe { *state };
            if !p.is_null() {
                drop(unsafe { Box::from_raw(p.cast::<Snapshot>()) });
                unsafe { *state = std::ptr::null_mut() };
            }
        }
        Ok(())
    })
}

/// Functions for what the FMU does not have: an error with a message (model exchange,
/// serialised states, derivatives, clocks, configuration mode...).
macro_rules! unsupported {
    ($($name:ident ( $($arg:ident : $ty:ty),* ) => $what:literal;)+) => {$(
        #[unsafe(no_mangle)]
        #[allow(clippy::too_many_arguments, reason = "the FMI signature")]
        pub extern "C" fn $name(instance: *mut c_void, $($arg: $ty),*) -> Status {
            $(let _ = $arg;)*
            with(instance, |_| Err(format!("{}: {}", stringify!($name), $what)))
        }
    )+};
}

unsupported! {
    fmi3SerializedFMUStateSize(state: *mut c_void, size: *mut usize) => "the FMU state cannot be serialised (canSerializeFMUState = false)";
    fmi3SerializeFMUState(state: *mut c_void, bytes: *mut u8, size: usize) => "the FMU state cannot be serialised (canSerializeFMUState = false)";
    fmi3DeserializeFMUState(bytes: *const u8, size: usize, state: *mut *mut c_void) => "the FMU state cannot be serialised (canSerializeFMUState = false)";
    fmi3GetDirectionalDerivative(u: *const u32, nu: usize, k: *const u32, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) => "no directional derivatives";
    fmi3GetAdjointDerivative(u: *const u32, nu: usize, k: *const u32, nk: usize, seed: *const f64, ns: usize, sens: *mut f64, nsens: usize) => "no adjoint derivatives";
    fmi3EnterConfigurationMode() => "no structural parameters";
    fmi3ExitConfigurationMode() => "no structural parameters";
    fmi3GetNumberOfVariableDependencies(vr: u32, n: *mut usize) => "no dependency information";
    fmi3GetVariableDependencies(dep: u32, a: *mut usize, b: *mut u32, c: *mut usize, d: *mut c_int, n: usize) => "no dependency information";
    fmi3GetOutputDerivatives(vr: *const u32, nvr: usize, orders: *const i32, values: *mut f64, n: usize) => "no output derivatives";
    fmi3EvaluateDiscreteStates() => "a co-simulation FMU without event mode";
    fmi3UpdateDiscreteStates(a: *mut bool, b: *mut bool, c: *mut bool, d: *mut bool, e: *mut bool, t: *mut f64) => "a co-simulation FMU without event mode";
    fmi3EnterContinuousTimeMode() => "model exchange is not provided";
    fmi3CompletedIntegratorStep(no_set: bool, a: *mut bool, b: *mut bool) => "model exchange is not provided";
    fmi3SetTime(t: f64) => "model exchange is not provided";
    fmi3SetContinuousStates(x: *const f64, n: usize) => "model exchange is not provided";
    fmi3GetContinuousStateDerivatives(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetEventIndicators(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetContinuousStates(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetNominalsOfContinuousStates(x: *mut f64, n: usize) => "model exchange is not provided";
    fmi3GetNumberOfEventIndicators(n: *mut usize) => "model exchange is not provided";
    fmi3GetNumberOfContinuousStates(n: *mut usize) => "model exchange is not provided";
    fmi3ActivateModelPartition(clock: u32, t: f64) => "scheduled execution is not provided";
    fmi3GetClock(vr: *const u32, nvr: usize, v: *mut bool) => "no clocks";
    fmi3SetClock(vr: *const u32, nvr: usize, v: *const bool) => "no clocks";
    fmi3GetIntervalDecimal(vr: *const u32, nvr: usize, v: *mut f64, q: *mut c_int) => "no clocks";
    fmi3GetIntervalFraction(vr: *const u32, nvr: usize, c: *mut u64, r: *mut u64, q: *mut c_int) => "no clocks";
    fmi3GetShiftDecimal(vr: *const u32, nvr: usize, v: *mut f64) => "no clocks";
    fmi3GetShiftFraction(vr: *const u32, nvr: usize, c: *mut u64, r: *mut u64) => "no clocks";
    fmi3SetIntervalDecimal(vr: *const u32, nvr: usize, v: *const f64) => "no clocks";
    fmi3SetIntervalFraction(vr: *const u32, nvr: usize, c: *const u64, r: *const u64) => "no clocks";
    fmi3SetShiftDecimal(vr: *const u32, nvr: usize, v: *const f64) => "no clocks";
    fmi3SetShiftFraction(vr: *const u32, nvr: usize, c: *const u64, r: *const u64) => "no clocks";
}

/// A call on variables of a type the FMU has none of: fine for no variables.
fn none_of(function: &str, nvr: usize) -> Result<(), String> {
    if nvr == 0 { Ok(()) } else { Err(format!("{function}: the FMU has Float64 variables only")) }
}

/// Getters and setters of the variable types the FMU has none of: fine for no variables.
macro_rules! no_variables {
    ($($get:ident, $set:ident : $ty:ty;)+) => {$(
        #[unsafe(no_mangle)]
        pub extern "C" fn $get(instance: *mut c_void, vr: *const u32, nvr: usize, values: *mut $ty, n: usize) -> Status {
            let _ = (vr, values, n);
            with(instance, |_| none_of(stringify!($get), nvr))
        }
        #[unsafe(no_mangle)]
        pub extern "C" fn $set(instance: *mut c_void, vr: *const u32, nvr: usize, values: *const $ty, n: usize) -> Status {
            let _ = (vr, values, n);
            with(instance, |_| none_of(stringify!($set), nvr))
        }
    )+};
}

no_variables! {
    fmi3GetFloat32, fmi3SetFloat32: f32;
    fmi3GetInt8, fmi3SetInt8: i8;
    fmi3GetUInt8, fmi3SetUInt8: u8;
    fmi3GetInt16, fmi3SetInt16: i16;
    fmi3GetUInt16, fmi3SetUInt16: u16;
    fmi3GetInt32, fmi3SetInt32: i32;
    fmi3GetUInt32, fmi3SetUInt32: u32;
    fmi3GetInt64, fmi3SetInt64: i64;
    fmi3GetUInt64, fmi3SetUInt64: u64;
    fmi3GetBoolean, fmi3SetBoolean: bool;
    fmi3GetString, fmi3SetString: *const c_char;
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3GetBinary(
    instance: *mut c_void,
    vr: *const u32,
    nvr: usize,
    sizes: *mut usize,
    values: *mut *const u8,
    n: usize,
) -> Status {
    let _ = (vr, sizes, values, n);
    with(instance, |_| none_of("fmi3GetBinary", nvr))
}

#[unsafe(no_mangle)]
pub extern "C" fn fmi3SetBinary(
    instance: *mut c_void,
    vr: *const u32,
    nvr: usize,
    sizes: *const usize,
    values: *const *const u8,
    n: usize,
) -> Status {
    let _ = (vr, sizes, values, n);
    with(instance, |_| none_of("fmi3SetBinary", nvr))
}
