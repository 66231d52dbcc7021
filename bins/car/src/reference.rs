//! Where on the reference the car is: the reference time of the point of the path nearest to
//! it, by the spline's own projection ([`kfc_trajectory::PeriodicSpline::project`], exact to
//! the spline) inverted through the time law.

use kfc_trajectory::Trajectory;

/// Reference time within the lap `[0, lap)` of the path point nearest to `p` (searching the
/// whole path), s.
pub fn nearest_time(traj: &Trajectory, p: [f64; 2]) -> f64 {
    let path = traj.path();
    let (q, _) = path.project(p, None, 0);
    time_at(traj, q)
}

/// The reference time of path parameter `q`: the trajectory passes `q_i + σ h_i / D_i` at
/// `t_i + τ` with `σ(τ) = u_i τ + a_i τ² / 2 + j_i τ³ / 6`; σ is not decreasing in τ (the speed
/// is not negative), so bisection on `[0, t_{i+1} − t_i]` inverts it, s.
pub fn time_at(traj: &Trajectory, q: f64) -> f64 {
    let path = traj.path();
    let prof = traj.profile();
    let q = path.wrap(q);
    let i = path.segment_of(q);
    let knots = path.knots();
    let (t, d) = (prof.times_s(), prof.segment_lengths_m());
    let (u, a, j) = (prof.speeds_mps()[i], prof.accels_mps2()[i], prof.jerks_mps3()[i]);
    let h = knots[i + 1] - knots[i];
    let sigma = if h > 0.0 { ((q - knots[i]) * d[i] / h).clamp(0.0, d[i]) } else { 0.0 };
    let (mut lo, mut hi) = (0.0, t[i + 1] - t[i]);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if u * mid + 0.5 * a * mid * mid + j * mid * mid * mid / 6.0 < sigma {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    t[i] + 0.5 * (lo + hi)
}

/// The reference time nearest in space to `p`, keeping the lap count: of the times
/// `nearest_time + k · lap`, the one nearest to `t_near` (for a loop that resumes after
/// braking), s. An open reference has one lap: its nearest time as is.
pub fn resync(traj: &Trajectory, p: [f64; 2], t_near: f64) -> f64 {
    let t = nearest_time(traj, p);
    let lap = traj.lap_time_s();
    if !traj.is_closed() || lap.is_nan() || lap <= 0.0 {
        return t;
    }
    t + ((t_near - t) / lap).round() * lap
}

#[cfg(test)]
mod tests {
    use super::*;
    use kfc_trajectory::Track;

    #[test]
    fn the_nearest_time_of_a_reference_point_is_its_own_time() {
        let track = Track::resolve("loop", None).unwrap();
        for traj in [
            Trajectory::infeasible(&track, 2.0).unwrap(),
            Trajectory::feasible(&track, &Default::default(), &kfc_trajectory::NoLimit)
                .unwrap_or_else(|_| Trajectory::infeasible(&track, 3.0).unwrap()),
        ] {
            let lap = traj.lap_time_s();
            for k in 0..20 {
                let t = lap * (k as f64 + 0.3) / 20.0;
                let s = traj.sample(t);
                let found = nearest_time(&traj, [s.x_m, s.y_m]);
                assert!((found - t).abs() < 1e-6, "t {t}: found {found}");
                // One lap on, with the lap count kept.
                assert!((resync(&traj, [s.x_m, s.y_m], t + lap + 0.2) - (t + lap)).abs() < 1e-6);
            }
        }
    }
}
