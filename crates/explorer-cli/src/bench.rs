//! `explorer bench`: throughput measurements.

use anyhow::Result;
use clap::{Args, Subcommand};
use explorer_game::ObsSpec;
use explorer_game::bench::measure_env;
use serde_json::json;

use crate::game_args::GameArgs;
use crate::usage::usage;

/// `explorer bench` subcommands.
#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Steps per second of the batch environment with random actions (observation,
    /// reward and info included).
    Env(EnvBenchArgs),
}

/// Options of `explorer bench env`.
#[derive(Args, Debug)]
pub struct EnvBenchArgs {
    #[command(flatten)]
    game: GameArgs,
    /// Observation blocks: `paper` or a list of pos, vel, target, track, time, search, goal.
    #[arg(long, default_value = "paper")]
    obs: String,
    /// Number of environments in the batch.
    #[arg(long, default_value_t = 256)]
    envs: usize,
    /// Threads stepping the batch.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Measuring time in seconds (after a short warm-up).
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Run an `explorer bench` subcommand.
pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Env(args) => env(args),
    }
}

fn env(args: EnvBenchArgs) -> Result<()> {
    if args.envs == 0 || args.envs > crate::usage::MAX_ENVS {
        return Err(usage(format!(
            "--envs {}: give 1 to {} environments (about 1 KB each)",
            args.envs,
            crate::usage::MAX_ENVS
        )));
    }
    crate::usage::check_threads("--threads", args.threads)?;
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 86_400.0) {
        return Err(usage(
            "--seconds must be a positive number of seconds, at most 86400 (a day)",
        ));
    }
    let obs = ObsSpec::parse(&args.obs)
        .map_err(|e| usage(format!("--obs {}: {}", args.obs, e.message)))?;
    let config = args.game.config(obs);
    let r = measure_env(&config, args.envs, args.threads, args.seconds)?;
    let (rate, steps, elapsed) = (r.steps_per_second, r.steps, r.seconds);
    if args.json {
        println!(
            "{}",
            json!({
                "steps_per_second": rate,
                "steps_per_second_per_thread": rate / args.threads as f64,
                "ns_per_step": 1e9 / rate,
                "envs": args.envs,
                "threads": args.threads,
                "seconds": elapsed,
                "steps": steps,
                "level": args.game.level.index(),
                "reward": args.game.reward.name(),
            })
        );
    } else {
        println!(
            "{:.3} M steps/s ({:.3} M/s per thread, {:.0} ns per step) — {} envs, {} thread(s), level {}, {:.1} s",
            rate / 1e6,
            rate / 1e6 / args.threads as f64,
            1e9 / rate,
            args.envs,
            args.threads,
            args.game.level,
            elapsed
        );
    }
    Ok(())
}
