//! `pwm_loop`: one valve + thruster channel under PI control at steady thrust, 200 PWM
//! periods (1 s of simulated time) per iteration; criterion reports the time per second
//! simulated (divide by 200 for the time per PWM period).
use criterion::{Criterion, criterion_group, criterion_main};
use vlm_benches::steady_single_channel;
use vlm_core::system::simulation::Discard;

fn pwm_loop(c: &mut Criterion) {
    let mut group = c.benchmark_group("pwm_loop");
    for (name, thrust) in [("0.5mN_dry", 0.5e-3), ("1.0mN_wet", 1.0e-3)] {
        let settled = steady_single_channel(thrust, 5.0);
        group.bench_function(name, |b| {
            b.iter_batched(
                || settled.clone(),
                |mut sim| {
                    for _ in 0..200 {
                        sim.step_period(&mut Discard).expect("runs");
                    }
                    sim
                },
                criterion::BatchSize::SmallInput,
            );
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = pwm_loop
}
criterion_main!(benches);
