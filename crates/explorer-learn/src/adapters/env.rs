//! The environment interface the learners see, and a tiny toy environment for unit tests.
//!
//! The learners know nothing of the Explorer game: they talk to [`Environment`] (observation,
//! action, reward, terminated, truncated, final observation). The game is plugged in by the
//! adapter in [`crate::adapters::game`]. After a step that ends the episode, [`Environment::observation`]
//! is still the episode's **final** observation (no auto-reset), which is what a truncated
//! transition bootstraps from.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How an episode ended and its metrics (§5.3, §12): the game's own types, so a learner's
/// report is exactly what the game measured.
pub use explorer_game::{EpisodeSummary, Outcome};

/// The summary of an episode still being played (a miss of no steps), to be replaced by the
/// environment's report when it ends.
pub fn unfinished() -> EpisodeSummary {
    EpisodeSummary {
        outcome: Outcome::Miss,
        steps: 0,
        episode_return: 0.0,
        mean_accumulated_reward: 0.0,
        bha: 0.0,
        facing_angle: 0.0,
        steps_in_range: 0,
        min_distance: 0.0,
    }
}

/// What one step returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    /// `R_t`.
    pub reward: f64,
    /// The episode ended inside the task (a win): do not bootstrap.
    pub terminated: bool,
    /// The episode was cut by the time limit: bootstrap from the final observation.
    pub truncated: bool,
    /// The episode's metrics, on its last step only.
    pub episode: Option<EpisodeSummary>,
}

impl StepResult {
    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Error from an environment step.
#[derive(Debug, thiserror::Error)]
#[error("environment error: {0}")]
pub struct EnvError(pub String);

/// A single episodic environment with a continuous action box `[−1, 1]^act_dim`.
pub trait Environment {
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// Action width.
    fn action_dim(&self) -> usize;
    /// Starts a new episode whose randomness is fixed by `seed`.
    fn reset(&mut self, seed: u64) -> Result<(), EnvError>;
    /// The current observation (after the last step of an episode: its final observation).
    fn observation(&self) -> &[f32];
    /// Applies `action` (each entry in `[−1, 1]`).
    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError>;
}

/// A toy 2-D homing task for unit tests: a point starts 0.5–1 away from the origin with a
/// random velocity direction; the action is the desired heading change; reward is
/// `−distance`, reaching within 0.1 terminates with +10, and 50 steps truncate.
/// Observation: position (2), heading (cos, sin).
#[derive(Clone, Debug)]
pub struct ToyHoming {
    pos: [f64; 2],
    heading: f64,
    steps: u32,
    ret: f64,
    obs: [f32; 4],
    max_steps: u32,
}

impl Default for ToyHoming {
    fn default() -> Self {
        Self::new(50)
    }
}

impl ToyHoming {
    /// A toy task with the given time limit.
    pub fn new(max_steps: u32) -> Self {
        let mut env = Self {
            pos: [0.0; 2],
            heading: 0.0,
            steps: 0,
            ret: 0.0,
            obs: [0.0; 4],
            max_steps,
        };
        env.reset(0).expect("the toy task always resets");
        env
    }

    fn write_obs(&mut self) {
        self.obs = [
            self.pos[0] as f32,
            self.pos[1] as f32,
            self.heading.cos() as f32,
            self.heading.sin() as f32,
        ];
    }
}

impl Environment for ToyHoming {
    fn obs_dim(&self) -> usize {
        4
    }

    fn action_dim(&self) -> usize {
        1
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let r = rng.random_range(0.5..1.0);
        let phi: f64 = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        self.pos = [r * phi.cos(), r * phi.sin()];
        self.heading = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        self.steps = 0;
        self.ret = 0.0;
        self.write_obs();
        Ok(())
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }

    fn step(&mut self, action: &[f32]) -> Result<StepResult, EnvError> {
        let a = action
            .first()
            .copied()
            .filter(|a| a.is_finite())
            .ok_or_else(|| EnvError("non-finite action".into()))?;
        self.heading += 0.5 * a.clamp(-1.0, 1.0) as f64;
        self.pos[0] += 0.05 * self.heading.cos();
        self.pos[1] += 0.05 * self.heading.sin();
        self.steps += 1;
        let dist = (self.pos[0].powi(2) + self.pos[1].powi(2)).sqrt();
        let terminated = dist < 0.1;
        let truncated = !terminated && self.steps >= self.max_steps;
        let reward = -dist + if terminated { 10.0 } else { 0.0 };
        self.ret += reward;
        self.write_obs();
        let episode = (terminated || truncated).then_some(EpisodeSummary {
            outcome: if terminated {
                Outcome::Win
            } else if dist < 0.5 {
                Outcome::Track
            } else {
                Outcome::Miss
            },
            steps: self.steps,
            episode_return: self.ret,
            mean_accumulated_reward: reward,
            bha: 0.0,
            facing_angle: 0.0,
            steps_in_range: 0,
            min_distance: dist,
        });
        Ok(StepResult {
            reward,
            terminated,
            truncated,
            episode,
        })
    }
}
