//! One cell from start to end: a learner trains on episodes `0..train` of the cell's stream
//! (resuming its run folder) and its frozen policy plays `train..episodes`; the Random agent
//! and the Expert play them all. The result is `episodes.csv` (every episode) and, written
//! last, `cell.json` (the summary, whose presence marks the cell finished).
//!
//! A cell's folder, `cells/<key>/` of the experiment: `config.json` (the resolved game and
//! player settings), `run/` (a learner's run folder, which `explorer eval --run` opens),
//! `episodes.csv` and `cell.json`.

use crate::env::TrainEnv;
use crate::run_config::RunConfig;
use crate::spec::{Cell, ExperimentSpec, Player};
use crate::{ProtocolError, Result, write_atomic, write_json_atomic};
use explorer_game::{Expert, GameConfig, Outcome, Policy, RandomAgent};
use explorer_learn::LearnError;
use explorer_learn::adapters::env::{Environment, EpisodeSummary};
use explorer_learn::adapters::game::GameEnv;
use explorer_learn::common::derive_seed;
use explorer_learn::preset::AlgoConfig;
use explorer_learn::training::eval::EvalSummary;
use explorer_learn::training::run_folder::{self, CHECKPOINT_DIR, EpisodeRow, METRICS_FILE};
use explorer_learn::training::session;
use explorer_learn::training::trainer::{TrainOptions, TrainSummary, with_threads};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The folder of the cells in an experiment folder.
pub const CELLS_DIR: &str = "cells";
/// A cell's per-episode file.
pub const EPISODES_FILE: &str = "episodes.csv";
/// A cell's summary (its presence marks the cell finished).
pub const CELL_FILE: &str = "cell.json";
/// Header of `episodes.csv`.
pub const EPISODES_HEADER: &str = "episode,phase,outcome,steps,return,mar,bha,facing,wall_s";

/// A cell's folder in the experiment folder `out`.
pub fn cell_dir(out: &Path, cell: &Cell) -> PathBuf {
    out.join(CELLS_DIR).join(cell.id())
}

/// A finished cell's summary (`cell.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CellSummary {
    /// The cell.
    pub cell: Cell,
    /// The training episodes' statistics.
    pub train: EvalSummary,
    /// The test episodes' statistics.
    pub test: EvalSummary,
    /// Training time CT in hours (the learner's training wall time; for Random and the
    /// Expert the time they took to play the training episodes).
    pub ct_hours: f64,
    /// Wall time of the whole cell, seconds (all sessions; 0 in rows committed without it).
    #[serde(default)]
    pub wall_s: f64,
    /// The `explorer` version that ran it (empty in rows committed without it).
    #[serde(default)]
    pub version: String,
    /// The id of the experiment it belongs to ([`ExperimentSpec::id`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub experiment_id: Option<String>,
    /// The fingerprint of its experiment's settings
    /// ([`ExperimentSpec::settings_fingerprint`]; cells before it: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<String>,
}

impl CellSummary {
    /// The summary of the finished cell `cell` of the experiment `spec` in the folder `out`,
    /// if it is. A `cell.json` of another cell, or of another experiment (its id), is refused
    /// by name: it was copied in, and counting it would merge two experiments.
    pub fn load(out: &Path, cell: &Cell, spec: &ExperimentSpec) -> Result<Option<CellSummary>> {
        let path = cell_dir(out, cell).join(CELL_FILE);
        if !path.exists() {
            return Ok(None);
        }
        let summary: CellSummary = crate::read_json(&path)?;
        let foreign = |what: String| {
            Err(ProtocolError::usage(format!(
                "{}: {what}; it was copied from another experiment folder: delete {} to run \
                 the cell in this experiment",
                path.display(),
                cell_dir(out, cell).display()
            )))
        };
        if summary.cell != *cell {
            return foreign(format!("this is the summary of cell {}", summary.cell.id()));
        }
        if let Some(ours) = &spec.id
            && summary.experiment_id.as_ref() != Some(ours)
        {
            return foreign(format!(
                "this cell belongs to {}, not to experiment {ours} (experiment.json)",
                summary
                    .experiment_id
                    .as_ref()
                    .map_or("an experiment without an id".to_string(), |t| format!(
                        "experiment {t}"
                    ))
            ));
        }
        Ok(Some(summary))
    }
}

/// One row of `episodes.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeLine {
    /// Episode index in the cell's stream.
    pub episode: u64,
    /// `train` or `test`.
    pub test: bool,
    /// The episode's metrics.
    pub report: EpisodeSummary,
    /// Seconds since the cell started (all sessions).
    pub wall_s: f64,
}

impl EpisodeLine {
    fn csv(&self) -> String {
        let r = &self.report;
        format!(
            "{},{},{},{},{},{},{},{},{:.3}",
            self.episode,
            if self.test { "test" } else { "train" },
            r.outcome.name(),
            r.steps,
            r.episode_return,
            r.mean_accumulated_reward,
            r.bha,
            r.facing_angle,
            self.wall_s
        )
    }

    /// Parses a line of `episodes.csv`.
    pub fn parse(line: &str) -> Option<EpisodeLine> {
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 9 {
            return None;
        }
        Some(EpisodeLine {
            episode: f[0].parse().ok()?,
            test: match f[1] {
                "test" => true,
                "train" => false,
                _ => return None,
            },
            report: EpisodeSummary {
                outcome: Outcome::from_name(f[2])?,
                steps: f[3].parse().ok()?,
                episode_return: f[4].parse().ok()?,
                mean_accumulated_reward: f[5].parse().ok()?,
                bha: f[6].parse().ok()?,
                facing_angle: f[7].parse().ok()?,
                steps_in_range: 0,
                min_distance: 0.0,
            },
            wall_s: f[8].parse().ok()?,
        })
    }
}

/// Reads a cell's `episodes.csv`.
pub fn read_episodes(path: &Path) -> Result<Vec<EpisodeLine>> {
    let text = std::fs::read_to_string(path).map_err(|e| ProtocolError::io(path, e))?;
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            EpisodeLine::parse(l)
                .ok_or_else(|| ProtocolError::malformed(path, format!("malformed line {}", i + 1)))
        })
        .collect()
}

/// Where a running cell stands, for a progress display.
#[derive(Clone, Debug, PartialEq)]
pub struct CellProgress {
    /// Episodes of the cell's stream played so far.
    pub done: u64,
    /// Episodes of the cell's stream.
    pub total: u64,
    /// `train` (with the win rate of the last 100 training episodes for a learner), `test`
    /// or `play` (the Random agent and the Expert).
    pub phase: &'static str,
    /// A learner's win rate over its last 100 training episodes.
    pub train_wr: Option<f64>,
}

/// The progress callback of a cell.
pub type OnProgress<'a> = &'a mut (dyn FnMut(&CellProgress) + Send);

/// How a call of [`run_cell`] ended.
#[derive(Clone, Debug, PartialEq)]
pub enum CellOutcome {
    /// The cell is finished (its `cell.json` written).
    Finished(Box<CellSummary>),
    /// The deadline stopped its training first (its run folder is checkpointed; run it again
    /// to continue).
    Stopped,
}

/// Runs `cell` of the experiment in `out` to its end, continuing whatever an earlier session
/// left (a finished cell is left alone). `deadline` stops training (the cell stays
/// unfinished); `progress` sees every episode.
pub fn run_cell(
    spec: &ExperimentSpec,
    cell: &Cell,
    out: &Path,
    deadline: Option<Instant>,
    progress: OnProgress<'_>,
) -> Result<CellOutcome> {
    if let Some(done) = CellSummary::load(out, cell, spec)? {
        return Ok(CellOutcome::Finished(Box::new(done)));
    }
    let dir = cell_dir(out, cell);
    // One writer per cell (its folder holds the cell's files and its run folder); another
    // process may have finished it while this one looked.
    let _writer = run_folder::FolderLock::acquire(&dir)?;
    if let Some(done) = CellSummary::load(out, cell, spec)? {
        return Ok(CellOutcome::Finished(Box::new(done)));
    }
    let game = spec.game(cell)?;
    let start = Instant::now();
    let lines = match cell.algo {
        Player::Random | Player::Expert => {
            write_json_atomic(
                &dir.join("config.json"),
                &serde_json::json!({
                    "cell": cell, "game": game, "player": cell.algo, "experiment_id": spec.id,
                }),
            )?;
            play_scripted(&game, cell.algo, cell.seed, spec, progress)?
        }
        Player::Learner(algo) => {
            let learn = spec.learner(algo)?;
            write_json_atomic(
                &dir.join("config.json"),
                &serde_json::json!({
                    "cell": cell, "game": game, "learn": learn, "preset": spec.preset,
                    "experiment_id": spec.id,
                }),
            )?;
            let learner = Learner {
                cell,
                game: &game,
                learn: &learn,
                seed: cell.seed,
                spec,
            };
            match learner.train_and_test(&dir, deadline, progress)? {
                Some(lines) => lines,
                None => return Ok(CellOutcome::Stopped),
            }
        }
    };
    let summary = write_cell(cell, spec, &dir, &lines, start)?;
    Ok(CellOutcome::Finished(Box::new(summary)))
}

/// Writes a finished cell's `episodes.csv`, then its `cell.json`.
fn write_cell(
    cell: &Cell,
    spec: &ExperimentSpec,
    dir: &Path,
    lines: &[EpisodeLine],
    start: Instant,
) -> Result<CellSummary> {
    let mut csv = String::from(EPISODES_HEADER);
    csv.push('\n');
    for l in lines {
        csv.push_str(&l.csv());
        csv.push('\n');
    }
    write_atomic(&dir.join(EPISODES_FILE), csv.as_bytes())?;
    let of = |test: bool| {
        let r: Vec<EpisodeSummary> = lines
            .iter()
            .filter(|l| l.test == test)
            .map(|l| l.report)
            .collect();
        EvalSummary::of(&r)
    };
    let ct_s = lines
        .iter()
        .filter(|l| !l.test)
        .map(|l| l.wall_s)
        .fold(0.0, f64::max);
    let summary = CellSummary {
        cell: *cell,
        train: of(false),
        test: of(true),
        ct_hours: ct_s / 3600.0,
        wall_s: lines
            .last()
            .map_or(start.elapsed().as_secs_f64(), |l| l.wall_s),
        version: env!("CARGO_PKG_VERSION").to_string(),
        experiment_id: spec.id.clone(),
        settings: Some(spec.settings_fingerprint()),
    };
    write_json_atomic(&dir.join(CELL_FILE), &summary)?;
    Ok(summary)
}

/// The Random agent or the Expert over the cell's whole episode stream.
fn play_scripted(
    game: &GameConfig,
    player: Player,
    seed: u64,
    spec: &ExperimentSpec,
    progress: OnProgress<'_>,
) -> Result<Vec<EpisodeLine>> {
    let mut env = GameEnv::new(game)?;
    let settings = game.resolve()?;
    let start = Instant::now();
    let mut lines = Vec::with_capacity(spec.episodes as usize);
    for e in 0..spec.episodes {
        env.reset(derive_seed(seed, e))?;
        let mut policy: Box<dyn Policy> = match player {
            Player::Expert => Box::new(Expert::new(&settings)),
            _ => Box::new(RandomAgent::new(explorer_game::play::agent_rng(seed, e))),
        };
        let report = loop {
            let a = policy.act_in(env.game());
            let step = env.step(&[a[0] as f32, a[1] as f32])?;
            if let Some(r) = step.episode {
                break r;
            }
        };
        lines.push(EpisodeLine {
            episode: e,
            test: e >= spec.train,
            report,
            wall_s: start.elapsed().as_secs_f64(),
        });
        progress(&CellProgress {
            done: e + 1,
            total: spec.episodes,
            phase: "play",
            train_wr: None,
        });
    }
    Ok(lines)
}

/// The limits on a learner cell's training in this session.
struct TrainingLimits {
    /// The seconds this session may train: the least of the time to the experiment's
    /// deadline and what is left of the cell's training budget (none: no limit).
    time_limit_s: Option<f64>,
    /// The cell's training budget ends training no later than the deadline, so a stop ends
    /// training (test next) rather than leaving the cell unfinished.
    budget_binds: bool,
}

impl TrainingLimits {
    /// The limits of a cell whose run folder is `run_dir` (`resume`: it holds a checkpoint,
    /// whose training time counts against the budget).
    fn of(spec: &ExperimentSpec, run_dir: &Path, resume: bool, deadline: Option<Instant>) -> Self {
        // Two limits on this session's training: the experiment's deadline (a stop leaves
        // the cell unfinished) and the cell's training budget (a stop ends training: test
        // next).
        let to_deadline =
            deadline.map(|d| d.saturating_duration_since(Instant::now()).as_secs_f64());
        let budget_left = spec.train_minutes.map(|m| {
            let trained_s = if resume {
                run_folder::last_wall_s(&run_dir.join(METRICS_FILE))
            } else {
                0.0
            };
            (m * 60.0 - trained_s).max(0.0)
        });
        let time_limit_s = match (to_deadline, budget_left) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        };
        let budget_binds = budget_left.is_some_and(|b| to_deadline.is_none_or(|a| b <= a));
        TrainingLimits {
            time_limit_s,
            budget_binds,
        }
    }
}

/// The training episodes of the run folder `run_dir`'s `metrics.csv`, up to `episodes`, as
/// the cell's (not test) episode lines.
fn training_lines(run_dir: &Path, episodes: u64) -> Result<Vec<EpisodeLine>> {
    Ok(
        run_folder::read_metrics(&run_dir.join(METRICS_FILE), episodes)?
            .into_iter()
            .map(|m| EpisodeLine {
                episode: m.episode,
                test: false,
                report: EpisodeSummary {
                    outcome: m.outcome,
                    steps: m.steps,
                    episode_return: m.episode_return,
                    mean_accumulated_reward: m.mar,
                    bha: m.bha,
                    facing_angle: m.facing,
                    steps_in_range: 0,
                    min_distance: 0.0,
                },
                wall_s: m.wall_s,
            })
            .collect(),
    )
}

/// A learner cell: its game, settings and seed.
struct Learner<'a> {
    cell: &'a Cell,
    game: &'a GameConfig,
    learn: &'a AlgoConfig,
    seed: u64,
    spec: &'a ExperimentSpec,
}

impl Learner<'_> {
    /// Trains on episodes `0..train` (resuming the run folder), then tests the frozen policy
    /// on `train..episodes`. `None` when the deadline stopped training.
    fn train_and_test(
        &self,
        dir: &Path,
        deadline: Option<Instant>,
        progress: OnProgress<'_>,
    ) -> Result<Option<Vec<EpisodeLine>>> {
        let spec = self.spec;
        let run_dir = dir.join("run");
        let resume =
            explorer_learn::training::checkpoint::find_checkpoint(&run_dir.join(CHECKPOINT_DIR))
                .is_some();
        let limits = TrainingLimits::of(spec, &run_dir, resume, deadline);
        let opts = TrainOptions {
            episodes: spec.train,
            seed: self.seed,
            checkpoint_every: (spec.train / 20).clamp(1, 250),
            out: run_dir.clone(),
            resume,
            stop_after: None,
            time_limit_s: limits.time_limit_s,
            max_steps: spec.train_steps,
        };
        self.write_run_config(&run_dir, opts.checkpoint_every)?;
        let summary = self.train(&opts, progress)?;
        let steps_spent = spec
            .train_steps
            .is_some_and(|max| summary.total_steps >= max);
        if summary.episodes < spec.train && !limits.budget_binds && !steps_spent {
            return Ok(None);
        }
        let mut lines = training_lines(&run_dir, summary.episodes)?;
        let ct = lines.last().map_or(0.0, |l| l.wall_s);
        lines.extend(self.test(&run_dir, ct, progress)?);
        Ok(Some(lines))
    }

    /// Creates the cell's run folder `run_dir` and writes its `config.json`: the cell's
    /// game, learner and seed, with a run identity drawn from the experiment's.
    fn write_run_config(&self, run_dir: &Path, checkpoint_every: u64) -> Result<()> {
        let spec = self.spec;
        // The run folder reads like one of `explorer train`: `explorer eval --run`,
        // `render|watch --policy CELL/run` open the cell's trained agent.
        std::fs::create_dir_all(run_dir).map_err(|e| ProtocolError::io(run_dir, e))?;
        RunConfig {
            game: self.game.clone(),
            learn: self.learn.clone(),
            preset: spec.preset,
            seed: self.seed,
            episodes: spec.train,
            max_steps: spec.train_steps,
            checkpoint_every,
            version: env!("CARGO_PKG_VERSION").to_string(),
            grid: false,
            grid_model: None,
            side: spec.side_for(self.game.reward),
            validation: spec.validation,
            recipe: None,
            // The cell's run is its experiment's: a checkpoint of another one is refused.
            run_id: spec
                .id
                .as_ref()
                .map(|id| format!("{id}-{}", self.cell.id())),
        }
        .save(run_dir)
    }

    /// Trains through the learners' one entry point, with the run's checkpoint selection.
    fn train(&self, opts: &TrainOptions, progress: OnProgress<'_>) -> Result<TrainSummary> {
        let spec = self.spec;
        let make_env = |_slot: usize| {
            TrainEnv::new(self.game, None, &spec.side_for(self.game.reward))
                .map_err(|e| LearnError::config("game", e.to_string()))
        };
        let mut wins = VecDeque::new();
        let start_time = explorer_learn::training::tensorboard::run_start_time(&opts.out);
        let mut on_episode = |row: &EpisodeRow| {
            wins.push_back(row.report.outcome == Outcome::Win);
            if wins.len() > 100 {
                wins.pop_front();
            }
            let wr = wins.iter().filter(|&&w| w).count() as f64 / wins.len() as f64;
            progress(&CellProgress {
                done: row.episode + 1,
                total: spec.episodes,
                phase: "train",
                train_wr: Some(wr),
            });
            if (row.episode + 1).is_multiple_of(opts.checkpoint_every.max(1)) {
                // The curves so far, as `explorer train` draws them (drawn again at the end).
                let _ =
                    explorer_learn::training::tensorboard::write_run_events(&opts.out, start_time);
                let _ = crate::curves::write_curves(&opts.out);
            }
        };
        let summary = with_threads(1, || match &spec.validation {
            Some(v) => session::train_validated(&make_env, self.learn, opts, v, &mut on_episode),
            None => session::train(&make_env, self.learn, opts, &mut on_episode),
        })??;
        // The cell's run folder shows how it learned, like any run folder: `curves.png` and
        // the TensorBoard file.
        explorer_learn::training::tensorboard::write_run_events(&opts.out, start_time)?;
        crate::curves::write_curves(&opts.out)?;
        Ok(summary)
    }

    /// The frozen, deterministic policy on the rest of the stream (`ct`: training seconds,
    /// where the test rows' wall times start).
    fn test(&self, run_dir: &Path, ct: f64, progress: OnProgress<'_>) -> Result<Vec<EpisodeLine>> {
        let spec = self.spec;
        let mut env = TrainEnv::new(self.game, None, &spec.side_for(self.game.reward))?;
        let mut agent = session::load_agent(self.learn, env.obs_dim(), 2, run_dir)?;
        let start = Instant::now();
        with_threads(1, || -> Result<Vec<EpisodeLine>> {
            let mut lines = Vec::new();
            for e in spec.train..spec.episodes {
                env.reset(derive_seed(self.seed, e))?;
                agent.start_episode();
                let report = loop {
                    let a = agent.act(env.observation(), false);
                    let step = env.step(&a)?;
                    if let Some(r) = step.episode {
                        break r;
                    }
                };
                lines.push(EpisodeLine {
                    episode: e,
                    test: true,
                    report,
                    wall_s: ct + start.elapsed().as_secs_f64(),
                });
                progress(&CellProgress {
                    done: e + 1,
                    total: spec.episodes,
                    phase: "test",
                    train_wr: None,
                });
            }
            Ok(lines)
        })?
    }
}
