//! Machinery shared by the on-policy learners (PPO, §4.2.2, and A3C, §4.2.3): their common
//! settings, the Gaussian policy with a learned, state-independent log standard deviation,
//! the storage of whole episodes and generalised advantage estimation.
//!
//! Exploration noise of training episode `e` comes from its own generator
//! ([`episode_rng`]), so an episode depends only on the policy that plays it and on its
//! index, never on which other episodes run beside it: that is what lets PPO play a batch of
//! episodes side by side in several environments and still resume a killed run exactly.

use crate::LearnError;
use crate::adapters::env::EpisodeSummary;
use crate::common::{derive_seed, stream_rng, streams, validate_actor_critic};
use explorer_nn::init::{Activation, Init};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Settings every on-policy learner has. Field docs give the `paper` preset's value
/// (Table 2) where the paper states one.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct OnPolicyConfig {
    /// Hidden layer widths of actor and critic (Table 2's "2FC-(518, 1024, ·)": `[1024]`).
    pub hidden: Vec<usize>,
    /// Actor learning rate (Table 2: 2×10⁻⁵).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub actor_lr: f64,
    /// Critic learning rate (Table 2: 10⁻⁴).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub critic_lr: f64,
    /// Discount factor γ (Table 2: 0.9).
    #[schemars(range(max = 1.0), extend("exclusiveMinimum" = 0.0))]
    pub gamma: f64,
    /// GAE λ ∈ [0, 1]; λ = 1 gives the plain advantage of Eq. 15 (discounted return minus
    /// `V(S_t)`), i.e. A3C's n-step returns. `paper`: 1.
    #[schemars(range(min = 0.0, max = 1.0))]
    pub gae_lambda: f64,
    /// Initial log standard deviation of the Gaussian policy (the same for every action
    /// dimension; learned afterwards). `paper`: 0 (σ = 1).
    #[schemars(range(min = -5.0, max = 5.0))]
    pub log_std_init: f64,
    /// Entropy bonus coefficient (added to the policy objective). `paper`: PPO 0, A3C 0.01.
    #[schemars(range(min = 0.0))]
    pub entropy_coef: f64,
    /// Scale of the value loss `(R − V)²` (the critic has its own network and optimiser, so
    /// this only matters together with gradient clipping). Default 1 (Eq. 21 as written).
    #[schemars(range(min = 0.0))]
    pub value_coef: f64,
    /// Clip each network's gradient to this global L2 norm (`None`: no clipping).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub max_grad_norm: Option<f64>,
    /// Normalise observations by running mean and standard deviation (clipped to ±10).
    /// PPO only: the statistics are frozen while a batch is played and updated from its
    /// observations after the update. Default off.
    pub normalize_obs: bool,
    /// Nonlinearity of the hidden layers of actor and critic (default `relu`; CleanRL's and
    /// Stable-Baselines3's PPO use `tanh`).
    #[serde(default)]
    pub activation: Activation,
    /// Orthogonal initialisation (gain √2 hidden, 0.01 on the policy mean, 1 on the value;
    /// zero biases), as CleanRL and Stable-Baselines3; default off (PyTorch's uniform).
    #[serde(default)]
    pub orthogonal_init: bool,
}

impl OnPolicyConfig {
    /// The initialisation of these settings for an output layer of gain `output_gain`.
    pub fn init(&self, output_gain: f64) -> Init {
        if self.orthogonal_init {
            Init::Orthogonal { output_gain }
        } else {
            Init::Uniform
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
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad(
                "gae_lambda",
                format!("must lie in [0, 1], got {}", self.gae_lambda),
            );
        }
        if !(self.log_std_init.is_finite() && self.log_std_init.abs() <= 5.0) {
            return bad(
                "log_std_init",
                format!("must lie in [−5, 5], got {}", self.log_std_init),
            );
        }
        for (f, v) in [
            ("entropy_coef", self.entropy_coef),
            ("value_coef", self.value_coef),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(f, format!("must be ≥ 0, got {v}"));
            }
        }
        if let Some(n) = self.max_grad_norm
            && !(n.is_finite() && n > 0.0)
        {
            return bad("max_grad_norm", format!("must be positive, got {n}"));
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
}

/// Samples a raw (unclipped) action `μ + σ ε`, `ε ~ N(0, I)` from `rng`, for one state.
pub fn sample_action(mean: &[f32], log_std: &[f32], rng: &mut ChaCha8Rng) -> Vec<f32> {
    mean.iter()
        .zip(log_std)
        .map(|(&m, &ls)| {
            let eps: f64 = StandardNormal.sample(rng);
            (m as f64 + (ls as f64).exp() * eps) as f32
        })
        .collect()
}

/// Table 2's "action clipping": the action sent to the game is the sample clipped to
/// `[−1, 1]`; the learner keeps the raw sample for its log-probability.
pub fn clip_action(raw: &[f32]) -> Vec<f32> {
    raw.iter().map(|a| a.clamp(-1.0, 1.0)).collect()
}

/// The exploration generator of training episode `episode` of the run seeded `seed`
/// (stream 11 of the episode's seed; the game draws from stream 0 of the same seed).
pub fn episode_rng(seed: u64, episode: u64) -> ChaCha8Rng {
    stream_rng(derive_seed(seed, episode), streams::EPISODE_NOISE)
}

/// Generalised advantage estimation (Schulman et al. 2016) over a flat run of steps, as
/// Stable-Baselines3's `RolloutBuffer.compute_returns_and_advantage`:
/// `δ_t = r_t + γ (1 − terminated_t) V'_t − V_t`, `Â_t = δ_t + γλ (1 − end_t) Â_{t+1}`.
///
/// `values[t] = V(S_t)`; `next_values[t] = V(S_{t+1})`, which at a truncation (time limit) or
/// at the cut of a rollout is the value of the final observation (bootstrapped) and at a
/// termination is ignored (a win has no future). `end[t]` marks the last step of an episode
/// or of a rollout. λ = 1 gives `Â_t = Σ γᵏ r_{t+k} + γⁿ V(S_{t+n}) − V(S_t)`, the plain
/// advantage of Eq. 15 (A3C's n-step return minus the baseline). Returns `(Â, Â + V)`.
pub fn gae(
    rewards: &[f64],
    values: &[f64],
    next_values: &[f64],
    terminated: &[bool],
    end: &[bool],
    gamma: f64,
    lambda: f64,
) -> (Vec<f64>, Vec<f64>) {
    let n = rewards.len();
    assert!(values.len() == n && next_values.len() == n && terminated.len() == n && end.len() == n);
    let mut adv = vec![0.0; n];
    let mut next_adv = 0.0;
    for t in (0..n).rev() {
        let boot = if terminated[t] { 0.0 } else { next_values[t] };
        let delta = rewards[t] + gamma * boot - values[t];
        let carry = if end[t] { 0.0 } else { next_adv };
        adv[t] = delta + gamma * lambda * carry;
        next_adv = adv[t];
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

/// One finished training episode: what the learner needs to compute its advantages.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Episode index in the run.
    pub episode: u64,
    /// Observations `S_0 … S_{T−1}`, row-major `[T, obs]` (not normalised).
    pub obs: Vec<f32>,
    /// Raw (unclipped) actions `[T, act]`.
    pub actions: Vec<f32>,
    /// Rewards `R_0 … R_{T−1}`.
    pub rewards: Vec<f32>,
    /// The episode ended inside the task (a win): its last step is not bootstrapped.
    pub terminated: bool,
    /// The final observation `S_T` (bootstrapped after a truncation).
    pub final_obs: Vec<f32>,
    /// The environment's episode report.
    pub report: EpisodeSummary,
}

impl Trajectory {
    /// An episode `episode` with no step yet.
    pub fn empty(episode: u64) -> Self {
        Self {
            episode,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: false,
            final_obs: Vec::new(),
            report: crate::adapters::env::unfinished(),
        }
    }

    /// Steps in the episode.
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// Whether the episode has no step (never true of a finished episode).
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }
}

/// Reward scaling by the running standard deviation of the discounted return, as
/// Stable-Baselines3's `VecNormalize(norm_reward=True)` and gym's `NormalizeReward` do it:
/// each environment keeps its discounted return `G ← γ G + r` (0 again after its episode
/// ends), the statistics take every environment's `G` after each step (the parallel
/// mean/variance merge, starting from a count of 10⁻⁴), and the learner sees
/// `clip(r / √(Var G + 10⁻⁸), ±10)`. The return is not centred: the reward keeps its sign.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReturnNorm {
    gamma: f64,
    count: f64,
    mean: f64,
    var: f64,
    /// Each environment's discounted return of its current episode so far.
    returns: Vec<f64>,
}

impl ReturnNorm {
    /// Largest |scaled reward|.
    pub const CLIP: f64 = 10.0;

    /// Empty statistics for `envs` environments and discount `gamma`.
    pub fn new(envs: usize, gamma: f64) -> Self {
        Self {
            gamma,
            count: 1e-4,
            mean: 0.0,
            var: 1.0,
            returns: vec![0.0; envs],
        }
    }

    /// One step of every environment (`rewards[s]`, `done[s]`: its episode ended on this
    /// step): updates the statistics and returns the scaled rewards.
    pub fn step(&mut self, rewards: &[f64], done: &[bool]) -> Vec<f64> {
        assert!(rewards.len() == self.returns.len() && done.len() == self.returns.len());
        for (g, &r) in self.returns.iter_mut().zip(rewards) {
            *g = self.gamma * *g + r;
        }
        let n = self.returns.len() as f64;
        let batch_mean = self.returns.iter().sum::<f64>() / n;
        let batch_var = self
            .returns
            .iter()
            .map(|g| (g - batch_mean) * (g - batch_mean))
            .sum::<f64>()
            / n;
        let total = self.count + n;
        let delta = batch_mean - self.mean;
        let m2 = self.var * self.count + batch_var * n + delta * delta * self.count * n / total;
        self.mean += delta * n / total;
        self.var = m2 / total;
        self.count = total;
        let scale = 1.0 / (self.var + 1e-8).sqrt();
        for (g, &d) in self.returns.iter_mut().zip(done) {
            if d {
                *g = 0.0;
            }
        }
        rewards
            .iter()
            .map(|r| (r * scale).clamp(-Self::CLIP, Self::CLIP))
            .collect()
    }

    /// The discount of the returns.
    pub fn gamma(&self) -> f64 {
        self.gamma
    }

    /// The statistics as JSON (checkpoints).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).expect("plain numbers")
    }

    /// Statistics read back from [`ReturnNorm::to_json`], checked against `envs` and `gamma`.
    pub fn from_json(v: &serde_json::Value, envs: usize, gamma: f64) -> Result<Self, LearnError> {
        let n: Self = serde_json::from_value(v.clone())
            .map_err(|e| LearnError::Checkpoint(format!("state.json `return_norm`: {e}")))?;
        if n.returns.len() != envs || n.gamma != gamma {
            return Err(LearnError::Checkpoint(format!(
                "state.json `return_norm` is for {} environments and γ = {}, the settings {envs} and {gamma}",
                n.returns.len(),
                n.gamma
            )));
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand computation, γ = 0.5, λ = 0.5, two episodes in one batch: steps 0–1 end in a
    /// truncation (bootstrapped from V(S_final) = 4), steps 2–3 in a termination.
    #[test]
    fn gae_matches_a_hand_computation_with_a_truncation_and_a_termination() {
        let r = [1.0, 2.0, 3.0, 10.0];
        let v = [0.5, 1.0, 2.0, 1.0];
        // next values: V(S_1) = 1, V(S_final) = 4, V(S_3) = 1, ignored (terminated).
        let nv = [1.0, 4.0, 1.0, 99.0];
        let term = [false, false, false, true];
        let end = [false, true, false, true];
        let (adv, ret) = gae(&r, &v, &nv, &term, &end, 0.5, 0.5);
        // δ₁ = 2 + 0.5·4 − 1 = 3;   Â₁ = 3.
        // δ₀ = 1 + 0.5·1 − 0.5 = 1; Â₀ = 1 + 0.25·3 = 1.75.
        // δ₃ = 10 − 1 = 9;          Â₃ = 9.
        // δ₂ = 3 + 0.5·1 − 2 = 1.5; Â₂ = 1.5 + 0.25·9 = 3.75.
        assert_eq!(adv, vec![1.75, 3.0, 3.75, 9.0]);
        assert_eq!(ret, vec![2.25, 4.0, 5.75, 10.0]);
        // λ = 1: the discounted return to the end plus the bootstrap, minus V (Eq. 15).
        let (adv, _) = gae(&r, &v, &nv, &term, &end, 0.5, 1.0);
        assert_eq!(adv[0], 1.0 + 0.5 * 2.0 + 0.25 * 4.0 - 0.5);
        assert_eq!(adv[2], 3.0 + 0.5 * 10.0 - 2.0);
    }

    /// The scale is the standard deviation of the discounted returns seen so far: one
    /// environment, γ = 0.5, rewards 1, 1, 1 (done on the second step) give returns 1, 1.5,
    /// then 1 again after the reset.
    #[test]
    fn return_norm_scales_by_the_std_of_discounted_returns() {
        let mut n = ReturnNorm::new(1, 0.5);
        n.step(&[1.0], &[false]);
        n.step(&[1.0], &[true]);
        let r = n.step(&[1.0], &[false])[0];
        // Returns seen: 1, 1.5, 1 (and the prior of weight 10⁻⁴ at mean 0, var 1).
        let (c0, xs) = (1e-4, [1.0f64, 1.5, 1.0]);
        let total = c0 + 3.0;
        let mean = xs.iter().sum::<f64>() / total;
        let m2 = c0 * (1.0 + mean * mean) + xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
        let expect = 1.0 / (m2 / total + 1e-8).sqrt();
        assert!((r - expect).abs() < 1e-9, "{r} vs {expect}");
        // Big rewards are clipped; the sign is kept.
        let mut n = ReturnNorm::new(2, 0.99);
        let r = n.step(&[1e6, -1e6], &[false, false]);
        assert!(r[0] > 0.0 && r[1] < 0.0 && r[0] <= ReturnNorm::CLIP);
        let back = ReturnNorm::from_json(&n.to_json(), 2, 0.99).unwrap();
        assert_eq!(back, n);
        assert!(ReturnNorm::from_json(&n.to_json(), 3, 0.99).is_err());
    }
}
