//! Deep reinforcement learning for the Explorer game (§4 of You, Diao & Gao 2019): the five
//! learners of the paper's framework — DDPG (§4.2.1, Eqs. 16–17), PPO with the KL penalty or
//! the clipped objective (§4.2.2, Eqs. 18–19), A3C (§4.2.3, Eqs. 20–21) and SAC (§4.2.4,
//! Eq. 22) — the pieces they share, the training loops with metrics, checkpoints and resume,
//! and the evaluation of a frozen policy. [`training::session::train`] and [`training::session::load_agent`] are
//! the one entry point for every algorithm.
//!
//! All five learners run on the networks of [`explorer_nn`] (host MLPs and a GRU with their
//! backward passes written out, products by our own matrix kernel with one summation order
//! on every CPU); each learner's losses are checked in a test against central differences
//! written out in `f64` ([`explorer_nn::gradcheck`]). The learners see the game only through
//! [`adapters::env::Environment`]; the adapter lives in [`adapters::game`], the decision
//! interval in [`adapters::decision`].
//!
//! Code map, one folder per layer: [`algos`] (one file or folder per algorithm, reading beside
//! its paper section: [`algos::ddpg`], [`algos::ppo`], [`algos::a3c`], [`algos::sac`], and
//! [`algos::td3`] beyond the paper), [`common`] (what several learners share: the
//! [`common::Agent`] and [`common::OffPolicyAgent`] traits, settings, the replay memory, the
//! on-policy rollout buffer, GAE, exploration noise), [`training`] (the one training loop
//! [`training::trainer`], the entry point [`training::session`], the replay learners' family,
//! run folders, checkpoints, TensorBoard files, evaluation of a frozen policy, benches),
//! [`adapters`] (the [`adapters::env::Environment`] trait, the game as an environment with
//! its learner side, the decision interval), and at the top [`registry`] (every learner once:
//! its name, title, source, family, settings and colour) and [`preset`] (named settings).
#![deny(missing_docs)]

pub mod adapters;
pub mod algos;
pub mod common;
pub mod preset;
pub mod registry;
pub mod settings;
pub mod training;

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
    Env(#[from] adapters::env::EnvError),
    /// A file could not be read or written.
    #[error("{path}: {cause}")]
    Io {
        /// The file.
        path: String,
        /// The cause, shown in the message (not also as the error's source, which printed
        /// it twice).
        cause: std::io::Error,
    },
    /// A checkpoint is missing or malformed.
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    /// A worker thread stopped without an error of its own.
    #[error("worker: {0}")]
    Worker(String),
    /// Another process is writing the folder (it holds the folder's
    /// [`training::run_folder::FolderLock`]).
    #[error(
        "{dir} is being written by another process ({holder}); wait for it to finish, or \
         stop it first (its lock is released when it ends, however it ends)"
    )]
    Busy {
        /// The folder.
        dir: String,
        /// Who holds it, as its lock file says (`pid N`), or that it did not say yet.
        holder: String,
    },
}

impl From<explorer_nn::NnError> for LearnError {
    fn from(e: explorer_nn::NnError) -> Self {
        match e {
            explorer_nn::NnError::Io { path, cause } => LearnError::Io { path, cause },
            explorer_nn::NnError::Tensors(message) => LearnError::Checkpoint(message),
        }
    }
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
            cause: source,
        }
    }
}
