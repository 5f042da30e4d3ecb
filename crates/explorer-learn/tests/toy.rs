//! Learning, determinism and resume on the toy homing task (fast; no game needed).

use explorer_learn::adapters::env::ToyHoming;
use explorer_learn::common::stream_rng;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::training::eval::{self, EvalSummary};
use explorer_learn::training::offpolicy::OffPolicy;
use explorer_learn::training::run_folder;
use explorer_learn::training::trainer::{self, TrainOptions};
use std::path::PathBuf;

fn toy_config(algo: Algo) -> AlgoConfig {
    let mut c = AlgoConfig::preset(algo, Preset::Fast);
    let k = c.off_policy_mut().unwrap();
    k.learning_starts = 500;
    k.train_every = 1;
    c
}

/// The options off by default: prioritized replay, observation normalisation and (DDPG)
/// Ornstein–Uhlenbeck noise.
fn optional_config(algo: Algo) -> AlgoConfig {
    let mut c = toy_config(algo);
    let k = c.off_policy_mut().unwrap();
    k.prioritized = Some(explorer_learn::common::replay::PriorityConfig::default());
    k.normalize_obs = true;
    if let AlgoConfig::Ddpg(d) = &mut c {
        d.noise = explorer_learn::common::noise::NoiseConfig::OrnsteinUhlenbeck {
            theta: 0.15,
            sigma: 0.2,
            dt: 1.0,
        };
    }
    c
}

fn run(
    algo: Algo,
    options: bool,
    episodes: u64,
    dir: &str,
    resume: bool,
    stop_after: Option<u64>,
) -> (EvalSummary, PathBuf) {
    let out = std::env::temp_dir().join(format!("explorer-toy-{}-{dir}", std::process::id()));
    if !resume {
        let _ = std::fs::remove_dir_all(&out);
    }
    let cfg = if options {
        optional_config(algo)
    } else {
        toy_config(algo)
    };
    let mut agent = cfg.build(4, 1, stream_rng(1, 0)).unwrap();
    let opts = TrainOptions {
        episodes,
        seed: 1,
        checkpoint_every: 10,
        out: out.clone(),
        resume,
        stop_after,
        time_limit_s: None,
        max_steps: None,
    };
    trainer::with_threads(1, || {
        let common = cfg.off_policy().unwrap();
        let mut family = OffPolicy::new(ToyHoming::default(), agent.as_mut(), common);
        trainer::train(&mut family, &opts, &mut |_| {}).unwrap();
    })
    .unwrap();
    let mut env = ToyHoming::default();
    let reports = eval::evaluate_agent(&mut env, agent.as_mut(), 100, 9).unwrap();
    (EvalSummary::of(&reports), out)
}

fn csv_without_wall(dir: &std::path::Path) -> String {
    let text = std::fs::read_to_string(dir.join(run_folder::METRICS_FILE)).unwrap();
    text.lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect()
}

#[test]
fn sac_and_ddpg_learn_the_toy_task() {
    let mut env = ToyHoming::default();
    let random = EvalSummary::of(&eval::evaluate_random(&mut env, 100, 9).unwrap());
    for algo in [Algo::Sac, Algo::Ddpg] {
        let (s, _) = run(algo, false, 60, &format!("learn-{algo:?}"), false, None);
        eprintln!("{algo:?}: {s:?} random {random:?}");
        assert!(
            s.wr > random.wr + 0.3,
            "{algo:?} {s:?} vs random {random:?}"
        );
    }
}

#[test]
fn same_seed_same_csv_and_resume_matches() {
    check_determinism(false);
}

#[test]
fn determinism_and_resume_with_prioritized_replay_normalisation_and_ou_noise() {
    check_determinism(true);
}

/// Two runs with one seed and one thread give the same CSV; a run stopped after 13 episodes
/// (last checkpoint at 10) and resumed gives the same CSV as an uninterrupted one.
fn check_determinism(options: bool) {
    for algo in [Algo::Sac, Algo::Ddpg] {
        let tag = format!("{algo:?}-{options}");
        let (_, a) = run(algo, options, 25, &format!("det-a-{tag}"), false, None);
        let (_, b) = run(algo, options, 25, &format!("det-b-{tag}"), false, None);
        assert_eq!(csv_without_wall(&a), csv_without_wall(&b));
        let (_, c) = run(algo, options, 25, &format!("det-c-{tag}"), false, Some(13));
        let (_, c2) = run(algo, options, 25, &format!("det-c-{tag}"), true, None);
        assert_eq!(c, c2);
        assert_eq!(csv_without_wall(&a), csv_without_wall(&c));
        for dir in [a, b, c] {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}
