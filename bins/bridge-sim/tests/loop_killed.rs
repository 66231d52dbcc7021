//! Killing the loop: the bridge's watchdog brakes within about 110 ms (generous bound for a
//! loaded CI machine), and a restarted loop drives again.

mod common;

#[test]
fn the_bridge_brakes_when_the_loop_dies() {
    let s = common::Scenario::new("loopkill", "");
    let bridge = s.bridge("bridge");
    let mut car = s.car("car", &["--laps", "0", "--no-log"]);
    car.wait_for("running", 30.0);
    std::thread::sleep(std::time::Duration::from_secs(1));
    car.sigkill();
    let text = bridge.wait_for("WATCHDOG", 5.0);
    let silent = common::number_after(&text, "no command for ").expect("the watchdog line gives the silence");
    eprintln!("bridge braked after {silent:.1} ms without a command");
    assert!((100.0..200.0).contains(&silent), "{text}");

    let mut car2 = s.car("car2", &["--laps", "0", "--no-log"]);
    car2.wait_for("running", 30.0);
    bridge.wait_for("watchdog released", 10.0);
    car2.sigterm();
    assert!(car2.wait(20.0).success());
}
