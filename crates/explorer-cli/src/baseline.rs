//! `explorer baseline`: the paper's Random agent over many episodes.

use anyhow::Result;
use clap::Args;
use explorer_game::{ObsSpec, RandomAgent, Rates, play_episodes};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use crate::game_args::GameArgs;
use crate::usage::usage;

/// Options of `explorer baseline`.
#[derive(Args, Debug)]
pub struct BaselineArgs {
    #[command(flatten)]
    game: GameArgs,
    /// Number of episodes (the paper's test set has 2,500).
    #[arg(long, default_value_t = 2500)]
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

/// A 95 % Wilson score interval for a proportion.
pub fn wilson_interval(successes: f64, n: f64) -> (f64, f64) {
    if n == 0.0 {
        return (0.0, 0.0);
    }
    let z = 1.96f64;
    let p = successes / n;
    let denom = 1.0 + z * z / n;
    let centre = (p + z * z / (2.0 * n)) / denom;
    let half = z * ((p * (1.0 - p) + z * z / (4.0 * n)) / n).sqrt() / denom;
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Run `explorer baseline`.
pub fn run(args: BaselineArgs) -> Result<()> {
    if args.episodes == 0 {
        return Err(usage("--episodes must be at least 1"));
    }
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if threads == 0 {
        return Err(usage("--threads must be at least 1"));
    }
    let config = args.game.config(ObsSpec::paper());
    let bar = ProgressBar::new(args.episodes);
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} episodes, {per_sec}, ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message("Random agent");
    let episodes = play_episodes(
        &config,
        args.episodes,
        args.seed,
        threads,
        |_, rng| RandomAgent::new(rng),
        || bar.inc(1),
    )?;
    bar.finish_and_clear();
    let r = Rates::of(&episodes);
    if args.json {
        let out = json!({
            "wr": r.wr,
            "tr": r.tr,
            "miss": r.miss,
            "mean_steps": r.mean_steps,
            "bha": r.bha,
            "mar": r.mar,
            "facing": r.facing,
            "mean_return": r.mean_return,
            "episodes": r.episodes,
            "seed": args.seed,
            "level": args.game.level.index(),
            "reward": args.game.reward.name(),
            "bodies": args.game.bodies_name(),
            "collision": args.game.collision.to_string(),
        });
        println!("{out}");
    } else {
        let n = r.episodes as f64;
        let (wl, wh) = wilson_interval(r.wr * n, n);
        let (tl, th) = wilson_interval(r.tr * n, n);
        println!(
            "Random agent: level {}, reward {}, bodies {}, collision {}, {} episodes from seed {}",
            args.game.level,
            args.game.reward,
            args.game.bodies_name(),
            args.game.collision,
            r.episodes,
            args.seed
        );
        println!(
            "  WR          {:6.2} %   (95 % CI {:.2}–{:.2} %)",
            100.0 * r.wr,
            100.0 * wl,
            100.0 * wh
        );
        println!(
            "  TR          {:6.2} %   (95 % CI {:.2}–{:.2} %)",
            100.0 * r.tr,
            100.0 * tl,
            100.0 * th
        );
        println!("  miss        {:6.2} %", 100.0 * r.miss);
        println!("  mean steps  {:8.1}", r.mean_steps);
        println!("  BHA         {:8.4}   (mean behaviour angle / π)", r.bha);
        println!("  MAR         {:8.4}   (Eq. 23, ζ = T/40)", r.mar);
    }
    Ok(())
}
