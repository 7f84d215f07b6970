//! Tests of `vlm_core::attitude` against independent truths: analytic torque-free motion,
//! conservation laws, nalgebra's quaternion algebra, elementary rotation matrices and the
//! linear solution of the closed PD loop.

// Exact float comparisons below are intended (defaults, untouched rows).
#![allow(clippy::float_cmp)]

use std::f64::consts::PI;

use nalgebra::{Matrix3, Matrix3x4, Quaternion, Rotation3, SVector, UnitQuaternion, Vector3, Vector4};
use vlm_core::attitude::{
    AllocationMethod, Allocator, AttitudePd, DEFAULT_MAX_THRUST_N, EulerZyx, RigidBody, RigidBodyParams,
    STATE_DIM, ThrusterGeometry, pack_state, quaternion, unpack_state,
};

type State = SVector<f64, STATE_DIM>;

/// Classical fixed-step RK4, local to the tests (independent of the crate's integrators).
fn rk4_step<F: Fn(f64, &State) -> State>(f: &F, t: f64, y: &State, h: f64) -> State {
    let k1 = f(t, y);
    let k2 = f(t + 0.5 * h, &(y + k1 * (0.5 * h)));
    let k3 = f(t + 0.5 * h, &(y + k2 * (0.5 * h)));
    let k4 = f(t + h, &(y + k3 * h));
    y + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// Integrates `n` steps of size `h` from `t0`, calling `observe(t, y)` after every step.
fn integrate<F: Fn(f64, &State) -> State, O: FnMut(f64, &State)>(
    f: &F,
    y0: State,
    h: f64,
    n: usize,
    mut observe: O,
) -> State {
    let mut y = y0;
    for k in 0..n {
        let t = k as f64 * h;
        y = rk4_step(f, t, &y, h);
        observe(t + h, &y);
    }
    y
}

/// Same attitude up to the sign ambiguity q ~ -q.
fn quat_distance(a: &Vector4<f64>, b: &Vector4<f64>) -> f64 {
    (a - b).norm().min((a + b).norm())
}

/// Deterministic, well-spread unit directions (Fibonacci sphere).
/// The paper's closed form as the allocator computes it ([`AllocationMethod::MinimumThrust`]
/// on `g`'s columns, one limit for all four): thrusts, achieved torque, saturated.
fn allocate(g: &ThrusterGeometry, m: &Vector3<f64>, max_thrust_n: f64) -> (Vector4<f64>, Vector3<f64>, bool) {
    let b = g.torque_matrix();
    let columns: Vec<Vector3<f64>> = (0..4).map(|i| b.column(i).into_owned()).collect();
    let mut a =
        Allocator::new(&columns, &[max_thrust_n; 4], AllocationMethod::MinimumThrust).expect("rank 3");
    let mut f = [0.0; 4];
    let out = a.allocate(m, &mut f);
    (Vector4::from(f), out.achieved_torque_n_m, out.saturated)
}

fn sphere_directions(n: usize) -> Vec<Vector3<f64>> {
    let golden = PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            Vector3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect()
}

fn nalgebra_quat(q: &Vector4<f64>) -> Quaternion<f64> {
    Quaternion::new(q[0], q[1], q[2], q[3])
}

// ---------------------------------------------------------------------------------------
// Quaternion algebra and kinematics (10)
// ---------------------------------------------------------------------------------------

#[test]
fn quaternion_product_and_rotation_match_nalgebra() {
    let qa = quaternion::normalize(&Vector4::new(0.3, -0.5, 0.7, 0.2));
    let qb = quaternion::normalize(&Vector4::new(-0.1, 0.4, 0.25, -0.9));
    let p = quaternion::product(&qa, &qb);
    let p_na = nalgebra_quat(&qa) * nalgebra_quat(&qb);
    // Truth: nalgebra's algebra. Here and below in this test, unit quaternions and O(1)
    // vectors agree to round-off: a few ulp (measured 0 to 5.0e-16; limits 1e-15, 1e-14).
    assert!((p - Vector4::new(p_na.w, p_na.i, p_na.j, p_na.k)).norm() < 1e-15);

    // Hamilton: i j = k.
    let i = Vector4::new(0.0, 1.0, 0.0, 0.0);
    let j = Vector4::new(0.0, 0.0, 1.0, 0.0);
    assert_eq!(quaternion::product(&i, &j), Vector4::new(0.0, 0.0, 0.0, 1.0));

    let v = Vector3::new(0.3, -1.2, 2.5);
    let uq = UnitQuaternion::from_quaternion(nalgebra_quat(&qa));
    assert!((quaternion::rotate(&qa, &v) - uq * v).norm() < 1e-14);
    assert!((quaternion::rotation_matrix(&qa) - uq.to_rotation_matrix().into_inner()).norm() < 1e-15);
    assert!((quaternion::rotate_inverse(&qa, &quaternion::rotate(&qa, &v)) - v).norm() < 1e-14);
    assert!((quaternion::from_unit_quaternion(&quaternion::to_unit_quaternion(&qa)) - qa).norm() < 1e-15);

    // Inverse and conjugate.
    let q_raw = Vector4::new(0.6, -1.0, 0.2, 0.4);
    let id = quaternion::product(&q_raw, &quaternion::inverse(&q_raw));
    assert!((id - quaternion::IDENTITY).norm() < 1e-15);
    assert_eq!(quaternion::conjugate(&q_raw), Vector4::new(0.6, 1.0, -0.2, -0.4));
    assert!((quaternion::normalize(&q_raw).norm() - 1.0).abs() < 1e-15);
    // No rotation in, no valid rotation out: a zero or NaN quaternion stays NaN (it was
    // once turned into the identity, so a diverged run logged 0 deg).
    assert!(quaternion::normalize(&Vector4::zeros()).iter().all(|v| v.is_nan()));
    assert!(quaternion::normalize(&Vector4::new(f64::NAN, 1.0, 0.0, 0.0)).iter().all(|v| v.is_nan()));
    assert!(quaternion::to_euler_zyx(&Vector4::repeat(f64::NAN)).roll_rad.is_nan());
}

#[test]
fn axis_angle_rotates_right_handed() {
    // +90 deg about z takes x to y.
    let q = quaternion::from_axis_angle(&Vector3::new(0.0, 0.0, 2.0), PI / 2.0);
    // Truth: the exact rotation, to round-off (measured 0 to 2.3e-16, limit 1e-15).
    assert!((quaternion::rotate(&q, &Vector3::x()) - Vector3::y()).norm() < 1e-15);
    let (axis, angle) = quaternion::to_axis_angle(&q);
    assert!((axis - Vector3::z()).norm() < 1e-15 && (angle - PI / 2.0).abs() < 1e-15);
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), PI / 2.0);
    assert!((quaternion::rotation_matrix(&q) - r.into_inner()).norm() < 1e-15);
}

#[test]
fn kinematics_is_half_omega_matrix_and_body_rate_product() {
    let q = quaternion::normalize(&Vector4::new(0.9, 0.1, -0.3, 0.2));
    let w = Vector3::new(0.2, -0.7, 1.1);
    let kin = quaternion::kinematics(&q, &w);
    let by_matrix = 0.5 * quaternion::omega_matrix(&w) * q;
    let by_product = 0.5 * quaternion::product(&q, &Vector4::new(0.0, w[0], w[1], w[2]));
    // Truth: the same sums in another order: about an ulp of the ~0.6 components (measured
    // 0, limit 1e-16).
    assert!((kin - by_matrix).norm() < 1e-16);
    assert!((kin - by_product).norm() < 1e-16);
    // The paper's printed matrix (eq. (10)), entered literally.
    let (x, y, z) = (w[0], w[1], w[2]);
    let paper = nalgebra::Matrix4::new(0.0, -x, -y, -z, x, 0.0, z, -y, y, -z, 0.0, x, z, y, -x, 0.0);
    assert_eq!(quaternion::omega_matrix(&w), paper);
}

#[test]
fn constant_body_rate_gives_rotation_at_that_rate() {
    // Pure kinematics: q' = 1/2 q ⊗ [0, ω] with constant ω has q(t) = q0 ⊗ exp(ω t / 2).
    // A missing 1/2 (as printed in eq. (10)) would turn at twice the rate.
    let w = Vector3::new(0.05, -0.02, 0.1);
    let q0 = quaternion::from_euler_zyx(&EulerZyx::new(0.3, -0.2, 0.5));
    let f = |_t: f64, y: &State| {
        let (q, _) = unpack_state(y);
        pack_state(&quaternion::kinematics(&q, &w), &Vector3::zeros())
    };
    let (h, n) = (0.01, 10_000);
    let y = integrate(&f, pack_state(&q0, &w), h, n, |_, _| {});
    let t = h * n as f64;
    let exact = quaternion::product(&q0, &quaternion::from_axis_angle(&w, w.norm() * t));
    // Truth: the exact rotation. RK4's truncation at h |w| / 2 = 6e-4 is ~1e-18 a step, so
    // 10^4 steps leave round-off (measured 8.1e-15; limit 1e-12, was 1e-10).
    assert!(quat_distance(&unpack_state(&y).0, &exact) < 1e-12);
}

// ---------------------------------------------------------------------------------------
// Euler angles
// ---------------------------------------------------------------------------------------

#[test]
fn euler_zyx_round_trips_and_matches_elementary_rotations() {
    let mut checked = 0;
    for iy in -4..=4 {
        for ip in -3..=3 {
            for ir in -4..=4 {
                let e = EulerZyx::new(f64::from(iy) * 0.74, f64::from(ip) * 0.49, f64::from(ir) * 0.77);
                let q = quaternion::from_euler_zyx(&e);
                // Truths below to round-off: measured |q| - 1 2.2e-16 (limit 1e-15), the
                // compositions up to 1.0e-15 (limits 1e-14), the angles up to 3.8e-15 (limit
                // 1e-12: asin is ill-conditioned at the |pitch| = 1.47 rad used) and back to q
                // 1.9e-15 (limit 1e-13).
                assert!((q.norm() - 1.0).abs() < 1e-15);

                // Independent truth 1: q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll).
                let qz = quaternion::from_axis_angle(&Vector3::z(), e.yaw_rad);
                let qy = quaternion::from_axis_angle(&Vector3::y(), e.pitch_rad);
                let qx = quaternion::from_axis_angle(&Vector3::x(), e.roll_rad);
                let composed = quaternion::product(&qz, &quaternion::product(&qy, &qx));
                assert!((q - composed).norm() < 1e-14);

                // Independent truth 2: R = Rz Ry Rx from elementary matrices, and nalgebra's
                // from_euler_angles(roll, pitch, yaw) (same sequence).
                let r = Rotation3::from_axis_angle(&Vector3::z_axis(), e.yaw_rad)
                    * Rotation3::from_axis_angle(&Vector3::y_axis(), e.pitch_rad)
                    * Rotation3::from_axis_angle(&Vector3::x_axis(), e.roll_rad);
                assert!((quaternion::rotation_matrix(&q) - r.into_inner()).norm() < 1e-14);
                let na = UnitQuaternion::from_euler_angles(e.roll_rad, e.pitch_rad, e.yaw_rad);
                assert!(quat_distance(&q, &quaternion::from_unit_quaternion(&na)) < 1e-14);

                // Round trip angles -> q -> angles (inside the principal ranges).
                let back = quaternion::to_euler_zyx(&q);
                assert!((back.yaw_rad - e.yaw_rad).abs() < 1e-12, "{e:?} -> {back:?}");
                assert!((back.pitch_rad - e.pitch_rad).abs() < 1e-12, "{e:?} -> {back:?}");
                assert!((back.roll_rad - e.roll_rad).abs() < 1e-12, "{e:?} -> {back:?}");
                // And q -> angles -> q.
                assert!(quat_distance(&back.to_quaternion(), &q) < 1e-13);
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 9 * 7 * 9);

    // A non-unit, sign-flipped quaternion still maps to the same angles.
    let e = EulerZyx::new(1.0, 0.4, -2.0);
    let q = -3.0 * quaternion::from_euler_zyx(&e);
    let back = quaternion::to_euler_zyx(&q);
    // As above (measured up to 5.6e-17).
    assert!((back.yaw_rad - 1.0).abs() < 1e-12);
    assert!((back.pitch_rad - 0.4).abs() < 1e-12);
    assert!((back.roll_rad + 2.0).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------
// Rigid body (8): torque-free motion and conservation laws
// ---------------------------------------------------------------------------------------

#[test]
fn rigid_body_defaults_are_the_paper_pocketqube() {
    let body = RigidBody::default();
    assert_eq!(body.mass_kg(), 0.5);
    assert_eq!(*body.inertia_kg_m2(), Matrix3::from_diagonal(&Vector3::new(1.0e-3, 1.0e-3, 2.083e-4)));
    // Round-off (measured 1.9e-16, limit 1e-12).
    assert!((body.inertia_kg_m2() * body.inertia_inv_per_kg_m2() - Matrix3::identity()).norm() < 1e-12);
    assert_eq!(body.params().dimensions_m, [0.05, 0.05, 0.15]);
    // Uniform 0.5 kg box of 5x5x15 cm: the paper's values, rounded. Truth: the box's 2.0833e-4
    // and 1.0417e-3 round to the printed 2.083e-4 and 1.0e-3: within half a unit of their last
    // digits, 5e-8 (was 1e-7, a whole unit) and 5e-5; measured 3.3e-8 and 4.17e-5.
    let box_i = vlm_core::attitude::uniform_box_inertia(0.5, [0.05, 0.05, 0.15]);
    assert!((box_i[(2, 2)] - 2.083e-4).abs() < 5e-8);
    assert!((box_i[(0, 0)] - 1.0e-3).abs() < 5e-5);
}

#[test]
fn rigid_body_serde_round_trip_defaults_and_validation() {
    let body = RigidBody::default();
    let json = serde_json::to_string(&body).unwrap();
    assert!(json.contains("inertia_kg_m2") && json.contains("mass_kg"), "{json}");
    let back: RigidBody = serde_json::from_str(&json).unwrap();
    assert_eq!(back, body);
    let from_empty: RigidBody = serde_json::from_str("{}").unwrap();
    assert_eq!(from_empty, body);
    assert!(serde_json::from_str::<RigidBody>(r#"{"mass": 1.0}"#).is_err());
    // Not positive definite / not symmetric / triangle inequality violated.
    for bad in [
        r#"{"inertia_kg_m2": [[1e-3,0,0],[0,-1e-3,0],[0,0,1e-3]]}"#,
        r#"{"inertia_kg_m2": [[1e-3,1e-4,0],[0,1e-3,0],[0,0,1e-3]]}"#,
        r#"{"inertia_kg_m2": [[1e-3,0,0],[0,1e-4,0],[0,0,1e-4]]}"#,
        r#"{"mass_kg": 0.0}"#,
    ] {
        assert!(serde_json::from_str::<RigidBody>(bad).is_err(), "{bad}");
    }
    let params: RigidBodyParams = serde_json::from_str(r#"{"mass_kg": 0.4}"#).unwrap();
    assert_eq!(params.mass_kg, 0.4);
    assert_eq!(params.inertia_kg_m2, RigidBodyParams::default().inertia_kg_m2);
}

#[test]
fn torque_free_axisymmetric_body_matches_analytic_solution() {
    let (i1, i3) = (1.0e-3, 2.083e-4);
    let body = RigidBody::from_inertia(Matrix3::from_diagonal(&Vector3::new(i1, i1, i3))).unwrap();
    let (w_perp, phi0, w3): (f64, f64, f64) = (0.08, 0.4, 0.5);
    let omega0 = Vector3::new(w_perp * phi0.cos(), w_perp * phi0.sin(), w3);
    let q0 = quaternion::from_euler_zyx(&EulerZyx::new(0.2, -0.6, 1.1));

    // Analytic truths. Body frame: ω3 constant, the transverse rate turns at
    // λ = (I3 − I1)/I1 ω3. Inertial frame: q(t) = A(t) ⊗ q0 ⊗ B(t), A a rotation about the
    // fixed momentum h_I at |h|/I1, B a spin about body z at ω3 (I1 − I3)/I1.
    let lambda = (i3 - i1) / i1 * w3;
    let h_inertial = quaternion::rotate(&q0, &(body.inertia_kg_m2() * omega0));
    let precession = h_inertial.norm() / i1;
    let spin = w3 * (i1 - i3) / i1;
    let analytic = |t: f64| {
        let omega = Vector3::new(w_perp * (lambda * t + phi0).cos(), w_perp * (lambda * t + phi0).sin(), w3);
        let a = quaternion::from_axis_angle(&h_inertial, precession * t);
        let b = quaternion::from_axis_angle(&Vector3::z(), spin * t);
        (quaternion::product(&a, &quaternion::product(&q0, &b)), omega)
    };

    let f = |_t: f64, y: &State| body.state_derivative(y, &Vector3::zeros());
    let (h, n) = (0.005, 60_000); // 300 s: about 19 transverse-rate revolutions
    let mut max_w_err: f64 = 0.0;
    let mut max_q_err: f64 = 0.0;
    let mut k = 0;
    integrate(&f, pack_state(&q0, &omega0), h, n, |t, y| {
        k += 1;
        if k % 100 == 0 {
            let (q, w) = unpack_state(y);
            let (q_ex, w_ex) = analytic(t);
            max_w_err = max_w_err.max((w - w_ex).norm());
            max_q_err = max_q_err.max(quat_distance(&q, &q_ex));
        }
    });
    eprintln!("torque-free: max |ω − ω_exact| = {max_w_err:e} rad/s, max |q − q_exact| = {max_q_err:e}");
    // Truth: the analytic solution; the difference is RK4's at h = 5 ms (measured 1.2e-12
    // rad/s and 5.7e-12; limits 1e-10 and 1e-9, x80 and x170).
    assert!(max_w_err < 1e-10, "body rate error {max_w_err:e} rad/s");
    assert!(max_q_err < 1e-9, "quaternion error {max_q_err:e}");
}

/// A body with a full (non-diagonal) inertia matrix: the paper's principal moments, rotated.
fn tilted_body() -> RigidBody {
    let r = Rotation3::from_euler_angles(0.3, -0.5, 0.8).into_inner();
    let d = Matrix3::from_diagonal(&Vector3::new(1.0e-3, 0.8e-3, 2.083e-4));
    let i = r * d * r.transpose();
    let i: Matrix3<f64> = (i + i.transpose()) * 0.5;
    // Truly non-diagonal: measured 4.3e-5 kg m^2, 4 % of the largest moment.
    assert!(i[(0, 1)].abs() > 1e-5);
    RigidBody::from_inertia(i).unwrap()
}

#[test]
fn energy_momentum_and_quaternion_norm_conserved_over_1000_s() {
    for body in [RigidBody::default(), tilted_body()] {
        let omega0 = Vector3::new(0.1, -0.25, 0.6);
        let q0 = quaternion::from_euler_zyx(&EulerZyx::new(-0.7, 0.3, 2.0));
        let e0 = body.kinetic_energy_j(&omega0);
        let h0 = body.angular_momentum_inertial(&q0, &omega0);
        let f = |_t: f64, y: &State| body.state_derivative(y, &Vector3::zeros());
        let (h, n) = (1e-3, 1_000_000); // 1000 s, no renormalisation
        let mut max_de: f64 = 0.0;
        let mut max_dh: f64 = 0.0;
        let mut max_dnorm: f64 = 0.0;
        let mut k = 0;
        integrate(&f, pack_state(&q0, &omega0), h, n, |_, y| {
            k += 1;
            if k % 1000 == 0 {
                let (q, w) = unpack_state(y);
                max_de = max_de.max((body.kinetic_energy_j(&w) - e0).abs() / e0);
                max_dh = max_dh.max((body.angular_momentum_inertial(&q, &w) - h0).norm() / h0.norm());
                max_dnorm = max_dnorm.max((q.norm() - 1.0).abs());
            }
        });
        eprintln!("1000 s: energy {max_de:e}, momentum {max_dh:e}, |q| {max_dnorm:e} (relative)");
        // Truth: conservation; RK4 is not conservative, so these are regression limits on
        // its drift: measured 1.8e-13, 1.7e-13 and 5.0e-14 at worst, limits 1e-9.
        assert!(max_de < 1e-9, "energy drift {max_de:e}");
        assert!(max_dh < 1e-9, "momentum drift {max_dh:e}");
        assert!(max_dnorm < 1e-9, "quaternion norm drift {max_dnorm:e}");
    }
}

#[test]
fn write_derivatives_fills_only_its_rows() {
    let body = tilted_body();
    let q = quaternion::from_euler_zyx(&EulerZyx::new(0.1, 0.2, 0.3));
    let w = Vector3::new(0.01, 0.02, -0.03);
    let m = Vector3::new(1e-5, -2e-5, 3e-6);
    let mut y = SVector::<f64, 10>::repeat(7.0);
    y.fixed_rows_mut::<7>(2).copy_from(&pack_state(&q, &w));
    let mut dydt = SVector::<f64, 10>::repeat(-1.0);
    body.write_derivatives(&y, 2, &m, &mut dydt);
    assert_eq!(dydt[0], -1.0);
    assert_eq!(dydt[1], -1.0);
    assert_eq!(dydt[9], -1.0);
    let mut dq = Vector4::zeros();
    let mut dw = Vector3::zeros();
    body.derivatives(&q, &w, &m, &mut dq, &mut dw);
    assert_eq!(dydt.fixed_rows::<4>(2).into_owned(), dq);
    assert_eq!(dydt.fixed_rows::<3>(6).into_owned(), dw);
    // Euler's equation, written independently: I w' = M - w x (I w). To round-off: 1e-20 is
    // about 1.5 ulp of the 3.7e-5 N m torque (measured 7.0e-21).
    let i = body.inertia_kg_m2();
    assert!((i * dw - (m - w.cross(&(i * w)))).norm() < 1e-20);
}

// ---------------------------------------------------------------------------------------
// Thrusters (9) and allocation
// ---------------------------------------------------------------------------------------

#[test]
fn default_geometry_torque_matrix_is_documented_and_balanced() {
    let g = ThrusterGeometry::default();
    g.validate().unwrap();
    let b = g.torque_matrix();
    let documented = Matrix3x4::new(
        0.0, 0.0, -0.07, 0.07, //
        -0.07, 0.07, 0.0, 0.0, //
        0.02, 0.02, -0.02, -0.02,
    );
    // Truths in this test, to round-off: the documented matrix and positions (measured 0;
    // limit 1e-15 of entries up to 0.07), zero torque and force from equal thrusts and the
    // single-thruster torque (measured 0; limit 1e-18 N m, 1e-14 of a thruster's 8.8e-5), the
    // null vector (measured 0, limit 1e-12).
    assert!((b - documented).norm() < 1e-15, "{b}");
    // Thrusters on the 5x5x15 cm box surface.
    for d in &g.position_m {
        let on_face = (d[0].abs() - 0.025).abs() < 1e-15 || (d[1].abs() - 0.025).abs() < 1e-15;
        assert!(on_face && d[0].abs() <= 0.025 && d[1].abs() <= 0.025 && d[2].abs() <= 0.075);
    }
    // Equal thrusts: zero torque (and here zero net force).
    let equal = Vector4::repeat(DEFAULT_MAX_THRUST_N);
    assert!(g.torque(&equal).norm() < 1e-18);
    assert!(g.net_force(&equal).norm() < 1e-18);
    // Null space spanned by [1, 1, 1, 1]; positively spanning.
    let n = g.null_vector().unwrap();
    assert!((n - Vector4::repeat(1.0)).norm() < 1e-12, "{n}");
    assert!(g.positively_spans());
    // A single thruster torque equals d x e.
    let t1 = g.torque(&Vector4::new(1e-3, 0.0, 0.0, 0.0));
    assert!((t1 - g.position_m[0].cross(&g.direction[0]) * 1e-3).norm() < 1e-18);
}

#[test]
fn geometry_serde_and_validation() {
    let g = ThrusterGeometry::default();
    let json = serde_json::to_string(&g).unwrap();
    let back: ThrusterGeometry = serde_json::from_str(&json).unwrap();
    assert_eq!(back, g);
    assert_eq!(serde_json::from_str::<ThrusterGeometry>("{}").unwrap(), g);
    assert!(serde_json::from_str::<ThrusterGeometry>(r#"{"positions": []}"#).is_err());
    let bad = ThrusterGeometry::new(
        g.position_m,
        [Vector3::zeros(), g.direction[1], g.direction[2], g.direction[3]],
    );
    assert!(bad.is_err());
    let scaled = ThrusterGeometry::new(g.position_m, g.direction.map(|e| e * 3.0)).unwrap();
    assert_eq!(scaled, g);
    // Four thrusters all firing +z with no lever arm about z cannot give z torque.
    let flat = ThrusterGeometry::new(g.position_m, [Vector3::z(); 4]).unwrap();
    assert!(!flat.positively_spans());
}

#[test]
fn allocation_achieves_every_direction_with_nonnegative_thrust() {
    let g = ThrusterGeometry::default();
    let b = g.torque_matrix();
    for dir in sphere_directions(500) {
        let m_ref = dir * 2.0e-5; // below the smallest pure-axis capacity (5e-5 N m)
        let (f, achieved, saturated) = allocate(&g, &m_ref, DEFAULT_MAX_THRUST_N);
        assert!(!saturated, "{dir}");
        assert!(f.min() >= 0.0);
        assert!(f.max() <= DEFAULT_MAX_THRUST_N);
        // Achieved = requested, recomputed independently: round-off (measured 5.5e-16
        // relative, limit 1e-12).
        assert!((b * f - m_ref).norm() < 1e-12 * m_ref.norm(), "{dir}");
        assert!((achieved - m_ref).norm() < 1e-12 * m_ref.norm());
        // Minimum fuel in the family F + λ[1,1,1,1]: one thruster is off (measured exactly).
        assert!(f.min() <= 1e-15 * f.max());
    }
    // Zero request, zero thrust.
    let (f, _, saturated) = allocate(&g, &Vector3::zeros(), DEFAULT_MAX_THRUST_N);
    assert_eq!(f, Vector4::zeros());
    assert!(!saturated);
    // Pure-axis torques use the documented thrusters (measured exactly; limits 1e-12 of 1 mN).
    let (f, _, _) = allocate(&g, &Vector3::new(0.0, 0.0, 4e-5), DEFAULT_MAX_THRUST_N);
    assert!((f - Vector4::new(1e-3, 1e-3, 0.0, 0.0)).norm() < 1e-15, "{f}");
    let (f, _, _) = allocate(&g, &Vector3::new(7e-5, 0.0, 0.0), DEFAULT_MAX_THRUST_N);
    assert!((f - Vector4::new(5e-4, 5e-4, 0.0, 1e-3)).norm() < 1e-15, "{f}");
}

#[test]
fn allocation_saturates_within_bounds_and_keeps_direction() {
    let g = ThrusterGeometry::default();
    for dir in sphere_directions(300) {
        let m_ref = dir * 1.0e-3; // far beyond capacity
        let (f, reported, saturated) = allocate(&g, &m_ref, DEFAULT_MAX_THRUST_N);
        assert!(saturated);
        assert!(f.min() >= 0.0);
        assert!(f.max() <= DEFAULT_MAX_THRUST_N);
        // At the limit, to round-off (measured 1 ulp, 2.2e-19 N; limit 1e-18), as is the
        // achieved torque (measured 0) and its direction (measured 6.1e-16, limit 1e-12).
        assert!((f.max() - DEFAULT_MAX_THRUST_N).abs() < 1e-18);
        let achieved = g.torque(&f);
        assert!((achieved - reported).norm() < 1e-18);
        // Same direction, smaller magnitude.
        assert!(achieved.cross(&dir).norm() < 1e-12 * achieved.norm(), "{dir}");
        assert!(achieved.dot(&dir) > 0.0);
        assert!(achieved.norm() < m_ref.norm());
        // Largest achievable along this direction: slightly more needs more than F_max (a
        // limit of 1 N, a thousand times it, does not bind).
        let (more, _, _) = allocate(&g, &(achieved * 1.001), 1.0);
        assert!(more.max() > DEFAULT_MAX_THRUST_N);
    }
    // A custom limit is respected too.
    let (f, _, saturated) = allocate(&g, &Vector3::new(1e-4, -2e-4, 5e-5), 2e-4);
    assert!(saturated && f.max() <= 2e-4 && f.min() >= 0.0);
    // Degenerate limits give no thrust.
    let (f, _, saturated) = allocate(&g, &Vector3::new(1e-5, 0.0, 0.0), 0.0);
    assert_eq!(f, Vector4::zeros());
    assert!(saturated);
}

// ---------------------------------------------------------------------------------------
// PD law (37)
// ---------------------------------------------------------------------------------------

#[test]
fn pd_defaults_and_zero_error_at_target() {
    let pd = AttitudePd::default();
    assert_eq!(pd.kp, Vector3::new(1e-4, 3e-4, 3e-4));
    assert_eq!(pd.kr, Vector3::new(5e-4, 15e-4, 15e-4));
    let json = serde_json::to_string(&pd).unwrap();
    assert_eq!(serde_json::from_str::<AttitudePd>(&json).unwrap(), pd);
    assert_eq!(serde_json::from_str::<AttitudePd>("{}").unwrap(), pd);
    assert!(serde_json::from_str::<AttitudePd>(r#"{"kd": [0,0,0]}"#).is_err());

    let q = quaternion::from_euler_zyx(&EulerZyx::new(0.4, -1.0, 2.5));
    let qe = quaternion::error(&q, &q);
    // Truths in this test, to round-off: measured 0 throughout (limits 1e-15, and 1e-20 N m
    // for torques of ~1e-5 N m).
    assert!((qe - quaternion::IDENTITY).norm() < 1e-15);
    // q and -q are the same attitude: shortest path gives identity too.
    let qe = quaternion::error(&q, &(-q));
    assert!((qe - quaternion::IDENTITY).norm() < 1e-15);
    assert!(pd.torque(&q, &q, &Vector3::zeros()).norm() < 1e-20);
    // Damping opposes the rate.
    let w = Vector3::new(0.01, -0.02, 0.03);
    let m = pd.torque(&q, &q, &w);
    assert!(m.dot(&w) < 0.0);
    assert!((m + pd.kr.component_mul(&w)).norm() < 1e-20);
}

#[test]
fn pd_error_takes_shortest_path() {
    let pd = AttitudePd::default();
    // Target 200 deg about +z: the short way is -160 deg, so the torque is about -z.
    let qt = quaternion::from_axis_angle(&Vector3::z(), 200f64.to_radians());
    let m = pd.torque(&quaternion::IDENTITY, &qt, &Vector3::zeros());
    assert!(m[2] < 0.0 && m[0] == 0.0 && m[1] == 0.0);
    // Round-off (measured 0, limit 1e-12 rad).
    assert!((quaternion::angle_between(&quaternion::IDENTITY, &qt) - 160f64.to_radians()).abs() < 1e-12);
    assert!(quaternion::error(&quaternion::IDENTITY, &qt)[0] >= 0.0);
}

#[test]
fn pd_small_angle_slew_about_each_axis_converges_without_overshoot() {
    let body = RigidBody::default();
    let pd = AttitudePd::default();
    let inertia = body.inertia_kg_m2().diagonal();
    let theta0 = 1e-3; // rad, small enough that sin(θ/2) ≈ θ/2 to 4e-8
    for axis_index in 0..3 {
        let axis = Vector3::ith(axis_index, 1.0);
        let q0 = quaternion::from_euler_zyx(&EulerZyx::new(0.3, 0.2, -0.1));
        // Target: rotate by +θ0 about the body axis.
        let qt = quaternion::product(&q0, &quaternion::from_axis_angle(&axis, theta0));

        // Sign check at t = 0: torque along +axis (towards the target), i.e. opposing the
        // attitude deviation q_t⁻¹ ⊗ q, whose vector part is along −axis.
        let m0 = pd.torque(&q0, &qt, &Vector3::zeros());
        let deviation = quaternion::error(&qt, &q0);
        let deviation_vec = Vector3::new(deviation[1], deviation[2], deviation[3]);
        assert!(m0.dot(&axis) > 0.0 && m0.dot(&deviation_vec) < 0.0, "axis {axis_index}");
        // Truth: (37) at t = 0. The error quaternion's vector part (~5e-4) is a difference of
        // O(1) products, so its round-off is ~eps / 5e-4 = 4e-13 relative (measured 3.3e-13);
        // limit 1e-11, was 1e-9.
        assert!((m0 - pd.kp.component_mul(&axis) * (theta0 / 2.0).sin()).norm() < 1e-11 * m0.norm());

        // Independent truth: I e'' + k_r e' + (k_p/2) e = 0, e(0) = θ0, e'(0) = 0.
        let (i, kp, kr) = (inertia[axis_index], pd.kp[axis_index], pd.kr[axis_index]);
        let disc = (kr * kr - 2.0 * kp * i).sqrt();
        assert!(disc > 0.0, "over-damped");
        let (s1, s2) = ((-kr + disc) / (2.0 * i), (-kr - disc) / (2.0 * i));
        let linear = |t: f64| theta0 * (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s2 - s1);

        let f = |_t: f64, y: &State| {
            let (q, w) = unpack_state(y);
            body.state_derivative(y, &pd.torque(&q, &qt, &w))
        };
        let mut max_dev: f64 = 0.0;
        let mut min_along: f64 = f64::INFINITY;
        let mut prev_err = theta0;
        let mut monotone = true;
        let mut k = 0;
        let y = integrate(&f, pack_state(&q0, &Vector3::zeros()), 0.01, 10_000, |t, y| {
            k += 1;
            if k % 10 == 0 {
                let (q, _) = unpack_state(y);
                let qe = quaternion::error(&q, &qt);
                let along = 2.0 * Vector3::new(qe[1], qe[2], qe[3]).dot(&axis);
                max_dev = max_dev.max((along - linear(t)).abs());
                min_along = min_along.min(along);
                let err = quaternion::angle_between(&q, &qt);
                monotone &= err <= prev_err + 1e-15;
                prev_err = err;
            }
        });
        let (q_end, w_end) = unpack_state(&y);
        let final_err = quaternion::angle_between(&q_end, &qt);
        eprintln!("axis {axis_index}: |e − e_linear| = {max_dev:e} rad, final error {final_err:e} rad");
        // Truth: the linear solution. sin(θ/2) against θ/2 leaves θ0^2 / 24 = 4.2e-8 of θ0
        // (measured 4.2e-8 θ0), limit 1e-6 θ0. At 100 s the linear solution itself is still
        // 1.6e-6, 2.3e-5 and 4.0e-5 θ0 from the target, at 2.2e-7, 2.4e-6 and 4.0e-6 θ0 / s
        // (the measured values): limits 1e-4 θ0.
        assert!(max_dev < 1e-6 * theta0, "axis {axis_index}: deviation from linear {max_dev:e}");
        assert!(min_along > 0.0, "axis {axis_index}: overshoot {min_along:e}");
        assert!(monotone, "axis {axis_index}: error not monotone");
        assert!(final_err < 1e-4 * theta0, "axis {axis_index}: final error {final_err:e}");
        assert!(w_end.norm() < 1e-4 * theta0);
    }
}

#[test]
fn pd_large_slew_converges_through_allocated_thrusters() {
    // 30 deg slew about a skewed axis, torque passed through the thruster allocation
    // (with saturation): the loop still converges, and stays within the thrust limits.
    let body = RigidBody::default();
    let pd = AttitudePd::default();
    let g = ThrusterGeometry::default();
    let q0 = quaternion::IDENTITY;
    let qt = quaternion::from_euler_zyx(&EulerZyx::new(
        30f64.to_radians(),
        -20f64.to_radians(),
        10f64.to_radians(),
    ));
    let f = |_t: f64, y: &State| {
        let (q, w) = unpack_state(y);
        let (_, achieved, _) = allocate(&g, &pd.torque(&q, &qt, &w), DEFAULT_MAX_THRUST_N);
        body.state_derivative(y, &achieved)
    };
    let y = integrate(&f, pack_state(&q0, &Vector3::zeros()), 0.01, 20_000, |_, _| {});
    let (q, w) = unpack_state(&y);
    // Regression limits after 200 s: measured 8.8e-10 rad and 8.9e-11 rad/s; limits 1e-7
    // rad and 1e-8 rad/s (x110; were 1e-4 and 1e-5, which a standing offset of 1e-5 rad would
    // have passed).
    assert!(quaternion::angle_between(&q, &qt) < 1e-7);
    assert!(w.norm() < 1e-8);
}
