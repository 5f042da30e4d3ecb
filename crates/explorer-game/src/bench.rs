//! Throughput measurement of the batch environment, shared by `explorer bench env` and
//! the crate's `cargo bench` target.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::{Duration, Instant};

use crate::config::{ConfigError, GameConfig};
use crate::vec_env::{BatchError, VecEnv};

/// Number of distinct random action sets cycled through (generated before timing, so the
/// measurement is of the environment, not of the action generator).
pub const ACTION_TABLE: usize = 64;

/// The result of [`measure_env`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvThroughput {
    /// Environment steps per second (all threads).
    pub steps_per_second: f64,
    /// Environment steps timed.
    pub steps: u64,
    /// Seconds timed.
    pub seconds: f64,
}

/// Step a batch of `envs` environments of `config` on `threads` threads with uniform
/// random actions for about `seconds` seconds (after a warm-up of a tenth of that, at most
/// 0.5 s), observation building, rewards, infos and automatic resets included.
pub fn measure_env(
    config: &GameConfig,
    envs: usize,
    threads: usize,
    seconds: f64,
) -> Result<EnvThroughput, ConfigError> {
    let mut batch = VecEnv::new(config, envs, 0, threads)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let table: Vec<Vec<[f64; 2]>> = (0..ACTION_TABLE)
        .map(|_| {
            (0..envs)
                .map(|_| [rng.random_range(-1.0..=1.0), rng.random_range(-1.0..=1.0)])
                .collect()
        })
        .collect();
    let mut k = 0usize;
    let mut run_for = |batch: &mut VecEnv, time: Duration| -> Result<u64, BatchError> {
        let start = Instant::now();
        let mut iterations = 0u64;
        while start.elapsed() < time {
            for _ in 0..16 {
                batch.step(&table[k % ACTION_TABLE])?;
                k += 1;
                iterations += 1;
            }
        }
        Ok(iterations)
    };
    let expect = "random actions in [-1, 1] are valid";
    run_for(
        &mut batch,
        Duration::from_secs_f64((seconds * 0.1).min(0.5)),
    )
    .expect(expect);
    let start = Instant::now();
    let iterations = run_for(&mut batch, Duration::from_secs_f64(seconds)).expect(expect);
    let elapsed = start.elapsed().as_secs_f64();
    let steps = iterations * envs as u64;
    Ok(EnvThroughput {
        steps_per_second: steps as f64 / elapsed,
        steps,
        seconds: elapsed,
    })
}
