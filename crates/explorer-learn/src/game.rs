//! The adapter from the Explorer game to [`Environment`]: one [`explorer_game::Env`], its
//! `paper` (or any) observation, the action `[rotation, pitch]`, and the game's episode
//! summary turned into an [`EpisodeReport`].
//!
//! Optionally the learner's reward gets a *search bonus* (ours, not the paper's): a fixed
//! reward for every 3 km search cell ([`explorer_game::search`]) the radar sweeps for the
//! first time, the count-based exploration reward of a searcher. It changes only the
//! signal the learner trains on; the episode's return, MAR and outcome stay the game's
//! (SPEC §10), so results remain comparable with and without it.

use crate::decision::RewardScale;
use crate::env::{EnvError, Environment, EpisodeReport, Outcome, StepResult};
use explorer_game::{Env, GameConfig, ResetOptions, SearchMemory};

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
}

impl GameEnv {
    /// A game for `config` (errors name the bad field).
    pub fn new(config: &GameConfig) -> Result<Self, explorer_game::ConfigError> {
        let mut env = Self {
            env: Env::new(config)?,
            search_bonus: 0.0,
            memory: SearchMemory::default(),
            rate_weight: 1.0,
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
    /// ([`crate::decision`]); the episode's metrics stay the game's.
    pub fn with_reward_scale(mut self, scale: RewardScale) -> Self {
        self.rate_weight = scale.weight(self.env.settings().tau);
        self
    }

    /// The wrapped game.
    pub fn game(&self) -> &Env {
        &self.env
    }
}

fn outcome(o: explorer_game::Outcome) -> Outcome {
    match o {
        explorer_game::Outcome::Win => Outcome::Win,
        explorer_game::Outcome::Track => Outcome::Track,
        explorer_game::Outcome::Miss => Outcome::Miss,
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
        let a = [action[0] as f64, action[1] as f64];
        let t = self.env.step(a).map_err(|e| EnvError(e.to_string()))?;
        let shaping = if self.search_bonus != 0.0 {
            self.search_bonus * f64::from(self.newly_swept())
        } else {
            0.0
        };
        let reward = if self.rate_weight == 1.0 {
            t.reward
        } else {
            (t.info.escape + t.info.tracking) * self.rate_weight + t.info.bonus
        };
        Ok(StepResult {
            reward: reward + shaping,
            terminated: t.terminated,
            truncated: t.truncated,
            episode: t.info.episode.map(|e| EpisodeReport {
                outcome: outcome(e.outcome),
                steps: e.steps,
                episode_return: e.episode_return,
                mean_accumulated_reward: e.mean_accumulated_reward,
                bha: e.bha,
                facing_angle: e.facing_angle,
            }),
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
