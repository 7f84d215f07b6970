//! # vlm-core
//!
//! Component models, integrators, controllers and the assembled closed-loop system of a
//! vaporizing liquid microthruster (VLM) propulsion system, after Silva, Silvestrini,
//! Guerrieri, Cervone & Gill, "A Comprehensive Model for Control of Vaporizing Liquid
//! Microthrusters", IEEE TCST 2018 (doi:10.1109/TCST.2018.2865789).
//!
//! Layout (one module per concern):
//! - [`saturation`]: the Antoine equation (11) and its linearisations (12)-(14), (20)-(22),
//!   or the IAPWS-IF97 saturation line in their place (`thruster.saturation`);
//! - [`water`]: IAPWS-IF97 water properties (saturation line, saturated enthalpies and
//!   heat capacities) through the `seuif97` crate;
//! - [`thruster`]: nozzle (1)-(7), (15); vaporisation (16)-(18); pressure (19)-(20);
//!   chip temperature (23) and heater resistance (24);
//! - [`valve`]: the solenoid microvalve (25)-(35);
//! - [`tank`]: the N2-pressurised tank (36);
//! - [`attitude`]: rigid body (8), thruster torques (9), quaternions (10), PD law (37)
//!   and thrust allocation;
//! - [`integrators`]: RK4, Dormand-Prince 5(4), and an L-stable Rosenbrock method;
//! - [`characterize`]: the thruster datasheet (impulse bits, delays, rise and fall, steady
//!   thrust against duty) of one channel.
//!
//! Every model function names the paper equation it implements; `docs/model.md` lists
//! each equation, parameter and deviation.
#![warn(missing_docs)]

pub mod attitude;
pub mod characterize;
pub mod control;
pub mod energy;
pub mod faults;
pub mod integrators;
pub mod saturation;
pub mod scenario;
pub mod system;
pub mod tank;
pub mod test_models;
pub mod thruster;
pub mod validate;
pub mod valve;
pub mod water;

/// The README's Rust snippets, compiled and run as doctests by `cargo test` (the README's
/// other snippets run against the installed Python package: `tests/installed/readme.py`).
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;
