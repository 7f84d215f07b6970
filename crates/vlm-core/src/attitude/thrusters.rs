//! Thruster layout and the torque of eq. (9): `M = Σ (d_i × e_i) F_i = B F`.
//!
//! # Default layout (Fig. 2 of the paper is missing)
//!
//! The body is the 5 × 5 × 15 cm PocketQube, centre of mass at the geometric centre (as the
//! paper states), half-widths `a = 0.025` m (x, y) and `c = 0.075` m (z, long axis). Four
//! thrusters sit on the **side faces**, 5 mm from an end face and 5 mm from a long edge, and
//! fire **normal to their face** (exhaust leaving the body outwards, thrust `e` pointing
//! inwards), i.e. tangentially with respect to the long axis:
//!
//! | # | face | position `d` (m)          | thrust direction `e` | `d × e` (m)            |
//! |---|------|---------------------------|----------------------|------------------------|
//! | 1 | +x   | ( 0.025,  0.020,  0.070)  | (-1, 0, 0)           | ( 0,    -0.07,  0.02)  |
//! | 2 | -x   | (-0.025, -0.020,  0.070)  | (+1, 0, 0)           | ( 0,    +0.07,  0.02)  |
//! | 3 | +y   | ( 0.020,  0.025, -0.070)  | ( 0,-1, 0)           | (-0.07,  0,    -0.02)  |
//! | 4 | -y   | (-0.020, -0.025, -0.070)  | ( 0,+1, 0)           | (+0.07,  0,    -0.02)  |
//!
//! Thrusters 1–2 (near the +z end) form a couple about +z and, fired differentially, torque
//! about ∓y; thrusters 3–4 (near the −z end) form a couple about −z and torque about ∓x.
//! The torque matrix (N m per N) is
//!
//! ```text
//!       ⎡  0      0     -0.07   0.07 ⎤
//!   B = ⎢ -0.07   0.07   0      0    ⎥
//!       ⎣  0.02   0.02  -0.02  -0.02 ⎦
//! ```
//!
//! - Its columns sum to zero: equal thrusts give **zero torque**, so the null space of `B` is
//!   spanned by `[1, 1, 1, 1]`.
//! - The columns are the vertices of a tetrahedron with the origin inside, so they
//!   **positively span R³**: every torque is reachable with non-negative thrusts.
//! - `B Bᵀ = diag(2·0.07², 2·0.07², 4·0.02²)`: the axes decouple in the pseudo-inverse.
//! - Net force: the thrust directions also cancel pairwise, so equal thrusts give zero net
//!   force as well. Unequal thrusts give a net force in body x–y (at most 2.5 mN); it is a
//!   translation, which the model ignores.
//! - Largest pure torques at `F_max = 1.25` mN: `0.07 · F_max = 8.75e-5` N m about x or y
//!   (one thruster at `F_max`, the opposite pair at `F_max / 2` each) and
//!   `2 · 0.02 · F_max = 5.0e-5` N m about z (one couple at `F_max`).

use nalgebra::{Matrix3, Matrix3x4, Matrix4x3, Vector3, Vector4};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Where a thruster sits and points (eq. (9)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mounting {
    /// Thrust application point relative to the centre of mass, body axes, m.
    pub position_m: Vector3<f64>,
    /// Unit direction of the force on the body (opposite to the exhaust), body axes.
    pub direction: Vector3<f64>,
    /// Column of `B` in eq. (9), `d x e`, m.
    pub torque_arm_m: Vector3<f64>,
}

impl Mounting {
    /// A thruster at `position_m` pointing along `direction` (normalised here).
    pub fn new(position_m: Vector3<f64>, direction: Vector3<f64>) -> Self {
        let e = direction.normalize();
        Self { position_m, direction: e, torque_arm_m: position_m.cross(&e) }
    }
}

use super::AttitudeError;
use super::serde_na;

/// Maximum thrust of one thruster, N (1.25 mN, paper Sections II-C and V).
pub const DEFAULT_MAX_THRUST_N: f64 = 1.25e-3;

/// Positions and thrust directions of the four thrusters in body axes (eq. (9)).
///
/// `position_m[i]` is `d_i`, the thrust application point relative to the centre of mass, m;
/// `direction[i]` is `e_i`, the unit direction of the **force on the spacecraft** (opposite to
/// the exhaust), dimensionless. Directions are normalised wherever they are used
/// ([`ThrusterGeometry::validate`] flags non-unit ones). The default is the layout documented
/// in the [module docs](self). Vectors are serialised as `[x, y, z]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct ThrusterGeometry {
    /// Thruster positions `d_i` relative to the centre of mass, body axes, m.
    #[serde(with = "serde_na::vec3_array4")]
    #[schemars(with = "[[f64; 3]; 4]")]
    pub position_m: [Vector3<f64>; 4],
    /// Unit thrust directions `e_i` (force on the body), body axes.
    #[serde(with = "serde_na::vec3_array4")]
    #[schemars(with = "[[f64; 3]; 4]")]
    pub direction: [Vector3<f64>; 4],
}

impl Default for ThrusterGeometry {
    fn default() -> Self {
        Self {
            position_m: [
                Vector3::new(0.025, 0.020, 0.070),
                Vector3::new(-0.025, -0.020, 0.070),
                Vector3::new(0.020, 0.025, -0.070),
                Vector3::new(-0.020, -0.025, -0.070),
            ],
            direction: [
                Vector3::new(-1.0, 0.0, 0.0),
                Vector3::new(1.0, 0.0, 0.0),
                Vector3::new(0.0, -1.0, 0.0),
                Vector3::new(0.0, 1.0, 0.0),
            ],
        }
    }
}

impl ThrusterGeometry {
    /// Builds a layout from positions (m) and directions (normalised here).
    ///
    /// # Errors
    /// [`AttitudeError::InvalidThruster`] if a value is not finite or a direction is zero.
    pub fn new(position_m: [Vector3<f64>; 4], direction: [Vector3<f64>; 4]) -> Result<Self, AttitudeError> {
        let mut g = Self { position_m, direction };
        g.validate_finite()?;
        for e in &mut g.direction {
            *e = e.normalize();
        }
        g.validate()?;
        Ok(g)
    }

    fn validate_finite(&self) -> Result<(), AttitudeError> {
        for i in 0..4 {
            if self.position_m[i].iter().any(|v| !v.is_finite()) {
                return Err(AttitudeError::InvalidThruster { index: i, reason: "non-finite position" });
            }
            let n = self.direction[i].norm();
            if !(n.is_finite() && n > 0.0) {
                return Err(AttitudeError::InvalidThruster {
                    index: i,
                    reason: "zero or non-finite direction",
                });
            }
        }
        Ok(())
    }

    /// Checks finite positions and unit directions (to 1e-9).
    ///
    /// # Errors
    /// [`AttitudeError::InvalidThruster`] naming the first offending thruster.
    pub fn validate(&self) -> Result<(), AttitudeError> {
        self.validate_finite()?;
        for i in 0..4 {
            if (self.direction[i].norm() - 1.0).abs() > 1e-9 {
                return Err(AttitudeError::InvalidThruster {
                    index: i,
                    reason: "direction is not a unit vector",
                });
            }
        }
        Ok(())
    }

    /// Torque matrix `B` of eq. (9), m (N m of torque per N of thrust): column `i` is
    /// `d_i × e_i`, so that `M = B F`.
    pub fn torque_matrix(&self) -> Matrix3x4<f64> {
        Matrix3x4::from_fn(|r, c| self.position_m[c].cross(&self.direction[c].normalize())[r])
    }

    /// Force matrix (dimensionless): column `i` is `e_i`, so the net force on the body is
    /// `A F`, N, body axes. The model ignores this translation.
    pub fn force_matrix(&self) -> Matrix3x4<f64> {
        Matrix3x4::from_fn(|r, c| self.direction[c].normalize()[r])
    }

    /// Torque of eq. (9), N m, body axes: `Σ (d_i × e_i) F_i` for thrusts `thrust_n` (N).
    pub fn torque(&self, thrust_n: &Vector4<f64>) -> Vector3<f64> {
        self.torque_matrix() * thrust_n
    }

    /// Net force `Σ e_i F_i`, N, body axes (a translation the model ignores).
    pub fn net_force(&self, thrust_n: &Vector4<f64>) -> Vector3<f64> {
        self.force_matrix() * thrust_n
    }

    /// Moore–Penrose pseudo-inverse `B⁺ = Bᵀ (B Bᵀ)⁻¹`, 1/m, or `None` if `B` has rank < 3.
    pub fn pseudo_inverse(&self) -> Option<Matrix4x3<f64>> {
        let b = self.torque_matrix();
        let bbt: Matrix3<f64> = b * b.transpose();
        bbt.try_inverse().map(|inv| b.transpose() * inv)
    }

    /// Null vector `n` of `B` (`B n = 0`), scaled so that its largest entry in magnitude is
    /// `+1` with a non-negative sum; `None` if `B` has rank < 3. For the default layout it is
    /// `[1, 1, 1, 1]`. Built from the signed 3×3 minors of `B` (Cramer), so no decomposition
    /// (and no allocation) is needed.
    pub fn null_vector(&self) -> Option<Vector4<f64>> {
        super::allocation::null_vector(&self.torque_matrix()).0
    }

    /// `true` if the torque vectors `d_i × e_i` positively span R³ (every torque direction is
    /// reachable with non-negative thrusts): `B` has rank 3 and its null vector is strictly
    /// positive (to 1e-9).
    pub fn positively_spans(&self) -> bool {
        self.null_vector().is_some_and(|n| n.min() > 1e-9)
    }
}
