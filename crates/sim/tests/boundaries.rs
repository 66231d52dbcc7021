//! Numbers from outside that size a run are checked before anything runs.

use kfc_sim::SimError;
use kfc_sim::{Cell, CellRun, ControllerKind, MAX_RUNS, PlantKind, SimConfig, run_cell};
use kfc_stack::{SpecError, StackError};
use kfc_trajectory::{Kind, Track};

#[test]
fn a_cell_of_zero_runs_or_too_many_is_an_error_naming_runs() {
    let track = Track::resolve("loop", None).unwrap();
    let config = SimConfig::default();
    for runs in [0, MAX_RUNS + 1, u32::MAX] {
        let cell =
            Cell::new("loop", Kind::Infeasible, 2.0, ControllerKind::Kfc, PlantKind::Kinematic).with(|r| r.runs = runs);
        assert!(matches!(cell.validate(), Err(SimError::Stack(StackError::Spec(SpecError::Runs(r)))) if r == runs));
        let e = run_cell(&cell, &track, &config).unwrap_err();
        assert!(e.to_string().starts_with(&format!("runs = {runs} is out of range: 1 to 10000")), "{e}");
        let reference = kfc_trajectory::Trajectory::infeasible(&track, 2.0).unwrap();
        assert!(CellRun::with_reference(&cell, &track, &config, reference).run_all(false).is_err());
    }
    let one = Cell::new("loop", Kind::Infeasible, 2.0, ControllerKind::Kfc, PlantKind::Kinematic);
    assert_eq!(run_cell(&one, &track, &config).unwrap().1.len(), 1);
}

#[test]
fn a_grid_of_zero_jobs_or_a_cell_of_zero_runs_is_an_error_before_anything_runs() {
    let cell = Cell::new("loop", Kind::Infeasible, 2.0, ControllerKind::Kfc, PlantKind::Kinematic);
    let config = SimConfig::default();
    for jobs in [0, kfc_sim::MAX_JOBS + 1] {
        let e = kfc_sim::run_grid(std::slice::from_ref(&cell), None, &config, jobs, &|_, _| {}).unwrap_err();
        assert!(e.to_string().contains(&format!("jobs = {jobs} is out of range")), "{e}");
    }
    let none = cell.clone().with(|r| r.runs = 0);
    let e = kfc_sim::run_grid(&[cell, none], None, &config, 1, &|_, _| {}).unwrap_err();
    assert!(e.to_string().starts_with("runs = 0 is out of range"), "{e}");
}
