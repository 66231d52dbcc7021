//! The NMPC as a [`Controller`].

use core::fmt;

use kfc_bicycle::{Input, Params, Reference, State, model};
use kfc_core::{Command, Controller, DriveMode, GovernorGrip, Output, SpeedGovernor, Status, StepError};

use crate::problem::{Limits, Settings};
use crate::qp::{FirstRate, Qp};
use crate::sqp::SqpConfig;
use crate::workspace::Workspace;
use crate::{NewError, StepInfo, sqp};

/// Tolerance for reporting a constraint as active (saturated), in input units.
const ACTIVE_TOL: f64 = 1e-6;

/// Speed below which a reference sample's heading is taken from its neighbour, m/s.
const HEADING_MIN_SPEED_MPS: f64 = 1e-3;

/// Time governor: most the clock runs faster than the reference's while it catches up (20 %).
const CATCH_UP_RATE_MAX: f64 = 0.2;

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
    /// Time governor: its preview, and the governed clock (reference time, rate, step time).
    governor: SpeedGovernor,
    clock: Option<GovernedClock>,
    /// The steering command of the last step (the plan's `δ_0` with the understeer term), rad.
    steer_cmd_rad: Option<f64>,
}

/// The time governor's clock at a step.
#[derive(Clone, Copy, Debug)]
struct Governed {
    /// The reference time the QP tracks from, s.
    tau_s: f64,
    /// Most the clock's rate may be: above 1 while it is behind.
    catch_up: f64,
    /// The speed governor's cap at `tau_s`, m/s.
    cap_mps: f64,
}

/// The time governor's clock: the reference time `tau_s` the QP tracked from at step time
/// `t_s`, advancing at `rate` times the step's time.
#[derive(Clone, Copy, Debug)]
struct GovernedClock {
    tau_s: f64,
    t_s: f64,
    rate: f64,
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
            governor: SpeedGovernor::default(),
            clock: None,
            steer_cmd_rad: None,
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

    /// The time governor's clock at step time `t_s` (crate README, "Beyond SPEC 5"): the
    /// reference time `τ` the QP tracks from, the catch-up factor `c = 1 + min(k lag, 0.2)`
    /// (`lag = t_s − τ`) and the speed governor's cap at `τ`. The clock advances over the time
    /// since the last step at the rate it had, never past `t_s`. `None` without the governor.
    fn governed_clock(&mut self, t_s: f64, reference: &mut dyn Reference) -> Result<Option<Governed>, StepError> {
        if !self.settings.time_governor {
            return Ok(None);
        }
        let tau = match self.clock {
            Some(c) if t_s >= c.t_s => (c.tau_s + c.rate * (t_s - c.t_s).min(self.settings.dt_s)).min(t_s),
            _ => t_s,
        };
        let foot = reference.sample(tau);
        // One share at every speed: the NMPC's margin was measured so (crate README, "Time
        // governor"), not with `kfc-path`'s reserve for the steering's error, nor its braking
        // up to the neutral-steer bound.
        let mut grip = GovernorGrip {
            combined: self.settings.governor_combined_grip,
            steer_error_rad: 0.0,
            neutral_brake_mps2: 0.0,
            ..GovernorGrip::default()
        };
        // The preview reaches at least the distance the car needs to slow down from the
        // fastest catch-up speed `(1 + 0.2) v` at the governor's braking rate, so a bend the
        // clock runs into while catching up is always in sight.
        let v = foot.speed_mps();
        let fastest = (1.0 + CATCH_UP_RATE_MAX) * v;
        grip.preview_m = grip.preview_m.max(fastest * fastest / (2.0 * grip.brake * self.params.grip_mps2()));
        let cap_mps = self.governor.cap_mps(reference, &foot, &grip, &self.params)?;
        let catch_up = 1.0 + (self.settings.governor_catch_up_per_s * (t_s - tau)).min(CATCH_UP_RATE_MAX);
        Ok(Some(Governed { tau_s: tau, catch_up, cap_mps }))
    }

    /// Sample the reference along the horizon into `ws.xref` / `ws.uref`, heading unwrapped:
    /// at `t_s + i dt` without the time governor; with it, retimed from the clock's `τ`:
    /// `τ_{i+1} = τ_i + r_i dt` with `r_i = min(c, cap_i / v_i)`, `cap_i` the speed governor's
    /// envelope at `τ_i` (its cap at `τ_0`), `v_i` the reference's speed there; the sample's
    /// speed times `r_i`, its acceleration times `r_i²`. Returns the first stage's rate `r_0`
    /// (1 without the governor).
    fn sample_reference(
        &mut self,
        t_s: f64,
        governed: Option<Governed>,
        state: &State,
        reference: &mut dyn Reference,
    ) -> Result<f64, StepError> {
        let dt = self.settings.dt_s;
        let l = self.params.wheelbase_m();
        let mut prev = state.theta_rad;
        let mut tau = governed.map_or(t_s, |g| g.tau_s) + self.settings.delay_s;
        let mut rate0 = 1.0;
        let mut v_gov = 0.0;
        for i in 0..=self.ws.n {
            let s = reference.sample(tau);
            let v = s.speed_mps();
            let rate = match governed {
                Some(g) => {
                    let cap = if i == 0 {
                        g.cap_mps
                    } else {
                        // No faster than the car can speed up from the stage before.
                        let envelope = self.governor.envelope_mps(tau).unwrap_or(g.cap_mps);
                        envelope.min(v_gov + self.params.accel_max_mps2 * dt)
                    };
                    if v > HEADING_MIN_SPEED_MPS { (cap / v).min(g.catch_up) } else { g.catch_up }
                }
                None => 1.0,
            };
            v_gov = rate * v;
            if i == 0 {
                rate0 = rate;
            }
            tau += rate * dt;
            let h = if v > HEADING_MIN_SPEED_MPS { s.heading_rad() } else { prev };
            let theta = prev + kfc_bicycle::geometry::wrap_pi(h - prev);
            let r = [s.x_m, s.y_m, theta, rate * v];
            let u = [rate * rate * s.tangential_accel_mps2(), s.steering_rad(l)];
            if !(r.iter().all(|x| x.is_finite()) && u.iter().all(|x| x.is_finite())) {
                return Err(StepError::NonFiniteReference);
            }
            self.ws.xref[i] = r;
            self.ws.uref[i] = u;
            prev = theta;
        }
        Ok(rate0)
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
        self.governor.reset();
        self.clock = None;
        self.steer_cmd_rad = None;
    }

    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        if !t_s.is_finite() {
            return Err(StepError::NonFiniteTime);
        }
        if !state.is_finite() {
            return Err(StepError::NonFiniteState);
        }
        let governed = self.governed_clock(t_s, reference)?;
        let rate = self.sample_reference(t_s, governed, state, reference)?;
        let t_ref = governed.map_or(t_s, |g| g.tau_s);
        if let Some(g) = governed {
            self.clock = Some(GovernedClock { tau_s: g.tau_s, t_s, rate });
        }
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
        // The steering the car needs beyond the plan's kinematic turn (ours, not SPEC 5's): its
        // understeer (`Params::understeer_steering_rad`, as `kfc-path`'s) at the kinematic
        // steering of the last step's plan (of the reference at the first step), fixed before
        // the QP so that the QP's rate band can hold the command itself.
        let kinematic = self.last.map_or(self.ws.uref[0][1], |(u, _)| u[1]);
        let understeer =
            self.params.understeer_steering_rad(kinematic, state.v_mps, st.understeer_radpmps2) - kinematic;
        // Rate limits from the input applied last, over the time since then; its steering as
        // the plan's kinematic steering now (the command less the understeer term), so that the
        // plan's first input plus the term stays within the servo's rate of the command.
        let (u_applied, delta0) = match self.last {
            Some((mut u, tl)) => {
                let el = (t_s - tl).clamp(0.0, dt);
                if let Some(cmd) = self.steer_cmd_rad {
                    u[1] = cmd - understeer;
                }
                (u, [self.limits.rate[0] * el, self.limits.rate[1] * el])
            }
            None => ([0.0; 2], [2.0 * u_max[0], 2.0 * u_max[1]]),
        };
        let first = FirstRate { u_applied, delta0 };
        // The state `delay_s` ahead under the input applied last: the QP plans from where the car
        // will be when its first input acts (as `kfc-path`'s predictor).
        let predicted = match self.last {
            Some((u, _)) => {
                let input = Input { a_mps2: u[0], delta_rad: u[1] };
                model::predict(&self.params, state, &input, self.settings.delay_s)
            }
            None => *state,
        };
        let state = &predicted;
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
        // The plan's kinematic turn plus the understeer term; the rate band of the plan's
        // first input already holds the command within the servo's rate of the last one, and
        // the clamp below only catches a step longer than the plan's (`dt_cmd` over `dt`).
        let mut steer_cmd = (u[1] + understeer).clamp(-u_max[1], u_max[1]);
        let mut steer_sat = sat[1];
        if let Some(prev) = self.steer_cmd_rad {
            let band = self.limits.rate[1] * dt_cmd;
            let limited = steer_cmd.clamp(prev - band, prev + band);
            // Within ACTIVE_TOL: the plan's band and the command's differ by rounding.
            steer_sat |= (limited - steer_cmd).abs() > ACTIVE_TOL;
            steer_cmd = limited;
        }
        self.steer_cmd_rad = Some(steer_cmd);
        self.info = StepInfo {
            sqp_iterations: out.iterations,
            qp_iterations: out.qp_iterations,
            full_qp_solves: out.full_qp_solves,
            qp_status: out.status,
            step_norm: out.step_norm,
            converged: out.converged,
            failed,
            governor_lag_s: t_s - t_ref,
            governor_rate: rate,
        };
        Ok(Output {
            command: Command { speed_mps: speed, steer_rad: steer_cmd, accel_mps2: u[0], mode: DriveMode::Drive },
            status: Status {
                speed_saturated: sat[0] || speed != v_raw,
                steer_saturated: steer_sat,
                threshold_active: false,
                solver_failed: failed,
                fallback_active: false,
                iterations: out.iterations,
                qp_iterations: out.qp_iterations,
            },
        })
    }
}
