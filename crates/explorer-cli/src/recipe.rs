//! The recipe options of `explorer train` and `explorer experiment` (the recipes themselves
//! are `explorer_protocol::recipe`).

use clap::Args;
use explorer_protocol::recipe::RecipeOptions;

/// The options a recipe sets, as `explorer train` and `explorer experiment` take them: each
/// one left out takes the recipe's value.
#[derive(Args, Clone, Debug, Default)]
pub struct RecipeArgs {
    /// Hyper-parameter preset: paper (Table 2), fast (ours, for 2 cores) or standard
    /// (Stable-Baselines3's PPO structure for ppo-clip and ppo-kl; fast for the others).
    /// Default: the recipe's (ours: fast; paper: standard).
    #[arg(long)]
    pub preset: Option<String>,
    /// Observation blocks, e.g. `paper` (pos,vel,target) or a comma-separated list of pos,
    /// vel, target, track, time, search, goal, cover, fix, aim, ahead (`explorer train`
    /// also takes `grid`: pos,vel + 512 grid-cell features, Eq. 8, with --grid-model; or
    /// `grid` last after blocks that start with pos,vel, e.g. pos,vel,target,grid).
    /// Default: the recipe's (ours: pos,vel,ahead,track,time; paper: paper).
    #[arg(long)]
    pub obs: Option<String>,
    /// Exploration reward for the learner (ours): this much per 3 km search cell's worth of
    /// newly searched area in an episode. Metrics stay the game's reward. 0 = off. Default:
    /// the recipe's (ours: 10; paper: 0).
    #[arg(long)]
    pub search_bonus: Option<f64>,
    /// Extra reward for the learner on the ramming step, beside the game's +100 (ours; the
    /// metrics stay the game's). 0 = off (both recipes' default).
    #[arg(long)]
    pub win_bonus: Option<f64>,
    /// Decide once every this many seconds of game time and hold the action in between (a
    /// whole multiple of the level's cycle τ), or `cycle` for every cycle. The game, its
    /// cycle and every metric stay the game's; the learner's transitions span the interval.
    /// Default: the recipe's (ours: 1 s; paper: cycle).
    #[arg(long, value_name = "SECONDS|cycle")]
    pub decision_interval: Option<String>,
    /// How the game's per-cycle rewards enter the learner's signal: cycle (as paid) or
    /// second (escape and tracking weighted by τ / 1 s, events in full). Default: the
    /// recipe's (ours: second; paper: cycle).
    #[arg(long)]
    pub reward_scale: Option<String>,
    /// The frame of the learner's actions: world (the game's absolute direction) or velocity
    /// (heading and elevation relative to the flight direction). Default: the recipe's (ours:
    /// velocity; paper: world).
    #[arg(long)]
    pub actions: Option<String>,
    /// Keep the best checkpoint on validation games: validate every this many training
    /// episodes (0: never, the last checkpoint is the policy). Default: the recipe's (ours:
    /// 500; paper: 0).
    #[arg(long, value_name = "EPISODES")]
    pub validate_every: Option<u64>,
    /// Validation games each time (default: the recipe's: ours 1,000, paper 300 when validating).
    #[arg(long, value_name = "GAMES", value_parser = crate::usage::held_episodes)]
    pub validation_games: Option<u64>,
}

impl RecipeArgs {
    /// The options as the protocol takes them.
    pub fn options(&self) -> RecipeOptions {
        RecipeOptions {
            preset: self.preset.clone(),
            obs: self.obs.clone(),
            search_bonus: self.search_bonus,
            win_bonus: self.win_bonus,
            decision_interval: self.decision_interval.clone(),
            reward_scale: self.reward_scale.clone(),
            actions: self.actions.clone(),
            validate_every: self.validate_every,
            validation_games: self.validation_games,
        }
    }
}
