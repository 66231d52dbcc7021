//! Two `kfc-car run` on one prefix would both drive the car: the second refuses to start, and a
//! killed loop leaves no lock behind.

mod common;

#[test]
fn a_second_loop_on_a_prefix_in_use_refuses_to_start() {
    let s = common::Scenario::new("prefix", "");
    // No bridge: the first loop waits for the car's first state, holding the prefix.
    let mut first = s.car("first", &[]);
    first.wait_for("waiting for state", 30.0);
    let mut second = s.car("second", &[]);
    let status = second.wait(30.0);
    let text = second.text();
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(text.contains("already using prefix") && text.contains(&s.prefix), "{text}");
    assert!(text.contains(&format!("pid {}", first.child.id())), "{text}");
    // Killed, the first loop's lock goes with it: a third loop starts.
    first.sigkill();
    let third = s.car("third", &[]);
    third.wait_for("waiting for state", 30.0);
}
