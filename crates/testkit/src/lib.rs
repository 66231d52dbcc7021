//! Test support shared by the crates' tests.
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
use std::sync::atomic::{AtomicU64, Ordering};

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

/// A global allocator that counts allocations (install it with `#[global_allocator]`).
pub struct CountingAllocator;

// SAFETY: forwards every call to the system allocator with the caller's arguments, only counting.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for CountingAllocator {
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

/// Allocations and reallocations counted so far in this process (all threads).
pub fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}
