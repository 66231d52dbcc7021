//! In closed loop, the input bounds and rate limits hold on every applied command (flying start
//! and from rest on IMS, real-time iteration and converged SQP).

mod common;

use kfc_bicycle::{Params, State};
use kfc_nmpc::Settings;

fn check(run: &common::Run, settings: &Settings, what: &str) {
    let p = Params::default();
    let tol = 1e-9;
    let mut prev: Option<(f64, f64)> = None;
    let (mut max_da, mut max_dd): (f64, f64) = (0.0, 0.0);
    for (k, (c, _)) in run.outputs.iter().enumerate() {
        assert!(c.accel_mps2.abs() <= p.accel_max_mps2 + tol, "{what}: accel bound at step {k}: {}", c.accel_mps2);
        assert!(c.steer_rad.abs() <= p.steer_max_rad + tol, "{what}: steer bound at step {k}: {}", c.steer_rad);
        assert!(c.speed_mps >= p.speed_min_mps && c.speed_mps <= p.speed_max_mps, "{what}: speed at step {k}");
        if let Some((a, d)) = prev {
            let (da, dd) = ((c.accel_mps2 - a).abs(), (c.steer_rad - d).abs());
            max_da = max_da.max(da);
            max_dd = max_dd.max(dd);
            assert!(da <= settings.jerk_max_mps3 * common::PERIOD_S + tol, "{what}: jerk at step {k}: {da}");
            assert!(dd <= p.steer_rate_max_radps * common::PERIOD_S + tol, "{what}: steer rate at step {k}: {dd}");
        }
        prev = Some((c.accel_mps2, c.steer_rad));
    }
    println!("{what}: max |Δa| {max_da:.4} m/s², max |Δδ| {max_dd:.5} rad per 10 ms step");
}

#[test]
fn bounds_and_rate_limits_hold_on_every_command() {
    let traj = common::feasible("IMS");
    let steps = 2000;
    for iterations in [1u16, 10] {
        let settings = Settings { sqp_iterations: iterations, ..Settings::default() };
        let flying = common::on_reference(&traj, 0.0);
        let run = common::closed_loop(settings, &traj, flying, steps);
        check(&run, &settings, &format!("flying start, {iterations} SQP iterations"));
        let rest = State { v_mps: 0.0, ..flying };
        let run = common::closed_loop(settings, &traj, rest, steps);
        check(&run, &settings, &format!("from rest, {iterations} SQP iterations"));
    }
}
