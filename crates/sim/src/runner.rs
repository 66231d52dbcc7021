//! The closed-loop runner: a controller drives a simulated car along a reference for a lap.

use std::time::Instant;

use kfc_core::{Command, Controller, Measurement, Plant, State, TickSettings, TransportError, tick};
use kfc_trajectory::{Track, Trajectory};
use serde::{Deserialize, Serialize};

use crate::SimPlant;
use crate::noise::{Delay, Noise, NoiseSettings};
use kfc_stack::metrics::{self, LapMeter, RunMetrics, SampleErrors, SteerLimit};

pub use kfc_stack::metrics::OPEN_END_TOLERANCE_M;

pub use kfc_stack::Start;

/// Where a run (or a simulated car behind the wire) starts: the reference's point at `t_s` on its
/// heading, at its speed ([`Start::Flying`]) or standing ([`Start::Rest`]).
pub fn start_state(reference: &Trajectory, start: Start, t_s: f64) -> State {
    let first = reference.sample(t_s);
    let v_mps = match start {
        Start::Flying => first.speed_mps(),
        Start::Rest => 0.0,
    };
    State { x_m: first.x_m, y_m: first.y_m, theta_rad: first.heading_rad(), v_mps }
}

/// Settings of a closed-loop run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunSettings {
    /// Control rate, Hz (default 100).
    pub rate_hz: f64,
    /// Plant integration substeps per control period (default 10: 1 ms at 100 Hz).
    pub substeps: u32,
    /// Flying start or from rest (default flying).
    pub start: Start,
    /// Measurement noise (default none).
    pub noise: NoiseSettings,
    /// Actuator delay, whole control periods (default 0).
    pub delay_steps: u32,
    /// Laps to drive (default 1).
    pub laps: u32,
    /// The run stops, not completed, after this many reference lap times plus 5 s (default 2).
    pub timeout_laps: f64,
    /// The run stops, aborted, when the car is further than this from the reference path, m
    /// (default 5).
    pub abort_distance_m: f64,
    /// Seed of the measurement noise (default 0).
    pub seed: u64,
    /// Keep the per-step trace (default false: metrics only).
    pub record_trace: bool,
    /// The shared tick's staleness limit and state monitor (bounds from the plant's vehicle).
    pub tick: TickSettings,
}

impl Default for RunSettings {
    fn default() -> Self {
        Self {
            rate_hz: 100.0,
            substeps: 10,
            start: Start::Flying,
            noise: NoiseSettings::NONE,
            delay_steps: 0,
            laps: 1,
            timeout_laps: 2.0,
            abort_distance_m: 5.0,
            seed: 0,
            record_trace: false,
            tick: TickSettings::default(),
        }
    }
}

/// A run setting out of range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The named setting must be finite and > 0.
    #[error("run setting `{0}` must be finite and > 0")]
    NotPositive(&'static str),
    /// A setting outside its documented range.
    #[error("run setting `{field}` = {value:?} is out of range: {range}")]
    OutOfRange {
        /// The setting.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The range and its reason.
        range: &'static str,
    },
    /// A setting of the state monitor (`[run.tick.monitor]`) out of range.
    #[error("run setting `tick.monitor.{field}` is out of range: {range}")]
    Monitor {
        /// The monitor's field.
        field: &'static str,
        /// Its range.
        range: &'static str,
    },
    /// The run would take more control steps than a simulation holds.
    #[error(
        "the run would take {steps} control steps ({timeout_s:.0} s of timeout at the control rate), more than {MAX_STEPS}: lower timeout_laps, laps or rate_hz, or give a faster reference"
    )]
    TooLong {
        /// Steps the timeout allows.
        steps: f64,
        /// The timeout, s.
        timeout_s: f64,
    },
}

/// The most control steps a run may take: 10⁸, 11.6 days at 100 Hz (its per-step records then
/// hold 2.4 GB).
pub const MAX_STEPS: usize = 100_000_000;

impl RunSettings {
    /// Check every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`RunError`] naming the field.
    pub fn validate(&self) -> Result<(), RunError> {
        for (name, v) in [
            ("rate_hz", self.rate_hz),
            ("substeps", f64::from(self.substeps)),
            ("laps", f64::from(self.laps)),
            ("timeout_laps", self.timeout_laps),
            ("abort_distance_m", self.abort_distance_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(RunError::NotPositive(name));
            }
        }
        for (field, value, lo, hi, range) in [
            ("rate_hz", self.rate_hz, 1.0, 10_000.0, "1 to 10000 Hz"),
            ("substeps", f64::from(self.substeps), 1.0, 10_000.0, "1 to 10000 plant steps per control period"),
            ("laps", f64::from(self.laps), 1.0, 1000.0, "1 to 1000"),
            ("timeout_laps", self.timeout_laps, 1e-3, 100.0, "1e-3 to 100 reference lap times"),
            ("abort_distance_m", self.abort_distance_m, 1e-3, 1e4, "1 mm to 10 km"),
            ("delay_steps", f64::from(self.delay_steps), 0.0, 1000.0, "0 to 1000 control periods"),
        ] {
            if !(lo..=hi).contains(&value) {
                return Err(RunError::OutOfRange { field, value, range });
            }
        }
        // Standard deviations, at most what still leaves a localisation to speak of.
        for (name, v, hi, range) in [
            ("noise.position_m", self.noise.position_m, 10.0, "0 to 10 m (0: no noise of this kind)"),
            (
                "noise.heading_rad",
                self.noise.heading_rad,
                std::f64::consts::PI,
                "0 to pi rad (0: no noise of this kind)",
            ),
            ("noise.speed_mps", self.noise.speed_mps, 10.0, "0 to 10 m/s (0: no noise of this kind)"),
            ("noise.bias_position_m", self.noise.bias_position_m, 10.0, "0 to 10 m (0: no bias)"),
        ] {
            if !(v.is_finite() && (0.0..=hi).contains(&v)) {
                return Err(RunError::OutOfRange { field: name, value: v, range });
            }
        }
        let tau = self.noise.bias_time_constant_s;
        if self.noise.bias_position_m > 0.0 && !(tau.is_finite() && tau <= 3600.0) {
            return Err(RunError::OutOfRange {
                field: "noise.bias_time_constant_s",
                value: tau,
                range: "(0, 3600] s when there is a bias",
            });
        }
        if !(self.tick.stale_after_s.is_finite() && (1e-4..=60.0).contains(&self.tick.stale_after_s)) {
            return Err(RunError::OutOfRange {
                field: "tick.stale_after_s",
                value: self.tick.stale_after_s,
                range: "0.1 ms to 60 s",
            });
        }
        if let Err(e) = self.tick.monitor.validate() {
            return Err(RunError::Monitor { field: e.0, range: e.range() });
        }
        let tau = self.noise.bias_time_constant_s;
        if self.noise.bias_position_m > 0.0 && !(tau.is_finite() && tau > 0.0) {
            return Err(RunError::NotPositive("noise.bias_time_constant_s"));
        }
        Ok(())
    }
}

impl Trace {
    /// One control step: the true state, the reference sample, the command, the plant's
    /// steering, the sample's errors, the command's steering rate (rad/s) and the controller's
    /// compute time.
    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        t: f64,
        truth: &State,
        r: &kfc_core::FlatSample,
        command: &Command,
        steer_rad: f64,
        errors: &SampleErrors,
        steer_rate_radps: f64,
        step_ns: u64,
    ) {
        self.t_s.push(t);
        self.x_m.push(truth.x_m);
        self.y_m.push(truth.y_m);
        self.theta_rad.push(truth.theta_rad);
        self.v_mps.push(truth.v_mps);
        self.ref_x_m.push(r.x_m);
        self.ref_y_m.push(r.y_m);
        self.ref_v_mps.push(r.speed_mps());
        self.cmd_speed_mps.push(command.speed_mps);
        self.cmd_steer_rad.push(command.steer_rad);
        self.steer_rad.push(steer_rad);
        self.err_t_m.push(errors.e_t_m);
        self.err_p_m.push(errors.e_p_m);
        self.err_c_m.push(errors.e_c_m);
        self.step_ns.push(step_ns);
        self.err_along_m.push(errors.e_along_m);
        self.err_cross_m.push(errors.e_cross_m);
        self.cmd_steer_rate_radps.push(steer_rate_radps);
    }
}

/// Per-step record of a run, for plots and logs (column vectors of equal length).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Trace {
    /// Time, s.
    pub t_s: Vec<f64>,
    /// True rear-axle x, m.
    pub x_m: Vec<f64>,
    /// True rear-axle y, m.
    pub y_m: Vec<f64>,
    /// True heading, rad.
    pub theta_rad: Vec<f64>,
    /// True speed, m/s.
    pub v_mps: Vec<f64>,
    /// Reference x at the same time, m.
    pub ref_x_m: Vec<f64>,
    /// Reference y at the same time, m.
    pub ref_y_m: Vec<f64>,
    /// Reference speed, m/s.
    pub ref_v_mps: Vec<f64>,
    /// Commanded speed, m/s.
    pub cmd_speed_mps: Vec<f64>,
    /// Commanded steering angle, rad.
    pub cmd_steer_rad: Vec<f64>,
    /// Actual steering angle, rad.
    pub steer_rad: Vec<f64>,
    /// Distance to the reference at the same time, m.
    pub err_t_m: Vec<f64>,
    /// Distance to the reference path, m.
    pub err_p_m: Vec<f64>,
    /// Distance to the centre line, m.
    pub err_c_m: Vec<f64>,
    /// Compute time of the step, ns.
    pub step_ns: Vec<u64>,
    /// The time error along the reference's tangent (positive: the car ahead), m.
    pub err_along_m: Vec<f64>,
    /// The time error along the reference's normal (positive: the car to its left), m.
    pub err_cross_m: Vec<f64>,
    /// The steering command's rate `Δδ_cmd / Δt` (0 at the first step), rad/s.
    pub cmd_steer_rate_radps: Vec<f64>,
}

/// Metrics of a run, and its trace when asked for.
#[derive(Clone, Debug, Default, Serialize)]
pub struct RunResult {
    /// The paper's metrics.
    pub metrics: RunMetrics,
    /// Per-step record (`None` unless `record_trace`).
    pub trace: Option<Trace>,
    /// Compute time of every control step, ns (always kept: the timing statistics pool them).
    pub step_ns: Vec<u64>,
}

/// The simulated car as the shared tick sees it: one noisy measurement in, one command out.
struct SimLink {
    measurement: Measurement,
    command: Option<Command>,
}

impl Plant for SimLink {
    fn read_state(&mut self) -> Result<Measurement, TransportError> {
        Ok(self.measurement)
    }
    fn write_command(&mut self, command: &Command) -> Result<(), TransportError> {
        self.command = Some(*command);
        Ok(())
    }
}

/// Run `controller` on `plant` along `reference` over `track` (whose centre line gives ε and
/// whose widths tell when the car left the track).
///
/// Each control period: the plant's true rear-axle state plus noise is the measurement; the
/// shared [`kfc_core::tick`] steps the controller; the command, after the actuator delay, drives
/// the plant for `substeps` integration steps. The run ends when the car has covered `laps`
/// laps of the reference path (completed), after the timeout, or when it is further than the
/// abort distance from the path.
///
/// # Errors
/// [`RunError`] for invalid settings.
pub fn run(
    controller: &mut dyn Controller,
    plant: &mut dyn SimPlant,
    reference: &Trajectory,
    track: &Track,
    settings: &RunSettings,
) -> Result<RunResult, RunError> {
    settings.validate()?;
    let centre = track.spline();
    let dt = 1.0 / settings.rate_hz;
    let sub_dt = dt / f64::from(settings.substeps);
    let start = start_state(reference, settings.start, 0.0);
    plant.reset(&start);
    controller.reset(0.0, &start);
    let mut monitor = settings
        .tick
        .monitor_for(&plant.vehicle(), dt)
        .map_err(|e| RunError::Monitor { field: e.0, range: e.range() })?;
    let mut noise = Noise::new(settings.noise, dt, settings.seed);
    let mut delay = Delay::new(settings.delay_steps as usize, Command::brake(0.0));
    let mut sampler = reference.sampler();
    let mut cursor = reference.cursor();
    // The steering limit of the vehicle the controllers are built for (the plant's: one vehicle
    // gives both).
    let steer_limit = SteerLimit { period_s: dt, rate_max_radps: plant.vehicle().steer_rate_max_radps };
    let mut meter = LapMeter::new(track, &centre, reference.path(), settings.laps, [start.x_m, start.y_m], 0.0)
        .with_steering(steer_limit);
    let laps = if reference.is_closed() { f64::from(settings.laps) } else { 1.0 };
    let timeout_s = settings.timeout_laps * reference.lap_time_s() * laps + 5.0;
    let steps = (timeout_s * settings.rate_hz).ceil();
    if steps.is_nan() || steps > MAX_STEPS as f64 {
        return Err(RunError::TooLong { steps, timeout_s });
    }
    let max_steps = steps as usize;

    let mut trace = settings.record_trace.then(Trace::default);
    // Room for a lap at the reference's pace; a late car grows it.
    let expected = max_steps.min((reference.lap_time_s() * laps * settings.rate_hz) as usize + 1).min(1 << 22);
    let mut step_ns = Vec::with_capacity(expected);
    let mut last_steer = 0.0;
    for k in 0..max_steps {
        let t = k as f64 * dt;
        let truth = plant.state();
        let mut link = SimLink {
            measurement: Measurement { state: noise.apply(&truth), stamp_s: t, seq: k as u64 },
            command: None,
        };
        let started = Instant::now();
        let outcome = tick(controller, &mut link, &mut sampler, &mut monitor, t, t, last_steer);
        let elapsed = started.elapsed().as_nanos() as u64;
        let command = link.command.unwrap_or(outcome.output.command);
        last_steer = command.steer_rad;

        let r = reference.sample_with(&mut cursor, t);
        let errors = meter.record(t, [truth.x_m, truth.y_m], [r.x_m, r.y_m]);
        meter.count(&outcome.output.status, outcome.brake.is_some());
        let steer_rate = meter.steer_command(command.steer_rad);
        step_ns.push(elapsed);
        if let Some(tr) = trace.as_mut() {
            tr.push(t, &truth, &r, &command, plant.steer_rad(), &errors, steer_rate, elapsed);
        }
        if meter.finished() {
            break;
        }
        if errors.e_p_m > settings.abort_distance_m || !truth.is_finite() {
            meter.abort();
            break;
        }
        let applied = delay.push(command);
        for _ in 0..settings.substeps {
            plant.advance(&applied, sub_dt);
        }
    }
    let mut m = meter.metrics();
    (m.step_us_median, m.step_us_p99, m.step_us_max) = metrics::step_stats_us(&step_ns);
    Ok(RunResult { metrics: m, trace, step_ns })
}
