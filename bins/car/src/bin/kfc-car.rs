//! `kfc-car`: the control loop on the car, and the Table V CPU measurement.
//!
//! `kfc-car run --config car.toml` runs the loop at `[controller] rate_hz` on absolute
//! deadlines: each tick reads the newest state from the bridge, checks its age, steps the
//! controller (the shared `kfc_core::tick`) and publishes the command. Stale or non-finite state
//! brakes (and says so on stderr); fresh state resumes, with the reference re-synchronised to
//! where the car is. SIGINT/SIGTERM: brake, finish the log, print the report, exit 0.
//!
//! `kfc-car bench-cpu --config car.toml --seconds 20` runs the loop against `kfc-bridge-sim`
//! for each controller and prints process CPU (% of one core) and peak RSS side by side.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command as Proc, ExitCode, Stdio};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use kfc_car::clock::{Pacer, monotonic_ns, process_cpu_ns};
use kfc_car::config::CarConfig;
use kfc_car::transport::{LinkStats, Services};
use kfc_core::{BrakeReason, Command, Controller, Plant, TickSettings, tick};
use kfc_sim::experiment::ControllerKind;
use kfc_sim::log::{LogHeader, Recorder, StateRecord, TickRecord, TimingRecord};
use kfc_sim::metrics;
use kfc_sim::metrics::PathProgress;
use kfc_trajectory::{Kind, Trajectory};
use serde::{Deserialize, Serialize};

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
    BenchCpu(BenchArgs),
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

#[derive(clap::Args)]
struct BenchArgs {
    /// The TOML configuration (its controller kind is replaced by each of --controllers).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Seconds of running per controller.
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Controllers to measure (default: every one kfc-sim knows).
    #[arg(long, value_delimiter = ',')]
    controllers: Vec<ControllerKind>,
    /// Also write an MCAP log per controller (the default measures the loop without logging).
    #[arg(long)]
    with_log: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// One brake episode (stale, disconnected, controller error).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Episode {
    /// Why.
    reason: String,
    /// Age of the newest state when the loop braked (from its stamp), ms: how long after the
    /// last state the loop noticed.
    detect_ms: Option<f64>,
    /// How long it lasted, ms (`None`: until the end).
    duration_ms: Option<f64>,
}

/// What `kfc-car run` prints at the end.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Report {
    controller: String,
    track: String,
    rate_hz: f64,
    ticks: u64,
    deadline_misses: u64,
    wake_late_us_max: f64,
    step_us_median: f64,
    step_us_p99: f64,
    step_us_max: f64,
    run_s: f64,
    cpu_percent: f64,
    peak_rss_kib: u64,
    lap_completed: bool,
    lap_time_s: Option<f64>,
    brake_ticks: u64,
    episodes: Vec<Episode>,
    states_received: u64,
    state_seq_gaps: u64,
    log_ticks_written: Option<u64>,
    log_ticks_dropped: Option<u64>,
    stopped_by_signal: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Run(args) => run(&args),
        Cmd::BenchCpu(args) => bench(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kfc-car: error: {e}");
            ExitCode::FAILURE
        }
    }
}

type Res<T> = Result<T, Box<dyn std::error::Error>>;

fn load(args: &RunArgs) -> Res<CarConfig> {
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

/// The reference time nearest in space to `p`, within the lap that contains `t_near`.
fn resync(traj: &Trajectory, p: [f64; 2], t_near: f64) -> f64 {
    let lap = traj.lap_time_s();
    let n = ((lap / 0.02).ceil() as usize).max(1);
    let mut best = (f64::INFINITY, 0.0);
    for i in 0..n {
        let t = lap * i as f64 / n as f64;
        let s = traj.sample(t);
        let d = (s.x_m - p[0]).hypot(s.y_m - p[1]);
        if d < best.0 {
            best = (d, t);
        }
    }
    // Keep the lap count: the candidate t + k·lap nearest to t_near.
    let k = ((t_near - best.1) / lap).round();
    best.1 + k * lap
}

fn run(args: &RunArgs) -> Res<()> {
    let config = load(args)?;
    let (track, traj) = config.trajectory()?;
    let sim = config.sim_config()?;
    let kind = config.controller.kind;
    let mut controller: Box<dyn Controller + Send> = sim.controller_on_clock(kind)?;
    // Held until the loop exits: a second loop on this prefix refuses to start.
    let _prefix_lock = kfc_car::prefix_lock::PrefixLock::acquire(&config.transport.prefix)?;
    let services = Services::open(&config.transport.prefix, "kfc-car")?;
    let stale_after_s = config.controller.stale_after_s;
    let use_sender_stamp = config.transport.use_sender_stamp;
    let mut link = services.car_link(stale_after_s, use_sender_stamp)?;
    let period_ns = (1e9 / config.controller.rate_hz).round() as u64;
    let dt = period_ns as f64 * 1e-9;
    let tick_settings = TickSettings { stale_after_s };

    // A race line or timed samples: the log carries the reference's own path for its metrics.
    let reference_points =
        matches!(traj.kind(), Kind::Raceline | Kind::Samples).then(|| (traj.path().waypoints(), traj.is_closed()));
    let mut recorder = match &config.log.path {
        Some(path) => {
            let mut md = BTreeMap::new();
            md.insert("controller".to_string(), kind.as_str().to_string());
            md.insert("track".to_string(), track.name.clone());
            md.insert("kind".to_string(), traj.kind().as_str().to_string());
            md.insert("speed_mps".to_string(), config.trajectory.speed_mps.to_string());
            md.insert("rate_hz".to_string(), config.controller.rate_hz.to_string());
            md.insert("config".to_string(), toml::to_string(&config).unwrap_or_default());
            let header = LogHeader {
                track: &track,
                reference_path: reference_points.as_ref().map(|(p, closed)| (&p[..], *closed)),
                laps: config.trajectory.laps,
                metadata: md,
                start_ns: monotonic_ns(),
            };
            Some(Recorder::create(path, &header, &config.log.recorder)?)
        }
        None => None,
    };
    eprintln!(
        "kfc-car: {} on {} ({} {} m/s, lap {:.2} s), {} Hz, services {}/state and {}/command; waiting for state",
        kind,
        track.name,
        config.trajectory.kind,
        config.trajectory.speed_mps,
        traj.lap_time_s(),
        config.controller.rate_hz,
        config.transport.prefix,
        config.transport.prefix
    );

    let path = traj.path();
    let goal = metrics::goal_m(path, config.trajectory.laps);
    let mut sampler = traj.sampler();
    let mut pacer = Pacer::new(period_ns);
    let started_wait = Instant::now();
    let mut report = Report {
        controller: kind.as_str().into(),
        track: track.name.clone(),
        rate_hz: config.controller.rate_hz,
        ..Report::default()
    };
    let mut progress: Option<PathProgress<'_>> = None;
    let mut t_ref = 0.0;
    let mut tick_no: u64 = 0;
    let mut last_index: Option<u64> = None;
    let mut last_steer = 0.0;
    let mut braking_since: Option<u64> = None;
    let mut step_ns: Vec<u64> = Vec::with_capacity(1 << 16);
    let (mut cpu0, mut wall0) = (0, 0);
    let (mut prev_travelled, mut prev_t) = (0.0, 0.0);
    let max_ticks = args.duration.map(|d| (d * config.controller.rate_hz).ceil() as u64);

    loop {
        let Some(wake) = pacer.wait(|| link.services().termination_requested()) else {
            report.stopped_by_signal = true;
            eprintln!("kfc-car: SIGINT/SIGTERM: braking, finishing the log");
            break;
        };
        let begin = monotonic_ns();
        let Some(prog) = progress.as_mut() else {
            // Not started: hold the car until the first fresh state.
            let fresh = link.read_state().ok().filter(|m| begin as f64 * 1e-9 - m.stamp_s <= stale_after_s);
            match fresh {
                Some(m) => {
                    controller.reset(0.0, &m.state);
                    progress = Some(PathProgress::new(path, [m.state.x_m, m.state.y_m]));
                    last_index = Some(wake.index);
                    cpu0 = process_cpu_ns();
                    wall0 = begin;
                    eprintln!("kfc-car: first state (seq {}): running", m.seq);
                }
                None => {
                    let _ = link.write_command(&Command::brake(0.0));
                    if let Some(limit) = args.wait_first_state
                        && started_wait.elapsed().as_secs_f64() > limit
                    {
                        return Err(format!("no state within {limit} s").into());
                    }
                    pacer.end_tick();
                    continue;
                }
            }
            // Tick 0 (t_ref = 0) is the next deadline.
            pacer.end_tick();
            continue;
        };

        // Reference time advances with the deadlines while driving, freezes while braking.
        let index = wake.index;
        let elapsed_periods = last_index.map_or(0, |l| index.saturating_sub(l));
        last_index = Some(index);
        if braking_since.is_none() && tick_no > 0 {
            t_ref += elapsed_periods as f64 * dt;
        }
        let now_s = begin as f64 * 1e-9;
        let outcome = tick(controller.as_mut(), &mut link, &mut sampler, now_s, t_ref, last_steer, &tick_settings);
        let end = monotonic_ns();
        last_steer = outcome.output.command.steer_rad;
        let fresh_state = outcome.measurement.filter(|_| {
            !matches!(outcome.brake, Some(BrakeReason::Stale | BrakeReason::Disconnected | BrakeReason::Transport))
        });

        match (outcome.brake, braking_since) {
            (Some(reason), None) => {
                braking_since = Some(begin);
                // Age of the newest state, from its stamp (or its arrival without sender stamps).
                let newest_ns = if use_sender_stamp {
                    link.last_message().map(|m| m.stamp_ns)
                } else {
                    Some(link.last_rx_ns()).filter(|&t| t > 0)
                };
                let detect_ms = newest_ns.map(|t| begin.saturating_sub(t) as f64 * 1e-6);
                let age = detect_ms.map_or("no state yet".to_string(), |a| format!("newest state {a:.1} ms old"));
                eprintln!("kfc-car: BRAKE: {reason} ({age})");
                report.episodes.push(Episode { reason: reason.to_string(), detect_ms, duration_ms: None });
            }
            (None, Some(since)) => {
                braking_since = None;
                let ms = (begin - since) as f64 * 1e-6;
                if let Some(e) = report.episodes.last_mut() {
                    e.duration_ms = Some(ms);
                }
                if let Some(m) = outcome.measurement {
                    let p = [m.state.x_m, m.state.y_m];
                    t_ref = resync(&traj, p, t_ref);
                    controller.reset(t_ref, &m.state);
                }
                eprintln!("kfc-car: fresh state again after {ms:.0} ms: resuming at t_ref = {t_ref:.2} s");
            }
            _ => {}
        }

        let run_t = (begin - wall0) as f64 * 1e-9;
        let mut finished = false;
        if let Some(m) = fresh_state {
            prog.update([m.state.x_m, m.state.y_m]);
            if prog.travelled_m >= goal {
                let span = prog.travelled_m - prev_travelled;
                let frac = if span > 0.0 { ((goal - prev_travelled) / span).clamp(0.0, 1.0) } else { 1.0 };
                report.lap_completed = true;
                report.lap_time_s = Some(prev_t + frac * (run_t - prev_t));
                finished = true;
            }
            prev_travelled = prog.travelled_m;
            prev_t = run_t;
        }
        report.brake_ticks += u64::from(outcome.brake.is_some());
        step_ns.push(end - begin);
        report.wake_late_us_max = report.wake_late_us_max.max(wake.late_ns as f64 * 1e-3);
        if let Some(rec) = recorder.as_ref() {
            let msg = link.last_message();
            let state = outcome.measurement.map(|m| StateRecord {
                seq: m.seq,
                stamp_ns: msg.map_or(0, |s| s.stamp_ns),
                x_m: m.state.x_m,
                y_m: m.state.y_m,
                theta_rad: m.state.theta_rad,
                v_mps: m.state.v_mps,
                yaw_rate_radps: msg.and_then(|s| s.yaw_rate()),
                steer_rad: msg.and_then(|s| s.steer()),
            });
            rec.record(&TickRecord {
                tick: tick_no,
                t_ref_s: t_ref,
                state: fresh_state.and(state),
                reference: traj.sample(t_ref),
                output: outcome.output,
                brake: outcome.brake,
                timing: TimingRecord {
                    deadline_ns: wake.deadline_ns,
                    wake_late_ns: wake.late_ns,
                    step_ns: end - begin,
                    deadline_misses: pacer.misses(),
                },
            });
        }
        tick_no += 1;
        pacer.end_tick();
        if finished {
            eprintln!("kfc-car: lap(s) done in {:.2} s: braking", report.lap_time_s.unwrap_or(0.0));
            break;
        }
        if max_ticks.is_some_and(|m| tick_no >= m) {
            break;
        }
    }

    // Brake, and keep braking for a few periods so the bridge sees it even if one is lost.
    for _ in 0..5 {
        let _ = link.write_command(&Command::brake(last_steer));
        std::thread::sleep(Duration::from_nanos(period_ns));
    }
    let wall = monotonic_ns().saturating_sub(wall0).max(1);
    if wall0 > 0 {
        report.run_s = wall as f64 * 1e-9;
        report.cpu_percent = 100.0 * process_cpu_ns().saturating_sub(cpu0) as f64 / wall as f64;
    }
    report.peak_rss_kib = peak_rss_kib();
    report.ticks = tick_no;
    report.deadline_misses = pacer.misses();
    (report.step_us_median, report.step_us_p99, report.step_us_max) = metrics::step_stats_us(&step_ns);
    let LinkStats { received, seq_gaps, .. } = link.stats;
    report.states_received = received;
    report.state_seq_gaps = seq_gaps;
    if let Some(rec) = recorder.take() {
        let stats = rec.finish()?;
        report.log_ticks_written = Some(stats.ticks_written);
        report.log_ticks_dropped = Some(stats.ticks_dropped);
    }
    print_report(&report);
    if let Some(path) = &args.report_json {
        let json = serde_json::to_string_pretty(&report)?;
        if path == Path::new("-") {
            println!("{json}");
        } else {
            std::fs::write(path, json + "\n")?;
        }
    }
    Ok(())
}

fn print_report(r: &Report) {
    let mut e = std::io::stderr().lock();
    let _ = writeln!(
        e,
        "kfc-car: {} ticks in {:.1} s at {} Hz: {} deadline misses (late wake-up max {:.0} us), step median {:.1} us, p99 {:.1} us, max {:.1} us",
        r.ticks,
        r.run_s,
        r.rate_hz,
        r.deadline_misses,
        r.wake_late_us_max,
        r.step_us_median,
        r.step_us_p99,
        r.step_us_max
    );
    let _ = writeln!(
        e,
        "kfc-car: CPU {:.2} % of one core, peak RSS {} KiB; {} states received, {} lost; {} brake ticks in {} episode(s)",
        r.cpu_percent,
        r.peak_rss_kib,
        r.states_received,
        r.state_seq_gaps,
        r.brake_ticks,
        r.episodes.len()
    );
    if let (Some(w), Some(d)) = (r.log_ticks_written, r.log_ticks_dropped) {
        let _ = writeln!(e, "kfc-car: log: {w} ticks written, {d} dropped");
    }
}

/// The sibling binary `name` next to this one.
fn sibling(name: &str) -> Res<PathBuf> {
    let me = std::env::current_exe()?;
    let path = me.with_file_name(name);
    if !path.exists() {
        return Err(format!("{} not found beside {} (build it: cargo build -p kfc-car)", name, me.display()).into());
    }
    Ok(path)
}

fn bench(args: &BenchArgs) -> Res<()> {
    let controllers = if args.controllers.is_empty() { ControllerKind::ALL.to_vec() } else { args.controllers.clone() };
    let base = CarConfig::load(args.config.as_deref())?;
    let bridge_bin = sibling("kfc-bridge-sim")?;
    let me = std::env::current_exe()?;
    let dir = std::env::temp_dir().join(format!("kfc-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let mut rows = Vec::new();
    for kind in controllers {
        let prefix = format!("kfc-bench-{}-{}", std::process::id(), kind.as_str());
        let mut cfg = base.clone();
        cfg.controller.kind = kind;
        cfg.transport.prefix.clone_from(&prefix);
        cfg.trajectory.laps = 0;
        cfg.log.path = args.with_log.then(|| dir.join(format!("{}.mcap", kind.as_str())));
        let cfg_path = dir.join(format!("{}.toml", kind.as_str()));
        std::fs::write(&cfg_path, toml::to_string(&cfg)?)?;
        let report_path = dir.join(format!("{}.json", kind.as_str()));
        eprintln!("kfc-car bench-cpu: {kind}: {:.0} s against kfc-bridge-sim", args.seconds);
        let mut bridge = Proc::new(&bridge_bin)
            .arg("--config")
            .arg(&cfg_path)
            .arg("--duration")
            .arg(format!("{}", args.seconds + 30.0))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()?;
        let status = Proc::new(&me)
            .arg("run")
            .arg("--config")
            .arg(&cfg_path)
            .arg("--duration")
            .arg(format!("{}", args.seconds))
            .arg("--wait-first-state")
            .arg("20")
            .arg("--report-json")
            .arg(&report_path)
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .status();
        let _ = Proc::new("kill").arg("-TERM").arg(bridge.id().to_string()).status();
        let deadline = Instant::now() + Duration::from_secs(3);
        while bridge.try_wait()?.is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        if bridge.try_wait()?.is_none() {
            let _ = bridge.kill();
            let _ = bridge.wait();
        }
        if !status?.success() {
            return Err(format!("kfc-car run failed for {kind}").into());
        }
        let report: Report = serde_json::from_str(&std::fs::read_to_string(&report_path)?)?;
        rows.push(report);
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!("Table V: loop process at its rate against kfc-bridge-sim, {:.0} s each", args.seconds);
        println!(
            "{:<10} {:>8} {:>10} {:>14} {:>8} {:>12} {:>12}",
            "controller", "rate Hz", "CPU %", "peak RSS MiB", "misses", "step p50 us", "step p99 us"
        );
        for r in &rows {
            println!(
                "{:<10} {:>8.0} {:>10.2} {:>14.1} {:>8} {:>12.1} {:>12.1}",
                r.controller,
                r.rate_hz,
                r.cpu_percent,
                r.peak_rss_kib as f64 / 1024.0,
                r.deadline_misses,
                r.step_us_median,
                r.step_us_p99
            );
        }
        println!("(paper, Python ROS nodes on a Jetson Xavier NX: KFC 8.7 %, NMPC 15.4 %)");
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
