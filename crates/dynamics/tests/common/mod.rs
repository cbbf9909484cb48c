//! Shared by the no-allocation test binaries: a global allocator that
//! counts allocations (each binary installs it with `#[global_allocator]`,
//! and holds one test, so nothing else allocates meanwhile).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Forwards to the system allocator; counts `alloc` and `realloc` calls.
pub struct Counting;

/// Allocations so far.
pub static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// The allocations `f` makes.
#[allow(dead_code)] // not every binary that installs the counter uses it
pub fn allocations(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
}

/// `count(horizon)` gives the allocations of a single run and of a batch
/// over `horizon`: after a warm-up (first-use initialisation allocates),
/// a short and a long horizon that share their set-up must give the same
/// counts, and the counter must count.
#[allow(dead_code)]
pub fn assert_steps_do_not_allocate(
    what: &str,
    short: f64,
    long: f64,
    count: impl Fn(f64) -> (usize, usize),
) {
    count(short);
    let a = count(short);
    let b = count(long);
    assert_eq!(a, b, "{what}: allocations (single, batch) grow with the steps");
    assert!(a.0 > 0, "the counter counts");
}
