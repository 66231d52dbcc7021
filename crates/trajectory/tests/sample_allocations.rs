//! One million samples of a trajectory allocate nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use kfc_trajectory::{FeasibleSettings, FrictionLimit, Trajectory, builtin};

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
fn one_million_samples_allocate_nothing() {
    let track = builtin::by_name("uloop").unwrap();
    let traj = Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).unwrap();
    let mut cursor = traj.cursor();
    let before = ALLOCS.load(Ordering::Relaxed);
    let mut acc = 0.0;
    for k in 0..500_000 {
        let t = k as f64 * 0.001;
        acc += traj.sample_with(&mut cursor, t).x_m;
        acc += traj.sample(t * 1.7).vy_mps;
    }
    let after = ALLOCS.load(Ordering::Relaxed);
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "sampling allocated {} times", after - before);
}
