//! Experiment grids: the paper's Tables I-IV, run in parallel, reported beside the paper; our
//! race lines (Table R) and references from a folder (Table X).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use kfc_stack::{MAX_RUNS, ReferenceSpec, RunSpec, SpecError};
use kfc_trajectory::{Kind, Track};

use crate::SimError;
use crate::experiment::{Cell, ControllerKind, PlantKind, SimConfig, Summary, run_cell};
use crate::runner::Start;

mod references;

pub use references::{REFERENCES_TABLE, reference_track, references_report};

/// The paper's track names for the built-in small tracks.
pub fn paper_track_name(name: &str) -> String {
    match name {
        "loop" => "Loop".into(),
        "figure8" => "Figure8".into(),
        "uloop" => "ULoop".into(),
        other => other.into(),
    }
}

/// Options of the paper grid.
#[derive(Clone, Debug)]
pub struct PaperGrid {
    /// Controllers to run (default kfc and nmpc, the paper's two).
    pub controllers: Vec<ControllerKind>,
    /// Plant (the paper's simulator was a dynamic car; default dynamic).
    pub plant: PlantKind,
    /// Runs per cell.
    pub runs: u32,
    /// Seed of the first run of every cell.
    pub seed: u64,
    /// Feasible a_max of Tables I, m/s² (the paper does not state it; default 2).
    pub a_max_large_mps2: f64,
    /// Feasible a_max of Table III, m/s² (the paper's 0.5 by default).
    pub a_max_small_mps2: f64,
    /// Start of every run.
    pub start: Start,
    /// NMPC horizons to sweep (empty: the configuration's).
    pub nmpc_horizons: Vec<usize>,
    /// NMPC prediction steps to sweep, s (empty: the configuration's).
    pub nmpc_dts_s: Vec<f64>,
    /// The folder of Table X's references, every `*.csv` of it a reference of timed samples
    /// (default none: Table X is then refused; the front ends default it to
    /// `$KFC_REFERENCES_DIR`, [`kfc_stack::references_dir`]).
    pub references: Option<PathBuf>,
}

impl Default for PaperGrid {
    fn default() -> Self {
        Self {
            controllers: vec![ControllerKind::Kfc, ControllerKind::Nmpc],
            plant: PlantKind::Dynamic,
            runs: 5,
            seed: 1,
            a_max_large_mps2: 2.0,
            a_max_small_mps2: 0.5,
            start: Start::Flying,
            nmpc_horizons: Vec::new(),
            nmpc_dts_s: Vec::new(),
            references: None,
        }
    }
}

/// The largest feasible a_max a grid takes, m/s² (2 g; the planner's own bound is 100).
pub const MAX_GRID_A_MAX_MPS2: f64 = 20.0;

impl PaperGrid {
    /// This grid with one feasible a_max for Tables I and III (`kfc grid --amax`,
    /// `kfc.paper_cells(amax=)`).
    #[must_use]
    pub fn with_a_max(self, a_max_mps2: f64) -> Self {
        Self { a_max_large_mps2: a_max_mps2, a_max_small_mps2: a_max_mps2, ..self }
    }

    /// Check the grid's own numbers: at least one controller, `runs` in 1 to [`MAX_RUNS`], each
    /// a_max in (0, 20] m/s², the NMPC sweep's steps finite and > 0.
    ///
    /// # Errors
    /// [`SimError::Stack`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(1..=MAX_RUNS).contains(&self.runs) {
            return Err(SpecError::Runs(self.runs).into());
        }
        for (field, value) in [("a_max_large_mps2", self.a_max_large_mps2), ("a_max_small_mps2", self.a_max_small_mps2)]
        {
            if !(value.is_finite() && value > 0.0 && value <= MAX_GRID_A_MAX_MPS2) {
                return Err(SpecError::OutOfRange { field, value, range: "(0, 20] m/s²" }.into());
            }
        }
        if let Some(&dt) = self.nmpc_dts_s.iter().find(|dt| !(dt.is_finite() && **dt > 0.0)) {
            return Err(SpecError::OutOfRange { field: "nmpc_dt_s", value: dt, range: "finite and > 0 s" }.into());
        }
        if self.controllers.is_empty() {
            return Err(SimError::NoController);
        }
        Ok(())
    }

    /// The cell of `table` that runs `controller` on `reference` with this grid's plant, runs,
    /// seed and start (the configuration's NMPC horizon and step).
    fn cell(&self, table: &str, reference: ReferenceSpec, controller: ControllerKind) -> Cell {
        let run = RunSpec {
            reference,
            controller,
            plant: self.plant,
            runs: self.runs,
            seed: self.seed,
            start: self.start,
            nmpc_horizon: None,
            nmpc_dt_s: None,
        };
        Cell { table: Some(table.to_string()), ..Cell::of(run) }
    }

    /// The cells of Tables I-IV:
    ///
    /// - I: feasible, V_max 8, 10, 12 m/s on IMS, Monza, Silverstone, Oschersleben;
    /// - II: infeasible, average 5, 8, 10, 12 m/s on IMS and Monza, 5, 6, 7 m/s on Silverstone and
    ///   Oschersleben;
    /// - III: feasible, V_max 5 m/s, a_max 0.5 m/s² on the built-in small tracks (the paper's
    ///   Table III ran on a small IMS, a figure 8 and a U loop; our `loop` stands in for the small
    ///   IMS oval, and its rows are named `Loop`);
    /// - IV: infeasible, 1, 1.5, 2, 3 m/s on the loop and the figure 8, 1, 1.5, 2, 2.5 m/s on the U
    ///   loop, as in the paper;
    /// - R (ours, not the paper's): the race lines of the four large tracks with their own speed
    ///   profiles scaled by 0.8, 0.9 and 1.0 ([`RACELINE_SCALES`]).
    pub fn cells(&self) -> Vec<Cell> {
        let mut cells = Vec::new();
        let large = ["IMS", "Monza", "Silverstone", "Oschersleben"];
        let mut add = |table: &str, track: &str, kind: Kind, speed: f64, a_max: f64, scale: f64| {
            for &controller in &self.controllers {
                let reference = ReferenceSpec {
                    a_max_mps2: a_max,
                    u_min_mps: 0.5,
                    speed_scale: scale,
                    ..ReferenceSpec::new(track, kind, speed)
                };
                cells.push(self.cell(table, reference, controller));
            }
        };
        for track in large {
            for v in [8.0, 10.0, 12.0] {
                add("I", track, Kind::Feasible, v, self.a_max_large_mps2, 1.0);
            }
        }
        for track in large {
            let speeds: &[f64] =
                if matches!(track, "IMS" | "Monza") { &[5.0, 8.0, 10.0, 12.0] } else { &[5.0, 6.0, 7.0] };
            for &v in speeds {
                add("II", track, Kind::Infeasible, v, self.a_max_large_mps2, 1.0);
            }
        }
        for track in ["loop", "figure8", "uloop"] {
            add("III", track, Kind::Feasible, 5.0, self.a_max_small_mps2, 1.0);
        }
        for track in ["loop", "figure8", "uloop"] {
            let speeds: &[f64] = if track == "uloop" { &[1.0, 1.5, 2.0, 2.5] } else { &[1.0, 1.5, 2.0, 3.0] };
            for &v in speeds {
                add("IV", track, Kind::Infeasible, v, 0.5, 1.0);
            }
        }
        for track in large {
            for scale in RACELINE_SCALES {
                add("R", track, Kind::Raceline, 0.0, self.a_max_large_mps2, scale);
            }
        }
        self.sweep_nmpc(cells)
    }

    /// The cells of `tables` (names as [`TABLES`], any case; empty: the paper's I to IV), the
    /// grid checked first ([`PaperGrid::validate`]); Table X's come last, from the folder
    /// [`PaperGrid::references`] with their tracks looked up in `tracks_dir`
    /// ([`PaperGrid::reference_cells`]).
    ///
    /// # Errors
    /// [`SimError::UnknownTable`] naming the table, [`SimError::NoReferencesDir`] for Table X
    /// without its folder, the errors of [`PaperGrid::reference_cells`], or the grid's own.
    pub fn cells_of(&self, tables: &[String], tracks_dir: Option<&Path>) -> Result<Vec<Cell>, SimError> {
        self.validate()?;
        if let Some(t) = tables.iter().find(|t| !TABLES.iter().any(|x| x.eq_ignore_ascii_case(t))) {
            return Err(SimError::UnknownTable(t.clone()));
        }
        let paper = ["I", "II", "III", "IV"].map(String::from);
        let tables = if tables.is_empty() { &paper[..] } else { tables };
        let mut cells = self.cells();
        cells.retain(|c| c.table.as_ref().is_some_and(|t| tables.iter().any(|x| x.eq_ignore_ascii_case(t))));
        if tables.iter().any(|t| t.eq_ignore_ascii_case(REFERENCES_TABLE)) {
            let dir = self.references.as_deref().ok_or(SimError::NoReferencesDir)?;
            cells.extend(self.reference_cells(dir, tracks_dir)?);
        }
        Ok(cells)
    }

    /// Replace every NMPC cell by one per (N, dt) of the sweep lists.
    pub(crate) fn sweep_nmpc(&self, cells: Vec<Cell>) -> Vec<Cell> {
        if self.nmpc_horizons.is_empty() && self.nmpc_dts_s.is_empty() {
            return cells;
        }
        let ns: Vec<Option<usize>> = if self.nmpc_horizons.is_empty() {
            vec![None]
        } else {
            self.nmpc_horizons.iter().map(|&n| Some(n)).collect()
        };
        let dts: Vec<Option<f64>> =
            if self.nmpc_dts_s.is_empty() { vec![None] } else { self.nmpc_dts_s.iter().map(|&d| Some(d)).collect() };
        let mut out = Vec::new();
        for c in cells {
            if !matches!(c.run.controller, ControllerKind::Nmpc | ControllerKind::NmpcFallback) {
                out.push(c);
                continue;
            }
            for &n in &ns {
                for &dt in &dts {
                    let mut c = c.clone();
                    (c.run.nmpc_horizon, c.run.nmpc_dt_s) = (n, dt);
                    out.push(c);
                }
            }
        }
        out
    }
}

/// Speed scales of the race-line table R.
pub const RACELINE_SCALES: [f64; 3] = [0.8, 0.9, 1.0];

/// The paper's tables, in order; `R` (the race lines) and `X` (the references of a folder) are
/// ours.
pub const TABLES: [&str; 6] = ["I", "II", "III", "IV", "R", "X"];

/// Most worker threads of a grid: far more than the cores of any machine it runs on (each
/// thread holds a cell's controller, plant and trace).
pub const MAX_JOBS: usize = 1024;

/// Run `cells` on `jobs` threads (results in the order of `cells`), loading each track once
/// from `tracks_dir` (and finding the race line of raceline cells there).
/// `progress(done, total)` is called after each cell.
///
/// # Errors
/// [`SimError::Jobs`] for `jobs` outside 1 to [`MAX_JOBS`]; else the first [`SimError`] of any
/// cell (a missing track, bad settings), checked before anything runs where it can be.
pub fn run_grid(
    cells: &[Cell],
    tracks_dir: Option<&Path>,
    config: &SimConfig,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Summary>, SimError> {
    if !(1..=MAX_JOBS).contains(&jobs) {
        return Err(SimError::Jobs(jobs));
    }
    for c in cells {
        c.validate()?;
    }
    let mut resolved = cells.to_vec();
    for c in &mut resolved {
        c.resolve_reference(tracks_dir)?;
    }
    let cells = &resolved[..];
    let mut tracks: HashMap<String, Track> = HashMap::new();
    for c in cells {
        if !tracks.contains_key(&c.run.reference.track) {
            let mut t = Track::resolve(&c.run.reference.track, tracks_dir)?;
            t.name = paper_track_name(&t.name);
            tracks.insert(c.run.reference.track.clone(), t);
        }
    }
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Summary, SimError>>>> = Mutex::new((0..cells.len()).map(|_| None).collect());
    let jobs = jobs.clamp(1, cells.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(cell) = cells.get(i) else { break };
                    let r = match tracks.get(&cell.run.reference.track) {
                        Some(track) => run_cell(cell, track, config).map(|(s, _)| s),
                        None => Err(SimError::WorkerStopped(i)),
                    };
                    if let Ok(mut all) = results.lock() {
                        all[i] = Some(r);
                    }
                    progress(done.fetch_add(1, Ordering::Relaxed) + 1, cells.len());
                }
            });
        }
    });
    let all = results.into_inner().unwrap_or_else(|p| p.into_inner());
    all.into_iter().enumerate().map(|(i, r)| r.unwrap_or(Err(SimError::WorkerStopped(i)))).collect()
}

/// The header of the paper-comparable CSV: the columns of `paper_tables.csv`, then ours (the
/// reference file's name, the time error split along and across the reference, m, the steering
/// command's median rate, rad/s, and its shares of steps at the rate limit and reversing, 0 to
/// 1: means over the runs).
pub const CSV_HEADER: &str = "table,track,speed,controller,rmse_t_mean,rmse_t_std,rmse_p_mean,rmse_p_std,eps_mean,eps_std,\
source,kind,plant,runs,completed_runs,left_track_runs,lap_time_s_mean,nmpc_horizon,nmpc_dt_s,speed_scale,ref_lap_time_s,\
reference,rmse_along_mean,rmse_along_std,rmse_cross_mean,rmse_cross_std,steer_rate_median_radps_mean,\
steer_rate_limited_share_mean,steer_reversal_share_mean";

/// One summary as a CSV row under [`CSV_HEADER`] (controller in the paper's capitals).
pub fn csv_row(s: &Summary) -> String {
    let controller = s
        .controller
        .parse::<ControllerKind>()
        .map(|c| c.paper_name().to_string())
        .unwrap_or(s.controller.to_uppercase());
    format!(
        "{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},ours,{},{},{},{},{},{},{},{},{},{:.3},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}",
        s.table.as_deref().unwrap_or(""),
        s.track,
        s.speed_mps,
        controller,
        s.rmse_t_m_mean,
        s.rmse_t_m_std,
        s.rmse_p_m_mean,
        s.rmse_p_m_std,
        s.eps_m_mean,
        s.eps_m_std,
        s.kind,
        s.plant,
        s.runs,
        s.completed_runs,
        s.left_track_runs,
        s.lap_time_s_mean.map(|v| format!("{v:.3}")).unwrap_or_default(),
        s.nmpc_horizon.map(|v| v.to_string()).unwrap_or_default(),
        s.nmpc_dt_s.map(|v| v.to_string()).unwrap_or_default(),
        s.speed_scale.map(|v| v.to_string()).unwrap_or_default(),
        s.ref_lap_time_s,
        csv_field(s.reference_name.as_deref().unwrap_or_default()),
        s.rmse_along_m_mean,
        s.rmse_along_m_std,
        s.rmse_cross_m_mean,
        s.rmse_cross_m_std,
        s.steer_rate_median_radps_mean,
        s.steer_rate_limited_share_mean,
        s.steer_reversal_share_mean
    )
}

/// `text` as one CSV field: quoted (its quotes doubled) when it holds a comma, a quote or a line
/// break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) { format!("\"{}\"", text.replace('"', "\"\"")) } else { text.to_string() }
}

/// One row of the paper's `paper_tables.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperRow {
    /// Table ("I" to "IV").
    pub table: String,
    /// Track as the paper names it.
    pub track: String,
    /// V_max or average speed, m/s.
    pub speed_mps: f64,
    /// "KFC" or "NMPC".
    pub controller: String,
    /// `(rmse_t, rmse_p, eps)` means, m; `None` where the paper recorded nothing (left the track).
    pub means: Option<[f64; 3]>,
}

/// The paper's figures, compiled in (`crates/sim/paper/paper_tables.csv`).
pub const PAPER_TABLES_CSV: &str = include_str!("../paper/paper_tables.csv");

/// Parse the paper's `paper_tables.csv`.
pub fn paper_rows(text: &str) -> Vec<PaperRow> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("table,"))
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if f.len() < 10 {
                return None;
            }
            let num = |i: usize| f[i].trim().parse::<f64>().ok();
            let means = match (num(4), num(6), num(8)) {
                (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                _ => None,
            };
            Some(PaperRow {
                table: f[0].into(),
                track: f[1].into(),
                speed_mps: num(2)?,
                controller: f[3].into(),
                means,
            })
        })
        .collect()
}

/// A markdown report: one row per (table, track, speed), the paper's KFC and NMPC beside each of
/// our controllers, as `rmse_t / rmse_p / ε` in metres; `✗` marks runs that did not complete
/// the lap (stopped 5 m off the path), `—` a cell the paper did not record. The last column
/// compares metric by metric: for each of rmse_t, rmse_p and ε, the best of our controllers that
/// completed the lap (not necessarily one controller for all three) against the best of the
/// paper's two. A note after the table names the cells where Table I's feasible reference is
/// Table II's constant-speed one (the curvature limit never binds there). Race lines follow as
/// [`raceline_report`] has them, Table X as [`references_report`].
pub fn markdown_report(all: &[Summary], paper: &[PaperRow]) -> String {
    use std::fmt::Write as _;
    let (x, all): (Vec<Summary>, Vec<Summary>) = all.iter().cloned().partition(is_table_x);
    let (lines, summaries): (Vec<Summary>, Vec<Summary>) = all.into_iter().partition(|s| s.kind == Kind::Raceline);
    let summaries = &summaries[..];
    let controllers = first_seen(summaries.iter().map(|s| s.controller.clone()));
    let keys =
        first_seen(summaries.iter().map(|s| (s.table.clone().unwrap_or_default(), s.track.clone(), s.speed_mps)));
    let triple = |m: [f64; 3]| format!("{:.3} / {:.3} / {:.2}", m[0], m[1], m[2]);
    let mut out = String::new();
    let _ = write!(out, "| table | track | speed m/s | paper KFC | paper NMPC |");
    for c in &controllers {
        let _ = write!(out, " {c} |");
    }
    let _ = writeln!(out, " each metric: ours ≤ paper's best |");
    let _ = write!(out, "|---|---|---|---|---|");
    for _ in &controllers {
        let _ = write!(out, "---|");
    }
    let _ = writeln!(out, "---|");
    for (table, track, speed) in keys {
        let paper_of = |ctrl: &str| {
            paper.iter().find(|p| p.table == table && p.track == track && p.speed_mps == speed && p.controller == ctrl)
        };
        let cell = |p: Option<&PaperRow>| match p {
            None => "n/a".to_string(),
            Some(PaperRow { means: None, .. }) => "—".to_string(),
            Some(PaperRow { means: Some(m), .. }) => triple(*m),
        };
        let _ = write!(out, "| {table} | {track} | {speed} | {} | {} |", cell(paper_of("KFC")), cell(paper_of("NMPC")));
        let mut ours_best: Option<[f64; 3]> = None;
        for c in &controllers {
            let s = summaries.iter().find(|s| {
                s.table.as_deref().unwrap_or_default() == table
                    && s.track == track
                    && s.speed_mps == speed
                    && &s.controller == c
            });
            match s {
                Some(s) => {
                    let m = [s.rmse_t_m_mean, s.rmse_p_m_mean, s.eps_m_mean];
                    let done = s.completed_runs == s.runs;
                    if done {
                        ours_best = Some(min3(ours_best, m));
                    }
                    let _ = write!(out, " {}{} |", triple(m), if done { "" } else { " ✗" });
                }
                None => {
                    let _ = write!(out, " |");
                }
            }
        }
        let paper_best = ["KFC", "NMPC"]
            .iter()
            .filter_map(|c| paper_of(c).and_then(|p| p.means))
            .fold(None, |acc, m| Some(min3(acc, m)));
        let verdict = verdict(ours_best, paper_best);
        let _ = writeln!(out, " {verdict} |");
    }
    if let Some(note) = shared_reference_note(summaries) {
        let _ = writeln!(out, "\n{note}");
    }
    if summaries.is_empty() {
        out.clear();
    }
    if !lines.is_empty() {
        if !out.is_empty() {
            out.push('\n');
        }
        out.push_str(&raceline_report(&lines));
    }
    if !x.is_empty() {
        if !out.is_empty() {
            out.push('\n');
        }
        out.push_str(&references_report(&x));
    }
    out
}

/// The summary is a cell of Table X.
fn is_table_x(s: &Summary) -> bool {
    s.table.as_deref() == Some(REFERENCES_TABLE)
}

/// The distinct items of `items`, in the order they first appear.
fn first_seen<T: PartialEq>(items: impl Iterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for item in items {
        if !out.contains(&item) {
            out.push(item);
        }
    }
    out
}

/// The last column of the paper-grid report: each metric of our best against the paper's best.
fn verdict(ours_best: Option<[f64; 3]>, paper_best: Option<[f64; 3]>) -> String {
    match (ours_best, paper_best) {
        (_, None) => "n/a".to_string(),
        (None, Some(_)) => "no (none completed)".to_string(),
        (Some(o), Some(p)) => {
            let names = ["rmse_t", "rmse_p", "ε"];
            let short: Vec<String> =
                (0..3).filter(|&i| o[i] > p[i]).map(|i| format!("{} +{:.3}", names[i], o[i] - p[i])).collect();
            if short.is_empty() { "yes".to_string() } else { format!("no: {}", short.join(", ")) }
        }
    }
}

/// The note under the paper-grid report naming the cells where Table I's feasible reference is
/// Table II's constant-speed one (same reference lap time: the curvature limit never binds).
fn shared_reference_note(summaries: &[Summary]) -> Option<String> {
    let mut same: Vec<String> = Vec::new();
    for a in summaries.iter().filter(|a| a.table.as_deref() == Some("I")) {
        let twin = summaries.iter().any(|b| {
            b.table.as_deref() == Some("II")
                && b.track == a.track
                && b.speed_mps == a.speed_mps
                && (b.ref_lap_time_s - a.ref_lap_time_s).abs() <= 1e-9 * a.ref_lap_time_s
        });
        let key = format!("{} {} m/s", a.track, a.speed_mps);
        if twin && !same.contains(&key) {
            same.push(key);
        }
    }
    (!same.is_empty()).then(|| {
        format!(
            "Tables I and II have the same reference at {}: the feasible profile never reaches the curvature limit there, so it is the constant speed of Table II, and the rows agree.",
            same.join(", ")
        )
    })
}

/// The race-line table R in markdown: per track and speed scale, the reference's lap time and,
/// per controller, the lap time (and how far from the reference's, in %) with
/// `rmse_t / rmse_p / ε` in metres; `✗` marks runs that did not complete the lap.
pub fn raceline_report(summaries: &[Summary]) -> String {
    use std::fmt::Write as _;
    let mut controllers: Vec<String> = Vec::new();
    let mut keys: Vec<(String, f64)> = Vec::new();
    for s in summaries {
        if !controllers.contains(&s.controller) {
            controllers.push(s.controller.clone());
        }
        let k = (s.track.clone(), s.speed_scale.unwrap_or(1.0));
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut out = String::from("| table | track | speed scale | reference lap s |");
    for c in &controllers {
        let _ = write!(out, " {c}: lap s (Δ) · rmse_t / rmse_p / ε |");
    }
    out.push_str("\n|---|---|---|---|");
    for _ in &controllers {
        out.push_str("---|");
    }
    out.push('\n');
    for (track, scale) in keys {
        let row: Vec<&Summary> =
            summaries.iter().filter(|s| s.track == track && s.speed_scale.unwrap_or(1.0) == scale).collect();
        let ref_lap = row.first().map_or(f64::NAN, |s| s.ref_lap_time_s);
        let _ = write!(out, "| R | {track} | {scale} | {ref_lap:.2} |");
        for c in &controllers {
            match row.iter().find(|s| &s.controller == c) {
                Some(s) => {
                    let lap = match s.lap_time_s_mean {
                        Some(l) => format!("{l:.2} ({:+.2} %)", 100.0 * (l / s.ref_lap_time_s - 1.0)),
                        None => "—".into(),
                    };
                    let done = if s.completed_runs == s.runs { "" } else { " ✗" };
                    let _ = write!(
                        out,
                        " {lap} · {:.3} / {:.3} / {:.2}{done} |",
                        s.rmse_t_m_mean, s.rmse_p_m_mean, s.eps_m_mean
                    );
                }
                None => out.push_str(" |"),
            }
        }
        out.push('\n');
    }
    out
}

/// Element-wise minimum of the best so far (if any) and `m`.
fn min3(best: Option<[f64; 3]>, m: [f64; 3]) -> [f64; 3] {
    match best {
        None => m,
        Some(b) => [b[0].min(m[0]), b[1].min(m[1]), b[2].min(m[2])],
    }
}

/// A markdown summary of a grid: per table and controller, the cells whose every run completed
/// the lap, the cells with a mean ε below 0.8 m, the means over the cells of rmse_t, rmse_p and
/// ε (m), the worst lap time against the reference's (%, completed cells) and the median over
/// the cells of the median compute time per step (µs). This is the README's summary table. The
/// cells of Table X follow in a table of their own with the new metrics beside these
/// (`references_summary`).
pub fn summary_report(summaries: &[Summary]) -> String {
    use std::fmt::Write as _;
    let (x, summaries): (Vec<&Summary>, Vec<&Summary>) = summaries.iter().partition(|s| is_table_x(s));
    let mut groups: Vec<((String, String), Vec<&Summary>)> = Vec::new();
    for s in summaries {
        let key = (s.table.clone().unwrap_or_else(|| "-".into()), s.controller.clone());
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(s),
            None => groups.push((key, vec![s])),
        }
    }
    let mut out = String::from(
        "| table | controller | completed | ε < 0.8 m | rmse_t | rmse_p | ε | lap vs reference, worst | step µs |\n\
         | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n",
    );
    let mut last_table = String::new();
    for ((table, controller), rows) in &groups {
        let n = rows.len() as f64;
        let mean = |f: fn(&Summary) -> f64| rows.iter().map(|s| f(s)).sum::<f64>() / n;
        let done = rows.iter().filter(|s| s.completed_runs == s.runs).count();
        let inside = rows.iter().filter(|s| s.eps_m_mean < 0.8).count();
        let lap = worst_lap_percent(rows);
        let mut steps: Vec<f64> = rows.iter().map(|s| s.step_us_median).collect();
        steps.sort_by(f64::total_cmp);
        let shown = if *table == last_table { String::new() } else { format!("{table} ({} cells)", rows.len()) };
        last_table.clone_from(table);
        let _ = writeln!(
            out,
            "| {shown} | {controller} | {done} | {inside} | {:.3} | {:.3} | {:.2} | {} | {:.2} |",
            mean(|s| s.rmse_t_m_mean),
            mean(|s| s.rmse_p_m_mean),
            mean(|s| s.eps_m_mean),
            lap.map_or("—".into(), |d| format!("{d:+.2} %")),
            kfc_stack::metrics::quantile_sorted(&steps, 0.5)
        );
    }
    if !x.is_empty() {
        if groups.is_empty() {
            out.clear();
        } else {
            out.push('\n');
        }
        out.push_str(&references::references_summary(&x));
    }
    out
}

/// The lap time furthest from the reference's over the cells that completed, % (signed).
fn worst_lap_percent(rows: &[&Summary]) -> Option<f64> {
    rows.iter()
        .filter_map(|s| s.lap_time_s_mean.map(|l| 100.0 * (l / s.ref_lap_time_s - 1.0)))
        .fold(None, |w: Option<f64>, d| Some(w.map_or(d, |w| if d.abs() > w.abs() { d } else { w })))
}
