//! The feasible time law respects its bounds and is time-optimal.

mod common;

use kfc_trajectory::{
    CurvatureSpeedLimit, FeasibleSettings, FrictionLimit, HyperbolaLimit, Track, Trajectory, builtin,
};

fn check_bounds(traj: &Trajectory, settings: &FeasibleSettings, limit: &dyn CurvatureSpeedLimit) {
    let p = traj.profile();
    for (i, (&u, &b)) in p.speeds_mps().iter().zip(p.bounds_mps()).enumerate() {
        assert!(u <= b + 1e-9, "waypoint {i}: {u} above its bound {b}");
        assert!(u >= settings.u_min_mps - 1e-9);
    }
    for &a in p.accels_mps2() {
        assert!(a.abs() <= settings.a_max_mps2 + 1e-6, "segment acceleration {a}");
    }
    // At 100 Hz over a lap, as the CLI writes it: speed within min(V_max, u_max(κ)) of the sample,
    // tangential acceleration within a_max.
    let n = (traj.lap_time_s() / 0.01).floor() as usize;
    let mut cursor = traj.cursor();
    for k in 0..n {
        let s = traj.sample_with(&mut cursor, k as f64 * 0.01);
        let v = s.speed_mps();
        let cap = settings.v_max_mps.min(limit.u_max(s.curvature_radpm()));
        assert!(v <= cap + 1e-6, "t = {}: v {v} above {cap}", s.t_s);
        assert!(s.tangential_accel_mps2().abs() <= settings.a_max_mps2 + 1e-6, "t = {}", s.t_s);
    }
}

#[test]
fn feasible_monza_stays_inside_speed_and_acceleration_bounds() {
    let track = common::f1tenth("Monza");
    let settings = FeasibleSettings { v_max_mps: 8.0, a_max_mps2: 2.0, u_min_mps: 0.5, ..FeasibleSettings::default() };
    let limit = FrictionLimit::default();
    let traj = Trajectory::feasible(&track, &settings, &limit).unwrap();
    check_bounds(&traj, &settings, &limit);
    let infeasible = Trajectory::infeasible(&track, 8.0).unwrap();
    assert!(traj.lap_time_s() > infeasible.lap_time_s());
}

#[test]
fn hyperbola_limit_profile_stays_inside_bounds() {
    let track = builtin::by_name("uloop").unwrap();
    let settings = FeasibleSettings { v_max_mps: 5.0, a_max_mps2: 0.5, u_min_mps: 0.3, ..FeasibleSettings::default() };
    let limit = HyperbolaLimit { u0_mps: 0.5, kappa0_radpm: 0.1, c: 1.5 };
    let traj = Trajectory::feasible(&track, &settings, &limit).unwrap();
    check_bounds(&traj, &settings, &limit);
}

/// Independent solution: the LP `max Σ w_i` s.t. `u_min² ≤ w_i ≤ ū_i²`,
/// `|w_{i+1} − w_i| ≤ 2 a_max D_i` (w = u²), solved with Clarabel. Its optimum is the greatest
/// feasible profile, which minimizes the lap time; the forward-backward pass must match it.
fn lp_profile(bounds: &[f64], d: &[f64], a_max: f64, u_min: f64) -> Vec<f64> {
    use clarabel::algebra::CscMatrix;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
    let n = bounds.len();
    let mut rows = Vec::new(); // (row, col, val)
    let mut b = Vec::new();
    let mut r = 0;
    for i in 0..n {
        rows.push((r, i, 1.0));
        b.push(bounds[i] * bounds[i]);
        r += 1;
        rows.push((r, i, -1.0));
        b.push(u_min * u_min);
        r += 1;
        let j = (i + 1) % n;
        rows.push((r, j, 1.0));
        rows.push((r, i, -1.0));
        b.push(2.0 * a_max * d[i]);
        r += 1;
        rows.push((r, i, 1.0));
        rows.push((r, j, -1.0));
        b.push(2.0 * a_max * d[i]);
        r += 1;
    }
    let (ri, ci, vi): (Vec<usize>, Vec<usize>, Vec<f64>) = {
        let mut ri = Vec::new();
        let mut ci = Vec::new();
        let mut vi = Vec::new();
        for (a, c, v) in rows {
            ri.push(a);
            ci.push(c);
            vi.push(v);
        }
        (ri, ci, vi)
    };
    let a = CscMatrix::new_from_triplets(r, n, ri, ci, vi);
    let p = CscMatrix::zeros((n, n));
    let q = vec![-1.0; n];
    let cones = [NonnegativeConeT(r)];
    let settings =
        DefaultSettingsBuilder::default().verbose(false).tol_gap_abs(1e-10).tol_gap_rel(1e-10).build().unwrap();
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).unwrap();
    solver.solve();
    assert_eq!(solver.solution.status, SolverStatus::Solved);
    solver.solution.x.iter().map(|w| w.max(0.0).sqrt()).collect()
}

#[test]
fn forward_backward_matches_an_independent_lp_on_small_tracks() {
    for name in builtin::NAMES {
        let track = builtin::by_name(name).unwrap();
        let settings = FeasibleSettings {
            v_max_mps: 5.0,
            a_max_mps2: 0.5,
            u_min_mps: 0.5,
            friction_ellipse: false,
            ..FeasibleSettings::default()
        };
        let traj = Trajectory::feasible(&track, &settings, &FrictionLimit { mu: 0.3 }).unwrap();
        let p = traj.profile();
        let lp = lp_profile(p.bounds_mps(), p.segment_lengths_m(), settings.a_max_mps2, settings.u_min_mps);
        let mut lp_time = 0.0;
        for (i, &d) in p.segment_lengths_m().iter().enumerate() {
            let j = (i + 1) % lp.len();
            lp_time += 2.0 * d / (lp[i] + lp[j]);
            assert!(
                (p.speeds_mps()[i] - lp[i]).abs() < 1e-4,
                "{name} waypoint {i}: {} vs LP {}",
                p.speeds_mps()[i],
                lp[i]
            );
        }
        assert!(traj.lap_time_s() <= lp_time + 1e-6, "{name}: {} vs LP {lp_time}", traj.lap_time_s());
    }
}

#[test]
fn limits_below_u_min_are_floored_and_reported() {
    let track = builtin::by_name("loop").unwrap();
    let settings = FeasibleSettings { v_max_mps: 5.0, a_max_mps2: 0.5, u_min_mps: 2.0, ..FeasibleSettings::default() };
    let traj = Trajectory::feasible(&track, &settings, &FrictionLimit { mu: 0.2 }).unwrap();
    let p = traj.profile();
    assert!(!p.floored_waypoints().is_empty());
    for &i in p.floored_waypoints() {
        assert_eq!(p.bounds_mps()[i], 2.0);
        assert!((p.speeds_mps()[i] - 2.0).abs() < 1e-9);
    }
    let fine = Trajectory::feasible(&track, &settings, &FrictionLimit::default()).unwrap();
    assert!(fine.profile().floored_waypoints().is_empty());
}

#[test]
fn infeasible_laps_at_the_requested_speed() {
    let track = builtin::by_name("loop").unwrap();
    let t = Trajectory::infeasible(&track, 2.0).unwrap();
    assert!((t.lap_time_s() - t.length_m() / 2.0).abs() < 1e-9);
    let t2 = Trajectory::infeasible_lap_time(&track, 12.5).unwrap();
    assert!((t2.lap_time_s() - 12.5).abs() < 1e-9);
    for k in 0..1000 {
        let s = t.sample(k as f64 * 0.037);
        assert!((s.speed_mps() - 2.0).abs() < 1e-12, "t = {}: {}", s.t_s, s.speed_mps());
    }
}

#[test]
fn sampling_wraps_laps_and_is_consistent_with_finite_differences() {
    let track = builtin::by_name("figure8").unwrap();
    let t = Trajectory::feasible(
        &track,
        &FeasibleSettings { v_max_mps: 4.0, a_max_mps2: 1.0, u_min_mps: 0.5, ..FeasibleSettings::default() },
        &FrictionLimit::default(),
    )
    .unwrap();
    let lap = t.lap_time_s();
    let mut cursor = t.cursor();
    let h = 1e-5;
    for k in 0..3000 {
        let tk = k as f64 * 0.0137;
        let s = t.sample_with(&mut cursor, tk);
        let s2 = t.sample(tk + lap);
        assert!((s.x_m - s2.x_m).abs() < 1e-9 && (s.vy_mps - s2.vy_mps).abs() < 1e-9);
        let (a, b) = (t.sample(tk - h), t.sample(tk + h));
        let vx = (b.x_m - a.x_m) / (2.0 * h);
        let vy = (b.y_m - a.y_m) / (2.0 * h);
        assert!(
            (vx - s.vx_mps).abs() < 2e-3 && (vy - s.vy_mps).abs() < 2e-3,
            "t = {tk}: ({vx}, {vy}) vs ({}, {})",
            s.vx_mps,
            s.vy_mps
        );
    }
}

#[test]
fn bad_settings_are_named() {
    let track = builtin::by_name("loop").unwrap();
    let e = Trajectory::feasible(
        &track,
        &FeasibleSettings { a_max_mps2: -1.0, ..Default::default() },
        &FrictionLimit::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("a_max_mps2"), "{e}");
    let zero = HyperbolaLimit { u0_mps: -10.0, kappa0_radpm: 0.0, c: 1.0 };
    let e =
        Trajectory::feasible(&track, &FeasibleSettings { u_min_mps: 0.0, ..Default::default() }, &zero).unwrap_err();
    assert!(e.to_string().contains("raise u_min"), "{e}");
    assert!(Trajectory::infeasible(&track, f64::NAN).is_err());
    let _ = Track::resolve("loop", None).unwrap();
}
