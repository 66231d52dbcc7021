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
    #[arg(long, global = true, env = "KFC_TRACKS_DIR", value_name = "DIR")]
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
            eprintln!("error: {e}");
            let mut source = std::error::Error::source(e.as_ref());
            while let Some(s) = source {
                eprintln!("  caused by: {s}");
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
