//! Asynchronous Advantage Actor-Critic (§4.2.3, Eqs. 20–21; Mnih et al. 2016): W worker
//! threads, each with its own environment and a local copy `θ_i` of the global actor and
//! critic, push gradients asynchronously into the shared global networks `θ`, which one
//! RMSProp per network with statistics shared by all workers updates.
//!
//! A worker's loop, in the paper's order:
//! 1. **sync** — copy the global parameters into the local networks;
//! 2. **rollout** — play up to `n_steps` steps (Table 2's "global update steps": 10) or to
//!    the end of the episode with the local policy;
//! 3. **returns** — `R_φ = Σ_k γᵏ R_{t+k} + γⁿ V(S_{t+n}|θ_i^Q)` by GAE with λ (λ = 1: exactly
//!    these n-step returns), no bootstrap after a win, the final observation's value after a
//!    truncation; `Â = R_φ − V(S_t|θ_i^Q)`;
//! 4. **actor gradient**, Eq. 20 — `∇_{θ_i^μ} log π(A_t|S_t) Â` plus the entropy bonus;
//! 5. **critic gradient**, Eq. 21 — `∂(R_φ − V_i(S_t|θ_i^Q))² / ∂θ_i^Q`;
//! 6. **global update** — under one lock, shared RMSProp steps the global networks with the
//!    local gradients, and the worker copies the result back (step 1).
//!
//! Reproducibility: with one worker a run is deterministic and a resumed run equals an
//! uninterrupted one. With W > 1, which episode a worker plays and the order in which
//! updates reach the global networks depend on thread timing, so runs differ; each update
//! is still applied atomically (no Hogwild races), every training episode `e` is still the
//! game seeded `derive_seed(seed, e)`, rows are still written in episode order, and
//! checkpoints are consistent (they are taken when no episode is in flight).

use crate::LearnError;
use crate::checkpoint::TensorMap;
use crate::common::{Agent, UpdateStats, derive_seed};
use crate::dist::{gaussian_entropy, gaussian_log_prob};
use crate::env::Environment;
use crate::nn::{
    Activation, Devices, Mlp, Params, matrix, params_to_host, set_params_from_host, to_host,
};
use crate::onpolicy::{
    GaussianActor, OnPolicyConfig, clip_action, deterministic_action, episode_rng, gae,
    sample_action,
};
use crate::optim::{RmsProp, RmsPropConfig, clip_host_grad_norm, grads_of};
use crate::trainer::{Finished, episode_report};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Mutex;

/// A3C settings. Field docs give the `paper` preset's value (Table 2) where it states one.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct A3cConfig {
    /// The shared on-policy settings.
    #[serde(flatten)]
    pub common: OnPolicyConfig,
    /// Worker threads W; 0 means the number of cores available.
    pub workers: usize,
    /// Steps between global updates, n (Table 2's "global update steps": 10).
    pub n_steps: usize,
    /// RMSProp decay α (Table 2 says RMSProp; α = 0.99 as Mnih et al. and PyTorch).
    pub rmsprop_alpha: f64,
    /// RMSProp ε (10⁻⁵, as Stable-Baselines3's A2C).
    pub rmsprop_eps: f64,
}

impl A3cConfig {
    /// Table 2: actor 2FC-(obs, 1024, 2), critic 2FC-(obs, 1024, 1), actor lr 2×10⁻⁵, critic
    /// lr 10⁻⁴, γ = 0.9, 10 global update steps, RMSProp. Unstated (our choices): one
    /// worker per core, λ = 1 (n-step returns), entropy bonus 0.01, σ starting at 1,
    /// RMSProp α = 0.99, ε = 10⁻⁵, no clipping.
    pub fn paper() -> Self {
        Self {
            common: OnPolicyConfig {
                hidden: vec![1024],
                actor_lr: 2e-5,
                critic_lr: 1e-4,
                gamma: 0.9,
                gae_lambda: 1.0,
                log_std_init: 0.0,
                entropy_coef: 0.01,
                value_coef: 1.0,
                max_grad_norm: None,
                normalize_obs: false,
                activation: Activation::Relu,
                orthogonal_init: false,
            },
            workers: 0,
            n_steps: 10,
            rmsprop_alpha: 0.99,
            rmsprop_eps: 1e-5,
        }
    }

    /// Our `fast` preset (docs/DECISIONS.md).
    pub fn fast() -> Self {
        Self {
            common: OnPolicyConfig {
                hidden: vec![64, 64],
                actor_lr: 3e-4,
                critic_lr: 1e-3,
                gamma: 0.97,
                gae_lambda: 1.0,
                log_std_init: -0.5,
                entropy_coef: 0.0,
                value_coef: 1.0,
                max_grad_norm: Some(5.0),
                normalize_obs: false,
                activation: Activation::Relu,
                orthogonal_init: false,
            },
            ..Self::paper()
        }
    }

    /// Checks every field (errors name it, e.g. `a3c.n_steps`).
    pub fn validate(&self) -> Result<(), LearnError> {
        self.common.validate("a3c")?;
        if self.n_steps == 0 {
            return Err(LearnError::config("a3c.n_steps", "must be at least 1"));
        }
        if !(self.rmsprop_alpha > 0.0 && self.rmsprop_alpha < 1.0) {
            return Err(LearnError::config(
                "a3c.rmsprop_alpha",
                format!("must lie in (0, 1), got {}", self.rmsprop_alpha),
            ));
        }
        if self.rmsprop_eps.is_nan() || self.rmsprop_eps <= 0.0 {
            return Err(LearnError::config(
                "a3c.rmsprop_eps",
                format!("must be > 0, got {}", self.rmsprop_eps),
            ));
        }
        if self.common.normalize_obs {
            return Err(LearnError::config(
                "a3c.normalize_obs",
                "is not supported by A3C (its workers would need shared running statistics)",
            ));
        }
        Ok(())
    }

    /// The number of workers this machine runs (`workers`, or the cores when 0).
    pub fn resolved_workers(&self) -> usize {
        if self.workers > 0 {
            self.workers
        } else {
            std::thread::available_parallelism().map_or(1, usize::from)
        }
    }

    fn rmsprop(&self, lr: f64) -> RmsPropConfig {
        RmsPropConfig {
            lr,
            alpha: self.rmsprop_alpha,
            eps: self.rmsprop_eps,
        }
    }
}

/// The global networks θ^μ, θ^Q and their shared optimisers.
#[derive(Clone, Debug)]
pub(crate) struct Global {
    actor: Vec<Vec<f32>>,
    critic: Vec<Vec<f32>>,
    actor_opt: RmsProp,
    critic_opt: RmsProp,
    updates: u64,
}

/// An A3C learner: the global networks, and a copy of the global policy for acting.
pub struct A3c {
    cfg: A3cConfig,
    obs_dim: usize,
    act_dim: usize,
    global: Mutex<Global>,
    /// Template networks (shapes and names); `policy` also acts.
    policy: GaussianActor,
    critic: Mlp,
    rng: ChaCha8Rng,
    dev: Devices,
}

impl A3c {
    /// A fresh learner; the global actor, then critic, are initialised from `rng`.
    pub fn new(
        cfg: A3cConfig,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
        dev: Devices,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        let c = &cfg.common;
        let policy = c.actor(obs_dim, act_dim, &mut rng, &dev.plain);
        let critic = c.critic(obs_dim, &mut rng, &dev.plain);
        let actor_host = params_to_host(&policy);
        let critic_host = params_to_host(&critic);
        let global = Global {
            actor_opt: RmsProp::new(cfg.rmsprop(c.actor_lr), actor_host.iter().map(Vec::len)),
            critic_opt: RmsProp::new(cfg.rmsprop(c.critic_lr), critic_host.iter().map(Vec::len)),
            actor: actor_host,
            critic: critic_host,
            updates: 0,
        };
        Ok(Self {
            cfg,
            obs_dim,
            act_dim,
            global: Mutex::new(global),
            policy,
            critic,
            rng,
            dev,
        })
    }

    fn global(&self) -> std::sync::MutexGuard<'_, Global> {
        self.global.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Copies the global policy into the acting copy.
    pub(crate) fn refresh_policy(&mut self) {
        let host = self.global().actor.clone();
        set_params_from_host(&mut self.policy, host, &self.dev.plain);
    }
}

impl Agent for A3c {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn act_dim(&self) -> usize {
        self.act_dim
    }

    fn act(&mut self, obs: &[f32], explore: bool) -> Vec<f32> {
        if explore {
            let x = matrix(obs.to_vec(), 1, self.obs_dim, &self.dev.plain);
            let mean = to_host(self.policy.mean(x));
            let log_std = to_host(self.policy.log_std());
            clip_action(&sample_action(&mean, &log_std, &mut self.rng))
        } else {
            deterministic_action(&self.policy, obs.to_vec(), self.obs_dim)
        }
    }

    fn updates(&self) -> u64 {
        self.global().updates
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        let g = self.global();
        for (name, net, host, opt) in [
            ("actor", self.policy.params(), &g.actor, &g.actor_opt),
            ("critic", self.critic.params(), &g.critic, &g.critic_opt),
        ] {
            let names = if name == "actor" {
                self.policy.param_names()
            } else {
                self.critic.param_names()
            };
            for (((p, tensor), h), v) in names.iter().zip(net).zip(host).zip(&opt.square_avg) {
                let shape = tensor.dims().to_vec();
                t.insert(format!("{name}.{p}"), shape.clone(), h.clone());
                t.insert(format!("{name}.{p}.rmsprop_v"), shape, v.clone());
            }
        }
        serde_json::to_value(A3cState {
            updates: g.updates,
            rmsprop_steps: [g.actor_opt.steps, g.critic_opt.steps],
            rng: crate::common::rng_to_json(&self.rng),
        })
        .expect("the A3C state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: A3cState = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("a3c state: {e}")))?;
        // Every tensor with the shape of the settings' networks.
        let mut take = |name: &str, net: &dyn Params, suffix: &str| {
            net.param_names()
                .iter()
                .zip(net.params())
                .map(|(p, tensor)| t.take_shaped(&format!("{name}.{p}{suffix}"), &tensor.dims()))
                .collect::<Result<Vec<_>, _>>()
        };
        let actor = take("actor", &self.policy, "")?;
        let actor_v = take("actor", &self.policy, ".rmsprop_v")?;
        let critic = take("critic", &self.critic, "")?;
        let critic_v = take("critic", &self.critic, ".rmsprop_v")?;
        {
            let mut g = self.global();
            g.actor = actor;
            g.critic = critic;
            g.actor_opt.square_avg = actor_v;
            g.actor_opt.steps = s.rmsprop_steps[0];
            g.critic_opt.square_avg = critic_v;
            g.critic_opt.steps = s.rmsprop_steps[1];
            g.updates = s.updates;
        }
        self.rng = crate::common::rng_from_json(&s.rng)?;
        self.refresh_policy();
        Ok(())
    }
}

/// What an A3C checkpoint's `state.json` holds for the learner (tensors aside).
#[derive(serde::Serialize, serde::Deserialize)]
struct A3cState {
    updates: u64,
    /// The actor's, then the critic's RMSProp steps.
    rmsprop_steps: [u64; 2],
    rng: serde_json::Value,
}

/// A worker's local networks `θ_i`.
pub(crate) struct Local<'a> {
    global: &'a Mutex<Global>,
    cfg: &'a A3cConfig,
    seed: u64,
    obs_dim: usize,
    act_dim: usize,
    dev: Devices,
    actor: GaussianActor,
    critic: Mlp,
}

/// One rollout segment of up to `n_steps` steps (step 2).
struct Segment {
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f64>,
}

impl<'a> Local<'a> {
    /// A worker's networks for the learner `a3c` of the run seeded `seed`.
    pub(crate) fn new(a3c: &'a A3c, seed: u64) -> Self {
        let c = &a3c.cfg.common;
        let dev = Devices::flex();
        let mut scratch = ChaCha8Rng::seed_from_u64(0);
        let actor = c.actor(a3c.obs_dim, a3c.act_dim, &mut scratch, &dev.grad);
        let critic = c.critic(a3c.obs_dim, &mut scratch, &dev.grad);
        Self {
            global: &a3c.global,
            cfg: &a3c.cfg,
            seed,
            obs_dim: a3c.obs_dim,
            act_dim: a3c.act_dim,
            dev,
            actor,
            critic,
        }
    }

    fn global(&self) -> std::sync::MutexGuard<'_, Global> {
        self.global.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Step 1, sync: the global parameters into the local networks.
    fn sync(&mut self) {
        let (actor, critic) = {
            let g = self.global();
            (g.actor.clone(), g.critic.clone())
        };
        set_params_from_host(&mut self.actor, actor, &self.dev.grad);
        set_params_from_host(&mut self.critic, critic, &self.dev.grad);
    }

    /// Plays training episode `e`, learning from every segment of it (steps 1–6).
    pub(crate) fn episode<E: Environment>(
        &mut self,
        env: &mut E,
        e: u64,
    ) -> Result<Finished<()>, LearnError> {
        self.sync();
        env.reset(derive_seed(self.seed, e))?;
        let mut rng = episode_rng(self.seed, e);
        let mut seg = Segment {
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
        };
        let (mut sum, mut rounds) = (UpdateStats::default(), 0u64);
        loop {
            // 2. rollout
            let o = env.observation().to_vec();
            let pol = self.actor.frozen();
            let mean = to_host(pol.mean(matrix(o.clone(), 1, self.obs_dim, &self.dev.plain)));
            let raw = sample_action(&mean, &to_host(pol.log_std()), &mut rng);
            let step = env.step(&clip_action(&raw))?;
            seg.obs.extend_from_slice(&o);
            seg.actions.extend_from_slice(&raw);
            seg.rewards.push(step.reward);
            if seg.rewards.len() < self.cfg.n_steps && !step.done() {
                continue;
            }
            let (actor_loss, critic_loss) =
                self.learn(&mut seg, step.terminated, env.observation());
            sum.actor_loss += actor_loss;
            sum.critic_loss += critic_loss;
            rounds += 1;
            if step.done() {
                let k = rounds as f64;
                let report = episode_report(&step)?;
                return Ok(Finished {
                    episode: e,
                    report,
                    steps: u64::from(report.steps),
                    updates: self.global().updates,
                    stats: UpdateStats {
                        critic_loss: sum.critic_loss / k,
                        actor_loss: sum.actor_loss / k,
                        alpha: 0.0,
                    },
                    payload: (),
                });
            }
        }
    }

    /// Steps 3–6 on the segment just played (emptied): returns, both gradients, the global
    /// update and the sync back. `terminated`: the segment ends in a win; `last_obs`: the
    /// observation after it. Returns the actor's and the critic's loss.
    fn learn(&mut self, seg: &mut Segment, terminated: bool, last_obs: &[f32]) -> (f64, f64) {
        let (c, od, ad, dev) = (&self.cfg.common, self.obs_dim, self.act_dim, &self.dev);
        // 3. returns: bootstrap from V(S_{t+n}) unless the episode was won.
        let n = seg.rewards.len();
        let boot = if terminated {
            0.0
        } else {
            let x = matrix(last_obs.to_vec(), 1, od, &dev.plain);
            to_host(self.critic.frozen().forward(x))[0] as f64
        };
        let x = matrix(std::mem::take(&mut seg.obs), n, od, &dev.grad);
        let v = self.critic.forward(x.clone());
        let values: Vec<f64> = to_host(v.clone().inner())
            .into_iter()
            .map(f64::from)
            .collect();
        let mut next_values: Vec<f64> = values[1..].to_vec();
        next_values.push(boot);
        let mut ends_won = vec![false; n];
        ends_won[n - 1] = terminated;
        let mut end = vec![false; n];
        end[n - 1] = true;
        let (adv, ret) = gae(
            &seg.rewards,
            &values,
            &next_values,
            &ends_won,
            &end,
            c.gamma,
            c.gae_lambda,
        );
        seg.rewards.clear();
        let f32s = |v: &[f64]| v.iter().map(|&a| a as f32).collect::<Vec<_>>();
        // 4. actor gradient, Eq. 20 (ascent on log π · Â, plus the entropy bonus).
        let a = matrix(std::mem::take(&mut seg.actions), n, ad, &dev.grad);
        let logp = gaussian_log_prob(self.actor.mean(x), self.actor.log_std(), a);
        let adv_t = matrix(f32s(&adv), n, 1, &dev.grad);
        let entropy = gaussian_entropy(self.actor.log_std()).mean();
        let actor_loss = (logp * adv_t).mean().neg() - entropy.mul_scalar(c.entropy_coef);
        // 5. critic gradient, Eq. 21.
        let r = matrix(f32s(&ret), n, 1, &dev.grad);
        let critic_loss = (v - r).square().mean().mul_scalar(c.value_coef);
        let losses = (
            actor_loss.clone().into_scalar::<f32>() as f64,
            critic_loss.clone().into_scalar::<f32>() as f64,
        );
        let host_grads = |net: &dyn Params, g: &burn::tensor::Gradients| -> Vec<Vec<f32>> {
            grads_of_dyn(net, g).into_iter().map(to_host).collect()
        };
        let mut ga = host_grads(&self.actor, &actor_loss.backward());
        let mut gc = host_grads(&self.critic, &critic_loss.backward());
        if let Some(max) = c.max_grad_norm {
            clip_host_grad_norm(&mut ga, max);
            clip_host_grad_norm(&mut gc, max);
        }
        self.global_update(&ga, &gc);
        losses
    }

    /// Step 6: under one lock, shared RMSProp steps the global networks with the local
    /// gradients, and the result is copied back into the local networks.
    fn global_update(&mut self, ga: &[Vec<f32>], gc: &[Vec<f32>]) {
        let (actor, critic) = {
            let mut g = self.global();
            let Global {
                actor: ref mut pa,
                critic: ref mut pc,
                ref mut actor_opt,
                ref mut critic_opt,
                ref mut updates,
            } = *g;
            actor_opt.step(pa, ga);
            critic_opt.step(pc, gc);
            *updates += 1;
            (pa.clone(), pc.clone())
        };
        set_params_from_host(&mut self.actor, actor, &self.dev.grad);
        set_params_from_host(&mut self.critic, critic, &self.dev.grad);
    }
}

/// [`grads_of`] through a `dyn Params`.
fn grads_of_dyn(net: &dyn Params, grads: &burn::tensor::Gradients) -> Vec<burn::tensor::Tensor<2>> {
    struct View<'a>(&'a dyn Params);
    impl Params for View<'_> {
        fn params(&self) -> &[burn::tensor::Tensor<2>] {
            self.0.params()
        }
        fn set_params(&mut self, _: Vec<burn::tensor::Tensor<2>>) {
            unreachable!("read-only view")
        }
        fn param_names(&self) -> Vec<String> {
            self.0.param_names()
        }
    }
    grads_of(&View(net), grads)
}

mod train;
pub use train::A3cRun;
