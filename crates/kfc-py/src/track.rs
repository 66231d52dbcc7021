//! `kfc.Track`: a closed track (centre line and widths).

use std::path::{Path, PathBuf};

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::error::Error;

/// The tracks directory of `tracks_dir`, or else `$KFC_TRACKS_DIR` (as the `kfc` CLI).
pub fn tracks_dir(tracks_dir: Option<PathBuf>) -> Option<PathBuf> {
    kfc_stack::tracks_dir(tracks_dir)
}

/// A closed race track: centre-line points (the last joins the first) with the track width to
/// the right and left of each, in metres.
///
/// Make one with `Track.resolve(name_or_path)`, `Track.load(path)` or `Track.parse(text)`.
#[pyclass(module = "kfc", frozen)]
#[derive(Clone)]
pub struct Track {
    /// The core track.
    pub inner: kfc_trajectory::Track,
}

#[pymethods]
impl Track {
    /// A built-in track name (`loop`, `figure8`, `uloop`), a CSV file, or a name looked up as
    /// `<name>_centerline.csv` in `tracks_dir` (default `$KFC_TRACKS_DIR`).
    #[staticmethod]
    #[pyo3(signature = (name_or_path, tracks_dir = None))]
    fn resolve(name_or_path: &str, tracks_dir: Option<PathBuf>) -> Result<Self, Error> {
        let dir = self::tracks_dir(tracks_dir);
        Ok(Self { inner: kfc_trajectory::Track::resolve(name_or_path, dir.as_deref())? })
    }

    /// Load a track file (either F1tenth CSV format, told by its separator).
    #[staticmethod]
    fn load(path: PathBuf) -> Result<Self, Error> {
        Ok(Self { inner: kfc_trajectory::Track::load(&path)? })
    }

    /// Parse track text; `file` only names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, name = "track", file = "<string>"))]
    fn parse(text: &str, name: &str, file: &str) -> Result<Self, Error> {
        Ok(Self { inner: kfc_trajectory::Track::parse(name, Path::new(file), text)? })
    }

    /// Names of the built-in tracks.
    #[staticmethod]
    fn builtin_names() -> Vec<&'static str> {
        kfc_trajectory::builtin::NAMES.to_vec()
    }

    /// Track name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Centre-line points, shape (n, 2), m.
    #[getter]
    fn points<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyArray2<f64>>, Error> {
        let rows: Vec<Vec<f64>> = self.inner.points.iter().map(|p| p.to_vec()).collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| Error::Sim(e.to_string()))
    }

    /// Width to the right of each point, m.
    #[getter]
    fn w_right_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.w_right_m)
    }

    /// Width to the left of each point, m.
    #[getter]
    fn w_left_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.w_left_m)
    }

    /// Length of the closed centre-line polyline, m.
    #[getter]
    fn length_m(&self) -> f64 {
        self.inner.polyline_length_m()
    }

    /// The track as centre-line CSV text (`x_m,y_m,w_tr_right_m,w_tr_left_m`).
    fn to_centerline_csv(&self) -> String {
        self.inner.to_centerline_csv()
    }

    fn __len__(&self) -> usize {
        self.inner.points.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Track({:?}, {} points, {:.1} m)",
            self.inner.name,
            self.inner.points.len(),
            self.inner.polyline_length_m()
        )
    }
}
