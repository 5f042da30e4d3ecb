//! `explorer_gym._explorer.VecEnv`: the native batch behind `explorer_gym.VectorEnv`.
//!
//! A step copies the actions out of one numpy array, steps every environment with the
//! GIL released (on `threads` threads), and returns numpy arrays; the Gymnasium infos,
//! including `final_obs` and `final_info` of the environments that finished (same-step
//! autoreset, see `explorer_game::vec_env`), are built here without Python loops.

use explorer_game::{BatchError, StepInfo, VecEnv};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::{GameArgs, value_error};
use crate::env::describe;
use crate::info::batch_infos;

/// A batch of Explorer environments stepped natively (same-step autoreset).
#[pyclass(module = "explorer_gym._explorer", name = "VecEnv")]
pub struct PyVecEnv {
    inner: VecEnv,
    actions: Vec<[f64; 2]>,
}

type Batch<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
);

impl PyVecEnv {
    fn observations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        let (n, d) = (self.inner.num_envs(), self.inner.obs_dim());
        PyArray1::from_slice(py, self.inner.obs())
            .reshape([n, d])
            .expect("the batch holds num_envs x obs_dim values")
    }

    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let infos: Vec<Option<&StepInfo>> = self.inner.infos().iter().map(Some).collect();
        batch_infos(py, &infos)
    }
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (num_envs, seed=0, threads=1, level=0, reward="facing", obs="paper",
                        bodies="table1", collision="swept", track_end_cycles=None,
                        spawn_distance=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        num_envs: usize,
        seed: u64,
        threads: usize,
        level: i64,
        reward: &str,
        obs: &str,
        bodies: &str,
        collision: &str,
        track_end_cycles: Option<i64>,
        spawn_distance: Option<(f64, f64)>,
    ) -> PyResult<Self> {
        let config = GameArgs {
            level,
            reward,
            obs,
            bodies,
            collision,
            track_end_cycles,
            spawn_distance,
        }
        .config()?;
        // Bounds, so that a typo cannot take the machine down (issue 17): about 1 KB an
        // environment, and a few threads per core.
        const MAX_ENVS: usize = 1_000_000;
        if num_envs == 0 || num_envs > MAX_ENVS {
            return Err(value_error(format!(
                "invalid argument `num_envs`: {num_envs}; give 1 to {MAX_ENVS} environments (about 1 KB each)"
            )));
        }
        let max_threads = 4 * std::thread::available_parallelism().map_or(1, |c| c.get());
        if threads > max_threads {
            return Err(value_error(format!(
                "invalid argument `threads`: {threads}; at most {max_threads} on this machine (4 per core)"
            )));
        }
        let inner = VecEnv::new(&config, num_envs, seed, threads)
            .map_err(|e| value_error(format!("invalid argument `{}`: {}", e.field, e.message)))?;
        Ok(Self {
            inner,
            actions: vec![[0.0; 2]; num_envs],
        })
    }

    /// Reset every environment (environment `i` gets seed `seed + i`; None continues
    /// each stream): `(obs, infos)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        self.inner.reset(seed);
        Ok((self.observations(py), self.infos(py)?))
    }

    /// Step with `actions`, a float64 array `(num_envs, 2)`:
    /// `(obs, rewards, terminated, truncated, infos)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Batch<'py>> {
        let n = self.inner.num_envs();
        let a = actions.as_array();
        if a.shape() != [n, 2] {
            return Err(value_error(format!(
                "actions have shape {:?}; expected ({n}, 2), one (rotation, pitch) pair per \
                 environment",
                a.shape()
            )));
        }
        for (slot, row) in self.actions.iter_mut().zip(a.rows()) {
            *slot = [row[0], row[1]];
        }
        let inner = &mut self.inner;
        let actions = &self.actions;
        py.detach(|| inner.step(actions))
            .map_err(|e: BatchError| value_error(e))?;

        let infos = self.infos(py)?;
        let finals: Vec<Option<&StepInfo>> = (0..n).map(|i| self.inner.final_info(i)).collect();
        if finals.iter().any(Option::is_some) {
            let final_obs: Vec<Py<PyAny>> = (0..n)
                .map(|i| match self.inner.final_obs(i) {
                    Some(o) => PyArray1::from_slice(py, o).into_any().unbind(),
                    None => py.None(),
                })
                .collect();
            let mask: Vec<bool> = finals.iter().map(Option::is_some).collect();
            infos.set_item("final_obs", PyArray1::from_vec(py, final_obs))?;
            infos.set_item("_final_obs", PyArray1::from_slice(py, &mask))?;
            infos.set_item("final_info", batch_infos(py, &finals)?)?;
            infos.set_item("_final_info", PyArray1::from_slice(py, &mask))?;
        }
        Ok((
            self.observations(py),
            PyArray1::from_slice(py, self.inner.rewards()),
            PyArray1::from_slice(py, self.inner.terminated()),
            PyArray1::from_slice(py, self.inner.truncated()),
            infos,
        ))
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    /// Number of threads stepping the batch.
    #[getter]
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    /// Number of observation values per environment.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    /// Lower and upper bounds of the observation values.
    #[getter]
    fn obs_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        self.inner.envs()[0].config().observation.bounds()
    }

    /// Episode length `T` in steps.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.inner.envs()[0].settings().max_steps
    }

    /// The game configuration as text.
    #[getter]
    fn config(&self) -> String {
        describe(self.inner.envs()[0].config())
    }
}
