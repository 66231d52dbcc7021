//! The perfect plant: the controllers' own kinematic bicycle.

use kfc_bicycle::{Input, Params, model};
use kfc_core::{Command, DriveMode, State};

use crate::SimPlant;

/// The kinematic bicycle of SPEC section 2 as a plant: the commanded speed and steering angle
/// (clipped to the vehicle limits) take effect at once, and the motion is integrated with RK4.
/// Model mismatch is zero, so tracking errors are the controller's own.
#[derive(Clone, Debug)]
pub struct KinematicPlant {
    params: Params,
    state: State,
    steer_rad: f64,
}

impl KinematicPlant {
    /// A plant with vehicle `params`, at the origin and at rest.
    pub fn new(params: Params) -> Self {
        Self { params, state: State::default(), steer_rad: 0.0 }
    }
}

impl SimPlant for KinematicPlant {
    fn name(&self) -> &'static str {
        "kinematic"
    }

    fn vehicle(&self) -> Params {
        self.params
    }

    fn reset(&mut self, state: &State) {
        self.state = *state;
        self.steer_rad = 0.0;
    }

    fn advance(&mut self, command: &Command, dt_s: f64) {
        let p = &self.params;
        match command.mode {
            DriveMode::Drive => {
                self.state.v_mps = command.speed_mps.clamp(p.speed_min_mps, p.speed_max_mps);
            }
            DriveMode::Brake => self.state.v_mps = 0.0,
            DriveMode::Idle => {}
        }
        if command.steer_rad.is_finite() {
            self.steer_rad = command.steer_rad.clamp(-p.steer_max_rad, p.steer_max_rad);
        }
        let u = Input { a_mps2: 0.0, delta_rad: self.steer_rad };
        self.state = model::rk4_step(p, &self.state, &u, dt_s);
    }

    fn state(&self) -> State {
        self.state
    }

    fn steer_rad(&self) -> f64 {
        self.steer_rad
    }

    fn yaw_rate_radps(&self) -> f64 {
        self.state.v_mps * self.steer_rad.tan() / self.params.wheelbase_m()
    }
}
