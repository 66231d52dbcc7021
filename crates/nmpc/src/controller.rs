//! The NMPC as a [`Controller`].

use core::fmt;

use kfc_bicycle::{Params, Reference, State};
use kfc_core::{Command, Controller, DriveMode, Output, Status, StepError};

use crate::problem::{Limits, Settings};
use crate::qp::{FirstRate, Qp};
use crate::sqp::SqpConfig;
use crate::workspace::Workspace;
use crate::{NewError, StepInfo, sqp};

/// Tolerance for reporting a constraint as active (saturated), in input units.
const ACTIVE_TOL: f64 = 1e-6;

/// Speed below which a reference sample's heading is taken from its neighbour, m/s.
const HEADING_MIN_SPEED_MPS: f64 = 1e-3;

/// The kinematic NMPC of SPEC section 5: SQP over clarabel ([`crate::qp`], [`crate::sqp`]).
///
/// Each step samples the reference at `t + i dt` (`i = 0..=N`), unwraps its heading to the
/// measured θ, linearizes around the previous plan shifted by the time elapsed since it was
/// made, runs the SQP and applies the first input `u_0 = [a_0, δ_0]`: the speed command is
/// integrated `V ← V + a_0 Δt` (from the measured speed at the first step), the steering command `δ_0`. The applied input is also projected on
/// the bounds and on the rate limits from the previous applied input (a no-op up to the QP's
/// tolerance), so every command respects them exactly.
///
/// When a QP fails (infeasible, iteration limit, numerical trouble, non-finite data or
/// solution) the step applies the shifted previous plan (the reference's own inputs when there
/// is none), sets [`Status::solver_failed`] and counts it in [`Nmpc::failures`].
///
/// # Allocation
/// Buffers and the clarabel solver are allocated in [`Nmpc::new`]; a step refreshes them in
/// place. See the crate README for the count measured per warm step.
pub struct Nmpc {
    params: Params,
    settings: Settings,
    limits: Limits,
    sqp: SqpConfig,
    ws: Workspace,
    qp: Qp,
    /// Time the plan in `ws.plan` was made, when there is one.
    plan_t_s: Option<f64>,
    /// The input applied at the previous step and when.
    last: Option<([f64; 2], f64)>,
    failures: u64,
    steps: u64,
    info: StepInfo,
    /// The integrated speed command `V ← V + a_0 Δt` (as the KFC's), when running.
    v_cmd_mps: Option<f64>,
}

impl fmt::Debug for Nmpc {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Nmpc")
            .field("params", &self.params)
            .field("settings", &self.settings)
            .field("failures", &self.failures)
            .field("steps", &self.steps)
            .field("info", &self.info)
            .finish_non_exhaustive()
    }
}

impl Nmpc {
    /// A controller for the vehicle `params` with tuning `settings`: allocates every buffer and
    /// poses the QP to clarabel once (its equilibration is computed from a straight run at
    /// 5 m/s).
    ///
    /// # Errors
    /// [`NewError`] for invalid settings or parameters, or a clarabel setup error.
    pub fn new(params: Params, settings: Settings) -> Result<Self, NewError> {
        params.validate()?;
        settings.validate()?;
        let limits = Limits::new(&params, &settings);
        let n = settings.horizon;
        let mut ws = Workspace::new(n);
        // A representative linearization for clarabel's scaling: straight along x at 5 m/s.
        let v0 = 5.0;
        let x0 = State { v_mps: v0, ..State::default() };
        sqp::linearize(&params, &x0, &mut ws, settings.dt_s);
        for (i, r) in ws.xref.iter_mut().enumerate() {
            *r = [v0 * settings.dt_s * i as f64, 0.0, 0.0, v0];
        }
        let first = FirstRate { u_applied: [0.0; 2], delta0: [2.0 * limits.u_max[0], 2.0 * limits.u_max[1]] };
        let sqp = SqpConfig::new(&params, &settings, &limits);
        sqp.grip.fill(&mut ws, sqp.u_max, first.u0_box(sqp.u_max), sqp.delta, sqp.dt_s);
        let qp = Qp::new(&settings, &limits, &ws, first)?;
        Ok(Self {
            params,
            settings,
            limits,
            sqp,
            ws,
            qp,
            plan_t_s: None,
            last: None,
            failures: 0,
            steps: 0,
            info: StepInfo::default(),
            v_cmd_mps: None,
        })
    }

    /// The tuning in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The vehicle parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Steps whose QP failed since the last [`Controller::reset`].
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// Steps since the last [`Controller::reset`].
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Details of the last step (SQP and QP iterations, QP status, step size).
    pub fn info(&self) -> &StepInfo {
        &self.info
    }

    /// The current plan: inputs `[a, δ]` at `t + j dt`, `j = 0..N`, as made by the last step.
    pub fn plan(&self) -> &[[f64; 2]] {
        &self.ws.plan
    }

    /// The predicted states `X̄_i`, `i = 0..=N`, of the last linearization.
    pub fn predicted(&self) -> &[State] {
        &self.ws.xbar
    }

    /// The reference of the last step, `X_ref,i = [x, y, θ, v]` at `t + i dt`, `i = 0..=N`, its
    /// heading unwrapped to the measured θ (what the QP tracked; for exporting the OCP).
    pub fn reference(&self) -> &[[f64; 4]] {
        &self.ws.xref
    }

    /// Sample the reference along the horizon into `ws.xref` / `ws.uref`, heading unwrapped.
    fn sample_reference(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<(), StepError> {
        let dt = self.settings.dt_s;
        let l = self.params.wheelbase_m();
        let mut prev = state.theta_rad;
        for i in 0..=self.ws.n {
            let s = reference.sample(t_s + dt * i as f64);
            let v = s.speed_mps();
            let h = if v > HEADING_MIN_SPEED_MPS { s.heading_rad() } else { prev };
            let theta = prev + kfc_bicycle::geometry::wrap_pi(h - prev);
            let r = [s.x_m, s.y_m, theta, v];
            let u = [s.tangential_accel_mps2(), s.steering_rad(l)];
            if !(r.iter().all(|x| x.is_finite()) && u.iter().all(|x| x.is_finite())) {
                return Err(StepError::NonFiniteReference);
            }
            self.ws.xref[i] = r;
            self.ws.uref[i] = u;
            prev = theta;
        }
        Ok(())
    }
}

/// The plan's first input `raw` applied: projected on the first stage's box (the bounds
/// `±u_max`, the grip guard's `±bound`, the rate band around the input applied last:
/// [`FirstRate::u0_box_within`]); a non-finite one replaced by the last input. With which
/// components sit at a side of the box.
fn project_first(raw: [f64; 2], u_max: [f64; 2], first: &FirstRate, bound: [f64; 2]) -> ([f64; 2], [bool; 2]) {
    let u0_box = first.u0_box_within(u_max, bound);
    let mut u = [0.0; 2];
    let mut sat = [false; 2];
    for c in 0..2 {
        let (lo, hi) = u0_box[c];
        let v = raw[c].clamp(lo, hi);
        u[c] = if v.is_finite() { v } else { first.u_applied[c].clamp(-u_max[c], u_max[c]) };
        sat[c] = u[c] <= lo + ACTIVE_TOL || u[c] >= hi - ACTIVE_TOL;
    }
    (u, sat)
}

impl Controller for Nmpc {
    fn name(&self) -> &'static str {
        "nmpc"
    }

    fn reset(&mut self, _t_s: f64, _state: &State) {
        self.plan_t_s = None;
        self.last = None;
        self.failures = 0;
        self.steps = 0;
        self.info = StepInfo::default();
        self.v_cmd_mps = None;
    }

    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        if !t_s.is_finite() {
            return Err(StepError::NonFiniteTime);
        }
        if !state.is_finite() {
            return Err(StepError::NonFiniteState);
        }
        self.sample_reference(t_s, state, reference)?;
        let st = &self.settings;
        let (dt, n) = (st.dt_s, self.ws.n);
        let u_max = self.limits.u_max;
        // Linearization point: the shifted plan, else the reference's own inputs.
        let horizon_s = dt * n as f64;
        match self.plan_t_s {
            Some(tp) if t_s >= tp && t_s - tp < horizon_s => sqp::shift_plan(&mut self.ws, t_s - tp, dt),
            _ => {
                for (ub, ur) in self.ws.ubar.iter_mut().zip(&self.ws.uref) {
                    *ub = [ur[0].clamp(-u_max[0], u_max[0]), ur[1].clamp(-u_max[1], u_max[1])];
                }
            }
        }
        // Rate limits from the input applied last, over the time since then.
        let (u_applied, delta0) = match self.last {
            Some((u, tl)) => {
                let el = (t_s - tl).clamp(0.0, dt);
                (u, [self.limits.rate[0] * el, self.limits.rate[1] * el])
            }
            None => ([0.0; 2], [2.0 * u_max[0], 2.0 * u_max[1]]),
        };
        let first = FirstRate { u_applied, delta0 };
        let out = sqp::run(&self.params, state, &mut self.ws, &mut self.qp, first, &self.sqp);
        let failed = !out.status.is_ok();
        if failed {
            self.failures += 1;
        }
        self.steps += 1;
        self.ws.plan.copy_from_slice(&self.ws.ubar);
        self.plan_t_s = Some(t_s);
        let (u, sat) = project_first(self.ws.ubar[0], u_max, &first, self.ws.bound[0]);
        // The speed set point integrates the planned acceleration over the time since the last
        // step (SPEC 5: "the integrated v + a dt"), starting from the measured speed: a car whose
        // low-level speed loop lags then still gets a set point that runs ahead of it. Ours: the
        // integrator is held within `speed_lead_max_mps` of the measured speed (anti-windup: in
        // a slide the measured forward speed falls and the plan asks to catch up).
        let dt_cmd = match self.last {
            Some((_, t_last)) if t_s > t_last => (t_s - t_last).min(0.1),
            _ => st.control_period_s,
        };
        let mut v_prev = self.v_cmd_mps.unwrap_or(state.v_mps);
        let lead = st.speed_lead_max_mps;
        if lead > 0.0 {
            v_prev = v_prev.clamp(state.v_mps - lead, state.v_mps + lead);
        }
        self.last = Some((u, t_s));
        let v_int = v_prev + u[0] * dt_cmd;
        let tau = if u[0] > 0.0 { st.speed_lead_up_s } else { st.speed_lead_down_s };
        let v_raw = v_int + tau * u[0];
        let speed = v_raw.clamp(self.params.speed_min_mps, self.params.speed_max_mps);
        self.v_cmd_mps = Some(v_int.clamp(self.params.speed_min_mps, self.params.speed_max_mps));
        self.info = StepInfo {
            sqp_iterations: out.iterations,
            qp_iterations: out.qp_iterations,
            full_qp_solves: out.full_qp_solves,
            qp_status: out.status,
            step_norm: out.step_norm,
            converged: out.converged,
            failed,
        };
        Ok(Output {
            command: Command { speed_mps: speed, steer_rad: u[1], accel_mps2: u[0], mode: DriveMode::Drive },
            status: Status {
                speed_saturated: sat[0] || speed != v_raw,
                steer_saturated: sat[1],
                threshold_active: false,
                solver_failed: failed,
                fallback_active: false,
                iterations: out.iterations,
                qp_iterations: out.qp_iterations,
            },
        })
    }
}
