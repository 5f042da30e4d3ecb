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
//!
//! The networks are host MLPs ([`explorer_nn::host`]) with their backward passes written out, the
//! actor's gradient through the critic's input (`∂Q/∂A`) included; a test checks both
//! losses' gradients against central differences ([`explorer_nn::gradcheck`]).

use crate::LearnError;
use crate::common::network_macs;
use crate::common::noise::{Noise, NoiseConfig};
use crate::common::replay::{Batch, ReplayMemory, td_target};
use crate::common::{
    Agent, ObsNorm, OffPolicyAgent, OffPolicyConfig, UpdateStats, check_obs_norm, rng_from_json,
    rng_to_json, uniform_action,
};
use explorer_nn::host::{HostAdam, HostMlp, Tape, load_with_adam, save_with_adam, tanh};
use explorer_nn::init::{Activation, Init};
use explorer_nn::optim::{AdamConfig, clip_host_grad_norm};
use explorer_nn::tensors::TensorMap;
use rand_chacha::ChaCha8Rng;

/// DDPG settings.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct DdpgConfig {
    /// The shared off-policy settings.
    #[serde(flatten)]
    pub common: OffPolicyConfig,
    /// Exploration noise 𝒩 (default: Gaussian σ = 0.1).
    pub noise: NoiseConfig,
    /// Update the actor and the targets every this many critic updates (1 = original DDPG).
    #[schemars(range(min = 1))]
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

    /// Matrix-multiply FLOPs of one gradient update: the actor's forward and backward
    /// passes twice, the critic's five times and its input gradient once, per transition of
    /// the batch.
    pub fn update_flops(&self, obs_dim: usize, act_dim: usize) -> f64 {
        let c = &self.common;
        let b = c.batch_size as f64;
        let (mc, gc) = c.critic_macs(obs_dim, act_dim);
        let ma = network_macs(&c.layers(obs_dim, act_dim));
        2.0 * b * (4.0 * ma + 5.0 * mc + gc)
    }
}

crate::training::offpolicy::off_policy_learner!(DdpgConfig, Ddpg);

/// A DDPG learner.
pub struct Ddpg {
    cfg: DdpgConfig,
    obs_dim: usize,
    act_dim: usize,
    rng: ChaCha8Rng,
    actor: HostMlp,
    critic: HostMlp,
    target_actor: HostMlp,
    target_critic: HostMlp,
    actor_opt: HostAdam,
    critic_opt: HostAdam,
    noise: Noise,
    updates: u64,
    norm: Option<ObsNorm>,
    /// Scratch of the forward and backward passes, reused by every update.
    scratch: Scratch,
}

/// Buffers an update reuses (DDPG's and TD3's).
#[derive(Default)]
pub(crate) struct Scratch {
    pub(crate) actor: Tape,
    pub(crate) critic: Tape,
    pub(crate) target: Tape,
    pub(crate) input: Vec<f32>,
    pub(crate) actor_grads: Vec<Vec<f32>>,
    pub(crate) critic_grads: Vec<Vec<f32>>,
}

/// `[rows, a]` and `[rows, b]` side by side as `[rows, a + b]` (the critic's input `[S, A]`).
pub(crate) fn concat_rows(x: &[f32], a: usize, y: &[f32], b: usize, out: &mut Vec<f32>) {
    out.clear();
    for (xr, yr) in x.chunks_exact(a).zip(y.chunks_exact(b)) {
        out.extend_from_slice(xr);
        out.extend_from_slice(yr);
    }
}

/// The mean of the critic's estimates `q` (the `q_mean` diagnostic), in `f64`.
pub(crate) fn mean_q(q: &[f32]) -> f64 {
    q.iter().map(|&v| f64::from(v)).sum::<f64>() / q.len().max(1) as f64
}

/// Eq. 16's regression of the critic's `q` on the targets `y` with the memory's importance
/// weights `w` (all 1 without prioritised replay): the loss `mean w (q − y)²`, the TD errors
/// `q − y`, and `∂loss/∂q = 2 w (q − y) / n`.
pub(crate) fn weighted_td(q: &[f32], y: &[f32], w: &[f32]) -> (f32, Vec<f32>, Vec<f32>) {
    let n = q.len() as f32;
    let td: Vec<f32> = q.iter().zip(y).map(|(q, y)| q - y).collect();
    let loss = td.iter().zip(w).map(|(d, w)| d * d * w).sum::<f32>() / n;
    let dq = td.iter().zip(w).map(|(d, w)| 2.0 * d * w / n).collect();
    (loss, td, dq)
}

/// Soft update, Eq. 14: `θ' ← σ θ + (1 − σ) θ'`.
pub(crate) fn soft_update_host(online: &HostMlp, target: &mut HostMlp, sigma: f64) {
    for (t, o) in target.params_mut().iter_mut().zip(online.params()) {
        explorer_nn::host::soft_update(t, o, sigma);
    }
}

/// One Adam step of `net` along `grads`, clipped to a global norm of `max_grad_norm` first.
pub(crate) fn adam_step(
    opt: &mut HostAdam,
    net: &mut HostMlp,
    grads: &mut [Vec<f32>],
    max_grad_norm: Option<f64>,
) {
    if let Some(max) = max_grad_norm {
        clip_host_grad_norm(grads, max);
    }
    let mut params: Vec<&mut [f32]> = net.params_mut().iter_mut().map(|p| &mut p[..]).collect();
    opt.step(&mut params, grads);
}

impl Ddpg {
    /// A fresh learner; networks are initialised from `rng`, which then drives noise and
    /// sampling.
    pub fn new(
        cfg: DdpgConfig,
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
        let critic = net(c.layers(obs_dim + act_dim, 1), &mut rng);
        Ok(Self {
            target_actor: actor.clone(),
            target_critic: critic.clone(),
            actor_opt: HostAdam::new(AdamConfig::with_lr(c.actor_lr), actor.params()),
            critic_opt: HostAdam::new(AdamConfig::with_lr(c.critic_lr), critic.params()),
            noise: Noise::new(cfg.noise, act_dim),
            actor,
            critic,
            cfg,
            obs_dim,
            act_dim,
            rng,
            updates: 0,
            norm,
            scratch: Scratch::default(),
        })
    }

    /// Step 1, Eq. 16: one critic step on `b`; returns the loss and the TD errors.
    fn critic_step(&mut self, b: &Batch) -> (f64, Vec<f32>, f64) {
        let out = self.critic_grads(b);
        let sc = &mut self.scratch;
        let max = self.cfg.common.max_grad_norm;
        adam_step(
            &mut self.critic_opt,
            &mut self.critic,
            &mut sc.critic_grads,
            max,
        );
        out
    }

    /// Eq. 16's loss on `b`, its gradient left in `scratch.critic_grads`; returns the loss,
    /// the TD errors `Q(S, A) − y` and the mean `Q(S, A)`.
    fn critic_grads(&mut self, b: &Batch) -> (f64, Vec<f32>, f64) {
        let (c, n, od, ad) = (&self.cfg.common, b.size, self.obs_dim, self.act_dim);
        let sc = &mut self.scratch;
        // y = R + γ(1 − terminated) Q'(S', μ'(S')).
        let next_a: Vec<f32> = self
            .target_actor
            .forward(&b.next_obs, n, &mut sc.target)
            .iter()
            .map(|&v| tanh(v))
            .collect();
        concat_rows(&b.next_obs, od, &next_a, ad, &mut sc.input);
        let q_next = self
            .target_critic
            .forward(&sc.input, n, &mut sc.target)
            .to_vec();
        let y = td_target(&b.rewards, &b.terminated, &q_next, c.gamma);
        concat_rows(&b.obs, od, &b.actions, ad, &mut sc.input);
        let q = self.critic.forward(&sc.input, n, &mut sc.critic);
        let q_mean = mean_q(q);
        let (loss, td, dq) = weighted_td(q, &y, &b.weights);
        if sc.critic_grads.is_empty() {
            sc.critic_grads = self.critic.zero_grads();
        }
        self.critic
            .backward(&mut sc.critic, &dq, &mut sc.critic_grads);
        (f64::from(loss), td, q_mean)
    }

    /// Step 2, Eq. 17: one actor step on `b`'s observations; returns the loss.
    fn actor_step(&mut self, b: &Batch) -> f64 {
        let loss = self.actor_grads(b);
        let sc = &mut self.scratch;
        let max = self.cfg.common.max_grad_norm;
        adam_step(
            &mut self.actor_opt,
            &mut self.actor,
            &mut sc.actor_grads,
            max,
        );
        loss
    }

    /// Eq. 17's loss on `b`'s observations, its gradient left in `scratch.actor_grads`
    /// ([`actor_gradient_through`]).
    fn actor_grads(&mut self, b: &Batch) -> f64 {
        let sc = &mut self.scratch;
        actor_gradient_through(
            &self.actor,
            &self.critic,
            &b.obs,
            (b.size, self.obs_dim, self.act_dim),
            sc,
        )
    }
}

/// Eq. 17's loss `−mean Q(S, μ(S))` on the `[n, od]` observations `obs` with the critic
/// frozen, and its gradient with respect to the tanh actor's parameters (reaching it through
/// `∂Q/∂A`), left in `sc.actor_grads` (DDPG's critic, TD3's first critic).
pub(crate) fn actor_gradient_through(
    actor: &HostMlp,
    critic: &HostMlp,
    obs: &[f32],
    (n, od, ad): (usize, usize, usize),
    sc: &mut Scratch,
) -> f64 {
    let a: Vec<f32> = actor
        .forward(obs, n, &mut sc.actor)
        .iter()
        .map(|&v| tanh(v))
        .collect();
    concat_rows(obs, od, &a, ad, &mut sc.input);
    let q = critic.forward(&sc.input, n, &mut sc.critic);
    let loss = -q.iter().sum::<f32>() / n as f32;
    let dq = vec![-1.0 / n as f32; n];
    // ∂L/∂A (the critic frozen: no parameter gradient, no observation columns), then
    // through the tanh head: ∂A/∂raw = 1 − A².
    let da = critic.input_gradient(&mut sc.critic, &dq, od..od + ad);
    let d_raw: Vec<f32> = da.iter().zip(&a).map(|(g, a)| g * (1.0 - a * a)).collect();
    if sc.actor_grads.is_empty() {
        sc.actor_grads = actor.zero_grads();
    }
    actor.backward(&mut sc.actor, &d_raw, &mut sc.actor_grads);
    f64::from(loss)
}

/// The deterministic tanh policy's action `μ(obs)` (`obs` normalised by `norm` first), plus
/// `noise` when exploring (DDPG, TD3).
pub(crate) fn tanh_policy_action(
    actor: &HostMlp,
    norm: Option<&ObsNorm>,
    obs: &[f32],
    tape: &mut Tape,
    noise: Option<(&mut Noise, &mut ChaCha8Rng)>,
) -> Vec<f32> {
    let mut obs = obs.to_vec();
    if let Some(n) = norm {
        n.apply(&mut obs);
    }
    let mut a: Vec<f32> = actor
        .forward(&obs, 1, tape)
        .iter()
        .map(|&v| tanh(v))
        .collect();
    if let Some((noise, rng)) = noise {
        noise.perturb(&mut a, rng);
    }
    a
}

impl Agent for Ddpg {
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
        save_with_adam(t, "critic", &self.critic, &self.critic_opt);
        self.target_actor.save(t, "target_actor");
        self.target_critic.save(t, "target_critic");
        serde_json::to_value(DdpgState {
            rng: rng_to_json(&self.rng),
            updates: self.updates,
            obs_norm: self.norm.clone(),
            adam_steps: [self.actor_opt.t, self.critic_opt.t],
        })
        .expect("the DDPG state serialises")
    }

    fn load(&mut self, t: &mut TensorMap, state: &serde_json::Value) -> Result<(), LearnError> {
        let s: DdpgState = serde_json::from_value(state.clone())
            .map_err(|e| LearnError::Checkpoint(format!("ddpg state: {e}")))?;
        check_obs_norm("ddpg", s.obs_norm.as_ref(), self.norm.as_ref())?;
        let c = &self.cfg.common;
        let [actor_steps, critic_steps] = s.adam_steps;
        self.actor_opt = load_with_adam(t, "actor", &mut self.actor, c.actor_lr, actor_steps)?;
        self.critic_opt = load_with_adam(t, "critic", &mut self.critic, c.critic_lr, critic_steps)?;
        self.target_actor.load(t, "target_actor")?;
        self.target_critic.load(t, "target_critic")?;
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
        uniform_action(self.act_dim, &mut self.rng)
    }

    fn update(&mut self, memory: &mut ReplayMemory) -> UpdateStats {
        let c = &self.cfg.common;
        let mut b = memory.sample(c.batch_size, &mut self.rng);
        if let Some(norm) = &self.norm {
            norm.apply(&mut b.obs);
            norm.apply(&mut b.next_obs);
        }
        let (critic_loss, td, q_mean) = self.critic_step(&b);
        if memory.is_prioritized() {
            memory.update_priorities(&b.indices, &td);
        }
        self.updates += 1;
        let mut actor_loss = 0.0;
        if self.updates.is_multiple_of(self.cfg.policy_delay as u64) {
            actor_loss = self.actor_step(&b);
            // 3. soft update, Eq. 14.
            let sigma = self.cfg.common.sigma;
            soft_update_host(&self.actor, &mut self.target_actor, sigma);
            soft_update_host(&self.critic, &mut self.target_critic, sigma);
        }
        UpdateStats {
            critic_loss,
            actor_loss,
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
            weights: v(n, 1.0).into_iter().map(|w| 0.5 + w.abs()).collect(),
        }
    }

    /// The written-out gradients of Eqs. 16 and 17 equal central differences of the same
    /// losses written out in `f64` (to 10⁻⁴).
    #[test]
    fn host_gradients_match_central_differences() {
        let (od, ad, n) = (5, 2, 16);
        let mut cfg = DdpgConfig::fast();
        cfg.common.hidden = vec![8, 6];
        let mut ddpg = Ddpg::new(cfg, od, ad, ChaCha8Rng::seed_from_u64(3)).unwrap();
        // Targets that differ from the online networks.
        soft_update_host(&ddpg.actor.clone(), &mut ddpg.target_actor, 1.0);
        for p in ddpg.target_critic.params_mut() {
            p.iter_mut().for_each(|v| *v *= 0.9);
        }
        let b = batch(n, od, ad, &mut ChaCha8Rng::seed_from_u64(4));
        let net = |m: &HostMlp, p: &[Vec<f64>], x: &[f64]| mlp_forward(m, p, x, n);
        let (obs, next_obs) = (widen1(&b.obs), widen1(&b.next_obs));
        // Eq. 16: y = R + γ(1 − terminated) Q'(S', tanh μ'(S')), a constant of the loss.
        let next_a: Vec<f64> = net(
            &ddpg.target_actor,
            &widen(ddpg.target_actor.params()),
            &next_obs,
        )
        .iter()
        .map(|v| v.tanh())
        .collect();
        let q_next = net(
            &ddpg.target_critic,
            &widen(ddpg.target_critic.params()),
            &concat(&next_obs, od, &next_a, ad),
        );
        let gamma = ddpg.cfg.common.gamma;
        let y: Vec<f64> = (0..n)
            .map(|i| {
                f64::from(b.rewards[i]) + gamma * (1.0 - f64::from(b.terminated[i])) * q_next[i]
            })
            .collect();
        let sa = concat(&obs, od, &widen1(&b.actions), ad);
        let critic_loss = |p: &[Vec<f64>]| {
            let q = net(&ddpg.critic, p, &sa);
            (0..n)
                .map(|i| f64::from(b.weights[i]) * (q[i] - y[i]).powi(2))
                .sum::<f64>()
                / n as f64
        };
        let want = critic_loss(&widen(ddpg.critic.params()));
        let fd = central_differences(&widen(ddpg.critic.params()), 1e-6, critic_loss);
        let (loss, _, _) = ddpg.critic_grads(&b);
        assert!(
            (loss - want).abs() < 1e-4 * (1.0 + want.abs()),
            "{loss} vs {want}"
        );
        assert_gradients_close(&ddpg.scratch.critic_grads, &fd, 1e-4, "critic");

        // Eq. 17: −mean Q(S, tanh μ(S)), the critic frozen.
        let critic = widen(ddpg.critic.params());
        let actor_loss = |p: &[Vec<f64>]| {
            let a: Vec<f64> = net(&ddpg.actor, p, &obs).iter().map(|v| v.tanh()).collect();
            -net(&ddpg.critic, &critic, &concat(&obs, od, &a, ad))
                .iter()
                .sum::<f64>()
                / n as f64
        };
        let want = actor_loss(&widen(ddpg.actor.params()));
        let fd = central_differences(&widen(ddpg.actor.params()), 1e-6, actor_loss);
        let loss = ddpg.actor_grads(&b);
        assert!(
            (loss - want).abs() < 1e-4 * (1.0 + want.abs()),
            "{loss} vs {want}"
        );
        assert_gradients_close(&ddpg.scratch.actor_grads, &fd, 1e-4, "actor");
    }
}
