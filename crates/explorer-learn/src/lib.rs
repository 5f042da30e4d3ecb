//! Deep reinforcement learning for the Explorer game (§4 of You, Diao & Gao 2019): the
//! off-policy learners DDPG (§4.2.1, Eqs. 16–17) and SAC (§4.2.4, Eq. 22), the pieces every
//! learner shares (MLP builder, policy heads, replay memory, soft update Eq. 14, Adam,
//! gradient clipping), the training loop with metrics, checkpoints and resume, and the
//! evaluation of a frozen policy.
//!
//! Tensors and reverse-mode autograd come from burn 0.22 on its Flex CPU backend
//! (docs/DECISIONS.md). The learners see the game only through [`env::Environment`]; the
//! adapter lives in [`game`].
//!
//! Code map: [`nn`] (networks), [`optim`] (Adam, clipping, soft update), [`dist`] (tanh and
//! Gaussian heads), [`replay`] (memory, bootstrapping rule), [`noise`] (DDPG exploration),
//! [`common`] (shared settings and the [`common::Agent`] trait), [`ddpg`], [`sac`],
//! [`runner`] (train / evaluate / resume), [`checkpoint`] (files), [`preset`] (named settings).
#![deny(missing_docs)]

pub mod a3c;
pub mod bench;
pub mod checkpoint;
pub mod common;
pub mod ddpg;
pub mod dist;
pub mod env;
pub mod game;
pub mod nn;
pub mod noise;
pub mod onpolicy;
pub mod optim;
pub mod ppo;
pub mod preset;
pub mod replay;
pub mod runner;
pub mod sac;
pub mod session;

use std::path::Path;

/// Errors of the learning crate.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// A setting is invalid; `field` names it.
    #[error("invalid setting `{field}`: {message}")]
    Config {
        /// The offending field, dotted (e.g. `sac.actor_lr`).
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] env::EnvError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A checkpoint is missing or malformed.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
}

impl LearnError {
    /// A [`LearnError::Config`].
    pub fn config(field: impl Into<String>, message: impl Into<String>) -> Self {
        LearnError::Config {
            field: field.into(),
            message: message.into(),
        }
    }

    /// A [`LearnError::Io`] for `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        LearnError::Io {
            path: path.display().to_string(),
            source,
        }
    }
}
