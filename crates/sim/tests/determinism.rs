//! The same seed gives identical runs; different seeds differ when there is noise.

mod common;

use kfc_sim::Start;
use kfc_sim::{Cell, ControllerKind, PlantKind, SimConfig, run_cell};
use kfc_trajectory::Kind;

fn cell(seed: u64, start: Start) -> Cell {
    Cell::new("uloop", Kind::Feasible, 3.0, ControllerKind::Kfc, PlantKind::Dynamic).with(|r| {
        r.reference.a_max_mps2 = 0.5;
        (r.runs, r.seed, r.start) = (2, seed, start);
    })
}

fn without_timing(mut m: kfc_sim::RunMetrics) -> kfc_sim::RunMetrics {
    (m.step_us_median, m.step_us_p99, m.step_us_max) = (0.0, 0.0, 0.0);
    m
}

#[test]
fn same_seed_gives_identical_metrics_on_the_noisy_dynamic_plant() {
    let track = common::track("uloop");
    let config = SimConfig::default();
    // Every controller: kfc-path's projection, governor and yaw-rate filter and the NMPC's plan
    // carry state from step to step, all of it reset with the run; nmpc-fallback's budget is
    // judged on the modelled time, never the machine's clock.
    for controller in ControllerKind::ALL {
        let cell = |seed| cell(seed, Start::Flying).with(|r| r.controller = controller);
        let (a, runs_a) = run_cell(&cell(7), &track, &config).unwrap();
        let (b, runs_b) = run_cell(&cell(7), &track, &config).unwrap();
        let strip = |v: Vec<kfc_sim::RunMetrics>| v.into_iter().map(without_timing).collect::<Vec<_>>();
        assert_eq!(strip(runs_a.clone()), strip(runs_b), "{controller}");
        assert_eq!(a.rmse_t_m_mean, b.rmse_t_m_mean);
        assert!(a.rmse_t_m_std > 0.0, "{controller}: two noisy runs should differ");
        let (_, runs_c) = run_cell(&cell(8), &track, &config).unwrap();
        assert_ne!(strip(runs_a), strip(runs_c), "{controller}");
    }
}

#[test]
fn nmpc_fallback_judges_its_budget_on_the_modelled_time_so_runs_repeat() {
    let track = common::track("uloop");
    let mut config = SimConfig::default();
    // A budget between the modelled times of a step with 4 and with 5 QP iterations: some steps
    // fall back, others do not, and which ones depends on the solver's work only.
    let f = config.stack.fallback;
    config.stack.fallback.budget_s = f.modelled_base_s + 4.5 * f.modelled_qp_iteration_s;
    let cell = cell(7, Start::Flying).with(|r| (r.controller, r.runs) = (ControllerKind::NmpcFallback, 1));
    let (_, a) = run_cell(&cell, &track, &config).unwrap();
    let (_, b) = run_cell(&cell, &track, &config).unwrap();
    let (a, b) = (without_timing(a[0].clone()), without_timing(b[0].clone()));
    assert_eq!(a, b);
    assert!(a.fallback_steps > 0 && a.fallback_steps < a.steps, "{} of {} steps fell back", a.fallback_steps, a.steps);
}

#[test]
fn a_run_from_rest_completes_the_lap() {
    let track = common::track("loop");
    let (s, _) =
        run_cell(&cell(1, Start::Rest).with(|r| r.reference.track = "loop".into()), &track, &SimConfig::default())
            .unwrap();
    assert_eq!(s.completed_runs, s.runs, "{s:?}");
    assert!(s.lap_time_s_mean.unwrap() > s.ref_lap_time_s * 0.9);
}
