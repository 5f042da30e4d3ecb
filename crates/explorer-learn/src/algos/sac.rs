//! Soft Actor-Critic (§4.2.4, Eq. 22; Haarnoja et al. 2018): a tanh-squashed Gaussian actor,
//! twin critics with clipped double-Q, soft-updated target critics (Eq. 14) and a fixed or
//! automatically tuned temperature δ.
//!
//! One update, in the paper's order:
//! 1. **value target** — `y = R + γ(1 − terminated)(min_k Q'_k(S', A') − δ log π(A'|S'))`,
//!    `A' ~ π(·|S')` (a truncated step bootstraps from its final observation);
//! 2. **critic loss** — `Σ_k mean (Q_k(S, A) − y)²`;
//! 3. **policy loss** — maximise Eq. 22's `E[min_k Q_k(S, Ã) − δ log π(Ã|S)]`, `Ã` the
//!    reparameterised sample;
//! 4. **temperature loss** — `−δ · mean(log π + H̄)`, target entropy `H̄ = −|𝒜|` (auto mode);
//! 5. **soft update** of both target critics.
//!
//! The networks are host MLPs ([`explorer_nn::host`]) with their backward passes written out:
//! the critics' regression, and the policy's reparameterised gradient through the tanh
//! squashing, the bounded log-std and the critics' input ([`explorer_nn::dist::tanh_gaussian_sample`]).
//! A test checks both losses' gradients against central differences ([`explorer_nn::gradcheck`]).

use crate::LearnError;
use crate::algos::ddpg::{adam_step, concat_rows, mean_q, soft_update_host, weighted_td};
use crate::common::network_macs;
use crate::common::replay::{Batch, ReplayMemory, td_target};
use crate::common::{
    Agent, ObsNorm, OffPolicyAgent, OffPolicyConfig, UpdateStats, check_obs_norm, rng_from_json,
    rng_to_json, uniform_action,
};
use explorer_nn::dist::{LOG_STD_MAX, LOG_STD_MIN, tanh_gaussian_sample};
use explorer_nn::host::{HostAdam, HostMlp, Tape, load_with_adam, save_with_adam};
use explorer_nn::init::{Activation, Init};
use explorer_nn::optim::{AdamConfig, ScalarAdam};
use explorer_nn::tensors::TensorMap;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// How the temperature δ of Eq. 22 is set.
#[derive(
    Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Temperature {
    /// A constant δ.
    Fixed {
        /// δ.
        alpha: f64,
    },
    /// δ tuned by gradient descent towards the target entropy `−|𝒜|` (Haarnoja et al. 2018b).
    Auto {
        /// Starting δ.
        initial: f64,
        /// Learning rate of log δ (Adam).
        lr: f64,
    },
}

/// SAC settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct SacConfig {
    /// The shared off-policy settings.
    #[serde(flatten)]
    pub common: OffPolicyConfig,
    /// Temperature δ (the paper does not state it; default: automatic from δ = 1, lr = critic_lr).
    pub temperature: Temperature,
}

impl Default for SacConfig {
    /// The `paper` preset.
    fn default() -> Self {
        Self::paper()
    }
}

impl SacConfig {
    /// Table 2 exactly: actor 2FC-(obs, 1024, 2), twin critics 2FC-(obs+2, 1024, 1), actor
    /// lr 5×10⁻³, critic lr 10⁻³, γ = 0.99, σ = 5×10⁻³, memory 3×10⁶, batch 128, Adam.
    /// Unstated in the paper (our choices): 10,000 warm-up steps, one update per step,
    /// automatic temperature, no gradient clipping, uniform replay.
    pub fn paper() -> Self {
        Self {
            common: OffPolicyConfig {
                hidden: vec![1024],
                actor_lr: 5e-3,
                critic_lr: 1e-3,
                gamma: 0.99,
                sigma: 5e-3,
                memory_capacity: 3_000_000,
                batch_size: 128,
                learning_starts: 10_000,
                train_every: 1,
                gradient_steps: 1,
                max_grad_norm: None,
                prioritized: None,
                normalize_obs: false,
            },
            temperature: Temperature::Auto {
                initial: 1.0,
                lr: 1e-3,
            },
        }
    }

    /// Our `fast` preset, chosen by measurement on 2 cores (docs/DECISIONS.md).
    pub fn fast() -> Self {
        Self {
            common: OffPolicyConfig::fast(),
            temperature: Temperature::Auto {
                initial: 0.2,
                lr: 1e-3,
            },
        }
    }

    /// Checks every field (errors name it, e.g. `sac.actor_lr`).
    pub fn validate(&self) -> Result<(), LearnError> {
        self.common.validate("sac")?;
        match self.temperature {
            Temperature::Fixed { alpha } if !(alpha.is_finite() && alpha >= 0.0) => Err(
                LearnError::config("sac.temperature.alpha", format!("must be ≥ 0, got {alpha}")),
            ),
            Temperature::Auto { initial, lr } if !(initial > 0.0 && lr > 0.0) => {
                Err(LearnError::config(
                    "sac.temperature",
                    format!("initial and lr must be > 0, got {initial} and {lr}"),
                ))
            }
            _ => Ok(()),
        }
    }

    /// Matrix-multiply FLOPs of one gradient update: the actor (mean and log σ heads) four
    /// times, the twin critics ten times and their input gradients twice, per transition of
    /// the batch.
    pub fn update_flops(&self, obs_dim: usize, act_dim: usize) -> f64 {
        let c = &self.common;
        let b = c.batch_size as f64;
        let (mc, gc) = c.critic_macs(obs_dim, act_dim);
        let ma = network_macs(&c.layers(obs_dim, 2 * act_dim));
        2.0 * b * (4.0 * ma + 10.0 * mc + 2.0 * gc)
    }
}

crate::training::offpolicy::off_policy_learner!(SacConfig, Sac);

/// A SAC learner.
pub struct Sac {
    cfg: SacConfig,
    obs_dim: usize,
    act_dim: usize,
    rng: ChaCha8Rng,
    /// π: obs → (mean ‖ raw log-std).
    actor: HostMlp,
    critics: [HostMlp; 2],
    targets: [HostMlp; 2],
    actor_opt: HostAdam,
    critic_opts: [HostAdam; 2],
    log_alpha: f64,
    alpha_opt: Option<ScalarAdam>,
    updates: u64,
    norm: Option<ObsNorm>,
    scratch: Scratch,
}

/// Buffers an update reuses.
#[derive(Default)]
struct Scratch {
    actor: Tape,
    critics: [Tape; 2],
    input: Vec<f32>,
    actor_grads: Vec<Vec<f32>>,
    critic_grads: [Vec<Vec<f32>>; 2],
}

impl Sac {
    /// A fresh learner; networks are initialised from `rng`, which the learner then keeps
    /// for its sampling.
    pub fn new(
        cfg: SacConfig,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        let norm = cfg.common.normalize_obs.then(|| ObsNorm::new(obs_dim));
        let c = &cfg.common;
        let net = |sizes: &[usize], rng: &mut ChaCha8Rng| {
            HostMlp::new(sizes, Activation::Relu, Init::Uniform, rng)
        };
        let actor = net(&c.layers(obs_dim, 2 * act_dim), &mut rng);
        let critic_layers = c.layers(obs_dim + act_dim, 1);
        let critics = [net(&critic_layers, &mut rng), net(&critic_layers, &mut rng)];
        let targets = [critics[0].clone(), critics[1].clone()];
        let adam = |lr: f64, n: &HostMlp| HostAdam::new(AdamConfig::with_lr(lr), n.params());
        let actor_opt = adam(c.actor_lr, &actor);
        let critic_opts = [
            adam(c.critic_lr, &critics[0]),
            adam(c.critic_lr, &critics[1]),
        ];
        let (log_alpha, alpha_opt) = match cfg.temperature {
            Temperature::Fixed { alpha } => (alpha.max(1e-300).ln(), None),
            Temperature::Auto { initial, lr } => {
                (initial.ln(), Some(ScalarAdam::new(AdamConfig::with_lr(lr))))
            }
        };
        Ok(Self {
            cfg,
            obs_dim,
            act_dim,
            rng,
            actor,
            critics,
            targets,
            actor_opt,
            critic_opts,
            log_alpha,
            alpha_opt,
            updates: 0,
            norm,
            scratch: Scratch::default(),
        })
    }

    /// The temperature δ now.
    pub fn alpha(&self) -> f64 {
        match self.cfg.temperature {
            Temperature::Fixed { alpha } => alpha,
            Temperature::Auto { .. } => self.log_alpha.exp(),
        }
    }

    /// `n × act` standard-normal draws from the learner's generator.
    fn normals(&mut self, n: usize) -> Vec<f32> {
        (0..n * self.act_dim)
            .map(|_| {
                let x: f64 = StandardNormal.sample(&mut self.rng);
                x as f32
            })
            .collect()
    }

    /// Steps 1–2: the value target (a fresh sample `A' ~ π(·|S')`, clipped double-Q minus
    /// δ log π) and both critics' regression on it; the gradients left in
    /// `scratch.critic_grads`. Returns the loss and the first critic's TD errors.
    fn critic_grads(&mut self, b: &Batch, alpha: f64) -> (f64, Vec<f32>, f64) {
        let (n, od, ad) = (b.size, self.obs_dim, self.act_dim);
        let eps = self.normals(n);
        let sc = &mut self.scratch;
        let out = self.actor.forward(&b.next_obs, n, &mut sc.actor);
        let next = tanh_gaussian_sample(out, ad, eps);
        concat_rows(&b.next_obs, od, &next.action, ad, &mut sc.input);
        let q1 = self.targets[0]
            .forward(&sc.input, n, &mut sc.critics[0])
            .to_vec();
        let q2 = self.targets[1].forward(&sc.input, n, &mut sc.critics[1]);
        let v_next: Vec<f32> = q1
            .iter()
            .zip(q2)
            .zip(&next.log_prob)
            .map(|((a, b), lp)| a.min(*b) - lp * alpha as f32)
            .collect();
        let y = td_target(&b.rewards, &b.terminated, &v_next, self.cfg.common.gamma);
        concat_rows(&b.obs, od, &b.actions, ad, &mut sc.input);
        let mut loss = 0.0f32;
        let (mut td_first, mut q_mean) = (Vec::new(), 0.0);
        for k in 0..2 {
            let q = self.critics[k].forward(&sc.input, n, &mut sc.critics[k]);
            if k == 0 {
                q_mean = mean_q(q);
            }
            let (critic_loss, td, dq) = weighted_td(q, &y, &b.weights);
            loss += critic_loss;
            if sc.critic_grads[k].is_empty() {
                sc.critic_grads[k] = self.critics[k].zero_grads();
            }
            self.critics[k].backward(&mut sc.critics[k], &dq, &mut sc.critic_grads[k]);
            if k == 0 {
                td_first = td;
            }
        }
        (f64::from(loss), td_first, q_mean)
    }

    /// Step 3, Eq. 22: the policy loss `mean(δ log π(Ã|S) − min_k Q_k(S, Ã))` of a fresh
    /// reparameterised sample, the critics frozen; its gradient left in
    /// `scratch.actor_grads`. Returns the loss and the mean log π.
    fn actor_grads(&mut self, b: &Batch, alpha: f64) -> (f64, f64) {
        let (n, od, ad) = (b.size, self.obs_dim, self.act_dim);
        let eps = self.normals(n);
        let sc = &mut self.scratch;
        let out = self.actor.forward(&b.obs, n, &mut sc.actor);
        let pi = tanh_gaussian_sample(out, ad, eps);
        concat_rows(&b.obs, od, &pi.action, ad, &mut sc.input);
        let q1 = self.critics[0]
            .forward(&sc.input, n, &mut sc.critics[0])
            .to_vec();
        let q2 = self.critics[1]
            .forward(&sc.input, n, &mut sc.critics[1])
            .to_vec();
        let alpha32 = alpha as f32;
        let loss = (0..n)
            .map(|i| pi.log_prob[i] * alpha32 - q1[i].min(q2[i]))
            .sum::<f32>()
            / n as f32;
        // ∂L/∂Q: −1/n on the smaller of the two critics, row by row.
        let inv = 1.0 / n as f32;
        let dq1: Vec<f32> = (0..n)
            .map(|i| if q1[i] <= q2[i] { -inv } else { 0.0 })
            .collect();
        let dq2: Vec<f32> = (0..n)
            .map(|i| if q1[i] <= q2[i] { 0.0 } else { -inv })
            .collect();
        // ∂Q/∂A only: the critics are frozen here, and the observation columns need none.
        let cols = od..od + ad;
        let dx1 = self.critics[0].input_gradient(&mut sc.critics[0], &dq1, cols.clone());
        let dx2 = self.critics[1].input_gradient(&mut sc.critics[1], &dq2, cols);
        // Through a = tanh(u), u = μ + σ ε, log σ = min + (max − min)(tanh(raw) + 1)/2, and
        // log π's own terms: ∂ log π/∂u = 2a (the tanh correction), ∂ log π/∂ log σ = −1.
        let half = 0.5 * (LOG_STD_MAX - LOG_STD_MIN) as f32;
        let d_lp = alpha32 * inv;
        let mut d_out = vec![0.0f32; n * 2 * ad];
        for i in 0..n {
            for j in 0..ad {
                let k = i * ad + j;
                let a = pi.action[k];
                let d_a = dx1[k] + dx2[k];
                let d_u = d_a * (1.0 - a * a) + d_lp * 2.0 * a;
                let d_log_std = d_u * pi.std[k] * pi.eps[k] - d_lp;
                let t = pi.tanh_raw[k];
                d_out[i * 2 * ad + j] = d_u;
                d_out[i * 2 * ad + ad + j] = d_log_std * half * (1.0 - t * t);
            }
        }
        if sc.actor_grads.is_empty() {
            sc.actor_grads = self.actor.zero_grads();
        }
        self.actor
            .backward(&mut sc.actor, &d_out, &mut sc.actor_grads);
        let mean_log_prob = pi.log_prob.iter().map(|&x| f64::from(x)).sum::<f64>() / n as f64;
        (f64::from(loss), mean_log_prob)
    }
}

impl Agent for Sac {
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
        let out = self
            .actor
            .forward(&obs, 1, &mut self.scratch.actor)
            .to_vec();
        let a = self.act_dim;
        (0..a)
            .map(|j| {
                let mean = out[j] as f64;
                if explore {
                    let raw = out[a + j] as f64;
                    let log_std =
                        LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (raw.tanh() + 1.0);
                    let eps: f64 = StandardNormal.sample(&mut self.rng);
                    (mean + log_std.exp() * eps).tanh() as f32
                } else {
                    mean.tanh() as f32
                }
            })
            .collect()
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
        self.targets[0].save(t, "target1");
        self.targets[1].save(t, "target2");
        serde_json::to_value(SacState {
            rng: rng_to_json(&self.rng),
            log_alpha: self.log_alpha,
            alpha_opt: self.alpha_opt,
            updates: self.updates,
            obs_norm: self.norm.clone(),
            adam_steps: [
                self.actor_opt.t,
                self.critic_opts[0].t,
                self.critic_opts[1].t,
            ],
        })
        .expect("the SAC state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: SacState = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("sac state: {e}")))?;
        check_obs_norm("sac", s.obs_norm.as_ref(), self.norm.as_ref())?;
        let c = &self.cfg.common;
        let [actor_steps, steps1, steps2] = s.adam_steps;
        self.actor_opt = load_with_adam(t, "actor", &mut self.actor, c.actor_lr, actor_steps)?;
        let [c1, c2] = &mut self.critics;
        self.critic_opts = [
            load_with_adam(t, "critic1", c1, c.critic_lr, steps1)?,
            load_with_adam(t, "critic2", c2, c.critic_lr, steps2)?,
        ];
        self.targets[0].load(t, "target1")?;
        self.targets[1].load(t, "target2")?;
        self.rng = rng_from_json(&s.rng)?;
        self.log_alpha = s.log_alpha;
        self.alpha_opt = s.alpha_opt;
        self.updates = s.updates;
        self.norm = s.obs_norm;
        Ok(())
    }
}

/// What a SAC checkpoint's `state.json` holds for the learner (tensors aside).
#[derive(serde::Serialize, serde::Deserialize)]
struct SacState {
    rng: serde_json::Value,
    log_alpha: f64,
    alpha_opt: Option<ScalarAdam>,
    updates: u64,
    obs_norm: Option<ObsNorm>,
    /// The actor's, then the two critics' Adam steps.
    adam_steps: [u64; 3],
}

impl OffPolicyAgent for Sac {
    fn random_action(&mut self) -> Vec<f32> {
        uniform_action(self.act_dim, &mut self.rng)
    }

    fn update(&mut self, memory: &mut ReplayMemory) -> UpdateStats {
        let c = &self.cfg.common;
        let (batch, max) = (c.batch_size, c.max_grad_norm);
        let mut b = memory.sample(batch, &mut self.rng);
        if let Some(norm) = &self.norm {
            norm.apply(&mut b.obs);
            norm.apply(&mut b.next_obs);
        }
        let alpha = self.alpha();
        // 1–2. value target and critic loss.
        let (critic_loss, td, q_mean) = self.critic_grads(&b, alpha);
        if memory.is_prioritized() {
            memory.update_priorities(&b.indices, &td);
        }
        let sc = &mut self.scratch;
        for k in 0..2 {
            let grads = &mut sc.critic_grads[k];
            adam_step(&mut self.critic_opts[k], &mut self.critics[k], grads, max);
        }
        // 3. policy loss.
        let (actor_loss, mean_log_prob) = self.actor_grads(&b, alpha);
        let sc = &mut self.scratch;
        adam_step(
            &mut self.actor_opt,
            &mut self.actor,
            &mut sc.actor_grads,
            max,
        );
        // 4. temperature loss: −δ (log π + H̄), H̄ = −|𝒜|; d/d log δ = −δ (mean log π + H̄).
        if let Some(opt) = &mut self.alpha_opt {
            let target_entropy = -(self.act_dim as f64);
            let grad = -alpha * (mean_log_prob + target_entropy);
            self.log_alpha = opt.step(self.log_alpha, grad);
        }
        // 5. soft update, Eq. 14.
        let sigma = self.cfg.common.sigma;
        for k in 0..2 {
            soft_update_host(&self.critics[k], &mut self.targets[k], sigma);
        }
        self.updates += 1;
        UpdateStats {
            critic_loss,
            actor_loss,
            alpha,
            entropy: -mean_log_prob,
            q_mean,
            ..UpdateStats::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use explorer_nn::gradcheck::{
        assert_gradients_close, central_differences, concat, mlp_forward, widen, widen1,
    };
    use rand::{Rng, SeedableRng};

    /// Eq. 22's reparameterised sample in `f64` from the actor's outputs `[n, 2·act]` (means,
    /// then raw log σ bounded by tanh) and the noise: the actions `tanh(μ + σ ε)` and
    /// `log π = Σ [log N(u; μ, σ) − log(1 − tanh² u)]`.
    fn sample(out: &[f64], eps: &[f64], ad: usize) -> (Vec<f64>, Vec<f64>) {
        let n = eps.len() / ad;
        let (mut actions, mut log_prob) = (Vec::new(), Vec::new());
        for i in 0..n {
            let mut lp = 0.0;
            for j in 0..ad {
                let (m, raw, e) = (
                    out[i * 2 * ad + j],
                    out[i * 2 * ad + ad + j],
                    eps[i * ad + j],
                );
                let log_std = LOG_STD_MIN + (LOG_STD_MAX - LOG_STD_MIN) * (raw.tanh() + 1.0) / 2.0;
                let u = m + log_std.exp() * e;
                let a = u.tanh();
                lp += -0.5 * e * e
                    - log_std
                    - 0.5 * (2.0 * std::f64::consts::PI).ln()
                    - (1.0 - a * a).ln();
                actions.push(a);
            }
            log_prob.push(lp);
        }
        (actions, log_prob)
    }

    /// The written-out gradients of the critic and policy losses equal central differences
    /// of the same losses, with the same noise, written out in `f64` (to 10⁻⁴).
    #[test]
    fn host_gradients_match_central_differences() {
        let (od, ad, n) = (5, 2, 16);
        let mut cfg = SacConfig::fast();
        cfg.common.hidden = vec![8, 6];
        let mut sac = Sac::new(cfg, od, ad, ChaCha8Rng::seed_from_u64(3)).unwrap();
        for p in sac.targets[1].params_mut() {
            p.iter_mut().for_each(|v| *v *= 0.8);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut v = |k: usize| {
            (0..k)
                .map(|_| rng.random_range(-1.0f32..1.0))
                .collect::<Vec<_>>()
        };
        let b = Batch {
            size: n,
            obs: v(n * od),
            actions: v(n * ad),
            rewards: v(n),
            next_obs: v(n * od),
            terminated: (0..n).map(|i| (i % 4 == 0) as u8 as f32).collect(),
            indices: (0..n).collect(),
            weights: v(n).into_iter().map(|w| 0.5 + w.abs()).collect(),
        };
        let alpha = 0.3;
        let net = |m: &HostMlp, p: &[Vec<f64>], x: &[f64]| mlp_forward(m, p, x, n);
        // The noise the host update draws next.
        let next_noise = |sac: &Sac| -> Vec<f64> {
            let mut probe = sac.rng.clone();
            (0..n * ad)
                .map(|_| {
                    let z: f64 = StandardNormal.sample(&mut probe);
                    f64::from(z as f32)
                })
                .collect()
        };
        let (obs, next_obs) = (widen1(&b.obs), widen1(&b.next_obs));

        // Critics: y = R + γ(1 − terminated)(min_k Q'_k(S', Ã') − α log π(Ã'|S')), a constant.
        let eps = next_noise(&sac);
        let (next_a, next_lp) = sample(
            &net(&sac.actor, &widen(sac.actor.params()), &next_obs),
            &eps,
            ad,
        );
        let next_in = concat(&next_obs, od, &next_a, ad);
        let q1 = net(&sac.targets[0], &widen(sac.targets[0].params()), &next_in);
        let q2 = net(&sac.targets[1], &widen(sac.targets[1].params()), &next_in);
        let gamma = sac.cfg.common.gamma;
        let y: Vec<f64> = (0..n)
            .map(|i| {
                let v_next = q1[i].min(q2[i]) - alpha * next_lp[i];
                f64::from(b.rewards[i]) + gamma * (1.0 - f64::from(b.terminated[i])) * v_next
            })
            .collect();
        let sa = concat(&obs, od, &widen1(&b.actions), ad);
        let critic_loss = |k: usize| {
            let (sac, sa, y, w) = (&sac, &sa, &y, &b.weights);
            move |p: &[Vec<f64>]| {
                let q = net(&sac.critics[k], p, sa);
                (0..n)
                    .map(|i| f64::from(w[i]) * (q[i] - y[i]).powi(2))
                    .sum::<f64>()
                    / n as f64
            }
        };
        let want = critic_loss(0)(&widen(sac.critics[0].params()))
            + critic_loss(1)(&widen(sac.critics[1].params()));
        let fd: Vec<_> = (0..2)
            .map(|k| central_differences(&widen(sac.critics[k].params()), 1e-6, critic_loss(k)))
            .collect();
        let q_now = net(&sac.critics[0], &widen(sac.critics[0].params()), &sa);
        let want_q = q_now.iter().sum::<f64>() / n as f64;
        let (loss, _, q_mean) = sac.critic_grads(&b, alpha);
        assert!(
            (loss - want).abs() < 1e-4 * (1.0 + want.abs()),
            "{loss} vs {want}"
        );
        // The `q_mean` diagnostic: the first critic's mean estimate on the stored actions.
        assert!(
            (q_mean - want_q).abs() < 1e-5 * (1.0 + want_q.abs()),
            "{q_mean} vs {want_q}"
        );
        for (got, want) in sac.scratch.critic_grads.iter().zip(&fd) {
            assert_gradients_close(got, want, 1e-4, "critic");
        }

        // Policy: mean(α log π(Ã|S) − min_k Q_k(S, Ã)), the critics frozen.
        let eps = next_noise(&sac);
        let critics: Vec<Vec<Vec<f64>>> = sac.critics.iter().map(|c| widen(c.params())).collect();
        let actor_loss = |p: &[Vec<f64>]| {
            let (a, lp) = sample(&net(&sac.actor, p, &obs), &eps, ad);
            let s_pi = concat(&obs, od, &a, ad);
            let q1 = net(&sac.critics[0], &critics[0], &s_pi);
            let q2 = net(&sac.critics[1], &critics[1], &s_pi);
            (0..n)
                .map(|i| alpha * lp[i] - q1[i].min(q2[i]))
                .sum::<f64>()
                / n as f64
        };
        let want = actor_loss(&widen(sac.actor.params()));
        let fd = central_differences(&widen(sac.actor.params()), 1e-6, actor_loss);
        let (loss, _) = sac.actor_grads(&b, alpha);
        assert!(
            (loss - want).abs() < 1e-4 * (1.0 + want.abs()),
            "{loss} vs {want}"
        );
        assert_gradients_close(&sac.scratch.actor_grads, &fd, 1e-4, "actor");
    }
}
