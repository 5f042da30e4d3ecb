//! `explorer plot RUN... --out FILE.png`: training curves of several run folders in one
//! picture (`explorer_protocol::overlay` draws it): the seeds of one setting as a mean with a
//! band, the settings by colour, the legend naming what differs in their `config.json`.
//! Folders of TensorBoard event files (an SB3 run's) are drawn beside ours by their tags.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;

/// Options of `explorer plot`.
#[derive(Args, Debug)]
pub struct PlotArgs {
    /// Run folders (written by `explorer train`), or folders of TensorBoard event files
    /// (`events.out.tfevents.*`, in the folder or one below: another tool's runs, e.g.
    /// Stable-Baselines3's `tensorboard_log`), drawn with the same tags.
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// What to draw: win_rate (training, last 100 episodes), return, length or validation.
    #[arg(long, default_value = "win_rate")]
    metric: String,
    /// The picture to write (PNG).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
}

/// Run `explorer plot`.
pub fn run(args: PlotArgs) -> Result<()> {
    if args.out.extension().and_then(|e| e.to_str()) != Some("png") {
        return Err(crate::usage::usage(format!(
            "--out {}: the file name must end in .png",
            args.out.display()
        )));
    }
    crate::usage::check_output_file("--out", &args.out)?;
    for run in &args.runs {
        if !run.is_dir() {
            return Err(crate::usage::usage(format!(
                "{}: not a run folder (no such folder); give folders written by `explorer \
                 train` or folders of TensorBoard event files",
                run.display()
            )));
        }
    }
    explorer_protocol::overlay::write_overlay(&args.runs, &args.metric, &args.out)?;
    println!("{}", args.out.display());
    Ok(())
}
