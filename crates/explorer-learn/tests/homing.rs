//! Learning tests on the game's homing task (issue 3): level 0, `facing` reward (R′, Eq. 9),
//! the UCAV spawned 1–2.5 km from the station. Each learner, trained with a fixed seed on a
//! budget of well under 2 minutes on 2 cores, must reach a test win rate at least 5 times
//! the Random agent's on the same 200 episodes.

use explorer_game::{GameConfig, Level, RewardKind, SpawnRule};
use explorer_learn::common::stream_rng;
use explorer_learn::game::GameEnv;
use explorer_learn::nn::Devices;
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::runner::{self, EvalSummary, TrainOptions};
use std::time::Instant;

fn homing() -> GameConfig {
    GameConfig {
        spawn: SpawnRule::Distance {
            min_km: 1.0,
            max_km: 2.5,
        },
        ..GameConfig::new(Level::L0, RewardKind::Facing)
    }
}

/// Training episodes: SAC 100, DDPG 200 (about 45 s each on one core), or `HOMING_EPISODES`.
fn episodes(algo: Algo) -> u64 {
    let default = match algo {
        Algo::Sac => 100,
        Algo::Ddpg => 200,
    };
    std::env::var("HOMING_EPISODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn learn(algo: Algo) -> (EvalSummary, EvalSummary) {
    let cfg = AlgoConfig::preset(algo, Preset::Fast);
    let mut env = GameEnv::new(&homing()).unwrap();
    let random = EvalSummary::of(&runner::evaluate_random(&mut env, 200, 77).unwrap());
    let out = std::env::temp_dir().join(format!("explorer-homing-{}-{algo:?}", std::process::id()));
    let mut agent = cfg.build(9, 2, stream_rng(3, 0), Devices::flex()).unwrap();
    let mut memory = cfg.off_policy().unwrap().memory(9, 2);
    let opts = TrainOptions {
        episodes: episodes(algo),
        seed: 3,
        checkpoint_every: 0,
        out: out.clone(),
        resume: false,
        stop_after: None,
        time_limit_s: None,
    };
    let t = Instant::now();
    let s = runner::with_threads(1, || {
        runner::train(
            &mut env,
            agent.as_mut(),
            &mut memory,
            cfg.off_policy().unwrap(),
            &opts,
            |r| {
                if r.episode % 10 == 9 {
                    eprintln!(
                        "{algo:?} ep {} steps {} {:?} {:.1}s",
                        r.episode, r.total_steps, r.report.outcome, r.wall_s
                    )
                }
            },
        )
        .unwrap()
    })
    .unwrap();
    let train_s = t.elapsed().as_secs_f64();
    let trained =
        EvalSummary::of(&runner::evaluate_agent(&mut env, agent.as_mut(), 200, 77).unwrap());
    eprintln!(
        "{algo:?}: {} episodes, {} steps, {} updates in {train_s:.1}s (eval {:.1}s); trained {trained:?}; random {random:?}",
        s.episodes,
        s.total_steps,
        s.updates,
        t.elapsed().as_secs_f64() - train_s
    );
    let _ = std::fs::remove_dir_all(&out);
    (trained, random)
}

#[test]
fn sac_learns_homing() {
    let (trained, random) = learn(Algo::Sac);
    assert!(
        trained.wr >= 5.0 * random.wr.max(0.005),
        "SAC {trained:?} vs Random {random:?}"
    );
}

#[test]
fn ddpg_learns_homing() {
    let (trained, random) = learn(Algo::Ddpg);
    assert!(
        trained.wr >= 5.0 * random.wr.max(0.005),
        "DDPG {trained:?} vs Random {random:?}"
    );
}
