//! `explorer eval`: the frozen policy of a training run (its deterministic action) on fresh
//! test episodes: WR, TR, miss, MAR, BHA, mean steps. `--json` prints one object with the
//! keys of `explorer baseline --json`.

use anyhow::Result;
use clap::Args;
use explorer_game::Rates;
use explorer_learn::eval::EvalSummary;
use explorer_learn::session;
use serde_json::json;
use std::path::PathBuf;

use crate::rates_report::{print_rates, rates_json};
use crate::train::learn_err;
use crate::usage::{check_threads, usage};
use explorer_protocol::run_config::RunConfig;

/// Options of `explorer eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    /// Training run folder (written by `explorer train`).
    #[arg(long)]
    run: PathBuf,
    /// Test episodes (the paper's test set has 2,500).
    #[arg(long, default_value_t = 2500, value_parser = crate::usage::held_episodes)]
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
    /// Sample the trained policy's actions as in training (its exploration: noise or a
    /// stochastic policy, from the agent's saved generator) instead of its deterministic
    /// action. A diagnostic; the paper's test uses the deterministic policy.
    #[arg(long, conflicts_with = "random")]
    explore: bool,
    /// Play the scripted Expert on the same test episodes (the run's game, every cycle)
    /// instead of the trained policy: the like-for-like yardstick for the win rate and the
    /// steps to a win.
    #[arg(long, conflicts_with_all = ["random", "explore", "last_checkpoint"])]
    expert: bool,
    /// Also write every test episode to this CSV file (index, game seed, outcome, steps,
    /// return, MAR, BHA, steps in radar range, closest distance); `explorer render --policy
    /// RUN --seed GAME_SEED` replays one.
    #[arg(long, value_name = "FILE")]
    episodes_csv: Option<PathBuf>,
    /// Evaluate the run's last checkpoint instead of its kept policy (`policy/`, the best on
    /// validation games); a diagnostic, said so in the output.
    #[arg(long, conflicts_with = "random")]
    last_checkpoint: bool,
}

/// Run `explorer eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    if args.episodes == 0 {
        return Err(usage("--episodes must be at least 1"));
    }
    check_threads("--threads", args.threads)?;
    if let Some(path) = &args.episodes_csv {
        crate::usage::check_output_file("--episodes-csv", path)?;
    }
    let cfg = RunConfig::load(&args.run)?;
    let grid_model = crate::grid::run_grid_model(&args.run, cfg.grid)?;
    let mut env = explorer_protocol::env::TrainEnv::new(&cfg.game, grid_model.as_ref(), &cfg.side)?;
    let obs_dim = explorer_learn::env::Environment::obs_dim(&env);
    let load = if args.last_checkpoint {
        session::load_last_checkpoint
    } else {
        session::load_agent
    };
    let mut agent = if args.expert {
        None
    } else {
        Some(load(&cfg.learn, obs_dim, 2, &args.run).map_err(learn_err)?)
    };
    let trained_episodes =
        explorer_learn::run_folder::trained_episodes(&args.run).map_err(learn_err)?;
    let policy_episode = if args.last_checkpoint {
        eprintln!(
            "--last-checkpoint: evaluating the last checkpoint (episode {trained_episodes}), \
             not the run's kept policy"
        );
        trained_episodes
    } else {
        session::selected_episode(&args.run).unwrap_or(trained_episodes)
    };
    let reports = explorer_learn::trainer::with_threads(args.threads, || {
        if args.random {
            explorer_learn::eval::evaluate_random(&mut env, args.episodes, args.seed)
        } else if let Some(agent) = agent.as_mut() {
            explorer_learn::eval::evaluate_agent_with(
                &mut env,
                agent.as_mut(),
                args.explore,
                args.episodes,
                args.seed,
            )
        } else {
            Ok(expert_on_test_games(&cfg.game, args.episodes, args.seed))
        }
    })
    .map_err(learn_err)?
    .map_err(learn_err)?;
    if let Some(path) = &args.episodes_csv {
        let mut csv = String::from(
            "episode,game_seed,outcome,steps,return,mar,bha,steps_in_range,min_distance_km\n",
        );
        for (j, r) in reports.iter().enumerate() {
            csv.push_str(&format!(
                "{j},{},{},{},{},{},{},{},{}\n",
                explorer_learn::eval::eval_game_seed(args.seed, j as u64),
                r.outcome.name(),
                r.steps,
                r.episode_return,
                r.mean_accumulated_reward,
                r.bha,
                r.steps_in_range,
                r.min_distance
            ));
        }
        crate::files::write_atomic(path, csv.as_bytes())?;
    }
    let r = as_rates(&EvalSummary::of(&reports));
    let game = &cfg.game;
    let bodies = game.bodies.preset_name().unwrap_or("custom");
    if args.json {
        let mut out = rates_json(&r);
        for (key, value) in [
            ("seed", json!(args.seed)),
            ("level", json!(game.level.index())),
            ("reward", json!(game.reward.name())),
            ("bodies", json!(bodies)),
            ("collision", json!(game.collision.to_string())),
            (
                "algo",
                if args.random {
                    json!("random")
                } else if args.expert {
                    json!("expert")
                } else {
                    json!(cfg.learn.algo())
                },
            ),
            ("preset", json!(cfg.preset)),
            ("trained_episodes", json!(trained_episodes)),
            ("policy_episode", json!(policy_episode)),
            ("explore", json!(args.explore)),
            ("last_checkpoint", json!(args.last_checkpoint)),
        ] {
            out.insert(key.to_string(), value);
        }
        let out = serde_json::Value::Object(out);
        println!("{out}");
    } else {
        let who = if args.random {
            "Random agent".to_string()
        } else if args.expert {
            "Expert".to_string()
        } else if args.explore {
            format!("{} (exploring)", cfg.learn.algo())
        } else {
            cfg.learn.algo().to_string()
        };
        let kept = if args.last_checkpoint {
            ", its last checkpoint (--last-checkpoint)".to_string()
        } else if policy_episode == trained_episodes {
            String::new()
        } else {
            format!(", the policy of episode {policy_episode} kept on validation games")
        };
        println!(
            "{} ({:?} preset, {} training episodes{kept}): level {}, reward {}, bodies {}, {} test episodes from seed {}",
            who,
            cfg.preset,
            trained_episodes,
            game.level,
            game.reward,
            bodies,
            r.episodes,
            args.seed
        );
        print_rates(&r);
    }
    Ok(())
}

/// The scripted Expert on test episodes `0..episodes` of seed `seed`: the games a trained
/// policy meets in `explorer eval` (the same game seeds, so the same spawns), played every
/// cycle on the game itself.
fn expert_on_test_games(
    game: &explorer_game::GameConfig,
    episodes: u64,
    seed: u64,
) -> Vec<explorer_game::EpisodeSummary> {
    let settings = std::sync::Arc::new(game.resolve().expect("a loaded run's game resolves"));
    let mut env = explorer_game::Env::from_settings(settings.clone());
    let mut expert = explorer_game::Expert::new(&settings);
    (0..episodes)
        .map(|j| {
            let game_seed = explorer_learn::eval::eval_game_seed(seed, j);
            env.reset(explorer_game::ResetOptions::seeded(game_seed))
                .expect("a spawn drawn from the spawn rule is always valid");
            explorer_game::play_episode(&mut env, &mut expert)
        })
        .collect()
}

/// The learner's evaluation summary as the game's [`Rates`] (the same fields), so that both
/// `eval` and `baseline` print through one report.
fn as_rates(s: &EvalSummary) -> Rates {
    Rates {
        episodes: s.episodes,
        wr: s.wr,
        tr: s.tr,
        miss: s.miss,
        mean_steps: s.mean_steps,
        bha: s.bha,
        mar: s.mar,
        facing: s.facing,
        mean_return: s.mean_return,
    }
}
