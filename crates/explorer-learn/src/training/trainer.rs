//! The one training loop. It owns everything a run does around learning: the run folder
//! ([`crate::training::run_folder`]), the episode order of `metrics.csv`, when a session stops (the
//! run's episode count, `stop_after`, the time limit), checkpoints and resume. A learner
//! family plugs in through [`FamilyRun`]: it is asked to play a range of training episodes and
//! hands each finished one back through [`Run::finished`], in whatever order its episodes
//! end; the trainer writes the rows in episode order.
//!
//! The contract every family keeps, which makes a resumed run equal an uninterrupted one:
//! - training episode `e` resets its environment with `derive_seed(seed, e)`;
//! - a checkpoint falls between episodes: the trainer asks for ranges that end at the next
//!   checkpoint (every `checkpoint_every` episodes and at the end of the session) and saves
//!   once every episode of the range is written and handed back;
//! - everything a family needs to continue is in what [`FamilyRun::save`] stores.
//!
//! The families: the replay learners (DDPG, SAC: [`crate::training::offpolicy`]), PPO's batches of
//! whole episodes ([`crate::algos::ppo`]) and A3C's workers ([`crate::algos::a3c`]).

use crate::LearnError;
use crate::adapters::env::{EpisodeSummary, StepResult};
use crate::common::UpdateStats;
use crate::training::run_folder::{EpisodeRow, RunLog, in_checkpoint};
use explorer_nn::tensors::TensorMap;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::PathBuf;

/// How a training run proceeds.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Training episodes in total (a resumed run continues up to this count).
    pub episodes: u64,
    /// Run seed: network initialisation, sampling, noise and the episode seeds.
    pub seed: u64,
    /// Write a checkpoint every this many episodes (and at the end); 0: only at the end.
    pub checkpoint_every: u64,
    /// The run folder.
    pub out: PathBuf,
    /// Continue from the run folder's checkpoint instead of starting afresh.
    pub resume: bool,
    /// Stop after this many episodes of this session (for tests that simulate a kill).
    pub stop_after: Option<u64>,
    /// Stop (with a checkpoint) once this session has trained this many seconds; `--resume`
    /// continues later. DDPG, SAC and A3C finish the episodes they are playing first; PPO
    /// stops at once and drops the episodes still running, which a resumed run replays
    /// identically.
    pub time_limit_s: Option<f64>,
    /// The run's budget of environment steps (`--max-steps`, for comparisons at equal
    /// samples): training stops at the first episode boundary at or after it, as it stops
    /// at the time limit (checkpointed; a resumed run with a larger budget continues).
    /// `None`: no step budget.
    pub max_steps: Option<u64>,
}

/// What a finished (or stopped) training session returns.
#[derive(Clone, Debug)]
pub struct TrainSummary {
    /// Episodes completed in the run (all sessions).
    pub episodes: u64,
    /// Environment steps in the run.
    pub total_steps: u64,
    /// Gradient updates in the run.
    pub updates: u64,
    /// Wall-clock seconds of this session.
    pub session_s: f64,
}

/// A run of one family of learners (`OffPolicy`, `PpoRun`, `PpoRolloutRun`, `A3cRun`) as the
/// trainer drives it: the algorithm-independent loop is [`train`]; the family plays episodes
/// and saves its state.
pub trait FamilyRun {
    /// What a finished episode carries back to the learner once its row is written (PPO:
    /// its trajectory, for the batch; `()` for the others).
    type Episode;

    /// Whether a resumed run replays, identically, the episodes this learner handed back
    /// but the trainer did not write (PPO's: nothing of theirs is learned before their
    /// rows are written). The step budget is exact for such learners. DDPG, SAC and A3C
    /// learn inside an episode; they keep the default, `false`.
    const REPLAYS_UNWRITTEN: bool = false;

    /// Plays training episodes `episodes`, handing each finished one to [`Run::finished`].
    /// It may stop early once [`Run::time_up`]; the episodes it has not handed back are
    /// replayed by a resumed run.
    fn play(
        &mut self,
        episodes: Range<u64>,
        run: &mut Run<'_, Self::Episode>,
    ) -> Result<(), LearnError>;

    /// Stores what the learner needs to continue: tensors into `t`, the rest returned as the
    /// fields of `state.json` (an object; `agent` holds the networks' state).
    fn save(&self, t: &mut TensorMap) -> serde_json::Value;

    /// Inverse of [`FamilyRun::save`].
    fn restore(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError>;

    /// Gradient updates so far.
    fn updates(&self) -> u64;

    /// Called once the session's last episode is written.
    fn end_session(&mut self) {}
}

/// A finished training episode, as a learner hands it to [`Run::finished`].
#[derive(Clone, Debug)]
pub struct Finished<T> {
    /// Its index.
    pub episode: u64,
    /// The environment's report.
    pub report: EpisodeSummary,
    /// The learner's steps in it (added to the run's `total_steps`).
    pub steps: u64,
    /// The learner's gradient updates when it ended.
    pub updates: u64,
    /// Mean update statistics over it.
    pub stats: UpdateStats,
    /// What the learner gets back once its row is written.
    pub payload: T,
}

/// The trainer's side of a session, as a learner sees it while it plays.
pub struct Run<'a, T> {
    log: RunLog,
    opts: &'a TrainOptions,
    waiting: BTreeMap<u64, Finished<T>>,
    on_episode: &'a mut dyn FnMut(&EpisodeRow),
    /// [`FamilyRun::REPLAYS_UNWRITTEN`] of the learner playing.
    strict_budget: bool,
}

impl<T> Run<'_, T> {
    /// The run seed.
    pub fn seed(&self) -> u64 {
        self.opts.seed
    }

    /// The run's training episodes in total.
    pub fn episodes(&self) -> u64 {
        self.opts.episodes
    }

    /// The next episode whose row is due (= rows written).
    pub fn next_row(&self) -> u64 {
        self.log.state.episode
    }

    /// The run's environment steps in the rows written so far.
    pub fn total_steps(&self) -> u64 {
        self.log.state.total_steps
    }

    /// The run's step budget, if it has one.
    pub fn max_steps(&self) -> Option<u64> {
        self.opts.max_steps
    }

    /// Whether this session has used up its time limit, or the run its step budget
    /// ([`TrainOptions::max_steps`]).
    pub fn time_up(&self) -> bool {
        self.opts
            .time_limit_s
            .is_some_and(|limit| self.log.session_s() >= limit)
            || self.steps_spent()
    }

    /// How far the run has come, in `[0, 1]`: the share of its episodes written, or of its
    /// step budget used, whichever is larger (the learning-rate schedules' clock).
    pub fn progress(&self) -> f64 {
        let by_episodes = self.next_row() as f64 / self.episodes().max(1) as f64;
        let by_steps = self
            .opts
            .max_steps
            .map_or(0.0, |max| self.total_steps() as f64 / max.max(1) as f64);
        by_episodes.max(by_steps).min(1.0)
    }

    /// Whether the rows written so far have used up the run's step budget. For a learner
    /// that replays the episodes it handed back unwritten ([`FamilyRun::REPLAYS_UNWRITTEN`]) no
    /// row is written after that, so the budget ends the run at the first episode boundary
    /// at or after it; the others write the episodes they had in flight.
    pub fn steps_spent(&self) -> bool {
        self.opts
            .max_steps
            .is_some_and(|max| self.log.state.total_steps >= max)
    }

    /// Takes a finished episode; writes the rows that are now due, in episode order, and
    /// returns their payloads in that order. Once the step budget is spent, nothing more is
    /// written.
    pub fn finished(&mut self, episode: Finished<T>) -> Result<Vec<T>, LearnError> {
        self.waiting.insert(episode.episode, episode);
        let mut written = Vec::new();
        while !(self.strict_budget && self.steps_spent())
            && let Some(f) = self.waiting.remove(&self.log.state.episode)
        {
            let row = self.log.write(f.report, f.steps, f.updates, f.stats)?;
            (self.on_episode)(&row);
            written.push(f.payload);
        }
        Ok(written)
    }

    fn checkpoint<L: FamilyRun<Episode = T>>(&mut self, learner: &L) -> Result<(), LearnError> {
        let mut t = TensorMap::default();
        let state = learner.save(&mut t);
        self.log.save(&t, state)
    }
}

/// Trains `learner` as `opts` says (see the module docs); `on_episode` sees every row, in
/// episode order, on the calling thread.
pub fn train<L: FamilyRun>(
    learner: &mut L,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    let (log, restored) = RunLog::open(&opts.out, opts.resume)?;
    if let Some((mut t, state)) = restored {
        learner
            .restore(&mut t, &state)
            .map_err(|e| in_checkpoint(log.checkpoint_dir(), e))?;
    }
    let mut run = Run {
        log,
        opts,
        waiting: BTreeMap::new(),
        on_episode,
        strict_budget: L::REPLAYS_UNWRITTEN,
    };
    let session_end = opts
        .stop_after
        .map_or(opts.episodes, |n| (run.next_row() + n).min(opts.episodes));
    while run.next_row() < session_end {
        if run.time_up() {
            run.checkpoint(learner)?;
            break;
        }
        let from = run.next_row();
        let to = next_checkpoint(from, opts.checkpoint_every).min(session_end);
        learner.play(from..to, &mut run)?;
        if run.next_row() < to {
            // Stopped by the time limit: what is still waiting is replayed on resume.
            run.waiting.clear();
            run.checkpoint(learner)?;
            break;
        }
        let e = run.next_row();
        if e == opts.episodes
            || (opts.checkpoint_every > 0 && e.is_multiple_of(opts.checkpoint_every))
        {
            run.checkpoint(learner)?;
        }
    }
    learner.end_session();
    run.log.flush()?;
    Ok(TrainSummary {
        episodes: run.log.state.episode,
        total_steps: run.log.state.total_steps,
        updates: learner.updates(),
        session_s: run.log.session_s(),
    })
}

/// The first checkpoint after episode `from` (`u64::MAX` without periodic checkpoints).
fn next_checkpoint(from: u64, every: u64) -> u64 {
    from.checked_div(every)
        .map_or(u64::MAX, |q| (q + 1) * every)
}

/// The report of a step that ended an episode (an error when the environment gave none).
pub(crate) fn episode_report(step: &StepResult) -> Result<EpisodeSummary, LearnError> {
    step.episode.ok_or_else(|| {
        LearnError::Env(crate::adapters::env::EnvError(
            "episode ended without a report".into(),
        ))
    })
}

/// Runs `f` inside a rayon pool of `threads` threads (the tensor kernels use the current
/// pool), leaving the global pool alone.
pub fn with_threads<R: Send>(
    threads: usize,
    f: impl FnOnce() -> R + Send,
) -> Result<R, LearnError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| LearnError::config("threads", e.to_string()))?;
    Ok(pool.install(f))
}
