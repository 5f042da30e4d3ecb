//! `explorer grid arena`: the 2-D validation setting of the grid-cell network (issue 27):
//! trains Sorscher et al. 2019's ReLU network or Banino et al. 2018's LSTM (`--model
//! banino`, the network of the game's `grid` block) in the square arena and scores its units with
//! Banino et al. 2018's grid score, writing into one folder the model (resumable bit for
//! bit), the curve of the share of grid-like units against steps, and at the end the rate
//! maps and autocorrelograms of the top units, the score histogram and the results table
//! beside the two controls (the untrained network, spatially shuffled maps). Every file is
//! written atomically.

use anyhow::Result;
use clap::Args;
use explorer_grid::arena_lstm;
use explorer_grid::arena_pictures::{histogram_picture, top_units_picture};
use explorer_grid::arena_train::{
    ArenaConfig, ArenaModel, ArenaTrainOptions, CurvePoint, FinalScores, curve_points_csv,
    final_scores, train,
};
use explorer_grid::config::{GridConfig, GridOptimizer};
use explorer_grid::model::GridModel;
use explorer_grid::place_code::PlaceCodeKind;
use std::path::{Path, PathBuf};

use crate::files::write_atomic;
use crate::usage::usage;

/// The model file's name in the run folder.
pub const MODEL_FILE: &str = "model.safetensors";

/// Options of `explorer grid arena`. The size defaults fit one core (see docs/RESULTS.md,
/// "The 2-D arena"); `ArenaConfig::default()` holds Sorscher et al.'s own sizes.
#[derive(Args, Debug)]
pub struct ArenaArgs {
    /// The network: sorscher (ReLU RNN, difference-of-softmaxes place cells; the default)
    /// or banino (the LSTM with Banino et al.'s cells and optimiser). With --resume, the
    /// run's own.
    #[arg(long)]
    model: Option<String>,
    /// Optimiser steps in total (a resumed run continues up to this count).
    #[arg(long)]
    steps: u64,
    /// Run folder (created): model, curve, results and pictures.
    #[arg(long)]
    out: PathBuf,
    /// Model seed (place cells, weights, paths).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Continue the run in --out (its stored settings win).
    #[arg(long)]
    resume: bool,
    /// Stop (with a saved model and the results so far) after this many minutes.
    #[arg(long)]
    max_minutes: Option<f64>,
    /// Threads for the matrix kernels (the bits do not depend on it).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// The scored units: Sorscher's recurrent units Ng [default: 512; Sorscher et al.:
    /// 4096] or Banino's bottleneck units [default and Banino et al.: 256].
    #[arg(long)]
    units: Option<usize>,
    /// Banino: LSTM units [default: 128].
    #[arg(long)]
    lstm_units: Option<usize>,
    /// Banino: the optimiser, rmsprop (Banino et al.'s: decay 0.9, momentum 0.9; the
    /// default) or adam.
    #[arg(long)]
    optimizer: Option<String>,
    /// Banino: clip every gradient element into [-C, C], or `none` [default: 1e-5].
    #[arg(long, value_name = "C|none")]
    clip_element: Option<String>,
    /// Place cells Np [default: 512; Banino: 256].
    #[arg(long)]
    place_cells: Option<usize>,
    /// Place-cell width σ, m [default: 0.12; Banino: 0.01].
    #[arg(long)]
    place_sigma: Option<f64>,
    /// Surround ratio of the difference of softmaxes [default: 2].
    #[arg(long)]
    surround: Option<f64>,
    /// Paths per minibatch [default: 50; Sorscher et al.: 200; Banino: 10].
    #[arg(long)]
    batch: Option<usize>,
    /// Steps per path [default: 20; Banino: 100].
    #[arg(long)]
    seq_len: Option<usize>,
    /// The learning rate [default: Adam 1e-3, the 10× rate of Sorscher et al.'s reply;
    /// Banino: 1e-5].
    #[arg(long)]
    lr: Option<f64>,
    /// Weight decay λ [default: 0 on Sorscher's recurrent weights (Sorscher et al.: 1e-4,
    /// which with Adam at the 10× rate and a one-core budget collapses W_rec before the
    /// network path-integrates: docs/RESULTS.md, "The 2-D arena"); Banino: 1e-5 on the
    /// bottleneck and the heads].
    #[arg(long)]
    weight_decay: Option<f64>,
    /// Score every this many steps [default: 1000].
    #[arg(long)]
    score_every: Option<u64>,
    /// Held-out paths of the rate maps [default: 10000 of 20 steps, 500 samples per bin;
    /// Banino: 4000 of 100 steps].
    #[arg(long)]
    score_paths: Option<usize>,
}

/// The networks of the arena.
const MODELS: [&str; 2] = ["sorscher", "banino"];

impl ArenaArgs {
    /// Whether any size option was given (refused with --resume: the stored settings win).
    fn any_setting(&self) -> bool {
        self.units.is_some()
            || self.banino_only().is_some()
            || self.place_cells.is_some()
            || self.place_sigma.is_some()
            || self.surround.is_some()
            || self.batch.is_some()
            || self.seq_len.is_some()
            || self.lr.is_some()
            || self.weight_decay.is_some()
            || self.score_every.is_some()
            || self.score_paths.is_some()
    }

    /// The first option given that only Banino's network takes.
    fn banino_only(&self) -> Option<&'static str> {
        [
            (self.lstm_units.is_some(), "--lstm-units"),
            (self.optimizer.is_some(), "--optimizer"),
            (self.clip_element.is_some(), "--clip-element"),
        ]
        .into_iter()
        .find_map(|(given, name)| given.then_some(name))
    }

    /// The settings of a new Banino run: Banino et al.'s, then the options given.
    fn banino_config(&self) -> Result<GridConfig> {
        let mut c = arena_lstm::banino(Default::default());
        let width = c.arena.as_ref().map_or(2.2, |a| a.arena.box_width);
        c.bottleneck = self.units.unwrap_or(c.bottleneck);
        c.lstm_units = self.lstm_units.unwrap_or(c.lstm_units);
        c.place_cells = self.place_cells.unwrap_or(c.place_cells);
        if let Some(sigma) = self.place_sigma {
            c.place_scale = sigma / width;
        }
        c.batch = self.batch.unwrap_or(c.batch);
        c.block_steps = self.seq_len.unwrap_or(c.block_steps);
        c.lr = self.lr.unwrap_or(c.lr);
        c.weight_decay = self.weight_decay.unwrap_or(c.weight_decay);
        c.optimizer = match self.optimizer.as_deref() {
            None | Some("rmsprop") => c.optimizer,
            Some("adam") => GridOptimizer::Adam,
            Some(other) => {
                return Err(usage(format!(
                    "--optimizer {other}: use rmsprop (Banino et al.'s) or adam"
                )));
            }
        };
        c.clip_element = match self.clip_element.as_deref() {
            None => c.clip_element,
            Some("none") => None,
            Some(v) => Some(v.parse::<f64>().map_err(|_| {
                usage(format!(
                    "--clip-element {v}: give a number, e.g. 1e-5, or none"
                ))
            })?),
        };
        let a = c.arena.as_mut().expect("Banino's setting has an arena");
        a.score_every = self.score_every.unwrap_or(a.score_every);
        a.score_paths = self.score_paths.unwrap_or(a.score_paths);
        c.validate().map_err(|e| usage(e.to_string()))?;
        Ok(c)
    }

    /// The settings of a new run: the one-core defaults, then the options given.
    fn config(&self) -> ArenaConfig {
        let d = ArenaConfig::default();
        ArenaConfig {
            units: self.units.unwrap_or(512),
            place_cells: self.place_cells.unwrap_or(d.place_cells),
            place_sigma: self.place_sigma.unwrap_or(d.place_sigma),
            place_code: PlaceCodeKind::DifferenceOfSoftmaxes {
                surround: self.surround.unwrap_or(2.0),
            },
            batch: self.batch.unwrap_or(50),
            seq_len: self.seq_len.unwrap_or(d.seq_len),
            lr: self.lr.unwrap_or(1e-3),
            weight_decay: self.weight_decay.unwrap_or(0.0),
            score_every: self.score_every.unwrap_or(1000),
            score_paths: self.score_paths.unwrap_or(10_000),
            ..d
        }
    }
}

/// Checks the options that need no file (errors exit 2).
fn check(args: &ArenaArgs) -> Result<()> {
    if let Some(m) = args.model.as_deref().filter(|m| !MODELS.contains(m)) {
        return Err(usage(format!(
            "--model {m}: unknown network; use --model sorscher or --model banino"
        )));
    }
    if args.steps == 0 {
        return Err(usage("--steps must be at least 1"));
    }
    crate::usage::check_threads("--threads", args.threads)?;
    crate::usage::check_minutes("--max-minutes", args.max_minutes)?;
    if args.resume && args.any_setting() {
        return Err(usage(
            "--resume continues with the run's stored settings; leave out the size options \
             (--units, --batch, --lr, …)",
        ));
    }
    let banino = args.model.as_deref() == Some("banino");
    if let Some(option) = args.banino_only().filter(|_| !banino && !args.resume) {
        return Err(usage(format!(
            "{option} is a setting of Banino's LSTM: add --model banino"
        )));
    }
    if banino && args.surround.is_some() {
        return Err(usage(
            "--surround is Sorscher's place code; Banino's place cells are a Gaussian softmax",
        ));
    }
    Ok(())
}

/// Refuses a folder that holds a run unless `--resume` continues it.
fn refuse_overwrite(args: &ArenaArgs, file: &Path) -> Result<()> {
    if !args.resume && file.exists() {
        return Err(usage(format!(
            "{} already holds a run; continue it with --resume or choose another --out",
            args.out.display()
        )));
    }
    Ok(())
}

/// The model to train: the run's own with `--resume`, else a new one (refusing a folder
/// that holds a run). The folder's lock is held.
fn open_model(args: &ArenaArgs, file: &Path) -> Result<ArenaModel> {
    refuse_overwrite(args, file)?;
    if args.resume {
        return ArenaModel::load(file).map_err(|e| usage(e.to_string()));
    }
    ArenaModel::new(args.config(), args.seed).map_err(|e| usage(e.to_string()))
}

/// Prints a new curve point and rewrites `curve.csv` in `out`.
fn on_point(curve: &[CurvePoint], out: &Path) {
    let p = &curve[curve.len() - 1];
    eprintln!(
        "step {}: loss {:.4}, 60° > 0.3: {:.1} %, > 0.8: {:.1} % (shuffled maps > 0.3: \
         {:.1} %), {:.0} s",
        p.step,
        p.loss,
        100.0 * p.share_03,
        100.0 * p.share_08,
        100.0 * p.shuffled_03,
        p.wall_s
    );
    let csv = curve_points_csv(curve);
    if let Err(e) = write_atomic(&out.join("curve.csv"), csv.as_bytes()) {
        eprintln!("warning: curve.csv not written: {e}");
    }
}

/// Run `explorer grid arena`.
pub fn run(args: ArenaArgs) -> Result<()> {
    check(&args)?;
    let file = args.out.join(MODEL_FILE);
    if args.resume && !file.is_file() {
        return Err(usage(format!(
            "--resume: {} holds no run (start one without --resume)",
            args.out.display()
        )));
    }
    // One writer per run folder, held to the end (a second process is refused at once).
    let _writer = explorer_learn::training::run_folder::FolderLock::acquire(&args.out)
        .map_err(|e| usage(e.to_string()))?;
    let network = match args.resume {
        true => arena_lstm::network_of_file(&file).map_err(|e| usage(e.to_string()))?,
        false if args.model.as_deref() == Some("banino") => "banino",
        false => "sorscher",
    };
    if let Some(given) = args.model.as_deref().filter(|m| *m != network) {
        return Err(usage(format!(
            "--model {given}: {} holds a {network} run; leave out --model with --resume",
            args.out.display()
        )));
    }
    let opts = ArenaTrainOptions {
        steps: args.steps,
        out: file.clone(),
        time_limit_s: args.max_minutes.map(|m| m * 60.0),
    };
    match network {
        "banino" => run_banino(&args, &file, &opts),
        _ => run_sorscher(&args, &file, &opts),
    }
}

/// Trains and scores Sorscher et al.'s network.
fn run_sorscher(args: &ArenaArgs, file: &Path, opts: &ArenaTrainOptions) -> Result<()> {
    let mut model = open_model(args, file)?;
    let c = &model.config;
    eprintln!(
        "arena {} m: Sorscher RNN of {} units, {} place cells (σ {} m), batch {} × {}, \
         Adam {}; from step {} to {}",
        c.arena.box_width,
        c.units,
        c.place_cells,
        c.place_sigma,
        c.batch,
        c.seq_len,
        c.lr,
        model.steps,
        args.steps
    );
    let out = args.out.clone();
    let summary = explorer_learn::training::trainer::with_threads(args.threads, || {
        let mut points = model.curve.len();
        train(&mut model, opts, |m, _| {
            if m.curve.len() > points {
                points = m.curve.len();
                on_point(&m.curve, &out);
            }
        })
        .map(|s| (s, model))
    })
    .map_err(|e| anyhow::anyhow!(e.to_string()))?;
    let (summary, model) = summary.map_err(|e| anyhow::anyhow!(e.to_string()))?;
    finished(&summary);
    let title = format!(
        "Sorscher RNN, {} units, step {}",
        model.config.units, model.steps
    );
    explorer_learn::training::trainer::with_threads(args.threads, || {
        report(final_scores(&model)?, &model.curve, &title, &args.out)
    })
    .map_err(|e| anyhow::anyhow!(e.to_string()))?
}

/// Trains and scores Banino et al.'s LSTM.
fn run_banino(args: &ArenaArgs, file: &Path, opts: &ArenaTrainOptions) -> Result<()> {
    refuse_overwrite(args, file)?;
    let mut model = match args.resume {
        true => arena_lstm::load(file).map_err(|e| usage(e.to_string()))?,
        false => {
            GridModel::new(args.banino_config()?, args.seed).map_err(|e| usage(e.to_string()))?
        }
    };
    eprintln!(
        "{}; from step {} to {}",
        arena_lstm::describe(&model.config),
        model.training.steps,
        args.steps
    );
    let out = args.out.clone();
    let summary = explorer_learn::training::trainer::with_threads(args.threads, || {
        arena_lstm::train(&mut model, opts, |m| on_point(&m.training.curve, &out))
    })
    .map_err(|e| anyhow::anyhow!(e.to_string()))?
    .map_err(|e| anyhow::anyhow!(e.to_string()))?;
    finished(&summary);
    let title = format!(
        "Banino LSTM, {} bottleneck units, step {}",
        model.config.bottleneck, model.training.steps
    );
    explorer_learn::training::trainer::with_threads(args.threads, || {
        report(
            arena_lstm::final_scores(&model)?,
            &model.training.curve,
            &title,
            &args.out,
        )
    })
    .map_err(|e| anyhow::anyhow!(e.to_string()))?
}

/// Prints how far a session got.
fn finished(summary: &explorer_grid::arena_train::ArenaSummary) {
    eprintln!(
        "step {} ({:.2} updates/s this session{}); scoring",
        summary.steps,
        summary.steps_per_s,
        if summary.stopped_early {
            ", stopped by --max-minutes"
        } else {
            ""
        }
    );
}

/// Writes the curve, the results table (JSON and Markdown) and the pictures into `dir`.
fn report(f: FinalScores, curve: &[CurvePoint], title: &str, dir: &Path) -> Result<()> {
    write_atomic(&dir.join("curve.csv"), curve_points_csv(curve).as_bytes())?;
    let json = serde_json::to_string_pretty(&f.results)?;
    write_atomic(&dir.join("results.json"), json.as_bytes())?;
    let md = f.results.markdown();
    write_atomic(&dir.join("results.md"), md.as_bytes())?;
    top_units_picture(&f.maps, &f.trained, title, &dir.join("top_units.png"))?;
    histogram_picture(
        &f.trained,
        (&f.untrained, &f.shuffled),
        title,
        &dir.join("grid_scores.png"),
    )?;
    print!("{md}");
    eprintln!("wrote {}", dir.display());
    Ok(())
}
