//! Closed race tracks: centre line and widths, loaded from the F1tenth CSV formats.

use std::path::{Path, PathBuf};

use crate::{PeriodicSpline, Samples, TrackError, TrackErrorKind, builtin};

/// Half width used for race-line files, which carry no widths: the 2.2 m of the TUMFTM /
/// F1tenth tracks, m.
pub const RACELINE_HALF_WIDTH_M: f64 = 1.1;

/// File formats of the public f1tenth_racetracks repository.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TrackFormat {
    /// `x_m, y_m, w_tr_right_m, w_tr_left_m`, comma separated, `#` comments.
    CenterLine,
    /// `s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2`, semicolon separated.
    RaceLine,
}

impl TrackFormat {
    fn columns(self) -> &'static [&'static str] {
        match self {
            Self::CenterLine => &COLUMN_NAMES,
            Self::RaceLine => &["s_m", "x_m", "y_m", "psi_rad", "kappa_radpm", "vx_mps", "ax_mps2"],
        }
    }

    fn separator(self) -> char {
        match self {
            Self::CenterLine => ',',
            Self::RaceLine => ';',
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::CenterLine => "centre-line",
            Self::RaceLine => "race-line",
        }
    }
}

/// A closed track: points of the centre line (the last connects back to the first) with the
/// track width to the right and to the left of each.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Track name (the file stem without `_centerline`, or the built-in name).
    pub name: String,
    /// Centre-line points `(x, y)`, m.
    pub points: Vec<[f64; 2]>,
    /// Width to the right of each point, m.
    pub w_right_m: Vec<f64>,
    /// Width to the left of each point, m.
    pub w_left_m: Vec<f64>,
}

impl Track {
    /// Find a track by built-in name, file path, or name in `tracks_dir` (see [`find_file`]).
    ///
    /// # Errors
    /// A [`TrackError`] naming the file and line of a malformed file, or listing where an
    /// unknown name was looked for.
    pub fn resolve(name_or_path: &str, tracks_dir: Option<&Path>) -> Result<Self, TrackError> {
        if let Some(t) = builtin::by_name(name_or_path) {
            return Ok(t);
        }
        Self::load(&find_file(name_or_path, tracks_dir, "centerline")?)
    }

    /// The race line of a track: a race-line file, or `<Name>_raceline.csv` found in
    /// `tracks_dir` like the centre line (see [`find_file`]). Built-in tracks have none.
    ///
    /// # Errors
    /// A [`TrackError`] naming the file and line of a malformed file, or where it was looked for.
    pub fn resolve_raceline(name_or_path: &str, tracks_dir: Option<&Path>) -> Result<Samples, TrackError> {
        if builtin::by_name(name_or_path).is_some() {
            return Err(TrackError {
                file: PathBuf::from(name_or_path),
                line: 0,
                kind: TrackErrorKind::Unknown {
                    builtins: builtin::NAMES.join(", "),
                    hint: " (they have no race line; race lines are `<Name>_raceline.csv` in the tracks directory)"
                        .into(),
                },
            });
        }
        let path = find_file(name_or_path, tracks_dir, "raceline")?;
        let text = read(&path)?;
        let (format, rows) = read_rows(&path, &text)?;
        if format != TrackFormat::RaceLine {
            return Err(TrackError { file: path, line: 0, kind: TrackErrorKind::NotARaceLine(format.name()) });
        }
        let rows: Vec<(usize, [f64; 2], f64)> = rows.iter().map(|(line, v)| (*line, [v[1], v[2]], v[5])).collect();
        Samples::from_raceline_rows(&path, 6, &rows)
    }

    /// Load a track file; the format is told by the separator of the first data line.
    ///
    /// # Errors
    /// A [`TrackError`] with the file, the line and the problem.
    pub fn load(path: &Path) -> Result<Self, TrackError> {
        let text = read(path)?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("track");
        let name = stem.trim_end_matches("_centerline").trim_end_matches("_raceline");
        Self::parse(name, path, &text)
    }

    /// A track from its centre line and widths, checked as a track file is: one width to the
    /// right and one to the left of each point; coordinates finite; widths finite and not
    /// negative; then the polygon rules of [`Track::parse`] (a last point equal to the first is
    /// dropped; not all points equal, no repeated or too close point, no fold-back, coordinates
    /// within ±[`MAX_COORDINATE_M`](crate::geometry::MAX_COORDINATE_M), at least 4 points).
    /// The points and widths are kept as given (bit for bit), so a track built here and the same
    /// track read from a file are equal.
    ///
    /// Every loader ([`Track::parse`], [`Track::load`], [`Track::resolve`], the built-in
    /// tracks) runs these checks, in this one function. The fields stay public for reading; a
    /// `Track { .. }` literal skips the checks.
    ///
    /// # Errors
    /// A [`TrackError`] with `name` as the file, the point's index + 1 as the line (0 for the
    /// track as a whole) and the problem, the fields numbered as in the centre-line format
    /// (1 `x_m`, 2 `y_m`, 3 `w_tr_right_m`, 4 `w_tr_left_m`).
    pub fn new(
        name: impl Into<String>,
        points: Vec<[f64; 2]>,
        w_right_m: Vec<f64>,
        w_left_m: Vec<f64>,
    ) -> Result<Self, TrackError> {
        let name = name.into();
        let file = PathBuf::from(&name);
        let lines = (1..=points.len()).collect();
        Self::checked(name, &file, lines, points, w_right_m, w_left_m)
    }

    /// [`Track::new`] with errors naming `file` and the 1-based `lines` the points came from.
    fn checked(
        name: String,
        file: &Path,
        mut lines: Vec<usize>,
        mut points: Vec<[f64; 2]>,
        mut w_right_m: Vec<f64>,
        mut w_left_m: Vec<f64>,
    ) -> Result<Self, TrackError> {
        let err = |line: usize, kind| TrackError { file: file.to_path_buf(), line, kind };
        let n = points.len();
        for (what, found) in
            [("right widths (`w_tr_right_m`)", w_right_m.len()), ("left widths (`w_tr_left_m`)", w_left_m.len())]
        {
            if found != n {
                return Err(err(0, TrackErrorKind::CountMismatch { what, found, points: n, expected: n }));
            }
        }
        let line_of = |i: usize| lines.get(i).copied().unwrap_or(0);
        for (i, p) in points.iter().enumerate() {
            for (k, v) in [p[0], p[1]].into_iter().enumerate() {
                if !v.is_finite() {
                    let kind = TrackErrorKind::NotFinite { field: k + 1, column: COLUMN_NAMES[k], text: v.to_string() };
                    return Err(err(line_of(i), kind));
                }
            }
            for (k, v) in [(2, w_right_m[i]), (3, w_left_m[i])] {
                check_width(k + 1, COLUMN_NAMES[k], v).map_err(|kind| err(line_of(i), kind))?;
            }
        }
        if points.is_empty() {
            return Err(err(0, TrackErrorKind::Empty));
        }
        if points.len() > 1 && points.iter().all(|p| *p == points[0]) {
            return Err(err(0, TrackErrorKind::AllPointsEqual { count: points.len(), point: points[0] }));
        }
        if points.len() > 1 && points[0] == points[points.len() - 1] {
            points.pop();
            w_right_m.pop();
            w_left_m.pop();
            lines.pop();
        }
        // A repeated point is named even in a file too short for a track; a turn is only one
        // when there are enough points to make a track.
        match crate::geometry::check_polyline(&points, true) {
            Err(problem) if points.len() >= 4 || !matches!(problem.1, TrackErrorKind::FoldBack { .. }) => {
                return Err(polyline_error(file, &lines, problem));
            }
            _ => {}
        }
        if points.len() < 4 {
            return Err(err(0, TrackErrorKind::TooFewPoints(points.len())));
        }
        Ok(Self { name, points, w_right_m, w_left_m })
    }

    /// Parse track text. `file` is only used in error messages.
    ///
    /// Every field must be a finite number, widths not negative. A last point equal to the first
    /// (an explicitly closed loop) is dropped. The polygon must make a track
    /// ([`check_polyline`](crate::geometry::check_polyline)): coordinates within
    /// ±[`MAX_COORDINATE_M`](crate::geometry::MAX_COORDINATE_M), not all points equal, no point
    /// equal (or within [`MIN_SEGMENT_M`](crate::geometry::MIN_SEGMENT_M)) to its predecessor,
    /// no turn above [`MAX_TURN_DEG`](crate::geometry::MAX_TURN_DEG) at a point (a fold-back).
    /// The checks after reading are [`Track::new`]'s.
    ///
    /// # Errors
    /// A [`TrackError`] with the file, the line and the problem.
    pub fn parse(name: &str, file: &Path, text: &str) -> Result<Self, TrackError> {
        let (format, rows) = read_rows(file, text)?;
        let mut lines = Vec::with_capacity(rows.len());
        let (mut points, mut w_right_m, mut w_left_m) = (Vec::new(), Vec::new(), Vec::new());
        for &(line_no, values) in &rows {
            let (p, wr, wl) = match format {
                TrackFormat::CenterLine => ([values[0], values[1]], values[2], values[3]),
                TrackFormat::RaceLine => ([values[1], values[2]], RACELINE_HALF_WIDTH_M, RACELINE_HALF_WIDTH_M),
            };
            points.push(p);
            w_right_m.push(wr);
            w_left_m.push(wl);
            lines.push(line_no);
        }
        Self::checked(name.to_string(), file, lines, points, w_right_m, w_left_m)
    }

    /// The periodic cubic spline through the centre line.
    pub fn spline(&self) -> PeriodicSpline {
        PeriodicSpline::through(&self.points)
    }

    /// Length of the closed centre-line polygon, m.
    pub fn polyline_length_m(&self) -> f64 {
        let n = self.points.len();
        (0..n)
            .map(|i| {
                let (a, b) = (self.points[i], self.points[(i + 1) % n]);
                (b[0] - a[0]).hypot(b[1] - a[1])
            })
            .sum()
    }

    /// Smallest and largest total width (right + left) over the points, m.
    pub fn width_range_m(&self) -> (f64, f64) {
        self.w_right_m.iter().zip(&self.w_left_m).fold((f64::INFINITY, 0.0f64), |(lo, hi), (r, l)| {
            let w = r + l;
            (lo.min(w), hi.max(w))
        })
    }

    /// The smaller of the two half widths at waypoint `i` (the start of spline segment `i`),
    /// m: the distance from the centre line at which a car there has left the track; infinite
    /// for an index past the waypoints.
    pub fn half_width_m(&self, i: usize) -> f64 {
        let side = |w: &[f64]| w.get(i).copied().unwrap_or(f64::INFINITY);
        side(&self.w_left_m).min(side(&self.w_right_m))
    }

    /// Write the track in the centre-line CSV format.
    pub fn to_centerline_csv(&self) -> String {
        let mut s = String::from("# x_m, y_m, w_tr_right_m, w_tr_left_m\n");
        for ((p, r), l) in self.points.iter().zip(&self.w_right_m).zip(&self.w_left_m) {
            s.push_str(&format!("{:.6}, {:.6}, {}, {}\n", p[0], p[1], r, l));
        }
        s
    }
}

/// The file of track `name` of kind `suffix` (`centerline` or `raceline`): `name` itself when it
/// is a file; else, in `tracks_dir`, `<Name>_<suffix>.csv` (the flat layout), `<Name>/<Name>_<suffix>.csv`
/// (the layout of the public f1tenth_racetracks repository) or `<Name>.csv`, with names matched
/// ignoring case, spaces, `_` and `-` (`"brands hatch"` finds `BrandsHatch/BrandsHatch_centerline.csv`).
///
/// # Errors
/// [`TrackErrorKind::Unknown`] saying where it was looked for.
pub fn find_file(name: &str, tracks_dir: Option<&Path>, suffix: &str) -> Result<PathBuf, TrackError> {
    let as_path = Path::new(name);
    if as_path.is_file() {
        return Ok(as_path.to_path_buf());
    }
    let unknown = |hint: String| TrackError {
        file: PathBuf::from(name),
        line: 0,
        kind: TrackErrorKind::Unknown { builtins: builtin::NAMES.join(", "), hint },
    };
    let Some(dir) = tracks_dir else {
        return Err(unknown("; not a file (give --tracks-dir or set KFC_TRACKS_DIR to look up track names)".into()));
    };
    let want = normalize(name);
    let file_of = |stem: &str| {
        let s = normalize(stem);
        s == format!("{want}{}", normalize(suffix)) || (suffix == "centerline" && s == want)
    };
    let mut entries: Vec<(PathBuf, bool)> = std::fs::read_dir(dir)
        .map(|rd| rd.filter_map(|e| e.ok()).map(|e| (e.path(), e.path().is_dir())).collect())
        .unwrap_or_default();
    entries.sort();
    let csv_stem = |p: &Path| {
        (p.extension().and_then(|e| e.to_str()) == Some("csv"))
            .then(|| p.file_stem().and_then(|s| s.to_str()))
            .flatten()
            .map(str::to_string)
    };
    // The flat layout first, then one folder per track.
    for (path, is_dir) in &entries {
        if !is_dir && csv_stem(path).is_some_and(|s| file_of(&s)) {
            return Ok(path.clone());
        }
    }
    for (path, is_dir) in &entries {
        let folder = path.file_name().and_then(|s| s.to_str()).map(normalize);
        if *is_dir && folder.as_deref() == Some(want.as_str()) {
            let mut inner: Vec<PathBuf> = std::fs::read_dir(path)
                .map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.path()).collect())
                .unwrap_or_default();
            inner.sort();
            if let Some(p) = inner.into_iter().find(|p| csv_stem(p).is_some_and(|s| file_of(&s))) {
                return Ok(p);
            }
        }
    }
    Err(unknown(format!(
        "; not a file, and no {name}_{suffix}.csv or {name}/{name}_{suffix}.csv in {} (names match ignoring case and spaces)",
        dir.display()
    )))
}

/// A track name for matching: lower case, without spaces, `_` and `-`.
fn normalize(name: &str) -> String {
    name.chars().filter(|c| !matches!(c, ' ' | '_' | '-')).flat_map(char::to_lowercase).collect()
}

/// The [`TrackError`] of a problem [`check_polyline`](crate::geometry::check_polyline) found:
/// point indices mapped to the 1-based `lines` of the points.
pub(crate) fn polyline_error(file: &Path, lines: &[usize], (i, kind): (usize, TrackErrorKind)) -> TrackError {
    let line_of = |i: usize| lines.get(i).copied().unwrap_or(0);
    let kind = match kind {
        TrackErrorKind::RepeatedPoint { previous_line } => {
            TrackErrorKind::RepeatedPoint { previous_line: line_of(previous_line) }
        }
        TrackErrorKind::ShortSegment { previous_line, length_m } => {
            TrackErrorKind::ShortSegment { previous_line: line_of(previous_line), length_m }
        }
        other => other,
    };
    let line = if matches!(kind, TrackErrorKind::AllPointsEqual { .. }) { 0 } else { line_of(i) };
    TrackError { file: file.to_path_buf(), line, kind }
}

/// The text of `path`, or a [`TrackError`] with the OS's reason.
pub(crate) fn read(path: &Path) -> Result<String, TrackError> {
    std::fs::read_to_string(path).map_err(|e| TrackError {
        file: path.to_path_buf(),
        line: 0,
        kind: TrackErrorKind::Io(e.to_string()),
    })
}

/// Column names of the centre-line format, the field names of [`Track::new`]'s errors.
const COLUMN_NAMES: [&str; 4] = ["x_m", "y_m", "w_tr_right_m", "w_tr_left_m"];

/// A track width `value` (field `field`, column `column`) finite and not negative: the one rule
/// of track files and [`Track::new`].
fn check_width(field: usize, column: &'static str, value: f64) -> Result<(), TrackErrorKind> {
    if !value.is_finite() {
        Err(TrackErrorKind::NotFinite { field, column, text: value.to_string() })
    } else if value < 0.0 {
        Err(TrackErrorKind::NegativeWidth { field, column, value })
    } else {
        Ok(())
    }
}

/// A data line of a track file: its 1-based line and its values (the format's columns).
type Row = (usize, [f64; 7]);

/// The data rows of a track file with their 1-based lines, every value parsed and checked
/// (finite; widths not negative); the format is told by the separator of the first data line.
fn read_rows(file: &Path, text: &str) -> Result<(TrackFormat, Vec<Row>), TrackError> {
    let err = |line: usize, kind| TrackError { file: file.to_path_buf(), line, kind };
    let mut format = None;
    let mut rows = Vec::new();
    for (idx, raw) in text.lines().enumerate() {
        let line_no = idx + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fmt =
            *format.get_or_insert(if line.contains(';') { TrackFormat::RaceLine } else { TrackFormat::CenterLine });
        let columns = fmt.columns();
        let fields: Vec<&str> = line.split(fmt.separator()).map(str::trim).collect();
        if fields.len() != columns.len() {
            return Err(err(
                line_no,
                TrackErrorKind::ColumnCount { found: fields.len(), expected: columns.len(), format: fmt.name() },
            ));
        }
        let mut values = [0.0; 7];
        for (k, text) in fields.iter().enumerate() {
            let v: f64 = text.parse().map_err(|_| {
                err(line_no, TrackErrorKind::NotANumber { field: k + 1, column: columns[k], text: (*text).to_string() })
            })?;
            if !v.is_finite() {
                return Err(err(
                    line_no,
                    TrackErrorKind::NotFinite { field: k + 1, column: columns[k], text: (*text).to_string() },
                ));
            }
            values[k] = v;
        }
        let xy = match fmt {
            TrackFormat::CenterLine => [0, 1],
            TrackFormat::RaceLine => [1, 2],
        };
        for k in xy {
            crate::geometry::check_coordinate(k + 1, columns[k], values[k]).map_err(|kind| err(line_no, kind))?;
        }
        if fmt == TrackFormat::CenterLine {
            for k in [2, 3] {
                check_width(k + 1, columns[k], values[k]).map_err(|kind| err(line_no, kind))?;
            }
        }
        rows.push((line_no, values));
    }
    Ok((format.unwrap_or(TrackFormat::CenterLine), rows))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Track, TrackError> {
        Track::parse("t", Path::new("t.csv"), text)
    }

    const SQUARE: &str = "# x_m, y_m, w_tr_right_m, w_tr_left_m\n0,0,1,1\n1,0,1,1\n1,1,1,1\n0,1,1,1\n";

    #[test]
    fn reads_centre_line_with_comments() {
        let t = parse(SQUARE).unwrap();
        assert_eq!(t.points.len(), 4);
        assert_eq!(t.width_range_m(), (2.0, 2.0));
        assert!((t.polyline_length_m() - 4.0).abs() < 1e-12);
    }

    #[test]
    fn drops_an_explicit_closing_point() {
        let t = parse(&format!("{SQUARE}0,0,1,1\n")).unwrap();
        assert_eq!(t.points.len(), 4);
    }

    #[test]
    fn reads_race_line_format() {
        let text = "# a\n# b\n# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2\n\
                    0;0;0;0;0;1;0\n1;1;0;0;0;1;0\n2;1;1;0;0;1;0\n3;0;1;0;0;1;0\n";
        let t = parse(text).unwrap();
        assert_eq!(t.points[2], [1.0, 1.0]);
        assert_eq!(t.w_left_m[0], RACELINE_HALF_WIDTH_M);
    }

    #[test]
    fn errors_name_file_line_and_problem() {
        let e = parse("").unwrap_err();
        assert_eq!(e.to_string(), "t.csv: no points (empty file)");
        let e = parse("0,0,1,1\n").unwrap_err();
        assert_eq!(e.kind, TrackErrorKind::TooFewPoints(1));
        let e = parse("# c\n0,0,1,1\nabc,0,1,1\n").unwrap_err();
        assert_eq!(e.line, 3);
        assert!(e.to_string().starts_with("t.csv:3: field 1 (`x_m`) is not a number"), "{e}");
        let e = parse("0,0,1,1\n1,NaN,1,1\n").unwrap_err();
        assert!(e.to_string().contains("t.csv:2: field 2 (`y_m`) is not finite"), "{e}");
        let e = parse("0,0,1\n").unwrap_err();
        assert_eq!(e.to_string(), "t.csv:1: 3 field(s), the centre-line format has 4");
        let e = parse("0,0,1,1\n1,0,1,1\n1,0,1,1\n").unwrap_err();
        assert_eq!(e.to_string(), "t.csv:3: point repeats the point of line 2");
        let e = parse("0,0,1,-1\n").unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::NegativeWidth { field: 4, .. }));
    }

    #[test]
    fn degenerate_tracks_are_rejected_with_the_reason() {
        let e = parse("0,0,1,1\n0,0,1,1\n0,0,1,1\n0,0,1,1\n").unwrap_err();
        assert_eq!(e.to_string(), "t.csv: all 4 points are the same point (0, 0): a track needs a centre line");
        // Out along the x axis and back 0.1 mm beside it: a heading flip of π at the far end.
        let e = parse("0,0,1,1\n10,0,1,1\n20,0,1,1\n30,0,1,1\n20,0.0001,1,1\n10,0.0001,1,1\n").unwrap_err();
        // Closed, it folds at both ends; the first is the seam at line 1.
        assert_eq!(e.line, 1, "{e}");
        assert!(e.to_string().starts_with("t.csv:1: the track turns by 180.0° at this point, more than 120°"), "{e}");
        let e = parse("# c\n0,0,1,1\n1,0,1,1\n1.0000000001,0,1,1\n1,1,1,1\n0,1,1,1\n").unwrap_err();
        assert_eq!(e.line, 4, "{e}");
        assert!(e.to_string().contains("the segment from line 3 is 1.000e-10 m long"), "{e}");
        // An explicit closing point that repeats its predecessor: a zero-length seam.
        let e = parse(&format!("{SQUARE}0,1,1,1\n")).unwrap_err();
        assert_eq!(e.to_string(), "t.csv:6: point repeats the point of line 5");
    }

    #[test]
    fn coordinates_beyond_the_precision_bound_are_rejected() {
        let e = parse("1e12,0,1,1\n1,0,1,1\n1,1,1,1\n0,1,1,1\n").unwrap_err();
        assert_eq!(e.line, 1);
        assert!(e.to_string().starts_with("t.csv:1: field 1 (`x_m`) = 1e12 m is beyond ±1e7 m"), "{e}");
        let e = parse("0;0;-2e7;0;0;1;0\n").unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::CoordinateOutOfRange { field: 3, column: "y_m", .. }), "{e}");
        // UTM-sized coordinates load.
        parse("5000000.5,9000000,1,1\n5000001.5,9000000,1,1\n5000001.5,9000001,1,1\n5000000.5,9000001,1,1\n").unwrap();
    }

    #[test]
    fn every_builtin_track_passes_the_geometry_checks() {
        for t in builtin::all() {
            assert_eq!(crate::geometry::check_polyline(&t.points, true), Ok(()), "{}", t.name);
            let again = Track::parse(&t.name, Path::new("x.csv"), &t.to_centerline_csv()).unwrap();
            assert_eq!(again.points.len(), t.points.len());
        }
    }

    const CORNERS: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

    fn new(points: &[[f64; 2]], w_right_m: &[f64], w_left_m: &[f64]) -> Result<Track, TrackError> {
        Track::new("sq", points.to_vec(), w_right_m.to_vec(), w_left_m.to_vec())
    }

    #[test]
    fn new_makes_the_track_a_file_makes() {
        let t = new(&CORNERS, &[1.0; 4], &[1.0; 4]).unwrap();
        assert_eq!(t, Track::parse("sq", Path::new("sq.csv"), SQUARE).unwrap());
        // An explicit closing point is dropped, as in a file.
        let closed = [CORNERS[0], CORNERS[1], CORNERS[2], CORNERS[3], CORNERS[0]];
        assert_eq!(new(&closed, &[1.0; 5], &[1.0; 5]).unwrap(), t);
        // Zero widths pass, as in a file.
        assert!(new(&CORNERS, &[0.0; 4], &[1.0; 4]).is_ok());
    }

    #[test]
    fn new_refuses_what_a_file_is_refused_for_naming_the_point_and_the_field() {
        let e = new(&CORNERS, &[1.0; 3], &[1.0; 4]).unwrap_err();
        assert_eq!(e.to_string(), "sq: 3 right widths (`w_tr_right_m`) for 4 point(s), need 4");
        let e = new(&CORNERS, &[1.0; 4], &[1.0; 5]).unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::CountMismatch { found: 5, expected: 4, .. }), "{e}");
        let mut bad = CORNERS;
        bad[1][1] = f64::NAN;
        assert_eq!(
            new(&bad, &[1.0; 4], &[1.0; 4]).unwrap_err().to_string(),
            "sq:2: field 2 (`y_m`) is not finite: `NaN`"
        );
        bad[1][1] = 1e300;
        let e = new(&bad, &[1.0; 4], &[1.0; 4]).unwrap_err();
        assert_eq!(e.line, 2);
        assert!(matches!(e.kind, TrackErrorKind::CoordinateOutOfRange { field: 2, column: "y_m", .. }), "{e}");
        let e = new(&CORNERS, &[1.0; 4], &[1.0, 1.0, -1.0, 1.0]).unwrap_err();
        assert_eq!(e.to_string(), "sq:3: field 4 (`w_tr_left_m`) is a negative width: -1");
        let e = new(&CORNERS, &[1.0, f64::INFINITY, 1.0, 1.0], &[1.0; 4]).unwrap_err();
        assert_eq!(e.to_string(), "sq:2: field 3 (`w_tr_right_m`) is not finite: `inf`");
        let e = new(&CORNERS, &[f64::NAN; 4], &[1.0; 4]).unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::NotFinite { field: 3, .. }), "{e}");
        assert_eq!(new(&[], &[], &[]).unwrap_err().kind, TrackErrorKind::Empty);
        assert_eq!(new(&CORNERS[..3], &[1.0; 3], &[1.0; 3]).unwrap_err().kind, TrackErrorKind::TooFewPoints(3));
        let e = new(&[[2.0, 3.0]; 4], &[1.0; 4], &[1.0; 4]).unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::AllPointsEqual { count: 4, .. }), "{e}");
        let repeat = [CORNERS[0], CORNERS[1], CORNERS[1], CORNERS[2], CORNERS[3]];
        assert_eq!(
            new(&repeat, &[1.0; 5], &[1.0; 5]).unwrap_err().to_string(),
            "sq:3: point repeats the point of line 2"
        );
        let out_and_back = [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0], [20.0, 1e-4], [10.0, 1e-4]];
        let e = new(&out_and_back, &[1.0; 6], &[1.0; 6]).unwrap_err();
        assert!(matches!(e.kind, TrackErrorKind::FoldBack { .. }), "{e}");
    }

    /// A square race line in a temporary file, with `vx_mps` of its third data line (line 5 of
    /// the file) `vx`.
    fn raceline_file(tag: &str, vx: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kfc-raceline-speeds-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join(format!("{tag}_raceline.csv"));
        let text = format!(
            "# a race line\n# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2\n\
             0;0;0;0;0;2;0\n1;1;0;0;0;2;0\n2;1;1;0;0;{vx};0\n3;0;1;0;0;2;0\n4;0;0;0;0;2;0\n"
        );
        std::fs::write(&file, text).unwrap();
        file
    }

    #[test]
    fn race_lines_with_absurd_speeds_are_refused_naming_the_file_the_line_and_the_field() {
        for (tag, vx, message) in [
            ("huge", "1e300", "field 6 (`vx_mps`) = 1e300 m/s is outside 0.01 to 100 m/s"),
            ("fast", "100.5", "field 6 (`vx_mps`) = 1.005e2 m/s is outside 0.01 to 100 m/s"),
            ("crawl", "0.001", "field 6 (`vx_mps`) = 1e-3 m/s is outside 0.01 to 100 m/s"),
            ("tiny", "1e-300", "field 6 (`vx_mps`) = 1e-300 m/s is outside"),
            ("negative", "-3", "`vx_mps` must be > 0, got -3"),
            ("zero", "0", "`vx_mps` must be > 0, got 0"),
            ("infinite", "inf", "field 6 (`vx_mps`) is not finite: `inf`"),
            ("nan", "NaN", "field 6 (`vx_mps`) is not finite: `NaN`"),
        ] {
            let file = raceline_file(tag, vx);
            let e = Track::resolve_raceline(file.to_str().unwrap(), None).unwrap_err();
            assert_eq!((&e.file, e.line), (&file, 5), "{tag}: {e}");
            assert!(e.to_string().starts_with(&format!("{}:5: {message}", file.display())), "{tag}: {e}");
        }
        // The bounds themselves load.
        for (tag, vx) in [("top", "100"), ("bottom", "0.01")] {
            let line = Track::resolve_raceline(raceline_file(tag, vx).to_str().unwrap(), None).unwrap();
            assert!(crate::Trajectory::raceline(&line, tag, 1.0).is_ok(), "{tag}");
        }
        std::fs::remove_dir_all(std::env::temp_dir().join(format!("kfc-raceline-speeds-{}", std::process::id())))
            .unwrap();
    }

    #[test]
    fn unknown_name_lists_builtins() {
        let e = Track::resolve("nowhere-track", None).unwrap_err();
        assert!(e.to_string().contains("loop, figure8, uloop"), "{e}");
    }

    proptest::proptest! {
        #[test]
        fn random_bytes_never_crash_the_parser(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..400)) {
            let text = String::from_utf8_lossy(&bytes);
            let _ = parse(&text);
        }

        #[test]
        fn mutated_track_files_load_as_tracks_or_name_a_line_of_the_file(
            edits in proptest::collection::vec((proptest::num::usize::ANY, 0usize..14), 1..6),
        ) {
            const BYTES: &[u8; 14] = b"0-e9.,;\n#x 15N";
            let mut bytes = builtin::by_name("loop").unwrap().to_centerline_csv().into_bytes();
            for (at, b) in edits {
                let i = at % bytes.len();
                bytes[i] = BYTES[b];
            }
            let text = String::from_utf8_lossy(&bytes);
            match parse(&text) {
                Ok(t) => {
                    proptest::prop_assert!(crate::geometry::check_polyline(&t.points, true).is_ok());
                    let s = t.spline();
                    proptest::prop_assert!(s.period() > 0.0 && s.period().is_finite());
                    let max_kappa = (0..s.segments()).map(|i| s.eval_local(i, 0.0).curvature_radpm().abs()).fold(0.0, f64::max);
                    proptest::prop_assert!(max_kappa.is_finite(), "{max_kappa}");
                }
                Err(e) => proptest::prop_assert!(e.line <= text.lines().count(), "{e}"),
            }
        }

        #[test]
        fn random_numeric_lines_never_crash_the_parser(rows in proptest::collection::vec(proptest::array::uniform4(-3i8..3), 0..12)) {
            let text: String = rows.iter().map(|r| format!("{},{},{},{}\n", r[0], r[1], r[2], r[3])).collect();
            if let Ok(t) = parse(&text) {
                let s = t.spline();
                proptest::prop_assert!(s.period() > 0.0);
            }
        }
    }
}
