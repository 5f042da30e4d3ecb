//! `explorer bench`: throughput measurements.

use anyhow::Result;
use clap::{Args, Subcommand};
use explorer_game::{GameConfig, ObsSpec, VecEnv};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use std::time::{Duration, Instant};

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

/// Number of distinct random action sets cycled through (generated before timing).
const ACTION_TABLE: usize = 64;

/// Run an `explorer bench` subcommand.
pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Env(args) => env(args),
    }
}

fn env(args: EnvBenchArgs) -> Result<()> {
    if args.envs == 0 || args.threads == 0 {
        return Err(usage("--envs and --threads must be at least 1"));
    }
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        return Err(usage("--seconds must be a positive number"));
    }
    let config: GameConfig = args.game.config(ObsSpec::paper());
    let mut batch = VecEnv::new(&config, args.envs, 0, args.threads)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let table: Vec<Vec<[f64; 2]>> = (0..ACTION_TABLE)
        .map(|_| {
            (0..args.envs)
                .map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)])
                .collect()
        })
        .collect();
    let mut k = 0usize;
    let mut step_for = |batch: &mut VecEnv, time: Duration| -> Result<u64> {
        let start = Instant::now();
        let mut iterations = 0u64;
        while start.elapsed() < time {
            for _ in 0..16 {
                batch.step(&table[k % ACTION_TABLE])?;
                k += 1;
                iterations += 1;
            }
        }
        Ok(iterations)
    };
    step_for(
        &mut batch,
        Duration::from_secs_f64((args.seconds * 0.1).min(0.5)),
    )?;
    let start = Instant::now();
    let iterations = step_for(&mut batch, Duration::from_secs_f64(args.seconds))?;
    let elapsed = start.elapsed().as_secs_f64();
    let steps = iterations * args.envs as u64;
    let rate = steps as f64 / elapsed;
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
