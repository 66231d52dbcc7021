//! `kfc-ros2-bridge --config car.toml`: kfc-car's iceoryx2 wire bridged to a ROS 2 car (see the
//! library's doc and the README's "On a real F1tenth car").

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use kfc_car::clock::monotonic_ns;
use kfc_car::config::{CarConfig, PosePoint};
use kfc_ros2_bridge::bridge::{Bridge, Report};

/// Bridge kfc-car to a ROS 2 car: nav_msgs/Odometry in, ackermann_msgs/AckermannDriveStamped out.
#[derive(Parser)]
#[command(name = "kfc-ros2-bridge", version, about)]
struct Args {
    /// The car's TOML file (`[ros2]`, `[transport]`, `[controller]`, `[vehicle]`), as kfc-car
    /// reads it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Override `[transport] prefix`.
    #[arg(long)]
    prefix: Option<String>,
    /// Exit after this many seconds (default: until SIGINT / SIGTERM).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Write the run's counters and figures as JSON here at exit.
    #[arg(long, value_name = "FILE")]
    report_json: Option<PathBuf>,
}

fn main() -> ExitCode {
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kfc-ros2-bridge: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    kfc_car::config::check_run_seconds("--duration", args.duration)?;
    let config = CarConfig::load_with_prefix(args.config.as_deref(), args.prefix.as_deref())?;
    if let Some(path) = &args.report_json {
        // Refuse a report path that cannot be written before joining the graph, not at the end.
        std::fs::write(path, b"{}\n").map_err(|e| format!("--report-json {}: {e}", path.display()))?;
    }
    let domain = config.ros2.domain(std::env::var("ROS_DOMAIN_ID").ok().as_deref())?;
    let mut bridge = Bridge::new(&config, domain)?;
    let r = &config.ros2;
    let pose = match r.pose_point {
        PosePoint::RearAxle => "rear axle".to_owned(),
        PosePoint::Cg => format!("cg, {:.3} m ahead of the rear axle", config.stack.vehicle.lr_m),
        PosePoint::AheadM(m) => format!("{m:.3} m ahead of the rear axle"),
    };
    let twist = r.twist_topic.as_ref().map_or_else(String::new, |t| format!(", twist from {t}"));
    let frame = if r.pose_frame.is_empty() { "any frame".to_owned() } else { format!("frame {}", r.pose_frame) };
    eprintln!(
        "kfc-ros2-bridge: ROS 2 domain {domain}: subscribed {} (nav_msgs/msg/Odometry, {:?}, pose at the {pose}, \
         {frame}){twist}; publishing {} (ackermann_msgs/msg/AckermannDriveStamped, {:?}, frame {}); iceoryx2 {p}/state \
         and {p}/command; watchdog {:.0} ms",
        r.odom_topic,
        r.odom_reliability,
        r.drive_topic,
        r.drive_reliability,
        r.drive_frame,
        config.transport.command_timeout_s * 1e3,
        p = config.transport.prefix,
    );
    let until = args.duration.map(|s| monotonic_ns() + (s * 1e9) as u64);
    let report = bridge.run(until);
    summary(&report);
    if let Some(path) = &args.report_json {
        let text = serde_json::to_string_pretty(&report)?;
        std::fs::write(path, text + "\n").map_err(|e| format!("--report-json {}: {e}", path.display()))?;
    }
    Ok(())
}

fn summary(r: &Report) {
    let refused = r.refused_non_finite + r.refused_bad_quaternion + r.refused_wrong_frame + r.refused_no_twist;
    eprintln!(
        "kfc-ros2-bridge: {} odometry received, {} states published, {} refused, {} malformed; {} commands, {} drives \
         published, {} watchdog episode(s) ({} speed-0 drives); odometry stamp age median {:.0} us, p99 {:.0} us; \
         command wait median {:.0} us, p99 {:.0} us; {:.0} wake-ups a second",
        r.odom_received,
        r.states_published,
        refused,
        r.odom_malformed,
        r.commands_received,
        r.drives_published,
        r.watchdog_episodes,
        r.watchdog_drives_published,
        r.stamp_age_us_median,
        r.stamp_age_us_p99,
        r.command_wait_us_median,
        r.command_wait_us_p99,
        if r.run_s > 0.0 { r.wakeups as f64 / r.run_s } else { 0.0 },
    );
}
