//! A scenario checked for a run, once: [`CheckedScenario`].
//!
//! The scenario layer checks its data ([`Scenario::validate`]: ranges, shapes, the commands)
//! and warns about data ([`Scenario::warnings`]). What needs the assembled models lives here,
//! on the floor that builds them: the allocator of the layout (it must suit the method the
//! scenario asks for) and the warnings that need a [`Valve`] or a [`Thruster`] (an RK4 step
//! beyond its stability limit, a valve that cannot hold the tank pressure shut).
//! [`super::Simulation::new`] takes a [`CheckedScenario`], so no run starts from an
//! unchecked scenario, and nothing on the way to the run checks it again.

use crate::attitude::{AllocationError, AllocationMethod, Allocator, Mounting};
use crate::integrators::rk4;
use crate::scenario::{Method, Scenario, ScenarioError, ScenarioWarning};
use crate::thruster::Thruster;
use crate::validate::ParameterError;
use crate::valve::{Valve, ValveInputs, ValveState};

/// A scenario that passed every check a run needs: its data and its allocator.
#[derive(Debug, Clone)]
pub struct CheckedScenario {
    scenario: Scenario,
}

impl CheckedScenario {
    /// Checks `scenario` for a run: [`Scenario::validate`], then that the allocation method
    /// suits the layout ([`allocator`]).
    ///
    /// # Errors
    ///
    /// The first check that fails, naming the field path, the value and the allowed range.
    pub fn new(scenario: Scenario) -> Result<Self, ScenarioError> {
        scenario.validate()?;
        allocator(&scenario, &[])?;
        Ok(Self { scenario })
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The scenario, handed back.
    pub fn into_scenario(self) -> Scenario {
        self.scenario
    }

    /// Values that are valid but will give wrong results, for a front end to show before
    /// running (the run itself goes ahead): [`Scenario::warnings`] (the data's), then those
    /// that need the models ([`model_warnings`]).
    pub fn warnings(&self) -> Vec<ScenarioWarning> {
        let mut out = model_warnings(&self.scenario);
        out.extend(self.scenario.warnings());
        out
    }
}

impl TryFrom<Scenario> for CheckedScenario {
    type Error = ScenarioError;

    fn try_from(scenario: Scenario) -> Result<Self, ScenarioError> {
        Self::new(scenario)
    }
}

impl TryFrom<&Scenario> for CheckedScenario {
    type Error = ScenarioError;

    fn try_from(scenario: &Scenario) -> Result<Self, ScenarioError> {
        Self::new(scenario.clone())
    }
}

/// The allocator of `scenario`'s layout and limits, with the thrusters marked in `isolated`
/// taken out (limit 0; then by least squares, since the closed form needs all four of the
/// paper's layout).
///
/// # Errors
///
/// A [`ParameterError`] on `attitude_control.allocation` when the method does not suit the
/// layout (the closed form needs four thrusters of rank 3), or on
/// `attitude_control.max_thrust_n` when the limits give torques the allocator cannot work
/// with.
pub fn allocator(scenario: &Scenario, isolated: &[bool]) -> Result<Allocator, ParameterError> {
    let columns: Vec<_> = scenario
        .thrusters
        .iter()
        .map(|t| Mounting::new(t.position(), t.direction_vector()).torque_arm_m)
        .collect();
    let off = |k: usize| isolated.get(k).copied().unwrap_or(false);
    let ac = &scenario.attitude_control;
    let limits: Vec<f64> = scenario
        .thrusters
        .iter()
        .enumerate()
        .map(|(k, t)| if off(k) { 0.0 } else { t.max_thrust_n.unwrap_or(ac.max_thrust_n) })
        .collect();
    let method = if isolated.iter().any(|&x| x) { AllocationMethod::LeastSquares } else { ac.allocation };
    Allocator::new(&columns, &limits, method).map_err(|e| match e {
        AllocationError::TorqueScale { .. } => ParameterError::new(
            "attitude_control.max_thrust_n",
            format!("{:e}", ac.max_thrust_n),
            format!("limits whose torques the allocator can compute with ({e})"),
        ),
        e => ParameterError::new(
            "attitude_control.allocation",
            format!("{:?}", ac.allocation).to_lowercase(),
            format!("a method that suits the layout ({e})"),
        ),
    })
}

/// The warnings of a valid scenario that need the valve and thruster models:
///
/// - The fixed-step RK4 method with `integrator.rk4_step_s` beyond RK4's real stability
///   limit `2.785 / lambda` for the faster of two modes: the chamber's liquid-vapour mode
///   ([`Thruster::liquid_vapour_rate_1_s`], at the initial chip temperature and the tank's
///   initial pressure, the highest the chamber can reach) and the coil's `R_c / L(0)`
///   (eq. (27) at the seat, its smallest inductance). Above it RK4 is unstable whenever a
///   chamber holds liquid (or the plunger moves); the clamps of the chamber model keep the
///   run bounded, so it completes, wrongly. The adaptive methods control their steps and
///   are not checked.
/// - A valve that cannot hold the tank pressure shut: at the seat, with an evacuated
///   chamber and no current, the pressure force `p A_seat` exceeds the spring preload, so
///   the valves open by themselves.
pub fn model_warnings(scenario: &Scenario) -> Vec<ScenarioWarning> {
    let mut out = Vec::new();
    let ip = &scenario.integrator;
    let valve = Valve::new_unchecked(scenario.valve);
    let p_t = scenario.tank.initial_pressure_pa;
    if ip.method == Method::Rk4 {
        let thruster = Thruster::new_unchecked(scenario.thruster.clone());
        let t_k = scenario.initial.chip_temperature_k;
        let chamber_1_s = thruster.liquid_vapour_rate_1_s(t_k, p_t);
        let coil_1_s = scenario.valve.coil_resistance_ohm / valve.inductance_h(0.0).0;
        let (rate_1_s, what) = if chamber_1_s >= coil_1_s {
            (chamber_1_s, format!("the chamber's liquid-vapour mode (at {p_t} Pa and {t_k} K)"))
        } else {
            (coil_1_s, "the coil's R_c / L at the seat".to_owned())
        };
        let limit_s = rk4::REAL_STABILITY_LIMIT / rate_1_s;
        if ip.rk4_step_s > limit_s && rate_1_s.is_finite() {
            out.push(ScenarioWarning::new(
                "integrator.rk4_step_s",
                ip.rk4_step_s,
                format!(
                    "RK4 is unstable above {limit_s:.3e} s for {what}, time constant {:.3e} s; \
                     the run completes but its results are wrong. Use a step <= {limit_s:.3e} s \
                     or an adaptive method (integrator.method = \"dopri5\")",
                    1.0 / rate_1_s
                ),
            ));
        }
    }
    let shut = ValveState { position_m: 0.0, current_a: 0.0 };
    let inputs = ValveInputs { voltage_v: 0.0, inlet_pressure_pa: p_t, outlet_pressure_pa: 0.0 };
    let f_open_n = valve.net_force_n(&shut, &inputs);
    if f_open_n > 0.0 {
        let preload_n = valve.spring_force_n(0.0);
        let p_hold = -preload_n / valve.seat_area_m2();
        out.push(ScenarioWarning::new(
            "tank.initial_pressure_pa",
            p_t,
            format!(
                "the valves cannot hold this pressure shut: with no current the pressure \
                 force on the seat exceeds the spring preload by {f_open_n:.3e} N, so they \
                 open by themselves (they hold up to {p_hold:.4e} Pa)"
            ),
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::builtin;

    #[test]
    fn an_allocation_that_does_not_suit_the_layout_is_found_by_the_check_not_the_data() {
        // Two thrusters cannot take the closed form (four of rank 3): valid data, no run.
        let mut s = Scenario::builtin("two_thruster_yaw_couple").expect("built in").expect("parses");
        s.attitude_control.allocation = AllocationMethod::MinimumThrust;
        s.validate().expect("the data are valid");
        let e = CheckedScenario::new(s).unwrap_err().to_string();
        assert!(e.contains("attitude_control.allocation") && e.contains("minimumthrust"), "{e}");
    }

    #[test]
    fn the_valve_hold_warning_needs_the_valve_and_is_the_checks() {
        // Table III's spring holds 7.64 bar (reliability.rs has the numbers).
        let mut s = Scenario::paper();
        s.tank.initial_pressure_pa = 10e5;
        assert!(s.warnings().is_empty(), "{:?}", s.warnings());
        let w = CheckedScenario::new(s).expect("valid").warnings();
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].field == "tank.initial_pressure_pa" && w[0].message.contains("spring preload"));
    }

    #[test]
    fn every_built_in_scenario_passes_the_check() {
        for name in builtin::names() {
            let s = Scenario::builtin(name).expect("listed").expect("parses");
            CheckedScenario::new(s).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}
