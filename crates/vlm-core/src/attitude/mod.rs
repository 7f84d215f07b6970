//! Spacecraft attitude: rigid-body dynamics (8), thruster torque (9), quaternion kinematics
//! (10), torque allocation to the paper's four thrusters (and to any 1..=16 in [`allocation`]) and the
//! attitude PD law (37).
//!
//! # Conventions (read this first)
//!
//! - **Quaternions are Hamilton, scalar first, body to inertial.** A quaternion is a
//!   `nalgebra::Vector4<f64>` `[w, x, y, z]` (also in the flat integrator state); it maps
//!   body-frame vectors to inertial-frame vectors, `v_I = q ⊗ [0, v_B] ⊗ q*` = `R(q) v_B`.
//!   Note that nalgebra's own `Quaternion` stores `[x, y, z, w]`; convert only through
//!   [`quaternion::to_unit_quaternion`] / [`quaternion::from_unit_quaternion`].
//! - **`ω` is the body rate in body axes**, rad/s; torques are in body axes, N m.
//! - **Kinematics (10)**: `q' = ½ Ω(ω) q = ½ q ⊗ [0, ω]`. The paper prints (10) without the
//!   ½ (its matrix sign pattern is right for this convention); see [`quaternion`].
//! - **Attitude state**: `[q_w, q_x, q_y, q_z, ω_x, ω_y, ω_z]` ([`STATE_DIM`] = 7,
//!   [`Q_OFFSET`], [`OMEGA_OFFSET`]). The quaternion is *not* renormalised inside the
//!   right-hand side; the exact flow keeps `|q| = 1`, and a caller may renormalise between
//!   steps ([`quaternion::normalize`]).
//! - **Euler angles**: ZYX (yaw–pitch–roll), `R = Rz(yaw) Ry(pitch) Rx(roll)`, [`EulerZyx`].
//! - **PD law (37)**: `M_ref = +k_p ∘ q̂_e − k_r ∘ ω`, `q_e = q⁻¹ ⊗ q_t` on the shortest path;
//!   the damping opposes the rate (the paper's `+k_r ω` is a sign-convention slip); see [`pd`].
//! - **Body**: the paper's 3-unit PocketQube, 0.5 kg, 5 × 5 × 15 cm, long axis = body z,
//!   `I = diag(1.0e-3, 1.0e-3, 2.083e-4)` kg m², centre of mass at the geometric centre.
//! - **Thrusters**: layout of [`thrusters`] (Fig. 2 is missing from the paper): equal thrusts
//!   give zero torque, the four torque vectors positively span R³.

use thiserror::Error;

pub mod allocation;
pub mod pd;
pub mod quaternion;
pub mod rigid_body;
mod serde_na;
pub mod thrusters;

pub use allocation::{
    AllocationError, AllocationMethod, AllocationOutcome, Allocator, MAX_THRUSTERS, TIE_BREAK,
    TORQUE_SCALE_RANGE_N_M,
};
pub use pd::AttitudePd;
pub use quaternion::EulerZyx;
pub use rigid_body::{
    OMEGA_OFFSET, PAPER_DIMENSIONS_M, PAPER_MASS_KG, PAPER_PRINCIPAL_INERTIA_KG_M2, Q_OFFSET, RigidBody,
    RigidBodyParams, STATE_DIM, pack_state, uniform_box_inertia, unpack_state,
};
pub use thrusters::{DEFAULT_MAX_THRUST_N, Mounting, ThrusterGeometry};

/// Invalid attitude parameters.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AttitudeError {
    /// The mass (kg) is not positive and finite.
    #[error("invalid spacecraft mass {0} kg: must be positive and finite")]
    InvalidMass(f64),
    /// The inertia matrix (kg m², eq. (8)) is not physical.
    #[error("invalid inertia matrix: {0}")]
    InvalidInertia(&'static str),
    /// A thruster position or direction (eq. (9)) is invalid.
    #[error("invalid thruster {index}: {reason}")]
    InvalidThruster {
        /// Index of the thruster, 0..4.
        index: usize,
        /// What is wrong.
        reason: &'static str,
    },
}
