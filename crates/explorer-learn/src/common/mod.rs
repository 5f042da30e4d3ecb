//! Machinery shared by the learners: the off-policy settings (Table 2's memory, batch, γ, σ,
//! learning rates), the [`Agent`] interface every algorithm implements and the
//! [`OffPolicyAgent`] interface the replay loop drives, observation normalisation, seeded
//! random-number helpers and the conversion of a replay batch into tensors.

pub mod actors;
pub mod noise;
pub mod onpolicy;
pub mod replay;
pub mod rollout;

use crate::LearnError;
use crate::common::replay::{PriorityConfig, ReplayMemory};
use explorer_nn::tensors::TensorMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Settings every replay-based learner has. Field docs give the `paper` preset's value
/// (Table 2) where the paper states one.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct OffPolicyConfig {
    /// Hidden layer widths of actor and critic (Table 2's "2FC-(·, 1024, ·)": `[1024]`).
    pub hidden: Vec<usize>,
    /// Actor learning rate (Adam).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub actor_lr: f64,
    /// Critic learning rate (Adam).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub critic_lr: f64,
    /// Discount factor γ.
    #[schemars(range(max = 1.0), extend("exclusiveMinimum" = 0.0))]
    pub gamma: f64,
    /// Soft replacement factor σ of Eq. 14 (Table 2: 5×10⁻³).
    #[schemars(range(max = 1.0), extend("exclusiveMinimum" = 0.0))]
    pub sigma: f64,
    /// Replay memory capacity in transitions.
    #[schemars(range(max = 100_000_000))]
    pub memory_capacity: usize,
    /// Minibatch size B (Table 2: 128).
    #[schemars(range(min = 1, max = 100_000_000))]
    pub batch_size: usize,
    /// Environment steps with uniformly random actions before learning starts.
    pub learning_starts: usize,
    /// Run the updates every this many environment steps.
    #[schemars(range(min = 1))]
    pub train_every: usize,
    /// Gradient updates each time updates run.
    pub gradient_steps: usize,
    /// Clip each network's gradient to this global L2 norm (`None`: no clipping).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub max_grad_norm: Option<f64>,
    /// Prioritized replay (`None`: uniform replay).
    pub prioritized: Option<PriorityConfig>,
    /// Normalise observations by their running mean and standard deviation (clipped to
    /// ±10), applied when acting and when sampling, as Stable-Baselines3's `VecNormalize`.
    /// Default off.
    #[serde(default)]
    pub normalize_obs: bool,
}

impl OffPolicyConfig {
    /// The replay settings of our `fast` preset, shared by DDPG and SAC (chosen by
    /// measurement on 2 cores, docs/DECISIONS.md).
    pub fn fast() -> Self {
        Self {
            hidden: vec![64, 64],
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            gamma: 0.97,
            sigma: 0.01,
            memory_capacity: 300_000,
            batch_size: 128,
            learning_starts: 2_000,
            train_every: 2,
            gradient_steps: 1,
            max_grad_norm: Some(10.0),
            prioritized: None,
            normalize_obs: false,
        }
    }

    /// Checks every field; errors name the field as `{prefix}.{field}`.
    pub fn validate(&self, prefix: &str) -> Result<(), LearnError> {
        validate_actor_critic(
            prefix,
            &self.hidden,
            self.actor_lr,
            self.critic_lr,
            self.gamma,
        )?;
        let bad =
            |field: &str, msg: String| Err(LearnError::config(format!("{prefix}.{field}"), msg));
        if !(self.sigma > 0.0 && self.sigma <= 1.0) {
            return bad("sigma", format!("must lie in (0, 1], got {}", self.sigma));
        }
        if self.batch_size == 0 {
            return bad("batch_size", "must be at least 1".into());
        }
        // A transition of the widest observation takes about 10 KB: 10^8 of them, 1 TB at
        // that width and 10 GB at the paper's 9 values.
        const MAX_MEMORY: usize = 100_000_000;
        if self.memory_capacity > MAX_MEMORY || self.batch_size > MAX_MEMORY {
            return bad(
                "memory_capacity",
                format!(
                    "the replay memory and its batches hold at most {MAX_MEMORY} transitions, \
                     got memory_capacity {} and batch_size {}",
                    self.memory_capacity, self.batch_size
                ),
            );
        }
        if self.memory_capacity < self.batch_size {
            return bad(
                "memory_capacity",
                format!(
                    "must be at least batch_size ({}), got {}",
                    self.batch_size, self.memory_capacity
                ),
            );
        }
        if self.train_every == 0 {
            return bad("train_every", "must be at least 1".into());
        }
        if let Some(n) = self.max_grad_norm
            && !(n.is_finite() && n > 0.0)
        {
            return bad("max_grad_norm", format!("must be positive, got {n}"));
        }
        if let Some(p) = self.prioritized
            && !(p.alpha >= 0.0 && p.beta >= 0.0 && p.eps >= 0.0)
        {
            return bad(
                "prioritized",
                format!("alpha, beta and eps must be ≥ 0, got {p:?}"),
            );
        }
        Ok(())
    }

    /// Layer sizes of a network from `input` through the hidden widths to `output`.
    pub fn layers(&self, input: usize, output: usize) -> Vec<usize> {
        let mut v = vec![input];
        v.extend(&self.hidden);
        v.push(output);
        v
    }

    /// An empty replay memory with these settings.
    pub fn memory(&self, obs_dim: usize, act_dim: usize) -> ReplayMemory {
        ReplayMemory::new(self.memory_capacity, obs_dim, act_dim, self.prioritized)
    }

    /// The critic's multiply-accumulates per transition: of a forward pass, and of the
    /// gradient with respect to its action input (the actor's update goes through it).
    pub fn critic_macs(&self, obs_dim: usize, act_dim: usize) -> (f64, f64) {
        let critic = self.layers(obs_dim + act_dim, 1);
        let mc = network_macs(&critic);
        let gc = mc - ((obs_dim + act_dim) * critic[1]) as f64 + (act_dim * critic[1]) as f64;
        (mc, gc)
    }
}

/// Multiply-accumulates of one forward pass of one input through layers of `sizes`.
pub fn network_macs(sizes: &[usize]) -> f64 {
    sizes.windows(2).map(|p| p[0] * p[1]).sum::<usize>() as f64
}

/// Running mean and variance of observations (Welford's algorithm), for the optional
/// observation normalisation.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ObsNorm {
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl ObsNorm {
    /// Largest |normalised value|.
    pub const CLIP: f64 = 10.0;

    /// Empty statistics for `dim` observations.
    pub fn new(dim: usize) -> Self {
        Self {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    /// Observation width.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Adds one observation to the statistics.
    pub fn update(&mut self, obs: &[f32]) {
        self.count += 1.0;
        for (j, &x) in obs.iter().enumerate() {
            let d = x as f64 - self.mean[j];
            self.mean[j] += d / self.count;
            self.m2[j] += d * (x as f64 - self.mean[j]);
        }
    }

    /// Normalises rows of width `dim` in place: `clip((x − mean) / (std + 1e−8))`.
    pub fn apply(&self, rows: &mut [f32]) {
        let dim = self.mean.len();
        for row in rows.chunks_mut(dim) {
            for (j, x) in row.iter_mut().enumerate() {
                let var = if self.count > 1.0 {
                    self.m2[j] / self.count
                } else {
                    1.0
                };
                let z = (*x as f64 - self.mean[j]) / (var.sqrt() + 1e-8);
                *x = z.clamp(-Self::CLIP, Self::CLIP) as f32;
            }
        }
    }
}

/// An action drawn uniformly from the action box `[−1, 1]^act_dim` (the off-policy learners'
/// warm-up steps).
pub fn uniform_action(act_dim: usize, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f32> {
    use rand::Rng;
    (0..act_dim).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// Statistics of one round of updates (means over its gradient steps).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct UpdateStats {
    /// Critic loss.
    pub critic_loss: f64,
    /// Actor loss.
    pub actor_loss: f64,
    /// The algorithm's adaptive coefficient: SAC's temperature δ, PPO (KL)'s penalty
    /// coefficient β; 0 for DDPG, PPO (CLIP) and A3C.
    pub alpha: f64,
    /// The policy's entropy per decision, nats (PPO, A3C: the Gaussian's; SAC: the
    /// estimate `−mean log π` of its squashed policy); 0 for DDPG.
    #[serde(default)]
    pub entropy: f64,
    /// PPO: the mean estimate `(r − 1) − log r` of `KL[π_old ‖ π]` over the update's
    /// minibatches (Stable-Baselines3's `approx_kl`); 0 for the others.
    #[serde(default)]
    pub approx_kl: f64,
    /// PPO (CLIP): the share of minibatch rows whose probability ratio was clipped; 0 for
    /// the others.
    #[serde(default)]
    pub clip_fraction: f64,
    /// DDPG, TD3, SAC: the mean of the (first) critic's estimate `Q(S, A)` over the
    /// minibatch (the value the critic puts on the stored actions); 0 for the others.
    #[serde(default)]
    pub q_mean: f64,
}

impl UpdateStats {
    /// Adds `other`'s statistics to these (to average them with [`UpdateStats::mean_of`]).
    pub fn add(&mut self, other: &UpdateStats) {
        self.critic_loss += other.critic_loss;
        self.actor_loss += other.actor_loss;
        self.alpha += other.alpha;
        self.entropy += other.entropy;
        self.approx_kl += other.approx_kl;
        self.clip_fraction += other.clip_fraction;
        self.q_mean += other.q_mean;
    }

    /// These sums divided by `rounds` (unchanged when there were none).
    pub fn mean_of(self, rounds: u64) -> UpdateStats {
        if rounds == 0 {
            return self;
        }
        let k = rounds as f64;
        UpdateStats {
            critic_loss: self.critic_loss / k,
            actor_loss: self.actor_loss / k,
            alpha: self.alpha / k,
            entropy: self.entropy / k,
            approx_kl: self.approx_kl / k,
            clip_fraction: self.clip_fraction / k,
            q_mean: self.q_mean / k,
        }
    }
}

/// A trained or training policy as everything outside the learner sees it: acting,
/// checkpointing and counters. Every algorithm implements it; [`crate::training::session::load_agent`]
/// returns one for evaluation (`act(obs, false)`).
pub trait Agent: Send {
    /// Observation width.
    fn obs_dim(&self) -> usize;
    /// Action width.
    fn act_dim(&self) -> usize;
    /// The action for `obs`: with exploration (noise or sampling) when `explore`, else the
    /// deterministic action.
    fn act(&mut self, obs: &[f32], explore: bool) -> Vec<f32>;
    /// Called at every episode start (resets Ornstein–Uhlenbeck noise).
    fn start_episode(&mut self) {}
    /// Sees every observation the environment produces (feeds observation normalisation).
    fn observe(&mut self, _obs: &[f32]) {}
    /// Gradient updates done so far.
    fn updates(&self) -> u64;
    /// Stores networks, optimiser moments and generator state.
    fn save(&self, tensors: &mut TensorMap) -> serde_json::Value;
    /// Restores what [`Agent::save`] stored.
    fn load(
        &mut self,
        tensors: &mut TensorMap,
        state: &serde_json::Value,
    ) -> Result<(), LearnError>;
}

/// A replay-based learner (DDPG, SAC) as [`crate::training::offpolicy::OffPolicy`] drives it.
pub trait OffPolicyAgent: Agent {
    /// A uniformly random action in `[−1, 1]^act` from the agent's generator (warm-up).
    fn random_action(&mut self) -> Vec<f32>;
    /// One gradient update from a minibatch of `memory`.
    fn update(&mut self, memory: &mut ReplayMemory) -> UpdateStats;
}

/// Refuses a checkpoint whose observation normalisation (`stored`) does not match the
/// learner's settings (`ours`): one of them normalises and the other not, or their widths
/// differ.
pub fn check_obs_norm(
    learner: &str,
    stored: Option<&ObsNorm>,
    ours: Option<&ObsNorm>,
) -> Result<(), LearnError> {
    if stored.map(ObsNorm::dim) != ours.map(ObsNorm::dim) {
        return Err(LearnError::Checkpoint(format!(
            "{learner} state: the observation normalisation does not match the settings \
             (`normalize_obs` or the observation width)"
        )));
    }
    Ok(())
}

/// Generator state as JSON: ChaCha8's seed, stream and word position restore it exactly.
pub fn rng_to_json(rng: &ChaCha8Rng) -> serde_json::Value {
    serde_json::json!({
        "seed": rng.get_seed().to_vec(),
        "stream": rng.get_stream(),
        "word_pos": rng.get_word_pos().to_string(),
    })
}

/// Inverse of [`rng_to_json`].
pub fn rng_from_json(v: &serde_json::Value) -> Result<ChaCha8Rng, LearnError> {
    let err = || LearnError::Checkpoint(format!("bad generator state {v}"));
    let seed: Vec<u8> = serde_json::from_value(v["seed"].clone()).map_err(|_| err())?;
    let seed: [u8; 32] = seed.try_into().map_err(|_| err())?;
    let mut rng = ChaCha8Rng::from_seed(seed);
    rng.set_stream(v["stream"].as_u64().ok_or_else(err)?);
    let pos: u128 = v["word_pos"]
        .as_str()
        .ok_or_else(err)?
        .parse()
        .map_err(|_| err())?;
    rng.set_word_pos(pos);
    Ok(rng)
}

/// The generator streams of a seed, one per purpose, so that no two purposes ever draw
/// from the same ChaCha8 stream ([`stream_rng`]).
pub mod streams {
    /// A learner's own generator: network initialisation, then its sampling (replay
    /// minibatches, DDPG's noise, SAC's actions), saved in its checkpoints.
    pub const LEARNER: u64 = 0;
    /// The grid-cell trainer's dropout masks (of each block's own seed, `explorer-grid`).
    pub const GRID_DROPOUT: u64 = 3;
    /// The learner benchmark's minibatches.
    pub const BENCH_BATCHES: u64 = 5;
    /// The learner benchmark's observations.
    pub const BENCH_OBSERVATIONS: u64 = 6;
    /// The Random agent's actions in an evaluation.
    pub const RANDOM_AGENT: u64 = 7;
    /// An on-policy training episode's exploration noise (of the episode's own seed).
    pub const EPISODE_NOISE: u64 = 11;
    /// The benchmark's dummy environment.
    pub const BENCH_ENVIRONMENT: u64 = 99;
}

/// A generator for purpose `stream` ([`streams`]) of the run seeded by `seed`.
pub fn stream_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// SplitMix64 of `(seed, index)`: the per-episode environment seeds.
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The widest observation a network's size is checked against (the grid observation has 518).
const MAX_INPUT_WIDTH: usize = 1024;
/// The most weights a network may have (see [`validate_actor_critic`]).
pub const MAX_WEIGHTS: usize = 100_000_000;

/// Checks the settings every actor-critic learner has (hidden widths, the two learning
/// rates, γ); errors name the field as `{prefix}.{field}`.
pub fn validate_actor_critic(
    prefix: &str,
    hidden: &[usize],
    actor_lr: f64,
    critic_lr: f64,
    gamma: f64,
) -> Result<(), LearnError> {
    let bad = |field: &str, msg: String| Err(LearnError::config(format!("{prefix}.{field}"), msg));
    if hidden.is_empty() || hidden.contains(&0) {
        return bad(
            "hidden",
            format!("needs at least one non-zero width, got {hidden:?}"),
        );
    }
    // Weights between the hidden layers, and from an input as wide as the widest
    // observation, bound what one network copy takes in memory.
    let weights = hidden
        .windows(2)
        .fold(MAX_INPUT_WIDTH.saturating_mul(hidden[0]), |n, w| {
            n.saturating_add(w[0].saturating_mul(w[1]))
        });
    if weights > MAX_WEIGHTS {
        return bad(
            "hidden",
            format!(
                "{hidden:?} makes a network of about {weights} weights; at most {MAX_WEIGHTS} \
                 (400 MB a copy in f32, and training holds several copies)"
            ),
        );
    }
    for (f, v) in [("actor_lr", actor_lr), ("critic_lr", critic_lr)] {
        if !(v.is_finite() && v > 0.0) {
            return bad(f, format!("must be a positive learning rate, got {v}"));
        }
    }
    if !(gamma > 0.0 && gamma <= 1.0) {
        return bad("gamma", format!("must lie in (0, 1], got {gamma}"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn obs_norm_standardises() {
        let mut n = ObsNorm::new(2);
        for x in [1.0f32, 2.0, 3.0, 4.0] {
            n.update(&[x, 10.0 * x]);
        }
        // mean (2.5, 25), population std (√1.25, 10√1.25).
        let mut rows = vec![4.0f32, 40.0];
        n.apply(&mut rows);
        let z = 1.5 / 1.25f64.sqrt();
        assert!(
            (rows[0] as f64 - z).abs() < 1e-5 && (rows[1] as f64 - z).abs() < 1e-5,
            "{rows:?}"
        );
    }

    #[test]
    fn generator_state_round_trips() {
        let mut a = stream_rng(5, 2);
        let _: u64 = a.random();
        let mut b = rng_from_json(&rng_to_json(&a)).unwrap();
        assert_eq!(a.random::<u64>(), b.random::<u64>());
    }
}
