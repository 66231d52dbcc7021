//! 10 000 KFC steps allocate nothing.

use kfc_core::{Controller, Kfc, Params, Settings, State};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Trajectory, builtin};

#[global_allocator]
static GLOBAL: kfc_testkit::CountingAllocator = kfc_testkit::CountingAllocator;

#[test]
fn ten_thousand_kfc_steps_allocate_nothing() {
    let track = builtin::by_name("figure8").unwrap();
    let traj = Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).unwrap();
    let mut reference = traj.sampler();
    let mut kfc = Kfc::new(Params::default(), Settings::default()).unwrap();
    let mut state = State { x_m: 0.1, y_m: -0.2, theta_rad: 0.7, v_mps: 3.0 };
    kfc.reset(0.0, &state);
    let before = kfc_testkit::allocations();
    for k in 0..10_000 {
        let t = k as f64 * 0.01;
        let out = kfc.step(t, &state, &mut reference).unwrap();
        state.v_mps = out.command.speed_mps;
        state.theta_rad += 0.001;
    }
    let allocations = kfc_testkit::allocations() - before;
    assert_eq!(allocations, 0, "KFC steps allocated {allocations} times");
}
