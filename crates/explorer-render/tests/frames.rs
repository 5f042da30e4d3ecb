//! Frames: size, where things are drawn, panels not blank, unusual states.

use explorer_game::{
    Env, GameConfig, InitialState, Level, MapPoint, Policy, RandomAgent, ResetOptions, RewardKind,
};
use explorer_render::{FRAME_HEIGHT, FRAME_WIDTH, Frame, Renderer, map_to_pixel, write_png};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn env_at(initial: InitialState) -> Env {
    let mut env = Env::new(&GameConfig::new(Level::L0, RewardKind::Facing)).unwrap();
    env.reset(ResetOptions {
        seed: Some(1),
        initial: Some(initial),
    })
    .unwrap();
    env
}

fn save(frame: &Frame, name: &str) {
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    write_png(std::fs::File::create(&path).unwrap(), frame).unwrap();
}

/// Play `steps` random steps (or to the end) and render every one.
fn played(seed: u64, steps: u32) -> (Env, Renderer, Frame) {
    let mut env = Env::new(&GameConfig::new(Level::L0, RewardKind::Facing)).unwrap();
    env.reset(ResetOptions::seeded(seed)).unwrap();
    let mut renderer = Renderer::new();
    let mut frame = renderer.render(&env);
    let mut agent = RandomAgent::new(ChaCha8Rng::seed_from_u64(seed));
    for _ in 0..steps {
        let a = agent.act(env.observation(), env.info());
        let t = env.step(a).unwrap();
        let done = t.terminated || t.truncated;
        frame = renderer.render(&env);
        if done {
            break;
        }
    }
    (env, renderer, frame)
}

#[test]
fn frame_has_the_figure_1_size() {
    let (_, _, frame) = played(3, 5);
    assert_eq!((frame.width, frame.height), (1050, 600));
    assert_eq!((FRAME_WIDTH, FRAME_HEIGHT), (1050, 600));
    assert_eq!(frame.rgb.len(), 1050 * 600 * 3);
    save(&frame, "frame_random.png");
}

fn colour_distance(a: [u8; 3], b: explorer_render::canvas::Rgba) -> i32 {
    (a[0] as i32 - b.0 as i32).abs()
        + (a[1] as i32 - b.1 as i32).abs()
        + (a[2] as i32 - b.2 as i32).abs()
}

#[test]
fn ucav_is_drawn_where_its_position_maps() {
    for (x, y, h) in [(2.0, -3.0, 3.0), (-5.5, 4.25, 6.5), (0.0, 0.0, 1.0)] {
        let env = env_at(InitialState::new(
            MapPoint::new(x, y, h),
            [0.7, 0.0],
            MapPoint::new(-x * 0.5 + 1.0, -y * 0.5 + 1.0, 4.0),
        ));
        let frame = Renderer::new().render(&env);
        let (px, py) = map_to_pixel(x, y);
        let at = frame.pixel(px.round() as u32, py.round() as u32);
        let want = explorer_render::style::altitude_colour(env.state().ucav_map.h);
        assert!(
            colour_distance(at, want) < 30,
            "pixel {at:?} at ({px}, {py}) should be the UCAV's altitude colour {want:?}"
        );
    }
    assert_eq!(map_to_pixel(-7.5, 7.5), (0.0, 0.0));
    assert_eq!(map_to_pixel(7.5, -7.5), (600.0, 600.0));
    assert_eq!(map_to_pixel(0.0, 0.0), (300.0, 300.0));
}

#[test]
fn radar_circle_has_a_120_pixel_radius() {
    let env = env_at(InitialState::new(
        MapPoint::new(0.0, 0.0, 4.0),
        [0.3, 0.0],
        MapPoint::new(6.5, 6.5, 4.0),
    ));
    let frame = Renderer::new().render(&env);
    // Mean brightness on rings around the UCAV: the dashed light-cyan circle peaks at
    // 3 km = 120 px.
    let ring = |r: f64| {
        let mut sum = 0.0;
        for k in 0..720 {
            let a = k as f64 * std::f64::consts::PI / 360.0;
            let (x, y) = (300.0 + r * a.cos(), 300.0 - r * a.sin());
            let p = frame.pixel(x.round() as u32, y.round() as u32);
            sum += f64::from(p[1]) + f64::from(p[2]);
        }
        sum / 720.0
    };
    let best = (90..=150)
        .max_by(|&a, &b| ring(a as f64).total_cmp(&ring(b as f64)))
        .unwrap();
    assert!(
        (119..=121).contains(&best),
        "radar ring peaks at {best} px, expected 120"
    );
}

#[test]
fn panels_are_not_blank() {
    let (_, _, frame) = played(11, 40);
    // Status panel against its background colour.
    let bg = explorer_render::style::PANEL_BG;
    let mut differing = 0;
    for y in 0..600 {
        for x in 600..1050 {
            if colour_distance(frame.pixel(x, y), bg) > 24 {
                differing += 1;
            }
        }
    }
    assert!(
        differing > 20_000,
        "status panel has only {differing} non-background pixels"
    );
    // Map panel against the bare terrain: graticule, labels and overlays differ.
    let terrain = explorer_render::terrain::background(600, 600, 0.025);
    let mut changed = 0;
    for y in 0..600u32 {
        for x in 0..600u32 {
            let t = terrain.pixel(x, y).unwrap();
            let d = colour_distance(
                frame.pixel(x, y),
                explorer_render::canvas::Rgba::rgb(t.red(), t.green(), t.blue()),
            );
            if d > 24 {
                changed += 1;
            }
        }
    }
    assert!(
        changed > 10_000,
        "map panel differs from the terrain in only {changed} pixels"
    );
}

#[test]
fn unusual_and_finished_states_render() {
    let corners = [
        MapPoint::new(7.5, 7.5, 8.0),
        MapPoint::new(-7.5, -7.5, 0.5),
        MapPoint::new(7.5, 0.0, 0.5),
    ];
    for p in corners {
        let mut env = env_at(InitialState::new(
            p,
            [0.0, 0.0],
            MapPoint::new(0.0, 0.0, 4.0),
        ));
        let mut r = Renderer::new();
        r.render(&env);
        for _ in 0..3 {
            env.step([0.0, 1.0]).unwrap();
            assert_eq!(r.render(&env).rgb.len(), 1050 * 600 * 3);
        }
    }
    // At the station: rammed on the first step; the finished state renders too.
    let mut env = env_at(InitialState::new(
        MapPoint::new(1.0, 1.0, 4.0),
        [0.0, 0.0],
        MapPoint::new(1.0, 1.0, 4.0),
    ));
    let mut r = Renderer::new();
    r.render(&env);
    let t = env.step([0.0, 0.0]).unwrap();
    assert!(t.terminated);
    let frame = r.render(&env);
    save(&frame, "frame_at_station.png");
    // Zero speed.
    let mut initial = InitialState::new(
        MapPoint::new(-3.0, 2.0, 2.0),
        [0.0, 0.0],
        MapPoint::new(3.0, 3.0, 3.0),
    );
    initial.speed = Some(0.0);
    let env = env_at(initial);
    Renderer::new().render(&env);
    // A full random episode to its time limit.
    let (env, renderer, frame) = played(5, 10_000);
    assert!(env.state().finished);
    assert_eq!(renderer.trail().len() as u32, env.state().step + 1);
    save(&frame, "frame_finished.png");
}

#[test]
fn trail_restarts_with_a_new_episode() {
    let (mut env, mut renderer, _) = played(2, 20);
    assert_eq!(renderer.trail().len(), 21);
    env.reset(ResetOptions::seeded(99)).unwrap();
    renderer.observe(&env);
    assert_eq!(renderer.trail().len(), 1);
    renderer.reset();
    assert!(renderer.trail().is_empty());
}
