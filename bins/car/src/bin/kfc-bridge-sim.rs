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

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use kfc_car::clock::{Pacer, monotonic_ns};
use kfc_car::config::CarConfig;
use kfc_car::transport::{BridgeLink, Services};
use kfc_car::wire::{STATE_HAS_STEER, STATE_HAS_YAW_RATE, StateMsg};
use kfc_core::{Command, DriveMode, State};
use kfc_sim::runner::Start;
use kfc_sim::{DynamicPlant, SimPlant};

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
    /// Exit after this many seconds.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Place the car where the reference is at this time, s (default 0: the lap's start), on
    /// the reference's heading, at rest or at its speed (`[trajectory] start`).
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    start_t: f64,
}

const STEP_NS: u64 = 1_000_000;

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
    let mut config = CarConfig::load(args.config.as_deref())?;
    if let Some(p) = &args.prefix {
        config.transport.prefix.clone_from(p);
    }
    config.validate()?;
    let (_, traj) = config.trajectory()?;
    if !args.start_t.is_finite() {
        return Err(format!("--start-t {}: must be finite", args.start_t).into());
    }
    let first = traj.sample(args.start_t);
    let v0 = match config.trajectory.start {
        Start::Flying => first.speed_mps(),
        Start::Rest => 0.0,
    };
    let mut plant = DynamicPlant::new(config.vehicle)?;
    plant.reset(&State { x_m: first.x_m, y_m: first.y_m, theta_rad: first.heading_rad(), v_mps: v0 });
    let mut link = Services::open(&config.transport.prefix, "kfc-bridge-sim")?.bridge_link()?;
    let rt = kfc_car::realtime::apply(&config.realtime)?;
    for w in &rt.warnings {
        eprintln!("kfc-bridge-sim: WARNING: realtime: {w}: running without it");
    }
    if rt.priority_applied {
        eprintln!("kfc-bridge-sim: realtime: SCHED_FIFO priority {}", rt.priority.unwrap_or(0));
    }
    let timeout_ns = (config.transport.command_timeout_s * 1e9) as u64;
    let publish_every = ((1e9 / config.transport.state_rate_hz) / STEP_NS as f64).round().max(1.0) as u64;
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
    let mut last_index = 0;
    loop {
        let Some(wake) = pacer.wait(|| link.services().termination_requested()) else {
            eprintln!("kfc-bridge-sim: SIGINT/SIGTERM: stopping");
            break;
        };
        commands.poll(&mut link, monotonic_ns());
        // Integrate the time since the last step (1 ms, or more after a stall).
        let steps = if commands.commanded { wake.index.saturating_sub(last_index).max(1) } else { 1 };
        last_index = wake.index;
        if commands.commanded {
            plant.advance(&commands.applied, steps as f64 * STEP_NS as f64 * 1e-9);
        }
        if wake.index % publish_every == 0 {
            let s = plant.state();
            let msg = StateMsg {
                flags: STATE_HAS_YAW_RATE | STATE_HAS_STEER,
                stamp_ns: monotonic_ns(),
                x_m: s.x_m,
                y_m: s.y_m,
                theta_rad: s.theta_rad,
                v_mps: s.v_mps,
                yaw_rate_radps: plant.yaw_rate_radps(),
                steer_rad: plant.steer_rad(),
                ..StateMsg::default()
            };
            if let Err(e) = link.publish(&msg) {
                eprintln!("kfc-bridge-sim: state publish: {e}");
            }
        }
        pacer.end_tick();
        if end_index.is_some_and(|e| wake.index >= e) {
            break;
        }
    }
    Ok(())
}

/// The bridge's command side: the newest command applied, and braking by itself when commands
/// stop for longer than the timeout (a real car's bridge must do the same).
struct CommandWatch {
    /// What the car does now.
    applied: Command,
    /// A command has arrived since the start (until then the car is held).
    commanded: bool,
    last_rx_ns: Option<u64>,
    tripped: bool,
    timeout_ns: u64,
}

impl CommandWatch {
    fn new(timeout_ns: u64) -> Self {
        Self { applied: Command::brake(0.0), commanded: false, last_rx_ns: None, tripped: false, timeout_ns }
    }

    /// Take the newest command, if any, and run the watchdog at `now`.
    fn poll(&mut self, link: &mut BridgeLink, now: u64) {
        match link.receive() {
            Ok(Some(msg)) => {
                let c = msg.command();
                self.applied = if c.mode == DriveMode::Drive { c } else { Command::brake(c.steer_rad) };
                self.last_rx_ns = Some(now);
                self.commanded = true;
                if self.tripped {
                    self.tripped = false;
                    eprintln!("kfc-bridge-sim: commands again: watchdog released");
                }
            }
            Ok(None) => {}
            Err(e) => eprintln!("kfc-bridge-sim: command receive: {e}"),
        }
        let Some(rx) = self.last_rx_ns else { return };
        let silent = now.saturating_sub(rx);
        if silent > self.timeout_ns && !self.tripped {
            self.tripped = true;
            self.applied = Command::brake(self.applied.steer_rad);
            eprintln!("kfc-bridge-sim: WATCHDOG: no command for {:.1} ms: braking", silent as f64 * 1e-6);
        }
        if self.tripped {
            // Removes a killed loop's resources so a restarted one connects cleanly.
            let _ = link.peer_gone();
        }
    }
}
