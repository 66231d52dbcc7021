//! References from outside: timed samples, race lines, the f1tenth_racetracks layout, and the
//! friction ellipse and full-lock bound of the feasible law.

mod common;

use std::path::Path;

use kfc_trajectory::{CurvatureSpeedLimit, FeasibleSettings, FrictionLimit, Kind, Samples, Track, Trajectory, builtin};

/// Samples of `traj` every `dt` s over one lap, closing point included.
fn lap_samples(traj: &Trajectory, dt: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = (traj.lap_time_s() / dt).floor() as usize;
    let mut times: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    if traj.lap_time_s() - times[n] > 1e-9 {
        times.push(traj.lap_time_s());
    } else {
        times[n] = traj.lap_time_s();
    }
    let (x, y) = times.iter().map(|&t| traj.sample(t)).map(|s| (s.x_m, s.y_m)).unzip();
    (times, x, y)
}

#[test]
fn a_lap_resampled_at_100_hz_reproduces_the_planned_reference() {
    let track = common::f1tenth("Oschersleben");
    let settings = FeasibleSettings { v_max_mps: 10.0, a_max_mps2: 5.0, ..FeasibleSettings::default() };
    let planned = Trajectory::feasible(&track, &settings, &FrictionLimit::default()).unwrap();
    let (t, x, y) = lap_samples(&planned, 0.01);
    let samples = Samples::from_arrays("samples", &t, &x, &y).unwrap();
    assert!(samples.closed);
    let from = Trajectory::from_samples("Oschersleben", &samples).unwrap();
    assert_eq!(from.kind(), Kind::Samples);
    assert!((from.lap_time_s() - planned.lap_time_s()).abs() < 1e-9);
    let (mut worst_p, mut worst_v, mut worst_k) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..20_000 {
        let tk = k as f64 * planned.lap_time_s() / 20_000.0;
        let (a, b) = (planned.sample(tk), from.sample(tk));
        worst_p = worst_p.max((a.x_m - b.x_m).hypot(a.y_m - b.y_m));
        worst_v = worst_v.max((a.speed_mps() - b.speed_mps()).abs());
        worst_k = worst_k.max((a.curvature_radpm() - b.curvature_radpm()).abs());
    }
    // Between samples 2-10 cm apart the spline through them stays within a millimetre of the
    // planned path, and the time law within a few cm/s of the planned speed.
    assert!(worst_p < 1e-3, "position differs by {worst_p} m");
    assert!(worst_v < 0.05, "speed differs by {worst_v} m/s");
    assert!(worst_k < 0.05, "curvature differs by {worst_k} rad/m");
}

#[test]
fn the_reference_passes_every_sample_at_its_time() {
    // Uneven times along a circle of radius 5: the speed varies from sample to sample.
    let n = 60;
    let mut t = Vec::new();
    let (mut x, mut y) = (Vec::new(), Vec::new());
    let mut time = 3.0;
    for i in 0..=n {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        t.push(time);
        x.push(5.0 * a.cos());
        y.push(5.0 * a.sin());
        time += 0.1 + 0.05 * (i as f64 * 0.7).sin().abs();
    }
    let samples = Samples::from_arrays("samples", &t, &x, &y).unwrap();
    let traj = Trajectory::from_samples("circle", &samples).unwrap();
    for i in 0..n {
        let s = traj.sample(t[i] - t[0]);
        assert!((s.x_m - x[i]).abs() < 1e-9 && (s.y_m - y[i]).abs() < 1e-9, "sample {i}");
        assert!(s.speed_mps() > 0.0);
    }
    // The arc length never runs backwards: the speed stays positive between the samples.
    for k in 0..10_000 {
        let s = traj.sample(k as f64 * traj.lap_time_s() / 10_000.0);
        assert!(s.speed_mps() > 0.0, "t = {}", s.t_s);
    }
}

#[test]
fn race_lines_follow_their_speed_profile_and_scale() {
    let dir = common::tracks_dir();
    let line = Track::resolve_raceline("Monza", Some(&dir)).unwrap();
    assert!(line.closed);
    let speeds = line.speeds_mps.as_ref().unwrap();
    let full = Trajectory::raceline(&line, "Monza", 1.0).unwrap();
    let slow = Trajectory::raceline(&line, "Monza", 0.9).unwrap();
    assert_eq!(full.kind(), Kind::Raceline);
    assert!((slow.lap_time_s() * 0.9 - full.lap_time_s()).abs() < 1e-9);
    // t = ∫ ds / v: the lap time lies between length / v_max and length / v_min.
    let (lo, hi) = speeds.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    assert!(full.lap_time_s() > full.length_m() / hi && full.lap_time_s() < full.length_m() / lo);
    // At each waypoint the reference has the race line's speed.
    let p = full.profile();
    for (i, &t) in p.times_s().iter().enumerate().take(p.segment_lengths_m().len()) {
        assert!((full.sample(t).speed_mps() - speeds[i]).abs() < 1e-6, "waypoint {i}");
    }
}

#[test]
fn tracks_are_found_in_the_layout_of_the_public_repository() {
    let root = std::env::temp_dir().join(format!("kfc-layout-{}", std::process::id()));
    let folder = root.join("BrandsHatch");
    std::fs::create_dir_all(&folder).unwrap();
    let src = common::tracks_dir();
    std::fs::copy(src.join("IMS_centerline.csv"), folder.join("BrandsHatch_centerline.csv")).unwrap();
    std::fs::copy(src.join("IMS_raceline.csv"), folder.join("BrandsHatch_raceline.csv")).unwrap();
    for name in ["BrandsHatch", "brands hatch", "BRANDS_HATCH"] {
        let t = Track::resolve(name, Some(&root)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(t.name, "BrandsHatch");
        assert!(Track::resolve_raceline(name, Some(&root)).is_ok(), "{name}");
    }
    // The flat layout keeps working, case-insensitively.
    assert_eq!(Track::resolve("monza", Some(&src)).unwrap().name, "Monza");
    let e = Track::resolve("Nowhere", Some(&root)).unwrap_err();
    assert!(e.to_string().contains("Nowhere/Nowhere_centerline.csv"), "{e}");
    let e = Track::resolve_raceline("loop", Some(&root)).unwrap_err();
    assert!(e.to_string().contains("no race line"), "{e}");
    let e = Track::resolve_raceline(src.join("IMS_centerline.csv").to_str().unwrap(), None).unwrap_err();
    assert!(e.to_string().contains("not a race-line file"), "{e}");
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn braking_and_turning_share_the_grip() {
    let track = common::f1tenth("Silverstone");
    let limit = FrictionLimit::default();
    let settings = FeasibleSettings { v_max_mps: 100.0, a_max_mps2: 5.0, ..FeasibleSettings::default() };
    let traj = Trajectory::feasible(&track, &settings, &limit).unwrap();
    let plain =
        Trajectory::feasible(&track, &FeasibleSettings { friction_ellipse: false, ..settings }, &limit).unwrap();
    let (p, q) = (traj.profile(), plain.profile());
    let u = p.speeds_mps();
    let b = p.bounds_mps();
    let n = p.segment_lengths_m().len();
    // Where V_max (100 m/s here) is the bound, the lateral limit is not binding at all.
    let ratio = |i: usize| if b[i] < settings.v_max_mps { u[i] / b[i] } else { 0.0 };
    let share = |i: usize| settings.a_max_mps2 * (1.0 - ratio(i).powi(4)).max(0.0).sqrt();
    let floored = p.floored_waypoints();
    #[allow(clippy::needless_range_loop)]
    for i in 0..n {
        if floored.contains(&i) || floored.contains(&((i + 1) % n)) {
            continue; // held to u_min: the bound there is not the lateral limit
        }
        let a = p.accels_mps2()[i];
        // Accelerating out of waypoint i, or braking into waypoint i + 1.
        let room = if a > 0.0 { share(i) } else { share((i + 1) % n) };
        assert!(a.abs() <= room + 1e-6, "segment {i}: |a| {} above the ellipse's {room}", a.abs());
        assert!(u[i] <= q.speeds_mps()[i] + 1e-9, "waypoint {i} faster than without the ellipse");
    }
    assert!(traj.lap_time_s() > plain.lap_time_s());
}

#[test]
fn bends_tighter_than_full_lock_get_u_min_with_any_limit() {
    // A 0.5 m circle (κ = 2 rad/m) is tighter than full lock (1.35 rad/m); friction alone
    // would allow sqrt(μ g / 2) = 2.3 m/s.
    let points: Vec<[f64; 2]> = (0..40)
        .map(|i| {
            let a = std::f64::consts::TAU * f64::from(i) / 40.0;
            [0.5 * a.cos(), 0.5 * a.sin()]
        })
        .collect();
    let n = points.len();
    let track = Track::new("tight", points, vec![0.5; n], vec![0.5; n]).unwrap();
    let limit = FrictionLimit::default();
    assert!(limit.u_max(2.0) > 2.0);
    let settings = FeasibleSettings::default();
    let traj = Trajectory::feasible(&track, &settings, &limit).unwrap();
    assert_eq!(traj.profile().floored_waypoints().len(), n);
    assert!(traj.profile().speeds_mps().iter().all(|&u| (u - settings.u_min_mps).abs() < 1e-9));
    let off = FeasibleSettings { kappa_max_radpm: f64::INFINITY, ..settings };
    assert!(Trajectory::feasible(&track, &off, &limit).unwrap().profile().floored_waypoints().is_empty());
}

#[test]
fn a_reference_csv_reads_like_its_arrays() {
    let track = builtin::by_name("figure8").unwrap();
    let planned = Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).unwrap();
    let (t, x, y) = lap_samples(&planned, 0.05);
    let mut csv = String::from("t_s,x_m,y_m,note\n");
    for i in 0..t.len() {
        csv.push_str(&format!("{},{},{},a\n", t[i], x[i], y[i]));
    }
    let a = Samples::parse_csv(Path::new("lap.csv"), &csv).unwrap();
    let b = Samples::from_arrays("lap", &t, &x, &y).unwrap();
    assert_eq!(a, b);
}

#[test]
fn samples_that_do_not_return_make_an_open_reference_that_ends_at_its_last_sample() {
    // Half of a 5 m circle at 2 m/s.
    let n = 50;
    let (mut t, mut x, mut y) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..=n {
        let a = std::f64::consts::PI * f64::from(i) / f64::from(n);
        t.push(f64::from(i) * 5.0 * std::f64::consts::PI / f64::from(n) / 2.0);
        x.push(5.0 * a.cos());
        y.push(5.0 * a.sin());
    }
    let samples = Samples::from_arrays("half", &t, &x, &y).unwrap();
    assert!(!samples.closed);
    let traj = Trajectory::from_samples("half", &samples).unwrap();
    assert!(!traj.is_closed());
    assert!((traj.length_m() - 5.0 * std::f64::consts::PI).abs() < 1e-3, "{}", traj.length_m());
    assert!((traj.lap_time_s() - t[n as usize]).abs() < 1e-9);
    let mid = traj.sample(traj.lap_time_s() / 2.0);
    assert!((mid.speed_mps() - 2.0).abs() < 0.01 && (mid.curvature_radpm() - 0.2).abs() < 0.01);
    for after in [traj.lap_time_s(), traj.lap_time_s() + 3.0] {
        let end = traj.sample(after);
        assert!((end.x_m + 5.0).abs() < 1e-9 && end.y_m.abs() < 1e-9, "{end:?}");
        assert_eq!(end.speed_mps(), 0.0);
    }
    let mut cursor = traj.cursor();
    let end = traj.sample_with(&mut cursor, 1e3);
    assert_eq!((end.vx_mps, end.vy_mps), (0.0, 0.0));
    // The projection of a point past the end is the end itself.
    let (q, d) = traj.path().project([-5.0, -1.0], None, 0);
    assert!((q - traj.path().period()).abs() < 1e-9 && (d - 1.0).abs() < 1e-9);
}

#[test]
fn a_race_line_that_does_not_repeat_its_first_point_still_closes() {
    let dir = std::env::temp_dir().join(format!("kfc-raceline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(common::tracks_dir().join("IMS_raceline.csv")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines.pop(); // the closing point
    let file = dir.join("Open_raceline.csv");
    std::fs::write(&file, lines.join("\n")).unwrap();
    let line = Track::resolve_raceline(file.to_str().unwrap(), None).unwrap();
    let full = Track::resolve_raceline("IMS", Some(&common::tracks_dir())).unwrap();
    assert!(line.closed);
    assert_eq!(line.points.len(), full.points.len());
    let (a, b) = (Trajectory::raceline(&line, "IMS", 1.0).unwrap(), Trajectory::raceline(&full, "IMS", 1.0).unwrap());
    assert!((a.lap_time_s() - b.lap_time_s()).abs() < 1e-9);
    std::fs::remove_dir_all(&dir).unwrap();
}
