//! `explorer train`: train any of the five learners (DDPG, PPO (KL), PPO (CLIP), A3C, SAC)
//! on the game, with a progress bar, per-episode metrics
//! (`metrics.csv`), the resolved configuration (`config.json`) and atomic checkpoints in the
//! run folder; `--resume` continues a killed run where its last checkpoint left it.

use anyhow::{Context, Result};
use clap::Args;
use explorer_game::SpawnRule;
use explorer_grid::GridModel;
use explorer_learn::LearnError;
use explorer_learn::preset::{Algo, AlgoConfig};
use explorer_learn::training::session::{self, Validation};
use explorer_learn::training::trainer::{TrainOptions, TrainSummary};
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use crate::game_args::GameArgs;
use crate::recipe::RecipeArgs;
use crate::usage::usage;
use explorer_learn::training::run_folder::{CONFIG_FILE, FolderLock};
use explorer_protocol::env::TrainEnv;
use explorer_protocol::recipe::Recipe;
use explorer_protocol::run_config::RunConfig;

/// Options of `explorer train`. Options left out take the `--recipe`'s value
/// ([`crate::recipe`]).
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// The defaults of every option below that is not given: ours (our best recipe:
    /// docs/RESULTS.md) or paper (the paper's protocol: every cycle, the `paper`
    /// observation, Table 2's settings).
    #[arg(long, default_value = "ours")]
    recipe: String,
    /// Learning algorithm (the names of the learner registry; default: the recipe's,
    /// ppo-clip).
    #[arg(long, help = format!(
        "Learning algorithm: {} (default: the recipe's, ppo-clip)",
        explorer_learn::registry::names()
    ))]
    algo: Option<String>,
    #[command(flatten)]
    game: GameArgs,
    /// Grid-cell model for `--obs grid` or a list of blocks ending in `grid` (a file of
    /// `explorer grid train`; copied into the run folder).
    #[arg(long)]
    grid_model: Option<PathBuf>,
    /// Replace one of the preset's settings, NAME=VALUE (repeatable; the names of
    /// config.json's `learn` object), e.g. `--set gamma=0.99 --set hidden=[128,128]`;
    /// `explorer settings --algo ALGO` lists them with types, ranges and docs.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    settings: Vec<String>,
    #[command(flatten)]
    recipe_args: RecipeArgs,
    /// Training episodes in total (the paper trains 7,500; default: the recipe's).
    #[arg(long, value_parser = crate::usage::train_episodes)]
    episodes: Option<u64>,
    /// A budget of environment steps for the run: training stops at the first episode
    /// boundary at or after it, even before --episodes (for comparisons at equal samples,
    /// e.g. with Stable-Baselines3's `total_timesteps`). On --resume a larger budget extends
    /// the run.
    #[arg(long, value_parser = crate::usage::step_budget)]
    max_steps: Option<u64>,
    /// Run seed (networks, sampling, noise and the episodes).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run folder (created).
    #[arg(long)]
    out: PathBuf,
    /// Threads for the learners' big matrix products (the `paper` preset's Table-2 networks
    /// update ≈ 1.3× faster on 2; the `fast` ones gain nothing). The result is the same on any
    /// number. A3C's workers use one each.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// A3C worker threads (default: the preset's, i.e. one per core). Only one worker is
    /// reproducible.
    #[arg(long)]
    workers: Option<usize>,
    /// Continue the run in --out from its last checkpoint with its config.json: game and
    /// learner options may repeat its values, and any that contradict it are refused, by
    /// name; --episodes may extend the run, --max-minutes and --threads apply to this session.
    #[arg(long)]
    resume: bool,
    /// Start afresh in an --out that already holds a run: delete its config.json,
    /// metrics.csv, validation.csv, checkpoint/ and policy/ first (without it such a folder
    /// is refused, so that no run is overwritten by mistake).
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    /// Do not write the TensorBoard event file (`tb/events.out.tfevents.*`, rebuilt from
    /// metrics.csv and validation.csv at every checkpoint and at the end).
    #[arg(long)]
    no_tensorboard: bool,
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
const RUN_FILES: [&str; 11] = [
    CONFIG_FILE,
    explorer_protocol::curves::CURVES_FILE,
    explorer_protocol::curves::CURVES_SVG_FILE,
    explorer_learn::training::tensorboard::TB_DIR,
    explorer_learn::training::run_folder::METRICS_FILE,
    session::VALIDATION_FILE,
    explorer_learn::training::run_folder::CHECKPOINT_DIR,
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

/// The win rate of a run folder's last validation (`validation.csv`), if it has one.
fn last_validation_wr(run: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(run.join(session::VALIDATION_FILE)).ok()?;
    text.lines().skip(1).last()?.split(',').nth(2)?.parse().ok()
}

/// A learner error as an input error (exit 2) when it is about a setting.
pub fn learn_err(e: LearnError) -> anyhow::Error {
    match e {
        LearnError::Config { .. } => usage(e.to_string()),
        other => anyhow::Error::new(other),
    }
}

/// The options of `args` that would change the stored run `stored` on `--resume` (options
/// that repeat its stored values are accepted; `--set` is always refused).
fn resume_conflicts(
    args: &TrainArgs,
    recipe: &Recipe,
    stored: &RunConfig,
) -> Result<Vec<&'static str>> {
    let mut named = learner_conflicts(args, recipe, stored)?;
    named.extend(game_conflicts(args, stored));
    Ok(named)
}

/// The learner and recipe options of `args` (`--algo`, `--preset`, `--obs`, the learner
/// side's options, the validation games and `--set`) that were given with another value than
/// the stored run's, in the order of the command's help.
fn learner_conflicts(
    args: &TrainArgs,
    recipe: &Recipe,
    stored: &RunConfig,
) -> Result<Vec<&'static str>> {
    let ra = &args.recipe_args.options();
    let side = ra.learner_side(recipe, stored.game.reward)?;
    let decision = &stored.side.decision;
    let validation = stored.validation.unwrap_or(Validation {
        every: 0,
        games: 0,
        seed: 0,
    });
    let same_obs = |o: &str| -> Result<bool> {
        let (spec, grid) = crate::grid::split_grid(o)?;
        Ok(grid == stored.grid && spec == stored.game.observation)
    };
    let same_algo = |a: &str| -> Result<bool> {
        Ok(a.parse::<Algo>().map_err(learn_err)? == stored.learn.algo())
    };
    let checks = [
        ("--algo", args.algo.as_deref().map(same_algo).transpose()?),
        (
            "--preset",
            ra.preset
                .as_ref()
                .map(|_| -> Result<bool> { Ok(ra.preset(recipe)? == stored.preset) })
                .transpose()?,
        ),
        ("--obs", ra.obs.as_deref().map(same_obs).transpose()?),
        (
            "--search-bonus",
            ra.search_bonus
                .map(|_| side.search_bonus == stored.side.search_bonus),
        ),
        (
            "--win-bonus",
            ra.win_bonus
                .map(|_| side.win_bonus == stored.side.win_bonus),
        ),
        (
            "--decision-interval",
            ra.decision_interval
                .as_ref()
                .map(|_| side.decision.interval_s == decision.interval_s),
        ),
        (
            "--reward-scale",
            ra.reward_scale
                .as_ref()
                .map(|_| side.decision.reward_scale == decision.reward_scale),
        ),
        (
            "--actions",
            ra.actions
                .as_ref()
                .map(|_| side.decision.actions == decision.actions),
        ),
        (
            "--validate-every",
            ra.validate_every.map(|e| e == validation.every),
        ),
        (
            "--validation-games",
            ra.validation_games.map(|g| g == validation.games),
        ),
        ("--set", (!args.settings.is_empty()).then_some(false)),
    ];
    Ok(checks
        .into_iter()
        .filter(|c| c.1 == Some(false))
        .map(|c| c.0)
        .collect())
}

/// The game options and the seed of `args` that were given on the command line with another
/// value than the stored run's.
fn game_conflicts(args: &TrainArgs, stored: &RunConfig) -> Vec<&'static str> {
    // Game options and the seed have defaults, so whether they were given is read from
    // the command line; one given with another value than the stored run's is refused.
    let given = crate::usage::given_on_command_line;
    let (game, stored_game) = (&args.game, &stored.game);
    let spawn = match (args.spawn_min_km, args.spawn_max_km) {
        (Some(min_km), Some(max_km)) => SpawnRule::Distance { min_km, max_km },
        _ => stored_game.spawn,
    };
    let game_checks = [
        ("--level", game.level != stored_game.level),
        ("--reward", game.reward != stored_game.reward),
        ("--collision", game.collision != stored_game.collision),
        ("--bodies", game.bodies != stored_game.bodies),
        (
            "--track-end-cycles",
            game.track_end_cycles != stored_game.track_end_cycles,
        ),
        (
            "--cover-rule",
            game.cover_rule.unwrap_or_default() != stored_game.cover_rule,
        ),
        ("--seed", args.seed != stored.seed),
        ("--spawn-min-km", spawn != stored_game.spawn),
    ];
    let game_checks = game_checks.map(|(flag, differs)| (flag, differs && given(flag)));
    game_checks
        .into_iter()
        .filter(|c| c.1)
        .map(|c| c.0)
        .collect()
}

/// Run `explorer train`.
pub fn run(args: TrainArgs) -> Result<()> {
    crate::usage::check_threads("--threads", args.threads)?;
    crate::usage::check_minutes("--max-minutes", args.max_minutes)?;
    let recipe = Recipe::of(args.recipe.parse()?);
    // One writer per run folder, to the end of the run: a resumed run takes the lock before
    // it reads the folder (one that does not exist fails below without being created), a
    // fresh one once its settings are checked, before the folder's first look and write.
    let resumed_writer = if args.resume && args.out.is_dir() {
        Some(FolderLock::acquire(&args.out)?)
    } else {
        None
    };
    let (mut run, fresh_grid_model) = if args.resume {
        (resumed_run(&args, &recipe)?, None)
    } else {
        fresh_run(&args, &recipe)?
    };
    set_workers(&mut run, args.workers)?;
    run.learn.validate().map_err(learn_err)?;
    let grid_model = match fresh_grid_model {
        Some(model) => Some(model),
        None => crate::grid::run_grid_model(&args.out, run.grid)?,
    };
    // Fail on a bad game before writing anything.
    TrainEnv::new(&run.game, grid_model.as_ref(), &run.side)?;
    let _writer = match resumed_writer {
        Some(held) => held,
        None => claim_fresh_folder(&args, &run)?,
    };
    write_run_config(&args.out, &run)?;
    let mut progress = TrainProgress::new(&args, &run);
    let summary = train_session(&args, &run, grid_model, &mut progress)?;
    progress.bar.finish_and_clear();
    finish_run(&args, &run, progress.start_time, &summary)
}

/// The stored run of `--resume`'s folder, refused (exit 2, by option name) when an option
/// contradicts it; `--episodes` and `--max-steps` replace its stored budget.
fn resumed_run(args: &TrainArgs, recipe: &Recipe) -> Result<RunConfig> {
    let mut stored = RunConfig::load(&args.out)?;
    let named = resume_conflicts(args, recipe, &stored)?;
    if !named.is_empty() {
        return Err(usage(format!(
            "{} cannot change a run on --resume (its config.json is kept); start a new \
             run to try other settings",
            named.join(", ")
        )));
    }
    if let Some(e) = args.episodes {
        stored.episodes = e;
    }
    if args.max_steps.is_some() {
        stored.max_steps = args.max_steps;
    }
    Ok(stored)
}

/// The resolved configuration of a fresh run: the options, with the recipe's values for
/// those left out, and a new run identity. Returns it with the `--grid-model` it loaded
/// (for `--obs grid`).
fn fresh_run(args: &TrainArgs, recipe: &Recipe) -> Result<(RunConfig, Option<GridModel>)> {
    let algo: Algo = match &args.algo {
        Some(a) => a.parse().map_err(learn_err)?,
        None => recipe.algo,
    };
    let ra = &args.recipe_args.options();
    let preset = ra.preset(recipe)?;
    let (obs, grid_model) = crate::grid::resolve_obs(ra.obs(recipe), args.grid_model.as_deref())?;
    let mut game = args.game.config(obs);
    if let (Some(min_km), Some(max_km)) = (args.spawn_min_km, args.spawn_max_km) {
        game.spawn = SpawnRule::Distance { min_km, max_km };
    }
    let side = ra.learner_side(recipe, game.reward)?;
    let run = RunConfig {
        game,
        learn: AlgoConfig::preset(algo, preset)
            .with_settings(&args.settings)
            .map_err(learn_err)?,
        preset,
        seed: args.seed,
        episodes: args.episodes.unwrap_or(recipe.episodes),
        max_steps: args.max_steps,
        checkpoint_every: args.checkpoint_every,
        version: env!("CARGO_PKG_VERSION").to_string(),
        grid: grid_model.is_some(),
        grid_model: grid_model
            .as_ref()
            .map(explorer_protocol::run_config::GridModelRecord::of),
        side,
        validation: ra.validation(recipe)?,
        recipe: Some(recipe.name),
        // Identity, not a result: drawn from the OS, so two runs of one seed differ in
        // it and in nothing else.
        run_id: Some(format!("{:016x}", rand::random::<u64>())),
    };
    Ok((run, grid_model))
}

/// Applies `--workers` to an A3C run; any other learner refuses it (exit 2).
fn set_workers(run: &mut RunConfig, workers: Option<usize>) -> Result<()> {
    if let Some(w) = workers {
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
    Ok(())
}

/// Takes the lock of a fresh run's folder, clears it (refused without `--overwrite` when it
/// holds a run) and copies the `--grid-model` of a grid run into it. The folder stays locked
/// while the returned lock lives.
fn claim_fresh_folder(args: &TrainArgs, run: &RunConfig) -> Result<FolderLock> {
    let held = FolderLock::acquire(&args.out)?;
    clear_run_folder(&args.out, args.overwrite)?;
    if let Some(path) = args.grid_model.as_deref().filter(|_| run.grid) {
        crate::grid::copy_grid_model(path, &args.out)?;
    }
    Ok(held)
}

/// Writes the resolved configuration `run` to the run folder's `config.json`.
fn write_run_config(out: &Path, run: &RunConfig) -> Result<()> {
    let config_path = out.join(CONFIG_FILE);
    std::fs::write(&config_path, serde_json::to_string_pretty(&run)?)
        .with_context(|| format!("cannot write {}", config_path.display()))
}

/// The progress bar of a training session. Its message shows the win rate of the last 100
/// episodes, the last validation's win rate and this session's steps per second; at every
/// checkpoint it rereads the validation and redraws the TensorBoard events and curves.
struct TrainProgress<'a> {
    bar: ProgressBar,
    algo: Algo,
    /// The run folder.
    out: &'a Path,
    /// Episodes between checkpoints (0 counts as 1).
    checkpoint_every: u64,
    /// Whether the TensorBoard event file is written.
    tensorboard: bool,
    /// The wall time of the run's step 0 (a resumed run: now, less the time already trained).
    start_time: f64,
    /// Whether each of the last (at most 100) episodes was won.
    recent: VecDeque<bool>,
    /// The total steps and wall time when this session's first episode began.
    last: (u64, f64),
    /// The win rate of the run's last validation, if it has one.
    last_validation: Option<f64>,
}

impl<'a> TrainProgress<'a> {
    /// An empty bar of the run's episodes, with the run folder's last validation and the
    /// wall time of its step 0.
    fn new(args: &'a TrainArgs, run: &RunConfig) -> Self {
        let bar = ProgressBar::new(run.episodes);
        bar.set_style(
            ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} episodes, ETA {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        let last_validation = last_validation_wr(&args.out);
        TrainProgress {
            bar,
            algo: run.learn.algo(),
            out: &args.out,
            checkpoint_every: run.checkpoint_every,
            tensorboard: !args.no_tensorboard,
            start_time: explorer_learn::training::tensorboard::run_start_time(&args.out),
            recent: VecDeque::new(),
            last: (0, 0.0),
            last_validation,
        }
    }

    /// Advances the bar by one finished episode and updates its message.
    fn on_episode(&mut self, row: &explorer_learn::training::run_folder::EpisodeRow) {
        let bar = &self.bar;
        if bar.position() == 0 {
            bar.set_position(row.episode);
            self.last = (row.total_steps - row.report.steps as u64, row.wall_s);
        }
        let recent = &mut self.recent;
        recent.push_back(row.report.outcome == explorer_learn::adapters::env::Outcome::Win);
        if recent.len() > 100 {
            recent.pop_front();
        }
        let wins = recent.iter().filter(|&&w| w).count() as f64 / recent.len() as f64;
        let rate = (row.total_steps - self.last.0) as f64 / (row.wall_s - self.last.1).max(1e-9);
        let validated = self
            .last_validation
            .map(|v| format!("  validation {:5.1}%", 100.0 * v))
            .unwrap_or_default();
        bar.set_message(format!(
            "{} WR(last {}) {:5.1}%{validated}  {:6.0} steps/s",
            self.algo,
            recent.len(),
            100.0 * wins,
            rate
        ));
        bar.inc(1);
        let at_checkpoint = (row.episode + 1).is_multiple_of(self.checkpoint_every.max(1));
        if at_checkpoint {
            self.last_validation = last_validation_wr(self.out).or(self.last_validation);
        }
        if self.tensorboard && at_checkpoint {
            // The curves so far (metrics.csv is complete up to the last checkpoint); a
            // failure here is reported at the end, when the file is written again.
            let _ =
                explorer_learn::training::tensorboard::write_run_events(self.out, self.start_time);
            let _ = explorer_protocol::curves::write_curves(self.out);
        }
    }
}

/// Whether the run folder `dir` holds a run killed before its first checkpoint: none in its
/// checkpoint folder and fewer episodes in `metrics.csv` than one checkpoint interval. Such a
/// run has nothing to resume, so `--resume` trains it from episode 0 with its stored settings
/// (the same seed writes the same rows again) and says so. A folder without a checkpoint but
/// with more episodes than that is left to the trainer, which refuses it and keeps its rows.
fn killed_before_first_checkpoint(dir: &Path, checkpoint_every: u64) -> bool {
    use explorer_learn::training::run_folder::{CHECKPOINT_DIR, METRICS_FILE};
    if explorer_learn::training::checkpoint::find_checkpoint(&dir.join(CHECKPOINT_DIR)).is_some() {
        return false;
    }
    let episodes = std::fs::read_to_string(dir.join(METRICS_FILE))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0);
    let fresh = (episodes as u64) < checkpoint_every;
    if fresh {
        eprintln!(
            "note: {} has no checkpoint yet (the run stopped before its first one, after {episodes} \
             episodes); training it from episode 0 with its stored settings",
            dir.display()
        );
    }
    fresh
}

/// Trains the run for this session (validated when the run has validation games) on
/// `--threads` threads, reporting each episode to `progress`.
fn train_session(
    args: &TrainArgs,
    run: &RunConfig,
    grid_model: Option<GridModel>,
    progress: &mut TrainProgress<'_>,
) -> Result<TrainSummary> {
    let game = run.game.clone();
    let side = run.side;
    let make_env = move |_slot: usize| {
        TrainEnv::new(&game, grid_model.as_ref(), &side)
            .map_err(|e| LearnError::config("game", e.to_string()))
    };
    let opts = TrainOptions {
        episodes: run.episodes,
        seed: run.seed,
        checkpoint_every: run.checkpoint_every,
        out: args.out.clone(),
        resume: args.resume && !killed_before_first_checkpoint(&args.out, run.checkpoint_every),
        stop_after: None,
        time_limit_s: args.max_minutes.map(|m| m * 60.0),
        max_steps: run.max_steps,
    };
    let summary = explorer_learn::training::trainer::with_threads(args.threads, || {
        let mut on_episode = |row: &explorer_learn::training::run_folder::EpisodeRow| {
            progress.on_episode(row);
        };
        match &run.validation {
            Some(v) => session::train_validated(&make_env, &run.learn, &opts, v, &mut on_episode),
            None => session::train(&make_env, &run.learn, &opts, &mut on_episode),
        }
    })
    .map_err(learn_err)?
    .map_err(learn_err)?;
    Ok(summary)
}

/// Writes the finished session's TensorBoard events and curves (a curve that cannot be
/// drawn is only noted) and says which policy was kept and what this session trained.
fn finish_run(
    args: &TrainArgs,
    run: &RunConfig,
    start_time: f64,
    summary: &TrainSummary,
) -> Result<()> {
    if !args.no_tensorboard {
        explorer_learn::training::tensorboard::write_run_events(&args.out, start_time)
            .map_err(learn_err)?;
    }
    if let Err(e) = explorer_protocol::curves::write_curves(&args.out) {
        eprintln!("note: the run is complete, but its curves.png was not drawn: {e}");
    }
    if let Some(e) = session::selected_episode(&args.out) {
        eprintln!(
            "kept the policy of episode {e} (best on {} validation games; {})",
            run.validation.map_or(0, |v| v.games),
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
