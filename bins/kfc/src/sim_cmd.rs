//! `kfc run`, `kfc grid`, `kfc compare`, `kfc calibrate`: closed-loop experiments.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use kfc_sim::PaperGrid;
use kfc_sim::{Cell, CellRun, ControllerKind, Overrides, Sensing, SimConfig, Summary, run_cell};
use kfc_stack::args::{ControllerArgs, ReferenceArgs, RunSpecArgs};
use kfc_stack::{ReferenceSpec, RunSpec};
use kfc_trajectory::{Kind, Track};

use crate::{CmdResult, Ctx, output};

/// Options shared by the experiment commands: configuration and overrides.
#[derive(Args, Clone)]
pub struct SimOpts {
    /// TOML file with `[vehicle]`, `[kfc]`, `[nmpc]`, `[kfc_path]`, `[fallback]`, `[run]` sections
    /// and top-level `limit_speed_factor`, `sensing`, `plant_mu_scale`, `noise`, `delay_steps` (all
    /// optional; unknown fields are errors).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Measurement noise off (default: the plant's; none on the kinematic plant).
    #[arg(long)]
    pub no_noise: bool,
    /// Actuator delay in control periods (default: the plant's; 0 kinematic, 1 dynamic).
    #[arg(long)]
    pub delay_steps: Option<u32>,
    /// Noise and delay preset: `default` (the plant's) or `realistic` (a real car's particle
    /// filter: 3 cm, 0.01 rad, 0.05 m/s, a 2 cm bias wandering over 0.5 s, 3 periods of delay,
    /// on either plant); --no-noise and --delay-steps win over it (default: the
    /// configuration's, `default`).
    #[arg(long)]
    pub sensing: Option<Sensing>,
    /// Multiplies the dynamic plant's friction μ only, in (0, 2]; the controllers and the
    /// feasible reference keep the nominal car (default: the configuration's, 1).
    #[arg(long, value_name = "F", value_parser = parse_plant_mu_scale)]
    pub plant_mu_scale: Option<f64>,
}

/// `--plant-mu-scale`: a number the simulator accepts as a friction scale.
fn parse_plant_mu_scale(s: &str) -> Result<f64, String> {
    let scale: f64 = s.parse().map_err(|e| format!("{e}"))?;
    kfc_sim::check_plant_mu_scale(scale).map_err(|e| e.to_string())
}

impl SimOpts {
    /// The configuration: the TOML file if given (every section checked, see
    /// [`SimConfig::load`]), then the flags.
    ///
    /// # Errors
    /// A message naming the file, the line, the section and the field.
    pub fn config(&self) -> Result<SimConfig, Box<dyn std::error::Error>> {
        let config = match &self.config {
            Some(path) => SimConfig::load(path)?,
            None => SimConfig::default(),
        };
        let overrides = Overrides {
            no_noise: self.no_noise,
            delay_steps: self.delay_steps,
            sensing: self.sensing,
            plant_mu_scale: self.plant_mu_scale,
        };
        Ok(config.overridden(&overrides)?)
    }
}

/// `kfc run` arguments.
#[derive(Args)]
pub struct RunArgs {
    /// Built-in name (loop, figure8, uloop), a CSV file, or a name in --tracks-dir.
    #[arg(long)]
    pub track: String,
    #[command(flatten)]
    pub controller: ControllerArgs,
    #[command(flatten)]
    pub reference: ReferenceArgs,
    #[command(flatten)]
    pub run: RunSpecArgs,
    /// Write the per-step trace of the first run as CSV here.
    #[arg(long, value_name = "FILE")]
    pub trace: Option<PathBuf>,
    #[command(flatten)]
    pub sim: SimOpts,
}

/// Run `kfc run`.
pub fn run(ctx: &Ctx, args: RunArgs) -> CmdResult {
    let cell = cell_of(ctx, &args)?;
    let config = args.sim.config()?;
    let track = Track::resolve(&args.track, ctx.tracks_dir.as_deref())?;
    let (summary, _, trace) = CellRun::new(&cell, &track, &config)?.run_all(args.trace.is_some())?;
    if let (Some(path), Some(tr)) = (&args.trace, trace) {
        output::write_atomically(path, trace_csv(&tr).as_bytes())?;
    }
    if ctx.json {
        output::print_json(&summary)?;
    } else {
        print_table(&[summary]);
    }
    Ok(())
}

/// The cell `kfc run` runs ([`RunSpec::default`] and the flags), its race line found.
///
/// # Errors
/// No --kind (or --reference), no --speed for a planned kind, a field out of range, or a race
/// line that is not found.
pub fn cell_of(ctx: &Ctx, args: &RunArgs) -> Result<Cell, Box<dyn std::error::Error>> {
    args.reference.require_kind(args.reference.speed.is_some())?;
    // Race lines and samples carry their own speeds: the summary reports their top speed.
    let base = ReferenceSpec { track: args.track.clone(), speed_mps: 0.0, ..ReferenceSpec::default() };
    let run = RunSpec { reference: args.reference.apply(base), ..RunSpec::default() };
    let mut cell = Cell::of(args.run.apply(args.controller.apply(run)));
    cell.validate()?;
    cell.run.reference.validate()?;
    cell.resolve_reference(ctx.tracks_dir.as_deref())?;
    Ok(cell)
}

fn trace_csv(tr: &kfc_sim::Trace) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "t_s,x_m,y_m,theta_rad,v_mps,ref_x_m,ref_y_m,ref_v_mps,cmd_speed_mps,cmd_steer_rad,steer_rad,err_t_m,err_p_m,err_c_m,step_ns,\
         err_along_m,err_cross_m,cmd_steer_rate_radps\n",
    );
    for i in 0..tr.t_s.len() {
        let _ = writeln!(
            s,
            "{:.2},{:.5},{:.5},{:.5},{:.4},{:.5},{:.5},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{},{:.5},{:.5},{:.5}",
            tr.t_s[i],
            tr.x_m[i],
            tr.y_m[i],
            tr.theta_rad[i],
            tr.v_mps[i],
            tr.ref_x_m[i],
            tr.ref_y_m[i],
            tr.ref_v_mps[i],
            tr.cmd_speed_mps[i],
            tr.cmd_steer_rad[i],
            tr.steer_rad[i],
            tr.err_t_m[i],
            tr.err_p_m[i],
            tr.err_c_m[i],
            tr.step_ns[i],
            tr.err_along_m[i],
            tr.err_cross_m[i],
            tr.cmd_steer_rate_radps[i]
        );
    }
    s
}

/// `kfc grid` arguments.
#[derive(Args)]
pub struct GridArgs {
    /// The paper's Tables I-IV (give it, or --tables).
    #[arg(long)]
    pub paper: bool,
    /// Controllers, comma separated (default: kfc,nmpc).
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    #[command(flatten)]
    pub run: RunSpecArgs,
    /// Only these tables (comma separated: I,II,III,IV, R for the race lines of the four large
    /// tracks at speed scales 0.8, 0.9, 1.0, and X for every `*.csv` of --references; default
    /// I-IV).
    #[arg(long, value_delimiter = ',')]
    pub tables: Vec<String>,
    /// Table X's folder of reference CSVs (`t_s,x_m,y_m`), each run on the track its file name
    /// begins with (up to the first `_`: `Oschersleben_feasible_12.csv` on Oschersleben).
    #[arg(long, value_name = "DIR", env = kfc_stack::REFERENCES_DIR_ENV)]
    pub references: Option<PathBuf>,
    /// Feasible a_max of Tables I and III, m/s² (default: the paper's, 2 on Table I and 0.5 on
    /// Table III).
    #[arg(long)]
    pub amax: Option<f64>,
    /// NMPC horizons N to sweep, comma separated (default: the configuration's).
    #[arg(long, value_delimiter = ',')]
    pub nmpc_n: Vec<usize>,
    /// NMPC prediction steps dt to sweep, s, comma separated (default: the configuration's).
    #[arg(long, value_delimiter = ',')]
    pub nmpc_dt: Vec<f64>,
    /// Worker threads (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Print the paper-comparable CSV instead of a table.
    #[arg(long, conflicts_with = "json")]
    pub csv: bool,
    /// Print a markdown report with the paper's numbers beside ours.
    #[arg(long, conflicts_with_all = ["json", "csv"])]
    pub markdown: bool,
    /// Print a markdown summary per table and controller (the README's summary table).
    #[arg(long, conflicts_with_all = ["json", "csv", "markdown"])]
    pub summary: bool,
    /// Leave the compute-time fields out of `--json`, so the same seed gives byte-identical JSON
    /// (`--csv`, `--markdown` and `--summary` never have them; the text table keeps them).
    #[arg(long)]
    pub no_timing: bool,
    #[command(flatten)]
    pub sim: SimOpts,
}

/// Run `kfc grid`.
pub fn grid(ctx: &Ctx, args: GridArgs) -> CmdResult {
    if !args.paper && args.tables.is_empty() {
        return Err("give --paper (the paper's Tables I-IV) or --tables (I, II, III, IV, R, X)".into());
    }
    let config = args.sim.config()?;
    let defaults = PaperGrid::default();
    let mut spec = PaperGrid {
        controllers: if args.controllers.is_empty() { defaults.controllers.clone() } else { args.controllers.clone() },
        plant: args.run.plant.unwrap_or(defaults.plant),
        runs: args.run.runs.unwrap_or(defaults.runs),
        seed: args.run.seed.unwrap_or(defaults.seed),
        start: args.run.start.unwrap_or(defaults.start),
        nmpc_horizons: args.nmpc_n.clone(),
        nmpc_dts_s: args.nmpc_dt.clone(),
        references: args.references.clone(),
        ..defaults
    };
    if let Some(a) = args.amax {
        spec = spec.with_a_max(a);
    }
    let cells = spec.cells_of(&args.tables, ctx.tracks_dir.as_deref()).map_err(|e| format!("--tables: {e}"))?;
    if cells.iter().all(|c| !matches!(c.run.controller, ControllerKind::Nmpc | ControllerKind::NmpcFallback))
        && !(args.nmpc_n.is_empty() && args.nmpc_dt.is_empty())
    {
        return Err("--nmpc-n / --nmpc-dt sweep the NMPC: add nmpc to --controllers".into());
    }
    if args.jobs == Some(0) {
        return Err("--jobs must be at least 1 (worker threads)".into());
    }
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let bar = ProgressBar::new(cells.len() as u64);
    if std::io::stderr().is_terminal() {
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} cells {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
    } else {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let started = Instant::now();
    let summaries =
        kfc_sim::run_grid(&cells, ctx.tracks_dir.as_deref(), &config, jobs, &|done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    print_grid(ctx, &args, &spec, &summaries)?;
    eprintln!("grid: {} cells x {} runs in {wall:.1} s wall time on {jobs} thread(s)", cells.len(), spec.runs);
    Ok(())
}

/// `kfc grid`'s output: JSON (without the timing fields with --no-timing), the summary, the
/// markdown report beside the paper's numbers, the CSV, or the text table.
fn print_grid(ctx: &Ctx, args: &GridArgs, spec: &PaperGrid, summaries: &[Summary]) -> CmdResult {
    if ctx.json {
        let mut values = serde_json::to_value(summaries)?;
        if args.no_timing
            && let Some(list) = values.as_array_mut()
        {
            for v in list.iter_mut().filter_map(|v| v.as_object_mut()) {
                for k in ["step_us_median", "step_us_p99", "step_us_max"] {
                    v.remove(k);
                }
            }
        }
        output::print_json(&values)?;
    } else if args.summary {
        print!("{}", kfc_sim::summary_report(summaries));
    } else if args.markdown {
        let paper = kfc_sim::paper_rows(kfc_sim::PAPER_TABLES_CSV);
        if summaries.iter().all(|s| s.table.as_deref() == Some(kfc_sim::REFERENCES_TABLE)) {
            println!(
                "Table X (mean over {} run(s), {} plant): the references of {}; errors in m, steering rate in rad/s; ✗ = did not complete the lap.\n",
                spec.runs,
                spec.plant,
                spec.references.as_deref().map_or("-".into(), |d| d.display().to_string())
            );
        } else {
            println!(
                "Our results (mean over {} run(s), {} plant) beside the paper's: rmse_t / rmse_p / ε in m; ✗ = did not complete the lap.\n",
                spec.runs, spec.plant
            );
        }
        print!("{}", kfc_sim::markdown_report(summaries, &paper));
    } else if args.csv {
        println!("{}", kfc_sim::CSV_HEADER);
        for s in summaries {
            println!("{}", kfc_sim::csv_row(s));
        }
    } else {
        print_table(summaries);
    }
    Ok(())
}

/// `kfc compare` arguments: every controller on one reference, by default a feasible figure 8
/// at V_max 5 m/s with a_max 0.5 m/s², 3 runs each.
#[derive(Args)]
pub struct CompareArgs {
    /// Track (default: the built-in figure 8).
    #[arg(long, default_value = "figure8")]
    pub track: String,
    #[command(flatten)]
    pub reference: ReferenceArgs,
    #[command(flatten)]
    pub run: RunSpecArgs,
    /// Controllers, comma separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    #[command(flatten)]
    pub sim: SimOpts,
}

/// `kfc compare`'s base run: the figure 8 preset on `track`.
fn compare_preset(track: &str) -> RunSpec {
    let reference = ReferenceSpec { a_max_mps2: 0.5, ..ReferenceSpec::new(track, Kind::Feasible, 5.0) };
    RunSpec { reference, runs: 3, ..RunSpec::default() }
}

/// Run `kfc compare`.
pub fn compare(ctx: &Ctx, args: CompareArgs) -> CmdResult {
    let mut base = args.run.apply(compare_preset(&args.track));
    base.reference = args.reference.apply(base.reference);
    let config = args.sim.config()?;
    let track = Track::resolve(&args.track, ctx.tracks_dir.as_deref())?;
    let controllers = if args.controllers.is_empty() { ControllerKind::ALL.to_vec() } else { args.controllers.clone() };
    let mut out = Vec::new();
    for controller in controllers {
        let mut cell = Cell::of(RunSpec { controller, ..base.clone() });
        cell.validate()?;
        cell.resolve_reference(ctx.tracks_dir.as_deref())?;
        out.push(run_cell(&cell, &track, &config)?.0);
    }
    if ctx.json {
        output::print_json(&out)?;
    } else {
        let s = &out[0];
        println!(
            "{} {} trajectory at {} m/s on the {} plant, {} run(s) per controller, 100 Hz:\n",
            s.track, s.kind, s.speed_mps, s.plant, s.runs
        );
        print_table(&out);
    }
    Ok(())
}

/// A number with at most two decimals and no trailing zeros (`6.0048` → `6`, `7.25` → `7.25`).
fn short(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A readable table of summaries.
pub fn print_table(rows: &[Summary]) {
    println!(
        "{:<5} {:<13} {:<10} {:>5} {:<24} {:>6} {:>15} {:>15} {:>15} {:>8} {:>9} {:>8} {:>8}",
        "table",
        "track",
        "kind",
        "speed",
        "controller",
        "done",
        "rmse_t m",
        "rmse_p m",
        "eps m",
        "lap s",
        "step µs",
        "p99 µs",
        "max µs"
    );
    for s in rows {
        println!(
            "{:<5} {:<13} {:<10} {:>5} {:<24} {:>6} {:>7.4} ±{:<6.4} {:>7.4} ±{:<6.4} {:>7.4} ±{:<6.4} {:>8} {:>9.2} {:>8.2} {:>8.1}",
            s.table.as_deref().unwrap_or("-"),
            s.track,
            s.kind.as_str(),
            short(s.speed_mps),
            match (s.nmpc_horizon, s.nmpc_dt_s) {
                (Some(n), Some(dt)) => format!("{} N{n}/{dt}", s.controller),
                _ => s.controller.clone(),
            },
            format!("{}/{}", s.completed_runs, s.runs),
            s.rmse_t_m_mean,
            s.rmse_t_m_std,
            s.rmse_p_m_mean,
            s.rmse_p_m_std,
            s.eps_m_mean,
            s.eps_m_std,
            s.lap_time_s_mean.map(|v| format!("{v:.2}")).unwrap_or_else(|| "-".into()),
            s.step_us_median,
            s.step_us_p99,
            s.step_us_max
        );
    }
}

/// `kfc calibrate` arguments: the car only. The calibration drives steady full-lock arcs on the
/// noise-free dynamic plant, so the noise and delay options of the other commands
/// (`--no-noise`, `--delay-steps`, `--sensing`) have no meaning here and are usage errors.
#[derive(Args)]
pub struct CalibrateArgs {
    /// TOML file whose `[vehicle]` section is the car to calibrate (the other sections are
    /// checked and not used).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Multiplies the calibrated car's friction μ, in (0, 2]: the arcs of a car on a more or
    /// less slippery floor (default: the configuration's, 1).
    #[arg(long, value_name = "F", value_parser = parse_plant_mu_scale)]
    pub plant_mu_scale: Option<f64>,
    /// Print only the fit, as the `[calibrated_limit]` section of a `car.toml` or `--config`
    /// file (the car then plans feasible references with it and simulates nothing).
    #[arg(long)]
    pub toml: bool,
}

/// Run `kfc calibrate`.
pub fn calibrate(ctx: &Ctx, args: CalibrateArgs) -> CmdResult {
    let opts = SimOpts {
        config: args.config,
        no_noise: false,
        delay_steps: None,
        sensing: None,
        plant_mu_scale: args.plant_mu_scale,
    };
    let config = opts.config()?;
    let vehicle =
        kfc_sim::DynamicParams { mu: config.stack.vehicle.mu * config.plant_mu_scale, ..config.stack.vehicle };
    let result = kfc_sim::calibrate(&vehicle, &kfc_sim::CalibrationSettings::default())?;
    if args.toml {
        #[derive(serde::Serialize)]
        struct Section {
            calibrated_limit: kfc_trajectory::HyperbolaLimit,
        }
        print!("{}", toml::to_string(&Section { calibrated_limit: result.fit })?);
    } else if ctx.json {
        output::print_json(&result)?;
    } else {
        println!("{}", serde_json::to_string_pretty(&result)?);
    }
    Ok(())
}
