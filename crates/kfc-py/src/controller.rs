//! `kfc.Controller` / `kfc.Kfc`: a controller stepped from Python, usable as the callback of
//! someone else's simulator: state in, speed and steering angle out.

use std::sync::{Mutex, PoisonError};

use kfc_core::{Reference, Settings, State};
use kfc_sim::{ControllerKind, SimConfig};
use kfc_trajectory::Cursor;
use pyo3::prelude::*;

use crate::convert;
use crate::error::Error;
use crate::trajectory::Trajectory;

/// The controller behind a `kfc.Controller`: the KFC by value (so its tuning can be read and
/// changed), any other kind as the simulator's factory built it.
enum Inner {
    Kfc(kfc_core::Kfc),
    Any(Box<dyn kfc_core::Controller + Send>),
}

/// A trajectory sampled with the controller's own cursor.
struct Sampled<'a> {
    traj: &'a kfc_trajectory::Trajectory,
    cursor: &'a mut Cursor,
}

impl Reference for Sampled<'_> {
    #[inline]
    fn sample(&mut self, t_s: f64) -> kfc_core::FlatSample {
        self.traj.sample_with(self.cursor, t_s)
    }
}

/// How a control step went (none of these is an error).
#[pyclass(module = "kfc", frozen)]
pub struct Status {
    inner: kfc_core::Status,
}

#[pymethods]
impl Status {
    /// The speed command (or its rate) was clipped to the vehicle limits.
    #[getter]
    fn speed_saturated(&self) -> bool {
        self.inner.speed_saturated
    }
    /// The steering command was clipped to the steering limit.
    #[getter]
    fn steer_saturated(&self) -> bool {
        self.inner.steer_saturated
    }
    /// KFC: the speed was below `V_T`, which replaced it in the inverse of `A`.
    #[getter]
    fn threshold_active(&self) -> bool {
        self.inner.threshold_active
    }
    /// NMPC: the QP failed; the shifted previous plan was applied.
    #[getter]
    fn solver_failed(&self) -> bool {
        self.inner.solver_failed
    }
    /// Composite controllers: the fallback produced this command.
    #[getter]
    fn fallback_active(&self) -> bool {
        self.inner.fallback_active
    }
    /// NMPC: SQP iterations of this step.
    #[getter]
    fn iterations(&self) -> u16 {
        self.inner.iterations
    }
    /// Every field as a dict (through the core's serde).
    fn to_dict<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>, Error> {
        convert::to_py(py, &self.inner)
    }
    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }
}

/// A trajectory-tracking controller. Make one with `kfc.Kfc(...)` or `kfc.controller(name)`.
///
/// `step(t_s, x_m, y_m, theta_rad, v_mps, reference)` takes the measured rear-axle state and
/// returns `(speed_mps, steer_rad, status)`; `reference` is a `kfc.Trajectory`, sampled at
/// `t_s` with a cursor the controller keeps (cheap for increasing times).
#[pyclass(module = "kfc", subclass)]
pub struct Controller {
    // pyo3 needs `Sync`; every method takes `&mut self`, so the mutex is never locked, only
    // reached through `get_mut`.
    inner: Mutex<Inner>,
    cursor: Cursor,
    /// CG to rear axle of the car it was made for, m (for states given at the CG).
    lr_m: f64,
    /// The reference `action` follows.
    reference: Option<Py<Trajectory>>,
    /// `reset` (or the first `action`) has placed the controller on its reference.
    started: bool,
    /// How the last `action` went.
    last_status: Option<kfc_core::Status>,
}

impl Controller {
    fn new(inner: Inner, lr_m: f64) -> Self {
        Self {
            inner: Mutex::new(inner),
            cursor: Cursor::default(),
            lr_m,
            reference: None,
            started: false,
            last_status: None,
        }
    }

    fn inner(&mut self) -> &mut Inner {
        self.inner.get_mut().unwrap_or_else(PoisonError::into_inner)
    }

    fn as_dyn(&mut self) -> &mut dyn kfc_core::Controller {
        match self.inner() {
            Inner::Kfc(c) => c,
            Inner::Any(c) => c.as_mut(),
        }
    }

    /// Move the controller out for a run on the Rust side, leaving it usable afterwards.
    pub fn with_dyn<R>(&mut self, f: impl FnOnce(&mut dyn kfc_core::Controller) -> R) -> R {
        f(self.as_dyn())
    }
}

#[pymethods]
impl Controller {
    /// Short name (`"kfc"`, `"nmpc"`).
    #[getter]
    fn name(&mut self) -> &'static str {
        self.as_dyn().name()
    }

    /// Prepare for a run that starts at reference time `t_s` (s) from the state `x_m`, `y_m`
    /// (m), `theta_rad` (rad), `v_mps` (m/s): clears integrators and plans.
    fn reset(&mut self, t_s: f64, x_m: f64, y_m: f64, theta_rad: f64, v_mps: f64) {
        self.cursor = Cursor::default();
        self.started = true;
        self.as_dyn().reset(t_s, &State { x_m, y_m, theta_rad, v_mps });
    }

    /// The reference `action` follows (a `kfc.Trajectory`, or `None`); setting it makes the next
    /// `action` reset the controller there.
    #[getter]
    fn get_reference(&self, py: Python<'_>) -> Option<Py<Trajectory>> {
        self.reference.as_ref().map(|r| r.clone_ref(py))
    }

    #[setter]
    fn set_reference(&mut self, reference: Option<Py<Trajectory>>) {
        self.reference = reference;
        self.started = false;
    }

    /// CG to rear axle of the car the controller was made for, m (`action` turns the gym's CG
    /// pose into the rear axle's with it).
    #[getter]
    fn lr_m(&self) -> f64 {
        self.lr_m
    }

    /// How the last `action` went (`None` before the first).
    #[getter]
    fn last_status(&self) -> Option<Status> {
        self.last_status.map(|inner| Status { inner })
    }

    /// One control step in the F1tenth gym's conventions: `obs` is the gym's observation dict
    /// (`poses_x`, `poses_y`, `poses_theta`, `linear_vels_x`, `linear_vels_y`, `ang_vels_z`: the
    /// centre of gravity's pose and body-frame velocity, one value per agent), `agent` the index
    /// of the car to drive; the CG state becomes the rear axle's through `kfc.rear_axle_state`
    /// (the speed `hypot(vx, vy)`, the side slip `atan2(vy, vx)`, the controller's `lr_m`).
    /// Follows `reference` (or the one set with `ctrl.reference = ...`, kept for the next calls);
    /// the first call after a new reference resets the controller at `t_s` from the car's state.
    /// Returns the gym's action for one agent, `numpy.array([[steer_rad, speed_mps]])` (stack
    /// the rows of several controllers for several agents); `last_status` tells how it went.
    /// Raises `kfc.SettingsError` for an observation without a key or agent, or without a
    /// reference; `kfc.StepError` when no safe command exists.
    #[pyo3(signature = (t_s, obs, agent = crate::convert::Int(0), reference = None))]
    fn action<'py>(
        &mut self,
        py: Python<'py>,
        t_s: f64,
        obs: &Bound<'py, PyAny>,
        agent: crate::convert::Int<usize>,
        reference: Option<Py<Trajectory>>,
    ) -> Result<Bound<'py, numpy::PyArray2<f64>>, Error> {
        if let Some(r) = reference {
            let same = self.reference.as_ref().is_some_and(|old| old.is(&r));
            if !same {
                self.set_reference(Some(r));
            }
        }
        let traj = self.reference.as_ref().map(|r| r.clone_ref(py)).ok_or_else(|| {
            Error::Settings("action needs a reference: pass `reference=` or set `ctrl.reference`".into())
        })?;
        let state = crate::f1tenth::gym_state(obs, agent.0, self.lr_m)?;
        if !self.started {
            self.reset(t_s, state.x_m, state.y_m, state.theta_rad, state.v_mps);
        }
        let traj = &traj.get().inner;
        let mut cursor = self.cursor;
        let out = self.as_dyn().step(t_s, &state, &mut Sampled { traj, cursor: &mut cursor });
        self.cursor = cursor;
        let out = out?;
        self.last_status = Some(out.status);
        Ok(numpy::IntoPyArray::into_pyarray(
            numpy::ndarray::arr2(&[[out.command.steer_rad, out.command.speed_mps]]),
            py,
        ))
    }

    /// One control step at reference time `t_s` (s) from the measured rear-axle state
    /// (`x_m`, `y_m` m, `theta_rad` rad, `v_mps` m/s) along `reference`. Returns
    /// `(speed_mps, steer_rad, status)`: the speed (m/s) and steering angle (rad, positive
    /// left) to command. Raises `kfc.StepError` when no safe command exists (non-finite input):
    /// brake then.
    fn step(
        &mut self,
        t_s: f64,
        x_m: f64,
        y_m: f64,
        theta_rad: f64,
        v_mps: f64,
        reference: &Bound<'_, Trajectory>,
    ) -> Result<(f64, f64, Status), Error> {
        let state = State { x_m, y_m, theta_rad, v_mps };
        let traj = &reference.get().inner;
        let mut cursor = self.cursor;
        let out = self.as_dyn().step(t_s, &state, &mut Sampled { traj, cursor: &mut cursor });
        self.cursor = cursor;
        let out = out?;
        Ok((out.command.speed_mps, out.command.steer_rad, Status { inner: out.status }))
    }

    fn __repr__(&mut self) -> String {
        format!("Controller({:?})", self.as_dyn().name())
    }
}

/// The Kinematic Flat Controller. `params`: vehicle `Params` (a `kfc.Params` or a dict);
/// `settings`: dict of the KFC `Settings` (`k1`..`k4`, `v_threshold_mps`, `dt_s`). Missing
/// fields take the core's defaults; a bad field raises `kfc.SettingsError` naming it.
#[pyclass(module = "kfc", extends = Controller)]
pub struct Kfc;

impl Kfc {
    fn core(slf: PyRef<'_, Self>) -> Option<kfc_core::Kfc> {
        let base = slf.as_super();
        let inner = base.inner.lock().unwrap_or_else(PoisonError::into_inner);
        match &*inner {
            Inner::Kfc(k) => Some(k.clone()),
            Inner::Any(_) => None,
        }
    }
}

#[pymethods]
impl Kfc {
    #[new]
    #[pyo3(signature = (params = None, settings = None))]
    fn new(
        params: Option<&Bound<'_, PyAny>>,
        settings: Option<&Bound<'_, PyAny>>,
    ) -> Result<PyClassInitializer<Self>, Error> {
        let params = crate::params::extract(params)?;
        let settings: Settings = convert::from_py("settings", settings)?;
        let kfc = kfc_core::Kfc::new(params, settings)?;
        let lr_m = params.lr_m;
        Ok(PyClassInitializer::from(Controller::new(Inner::Kfc(kfc), lr_m)).add_subclass(Self))
    }

    /// The tuning in use, as a dict.
    #[getter]
    fn settings<'py>(slf: PyRef<'py, Self>) -> Result<Bound<'py, PyAny>, Error> {
        let py = slf.py();
        let kfc = Self::core(slf).ok_or_else(|| Error::Sim("not a KFC".into()))?;
        convert::to_py(py, kfc.settings())
    }

    /// Retune live from a dict (missing fields take the defaults); rejected, and nothing
    /// changed, when invalid.
    #[setter]
    fn set_settings(mut slf: PyRefMut<'_, Self>, settings: &Bound<'_, PyAny>) -> Result<(), Error> {
        let settings: Settings = convert::from_py("settings", Some(settings))?;
        match slf.as_super().inner() {
            Inner::Kfc(k) => Ok(k.set_settings(settings)?),
            Inner::Any(_) => Err(Error::Sim("not a KFC".into())),
        }
    }

    /// The vehicle parameters in use.
    #[getter]
    fn params(slf: PyRef<'_, Self>) -> Result<crate::params::PyParams, Error> {
        let kfc = Self::core(slf).ok_or_else(|| Error::Sim("not a KFC".into()))?;
        Ok(crate::params::PyParams { inner: *kfc.params() })
    }
}

/// A controller of any kind the simulator knows, by name (`"kfc"`, `"nmpc"`, `"kfc-path"`,
/// `"nmpc-fallback"`: see `controller_names()`), built by the simulator's factory from `config`
/// (a dict of its `SimConfig`: `vehicle`, `kfc`, `nmpc`, `kfc_path`, `fallback`, ... sections, as
/// the CLI's `--config` TOML file).
#[pyfunction]
#[pyo3(signature = (kind = "kfc", config = None))]
pub fn controller(kind: &str, config: Option<&Bound<'_, PyAny>>) -> Result<Controller, Error> {
    let kind: ControllerKind = kind.parse().map_err(Error::Settings)?;
    let config: SimConfig = convert::from_py("config", config)?;
    Ok(Controller::new(Inner::Any(config.controller(kind)?), config.stack.vehicle.lr_m))
}

/// Names of the controllers the simulator knows.
#[pyfunction]
pub fn controller_names() -> Vec<&'static str> {
    ControllerKind::ALL.iter().map(|c| c.as_str()).collect()
}
