//! `stepping`: the whole 600 s paper scenario, exact and fast stepping (docs/model.md
//! §10c) in the same run, so that the two are compared on the same machine in the same
//! minute. The real-time factor is 600 s divided by the time per iteration; issue 13's
//! target is 1000x (0.6 s) for the fast mode on one thread. The accuracy of the fast mode
//! against the exact one is tested in `crates/vlm-core/tests/fast.rs`.
use criterion::{Criterion, criterion_group, criterion_main};
use vlm_core::scenario::{Scenario, Stepping};
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

fn stepping(c: &mut Criterion) {
    let mut group = c.benchmark_group("paper_600s");
    for (name, mode) in [("exact", Stepping::Exact), ("fast", Stepping::Fast)] {
        let mut sc = Scenario::paper();
        sc.integrator.stepping = mode;
        group.bench_function(name, |b| {
            b.iter(|| {
                Simulation::try_from(&sc).expect("valid").run(&mut Discard).expect("runs").total_impulse_n_s
            });
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(40));
    targets = stepping
}
criterion_main!(benches);
