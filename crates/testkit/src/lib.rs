//! Test support shared by the crates' tests and benches: where the shared track data is, and
//! a counting allocator.
//!
//! [`CountingAllocator`] forwards to the system allocator and counts every allocation and
//! reallocation, so a test can assert that a control step allocates nothing:
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: kfc_testkit::CountingAllocator = kfc_testkit::CountingAllocator;
//!
//! let before = kfc_testkit::allocations();
//! // ... the code under test ...
//! assert_eq!(kfc_testkit::allocations() - before, 0);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

thread_local! {
    /// Allocations of this thread: the test harness's own threads (its output capture, its
    /// timers) allocate while a test runs, and must not count against the code under test.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count() {
    // `try_with`: during thread teardown the counter may be gone; nothing to count then.
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// A global allocator that counts allocations (install it with `#[global_allocator]`).
pub struct CountingAllocator;

// SAFETY: forwards every call to the system allocator with the caller's arguments, only counting.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations and reallocations counted so far on the calling thread (the code under test runs
/// on the test's own thread).
pub fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// The directory beside the checkout that holds the shared data (`tracks/`, `paper/`): it is not
/// copied into the project (the tracks are GPL-3.0 data of another repository).
pub fn shared_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
}

/// The F1tenth tracks: `$KFC_TRACKS_DIR`, else `../shared/tracks` beside the checkout.
pub fn tracks_dir() -> std::path::PathBuf {
    std::env::var_os("KFC_TRACKS_DIR").map_or_else(|| shared_dir().join("tracks"), std::path::PathBuf::from)
}

/// The paper's own numbers (`../shared/paper/` beside the checkout).
pub fn paper_dir() -> std::path::PathBuf {
    shared_dir().join("paper")
}
