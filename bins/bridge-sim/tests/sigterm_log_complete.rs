//! SIGTERM to the loop mid-lap: it brakes, finishes the MCAP file (readable by the Python
//! `mcap` package's `make_reader`, which needs the footer) and exits 0.

mod common;

#[test]
fn sigterm_leaves_a_complete_readable_log() {
    let s = common::Scenario::new("sigterm", "");
    let _bridge = s.bridge("bridge");
    let car = s.car("car", &[]);
    car.wait_for("running", 30.0);
    std::thread::sleep(std::time::Duration::from_secs(2));
    car.sigterm();
    let mut car = car;
    let status = car.wait(20.0);
    let text = car.text();
    assert!(status.success(), "{text}");
    assert!(text.contains("SIGINT/SIGTERM"), "{text}");
    let log = kfc_stack::log::summarize(&s.log).unwrap();
    assert!(!log.truncated, "complete file with its summary");
    assert!(log.ticks > 100 && !log.metrics.completed);
    // The run's ticks and the five stop brakes after the signal, told apart.
    assert_eq!(log.stop_brake_ticks, 5);
    assert_eq!(log.messages["/loop/timing"], log.ticks + log.stop_brake_ticks);
    if let Some((counts, increasing)) = common::python_read(&s.log) {
        assert!(increasing);
        assert_eq!(counts["/loop/timing"], log.ticks + log.stop_brake_ticks);
    }
}
