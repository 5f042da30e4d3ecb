//! Rendering cost: `cargo bench -p explorer-render --bench render`.
//!
//! Plays random episodes (level 0, facing reward, seeds 0..EPISODES), draws every step
//! and reports the mean time to draw a frame, to encode it into an animated GIF, to encode
//! a PNG, and the GIF's size. Each time is given twice: wall-clock, and the thread's own
//! CPU time (which a busy, shared machine inflates much less).

use std::time::Duration;

use explorer_game::{Env, GameConfig, Level, Policy, RandomAgent, ResetOptions, RewardKind};
use explorer_render::{AcmiRecorder, GeoReference, GifWriter, Renderer, write_png};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const EPISODES: u64 = 3;

/// Wall-clock and thread CPU clocks read together.
#[derive(Clone, Copy)]
struct Clocks {
    wall: std::time::Instant,
    cpu: Duration,
}

fn thread_cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

impl Clocks {
    fn now() -> Self {
        Clocks {
            wall: std::time::Instant::now(),
            cpu: thread_cpu(),
        }
    }

    /// (wall, cpu) elapsed since `self`.
    fn elapsed(&self) -> Timing {
        Timing {
            wall: self.wall.elapsed(),
            cpu: thread_cpu().saturating_sub(self.cpu),
        }
    }
}

#[derive(Clone, Copy, Default)]
struct Timing {
    wall: Duration,
    cpu: Duration,
}

impl std::ops::AddAssign for Timing {
    fn add_assign(&mut self, o: Timing) {
        self.wall += o.wall;
        self.cpu += o.cpu;
    }
}

impl std::ops::Mul<u32> for Timing {
    type Output = Timing;
    fn mul(self, k: u32) -> Timing {
        Timing {
            wall: self.wall * k,
            cpu: self.cpu * k,
        }
    }
}

fn main() {
    let mut draw = Timing::default();
    let mut encode = Timing::default();
    let mut png = Timing::default();
    let mut acmi = Timing::default();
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
            let t = Clocks::now();
            let frame = renderer.render(&env);
            draw += t.elapsed();
            let t = Clocks::now();
            gif.push(&frame).expect("gif");
            encode += t.elapsed();
            if frames.is_multiple_of(50) {
                let mut out = Vec::new();
                let t = Clocks::now();
                write_png(&mut out, &frame).expect("png");
                png += t.elapsed() * 50;
                png_bytes += out.len() * 50;
            }
            let t = Clocks::now();
            recorder.record(&env);
            acmi += t.elapsed();
            frames += 1;
            if env.state().finished {
                break;
            }
            let a = agent.act(env.observation(), env.info());
            env.step(a).expect("step");
        }
        let t = Clocks::now();
        gif_bytes += gif.finish().expect("gif").len();
        encode += t.elapsed();
        let t = Clocks::now();
        let _ = recorder.to_acmi();
        acmi += t.elapsed();
    }
    let per = |t: Timing| {
        let ms = |d: Duration| d.as_secs_f64() * 1000.0 / frames as f64;
        format!(
            "{:>8.3} ms/frame wall, {:>8.3} ms/frame CPU",
            ms(t.wall),
            ms(t.cpu)
        )
    };
    println!(
        "explorer-render bench: {EPISODES} random level-0 episodes, {frames} frames of 1050×600"
    );
    println!("  draw a frame (Renderer::render)  {}", per(draw));
    println!("  encode into the GIF (GifWriter)  {}", per(encode));
    println!("  encode a PNG (write_png)         {}", per(png));
    println!("  record + write ACMI              {}", per(acmi));
    println!(
        "  GIF size {:.1} KB/frame ({:.0} KB per 401-frame episode); PNG {:.0} KB/frame",
        gif_bytes as f64 / 1024.0 / frames as f64,
        gif_bytes as f64 / 1024.0 / EPISODES as f64,
        png_bytes as f64 / 1024.0 / frames as f64
    );
}
