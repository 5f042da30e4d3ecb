//! `--policy`: which policy flies the UCAV in `render` and `watch`.
//!
//! Everything downstream takes a `Box<dyn explorer_game::Policy>` and the game
//! configuration to play it in ([`Resolved`]): the random and scripted policies play the
//! game of the command line; a trained agent plays the game of its run (level, reward,
//! observation layout and all), loaded as `explorer eval` loads it.

use anyhow::Result;
use explorer_game::{GameConfig, ObsSpec, Policy, RandomAgent, StepInfo};
use explorer_learn::common::{Agent, stream_rng};
use explorer_learn::nn::Devices;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;
use std::str::FromStr;

use crate::usage::usage;

/// A policy named on the command line.
#[derive(Clone, Debug)]
pub enum PolicyChoice {
    /// The paper's Random agent: uniform actions in [−1, 1]².
    Random,
    /// A scripted pursuer (not learnt): flies at the PDPS estimate, sweeps in circles
    /// while it has no track.
    Pursuit,
    /// A trained agent's run directory from `explorer train`.
    RunDir(PathBuf),
}

impl FromStr for PolicyChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "random" => PolicyChoice::Random,
            "pursuit" => PolicyChoice::Pursuit,
            path => PolicyChoice::RunDir(PathBuf::from(path)),
        })
    }
}

impl PolicyChoice {
    /// A short name for titles and logs.
    pub fn name(&self) -> String {
        match self {
            PolicyChoice::Random => "random".into(),
            PolicyChoice::Pursuit => "pursuit (scripted)".into(),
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
            PolicyChoice::Pursuit => Ok(Resolved {
                game,
                policy: Box::new(Pursuit::default()),
            }),
            PolicyChoice::RunDir(dir) if dir.is_dir() => {
                let cfg = crate::train::RunConfig::load(dir)?;
                if cfg.grid {
                    return Err(usage(format!(
                        "--policy {}: runs with the grid observation cannot be replayed here yet \
                         (use `explorer eval --run`)",
                        dir.display()
                    )));
                }
                let env = explorer_learn::game::GameEnv::new(&cfg.game)?;
                let obs_dim = explorer_learn::env::Environment::obs_dim(&env);
                let mut agent = cfg
                    .learn
                    .build(obs_dim, 2, stream_rng(cfg.seed, 0), Devices::flex())
                    .map_err(crate::train::learn_err)?;
                explorer_learn::runner::load_agent(dir, agent.as_mut())
                    .map_err(crate::train::learn_err)?;
                if (cfg.game.level, cfg.game.reward) != (game.level, game.reward) {
                    eprintln!(
                        "note: {} was trained on level {} with reward {}; playing that game",
                        dir.display(),
                        cfg.game.level,
                        cfg.game.reward
                    );
                }
                Ok(Resolved {
                    game: cfg.game,
                    policy: Box::new(Trained(agent)),
                })
            }
            PolicyChoice::RunDir(dir) => Err(usage(format!(
                "--policy {}: expected random, pursuit or a run directory of `explorer train`, \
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

/// A trained agent's deterministic action (as `explorer eval` plays it).
struct Trained(Box<dyn Agent>);

impl Policy for Trained {
    fn act(&mut self, obs: &[f32], _info: &StepInfo) -> [f64; 2] {
        let a = self.0.act(obs, false);
        [f64::from(a[0]), f64::from(a[1])]
    }
}

/// The UCAV's tightest turn at `v_max` under 8 g, km (`v²/(g·sqrt(n_f² − 1))`).
const TURN_RADIUS_KM: f64 = 1.16;

/// A scripted pursuer on the paper's observation (`pos, vel, target`, §13): it steers
/// at the PDPS estimate (`target`, values 6–8), flies straight on while the estimate is
/// inside its turning circle, and without a track turns its desired heading steadily so
/// that it sweeps the box in wide circles.
#[derive(Clone, Debug, Default)]
pub struct Pursuit {
    sweep: f64,
}

impl Policy for Pursuit {
    fn act(&mut self, obs: &[f32], info: &StepInfo) -> [f64; 2] {
        if obs.len() < 9 {
            return [0.0, 0.0];
        }
        if !info.track {
            self.sweep = (self.sweep + 0.02 + 1.0).rem_euclid(2.0) - 1.0;
            // Hold the middle of the height band while sweeping.
            let h = f64::from(obs[2]) * 7.5 + 0.5;
            return [self.sweep, ((4.25 - h) / 4.0).clamp(-0.3, 0.3)];
        }
        let dx = f64::from(obs[6]) * 15.0;
        let dy = f64::from(obs[7]) * 15.0;
        let dh = f64::from(obs[8]) * 7.5;
        let (vx, vy) = (f64::from(obs[3]), f64::from(obs[4]));
        let heading = vy.atan2(vx);
        let bearing = dy.atan2(dx);
        let off = (bearing - heading + PI).rem_euclid(2.0 * PI) - PI;
        let range = dx.hypot(dy);
        // A target close behind is not reached by turning harder (it stays inside the
        // turning circle): fly straight on until it is far enough to turn back onto.
        let inside = range < 2.0 * TURN_RADIUS_KM && off.abs() > 1.75;
        let phi = if inside { heading } else { bearing };
        [phi / PI, dh.atan2(range) / FRAC_PI_2]
    }
}
