//! Built-in small tracks, like the paper's real-world tracks in a motion-capture hall.
//!
//! Each is a closed chain of straights and circular arcs drawn by a "turtle", sampled every
//! 0.2 m at most, 2.2 m wide (1.1 m each side, as the F1tenth tracks), so the same error and
//! off-track thresholds apply to the small and the large tracks. Arc radii are at least 1.2 m,
//! well above the car's 0.74 m minimum turning radius at full lock, and parallel parts of a track
//! are at least 2.4 m apart so the 2.2 m wide track never overlaps itself (the figure 8 crosses
//! itself once, by design).
//!
//! | name | shape | length |
//! | --- | --- | --- |
//! | `loop` | stadium: two 5.29 m straights, two half circles of radius 1.5 m | 20.0 m |
//! | `figure8` | two 270° arcs of radius 2.235 m joined by straights crossing at 90° | 30.0 m |
//! | `uloop` | a U: 5.3 m base, 3.6 m arms, radius 1.2 m corners and caps | 30.1 m |
//!
//! The same tracks are in the repository's `tracks/` directory as centre-line CSV files
//! (`kfc track export` writes them; a test checks they match).

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use crate::Track;

/// Names of the built-in tracks.
pub const NAMES: [&str; 3] = ["loop", "figure8", "uloop"];

/// Half width of the built-in tracks, m.
pub const HALF_WIDTH_M: f64 = 1.1;

/// Largest spacing between consecutive points, m.
pub const SPACING_M: f64 = 0.2;

#[derive(Clone, Copy)]
enum Piece {
    Straight(f64),
    /// Radius (m) and signed turn angle (rad, positive = left).
    Arc(f64, f64),
}

/// The built-in track of that name (case-insensitive), if any.
pub fn by_name(name: &str) -> Option<Track> {
    let pieces: Vec<Piece> = match name.to_ascii_lowercase().as_str() {
        "loop" => loop_track(),
        "figure8" | "figure-8" | "figure_8" => figure8(),
        "uloop" | "u-loop" | "u_loop" => uloop(),
        _ => return None,
    };
    let lower = name.to_ascii_lowercase();
    let canonical = NAMES.iter().find(|n| lower.replace(['-', '_'], "") == **n).copied().unwrap_or("track");
    let start = match canonical {
        "uloop" => ([1.2, 0.0], 0.0),
        "figure8" => ([0.0, 0.0], FRAC_PI_4),
        _ => ([0.0, 0.0], 0.0),
    };
    let points = draw(&pieces, start.0, start.1);
    let n = points.len();
    // Checked like any track; the built-in tracks pass (tested), so `None` never hides one.
    Track::new(canonical, points, vec![HALF_WIDTH_M; n], vec![HALF_WIDTH_M; n]).ok()
}

/// All built-in tracks.
pub fn all() -> Vec<Track> {
    NAMES.iter().filter_map(|n| by_name(n)).collect()
}

fn loop_track() -> Vec<Piece> {
    let (r, s) = (1.5, 5.29);
    vec![Piece::Straight(s), Piece::Arc(r, PI), Piece::Straight(s), Piece::Arc(r, PI)]
}

fn figure8() -> Vec<Piece> {
    // Tangent lines through the crossing at ±45°: straight length R / tan 45° = R each side.
    let r = 2.235;
    let turn = PI + 2.0 * FRAC_PI_4;
    vec![Piece::Straight(r), Piece::Arc(r, -turn), Piece::Straight(2.0 * r), Piece::Arc(r, turn), Piece::Straight(r)]
}

fn uloop() -> Vec<Piece> {
    let r = 1.2;
    vec![
        Piece::Straight(5.3),
        Piece::Arc(r, FRAC_PI_2),
        Piece::Straight(3.6),
        Piece::Arc(r, PI),
        Piece::Straight(1.0),
        Piece::Arc(r, -FRAC_PI_2),
        Piece::Straight(0.5),
        Piece::Arc(r, -FRAC_PI_2),
        Piece::Straight(1.0),
        Piece::Arc(r, PI),
        Piece::Straight(3.6),
        Piece::Arc(r, FRAC_PI_2),
    ]
}

/// Walk the pieces from `start` with heading `heading`, emitting points at most `SPACING_M`
/// apart; each piece emits its start, not its end (the next piece starts there).
fn draw(pieces: &[Piece], start: [f64; 2], heading: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let (mut p, mut h) = (start, heading);
    for piece in pieces {
        let len = match *piece {
            Piece::Straight(l) => l,
            Piece::Arc(r, a) => r * a.abs(),
        };
        let n = (len / SPACING_M).ceil().max(1.0) as usize;
        for k in 0..n {
            let s = len * k as f64 / n as f64;
            out.push(advance(p, h, *piece, s).0);
        }
        (p, h) = advance(p, h, *piece, len);
    }
    out
}

fn advance(p: [f64; 2], h: f64, piece: Piece, s: f64) -> ([f64; 2], f64) {
    match piece {
        Piece::Straight(_) => ([p[0] + s * h.cos(), p[1] + s * h.sin()], h),
        Piece::Arc(r, a) => {
            let side = a.signum();
            let c = [p[0] - side * r * h.sin(), p[1] + side * r * h.cos()];
            let h2 = h + side * s / r;
            ([c[0] + side * r * h2.sin(), c[1] - side * r * h2.cos()], h2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_close_and_have_the_documented_lengths() {
        for (name, len) in [("loop", 20.0), ("figure8", 30.0), ("uloop", 30.1)] {
            let t = by_name(name).unwrap();
            let last = *t.points.last().unwrap();
            let first = t.points[0];
            let gap = (last[0] - first[0]).hypot(last[1] - first[1]);
            assert!(gap > 0.05 && gap <= SPACING_M + 1e-9, "{name}: closing gap {gap}");
            assert!((t.polyline_length_m() - len).abs() < 0.15, "{name}: {}", t.polyline_length_m());
        }
    }

    #[test]
    fn every_builtin_name_passes_the_track_checks() {
        // `by_name` gives `None` for a known name only when `Track::new` refuses the drawing.
        for name in NAMES {
            let t = by_name(name).unwrap_or_else(|| panic!("{name} fails Track::new"));
            assert_eq!(Track::new(name, t.points.clone(), t.w_right_m.clone(), t.w_left_m.clone()), Ok(t));
        }
        assert_eq!(all().len(), NAMES.len());
    }

    #[test]
    fn names_are_case_insensitive() {
        assert_eq!(by_name("ULoop").unwrap().name, "uloop");
        assert_eq!(by_name("Figure8").unwrap().name, "figure8");
        assert!(by_name("monza").is_none());
    }
}
