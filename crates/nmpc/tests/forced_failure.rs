//! A forced solver failure (clarabel iteration limit 0 or 1) gives a finite command and a
//! status, never a panic; non-finite inputs give an error.

mod common;

use kfc_bicycle::{FlatSample, Params, Reference, State};
use kfc_core::{Controller, StepError};
use kfc_nmpc::{Nmpc, QpForm, QpStatus, Settings};

#[test]
fn iteration_limit_zero_applies_the_shifted_plan() {
    let traj = common::feasible("IMS");
    let x0 = common::on_reference(&traj, 0.0);
    for form in [QpForm::Condensed, QpForm::Sparse] {
        for qp_max_iter in [0u32, 1] {
            let settings = Settings { qp_max_iter, form, ..Settings::default() };
            let run = common::closed_loop(settings, &traj, x0, 300);
            assert_eq!(run.failures, 300, "{form:?} max_iter {qp_max_iter}");
            assert!(run.outputs.iter().all(|(c, s)| c.is_finite() && s.solver_failed));
        }
    }
}

#[test]
fn failure_status_and_counter_are_reported() {
    let traj = common::feasible("IMS");
    let x0 = common::on_reference(&traj, 0.0);
    let mut nmpc = Nmpc::new(Params::default(), Settings { qp_max_iter: 0, ..Settings::default() }).unwrap();
    let mut r = traj.sampler();
    nmpc.reset(0.0, &x0);
    let out = nmpc.step(0.0, &x0, &mut r).unwrap();
    assert!(out.status.solver_failed);
    assert_eq!(nmpc.info().qp_status, QpStatus::IterationLimit);
    assert_eq!(nmpc.failures(), 1);
    // On the reference at its speed the fallback (the reference's own inputs) keeps the speed.
    assert!((out.command.speed_mps - x0.v_mps).abs() < 0.1);
    nmpc.reset(0.0, &x0);
    assert_eq!(nmpc.failures(), 0);
}

struct Bad;
impl Reference for Bad {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        FlatSample { t_s, x_m: f64::NAN, ..Default::default() }
    }
}

#[test]
fn non_finite_state_time_or_reference_is_an_error() {
    let traj = common::feasible("IMS");
    let x0 = common::on_reference(&traj, 0.0);
    let mut nmpc = Nmpc::new(Params::default(), Settings::default()).unwrap();
    let mut r = traj.sampler();
    let bad = State { theta_rad: f64::NAN, ..x0 };
    assert_eq!(nmpc.step(0.0, &bad, &mut r).unwrap_err(), StepError::NonFiniteState);
    let inf = State { v_mps: f64::INFINITY, ..x0 };
    assert_eq!(nmpc.step(0.0, &inf, &mut r).unwrap_err(), StepError::NonFiniteState);
    assert_eq!(nmpc.step(f64::NAN, &x0, &mut r).unwrap_err(), StepError::NonFiniteTime);
    assert_eq!(nmpc.step(0.0, &x0, &mut Bad).unwrap_err(), StepError::NonFiniteReference);
    // A huge but finite state: no panic, finite command.
    let far = State { x_m: 1e12, y_m: -1e12, theta_rad: 1e6, v_mps: 1e3 };
    let out = nmpc.step(0.0, &far, &mut r).unwrap();
    assert!(out.command.is_finite());
}
