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

/// A step of a plant out of range: a time step or a count of them that is not a physical one,
/// or a state that is not finite.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlantStepError {
    /// `dt_s` outside (0, 1] s.
    #[error("plant step dt_s = {0:?} is out of range: (0, 1] s (the integration step of the physics)")]
    Step(f64),
    /// `substeps` outside 1..=100000.
    #[error("plant substeps = {0} is out of range: 1 to 100000 steps per call")]
    Substeps(u64),
    /// A state with a NaN or infinite value.
    #[error("plant state must be finite, got {0:?}")]
    State(State),
}

/// [`SimPlant::advance`] `substeps` times by `dt_s` after checking both: the entry point for
/// callers outside the runner (the Python `Plant`).
///
/// # Errors
/// [`PlantStepError`] naming the bad value; nothing is advanced then.
pub fn advance_checked(
    plant: &mut dyn SimPlant,
    command: &Command,
    dt_s: f64,
    substeps: u64,
) -> Result<(), PlantStepError> {
    if !(dt_s > 0.0 && dt_s <= 1.0) {
        return Err(PlantStepError::Step(dt_s));
    }
    if !(1..=100_000).contains(&substeps) {
        return Err(PlantStepError::Substeps(substeps));
    }
    for _ in 0..substeps {
        plant.advance(command, dt_s);
    }
    Ok(())
}

/// [`SimPlant::reset`] after checking that `state` is finite.
///
/// # Errors
/// [`PlantStepError::State`]; the plant is left as it was.
pub fn reset_checked(plant: &mut dyn SimPlant, state: &State) -> Result<(), PlantStepError> {
    if !state.is_finite() {
        return Err(PlantStepError::State(*state));
    }
    plant.reset(state);
    Ok(())
}
