//! `explorer experiment`: the protocol of §5.3 over a grid of cells, and the files that
//! `explorer report` turns into Table 3 and Figures 7–8.
//!
//! A **cell** is one (reward, level, algorithm, seed). Its episode stream is fixed by the
//! seed: episode `e` resets the game with `derive_seed(seed, e)` whoever plays it, so every
//! algorithm of a seed meets the same games. A learner trains on episodes `0..train` and
//! then plays `train..episodes` with its frozen, deterministic policy; the Random agent and
//! the scripted Expert play all of them (their `train` rows are the same kind of games, not
//! learning).
//!
//! Layout of `--out DIR`:
//! - `experiment.json`: the settings (a `--resume` continues exactly these);
//! - `cells/<reward>-l<level>-<algo>-s<seed>/`: `config.json` (the resolved game and learner
//!   settings), `run/` (the learner's `metrics.csv` and checkpoints), `episodes.csv` (every
//!   episode: phase, outcome, steps, return, MAR of Eq. 23 with ζ = T/40, BHA, facing, wall
//!   time) and `cell.json` (the cell's summary, written last: a cell with it is finished and
//!   never rerun);
//! - `table3.md`, `fig7.png|svg`, `fig8.png|svg`, `summary.json` from `explorer report`.

use anyhow::{Context, Result, bail};
use clap::Args;
use explorer_game::{
    Bodies, CollisionMode, Expert, GameConfig, Level, ObsSpec, Policy, RandomAgent, RewardKind,
};
use explorer_learn::LearnError;
use explorer_learn::common::derive_seed;
use explorer_learn::env::{Environment, EpisodeSummary, Outcome};
use explorer_learn::eval::EvalSummary;
use explorer_learn::game::{GameEnv, LearnerSide};
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::run_folder::EpisodeRow;
use explorer_learn::session::{self, Validation};
use explorer_learn::trainer::TrainOptions;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use crate::files::{write_atomic, write_json_atomic};
use crate::grid::TrainEnv;
use crate::recipe::{Recipe, RecipeArgs, RecipeName};
use crate::train::{CONFIG_FILE, RunConfig, learn_err};
use crate::usage::usage;

/// The settings file of an experiment folder.
pub const EXPERIMENT_FILE: &str = "experiment.json";
/// The folder of the cells.
pub const CELLS_DIR: &str = "cells";
/// A cell's per-episode file.
pub const EPISODES_FILE: &str = "episodes.csv";
/// A cell's summary (its presence marks the cell finished).
pub const CELL_FILE: &str = "cell.json";
/// Header of `episodes.csv`.
pub const EPISODES_HEADER: &str = "episode,phase,outcome,steps,return,mar,bha,facing,wall_s";

/// Options of `explorer experiment`.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Levels to run (comma-separated, 0–3).
    #[arg(long, default_value = "0,1,2,3")]
    levels: String,
    /// Reward functions: distance (R), facing (R′), pure (R″), comma-separated.
    #[arg(long, default_value = "distance,facing,pure")]
    rewards: String,
    /// Algorithms: random, expert and the learners (ddpg, sac, a3c, ppo-kl, ppo-clip).
    #[arg(long, default_value = "random,expert,ddpg,sac,a3c,ppo-kl,ppo-clip")]
    algos: String,
    /// Episodes per cell (the paper: 10,000).
    #[arg(long, default_value_t = 10_000)]
    episodes: u64,
    /// Of which the first this many train (the paper: 7,500); the rest test.
    #[arg(long, default_value_t = 7_500)]
    train: u64,
    /// The learners' environment and settings: paper (the paper's protocol: every cycle,
    /// the `paper` observation, no bonus; the default) or ours (our recipe, as `explorer
    /// train`'s default). Options given below override it.
    #[arg(long, default_value = "paper")]
    recipe: String,
    #[command(flatten)]
    recipe_args: RecipeArgs,
    /// Replace one of the learners' preset settings, NAME=VALUE (repeatable; every learner
    /// of the experiment must have it), e.g. `--set gamma=0.99`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    settings: Vec<String>,
    /// Body sizes: table1 (60 m cylinders) or reference (the released game's sprites, which
    /// the paper's numbers came from).
    #[arg(long, default_value = "table1")]
    bodies: String,
    /// Ramming test: swept or discrete.
    #[arg(long, default_value = "swept")]
    collision: CollisionMode,
    /// Seeds, comma-separated (one cell per seed).
    #[arg(long, default_value = "1")]
    seeds: String,
    /// Cells run in parallel (default: the number of cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// The experiment folder.
    #[arg(long)]
    out: PathBuf,
    /// Continue the experiment in --out with its experiment.json: options that repeat its
    /// values are fine, options that contradict them are refused by name (--jobs and
    /// --max-minutes apply to this session); finished cells are never rerun.
    #[arg(long)]
    resume: bool,
    /// A tiny version of the whole pipeline (levels 0,1, reward facing, every algorithm,
    /// 40 episodes of which 30 train, one seed) that ends within a few minutes.
    #[arg(long)]
    quick: bool,
    /// Stop training after this many minutes of this session (cells are checkpointed;
    /// continue with --resume).
    #[arg(long)]
    max_minutes: Option<f64>,
    /// A training budget per learner cell, minutes of training wall time: a learner trains
    /// for `--train` episodes or this long, whichever ends first, and is then tested on the
    /// same test episodes (`cell.json` records how many episodes it trained).
    #[arg(long)]
    train_minutes: Option<f64>,
}

/// What plays a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Player {
    /// The paper's Random agent.
    Random,
    /// The scripted Expert.
    Expert,
    /// A learning algorithm.
    Learner(Algo),
}

impl Player {
    /// Parses `random`, `expert` or a learner's name.
    pub fn parse(s: &str) -> Result<Player> {
        Ok(match s.trim() {
            "random" => Player::Random,
            "expert" => Player::Expert,
            other => Player::Learner(other.parse().map_err(learn_err)?),
        })
    }

    /// The name used in folders, tables and legends.
    pub fn name(self) -> String {
        match self {
            Player::Random => "random".into(),
            Player::Expert => "expert".into(),
            Player::Learner(a) => algo_name(a),
        }
    }
}

/// The command-line name of a learner (`ppo-kl`, …), as its serde name with dashes.
pub fn algo_name(a: Algo) -> String {
    serde_json::to_value(a)
        .ok()
        .and_then(|v| v.as_str().map(|s| s.replace('_', "-")))
        .unwrap_or_else(|| format!("{a:?}").to_lowercase())
}

/// The settings of an experiment (`experiment.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExperimentSpec {
    /// Levels.
    pub levels: Vec<u8>,
    /// Reward functions by name.
    pub rewards: Vec<String>,
    /// Algorithms by name (random, expert, learners).
    pub algos: Vec<String>,
    /// Episodes per cell.
    pub episodes: u64,
    /// Training episodes per cell.
    pub train: u64,
    /// Learner preset.
    pub preset: Preset,
    /// Body preset name.
    pub bodies: String,
    /// Collision mode.
    pub collision: CollisionMode,
    /// Seeds.
    pub seeds: Vec<u64>,
    /// Training budget per learner cell, minutes (none: train all `train` episodes).
    #[serde(default)]
    pub train_minutes: Option<f64>,
    /// The learners' observation (experiments before this field used `paper`).
    #[serde(default)]
    pub obs: ObsSpec,
    /// Settings replaced in every learner's preset (`NAME=VALUE`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub settings: Vec<String>,
    /// What the learners' environment adds to the game (`search_bonus`, `win_bonus`,
    /// `decision` in the file).
    #[serde(flatten)]
    pub side: LearnerSide,
    /// Checkpoint selection on validation games (none: the last checkpoint is tested).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<Validation>,
    /// The recipe the defaults came from (experiments before recipes: `paper`).
    #[serde(default = "paper_recipe")]
    pub recipe: RecipeName,
    /// The `explorer` version that created the experiment.
    pub version: String,
}

fn paper_recipe() -> RecipeName {
    RecipeName::Paper
}

/// One cell of an experiment.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    /// Reward name.
    pub reward: String,
    /// Level.
    pub level: u8,
    /// Algorithm name.
    pub algo: String,
    /// Seed.
    pub seed: u64,
}

impl Cell {
    /// The cell's folder name.
    pub fn id(&self) -> String {
        format!(
            "{}-l{}-{}-s{}",
            self.reward, self.level, self.algo, self.seed
        )
    }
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
    /// Wall time of the whole cell, seconds (all sessions).
    pub wall_s: f64,
    /// The `explorer` version that ran it.
    pub version: String,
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
                outcome: parse_outcome(f[2])?,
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

fn parse_outcome(s: &str) -> Option<Outcome> {
    Some(match s {
        "win" => Outcome::Win,
        "track" => Outcome::Track,
        "miss" => Outcome::Miss,
        _ => return None,
    })
}

/// Statistics of some episodes (WR, TR, … as `explorer eval` reports them).
fn stats<'a>(reports: impl IntoIterator<Item = &'a EpisodeSummary>) -> EvalSummary {
    EvalSummary::of(&reports.into_iter().copied().collect::<Vec<_>>())
}

/// A comma-separated list of `--{what}`, each value parsed; a value given twice is refused
/// (it would make two cells of one folder run at once).
fn list<T: PartialEq + std::fmt::Debug>(
    s: &str,
    what: &str,
    parse: impl Fn(&str) -> Result<T>,
) -> Result<Vec<T>> {
    let items: Vec<T> = s
        .split(',')
        .filter(|t| !t.trim().is_empty())
        .map(|t| parse(t.trim()))
        .collect::<Result<_>>()
        .map_err(|e| usage(format!("--{what}: {e:#}")))?;
    if items.is_empty() {
        return Err(usage(format!("--{what} needs at least one value")));
    }
    for (i, x) in items.iter().enumerate() {
        if items[..i].contains(x) {
            return Err(usage(format!(
                "--{what} {s}: {x:?} is given twice; give each value once"
            )));
        }
    }
    Ok(items)
}

impl ExperimentSpec {
    /// The settings of the command line (or of `--quick`), validated.
    fn from_args(args: &ExperimentArgs) -> Result<Self> {
        let (levels, rewards, algos, episodes, train, seeds) = if args.quick {
            (
                "0,1",
                "facing",
                "random,expert,ddpg,sac,a3c,ppo-kl,ppo-clip",
                40,
                30,
                "1",
            )
        } else {
            (
                args.levels.as_str(),
                args.rewards.as_str(),
                args.algos.as_str(),
                args.episodes,
                args.train,
                args.seeds.as_str(),
            )
        };
        let levels = list(levels, "levels", |t| {
            let l: u8 = t
                .parse()
                .map_err(|_| anyhow::anyhow!("`{t}` is not a level (0, 1, 2 or 3)"))?;
            Level::from_index(l).map_err(|e| anyhow::anyhow!(e.message))?;
            Ok(l)
        })?;
        let rewards = list(rewards, "rewards", |t| {
            let r: RewardKind = t.parse().map_err(|e: explorer_game::ConfigError| {
                anyhow::anyhow!("{} (distance, facing, pure)", e.message)
            })?;
            Ok(r.name().to_string())
        })?;
        let known: String;
        let algos = if args.quick {
            // Every algorithm this build knows.
            known = algos
                .split(',')
                .filter(|a| Player::parse(a).is_ok())
                .collect::<Vec<_>>()
                .join(",");
            known.as_str()
        } else {
            algos
        };
        let algos = list(algos, "algos", |t| Ok(Player::parse(t)?.name()))?;
        let seeds = list(seeds, "seeds", |t| {
            t.parse::<u64>()
                .map_err(|_| anyhow::anyhow!("`{t}` is not a seed (a whole number)"))
        })?;
        if episodes == 0 {
            return Err(usage("--episodes must be at least 1"));
        }
        if train >= episodes {
            return Err(usage(format!(
                "--train {train} leaves no test episodes of --episodes {episodes}: train on fewer"
            )));
        }
        let recipe = Recipe::of(args.recipe.parse()?);
        let ra = &args.recipe_args;
        let preset = ra.preset(&recipe)?;
        let obs_text = ra.obs(&recipe);
        let obs = ObsSpec::parse(obs_text).map_err(|e| {
            usage(format!(
                "--obs {obs_text}: {} (`explorer experiment` runs the game's own blocks; train \
                 a grid-cell agent with `explorer train --obs grid`)",
                e.message
            ))
        })?;
        let side = ra.learner_side(&recipe, false)?;
        Bodies::preset(&args.bodies)
            .map_err(|e| usage(format!("--bodies {}: {}", args.bodies, e.message)))?;
        let spec = ExperimentSpec {
            levels,
            rewards,
            algos,
            episodes,
            train,
            preset,
            bodies: args.bodies.clone(),
            collision: args.collision,
            seeds,
            train_minutes: args.train_minutes,
            obs,
            settings: args.settings.clone(),
            side,
            validation: ra.validation(&recipe)?,
            recipe: recipe.name,
            version: env!("CARGO_PKG_VERSION").to_string(),
        };
        // The decision interval must fit every level's cycle.
        for &level in &spec.levels {
            let tau = Level::from_index(level)
                .map_err(|e| anyhow::anyhow!(e.message))?
                .tau();
            spec.side
                .decision
                .cycles(tau)
                .map_err(|e| usage(format!("--decision-interval at level {level}: {e}")))?;
        }
        // Every learner must accept the `--set` replacements before anything runs.
        for algo in &spec.algos {
            if let Player::Learner(a) = Player::parse(algo)? {
                spec.learner(a)?;
            }
        }
        Ok(spec)
    }

    /// Every cell, reward-major (the order of Table 3).
    pub fn cells(&self) -> Vec<Cell> {
        let mut out = Vec::new();
        for reward in &self.rewards {
            for &level in &self.levels {
                for algo in &self.algos {
                    for &seed in &self.seeds {
                        out.push(Cell {
                            reward: reward.clone(),
                            level,
                            algo: algo.clone(),
                            seed,
                        });
                    }
                }
            }
        }
        out
    }

    /// The game of a cell.
    pub fn game(&self, cell: &Cell) -> Result<GameConfig> {
        Ok(GameConfig {
            level: Level::from_index(cell.level).map_err(|e| anyhow::anyhow!(e.message))?,
            reward: cell.reward.parse()?,
            collision: self.collision,
            bodies: Bodies::preset(&self.bodies)?,
            observation: self.obs.clone(),
            ..GameConfig::default()
        })
    }

    /// The settings of a learner: its preset with the experiment's `--set` replacements.
    pub fn learner(&self, algo: Algo) -> Result<AlgoConfig> {
        let learn = AlgoConfig::preset(algo, self.preset)
            .with_settings(&self.settings)
            .map_err(learn_err)?;
        learn.validate().map_err(learn_err)?;
        Ok(learn)
    }

    /// Reads `DIR/experiment.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(EXPERIMENT_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            usage(format!(
                "cannot read {} ({e}): is {} an experiment folder of `explorer experiment`?",
                path.display(),
                dir.display()
            ))
        })?;
        serde_json::from_str(&text).with_context(|| format!("malformed {}", path.display()))
    }
}

/// The options on this command line whose values differ from the stored experiment's
/// (`fresh` is the spec the command line describes; options left out take defaults, which
/// are not compared).
fn resume_conflicts(stored: &ExperimentSpec, fresh: &ExperimentSpec) -> Vec<&'static str> {
    let given = crate::usage::given_on_command_line;
    let (a, b) = (stored, fresh);
    let side_flags = [
        "--search-bonus",
        "--win-bonus",
        "--decision-interval",
        "--reward-scale",
        "--actions",
    ];
    let checks: [(&[&'static str], bool); 13] = [
        (&["--levels"], a.levels != b.levels),
        (&["--rewards"], a.rewards != b.rewards),
        (&["--algos"], a.algos != b.algos),
        (&["--episodes"], a.episodes != b.episodes),
        (&["--train"], a.train != b.train),
        (&["--preset"], a.preset != b.preset),
        (&["--bodies"], a.bodies != b.bodies),
        (&["--collision"], a.collision != b.collision),
        (&["--seeds"], a.seeds != b.seeds),
        (&["--train-minutes"], a.train_minutes != b.train_minutes),
        (&["--obs"], a.obs != b.obs),
        (&["--set"], a.settings != b.settings),
        (&side_flags, a.side != b.side),
    ];
    let mut named: Vec<&'static str> = checks
        .iter()
        .filter(|(_, differs)| *differs)
        .flat_map(|(flags, _)| flags.iter().copied().filter(|f| given(f)))
        .collect();
    for flag in ["--validate-every", "--validation-games"] {
        if a.validation != b.validation && given(flag) {
            named.push(flag);
        }
    }
    if a.recipe != b.recipe && given("--recipe") {
        named.push("--recipe");
    }
    named
}

/// Run `explorer experiment`.
pub fn run(args: ExperimentArgs) -> Result<()> {
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    crate::usage::check_threads("--jobs", jobs)?;
    crate::usage::check_minutes("--max-minutes", args.max_minutes)?;
    crate::usage::check_minutes("--train-minutes", args.train_minutes)?;
    let spec_path = args.out.join(EXPERIMENT_FILE);
    let spec = if args.resume {
        let stored = ExperimentSpec::load(&args.out)?;
        let named = resume_conflicts(&stored, &ExperimentSpec::from_args(&args)?);
        if !named.is_empty() {
            return Err(usage(format!(
                "{} cannot change an experiment on --resume (its experiment.json is kept); \
                 start a new experiment in another --out to try other settings",
                named.join(", ")
            )));
        }
        stored
    } else {
        if spec_path.exists() {
            return Err(usage(format!(
                "{} already holds an experiment: add --resume to continue it, or choose another --out",
                args.out.display()
            )));
        }
        let spec = ExperimentSpec::from_args(&args)?;
        write_json_atomic(&spec_path, &spec)?;
        spec
    };
    let cells = spec.cells();
    let deadline = args
        .max_minutes
        .map(|m| Instant::now() + std::time::Duration::from_secs_f64(m * 60.0));
    let todo: Vec<Cell> = cells
        .iter()
        .filter(|c| !cell_dir(&args.out, c).join(CELL_FILE).exists())
        .cloned()
        .collect();
    eprintln!(
        "experiment {}: {} cells ({} finished), {} episodes each ({} train), {} parallel",
        args.out.display(),
        cells.len(),
        cells.len() - todo.len(),
        spec.episodes,
        spec.train,
        jobs.min(todo.len().max(1))
    );

    let multi = MultiProgress::new();
    let overall = multi.add(ProgressBar::new(cells.len() as u64));
    overall.set_style(
        ProgressStyle::with_template("cells [{bar:30}] {pos}/{len}, elapsed {elapsed}, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    overall.set_position((cells.len() - todo.len()) as u64);
    let next = AtomicUsize::new(0);
    let failures: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let stopped = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(todo.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(cell) = todo.get(i) else { break };
                    if deadline.is_some_and(|d| Instant::now() >= d) {
                        stopped.fetch_add(1, Ordering::SeqCst);
                        continue;
                    }
                    let bar = multi.insert_before(&overall, ProgressBar::new(spec.episodes));
                    bar.set_style(
                        ProgressStyle::with_template(
                            "{prefix:28} [{bar:25}] {pos}/{len} episodes {msg} ETA {eta}",
                        )
                        .expect("valid template")
                        .progress_chars("=> "),
                    );
                    bar.set_prefix(cell.id());
                    match run_cell(&spec, cell, &args.out, deadline, &bar) {
                        Ok(true) => overall.inc(1),
                        Ok(false) => {
                            stopped.fetch_add(1, Ordering::SeqCst);
                        }
                        Err(e) => {
                            let msg = format!("{}: {e:#}", cell.id());
                            multi.suspend(|| eprintln!("cell failed: {msg}"));
                            failures.lock().expect("no panics").push(msg);
                        }
                    }
                    bar.finish_and_clear();
                }
            });
        }
    });
    overall.finish_and_clear();
    let failures = failures.into_inner().expect("no panics");
    let stopped = stopped.load(Ordering::SeqCst);
    crate::report::write_report(&args.out)?;
    if !failures.is_empty() {
        bail!(
            "{} cell(s) failed:\n  {}",
            failures.len(),
            failures.join("\n  ")
        );
    }
    if stopped > 0 {
        eprintln!(
            "stopped by --max-minutes with {stopped} cell(s) unfinished; continue with \
             `explorer experiment --resume --out {}`",
            args.out.display()
        );
    }
    Ok(())
}

/// A cell's folder.
pub fn cell_dir(out: &Path, cell: &Cell) -> PathBuf {
    out.join(CELLS_DIR).join(cell.id())
}

/// Runs one cell to its end; `Ok(false)` when the deadline stopped its training first.
fn run_cell(
    spec: &ExperimentSpec,
    cell: &Cell,
    out: &Path,
    deadline: Option<Instant>,
    bar: &ProgressBar,
) -> Result<bool> {
    let dir = cell_dir(out, cell);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let game = spec.game(cell)?;
    let player = Player::parse(&cell.algo)?;
    let start = Instant::now();
    let lines = match player {
        Player::Random | Player::Expert => {
            write_json_atomic(
                &dir.join("config.json"),
                &serde_json::json!({ "cell": cell, "game": game, "player": cell.algo }),
            )?;
            play_scripted(&game, player, cell.seed, spec, bar)?
        }
        Player::Learner(algo) => {
            let learn = spec.learner(algo)?;
            write_json_atomic(
                &dir.join("config.json"),
                &serde_json::json!({
                    "cell": cell, "game": game, "learn": learn, "preset": spec.preset,
                }),
            )?;
            match train_and_test(&game, &learn, cell.seed, spec, &dir, deadline, bar)? {
                Some(lines) => lines,
                None => return Ok(false),
            }
        }
    };
    let mut csv = String::from(EPISODES_HEADER);
    csv.push('\n');
    for l in &lines {
        csv.push_str(&l.csv());
        csv.push('\n');
    }
    write_atomic(&dir.join(EPISODES_FILE), csv.as_bytes())?;
    let train: Vec<&EpisodeSummary> = lines
        .iter()
        .filter(|l| !l.test)
        .map(|l| &l.report)
        .collect();
    let test: Vec<&EpisodeSummary> = lines.iter().filter(|l| l.test).map(|l| &l.report).collect();
    let ct_s = lines
        .iter()
        .filter(|l| !l.test)
        .map(|l| l.wall_s)
        .fold(0.0, f64::max);
    let summary = CellSummary {
        cell: cell.clone(),
        train: stats(train),
        test: stats(test),
        ct_hours: ct_s / 3600.0,
        wall_s: lines
            .last()
            .map_or(start.elapsed().as_secs_f64(), |l| l.wall_s),
        version: env!("CARGO_PKG_VERSION").to_string(),
    };
    write_json_atomic(&dir.join(CELL_FILE), &summary)?;
    Ok(true)
}

/// The Random agent or the Expert over the cell's whole episode stream.
fn play_scripted(
    game: &GameConfig,
    player: Player,
    seed: u64,
    spec: &ExperimentSpec,
    bar: &ProgressBar,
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
        bar.inc(1);
    }
    Ok(lines)
}

/// Trains a learner on episodes `0..train` (resuming its run folder), then tests the frozen
/// policy on `train..episodes`. `None` when the deadline stopped training.
#[allow(clippy::too_many_arguments)]
fn train_and_test(
    game: &GameConfig,
    learn: &AlgoConfig,
    seed: u64,
    spec: &ExperimentSpec,
    dir: &Path,
    deadline: Option<Instant>,
    bar: &ProgressBar,
) -> Result<Option<Vec<EpisodeLine>>> {
    let run_dir = dir.join("run");
    let resume = explorer_learn::checkpoint::find_checkpoint(
        &run_dir.join(explorer_learn::run_folder::CHECKPOINT_DIR),
    )
    .is_some();
    // Two limits on this session's training: the experiment's deadline (a stop leaves the
    // cell unfinished) and the cell's training budget (a stop ends training: test next).
    let to_deadline = deadline.map(|d| d.saturating_duration_since(Instant::now()).as_secs_f64());
    let budget_left = spec.train_minutes.map(|m| {
        let trained_s = if resume {
            last_wall_s(&run_dir.join(explorer_learn::run_folder::METRICS_FILE))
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
    let opts = TrainOptions {
        episodes: spec.train,
        seed,
        checkpoint_every: (spec.train / 20).clamp(1, 250),
        out: run_dir.clone(),
        resume,
        stop_after: None,
        time_limit_s,
    };
    // The run folder reads like one of `explorer train`: `explorer eval --run`, `render|watch
    // --policy CELL/run` open the cell's trained agent.
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("cannot create {}", run_dir.display()))?;
    let run_config = RunConfig {
        game: game.clone(),
        learn: learn.clone(),
        preset: spec.preset,
        seed,
        episodes: spec.train,
        checkpoint_every: opts.checkpoint_every,
        version: env!("CARGO_PKG_VERSION").to_string(),
        grid: false,
        side: spec.side,
        validation: spec.validation,
        recipe: None,
    };
    write_json_atomic(&run_dir.join(CONFIG_FILE), &run_config)?;
    let mut wins = std::collections::VecDeque::new();
    let mut on_episode = |row: &EpisodeRow| {
        if bar.position() == 0 {
            bar.set_position(row.episode);
        }
        wins.push_back(row.report.outcome == Outcome::Win);
        if wins.len() > 100 {
            wins.pop_front();
        }
        let wr = wins.iter().filter(|&&w| w).count() as f64 / wins.len() as f64;
        bar.set_message(format!("train WR {:4.0}%", 100.0 * wr));
        bar.inc(1);
    };
    let summary = train_learner(game, learn, spec, &opts, &mut on_episode)?;
    if summary.episodes < spec.train && !budget_binds {
        return Ok(None);
    }
    let mut lines = read_training_rows(
        &run_dir.join(explorer_learn::run_folder::METRICS_FILE),
        summary.episodes,
    )?;
    let ct = lines.last().map_or(0.0, |l| l.wall_s);
    bar.set_position(spec.train);
    bar.set_message("test");

    // The frozen policy on the rest of the stream.
    let mut env = TrainEnv::new(game, None, &spec.side)?;
    let obs_dim = env.obs_dim();
    let mut agent = session::load_agent(learn, obs_dim, 2, &run_dir).map_err(learn_err)?;
    let start = Instant::now();
    explorer_learn::trainer::with_threads(1, || -> Result<()> {
        for e in spec.train..spec.episodes {
            env.reset(derive_seed(seed, e))?;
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
            bar.inc(1);
        }
        Ok(())
    })
    .map_err(learn_err)??;
    Ok(Some(lines))
}

/// Trains `learn` on `game` through the learners' one entry point.
fn train_learner(
    game: &GameConfig,
    learn: &AlgoConfig,
    spec: &ExperimentSpec,
    opts: &TrainOptions,
    on_episode: &mut (dyn FnMut(&EpisodeRow) + Send),
) -> Result<explorer_learn::trainer::TrainSummary> {
    let make_env = |_slot: usize| {
        TrainEnv::new(game, None, &spec.side)
            .map_err(|e| LearnError::config("game", format!("{e:#}")))
    };
    explorer_learn::trainer::with_threads(1, || match &spec.validation {
        Some(v) => session::train_validated(&make_env, learn, opts, v, on_episode),
        None => session::train(&make_env, learn, opts, on_episode),
    })
    .map_err(learn_err)?
    .map_err(learn_err)
}

/// The training rows of a run's `metrics.csv` as episode lines.
fn read_training_rows(path: &Path, train: u64) -> Result<Vec<EpisodeLine>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut header = text.lines().next().unwrap_or_default().split(',');
    let cols: Vec<&str> = header.by_ref().collect();
    let col = |name: &str| {
        cols.iter()
            .position(|c| *c == name)
            .with_context(|| format!("{}: no `{name}` column", path.display()))
    };
    let (ep, steps, ret, outcome, mar, bha, facing, wall) = (
        col("episode")?,
        col("steps")?,
        col("return")?,
        col("outcome")?,
        col("mar")?,
        col("bha")?,
        col("facing")?,
        col("wall_s")?,
    );
    let mut out = Vec::with_capacity(train as usize);
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let bad = || anyhow::anyhow!("{}: malformed line {}", path.display(), i + 1);
        let get = |k: usize| f.get(k).copied().ok_or_else(bad);
        let episode: u64 = get(ep)?.parse().map_err(|_| bad())?;
        if episode >= train {
            break;
        }
        out.push(EpisodeLine {
            episode,
            test: false,
            report: EpisodeSummary {
                outcome: parse_outcome(get(outcome)?).ok_or_else(bad)?,
                steps: get(steps)?.parse().map_err(|_| bad())?,
                episode_return: get(ret)?.parse().map_err(|_| bad())?,
                mean_accumulated_reward: get(mar)?.parse().map_err(|_| bad())?,
                bha: get(bha)?.parse().map_err(|_| bad())?,
                facing_angle: get(facing)?.parse().map_err(|_| bad())?,
                steps_in_range: 0,
                min_distance: 0.0,
            },
            wall_s: get(wall)?.parse().map_err(|_| bad())?,
        });
    }
    if out.len() as u64 != train {
        bail!(
            "{}: {} training rows, expected {train}",
            path.display(),
            out.len()
        );
    }
    Ok(out)
}

/// The wall time of a run's last training episode (0 without one).
fn last_wall_s(metrics: &Path) -> f64 {
    std::fs::read_to_string(metrics)
        .ok()
        .and_then(|t| {
            t.lines()
                .skip(1)
                .last()
                .and_then(|l| l.rsplit(',').next().and_then(|w| w.parse().ok()))
        })
        .unwrap_or(0.0)
}

/// Reads a cell's `episodes.csv`.
pub fn read_episodes(path: &Path) -> Result<Vec<EpisodeLine>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    text.lines()
        .enumerate()
        .skip(1)
        .map(|(i, l)| {
            EpisodeLine::parse(l)
                .with_context(|| format!("{}: malformed line {}", path.display(), i + 1))
        })
        .collect()
}
