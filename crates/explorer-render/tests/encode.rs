//! GIF and PNG writers and the ACMI exporter.

use explorer_game::{
    Env, GameConfig, InitialState, Level, MapPoint, Policy, RandomAgent, ResetOptions, RewardKind,
};
use explorer_render::{AcmiRecorder, AcmiReplay, GeoReference, GifWriter, Renderer, write_png};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn gif_decodes_to_the_frames_written() {
    let mut env = Env::new(&GameConfig::new(Level::L1, RewardKind::Facing)).unwrap();
    env.reset(ResetOptions::seeded(4)).unwrap();
    let mut renderer = Renderer::new();
    let mut gif = GifWriter::new(Vec::new(), 1050, 600, 12.5);
    gif.push(&renderer.render(&env)).unwrap();
    let mut agent = RandomAgent::new(ChaCha8Rng::seed_from_u64(4));
    for _ in 0..11 {
        let a = agent.act(env.observation(), env.info());
        env.step(a).unwrap();
        gif.push(&renderer.render(&env)).unwrap();
    }
    // The same frame twice (nothing changed) is still a frame.
    gif.push(&renderer.render(&env)).unwrap();
    assert_eq!(gif.frames(), 13);
    let bytes = gif.finish().unwrap();
    let mut options = gif::DecodeOptions::new();
    options.set_color_output(gif::ColorOutput::Indexed);
    let mut decoder = options.read_info(bytes.as_slice()).unwrap();
    assert_eq!((decoder.width(), decoder.height()), (1050, 600));
    let mut frames = 0;
    while let Some(frame) = decoder.read_next_frame().unwrap() {
        assert_eq!(frame.delay, 8);
        frames += 1;
    }
    assert_eq!(frames, 13);
    assert!(
        bytes.len() < 600_000,
        "13 frames took {} bytes",
        bytes.len()
    );
}

#[test]
fn gif_rejects_a_frame_of_the_wrong_size() {
    let mut gif = GifWriter::new(Vec::new(), 10, 10, 10.0);
    let frame = explorer_render::Frame {
        width: 5,
        height: 5,
        rgb: vec![0; 75],
    };
    assert!(gif.push(&frame).is_err());
}

#[test]
fn png_round_trips() {
    let env = Env::new(&GameConfig::default()).unwrap();
    let frame = Renderer::new().render(&env);
    let mut bytes = Vec::new();
    write_png(&mut bytes, &frame).unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), (1050, 600));
    assert_eq!(&buf[..info.buffer_size()], frame.rgb.as_slice());
}

#[test]
fn acmi_round_trips_the_trajectory() {
    let mut env = Env::new(&GameConfig::new(Level::L2, RewardKind::Facing)).unwrap();
    env.reset(ResetOptions::seeded(8)).unwrap();
    let reference = GeoReference {
        longitude: 24.5,
        latitude: 41.25,
    };
    let mut rec = AcmiRecorder::new(reference, "round trip, with a comma");
    rec.record(&env);
    let mut truth = vec![(0.0, env.state().ucav_map)];
    let mut agent = RandomAgent::new(ChaCha8Rng::seed_from_u64(8));
    for _ in 0..300 {
        let a = agent.act(env.observation(), env.info());
        env.step(a).unwrap();
        rec.record(&env);
        truth.push((f64::from(env.state().step) * 0.2, env.state().ucav_map));
    }
    let text = rec.to_acmi();
    assert!(text.starts_with("FileType=text/acmi/tacview\nFileVersion=2.2\n"));
    let replay = AcmiReplay::parse(&text).unwrap();
    assert_eq!(replay.reference, reference);
    assert_eq!(replay.global["Title"], "round trip, with a comma");
    let ucav = &replay.objects[&1];
    assert_eq!(ucav.properties["Name"], "UCAV");
    assert_eq!(ucav.track.len(), truth.len());
    for ((t, p), (tt, tp)) in ucav.track.iter().zip(&truth) {
        assert!((t - tt).abs() < 1e-9, "time {t} vs {tt}");
        for (a, b) in [(p.x, tp.x), (p.y, tp.y), (p.h, tp.h)] {
            assert!((a - b).abs() < 1e-5, "{p:?} vs {tp:?}");
        }
    }
    let station = &replay.objects[&2];
    let s = env.state().station_map;
    let (_, sp) = station.track[0];
    assert!((sp.x - s.x).abs() < 1e-5 && (sp.y - s.y).abs() < 1e-5 && (sp.h - s.h).abs() < 1e-5);
    assert_eq!(station.removed, None);
}

#[test]
fn acmi_marks_a_win() {
    let mut env = Env::new(&GameConfig::new(Level::L0, RewardKind::Facing)).unwrap();
    env.reset(ResetOptions {
        seed: Some(1),
        initial: Some(InitialState::new(
            MapPoint::new(0.0, 0.0, 4.0),
            [0.0, 0.0],
            MapPoint::new(0.5, 0.0, 4.0),
        )),
    })
    .unwrap();
    let mut rec = AcmiRecorder::new(GeoReference::default(), "win");
    rec.record(&env);
    loop {
        let t = env.step([0.0, 0.0]).unwrap();
        let done = t.terminated || t.truncated;
        rec.record(&env);
        if done {
            break;
        }
    }
    let replay = AcmiReplay::parse(&rec.to_acmi()).unwrap();
    assert!(
        replay
            .events
            .iter()
            .any(|(_, e)| e.starts_with("Destroyed|2"))
    );
    assert!(replay.objects[&2].removed.is_some());
}

#[test]
fn acmi_parser_reports_bad_input() {
    assert!(AcmiReplay::parse("").is_err());
    assert!(AcmiReplay::parse("FileType=text/acmi/tacview\nFileVersion=2.2\n1,T=1|2\n").is_err());
    assert!(AcmiReplay::parse("FileType=text/acmi/tacview\nFileVersion=2.2\n#x\n").is_err());
    // Partial T updates keep the previous values.
    let r = AcmiReplay::parse(
        "FileType=text/acmi/tacview\nFileVersion=2.2\n#0\n1,T=0|0|1000\n#1\n1,T=||2000\n",
    )
    .unwrap();
    assert_eq!(r.objects[&1].track[1].1, MapPoint::new(0.0, 0.0, 2.0));
}
