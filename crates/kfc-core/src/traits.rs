//! The seams of the control loop: controller, plant and clock.
//!
//! The simulator and the car run the same [`tick`](crate::tick): read the newest state from a
//! [`Plant`], check its age, step a [`Controller`], write the command. Only the plant (a
//! simulated car, or shared memory to a hardware bridge) and the [`Clock`] (simulated or
//! monotonic) change.

use core::fmt;

use kfc_bicycle::{Reference, State};

use crate::{Command, Output, StepError};

/// A trajectory-tracking controller: the KFC, the NMPC, or a composite of both.
pub trait Controller {
    /// Short name for tables and logs (`"kfc"`, `"nmpc"`).
    fn name(&self) -> &'static str;

    /// Prepare for a run that starts at reference time `t_s` from `state`: clears integrators,
    /// plans and warm starts.
    fn reset(&mut self, t_s: f64, state: &State);

    /// One control step at reference time `t_s` from the measured `state`.
    ///
    /// # Errors
    /// [`StepError`] when no safe command exists (non-finite state, time or reference).
    ///
    /// # Panics
    /// Never.
    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError>;
}

impl<C: Controller + ?Sized> Controller for &mut C {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn reset(&mut self, t_s: f64, state: &State) {
        (**self).reset(t_s, state);
    }
    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        (**self).step(t_s, state, reference)
    }
}

/// A state estimate as it arrives from the car (or the simulator).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Measurement {
    /// Rear-axle state `[x, y, θ, v]`.
    pub state: State,
    /// When it was measured, on the loop's clock, s.
    pub stamp_s: f64,
    /// Sequence number from the source (gaps mean lost samples).
    pub seq: u64,
}

/// Why a plant could not deliver a state or take a command, classified so the loop can hold,
/// brake or abort without knowing the transport.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum TransportError {
    /// Nothing new arrived in time.
    Stale,
    /// The other side is gone.
    Disconnected,
    /// More than one source publishes states, or the source changed mid-run.
    MultipleSources,
    /// Anything else (resource exhausted, bad message).
    Other,
}

impl fmt::Display for TransportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Stale => "no fresh state",
            Self::Disconnected => "peer disconnected",
            Self::MultipleSources => "more than one state source",
            Self::Other => "transport error",
        })
    }
}

impl core::error::Error for TransportError {}

/// The car as the control loop sees it: a source of states and a sink of commands.
pub trait Plant {
    /// The newest state.
    ///
    /// # Errors
    /// A classified [`TransportError`].
    fn read_state(&mut self) -> Result<Measurement, TransportError>;

    /// Send a command.
    ///
    /// # Errors
    /// A classified [`TransportError`].
    fn write_command(&mut self, command: &Command) -> Result<(), TransportError>;
}

/// A clock that times a controller's step (the fallback's [`WallTime`](crate::WallTime)): the
/// host's monotonic clock on the car (`kfc_sim::clock::MonotonicClock`). The loops pace
/// themselves (the car's `Pacer`, the simulator's step count), not through this trait.
pub trait Clock {
    /// Now, s.
    fn now_s(&self) -> f64;
}
