//! The rigid body's own integrator: eqs. (8) and (10) over one PWM period under the
//! period's mean thruster torque, with error control of its own.
//!
//! The channels are integrated first (partitioned stepping); what they hand the body is the
//! torque impulse of the period, `B (impulse increments)`, which is exact. Over the period
//! the body sees its mean, a constant torque, so its equations are smooth and non-stiff
//! there: DOPRI5 with the scenario's `rtol` and the attitude rows of
//! [`super::model::absolute_tolerance`] takes as many steps as the body's own rates need
//! (one per period in the paper scenario; several when the body spins fast against a long
//! period). It replaced one unchecked RK4 step per period, which lost the quaternion's
//! norm (to 0.65) and 29 % of the energy at 1 Hz PWM and a 2 rad/s spin, and went
//! non-finite at 0.2 Hz.

use nalgebra::{SVector, Vector3};

use super::model::Layout;
use crate::attitude::RigidBody;
use crate::attitude::rigid_body::STATE_DIM;
use crate::integrators::{IntegrationError, OdeSystem, Stats, Tolerances, dopri5::Dopri5};

/// Eqs. (8) and (10) for the 7-component state `[q, omega]` under a constant body-axis
/// torque.
struct BodyUnderTorque<'a> {
    body: &'a RigidBody,
    torque_n_m: Vector3<f64>,
}

impl OdeSystem<STATE_DIM> for BodyUnderTorque<'_> {
    #[inline]
    fn rhs(&self, _t_s: f64, y: &SVector<f64, STATE_DIM>, dydt: &mut SVector<f64, STATE_DIM>) {
        self.body.write_derivatives(y, 0, &self.torque_n_m, dydt);
    }
}

/// The body's integrator, kept across periods so that its step-size proposal carries over.
#[derive(Debug, Clone)]
pub(super) struct BodyStepper {
    dopri: Dopri5<STATE_DIM>,
}

impl BodyStepper {
    /// DOPRI5 with relative tolerance `rtol`, the attitude rows of the system's absolute
    /// tolerance times `atol_scale`, and at most `max_steps` attempts per period.
    pub(super) fn new(rtol: f64, atol_scale: f64, max_steps: u64) -> Self {
        let atol_all = Layout::PAPER.absolute_tolerance() * atol_scale;
        let mut tol = Tolerances::<STATE_DIM>::uniform(rtol, 0.0);
        tol.atol = atol_all.fixed_rows::<STATE_DIM>(Layout::PAPER.attitude()).into_owned();
        tol.max_steps = max_steps;
        Self { dopri: Dopri5::new(tol) }
    }

    /// Advances `att` from `t0_s` to `t1_s` under the constant torque `torque_n_m` (N m).
    ///
    /// # Errors
    ///
    /// The integrator's failure (non-finite state, step-size underflow, step budget), with
    /// the component index into the 7-component attitude state.
    pub(super) fn advance(
        &mut self,
        body: &RigidBody,
        torque_n_m: Vector3<f64>,
        t0_s: f64,
        t1_s: f64,
        att: &mut SVector<f64, STATE_DIM>,
    ) -> Result<(), IntegrationError> {
        // The torque changes from period to period: the stored derivative is stale.
        self.dopri.invalidate_derivative();
        self.dopri.integrate(&BodyUnderTorque { body, torque_n_m }, t0_s, t1_s, att)
    }

    /// Counters so far.
    pub(super) fn stats(&self) -> Stats {
        self.dopri.stats
    }
}

/// The name of component `i` of the 7-component attitude state (for error messages).
pub(super) fn component_name(i: usize) -> String {
    Layout::PAPER.state_name(Layout::PAPER.attitude() + i)
}
