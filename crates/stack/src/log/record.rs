//! What the loop hands to the recorder: one [`TickRecord`] per tick, and the [`LogHeader`] of
//! a run.

use std::collections::BTreeMap;

use kfc_core::{BrakeReason, FlatSample, Output};
use kfc_trajectory::Track;
use serde::{Deserialize, Serialize};

use super::schema::nan_if_null;

/// The measured state of one tick, as it came from the car (accepted by the state monitor or
/// not: see [`TickRecord::state_accepted`]).
///
/// In the log a NaN or infinite value is written as JSON `null` (JSON has no such numbers) and
/// read back as NaN; for the optional fields `null` means "not measured, or not finite".
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateRecord {
    /// Sequence number of the state message.
    pub seq: u64,
    /// The sender's stamp, ns.
    pub stamp_ns: u64,
    /// Rear-axle x, m.
    #[serde(deserialize_with = "nan_if_null")]
    pub x_m: f64,
    /// Rear-axle y, m.
    #[serde(deserialize_with = "nan_if_null")]
    pub y_m: f64,
    /// Heading, rad.
    #[serde(deserialize_with = "nan_if_null")]
    pub theta_rad: f64,
    /// Forward speed, m/s.
    #[serde(deserialize_with = "nan_if_null")]
    pub v_mps: f64,
    /// Yaw rate, rad/s, when the car measures it.
    pub yaw_rate_radps: Option<f64>,
    /// Steering angle, rad, when the car measures it.
    pub steer_rad: Option<f64>,
}

impl StateRecord {
    /// Position, heading and speed are finite (the optional fields are not looked at).
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.theta_rad.is_finite() && self.v_mps.is_finite()
    }
}

/// Timing of one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingRecord {
    /// The tick's deadline (its start), `CLOCK_MONOTONIC` ns.
    pub deadline_ns: u64,
    /// How late the loop woke after the deadline, ns.
    pub wake_late_ns: u64,
    /// Compute time of the tick (read, step, write), ns.
    pub step_ns: u64,
    /// Deadline misses since the start (ticks that ended after the next deadline).
    pub deadline_misses: u64,
}

/// Everything the loop logs about one tick. `Copy` and without heap data, so handing it to the
/// recorder never allocates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickRecord {
    /// Tick number since the start of the run.
    pub tick: u64,
    /// Reference time of the tick, s.
    pub t_ref_s: f64,
    /// The state the tick acted on (`None`: none was available).
    pub state: Option<StateRecord>,
    /// The reference at `t_ref_s`.
    pub reference: FlatSample,
    /// The command sent and the step's status.
    pub output: Output,
    /// Why the tick braked, if it did.
    pub brake: Option<BrakeReason>,
    /// The state monitor accepted `state` and the controller acted on it (metrics take only
    /// such states; a refused state is logged as it came, for the post-mortem).
    pub state_accepted: bool,
    /// A brake tick sent after the run ended (SIGTERM, lap done): not a run tick.
    pub stopping: bool,
    /// Timing.
    pub timing: TimingRecord,
}

impl TickRecord {
    /// Tick `tick` of a run at 100 Hz from 1 s with the car on the reference at `x_m` (along
    /// +x), driving at `speed_mps`, its state accepted: a record for tests and examples of the
    /// log.
    pub fn driving(tick: u64, x_m: f64, speed_mps: f64) -> Self {
        Self {
            tick,
            t_ref_s: tick as f64 * 0.01,
            state: Some(StateRecord { seq: tick, x_m, ..StateRecord::default() }),
            reference: FlatSample { x_m, vx_mps: speed_mps, ..FlatSample::default() },
            output: Output {
                command: kfc_core::Command { speed_mps, ..kfc_core::Command::default() },
                status: kfc_core::Status::default(),
            },
            brake: None,
            state_accepted: true,
            stopping: false,
            timing: TimingRecord { deadline_ns: 1_000_000_000 + tick * 10_000_000, ..TimingRecord::default() },
        }
    }
}

/// What a log is about: written once at the start of every file.
#[derive(Clone, Debug)]
pub struct LogHeader<'a> {
    /// The track (its centre line gives ε and the track limits).
    pub track: &'a Track,
    /// The reference path's waypoints and whether it closes (`None`: the centre line, as for
    /// the planned references; a race line or timed samples have their own).
    pub reference_path: Option<(&'a [[f64; 2]], bool)>,
    /// Laps the run is meant to drive (0: open-ended).
    pub laps: u32,
    /// Free-form settings of the run (controller, trajectory kind, speed, ...), stored in the
    /// `kfc.run` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// Log time of the start, `CLOCK_MONOTONIC` ns.
    pub start_ns: u64,
}
