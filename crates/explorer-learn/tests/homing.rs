//! Learning tests on the game's homing task (issues 3 and 4): level 0, `facing` reward (R′,
//! Eq. 9), the UCAV spawned 1–2.5 km from the station, and the recipe's learner-side win bonus
//! (+200 on the ramming step: under R′ with γ = 0.99 circling the station facing it pays as
//! much as ramming it, issue 13). Each learner, trained through `session::train` with a fixed
//! seed on a budget of well under 2 minutes on 2 cores, must reach a test win rate at least 5
//! times the Random agent's on the same 200 episodes.

use explorer_game::{GameConfig, Level, RewardKind, SpawnRule};
use explorer_learn::LearnError;
use explorer_learn::adapters::game::{GameEnv, LearnerSide};
use explorer_learn::preset::{Algo, AlgoConfig, Preset};
use explorer_learn::training::eval::{self, EvalSummary};
use explorer_learn::training::session;
use explorer_learn::training::trainer::{self, TrainOptions};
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

/// Training episodes (about 45–90 s each on one core), or `HOMING_EPISODES`. The
/// `standard` PPO (SB3's structure: 16,384 steps per update, one gradient clip over both
/// networks) learns homing more slowly per sample than the `fast` one: 13 % for `fast` after
/// 2,000 episodes, 0 % for `standard` after 2,000 (seed 3, docs/RESULTS.md). At 4,000 it won
/// 22.5 % with the `gemm` crate's bits and 3 % with our kernel's (session 10: at that budget
/// the run is on the edge of learning to ram; it tracks 92.5 % of the games), 32.5 % at 6,000.
fn episodes(algo: Algo, preset: Preset) -> u64 {
    let default = match (algo, preset) {
        (Algo::Sac, _) => 100,
        (Algo::Ddpg | Algo::Td3, _) => 200,
        (Algo::PpoClip | Algo::PpoKl, Preset::Standard) => 6000,
        (Algo::PpoClip | Algo::PpoKl, _) => 2000,
        (Algo::A3c, _) => 1500,
    };
    std::env::var("HOMING_EPISODES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn learn(algo: Algo, preset: Preset) -> (EvalSummary, EvalSummary) {
    let mut cfg = AlgoConfig::preset(algo, preset);
    if preset == Preset::Standard {
        // SB3's own 64-unit networks: a third of the preset's training time.
        *cfg.hidden_mut() = vec![64, 64];
    }
    if let AlgoConfig::A3c(a) = &mut cfg {
        a.workers = 1;
    }
    let mut env = GameEnv::new(&homing()).unwrap();
    let random = EvalSummary::of(&eval::evaluate_random(&mut env, 200, 77).unwrap());
    let out = std::env::temp_dir().join(format!(
        "explorer-homing-{}-{algo}-{}",
        std::process::id(),
        preset.name()
    ));
    let opts = TrainOptions {
        episodes: episodes(algo, preset),
        seed: 3,
        checkpoint_every: 0,
        out: out.clone(),
        resume: false,
        stop_after: None,
        time_limit_s: None,
        max_steps: None,
    };
    let side = LearnerSide {
        win_bonus: 200.0,
        ..LearnerSide::default()
    };
    let make_env = |_slot: usize| {
        GameEnv::new(&homing())
            .map(|e| e.with_learner_side(&side))
            .map_err(|e| LearnError::config("game", e.to_string()))
    };
    let t = Instant::now();
    let s = trainer::with_threads(1, || {
        session::train(&make_env, &cfg, &opts, &mut |r| {
            if r.episode % 20 == 19 {
                eprintln!(
                    "{algo} ep {} steps {} {:?} {:.1}s",
                    r.episode, r.total_steps, r.report.outcome, r.wall_s
                )
            }
        })
        .unwrap()
    })
    .unwrap();
    let train_s = t.elapsed().as_secs_f64();
    let mut agent = session::load_agent(&cfg, 9, 2, &out).unwrap();
    let trained =
        EvalSummary::of(&eval::evaluate_agent(&mut env, agent.as_mut(), 200, 77).unwrap());
    eprintln!(
        "{algo}: {} episodes, {} steps, {} updates in {train_s:.1}s (eval {:.1}s); trained {trained:?}; random {random:?}",
        s.episodes,
        s.total_steps,
        s.updates,
        t.elapsed().as_secs_f64() - train_s
    );
    let _ = std::fs::remove_dir_all(&out);
    (trained, random)
}

fn check(algo: Algo) {
    check_preset(algo, Preset::Fast);
}

fn check_preset(algo: Algo, preset: Preset) {
    let (trained, random) = learn(algo, preset);
    assert!(
        trained.wr >= 5.0 * random.wr.max(0.005),
        "{algo} ({}) {trained:?} vs Random {random:?}",
        preset.name()
    );
}

#[test]
fn sac_learns_homing() {
    check(Algo::Sac);
}

#[test]
fn ddpg_learns_homing() {
    check(Algo::Ddpg);
}

#[test]
fn td3_learns_homing() {
    check(Algo::Td3);
}

#[test]
fn ppo_clip_learns_homing() {
    check(Algo::PpoClip);
}

/// Stable-Baselines3's structure and settings (fixed-length rollouts over 8 environments, one
/// Adam and one gradient clip over both networks, SB3's 64-unit networks).
#[test]
fn ppo_clip_standard_learns_homing() {
    check_preset(Algo::PpoClip, Preset::Standard);
}

#[test]
fn ppo_kl_learns_homing() {
    check(Algo::PpoKl);
}

#[test]
fn a3c_learns_homing() {
    check(Algo::A3c);
}
