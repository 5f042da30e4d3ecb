//! The `info` dictionaries (SPEC §12), for one environment and batched.
//!
//! One environment's info has the per-step fields of [`StepInfo`] as Python scalars
//! (`estimate` as a float64 array of 3), and on the final step of an episode also
//! `outcome` (`"win"`, `"track"` or `"miss"`) and `summary`, a dict with the episode's
//! [`EpisodeSummary`].
//!
//! The batched form is exactly what Gymnasium's `VectorEnv._add_info` builds from the
//! single infos: one array of length `num_envs` per key (int64, float64, bool, or object
//! for strings), a boolean mask `_key` telling which environments have the key, and nested
//! dicts for nested dicts. Building it here keeps Python loops out of the vector step.

use explorer_game::{EpisodeSummary, StepInfo};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

/// One value of an info field, in the Python type Gymnasium batches it by.
enum Value {
    Int(i64),
    Float(f64),
    Bool(bool),
}

/// The scalar per-step fields, in a fixed order.
fn scalar_fields(i: &StepInfo) -> [(&'static str, Value); 16] {
    use Value::*;
    [
        ("step", Int(i64::from(i.step))),
        ("dist", Float(i.dist)),
        ("in_range", Bool(i.in_range)),
        ("visible", Bool(i.visible)),
        ("detected", Bool(i.detected)),
        ("ucav_rcs", Float(i.ucav_rcs)),
        ("track", Bool(i.track)),
        ("q", Float(i.q)),
        ("hits", Int(i64::from(i.hits))),
        ("misses", Int(i64::from(i.misses))),
        ("bha", Float(i.bha)),
        ("facing", Float(i.facing)),
        ("escape", Float(i.escape)),
        ("tracking", Float(i.tracking)),
        ("bonus", Float(i.bonus)),
        ("collision", Bool(i.collision)),
    ]
}

/// The fields of an episode summary.
fn summary_fields(s: &EpisodeSummary) -> [(&'static str, Value); 7] {
    use Value::*;
    [
        ("steps", Int(i64::from(s.steps))),
        ("episode_return", Float(s.episode_return)),
        ("mean_accumulated_reward", Float(s.mean_accumulated_reward)),
        ("bha", Float(s.bha)),
        ("facing_angle", Float(s.facing_angle)),
        ("steps_in_range", Int(i64::from(s.steps_in_range))),
        ("min_distance", Float(s.min_distance)),
    ]
}

fn put<'py>(dict: &Bound<'py, PyDict>, key: &str, value: &Value) -> PyResult<()> {
    match *value {
        Value::Int(v) => dict.set_item(key, v),
        Value::Float(v) => dict.set_item(key, v),
        Value::Bool(v) => dict.set_item(key, v),
    }
}

/// The info dict of one environment.
pub fn info_dict<'py>(py: Python<'py>, info: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (key, value) in &scalar_fields(info) {
        put(&dict, key, value)?;
    }
    let e = info.estimate;
    dict.set_item("estimate", PyArray1::from_slice(py, &[e.x, e.y, e.h]))?;
    if let Some(summary) = &info.episode {
        dict.set_item("outcome", summary.outcome.name())?;
        let s = PyDict::new(py);
        s.set_item("outcome", summary.outcome.name())?;
        for (key, value) in &summary_fields(summary) {
            put(&s, key, value)?;
        }
        dict.set_item("summary", s)?;
    }
    Ok(dict)
}

/// A column of `n` values with its mask: `None` where the environment lacks the key;
/// absent values are zero, as in Gymnasium's `np.zeros`.
fn put_column<'py>(
    py: Python<'py>,
    dict: &Bound<'py, PyDict>,
    key: &str,
    mask: &[bool],
    values: &[Option<Value>],
) -> PyResult<()> {
    match values.iter().flatten().next() {
        None => return Ok(()),
        Some(Value::Int(_)) => {
            let col: Vec<i64> = values
                .iter()
                .map(|v| match v {
                    Some(Value::Int(x)) => *x,
                    _ => 0,
                })
                .collect();
            dict.set_item(key, PyArray1::from_vec(py, col))?;
        }
        Some(Value::Float(_)) => {
            let col: Vec<f64> = values
                .iter()
                .map(|v| match v {
                    Some(Value::Float(x)) => *x,
                    _ => 0.0,
                })
                .collect();
            dict.set_item(key, PyArray1::from_vec(py, col))?;
        }
        Some(Value::Bool(_)) => {
            let col: Vec<bool> = values
                .iter()
                .map(|v| matches!(v, Some(Value::Bool(true))))
                .collect();
            dict.set_item(key, PyArray1::from_vec(py, col))?;
        }
    }
    dict.set_item(format!("_{key}"), PyArray1::from_slice(py, mask))?;
    Ok(())
}

/// One column per field of `rows` (each row the `N` fields of one environment, or `None`),
/// with `mask` telling which environments have them.
fn put_columns<'py, const N: usize>(
    py: Python<'py>,
    dict: &Bound<'py, PyDict>,
    mask: &[bool],
    rows: Vec<Option<[(&'static str, Value); N]>>,
) -> PyResult<()> {
    let mut rows: Vec<_> = rows
        .into_iter()
        .map(|row| row.map(IntoIterator::into_iter))
        .collect();
    for _ in 0..N {
        let mut key = "";
        let values: Vec<Option<Value>> = rows
            .iter_mut()
            .map(|row| {
                row.as_mut().and_then(Iterator::next).map(|(k, v)| {
                    key = k;
                    v
                })
            })
            .collect();
        put_column(py, dict, key, mask, &values)?;
    }
    Ok(())
}

/// A string column (object array, `None` where absent) with its mask.
fn put_str_column<'py>(
    py: Python<'py>,
    dict: &Bound<'py, PyDict>,
    key: &str,
    mask: &[bool],
    values: impl Iterator<Item = Option<&'static str>>,
) -> PyResult<()> {
    let col: Vec<Py<PyAny>> = values
        .map(|v| match v {
            Some(s) => PyString::new(py, s).into_any().unbind(),
            None => py.None(),
        })
        .collect();
    dict.set_item(key, PyArray1::from_vec(py, col))?;
    dict.set_item(format!("_{key}"), PyArray1::from_slice(py, mask))?;
    Ok(())
}

/// Batched infos of `infos` (`None`: the environment has no info), in Gymnasium's
/// vector layout.
pub fn batch_infos<'py>(
    py: Python<'py>,
    infos: &[Option<&StepInfo>],
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    let present: Vec<bool> = infos.iter().map(Option::is_some).collect();
    if !present.iter().any(|&p| p) {
        return Ok(dict);
    }
    put_columns(
        py,
        &dict,
        &present,
        infos.iter().map(|i| i.map(scalar_fields)).collect(),
    )?;
    let estimates: Vec<f64> = infos
        .iter()
        .flat_map(|i| i.map_or([0.0; 3], |i| [i.estimate.x, i.estimate.y, i.estimate.h]))
        .collect();
    let estimates = PyArray1::from_vec(py, estimates).reshape([infos.len(), 3])?;
    dict.set_item("estimate", estimates)?;
    dict.set_item("_estimate", PyArray1::from_slice(py, &present))?;

    let summaries: Vec<Option<&EpisodeSummary>> = infos
        .iter()
        .map(|i| i.and_then(|i| i.episode.as_ref()))
        .collect();
    if summaries.iter().any(Option::is_some) {
        let ended: Vec<bool> = summaries.iter().map(Option::is_some).collect();
        let outcomes = || summaries.iter().map(|s| s.map(|s| s.outcome.name()));
        put_str_column(py, &dict, "outcome", &ended, outcomes())?;
        let nested = PyDict::new(py);
        put_str_column(py, &nested, "outcome", &ended, outcomes())?;
        put_columns(
            py,
            &nested,
            &ended,
            summaries.iter().map(|s| s.map(summary_fields)).collect(),
        )?;
        dict.set_item("summary", nested)?;
        dict.set_item("_summary", PyArray1::from_slice(py, &ended))?;
    }
    Ok(dict)
}
