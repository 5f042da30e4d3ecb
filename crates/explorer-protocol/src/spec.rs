//! An experiment's settings (`experiment.json`) and its cells.
//!
//! A **cell** is one (reward, level, player, seed). Its episode stream is fixed by the seed:
//! episode `e` resets the game with `derive_seed(seed, e)` whoever plays it, so every player
//! of a seed meets the same games. A learner trains on episodes `0..train` and then plays
//! `train..episodes` with its frozen, deterministic policy; the Random agent and the scripted
//! Expert play all of them (their `train` rows are the same kind of games, not learning).

use crate::recipe::{Recipe, RecipeName, RecipeOptions, RewardBonus};
use crate::{ProtocolError, Result};
use explorer_game::{Bodies, CollisionMode, GameConfig, Level, ObsSpec, RewardKind};
use explorer_learn::adapters::game::LearnerSide;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::training::session::Validation;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The settings file of an experiment folder.
pub const EXPERIMENT_FILE: &str = "experiment.json";

/// What plays a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Player {
    /// The paper's Random agent.
    Random,
    /// The scripted Expert.
    Expert,
    /// A learning algorithm.
    Learner(Algo),
}

impl Player {
    /// Every player of the paper's Table 3, in its order (the default of `--algos`; TD3,
    /// which the paper does not have, is named to play).
    pub const ALL: [Player; 7] = [
        Player::Random,
        Player::Expert,
        Player::Learner(Algo::Ddpg),
        Player::Learner(Algo::Sac),
        Player::Learner(Algo::A3c),
        Player::Learner(Algo::PpoKl),
        Player::Learner(Algo::PpoClip),
    ];

    /// The name used in folders, files and options (`random`, `expert`, `ppo-kl`, …).
    pub fn name(self) -> &'static str {
        match self {
            Player::Random => "random",
            Player::Expert => "expert",
            Player::Learner(a) => a.name(),
        }
    }

    /// The name in tables and legends, as the paper writes it (`PPO(KL)`, …).
    pub fn display_name(self) -> &'static str {
        match self {
            Player::Random => "Random",
            Player::Expert => "Expert",
            Player::Learner(a) => explorer_learn::registry::entry(a).title,
        }
    }
}

impl std::str::FromStr for Player {
    type Err = ProtocolError;
    fn from_str(s: &str) -> Result<Player> {
        Ok(match s.trim() {
            "random" => Player::Random,
            "expert" => Player::Expert,
            other => Player::Learner(other.parse()?),
        })
    }
}

impl std::fmt::Display for Player {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl Serialize for Player {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Player {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Player, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// The settings of an experiment (`experiment.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExperimentSpec {
    /// Levels.
    pub levels: Vec<u8>,
    /// Reward functions.
    pub rewards: Vec<RewardKind>,
    /// Players (random, expert, learners).
    pub algos: Vec<Player>,
    /// Episodes per cell.
    pub episodes: u64,
    /// Training episodes per cell.
    pub train: u64,
    /// Learner preset.
    pub preset: Preset,
    /// Body preset name.
    pub bodies: String,
    /// Collision mode.
    pub collision: CollisionMode,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Training budget per learner cell, minutes (none: train all `train` episodes).
    #[serde(default)]
    pub train_minutes: Option<f64>,
    /// Training budget per learner cell, environment steps (decisions): a learner trains
    /// `train` episodes or until this many steps, whichever ends first (none: no step
    /// budget). Unlike minutes, the same on every machine.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train_steps: Option<u64>,
    /// The learners' observation (experiments before this field used `paper`).
    #[serde(default)]
    pub obs: ObsSpec,
    /// Settings replaced in every learner's preset (`NAME=VALUE`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub settings: Vec<String>,
    /// What the learners' environment adds to the game (`search_bonus`, `win_bonus`,
    /// `decision` in the file).
    #[serde(flatten)]
    pub side: LearnerSide,
    /// The recipe's win bonus by tracking reward where it differs between rewards and
    /// `--win-bonus` was not given ([`crate::recipe::RewardBonus`]); it replaces
    /// `side.win_bonus` cell by cell ([`ExperimentSpec::side_for`]). Experiments before it:
    /// none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub win_bonus_by_reward: Option<RewardBonus>,
    /// Checkpoint selection on validation games (none: the last checkpoint is tested).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<Validation>,
    /// The recipe the defaults came from (experiments before recipes: `paper`).
    #[serde(default = "paper_recipe")]
    pub recipe: RecipeName,
    /// The `explorer` version that created the experiment.
    pub version: String,
    /// The experiment's id, drawn when it is created and written into every cell's files, so
    /// that a cell folder copied from another experiment is refused, never merged
    /// (experiments before it: none, and no check).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub id: Option<String>,
}

fn paper_recipe() -> RecipeName {
    RecipeName::Paper
}

/// One cell of an experiment.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Cell {
    /// Reward function.
    pub reward: RewardKind,
    /// Level.
    pub level: u8,
    /// Who plays.
    pub algo: Player,
    /// Seed.
    pub seed: u64,
}

impl Cell {
    /// The cell's key: its folder name, e.g. `facing-l0-ppo-clip-s1`.
    pub fn id(&self) -> String {
        format!(
            "{}-l{}-{}-s{}",
            self.reward.name(),
            self.level,
            self.algo.name(),
            self.seed
        )
    }
}

/// The options of an experiment, as `explorer experiment` (and the Python driver) take them:
/// each left out (`None`) takes its default, given in its doc.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExperimentOptions {
    /// Levels, comma-separated (default `0,1,2,3`).
    pub levels: Option<String>,
    /// Reward functions, comma-separated (default `distance,facing,pure`).
    pub rewards: Option<String>,
    /// Players, comma-separated (default every one:
    /// `random,expert,ddpg,sac,a3c,ppo-kl,ppo-clip`).
    pub algos: Option<String>,
    /// Episodes per cell (default 10,000, the paper's).
    pub episodes: Option<u64>,
    /// Of which the first this many train (default 7,500, the paper's).
    pub train: Option<u64>,
    /// The learners' recipe: `paper` (default) or `ours`.
    pub recipe: Option<String>,
    /// What overrides the recipe.
    #[serde(flatten)]
    pub recipe_options: RecipeOptions,
    /// Settings replaced in every learner's preset, `NAME=VALUE`.
    pub settings: Vec<String>,
    /// Body sizes: `table1` (default) or `reference`.
    pub bodies: Option<String>,
    /// Ramming test: `swept` (default) or `discrete`.
    pub collision: Option<String>,
    /// Seeds, comma-separated (default `1`).
    pub seeds: Option<String>,
    /// A training budget per learner cell, minutes of training wall time.
    pub train_minutes: Option<f64>,
    /// A training budget per learner cell, environment steps.
    pub train_steps: Option<u64>,
    /// The tiny pipeline: levels 0,1, reward facing, every player, 40 episodes of which 30
    /// train, seed 1 (the options above that it sets are ignored).
    pub quick: bool,
}

/// A comma-separated list of `--{what}`, each value parsed; a value given twice is refused
/// (it would make two cells of one folder run at once).
fn list<T: PartialEq + std::fmt::Debug>(
    s: &str,
    what: &str,
    parse: impl Fn(&str) -> Result<T>,
) -> Result<Vec<T>> {
    let items: Vec<T> = s
        .split(',')
        .filter(|t| !t.trim().is_empty())
        .map(|t| parse(t.trim()))
        .collect::<Result<_>>()
        .map_err(|e| ProtocolError::usage(format!("--{what}: {e}")))?;
    if items.is_empty() {
        return Err(ProtocolError::usage(format!(
            "--{what} needs at least one value"
        )));
    }
    for (i, x) in items.iter().enumerate() {
        if items[..i].contains(x) {
            return Err(ProtocolError::usage(format!(
                "--{what} {s}: {x:?} is given twice; give each value once"
            )));
        }
    }
    Ok(items)
}

/// Every player, by name (the `--quick` list).
fn every_player() -> String {
    Player::ALL.map(Player::name).join(",")
}

/// The lists and counts that span an experiment's cells, validated.
struct CellAxes {
    /// Levels.
    levels: Vec<u8>,
    /// Reward functions.
    rewards: Vec<RewardKind>,
    /// Players.
    algos: Vec<Player>,
    /// Episodes per cell.
    episodes: u64,
    /// Training episodes per cell (fewer than `episodes`).
    train: u64,
    /// Seeds.
    seeds: Vec<u64>,
}

impl CellAxes {
    /// The cells' axes of `o`: `quick`'s own (refused beside any of them), or each option
    /// with its default. Every list is parsed and checked, and some episodes must be left to
    /// test.
    fn of(o: &ExperimentOptions) -> Result<Self> {
        let players = every_player();
        let replaced = [
            ("levels", o.levels.is_some()),
            ("rewards", o.rewards.is_some()),
            ("algos", o.algos.is_some()),
            ("episodes", o.episodes.is_some()),
            ("train", o.train.is_some()),
            ("seeds", o.seeds.is_some()),
        ];
        if let Some((name, _)) = replaced.iter().find(|(_, given)| o.quick && *given) {
            return Err(ProtocolError::usage(format!(
                "quick sets {name} itself (levels 0,1, reward facing, every player, 40 \
                 episodes of which 30 train, seed 1); leave {name} out, or leave quick out"
            )));
        }
        let (levels, rewards, algos, episodes, train, seeds) = if o.quick {
            ("0,1", "facing", players.as_str(), 40, 30, "1")
        } else {
            (
                o.levels.as_deref().unwrap_or("0,1,2,3"),
                o.rewards.as_deref().unwrap_or("distance,facing,pure"),
                o.algos.as_deref().unwrap_or(players.as_str()),
                o.episodes.unwrap_or(10_000),
                o.train.unwrap_or(7_500),
                o.seeds.as_deref().unwrap_or("1"),
            )
        };
        let levels = list(levels, "levels", |t| {
            let l: u8 = t.parse().map_err(|_| {
                ProtocolError::usage(format!("`{t}` is not a level (0, 1, 2 or 3)"))
            })?;
            Level::from_index(l).map_err(|e| ProtocolError::usage(e.message))?;
            Ok(l)
        })?;
        let rewards = list(rewards, "rewards", |t| {
            t.parse().map_err(|e: explorer_game::ConfigError| {
                ProtocolError::usage(format!("{} (distance, facing, pure)", e.message))
            })
        })?;
        let algos = list(algos, "algos", |t| t.parse())?;
        let seeds = list(seeds, "seeds", |t| {
            t.parse::<u64>()
                .map_err(|_| ProtocolError::usage(format!("`{t}` is not a seed (a whole number)")))
        })?;
        if episodes == 0 {
            return Err(ProtocolError::usage("--episodes must be at least 1"));
        }
        if train >= episodes {
            return Err(ProtocolError::usage(format!(
                "--train {train} leaves no test episodes of --episodes {episodes}: train on fewer"
            )));
        }
        Ok(CellAxes {
            levels,
            rewards,
            algos,
            episodes,
            train,
            seeds,
        })
    }
}

impl ExperimentSpec {
    /// A fingerprint (16 hex digits, FNV-1a of the canonical JSON) of every setting that
    /// decides a cell's result: the experiment without its cell lists (levels, rewards,
    /// players, seeds), its version and its id. Two experiments planned with the same
    /// settings share it, whatever cells they hold, so a cell of one may join the table of
    /// the other (`explorer report --cells`); a cell of another protocol cannot.
    pub fn settings_fingerprint(&self) -> String {
        let mut bare = self.clone();
        (bare.levels, bare.rewards, bare.algos, bare.seeds) = (vec![], vec![], vec![], vec![]);
        bare.version.clear();
        bare.id = None;
        let json = serde_json::to_string(&bare).expect("an experiment serialises");
        let hash = json.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        });
        format!("{hash:016x}")
    }

    /// The settings of `options`, validated (every error names the option and the fix).
    pub fn from_options(o: &ExperimentOptions) -> Result<Self> {
        let CellAxes {
            levels,
            rewards,
            algos,
            episodes,
            train,
            seeds,
        } = CellAxes::of(o)?;
        let recipe = Recipe::of(o.recipe.as_deref().unwrap_or("paper").parse()?);
        let ra = &o.recipe_options;
        let preset = ra.preset(&recipe)?;
        let obs_text = ra.obs(&recipe);
        let obs = ObsSpec::parse(obs_text).map_err(|e| {
            ProtocolError::usage(format!(
                "--obs {obs_text}: {} (`explorer experiment` runs the game's own blocks; train \
                 a grid-cell agent with `explorer train --obs grid`)",
                e.message
            ))
        })?;
        let side = ra.learner_side(&recipe, RewardKind::Facing)?;
        let win_bonus_by_reward =
            (ra.win_bonus.is_none() && !recipe.win_bonus.is_uniform()).then_some(recipe.win_bonus);
        let bodies = o.bodies.clone().unwrap_or_else(|| "table1".into());
        Bodies::preset(&bodies)
            .map_err(|e| ProtocolError::usage(format!("--bodies {bodies}: {}", e.message)))?;
        let collision = match &o.collision {
            Some(c) => c.parse()?,
            None => CollisionMode::default(),
        };
        let spec = ExperimentSpec {
            levels,
            rewards,
            algos,
            episodes,
            train,
            preset,
            bodies,
            collision,
            seeds,
            train_minutes: o.train_minutes,
            train_steps: o.train_steps,
            obs,
            settings: o.settings.clone(),
            side,
            win_bonus_by_reward,
            validation: ra.validation(&recipe)?,
            recipe: recipe.name,
            version: env!("CARGO_PKG_VERSION").to_string(),
            id: Some(format!("{:016x}", rand::random::<u64>())),
        };
        spec.check()?;
        Ok(spec)
    }

    /// What the learners' environment adds to a game of tracking reward `reward`.
    pub fn side_for(&self, reward: RewardKind) -> LearnerSide {
        let mut side = self.side;
        if let Some(bonus) = self.win_bonus_by_reward {
            side.win_bonus = bonus.of(reward);
        }
        side
    }

    /// Checks what the options cannot see alone: the decision interval fits every level's
    /// cycle, and every learner accepts the `--set` replacements.
    fn check(&self) -> Result<()> {
        for &level in &self.levels {
            let tau = Level::from_index(level)
                .map_err(|e| ProtocolError::usage(e.message))?
                .tau();
            self.side.decision.cycles(tau).map_err(|e| {
                ProtocolError::usage(format!("--decision-interval at level {level}: {e}"))
            })?;
        }
        for player in &self.algos {
            if let Player::Learner(a) = player {
                self.learner(*a)?;
            }
        }
        Ok(())
    }

    /// Every cell, reward-major (the order of Table 3).
    pub fn cells(&self) -> Vec<Cell> {
        let mut out = Vec::new();
        for &reward in &self.rewards {
            for &level in &self.levels {
                for &algo in &self.algos {
                    for &seed in &self.seeds {
                        out.push(Cell {
                            reward,
                            level,
                            algo,
                            seed,
                        });
                    }
                }
            }
        }
        out
    }

    /// The cell whose key ([`Cell::id`]) is `key`, with an error that lists a few keys.
    pub fn cell(&self, key: &str) -> Result<Cell> {
        let cells = self.cells();
        cells
            .iter()
            .find(|c| c.id() == key.trim())
            .copied()
            .ok_or_else(|| {
                let some: Vec<String> = cells.iter().take(3).map(Cell::id).collect();
                ProtocolError::usage(format!(
                    "--cell {key}: no such cell in this experiment ({} cells, e.g. {}; \
                     `plan.txt` lists them all)",
                    cells.len(),
                    some.join(", ")
                ))
            })
    }

    /// The game of a cell.
    pub fn game(&self, cell: &Cell) -> Result<GameConfig> {
        Ok(GameConfig {
            level: Level::from_index(cell.level)?,
            reward: cell.reward,
            collision: self.collision,
            bodies: Bodies::preset(&self.bodies)?,
            observation: self.obs.clone(),
            ..GameConfig::default()
        })
    }

    /// The settings of a learner: its preset with the experiment's `--set` replacements.
    ///
    /// A cell is deterministic, so that it gives the same result on any machine and when run
    /// again: A3C's "one worker per core" (`workers = 0`, both presets) is one worker here —
    /// the cores run other cells instead. `--set workers=N` keeps N workers, whose update
    /// order depends on thread timing.
    pub fn learner(&self, algo: Algo) -> Result<AlgoConfig> {
        let mut learn = AlgoConfig::preset(algo, self.preset).with_settings(&self.settings)?;
        if let AlgoConfig::A3c(a) = &mut learn
            && a.workers == 0
        {
            a.workers = 1;
        }
        learn.validate()?;
        Ok(learn)
    }

    /// Reads `DIR/experiment.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(EXPERIMENT_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            ProtocolError::usage(format!(
                "cannot read {} ({e}): is {} an experiment folder of `explorer experiment`?",
                path.display(),
                dir.display()
            ))
        })?;
        serde_json::from_str(&text).map_err(|e| ProtocolError::malformed(&path, e))
    }

    /// The options of `o` whose values differ from these stored settings, by flag name
    /// (options left out are not compared; `--quick` compares nothing it sets).
    pub fn conflicts(&self, o: &ExperimentOptions) -> Result<Vec<&'static str>> {
        let fresh = ExperimentSpec::from_options(o)?;
        let (a, b) = (self, &fresh);
        let ra = &o.recipe_options;
        let listed = !o.quick;
        let checks: [(&'static str, bool, bool); 18] = [
            (
                "--levels",
                listed && o.levels.is_some(),
                a.levels != b.levels,
            ),
            (
                "--rewards",
                listed && o.rewards.is_some(),
                a.rewards != b.rewards,
            ),
            ("--algos", listed && o.algos.is_some(), a.algos != b.algos),
            (
                "--episodes",
                listed && o.episodes.is_some(),
                a.episodes != b.episodes,
            ),
            ("--train", listed && o.train.is_some(), a.train != b.train),
            ("--seeds", listed && o.seeds.is_some(), a.seeds != b.seeds),
            ("--preset", ra.preset.is_some(), a.preset != b.preset),
            ("--bodies", o.bodies.is_some(), a.bodies != b.bodies),
            (
                "--collision",
                o.collision.is_some(),
                a.collision != b.collision,
            ),
            (
                "--train-minutes",
                o.train_minutes.is_some(),
                a.train_minutes != b.train_minutes,
            ),
            (
                "--train-steps",
                o.train_steps.is_some(),
                a.train_steps != b.train_steps,
            ),
            ("--obs", ra.obs.is_some(), a.obs != b.obs),
            ("--set", !o.settings.is_empty(), a.settings != b.settings),
            (
                "--search-bonus",
                ra.search_bonus.is_some(),
                a.side != b.side,
            ),
            ("--win-bonus", ra.win_bonus.is_some(), a.side != b.side),
            (
                "--decision-interval",
                ra.decision_interval.is_some(),
                a.side != b.side,
            ),
            (
                "--reward-scale",
                ra.reward_scale.is_some(),
                a.side != b.side,
            ),
            ("--actions", ra.actions.is_some(), a.side != b.side),
        ];
        let mut named: Vec<&'static str> = checks
            .iter()
            .filter(|(_, given, differs)| *given && *differs)
            .map(|(flag, _, _)| *flag)
            .collect();
        let validation_given = [ra.validate_every.is_some(), ra.validation_games.is_some()];
        for (flag, given) in ["--validate-every", "--validation-games"]
            .into_iter()
            .zip(validation_given)
        {
            if a.validation != b.validation && given {
                named.push(flag);
            }
        }
        if a.recipe != b.recipe && o.recipe.is_some() {
            named.push("--recipe");
        }
        Ok(named)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(levels: &str, bodies: &str) -> ExperimentSpec {
        let options = ExperimentOptions {
            levels: Some(levels.into()),
            bodies: Some(bodies.into()),
            ..ExperimentOptions::default()
        };
        ExperimentSpec::from_options(&options).unwrap()
    }

    #[test]
    fn the_settings_fingerprint_ignores_the_cells_and_the_id_but_not_the_protocol() {
        let (a, b) = (spec("3", "reference"), spec("0,3", "reference"));
        assert_ne!(a.id, b.id);
        assert_eq!(a.settings_fingerprint(), b.settings_fingerprint());
        assert_eq!(a.settings_fingerprint().len(), 16);
        assert_ne!(
            a.settings_fingerprint(),
            spec("3", "table1").settings_fingerprint()
        );
    }
}
