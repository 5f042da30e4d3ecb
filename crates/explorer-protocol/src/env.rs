//! The environment a learner trains and is tested on, built in one place for `train`,
//! `eval`, `experiment`, `render` and `watch`.

use crate::{ProtocolError, Result};
use explorer_game::GameConfig;
use explorer_grid::{GridEnv, GridModel};
use explorer_learn::adapters::decision::Held;
use explorer_learn::adapters::env::{EnvError, Environment, StepResult};
use explorer_learn::adapters::game::{GameEnv, LearnerSide};

/// The environment a learner trains and is tested on: the game's observation blocks or the
/// `grid` block (`--obs grid --grid-model FILE`: the game's `pos,vel` plus 512 grid
/// features), the learner's search bonus, and its decision interval and reward scale
/// ([`explorer_learn::adapters::decision`]). The one factory behind `train`, `eval`, `experiment`
/// and the trained policies of `render` and `watch`.
#[derive(Clone, Debug)]
pub struct TrainEnv(Held<GameOrGrid>);

/// The per-cycle environment under the decision interval.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)] // One per run; boxing would only add an indirection.
pub enum GameOrGrid {
    /// The game's observation blocks.
    Game(GameEnv),
    /// The game's blocks (starting with `pos,vel`) and the 512 grid features after them
    /// (`pos,vel,grid`: 518 values).
    Grid(GridEnv<GameEnv>),
}

impl TrainEnv {
    /// The game of `game`, with the grid block of `grid_model` if given, and everything
    /// `side` adds for the learner ([`explorer_learn::adapters::game::LearnerSide`]).
    pub fn new(
        game: &GameConfig,
        grid_model: Option<&GridModel>,
        side: &LearnerSide,
    ) -> Result<Self> {
        let settings = game.resolve()?;
        let cycles = side
            .decision
            .cycles(settings.tau)
            .map_err(|e| ProtocolError::usage(e.to_string()))?;
        let inner = match grid_model {
            Some(model) => GameOrGrid::Grid(GridEnv::wrap(
                GameEnv::new(game)?.with_learner_side(side),
                model,
            )),
            None => GameOrGrid::Game(GameEnv::new(game)?.with_learner_side(side)),
        };
        Ok(Self(Held::new(inner, cycles)))
    }
}

impl Environment for GameOrGrid {
    fn obs_dim(&self) -> usize {
        match self {
            GameOrGrid::Game(e) => e.obs_dim(),
            GameOrGrid::Grid(e) => e.obs_dim(),
        }
    }
    fn action_dim(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        match self {
            GameOrGrid::Game(e) => e.reset(seed),
            GameOrGrid::Grid(e) => e.reset(seed),
        }
    }
    fn observation(&self) -> &[f32] {
        match self {
            GameOrGrid::Game(e) => e.observation(),
            GameOrGrid::Grid(e) => e.observation(),
        }
    }
    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError> {
        match self {
            GameOrGrid::Game(e) => e.step(action),
            GameOrGrid::Grid(e) => e.step(action),
        }
    }
}

impl Environment for TrainEnv {
    fn obs_dim(&self) -> usize {
        self.0.obs_dim()
    }
    fn action_dim(&self) -> usize {
        self.0.action_dim()
    }
    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.0.reset(seed)
    }
    fn observation(&self) -> &[f32] {
        self.0.observation()
    }
    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError> {
        self.0.step(action)
    }
}
