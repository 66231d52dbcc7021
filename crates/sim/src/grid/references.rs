//! Table X: the references of a folder, each file a reference of timed samples on the track its
//! name begins with, and its reports.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use kfc_stack::ReferenceSpec;
use kfc_trajectory::{Kind, Track};

use super::PaperGrid;
use crate::SimError;
use crate::experiment::{Cell, Summary};

/// The table of references from a folder ([`PaperGrid::reference_cells`]).
pub const REFERENCES_TABLE: &str = "X";

/// The track of a Table X reference file: its name up to the first `_` (the whole name
/// without `.csv` when it has none).
pub fn reference_track(file: &Path) -> String {
    let stem = file.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    stem.split('_').next().unwrap_or_default().to_string()
}

impl PaperGrid {
    /// The cells of Table X: every `*.csv` of `dir`, sorted by file name, as a reference of timed
    /// samples (`t_s,x_m,y_m`, [`kfc_trajectory::Samples`]) on the track its name begins with
    /// (the name up to its first `_`: `Oschersleben_feasible_12.csv` on `Oschersleben`,
    /// `loop_x.csv` on the built-in `loop`), looked up as every track is (built-in names, then
    /// `tracks_dir`), for each of the grid's controllers (and NMPC sweep), runs, seed, start and
    /// plant. Each file is read and checked here, so a bad one stops the grid before it runs.
    ///
    /// # Errors
    /// [`SimError::ReferencesDir`] when `dir` cannot be listed, [`SimError::NoReferences`] when
    /// it holds no CSV, [`SimError::ReferenceTrack`] naming a file whose track is unknown, and
    /// the samples' own error naming the file and line of a malformed one.
    pub fn reference_cells(&self, dir: &Path, tracks_dir: Option<&Path>) -> Result<Vec<Cell>, SimError> {
        let listing = |source| SimError::ReferencesDir { dir: dir.to_path_buf(), source };
        let mut files: Vec<PathBuf> = Vec::new();
        for entry in std::fs::read_dir(dir).map_err(listing)? {
            let path = entry.map_err(listing)?.path();
            if path.is_file() && path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv")) {
                files.push(path);
            }
        }
        files.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
        if files.is_empty() {
            return Err(SimError::NoReferences(dir.to_path_buf()));
        }
        let mut cells = Vec::new();
        for file in files {
            let track = reference_track(&file);
            if let Err(source) = Track::resolve(&track, tracks_dir) {
                return Err(SimError::ReferenceTrack { file, track, source: Box::new(source) });
            }
            kfc_trajectory::Samples::load_csv(&file)?;
            for &controller in &self.controllers {
                let reference =
                    ReferenceSpec { reference: Some(file.clone()), ..ReferenceSpec::new(&track, Kind::Samples, 0.0) };
                cells.push(self.cell(REFERENCES_TABLE, reference, controller));
            }
        }
        Ok(self.sweep_nmpc(cells))
    }
}

/// Table X in markdown: one row per reference and controller, in the grid's order: the
/// reference's name, track and lap time, the runs that completed, the lap time (and how far from
/// the reference's, in %), the means over the runs of rmse_t, its split along and across the
/// reference, rmse_p and ε (m), of the median steering command rate (rad/s) and of the shares of
/// steps at the steering rate limit and reversing (%); `✗` marks a cell whose runs did not all
/// complete the lap.
pub fn references_report(summaries: &[Summary]) -> String {
    let mut out = String::from(
        "| reference | track | reference lap s | controller | completed | lap s (Δ) | rmse_t | rmse_along | rmse_cross | \
         rmse_p | ε | steer rate rad/s | at rate limit | reversals |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in summaries {
        let lap = match s.lap_time_s_mean {
            Some(l) => format!("{l:.2} ({:+.2} %)", 100.0 * (l / s.ref_lap_time_s - 1.0)),
            None => "—".into(),
        };
        let done = if s.completed_runs == s.runs { "" } else { " ✗" };
        let _ = writeln!(
            out,
            "| {} | {} | {:.2} | {} | {}/{}{done} | {lap} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {:.1} % | {:.1} % |",
            s.reference_name.as_deref().unwrap_or("—"),
            s.track,
            s.ref_lap_time_s,
            controller_label(s),
            s.completed_runs,
            s.runs,
            s.rmse_t_m_mean,
            s.rmse_along_m_mean,
            s.rmse_cross_m_mean,
            s.rmse_p_m_mean,
            s.eps_m_mean,
            s.steer_rate_median_radps_mean,
            100.0 * s.steer_rate_limited_share_mean,
            100.0 * s.steer_reversal_share_mean,
        );
    }
    out
}

/// The controller of a summary, with its NMPC horizon and step when swept (`nmpc N20/0.05`).
fn controller_label(s: &Summary) -> String {
    match (s.nmpc_horizon, s.nmpc_dt_s) {
        (Some(n), Some(dt)) => format!("{} N{n}/{dt}", s.controller),
        _ => s.controller.clone(),
    }
}

/// The summary of Table X's cells per controller (the grid summary's columns and the new
/// metrics): the cells whose every run completed, the cells with a mean ε below 0.8 m, the means
/// over the cells of rmse_t, rmse_along, rmse_cross, rmse_p, ε (m), the worst lap time against
/// the reference's (%, completed cells), the means of the median steering rate (rad/s) and of
/// the shares at the rate limit and reversing (%), and the median over the cells of the median
/// compute time per step (µs).
pub(crate) fn references_summary(summaries: &[&Summary]) -> String {
    let mut groups: Vec<(String, Vec<&Summary>)> = Vec::new();
    for s in summaries {
        match groups.iter_mut().find(|(c, _)| *c == s.controller) {
            Some((_, v)) => v.push(s),
            None => groups.push((s.controller.clone(), vec![s])),
        }
    }
    let mut out = String::from(
        "| table | controller | completed | ε < 0.8 m | rmse_t | rmse_along | rmse_cross | rmse_p | ε | \
         lap vs reference, worst | steer rate rad/s | at rate limit | reversals | step µs |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for (i, (controller, rows)) in groups.iter().enumerate() {
        let n = rows.len() as f64;
        let mean = |f: fn(&Summary) -> f64| rows.iter().map(|s| f(s)).sum::<f64>() / n;
        let done = rows.iter().filter(|s| s.completed_runs == s.runs).count();
        let inside = rows.iter().filter(|s| s.eps_m_mean < 0.8).count();
        let lap = super::worst_lap_percent(rows);
        let mut steps: Vec<f64> = rows.iter().map(|s| s.step_us_median).collect();
        steps.sort_by(f64::total_cmp);
        let shown = if i == 0 { format!("{REFERENCES_TABLE} ({} cells)", rows.len()) } else { String::new() };
        let _ = writeln!(
            out,
            "| {shown} | {controller} | {done} | {inside} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {} | {:.3} | {:.1} % | {:.1} % | {:.2} |",
            mean(|s| s.rmse_t_m_mean),
            mean(|s| s.rmse_along_m_mean),
            mean(|s| s.rmse_cross_m_mean),
            mean(|s| s.rmse_p_m_mean),
            mean(|s| s.eps_m_mean),
            lap.map_or("—".into(), |d| format!("{d:+.2} %")),
            mean(|s| s.steer_rate_median_radps_mean),
            100.0 * mean(|s| s.steer_rate_limited_share_mean),
            100.0 * mean(|s| s.steer_reversal_share_mean),
            kfc_stack::metrics::quantile_sorted(&steps, 0.5)
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::ControllerKind;

    /// A fresh folder under the temp dir for one test.
    fn folder(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kfc-sim-x-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// One lap of the built-in loop at 2 m/s as timed samples every 0.05 s (the last row at the
    /// lap time, back at the start).
    fn loop_lap_csv() -> String {
        let track = Track::resolve("loop", None).unwrap();
        let traj = kfc_trajectory::Trajectory::infeasible(&track, 2.0).unwrap();
        let n = (traj.lap_time_s() / 0.05).ceil() as usize;
        let mut text = String::from("t_s,x_m,y_m\n");
        for k in 0..=n {
            let t = (k as f64 * 0.05).min(traj.lap_time_s());
            let s = traj.sample(t);
            let _ = writeln!(text, "{t:.4},{:.6},{:.6}", s.x_m, s.y_m);
        }
        text
    }

    fn grid(references: &Path) -> PaperGrid {
        PaperGrid {
            controllers: vec![ControllerKind::KfcPath, ControllerKind::Nmpc],
            runs: 2,
            seed: 7,
            references: Some(references.to_path_buf()),
            ..PaperGrid::default()
        }
    }

    #[test]
    fn the_track_is_the_file_name_up_to_its_first_underscore() {
        assert_eq!(reference_track(Path::new("/a/Oschersleben_feasible_12.csv")), "Oschersleben");
        assert_eq!(reference_track(Path::new("loop_x.csv")), "loop");
        assert_eq!(reference_track(Path::new("figure8.csv")), "figure8");
    }

    #[test]
    fn table_x_has_a_cell_per_csv_sorted_by_name_and_controller() {
        let dir = folder("cells");
        let lap = loop_lap_csv();
        for name in ["uloop_b.csv", "loop_a.csv", "figure8_c.CSV"] {
            std::fs::write(dir.join(name), &lap).unwrap();
        }
        std::fs::write(dir.join("notes.txt"), "not a reference").unwrap();
        let cells = grid(&dir).cells_of(&["x".to_string()], None).unwrap();
        let seen: Vec<(String, String, ControllerKind)> = cells
            .iter()
            .map(|c| {
                let file = c.run.reference.reference.as_ref().unwrap().file_name().unwrap();
                (file.to_string_lossy().into_owned(), c.run.reference.track.clone(), c.run.controller)
            })
            .collect();
        let expect = |f: &str, t: &str| {
            [(f.into(), t.into(), ControllerKind::KfcPath), (f.into(), t.into(), ControllerKind::Nmpc)]
        };
        let mut want = Vec::new();
        for (f, t) in [("figure8_c.CSV", "figure8"), ("loop_a.csv", "loop"), ("uloop_b.csv", "uloop")] {
            want.extend(expect(f, t));
        }
        assert_eq!(seen, want);
        for c in &cells {
            assert_eq!(c.table.as_deref(), Some(REFERENCES_TABLE));
            assert_eq!(c.run.reference.kind, Kind::Samples);
            assert_eq!((c.run.runs, c.run.seed), (2, 7));
        }
        // The paper's tables stay as they were beside X.
        let both = grid(&dir).cells_of(&["III".to_string(), "X".to_string()], None).unwrap();
        assert_eq!(both.len(), 6 + cells.len());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn table_x_refuses_a_missing_folder_an_empty_one_an_unknown_track_and_a_bad_file() {
        let none = PaperGrid { references: None, ..PaperGrid::default() };
        assert!(matches!(none.cells_of(&["X".to_string()], None), Err(SimError::NoReferencesDir)));
        let dir = folder("errors");
        let missing = dir.join("nowhere");
        let err = grid(&missing).cells_of(&["X".to_string()], None).unwrap_err();
        assert!(matches!(err, SimError::ReferencesDir { .. }) && err.to_string().contains("nowhere"), "{err}");
        let err = grid(&dir).reference_cells(&dir, None).unwrap_err();
        assert!(matches!(err, SimError::NoReferences(_)), "{err}");
        std::fs::write(dir.join("Atlantis_feasible_8.csv"), loop_lap_csv()).unwrap();
        let err = grid(&dir).reference_cells(&dir, None).unwrap_err();
        assert!(matches!(&err, SimError::ReferenceTrack { track, .. } if track == "Atlantis"), "{err}");
        assert!(err.to_string().contains("Atlantis_feasible_8.csv"), "{err}");
        std::fs::remove_file(dir.join("Atlantis_feasible_8.csv")).unwrap();
        std::fs::write(dir.join("loop_bad.csv"), "t_s,x_m,y_m\n0,0,0\n1,1,0\n0.5,2,0\n3,3,0\n").unwrap();
        let err = grid(&dir).reference_cells(&dir, None).unwrap_err().to_string();
        assert!(err.contains("loop_bad.csv:4"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_reports_name_each_reference_and_give_the_new_metrics() {
        let dir = folder("report");
        std::fs::write(dir.join("loop_lap.csv"), loop_lap_csv()).unwrap();
        let cells = PaperGrid { controllers: vec![ControllerKind::KfcPath], runs: 1, ..grid(&dir) }
            .cells_of(&["X".to_string()], None)
            .unwrap();
        let summaries = crate::run_grid(&cells, None, &crate::SimConfig::default(), 1, &|_, _| {}).unwrap();
        let s = &summaries[0];
        assert_eq!(s.reference_name.as_deref(), Some("loop_lap"));
        assert_eq!(s.completed_runs, 1, "{s:?}");
        assert!((s.rmse_along_m_mean.hypot(s.rmse_cross_m_mean) - s.rmse_t_m_mean).abs() < 1e-9, "{s:?}");
        assert!((0.0..=1.0).contains(&s.steer_rate_limited_share_mean), "{s:?}");
        let md = crate::markdown_report(&summaries, &[]);
        assert!(md.starts_with("| reference | track |") && md.contains("| loop_lap | Loop |"), "{md}");
        let summary = crate::summary_report(&summaries);
        assert!(summary.contains("| X (1 cells) | kfc-path |") && summary.contains("rmse_along"), "{summary}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
