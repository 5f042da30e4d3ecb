//! `explorer train`: train any of the five learners (DDPG, PPO (KL), PPO (CLIP), A3C, SAC)
//! on the game, with a progress bar, per-episode metrics
//! (`metrics.csv`), the resolved configuration (`config.json`) and atomic checkpoints in the
//! run folder; `--resume` continues a killed run where its last checkpoint left it.

use anyhow::{Context, Result};
use clap::Args;
use explorer_game::{GameConfig, SpawnRule};
use explorer_learn::LearnError;
use explorer_learn::decision::DecisionConfig;
use explorer_learn::game::LearnerSide;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::runner::{self, TrainOptions};
use explorer_learn::session::{self, Validation};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use crate::game_args::GameArgs;
use crate::recipe::{Recipe, RecipeName};
use crate::usage::usage;

/// The run folder's configuration file.
pub const CONFIG_FILE: &str = "config.json";

/// Options of `explorer train`. Options left out take the `--recipe`'s value
/// ([`crate::recipe`]).
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// The defaults of every option below that is not given: ours (our best recipe:
    /// docs/RESULTS.md) or paper (the paper's protocol: every cycle, the `paper`
    /// observation, Table 2's settings).
    #[arg(long, default_value = "ours")]
    recipe: String,
    /// Learning algorithm: ddpg, ppo-kl, ppo-clip, a3c or sac (default: the recipe's,
    /// ppo-clip).
    #[arg(long)]
    algo: Option<String>,
    #[command(flatten)]
    game: GameArgs,
    /// Observation blocks, e.g. `paper` (pos,vel,target) or `pos,vel,target,track`, or
    /// `grid` (pos,vel + 512 grid-cell features, Eq. 8; needs --grid-model). Default: the
    /// recipe's (ours: pos,vel,goal,track,time; paper: paper).
    #[arg(long)]
    obs: Option<String>,
    /// Grid-cell model for `--obs grid` (a file of `explorer grid train`; copied into the
    /// run folder).
    #[arg(long)]
    grid_model: Option<PathBuf>,
    /// Hyper-parameter preset: paper (Table 2) or fast (ours, for 2 cores). Default: the
    /// recipe's (ours: fast; paper: paper).
    #[arg(long)]
    preset: Option<String>,
    /// Exploration reward for the learner (ours): this much per 3 km search cell the radar
    /// sweeps for the first time in an episode. Metrics stay the game's reward. 0 = off
    /// (the default of both recipes).
    #[arg(long)]
    search_bonus: Option<f64>,
    /// Extra reward for the learner on the ramming step, beside the game's +100 (ours; the
    /// metrics stay the game's). 0 = off. Default: the recipe's.
    #[arg(long)]
    win_bonus: Option<f64>,
    /// Replace one of the preset's settings, NAME=VALUE (repeatable; the names of
    /// config.json's `learn` object), e.g. `--set gamma=0.99 --set hidden=[128,128]`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    settings: Vec<String>,
    /// Decide once every this many seconds of game time and hold the action in between (a
    /// whole multiple of the level's cycle τ), or `cycle` for every cycle. The game, its
    /// cycle and every metric stay the game's; the learner's transitions span the interval.
    /// Default: the recipe's (ours: 1 s; paper: cycle).
    #[arg(long, value_name = "SECONDS|cycle")]
    decision_interval: Option<String>,
    /// How the game's per-cycle rewards enter the learner's signal: cycle (as paid) or
    /// second (escape and tracking weighted by τ / 1 s, events in full). Default: the
    /// recipe's (ours: second; paper: cycle).
    #[arg(long)]
    reward_scale: Option<String>,
    /// The frame of the learner's actions: world (the game's absolute direction) or velocity
    /// (heading and elevation relative to the flight direction). Default: the recipe's.
    #[arg(long)]
    actions: Option<String>,
    /// Keep the best checkpoint on validation games: validate every this many training
    /// episodes (0: never, the last checkpoint is the policy). Default: the recipe's (ours:
    /// 500; paper: 0).
    #[arg(long, value_name = "EPISODES")]
    validate_every: Option<u64>,
    /// Validation games each time (default: the recipe's, 300).
    #[arg(long, value_name = "GAMES")]
    validation_games: Option<u64>,
    /// Training episodes in total (the paper trains 7,500; default: the recipe's).
    #[arg(long)]
    episodes: Option<u64>,
    /// Run seed (networks, sampling, noise and the episodes).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run folder (created).
    #[arg(long)]
    out: PathBuf,
    /// Threads for the tensor kernels (1 is fastest for these network sizes; A3C's workers
    /// use one each).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// A3C worker threads (default: the preset's, i.e. one per core). Only one worker is
    /// reproducible.
    #[arg(long)]
    workers: Option<usize>,
    /// Continue the run in --out from its last checkpoint (its config.json wins over the
    /// game and learner options given here; --episodes may extend the run).
    #[arg(long)]
    resume: bool,
    /// Start afresh in an --out that already holds a run: delete its config.json,
    /// metrics.csv, validation.csv, checkpoint/ and policy/ first (without it such a folder
    /// is refused, so that no run is overwritten by mistake).
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    /// Write a checkpoint every this many episodes (and at the end).
    #[arg(long, default_value_t = 100)]
    checkpoint_every: u64,
    /// Stop after this many minutes of training in this session (checkpointed; continue
    /// with --resume).
    #[arg(long)]
    max_minutes: Option<f64>,
    /// Curriculum: spawn the UCAV at least this far from the station (km); needs
    /// --spawn-max-km.
    #[arg(long, requires = "spawn_max_km")]
    spawn_min_km: Option<f64>,
    /// Curriculum: spawn the UCAV at most this far from the station (km).
    #[arg(long, requires = "spawn_min_km")]
    spawn_max_km: Option<f64>,
}

/// What a run folder holds that a fresh run would replace.
const RUN_FILES: [&str; 8] = [
    CONFIG_FILE,
    runner::METRICS_FILE,
    session::VALIDATION_FILE,
    runner::CHECKPOINT_DIR,
    "checkpoint.old",
    "checkpoint.tmp",
    session::POLICY_DIR,
    crate::grid::RUN_GRID_MODEL,
];

/// Refuses a folder that already holds a run, or with `overwrite` deletes the run's files
/// (and says which).
fn clear_run_folder(dir: &Path, overwrite: bool) -> Result<()> {
    let found: Vec<&str> = RUN_FILES
        .iter()
        .copied()
        .filter(|f| dir.join(f).exists())
        .collect();
    if found.is_empty() {
        return Ok(());
    }
    if !overwrite {
        return Err(usage(format!(
            "{} already holds a training run ({}): continue it with --resume, or pass \
             --overwrite to delete those and start afresh",
            dir.display(),
            found.join(", ")
        )));
    }
    for f in &found {
        let p = dir.join(f);
        let r = if p.is_dir() {
            std::fs::remove_dir_all(&p)
        } else {
            std::fs::remove_file(&p)
        };
        r.with_context(|| format!("cannot delete {}", p.display()))?;
    }
    eprintln!(
        "--overwrite: deleted {} in {}",
        found.join(", "),
        dir.display()
    );
    Ok(())
}

/// Parses `--decision-interval`: `cycle` (every cycle) or a number of seconds.
pub fn parse_decision_interval(text: &str) -> Result<Option<f64>> {
    match text.trim() {
        "cycle" => Ok(None),
        t => t.parse::<f64>().map(Some).map_err(|_| {
            usage(format!(
                "--decision-interval {t}: give seconds of game time (e.g. 1 or 0.5) or `cycle`"
            ))
        }),
    }
}

/// Everything that defines a run, saved as `config.json`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunConfig {
    /// The game.
    pub game: GameConfig,
    /// The learner's resolved settings.
    pub learn: AlgoConfig,
    /// The preset the settings came from.
    pub preset: Preset,
    /// Run seed.
    pub seed: u64,
    /// Training episodes.
    pub episodes: u64,
    /// Checkpoint interval in episodes.
    pub checkpoint_every: u64,
    /// The `explorer` version that wrote the file.
    pub version: String,
    /// Whether the observation has the `grid` block (the model is the run folder's
    /// `grid-model.safetensors`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub grid: bool,
    /// The learner's search bonus per newly swept search cell (0: the game's reward only;
    /// `explorer_learn::game`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub search_bonus: f64,
    /// The learner's decision interval and reward scale (default: every cycle, the game's
    /// rewards; `explorer_learn::decision`). Eval, render and watch replay it.
    #[serde(default, skip_serializing_if = "DecisionConfig::is_default")]
    pub decision: DecisionConfig,
    /// The learner's extra reward on the ramming step (0: none; `explorer_learn::game`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub win_bonus: f64,
    /// Checkpoint selection on validation games (none: the last checkpoint is the policy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub validation: Option<Validation>,
    /// The recipe the defaults came from (`explorer train --recipe`; none for runs of
    /// `explorer experiment` and of versions before recipes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recipe: Option<RecipeName>,
}

/// Whether a setting is zero (serde's `skip_serializing_if` for the search bonus).
pub fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// Checks a `--search-bonus` value.
pub fn check_search_bonus(bonus: f64) -> Result<f64> {
    if bonus.is_finite() && bonus >= 0.0 {
        Ok(bonus)
    } else {
        Err(usage(format!(
            "--search-bonus {bonus}: give a reward of 0 or more per newly swept search cell \
             (0 turns it off)"
        )))
    }
}

impl RunConfig {
    /// What the run's learner environment adds to the game.
    pub fn learner_side(&self) -> LearnerSide {
        LearnerSide {
            search_bonus: self.search_bonus,
            win_bonus: self.win_bonus,
            decision: self.decision,
        }
    }

    /// Reads `DIR/config.json`.
    pub fn load(dir: &Path) -> Result<Self> {
        let path = dir.join(CONFIG_FILE);
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "cannot read {} (is it a training run folder?)",
                path.display()
            )
        })?;
        serde_json::from_str(&text).with_context(|| format!("malformed {}", path.display()))
    }
}

/// A learner error as an input error (exit 2) when it is about a setting.
pub fn learn_err(e: LearnError) -> anyhow::Error {
    match e {
        LearnError::Config { .. } => usage(e.to_string()),
        other => anyhow::Error::new(other),
    }
}

/// Run `explorer train`.
pub fn run(args: TrainArgs) -> Result<()> {
    crate::usage::check_threads("--threads", args.threads)?;
    if args.episodes == Some(0) {
        return Err(usage("--episodes must be at least 1"));
    }
    let recipe = Recipe::of(args.recipe.parse()?);
    if !args.resume {
        clear_run_folder(&args.out, args.overwrite)?;
    }
    let mut run = if args.resume {
        let given = [
            ("--algo", args.algo.is_some()),
            ("--obs", args.obs.is_some()),
            ("--preset", args.preset.is_some()),
            ("--set", !args.settings.is_empty()),
            ("--search-bonus", args.search_bonus.is_some()),
            ("--win-bonus", args.win_bonus.is_some()),
            ("--decision-interval", args.decision_interval.is_some()),
            ("--reward-scale", args.reward_scale.is_some()),
            ("--actions", args.actions.is_some()),
            ("--validate-every", args.validate_every.is_some()),
            ("--validation-games", args.validation_games.is_some()),
        ];
        let named: Vec<&str> = given.iter().filter(|g| g.1).map(|g| g.0).collect();
        if !named.is_empty() {
            return Err(usage(format!(
                "{} cannot change a run on --resume (its config.json is kept); start a new \
                 run to try other settings",
                named.join(", ")
            )));
        }
        let mut stored = RunConfig::load(&args.out)?;
        if let Some(e) = args.episodes {
            stored.episodes = e;
        }
        stored
    } else {
        let algo: Algo = match &args.algo {
            Some(a) => a.parse().map_err(learn_err)?,
            None => recipe.algo,
        };
        let preset: Preset = match &args.preset {
            Some(p) => p.parse().map_err(learn_err)?,
            None => recipe.preset,
        };
        let obs_text = args.obs.as_deref().unwrap_or(recipe.obs);
        let (obs, grid_model) =
            crate::grid::resolve_obs(obs_text, args.grid_model.as_deref(), &args.out)?;
        let mut game = args.game.config(obs);
        if let (Some(min_km), Some(max_km)) = (args.spawn_min_km, args.spawn_max_km) {
            game.spawn = SpawnRule::Distance { min_km, max_km };
        }
        let interval_s = match &args.decision_interval {
            Some(t) => parse_decision_interval(t)?,
            None => recipe.decision_interval_s,
        };
        let reward_scale = match &args.reward_scale {
            Some(t) => t.parse().map_err(learn_err)?,
            None => recipe.reward_scale,
        };
        RunConfig {
            game,
            learn: AlgoConfig::preset(algo, preset)
                .with_settings(&args.settings)
                .map_err(learn_err)?,
            preset,
            seed: args.seed,
            episodes: args.episodes.unwrap_or(recipe.episodes),
            checkpoint_every: args.checkpoint_every,
            version: env!("CARGO_PKG_VERSION").to_string(),
            grid: grid_model.is_some(),
            search_bonus: check_search_bonus(args.search_bonus.unwrap_or(recipe.search_bonus))?,
            decision: DecisionConfig {
                interval_s,
                reward_scale,
                actions: match &args.actions {
                    Some(t) => t.parse().map_err(learn_err)?,
                    None => recipe.actions,
                },
            },
            win_bonus: check_search_bonus(args.win_bonus.unwrap_or(recipe.win_bonus))?,
            validation: recipe.validation(args.validate_every, args.validation_games)?,
            recipe: Some(recipe.name),
        }
    };
    if let Some(w) = args.workers {
        match &mut run.learn {
            AlgoConfig::A3c(a) => a.workers = crate::usage::check_threads("--workers", w)?,
            other => {
                return Err(usage(format!(
                    "--workers applies to a3c only, not {}",
                    other.algo()
                )));
            }
        }
    }
    run.learn.validate().map_err(learn_err)?;
    let grid_model = crate::grid::run_grid_model(&args.out, run.grid)?;
    // Fail on a bad game before writing anything.
    crate::grid::TrainEnv::new(&run.game, grid_model.as_ref(), &run.learner_side())?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let config_path = args.out.join(CONFIG_FILE);
    std::fs::write(&config_path, serde_json::to_string_pretty(&run)?)
        .with_context(|| format!("cannot write {}", config_path.display()))?;

    let game = run.game.clone();
    let side = run.learner_side();
    let make_env = move |_slot: usize| {
        crate::grid::TrainEnv::new(&game, grid_model.as_ref(), &side)
            .map_err(|e| LearnError::config("game", e.to_string()))
    };
    let opts = TrainOptions {
        episodes: run.episodes,
        seed: run.seed,
        checkpoint_every: run.checkpoint_every,
        out: args.out.clone(),
        resume: args.resume,
        stop_after: None,
        time_limit_s: args.max_minutes.map(|m| m * 60.0),
    };

    let bar = ProgressBar::new(run.episodes);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} episodes, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let mut recent: VecDeque<bool> = VecDeque::new();
    let mut last = (0u64, 0.0f64);
    let algo = run.learn.algo();
    let validation = run.validation;
    let summary = runner::with_threads(args.threads, || {
        let mut on_episode = |row: &explorer_learn::runner::EpisodeRow| {
            if bar.position() == 0 {
                bar.set_position(row.episode);
                last = (row.total_steps - row.report.steps as u64, row.wall_s);
            }
            recent.push_back(row.report.outcome == explorer_learn::env::Outcome::Win);
            if recent.len() > 100 {
                recent.pop_front();
            }
            let wins = recent.iter().filter(|&&w| w).count() as f64 / recent.len() as f64;
            let rate = (row.total_steps - last.0) as f64 / (row.wall_s - last.1).max(1e-9);
            bar.set_message(format!(
                "{algo} WR(last {}) {:5.1}%  {:6.0} steps/s",
                recent.len(),
                100.0 * wins,
                rate
            ));
            bar.inc(1);
        };
        match &validation {
            Some(v) => session::train_validated(&make_env, &run.learn, &opts, v, &mut on_episode),
            None => session::train(&make_env, &run.learn, &opts, &mut on_episode),
        }
    })
    .map_err(learn_err)?
    .map_err(learn_err)?;
    bar.finish_and_clear();
    if let Some(e) = session::selected_episode(&args.out) {
        eprintln!(
            "kept the policy of episode {e} (best on {} validation games; {})",
            validation.map_or(0, |v| v.games),
            session::VALIDATION_FILE
        );
    }
    eprintln!(
        "trained {} episodes ({} steps, {} updates) in {:.1} s this session; run folder {}",
        summary.episodes,
        summary.total_steps,
        summary.updates,
        summary.session_s,
        args.out.display()
    );
    Ok(())
}
