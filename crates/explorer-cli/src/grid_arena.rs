//! `explorer grid arena`: the 2-D validation setting of the grid-cell network (issue 27):
//! trains Sorscher et al. 2019's ReLU network in the square arena and scores its units with
//! Banino et al. 2018's grid score, writing into one folder the model (resumable bit for
//! bit), the curve of the share of grid-like units against steps, and at the end the rate
//! maps and autocorrelograms of the top units, the score histogram and the results table
//! beside the two controls (the untrained network, spatially shuffled maps). Every file is
//! written atomically.

use anyhow::Result;
use clap::Args;
use explorer_grid::arena_pictures::{histogram_picture, top_units_picture};
use explorer_grid::arena_train::{
    ArenaConfig, ArenaModel, ArenaTrainOptions, curve_csv, final_scores, train,
};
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
    /// The network: sorscher (ReLU RNN, difference-of-softmaxes place cells).
    #[arg(long, default_value = "sorscher")]
    model: String,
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
    /// Recurrent units Ng [default: 512; Sorscher et al.: 4096].
    #[arg(long)]
    units: Option<usize>,
    /// Place cells Np [default: 512].
    #[arg(long)]
    place_cells: Option<usize>,
    /// Place-cell width σ, m [default: 0.12].
    #[arg(long)]
    place_sigma: Option<f64>,
    /// Surround ratio of the difference of softmaxes [default: 2].
    #[arg(long)]
    surround: Option<f64>,
    /// Paths per minibatch [default: 50; Sorscher et al.: 200].
    #[arg(long)]
    batch: Option<usize>,
    /// Steps per path [default: 20].
    #[arg(long)]
    seq_len: Option<usize>,
    /// Adam's learning rate [default: 1e-3, the 10× rate of Sorscher et al.'s reply].
    #[arg(long)]
    lr: Option<f64>,
    /// Weight decay λ on the recurrent weights [default: 0; Sorscher et al.: 1e-4, which
    /// with Adam at the 10× rate and a one-core budget collapses W_rec before the network
    /// path-integrates (docs/RESULTS.md, "The 2-D arena")].
    #[arg(long)]
    weight_decay: Option<f64>,
    /// Score every this many steps [default: 1000].
    #[arg(long)]
    score_every: Option<u64>,
    /// Held-out paths of the rate maps [default: 10000, 500 samples per bin].
    #[arg(long)]
    score_paths: Option<usize>,
}

impl ArenaArgs {
    /// Whether any size option was given (refused with --resume: the stored settings win).
    fn any_setting(&self) -> bool {
        self.units.is_some()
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
    match args.model.as_str() {
        "sorscher" => {}
        "banino" => {
            return Err(usage(
                "--model banino: the LSTM of Banino et al. in the 2-D arena is not built yet \
                 (issue 27 item 1); use --model sorscher, or `explorer grid train` for the \
                 LSTM in the game's box",
            ));
        }
        other => {
            return Err(usage(format!(
                "--model {other}: unknown network; use --model sorscher"
            )));
        }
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
    Ok(())
}

/// The model to train: the run's own with `--resume`, else a new one (refusing a folder
/// that holds a run). The folder's lock is held.
fn open_model(args: &ArenaArgs, file: &Path) -> Result<ArenaModel> {
    if args.resume {
        return ArenaModel::load(file).map_err(|e| usage(e.to_string()));
    }
    if file.exists() {
        return Err(usage(format!(
            "{} already holds a run; continue it with --resume or choose another --out",
            args.out.display()
        )));
    }
    ArenaModel::new(args.config(), args.seed).map_err(|e| usage(e.to_string()))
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
    let mut model = open_model(&args, &file)?;
    let opts = ArenaTrainOptions {
        steps: args.steps,
        out: file,
        time_limit_s: args.max_minutes.map(|m| m * 60.0),
    };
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
        train(&mut model, &opts, |m, _| {
            if m.curve.len() > points {
                points = m.curve.len();
                let p = &m.curve[points - 1];
                eprintln!(
                    "step {}: loss {:.4}, 60° > 0.3: {:.1} %, > 0.8: {:.1} % (shuffled maps \
                     > 0.3: {:.1} %), {:.0} s",
                    p.step,
                    p.loss,
                    100.0 * p.share_03,
                    100.0 * p.share_08,
                    100.0 * p.shuffled_03,
                    p.wall_s
                );
                if let Err(e) = write_atomic(&out.join("curve.csv"), curve_csv(m).as_bytes()) {
                    eprintln!("warning: curve.csv not written: {e}");
                }
            }
        })
        .map(|s| (s, model))
    })
    .map_err(|e| anyhow::anyhow!(e.to_string()))?;
    let (summary, model) = summary.map_err(|e| anyhow::anyhow!(e.to_string()))?;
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
    explorer_learn::training::trainer::with_threads(args.threads, || report(&model, &args.out))
        .map_err(|e| anyhow::anyhow!(e.to_string()))?
}

/// Writes the curve, the results table (JSON and Markdown) and the pictures into `dir`.
fn report(model: &ArenaModel, dir: &Path) -> Result<()> {
    write_atomic(&dir.join("curve.csv"), curve_csv(model).as_bytes())?;
    let f = final_scores(model)?;
    let json = serde_json::to_string_pretty(&f.results)?;
    write_atomic(&dir.join("results.json"), json.as_bytes())?;
    let md = f.results.markdown();
    write_atomic(&dir.join("results.md"), md.as_bytes())?;
    let title = format!(
        "Sorscher RNN, {} units, step {}",
        model.config.units, model.steps
    );
    top_units_picture(&f.maps, &f.trained, &title, &dir.join("top_units.png"))?;
    histogram_picture(
        &f.trained,
        (&f.untrained, &f.shuffled),
        &title,
        &dir.join("grid_scores.png"),
    )?;
    print!("{md}");
    eprintln!("wrote {}", dir.display());
    Ok(())
}
