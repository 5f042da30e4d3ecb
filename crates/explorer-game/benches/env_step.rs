//! `cargo bench -p explorer-game`: environment steps per second at every level, on 1 and
//! 2 threads (the same measurement as `explorer bench env`).

use explorer_game::bench::measure_env;
use explorer_game::{GameConfig, Level, RewardKind};

fn main() {
    let seconds: f64 = std::env::var("EXPLORER_BENCH_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    println!("| level | threads | envs | M steps/s | ns/step/thread |");
    println!("|---|---|---|---|---|");
    for level in Level::ALL {
        for threads in [1, 2] {
            let config = GameConfig::new(level, RewardKind::Facing);
            let r = measure_env(&config, 256, threads, seconds).expect("valid settings");
            println!(
                "| {} | {} | 256 | {:.2} | {:.0} |",
                level,
                threads,
                r.steps_per_second / 1e6,
                1e9 * threads as f64 / r.steps_per_second
            );
        }
    }
}
