//! What `kfc-car run` reports at the end (stderr, and `--report-json`), and the capped list of
//! brake episodes it keeps while running.

use std::io::Write;
use std::path::PathBuf;

use std::collections::BTreeMap;

use kfc_core::{BrakeReason, FaultCount};
use serde::{Deserialize, Serialize};

use crate::realtime::RealtimeReport;

/// One brake episode (stale, disconnected, controller error).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Why.
    pub reason: String,
    /// Age of the newest state when the loop braked (from its stamp), ms: how long after the
    /// last state the loop noticed.
    pub detect_ms: Option<f64>,
    /// How long it lasted, ms (`None`: until the end).
    pub duration_ms: Option<f64>,
}

/// Brake episodes the report lists; later ones are only counted (`episodes_dropped`).
pub const MAX_EPISODES: usize = 100;

/// The brake episodes of a run in bounded memory: the first [`MAX_EPISODES`] listed, the rest
/// counted.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Episodes {
    list: Vec<Episode>,
    dropped: u64,
    /// The episode under way is in `list`.
    listed: bool,
}

impl Episodes {
    /// An episode starts.
    pub fn start(&mut self, reason: BrakeReason, detect_ms: Option<f64>) {
        self.listed = self.list.len() < MAX_EPISODES;
        if self.listed {
            self.list.push(Episode { reason: reason.to_string(), detect_ms, duration_ms: None });
        } else {
            self.dropped += 1;
        }
    }

    /// The episode under way ended after `duration_ms`.
    pub fn end(&mut self, duration_ms: f64) {
        if self.listed
            && let Some(e) = self.list.last_mut()
        {
            e.duration_ms = Some(duration_ms);
        }
        self.listed = false;
    }

    /// The listed episodes and the count of the others.
    pub fn into_parts(self) -> (Vec<Episode>, u64) {
        (self.list, self.dropped)
    }
}

/// What `kfc-car run` prints at the end; `--report-json` writes it as JSON (field names are a
/// contract: scripts read them).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Report {
    /// Controller name.
    pub controller: String,
    /// Track name.
    pub track: String,
    /// Loop rate, Hz.
    pub rate_hz: f64,
    /// Feasible references: the curvature speed limit they were planned with (the simulator's
    /// `reference_limit`; `None` for other kinds).
    #[serde(default)]
    pub reference_limit: Option<String>,
    /// Control ticks run (the stop brakes not counted).
    pub ticks: u64,
    /// Ticks that ended after their successor's deadline.
    pub deadline_misses: u64,
    /// Largest wake-up lateness after a deadline, µs.
    pub wake_late_us_max: f64,
    /// Median wake-up lateness after the deadline, µs.
    #[serde(default)]
    pub wake_late_us_median: f64,
    /// 99th percentile of the wake-up lateness, µs.
    #[serde(default)]
    pub wake_late_us_p99: f64,
    /// Median compute time of a tick (read, step, write, log record), µs.
    pub step_us_median: f64,
    /// 99th percentile of the tick's compute time, µs.
    pub step_us_p99: f64,
    /// Largest compute time of a tick, µs.
    pub step_us_max: f64,
    /// Wall time from the first state to the end, s.
    pub run_s: f64,
    /// Process CPU over that time, % of one core.
    pub cpu_percent: f64,
    /// Peak resident set size (`VmHWM`), KiB.
    pub peak_rss_kib: u64,
    /// The lap(s) asked for were driven.
    pub lap_completed: bool,
    /// Time of the lap(s), s.
    pub lap_time_s: Option<f64>,
    /// rmse_t over the ticks with a fresh state, m, judged as the simulator judges a run
    /// (`kfc_stack::metrics::LapMeter`; `None`: no state arrived).
    #[serde(default)]
    pub rmse_t_m: Option<f64>,
    /// rmse_p over the same ticks, m.
    #[serde(default)]
    pub rmse_p_m: Option<f64>,
    /// rmse_t's component along the reference's tangent over the same ticks, m.
    #[serde(default)]
    pub rmse_along_m: Option<f64>,
    /// rmse_t's component along the reference's normal over the same ticks, m.
    #[serde(default)]
    pub rmse_cross_m: Option<f64>,
    /// Median steering command rate over the same ticks, rad/s.
    #[serde(default)]
    pub steer_rate_median_radps: Option<f64>,
    /// Share of those ticks whose steering command moved at the rate limit, 0 to 1.
    #[serde(default)]
    pub steer_rate_limited_share: Option<f64>,
    /// Share of those ticks whose steering command reversed, 0 to 1.
    #[serde(default)]
    pub steer_reversal_share: Option<f64>,
    /// ε, the largest distance from the track's centre line, m.
    #[serde(default)]
    pub eps_m: Option<f64>,
    /// The car was beyond the track's half width somewhere.
    #[serde(default)]
    pub left_track: Option<bool>,
    /// Ticks that braked instead of following the controller.
    pub brake_ticks: u64,
    /// The first [`MAX_EPISODES`] brake episodes.
    pub episodes: Vec<Episode>,
    /// Brake episodes beyond the first [`MAX_EPISODES`], counted only.
    #[serde(default)]
    pub episodes_dropped: u64,
    /// State faults by name (`kfc_core::StateFault::as_str`: `stale`, `jump`, `two_sources`,
    /// ...): the episodes each started and the ticks it braked.
    #[serde(default)]
    pub faults: BTreeMap<String, FaultCount>,
    /// States that cleared a fault (the reference re-synced to the car each time).
    #[serde(default)]
    pub resumes: u64,
    /// Ticks whose speed command the catch-up cap lowered after a resume.
    #[serde(default)]
    pub speed_capped_ticks: u64,
    /// Median interval between new states, ms (the newest 64).
    #[serde(default)]
    pub state_interval_median_ms: Option<f64>,
    /// Said when that median is within 20 % of `stale_after_s`.
    #[serde(default)]
    pub state_rate_warning: Option<String>,
    /// Times the state publisher changed (a restarted bridge, or a second source).
    #[serde(default)]
    pub state_source_changes: u64,
    /// State messages received.
    pub states_received: u64,
    /// State messages lost (gaps in `seq`).
    pub state_seq_gaps: u64,
    /// Ticks written to the log (`None`: no log).
    pub log_ticks_written: Option<u64>,
    /// Ticks dropped by the log (full queue, or after a write error).
    pub log_ticks_dropped: Option<u64>,
    /// Log write errors (the first stops the log; the loop goes on).
    #[serde(default)]
    pub log_write_errors: u64,
    /// The first log write error: file and OS reason.
    #[serde(default)]
    pub log_error: Option<String>,
    /// Times logging resumed in a new part after a write error.
    #[serde(default)]
    pub log_resumes: u64,
    /// The log files written, in order (more than one with `[log] max_bytes` / `max_s`).
    #[serde(default)]
    pub log_files: Vec<PathBuf>,
    /// Brake ticks sent (and logged) after the loop ended.
    #[serde(default)]
    pub stop_brake_ticks: u64,
    /// Reference time the run started at: that of the reference point nearest the car, s.
    #[serde(default)]
    pub start_t_ref_s: f64,
    /// `[realtime]`: what was asked, applied, and refused.
    #[serde(default)]
    pub realtime: RealtimeReport,
    /// SIGINT or SIGTERM ended the run.
    pub stopped_by_signal: bool,
}

impl Report {
    /// The report on stderr, three or four lines.
    pub fn print(&self) {
        let r = self;
        let mut e = std::io::stderr().lock();
        let _ = writeln!(
            e,
            "kfc-car: {} ticks in {:.1} s at {} Hz: {} deadline misses (late wake-up p99 {:.0} us, max {:.0} us), \
             step median {:.1} us, p99 {:.1} us, max {:.1} us",
            r.ticks,
            r.run_s,
            r.rate_hz,
            r.deadline_misses,
            r.wake_late_us_p99,
            r.wake_late_us_max,
            r.step_us_median,
            r.step_us_p99,
            r.step_us_max
        );
        let _ = writeln!(
            e,
            "kfc-car: CPU {:.2} % of one core, peak RSS {} KiB; {} states received, {} lost; {} brake ticks in {} \
             episode(s)",
            r.cpu_percent,
            r.peak_rss_kib,
            r.states_received,
            r.state_seq_gaps,
            r.brake_ticks,
            r.episodes.len() as u64 + r.episodes_dropped
        );
        if let (Some(t), Some(p), Some(eps)) = (r.rmse_t_m, r.rmse_p_m, r.eps_m) {
            let lap = r.lap_time_s.map_or("not completed".to_string(), |l| format!("completed in {l:.2} s"));
            let off = if r.left_track == Some(true) { ", left the track" } else { "" };
            let _ = writeln!(e, "kfc-car: rmse_t {t:.4} m, rmse_p {p:.4} m, eps {eps:.3} m; lap(s) {lap}{off}");
        }
        if let (Some(w), Some(d)) = (r.log_ticks_written, r.log_ticks_dropped) {
            let files = r.log_files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ");
            let _ = writeln!(
                e,
                "kfc-car: log: {w} ticks written, {d} dropped, {} write error(s); {files}",
                r.log_write_errors
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_beyond_the_cap_are_counted_not_kept() {
        let mut e = Episodes::default();
        for k in 0..(MAX_EPISODES + 50) {
            e.start(BrakeReason::State(kfc_core::StateFault::Stale), Some(k as f64));
            e.end(10.0);
        }
        e.start(BrakeReason::State(kfc_core::StateFault::Disconnected), None);
        let (list, dropped) = e.into_parts();
        assert_eq!(list.len(), MAX_EPISODES);
        assert_eq!(dropped, 51);
        assert!(list.iter().all(|x| x.duration_ms == Some(10.0) && x.reason == "stale state"));
    }
}
