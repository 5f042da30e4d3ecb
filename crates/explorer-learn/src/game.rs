//! The adapter from the Explorer game to [`Environment`]: one [`explorer_game::Env`], its
//! `paper` (or any) observation, the action `[rotation, pitch]`, and the game's episode
//! summary turned into an [`EpisodeReport`].

use crate::env::{EnvError, Environment, EpisodeReport, Outcome, StepResult};
use explorer_game::{Env, GameConfig, ResetOptions};

/// One Explorer game as a learning environment.
#[derive(Clone, Debug)]
pub struct GameEnv {
    env: Env,
}

impl GameEnv {
    /// A game for `config` (errors name the bad field).
    pub fn new(config: &GameConfig) -> Result<Self, explorer_game::ConfigError> {
        Ok(Self {
            env: Env::new(config)?,
        })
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
            .map(|_| ())
            .map_err(|e| EnvError(e.to_string()))
    }

    fn observation(&self) -> &[f32] {
        self.env.observation()
    }

    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError> {
        let a = [action[0] as f64, action[1] as f64];
        let t = self.env.step(a).map_err(|e| EnvError(e.to_string()))?;
        Ok(StepResult {
            reward: t.reward,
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
