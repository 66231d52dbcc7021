//! Links the no_std crates of the control path without std or alloc.
#![no_std]

use kfc_bicycle::{FlatSample, Input, Params, Reference, State, model};
use kfc_core::{Controller, Kfc, Measurement, MonitorSettings, Settings, StateMonitor};

/// A reference the size of the control path's needs: a straight line at 2 m/s.
struct Line;

impl Reference for Line {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        FlatSample { t_s, x_m: 2.0 * t_s, vx_mps: 2.0, ..FlatSample::default() }
    }
}

/// One RK4 step and the Euler Jacobians, callable from C: forces the code to be linked.
#[unsafe(no_mangle)]
pub extern "C" fn kfc_nostd_bicycle_step(x: f64, v: f64, delta: f64) -> f64 {
    let p = Params::default();
    let s = State { x_m: x, y_m: 0.0, theta_rad: 0.0, v_mps: v };
    let u = Input { a_mps2: 0.0, delta_rad: delta };
    let (a, _) = model::euler_jacobians(&p, &s, &u, 0.01);
    model::rk4_step(&p, &s, &u, 0.01).theta_rad + a[(0, 2)]
}

/// One KFC step from a stack-only controller: the steering command, or NaN on error.
#[unsafe(no_mangle)]
pub extern "C" fn kfc_nostd_kfc_step(t: f64, x: f64, y: f64, theta: f64, v: f64) -> f64 {
    let Ok(mut kfc) = Kfc::new(Params::default(), Settings::default()) else {
        return f64::NAN;
    };
    let s = State { x_m: x, y_m: y, theta_rad: theta, v_mps: v };
    kfc.reset(t, &s);
    match kfc.step(t, &s, &mut Line) {
        Ok(out) => out.command.steer_rad,
        Err(_) => f64::NAN,
    }
}

/// The state monitor judging a state after a good one, callable from C: 0 accepted, 1 refused,
/// -1 invalid settings.
#[unsafe(no_mangle)]
pub extern "C" fn kfc_nostd_monitor_judge(x: f64, stamp_s: f64, now_s: f64) -> i32 {
    let Ok(limits) = MonitorSettings::default().limits(&Params::default(), 0.01, 0.05) else {
        return -1;
    };
    let mut monitor = StateMonitor::new(limits);
    let first = Measurement { state: State::default(), stamp_s: 0.0, seq: 1 };
    let _ = monitor.judge(Ok(first), 0.0);
    let next = Measurement { state: State { x_m: x, ..State::default() }, stamp_s, seq: 2 };
    match monitor.judge(Ok(next), now_s).verdict {
        Ok(_) => 0,
        Err(_) => 1,
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
