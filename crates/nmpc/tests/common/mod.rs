//! Shared closed loop of the scenario tests: the NMPC at 100 Hz on the perfect kinematic plant
//! (`rk4_step`, the commanded speed applied directly as `v`).

#![allow(dead_code)]

use std::path::PathBuf;
use std::time::Instant;

use kfc_bicycle::{Input, Params, Reference, State, model};
use kfc_core::{Command, Controller, Status};
use kfc_nmpc::{Nmpc, Settings};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Track, Trajectory};

/// The control period, s.
pub const PERIOD_S: f64 = 0.01;

/// `$KFC_TRACKS_DIR`, else `../shared/tracks` beside the checkout.
pub fn tracks_dir() -> PathBuf {
    kfc_testkit::tracks_dir()
}

/// The feasible trajectory on `track` with `V_max = 8`, `a_max = 2`.
pub fn feasible(track: &str) -> Trajectory {
    let track = Track::resolve(track, Some(&tracks_dir())).expect("track (set KFC_TRACKS_DIR)");
    let fs = FeasibleSettings { v_max_mps: 8.0, a_max_mps2: 2.0, ..FeasibleSettings::default() };
    Trajectory::feasible(&track, &fs, &FrictionLimit::default()).expect("trajectory")
}

/// The state on the reference at `t_s`, at its speed (a flying start).
pub fn on_reference(traj: &Trajectory, t_s: f64) -> State {
    let s = traj.sample(t_s);
    State { x_m: s.x_m, y_m: s.y_m, theta_rad: s.heading_rad(), v_mps: s.speed_mps() }
}

/// What a closed-loop run produced.
pub struct Run {
    /// RMS distance car vs reference at the same time, m.
    pub rmse_t: f64,
    /// Largest distance car vs reference at the same time, m.
    pub max_err_m: f64,
    /// Longest step, s (debug build: informative only).
    pub max_step_s: f64,
    /// Every applied command with its status.
    pub outputs: Vec<(Command, Status)>,
    /// The plant's states before each step.
    pub states: Vec<State>,
    /// The controller's failure count at the end.
    pub failures: u64,
}

/// Run `steps` control steps from `x0` at `t = 0`.
pub fn closed_loop(settings: Settings, traj: &Trajectory, x0: State, steps: usize) -> Run {
    let params = Params::default();
    // The plant takes the commanded speed at once: no speed loop for the command to lead.
    let mut nmpc = Nmpc::new(params, settings.for_kinematic_plant()).expect("nmpc");
    let mut reference = traj.sampler();
    let mut x = x0;
    nmpc.reset(0.0, &x);
    let mut sum = 0.0;
    let mut max_err: f64 = 0.0;
    let mut max_step: f64 = 0.0;
    let mut outputs = Vec::with_capacity(steps);
    let mut states = Vec::with_capacity(steps);
    for k in 0..steps {
        let t = k as f64 * PERIOD_S;
        let r = reference.sample(t);
        let e = (x.x_m - r.x_m).hypot(x.y_m - r.y_m);
        sum += e * e;
        max_err = max_err.max(e);
        states.push(x);
        let start = Instant::now();
        let out = nmpc.step(t, &x, &mut reference).expect("step");
        max_step = max_step.max(start.elapsed().as_secs_f64());
        assert!(out.command.is_finite(), "non-finite command at step {k}");
        outputs.push((out.command, out.status));
        x.v_mps = out.command.speed_mps;
        x = model::rk4_step(&params, &x, &Input { a_mps2: 0.0, delta_rad: out.command.steer_rad }, PERIOD_S);
    }
    Run {
        rmse_t: (sum / steps as f64).sqrt(),
        max_err_m: max_err,
        max_step_s: max_step,
        outputs,
        states,
        failures: nmpc.failures(),
    }
}

/// Steps in one lap of `traj`.
pub fn lap_steps(traj: &Trajectory) -> usize {
    (traj.lap_time_s() / PERIOD_S).ceil() as usize
}
