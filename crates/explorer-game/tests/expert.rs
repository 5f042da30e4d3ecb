//! The scripted Expert: it finds and rams the station far more often than the Random agent,
//! with either body preset, and it is deterministic.

use explorer_game::{
    Baseline, Bodies, Env, Expert, GameConfig, Level, Policy, RandomAgent, Rates, ResetOptions,
    play_episodes,
};

fn rates(config: &GameConfig, expert: bool, episodes: u64) -> Rates {
    let settings = config.resolve().unwrap();
    let played = play_episodes(
        config,
        episodes,
        11,
        2,
        |_, rng| {
            if expert {
                Baseline::Expert(Expert::new(&settings))
            } else {
                Baseline::Random(RandomAgent::new(rng))
            }
        },
        || {},
    )
    .unwrap();
    Rates::of(&played)
}

#[test]
fn expert_wins_most_episodes_at_level_0_with_table1_bodies() {
    let config = GameConfig::default();
    let expert = rates(&config, true, 200);
    let random = rates(&config, false, 200);
    assert!(
        expert.wr >= 0.9,
        "Expert WR {} (Random {})",
        expert.wr,
        random.wr
    );
    assert!(random.wr < 0.05, "Random WR {}", random.wr);
}

#[test]
fn expert_wins_most_episodes_at_level_3_with_reference_bodies() {
    let config = GameConfig {
        level: Level::from_index(3).unwrap(),
        bodies: Bodies::REFERENCE,
        ..GameConfig::default()
    };
    let expert = rates(&config, true, 60);
    assert!(expert.wr >= 0.9, "Expert WR {}", expert.wr);
}

#[test]
fn expert_from_the_observation_flies_like_expert_from_the_state() {
    // `act` reads pos/vel from the (f32) observation, `act_in` from the state: both must
    // win the same episode.
    let config = GameConfig::default();
    let settings = config.resolve().unwrap();
    for via_obs in [false, true] {
        let mut env = Env::new(&config).unwrap();
        env.reset(ResetOptions::seeded(5)).unwrap();
        let mut expert = Expert::new(&settings);
        let won = loop {
            let a = if via_obs {
                expert.act(env.observation(), env.info())
            } else {
                expert.act_in(&env)
            };
            let t = env.step(a).unwrap();
            if let Some(e) = t.info.episode {
                break e.outcome == explorer_game::Outcome::Win;
            }
        };
        assert!(won, "via_obs = {via_obs}");
    }
}

#[test]
fn expert_is_deterministic() {
    let config = GameConfig::default();
    let a = rates(&config, true, 30);
    let b = rates(&config, true, 30);
    assert_eq!(a, b);
}
