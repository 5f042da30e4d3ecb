//! `explorer baseline`: the paper's Random agent (or the scripted Expert) over many episodes.

use anyhow::Result;
use clap::Args;
use explorer_game::{Baseline, Expert, ObsSpec, RandomAgent, Rates, play_episodes};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use crate::game_args::GameArgs;
use crate::rates_report::{print_rates, rates_json};
use crate::usage::{check_threads, usage};

/// Options of `explorer baseline`.
#[derive(Args, Debug)]
pub struct BaselineArgs {
    #[command(flatten)]
    game: GameArgs,
    /// Who plays: `random` (the paper's Random agent) or `expert` (the scripted Expert).
    #[arg(long, default_value = "random")]
    policy: String,
    /// Number of episodes (the paper's test set has 2,500).
    #[arg(long, default_value_t = 2500, value_parser = crate::usage::held_episodes)]
    episodes: u64,
    /// Seed: episode k is played with game seed SEED + k.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
}

/// Run `explorer baseline`.
pub fn run(args: BaselineArgs) -> Result<()> {
    if args.episodes == 0 {
        return Err(usage("--episodes must be at least 1"));
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    check_threads("--threads", threads)?;
    let config = args.game.config(ObsSpec::paper());
    let settings = config.resolve()?;
    let (name, expert) = match args.policy.as_str() {
        "random" => ("Random agent", false),
        "expert" => ("Expert", true),
        other => {
            return Err(usage(format!(
                "--policy {other}: expected `random` or `expert` (trained agents: `explorer eval`)"
            )));
        }
    };
    let bar = ProgressBar::new(args.episodes);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} episodes, {per_sec}, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(name);
    let episodes = play_episodes(
        &config,
        args.episodes,
        args.seed,
        threads,
        |_, rng| {
            if expert {
                Baseline::Expert(Expert::new(&settings))
            } else {
                Baseline::Random(RandomAgent::new(rng))
            }
        },
        || bar.inc(1),
    )?;
    bar.finish_and_clear();
    let r = Rates::of(&episodes);
    if args.json {
        let mut out = rates_json(&r);
        for (key, value) in [
            ("policy", json!(args.policy)),
            ("seed", json!(args.seed)),
            ("level", json!(args.game.level.index())),
            ("reward", json!(args.game.reward.name())),
            ("bodies", json!(args.game.bodies_name())),
            ("collision", json!(args.game.collision.to_string())),
        ] {
            out.insert(key.to_string(), value);
        }
        let out = serde_json::Value::Object(out);
        println!("{out}");
    } else {
        println!(
            "{name}: level {}, reward {}, bodies {}, collision {}, {} episodes from seed {}",
            args.game.level,
            args.game.reward,
            args.game.bodies_name(),
            args.game.collision,
            r.episodes,
            args.seed
        );
        print_rates(&r);
    }
    Ok(())
}
