//! 10 000 KFC steps allocate nothing.

use kfc_core::{Controller, Kfc, Params, PathKfc, PathSettings, Settings, State};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Trajectory, builtin};

#[global_allocator]
static GLOBAL: kfc_testkit::CountingAllocator = kfc_testkit::CountingAllocator;

fn kfc_steps() {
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

/// The counter is global to the process: the two measurements run one after the other in one test.
#[test]
fn ten_thousand_steps_of_each_flatness_controller_allocate_nothing() {
    kfc_steps();
    kfc_path_steps();
}

fn kfc_path_steps() {
    let track = builtin::by_name("uloop").unwrap();
    let traj = Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).unwrap();
    let mut reference = traj.sampler();
    let mut c =
        PathKfc::new(Params::default(), PathSettings { slip_filter_s: 0.05, ..PathSettings::default() }).unwrap();
    let mut state = State { x_m: 0.1, y_m: -0.2, theta_rad: 0.7, v_mps: 3.0 };
    c.reset(0.0, &state);
    let before = kfc_testkit::allocations();
    for k in 0..10_000 {
        let out = c.step(k as f64 * 0.01, &state, &mut reference).unwrap();
        state.v_mps = out.command.speed_mps;
        state.x_m += 0.01;
    }
    assert_eq!(kfc_testkit::allocations() - before, 0, "kfc-path steps allocated");
}
