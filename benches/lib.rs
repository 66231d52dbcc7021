//! Shared setup of the benchmarks: where the F1tenth tracks are, and the 100 Hz budget.

use std::path::PathBuf;

use kfc_bicycle::{Input, Params, State, model};
use kfc_core::{Controller, Kfc};
use kfc_nmpc::{Nmpc, Settings};
use kfc_sim::{KinematicPlant, RunSettings};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Track, Trajectory};

/// The control period of a 100 Hz loop, ns: every per-step figure is reported against it.
pub const BUDGET_NS: f64 = 10_000_000.0;

/// `$KFC_TRACKS_DIR`, else `../shared/tracks` beside the checkout.
pub fn tracks_dir() -> PathBuf {
    kfc_testkit::tracks_dir()
}

/// Print a per-call time against the 100 Hz budget.
pub fn report_budget(name: &str, ns_per_call: f64) {
    println!(
        "{name}: {ns_per_call:.1} ns per call = {:.5} % of the 10 ms budget of a 100 Hz loop",
        100.0 * ns_per_call / BUDGET_NS
    );
}

/// Control period of the recorded laps, s.
pub const PERIOD_S: f64 = 0.01;

/// States of one closed-loop lap of `traj` with the default NMPC on the perfect kinematic plant
/// (flying start): the states the NMPC benches and the replay example time the solver on.
///
/// # Panics
/// If the NMPC cannot be built or a step fails (a broken benchmark setup).
pub fn nmpc_lap_states(traj: &Trajectory) -> Vec<State> {
    let params = Params::default();
    let mut nmpc = Nmpc::new(params, Settings::default()).expect("nmpc");
    let mut r = traj.sampler();
    let s = traj.sample(0.0);
    let mut x = State { x_m: s.x_m, y_m: s.y_m, theta_rad: s.heading_rad(), v_mps: s.speed_mps() };
    nmpc.reset(0.0, &x);
    let steps = (traj.lap_time_s() / PERIOD_S) as usize;
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        out.push(x);
        let c = nmpc.step(k as f64 * PERIOD_S, &x, &mut r).expect("step").command;
        x.v_mps = c.speed_mps;
        x = model::rk4_step(&params, &x, &Input { a_mps2: 0.0, delta_rad: c.steer_rad }, PERIOD_S);
    }
    out
}

/// Times and states of one recorded lap of IMS (feasible, V_max 8, the KFC on the kinematic
/// plant): the states the flatness-controller and state-monitor benches step on.
///
/// # Panics
/// If the track is missing or the run fails (a broken benchmark setup).
pub fn kfc_lap_states() -> (Trajectory, Vec<(f64, State)>) {
    let track = Track::resolve("IMS", Some(&tracks_dir())).expect("IMS track (set KFC_TRACKS_DIR)");
    let traj =
        Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).expect("reference");
    let mut kfc = Kfc::new(Params::default(), kfc_core::Settings::default()).expect("settings");
    let mut plant = KinematicPlant::new(Params::default());
    let r =
        kfc_sim::run(&mut kfc, &mut plant, &traj, &track, &RunSettings { record_trace: true, ..Default::default() })
            .expect("run");
    let tr = r.trace.expect("trace");
    let states = (0..tr.t_s.len())
        .map(|i| (tr.t_s[i], State { x_m: tr.x_m[i], y_m: tr.y_m[i], theta_rad: tr.theta_rad[i], v_mps: tr.v_mps[i] }))
        .collect();
    (traj, states)
}
