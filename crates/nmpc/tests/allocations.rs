//! Allocations per warm step, counted with a counting global allocator.
//!
//! Our code allocates nothing after `Nmpc::new`. clarabel 0.11.1 allocates once per
//! `solve()`: `DefaultInfo::reset` calls `Timers::reset_timer("solve")`, whose
//! `InnerTimer::reset` clears (and so drops) the nested sub-timer maps; the next `timeit!` inside
//! the IP iteration re-creates one hash table (src/timers/timers.rs). So the count is exactly one
//! per clarabel solve: one per SQP iteration (one per real-time iteration step), plus one when the
//! condensed form's screened QP is rejected and the full QP is solved too.

mod common;

use kfc_bicycle::{Input, Params, model};
use kfc_core::Controller;
use kfc_nmpc::{Nmpc, QpForm, Settings};

#[global_allocator]
static GLOBAL: kfc_testkit::CountingAllocator = kfc_testkit::CountingAllocator;

#[test]
fn warm_steps_allocate_at_most_once_per_qp_solve_inside_clarabel() {
    let traj = common::feasible("IMS");
    let params = Params::default();
    for form in [QpForm::Condensed, QpForm::Sparse] {
        for iterations in [1u16, 10] {
            let settings = Settings { form, sqp_iterations: iterations, ..Settings::default() };
            let mut nmpc = Nmpc::new(params, settings).unwrap();
            let mut r = traj.sampler();
            let mut x = common::on_reference(&traj, 0.0);
            nmpc.reset(0.0, &x);
            let (warm, counted) = (50usize, 500usize);
            let mut allocs = 0;
            let mut solves = 0u64;
            for k in 0..warm + counted {
                let before = kfc_testkit::allocations();
                let out = nmpc.step(k as f64 * common::PERIOD_S, &x, &mut r).unwrap();
                if k >= warm {
                    allocs += kfc_testkit::allocations() - before;
                    let info = nmpc.info();
                    let fallbacks = if form == QpForm::Condensed { info.full_qp_solves } else { 0 };
                    solves += u64::from(info.sqp_iterations) + u64::from(fallbacks);
                }
                x.v_mps = out.command.speed_mps;
                x = model::rk4_step(&params, &x, &Input { a_mps2: 0.0, delta_rad: out.command.steer_rad }, 0.01);
            }
            println!(
                "{form:?}, {iterations} SQP iterations: {allocs} allocations in {counted} warm steps ({:.2} per step, {solves} clarabel solves)",
                allocs as f64 / counted as f64
            );
            assert!(allocs <= solves, "{form:?}, {iterations} SQP iterations: {allocs} allocations, {solves} solves");
        }
    }
}
