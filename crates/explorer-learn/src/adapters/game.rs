//! The adapter from the Explorer game to [`Environment`]: one [`explorer_game::Env`], its
//! `paper` (or any) observation, the action `[rotation, pitch]`, and the game's episode
//! summary turned into an [`crate::adapters::env::EpisodeSummary`].
//!
//! Optionally the learner's reward gets a *search bonus* (ours, not the paper's): a fixed
//! reward for every 3 km search cell ([`explorer_game::search`]) the radar sweeps for the
//! first time, the count-based exploration reward of a searcher. With an observation that
//! has the game's coverage memory (`cover` or `aim`) the bonus follows that memory instead:
//! `bonus / 16` per newly covered 0.72 km cell (a full sweep pays about what 25 coarse cells
//! pay), read from the game's own state. It changes only the signal the learner trains on;
//! the episode's return, MAR and outcome stay the game's (SPEC §10), so results remain
//! comparable with and without it.

use crate::adapters::decision::{ActionFrame, DecisionConfig, RewardScale};
use crate::adapters::env::{EnvError, Environment, StepResult};
use explorer_game::{Env, GameConfig, ResetOptions, SearchMemory};

/// Everything the learner's environment adds to the game (ours; each changes only what the
/// learner sees or is paid, never the game or its metrics): the search bonus, an extra win
/// bonus, and the decision interval, reward scale and action frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LearnerSide {
    /// Reward per newly swept search cell (0: none).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub search_bonus: f64,
    /// Reward added to the game's +100 on the ramming step (0: none). Under R′ with
    /// γ = 0.99, circling the station facing it pays about as much as ramming it; this
    /// makes the win worth more than hovering.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub win_bonus: f64,
    /// When the learner decides, how its rewards are scaled, its action frame.
    #[serde(default, skip_serializing_if = "DecisionConfig::is_default")]
    pub decision: DecisionConfig,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Coverage cells per coarse search cell, for the bonus's scale (400 cells against 25).
const COVER_PER_SEARCH_CELL: f64 = 16.0;

/// One Explorer game as a learning environment.
#[derive(Clone, Debug)]
pub struct GameEnv {
    env: Env,
    /// Reward added to the learner's signal per search cell swept for the first time (0:
    /// the game's reward only). The episode's metrics stay the game's.
    search_bonus: f64,
    memory: SearchMemory,
    /// Weight of each cycle's escape and tracking rewards in the learner's signal (1: the
    /// game's; [`RewardScale::Second`]: τ). The win bonus is paid in full.
    rate_weight: f64,
    /// The learner's actions are relative to the flight direction ([`ActionFrame::Velocity`]).
    relative: bool,
    /// Extra reward on the ramming step ([`LearnerSide::win_bonus`]).
    win_bonus: f64,
}

impl GameEnv {
    /// A game for `config` (errors name the bad field).
    pub fn new(config: &GameConfig) -> Result<Self, explorer_game::ConfigError> {
        let mut env = Self {
            env: Env::new(config)?,
            search_bonus: 0.0,
            memory: SearchMemory::default(),
            rate_weight: 1.0,
            relative: false,
            win_bonus: 0.0,
        };
        env.restart_memory();
        Ok(env)
    }

    fn restart_memory(&mut self) {
        self.memory = SearchMemory::default();
        let s = self.env.state();
        self.memory
            .update(s.ucav_map, self.env.config().params.rho_max);
    }

    /// The bonus earned by the last step: newly covered cells of the game's coverage memory
    /// when it keeps one, else newly swept coarse cells.
    fn search_reward(&mut self, covered_before: u32) -> f64 {
        if self.env.settings().coverage_memory {
            let after = self.env.state().coverage.count();
            let new = if after >= covered_before {
                after - covered_before
            } else {
                // The memory started afresh: the rest of the grid, then the new cells.
                (explorer_game::search::COVER_GRID.pow(2) as u32 - covered_before) + after
            };
            self.search_bonus / COVER_PER_SEARCH_CELL * f64::from(new)
        } else {
            self.search_bonus * f64::from(self.newly_swept())
        }
    }

    /// Cells swept for the first time by the last step.
    fn newly_swept(&mut self) -> u32 {
        let before = self.memory.count();
        self.memory
            .update(self.env.state().ucav_map, self.env.config().params.rho_max);
        let after = self.memory.count();
        if after >= before {
            after - before
        } else {
            // The memory started afresh: the rest of the grid, then the new cells.
            (explorer_game::search::SEARCH_GRID.pow(2) as u32 - before) + after
        }
    }

    /// The same game with a search bonus of `bonus` per newly swept cell (0: none).
    pub fn with_search_bonus(mut self, bonus: f64) -> Self {
        self.search_bonus = bonus;
        self.restart_memory();
        self
    }

    /// The same game with its per-cycle rewards scaled for the learner as `scale` says
    /// ([`crate::adapters::decision`]); the episode's metrics stay the game's.
    pub fn with_reward_scale(mut self, scale: RewardScale) -> Self {
        self.rate_weight = scale.weight(self.env.settings().tau);
        self
    }

    /// The same game with everything `side` adds for the learner except the decision
    /// interval (which [`crate::adapters::decision::Held`] applies around it).
    pub fn with_learner_side(self, side: &LearnerSide) -> Self {
        let mut env = self
            .with_search_bonus(side.search_bonus)
            .with_reward_scale(side.decision.reward_scale)
            .with_action_frame(side.decision.actions);
        env.win_bonus = side.win_bonus;
        env
    }

    /// The same game with the learner's actions in `frame`.
    pub fn with_action_frame(mut self, frame: ActionFrame) -> Self {
        self.relative = frame == ActionFrame::Velocity;
        self
    }

    /// The game's action for the learner's `action` in the current state.
    pub fn game_action(&self, action: &[f32]) -> [f64; 2] {
        let a = [f64::from(action[0]), f64::from(action[1])];
        if self.relative {
            explorer_game::motion::relative_action(a, self.env.state().ucav.axis)
        } else {
            a
        }
    }

    /// The wrapped game.
    pub fn game(&self) -> &Env {
        &self.env
    }
}

impl Environment for GameEnv {
    fn obs_dim(&self) -> usize {
        self.env.obs_dim()
    }

    fn action_dim(&self) -> usize {
        2
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.env
            .reset(ResetOptions::seeded(seed))
            .map_err(|e| EnvError(e.to_string()))?;
        if self.search_bonus != 0.0 {
            self.restart_memory();
        }
        Ok(())
    }

    fn observation(&self) -> &[f32] {
        self.env.observation()
    }

    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError> {
        let a = self.game_action(action);
        let covered_before = self.env.state().coverage.count();
        let t = self.env.step(a).map_err(|e| EnvError(e.to_string()))?;
        let shaping = if self.search_bonus != 0.0 {
            self.search_reward(covered_before)
        } else {
            0.0
        };
        let reward = if self.rate_weight == 1.0 {
            t.reward
        } else {
            (t.info.escape + t.info.tracking) * self.rate_weight + t.info.bonus
        };
        let win = if t.info.collision {
            self.win_bonus
        } else {
            0.0
        };
        Ok(StepResult {
            reward: reward + shaping + win,
            terminated: t.terminated,
            truncated: t.truncated,
            episode: t.info.episode,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use explorer_game::{InitialState, Level, MapPoint, RewardKind};

    /// The learner's reward is the game's plus the bonus for each newly swept cell; the
    /// episode's return is the game's alone.
    #[test]
    fn the_search_bonus_pays_once_per_new_cell_and_leaves_the_metrics_alone() {
        let config = GameConfig::new(Level::L0, RewardKind::Facing);
        let start = InitialState::new(
            MapPoint::new(-6.0, -6.0, 4.25),
            [0.0, 0.0],
            MapPoint::new(6.0, 6.0, 4.0),
        );
        let play = |bonus: f64| {
            let mut env = GameEnv::new(&config).unwrap().with_search_bonus(bonus);
            env.env
                .reset(ResetOptions {
                    seed: Some(3),
                    initial: Some(start),
                })
                .unwrap();
            env.restart_memory();
            let mut rewards = Vec::new();
            let report = loop {
                let r = env.step(&[0.0, 0.0]).unwrap();
                rewards.push(r.reward);
                if let Some(e) = r.episode {
                    break e;
                }
            };
            (rewards, report, env.memory.count())
        };
        let (plain, plain_report, _) = play(0.0);
        let (shaped, shaped_report, swept) = play(10.0);
        assert_eq!(plain_report, shaped_report, "metrics are the game's");
        let extra: f64 = shaped.iter().zip(&plain).map(|(s, p)| s - p).sum();
        // Flying east along y = −6 sweeps the southern rows: every extra is a whole bonus.
        assert!(shaped.iter().zip(&plain).all(|(s, p)| {
            let k = (s - p) / 10.0;
            (k - k.round()).abs() < 1e-9 && k >= 0.0
        }));
        assert!(extra >= 40.0, "{extra}");
        assert_eq!(extra, 10.0 * (swept as f64 - 1.0), "the start cell is free");
    }
}
