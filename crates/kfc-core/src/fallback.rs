//! A controller with a safety net: a primary (the NMPC) that hands over to a fallback (a
//! flatness controller) in the same tick when it fails or overruns its time budget.
//!
//! How long the primary took is measured by a [`StepTimer`]: [`WallTime`] on a [`Clock`] (the
//! car, where an overrun is real) or [`ModelledTime`], a deterministic model of the solver's
//! time from its iteration count (the simulator and the grid, where the same seed must give the
//! same run whatever else the machine is doing).

use kfc_bicycle::{Reference, State};

use crate::{Clock, Controller, Output, SettingsError, Status, StepError};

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
    /// [`ModelledTime`]: the fixed part of a primary step, s (linearisation, condensing, the QP
    /// set-up), finite and `≥ 0`. The default is a least-squares fit on this project's 2-core x86
    /// test machine (`cargo run --release -p kfc-benches --example replay` prints the fit for
    /// yours); scale both model fields by how much slower your car's computer is.
    pub modelled_base_s: f64,
    /// [`ModelledTime`]: the time of one interior-point iteration of the primary's QP solver, s,
    /// finite and `≥ 0` (default: the same fit).
    pub modelled_qp_iteration_s: f64,
}

impl Default for FallbackSettings {
    fn default() -> Self {
        Self {
            budget_s: 0.005,
            recover_steps: 1,
            modelled_base_s: MODELLED_BASE_S,
            modelled_qp_iteration_s: MODELLED_QP_ITERATION_S,
        }
    }
}

/// Default [`FallbackSettings::modelled_base_s`], s.
const MODELLED_BASE_S: f64 = 6e-6;
/// Default [`FallbackSettings::modelled_qp_iteration_s`], s.
const MODELLED_QP_ITERATION_S: f64 = 6e-6;

impl FallbackSettings {
    /// Check every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`SettingsError::NotPositive`] or [`SettingsError::Negative`] naming the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if !(self.budget_s.is_finite() && self.budget_s > 0.0) {
            return Err(SettingsError::NotPositive("budget_s"));
        }
        if self.recover_steps == 0 {
            return Err(SettingsError::NotPositive("recover_steps"));
        }
        for (name, v) in
            [("modelled_base_s", self.modelled_base_s), ("modelled_qp_iteration_s", self.modelled_qp_iteration_s)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingsError::Negative(name));
            }
        }
        Ok(())
    }

    /// The deterministic timer these settings model.
    pub fn modelled_time(&self) -> ModelledTime {
        ModelledTime { base_s: self.modelled_base_s, qp_iteration_s: self.modelled_qp_iteration_s }
    }
}

/// How [`Fallback`] measures the primary's step against [`FallbackSettings::budget_s`].
pub trait StepTimer {
    /// Called just before the primary steps.
    fn start(&mut self);
    /// Seconds the primary's step took; `status` is its status when the step succeeded.
    fn took_s(&mut self, status: Option<&Status>) -> f64;
}

/// Wall time on a [`Clock`]: the car, where a late command is late.
#[derive(Clone, Copy, Debug)]
pub struct WallTime<C> {
    clock: C,
    started_s: f64,
}

impl<C: Clock> WallTime<C> {
    /// Time steps on `clock`.
    pub fn new(clock: C) -> Self {
        Self { clock, started_s: 0.0 }
    }
}

impl<C: Clock> StepTimer for WallTime<C> {
    fn start(&mut self) {
        self.started_s = self.clock.now_s();
    }

    fn took_s(&mut self, _status: Option<&Status>) -> f64 {
        self.clock.now_s() - self.started_s
    }
}

/// A deterministic step time, `base_s + qp_iteration_s · qp_iterations`, from the primary's
/// reported [`Status::qp_iterations`]: the simulator's clock for the solver, so that the same
/// seed gives the same run (and the same grid, byte for byte) on an idle or a busy machine. A
/// failed step counts as over budget whatever its time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelledTime {
    /// The fixed part of a step, s.
    pub base_s: f64,
    /// One QP interior-point iteration, s.
    pub qp_iteration_s: f64,
}

impl StepTimer for ModelledTime {
    fn start(&mut self) {}

    fn took_s(&mut self, status: Option<&Status>) -> f64 {
        status.map_or(f64::INFINITY, |s| self.base_s + self.qp_iteration_s * f64::from(s.qp_iterations))
    }
}

/// `primary` with `fallback` as a safety net, its steps timed by `timer`.
///
/// Each step runs the fallback (cheap, and so it stays warm: its integrators follow the car) and
/// the primary. The primary's command is sent when its step succeeded, did not report a solver
/// failure and took at most `budget_s`; otherwise the fallback's command is sent in the same
/// tick with [`Status::fallback_active`] set. After a fallback step the primary takes over again
/// once it has had `recover_steps` good steps in a row.
///
/// # Allocation
/// None beyond what the two controllers do.
#[derive(Debug)]
pub struct Fallback<P, F, T> {
    primary: P,
    fallback: F,
    timer: T,
    settings: FallbackSettings,
    good_streak: u32,
    active: bool,
    fallbacks: u64,
}

impl<P: Controller, F: Controller, T: StepTimer> Fallback<P, F, T> {
    /// The composite of `primary` and `fallback`, timed by `timer`.
    ///
    /// # Errors
    /// [`SettingsError`] naming a bad field.
    pub fn new(primary: P, fallback: F, timer: T, settings: FallbackSettings) -> Result<Self, SettingsError> {
        settings.validate()?;
        Ok(Self { primary, fallback, timer, settings, good_streak: 0, active: false, fallbacks: 0 })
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

impl<P: Controller, F: Controller, T: StepTimer> Controller for Fallback<P, F, T> {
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
        self.timer.start();
        let primary = self.primary.step(t_s, state, reference);
        let took = self.timer.took_s(primary.as_ref().ok().map(|o| &o.status));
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
                            out.status.qp_iterations = p.status.qp_iterations;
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
        qp_iterations: u32,
    }

    impl Controller for Fake {
        fn name(&self) -> &'static str {
            "fake"
        }
        fn reset(&mut self, _t_s: f64, _state: &State) {}
        fn step(&mut self, _t_s: f64, _s: &State, _r: &mut dyn Reference) -> Result<Output, StepError> {
            Ok(Output {
                command: Command { speed_mps: self.speed, ..Command::default() },
                status: Status { solver_failed: self.fail, qp_iterations: self.qp_iterations, ..Status::default() },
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
            Fake { fail: true, speed: 1.0, qp_iterations: 5 },
            Fake { fail: false, speed: 2.0, qp_iterations: 0 },
            WallTime::new(Ticking(&time, 0.0001)),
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
            Fake { fail: false, speed: 1.0, qp_iterations: 5 },
            Fake { fail: false, speed: 2.0, qp_iterations: 0 },
            WallTime::new(Ticking(&time, 0.006)),
            FallbackSettings::default(),
        )
        .unwrap();
        let out = c.step(0.0, &State::default(), &mut Still).unwrap();
        assert_eq!(out.command.speed_mps, 2.0);
        assert!(out.status.fallback_active && !out.status.solver_failed);
        assert!(FallbackSettings { budget_s: 0.0, ..FallbackSettings::default() }.validate().is_err());
    }

    #[test]
    fn the_modelled_time_judges_the_reported_work_not_the_clock() {
        let settings = FallbackSettings { budget_s: 0.001, ..FallbackSettings::default() };
        let model = ModelledTime { base_s: 100e-6, qp_iteration_s: 10e-6 };
        let mut c = Fallback::new(
            Fake { fail: false, speed: 1.0, qp_iterations: 90 },
            Fake { fail: false, speed: 2.0, qp_iterations: 0 },
            model,
            settings,
        )
        .unwrap();
        // 100 µs + 90 × 10 µs = 1.0 ms: within the budget.
        assert_eq!(c.step(0.0, &State::default(), &mut Still).unwrap().command.speed_mps, 1.0);
        // 91 iterations: 1.01 ms, over it, whatever the machine's clock says.
        c.primary.qp_iterations = 91;
        let out = c.step(0.01, &State::default(), &mut Still).unwrap();
        assert_eq!(out.command.speed_mps, 2.0);
        assert!(out.status.fallback_active);
        assert_eq!(out.status.qp_iterations, 91);
        assert_eq!(
            settings.modelled_time(),
            ModelledTime { base_s: MODELLED_BASE_S, qp_iteration_s: MODELLED_QP_ITERATION_S }
        );
        assert!(FallbackSettings { modelled_qp_iteration_s: -1.0, ..settings }.validate().is_err());
        assert!(FallbackSettings { modelled_base_s: f64::NAN, ..settings }.validate().is_err());
    }
}
