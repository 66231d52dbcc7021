//! The states a localisation stack produces on a bad day, injected by `kfc-bridge-sim --fault`
//! mid-lap (2 m/s on the built-in loop, one lap), and what the loop makes of them, judged from
//! its own MCAP log against the fault windows the bridge printed (`CLOCK_MONOTONIC` ns, the
//! log's clock):
//!
//! - a state that is wrong at once (a jump, an absurd speed, a second source, a stamp in the
//!   future, NaN): at most one drive command after the fault starts (the tick that read the
//!   last good state);
//! - a stream that stops being new (frozen, frozen pose, a future stamp then silence, silence):
//!   the first brake within `stale_after_s` + one period of the last new state's arrival;
//! - after the fault: driving again, the lap completed, the fault counted under its name in the
//!   report's `faults`, and the log readable by kfc-sim's reader and the Python `mcap` package.
//!
//! Also a paused loop (SIGSTOP for 300 ms) and a state stream too slow for `stale_after_s`.
//!
//! `cargo test -p kfc-car --test state_faults -- --ignored fault_table` (what
//! `scripts/fault-table` runs, in release) measures every case for the README's table.

mod common;

use common::{FaultEffect, FaultRun, FaultWindow};

/// `[controller] stale_after_s` and the loop's period of the scenarios (the defaults).
const STALE_AFTER_S: f64 = 0.05;
const PERIOD_S: f64 = 0.01;
/// Rounding slack of the bound, ns: the loop judges ages in f64 seconds of `CLOCK_MONOTONIC`
/// (about 0.2 µs resolution at this machine's uptime).
const CLOCK_SLACK_NS: u64 = 100_000;

/// The loop ended well: exit 0, drove again after the window, lap done, log readable.
fn assert_recovers(r: &FaultRun, w: &FaultWindow, e: &FaultEffect) {
    let ctx = r.context();
    assert!(r.status.success(), "{ctx}");
    if w.end_ns.is_some() {
        assert!(e.resume_ms.is_some(), "no drive command after the fault ended ({}):\n{ctx}", w.spec);
    }
    assert_eq!(r.report["lap_completed"].as_bool(), Some(true), "lap not completed:\n{ctx}");
    r.log_readable().unwrap_or_else(|err| panic!("log not readable: {err}\n{ctx}"));
    eprintln!(
        "{}: {} drive commands of {} ticks in the window, first brake {:?} ms after the start, {} brake ticks, \
         driving {:?} ms after the end; counted: {}",
        w.spec,
        e.drives_during,
        e.ticks_during,
        e.first_brake_ms,
        e.brake_ticks,
        e.resume_ms,
        r.faults_counted()
    );
}

/// A state wrong from the start: at most one drive command while the fault lasts, the fault
/// counted as `name`.
fn assert_refused_at_once(r: &FaultRun, window: usize, name: &str) {
    let (w, e) = r.effect(window);
    assert!(e.drives_during <= 1, "{}: {} drive commands during the fault\n{}", w.spec, e.drives_during, r.context());
    assert!(r.episodes(name) >= 1, "{}: no `{name}` episode in the report\n{}", w.spec, r.context());
    assert_recovers(r, w, &e);
}

/// A stream that stopped being new: the first brake within `stale_after_s` + one period of the
/// last new state (its stamp, the bridge's `CLOCK_MONOTONIC`: the tick before the brake found it
/// no older than `stale_after_s`, the brake is the next deadline), no drive command after it while
/// the fault lasts, counted as `name`. `last_new_ns`: when the last new state is dated (default:
/// the stamp of the last clean state before the fault, as the bridge printed it).
fn assert_brakes_when_stale(r: &FaultRun, window: usize, name: &str, last_new_ns: Option<u64>) {
    let (w, e) = r.effect(window);
    let ctx = r.context();
    let last = last_new_ns.unwrap_or(w.last_stamp_ns);
    assert!(last > 0, "{}: no state before the fault\n{ctx}", w.spec);
    let brake = e.first_brake_deadline_ns.unwrap_or_else(|| panic!("{}: no brake\n{ctx}", w.spec));
    let bound = last + ((STALE_AFTER_S + PERIOD_S) * 1e9) as u64 + CLOCK_SLACK_NS;
    assert!(
        brake <= bound,
        "{}: first brake {:.1} ms after the last new state (bound {:.0} ms)\n{ctx}",
        w.spec,
        (brake as f64 - last as f64) * 1e-6,
        (STALE_AFTER_S + PERIOD_S) * 1e3
    );
    let end = w.end_ns.unwrap_or(u64::MAX);
    let drove = r.ticks.iter().filter(|t| t.deadline_ns > brake && t.now_ns() < end && t.drives()).count();
    assert_eq!(drove, 0, "{}: drove again while the fault lasted\n{ctx}", w.spec);
    assert!(r.episodes(name) >= 1, "{}: no `{name}` episode in the report\n{ctx}", w.spec);
    eprintln!("{}: first brake {:.1} ms after the last new state", w.spec, (brake as f64 - last as f64) * 1e-6);
    assert_recovers(r, w, &e);
}

/// A change that the loop must not drive on at once but accepts once it persists (a
/// relocalisation, a restarted bridge): at most one drive command from the start to the first
/// brake, counted as `name`, and driving again within the window.
fn assert_brakes_then_accepts(r: &FaultRun, window: usize, name: &str) {
    let (w, e) = r.effect(window);
    let ctx = r.context();
    let brake = e.first_brake_deadline_ns.unwrap_or_else(|| {
        panic!(
            "{}: no brake
{ctx}",
            w.spec
        )
    });
    let before = r.ticks.iter().filter(|t| t.now_ns() >= w.start_ns && t.deadline_ns < brake && t.drives()).count();
    assert!(
        before <= 1,
        "{}: {before} drive commands before the brake
{ctx}",
        w.spec
    );
    assert!(
        r.episodes(name) >= 1,
        "{}: no `{name}` episode in the report
{ctx}",
        w.spec
    );
    let end = w.end_ns.unwrap_or(u64::MAX);
    let again = r.ticks.iter().any(|t| t.deadline_ns > brake && t.now_ns() < end && t.drives());
    assert!(
        again,
        "{}: the change was never accepted
{ctx}",
        w.spec
    );
    assert_recovers(r, w, &e);
}

fn run(name: &str, faults: &[&str]) -> FaultRun {
    FaultRun::new(name, "", faults, &[])
}

#[test]
fn a_state_stamped_ten_seconds_ahead_then_silence_brakes_at_once_and_resumes() {
    let r = run("futureonce", &["future-once@3..4"]);
    assert_refused_at_once(&r, 0, "future_stamp");
    // The future state is the last new one, dated at its arrival (its stamp is ahead of the
    // loop's clock): the first tick that read it.
    let (w, _) = r.effect(0);
    let arrival = r.ticks.iter().find(|t| t.state.is_some_and(|s| s.seq == w.last_seq + 1)).map(|t| t.now_ns());
    assert!(arrival.is_some(), "the future state is not in the log\n{}", r.context());
    assert_brakes_when_stale(&r, 0, "future_stamp", arrival);
}

#[test]
fn a_frozen_state_with_fresh_stamps_brakes_within_stale_after() {
    let r = run("frozen", &["frozen@3..4"]);
    assert_brakes_when_stale(&r, 0, "stale", None);
}

#[test]
fn a_frozen_pose_while_the_car_moves_brakes_within_stale_after() {
    let r = run("frozenpose", &["frozen-pose@3..4"]);
    assert_brakes_when_stale(&r, 0, "stale", None);
}

#[test]
fn silence_from_a_live_bridge_brakes_within_stale_after() {
    let r = run("silence", &["silence@3..4"]);
    assert_brakes_when_stale(&r, 0, "stale", None);
}

#[test]
fn a_wrong_wire_version_is_ignored_and_brakes_within_stale_after() {
    let r = run("badversion", &["bad-version@3..4"]);
    assert_brakes_when_stale(&r, 0, "stale", None);
}

#[test]
fn a_second_state_source_is_refused_until_it_is_gone() {
    let r = run("second", &["second-source@3..4"]);
    assert_refused_at_once(&r, 0, "two_sources");
}

#[test]
fn a_restarted_state_publisher_brakes_until_its_states_are_trusted() {
    // The new publisher's first state is a change of source; its states are trusted after a
    // few good ones, as a bridge restarted after a crash must be.
    let r = run("restart", &["restart@3..4"]);
    assert_brakes_then_accepts(&r, 0, "two_sources");
}

#[test]
fn a_position_jump_of_a_million_metres_is_refused() {
    let r = run("jump", &["jump@3..4"]);
    assert_refused_at_once(&r, 0, "jump");
}

#[test]
fn a_relocalisation_of_two_metres_brakes_first_then_is_accepted() {
    // The first offset state is a jump. A relocalisation that persists is then accepted by
    // design (the allowance grows with the time since the last accepted state), and so is the way
    // back at the end.
    let r = run("offset", &["offset@3..4"]);
    assert_brakes_then_accepts(&r, 0, "jump");
}

#[test]
fn an_absurd_speed_is_refused() {
    let r = run("speed", &["speed@3..4"]);
    assert_refused_at_once(&r, 0, "speed");
}

#[test]
fn nan_and_inf_in_a_state_field_are_refused() {
    let r = run("nonfinite", &["nan@3..4", "inf=v@6..7"]);
    assert_refused_at_once(&r, 0, "non_finite");
    assert_refused_at_once(&r, 1, "non_finite");
}

#[test]
fn a_heading_flipped_by_pi_is_refused() {
    let r = run("flip", &["heading-flip@3..4"]);
    assert_refused_at_once(&r, 0, "yaw_rate");
}

#[test]
fn states_stamped_in_the_future_are_refused() {
    let r = run("future", &["future@3..4", "stamp-max@6..7"]);
    assert_refused_at_once(&r, 0, "future_stamp");
    assert_refused_at_once(&r, 1, "future_stamp");
}

#[test]
fn states_stamped_in_the_past_are_stale() {
    let r = run("old", &["old@3..4", "stamp-zero@6..7"]);
    assert_refused_at_once(&r, 0, "stale");
    assert_refused_at_once(&r, 1, "stale");
}

#[test]
fn a_sequence_number_that_restarts_at_one_is_not_a_fault() {
    let r = run("seqreset", &["seq-reset@3..4"]);
    let (w, e) = r.effect(0);
    let ctx = r.context();
    // A restarted localisation behind the same publisher: its states are new and good. Only a
    // late state under load (stale) may brake; nothing else may be counted.
    let counted: Vec<String> = r.report["faults"].as_object().map(|m| m.keys().cloned().collect()).unwrap_or_default();
    assert!(counted.iter().all(|k| k == "stale"), "{counted:?}\n{ctx}");
    assert!(e.drives_during * 10 >= e.ticks_during * 9, "{} of {} ticks drove\n{ctx}", e.drives_during, e.ticks_during);
    assert_recovers(&r, w, &e);
}

#[test]
fn a_loop_paused_for_300_ms_brakes_resyncs_and_never_races_to_catch_up() {
    let pause = std::cell::Cell::new((0, 0));
    let r = FaultRun::with("pause", "", &[], &[], |car| {
        std::thread::sleep(std::time::Duration::from_secs(3));
        let pid = car.child.id().to_string();
        let stop = kfc_car::clock::monotonic_ns();
        assert!(std::process::Command::new("kill").args(["-STOP", &pid]).status().unwrap().success());
        std::thread::sleep(std::time::Duration::from_millis(300));
        assert!(std::process::Command::new("kill").args(["-CONT", &pid]).status().unwrap().success());
        pause.set((stop, kfc_car::clock::monotonic_ns()));
    });
    let (stop_ns, cont_ns) = pause.get();
    let ctx = r.context();
    assert!(r.status.success(), "{ctx}");
    assert!(r.episodes("loop_paused") >= 1, "no `loop_paused` episode\n{ctx}");
    // The first tick after the pause acted late; the loop drove again after it.
    let after: Vec<_> = r.ticks.iter().filter(|t| !t.stopping && t.now_ns() >= cont_ns).collect();
    let first_drive = after.iter().find(|t| t.drives()).unwrap_or_else(|| panic!("no drive after the pause\n{ctx}"));
    // Re-synced: the reference starts again where the car is (before the pause the car was
    // within a few centimetres of the path; the reference would be 0.6 m ahead otherwise).
    let s = first_drive.state.expect("the drive tick has a state");
    let gap = (s.x_m - first_drive.ref_xy[0]).hypot(s.y_m - first_drive.ref_xy[1]);
    assert!(gap < 0.25, "car {gap:.3} m from the reference at the first drive after the pause\n{ctx}");
    // Never above the reference's speed plus the catch-up margin.
    let worst =
        after.iter().filter(|t| t.drives()).map(|t| t.speed_mps - t.ref_speed_mps).fold(f64::NEG_INFINITY, f64::max);
    assert!(worst <= 0.5 + 1e-9, "a speed command {worst:.3} m/s above the reference's after the resume\n{ctx}");
    eprintln!(
        "paused {:.0} ms: driving {:.0} ms after SIGCONT, {gap:.3} m from the reference, speed at most {worst:+.3} m/s \
         against it; counted: {}",
        (cont_ns - stop_ns) as f64 * 1e-6,
        (first_drive.now_ns() as f64 - cont_ns as f64) * 1e-6,
        r.faults_counted()
    );
    assert_eq!(r.report["lap_completed"].as_bool(), Some(true), "{ctx}");
    r.log_readable().unwrap_or_else(|err| panic!("{err}\n{ctx}"));
}

#[test]
fn a_state_stream_too_slow_for_stale_after_is_named_as_the_cause() {
    let r = FaultRun::new("rate", "", &["rate=20"], &["--laps", "0", "--duration", "4"]);
    let ctx = r.context();
    assert!(r.status.success(), "{ctx}");
    let warned = r.car_stderr.lines().any(|l| l.contains("WARNING") && l.to_lowercase().contains("state rate"));
    assert!(warned, "no WARNING about the state rate\n{ctx}");
    // (Whether a 50 ms interval against a 50 ms limit brakes depends on the jitter: not asserted.)
    r.log_readable().unwrap_or_else(|err| panic!("{err}\n{ctx}"));
}

/// A row of the reliability table: the fault's label, then what the loop did during and after it.
fn table_row(label: &str, e: &common::FaultEffect, r: &FaultRun) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.0}"));
    let yes = |b: bool| if b { "yes" } else { "no" };
    format!(
        "| {label} | {} of {} | {} | {} | {} | {} | {} | {} |",
        e.drives_during,
        e.ticks_during,
        f(e.first_brake_ms),
        e.brake_ticks,
        f(e.resume_ms),
        r.faults_counted(),
        yes(r.log_readable().is_ok()),
        yes(r.report["lap_completed"].as_bool() == Some(true))
    )
}

/// One row of the README's reliability table per fault window (`scripts/fault-table` runs this
/// in release and prints the file `$KFC_FAULT_TABLE` names).
#[test]
#[ignore = "measures every fault for the README (minutes): scripts/fault-table"]
fn fault_table() {
    let out = std::env::var("KFC_FAULT_TABLE").unwrap_or_else(|_| "fault-table.md".into());
    let cases: &[(&str, &[&str], &[&str])] = &[
        ("t-futureonce", &["future-once@3..4"], &[]),
        ("t-frozen", &["frozen@3..4"], &[]),
        ("t-frozenpose", &["frozen-pose@3..4"], &[]),
        ("t-silence", &["silence@3..4"], &[]),
        ("t-badversion", &["bad-version@3..4"], &[]),
        ("t-second", &["second-source@3..4"], &[]),
        ("t-restart", &["restart@3..4"], &[]),
        ("t-jump", &["jump@3..4"], &[]),
        ("t-offset", &["offset@3..4"], &[]),
        ("t-speed", &["speed@3..4"], &[]),
        ("t-speedstep", &["speed-step@3..4"], &[]),
        ("t-nan", &["nan@3..4"], &[]),
        ("t-inf", &["inf=v@3..4"], &[]),
        ("t-flip", &["heading-flip@3..4"], &[]),
        ("t-future", &["future@3..4"], &[]),
        ("t-stampmax", &["stamp-max@3..4"], &[]),
        ("t-old", &["old@3..4"], &[]),
        ("t-stampzero", &["stamp-zero@3..4"], &[]),
        ("t-seqreset", &["seq-reset@3..4"], &[]),
        ("t-rate", &["rate=20@3..4"], &[]),
    ];
    let mut rows = vec![
        "| fault (1 s from 3 s, 2 m/s) | drive commands during it | first brake ms | brake ticks | driving again ms after it | \
         counted as (episodes, ticks) | log readable | lap completed |"
            .to_string(),
        "| --- | --- | --- | --- | --- | --- | --- | --- |".to_string(),
    ];
    for (name, faults, args) in cases {
        let r = FaultRun::new(name, "", faults, args);
        let (w, e) = r.effect(0);
        rows.push(table_row(&format!("`{}`", w.spec), &e, &r));
        eprintln!("{}", rows.last().unwrap());
    }
    // The paused loop: its window is SIGSTOP to SIGCONT, measured by this process.
    let pause = std::cell::Cell::new((0, 0));
    let r = FaultRun::with("t-pause", "", &[], &[], |car| {
        std::thread::sleep(std::time::Duration::from_secs(3));
        let pid = car.child.id().to_string();
        let stop = kfc_car::clock::monotonic_ns();
        let _ = std::process::Command::new("kill").args(["-STOP", &pid]).status();
        std::thread::sleep(std::time::Duration::from_millis(300));
        let _ = std::process::Command::new("kill").args(["-CONT", &pid]).status();
        pause.set((stop, kfc_car::clock::monotonic_ns()));
    });
    let (stop_ns, cont_ns) = pause.get();
    let w = FaultWindow {
        spec: "SIGSTOP 300 ms".into(),
        start_ns: stop_ns,
        end_ns: Some(cont_ns),
        last_seq: 0,
        last_stamp_ns: 0,
    };
    let e = common::fault_effect(&r.ticks, &w);
    let over = r
        .ticks
        .iter()
        .filter(|t| !t.stopping && t.now_ns() >= cont_ns && t.drives())
        .map(|t| t.speed_mps - t.ref_speed_mps)
        .fold(f64::NEG_INFINITY, f64::max);
    let label = format!("loop SIGSTOP 300 ms (speed after it at most {over:+.2} m/s against the reference)");
    rows.push(table_row(&label, &e, &r));
    let table = rows.join("\n") + "\n";
    std::fs::write(&out, &table).unwrap();
    eprintln!("{table}");
}
