//! Errors of track loading and trajectory building.

use std::path::PathBuf;

/// What is wrong with a track file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrackErrorKind {
    /// The file holds no data lines.
    #[error("no points (empty file)")]
    Empty,
    /// Fewer points than a closed spline needs.
    #[error("{0} point(s), a track needs at least 4")]
    TooFewPoints(usize),
    /// A field does not parse as a number.
    #[error("field {field} (`{column}`) is not a number: `{text}`")]
    NotANumber {
        /// 1-based field index.
        field: usize,
        /// Column name of the format.
        column: &'static str,
        /// The offending text.
        text: String,
    },
    /// A field parses but is NaN or infinite.
    #[error("field {field} (`{column}`) is not finite: `{text}`")]
    NotFinite {
        /// 1-based field index.
        field: usize,
        /// Column name of the format.
        column: &'static str,
        /// The offending text.
        text: String,
    },
    /// A track width is negative.
    #[error("field {field} (`{column}`) is a negative width: {value}")]
    NegativeWidth {
        /// 1-based field index.
        field: usize,
        /// Column name of the format.
        column: &'static str,
        /// The value read.
        value: f64,
    },
    /// The line has the wrong number of fields.
    #[error("{found} field(s), the {format} format has {expected}")]
    ColumnCount {
        /// Fields found on the line.
        found: usize,
        /// Fields the format has.
        expected: usize,
        /// Format name.
        format: &'static str,
    },
    /// A point repeats the one before it (a zero-length segment).
    #[error("point repeats the point of line {previous_line}")]
    RepeatedPoint {
        /// Line of the previous, identical point.
        previous_line: usize,
    },
    /// Every point of the file is the same point.
    #[error("all {count} points are the same point ({}, {}): a track needs a centre line", point[0], point[1])]
    AllPointsEqual {
        /// Number of points.
        count: usize,
        /// The point, m.
        point: [f64; 2],
    },
    /// A segment shorter than [`MIN_SEGMENT_M`](crate::geometry::MIN_SEGMENT_M): a repeated
    /// point written with rounding.
    #[error(
        "the segment from line {previous_line} is {length_m:.3e} m long, below {} m (a repeated point?)",
        crate::geometry::MIN_SEGMENT_M
    )]
    ShortSegment {
        /// Line of the previous point.
        previous_line: usize,
        /// Length of the segment, m.
        length_m: f64,
    },
    /// The polygon turns back on itself at this point (see
    /// [`MAX_TURN_DEG`](crate::geometry::MAX_TURN_DEG)).
    #[error(
        "the track turns by {turn_deg:.1}° at this point, more than {}° between consecutive segments: it folds back on itself",
        crate::geometry::MAX_TURN_DEG
    )]
    FoldBack {
        /// Angle between the segment into the point and the segment out of it, degrees.
        turn_deg: f64,
    },
    /// A coordinate beyond [`MAX_COORDINATE_M`](crate::geometry::MAX_COORDINATE_M).
    #[error(
        "field {field} (`{column}`) = {value:e} m is beyond ±{:e} m, where f64 loses the precision a track needs (shift the track to a local origin)",
        crate::geometry::MAX_COORDINATE_M
    )]
    CoordinateOutOfRange {
        /// 1-based field index of the file's format (1 for x, 2 for y of arrays).
        field: usize,
        /// Column name.
        column: &'static str,
        /// The value read, m.
        value: f64,
    },
    /// A sample's time is not after the previous sample's.
    #[error("time {t_s} s does not increase (line {previous_line}: {previous_t_s} s)")]
    TimeNotIncreasing {
        /// Line (or index + 1) of the previous sample.
        previous_line: usize,
        /// This sample's time, s.
        t_s: f64,
        /// The previous sample's time, s.
        previous_t_s: f64,
    },
    /// Two samples so far apart for their time step that the data must have a gap.
    #[error(
        "{distance_m:.3} m in {dt_s:.4} s from line {previous_line}: {:.1} m/s, above the {} m/s a car can drive (a jump in the data?)",
        distance_m / dt_s,
        crate::samples::MAX_SAMPLE_SPEED_MPS
    )]
    Jump {
        /// Line (or index + 1) of the previous sample.
        previous_line: usize,
        /// Distance between the two samples, m.
        distance_m: f64,
        /// Time between them, s.
        dt_s: f64,
    },
    /// A speed column holds a value that is not above 0.
    #[error("`{column}` must be > 0, got {value}")]
    NotPositiveSpeed {
        /// Column name.
        column: &'static str,
        /// The value read.
        value: f64,
    },
    /// A speed above 0 but outside [`SPEED_RANGE_MPS`](crate::SPEED_RANGE_MPS) (or infinite):
    /// a wrong unit or a corrupted file, not a car.
    #[error(
        "field {field} (`{column}`) = {value:e} m/s is outside {} to {} m/s (no F1tenth car reaches 100 m/s; slower laps take days to simulate)",
        crate::SPEED_RANGE_MPS.0,
        crate::SPEED_RANGE_MPS.1
    )]
    SpeedOutOfRange {
        /// 1-based field index of the file's format (0 for arrays).
        field: usize,
        /// Column name.
        column: &'static str,
        /// The value read, m/s.
        value: f64,
    },
    /// A sample time beyond ±[`MAX_SAMPLE_TIME_S`](crate::MAX_SAMPLE_TIME_S).
    #[error(
        "field {field} (`{column}`) = {value:e} s is beyond ±{:e} s (times are in seconds: nanoseconds or microseconds?)",
        crate::MAX_SAMPLE_TIME_S
    )]
    TimeOutOfRange {
        /// 1-based field index of the file's format (0 for arrays).
        field: usize,
        /// Column name.
        column: &'static str,
        /// The value read, s.
        value: f64,
    },
    /// An array that must hold one value per point (or per time) has another length.
    #[error("{found} {what} for {points} point(s), need {expected}")]
    CountMismatch {
        /// What the array holds, with its field name.
        what: &'static str,
        /// Its length.
        found: usize,
        /// Number of points.
        points: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A required column is not in the header.
    #[error("no column `{column}` in the header (found: {found})")]
    MissingColumn {
        /// The column wanted.
        column: &'static str,
        /// The columns the header names.
        found: String,
    },
    /// Arrays of samples of different lengths.
    #[error("t, x and y have different lengths ({t}, {x}, {y})")]
    LengthMismatch {
        /// Length of t.
        t: usize,
        /// Length of x.
        x: usize,
        /// Length of y.
        y: usize,
    },
    /// A race line was asked for, and the file is in another format.
    #[error(
        "not a race-line file (the {0} format); race lines are `s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2`"
    )]
    NotARaceLine(&'static str),
    /// The file could not be read.
    #[error("cannot read: {0}")]
    Io(String),
    /// A track name that is neither built in, nor a file, nor found in the tracks directory.
    #[error("unknown track; built-in tracks are {builtins}{hint}")]
    Unknown {
        /// Comma-separated built-in names.
        builtins: String,
        /// Where else it was looked for.
        hint: String,
    },
}

/// A track that could not be loaded: the file, the 1-based line (0 when the problem is the file
/// as a whole) and the problem.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}{}: {kind}", file.display(), line_suffix(*line))]
pub struct TrackError {
    /// The file (or track name) that failed.
    pub file: PathBuf,
    /// 1-based line number, 0 for the file as a whole.
    pub line: usize,
    /// The problem.
    pub kind: TrackErrorKind,
}

fn line_suffix(line: usize) -> String {
    if line == 0 { String::new() } else { format!(":{line}") }
}

/// A trajectory that cannot be built from the given settings.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// A setting is not finite or not strictly positive.
    #[error("trajectory setting `{0}` must be finite and > 0")]
    NotPositive(&'static str),
    /// `u_min` is negative or not finite.
    #[error("trajectory setting `u_min_mps` must be finite and >= 0")]
    MinimumSpeed,
    /// The speed bound at some waypoint is not above 0 (with `u_min = 0` and a zero limit).
    #[error(
        "the speed limit {limit_mps:.3} m/s at waypoint {waypoint} (curvature {kappa_radpm:.3} rad/m) is not above 0 and u_min is {u_min_mps} m/s: raise u_min"
    )]
    LimitBelowMinimum {
        /// Waypoint index.
        waypoint: usize,
        /// The speed limit there, m/s.
        limit_mps: f64,
        /// Curvature there, rad/m.
        kappa_radpm: f64,
        /// The requested minimum, m/s.
        u_min_mps: f64,
    },
    /// A setting outside its documented range.
    #[error("trajectory setting `{field}` = {value:?} is out of range: {range}")]
    OutOfRange {
        /// The setting.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The range and its reason.
        range: &'static str,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("`{field}` must be finite, got {value}")]
    NotFinite {
        /// The argument.
        field: &'static str,
        /// The value given.
        value: f64,
    },
    /// Samples of a reference that do not make a time law.
    #[error("reference samples: {0}")]
    BadSamples(String),
    /// Samples (built by hand: [`Samples`](crate::Samples) has public fields) that break an
    /// invariant of [`Samples::validate`](crate::Samples::validate).
    #[error("reference samples: {0}")]
    InvalidSamples(TrackError),
    /// The curvature speed limit returned a non-finite or non-positive speed.
    #[error("the curvature speed limit gave {limit_mps} m/s at waypoint {waypoint}")]
    BadLimit {
        /// Waypoint index.
        waypoint: usize,
        /// The value returned.
        limit_mps: f64,
    },
}
