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
    // The file's own arc length `s_m` on its last row (which repeats the first point) is the
    // lap's length: the loaded polyline matches it to 0.1 %.
    let text = std::fs::read_to_string(dir.join("Monza_raceline.csv")).unwrap();
    let last = text.lines().rfind(|l| !l.trim().is_empty() && !l.starts_with('#')).unwrap();
    let s_m: f64 = last.split(';').next().unwrap().trim().parse().unwrap();
    assert!((t.polyline_length_m() / s_m - 1.0).abs() < 1e-3, "{} vs the file's s_m {s_m}", t.polyline_length_m());
}

#[test]
fn every_track_file_passes_the_geometry_checks() {
    let project = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tracks");
    let mut loaded = 0;
    for dir in [common::tracks_dir(), project] {
        let mut files: Vec<_> = std::fs::read_dir(&dir).unwrap().filter_map(|e| e.ok()).map(|e| e.path()).collect();
        files.sort();
        for f in files.iter().filter(|f| f.extension().is_some_and(|e| e == "csv")) {
            let t = kfc_trajectory::Track::load(f).unwrap_or_else(|e| panic!("{e}"));
            assert!(t.points.len() >= 100, "{}", f.display());
            if f.to_string_lossy().ends_with("_raceline.csv") {
                let s = kfc_trajectory::Track::resolve_raceline(f.to_str().unwrap(), None).unwrap();
                kfc_trajectory::Trajectory::from_samples("raceline", &s).unwrap();
            }
            loaded += 1;
        }
    }
    assert!(loaded >= 11, "{loaded} track files");
}
