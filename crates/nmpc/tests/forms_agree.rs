//! The condensed and the sparse QP are the same problem: same plan, to solver tolerance (the
//! sparse form is scaled differently: about 1e-3 m/s² on an active acceleration bound), with
//! the grip guard's rows too (at a grip fraction low enough that they bind at 8 m/s), and with
//! the steering-change cost. That cost's first term, from the steering applied last, pulls the
//! next step's steering towards it in both forms.

mod common;

use kfc_bicycle::{Params, State};
use kfc_core::Controller;
use kfc_nmpc::{Nmpc, QpForm, Settings};

#[test]
fn condensed_and_sparse_give_the_same_plan() {
    let traj = common::feasible("IMS");
    for (grip_fraction, r_steer_change) in [(0.0, 0.0), (0.3, 0.0), (0.0, 5.0)] {
        for (t, dy, dv) in [(0.0, 0.0, 0.0), (5.0, 0.3, -1.0), (12.3, -0.2, 0.5), (20.0, 0.0, -3.0)] {
            let r = common::on_reference(&traj, t);
            let x = State { y_m: r.y_m + dy, v_mps: (r.v_mps + dv).max(0.0), ..r };
            let mut plans = Vec::new();
            for form in [QpForm::Condensed, QpForm::Sparse] {
                let settings = Settings {
                    form,
                    sqp_iterations: 3,
                    sqp_step_tol: 0.0,
                    qp_tol: 1e-9,
                    grip_fraction,
                    r_steer_change,
                    ..Settings::default()
                };
                let mut nmpc = Nmpc::new(Params::default(), settings).unwrap();
                let mut s = traj.sampler();
                nmpc.reset(t, &x);
                let out = nmpc.step(t, &x, &mut s).unwrap();
                assert!(!out.status.solver_failed, "{form:?} at t = {t}");
                plans.push(nmpc.plan().to_vec());
            }
            // With the guard's rows binding next to an active acceleration bound: up to 4.2e-4 rad
            // measured (the same scaling difference; the rows couple the steering to the speed).
            let steer_tol = if grip_fraction > 0.0 { 1e-3 } else { 1e-4 };
            for (a, b) in plans[0].iter().zip(&plans[1]) {
                assert!(
                    (a[0] - b[0]).abs() < 2e-3 && (a[1] - b[1]).abs() < steer_tol,
                    "grip {grip_fraction}, change {r_steer_change}, t = {t}: {a:?} vs {b:?}"
                );
            }
        }
    }
}

#[test]
fn the_steering_change_cost_holds_the_next_steering_near_the_last_in_both_forms() {
    let traj = common::feasible("IMS");
    let t = 12.3;
    let r = common::on_reference(&traj, t);
    for form in [QpForm::Condensed, QpForm::Sparse] {
        let change = |r_steer_change: f64| {
            // No understeer term: the steering applied is the plan's own. (At the default
            // qp_tol 1e-6 the sparse form's second step is off by 0.15 m/s² and 9 mrad here.)
            let settings =
                Settings { form, r_steer_change, understeer_radpmps2: 0.0, qp_tol: 1e-9, ..Settings::default() };
            let mut nmpc = Nmpc::new(Params::default(), settings).unwrap();
            let mut s = traj.sampler();
            nmpc.reset(t, &r);
            let first = nmpc.step(t, &r, &mut s).unwrap().command.steer_rad;
            // 10 ms on, the car measured 3 cm to the left of its heading: the plan steers right.
            let (sin, cos) = r.theta_rad.sin_cos();
            let x = State { x_m: r.x_m - 0.03 * sin, y_m: r.y_m + 0.03 * cos, ..r };
            let second = nmpc.step(t + 0.01, &x, &mut s).unwrap();
            assert!(!second.status.solver_failed, "{form:?}");
            (second.command.steer_rad - first).abs()
        };
        let (free, held) = (change(0.0), change(50.0));
        println!("{form:?}: steering change {free:.5} rad without the cost, {held:.5} rad with it");
        assert!(free > 1e-3, "{form:?}: the offset moved the steering by {free} rad only");
        assert!(held < 0.5 * free, "{form:?}: {held} rad with the cost against {free} without");
    }
}
