//! Recipes: the defaults behind `explorer train` (and a named choice of `explorer
//! experiment`). A recipe fixes everything around the learner that is not the game itself:
//! the algorithm, its preset, the observation blocks, the learner-side search bonus, the
//! decision interval and reward scale, and the training length. Every option given on the
//! command line overrides the recipe's value for it; `--algo` alone changes only the learner.
//!
//! - `ours` (the default of `explorer train`): our best recipe, measured in docs/RESULTS.md.
//! - `paper` (the default of `explorer experiment`): the paper's protocol — every cycle is a
//!   decision, the paper's 9-value observation `S_t(pre)` (Eq. 8), the game's reward alone,
//!   7,500 training episodes — with the `standard` preset: Stable-Baselines3's PPO structure
//!   for PPO (CLIP) and PPO (KL), our `fast` settings for the learners without a standard
//!   twin yet (`--preset paper` gives Table 2's).

use crate::{ProtocolError, Result};
use explorer_learn::decision::DecisionConfig;
use explorer_learn::decision::{ActionFrame, RewardScale};
use explorer_learn::game::LearnerSide;
use explorer_learn::preset::{Algo, Preset};
use explorer_learn::session::Validation;

fn usage(message: impl Into<String>) -> ProtocolError {
    ProtocolError::usage(message)
}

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
    type Err = ProtocolError;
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
                preset: Preset::Standard,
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

/// The options a recipe sets, as `explorer train` and `explorer experiment` take them
/// (`--preset`, `--obs`, `--search-bonus`, `--win-bonus`, `--decision-interval`,
/// `--reward-scale`, `--actions`, `--validate-every`, `--validation-games`): each one left
/// out (`None`) takes the recipe's value.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecipeOptions {
    /// Hyper-parameter preset: `paper` (Table 2) or `fast`.
    pub preset: Option<String>,
    /// Observation blocks, e.g. `paper` or `pos,vel,ahead,track,time` (`grid` with a model).
    pub obs: Option<String>,
    /// Exploration reward per 3 km search cell's worth of newly searched area (0: off).
    pub search_bonus: Option<f64>,
    /// Extra reward on the ramming step (0: off).
    pub win_bonus: Option<f64>,
    /// Seconds of game time per decision, or `cycle`.
    pub decision_interval: Option<String>,
    /// `cycle` or `second`.
    pub reward_scale: Option<String>,
    /// `world` or `velocity`.
    pub actions: Option<String>,
    /// Validate every this many training episodes (0: never).
    pub validate_every: Option<u64>,
    /// Validation games each time.
    pub validation_games: Option<u64>,
}

impl RecipeOptions {
    /// The preset: the option's, else `recipe`'s.
    pub fn preset(&self, recipe: &Recipe) -> Result<Preset> {
        match &self.preset {
            Some(p) => Ok(p.parse()?),
            None => Ok(recipe.preset),
        }
    }

    /// The observation text: the option's, else `recipe`'s.
    pub fn obs<'a>(&'a self, recipe: &'a Recipe) -> &'a str {
        self.obs.as_deref().unwrap_or(recipe.obs)
    }

    /// What the learner side adds to the game: the options', else `recipe`'s, validated.
    /// With the grid observation (`grid`) the recipe's search bonus is left out: the
    /// bonus needs the game's search memory, which the grid block replaces.
    pub fn learner_side(&self, recipe: &Recipe, grid: bool) -> Result<LearnerSide> {
        let recipe_bonus = if grid { 0.0 } else { recipe.search_bonus };
        Ok(LearnerSide {
            search_bonus: check_bonus("--search-bonus", self.search_bonus.unwrap_or(recipe_bonus))?,
            win_bonus: check_bonus("--win-bonus", self.win_bonus.unwrap_or(recipe.win_bonus))?,
            decision: DecisionConfig {
                interval_s: match &self.decision_interval {
                    Some(t) => parse_decision_interval(t)?,
                    None => recipe.decision_interval_s,
                },
                reward_scale: match &self.reward_scale {
                    Some(t) => t.parse()?,
                    None => recipe.reward_scale,
                },
                actions: match &self.actions {
                    Some(t) => t.parse()?,
                    None => recipe.actions,
                },
            },
        })
    }

    /// The checkpoint selection: the options', else `recipe`'s.
    pub fn validation(&self, recipe: &Recipe) -> Result<Option<Validation>> {
        recipe.validation(self.validate_every, self.validation_games)
    }
}

/// Checks a bonus given as `flag`: finite and ≥ 0.
pub fn check_bonus(flag: &str, bonus: f64) -> Result<f64> {
    if bonus.is_finite() && bonus >= 0.0 {
        Ok(bonus)
    } else {
        Err(usage(format!(
            "{flag} {bonus}: give a reward of 0 or more (0 turns it off)"
        )))
    }
}

/// Parses `--decision-interval`: `cycle` (every cycle) or a number of seconds.
pub fn parse_decision_interval(text: &str) -> Result<Option<f64>> {
    match text.trim() {
        "cycle" => Ok(None),
        t => t.parse::<f64>().map(Some).map_err(|_| {
            usage(format!(
                "--decision-interval {t}: give seconds of game time (e.g. 1 or 0.5) or `cycle`"
            ))
        }),
    }
}
