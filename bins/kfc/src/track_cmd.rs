//! `kfc track ...`

use std::path::PathBuf;

use clap::Subcommand;
use kfc_trajectory::{Track, builtin};
use serde::Serialize;

use crate::{CmdResult, Ctx, output};

/// Track subcommands.
#[derive(Subcommand)]
pub enum TrackCommand {
    /// Name, points, length, widths and the largest curvature of a track.
    Info {
        /// Built-in name (loop, figure8, uloop), a CSV file, or a name in --tracks-dir.
        track: String,
    },
    /// List the built-in tracks.
    List,
    /// Write the built-in tracks as `<name>_centerline.csv` into a directory.
    Export {
        /// Target directory (created if missing).
        dir: PathBuf,
    },
}

/// What `kfc track info` reports.
#[derive(Serialize)]
pub struct TrackInfo {
    /// Track name.
    pub name: String,
    /// Number of centre-line points.
    pub points: usize,
    /// Arc length of the closed spline through the centre line, m.
    pub length_m: f64,
    /// Length of the closed centre-line polygon, m.
    pub polyline_length_m: f64,
    /// Smallest total width, m.
    pub min_width_m: f64,
    /// Largest total width, m.
    pub max_width_m: f64,
    /// Largest |curvature| of the spline, rad/m.
    pub max_kappa_radpm: f64,
}

/// Compute the info of a track.
pub fn info(track: &Track) -> TrackInfo {
    let spline = track.spline();
    let length_m = (0..spline.segments()).map(|i| spline.segment_length(i)).sum();
    let max_kappa = (0..spline.segments()).map(|i| spline.segment_max_abs_curvature_radpm(i)).fold(0.0, f64::max);
    let (min_width_m, max_width_m) = track.width_range_m();
    TrackInfo {
        name: track.name.clone(),
        points: track.points.len(),
        length_m,
        polyline_length_m: track.polyline_length_m(),
        min_width_m,
        max_width_m,
        max_kappa_radpm: max_kappa,
    }
}

/// Run a track subcommand.
pub fn run(ctx: &Ctx, cmd: TrackCommand) -> CmdResult {
    match cmd {
        TrackCommand::Info { track } => {
            let t = Track::resolve(&track, ctx.tracks_dir.as_deref())?;
            let i = info(&t);
            if ctx.json {
                output::print_json(&i)?;
            } else {
                println!("track       {}", i.name);
                println!("points      {}", i.points);
                println!("length      {:.1} m (polyline {:.1} m)", i.length_m, i.polyline_length_m);
                println!("width       {:.2} .. {:.2} m", i.min_width_m, i.max_width_m);
                println!("max |kappa| {:.3} rad/m (radius {:.2} m)", i.max_kappa_radpm, 1.0 / i.max_kappa_radpm);
            }
        }
        TrackCommand::List => {
            let infos: Vec<TrackInfo> = builtin::all().iter().map(info).collect();
            if ctx.json {
                output::print_json(&infos)?;
            } else {
                for i in infos {
                    println!("{:<8} {:>4} points {:>6.1} m", i.name, i.points, i.length_m);
                }
            }
        }
        TrackCommand::Export { dir } => {
            std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
            let mut written = Vec::new();
            for t in builtin::all() {
                let path = dir.join(format!("{}_centerline.csv", t.name));
                output::write_atomically(&path, t.to_centerline_csv().as_bytes())?;
                written.push(path.display().to_string());
            }
            if ctx.json {
                output::print_json(&written)?;
            } else {
                for p in written {
                    println!("wrote {p}");
                }
            }
        }
    }
    Ok(())
}
