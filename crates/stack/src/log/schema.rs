//! The log's channels, their JSON schemas, and the JSON views of the records as written.
//!
//! JSON has no NaN or infinity: `serde_json` writes a non-finite `f64` as `null`. Every float
//! field of a per-tick `kfc.*` message that can carry one (a refused state is logged as it came)
//! has the schema type `["number", "null"]`, and the reader maps `null` back to NaN. The
//! Foxglove poses (`/car/pose`, `/reference/pose`) have a schema fixed by Foxglove: they are not
//! written for a non-finite pose. The test `every_record_matches_its_schema` keeps the schemas
//! and the records in step.

use serde::{Deserialize, Deserializer};

/// The channels: topic and schema name, in the order of the channel ids.
pub(crate) const TOPICS: [(&str, &str); 9] = [
    ("/track", "kfc.Track"),
    ("/reference/path", "foxglove.PosesInFrame"),
    ("/car/pose", "foxglove.PoseInFrame"),
    ("/reference/pose", "foxglove.PoseInFrame"),
    ("/car/state", "kfc.State"),
    ("/reference/sample", "kfc.ReferenceSample"),
    ("/command", "kfc.Command"),
    ("/controller/status", "kfc.ControllerStatus"),
    ("/loop/timing", "kfc.TickTiming"),
];

/// Indexes into [`TOPICS`].
pub(crate) mod topic {
    pub const TRACK: usize = 0;
    pub const REFERENCE_PATH: usize = 1;
    pub const CAR_POSE: usize = 2;
    pub const REFERENCE_POSE: usize = 3;
    pub const CAR_STATE: usize = 4;
    pub const REFERENCE_SAMPLE: usize = 5;
    pub const COMMAND: usize = 6;
    pub const CONTROLLER_STATUS: usize = 7;
    pub const LOOP_TIMING: usize = 8;
}

/// A float that may be non-finite: written as `null` then.
macro_rules! nullable_number {
    () => {
        r#"{"type":["number","null"],"description":"null: NaN or infinite"}"#
    };
}

/// An optional float: `null` when not measured or not finite.
macro_rules! optional_number {
    () => {
        r#"{"type":["number","null"],"description":"null: not measured, or NaN or infinite"}"#
    };
}

macro_rules! foxglove_time {
    () => {
        r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#
    };
}

macro_rules! foxglove_pose {
    () => {
        r#"{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}"#
    };
}

/// The JSON schema of `foxglove.PoseInFrame`.
const SCHEMA_FOXGLOVE_POSE_IN_FRAME: &str = concat!(
    r#"{"title":"foxglove.PoseInFrame","description":"A timestamped pose for an object or reference frame in 3D space","type":"object","properties":{"timestamp":"#,
    foxglove_time!(),
    r#","frame_id":{"type":"string"},"pose":"#,
    foxglove_pose!(),
    "}}"
);

/// The JSON schema of `foxglove.PosesInFrame`.
const SCHEMA_FOXGLOVE_POSES_IN_FRAME: &str = concat!(
    r#"{"title":"foxglove.PosesInFrame","description":"An array of timestamped poses for an object or reference frame in 3D space","type":"object","properties":{"timestamp":"#,
    foxglove_time!(),
    r#","frame_id":{"type":"string"},"poses":{"type":"array","items":"#,
    foxglove_pose!(),
    "}}}"
);

/// The JSON schema of `kfc.Track`.
const SCHEMA_TRACK: &str = concat!(
    r#"{"title":"kfc.Track","description":"The track's centre line and widths, and the reference path when it is not the centre line","type":"object","properties":{"#,
    r#""name":{"type":"string"},"laps":{"type":"integer","minimum":0},"#,
    r#""x_m":{"type":"array","items":{"type":"number"}},"y_m":{"type":"array","items":{"type":"number"}},"#,
    r#""w_right_m":{"type":"array","items":{"type":"number"}},"w_left_m":{"type":"array","items":{"type":"number"}},"#,
    r#""reference_x_m":{"type":"array","items":{"type":"number"}},"reference_y_m":{"type":"array","items":{"type":"number"}},"#,
    r#""reference_closed":{"type":"boolean"}},"#,
    r#""required":["name","x_m","y_m","w_right_m","w_left_m"]}"#
);

/// The JSON schema of `kfc.State`.
const SCHEMA_STATE: &str = concat!(
    r#"{"title":"kfc.State","description":"Rear-axle state measured by the car, as it came (accepted by the state monitor or not)","type":"object","properties":{"#,
    r#""tick":{"type":"integer","minimum":0},"seq":{"type":"integer","minimum":0},"stamp_ns":{"type":"integer","minimum":0},"#,
    r#""x_m":"#,
    nullable_number!(),
    r#","y_m":"#,
    nullable_number!(),
    r#","theta_rad":"#,
    nullable_number!(),
    r#","v_mps":"#,
    nullable_number!(),
    r#","yaw_rate_radps":"#,
    optional_number!(),
    r#","steer_rad":"#,
    optional_number!(),
    r#","accepted":{"type":"boolean","description":"the state monitor accepted the state (metrics use only accepted states); absent in older logs: true"}"#,
    "}}"
);

/// The JSON schema of `kfc.ReferenceSample`.
const SCHEMA_REFERENCE_SAMPLE: &str = concat!(
    r#"{"title":"kfc.ReferenceSample","description":"Flat-space reference at the tick's reference time","type":"object","properties":{"#,
    r#""tick":{"type":"integer","minimum":0},"t_ref_s":"#,
    nullable_number!(),
    r#","x_m":"#,
    nullable_number!(),
    r#","y_m":"#,
    nullable_number!(),
    r#","vx_mps":"#,
    nullable_number!(),
    r#","vy_mps":"#,
    nullable_number!(),
    r#","ax_mps2":"#,
    nullable_number!(),
    r#","ay_mps2":"#,
    nullable_number!(),
    "}}"
);

/// The JSON schema of `kfc.Command`.
const SCHEMA_COMMAND: &str = concat!(
    r#"{"title":"kfc.Command","description":"The command sent","type":"object","properties":{"#,
    r#""tick":{"type":"integer","minimum":0},"speed_mps":"#,
    nullable_number!(),
    r#","steer_rad":"#,
    nullable_number!(),
    r#","accel_mps2":"#,
    nullable_number!(),
    r#","mode":{"type":"string","enum":["drive","brake","idle"]}"#,
    "}}"
);

/// The JSON schema of `kfc.ControllerStatus`.
const SCHEMA_CONTROLLER_STATUS: &str = concat!(
    r#"{"title":"kfc.ControllerStatus","description":"How the tick's step went, and why it braked","type":"object","properties":{"#,
    r#""tick":{"type":"integer","minimum":0},"speed_saturated":{"type":"boolean"},"steer_saturated":{"type":"boolean"},"#,
    r#""threshold_active":{"type":"boolean"},"solver_failed":{"type":"boolean"},"fallback_active":{"type":"boolean"},"#,
    r#""iterations":{"type":"integer","minimum":0},"qp_iterations":{"type":"integer","minimum":0},"#,
    r#""brake":{"type":["string","null"],"description":"why the tick braked (null: it did not)"},"#,
    r#""fault":{"type":["string","null"],"description":"the state fault it braked for, by name (stale, jump, two_sources, ...; null: none)"},"#,
    r#""stopping":{"type":"boolean","description":"a brake tick after the run ended, not a run tick; absent in older logs: false"}"#,
    "}}"
);

/// The JSON schema of `kfc.TickTiming`.
const SCHEMA_TICK_TIMING: &str = concat!(
    r#"{"title":"kfc.TickTiming","description":"Timing of the tick","type":"object","properties":{"#,
    r#""tick":{"type":"integer","minimum":0},"deadline_ns":{"type":"integer","minimum":0},"wake_late_ns":{"type":"integer","minimum":0},"#,
    r#""step_ns":{"type":"integer","minimum":0},"deadline_misses":{"type":"integer","minimum":0}"#,
    "}}"
);

/// The JSON schema of the schema named `name` (`{}` for an unknown name).
pub(crate) fn schema_of(name: &str) -> &'static str {
    match name {
        "foxglove.PoseInFrame" => SCHEMA_FOXGLOVE_POSE_IN_FRAME,
        "foxglove.PosesInFrame" => SCHEMA_FOXGLOVE_POSES_IN_FRAME,
        "kfc.Track" => SCHEMA_TRACK,
        "kfc.State" => SCHEMA_STATE,
        "kfc.ReferenceSample" => SCHEMA_REFERENCE_SAMPLE,
        "kfc.Command" => SCHEMA_COMMAND,
        "kfc.ControllerStatus" => SCHEMA_CONTROLLER_STATUS,
        "kfc.TickTiming" => SCHEMA_TICK_TIMING,
        _ => "{}",
    }
}

/// An `f64` written as `null` when it was NaN or infinite: read back as NaN.
pub(crate) fn nan_if_null<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// JSON views of the records, as written.
pub(crate) mod json {
    use serde::{Deserialize, Serialize};

    use super::nan_if_null;

    fn yes() -> bool {
        true
    }

    #[derive(Serialize, Deserialize)]
    pub struct Time {
        pub sec: u64,
        pub nsec: u32,
    }

    impl Time {
        pub fn from_ns(ns: u64) -> Self {
            Self { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
        }
    }

    #[derive(Serialize, Deserialize)]
    pub struct Vec3 {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Quat {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Pose {
        pub position: Vec3,
        pub orientation: Quat,
    }

    impl Pose {
        /// A planar pose: position `(x, y, 0)`, yaw `theta` about z; `None` when not finite
        /// (Foxglove's schema has no place for a non-finite number).
        pub fn planar(x: f64, y: f64, theta: f64) -> Option<Self> {
            if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
                return None;
            }
            let (s, c) = (0.5 * theta).sin_cos();
            Some(Self { position: Vec3 { x, y, z: 0.0 }, orientation: Quat { x: 0.0, y: 0.0, z: s, w: c } })
        }
    }

    #[derive(Serialize)]
    pub struct PoseInFrame<'a> {
        pub timestamp: Time,
        pub frame_id: &'a str,
        pub pose: Pose,
    }

    #[derive(Serialize)]
    pub struct PosesInFrame<'a> {
        pub timestamp: Time,
        pub frame_id: &'a str,
        pub poses: Vec<Pose>,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Track {
        pub name: String,
        pub laps: u32,
        pub x_m: Vec<f64>,
        pub y_m: Vec<f64>,
        pub w_right_m: Vec<f64>,
        pub w_left_m: Vec<f64>,
        /// The reference path's waypoints when it is not the centre line (a race line, samples).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub reference_x_m: Option<Vec<f64>>,
        /// See `reference_x_m`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub reference_y_m: Option<Vec<f64>>,
        /// Whether that reference path closes (default true).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub reference_closed: Option<bool>,
    }

    #[derive(Serialize, Deserialize)]
    pub struct State {
        pub tick: u64,
        #[serde(flatten)]
        pub state: crate::log::StateRecord,
        /// Absent in logs written before the state monitor: every state was used then.
        #[serde(default = "yes")]
        pub accepted: bool,
    }

    #[derive(Serialize, Deserialize)]
    pub struct ReferenceSample {
        pub tick: u64,
        #[serde(deserialize_with = "nan_if_null")]
        pub t_ref_s: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub x_m: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub y_m: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub vx_mps: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub vy_mps: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub ax_mps2: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub ay_mps2: f64,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Command {
        pub tick: u64,
        #[serde(deserialize_with = "nan_if_null")]
        pub speed_mps: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub steer_rad: f64,
        #[serde(deserialize_with = "nan_if_null")]
        pub accel_mps2: f64,
        pub mode: kfc_core::DriveMode,
    }

    #[derive(Serialize, Deserialize)]
    pub struct ControllerStatus {
        pub tick: u64,
        #[serde(flatten)]
        pub status: kfc_core::Status,
        pub brake: Option<String>,
        /// The state fault's name (`StateFault::as_str`); absent in older logs.
        #[serde(default)]
        pub fault: Option<String>,
        /// Absent in older logs: false.
        #[serde(default)]
        pub stopping: bool,
    }

    #[derive(Serialize, Deserialize)]
    pub struct TickTiming {
        pub tick: u64,
        #[serde(flatten)]
        pub timing: crate::log::TimingRecord,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// `value` against `schema`: its JSON type is one the schema allows, an enum holds it, and
    /// an object has exactly the schema's properties (`all`: every one present) with each
    /// property checked the same way; an array's items likewise.
    fn check(value: &Value, schema: &Value, at: &str, all: bool) {
        let types: Vec<&str> = match &schema["type"] {
            Value::String(t) => vec![t.as_str()],
            Value::Array(ts) => ts.iter().map(|t| t.as_str().unwrap()).collect(),
            other => panic!("{at}: schema without a type: {other}"),
        };
        let ok = match value {
            Value::Null => types.contains(&"null"),
            Value::Bool(_) => types.contains(&"boolean"),
            Value::Number(n) if n.is_u64() || n.is_i64() => types.contains(&"integer") || types.contains(&"number"),
            Value::Number(_) => types.contains(&"number"),
            Value::String(_) => types.contains(&"string"),
            Value::Array(_) => types.contains(&"array"),
            Value::Object(_) => types.contains(&"object"),
        };
        assert!(ok, "{at}: {value} is not of the schema's type {types:?}");
        if let Some(allowed) = schema.get("enum").and_then(Value::as_array) {
            assert!(allowed.contains(value), "{at}: {value} is not one of {allowed:?}");
        }
        if let Some(min) = schema.get("minimum").and_then(Value::as_f64) {
            assert!(value.as_f64().is_none_or(|v| v >= min), "{at}: {value} below {min}");
        }
        match value {
            Value::Object(fields) => {
                let props = schema["properties"].as_object().unwrap_or_else(|| panic!("{at}: no properties"));
                for (name, v) in fields {
                    let s = props.get(name).unwrap_or_else(|| panic!("{at}: field {name} is not in the schema"));
                    check(v, s, &format!("{at}.{name}"), all);
                }
                if all {
                    for name in props.keys() {
                        assert!(fields.contains_key(name), "{at}: the schema's {name} is not in the record");
                    }
                }
                for name in schema.get("required").and_then(Value::as_array).into_iter().flatten() {
                    assert!(fields.contains_key(name.as_str().unwrap()), "{at}: required {name} missing");
                }
            }
            Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    check(v, &schema["items"], &format!("{at}[{i}]"), all);
                }
            }
            _ => {}
        }
    }

    fn schema(name: &str) -> Value {
        let s: Value = serde_json::from_str(schema_of(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s["title"], name);
        s
    }

    fn state(x: f64, yaw: Option<f64>, accepted: bool) -> json::State {
        let state = crate::log::StateRecord {
            seq: 3,
            stamp_ns: 4,
            x_m: x,
            y_m: 1.0,
            theta_rad: 0.5,
            v_mps: f64::INFINITY,
            yaw_rate_radps: yaw,
            steer_rad: Some(0.1),
        };
        json::State { tick: 7, state, accepted }
    }

    /// A `/track` message with a reference path of its own.
    fn example_track() -> json::Track {
        json::Track {
            name: "t".into(),
            laps: 1,
            x_m: vec![0.0, 1.0],
            y_m: vec![0.0, 1.0],
            w_right_m: vec![1.0, 1.0],
            w_left_m: vec![1.0, 1.0],
            reference_x_m: Some(vec![0.5]),
            reference_y_m: Some(vec![0.5]),
            reference_closed: Some(false),
        }
    }

    /// One record of every kind (NaN and infinities among the numbers), with its schema's name.
    fn example_records() -> Vec<(&'static str, Value, bool)> {
        let pose = || json::Pose::planar(1.0, 2.0, 0.3).unwrap();
        let track = example_track();
        let status = |brake: Option<&str>, fault: Option<&str>| json::ControllerStatus {
            tick: 7,
            status: kfc_core::Status { iterations: 2, qp_iterations: 9, ..kfc_core::Status::default() },
            brake: brake.map(Into::into),
            fault: fault.map(Into::into),
            stopping: true,
        };
        let nan = f64::NAN;
        vec![
            ("kfc.Track", serde_json::to_value(&track).unwrap(), true),
            (
                "foxglove.PosesInFrame",
                serde_json::to_value(json::PosesInFrame {
                    timestamp: json::Time::from_ns(1_500_000_000),
                    frame_id: "map",
                    poses: vec![pose(), pose()],
                })
                .unwrap(),
                true,
            ),
            (
                "foxglove.PoseInFrame",
                serde_json::to_value(json::PoseInFrame {
                    timestamp: json::Time::from_ns(7),
                    frame_id: "map",
                    pose: pose(),
                })
                .unwrap(),
                true,
            ),
            ("kfc.State", serde_json::to_value(state(nan, None, false)).unwrap(), true),
            ("kfc.State", serde_json::to_value(state(2.0, Some(f64::NEG_INFINITY), true)).unwrap(), true),
            (
                "kfc.ReferenceSample",
                serde_json::to_value(json::ReferenceSample {
                    tick: 7,
                    t_ref_s: 0.1,
                    x_m: nan,
                    y_m: 1.0,
                    vx_mps: 1.0,
                    vy_mps: 0.0,
                    ax_mps2: f64::INFINITY,
                    ay_mps2: 0.0,
                })
                .unwrap(),
                true,
            ),
            (
                "kfc.Command",
                serde_json::to_value(json::Command {
                    tick: 7,
                    speed_mps: nan,
                    steer_rad: 0.1,
                    accel_mps2: 0.0,
                    mode: kfc_core::DriveMode::Brake,
                })
                .unwrap(),
                true,
            ),
            ("kfc.ControllerStatus", serde_json::to_value(status(Some("stale state"), Some("stale"))).unwrap(), true),
            ("kfc.ControllerStatus", serde_json::to_value(status(None, None)).unwrap(), true),
            (
                "kfc.TickTiming",
                serde_json::to_value(json::TickTiming {
                    tick: 7,
                    timing: crate::log::TimingRecord {
                        deadline_ns: 1,
                        wake_late_ns: 2,
                        step_ns: 3,
                        deadline_misses: 4,
                    },
                })
                .unwrap(),
                true,
            ),
        ]
    }

    #[test]
    fn every_record_matches_its_schema() {
        let records = example_records();
        for (name, value, all) in &records {
            check(value, &schema(name), name, *all);
        }
        // Every schema the channels name is checked above, and every mode is in the enum.
        for (topic, name) in TOPICS {
            assert!(records.iter().any(|(n, _, _)| *n == name), "{topic}: {name} has no record in this test");
        }
        for mode in [kfc_core::DriveMode::Drive, kfc_core::DriveMode::Brake, kfc_core::DriveMode::Idle] {
            let v =
                serde_json::to_value(json::Command { tick: 0, speed_mps: 0.0, steer_rad: 0.0, accel_mps2: 0.0, mode })
                    .unwrap();
            check(&v, &schema("kfc.Command"), "kfc.Command", true);
        }
    }

    #[test]
    fn a_schema_mismatch_is_caught_by_the_check() {
        // The checker itself: a field the schema lacks, a wrong type, a missing property.
        let s = schema("kfc.TickTiming");
        let good =
            serde_json::json!({"tick": 1, "deadline_ns": 2, "wake_late_ns": 3, "step_ns": 4, "deadline_misses": 5});
        check(&good, &s, "good", true);
        for bad in [
            serde_json::json!({"tick": 1, "deadline_ns": 2, "wake_late_ns": 3, "step_ns": 4, "deadline_misses": 5, "x": 1}),
            serde_json::json!({"tick": 1.5, "deadline_ns": 2, "wake_late_ns": 3, "step_ns": 4, "deadline_misses": 5}),
            serde_json::json!({"tick": 1, "deadline_ns": 2, "wake_late_ns": 3, "step_ns": 4}),
        ] {
            let caught = std::panic::catch_unwind(|| check(&bad, &s, "bad", true)).is_err();
            assert!(caught, "{bad} passed");
        }
    }

    #[test]
    fn non_finite_values_are_written_as_null_and_read_back_as_nan() {
        let text = serde_json::to_string(&state(f64::NAN, Some(f64::INFINITY), false)).unwrap();
        assert!(text.contains(r#""x_m":null"#) && text.contains(r#""v_mps":null"#), "{text}");
        let back: json::State = serde_json::from_str(&text).unwrap();
        assert!(back.state.x_m.is_nan() && back.state.v_mps.is_nan());
        assert_eq!(back.state.y_m, 1.0);
        assert_eq!(back.state.yaw_rate_radps, None);
        assert!(!back.accepted);
        // A log written before `accepted`: the state was used.
        let old: json::State = serde_json::from_str(r#"{"tick":1,"seq":1,"stamp_ns":0,"x_m":1,"y_m":2,"theta_rad":0,"v_mps":1,"yaw_rate_radps":null,"steer_rad":null}"#).unwrap();
        assert!(old.accepted);
        let cmd: json::Command =
            serde_json::from_str(r#"{"tick":1,"speed_mps":null,"steer_rad":0.1,"accel_mps2":0,"mode":"brake"}"#)
                .unwrap();
        assert!(cmd.speed_mps.is_nan());
        assert!(json::Pose::planar(f64::NAN, 0.0, 0.0).is_none());
        assert!(json::Pose::planar(0.0, 0.0, f64::INFINITY).is_none());
    }
}
