//! Deep Deterministic Policy Gradient (§4.2.1, Eqs. 16–17; Lillicrap et al. 2016): a
//! deterministic tanh actor `μ`, a critic `Q`, their soft-updated targets `μ'`, `Q'` (Eq. 14),
//! and exploration noise `A_t = μ(S_t) + 𝒩_t` clipped to the action box.
//!
//! One update, in the paper's order:
//! 1. **critic loss**, Eq. 16 — `(1/B) Σ (R + γ(1 − terminated) Q'(S', μ'(S')) − Q(S, A))²`
//!    (a truncated step bootstraps from its final observation);
//! 2. **actor loss**, Eq. 17 — ascend `∇_A Q(S, A)|_{A=μ(S)} ∇_θ μ(S)`, i.e. minimise
//!    `−mean Q(S, μ(S))` with the critic frozen (every `policy_delay` updates);
//! 3. **soft update** of both targets.

use crate::LearnError;
use crate::checkpoint::TensorMap;
use crate::checkpoint::{load_net, save_net};
use crate::common::{
    Agent, BatchTensors, ObsNorm, OffPolicyAgent, OffPolicyConfig, UpdateStats, check_obs_norm,
    rng_from_json, rng_to_json,
};
use crate::dist::tanh_head;
use crate::nn::{Devices, Mlp, matrix, to_host};
use crate::noise::{Noise, NoiseConfig};
use crate::optim::{Adam, AdamConfig, grads_of, soft_update};
use crate::replay::{ReplayMemory, td_target};
use burn::tensor::Tensor;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// DDPG settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DdpgConfig {
    /// The shared off-policy settings.
    #[serde(flatten)]
    pub common: OffPolicyConfig,
    /// Exploration noise 𝒩 (default: Gaussian σ = 0.1).
    pub noise: NoiseConfig,
    /// Update the actor and the targets every this many critic updates (1 = original DDPG).
    pub policy_delay: usize,
}

impl Default for DdpgConfig {
    /// The `paper` preset.
    fn default() -> Self {
        Self::paper()
    }
}

impl DdpgConfig {
    /// Table 2 exactly: actor 2FC-(obs, 1024, 2), critic 2FC-(obs+2, 1024, 1), actor lr
    /// 2×10⁻⁵, critic lr 10⁻⁴, γ = 0.9, σ = 5×10⁻³, memory 3×10⁵, batch 128, Adam.
    /// Unstated in the paper (our choices): Gaussian noise 0.1, 10,000 warm-up steps, one
    /// update per step, no clipping, uniform replay.
    pub fn paper() -> Self {
        Self {
            common: OffPolicyConfig {
                hidden: vec![1024],
                actor_lr: 2e-5,
                critic_lr: 1e-4,
                gamma: 0.9,
                sigma: 5e-3,
                memory_capacity: 300_000,
                batch_size: 128,
                learning_starts: 10_000,
                train_every: 1,
                gradient_steps: 1,
                max_grad_norm: None,
                prioritized: None,
                normalize_obs: false,
            },
            noise: NoiseConfig::Gaussian { sigma: 0.1 },
            policy_delay: 1,
        }
    }

    /// Our `fast` preset, chosen by measurement on 2 cores (docs/DECISIONS.md).
    pub fn fast() -> Self {
        Self {
            common: OffPolicyConfig::fast(),
            noise: NoiseConfig::Gaussian { sigma: 0.2 },
            policy_delay: 1,
        }
    }

    /// Checks every field (errors name it, e.g. `ddpg.noise`).
    pub fn validate(&self) -> Result<(), LearnError> {
        self.common.validate("ddpg")?;
        if self.policy_delay == 0 {
            return Err(LearnError::config(
                "ddpg.policy_delay",
                "must be at least 1",
            ));
        }
        let ok = match self.noise {
            NoiseConfig::Gaussian { sigma } => sigma >= 0.0,
            NoiseConfig::OrnsteinUhlenbeck { theta, sigma, dt } => {
                theta >= 0.0 && sigma >= 0.0 && dt > 0.0
            }
        };
        if !ok {
            return Err(LearnError::config(
                "ddpg.noise",
                format!("σ, θ must be ≥ 0 and dt > 0, got {:?}", self.noise),
            ));
        }
        Ok(())
    }
}

/// A DDPG learner.
pub struct Ddpg {
    cfg: DdpgConfig,
    dev: Devices,
    obs_dim: usize,
    act_dim: usize,
    rng: ChaCha8Rng,
    actor: Mlp,
    critic: Mlp,
    target_actor: Mlp,
    target_critic: Mlp,
    actor_opt: Adam,
    critic_opt: Adam,
    noise: Noise,
    updates: u64,
    norm: Option<ObsNorm>,
}

impl Ddpg {
    /// A fresh learner; networks are initialised from `rng`, which then drives noise and
    /// sampling.
    pub fn new(
        cfg: DdpgConfig,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
        dev: Devices,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        let norm = cfg.common.normalize_obs.then(|| ObsNorm::new(obs_dim));
        let c = &cfg.common;
        let actor = Mlp::new(&c.layers(obs_dim, act_dim), &mut rng, &dev.grad);
        let critic = Mlp::new(&c.layers(obs_dim + act_dim, 1), &mut rng, &dev.grad);
        Ok(Self {
            target_actor: actor.frozen(),
            target_critic: critic.frozen(),
            actor_opt: Adam::new(AdamConfig::with_lr(c.actor_lr), &actor, &dev.plain),
            critic_opt: Adam::new(AdamConfig::with_lr(c.critic_lr), &critic, &dev.plain),
            noise: Noise::new(cfg.noise, act_dim),
            actor,
            critic,
            cfg,
            dev,
            obs_dim,
            act_dim,
            rng,
            updates: 0,
            norm,
        })
    }
}

impl Agent for Ddpg {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn act_dim(&self) -> usize {
        self.act_dim
    }

    fn act(&mut self, obs: &[f32], explore: bool) -> Vec<f32> {
        let mut obs = obs.to_vec();
        if let Some(n) = &self.norm {
            n.apply(&mut obs);
        }
        let x = matrix(obs, 1, self.obs_dim, &self.dev.plain);
        let mut a = to_host(tanh_head(self.actor.frozen().forward(x)));
        if explore {
            self.noise.perturb(&mut a, &mut self.rng);
        }
        a
    }

    fn start_episode(&mut self) {
        self.noise.reset();
    }

    fn observe(&mut self, obs: &[f32]) {
        if let Some(n) = &mut self.norm {
            n.update(obs);
        }
    }

    fn updates(&self) -> u64 {
        self.updates
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        save_net(t, "actor", &self.actor, Some(&self.actor_opt));
        save_net(t, "critic", &self.critic, Some(&self.critic_opt));
        save_net(t, "target_actor", &self.target_actor, None);
        save_net(t, "target_critic", &self.target_critic, None);
        serde_json::to_value(DdpgState {
            rng: rng_to_json(&self.rng),
            updates: self.updates,
            obs_norm: self.norm.clone(),
            adam_steps: [self.actor_opt.steps(), self.critic_opt.steps()],
        })
        .expect("the DDPG state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: DdpgState = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("ddpg state: {e}")))?;
        check_obs_norm("ddpg", s.obs_norm.as_ref(), self.norm.as_ref())?;
        let c = &self.cfg.common;
        let d = self.dev.clone();
        let (ac, cc) = (
            AdamConfig::with_lr(c.actor_lr),
            AdamConfig::with_lr(c.critic_lr),
        );
        let steps = s.adam_steps;
        self.actor_opt =
            load_net(t, "actor", &mut self.actor, Some((ac, steps[0])), &d)?.expect("adam");
        self.critic_opt =
            load_net(t, "critic", &mut self.critic, Some((cc, steps[1])), &d)?.expect("adam");
        load_net(t, "target_actor", &mut self.target_actor, None, &d)?;
        load_net(t, "target_critic", &mut self.target_critic, None, &d)?;
        self.rng = rng_from_json(&s.rng)?;
        self.updates = s.updates;
        self.norm = s.obs_norm;
        // The noise process restarts at every episode and checkpoints fall between episodes.
        self.noise.reset();
        Ok(())
    }
}

/// What a DDPG checkpoint's `state.json` holds for the learner (tensors aside).
#[derive(serde::Serialize, serde::Deserialize)]
struct DdpgState {
    rng: serde_json::Value,
    updates: u64,
    obs_norm: Option<ObsNorm>,
    /// The actor's, then the critic's Adam steps.
    adam_steps: [u64; 2],
}

impl OffPolicyAgent for Ddpg {
    fn random_action(&mut self) -> Vec<f32> {
        (0..self.act_dim)
            .map(|_| self.rng.random_range(-1.0..1.0))
            .collect()
    }

    fn update(&mut self, memory: &mut ReplayMemory) -> UpdateStats {
        let c = &self.cfg.common;
        let mut b = memory.sample(c.batch_size, &mut self.rng);
        if let Some(norm) = &self.norm {
            norm.apply(&mut b.obs);
            norm.apply(&mut b.next_obs);
        }
        let n = b.size;
        let t = BatchTensors::new(&b, self.obs_dim, self.act_dim, &self.dev);

        // critic loss, Eq. 16: y = R + γ(1 − terminated) Q'(S', μ'(S')).
        let next_a = tanh_head(self.target_actor.forward(t.next_obs.clone()));
        let q_next = to_host(
            self.target_critic
                .forward(Tensor::cat(vec![t.next_obs, next_a], 1)),
        );
        let y = matrix(
            td_target(&b.rewards, &b.terminated, &q_next, c.gamma),
            n,
            1,
            &self.dev.grad,
        );
        let q = self
            .critic
            .forward(Tensor::cat(vec![t.obs.clone(), t.actions], 1));
        let td = q - y;
        if memory.is_prioritized() {
            memory.update_priorities(&b.indices, &to_host(td.clone().inner()));
        }
        let critic_loss = (td.square() * t.weights).mean();
        let critic_loss_value = critic_loss.clone().into_scalar::<f32>() as f64;
        let g = grads_of(&self.critic, &critic_loss.backward());
        self.critic_opt
            .step(&mut self.critic, g, c.max_grad_norm, &self.dev.grad);
        self.updates += 1;

        let mut actor_loss_value = 0.0;
        if self.updates.is_multiple_of(self.cfg.policy_delay as u64) {
            // actor loss, Eq. 17: −mean Q(S, μ(S)), critic frozen.
            let a = tanh_head(self.actor.forward(t.obs.clone()));
            let actor_loss = self
                .critic
                .frozen()
                .forward(Tensor::cat(vec![t.obs, a], 1))
                .mean()
                .neg();
            actor_loss_value = actor_loss.clone().into_scalar::<f32>() as f64;
            let g = grads_of(&self.actor, &actor_loss.backward());
            self.actor_opt
                .step(&mut self.actor, g, c.max_grad_norm, &self.dev.grad);

            // soft update, Eq. 14.
            soft_update(&self.actor, &mut self.target_actor, c.sigma);
            soft_update(&self.critic, &mut self.target_critic, c.sigma);
        }
        UpdateStats {
            critic_loss: critic_loss_value,
            actor_loss: actor_loss_value,
            alpha: 0.0,
        }
    }
}
