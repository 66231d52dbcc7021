//! `kfc-bridge-sim`: the dynamic single-track plant of kfc-sim acting as the car behind the
//! wire messages, in real time.
//!
//! Integrates the plant in 1 ms steps on absolute deadlines, publishes its rear-axle state at
//! `[transport] state_rate_hz` and applies the newest command. Its watchdog brakes when no
//! command arrived for `[transport] command_timeout_s` (default 100 ms) and says so on stderr;
//! before the first command, and on idle, it holds the car. SIGINT/SIGTERM: exit 0.
//!
//! It applies the config's `[realtime]` section to its own stepping thread as the loop does
//! (it plays the car's drivers, which on a car run at real-time priority too), so a loaded
//! machine starves neither side of the measurement.
//!
//! `--fault KIND[=VALUE][@T0..T1]` (repeatable) corrupts what it publishes on `<prefix>/state`
//! for `[T0, T1)`, seconds since the first command it received: the kinds, what each publishes
//! and the stderr lines that mark each window are in [`fault`]. The car itself moves
//! as commanded throughout; only its reported state is wrong.

mod fault;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use fault::{FaultKind, FaultSpec, Injector, Transition, transition_line};
use kfc_car::clock::{Pacer, monotonic_ns};
use kfc_car::config::CarConfig;
use kfc_car::transport::{BridgeLink, Services};
use kfc_car::wire::{STATE_HAS_STEER, STATE_HAS_YAW_RATE, StateMsg};
use kfc_core::{State, TransportError};
use kfc_sim::{CommandWatch, DynamicPlant, SimPlant};

/// A simulated car behind the kfc-car wire messages.
#[derive(Parser)]
#[command(name = "kfc-bridge-sim", version, about)]
struct Args {
    /// The TOML configuration (`[vehicle]`, `[trajectory]` for the start, `[transport]`).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override `[transport] prefix`.
    #[arg(long)]
    prefix: Option<String>,
    /// Exit after this many seconds (finite and > 0; default: run until SIGINT / SIGTERM).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Place the car where the reference is at this time, s (default 0: the lap's start), on
    /// the reference's heading, at rest or at its speed (`[trajectory] start`).
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    start_t: f64,
    /// Corrupt the published state with this fault from T0 to T1 s (repeatable; see --help).
    #[arg(long = "fault", value_name = "KIND[@T0..T1]", long_help = FAULT_HELP)]
    faults: Vec<FaultSpec>,
}

/// `--help` of `--fault`.
const FAULT_HELP: &str = "\
Corrupt what the bridge publishes on <prefix>/state with this fault, for [T0, T1): seconds since \
the first command the bridge received (the loop's start; no fault acts before it). \
KIND[=VALUE][@T0..T1]; @T0.. lasts to the end, no @ the whole run. Repeatable; overlapping \
faults apply in the order given. Only the published state is wrong: the car moves as commanded.

  future-once     one state stamped 10 s ahead, then nothing (the bridge stays alive)
  frozen          the last state again, same seq and pose, fresh stamp_ns
  frozen-pose     seq advances, stamps fresh, pose and speed frozen
  second-source   a second publisher: another car, x + 3 m, interleaved half a period apart
  jump            x, y + 1e6 m
  offset          x + 2 m (a relocalisation)
  speed           v = 1000 m/s
  speed-step      v + 5 m/s (faster than the car accelerates)
  nan[=FIELD]     FIELD = NaN (x, y, theta or v; default x)
  inf[=FIELD]     FIELD = +inf (x, y, theta or v; default x)
  heading-flip    theta + pi
  future          every state stamped 10 s ahead (pose fine)
  old             every state stamped 1 s in the past
  stamp-max       stamp_ns = u64::MAX
  stamp-zero      stamp_ns = 0
  bad-version     version = 2
  silence         nothing published (the publisher stays)
  rate=HZ         states at HZ (0 < HZ <= 1000) instead of [transport] state_rate_hz
  seq-reset       seq from 1 again at T0 (the same publisher); from T1 the old count goes on
  restart         at T0 the state publisher is replaced by a new one (seq from 1)

Each window's start and end is printed on stderr when the first faulty (or first clean) state \
goes out, with CLOCK_MONOTONIC ns, the clock of the loop's log times:
  kfc-bridge-sim: FAULT start jump@3..4 monotonic_ns=N t_s=3.000 last_seq=S last_stamp_ns=N
  kfc-bridge-sim: FAULT end jump@3..4 monotonic_ns=N t_s=4.000 last_seq=S last_stamp_ns=N
(last_*: the last state published before the line). Example: --fault frozen@3..4 --fault rate=20@6..";

const STEP_NS: u64 = kfc_sim::BRIDGE_STEP_NS;

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kfc-bridge-sim: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    kfc_car::config::check_run_seconds("--duration", args.duration)?;
    let config = CarConfig::load_with_prefix(args.config.as_deref(), args.prefix.as_deref())?;
    let (mut plant, first) = placed_car(&config, args.start_t)?;
    let prefix = config.transport.prefix.clone();
    let mut link = Services::open(&prefix, "kfc-bridge-sim")?.bridge_link()?;
    apply_realtime(&config)?;
    let timeout_ns = (config.transport.command_timeout_s * 1e9) as u64;
    let publish_every = kfc_sim::publish_every(config.transport.state_rate_hz);
    eprintln!(
        "kfc-bridge-sim: dynamic car at ({:.2}, {:.2}), services {}/state and {}/command, watchdog {:.0} ms",
        first.x_m,
        first.y_m,
        config.transport.prefix,
        config.transport.prefix,
        config.transport.command_timeout_s * 1e3
    );
    let mut pacer = Pacer::new(STEP_NS);
    let end_index = args.duration.map(|d| (d * 1e9 / STEP_NS as f64) as u64);
    let mut commands = CommandWatch::new(timeout_ns);
    let mut faults = Faults::new(&args.faults, &prefix);
    let mut last_index = 0;
    loop {
        let Some(wake) = pacer.wait(|| link.services().termination_requested()) else {
            eprintln!("kfc-bridge-sim: SIGINT/SIGTERM: stopping");
            break;
        };
        let now = monotonic_ns();
        poll_commands(&mut commands, &mut link, now);
        if commands.commanded {
            faults.injector.start_clock(now);
        }
        // Integrate the time since the last step (1 ms, or more after a stall).
        let steps = if commands.commanded { wake.index.saturating_sub(last_index).max(1) } else { 1 };
        last_index = wake.index;
        if commands.commanded {
            plant.advance(&commands.applied, steps as f64 * STEP_NS as f64 * 1e-9);
        }
        if wake.index % publish_every == 0 {
            let transitions = faults.update(wake.index)?;
            if transitions.iter().any(|t| t.start && t.spec.kind == FaultKind::Restart) {
                // A restarted bridge: the old publisher goes, then a new one comes (seq from 1).
                drop(link);
                link = Services::open(&prefix, "kfc-bridge-sim")?.bridge_link()?;
            }
            for t in &transitions {
                eprintln!("{}", transition_line(t, monotonic_ns()));
            }
        }
        if faults.injector.publish_now(wake.index, publish_every)
            && let Some(msg) = faults.injector.apply(&clean(&plant))
            && let Err(e) = publish_state(&mut link, &msg)
        {
            eprintln!("kfc-bridge-sim: state publish: {e}");
        }
        // The second source's states, half a period after the bridge's own.
        if let Some(second) = faults.second.as_mut()
            && (wake.index + publish_every / 2).is_multiple_of(publish_every)
            && let Err(e) = second.publish(&Injector::second_source_state(&clean(&plant)))
        {
            eprintln!("kfc-bridge-sim: second-source publish: {e}");
        }
        pacer.end_tick();
        if end_index.is_some_and(|e| wake.index >= e) {
            break;
        }
    }
    Ok(())
}

/// The simulated car of `config` where the reference is at `start_t` s, on its heading, at rest
/// or at its speed (`[trajectory] start`, [`kfc_sim::start_state`]).
fn placed_car(config: &CarConfig, start_t: f64) -> Result<(DynamicPlant, State), Box<dyn std::error::Error>> {
    let (_, traj) = config.trajectory()?;
    if !start_t.is_finite() {
        return Err(format!("--start-t {start_t}: must be finite").into());
    }
    let start = kfc_sim::start_state(&traj, config.trajectory.start, start_t);
    let mut plant = DynamicPlant::new(config.stack.vehicle)?;
    plant.reset(&start);
    Ok((plant, start))
}

/// `[realtime]` on the stepping thread, saying what the OS refused and what it granted.
fn apply_realtime(config: &CarConfig) -> Result<(), Box<dyn std::error::Error>> {
    let rt = kfc_car::realtime::apply(&config.realtime)?;
    for w in &rt.warnings {
        eprintln!("kfc-bridge-sim: WARNING: realtime: {w}: running without it");
    }
    if rt.priority_applied {
        eprintln!("kfc-bridge-sim: realtime: SCHED_FIFO priority {}", rt.priority.unwrap_or(0));
    }
    Ok(())
}

/// The state message of the car as it is: pose, speed, yaw rate and steering, stamped now.
fn clean(plant: &DynamicPlant) -> StateMsg {
    let s = plant.state();
    StateMsg {
        flags: STATE_HAS_YAW_RATE | STATE_HAS_STEER,
        stamp_ns: monotonic_ns(),
        x_m: s.x_m,
        y_m: s.y_m,
        theta_rad: s.theta_rad,
        v_mps: s.v_mps,
        yaw_rate_radps: plant.yaw_rate_radps(),
        steer_rad: plant.steer_rad(),
        ..StateMsg::default()
    }
}

/// Publish `msg` as the injector made it: its own `seq` (`frozen` repeats one, `seq-reset` and
/// `restart` count from 1 again) and `version` (`bad-version`).
fn publish_state(link: &mut BridgeLink, msg: &StateMsg) -> Result<(), TransportError> {
    link.publish_raw(msg)
}

/// The fault injector and the publishers its faults add or replace.
struct Faults {
    injector: Injector,
    /// `second-source`'s publisher while it lasts.
    second: Option<BridgeLink>,
    prefix: String,
}

impl Faults {
    fn new(specs: &[FaultSpec], prefix: &str) -> Self {
        if !specs.is_empty() {
            let list = specs.iter().map(ToString::to_string).collect::<Vec<_>>().join(", ");
            eprintln!("kfc-bridge-sim: faults: {list} (seconds since the first command)");
        }
        Self { injector: Injector::new(specs), second: None, prefix: prefix.to_string() }
    }

    /// Open and close the windows and act on them (the second source's publisher). Returns the
    /// transitions to print, once the caller has done its part (a `restart` replaces its link):
    /// each line is printed when its change is in effect, just before the first faulty (or
    /// clean) state goes out, so the printed instants bracket what the loop receives.
    fn update(&mut self, step: u64) -> Result<Vec<Transition>, Box<dyn std::error::Error>> {
        let mut transitions = Vec::new();
        self.injector.update(monotonic_ns(), step, &mut transitions);
        for t in &transitions {
            match (t.spec.kind, t.start) {
                (FaultKind::SecondSource, true) if self.second.is_none() => {
                    let services = Services::open(&self.prefix, "kfc-fault-2nd")?;
                    self.second = Some(
                        services
                            .bridge_link_unchecked()
                            .map_err(|e| format!("--fault {}: second publisher: {e}", t.spec))?,
                    );
                }
                (FaultKind::SecondSource, false) if !self.injector.active("second-source") => self.second = None,
                _ => {}
            }
        }
        Ok(transitions)
    }
}

/// Take the newest command, if any, into `watch` and run its watchdog at `now`, saying on stderr
/// what it does; while it brakes, remove a killed loop's resources so a restarted one connects
/// cleanly.
fn poll_commands(watch: &mut CommandWatch, link: &mut BridgeLink, now: u64) {
    let command = match link.receive() {
        Ok(m) => m.map(|msg| msg.command()),
        Err(e) => {
            eprintln!("kfc-bridge-sim: command receive: {e}");
            None
        }
    };
    if let Some(notice) = watch.poll(command, now) {
        eprintln!("kfc-bridge-sim: {notice}");
    }
    if watch.tripped {
        let _ = link.peer_gone();
    }
}
