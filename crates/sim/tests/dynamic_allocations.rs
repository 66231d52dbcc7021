//! Advancing the dynamic plant allocates nothing.

use kfc_core::{Command, DriveMode, State};
use kfc_sim::{DynamicParams, DynamicPlant, SimPlant};

#[global_allocator]
static GLOBAL: kfc_testkit::CountingAllocator = kfc_testkit::CountingAllocator;

#[test]
fn ten_thousand_steps_allocate_nothing() {
    let mut p = DynamicPlant::new(DynamicParams::default()).unwrap();
    p.reset(&State::default());
    let before = kfc_testkit::allocations();
    for k in 0..10_000 {
        let mode = if k < 8000 { DriveMode::Drive } else { DriveMode::Brake };
        let steer_rad = if k % 2000 < 1000 { 0.4 } else { -0.4 };
        p.advance(&Command { speed_mps: 12.0, steer_rad, accel_mps2: 0.0, mode }, 0.001);
        p.advance(&Command { speed_mps: 12.0, steer_rad, accel_mps2: 0.0, mode }, 0.0);
    }
    let after = kfc_testkit::allocations();
    assert!(p.dynamic_state().is_finite());
    assert_eq!(after - before, 0, "advance allocated {} times", after - before);
}
