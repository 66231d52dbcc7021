//! The condensed and the sparse QP are the same problem: same plan, to solver tolerance (the
//! sparse form is scaled differently: about 1e-3 m/s² on an active acceleration bound), with
//! the grip guard's rows too (at a grip fraction low enough that they bind at 8 m/s).

mod common;

use kfc_bicycle::{Params, State};
use kfc_core::Controller;
use kfc_nmpc::{Nmpc, QpForm, Settings};

#[test]
fn condensed_and_sparse_give_the_same_plan() {
    let traj = common::feasible("IMS");
    for grip_fraction in [0.0, 0.3] {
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
                    "grip {grip_fraction}, t = {t}: {a:?} vs {b:?}"
                );
            }
        }
    }
}
