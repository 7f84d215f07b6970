//! Thrust allocation for any thruster layout (1 to [`MAX_THRUSTERS`] thrusters).
//!
//! # Problem
//!
//! Thruster `i` at `d_i` (m, from the centre of mass) firing along the unit direction `e_i`
//! with thrust `F_i` (N) gives the body torque `(d_i × e_i) F_i`; together `M = B F`, with the
//! torque matrix `B` (3 × n, m) whose column `i` is `b_i = d_i × e_i` (eq. (9)). Each thrust is
//! bounded, `0 ≤ F_i ≤ F_max,i`. Given the controller's request `M_ref` (N m, body axes), the
//! allocator chooses `F`.
//!
//! # Formulation
//!
//! - **Minimum thrust (closed form, [`AllocationMethod::MinimumThrust`])**, the paper's 4-thruster
//!   scheme (section III): for `B` of
//!   rank 3 the solutions of `B F = M_ref` are the line `F = B⁺ M_ref + λ n` (`n` the null
//!   vector); with a strictly positive `n` the smallest `λ` with `F ≥ 0` minimises every thrust
//!   at once. If then some `F_i > F_max,i` the whole vector is scaled by the **smallest**
//!   factor `s = min_i F_max,i / F_i` over the thrusters above their limit, so every thruster
//!   respects its own limit and the torque keeps its **direction** (only its magnitude is cut).
//!   With equal limits this is the paper's `F_max / max F_i`, and the thrusts are
//!   bit-identical to the scheme computed from its definition (tests/allocation.rs states it
//!   there, as the test's truth). With a rank-3 `n` that is not strictly positive the legacy
//!   fallback is kept bit for bit (minimum-norm `B⁺ M_ref` clipped to `F ≥ 0`, then scaled):
//!   no optimality is claimed there, which is why `Auto` does not choose it.
//! - **Bounded least squares, then minimum propellant ([`AllocationMethod::LeastSquares`])**,
//!   for any layout, any rank 0–3:
//!   1. `F* ∈ argmin { |B F − M_ref|² : 0 ≤ F ≤ F_max }`. The objective is strictly convex in
//!      the torque `t = B F`, so the achieved torque `t* = B F*` is unique even where `F*` is not
//!      (more than 3 thrusters, or rank < 3).
//!   2. Among those, the smallest total thrust: `min { Σ F_i : B F = t*, 0 ≤ F ≤ F_max }`
//!      (a linear programme; minimum propellant, since every thruster has the same specific
//!      impulse in this model).
//!
//!   **Ties.** Where the minimum of stage 2 is not unique — two thrusters with equal torque
//!   columns and limits, as in a redundant layout, or any edge of the feasible set along
//!   which the total thrust is constant — the simplex would stop at whichever optimal vertex
//!   its start (the stage-1 solution, which depends on the demand) led it to, and the thrusts
//!   would jump between equally good solutions from one demand to the next: a discontinuous
//!   allocation, which the attitude loop turned into chaos (the eight-thruster fault
//!   scenario's total impulse moved by 1.8 % between tolerances 1e-6 and 1e-8). The costs
//!   are therefore perturbed by [`TIE_BREAK`] per thruster index, which makes the optimum
//!   unique (it is the lexicographic minimum: least total thrust, then the lowest indices;
//!   Charnes, "Optimality and degeneracy in linear programming", *Econometrica* 20, 1952), and
//!   a unique optimum of a linear programme is a continuous function of its right-hand side
//!   (Berge's maximum theorem). Preferring the lower index rather than sharing a demand
//!   between twins is also what a valve with a minimum impulse bit wants: one pulse of twice
//!   the impulse rather than two near the crack duty.
//! - **Auto ([`AllocationMethod::Auto`])**: the closed form where it applies — exactly 4
//!   thrusters, rank 3 and a strictly positive null vector (the torque columns positively span
//!   R³) — because there it is exact, cheap and what the paper does; otherwise least squares.
//!   [`Allocator::method`] reports the resolved choice.
//!
//! # Saturation
//!
//! The closed form preserves the torque **direction** and shortens it. Least squares does not:
//! it delivers the reachable torque **closest to the request in the Euclidean norm** (the
//! projection of `M_ref` onto the zonotope `{B F : 0 ≤ F ≤ F_max}`), so on saturation the
//! achieved torque may turn away from the request (for example one axis met fully, another
//! cut). For a layout that cannot torque about some axis at all (rank < 3, or columns that do
//! not positively span R³) the component of the request it cannot reach is simply not met.
//! Either way [`AllocationOutcome`] reports the achieved torque `B F` and the unmet torque
//! `M_ref − B F`; `saturated` is set when the request is not met (least squares: when
//! `|M_ref − B F| > 1e-9 |M_ref|`, far above the solver's round-off of ~1e-14 relative). A
//! non-finite request gives zero thrust and `saturated = true`.
//!
//! # Solver
//!
//! Stage 1 is a bounded-variable least-squares (BVLS) active-set method (Lawson & Hanson 1974,
//! ch. 23; Stark & Parker 1995) on the scaled variables `x_i = F_i / F_max,i ∈ [0, 1]`, and
//! stage 2 is a bounded-variable primal simplex (Bland's rule against cycling) started from the
//! stage-1 active set, on the `r = rank B` independent rows `Uᵀ B F = Uᵀ t*` (`U` an orthonormal
//! basis of the range of `B`, from the eigenvectors of `B Bᵀ`, computed once). Because `B` has
//! 3 rows, the BVLS free set never holds more than 3 linearly independent columns (a column
//! enters only if the residual has a component along it orthogonal to the free columns) and a
//! simplex basis has at most 3 members: every linear solve is at most 3 × 3 (a twice-
//! orthogonalised Gram–Schmidt QR in stage 1, nalgebra's fixed-size LU in stage 2), all in
//! fixed-size arrays, so [`Allocator::allocate`] does **not allocate** (checked with a
//! counting allocator). Measured per call (release, this 2-core machine, random demands
//! up to 3x the reach): closed form 0.02 us; least squares 0.9 us on the paper layout and
//! 0.6 / 1.1 / 2.3 us on random 4 / 8 / 16-thruster layouts.
//!
//! It is hand-written because no maintained crate met the loop's constraints (measured on
//! random 4/8/16-thruster layouts, 4000 demands each, release build, this machine):
//! `clarabel` 0.11.1 (interior point; `update_q` between solves, presolve off, tolerances
//! 1e-14) took 25/49/99 µs per solve, allocated on every solve, and its worst torque error
//! (duality-gap bound) was 5e-3/2e-2/1.5e-6 relative; `optimization_engine` 0.12.0 (PANOC,
//! box constraints, cache made once) took 5/17/30 µs at tolerance 1e-12, also allocated on
//! every solve, reached only ~1e-3 relative in the worst case, and solves stage 1 only;
//! `microlp`/`good_lp` are LP solvers (stage 1 is a QP) that build the problem per solve. The
//! loop runs at 200 Hz with a no-allocation rule and needs ~1e-12 torque accuracy.
//!
//! # References
//!
//! - C. L. Lawson, R. J. Hanson, *Solving Least Squares Problems*, Prentice-Hall, 1974
//!   (NNLS, ch. 23).
//! - P. B. Stark, R. L. Parker, "Bounded-variable least-squares: an algorithm and
//!   applications", *Computational Statistics* 10 (1995) 129–141.
//! - R. G. Bland, "New finite pivoting rules for the simplex method", *Mathematics of
//!   Operations Research* 2 (1977) 103–107.
//! - M. W. Oppenheimer, D. B. Doman, M. A. Bolender, "Control allocation for over-actuated
//!   systems", *14th Mediterranean Conference on Control and Automation*, 2006 (survey).

// Index loops over the parallel fixed-size arrays (columns, bounds, statuses) read as the
// algorithm is written.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Matrix4x3, Vector3, Vector4};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Largest number of thrusters of one system: the one capacity constant of vlm. An
/// [`Allocator`] accepts at most this many, the run's per-channel storage is sized by it
/// (`system::model`), and the scenario format allows 1 to this many `thrusters`.
pub const MAX_THRUSTERS: usize = 16;

/// The relative cost perturbation per thruster index of the minimum-propellant stage (the
/// module docs, "Ties"): thruster `v`'s cost is `F_max,v (1 + TIE_BREAK v)`. The total thrust
/// is then within `TIE_BREAK (n - 1)` (1.5e-9 for 16 thrusters) of the minimum, far below
/// the physics' accuracy; the perturbation of the reduced costs it makes, at least
/// `TIE_BREAK` of the costs, is 100 times the simplex's optimality tolerance (1e-12).
pub const TIE_BREAK: f64 = 1e-10;

/// The range of the largest torque one thruster can make, `max_i |d_i × e_i| F_max,i` (N m),
/// in which the least-squares stage computes: its scaled columns' norms square to within
/// 1e-300 to 1e300 (no underflow to zero, which divided by it gave infinite columns and an
/// SVD that never converged, a hang the fuzzer found; no overflow). A CubeSat's is some
/// 1e-8 to 1 N m.
pub const TORQUE_SCALE_RANGE_N_M: (f64, f64) = (1e-150, 1e150);

/// The most iterations of the SVD of the scaled torque columns (3 × n, n ≤ 16; it
/// converges in a few tens): beyond it the allocator reports [`AllocationError::TorqueScale`]
/// rather than iterate on (nalgebra's `svd` has no limit).
const SVD_MAX_ITERATIONS: usize = 10_000;

/// How torque demands become thrusts (see the [module docs](self)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AllocationMethod {
    /// `MinimumThrust` for 4 thrusters whose torque columns positively span R³ (the paper's
    /// layout), else `LeastSquares`.
    #[default]
    Auto,
    /// The paper's closed form (exactly 4 thrusters, torque columns of rank 3): minimum thrust
    /// on the null-space line, scaled on saturation so the torque direction is kept.
    MinimumThrust,
    /// Bounded least squares on the torque, then minimum total thrust; any layout.
    LeastSquares,
}

/// What one [`Allocator::allocate`] call achieved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllocationOutcome {
    /// `B F`, the torque the thrusts produce, body axes, N m.
    pub achieved_torque_n_m: Vector3<f64>,
    /// Request minus achieved torque, N m (zero unless saturated, up to round-off).
    pub unmet_torque_n_m: Vector3<f64>,
    /// `true` if the request was not met (see the [module docs](self#saturation)).
    pub saturated: bool,
}

/// Invalid allocator inputs.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AllocationError {
    /// Thruster count outside `1..=MAX_THRUSTERS`.
    #[error("{0} thrusters: the allocator takes 1 to {MAX_THRUSTERS}")]
    ThrusterCount(usize),
    /// `columns` and `max_thrust_n` differ in length.
    #[error("{columns} torque columns but {limits} thrust limits")]
    LengthMismatch {
        /// Number of torque columns.
        columns: usize,
        /// Number of thrust limits.
        limits: usize,
    },
    /// A torque column `d_i × e_i` has a non-finite entry.
    #[error("thruster {index}: torque column {value:?} m is not finite")]
    NonFiniteColumn {
        /// Thruster index, from 0.
        index: usize,
        /// The column, m.
        value: [f64; 3],
    },
    /// A thrust limit is negative, NaN or infinite.
    #[error("thruster {index}: max thrust {value} N must be finite and >= 0")]
    InvalidMaxThrust {
        /// Thruster index, from 0.
        index: usize,
        /// The limit, N.
        value: f64,
    },
    /// The torques the thrusters can make are outside the range the least-squares stage
    /// computes in: its column scale `max_i |b_i| F_max,i` is below [`TORQUE_SCALE_RANGE_N_M`]`.0`
    /// or above `.1` (squares of the columns would underflow or overflow), or the columns'
    /// singular value decomposition did not converge.
    #[error(
        "the largest torque a thruster can make, |d x e| F_max = {scale:e} N m, is outside \
         {:e} to {:e} N m, the range the allocator computes in: check the thruster positions \
         and max_thrust_n",
        TORQUE_SCALE_RANGE_N_M.0,
        TORQUE_SCALE_RANGE_N_M.1
    )]
    TorqueScale {
        /// The largest `|b_i| F_max,i`, N m.
        scale: f64,
    },
    /// `MinimumThrust` asked for a layout that is not 4 thrusters.
    #[error("minimum-thrust allocation needs exactly 4 thrusters, got {0} (use least_squares)")]
    MinimumThrustCount(usize),
    /// `MinimumThrust` asked for torque columns of rank below 3.
    #[error(
        "minimum-thrust allocation needs torque columns of rank 3 (a unique null-space line); \
         the 3x3 minors are all below 1e-12 of the column scale cubed \
         (largest |minor| {largest_minor:e} m^3): use least_squares"
    )]
    MinimumThrustRank {
        /// Largest 3 × 3 minor of `B` in magnitude, m³.
        largest_minor: f64,
    },
}

/// Status of a least-squares variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Lower,
    Upper,
    /// Free in stage 1, basic in stage 2.
    Free,
}

/// Data of the closed form (4 thrusters, rank 3), computed once.
#[derive(Debug, Clone)]
struct ClosedForm {
    b: Matrix3x4<f64>,
    pinv: Matrix4x3<f64>,
    positive_null: Option<Vector4<f64>>,
    max: Vector4<f64>,
    all_zero_limits: bool,
}

/// Scaled least-squares problem (`x_i = F_i / F_max,i`), computed once.
#[derive(Debug, Clone)]
struct LeastSquaresData {
    /// Number of thrusters that can act (positive limit, non-zero column).
    k: usize,
    /// Thruster index of each acting variable.
    index: [usize; MAX_THRUSTERS],
    /// `b_i F_max,i / s`: torque at full thrust, scaled so the longest column has norm 1.
    a: [Vector3<f64>; MAX_THRUSTERS],
    /// `F_max,i / max F_max`: stage-2 cost per unit of `x_i`.
    cost: [f64; MAX_THRUSTERS],
    /// `s`, N m.
    torque_scale: f64,
    /// Rows `0..rank` hold an orthonormal basis of the range of `B`; the rest are zero.
    range_basis: Matrix3<f64>,
    rank: usize,
}

/// Allocates torque demands to 1..=[`MAX_THRUSTERS`] thrusters. Built once per run
/// ([`Allocator::new`] may allocate); [`Allocator::allocate`] does not.
#[derive(Debug, Clone)]
pub struct Allocator {
    n: usize,
    method: AllocationMethod,
    columns: [Vector3<f64>; MAX_THRUSTERS],
    max_thrust_n: [f64; MAX_THRUSTERS],
    closed: Option<ClosedForm>,
    ls: LeastSquaresData,
    last_iterations: usize,
}

/// Relative threshold on the 3 × 3 minors for rank 3, as in `ThrusterGeometry::null_vector`.
const MINOR_RANK_TOL: f64 = 1e-12;
/// Singular values of `B` below this fraction of the largest count as zero in stage 2.
const RANGE_RANK_TOL: f64 = 1e-9;

/// Null vector of a 3 × 4 matrix (`ThrusterGeometry::null_vector` is this); also returns
/// the largest minor magnitude (for the error message).
pub(crate) fn null_vector(b: &Matrix3x4<f64>) -> (Option<Vector4<f64>>, f64) {
    let minor = |skip: usize| {
        let cols: [usize; 3] = match skip {
            0 => [1, 2, 3],
            1 => [0, 2, 3],
            2 => [0, 1, 3],
            _ => [0, 1, 2],
        };
        Matrix3::from_fn(|r, c| b[(r, cols[c])]).determinant()
    };
    let n = Vector4::new(minor(0), -minor(1), minor(2), -minor(3));
    let scale = n.amax();
    let col_scale = b.amax();
    if scale.is_nan() || scale <= MINOR_RANK_TOL * col_scale * col_scale * col_scale {
        return (None, scale);
    }
    let n = n / scale;
    (Some(if n.sum() < 0.0 { -n } else { n }), scale)
}

impl Allocator {
    /// Builds the allocator for torque columns `columns[i] = d_i × e_i` (m) and thrust limits
    /// `max_thrust_n[i]` (N, finite, ≥ 0; a zero limit switches that thruster off).
    ///
    /// # Errors
    /// [`AllocationError`] for a count outside `1..=MAX_THRUSTERS`, mismatched lengths, a
    /// non-finite column, an invalid limit, a torque scale outside
    /// [`TORQUE_SCALE_RANGE_N_M`], or `MinimumThrust` on a layout that is not 4 thrusters of
    /// rank 3.
    pub fn new(
        columns: &[Vector3<f64>],
        max_thrust_n: &[f64],
        method: AllocationMethod,
    ) -> Result<Self, AllocationError> {
        let n = columns.len();
        if n == 0 || n > MAX_THRUSTERS {
            return Err(AllocationError::ThrusterCount(n));
        }
        if max_thrust_n.len() != n {
            return Err(AllocationError::LengthMismatch { columns: n, limits: max_thrust_n.len() });
        }
        for (index, c) in columns.iter().enumerate() {
            if c.iter().any(|v| !v.is_finite()) {
                return Err(AllocationError::NonFiniteColumn { index, value: [c.x, c.y, c.z] });
            }
        }
        for (index, &value) in max_thrust_n.iter().enumerate() {
            if !(value.is_finite() && value >= 0.0) {
                return Err(AllocationError::InvalidMaxThrust { index, value });
            }
        }
        let mut cols = [Vector3::zeros(); MAX_THRUSTERS];
        cols[..n].copy_from_slice(columns);
        let mut max = [0.0; MAX_THRUSTERS];
        max[..n].copy_from_slice(max_thrust_n);

        let closed = if n == 4 {
            let b = Matrix3x4::from_fn(|r, c| cols[c][r]);
            let bbt: Matrix3<f64> = b * b.transpose();
            let pinv = bbt.try_inverse().map(|inv| b.transpose() * inv);
            let (null, largest_minor) = null_vector(&b);
            match (pinv, null) {
                (Some(pinv), Some(null)) => Some(ClosedForm {
                    b,
                    pinv,
                    positive_null: Some(null).filter(|v| v.min() > 1e-9),
                    max: Vector4::from_fn(|i, _| max[i]),
                    all_zero_limits: max[..4].iter().all(|&v| v == 0.0),
                }),
                _ if method == AllocationMethod::MinimumThrust => {
                    return Err(AllocationError::MinimumThrustRank { largest_minor });
                }
                _ => None,
            }
        } else if method == AllocationMethod::MinimumThrust {
            return Err(AllocationError::MinimumThrustCount(n));
        } else {
            None
        };
        let resolved = match method {
            AllocationMethod::Auto => {
                if closed.as_ref().is_some_and(|c| c.positive_null.is_some()) {
                    AllocationMethod::MinimumThrust
                } else {
                    AllocationMethod::LeastSquares
                }
            }
            m => m,
        };
        Ok(Self {
            n,
            method: resolved,
            columns: cols,
            max_thrust_n: max,
            closed,
            ls: LeastSquaresData::new(&cols[..n], &max[..n])?,
            last_iterations: 0,
        })
    }

    /// The method in use: `MinimumThrust` or `LeastSquares` (never `Auto`).
    pub fn method(&self) -> AllocationMethod {
        self.method
    }

    /// Number of thrusters.
    pub fn thruster_count(&self) -> usize {
        self.n
    }

    /// Active-set iterations (BVLS steps plus simplex pivots) of the last least-squares
    /// allocation; 0 for the closed form.
    pub fn last_iterations(&self) -> usize {
        self.last_iterations
    }

    /// `B F`, N m, for thrusts `thrust_n` (N, length = thruster count).
    pub fn torque(&self, thrust_n: &[f64]) -> Vector3<f64> {
        let mut t = Vector3::zeros();
        for (c, &f) in self.columns[..self.n].iter().zip(thrust_n) {
            t += c * f;
        }
        t
    }

    /// Thrusts (N) for the body-axis torque request `torque_ref_n_m` (N m), written into
    /// `thrust_n`, each within `[0, max_thrust_n[i]]`. Does not allocate.
    ///
    /// # Panics
    /// If `thrust_n.len()` is not the thruster count.
    pub fn allocate(&mut self, torque_ref_n_m: &Vector3<f64>, thrust_n: &mut [f64]) -> AllocationOutcome {
        assert_eq!(thrust_n.len(), self.n, "thrust_n must have one entry per thruster");
        if self.method == AllocationMethod::MinimumThrust {
            let closed = self.closed.as_ref().expect("MinimumThrust is resolved only with closed-form data");
            let (f, achieved, saturated) = closed.allocate(torque_ref_n_m);
            thrust_n.copy_from_slice(f.as_slice());
            self.last_iterations = 0;
            return AllocationOutcome {
                achieved_torque_n_m: achieved,
                unmet_torque_n_m: torque_ref_n_m - achieved,
                saturated,
            };
        }
        thrust_n.fill(0.0);
        if torque_ref_n_m.iter().any(|v| !v.is_finite()) {
            self.last_iterations = 0;
            return AllocationOutcome {
                achieved_torque_n_m: Vector3::zeros(),
                unmet_torque_n_m: *torque_ref_n_m,
                saturated: true,
            };
        }
        let mut x = [0.0; MAX_THRUSTERS];
        self.last_iterations = self.ls.solve(torque_ref_n_m, &mut x);
        for v in 0..self.ls.k {
            let i = self.ls.index[v];
            thrust_n[i] = (x[v] * self.max_thrust_n[i]).clamp(0.0, self.max_thrust_n[i]);
        }
        let achieved = self.torque(thrust_n);
        let unmet = torque_ref_n_m - achieved;
        AllocationOutcome {
            achieved_torque_n_m: achieved,
            unmet_torque_n_m: unmet,
            saturated: unmet.norm() > 1e-9 * torque_ref_n_m.norm(),
        }
    }
}

impl ClosedForm {
    /// The paper's scheme with per-thruster limits (module docs); for equal limits
    /// bit-identical to it as defined (tests/allocation.rs).
    fn allocate(&self, torque_ref_n_m: &Vector3<f64>) -> (Vector4<f64>, Vector3<f64>, bool) {
        let requested_nonzero = torque_ref_n_m.iter().any(|&v| v != 0.0);
        if self.all_zero_limits || torque_ref_n_m.iter().any(|v| !v.is_finite()) {
            return (Vector4::zeros(), Vector3::zeros(), requested_nonzero);
        }
        let f0 = self.pinv * torque_ref_n_m;
        let (mut f, mut saturated) = if let Some(n) = self.positive_null {
            let lambda = (0..4).map(|i| -f0[i] / n[i]).fold(f64::NEG_INFINITY, f64::max);
            // Round-off can leave -1e-20 where an exact zero belongs.
            ((f0 + lambda * n).map(|v| v.max(0.0)), false)
        } else {
            let clipped = f0.map(|v| v.max(0.0));
            let changed = clipped != f0;
            (clipped, changed)
        };
        // Smallest scale factor over the thrusters above their own limit. For equal limits
        // F_max it is F_max / max F_i exactly (correctly rounded division is monotone), the
        // paper's factor.
        let mut scale = f64::INFINITY;
        for i in 0..4 {
            if f[i] > self.max[i] {
                scale = scale.min(self.max[i] / f[i]);
            }
        }
        if scale < f64::INFINITY {
            f *= scale;
            // Guard the bound against the last-bit rounding of the product.
            f = f.zip_map(&self.max, f64::min);
            saturated = true;
        }
        (f, self.b * f, saturated)
    }
}

/// Thin QR of up to 3 columns in R³ by Gram–Schmidt, orthogonalised twice.
struct SmallQr {
    q: [Vector3<f64>; 3],
    r: Matrix3<f64>,
    k: usize,
}

impl SmallQr {
    fn new() -> Self {
        Self { q: [Vector3::zeros(); 3], r: Matrix3::zeros(), k: 0 }
    }

    /// Appends a column; `false` (and nothing changed) if it is numerically in the span of the
    /// previous ones (orthogonal part ≤ 1e-10 of its norm) or 3 are already held.
    fn push(&mut self, a: &Vector3<f64>) -> bool {
        if self.k == 3 {
            return false;
        }
        let mut v = *a;
        let mut h = [0.0; 3];
        for _ in 0..2 {
            for p in 0..self.k {
                let d = self.q[p].dot(&v);
                h[p] += d;
                v -= self.q[p] * d;
            }
        }
        let norm = v.norm();
        if norm.is_nan() || norm <= 1e-10 * a.norm() {
            return false;
        }
        for (p, &hp) in h.iter().enumerate().take(self.k) {
            self.r[(p, self.k)] = hp;
        }
        self.r[(self.k, self.k)] = norm;
        self.q[self.k] = v / norm;
        self.k += 1;
        true
    }

    /// Least-squares coefficients `z` (first `k` entries) of `rhs` on the columns.
    fn solve(&self, rhs: &Vector3<f64>) -> [f64; 3] {
        let mut z = [0.0; 3];
        for p in (0..self.k).rev() {
            let mut s = self.q[p].dot(rhs);
            for (c, &zc) in z.iter().enumerate().take(self.k).skip(p + 1) {
                s -= self.r[(p, c)] * zc;
            }
            z[p] = s / self.r[(p, p)];
        }
        z
    }
}

impl LeastSquaresData {
    fn new(columns: &[Vector3<f64>], max_thrust_n: &[f64]) -> Result<Self, AllocationError> {
        let mut index = [0; MAX_THRUSTERS];
        let mut a = [Vector3::zeros(); MAX_THRUSTERS];
        let mut cost = [0.0; MAX_THRUSTERS];
        let mut k = 0;
        for (i, (c, &m)) in columns.iter().zip(max_thrust_n).enumerate() {
            if m > 0.0 && c.iter().any(|&v| v != 0.0) {
                index[k] = i;
                a[k] = c * m;
                cost[k] = m;
                k += 1;
            }
        }
        // The range check on `|b_i| F_max,i` (which does not underflow where the norm of the
        // product would), before the norms of the products are taken.
        let reach = (0..k).map(|v| columns[index[v]].norm() * max_thrust_n[index[v]]).fold(0.0, f64::max);
        if k > 0 && !(TORQUE_SCALE_RANGE_N_M.0..=TORQUE_SCALE_RANGE_N_M.1).contains(&reach) {
            return Err(AllocationError::TorqueScale { scale: reach });
        }
        let torque_scale = a[..k].iter().map(Vector3::norm).fold(0.0, f64::max);
        let cost_scale = cost[..k].iter().copied().fold(0.0, f64::max);
        for v in 0..k {
            a[v] /= torque_scale;
            cost[v] /= cost_scale;
            // Ties between minimum-propellant solutions go to the lower thruster index (the
            // module docs, "Ties").
            cost[v] *= 1.0 + TIE_BREAK * v as f64;
        }
        // Orthonormal basis of range(B): left singular vectors of the scaled columns with
        // singular values above RANGE_RANK_TOL of the largest (an SVD of the 3 x k matrix, not
        // an eigen-decomposition of A Aᵀ, whose round-off of ε σ_max² would hide a rank drop).
        // Built once, so the dynamic matrix is fine here.
        let mut range_basis = Matrix3::zeros();
        let mut rank = 0;
        if k > 0 {
            // nalgebra's `svd` is this with no iteration limit (same eps), bit for bit.
            let svd = DMatrix::from_fn(3, k, |r, c| a[c][r])
                .try_svd(true, false, f64::EPSILON, SVD_MAX_ITERATIONS)
                .ok_or(AllocationError::TorqueScale { scale: reach })?;
            let u = svd.u.expect("requested");
            let smax = svd.singular_values.max();
            for (e, &sv) in svd.singular_values.iter().enumerate() {
                if sv > RANGE_RANK_TOL * smax {
                    for c in 0..3 {
                        range_basis[(rank, c)] = u[(c, e)];
                    }
                    rank += 1;
                }
            }
        }
        Ok(Self {
            k,
            index,
            a,
            cost,
            torque_scale: if k > 0 { torque_scale } else { 1.0 },
            range_basis,
            rank,
        })
    }

    /// Stage 1 then stage 2 for `torque_ref` (N m, finite); `x` gets the scaled thrusts of the
    /// acting variables. Returns the iteration count.
    fn solve(&self, torque_ref: &Vector3<f64>, x: &mut [f64; MAX_THRUSTERS]) -> usize {
        let k = self.k;
        if k == 0 || torque_ref.iter().all(|&v| v == 0.0) {
            return 0;
        }
        let m = torque_ref / self.torque_scale;
        let mut status = [Bound::Lower; MAX_THRUSTERS];
        let mut iterations = self.bvls(&m, x, &mut status);
        iterations += self.min_total(x, &mut status);
        iterations
    }

    fn product(&self, x: &[f64; MAX_THRUSTERS]) -> Vector3<f64> {
        let mut t = Vector3::zeros();
        for v in 0..self.k {
            t += self.a[v] * x[v];
        }
        t
    }

    /// Stage 1: BVLS from all thrusters off. Returns the number of outer iterations.
    #[allow(clippy::too_many_lines)]
    fn bvls(
        &self,
        m: &Vector3<f64>,
        x: &mut [f64; MAX_THRUSTERS],
        status: &mut [Bound; MAX_THRUSTERS],
    ) -> usize {
        let k = self.k;
        let mut free = [0usize; 3];
        let mut nfree = 0;
        let mut skip = [false; MAX_THRUSTERS];
        let max_outer = 4 * k + 20;
        let mut outer = 0;
        while outer < max_outer {
            outer += 1;
            let t = self.product(x);
            let r = m - t;
            let scale = m.norm() + (0..k).map(|v| self.a[v].norm() * x[v]).sum::<f64>();
            // Round-off in w is about k ε scale; 1e-13 keeps a wide margin above it.
            let tol = 1e-13 * scale;
            let mut best = None;
            let mut best_w = tol;
            for v in 0..k {
                if skip[v] {
                    continue;
                }
                let w = self.a[v].dot(&r);
                let gain = match status[v] {
                    Bound::Lower => w,
                    Bound::Upper => -w,
                    Bound::Free => continue,
                };
                if gain > best_w {
                    best_w = gain;
                    best = Some(v);
                }
            }
            let Some(j) = best else { break };
            if nfree == 3 {
                skip[j] = true;
                continue;
            }
            let from = status[j];
            free[nfree] = j;
            nfree += 1;
            status[j] = Bound::Free;
            let mut first = true;
            loop {
                // Right-hand side for the free variables: the request less the bound ones.
                let mut rhs = *m;
                for v in 0..k {
                    if status[v] != Bound::Free {
                        rhs -= self.a[v] * x[v];
                    }
                }
                let mut qr = SmallQr::new();
                let independent = free[..nfree].iter().all(|&v| qr.push(&self.a[v]));
                let z = qr.solve(&rhs);
                let pos_j = free[..nfree].iter().position(|&v| v == j);
                if first {
                    first = false;
                    let wrong_way = match pos_j {
                        Some(p) => match from {
                            Bound::Lower => z[p].is_nan() || z[p] <= 0.0,
                            _ => z[p].is_nan() || z[p] >= 1.0,
                        },
                        None => false,
                    };
                    if !independent || wrong_way {
                        // Round-off: j cannot improve the fit after all. Put it back.
                        nfree -= 1;
                        status[j] = from;
                        skip[j] = true;
                        break;
                    }
                } else if !independent {
                    break;
                }
                if z[..nfree].iter().all(|&v| (0.0..=1.0).contains(&v)) {
                    for p in 0..nfree {
                        x[free[p]] = z[p];
                    }
                    skip = [false; MAX_THRUSTERS];
                    break;
                }
                // Step towards z until the first free variable reaches a bound.
                let mut alpha = 1.0;
                let mut hit = 0;
                for p in 0..nfree {
                    let xv = x[free[p]];
                    let step = if z[p] < 0.0 {
                        xv / (xv - z[p])
                    } else if z[p] > 1.0 {
                        (1.0 - xv) / (z[p] - xv)
                    } else {
                        continue;
                    };
                    if step < alpha {
                        alpha = step;
                        hit = p;
                    }
                }
                let mut keep = 0;
                for p in 0..nfree {
                    let v = free[p];
                    let mut xv = x[v] + alpha * (z[p] - x[v]);
                    if p == hit {
                        xv = if z[p] < 0.0 { 0.0 } else { 1.0 };
                    }
                    if xv <= 0.0 {
                        x[v] = 0.0;
                        status[v] = Bound::Lower;
                    } else if xv >= 1.0 {
                        x[v] = 1.0;
                        status[v] = Bound::Upper;
                    } else {
                        x[v] = xv;
                        free[keep] = v;
                        keep += 1;
                    }
                }
                nfree = keep;
                skip = [false; MAX_THRUSTERS];
                if nfree == 0 {
                    break;
                }
            }
        }
        outer
    }

    /// Stage 2: bounded-variable primal simplex for `min Σ cost_v x_v` subject to
    /// `U A x = U A x*` and `0 ≤ x ≤ 1`, started from the stage-1 point. Leaves `x` at the
    /// stage-1 point if no basis can be formed or the torque drifts. Returns the pivots.
    #[allow(clippy::too_many_lines)]
    fn min_total(&self, x: &mut [f64; MAX_THRUSTERS], status: &mut [Bound; MAX_THRUSTERS]) -> usize {
        let k = self.k;
        let r = self.rank;
        if r == 0 {
            return 0;
        }
        let e = |v: usize| self.range_basis * self.a[v];
        let target = self.product(x);
        let rhs = self.range_basis * target;
        // Basis: the stage-1 free variables, completed with bound ones (Gram–Schmidt test).
        let mut basis = [usize::MAX; 3];
        let mut nb = 0;
        let mut qr = SmallQr::new();
        for pass in 0..2 {
            for v in 0..k {
                if nb == r {
                    break;
                }
                let wanted = if pass == 0 { status[v] == Bound::Free } else { status[v] != Bound::Free };
                if wanted && qr.push(&e(v)) {
                    basis[nb] = v;
                    nb += 1;
                    status[v] = Bound::Free;
                }
            }
        }
        if nb < r {
            return 0;
        }
        let x_stage1 = *x;
        let status_stage1 = *status;
        let basis_matrix = |basis: &[usize; 3]| {
            let mut mtx = Matrix3::identity();
            for (p, &v) in basis.iter().enumerate().take(r) {
                mtx.set_column(p, &e(v));
            }
            mtx
        };
        let max_pivots = 10 * k + 50;
        let mut pivots = 0;
        let mut ok = false;
        while pivots < max_pivots {
            let bm = basis_matrix(&basis);
            let lu = bm.lu();
            let lut = bm.transpose().lu();
            // Basic values from the non-basic ones.
            let mut b = rhs;
            for v in 0..k {
                if status[v] != Bound::Free {
                    b -= e(v) * x[v];
                }
            }
            let Some(xb) = lu.solve(&b) else { break };
            for p in 0..r {
                x[basis[p]] = xb[p];
            }
            let mut cb = Vector3::zeros();
            for p in 0..r {
                cb[p] = self.cost[basis[p]];
            }
            let Some(y) = lut.solve(&cb) else { break };
            // Entering variable, Bland's rule (smallest index that improves).
            let tol = 1e-12;
            let mut entering = None;
            for v in 0..k {
                let d = self.cost[v] - y.dot(&e(v));
                let improves = match status[v] {
                    Bound::Lower => d < -tol,
                    Bound::Upper => d > tol,
                    Bound::Free => false,
                };
                if improves {
                    entering = Some(v);
                    break;
                }
            }
            let Some(j) = entering else {
                ok = true;
                break;
            };
            pivots += 1;
            let sigma = if status[j] == Bound::Lower { 1.0 } else { -1.0 };
            let Some(g) = lu.solve(&e(j)) else { break };
            // Ratio test: the entering variable's own range (a bound flip), then the basics.
            let mut theta = 1.0;
            let mut leave: Option<(usize, Bound)> = None;
            for p in 0..r {
                let gp = sigma * g[p];
                let xv = x[basis[p]];
                let (lim, to) = if gp > 1e-12 {
                    (xv / gp, Bound::Lower)
                } else if gp < -1e-12 {
                    ((1.0 - xv) / -gp, Bound::Upper)
                } else {
                    continue;
                };
                let lim = lim.max(0.0);
                let better = match leave {
                    None => lim < theta,
                    Some((q, _)) => lim < theta || (lim == theta && basis[p] < basis[q]),
                };
                if better {
                    theta = lim;
                    leave = Some((p, to));
                }
            }
            x[j] += sigma * theta;
            if let Some((p, to)) = leave {
                let out = basis[p];
                x[out] = if to == Bound::Lower { 0.0 } else { 1.0 };
                status[out] = to;
                basis[p] = j;
                status[j] = Bound::Free;
            } else {
                x[j] = if sigma > 0.0 { 1.0 } else { 0.0 };
                status[j] = if sigma > 0.0 { Bound::Upper } else { Bound::Lower };
            }
        }
        // Keep the result only if it is feasible and reproduces the stage-1 torque.
        let feasible = (0..k).all(|v| x[v] > -1e-12 && x[v] < 1.0 + 1e-12);
        let drift = (self.product(x) - target).norm();
        let bound = 1e-13 * (target.norm() + (0..k).map(|v| self.a[v].norm() * x[v].abs()).sum::<f64>());
        if !(ok && feasible && drift <= bound) {
            *x = x_stage1;
            *status = status_stage1;
        }
        for v in x.iter_mut().take(k) {
            *v = v.clamp(0.0, 1.0);
        }
        pivots
    }
}
