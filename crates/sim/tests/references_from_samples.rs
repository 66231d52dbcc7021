//! References from outside: the same lap given as timed samples gives the same closed-loop
//! metrics as the planned reference it was sampled from, and `kfc-path` follows race lines and
//! references planned with a large a_max in time (issue 11's bars, on a few cells).

mod common;

use kfc_sim::{Cell, CellRun, ControllerKind, PlantKind, SimConfig};
use kfc_trajectory::{Kind, Samples, Trajectory};

fn cell(track: &str, kind: Kind, speed_mps: f64, a_max_mps2: f64) -> Cell {
    Cell::new(track, kind, speed_mps, ControllerKind::KfcPath, PlantKind::Dynamic).with(|r| {
        (r.reference.a_max_mps2, r.runs) = (a_max_mps2, 2);
    })
}

/// `traj` sampled every 10 ms over one lap, with the closing sample at the lap time.
fn resampled(traj: &Trajectory) -> Trajectory {
    let lap = traj.lap_time_s();
    let mut t: Vec<f64> = (0..).map(|k| f64::from(k) * 0.01).take_while(|&t| t < lap - 1e-9).collect();
    t.push(lap);
    let (x, y): (Vec<f64>, Vec<f64>) = t.iter().map(|&t| traj.sample(t)).map(|s| (s.x_m, s.y_m)).unzip();
    Trajectory::from_samples(traj.name(), &Samples::from_arrays("samples", &t, &x, &y).unwrap()).unwrap()
}

#[test]
fn the_same_lap_given_as_samples_gives_the_same_metrics() {
    let config = SimConfig::default();
    for (track, v, a) in [("Oschersleben", 10.0, 5.0), ("IMS", 8.0, 2.0)] {
        let mut c = cell(track, Kind::Feasible, v, a);
        c.run.runs = 4;
        let t = common::track(track);
        let planned = CellRun::new(&c, &t, &config).unwrap();
        let sampled = CellRun::with_reference(&c, &t, &config, resampled(planned.reference()));
        let (a, _, _) = planned.run_all(false).unwrap();
        let (b, _, _) = sampled.run_all(false).unwrap();
        assert_eq!(b.kind, Kind::Samples);
        assert_eq!(a.completed_runs, b.completed_runs);
        // ε, the single largest error of a lap, within 5 %: since issue 20's yaw-rate fit it
        // is 3 % lower on the samples at Oschersleben (0.137 against 0.141 m over 4 runs; the
        // rmse 0.7-0.9 % lower), where the filtered difference quotient before it kept all
        // four within 1 %.
        for (name, x, y, tolerance) in [
            ("rmse_t", a.rmse_t_m_mean, b.rmse_t_m_mean, 0.01),
            ("rmse_p", a.rmse_p_m_mean, b.rmse_p_m_mean, 0.01),
            ("eps", a.eps_m_mean, b.eps_m_mean, 0.05),
            ("lap", a.lap_time_s_mean.unwrap(), b.lap_time_s_mean.unwrap(), 0.01),
        ] {
            assert!((x - y).abs() <= tolerance * x, "{track} {name}: planned {x}, samples {y}");
        }
    }
}

#[test]
fn kfc_path_keeps_the_time_law_of_a_reference_planned_with_a_max_5() {
    // Issue 11: rmse_t was 1.38 m here, the governor braking at its own 2 m/s².
    let c = cell("Monza", Kind::Feasible, 12.0, 5.0);
    let (s, _, _) = CellRun::new(&c, &common::track("Monza"), &SimConfig::default()).unwrap().run_all(false).unwrap();
    assert_eq!(s.completed_runs, 2);
    assert!(s.rmse_t_m_mean <= 0.20, "rmse_t {}", s.rmse_t_m_mean);
    assert!(s.eps_m_mean < 0.8, "eps {}", s.eps_m_mean);
}

#[test]
fn kfc_path_laps_a_race_line_in_its_own_time() {
    let mut c = cell("Silverstone", Kind::Raceline, 0.0, 2.0);
    c.run.reference.speed_scale = 0.9;
    c.resolve_reference(Some(&common::tracks_dir())).unwrap();
    let (s, _, _) =
        CellRun::new(&c, &common::track("Silverstone"), &SimConfig::default()).unwrap().run_all(false).unwrap();
    assert_eq!(s.completed_runs, 2);
    assert_eq!(s.left_track_runs, 0);
    assert!(s.rmse_p_m_mean <= 0.05, "rmse_p {}", s.rmse_p_m_mean);
    let lap = s.lap_time_s_mean.unwrap();
    assert!((lap / s.ref_lap_time_s - 1.0).abs() <= 0.01, "lap {lap} s, reference {} s", s.ref_lap_time_s);
}

#[test]
fn a_run_along_an_open_reference_ends_at_its_end() {
    // The first 60 % of a feasible IMS lap, as samples: the run completes at their end.
    let c = cell("IMS", Kind::Feasible, 8.0, 2.0);
    let track = common::track("IMS");
    let planned = CellRun::new(&c, &track, &SimConfig::default()).unwrap();
    let full = planned.reference();
    let end = 0.6 * full.lap_time_s();
    let t: Vec<f64> = (0..).map(|k| f64::from(k) * 0.01).take_while(|&t| t <= end).collect();
    let (x, y): (Vec<f64>, Vec<f64>) = t.iter().map(|&t| full.sample(t)).map(|s| (s.x_m, s.y_m)).unzip();
    let open = Trajectory::from_samples("IMS", &Samples::from_arrays("part", &t, &x, &y).unwrap()).unwrap();
    assert!(!open.is_closed());
    let length = open.length_m();
    let run = CellRun::with_reference(&c, &track, &SimConfig::default(), open);
    let (s, runs, _) = run.run_all(false).unwrap();
    assert_eq!(s.completed_runs, 2);
    let lap = s.lap_time_s_mean.unwrap();
    assert!((lap - t[t.len() - 1]).abs() < 0.2, "ended after {lap} s, the samples after {} s", t[t.len() - 1]);
    assert!(runs.iter().all(|m| m.rmse_p_m < 0.05));
    assert!(length < 0.7 * full.length_m());
}

#[test]
fn on_the_kinematic_plant_kfc_path_drops_the_terms_of_a_car_with_tyres() {
    // No slip, no understeer, no speed loop, no delay: kfc-path holds the path within mm
    // (measured: rmse_t 0.035 m, rmse_p 0.003 m; with the f1tenth_gym car's tyre terms rmse_p
    // was 0.145 m on Table I).
    let c = cell("Monza", Kind::Feasible, 10.0, 5.0).with(|r| (r.plant, r.runs) = (PlantKind::Kinematic, 1));
    let (s, _, _) = CellRun::new(&c, &common::track("Monza"), &SimConfig::default()).unwrap().run_all(false).unwrap();
    assert_eq!(s.completed_runs, 1);
    assert!(s.rmse_t_m_mean < 0.05 && s.rmse_p_m_mean < 0.01, "rmse_t {} rmse_p {}", s.rmse_t_m_mean, s.rmse_p_m_mean);
}
