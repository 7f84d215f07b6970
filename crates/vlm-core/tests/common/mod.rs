//! A counting global allocator for the tests that check that hot paths allocate nothing.
//! Each test binary that uses it installs it as its own `#[global_allocator]`, so no other
//! test's allocations are counted.
//!
//! Only the allocations of the thread that asked for counting ([`count_here`]) are counted:
//! the test harness's own thread allocates too (its first line of output allocates stdout's
//! buffer), and on a loaded machine it may do so while the test counts. A counter of every
//! thread made `allocation_no_alloc` fail under load with 4 allocations that were not the
//! allocator's.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Counts the allocations of the threads that set [`count_here`]; forwards everything to
/// the system allocator.
pub struct Counting;

thread_local! {
    /// Whether this thread's allocations are counted now (a constant initialiser: reading
    /// it allocates nothing, as an allocator requires).
    static COUNT_HERE: Cell<bool> = const { Cell::new(false) };
}

/// Allocations counted so far.
pub static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

/// Starts (`true`) or stops counting this thread's allocations.
pub fn count_here(on: bool) {
    COUNT_HERE.with(|c| c.set(on));
}

// SAFETY: forwards to the system allocator; only counts.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // `try_with`: no panic while the thread's locals are torn down.
        if COUNT_HERE.try_with(Cell::get).unwrap_or(false) {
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

/// The counter counts: one allocation of this thread, counted (so a test that finds none
/// cannot pass because nothing is counted).
pub fn assert_counting_works() {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    count_here(true);
    let v = std::hint::black_box(vec![0u8; 16]);
    count_here(false);
    drop(v);
    assert!(ALLOCATIONS.load(Ordering::SeqCst) > before, "the counting allocator counts nothing");
}
