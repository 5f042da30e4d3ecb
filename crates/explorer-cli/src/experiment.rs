//! `explorer experiment`: the protocol of §5.3 over a grid of cells (the library
//! `explorer_protocol` runs it; this module holds the options and the progress bars).
//!
//! Three ways to run an experiment folder:
//! - `explorer experiment [options] --out DIR` runs every cell here, `--jobs` at a time, and
//!   writes the report;
//! - `--plan` writes `experiment.json` and `plan.txt` (every cell's key) and runs nothing;
//! - `--out DIR --cell KEY` runs exactly one cell of an existing folder (a finished cell is
//!   left alone, a half-done one resumes), for any scheduler that runs cells on its own;
//!   `explorer report DIR` then merges whatever cells are finished.

use anyhow::{Result, bail};
use clap::Args;
use explorer_protocol::cell::{CellOutcome, CellProgress};
use explorer_protocol::experiment::{self, CellStatus, Observer};
use explorer_protocol::spec::{Cell, ExperimentOptions, ExperimentSpec};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;

use crate::recipe::RecipeArgs;

/// Options of `explorer experiment`.
#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// Levels to run, comma-separated (0–3) [default: 0,1,2,3].
    #[arg(long)]
    levels: Option<String>,
    /// Reward functions: distance (R), facing (R′), pure (R″), comma-separated [default:
    /// distance,facing,pure].
    #[arg(long)]
    rewards: Option<String>,
    /// Players: random, expert and the learners of the registry [default: the paper's
    /// Table 3, random,expert,ddpg,sac,a3c,ppo-kl,ppo-clip].
    #[arg(long, help = format!(
        "Players: random, expert and the learners ({}) [default: the paper's Table 3, \
         random,expert,ddpg,sac,a3c,ppo-kl,ppo-clip]",
        explorer_learn::registry::names()
    ))]
    algos: Option<String>,
    /// Episodes per cell (the paper: 10,000) [default: 10000].
    #[arg(long, value_parser = crate::usage::held_episodes)]
    episodes: Option<u64>,
    /// Of which the first this many train (the paper: 7,500); the rest test [default: 7500].
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=crate::usage::MAX_HELD_EPISODES))]
    train: Option<u64>,
    /// The learners' environment and settings: paper (the paper's protocol: every cycle,
    /// the `paper` observation, no bonus) or ours (our recipe, as `explorer train`'s
    /// default). Options given below override it [default: paper].
    #[arg(long)]
    recipe: Option<String>,
    #[command(flatten)]
    recipe_args: RecipeArgs,
    /// Replace one of the learners' preset settings, NAME=VALUE (repeatable; every learner
    /// of the experiment must have it), e.g. `--set gamma=0.99`.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    settings: Vec<String>,
    /// Body sizes: table1 (60 m cylinders) or reference (the released game's sprites, which
    /// the paper's numbers came from) [default: table1].
    #[arg(long)]
    bodies: Option<String>,
    /// Ramming test: swept or discrete [default: swept].
    #[arg(long)]
    collision: Option<String>,
    /// Seeds, comma-separated (one cell per seed) [default: 1].
    #[arg(long)]
    seeds: Option<String>,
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
    /// Write the experiment's settings and its cell list (`plan.txt`) into --out and run
    /// nothing: any scheduler can then run the cells with `--cell`.
    #[arg(long, conflicts_with_all = ["resume", "cell"])]
    plan: bool,
    /// Run exactly this cell (a key of the folder's `plan.txt`, e.g. facing-l0-ppo-clip-s1)
    /// of the experiment in --out: a finished cell is left alone, a half-done one resumes.
    #[arg(long, value_name = "KEY")]
    cell: Option<String>,
    /// A tiny version of the whole pipeline (levels 0,1, reward facing, every algorithm,
    /// 40 episodes of which 30 train, one seed) that ends within a few minutes. It sets
    /// those options itself, so giving any of them with it is refused.
    #[arg(long, conflicts_with_all = ["levels", "rewards", "algos", "episodes", "train", "seeds"])]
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
    /// A training budget per learner cell, environment steps (decisions): a learner trains
    /// for `--train` episodes or this many steps, whichever ends first, then is tested on
    /// the same test episodes. The same on every machine (unlike --train-minutes): the
    /// stated budget of a level whose 7,500 episodes do not fit.
    #[arg(long, value_parser = crate::usage::step_budget)]
    train_steps: Option<u64>,
}

impl ExperimentArgs {
    /// The experiment's options as the protocol takes them.
    fn options(&self) -> ExperimentOptions {
        ExperimentOptions {
            levels: self.levels.clone(),
            rewards: self.rewards.clone(),
            algos: self.algos.clone(),
            episodes: self.episodes,
            train: self.train,
            recipe: self.recipe.clone(),
            recipe_options: self.recipe_args.options(),
            settings: self.settings.clone(),
            bodies: self.bodies.clone(),
            collision: self.collision.clone(),
            seeds: self.seeds.clone(),
            train_minutes: self.train_minutes,
            train_steps: self.train_steps,
            quick: self.quick,
        }
    }
}

/// Run `explorer experiment`.
pub fn run(args: ExperimentArgs) -> Result<()> {
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    crate::usage::check_threads("--jobs", jobs)?;
    crate::usage::check_minutes("--max-minutes", args.max_minutes)?;
    crate::usage::check_minutes("--train-minutes", args.train_minutes)?;
    let options = args.options();
    let spec = if args.resume || args.cell.is_some() {
        experiment::open(&args.out, Some(&options))?
    } else {
        let spec = ExperimentSpec::from_options(&options)?;
        experiment::create(&args.out, &spec)?;
        spec
    };
    let deadline = args
        .max_minutes
        .map(|m| Instant::now() + std::time::Duration::from_secs_f64(m * 60.0));
    let cells = spec.cells();
    if args.plan {
        eprintln!(
            "planned {} cells in {} ({}): run each with `explorer experiment --out {} --cell \
             KEY`, then `explorer report {}`",
            cells.len(),
            args.out.display(),
            experiment::PLAN_FILE,
            args.out.display(),
            args.out.display()
        );
        return Ok(());
    }
    let finished = cells
        .iter()
        .filter(|c| experiment::status(&args.out, c) == CellStatus::Finished)
        .count();
    let todo: Vec<Cell> = match &args.cell {
        Some(key) => vec![spec.cell(key)?],
        None => cells
            .iter()
            .filter(|c| experiment::status(&args.out, c) != CellStatus::Finished)
            .copied()
            .collect(),
    };
    eprintln!(
        "experiment {}: {} cells ({} finished), {} episodes each ({} train), {} parallel",
        args.out.display(),
        cells.len(),
        finished,
        spec.episodes,
        spec.train,
        jobs.min(todo.len().max(1))
    );
    let bars = Bars::new(cells.len() as u64, finished as u64);
    let summary = experiment::run_cells(&args.out, &spec, &todo, jobs, deadline, &bars);
    bars.overall.finish_and_clear();
    if args.cell.is_none() {
        explorer_protocol::report::write_report(&args.out, &[])?;
    }
    if !summary.failures.is_empty() {
        let lines: Vec<String> = summary
            .failures
            .iter()
            .map(|(c, e)| format!("{}: {e}", c.id()))
            .collect();
        bail!("{} cell(s) failed:\n  {}", lines.len(), lines.join("\n  "));
    }
    if summary.stopped > 0 {
        eprintln!(
            "stopped by --max-minutes with {} cell(s) unfinished; continue with \
             `explorer experiment --resume --out {}`",
            summary.stopped,
            args.out.display()
        );
    }
    Ok(())
}

/// A running cell's bar, cleared when the cell ends (finished, stopped or failed).
struct CellBar(ProgressBar);

impl Drop for CellBar {
    fn drop(&mut self) {
        self.0.finish_and_clear();
    }
}

/// The progress bars: one for the experiment, one per running cell.
struct Bars {
    multi: MultiProgress,
    overall: ProgressBar,
}

impl Bars {
    fn new(cells: u64, finished: u64) -> Self {
        let multi = MultiProgress::new();
        let overall = multi.add(ProgressBar::new(cells));
        overall.set_style(
            ProgressStyle::with_template(
                "cells [{bar:30}] {pos}/{len}, elapsed {elapsed}, ETA {eta}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        overall.set_position(finished);
        Self { multi, overall }
    }
}

impl Observer for Bars {
    fn started(&self, cell: &Cell) -> Box<dyn FnMut(&CellProgress) + Send + '_> {
        let bar = self.multi.insert_before(&self.overall, ProgressBar::new(0));
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:28} [{bar:25}] {pos}/{len} episodes {msg} ETA {eta}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        bar.set_prefix(cell.id());
        let bar = CellBar(bar);
        Box::new(move |p: &CellProgress| {
            let bar = &bar.0;
            bar.set_length(p.total);
            bar.set_position(p.done);
            match p.train_wr {
                Some(wr) => bar.set_message(format!("train WR {:4.0}%", 100.0 * wr)),
                None => bar.set_message(p.phase),
            }
        })
    }

    fn ended(&self, cell: &Cell, result: &explorer_protocol::Result<CellOutcome>) {
        match result {
            Ok(CellOutcome::Finished(_)) => self.overall.inc(1),
            Ok(CellOutcome::Stopped) => {}
            Err(e) => self
                .multi
                .suspend(|| eprintln!("cell failed: {}: {e}", cell.id())),
        }
    }
}
