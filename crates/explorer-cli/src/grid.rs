//! `explorer grid`: the grid-cell network of the paper's §3.2. `train` fits the LSTM to
//! place- and head-direction-cell targets on generated trajectories (progress bar, periodic
//! evaluation, atomic model files, `--resume`, a training log and its curves beside the
//! model: [`training_log`], [`training_curves`]); `eval` reports the decoding error against
//! the box-centre and dead-reckoning baselines; `maps` draws rate maps, grid scores and a
//! decoded path.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use explorer_game::{GameConfig, Level};
use explorer_grid::eval::{EvalReport, REPORT_STEPS, evaluate};
use explorer_grid::train::{TrainOptions, train};
use explorer_grid::{GridConfig, GridError, GridModel, GridOptimizer, InputMode};
use explorer_learn::adapters::env::Environment;
use explorer_learn::adapters::game::LearnerSide;
use explorer_protocol::env::TrainEnv;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

use crate::usage::usage;

/// The file name of the grid model copied into a training run's folder.
pub const RUN_GRID_MODEL: &str = "grid-model.safetensors";

/// The game's blocks of an `--obs` value and whether it asks for the grid block: `grid`
/// alone is the paper's Eq. 8 (`pos,vel,grid`); `grid` as the last of several blocks is
/// appended to the game's others (`pos,vel,target,grid`), which must start with `pos,vel`
/// (the grid network reads them).
pub fn split_grid(obs: &str) -> Result<(explorer_game::ObsSpec, bool)> {
    let names: Vec<&str> = obs.split(',').map(str::trim).collect();
    match names.iter().position(|n| *n == "grid") {
        None => Ok((explorer_game::ObsSpec::parse(obs)?, false)),
        Some(_) if names.len() == 1 => Ok((explorer_game::ObsSpec::kinematics(), true)),
        Some(i) if i + 1 != names.len() => Err(usage(format!(
            "--obs {obs}: the grid block comes last (e.g. pos,vel,target,grid)"
        ))),
        Some(i) => {
            let rest = explorer_game::ObsSpec::parse(&names[..i].join(","))?;
            let kinematics = explorer_game::ObsSpec::kinematics();
            if !rest.blocks().starts_with(kinematics.blocks()) {
                return Err(usage(format!(
                    "--obs {obs}: the grid block needs pos,vel as the first blocks (the grid \
                     network reads them), e.g. pos,vel,target,grid"
                )));
            }
            Ok((rest, true))
        }
    }
}

/// The game's observation blocks for `--obs` (see [`split_grid`]) and, when it asks for the
/// grid block, the model of `--grid-model`.
pub fn resolve_obs(
    obs: &str,
    grid_model: Option<&Path>,
) -> Result<(explorer_game::ObsSpec, Option<GridModel>)> {
    let (spec, grid) = split_grid(obs)?;
    if !grid {
        if grid_model.is_some() {
            return Err(usage(
                "--grid-model is only used with --obs grid (or a list of blocks ending in grid)",
            ));
        }
        return Ok((spec, None));
    }
    let path = grid_model.ok_or_else(|| {
        usage("--obs grid needs --grid-model FILE (a model of `explorer grid train`)")
    })?;
    let model = load_model(path)?;
    Ok((spec, Some(model)))
}

/// Copies the grid model file `path` into the run folder `run_dir` (as [`RUN_GRID_MODEL`]),
/// so that the run opens without it.
pub fn copy_grid_model(path: &Path, run_dir: &Path) -> Result<()> {
    let copy = run_dir.join(RUN_GRID_MODEL);
    std::fs::copy(path, &copy)
        .with_context(|| format!("cannot copy {} to {}", path.display(), copy.display()))?;
    Ok(())
}

/// The grid model of a training run folder, if its observation has the grid block.
pub fn run_grid_model(run_dir: &Path, uses_grid: bool) -> Result<Option<GridModel>> {
    if !uses_grid {
        return Ok(None);
    }
    load_model(&run_dir.join(RUN_GRID_MODEL)).map(Some)
}

/// `explorer grid` subcommands.
#[derive(Subcommand, Debug)]
pub enum GridCommand {
    /// Train a grid-cell network (writes a .safetensors model file).
    Train(TrainArgs),
    /// Decoding error of a model on held-out trajectories, next to two baselines.
    Eval(EvalArgs),
    /// Rate maps of the 16 units with the highest grid score, the score histogram and a
    /// decoded path, as PNG files; what the altitude slices show (grid scores per slice,
    /// columns, layers, 3-D lattices) beside both controls, as altitude.md and units.csv.
    Maps(MapsArgs),
    /// Cost of the `grid` observation per environment step (game alone vs game + grid).
    Bench(BenchArgs),
    /// The 2-D validation setting (issue 27): train Sorscher et al.'s ReLU network in a
    /// 2.2 m arena and score its units' grid scores beside two controls.
    Arena(crate::grid_arena::ArenaArgs),
}

/// Options of `explorer grid bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Model file (written by `explorer grid train`).
    #[arg(long)]
    model: PathBuf,
    /// Environment steps to time.
    #[arg(long, default_value_t = 40_000)]
    steps: u64,
}

/// Options of `explorer grid train`.
#[derive(Args, Debug)]
pub struct TrainArgs {
    /// Level whose cycle τ the trajectories use (0–3).
    #[arg(long, default_value_t = 0)]
    level: u8,
    /// LSTM inputs: paper (pos+vel, §3.2.3) or velocity (velocity only, initial state from
    /// the start's place and head-direction cells).
    #[arg(long, default_value = "paper")]
    inputs: String,
    /// Optimiser steps (minibatches) in total.
    #[arg(long)]
    steps: u64,
    /// Model seed (cell centres, weights, trajectories, dropout).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Model file to write.
    #[arg(long)]
    out: PathBuf,
    /// Continue training the model in --out (its stored settings win; --steps may extend).
    #[arg(long)]
    resume: bool,
    /// Replace the model file --out if it exists (without --resume an existing model is
    /// refused rather than overwritten).
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
    /// Trajectories per minibatch.
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=10_000))]
    batch: Option<usize>,
    /// Number of place cells N.
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    place_cells: Option<usize>,
    /// Place-cell scale σ in normalised box units.
    #[arg(long)]
    place_scale: Option<f64>,
    /// Learning rate (default 1e-3; Banino et al. 2018: 1e-5 with rmsprop).
    #[arg(long)]
    lr: Option<f64>,
    /// The optimiser: adam (ours, the default) or rmsprop (Banino et al. 2018's: decay 0.9,
    /// momentum 0.9, ε 1e-10).
    #[arg(long, value_parser = ["adam", "rmsprop"])]
    optimizer: Option<String>,
    /// RMSProp's momentum (with --optimizer rmsprop; default 0.9).
    #[arg(long)]
    momentum: Option<f64>,
    /// Also clip every gradient element into [-C, C] (Banino et al. 2018: 1e-5).
    #[arg(long, value_name = "C")]
    clip_element: Option<f64>,
    /// Evaluate on held-out paths every this many steps (0: never).
    #[arg(long, default_value_t = 100)]
    eval_every: u64,
    /// Write the model file every this many steps (and at the end).
    #[arg(long, default_value_t = 50)]
    checkpoint_every: u64,
    /// Stop (with a saved model) after this many minutes; continue with --resume.
    #[arg(long)]
    max_minutes: Option<f64>,
    /// Threads for the tensor kernels.
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

/// Options of `explorer grid eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Model file (written by `explorer grid train`).
    #[arg(long)]
    model: PathBuf,
    /// Held-out trajectories.
    #[arg(long, default_value_t = 500, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    trajectories: usize,
    /// Seed of the held-out trajectories.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Options of `explorer grid maps`.
#[derive(Args, Debug)]
pub struct MapsArgs {
    /// Model file (written by `explorer grid train`).
    #[arg(long)]
    model: PathBuf,
    /// Folder for the PNG files (created).
    #[arg(long)]
    out: PathBuf,
    /// Held-out trajectories the rate maps average over.
    #[arg(long, default_value_t = 1000, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    trajectories: usize,
    /// Seed of the held-out trajectories.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

/// Run `explorer grid …`.
pub fn run(cmd: GridCommand) -> Result<()> {
    match cmd {
        GridCommand::Train(args) => run_train(args),
        GridCommand::Eval(args) => run_eval(args),
        GridCommand::Maps(args) => run_maps(args),
        GridCommand::Bench(args) => run_bench(args),
        GridCommand::Arena(args) => crate::grid_arena::run(args),
    }
}

/// The training log beside the model file `F`: `F.training.csv`, one row per optimiser step
/// (`step,loss,train_error_km,heldout_error_km,session_s`; the held-out error — the mean
/// decoding error over held-out paths of 200 steps — only at evaluations). A resumed run
/// keeps the rows up to the model's step and appends.
pub fn training_log(model: &Path) -> PathBuf {
    model.with_extension("training.csv")
}

/// The picture of [`training_log`]: `F.curves.png` (loss and decoding error against steps),
/// redrawn at every evaluation and at the end.
pub fn training_curves(model: &Path) -> PathBuf {
    model.with_extension("curves.png")
}

/// Header of [`training_log`].
const LOG_HEADER: &str = "step,loss,train_error_km,heldout_error_km,session_s";

/// Opens the training log for appending: a new one (with its header) unless resuming, where
/// the rows after the model's `steps` (written after its last checkpoint) are dropped.
fn open_training_log(model: &Path, resume: bool, steps: u64) -> Result<std::fs::File> {
    let path = training_log(model);
    let mut text = format!("{LOG_HEADER}\n");
    if resume && let Ok(old) = std::fs::read_to_string(&path) {
        for line in old.lines().skip(1) {
            let step = line.split(',').next().and_then(|v| v.parse::<u64>().ok());
            if step.is_some_and(|s| s <= steps) && line.split(',').count() == 5 {
                text.push_str(line);
                text.push('\n');
            }
        }
    }
    crate::files::write_atomic(&path, text.as_bytes())?;
    std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .with_context(|| format!("opening the training log {}", path.display()))
}

/// Redraws [`training_curves`] from the log; a failure to draw is reported, not fatal.
fn draw_training_curves(model: &Path) {
    if let Err(e) =
        explorer_protocol::curves::write_grid_curves(&training_log(model), &training_curves(model))
    {
        eprintln!("warning: the training curves were not drawn: {e}");
    }
}

/// A grid error as an input error (exit 2) when it is about a setting or a model file.
fn grid_err(e: GridError) -> anyhow::Error {
    match e {
        GridError::Config { .. } | GridError::Model(_) => usage(e.to_string()),
        other => anyhow::Error::new(other),
    }
}

/// Loads a model file; a missing or malformed file is an input error (exit 2).
pub fn load_model(path: &Path) -> Result<GridModel> {
    if !path.is_file() {
        return Err(usage(format!(
            "grid model {} does not exist (train one with `explorer grid train --out FILE`)",
            path.display()
        )));
    }
    let model = GridModel::load(path).map_err(grid_err)?;
    if model.config.arena.is_some() {
        return Err(usage(format!(
            "grid model {} is a 2-D arena model (`explorer grid arena --model banino`); this \
             command needs a model of the game's box (`explorer grid train --out FILE`)",
            path.display()
        )));
    }
    Ok(model)
}

/// Run `explorer grid train`.
fn run_train(args: TrainArgs) -> Result<()> {
    check_train_args(&args)?;
    let mut model = if args.resume {
        load_model(&args.out)?
    } else {
        new_model(&args)?
    };
    let opts = TrainOptions {
        steps: args.steps,
        eval_every: args.eval_every,
        checkpoint_every: args.checkpoint_every,
        out: args.out.clone(),
        time_limit_s: args.max_minutes.map(|m| m * 60.0),
    };
    describe_network(&model.config);
    let mut progress = GridProgress::new(&args, &model)?;
    let summary = explorer_learn::training::trainer::with_threads(args.threads, || {
        train(&mut model, &opts, |p| progress.on_step(p))
    })
    .map_err(|e| anyhow::anyhow!(e.to_string()))?
    .map_err(grid_err)?;
    progress.finish()?;
    draw_training_curves(&args.out);
    eprintln!(
        "trained to step {} ({:.2} steps/s, {:.0} s this session); loss {:.3} → {:.3}; model {}",
        summary.steps,
        summary.steps_per_s,
        summary.session_s,
        summary.loss_first_last.0,
        summary.loss_first_last.1,
        args.out.display()
    );
    Ok(())
}

/// Checks `explorer grid train`'s options before anything is read or written: at least one
/// step, the threads, the time limit, the model file's folder, and that an existing model
/// file is only replaced with `--resume` or `--overwrite` (errors exit 2).
fn check_train_args(args: &TrainArgs) -> Result<()> {
    if args.steps == 0 {
        return Err(usage("--steps must be at least 1"));
    }
    crate::usage::check_threads("--threads", args.threads)?;
    crate::usage::check_minutes("--max-minutes", args.max_minutes)?;
    crate::usage::check_output_file("--out", &args.out)?;
    if !args.resume && !args.overwrite && args.out.exists() {
        return Err(usage(format!(
            "{} already exists: add --resume to continue training it, --overwrite to replace \
             it, or choose another --out",
            args.out.display()
        )));
    }
    Ok(())
}

/// A fresh model of the options' settings: the defaults of [`GridConfig`] for those left
/// out, and with `--optimizer rmsprop` Banino et al.'s RMSProp (`--momentum` needs it).
fn new_model(args: &TrainArgs) -> Result<GridModel> {
    let mut config = GridConfig {
        level: Level::from_index(args.level)?,
        inputs: args.inputs.parse::<InputMode>().map_err(grid_err)?,
        ..GridConfig::default()
    };
    if let Some(b) = args.batch {
        config.batch = b;
    }
    if let Some(n) = args.place_cells {
        config.place_cells = n;
    }
    if let Some(s) = args.place_scale {
        config.place_scale = s;
    }
    if let Some(lr) = args.lr {
        config.lr = lr;
    }
    match (args.optimizer.as_deref(), args.momentum) {
        (Some("rmsprop"), momentum) => {
            let GridOptimizer::Rmsprop { alpha, eps, .. } = GridOptimizer::BANINO else {
                unreachable!("Banino's optimiser is RMSProp")
            };
            config.optimizer = GridOptimizer::Rmsprop {
                alpha,
                momentum: momentum.unwrap_or(0.9),
                eps,
            };
        }
        (_, Some(_)) => {
            return Err(usage(
                "--momentum is RMSProp's: add --optimizer rmsprop (Adam has none)",
            ));
        }
        _ => {}
    }
    config.clip_element = args.clip_element.or(config.clip_element);
    GridModel::new(config, args.seed).map_err(grid_err)
}

/// Says on stderr which grid network is trained: inputs, level, cells, LSTM, batch and
/// optimiser.
fn describe_network(c: &GridConfig) {
    eprintln!(
        "grid network: inputs {}, level {}, N = {} place cells (σ = {}), M = {} head-direction cells (κ = {}), LSTM {} → {} features, batch {}, {} lr {}{}",
        c.inputs,
        c.level.index(),
        c.place_cells,
        c.place_scale,
        c.hd_cells,
        c.hd_concentration,
        c.lstm_units,
        c.bottleneck,
        c.batch,
        match c.optimizer {
            GridOptimizer::Adam => "Adam".to_string(),
            GridOptimizer::Rmsprop { momentum, .. } => format!("RMSProp (momentum {momentum})"),
        },
        c.lr,
        c.clip_element
            .map(|e| format!(", per-element clip {e}"))
            .unwrap_or_default()
    );
}

/// The progress of a grid training session: its bar (smoothed loss and decoding error), a
/// line per held-out evaluation, and the training log ([`training_log`]) with its curves.
struct GridProgress<'a> {
    bar: ProgressBar,
    /// The model file.
    model_path: &'a Path,
    /// The training log, open for appending.
    log: std::fs::File,
    /// The first failure to write the training log (reported when training ends).
    log_error: Option<std::io::Error>,
    /// The exponential moving averages (factor 0.95) of the loss and the decoding error.
    smooth: Option<(f64, f64)>,
}

impl<'a> GridProgress<'a> {
    /// A bar at the model's step and the training log opened (a resumed one keeps its rows
    /// up to that step).
    fn new(args: &'a TrainArgs, model: &GridModel) -> Result<Self> {
        let bar = ProgressBar::new(args.steps);
        bar.set_style(
            ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} steps, ETA {eta}")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_position(model.training.steps);
        Ok(GridProgress {
            bar,
            model_path: &args.out,
            smooth: None,
            log: open_training_log(&args.out, args.resume, model.training.steps)?,
            log_error: None,
        })
    }

    /// Logs one optimiser step, moves the bar, and after an evaluation prints its held-out
    /// errors and redraws the curves.
    fn on_step(&mut self, p: &explorer_grid::train::Progress) {
        use std::io::Write as _;
        let heldout = p
            .eval
            .as_ref()
            .map_or(String::new(), |r| r.mean_km_over_block.to_string());
        let row = format!(
            "{},{},{},{heldout},{:.3}\n",
            p.step, p.loss, p.train_error_km, p.session_s
        );
        if self.log_error.is_none()
            && let Err(e) = self.log.write_all(row.as_bytes())
        {
            self.log_error = Some(e);
        }
        let (l, e) = self.smooth.map_or((p.loss, p.train_error_km), |(l, e)| {
            (0.95 * l + 0.05 * p.loss, 0.95 * e + 0.05 * p.train_error_km)
        });
        self.smooth = Some((l, e));
        self.bar
            .set_message(format!("loss {l:6.3}  decoding error {e:5.2} km"));
        self.bar.set_position(p.step);
        if let Some(r) = &p.eval {
            self.print_evaluation(p, r, l);
            draw_training_curves(self.model_path);
        }
    }

    /// Prints the held-out decoding errors of the evaluation `r` at step `p`, with the
    /// smoothed loss `loss` (above the bar, or on stderr when it is hidden).
    fn print_evaluation(&self, p: &explorer_grid::train::Progress, r: &EvalReport, loss: f64) {
        let at = |s: usize| {
            r.steps
                .iter()
                .find(|x| x.step == s)
                .map_or(f64::NAN, |x| x.model.mean_km)
        };
        let line = format!(
            "step {:6} ({:6.0} s): loss {:.3}, held-out error {:.2} / {:.2} / {:.2} / {:.2} km at steps 1 / 50 / 100 / 200",
            p.step,
            p.session_s,
            loss,
            at(1),
            at(50),
            at(100),
            at(200)
        );
        if self.bar.is_hidden() {
            eprintln!("{line}");
        } else {
            self.bar.println(line);
        }
    }

    /// Clears the bar; fails when a row of the training log could not be written.
    fn finish(self) -> Result<()> {
        self.bar.finish_and_clear();
        if let Some(e) = self.log_error {
            return Err(anyhow::Error::new(e).context(format!(
                "writing the training log {}",
                training_log(self.model_path).display()
            )));
        }
        Ok(())
    }
}

fn run_eval(args: EvalArgs) -> Result<()> {
    if args.trajectories == 0 {
        return Err(usage("--trajectories must be at least 1"));
    }
    let model = load_model(&args.model)?;
    let report = evaluate(&model, args.trajectories, &REPORT_STEPS, args.seed);
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_report(&model, &report);
    }
    Ok(())
}

fn print_report(model: &GridModel, r: &EvalReport) {
    println!(
        "grid model ({} inputs, level {}, {} training steps, {:.0} s): {} held-out trajectories",
        r.inputs, r.level, r.trained_steps, model.training.wall_s, r.trajectories
    );
    println!(
        "{:>5}  {:>17}  {:>17}  {:>17}  {:>17}",
        "step", "model mean/p95", "box centre", "dead reckoning", "target decoding"
    );
    for s in &r.steps {
        println!(
            "{:>5}  {:>7.2} / {:>5.2} km  {:>7.2} / {:>5.2} km  {:>7.2} / {:>5.2} km  {:>7.2} / {:>5.2} km",
            s.step,
            s.model.mean_km,
            s.model.p95_km,
            s.box_centre.mean_km,
            s.box_centre.p95_km,
            s.dead_reckoning.mean_km,
            s.dead_reckoning.p95_km,
            s.target_decoding.mean_km,
            s.target_decoding.p95_km
        );
    }
    println!(
        "mean decoding error over steps 1–{}: {:.2} km",
        model.config.block_steps, r.mean_km_over_block
    );
}

fn run_maps(args: MapsArgs) -> Result<()> {
    if args.trajectories == 0 {
        return Err(usage("--trajectories must be at least 1"));
    }
    let model = load_model(&args.model)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let summary =
        explorer_grid::pictures::write_all(&model, args.trajectories, args.seed, &args.out)
            .map_err(grid_err)?;
    println!("{summary}");
    Ok(())
}

fn run_bench(args: BenchArgs) -> Result<()> {
    if args.steps == 0 {
        return Err(usage("--steps must be at least 1"));
    }
    let model = load_model(&args.model)?;
    let game = GameConfig::default();
    let time = |env: &mut TrainEnv| -> Result<f64> {
        let start = std::time::Instant::now();
        let mut episode = 0;
        env.reset(episode)?;
        for k in 0..args.steps {
            let a = [((k as f32) * 0.37).sin(), 0.1];
            if env.step(&a)?.done() {
                episode += 1;
                env.reset(episode)?;
            }
        }
        Ok(start.elapsed().as_secs_f64() * 1e6 / args.steps as f64)
    };
    let plain = time(&mut TrainEnv::new(
        &GameConfig {
            observation: explorer_game::ObsSpec::kinematics(),
            ..game.clone()
        },
        None,
        &LearnerSide::default(),
    )?)?;
    let grid = time(&mut TrainEnv::new(
        &game,
        Some(&model),
        &LearnerSide::default(),
    )?)?;
    let engine = model.engine();
    println!(
        "{} steps, level 0, 1 thread: game (pos,vel) {plain:.2} µs/step; game + grid block {grid:.2} µs/step; grid block {:.2} µs/step ({} MAC/step, {:.2} GFLOP/s)",
        args.steps,
        grid - plain,
        engine.macs_per_step(),
        2.0 * engine.macs_per_step() as f64 / ((grid - plain).max(1e-9) * 1e3)
    );
    Ok(())
}
