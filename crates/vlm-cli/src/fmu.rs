//! `vlm fmu`: an FMI 3.0 co-simulation FMU of a scenario's thruster system
//! (`crates/vlm-fmu`): `modelDescription.xml` from the FMU's variable table, the binary for
//! this platform (the `vlm-fmu` cdylib, found as [`binary`] says) and the scenario as a
//! resource.

use std::fs;
use std::hash::{DefaultHasher, Hash, Hasher};
use std::io::Write as _;
use std::path::PathBuf;

use vlm_core::system::CheckedScenario;
use vlm_fmu::variables::{FmuSettings, InputLevel};

use crate::error::{CliError, InputError};
use crate::input;

/// Options of `vlm fmu`.
#[derive(Debug, Clone)]
pub struct FmuOptions {
    /// Scenario file; `None`: the paper's.
    pub file: Option<PathBuf>,
    /// The FMU's path; `None`: `out/<scenario name>.fmu`.
    pub output: Option<PathBuf>,
    /// The inputs' command level.
    pub input: InputLevel,
    /// A heater power input per thruster.
    pub heater_input: bool,
}

/// The platform folder of `binaries/` (FMI 3.0 §2.5.1) and the binary's extension here.
fn platform() -> (&'static str, &'static str) {
    let arch = if cfg!(target_arch = "aarch64") { "aarch64" } else { "x86_64" };
    if cfg!(target_os = "windows") {
        (if arch == "aarch64" { "aarch64-windows" } else { "x86_64-windows" }, "dll")
    } else if cfg!(target_os = "macos") {
        (if arch == "aarch64" { "aarch64-darwin" } else { "x86_64-darwin" }, "dylib")
    } else {
        (if arch == "aarch64" { "aarch64-linux" } else { "x86_64-linux" }, "so")
    }
}

/// The FMU's binary: `VLM_FMU_BINARY`, or the `vlm-fmu` library beside this program (where
/// cargo builds both), or beside the Python package's extension (the wheel ships it as
/// `vlm/fmu/vlm_thrusters.<ext>`; the package's `vlm` command sets `VLM_FMU_BINARY` to it).
fn binary() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("VLM_FMU_BINARY") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(format!("VLM_FMU_BINARY = {}: no such file", p.display()))
        };
    }
    let (_, ext) = platform();
    let name =
        if cfg!(target_os = "windows") { format!("vlm_fmu.{ext}") } else { format!("libvlm_fmu.{ext}") };
    let exe = std::env::current_exe().map_err(|e| format!("cannot find this program's path: {e}"))?;
    let beside = exe.parent().map(|d| d.join(&name));
    match beside {
        Some(p) if p.is_file() => Ok(p),
        _ => Err(format!(
            "the FMU's binary ({name}) is not beside {}: build it with `cargo build --release -p vlm-fmu` \
             (it lands beside the vlm command) or set VLM_FMU_BINARY to it",
            exe.display()
        )),
    }
}

/// A token of the FMU's content: the same scenario, settings and version give the same one.
fn token(scenario_json: &str, settings: &FmuSettings) -> String {
    let mut h = DefaultHasher::new();
    (scenario_json, format!("{:?}{}", settings.input, settings.heater_input), env!("CARGO_PKG_VERSION"))
        .hash(&mut h);
    let a = h.finish();
    a.rotate_left(17).hash(&mut h);
    let b = h.finish();
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

/// Runs `vlm fmu`.
///
/// # Errors
///
/// Bad input (the scenario, the output path), no FMU binary, a write error.
pub fn run(o: &FmuOptions) -> Result<(), CliError> {
    let loaded = input::load(o.file.as_deref())?;
    let checked =
        CheckedScenario::new(loaded.scenario).map_err(|e| InputError::scenario(&loaded.source, e))?;
    let scenario = checked.scenario();
    let out = o.output.clone().unwrap_or_else(|| {
        let stem = input::default_output(&scenario.name);
        stem.with_extension("fmu")
    });
    let fail = |reason: String| CliError::Log { path: out.clone(), reason };
    let lib = binary().map_err(&fail)?;
    let scenario_json = scenario.to_json();
    let settings =
        FmuSettings { input: o.input, heater_input: o.heater_input, instantiation_token: String::new() };
    let settings = FmuSettings { instantiation_token: token(&scenario_json, &settings), ..settings };
    let description = vlm_fmu::description::model_description(scenario, &settings);
    let (platform, ext) = platform();
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if o.output.is_none() {
            fs::create_dir_all(dir).map_err(|e| fail(format!("cannot create {}: {e}", dir.display())))?;
        } else if !dir.is_dir() {
            return Err(InputError::Output {
                path: out.clone(),
                reason: format!("directory {} does not exist", dir.display()),
            }
            .into());
        }
    }
    let bytes =
        fs::read(&lib).map_err(|e| fail(format!("cannot read the FMU binary {}: {e}", lib.display())))?;
    let file = fs::File::create(&out).map_err(|e| fail(format!("cannot create it: {e}")))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let fmu_json = serde_json::to_string_pretty(&settings).unwrap_or_default();
    let entries: [(String, &[u8]); 4] = [
        ("modelDescription.xml".to_owned(), description.as_bytes()),
        (format!("binaries/{platform}/{}.{ext}", vlm_fmu::MODEL_IDENTIFIER), &bytes),
        ("resources/scenario.json".to_owned(), scenario_json.as_bytes()),
        ("resources/fmu.json".to_owned(), fmu_json.as_bytes()),
    ];
    for (name, data) in entries {
        zip.start_file(name, opts)
            .and_then(|()| zip.write_all(data).map_err(Into::into))
            .map_err(|e| fail(e.to_string()))?;
    }
    zip.finish().map_err(|e| fail(e.to_string()))?;
    crate::run::print_stderr(&format!(
        "fmu: {} (scenario '{}', {} thrusters, inputs: {:?}{})",
        out.display(),
        scenario.name,
        scenario.thrusters.len(),
        o.input,
        if o.heater_input { " and heater power" } else { "" }
    ));
    Ok(())
}
