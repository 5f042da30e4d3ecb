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
use crate::common::{Agent, stream_rng};
use crate::env::Environment;
use crate::nn::Devices;
use crate::preset::AlgoConfig;
use crate::runner::{self, EpisodeRow, TrainOptions, TrainSummary};
use std::path::Path;

/// Trains any algorithm of `learn` with environments built by `make_env(slot)` (slot = env
/// index in a batch or A3C worker index), writing `metrics.csv` and `checkpoint/` into
/// `opts.out`; `on_episode` sees every finished episode, in episode order, on the calling
/// thread.
///
/// DDPG and SAC use one environment (slot 0). The tensor kernels run on the current rayon
/// pool: wrap the call in [`runner::with_threads`] to choose its size.
pub fn train<E: Environment + Send>(
    make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
    learn: &AlgoConfig,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    learn.validate()?;
    let mut env = make_env(0)?;
    let (obs_dim, act_dim) = (env.obs_dim(), env.action_dim());
    match learn.off_policy() {
        Some(common) => {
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
        None => Err(LearnError::config(
            "algo",
            format!("{:?} has no training loop yet", learn.algo()),
        )),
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
    let mut agent: Box<dyn Agent> =
        learn.build(obs_dim, act_dim, stream_rng(0, 0), Devices::flex())?;
    runner::load_agent(run_dir, agent.as_mut())?;
    Ok(agent)
}
