//! The simulated bridge and the loop as two processes complete a lap of the built-in `loop`;
//! the MCAP log, read by kfc-sim and by the Python `mcap` package, gives the same metrics as the
//! same run in-process.

mod common;

use kfc_sim::{DynamicPlant, NoiseSettings, RunSettings, Start};
use kfc_stack::ControllerKind;

#[test]
fn a_lap_over_shared_memory_matches_the_in_process_run() {
    let s = common::Scenario::new("lap", "");
    let report_path = s.dir.path().join("report.json");
    {
        let _bridge = s.bridge("bridge");
        let mut car = s.car("car", &["--report-json", report_path.to_str().unwrap()]);
        let status = car.wait(90.0);
        assert!(status.success() && car.text().contains("lap(s) done"), "{}", car.text());
    }

    let log = kfc_stack::log::summarize(&s.log).unwrap();
    assert!(!log.truncated);
    assert!(log.times_increasing);
    assert!(log.metrics.completed, "{log:?}");
    // Every tick is logged, the stop brakes after the lap too; the car's pose and state where a
    // state was read (a stop brake on a machine under load may find none).
    let report = common::read_report(&report_path);
    assert_eq!(log.stop_brake_ticks, report["stop_brake_ticks"].as_u64().unwrap());
    for topic in ["/reference/sample", "/command", "/controller/status", "/loop/timing"] {
        assert_eq!(log.messages[topic], log.ticks + log.stop_brake_ticks, "{topic}");
    }
    for topic in ["/car/pose", "/car/state"] {
        let n = log.messages[topic];
        assert!((log.state_ticks..=log.state_ticks + log.stop_brake_ticks).contains(&n), "{topic}: {n}");
    }
    assert!(log.state_ticks + 10 >= log.ticks, "{} of {} ticks with a state", log.state_ticks, log.ticks);
    assert_eq!(log.ticks_dropped, Some(0));
    // The report and the log agree on ticks, brakes, episodes, faults and completion: the same
    // definitions (run ticks only, the stop brakes apart).
    assert_eq!(log.ticks, report["ticks"].as_u64().unwrap(), "ticks");
    assert_eq!(log.brake_ticks, report["brake_ticks"].as_u64().unwrap(), "brake ticks");
    let episodes = report["episodes"].as_array().unwrap().len() as u64 + report["episodes_dropped"].as_u64().unwrap();
    assert_eq!(log.episodes, episodes, "episodes");
    assert_eq!(log.metrics.completed, report["lap_completed"].as_bool().unwrap(), "completion");
    assert_eq!(serde_json::to_value(&log.faults).unwrap(), report["faults"], "faults");
    assert_eq!(log.deadline_misses, report["deadline_misses"].as_u64().unwrap(), "deadline misses");
    // A normal lap has no fault but stale state, and little of that: on the shared 2-core CI
    // machine the bridge's process is now and then not scheduled for 50 ms (measured: one
    // episode of 49 ms, 5 brake ticks of 1007, with the machine otherwise idle), and the loop
    // then brakes on stale state as it must. Anything else, or more than 1 % of the ticks, is a
    // fault of the loop or the wire.
    let faults = report["faults"].as_object().unwrap();
    assert!(faults.keys().all(|k| k == "stale"), "a normal lap has no fault but stale state: {report}");
    let stale_ticks = faults.get("stale").map_or(0, |f| f["ticks"].as_u64().unwrap());
    assert!(stale_ticks * 100 <= log.ticks, "{stale_ticks} stale ticks of {}: {report}", log.ticks);
    if stale_ticks > 0 {
        eprintln!("{stale_ticks} ticks braked on stale state (the bridge not scheduled in time)");
    }
    // The loop judged its own run as the log reader judges the log: one implementation.
    for (field, value) in
        [("rmse_t_m", log.metrics.rmse_t_m), ("rmse_p_m", log.metrics.rmse_p_m), ("eps_m", log.metrics.eps_m)]
    {
        let car = report[field].as_f64().unwrap_or_else(|| panic!("{field} in {report}"));
        assert!((car - value).abs() < 1e-9, "{field}: the loop's {car}, the log's {value}");
    }

    // The same run in-process: dynamic plant from rest, no noise, one period of delay.
    let config = kfc_car::config::CarConfig::load(Some(&s.config)).unwrap();
    let (track, traj) = config.trajectory().unwrap();
    let stack = &config.stack;
    let settings =
        RunSettings { start: Start::Rest, noise: NoiseSettings::NONE, delay_steps: 1, ..RunSettings::default() };
    let mut controller = stack.controller(ControllerKind::Kfc).unwrap();
    let mut plant = DynamicPlant::new(config.stack.vehicle).unwrap();
    let r = kfc_sim::run(controller.as_mut(), &mut plant, &traj, &track, &settings).unwrap().metrics;
    let (a, b) = (&log.metrics, &r);
    eprintln!(
        "two processes: rmse_t {:.4} rmse_p {:.4} eps {:.4} lap {:?}; in-process: rmse_t {:.4} rmse_p {:.4} eps {:.4} lap {:?}",
        a.rmse_t_m, a.rmse_p_m, a.eps_m, a.lap_time_s, b.rmse_t_m, b.rmse_p_m, b.eps_m, b.lap_time_s
    );
    // Two processes are not the simulation's lockstep: the bridge's state reaches the loop up
    // to a period late now and then. Measured on the 2-core test machine: rmse_t, rmse_p and ε
    // within 0.4-1.4 %, the lap within 0.1 ms; 5 % + 2 mm and 0.05 s leave room for a loaded CI.
    let close = |x: f64, y: f64, what: &str| assert!((x - y).abs() <= 0.002 + 0.05 * y.abs(), "{what}: {x} vs {y}");
    close(a.rmse_t_m, b.rmse_t_m, "rmse_t");
    close(a.rmse_p_m, b.rmse_p_m, "rmse_p");
    close(a.eps_m, b.eps_m, "eps");
    let (la, lb) = (a.lap_time_s.unwrap(), b.lap_time_s.unwrap());
    assert!((la - lb).abs() <= 0.05, "lap time: {la} vs {lb}");

    if let Some((counts, increasing)) = common::python_read(&s.log) {
        assert!(increasing, "python: log times must increase per topic");
        for (topic, n) in &log.messages {
            assert_eq!(counts.get(topic), Some(n), "python count of {topic}");
        }
    }
}
