//! `explorer_gym._explorer.Env`: one Explorer game behind a Gymnasium-shaped interface.
//! The Python class `explorer_gym.ExplorerEnv` wraps it with spaces and seeding.

use explorer_game::{Env, GameConfig, InitialState, MapPoint, ResetOptions, StepError, StepInfo};
use numpy::PyArray1;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::{GameArgs, value_error};
use crate::info::info_dict;
use crate::render::Frames;

/// One Explorer environment (SPEC §4–13).
///
/// Args:
///     level: difficulty level 0–3 (cycle 1, 0.5, 0.2, 0.1 s).
///     reward: tracking reward, "distance" (Eq. 4), "facing" (Eq. 9) or "pure" (Eq. 10).
///     obs: observation preset ("paper", "kinematics") or block list ("pos,vel,target,track,time,search,goal").
///     bodies: body sizes, "table1" or "reference".
///     collision: ramming test, "swept" or "discrete".
///     track_end_cycles: also terminate after this many cycles in range (None: off).
///     spawn_distance: curriculum spawn (min_km, max_km) from the station (None: uniform).
///     render: keep a renderer for `render()`.
#[pyclass(module = "explorer_gym._explorer", name = "Env")]
#[derive(Clone)]
pub struct PyEnv {
    env: Env,
    frames: Option<Frames>,
}

/// Map a step error to the Python exception a caller expects.
pub fn step_error(err: StepError) -> PyErr {
    match err {
        StepError::NonFiniteAction(..) => value_error(err),
        StepError::EpisodeOver => PyRuntimeError::new_err(err.to_string()),
    }
}

fn observation<'py>(py: Python<'py>, env: &Env) -> Bound<'py, PyArray1<f32>> {
    let mut obs = vec![0.0; env.obs_dim()];
    env.write_observation(&mut obs);
    PyArray1::from_vec(py, obs)
}

type Triple = (f64, f64, f64);

/// An explicit start from Python: `((x, y, h), (phi, theta), (x_s, y_s, h_s), speed)`.
type Initial = (Triple, (f64, f64), Triple, Option<f64>);

#[pymethods]
impl PyEnv {
    #[new]
    #[pyo3(signature = (level=0, reward="facing", obs="paper", bodies="table1",
                        collision="swept", track_end_cycles=None, spawn_distance=None,
                        render=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        level: i64,
        reward: &str,
        obs: &str,
        bodies: &str,
        collision: &str,
        track_end_cycles: Option<i64>,
        spawn_distance: Option<(f64, f64)>,
        render: bool,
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
        let env = Env::new(&config).map_err(value_error)?;
        let frames = if render { Some(Frames::new()?) } else { None };
        Ok(Self { env, frames })
    }

    /// Start a new episode: `(obs, info)`. `seed` reseeds the game's generator (None
    /// continues its stream); `initial` is an explicit start
    /// `((x, y, h), (phi, theta), (x_s, y_s, h_s), speed or None)` in km and radians.
    #[pyo3(signature = (seed=None, initial=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        initial: Option<Initial>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, Bound<'py, PyDict>)> {
        let initial = initial.map(|(u, heading, s, speed)| InitialState {
            ucav: MapPoint::new(u.0, u.1, u.2),
            heading: [heading.0, heading.1],
            speed,
            station: MapPoint::new(s.0, s.1, s.2),
        });
        let info = self
            .env
            .reset(ResetOptions { seed, initial })
            .map_err(|e| value_error(format!("bad initial state: {e}")))?
            .1;
        if let Some(frames) = &mut self.frames {
            frames.reset(&self.env);
        }
        Ok((observation(py, &self.env), info_dict(py, &info)?))
    }

    /// Play one cycle: `(obs, reward, terminated, truncated, info)`. Finite actions
    /// outside [-1, 1] are clipped; NaN or infinity raises ValueError.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        a0: f64,
        a1: f64,
    ) -> PyResult<(
        Bound<'py, PyArray1<f32>>,
        f64,
        bool,
        bool,
        Bound<'py, PyDict>,
    )> {
        let t = self.env.step([a0, a1]).map_err(step_error)?;
        let (reward, terminated, truncated, info): (f64, bool, bool, StepInfo) =
            (t.reward, t.terminated, t.truncated, t.info);
        if let Some(frames) = &mut self.frames {
            frames.observe(&self.env);
        }
        Ok((
            observation(py, &self.env),
            reward,
            terminated,
            truncated,
            info_dict(py, &info)?,
        ))
    }

    /// The frame of the current state, a uint8 array (600, 1050, 3).
    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        match &mut self.frames {
            Some(frames) => frames.render(py, &self.env),
            None => Err(PyRuntimeError::new_err(
                "this environment was made without a renderer; pass render_mode=\"rgb_array\"",
            )),
        }
    }

    /// The full game state as a dict (positions in map coordinates and km, geocentric
    /// vectors in km, km/s, km/s²).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.env.state();
        let d = PyDict::new(py);
        let v3 = |v: explorer_game::MapPoint| (v.x, v.y, v.h);
        d.set_item("ucav", v3(s.ucav_map))?;
        d.set_item("position", s.ucav.position.to_array())?;
        d.set_item("velocity", s.ucav.velocity.to_array())?;
        d.set_item("acceleration", s.ucav.acceleration.to_array())?;
        d.set_item("axis", s.ucav.axis.to_array())?;
        d.set_item("planned", s.planned.to_array())?;
        d.set_item("station", v3(s.station_map))?;
        d.set_item("estimate", v3(s.estimate_map))?;
        d.set_item(
            "pdps_track",
            s.track
                .map(|t| (t.q, i64::from(t.hits), i64::from(t.misses))),
        )?;
        d.set_item("step", i64::from(s.step))?;
        d.set_item("cycles_in_range", i64::from(s.cycles_in_range))?;
        d.set_item("distance_travelled", s.distance_travelled)?;
        d.set_item("finished", s.finished)?;
        d.set_item("outcome", s.outcome.map(|o| o.name()))?;
        Ok(d)
    }

    /// An independent copy: same state, same random stream, same trail.
    fn __copy__(&self) -> Self {
        self.clone()
    }

    /// See `__copy__` (the game holds no Python objects).
    fn __deepcopy__(&self, _memo: &Bound<'_, PyAny>) -> Self {
        self.clone()
    }

    /// Number of observation values.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    /// Lower and upper bounds of the observation values (lists of float32 values).
    #[getter]
    fn obs_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        self.env.config().observation.bounds()
    }

    /// Episode length `T` in steps.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.env.settings().max_steps
    }

    /// Operating cycle τ, s.
    #[getter]
    fn tau(&self) -> f64 {
        self.env.settings().tau
    }

    /// The resolved game configuration as text (for logs and run records).
    #[getter]
    fn config(&self) -> String {
        describe(self.env.config())
    }
}

/// A one-line description of a configuration.
pub fn describe(c: &GameConfig) -> String {
    format!(
        "level={} reward={} obs={} bodies={} collision={} track_end_cycles={:?} spawn={:?}",
        c.level,
        c.reward,
        c.observation,
        c.bodies.preset_name().unwrap_or("custom"),
        c.collision,
        c.track_end_cycles,
        c.spawn
    )
}
