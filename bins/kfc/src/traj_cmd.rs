//! `kfc traj ...`

use std::fmt::Write as _;
use std::path::PathBuf;

use clap::{Args, ValueEnum};
use kfc_stack::args::ReferenceArgs;
use kfc_stack::{PlantKind, ReferenceSpec};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Kind, LateralLimit, NoLimit, Samples, Track, Trajectory};
use serde::Serialize;

use crate::{CmdResult, Ctx, output};

/// Curvature speed limit of feasible trajectories.
#[derive(Clone, Copy, ValueEnum)]
pub enum LimitArg {
    /// The default of every entry point (`kfc run`, kfc-car, Python): the dynamic car's
    /// calibrated limit times limit_speed_factor 0.9 (`kfc_sim::feasible_limit`).
    Dynamic,
    /// What `kfc run --plant kinematic` plans with: the friction bound sqrt(mu g / |kappa|) of
    /// the default car times 0.9.
    Kinematic,
    /// Friction circle sqrt(mu g / |kappa|) with --mu (or sqrt(a_lat / |kappa|) with --alat),
    /// no factor.
    Friction,
    /// No curvature limit (V_max and a_max only).
    None,
}

/// `kfc traj` arguments.
#[derive(Args)]
pub struct TrajArgs {
    /// Built-in name (loop, figure8, uloop), a CSV file, or a name in --tracks-dir.
    pub track: String,
    #[command(flatten)]
    pub reference: ReferenceArgs,
    /// Infeasible only: lap time instead of a speed, s.
    #[arg(long, conflicts_with = "speed")]
    pub lap_time: Option<f64>,
    /// Feasible only: friction coefficient of the curvature limit sqrt(mu g / |kappa|) (implies
    /// --limit friction).
    #[arg(long, conflicts_with = "alat")]
    pub mu: Option<f64>,
    /// Feasible only: lateral acceleration limit a_lat, m/s², the curvature limit sqrt(a_lat /
    /// |kappa|) (implies --limit friction; 0.8 mu g is --alat 8.23 for mu 1.0489).
    #[arg(long)]
    pub alat: Option<f64>,
    /// Feasible only: which curvature speed limit applies (default: dynamic, the calibrated
    /// limit x0.9 that `kfc run`, kfc-car and Python use; friction with --mu or --alat).
    #[arg(long, value_enum)]
    pub limit: Option<LimitArg>,
    /// Sample rate of the written trajectory, Hz.
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Write the sampled trajectory as CSV here (`-` for stdout).
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: Option<PathBuf>,
}

/// What `kfc traj` reports.
#[derive(Serialize)]
pub struct TrajSummary {
    /// Track name.
    pub track: String,
    /// feasible or infeasible.
    pub kind: Kind,
    /// Path length, m.
    pub length_m: f64,
    /// Lap time, s.
    pub lap_time_s: f64,
    /// Lowest speed of the samples, m/s.
    pub v_min_mps: f64,
    /// Highest speed of the samples, m/s.
    pub v_max_mps: f64,
    /// Distance over lap time, m/s.
    pub v_mean_mps: f64,
    /// Number of samples written.
    pub samples: usize,
    /// Waypoints where the curvature limit was below u_min and u_min was used.
    pub floored_waypoints: usize,
    /// Feasible: the curvature speed limit used and its speed factor.
    pub limit: Option<String>,
}

/// Build the trajectory the arguments describe.
///
/// # Errors
/// Track and trajectory errors, and argument values out of range.
pub fn build(ctx: &Ctx, args: &TrajArgs) -> Result<Trajectory, Box<dyn std::error::Error>> {
    let kind = args.reference.require_kind(args.reference.speed.is_some() || args.lap_time.is_some())?;
    let spec = args.reference.apply(ReferenceSpec { track: args.track.clone(), ..ReferenceSpec::default() });
    spec.validate()?;
    let track = Track::resolve(&args.track, ctx.tracks_dir.as_deref())?;
    let traj = match (kind, args.reference.speed, args.lap_time) {
        (Kind::Samples, ..) => {
            let file = spec.reference.as_deref().ok_or("--reference is missing")?;
            Trajectory::from_samples(&track.name, &Samples::load_csv(file)?)?
        }
        (Kind::Raceline, ..) => {
            let line = Track::resolve_raceline(&args.track, ctx.tracks_dir.as_deref())?;
            Trajectory::raceline(&line, &track.name, spec.speed_scale)?
        }
        (Kind::Infeasible, _, Some(lap)) => Trajectory::infeasible_lap_time(&track, lap)?,
        (Kind::Infeasible, Some(v), None) => Trajectory::infeasible(&track, v)?,
        (Kind::Feasible, Some(v), None) => {
            let settings = FeasibleSettings {
                v_max_mps: v,
                a_max_mps2: spec.a_max_mps2,
                u_min_mps: spec.u_min_mps,
                ..FeasibleSettings::default()
            };
            let given = args.mu.is_some() || args.alat.is_some();
            let limit = args.limit.unwrap_or(if given { LimitArg::Friction } else { LimitArg::Dynamic });
            let planned = |plant| -> Result<Trajectory, Box<dyn std::error::Error>> {
                if given {
                    return Err("--mu and --alat apply to --limit friction only".into());
                }
                let limit = kfc_stack::planner::feasible_limit(plant, &kfc_stack::StackConfig::default())?;
                Ok(Trajectory::feasible(&track, &settings, limit.as_ref())?)
            };
            match limit {
                LimitArg::Dynamic => planned(PlantKind::Dynamic)?,
                LimitArg::Kinematic => planned(PlantKind::Kinematic)?,
                LimitArg::Friction => match args.alat {
                    Some(a_lat_mps2) => {
                        let limit = LateralLimit { a_lat_mps2 };
                        limit.validate()?;
                        Trajectory::feasible(&track, &settings, &limit)?
                    }
                    None => {
                        let limit = FrictionLimit { mu: args.mu.unwrap_or(FrictionLimit::default().mu) };
                        limit.validate()?;
                        Trajectory::feasible(&track, &settings, &limit)?
                    }
                },
                LimitArg::None if given => return Err("--mu and --alat apply to --limit friction only".into()),
                LimitArg::None => Trajectory::feasible(&track, &settings, &NoLimit)?,
            }
        }
        (Kind::Feasible, _, Some(_)) => return Err("--lap-time applies to --kind infeasible only".into()),
        (_, None, None) => return Err("give --speed (or --lap-time for infeasible)".into()),
    };
    Ok(traj)
}

/// A sample time with as many decimals as the rate needs (2 at 100 Hz), more for a closing
/// sample between the grid's times.
fn format_time(t: f64, dt: f64) -> String {
    let grid = (t / dt).round() * dt;
    let decimals = (-(dt.log10()).floor()).clamp(0.0, 9.0) as usize;
    if (t - grid).abs() < 1e-9 { format!("{t:.decimals$}") } else { format!("{t:.9}") }
}

/// The most rows `kfc traj` writes (about 1 GB of CSV).
const MAX_ROWS: f64 = 1e7;

/// `--rate`: in (0, 10000] Hz (a sample every 0.1 ms at most; the loop runs at 100 Hz).
///
/// # Errors
/// A message naming the flag, the value and the range.
pub fn check_rate(rate_hz: f64) -> Result<(), String> {
    if rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 10_000.0 {
        Ok(())
    } else {
        Err(format!("--rate must be in (0, 10000] Hz, got {rate_hz}"))
    }
}

/// The rows a lap of `lap_time_s` at `rate_hz` writes: at most [`MAX_ROWS`].
///
/// # Errors
/// A message with the lap time, the rate and the rows.
pub fn check_rows(lap_time_s: f64, rate_hz: f64) -> Result<(), String> {
    let rows = lap_time_s * rate_hz;
    if rows.is_nan() || rows > MAX_ROWS {
        return Err(format!(
            "a lap of {lap_time_s:.0} s at {rate_hz} Hz is {rows:.0} rows, more than {MAX_ROWS:.0}: lower --rate"
        ));
    }
    Ok(())
}

/// The samples of `traj` every `dt` s as CSV, with the lap's closing sample at the lap time so
/// that the file reads back (`--reference`) as the closed lap it is; with the count of rows and
/// the lowest and highest speed.
fn samples_csv(traj: &Trajectory, dt: f64) -> (String, usize, f64, f64) {
    let steps = (traj.lap_time_s() / dt).floor() as usize;
    let closing = traj.lap_time_s() - steps as f64 * dt > 1e-9 * dt.max(1.0);
    let n = steps + 1 + usize::from(closing);
    let mut csv = String::with_capacity(n * 120);
    csv.push_str("t_s,x_m,y_m,vx_mps,vy_mps,ax_mps2,ay_mps2,theta_rad,v_mps,kappa_radpm\n");
    let (mut vmin, mut vmax) = (f64::INFINITY, 0.0f64);
    let mut cursor = traj.cursor();
    for k in 0..n {
        let t = if k > steps { traj.lap_time_s() } else { k as f64 * dt };
        let s = if k > steps { traj.sample(t) } else { traj.sample_with(&mut cursor, t) };
        let v = s.speed_mps();
        vmin = vmin.min(v);
        vmax = vmax.max(v);
        let _ = writeln!(
            csv,
            "{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
            format_time(t, dt),
            s.x_m,
            s.y_m,
            s.vx_mps,
            s.vy_mps,
            s.ax_mps2,
            s.ay_mps2,
            s.heading_rad(),
            v,
            s.curvature_radpm()
        );
    }
    (csv, n, vmin, vmax)
}

/// Run `kfc traj`.
pub fn run(ctx: &Ctx, args: TrajArgs) -> CmdResult {
    check_rate(args.rate)?;
    let traj = build(ctx, &args)?;
    let dt = 1.0 / args.rate;
    check_rows(traj.lap_time_s(), args.rate)?;
    let (csv, n, vmin, vmax) = samples_csv(&traj, dt);
    let summary = TrajSummary {
        track: traj.name().to_string(),
        kind: traj.kind(),
        length_m: traj.length_m(),
        lap_time_s: traj.lap_time_s(),
        v_min_mps: vmin,
        v_max_mps: vmax,
        v_mean_mps: traj.length_m() / traj.lap_time_s(),
        samples: n,
        floored_waypoints: traj.profile().floored_waypoints().len(),
        limit: traj.limit().map(|l| l.to_string()),
    };
    if summary.floored_waypoints > 0 {
        eprintln!(
            "warning: at {} waypoint(s) the bend is tighter than full lock or the curvature limit is below --umin {} m/s; u_min was used there",
            summary.floored_waypoints,
            args.reference.umin.unwrap_or(ReferenceSpec::default().u_min_mps)
        );
    }
    let to_stdout = args.output.as_deref().is_some_and(|p| p.as_os_str() == "-");
    match &args.output {
        Some(_) if to_stdout => print!("{csv}"),
        Some(path) => output::write_atomically(path, csv.as_bytes())?,
        None => {}
    }
    if ctx.json && !to_stdout {
        output::print_json(&summary)?;
    } else {
        let text = format!(
            "{} {} trajectory: {:.1} m, lap {:.2} s, speed {:.2} .. {:.2} m/s, mean {:.2} m/s ({} samples at {} Hz)",
            summary.track,
            summary.kind,
            summary.length_m,
            summary.lap_time_s,
            summary.v_min_mps,
            summary.v_max_mps,
            summary.v_mean_mps,
            summary.samples,
            args.rate
        );
        let text = match &summary.limit {
            Some(l) => format!("{text}; limit: {l}"),
            None => text,
        };
        if to_stdout { eprintln!("{text}") } else { println!("{text}") }
    }
    Ok(())
}
