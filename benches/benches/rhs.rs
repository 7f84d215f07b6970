//! `rhs`: one evaluation of the full system's right-hand side (36 states, four channels in
//! operation).
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::SVector;
use std::hint::black_box;
use vlm_benches::paper_slice;
use vlm_core::integrators::OdeSystem;
use vlm_core::system::Simulation;
use vlm_core::system::model::{Held, MAX_THRUSTERS, state_len};
use vlm_core::system::simulation::Discard;

fn rhs(c: &mut Criterion) {
    let mut sim = Simulation::try_from(&paper_slice(600.0)).expect("valid");
    while sim.time_s() < 30.0 {
        sim.step_period(&mut Discard).expect("runs");
    }
    // The paper's 36 components (the coupled stepper's vector for four channels).
    let y = SVector::<f64, { state_len(4) }>::from_fn(|i, _| sim.state()[i]);
    let mut voltage_v = [0.0; MAX_THRUSTERS];
    voltage_v[..4].fill(12.0);
    let held = Held { model: sim.model(), voltage_v, modes: None, tank_feeds: true };
    let mut d = SVector::<f64, { state_len(4) }>::zeros();
    c.bench_function("rhs/full_system", |b| {
        b.iter(|| {
            held.rhs(0.0, black_box(&y), &mut d);
            black_box(d[0])
        });
    });
}

criterion_group!(benches, rhs);
criterion_main!(benches);
