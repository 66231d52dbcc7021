//! A controller with a safety net: a primary (the NMPC) that hands over to a fallback (a
//! flatness controller) in the same tick when it fails or overruns its time budget.

use kfc_bicycle::{Reference, State};

use crate::{Clock, Controller, Output, SettingsError, StepError};

/// Settings of [`Fallback`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct FallbackSettings {
    /// Longest the primary may take for a step before its command is discarded, s (default
    /// 0.005: half a 100 Hz period, so the fallback's command still goes out in time).
    pub budget_s: f64,
    /// Consecutive good primary steps (solved, in budget) before it takes over again (default 1).
    pub recover_steps: u32,
}

impl Default for FallbackSettings {
    fn default() -> Self {
        Self { budget_s: 0.005, recover_steps: 1 }
    }
}

impl FallbackSettings {
    /// Check every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`SettingsError::NotPositive`] naming the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if !(self.budget_s.is_finite() && self.budget_s > 0.0) {
            return Err(SettingsError::NotPositive("budget_s"));
        }
        if self.recover_steps == 0 {
            return Err(SettingsError::NotPositive("recover_steps"));
        }
        Ok(())
    }
}

/// `primary` with `fallback` as a safety net, timed by `clock`.
///
/// Each step runs the fallback (cheap, and so it stays warm: its integrators follow the car) and
/// the primary. The primary's command is sent when its step succeeded, did not report a solver
/// failure and took at most `budget_s`; otherwise the fallback's command is sent in the same
/// tick with [`Status::fallback_active`](crate::Status::fallback_active) set. After a fallback
/// step the primary takes over again once it has had `recover_steps` good steps in a row.
///
/// # Allocation
/// None beyond what the two controllers do.
#[derive(Debug)]
pub struct Fallback<P, F, C> {
    primary: P,
    fallback: F,
    clock: C,
    settings: FallbackSettings,
    good_streak: u32,
    active: bool,
    fallbacks: u64,
}

impl<P: Controller, F: Controller, C: Clock> Fallback<P, F, C> {
    /// The composite of `primary` and `fallback`, timed by `clock`.
    ///
    /// # Errors
    /// [`SettingsError`] naming a bad field.
    pub fn new(primary: P, fallback: F, clock: C, settings: FallbackSettings) -> Result<Self, SettingsError> {
        settings.validate()?;
        Ok(Self { primary, fallback, clock, settings, good_streak: 0, active: false, fallbacks: 0 })
    }

    /// Steps whose command came from the fallback since the last reset.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// The primary controller.
    pub fn primary(&self) -> &P {
        &self.primary
    }
}

impl<P: Controller, F: Controller, C: Clock> Controller for Fallback<P, F, C> {
    fn name(&self) -> &'static str {
        "nmpc-fallback"
    }

    fn reset(&mut self, t_s: f64, state: &State) {
        self.primary.reset(t_s, state);
        self.fallback.reset(t_s, state);
        self.good_streak = 0;
        self.active = false;
        self.fallbacks = 0;
    }

    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        let safe = self.fallback.step(t_s, state, reference);
        let started = self.clock.now_s();
        let primary = self.primary.step(t_s, state, reference);
        let took = self.clock.now_s() - started;
        let good = match &primary {
            Ok(out) => !out.status.solver_failed && took <= self.settings.budget_s,
            Err(_) => false,
        };
        self.good_streak = if good { self.good_streak.saturating_add(1) } else { 0 };
        if !good {
            self.active = true;
        } else if self.active && self.good_streak >= self.settings.recover_steps {
            self.active = false;
        }
        match (self.active, primary) {
            (false, Ok(out)) => Ok(out),
            (_, primary) => {
                // The fallback's own error (a non-finite state) is the step's error; if only the
                // fallback failed, the primary's output is still safe to send.
                match safe {
                    Ok(mut out) => {
                        self.fallbacks += 1;
                        out.status.fallback_active = true;
                        if let Ok(p) = primary {
                            out.status.solver_failed |= p.status.solver_failed;
                            out.status.iterations = p.status.iterations;
                        } else {
                            out.status.solver_failed = true;
                        }
                        Ok(out)
                    }
                    Err(e) => primary.map_err(|_| e),
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Command, FlatSample, Status};
    use core::cell::Cell;

    struct Fake {
        fail: bool,
        speed: f64,
    }

    impl Controller for Fake {
        fn name(&self) -> &'static str {
            "fake"
        }
        fn reset(&mut self, _t_s: f64, _state: &State) {}
        fn step(&mut self, _t_s: f64, _s: &State, _r: &mut dyn Reference) -> Result<Output, StepError> {
            Ok(Output {
                command: Command { speed_mps: self.speed, ..Command::default() },
                status: Status { solver_failed: self.fail, ..Status::default() },
            })
        }
    }

    /// A clock that advances by a set amount every time it is read.
    struct Ticking<'a>(&'a Cell<f64>, f64);
    impl Clock for Ticking<'_> {
        fn now_s(&self) -> f64 {
            let t = self.0.get();
            self.0.set(t + self.1);
            t
        }
        fn wait_until(&mut self, _deadline_s: f64) {}
    }

    struct Still;
    impl Reference for Still {
        fn sample(&mut self, t_s: f64) -> FlatSample {
            FlatSample { t_s, ..FlatSample::default() }
        }
    }

    #[test]
    fn a_failed_solve_hands_over_in_the_same_tick_and_recovery_hands_back() {
        let time = Cell::new(0.0);
        let mut c = Fallback::new(
            Fake { fail: true, speed: 1.0 },
            Fake { fail: false, speed: 2.0 },
            Ticking(&time, 0.0001),
            FallbackSettings::default(),
        )
        .unwrap();
        let out = c.step(0.0, &State::default(), &mut Still).unwrap();
        assert_eq!(out.command.speed_mps, 2.0);
        assert!(out.status.fallback_active && out.status.solver_failed);
        c.primary.fail = false;
        let out = c.step(0.01, &State::default(), &mut Still).unwrap();
        assert_eq!(out.command.speed_mps, 1.0);
        assert!(!out.status.fallback_active);
        assert_eq!(c.fallbacks(), 1);
    }

    #[test]
    fn an_overrun_of_the_budget_uses_the_fallback() {
        let time = Cell::new(0.0);
        let mut c = Fallback::new(
            Fake { fail: false, speed: 1.0 },
            Fake { fail: false, speed: 2.0 },
            Ticking(&time, 0.006),
            FallbackSettings::default(),
        )
        .unwrap();
        let out = c.step(0.0, &State::default(), &mut Still).unwrap();
        assert_eq!(out.command.speed_mps, 2.0);
        assert!(out.status.fallback_active && !out.status.solver_failed);
        assert!(FallbackSettings { budget_s: 0.0, ..FallbackSettings::default() }.validate().is_err());
    }
}
