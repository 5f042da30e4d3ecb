//! Proximal Policy Optimization (§4.2.2; Schulman et al. 2017) with its two objectives:
//! PPO (KL), the KL-penalised surrogate of Eq. 18 with a fixed or adaptive coefficient β,
//! and PPO (CLIP), the clipped surrogate of Eq. 19. Separate actor and critic networks
//! (Table 2), a Gaussian policy with a learned log-std, action clipping to the box.
//!
//! One iteration, in the paper's order:
//! 1. **rollout** — the current policy `π_old` plays a batch of `episodes_per_batch` whole
//!    training episodes, side by side in as many environments (one batched forward pass per
//!    step); or, with `rollout_steps` (Stable-Baselines3's and CleanRL's structure, module
//!    `rollouts`), `envs` environments play on across updates and each batch is their next
//!    `rollout_steps` steps, episodes cut at its end;
//! 2. **advantages** — `Â_t` by GAE over the batch (λ = 1: Eq. 15), truncations and cuts
//!    bootstrapped from the value of the next observation, wins not
//!    ([`crate::common::rollout`]); optionally normalised over the batch or each minibatch;
//! 3. **policy loss** — `actor_epochs` passes (Table 2: 10) maximising Eq. 18
//!    `E[r_t(θ) Â_t − β KL[π_old ‖ π_θ]]` or Eq. 19
//!    `E[min(r_t(θ) Â_t, clip(r_t(θ), 1 − ε, 1 + ε) Â_t)]`, `r_t = π_θ(A_t|S_t) / π_old(A_t|S_t)`,
//!    plus an optional entropy bonus; with an adaptive β, β is halved or doubled afterwards
//!    when the KL fell below `target/1.5` or rose above `1.5·target` (Schulman et al., §4);
//! 4. **value loss** — `critic_epochs` passes (Table 2: 10) minimising `(R_t − V(S_t))²`,
//!    `R_t = Â_t + V_old(S_t)`.
//!
//! Steps 3 and 4 touch disjoint networks, so they run side by side (`rayon::join`, when the
//! pool has two threads) from their own generators: the result is the same with one thread
//! or two. With `joint_update` (Stable-Baselines3's update) they run together instead: each
//! minibatch makes one step of the policy loss plus `value_coef` × the value loss, through one
//! gradient-norm clip over both networks.
//!
//! Each pass runs over the batch in shuffled minibatches, or as one full-batch step when
//! `minibatch_size` is `None`; with `target_kl` the policy passes stop once the batch's
//! KL from `π_old` exceeds it. A recurrent learner (`recurrent`) trains on sequences of
//! `sequence_length` steps from the states its networks had there (`batch`).
//!
//! Code map: this file holds the settings, the objectives and the update; `batch` lays a
//! batch out for minibatches; `train` is the whole-episode family and its checkpoints,
//! `rollouts` the fixed-length one.

mod batch;
mod rollouts;
mod train;

pub use rollouts::PpoRolloutRun;
pub use train::{PpoRun, bench};

use crate::LearnError;
use crate::adapters::env::Environment;
use crate::common::onpolicy::{OnPolicyConfig, Trajectory, clip_action, gae, sample_action};
use crate::common::{Agent, ObsNorm, UpdateStats, rng_from_json, rng_to_json};
use crate::preset::Preset;
use crate::registry::{LearnerConfig, MakeEnv};
use crate::training::run_folder::EpisodeRow;
use crate::training::trainer::{TrainOptions, TrainSummary};
use batch::{
    Chunk, ChunkBatch, EpisodePass, chunk_states, chunks, episode_pass, episode_rows, minibatches,
};
use explorer_nn::dist::{gaussian_log_density, gaussian_log_density_grad};
use explorer_nn::gru::{RecurrentMlp, RecurrentTape};
use explorer_nn::host::{HostAdam, take_shaped};
use explorer_nn::init::Activation;
use explorer_nn::optim::{AdamConfig, clip_host_grad_norm, clip_joint_grad_norm};
use explorer_nn::tensors::TensorMap;
use rand::{RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// How the penalty coefficient β of Eq. 18 is set.
#[derive(
    Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum KlPenalty {
    /// A constant β.
    Fixed {
        /// β.
        beta: f64,
    },
    /// β adapted after each policy update towards a target KL (Schulman et al. 2017, §4).
    Adaptive {
        /// Starting β (Table 2: 0.5).
        beta: f64,
        /// Target KL `d_targ` per update.
        target: f64,
    },
}

impl KlPenalty {
    /// The starting β.
    pub fn initial_beta(self) -> f64 {
        match self {
            KlPenalty::Fixed { beta } | KlPenalty::Adaptive { beta, .. } => beta,
        }
    }
}

/// Which of the two PPO objectives.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Objective {
    /// Eq. 18, the KL-penalised surrogate.
    Kl(KlPenalty),
    /// Eq. 19, the clipped surrogate with ε.
    Clip {
        /// ε (Table 2: 0.2).
        epsilon: f64,
    },
}

/// The settings both PPO variants share.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct PpoConfig {
    /// The shared on-policy settings.
    #[serde(flatten)]
    pub common: OnPolicyConfig,
    /// Whole training episodes per batch, played side by side in as many environments
    /// (our choice; the paper does not state a batch). `paper`: 8.
    #[schemars(range(min = 1))]
    pub episodes_per_batch: usize,
    /// Passes of the policy loss over each batch (Table 2's "update steps of actor": 10).
    #[schemars(range(min = 1))]
    pub actor_epochs: usize,
    /// Passes of the value loss over each batch (Table 2's "update steps of critic": 10).
    #[schemars(range(min = 1))]
    pub critic_epochs: usize,
    /// Minibatch size in steps (`None`: each pass is one full-batch gradient step, the
    /// reading of Table 2 the `paper` preset takes).
    #[schemars(range(min = 1))]
    pub minibatch_size: Option<usize>,
    /// Normalise the advantages over each batch to mean 0 and standard deviation 1.
    pub normalize_advantage: bool,
    /// Stop the policy passes over a batch early once `KL[π_old ‖ π_θ]` (its mean over the
    /// batch, checked after each pass) exceeds this (`None`: always run `actor_epochs`;
    /// CleanRL's `target_kl`).
    #[serde(default)]
    #[schemars(extend("exclusiveMinimum" = 0.0))]
    pub target_kl: Option<f64>,
    /// Anneal both learning rates linearly from their value to 0 over the run's training
    /// episodes (CleanRL's `anneal_lr`; default off: constant rates).
    #[serde(default)]
    pub anneal_lr: bool,
    /// A recurrent policy and critic (ours): each network's MLP also sees the state of a
    /// GRU of this width over the episode's observations, trained by truncated
    /// backpropagation through time over `sequence_length` steps (`None`: feed-forward, the
    /// default).
    #[serde(default)]
    #[schemars(range(min = 1, max = 4096))]
    pub recurrent: Option<usize>,
    /// Steps per training sequence of a recurrent learner (default 16).
    #[serde(default = "default_sequence_length")]
    #[schemars(range(min = 1))]
    pub sequence_length: usize,
    /// With `normalize_advantage`: normalise over each minibatch instead of each batch
    /// (Stable-Baselines3's and CleanRL's way). Default off.
    #[serde(default)]
    pub normalize_per_minibatch: bool,
    /// Fixed-length rollouts (Stable-Baselines3's and CleanRL's `n_steps`): each update
    /// trains on this many steps of each of `envs` environments, which play on across
    /// updates; an episode cut at a rollout's end is bootstrapped from the value of the next
    /// observation, as a time-limit truncation is from its final one (module `rollout`).
    /// `None` (the default): batches of `episodes_per_batch` whole episodes.
    #[serde(default)]
    #[schemars(range(min = 1, max = 1_048_576))]
    pub rollout_steps: Option<usize>,
    /// Environments playing side by side with `rollout_steps` (SB3: 8).
    #[serde(default = "default_envs")]
    pub envs: usize,
    /// Stable-Baselines3's and CleanRL's update: every minibatch makes one gradient step of
    /// the policy loss plus `value_coef` × the value loss on the same rows, through one
    /// gradient-norm clip over both networks (`max_grad_norm`) and one Adam step over both
    /// (the two networks' Adam states step together, which is one Adam: it acts element by
    /// element). `actor_epochs` passes; `critic_epochs` must equal it. Default off: the
    /// policy and the value passes run apart, each network clipped on its own.
    #[serde(default)]
    pub joint_update: bool,
    /// Adam's ε (PyTorch's default 10⁻⁸; SB3's PPO and CleanRL use 10⁻⁵).
    #[serde(default = "default_adam_eps")]
    #[schemars(extend("exclusiveMinimum" = 0.0, "exclusiveMaximum" = 1.0))]
    pub adam_eps: f64,
    /// Scale each reward by the running standard deviation of the discounted return, clipped
    /// to ±10 (Stable-Baselines3's `VecNormalize(norm_reward=True)`, CleanRL's
    /// `NormalizeReward`; [`ReturnNorm`]). The value function then learns returns of order
    /// one. Fixed-length rollouts only (`rollout_steps`). Default off.
    ///
    /// [`ReturnNorm`]: crate::common::onpolicy::ReturnNorm
    #[serde(default)]
    pub normalize_reward: bool,
}

fn default_sequence_length() -> usize {
    16
}

fn default_envs() -> usize {
    8
}

fn default_adam_eps() -> f64 {
    1e-8
}

impl PpoConfig {
    /// Table 2's shared part: actor 2FC-(obs, 1024, 2), critic 2FC-(obs, 1024, 1), actor lr
    /// 2×10⁻⁵, critic lr 10⁻⁴, γ = 0.9, 10 actor and 10 critic update steps, Adam.
    /// Unstated in the paper (our choices): λ = 1 (Eq. 15's advantage), 8 episodes per
    /// batch, full-batch steps, σ starting at 1, no entropy bonus, no clipping or
    /// normalisation.
    pub fn paper() -> Self {
        Self {
            common: OnPolicyConfig {
                hidden: vec![1024],
                actor_lr: 2e-5,
                critic_lr: 1e-4,
                gamma: 0.9,
                gae_lambda: 1.0,
                log_std_init: 0.0,
                entropy_coef: 0.0,
                value_coef: 1.0,
                max_grad_norm: None,
                normalize_obs: false,
                activation: Activation::Relu,
                orthogonal_init: false,
            },
            episodes_per_batch: 8,
            actor_epochs: 10,
            critic_epochs: 10,
            minibatch_size: None,
            normalize_advantage: false,
            target_kl: None,
            anneal_lr: false,
            recurrent: None,
            sequence_length: default_sequence_length(),
            normalize_per_minibatch: false,
            rollout_steps: None,
            envs: default_envs(),
            joint_update: false,
            adam_eps: default_adam_eps(),
            normalize_reward: false,
        }
    }

    /// Our `fast` preset (docs/DECISIONS.md, measured in docs/RESULTS.md, issue 13): the
    /// networks and optimiser of CleanRL's and Stable-Baselines3's PPO — two tanh layers of
    /// 64, orthogonal initialisation, one Adam step size 3×10⁻⁴ for both networks, σ starting
    /// at 1, gradient clip 0.5, no observation normalisation (it cost most of the gap to
    /// SB3) — with γ = 0.99, λ = 0.95, 32 whole episodes per batch, minibatches of 64, 10 + 10
    /// epochs, normalised advantages, no KL stop.
    pub fn fast() -> Self {
        Self {
            common: OnPolicyConfig {
                hidden: vec![64, 64],
                actor_lr: 3e-4,
                critic_lr: 3e-4,
                gamma: 0.99,
                gae_lambda: 0.95,
                log_std_init: 0.0,
                entropy_coef: 0.0,
                value_coef: 1.0,
                max_grad_norm: Some(0.5),
                normalize_obs: false,
                activation: Activation::Tanh,
                orthogonal_init: true,
            },
            episodes_per_batch: 32,
            actor_epochs: 10,
            critic_epochs: 10,
            minibatch_size: Some(64),
            normalize_advantage: true,
            target_kl: None,
            anneal_lr: false,
            recurrent: None,
            sequence_length: default_sequence_length(),
            normalize_per_minibatch: false,
            rollout_steps: None,
            envs: default_envs(),
            joint_update: false,
            adam_eps: default_adam_eps(),
            normalize_reward: false,
        }
    }

    /// The `standard` preset: Stable-Baselines3's `PPO("MlpPolicy")`, the structure RL
    /// users know (CleanRL's `ppo_continuous_action` is the same but for its observation and
    /// reward normalisation and its annealed step size; `../shared/notes/ppo-reference.md`):
    /// 8 environments × rollouts of 2,048 steps, 10 epochs of minibatches of 64, one Adam
    /// (3×10⁻⁴, ε = 10⁻⁵) over both networks through one gradient-norm clip of 0.5, value
    /// loss × 0.5, γ = 0.99, λ = 0.95, advantages normalised per minibatch, tanh networks
    /// with orthogonal initialisation (gains √2, 0.01 on the policy mean, 1 on the value), σ
    /// starting at 1, no entropy bonus, no observation normalisation, no KL stop.
    ///
    /// One setting differs from SB3's defaults, measured on validation games under the
    /// paper's protocol (docs/DECISIONS.md): two hidden layers of 128, not 64 (mean WR
    /// 66.8 % against 55.1 % over four seeds). `--set hidden=[64,64]` gives SB3's defaults
    /// exactly.
    pub fn standard() -> Self {
        let fast = Self::fast();
        Self {
            common: OnPolicyConfig {
                hidden: vec![128, 128],
                value_coef: 0.5,
                ..fast.common
            },
            normalize_per_minibatch: true,
            rollout_steps: Some(2048),
            envs: 8,
            joint_update: true,
            adam_eps: 1e-5,
            ..fast
        }
    }

    /// Adam with step size `lr` and this config's ε.
    fn adam(&self, lr: f64) -> AdamConfig {
        AdamConfig {
            eps: self.adam_eps,
            ..AdamConfig::with_lr(lr)
        }
    }

    /// Checks every field; errors name it as `{prefix}.{field}`.
    pub fn validate(&self, prefix: &str) -> Result<(), LearnError> {
        self.common.validate(prefix)?;
        let bad =
            |field: &str, msg: &str| Err(LearnError::config(format!("{prefix}.{field}"), msg));
        if self.episodes_per_batch == 0 {
            return bad("episodes_per_batch", "must be at least 1");
        }
        if self.actor_epochs == 0 {
            return bad("actor_epochs", "must be at least 1");
        }
        if self.critic_epochs == 0 {
            return bad("critic_epochs", "must be at least 1");
        }
        if let Some(kl) = self.target_kl
            && !(kl.is_finite() && kl > 0.0)
        {
            return bad("target_kl", "must be positive (or null: no early stop)");
        }
        if self.minibatch_size == Some(0) {
            return bad("minibatch_size", "must be at least 1 (or null: full batch)");
        }
        if self.recurrent == Some(0) || self.recurrent.is_some_and(|h| h > 4096) {
            return bad(
                "recurrent",
                "a GRU width of 1 to 4096 (or null: feed-forward)",
            );
        }
        if self.sequence_length == 0 {
            return bad("sequence_length", "must be at least 1");
        }
        if let Some(n) = self.rollout_steps {
            if n == 0 || n > 1 << 20 {
                return bad(
                    "rollout_steps",
                    "steps per environment per rollout, 1 to 1,048,576 (or null: whole episodes)",
                );
            }
            if self.envs == 0 || self.envs > 4096 {
                return bad("envs", "environments side by side, 1 to 4096");
            }
            if self.recurrent.is_some() {
                return bad(
                    "rollout_steps",
                    "fixed-length rollouts are for feed-forward learners: a recurrent one \
                     (`recurrent`) trains on whole episodes (set rollout_steps=null)",
                );
            }
        }
        if self.joint_update && self.critic_epochs != self.actor_epochs {
            return bad(
                "critic_epochs",
                "must equal actor_epochs with joint_update (one pass trains both networks)",
            );
        }
        if !(self.adam_eps.is_finite() && self.adam_eps > 0.0 && self.adam_eps < 1.0) {
            return bad("adam_eps", "Adam's ε must lie in (0, 1), e.g. 1e-8 or 1e-5");
        }
        if self.normalize_reward && self.rollout_steps.is_none() {
            return bad(
                "normalize_reward",
                "needs fixed-length rollouts (set rollout_steps, e.g. 2048, or --preset standard)",
            );
        }
        Ok(())
    }
}

/// PPO (KL) settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct PpoKlConfig {
    /// The shared PPO settings.
    #[serde(flatten)]
    pub ppo: PpoConfig,
    /// The penalty coefficient β of Eq. 18.
    pub penalty: KlPenalty,
}

impl PpoKlConfig {
    /// Table 2: β = 0.5, adapted towards a KL of 0.01 per update (our reading of "fixed or
    /// adaptive"; `KlPenalty::Fixed` keeps β = 0.5).
    pub fn paper() -> Self {
        Self {
            ppo: PpoConfig::paper(),
            penalty: KlPenalty::Adaptive {
                beta: 0.5,
                target: 0.01,
            },
        }
    }

    /// Our `fast` preset: [`PpoConfig::fast`], β adaptive from 0.5 towards 0.01.
    pub fn fast() -> Self {
        Self {
            ppo: PpoConfig::fast(),
            ..Self::paper()
        }
    }

    /// The `standard` preset: [`PpoConfig::standard`] (SB3's PPO has no KL variant; its
    /// structure with Eq. 18's penalty), β adaptive from 0.5 towards 0.01.
    pub fn standard() -> Self {
        Self {
            ppo: PpoConfig::standard(),
            ..Self::paper()
        }
    }

    /// Eq. 18's objective with this penalty.
    pub fn objective(&self) -> Objective {
        Objective::Kl(self.penalty)
    }

    /// Checks every field (errors name it, e.g. `ppo-kl.actor_lr`).
    pub fn validate(&self) -> Result<(), LearnError> {
        self.ppo.validate("ppo-kl")?;
        let ok = match self.penalty {
            KlPenalty::Fixed { beta } => beta.is_finite() && beta >= 0.0,
            KlPenalty::Adaptive { beta, target } => beta > 0.0 && target > 0.0,
        };
        if ok {
            Ok(())
        } else {
            Err(LearnError::config(
                "ppo-kl.penalty",
                format!(
                    "β must be ≥ 0 (> 0 when adaptive) and the target KL > 0, got {:?}",
                    self.penalty
                ),
            ))
        }
    }
}

/// PPO (CLIP) settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct PpoClipConfig {
    /// The shared PPO settings.
    #[serde(flatten)]
    pub ppo: PpoConfig,
    /// The clipping coefficient ε of Eq. 19 (Table 2: 0.2).
    #[schemars(extend("exclusiveMinimum" = 0.0, "exclusiveMaximum" = 1.0))]
    pub clip_epsilon: f64,
}

impl PpoClipConfig {
    /// Table 2: ε = 0.2.
    pub fn paper() -> Self {
        Self {
            ppo: PpoConfig::paper(),
            clip_epsilon: 0.2,
        }
    }

    /// Our `fast` preset: [`PpoConfig::fast`], ε = 0.2.
    pub fn fast() -> Self {
        Self {
            ppo: PpoConfig::fast(),
            clip_epsilon: 0.2,
        }
    }

    /// The `standard` preset: Stable-Baselines3's PPO defaults ([`PpoConfig::standard`]),
    /// ε = 0.2.
    pub fn standard() -> Self {
        Self {
            ppo: PpoConfig::standard(),
            clip_epsilon: 0.2,
        }
    }

    /// Eq. 19's objective with this ε.
    pub fn objective(&self) -> Objective {
        Objective::Clip {
            epsilon: self.clip_epsilon,
        }
    }

    /// Checks every field (errors name it, e.g. `ppo-clip.clip_epsilon`).
    pub fn validate(&self) -> Result<(), LearnError> {
        self.ppo.validate("ppo-clip")?;
        if !(self.clip_epsilon > 0.0 && self.clip_epsilon < 1.0) {
            return Err(LearnError::config(
                "ppo-clip.clip_epsilon",
                format!("must lie in (0, 1), got {}", self.clip_epsilon),
            ));
        }
        Ok(())
    }
}

/// Trains PPO with `objective` on the environments of `make_env`: on fixed-length rollouts
/// over the environments when `cfg.rollout_steps` is set, else on batches of whole episodes.
fn train_ppo<E: Environment + Send>(
    make_env: MakeEnv<'_, E>,
    cfg: &PpoConfig,
    objective: Objective,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    if cfg.rollout_steps.is_some() {
        let mut family = PpoRolloutRun::new(make_env, cfg, objective, opts.seed)?;
        crate::training::trainer::train(&mut family, opts, on_episode)
    } else {
        let mut family = PpoRun::new(make_env, cfg, objective, opts.seed)?;
        crate::training::trainer::train(&mut family, opts, on_episode)
    }
}

/// [`LearnerConfig`] for a PPO variant's settings (a `ppo` field and an `objective()`).
macro_rules! ppo_learner {
    ($config:ty) => {
        impl LearnerConfig for $config {
            fn preset(preset: Preset) -> Self {
                match preset {
                    Preset::Paper => Self::paper(),
                    Preset::Fast => Self::fast(),
                    Preset::Standard => Self::standard(),
                }
            }

            fn check(&self) -> Result<(), LearnError> {
                self.validate()
            }

            fn hidden_mut(&mut self) -> &mut Vec<usize> {
                &mut self.ppo.common.hidden
            }

            fn on_policy_mut(&mut self) -> Option<&mut OnPolicyConfig> {
                Some(&mut self.ppo.common)
            }

            fn ppo(&self) -> Option<(&PpoConfig, Objective)> {
                Some((&self.ppo, self.objective()))
            }

            fn ppo_mut(&mut self) -> Option<&mut PpoConfig> {
                Some(&mut self.ppo)
            }

            fn agent(
                &self,
                obs_dim: usize,
                act_dim: usize,
                rng: ChaCha8Rng,
            ) -> Result<Box<dyn Agent>, LearnError> {
                let ppo = Ppo::new(self.ppo.clone(), self.objective(), obs_dim, act_dim, rng)?;
                Ok(Box::new(ppo))
            }

            fn train<E: Environment + Send>(
                &self,
                make_env: MakeEnv<'_, E>,
                opts: &TrainOptions,
                on_episode: &mut dyn FnMut(&EpisodeRow),
            ) -> Result<TrainSummary, LearnError> {
                train_ppo(make_env, &self.ppo, self.objective(), opts, on_episode)
            }
        }
    };
}

ppo_learner!(PpoKlConfig);
ppo_learner!(PpoClipConfig);

/// The adaptive rule of Schulman et al. (2017, §4): β/2 when `kl < target/1.5`, 2β when
/// `kl > 1.5·target`, else unchanged (kept within [10⁻⁴, 10³]).
pub fn adapt_beta(beta: f64, kl: f64, target: f64) -> f64 {
    let b = if kl < target / 1.5 {
        beta / 2.0
    } else if kl > target * 1.5 {
        beta * 2.0
    } else {
        beta
    };
    b.clamp(1e-4, 1e3)
}

/// A PPO learner (either objective). Its networks are host networks ([`RecurrentMlp`]: an
/// MLP, optionally on the state of a GRU); the update writes out the gradients of Eq. 18/19
/// and of the value loss (modules [`explorer_nn::host`], [`explorer_nn::gru`]).
pub struct Ppo {
    cfg: PpoConfig,
    objective: Objective,
    obs_dim: usize,
    act_dim: usize,
    /// The policy's minibatch shuffling and `act(·, true)` outside training; each update
    /// also draws the critic's generator from it.
    rng: ChaCha8Rng,
    actor: Actor,
    critic: Critic,
    /// Current β of Eq. 18 (PPO (KL) only).
    beta: f64,
    norm: Option<ObsNorm>,
    updates: u64,
    last: UpdateStats,
    /// The actor's recurrent state while acting through [`Agent::act`] (reset by
    /// [`Agent::start_episode`]).
    act_state: Vec<f32>,
}

/// The policy `π_θ = N(μ_θ(s), σ²)`: the mean network (and its memory), the
/// state-independent `log σ`, and Adam over both (the network's parameters, then `log σ`).
struct Actor {
    net: RecurrentMlp,
    log_std: Vec<f32>,
    opt: HostAdam,
}

/// The value function `V(s)` and its Adam.
struct Critic {
    net: RecurrentMlp,
    opt: HostAdam,
}

/// Per-row quantities of the Gaussian policy on a minibatch, for the policy loss.
struct PolicyRows {
    /// `∂L/∂μ`, `[m, act]`.
    d_mean: Vec<f32>,
    /// `∂L/∂log σ`, `[act]`.
    d_log_std: Vec<f32>,
    /// The loss and the diagnostics of the minibatch.
    stats: PolicyStats,
}

/// What one policy-loss evaluation reports besides its gradient (the quantities
/// Stable-Baselines3 logs as `train/policy_gradient_loss`, `train/approx_kl`,
/// `train/clip_fraction` and, negated, `train/entropy_loss`); sums over minibatches until
/// [`PolicyStats::mean_of`].
#[derive(Clone, Copy, Debug, Default)]
struct PolicyStats {
    /// The policy loss `−mean(Eq. 18 or 19) − c_H · H[π]`.
    loss: f64,
    /// The estimate `mean((r − 1) − log r)` of `KL[π_old ‖ π]` (Schulman's `k3`).
    approx_kl: f64,
    /// The share of rows whose ratio lies outside `[1 − ε, 1 + ε]` (0 for Eq. 18).
    clip_fraction: f64,
    /// The policy's entropy per decision, nats.
    entropy: f64,
}

impl PolicyStats {
    fn add(&mut self, o: PolicyStats) {
        self.loss += o.loss;
        self.approx_kl += o.approx_kl;
        self.clip_fraction += o.clip_fraction;
        self.entropy += o.entropy;
    }

    fn mean_of(self, n: u64) -> PolicyStats {
        let k = n.max(1) as f64;
        PolicyStats {
            loss: self.loss / k,
            approx_kl: self.approx_kl / k,
            clip_fraction: self.clip_fraction / k,
            entropy: self.entropy / k,
        }
    }
}

/// What steps 3 and 4 read of a batch: observations (normalised), actions, the advantages
/// and returns of step 2, and the old policy with the recurrent states of both networks.
struct BatchData {
    /// Observation width.
    obs_dim: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    episodes: Vec<(usize, usize)>,
    chunks: Vec<Chunk>,
    adv: Vec<f64>,
    returns: Vec<f64>,
    old_mean: Vec<f32>,
    old_log_std: Vec<f32>,
    old_logp: Vec<f64>,
    actor_states: Vec<f32>,
    critic_states: Vec<f32>,
}

impl Ppo {
    /// A fresh learner; networks (actor, then critic) are initialised from `rng`, which the
    /// learner then keeps for minibatch shuffling.
    pub fn new(
        cfg: PpoConfig,
        objective: Objective,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        cfg.validate("ppo")?;
        let c = &cfg.common;
        let net = |out: usize, gain: f64, rng: &mut ChaCha8Rng| {
            RecurrentMlp::new(
                obs_dim,
                out,
                &c.hidden,
                c.activation,
                c.init(gain),
                cfg.recurrent,
                rng,
            )
        };
        let actor_net = net(act_dim, 0.01, &mut rng);
        let log_std = vec![c.log_std_init as f32; act_dim];
        let critic_net = net(1, 1.0, &mut rng);
        let mut actor_params: Vec<Vec<f32>> = actor_net.zero_grads();
        actor_params.push(log_std.clone());
        let actor = Actor {
            opt: HostAdam::new(cfg.adam(c.actor_lr), &actor_params),
            net: actor_net,
            log_std,
        };
        let critic = Critic {
            opt: HostAdam::new(cfg.adam(c.critic_lr), &critic_net.zero_grads()),
            net: critic_net,
        };
        let beta = match objective {
            Objective::Kl(p) => p.initial_beta(),
            Objective::Clip { .. } => 0.0,
        };
        let norm = c.normalize_obs.then(|| ObsNorm::new(obs_dim));
        let act_state = vec![0.0; actor.net.state_dim()];
        Ok(Self {
            cfg,
            objective,
            obs_dim,
            act_dim,
            rng,
            actor,
            critic,
            beta,
            norm,
            updates: 0,
            last: UpdateStats::default(),
            act_state,
        })
    }

    /// Width of the actor's recurrent state (0: feed-forward).
    pub fn state_dim(&self) -> usize {
        self.actor.net.state_dim()
    }

    /// Normalised copies of observation rows (unchanged without normalisation).
    fn normalized(&self, mut rows: Vec<f32>) -> Vec<f32> {
        if let Some(n) = &self.norm {
            n.apply(&mut rows);
        }
        rows
    }

    /// Policy means for `n` rows (`[n, obs]`, not normalised) whose actor states `h`
    /// (`[n, H]`; empty when feed-forward) advance by one step, and the log-std row.
    pub fn policy(&self, rows: Vec<f32>, n: usize, h: &mut [f32]) -> (Vec<f32>, Vec<f32>) {
        let x = self.normalized(rows);
        (self.actor.net.step(&x, h, n), self.actor.log_std.clone())
    }

    /// Steps 2–4 of the module docs on one batch of whole episodes (episode order);
    /// `progress ∈ [0, 1]` is the share of the run's training episodes played before it (the
    /// learning rates' schedule).
    pub fn update(&mut self, batch: &[Trajectory], progress: f64) -> UpdateStats {
        let lr_frac = if self.cfg.anneal_lr {
            (1.0 - progress).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let data = self.prepare(batch);
        let ((policy, actor_steps), critic_loss) = if self.cfg.joint_update {
            self.train_joint(&data, lr_frac)
        } else {
            let mut critic_rng = ChaCha8Rng::seed_from_u64(self.rng.next_u64());
            let (objective, beta) = (self.objective, self.beta);
            let (cfg, actor, critic, rng) =
                (&self.cfg, &mut self.actor, &mut self.critic, &mut self.rng);
            rayon::join(
                || actor.train(cfg, objective, beta, &data, lr_frac, rng),
                || critic.train(cfg, &data, lr_frac, &mut critic_rng),
            )
        };
        if let Objective::Kl(KlPenalty::Adaptive { target, .. }) = self.objective {
            let kl = self.actor.batch_kl(&data);
            self.beta = adapt_beta(self.beta, kl, target);
        }
        if let Some(norm) = &mut self.norm {
            for t in batch {
                for row in t.obs.chunks(self.obs_dim) {
                    norm.update(row);
                }
            }
        }
        self.updates += actor_steps;
        self.last = UpdateStats {
            critic_loss,
            actor_loss: policy.loss,
            alpha: self.beta,
            entropy: policy.entropy,
            approx_kl: policy.approx_kl,
            clip_fraction: policy.clip_fraction,
            q_mean: 0.0,
        };
        self.last
    }

    /// Steps 3 and 4 together (`joint_update`, Stable-Baselines3's and CleanRL's update):
    /// `actor_epochs` passes over the batch in minibatches, each one gradient step of the
    /// policy loss plus `value_coef` × the value loss on the same rows, both networks'
    /// gradients clipped to one global norm, one Adam step over both. Returns the mean
    /// policy loss and diagnostics with the steps taken, and the mean value loss.
    fn train_joint(&mut self, data: &BatchData, lr_frac: f64) -> ((PolicyStats, u64), f64) {
        let (objective, beta) = (self.objective, self.beta);
        let (cfg, actor, critic, rng) =
            (&self.cfg, &mut self.actor, &mut self.critic, &mut self.rng);
        let (actor_lr, critic_lr) = (
            cfg.common.actor_lr * lr_frac,
            cfg.common.critic_lr * lr_frac,
        );
        let (mut actor_tape, mut critic_tape) =
            (RecurrentTape::default(), RecurrentTape::default());
        let (mut actor_grads, mut critic_grads) = (actor.zero_grads(), critic.net.zero_grads());
        let (mut policy, mut critic_loss, mut steps) = (PolicyStats::default(), 0.0, 0u64);
        for _ in 0..cfg.actor_epochs {
            for mb in minibatches(cfg, &data.chunks, rng) {
                policy.add(actor.gradient(
                    cfg,
                    objective,
                    beta,
                    data,
                    &mb,
                    &mut actor_tape,
                    &mut actor_grads,
                ));
                critic_loss += critic.gradient(cfg, data, &mb, &mut critic_tape, &mut critic_grads);
                if let Some(max) = cfg.common.max_grad_norm {
                    clip_joint_grad_norm(&mut [&mut actor_grads, &mut critic_grads], max);
                }
                actor.step(&actor_grads, actor_lr);
                critic.step(&critic_grads, critic_lr);
                steps += 1;
            }
            if cfg.target_kl.is_some_and(|t| actor.batch_kl(data) > t) {
                break;
            }
        }
        let n = steps.max(1) as f64;
        ((policy.mean_of(steps), steps), critic_loss / n)
    }

    /// Step 2 and the old policy: the batch laid out for minibatches, `(Â, R)` by GAE from
    /// the critic over whole episodes, and `π_old`'s means, log-std and log-probabilities of
    /// the taken actions, with both networks' recurrent states.
    fn prepare(&self, batch: &[Trajectory]) -> BatchData {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let raw_obs: Vec<f32> = batch.iter().flat_map(|t| t.obs.iter().copied()).collect();
        let obs = self.normalized(raw_obs);
        let actions: Vec<f32> = batch
            .iter()
            .flat_map(|t| t.actions.iter().copied())
            .collect();
        let episodes = episode_rows(batch);
        let finals: Vec<Option<Vec<f32>>> = batch
            .iter()
            .map(|t| (!t.terminated).then(|| self.normalized(t.final_obs.clone())))
            .collect();
        let values = episode_pass(&self.critic.net, &obs, od, &episodes, &finals);
        let (adv, returns) = self.advantages(batch, &values);
        let old = episode_pass(&self.actor.net, &obs, od, &episodes, &[]);
        let old_log_std = self.actor.log_std.clone();
        let n = actions.len() / ad;
        let old_logp = (0..n)
            .map(|i| {
                gaussian_log_density(
                    &old.outputs[i * ad..(i + 1) * ad],
                    &old_log_std,
                    &actions[i * ad..(i + 1) * ad],
                )
            })
            .collect();
        BatchData {
            obs_dim: od,
            chunks: chunks(&self.cfg, &episodes),
            obs,
            actions,
            episodes,
            adv,
            returns,
            old_mean: old.outputs,
            old_log_std,
            old_logp,
            actor_states: old.states,
            critic_states: values.states,
        }
    }

    /// `(Â, R = Â + V_old)` for every step of the batch by GAE (Eq. 15 at λ = 1),
    /// truncations bootstrapped from their final observation, wins not; `Â` optionally
    /// normalised.
    fn advantages(&self, batch: &[Trajectory], pass: &EpisodePass) -> (Vec<f64>, Vec<f64>) {
        let c = &self.cfg.common;
        let values: Vec<f64> = pass.outputs.iter().map(|&v| f64::from(v)).collect();
        let n = values.len();
        let mut rewards = Vec::with_capacity(n);
        let mut next_values = Vec::with_capacity(n);
        let (mut terminated, mut end) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut row = 0;
        for (e, t) in batch.iter().enumerate() {
            for i in 0..t.len() {
                rewards.push(t.rewards[i] as f64);
                let last = i + 1 == t.len();
                next_values.push(if !last {
                    values[row + i + 1]
                } else if t.terminated {
                    0.0
                } else {
                    f64::from(pass.after_end[e][0])
                });
                terminated.push(last && t.terminated);
                end.push(last);
            }
            row += t.len();
        }
        let (mut adv, returns) = gae(
            &rewards,
            &values,
            &next_values,
            &terminated,
            &end,
            c.gamma,
            c.gae_lambda,
        );
        if self.cfg.normalize_advantage && !self.cfg.normalize_per_minibatch && n > 1 {
            let mean = adv.iter().sum::<f64>() / n as f64;
            let std = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
            adv.iter_mut().for_each(|a| *a = (*a - mean) / (std + 1e-8));
        }
        (adv, returns)
    }
}

/// The advantages of a minibatch's `rows`, normalised over the minibatch where `cfg` says so.
fn minibatch_advantages(cfg: &PpoConfig, rows: &[usize], adv: &[f64]) -> Vec<f64> {
    let mut a: Vec<f64> = rows.iter().map(|&r| adv[r]).collect();
    let n = a.len();
    if cfg.normalize_advantage && cfg.normalize_per_minibatch && n > 1 {
        let mean = a.iter().sum::<f64>() / n as f64;
        let std = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        a.iter_mut().for_each(|x| *x = (*x - mean) / (std + 1e-8));
    }
    a
}

impl Actor {
    /// Step 3: `actor_epochs` passes of the policy loss (Eq. 18 or 19) over the batch, the
    /// learning rate scaled by `lr_frac`; with `target_kl` the passes stop once the batch's
    /// KL from `π_old` exceeds it. Returns the mean loss and diagnostics and the gradient
    /// steps taken.
    fn train(
        &mut self,
        cfg: &PpoConfig,
        objective: Objective,
        beta: f64,
        data: &BatchData,
        lr_frac: f64,
        rng: &mut ChaCha8Rng,
    ) -> (PolicyStats, u64) {
        let lr = cfg.common.actor_lr * lr_frac;
        let mut tape = RecurrentTape::default();
        let mut grads = self.zero_grads();
        let (mut sum, mut steps) = (PolicyStats::default(), 0u64);
        for _ in 0..cfg.actor_epochs {
            for mb in minibatches(cfg, &data.chunks, rng) {
                sum.add(self.gradient(cfg, objective, beta, data, &mb, &mut tape, &mut grads));
                if let Some(max) = cfg.common.max_grad_norm {
                    clip_host_grad_norm(&mut grads, max);
                }
                self.step(&grads, lr);
                steps += 1;
            }
            if cfg.target_kl.is_some_and(|t| self.batch_kl(data) > t) {
                break;
            }
        }
        (sum.mean_of(steps), steps)
    }

    /// Zero gradients of the mean network's parameters, then `log σ`.
    fn zero_grads(&self) -> Vec<Vec<f32>> {
        let mut grads = self.net.zero_grads();
        grads.push(vec![0.0; self.log_std.len()]);
        grads
    }

    /// The policy loss (Eq. 18 or 19) of minibatch `mb` and its gradient, written into
    /// `grads` (the mean network's parameters, then `log σ`); returns the loss and its
    /// diagnostics.
    #[allow(clippy::too_many_arguments)]
    fn gradient(
        &self,
        cfg: &PpoConfig,
        objective: Objective,
        beta: f64,
        data: &BatchData,
        mb: &[Chunk],
        tape: &mut RecurrentTape,
        grads: &mut [Vec<f32>],
    ) -> PolicyStats {
        let (ad, od, hd) = (self.log_std.len(), data.obs_dim, self.net.state_dim());
        let cb = ChunkBatch::of(mb);
        let x = cb.gather(&data.obs, od);
        let h0 = chunk_states(&data.actor_states, hd, mb);
        let out = self.net.forward(&x, &h0, cb.steps, cb.chunks, tape);
        let mean = cb.compact(out, ad);
        let rows: Vec<usize> = cb.rows.iter().map(|&(_, r)| r).collect();
        let loss = self.policy_loss(
            objective,
            beta,
            cfg.common.entropy_coef,
            &mean,
            &gather(&rows, &data.actions, ad),
            &gather(&rows, &data.old_mean, ad),
            &data.old_log_std,
            &rows.iter().map(|&r| data.old_logp[r]).collect::<Vec<_>>(),
            &minibatch_advantages(cfg, &rows, &data.adv),
        );
        let last = grads.len() - 1;
        let (net, tail) = grads.split_at_mut(last);
        self.net.backward(tape, &cb.scatter(&loss.d_mean, ad), net);
        tail[0].copy_from_slice(&loss.d_log_std);
        loss.stats
    }

    /// One Adam step of the mean network and `log σ` along `grads`, step size `lr`.
    fn step(&mut self, grads: &[Vec<f32>], lr: f64) {
        let mut params = self.net.params_mut();
        params.push(&mut self.log_std);
        self.opt.step_with_lr(&mut params, grads, lr);
    }

    /// Step 3 on one minibatch of `m` rows with policy means `mean`: the loss
    /// `−mean(Eq. 18 or 19) − c_H · H[π]` and its gradient with respect to `μ` and `log σ`.
    ///
    /// With `z = (a − μ)/σ`: `∂ log π/∂μ = z/σ`, `∂ log π/∂ log σ = z² − 1`; the ratio
    /// `r = exp(log π − log π_old)` has `∂r/∂ log π = r`. Eq. 19's `min(r Â, clip(r) Â)`
    /// passes `r Â` where the unclipped term is the smaller and nothing where the clipped one
    /// is; Eq. 18's penalty `β KL[π_old ‖ π]` adds `β (μ − μ_old)/σ²` and
    /// `β (1 − (σ_old² + (μ − μ_old)²)/σ²)`. The entropy `Σ log σ + const` adds `−c_H` to every
    /// `log σ`.
    #[allow(clippy::too_many_arguments)]
    fn policy_loss(
        &self,
        objective: Objective,
        beta: f64,
        entropy_coef: f64,
        mean: &[f32],
        actions: &[f32],
        old_mean: &[f32],
        old_log_std: &[f32],
        old_logp: &[f64],
        adv: &[f64],
    ) -> PolicyRows {
        let ad = self.log_std.len();
        let m = adv.len();
        let inv_m = 1.0 / m as f64;
        let log_std: Vec<f64> = self.log_std.iter().map(|&s| f64::from(s)).collect();
        let inv_var: Vec<f64> = log_std.iter().map(|s| (-2.0 * s).exp()).collect();
        let mut d_mean = vec![0.0f32; m * ad];
        let mut d_log_std = vec![0.0f64; ad];
        let (mut surrogate_sum, mut kl_sum, mut clipped_rows) = (0.0, 0.0, 0usize);
        for i in 0..m {
            let row = i * ad..(i + 1) * ad;
            let (mu, a) = (&mean[row.clone()], &actions[row.clone()]);
            let logp = gaussian_log_density(mu, &self.log_std, a);
            let log_ratio = logp - old_logp[i];
            let ratio = log_ratio.exp();
            kl_sum += (ratio - 1.0) - log_ratio;
            if let Objective::Clip { epsilon } = objective {
                clipped_rows += usize::from((ratio - 1.0).abs() > epsilon);
            }
            let (surrogate, d_logp, kl_row) = match objective {
                Objective::Clip { epsilon } => {
                    let unclipped = ratio * adv[i];
                    let clipped = ratio.clamp(1.0 - epsilon, 1.0 + epsilon) * adv[i];
                    if unclipped <= clipped {
                        (unclipped, unclipped, false)
                    } else {
                        (clipped, 0.0, false)
                    }
                }
                Objective::Kl(_) => (ratio * adv[i], ratio * adv[i], true),
            };
            let mut s = surrogate;
            // ∂L/∂log π for this row (L = −mean(surrogate)).
            let g = -d_logp * inv_m;
            for d in 0..ad {
                let mu = f64::from(mu[d]);
                let (mut dm, mut ds) =
                    gaussian_log_density_grad(g, mu, f64::from(a[d]), inv_var[d]);
                if kl_row {
                    let (mo, so) = (f64::from(old_mean[i * ad + d]), f64::from(old_log_std[d]));
                    let var_old = (2.0 * so).exp();
                    let dmo = mu - mo;
                    let kl = log_std[d] - so + (var_old + dmo * dmo) * 0.5 * inv_var[d] - 0.5;
                    s -= beta * kl;
                    dm += beta * inv_m * dmo * inv_var[d];
                    ds += beta * inv_m * (1.0 - (var_old + dmo * dmo) * inv_var[d]);
                }
                d_mean[i * ad + d] = dm as f32;
                d_log_std[d] += ds;
            }
            surrogate_sum += s;
        }
        let c_h = entropy_coef;
        let entropy = explorer_nn::dist::diagonal_gaussian_entropy(&log_std);
        PolicyRows {
            d_mean,
            d_log_std: d_log_std.iter().map(|d| (d - c_h) as f32).collect(),
            stats: PolicyStats {
                loss: -surrogate_sum * inv_m - c_h * entropy,
                approx_kl: kl_sum * inv_m,
                clip_fraction: clipped_rows as f64 * inv_m,
                entropy,
            },
        }
    }

    /// `KL[π_old ‖ π_θ]` of the current policy, its mean over the batch's rows.
    fn batch_kl(&self, data: &BatchData) -> f64 {
        let ad = self.log_std.len();
        let mean = episode_pass(&self.net, &data.obs, data.obs_dim, &data.episodes, &[]).outputs;
        let n = mean.len() / ad;
        let mut kl = 0.0;
        for d in 0..ad {
            let (s, so) = (f64::from(self.log_std[d]), f64::from(data.old_log_std[d]));
            let (var, var_old) = ((2.0 * s).exp(), (2.0 * so).exp());
            for i in 0..n {
                let dm = f64::from(mean[i * ad + d]) - f64::from(data.old_mean[i * ad + d]);
                kl += s - so + (var_old + dm * dm) / (2.0 * var) - 0.5;
            }
        }
        kl / n as f64
    }
}

impl Critic {
    /// Step 4: `critic_epochs` passes of the value loss, Eq. 21's `(R − V)²` with
    /// `R = Â + V_old`, the learning rate scaled by `lr_frac`. Returns the mean loss.
    fn train(
        &mut self,
        cfg: &PpoConfig,
        data: &BatchData,
        lr_frac: f64,
        rng: &mut ChaCha8Rng,
    ) -> f64 {
        let lr = cfg.common.critic_lr * lr_frac;
        let mut tape = RecurrentTape::default();
        let mut grads = self.net.zero_grads();
        let (mut loss_sum, mut steps) = (0.0, 0u64);
        for _ in 0..cfg.critic_epochs {
            for mb in minibatches(cfg, &data.chunks, rng) {
                loss_sum += self.gradient(cfg, data, &mb, &mut tape, &mut grads);
                if let Some(max) = cfg.common.max_grad_norm {
                    clip_host_grad_norm(&mut grads, max);
                }
                self.step(&grads, lr);
                steps += 1;
            }
        }
        loss_sum / steps.max(1) as f64
    }

    /// The value loss `value_coef · mean (R − V)²` of minibatch `mb` and its gradient,
    /// written into `grads`; returns the loss.
    fn gradient(
        &self,
        cfg: &PpoConfig,
        data: &BatchData,
        mb: &[Chunk],
        tape: &mut RecurrentTape,
        grads: &mut [Vec<f32>],
    ) -> f64 {
        let (od, hd, vc) = (data.obs_dim, self.net.state_dim(), cfg.common.value_coef);
        let cb = ChunkBatch::of(mb);
        let x = cb.gather(&data.obs, od);
        let h0 = chunk_states(&data.critic_states, hd, mb);
        let out = self.net.forward(&x, &h0, cb.steps, cb.chunks, tape);
        let v = cb.compact(out, 1);
        let m = v.len();
        let mut dv = vec![0.0f32; m];
        let mut loss = 0.0;
        for (j, &(_, r)) in cb.rows.iter().enumerate() {
            let e = f64::from(v[j]) - data.returns[r];
            loss += e * e;
            dv[j] = (2.0 * vc * e / m as f64) as f32;
        }
        self.net.backward(tape, &cb.scatter(&dv, 1), grads);
        vc * loss / m as f64
    }

    /// One Adam step of the value network along `grads`, step size `lr`.
    fn step(&mut self, grads: &[Vec<f32>], lr: f64) {
        let mut params = self.net.params_mut();
        self.opt.step_with_lr(&mut params, grads, lr);
    }
}

/// The rows `rows` of a row-major matrix of width `w`.
fn gather(rows: &[usize], src: &[f32], w: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(rows.len() * w);
    for &r in rows {
        out.extend_from_slice(&src[r * w..(r + 1) * w]);
    }
    out
}

impl Agent for Ppo {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn act_dim(&self) -> usize {
        self.act_dim
    }

    fn act(&mut self, obs: &[f32], explore: bool) -> Vec<f32> {
        let mut h = std::mem::take(&mut self.act_state);
        let (mean, log_std) = self.policy(obs.to_vec(), 1, &mut h);
        self.act_state = h;
        if explore {
            clip_action(&sample_action(&mean, &log_std, &mut self.rng))
        } else {
            clip_action(&mean)
        }
    }

    fn start_episode(&mut self) {
        self.act_state.iter_mut().for_each(|h| *h = 0.0);
    }

    fn updates(&self) -> u64 {
        self.updates
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        self.actor.net.save(t, "actor");
        t.insert(
            "actor.log_std",
            vec![1, self.act_dim],
            self.actor.log_std.clone(),
        );
        let (names, shapes) = self.actor_layout();
        self.actor.opt.save(t, "actor", &names, &shapes);
        self.critic.net.save(t, "critic");
        let (names, shapes) = self.critic.net.layout();
        self.critic.opt.save(t, "critic", &names, &shapes);
        serde_json::to_value(PpoState {
            rng: rng_to_json(&self.rng),
            beta: self.beta,
            updates: self.updates,
            obs_norm: self.norm.clone(),
            adam_steps: [self.actor.opt.t, self.critic.opt.t],
            last: self.last,
        })
        .expect("the PPO state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: PpoState = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("ppo state: {e}")))?;
        crate::common::check_obs_norm("ppo", s.obs_norm.as_ref(), self.norm.as_ref())?;
        let c = &self.cfg.common;
        self.actor.net.load(t, "actor")?;
        self.actor.log_std = take_shaped(t, "actor.log_std", &[1, self.act_dim])?;
        let (names, shapes) = self.actor_layout();
        let cfg = self.cfg.adam(c.actor_lr);
        self.actor.opt = HostAdam::load(cfg, s.adam_steps[0], t, "actor", &names, &shapes)?;
        self.critic.net.load(t, "critic")?;
        let (names, shapes) = self.critic.net.layout();
        let cfg = self.cfg.adam(c.critic_lr);
        self.critic.opt = HostAdam::load(cfg, s.adam_steps[1], t, "critic", &names, &shapes)?;
        self.rng = rng_from_json(&s.rng)?;
        self.beta = s.beta;
        self.updates = s.updates;
        self.norm = s.obs_norm;
        self.last = s.last;
        Ok(())
    }
}

impl Ppo {
    /// Names and shapes of the actor's optimised parameters: the mean network's, then
    /// `log_std`.
    fn actor_layout(&self) -> (Vec<String>, Vec<[usize; 2]>) {
        let (mut names, mut shapes) = self.actor.net.layout();
        names.push("log_std".into());
        shapes.push([1, self.act_dim]);
        (names, shapes)
    }
}

/// What a PPO checkpoint's `state.json` holds for the learner (tensors aside).
#[derive(serde::Serialize, serde::Deserialize)]
struct PpoState {
    rng: serde_json::Value,
    beta: f64,
    updates: u64,
    obs_norm: Option<ObsNorm>,
    adam_steps: [u64; 2],
    last: UpdateStats,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advantages_are_normalised_per_minibatch_only_when_asked() {
        let adv = [1.0, 2.0, 3.0, 10.0, -4.0];
        let rows = [0, 1, 3];
        let mut cfg = PpoConfig::fast();
        cfg.normalize_advantage = true;
        assert_eq!(
            minibatch_advantages(&cfg, &rows, &adv),
            vec![1.0, 2.0, 10.0]
        );
        cfg.normalize_per_minibatch = true;
        let a = minibatch_advantages(&cfg, &rows, &adv);
        let mean = a.iter().sum::<f64>() / 3.0;
        let var = a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 3.0;
        assert!(mean.abs() < 1e-12 && (var - 1.0).abs() < 1e-6, "{a:?}");
        assert!(a[2] > a[1] && a[1] > a[0]);
    }

    /// The diagnostics of a policy-loss evaluation on hand-made ratios: the approximate KL
    /// is `mean((r − 1) − ln r)`, the clip fraction the share of `|r − 1| > ε`, the entropy
    /// the Gaussian's; Eq. 18 clips nothing.
    #[test]
    fn policy_loss_reports_approx_kl_clip_fraction_and_entropy() {
        let (od, ad) = (3, 2);
        let ppo = Ppo::new(
            PpoConfig::fast(),
            Objective::Clip { epsilon: 0.2 },
            od,
            ad,
            ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap();
        let ratios = [1.5f64, 0.5, 1.1, 0.9, 1.0];
        let m = ratios.len();
        let mean: Vec<f32> = (0..m * ad).map(|k| 0.1 * k as f32 - 0.4).collect();
        let actions: Vec<f32> = (0..m * ad).map(|k| 0.3 - 0.07 * k as f32).collect();
        let log_std = ppo.actor.log_std.clone();
        let old_logp: Vec<f64> = (0..m)
            .map(|i| {
                let row = i * ad..(i + 1) * ad;
                gaussian_log_density(&mean[row.clone()], &log_std, &actions[row]) - ratios[i].ln()
            })
            .collect();
        let adv = vec![1.0; m];
        let want_kl = ratios.iter().map(|r| (r - 1.0) - r.ln()).sum::<f64>() / m as f64;
        let std64: Vec<f64> = log_std.iter().map(|&s| f64::from(s)).collect();
        let want_entropy = explorer_nn::dist::diagonal_gaussian_entropy(&std64);
        for (objective, want_clipped) in [
            (Objective::Clip { epsilon: 0.2 }, 2.0 / 5.0),
            (Objective::Kl(KlPenalty::Fixed { beta: 0.5 }), 0.0),
        ] {
            let rows = ppo.actor.policy_loss(
                objective, 0.5, 0.0, &mean, &actions, &mean, &log_std, &old_logp, &adv,
            );
            let s = rows.stats;
            assert!((s.approx_kl - want_kl).abs() < 1e-9, "{s:?} vs {want_kl}");
            assert!((s.clip_fraction - want_clipped).abs() < 1e-12, "{s:?}");
            assert!((s.entropy - want_entropy).abs() < 1e-12, "{s:?}");
        }
    }
    use explorer_nn::gradcheck::{assert_gradients_close, central_differences, mlp_forward, widen};
    use rand::{Rng, SeedableRng};

    /// The host gradients of the policy loss (written out in `Ppo::policy_loss`) equal
    /// central differences of Eq. 18 / Eq. 19 written out in `f64` (to 10⁻⁴), with an
    /// entropy bonus and rows on both sides of the clipping interval.
    #[test]
    fn policy_gradients_match_central_differences_for_both_objectives() {
        let (od, ad, m) = (5, 2, 16);
        for objective in [
            Objective::Clip { epsilon: 0.2 },
            Objective::Kl(KlPenalty::Fixed { beta: 0.7 }),
        ] {
            let mut cfg = PpoConfig::fast();
            cfg.common.hidden = vec![8, 8];
            cfg.common.activation = Activation::Tanh;
            cfg.common.orthogonal_init = true;
            cfg.common.entropy_coef = 0.05;
            cfg.common.log_std_init = -0.3;
            let ppo =
                Ppo::new(cfg.clone(), objective, od, ad, ChaCha8Rng::seed_from_u64(5)).unwrap();
            let mut rng = ChaCha8Rng::seed_from_u64(8);
            let mut draw = |k: usize, r: f32| -> Vec<f32> {
                (0..k).map(|_| rng.random_range(-r..r)).collect()
            };
            let (x, actions) = (draw(m * od, 2.0), draw(m * ad, 1.5));
            let adv: Vec<f64> = draw(m, 2.0).into_iter().map(f64::from).collect();
            let mlp = &ppo.actor.net.mlp;
            let mean = mlp.predict(&x, m);
            // An old policy a little away from the current one, so ratios leave [0.8, 1.2].
            let old_mean: Vec<f32> = mean
                .iter()
                .zip(draw(m * ad, 0.6))
                .map(|(a, b)| a + b)
                .collect();
            let old_log_std = vec![-0.1f32, -0.5];
            let old_logp: Vec<f64> = (0..m)
                .map(|i| {
                    gaussian_log_density(
                        &old_mean[i * ad..(i + 1) * ad],
                        &old_log_std,
                        &actions[i * ad..(i + 1) * ad],
                    )
                })
                .collect();
            let beta = match objective {
                Objective::Kl(KlPenalty::Fixed { beta }) => beta,
                _ => 0.0,
            };
            let rows = ppo.actor.policy_loss(
                objective,
                beta,
                0.05,
                &mean,
                &actions,
                &old_mean,
                &old_log_std,
                &old_logp,
                &adv,
            );
            let mut tape = explorer_nn::host::Tape::default();
            mlp.forward(&x, m, &mut tape);
            let mut host = mlp.zero_grads();
            mlp.backward(&mut tape, &rows.d_mean, &mut host);
            host.push(rows.d_log_std.clone());

            // The loss in f64: the mean network's parameters, then log σ.
            let (x64, a64) = (
                explorer_nn::gradcheck::widen1(&x),
                explorer_nn::gradcheck::widen1(&actions),
            );
            let (om, os) = (
                explorer_nn::gradcheck::widen1(&old_mean),
                explorer_nn::gradcheck::widen1(&old_log_std),
            );
            let layers = mlp.sizes().len() - 1;
            let loss = |p: &[Vec<f64>]| {
                let mu = mlp_forward(mlp, &p[..2 * layers], &x64, m);
                let ls = &p[2 * layers];
                let mut surrogate = 0.0;
                for i in 0..m {
                    let row = i * ad..(i + 1) * ad;
                    let logp = explorer_nn::gradcheck::gaussian_log_density(
                        &mu[row.clone()],
                        ls,
                        &a64[row.clone()],
                    );
                    let r = (logp - old_logp[i]).exp();
                    surrogate += match objective {
                        Objective::Clip { epsilon } => {
                            (r * adv[i]).min(r.clamp(1.0 - epsilon, 1.0 + epsilon) * adv[i])
                        }
                        Objective::Kl(_) => {
                            // KL[N(μ_old, σ_old²) ‖ N(μ, σ²)], summed over the dimensions.
                            let kl: f64 = (0..ad)
                                .map(|d| {
                                    let (vo, v) = ((2.0 * os[d]).exp(), (2.0 * ls[d]).exp());
                                    let dm = om[i * ad + d] - mu[i * ad + d];
                                    ls[d] - os[d] + (vo + dm * dm) / (2.0 * v) - 0.5
                                })
                                .sum();
                            r * adv[i] - beta * kl
                        }
                    };
                }
                let entropy: f64 = ls
                    .iter()
                    .map(|s| s + 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln())
                    .sum();
                -surrogate / m as f64 - 0.05 * entropy
            };
            let mut params = widen(mlp.params());
            params.push(explorer_nn::gradcheck::widen1(&ppo.actor.log_std));
            let want_loss = loss(&params);
            assert!(
                (rows.stats.loss - want_loss).abs() < 1e-5 * (1.0 + want_loss.abs()),
                "{} vs {want_loss}",
                rows.stats.loss
            );
            let want = central_differences(&params, 1e-6, loss);
            assert_gradients_close(&host, &want, 1e-4, &format!("{objective:?}"));
        }
    }

    /// The clipped objective and the KL penalty on hand-made ratios, through the host loss:
    /// ε = 0.2, rows (r, Â) → min(rÂ, clip(r, 0.8, 1.2)Â): (1.5, 2) → 2.4, (0.5, 2) → 1,
    /// (1.5, −2) → −3, (0.5, −2) → −1.6, (1.1, 1) → 1.1; the loss is minus their mean. With
    /// β = 0.5 and the old policy's mean moved by 1 (σ = 1), every row also pays
    /// β · KL = 0.5 · ½ = 0.25.
    #[test]
    fn both_objectives_on_hand_made_ratios() {
        let ppo = Ppo::new(
            PpoConfig::fast(),
            Objective::Clip { epsilon: 0.2 },
            1,
            1,
            ChaCha8Rng::seed_from_u64(1),
        )
        .unwrap();
        let r = [1.5f64, 0.5, 1.5, 0.5, 1.1];
        let adv = [2.0, 2.0, -2.0, -2.0, 1.0];
        let (mean, actions, log_std) = (vec![0.0f32; 5], vec![0.3f32; 5], vec![0.0f32]);
        let old_logp: Vec<f64> = r
            .iter()
            .map(|r| gaussian_log_density(&[0.0], &log_std, &[0.3]) - r.ln())
            .collect();
        let clip = ppo.actor.policy_loss(
            Objective::Clip { epsilon: 0.2 },
            0.0,
            0.0,
            &mean,
            &actions,
            &mean,
            &log_std,
            &old_logp,
            &adv,
        );
        let want = -(2.4 + 1.0 - 3.0 - 1.6 + 1.1) / 5.0;
        assert!((clip.stats.loss - want).abs() < 1e-6, "{:?}", clip.stats);
        let old_mean = vec![1.0f32; 5];
        let kl = ppo.actor.policy_loss(
            Objective::Kl(KlPenalty::Fixed { beta: 0.5 }),
            0.5,
            0.0,
            &mean,
            &actions,
            &old_mean,
            &log_std,
            &old_logp,
            &adv,
        );
        let surrogate: f64 = r.iter().zip(&adv).map(|(r, a)| r * a).sum::<f64>() / 5.0;
        let want = -(surrogate - 0.25);
        assert!((kl.stats.loss - want).abs() < 1e-6, "{:?}", kl.stats);
        assert_eq!(adapt_beta(0.5, 0.001, 0.01), 0.25);
        assert_eq!(adapt_beta(0.5, 0.02, 0.01), 1.0);
        assert_eq!(adapt_beta(0.5, 0.01, 0.01), 0.5);
    }
}
