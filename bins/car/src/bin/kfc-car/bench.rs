//! `kfc-car bench-cpu`: Table V, the loop run against `kfc-bridge-sim` for each controller, with
//! process CPU (% of one core) and peak RSS side by side.

use std::path::PathBuf;
use std::process::{Command as Proc, Stdio};
use std::time::{Duration, Instant};

use kfc_car::config::CarConfig;
use kfc_car::report::Report;
use kfc_stack::ControllerKind;

use crate::Res;

#[derive(clap::Args)]
pub(crate) struct BenchArgs {
    /// The TOML configuration (its controller kind is replaced by each of --controllers).
    #[arg(long, value_name = "FILE")]
    pub(crate) config: Option<PathBuf>,
    /// Seconds of running per controller.
    #[arg(long, default_value_t = 20.0)]
    pub(crate) seconds: f64,
    /// Controllers to measure (default: every one kfc-sim knows).
    #[arg(long, value_delimiter = ',')]
    pub(crate) controllers: Vec<ControllerKind>,
    /// Also write an MCAP log per controller (the default measures the loop without logging).
    #[arg(long)]
    pub(crate) with_log: bool,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub(crate) json: bool,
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

/// Table V: the loop against kfc-bridge-sim for each controller, CPU and RSS side by side.
/// SIGTERM to the bridge, then SIGKILL after 3 s if it is still there.
fn stop(bridge: &mut std::process::Child) -> Res<()> {
    let _ = Proc::new("kill").arg("-TERM").arg(bridge.id().to_string()).status();
    let deadline = Instant::now() + Duration::from_secs(3);
    while bridge.try_wait()?.is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    if bridge.try_wait()?.is_none() {
        let _ = bridge.kill();
        let _ = bridge.wait();
    }
    Ok(())
}

pub(crate) fn bench(args: &BenchArgs) -> Res<()> {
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
        stop(&mut bridge)?;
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
            "{:<10} {:>8} {:>10} {:>14} {:>8} {:>12} {:>12} {:>12}",
            "controller", "rate Hz", "CPU %", "peak RSS MiB", "misses", "step p50 us", "step p99 us", "wake p99 us"
        );
        for r in &rows {
            println!(
                "{:<10} {:>8.0} {:>10.2} {:>14.1} {:>8} {:>12.1} {:>12.1} {:>12.0}",
                r.controller,
                r.rate_hz,
                r.cpu_percent,
                r.peak_rss_kib as f64 / 1024.0,
                r.deadline_misses,
                r.step_us_median,
                r.step_us_p99,
                r.wake_late_us_p99
            );
        }
        println!("(paper, Python ROS nodes on a Jetson Xavier NX: KFC 8.7 %, NMPC 15.4 %)");
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
