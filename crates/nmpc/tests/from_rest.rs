//! Start from rest on the reference's start point: the real-time iteration (and the converged
//! SQP) must catch the reference (which passes the start at its full speed) and not be driven
//! off the path.

mod common;

use kfc_bicycle::State;
use kfc_nmpc::Settings;

#[test]
fn catches_the_reference_from_rest() {
    let traj = common::feasible("IMS");
    let steps = common::lap_steps(&traj);
    let x0 = State { v_mps: 0.0, ..common::on_reference(&traj, 0.0) };
    for iterations in [1u16, 10] {
        let settings = Settings { sqp_iterations: iterations, ..Settings::default() };
        let run = common::closed_loop(settings, &traj, x0, steps);
        // After the first 3 s the car should be back on the reference.
        let skip = 300;
        let late: Vec<f64> = run.states[skip..]
            .iter()
            .enumerate()
            .map(|(k, x)| {
                let r = traj.sample((k + skip) as f64 * common::PERIOD_S);
                (x.x_m - r.x_m).hypot(x.y_m - r.y_m)
            })
            .collect();
        let late_rms = (late.iter().map(|e| e * e).sum::<f64>() / late.len() as f64).sqrt();
        let late_max = late.iter().cloned().fold(0.0, f64::max);
        // Distance to the path (ignoring timing): the car lags at first, it must not leave the line.
        let path = traj.path();
        let max_path = run.states.iter().map(|x| path.project([x.x_m, x.y_m], None, 0).1).fold(0.0, f64::max);
        println!(
            "from rest, {iterations} SQP iterations: rmse_t {:.4} m over the lap, max error {:.3} m, max path distance {max_path:.4} m, after 3 s rms {late_rms:.4} m max {late_max:.4} m, failures {}",
            run.rmse_t, run.max_err_m, run.failures
        );
        assert_eq!(run.failures, 0);
        // While it catches up from 3 m behind, the car cuts a corner a little to close the time
        // gap; it stays far inside the 1.1 m half-width of the track.
        assert!(max_path < 0.6, "left the path: {max_path}");
        assert!(late_rms < 0.05, "not back on the reference: {late_rms}");
    }
}
