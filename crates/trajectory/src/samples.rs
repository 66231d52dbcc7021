//! References from outside: timed samples of a path (a notebook's arrays, a CSV file, a race
//! line's speed profile), checked before anything is built from them.
//!
//! One mechanism serves all of them: [`Samples`] holds the points with their times (and, for a
//! race line, their speeds); [`Trajectory::from_samples`](crate::Trajectory::from_samples) lays
//! the periodic spline through the points and the time law through their times.

use std::path::Path;

use crate::{SPEED_RANGE_MPS, TrackError, TrackErrorKind};

/// Samples faster than this between two points are a jump in the data (a missing stretch, a
/// wrong unit), not a car: twice the top speed of the f1tenth_gym car (20 m/s), m/s.
pub const MAX_SAMPLE_SPEED_MPS: f64 = 40.0;

/// Largest sample time magnitude `|t_s|`, s: 1e10 s keeps UNIX times in seconds (1.7e9 s
/// today, 1e10 s in the year 2286), where the spacing of `f64` is 2 µs, 5000 times below a 100 Hz
/// step. Times in nanoseconds (a ROS stamp: 1.7e18) or microseconds are beyond it, and so is a
/// garbage value such as 1e300, which would make a lap of 1e300 s.
pub const MAX_SAMPLE_TIME_S: f64 = 1e10;

/// A last point this close to the first closes the lap, m (1 cm: a lap written out by a
/// program repeats its first point exactly; a recorded one ends within centimetres of it).
pub const CLOSE_TOLERANCE_M: f64 = 0.01;

/// Timed samples of a reference, checked: at least 4 distinct points, times increasing, every
/// value finite, times within ±[`MAX_SAMPLE_TIME_S`], speeds (when given) within
/// [`SPEED_RANGE_MPS`], no two consecutive points equal, no implied speed above
/// [`MAX_SAMPLE_SPEED_MPS`] (between samples without speeds), and the polygon a track
/// ([`check_polyline`](crate::geometry::check_polyline): coordinates within
/// ±[`MAX_COORDINATE_M`](crate::geometry::MAX_COORDINATE_M), no fold-back).
///
/// The loaders check all of this; the fields are public, so samples built by hand are checked
/// again by [`Trajectory::from_samples`](crate::Trajectory::from_samples) ([`Samples::validate`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Samples {
    /// Time of each point, s (increasing; for a closed lap one more than `points`: the last is
    /// the time the lap returns to its first point).
    pub t_s: Vec<f64>,
    /// The points `(x, y)`, m (a closed lap's closing point is not repeated).
    pub points: Vec<[f64; 2]>,
    /// Speed at each time of `t_s`, m/s, when the source gives it (a race line's `vx_mps`).
    pub speeds_mps: Option<Vec<f64>>,
    /// The last sample returned to the first (within [`CLOSE_TOLERANCE_M`]).
    pub closed: bool,
}

/// One sample as read: its 1-based line (or index + 1 for arrays), time, position and speed.
#[derive(Clone, Copy, Debug)]
struct Row {
    line: usize,
    t_s: f64,
    p: [f64; 2],
    v_mps: Option<f64>,
}

impl Row {
    /// The values of a sample from arrays (fields numbered 0): every value finite, the time
    /// within ±[`MAX_SAMPLE_TIME_S`], the coordinates within
    /// ±[`MAX_COORDINATE_M`](crate::geometry::MAX_COORDINATE_M), a speed within
    /// [`SPEED_RANGE_MPS`].
    fn check_values(&self) -> Result<(), TrackErrorKind> {
        for (column, v) in [("t_s", self.t_s), ("x_m", self.p[0]), ("y_m", self.p[1])] {
            if !v.is_finite() {
                return Err(TrackErrorKind::NotFinite { field: 0, column, text: v.to_string() });
            }
        }
        check_time(0, self.t_s)?;
        crate::geometry::check_coordinate(0, "x_m", self.p[0])?;
        crate::geometry::check_coordinate(0, "y_m", self.p[1])?;
        match self.v_mps {
            Some(v) => check_speed(0, "speeds_mps", v),
            None => Ok(()),
        }
    }
}

impl Samples {
    /// Samples from arrays of times, x and y (a notebook's numpy arrays). Errors give the sample's
    /// index + 1 as the line, and `source` as the file.
    ///
    /// # Errors
    /// A [`TrackError`] naming the sample and the problem.
    pub fn from_arrays(source: &str, t_s: &[f64], x_m: &[f64], y_m: &[f64]) -> Result<Self, TrackError> {
        let file = Path::new(source);
        if t_s.len() != x_m.len() || t_s.len() != y_m.len() {
            return Err(TrackError {
                file: file.to_path_buf(),
                line: 0,
                kind: TrackErrorKind::LengthMismatch { t: t_s.len(), x: x_m.len(), y: y_m.len() },
            });
        }
        let mut rows = Vec::with_capacity(t_s.len());
        for i in 0..t_s.len() {
            let row = Row { line: i + 1, t_s: t_s[i], p: [x_m[i], y_m[i]], v_mps: None };
            row.check_values().map_err(|kind| TrackError { file: file.to_path_buf(), line: row.line, kind })?;
            rows.push(row);
        }
        Self::check(file, &rows)
    }

    /// Parse a CSV of timed samples: a header line naming the columns (`,` or `;` separated, an
    /// optional leading `#`), then one row per sample with at least `t_s`, `x_m` and `y_m`
    /// (other columns are allowed and ignored). Blank lines and `#` lines after the header are
    /// skipped. `file` is only used in error messages.
    ///
    /// # Errors
    /// A [`TrackError`] with the file, the line and the problem.
    pub fn parse_csv(file: &Path, text: &str) -> Result<Self, TrackError> {
        let err = |line: usize, kind| TrackError { file: file.to_path_buf(), line, kind };
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l.trim())).filter(|(_, l)| !l.is_empty());
        let Some((_, header)) = lines.next() else {
            return Err(err(0, TrackErrorKind::Empty));
        };
        let sep = if header.contains(';') { ';' } else { ',' };
        let names: Vec<String> = header.trim_start_matches('#').split(sep).map(|c| c.trim().to_string()).collect();
        let find = |want: &'static str| {
            names
                .iter()
                .position(|n| n == want)
                .ok_or_else(|| err(1, TrackErrorKind::MissingColumn { column: want, found: names.join(", ") }))
        };
        let cols = [find("t_s")?, find("x_m")?, find("y_m")?];
        let mut rows = Vec::new();
        for (line_no, line) in lines {
            if line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(sep).map(str::trim).collect();
            if fields.len() != names.len() {
                let kind =
                    TrackErrorKind::ColumnCount { found: fields.len(), expected: names.len(), format: "header's" };
                return Err(err(line_no, kind));
            }
            let mut v = [0.0; 3];
            for (k, (&c, column)) in cols.iter().zip(["t_s", "x_m", "y_m"]).enumerate() {
                let text = fields[c];
                let value: f64 = text.parse().map_err(|_| {
                    err(line_no, TrackErrorKind::NotANumber { field: c + 1, column, text: text.to_string() })
                })?;
                if !value.is_finite() {
                    return Err(err(
                        line_no,
                        TrackErrorKind::NotFinite { field: c + 1, column, text: text.to_string() },
                    ));
                }
                let in_range = if k == 0 {
                    check_time(c + 1, value)
                } else {
                    crate::geometry::check_coordinate(c + 1, column, value)
                };
                in_range.map_err(|kind| err(line_no, kind))?;
                v[k] = value;
            }
            rows.push(Row { line: line_no, t_s: v[0], p: [v[1], v[2]], v_mps: None });
        }
        Self::check(file, &rows)
    }

    /// Load a CSV of timed samples (see [`Samples::parse_csv`]).
    ///
    /// # Errors
    /// A [`TrackError`] with the file, the line and the problem.
    pub fn load_csv(path: &Path) -> Result<Self, TrackError> {
        Self::parse_csv(path, &crate::track::read(path)?)
    }

    /// Samples of a race line: points and speeds, timed by `t = ∫ ds / v` along the polygon
    /// (each segment at the mean of its end speeds), always a closed lap (a file that does not
    /// repeat its first point closes from its last). Used by the race-line loader; `rows` are
    /// the 1-based line, the point and the speed of field `speed_field` (`vx_mps`) of each line.
    pub(crate) fn from_raceline_rows(
        file: &Path,
        speed_field: usize,
        rows: &[(usize, [f64; 2], f64)],
    ) -> Result<Self, TrackError> {
        let mut out = Vec::with_capacity(rows.len());
        let mut t = 0.0;
        for (k, &(line, p, v)) in rows.iter().enumerate() {
            check_speed(speed_field, "vx_mps", v).map_err(|kind| TrackError {
                file: file.to_path_buf(),
                line,
                kind,
            })?;
            if k > 0 {
                let (_, q, u) = rows[k - 1];
                t += (p[0] - q[0]).hypot(p[1] - q[1]) * 2.0 / (u + v);
            }
            out.push(Row { line, t_s: t, p, v_mps: Some(v) });
        }
        // A race line is a lap: one that does not repeat its first point closes from its last.
        if let (Some(&first), Some(&last)) = (out.first(), out.last())
            && out.len() > 1
            && (last.p[0] - first.p[0]).hypot(last.p[1] - first.p[1]) > CLOSE_TOLERANCE_M
        {
            let gap = (last.p[0] - first.p[0]).hypot(last.p[1] - first.p[1]);
            let (u, v) = (last.v_mps.unwrap_or(1.0), first.v_mps.unwrap_or(1.0));
            out.push(Row { t_s: last.t_s + gap * 2.0 / (u + v), ..first });
        }
        Self::check(file, &out)
    }

    /// Check samples built by hand against the invariants of [`Samples`] (the loaders'
    /// checks, in the same order): `t_s` one longer than `points` when `closed` (else as long),
    /// `speeds_mps` as long as `t_s`; every value finite; times within ±[`MAX_SAMPLE_TIME_S`]
    /// and increasing; speeds within [`SPEED_RANGE_MPS`]; the polygon a track. The closing
    /// sample of a closed lap is taken at the first point. Errors name `source` as the file,
    /// the sample's index + 1 as the line and field 0 (the arrays' numbering).
    ///
    /// # Errors
    /// A [`TrackError`] naming the sample and the problem.
    pub fn validate(&self, source: &str) -> Result<(), TrackError> {
        let file = Path::new(source);
        let err = |line: usize, kind| TrackError { file: file.to_path_buf(), line, kind };
        let n = self.points.len();
        let times = n + usize::from(self.closed);
        if self.t_s.len() != times {
            let kind = TrackErrorKind::CountMismatch {
                what: "times (`t_s`)",
                found: self.t_s.len(),
                points: n,
                expected: times,
            };
            return Err(err(0, kind));
        }
        if let Some(u) = &self.speeds_mps
            && u.len() != times
        {
            let kind = TrackErrorKind::CountMismatch {
                what: "speeds (`speeds_mps`)",
                found: u.len(),
                points: n,
                expected: times,
            };
            return Err(err(0, kind));
        }
        let speed = |i: usize| self.speeds_mps.as_ref().map(|u| u[i]);
        let mut rows: Vec<Row> =
            (0..n).map(|i| Row { line: i + 1, t_s: self.t_s[i], p: self.points[i], v_mps: speed(i) }).collect();
        if self.closed && n > 0 {
            rows.push(Row { line: n + 1, t_s: self.t_s[n], p: self.points[0], v_mps: speed(n) });
        }
        for r in &rows {
            r.check_values().map_err(|kind| err(r.line, kind))?;
        }
        if rows.is_empty() {
            return Err(err(0, TrackErrorKind::Empty));
        }
        Self::check_rows(file, &rows, self.closed)
    }

    /// Check the rows and close the lap when the last point returns to the first.
    fn check(file: &Path, rows: &[Row]) -> Result<Self, TrackError> {
        if rows.is_empty() {
            return Err(TrackError { file: file.to_path_buf(), line: 0, kind: TrackErrorKind::Empty });
        }
        let (first, last) = (rows[0], rows[rows.len() - 1]);
        let closed = rows.len() > 1 && (last.p[0] - first.p[0]).hypot(last.p[1] - first.p[1]) <= CLOSE_TOLERANCE_M;
        Self::check_rows(file, rows, closed)?;
        let kept = if closed { &rows[..rows.len() - 1] } else { rows };
        let points: Vec<[f64; 2]> = kept.iter().map(|r| r.p).collect();
        let speeds_mps = if first.v_mps.is_some() { Some(rows.iter().filter_map(|r| r.v_mps).collect()) } else { None };
        Ok(Self { t_s: rows.iter().map(|r| r.t_s).collect(), points, speeds_mps, closed })
    }

    /// The checks of [`Samples::check`] on non-empty rows whose last row closes the lap when
    /// `closed`: points not all equal, times increasing, no repeated point, no jump, at least 4
    /// points, the polygon a track.
    fn check_rows(file: &Path, rows: &[Row], closed: bool) -> Result<(), TrackError> {
        let err = |line: usize, kind| TrackError { file: file.to_path_buf(), line, kind };
        if rows.len() > 1 && rows.iter().all(|r| r.p == rows[0].p) {
            return Err(err(0, TrackErrorKind::AllPointsEqual { count: rows.len(), point: rows[0].p }));
        }
        for w in rows.windows(2) {
            let (a, b) = (w[0], w[1]);
            let dt = b.t_s - a.t_s;
            if dt <= 0.0 {
                let kind = TrackErrorKind::TimeNotIncreasing { previous_line: a.line, t_s: b.t_s, previous_t_s: a.t_s };
                return Err(err(b.line, kind));
            }
            let dist = (b.p[0] - a.p[0]).hypot(b.p[1] - a.p[1]);
            if dist == 0.0 {
                return Err(err(b.line, TrackErrorKind::RepeatedPoint { previous_line: a.line }));
            }
            if a.v_mps.is_none() && dist / dt > MAX_SAMPLE_SPEED_MPS {
                let kind = TrackErrorKind::Jump { previous_line: a.line, distance_m: dist, dt_s: dt };
                return Err(err(b.line, kind));
            }
        }
        let kept = if closed { &rows[..rows.len() - 1] } else { rows };
        if kept.len() < 4 {
            return Err(err(0, TrackErrorKind::TooFewPoints(kept.len())));
        }
        let points: Vec<[f64; 2]> = kept.iter().map(|r| r.p).collect();
        if let Err(problem) = crate::geometry::check_polyline(&points, closed) {
            let lines: Vec<usize> = kept.iter().map(|r| r.line).collect();
            return Err(crate::track::polyline_error(file, &lines, problem));
        }
        Ok(())
    }

    /// Duration from the first sample to the last, s.
    pub fn duration_s(&self) -> f64 {
        self.t_s[self.t_s.len() - 1] - self.t_s[0]
    }
}

/// A sample time (field `field` of its source, column `t_s`) within ±[`MAX_SAMPLE_TIME_S`]: the
/// one rule of sample files, arrays and [`Samples::validate`].
fn check_time(field: usize, value: f64) -> Result<(), TrackErrorKind> {
    if value.abs() <= MAX_SAMPLE_TIME_S {
        Ok(())
    } else {
        Err(TrackErrorKind::TimeOutOfRange { field, column: "t_s", value })
    }
}

/// A reference speed (field `field` of its source, column `column`) within [`SPEED_RANGE_MPS`]:
/// the one rule of race-line files and [`Samples::validate`].
///
/// # Errors
/// [`TrackErrorKind::NotPositiveSpeed`] for NaN, 0 and below; [`TrackErrorKind::SpeedOutOfRange`]
/// for a positive speed outside the range (infinity included).
fn check_speed(field: usize, column: &'static str, value: f64) -> Result<(), TrackErrorKind> {
    if value.is_nan() || value <= 0.0 {
        Err(TrackErrorKind::NotPositiveSpeed { column, value })
    } else if (SPEED_RANGE_MPS.0..=SPEED_RANGE_MPS.1).contains(&value) {
        Ok(())
    } else {
        Err(TrackErrorKind::SpeedOutOfRange { field, column, value })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, closed: bool) -> String {
        let mut s = String::from("t_s,x_m,y_m,extra\n");
        let count = if closed { n + 1 } else { n };
        for i in 0..count {
            let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            s.push_str(&format!("{},{},{},label\n", i as f64 * 0.1, 5.0 * a.cos(), 5.0 * a.sin()));
        }
        s
    }

    fn parse(text: &str) -> Result<Samples, TrackError> {
        Samples::parse_csv(Path::new("ref.csv"), text)
    }

    #[test]
    fn a_lap_that_returns_to_its_start_is_closed() {
        let s = parse(&circle(40, true)).unwrap();
        assert!(s.closed);
        assert_eq!(s.points.len(), 40);
        assert_eq!(s.t_s.len(), 41);
        assert!((s.duration_s() - 4.0).abs() < 1e-12);
        let open = parse(&circle(40, false)).unwrap();
        assert!(!open.closed);
        assert_eq!(open.points.len(), 40);
    }

    #[test]
    fn columns_are_found_by_name_in_any_order() {
        let s = parse("# y_m; t_s; x_m\n0;0;0\n0;1;1\n1;2;1\n1;3;0\n0;4;0\n").unwrap();
        assert!(s.closed);
        assert_eq!(s.points[1], [1.0, 0.0]);
    }

    #[test]
    fn bad_samples_get_the_file_the_line_and_the_problem() {
        let e = parse("x_m,y_m\n0,0\n").unwrap_err();
        assert!(e.to_string().starts_with("ref.csv:1: no column `t_s`"), "{e}");
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,1,0\n1,2,0\n3,3,0\n").unwrap_err();
        assert_eq!(e.line, 4);
        assert!(e.to_string().contains("time 1 s does not increase (line 3: 1 s)"), "{e}");
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,NaN,0\n").unwrap_err();
        assert!(e.to_string().contains("ref.csv:3: field 2 (`x_m`) is not finite"), "{e}");
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,1,0\n2,1,0\n").unwrap_err();
        assert_eq!(e.to_string(), "ref.csv:4: point repeats the point of line 3");
        let e = parse("t_s,x_m,y_m\n0,0,0\n0.01,1,0\n").unwrap_err();
        assert!(e.to_string().contains("ref.csv:3: 1.000 m in 0.0100 s from line 2"), "{e}");
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,1,0\n2,1,1\n").unwrap_err();
        assert_eq!(e.kind, TrackErrorKind::TooFewPoints(3));
        let e = parse("t_s,x_m,y_m\n0,0\n").unwrap_err();
        assert_eq!(e.to_string(), "ref.csv:2: 2 field(s), the header's format has 3");
    }

    #[test]
    fn degenerate_samples_are_rejected_with_the_reason() {
        let e = parse("t_s,x_m,y_m\n0,1,1\n1,1,1\n2,1,1\n").unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::AllPointsEqual { count: 3, .. }), "{e}");
        // Out and back: the open path turns by 180° at line 5.
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,1,0\n2,2,0\n3,3,0\n4,2,0.001\n5,1,0.001\n").unwrap_err();
        assert_eq!(e.line, 5, "{e}");
        assert!(matches!(e.kind, TrackErrorKind::FoldBack { turn_deg } if turn_deg > 179.0), "{e}");
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,1e12,0\n").unwrap_err();
        assert!(e.to_string().starts_with("ref.csv:3: field 2 (`x_m`) = 1e12 m is beyond"), "{e}");
        let big: Vec<f64> = (0..8).map(|i| 2e7 + f64::from(i)).collect();
        let t: Vec<f64> = (0..8).map(f64::from).collect();
        let e = Samples::from_arrays("a", &t, &big, &t).unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::CoordinateOutOfRange { .. }), "{e}");
    }

    #[test]
    fn arrays_are_checked_like_files() {
        let e = Samples::from_arrays("samples", &[0.0, 1.0], &[0.0], &[0.0, 1.0]).unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::LengthMismatch { t: 2, x: 1, y: 2 }));
        let e = Samples::from_arrays("samples", &[0.0, f64::NAN], &[0.0, 1.0], &[0.0, 1.0]).unwrap_err();
        assert_eq!(e.line, 2);
    }

    #[test]
    fn absurd_times_and_coordinates_are_refused_naming_the_line_and_the_field() {
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,1,0\n2,1,1\n3,0,1\n1e300,0,0\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "ref.csv:6: field 1 (`t_s`) = 1e300 s is beyond ±1e10 s (times are in seconds: nanoseconds or microseconds?)"
        );
        // A ROS stamp in nanoseconds, in the second column.
        let e = parse("x_m;t_s;y_m\n0;1700000000000000000;0\n").unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::TimeOutOfRange { field: 2, column: "t_s", .. }), "{e}");
        assert_eq!(e.line, 2);
        let e = parse("t_s,x_m,y_m\n0,0,0\n1,0,-1e300\n").unwrap_err();
        assert!(e.to_string().starts_with("ref.csv:3: field 3 (`y_m`) = -1e300 m is beyond ±1e7 m"), "{e}");
        // UNIX times in seconds load.
        let s = parse("t_s,x_m,y_m\n1700000000,0,0\n1700000001,1,0\n1700000002,1,1\n1700000003,0,1\n1700000004,0,0\n")
            .unwrap();
        assert!(s.closed && (s.duration_s() - 4.0).abs() < 1e-12);
        // Arrays: the sample's index + 1 as the line.
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let (x, y) = ([0.0, 1.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0, 0.0]);
        let e = Samples::from_arrays("a", &[0.0, 1.0, 2.0, 1e300, 4e300], &x, &y).unwrap_err();
        assert_eq!(
            e.to_string(),
            "a:4: field 0 (`t_s`) = 1e300 s is beyond ±1e10 s (times are in seconds: nanoseconds or microseconds?)"
        );
        let e = Samples::from_arrays("a", &t, &[0.0, 1e300, 1.0, 0.0, 0.0], &y).unwrap_err();
        assert_eq!(e.line, 2);
        assert!(matches!(e.kind, TrackErrorKind::CoordinateOutOfRange { column: "x_m", .. }), "{e}");
        assert!(Samples::from_arrays("a", &t, &x, &y).unwrap().closed);
    }

    /// A closed square lap, checked by the loader.
    fn square() -> Samples {
        Samples::from_arrays("sq", &[0.0, 1.0, 2.0, 3.0, 4.0], &[0.0, 1.0, 1.0, 0.0, 0.0], &[0.0, 0.0, 1.0, 1.0, 0.0])
            .unwrap()
    }

    #[test]
    fn samples_built_by_hand_are_validated_like_loaded_ones() {
        let ok = square();
        assert_eq!(ok.validate("sq"), Ok(()));
        let with_speeds = Samples { speeds_mps: Some(vec![2.0; 5]), ..ok.clone() };
        assert_eq!(with_speeds.validate("sq"), Ok(()));
        let refused = |s: Samples| s.validate("sq").unwrap_err();
        let e = refused(Samples { points: vec![[0.0, 0.0], [1e300, 0.0], [1e300, 1e300], [0.0, 1e300]], ..ok.clone() });
        assert_eq!(e.line, 2);
        assert!(matches!(e.kind, TrackErrorKind::CoordinateOutOfRange { column: "x_m", .. }), "{e}");
        let e = refused(Samples { t_s: vec![0.0, 1.0, f64::NAN, 3.0, 4.0], ..ok.clone() });
        assert_eq!(e.to_string(), "sq:3: field 0 (`t_s`) is not finite: `NaN`");
        let e = refused(Samples { t_s: vec![0.0, 1.0, 2.0, 3.0, 1e300], ..ok.clone() });
        assert!(matches!(e.kind, TrackErrorKind::TimeOutOfRange { .. }) && e.line == 5, "{e}");
        let e = refused(Samples { t_s: vec![0.0, 1.0, 2.0, 2.0, 4.0], ..ok.clone() });
        assert!(matches!(e.kind, TrackErrorKind::TimeNotIncreasing { previous_line: 3, .. }) && e.line == 4, "{e}");
        let e = refused(Samples { speeds_mps: Some(vec![2.0, 2.0, 1e300, 2.0, 2.0]), ..ok.clone() });
        assert_eq!(e.line, 3);
        assert!(
            e.to_string().starts_with("sq:3: field 0 (`speeds_mps`) = 1e300 m/s is outside 0.01 to 100 m/s"),
            "{e}"
        );
        let e = refused(Samples { speeds_mps: Some(vec![2.0, -1.0, 2.0, 2.0, 2.0]), ..ok.clone() });
        assert_eq!(e.to_string(), "sq:2: `speeds_mps` must be > 0, got -1");
        let e = refused(Samples { t_s: vec![0.0, 1.0, 2.0, 3.0], ..ok.clone() });
        assert_eq!(e.to_string(), "sq: 4 times (`t_s`) for 4 point(s), need 5");
        let e = refused(Samples { speeds_mps: Some(vec![2.0; 4]), ..ok.clone() });
        assert!(matches!(e.kind, TrackErrorKind::CountMismatch { found: 4, expected: 5, .. }), "{e}");
        let e = refused(Samples { t_s: vec![0.0, 1.0], points: vec![], speeds_mps: None, closed: true });
        assert!(matches!(e.kind, TrackErrorKind::CountMismatch { found: 2, expected: 1, .. }), "{e}");
        assert_eq!(
            refused(Samples { t_s: vec![0.0], points: vec![], speeds_mps: None, closed: true }).kind,
            TrackErrorKind::Empty
        );
        assert_eq!(
            refused(Samples { t_s: vec![], points: vec![], speeds_mps: None, closed: false }).kind,
            TrackErrorKind::Empty
        );
        let e = refused(Samples { t_s: vec![0.0, 1.0, 2.0, 3.0], points: ok.points[..3].to_vec(), ..ok.clone() });
        assert_eq!(e.kind, TrackErrorKind::TooFewPoints(3));
    }

    #[test]
    fn a_trajectory_from_bad_samples_built_by_hand_is_an_error_not_a_panic() {
        let ok = square();
        let huge = Samples { points: vec![[0.0, 0.0], [1e300, 0.0], [1e300, 1e300], [0.0, 1e300]], ..ok.clone() };
        let fast = Samples { speeds_mps: Some(vec![1e300; 5]), ..ok.clone() };
        let empty = Samples { t_s: vec![], points: vec![], speeds_mps: None, closed: false };
        for bad in [huge, fast, empty] {
            let e = crate::Trajectory::from_samples("hand", &bad).unwrap_err();
            assert!(matches!(e, crate::TrajectoryError::InvalidSamples(_)), "{e}");
            assert!(e.to_string().starts_with("reference samples: hand"), "{e}");
        }
        assert!(crate::Trajectory::from_samples("hand", &ok).is_ok());
    }

    proptest::proptest! {
        #[test]
        fn mutated_sample_files_never_crash_the_parser(
            edits in proptest::collection::vec((0usize..2000, proptest::num::u8::ANY), 0..8),
        ) {
            let mut bytes = circle(40, true).into_bytes();
            for (at, b) in edits {
                let i = at % bytes.len();
                bytes[i] = b;
            }
            if let Ok(s) = parse(&String::from_utf8_lossy(&bytes)) {
                proptest::prop_assert!(s.points.len() >= 4 && s.duration_s() > 0.0);
                let _ = crate::Trajectory::from_samples("m", &s);
            }
        }

        #[test]
        fn random_text_never_crashes_the_sample_parser(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..300)) {
            let text = format!("t_s,x_m,y_m\n{}", String::from_utf8_lossy(&bytes));
            let _ = parse(&text);
        }
    }
}
