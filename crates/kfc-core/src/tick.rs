//! The one control tick shared by the simulator and the car.

use kfc_bicycle::Reference;

use kfc_bicycle::Params;

use crate::monitor::{MonitorSettings, MonitorSettingsError, StateFault, StateMonitor};
use crate::{Command, Controller, DriveMode, Measurement, Output, Plant, StepError, TransportError};

/// Settings of the tick: the staleness limit and the [`StateMonitor`]'s rules.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct TickSettings {
    /// No new state for this long (by the loop's clock) is stale and the car brakes, s (default
    /// 0.05).
    pub stale_after_s: f64,
    /// The monitor's bounds and clearing rule (defaults from the vehicle).
    pub monitor: MonitorSettings,
}

impl Default for TickSettings {
    fn default() -> Self {
        Self { stale_after_s: 0.05, monitor: MonitorSettings::default() }
    }
}

impl TickSettings {
    /// The state monitor for a vehicle with `params` and a loop of period `period_s`.
    ///
    /// # Errors
    /// [`MonitorSettingsError`] naming a setting out of range.
    pub fn monitor_for(&self, params: &Params, period_s: f64) -> Result<StateMonitor, MonitorSettingsError> {
        Ok(StateMonitor::new(self.monitor.limits(params, period_s, self.stale_after_s)?))
    }
}

/// Why a tick commanded brake instead of the controller's output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BrakeReason {
    /// The state monitor refused the state (or the transport had none).
    State(StateFault),
    /// The controller could not produce a safe command.
    Controller(StepError),
}

impl BrakeReason {
    /// The state fault, if that is why.
    pub fn state_fault(&self) -> Option<StateFault> {
        match self {
            Self::State(f) => Some(*f),
            Self::Controller(_) => None,
        }
    }
}

impl core::fmt::Display for BrakeReason {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::State(fault) => fault.fmt(f),
            Self::Controller(e) => write!(f, "controller error: {e}"),
        }
    }
}

/// What one tick did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutcome {
    /// The command sent (the controller's, or brake).
    pub output: Output,
    /// The state that was read, good or not (`None`: the transport had none).
    pub measurement: Option<Measurement>,
    /// The monitor accepted `measurement` and the controller was stepped on it.
    pub accepted: bool,
    /// Set when the tick braked instead of following the controller.
    pub brake: Option<BrakeReason>,
    /// The state cleared a fault on this tick (the tick still braked): re-sync the reference to
    /// the car and reset the controller before the next tick.
    pub resumed: bool,
    /// The catch-up cap after a resume lowered the speed command.
    pub speed_capped: bool,
    /// The command could not be written.
    pub write_error: Option<TransportError>,
}

/// One tick: read the newest state, let the [`StateMonitor`] judge it, step the controller at
/// reference time `t_ref_s`, write the command. On a refused state (stale, missing, non-finite,
/// implausible, two sources, a paused loop) or a controller error, it writes a brake command
/// (keeping the last steering angle it was given in `last_steer_rad`) and says why. For a while
/// after a resume the speed command is capped at the reference's speed plus the monitor's
/// catch-up margin.
///
/// # Panics
/// Never.
pub fn tick<C, P>(
    controller: &mut C,
    plant: &mut P,
    reference: &mut dyn Reference,
    monitor: &mut StateMonitor,
    now_s: f64,
    t_ref_s: f64,
    last_steer_rad: f64,
) -> TickOutcome
where
    C: Controller + ?Sized,
    P: Plant + ?Sized,
{
    let brake = |reason| (Output { command: Command::brake(last_steer_rad), ..Output::default() }, Some(reason));
    let judged = monitor.judge(plant.read_state(), now_s);
    let mut speed_capped = false;
    let (output, reason) = match judged.verdict {
        Err(fault) => brake(BrakeReason::State(fault)),
        Ok(m) => match controller.step(t_ref_s, &m.state, reference) {
            Ok(mut out) => {
                if out.command.mode == DriveMode::Drive && monitor.catch_up_active(now_s) {
                    let cap = reference.sample(t_ref_s).speed_mps() + monitor.limits().catch_up_mps;
                    if cap.is_finite() && out.command.speed_mps > cap {
                        out.command.speed_mps = cap.max(0.0);
                        speed_capped = true;
                    }
                }
                (out, None)
            }
            Err(e) => brake(BrakeReason::Controller(e)),
        },
    };
    let write_error = plant.write_command(&output.command).err();
    TickOutcome {
        output,
        measurement: judged.read,
        accepted: judged.verdict.is_ok(),
        brake: reason,
        resumed: judged.resumed,
        speed_capped,
        write_error,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FlatSample, Kfc, Settings, State};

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

    fn monitor() -> StateMonitor {
        TickSettings::default().monitor_for(&Params::default(), 0.01).unwrap()
    }

    fn outcome(read: Result<Measurement, TransportError>, now_s: f64) -> (TickOutcome, Option<Command>) {
        let mut kfc = Kfc::new(Params::default(), Settings::default()).unwrap();
        let mut link = Link { read, written: None };
        let o = tick(&mut kfc, &mut link, &mut Line, &mut monitor(), now_s, now_s, 0.1);
        (o, link.written)
    }

    fn fresh(state: State, stamp_s: f64) -> Result<Measurement, TransportError> {
        Ok(Measurement { state, stamp_s, seq: 1 })
    }

    #[test]
    fn fresh_state_drives_and_writes_the_controllers_command() {
        let (o, written) = outcome(fresh(State { v_mps: 1.0, ..State::default() }, 1.0), 1.0);
        assert_eq!(o.brake, None);
        assert!(o.accepted);
        assert_eq!(written.unwrap().mode, DriveMode::Drive);
    }

    #[test]
    fn stale_missing_or_non_finite_state_brakes_and_says_why() {
        let (o, w) = outcome(fresh(State::default(), 0.0), 0.051);
        assert_eq!(o.brake, Some(BrakeReason::State(StateFault::Stale)));
        assert!(!o.accepted);
        assert_eq!(w.unwrap().mode, DriveMode::Brake);
        assert_eq!(w.unwrap().steer_rad, 0.1, "brake keeps the last steering");
        let stamp_nan = outcome(fresh(State::default(), f64::NAN), 0.0).0.brake;
        assert_eq!(stamp_nan, Some(BrakeReason::State(StateFault::NonFinite)));
        let gone = outcome(Err(TransportError::Disconnected), 0.0).0.brake;
        assert_eq!(gone, Some(BrakeReason::State(StateFault::Disconnected)));
        let nan = State { y_m: f64::NAN, ..State::default() };
        assert_eq!(outcome(fresh(nan, 0.0), 0.0).0.brake, Some(BrakeReason::State(StateFault::NonFinite)));
    }

    #[test]
    fn after_a_resume_the_speed_command_is_capped_at_the_reference_plus_the_margin() {
        /// A controller far behind a reference at 1 m/s: it asks for 3 m/s.
        struct Hurry;
        impl Controller for Hurry {
            fn name(&self) -> &'static str {
                "hurry"
            }
            fn reset(&mut self, _: f64, _: &State) {}
            fn step(&mut self, _: f64, _: &State, _: &mut dyn Reference) -> Result<Output, StepError> {
                Ok(Output {
                    command: Command { speed_mps: 3.0, mode: DriveMode::Drive, ..Command::brake(0.0) },
                    ..Output::default()
                })
            }
        }
        let mut m = monitor();
        let run = |m: &mut StateMonitor, seq: u64, now: f64| {
            let state = State { x_m: now, v_mps: 1.0, ..State::default() };
            let mut link = Link { read: Ok(Measurement { state, stamp_s: now, seq }), written: None };
            tick(&mut Hurry, &mut link, &mut Line, m, now, now, 0.0)
        };
        let free = run(&mut m, 1, 0.0);
        assert_eq!(free.output.command.speed_mps, 3.0, "no cap at the first state");
        let paused = run(&mut m, 2, 0.5);
        assert_eq!(paused.brake, Some(BrakeReason::State(StateFault::LoopPaused)));
        let mut resumed = false;
        for k in 0..3 {
            resumed |= run(&mut m, 3 + k, 0.51 + 0.01 * k as f64).resumed;
        }
        assert!(resumed);
        let capped = run(&mut m, 6, 0.54);
        assert!(capped.speed_capped && (capped.output.command.speed_mps - 1.5).abs() < 1e-12, "{capped:?}");
        assert!(!run(&mut m, 7, 2.6).speed_capped, "the cap ends after catch_up_s");
    }
}
