//! `kfc-path` on the dynamic plant, in the cells that defeated the earlier flatness laws: the
//! S-bends of Silverstone on a feasible reference (where the car spun without yaw damping) and an
//! infeasible Oschersleben lap that asks for more than the tyres have (where it spun without the
//! projection and the speed governor). Issue 7's bar: the lap completes with ε below 0.8 m.

mod common;

use kfc_sim::{Cell, ControllerKind, PlantKind, SimConfig, run_cell};
use kfc_trajectory::Kind;

fn cell(track: &str, kind: Kind, speed_mps: f64) -> Cell {
    Cell::new(track, kind, speed_mps, ControllerKind::KfcPath, PlantKind::Dynamic).with(|r| r.runs = 2)
}

fn assert_holds_the_line(cell: &Cell, config: &SimConfig, rmse_p_max_m: f64) {
    let track = common::track(&cell.run.reference.track);
    let (summary, runs) = run_cell(cell, &track, config).unwrap();
    for (i, m) in runs.iter().enumerate() {
        assert!(
            m.completed,
            "{} {:?} {}: run {i} did not complete: {m:?}",
            cell.run.reference.track, cell.run.reference.kind, cell.run.reference.speed_mps
        );
        assert!(m.eps_m < 0.8, "{} run {i}: ε {} m", cell.run.reference.track, m.eps_m);
        assert!(m.rmse_p_m < rmse_p_max_m, "{} run {i}: rmse_p {} m", cell.run.reference.track, m.rmse_p_m);
    }
    assert_eq!(summary.completed_runs, cell.run.runs);
}

#[test]
fn kfc_path_completes_silverstone_feasible_at_v_max_10_inside_the_track() {
    // Measured: rmse_p 0.04 m, ε 0.2 m (the grid report, 5 runs).
    assert_holds_the_line(&cell("Silverstone", Kind::Feasible, 10.0), &SimConfig::default(), 0.1);
}

#[test]
fn kfc_path_completes_an_infeasible_oschersleben_lap_at_7_inside_the_track() {
    // Measured: rmse_p 0.06 m, ε 0.2 m (5 runs); the car arrives late (rmse_t about 16 m), it stays on
    // the track.
    assert_holds_the_line(&cell("Oschersleben", Kind::Infeasible, 7.0), &SimConfig::default(), 0.15);
}

#[test]
fn without_the_speed_governor_the_infeasible_lap_spins_off() {
    // The same cell with the governor off: the car enters the bends at the time law's speed.
    let mut config = SimConfig::default();
    config.stack.kfc_path.governor_lateral_grip = 0.0;
    let c = cell("Oschersleben", Kind::Infeasible, 7.0);
    let (summary, _) = run_cell(&c, &common::track(&c.run.reference.track), &config).unwrap();
    assert!(summary.completed_runs < c.run.runs || summary.eps_m_mean > 0.8, "{summary:?}");
}

#[test]
fn kfc_path_steers_off_its_rate_limit_on_a_race_line() {
    // Issue 20's chatter: on Oschersleben's race line at 0.8 the command moved at the servo's
    // rate limit in 8.1 % of the steps (5 runs) before the counter-steer became the mean of two
    // steps' (stop 32), 1.5 % since, with a median command rate of 0.65 rad/s (0.94 before; the
    // NMPC's 0.60).
    let mut c = Cell::new("Oschersleben", Kind::Raceline, 0.0, ControllerKind::KfcPath, PlantKind::Dynamic);
    c.run.reference.speed_scale = 0.8;
    c.resolve_reference(Some(&common::tracks_dir())).unwrap();
    let (s, _) = run_cell(&c, &common::track("Oschersleben"), &SimConfig::default()).unwrap();
    assert_eq!(s.completed_runs, 1, "{s:?}");
    assert!(s.steer_rate_limited_share_mean < 0.04, "rate-limited share {}", s.steer_rate_limited_share_mean);
    assert!(s.steer_rate_median_radps_mean < 0.8, "median command rate {}", s.steer_rate_median_radps_mean);
    assert!(s.rmse_p_m_mean < 0.03, "rmse_p {}", s.rmse_p_m_mean);
}
