//! Replay the states of one closed-loop lap of IMS (feasible, V_max 8, a_max 2, kinematic plant
//! at 100 Hz, the default NMPC, flying start: the states `benches/benches/nmpc_step.rs` uses)
//! through an NMPC with the given settings, time every step, and optionally export each step's
//! OCP (measured state, unwrapped reference, first-step rate data, our plan, our time) as JSON
//! for `benches/casadi/compare.py`.
//!
//! ```text
//! cargo run --release -p kfc-nmpc --example replay -- [--horizon N] [--iterations K]
//!     [--form condensed|sparse] [--qp-tol TOL] [--no-screening] [--steps K] [--passes P] [--export FILE.json]
//! ```
//!
//! It also prints a least-squares fit of step time against the QP's interior-point iterations:
//! the `[fallback] modelled_base_s` and `modelled_qp_iteration_s` that make the simulator's
//! `nmpc-fallback` judge its budget as this machine would.
//!
//! Each pass replays the whole lap from a reset; the last pass is the one timed (the earlier
//! ones warm caches and the branch predictor, as in the bench).

use std::time::Instant;

use kfc_bicycle::{Params, State};
use kfc_core::Controller;
use kfc_nmpc::{Nmpc, QpForm, Settings};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Track, Trajectory};
use serde_json::json;

use kfc_benches::PERIOD_S;
const BUDGET_US: f64 = 10_000.0;

/// True when a bound or rate limit of a stage `j ≥ 1` is active (to 1e-6) in `plan`.
fn inner_active(plan: &[[f64; 2]], params: &Params, settings: &Settings) -> bool {
    let u_max = [params.accel_max_mps2, params.steer_max_rad];
    let delta = [settings.jerk_max_mps3 * settings.dt_s, params.steer_rate_max_radps * settings.dt_s];
    let tol = 1e-6;
    (1..plan.len()).any(|j| {
        (0..2).any(|c| plan[j][c].abs() >= u_max[c] - tol || (plan[j][c] - plan[j - 1][c]).abs() >= delta[c] - tol)
    })
}

/// One step of the replayed NMPC; not inlined, so a profiler can collect exactly these
/// (`valgrind --tool=callgrind --collect-atstart=no --toggle-collect='replay::timed_step'`).
#[inline(never)]
fn timed_step(nmpc: &mut Nmpc, t_s: f64, x: &State, r: &mut dyn kfc_bicycle::Reference) -> kfc_core::Output {
    nmpc.step(t_s, x, r).expect("step")
}

/// Least-squares line `y = a + b x` through the points with `y <= y_cut` (the slowest 1 % are
/// the machine's stalls, not the solver's work).
fn fit_line(x: &[f64], y: &[f64], y_cut: f64) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = x.iter().zip(y).filter(|p| *p.1 <= y_cut).map(|(&a, &b)| (a, b)).collect();
    let n = pts.len().max(1) as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    (my - b * mx, b)
}

fn main() {
    let mut settings = Settings::default();
    let (mut passes, mut export, mut max_steps) = (2usize, None::<String>, usize::MAX);
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--horizon" => settings.horizon = val().parse().expect("--horizon N"),
            "--iterations" => settings.sqp_iterations = val().parse().expect("--iterations K"),
            "--form" => {
                settings.form = match val().as_str() {
                    "condensed" => QpForm::Condensed,
                    "sparse" => QpForm::Sparse,
                    f => panic!("--form condensed|sparse, not {f}"),
                }
            }
            "--qp-tol" => settings.qp_tol = val().parse().expect("--qp-tol TOL"),
            "--steps" => max_steps = val().parse().expect("--steps K"),
            "--no-screening" => settings.qp_screening = false,
            "--passes" => passes = val().parse().expect("--passes P"),
            "--export" => export = Some(val()),
            _ => panic!("unknown argument {a} (see the doc at the top of examples/replay.rs)"),
        }
    }
    let track = Track::resolve("IMS", Some(&kfc_benches::tracks_dir())).expect("IMS track (set KFC_TRACKS_DIR)");
    let fs = FeasibleSettings { v_max_mps: 8.0, a_max_mps2: 2.0, ..FeasibleSettings::default() };
    let traj = Trajectory::feasible(&track, &fs, &FrictionLimit::default()).expect("trajectory");
    let mut states = kfc_benches::nmpc_lap_states(&traj);
    states.truncate(max_steps);
    let params = Params::default();
    let mut nmpc = Nmpc::new(params, settings).expect("nmpc");
    let mut r = traj.sampler();
    let mut times_us = Vec::with_capacity(states.len());
    let mut work = Vec::with_capacity(states.len());
    let mut steps = Vec::new();
    let (mut failures, mut sqp_iters, mut qp_iters, mut active, mut full) = (0u64, 0u64, 0u64, 0u64, 0u64);
    for pass in 0..passes.max(1) {
        let timed = pass + 1 == passes.max(1);
        nmpc.reset(0.0, &states[0]);
        let mut last: Option<[f64; 2]> = None;
        for (k, x) in states.iter().enumerate() {
            let start = Instant::now();
            let out = timed_step(&mut nmpc, k as f64 * PERIOD_S, x, &mut r);
            let us = start.elapsed().as_secs_f64() * 1e6;
            if !timed {
                continue;
            }
            times_us.push(us);
            work.push(f64::from(out.status.qp_iterations));
            active += u64::from(inner_active(nmpc.plan(), &params, &settings));
            failures += u64::from(out.status.solver_failed);
            sqp_iters += u64::from(nmpc.info().sqp_iterations);
            qp_iters += u64::from(nmpc.info().qp_iterations);
            full += u64::from(nmpc.info().full_qp_solves);
            if export.is_some() {
                let u_max = [params.accel_max_mps2, params.steer_max_rad];
                let (u_applied, delta0) = match last {
                    Some(u) => (u, [settings.jerk_max_mps3 * PERIOD_S, params.steer_rate_max_radps * PERIOD_S]),
                    None => ([0.0; 2], [2.0 * u_max[0], 2.0 * u_max[1]]),
                };
                steps.push(json!({
                    "t_s": k as f64 * PERIOD_S,
                    "x0": [x.x_m, x.y_m, x.theta_rad, x.v_mps],
                    "xref": nmpc.reference(),
                    "u_applied": u_applied,
                    "delta0": delta0,
                    "plan": nmpc.plan(),
                    "time_us": us,
                }));
            }
            last = Some([out.command.accel_mps2, out.command.steer_rad]);
        }
    }
    let mut sorted = times_us.clone();
    sorted.sort_by(f64::total_cmp);
    // The nearest-rank quantile of kfc-sim's metrics, as every p99 of this project.
    let q = |p: f64| kfc_stack::metrics::quantile_sorted(&sorted, p);
    let over = sorted.iter().filter(|&&t| t > BUDGET_US).count();
    println!(
        "replay N{} {} SQP iterations {:?}: {} steps, median {:.1} us, p99 (nearest rank) {:.1} us, max {:.1} us, {over} over 10 ms, SQP it/step {:.2}, QP it/step {:.2}, failures {failures}, steps with a stage j >= 1 constraint active {active}, full QPs solved {full}",
        settings.horizon,
        settings.sqp_iterations,
        settings.form,
        sorted.len(),
        q(0.5),
        q(0.99),
        q(1.0),
        sqp_iters as f64 / sorted.len() as f64,
        qp_iters as f64 / sorted.len() as f64,
    );
    let (base_us, per_iteration_us) = fit_line(&work, &times_us, q(0.99));
    println!(
        "nmpc-fallback's modelled time on this machine ([fallback] in a config): modelled_base_s = {:.1e}, modelled_qp_iteration_s = {:.1e}",
        base_us * 1e-6,
        per_iteration_us * 1e-6
    );
    if let Some(path) = export {
        let doc = json!({
            "about": "per-step OCP of kfc-nmpc (crates/nmpc/src/problem.rs) on the replayed IMS lap",
            "period_s": PERIOD_S,
            "horizon": settings.horizon,
            "dt_s": settings.dt_s,
            "q_diag": settings.q_diag(),
            "r_diag": settings.r_diag(),
            "u_max": [params.accel_max_mps2, params.steer_max_rad],
            "rate_max": [settings.jerk_max_mps3, params.steer_rate_max_radps],
            "lf_m": params.lf_m,
            "lr_m": params.lr_m,
            "sqp_iterations": settings.sqp_iterations,
            "steps": steps,
        });
        std::fs::write(&path, serde_json::to_string(&doc).expect("json")).expect("write export");
        println!("exported {} steps to {path}", doc["steps"].as_array().map_or(0, Vec::len));
    }
}
