//! `explorer report DIR`: Table 3 (ours, and ours beside the paper's) and Figures 7–8 from
//! the finished cells of an experiment folder (`explorer_protocol::report` draws them); the
//! cells still missing are named.

use anyhow::Result;
use clap::Args;
use explorer_protocol::experiment::{self, CellStatus};
use explorer_protocol::spec::ExperimentSpec;
use std::path::PathBuf;

/// Options of `explorer report`.
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The experiment folder (`explorer experiment --out DIR`).
    dir: PathBuf,
    /// Also take finished cells from these JSON-lines files of cell summaries (a report's
    /// `cells.jsonl`, e.g. committed from another folder planned with the same settings):
    /// rows of this experiment's unfinished cells join the table; a row of an experiment
    /// with other settings is refused.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    cells: Vec<PathBuf>,
}

/// Run `explorer report`: print the files written, then say which cells are missing.
pub fn run(args: ReportArgs) -> Result<()> {
    let report = explorer_protocol::report::write_report(&args.dir, &args.cells)?;
    for path in &report.files {
        println!("{}", path.display());
    }
    if !args.cells.is_empty() {
        eprintln!(
            "{} cells taken from {} file(s){}",
            report.imported.len(),
            args.cells.len(),
            match report.outside {
                0 => String::new(),
                n => format!("; {n} rows of cells outside this experiment left out"),
            }
        );
    }
    if !report.unfinished.is_empty() {
        let spec = ExperimentSpec::load(&args.dir)?;
        let cells = spec.cells();
        let missing: Vec<String> = report
            .unfinished
            .iter()
            .map(|c| {
                let s = experiment::status(&args.dir, c);
                if s == CellStatus::Started {
                    format!("{} (started)", c.id())
                } else {
                    c.id()
                }
            })
            .collect();
        eprintln!(
            "{} of {} cells are not finished yet, and not in the report: {}",
            missing.len(),
            cells.len(),
            missing.join(", ")
        );
    }
    Ok(())
}
