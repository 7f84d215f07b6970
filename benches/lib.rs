//! Shared set-up for the criterion benchmarks in `benches/benches/`.
//!
//! - [`steady_single_channel`]: one valve + thruster channel under PI control, settled at a
//!   steady thrust (the `pwm_loop` bench advances it 200 PWM periods);
//! - [`paper_slice`]: the paper scenario truncated to a given duration.

use vlm_core::scenario::{Command, Scenario};
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

/// One channel (thruster 0) commanded to `thrust_n`, the others off, advanced `settle_s`
/// so that the chamber and the loop are in steady operation.
///
/// # Panics
/// If the built-in scenario is invalid or the settling run fails (a bug).
pub fn steady_single_channel(thrust_n: f64, settle_s: f64) -> Simulation {
    let mut sc = Scenario::paper();
    sc.duration_s = settle_s + 3600.0;
    sc.commands = vec![Command::Thrust { at_s: 0.0, thrust_n: vec![thrust_n, 0.0, 0.0, 0.0] }];
    let mut sim = Simulation::try_from(&sc).expect("valid scenario");
    while sim.time_s() < settle_s {
        sim.step_period(&mut Discard).expect("settling run");
    }
    sim
}

/// The paper scenario cut to `duration_s`.
pub fn paper_slice(duration_s: f64) -> Scenario {
    let mut sc = Scenario::paper();
    sc.duration_s = duration_s;
    sc
}
