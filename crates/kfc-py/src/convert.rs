//! Settings cross as dicts through the core's serde: Python object → `json.dumps` →
//! `serde_json` into the core type (its `#[serde(default, deny_unknown_fields)]` fills the
//! defaults and rejects unknown fields), and back with `serde_json` → `json.loads`. No field list
//! is restated here.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::Error;

/// `obj` (a dict, or anything `json.dumps` takes) as the core type `T`; `None` gives
/// `T::default()`. A bad field is named in the `kfc.SettingsError` as `what.field: problem`.
///
/// # Errors
/// [`Error::Settings`] naming the field, or the `TypeError` of `json.dumps`.
pub fn from_py<T: DeserializeOwned + Default>(what: &str, obj: Option<&Bound<'_, PyAny>>) -> Result<T, Error> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(T::default());
    };
    if !obj.is_instance_of::<pyo3::types::PyDict>() {
        let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        return Err(Error::Settings(format!("{what} must be a dict of the core's fields, got a {kind}")));
    }
    from_py_value(what, obj)
}

/// Any JSON-like Python value (a list of cell dicts, say) as the core type `T`, through `json`.
///
/// # Errors
/// [`Error::Settings`] naming the bad field; a Python error when `json.dumps` fails.
pub fn from_py_value<T: DeserializeOwned>(what: &str, obj: &Bound<'_, PyAny>) -> Result<T, Error> {
    let text: String = obj.py().import("json")?.call_method1("dumps", (obj,))?.extract()?;
    parse(what, &text)
}

/// `text` (JSON) as the core type `T`, naming the path of a bad field.
///
/// # Errors
/// [`Error::Settings`] naming the field.
pub fn parse<T: DeserializeOwned>(what: &str, text: &str) -> Result<T, Error> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let message = strip_position(&inner.to_string());
        Error::Settings(if path == "." { format!("{what}: {message}") } else { format!("{what}.{path}: {message}") })
    })
}

/// serde_json appends ` at line 1 column N`, which means nothing to the caller of a dict.
fn strip_position(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_string(),
        None => message.to_string(),
    }
}

/// A core value as Python objects (dicts, lists, floats, `None`) through its serde.
///
/// # Errors
/// A Python exception from `json.loads` (none expected).
pub fn to_py<'py, T: Serialize + ?Sized>(py: Python<'py>, value: &T) -> Result<Bound<'py, PyAny>, Error> {
    let text = serde_json::to_string(value).map_err(|e| Error::Sim(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?)
}

/// A core record of equal-length columns (e.g. a run's `Trace`) as a dict of numpy arrays, one
/// per serialized field: integer columns as `uint64`, the others as `float64`.
///
/// # Errors
/// [`Error::Sim`] if the record does not serialize to an object of numeric arrays.
pub fn columns<'py, T: Serialize>(py: Python<'py>, value: &T) -> Result<Bound<'py, PyDict>, Error> {
    let value = serde_json::to_value(value).map_err(|e| Error::Sim(e.to_string()))?;
    let serde_json::Value::Object(map) = value else {
        return Err(Error::Sim("record is not a struct of columns".into()));
    };
    let out = PyDict::new(py);
    for (key, column) in map {
        let serde_json::Value::Array(items) = column else {
            return Err(Error::Sim(format!("column `{key}` is not an array")));
        };
        if !items.is_empty() && items.iter().all(serde_json::Value::is_u64) {
            let v: Vec<u64> = items.iter().filter_map(serde_json::Value::as_u64).collect();
            out.set_item(key, PyArray1::from_vec(py, v))?;
        } else {
            // serde_json writes a non-finite float as null: it comes back as NaN.
            let v: Vec<f64> = items.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect();
            out.set_item(key, PyArray1::from_vec(py, v))?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(e: Error) -> String {
        match e {
            Error::Settings(m) => m,
            other => format!("not a settings error: {other:?}"),
        }
    }

    #[test]
    fn bad_field_is_named_with_its_path_and_without_json_positions() {
        let e = parse::<kfc_sim::SimConfig>("config", r#"{"kfc": {"k1": "x"}}"#).map(|_| ()).unwrap_err();
        assert_eq!(message(e), "config.kfc.k1: invalid type: string \"x\", expected f64");
        let e = parse::<kfc_core::Settings>("settings", r#"{"k9": 1}"#).map(|_| ()).unwrap_err();
        assert!(message(e).starts_with("settings.k9: unknown field `k9`, expected one of `k1`"));
    }

    #[test]
    fn missing_fields_take_the_core_defaults() {
        let s: kfc_core::Settings = parse("settings", r#"{"k1": 5.0}"#).unwrap();
        assert_eq!(s, kfc_core::Settings { k1: 5.0, ..Default::default() });
    }
}

/// An integer argument (a count, a seed) as `T`: any Python `int`, or a `float` with an integer
/// value (`4e9`). A value outside `T`'s range, a fraction or another type raises
/// `kfc.SettingsError` with the value and the range (pyo3 adds the note "while processing
/// 'name'"), never `OverflowError` or `TypeError`: the range a count must be in is the core's to
/// check, and it names the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Int<T>(pub T);

/// The integer types an [`Int`] argument converts to.
pub trait IntRange: TryFrom<i128> + Copy {
    /// Smallest value.
    const MIN: i128;
    /// Largest value.
    const MAX: i128;
}

macro_rules! int_range {
    ($($t:ty),*) => {$(
        impl IntRange for $t {
            const MIN: i128 = <$t>::MIN as i128;
            const MAX: i128 = <$t>::MAX as i128;
        }
    )*};
}
int_range!(u32, u64, usize);

impl<'a, 'py, T: IntRange> FromPyObject<'a, 'py> for Int<T> {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        let range = || format!("an integer from {} to {}", T::MIN, T::MAX);
        let bad = |what: String| crate::error::SettingsError::new_err(format!("{what}: must be {}", range()));
        let value: i128 = if obj.is_instance_of::<pyo3::types::PyInt>() {
            obj.extract::<i128>().map_err(|_| bad(format!("integer argument = {}", obj.as_any())))?
        } else if obj.is_instance_of::<pyo3::types::PyFloat>() {
            let f: f64 = obj.extract()?;
            // Integral and well inside i128: |f| < 2^120.
            if !(f.is_finite() && f.fract() == 0.0 && f.abs() < 1.329e36) {
                return Err(bad(format!("integer argument = {f}")));
            }
            f as i128
        } else {
            let kind = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
            return Err(bad(format!("integer argument of type {kind}")));
        };
        T::try_from(value).map(Int).map_err(|_| bad(format!("integer argument = {value}")))
    }
}
