//! The training loop of the replay-based learners, the run folder every training loop writes, per-episode metrics, checkpoints with
//! resume, and the evaluation of a frozen policy.
//!
//! A run folder holds `metrics.csv` (one row per training episode) and `checkpoint/` (see
//! [`crate::checkpoint`]); the caller adds the resolved configuration. Episode `e` of a run
//! with seed `s` resets the environment with `derive_seed(s, e)`, and checkpoints fall between
//! episodes, so a resumed run replays exactly what an uninterrupted one would have done: the
//! CSV rows after the last checkpoint are dropped and re-run.

use crate::LearnError;
use crate::checkpoint::{self, TensorMap};
use crate::common::{Agent, OffPolicyAgent, UpdateStats, derive_seed, stream_rng};
use crate::env::{Environment, EpisodeSummary, Outcome};
use crate::replay::ReplayMemory;
use rand::Rng;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The metrics file of a run.
pub const METRICS_FILE: &str = "metrics.csv";
/// The checkpoint folder of a run.
pub const CHECKPOINT_DIR: &str = "checkpoint";
/// Header of `metrics.csv`. `wall_s` (seconds since the run started, summed over resumed
/// sessions) is last, the only column that differs between identical runs.
pub const CSV_HEADER: &str = "episode,steps,return,outcome,mar,bha,facing,total_steps,updates,critic_loss,actor_loss,alpha,wall_s";

/// Salt of the evaluation episode seeds (so evaluation never replays training episodes).
const EVAL_SALT: u64 = 0x5EED_E7A1_0000_0001;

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
}

/// One row of `metrics.csv`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct EpisodeRow {
    /// Episode index (0-based).
    pub episode: u64,
    /// The environment's report.
    pub report: EpisodeSummary,
    /// Environment steps so far in the run.
    pub total_steps: u64,
    /// Gradient updates so far.
    pub updates: u64,
    /// Mean update statistics over the episode.
    pub stats: UpdateStats,
    /// Seconds since the run started.
    pub wall_s: f64,
}

impl EpisodeRow {
    /// The CSV line (without newline).
    pub fn csv(&self) -> String {
        let r = &self.report;
        format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{:.3}",
            self.episode,
            r.steps,
            r.episode_return,
            r.outcome.name(),
            r.mean_accumulated_reward,
            r.bha,
            r.facing_angle,
            self.total_steps,
            self.updates,
            self.stats.critic_loss,
            self.stats.actor_loss,
            self.stats.alpha,
            self.wall_s
        )
    }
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

/// Trains the replay-based `agent` on `env` with `memory`, writing metrics and checkpoints
/// into `opts.out`. `on_episode` sees every finished episode (for progress bars).
/// [`crate::session::train`] is the entry point for every algorithm; this is its DDPG/SAC loop.
pub fn train<E: Environment>(
    env: &mut E,
    agent: &mut dyn OffPolicyAgent,
    memory: &mut ReplayMemory,
    common: &crate::common::OffPolicyConfig,
    opts: &TrainOptions,
    mut on_episode: impl FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    let (mut log, restored) = RunLog::open(opts)?;
    if let Some((mut tensors, json)) = restored {
        agent
            .load(&mut tensors, &json["agent"])
            .map_err(|e| in_checkpoint(&opts.out.join(CHECKPOINT_DIR), e))?;
        restore_memory(memory, &mut tensors, &json["memory"])?;
    }
    let mut session_episodes = 0;
    while log.state.episode < opts.episodes {
        if opts.stop_after.is_some_and(|n| session_episodes >= n) {
            break;
        }
        if log.time_up(opts) {
            save_checkpoint(&mut log, agent, memory)?;
            break;
        }
        env.reset(derive_seed(opts.seed, log.state.episode))?;
        agent.start_episode();
        agent.observe(env.observation());
        let mut sum = UpdateStats::default();
        let mut rounds = 0u64;
        let report = loop {
            let obs = env.observation().to_vec();
            let action = if (log.state.total_steps as usize) < common.learning_starts {
                agent.random_action()
            } else {
                agent.act(&obs, true)
            };
            let step = env.step(&action)?;
            memory.push(
                &obs,
                &action,
                step.reward as f32,
                env.observation(),
                step.terminated,
            );
            log.state.total_steps += 1;
            if log.state.total_steps as usize >= common.learning_starts
                && memory.len() >= common.batch_size
                && log.state.total_steps % common.train_every as u64 == 0
            {
                for _ in 0..common.gradient_steps {
                    let s = agent.update(memory);
                    sum.critic_loss += s.critic_loss;
                    sum.actor_loss += s.actor_loss;
                    sum.alpha += s.alpha;
                    rounds += 1;
                }
            }
            if step.done() {
                break episode_report(&step)?;
            }
        };
        if rounds > 0 {
            let k = rounds as f64;
            sum = UpdateStats {
                critic_loss: sum.critic_loss / k,
                actor_loss: sum.actor_loss / k,
                alpha: sum.alpha / k,
            };
        }
        let row = log.row(report, agent.updates(), sum);
        log.write(&row)?;
        on_episode(&row);
        session_episodes += 1;
        if log.checkpoint_due(opts) {
            save_checkpoint(&mut log, agent, memory)?;
        }
    }
    log.finish(agent.updates())
}

/// The report of a step that ended an episode (an error when the environment gave none).
pub(crate) fn episode_report(step: &crate::env::StepResult) -> Result<EpisodeSummary, LearnError> {
    step.episode.ok_or_else(|| {
        LearnError::Env(crate::env::EnvError(
            "episode ended without a report".into(),
        ))
    })
}

/// Counters of a run, stored in `state.json`.
#[derive(Clone, Debug, Default)]
pub(crate) struct RunState {
    /// Next episode to run (= rows in `metrics.csv`).
    pub episode: u64,
    /// Environment steps of the run.
    pub total_steps: u64,
    /// Wall-clock seconds of the run at the last checkpoint.
    pub wall_s: f64,
}

impl RunState {
    fn from_json(v: &serde_json::Value) -> Result<Self, LearnError> {
        let bad = |k: &str| LearnError::Checkpoint(format!("state.json: bad `{k}`"));
        Ok(Self {
            episode: v["episode"].as_u64().ok_or_else(|| bad("episode"))?,
            total_steps: v["total_steps"]
                .as_u64()
                .ok_or_else(|| bad("total_steps"))?,
            wall_s: v["wall_s"].as_f64().ok_or_else(|| bad("wall_s"))?,
        })
    }
}

/// The run folder every training loop writes: `metrics.csv` (rows in episode order) and the
/// atomic `checkpoint/`, with the run's counters and its wall clock across sessions.
pub(crate) struct RunLog {
    csv_path: PathBuf,
    csv: std::fs::File,
    ckpt_dir: PathBuf,
    /// The run's counters.
    pub state: RunState,
    start: Instant,
    wall_offset: f64,
    session_episodes: u64,
}

impl RunLog {
    /// Creates the run folder (a fresh `metrics.csv`), or with `opts.resume` loads its
    /// checkpoint, drops the CSV rows after it and returns its tensors and state.
    #[allow(clippy::type_complexity)]
    pub fn open(
        opts: &TrainOptions,
    ) -> Result<(Self, Option<(TensorMap, serde_json::Value)>), LearnError> {
        std::fs::create_dir_all(&opts.out).map_err(|e| LearnError::io(&opts.out, e))?;
        let csv_path = opts.out.join(METRICS_FILE);
        let ckpt_dir = opts.out.join(CHECKPOINT_DIR);
        let mut state = RunState::default();
        let mut restored = None;
        if opts.resume {
            let found = checkpoint::find_checkpoint(&ckpt_dir).ok_or_else(|| {
                LearnError::Checkpoint(format!("no checkpoint in {}", opts.out.display()))
            })?;
            let (tensors, json) = checkpoint::load(&found)?;
            state = RunState::from_json(&json).map_err(|e| in_checkpoint(&found, e))?;
            resume_csv(&csv_path, state.episode)?;
            restored = Some((tensors, json));
        } else {
            std::fs::write(&csv_path, format!("{CSV_HEADER}\n"))
                .map_err(|e| LearnError::io(&csv_path, e))?;
        }
        let csv = std::fs::OpenOptions::new()
            .append(true)
            .open(&csv_path)
            .map_err(|e| LearnError::io(&csv_path, e))?;
        Ok((
            Self {
                csv_path,
                csv,
                ckpt_dir,
                wall_offset: state.wall_s,
                state,
                start: Instant::now(),
                session_episodes: 0,
            },
            restored,
        ))
    }

    /// Seconds since the run started (all sessions).
    pub fn wall_s(&self) -> f64 {
        self.wall_offset + self.start.elapsed().as_secs_f64()
    }

    /// Whether this session has used up `opts.time_limit_s`.
    pub fn time_up(&self, opts: &TrainOptions) -> bool {
        opts.time_limit_s
            .is_some_and(|limit| self.start.elapsed().as_secs_f64() >= limit)
    }

    /// The row of the next episode, with the run's counters now.
    pub fn row(&self, report: EpisodeSummary, updates: u64, stats: UpdateStats) -> EpisodeRow {
        EpisodeRow {
            episode: self.state.episode,
            report,
            total_steps: self.state.total_steps,
            updates,
            stats,
            wall_s: self.wall_s(),
        }
    }

    /// Appends `row` (the next episode's) to `metrics.csv` and counts the episode.
    pub fn write(&mut self, row: &EpisodeRow) -> Result<(), LearnError> {
        debug_assert_eq!(row.episode, self.state.episode);
        writeln!(self.csv, "{}", row.csv()).map_err(|e| LearnError::io(&self.csv_path, e))?;
        self.state.episode += 1;
        self.session_episodes += 1;
        Ok(())
    }

    /// Whether a checkpoint is due after the episode just written: at the end of the run or
    /// every `opts.checkpoint_every` episodes.
    pub fn checkpoint_due(&self, opts: &TrainOptions) -> bool {
        let e = self.state.episode;
        e == opts.episodes || (opts.checkpoint_every > 0 && e.is_multiple_of(opts.checkpoint_every))
    }

    /// Flushes the CSV and writes the checkpoint atomically: `tensors`, and `state.json` with
    /// the run's counters plus the fields of `extra` (an object).
    pub fn save(
        &mut self,
        tensors: &TensorMap,
        extra: serde_json::Value,
    ) -> Result<(), LearnError> {
        self.csv
            .flush()
            .map_err(|e| LearnError::io(&self.csv_path, e))?;
        self.state.wall_s = self.wall_s();
        let mut json = serde_json::json!({
            "episode": self.state.episode,
            "total_steps": self.state.total_steps,
            "wall_s": self.state.wall_s,
            "version": env!("CARGO_PKG_VERSION"),
        });
        if let (Some(map), serde_json::Value::Object(more)) = (json.as_object_mut(), extra) {
            map.extend(more);
        }
        checkpoint::save_atomic(&self.ckpt_dir, tensors, &json)
    }

    /// Flushes the CSV and summarises the session.
    pub fn finish(mut self, updates: u64) -> Result<TrainSummary, LearnError> {
        self.csv
            .flush()
            .map_err(|e| LearnError::io(&self.csv_path, e))?;
        Ok(TrainSummary {
            episodes: self.state.episode,
            total_steps: self.state.total_steps,
            updates,
            session_s: self.start.elapsed().as_secs_f64(),
        })
    }
}

fn save_checkpoint(
    log: &mut RunLog,
    agent: &dyn Agent,
    memory: &ReplayMemory,
) -> Result<(), LearnError> {
    let mut tensors = TensorMap::default();
    let agent_state = agent.save(&mut tensors);
    let cols = memory.columns();
    let n = cols.rewards.len();
    let (o, a) = (memory.obs_dim(), memory.act_dim());
    tensors.insert("replay.obs", vec![n, o], cols.obs.to_vec());
    tensors.insert("replay.actions", vec![n, a], cols.actions.to_vec());
    tensors.insert("replay.rewards", vec![n], cols.rewards.to_vec());
    tensors.insert("replay.next_obs", vec![n, o], cols.next_obs.to_vec());
    tensors.insert("replay.terminated", vec![n], cols.terminated.to_vec());
    tensors.insert(
        "replay.priorities",
        vec![cols.priorities.len()],
        cols.priorities.clone(),
    );
    let json = serde_json::json!({
        "agent": agent_state,
        "memory": { "pos": cols.pos, "max_priority": cols.max_priority },
    });
    log.save(&tensors, json)
}

fn restore_memory(
    memory: &mut ReplayMemory,
    t: &mut TensorMap,
    json: &serde_json::Value,
) -> Result<(), LearnError> {
    let pos = json["pos"]
        .as_u64()
        .ok_or_else(|| LearnError::Checkpoint("memory.pos".into()))? as usize;
    let max_priority = json["max_priority"].as_f64().unwrap_or(1.0);
    memory.restore(
        pos,
        t.take("replay.obs")?,
        t.take("replay.actions")?,
        t.take("replay.rewards")?,
        t.take("replay.next_obs")?,
        t.take("replay.terminated")?,
        t.take("replay.priorities")?,
        max_priority,
    );
    Ok(())
}

/// Checks `metrics.csv` against a checkpoint of `episodes` episodes and keeps the header and
/// the rows of episodes `< episodes`: the rows after them (those of a session killed after its
/// last checkpoint, a cut last row among them) are dropped, so the file is repaired. A file
/// whose header is not [`CSV_HEADER`], or whose first `episodes` rows are not episodes
/// `0 … episodes − 1`, whole and in order, is refused with what is wrong: resuming would
/// append to a history that is not the checkpoint's. The file is rewritten atomically.
fn resume_csv(path: &Path, episodes: u64) -> Result<(), LearnError> {
    let text = std::fs::read_to_string(path).map_err(|e| LearnError::io(path, e))?;
    let damaged = |what: String| {
        LearnError::Checkpoint(format!(
            "{}: {what}, but the checkpoint is at episode {episodes}; the file is damaged: \
             restore it from a copy, or start the run again with --overwrite",
            path.display()
        ))
    };
    let fields = CSV_HEADER.split(',').count();
    let mut lines = text.split_inclusive('\n');
    if lines.next().map(str::trim_end) != Some(CSV_HEADER) {
        return Err(damaged("the first line is not the metrics header".into()));
    }
    let mut out = format!("{CSV_HEADER}\n");
    for want in 0..episodes {
        let line = match lines.next() {
            Some(l) if l.ends_with('\n') => l,
            _ => return Err(damaged(format!("it holds {want} whole rows"))),
        };
        let row = line.trim_end();
        match row.split(',').next().map(str::parse::<u64>) {
            Some(Ok(e)) if e == want => {}
            _ => {
                return Err(damaged(format!(
                    "row {} is `{}`, not episode {want}",
                    want + 1,
                    row.chars().take(40).collect::<String>()
                )));
            }
        }
        if row.split(',').count() != fields {
            return Err(damaged(format!(
                "the row of episode {want} has {} fields, not {fields}",
                row.split(',').count()
            )));
        }
        out.push_str(row);
        out.push('\n');
    }
    let tmp = path.with_extension("csv.tmp");
    std::fs::write(&tmp, out).map_err(|e| LearnError::io(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| LearnError::io(path, e))
}

/// Restores only the agent (networks) from a run's checkpoint, for evaluation.
pub fn load_agent(run: &Path, agent: &mut dyn Agent) -> Result<u64, LearnError> {
    load_agent_from(&run.join(CHECKPOINT_DIR), agent)
}

/// Loads the checkpoint folder `dir` (a run's `checkpoint/` or `policy/`) into `agent`;
/// returns its episode count.
pub fn load_agent_from(dir: &Path, agent: &mut dyn Agent) -> Result<u64, LearnError> {
    let run = dir;
    let found = checkpoint::find_checkpoint(dir)
        .ok_or_else(|| LearnError::Checkpoint(format!("no checkpoint in {}", run.display())))?;
    let (mut tensors, json) = checkpoint::load(&found)?;
    // A diverged run's weights would fly NaN actions: refuse them here, by name.
    if let Some((name, _)) = tensors
        .tensors
        .iter()
        .find(|(_, (_, data))| data.iter().any(|v| !v.is_finite()))
    {
        return Err(LearnError::Checkpoint(format!(
            "{}: tensor `{name}` holds non-finite values (NaN or infinity): the policy cannot \
             act; the run diverged or the file is damaged (an earlier checkpoint or a new run \
             is needed)",
            found.join(checkpoint::TENSORS_FILE).display()
        )));
    }
    agent
        .load(&mut tensors, &json["agent"])
        .map_err(|e| in_checkpoint(&found, e))?;
    Ok(json["episode"].as_u64().unwrap_or(0))
}

/// A checkpoint error with the checkpoint folder it came from.
pub(crate) fn in_checkpoint(dir: &Path, e: LearnError) -> LearnError {
    match e {
        LearnError::Checkpoint(m) => LearnError::Checkpoint(format!("{}: {m}", dir.display())),
        other => other,
    }
}

/// Training episodes behind a run folder's checkpoint.
pub fn trained_episodes(run: &Path) -> Result<u64, LearnError> {
    let dir = checkpoint::find_checkpoint(&run.join(CHECKPOINT_DIR))
        .ok_or_else(|| LearnError::Checkpoint(format!("no checkpoint in {}", run.display())))?;
    let p = dir.join(checkpoint::STATE_FILE);
    let text = std::fs::read_to_string(&p).map_err(|e| LearnError::io(&p, e))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| LearnError::Checkpoint(format!("{}: {e}", p.display())))?;
    Ok(json["episode"].as_u64().unwrap_or(0))
}

/// Aggregate test metrics (§5.3). Keys match the game's `Rates` / `explorer baseline --json`.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EvalSummary {
    /// Episodes evaluated.
    pub episodes: u64,
    /// Win rate WR (share of wins).
    pub wr: f64,
    /// Tracking rate TR.
    pub tr: f64,
    /// Share of misses.
    pub miss: f64,
    /// Mean episode length.
    pub mean_steps: f64,
    /// Mean behaviour angle.
    pub bha: f64,
    /// Mean MAR (Eq. 23).
    pub mar: f64,
    /// Mean facing angle.
    pub facing: f64,
    /// Mean undiscounted return.
    pub mean_return: f64,
}

impl EvalSummary {
    /// Aggregates episode reports.
    pub fn of(reports: &[EpisodeSummary]) -> Self {
        let n = reports.len().max(1) as f64;
        let share = |o: Outcome| reports.iter().filter(|r| r.outcome == o).count() as f64 / n;
        let mean = |f: fn(&EpisodeSummary) -> f64| reports.iter().map(f).sum::<f64>() / n;
        Self {
            episodes: reports.len() as u64,
            wr: share(Outcome::Win),
            tr: share(Outcome::Track),
            miss: share(Outcome::Miss),
            mean_steps: mean(|r| r.steps as f64),
            bha: mean(|r| r.bha),
            mar: mean(|r| r.mean_accumulated_reward),
            facing: mean(|r| r.facing_angle),
            mean_return: mean(|r| r.episode_return),
        }
    }
}

/// The game seed of test episode `j` of an evaluation seeded `seed` (`explorer render --seed`
/// replays it).
pub fn eval_game_seed(seed: u64, j: u64) -> u64 {
    derive_seed(seed ^ EVAL_SALT, j)
}

/// Runs `episodes` test episodes with `policy` (observation → action). Episode `j` resets with
/// a seed derived from `(seed, j)` only, so two policies evaluated with one seed meet the
/// same episodes.
pub fn evaluate<E: Environment>(
    env: &mut E,
    mut policy: impl FnMut(&[f32]) -> Vec<f32>,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    evaluate_episodes(env, |_, o| policy(o), episodes, seed)
}

/// [`evaluate`] with a policy that is told when an episode starts (`first`).
fn evaluate_episodes<E: Environment>(
    env: &mut E,
    mut policy: impl FnMut(bool, &[f32]) -> Vec<f32>,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    let mut out = Vec::with_capacity(episodes as usize);
    for j in 0..episodes {
        env.reset(eval_game_seed(seed, j))?;
        let mut first = true;
        loop {
            let a = policy(first, env.observation());
            first = false;
            let s = env.step(&a)?;
            if s.done() {
                out.push(episode_report(&s)?);
                break;
            }
        }
    }
    Ok(out)
}

/// Evaluates the trained agent's deterministic action ([`Agent::start_episode`] at every
/// episode start, so a recurrent policy starts each episode afresh).
pub fn evaluate_agent<E: Environment>(
    env: &mut E,
    agent: &mut dyn Agent,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    evaluate_agent_with(env, agent, false, episodes, seed)
}

/// [`evaluate_agent`], sampling the agent's actions as in training when `explore`.
pub fn evaluate_agent_with<E: Environment>(
    env: &mut E,
    agent: &mut dyn Agent,
    explore: bool,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    evaluate_episodes(
        env,
        |first, o| {
            if first {
                agent.start_episode();
            }
            agent.act(o, explore)
        },
        episodes,
        seed,
    )
}

/// Evaluates the Random agent (uniform actions in `[−1, 1]^act`, seeded by `seed`).
pub fn evaluate_random<E: Environment>(
    env: &mut E,
    episodes: u64,
    seed: u64,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    let act = env.action_dim();
    let mut rng = stream_rng(seed, 7);
    evaluate(
        env,
        |_| (0..act).map(|_| rng.random_range(-1.0..1.0)).collect(),
        episodes,
        seed,
    )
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
