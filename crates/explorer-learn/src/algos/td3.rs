//! Twin Delayed DDPG (TD3; Fujimoto, van Hoof and Meger 2018, "Addressing Function
//! Approximation Error in Actor-Critic Methods", Algorithm 1): DDPG (§4.2.1) with the
//! paper's three corrections of the critic's overestimation.
//!
//! Networks: a deterministic tanh actor `μ`, two critics `Q₁`, `Q₂`, and soft-updated
//! targets `μ'`, `Q₁'`, `Q₂'` (Eq. 14). Exploration: `A_t = μ(S_t) + 𝒩(0, σ)` clipped to the
//! action box. One update on a minibatch of the replay memory:
//!
//! 1. **target policy smoothing** — `ã = clip(μ'(S') + clip(ε, −c, c), −1, 1)`,
//!    `ε ~ 𝒩(0, σ̃)`;
//! 2. **clipped double Q-learning** — `y = R + γ (1 − terminated) min(Q₁'(S', ã), Q₂'(S', ã))`
//!    (a truncated step bootstraps from its final observation), and each critic regresses
//!    on it: `(1/B) Σ (y − Q_k(S, A))²`;
//! 3. **delayed policy updates** — every `policy_delay` updates the actor ascends
//!    `Q₁(S, μ(S))` (Eq. 17 with the first critic), then all three targets move by Eq. 14.
//!
//! The networks, their backward passes and the helpers are DDPG's ([`crate::algos::ddpg`]).

use crate::LearnError;
use crate::algos::ddpg::{
    Scratch, actor_gradient_through, adam_step, concat_rows, mean_q, soft_update_host,
    tanh_policy_action, weighted_td,
};
use crate::common::network_macs;
use crate::common::noise::{Noise, NoiseConfig};
use crate::common::replay::{Batch, ReplayMemory, td_target};
use crate::common::{
    Agent, ObsNorm, OffPolicyAgent, OffPolicyConfig, UpdateStats, check_obs_norm, rng_from_json,
    rng_to_json, uniform_action,
};
use explorer_nn::host::{HostAdam, HostMlp, load_with_adam, save_with_adam, tanh};
use explorer_nn::init::{Activation, Init};
use explorer_nn::optim::AdamConfig;
use explorer_nn::tensors::TensorMap;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// TD3 settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct Td3Config {
    /// The shared off-policy settings (`sigma` is Eq. 14's soft-update rate τ).
    #[serde(flatten)]
    pub common: OffPolicyConfig,
    /// Exploration noise 𝒩 (Fujimoto et al.: Gaussian σ = 0.1).
    pub noise: NoiseConfig,
    /// Update the actor and the targets every this many critic updates (d = 2).
    #[schemars(range(min = 1))]
    pub policy_delay: usize,
    /// Standard deviation σ̃ of the target policy's smoothing noise (0.2).
    #[schemars(range(min = 0.0))]
    pub target_noise: f64,
    /// The smoothing noise is clipped to `[−c, c]` (c = 0.5).
    #[schemars(range(min = 0.0))]
    pub target_noise_clip: f64,
}

impl Default for Td3Config {
    /// The `paper` preset.
    fn default() -> Self {
        Self::paper()
    }
}

impl Td3Config {
    /// Fujimoto et al.'s settings (their §6.1 and Table 3; Stable-Baselines3's defaults are
    /// the same but for a batch of 256 and 100 warm-up steps): actor and critics 400–300
    /// ReLU, Adam 10⁻³, batch 100, γ = 0.99, τ = 0.005, memory 10⁶, 10,000 steps of uniform
    /// actions first, one update per step, exploration 𝒩(0, 0.1), σ̃ = 0.2, c = 0.5, d = 2.
    pub fn paper() -> Self {
        Self {
            common: OffPolicyConfig {
                hidden: vec![400, 300],
                actor_lr: 1e-3,
                critic_lr: 1e-3,
                gamma: 0.99,
                sigma: 5e-3,
                memory_capacity: 1_000_000,
                batch_size: 100,
                learning_starts: 10_000,
                train_every: 1,
                gradient_steps: 1,
                max_grad_norm: None,
                prioritized: None,
                normalize_obs: false,
            },
            noise: NoiseConfig::Gaussian { sigma: 0.1 },
            policy_delay: 2,
            target_noise: 0.2,
            target_noise_clip: 0.5,
        }
    }

    /// Our `fast` preset: DDPG's `fast` network, memory and schedule (docs/DECISIONS.md) with
    /// TD3's three corrections at the paper's values, and DDPG `fast`'s exploration σ = 0.2.
    pub fn fast() -> Self {
        Self {
            common: OffPolicyConfig::fast(),
            noise: NoiseConfig::Gaussian { sigma: 0.2 },
            policy_delay: 2,
            target_noise: 0.2,
            target_noise_clip: 0.5,
        }
    }

    /// Checks every field (errors name it, e.g. `td3.target_noise`).
    pub fn validate(&self) -> Result<(), LearnError> {
        self.common.validate("td3")?;
        if self.policy_delay == 0 {
            return Err(LearnError::config("td3.policy_delay", "must be at least 1"));
        }
        for (value, field) in [
            (self.target_noise, "td3.target_noise"),
            (self.target_noise_clip, "td3.target_noise_clip"),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(LearnError::config(
                    field,
                    format!("must be a finite number >= 0, got {value}"),
                ));
            }
        }
        match self.noise {
            NoiseConfig::Gaussian { sigma } if sigma >= 0.0 => Ok(()),
            NoiseConfig::OrnsteinUhlenbeck { theta, sigma, dt }
                if theta >= 0.0 && sigma >= 0.0 && dt > 0.0 =>
            {
                Ok(())
            }
            other => Err(LearnError::config(
                "td3.noise",
                format!("σ, θ must be ≥ 0 and dt > 0, got {other:?}"),
            )),
        }
    }

    /// Matrix-multiply FLOPs of one gradient update: target actor and twin target critics,
    /// both critics' steps, and the actor's step (through the first critic) every other
    /// update.
    pub fn update_flops(&self, obs_dim: usize, act_dim: usize) -> f64 {
        let c = &self.common;
        let b = c.batch_size as f64;
        let (mc, gc) = c.critic_macs(obs_dim, act_dim);
        let ma = network_macs(&c.layers(obs_dim, act_dim));
        2.0 * b * (2.5 * ma + 8.5 * mc + 0.5 * gc)
    }
}

crate::training::offpolicy::off_policy_learner!(Td3Config, Td3);

/// A TD3 learner.
pub struct Td3 {
    cfg: Td3Config,
    obs_dim: usize,
    act_dim: usize,
    rng: ChaCha8Rng,
    actor: HostMlp,
    critics: [HostMlp; 2],
    target_actor: HostMlp,
    target_critics: [HostMlp; 2],
    actor_opt: HostAdam,
    critic_opts: [HostAdam; 2],
    noise: Noise,
    updates: u64,
    norm: Option<ObsNorm>,
    scratch: Scratch,
}

impl Td3 {
    /// A fresh learner; the networks are initialised from `rng` (actor, then `Q₁`, `Q₂`),
    /// which then drives the noise and the sampling.
    pub fn new(
        cfg: Td3Config,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        let norm = cfg.common.normalize_obs.then(|| ObsNorm::new(obs_dim));
        let c = &cfg.common;
        let net = |sizes: Vec<usize>, rng: &mut ChaCha8Rng| {
            HostMlp::new(&sizes, Activation::Relu, Init::Uniform, rng)
        };
        let actor = net(c.layers(obs_dim, act_dim), &mut rng);
        let critics = [
            net(c.layers(obs_dim + act_dim, 1), &mut rng),
            net(c.layers(obs_dim + act_dim, 1), &mut rng),
        ];
        let adam = |lr: f64, n: &HostMlp| HostAdam::new(AdamConfig::with_lr(lr), n.params());
        Ok(Self {
            target_actor: actor.clone(),
            target_critics: critics.clone(),
            actor_opt: adam(c.actor_lr, &actor),
            critic_opts: [
                adam(c.critic_lr, &critics[0]),
                adam(c.critic_lr, &critics[1]),
            ],
            noise: Noise::new(cfg.noise, act_dim),
            actor,
            critics,
            cfg,
            obs_dim,
            act_dim,
            rng,
            updates: 0,
            norm,
            scratch: Scratch::default(),
        })
    }

    /// Steps 1–2: the smoothed target action and the clipped double-Q target
    /// `y = R + γ (1 − terminated) min_k Q_k'(S', ã)`.
    fn targets(&mut self, b: &Batch) -> Vec<f32> {
        let (n, od, ad) = (b.size, self.obs_dim, self.act_dim);
        let (sd, clip) = (self.cfg.target_noise, self.cfg.target_noise_clip);
        let sc = &mut self.scratch;
        let raw = self.target_actor.forward(&b.next_obs, n, &mut sc.target);
        let mut next_a = Vec::with_capacity(n * ad);
        for &v in raw {
            let eps: f64 = StandardNormal.sample(&mut self.rng);
            let smoothing = (sd * eps).clamp(-clip, clip) as f32;
            next_a.push((tanh(v) + smoothing).clamp(-1.0, 1.0));
        }
        concat_rows(&b.next_obs, od, &next_a, ad, &mut sc.input);
        let q1 = self.target_critics[0]
            .forward(&sc.input, n, &mut sc.target)
            .to_vec();
        let q2 = self.target_critics[1].forward(&sc.input, n, &mut sc.target);
        let q_next: Vec<f32> = q1.iter().zip(q2).map(|(a, b)| a.min(*b)).collect();
        td_target(&b.rewards, &b.terminated, &q_next, self.cfg.common.gamma)
    }

    /// Step 2's regression of critic `k` on `y`: one Adam step; returns the loss and the TD
    /// errors `Q_k(S, A) − y`.
    fn critic_step(&mut self, k: usize, b: &Batch, y: &[f32]) -> (f64, Vec<f32>, f64) {
        let (n, od, ad) = (b.size, self.obs_dim, self.act_dim);
        let sc = &mut self.scratch;
        concat_rows(&b.obs, od, &b.actions, ad, &mut sc.input);
        let q = self.critics[k].forward(&sc.input, n, &mut sc.critic);
        let q_mean = mean_q(q);
        let (loss, td, dq) = weighted_td(q, y, &b.weights);
        if sc.critic_grads.is_empty() {
            // The twins have one shape; `backward` overwrites the gradients.
            sc.critic_grads = self.critics[k].zero_grads();
        }
        self.critics[k].backward(&mut sc.critic, &dq, &mut sc.critic_grads);
        let max = self.cfg.common.max_grad_norm;
        adam_step(
            &mut self.critic_opts[k],
            &mut self.critics[k],
            &mut sc.critic_grads,
            max,
        );
        (f64::from(loss), td, q_mean)
    }

    /// Step 3: one actor step on `−mean Q₁(S, μ(S))` with the critic frozen; returns the
    /// loss.
    fn actor_step(&mut self, b: &Batch) -> f64 {
        let loss = self.actor_grads(b);
        let max = self.cfg.common.max_grad_norm;
        let sc = &mut self.scratch;
        adam_step(
            &mut self.actor_opt,
            &mut self.actor,
            &mut sc.actor_grads,
            max,
        );
        loss
    }

    /// The actor's loss `−mean Q₁(S, μ(S))` on `b`'s observations, its gradient (through
    /// `∂Q₁/∂A` and the tanh head) left in `scratch.actor_grads`.
    fn actor_grads(&mut self, b: &Batch) -> f64 {
        let dims = (b.size, self.obs_dim, self.act_dim);
        actor_gradient_through(
            &self.actor,
            &self.critics[0],
            &b.obs,
            dims,
            &mut self.scratch,
        )
    }
}

impl Agent for Td3 {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn act_dim(&self) -> usize {
        self.act_dim
    }

    fn act(&mut self, obs: &[f32], explore: bool) -> Vec<f32> {
        let noise = explore.then_some((&mut self.noise, &mut self.rng));
        let (norm, tape) = (self.norm.as_ref(), &mut self.scratch.actor);
        tanh_policy_action(&self.actor, norm, obs, tape, noise)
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
        save_with_adam(t, "actor", &self.actor, &self.actor_opt);
        save_with_adam(t, "critic1", &self.critics[0], &self.critic_opts[0]);
        save_with_adam(t, "critic2", &self.critics[1], &self.critic_opts[1]);
        self.target_actor.save(t, "target_actor");
        self.target_critics[0].save(t, "target_critic1");
        self.target_critics[1].save(t, "target_critic2");
        serde_json::to_value(Td3State {
            rng: rng_to_json(&self.rng),
            updates: self.updates,
            obs_norm: self.norm.clone(),
            adam_steps: [
                self.actor_opt.t,
                self.critic_opts[0].t,
                self.critic_opts[1].t,
            ],
        })
        .expect("the TD3 state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: Td3State = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("td3 state: {e}")))?;
        check_obs_norm("td3", s.obs_norm.as_ref(), self.norm.as_ref())?;
        let c = &self.cfg.common;
        let [actor_steps, steps1, steps2] = s.adam_steps;
        self.actor_opt = load_with_adam(t, "actor", &mut self.actor, c.actor_lr, actor_steps)?;
        let [c1, c2] = &mut self.critics;
        self.critic_opts = [
            load_with_adam(t, "critic1", c1, c.critic_lr, steps1)?,
            load_with_adam(t, "critic2", c2, c.critic_lr, steps2)?,
        ];
        self.target_actor.load(t, "target_actor")?;
        self.target_critics[0].load(t, "target_critic1")?;
        self.target_critics[1].load(t, "target_critic2")?;
        self.rng = rng_from_json(&s.rng)?;
        self.updates = s.updates;
        self.norm = s.obs_norm;
        // The noise process restarts at every episode and checkpoints fall between episodes.
        self.noise.reset();
        Ok(())
    }
}

/// What a TD3 checkpoint's `state.json` holds for the learner (tensors aside).
#[derive(serde::Serialize, serde::Deserialize)]
struct Td3State {
    rng: serde_json::Value,
    updates: u64,
    obs_norm: Option<ObsNorm>,
    /// The actor's, then the two critics' Adam steps.
    adam_steps: [u64; 3],
}

impl OffPolicyAgent for Td3 {
    fn random_action(&mut self) -> Vec<f32> {
        uniform_action(self.act_dim, &mut self.rng)
    }

    fn update(&mut self, memory: &mut ReplayMemory) -> UpdateStats {
        let c = &self.cfg.common;
        let mut b = memory.sample(c.batch_size, &mut self.rng);
        if let Some(norm) = &self.norm {
            norm.apply(&mut b.obs);
            norm.apply(&mut b.next_obs);
        }
        let y = self.targets(&b);
        let (loss1, td, q_mean) = self.critic_step(0, &b, &y);
        let (loss2, _, _) = self.critic_step(1, &b, &y);
        if memory.is_prioritized() {
            memory.update_priorities(&b.indices, &td);
        }
        self.updates += 1;
        let mut actor_loss = 0.0;
        if self.updates.is_multiple_of(self.cfg.policy_delay as u64) {
            actor_loss = self.actor_step(&b);
            let sigma = self.cfg.common.sigma;
            soft_update_host(&self.actor, &mut self.target_actor, sigma);
            for k in 0..2 {
                soft_update_host(&self.critics[k], &mut self.target_critics[k], sigma);
            }
        }
        UpdateStats {
            critic_loss: 0.5 * (loss1 + loss2),
            actor_loss,
            q_mean,
            ..UpdateStats::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn batch(n: usize, od: usize, ad: usize, rng: &mut ChaCha8Rng) -> Batch {
        let mut v = |k: usize, s: f32| {
            (0..k)
                .map(|_| rng.random_range(-s..s))
                .collect::<Vec<f32>>()
        };
        Batch {
            size: n,
            obs: v(n * od, 1.0),
            actions: v(n * ad, 1.0),
            rewards: v(n, 2.0),
            next_obs: v(n * od, 1.0),
            terminated: (0..n).map(|i| (i % 5 == 0) as u8 as f32).collect(),
            indices: (0..n).collect(),
            weights: vec![1.0; n],
        }
    }

    /// Steps 1–2 by hand: without smoothing noise the target is `R + γ(1 − d) min(Q₁', Q₂')`
    /// at `μ'(S')`; with it the target actions stay in the box and move by at most `c`.
    #[test]
    fn the_target_is_the_smaller_twin_at_the_smoothed_target_action() {
        let (od, ad, n) = (4, 2, 12);
        let mut cfg = Td3Config::fast();
        cfg.common.hidden = vec![8];
        cfg.target_noise = 0.0;
        let mut td3 = Td3::new(cfg, od, ad, ChaCha8Rng::seed_from_u64(1)).unwrap();
        let b = batch(n, od, ad, &mut ChaCha8Rng::seed_from_u64(2));
        let y = td3.targets(&b);
        let a: Vec<f32> = td3
            .target_actor
            .predict(&b.next_obs, n)
            .iter()
            .map(|v| v.tanh())
            .collect();
        let mut input = Vec::new();
        concat_rows(&b.next_obs, od, &a, ad, &mut input);
        let q1 = td3.target_critics[0].predict(&input, n);
        let q2 = td3.target_critics[1].predict(&input, n);
        assert_ne!(q1, q2, "two independently initialised critics");
        let q: Vec<f32> = q1.iter().zip(&q2).map(|(a, b)| a.min(*b)).collect();
        let want = td_target(&b.rewards, &b.terminated, &q, 0.97);
        for (g, w) in y.iter().zip(&want) {
            assert!((g - w).abs() < 1e-5, "{y:?} vs {want:?}");
        }
        // With smoothing, the target differs but each target Q stays within the range the
        // twins take over actions within c of μ'(S') (spot check: it is finite and moves).
        td3.cfg.target_noise = 0.2;
        let y2 = td3.targets(&b);
        assert!(y2.iter().all(|v| v.is_finite()));
        assert_ne!(y, y2);
    }

    /// The actor and the targets move only every `policy_delay` updates; the critics every
    /// update; a checkpoint restores the learner exactly.
    #[test]
    fn policy_updates_are_delayed_and_a_checkpoint_restores_them() {
        let (od, ad) = (4, 2);
        let mut cfg = Td3Config::fast();
        cfg.common.hidden = vec![8];
        cfg.common.batch_size = 8;
        let mut td3 = Td3::new(cfg.clone(), od, ad, ChaCha8Rng::seed_from_u64(3)).unwrap();
        let mut memory = ReplayMemory::new(64, od, ad, None);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for _ in 0..32 {
            let b = batch(1, od, ad, &mut rng);
            memory.push(
                &b.obs,
                &b.actions,
                b.rewards[0],
                &b.next_obs,
                b.terminated[0] > 0.5,
            );
        }
        let actor0 = td3.actor.params().to_vec();
        let critic0 = td3.critics[1].params().to_vec();
        td3.update(&mut memory);
        assert_eq!(
            td3.actor.params().to_vec(),
            actor0,
            "no actor step at update 1"
        );
        assert_ne!(
            td3.critics[1].params().to_vec(),
            critic0,
            "the second critic learns"
        );
        td3.update(&mut memory);
        assert_ne!(
            td3.actor.params().to_vec(),
            actor0,
            "the actor steps at update 2"
        );

        let mut t = TensorMap::default();
        let state = td3.save(&mut t);
        let mut back = Td3::new(cfg, od, ad, ChaCha8Rng::seed_from_u64(99)).unwrap();
        back.load(&mut t, &state).unwrap();
        let (s1, s2) = (td3.update(&mut memory), back.update(&mut memory));
        assert_eq!(s1, s2);
        assert_eq!(td3.actor.params().to_vec(), back.actor.params().to_vec());
    }
}
