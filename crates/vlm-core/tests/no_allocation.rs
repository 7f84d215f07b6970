//! The step loop allocates nothing: a counting global allocator around PWM periods of the
//! paper scenario in steady operation (thrust and attitude phases; commands and the recorder
//! at their own instants may allocate, the integration may not).

mod common;

use std::sync::atomic::Ordering;

use common::{ALLOCATIONS, Counting, count_here};

use vlm_core::scenario::{Scenario, Stepping};
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Exact stepping, then fast stepping (its windows and fits are allocated once, when the
/// run is set up, docs/model.md §10c: the periods it integrates, fits and predicts allocate
/// nothing). One test: the counting allocator is global, a second test thread would count.
#[test]
fn pwm_periods_allocate_nothing() {
    common::assert_counting_works();
    periods_allocate_nothing(Stepping::Exact);
    periods_allocate_nothing(Stepping::Fast);
}

fn periods_allocate_nothing(stepping: Stepping) {
    let mut scenario = Scenario::paper();
    scenario.integrator.stepping = stepping;
    let mut sim = Simulation::try_from(&scenario).expect("valid");
    // Into the thrust phase (0.5 mN, chamber dry), past the first command.
    while sim.time_s() < 5.0 {
        sim.step_period(&mut Discard).expect("runs");
    }
    let mut checked = 0;
    for (from, to) in [(5.0, 6.0), (30.0, 31.0), (200.0, 201.0)] {
        while sim.time_s() < from {
            sim.step_period(&mut Discard).expect("runs");
        }
        ALLOCATIONS.store(0, Ordering::SeqCst);
        count_here(true);
        while sim.time_s() < to {
            sim.step_period(&mut Discard).expect("runs");
            checked += 1;
        }
        count_here(false);
        let n = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(n, 0, "{n} allocations in the PWM periods from {from} s to {to} s");
    }
    assert_eq!(checked, 600);
}
