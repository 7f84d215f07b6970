//! `thruster_count`: the cost of a run against the number of thrusters (1, 2, 4, 8, 16), in
//! both stepping modes, for thrusters that are identical and for thrusters whose chips differ.
//!
//! The manoeuvre is the same for every count: propulsion only (`"body": "external"`, so that
//! the attitude does not differ between layouts), 20 s of the paper's thrust levels (0.5 mN,
//! then 1 mN from 10 s) on every thruster. Identical thrusters under identical commands share
//! their PWM periods (docs/model.md §10c), so their cost should stay near one thruster's;
//! with each chip's throat 1 % apart from the next, every channel is integrated and the cost
//! grows with the count. docs/performance.md states the measured growth.
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use vlm_core::scenario::{BodyModel, Command, Scenario, Stepping};
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

/// `n` thrusters around the body, all under the same thrust schedule; `dispersed`: each
/// chip's throat area 1 % larger than the previous one's.
fn scenario(n: usize, dispersed: bool, stepping: Stepping) -> Scenario {
    let mut sc = Scenario::paper();
    let template = sc.thrusters[0].clone();
    sc.thrusters = (0..n)
        .map(|c| {
            let mut t = template.clone();
            let a = std::f64::consts::TAU * c as f64 / n as f64;
            t.position_m = [0.025 * a.cos(), 0.025 * a.sin(), 0.07];
            t.direction = [-a.sin(), a.cos(), 0.0];
            if dispersed {
                let area = sc.thruster.throat_area_m2 * (1.0 + 0.01 * c as f64);
                t.thruster.insert("throat_area_m2".to_owned(), serde_json::Value::from(area));
            }
            t
        })
        .collect();
    sc.body = BodyModel::External;
    sc.duration_s = 20.0;
    sc.commands = vec![
        Command::Thrust { at_s: 0.0, thrust_n: vec![5e-4; n] },
        Command::Thrust { at_s: 10.0, thrust_n: vec![1e-3; n] },
    ];
    sc.integrator.stepping = stepping;
    sc
}

fn thruster_count(c: &mut Criterion) {
    for (mode, stepping) in [("exact", Stepping::Exact), ("fast", Stepping::Fast)] {
        for (chips, dispersed) in [("identical", false), ("dispersed", true)] {
            let mut group = c.benchmark_group(format!("thrusters_20s_{mode}_{chips}"));
            for n in [1, 2, 4, 8, 16] {
                let sc = scenario(n, dispersed, stepping);
                group.bench_with_input(BenchmarkId::from_parameter(n), &sc, |b, sc| {
                    b.iter(|| {
                        Simulation::try_from(sc)
                            .expect("valid")
                            .run(&mut Discard)
                            .expect("runs")
                            .total_impulse_n_s
                    });
                });
            }
            group.finish();
        }
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(5));
    targets = thruster_count
}
criterion_main!(benches);
