//! `--policy`: which policy flies the UCAV in `render` and `watch`.
//!
//! Everything downstream takes a `Box<dyn explorer_game::Policy>` and the game
//! configuration to play it in ([`Resolved`]): the random and scripted policies play the
//! game of the command line; a trained agent plays the game of its run (level, reward,
//! observation layout and all), loaded as `explorer eval` loads it.

use anyhow::Result;
use explorer_game::{GameConfig, ObsSpec, Policy, RandomAgent, StepInfo};
use explorer_grid::GridFeatures;
use explorer_learn::common::Agent;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use crate::usage::usage;

/// A policy named on the command line.
#[derive(Clone, Debug)]
pub enum PolicyChoice {
    /// The paper's Random agent: uniform actions in [−1, 1]².
    Random,
    /// The scripted Expert (not learnt): lawnmower search, then homing on the filtered
    /// PDPS estimate ([`explorer_game::Expert`]).
    Expert,
    /// A trained agent's run directory from `explorer train`.
    RunDir(PathBuf),
}

impl FromStr for PolicyChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "random" => PolicyChoice::Random,
            // `pursuit` was the name of an earlier, weaker scripted policy.
            "expert" | "pursuit" => PolicyChoice::Expert,
            path => PolicyChoice::RunDir(PathBuf::from(path)),
        })
    }
}

impl PolicyChoice {
    /// A short name for titles and logs.
    pub fn name(&self) -> String {
        match self {
            PolicyChoice::Random => "random".into(),
            PolicyChoice::Expert => "expert (scripted)".into(),
            PolicyChoice::RunDir(p) => p.display().to_string(),
        }
    }

    /// The game to play and the policy for the episode seeded `seed` (random and
    /// scripted policies get their own generator, as in `baseline`). `game` is the
    /// command line's game, used unless the policy is a trained run's.
    pub fn resolve(&self, game: GameConfig, seed: u64) -> Result<Resolved> {
        let game = GameConfig {
            observation: ObsSpec::paper(),
            ..game
        };
        match self {
            PolicyChoice::Random => Ok(Resolved {
                game,
                policy: Box::new(RandomAgent::new(explorer_game::play::agent_rng(seed, 0))),
            }),
            PolicyChoice::Expert => {
                let settings = game.resolve()?;
                Ok(Resolved {
                    game,
                    policy: Box::new(explorer_game::Expert::new(&settings)),
                })
            }
            PolicyChoice::RunDir(dir) if dir.is_dir() => trained(dir, &game),
            PolicyChoice::RunDir(dir) => Err(usage(format!(
                "--policy {}: expected random, expert or a run directory of `explorer train`, \
                 and no such directory exists",
                dir.display()
            ))),
        }
    }
}

/// A policy and the game it plays.
pub struct Resolved {
    /// The game configuration (observation layout included).
    pub game: GameConfig,
    /// The policy.
    pub policy: Box<dyn Policy>,
}

/// The policy of the training run in `dir`, in the game it was trained on (`game`, the
/// command line's, only names a different level or reward in a note).
fn trained(dir: &Path, game: &GameConfig) -> Result<Resolved> {
    let cfg = explorer_protocol::run_config::RunConfig::load(dir)?;
    let env = explorer_learn::adapters::game::GameEnv::new(&cfg.game)?;
    let grid = crate::grid::run_grid_model(dir, cfg.grid)?.map(|model| GridBlock {
        features: GridFeatures::new(&model, 1),
        obs: Vec::new(),
    });
    let obs_dim = explorer_learn::adapters::env::Environment::obs_dim(&env)
        + grid.as_ref().map_or(0, |g| g.features.dim());
    let agent = explorer_learn::training::session::load_agent(&cfg.learn, obs_dim, 2, dir)
        .map_err(crate::train::learn_err)?;
    if (cfg.game.level, cfg.game.reward) != (game.level, game.reward) {
        eprintln!(
            "note: {} was trained on level {} with reward {}; playing that game",
            dir.display(),
            cfg.game.level,
            cfg.game.reward
        );
    }
    let hold = cfg
        .side
        .decision
        .cycles(cfg.game.resolve()?.tau)
        .map_err(crate::train::learn_err)?;
    Ok(Resolved {
        game: cfg.game,
        policy: Box::new(Trained {
            agent,
            hold,
            action: [0.0; 2],
            relative: cfg.side.decision.actions
                == explorer_learn::adapters::decision::ActionFrame::Velocity,
            grid,
        }),
    })
}

/// The `grid` block of a run's observation: the grid-cell network stepped once per cycle
/// on the game's observation ([`GridFeatures::observe`], as `explorer_grid::GridEnv` does in
/// training and `eval`), its 512 features appended to it.
struct GridBlock {
    features: GridFeatures,
    obs: Vec<f32>,
}

impl GridBlock {
    /// The game's `obs` with this cycle's grid features after it (the network restarts at
    /// step 0).
    fn observe(&mut self, obs: &[f32], step: u32) -> &[f32] {
        self.obs.resize(obs.len() + self.features.dim(), 0.0);
        self.features.observe(0, obs, step == 0, &mut self.obs);
        &self.obs
    }
}

/// A trained agent's deterministic action (as `explorer eval` plays it), decided once every
/// `hold` cycles (the run's decision interval) and held in between; with `relative` actions
/// (the run's action frame) it is turned into the game's every cycle, as in training. A run
/// with the grid block steps its grid network every cycle.
struct Trained {
    agent: Box<dyn Agent>,
    hold: u32,
    action: [f64; 2],
    relative: bool,
    grid: Option<GridBlock>,
}

impl Policy for Trained {
    fn act(&mut self, obs: &[f32], info: &StepInfo) -> [f64; 2] {
        if info.step == 0 {
            self.agent.start_episode();
        }
        let obs = match self.grid.as_mut() {
            Some(g) => g.observe(obs, info.step),
            None => obs,
        };
        if info.step.is_multiple_of(self.hold) {
            let a = self.agent.act(obs, false);
            self.action = [f64::from(a[0]), f64::from(a[1])];
        }
        self.action
    }

    fn act_in(&mut self, env: &explorer_game::Env) -> [f64; 2] {
        let a = self.act(env.observation(), env.info());
        if self.relative {
            explorer_game::motion::relative_action(a, env.state().ucav.axis)
        } else {
            a
        }
    }
}
