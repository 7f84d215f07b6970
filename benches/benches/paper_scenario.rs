//! `paper_scenario`: the embedded paper scenario, a 60 s slice (thrust phase) per
//! iteration. The full 600 s run is measured by `make bench` through the CLI's summary
//! (real-time factor), see docs/performance.md.
use criterion::{Criterion, criterion_group, criterion_main};
use vlm_benches::paper_slice;
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

fn paper(c: &mut Criterion) {
    let sc = paper_slice(60.0);
    c.bench_function("paper_scenario/60s", |b| {
        b.iter(|| {
            Simulation::try_from(&sc).expect("valid").run(&mut Discard).expect("runs").total_impulse_n_s
        });
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(20));
    targets = paper
}
criterion_main!(benches);
