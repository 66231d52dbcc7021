//! The heading reference is unwrapped to the measured θ: a car that has turned several times
//! (θ far outside ±π) heading along a reference at ±π does not try to spin back.

use kfc_bicycle::{FlatSample, Params, Reference, State};
use kfc_core::Controller;
use kfc_nmpc::{Nmpc, Settings};

/// A reference along −x at 3 m/s, heading π, crossing the ±π cut as y wiggles.
struct Back;
impl Reference for Back {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        let w = 0.05 * (3.0 * t_s).sin();
        FlatSample { t_s, x_m: -3.0 * t_s, y_m: 0.0, vx_mps: -3.0, vy_mps: w, ..Default::default() }
    }
}

#[test]
fn heading_is_unwrapped_to_the_measured_theta() {
    use core::f64::consts::PI;
    for laps in [-3.0, 0.0, 2.0, 7.0] {
        let mut nmpc = Nmpc::new(Params::default(), Settings::default()).unwrap();
        let x = State { x_m: 0.0, y_m: 0.0, theta_rad: PI + 2.0 * PI * laps, v_mps: 3.0 };
        nmpc.reset(0.0, &x);
        let out = nmpc.step(0.0, &x, &mut Back).unwrap();
        assert!(out.command.steer_rad.abs() < 0.05, "laps {laps}: steer {}", out.command.steer_rad);
        assert!(!out.status.solver_failed);
    }
}
