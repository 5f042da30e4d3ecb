//! The experiment protocol (`explorer_protocol`) for Python: what a cluster driver needs to
//! plan an experiment folder, run one cell anywhere, and merge the report. Every function
//! takes and returns plain strings (paths, keys, JSON), so the Python side can ship them
//! between machines; the Ray driver is `explorer_gym.ray_experiment`.
//!
//! Errors: a bad option raises `ValueError` with the protocol's message (what is wrong and
//! the fix), anything else `RuntimeError`.

use explorer_protocol::ProtocolError;
use explorer_protocol::cell::{CellOutcome, run_cell as run_one};
use explorer_protocol::experiment::{self, Quiet};
use explorer_protocol::spec::{ExperimentOptions, ExperimentSpec};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use std::path::PathBuf;

fn py_err(e: ProtocolError) -> PyErr {
    if e.is_usage() {
        PyValueError::new_err(e.to_string())
    } else {
        PyRuntimeError::new_err(e.to_string())
    }
}

/// Opens the experiment folder `out` or, when it holds none, creates it from `options`
/// (a JSON object of `ExperimentOptions`: `levels`, `rewards`, `algos`, `episodes`, `train`,
/// `recipe`, `seeds`, `quick`, … as `explorer experiment` takes them). On an existing folder
/// the options that contradict its `experiment.json` are refused by name. Returns every
/// cell's key, in the order of Table 3.
#[pyfunction]
pub fn prepare_experiment(out: PathBuf, options: &str) -> PyResult<Vec<String>> {
    let options: ExperimentOptions = serde_json::from_str(options)
        .map_err(|e| PyValueError::new_err(format!("experiment options: {e}")))?;
    let spec = if out.join(explorer_protocol::spec::EXPERIMENT_FILE).exists() {
        experiment::open(&out, Some(&options)).map_err(py_err)?
    } else {
        let spec = ExperimentSpec::from_options(&options).map_err(py_err)?;
        experiment::create(&out, &spec).map_err(py_err)?;
        spec
    };
    Ok(spec.cells().iter().map(|c| c.id()).collect())
}

/// Where the cell `key` of the experiment in `out` stands: `finished`, `started` or `todo`.
#[pyfunction]
pub fn cell_status(out: PathBuf, key: &str) -> PyResult<&'static str> {
    let spec = ExperimentSpec::load(&out).map_err(py_err)?;
    let cell = spec.cell(key).map_err(py_err)?;
    Ok(experiment::status(&out, &cell).name())
}

/// Runs the cell `key` of the experiment in `out` to its end (a finished cell is left alone,
/// a started one resumes) and returns its `cell.json` as text. The GIL is released while it
/// runs.
#[pyfunction]
pub fn run_cell(py: Python<'_>, out: PathBuf, key: &str) -> PyResult<String> {
    let spec = ExperimentSpec::load(&out).map_err(py_err)?;
    let cell = spec.cell(key).map_err(py_err)?;
    let outcome = py
        .detach(|| run_one(&spec, &cell, &out, None, &mut |_| {}))
        .map_err(py_err)?;
    match outcome {
        CellOutcome::Finished(summary) => serde_json::to_string_pretty(&summary)
            .map_err(|e| PyRuntimeError::new_err(e.to_string())),
        CellOutcome::Stopped => Err(PyRuntimeError::new_err(format!(
            "cell {key} stopped before its end"
        ))),
    }
}

/// Writes `table3.md`, `summary.json`, `cells.jsonl` and the figures of the experiment in
/// `out` from the finished cells, and from the rows of the JSON-lines files `cells` whose
/// cells belong to it (`explorer report --cells`); returns `(files written, keys of the
/// cells not finished)`.
#[pyfunction]
#[pyo3(signature = (out, cells = None))]
pub fn write_report(
    py: Python<'_>,
    out: PathBuf,
    cells: Option<Vec<PathBuf>>,
) -> PyResult<(Vec<String>, Vec<String>)> {
    let cells = cells.unwrap_or_default();
    let report = py
        .detach(|| explorer_protocol::report::write_report(&out, &cells))
        .map_err(py_err)?;
    Ok((
        report
            .files
            .iter()
            .map(|p| p.display().to_string())
            .collect(),
        report.unfinished.iter().map(|c| c.id()).collect(),
    ))
}

/// Runs cells of the experiment in `out` on this machine, `jobs` at a time (all cells not
/// finished when `keys` is None); returns `(finished, failures)` with each failure as
/// `(key, error)`.
#[pyfunction]
#[pyo3(signature = (out, keys=None, jobs=1))]
pub fn run_cells(
    py: Python<'_>,
    out: PathBuf,
    keys: Option<Vec<String>>,
    jobs: usize,
) -> PyResult<(usize, Vec<(String, String)>)> {
    let spec = ExperimentSpec::load(&out).map_err(py_err)?;
    let cells = match keys {
        Some(keys) => keys
            .iter()
            .map(|k| spec.cell(k))
            .collect::<Result<Vec<_>, _>>()
            .map_err(py_err)?,
        None => spec.cells(),
    };
    let summary = py.detach(|| experiment::run_cells(&out, &spec, &cells, jobs, None, &Quiet));
    Ok((
        summary.finished,
        summary
            .failures
            .into_iter()
            .map(|(c, e)| (c.id(), e))
            .collect(),
    ))
}
