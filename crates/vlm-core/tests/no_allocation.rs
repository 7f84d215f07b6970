//! The step loop allocates nothing: a counting global allocator around PWM periods of the
//! paper scenario in steady operation (thrust and attitude phases; commands and the recorder
//! at their own instants may allocate, the integration may not).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use vlm_core::scenario::Scenario;
use vlm_core::system::Simulation;
use vlm_core::system::simulation::Discard;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn pwm_periods_allocate_nothing() {
    let mut sim = Simulation::new(&Scenario::paper()).expect("valid");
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
        COUNTING.store(true, Ordering::SeqCst);
        while sim.time_s() < to {
            sim.step_period(&mut Discard).expect("runs");
            checked += 1;
        }
        COUNTING.store(false, Ordering::SeqCst);
        let n = ALLOCATIONS.load(Ordering::SeqCst);
        assert_eq!(n, 0, "{n} allocations in the PWM periods from {from} s to {to} s");
    }
    assert_eq!(checked, 600);
}
