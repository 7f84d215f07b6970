//! Prints a trace of a scenario (first channel, tank, attitude) at the recorder rate and the
//! run summary. `cargo run --release -p vlm-core --example trace -- [duration_s] [every_n]`.
use vlm_core::scenario::Scenario;
use vlm_core::system::{Observer, Sample, Simulation};

struct Print {
    every: usize,
    n: usize,
}
impl Observer for Print {
    fn sample(&mut self, s: &Sample) {
        self.n += 1;
        if self.n.is_multiple_of(self.every) {
            let c = &s.channels()[0];
            println!(
                "t {:8.3} F {:.4e} ref {:.4e} duty {:.3} x {:.3e} i {:.3} p1 {:.4e} m1 {:.3e} m3 {:.3e} liq {:.3e} T {:.2} pt {:.4e} eul {:?} err {:.3}",
                s.time_s,
                c.thruster.thrust_n,
                c.thruster.thrust_command_n,
                c.valve.duty,
                c.valve.plunger_position_m,
                c.valve.current_a,
                c.thruster.chamber_pressure_pa,
                c.thruster.valve_mass_flow_kg_s,
                c.thruster.nozzle_mass_flow_kg_s,
                c.thruster.chamber_liquid_kg,
                c.thruster.chip_temperature_k,
                s.tank.pressure_pa,
                s.attitude.euler_deg.map(|v| (v * 100.0).round() / 100.0),
                s.attitude.error_deg
            );
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut sc = Scenario::paper();
    if let Some(d) = args.get(1) {
        sc.duration_s = d.parse().expect("duration");
    }
    let every = args.get(2).map_or(10, |v| v.parse().expect("every"));
    if let Some(path) = args.get(3) {
        sc = Scenario::from_json(&std::fs::read_to_string(path).expect("read")).expect("scenario");
    }
    let mut sim = Simulation::try_from(&sc).expect("valid");
    match sim.run(&mut Print { every, n: 0 }) {
        Ok(s) => {
            let mut s = s;
            s.valve_steps.retain(|v| v.channel == 0);
            println!("{}", serde_json::to_string_pretty(&s).expect("json"));
        }
        Err(e) => println!("error: {e}"),
    }
}
