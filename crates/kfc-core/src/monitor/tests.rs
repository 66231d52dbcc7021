//! The state monitor's rules, one test each.

use super::*;

const DT: f64 = 0.01;

fn monitor() -> StateMonitor {
    StateMonitor::new(MonitorSettings::default().limits(&Params::default(), DT, 0.05).unwrap())
}

/// A car driving along +x at 2 m/s: its state at tick `k`, stamped now.
fn at(k: u64) -> Measurement {
    let t = k as f64 * DT;
    Measurement { state: State { x_m: 2.0 * t, y_m: 0.0, theta_rad: 0.0, v_mps: 2.0 }, stamp_s: t, seq: k + 1 }
}

fn judge(m: &mut StateMonitor, read: Measurement, k: u64) -> Judgement {
    m.judge(Ok(read), k as f64 * DT)
}

/// Drive ticks `from..to` on good states; returns the verdicts.
fn good(m: &mut StateMonitor, from: u64, to: u64) -> std::vec::Vec<Judgement> {
    (from..to).map(|k| judge(m, at(k), k)).collect()
}

extern crate std;

#[test]
fn the_defaults_come_from_the_vehicle() {
    let l = monitor().limits;
    assert_eq!(l.speed_max_mps, 23.5);
    assert!((l.yaw_rate_max_radps - 23.5 / 0.3302).abs() < 1e-9, "{}", l.yaw_rate_max_radps);
    assert_eq!(l.pause_after_s, 0.1);
}

#[test]
fn good_states_pass_unchanged_from_the_first_on() {
    let mut m = monitor();
    for (k, j) in good(&mut m, 0, 200).into_iter().enumerate() {
        assert_eq!(j.verdict, Ok(at(k as u64)));
        assert!(!j.resumed);
    }
    assert_eq!(m.counts().count(), 0);
    assert!((m.state_interval_median_s().unwrap() - DT).abs() < 1e-12);
}

#[test]
fn a_repeated_seq_is_not_new_and_goes_stale_by_the_loops_clock() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    // The same message again and again, restamped each time: stale 50 ms after it arrived.
    let frozen = at(9);
    for k in 10..20 {
        let j = judge(&mut m, Measurement { stamp_s: k as f64 * DT, ..frozen }, k);
        // 50 ms after it arrived, within rounding, is the boundary (tick 14).
        match k {
            ..=13 => assert!(j.verdict.is_ok(), "tick {k}"),
            15.. => assert_eq!(j.verdict, Err(StateFault::Stale), "tick {k}"),
            _ => {}
        }
    }
    assert_eq!(m.count(StateFault::Stale).episodes, 1);
}

#[test]
fn a_stream_that_stops_brakes_within_stale_after_plus_one_period_of_its_last_state() {
    let mut m = monitor();
    // States sent 7 ms into each period; the loop sees each at the next tick.
    let sent = |k: u64| Measurement { stamp_s: k as f64 * DT - 0.003, ..at(k) };
    for k in 1..=10 {
        assert!(m.judge(Ok(sent(k)), k as f64 * DT).verdict.is_ok());
    }
    // The last state was sent at 0.097 s; then the same message, restamped (frozen).
    let last = sent(10);
    let first_brake = (11..30)
        .find(|&k| {
            let now = k as f64 * DT;
            m.judge(Ok(Measurement { stamp_s: now, ..last }), now).verdict.is_err()
        })
        .unwrap();
    let brake_s = first_brake as f64 * DT;
    assert!(brake_s - last.stamp_s <= 0.05 + DT + 1e-9, "braked {brake_s} s, last state {}", last.stamp_s);
}

#[test]
fn a_frozen_pose_of_a_moving_car_is_not_new_even_with_fresh_seq() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    let frozen = at(9);
    let verdicts: std::vec::Vec<_> = (10..20)
        .map(|k| judge(&mut m, Measurement { seq: k + 1, stamp_s: k as f64 * DT, ..frozen }, k).verdict)
        .collect();
    assert!(verdicts[..4].iter().all(Result::is_ok), "{verdicts:?}");
    assert!(verdicts[6..].iter().all(|v| *v == Err(StateFault::Stale)), "{verdicts:?}");
}

#[test]
fn a_future_stamp_is_refused_at_once_and_cannot_keep_silence_alive() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    let ahead = Measurement { stamp_s: 10.0, ..at(10) };
    assert_eq!(judge(&mut m, ahead, 10).verdict, Err(StateFault::FutureStamp));
    // Then nothing new: still refused, and stale once 50 ms have passed without a new state.
    for k in 11..30 {
        assert!(judge(&mut m, ahead, k).verdict.is_err(), "tick {k}");
    }
    // A u64::MAX stamp (as seconds, 1.8e10) is refused the same way.
    assert!(judge(&mut m, Measurement { stamp_s: u64::MAX as f64 * 1e-9, ..at(30) }, 30).verdict.is_err());
}

#[test]
fn implausible_states_are_refused_with_their_reason() {
    for (name, bad, fault) in [
        ("jump", State { x_m: 1e6, ..at(10).state }, StateFault::Jump),
        ("speed", State { v_mps: 1000.0, ..at(10).state }, StateFault::Speed),
        ("heading flip", State { theta_rad: core::f64::consts::PI, ..at(10).state }, StateFault::YawRate),
        ("nan", State { y_m: f64::NAN, ..at(10).state }, StateFault::NonFinite),
        ("inf", State { v_mps: f64::INFINITY, ..at(10).state }, StateFault::NonFinite),
    ] {
        let mut m = monitor();
        good(&mut m, 0, 10);
        let j = judge(&mut m, Measurement { state: bad, ..at(10) }, 10);
        assert_eq!(j.verdict, Err(fault), "{name}");
        assert_eq!(m.count(fault), FaultCount { episodes: 1, ticks: 1 }, "{name}");
    }
}

#[test]
fn a_fault_clears_after_three_good_new_states_and_says_resumed() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    for k in 10..20 {
        let moved = at(k);
        let bad = Measurement { state: State { x_m: 1e6 + moved.state.x_m, ..moved.state }, ..moved };
        assert_eq!(judge(&mut m, bad, k).verdict, Err(StateFault::Jump));
    }
    let back = good(&mut m, 20, 24);
    assert!(back[..2].iter().all(|j| j.verdict == Err(StateFault::Jump) && !j.resumed));
    assert!(back[2].resumed && back[2].verdict.is_err(), "{:?}", back[2]);
    assert_eq!(back[3].verdict, Ok(at(23)));
    assert_eq!(m.count(StateFault::Jump), FaultCount { episodes: 1, ticks: 13 });
    assert!(m.catch_up_active(23.0 * DT) && !m.catch_up_active(23.0 * DT + 2.1));
}

#[test]
fn a_relocalisation_of_a_metre_is_accepted_once_the_braked_car_could_have_got_there() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    let shifted = |k: u64| Measurement { state: State { y_m: 1.0, ..at(k).state }, ..at(k) };
    let verdicts: std::vec::Vec<_> = (10..40).map(|k| judge(&mut m, shifted(k), k)).collect();
    assert_eq!(verdicts[0].verdict, Err(StateFault::Jump));
    // Braked from 2 m/s, the car covers at most (2 + 1) m/s: 1 m is within reach after
    // (1 − 0.5 − 23.5 × 0.01) / 3 = 0.09 s, and three plausible states then clear it.
    let resumed = verdicts.iter().position(|j| j.resumed).expect("resumed") as f64 * DT;
    assert!((0.09..=0.14).contains(&resumed), "resumed after {resumed} s");
    assert_eq!(verdicts[29].verdict, Ok(shifted(39)));
}

#[test]
fn a_heading_flipped_by_pi_is_refused_as_long_as_it_lasts() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    for k in 10..310 {
        let flipped = Measurement { state: State { theta_rad: core::f64::consts::PI, ..at(k).state }, ..at(k) };
        assert_eq!(judge(&mut m, flipped, k).verdict, Err(StateFault::YawRate), "tick {k}");
    }
    // The true heading back (the car braked meanwhile): three states clear it.
    let back = good(&mut m, 310, 314);
    assert!(back[2].resumed && back[3].verdict.is_ok(), "{:?}", back[3]);
}

#[test]
fn after_a_fault_at_speed_the_car_is_accepted_where_braking_took_it() {
    let mut m = monitor();
    let fast = |k: u64| {
        let t = k as f64 * DT;
        Measurement { state: State { x_m: 8.0 * t, y_m: 0.0, theta_rad: 0.0, v_mps: 8.0 }, stamp_s: t, seq: k + 1 }
    };
    for k in 0..10 {
        assert!(judge(&mut m, fast(k), k).verdict.is_ok());
    }
    // One second of NaN states while the loop brakes; the car stops 3 m further on.
    for k in 10..110 {
        let nan = Measurement { state: State { x_m: f64::NAN, ..fast(k).state }, ..fast(k) };
        assert_eq!(judge(&mut m, nan, k).verdict, Err(StateFault::NonFinite));
    }
    let stopped = |k: u64| Measurement { state: State { x_m: 0.08 + 3.0, v_mps: 0.0, ..fast(k).state }, ..fast(k) };
    let back: std::vec::Vec<_> = (110..114).map(|k| judge(&mut m, stopped(k), k)).collect();
    assert!(back[2].resumed && back[3].verdict.is_ok(), "{back:?}");
}

#[test]
fn a_long_dropout_is_accepted_when_the_car_comes_back_where_it_could_be() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    for k in 10..110 {
        assert!(m.judge(Err(TransportError::Disconnected), k as f64 * DT).verdict.is_err());
    }
    // One second later, 2 m further on: three good states clear it.
    let back = good(&mut m, 110, 114);
    assert!(back[2].resumed);
    assert!(back[3].verdict.is_ok());
    assert_eq!(m.count(StateFault::Disconnected).episodes, 1);
}

#[test]
fn a_gap_between_ticks_is_a_loop_pause() {
    let mut m = monitor();
    good(&mut m, 0, 10);
    // 300 ms without a tick (SIGSTOP), then the car's newest state.
    let j = judge(&mut m, at(40), 40);
    assert_eq!(j.verdict, Err(StateFault::LoopPaused));
    let back = good(&mut m, 41, 44);
    assert!(back[2].resumed);
    assert_eq!(m.count(StateFault::LoopPaused), FaultCount { episodes: 1, ticks: 4 });
}

#[test]
fn two_sources_and_waiting_for_the_first_state() {
    let mut m = monitor();
    // Waiting for the first state, or for a bridge at all, is not a fault.
    for k in 0..10 {
        assert_eq!(m.judge(Err(TransportError::Stale), k as f64 * DT).verdict, Err(StateFault::Stale));
        let gone = m.judge(Err(TransportError::Disconnected), k as f64 * DT).verdict;
        assert_eq!(gone, Err(StateFault::Disconnected));
    }
    assert_eq!(m.counts().count(), 0);
    assert!(judge(&mut m, at(10), 10).verdict.is_ok(), "the first state is accepted at once");
    let j = m.judge(Err(TransportError::MultipleSources), 11.0 * DT);
    assert_eq!(j.verdict, Err(StateFault::TwoSources));
}

#[test]
fn out_of_range_settings_name_their_field() {
    let bad = MonitorSettings { clear_after_states: 0, ..MonitorSettings::default() };
    assert_eq!(bad.validate(), Err(MonitorSettingsError("clear_after_states")));
    let bad = MonitorSettings { speed_max_mps: Some(f64::NAN), ..MonitorSettings::default() };
    assert_eq!(bad.validate(), Err(MonitorSettingsError("speed_max_mps")));
    let bad = MonitorSettings { position_slack_m: -1.0, ..MonitorSettings::default() };
    assert_eq!(bad.validate(), Err(MonitorSettingsError("position_slack_m")));
    let e = MonitorSettings::default().limits(&Params::default(), DT, -1.0).unwrap_err();
    assert_eq!(e, MonitorSettingsError("stale_after_s"));
    assert!(std::format!("{e}").contains("stale_after_s"));
}
