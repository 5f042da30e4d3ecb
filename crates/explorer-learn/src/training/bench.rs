//! Throughput measurements of the learners (docs/PERFORMANCE.md): gradient updates per second
//! with the achieved matrix-multiply rate, the bare matrix-multiply rate of the same backend
//! on the same threads, and whole training steps per second on a dummy environment (pure
//! learner cost, as in the Stable-Baselines3 comparison); for PPO the samples per second
//! of collection and of the update apart, for A3C those of a whole run with its workers.
//!
//! FLOP accounting (multiply-add = 2 FLOPs, `B` the batch, `M_a`, `M_c` the per-row
//! multiply-adds of the actor and of one critic; a backward pass costs two forwards; `G_c`
//! the per-row multiply-adds of a frozen critic's action gradient,
//! [`explorer_nn::host::HostMlp::input_gradient`]: its layers after the first whole, of the first
//! only the action columns):
//! - SAC: target actor forward (1·M_a) + actor forward/backward (3·M_a); per critic: target
//!   forward (1), forward/backward (3), frozen forward (1) and action gradient (G_c) in the
//!   actor loss → `2B(4·M_a + 10·M_c + 2·G_c)`.
//! - DDPG: target actor (1) + actor forward/backward (3); target critic (1), critic
//!   forward/backward (3), frozen critic (1) and its action gradient in the actor loss →
//!   `2B(4·M_a + 5·M_c + G_c)`.

use crate::LearnError;
use crate::adapters::env::{EnvError, Environment, EpisodeSummary, StepResult};
use crate::common::{OffPolicyAgent, OffPolicyConfig, stream_rng, streams};
use crate::preset::AlgoConfig;
use crate::training::offpolicy::OffPolicy;
use crate::training::trainer::{self, TrainOptions};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// An environment that costs (almost) nothing: random observations, zero reward, 400-step
/// episodes.
#[derive(Clone, Debug)]
pub struct DummyEnv {
    obs: Vec<f32>,
    rng: ChaCha8Rng,
    steps: u32,
}

impl DummyEnv {
    /// A dummy task with `obs_dim` observations.
    pub fn new(obs_dim: usize) -> Self {
        Self {
            obs: vec![0.0; obs_dim],
            rng: stream_rng(0, streams::BENCH_ENVIRONMENT),
            steps: 0,
        }
    }
}

impl Environment for DummyEnv {
    fn obs_dim(&self) -> usize {
        self.obs.len()
    }

    fn action_dim(&self) -> usize {
        2
    }

    fn reset(&mut self, seed: u64) -> Result<(), EnvError> {
        self.rng = stream_rng(seed, streams::BENCH_ENVIRONMENT);
        self.steps = 0;
        for x in &mut self.obs {
            *x = self.rng.random_range(-1.0..1.0);
        }
        Ok(())
    }

    fn observation(&self) -> &[f32] {
        &self.obs
    }

    fn step(&mut self, _action: &[f32]) -> Result<StepResult, EnvError> {
        self.steps += 1;
        for x in &mut self.obs {
            *x = self.rng.random_range(-1.0..1.0);
        }
        let truncated = self.steps >= 400;
        Ok(StepResult {
            reward: 0.0,
            terminated: false,
            truncated,
            episode: truncated.then_some(EpisodeSummary {
                steps: self.steps,
                ..crate::adapters::env::unfinished()
            }),
        })
    }
}

/// Matrix-multiply FLOPs of one gradient update (see the module docs; each learner's
/// [`crate::registry::LearnerConfig::update_flops`]).
pub fn update_flops(cfg: &AlgoConfig, obs_dim: usize, act_dim: usize) -> f64 {
    cfg.update_flops(obs_dim, act_dim)
}

/// A fresh run of `episodes` episodes into `out`, seed 0, no checkpoints: a bench's run.
fn bench_options(episodes: u64, out: &std::path::Path) -> TrainOptions {
    TrainOptions {
        episodes,
        seed: 0,
        checkpoint_every: 0,
        out: out.to_path_buf(),
        resume: false,
        stop_after: None,
        time_limit_s: None,
        max_steps: None,
    }
}

/// Result of [`bench_updates`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct UpdateBench {
    /// Gradient updates per second.
    pub updates_per_s: f64,
    /// Achieved matrix-multiply rate, GFLOP/s.
    pub gflops: f64,
    /// FLOPs counted per update.
    pub flops_per_update: f64,
}

/// Times `updates` gradient updates (after 5 warm-up updates) on a memory of random
/// transitions. Call inside [`trainer::with_threads`] to choose the thread count.
pub fn bench_updates(
    cfg: &AlgoConfig,
    obs_dim: usize,
    updates: usize,
) -> Result<UpdateBench, LearnError> {
    let c = off_policy(cfg)?;
    let mut agent = cfg.build(obs_dim, 2, stream_rng(0, streams::LEARNER))?;
    let mut memory = c.memory(obs_dim, 2);
    let mut rng = stream_rng(0, streams::BENCH_BATCHES);
    let mut row = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.random_range(-1.0..1.0)).collect() };
    for _ in 0..(4 * c.batch_size).min(c.memory_capacity) {
        let (o, a, n) = (row(obs_dim), row(2), row(obs_dim));
        memory.push(&o, &a, 0.5, &n, false);
    }
    for _ in 0..5 {
        agent.update(&mut memory);
    }
    let t = Instant::now();
    for _ in 0..updates {
        agent.update(&mut memory);
    }
    let s = t.elapsed().as_secs_f64();
    let flops = update_flops(cfg, obs_dim, 2);
    Ok(UpdateBench {
        updates_per_s: updates as f64 / s,
        gflops: flops * updates as f64 / s / 1e9,
        flops_per_update: flops,
    })
}

/// The rate of the matrix product every learner runs on ([`explorer_nn::matmul::gemm`], the kernel
/// the CPU selects) for a `[m, k] × [k, n]` product, GFLOP/s (best of 3 rounds of `reps`
/// products, after a warm-up).
pub fn bench_matmul(m: usize, k: usize, n: usize, reps: usize) -> f64 {
    let mut rng = stream_rng(0, streams::BENCH_OBSERVATIONS);
    let mut rand =
        |len: usize| -> Vec<f32> { (0..len).map(|_| rng.random_range(-1.0..1.0)).collect() };
    let (a, b) = (rand(m * k), rand(k * n));
    let mut c = vec![0.0f32; m * n];
    let mut product = || explorer_nn::host::gemm(m, k, n, &a, false, &b, false, 0.0, &mut c);
    product();
    let mut best: f64 = 0.0;
    for _ in 0..3 {
        let t = Instant::now();
        for _ in 0..reps {
            product();
        }
        let rate = 2.0 * (m * k * n * reps) as f64 / t.elapsed().as_secs_f64() / 1e9;
        best = best.max(rate);
    }
    best
}

/// Result of [`bench_training`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct TrainBench {
    /// Environment steps (with one update each) per second.
    pub steps_per_s: f64,
    /// Steps measured.
    pub steps: u64,
}

/// Whole training steps per second (act, step the dummy environment, store, one update per
/// step) over `episodes` 400-step episodes after one warm-up episode, `cfg` forced to
/// `train_every = 1`, `gradient_steps = 1` and learning from the first full batch.
pub fn bench_training(
    cfg: &AlgoConfig,
    obs_dim: usize,
    episodes: u64,
    out: &std::path::Path,
) -> Result<TrainBench, LearnError> {
    let mut cfg = cfg.clone();
    {
        let c = cfg
            .off_policy_mut()
            .ok_or_else(|| LearnError::config("algo", "not a replay-based algorithm"))?;
        c.train_every = 1;
        c.gradient_steps = 1;
        c.learning_starts = c.batch_size;
    }
    let env = DummyEnv::new(obs_dim);
    let c = off_policy(&cfg)?;
    let mut agent: Box<dyn OffPolicyAgent> =
        cfg.build(obs_dim, 2, stream_rng(0, streams::LEARNER))?;
    let mut family = OffPolicy::new(env, agent.as_mut(), c);
    let mut opts = bench_options(1, out);
    trainer::train(&mut family, &opts, &mut |_| {})?;
    opts.episodes = 1 + episodes;
    opts.resume = true;
    let t = Instant::now();
    let s = trainer::train(&mut family, &opts, &mut |_| {})?;
    let secs = t.elapsed().as_secs_f64();
    let steps = s.total_steps - 400;
    Ok(TrainBench {
        steps_per_s: steps as f64 / secs,
        steps,
    })
}

fn off_policy(cfg: &AlgoConfig) -> Result<&OffPolicyConfig, LearnError> {
    cfg.off_policy()
        .ok_or_else(|| LearnError::config("algo", "not a replay-based algorithm"))
}

/// Result of [`bench_on_policy`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct OnPolicyBench {
    /// PPO: samples per second of collecting a batch (acting and stepping the dummy
    /// environments, one batched forward pass per step).
    pub collect_steps_per_s: Option<f64>,
    /// PPO: samples per second of the update (all actor and critic epochs).
    pub update_samples_per_s: Option<f64>,
    /// Whole training: samples per second of collection and update together (A3C: of its
    /// workers together, updates included).
    pub steps_per_s: f64,
    /// Samples measured.
    pub samples: u64,
}

/// Throughput of an on-policy learner on dummy environments of width `obs_dim`: PPO over
/// `rounds` batches (after one warm-up batch), collection and update timed apart; A3C over
/// `rounds` episodes of a whole training run in `out` (its workers as configured).
pub fn bench_on_policy(
    cfg: &AlgoConfig,
    obs_dim: usize,
    rounds: u64,
    out: &std::path::Path,
) -> Result<OnPolicyBench, LearnError> {
    let ppo = |c: &crate::algos::ppo::PpoConfig, objective| -> Result<OnPolicyBench, LearnError> {
        let envs: Vec<DummyEnv> = (0..c.episodes_per_batch)
            .map(|_| DummyEnv::new(obs_dim))
            .collect();
        let (collect, update, samples) =
            crate::algos::ppo::bench(envs, c, objective, rounds.max(1) as usize)?;
        Ok(OnPolicyBench {
            collect_steps_per_s: Some(collect),
            update_samples_per_s: Some(update),
            steps_per_s: 1.0 / (1.0 / collect + 1.0 / update),
            samples,
        })
    };
    if let Some((c, objective)) = cfg.ppo() {
        return ppo(c, objective);
    }
    if crate::registry::entry(cfg.algo()).family != crate::registry::Family::Asynchronous {
        return Err(LearnError::config("algo", "not an on-policy algorithm"));
    }
    let opts = bench_options(rounds.max(1), out);
    let make = |_slot: usize| Ok(DummyEnv::new(obs_dim));
    let s = crate::training::session::train(&make, cfg, &opts, &mut |_| {})?;
    Ok(OnPolicyBench {
        collect_steps_per_s: None,
        update_samples_per_s: None,
        steps_per_s: s.total_steps as f64 / s.session_s,
        samples: s.total_steps,
    })
}
