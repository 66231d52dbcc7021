//! Advancing the dynamic plant allocates nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use kfc_core::{Command, DriveMode, State};
use kfc_sim::{DynamicParams, DynamicPlant, SimPlant};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator, only counting calls.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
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
fn ten_thousand_steps_allocate_nothing() {
    let mut p = DynamicPlant::new(DynamicParams::default()).unwrap();
    p.reset(&State::default());
    let before = ALLOCS.load(Ordering::Relaxed);
    for k in 0..10_000 {
        let mode = if k < 8000 { DriveMode::Drive } else { DriveMode::Brake };
        let steer_rad = if k % 2000 < 1000 { 0.4 } else { -0.4 };
        p.advance(&Command { speed_mps: 12.0, steer_rad, accel_mps2: 0.0, mode }, 0.001);
        p.advance(&Command { speed_mps: 12.0, steer_rad, accel_mps2: 0.0, mode }, 0.0);
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert!(p.dynamic_state().is_finite());
    assert_eq!(after - before, 0, "advance allocated {} times", after - before);
}
