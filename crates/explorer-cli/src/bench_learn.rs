//! `explorer bench-learn`: throughput of the learners (updates/s, achieved GFLOP/s next to
//! the backend's bare matrix-multiply rate, and training steps/s on a dummy environment).

use anyhow::Result;
use clap::Args;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::training::bench;
use serde_json::json;

use crate::train::learn_err;
use crate::usage::usage;

/// Options of `explorer bench-learn`.
#[derive(Args, Debug)]
pub struct BenchLearnArgs {
    /// Learning algorithm (the names of the learner registry).
    #[arg(long, default_value = "sac", help = format!(
        "Learning algorithm: {}", explorer_learn::registry::names()
    ))]
    algo: String,
    /// Preset the settings start from: paper or fast.
    #[arg(long, default_value = "paper")]
    preset: String,
    /// Observation width (518 = the paper's grid observation, 9 = `paper`).
    #[arg(long, default_value_t = 518, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    obs_dim: usize,
    /// Override the hidden widths, comma-separated (e.g. `256` or `64,64`).
    #[arg(long)]
    hidden: Option<String>,
    /// Override the batch size (PPO: the minibatch size).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=10_000_000))]
    batch: Option<usize>,
    /// PPO: exactly this many actor and critic passes per batch, without the KL early stop
    /// (for like-for-like comparisons).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
    epochs: Option<usize>,
    /// A3C worker threads (default: the preset's, one per core).
    #[arg(long)]
    workers: Option<usize>,
    /// Threads for the tensor kernels.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Gradient updates to time.
    #[arg(long, default_value_t = 200, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(0..=10_000_000))]
    updates: usize,
    /// Dummy-environment episodes (400 steps each) to time for steps/s; 0 skips it. PPO:
    /// batches of `episodes_per_batch` episodes; A3C: episodes of a whole run.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(0..=1_000_000))]
    episodes: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// Run `explorer bench-learn`.
pub fn run(args: BenchLearnArgs) -> Result<()> {
    if args.updates == 0 || args.obs_dim == 0 {
        return Err(usage("--updates and --obs-dim must be at least 1"));
    }
    crate::usage::check_threads("--threads", args.threads)?;
    if let Some(w) = args.workers {
        crate::usage::check_threads("--workers", w)?;
    }
    let algo: Algo = args.algo.parse().map_err(learn_err)?;
    let preset: Preset = args.preset.parse().map_err(learn_err)?;
    let mut cfg = AlgoConfig::preset(algo, preset);
    apply_overrides(&args, &mut cfg)?;
    cfg.validate().map_err(learn_err)?;
    if !algo.is_off_policy() {
        return on_policy(&args, &mut cfg);
    }
    off_policy(&args, algo, preset, &mut cfg)
}

/// Replaces the preset's hidden widths, batch size, PPO epochs and A3C workers with the
/// options given; an option the learner has no use for is refused (exit 2).
fn apply_overrides(args: &BenchLearnArgs, cfg: &mut AlgoConfig) -> Result<()> {
    if let Some(h) = &args.hidden {
        *cfg.hidden_mut() = h
            .split(',')
            .map(|w| w.trim().parse::<usize>())
            .collect::<Result<_, _>>()
            .map_err(|_| {
                usage(format!(
                    "--hidden: expected widths like `256` or `64,64`, got `{h}`"
                ))
            })?;
    }
    if let Some(b) = args.batch {
        if let Some(p) = cfg.ppo_mut() {
            p.minibatch_size = Some(b);
        } else {
            cfg.off_policy_mut()
                .ok_or_else(|| usage("--batch applies to every learner but a3c (whose updates are its n-step rollouts)"))?
                .batch_size = b;
        }
    }
    if let Some(e) = args.epochs {
        let p = cfg
            .ppo_mut()
            .ok_or_else(|| usage("--epochs applies to ppo-kl and ppo-clip"))?;
        (p.actor_epochs, p.critic_epochs, p.target_kl) = (e, e, None);
    }
    match (cfg, args.workers) {
        (AlgoConfig::A3c(a), Some(w)) => a.workers = w,
        (_, None) => {}
        _ => return Err(usage("--workers applies to a3c only")),
    }
    Ok(())
}

/// `bench-learn` for the off-policy learners: updates per second (and their share of the
/// bare matrix-multiply rate) and, with `--episodes`, training steps per second.
fn off_policy(
    args: &BenchLearnArgs,
    algo: Algo,
    preset: Preset,
    cfg: &mut AlgoConfig,
) -> Result<()> {
    let hidden = cfg.hidden_mut().clone();
    let cfg = &*cfg;
    let batch = cfg.off_policy().map_or(0, |c| c.batch_size);
    let first = *hidden.first().expect("validated");
    let dir = std::env::temp_dir().join(format!("explorer-bench-learn-{}", std::process::id()));
    let (upd, mm, train) =
        explorer_learn::training::trainer::with_threads(args.threads, || -> Result<_> {
            let upd = bench::bench_updates(cfg, args.obs_dim, args.updates).map_err(learn_err)?;
            let mm = bench::bench_matmul(batch, args.obs_dim + 2, first, 50);
            let train = if args.episodes > 0 {
                Some(
                    bench::bench_training(cfg, args.obs_dim, args.episodes, &dir)
                        .map_err(learn_err)?,
                )
            } else {
                None
            };
            Ok((upd, mm, train))
        })
        .map_err(learn_err)??;
    let _ = std::fs::remove_dir_all(&dir);
    let share = upd.gflops / mm;
    if args.json {
        println!(
            "{}",
            json!({
                "algo": algo, "preset": preset, "obs_dim": args.obs_dim, "hidden": hidden,
                "batch": batch, "threads": args.threads,
                "updates_per_s": upd.updates_per_s, "update_gflops": upd.gflops,
                "flops_per_update": upd.flops_per_update,
                "matmul_gflops": mm, "share_of_matmul": share,
                "train_steps_per_s": train.as_ref().map(|t| t.steps_per_s),
            })
        );
    } else {
        println!(
            "{algo:?} ({preset:?} preset) obs {} hidden {hidden:?} batch {batch}, {} thread(s)",
            args.obs_dim, args.threads
        );
        println!(
            "  updates/s        {:8.1}   ({:.1} GFLOP/s, {:.3} GFLOP per update)",
            upd.updates_per_s,
            upd.gflops,
            upd.flops_per_update / 1e9
        );
        println!(
            "  matmul           {:8.1} GFLOP/s   ([{batch}, {}] × [{}, {first}]); update reaches {:.0} %",
            mm,
            args.obs_dim + 2,
            args.obs_dim + 2,
            100.0 * share
        );
        if let Some(t) = train {
            println!(
                "  training steps/s {:8.1}   (dummy env, one update per step)",
                t.steps_per_s
            );
        }
    }
    Ok(())
}

/// `bench-learn` for PPO and A3C: samples per second on dummy environments.
fn on_policy(args: &BenchLearnArgs, cfg: &mut AlgoConfig) -> Result<()> {
    let dir = std::env::temp_dir().join(format!("explorer-bench-learn-{}", std::process::id()));
    let rounds = args.episodes.max(1);
    let r = explorer_learn::training::trainer::with_threads(args.threads, || {
        bench::bench_on_policy(cfg, args.obs_dim, rounds, &dir)
    })
    .map_err(learn_err)?
    .map_err(learn_err)?;
    let _ = std::fs::remove_dir_all(&dir);
    let algo = cfg.algo();
    let hidden = cfg.hidden_mut().clone();
    let (minibatch, envs, workers) = match cfg {
        AlgoConfig::PpoKl(c) => (c.ppo.minibatch_size, Some(c.ppo.episodes_per_batch), None),
        AlgoConfig::PpoClip(c) => (c.ppo.minibatch_size, Some(c.ppo.episodes_per_batch), None),
        AlgoConfig::A3c(c) => (None, None, Some(c.resolved_workers())),
        _ => (None, None, None),
    };
    if args.json {
        println!(
            "{}",
            json!({
                "algo": algo, "obs_dim": args.obs_dim, "hidden": hidden,
                "minibatch": minibatch, "envs": envs, "workers": workers,
                "threads": args.threads, "samples": r.samples,
                "collect_steps_per_s": r.collect_steps_per_s,
                "update_samples_per_s": r.update_samples_per_s,
                "train_steps_per_s": r.steps_per_s,
            })
        );
    } else {
        println!(
            "{algo} obs {} hidden {hidden:?} minibatch {minibatch:?} envs {envs:?} workers {workers:?}, {} thread(s), {} samples",
            args.obs_dim, args.threads, r.samples
        );
        if let (Some(c), Some(u)) = (r.collect_steps_per_s, r.update_samples_per_s) {
            println!("  collection       {c:10.0} samples/s");
            println!("  update           {u:10.0} samples/s");
        }
        println!("  training         {:10.0} samples/s", r.steps_per_s);
    }
    Ok(())
}
