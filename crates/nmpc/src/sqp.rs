//! Sequential quadratic programming over the Euler bicycle model (Gauss-Newton Hessian).
//!
//! Each iteration linearizes the dynamics around `(X̄, ū)`, where `ū` is the shifted previous
//! plan (or the current iterate) and `X̄` its Euler rollout from the measured `X_0`,
//!
//! ```text
//! X_{i+1} ≈ f(X̄_i, ū_i) + A_i (X_i − X̄_i) + B_i (u_i − ū_i),   (A_i, B_i) = euler_jacobians(X̄_i, ū_i)
//! ```
//!
//! solves the convex QP of [`qp`](crate::qp), and takes the full step `ū ← u`. The cost is
//! quadratic in `X`, so `Sᵀ Q S + R` is the Gauss-Newton Hessian (always positive semidefinite,
//! as clarabel needs). It stops after `sqp_iterations` (1 = real-time iteration) or once
//! `max |u − ū| ≤ sqp_step_tol`.

use kfc_bicycle::{Input, Params, State, model};

use crate::QpStatus;
use crate::grip::Grip;
use crate::problem::{Limits, Settings};
use crate::qp::{FirstRate, Qp};
use crate::workspace::Workspace;

/// What one SQP run needs besides the data: the model step, the stopping rule and the bounds.
#[derive(Clone, Copy, Debug)]
pub(crate) struct SqpConfig {
    /// Prediction step `dt`, s.
    pub dt_s: f64,
    /// Most iterations (1 = real-time iteration).
    pub max_iter: u16,
    /// Stop once `max |u − ū|` is at most this.
    pub step_tol: f64,
    /// `u_max = [accel_max, steer_max]`.
    pub u_max: [f64; 2],
    /// Change allowed between stages, `[jerk_max, steer_rate_max] dt`.
    pub delta: [f64; 2],
    /// The grip guard's per-stage bounds.
    pub grip: Grip,
}

impl SqpConfig {
    pub(crate) fn new(params: &Params, settings: &Settings, limits: &Limits) -> Self {
        Self {
            dt_s: settings.dt_s,
            max_iter: settings.sqp_iterations,
            step_tol: settings.sqp_step_tol,
            u_max: limits.u_max,
            delta: [limits.rate[0] * settings.dt_s, limits.rate[1] * settings.dt_s],
            grip: Grip::new(params, settings),
        }
    }
}

/// The previous plan `plan`, made at `elapsed_s` ago, shifted to now into `ws.ubar`: input `j`
/// is the plan at `j dt + elapsed` (linear between stages, the last stage held).
pub(crate) fn shift_plan(ws: &mut Workspace, elapsed_s: f64, dt_s: f64) {
    let n = ws.n;
    let off = elapsed_s / dt_s;
    for j in 0..n {
        let pos = j as f64 + off;
        let k = pos.floor();
        let alpha = pos - k;
        let k = k as usize;
        let (lo, hi) = (k.min(n - 1), (k + 1).min(n - 1));
        for c in 0..2 {
            ws.ubar[j][c] = (1.0 - alpha) * ws.plan[lo][c] + alpha * ws.plan[hi][c];
        }
    }
}

/// `X̄`: the Euler rollout of `ū` from `x0`, and the Jacobians along it.
pub(crate) fn linearize(params: &Params, x0: &State, ws: &mut Workspace, dt_s: f64) {
    ws.xbar[0] = *x0;
    for i in 0..ws.n {
        let u = Input { a_mps2: ws.ubar[i][0], delta_rad: ws.ubar[i][1] };
        let x = ws.xbar[i];
        let (a, b) = model::euler_jacobians(params, &x, &u, dt_s);
        ws.jac_a[i] = a;
        ws.jac_b[i] = b;
        ws.xbar[i + 1] = model::euler_step(params, &x, &u, dt_s);
    }
}

/// The outcome of [`run`].
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct SqpOutcome {
    pub iterations: u16,
    pub qp_iterations: u32,
    pub full_qp_solves: u16,
    pub status: QpStatus,
    pub step_norm: f64,
    pub converged: bool,
}

/// Run the SQP from the linearization point in `ws.ubar`; on success `ws.ubar` holds the new
/// plan; it stops after `max_iter` iterations or once the step is at most `step_tol`. On a QP
/// failure it stops and leaves `ws.ubar` at the last accepted iterate (the shifted plan when
/// the first QP fails). Each iteration sets the stages' bounds `ws.bound` from its
/// linearization ([`Grip::fill`]).
pub(crate) fn run(
    params: &Params,
    x0: &State,
    ws: &mut Workspace,
    qp: &mut Qp,
    first: FirstRate,
    cfg: &SqpConfig,
) -> SqpOutcome {
    let mut out = SqpOutcome::default();
    let u0_box = first.u0_box(cfg.u_max);
    for _ in 0..cfg.max_iter {
        out.iterations += 1;
        linearize(params, x0, ws, cfg.dt_s);
        cfg.grip.fill(ws, cfg.u_max, u0_box, cfg.delta, cfg.dt_s);
        if let Err(s) = qp.load(ws, first) {
            out.status = s;
            return out;
        }
        let qo = qp.solve(ws);
        out.qp_iterations += qo.iterations;
        out.full_qp_solves += u16::from(qo.full);
        let status = qo.status;
        out.status = status;
        if !status.is_ok() {
            return out;
        }
        let mut step = 0.0f64;
        for j in 0..ws.n {
            for c in 0..2 {
                let u = ws.usol[2 * j + c];
                step = step.max((u - ws.ubar[j][c]).abs());
                ws.ubar[j][c] = u;
            }
        }
        out.step_norm = step;
        if step <= cfg.step_tol {
            out.converged = true;
            break;
        }
    }
    out
}
