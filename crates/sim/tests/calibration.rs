//! The calibration experiment on the default car, and feasible trajectories from its fit.

use std::path::PathBuf;
use std::time::Instant;

use kfc_sim::{CalibrationSettings, DynamicParams, calibrate, default_calibration, default_hyperbola};
use kfc_trajectory::{CurvatureSpeedLimit, FeasibleSettings, Track, Trajectory, TrajectoryError, builtin};

fn tracks_dir() -> PathBuf {
    std::env::var_os("KFC_TRACKS_DIR").map_or_else(|| PathBuf::from("/work/shared/tracks"), PathBuf::from)
}

#[test]
fn prints_the_calibration_table() {
    let t0 = Instant::now();
    let r = calibrate(&DynamicParams::default(), &CalibrationSettings::default()).unwrap();
    let elapsed = t0.elapsed();
    println!("full lock δ = {} rad, computed in {elapsed:?}", r.steer_rad);
    println!(
        "{:>6} {:>8} {:>9} {:>8} {:>9} {:>8} {:>8} {:>9} {:>9} {:>8} {:>8}",
        "cmd", "speed", "kappa", "radius", "circ_fit", "yaw", "beta", "rear_slip", "lat_acc", "fit", "resid"
    );
    for p in &r.points {
        println!(
            "{:>6.2} {:>8.4} {:>9.5} {:>8.4} {:>9.4} {:>8.4} {:>8.4} {:>9.5} {:>9.2} {:>8.4} {:>8.4}",
            p.command_speed_mps,
            p.speed_mps,
            p.kappa_radpm,
            p.radius_m,
            p.circle_fit_radius_m,
            p.yaw_rate_radps,
            p.slip_angle_rad,
            p.rear_slip_angle_rad,
            p.lateral_accel_mps2,
            p.fitted_speed_mps,
            p.residual_mps
        );
    }
    println!(
        "fit: u0 = {:.5} m/s, kappa0 = {:.5} rad/m, c = {:.5}; rms residual {:.4} m/s, max {:.4} m/s",
        r.fit.u0_mps, r.fit.kappa0_radpm, r.fit.c, r.rms_residual_mps, r.max_abs_residual_mps
    );
    println!("{}", serde_json::to_string(&r.fit).unwrap());
}

#[test]
fn each_arc_is_steady_and_the_circle_fit_agrees_with_the_yaw_rate() {
    let r = default_calibration().unwrap();
    let params = DynamicParams::default();
    assert_eq!(r.points.len(), 12);
    for p in &r.points {
        // Steady: κ varies by less than 0.1 % over the window.
        assert!(p.kappa_spread_radpm < 1e-3 * p.kappa_radpm, "{p:?}");
        // Two independent radius measurements agree to 0.1 %.
        assert!((p.circle_fit_radius_m / p.radius_m - 1.0).abs() < 1e-3, "{p:?}");
        // The speed loop holds the CG speed at the slip-free value of the commanded rear-axle speed.
        let ratio = r.steer_rad.tan() * params.lr_m / params.wheelbase_m();
        assert!((p.cg_speed_mps - p.command_speed_mps * (1.0 + ratio * ratio).sqrt()).abs() < 1e-3, "{p:?}");
    }
    // Curvature falls with speed (understeer) from about the low-speed δ / l.
    for w in r.points.windows(2) {
        assert!(w[1].kappa_radpm < w[0].kappa_radpm);
    }
    let l = params.wheelbase_m();
    assert!((r.points[0].kappa_radpm * l / r.steer_rad - 1.0).abs() < 0.02, "{:?}", r.points[0]);
}

#[test]
fn the_fit_reproduces_the_measured_points() {
    let r = default_calibration().unwrap();
    // The measured u(κ) is nearly straight with a steeper end at the low-speed point (module doc);
    // a 3-parameter hyperbola leaves a shape error of about 1 % of the 1-13.5 m/s range (0.14 m/s
    // rms, 0.33 m/s at 1 m/s). 0.25 m/s rms and 0.5 m/s at any point bound it with margin, and are
    // well below the speed steps of the experiment (1 m/s).
    assert!(r.rms_residual_mps < 0.25, "rms {}", r.rms_residual_mps);
    assert!(r.max_abs_residual_mps < 0.5, "max {}", r.max_abs_residual_mps);
    for p in &r.points {
        assert!((p.fitted_speed_mps - p.speed_mps).abs() < 0.5 + 0.05 * p.speed_mps, "{p:?}");
    }
}

#[test]
fn the_fitted_limit_is_non_increasing_in_curvature() {
    let fit = default_hyperbola().unwrap();
    assert!(fit.c > 0.0, "{fit:?}");
    // A straight is never limited below the car's top speed.
    assert!(fit.u_max(0.0) >= DynamicParams::default().speed_max_mps, "{fit:?}");
    let mut last = f64::INFINITY;
    for i in 0..=3000 {
        let k = i as f64 * 0.001;
        let u = fit.u_max(k);
        assert!(u <= last, "u_max({k}) = {u} > {last}");
        assert_eq!(u, fit.u_max(-k));
        last = u;
    }
}

/// The calibrated limit floored at `floor_mps`: "as slow as allowed" where the path is tighter
/// than the car's full lock.
struct Floored<L>(L, f64);

impl<L: CurvatureSpeedLimit> CurvatureSpeedLimit for Floored<L> {
    fn u_max(&self, kappa_radpm: f64) -> f64 {
        self.0.u_max(kappa_radpm).max(self.1)
    }
}

#[test]
fn feasible_trajectories_build_on_the_small_tracks_and_the_race_tracks() {
    let fit = default_hyperbola().unwrap();
    let settings = FeasibleSettings { v_max_mps: 8.0, a_max_mps2: 2.0, ..FeasibleSettings::default() };
    let mut tracks = builtin::all();
    for name in ["Monza", "IMS", "Silverstone", "Oschersleben"] {
        tracks.push(Track::resolve(name, Some(&tracks_dir())).unwrap());
    }
    for track in &tracks {
        let traj = match Trajectory::feasible(track, &settings, &fit) {
            Ok(t) => t,
            Err(TrajectoryError::BadLimit { limit_mps, .. }) if track.name == "Monza" => {
                // Monza's centre line has a bend of κ = 1.50 rad/m (radius 0.67 m), tighter than the
                // car's full-lock 1.348 rad/m: no speed follows it, and the fit (which reaches 0 at
                // 1.39 rad/m) says so. Flooring the limit at u_min builds the trajectory.
                assert_eq!(limit_mps, 0.0);
                Trajectory::feasible(track, &settings, &Floored(fit, settings.u_min_mps)).unwrap()
            }
            Err(e) => panic!("{}: {e}", track.name),
        };
        let speeds = traj.profile().speeds_mps();
        let slowest = speeds.iter().copied().fold(f64::INFINITY, f64::min);
        println!("{}: lap {:.2} s, slowest {slowest:.2} m/s", track.name, traj.lap_time_s());
        assert!(slowest >= settings.u_min_mps - 1e-9 && traj.lap_time_s().is_finite());
    }
}
