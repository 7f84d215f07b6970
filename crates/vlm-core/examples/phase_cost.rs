//! Wall time and integrator work per 20 s phase of the paper scenario.
//! `cargo run --release -p vlm-core --example phase_cost -- [duration_s] [method] [rtol]`.
use std::time::Instant;
use vlm_core::scenario::Scenario;
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

fn main() {
    let mut sc = Scenario::paper();
    if let Some(d) = std::env::args().nth(1) {
        sc.duration_s = d.parse().expect("duration");
    }
    if let Some(m) = std::env::args().nth(2) {
        sc.integrator.method = serde_json::from_value(serde_json::Value::String(m)).expect("method");
    }
    if let Some(r) = std::env::args().nth(3) {
        sc.integrator.rtol = r.parse().expect("rtol");
    }
    let mut sim = Simulation::try_from(&sc).expect("valid");
    let mut obs = Discard;
    let mut last = sim.stats();
    let mut t_wall = Instant::now();
    let mut next = 20.0;
    while !sim.finished() {
        sim.step_period(&mut obs).expect("step");
        if sim.time_s() >= next - 1e-9 {
            let s = sim.stats();
            println!(
                "{:5.0} s  wall {:6.3} s  steps {:8}  rejected {:6}  rhs {:9}",
                next,
                t_wall.elapsed().as_secs_f64(),
                s.accepted_steps - last.accepted_steps,
                s.rejected_steps - last.rejected_steps,
                s.rhs_evaluations - last.rhs_evaluations
            );
            last = s;
            t_wall = Instant::now();
            next += 20.0;
        }
    }
}
