//! One training entry point and one loader for every algorithm of the crate: the command
//! line, the experiment runner and the tests call [`train`] and [`load_agent`] and never
//! need to know which learner loop runs underneath.
//!
//! The contract every algorithm keeps:
//! - training episode `e` resets its environment with `derive_seed(opts.seed, e)`, whichever
//!   environment slot plays it;
//! - `metrics.csv` has the columns of [`crate::training::run_folder::CSV_HEADER`] and its rows in episode order;
//! - `opts.episodes`, `resume`, `checkpoint_every`, `time_limit_s` and `stop_after` mean the
//!   same for all, and checkpoints are written atomically between episodes;
//! - nothing assumes the game's observation width: the learners size their networks from
//!   the environments `make_env` builds (e.g. 9 for `paper`, 518 with grid-cell features).

use crate::LearnError;
use crate::adapters::env::Environment;
use crate::common::{Agent, stream_rng, streams};
use crate::preset::AlgoConfig;
use crate::training::checkpoint;
use crate::training::eval::{EvalSummary, evaluate_agent};
use crate::training::run_folder::{
    CHECKPOINT_DIR, EpisodeRow, load_agent_from, trained_episodes, write_atomic,
};
use crate::training::trainer::{TrainOptions, TrainSummary};
use std::path::Path;
use std::time::Instant;

/// Trains any algorithm of `learn` with environments built by `make_env(slot)` (slot = env
/// index in a batch or A3C worker index), writing `metrics.csv` and `checkpoint/` into
/// `opts.out`; `on_episode` sees every finished episode, in episode order, on the calling
/// thread.
///
/// DDPG and SAC use one environment (slot 0); PPO one per episode of a batch (slots
/// `0..episodes_per_batch`); A3C one per worker (slots `0..W`). The tensor kernels run on the
/// current rayon pool (wrap the call in [`crate::training::trainer::with_threads`] to choose its size), except
/// A3C's workers, which each run in a pool of one thread.
pub fn train<E: Environment + Send>(
    make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
    learn: &AlgoConfig,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    learn.validate()?;
    learn.train(make_env, opts, on_episode)
}

/// Checkpoint selection on validation games (ours, issue 13): every `every` training
/// episodes the frozen, deterministic policy plays `games` validation games (seeded by
/// `seed` through the evaluation stream's salt, so they are neither training nor test games),
/// and the best checkpoint so far is kept as the run's policy (`policy/`), which
/// [`load_agent`] then loads. The deterministic policy's win rate drifts while the
/// exploring one stays at its best (docs/RESULTS.md); this keeps the best one.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Validation {
    /// Training episodes between validations.
    pub every: u64,
    /// Validation games each time.
    pub games: u64,
    /// Seed of the validation games.
    pub seed: u64,
}

impl Validation {
    /// Checks the settings (errors name the field).
    pub fn validate(&self) -> Result<(), LearnError> {
        if self.every == 0 {
            return Err(LearnError::config(
                "validation.every",
                "must be at least 1 episode",
            ));
        }
        if self.games == 0 {
            return Err(LearnError::config(
                "validation.games",
                "must be at least 1 game",
            ));
        }
        Ok(())
    }
}

/// The validation log of a run folder (one row per validation).
pub const VALIDATION_FILE: &str = "validation.csv";
const VALIDATION_HEADER: &str = "episode,games,wr,tr,mean_steps,mean_return,best,eval_s";

/// [`train`] with checkpoint selection on validation games ([`Validation`]): the run is
/// trained in segments of `validation.every` episodes (a resumed run equals an
/// uninterrupted one, so the segments change nothing of the training), and after each the
/// checkpoint is validated; the best (highest validation WR, then fewest steps) is copied to
/// `policy/`. `validation.csv` logs every validation; a resumed run continues it.
pub fn train_validated<E: Environment + Send>(
    make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
    learn: &AlgoConfig,
    opts: &TrainOptions,
    validation: &Validation,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    validation.validate()?;
    let mut log = ValidationLog::open(&opts.out, opts.resume)?;
    let start = Instant::now();
    let mut done = if opts.resume {
        trained_episodes(&opts.out)?
    } else {
        0
    };
    let first = done;
    let mut summary = None;
    loop {
        // Validate a checkpoint that a killed session left unvalidated, then train on.
        if done > log.validated && (done % validation.every == 0 || done == opts.episodes) {
            log.validate(done, make_env, learn, &opts.out, validation)?;
        }
        if done >= opts.episodes {
            break;
        }
        let target = ((done / validation.every + 1) * validation.every).min(opts.episodes);
        let stop_after = opts.stop_after.map(|n| n.saturating_sub(done - first));
        if stop_after == Some(0) {
            break;
        }
        let seg = TrainOptions {
            episodes: target,
            resume: opts.resume || done > 0,
            time_limit_s: opts
                .time_limit_s
                .map(|l| (l - start.elapsed().as_secs_f64()).max(0.0)),
            stop_after,
            ..opts.clone()
        };
        let s = train(make_env, learn, &seg, on_episode)?;
        let finished = s.episodes;
        let budget_spent = opts.max_steps.is_some_and(|max| s.total_steps >= max);
        summary = Some(s);
        if finished < target {
            // Stopped by the time limit or stop_after, or at the end of the step budget,
            // which ends the run: its last checkpoint is validated too.
            if budget_spent && finished > log.validated {
                log.validate(finished, make_env, learn, &opts.out, validation)?;
            }
            break;
        }
        done = finished;
    }
    let session_s = start.elapsed().as_secs_f64();
    Ok(match summary {
        Some(s) => TrainSummary { session_s, ..s },
        None => TrainSummary {
            episodes: done,
            total_steps: 0,
            updates: 0,
            session_s,
        },
    })
}

/// `validation.csv` of a run folder, with the best validation so far.
struct ValidationLog {
    path: std::path::PathBuf,
    text: String,
    /// The best so far: (wr, −mean steps) of the rows marked best.
    best: Option<(f64, f64)>,
    /// The last validated episode count.
    validated: u64,
}

impl ValidationLog {
    /// The log of the run folder `out` (a fresh one unless `resume`).
    fn open(out: &Path, resume: bool) -> Result<Self, LearnError> {
        let path = out.join(VALIDATION_FILE);
        let mut text = if resume {
            std::fs::read_to_string(&path).unwrap_or_default()
        } else {
            String::new()
        };
        if text.is_empty() {
            text = format!("{VALIDATION_HEADER}\n");
        }
        let (mut best, mut validated) = (None, 0u64);
        for row in text.lines().skip(1) {
            let f: Vec<&str> = row.split(',').collect();
            let bad =
                || LearnError::Checkpoint(format!("{}: malformed row `{row}`", path.display()));
            let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).ok_or_else(bad);
            validated = validated.max(num(0)? as u64);
            if f.get(6) == Some(&"1") {
                best = Some((num(2)?, -num(4)?));
            }
        }
        Ok(Self {
            path,
            text,
            best,
            validated,
        })
    }

    /// Validates the checkpoint of `done` episodes in the run folder `out`, keeps it as the
    /// policy when it is the best so far, and logs the row.
    fn validate<E: Environment + Send>(
        &mut self,
        done: u64,
        make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
        learn: &AlgoConfig,
        out: &Path,
        validation: &Validation,
    ) -> Result<(), LearnError> {
        let t = Instant::now();
        let mut env = make_env(0)?;
        let ckpt = out.join(CHECKPOINT_DIR);
        let mut agent = load_agent_in(learn, env.obs_dim(), env.action_dim(), &ckpt)?;
        let r = EvalSummary::of(&evaluate_agent(
            &mut env,
            agent.as_mut(),
            validation.games,
            validation.seed,
        )?);
        let key = (r.wr, -r.mean_steps);
        let better = self.best.is_none_or(|b| key > b);
        if better {
            self.best = Some(key);
            let found = checkpoint::find_checkpoint(&ckpt)
                .ok_or_else(|| LearnError::Checkpoint("no checkpoint to keep".into()))?;
            let (tensors, state) = checkpoint::load(&found)?;
            checkpoint::save_atomic(&out.join(POLICY_DIR), &tensors, &state)?;
        }
        self.text.push_str(&format!(
            "{done},{},{},{},{},{},{},{:.3}\n",
            validation.games,
            r.wr,
            r.tr,
            r.mean_steps,
            r.mean_return,
            u8::from(better),
            t.elapsed().as_secs_f64()
        ));
        write_atomic(&self.path, self.text.as_bytes())?;
        self.validated = done;
        Ok(())
    }
}

/// The run folder's selected policy ([`train_validated`]); [`load_agent`] prefers it to the
/// last checkpoint.
pub const POLICY_DIR: &str = "policy";

/// The training episode of a run folder's selected policy, if it has one.
pub fn selected_episode(run_dir: &Path) -> Option<u64> {
    let dir = checkpoint::find_checkpoint(&run_dir.join(POLICY_DIR))?;
    let text = std::fs::read_to_string(dir.join(checkpoint::STATE_FILE)).ok()?;
    serde_json::from_str::<serde_json::Value>(&text).ok()?["episode"].as_u64()
}

/// The training episode of the policy that a run folder's `validation.csv` says was kept
/// last (the last row marked best), if it says one was.
fn logged_policy_episode(run_dir: &Path) -> Option<u64> {
    let text = std::fs::read_to_string(run_dir.join(VALIDATION_FILE)).ok()?;
    text.lines()
        .skip(1)
        .filter(|row| row.split(',').nth(6) == Some("1"))
        .filter_map(|row| row.split(',').next()?.parse().ok())
        .last()
}

/// The trained agent of a run folder, its answer (deterministic `act(obs, false)` for
/// evaluation): the selected policy (`policy/`, [`train_validated`]) of a validated run, the
/// last checkpoint of one without validation. A validated run whose `policy/` is missing is
/// refused by name, never replaced by the last checkpoint silently; that takes
/// [`load_last_checkpoint`].
pub fn load_agent(
    learn: &AlgoConfig,
    obs_dim: usize,
    act_dim: usize,
    run_dir: &Path,
) -> Result<Box<dyn Agent>, LearnError> {
    let policy = run_dir.join(POLICY_DIR);
    if checkpoint::find_checkpoint(&policy).is_some() {
        return load_agent_in(learn, obs_dim, act_dim, &policy);
    }
    if let Some(episode) = logged_policy_episode(run_dir) {
        return Err(LearnError::Checkpoint(format!(
            "{}: the run's kept policy (episode {episode}, the best on its validation games, \
             {VALIDATION_FILE}) is missing or incomplete; restore it, or evaluate the last \
             checkpoint instead, explicitly (`explorer eval --last-checkpoint`)",
            policy.display()
        )));
    }
    load_agent_in(learn, obs_dim, act_dim, &run_dir.join(CHECKPOINT_DIR))
}

/// The agent of a run folder's last checkpoint, whether or not the run kept another policy
/// (a diagnostic; [`load_agent`] gives the run's answer).
pub fn load_last_checkpoint(
    learn: &AlgoConfig,
    obs_dim: usize,
    act_dim: usize,
    run_dir: &Path,
) -> Result<Box<dyn Agent>, LearnError> {
    load_agent_in(learn, obs_dim, act_dim, &run_dir.join(CHECKPOINT_DIR))
}

/// An untrained agent of `learn`, to load a checkpoint into.
fn fresh_agent(
    learn: &AlgoConfig,
    obs_dim: usize,
    act_dim: usize,
) -> Result<Box<dyn Agent>, LearnError> {
    learn.validate()?;
    let rng = stream_rng(0, streams::LEARNER);
    learn.agent(obs_dim, act_dim, rng)
}

/// The agent of the checkpoint folder `dir`.
fn load_agent_in(
    learn: &AlgoConfig,
    obs_dim: usize,
    act_dim: usize,
    dir: &Path,
) -> Result<Box<dyn Agent>, LearnError> {
    let mut agent = fresh_agent(learn, obs_dim, act_dim)?;
    load_agent_from(dir, agent.as_mut())?;
    Ok(agent)
}
