//! kfc-car follows a reference given as timed samples (`[trajectory] reference = "FILE.csv"`),
//! and the log (zstd-compressed here) judges the lap against that reference's own path.

mod common;

use kfc_trajectory::{Samples, Track, Trajectory};

#[test]
fn a_lap_of_timed_samples_over_shared_memory_completes_on_its_own_path() {
    // The samples: a constant-speed lap of the built-in loop at 2 m/s, every 10 ms, closing
    // sample included, written as `kfc traj -o` would.
    let track = Track::resolve("loop", None).unwrap();
    let planned = Trajectory::infeasible(&track, 2.0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("lap.csv");
    let mut text = String::from("t_s,x_m,y_m,note\n");
    let n = (planned.lap_time_s() / 0.01).floor() as usize;
    for k in 0..=n + 1 {
        let t = if k > n { planned.lap_time_s() } else { k as f64 * 0.01 };
        let s = planned.sample(t);
        text.push_str(&format!("{t},{},{},x\n", s.x_m, s.y_m));
    }
    std::fs::write(&csv, text).unwrap();
    assert!(Samples::load_csv(&csv).unwrap().closed);

    let s = common::Scenario::with_trajectory(
        "samples",
        &format!("track = \"loop\"\nreference = \"{}\"\n", csv.display()),
        // Appended to [log]: a zstd-compressed log, which the reader reads like a plain one.
        "compression = \"zstd\"\n",
    );
    s.drive_one_lap();
    let log = kfc_stack::log::summarize(&s.log).unwrap();
    assert!(log.metrics.completed, "{log:?}");
    assert_eq!(log.run.get("kind").map(String::as_str), Some("samples"));
    // The KFC on the loop at 2 m/s from rest holds the path within a few cm.
    assert!(log.metrics.rmse_p_m < 0.1, "rmse_p {}", log.metrics.rmse_p_m);
}
