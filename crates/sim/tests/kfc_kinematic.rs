//! The KFC on the perfect kinematic plant: tight tracking, and the linear error envelope.

mod common;

use kfc_core::{Controller, Kfc, Params, Settings};
use kfc_sim::{KinematicPlant, RunSettings, Start, run};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Trajectory};

#[test]
fn kfc_tracks_feasible_ims_at_8_mps_within_a_centimetre() {
    let track = common::track("IMS");
    let traj = Trajectory::feasible(
        &track,
        &FeasibleSettings { v_max_mps: 8.0, a_max_mps2: 2.0, u_min_mps: 0.5, ..FeasibleSettings::default() },
        &FrictionLimit::default(),
    )
    .unwrap();
    let params = Params::default();
    let mut kfc = Kfc::new(params, Settings::default()).unwrap();
    let mut plant = KinematicPlant::new(params);
    let settings = RunSettings { start: Start::Flying, record_trace: true, ..Default::default() };
    let r = run(&mut kfc, &mut plant, &traj, &track, &settings).unwrap();
    let m = r.metrics;
    assert!(m.completed, "{m:?}");
    assert!(m.rmse_t_m < 0.01, "rmse_t {}", m.rmse_t_m);
    // rmse_p recomputed without the spline's projection: the nearest of 20 000 points of the
    // path, refined on the polyline segments beside it (chords of a few cm sag by µm).
    let trace = r.trace.unwrap();
    let path = traj.path();
    let n = 20_000;
    let pts: Vec<[f64; 2]> = (0..n).map(|i| path.eval(path.period() * i as f64 / n as f64).p).collect();
    let seg_dist = |p: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
        (a[0] + t * dx - p[0]).hypot(a[1] + t * dy - p[1])
    };
    let sq: f64 = trace
        .x_m
        .iter()
        .zip(&trace.y_m)
        .map(|(&x, &y)| {
            let i = (0..n).min_by(|&a, &b| {
                let da = (pts[a][0] - x).hypot(pts[a][1] - y);
                let db = (pts[b][0] - x).hypot(pts[b][1] - y);
                da.total_cmp(&db)
            });
            let i = i.unwrap();
            let d = seg_dist([x, y], pts[(i + n - 1) % n], pts[i]).min(seg_dist([x, y], pts[i], pts[(i + 1) % n]));
            d * d
        })
        .sum();
    let brute = (sq / trace.x_m.len() as f64).sqrt();
    assert!((brute - m.rmse_p_m).abs() < 1e-5, "rmse_p {} vs brute force {brute}", m.rmse_p_m);
    assert!(!m.left_track);
    assert!((m.lap_time_s.unwrap() - traj.lap_time_s()).abs() < 0.1, "{:?} vs {}", m.lap_time_s, traj.lap_time_s());
    assert_eq!(kfc.name(), "kfc");
}
