//! `explorer eval`: the frozen policy of a training run (its deterministic action) on fresh
//! test episodes: WR, TR, miss, MAR, BHA, mean steps. `--json` prints one object with the
//! keys of `explorer baseline --json`.

use anyhow::Result;
use clap::Args;
use explorer_game::Rates;
use explorer_learn::LearnError;
use explorer_learn::adapters::env::EpisodeSummary;
use explorer_learn::common::Agent;
use explorer_learn::training::eval::EvalSummary;
use explorer_learn::training::session;
use explorer_protocol::env::TrainEnv;
use serde_json::json;
use std::path::{Path, PathBuf};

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
    check_args(&args)?;
    let cfg = RunConfig::load(&args.run)?;
    let grid_model = crate::grid::run_grid_model(&args.run, cfg.grid)?;
    let mut env = TrainEnv::new(&cfg.game, grid_model.as_ref(), &cfg.side)?;
    let obs_dim = explorer_learn::adapters::env::Environment::obs_dim(&env);
    let mut agent = load_policy(&args, &cfg, obs_dim)?;
    let episodes = PolicyEpisodes::of(&args)?;
    let reports = explorer_learn::training::trainer::with_threads(args.threads, || {
        play_test_games(&args, &cfg, &mut env, agent.as_mut())
    })
    .map_err(learn_err)?
    .map_err(learn_err)?;
    if let Some(path) = &args.episodes_csv {
        write_episodes_csv(path, args.seed, &reports)?;
    }
    let r = as_rates(&EvalSummary::of(&reports));
    if args.json {
        print_json(&args, &cfg, &episodes, &r);
    } else {
        print_table(&args, &cfg, &episodes, &r);
    }
    Ok(())
}

/// Checks the options that need no run folder: at least one test episode, the threads and
/// the `--episodes-csv` file's folder (errors exit 2).
fn check_args(args: &EvalArgs) -> Result<()> {
    if args.episodes == 0 {
        return Err(usage("--episodes must be at least 1"));
    }
    check_threads("--threads", args.threads)?;
    if let Some(path) = &args.episodes_csv {
        crate::usage::check_output_file("--episodes-csv", path)?;
    }
    Ok(())
}

/// The run's trained policy (its kept one, or with `--last-checkpoint` its last
/// checkpoint's); none with `--expert`.
fn load_policy(args: &EvalArgs, cfg: &RunConfig, obs_dim: usize) -> Result<Option<Box<dyn Agent>>> {
    let load = if args.last_checkpoint {
        session::load_last_checkpoint
    } else {
        session::load_agent
    };
    Ok(if args.expert {
        None
    } else {
        Some(load(&cfg.learn, obs_dim, 2, &args.run).map_err(learn_err)?)
    })
}

/// Which of a run's policies is evaluated.
struct PolicyEpisodes {
    /// The episodes the run has trained.
    trained: u64,
    /// The episode whose policy is evaluated: the one kept on validation games, the last
    /// checkpoint's (`--last-checkpoint`, said so on stderr) or, in a run without
    /// validation, the last.
    policy: u64,
}

impl PolicyEpisodes {
    /// The trained and evaluated episodes of `--run`'s folder.
    fn of(args: &EvalArgs) -> Result<Self> {
        let trained =
            explorer_learn::training::run_folder::trained_episodes(&args.run).map_err(learn_err)?;
        let policy = if args.last_checkpoint {
            eprintln!(
                "--last-checkpoint: evaluating the last checkpoint (episode {trained}), \
                 not the run's kept policy"
            );
            trained
        } else {
            session::selected_episode(&args.run).unwrap_or(trained)
        };
        Ok(PolicyEpisodes { trained, policy })
    }
}

/// Plays the test episodes with the Random agent (`--random`), the trained `agent`, or
/// else the scripted Expert.
fn play_test_games(
    args: &EvalArgs,
    cfg: &RunConfig,
    env: &mut TrainEnv,
    agent: Option<&mut Box<dyn Agent>>,
) -> Result<Vec<EpisodeSummary>, LearnError> {
    if args.random {
        explorer_learn::training::eval::evaluate_random(env, args.episodes, args.seed)
    } else if let Some(agent) = agent {
        explorer_learn::training::eval::evaluate_agent_with(
            env,
            agent.as_mut(),
            args.explore,
            args.episodes,
            args.seed,
        )
    } else {
        Ok(expert_on_test_games(&cfg.game, args.episodes, args.seed))
    }
}

/// Writes one CSV row per test episode (`--episodes-csv`), atomically: its index, game seed,
/// outcome, steps, return, MAR, BHA, steps in radar range and closest distance.
fn write_episodes_csv(path: &Path, seed: u64, reports: &[EpisodeSummary]) -> Result<()> {
    let mut csv = String::from(
        "episode,game_seed,outcome,steps,return,mar,bha,steps_in_range,min_distance_km\n",
    );
    for (j, r) in reports.iter().enumerate() {
        csv.push_str(&format!(
            "{j},{},{},{},{},{},{},{},{}\n",
            explorer_learn::training::eval::eval_game_seed(seed, j as u64),
            r.outcome.name(),
            r.steps,
            r.episode_return,
            r.mean_accumulated_reward,
            r.bha,
            r.steps_in_range,
            r.min_distance
        ));
    }
    crate::files::write_atomic(path, csv.as_bytes())
}

/// The name of the `--bodies` preset of the run's game, or `custom`.
fn bodies_name(cfg: &RunConfig) -> &'static str {
    cfg.game.bodies.preset_name().unwrap_or("custom")
}

/// Prints the rates `r` as one JSON object with the keys of `explorer baseline --json`, the
/// run's game and learner, and which policy played.
fn print_json(args: &EvalArgs, cfg: &RunConfig, episodes: &PolicyEpisodes, r: &Rates) {
    let game = &cfg.game;
    let mut out = rates_json(r);
    for (key, value) in [
        ("seed", json!(args.seed)),
        ("level", json!(game.level.index())),
        ("reward", json!(game.reward.name())),
        ("bodies", json!(bodies_name(cfg))),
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
        ("trained_episodes", json!(episodes.trained)),
        ("policy_episode", json!(episodes.policy)),
        ("explore", json!(args.explore)),
        ("last_checkpoint", json!(args.last_checkpoint)),
    ] {
        out.insert(key.to_string(), value);
    }
    let out = serde_json::Value::Object(out);
    println!("{out}");
}

/// Prints a line saying who played which policy on which game, then the rates `r` as a
/// table.
fn print_table(args: &EvalArgs, cfg: &RunConfig, episodes: &PolicyEpisodes, r: &Rates) {
    let game = &cfg.game;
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
    } else if episodes.policy == episodes.trained {
        String::new()
    } else {
        format!(
            ", the policy of episode {} kept on validation games",
            episodes.policy
        )
    };
    println!(
        "{} ({:?} preset, {} training episodes{kept}): level {}, reward {}, bodies {}, {} test episodes from seed {}",
        who,
        cfg.preset,
        episodes.trained,
        game.level,
        game.reward,
        bodies_name(cfg),
        r.episodes,
        args.seed
    );
    print_rates(r);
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
            let game_seed = explorer_learn::training::eval::eval_game_seed(seed, j);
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
