//! What the recorder costs: the paper scenario's first 120 s with the recorder at 0.01 Hz,
//! 100 Hz (the default), and 200 Hz with every PWM edge, each run twice, observer that keeps
//! every sample in memory. `cargo run --release -p vlm-core --example recorder_cost`.
use std::time::Instant;
use vlm_core::scenario::Scenario;
use vlm_core::system::{Observer, Sample, Simulation};

struct Count(usize, f64);
impl Observer for Count {
    fn sample(&mut self, s: &Sample) {
        self.0 += 1;
        self.1 += s.totals.total_thrust_n;
    }
}

fn main() {
    for (rate, edges) in
        [(0.01, false), (100.0, false), (200.0, true), (0.01, false), (100.0, false), (200.0, true)]
    {
        let mut sc = Scenario::paper();
        sc.duration_s = 120.0;
        sc.recorder.rate_hz = rate;
        sc.recorder.pwm_edges = edges;
        let mut obs = Count(0, 0.0);
        let start = Instant::now();
        Simulation::try_from(&sc).expect("valid").run(&mut obs).expect("runs");
        println!(
            "rate {rate:>6} Hz, edges {edges:<5}: {:>7} samples, {:.3} s wall",
            obs.0,
            start.elapsed().as_secs_f64()
        );
    }
}
