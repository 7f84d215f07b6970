//! `allocation`: one call of `Allocator::allocate` (torque to thrusts, docs/model.md §9b):
//! the paper's four thrusters by the closed form and by least squares, and 16 thrusters of
//! random geometry by least squares, each over 1000 fixed pseudo-random torque demands up to
//! twice the layout's reach (saturated requests included). Criterion reports the time per
//! 1000 calls.
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;
use vlm_core::attitude::{AllocationMethod, Allocator, ThrusterGeometry};

/// A fixed sequence in [0, 1) (a linear congruential generator: reproducible, no crate).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

fn demands(rng: &mut Lcg, cols: &[Vector3<f64>], max: &[f64]) -> Vec<Vector3<f64>> {
    let reach: f64 = cols.iter().zip(max).map(|(c, m)| c.norm() * m).sum();
    (0..1000)
        .map(|_| Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)) * reach)
        .collect()
}

fn allocation(c: &mut Criterion) {
    let mut rng = Lcg(42);
    let b = ThrusterGeometry::default().torque_matrix();
    let paper: Vec<Vector3<f64>> = (0..4).map(|i| b.column(i).into_owned()).collect();
    let random16: Vec<Vector3<f64>> = (0..16)
        .map(|_| {
            let r = Vector3::new(rng.range(-0.05, 0.05), rng.range(-0.05, 0.05), rng.range(-0.05, 0.05));
            r.cross(
                &Vector3::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)).normalize(),
            )
        })
        .collect();
    let max16: Vec<f64> = (0..16).map(|_| rng.range(0.2e-3, 2e-3)).collect();
    let cases = [
        ("paper_closed_form", paper.clone(), vec![1.25e-3; 4], AllocationMethod::Auto),
        ("paper_least_squares", paper, vec![1.25e-3; 4], AllocationMethod::LeastSquares),
        ("random16_least_squares", random16, max16, AllocationMethod::LeastSquares),
    ];
    let mut group = c.benchmark_group("allocate_1000_calls");
    for (name, cols, max, method) in cases {
        let mut a = Allocator::new(&cols, &max, method).expect("valid layout");
        let ds = demands(&mut rng, &cols, &max);
        let mut f = vec![0.0; cols.len()];
        group.bench_function(name, |bench| {
            bench.iter(|| {
                for m in &ds {
                    black_box(a.allocate(black_box(m), &mut f));
                }
            });
        });
    }
    group.finish();
}

criterion_group!(benches, allocation);
criterion_main!(benches);
