//! The paper's experiment protocol (§5.3) as a library: what `explorer experiment` and
//! `explorer report` run, and what the Python bindings (and so a Ray cluster) call.
//!
//! - [`recipe`]: the named defaults of a run (ours, the paper's) and the options that override
//!   them;
//! - [`mod@env`]: [`env::TrainEnv`], the one environment factory of training, evaluation,
//!   experiments and replays (the game's observation or the grid-cell block, the learner
//!   side, the decision interval);
//! - [`run_config`]: a training run's `config.json`;
//! - [`spec`]: an experiment's settings (`experiment.json`) and its cells as typed values;
//! - [`overlay`]: several run folders' curves in one picture (`explorer plot`);
//! - [`curves`]: a run folder's `curves.png` (win rate, return, length, loss against steps);
//! - [`cell`]: one cell from start to end — train on its episode stream, test the frozen
//!   policy, `episodes.csv` and `cell.json` — with a progress callback;
//! - [`experiment`]: the folder of an experiment — create, plan, resume, the status of every
//!   cell, and the cells run in parallel;
//! - [`report`]: Table 3 and Figures 7–8 from whatever cells are finished.
//!
//! Nothing here parses a command line or draws a progress bar: the binary does both.
#![deny(missing_docs)]

pub mod cell;
pub mod curves;
pub mod env;
pub mod experiment;
pub mod overlay;
pub mod recipe;
pub mod report;
pub mod run_config;
pub mod spec;

use explorer_game::ConfigError;
use explorer_grid::GridError;
use explorer_learn::LearnError;
use std::path::Path;

/// Errors of the protocol.
#[derive(Debug, thiserror::Error)]
pub enum ProtocolError {
    /// A bad option or input: what is wrong and how to fix it (the binary exits with 2).
    #[error("{0}")]
    Usage(String),
    /// A game setting is invalid.
    #[error(transparent)]
    Game(#[from] ConfigError),
    /// The learners failed (or refused a setting).
    #[error(transparent)]
    Learn(#[from] LearnError),
    /// The grid-cell model failed.
    #[error(transparent)]
    Grid(#[from] GridError),
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        cause: std::io::Error,
    },
    /// A file's content is not what the protocol wrote.
    #[error("{path}: {what}")]
    Malformed {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
    /// A figure could not be drawn.
    #[error("drawing {path}: {what}")]
    Figure {
        /// The figure's file.
        path: String,
        /// What failed.
        what: String,
    },
}

impl ProtocolError {
    /// A [`ProtocolError::Usage`].
    pub fn usage(message: impl Into<String>) -> Self {
        ProtocolError::Usage(message.into())
    }

    /// A [`ProtocolError::Io`] for `path`.
    pub fn io(path: &Path, cause: std::io::Error) -> Self {
        ProtocolError::Io {
            path: path.display().to_string(),
            cause,
        }
    }

    /// A [`ProtocolError::Malformed`] for `path`.
    pub fn malformed(path: &Path, what: impl std::fmt::Display) -> Self {
        ProtocolError::Malformed {
            path: path.display().to_string(),
            what: what.to_string(),
        }
    }

    /// Whether the error is about the user's input (a bad option or setting), not a failure.
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            ProtocolError::Usage(_)
                | ProtocolError::Game(_)
                | ProtocolError::Learn(LearnError::Config { .. })
                | ProtocolError::Grid(GridError::Config { .. })
        )
    }
}

impl From<explorer_learn::adapters::env::EnvError> for ProtocolError {
    fn from(e: explorer_learn::adapters::env::EnvError) -> Self {
        ProtocolError::Learn(LearnError::Env(e))
    }
}

/// The protocol's results.
pub type Result<T, E = ProtocolError> = std::result::Result<T, E>;

/// Writes `value` as pretty JSON to `path` atomically.
pub fn write_json_atomic(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let mut text =
        serde_json::to_string_pretty(value).map_err(|e| ProtocolError::malformed(path, e))?;
    text.push('\n');
    write_atomic(path, text.as_bytes())
}

/// Writes `bytes` to `path` atomically, creating its folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| ProtocolError::io(dir, e))?;
    }
    Ok(explorer_learn::training::run_folder::write_atomic(
        path, bytes,
    )?)
}

/// Reads a JSON file written by the protocol.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| ProtocolError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| ProtocolError::malformed(path, e))
}
