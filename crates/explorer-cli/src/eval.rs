//! `explorer eval`: the frozen policy of a training run (its deterministic action) on fresh
//! test episodes: WR, TR, miss, MAR, BHA, mean steps. `--json` prints one object with the
//! keys of `explorer baseline --json`.

use anyhow::Result;
use clap::Args;
use explorer_learn::common::stream_rng;
use explorer_learn::game::GameEnv;
use explorer_learn::nn::Devices;
use explorer_learn::runner::{self, EvalSummary};
use serde_json::json;
use std::path::PathBuf;

use crate::baseline::wilson_interval;
use crate::train::{RunConfig, learn_err};
use crate::usage::usage;

/// Options of `explorer eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Training run folder (written by `explorer train`).
    #[arg(long)]
    run: PathBuf,
    /// Test episodes (the paper's test set has 2,500).
    #[arg(long, default_value_t = 2500)]
    episodes: u64,
    /// Seed of the test episodes.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Threads for the tensor kernels.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Play the Random agent (uniform actions) on the same test episodes instead of the
    /// trained policy, for a like-for-like baseline.
    #[arg(long)]
    random: bool,
}

/// Run `explorer eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    if args.episodes == 0 {
        return Err(usage("--episodes must be at least 1"));
    }
    if args.threads == 0 {
        return Err(usage("--threads must be at least 1"));
    }
    let cfg = RunConfig::load(&args.run)?;
    let mut env = GameEnv::new(&cfg.game)?;
    let obs_dim = explorer_learn::env::Environment::obs_dim(&env);
    let mut agent = cfg
        .learn
        .build(obs_dim, 2, stream_rng(cfg.seed, 0), Devices::flex())
        .map_err(learn_err)?;
    let trained_episodes = runner::load_agent(&args.run, agent.as_mut()).map_err(learn_err)?;
    let reports = runner::with_threads(args.threads, || {
        if args.random {
            runner::evaluate_random(&mut env, args.episodes, args.seed)
        } else {
            runner::evaluate_agent(&mut env, agent.as_mut(), args.episodes, args.seed)
        }
    })
    .map_err(learn_err)?
    .map_err(learn_err)?;
    let r = EvalSummary::of(&reports);
    let game = &cfg.game;
    let bodies = game.bodies.preset_name().unwrap_or("custom");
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
            "level": game.level.index(),
            "reward": game.reward.name(),
            "bodies": bodies,
            "collision": game.collision.to_string(),
            "algo": if args.random { json!("random") } else { json!(cfg.learn.algo()) },
            "preset": cfg.preset,
            "trained_episodes": trained_episodes,
        });
        println!("{out}");
    } else {
        let n = r.episodes as f64;
        let (wl, wh) = wilson_interval(r.wr * n, n);
        let (tl, th) = wilson_interval(r.tr * n, n);
        let who = if args.random {
            "Random agent".to_string()
        } else {
            format!("{:?}", cfg.learn.algo())
        };
        println!(
            "{} ({:?} preset, {} training episodes): level {}, reward {}, bodies {}, {} test episodes from seed {}",
            who,
            cfg.preset,
            trained_episodes,
            game.level,
            game.reward,
            bodies,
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
