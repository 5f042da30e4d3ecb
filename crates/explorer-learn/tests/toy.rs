//! Learning, determinism and resume on the toy homing task (fast; no game needed).

use explorer_learn::common::stream_rng;
use explorer_learn::env::ToyHoming;
use explorer_learn::nn::Devices;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::runner::{self, EvalSummary, TrainOptions};
use std::path::PathBuf;

fn toy_config(algo: Algo) -> AlgoConfig {
    let mut c = AlgoConfig::preset(algo, Preset::Fast);
    let k = c.common_mut();
    k.learning_starts = 500;
    k.train_every = 1;
    c
}

fn run(
    algo: Algo,
    episodes: u64,
    dir: &str,
    resume: bool,
    stop_after: Option<u64>,
) -> (EvalSummary, PathBuf) {
    let out = std::env::temp_dir().join(format!("explorer-toy-{}-{dir}", std::process::id()));
    if !resume {
        let _ = std::fs::remove_dir_all(&out);
    }
    let cfg = toy_config(algo);
    let mut env = ToyHoming::default();
    let mut agent = cfg.build(4, 1, stream_rng(1, 0), Devices::flex()).unwrap();
    let mut memory = cfg.common().memory(4, 1);
    let opts = TrainOptions {
        episodes,
        seed: 1,
        checkpoint_every: 10,
        out: out.clone(),
        resume,
        stop_after,
        time_limit_s: None,
    };
    runner::with_threads(1, || {
        runner::train(
            &mut env,
            agent.as_mut(),
            &mut memory,
            cfg.common(),
            &opts,
            |_| {},
        )
        .unwrap();
    })
    .unwrap();
    let reports = runner::evaluate_agent(&mut env, agent.as_mut(), 100, 9).unwrap();
    (EvalSummary::of(&reports), out)
}

fn csv_without_wall(dir: &std::path::Path) -> String {
    let text = std::fs::read_to_string(dir.join(runner::METRICS_FILE)).unwrap();
    text.lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
        .collect()
}

#[test]
fn sac_and_ddpg_learn_the_toy_task() {
    let mut env = ToyHoming::default();
    let random = EvalSummary::of(&runner::evaluate_random(&mut env, 100, 9).unwrap());
    for algo in [Algo::Sac, Algo::Ddpg] {
        let (s, _) = run(algo, 60, &format!("learn-{algo:?}"), false, None);
        eprintln!("{algo:?}: {s:?} random {random:?}");
        assert!(
            s.wr > random.wr + 0.3,
            "{algo:?} {s:?} vs random {random:?}"
        );
    }
}

#[test]
fn same_seed_same_csv_and_resume_matches() {
    for algo in [Algo::Sac, Algo::Ddpg] {
        let (_, a) = run(algo, 25, &format!("det-a-{algo:?}"), false, None);
        let (_, b) = run(algo, 25, &format!("det-b-{algo:?}"), false, None);
        assert_eq!(csv_without_wall(&a), csv_without_wall(&b));
        // A "killed" run: stops after 13 episodes (last checkpoint at 10), then resumes.
        let (_, c) = run(algo, 25, &format!("det-c-{algo:?}"), false, Some(13));
        let (_, c2) = run(algo, 25, &format!("det-c-{algo:?}"), true, None);
        assert_eq!(c, c2);
        assert_eq!(csv_without_wall(&a), csv_without_wall(&c));
    }
}
