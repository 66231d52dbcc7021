//! Kinematic plant, feasible V_max 8 (a_max 2) on IMS, flying start: rmse_t below 0.05 m over
//! one lap, every step solved.

mod common;

use kfc_nmpc::Settings;

#[test]
fn tracks_ims_at_vmax_8_within_5_cm() {
    let traj = common::feasible("IMS");
    let steps = common::lap_steps(&traj);
    let x0 = common::on_reference(&traj, 0.0);
    let run = common::closed_loop(Settings::default(), &traj, x0, steps);
    println!(
        "IMS V_max 8, one lap ({steps} steps): rmse_t {:.4} m, max error {:.4} m, failures {}, max step {:.2} ms (debug)",
        run.rmse_t,
        run.max_err_m,
        run.failures,
        run.max_step_s * 1e3
    );
    assert_eq!(run.failures, 0);
    assert!(run.rmse_t < 0.05, "rmse_t {}", run.rmse_t);
}
