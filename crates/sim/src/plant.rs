//! The simulated car behind the control loop.

use kfc_core::{Command, State};

/// A simulated car: physics plus the low-level loop that turns the commanded speed and steering
/// angle into actuator inputs, as on a real car.
pub trait SimPlant: Send {
    /// Short name (`"kinematic"`, `"dynamic"`).
    fn name(&self) -> &'static str;

    /// Put the car at the rear-axle `state` (position, heading, speed), wheels straight, moving
    /// straight ahead with no slip.
    fn reset(&mut self, state: &State);

    /// Advance the physics by `dt_s` with the actuators driven towards `command`.
    fn advance(&mut self, command: &Command, dt_s: f64);

    /// True rear-axle state `[x, y, θ, v]` (no measurement noise): what the kinematic model and
    /// the controllers track.
    fn state(&self) -> State;

    /// Actual steering angle, rad.
    fn steer_rad(&self) -> f64;

    /// Actual yaw rate, rad/s.
    fn yaw_rate_radps(&self) -> f64;
}
