//! vlm's thruster system as an FMI 3.0 co-simulation FMU.
//!
//! - [`variables`]: the FMU's variables for a scenario (inputs at the chosen command level,
//!   parameters, and every field of the sample parts as outputs), the one table that both
//!   the model description and the binary read, and the units of the fields' names;
//! - [`description`]: `modelDescription.xml` from that table;
//! - [`instance`]: an FMU instance: the stepping API's [`vlm_core::system::Simulation`], its
//!   inputs, parameters and outputs, the FMI state machine;
//! - `api` (the C functions `fmi3*`, exported by the cdylib).
//!
//! *Why the C API is written here rather than derived with `fmi-export`:* that crate's
//! derive fixes the variables at compile time, while an FMU of vlm has the variables of its
//! scenario (1 to 16 thrusters, the command level, the body), built by `vlm fmu` without a
//! Rust toolchain from one prebuilt binary that reads its scenario from the FMU's resources.

#![allow(unsafe_code, reason = "the FMI C API: raw pointers from the importer, checked for null")]

mod api;
pub mod description;
pub mod instance;
pub mod variables;

/// The FMU's model identifier: the binary's name inside the FMU.
pub const MODEL_IDENTIFIER: &str = "vlm_thrusters";
/// The FMI version.
pub const FMI_VERSION: &str = "3.0";
