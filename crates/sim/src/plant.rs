//! The simulated car behind the control loop.

use kfc_core::{Command, Params, State};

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

    /// The vehicle's limits as the controllers know them (the state monitor's plausibility
    /// bounds derive from them).
    fn vehicle(&self) -> Params;
}

/// A step of a plant out of range: a time step or a count of them that is not a physical one,
/// or a state or command that is not finite.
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
    /// A command with a NaN or infinite speed, steering angle or acceleration.
    #[error("plant command must be finite, got {0:?}")]
    Command(Command),
}

/// [`SimPlant::advance`] `substeps` times by `dt_s` after checking both and that the command is
/// finite: the entry point for callers outside the runner (the Python `Plant`).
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
    if !(command.speed_mps.is_finite() && command.steer_rad.is_finite() && command.accel_mps2.is_finite()) {
        return Err(PlantStepError::Command(*command));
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KinematicPlant;

    #[test]
    fn a_non_finite_command_is_refused_and_the_plant_left_as_it_was() {
        let mut plant = KinematicPlant::new(kfc_core::Params::default());
        reset_checked(&mut plant, &State { x_m: 1.0, y_m: 2.0, theta_rad: 0.3, v_mps: 1.5 }).unwrap();
        let before = plant.state();
        let drive = Command { speed_mps: 1.0, steer_rad: 0.1, accel_mps2: 0.0, mode: kfc_core::DriveMode::Drive };
        for bad in [
            Command { speed_mps: f64::NAN, ..drive },
            Command { steer_rad: f64::INFINITY, ..drive },
            Command { accel_mps2: f64::NAN, ..drive },
        ] {
            assert!(matches!(advance_checked(&mut plant, &bad, 0.01, 1), Err(PlantStepError::Command(_))), "{bad:?}");
        }
        for dt in [-0.01, 0.0, f64::NAN, 1e300] {
            assert!(matches!(advance_checked(&mut plant, &drive, dt, 1), Err(PlantStepError::Step(_))), "{dt}");
        }
        assert_eq!(plant.state(), before);
        advance_checked(&mut plant, &drive, 0.01, 10).unwrap();
        assert!(plant.state().is_finite() && plant.state() != before);
    }
}
