//! F1tenth conventions: the gym's vehicle parameter dict and the centre-of-gravity state, turned
//! into this project's vehicle and the rear-axle state the controllers track (the equations are
//! the core's: `kfc_sim::f1tenth` and `kfc_sim::rear_axle_state`).

use kfc_sim::{DynamicParams, F1tenthParams};
use pyo3::prelude::*;

use crate::convert;
use crate::error::Error;

/// The project's vehicle (a dict of the dynamic car's `DynamicParams`: the `vehicle` section of
/// a `config`) from the F1tenth gym's parameter dict (`mu`, `C_Sf`, `C_Sr`, `lf`, `lr`, `h`,
/// `m`, `I`, `s_min`, `s_max`, `sv_min`, `sv_max`, `v_switch`, `a_max`, `v_min`, `v_max`,
/// `width`, `length`; every key required). Use it as `config={"vehicle": v}` for
/// `kfc.controller`, `kfc.Plant`, `kfc.run` and `kfc.reference`, or `kfc.Params.from_vehicle(v)`
/// for `kfc.Kfc`. The controllers' speed cap is its `v_max`. Raises `kfc.SettingsError` naming a
/// missing, unknown or out-of-range key.
#[pyfunction]
pub fn vehicle_from_f1tenth<'py>(py: Python<'py>, params: &Bound<'py, PyAny>) -> Result<Bound<'py, PyAny>, Error> {
    let gym: F1tenthParams = convert::from_py_value("params", params)?;
    convert::to_py(py, &gym.to_dynamic()?)
}

/// The rear-axle state `(x_m, y_m, theta_rad, v_mps)` the controllers track, from the centre of
/// gravity's `x_m`, `y_m` (m), yaw `yaw_rad` (rad), speed `v_mps` (m/s, along the velocity) and
/// side slip `beta_rad` (rad, 0 when not known): `x = x_cg − lr cos ψ`, `y = y_cg − lr sin ψ`,
/// `θ = ψ`, `v = v_cg cos β`. `lr_m`: CG to rear axle, m (default: the F1tenth car's 0.17145).
#[pyfunction]
#[pyo3(signature = (x_m, y_m, yaw_rad, v_mps, beta_rad = 0.0, lr_m = None))]
pub fn rear_axle_state(
    x_m: f64,
    y_m: f64,
    yaw_rad: f64,
    v_mps: f64,
    beta_rad: f64,
    lr_m: Option<f64>,
) -> (f64, f64, f64, f64) {
    let lr_m = lr_m.unwrap_or(DynamicParams::default().lr_m);
    let s = kfc_sim::rear_axle_state(x_m, y_m, yaw_rad, v_mps, beta_rad, lr_m);
    (s.x_m, s.y_m, s.theta_rad, s.v_mps)
}

/// The rear-axle state of `agent` in an F1tenth gym observation dict (`poses_x`, `poses_y`,
/// `poses_theta`, `linear_vels_x`, `linear_vels_y`: the CG's pose and body-frame velocity, one
/// value per agent), by [`kfc_sim::rear_axle_state_from_body_velocity`].
///
/// # Errors
/// [`Error::Settings`] naming a missing key, an agent out of range or a value that is no number.
pub fn gym_state(obs: &Bound<'_, PyAny>, agent: usize, lr_m: f64) -> Result<kfc_core::State, Error> {
    let get = |key: &str| -> Result<f64, Error> {
        let column = obs
            .get_item(key)
            .map_err(|_| Error::Settings(format!("observation: no `{key}` (an F1tenth gym observation dict)")))?;
        let value = column
            .get_item(agent)
            .map_err(|_| Error::Settings(format!("observation: `{key}` has no value for agent {agent}")))?;
        value.extract::<f64>().map_err(|_| Error::Settings(format!("observation: `{key}`[{agent}] is not a number")))
    };
    let (x, y, yaw, vx) = (get("poses_x")?, get("poses_y")?, get("poses_theta")?, get("linear_vels_x")?);
    let vy = get("linear_vels_y")?;
    Ok(kfc_sim::rear_axle_state_from_body_velocity(x, y, yaw, vx, vy, lr_m))
}
