//! Proximal Policy Optimization (§4.2.2; Schulman et al. 2017) with its two objectives:
//! PPO (KL), the KL-penalised surrogate of Eq. 18 with a fixed or adaptive coefficient β,
//! and PPO (CLIP), the clipped surrogate of Eq. 19. Separate actor and critic networks
//! (Table 2), a Gaussian policy with a learned log-std, action clipping to the box.
//!
//! One iteration, in the paper's order:
//! 1. **rollout** — the current policy `π_old` plays a batch of `episodes_per_batch` whole
//!    training episodes, side by side in as many environments (one batched forward pass per
//!    step);
//! 2. **advantages** — `Â_t` by GAE over the batch (λ = 1: Eq. 15), truncations bootstrapped
//!    from their final observation, wins not; optionally normalised over the batch;
//! 3. **policy loss** — `actor_epochs` passes (Table 2: 10) maximising Eq. 18
//!    `E[r_t(θ) Â_t − β KL[π_old ‖ π_θ]]` or Eq. 19
//!    `E[min(r_t(θ) Â_t, clip(r_t(θ), 1 − ε, 1 + ε) Â_t)]`, `r_t = π_θ(A_t|S_t) / π_old(A_t|S_t)`,
//!    plus an optional entropy bonus; with an adaptive β, β is halved or doubled afterwards
//!    when the KL fell below `target/1.5` or rose above `1.5·target` (Schulman et al., §4);
//! 4. **value loss** — `critic_epochs` passes (Table 2: 10) minimising `(R_t − V(S_t))²`,
//!    `R_t = Â_t + V_old(S_t)`.
//!
//! Each pass runs over the batch in shuffled minibatches, or as one full-batch step when
//! `minibatch_size` is `None`; with `target_kl` the policy passes stop once the batch's
//! KL from `π_old` exceeds it.

use crate::LearnError;
use crate::checkpoint::{TensorMap, load_net, save_net};
use crate::common::{Agent, ObsNorm, UpdateStats, derive_seed, rng_from_json, rng_to_json};
use crate::dist::{gaussian_entropy, gaussian_log_prob};
use crate::env::{Environment, EpisodeReport};
use crate::nn::{Devices, Mlp, matrix, to_host};
use crate::onpolicy::{
    GaussianActor, OnPolicyConfig, Trajectory, clip_action, deterministic_action, episode_rng, gae,
    sample_action,
};
use crate::optim::{Adam, AdamConfig, grads_of};
use crate::runner::{EpisodeRow, RunLog, TrainOptions, TrainSummary, episode_report};
use burn::tensor::Tensor;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// How the penalty coefficient β of Eq. 18 is set.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PpoConfig {
    /// The shared on-policy settings.
    #[serde(flatten)]
    pub common: OnPolicyConfig,
    /// Whole training episodes per batch, played side by side in as many environments
    /// (our choice; the paper does not state a batch). `paper`: 8.
    pub episodes_per_batch: usize,
    /// Passes of the policy loss over each batch (Table 2's "update steps of actor": 10).
    pub actor_epochs: usize,
    /// Passes of the value loss over each batch (Table 2's "update steps of critic": 10).
    pub critic_epochs: usize,
    /// Minibatch size in steps (`None`: each pass is one full-batch gradient step, the
    /// reading of Table 2 the `paper` preset takes).
    pub minibatch_size: Option<usize>,
    /// Normalise the advantages over each batch to mean 0 and standard deviation 1.
    pub normalize_advantage: bool,
    /// Stop the policy passes over a batch early once `KL[π_old ‖ π_θ]` (its mean over the
    /// batch, checked after each pass) exceeds this (`None`: always run `actor_epochs`;
    /// CleanRL's `target_kl`).
    #[serde(default)]
    pub target_kl: Option<f64>,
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
            },
            episodes_per_batch: 8,
            actor_epochs: 10,
            critic_epochs: 10,
            minibatch_size: None,
            normalize_advantage: false,
            target_kl: None,
        }
    }

    /// Our `fast` preset (docs/DECISIONS.md): two hidden layers of 64, Adam 3×10⁻⁴ / 10⁻³,
    /// γ = 0.97, λ = 0.95, 8 episodes per batch, minibatches of 256, 10 + 10 epochs,
    /// σ starting at e^−0.5, gradient clip 0.5, normalised observations and advantages,
    /// policy passes stopped early at a KL of 0.02.
    pub fn fast() -> Self {
        Self {
            common: OnPolicyConfig {
                hidden: vec![64, 64],
                actor_lr: 1e-4,
                critic_lr: 1e-3,
                gamma: 0.97,
                gae_lambda: 0.95,
                log_std_init: -0.5,
                entropy_coef: 0.0,
                value_coef: 1.0,
                max_grad_norm: Some(0.5),
                normalize_obs: true,
            },
            episodes_per_batch: 8,
            actor_epochs: 10,
            critic_epochs: 10,
            minibatch_size: Some(256),
            normalize_advantage: true,
            target_kl: Some(0.02),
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
        Ok(())
    }
}

/// PPO (KL) settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PpoClipConfig {
    /// The shared PPO settings.
    #[serde(flatten)]
    pub ppo: PpoConfig,
    /// The clipping coefficient ε of Eq. 19 (Table 2: 0.2).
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

/// Eq. 19 per row: `min(r Â, clip(r, 1 − ε, 1 + ε) Â)`.
pub fn clipped_surrogate(ratio: Tensor<2>, adv: Tensor<2>, epsilon: f64) -> Tensor<2> {
    let unclipped = ratio.clone() * adv.clone();
    let clipped = ratio.clamp(1.0 - epsilon, 1.0 + epsilon) * adv;
    unclipped.min_pair(clipped)
}

/// Eq. 18 per row: `r Â − β KL`.
pub fn kl_penalised_surrogate(
    ratio: Tensor<2>,
    adv: Tensor<2>,
    kl: Tensor<2>,
    beta: f64,
) -> Tensor<2> {
    ratio * adv - kl.mul_scalar(beta)
}

/// `KL[N(μ_old, σ_old²) ‖ N(μ, σ²)]` of diagonal Gaussians, summed over the action
/// dimension: `Σ log(σ/σ_old) + (σ_old² + (μ_old − μ)²) / (2σ²) − 1/2`, `[batch, 1]`.
pub fn gaussian_kl(
    mean_old: Tensor<2>,
    log_std_old: Tensor<2>,
    mean: Tensor<2>,
    log_std: Tensor<2>,
) -> Tensor<2> {
    let var_old = log_std_old.clone().mul_scalar(2.0).exp();
    let var = log_std.clone().mul_scalar(2.0).exp();
    let d = (mean_old - mean).square();
    ((log_std - log_std_old) + (var_old + d).div(var.mul_scalar(2.0)))
        .sub_scalar(0.5)
        .sum_dim(1)
}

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

/// A PPO learner (either objective).
pub struct Ppo {
    cfg: PpoConfig,
    objective: Objective,
    dev: Devices,
    obs_dim: usize,
    act_dim: usize,
    /// Minibatch shuffling and `act(·, true)` outside training.
    rng: ChaCha8Rng,
    actor: GaussianActor,
    critic: Mlp,
    actor_opt: Adam,
    critic_opt: Adam,
    /// Current β of Eq. 18 (PPO (KL) only).
    beta: f64,
    norm: Option<ObsNorm>,
    updates: u64,
    last: UpdateStats,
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
        dev: Devices,
    ) -> Result<Self, LearnError> {
        cfg.validate("ppo")?;
        let c = &cfg.common;
        let actor = GaussianActor::new(
            &c.layers(obs_dim, act_dim),
            c.log_std_init,
            &mut rng,
            &dev.grad,
        );
        let critic = Mlp::new(&c.layers(obs_dim, 1), &mut rng, &dev.grad);
        let actor_opt = Adam::new(AdamConfig::with_lr(c.actor_lr), &actor, &dev.plain);
        let critic_opt = Adam::new(AdamConfig::with_lr(c.critic_lr), &critic, &dev.plain);
        let beta = match objective {
            Objective::Kl(p) => p.initial_beta(),
            Objective::Clip { .. } => 0.0,
        };
        let norm = c.normalize_obs.then(|| ObsNorm::new(obs_dim));
        Ok(Self {
            cfg,
            objective,
            dev,
            obs_dim,
            act_dim,
            rng,
            actor,
            critic,
            actor_opt,
            critic_opt,
            beta,
            norm,
            updates: 0,
            last: UpdateStats::default(),
        })
    }

    /// The current β (0 for PPO (CLIP)).
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Statistics of the last update.
    pub fn last_stats(&self) -> UpdateStats {
        self.last
    }

    /// Normalised copies of observation rows (unchanged without normalisation).
    fn normalized(&self, mut rows: Vec<f32>) -> Vec<f32> {
        if let Some(n) = &self.norm {
            n.apply(&mut rows);
        }
        rows
    }

    /// Policy means for `rows` (`[n, obs]`, not normalised) and the log-std row, on the host.
    pub fn policy(&self, rows: Vec<f32>, n: usize) -> (Vec<f32>, Vec<f32>) {
        let actor = self.actor.frozen();
        let x = matrix(self.normalized(rows), n, self.obs_dim, &self.dev.plain);
        (to_host(actor.mean(x)), to_host(actor.log_std()))
    }

    /// Steps 2–4 of the module docs on one batch of whole episodes (episode order).
    pub fn update(&mut self, batch: &[Trajectory]) -> UpdateStats {
        let (od, ad) = (self.obs_dim, self.act_dim);
        let c = self.cfg.common.clone();
        let n: usize = batch.iter().map(Trajectory::len).sum();
        let raw_obs: Vec<f32> = batch.iter().flat_map(|t| t.obs.iter().copied()).collect();
        let obs = self.normalized(raw_obs.clone());
        let actions: Vec<f32> = batch
            .iter()
            .flat_map(|t| t.actions.iter().copied())
            .collect();
        let truncated: Vec<&Trajectory> = batch.iter().filter(|t| !t.terminated).collect();
        let finals: Vec<f32> = truncated
            .iter()
            .flat_map(|t| t.final_obs.iter().copied())
            .collect();

        // advantages (no gradient): V_old on every state and on the truncations' final states.
        let critic = self.critic.frozen();
        let value = |rows: Vec<f32>, k: usize| -> Vec<f64> {
            if k == 0 {
                return Vec::new();
            }
            to_host(critic.forward(matrix(rows, k, od, &self.dev.plain)))
                .into_iter()
                .map(f64::from)
                .collect()
        };
        let values = value(obs.clone(), n);
        let final_values = value(self.normalized(finals), truncated.len());
        let mut rewards = Vec::with_capacity(n);
        let mut next_values = Vec::with_capacity(n);
        let (mut terminated, mut end) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut row, mut k_trunc) = (0, 0);
        for t in batch {
            for i in 0..t.len() {
                rewards.push(t.rewards[i] as f64);
                let last = i + 1 == t.len();
                next_values.push(if !last {
                    values[row + i + 1]
                } else if t.terminated {
                    0.0
                } else {
                    final_values[k_trunc]
                });
                terminated.push(last && t.terminated);
                end.push(last);
            }
            row += t.len();
            k_trunc += usize::from(!t.terminated);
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
        if self.cfg.normalize_advantage && n > 1 {
            let mean = adv.iter().sum::<f64>() / n as f64;
            let std = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
            adv.iter_mut().for_each(|a| *a = (*a - mean) / (std + 1e-8));
        }

        // the old policy π_old: its means, log-std and log-probabilities of the taken actions.
        let old = self.actor.frozen();
        let x_all = matrix(obs.clone(), n, od, &self.dev.plain);
        let a_all = matrix(actions.clone(), n, ad, &self.dev.plain);
        let old_mean = to_host(old.mean(x_all.clone()));
        let old_log_std = old.log_std();
        let old_logp = to_host(gaussian_log_prob(
            matrix(old_mean.clone(), n, ad, &self.dev.plain),
            old_log_std.clone(),
            a_all,
        ));
        let old_log_std_host = to_host(old_log_std);

        let gather = |rows: &[usize], src: &[f32], w: usize| -> Vec<f32> {
            rows.iter()
                .flat_map(|&r| src[r * w..(r + 1) * w].iter().copied())
                .collect()
        };
        let adv32: Vec<f32> = adv.iter().map(|&a| a as f32).collect();
        let ret32: Vec<f32> = returns.iter().map(|&r| r as f32).collect();
        let grad_device = self.dev.grad.clone();
        let g = &grad_device;

        // policy loss, Eq. 18 or Eq. 19 (maximised: its negative is minimised).
        let old_mean_t = matrix(old_mean.clone(), n, ad, &self.dev.plain);
        let old_log_std_t = matrix(old_log_std_host.clone(), 1, ad, &self.dev.plain);
        let batch_kl = |actor: &GaussianActor| -> f64 {
            let new = actor.frozen();
            gaussian_kl(
                old_mean_t.clone(),
                old_log_std_t.clone(),
                new.mean(x_all.clone()),
                new.log_std(),
            )
            .mean()
            .into_scalar::<f32>() as f64
        };
        let mut actor_loss_sum = 0.0;
        let mut actor_steps = 0u64;
        for _ in 0..self.cfg.actor_epochs {
            for mb in self.minibatches(n) {
                let m = mb.len();
                let x = matrix(gather(&mb, &obs, od), m, od, g);
                let a = matrix(gather(&mb, &actions, ad), m, ad, g);
                let adv_mb = matrix(gather(&mb, &adv32, 1), m, 1, g);
                let old_lp = matrix(gather(&mb, &old_logp, 1), m, 1, g);
                let mean = self.actor.mean(x);
                let log_std = self.actor.log_std();
                let logp = gaussian_log_prob(mean.clone(), log_std.clone(), a);
                let ratio = (logp - old_lp).exp();
                let surrogate = match self.objective {
                    Objective::Clip { epsilon } => clipped_surrogate(ratio, adv_mb, epsilon),
                    Objective::Kl(_) => {
                        let kl = gaussian_kl(
                            matrix(gather(&mb, &old_mean, ad), m, ad, g),
                            matrix(old_log_std_host.clone(), 1, ad, g),
                            mean,
                            log_std.clone(),
                        );
                        kl_penalised_surrogate(ratio, adv_mb, kl, self.beta)
                    }
                };
                let entropy = gaussian_entropy(log_std).mean();
                let loss = surrogate.mean().neg() - entropy.mul_scalar(c.entropy_coef);
                actor_loss_sum += loss.clone().into_scalar::<f32>() as f64;
                let grads = grads_of(&self.actor, &loss.backward());
                self.actor_opt
                    .step(&mut self.actor, grads, c.max_grad_norm, g);
                actor_steps += 1;
            }
            if self
                .cfg
                .target_kl
                .is_some_and(|t| batch_kl(&self.actor) > t)
            {
                break;
            }
        }
        if let Objective::Kl(KlPenalty::Adaptive { target, .. }) = self.objective {
            self.beta = adapt_beta(self.beta, batch_kl(&self.actor), target);
        }

        // value loss, Eq. 21's (R − V)² with R = Â + V_old.
        let mut critic_loss_sum = 0.0;
        let mut critic_steps = 0u64;
        for _ in 0..self.cfg.critic_epochs {
            for mb in self.minibatches(n) {
                let m = mb.len();
                let x = matrix(gather(&mb, &obs, od), m, od, g);
                let r = matrix(gather(&mb, &ret32, 1), m, 1, g);
                let loss = (self.critic.forward(x) - r)
                    .square()
                    .mean()
                    .mul_scalar(c.value_coef);
                critic_loss_sum += loss.clone().into_scalar::<f32>() as f64;
                let grads = grads_of(&self.critic, &loss.backward());
                self.critic_opt
                    .step(&mut self.critic, grads, c.max_grad_norm, g);
                critic_steps += 1;
            }
        }
        if let Some(norm) = &mut self.norm {
            for row in raw_obs.chunks(od) {
                norm.update(row);
            }
        }
        self.updates += actor_steps;
        self.last = UpdateStats {
            critic_loss: critic_loss_sum / critic_steps as f64,
            actor_loss: actor_loss_sum / actor_steps as f64,
            alpha: self.beta,
        };
        self.last
    }

    /// Row indices of one pass: shuffled minibatches, or one full batch in order.
    fn minibatches(&mut self, n: usize) -> Vec<Vec<usize>> {
        let mut rows: Vec<usize> = (0..n).collect();
        match self.cfg.minibatch_size {
            Some(size) if size < n => {
                rows.shuffle(&mut self.rng);
                rows.chunks(size).map(<[usize]>::to_vec).collect()
            }
            _ => vec![rows],
        }
    }
}

impl Agent for Ppo {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn act_dim(&self) -> usize {
        self.act_dim
    }

    fn act(&mut self, obs: &[f32], explore: bool) -> Vec<f32> {
        if explore {
            let (mean, log_std) = self.policy(obs.to_vec(), 1);
            clip_action(&sample_action(&mean, &log_std, &mut self.rng))
        } else {
            let obs = self.normalized(obs.to_vec());
            deterministic_action(&self.actor.frozen(), obs, self.obs_dim)
        }
    }

    fn updates(&self) -> u64 {
        self.updates
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        save_net(t, "actor", &self.actor, Some(&self.actor_opt));
        save_net(t, "critic", &self.critic, Some(&self.critic_opt));
        serde_json::json!({
            "rng": rng_to_json(&self.rng),
            "beta": self.beta,
            "updates": self.updates,
            "obs_norm": self.norm,
            "adam_steps": [self.actor_opt.steps(), self.critic_opt.steps()],
            "last": self.last,
        })
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let bad = |what: &str| LearnError::Checkpoint(format!("ppo state: bad `{what}`"));
        let steps: [u64; 2] =
            serde_json::from_value(state["adam_steps"].clone()).map_err(|_| bad("adam_steps"))?;
        let c = &self.cfg.common;
        let (ac, cc) = (
            AdamConfig::with_lr(c.actor_lr),
            AdamConfig::with_lr(c.critic_lr),
        );
        let d = self.dev.clone();
        self.actor_opt =
            load_net(t, "actor", &mut self.actor, Some((ac, steps[0])), &d)?.expect("adam");
        self.critic_opt =
            load_net(t, "critic", &mut self.critic, Some((cc, steps[1])), &d)?.expect("adam");
        self.rng = rng_from_json(&state["rng"])?;
        self.beta = state["beta"].as_f64().ok_or_else(|| bad("beta"))?;
        self.updates = state["updates"].as_u64().ok_or_else(|| bad("updates"))?;
        self.norm =
            serde_json::from_value(state["obs_norm"].clone()).map_err(|_| bad("obs_norm"))?;
        let last = &state["last"];
        self.last = UpdateStats {
            critic_loss: last["critic_loss"].as_f64().ok_or_else(|| bad("last"))?,
            actor_loss: last["actor_loss"].as_f64().ok_or_else(|| bad("last"))?,
            alpha: last["alpha"].as_f64().ok_or_else(|| bad("last"))?,
        };
        Ok(())
    }
}

/// An episode being played in one environment slot.
struct Playing {
    rng: ChaCha8Rng,
    traj: Trajectory,
}

/// The PPO training loop (see [`crate::session::train`] for the contract).
///
/// Batch `b` holds training episodes `[bK, bK + K)`, `K = episodes_per_batch`; episode `e`
/// plays in slot `e − bK` with its own exploration generator, and every step evaluates the
/// policy on one `[K, obs]` matrix (idle slots are zero rows), so an episode's trajectory
/// depends only on the policy and on `e`. Rows are written in episode order as soon as
/// they are complete, and the update runs when the batch's last episode is written. A
/// checkpoint stores the finished episodes of the unfinished batch; episodes still running
/// when a session stops are dropped and replayed identically by `--resume`.
pub fn train<E: Environment + Send>(
    make_env: &(dyn Fn(usize) -> Result<E, LearnError> + Sync),
    cfg: &PpoConfig,
    objective: Objective,
    opts: &TrainOptions,
    on_episode: &mut dyn FnMut(&EpisodeRow),
) -> Result<TrainSummary, LearnError> {
    let k = cfg.episodes_per_batch;
    let mut envs = (0..k).map(make_env).collect::<Result<Vec<E>, _>>()?;
    let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].action_dim());
    let mut ppo = Ppo::new(
        cfg.clone(),
        objective,
        obs_dim,
        act_dim,
        crate::common::stream_rng(opts.seed, 0),
        Devices::flex(),
    )?;
    let (mut log, restored) = RunLog::open(opts)?;
    let mut pending = Vec::new();
    if let Some((mut t, json)) = restored {
        ppo.load(&mut t, &json["agent"])?;
        pending = load_pending(&mut t, &json["pending"], obs_dim, act_dim)?;
    }
    let session_end = opts.stop_after.map_or(opts.episodes, |n| {
        (log.state.episode + n).min(opts.episodes)
    });
    let u = k as u64;
    let mut stopped = false;
    while log.state.episode < session_end && !stopped {
        let batch_start = log.state.episode / u * u;
        let play_end = (batch_start + u).min(session_end);
        let mut slots: Vec<Option<Playing>> = (0..k).map(|_| None).collect();
        for e in log.state.episode..play_end {
            let s = (e - batch_start) as usize;
            slots[s] = Some(start_episode(&mut envs[s], opts.seed, e)?);
        }
        let mut done: BTreeMap<u64, Trajectory> = BTreeMap::new();
        let mut x = vec![0.0f32; k * obs_dim];
        while slots.iter().any(Option::is_some) {
            if log.time_up(opts) {
                stopped = true;
                break;
            }
            for t in step_slots(&mut envs, &mut slots, &ppo, &mut x)? {
                done.insert(t.episode, t);
            }
            while let Some(t) = done.remove(&log.state.episode) {
                log.state.total_steps += t.len() as u64;
                let row = log.row(t.report, ppo.updates, ppo.last);
                log.write(&row)?;
                on_episode(&row);
                pending.push(t);
                if pending.len() == k {
                    ppo.update(&pending);
                    pending.clear();
                }
                if log.checkpoint_due(opts) {
                    save_checkpoint(&mut log, &ppo, &pending)?;
                }
            }
        }
    }
    if stopped {
        save_checkpoint(&mut log, &ppo, &pending)?;
    }
    log.finish(ppo.updates)
}

/// One step of every playing slot with one batched policy evaluation (`x` is the `[K, obs]`
/// scratch matrix, idle slots zero rows); returns the episodes that ended.
fn step_slots<E: Environment>(
    envs: &mut [E],
    slots: &mut [Option<Playing>],
    ppo: &Ppo,
    x: &mut [f32],
) -> Result<Vec<Trajectory>, LearnError> {
    let (k, od, ad) = (slots.len(), ppo.obs_dim, ppo.act_dim);
    for (s, slot) in slots.iter().enumerate() {
        let row = &mut x[s * od..(s + 1) * od];
        match slot {
            Some(_) => row.copy_from_slice(envs[s].observation()),
            None => row.fill(0.0),
        }
    }
    let (means, log_std) = ppo.policy(x.to_vec(), k);
    let mut finished = Vec::new();
    for (s, slot) in slots.iter_mut().enumerate() {
        let Some(p) = slot else { continue };
        let raw = sample_action(&means[s * ad..(s + 1) * ad], &log_std, &mut p.rng);
        p.traj.obs.extend_from_slice(envs[s].observation());
        let step = envs[s].step(&clip_action(&raw))?;
        p.traj.actions.extend_from_slice(&raw);
        p.traj.rewards.push(step.reward as f32);
        if step.done() {
            let mut p = slot.take().expect("playing");
            p.traj.terminated = step.terminated;
            p.traj.final_obs = envs[s].observation().to_vec();
            p.traj.report = episode_report(&step)?;
            finished.push(p.traj);
        }
    }
    Ok(finished)
}

/// A new episode `episode` of the run seeded `seed` in `env`: reset, with its own
/// exploration generator.
fn start_episode<E: Environment>(
    env: &mut E,
    seed: u64,
    episode: u64,
) -> Result<Playing, LearnError> {
    env.reset(derive_seed(seed, episode))?;
    Ok(Playing {
        rng: episode_rng(seed, episode),
        traj: Trajectory {
            episode,
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: false,
            final_obs: Vec::new(),
            report: EpisodeReport {
                outcome: crate::env::Outcome::Miss,
                steps: 0,
                episode_return: 0.0,
                mean_accumulated_reward: 0.0,
                bha: 0.0,
                facing_angle: 0.0,
            },
        },
    })
}

/// Throughput of PPO on `envs` (one per slot): samples per second of collecting one batch of
/// whole episodes, and of the update on it, over `batches` batches (after one warm-up).
pub fn bench<E: Environment>(
    envs: &mut [E],
    cfg: &PpoConfig,
    objective: Objective,
    batches: usize,
) -> Result<(f64, f64, u64), LearnError> {
    let (obs_dim, act_dim) = (envs[0].obs_dim(), envs[0].action_dim());
    let mut ppo = Ppo::new(
        cfg.clone(),
        objective,
        obs_dim,
        act_dim,
        crate::common::stream_rng(0, 0),
        Devices::flex(),
    )?;
    let k = envs.len();
    let mut x = vec![0.0f32; k * obs_dim];
    let (mut collect_s, mut update_s, mut samples) = (0.0, 0.0, 0u64);
    for b in 0..=batches {
        let t = std::time::Instant::now();
        let mut slots = Vec::with_capacity(k);
        for (s, env) in envs.iter_mut().enumerate() {
            slots.push(Some(start_episode(env, 0, (b * k + s) as u64)?));
        }
        let mut batch = Vec::new();
        while slots.iter().any(Option::is_some) {
            batch.extend(step_slots(envs, &mut slots, &ppo, &mut x)?);
        }
        let collected = t.elapsed().as_secs_f64();
        let t = std::time::Instant::now();
        ppo.update(&batch);
        if b > 0 {
            collect_s += collected;
            update_s += t.elapsed().as_secs_f64();
            samples += batch.iter().map(|t| t.len() as u64).sum::<u64>();
        }
    }
    Ok((
        samples as f64 / collect_s,
        samples as f64 / update_s,
        samples,
    ))
}

fn save_checkpoint(log: &mut RunLog, ppo: &Ppo, pending: &[Trajectory]) -> Result<(), LearnError> {
    let mut t = TensorMap::default();
    let agent = ppo.save(&mut t);
    let pending = save_pending(&mut t, pending, ppo.obs_dim, ppo.act_dim);
    log.save(
        &t,
        serde_json::json!({ "agent": agent, "pending": pending }),
    )
}

/// Stores the finished episodes of an unfinished batch as `pending.*` tensors plus JSON.
pub(crate) fn save_pending(
    t: &mut TensorMap,
    pending: &[Trajectory],
    obs_dim: usize,
    act_dim: usize,
) -> serde_json::Value {
    let steps: usize = pending.iter().map(Trajectory::len).sum();
    let cat = |f: fn(&Trajectory) -> &[f32]| -> Vec<f32> {
        pending.iter().flat_map(|p| f(p).iter().copied()).collect()
    };
    t.insert("pending.obs", vec![steps, obs_dim], cat(|p| &p.obs));
    t.insert("pending.actions", vec![steps, act_dim], cat(|p| &p.actions));
    t.insert("pending.rewards", vec![steps], cat(|p| &p.rewards));
    t.insert(
        "pending.final_obs",
        vec![pending.len(), obs_dim],
        cat(|p| &p.final_obs),
    );
    serde_json::json!(
        pending
            .iter()
            .map(|p| serde_json::json!({
                "episode": p.episode, "steps": p.len(), "terminated": p.terminated,
                "report": p.report,
            }))
            .collect::<Vec<_>>()
    )
}

/// Inverse of [`save_pending`].
pub(crate) fn load_pending(
    t: &mut TensorMap,
    json: &serde_json::Value,
    obs_dim: usize,
    act_dim: usize,
) -> Result<Vec<Trajectory>, LearnError> {
    let bad = || LearnError::Checkpoint("bad `pending` episodes".into());
    let list = json.as_array().ok_or_else(bad)?;
    let (obs, actions) = (t.take("pending.obs")?, t.take("pending.actions")?);
    let (rewards, finals) = (t.take("pending.rewards")?, t.take("pending.final_obs")?);
    let mut out = Vec::with_capacity(list.len());
    let mut at = 0;
    for (i, p) in list.iter().enumerate() {
        let len = p["steps"].as_u64().ok_or_else(bad)? as usize;
        out.push(Trajectory {
            episode: p["episode"].as_u64().ok_or_else(bad)?,
            obs: obs[at * obs_dim..(at + len) * obs_dim].to_vec(),
            actions: actions[at * act_dim..(at + len) * act_dim].to_vec(),
            rewards: rewards[at..at + len].to_vec(),
            terminated: p["terminated"].as_bool().ok_or_else(bad)?,
            final_obs: finals[i * obs_dim..(i + 1) * obs_dim].to_vec(),
            report: serde_json::from_value(p["report"].clone()).map_err(|_| bad())?,
        });
        at += len;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::to_host;

    fn col(v: &[f32], d: &burn::tensor::Device) -> Tensor<2> {
        matrix(v.to_vec(), v.len(), 1, d)
    }

    #[test]
    fn clipped_objective_on_hand_made_ratios() {
        let d = Devices::flex().plain;
        // ε = 0.2. Rows: (r, Â) → min(rÂ, clip(r, 0.8, 1.2)Â).
        // (1.5, 2) → min(3, 2.4) = 2.4;   (0.5, 2) → min(1, 1.6) = 1;
        // (1.5, −2) → min(−3, −2.4) = −3; (0.5, −2) → min(−1, −1.6) = −1.6;
        // (1.1, 1) → 1.1 (inside the interval).
        let r = [1.5, 0.5, 1.5, 0.5, 1.1];
        let a = [2.0, 2.0, -2.0, -2.0, 1.0];
        let got = to_host(clipped_surrogate(col(&r, &d), col(&a, &d), 0.2));
        let want = [2.4, 1.0, -3.0, -1.6, 1.1];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{got:?}");
        }
    }

    #[test]
    fn kl_penalty_on_hand_made_ratios() {
        let d = Devices::flex().plain;
        // β = 0.5: (r, Â, KL) → rÂ − 0.5 KL.
        let got = to_host(kl_penalised_surrogate(
            col(&[1.5, 0.5], &d),
            col(&[2.0, -1.0], &d),
            col(&[0.2, 0.4], &d),
            0.5,
        ));
        assert!(
            (got[0] - 2.9).abs() < 1e-6 && (got[1] + 0.7).abs() < 1e-6,
            "{got:?}"
        );
        // KL of N(0, 1) ‖ N(1, e²) (one dimension): log σ₂/σ₁ + (σ₁² + 1)/(2σ₂²) − ½
        // = 1 + 2/(2e²) − 0.5; a second dimension with equal Gaussians adds 0.
        let kl = to_host(gaussian_kl(
            matrix(vec![0.0, 0.3], 1, 2, &d),
            matrix(vec![0.0, -0.2], 1, 2, &d),
            matrix(vec![1.0, 0.3], 1, 2, &d),
            matrix(vec![1.0, -0.2], 1, 2, &d),
        ))[0] as f64;
        let want = 1.0 + 1.0 / (1.0f64).exp().powi(2) - 0.5;
        assert!((kl - want).abs() < 1e-5, "{kl} vs {want}");
        assert_eq!(adapt_beta(0.5, 0.001, 0.01), 0.25);
        assert_eq!(adapt_beta(0.5, 0.02, 0.01), 1.0);
        assert_eq!(adapt_beta(0.5, 0.01, 0.01), 0.5);
    }

    #[test]
    fn pending_episodes_round_trip() {
        let rep = EpisodeReport {
            outcome: crate::env::Outcome::Win,
            steps: 2,
            episode_return: 1.25,
            mean_accumulated_reward: 0.1,
            bha: 0.3,
            facing_angle: 0.4,
        };
        let a = Trajectory {
            episode: 8,
            obs: vec![1.0, 2.0, 3.0, 4.0],
            actions: vec![0.5, -0.5],
            rewards: vec![0.1, 0.2],
            terminated: true,
            final_obs: vec![5.0, 6.0],
            report: rep,
        };
        let b = Trajectory {
            episode: 9,
            terminated: false,
            ..a.clone()
        };
        let mut t = TensorMap::default();
        let json = save_pending(&mut t, &[a.clone(), b.clone()], 2, 1);
        let json: serde_json::Value =
            serde_json::from_str(&serde_json::to_string(&json).unwrap()).unwrap();
        assert_eq!(load_pending(&mut t, &json, 2, 1).unwrap(), vec![a, b]);
    }
}
