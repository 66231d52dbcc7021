//! The one control tick shared by the simulator and the car.

use kfc_bicycle::Reference;

use crate::{Command, Controller, Measurement, Output, Plant, StepError, TransportError};

/// Settings of the tick.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct TickSettings {
    /// A state older than this is stale and the car brakes, s (default 0.05).
    pub stale_after_s: f64,
}

impl Default for TickSettings {
    fn default() -> Self {
        Self { stale_after_s: 0.05 }
    }
}

/// Why a tick commanded brake instead of the controller's output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BrakeReason {
    /// No state newer than `stale_after_s`.
    Stale,
    /// The state source is gone.
    Disconnected,
    /// Another transport error.
    Transport,
    /// The controller could not produce a safe command.
    Controller(StepError),
}

impl core::fmt::Display for BrakeReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Stale => f.write_str("stale state"),
            Self::Disconnected => f.write_str("state source disconnected"),
            Self::Transport => f.write_str("transport error"),
            Self::Controller(e) => write!(f, "controller error: {e}"),
        }
    }
}

/// What one tick did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutcome {
    /// The command sent (the controller's, or brake).
    pub output: Output,
    /// The state it acted on, if one was read.
    pub measurement: Option<Measurement>,
    /// Set when the tick braked instead of following the controller.
    pub brake: Option<BrakeReason>,
    /// The command could not be written.
    pub write_error: Option<TransportError>,
}

/// One tick: read the newest state, check it is fresh and finite, step the controller at
/// reference time `t_ref_s`, write the command. On a stale, missing or non-finite state, or a
/// controller error, it writes a brake command (keeping the last steering angle it was given in
/// `last_steer_rad`) and says why.
///
/// # Panics
/// Never.
pub fn tick<C, P>(
    controller: &mut C,
    plant: &mut P,
    reference: &mut dyn Reference,
    now_s: f64,
    t_ref_s: f64,
    last_steer_rad: f64,
    settings: &TickSettings,
) -> TickOutcome
where
    C: Controller + ?Sized,
    P: Plant + ?Sized,
{
    let brake = |reason| (Output { command: Command::brake(last_steer_rad), ..Output::default() }, Some(reason));
    let read = plant.read_state();
    let measurement = read.ok();
    let (output, reason) = match read {
        Err(TransportError::Stale) => brake(BrakeReason::Stale),
        Err(TransportError::Disconnected) => brake(BrakeReason::Disconnected),
        Err(_) => brake(BrakeReason::Transport),
        // A NaN age (NaN stamp) counts as stale too.
        Ok(m) if (now_s - m.stamp_s).is_nan() || now_s - m.stamp_s > settings.stale_after_s => {
            brake(BrakeReason::Stale)
        }
        Ok(m) => match controller.step(t_ref_s, &m.state, reference) {
            Ok(out) => (out, None),
            Err(e) => brake(BrakeReason::Controller(e)),
        },
    };
    let write_error = plant.write_command(&output.command).err();
    TickOutcome { output, measurement, brake: reason, write_error }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{DriveMode, FlatSample, Kfc, Params, Settings, State};

    struct Link {
        read: Result<Measurement, TransportError>,
        written: Option<Command>,
    }

    impl Plant for Link {
        fn read_state(&mut self) -> Result<Measurement, TransportError> {
            self.read
        }
        fn write_command(&mut self, command: &Command) -> Result<(), TransportError> {
            self.written = Some(*command);
            Ok(())
        }
    }

    struct Line;
    impl Reference for Line {
        fn sample(&mut self, t_s: f64) -> FlatSample {
            FlatSample { t_s, x_m: t_s, vx_mps: 1.0, ..FlatSample::default() }
        }
    }

    fn outcome(read: Result<Measurement, TransportError>, now_s: f64) -> (TickOutcome, Option<Command>) {
        let mut kfc = Kfc::new(Params::default(), Settings::default()).unwrap();
        let mut link = Link { read, written: None };
        let o = tick(&mut kfc, &mut link, &mut Line, now_s, now_s, 0.1, &TickSettings::default());
        (o, link.written)
    }

    fn fresh(state: State, stamp_s: f64) -> Result<Measurement, TransportError> {
        Ok(Measurement { state, stamp_s, seq: 1 })
    }

    #[test]
    fn fresh_state_drives_and_writes_the_controllers_command() {
        let (o, written) = outcome(fresh(State { v_mps: 1.0, ..State::default() }, 1.0), 1.0);
        assert_eq!(o.brake, None);
        assert_eq!(written.unwrap().mode, DriveMode::Drive);
    }

    #[test]
    fn stale_missing_or_non_finite_state_brakes_and_says_why() {
        let (o, w) = outcome(fresh(State::default(), 0.0), 0.051);
        assert_eq!(o.brake, Some(BrakeReason::Stale));
        assert_eq!(w.unwrap().mode, DriveMode::Brake);
        assert_eq!(w.unwrap().steer_rad, 0.1, "brake keeps the last steering");
        assert_eq!(outcome(fresh(State::default(), f64::NAN), 0.0).0.brake, Some(BrakeReason::Stale));
        assert_eq!(outcome(Err(TransportError::Disconnected), 0.0).0.brake, Some(BrakeReason::Disconnected));
        let nan = State { y_m: f64::NAN, ..State::default() };
        assert_eq!(outcome(fresh(nan, 0.0), 0.0).0.brake, Some(BrakeReason::Controller(StepError::NonFiniteState)));
    }
}
