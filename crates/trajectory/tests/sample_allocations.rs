//! One million samples of a trajectory allocate nothing.

use kfc_trajectory::{FeasibleSettings, FrictionLimit, Trajectory, builtin};

#[global_allocator]
static GLOBAL: kfc_testkit::CountingAllocator = kfc_testkit::CountingAllocator;

#[test]
fn one_million_samples_allocate_nothing() {
    let track = builtin::by_name("uloop").unwrap();
    let traj = Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).unwrap();
    let mut cursor = traj.cursor();
    let before = kfc_testkit::allocations();
    let mut acc = 0.0;
    for k in 0..500_000 {
        let t = k as f64 * 0.001;
        acc += traj.sample_with(&mut cursor, t).x_m;
        acc += traj.sample(t * 1.7).vy_mps;
    }
    let after = kfc_testkit::allocations();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "sampling allocated {} times", after - before);
}
