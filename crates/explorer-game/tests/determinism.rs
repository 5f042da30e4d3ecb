//! Determinism (SPEC §15): the same seed and actions give bit-identical results, a batch
//! of n environments equals n single environments, and threads do not matter.

use explorer_game::{
    Env, GameConfig, Level, ResetOptions, RewardKind, SpawnRule, StepInfo, VecEnv,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn actions(seed: u64, n: usize) -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)])
        .collect()
}

/// A game where episodes end often (wins near the start), to exercise resets.
fn busy_config(level: Level) -> GameConfig {
    GameConfig {
        spawn: SpawnRule::Distance {
            min_km: 0.2,
            max_km: 1.0,
        },
        bodies: explorer_game::Bodies::REFERENCE,
        ..GameConfig::new(level, RewardKind::Facing)
    }
}

fn trajectory(
    config: &GameConfig,
    seed: u64,
    steps: usize,
) -> Vec<(Vec<f32>, f64, bool, bool, StepInfo)> {
    let mut env = Env::new(config).unwrap();
    env.reset(ResetOptions::seeded(seed)).unwrap();
    let mut out = Vec::new();
    for a in actions(seed ^ 0xabc, steps) {
        let t = env.step(a).unwrap();
        out.push((t.obs.to_vec(), t.reward, t.terminated, t.truncated, t.info));
        if t.terminated || t.truncated {
            env.reset(ResetOptions::default()).unwrap();
        }
    }
    out
}

#[test]
fn the_same_seed_gives_identical_trajectories() {
    for level in Level::ALL {
        let config = busy_config(level);
        let steps = level.max_steps() as usize + 500;
        let a = trajectory(&config, 5, steps);
        let b = trajectory(&config, 5, steps);
        // Compare bit patterns, so that even NaN (there should be none) would be caught.
        let bits = |t: &[(Vec<f32>, f64, bool, bool, StepInfo)]| -> Vec<u64> {
            t.iter()
                .flat_map(|(o, r, _, _, i)| {
                    o.iter().map(|v| v.to_bits() as u64).chain([
                        r.to_bits(),
                        i.q.to_bits(),
                        i.dist.to_bits(),
                    ])
                })
                .collect()
        };
        assert_eq!(bits(&a), bits(&b));
        assert_eq!(
            a.iter().map(|t| t.4).collect::<Vec<_>>(),
            b.iter().map(|t| t.4).collect::<Vec<_>>()
        );
        let c = trajectory(&config, 6, steps);
        assert_ne!(bits(&a), bits(&c), "another seed differs");
        assert!(
            a.iter().any(|t| t.2 || t.3),
            "episodes end and reset at level {level}"
        );
    }
}

#[test]
fn a_batch_equals_single_environments_with_seeds_seed_plus_i() {
    let config = busy_config(Level::L1);
    let n = 7;
    let seed = 40;
    let mut batch = VecEnv::new(&config, n, seed, 1).unwrap();
    let mut singles: Vec<Env> = (0..n)
        .map(|i| {
            let mut e = Env::new(&config).unwrap();
            e.reset(ResetOptions::seeded(seed + i as u64)).unwrap();
            e
        })
        .collect();
    for (i, e) in singles.iter().enumerate() {
        assert_eq!(&batch.obs()[i * 9..(i + 1) * 9], e.observation());
    }
    let all = actions(1, 2000 * n);
    let mut finished = 0;
    for step in 0..2000 {
        let acts = &all[step * n..(step + 1) * n];
        batch.step(acts).unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            let t = e.step(acts[i]).unwrap();
            assert_eq!(batch.rewards()[i].to_bits(), t.reward.to_bits());
            assert_eq!(batch.terminated()[i], t.terminated);
            assert_eq!(batch.truncated()[i], t.truncated);
            if t.terminated || t.truncated {
                finished += 1;
                // Same-step autoreset: the finished episode's last observation and info
                // stay available; obs() already holds the new episode's first one.
                assert_eq!(batch.final_obs(i).unwrap(), &t.obs[..]);
                assert_eq!(batch.final_info(i).unwrap(), &t.info);
                assert!(batch.final_info(i).unwrap().episode.is_some());
                let (first, reset_info) = e.reset(ResetOptions::default()).unwrap();
                assert_eq!(&batch.obs()[i * 9..(i + 1) * 9], &first[..]);
                assert_eq!(batch.infos()[i], reset_info);
            } else {
                assert!(batch.final_obs(i).is_none() && batch.final_info(i).is_none());
                assert_eq!(&batch.obs()[i * 9..(i + 1) * 9], &t.obs[..]);
                assert_eq!(batch.infos()[i], t.info);
            }
        }
    }
    assert!(finished > 20, "only {finished} episodes finished");
}

#[test]
fn one_thread_equals_two_threads() {
    let config = busy_config(Level::L0);
    let n = 33;
    let mut one = VecEnv::new(&config, n, 3, 1).unwrap();
    let mut two = VecEnv::new(&config, n, 3, 2).unwrap();
    let all = actions(2, 600 * n);
    for step in 0..600 {
        let acts = &all[step * n..(step + 1) * n];
        one.step(acts).unwrap();
        two.step(acts).unwrap();
        assert_eq!(one.obs(), two.obs());
        assert_eq!(one.rewards(), two.rewards());
        assert_eq!(one.terminated(), two.terminated());
        assert_eq!(one.infos(), two.infos());
        for i in 0..n {
            assert_eq!(one.final_obs(i), two.final_obs(i));
        }
    }
}

#[test]
fn batch_errors_leave_every_environment_unchanged() {
    let config = GameConfig::default();
    let mut batch = VecEnv::new(&config, 4, 0, 1).unwrap();
    batch.step(&[[0.1, 0.2]; 4]).unwrap();
    let before = batch.obs().to_vec();
    let states: Vec<_> = batch.envs().iter().map(|e| *e.state()).collect();
    let err = batch
        .step(&[[0.0, 0.0], [0.0, 0.0], [f64::NAN, 0.0], [0.0, 0.0]])
        .unwrap_err();
    assert!(err.to_string().contains("environment 2"), "{err}");
    assert!(
        batch
            .step(&[[0.0, 0.0]; 3])
            .unwrap_err()
            .to_string()
            .contains("3 actions for 4")
    );
    assert_eq!(batch.obs(), &before[..]);
    assert_eq!(
        batch.envs().iter().map(|e| *e.state()).collect::<Vec<_>>(),
        states
    );
    assert!(VecEnv::new(&config, 0, 0, 1).is_err());
}

#[test]
fn baseline_results_do_not_depend_on_threads() {
    use explorer_game::{RandomAgent, play_episodes};
    let config = busy_config(Level::L0);
    let one = play_episodes(&config, 40, 9, 1, |_, rng| RandomAgent::new(rng), || {}).unwrap();
    let two = play_episodes(&config, 40, 9, 2, |_, rng| RandomAgent::new(rng), || {}).unwrap();
    assert_eq!(one, two);
}
