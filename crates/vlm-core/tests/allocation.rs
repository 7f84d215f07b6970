//! Tests of `vlm_core::attitude::allocation` against independent truths: the paper's closed
//! form stated here from its definition ([`closed_form`], bit for bit), and a brute-force
//! enumeration of every active set for bounded least squares on random layouts.

#![allow(clippy::float_cmp)]

use nalgebra::{DMatrix, DVector, Vector3, Vector4};
use vlm_core::attitude::{
    AllocationError, AllocationMethod, Allocator, DEFAULT_MAX_THRUST_N, MAX_THRUSTERS, ThrusterGeometry,
};

/// xorshift64: deterministic, no dependency.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    fn unit(&mut self) -> Vector3<f64> {
        loop {
            let v = Vector3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let n = v.norm();
            if n > 0.1 && n <= 1.0 {
                return v / n;
            }
        }
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn columns(g: &ThrusterGeometry) -> Vec<Vector3<f64>> {
    let b = g.torque_matrix();
    (0..4).map(|i| b.column(i).into_owned()).collect()
}

/// Random demand: random direction, magnitude log-uniform in [1e-3, 3] × `reach`.
fn demand(rng: &mut Rng, reach: f64) -> Vector3<f64> {
    rng.unit() * reach * 10f64.powf(rng.range(-3.0, 0.5))
}

/// The paper's allocation (section III; docs/model.md §9b "Allocation") from its
/// definition, for four thrusters with one limit `f_max`: on the line `F = B⁺ M + λ n` of the
/// solutions of `B F = M`, the smallest `λ` with `F ≥ 0` when the null vector `n` is strictly
/// positive (else `B⁺ M` clipped at 0), then the whole vector scaled by `f_max / max F_i`
/// if that is below 1; no thrust for a non-finite request or a zero limit. Returns the
/// thrusts, their torque `B F` and whether the request was cut.
fn closed_form(g: &ThrusterGeometry, m: &Vector3<f64>, f_max: f64) -> (Vector4<f64>, Vector3<f64>, bool) {
    let requested_nonzero = m.iter().any(|&v| v != 0.0);
    let none = (Vector4::zeros(), Vector3::zeros(), requested_nonzero);
    if f_max.is_nan() || f_max <= 0.0 || m.iter().any(|v| !v.is_finite()) {
        return none;
    }
    let Some(pinv) = g.pseudo_inverse() else { return none };
    let f0 = pinv * m;
    let (mut f, mut saturated) = if let Some(n) = g.null_vector().filter(|n| n.min() > 1e-9) {
        let lambda = (0..4).map(|i| -f0[i] / n[i]).fold(f64::NEG_INFINITY, f64::max);
        ((f0 + lambda * n).map(|v| v.max(0.0)), false)
    } else {
        let clipped = f0.map(|v| v.max(0.0));
        (clipped, clipped != f0)
    };
    if f.max() > f_max {
        let top = f.max();
        f *= f_max / top;
        f = f.map(|v| v.min(f_max));
        saturated = true;
    }
    (f, g.torque_matrix() * f, saturated)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn check_bit_identical(g: &ThrusterGeometry, f_max: f64, rng: &mut Rng, demands: usize) -> usize {
    let mut alloc =
        Allocator::new(&columns(g), &[f_max; 4], AllocationMethod::MinimumThrust).expect("rank 3");
    let reach = 0.1 * f_max;
    let mut saturated = 0;
    let mut f = [0.0; 4];
    for k in 0..demands {
        let m = match k {
            0 => Vector3::zeros(),
            1 => Vector3::new(f64::NAN, 0.0, 0.0),
            2 => Vector3::new(0.0, f64::INFINITY, 0.0),
            _ => demand(rng, reach),
        };
        let (want_f, want_torque, want_saturated) = closed_form(g, &m, f_max);
        let got = alloc.allocate(&m, &mut f);
        assert_eq!(bits(&f), bits(want_f.as_slice()), "thrusts for {m:?}");
        assert_eq!(
            bits(got.achieved_torque_n_m.as_slice()),
            bits(want_torque.as_slice()),
            "torque for {m:?}"
        );
        assert_eq!(got.saturated, want_saturated, "saturated for {m:?}");
        saturated += usize::from(want_saturated);
    }
    saturated
}

#[test]
fn minimum_thrust_is_bit_identical_to_the_closed_form_on_the_paper_layout() {
    let g = ThrusterGeometry::default();
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let auto = Allocator::new(&columns(&g), &[DEFAULT_MAX_THRUST_N; 4], AllocationMethod::Auto).unwrap();
    assert_eq!(auto.method(), AllocationMethod::MinimumThrust);
    let saturated = check_bit_identical(&g, DEFAULT_MAX_THRUST_N, &mut rng, 5000);
    // Magnitudes up to 3x the reach: a good share saturates, a good share does not.
    assert!(saturated > 1000 && saturated < 4000, "{saturated} saturated");
}

#[test]
fn minimum_thrust_is_bit_identical_on_random_four_thruster_layouts() {
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let (mut spanning, mut other) = (0, 0);
    while spanning < 20 || other < 20 {
        let d: [Vector3<f64>; 4] = std::array::from_fn(|_| rng.unit() * rng.range(0.01, 0.08));
        let e: [Vector3<f64>; 4] = std::array::from_fn(|_| rng.unit());
        let g = ThrusterGeometry::new(d, e).unwrap();
        if g.pseudo_inverse().is_none() || g.null_vector().is_none() {
            continue;
        }
        let f_max = rng.range(0.2e-3, 2e-3);
        if g.positively_spans() {
            if spanning >= 20 {
                continue;
            }
            spanning += 1;
            let a = Allocator::new(&columns(&g), &[f_max; 4], AllocationMethod::Auto).unwrap();
            assert_eq!(a.method(), AllocationMethod::MinimumThrust);
        } else {
            if other >= 20 {
                continue;
            }
            other += 1;
            let a = Allocator::new(&columns(&g), &[f_max; 4], AllocationMethod::Auto).unwrap();
            assert_eq!(a.method(), AllocationMethod::LeastSquares);
        }
        check_bit_identical(&g, f_max, &mut rng, 500);
    }
}

#[test]
fn minimum_thrust_with_unequal_limits_keeps_direction_and_every_limit() {
    let g = ThrusterGeometry::default();
    let limits = [1.25e-3, 0.5e-3, 1.0e-3, 0.8e-3];
    let mut a = Allocator::new(&columns(&g), &limits, AllocationMethod::MinimumThrust).unwrap();
    let mut rng = Rng(7);
    let mut f = [0.0; 4];
    for _ in 0..2000 {
        let m = demand(&mut rng, 1e-4);
        let out = a.allocate(&m, &mut f);
        for i in 0..4 {
            assert!((0.0..=limits[i]).contains(&f[i]), "thruster {i}: {} > {}", f[i], limits[i]);
        }
        let t = out.achieved_torque_n_m;
        // Direction kept: |m x t| is round-off, a few ulps of |m||t| (1e-12 is generous).
        assert!(m.cross(&t).norm() <= 1e-12 * m.norm() * t.norm() + 1e-30, "{m:?} -> {t:?}");
        assert!(t.dot(&m) >= 0.0);
        if out.saturated {
            // Smallest scale factor: some thruster sits at its own limit.
            // (up to the last bit of the scaled product, which may round below the limit)
            assert!((0..4).any(|i| f[i] >= limits[i] * (1.0 - 4.0 * f64::EPSILON)), "{f:?}");
        } else {
            assert!(out.unmet_torque_n_m.norm() <= 1e-12 * m.norm());
        }
    }
}

#[test]
fn least_squares_matches_the_closed_form_inside_the_reachable_set() {
    let g = ThrusterGeometry::default();
    let f_max = DEFAULT_MAX_THRUST_N;
    let mut ls = Allocator::new(&columns(&g), &[f_max; 4], AllocationMethod::LeastSquares).unwrap();
    assert_eq!(ls.method(), AllocationMethod::LeastSquares);
    let mut rng = Rng(0xDEAD_BEEF);
    let mut f = [0.0; 4];
    let mut checked = 0;
    while checked < 3000 {
        let m = demand(&mut rng, 1e-4);
        let (cf, _, cf_saturated) = closed_form(&g, &m, f_max);
        if cf_saturated {
            continue;
        }
        checked += 1;
        let out = ls.allocate(&m, &mut f);
        // Torque to 1e-12 relative: the solver's round-off is ~1e-15 (3x3 QR, cond(B) ~ 2).
        assert!((out.achieved_torque_n_m - m).norm() <= 1e-12 * m.norm(), "{m:?}: {out:?}");
        assert!(!out.saturated);
        // The minimum-total-thrust point is unique here (null vector [1,1,1,1] > 0): both
        // reach it up to round-off of B⁺ M (cond ~ 2, a few ulps of F_max); 1e-12 F_max.
        for i in 0..4 {
            assert!((f[i] - cf[i]).abs() <= 1e-12 * f_max, "{m:?}: {f:?} vs {cf:?}");
        }
    }
}

/// Exact optimum by enumeration: every thruster at 0, at its limit, or free; the free ones
/// by (minimum-norm) least squares; feasible candidates only. Returns (best residual, least
/// total thrust among the candidates within `res_tol` of it).
fn brute_force(b: &[Vector3<f64>], max: &[f64], m: &Vector3<f64>, res_tol: f64) -> (f64, f64) {
    let n = b.len();
    let mut candidates = Vec::new();
    let mut code = vec![0u8; n];
    loop {
        let free: Vec<usize> = (0..n).filter(|&i| code[i] == 2).collect();
        let mut f = vec![0.0; n];
        let mut rhs = *m;
        for i in 0..n {
            if code[i] == 1 {
                f[i] = max[i];
                rhs -= b[i] * max[i];
            }
        }
        let mut feasible = true;
        if !free.is_empty() {
            let a = DMatrix::from_fn(3, free.len(), |r, c| b[free[c]][r]);
            let sol = a.svd(true, true).solve(&DVector::from_column_slice(rhs.as_slice()), 1e-13).unwrap();
            for (c, &i) in free.iter().enumerate() {
                // Round-off allowance for "inside the box": 1e-12 of the limit.
                if sol[c] < -1e-12 * max[i] || sol[c] > max[i] * (1.0 + 1e-12) {
                    feasible = false;
                }
                f[i] = sol[c].clamp(0.0, max[i]);
            }
        }
        if feasible {
            let t: Vector3<f64> = (0..n).map(|i| b[i] * f[i]).sum();
            candidates.push(((t - m).norm(), f.iter().sum::<f64>()));
        }
        // Next assignment in base 3.
        let mut i = 0;
        while i < n && code[i] == 2 {
            code[i] = 0;
            i += 1;
        }
        if i == n {
            break;
        }
        code[i] += 1;
    }
    let best = candidates.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
    let total =
        candidates.iter().filter(|c| c.0 <= best + res_tol).map(|c| c.1).fold(f64::INFINITY, f64::min);
    (best, total)
}

fn random_layout(rng: &mut Rng, n: usize) -> (Vec<Vector3<f64>>, Vec<f64>) {
    // Kinds: general; all thrusters parallel (rank <= 2); all in the plane z = 0 firing
    // in-plane (torque about z only, rank 1).
    let kind = rng.below(5);
    let common = rng.unit();
    let cols = (0..n)
        .map(|_| {
            let mut d = Vector3::new(rng.range(-0.05, 0.05), rng.range(-0.05, 0.05), rng.range(-0.05, 0.05));
            let mut e = rng.unit();
            match kind {
                3 => e = common,
                4 => {
                    d.z = 0.0;
                    e.z = 0.0;
                    e = e.normalize();
                }
                _ => {}
            }
            d.cross(&e)
        })
        .collect();
    let max = (0..n).map(|_| if rng.below(12) == 0 { 0.0 } else { rng.range(0.2e-3, 2e-3) }).collect();
    (cols, max)
}

#[test]
fn least_squares_matches_brute_force_on_random_layouts() {
    let mut rng = Rng(0x1234_5678_9ABC_DEF1);
    let mut cases = 0;
    let mut unmet_cases = 0;
    for layout in 0..400 {
        let n = 1 + layout % 8;
        let (b, max) = random_layout(&mut rng, n);
        let mut alloc = Allocator::new(&b, &max, AllocationMethod::LeastSquares).unwrap();
        // Torque scale of the layout: |B| F_max summed, N m.
        let scale: f64 = b.iter().zip(&max).map(|(c, m)| c.norm() * m).sum();
        let mut f = vec![0.0; n];
        for k in 0..8 {
            let m = if k % 2 == 0 {
                // Inside reach by construction: B F for a random feasible F.
                (0..n).map(|i| b[i] * max[i] * rng.uniform()).sum()
            } else {
                demand(&mut rng, scale.max(1e-6))
            };
            // Absolute floor: round-off of sums of n terms of size `scale` is ~n ε scale
            // (< 2e-15 scale); 1e-12 scale is far above it and far below any physical torque.
            let floor = 1e-12 * scale;
            let res_tol = 1e-9 * m.norm() + floor;
            let (best, best_total) = brute_force(&b, &max, &m, res_tol);
            let out = alloc.allocate(&m, &mut f);
            for i in 0..n {
                assert!((0.0..=max[i]).contains(&f[i]), "layout {layout}: F{i} = {} > {}", f[i], max[i]);
            }
            let t = alloc.torque(&f);
            assert_eq!(t, out.achieved_torque_n_m);
            let res = (t - m).norm();
            // Residual to 1e-9 relative (the brief's tolerance) plus the floor.
            assert!(
                (res - best).abs() <= res_tol,
                "layout {layout} n={n} demand {m:?}: residual {res:e} vs brute force {best:e} ({b:?} {max:?})"
            );
            // Total thrust no more than the least among the optimal candidates, to 1e-9 of
            // the summed limits (the LP's pivots are exact up to round-off).
            let total: f64 = f.iter().sum();
            let total_tol = 1e-9 * max.iter().sum::<f64>();
            assert!(
                total <= best_total + total_tol,
                "layout {layout} n={n} demand {m:?}: total {total:e} vs brute force {best_total:e} \
                 f={f:?} res={res:e} best={best:e} b={b:?} max={max:?}"
            );
            unmet_cases += usize::from(out.saturated);
            cases += 1;
        }
    }
    assert_eq!(cases, 3200);
    assert!(unmet_cases > 500, "{unmet_cases} saturated cases only");
}

#[test]
fn one_thruster() {
    let b = [Vector3::new(0.0, 0.0, 0.02)];
    let mut a = Allocator::new(&b, &[1e-3], AllocationMethod::Auto).unwrap();
    assert_eq!(a.method(), AllocationMethod::LeastSquares);
    let mut f = [0.0];
    let out = a.allocate(&Vector3::new(0.0, 0.0, 1e-5), &mut f);
    assert!((f[0] - 5e-4).abs() <= 1e-18);
    assert!(!out.saturated);
    // Beyond the limit: full thrust, the rest unmet.
    let out = a.allocate(&Vector3::new(0.0, 0.0, 3e-5), &mut f);
    assert_eq!(f[0], 1e-3);
    assert!(out.saturated);
    assert!((out.unmet_torque_n_m - Vector3::new(0.0, 0.0, 1e-5)).norm() <= 1e-18);
    // Wrong sign, or an axis it cannot torque about: nothing.
    let out = a.allocate(&Vector3::new(0.0, 0.0, -1e-5), &mut f);
    assert_eq!(f[0], 0.0);
    assert!(out.saturated);
    let m = Vector3::new(2e-5, -1e-5, 1e-5);
    let out = a.allocate(&m, &mut f);
    assert!((f[0] - 5e-4).abs() <= 1e-18, "only the z part is met: {f:?}");
    assert!((out.unmet_torque_n_m - Vector3::new(2e-5, -1e-5, 0.0)).norm() <= 1e-18);
}

#[test]
fn two_thrusters_as_a_couple() {
    // Opposite thrusts at (0, ±0.02, 0) along ±x: both torque about -z by 0.02 m.
    let d = [Vector3::new(0.0, 0.02, 0.0), Vector3::new(0.0, -0.02, 0.0)];
    let e = [Vector3::new(1.0, 0.0, 0.0), Vector3::new(-1.0, 0.0, 0.0)];
    let b: Vec<Vector3<f64>> = (0..2).map(|i| d[i].cross(&e[i])).collect();
    assert_eq!(b[0], b[1]);
    let mut a = Allocator::new(&b, &[1e-3, 1e-3], AllocationMethod::Auto).unwrap();
    let mut f = [0.0; 2];
    let m = Vector3::new(0.0, 0.0, -3e-5);
    let out = a.allocate(&m, &mut f);
    assert!(out.unmet_torque_n_m.norm() <= 1e-12 * m.norm());
    // Minimum total: 3e-5 / 0.02 = 1.5 mN split in any way.
    assert!((f[0] + f[1] - 1.5e-3).abs() <= 1e-15);
    let out = a.allocate(&Vector3::new(0.0, 0.0, -1e-4), &mut f);
    assert_eq!(f, [1e-3, 1e-3]);
    assert!(out.saturated);
    let out = a.allocate(&Vector3::new(0.0, 0.0, 1e-4), &mut f);
    assert_eq!(f, [0.0, 0.0]);
    assert!(out.saturated);
    // A couple of opposite sense: only the one that helps fires.
    let b2 = [b[0], -b[0]];
    let mut a = Allocator::new(&b2, &[1e-3, 1e-3], AllocationMethod::LeastSquares).unwrap();
    a.allocate(&Vector3::new(0.0, 0.0, 1e-5), &mut f);
    assert_eq!(f[0], 0.0);
    assert!((f[1] - 5e-4).abs() <= 1e-18);
}

#[test]
fn zero_and_non_finite_demands() {
    let g = ThrusterGeometry::default();
    let mut rng = Rng(99);
    let (b16, max16) = random_layout(&mut rng, MAX_THRUSTERS);
    let mut allocs = vec![
        Allocator::new(&columns(&g), &[1.25e-3; 4], AllocationMethod::Auto).unwrap(),
        Allocator::new(&columns(&g), &[1.25e-3; 4], AllocationMethod::LeastSquares).unwrap(),
        Allocator::new(&b16, &max16, AllocationMethod::Auto).unwrap(),
    ];
    for a in &mut allocs {
        let mut f = vec![1.0; a.thruster_count()];
        let out = a.allocate(&Vector3::zeros(), &mut f);
        assert!(f.iter().all(|&v| v == 0.0), "{:?}: {f:?}", a.method());
        assert!(!out.saturated);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            f.fill(1.0);
            let out = a.allocate(&Vector3::new(1e-5, bad, 0.0), &mut f);
            assert!(f.iter().all(|&v| v == 0.0), "{:?}: {f:?}", a.method());
            assert!(out.saturated);
            assert_eq!(out.achieved_torque_n_m, Vector3::zeros());
        }
    }
}

#[test]
fn zero_limits() {
    let g = ThrusterGeometry::default();
    for method in [AllocationMethod::MinimumThrust, AllocationMethod::LeastSquares] {
        let mut a = Allocator::new(&columns(&g), &[0.0; 4], method).unwrap();
        let mut f = [1.0; 4];
        let out = a.allocate(&Vector3::new(1e-5, 0.0, 0.0), &mut f);
        assert_eq!(f, [0.0; 4]);
        assert!(out.saturated);
    }
    // One thruster off: least squares works around it where it can.
    let mut a =
        Allocator::new(&columns(&g), &[1.25e-3, 0.0, 1.25e-3, 1.25e-3], AllocationMethod::Auto).unwrap();
    let mut f = [1.0; 4];
    let m = Vector3::new(0.0, -2e-5, 0.0); // thruster 0 alone gives -y (with +z)
    let out = a.allocate(&m, &mut f);
    assert_eq!(f[1], 0.0);
    assert!(f.iter().zip([1.25e-3, 0.0, 1.25e-3, 1.25e-3]).all(|(&v, m)| (0.0..=m).contains(&v)));
    assert!(out.achieved_torque_n_m.dot(&m) > 0.0);
}

#[test]
fn invalid_inputs_are_named() {
    let c = Vector3::new(0.0, 0.0, 0.02);
    let e = Allocator::new(&[], &[], AllocationMethod::Auto).unwrap_err();
    assert_eq!(e, AllocationError::ThrusterCount(0));
    let e = Allocator::new(&[c; 17], &[1e-3; 17], AllocationMethod::Auto).unwrap_err();
    assert_eq!(e, AllocationError::ThrusterCount(17));
    let e = Allocator::new(&[c; 2], &[1e-3], AllocationMethod::Auto).unwrap_err();
    assert_eq!(e, AllocationError::LengthMismatch { columns: 2, limits: 1 });
    let e = Allocator::new(&[c, Vector3::new(f64::NAN, 0.0, 0.0)], &[1e-3; 2], AllocationMethod::Auto)
        .unwrap_err();
    assert!(e.to_string().contains("thruster 1") && e.to_string().contains("NaN"), "{e}");
    for bad in [-1e-3, f64::NAN, f64::INFINITY] {
        let e = Allocator::new(&[c; 3], &[1e-3, 1e-3, bad], AllocationMethod::Auto).unwrap_err();
        assert!(e.to_string().contains("thruster 2") && e.to_string().contains(&format!("{bad}")), "{e}");
    }
    let e = Allocator::new(&[c; 3], &[1e-3; 3], AllocationMethod::MinimumThrust).unwrap_err();
    assert_eq!(e, AllocationError::MinimumThrustCount(3));
    // Four columns in a plane: rank 2.
    let planar = [c, Vector3::new(0.02, 0.0, 0.0), -c, Vector3::new(-0.02, 0.0, 0.0)];
    let e = Allocator::new(&planar, &[1e-3; 4], AllocationMethod::MinimumThrust).unwrap_err();
    assert!(matches!(e, AllocationError::MinimumThrustRank { .. }), "{e}");
    assert!(e.to_string().contains("rank 3"));
    let a = Allocator::new(&planar, &[1e-3; 4], AllocationMethod::Auto).unwrap();
    assert_eq!(a.method(), AllocationMethod::LeastSquares);
}

/// Torque scales outside the allocator's range are an error, not a hang: a subnormal thrust
/// limit (the fuzzer's `attitude_control.max_thrust_n = 7.3e-311`) made the columns' norms
/// underflow to zero, the scaled columns infinite and nalgebra's SVD loop for ever; a huge
/// one overflowed them to infinity and the scaled columns to zero (no torque at all, silently).
#[test]
fn torque_scales_outside_the_range_are_errors_not_hangs() {
    let paper = columns(&ThrusterGeometry::default());
    for (limit, method) in [
        (7.279_291_242_816_3e-311, AllocationMethod::Auto),
        (1e-200, AllocationMethod::LeastSquares),
        (1e300, AllocationMethod::Auto),
    ] {
        let e = Allocator::new(&paper, &[limit; 4], method).unwrap_err();
        assert!(matches!(e, AllocationError::TorqueScale { .. }), "{limit:e}: {e}");
        assert!(e.to_string().contains("max_thrust_n"), "{e}");
    }
    // The ends of a CubeSat's range and zero limits (no thruster acts) are fine.
    for limit in [1e-9, 10.0, 0.0] {
        Allocator::new(&paper, &[limit; 4], AllocationMethod::LeastSquares).unwrap();
    }
}

/// The torque columns of `scenarios/eight_thrusters_dispersion_fault.json`: four pairs of
/// thrusters whose columns are equal (a redundant layout, where the minimum-propellant
/// thrusts are not unique without a tie-break).
fn eight_thruster_columns() -> Vec<Vector3<f64>> {
    let layout = [
        ([0.025, 0.02, 0.07], [-1.0, 0.0, 0.0]),
        ([-0.025, -0.02, 0.07], [1.0, 0.0, 0.0]),
        ([0.02, 0.025, -0.07], [0.0, -1.0, 0.0]),
        ([-0.02, -0.025, -0.07], [0.0, 1.0, 0.0]),
        ([0.025, -0.02, -0.07], [-1.0, 0.0, 0.0]),
        ([-0.025, 0.02, -0.07], [1.0, 0.0, 0.0]),
        ([-0.02, 0.025, 0.07], [0.0, -1.0, 0.0]),
        ([0.02, -0.025, 0.07], [0.0, 1.0, 0.0]),
    ];
    layout.iter().map(|(d, e)| Vector3::from(*d).cross(&Vector3::from(*e))).collect()
}

/// Along straight paths of demands, the thrusts change no faster than a Lipschitz bound:
/// the allocation is a continuous function of the demand even where minimum-propellant
/// solutions tie (model.md §9b, "Ties"). Without the tie-break the simplex stopped at
/// whichever optimal vertex its start led to, and the thrusts jumped between twin thrusters
/// from one demand to the next (a discontinuity the attitude loop turned into chaos).
#[test]
fn least_squares_thrusts_are_continuous_in_the_demand_on_a_redundant_layout() {
    let b = eight_thruster_columns();
    let max = vec![DEFAULT_MAX_THRUST_N; 8];
    {
        let mut alloc = Allocator::new(&b, &max, AllocationMethod::LeastSquares).unwrap();
        let scale: f64 = b.iter().zip(&max).map(|(c, m)| c.norm() * m).sum();
        let mut rng = Rng(0x0DDB_A11C_0FFE_E123);
        let steps = 200;
        let mut worst: f64 = 0.0;
        let (mut f, mut g) = (vec![0.0; 8], vec![0.0; 8]);
        for _ in 0..100 {
            // Paths inside the reach (0.2 of the summed torques) and beyond it (saturation).
            let reach = scale * if rng.below(2) == 0 { 0.2 } else { 1.0 };
            let (m0, m1) = (rng.unit() * reach * rng.uniform(), rng.unit() * reach * rng.uniform());
            let dm = (m1 - m0).norm() / f64::from(steps);
            alloc.allocate(&m0, &mut f);
            for s in 1..=steps {
                let m = m0 + (m1 - m0) * (f64::from(s) / f64::from(steps));
                alloc.allocate(&m, &mut g);
                let df = f.iter().zip(&g).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
                // Slope in units of F_max per (summed torque): 1 for a thruster carrying a
                // demand alone.
                worst = worst.max((df / DEFAULT_MAX_THRUST_N) / (dm / scale));
                std::mem::swap(&mut f, &mut g);
            }
        }
        // The slope of a piecewise-linear allocation is that of its bases' inverses: 15.5 at
        // most over these paths (measured; the limit is a regression limit with a slack of
        // 3). A jump between twins is a change of O(F_max) in one step of the path: without
        // the tie-break the largest slope here was 2477.
        assert!(worst < 50.0, "thrust changes at {worst:.1} times the demand's rate");
    }
}
