//! # Explorer — the grid-cell network
//!
//! The supervised path-integration network of the paper's §3.2 (after Banino et al. 2018,
//! the paper's ref. \[28\]) and the `grid` observation block it feeds to the learners
//! (Eq. 8): trajectories from the game's motion model ([`trajectory`]), place and
//! head-direction cell targets (Eq. 5, Eq. 6; [`cells`]), the LSTM → bottleneck → softmax
//! network and its loss (Eq. 7; [`network`]), training with BPTT over 200-step blocks
//! ([`train`]), the model file ([`model`]), evaluation against the box-centre and
//! dead-reckoning baselines ([`eval`]), rate maps and Banino's grid score ([`score`]), what
//! the altitude slices show (columns, layers, lattices; [`altitude`]), their pictures
//! ([`pictures`]) and the observation wrapper ([`features`]).
//!
//! The 2-D validation setting of issue 27 (after Banino et al. 2018 and Sorscher et al.
//! 2019) sits beside it: the square arena and its rat-like paths ([`arena`]), the place
//! codes ([`place_code`]), Sorscher et al.'s ReLU network ([`sorscher`]), its training and
//! scoring ([`arena_train`]) and pictures ([`arena_pictures`]), and Banino et al.'s LSTM (the
//! network above) trained and scored there ([`arena_lstm`]).
//!
//! The game crate knows nothing of this one: the grid block is the game's `pos,vel`
//! observation with 512 features appended here. Training computes Eq. 7's gradient on the host
//! ([`backprop`], products through the learning crate's `gemm`); inference runs in plain
//! `f32` loops, so the features of an environment do not depend on the batch it is stepped in.
#![deny(missing_docs)]

pub mod altitude;
pub mod arena;
pub mod arena_lstm;
pub mod arena_pictures;
pub mod arena_train;
pub mod backprop;
pub mod cells;
pub mod config;
pub mod eval;
pub mod features;
pub mod model;
pub mod network;
pub mod pictures;
pub mod place_code;
pub mod score;
pub mod sorscher;
pub mod train;
pub mod trajectory;

pub use config::{GridConfig, GridOptimizer, InputMode, SteeringConfig};
pub use features::{GridEnv, GridFeatures};
pub use model::GridModel;

use std::path::Path;

/// Errors of the grid-cell crate.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// A setting is invalid; `field` names it.
    #[error("invalid grid setting `{field}`: {message}")]
    Config {
        /// The offending field.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// A model file is missing or malformed.
    #[error("grid model: {0}")]
    Model(String),
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause, shown in the message (not also as the error's source, which printed
        /// it twice).
        cause: std::io::Error,
    },
    /// A picture could not be written.
    #[error("picture: {0}")]
    Picture(String),
}

impl GridError {
    /// A [`GridError::Config`].
    pub fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        GridError::Config {
            field: field.into(),
            message: message.into(),
        }
    }

    /// A [`GridError::Io`] for `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        GridError::Io {
            path: path.display().to_string(),
            cause: source,
        }
    }
}
