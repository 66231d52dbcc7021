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
    let r =
        run(&mut kfc, &mut plant, &traj, &track, &RunSettings { start: Start::Flying, ..Default::default() }).unwrap();
    let m = r.metrics;
    assert!(m.completed, "{m:?}");
    assert!(m.rmse_t_m < 0.01, "rmse_t {}", m.rmse_t_m);
    assert!(m.rmse_p_m <= m.rmse_t_m + 1e-9);
    assert!(!m.left_track);
    assert!((m.lap_time_s.unwrap() - traj.lap_time_s()).abs() < 0.1, "{:?} vs {}", m.lap_time_s, traj.lap_time_s());
    assert_eq!(kfc.name(), "kfc");
}
