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
//! The networks are host MLPs ([`explorer_nn::host`]) with the gradients of Eqs. 20–21 written
//! out; a test checks them against central differences ([`explorer_nn::gradcheck`]).
//!
//! Reproducibility: with one worker a run is deterministic and a resumed run equals an
//! uninterrupted one. With W > 1, which episode a worker plays and the order in which
//! updates reach the global networks depend on thread timing, so runs differ; each update
//! is still applied atomically (no Hogwild races), every training episode `e` is still the
//! game seeded `derive_seed(seed, e)`, rows are still written in episode order, and
//! checkpoints are consistent (they are taken when no episode is in flight).

use crate::LearnError;
use crate::adapters::env::Environment;
use crate::common::actors::Actors;
use crate::common::onpolicy::{OnPolicyConfig, Trajectory, clip_action, gae, sample_action};
use crate::common::rollout::RolloutBuffer;
use crate::common::{Agent, UpdateStats};
use crate::preset::Preset;
use crate::registry::{LearnerConfig, MakeEnv};
use crate::training::run_folder::EpisodeRow;
use crate::training::trainer::Finished;
use crate::training::trainer::{TrainOptions, TrainSummary};
use explorer_nn::dist::{gaussian_log_density, gaussian_log_density_grad};
use explorer_nn::host::{HostMlp, Tape};
use explorer_nn::init::Activation;
use explorer_nn::optim::{RmsProp, RmsPropConfig, clip_host_grad_norm};
use explorer_nn::tensors::TensorMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Mutex;

/// A3C settings. Field docs give the `paper` preset's value (Table 2) where it states one.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct A3cConfig {
    /// The shared on-policy settings.
    #[serde(flatten)]
    pub common: OnPolicyConfig,
    /// Worker threads W; 0 means the number of cores available.
    pub workers: usize,
    /// Steps between global updates, n (Table 2's "global update steps": 10).
    #[schemars(range(min = 1))]
    pub n_steps: usize,
    /// RMSProp decay α (Table 2 says RMSProp; α = 0.99 as Mnih et al. and PyTorch).
    #[schemars(extend("exclusiveMinimum" = 0.0, "exclusiveMaximum" = 1.0))]
    pub rmsprop_alpha: f64,
    /// RMSProp ε (10⁻⁵, as Stable-Baselines3's A2C).
    #[schemars(extend("exclusiveMinimum" = 0.0))]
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

    /// The `standard` preset (what `--recipe paper` trains): `fast` with 20-step updates
    /// (SB3's A2C updates on 8 environments × 5 steps = 40 samples). Measured under the
    /// paper's protocol (level 0, 7,500 episodes, one worker, 1,000 validation games): with
    /// `fast`'s 10 steps the frozen policy swings from update to update and the one kept at
    /// the end wins 3.9 % (seeds 11–13) while the last 750 training episodes win 22.6 %;
    /// with 20 steps the frozen policy wins 22.8 % (seeds 11–16) against 24.5 % in training
    /// (docs/RESULTS.md).
    pub fn standard() -> Self {
        Self {
            n_steps: 20,
            ..Self::fast()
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
            momentum: 0.0,
        }
    }
}

impl LearnerConfig for A3cConfig {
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
        &mut self.common.hidden
    }

    fn on_policy_mut(&mut self) -> Option<&mut OnPolicyConfig> {
        Some(&mut self.common)
    }

    fn agent(
        &self,
        obs_dim: usize,
        act_dim: usize,
        rng: ChaCha8Rng,
    ) -> Result<Box<dyn Agent>, LearnError> {
        Ok(Box::new(A3c::new(self.clone(), obs_dim, act_dim, rng)?))
    }

    fn train<E: Environment + Send>(
        &self,
        make_env: MakeEnv<'_, E>,
        opts: &TrainOptions,
        on_episode: &mut dyn FnMut(&EpisodeRow),
    ) -> Result<TrainSummary, LearnError> {
        let mut family = A3cRun::new(make_env, self, opts.seed)?;
        crate::training::trainer::train(&mut family, opts, on_episode)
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
    /// The acting copy of the global policy: its mean network and `log σ`.
    policy: HostMlp,
    log_std: Vec<f32>,
    /// The critic's layer sizes (the shapes of its tensors).
    critic_sizes: Vec<usize>,
    rng: ChaCha8Rng,
}

/// The policy's and the critic's host networks for `cfg`, drawn from `rng` (the policy
/// first, then the critic).
fn networks(
    c: &OnPolicyConfig,
    obs_dim: usize,
    act_dim: usize,
    rng: &mut ChaCha8Rng,
) -> (HostMlp, Vec<f32>, HostMlp) {
    let mean = HostMlp::new(&c.layers(obs_dim, act_dim), c.activation, c.init(0.01), rng);
    let critic = HostMlp::new(&c.layers(obs_dim, 1), c.activation, c.init(1.0), rng);
    (mean, vec![c.log_std_init as f32; act_dim], critic)
}

impl A3c {
    /// A fresh learner; the global actor, then critic, are initialised from `rng`.
    pub fn new(
        cfg: A3cConfig,
        obs_dim: usize,
        act_dim: usize,
        mut rng: ChaCha8Rng,
    ) -> Result<Self, LearnError> {
        cfg.validate()?;
        let c = &cfg.common;
        let (policy, log_std, critic) = networks(c, obs_dim, act_dim, &mut rng);
        let mut actor_host = policy.params().to_vec();
        actor_host.push(log_std.clone());
        let critic_host = critic.params().to_vec();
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
            critic_sizes: critic.sizes().to_vec(),
            policy,
            log_std,
            rng,
        })
    }

    fn global(&self) -> std::sync::MutexGuard<'_, Global> {
        self.global.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Copies the global policy into the acting copy.
    pub(crate) fn refresh_policy(&mut self) {
        let mut host = self.global().actor.clone();
        self.log_std = host.pop().expect("the policy's parameters end with log σ");
        self.policy.set_params(host);
    }

    /// The actor's tensor names and shapes: the mean network's, then `log_std` `[1, act]`.
    fn actor_layout(&self) -> (Vec<String>, Vec<[usize; 2]>) {
        let mut names = self.policy.param_names();
        names.push("log_std".into());
        let mut shapes = HostMlp::shapes_of(self.policy.sizes());
        shapes.push([1, self.act_dim]);
        (names, shapes)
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
        let mean = self.policy.predict(obs, 1);
        if explore {
            clip_action(&sample_action(&mean, &self.log_std, &mut self.rng))
        } else {
            clip_action(&mean)
        }
    }

    fn updates(&self) -> u64 {
        self.global().updates
    }

    fn save(&self, t: &mut TensorMap) -> serde_json::Value {
        let (actor_names, actor_shapes) = self.actor_layout();
        let critic_names = HostMlp::names_of(&self.critic_sizes);
        let critic_shapes = HostMlp::shapes_of(&self.critic_sizes);
        let g = self.global();
        for (name, names, shapes, host, opt) in [
            ("actor", &actor_names, &actor_shapes, &g.actor, &g.actor_opt),
            (
                "critic",
                &critic_names,
                &critic_shapes,
                &g.critic,
                &g.critic_opt,
            ),
        ] {
            for (((p, [r, c]), h), v) in names.iter().zip(shapes).zip(host).zip(&opt.square_avg) {
                t.insert(format!("{name}.{p}"), vec![*r, *c], h.clone());
                t.insert(format!("{name}.{p}.rmsprop_v"), vec![*r, *c], v.clone());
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
        let (actor_names, actor_shapes) = self.actor_layout();
        let critic_shapes = HostMlp::shapes_of(&self.critic_sizes);
        let critic_names = HostMlp::names_of(&self.critic_sizes);
        // Every tensor with the shape of the settings' networks.
        let mut take = |name: &str, names: &[String], shapes: &[[usize; 2]], suffix: &str| {
            names
                .iter()
                .zip(shapes)
                .map(|(p, shape)| t.take_shaped(&format!("{name}.{p}{suffix}"), shape))
                .collect::<Result<Vec<_>, _>>()
        };
        let actor = take("actor", &actor_names, &actor_shapes, "")?;
        let actor_v = take("actor", &actor_names, &actor_shapes, ".rmsprop_v")?;
        let critic = take("critic", &critic_names, &critic_shapes, "")?;
        let critic_v = take("critic", &critic_names, &critic_shapes, ".rmsprop_v")?;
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

/// A worker's local networks `θ_i` (host MLPs with written-out backward passes; a test
/// checks Eqs. 20–21's gradients against central differences).
pub(crate) struct Local<'a> {
    global: &'a Mutex<Global>,
    cfg: &'a A3cConfig,
    seed: u64,
    act_dim: usize,
    mean: HostMlp,
    log_std: Vec<f32>,
    critic: HostMlp,
    actor_tape: Tape,
    critic_tape: Tape,
}

impl<'a> Local<'a> {
    /// A worker's networks for the learner `a3c` of the run seeded `seed` (their values
    /// come from the global networks at every sync).
    pub(crate) fn new(a3c: &'a A3c, seed: u64) -> Self {
        let mut scratch = ChaCha8Rng::seed_from_u64(0);
        let (mean, log_std, critic) =
            networks(&a3c.cfg.common, a3c.obs_dim, a3c.act_dim, &mut scratch);
        Self {
            global: &a3c.global,
            cfg: &a3c.cfg,
            seed,
            act_dim: a3c.act_dim,
            mean,
            log_std,
            critic,
            actor_tape: Tape::default(),
            critic_tape: Tape::default(),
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
        self.set(actor, critic);
    }

    /// The entropy of the worker's Gaussian policy, nats.
    fn entropy(&self) -> f64 {
        let log_std: Vec<f64> = self.log_std.iter().map(|&s| f64::from(s)).collect();
        explorer_nn::dist::diagonal_gaussian_entropy(&log_std)
    }

    fn set(&mut self, mut actor: Vec<Vec<f32>>, critic: Vec<Vec<f32>>) {
        self.log_std = actor.pop().expect("the policy's parameters end with log σ");
        self.mean.set_params(actor);
        self.critic.set_params(critic);
    }

    /// Plays training episode `e` in the worker's one slot, learning from every segment of
    /// it (steps 1–6): a segment closes after `n_steps` steps or at the episode's end.
    pub(crate) fn episode<E: Environment>(
        &mut self,
        actors: &mut Actors<E>,
        e: u64,
    ) -> Result<Finished<()>, LearnError> {
        self.sync();
        let mut buffer = RolloutBuffer::new(1);
        actors.start(0, self.seed, e, &mut buffer)?;
        let (mut sum, mut rounds) = (UpdateStats::default(), 0u64);
        loop {
            // 2. rollout
            let (mean, log_std, tape) = (&mut self.mean, &self.log_std, &mut self.actor_tape);
            let ended = actors
                .step(
                    |x, n| (mean.forward(x, n, tape).to_vec(), log_std.clone()),
                    &mut buffer,
                    None,
                )?
                .pop();
            if ended.is_none() && buffer.open_len(0) < self.cfg.n_steps {
                continue;
            }
            if ended.is_none() {
                actors.cut(&mut buffer);
            }
            let segment = buffer.take().pop().expect("a segment closed");
            let (actor_loss, critic_loss) = self.learn(&segment);
            sum.actor_loss += actor_loss;
            sum.critic_loss += critic_loss;
            rounds += 1;
            if let Some(end) = ended {
                let k = rounds as f64;
                return Ok(Finished {
                    episode: e,
                    report: end.report,
                    steps: end.steps,
                    updates: self.global().updates,
                    stats: UpdateStats {
                        critic_loss: sum.critic_loss / k,
                        actor_loss: sum.actor_loss / k,
                        entropy: self.entropy(),
                        ..UpdateStats::default()
                    },
                    payload: (),
                });
            }
        }
    }

    /// Steps 3–6 on the segment just played: returns, both gradients, the global update and
    /// the sync back. The segment bootstraps from its final observation unless it ends in a
    /// win. Returns the actor's and the critic's loss.
    fn learn(&mut self, seg: &Trajectory) -> (f64, f64) {
        let c = &self.cfg.common;
        let n = seg.len();
        // 3. returns: bootstrap from V(S_{t+n}) unless the episode was won.
        let boot = if seg.terminated {
            0.0
        } else {
            f64::from(self.critic.predict(&seg.final_obs, 1)[0])
        };
        let v = self
            .critic
            .forward(&seg.obs, n, &mut self.critic_tape)
            .to_vec();
        let values: Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
        let mut next_values: Vec<f64> = values[1..].to_vec();
        next_values.push(boot);
        let mut ends_won = vec![false; n];
        ends_won[n - 1] = seg.terminated;
        let mut end = vec![false; n];
        end[n - 1] = true;
        let rewards: Vec<f64> = seg.rewards.iter().map(|&r| f64::from(r)).collect();
        let (adv, ret) = gae(
            &rewards,
            &values,
            &next_values,
            &ends_won,
            &end,
            c.gamma,
            c.gae_lambda,
        );
        // 4. actor gradient, Eq. 20: L = −mean(log π(A|S) Â) − c_H H(π).
        let (actor_loss, mut ga) = self.actor_gradient(&seg.obs, &seg.actions, &adv);
        // 5. critic gradient, Eq. 21: L = c_V mean (V(S) − R_φ)².
        let coef = c.value_coef as f32;
        let mut critic_loss = 0.0f32;
        let dv: Vec<f32> = v
            .iter()
            .zip(&ret)
            .map(|(&v, &r)| {
                let d = v - r as f32;
                critic_loss += d * d;
                2.0 * d * coef / n as f32
            })
            .collect();
        let critic_loss = critic_loss / n as f32 * coef;
        let mut gc = self.critic.zero_grads();
        self.critic.backward(&mut self.critic_tape, &dv, &mut gc);
        if let Some(max) = c.max_grad_norm {
            clip_host_grad_norm(&mut ga, max);
            clip_host_grad_norm(&mut gc, max);
        }
        self.global_update(&ga, &gc);
        (actor_loss, f64::from(critic_loss))
    }

    /// Eq. 20's loss `−mean(log π(A|S) Â) − c_H H(π)` on `n` rows and its gradient (the mean
    /// network's parameters, then `log σ` as `[1, act]`).
    fn actor_gradient(
        &mut self,
        obs: &[f32],
        actions: &[f32],
        adv: &[f64],
    ) -> (f64, Vec<Vec<f32>>) {
        let (n, ad) = (adv.len(), self.act_dim);
        let c_h = self.cfg.common.entropy_coef;
        let mean = self.mean.forward(obs, n, &mut self.actor_tape).to_vec();
        let log_std: Vec<f64> = self.log_std.iter().map(|&s| f64::from(s)).collect();
        let inv_var: Vec<f64> = log_std.iter().map(|s| (-2.0 * s).exp()).collect();
        let mut d_mean = vec![0.0f32; n * ad];
        let mut d_log_std = vec![0.0f64; ad];
        let mut sum = 0.0;
        for (i, &a) in adv.iter().enumerate() {
            let row = i * ad..(i + 1) * ad;
            let logp = gaussian_log_density(&mean[row.clone()], &self.log_std, &actions[row]);
            // ∂/∂μ and ∂/∂log σ of g · log π for this row (L = −mean(log π Â)).
            let g = -a / n as f64;
            for j in 0..ad {
                let k = i * ad + j;
                let (m, a) = (f64::from(mean[k]), f64::from(actions[k]));
                let (dm, ds) = gaussian_log_density_grad(g, m, a, inv_var[j]);
                d_mean[k] = dm as f32;
                d_log_std[j] += ds;
            }
            sum += logp * a;
        }
        let entropy = explorer_nn::dist::diagonal_gaussian_entropy(&log_std);
        let loss = -sum / n as f64 - c_h * entropy;
        let mut grads = self.mean.zero_grads();
        self.mean
            .backward(&mut self.actor_tape, &d_mean, &mut grads);
        grads.push(d_log_std.iter().map(|d| (d - c_h) as f32).collect());
        (loss, grads)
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
        self.set(actor, critic);
    }
}

mod train;
pub use train::A3cRun;

#[cfg(test)]
mod tests {
    use super::*;
    use explorer_nn::dist::HALF_LN_2PI;
    use explorer_nn::gradcheck::{
        assert_gradients_close, central_differences, gaussian_log_density, mlp_forward, widen,
        widen1,
    };
    use rand::Rng;

    /// The written-out gradients of Eqs. 20 and 21 equal central differences of the same
    /// losses written out in `f64` (to 10⁻⁴).
    #[test]
    fn host_gradients_match_central_differences() {
        let (od, ad, n) = (5, 2, 7);
        let mut cfg = A3cConfig::fast();
        cfg.common.hidden = vec![8, 6];
        cfg.common.entropy_coef = 0.05;
        cfg.common.log_std_init = -0.3;
        let a3c = A3c::new(cfg, od, ad, ChaCha8Rng::seed_from_u64(3)).unwrap();
        let mut local = Local::new(&a3c, 1);
        local.sync();
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut v = |k: usize| {
            (0..k)
                .map(|_| rng.random_range(-1.0f32..1.0))
                .collect::<Vec<_>>()
        };
        let (obs, actions) = (v(n * od), v(n * ad));
        let adv: Vec<f64> = v(n).iter().map(|&x| f64::from(x) * 2.0).collect();
        let (loss, grads) = local.actor_gradient(&obs, &actions, &adv);

        // Eq. 20: −mean(log π(a|s) Â) − c_H · H(π), in f64 over the mean network and log σ.
        let c = &a3c.cfg.common;
        let (x, a) = (widen1(&obs), widen1(&actions));
        let mlp = &local.mean;
        let layers = mlp.sizes().len() - 1;
        let actor_loss = |p: &[Vec<f64>]| {
            let mu = mlp_forward(mlp, &p[..2 * layers], &x, n);
            let ls = &p[2 * layers];
            let pg: f64 = (0..n)
                .map(|i| {
                    let row = i * ad..(i + 1) * ad;
                    gaussian_log_density(&mu[row.clone()], ls, &a[row]) * adv[i]
                })
                .sum();
            let entropy: f64 = ls.iter().map(|s| s + 0.5 + HALF_LN_2PI).sum();
            -pg / n as f64 - c.entropy_coef * entropy
        };
        let mut params = widen(mlp.params());
        params.push(widen1(&local.log_std));
        let want = actor_loss(&params);
        assert!(
            (loss - want).abs() < 1e-4 * (1.0 + want.abs()),
            "{loss} vs {want}"
        );
        let fd = central_differences(&params, 1e-6, actor_loss);
        assert_gradients_close(&grads, &fd, 1e-4, "actor");

        // Eq. 21 through the host critic's backward pass: c_V · mean (V(s) − R)².
        let ret: Vec<f32> = (0..n).map(|i| i as f32 * 0.3 - 1.0).collect();
        let values = local
            .critic
            .forward(&obs, n, &mut local.critic_tape)
            .to_vec();
        let dv: Vec<f32> = values
            .iter()
            .zip(&ret)
            .map(|(v, r)| 2.0 * (v - r) * c.value_coef as f32 / n as f32)
            .collect();
        let mut gc = local.critic.zero_grads();
        local.critic.backward(&mut local.critic_tape, &dv, &mut gc);
        let critic = &local.critic;
        let critic_loss = |p: &[Vec<f64>]| {
            let v = mlp_forward(critic, p, &x, n);
            v.iter()
                .zip(&ret)
                .map(|(v, r)| (v - f64::from(*r)).powi(2))
                .sum::<f64>()
                / n as f64
                * c.value_coef
        };
        let fd = central_differences(&widen(critic.params()), 1e-6, critic_loss);
        assert_gradients_close(&gc, &fd, 1e-4, "critic");
    }
}
