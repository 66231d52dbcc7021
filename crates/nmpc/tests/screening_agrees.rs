//! Screening (the condensed QP first solved with only the `u_0` box, the full QP only when that
//! solution violates a later bound or rate limit) gives the plan of the full QP: replaying a
//! start from rest, where the later acceleration and steering-rate limits are active, both
//! controllers see the same states and must agree on every step, and the full QP must have been
//! needed on some steps.

mod common;

use kfc_bicycle::State;
use kfc_core::Controller;
use kfc_nmpc::{Nmpc, Settings};

#[test]
fn screened_and_full_qp_give_the_same_plan_from_rest() {
    let traj = common::feasible("IMS");
    let x0 = State { v_mps: 0.0, ..common::on_reference(&traj, 0.0) };
    for iterations in [1u16, 10] {
        let base = Settings { sqp_iterations: iterations, qp_tol: 1e-9, ..Settings::default() };
        let run = common::closed_loop(Settings { qp_screening: false, ..base }, &traj, x0, 400);
        let mut screened = Nmpc::new(kfc_bicycle::Params::default(), base).unwrap();
        let mut full = Nmpc::new(kfc_bicycle::Params::default(), Settings { qp_screening: false, ..base }).unwrap();
        let (mut rs, mut rf) = (traj.sampler(), traj.sampler());
        screened.reset(0.0, &x0);
        full.reset(0.0, &x0);
        let (mut fallbacks, mut worst) = (0u32, [0.0f64; 2]);
        for (k, x) in run.states.iter().enumerate() {
            let t = k as f64 * common::PERIOD_S;
            let a = screened.step(t, x, &mut rs).unwrap();
            let b = full.step(t, x, &mut rf).unwrap();
            assert!(!a.status.solver_failed && !b.status.solver_failed, "step {k}");
            fallbacks += u32::from(screened.info().full_qp_solves);
            for (pa, pb) in screened.plan().iter().zip(full.plan()) {
                for c in 0..2 {
                    worst[c] = worst[c].max((pa[c] - pb[c]).abs());
                }
            }
        }
        println!(
            "{iterations} SQP iterations: full QP needed {fallbacks} times in {} steps; largest plan difference {:.2e} m/s², {:.2e} rad",
            run.states.len(),
            worst[0],
            worst[1]
        );
        assert!(fallbacks > 0, "the start from rest should activate a later-stage limit");
        assert!(worst[0] < 1e-4 && worst[1] < 1e-5, "{worst:?}");
    }
}
