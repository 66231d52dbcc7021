//! Links the no_std crates of the control path without std or alloc.
#![no_std]

use kfc_bicycle::{Input, Params, State, model};

/// One RK4 step and the Euler Jacobians, callable from C: forces the code to be linked.
#[unsafe(no_mangle)]
pub extern "C" fn kfc_nostd_bicycle_step(x: f64, v: f64, delta: f64) -> f64 {
    let p = Params::default();
    let s = State { x_m: x, y_m: 0.0, theta_rad: 0.0, v_mps: v };
    let u = Input { a_mps2: 0.0, delta_rad: delta };
    let (a, _) = model::euler_jacobians(&p, &s, &u, 0.01);
    model::rk4_step(&p, &s, &u, 0.01).theta_rad + a[(0, 2)]
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
