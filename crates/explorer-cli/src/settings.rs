//! `explorer settings`: every setting of a learner — its name for `--set`, its type and
//! range, its value in a preset and what it does — read from the learner's own settings
//! struct (`explorer_learn::settings`).

use crate::train::learn_err;
use anyhow::Result;
use explorer_learn::preset::{Algo, Preset};

/// Options of `explorer settings`.
#[derive(clap::Args, Debug)]
pub struct SettingsArgs {
    /// The learner.
    #[arg(long, default_value = "ppo-clip", help = format!(
        "The learner: {} [default: ppo-clip]",
        explorer_learn::registry::names()
    ))]
    algo: String,
    /// The preset whose values are shown: paper (Table 2), fast or standard.
    #[arg(long, default_value = "fast")]
    preset: String,
    /// Print one JSON array of {name, type, value, doc} instead of a table.
    #[arg(long)]
    json: bool,
}

/// Run `explorer settings`.
pub fn run(args: SettingsArgs) -> Result<()> {
    let algo: Algo = args.algo.parse().map_err(learn_err)?;
    let preset: Preset = args.preset.parse().map_err(learn_err)?;
    if args.json {
        let rows: Vec<serde_json::Value> = explorer_learn::settings::settings(algo, preset)
            .into_iter()
            .map(|s| {
                serde_json::json!({"name": s.name, "type": s.kind, "value": s.value, "doc": s.doc})
            })
            .collect();
        println!("{}", serde_json::Value::Array(rows));
    } else {
        print!("{}", explorer_learn::settings::table(algo, preset));
    }
    Ok(())
}
