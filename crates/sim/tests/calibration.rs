//! The calibration experiment on the default car, and feasible trajectories from its fit.

use std::time::Instant;

use kfc_sim::{CalibrationSettings, DynamicParams, calibrate, default_calibration, default_hyperbola};
use kfc_trajectory::{CurvatureSpeedLimit, FeasibleSettings, HyperbolaLimit, Track, Trajectory, builtin};

/// Prints the table (`cargo test -p kfc-sim --test calibration -- --nocapture`) and checks that
/// it is complete: one row per commanded speed, in order, every number finite.
#[test]
fn the_calibration_table_is_complete_and_finite() {
    let t0 = Instant::now();
    let r = calibrate(&DynamicParams::default(), &CalibrationSettings::default()).unwrap();
    let elapsed = t0.elapsed();
    println!("full lock δ = {} rad, {} runs, computed in {elapsed:?}", r.steer_rad, r.runs);
    println!(
        "{:>5} {:>8} {:>5} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7}",
        "cmd",
        "delta",
        "lock",
        "speed",
        "kappa",
        "radius",
        "circ_fit",
        "spread",
        "drift",
        "beta",
        "lat_acc",
        "cg_acc",
        "fit",
        "resid",
        "fric"
    );
    for p in &r.points {
        println!(
            "{:>5.1} {:>8.5} {:>5} {:>7.3} {:>8.4} {:>8.4} {:>8.4} {:>8.1e} {:>8.1e} {:>7.3} {:>7.2} {:>7.2} {:>7.3} {:>7.3} {:>7.3}",
            p.command_speed_mps,
            p.steer_rad,
            p.full_lock,
            p.speed_mps,
            p.kappa_radpm,
            p.radius_m,
            p.circle_fit_radius_m,
            p.kappa_spread_radpm,
            p.slip_drift_radps,
            p.slip_angle_rad,
            p.lateral_accel_mps2,
            p.cg_lateral_accel_mps2,
            p.fitted_speed_mps,
            p.residual_mps,
            p.friction_speed_mps
        );
    }
    println!(
        "fit: u0 = {:.5} m/s, kappa0 = {:.5} rad/m, c = {:.5}; rms residual {:.4} m/s, max {:.4} m/s",
        r.fit.u0_mps, r.fit.kappa0_radpm, r.fit.c, r.rms_residual_mps, r.max_abs_residual_mps
    );
    println!("{}", serde_json::to_string(&r.fit).unwrap());
    let settings = CalibrationSettings::default();
    assert_eq!(r.points.len(), settings.speeds_mps.len());
    for (p, &cmd) in r.points.iter().zip(&settings.speeds_mps) {
        assert_eq!(p.command_speed_mps, cmd);
        // Every field is a number: serde_json writes a NaN or an infinity as null.
        let fields = serde_json::to_value(p).unwrap();
        assert!(fields.as_object().unwrap().values().all(|v| !v.is_null()), "{p:?}");
    }
    r.fit.validate().unwrap();
}

#[test]
fn every_point_is_steady_by_the_criterion() {
    let r = default_calibration().unwrap();
    let params = DynamicParams::default();
    let s = CalibrationSettings::default();
    assert_eq!(r.points.len(), s.speeds_mps.len());
    for p in &r.points {
        assert!(p.forward_speed_mps > 0.0 && p.kappa_radpm > 0.0, "{p:?}");
        assert!(p.slip_angle_rad.abs() <= s.beta_max_rad, "{p:?}");
        assert!((p.circle_fit_radius_m / p.radius_m - 1.0).abs() <= s.radius_tolerance, "{p:?}");
        assert!(p.kappa_spread_radpm <= s.kappa_spread_tolerance * p.kappa_radpm, "{p:?}");
        assert!(p.slip_drift_radps.abs() <= s.slip_drift_max_radps, "{p:?}");
        assert!(p.steer_rad > 0.0 && p.steer_rad <= params.steer_max_rad, "{p:?}");
        assert_eq!(p.full_lock, p.steer_rad == params.steer_max_rad, "{p:?}");
        // The speed loop holds the CG speed at the slip-free value of the commanded rear-axle speed.
        let ratio = p.steer_rad.tan() * params.lr_m / params.wheelbase_m();
        assert!((p.cg_speed_mps - p.command_speed_mps * (1.0 + ratio * ratio).sqrt()).abs() < 1e-3, "{p:?}");
    }
    // Full lock is steady at low speed only; the lock points come first (observed: at 1 and 2 m/s
    // it is, at 12 m/s it is not).
    let locks: Vec<bool> = r.points.iter().map(|p| p.full_lock).collect();
    assert!(locks[0] && locks[1] && !locks[11], "{locks:?}");
    assert!(locks.windows(2).all(|w| w[0] || !w[1]), "{locks:?}");
    // The tightest steady arc widens with speed; at 1 m/s it is about the low-speed δ / l.
    for w in r.points.windows(2) {
        assert!(w[1].kappa_radpm < w[0].kappa_radpm && w[1].steer_rad <= w[0].steer_rad);
    }
    let l = params.wheelbase_m();
    assert!((r.points[0].kappa_radpm * l / r.steer_rad - 1.0).abs() < 0.02, "{:?}", r.points[0]);
}

#[test]
fn the_measured_lateral_acceleration_stays_at_the_friction_limit() {
    let r = default_calibration().unwrap();
    let params = DynamicParams::default();
    let mu_g = params.mu * 9.81;
    for p in &r.points {
        // At steady speed (no drag: a ≈ 0) the tyres' total lateral force per mass is at most
        // μ (zf + zr) = μ g, and at steady state it equals the CG's v r up to v β̇, which the drift
        // bound keeps below 12 · 2e-4 m/s² (0.02 %): 0.1 % covers it.
        assert!(p.cg_lateral_accel_mps2 <= mu_g * 1.001, "{p:?}");
        // The rear axle turns at the same r at its own path speed |v_P|: u²κ = |v_P| r exceeds v r
        // by |v_P| / v, with |v_P|² = v² − 2 v r lr sin β + r² lr², at most about 1 + lr κ |β| +
        // (lr κ)² / 2 (1.7 % at the 3 m/s slide, lr κ = 0.18); 3 % bounds it.
        let factor = p.speed_mps / p.cg_speed_mps;
        assert!(p.lateral_accel_mps2 <= mu_g * factor * 1.001, "{p:?}");
        assert!(p.lateral_accel_mps2 <= mu_g * 1.03, "{p:?}");
    }
    // Beyond full lock the car runs at the limit: within 3.5 % of μ g (the steer-in overshoot leaves
    // 3 % at 12 m/s, module doc).
    for p in r.points.iter().filter(|p| !p.full_lock) {
        assert!(p.cg_lateral_accel_mps2 >= 0.965 * mu_g, "{p:?}");
    }
}

#[test]
fn the_fit_reproduces_the_measured_points() {
    let r = default_calibration().unwrap();
    // The measured u(κ) has a friction branch u ≈ sqrt(μ g / κ) and a nearly vertical full-lock
    // wall (1.07-1.28 rad/m for 1-3 m/s); the best 3-parameter hyperbola leaves a shape error of
    // 0.48 m/s rms, largest (1.29 m/s) at the 1 m/s point of the wall (module doc). 0.6 m/s rms and
    // 1.5 m/s at any point bound it with margin.
    assert!(r.rms_residual_mps < 0.6, "rms {}", r.rms_residual_mps);
    assert!(r.max_abs_residual_mps < 1.5, "max {}", r.max_abs_residual_mps);
    // The residuals are those of the limit the time law will use (its `u_max`), and their rms
    // is the reported one.
    let sum_sq: f64 = r.points.iter().map(|p| (r.fit.u_max(p.kappa_radpm) - p.speed_mps).powi(2)).sum();
    assert!(((sum_sq / r.points.len() as f64).sqrt() - r.rms_residual_mps).abs() < 1e-9);
    for p in &r.points {
        assert!((r.fit.u_max(p.kappa_radpm) - p.speed_mps - p.residual_mps).abs() < 1e-9, "{p:?}");
        if !p.full_lock {
            // On the friction branch the fit over-promises by at most 0.17 m/s (2 % at 9-11 m/s)
            // and under-promises by at most 0.6 m/s (at 3-4 m/s, next to the wall).
            assert!(p.residual_mps < 0.25 && p.residual_mps > -0.7, "{p:?}");
            // ... and never exceeds the friction bound by more than 1.5 % (2.5 % asserted).
            assert!(p.fitted_speed_mps <= 1.025 * p.friction_speed_mps, "{p:?}");
        } else {
            // At the wall it over-promises, but stays below the friction bound.
            assert!(p.fitted_speed_mps <= p.friction_speed_mps, "{p:?}");
        }
    }
}

#[test]
fn the_fit_is_a_least_squares_optimum() {
    let r = default_calibration().unwrap();
    let fit = r.fit;
    let cost =
        |f: &HyperbolaLimit| r.points.iter().map(|p| (f.u_max(p.kappa_radpm) - p.speed_mps).powi(2)).sum::<f64>();
    let best = cost(&fit);
    // Moving c by ±1 % at the same κ0 (and, when κ0 < 0, moving u0 with it so that the limit on a
    // straight, u0 − c / κ0, stays where the fit's constraint holds it) costs more.
    for scale in [0.99, 1.01] {
        let c = fit.c * scale;
        let u0 = if fit.kappa0_radpm < 0.0 { fit.u0_mps + (c - fit.c) / fit.kappa0_radpm } else { fit.u0_mps };
        let moved = HyperbolaLimit { u0_mps: u0, c, ..fit };
        assert!(cost(&moved) > best, "c x {scale}: {} <= {best}", cost(&moved));
    }
    if fit.kappa0_radpm >= 0.0 {
        for du in [-0.01, 0.01] {
            assert!(cost(&HyperbolaLimit { u0_mps: fit.u0_mps + du, ..fit }) > best);
        }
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

#[test]
fn the_linear_tyre_car_holds_full_lock_until_its_slip_angle_bound() {
    // Without the friction limit the car only understeers (the old experiment): full lock is steady
    // up to 5 m/s at several times μ g; beyond, the |β| ≤ 0.35 rad bound (not a spin) limits δ
    // (the transient β reaches the bound, the steady one stays within 5 % of it).
    let params = DynamicParams { friction_limit: false, ..DynamicParams::default() };
    let s = CalibrationSettings::default();
    let r = calibrate(&params, &s).unwrap();
    let mu_g = params.mu * 9.81;
    for (i, p) in r.points.iter().enumerate() {
        // Observed (not derived): full lock holds for the first five speeds, 1-5 m/s.
        assert_eq!(p.full_lock, i < 5, "{p:?}");
        assert!(i < 3 || p.lateral_accel_mps2 > 1.8 * mu_g, "{p:?}");
        assert!(p.full_lock || p.slip_angle_rad.abs() > 0.95 * s.beta_max_rad, "{p:?}");
    }
}

#[test]
fn feasible_trajectories_build_on_the_small_tracks_and_the_race_tracks() {
    let fit = default_hyperbola().unwrap();
    let settings = FeasibleSettings { v_max_mps: 8.0, a_max_mps2: 2.0, u_min_mps: 0.5, ..FeasibleSettings::default() };
    let mut tracks: Vec<Track> = builtin::NAMES.iter().map(|name| builtin::by_name(name).unwrap()).collect();
    assert_eq!(tracks.len(), 3);
    for name in ["Monza", "IMS", "Silverstone", "Oschersleben"] {
        tracks.push(Track::resolve(name, Some(&kfc_testkit::tracks_dir())).unwrap());
    }
    for track in &tracks {
        let traj = Trajectory::feasible(track, &settings, &fit).unwrap_or_else(|e| panic!("{}: {e}", track.name));
        let speeds = traj.profile().speeds_mps();
        let slowest = speeds.iter().copied().fold(f64::INFINITY, f64::min);
        println!("{}: lap {:.2} s, slowest {slowest:.2} m/s", track.name, traj.lap_time_s());
        assert!(slowest >= settings.u_min_mps - 1e-9 && traj.lap_time_s().is_finite());
    }
}

/// The fit the car plans with is data (`kfc_stack::calibration::DEFAULT_FIT`): it must be what a
/// fresh calibration of the default car gives, to the bit on this machine's floating point (and
/// within 1e-9 relative anywhere a libm rounds differently).
#[test]
fn the_committed_fit_is_a_fresh_calibration() {
    let fresh = default_hyperbola().unwrap();
    let committed = kfc_stack::calibration::DEFAULT_FIT;
    for (name, a, b) in [
        ("u0_mps", fresh.u0_mps, committed.u0_mps),
        ("kappa0_radpm", fresh.kappa0_radpm, committed.kappa0_radpm),
        ("c", fresh.c, committed.c),
    ] {
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{name}: calibrated {a:?}, committed {b:?}: update DEFAULT_FIT");
    }
    if fresh != committed {
        println!("the committed fit differs from this machine's in the last bits: {fresh:?} vs {committed:?}");
    }
    // The command cap does not change the physics: the committed fit holds for any cap.
    let capped = DynamicParams { command_speed_max_mps: 20.0, ..DynamicParams::default() };
    assert_eq!(kfc_stack::calibration::known_fit(&capped), Some(committed));
    assert_eq!(kfc_stack::calibration::known_fit(&DynamicParams { mass_kg: 4.0, ..DynamicParams::default() }), None);
}
