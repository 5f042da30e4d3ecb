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

use crate::LearnError;
use crate::checkpoint::{TensorMap, load_net, save_net};
use crate::common::{
    Agent, BatchTensors, ObsNorm, OffPolicyAgent, OffPolicyConfig, UpdateStats, check_obs_norm,
    normal_matrix, rng_from_json, rng_to_json,
};
use crate::dist::{bounded_log_std, tanh_gaussian_sample};
use crate::nn::{Devices, Mlp, matrix, to_host};
use crate::optim::{Adam, AdamConfig, ScalarAdam, grads_of, soft_update};
use crate::replay::{ReplayMemory, td_target};
use burn::tensor::Tensor;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// How the temperature δ of Eq. 22 is set.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
}

/// A SAC learner.
pub struct Sac {
    cfg: SacConfig,
    dev: Devices,
    obs_dim: usize,
    act_dim: usize,
    rng: ChaCha8Rng,
    /// π: obs → (mean ‖ raw log-std).
    actor: Mlp,
    critics: [Mlp; 2],
    targets: [Mlp; 2],
    actor_opt: Adam,
    critic_opts: [Adam; 2],
    log_alpha: f64,
    alpha_opt: Option<ScalarAdam>,
    updates: u64,
    norm: Option<ObsNorm>,
}

impl Sac {
    /// A fresh learner; networks are initialised from `rng`, which the learner then keeps
    /// for its sampling.
    pub fn new(
        cfg: SacConfig,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
        dev: Devices,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        let norm = cfg.common.normalize_obs.then(|| ObsNorm::new(obs_dim));
        let c = &cfg.common;
        let actor = Mlp::new(&c.layers(obs_dim, 2 * act_dim), &mut rng, &dev.grad);
        let critic_layers = c.layers(obs_dim + act_dim, 1);
        let critics = [
            Mlp::new(&critic_layers, &mut rng, &dev.grad),
            Mlp::new(&critic_layers, &mut rng, &dev.grad),
        ];
        let targets = [critics[0].frozen(), critics[1].frozen()];
        let actor_opt = Adam::new(AdamConfig::with_lr(c.actor_lr), &actor, &dev.plain);
        let critic_opts = [
            Adam::new(AdamConfig::with_lr(c.critic_lr), &critics[0], &dev.plain),
            Adam::new(AdamConfig::with_lr(c.critic_lr), &critics[1], &dev.plain),
        ];
        let (log_alpha, alpha_opt) = match cfg.temperature {
            Temperature::Fixed { alpha } => (alpha.max(1e-300).ln(), None),
            Temperature::Auto { initial, lr } => {
                (initial.ln(), Some(ScalarAdam::new(AdamConfig::with_lr(lr))))
            }
        };
        Ok(Self {
            cfg,
            dev,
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
        })
    }

    /// Current temperature δ.
    pub fn alpha(&self) -> f64 {
        match self.cfg.temperature {
            Temperature::Fixed { alpha } => alpha,
            Temperature::Auto { .. } => self.log_alpha.exp(),
        }
    }

    /// Splits the actor's output into mean and bounded log-std.
    fn heads(&self, out: Tensor<2>) -> (Tensor<2>, Tensor<2>) {
        let [n, _] = out.dims();
        let a = self.act_dim;
        let mean = out.clone().slice([0..n, 0..a]);
        let log_std = bounded_log_std(out.slice([0..n, a..2 * a]));
        (mean, log_std)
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
        let x = matrix(obs, 1, self.obs_dim, &self.dev.plain);
        let out = to_host(self.actor.frozen().forward(x));
        let a = self.act_dim;
        (0..a)
            .map(|j| {
                let mean = out[j] as f64;
                if explore {
                    let raw = out[a + j] as f64;
                    let log_std = crate::dist::LOG_STD_MIN
                        + 0.5
                            * (crate::dist::LOG_STD_MAX - crate::dist::LOG_STD_MIN)
                            * (raw.tanh() + 1.0);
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
        let mut opt_steps = Vec::new();
        let nets: [(&str, &Mlp, Option<&Adam>); 5] = [
            ("actor", &self.actor, Some(&self.actor_opt)),
            ("critic1", &self.critics[0], Some(&self.critic_opts[0])),
            ("critic2", &self.critics[1], Some(&self.critic_opts[1])),
            ("target1", &self.targets[0], None),
            ("target2", &self.targets[1], None),
        ];
        for (name, net, opt) in nets {
            save_net(t, name, net, opt);
            if let Some(o) = opt {
                opt_steps.push(o.steps());
            }
        }
        let adam_steps = [opt_steps[0], opt_steps[1], opt_steps[2]];
        serde_json::to_value(SacState {
            rng: rng_to_json(&self.rng),
            log_alpha: self.log_alpha,
            alpha_opt: self.alpha_opt,
            updates: self.updates,
            obs_norm: self.norm.clone(),
            adam_steps,
        })
        .expect("the SAC state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: SacState = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("sac state: {e}")))?;
        check_obs_norm("sac", s.obs_norm.as_ref(), self.norm.as_ref())?;
        let c = &self.cfg.common;
        let (ac, cc) = (
            AdamConfig::with_lr(c.actor_lr),
            AdamConfig::with_lr(c.critic_lr),
        );
        let d = self.dev.clone();
        let steps = s.adam_steps;
        self.actor_opt =
            load_net(t, "actor", &mut self.actor, Some((ac, steps[0])), &d)?.expect("adam");
        for k in 0..2 {
            self.critic_opts[k] = load_net(
                t,
                &format!("critic{}", k + 1),
                &mut self.critics[k],
                Some((cc, steps[k + 1])),
                &d,
            )?
            .expect("adam");
            load_net(
                t,
                &format!("target{}", k + 1),
                &mut self.targets[k],
                None,
                &d,
            )?;
        }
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
        let alpha = self.alpha();

        // value target (no gradient): A' ~ π(·|S'), clipped double-Q minus δ log π.
        let (mean, log_std) = self.heads(self.actor.frozen().forward(t.next_obs.clone()));
        let eps = normal_matrix(&mut self.rng, n, self.act_dim, &self.dev.plain);
        let next = tanh_gaussian_sample(mean, log_std, eps);
        let next_in = Tensor::cat(vec![t.next_obs.clone(), next.action], 1);
        let q_next = self.targets[0]
            .forward(next_in.clone())
            .min_pair(self.targets[1].forward(next_in));
        let v_next = to_host(q_next - next.log_prob.mul_scalar(alpha));
        let y = td_target(&b.rewards, &b.terminated, &v_next, c.gamma);
        let y = matrix(y, n, 1, &self.dev.grad);

        // critic loss: both critics regress on y (importance-weighted under prioritized replay).
        let sa = Tensor::cat(vec![t.obs.clone(), t.actions.clone()], 1);
        let q1 = self.critics[0].forward(sa.clone());
        let q2 = self.critics[1].forward(sa);
        let td1 = q1 - y.clone();
        let td2 = q2 - y;
        if memory.is_prioritized() {
            memory.update_priorities(&b.indices, &to_host(td1.clone().inner()));
        }
        let critic_loss =
            (td1.square() * t.weights.clone()).mean() + (td2.square() * t.weights).mean();
        let critic_loss_value = critic_loss.clone().into_scalar::<f32>() as f64;
        let grads = critic_loss.backward();
        for k in 0..2 {
            let g = grads_of(&self.critics[k], &grads);
            self.critic_opts[k].step(&mut self.critics[k], g, c.max_grad_norm, &self.dev.grad);
        }

        // policy loss: δ log π(Ã|S) − min_k Q_k(S, Ã), critics frozen.
        let (mean, log_std) = self.heads(self.actor.forward(t.obs.clone()));
        let eps = normal_matrix(&mut self.rng, n, self.act_dim, &self.dev.grad);
        let pi = tanh_gaussian_sample(mean, log_std, eps);
        let s_pi = Tensor::cat(vec![t.obs, pi.action], 1);
        let q_pi = self.critics[0]
            .frozen()
            .forward(s_pi.clone())
            .min_pair(self.critics[1].frozen().forward(s_pi));
        let log_probs = to_host(pi.log_prob.clone().inner());
        let mean_log_prob = log_probs.iter().map(|&x| x as f64).sum::<f64>() / n as f64;
        let actor_loss = (pi.log_prob.mul_scalar(alpha) - q_pi).mean();
        let actor_loss_value = actor_loss.clone().into_scalar::<f32>() as f64;
        let grads = actor_loss.backward();
        let g = grads_of(&self.actor, &grads);
        self.actor_opt
            .step(&mut self.actor, g, c.max_grad_norm, &self.dev.grad);

        // temperature loss: −δ (log π + H̄), H̄ = −|𝒜|; d/d log δ = −δ (mean log π + H̄).
        if let Some(opt) = &mut self.alpha_opt {
            let target_entropy = -(self.act_dim as f64);
            let grad = -alpha * (mean_log_prob + target_entropy);
            self.log_alpha = opt.step(self.log_alpha, grad);
        }

        // soft update, Eq. 14.
        for k in 0..2 {
            soft_update(&self.critics[k], &mut self.targets[k], c.sigma);
        }
        self.updates += 1;
        UpdateStats {
            critic_loss: critic_loss_value,
            actor_loss: actor_loss_value,
            alpha,
        }
    }
}
