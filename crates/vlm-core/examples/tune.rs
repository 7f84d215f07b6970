//! Valve-loop tuning study: runs the thrust phase of the paper scenario (0-180 s) for a
//! grid of PI gains and prints each step's rise time and overshoot.
//! `cargo run --release -p vlm-core --example tune`.
use vlm_core::control::ThrustPiParams;
use vlm_core::scenario::Scenario;
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

fn main() {
    let grid: Vec<(f64, f64, bool, Option<f64>)> = std::env::args()
        .skip(1)
        .map(|a| {
            let v: Vec<&str> = a.split(',').collect();
            (
                v[0].parse().expect("kp"),
                v[1].parse().expect("ki"),
                v.get(2).is_none_or(|s| *s != "noff"),
                v.get(3).map(|s| s.parse().expect("limit")),
            )
        })
        .collect();
    for (kp, ki, ff, lim) in grid {
        let mut sc = Scenario::paper();
        sc.duration_s = 180.0;
        sc.valve_control = ThrustPiParams {
            kp_v_n: kp,
            ki_v_n_s: ki,
            model_feedforward: ff,
            integral_limit_v: lim,
            ..ThrustPiParams::PAPER
        };
        let mut sim = Simulation::try_from(&sc).expect("valid");
        let s = sim.run(&mut Discard).expect("runs");
        print!("kp {kp:>8} ki {ki:>9} ff {ff} lim {lim:?}:");
        for v in s.valve_steps.iter().filter(|v| v.channel == 0) {
            print!(
                " [{:.2}->{:.2} mN {:.3} s {:.0}%]",
                v.from_n * 1e3,
                v.to_n * 1e3,
                v.rise_time_s.unwrap_or(f64::NAN),
                v.overshoot * 100.0
            );
        }
        println!();
    }
}
