//! Recipes: the defaults behind `explorer train` (and a named choice of `explorer
//! experiment`). A recipe fixes everything around the learner that is not the game itself:
//! the algorithm, its preset, the observation blocks, the learner-side search bonus, the
//! decision interval and reward scale, and the training length. Every option given on the
//! command line overrides the recipe's value for it; `--algo` alone changes only the learner.
//!
//! - `ours` (the default of `explorer train`): our best recipe, measured in docs/RESULTS.md.
//! - `paper` (the default of `explorer experiment`): the paper's protocol — every cycle is a
//!   decision, the paper's 9-value observation `S_t(pre)` (Eq. 8), the game's reward alone,
//!   7,500 training episodes — with our `fast` hyper-parameters (`--preset paper` gives
//!   Table 2's).

use anyhow::Result;
use explorer_learn::decision::{ActionFrame, RewardScale};
use explorer_learn::preset::{Algo, Preset};
use explorer_learn::session::Validation;

use crate::usage::usage;

/// A named recipe.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RecipeName {
    /// Our best recipe.
    Ours,
    /// The paper's protocol.
    Paper,
}

impl std::str::FromStr for RecipeName {
    type Err = anyhow::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.trim() {
            "ours" => Ok(RecipeName::Ours),
            "paper" => Ok(RecipeName::Paper),
            other => Err(usage(format!(
                "unknown recipe `{other}`: use ours (our best recipe) or paper (the paper's \
                 protocol)"
            ))),
        }
    }
}

/// What a recipe sets.
#[derive(Clone, Debug, PartialEq)]
pub struct Recipe {
    /// Its name.
    pub name: RecipeName,
    /// The learner.
    pub algo: Algo,
    /// The learner's preset.
    pub preset: Preset,
    /// Observation blocks (`--obs`).
    pub obs: &'static str,
    /// Learner-side search bonus per newly swept cell.
    pub search_bonus: f64,
    /// Learner-side extra reward on the ramming step.
    pub win_bonus: f64,
    /// Seconds per decision (`None`: every cycle).
    pub decision_interval_s: Option<f64>,
    /// Scale of the per-cycle rewards in the learner's signal.
    pub reward_scale: RewardScale,
    /// The frame of the learner's actions.
    pub actions: ActionFrame,
    /// Training episodes.
    pub episodes: u64,
    /// Validate every this many training episodes (0: no checkpoint selection).
    pub validate_every: u64,
    /// Validation games each time.
    pub validation_games: u64,
}

/// The seed of the validation games of checkpoint selection (neither a training nor the
/// default test seed: the evaluation stream is salted by it).
pub const VALIDATION_SEED: u64 = 4242;

impl Recipe {
    /// The checkpoint selection of this recipe with the command line's overrides
    /// (`--validate-every 0` turns it off).
    pub fn validation(&self, every: Option<u64>, games: Option<u64>) -> Result<Option<Validation>> {
        let every = every.unwrap_or(self.validate_every);
        let games = games.unwrap_or(self.validation_games);
        if every == 0 {
            return Ok(None);
        }
        if games == 0 {
            return Err(usage(
                "--validation-games must be at least 1 (or --validate-every 0)",
            ));
        }
        Ok(Some(Validation {
            every,
            games,
            seed: VALIDATION_SEED,
        }))
    }
}

impl Recipe {
    /// The recipe of `name`.
    pub fn of(name: RecipeName) -> Self {
        match name {
            RecipeName::Ours => Self {
                name,
                algo: Algo::PpoClip,
                preset: Preset::Fast,
                obs: "pos,vel,ahead,track,time",
                search_bonus: 10.0,
                win_bonus: 0.0,
                decision_interval_s: Some(1.0),
                reward_scale: RewardScale::Second,
                actions: ActionFrame::Velocity,
                episodes: 5000,
                validate_every: 500,
                validation_games: 300,
            },
            RecipeName::Paper => Self {
                name,
                algo: Algo::PpoClip,
                preset: Preset::Fast,
                obs: "paper",
                search_bonus: 0.0,
                win_bonus: 0.0,
                decision_interval_s: None,
                reward_scale: RewardScale::Cycle,
                actions: ActionFrame::World,
                episodes: 7500,
                validate_every: 0,
                validation_games: 300,
            },
        }
    }
}
