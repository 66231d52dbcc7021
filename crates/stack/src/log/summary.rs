//! What a log says about its run: the loop's counts, judged by the definitions of the car's
//! report, and the paper's metrics.

use std::collections::BTreeMap;

use kfc_core::{FaultCount, StateFault, Status};
use kfc_trajectory::Track;
use serde::{Serialize, Serializer};

use super::StateRecord;
use crate::metrics::{self, LapMeter, RunMetrics};

/// The paper's metrics and the loop's health, computed from a log by the definitions of
/// `kfc-car`'s report: a *run tick* is a tick of the run (`stopping` false), a *stop-brake
/// tick* one of the brakes sent after the run ended.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LogSummary {
    /// The log file.
    pub file: String,
    /// Track name.
    pub track: String,
    /// Controller name (from the `kfc.run` metadata).
    pub controller: Option<String>,
    /// The `kfc.run` metadata.
    pub run: BTreeMap<String, String>,
    /// The file ended without its summary (the writer was killed); read up to the last flush.
    pub truncated: bool,
    /// Messages per topic (of every tick, the stop-brake ticks included).
    pub messages: BTreeMap<String, u64>,
    /// Run ticks logged (the stop-brake ticks not counted, as in the car's report).
    pub ticks: u64,
    /// Stop-brake ticks logged: brakes sent after the run ended.
    pub stop_brake_ticks: u64,
    /// Run ticks with a state record, accepted or not.
    pub state_ticks: u64,
    /// Run ticks whose state the monitor accepted (the metrics take only these).
    pub accepted_state_ticks: u64,
    /// Run ticks that commanded brake instead of the controller's output (a state fault,
    /// controller error), with or without a state record.
    pub brake_ticks: u64,
    /// Brake episodes: run ticks that braked after a run tick that did not (or as the first
    /// run tick).
    pub episodes: u64,
    /// State faults by name (`kfc_core::StateFault::as_str`: `stale`, `jump`, ...): `episodes`
    /// counts the episodes whose first tick braked for it, `ticks` the run ticks that braked
    /// for it.
    pub faults: BTreeMap<String, FaultCount>,
    /// Deadline misses reported by the last run tick.
    pub deadline_misses: u64,
    /// Largest wake-up delay after a deadline over the run ticks, µs.
    pub wake_late_us_max: f64,
    /// Ticks dropped by the recorder so far when this file was finished (from the `kfc.log`
    /// metadata; `None` if truncated).
    pub ticks_dropped: Option<u64>,
    /// Ticks this file holds by its `kfc.log` metadata (`None` if truncated).
    pub file_ticks_written: Option<u64>,
    /// Gaps in the state sequence numbers (states lost between ticks).
    pub state_seq_gaps: u64,
    /// Log times increased strictly on every per-tick channel.
    pub times_increasing: bool,
    /// The paper's metrics over the run ticks with an accepted state, up to the end of the
    /// lap(s). Serialized as `null` when there is no such tick ("no samples"): see
    /// [`LogSummary::sampled_metrics`].
    #[serde(serialize_with = "metrics_or_null")]
    pub metrics: RunMetrics,
}

impl LogSummary {
    /// The metrics, or `None` when no run tick had an accepted state (then there is nothing
    /// to judge: no samples, not an error of 0).
    pub fn sampled_metrics(&self) -> Option<&RunMetrics> {
        (self.metrics.steps > 0).then_some(&self.metrics)
    }
}

fn metrics_or_null<S: Serializer>(m: &RunMetrics, s: S) -> Result<S::Ok, S::Error> {
    if m.steps > 0 { m.serialize(s) } else { s.serialize_none() }
}

/// The messages of one tick, joined by its tick number.
#[derive(Default, Clone)]
pub(crate) struct Joined {
    pub state: Option<StateRecord>,
    /// The state monitor accepted `state`.
    pub accepted: bool,
    pub reference: Option<[f64; 2]>,
    pub deadline_ns: Option<u64>,
    pub step_ns: Option<u64>,
    pub deadline_misses: u64,
    pub wake_late_ns: u64,
    pub brake: bool,
    /// The state fault's name, when it braked for one.
    pub fault: Option<String>,
    pub status: Status,
    pub stopping: bool,
}

/// The name of the state fault whose message is `brake` (`"stale state"` gives `"stale"`): for
/// logs written before the status message carried `fault`.
pub(crate) fn fault_of(brake: &str) -> Option<String> {
    StateFault::ALL.into_iter().find(|f| f.to_string() == brake).map(|f| f.as_str().to_string())
}

/// Fill in `out`'s counts and metrics from the joined ticks.
pub(crate) fn tally(
    out: &mut LogSummary,
    track: &Track,
    reference: Option<(&[[f64; 2]], bool)>,
    laps: u32,
    ticks: &BTreeMap<u64, Joined>,
) {
    let run = || ticks.values().filter(|j| !j.stopping);
    out.ticks = run().count() as u64;
    out.stop_brake_ticks = ticks.len() as u64 - out.ticks;
    out.state_ticks = run().filter(|j| j.state.is_some()).count() as u64;
    out.accepted_state_ticks = run().filter(|j| j.state.is_some() && j.accepted).count() as u64;
    out.brake_ticks = run().filter(|j| j.brake).count() as u64;
    let mut braking = false;
    for j in run() {
        let count = j.fault.as_ref().map(|f| out.faults.entry(f.clone()).or_default());
        if j.brake && !braking {
            out.episodes += 1;
        }
        if let Some(c) = count {
            c.ticks += 1;
            c.episodes += u64::from(j.brake && !braking);
        }
        braking = j.brake;
    }
    for j in run() {
        out.deadline_misses = out.deadline_misses.max(j.deadline_misses);
        out.wake_late_us_max = out.wake_late_us_max.max(j.wake_late_ns as f64 / 1000.0);
    }
    let mut prev_seq: Option<u64> = None;
    for s in ticks.values().filter_map(|j| j.state) {
        if let Some(p) = prev_seq {
            out.state_seq_gaps += s.seq.saturating_sub(p).saturating_sub(1);
        }
        prev_seq = Some(s.seq);
    }
    out.metrics = metrics_of(track, reference, laps, ticks);
}

/// The state a tick's metrics take: a run tick's accepted (and finite) state, with a finite
/// reference (a planned reference always is).
fn sample(j: &Joined) -> Option<StateRecord> {
    let reference_finite = j.reference.is_some_and(|r| r[0].is_finite() && r[1].is_finite());
    j.state.filter(|s| !j.stopping && j.accepted && s.is_finite() && reference_finite)
}

/// Metrics over the run ticks with an accepted state; `laps` of 0 means open-ended (no lap
/// time). No such tick: the default (0 steps).
fn metrics_of(
    track: &Track,
    reference: Option<(&[[f64; 2]], bool)>,
    laps: u32,
    ticks: &BTreeMap<u64, Joined>,
) -> RunMetrics {
    let centre = track.spline();
    let path = match reference {
        Some((points, true)) if points.len() >= 3 => kfc_trajectory::PeriodicSpline::through(points),
        Some((points, false)) if points.len() >= 3 => kfc_trajectory::PeriodicSpline::open_through(points),
        _ => centre.clone(),
    };
    let Some(first) = ticks.values().find_map(sample) else { return RunMetrics::default() };
    // The reference path is the centre line unless the log names its own (a race line).
    let mut meter = LapMeter::new(track, &centre, &path, laps, [first.x_m, first.y_m], 0.0);
    let mut step_ns = Vec::new();
    let mut t0 = None;
    for j in ticks.values() {
        let (Some(s), Some(r), Some(deadline)) = (sample(j), j.reference, j.deadline_ns) else { continue };
        let t = deadline.saturating_sub(*t0.get_or_insert(deadline)) as f64 * 1e-9;
        meter.record(t, [s.x_m, s.y_m], r);
        meter.count(&j.status, j.brake);
        step_ns.extend(j.step_ns);
        if meter.finished() {
            break;
        }
    }
    let mut m = meter.metrics();
    (m.step_us_median, m.step_us_p99, m.step_us_max) = metrics::step_stats_us(&step_ns);
    m
}
