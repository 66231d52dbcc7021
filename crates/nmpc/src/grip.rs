//! The grip guard (ours, not the paper's): a speed-dependent steering bound that keeps the
//! kinematic plan within what the tyres hold.
//!
//! The kinematic model turns at `θ̇ = v tan δ / L` at any speed, so nothing in SPEC 5 stops a
//! plan from asking `v² tan δ / L` far beyond `μ g`. A real car then slides; the kinematic
//! NMPC sees the heading lag, steers further (which adds no force once the front tyres are
//! saturated) and, braking at once (which unloads the rear axle), spins. The guard bounds the
//! steering of each stage `j` by what the lateral budget allows at the stage's speed:
//!
//! ```text
//! B(a)        = max(grip_fraction · μ g − k_lt |a|, ½ grip_fraction · μ g)   (k_lt = grip_load_transfer)
//! δ_max(v, a) = atan(L B(a) / v²) + K_us B(a)                           (K_us = grip_understeer_rad_per_mps2)
//! |δ_j| ≤ δ_max(v̄_j, ā_j) − G_v (v_j − v̄_j) − G_a (a_j − ā_j),   G = −∂δ_max   (rows of the QP)
//! ```
//!
//! linearized around the SQP's `(X̄, ū)`: slowing down (`v_j < v̄_j`) or braking less buys
//! steering, so the QP can trade speed for the bend instead of running wide. `K_us B` is the
//! extra steering a car with understeer gradient `K_us` needs to reach `B` (its front slip angle
//! less its rear's). Stage 0 (the measured speed) is a box on `δ_0`; where `δ_max ≥ δ_max,vehicle`
//! (low speed) a stage's row is the vehicle's bound. The rows are hard but always feasible: each
//! bound is raised to what the plan braking as hard as the jerk limit allows and steering back
//! towards zero at the rate limit reaches, so a car already beyond them is brought back at the
//! limits instead of making the QP infeasible.

use kfc_bicycle::Params;

use crate::problem::Settings;
use crate::workspace::Workspace;

/// The lateral budget never falls below this share of `grip_fraction · μ g`.
const BUDGET_FLOOR: f64 = 0.5;

/// One stage's linearized steering bound `|δ_j| ≤ h − g_v (v_j − v̄_j) − g_a (a_j − ā_j)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct GripRow {
    /// `−∂δ_max/∂v` at the linearization, rad s/m.
    pub g_v: f64,
    /// `−∂δ_max/∂a` at the linearization, rad s²/m.
    pub g_a: f64,
    /// The bound at the linearization (raised to stay feasible), rad.
    pub h: f64,
}

/// The grip guard's tuning, from the vehicle and the [`Settings`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Grip {
    /// `grip_fraction · μ g`, m/s²; `None` when the guard is off.
    lateral_mps2: Option<f64>,
    load_transfer: f64,
    understeer: f64,
    wheelbase_m: f64,
    accel_max_mps2: f64,
}

impl Grip {
    pub(crate) fn new(params: &Params, settings: &Settings) -> Self {
        Self {
            lateral_mps2: (settings.grip_fraction > 0.0).then_some(settings.grip_fraction * params.grip_mps2()),
            load_transfer: settings.grip_load_transfer,
            understeer: settings.grip_understeer_rad_per_mps2,
            wheelbase_m: params.wheelbase_m(),
            accel_max_mps2: params.accel_max_mps2,
        }
    }

    /// The lateral budget `B(a)` and `dB/da`, m/s² and 1.
    fn budget(&self, lateral: f64, a_mps2: f64) -> (f64, f64) {
        let b = lateral - self.load_transfer * a_mps2.abs();
        if b <= lateral * BUDGET_FLOOR {
            (lateral * BUDGET_FLOOR, 0.0)
        } else {
            (b, -self.load_transfer * a_mps2.signum())
        }
    }

    /// `δ_max(v, a)` and its partial derivatives `(∂/∂v, ∂/∂a)`.
    fn steer_max(&self, lateral: f64, v_mps: f64, a_mps2: f64) -> (f64, f64, f64) {
        let (b, db) = self.budget(lateral, a_mps2);
        let v = v_mps.abs().max(1e-3);
        let x = self.wheelbase_m * b / (v * v);
        let s = 1.0 / (1.0 + x * x);
        let d = x.atan() + self.understeer * b;
        let dv = -2.0 * x / v * s;
        let da = (s * self.wheelbase_m / (v * v) + self.understeer) * db;
        (d, dv, da)
    }

    /// `ws.bound` (stage 0's steering box; the vehicle's bounds elsewhere) and `ws.grip`
    /// (the rows of stages `1..N`) from the linearization in `ws`, raised to what the rates
    /// `delta` (per stage) reach from the first stage's box `u0_box` (module doc).
    pub(crate) fn fill(
        &self,
        ws: &mut Workspace,
        u_max: [f64; 2],
        u0_box: [(f64, f64); 2],
        delta: [f64; 2],
        dt_s: f64,
    ) {
        ws.bound.fill(u_max);
        let Some(lateral) = self.lateral_mps2 else {
            ws.grip.fill(GripRow { g_v: 0.0, g_a: 0.0, h: u_max[1] });
            return;
        };
        // The witness: δ back towards zero at the rate limit, a down at the jerk limit.
        let steer0 = 0.0f64.clamp(u0_box[1].0, u0_box[1].1).abs();
        let (mut a_w, mut v_w) = (u0_box[0].0, ws.xbar[0].v_mps);
        for j in 0..ws.n {
            let steer_w = (steer0 - j as f64 * delta[1]).max(0.0);
            let (vb, ab) = (ws.xbar[j].v_mps, ws.ubar[j][0]);
            let (d, dv, da) = self.steer_max(lateral, vb, ab);
            ws.grip[j] = if d >= u_max[1] {
                GripRow { g_v: 0.0, g_a: 0.0, h: u_max[1] }
            } else {
                let (g_v, g_a) = (-dv, -da);
                let witness = steer_w + g_v * (v_w - vb) + g_a * (a_w - ab);
                GripRow { g_v, g_a, h: d.max(witness) }
            };
            if j == 0 {
                ws.bound[0][1] = ws.grip[0].h.max(steer0).min(u_max[1]);
            }
            v_w += a_w * dt_s;
            a_w = (a_w - delta[0]).max(-u_max[0]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults with the guard on at 0.9 of the grip.
    fn guarded() -> Settings {
        Settings { grip_fraction: 0.9, ..Settings::default() }
    }

    fn guard(settings: &Settings) -> (Params, Grip) {
        let p = Params::default();
        (p, Grip::new(&p, settings))
    }

    fn at_speed(n: usize, v: f64) -> Workspace {
        let mut ws = Workspace::new(n);
        for x in &mut ws.xbar {
            x.v_mps = v;
        }
        ws
    }

    #[test]
    fn the_steering_bound_holds_the_kinematic_lateral_acceleration_to_the_budget() {
        let s = Settings { grip_understeer_rad_per_mps2: 0.0, grip_load_transfer: 0.0, ..guarded() };
        let (p, g) = guard(&s);
        let lateral = s.grip_fraction * p.grip_mps2();
        for v in [3.0, 6.0, 10.0] {
            let (d, dv, _) = g.steer_max(lateral, v, 0.0);
            let a_y = v * v * d.tan() / p.wheelbase_m();
            assert!((a_y - lateral).abs() < 1e-9, "{v} m/s: {a_y}");
            let (d2, _, _) = g.steer_max(lateral, v + 1e-6, 0.0);
            assert!(((d2 - d) / 1e-6 - dv).abs() < 1e-5, "∂/∂v at {v} m/s");
        }
    }

    #[test]
    fn braking_leaves_less_steering_and_the_derivative_says_so() {
        let (p, g) = guard(&guarded());
        let lateral = guarded().grip_fraction * p.grip_mps2();
        let (d0, _, _) = g.steer_max(lateral, 6.0, 0.0);
        let (d, _, da) = g.steer_max(lateral, 6.0, -4.0);
        let (d2, _, _) = g.steer_max(lateral, 6.0, -4.0 + 1e-6);
        assert!(d < d0);
        assert!(((d2 - d) / 1e-6 - da).abs() < 1e-5 && da > 0.0);
    }

    #[test]
    fn rows_are_the_vehicles_bound_when_the_guard_is_off() {
        let (p, g) = guard(&Settings::paper());
        let mut ws = at_speed(5, 12.0);
        let u_max = [p.accel_max_mps2, p.steer_max_rad];
        g.fill(&mut ws, u_max, [(-1.0, 1.0), (-0.1, 0.1)], [5.0, 0.32], 0.1);
        assert!(ws.bound.iter().all(|b| *b == u_max));
        assert!(ws.grip.iter().all(|r| r.h == u_max[1] && r.g_v == 0.0 && r.g_a == 0.0));
    }

    #[test]
    fn a_bound_below_the_first_input_opens_at_the_rate_limit() {
        let (p, g) = guard(&guarded());
        let mut ws = at_speed(4, 10.0);
        let u_max = [p.accel_max_mps2, p.steer_max_rad];
        // The first steering input is held at 0.3-0.31 rad by its rate band: far beyond the
        // bound at 10 m/s; each later stage may come back by 0.1 rad, while the witness brakes at
        // the jerk limit (5 m/s² per stage), which costs budget by the load transfer.
        g.fill(&mut ws, u_max, [(0.0, 0.0), (0.3, 0.31)], [5.0, 0.1], 0.1);
        assert!((ws.bound[0][1] - 0.3).abs() < 1e-12, "{:?}", ws.bound[0]);
        let lateral = guarded().grip_fraction * p.grip_mps2();
        let (d, _, _) = g.steer_max(lateral, 10.0, 0.0);
        let witness = 0.2 + ws.grip[1].g_a * -5.0;
        assert!((ws.grip[1].h - witness).abs() < 1e-12, "{:?}", ws.grip);
        assert!((ws.grip[3].h - d).abs() < 1e-12, "{:?} against {d}", ws.grip[3]);
    }
}
