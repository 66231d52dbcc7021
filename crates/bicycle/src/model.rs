//! The kinematic bicycle model (SPEC section 2) and its discretizations.
//!
//! Continuous model at the rear axle, wheelbase `L`:
//!
//! ```text
//! ẋ = v cos θ,   ẏ = v sin θ,   θ̇ = v tan δ / L,   v̇ = a
//! ```
//!
//! The forward-Euler step is the NMPC's prediction model; RK4 is the simulator's "perfect" plant.

use nalgebra::{Matrix4, Matrix4x2};
// Trig without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

use crate::{Input, Params, State};

/// Time derivative `Ẋ = f(X, u)` of the continuous model.
#[inline]
pub fn derivative(params: &Params, x: &State, u: &Input) -> State {
    let (s, c) = x.theta_rad.sin_cos();
    State {
        x_m: x.v_mps * c,
        y_m: x.v_mps * s,
        theta_rad: x.v_mps * u.delta_rad.tan() / params.wheelbase_m(),
        v_mps: u.a_mps2,
    }
}

#[inline]
fn axpy(x: &State, h: f64, d: &State) -> State {
    State {
        x_m: x.x_m + h * d.x_m,
        y_m: x.y_m + h * d.y_m,
        theta_rad: x.theta_rad + h * d.theta_rad,
        v_mps: x.v_mps + h * d.v_mps,
    }
}

/// One forward-Euler step of `dt_s` seconds: `X⁺ = X + f(X, u) dt`.
#[inline]
pub fn euler_step(params: &Params, x: &State, u: &Input, dt_s: f64) -> State {
    axpy(x, dt_s, &derivative(params, x, u))
}

/// One classic fourth-order Runge-Kutta step of `dt_s` seconds with the input held constant.
#[inline]
pub fn rk4_step(params: &Params, x: &State, u: &Input, dt_s: f64) -> State {
    let k1 = derivative(params, x, u);
    let k2 = derivative(params, &axpy(x, 0.5 * dt_s, &k1), u);
    let k3 = derivative(params, &axpy(x, 0.5 * dt_s, &k2), u);
    let k4 = derivative(params, &axpy(x, dt_s, &k3), u);
    let sum = State {
        x_m: k1.x_m + 2.0 * k2.x_m + 2.0 * k3.x_m + k4.x_m,
        y_m: k1.y_m + 2.0 * k2.y_m + 2.0 * k3.y_m + k4.y_m,
        theta_rad: k1.theta_rad + 2.0 * k2.theta_rad + 2.0 * k3.theta_rad + k4.theta_rad,
        v_mps: k1.v_mps + 2.0 * k2.v_mps + 2.0 * k3.v_mps + k4.v_mps,
    };
    axpy(x, dt_s / 6.0, &sum)
}

/// Longest RK4 step of [`predict`], s: a 30 ms delay in one step. Its error against three 10 ms
/// steps is below 1e-7 m at 12 m/s turning at 1 rad/s (order `V τ (ψ̇ τ)⁵ / 120`), and the three
/// steps' twelve `sin_cos` were a fifth of `kfc-path`'s step.
pub const PREDICT_STEP_MAX_S: f64 = 0.05;

/// The state `tau_s` ahead of `x` under the constant input `u` (RK4 in equal steps of at most
/// [`PREDICT_STEP_MAX_S`], at most 20 of them): a controller's prediction over the delay from
/// measurement to actuation. `x` itself for `tau_s ≤ 0`.
pub fn predict(params: &Params, x: &State, u: &Input, tau_s: f64) -> State {
    if tau_s.is_nan() || tau_s <= 0.0 {
        return *x;
    }
    let steps = (tau_s / PREDICT_STEP_MAX_S).ceil().clamp(1.0, 20.0);
    let h = tau_s / steps;
    let mut y = *x;
    for _ in 0..steps as usize {
        y = rk4_step(params, &y, u, h);
    }
    y
}

/// Jacobians `(∂X⁺/∂X, ∂X⁺/∂u)` of [`euler_step`] at `(x, u)`.
///
/// ```text
/// A = I + dt [[0, 0, −v sin θ, cos θ], [0, 0, v cos θ, sin θ], [0, 0, 0, tan δ / L], [0, 0, 0, 0]]
/// B = dt [[0, 0], [0, 0], [0, v / (L cos² δ)], [1, 0]]
/// ```
#[inline]
pub fn euler_jacobians(params: &Params, x: &State, u: &Input, dt_s: f64) -> (Matrix4<f64>, Matrix4x2<f64>) {
    let l = params.wheelbase_m();
    let (s, c) = x.theta_rad.sin_cos();
    let cd = u.delta_rad.cos();
    let mut a = Matrix4::identity();
    a[(0, 2)] = -x.v_mps * s * dt_s;
    a[(0, 3)] = c * dt_s;
    a[(1, 2)] = x.v_mps * c * dt_s;
    a[(1, 3)] = s * dt_s;
    a[(2, 3)] = u.delta_rad.tan() / l * dt_s;
    let mut b = Matrix4x2::zeros();
    b[(2, 1)] = x.v_mps / (l * cd * cd) * dt_s;
    b[(3, 0)] = dt_s;
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn state(v: [f64; 4]) -> State {
        State { x_m: v[0], y_m: v[1], theta_rad: v[2], v_mps: v[3] }
    }

    #[test]
    fn rk4_matches_the_exact_circle() {
        // Constant speed and steering: a circle of radius L / tan δ about the rear axle.
        let p = Params::default();
        let u = Input { a_mps2: 0.0, delta_rad: 0.3 };
        let mut x = state([0.0, 0.0, 0.0, 3.0]);
        let dt = 0.01;
        for _ in 0..100 {
            x = rk4_step(&p, &x, &u, dt);
        }
        let r = p.wheelbase_m() / 0.3f64.tan();
        let phi = 3.0 * 1.0 / r;
        assert!((x.x_m - r * phi.sin()).abs() < 1e-8);
        assert!((x.y_m - r * (1.0 - phi.cos())).abs() < 1e-8);
        assert!((x.theta_rad - phi).abs() < 1e-12);
    }

    proptest! {
        #[test]
        fn euler_jacobians_match_finite_differences(
            xs in prop::array::uniform4(-3.0f64..3.0),
            a in -5.0f64..5.0,
            d in -0.4f64..0.4,
            dt in 0.01f64..0.2,
        ) {
            let p = Params::default();
            let x = state(xs);
            let u = Input { a_mps2: a, delta_rad: d };
            let (ja, jb) = euler_jacobians(&p, &x, &u, dt);
            let h = 1e-6;
            for j in 0..4 {
                let mut xp = x.to_vector();
                let mut xm = x.to_vector();
                xp[j] += h;
                xm[j] -= h;
                let fp = euler_step(&p, &State::from_vector(&xp), &u, dt).to_vector();
                let fm = euler_step(&p, &State::from_vector(&xm), &u, dt).to_vector();
                let col = (fp - fm) / (2.0 * h);
                for i in 0..4 {
                    prop_assert!((col[i] - ja[(i, j)]).abs() < 1e-6, "A[{i},{j}]");
                }
            }
            for j in 0..2 {
                let mut up = u.to_vector();
                let mut um = u.to_vector();
                up[j] += h;
                um[j] -= h;
                let fp = euler_step(&p, &x, &Input::from_vector(&up), dt).to_vector();
                let fm = euler_step(&p, &x, &Input::from_vector(&um), dt).to_vector();
                let col = (fp - fm) / (2.0 * h);
                for i in 0..4 {
                    prop_assert!((col[i] - jb[(i, j)]).abs() < 1e-6, "B[{i},{j}]");
                }
            }
        }
    }
}
