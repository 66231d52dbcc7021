//! Where on the reference the car is: the reference time of the point of the path nearest to
//! it, by the spline's own projection ([`kfc_trajectory::PeriodicSpline::project`], exact to
//! the spline) inverted through the time law ([`Trajectory::time_at`]).

use kfc_trajectory::Trajectory;

/// Reference time within the lap `[0, lap)` of the path point nearest to `p` (searching the
/// whole path), s.
pub fn nearest_time(traj: &Trajectory, p: [f64; 2]) -> f64 {
    let path = traj.path();
    let (q, _) = path.project(p, None, 0);
    traj.time_at(q)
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
