//! Python bindings of the Explorer game, the native half of the `explorer_gym` package.
//!
//! This extension module (`explorer_gym._explorer`) is deliberately thin: [`env::PyEnv`]
//! wraps one [`explorer_game::Env`] and [`vec_env::PyVecEnv`] wraps the batched
//! [`explorer_game::VecEnv`]. The Gymnasium classes (`explorer_gym.ExplorerEnv`,
//! `explorer_gym.VectorEnv`), their spaces, the seeding contract and the registration of
//! `Explorer-v0` live in the pure-Python half (`python/explorer_gym`).
//!
//! [`protocol`] exposes the experiment protocol (`explorer_protocol`) as plain functions on
//! paths, keys and JSON, for `explorer_gym.ray_experiment`.
//!
//! Errors: a bad setting, initial state or action raises `ValueError` with the game
//! crate's message; stepping a finished episode raises `RuntimeError`.
// The module docs are for the bindings' maintainers and name the private wrappers.
#![allow(rustdoc::private_intra_doc_links)]

mod config;
mod env;
mod info;
mod protocol;
mod render;
mod vec_env;

use pyo3::prelude::*;

/// The native module `explorer_gym._explorer`.
#[pymodule]
fn _explorer(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::PyEnv>()?;
    m.add_class::<vec_env::PyVecEnv>()?;
    m.add_function(wrap_pyfunction!(protocol::prepare_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(protocol::cell_status, m)?)?;
    m.add_function(wrap_pyfunction!(protocol::run_cell, m)?)?;
    m.add_function(wrap_pyfunction!(protocol::run_cells, m)?)?;
    m.add_function(wrap_pyfunction!(protocol::write_report, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RENDERER", render::RENDERER)?;
    m.add("FRAME_SHAPE", render::FRAME_SHAPE)?;
    Ok(())
}
