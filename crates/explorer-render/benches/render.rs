//! Rendering cost: `cargo bench -p explorer-render --bench render`.
//!
//! Plays random episodes (level 0, facing reward, seeds 0..EPISODES), draws every step
//! and reports the mean time to draw a frame, to encode it into an animated GIF, to encode
//! a PNG, and the GIF's size. Timings are wall-clock on whatever machine runs it.

use std::time::{Duration, Instant};

use explorer_game::{Env, GameConfig, Level, Policy, RandomAgent, ResetOptions, RewardKind};
use explorer_render::{AcmiRecorder, GeoReference, GifWriter, Renderer, write_png};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const EPISODES: u64 = 3;

fn main() {
    let mut draw = Duration::ZERO;
    let mut encode = Duration::ZERO;
    let mut png = Duration::ZERO;
    let mut acmi = Duration::ZERO;
    let mut frames = 0usize;
    let mut gif_bytes = 0usize;
    let mut png_bytes = 0usize;
    // Warm the caches (fonts, glyphs, the terrain layer) outside the timings.
    let _ = Renderer::new().render(&Env::new(&GameConfig::default()).expect("default config"));
    for seed in 0..EPISODES {
        let mut env = Env::new(&GameConfig::new(Level::L0, RewardKind::Facing)).expect("config");
        env.reset(ResetOptions::seeded(seed)).expect("reset");
        let mut agent = RandomAgent::new(ChaCha8Rng::seed_from_u64(seed));
        let mut renderer = Renderer::new();
        let mut gif = GifWriter::new(Vec::new(), 1050, 600, 10.0);
        let mut recorder = AcmiRecorder::new(GeoReference::default(), "bench");
        loop {
            let t = Instant::now();
            let frame = renderer.render(&env);
            draw += t.elapsed();
            let t = Instant::now();
            gif.push(&frame).expect("gif");
            encode += t.elapsed();
            if frames.is_multiple_of(50) {
                let mut out = Vec::new();
                let t = Instant::now();
                write_png(&mut out, &frame).expect("png");
                png += t.elapsed() * 50;
                png_bytes += out.len() * 50;
            }
            let t = Instant::now();
            recorder.record(&env);
            acmi += t.elapsed();
            frames += 1;
            if env.state().finished {
                break;
            }
            let a = agent.act(env.observation(), env.info());
            env.step(a).expect("step");
        }
        let t = Instant::now();
        gif_bytes += gif.finish().expect("gif").len();
        encode += t.elapsed();
        let t = Instant::now();
        let _ = recorder.to_acmi();
        acmi += t.elapsed();
    }
    let per = |d: Duration| d.as_secs_f64() * 1000.0 / frames as f64;
    println!(
        "explorer-render bench: {EPISODES} random level-0 episodes, {frames} frames of 1050×600"
    );
    println!(
        "  draw a frame (Renderer::render)     {:>7.2} ms/frame",
        per(draw)
    );
    println!(
        "  encode into the GIF (GifWriter)     {:>7.2} ms/frame",
        per(encode)
    );
    println!(
        "  encode a PNG (write_png)            {:>7.2} ms/frame",
        per(png)
    );
    println!(
        "  record + write ACMI                 {:>7.4} ms/frame",
        per(acmi)
    );
    println!(
        "  GIF size {:.1} KB/frame ({:.0} KB per 401-frame episode); PNG {:.0} KB/frame",
        gif_bytes as f64 / 1024.0 / frames as f64,
        gif_bytes as f64 / 1024.0 / EPISODES as f64,
        png_bytes as f64 / 1024.0 / frames as f64
    );
}
