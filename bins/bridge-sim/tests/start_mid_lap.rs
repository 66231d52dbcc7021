//! A loop started with the car mid-lap (kfc-bridge-sim --start-t) starts its reference at the
//! point nearest the car: the tracking error stays small, the lap counts from there, and the
//! brake commands after the lap are in the log.

mod common;

#[test]
fn a_loop_started_mid_lap_follows_from_the_nearest_reference_point() {
    let s = common::Scenario::new("midlap", "");
    let report = s.dir.path().join("report.json");
    let _bridge = s.bridge_with("bridge", &["--start-t", "3.0"]);
    let report_arg = report.display().to_string();
    let mut car = s.car("car", &["--report-json", &report_arg]);
    let status = car.wait(90.0);
    let text = car.text();
    assert!(status.success(), "{text}");
    assert!(text.contains("lap(s) done"), "{text}");
    let r = common::read_report(&report);
    let t0 = r["start_t_ref_s"].as_f64().unwrap();
    assert!((t0 - 3.0).abs() < 0.05, "started at t_ref {t0}\n{text}");
    assert_eq!(r["stop_brake_ticks"].as_u64(), Some(5));

    let log = kfc_stack::log::summarize(&s.log).unwrap();
    assert!(log.metrics.completed, "{log:?}");
    eprintln!(
        "from t_ref {t0:.3} s: rmse_t {:.4} m, rmse_p {:.4} m, eps {:.4} m, lap {:?} s",
        log.metrics.rmse_t_m, log.metrics.rmse_p_m, log.metrics.eps_m, log.metrics.lap_time_s
    );
    // From rest at t_ref = 3 s the reference runs off at 2 m/s: the same start as lap 0 from rest.
    assert!(log.metrics.rmse_t_m < 0.5, "rmse_t {}", log.metrics.rmse_t_m);
    assert!(log.metrics.rmse_p_m < 0.1, "rmse_p {}", log.metrics.rmse_p_m);
    // One lap from the start point: about the lap time of the planned lap (10 s at 2 m/s here).
    let config = kfc_car::config::CarConfig::load(Some(&s.config)).unwrap();
    let (_, traj) = config.trajectory().unwrap();
    let lap = log.metrics.lap_time_s.unwrap();
    assert!((lap - traj.lap_time_s()).abs() < 1.5, "lap {lap} s against {} s", traj.lap_time_s());

    // The last logged commands are the brakes sent after the lap.
    let modes = last_commands(&s.log, 5);
    assert_eq!(modes, vec!["brake"; 5], "{modes:?}");
}

/// The `mode` of the last `n` `/command` messages of the log.
fn last_commands(path: &std::path::Path, n: usize) -> Vec<String> {
    let buf = std::fs::read(path).unwrap();
    let mut modes: Vec<String> = mcap::MessageStream::new(&buf)
        .unwrap()
        .filter_map(|m| m.ok())
        .filter(|m| m.channel.topic == "/command")
        .map(|m| serde_json::from_slice::<serde_json::Value>(&m.data).unwrap()["mode"].as_str().unwrap().to_string())
        .collect();
    modes.split_off(modes.len().saturating_sub(n))
}
