//! `kfc.Trajectory`: a reference trajectory, sampled at one time or an array of times.

use kfc_bicycle::FlatSample;
use kfc_trajectory::{CurvatureSpeedLimit, FeasibleSettings, FrictionLimit, HyperbolaLimit, LateralLimit};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1};
use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Deserialize;

use crate::convert;
use crate::error::Error;
use crate::track::Track;

/// A curvature speed limit as a dict: `{"mu": ...}` (friction), `{"a_lat_mps2": ...}` (the
/// same as a lateral acceleration) or `{"u0_mps": ..., "kappa0_radpm": ..., "c": ...}` (fitted
/// hyperbola).
#[derive(Deserialize)]
#[serde(untagged)]
enum Limit {
    Friction(FrictionLimit),
    Lateral(LateralLimit),
    Hyperbola(HyperbolaLimit),
}

impl Limit {
    /// The core's check of the limit.
    fn validate(&self) -> Result<(), kfc_trajectory::TrajectoryError> {
        match self {
            Self::Friction(l) => l.validate(),
            Self::Lateral(l) => l.validate(),
            Self::Hyperbola(l) => l.validate(),
        }
    }

    fn as_dyn(&self) -> &dyn CurvatureSpeedLimit {
        match self {
            Self::Friction(l) => l,
            Self::Lateral(l) => l,
            Self::Hyperbola(l) => l,
        }
    }
}

/// Names of the per-sample values `sample` returns: the flat sample and what the flatness
/// relations give from it.
const SAMPLE_KEYS: [&str; 11] = [
    "t_s",
    "x_m",
    "y_m",
    "vx_mps",
    "vy_mps",
    "ax_mps2",
    "ay_mps2",
    "heading_rad",
    "speed_mps",
    "curvature_radpm",
    "tangential_accel_mps2",
];

fn values(s: &FlatSample) -> [f64; 11] {
    [
        s.t_s,
        s.x_m,
        s.y_m,
        s.vx_mps,
        s.vy_mps,
        s.ax_mps2,
        s.ay_mps2,
        s.heading_rad(),
        s.speed_mps(),
        s.curvature_radpm(),
        s.tangential_accel_mps2(),
    ]
}

/// A reference trajectory over a closed track: a periodic spline path with a time law
/// (`feasible` or `infeasible`). Sampling wraps laps.
#[pyclass(module = "kfc", frozen)]
pub struct Trajectory {
    /// The core trajectory.
    pub inner: kfc_trajectory::Trajectory,
}

#[pymethods]
impl Trajectory {
    /// The feasible, time-optimal trajectory. `settings`: dict of `FeasibleSettings`
    /// (`v_max_mps`, `a_max_mps2`, `u_min_mps`, ...); `limit`: the curvature speed limit, by
    /// default the one `kfc run`, `kfc traj` and kfc-car use (the dynamic car's calibrated
    /// limit times `limit_speed_factor` 0.9, see `kfc.reference`), or `{"mu": ...}` (friction
    /// `sqrt(μ g / |κ|)`), `{"a_lat_mps2": ...}` (the same as a lateral acceleration, m/s²) or
    /// `{"u0_mps", "kappa0_radpm", "c"}` (a fitted hyperbola, see `calibrate`), without a
    /// factor. The limit used is in `limit`, `to_dict()` and the repr.
    #[staticmethod]
    #[pyo3(signature = (track, settings = None, limit = None))]
    fn feasible(
        track: &Track,
        settings: Option<&Bound<'_, PyAny>>,
        limit: Option<&Bound<'_, PyAny>>,
    ) -> Result<Self, Error> {
        let settings: FeasibleSettings = convert::from_py("settings", settings)?;
        let Some(limit) = limit.filter(|l| !l.is_none()) else {
            let config = kfc_sim::SimConfig::default();
            let limit = kfc_sim::feasible_limit(kfc_sim::PlantKind::Dynamic, &config)?;
            return Ok(Self { inner: kfc_trajectory::Trajectory::feasible(&track.inner, &settings, limit.as_ref())? });
        };
        let limit: Limit = convert::from_py_value("limit", limit)?;
        limit.validate()?;
        Ok(Self { inner: kfc_trajectory::Trajectory::feasible(&track.inner, &settings, limit.as_dyn())? })
    }

    /// The constant-speed ("infeasible") trajectory at `speed_mps`, m/s.
    #[staticmethod]
    fn infeasible(track: &Track, speed_mps: f64) -> Result<Self, Error> {
        Ok(Self { inner: kfc_trajectory::Trajectory::infeasible(&track.inner, speed_mps)? })
    }

    /// The constant-speed trajectory that laps the track in `lap_time_s`, s.
    #[staticmethod]
    fn infeasible_lap_time(track: &Track, lap_time_s: f64) -> Result<Self, Error> {
        Ok(Self { inner: kfc_trajectory::Trajectory::infeasible_lap_time(&track.inner, lap_time_s)? })
    }

    /// The trajectory through timed samples (numpy arrays of equal length: times `t` in s,
    /// increasing; positions `x`, `y` in m): the periodic spline through the points, passing
    /// each at its time (shifted so that the first is 0). The samples must return to their first
    /// point (within 1 cm) to close the lap; bad samples raise `kfc.TrackError` naming the
    /// sample (its index + 1) and the problem.
    #[staticmethod]
    #[pyo3(signature = (t, x, y, name = "samples"))]
    fn from_samples(
        t: PyArrayLike1<'_, f64, AllowTypeChange>,
        x: PyArrayLike1<'_, f64, AllowTypeChange>,
        y: PyArrayLike1<'_, f64, AllowTypeChange>,
        name: &str,
    ) -> Result<Self, Error> {
        let (t, x, y) = (t.as_array().to_vec(), x.as_array().to_vec(), y.as_array().to_vec());
        let samples = kfc_trajectory::Samples::from_arrays(name, &t, &x, &y)?;
        Ok(Self { inner: kfc_trajectory::Trajectory::from_samples(name, &samples)? })
    }

    /// The race line of `track` (a `<Name>_raceline.csv` file, or a track name looked up like
    /// the centre line in `tracks_dir`, default `$KFC_TRACKS_DIR`) at its own speed profile
    /// (`vx_mps`) times `speed_scale`.
    #[staticmethod]
    #[pyo3(signature = (track, speed_scale = 1.0, tracks_dir = None))]
    fn raceline(track: &str, speed_scale: f64, tracks_dir: Option<PathBuf>) -> Result<Self, Error> {
        let dir = crate::track::tracks_dir(tracks_dir);
        let line = kfc_trajectory::Track::resolve_raceline(track, dir.as_deref())?;
        let path = kfc_trajectory::find_file(track, dir.as_deref(), "raceline")?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or(track);
        let name = stem.trim_end_matches("_raceline");
        Ok(Self { inner: kfc_trajectory::Trajectory::raceline(&line, name, speed_scale)? })
    }

    /// Name of the track.
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// `"feasible"`, `"infeasible"`, `"raceline"` or `"samples"`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind().as_str()
    }

    /// Lap time, s.
    #[getter]
    fn lap_time_s(&self) -> f64 {
        self.inner.lap_time_s()
    }

    /// Path length, m.
    #[getter]
    fn length_m(&self) -> f64 {
        self.inner.length_m()
    }

    /// The reference at time `t_s` (s): for a float, a dict of floats; for an array of times, a
    /// dict of numpy arrays. Keys: `t_s`, `x_m`, `y_m`, `vx_mps`, `vy_mps`, `ax_mps2`, `ay_mps2`
    /// (the flat sample) and `heading_rad`, `speed_mps`, `curvature_radpm`,
    /// `tangential_accel_mps2` (the flatness relations).
    fn sample<'py>(&self, py: Python<'py>, t_s: &Bound<'py, PyAny>) -> Result<Bound<'py, PyDict>, Error> {
        let out = PyDict::new(py);
        if let Ok(t) = t_s.extract::<f64>() {
            for (k, v) in SAMPLE_KEYS.iter().zip(values(&self.inner.sample_checked(t)?)) {
                out.set_item(k, v)?;
            }
            return Ok(out);
        }
        let times: PyArrayLike1<'py, f64, AllowTypeChange> = t_s.extract()?;
        let times = times.as_array();
        let mut cols: Vec<Vec<f64>> = (0..SAMPLE_KEYS.len()).map(|_| Vec::with_capacity(times.len())).collect();
        let mut cursor = self.inner.cursor();
        for &t in times.iter() {
            self.inner.sample_checked(t)?;
            for (col, v) in cols.iter_mut().zip(values(&self.inner.sample_with(&mut cursor, t))) {
                col.push(v);
            }
        }
        for (k, col) in SAMPLE_KEYS.iter().zip(cols) {
            out.set_item(k, PyArray1::from_vec(py, col))?;
        }
        Ok(out)
    }

    /// The time law per waypoint: `speeds_mps` and `times_s` (n + 1 values, the last closes the
    /// lap), `bounds_mps` (the bound each waypoint was held to), `accels_mps2` and
    /// `segment_lengths_m` (per segment).
    fn profile<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>, Error> {
        let p = self.inner.profile();
        let out = PyDict::new(py);
        out.set_item("speeds_mps", PyArray1::from_slice(py, p.speeds_mps()))?;
        out.set_item("times_s", PyArray1::from_slice(py, p.times_s()))?;
        out.set_item("bounds_mps", PyArray1::from_slice(py, p.bounds_mps()))?;
        out.set_item("accels_mps2", PyArray1::from_slice(py, p.accels_mps2()))?;
        out.set_item("segment_lengths_m", PyArray1::from_slice(py, p.segment_lengths_m()))?;
        Ok(out)
    }

    /// Feasible references: the curvature speed limit they were planned with, as a dict
    /// (`limit`: `"lateral"` with `a_lat_mps2` and `mu`, `"hyperbola"` with `u0_mps`,
    /// `kappa0_radpm`, `c`, or `"none"`; and `factor`, the speed factor on it); `None` for the
    /// other kinds.
    #[getter]
    fn limit<'py>(&self, py: Python<'py>) -> Result<Option<Bound<'py, PyAny>>, Error> {
        self.inner.limit().map(|l| convert::to_py(py, &l)).transpose()
    }

    /// `name`, `kind`, `lap_time_s`, `length_m`, `limit` (the limit's text, as in the run
    /// records' `reference_limit`; `None` unless feasible) as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyDict>, Error> {
        let out = PyDict::new(py);
        out.set_item("name", self.inner.name())?;
        out.set_item("kind", self.inner.kind().as_str())?;
        out.set_item("lap_time_s", self.inner.lap_time_s())?;
        out.set_item("length_m", self.inner.length_m())?;
        out.set_item("limit", self.inner.limit().map(|l| l.to_string()))?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        let limit = self.inner.limit().map(|l| format!(", limit {l}")).unwrap_or_default();
        format!(
            "Trajectory({:?}, {}, lap {:.2} s, {:.1} m{limit})",
            self.inner.name(),
            self.inner.kind(),
            self.inner.lap_time_s(),
            self.inner.length_m()
        )
    }
}
