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
use explorer_game::RewardKind;
use explorer_learn::adapters::decision::DecisionConfig;
use explorer_learn::adapters::decision::{ActionFrame, RewardScale};
use explorer_learn::adapters::game::LearnerSide;
use explorer_learn::preset::{Algo, Preset};
use explorer_learn::training::session::Validation;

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
    /// Learner-side extra reward on the ramming step, by the game's tracking reward.
    pub win_bonus: RewardBonus,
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

/// A learner-side bonus that depends on the game's tracking reward (R, R′, R″).
///
/// The recipe's win bonus is one: R (distance) and R″ (pure) pay almost as much for every
/// step in radar range as for the ramming step's approach (R″ exactly the same anywhere in
/// range, R within 0.2 of it), so a policy that circles in range until the episode ends
/// earns nearly what ramming earns, and some do (the `track` outcome). A bonus of 100 on the
/// ramming step, beside the game's own 100, makes ramming worth twice the whole discounted
/// stream of in-range rewards (at most `1/(1 − γ) = 100` per-second rewards). R′ (facing)
/// pays for pointing at the station, which is what ramming needs: there the bonus only made
/// wins slower (docs/RESULTS.md, session 9).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardBonus {
    /// With R (Eq. 4).
    pub distance: f64,
    /// With R′ (Eq. 9).
    pub facing: f64,
    /// With R″ (Eq. 10).
    pub pure: f64,
}

impl RewardBonus {
    /// No bonus with any reward.
    pub const NONE: RewardBonus = RewardBonus {
        distance: 0.0,
        facing: 0.0,
        pure: 0.0,
    };

    /// The bonus with `reward`.
    pub fn of(&self, reward: RewardKind) -> f64 {
        match reward {
            RewardKind::Distance => self.distance,
            RewardKind::Facing => self.facing,
            RewardKind::Pure => self.pure,
        }
    }

    /// Whether every reward gets the same bonus.
    pub fn is_uniform(&self) -> bool {
        self.distance == self.facing && self.facing == self.pure
    }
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
                win_bonus: RewardBonus {
                    distance: 100.0,
                    facing: 0.0,
                    pure: 100.0,
                },
                decision_interval_s: Some(1.0),
                reward_scale: RewardScale::Second,
                actions: ActionFrame::Velocity,
                episodes: 5000,
                validate_every: 500,
                validation_games: 1000,
            },
            RecipeName::Paper => Self {
                name,
                algo: Algo::PpoClip,
                preset: Preset::Standard,
                obs: "paper",
                search_bonus: 0.0,
                win_bonus: RewardBonus::NONE,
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

    /// What the learner side adds to a game of tracking reward `reward`: the options', else
    /// `recipe`'s, validated. The search bonus comes from the game's own search memory, so it
    /// is the same with or without the `grid` block in the observation.
    pub fn learner_side(&self, recipe: &Recipe, reward: RewardKind) -> Result<LearnerSide> {
        let recipe_bonus = recipe.search_bonus;
        let win_bonus = self.win_bonus.unwrap_or(recipe.win_bonus.of(reward));
        Ok(LearnerSide {
            search_bonus: check_bonus("--search-bonus", self.search_bonus.unwrap_or(recipe_bonus))?,
            win_bonus: check_bonus("--win-bonus", win_bonus)?,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Our recipe's win bonus follows the reward (R and R″ get it, R′ does not), the paper's
    /// has none, and `--win-bonus` replaces it for every reward.
    #[test]
    fn the_win_bonus_follows_the_reward_unless_given() {
        let ours = Recipe::of(RecipeName::Ours);
        let none = RecipeOptions::default();
        let bonus =
            |o: &RecipeOptions, r: &Recipe, reward| o.learner_side(r, reward).unwrap().win_bonus;
        assert_eq!(bonus(&none, &ours, RewardKind::Distance), 100.0);
        assert_eq!(bonus(&none, &ours, RewardKind::Facing), 0.0);
        assert_eq!(bonus(&none, &ours, RewardKind::Pure), 100.0);
        let paper = Recipe::of(RecipeName::Paper);
        for reward in [RewardKind::Distance, RewardKind::Facing, RewardKind::Pure] {
            assert_eq!(bonus(&none, &paper, reward), 0.0);
        }
        let given = RecipeOptions {
            win_bonus: Some(7.0),
            ..RecipeOptions::default()
        };
        for reward in [RewardKind::Distance, RewardKind::Facing, RewardKind::Pure] {
            assert_eq!(bonus(&given, &ours, reward), 7.0);
        }
        assert!(!ours.win_bonus.is_uniform() && paper.win_bonus.is_uniform());
    }
}
