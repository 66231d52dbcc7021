//! Killing the bridge mid-lap: the loop brakes within about 60 ms of the last state (generous
//! bound for a loaded CI machine), a restarted bridge resumes the run.

mod common;

#[test]
fn the_loop_brakes_when_the_bridge_dies_and_resumes_with_a_new_one() {
    let s = common::Scenario::new("bridgekill", "");
    let mut bridge = s.bridge("bridge1");
    let mut car = s.car("car", &["--laps", "0"]);
    car.wait_for("running", 30.0);
    std::thread::sleep(std::time::Duration::from_secs(2));
    bridge.sigkill();
    let text = car.wait_for("BRAKE:", 5.0);
    let age = common::number_after(&text, "newest state ").expect("the brake line gives the state's age");
    eprintln!("loop braked {age:.1} ms after the last state of the killed bridge");
    assert!(age < 150.0, "stale state noticed late: {age} ms\n{text}");

    let _bridge2 = s.bridge("bridge2");
    let text = car.wait_for("resuming", 20.0);
    std::thread::sleep(std::time::Duration::from_secs(1));
    car.sigterm();
    assert!(car.wait(20.0).success(), "{text}");
    let log = kfc_stack::log::summarize(&s.log).unwrap();
    assert!(!log.truncated);
    assert!(log.brake_ticks >= 1, "the log records the brake while the bridge was gone");
    assert!(log.state_ticks > 300, "states before the kill and after the restart");
}
