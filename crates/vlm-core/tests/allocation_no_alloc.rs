//! `Allocator::allocate` allocates nothing: a counting global allocator (its own test binary,
//! so no other test's allocations are counted) around thousands of calls for the closed form
//! and for least squares on 4 and 16 thrusters, saturated requests included.

mod common;

use std::sync::atomic::Ordering;

use common::{ALLOCATIONS, Counting, count_here};

use nalgebra::Vector3;
use vlm_core::attitude::{AllocationMethod, Allocator, MAX_THRUSTERS, ThrusterGeometry};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn allocate_does_not_allocate() {
    common::assert_counting_works();
    let g = ThrusterGeometry::default();
    let b = g.torque_matrix();
    let cols: Vec<Vector3<f64>> = (0..4).map(|i| b.column(i).into_owned()).collect();
    // 16 thrusters: the paper's four columns rotated about the axes, unequal limits.
    let cols16: Vec<Vector3<f64>> = (0..MAX_THRUSTERS)
        .map(|i| {
            let c = cols[i % 4];
            let k = (i / 4) as f64;
            Vector3::new(c.x * (1.0 + 0.1 * k), c.y - 0.01 * k * c.z, c.z + 0.005 * k)
        })
        .collect();
    let max16: Vec<f64> = (0..MAX_THRUSTERS).map(|i| 0.5e-3 + 1e-4 * i as f64).collect();
    let mut allocators = vec![
        Allocator::new(&cols, &[1.25e-3; 4], AllocationMethod::Auto).unwrap(),
        Allocator::new(&cols, &[1.25e-3; 4], AllocationMethod::LeastSquares).unwrap(),
        Allocator::new(&cols16, &max16, AllocationMethod::Auto).unwrap(),
    ];
    let mut thrust = [0.0; MAX_THRUSTERS];
    let mut saturated = 0;
    let mut calls = 0;
    for a in &mut allocators {
        let f = &mut thrust[..a.thruster_count()];
        ALLOCATIONS.store(0, Ordering::SeqCst);
        count_here(true);
        for k in 0..3000 {
            let s = f64::from(k);
            // Up to ~3x the reach about x and y: many saturated requests.
            let m = Vector3::new((0.37 * s).sin(), (0.61 * s).cos(), (1.3 * s).sin())
                * (2.5e-4 * (0.01 * s).sin());
            let out = a.allocate(&m, f);
            saturated += usize::from(out.saturated);
            calls += 1;
        }
        a.allocate(&Vector3::new(f64::NAN, 0.0, 0.0), f);
        count_here(false);
        let n = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(n, 0, "{n} allocations in {:?} allocate calls", a.method());
    }
    assert_eq!(calls, 9000);
    assert!(saturated > 1000, "{saturated}");
}
