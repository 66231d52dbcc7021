//! What a controller hands to the car, and the outcome of a step.

/// How the car should act on a command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
#[repr(u8)]
pub enum DriveMode {
    /// Track the commanded speed and steering angle.
    Drive = 0,
    /// Stop as fast as safely possible (the speed field is ignored), steering as commanded.
    Brake = 1,
    /// No command: the car coasts or holds, as its bridge decides.
    #[default]
    Idle = 2,
}

/// The car's set points: a speed and a steering angle, as a real car is commanded.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Command {
    /// Commanded forward speed of the rear axle, m/s.
    pub speed_mps: f64,
    /// Commanded steering angle, rad (positive turns left).
    pub steer_rad: f64,
    /// The acceleration the controller planned with, m/s² (informative; the speed is the set point).
    pub accel_mps2: f64,
    /// Drive, brake or idle.
    pub mode: DriveMode,
}

impl Command {
    /// A brake command that keeps the steering angle `steer_rad`.
    pub fn brake(steer_rad: f64) -> Self {
        Self { speed_mps: 0.0, steer_rad, accel_mps2: 0.0, mode: DriveMode::Brake }
    }

    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.speed_mps.is_finite() && self.steer_rad.is_finite() && self.accel_mps2.is_finite()
    }
}

/// How a control step went. None of these is an error: each still yields a safe command.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Status {
    /// The speed command was clipped to the speed range, or its rate to the acceleration limit.
    pub speed_saturated: bool,
    /// The steering command was clipped to the steering limit (or its rate limit).
    pub steer_saturated: bool,
    /// KFC: the speed was below `V_T`, which replaced it in the inverse of `A`.
    pub threshold_active: bool,
    /// NMPC: the QP failed or hit its limit; the shifted previous plan was applied.
    pub solver_failed: bool,
    /// Composite controllers: the fallback controller produced this command.
    pub fallback_active: bool,
    /// NMPC: SQP iterations done in this step.
    pub iterations: u16,
    /// NMPC: interior-point iterations of the QP solver in this step, summed over its QPs (the
    /// work [`ModelledTime`](crate::ModelledTime) turns into a deterministic step time).
    #[cfg_attr(feature = "serde", serde(default))]
    pub qp_iterations: u32,
}

/// A command with the status of the step that produced it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Output {
    /// The command to send.
    pub command: Command,
    /// How the step went.
    pub status: Status,
}
