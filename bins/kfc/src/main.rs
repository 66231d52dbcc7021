//! `kfc`: the command line of the KFC racing stack.

mod log_cmd;
mod output;
mod sim_cmd;
mod track_cmd;
mod traj_cmd;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Kinematic Flat Controller racing stack: tracks, reference trajectories, closed-loop runs.
#[derive(Parser)]
#[command(name = "kfc", version, about, propagate_version = true)]
struct Cli {
    /// Print machine-readable JSON on stdout instead of text.
    #[arg(long, global = true)]
    json: bool,
    /// Directory where track names are looked up as `<Name>_centerline.csv`
    /// (the layout of the f1tenth_racetracks repository).
    #[arg(long, global = true, env = kfc_stack::TRACKS_DIR_ENV, value_name = "DIR")]
    tracks_dir: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Track information, listing and export.
    Track {
        #[command(subcommand)]
        command: track_cmd::TrackCommand,
    },
    /// Build a reference trajectory and write it at a fixed rate over one lap.
    Traj(traj_cmd::TrajArgs),
    /// Closed-loop runs of one controller on one track, with the paper's metrics.
    Run(Box<sim_cmd::RunArgs>),
    /// The paper's experiment grid (Tables I-IV), mean and std per cell.
    Grid(Box<sim_cmd::GridArgs>),
    /// The controllers side by side on one track: metrics and compute time per step.
    Compare(sim_cmd::CompareArgs),
    /// The paper's calibration experiment on the dynamic plant: full-lock arcs, fitted u_max(kappa).
    Calibrate(sim_cmd::CalibrateArgs),
    /// MCAP logs of kfc-car: the paper's metrics from a log.
    Log {
        #[command(subcommand)]
        command: log_cmd::LogCommand,
    },
}

/// Context shared by every command.
pub struct Ctx {
    /// `--json` was given.
    pub json: bool,
    /// `--tracks-dir` / `$KFC_TRACKS_DIR`.
    pub tracks_dir: Option<PathBuf>,
}

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    let cli = Cli::parse();
    let ctx = Ctx { json: cli.json, tracks_dir: cli.tracks_dir };
    let result = match cli.command {
        Command::Track { command } => track_cmd::run(&ctx, command),
        Command::Traj(args) => traj_cmd::run(&ctx, args),
        Command::Run(args) => sim_cmd::run(&ctx, *args),
        Command::Grid(args) => sim_cmd::grid(&ctx, *args),
        Command::Compare(args) => sim_cmd::compare(&ctx, args),
        Command::Calibrate(args) => sim_cmd::calibrate(&ctx, args),
        Command::Log { command } => log_cmd::run(&ctx, command),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let mut said = e.to_string();
            eprintln!("error: {said}");
            let mut source = std::error::Error::source(e.as_ref());
            while let Some(s) = source {
                // A cause that the message above already quotes is not repeated.
                let text = s.to_string();
                if !said.contains(&text) {
                    eprintln!("  caused by: {text}");
                    said = text;
                }
                source = s.source();
            }
            ExitCode::FAILURE
        }
    }
}

/// A closed stdout (`kfc traj ... -o - | head -1`) ends the command quietly, as `head` expects:
/// the default action of SIGPIPE, which the Rust runtime otherwise ignores (and `println!`
/// then panics on the write error).
#[allow(unsafe_code)]
fn quiet_on_closed_stdout() {
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to its default at start-up, before any thread runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Result of a command; only `main` boxes errors.
pub type CmdResult = Result<(), Box<dyn std::error::Error>>;

/// The numeric flags through clap and the commands' own checks, without spawning the binary:
/// random values give a reference (or a ready run) or an error, never a panic, in bounded time.
#[cfg(test)]
mod flag_ranges {
    use std::time::{Duration, Instant};

    use proptest::prelude::*;

    use super::*;

    /// Numbers as a user types them: anything `f64` prints, powers of ten, integers, and the
    /// values the issue tried (`1e-300`, `4294967295`, NaN).
    fn number() -> impl Strategy<Value = String> {
        prop_oneof![
            any::<f64>().prop_map(|v| v.to_string()),
            (-320i32..320).prop_map(|e| format!("1e{e}")),
            (-1e3..1e3f64).prop_map(|v| format!("{v:.3}")),
            any::<i64>().prop_map(|v| v.to_string()),
            (0u32..2000).prop_map(|v| v.to_string()),
            Just("NaN".to_string()),
            Just("-inf".to_string()),
            Just("4294967295".to_string()),
        ]
    }

    /// A value in `lo..hi` (where the flag works) three times in four, else any [`number`].
    fn around(lo: f64, hi: f64) -> impl Strategy<Value = String> {
        prop_oneof![3 => (lo..hi).prop_map(|v| v.to_string()), 1 => number()]
    }

    /// Counts as a user types them: small ones three times in four, else any `u32` or `i64`
    /// (clap refuses what does not fit).
    fn count(lo: u32, hi: u32) -> impl Strategy<Value = String> {
        prop_oneof![
            6 => (lo..hi).prop_map(|v| v.to_string()),
            1 => any::<u32>().prop_map(|v| v.to_string()),
            1 => any::<i64>().prop_map(|v| v.to_string()),
        ]
    }

    #[test]
    fn every_command_line_is_well_formed() {
        // clap's own checks of every subcommand (unique argument and group names, ...).
        <Cli as clap::CommandFactory>::command().debug_assert();
    }

    fn ctx() -> Ctx {
        Ctx { json: false, tracks_dir: None }
    }

    fn budget(start: Instant) -> bool {
        start.elapsed() < Duration::from_secs(5)
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

        #[test]
        fn traj_flags_give_a_reference_or_an_error(
            feasible in any::<bool>(),
            speed in around(0.01, 30.0), rate in around(1.0, 2000.0), amax in around(0.1, 20.0),
            umin in around(0.0, 2.0), mu in around(0.05, 3.0),
        ) {
            let kind = if feasible { "feasible" } else { "infeasible" };
            let argv = [
                "kfc".to_string(), "traj".into(), "loop".into(), "--kind".into(), kind.into(),
                format!("--speed={speed}"), format!("--rate={rate}"), format!("--amax={amax}"),
                format!("--umin={umin}"), format!("--mu={mu}"), "-o".into(), "-".into(),
            ];
            // A value that is not a number is clap's usage error.
            let Ok(cli) = Cli::try_parse_from(&argv) else { return Ok(()) };
            let Command::Traj(args) = cli.command else { unreachable!("a traj command line") };
            let start = Instant::now();
            if traj_cmd::check_rate(args.rate).is_ok()
                && let Ok(traj) = traj_cmd::build(&ctx(), &args)
            {
                let lap = traj.lap_time_s();
                prop_assert!(lap.is_finite() && lap > 0.0, "{argv:?}: lap {lap}");
                if traj_cmd::check_rows(lap, args.rate).is_ok() {
                    prop_assert!(lap * args.rate <= 1e7);
                }
            }
            prop_assert!(budget(start), "{argv:?}");
        }

        #[test]
        fn run_flags_give_a_ready_run_or_an_error(
            kinematic in any::<bool>(), nmpc in any::<bool>(),
            speed in around(0.5, 8.0), amax in around(0.5, 6.0), umin in around(0.0, 1.0),
            scale in around(0.3, 2.0), delay in count(0, 6), runs in count(1, 4), nmpc_n in count(2, 40),
            nmpc_dt in around(0.01, 0.3),
        ) {
            let argv = [
                "kfc".to_string(), "run".into(), "--track".into(), "loop".into(), "--kind".into(), "feasible".into(),
                "--plant".into(), (if kinematic { "kinematic" } else { "dynamic" }).into(),
                "--controller".into(), (if nmpc { "nmpc" } else { "kfc-path" }).into(),
                format!("--speed={speed}"), format!("--amax={amax}"), format!("--umin={umin}"),
                format!("--plant-mu-scale={scale}"), format!("--delay-steps={delay}"), format!("--runs={runs}"),
                format!("--nmpc-n={nmpc_n}"), format!("--nmpc-dt={nmpc_dt}"),
            ];
            let Ok(cli) = Cli::try_parse_from(&argv) else { return Ok(()) };
            let Command::Run(args) = cli.command else { unreachable!("a run command line") };
            let start = Instant::now();
            let track = kfc_trajectory::Track::resolve("loop", None).unwrap();
            let ready = (|| -> Result<(), Box<dyn std::error::Error>> {
                let config = args.sim.config()?;
                config.check()?;
                let cell = sim_cmd::cell_of(&ctx(), &args)?;
                kfc_sim::CellRun::new(&cell, &track, &config)?;
                let config = cell.config(&config);
                config.run_settings(cell.run.plant).validate()?;
                config.controller(cell.run.controller)?;
                Ok(())
            })();
            if ready.is_ok() {
                prop_assert!(args.run.runs.is_some_and(|r| (1..=kfc_sim::MAX_RUNS).contains(&r)));
                prop_assert!(args.sim.delay_steps.is_none_or(|d| d <= 1000));
            }
            prop_assert!(budget(start), "{argv:?}");
        }
    }
}
