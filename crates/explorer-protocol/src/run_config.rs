//! A training run's `config.json`: everything that defines the run, written by `explorer
//! train` and by every learner cell of an experiment, read back by `--resume`, `eval`,
//! `render` and `watch`.

use crate::recipe::RecipeName;
use crate::{ProtocolError, Result};
use explorer_game::GameConfig;
use explorer_learn::adapters::game::LearnerSide;
use explorer_learn::preset::{AlgoConfig, Preset};
use explorer_learn::training::run_folder::CONFIG_FILE;
use explorer_learn::training::session::Validation;
use std::path::Path;

/// The grid-cell network of a run with the `grid` block, as `config.json` records it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridModelRecord {
    /// The network's settings (those of `explorer grid train`).
    pub config: explorer_grid::GridConfig,
    /// The model seed.
    pub seed: u64,
    /// Optimiser steps it was trained for.
    pub steps: u64,
}

impl GridModelRecord {
    /// The record of `model`.
    pub fn of(model: &explorer_grid::GridModel) -> Self {
        Self {
            config: model.config.clone(),
            seed: model.seed,
            steps: model.training.steps,
        }
    }
}

/// Everything that defines a run, saved as `config.json`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunConfig {
    /// The game.
    pub game: GameConfig,
    /// The learner's resolved settings.
    pub learn: AlgoConfig,
    /// The preset the settings came from.
    pub preset: Preset,
    /// Run seed.
    pub seed: u64,
    /// Training episodes.
    pub episodes: u64,
    /// The run's budget of environment steps (`explorer train --max-steps`): training
    /// stops at the first episode boundary at or after it (none: the episodes alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steps: Option<u64>,
    /// Checkpoint interval in episodes.
    pub checkpoint_every: u64,
    /// The `explorer` version that wrote the file.
    pub version: String,
    /// Whether the observation has the `grid` block (the model is the run folder's
    /// `grid-model.safetensors`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub grid: bool,
    /// Which grid-cell network computes the `grid` block: its settings, seed and optimiser
    /// steps, which determine its weights bit for bit (grid training is deterministic and
    /// resumes exactly). Absent without the grid block and in runs of earlier versions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grid_model: Option<GridModelRecord>,
    /// What the learner side adds to the game: search and win bonuses, the decision
    /// interval, reward scale and action frame (`search_bonus`, `win_bonus` and `decision`
    /// in the file; defaults: none, every cycle, the game's rewards and actions). Eval,
    /// render and watch replay it.
    #[serde(flatten)]
    pub side: LearnerSide,
    /// Checkpoint selection on validation games (none: the last checkpoint is the policy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<Validation>,
    /// The recipe the defaults came from (`explorer train --recipe`; none for runs of
    /// `explorer experiment` and of versions before recipes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recipe: Option<RecipeName>,
    /// The run's id, drawn when it was created and written into every checkpoint: a
    /// checkpoint of another run is refused by it. Runs of older versions have none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_id: Option<String>,
}

impl RunConfig {
    /// Reads `DIR/config.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(CONFIG_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            let why = format!("{e} (is it a training run folder?)");
            ProtocolError::io(&path, std::io::Error::new(e.kind(), why))
        })?;
        serde_json::from_str(&text).map_err(|e| ProtocolError::malformed(&path, e))
    }

    /// Writes `DIR/config.json` atomically.
    pub fn save(&self, dir: &Path) -> Result<()> {
        crate::write_json_atomic(&dir.join(CONFIG_FILE), self)
    }
}
