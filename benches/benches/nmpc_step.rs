//! Cost of one NMPC step for N = 10, 20, 40, real-time iteration (1 SQP iteration) and converged
//! SQP (until `max |Δu| ≤ 1e-6`), condensed QP with screening (the default), condensed QP always
//! solved with every row, and sparse QP, on the states of a closed-loop lap of
//! IMS (feasible, V_max 8, kinematic plant at 100 Hz). Each configuration replays the same
//! recorded states in order, so the warm start (shifted plan) is the real one; the per-step
//! median, p99 and max are printed against the 10 ms budget of a 100 Hz loop.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use kfc_bicycle::Params;
use kfc_core::Controller;
use kfc_nmpc::{Nmpc, QpForm, Settings};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Track, Trajectory};

use kfc_benches::PERIOD_S;

fn configs() -> Vec<(String, Settings)> {
    let mut v = Vec::new();
    for n in [10usize, 20, 40] {
        for (label, iters) in [("rti", 1u16), ("converged", 20)] {
            // Condensed with screening (the default), condensed always solving the full QP, sparse.
            let mut forms = vec![("condensed", QpForm::Condensed, true), ("condensed-full", QpForm::Condensed, false)];
            if n == 10 {
                forms.push(("sparse", QpForm::Sparse, false));
            }
            for (form_label, form, qp_screening) in forms {
                let name = format!("N{n}/{label}/{form_label}");
                v.push((
                    name,
                    Settings { horizon: n, sqp_iterations: iters, form, qp_screening, ..Settings::default() },
                ));
            }
        }
    }
    // SPEC 5's formulation (no time governor, understeer term or speed lead), side by side with
    // the defaults: what the additions of issue 20 cost per step.
    v.push(("N10/rti/condensed/spec5".to_string(), Settings::default().spec5()));
    v
}

fn nmpc_step(c: &mut Criterion) {
    let track = Track::resolve("IMS", Some(&kfc_benches::tracks_dir())).expect("IMS track (set KFC_TRACKS_DIR)");
    let fs = FeasibleSettings { v_max_mps: 8.0, a_max_mps2: 2.0, ..FeasibleSettings::default() };
    let traj = Trajectory::feasible(&track, &fs, &FrictionLimit::default()).expect("trajectory");
    let states = kfc_benches::nmpc_lap_states(&traj);
    let params = Params::default();

    // Side by side: every configuration over the whole recorded lap, each step timed.
    println!("nmpc_step on {} recorded IMS states (one lap, 100 Hz):", states.len());
    for (name, settings) in configs() {
        let mut nmpc = Nmpc::new(params, settings).expect("nmpc");
        let mut r = traj.sampler();
        let mut times = Vec::with_capacity(states.len());
        let (mut failures, mut iters, mut full) = (0u64, 0u64, 0u64);
        for pass in 0..2 {
            nmpc.reset(0.0, &states[0]);
            for (k, x) in states.iter().enumerate() {
                let start = Instant::now();
                let out = nmpc.step(k as f64 * PERIOD_S, x, &mut r).expect("step");
                let dt = start.elapsed();
                black_box(out);
                if pass == 1 {
                    times.push(dt.as_nanos() as f64);
                    failures += u64::from(out.status.solver_failed);
                    iters += u64::from(out.status.iterations);
                    full += u64::from(nmpc.info().full_qp_solves);
                }
            }
        }
        times.sort_by(f64::total_cmp);
        // The nearest-rank quantile of kfc-sim's metrics, as every p99 of this project.
        let q = |p: f64| kfc_stack::metrics::quantile_sorted(&times, p);
        let (med, p99, max) = (q(0.5), q(0.99), q(1.0));
        let over = times.iter().filter(|&&t| t > kfc_benches::BUDGET_NS).count();
        println!(
            "  {name:<27} median {:>8.1} us  p99 (nearest rank) {:>8.1} us  max {:>8.1} us  = {:.3} % / {:.3} % of 10 ms; {over} steps over budget; SQP iterations/step {:.2}; full QPs {full}; failures {failures}",
            med / 1e3,
            p99 / 1e3,
            max / 1e3,
            100.0 * med / kfc_benches::BUDGET_NS,
            100.0 * p99 / kfc_benches::BUDGET_NS,
            iters as f64 / states.len() as f64,
        );
        kfc_benches::report_budget(&format!("nmpc_step/{name} median"), med);
    }

    // Criterion's own estimate of the mean, replaying the states cyclically.
    let mut g = c.benchmark_group("nmpc_step");
    g.sample_size(20).measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    for (name, settings) in configs() {
        let mut nmpc = Nmpc::new(params, settings).expect("nmpc");
        let mut r = traj.sampler();
        let mut k = 0usize;
        nmpc.reset(0.0, &states[0]);
        g.bench_function(&name, |b| {
            b.iter(|| {
                if k == states.len() {
                    k = 0;
                    nmpc.reset(0.0, &states[0]);
                }
                let out = nmpc.step(k as f64 * PERIOD_S, &states[k], &mut r);
                k += 1;
                black_box(out)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, nmpc_step);
criterion_main!(benches);
