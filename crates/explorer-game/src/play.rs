//! Playing whole episodes with a policy, and the paper's Random agent (§5.3).
//!
//! Episode `k` of a run with seed `s` is played in an environment reset with seed
//! `s + k`; a policy that needs randomness gets its own generator for that episode
//! ([`agent_rng`]), independent of the game's. Results are therefore the same whatever
//! the number of threads the episodes are spread over.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::sync::Arc;

use crate::config::{ConfigError, GameConfig, Settings};
use crate::env::{Env, ResetOptions, StepInfo};
use crate::metrics::EpisodeSummary;

/// A policy: maps the observation and the last info to an action.
pub trait Policy {
    /// The action for this observation.
    fn act(&mut self, obs: &[f32], info: &StepInfo) -> [f64; 2];

    /// The action in `env`'s current situation. The default reads the observation and the
    /// info; a scripted policy that uses the UCAV's own state beyond the observation (the
    /// [`crate::Expert`]) overrides it. Callers that hold the game call this one.
    fn act_in(&mut self, env: &Env) -> [f64; 2] {
        self.act(env.observation(), env.info())
    }
}

impl<F: FnMut(&[f32], &StepInfo) -> [f64; 2]> Policy for F {
    fn act(&mut self, obs: &[f32], info: &StepInfo) -> [f64; 2] {
        self(obs, info)
    }
}

/// The paper's Random agent: actions uniform in `[−1, 1]²`.
#[derive(Clone, Debug)]
pub struct RandomAgent {
    rng: ChaCha8Rng,
}

impl RandomAgent {
    /// A Random agent drawing from `rng`.
    pub fn new(rng: ChaCha8Rng) -> Self {
        Self { rng }
    }
}

impl Policy for RandomAgent {
    fn act(&mut self, _obs: &[f32], _info: &StepInfo) -> [f64; 2] {
        [
            self.rng.random_range(-1.0..=1.0),
            self.rng.random_range(-1.0..=1.0),
        ]
    }
}

/// The generator for the policy of episode `episode` of a run seeded `seed`: ChaCha8
/// seeded with `seed + episode` on stream 1 (the game uses stream 0 of the same seed).
pub fn agent_rng(seed: u64, episode: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(episode));
    rng.set_stream(1);
    rng
}

/// Play one episode of `env` (already reset) with `policy` to its end.
pub fn play_episode(env: &mut Env, policy: &mut impl Policy) -> EpisodeSummary {
    loop {
        let action = policy.act_in(env);
        let action = if action[0].is_finite() && action[1].is_finite() {
            action
        } else {
            [0.0, 0.0]
        };
        let t = env
            .step(action)
            .expect("finite action on a running episode");
        if let Some(summary) = t.info.episode {
            return summary;
        }
    }
}

/// Play `episodes` episodes of `config` seeded `seed` on `threads` threads; `make_policy`
/// builds the policy of episode `k` from that episode's generator. Returns the summaries
/// in episode order; `progress` is called once per finished episode.
pub fn play_episodes<P, M>(
    config: &GameConfig,
    episodes: u64,
    seed: u64,
    threads: usize,
    make_policy: M,
    progress: impl Fn() + Sync,
) -> Result<Vec<EpisodeSummary>, ConfigError>
where
    P: Policy,
    M: Fn(u64, ChaCha8Rng) -> P + Sync,
{
    let settings: Arc<Settings> = Arc::new(config.resolve()?);
    let one = |k: u64| {
        let mut env = Env::from_settings(settings.clone());
        env.reset(ResetOptions::seeded(seed.wrapping_add(k)))
            .expect("a spawn drawn from the spawn rule is always valid");
        let mut policy = make_policy(k, agent_rng(seed, k));
        let summary = play_episode(&mut env, &mut policy);
        progress();
        summary
    };
    if threads <= 1 {
        return Ok((0..episodes).map(one).collect());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ConfigError::new("threads", format!("cannot start threads: {e}")))?;
    Ok(pool.install(|| (0..episodes).into_par_iter().map(one).collect()))
}

/// The two policies every experiment plays beside the learners: the paper's Random agent
/// and the scripted [`crate::Expert`].
#[derive(Clone, Debug)]
pub enum Baseline {
    /// The Random agent.
    Random(RandomAgent),
    /// The scripted Expert.
    Expert(crate::Expert),
}

impl Policy for Baseline {
    fn act(&mut self, obs: &[f32], info: &StepInfo) -> [f64; 2] {
        match self {
            Baseline::Random(p) => p.act(obs, info),
            Baseline::Expert(p) => p.act(obs, info),
        }
    }

    fn act_in(&mut self, env: &Env) -> [f64; 2] {
        match self {
            Baseline::Random(p) => p.act_in(env),
            Baseline::Expert(p) => p.act_in(env),
        }
    }
}
