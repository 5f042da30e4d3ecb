//! Hand-computed whole-step cases through the public `Env` API (SPEC §5–11).

use explorer_game::{
    Bodies, CollisionMode, Env, GameConfig, InitialState, Level, MapPoint, Outcome, ResetError,
    ResetOptions, RewardKind, StepError,
};

fn env_with(config: GameConfig, ucav: MapPoint, heading: [f64; 2], station: MapPoint) -> Env {
    let mut env = Env::new(&config).unwrap();
    env.reset(ResetOptions {
        seed: Some(0),
        initial: Some(InitialState::new(ucav, heading, station)),
    })
    .unwrap();
    env
}

fn level0(collision: CollisionMode) -> GameConfig {
    GameConfig {
        collision,
        ..GameConfig::new(Level::L0, RewardKind::Facing)
    }
}

/// At level 0 the UCAV moves 300 m per cycle, more than the bodies' size: starting 150 m
/// before the station and flying straight through it, the end point is 150 m past it.
/// The swept test catches the pass, the discrete one misses it (SPEC §9).
#[test]
fn a_level0_pass_is_caught_by_the_swept_test_and_missed_by_the_discrete_one() {
    let ucav = MapPoint::new(-0.15, 0.0, 4.0);
    let station = MapPoint::new(0.0, 0.0, 4.0);
    let mut swept = env_with(level0(CollisionMode::Swept), ucav, [0.0, 0.0], station);
    let t = swept.step([0.0, 0.0]).unwrap();
    assert!(t.terminated && !t.truncated);
    assert!(t.info.collision);
    assert_eq!(t.info.bonus, 100.0);
    assert_eq!(t.info.episode.unwrap().outcome, Outcome::Win);
    assert!((t.reward - (t.info.escape + t.info.tracking + 100.0)).abs() < 1e-12);

    let mut discrete = env_with(level0(CollisionMode::Discrete), ucav, [0.0, 0.0], station);
    let t = discrete.step([0.0, 0.0]).unwrap();
    assert!(!t.terminated && !t.info.collision);
    assert!(
        (t.info.dist - 0.15).abs() < 1e-6,
        "ends 150 m past the station"
    );
    assert!(discrete.state().ucav_map.x > 0.149);
}

#[test]
fn ending_at_the_station_is_a_win_in_both_modes() {
    let ucav = MapPoint::new(-0.3, 0.0, 4.0);
    let station = MapPoint::new(0.0, 0.0, 4.0);
    for mode in [CollisionMode::Swept, CollisionMode::Discrete] {
        let mut env = env_with(level0(mode), ucav, [0.0, 0.0], station);
        assert!(env.step([0.0, 0.0]).unwrap().terminated);
    }
}

#[test]
fn reference_bodies_are_larger() {
    // 300 m abreast of the station's track: Table 1 bodies (reach 0.12 km) miss, the
    // reference bodies (0.15 + 0.225 = 0.375 km) touch.
    let ucav = MapPoint::new(-0.15, 0.3, 4.0);
    let station = MapPoint::new(0.0, 0.0, 4.0);
    let mut small = env_with(level0(CollisionMode::Swept), ucav, [0.0, 0.0], station);
    assert!(!small.step([0.0, 0.0]).unwrap().terminated);
    let big = GameConfig {
        bodies: Bodies::REFERENCE,
        ..level0(CollisionMode::Swept)
    };
    let mut big = env_with(big, ucav, [0.0, 0.0], station);
    assert!(big.step([0.0, 0.0]).unwrap().terminated);
}

#[test]
fn straight_flight_at_the_speed_cap_moves_v_max_tau_per_step() {
    for level in Level::ALL {
        let config = GameConfig::new(level, RewardKind::Distance);
        let mut env = env_with(
            config,
            MapPoint::new(-5.0, 0.0, 4.0),
            [0.0, 0.0],
            MapPoint::new(5.0, 5.0, 4.0),
        );
        let x0 = env.state().ucav_map.x;
        let t = env.step([0.0, 0.0]).unwrap();
        let moved = env.state().ucav_map.x - x0;
        assert!(
            (moved - 0.3 * level.tau()).abs() < 1e-9,
            "level {level}: moved {moved}"
        );
        assert!((env.state().ucav.velocity.length() - 0.3).abs() < 1e-12);
        assert!(t.info.step == 1 && !t.terminated && !t.truncated);
    }
}

#[test]
fn the_side_wall_stops_the_outward_velocity_and_the_aircraft_slides() {
    // Flying +x at 45° towards the east wall, 100 m from it: the step ends on the wall,
    // vx is removed and vy kept (SPEC §6); the escape penalty is −1 on the wall.
    let config = GameConfig::new(Level::L0, RewardKind::Pure);
    let heading = [std::f64::consts::FRAC_PI_4, 0.0];
    let mut env = env_with(
        config,
        MapPoint::new(7.4, 0.0, 4.0),
        heading,
        MapPoint::new(-5.0, 0.0, 4.0),
    );
    let t = env.step([0.25, 0.0]).unwrap();
    let s = env.state();
    assert!((s.ucav_map.x - 7.5).abs() < 1e-12);
    assert_eq!(s.ucav.velocity.x, 0.0);
    assert!(s.ucav.velocity.y > 0.2);
    assert!((t.info.escape + 1.0).abs() < 1e-9);
    assert!(!t.terminated, "touching a wall does not end the episode");
}

#[test]
fn episodes_truncate_at_t_and_refuse_further_steps() {
    let config = GameConfig::new(Level::L0, RewardKind::Facing);
    let mut env = env_with(
        config,
        MapPoint::new(-7.0, -7.0, 3.0),
        [0.0, 0.0],
        MapPoint::new(7.0, 7.0, 6.0),
    );
    let mut last = None;
    for step in 1..=400u32 {
        // Circle at the lateral limit in the south-west corner: never in range.
        let t = env.step([-0.5, 0.0]).unwrap();
        assert_eq!(t.info.step, step);
        assert_eq!(t.truncated, step == 400);
        assert!(!t.terminated);
        last = Some(t.info);
    }
    let summary = last.unwrap().episode.unwrap();
    assert_eq!(summary.outcome, Outcome::Miss);
    assert_eq!(summary.steps, 400);
    assert_eq!(env.step([0.0, 0.0]).unwrap_err(), StepError::EpisodeOver);
}

#[test]
fn the_optional_track_rule_ends_in_range_episodes_as_tracks() {
    let config = GameConfig {
        track_end_cycles: Some(3),
        ..GameConfig::new(Level::L0, RewardKind::Pure)
    };
    // 2 km from the station, flying across the line of sight: in range for 3 cycles.
    let mut env = env_with(
        config,
        MapPoint::new(0.0, -2.0, 4.0),
        [0.0, 0.0],
        MapPoint::new(0.0, 0.0, 4.0),
    );
    for _ in 0..2 {
        let t = env.step([0.0, 0.0]).unwrap();
        assert!(t.info.in_range && !t.terminated);
        assert_eq!(t.reward, 1.0, "pure reward in range, away from walls");
    }
    let t = env.step([0.0, 0.0]).unwrap();
    assert!(t.terminated && !t.truncated);
    assert_eq!(t.info.episode.unwrap().outcome, Outcome::Track);
}

#[test]
fn the_pdps_track_starts_on_sight_and_the_estimate_is_the_prior_without_it() {
    let config = GameConfig::new(Level::L0, RewardKind::Facing);
    let mut env = env_with(
        config.clone(),
        MapPoint::new(-7.0, 0.0, 4.0),
        [std::f64::consts::PI, 0.0],
        MapPoint::new(7.0, 0.0, 4.0),
    );
    let t = env.step([1.0, 0.0]).unwrap();
    assert!(!t.info.visible && !t.info.track);
    assert_eq!(t.info.estimate, MapPoint::new(0.0, 0.0, 4.25));
    // Facing away from the station: facing angle = 1 (π), tracking reward −1.
    assert!((t.info.facing - 1.0).abs() < 1e-6);
    assert!((t.info.tracking + 1.0).abs() < 1e-6);

    let mut env = env_with(
        config,
        MapPoint::new(-1.0, 0.0, 4.0),
        [0.0, 0.0],
        MapPoint::new(1.0, 0.0, 4.0),
    );
    let t = env.step([0.0, 0.0]).unwrap();
    assert!(t.info.visible && t.info.track);
    assert_eq!(t.info.hits, 1);
    assert!(t.info.q > 0.05 && t.info.q <= 0.25);
    // The estimate lies Q·dist from the true station.
    let s = env.state();
    assert!((s.estimate.distance(s.station) - t.info.q * t.info.dist).abs() < 1e-9);
    // Flying straight at the station: facing 0, BHA 0, tracking reward 1.
    assert!(t.info.facing < 1e-6 && t.info.bha < 1e-6);
    assert!((t.info.tracking - 1.0).abs() < 1e-6);
    // The station sees the UCAV head-on with RCS ξ_min: range 3·0.004^(1/4) ≈ 0.75 km.
    assert!((t.info.ucav_rcs - 0.004).abs() < 1e-6);
    assert!(!t.info.detected);
}

#[test]
fn bad_actions_are_refused_and_leave_the_state_unchanged() {
    let mut env = Env::new(&GameConfig::default()).unwrap();
    env.reset(ResetOptions::seeded(9)).unwrap();
    env.step([0.2, 0.1]).unwrap();
    let before = *env.state();
    let rng_before = env.rng().clone();
    let obs_before = env.observation().to_vec();
    for bad in [
        [f64::NAN, 0.0],
        [0.0, f64::INFINITY],
        [f64::NEG_INFINITY, f64::NAN],
    ] {
        let err = env.step(bad).unwrap_err();
        assert!(matches!(err, StepError::NonFiniteAction(..)));
        assert!(err.to_string().contains("not finite"));
    }
    assert_eq!(*env.state(), before);
    assert_eq!(*env.rng(), rng_before);
    assert_eq!(env.observation(), &obs_before[..]);
    // Finite values outside [−1, 1] are clipped, not refused.
    assert!(env.step([5.0, -7.0]).is_ok());
}

#[test]
fn explicit_states_outside_the_box_are_rejected() {
    let mut env = Env::new(&GameConfig::default()).unwrap();
    let inside = MapPoint::new(0.0, 0.0, 4.0);
    for (ucav, station) in [
        (MapPoint::new(7.6, 0.0, 4.0), inside),
        (inside, MapPoint::new(0.0, -8.0, 4.0)),
        (MapPoint::new(0.0, 0.0, 0.4), inside),
        (inside, MapPoint::new(0.0, 0.0, 8.1)),
        (MapPoint::new(f64::NAN, 0.0, 4.0), inside),
    ] {
        let err = env
            .reset(ResetOptions {
                seed: None,
                initial: Some(InitialState::new(ucav, [0.0, 0.0], station)),
            })
            .unwrap_err();
        assert!(matches!(err, ResetError::OutsideBox { .. }), "{err}");
        assert!(err.to_string().contains("outside the mission box"));
    }
    let bad_speed = InitialState {
        speed: Some(0.5),
        ..InitialState::new(inside, [0.0, 0.0], MapPoint::new(1.0, 1.0, 4.0))
    };
    assert!(matches!(
        env.reset(ResetOptions {
            seed: None,
            initial: Some(bad_speed)
        }),
        Err(ResetError::Motion(_))
    ));
    // Positions on the walls are inside.
    let wall = InitialState::new(
        MapPoint::new(7.5, -7.5, 8.0),
        [0.0, 0.0],
        MapPoint::new(-7.5, 7.5, 0.5),
    );
    assert!(
        env.reset(ResetOptions {
            seed: None,
            initial: Some(wall)
        })
        .is_ok()
    );
}

#[test]
fn random_spawns_respect_the_spawn_region_and_the_distance_rule() {
    let mut env = Env::new(&GameConfig::default()).unwrap();
    for seed in 0..300 {
        env.reset(ResetOptions::seeded(seed)).unwrap();
        let s = env.state();
        for p in [s.ucav_map, s.station_map] {
            assert!(p.x.abs() <= 7.2 && p.y.abs() <= 7.2 && (2.375..=6.125).contains(&p.h));
        }
        assert!((s.ucav.velocity.length() - 0.3).abs() < 1e-12);
    }
    let config = GameConfig {
        spawn: explorer_game::SpawnRule::Distance {
            min_km: 1.0,
            max_km: 2.5,
        },
        ..GameConfig::default()
    };
    let mut env = Env::new(&config).unwrap();
    for seed in 0..300 {
        let (_, info) = env.reset(ResetOptions::seeded(seed)).unwrap();
        assert!((0.999..=2.501).contains(&info.dist), "dist {}", info.dist);
    }
}

/// The `search` block points at the nearest search cell the radar has not swept, never at
/// the station, and forgets at the next episode.
#[test]
fn the_search_block_points_at_the_nearest_unswept_cell_and_forgets_at_reset() {
    use explorer_game::{ObsSpec, SearchMemory};
    let config = GameConfig {
        observation: ObsSpec::parse("pos,search").unwrap(),
        ..GameConfig::new(Level::L0, RewardKind::Facing)
    };
    // The UCAV starts over the south-west cell's centre, heading east along y = −6.
    let start = MapPoint::new(-6.0, -6.0, 4.25);
    let mut env = env_with(
        config.clone(),
        start,
        [0.0, 0.0],
        MapPoint::new(6.0, 6.0, 4.0),
    );
    assert_eq!(env.obs_dim(), 6);
    let s = env.state().searched;
    // Within 3 km of the start: cell 0 only (cells 1 and 5 are exactly 3 km away).
    assert!(s.is_searched(0) && s.count() == 1);
    // The nearest unswept centre is cell 1 (3 km east; it wins the tie with cell 5).
    let o = env.observation();
    let c = SearchMemory::centre(1);
    let expect = start.normalised_offset_to(c);
    for k in 0..3 {
        assert!((f64::from(o[3 + k]) - expect[k]).abs() < 1e-6, "{o:?}");
    }
    // Fly east: after 2 steps (600 m) cell 1 is within range; the station is never the answer.
    for _ in 0..2 {
        env.step([0.0, 0.0]).unwrap();
    }
    let s = env.state().searched;
    assert!(s.is_searched(1));
    let p = env.state().ucav_map;
    let nearest = s.nearest_unsearched(p);
    assert_ne!(nearest, SearchMemory::centre(1));
    let o = env.observation();
    let expect = p.normalised_offset_to(nearest);
    for k in 0..3 {
        assert!((f64::from(o[3 + k]) - expect[k]).abs() < 1e-6);
    }
    // A new episode starts with an empty memory (apart from where it starts).
    env.reset(ResetOptions {
        seed: Some(0),
        initial: Some(InitialState::new(
            MapPoint::new(6.0, 6.0, 4.25),
            [0.0, 0.0],
            MapPoint::new(0.0, 0.0, 4.0),
        )),
    })
    .unwrap();
    let s = env.state().searched;
    assert!(s.is_searched(24) && s.count() == 1);
}

/// The `goal` block is the `search` block until a track exists, then the `target` block.
#[test]
fn the_goal_block_searches_until_a_track_then_homes() {
    use explorer_game::ObsSpec;
    let config = GameConfig {
        observation: ObsSpec::parse("target,search,goal,track").unwrap(),
        ..GameConfig::new(Level::L0, RewardKind::Facing)
    };
    let far = env_with(
        config.clone(),
        MapPoint::new(-6.0, -6.0, 4.25),
        [0.0, 0.0],
        MapPoint::new(6.0, 6.0, 4.0),
    );
    let o = far.observation();
    assert_eq!(o[9], 0.0, "no track yet");
    assert_eq!(o[6..9], o[3..6], "goal = search without a track");
    assert_ne!(o[6..9], o[0..3]);
    let mut near = env_with(
        config,
        MapPoint::new(-1.0, 0.0, 4.0),
        [0.0, 0.0],
        MapPoint::new(1.0, 0.0, 4.0),
    );
    near.step([0.0, 0.0]).unwrap();
    let o = near.observation();
    assert_eq!(o[9], 1.0, "a track");
    assert_eq!(o[6..9], o[0..3], "goal = target with a track");
    assert_ne!(o[6..9], o[3..6]);
}

/// The `ahead` block (issue 13): with the station 2 km straight ahead and tracked, the aim
/// point is the fix on it, seen dead ahead; `fix` and `aim` give its offset, and before
/// any track `aim` points at the coverage memory's target.
#[test]
fn ahead_sees_the_fix_straight_ahead_and_aim_falls_back_to_the_coverage_target() {
    let config = GameConfig {
        observation: explorer_game::ObsSpec::parse("ahead,fix,aim,cover").unwrap(),
        ..level0(CollisionMode::Swept)
    };
    let ucav = MapPoint::new(0.0, 0.0, 4.25);
    // Far away first: no track, aim = cover.
    let env = env_with(
        config.clone(),
        ucav,
        [0.0, 0.0],
        MapPoint::new(7.0, 7.0, 4.25),
    );
    let o = env.observation().to_vec();
    assert_eq!(o.len(), 13);
    assert_eq!(
        &o[7..10],
        &o[10..13],
        "aim is the coverage target before a track"
    );
    // The station 2.3 km ahead: after one step the track exists and the fix is near it.
    let mut env = env_with(config, ucav, [0.0, 0.0], MapPoint::new(2.3, 0.0, 4.25));
    let t = env.step([0.0, 0.0]).unwrap();
    assert!(t.info.track);
    let o = env.observation().to_vec();
    let unit = (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]).sqrt();
    assert!((unit - 1.0).abs() < 1e-5, "{o:?}");
    assert!(o[0] > 0.9, "dead ahead: {o:?}");
    assert!((o[3] - 2.0 / 15.0).abs() < 0.03, "about 2 km on: {o:?}");
    assert_eq!(
        &o[4..7],
        &o[7..10],
        "aim is the fix once the station has been seen"
    );
}
