//! The valve controller's model feed-forward on the edge of the thruster model.

use vlm_core::scenario::Scenario;
use vlm_core::system::simulation::Discard;
use vlm_core::system::{Simulation, SimulationError};
use vlm_core::thruster::ExhaustTemperature;

/// Found by fuzzing (`fuzz/`, target `scenario_overrides`): with the exhaust temperature at
/// `T_sat(p1)` and a tank pressure beyond the Antoine range (here 6.7e13 Pa), the thrust at
/// the tank pressure is NaN, and the feed-forward's root finder was called without a sign
/// change in its bracket (a debug assertion; a bracket of chance in release).
#[test]
fn feedforward_with_no_thrust_at_the_tank_pressure_is_off_and_the_run_goes_on() {
    let mut s = Scenario::paper();
    s.duration_s = 0.02;
    s.tank.initial_pressure_pa = 6.7108864e13;
    s.thruster.exhaust_temperature = ExhaustTemperature::Saturation;
    let mut sim = Simulation::try_from(&s).expect("a valid scenario");
    assert_eq!(sim.model().channel(0).feedforward_duty(5e-4, s.tank.initial_pressure_pa), 0.0);
    let run = sim.run(&mut Discard);
    assert!(matches!(run, Ok(_) | Err(SimulationError::Integration { .. })), "{run:?}");
}
