//! The folder of an experiment: create it (or only plan it), continue it, tell where every
//! cell stands, and run cells in parallel on this machine. Any scheduler may run the cells
//! instead — one [`crate::cell::run_cell`] per cell, in any order, on any machine that sees
//! (or later receives) the cell's folder — because a cell depends on nothing but the spec.
//!
//! Layout of an experiment folder:
//! - `experiment.json`: the settings ([`ExperimentSpec`]; a resume continues exactly these);
//! - `plan.txt`: every cell's key, one per line, in the order of Table 3;
//! - `cells/<key>/`: one folder per cell ([`crate::cell`]);
//! - `table3.md`, `summary.json`, `fig7.png|svg`, `fig8.png|svg`: the report
//!   ([`crate::report`]).

use crate::cell::{CELL_FILE, CellOutcome, CellProgress, cell_dir, run_cell};
use crate::spec::{Cell, EXPERIMENT_FILE, ExperimentOptions, ExperimentSpec};
use crate::{ProtocolError, Result, write_atomic, write_json_atomic};
use explorer_learn::training::checkpoint::find_checkpoint;
use explorer_learn::training::run_folder::CHECKPOINT_DIR;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// The cell list of an experiment folder.
pub const PLAN_FILE: &str = "plan.txt";

/// Creates the experiment folder `out` for `spec`: `experiment.json` and `plan.txt`. An
/// existing experiment is refused (continue it with [`open`]).
pub fn create(out: &Path, spec: &ExperimentSpec) -> Result<()> {
    if out.join(EXPERIMENT_FILE).exists() {
        return Err(ProtocolError::usage(format!(
            "{} already holds an experiment: add --resume to continue it, or choose another --out",
            out.display()
        )));
    }
    write_json_atomic(&out.join(EXPERIMENT_FILE), spec)?;
    write_plan(out, spec)
}

/// Writes `plan.txt`: every cell's key, one per line.
fn write_plan(out: &Path, spec: &ExperimentSpec) -> Result<()> {
    let keys: String = spec.cells().iter().map(|c| c.id() + "\n").collect();
    write_atomic(&out.join(PLAN_FILE), keys.as_bytes())
}

/// Opens the experiment in `out` to continue it. With `options`, those that contradict the
/// stored settings are refused by name (options that repeat them are fine).
pub fn open(out: &Path, options: Option<&ExperimentOptions>) -> Result<ExperimentSpec> {
    let spec = ExperimentSpec::load(out)?;
    if let Some(o) = options {
        let named = spec.conflicts(o)?;
        if !named.is_empty() {
            return Err(ProtocolError::usage(format!(
                "{} cannot change an experiment on --resume (its experiment.json is kept); \
                 start a new experiment in another --out to try other settings",
                named.join(", ")
            )));
        }
    }
    if !out.join(PLAN_FILE).exists() {
        write_plan(out, &spec)?;
    }
    Ok(spec)
}

/// Where a cell stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellStatus {
    /// Finished: its `cell.json` is written, and running it again changes nothing.
    Finished,
    /// Training started (a checkpoint exists): running it resumes.
    Started,
    /// Not started.
    Todo,
}

impl CellStatus {
    /// `finished`, `started` or `todo`.
    pub fn name(self) -> &'static str {
        match self {
            CellStatus::Finished => "finished",
            CellStatus::Started => "started",
            CellStatus::Todo => "todo",
        }
    }
}

/// The status of `cell` in the experiment folder `out`.
pub fn status(out: &Path, cell: &Cell) -> CellStatus {
    let dir = cell_dir(out, cell);
    if dir.join(CELL_FILE).exists() {
        CellStatus::Finished
    } else if find_checkpoint(&dir.join("run").join(CHECKPOINT_DIR)).is_some() {
        CellStatus::Started
    } else {
        CellStatus::Todo
    }
}

/// What the cells' runner tells its caller (a progress display).
pub trait Observer: Sync {
    /// A cell starts; the returned callback sees its progress.
    fn started(&self, cell: &Cell) -> Box<dyn FnMut(&CellProgress) + Send + '_>;
    /// A cell ended (finished, stopped by the deadline, or failed).
    fn ended(&self, cell: &Cell, result: &Result<CellOutcome>);
}

/// An [`Observer`] that shows nothing.
pub struct Quiet;

impl Observer for Quiet {
    fn started(&self, _: &Cell) -> Box<dyn FnMut(&CellProgress) + Send + '_> {
        Box::new(|_| {})
    }
    fn ended(&self, _: &Cell, _: &Result<CellOutcome>) {}
}

/// What [`run_cells`] did.
#[derive(Debug, Default)]
pub struct RunSummary {
    /// Cells finished in this session.
    pub finished: usize,
    /// Cells the deadline left unfinished.
    pub stopped: usize,
    /// Cells that failed, with their errors.
    pub failures: Vec<(Cell, String)>,
}

/// Runs `cells` of the experiment in `out`, `jobs` at a time on this machine, until each is
/// finished, has failed, or `deadline` has passed (cells not started by then are left as
/// they are). A failing cell does not stop the others.
pub fn run_cells(
    out: &Path,
    spec: &ExperimentSpec,
    cells: &[Cell],
    jobs: usize,
    deadline: Option<Instant>,
    observer: &dyn Observer,
) -> RunSummary {
    let next = AtomicUsize::new(0);
    let summary = Mutex::new(RunSummary::default());
    let lock = || summary.lock().unwrap_or_else(|e| e.into_inner());
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1).min(cells.len()) {
            scope.spawn(|| {
                while let Some(cell) = cells.get(next.fetch_add(1, Ordering::SeqCst)) {
                    if deadline.is_some_and(|d| Instant::now() >= d) {
                        lock().stopped += 1;
                        continue;
                    }
                    let mut progress = observer.started(cell);
                    let result = run_cell(spec, cell, out, deadline, &mut *progress);
                    drop(progress);
                    observer.ended(cell, &result);
                    let mut s = lock();
                    match result {
                        Ok(CellOutcome::Finished(_)) => s.finished += 1,
                        Ok(CellOutcome::Stopped) => s.stopped += 1,
                        Err(e) => s.failures.push((*cell, e.to_string())),
                    }
                }
            });
        }
    });
    summary.into_inner().unwrap_or_else(|e| e.into_inner())
}
