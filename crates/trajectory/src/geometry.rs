//! Checks of the polygon a spline is laid through: the geometry a track or a reference must
//! have before a spline, a speed profile or a simulation is sized by it.
//!
//! A periodic cubic spline goes through any polygon, but through a degenerate one it is no
//! track: a repeated point gives a zero-length segment (a division by zero in the chord slopes),
//! and a point where the polygon turns back (a track drawn out and back along itself) gives a
//! cusp whose curvature is millions of rad/m and a heading that flips by π in one step. The
//! bounds below are taken from the geometry of the tracks the car drives, with a wide margin.

use crate::TrackErrorKind;

/// Largest coordinate magnitude `|x|`, `|y|` of a point, m.
///
/// 1e7 m keeps UTM eastings and northings (below 1e7 m) and any local frame. At 1e7 m the spacing
/// of `f64` is 2 nm; at 1e12 m it is 0.12 mm, a quarter of a 100 Hz step at 5 cm/step, and the
/// spline's curvature drifts (IMS shifted by 1e12 m: minimum radius 13.40 m instead of 13.30 m);
/// at 1e15 m a 0.2 m point spacing is lost altogether. Beyond the bound the track is rejected:
/// shift it to a local origin.
pub const MAX_COORDINATE_M: f64 = 1e7;

/// Largest turn of the polygon at one point: the angle between the segment into a point and the
/// segment out of it, degrees.
///
/// A turn above 120° means the next segment runs back within 60° of where the previous one came
/// from: the track folds back on itself. The F1tenth tracks turn by at most 27° per point (Monza's
/// centre line; their race lines by at most 6°) and the built-in tracks by at most 10°; even a
/// square drawn by its 4 corners turns by only 90°. A real hairpin of radius 0.74 m (full lock)
/// turns by 120° per point only when its points are 1.3 m apart, coarser than any track file.
pub const MAX_TURN_DEG: f64 = 120.0;

/// Shortest segment between two consecutive points, m: 1 µm, 500 times the `f64` spacing at
/// [`MAX_COORDINATE_M`]. A shorter segment is a repeated point written with rounding (track
/// files space their points 0.1-0.4 m apart; a 100 Hz recording at 1 mm/s moves 10 µm).
pub const MIN_SEGMENT_M: f64 = 1e-6;

/// The first problem of the polygon `points` (closed: the last point joins the first), as the
/// index of the point where it is seen and its kind; `Ok` when a spline may be laid through it.
///
/// Checked in this order: coordinates finite and within [`MAX_COORDINATE_M`]; all points equal;
/// a point equal to its predecessor, or closer than [`MIN_SEGMENT_M`]; a turn above
/// [`MAX_TURN_DEG`] at a point (at every point of a closed polygon, at the inner points of an
/// open one). The caller maps the index to a file line. Fewer than 2 points are `Ok` here (the
/// callers count points themselves).
///
/// # Errors
/// `(index, kind)`: [`TrackErrorKind::CoordinateOutOfRange`], [`TrackErrorKind::AllPointsEqual`]
/// (index 0), [`TrackErrorKind::RepeatedPoint`] / [`TrackErrorKind::ShortSegment`] (at the later
/// point of the segment; `previous_line` holds the index of the earlier one, for the caller to
/// map) or [`TrackErrorKind::FoldBack`].
pub fn check_polyline(points: &[[f64; 2]], closed: bool) -> Result<(), (usize, TrackErrorKind)> {
    let n = points.len();
    for (i, p) in points.iter().enumerate() {
        for (k, (column, v)) in [("x_m", p[0]), ("y_m", p[1])].into_iter().enumerate() {
            check_coordinate(k + 1, column, v).map_err(|kind| (i, kind))?;
        }
    }
    if n < 2 {
        return Ok(());
    }
    if points.iter().all(|p| *p == points[0]) {
        return Err((0, TrackErrorKind::AllPointsEqual { count: n, point: points[0] }));
    }
    let segments = if closed { n } else { n - 1 };
    for i in 0..segments {
        let (a, j) = (points[i], (i + 1) % n);
        let b = points[j];
        let length_m = (b[0] - a[0]).hypot(b[1] - a[1]);
        if a == b {
            return Err((j, TrackErrorKind::RepeatedPoint { previous_line: i }));
        }
        if length_m < MIN_SEGMENT_M {
            return Err((j, TrackErrorKind::ShortSegment { previous_line: i, length_m }));
        }
    }
    let inner = if closed { 0..n } else { 1..n - 1 };
    for i in inner {
        let (a, b, c) = (points[(i + n - 1) % n], points[i], points[(i + 1) % n]);
        let turn_deg = turn_rad([b[0] - a[0], b[1] - a[1]], [c[0] - b[0], c[1] - b[1]]).to_degrees();
        if turn_deg > MAX_TURN_DEG {
            return Err((i, TrackErrorKind::FoldBack { turn_deg }));
        }
    }
    Ok(())
}

/// A coordinate `value` (field `field`, column `column` of its source) finite and within
/// ±[`MAX_COORDINATE_M`]: the one rule of every loader (track files, sample files, arrays).
///
/// # Errors
/// [`TrackErrorKind::CoordinateOutOfRange`] (also for NaN and infinities; the file loaders
/// report those as [`TrackErrorKind::NotFinite`] first, with the text read).
pub(crate) fn check_coordinate(field: usize, column: &'static str, value: f64) -> Result<(), TrackErrorKind> {
    if value.is_finite() && value.abs() <= MAX_COORDINATE_M {
        Ok(())
    } else {
        Err(TrackErrorKind::CoordinateOutOfRange { field, column, value })
    }
}

/// The unsigned angle from direction `u` to direction `v`, in `[0, π]`, rad.
fn turn_rad(u: [f64; 2], v: [f64; 2]) -> f64 {
    let cross = u[0] * v[1] - u[1] * v[0];
    let dot = u[0] * v[0] + u[1] * v[1];
    cross.atan2(dot).abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQUARE: [[f64; 2]; 4] = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];

    #[test]
    fn a_square_by_its_corners_passes() {
        assert_eq!(check_polyline(&SQUARE, true), Ok(()));
    }

    #[test]
    fn an_out_and_back_track_is_a_fold_back() {
        let pts = [[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0], [20.0, 1e-4], [10.0, 1e-4]];
        let (i, kind) = check_polyline(&pts, true).unwrap_err();
        assert_eq!(i, 0);
        let TrackErrorKind::FoldBack { turn_deg } = kind else { panic!("{kind:?}") };
        assert!(turn_deg > 179.9, "{turn_deg}");
        // Open: the seam does not count, the far end does.
        let (i, _) = check_polyline(&pts, false).unwrap_err();
        assert_eq!(i, 3);
    }

    #[test]
    fn a_turn_just_below_the_bound_passes_and_just_above_fails() {
        for (deg, ok) in [(MAX_TURN_DEG - 0.5, true), (MAX_TURN_DEG + 0.5, false)] {
            let a = deg.to_radians();
            let pts = [[-1.0, 0.0], [0.0, 0.0], [a.cos(), a.sin()]];
            assert_eq!(check_polyline(&pts, false).is_ok(), ok, "{deg}");
        }
    }

    #[test]
    fn degenerate_points_are_named() {
        let same = [[2.0, 3.0]; 5];
        assert_eq!(
            check_polyline(&same, true),
            Err((0, TrackErrorKind::AllPointsEqual { count: 5, point: [2.0, 3.0] }))
        );
        let repeat = [[0.0, 0.0], [1.0, 0.0], [1.0, 0.0], [1.0, 1.0]];
        assert_eq!(check_polyline(&repeat, true), Err((2, TrackErrorKind::RepeatedPoint { previous_line: 1 })));
        let seam = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]];
        assert_eq!(check_polyline(&seam, true), Err((0, TrackErrorKind::RepeatedPoint { previous_line: 4 })));
        assert_eq!(check_polyline(&seam, false), Ok(()));
        let short = [[0.0, 0.0], [1.0, 0.0], [1.0 + 1e-9, 0.0], [1.0, 1.0]];
        assert!(matches!(
            check_polyline(&short, true),
            Err((2, TrackErrorKind::ShortSegment { previous_line: 1, .. }))
        ));
        let far = [[0.0, 0.0], [1e12, 0.0]];
        assert!(matches!(
            check_polyline(&far, true),
            Err((1, TrackErrorKind::CoordinateOutOfRange { field: 1, column: "x_m", .. }))
        ));
        assert!(check_polyline(&[[f64::NAN, 0.0]], true).is_err());
    }
}
