//! The paper scenario's total impulse, propellant and wall time at each relative tolerance
//! given: `cargo run --release -p vlm-core --example accuracy -- [duration_s] rtol...`.
//! The tightest run is the reference the others are compared with.
use std::time::Instant;

use vlm_core::scenario::Scenario;
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let duration: f64 = args.first().map_or(600.0, |d| d.parse().expect("duration_s"));
    let mut rtols: Vec<f64> = args.iter().skip(1).map(|r| r.parse().expect("rtol")).collect();
    if rtols.is_empty() {
        rtols = vec![1e-9, 1e-6];
    }
    rtols.sort_by(f64::total_cmp);
    let mut reference: Option<(f64, f64)> = None;
    println!(
        "rtol      wall_s   rtf      total_impulse_n_s      expelled_kg            d_impulse  d_expelled  steps"
    );
    for rtol in rtols {
        let mut sc = Scenario::paper();
        sc.duration_s = duration;
        sc.integrator.rtol = rtol;
        let mut sim = Simulation::try_from(&sc).expect("valid");
        let start = Instant::now();
        let s = sim.run(&mut Discard).expect("run");
        let wall = start.elapsed().as_secs_f64();
        let (i_ref, m_ref) = *reference.get_or_insert((s.total_impulse_n_s, s.propellant_expelled_kg));
        println!(
            "{rtol:<8.0e}  {wall:7.3}  {:7.1}  {:.15e}  {:.15e}  {:9.2e}  {:9.2e}  {}",
            duration / wall,
            s.total_impulse_n_s,
            s.propellant_expelled_kg,
            (s.total_impulse_n_s - i_ref).abs() / i_ref,
            (s.propellant_expelled_kg - m_ref).abs() / m_ref,
            s.steps
        );
    }
}
