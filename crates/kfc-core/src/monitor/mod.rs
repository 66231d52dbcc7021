//! The state monitor: every state is judged before the controller may act on it.
//!
//! A localisation stack produces states a controller must not drive on: frozen (the same
//! message again, or the same pose with the car moving), stamped in the future, jumping,
//! absurdly fast, or coming from two sources at once. [`StateMonitor::judge`] sits between the
//! transport and the controller in [`tick`](crate::tick) (the simulator's loop and the car's
//! alike) and turns each read into a verdict: the state, or the [`StateFault`] to brake for.
//!
//! # Rules
//!
//! - **Freshness by the loop's own clock.** A state is *new* only when its `seq` differs from the
//!   last one (a restarted source starts again at 1) and, for a car that says it moves
//!   (`|v| > 0.1` m/s), its pose differs from the last new one. The age is the larger of
//!   `now − stamp` and the time since the last new state arrived (its stamp, or the loop's
//!   clock when the stamp is ahead of it), so neither a repeated `seq` nor a stamp in the
//!   future keeps a frozen state alive: [`StateFault::Stale`] past
//!   `stale_after_s`. A stamp ahead of `now` by more than `future_tolerance_s` is
//!   [`StateFault::FutureStamp`] at once.
//! - **Plausibility** against the last accepted state, with an allowance that grows with what
//!   the car can do in the time since. That time has two parts: `t_quiet`, without any new state
//!   (a dropout: the car may have driven on), and `t_braked`, while new states came and were
//!   refused (the loop was braking the car, so it moved no faster than its last trusted speed
//!   `v_0`):
//!   - speed: `|v| ≤ speed_max` ([`StateFault::Speed`]);
//!   - position: `|Δp| ≤ position_slack + speed_max · t_quiet + (|v_0| + speed_slack) · t_braked`
//!     ([`StateFault::Jump`]);
//!   - heading: `|Δθ| ≤ heading_slack + yaw_rate_max · t_quiet + (|v_0| + speed_slack) · κ_max ·
//!     t_braked`, and at most π/2 once `t_braked > 0` ([`StateFault::YawRate`]; `κ_max = tan
//!     δ_max / L`, the sharpest turn). A heading that flipped by π is refused as long as it
//!     lasts.
//!
//!   In the normal flow (a new state every period, `t_braked = 0`) that is one period of the
//!   vehicle's fastest motion. A car that comes back after a long dropout, or was pushed by hand,
//!   is accepted where it could have got to; a localisation that relocalises by `d` metres while
//!   the car is braked from `v_0` is accepted after `(d − position_slack) / (|v_0| +
//!   speed_slack)` seconds (a persistent jump the car could not have made is never accepted).
//!
//!   The bounds default to what the vehicle ([`Params`]) can do, with a margin (see
//!   [`MonitorSettings`]); each can be set. They hold for a car that slides or spins too (the
//!   simulator's dynamic plant spins at up to 26 rad/s, its rear-axle forward speed flipping
//!   sign within 10 ms): the monitor refuses what no car does, not what a car in trouble does,
//!   so there is no check on the forward speed's rate of change (in a spin it is no measure of
//!   the localisation).
//! - **The loop itself**: a tick more than `pause_after_s` (and two periods) after the previous
//!   one means the loop was stopped (SIGSTOP, a VM stall): [`StateFault::LoopPaused`].
//! - Transport errors map to their faults ([`StateFault::Disconnected`], two publishers on the
//!   state service: [`StateFault::TwoSources`]).
//!
//! A fault starts an episode; it clears only after `clear_after_states` consecutive good *new*
//! states (the judgement then says [`Judgement::resumed`]: the loop re-syncs its reference to the
//! car). For `catch_up_s` after a resume the tick caps the speed command at the reference's
//! speed plus `catch_up_mps`. The very first state of a run, with no fault before it, is
//! accepted at once.
//!
//! Everything lives in fixed-size fields: no allocation, no panic.

use core::fmt;

use kfc_bicycle::{Params, State};
use num_traits::Float;

use crate::{Measurement, TransportError};

/// Why the monitor refused a state (or the transport delivered none).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[non_exhaustive]
pub enum StateFault {
    /// No new state within `stale_after_s` (nothing arrives, the same `seq` repeats, the pose is
    /// frozen while the car says it moves, or the stamp is old).
    Stale,
    /// The state source is gone.
    Disconnected,
    /// Another transport error.
    Transport,
    /// More than one publisher on the state service, or the publisher changed mid-run.
    TwoSources,
    /// The state's stamp is ahead of the loop's clock by more than `future_tolerance_s`.
    FutureStamp,
    /// A component of the state, or its stamp, is NaN or infinite.
    NonFinite,
    /// The position moved further than the car can travel since the last accepted state.
    Jump,
    /// The speed is outside the vehicle's range.
    Speed,
    /// The heading turned faster than the car can yaw.
    YawRate,
    /// The loop itself did not run for longer than `pause_after_s`.
    LoopPaused,
}

impl StateFault {
    /// Every fault, in the order of their counts.
    pub const ALL: [Self; 10] = [
        Self::Stale,
        Self::Disconnected,
        Self::Transport,
        Self::TwoSources,
        Self::FutureStamp,
        Self::NonFinite,
        Self::Jump,
        Self::Speed,
        Self::YawRate,
        Self::LoopPaused,
    ];

    /// Short snake-case name, as in the report's and the log's fault counts (`"stale"`,
    /// `"two_sources"`, ...).
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::Stale => "stale",
            Self::Disconnected => "disconnected",
            Self::Transport => "transport",
            Self::TwoSources => "two_sources",
            Self::FutureStamp => "future_stamp",
            Self::NonFinite => "non_finite",
            Self::Jump => "jump",
            Self::Speed => "speed",
            Self::YawRate => "yaw_rate",
            Self::LoopPaused => "loop_paused",
        }
    }

    /// The fault named `name` ([`Self::as_str`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.as_str() == name)
    }

    const fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for StateFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Stale => "stale state",
            Self::Disconnected => "state source disconnected",
            Self::Transport => "transport error",
            Self::TwoSources => "two state sources",
            Self::FutureStamp => "state stamped in the future",
            Self::NonFinite => "state not finite",
            Self::Jump => "position jump",
            Self::Speed => "implausible speed",
            Self::YawRate => "implausible heading change",
            Self::LoopPaused => "loop paused",
        })
    }
}

impl From<TransportError> for StateFault {
    fn from(e: TransportError) -> Self {
        match e {
            TransportError::Stale => Self::Stale,
            TransportError::Disconnected => Self::Disconnected,
            TransportError::MultipleSources => Self::TwoSources,
            TransportError::Other => Self::Transport,
        }
    }
}

/// Settings of the [`StateMonitor`]. The plausibility bounds left `None` are derived from the
/// vehicle ([`MonitorSettings::limits`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct MonitorSettings {
    /// A stamp ahead of the loop's clock by more than this is a fault, s (default 0.005: the
    /// bridge and the loop share `CLOCK_MONOTONIC`, so only clock mapping errors exceed it).
    pub future_tolerance_s: f64,
    /// Consecutive good new states that clear a fault (default 3).
    pub clear_after_states: u32,
    /// Position allowance on top of what the car can travel, m (default 0.5: ten times the
    /// scatter of a particle filter).
    pub position_slack_m: f64,
    /// Heading-change allowance, rad (default 0.3).
    pub heading_slack_rad: f64,
    /// While the loop brakes on refused states, the car is taken to move at most at its last
    /// trusted speed plus this, m/s (default 1).
    pub speed_slack_mps: f64,
    /// Largest plausible `|v|`, m/s (default `1.5 · speed_max_mps + 1` of the vehicle: 23.5 for
    /// the F1tenth car).
    pub speed_max_mps: Option<f64>,
    /// Largest plausible yaw rate, rad/s (default `speed_max_mps / L`: 71 for the F1tenth car,
    /// the car turning about its rear axle with the front axle at that speed; a spinning car
    /// reaches a third of it, and a heading that flips by π is still refused for state
    /// intervals up to 40 ms).
    pub yaw_rate_max_radps: Option<f64>,
    /// A gap between two ticks longer than this (and than two periods) is a loop pause, s
    /// (default `None`: 0.1, the bridges' command timeout; the car takes its
    /// `[transport] command_timeout_s`).
    pub pause_after_s: Option<f64>,
    /// After a resume, the speed command is at most the reference's speed plus this, m/s
    /// (default 0.5).
    pub catch_up_mps: f64,
    /// How long after a resume that cap holds, s (default 2).
    pub catch_up_s: f64,
}

impl Default for MonitorSettings {
    fn default() -> Self {
        Self {
            future_tolerance_s: 0.005,
            clear_after_states: 3,
            position_slack_m: 0.5,
            heading_slack_rad: 0.3,
            speed_slack_mps: 1.0,
            speed_max_mps: None,
            yaw_rate_max_radps: None,
            pause_after_s: None,
            catch_up_mps: 0.5,
            catch_up_s: 2.0,
        }
    }
}

/// Default of [`MonitorSettings::pause_after_s`], s.
pub const DEFAULT_PAUSE_AFTER_S: f64 = 0.1;

/// The bounds a [`StateMonitor`] judges by, resolved from [`MonitorSettings`] and the vehicle.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MonitorLimits {
    /// A state older than this is stale, s.
    pub stale_after_s: f64,
    /// See [`MonitorSettings::future_tolerance_s`].
    pub future_tolerance_s: f64,
    /// See [`MonitorSettings::clear_after_states`].
    pub clear_after_states: u32,
    /// See [`MonitorSettings::position_slack_m`].
    pub position_slack_m: f64,
    /// See [`MonitorSettings::heading_slack_rad`].
    pub heading_slack_rad: f64,
    /// See [`MonitorSettings::speed_slack_mps`].
    pub speed_slack_mps: f64,
    /// The sharpest turn, `tan δ_max / L`, 1/m.
    pub curvature_max_per_m: f64,
    /// Largest plausible `|v|`, m/s.
    pub speed_max_mps: f64,
    /// Largest plausible yaw rate, rad/s.
    pub yaw_rate_max_radps: f64,
    /// A tick gap beyond this is a pause, s (at least two periods: [`Self::period_s`]).
    pub pause_after_s: f64,
    /// The loop's period, s.
    pub period_s: f64,
    /// See [`MonitorSettings::catch_up_mps`].
    pub catch_up_mps: f64,
    /// See [`MonitorSettings::catch_up_s`].
    pub catch_up_s: f64,
}

/// A monitor setting out of range: the field's name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MonitorSettingsError(pub &'static str);

impl fmt::Display for MonitorSettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "monitor setting `{}` is out of range: {}", self.0, range_of(self.0))
    }
}

impl core::error::Error for MonitorSettingsError {}

impl MonitorSettingsError {
    /// The field's range, in words.
    pub fn range(&self) -> &'static str {
        range_of(self.0)
    }
}

fn range_of(field: &str) -> &'static str {
    match field {
        "clear_after_states" => "1 to 1000 states",
        "stale_after_s" | "period_s" => "finite and > 0",
        "future_tolerance_s" | "pause_after_s" | "catch_up_s" => "finite, 0 to 3600 s",
        _ => "finite, 0 to 1e6 (speed_max_mps, yaw_rate_max_radps: > 0)",
    }
}

impl MonitorSettings {
    /// Check every field's range.
    ///
    /// # Errors
    /// [`MonitorSettingsError`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), MonitorSettingsError> {
        let within = |v: f64, hi: f64| v.is_finite() && (0.0..=hi).contains(&v);
        for (name, v) in [
            ("future_tolerance_s", self.future_tolerance_s),
            ("catch_up_s", self.catch_up_s),
            ("pause_after_s", self.pause_after_s.unwrap_or(DEFAULT_PAUSE_AFTER_S)),
        ] {
            if !within(v, 3600.0) {
                return Err(MonitorSettingsError(name));
            }
        }
        for (name, v) in [
            ("position_slack_m", self.position_slack_m),
            ("heading_slack_rad", self.heading_slack_rad),
            ("speed_slack_mps", self.speed_slack_mps),
            ("catch_up_mps", self.catch_up_mps),
        ] {
            if !within(v, 1e6) {
                return Err(MonitorSettingsError(name));
            }
        }
        for (name, v) in [("speed_max_mps", self.speed_max_mps), ("yaw_rate_max_radps", self.yaw_rate_max_radps)] {
            if v.is_some_and(|v| !(within(v, 1e6) && v > 0.0)) {
                return Err(MonitorSettingsError(name));
            }
        }
        if !(1..=1000).contains(&self.clear_after_states) {
            return Err(MonitorSettingsError("clear_after_states"));
        }
        Ok(())
    }

    /// The bounds for a vehicle with `params`, a loop of period `period_s` and the staleness
    /// limit `stale_after_s` (the defaults of the unset bounds are documented on the fields).
    ///
    /// # Errors
    /// [`MonitorSettingsError`] for a field out of range, or a non-positive period or limit.
    pub fn limits(
        &self,
        params: &Params,
        period_s: f64,
        stale_after_s: f64,
    ) -> Result<MonitorLimits, MonitorSettingsError> {
        self.validate()?;
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(MonitorSettingsError("period_s"));
        }
        if !(stale_after_s.is_finite() && stale_after_s > 0.0) {
            return Err(MonitorSettingsError("stale_after_s"));
        }
        let or_finite = |v: f64, fallback: f64| if v.is_finite() && v > 0.0 { v } else { fallback };
        let speed_max_mps = self.speed_max_mps.unwrap_or(or_finite(1.5 * params.speed_max_mps + 1.0, 23.5));
        Ok(MonitorLimits {
            stale_after_s,
            future_tolerance_s: self.future_tolerance_s,
            clear_after_states: self.clear_after_states,
            position_slack_m: self.position_slack_m,
            heading_slack_rad: self.heading_slack_rad,
            speed_slack_mps: self.speed_slack_mps,
            curvature_max_per_m: or_finite(
                Float::tan(params.steer_max_rad.abs().min(1.5)) / params.wheelbase_m(),
                1.35,
            ),
            speed_max_mps,
            yaw_rate_max_radps: self
                .yaw_rate_max_radps
                .unwrap_or(or_finite(speed_max_mps / params.wheelbase_m(), 71.2)),
            pause_after_s: self.pause_after_s.unwrap_or(DEFAULT_PAUSE_AFTER_S).max(2.0 * period_s),
            period_s,
            catch_up_mps: self.catch_up_mps,
            catch_up_s: self.catch_up_s,
        })
    }
}

/// Episodes and braked ticks of one fault.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FaultCount {
    /// Episodes that this fault started.
    pub episodes: u64,
    /// Ticks refused for this fault (including those waiting for the fault to clear).
    pub ticks: u64,
}

/// What the monitor made of one read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Judgement {
    /// The state to act on, or the fault to brake for: this read's own fault, or, for a good
    /// state that has not yet cleared the fault under way, that fault.
    pub verdict: Result<Measurement, StateFault>,
    /// The state that was read, good or not (`None`: the transport had none).
    pub read: Option<Measurement>,
    /// This state cleared a fault: re-sync before driving on it.
    /// The verdict is still the fault on this tick, so the loop brakes once more and drives
    /// from the next tick on.
    pub resumed: bool,
    /// The state is new (its `seq` advanced and it is not a frozen pose).
    pub new_state: bool,
}

/// Intervals between new states kept for the state-rate median.
const INTERVALS: usize = 64;

/// The state monitor of [`tick`](crate::tick). See the [module docs](self) for its rules.
#[derive(Clone, Debug)]
pub struct StateMonitor {
    limits: MonitorLimits,
    last_seq: Option<u64>,
    last_new_pose: Option<[f64; 3]>,
    /// Loop time the newest new state arrived.
    last_new_at_s: Option<f64>,
    /// Time between the newest new state and the one before it, s.
    last_interval_s: f64,
    /// The last accepted state and the loop time it arrived.
    accepted: Option<(State, f64)>,
    fault: Option<StateFault>,
    good: u32,
    last_now_s: Option<f64>,
    /// The previous judgement was a refusal (the loop braked on it).
    braked_last: bool,
    counts: [FaultCount; StateFault::ALL.len()],
    intervals: [f64; INTERVALS],
    n_intervals: usize,
    catch_up_until_s: f64,
}

impl StateMonitor {
    /// A monitor with `limits`, before the first state.
    pub fn new(limits: MonitorLimits) -> Self {
        Self {
            limits,
            last_seq: None,
            last_new_pose: None,
            last_new_at_s: None,
            last_interval_s: 0.0,
            accepted: None,
            fault: None,
            good: 0,
            last_now_s: None,
            braked_last: false,
            counts: [FaultCount::default(); StateFault::ALL.len()],
            intervals: [0.0; INTERVALS],
            n_intervals: 0,
            catch_up_until_s: f64::NEG_INFINITY,
        }
    }

    /// The bounds it judges by.
    pub fn limits(&self) -> &MonitorLimits {
        &self.limits
    }

    /// The fault under way, if any.
    pub fn fault(&self) -> Option<StateFault> {
        self.fault
    }

    /// Episodes and ticks of `fault` so far.
    pub fn count(&self, fault: StateFault) -> FaultCount {
        self.counts[fault.index()]
    }

    /// The faults seen so far with their counts, in [`StateFault::ALL`] order.
    pub fn counts(&self) -> impl Iterator<Item = (StateFault, FaultCount)> + '_ {
        StateFault::ALL.into_iter().map(|f| (f, self.counts[f.index()])).filter(|(_, c)| c.ticks > 0 || c.episodes > 0)
    }

    /// Intervals between new states seen so far (saturating).
    pub fn intervals_seen(&self) -> usize {
        self.n_intervals
    }

    /// Forget the fault counts (not the fault under way): the car starts counting at its first
    /// state, so its report and its log count the same ticks.
    pub fn clear_counts(&mut self) {
        self.counts = [FaultCount::default(); StateFault::ALL.len()];
    }

    /// Median interval between new states over the last 64, s (`None` before two states).
    pub fn state_interval_median_s(&self) -> Option<f64> {
        let n = self.n_intervals.min(INTERVALS);
        if n == 0 {
            return None;
        }
        let mut v = self.intervals;
        let v = &mut v[..n];
        v.sort_unstable_by(f64::total_cmp);
        Some(v[n / 2])
    }

    /// The speed cap that holds at `now_s`: after a resume, for `catch_up_s`.
    pub fn catch_up_active(&self, now_s: f64) -> bool {
        now_s < self.catch_up_until_s
    }

    /// Start the catch-up window at `now_s` (the car does so when its run starts mid-lap).
    pub fn begin_catch_up(&mut self, now_s: f64) {
        self.catch_up_until_s = now_s + self.limits.catch_up_s;
    }

    /// Judge the read of this tick at loop time `now_s`.
    ///
    /// # Panics
    /// Never.
    pub fn judge(&mut self, read: Result<Measurement, TransportError>, now_s: f64) -> Judgement {
        let j = self.judge_read(read, now_s);
        self.braked_last = j.verdict.is_err();
        j
    }

    fn judge_read(&mut self, read: Result<Measurement, TransportError>, now_s: f64) -> Judgement {
        let gap = self.last_now_s.map(|t| now_s - t);
        self.last_now_s = Some(now_s);
        // A NaN gap (a NaN clock) counts as a pause.
        let paused = gap.is_some_and(|g| g.is_nan() || g > self.limits.pause_after_s);
        let m = match read {
            Ok(m) => m,
            Err(e) => return self.refuse(StateFault::from(e), None, false),
        };
        let is_new = self.observe(&m, now_s);
        let fault = if paused { Some(StateFault::LoopPaused) } else { self.check(&m, now_s) };
        if let Some(f) = fault {
            return self.refuse(f, Some(m), is_new);
        }
        match self.fault {
            // Also the first state of a run when nothing was refused before it.
            None => {
                self.accept(&m, now_s);
                Judgement { verdict: Ok(m), read: Some(m), resumed: false, new_state: is_new }
            }
            Some(f) => {
                self.good += u32::from(is_new);
                self.counts[f.index()].ticks += 1;
                if self.good >= self.limits.clear_after_states {
                    self.fault = None;
                    self.good = 0;
                    self.accept(&m, now_s);
                    self.begin_catch_up(now_s);
                    return Judgement { verdict: Err(f), read: Some(m), resumed: true, new_state: is_new };
                }
                Judgement { verdict: Err(f), read: Some(m), resumed: false, new_state: is_new }
            }
        }
    }

    /// Note `m` as received at `now_s`; true when it is a new state.
    fn observe(&mut self, m: &Measurement, now_s: f64) -> bool {
        let s = &m.state;
        let pose = [s.x_m, s.y_m, s.theta_rad];
        let same_seq = self.last_seq == Some(m.seq);
        let frozen =
            s.v_mps.abs() > 0.1 && self.last_new_pose.is_some_and(|p| p.map(f64::to_bits) == pose.map(f64::to_bits));
        if same_seq || frozen {
            return false;
        }
        // When it arrived: its stamp, when that is not ahead of the loop's clock (the loop only
        // looks once a period, the stamp says when the bridge sent it), else now; never before
        // the previous new state.
        let mut arrived = if m.stamp_s.is_finite() { m.stamp_s.min(now_s) } else { now_s };
        if let Some(t) = self.last_new_at_s {
            arrived = arrived.max(t);
            let dt = arrived - t;
            if dt.is_finite() {
                self.intervals[self.n_intervals % INTERVALS] = dt;
                self.n_intervals = self.n_intervals.saturating_add(1);
                self.last_interval_s = dt;
            }
        }
        self.last_seq = Some(m.seq);
        self.last_new_pose = Some(pose);
        self.last_new_at_s = Some(arrived);
        true
    }

    /// The rule `m` breaks, if any.
    fn check(&self, m: &Measurement, now_s: f64) -> Option<StateFault> {
        let l = &self.limits;
        let s = &m.state;
        if !(s.is_finite() && m.stamp_s.is_finite() && now_s.is_finite()) {
            return Some(StateFault::NonFinite);
        }
        if m.stamp_s - now_s > l.future_tolerance_s {
            return Some(StateFault::FutureStamp);
        }
        let since_new = self.last_new_at_s.map_or(0.0, |t| now_s - t);
        if (now_s - m.stamp_s).max(since_new) > l.stale_after_s {
            return Some(StateFault::Stale);
        }
        if s.v_mps.abs() > l.speed_max_mps {
            return Some(StateFault::Speed);
        }
        let (prev, at) = self.accepted?;
        let dt = (now_s - at).max(0.0);
        // The time since the last accepted state: without new states (quiet), and with refused
        // ones coming in while the loop braked the car.
        let quiet = self.last_interval_s.clamp(0.0, dt);
        let braked = dt - quiet;
        let braked_speed = prev.v_mps.abs() + l.speed_slack_mps;
        let reach = l.position_slack_m + l.speed_max_mps * quiet + braked_speed * braked;
        if !within(Float::hypot(s.x_m - prev.x_m, s.y_m - prev.y_m), reach) {
            return Some(StateFault::Jump);
        }
        let mut turn =
            l.heading_slack_rad + l.yaw_rate_max_radps * quiet + braked_speed * l.curvature_max_per_m * braked;
        if braked > 0.0 {
            turn = turn.min(core::f64::consts::FRAC_PI_2);
        }
        if !within(wrap_pi(s.theta_rad - prev.theta_rad).abs(), turn) {
            return Some(StateFault::YawRate);
        }
        None
    }

    fn accept(&mut self, m: &Measurement, now_s: f64) {
        let at = match (self.accepted, self.last_seq == Some(m.seq)) {
            // The same state again: keep the time it arrived.
            (Some((prev, at)), true) if prev == m.state => at,
            _ => now_s,
        };
        self.accepted = Some((m.state, at));
    }

    fn refuse(&mut self, f: StateFault, read: Option<Measurement>, new_state: bool) -> Judgement {
        // Before the first state, waiting for it (nothing yet, or no bridge yet) is not a fault.
        let waiting = self.accepted.is_none()
            && self.fault.is_none()
            && matches!(f, StateFault::Stale | StateFault::Disconnected);
        if !waiting {
            // A new episode, unless the tick before braked too (the state that cleared a fault
            // still brakes its tick: a fault right after it continues that brake episode).
            if self.fault.is_none() && !self.braked_last {
                self.counts[f.index()].episodes += 1;
            }
            self.fault = Some(self.fault.unwrap_or(f));
            self.counts[f.index()].ticks += 1;
        }
        self.good = 0;
        Judgement { verdict: Err(f), read, resumed: false, new_state }
    }
}

/// `value ≤ limit`, false when either is NaN.
fn within(value: f64, limit: f64) -> bool {
    matches!(value.partial_cmp(&limit), Some(core::cmp::Ordering::Less | core::cmp::Ordering::Equal))
}

/// `a` wrapped into (−π, π].
fn wrap_pi(a: f64) -> f64 {
    let two_pi = 2.0 * core::f64::consts::PI;
    let r = a - two_pi * Float::round(a / two_pi);
    if r.is_nan() { f64::INFINITY } else { r }
}

#[cfg(test)]
mod tests;
