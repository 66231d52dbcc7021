//! `kfc-car`: the control loop on the car, and the Table V CPU measurement.
//!
//! `kfc-car run --config car.toml` runs the loop at `[controller] rate_hz` on absolute
//! deadlines: each tick reads the newest state from the bridge, checks its age, steps the
//! controller (the shared `kfc_core::tick`) and publishes the command. Stale or non-finite state
//! brakes (and says so on stderr); fresh state resumes, with the reference re-synchronised to
//! where the car is. The first state starts the reference at the point nearest the car, so a
//! restarted loop picks the lap up where the car stands. SIGINT/SIGTERM: brake, finish the log,
//! print the report, exit 0.
//!
//! The loop is a [`Loop`]: [`Loop::new`] (open the log and the link, apply `[realtime]`),
//! [`Loop::tick`] once per deadline, [`Loop::finish`] (brake for a few periods, logged, close
//! the log, the report). Its statistics live in constant memory (histograms, a capped list of
//! brake episodes), so a day-long run stays the size it started at.
//!
//! A log write error (a full disk) is reported on stderr at once with the file and the OS's
//! reason; the log stops, the loop goes on, the report says so (`log_write_errors`,
//! `log_error`) and is written as always. The exit code stays 0 for a log error: it is the
//! run's outcome that decides it.
//!
//! `kfc-car bench-cpu --config car.toml --seconds 20` runs the loop against `kfc-bridge-sim`
//! for each controller and prints process CPU (% of one core) and peak RSS side by side.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand};

mod bench;
use kfc_car::clock::{Pacer, Wake, monotonic_ns, process_cpu_ns};
use kfc_car::config::{CarConfig, check_run_seconds};
use kfc_car::realtime::{self, RealtimeReport};
use kfc_car::reference;
use kfc_car::report::{Episodes, Report};
use kfc_car::transport::{CarLink, LinkStats, Services};
use kfc_core::{BrakeReason, Command, Controller, FlatSample, Output, Plant, StateMonitor, Status, TickOutcome, tick};
use kfc_stack::ControllerKind;
use kfc_stack::log::{LogHeader, Recorder, StateRecord, TickRecord, TimingRecord};
use kfc_stack::metrics::{LapMeter, LatencyHistogram, SteerLimit};
use kfc_trajectory::{Kind, PeriodicSpline, Sampler, Track, Trajectory};

/// The KFC control loop over iceoryx2 shared memory.
#[derive(Parser)]
#[command(name = "kfc-car", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the control loop.
    Run(RunArgs),
    /// Table V: run the loop against kfc-bridge-sim for each controller, report CPU and RSS.
    BenchCpu(bench::BenchArgs),
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// The TOML configuration (all sections optional).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override `[controller] kind`.
    #[arg(long)]
    controller: Option<ControllerKind>,
    /// Override `[transport] prefix`.
    #[arg(long)]
    prefix: Option<String>,
    /// Override `[trajectory] laps` (0: until stopped).
    #[arg(long)]
    laps: Option<u32>,
    /// Override `[log] path`.
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// No log, whatever the config says.
    #[arg(long)]
    no_log: bool,
    /// Stop after this many seconds of running (after the first state).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Give up when no state arrives within this many seconds of the start (default: wait).
    #[arg(long, value_name = "S")]
    wait_first_state: Option<f64>,
    /// Write the final report as JSON to this file (`-`: stdout).
    #[arg(long, value_name = "FILE")]
    report_json: Option<PathBuf>,
}

/// Brake commands sent after the loop ends (one per period), so the bridge sees one even if a
/// few are lost; each is logged.
const STOP_BRAKE_TICKS: u64 = 5;

fn main() -> ExitCode {
    limit_heap_growth();
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Run(args) => run(&args),
        Cmd::BenchCpu(args) => bench::bench(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kfc-car: error: {e}");
            ExitCode::FAILURE
        }
    }
}

pub(crate) type Res<T> = Result<T, Box<dyn std::error::Error>>;

/// Allocations of 128 KiB and more (a compressed log's zstd context, made anew for each file
/// part) from `mmap`, returned to the OS when freed: otherwise glibc serves them from the heap
/// after the first is freed and keeps the pages, and a zstd log's RSS steps up for minutes
/// (measured: +1.3 MiB over 4 minutes without it, +64 KiB with it, `scripts/soak 300 kfc zstd`).
#[allow(unsafe_code)]
fn limit_heap_growth() {
    // SAFETY: mallopt only sets an allocator parameter; it is called before any thread starts.
    let _ = unsafe { libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024) };
}

fn load(args: &RunArgs) -> Res<CarConfig> {
    check_run_seconds("--duration", args.duration)?;
    check_run_seconds("--wait-first-state", args.wait_first_state)?;
    let mut c = CarConfig::load(args.config.as_deref())?;
    if let Some(k) = args.controller {
        c.controller.kind = k;
    }
    if let Some(p) = &args.prefix {
        c.transport.prefix.clone_from(p);
    }
    if let Some(l) = args.laps {
        c.trajectory.laps = l;
    }
    if let Some(l) = &args.log {
        c.log.path = Some(l.clone());
    }
    if args.no_log {
        c.log.path = None;
    }
    c.validate()?;
    Ok(c)
}

/// Peak resident set size of this process (`VmHWM` of /proc/self/status), KiB.
fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

fn run(args: &RunArgs) -> Res<()> {
    let config = load(args)?;
    let (track, traj) = config.trajectory()?;
    let centre = track.spline();
    let mut lp = Loop::new(args, &config, &track, &centre, &traj)?;
    loop {
        let Some(wake) = lp.pacer.wait(|| lp.link.services().termination_requested()) else {
            lp.report.stopped_by_signal = true;
            eprintln!("kfc-car: SIGINT/SIGTERM: braking, finishing the log");
            break;
        };
        let flow = if lp.meter.is_some() { lp.tick(wake) } else { lp.wait_first_state(wake)? };
        lp.pacer.end_tick();
        if flow == Flow::Stop {
            break;
        }
    }
    let report = lp.finish();
    report.print();
    if let Some(path) = &args.report_json {
        let json = serde_json::to_string_pretty(&report)?;
        if path == Path::new("-") {
            println!("{json}");
        } else {
            std::fs::write(path, json + "\n").map_err(|e| format!("--report-json {}: {e}", path.display()))?;
        }
    }
    Ok(())
}

/// Whether the loop goes on after a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Flow {
    Continue,
    Stop,
}

/// The control loop: its link, controller, pacing, log and running statistics.
struct Loop<'a> {
    args: &'a RunArgs,
    traj: &'a Trajectory,
    track: &'a Track,
    centre: &'a PeriodicSpline,
    laps: u32,
    controller: Box<dyn Controller + Send>,
    link: CarLink,
    sampler: Sampler<'a>,
    pacer: Pacer,
    recorder: Option<Recorder>,
    log_fault_reported: bool,
    log_errors_said: u64,
    log_resumes_said: u64,
    /// Judges every state before the controller may act on it (inside the shared tick).
    monitor: StateMonitor,
    stale_after_s: f64,
    state_rate_warned: bool,
    use_sender_stamp: bool,
    dt: f64,
    /// The controllers' steering rate limit, rad/s (the meter's steering metrics).
    steer_rate_max_radps: f64,
    max_ticks: Option<u64>,
    started_wait: Instant,
    /// The run's metrics, judged as the simulator and `kfc log summary` judge them (from the
    /// first state on).
    meter: Option<LapMeter<'a>>,
    t_ref: f64,
    tick_no: u64,
    last_index: Option<u64>,
    last_steer: f64,
    braking_since: Option<u64>,
    episodes: Episodes,
    step_ns: LatencyHistogram,
    wake_late_ns: LatencyHistogram,
    /// Deadline misses before the first state (not the run's).
    misses0: u64,
    cpu0: u64,
    wall0: u64,
    report: Report,
}

/// Where the log goes, and the earlier run's log it keeps when the name was taken.
fn say_log(path: &std::path::Path, asked: &std::path::Path) {
    if path == asked {
        eprintln!("kfc-car: log: {}", path.display());
    } else {
        eprintln!(
            "kfc-car: log: {} (a log of an earlier run is at {}: it is kept, never overwritten)",
            path.display(),
            asked.display()
        );
    }
}

/// The start lines: what runs on which reference, over which services, and how states are judged.
fn say_start(config: &CarConfig, track: &Track, traj: &Trajectory, monitor: &StateMonitor) {
    eprintln!(
        "kfc-car: {} on {} ({} {} m/s, lap {:.2} s), {} Hz, services {}/state and {}/command; waiting for state",
        config.controller.kind,
        track.name,
        config.trajectory.reference.kind,
        config.trajectory.reference.speed_mps,
        traj.lap_time_s(),
        config.controller.rate_hz,
        config.transport.prefix,
        config.transport.prefix
    );
    if let Some(limit) = traj.limit() {
        eprintln!("kfc-car: feasible reference planned with {limit}");
    }
    let l = monitor.limits();
    eprintln!(
        "kfc-car: state monitor: stale after {:.0} ms, |v| <= {:.1} m/s, yaw rate <= {:.1} rad/s, jump slack \
         {:.2} m, loop pause after {:.0} ms, {} good states to clear a fault",
        l.stale_after_s * 1e3,
        l.speed_max_mps,
        l.yaw_rate_max_radps,
        l.position_slack_m,
        l.pause_after_s * 1e3,
        l.clear_after_states
    );
}

impl<'a> Loop<'a> {
    /// Set up: the controller, the link, the log (its logger thread starts before `[realtime]`
    /// so it keeps the normal scheduler), then `[realtime]` for this thread.
    fn new(
        args: &'a RunArgs,
        config: &'a CarConfig,
        track: &'a Track,
        centre: &'a PeriodicSpline,
        traj: &'a Trajectory,
    ) -> Res<Self> {
        let stack = &config.stack;
        let kind = config.controller.kind;
        // The wall clock judges nmpc-fallback's budget here: on the car a late command is late.
        let controller: Box<dyn Controller + Send> = stack.controller_on_clock(kind)?;
        let period_ns = (1e9 / config.controller.rate_hz).round() as u64;
        let monitor =
            config.tick_settings().monitor_for(&config.stack.vehicle.controller_params(), period_ns as f64 * 1e-9)?;
        // Every refusal comes before the log is created, so a refused start writes nothing:
        // another loop on the prefix (the link), then `[realtime] required`, tried on a probe
        // thread first.
        let services = Services::open(&config.transport.prefix, "kfc-car")?;
        let stale_after_s = config.controller.stale_after_s;
        let use_sender_stamp = config.transport.use_sender_stamp;
        let link = services.car_link(stale_after_s, use_sender_stamp)?;
        realtime::probe(&config.realtime)?;
        // The logger thread starts before `[realtime]` applies, so it keeps the normal scheduler.
        let recorder = match &config.log.path {
            Some(path) => Some(open_log(path, config, track, traj)?),
            None => None,
        };
        if let (Some(rec), Some(asked)) = (&recorder, &config.log.path) {
            say_log(rec.path(), asked);
        }
        let realtime = realtime::apply(&config.realtime)?;
        report_realtime(&realtime);
        say_start(config, track, traj, &monitor);
        Ok(Self {
            args,
            traj,
            track,
            centre,
            laps: config.trajectory.laps,
            controller,
            link,
            sampler: traj.sampler(),
            pacer: Pacer::new(period_ns),
            recorder,
            log_fault_reported: false,
            log_errors_said: 0,
            log_resumes_said: 0,
            monitor,
            stale_after_s,
            state_rate_warned: false,
            use_sender_stamp,
            dt: period_ns as f64 * 1e-9,
            steer_rate_max_radps: config.stack.vehicle.controller_params().steer_rate_max_radps,
            max_ticks: args.duration.map(|d| (d * config.controller.rate_hz).ceil() as u64),
            started_wait: Instant::now(),
            meter: None,
            t_ref: 0.0,
            tick_no: 0,
            last_index: None,
            last_steer: 0.0,
            braking_since: None,
            episodes: Episodes::default(),
            step_ns: LatencyHistogram::new(),
            wake_late_ns: LatencyHistogram::new(),
            misses0: 0,
            cpu0: 0,
            wall0: 0,
            report: Report {
                controller: kind.as_str().into(),
                track: track.name.clone(),
                rate_hz: config.controller.rate_hz,
                reference_limit: traj.limit().map(|l| l.to_string()),
                realtime,
                ..Report::default()
            },
        })
    }

    /// Before the first fresh state: hold the car. The first one starts the run at the
    /// reference point nearest the car (tick 0 is the next deadline).
    fn wait_first_state(&mut self, wake: Wake) -> Res<Flow> {
        let begin = monotonic_ns();
        let now_s = begin as f64 * 1e-9;
        let judged = self.monitor.judge(self.link.read_state(), now_s);
        // A state the monitor accepts, or one that cleared a fault refused before it.
        let first = match judged.verdict {
            Ok(m) => Some(m),
            Err(_) if judged.resumed => judged.read,
            Err(_) => None,
        };
        if let (Err(fault), None) = (judged.verdict, first)
            && judged.read.is_some()
            && self.monitor.count(fault).ticks == 1
        {
            eprintln!("kfc-car: state refused while waiting for the first one: {fault}");
        }
        let Some(m) = first else {
            let _ = self.link.write_command(&Command::brake(0.0));
            if let Some(limit) = self.args.wait_first_state
                && self.started_wait.elapsed().as_secs_f64() > limit
            {
                return Err(format!("no state within {limit} s").into());
            }
            return Ok(Flow::Continue);
        };
        let p = [m.state.x_m, m.state.y_m];
        self.t_ref = reference::nearest_time(self.traj, p);
        self.report.start_t_ref_s = self.t_ref;
        self.controller.reset(self.t_ref, &m.state);
        let steer = SteerLimit { period_s: self.dt, rate_max_radps: self.steer_rate_max_radps };
        self.meter =
            Some(LapMeter::new(self.track, self.centre, self.traj.path(), self.laps, p, 0.0).with_steering(steer));
        self.last_index = Some(wake.index);
        self.cpu0 = process_cpu_ns();
        self.wall0 = begin;
        self.misses0 = self.pacer.misses();
        // The run's fault counts start here, as its log does.
        self.monitor.clear_counts();
        eprintln!(
            "kfc-car: first state (seq {}): running from t_ref = {:.2} s, the point nearest the car",
            m.seq, self.t_ref
        );
        Ok(Flow::Continue)
    }

    /// One control tick: advance the reference, read, step, write (the shared `kfc_core::tick`),
    /// then the bookkeeping: brake episodes, lap progress, statistics, the log.
    fn tick(&mut self, wake: Wake) -> Flow {
        let begin = monotonic_ns();
        // Reference time advances with the deadlines while driving, freezes while braking.
        let elapsed_periods = self.last_index.map_or(0, |l| wake.index.saturating_sub(l));
        self.last_index = Some(wake.index);
        if self.braking_since.is_none() && self.tick_no > 0 {
            self.t_ref += elapsed_periods as f64 * self.dt;
        }
        let now_s = begin as f64 * 1e-9;
        let outcome = tick(
            self.controller.as_mut(),
            &mut self.link,
            &mut self.sampler,
            &mut self.monitor,
            now_s,
            self.t_ref,
            self.last_steer,
        );
        let end = monotonic_ns();
        self.last_steer = outcome.output.command.steer_rad;
        // Metrics and lap progress take only the states the monitor accepted.
        let fresh_state = outcome.measurement.filter(|_| outcome.accepted);
        self.brake_transitions(&outcome, begin);
        self.report.speed_capped_ticks += u64::from(outcome.speed_capped);
        self.warn_state_rate();
        // Where the reference is on this tick, once, for the metrics and the log.
        let reference = self.traj.sample(self.t_ref);
        let finished = fresh_state.is_some_and(|m| {
            self.lap_progress([m.state.x_m, m.state.y_m], &reference, begin, &outcome.output, outcome.brake)
        });
        self.report.brake_ticks += u64::from(outcome.brake.is_some());
        self.step_ns.record(end.saturating_sub(begin));
        self.wake_late_ns.record(wake.late_ns);
        self.record(&outcome, reference, wake, end.saturating_sub(begin), false);
        self.tick_no += 1;
        if finished {
            eprintln!("kfc-car: lap(s) done in {:.2} s: braking", self.report.lap_time_s.unwrap_or(0.0));
            return Flow::Stop;
        }
        if self.max_ticks.is_some_and(|m| self.tick_no >= m) {
            return Flow::Stop;
        }
        Flow::Continue
    }

    /// Say once, after the first 20 new states, when the state stream is so slow that its median
    /// interval is within 20 % of `stale_after_s` (every late state then brakes).
    fn warn_state_rate(&mut self) {
        if self.state_rate_warned || self.monitor.intervals_seen() < 20 {
            return;
        }
        self.state_rate_warned = true;
        if let Some(w) = self.state_rate_warning() {
            eprintln!("kfc-car: WARNING: {w}");
            self.report.state_rate_warning = Some(w);
        }
    }

    /// The state-rate warning, when the median interval between new states is within 20 % of
    /// `stale_after_s`.
    fn state_rate_warning(&self) -> Option<String> {
        let median = self.monitor.state_interval_median_s()?;
        (median >= 0.8 * self.stale_after_s).then(|| {
            format!(
                "state rate: new states arrive every {:.1} ms (median), within 20 % of [controller] stale_after_s = \
                 {:.0} ms: late states will brake the car; raise stale_after_s or the bridge's state rate",
                median * 1e3,
                self.stale_after_s * 1e3
            )
        })
    }

    /// A brake episode starts or ends. When a state clears a fault (the monitor's resume), the
    /// reference re-synchronises to the car and the controller restarts from it; the loop drives
    /// again from the next tick.
    fn brake_transitions(&mut self, outcome: &TickOutcome, begin: u64) {
        if outcome.resumed
            && let Some(m) = outcome.measurement
        {
            self.t_ref = reference::resync(self.traj, [m.state.x_m, m.state.y_m], self.t_ref);
            self.controller.reset(self.t_ref, &m.state);
            self.report.resumes += 1;
            let ms = self.braking_since.map_or(0.0, |since| begin.saturating_sub(since) as f64 * 1e-6);
            eprintln!(
                "kfc-car: state trusted again after {ms:.0} ms ({} good states): resuming at t_ref = {:.2} s",
                self.monitor.limits().clear_after_states,
                self.t_ref
            );
        }
        match (outcome.brake, self.braking_since) {
            (Some(reason), None) => {
                self.braking_since = Some(begin);
                // Age of the newest state, from its stamp (or its arrival without sender stamps).
                let newest_ns = if self.use_sender_stamp {
                    self.link.last_message().map(|m| m.stamp_ns)
                } else {
                    Some(self.link.last_rx_ns()).filter(|&t| t > 0)
                };
                let detect_ms = newest_ns.map(|t| begin.saturating_sub(t) as f64 * 1e-6);
                let age = detect_ms.map_or("no state yet".to_string(), |a| format!("newest state {a:.1} ms old"));
                eprintln!("kfc-car: BRAKE: {reason} ({age})");
                self.episodes.start(reason, detect_ms);
            }
            (None, Some(since)) => {
                self.braking_since = None;
                let ms = begin.saturating_sub(since) as f64 * 1e-6;
                self.episodes.end(ms);
                eprintln!("kfc-car: driving again after {ms:.0} ms of braking");
            }
            _ => {}
        }
    }

    /// The car at `p` on this tick, judged against where the reference is now (rmse_t), its
    /// path (rmse_p) and the centre line (ε); true when the lap(s) are done (the lap time is
    /// interpolated between the two ticks around the goal).
    fn lap_progress(
        &mut self,
        p: [f64; 2],
        r: &FlatSample,
        begin: u64,
        output: &Output,
        brake: Option<BrakeReason>,
    ) -> bool {
        let Some(meter) = self.meter.as_mut() else { return false };
        let run_t = begin.saturating_sub(self.wall0) as f64 * 1e-9;
        meter.record(run_t, p, [r.x_m, r.y_m]);
        meter.count(&output.status, brake.is_some());
        meter.steer_command(output.command.steer_rad);
        if meter.finished() {
            self.report.lap_completed = true;
            self.report.lap_time_s = meter.metrics().lap_time_s;
        }
        meter.finished()
    }

    /// Hand the tick to the recorder (never blocks), and report a log fault once, at once.
    fn record(&mut self, outcome: &TickOutcome, reference: FlatSample, wake: Wake, step_ns: u64, stopping: bool) {
        let Some(rec) = self.recorder.as_ref() else { return };
        let msg = self.link.last_message();
        // The state as it came, accepted or not (a refused one is kept for the post-mortem; the
        // log's readers take only accepted ones).
        let state = msg.filter(|_| outcome.measurement.is_some()).map(|s| StateRecord {
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            x_m: s.x_m,
            y_m: s.y_m,
            theta_rad: s.theta_rad,
            v_mps: s.v_mps,
            yaw_rate_radps: msg.and_then(|s| s.yaw_rate()),
            steer_rad: msg.and_then(|s| s.steer()),
        });
        rec.record(&TickRecord {
            tick: self.tick_no,
            t_ref_s: self.t_ref,
            state,
            reference,
            output: outcome.output,
            brake: outcome.brake,
            state_accepted: outcome.accepted,
            stopping,
            timing: TimingRecord {
                deadline_ns: wake.deadline_ns,
                wake_late_ns: wake.late_ns,
                step_ns,
                deadline_misses: self.pacer.misses().saturating_sub(self.misses0),
            },
        });
        // Log faults and recoveries, each said once, at once (two atomic loads a tick).
        let (errors, resumes) = (rec.write_errors(), rec.resumes());
        if errors > self.log_errors_said {
            self.log_errors_said = errors;
            if !self.log_fault_reported {
                self.log_fault_reported = true;
                let reason = rec.first_error().unwrap_or_else(|| "unknown error".into());
                eprintln!(
                    "kfc-car: LOG ERROR: {reason}: logging paused, retried in a new part every {} ms (a device or \
                     FIFO: stopped); the loop goes on",
                    kfc_stack::log::RETRY_INTERVAL.as_millis()
                );
            } else {
                eprintln!("kfc-car: LOG ERROR again ({errors} so far): logging paused, retrying");
            }
        }
        if resumes > self.log_resumes_said {
            self.log_resumes_said = resumes;
            eprintln!("kfc-car: log: writing again after the error ({} ticks written so far)", rec.written());
        }
    }

    /// Brake for [`STOP_BRAKE_TICKS`] periods (each on its deadline and logged), close the log,
    /// and fill in the report.
    fn finish(mut self) -> Report {
        // The run's counts, before the stop brakes (which are not run ticks).
        let misses_before_stop = self.pacer.misses();
        self.report.faults = self.monitor.counts().map(|(f, c)| (f.as_str().to_string(), c)).collect();
        self.report.state_interval_median_ms = self.monitor.state_interval_median_s().map(|s| s * 1e3);
        if self.report.state_rate_warning.is_none() {
            self.report.state_rate_warning = self.state_rate_warning();
        }
        for _ in 0..STOP_BRAKE_TICKS {
            let Some(wake) = self.pacer.wait(|| false) else { break };
            let begin = monotonic_ns();
            let judged = self.monitor.judge(self.link.read_state(), begin as f64 * 1e-9);
            let command = Command::brake(self.last_steer);
            let write_error = self.link.write_command(&command).err();
            let step = monotonic_ns().saturating_sub(begin);
            if self.wall0 > 0 {
                let reference = self.traj.sample(self.t_ref);
                let outcome = TickOutcome {
                    output: Output { command, status: Status::default() },
                    measurement: judged.read,
                    accepted: false,
                    brake: None,
                    resumed: false,
                    speed_capped: false,
                    write_error,
                };
                self.record(&outcome, reference, wake, step, true);
                self.tick_no += 1;
            }
            self.report.stop_brake_ticks += 1;
            self.pacer.end_tick();
        }
        let mut r = self.report;
        (r.episodes, r.episodes_dropped) = self.episodes.into_parts();
        let wall = monotonic_ns().saturating_sub(self.wall0).max(1);
        if self.wall0 > 0 {
            r.run_s = wall as f64 * 1e-9;
            r.cpu_percent = 100.0 * process_cpu_ns().saturating_sub(self.cpu0) as f64 / wall as f64;
        }
        r.peak_rss_kib = peak_rss_kib();
        r.ticks = self.tick_no.saturating_sub(if self.wall0 > 0 { r.stop_brake_ticks } else { 0 });
        // Misses of the run: from the first state to the end of the run (waiting for the first
        // state and the stop brakes are not control ticks).
        r.deadline_misses = if self.wall0 > 0 { misses_before_stop.saturating_sub(self.misses0) } else { 0 };
        (r.step_us_median, r.step_us_p99, r.step_us_max) = self.step_ns.stats_us();
        (r.wake_late_us_median, r.wake_late_us_p99, r.wake_late_us_max) = self.wake_late_ns.stats_us();
        if let Some(m) = self.meter.as_ref().map(LapMeter::metrics) {
            (r.rmse_t_m, r.rmse_p_m, r.eps_m, r.left_track) =
                (Some(m.rmse_t_m), Some(m.rmse_p_m), Some(m.eps_m), Some(m.left_track));
            (r.rmse_along_m, r.rmse_cross_m) = (Some(m.rmse_along_m), Some(m.rmse_cross_m));
            (r.steer_rate_median_radps, r.steer_rate_limited_share, r.steer_reversal_share) =
                (Some(m.steer_rate_median_radps), Some(m.steer_rate_limited_share), Some(m.steer_reversal_share));
        }
        let LinkStats { received, seq_gaps, source_changes, .. } = self.link.stats;
        r.states_received = received;
        r.state_seq_gaps = seq_gaps;
        r.state_source_changes = source_changes;
        if let Some(rec) = self.recorder.take() {
            match rec.finish() {
                Ok(stats) => {
                    r.log_ticks_written = Some(stats.ticks_written);
                    r.log_ticks_dropped = Some(stats.ticks_dropped);
                    r.log_write_errors = stats.write_errors;
                    r.log_error = stats.first_error;
                    r.log_files = stats.files;
                    r.log_resumes = stats.resumes;
                }
                Err(e) => {
                    r.log_write_errors += 1;
                    r.log_error = Some(e.to_string());
                }
            }
            if !self.log_fault_reported
                && let Some(e) = &r.log_error
            {
                eprintln!("kfc-car: LOG ERROR: {e}");
            }
        }
        r
    }
}

/// Create the log and its header (metadata of the run, the track, the reference's own path
/// for a race line or timed samples).
fn open_log(path: &Path, config: &CarConfig, track: &Track, traj: &Trajectory) -> Res<Recorder> {
    let reference_points =
        matches!(traj.kind(), Kind::Raceline | Kind::Samples).then(|| (traj.path().waypoints(), traj.is_closed()));
    let mut md = BTreeMap::new();
    md.insert("controller".to_string(), config.controller.kind.as_str().to_string());
    md.insert("track".to_string(), track.name.clone());
    md.insert("kind".to_string(), traj.kind().as_str().to_string());
    md.insert("speed_mps".to_string(), config.trajectory.reference.speed_mps.to_string());
    md.insert("rate_hz".to_string(), config.controller.rate_hz.to_string());
    md.insert("config".to_string(), toml::to_string(config).unwrap_or_default());
    let header = LogHeader {
        track,
        reference_path: reference_points.as_ref().map(|(p, closed)| (&p[..], *closed)),
        laps: config.trajectory.laps,
        metadata: md,
        start_ns: monotonic_ns(),
    };
    Ok(Recorder::create(path, &header, &config.log.recorder())?)
}

/// The `[realtime]` outcome on stderr: one line of what was applied, one warning per refusal.
fn report_realtime(r: &RealtimeReport) {
    let mut applied = Vec::new();
    if let (Some(p), true) = (r.priority, r.priority_applied) {
        applied.push(format!("SCHED_FIFO priority {p}"));
    }
    if r.lock_memory_applied {
        applied.push("memory locked".to_string());
    }
    if let (Some(c), true) = (r.cpu, r.cpu_applied) {
        applied.push(format!("pinned to CPU {c}"));
    }
    if !applied.is_empty() {
        eprintln!("kfc-car: realtime: {}", applied.join(", "));
    }
    for w in &r.warnings {
        eprintln!("kfc-car: WARNING: realtime: {w}: running without it (set [realtime] required = true to refuse)");
    }
}
