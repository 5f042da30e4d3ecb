//! One training entry point and one loader for every algorithm of the crate: the command
//! line, the experiment runner and the tests call [`train`] and [`load_agent`] and never
//! need to know which learner loop runs underneath.
//!
//! The contract every algorithm keeps:
//! - training episode `e` resets its environment with `derive_seed(opts.seed, e)`, whichever
//!   environment slot plays it;
//! - `metrics.csv` has the columns of [`runner::CSV_HEADER`] and its rows in episode order;
//! - `opts.episodes`, `resume`, `checkpoint_every`, `time_limit_s` and `stop_after` mean the
//!   same for all, and checkpoints are written atomically between episodes;
//! - nothing assumes the game's observation width: the learners size their networks from
//!   the environments `make_env` builds (e.g. 9 for `paper`, 518 with grid-cell features).

use crate::LearnError;
use crate::a3c::{self, A3c};
use crate::common::{Agent, stream_rng};
use crate::env::Environment;
use crate::nn::Devices;
use crate::ppo::{self, Objective, Ppo};
use crate::preset::AlgoConfig;
use crate::runner::{self, EpisodeRow, TrainOptions, TrainSummary};
use std::path::Path;

/// Trains any algorithm of `learn` with environments built by `make_env(slot)` (slot = env
/// index in a batch or A3C worker index), writing `metrics.csv` and `checkpoint/` into
/// `opts.out`; `on_episode` sees every finished episode, in episode order, on the calling
/// thread.
///
/// DDPG and SAC use one environment (slot 0); PPO one per episode of a batch (slots
/// `0..episodes_per_batch`); A3C one per worker (slots `0..W`). The tensor kernels run on the
/// current rayon pool (wrap the call in [`runner::with_threads`] to choose its size), except
/// A3C's workers, which each run in a pool of one thread.
pub fn train<E: Environment + Send>(
    make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
    learn: &AlgoConfig,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    learn.validate()?;
    match learn {
        AlgoConfig::Ddpg(_) | AlgoConfig::Sac(_) => {
            let common = learn.off_policy().expect("DDPG and SAC are off-policy");
            let mut env = make_env(0)?;
            let (obs_dim, act_dim) = (env.obs_dim(), env.action_dim());
            let mut agent =
                learn.build(obs_dim, act_dim, stream_rng(opts.seed, 0), Devices::flex())?;
            let mut memory = common.memory(obs_dim, act_dim);
            runner::train(
                &mut env,
                agent.as_mut(),
                &mut memory,
                common,
                opts,
                on_episode,
            )
        }
        AlgoConfig::PpoKl(c) => {
            ppo::train(make_env, &c.ppo, Objective::Kl(c.penalty), opts, on_episode)
        }
        AlgoConfig::PpoClip(c) => ppo::train(
            make_env,
            &c.ppo,
            Objective::Clip {
                epsilon: c.clip_epsilon,
            },
            opts,
            on_episode,
        ),
        AlgoConfig::A3c(c) => a3c::train(make_env, c, opts, on_episode),
    }
}

/// The trained agent of a run folder (deterministic `act(obs, false)` for evaluation).
pub fn load_agent(
    learn: &AlgoConfig,
    obs_dim: usize,
    act_dim: usize,
    run_dir: &Path,
) -> Result<Box<dyn Agent>, LearnError> {
    learn.validate()?;
    let (rng, dev) = (stream_rng(0, 0), Devices::flex());
    let mut agent: Box<dyn Agent> = match learn {
        AlgoConfig::Ddpg(_) | AlgoConfig::Sac(_) => learn.build(obs_dim, act_dim, rng, dev)?,
        AlgoConfig::PpoKl(c) => Box::new(Ppo::new(
            c.ppo.clone(),
            Objective::Kl(c.penalty),
            obs_dim,
            act_dim,
            rng,
        )?),
        AlgoConfig::PpoClip(c) => Box::new(Ppo::new(
            c.ppo.clone(),
            Objective::Clip {
                epsilon: c.clip_epsilon,
            },
            obs_dim,
            act_dim,
            rng,
        )?),
        AlgoConfig::A3c(c) => Box::new(A3c::new(c.clone(), obs_dim, act_dim, rng, dev)?),
    };
    runner::load_agent(run_dir, agent.as_mut())?;
    Ok(agent)
}
