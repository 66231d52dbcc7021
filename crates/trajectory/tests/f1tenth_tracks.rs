//! The four F1tenth tracks of the paper load with their published lengths.

mod common;

#[test]
fn f1tenth_tracks_have_their_published_lengths() {
    for (name, points, len) in
        [("IMS", 805, 293.1), ("Monza", 1159, 446.1), ("Silverstone", 1178, 457.9), ("Oschersleben", 739, 260.7)]
    {
        let t = common::f1tenth(name);
        assert_eq!(t.points.len(), points, "{name}");
        let spline_len: f64 = {
            let s = t.spline();
            (0..s.segments()).map(|i| s.segment_length(i)).sum()
        };
        for l in [t.polyline_length_m(), spline_len] {
            assert!((l - len).abs() / len < 0.005, "{name}: {l} vs {len}");
        }
        assert_eq!(t.width_range_m(), (2.2, 2.2));
    }
}

#[test]
fn race_line_files_load_as_closed_tracks() {
    let dir = common::tracks_dir();
    let t = kfc_trajectory::Track::load(&dir.join("Monza_raceline.csv")).unwrap();
    assert_eq!(t.name, "Monza");
    assert!(t.points.len() > 1000);
    assert!((t.polyline_length_m() - 440.0).abs() < 40.0, "{}", t.polyline_length_m());
}
