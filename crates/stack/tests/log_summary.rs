//! `summarize` counts a log by the definitions of the car's report: run ticks (stop brakes
//! apart), brake ticks, brake episodes, faults by name (episodes by the reason of their first
//! tick, ticks by each tick's own), metrics only from accepted states of run ticks; non-finite
//! states are logged and read back; older logs (without `accepted`, `fault`, `stopping`) read
//! as they meant.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kfc_core::{BrakeReason, Command, DriveMode, FaultCount, StateFault, StepError};
use kfc_stack::log::{LogHeader, Recorder, RecorderSettings, StateRecord, TickRecord, summarize};

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kfc-log-summary-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A tick driving on the reference, its state accepted.
fn tick(k: u64) -> TickRecord {
    common::tick_record(k, 2.0)
}

fn braked(mut r: TickRecord, reason: BrakeReason, state: Option<StateRecord>) -> TickRecord {
    r.brake = Some(reason);
    r.state = state;
    r.state_accepted = false;
    r.output.command = Command::brake(0.0);
    r
}

fn write(path: &Path, records: &[TickRecord]) -> PathBuf {
    let track = kfc_trajectory::builtin::by_name("loop").unwrap();
    let header =
        LogHeader { track: &track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 1_000_000_000 };
    let rec = Recorder::create(path, &header, &RecorderSettings::default()).unwrap();
    for r in records {
        assert!(rec.record(r));
    }
    let stats = rec.finish().unwrap();
    assert_eq!(stats.ticks_written, records.len() as u64);
    stats.files[0].clone()
}

const STALE: BrakeReason = BrakeReason::State(StateFault::Stale);
const NON_FINITE: BrakeReason = BrakeReason::State(StateFault::NonFinite);

#[test]
fn a_log_is_counted_by_the_reports_definitions() {
    let d = dir("counts");
    let nan_state = |k| StateRecord { seq: k, x_m: f64::NAN, v_mps: f64::INFINITY, ..StateRecord::default() };
    let mut records = Vec::new();
    for k in 0..60 {
        let r = tick(k);
        records.push(match k {
            // An episode that starts stale (no state, then a refused state) and goes on with a
            // non-finite state: one episode, keyed stale; ticks by their own fault.
            10..=12 => braked(r, STALE, None),
            13..=14 => braked(r, STALE, r.state),
            15..=16 => braked(r, NON_FINITE, Some(nan_state(k))),
            // A controller error on an accepted state: an episode, no state fault.
            30 => {
                let mut b = braked(r, BrakeReason::Controller(StepError::NonFiniteReference), r.state);
                b.state_accepted = true;
                b
            }
            // A non-finite episode of its own.
            40..=41 => braked(r, NON_FINITE, Some(nan_state(k))),
            // The stop brakes after the run: not run ticks, whatever they carry.
            50..=59 => {
                let mut b = braked(r, STALE, if k < 55 { r.state } else { None });
                b.stopping = true;
                b
            }
            _ => r,
        });
    }
    let path = write(&d.join("run.mcap"), &records);
    let s = summarize(&path).unwrap();
    assert_eq!((s.ticks, s.stop_brake_ticks), (50, 10));
    assert_eq!(s.state_ticks, 50 - 3);
    // Accepted: the 50 run ticks less the 3 without a state and the 6 refused.
    assert_eq!(s.accepted_state_ticks, 50 - 3 - 6);
    assert_eq!(s.brake_ticks, 3 + 2 + 2 + 1 + 2);
    assert_eq!(s.episodes, 3);
    let faults: BTreeMap<String, FaultCount> = [
        ("stale".to_string(), FaultCount { episodes: 1, ticks: 5 }),
        ("non_finite".to_string(), FaultCount { episodes: 1, ticks: 4 }),
    ]
    .into_iter()
    .collect();
    assert_eq!(s.faults, faults);
    // Metrics from the accepted states of run ticks (the controller error's tick included).
    let m = s.sampled_metrics().expect("samples");
    assert_eq!(m.steps, 41);
    assert_eq!(m.brake_steps, 1);
    assert!(m.rmse_t_m.is_finite() && m.rmse_t_m < 1e-9, "{}", m.rmse_t_m);
    assert!(m.eps_m.is_finite());
    // Every state message is logged, the non-finite ones too; their Foxglove pose is not.
    assert_eq!(s.messages["/car/state"], 47 + 5);
    assert_eq!(s.messages["/car/pose"], 47 - 4 + 5);
    assert_eq!(s.messages["/command"], 60);
    let json = serde_json::to_value(&s).unwrap();
    assert_eq!(json["faults"]["stale"]["ticks"], 5);
    assert_eq!(json["metrics"]["steps"], 41);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_log_without_an_accepted_state_has_no_samples_not_zero_errors() {
    let d = dir("nosamples");
    let records: Vec<TickRecord> = (0..20).map(|k| braked(tick(k), STALE, None)).collect();
    let s = summarize(&write(&d.join("run.mcap"), &records)).unwrap();
    assert_eq!((s.ticks, s.brake_ticks, s.episodes), (20, 20, 1));
    assert!(s.sampled_metrics().is_none());
    let json = serde_json::to_value(&s).unwrap();
    assert!(json["metrics"].is_null(), "{json}");
    // Refused states only: still no samples.
    let records: Vec<TickRecord> = (0..20).map(|k| braked(tick(k), STALE, tick(k).state)).collect();
    let s = summarize(&write(&d.join("refused.mcap"), &records)).unwrap();
    assert_eq!((s.state_ticks, s.accepted_state_ticks), (20, 0));
    assert!(s.sampled_metrics().is_none());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_non_finite_state_is_logged_and_the_log_still_reads() {
    let d = dir("nan");
    let mut records: Vec<TickRecord> = (0..30).map(tick).collect();
    // The state as it came: NaN position, infinite speed, an infinite yaw rate; and a
    // non-finite reference and command (the schemas allow null there too).
    records[10] = braked(
        records[10],
        NON_FINITE,
        Some(StateRecord {
            seq: 10,
            x_m: f64::NAN,
            y_m: f64::NEG_INFINITY,
            v_mps: f64::INFINITY,
            yaw_rate_radps: Some(f64::INFINITY),
            ..StateRecord::default()
        }),
    );
    records[11].reference.x_m = f64::NAN;
    records[11].output.command = Command { speed_mps: f64::NAN, mode: DriveMode::Brake, ..Command::default() };
    let s = summarize(&write(&d.join("run.mcap"), &records)).unwrap();
    assert_eq!(s.ticks, 30);
    assert_eq!(s.messages["/car/state"], 30);
    assert_eq!(s.messages["/car/pose"], 29);
    assert_eq!(s.messages["/reference/pose"], 29);
    assert_eq!(s.faults["non_finite"], FaultCount { episodes: 1, ticks: 1 });
    let m = s.sampled_metrics().unwrap();
    // Tick 10 refused, tick 11's reference not finite: neither is a sample.
    assert_eq!(m.steps, 28);
    assert!(m.rmse_t_m.is_finite() && m.rmse_p_m.is_finite() && m.eps_m.is_finite(), "{m:?}");
    assert!(!m.left_track);
    std::fs::remove_dir_all(&d).unwrap();
}

/// A log as kfc-car wrote it before `accepted`, `fault` and `stopping`: written here with the
/// MCAP library directly.
#[test]
fn an_older_log_reads_as_accepted_and_running_with_faults_from_the_brake_text() {
    let d = dir("old");
    let path = d.join("old.mcap");
    let track = kfc_trajectory::builtin::by_name("loop").unwrap();
    let mut w =
        mcap::WriteOptions::new().create(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
    let schema = w.add_schema("any", "jsonschema", b"{}").unwrap();
    let mut channel = |topic: &str| w.add_channel(schema, topic, "json", &BTreeMap::new()).unwrap();
    let (track_ch, state_ch, sample_ch, status_ch, timing_ch) = (
        channel("/track"),
        channel("/car/state"),
        channel("/reference/sample"),
        channel("/controller/status"),
        channel("/loop/timing"),
    );
    let mut seq = 0;
    let mut put = |w: &mut mcap::Writer<_>, ch: u16, t: u64, v: serde_json::Value| {
        seq += 1;
        let header = mcap::records::MessageHeader { channel_id: ch, sequence: seq, log_time: t, publish_time: t };
        w.write_to_known_channel(&header, v.to_string().as_bytes()).unwrap();
    };
    let xs: Vec<f64> = track.points.iter().map(|p| p[0]).collect();
    let ys: Vec<f64> = track.points.iter().map(|p| p[1]).collect();
    put(
        &mut w,
        track_ch,
        1,
        serde_json::json!({"name": track.name, "laps": 1, "x_m": xs, "y_m": ys,
        "w_right_m": track.w_right_m, "w_left_m": track.w_left_m}),
    );
    for k in 0..20u64 {
        let t = 1_000_000_000 + k * 10_000_000;
        let x = 0.02 * k as f64;
        put(
            &mut w,
            state_ch,
            t,
            serde_json::json!({"tick": k, "seq": k, "stamp_ns": t, "x_m": x, "y_m": 0.0,
            "theta_rad": 0.0, "v_mps": 2.0, "yaw_rate_radps": null, "steer_rad": null}),
        );
        put(
            &mut w,
            sample_ch,
            t,
            serde_json::json!({"tick": k, "t_ref_s": 0.01 * k as f64, "x_m": x, "y_m": 0.0,
            "vx_mps": 2.0, "vy_mps": 0.0, "ax_mps2": 0.0, "ay_mps2": 0.0}),
        );
        let brake = if (5..8).contains(&k) { serde_json::json!("stale state") } else { serde_json::Value::Null };
        put(
            &mut w,
            status_ch,
            t,
            serde_json::json!({"tick": k, "speed_saturated": false, "steer_saturated": false,
            "threshold_active": false, "solver_failed": false, "fallback_active": false, "iterations": 0,
            "brake": brake}),
        );
        put(
            &mut w,
            timing_ch,
            t,
            serde_json::json!({"tick": k, "deadline_ns": t, "wake_late_ns": 0, "step_ns": 1000,
            "deadline_misses": 0}),
        );
    }
    w.finish().unwrap();
    drop(w);
    let s = summarize(&path).unwrap();
    assert_eq!((s.ticks, s.stop_brake_ticks, s.accepted_state_ticks), (20, 0, 20));
    assert_eq!((s.brake_ticks, s.episodes), (3, 1));
    assert_eq!(s.faults["stale"], FaultCount { episodes: 1, ticks: 3 });
    assert_eq!(s.sampled_metrics().unwrap().steps, 20);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_message_that_does_not_decode_names_the_file_the_topic_and_the_field() {
    let d = dir("badfield");
    let path = d.join("bad.mcap");
    let track = kfc_trajectory::builtin::by_name("loop").unwrap();
    let mut w =
        mcap::WriteOptions::new().create(std::io::BufWriter::new(std::fs::File::create(&path).unwrap())).unwrap();
    let schema = w.add_schema("any", "jsonschema", b"{}").unwrap();
    let track_ch = w.add_channel(schema, "/track", "json", &BTreeMap::new()).unwrap();
    let state_ch = w.add_channel(schema, "/car/state", "json", &BTreeMap::new()).unwrap();
    let xs: Vec<f64> = track.points.iter().map(|p| p[0]).collect();
    let ys: Vec<f64> = track.points.iter().map(|p| p[1]).collect();
    let msg = serde_json::json!({"name": track.name, "laps": 1, "x_m": xs, "y_m": ys,
        "w_right_m": track.w_right_m, "w_left_m": track.w_left_m});
    let h = |ch, t| mcap::records::MessageHeader { channel_id: ch, sequence: 1, log_time: t, publish_time: t };
    w.write_to_known_channel(&h(track_ch, 1), msg.to_string().as_bytes()).unwrap();
    let bad = r#"{"tick":1,"seq":1,"stamp_ns":1,"x_m":"far","y_m":0,"theta_rad":0,"v_mps":0}"#;
    w.write_to_known_channel(&h(state_ch, 2), bad.as_bytes()).unwrap();
    w.finish().unwrap();
    drop(w);
    let e = summarize(&path).unwrap_err().to_string();
    assert!(
        e.starts_with(&path.display().to_string()) && e.contains("/car/state") && e.contains("invalid type"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}
